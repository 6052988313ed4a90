//! The device link: the wire format round trip and its rejections, the UDP
//! device's counting of bad, foreign, stale and duplicated datagrams, and
//! the driver against the simulated device served over loopback.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use exobench::device::{Command, Device, Mode, SensorFrame};
use exobench::replay::ReplayDevice;
use exobench::transport::guard::{Guard, Limits};
use exobench::transport::udp::{DeviceServer, LinkCounters, UdpDevice};
use exobench::transport::wire::{self, Control, DeviceReport, Key, Session, WireError};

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

/// The session key of these tests.
pub fn key() -> Key {
    Key::from_bytes([7; 32])
}

/// A key file holding [`key`], readable by its owner only.
pub fn key_file(dir: &std::path::Path) -> std::path::PathBuf {
    let p = dir.join("session.key");
    std::fs::write(&p, format!("{}\n", key().to_hex())).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
    }
    p
}

const HOST: u64 = 0x1234;
const DEV: u64 = 0xabcd;

fn sensor_bytes(k: &Key, s: Session, f: &SensorFrame) -> [u8; wire::SENSOR_FRAME] {
    let mut b = [0u8; wire::SENSOR_FRAME];
    wire::encode_sensor(k, &s, f, &DeviceReport::default(), &mut b);
    b
}

#[test]
fn frames_round_trip_and_damaged_or_forged_ones_are_named() {
    let k = key();
    let s = Session {
        sender: DEV,
        peer: HOST,
        seq: 41,
    };
    let f = frame(41);
    let b = sensor_bytes(&k, s, &f);
    assert_eq!(b.len(), 480);
    assert_eq!(
        wire::decode_sensor(&k, &b).unwrap(),
        (s, f, DeviceReport::default())
    );
    // Every single-bit flip is caught (header, payload or tag).
    for i in 0..b.len() * 8 {
        let mut d = b;
        d[i / 8] ^= 1 << (i % 8);
        assert!(
            wire::decode_sensor(&k, &d).is_err(),
            "bit {i} flipped went unnoticed"
        );
    }
    // Another key's message is not authentic.
    let other = Key::from_bytes([8; 32]);
    assert_eq!(wire::decode_sensor(&other, &b), Err(WireError::Auth));
    let mut v = b;
    v[4] = 1;
    assert_eq!(wire::decode_sensor(&k, &v), Err(WireError::Version(1)));
    assert_eq!(wire::decode_sensor(&k, &b[..100]), Err(WireError::Size));
    assert_eq!(wire::decode_sensor(&k, &[]), Err(WireError::Size));
    let mut m = b;
    m[0] = b'X';
    assert_eq!(wire::decode_sensor(&k, &m), Err(WireError::Magic));

    let c = Command {
        seq: 7,
        time: 1.25,
        torque: [0.5, -0.25, 12.0, -40.0],
        mode: Mode::Torque,
    };
    let cs = Session {
        sender: HOST,
        peer: DEV,
        seq: 7,
    };
    let mut cb = [0u8; wire::COMMAND_FRAME];
    wire::encode_command(&k, &cs, &c, 99, &mut cb);
    assert_eq!(wire::decode_command(&k, &cb).unwrap(), (cs, c, 99));
    // A command is not a sensor frame, and the other way round.
    assert_eq!(wire::decode_sensor(&k, &cb), Err(WireError::Kind(2)));
    assert_eq!(wire::decode_command(&k, &b), Err(WireError::Kind(1)));

    let mut wb = [0u8; wire::MAX_FRAME];
    let sizes = [6, 8, 6, 3, 1];
    let w: Vec<f64> = (0..143).map(|i| i as f64 / 7.0).collect();
    let n = wire::encode_weights(&k, &cs, 3, &sizes, &w, &mut wb).unwrap();
    assert!(n <= 1472, "{n} bytes: more than one Ethernet datagram");
    let (_, u) = wire::decode_weights(&k, &wb[..n]).unwrap();
    assert_eq!((u.update, u.sizes, u.weights), (3, sizes.to_vec(), w));
    assert!(wire::encode_weights(&k, &cs, 3, &sizes, &[0.0; 161], &mut wb).is_none());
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
fn the_udp_device_takes_only_new_authentic_frames_of_its_session() {
    let k = key();
    let peer = UdpSocket::bind(localhost()).unwrap();
    let foreign = UdpSocket::bind(localhost()).unwrap();
    let mut dev = UdpDevice::connect(localhost(), peer.local_addr().unwrap(), k.clone()).unwrap();
    let me = dev.local_addr().unwrap();
    // Nothing heard yet: the host says hello, with its nonce.
    assert_eq!(dev.read().unwrap(), None);
    let mut buf = [0u8; 2048];
    peer.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let (n, from) = peer.recv_from(&mut buf).unwrap();
    assert_eq!(from, me);
    let (hello, op) = wire::decode_control(&k, &buf[..n]).unwrap();
    assert_eq!((op, hello.peer), (Control::Hello, 0));
    let hn = hello.sender;
    let at = |seq: u64| Session {
        sender: DEV,
        peer: hn,
        seq,
    };

    let send = |s: &UdpSocket, b: &[u8]| {
        s.send_to(b, me).unwrap();
    };
    send(&peer, &sensor_bytes(&k, at(1), &frame(1)));
    let got = read_some(&mut dev, 1);
    assert_eq!(got, vec![frame(1)]);
    // Then: a duplicate, damaged ones, one under another key, one echoing
    // another host session, one from another device session, one far
    // ahead (the forged "seq 2^64 - 1" that used to lock the host out),
    // a command, a stranger's frame; then two in a row (the older superseded).
    let mut bad_tag = sensor_bytes(&k, at(9), &frame(9));
    bad_tag[50] ^= 0x10;
    let mut bad_version = sensor_bytes(&k, at(9), &frame(9));
    bad_version[4] = 7;
    let other_key = sensor_bytes(&Key::from_bytes([9; 32]), at(9), &frame(9));
    let old_host = sensor_bytes(
        &k,
        Session {
            peer: hn ^ 1,
            ..at(9)
        },
        &frame(9),
    );
    let old_device = sensor_bytes(
        &k,
        Session {
            sender: DEV + 1,
            ..at(9)
        },
        &frame(9),
    );
    let far = sensor_bytes(&k, at(u64::MAX), &frame(9));
    let mut cmd = [0u8; wire::COMMAND_FRAME];
    wire::encode_command(&k, &at(9), &Command::default(), 1, &mut cmd);
    send(&peer, &sensor_bytes(&k, at(1), &frame(1)));
    send(&peer, &bad_tag);
    send(&peer, &bad_version);
    send(&peer, &sensor_bytes(&k, at(9), &frame(9))[..200]);
    send(&peer, &other_key);
    send(&peer, &old_host);
    send(&peer, &old_device);
    send(&peer, &far);
    send(&peer, &cmd);
    send(&foreign, &sensor_bytes(&k, at(50), &frame(50)));
    send(&peer, &sensor_bytes(&k, at(4), &frame(4)));
    send(&peer, &sensor_bytes(&k, at(5), &frame(5)));
    // Everything arrives on loopback; give it a moment, then read once.
    std::thread::sleep(Duration::from_millis(100));
    assert_eq!(dev.read().unwrap(), Some(frame(5)));
    assert_eq!(dev.read().unwrap(), None);
    let c = dev.counters();
    // At least one hello (one per read until the first frame).
    assert!(c.controls >= 1, "{c:?}");
    assert_eq!(
        LinkCounters { controls: 0, ..c },
        LinkCounters {
            frames: 2,
            superseded: 1,
            // The socket is connected: the kernel drops the stranger's datagram.
            foreign: 0,
            bad_size: 1,
            bad_version: 1,
            bad_kind: 1,
            auth_failed: 2,
            replayed: 2,
            stale: 1,
            out_of_window: 1,
            gaps: 3,
            commands: 0,
            controls: 0,
            weights_sent: 0,
            challenges: 0,
            rebinds: 0,
        }
    );
    // The forged far-ahead frame locked nothing out: frame 6 is taken.
    send(&peer, &sensor_bytes(&k, at(6), &frame(6)));
    assert_eq!(read_some(&mut dev, 3).last(), Some(&frame(6)));
}

#[test]
fn the_driver_runs_the_simulated_device_over_loopback_udp() {
    use exobench::config::protocol::SpeedProfile;
    use exobench::config::protocol::{ControllerKind, ControllerParams};
    use exobench::config::testbed::SimTestbed;
    use exobench::control::{Controller, InsolePhaseSource};
    use exobench::device::RealClock;
    use exobench::driver::Driver;
    use exobench::phase::InsolePhase;
    use exobench::sim::device::SimDevice;
    use exobench::sim::subject::cohort;
    use exobench::tick::BufferRecorder;

    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("testbeds/wearable_walker_sim.yaml");
    let (s, t) = SimTestbed::load(&path).unwrap();
    let c = cohort(&s.population, s.seed, 1, s.sensors.fsr_gain_sd);
    let dt = 0.01;
    let server = DeviceServer::bind(localhost(), key()).unwrap();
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
            let mut guard = Guard::new(Limits::of(&t));
            server.run(&mut sim, &mut guard, dt, Some(30.0), 0.1, &stop)
        });
        let dev = UdpDevice::connect(localhost(), addr, key()).unwrap();
        let det = InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n);
        let mut d = Driver::new(
            super::common::armed_with_watchdog(dev, &t, f64::INFINITY),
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
        dev.auth_failed
            + dev.bad_size
            + dev.bad_version
            + dev.bad_kind
            + dev.foreign
            + dev.replayed
            + dev.out_of_window,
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
    use std::process::Command as Process;
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = super::common::tmp();
    // The key both sides share: made by keygen, private to its owner.
    let keyfile = super::common::keygen(dir.path());
    let (mut sim, addr) = super::common::device_sim(&keyfile, 20);
    let session = dir.path().join("subject_01_cond_01_run_01_session.mcap");
    let out = super::common::drive_udp(&keyfile, addr, "2.5", &session);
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

/// What the proxy does to one sensor frame on its way to the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fate {
    Pass,
    Lost,
    /// Sent twice.
    Duplicated,
    /// Held and sent after the next frame.
    Reordered,
    /// Held for a fifth of a period, then sent (still in order).
    Delayed,
    /// Dropped as part of a link silence.
    Silenced,
}

/// What the proxy injected, frame by frame, and what it forwarded.
#[derive(Debug, Default)]
struct Injected {
    fates: std::collections::BTreeMap<u64, Fate>,
    forwarded_to_host: u64,
}

impl Injected {
    fn count(&self, f: Fate) -> u64 {
        self.fates.values().filter(|&&x| x == f).count() as u64
    }
    fn count_in(&self, f: Fate, lo: u64, hi: u64) -> u64 {
        self.fates.range(lo..=hi).filter(|(_, &x)| x == f).count() as u64
    }
}

/// A lossy link between the host and device-sim. Sensor frames meet a
/// seeded schedule of loss, duplication, reordering and delay, none of two
/// frames in a row, the first 20 frames and the 20 before a silence passing
/// untouched; `silence` (frame numbers) drops every frame in it. Commands
/// pass. Once `calm` is set everything passes.
fn lossy_proxy(
    device: SocketAddr,
    period: f64,
    silence: std::ops::Range<u64>,
    calm: &AtomicBool,
    stop: &AtomicBool,
    sock: UdpSocket,
) -> Injected {
    use rand::{Rng, SeedableRng};
    use std::sync::atomic::Ordering::Relaxed;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    sock.set_read_timeout(Some(Duration::from_micros(200)))
        .unwrap();
    let mut host: Option<SocketAddr> = None;
    // A held frame: its bytes, its number, and for a delay when it is due.
    let mut held: Option<(Vec<u8>, u64, Option<std::time::Instant>)> = None;
    let mut out = Injected::default();
    let mut previous = Fate::Pass;
    let mut last_sent: Option<u64> = None;
    let mut buf = [0u8; 2048];
    // Forwards a frame; a delayed one that a burst of frames overtook
    // arrives out of order, and counts as reordered.
    let send = |sock: &UdpSocket,
                to: SocketAddr,
                b: &[u8],
                seq: u64,
                last: &mut Option<u64>,
                out: &mut Injected| {
        sock.send_to(b, to).unwrap();
        out.forwarded_to_host += 1;
        if last.is_some_and(|l| l > seq) {
            out.fates.insert(seq, Fate::Reordered);
        }
        *last = Some(last.map_or(seq, |l| l.max(seq)));
    };
    while !stop.load(Relaxed) {
        // A delayed frame goes out when its time has come.
        if let (Some((b, seq, Some(at))), Some(h)) = (&held, host) {
            if std::time::Instant::now() >= *at {
                send(&sock, h, b, *seq, &mut last_sent, &mut out);
                held = None;
            }
        }
        let (n, from) = match sock.recv_from(&mut buf) {
            Ok(x) => x,
            Err(_) => continue,
        };
        let b = &buf[..n];
        if from != device {
            host = Some(from);
            sock.send_to(b, device).unwrap();
            continue;
        }
        let Some(h) = host else { continue };
        let seq = wire::decode_sensor(&key(), b).unwrap().0.seq;
        let guarded = seq < 20 || (silence.start.saturating_sub(20)..silence.start).contains(&seq);
        let fate = if silence.contains(&seq) {
            Fate::Silenced
        } else if calm.load(Relaxed) || guarded || previous != Fate::Pass || held.is_some() {
            Fate::Pass
        } else {
            match rng.random_range(0..100) {
                0..=3 => Fate::Lost,
                4..=6 => Fate::Duplicated,
                7..=9 => Fate::Reordered,
                10..=12 => Fate::Delayed,
                _ => Fate::Pass,
            }
        };
        out.fates.insert(seq, fate);
        // A frame held for reordering goes out right after this one.
        let release = matches!(held, Some((_, _, None)));
        match fate {
            Fate::Pass => send(&sock, h, b, seq, &mut last_sent, &mut out),
            Fate::Duplicated => {
                send(&sock, h, b, seq, &mut last_sent, &mut out);
                send(&sock, h, b, seq, &mut last_sent, &mut out);
                out.fates.insert(seq, Fate::Duplicated);
            }
            Fate::Reordered => held = Some((b.to_vec(), seq, None)),
            Fate::Delayed => {
                let at = std::time::Instant::now() + Duration::from_secs_f64(period / 5.0);
                held = Some((b.to_vec(), seq, Some(at)));
            }
            Fate::Lost | Fate::Silenced => {}
        }
        if release {
            if let Some((b, s, _)) = held.take() {
                send(&sock, h, &b, s, &mut last_sent, &mut out);
            }
        }
        previous = fate;
    }
    out
}

/// The driver against device-sim through a lossy link, with the online
/// trainer in the loop: it keeps running through loss, duplication,
/// reordering, delay and a silence; the watchdog trips once, at the first
/// tick past its time after the last frame before the silence, and holds
/// zero torque until reset; the link's counters match what was injected;
/// and the recording has every tick.
fn lossy_link_session(rate_hz: f64, seconds: f64) {
    use exobench::config::protocol::OnlineParams;
    use exobench::config::protocol::SpeedProfile;
    use exobench::config::protocol::{ControllerKind, ControllerParams};
    use exobench::config::testbed::SimTestbed;
    use exobench::control::Controller;
    use exobench::device::RealClock;
    use exobench::driver::Driver;
    use exobench::estimate::online::OnlineEstimator;
    use exobench::phase::InsolePhase;
    use exobench::record::McapRecorder;
    use exobench::sim::device::SimDevice;
    use exobench::sim::subject::cohort;
    use exobench::tick::Backpressure;
    use std::sync::atomic::Ordering::Relaxed;

    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("testbeds/wearable_walker_sim.yaml");
    let (s, t) = SimTestbed::load(&path).unwrap();
    let c = cohort(&s.population, s.seed, 1, s.sensors.fsr_gain_sd);
    let dt = 1.0 / rate_hz;
    let watchdog = 0.1;
    let ticks = (seconds * rate_hz) as u64;
    // A 0.4 s silence at 40 % of the session.
    let silence_start = (0.4 * ticks as f64) as u64;
    let silence = silence_start..silence_start + (0.4 * rate_hz) as u64;
    let reset_at = silence.end + (0.3 * rate_hz) as u64;
    let server = DeviceServer::bind(localhost(), key()).unwrap();
    let device_addr = server.local_addr();
    let proxy_sock = UdpSocket::bind(localhost()).unwrap();
    let proxy_addr = proxy_sock.local_addr().unwrap();
    let (stop_srv, stop_proxy, calm) = (
        AtomicBool::new(false),
        AtomicBool::new(false),
        AtomicBool::new(false),
    );
    let dir = super::common::tmp();
    let session = dir.path().join("lossy.mcap");
    std::thread::scope(|scope| {
        let srv = scope.spawn(|| {
            let mut sim = SimDevice::new(
                &s,
                &t,
                &c[0],
                SpeedProfile::treadmill(&[2.5], seconds + 10.0, 1.0),
                dt,
                1,
            );
            // The device's own watchdog is longer than the silence: it keeps walking.
            let mut guard = Guard::new(Limits::of(&t));
            server.run(&mut sim, &mut guard, dt, None, 5.0, &stop_srv)
        });
        let proxy = {
            let silence = silence.clone();
            let (calm, stop_proxy) = (&calm, &stop_proxy);
            scope.spawn(move || lossy_proxy(device_addr, dt, silence, calm, stop_proxy, proxy_sock))
        };
        let online = OnlineEstimator::start(
            &OnlineParams {
                buffer_s: 2.0,
                period_s: 2.0,
                ..OnlineParams::default()
            },
            rate_hz,
            (t.insoles.contact_on_n, t.insoles.contact_off_n),
            None,
        );
        let dev = UdpDevice::connect(localhost(), proxy_addr, key()).unwrap();
        let det = InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n);
        let mut d = Driver::new(
            super::common::armed_with_watchdog(dev, &t, watchdog),
            RealClock::default(),
            online,
            Controller::new(ControllerParams::of(ControllerKind::Blend), &t),
            det,
            dt,
        )
        .with_frame_sync(0.5);
        let mut rec =
            McapRecorder::create(&session, Default::default(), Backpressure::Drop).unwrap();
        let mut n = 0u64;
        while n < ticks {
            // Ticks count the frames' clock here: reset a while after the silence.
            if d.faulted() && d.device().counters().frames > 0 {
                let last = d.stats().ticks;
                if last >= reset_at {
                    d.reset_fault();
                }
            }
            d.tick(&mut rec).unwrap();
            n += 1;
        }
        d.safe_stop().unwrap();
        // Let everything in flight arrive, then drain it.
        calm.store(true, Relaxed);
        std::thread::sleep(Duration::from_millis(50));
        stop_srv.store(true, Relaxed);
        let served = srv.join().unwrap().unwrap();
        std::thread::sleep(Duration::from_millis(50));
        let _ = d.device_mut().read().unwrap();
        stop_proxy.store(true, Relaxed);
        let injected = proxy.join().unwrap();
        let stats = d.stats();
        let link = d.device().counters();
        let online_stats = d.phase_source().stats();
        let cycles = online_stats.cycles.load(Relaxed);
        let swaps = online_stats.swaps.load(Relaxed);
        let summary = rec.finish().unwrap();
        let what = format!(
            "{rate_hz} Hz: {link:?}; {stats:?}; injected lost {}, dup {}, reordered {}, delayed {}, silenced {}, forwarded {}; served {served:?}",
            injected.count(Fate::Lost),
            injected.count(Fate::Duplicated),
            injected.count(Fate::Reordered),
            injected.count(Fate::Delayed),
            injected.count(Fate::Silenced),
            injected.forwarded_to_host
        );
        eprintln!("{what}");

        // The driver kept running (less the ticks before the first frame,
        // which record nothing), and the trainer trained and swapped beside it.
        assert!(stats.ticks as f64 >= 0.98 * ticks as f64, "{what}");
        assert!(
            cycles >= 2 && swaps >= 1,
            "cycles {cycles}, swaps {swaps}; {what}"
        );
        // Every datagram the proxy forwarded is in exactly one count.
        assert_eq!(
            link.frames + link.superseded + link.stale + link.challenges,
            injected.forwarded_to_host,
            "{what}"
        );
        assert_eq!(
            link.foreign
                + link.bad_size
                + link.bad_version
                + link.bad_kind
                + link.auth_failed
                + link.replayed
                + link.out_of_window,
            0,
            "{what}"
        );
        // Late copies: every duplicate and every reordered frame.
        assert_eq!(
            link.stale,
            injected.count(Fate::Duplicated) + injected.count(Fate::Reordered),
            "{what}"
        );
        assert!(
            injected.count(Fate::Lost) > 3 && injected.count(Fate::Reordered) > 3,
            "{what}"
        );
        // Gaps between taken frames: lost, silenced, reordered, superseded.
        // (From the first frame taken to the last one sent: the last drain
        // took that one.)
        let r = ReplayDevice::open(&session).unwrap();
        let recs = r.ticks();
        let lo = recs.iter().find(|t| t.fresh).unwrap().frame.seq;
        let hi = injected.fates.keys().next_back().copied().unwrap();
        // Frames before the first one taken came with it in its read
        // (superseded, not gaps), or were the device's challenges.
        let first = injected.fates.keys().next().copied().unwrap();
        assert_eq!(
            link.gaps,
            injected.count_in(Fate::Lost, lo, hi)
                + injected.count_in(Fate::Silenced, lo, hi)
                + injected.count_in(Fate::Reordered, lo, hi)
                + link.superseded
                + link.challenges
                - (lo - first),
            "{what}"
        );

        // The watchdog: one trip, at the first tick more than its time after
        // the last frame before the silence.
        assert_eq!(stats.watchdog_trips, 1, "{what}");
        let f = recs
            .iter()
            .position(|t| t.mode == Some(Mode::Off) && t.host_time > 1.0)
            .expect("a fault");
        let last_fresh = recs[..f].iter().rposition(|t| t.fresh).unwrap();
        assert_eq!(recs[last_fresh].frame.seq, silence.start - 1, "{what}");
        let since = |i: usize| recs[i].host_time - recs[last_fresh].host_time;
        assert!(since(f) > watchdog, "{} ≤ {watchdog}", since(f));
        assert!(since(f - 1) <= watchdog, "{} > {watchdog}", since(f - 1));
        // Zero torque from the trip until the reset, torque again after it.
        let back = recs[f..]
            .iter()
            .position(|t| t.mode == Some(Mode::Torque))
            .expect("torque after the reset")
            + f;
        assert!(recs[f..back].iter().all(|t| t.command == [0.0; 4]));
        assert!(
            back as u64 >= reset_at - 2,
            "torque back at tick {back}, reset at {reset_at}"
        );
        // The recording has every tick.
        assert_eq!(summary.dropped, 0, "{what}");
        assert_eq!(summary.ticks, stats.ticks, "{what}");
        assert_eq!(recs.len() as u64, stats.ticks, "{what}");
    });
}

#[test]
fn a_lossy_link_at_100_hz_keeps_the_driver_running_and_counted() {
    lossy_link_session(100.0, 8.0);
}

#[test]
fn a_lossy_link_at_1_khz_keeps_the_driver_running_and_counted() {
    lossy_link_session(1000.0, 6.0);
}

/// The reference's design: the controller runs on the device, with the
/// network the host pushes. The device's estimate from the pushed (folded)
/// network equals the host's from the model file; a session over loopback
/// in onboard mode has the device make the torque; bad updates are refused
/// and counted, and the running network stays.
#[test]
fn an_onboard_device_runs_the_pushed_network_and_refuses_bad_ones() {
    use exobench::config::protocol::SpeedProfile;
    use exobench::config::protocol::{ControllerKind, ControllerParams};
    use exobench::config::testbed::SimTestbed;
    use exobench::control::Controller;
    use exobench::estimate::file::ModelFile;
    use exobench::estimate::ModelPhaseSource;
    use exobench::phase::InsolePhase;
    use exobench::session::{drive, DriveOptions, Source};
    use exobench::sim::device::SimDevice;
    use exobench::sim::onboard::Onboard;
    use exobench::sim::subject::cohort;
    use exobench::tick::PhaseSource;
    use std::sync::atomic::Ordering::Relaxed;

    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let (s, t) = SimTestbed::load(&root.join("testbeds/wearable_walker_sim.yaml")).unwrap();
    let dir = super::common::tmp();
    let model_path = super::replay::mlp_file(dir.path());
    let model = ModelFile::read(&model_path).unwrap().model;
    let mut host = ModelPhaseSource(model.clone());
    let (version, net) = host.network().expect("an MLP has a network");
    let det = || InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n);
    let blend = || Controller::new(ControllerParams::of(ControllerKind::Blend), &t);

    // The folded network gives the host's estimate.
    let mut own = Onboard::new(blend(), det(), 0.01);
    assert!(own.set_weights(version, net.sizes.clone(), net.w.clone()));
    let c = cohort(&s.population, s.seed, 1, s.sensors.fsr_gain_sd);
    let mut sim = SimDevice::new(
        &s,
        &t,
        &c[0],
        SpeedProfile::treadmill(&[3.0], 5.0, 1.0),
        0.01,
        3,
    );
    let mut compared = 0;
    while !sim.finished() {
        if let Some(f) = sim.read().unwrap() {
            let (a, b) = (host.estimate(&f), own.estimate(&f));
            assert!((a - b).abs() < 1e-9, "host {a}, device {b}");
            compared += 1;
        }
        sim.write(&Command::default()).unwrap();
    }
    assert!(compared > 400);
    // Refused: wrong shape, wrong count, not finite, older; the network stays.
    assert!(!own.set_weights(version + 1, vec![6, 8, 2], vec![0.0; 6 * 8 + 8 + 8 * 2 + 2]));
    assert!(!own.set_weights(version + 1, net.sizes.clone(), net.w[1..].to_vec()));
    let mut nan = net.w.clone();
    nan[3] = f64::NAN;
    assert!(!own.set_weights(version + 1, net.sizes.clone(), nan));
    assert!(!own.set_weights(version - 1, net.sizes.clone(), net.w.clone()));
    assert_eq!(
        (own.updates, own.refused, own.running),
        (1, 4, Some(version))
    );

    // A session over loopback: the host pushes, the device controls.
    let server = DeviceServer::bind(localhost(), key()).unwrap();
    let addr = server.local_addr();
    let stop = AtomicBool::new(false);
    let session = dir.path().join("onboard.mcap");
    let keyfile = key_file(dir.path());
    let (served, onboard, report) = std::thread::scope(|scope| {
        let srv = scope.spawn(|| {
            let mut sim = SimDevice::new(
                &s,
                &t,
                &c[0],
                SpeedProfile::treadmill(&[3.0], 60.0, 1.0),
                0.01,
                4,
            );
            let mut own = Onboard::new(blend(), det(), 0.01);
            let mut guard = Guard::new(Limits::of(&t));
            let c = server.run_with(
                &mut sim,
                &mut guard,
                0.01,
                None,
                0.5,
                &stop,
                Some(&mut own as _),
            );
            (c, own)
        });
        let report = drive(
            &DriveOptions {
                controller: Some(ControllerKind::Blend),
                model: Some(model_path.clone()),
                duration: Some(3.5),
                onboard: true,
                secret: Some(keyfile.clone()),
                arm: true,
                ..DriveOptions::new(
                    Source::Device(Some(format!("udp:{addr}"))),
                    root.join("testbeds/wearable_walker.yaml"),
                    session.clone(),
                )
            },
            &AtomicBool::new(false),
        )
        .unwrap();
        stop.store(true, Relaxed);
        let (c, own) = srv.join().unwrap();
        (c.unwrap(), own, report)
    });
    let link = &report.link;
    let sent = link.iter().find(|(k, _)| *k == "weights_sent").map(|x| x.1);
    // Pushed at the first tick and then once a second: four times, one network.
    assert_eq!(sent, Some(4), "{link:?}");
    assert_eq!(served.weight_updates, 4, "{served:?}");
    assert_eq!(served.weights_refused, 0, "{served:?}");
    assert_eq!((onboard.updates, onboard.running), (1, Some(version)));
    // The host commanded the onboard mode; the device's measured torque is
    // its own controller's.
    let r = exobench::replay::ReplayDevice::open(&session).unwrap();
    let ticks = r.ticks();
    assert!(ticks.iter().skip(5).all(|t| t.mode == Some(Mode::Onboard)));
    let measured = ticks
        .iter()
        .map(|t| t.frame.torque.iter().map(|x| x * x).sum::<f64>())
        .sum::<f64>();
    assert!(
        measured / ticks.len() as f64 > 1.0,
        "the device applied torque"
    );
}
