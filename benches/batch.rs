//! `cargo bench --bench batch`: facility batch scoring of synthetic
//! submissions of standardized 20 s trials (a simulated Blend session,
//! ingested once, hard-linked under other names), for 1 and 2 workers and
//! 250, 500 and 1 000 trials, as one trial per submission and as 100 trials
//! per submission: trials per second and peak memory, each configuration in
//! a fresh process (peak memory is a high-water mark), and a second run over
//! the unchanged inputs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use exobench::batch::{run_batch, BatchOptions};
use exobench::config::pi_definition::load_definitions;
use exobench::config::protocol::SpeedProfile;
use exobench::config::protocol::{ControllerKind, ControllerParams};
use exobench::config::testbed::SimTestbed;
use exobench::ingest::{ingest_mcap, IngestOptions, Source};
use exobench::record::McapRecorder;
use exobench::sim::subject::cohort;
use exobench::simulate::session::TrialSpec;
use exobench::tick::Backpressure;

mod common;
use common::peak_rss_mb;

/// Hard links to `files` in `dir`, `from` in their names replaced by `to`.
fn link_renamed(files: &[PathBuf], dir: &Path, from: &str, to: &str) {
    for f in files {
        let name = f.file_name().unwrap().to_string_lossy().replace(from, to);
        std::fs::hard_link(f, dir.join(name)).unwrap();
    }
}

/// N submissions of one trial each under `dir` (made once).
fn submissions(root: &Path, dir: &Path, n: usize) {
    if dir.join(format!("sub_{:04}", n - 1)).is_dir() {
        return;
    }
    let base = dir.join("base");
    std::fs::create_dir_all(&base).unwrap();
    let (s, t) = SimTestbed::load(&root.join("testbeds/wearable_walker_sim.yaml")).unwrap();
    let c = cohort(&s.population, s.seed, 1, s.sensors.fsr_gain_sd);
    let spec = TrialSpec {
        sim: &s,
        testbed: &t,
        subject: &c[0],
        profile: SpeedProfile::treadmill(&[2.0], 20.0, 1.0),
        params: ControllerParams::of(ControllerKind::Blend),
        stream: 3,
    };
    let rec_path = base.join("subject_01_cond_08_run_01_session.mcap");
    let mut rec = McapRecorder::create(&rec_path, BTreeMap::new(), Backpressure::Block).unwrap();
    spec.run(&mut rec).unwrap();
    rec.finish().unwrap();
    let src = Source::load(&root.join("testbeds/wearable_walker.yaml")).unwrap();
    let std_dir = base.join("std");
    let opts = IngestOptions {
        out: std_dir.clone(),
        salvage: false,
        force: true,
        min_segment_s: 1.0,
    };
    ingest_mcap(&rec_path, &src, &opts).unwrap();
    let files: Vec<PathBuf> = std::fs::read_dir(&std_dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| !p.to_string_lossy().ends_with("_manifest.yaml"))
        .collect();
    for i in 0..n {
        let sub = dir.join(format!("sub_{i:04}"));
        std::fs::create_dir_all(&sub).unwrap();
        let subject = format!("subject_{:02}", i % 15 + 1);
        link_renamed(&files, &sub, "subject_01", &subject);
        std::fs::write(
            sub.join("submission.yaml"),
            format!(
                "lab: Lab {}\ntestbed: wearable_walker\nprotocol: exosmooth\ncontroller: blend\nestimator: fsr\n",
                i / 15,
            ),
        )
        .unwrap();
    }
}

/// One configuration, in this process: (trials, seconds, peak MB) of a
/// fresh run, then the seconds of a run over the unchanged inputs.
fn child(root: &Path, subs: &Path, n: usize, per: usize, workers: usize) {
    let pick = subs.join(format!("pick_{n}_{per}"));
    if !pick.is_dir() && per == 1 {
        std::fs::create_dir_all(&pick).unwrap();
        // Hard links, not a symlinked folder: a batch follows no links.
        for i in 0..n {
            let name = format!("sub_{i:04}");
            std::fs::create_dir_all(pick.join(&name)).unwrap();
            for f in std::fs::read_dir(subs.join(&name)).unwrap() {
                let f = f.unwrap().path();
                std::fs::hard_link(&f, pick.join(&name).join(f.file_name().unwrap())).unwrap();
            }
        }
    } else if !pick.is_dir() {
        // n / per submissions of `per` trials: 15 subjects, then more runs.
        let base = subs.join("sub_0000");
        let files: Vec<PathBuf> = std::fs::read_dir(&base)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| {
                p.to_string_lossy().ends_with(".csv")
                    || p.to_string_lossy().ends_with("_gaitEvents.yaml")
            })
            .collect();
        for s in 0..n / per {
            let sub = pick.join(format!("sub_{s:04}"));
            std::fs::create_dir_all(&sub).unwrap();
            std::fs::copy(base.join("submission.yaml"), sub.join("submission.yaml")).unwrap();
            for j in 0..per {
                let name = format!("subject_{:02}_cond_08_run_{:02}", j % 15 + 1, j / 15 + 1);
                link_renamed(&files, &sub, "subject_01_cond_08_run_01", &name);
            }
        }
    }
    let out = std::env::temp_dir().join(format!("exobench-batch-bench-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let defs = load_definitions(&root.join("pi_definitions")).unwrap();
    let opts = BatchOptions {
        root: pick,
        out: out.clone(),
        workers,
        shard: None,
        facility: Default::default(),
        runner: Default::default(),
    };
    let t0 = Instant::now();
    let s = run_batch(&opts, &defs, &|_, _| {}).unwrap();
    let fresh = t0.elapsed().as_secs_f64();
    assert!(s.failures.is_empty(), "{:?}", s.failures);
    assert_eq!(s.trials, n, "every trial found");
    let peak = peak_rss_mb();
    let t0 = Instant::now();
    let again = run_batch(&opts, &defs, &|_, _| {}).unwrap();
    let resumed = t0.elapsed().as_secs_f64();
    assert_eq!(again.reused, n);
    println!(
        "{n:5} trials in {:4} submissions, {workers} worker(s): {fresh:6.2} s, {:6.1} trials/s, peak RSS {peak:5.0} MB; again, unchanged: {resumed:.2} s",
        n / per,
        n as f64 / fresh
    );
    let _ = std::fs::remove_dir_all(&out);
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let subs = root.join("target/bench-data/batch_subs");
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--child") {
        let n = args[i + 1].parse().unwrap();
        let per = args[i + 2].parse().unwrap();
        let w = args[i + 3].parse().unwrap();
        child(&root, &subs, n, per, w);
        return;
    }
    submissions(&root, &subs, 1000);
    let me = std::env::current_exe().unwrap();
    // One trial per submission (the leaderboards grow with the
    // submissions), then 100 trials per submission.
    for per in [1, 100] {
        for workers in [1, 2] {
            for n in [250, 500, 1000] {
                if n % per != 0 {
                    continue;
                }
                let st = Command::new(&me)
                    .args([
                        "--child",
                        &n.to_string(),
                        &per.to_string(),
                        &workers.to_string(),
                    ])
                    .status()
                    .unwrap();
                assert!(st.success());
            }
        }
    }
}
