//! The driver: allocation-free ticks, determinism, and plausible coupling.

use std::path::PathBuf;

use exobench::config::protocol::SpeedProfile;
use exobench::config::protocol::{ControllerKind, ControllerParams};
use exobench::config::testbed::{SimTestbed, Testbed};
use exobench::control::{Controller, InsolePhaseSource};
use exobench::device::VirtualClock;
use exobench::driver::Driver;
use exobench::phase::InsolePhase;
use exobench::sim::device::SimDevice;
use exobench::sim::subject::{cohort, Subject};
use exobench::simulate::session::TrialSpec;
use exobench::tick::{BufferRecorder, TickRecord};

use super::counting::allocs;

fn setup() -> (SimTestbed, Testbed, Vec<Subject>) {
    let (s, t) = SimTestbed::load(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testbeds/wearable_walker_sim.yaml"),
    )
    .unwrap();
    let c = cohort(&s.population, s.seed, 3, s.sensors.fsr_gain_sd);
    (s, t, c)
}

type SimDriver = Driver<SimDevice, VirtualClock, InsolePhaseSource>;

/// A driver with the simulated device: `kmh` on the treadmill for `secs`, ticking every `dt`.
fn driver(
    s: &SimTestbed,
    t: &Testbed,
    subject: &Subject,
    kind: ControllerKind,
    kmh: f64,
    secs: f64,
    dt: f64,
) -> SimDriver {
    let dev = SimDevice::new(
        s,
        t,
        subject,
        SpeedProfile::treadmill(&[kmh], secs, 2.0),
        dt,
        1,
    );
    let det = InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n);
    Driver::new(
        super::common::armed(dev, t),
        VirtualClock::default(),
        InsolePhaseSource(det),
        Controller::new(ControllerParams::of(kind), t),
        det,
        dt,
    )
}

#[test]
fn the_tick_never_allocates() {
    let (s, t, c) = setup();
    for kind in [
        ControllerKind::None,
        ControllerKind::Fsm,
        ControllerKind::Sfsm,
        ControllerKind::Blend,
    ] {
        let mut d = driver(&s, &t, &c[0], kind, 3.5, 5.0, 0.001);
        let mut rec = BufferRecorder::with_capacity(6000);
        let before = allocs();
        let mut ticks = 0;
        while d.tick(&mut rec).unwrap() {
            ticks += 1;
        }
        assert_eq!(
            allocs() - before,
            0,
            "{kind:?}: allocations in {ticks} ticks"
        );
        assert!(ticks >= 5000);
    }
}

fn run(kind: ControllerKind, kmh: f64, secs: f64, subject: usize) -> Vec<TickRecord> {
    let (s, t, c) = setup();
    let spec = TrialSpec {
        sim: &s,
        testbed: &t,
        subject: &c[subject],
        profile: SpeedProfile::treadmill(&[kmh], secs, 2.0),
        params: ControllerParams::of(kind),
        stream: 3,
    };
    let mut rec = BufferRecorder::with_capacity((secs * 1000.0) as usize + 10);
    spec.run(&mut rec).unwrap();
    rec.records
}

#[test]
fn runs_are_deterministic() {
    let a = run(ControllerKind::Blend, 2.0, 3.0, 1);
    let b = run(ControllerKind::Blend, 2.0, 3.0, 1);
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        assert_eq!(x, y, "tick {i} differs");
    }
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (s / n as f64).sqrt()
}

/// Peak torque rate (N.m/s) at the 100 Hz control and log rate within ±150 ms of a phase transition.
fn transition_jerk_peak(r: &[TickRecord]) -> f64 {
    let mut peak: f64 = 0.0;
    for i in 1..r.len() {
        let near = (i.saturating_sub(15)..(i + 15).min(r.len()))
            .any(|k| k > 0 && r[k].phase != r[k - 1].phase);
        if near {
            for j in 0..4 {
                peak =
                    peak.max(((r[i].control.torque[j] - r[i - 1].control.torque[j]) / 0.01).abs());
            }
        }
    }
    peak
}

/// Interaction forces are tens of newtons, assistance lowers them, and the
/// smoothed switch has smaller torque transients than the instant one.
#[test]
fn controllers_differ_measurably() {
    let secs = 20.0;
    let force = |r: &[TickRecord]| {
        (0..4)
            .map(|c| rms(r.iter().map(|x| x.frame.wrench[c][0])))
            .collect::<Vec<_>>()
    };
    let none = run(ControllerKind::None, 1.0, secs, 0);
    let fsm = run(ControllerKind::Fsm, 1.0, secs, 0);
    let sfsm = run(ControllerKind::Sfsm, 1.0, secs, 0);
    let blend = run(ControllerKind::Blend, 1.0, secs, 0);
    for (name, r) in [
        ("none", &none),
        ("fsm", &fsm),
        ("sfsm", &sfsm),
        ("blend", &blend),
    ] {
        for f in force(r) {
            assert!(f > 3.0 && f < 200.0, "{name}: cuff force rms {f} N");
        }
    }
    // The README's figures (run with --nocapture to see them).
    for (name, r) in [
        ("none", &none),
        ("fsm", &fsm),
        ("sfsm", &sfsm),
        ("blend", &blend),
    ] {
        eprintln!(
            "{name}: cuff force rms {:.0?} N, transition peak torque rate {:.0} N.m/s",
            force(r),
            transition_jerk_peak(r)
        );
    }
    let total = |r: &[TickRecord]| force(r).iter().sum::<f64>();
    assert!(
        total(&blend) < 0.8 * total(&none),
        "assistance lowers interaction: {} vs {}",
        total(&blend),
        total(&none)
    );
    assert!(total(&fsm) < total(&none));
    let (jf, js) = (transition_jerk_peak(&fsm), transition_jerk_peak(&sfsm));
    assert!(js < 0.6 * jf, "sFSM transition jerk {js} vs FSM {jf}");
}

/// The assisted gait differs from the unassisted one: carrying the whole
/// exoskeleton deflects the wearer's joints more than carrying a residual.
#[test]
fn assistance_changes_the_gait() {
    let (s, t, c) = setup();
    let mean_deflection = |kind| {
        let mut d = driver(&s, &t, &c[0], kind, 2.0, 15.0, 0.01);
        let mut rec = BufferRecorder::with_capacity(0);
        let (mut sum, mut n) = (0.0, 0);
        while d.tick(&mut rec).unwrap() {
            sum += d
                .device()
                .truth()
                .deflection
                .iter()
                .map(|x| x.abs())
                .sum::<f64>();
            n += 1;
        }
        (sum / n as f64).to_degrees()
    };
    let (none, blend) = (
        mean_deflection(ControllerKind::None),
        mean_deflection(ControllerKind::Blend),
    );
    assert!(
        none > 1.5 * blend && none > 0.5 && none < 10.0,
        "deflection {none}° unassisted, {blend}° with Blend"
    );
}

/// The simulated device with its sensor frames lost for a range of ticks.
struct Silent {
    inner: SimDevice,
    reads: u64,
    silent: std::ops::Range<u64>,
}

impl exobench::device::Device for Silent {
    fn read(&mut self) -> exobench::error::Result<Option<exobench::device::SensorFrame>> {
        let f = self.inner.read()?;
        self.reads += 1;
        Ok(if self.silent.contains(&(self.reads - 1)) {
            None
        } else {
            f
        })
    }
    fn write(&mut self, cmd: &exobench::device::Command) -> exobench::error::Result<()> {
        self.inner.write(cmd)
    }
    fn finished(&self) -> bool {
        self.inner.finished()
    }
}

#[test]
fn the_watchdog_trips_on_silence_and_holds_zero_torque_until_reset() {
    let (s, t, c) = setup();
    let dt = 0.01;
    let dev = Silent {
        inner: SimDevice::new(
            &s,
            &t,
            &c[0],
            SpeedProfile::treadmill(&[3.0], 5.0, 0.5),
            dt,
            1,
        ),
        reads: 0,
        silent: 100..130,
    };
    let det = InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n);
    let mut d = Driver::new(
        super::common::armed_with_watchdog(dev, &t, 0.105),
        VirtualClock::default(),
        InsolePhaseSource(det),
        Controller::new(ControllerParams::of(ControllerKind::Fsm), &t),
        det,
        dt,
    );
    let mut rec = BufferRecorder::with_capacity(1000);
    for _ in 0..200 {
        d.tick(&mut rec).unwrap();
    }
    assert!(d.faulted());
    let st = d.stats();
    // The last frame came at tick 99: 0.11 s of silence by tick 110.
    assert_eq!((st.watchdog_trips, st.fault_ticks), (1, 90), "{st:?}");
    let r = &rec.records;
    assert!(r[..110].iter().any(|x| x.control.torque != [0.0; 4]));
    for x in &r[110..200] {
        assert_eq!(
            x.control.torque, [0.0; 4],
            "tick {} (frames resumed at 130)",
            x.tick
        );
    }
    d.reset_fault();
    for _ in 0..100 {
        d.tick(&mut rec).unwrap();
    }
    assert!(!d.faulted());
    let r = &rec.records;
    // Torque again, ramping up from zero within the rate limit.
    let limit = t.actuation.torque_rate_limit_nm_per_s * dt + 1e-9;
    for k in 0..4 {
        assert!(
            r[200].control.torque[k].abs() <= limit,
            "{:?}",
            r[200].control
        );
    }
    assert!(r[200..].iter().any(|x| x.control.torque != [0.0; 4]));
    assert_eq!(d.stats().watchdog_trips, 1);
}

/// `drive --sim` in real time for half a second with `rt`, run from the
/// checkout.
fn real_time_session(rt: &[&str]) -> std::process::Output {
    let dir = super::common::tmp();
    std::process::Command::new(env!("CARGO_BIN_EXE_exobench"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["drive", "--sim", "--arm", "--no-panel", "--duration", "0.5"])
        .arg("--record")
        .arg(dir.path().join("rt.mcap"))
        .args(rt)
        .output()
        .unwrap()
}

#[test]
fn a_real_time_provision_refused_is_reported_and_fatal_only_when_required() {
    // No CPU 4095 on any machine this runs on: the affinity is refused.
    let out = real_time_session(&["--cpu", "4095"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("drive: real time: CPU affinity 4095 for 1 threads: refused"),
        "{err}"
    );
    let out = real_time_session(&["--cpu", "4095", "--require-rt"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("real time: CPU affinity 4095 for 1 threads:"),
        "{err}"
    );
    // CPU 0 exists everywhere: applied. The session prints its timing.
    let out = real_time_session(&["--cpu", "0"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("CPU affinity 0 for 1 threads: applied"),
        "{err}"
    );
    assert!(err.contains("drive: period error p50"), "{err}");
}
