use exobench::format::{GaitEvent, GaitEvents};
use exobench::names::pi as pin;
use exobench::pi::gait::{gait_pi, Cadence, GaitPhaseDuration, Pairing, StrideTime};
use exobench::pi::{Indicator, PiFile, PiValue};
use std::path::PathBuf;

use super::common::{assert_close, shared_data};

fn vector(v: &PiValue) -> (&[String], &[f64]) {
    match v {
        PiValue::Vector(v) => (&v.label, &v.value),
        other => panic!("expected a vector, got {other:?}"),
    }
}

#[test]
fn reproduces_upstream_gait_phase_duration_and_cadence() {
    let Some(data) = shared_data() else { return };
    let dir = data.join("eurobench/rrd_pi_slope/test");
    let (ev, _) = GaitEvents::read(
        &dir.join("input/subject_00_cond_5_run_00_gaitEvents.yaml"),
        None,
    )
    .unwrap();

    let got = gait_pi(pin::GAIT_PHASE_DURATION, &ev, Pairing::Upstream).unwrap();
    let want = PiFile::read(&dir.join("output/pi_gait_phase_duration.yaml")).unwrap();
    let (gl, gv) = vector(&got);
    let (wl, wv) = vector(&want.value);
    assert_eq!(gl, wl, "labels as upstream");
    for ((l, g), w) in gl.iter().zip(gv).zip(wv) {
        assert_close(*g, *w, 0.1, l);
    }

    let got = gait_pi(pin::CADENCE, &ev, Pairing::Upstream).unwrap();
    let want = PiFile::read(&dir.join("output/pi_cadence.yaml")).unwrap();
    match (got, want.value) {
        (PiValue::Scalar(g), PiValue::Scalar(w)) => assert_close(g, w, 0.1, "cadence"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn cycle_pairing_differs_from_upstream_only_where_cycles_misalign() {
    let Some(data) = shared_data() else { return };
    let f = data.join("eurobench/rrd_pi_slope/test/input/subject_00_cond_5_run_00_gaitEvents.yaml");
    let (ev, _) = GaitEvents::read(&f, None).unwrap();
    let up = gait_pi(pin::GAIT_PHASE_DURATION, &ev, Pairing::Upstream).unwrap();
    let cy = gait_pi(pin::GAIT_PHASE_DURATION, &ev, Pairing::Cycle).unwrap();
    let (_, u) = vector(&up);
    let (_, c) = vector(&cy);
    // Stance, swing and the left side agree; the right side's first cycle
    // has no left toe off of its own, which only the upstream pairing hides.
    for i in 0..7 {
        assert_close(u[i], c[i], 1e-9, "same where cycles align");
    }
    assert!(
        (u[9] - c[9]).abs() > 0.2,
        "right single support: {} vs {}",
        u[9],
        c[9]
    );
    // By hand: cycles 1.461-2.813 and 2.813-4.187, left swing inside each.
    let want =
        ((2.104 - 1.661) / (2.813 - 1.461) + (3.483 - 3.004) / (4.187 - 2.813)) / 2.0 * 100.0;
    assert_close(c[9], want, 1e-9, "cycle-aligned right single support");
}

#[test]
fn stride_times_follow_from_heel_strikes_exactly() {
    let ev = GaitEvents {
        l_heel_strike: vec![0.758, 2.104, 3.483],
        r_heel_strike: vec![0.1, 1.461, 2.813, 4.187],
        ..GaitEvents::default()
    };
    match gait_pi(pin::STRIDE_TIME, &ev, Pairing::Upstream).unwrap() {
        PiValue::VectorOfVector { label, value } => {
            assert_eq!(label, vec!["left", "right"]);
            assert_eq!(value[0].value, vec![2.104 - 0.758, 3.483 - 2.104]);
            assert_eq!(
                value[1].value,
                vec![1.461 - 0.1, 2.813 - 1.461, 4.187 - 2.813]
            );
        }
        other => panic!("{other:?}"),
    }
}

/// Live scoring calls `finish` on what has arrived so far: it must equal a
/// batch run over the same prefix, for every prefix.
#[test]
fn streamed_equals_batch_at_every_prefix() {
    let Some(data) = shared_data() else { return };
    for f in [
        "eurobench/rrd_pi_slope/test/input/subject_00_cond_5_run_00_gaitEvents.yaml",
        "eurobench/eb_hum_bench/tests/input/2021_02_19/14/1/gaitEvents.yaml",
    ] {
        let (ev, _) = GaitEvents::read(&data.join(f), None).unwrap();
        let all = ev.sorted();
        let mut live = (
            GaitPhaseDuration::new(Pairing::Upstream),
            GaitPhaseDuration::new(Pairing::Cycle),
            Cadence::default(),
            StrideTime::default(),
        );
        for k in 0..all.len() {
            live.0.push(&all[k]);
            live.1.push(&all[k]);
            live.2.push(&all[k]);
            live.3.push(&all[k]);
            let prefix: &[GaitEvent] = &all[..=k];
            let batch = (
                exobench::pi::score(GaitPhaseDuration::new(Pairing::Upstream), prefix),
                exobench::pi::score(GaitPhaseDuration::new(Pairing::Cycle), prefix),
                exobench::pi::score(Cadence::default(), prefix),
                exobench::pi::score(StrideTime::default(), prefix),
            );
            let same = |a: &PiValue, b: &PiValue| format!("{a:?}") == format!("{b:?}");
            assert!(
                same(&live.0.finish(), &batch.0),
                "{f}: phase duration after event {k}"
            );
            assert!(
                same(&live.1.finish(), &batch.1),
                "{f}: cycle phase duration after event {k}"
            );
            assert!(
                same(&live.2.finish(), &batch.2),
                "{f}: cadence after event {k}"
            );
            assert!(
                same(&live.3.finish(), &batch.3),
                "{f}: stride time after event {k}"
            );
        }
    }
}

/// Golden case: a perfectly periodic gait written by `tests/data/gait_pis/generate.py`,
/// whose phase durations are known by construction.
#[test]
fn golden_periodic_gait() {
    let case = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/gait_pis");
    let (ev, _) = GaitEvents::read(
        &case.join("input/subject_01_cond_01_run_01_gaitEvents.yaml"),
        None,
    )
    .unwrap();
    ev.validate(&case, None).unwrap();
    for name in pin::ALL {
        let want = PiFile::read(&case.join(format!("expected/{name}.yaml")))
            .unwrap()
            .value;
        for pairing in [Pairing::Upstream, Pairing::Cycle] {
            let got = gait_pi(name, &ev, pairing).unwrap();
            let flat = |v: &PiValue| -> Vec<f64> {
                match v {
                    PiValue::Scalar(x) => vec![*x],
                    PiValue::Vector(v) => v.value.clone(),
                    PiValue::VectorOfVector { value, .. } => {
                        value.iter().flat_map(|v| v.value.clone()).collect()
                    }
                    other => panic!("{other:?}"),
                }
            };
            let (g, w) = (flat(&got), flat(&want));
            assert_eq!(g.len(), w.len(), "{name}");
            for (i, (a, b)) in g.iter().zip(&w).enumerate() {
                assert_close(*a, *b, 1e-6, &format!("{name}[{i}] {pairing:?}"));
            }
        }
    }
}

#[test]
fn too_few_events_give_nan_not_a_panic() {
    let ev = GaitEvents {
        l_heel_strike: vec![1.0],
        ..GaitEvents::default()
    };
    let (_, v) = match gait_pi(pin::GAIT_PHASE_DURATION, &ev, Pairing::Upstream).unwrap() {
        PiValue::Vector(v) => ((), v.value),
        other => panic!("{other:?}"),
    };
    assert!(v.iter().all(|x| x.is_nan()));
    match gait_pi(pin::CADENCE, &ev, Pairing::Upstream).unwrap() {
        PiValue::Scalar(x) => assert!(x.is_nan()),
        other => panic!("{other:?}"),
    }
}
