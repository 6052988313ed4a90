//! The host-side safety layer, the same whatever the transport: a session
//! starts disarmed and arms only when asked, every stop (the operator, a
//! signal, the watchdog, a device fault) reaches the device as its own
//! emergency stop, torques are finite and clamped, and every event is kept
//! with its tick. On the simulated device in process, then through `drive`
//! on the simulator and over UDP.

use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use exobench::config::protocol::{ControllerKind, ControllerParams, SpeedProfile};
use exobench::config::testbed::{SimTestbed, Testbed};
use exobench::control::{Controller, InsolePhaseSource};
use exobench::device::{Command, Device, Mode, SensorFrame, VirtualClock, STATUS_FAULT};
use exobench::driver::safety::{
    Arming, EventKind, Operator, Safety, SafetyConfig, State, StopCause,
};
use exobench::driver::{Driver, SessionEnd};
use exobench::phase::InsolePhase;
use exobench::sim::device::SimDevice;
use exobench::sim::subject::{cohort, Subject};
use exobench::tick::BufferRecorder;

fn setup() -> (SimTestbed, Testbed, Vec<Subject>) {
    let (s, t) = SimTestbed::load(
        &std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("testbeds/wearable_walker_sim.yaml"),
    )
    .unwrap();
    let c = cohort(&s.population, s.seed, 1, s.sensors.fsr_gain_sd);
    (s, t, c)
}

/// What the device was told, beside what it was sent.
#[derive(Debug, Default)]
struct Told {
    writes: Vec<Command>,
    arms: u64,
    disarms: u64,
    estops: u64,
}

/// The simulated device, with faults to inject by read number: silence, a
/// frame that is not finite, the fault flag.
struct Scripted {
    inner: SimDevice,
    reads: u64,
    silent: std::ops::Range<u64>,
    nan: std::ops::Range<u64>,
    fault: std::ops::Range<u64>,
    told: Arc<Mutex<Told>>,
}

impl Device for Scripted {
    fn read(&mut self) -> exobench::Result<Option<SensorFrame>> {
        let n = self.reads;
        self.reads += 1;
        let f = self.inner.read()?;
        if self.silent.contains(&n) {
            return Ok(None);
        }
        Ok(f.map(|mut f| {
            if self.nan.contains(&n) {
                f.q[1] = f64::NAN;
            }
            if self.fault.contains(&n) {
                f.status |= STATUS_FAULT;
            }
            f
        }))
    }
    fn write(&mut self, cmd: &Command) -> exobench::Result<()> {
        self.told.lock().unwrap().writes.push(*cmd);
        self.inner.write(cmd)
    }
    fn finished(&self) -> bool {
        self.inner.finished()
    }
    fn arm(&mut self) -> exobench::Result<()> {
        self.told.lock().unwrap().arms += 1;
        Ok(())
    }
    fn disarm(&mut self) -> exobench::Result<()> {
        self.told.lock().unwrap().disarms += 1;
        Ok(())
    }
    fn emergency_stop(&mut self) -> exobench::Result<()> {
        self.told.lock().unwrap().estops += 1;
        self.write(&Command::default())
    }
}

type Run = (
    Driver<Scripted, VirtualClock, InsolePhaseSource>,
    Arc<Mutex<Told>>,
    Arc<Operator>,
);

fn driver(config: impl Fn(SafetyConfig) -> SafetyConfig, script: impl Fn(&mut Scripted)) -> Run {
    let (s, t, c) = setup();
    let dt = 0.01;
    let told = Arc::new(Mutex::new(Told::default()));
    let mut dev = Scripted {
        inner: SimDevice::new(
            &s,
            &t,
            &c[0],
            SpeedProfile::treadmill(&[3.0], 10.0, 0.5),
            dt,
            1,
        ),
        reads: 0,
        silent: 0..0,
        nan: 0..0,
        fault: 0..0,
        told: told.clone(),
    };
    script(&mut dev);
    let safety = Safety::new(dev, config(SafetyConfig::of(&t)));
    let operator = safety.operator();
    let det = InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n);
    let d = Driver::new(
        safety,
        VirtualClock::default(),
        InsolePhaseSource(det),
        Controller::new(ControllerParams::of(ControllerKind::Fsm), &t),
        det,
        dt,
    );
    (d, told, operator)
}

fn ticks(d: &mut Driver<Scripted, VirtualClock, InsolePhaseSource>, n: usize) -> BufferRecorder {
    let mut rec = BufferRecorder::with_capacity(n);
    for _ in 0..n {
        d.tick(&mut rec).unwrap();
    }
    rec
}

fn moved(c: &Command) -> bool {
    c.mode != Mode::Off || c.torque != [0.0; 4]
}

#[test]
fn a_session_starts_disarmed_and_arms_only_when_the_operator_asks() {
    let (mut d, told, operator) = driver(|c| c, |_| {});
    assert_eq!(d.safety().config().arming, Arming::Operator);
    let r = ticks(&mut d, 100);
    // 1 s of walking: the controller ran, nothing moved.
    assert!(r.records.iter().all(|x| x.mode == Mode::Off));
    assert!(r.records.iter().all(|x| x.control.torque == [0.0; 4]));
    assert!(!told.lock().unwrap().writes.iter().any(moved));
    assert_eq!(told.lock().unwrap().arms, 0);
    assert_eq!(d.safety().state(), State::Disarmed);
    assert_eq!(d.stats().unarmed_ticks, 100);
    operator.arm();
    let r = ticks(&mut d, 100);
    assert_eq!(d.safety().state(), State::Armed);
    assert_eq!(told.lock().unwrap().arms, 1, "the device was armed once");
    assert_eq!(r.records[0].mode, Mode::Torque, "armed at the next tick");
    // Torque ramps up from zero within the rate limit.
    let t = setup().1;
    let step = t.actuation.torque_rate_limit_nm_per_s * 0.01 + 1e-9;
    assert!(r.records[0].control.torque.iter().all(|v| v.abs() <= step));
    assert!(r
        .records
        .iter()
        .any(|x| x.control.torque.iter().any(|v| v.abs() > 1.0)));
    let e = d.safety().events();
    assert_eq!(e.len(), 1, "{e:?}");
    assert_eq!((e[0].tick, e[0].kind), (100, EventKind::Armed));
    // The arm is in the tick's safety counters, so the recording has it.
    assert!(r.records[0].safety_event);
    assert_eq!(r.records[0].safety.host_state, State::Armed.code());
}

#[test]
fn an_arm_before_any_good_frame_or_in_a_stop_is_refused() {
    let (mut d, told, operator) = driver(|c| c.with_watchdog(f64::INFINITY), |s| s.silent = 0..5);
    operator.arm();
    ticks(&mut d, 3);
    assert_eq!(d.safety().state(), State::Disarmed);
    assert_eq!(d.safety().counts().arm_refused, 1);
    operator.stop();
    ticks(&mut d, 10);
    assert_eq!(d.safety().state(), State::Stopped);
    assert_eq!(told.lock().unwrap().estops, 1);
    operator.arm();
    ticks(&mut d, 10);
    assert_eq!(d.safety().state(), State::Stopped, "a stop stays latched");
    assert_eq!(d.safety().counts().arm_refused, 2);
    // The operator's reset, then an arm: torque again.
    d.reset_fault();
    let r = ticks(&mut d, 50);
    assert_eq!(d.safety().state(), State::Armed);
    assert!(r.records.iter().any(|x| x.mode == Mode::Torque));
    let kinds: Vec<EventKind> = d.safety().events().iter().map(|e| e.kind).collect();
    assert_eq!(
        kinds,
        [
            EventKind::ArmRefused,
            EventKind::Stopped(StopCause::Operator),
            EventKind::ArmRefused,
            EventKind::Reset,
            EventKind::Armed
        ]
    );
}

/// Channels from a replay, not on a bench: the operator's every arm is
/// refused, each an event that says why, and no torque goes out.
#[test]
fn with_channels_from_a_replay_an_arm_off_the_bench_is_refused() {
    let bench_only = |c: SafetyConfig| SafetyConfig {
        bench_only: true,
        ..c
    };
    let (mut d, _told, operator) = driver(bench_only, |_| {});
    ticks(&mut d, 5);
    for _ in 0..2 {
        operator.arm();
        let r = ticks(&mut d, 20);
        assert_eq!(d.safety().state(), State::Disarmed);
        assert!(r.records.iter().all(|x| x.mode != Mode::Torque));
    }
    assert_eq!(d.safety().counts().arm_refused, 2);
    let said: Vec<String> = d.safety().events().iter().map(|e| e.to_string()).collect();
    assert_eq!(said.len(), 2, "{said:?}");
    assert!(
        said.iter().all(|e| e.contains(
            "arm refused: channels come from a replay, and the session is not on a bench"
        )),
        "{said:?}"
    );
}

#[test]
fn the_watchdog_a_device_fault_and_a_signal_each_send_the_emergency_stop() {
    // The watchdog: frames stop at read 50 for 30 reads.
    let (mut d, told, _) = driver(SafetyConfig::armed_at_start, |s| s.silent = 50..80);
    let r = ticks(&mut d, 100);
    let e = d.safety().events();
    assert_eq!(
        e.last().unwrap().kind,
        EventKind::Stopped(StopCause::Watchdog)
    );
    // 50 ms of the testbed's watchdog at 100 Hz: the sixth silent tick.
    assert_eq!(e.last().unwrap().tick, 55, "{e:?}");
    assert_eq!(told.lock().unwrap().estops, 1);
    assert!(r.records[55..].iter().all(|x| x.mode == Mode::Off));
    assert!(
        r.records[80..].iter().all(|x| x.control.torque == [0.0; 4]),
        "frames came back, the stop stays"
    );
    assert_eq!(d.stats().watchdog_trips, 1);

    // A device fault: at once, with its status.
    let (mut d, told, _) = driver(SafetyConfig::armed_at_start, |s| s.fault = 30..31);
    let r = ticks(&mut d, 60);
    let e = d.safety().events();
    assert_eq!(
        e.last().unwrap().kind,
        EventKind::Stopped(StopCause::DeviceFault(STATUS_FAULT))
    );
    assert_eq!(e.last().unwrap().tick, 30);
    assert_eq!(r.records[30].mode, Mode::Off);
    assert_eq!(told.lock().unwrap().estops, 1);
    assert_eq!(d.stats().device_faults, 1);

    // A signal: the session's stop flag, then the ordinary end.
    let (mut d, told, _) = driver(SafetyConfig::armed_at_start, |_| {});
    let mut rec = BufferRecorder::with_capacity(100);
    ticks(&mut d, 40);
    let end = d
        .run_session(&mut rec, None, &AtomicBool::new(true))
        .unwrap();
    assert_eq!(end, SessionEnd::Stopped);
    let told = told.lock().unwrap();
    assert_eq!((told.estops, told.disarms), (1, 1));
    assert!(!moved(told.writes.last().unwrap()));
    assert_eq!(
        d.safety().events().last().unwrap().kind,
        EventKind::Stopped(StopCause::Signal)
    );
}

#[test]
fn a_frame_that_is_not_finite_is_not_taken_and_the_watchdog_counts_on() {
    let (mut d, told, _) = driver(SafetyConfig::armed_at_start, |s| s.nan = 20..40);
    let r = ticks(&mut d, 60);
    assert_eq!(
        d.safety().counts().bad_frames,
        20,
        "every one, in the stop too"
    );
    assert!(r.records[20..40].iter().all(|x| !x.fresh));
    assert!(r.records.iter().all(|x| x.frame.q[1].is_finite()));
    let kinds: Vec<EventKind> = d.safety().events().iter().map(|e| e.kind).collect();
    assert_eq!(
        kinds,
        [
            EventKind::Armed,
            EventKind::BadFrame,
            EventKind::Stopped(StopCause::Watchdog)
        ]
    );
    assert_eq!(told.lock().unwrap().estops, 1);
}

/// A device that takes every command as it is, to show what the layer
/// lets through.
struct Raw {
    sent: Vec<Command>,
    frame: SensorFrame,
}

impl Device for Raw {
    fn read(&mut self) -> exobench::Result<Option<SensorFrame>> {
        self.frame.seq += 1;
        Ok(Some(self.frame))
    }
    fn write(&mut self, cmd: &Command) -> exobench::Result<()> {
        self.sent.push(*cmd);
        Ok(())
    }
    fn finished(&self) -> bool {
        false
    }
}

#[test]
fn torques_are_finite_and_within_the_torque_and_rate_limits_whatever_is_asked() {
    let t = setup().1;
    // A tenth of the testbed's rate limit, so that the rate clamp acts
    // within a tick's torque limit.
    let config = SafetyConfig {
        rate_nm_per_s: 600.0,
        ..SafetyConfig::of(&t).armed_at_start()
    };
    let mut s = Safety::new(
        Raw {
            sent: Vec::new(),
            frame: SensorFrame::default(),
        },
        config,
    );
    let dt = 0.01;
    let step = 6.0;
    let limit = t.actuation.torque_limit_nm;
    let asked = [
        [1e6, -1e6, 0.0, 400.0],
        [f64::NAN, 1.0, 1.0, 1.0],
        [f64::INFINITY, 1.0, 1.0, 1.0],
        [39.0, -39.0, 5.0, -5.0],
        [39.0, -39.0, 5.0, -5.0],
        [39.0, -39.0, 5.0, -5.0],
        [39.0, -39.0, 5.0, -5.0],
        [39.0, -39.0, 5.0, -5.0],
        [39.0, -39.0, 5.0, -5.0],
        [39.0, -39.0, 5.0, -5.0],
        [39.0, -39.0, 5.0, -5.0],
        [0.0; 4],
    ];
    let mut prev = [0.0; 4];
    for (i, a) in asked.iter().enumerate() {
        let tick = i as u64;
        assert!(s.read(tick as f64 * dt, tick).unwrap().is_some());
        let cmd = Command {
            seq: tick,
            torque: *a,
            mode: Mode::Torque,
            ..Command::default()
        };
        let out = s.write(&cmd, dt, tick as f64 * dt, tick).unwrap();
        for (k, v) in out.torque.iter().enumerate() {
            assert!(v.is_finite() && v.abs() <= limit, "{out:?}");
            assert!((v - prev[k]).abs() <= step + 1e-9, "tick {i}: {out:?}");
        }
        prev = out.torque;
    }
    let sent = &s.device().sent;
    assert_eq!(sent.len(), asked.len());
    assert_eq!(sent[1].torque, [0.0; 4], "not finite: zero on every joint");
    // 39 N.m is reached after the ramp, and held.
    assert_eq!(sent[10].torque, [39.0, -39.0, 5.0, -5.0]);
    let c = s.counts();
    assert_eq!((c.non_finite, c.clamped), (2, 8), "{c:?}");
    let kinds: Vec<EventKind> = s.events().iter().map(|e| e.kind).collect();
    // Runs: the first command's, the ramp after the refusals, the ramp down.
    assert_eq!(
        kinds,
        [
            EventKind::Armed,
            EventKind::Clamped(0b1011),
            EventKind::NonFinite(0b0001),
            EventKind::Clamped(0b0011),
            EventKind::Clamped(0b0011),
        ],
        "{:?}",
        s.events()
    );
    let shown: Vec<String> = s.events().iter().map(|e| e.to_string()).collect();
    assert!(
        shown[2].contains("tick 1") && shown[2].contains("l_hip"),
        "{shown:?}"
    );
}

/// `drive` on the simulated device in real time: without `--arm` nothing
/// moves until the operator arms; the operator's stop is the device's
/// emergency stop; the events are in the report.
#[test]
fn drive_on_the_simulator_waits_for_the_operator() {
    use exobench::session::{drive, DriveOptions, Source};
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = super::common::tmp();
    let operator = Arc::new(Operator::default());
    let options = |record: &str, arm: bool| DriveOptions {
        controller: Some(ControllerKind::Fsm),
        duration: Some(1.5),
        arm,
        operator: Some(operator.clone()),
        ..DriveOptions::new(
            Source::Sim {
                testbed: root.join("testbeds/wearable_walker_sim.yaml"),
                subject: 1,
                speed_kmh: 3.0,
                fast: false,
            },
            root.join("testbeds/wearable_walker.yaml"),
            dir.path().join(record),
        )
    };
    let report = std::thread::scope(|scope| {
        let op = operator.clone();
        scope.spawn(move || {
            std::thread::sleep(Duration::from_millis(500));
            op.arm();
            std::thread::sleep(Duration::from_millis(500));
            op.stop();
        });
        drive(&options("op.mcap", false), &AtomicBool::new(false)).unwrap()
    });
    let kinds: Vec<EventKind> = report.safety_events.iter().map(|e| e.kind).collect();
    assert_eq!(
        kinds,
        [EventKind::Armed, EventKind::Stopped(StopCause::Operator)],
        "{:?}",
        report.safety_events
    );
    let (armed, stopped) = (report.safety_events[0].tick, report.safety_events[1].tick);
    assert!((35..=70).contains(&armed), "armed at tick {armed}");
    assert!((80..=120).contains(&stopped), "stopped at tick {stopped}");
    let r = exobench::replay::ReplayDevice::open(&dir.path().join("op.mcap")).unwrap();
    for (i, t) in r.ticks().iter().enumerate() {
        let on = t.mode == Some(Mode::Torque);
        assert_eq!(
            on,
            (armed as usize..stopped as usize).contains(&i),
            "tick {i}"
        );
    }
    // Its replay re-enacts the operator: armed and stopped at the same
    // ticks, every command the recorded one.
    let replayed = DriveOptions {
        arm: true,
        ..DriveOptions::new(
            Source::Replay(dir.path().join("op.mcap")),
            root.join("testbeds/wearable_walker.yaml"),
            dir.path().join("op_replayed.mcap"),
        )
    };
    let again = drive(&replayed, &AtomicBool::new(false)).unwrap();
    let comparison = again.replay.unwrap();
    assert!(comparison.identical(), "{:?}", comparison.first);
    let ticks: Vec<(EventKind, u64)> = again
        .safety_events
        .iter()
        .map(|e| (e.kind, e.tick))
        .collect();
    assert_eq!(
        ticks,
        [
            (EventKind::Armed, armed),
            (EventKind::Stopped(StopCause::Operator), stopped)
        ]
    );
    // With the arm given at the start: torque from the first frame.
    let report = drive(&options("armed.mcap", true), &AtomicBool::new(false)).unwrap();
    assert_eq!(report.safety_events[0].tick, 0);
    assert_eq!(report.safety.armed, 1);
}

/// `drive` over UDP against the device served as `device-sim` serves it:
/// disarmed until the operator arms (the device sees no arm and no torque),
/// then the operator's stop reaches the device as its latched emergency
/// stop, and a signal's likewise.
#[test]
fn drive_over_udp_arms_the_device_only_when_asked_and_stops_it() {
    use exobench::device::{STATUS_ARMED, STATUS_ESTOP};
    use exobench::session::{drive, DriveOptions, Source};
    use exobench::transport::guard::{Guard, Limits};
    use exobench::transport::udp::DeviceServer;
    use std::sync::atomic::Ordering::Relaxed;

    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let (s, t, c) = setup();
    let dir = super::common::tmp();
    let keyfile = super::link::key_file(dir.path());
    let session = |name: &str, stop_after: Option<Duration>, arm_after: Option<Duration>| {
        let server =
            DeviceServer::bind("127.0.0.1:0".parse().unwrap(), super::link::key()).unwrap();
        let addr = server.local_addr();
        let served_stop = AtomicBool::new(false);
        let signal = AtomicBool::new(false);
        let operator = Arc::new(Operator::default());
        let applied = Mutex::new(Vec::<Command>::new());
        let (report, guard) = std::thread::scope(|scope| {
            let srv = scope.spawn(|| {
                let mut sim = super::device_safety::Spy {
                    inner: SimDevice::new(
                        &s,
                        &t,
                        &c[0],
                        SpeedProfile::treadmill(&[3.0], 60.0, 1.0),
                        0.01,
                        1,
                    ),
                    applied: &applied,
                };
                let mut guard = Guard::new(Limits::of(&t));
                server
                    .run(&mut sim, &mut guard, 0.01, None, 0.5, &served_stop)
                    .unwrap();
                guard
            });
            let op = operator.clone();
            let signal = &signal;
            scope.spawn(move || {
                if let Some(a) = arm_after {
                    std::thread::sleep(a);
                    op.arm();
                }
                if let Some(s) = stop_after {
                    std::thread::sleep(s);
                    signal.store(true, Relaxed);
                }
            });
            let report = drive(
                &DriveOptions {
                    controller: Some(ControllerKind::Fsm),
                    duration: Some(2.0),
                    secret: Some(keyfile.clone()),
                    operator: Some(operator.clone()),
                    ..DriveOptions::new(
                        Source::Device(Some(format!("udp:{addr}"))),
                        root.join("testbeds/wearable_walker.yaml"),
                        dir.path().join(name),
                    )
                },
                signal,
            )
            .unwrap();
            std::thread::sleep(Duration::from_millis(100));
            served_stop.store(true, Relaxed);
            (report, srv.join().unwrap())
        });
        (report, guard, applied.into_inner().unwrap())
    };

    // Never armed: the device never armed, no torque reached the motors.
    let (report, guard, applied) = session("never.mcap", None, None);
    assert_eq!(report.safety.armed, 0);
    // Once a tick, though a tick waits for a late frame with more reads.
    assert_eq!(report.safety.unarmed_ticks, report.stats.ticks);
    assert!(applied.len() > 100);
    assert!(applied.iter().all(|a| !moved(a)), "torque without an arm");
    assert_eq!(guard.status() & (STATUS_ARMED | STATUS_ESTOP), 0);

    // Armed by the operator after 0.5 s, then a signal 0.7 s later: the
    // device armed, took torque, and latched its emergency stop.
    let (report, guard, applied) = session(
        "armed.mcap",
        Some(Duration::from_millis(700)),
        Some(Duration::from_millis(500)),
    );
    assert_eq!(report.end, SessionEnd::Stopped);
    let kinds: Vec<EventKind> = report.safety_events.iter().map(|e| e.kind).collect();
    assert_eq!(
        kinds,
        [EventKind::Armed, EventKind::Stopped(StopCause::Signal)],
        "{:?}",
        report.safety_events
    );
    let first = applied.iter().position(moved).expect("torque once armed");
    assert!(
        first > 30,
        "torque at the device's tick {first}, before the arm"
    );
    assert_ne!(
        guard.status() & STATUS_ESTOP,
        0,
        "the device's stop latched"
    );
    let last = applied.iter().rposition(moved).unwrap();
    assert!(applied.len() > last + 5, "zero torque after the stop");
}
