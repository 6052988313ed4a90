//! Online training beside the driver: it learns while the subject walks,
//! swaps weights without blocking or allocating in the tick, and postpones
//! a cycle that finds the previous one still running.

use std::path::PathBuf;
use std::sync::atomic::Ordering;

use exobench::config::protocol::SpeedProfile;
use exobench::config::protocol::{ControllerKind, ControllerParams};
use exobench::config::protocol::{OnlineMode, OnlineParams};
use exobench::config::testbed::SimTestbed;
use exobench::control::Controller;
use exobench::device::VirtualClock;
use exobench::driver::Driver;
use exobench::estimate::online::{OnlineEstimator, OnlineNet};
use exobench::phase::InsolePhase;
use exobench::sim::device::SimDevice;
use exobench::sim::subject::cohort;
use exobench::tick::BufferRecorder;

use super::counting::allocs;

const DT: f64 = 0.01;

/// Walks `secs` at `kmh` with `est` as the phase source; with `pace`, the
/// virtual session waits while a cycle trains, as real time would.
fn session(kmh: f64, secs: f64, est: OnlineEstimator, pace: bool) -> (OnlineEstimator, u64, u64) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testbeds/wearable_walker_sim.yaml");
    let (s, t) = SimTestbed::load(&path).unwrap();
    let c = cohort(&s.population, s.seed, 1, s.sensors.fsr_gain_sd);
    let dev = SimDevice::new(
        &s,
        &t,
        &c[0],
        SpeedProfile::treadmill(&[kmh], secs, 2.0),
        DT,
        7,
    );
    let det = InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n);
    let mut d = Driver::new(
        super::common::armed(dev, &t),
        VirtualClock::default(),
        est,
        Controller::new(ControllerParams::of(ControllerKind::None), &t),
        det,
        DT,
    );
    let mut rec = BufferRecorder::with_capacity((secs / DT) as usize + 10);
    let mut ticks = 0;
    let mut tick_allocs = 0;
    loop {
        let before = allocs();
        let more = d.tick(&mut rec).unwrap();
        tick_allocs += allocs() - before;
        if !more {
            break;
        }
        ticks += 1;
        while pace && d.phase_source().is_training() {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }
    (d.into_phase_source(), ticks, tick_allocs)
}

fn contact() -> (f64, f64) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testbeds/wearable_walker.yaml");
    let t = exobench::config::testbed::Testbed::load(&path).unwrap();
    (t.insoles.contact_on_n, t.insoles.contact_off_n)
}

#[test]
fn online_training_learns_while_walking_without_blocking_the_tick() {
    let p = OnlineParams {
        mode: OnlineMode::Lm { epochs: 30 },
        ..OnlineParams::default()
    };
    let est = OnlineEstimator::start(&p, 1.0 / DT, contact(), None);
    let (est, ticks, tick_allocs) = session(2.0, 100.0, est, true);
    let st = est.stats();
    let (cycles, swaps) = (
        st.cycles.load(Ordering::Relaxed),
        st.swaps.load(Ordering::Relaxed),
    );
    assert!(ticks > 9_000);
    assert!(cycles >= 4 && swaps >= 4, "{cycles} cycles, {swaps} swaps");
    assert_eq!(
        st.postponed.load(Ordering::Relaxed),
        0,
        "paced: nothing waits"
    );
    assert_eq!(tick_allocs, 0, "allocations in {ticks} ticks");
    let (wacc, wrmse) = est.scores().windowed();
    let (cacc, _) = est.scores().cumulative();
    assert!(
        wacc > 0.8 && wrmse < 0.6,
        "last 5 s: accuracy {wacc}, rmse {wrmse}"
    );
    assert!(cacc > 0.7, "cumulative accuracy {cacc}");
}

/// The reference's online scheme (one sequential epoch per cycle, as
/// Matlab's `trains` with `learngdm`) against its future work (all data so
/// far, LM), from the same network trained on a first walk. Samples come in
/// time order, so per-sample steps chase the stance of the moment and the
/// network forgets; the LM mode keeps its accuracy.
#[test]
fn sequential_and_lm_online_modes_from_a_trained_network() {
    let est0 = OnlineEstimator::start(
        &OnlineParams {
            mode: OnlineMode::Lm { epochs: 100 },
            ..OnlineParams::default()
        },
        1.0 / DT,
        contact(),
        None,
    );
    let (est0, _, _) = session(2.0, 45.0, est0, true);
    let start: OnlineNet = est0.network().cloned().expect("trained after 45 s");
    let (acc0, _) = est0.scores().windowed();
    assert!(acc0 > 0.8, "first walk: {acc0}");
    drop(est0);
    let mut result = Vec::new();
    for mode in [
        OnlineMode::Sequential,
        OnlineMode::Lm { epochs: 30 },
        OnlineMode::Batch,
    ] {
        let p = OnlineParams {
            mode: mode.clone(),
            ..OnlineParams::default()
        };
        let est = OnlineEstimator::start(&p, 1.0 / DT, contact(), Some(start.clone()));
        assert!(est.trained());
        let (est, ticks, tick_allocs) = session(2.0, 65.0, est, true);
        assert_eq!(tick_allocs, 0, "{mode:?}: allocations in {ticks} ticks");
        assert!(est.stats().cycles.load(Ordering::Relaxed) >= 2, "{mode:?}");
        assert!(est.stats().swaps.load(Ordering::Relaxed) >= 2, "{mode:?}");
        let (acc, rmse) = est.scores().cumulative();
        eprintln!(
            "{mode:?}: cumulative accuracy {acc:.3}, rmse {rmse:.3}; last 5 s {:?}",
            est.scores().windowed()
        );
        assert!(acc.is_finite() && rmse.is_finite());
        result.push(acc);
    }
    assert!(result[1] > 0.8, "LM online: {}", result[1]);
    assert!(
        result[1] > result[0],
        "LM {} vs sequential {}",
        result[1],
        result[0]
    );
}

#[test]
fn busy_cycles_are_postponed_by_a_period() {
    // Unpaced and slow cycles: requests that find the trainer busy wait a period.
    let slow = OnlineParams {
        mode: OnlineMode::Lm { epochs: 1000 },
        period_s: 1.0,
        buffer_s: 5.0,
        history_s: 60.0,
        ..OnlineParams::default()
    };
    let est = OnlineEstimator::start(&slow, 1.0 / DT, contact(), None);
    let (est, _, _) = session(2.0, 60.0, est, false);
    assert!(est.stats().postponed.load(Ordering::Relaxed) > 0);
}

#[test]
fn running_scores_cover_the_last_seconds_and_everything() {
    use exobench::estimate::online::RunningScores;
    let mut r = RunningScores::new(5.0, 600);
    // 10 s at 100 Hz: right for the first 5 s, wrong by 1 after.
    for i in 0..1000 {
        let t = i as f64 / 100.0;
        let est = if t < 5.0 { 1.0 } else { 0.0 };
        r.push(t, est, 1.0);
    }
    let (wa, wr) = r.windowed();
    assert_eq!(wa, 0.0);
    assert!((wr - 1.0).abs() < 1e-12);
    let (ca, cr) = r.cumulative();
    assert!(
        (ca - 0.5).abs() < 1e-12 && (cr - 0.5f64.sqrt()).abs() < 1e-12,
        "{ca} {cr}"
    );
    // A window shorter than its capacity keeps only its seconds.
    let mut r = RunningScores::new(1.0, 600);
    for i in 0..300 {
        r.push(i as f64 / 100.0, if i >= 250 { 1.0 } else { -1.0 }, 1.0);
    }
    let (wa, _) = r.windowed();
    assert!((wa - 0.5).abs() < 0.02, "{wa}");
}

/// A model file drives the Blend controller: the driver loads it as its
/// phase source, and the tick still never allocates.
#[test]
fn a_model_file_feeds_blend_in_the_driver() {
    use exobench::estimate::file::ModelFile;
    use exobench::estimate::{AnyModel, AnyParams, Estimator, LinearParams, ModelPhaseSource};
    // Angles and φ from an unassisted walk, read straight off the device.
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testbeds/wearable_walker_sim.yaml");
    let (s, t) = SimTestbed::load(&path).unwrap();
    let c = cohort(&s.population, s.seed, 1, s.sensors.fsr_gain_sd);
    let mut dev = SimDevice::new(
        &s,
        &t,
        &c[0],
        SpeedProfile::treadmill(&[2.0], 30.0, 2.0),
        DT,
        9,
    );
    let mut det = InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n);
    let mut data = exobench::estimate::Dataset {
        rate_hz: 100.0,
        ..Default::default()
    };
    use exobench::device::Device;
    while !dev.finished() {
        if let Some(f) = dev.read().unwrap() {
            data.x.push(std::array::from_fn(|j| f.q[j].to_degrees()));
            data.y.push(det.update(f.time, &f.fsr).phase);
        }
        dev.write(&exobench::device::Command::default()).unwrap();
    }
    let model = AnyModel::Linear(LinearParams::default().fit(&data).unwrap());
    let dir = super::common::tmp();
    let file = dir.path().join("linear.json");
    ModelFile::new(
        AnyParams::Linear(LinearParams::default()),
        model,
        vec![],
        vec![],
    )
    .write(&file)
    .unwrap();
    let loaded = ModelFile::read(&file).unwrap();

    let dev = SimDevice::new(
        &s,
        &t,
        &c[0],
        SpeedProfile::treadmill(&[2.0], 10.0, 2.0),
        DT,
        10,
    );
    let mut d = Driver::new(
        super::common::armed(dev, &t),
        VirtualClock::default(),
        ModelPhaseSource(loaded.model),
        Controller::new(ControllerParams::of(ControllerKind::Blend), &t),
        InsolePhase::new(t.insoles.contact_on_n, t.insoles.contact_off_n),
        DT,
    );
    let mut rec = BufferRecorder::with_capacity(2000);
    let before = allocs();
    while d.tick(&mut rec).unwrap() {}
    assert_eq!(allocs() - before, 0);
    let est: Vec<f64> = rec.records.iter().map(|r| r.phase_hat).collect();
    assert!(est.iter().all(|p| (-1.0..=1.0).contains(p)));
    // The estimate moves with the gait: it is not a constant.
    let spread =
        est.iter().cloned().fold(f64::MIN, f64::max) - est.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread > 1.0, "φ̂ spread {spread}");
}

/// `f` on the first virtual subject's 70 s at 2 km/h (random stream
/// `stream`), the controller off.
fn at_2kmh<R>(stream: u64, f: impl FnOnce(&exobench::simulate::session::TrialSpec) -> R) -> R {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testbeds/wearable_walker_sim.yaml");
    let (s, t) = SimTestbed::load(&path).unwrap();
    let c = cohort(&s.population, s.seed, 1, s.sensors.fsr_gain_sd);
    f(&exobench::simulate::session::TrialSpec {
        sim: &s,
        testbed: &t,
        subject: &c[0],
        profile: SpeedProfile::treadmill(&[2.0], 70.0, 2.0),
        params: ControllerParams::of(ControllerKind::None),
        stream,
    })
}

#[test]
fn a_synchronous_session_is_the_same_bits_every_run_and_switches_controller() {
    at_2kmh(3, synchronous_session);
}

fn synchronous_session(spec: &exobench::simulate::session::TrialSpec) {
    let p = OnlineParams {
        synchronous: true,
        mode: OnlineMode::Lm { epochs: 20 },
        ..OnlineParams::default()
    };
    let blend = ControllerParams::of(ControllerKind::Blend);
    let run = || exobench::simulate::session::OnlineRun {
        params: p.clone(),
        initial: None,
        unassisted_s: 35.0,
        assist: blend,
        observe: None,
    };
    // The assisted part's ticks go to the recorder, and only they.
    let mut rec = exobench::tick::BufferRecorder::with_capacity(10_000);
    let a = spec.run_online(run(), &mut rec).unwrap();
    let b = spec
        .run_online(run(), &mut exobench::tick::BufferRecorder::with_capacity(0))
        .unwrap();
    assert!(
        (3500..=3501).contains(&rec.records.len()),
        "35 s of 70 at 100 Hz: {}",
        rec.records.len()
    );
    assert!(rec.records[0].frame.time >= 35.0 - 1e-9);
    assert_eq!(a, b, "two runs of one seed differ");
    // Cycles at 20, 40 and 60 s, each swapped in at the next tick.
    assert_eq!((a.cycles, a.swaps, a.postponed), (3, 3, 0), "{a:?}");
    assert_eq!(a.points.len(), 70);
    assert!(!a.points[33].assisted && a.points[36].assisted);
    // Nothing scored before the first network (20 s), everything after.
    assert!(!a.points[18].scored && a.points[21].scored);
    let last = a.points.last().unwrap();
    assert!(
        last.windowed_accuracy > 0.7 && last.cumulative_accuracy > 0.6,
        "{last:?}"
    );
}

/// One subject's 70 s at 2 km/h, Blend from 20 s on, φ̂ from the online
/// network trained with `objective` from the same random start; the
/// assisted ticks.
fn blend_session(
    objective: exobench::config::protocol::Objective,
    observe: Option<Box<dyn exobench::tick::PhaseSource + Send>>,
) -> (exobench::simulate::session::OnlineTrace, BufferRecorder) {
    use exobench::simulate::session::OnlineRun;
    let run = OnlineRun {
        params: OnlineParams {
            synchronous: true,
            period_s: 10.0,
            buffer_s: 10.0,
            epochs: 3,
            objective,
            ..OnlineParams::default()
        },
        initial: None,
        unassisted_s: 20.0,
        assist: ControllerParams::of(ControllerKind::Blend),
        observe,
    };
    let mut rec = BufferRecorder::with_capacity(6000);
    let trace = at_2kmh(5, |spec| spec.run_online(run, &mut rec)).unwrap();
    (trace, rec)
}

/// Mean squared step of φ̂ between ticks within 0.15 s of a change of φ.
fn transition_steps(rec: &BufferRecorder) -> f64 {
    let r = &rec.records;
    let changes: Vec<f64> = r
        .windows(2)
        .filter(|w| w[0].phase != w[1].phase)
        .map(|w| w[1].frame.time)
        .collect();
    let mut sum = 0.0;
    let mut n = 0usize;
    for w in r.windows(2) {
        let t = w[1].frame.time;
        if changes.iter().any(|c| (c - t).abs() <= 0.15) {
            sum += (w[1].phase_hat - w[0].phase_hat).powi(2);
            n += 1;
        }
    }
    sum / n.max(1) as f64
}

/// The transitions objective with weight 0 is the phase objective, to the
/// bit; with weight, the network's φ̂ steps less around transitions, where
/// Blend's torque follows it.
#[test]
fn the_transitions_objective_smooths_the_estimate_around_transitions() {
    use exobench::config::protocol::Objective;
    let (phase, phase_rec) = blend_session(Objective::Phase, None);
    let (zero, zero_rec) = blend_session(
        Objective::Transitions {
            weight: 0.0,
            window_s: 0.15,
        },
        None,
    );
    assert_eq!(phase, zero, "weight 0 changed the training");
    assert_eq!(
        phase_rec
            .records
            .iter()
            .map(|r| r.phase_hat.to_bits())
            .collect::<Vec<_>>(),
        zero_rec
            .records
            .iter()
            .map(|r| r.phase_hat.to_bits())
            .collect::<Vec<_>>()
    );
    let (aware, aware_rec) = blend_session(
        Objective::Transitions {
            weight: 5.0,
            window_s: 0.15,
        },
        None,
    );
    assert_eq!(aware.cycles, phase.cycles);
    let (plain, smooth) = (transition_steps(&phase_rec), transition_steps(&aware_rec));
    eprintln!(
        "mean squared step of φ̂ around transitions: phase {plain:.5}, transitions {smooth:.5}"
    );
    assert!(smooth < plain, "phase {plain}, transitions {smooth}");
}

/// An observing network trains and scores while the controller runs on
/// another source: every assisted tick's φ̂ is that source's.
#[test]
fn an_observing_network_trains_without_driving_the_controller() {
    use exobench::config::protocol::Objective;
    struct Constant;
    impl exobench::tick::PhaseSource for Constant {
        fn estimate(&mut self, _: &exobench::device::SensorFrame) -> f64 {
            0.25
        }
    }
    let (trace, rec) = blend_session(Objective::Phase, Some(Box::new(Constant)));
    assert!(rec.records.len() > 4000);
    assert!(rec.records.iter().all(|r| r.phase_hat == 0.25));
    assert_eq!(trace.cycles, 6, "{trace:?}");
    // The network's scores are its own against the insoles, not those of
    // the constant the controller ran on (right single stance throughout).
    let constant =
        rec.records.iter().filter(|r| r.phase == 1.0).count() as f64 / rec.records.len() as f64;
    let last = trace.points.last().unwrap();
    assert!(
        last.scored && last.cumulative_accuracy > constant + 0.1,
        "{last:?} against {constant}"
    );
}
