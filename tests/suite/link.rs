//! The device link: the wire format round trip and its rejections, the UDP
//! device's counting of bad, foreign, stale and duplicated datagrams, and
//! the driver against the simulated device served over loopback.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use exobench::device::udp::{DeviceServer, LinkCounters, UdpDevice};
use exobench::device::wire::{self, WireError};
use exobench::device::{Command, Device, Mode, SensorFrame};

fn frame(seq: u64) -> SensorFrame {
    let mut f = SensorFrame {
        seq,
        time: seq as f64 * 0.01,
        status: 2,
        ..SensorFrame::default()
    };
    for j in 0..6 {
        f.q[j] = 0.1 * j as f64 - 0.2;
        f.qd[j] = -1.5 + j as f64;
    }
    for (i, x) in f.fsr.iter_mut().enumerate() {
        *x = 10.0 * i as f64 + 0.25;
    }
    for (c, w) in f.wrench.iter_mut().enumerate() {
        for (i, x) in w.iter_mut().enumerate() {
            *x = (c * 6 + i) as f64 * -0.5;
        }
    }
    f.torque = [1.0, -2.0, 3.5, f64::MIN_POSITIVE];
    f
}

fn sensor_bytes(f: &SensorFrame) -> [u8; wire::SENSOR_FRAME] {
    let mut b = [0u8; wire::SENSOR_FRAME];
    wire::encode_sensor(f, &mut b);
    b
}

#[test]
fn frames_round_trip_and_damaged_ones_are_named() {
    let f = frame(41);
    let b = sensor_bytes(&f);
    assert_eq!(b.len(), 416);
    assert_eq!(wire::decode_sensor(&b).unwrap(), f);
    // Every single-bit flip is caught (header, payload or checksum).
    for i in 0..b.len() * 8 {
        let mut d = b;
        d[i / 8] ^= 1 << (i % 8);
        assert!(
            wire::decode_sensor(&d).is_err(),
            "bit {i} flipped went unnoticed"
        );
    }
    let mut v = b;
    v[4] = 2;
    assert_eq!(wire::decode_sensor(&v), Err(WireError::Version(2)));
    assert_eq!(wire::decode_sensor(&b[..100]), Err(WireError::Size));
    assert_eq!(wire::decode_sensor(&[]), Err(WireError::Size));
    let mut m = b;
    m[0] = b'X';
    assert_eq!(wire::decode_sensor(&m), Err(WireError::Magic));

    let c = Command {
        seq: 7,
        time: 1.25,
        torque: [0.5, -0.25, 12.0, -40.0],
        mode: Mode::Torque,
    };
    let mut cb = [0u8; wire::COMMAND_FRAME];
    wire::encode_command(&c, 99, &mut cb);
    assert_eq!(wire::decode_command(&cb).unwrap(), (c, 99));
    // A command is not a sensor frame, and the other way round.
    assert_eq!(wire::decode_sensor(&cb), Err(WireError::Kind(2)));
    assert_eq!(wire::decode_command(&b), Err(WireError::Kind(1)));

    let mut wb = [0u8; wire::MAX_FRAME];
    let sizes = [6, 8, 6, 3, 1];
    let w: Vec<f64> = (0..143).map(|i| i as f64 / 7.0).collect();
    let n = wire::encode_weights(3, &sizes, &w, &mut wb).unwrap();
    assert!(n <= 1472, "{n} bytes: more than one Ethernet datagram");
    let (seq, s, back) = wire::decode_weights(&wb[..n]).unwrap();
    assert_eq!((seq, s, back), (3, sizes.to_vec(), w));
    assert!(wire::encode_weights(3, &sizes, &[0.0; 161], &mut wb).is_none());
}

fn localhost() -> SocketAddr {
    "127.0.0.1:0".parse().unwrap()
}

/// Reads until `want` frames were taken or a second passes.
fn read_some(dev: &mut UdpDevice, want: u64) -> Vec<SensorFrame> {
    let mut got = Vec::new();
    for _ in 0..200 {
        if let Some(f) = dev.read().unwrap() {
            got.push(f);
        }
        if dev.counters().frames >= want {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    got
}

#[test]
fn the_udp_device_drops_and_counts_what_is_not_a_new_frame_from_its_peer() {
    let peer = UdpSocket::bind(localhost()).unwrap();
    let foreign = UdpSocket::bind(localhost()).unwrap();
    let mut dev = UdpDevice::connect(localhost(), peer.local_addr().unwrap()).unwrap();
    let me = dev.local_addr().unwrap();
    // Nothing heard yet: the device announces itself with a zero command.
    assert_eq!(dev.read().unwrap(), None);
    let mut buf = [0u8; 2048];
    peer.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let (n, from) = peer.recv_from(&mut buf).unwrap();
    assert_eq!(from, me);
    let (hello, beat) = wire::decode_command(&buf[..n]).unwrap();
    assert_eq!((hello.mode, hello.torque, beat), (Mode::Off, [0.0; 4], 1));

    let send = |s: &UdpSocket, b: &[u8]| {
        s.send_to(b, me).unwrap();
    };
    send(&peer, &sensor_bytes(&frame(1)));
    let got = read_some(&mut dev, 1);
    assert_eq!(got, vec![frame(1)]);
    // Then: a duplicate, a late one, two in a row (the older superseded),
    // damaged ones, a foreign one, a command.
    let mut bad_crc = sensor_bytes(&frame(9));
    bad_crc[50] ^= 0x10;
    let mut bad_version = sensor_bytes(&frame(9));
    bad_version[4] = 7;
    let mut cmd = [0u8; wire::COMMAND_FRAME];
    wire::encode_command(&Command::default(), 1, &mut cmd);
    send(&peer, &sensor_bytes(&frame(1)));
    send(&peer, &sensor_bytes(&frame(0)));
    send(&peer, &bad_crc);
    send(&peer, &bad_version);
    send(&peer, &sensor_bytes(&frame(9))[..200]);
    send(&peer, &cmd);
    send(&foreign, &sensor_bytes(&frame(50)));
    send(&peer, &sensor_bytes(&frame(4)));
    send(&peer, &sensor_bytes(&frame(5)));
    // Everything arrives on loopback; give it a moment, then read once.
    std::thread::sleep(Duration::from_millis(100));
    assert_eq!(dev.read().unwrap(), Some(frame(5)));
    assert_eq!(dev.read().unwrap(), None);
    let c = dev.counters();
    // One announcement at least (one per read until the first frame).
    assert!(c.commands >= 1, "{c:?}");
    assert_eq!(
        LinkCounters { commands: 0, ..c },
        LinkCounters {
            frames: 2,
            superseded: 1,
            foreign: 1,
            bad_size: 1,
            bad_version: 1,
            bad_kind: 1,
            bad_checksum: 1,
            stale: 2,
            gaps: 3,
            commands: 0,
        }
    );
}

#[test]
fn the_driver_runs_the_simulated_device_over_loopback_udp() {
    use exobench::control::{Controller, ControllerKind, ControllerParams, InsolePhaseSource};
    use exobench::device::RealClock;
    use exobench::driver::{BufferRecorder, Driver};
    use exobench::phase::InsolePhase;
    use exobench::protocol::SpeedProfile;
    use exobench::sim::device::SimDevice;
    use exobench::sim::subject::cohort;
    use exobench::testbed::SimTestbed;

    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("testbeds/wearable_walker_sim.yaml");
    let (s, t) = SimTestbed::load(&path).unwrap();
    let c = cohort(&s.population, s.seed, 1, s.sensors.fsr_gain_sd);
    let dt = 0.01;
    let server = DeviceServer::bind(localhost()).unwrap();
    let addr = server.local_addr();
    let stop = AtomicBool::new(false);
    let (served, stats, dev) = std::thread::scope(|scope| {
        let srv = scope.spawn(|| {
            let mut sim = SimDevice::new(
                &s,
                &t,
                &c[0],
                SpeedProfile::treadmill(&[2.0], 60.0, 1.0),
                dt,
                1,
            );
            server.run(&mut sim, dt, Some(30.0), 0.1, &stop)
        });
        let dev = UdpDevice::connect(localhost(), addr).unwrap();
        let det = InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n);
        let mut d = Driver::new(
            dev,
            RealClock::default(),
            InsolePhaseSource(InsolePhase::new(
                t.insoles.contact_on_n,
                t.insoles.contact_off_n,
            )),
            Controller::new(ControllerParams::of(ControllerKind::Fsm), &t),
            det,
            dt,
        )
        .with_frame_sync(0.5);
        let mut rec = BufferRecorder::with_capacity(1000);
        // 3 s at 100 Hz.
        for _ in 0..300 {
            d.tick(&mut rec).unwrap();
        }
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let served = srv.join().unwrap().unwrap();
        let dev_counters = d.device().counters();
        (served, rec, dev_counters)
    });
    // Loopback loses nothing, and the ticks follow the frames: nearly every
    // frame is taken, in time; none damaged.
    assert!(dev.frames > 270, "{dev:?}");
    assert!(dev.superseded + dev.stale < 15, "{dev:?}");
    assert_eq!(
        dev.bad_checksum + dev.bad_size + dev.bad_version + dev.bad_kind + dev.foreign,
        0,
        "{dev:?}"
    );
    assert!(served.commands > 250, "{served:?}");
    assert!(served.frames > 250, "{served:?}");
    assert_eq!(served.dropped, 0, "{served:?}");
    // The records hold real walking: the frames' time advances and the
    // controller commanded torque.
    let r = &stats.records;
    assert!(r.len() > 250, "{}", r.len());
    let last = r.last().unwrap();
    assert!(last.frame.time > 2.0, "{:?}", last.frame.time);
    assert!(r
        .iter()
        .any(|x| x.control.torque.iter().any(|v| v.abs() > 1.0)));
}

#[test]
fn drive_records_a_session_against_device_sim_and_it_ingests() {
    use std::io::{BufRead, BufReader};
    use std::process::{Command as Process, Stdio};
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = super::common::tmp();
    let mut sim = Process::new(env!("CARGO_BIN_EXE_exobench"))
        .current_dir(&root)
        .args(["device-sim", "--listen", "127.0.0.1:0", "--duration", "20"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(sim.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line.trim().to_owned();
    assert!(
        addr.starts_with("127.0.0.1:"),
        "device-sim printed {line:?}"
    );
    let session = dir.path().join("subject_01_cond_01_run_01_session.mcap");
    let out = Process::new(env!("CARGO_BIN_EXE_exobench"))
        .current_dir(&root)
        .args(["drive", "--controller", "fsm", "--duration", "2.5"])
        .arg("--device")
        .arg(format!("udp:{addr}"))
        .arg("--record")
        .arg(&session)
        .output()
        .unwrap();
    let _ = sim.kill();
    let _ = sim.wait();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The recording goes through ingestion like any other.
    let std_dir = dir.path().join("std");
    let ing = Process::new(env!("CARGO_BIN_EXE_exobench"))
        .current_dir(&root)
        .arg("ingest")
        .arg(&session)
        .arg("--out")
        .arg(&std_dir)
        .output()
        .unwrap();
    assert!(
        ing.status.success(),
        "{}",
        String::from_utf8_lossy(&ing.stderr)
    );
    let angles =
        std::fs::read_to_string(std_dir.join("subject_01_cond_01_run_01_jointAngles.csv")).unwrap();
    let rows = angles.lines().count() - 1;
    // 2.5 s at 100 Hz, less the start before the first frame.
    assert!((150..=260).contains(&rows), "{rows} rows");
}
