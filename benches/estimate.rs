//! `cargo bench --bench estimate`: training time per fold and the test RMSE
//! reached by exobench's Levenberg–Marquardt MLP, side by side with
//! scikit-learn's `MLPRegressor(hidden_layer_sizes=(8, 6, 3), activation="tanh",
//! solver="lbfgs")` on the same folds (`benches/estimate_sklearn.py`, needs
//! `pip install scikit-learn`), on every real trial of `../shared/data` with
//! both joint angles and gait events (EUROBENCH `rrd_pi_slope` at its
//! 1 kHz and resampled to 100 Hz, OpenSim's walk with its force-plate
//! contacts, the C3D Plug-in Gait sample with its events) and on a virtual
//! subject's calibration trial, each with a line saying whether exobench is
//! five times as fast at an RMSE no worse than scikit-learn's + 0.01. Also
//! the GFLOP/s reached forming JᵀJ and the time of one prediction
//! (`cargo bench --bench estimate -- predict` measures only that).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use exobench::estimate::cv::{blocks, Scores};
use exobench::estimate::data::{load, ColumnMap};
use exobench::estimate::{AnyParams, Dataset, Division, Kind, MlpParams, PhaseModel};
use exobench::ingest::{ingest_mcap, ingest_tables, IngestOptions, Source};
use exobench::simulate::cohort::{simulate, SimulateOptions};

fn virtual_calibration(root: &Path, dir: &Path) -> Option<Dataset> {
    let opts = SimulateOptions {
        protocol: root.join("protocols/exosmooth.yaml"),
        testbed: root.join("testbeds/wearable_walker_sim.yaml"),
        out: dir.join("sim"),
        subjects: Some(1),
        seed: None,
        workers: 2,
        cancel: Default::default(),
    };
    simulate(&opts, &|_, _| {}).ok()?;
    let src = Source::load(&root.join("testbeds/wearable_walker.yaml")).ok()?;
    let io = IngestOptions {
        out: dir.join("std"),
        salvage: false,
        force: true,
        min_segment_s: 1.0,
    };
    ingest_mcap(
        &dir.join("sim/subject_01_cond_01_run_01_session.mcap"),
        &src,
        &io,
    )
    .ok()?;
    let p = dir.join("std/subject_01_cond_01_run_01");
    let angles = PathBuf::from(format!("{}_jointAngles.csv", p.display()));
    let events = PathBuf::from(format!("{}_gaitEvents.yaml", p.display()));
    load(&angles, &events, &ColumnMap::default(), None)
        .ok()
        .map(|l| l.data)
}

/// `files` ingested by `testbed` into `out`, then loaded with φ from the
/// gait events the ingest wrote.
fn ingested(root: &Path, out: &Path, testbed: &str, files: &[PathBuf]) -> Result<Dataset, String> {
    let src = Source::load(&root.join("testbeds").join(testbed)).map_err(|e| e.to_string())?;
    let io = IngestOptions {
        out: out.to_path_buf(),
        salvage: false,
        force: true,
        min_segment_s: 1.0,
    };
    let r = ingest_tables(files, &src, &io).map_err(|e| e.to_string())?;
    let run = r.runs.first().ok_or("no run ingested")?;
    let angles = out.join(format!("{run}_jointAngles.csv"));
    let events = out.join(format!("{run}_gaitEvents.yaml"));
    load(&angles, &events, &ColumnMap::default(), None)
        .map(|l| l.data)
        .map_err(|e| e.to_string())
}

/// exobench's LM on each fold of `data` with `p`, a line per fold and the
/// mean; the mean seconds and test RMSE per fold, or none when a fold
/// cannot be fitted (said why).
fn lm_folds(
    label: &str,
    p: &MlpParams,
    data: &Dataset,
    folds: &[std::ops::Range<usize>],
    threads: usize,
) -> Option<(f64, f64)> {
    let (mut secs, mut rmse, mut flops, mut jtj_s) = (0.0, 0.0, 0.0, 0.0);
    for (k, test) in folds.iter().enumerate() {
        let train: Vec<usize> = (0..data.len()).filter(|i| !test.contains(i)).collect();
        let t0 = Instant::now();
        let (model, timing) = match p.fit_timed(&data.select(&train)) {
            Ok(m) => m,
            Err(e) => {
                println!("{label}: skipped, fold {}: {e}", k + 1);
                return None;
            }
        };
        let el = t0.elapsed().as_secs_f64();
        let tidx: Vec<usize> = test.clone().collect();
        let s = Scores::of(&model, &data.select(&tidx));
        let r = &model.0.training.report;
        println!(
            "{label} fold {}: {} training samples, {:.3} s, {} epochs ({:?}), test rmse {:.4}, accuracy {:.2} %, JtJ {:.1} GFLOP/s per core",
            k + 1,
            train.len(),
            el,
            r.epochs,
            r.stop,
            s.rmse,
            100.0 * s.accuracy,
            timing.jtj_flops / timing.jtj_seconds.max(1e-12) / 1e9
        );
        secs += el;
        rmse += s.rmse;
        flops += timing.jtj_flops;
        jtj_s += timing.jtj_seconds;
    }
    let n = folds.len() as f64;
    println!(
        "{label} mean: {:.3} s per fold, test rmse {:.4}; JtJ {:.1} GFLOP/s per core on {threads} threads",
        secs / n,
        rmse / n,
        flops / jtj_s.max(1e-12) / 1e9,
    );
    Some((secs / n, rmse / n))
}

fn fold_file(
    dir: &Path,
    name: &str,
    k: usize,
    data: &Dataset,
    test: &std::ops::Range<usize>,
) -> PathBuf {
    let p = dir.join(format!("{name}_fold{k}.csv"));
    let mut s = String::from("a1,a2,a3,a4,a5,a6,phi,test\n");
    for (i, (x, y)) in data.x.iter().zip(&data.y).enumerate() {
        let row: Vec<String> = x.iter().map(|v| format!("{v:.17e}")).collect();
        s.push_str(&format!(
            "{},{y},{}\n",
            row.join(","),
            u8::from(test.contains(&i))
        ));
    }
    std::fs::write(&p, s).expect("fold file");
    p
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("exobench-estimate-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut sets: Vec<(String, Dataset)> = Vec::new();
    let shared = root.join("../shared/data");
    let real = shared.join("eurobench/rrd_pi_slope/test/input/subject_00_cond_5_run_00");
    for (name, rate) in [
        ("real_rrd_slope_1khz", None),
        ("real_rrd_slope_100hz", Some(100.0)),
    ] {
        match load(
            Path::new(&format!("{}_jointAngles.csv", real.display())),
            Path::new(&format!("{}_gaitEvents.yaml", real.display())),
            &ColumnMap::default(),
            rate,
        ) {
            Ok(l) => sets.push((name.into(), l.data)),
            Err(e) => eprintln!("skipped {name}: {e}"),
        }
    }
    // The other real trials with both angles and gait events, ingested by
    // their testbeds into standardized files first.
    let osim = shared.join("opensim/Pipelines/Gait10dof18musc");
    for (name, testbed, files) in [
        (
            "real_opensim_walk",
            "opensim_gait10dof18musc.yaml",
            vec![
                osim.join("OutputReference/IK/subject01_walk_IK.mot"),
                osim.join("OutputReference/ID/Results/subject01_walk_ID.sto"),
                osim.join("ExperimentalData/subject01_walk_grf.mot"),
            ],
        ),
        (
            "real_c3d_gait_pig",
            "c3d_plugin_gait.yaml",
            vec![shared.join("c3d/tests/c3d_org_samples/sample_03/gait-pig.c3d")],
        ),
    ] {
        match ingested(&root, &dir.join(name), testbed, &files) {
            Ok(d) => sets.push((name.into(), d)),
            Err(e) => eprintln!("skipped {name}: {e}"),
        }
    }
    match virtual_calibration(&root, &dir) {
        Some(d) => sets.push(("virtual_calibration".into(), d)),
        None => eprintln!("skipped the virtual calibration trial"),
    }
    let threads = exobench::work::cores();
    // cargo passes `--bench`; a plain `predict` skips the training runs.
    let only_predict = std::env::args().skip(1).any(|a| a == "predict");
    for (name, data) in sets.iter().filter(|_| !only_predict) {
        println!("== {name}: {} samples, 5 contiguous folds ==", data.len());
        let folds = blocks(data.len(), 5);
        // Matlab's division holds out 30 % of each fold's training rows
        // for validation and test; scikit-learn fits all of them. The
        // second run fits every row as well (Matlab's `divideFcn = ''`:
        // no validation stop), the like-for-like comparison.
        let variants = [
            ("LM, Matlab's division", MlpParams::default()),
            (
                "LM, every training row",
                MlpParams {
                    division: Division::Blocks {
                        block_s: 10.0,
                        train: 1.0,
                        val: 0.0,
                    },
                    ..MlpParams::default()
                },
            ),
        ];
        let ours: Vec<(&str, Option<(f64, f64)>)> = variants
            .iter()
            .map(|(label, p)| (*label, lm_folds(label, p, data, &folds, threads)))
            .collect();
        let files: Vec<PathBuf> = folds
            .iter()
            .enumerate()
            .map(|(k, test)| fold_file(&dir, name, k, data, test))
            .collect();
        let out = Command::new("python3")
            .arg(root.join("benches/estimate_sklearn.py"))
            .args(&files)
            .output();
        match out {
            Ok(o) if o.status.success() => {
                let text = String::from_utf8_lossy(&o.stdout);
                let (mut s, mut r, mut n) = (0.0, 0.0, 0.0);
                for (k, line) in text.lines().enumerate() {
                    let f: Vec<f64> = line.split('\t').skip(1).filter_map(|v| v.parse().ok()).collect();
                    if f.len() == 3 {
                        println!(
                            "scikit-learn lbfgs fold {}: {:.3} s, test rmse {:.4}, accuracy {:.2} %",
                            k + 1,
                            f[0],
                            f[1],
                            100.0 * f[2]
                        );
                        (s, r, n) = (s + f[0], r + f[1], n + 1.0);
                    }
                }
                if n > 0.0 {
                    println!("scikit-learn mean: {:.3} s per fold, test rmse {:.4}", s / n, r / n);
                    // The goal: five times as fast at an RMSE no worse than
                    // scikit-learn's + 0.01.
                    for (label, m) in &ours {
                        let Some((secs, rmse)) = m else { continue };
                        let speed = (s / n) / secs;
                        let gap = rmse - r / n;
                        println!(
                            "{name}, {label}: {speed:.1} times as fast, rmse {gap:+.4} against scikit-learn's: {}",
                            if speed >= 5.0 && gap <= 0.01 { "meets 5× at +0.01" } else { "misses 5× at +0.01" }
                        );
                    }
                }
            }
            _ => eprintln!("skipped scikit-learn: python3 with scikit-learn is needed (pip install scikit-learn)"),
        }
    }
    // Inference.
    if let Some((_, data)) = sets.last() {
        let m = AnyParams::defaults(Kind::Mlp, 1).fit(data).expect("fit");
        // Rounds, so a busy moment of the machine shows as spread.
        let n = 400_000;
        let mut acc = 0.0;
        let mut ns: Vec<f64> = (0..9)
            .map(|_| {
                let t0 = Instant::now();
                for i in 0..n {
                    acc += m.predict(&data.x[i % data.len()]);
                }
                t0.elapsed().as_secs_f64() * 1e9 / n as f64
            })
            .collect();
        ns.sort_by(f64::total_cmp);
        println!(
            "MLP prediction: {:.0} ns per sample (median of 9 rounds of {n}; fastest {:.0}, slowest {:.0}; checksum {acc:.3})",
            ns[4], ns[0], ns[8]
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
