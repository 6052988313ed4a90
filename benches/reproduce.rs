//! `cargo bench --bench reproduce [-- N]`: the wall time of the whole
//! reproduction (`exobench reproduce`) in release, with N subjects (the
//! protocol's 15 by default), and of each stage.

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use exobench::config::pi_definition::load_definitions;
use exobench::reproduce::{reproduce, ReproduceOptions, Stage};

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
        workers: std::thread::available_parallelism().map_or(1, |n| n.get()),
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
    for e in &s.estimators {
        println!(
            "  {}: {:.3} s training per fold",
            e.estimator.name(),
            e.train_seconds
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}
