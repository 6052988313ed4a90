//! The live link under attack, third round: a flood from other ports or a
//! stall of the host does not end the session (the host says hello again,
//! the device binds it afresh, and the bound host's datagrams have a
//! socket of their own on the device), and a replayed hello gets no
//! sensor data.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::time::{Duration, Instant};

use exobench::config::protocol::SpeedProfile;
use exobench::config::testbed::SimTestbed;
use exobench::device::{Command, Device, Mode, SensorFrame, STATUS_CHALLENGE};
use exobench::sim::device::SimDevice;
use exobench::sim::subject::cohort;
use exobench::transport::guard::{Guard, Limits};
use exobench::transport::udp::{DeviceServer, UdpDevice};
use exobench::transport::wire::{self, Control, Session};

use super::link::key;

fn localhost() -> SocketAddr {
    "127.0.0.1:0".parse().unwrap()
}

/// Runs a served simulated device (watchdog 50 ms) beside `host`, then
/// stops it; returns what `host` returned and the device's counters.
fn with_device<T: Send>(
    host: impl FnOnce(SocketAddr) -> T + Send,
) -> (T, exobench::transport::udp::ServeCounters, u32) {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("testbeds/wearable_walker_sim.yaml");
    let (s, t) = SimTestbed::load(&path).unwrap();
    let c = cohort(&s.population, s.seed, 1, s.sensors.fsr_gain_sd);
    let server = DeviceServer::bind(localhost(), key()).unwrap();
    let addr = server.local_addr();
    let stop = AtomicBool::new(false);
    std::thread::scope(|scope| {
        let srv = scope.spawn(|| {
            let mut sim = SimDevice::new(
                &s,
                &t,
                &c[0],
                SpeedProfile::treadmill(&[2.0], 60.0, 1.0),
                0.01,
                1,
            );
            let mut guard = Guard::new(Limits::of(&t));
            let c = server.run(&mut sim, &mut guard, 0.01, None, 0.05, &stop);
            (c, guard.report().replayed)
        });
        let out = host(addr);
        stop.store(true, Relaxed);
        let (c, replayed) = srv.join().unwrap();
        (out, c.unwrap(), replayed)
    })
}

/// One host tick at 100 Hz, as the driver makes it with its frame sync: a
/// read, again for up to half a period while no frame has come (the two
/// clocks drift), then a zero-torque command; whether a frame came.
fn tick(dev: &mut UdpDevice, next: &mut Instant) -> bool {
    *next += Duration::from_millis(10);
    if let Some(d) = next.checked_duration_since(Instant::now()) {
        std::thread::sleep(d);
    }
    let mut fresh = dev.read().unwrap().is_some();
    for _ in 0..5 {
        if fresh {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
        fresh = dev.read().unwrap().is_some();
    }
    dev.write(&Command {
        mode: Mode::Off,
        ..Command::default()
    })
    .unwrap();
    fresh
}

/// The share of `n` ticks with a fresh frame.
fn fresh_share(dev: &mut UdpDevice, next: &mut Instant, n: usize) -> f64 {
    (0..n).filter(|_| tick(dev, next)).count() as f64 / n as f64
}

/// Random 96-byte datagrams to `to` from 64 ports at about `rate` a
/// second until `stop`; `sent` counts them.
fn flood(to: SocketAddr, rate: f64, stop: &AtomicBool, sent: &AtomicU64) {
    let socks: Vec<UdpSocket> = (0..64)
        .map(|_| UdpSocket::bind(localhost()).unwrap())
        .collect();
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut buf = [0u8; 96];
    let t0 = Instant::now();
    while !stop.load(Relaxed) {
        if sent.load(Relaxed) as f64 > t0.elapsed().as_secs_f64() * rate {
            std::thread::sleep(Duration::from_micros(200));
            continue;
        }
        for s in &socks {
            for b in buf.iter_mut() {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                *b = x as u8;
            }
            if s.send_to(&buf, to).is_ok() {
                sent.fetch_add(1, Relaxed);
            }
        }
    }
}

/// Datagrams a second of the flood: above the 100 000 of the attack this
/// defends against.
const FLOOD_RATE: f64 = 150_000.0;

/// A stall of the host past the device's watchdog, then a flood of random
/// datagrams from 64 other ports: after each, fresh frames are back within
/// a second; through the flood the host keeps most of its frames.
#[test]
fn a_stall_or_a_flood_ends_and_the_frames_are_back_within_a_second() {
    let ((before, after_stall, during, after_flood, rate, counters), served, _) =
        with_device(|addr| {
            let mut dev = UdpDevice::connect(localhost(), addr, key()).unwrap();
            let mut next = Instant::now();
            let before = fresh_share(&mut dev, &mut next, 100);
            // A stall of 0.3 s: six times the device's watchdog.
            std::thread::sleep(Duration::from_millis(300));
            next = Instant::now();
            fresh_share(&mut dev, &mut next, 100);
            let after_stall = fresh_share(&mut dev, &mut next, 50);
            let (stop, sent) = (AtomicBool::new(false), AtomicU64::new(0));
            let (during, secs) = std::thread::scope(|scope| {
                scope.spawn(|| flood(addr, FLOOD_RATE, &stop, &sent));
                // The flood under way (the host ticking on), then measured.
                fresh_share(&mut dev, &mut next, 10);
                let t0 = Instant::now();
                let n0 = sent.load(Relaxed);
                let share = fresh_share(&mut dev, &mut next, 100);
                let secs = t0.elapsed().as_secs_f64();
                let n = sent.load(Relaxed) - n0;
                stop.store(true, Relaxed);
                (share, (n as f64 / secs, secs))
            });
            next = Instant::now();
            fresh_share(&mut dev, &mut next, 100);
            let after_flood = fresh_share(&mut dev, &mut next, 50);
            (
                before,
                after_stall,
                during,
                after_flood,
                secs,
                dev.counters(),
            )
        });
    let what = format!(
        "before {before:.2}, after the stall {after_stall:.2}, during the flood {during:.2} \
         at {:.0} datagrams/s, after it {after_flood:.2}; {counters:?}; {served:?}",
        rate.0
    );
    eprintln!("{what}");
    assert!(before >= 0.9, "{what}");
    // The device unbound the silent host; it said hello again and bound.
    assert!(served.watchdog_ticks > 0 && counters.rebinds >= 1, "{what}");
    assert!(after_stall >= 0.9, "{what}");
    assert!(after_flood >= 0.9, "{what}");
    // The flood was one (many datagrams from other ports reached the
    // device), and the host's own socket kept it frames.
    assert!(served.foreign + served.dropped > 10_000, "{what}");
    assert!(served.on_session_socket > 300, "{what}");
    assert!(during >= 0.8, "{what}");
}

/// A device session's hello, as a host sends it.
fn hello(nonce: u64, seq: u64) -> [u8; wire::CONTROL_FRAME] {
    let mut out = [0u8; wire::CONTROL_FRAME];
    let s = Session {
        sender: nonce,
        peer: 0,
        seq,
    };
    wire::encode_control(&key(), &s, Control::Hello, &mut out);
    out
}

/// Every frame `sock` receives within `wait`.
fn frames(sock: &UdpSocket, wait: Duration) -> Vec<(Session, SensorFrame)> {
    sock.set_read_timeout(Some(Duration::from_millis(20)))
        .unwrap();
    let end = Instant::now() + wait;
    let mut out = Vec::new();
    let mut buf = [0u8; wire::MAX_FRAME + 1];
    while Instant::now() < end {
        if let Ok(n) = sock.recv(&mut buf) {
            if let Ok((s, f, _)) = wire::decode_sensor(&key(), &buf[..n]) {
                out.push((s, f));
            }
        }
    }
    out
}

/// A hello is answered with a challenge that carries no sensor data; only
/// a host that answers the challenge gets frames. A hello of that session
/// sent again after it ended (captured, replayed, from anywhere) gets
/// nothing, and the device counts it as a replay.
#[test]
fn a_replayed_hello_gets_no_sensor_data() {
    let ((challenge, data, replayed_frames), served, replayed) = with_device(|addr| {
        let host = UdpSocket::bind(localhost()).unwrap();
        host.connect(addr).unwrap();
        let nonce = 0x0123_4567_89AB_CDEF;
        let captured = hello(nonce, 1);
        host.send(&captured).unwrap();
        let first = frames(&host, Duration::from_millis(60));
        let challenge = first.first().copied();
        let device = challenge.map_or(0, |(s, _)| s.sender);
        // Answer the challenge, then command for 0.3 s, then go silent.
        let mut data = Vec::new();
        for k in 0..30u64 {
            let s = Session {
                sender: nonce,
                peer: device,
                seq: 2 + k,
            };
            let mut out = [0u8; wire::COMMAND_FRAME];
            wire::encode_command(&key(), &s, &Command::default(), k as u32 + 1, &mut out);
            host.send(&out).unwrap();
            data.extend(frames(&host, Duration::from_millis(10)));
        }
        // Past the watchdog: the device unbinds the session.
        frames(&host, Duration::from_millis(200));
        let stranger = UdpSocket::bind(localhost()).unwrap();
        stranger.connect(addr).unwrap();
        stranger.send(&captured).unwrap();
        host.send(&captured).unwrap();
        let mut replayed_frames = frames(&stranger, Duration::from_millis(150));
        replayed_frames.extend(frames(&host, Duration::from_millis(50)));
        (challenge, data, replayed_frames)
    });
    let (s, f) = challenge.expect("the hello was answered");
    assert_eq!(s.peer, 0x0123_4567_89AB_CDEF);
    assert_eq!(
        f,
        SensorFrame {
            seq: f.seq,
            status: STATUS_CHALLENGE,
            ..SensorFrame::default()
        },
        "a challenge carries no data"
    );
    // Answered, the session had its frames, with data.
    assert!(
        data.iter()
            .filter(|(_, f)| f.status & STATUS_CHALLENGE == 0 && f.q != [0.0; 6])
            .count()
            > 10,
        "{} frames",
        data.len()
    );
    // The replay got nothing, and was counted.
    assert!(replayed_frames.is_empty(), "{replayed_frames:?}");
    assert!(served.replayed_hellos >= 2 && replayed >= 2, "{served:?}");
}
