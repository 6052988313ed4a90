//! `cargo bench --bench reproduce [-- N]`: the wall time of the whole
//! reproduction (`exobench reproduce`) in release, with N subjects (the
//! protocol's 15 by default), the process's CPU time, the training time per
//! fold per estimator, and each stage's wall and CPU time summed over the
//! workers (simulation and recording, ingest, cross-validation per
//! estimator, the trainings for the loop, the closed-loop trials per
//! estimator in the loop, the online sessions, scoring, summary, figures,
//! report).

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use exobench::config::pi_definition::load_definitions;
use exobench::reproduce::{reproduce, ReproduceOptions, Stage};

/// This process's CPU time (user and system, every thread), s.
fn process_cpu_s() -> f64 {
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: getrusage writes the rusage it is given.
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) };
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    s(ru.ru_utime) + s(ru.ru_stime)
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    // cargo passes `--bench`; a plain number is the subject count.
    let subjects = std::env::args().skip(1).find_map(|a| a.parse::<u32>().ok());
    let out = std::env::temp_dir().join(format!("exobench-reproduce-bench-{}", std::process::id()));
    let opts = ReproduceOptions {
        protocol: root.join("protocols/exosmooth.yaml"),
        testbed: root.join("testbeds/wearable_walker_sim.yaml"),
        device: root.join("testbeds/wearable_walker.yaml"),
        out: out.clone(),
        subjects,
        seed: None,
        workers: exobench::work::cores(),
        folds: 5,
        duration_scale: 1.0,
    };
    let defs = load_definitions(&root.join("pi_definitions")).expect("definitions");
    let t0 = Instant::now();
    let marks: Mutex<Vec<(&str, f64)>> = Mutex::new(Vec::new());
    let s = reproduce(&opts, &defs, &|stage, done, total| {
        if done == total {
            let name = match stage {
                Stage::Calibration => "calibration done (all subjects)",
                Stage::ClosedLoop => "closed loop done",
                Stage::Scoring => "scoring done",
            };
            marks
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push((name, t0.elapsed().as_secs_f64()));
        }
    })
    .expect("reproduce");
    let total = t0.elapsed().as_secs_f64();
    for (name, t) in marks.into_inner().unwrap_or_else(|e| e.into_inner()) {
        println!("{name}: at {t:.1} s");
    }
    println!(
        "reproduce: {} subjects in {total:.1} s on {} threads ({:.1} s per subject)",
        s.subjects,
        opts.workers,
        total / s.subjects as f64
    );
    let cpu = process_cpu_s();
    println!(
        "process CPU {cpu:.1} s over {total:.1} s wall: {:.2} of {} cores busy",
        cpu / total,
        opts.workers
    );
    for e in &s.estimators {
        println!(
            "  {}: {:.3} s training per fold",
            e.estimator.name(),
            e.train_seconds
        );
    }
    // Each stage summed over the workers, most CPU first.
    let mut stages = s.stages.clone();
    stages.sort_by(|a, b| b.cpu_s.total_cmp(&a.cpu_s));
    println!(
        "{:<44} {:>6} {:>9} {:>9} {:>7}",
        "stage", "runs", "wall s", "CPU s", "CPU %"
    );
    for st in &stages {
        println!(
            "{:<44} {:>6} {:>9.2} {:>9.2} {:>6.1}%",
            st.stage,
            st.runs,
            st.wall_s,
            st.cpu_s,
            100.0 * st.cpu_s / cpu
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}
