//! `cargo bench --bench python [-- ROUNDS]`: exobench from Python against
//! the binary, on the same input in one run: `score` on the 285 runs of
//! the reproduction and `cv` (the MLP) on its 15 calibration trials, and
//! the overhead of one call (`benches/python_vs_cli.py` does the timing).
//!
//! The reproduction's standardized trials are made once, into
//! `target/bench-python/` (about 70 s), and kept for the next run. The
//! module must be this build's: `pip install ./src/python` first.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use exobench::config::pi_definition::definitions_from;
use exobench::pi::engine::pi_of_inputs;
use exobench::pi::gait::Pairing;
use exobench::reproduce::{reproduce, ReproduceOptions};

/// The reproduction's standardized trials, made if absent.
fn trials(root: &Path) -> PathBuf {
    let out = root.join("target/bench-python/reproduce");
    let std = out.join("standardized");
    if !out.join("summary.json").exists() {
        let opts = ReproduceOptions {
            protocol: root.join("protocols/exosmooth.yaml"),
            testbed: root.join("testbeds/wearable_walker_sim.yaml"),
            device: root.join("testbeds/wearable_walker.yaml"),
            out: out.clone(),
            subjects: None,
            seed: None,
            workers: exobench::work::cores(),
            folds: 5,
            duration_scale: 1.0,
        };
        let defs = definitions_from(None).expect("definitions");
        let t0 = Instant::now();
        reproduce(&opts, &defs, &|_, _, _| {}).expect("reproduce");
        println!(
            "the reproduction's trials made in {:.0} s ({})",
            t0.elapsed().as_secs_f64(),
            std.display()
        );
    }
    std
}

/// The library's own time for one PI of a small trial, µs (median of 5
/// batches of 300 calls), as `exobench pi` and `exobench.pi` run it: the
/// definitions read (from the working folder's `pi_definitions/`, as
/// both do), the files read, the PI computed. What a call from Python
/// adds is measured against this.
fn library_us(small: &[PathBuf]) -> f64 {
    let mut per: Vec<f64> = (0..5)
        .map(|_| {
            let t0 = Instant::now();
            for _ in 0..300 {
                let defs = definitions_from(None).expect("definitions");
                let v = pi_of_inputs("pi_phase_rmse", small, &defs, 100.0, Pairing::Upstream);
                std::hint::black_box(v.expect("pi"));
            }
            t0.elapsed().as_secs_f64() / 300.0 * 1e6
        })
        .collect();
    per.sort_by(f64::total_cmp);
    per[2]
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let rounds = std::env::args()
        .skip(1)
        .find_map(|a| a.parse::<u32>().ok())
        .unwrap_or(6);
    println!("{}", common::machine());
    // The module, and that it is this build (its build line is the binary's).
    let exe = env!("CARGO_BIN_EXE_exobench");
    let probe = Command::new("python3")
        .args(["-c", "import exobench; print(exobench.__build__)"])
        .output();
    let build = match probe {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout).trim().to_owned(),
        _ => {
            eprintln!("skipped: python3 cannot import exobench (pip install ./src/python)");
            return;
        }
    };
    if build != exobench::version::BUILD {
        eprintln!(
            "skipped: the installed module is another build ({build}) than this bench's ({}): \
             pip install ./src/python",
            exobench::version::BUILD
        );
        return;
    }
    let std = trials(&root);
    let mut small: Vec<PathBuf> = std::fs::read_dir(root.join("tests/data/trial_pi_small/input"))
        .expect("tests/data/trial_pi_small")
        .map(|e| e.expect("entry").path())
        .collect();
    small.sort();
    let lib = library_us(&small);
    let status = Command::new("python3")
        .arg(root.join("benches/python_vs_cli.py"))
        .arg(exe)
        .arg(&std)
        .arg(rounds.to_string())
        .arg(format!("{lib:.1}"))
        .args(&small)
        .status()
        .expect("python3");
    assert!(status.success(), "benches/python_vs_cli.py failed");
}
