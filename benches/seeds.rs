//! `cargo bench --bench seeds [-- SUBJECTS]`: the reproduction on five
//! seeds other than the testbed's, each printed as its cross-validation
//! table and every check of the reference's findings, then how many seeds
//! each check holds on. The calibration must not hinge on one seed: the
//! cross-validation orderings (classifier > MLP > linear accuracy, MLP <
//! linear RMSE) and "closed loop below calibration" must hold on every
//! seed; the bench exits 1 when one does not. A bench, not a test: each
//! seed is a whole reproduction (minutes).

use std::path::PathBuf;

use exobench::config::pi_definition::load_definitions;
use exobench::estimate::Kind;
use exobench::reproduce::{reproduce, ReproduceOptions};

/// The seeds: none of them the testbed's (20240517).
const SEEDS: [u64; 5] = [1, 2, 3, 4, 5];

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let subjects = std::env::args().skip(1).find_map(|a| a.parse::<u32>().ok());
    let defs = load_definitions(&root.join("pi_definitions")).expect("definitions");
    // (claim, seeds it holds on)
    let mut tally: Vec<(String, usize)> = Vec::new();
    let mut required_failed = Vec::new();
    for seed in SEEDS {
        let out = std::env::temp_dir().join(format!(
            "exobench-seeds-bench-{}-{seed}",
            std::process::id()
        ));
        let opts = ReproduceOptions {
            protocol: root.join("protocols/exosmooth.yaml"),
            testbed: root.join("testbeds/wearable_walker_sim.yaml"),
            device: root.join("testbeds/wearable_walker.yaml"),
            out: out.clone(),
            subjects,
            seed: Some(seed),
            workers: std::thread::available_parallelism().map_or(1, |n| n.get()),
            folds: 5,
            duration_scale: 1.0,
        };
        let t0 = std::time::Instant::now();
        let s = reproduce(&opts, &defs, &|_, _, _| {}).expect("reproduce");
        println!(
            "\nseed {seed}: {} subjects in {:.0} s",
            s.subjects,
            t0.elapsed().as_secs_f64()
        );
        println!("  estimator   RMSE            accuracy (%)");
        for e in &s.estimators {
            println!(
                "  {:<10}  {:.3} ± {:.3}   {:.2} ± {:.2}",
                e.estimator.name(),
                e.rmse.mean,
                e.rmse.sd,
                e.accuracy.mean,
                e.accuracy.sd
            );
        }
        for c in &s.checks {
            println!("  {}", c.line());
            match tally.iter_mut().find(|t| t.0 == c.claim) {
                Some(t) => t.1 += usize::from(c.holds),
                None => tally.push((c.claim.clone(), usize::from(c.holds))),
            }
        }
        // The orderings that must hold, from the table itself.
        let of = |k: Kind| s.estimators.iter().find(|e| e.estimator == k);
        if let (Some(l), Some(m), Some(c)) = (of(Kind::Linear), of(Kind::Mlp), of(Kind::MlpClass)) {
            if !(c.accuracy.mean > m.accuracy.mean && m.accuracy.mean > l.accuracy.mean) {
                required_failed.push(format!("seed {seed}: accuracy ordering"));
            }
            if m.rmse.mean >= l.rmse.mean {
                required_failed.push(format!("seed {seed}: MLP RMSE not below linear"));
            }
        }
        if !s
            .checks
            .iter()
            .any(|c| c.claim.contains("below calibration") && c.holds)
        {
            required_failed.push(format!("seed {seed}: closed loop not below calibration"));
        }
        let _ = std::fs::remove_dir_all(&out);
    }
    println!("\nchecks over {} seeds:", SEEDS.len());
    for (claim, n) in &tally {
        println!("  {n}/{}  {claim}", SEEDS.len());
    }
    if required_failed.is_empty() {
        println!("the orderings and closed loop below calibration hold on every seed");
    } else {
        println!("required on every seed, and not:");
        for f in &required_failed {
            println!("  {f}");
        }
        std::process::exit(1);
    }
}
