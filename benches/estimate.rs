//! `cargo bench --bench estimate`: training time per fold and the test RMSE
//! reached by exobench's Levenberg–Marquardt MLP, side by side with
//! scikit-learn's `MLPRegressor(hidden_layer_sizes=(8, 6, 3), activation="tanh",
//! solver="lbfgs")` on the same folds (`benches/estimate_sklearn.py`, needs
//! `pip install scikit-learn`), on a real trial from `../shared/data`
//! resampled to 100 Hz and on a virtual subject's calibration trial. Also
//! the GFLOP/s reached forming JᵀJ and the time of one prediction
//! (`cargo bench --bench estimate -- predict` measures only that).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use exobench::estimate::cv::{blocks, Scores};
use exobench::estimate::data::{load, ColumnMap};
use exobench::estimate::{AnyParams, Dataset, Kind, MlpParams, PhaseModel};
use exobench::ingest::{ingest_mcap, IngestOptions, Source};
use exobench::simulate::cohort::{simulate, SimulateOptions};

fn virtual_calibration(root: &Path, dir: &Path) -> Option<Dataset> {
    let opts = SimulateOptions {
        protocol: root.join("protocols/exosmooth.yaml"),
        testbed: root.join("testbeds/wearable_walker_sim.yaml"),
        out: dir.join("sim"),
        subjects: Some(1),
        seed: None,
        workers: 2,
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
    let real =
        root.join("../shared/data/eurobench/rrd_pi_slope/test/input/subject_00_cond_5_run_00");
    match load(
        Path::new(&format!("{}_jointAngles.csv", real.display())),
        Path::new(&format!("{}_gaitEvents.yaml", real.display())),
        &ColumnMap::default(),
        Some(100.0),
    ) {
        Ok(l) => sets.push(("real_rrd_slope_100hz".into(), l.data)),
        Err(e) => eprintln!("skipped the real trial: {e}"),
    }
    match virtual_calibration(&root, &dir) {
        Some(d) => sets.push(("virtual_calibration".into(), d)),
        None => eprintln!("skipped the virtual calibration trial"),
    }
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    // cargo passes `--bench`; a plain `predict` skips the training runs.
    let only_predict = std::env::args().skip(1).any(|a| a == "predict");
    for (name, data) in sets.iter().filter(|_| !only_predict) {
        println!("== {name}: {} samples, 5 contiguous folds ==", data.len());
        let mut files = Vec::new();
        let p = MlpParams::default();
        let (mut secs, mut rmse, mut flops, mut jtj_s) = (0.0, 0.0, 0.0, 0.0);
        for (k, test) in blocks(data.len(), 5).into_iter().enumerate() {
            let train: Vec<usize> = (0..data.len()).filter(|i| !test.contains(i)).collect();
            let t0 = Instant::now();
            let (model, timing) = p.fit_timed(&data.select(&train)).expect("fit");
            let el = t0.elapsed().as_secs_f64();
            let tidx: Vec<usize> = test.clone().collect();
            let s = Scores::of(&model, &data.select(&tidx));
            let r = &model.0.training.report;
            println!(
                "exobench LM fold {}: {} training samples, {:.3} s, {} epochs ({:?}), test rmse {:.4}, accuracy {:.2} %, JtJ {:.1} GFLOP/s",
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
            files.push(fold_file(&dir, name, k, data, &test));
        }
        println!(
            "exobench LM mean: {:.3} s per fold, test rmse {:.4}; JtJ {:.1} GFLOP/s on {threads} threads ({:.0} % of the training time)",
            secs / 5.0,
            rmse / 5.0,
            flops / jtj_s.max(1e-12) / 1e9,
            100.0 * jtj_s / secs.max(1e-12)
        );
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
                    println!(
                        "scikit-learn mean: {:.3} s per fold, test rmse {:.4}; exobench is {:.1} times as fast",
                        s / n,
                        r / n,
                        (s / n) / (secs / 5.0)
                    );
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
