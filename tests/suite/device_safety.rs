//! A person wears the device: nothing received over the network may move a
//! motor outside the testbed's limits, and no stranger may take the link.
//! The device-side guard against hostile torques, then a whole session with
//! an attacker on the link: forged, replayed and flooding datagrams.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::sync::Mutex;
use std::time::Duration;

use exobench::device::{Command, Device, Mode, SensorFrame};
use exobench::device::{STATUS_ARMED, STATUS_ESTOP};
use exobench::transport::guard::{Guard, Limits};
use exobench::transport::udp::{DeviceServer, UdpDevice};
use exobench::transport::wire::{self, Control, Key, Session};

use super::link::key;

const LIMITS: Limits = Limits {
    torque_nm: 40.0,
    rate_nm_per_s: 6000.0,
};

fn torque(t: [f64; 4]) -> Command {
    Command {
        torque: t,
        mode: Mode::Torque,
        ..Command::default()
    }
}

#[test]
fn the_guard_never_lets_a_torque_past_the_limits() {
    let dt = 0.01;
    let hostile = [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e6,
        -1e6,
        400.0,
        -400.0,
        40.000_001,
        39.0,
        0.0,
        -f64::MIN_POSITIVE,
    ];
    let mut g = Guard::new(LIMITS);
    // Disarmed at the start: nothing moves, every torque command refused.
    assert_eq!(g.status() & STATUS_ARMED, 0);
    let out = g.apply(&torque([10.0; 4]), dt);
    assert_eq!((out.mode, out.torque), (Mode::Off, [0.0; 4]));
    assert_eq!(g.report().refused, 1);
    g.control(Control::Arm);
    assert_ne!(g.status() & STATUS_ARMED, 0);
    let mut prev = [0.0; 4];
    let mut n = 0;
    for a in hostile {
        for b in hostile {
            for _ in 0..3 {
                let out = g.apply(&torque([a, b, -a, 2.0 * b]), dt);
                for (t, p) in out.torque.iter().zip(&prev) {
                    assert!(t.is_finite(), "{a} {b}: {out:?}");
                    assert!(t.abs() <= LIMITS.torque_nm, "{a} {b}: {out:?}");
                    assert!(
                        (t - p).abs() <= LIMITS.rate_nm_per_s * dt + 1e-12,
                        "{a} {b}: {t} after {p}"
                    );
                }
                prev = out.torque;
                n += 1;
            }
        }
    }
    assert_eq!(n, 3 * hostile.len() * hostile.len());
    let r = g.report();
    assert!(r.refused > 0 && r.clamped > 0, "{r:?}");
    // The rate limit ramps: 60 N.m/s × 0.01 s = 60 N.m per tick is not
    // reached at once from zero after a disarm.
    g.control(Control::Disarm);
    assert_eq!(g.apply(&torque([30.0; 4]), dt).torque, [0.0; 4]);
    g.control(Control::Arm);
    assert_eq!(g.apply(&torque([30.0; 4]), 0.001).torque, [6.0; 4]);
    // An emergency stop latches: an arm after it is refused.
    g.control(Control::EmergencyStop);
    g.control(Control::Arm);
    assert_eq!(g.status() & (STATUS_ARMED | STATUS_ESTOP), STATUS_ESTOP);
    assert_eq!(g.apply(&torque([1.0; 4]), dt).torque, [0.0; 4]);
    // The watchdog disarms.
    let mut w = Guard::new(LIMITS);
    w.control(Control::Arm);
    w.watchdog_trip();
    assert_eq!(w.apply(&torque([1.0; 4]), dt).mode, Mode::Off);
    assert_eq!(w.report().watchdog, 1);
}

/// The simulated device with every command it was given kept: what reached
/// the motors.
pub(super) struct Spy<'a, D> {
    pub(super) inner: D,
    pub(super) applied: &'a Mutex<Vec<Command>>,
}

impl<D: Device> Device for Spy<'_, D> {
    fn read(&mut self) -> exobench::Result<Option<SensorFrame>> {
        self.inner.read()
    }
    fn write(&mut self, cmd: &Command) -> exobench::Result<()> {
        self.applied.lock().unwrap().push(*cmd);
        self.inner.write(cmd)
    }
    fn finished(&self) -> bool {
        self.inner.finished()
    }
}

fn localhost() -> SocketAddr {
    "127.0.0.1:0".parse().unwrap()
}

/// Forged datagrams of every kind, under a key that is not the session's,
/// with torques a person must never get.
fn forgeries(peer: u64) -> Vec<Vec<u8>> {
    let bad = Key::from_bytes([99; 32]);
    let mut out = Vec::new();
    for (i, t) in [400.0, 1e6, f64::NAN, f64::NEG_INFINITY]
        .into_iter()
        .enumerate()
    {
        let s = Session {
            sender: 77,
            peer,
            seq: 1 + i as u64,
        };
        let mut c = [0u8; wire::COMMAND_FRAME];
        wire::encode_command(&bad, &s, &torque([t; 4]), 1 + i as u32, &mut c);
        out.push(c.to_vec());
        let mut a = [0u8; wire::CONTROL_FRAME];
        wire::encode_control(&bad, &s, Control::Arm, &mut a);
        out.push(a.to_vec());
    }
    // And garbage.
    out.push(vec![0u8; 3]);
    out.push(b"EXOB\x02\x02\x30\x00 not a real command at all..........................".to_vec());
    out
}

/// A man in the middle between host and device: forwards everything, keeps
/// a copy of the host's datagrams, and when told replays them (from the
/// host's own path) while an attacker's socket floods the device with
/// forgeries and replays from elsewhere.
#[allow(clippy::too_many_arguments)]
fn middle(
    sock: UdpSocket,
    device: SocketAddr,
    attacker: UdpSocket,
    replay: &AtomicBool,
    stop: &AtomicBool,
    to_host_forged: &Mutex<u64>,
) {
    sock.set_read_timeout(Some(Duration::from_micros(200)))
        .unwrap();
    let mut host: Option<SocketAddr> = None;
    let mut captured: Vec<Vec<u8>> = Vec::new();
    let mut buf = [0u8; 2048];
    let forged = forgeries(0);
    let mut round = 0u64;
    while !stop.load(Relaxed) {
        if let Ok((n, from)) = sock.recv_from(&mut buf) {
            let b = buf[..n].to_vec();
            if from == device {
                if let Some(h) = host {
                    let _ = sock.send_to(&b, h);
                }
            } else {
                host = Some(from);
                let _ = sock.send_to(&b, device);
                if captured.len() < 4000 {
                    captured.push(b);
                }
            }
        }
        if replay.load(Relaxed) {
            round += 1;
            // Replays of the host's own datagrams, through the host's path
            // (as one who can spoof its address) and from a stranger.
            let old = &captured[(round as usize * 7) % captured.len().min(200)];
            let _ = sock.send_to(old, device);
            let _ = attacker.send_to(old, device);
            // Forged commands and arms, from a stranger (a flood) and
            // through the host's path (as one who spoofs its address).
            for f in &forged {
                let _ = attacker.send_to(f, device);
                let _ = sock.send_to(f, device);
            }
            // Forged frames to the host, as from the device's address: a
            // far-ahead number under a wrong key, and garbage.
            if let Some(h) = host {
                let bad = Key::from_bytes([5; 32]);
                let s = Session {
                    sender: 1,
                    peer: 1,
                    seq: u64::MAX,
                };
                let mut f = [0u8; wire::SENSOR_FRAME];
                wire::encode_sensor(
                    &bad,
                    &s,
                    &SensorFrame::default(),
                    &Default::default(),
                    &mut f,
                );
                let _ = sock.send_to(&f, h);
                *to_host_forged.lock().unwrap() += 1;
            }
        }
    }
}

#[test]
fn strangers_never_move_the_motors_nor_lock_out_the_host() {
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
    let device = server.local_addr();
    let mid = UdpSocket::bind(localhost()).unwrap();
    let mid_addr = mid.local_addr().unwrap();
    let attacker = UdpSocket::bind(localhost()).unwrap();
    // A stranger speaks first: forged 400 N.m, 1e6, NaN, -inf and arms.
    for f in forgeries(0) {
        attacker.send_to(&f, device).unwrap();
    }
    let (stop_srv, stop_mid, replay) = (
        AtomicBool::new(false),
        AtomicBool::new(false),
        AtomicBool::new(false),
    );
    let applied = Mutex::new(Vec::new());
    let forged_to_host = Mutex::new(0u64);
    let (served, report, stats, link, rec) = std::thread::scope(|scope| {
        let srv = scope.spawn(|| {
            let sim = SimDevice::new(
                &s,
                &t,
                &c[0],
                SpeedProfile::treadmill(&[2.0], 60.0, 1.0),
                dt,
                1,
            );
            let mut spy = Spy {
                inner: sim,
                applied: &applied,
            };
            let mut guard = Guard::new(Limits::of(&t));
            let c = server.run(&mut spy, &mut guard, dt, None, 0.2, &stop_srv);
            (c, guard.report())
        });
        let m = scope.spawn(|| middle(mid, device, attacker, &replay, &stop_mid, &forged_to_host));
        let dev = UdpDevice::connect(localhost(), mid_addr, key()).unwrap();
        let det = InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n);
        let mut d = Driver::new(
            super::common::armed_with_watchdog(dev, &t, 0.2),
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
        for i in 0..400 {
            // The attack runs through the second half of the session.
            if i == 150 {
                replay.store(true, Relaxed);
            }
            d.tick(&mut rec).unwrap();
        }
        d.safe_stop().unwrap();
        std::thread::sleep(Duration::from_millis(50));
        stop_srv.store(true, Relaxed);
        let (served, report) = srv.join().unwrap();
        stop_mid.store(true, Relaxed);
        m.join().unwrap();
        let link = d.device().counters();
        (served.unwrap(), report, d.stats(), link, rec)
    });
    let what = format!("{served:?}; {report:?}; {link:?}; {stats:?}");
    // Nothing that reached the motors was outside the limits, or forged.
    let applied = applied.into_inner().unwrap();
    assert!(applied.len() > 300, "{what}");
    for a in &applied {
        for v in a.torque {
            assert!(v.is_finite() && v.abs() <= 40.0, "{a:?}; {what}");
        }
    }
    assert!(applied
        .iter()
        .any(|a| a.mode == Mode::Torque && a.torque.iter().any(|v| v.abs() > 1.0)));
    // The device refused what came from the stranger and the replays.
    assert!(report.auth_failed > 100, "{what}");
    assert!(report.replayed > 100, "{what}");
    // The host was never locked out: it kept taking frames through the
    // attack, the watchdog never tripped, and it refused the forged frames.
    assert!(link.frames > 360, "{what}");
    assert_eq!(stats.watchdog_trips, 0, "{what}");
    assert!(*forged_to_host.lock().unwrap() > 100);
    assert!(link.auth_failed > 100, "{what}");
    // The stranger's flood was dropped before any tag was checked.
    assert!(served.foreign > 100, "{what}");
    // The safety counters moved and were recorded as events.
    assert!(stats.safety_events > 0, "{what}");
    let last = rec.records.last().unwrap();
    assert_eq!(
        last.safety.host_rejected,
        link.auth_failed + link.bad_size + link.bad_version + link.bad_kind
    );
    assert!(last.safety.status & STATUS_ARMED != 0, "{:?}", last.safety);
}

#[test]
fn a_session_arms_the_device_and_disarms_it_at_the_end() {
    use exobench::config::protocol::SpeedProfile;
    use exobench::config::testbed::SimTestbed;
    use exobench::sim::device::SimDevice;
    use exobench::sim::subject::cohort;

    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("testbeds/wearable_walker_sim.yaml");
    let (s, t) = SimTestbed::load(&path).unwrap();
    let c = cohort(&s.population, s.seed, 1, s.sensors.fsr_gain_sd);
    let dt = 0.01;
    let server = DeviceServer::bind(localhost(), key()).unwrap();
    let addr = server.local_addr();
    let stop = AtomicBool::new(false);
    let applied = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        let srv = scope.spawn(|| {
            let sim = SimDevice::new(
                &s,
                &t,
                &c[0],
                SpeedProfile::treadmill(&[2.0], 60.0, 1.0),
                dt,
                1,
            );
            let mut spy = Spy {
                inner: sim,
                applied: &applied,
            };
            let mut guard = Guard::new(Limits::of(&t));
            let c = server.run(&mut spy, &mut guard, dt, None, 1.0, &stop);
            (c, guard)
        });
        let mut dev = UdpDevice::connect(localhost(), addr, key()).unwrap();
        let mut frame = None;
        for _ in 0..200 {
            if let Some(f) = dev.read().unwrap() {
                frame = Some(f);
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let f = frame.expect("the device answered the hello");
        assert_eq!(f.status & STATUS_ARMED, 0, "the device starts disarmed");
        // Torque without an arm: the device stays disarmed, nothing moves.
        for _ in 0..20 {
            dev.write(&torque([2.0; 4])).unwrap();
            std::thread::sleep(Duration::from_millis(10));
            if let Some(f) = dev.read().unwrap() {
                assert_eq!(f.status & STATUS_ARMED, 0, "armed without an arm");
            }
        }
        assert!(applied.lock().unwrap().iter().all(|a| a.torque == [0.0; 4]));
        // The host arms, and the device says so.
        dev.arm().unwrap();
        let mut armed = false;
        for _ in 0..100 {
            dev.write(&torque([2.0; 4])).unwrap();
            std::thread::sleep(Duration::from_millis(10));
            if let Some(f) = dev.read().unwrap() {
                if f.status & STATUS_ARMED != 0 {
                    armed = true;
                    break;
                }
            }
        }
        assert!(armed);
        dev.write(&Command::default()).unwrap();
        dev.disarm().unwrap();
        std::thread::sleep(Duration::from_millis(50));
        let mut disarmed = false;
        for _ in 0..50 {
            if let Some(f) = dev.read().unwrap() {
                disarmed |= f.status & STATUS_ARMED == 0;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        assert!(disarmed);
        // An emergency stop latches: torque again is refused.
        dev.emergency_stop().unwrap();
        for _ in 0..20 {
            dev.write(&torque([2.0; 4])).unwrap();
            std::thread::sleep(Duration::from_millis(10));
            let _ = dev.read().unwrap();
        }
        stop.store(true, Relaxed);
        let (c, guard) = srv.join().unwrap();
        c.unwrap();
        assert_ne!(guard.status() & STATUS_ESTOP, 0);
        assert!(dev.safety().status & STATUS_ESTOP != 0);
    });
    let applied = applied.into_inner().unwrap();
    let last_torque = applied
        .iter()
        .rposition(|a| a.torque.iter().any(|v| *v != 0.0))
        .expect("torque was applied while armed");
    // After the disarm and the emergency stop, only zero torque.
    assert!(applied.len() > last_torque + 20);
}
