//! Simulated submissions for the batch tests (the benches include it
//! too): EUROBENCH-named recordings of simulated sessions, and manifests.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use exobench::config::protocol::SpeedProfile;
use exobench::config::protocol::{ControllerKind, ControllerParams};
use exobench::config::testbed::SimTestbed;
use exobench::record::McapRecorder;
use exobench::sim::subject::cohort;
use exobench::simulate::session::TrialSpec;
use exobench::tick::Backpressure;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A short simulated session of `subject` (1-based) with `kind`, as a
/// EUROBENCH-named recording in `dir`.
pub fn session(dir: &Path, subject: usize, cond: &str, kind: ControllerKind) -> PathBuf {
    session_of(dir, subject, cond, kind, 6.0)
}

/// [`session`], `secs` s long.
pub fn session_of(
    dir: &Path,
    subject: usize,
    cond: &str,
    kind: ControllerKind,
    secs: f64,
) -> PathBuf {
    let (s, t) = SimTestbed::load(&root().join("testbeds/wearable_walker_sim.yaml")).unwrap();
    let c = cohort(&s.population, s.seed, subject as u32, s.sensors.fsr_gain_sd);
    let spec = TrialSpec {
        sim: &s,
        testbed: &t,
        subject: &c[subject - 1],
        profile: SpeedProfile::treadmill(&[2.0], secs, 1.0),
        params: ControllerParams::of(kind),
        stream: 7,
    };
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join(format!(
        "subject_{subject:02}_cond_{cond}_run_01_session.mcap"
    ));
    let mut rec = McapRecorder::create(&p, BTreeMap::new(), Backpressure::Block).unwrap();
    spec.run(&mut rec).unwrap();
    rec.finish().unwrap();
    p
}

/// A submission's manifest in `dir`, `extra` lines appended.
pub fn manifest(dir: &Path, lab: &str, controller: &str, extra: &str) {
    std::fs::write(
        dir.join("submission.yaml"),
        format!(
            "lab: {lab}\ntestbed: wearable_walker\nprotocol: exosmooth\ncontroller: {controller}\nestimator: fsr\n{extra}"
        ),
    )
    .unwrap();
}

/// A facility's batch under `at/subs`: five submissions, 42 trials of
/// `secs` s. Three labs of 12 recordings (four subjects, three
/// conditions), one of four good and two truncated recordings, and one
/// whose manifest is refused (its recording no trial): 3 failures.
pub fn facility(at: &Path, secs: f64) -> PathBuf {
    let subs = at.join("subs");
    let labs = [
        (
            "lab_a/blend",
            "Lab A",
            "blend",
            ControllerKind::Blend,
            ["08", "09", "10"],
        ),
        (
            "lab_b/fsm",
            "Lab B",
            "fsm",
            ControllerKind::Fsm,
            ["02", "03", "04"],
        ),
        (
            "lab_c/sfsm",
            "Lab C",
            "sfsm",
            ControllerKind::Sfsm,
            ["05", "06", "07"],
        ),
    ];
    for (dir, lab, controller, kind, conds) in labs {
        let d = subs.join(dir);
        for s in 1..=4 {
            for c in conds {
                session_of(&d, s, c, kind, secs);
            }
        }
        manifest(&d, lab, controller, "");
    }
    let d = subs.join("lab_d/blend");
    for s in 1..=4 {
        session_of(&d, s, "08", ControllerKind::Blend, secs);
    }
    let good = std::fs::read(d.join("subject_01_cond_08_run_01_session.mcap")).unwrap();
    for s in [5, 6] {
        std::fs::write(
            d.join(format!("subject_0{s}_cond_08_run_01_session.mcap")),
            &good[..good.len() / 2],
        )
        .unwrap();
    }
    manifest(&d, "Lab D", "blend", "");
    let e = subs.join("lab_e/typo");
    session_of(&e, 1, "05", ControllerKind::Sfsm, 6.0);
    manifest(&e, "Lab E", "sfsm", "colour: blue\n");
    subs
}
