//! `exobench reproduce`: the reference experiment end to end.

use std::path::PathBuf;

use anyhow::bail;

use super::{cores, Outcome};

/// The reference experiment end to end on the embedded default: simulate
/// each subject's calibration, ingest it, cross-validate and train the
/// estimators, run the closed-loop trials with the subject's linear
/// regression in the loop (as the reference did) and again with its MLP,
/// walk the online-training sessions, ingest and score everything, write
/// the report.
#[derive(clap::Args)]
pub struct ReproduceArgs {
    /// Output folder.
    #[arg(long, default_value = "outputs/reproduce")]
    pub out: PathBuf,
    /// Subjects (default: the protocol's 15).
    #[arg(long)]
    pub subjects: Option<u32>,
    /// Seed (default: the testbed's); with `--seeds`, the first.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run the whole reproduction on this many cohorts (the seed and the
    /// ones after it), each into OUT/seed_S, and write how robust each
    /// finding is over them to OUT/seeds.md and OUT/seeds.json. Each
    /// seed's recordings and standardized files are removed once scored.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub seeds: Option<u32>,
    /// The protocol.
    #[arg(long, default_value = exobench::defaults::PROTOCOL)]
    pub protocol: PathBuf,
    /// The simulated testbed.
    #[arg(long, default_value = exobench::defaults::SIM_TESTBED)]
    pub testbed: PathBuf,
    /// The device's testbed, whose ingest map reads the recordings.
    #[arg(long, default_value = exobench::defaults::DEVICE_TESTBED)]
    pub device: PathBuf,
    /// Factor on every trial's duration (1 = the protocol's).
    #[arg(long, default_value_t = 1.0)]
    pub duration_scale: f64,
}

/// `exobench reproduce`.
pub fn reproduce(args: ReproduceArgs) -> anyhow::Result<Outcome> {
    let ReproduceArgs {
        out,
        subjects,
        seed,
        seeds,
        protocol,
        testbed,
        device,
        duration_scale,
    } = args;
    use exobench::reproduce::{reproduce, ReproduceOptions, Stage};
    if !(duration_scale > 0.0 && duration_scale <= 10.0) {
        bail!("--duration-scale must be in (0, 10]");
    }
    let opts = ReproduceOptions {
        protocol,
        testbed,
        device,
        out,
        subjects,
        seed,
        workers: cores(),
        folds: 5,
        duration_scale,
    };
    let defs = exobench::config::pi_definition::definitions_from(None)?;
    let t0 = std::time::Instant::now();
    let bars = indicatif::MultiProgress::new();
    let style = indicatif::ProgressStyle::with_template(
        "{prefix:>12} [{bar:30}] {pos}/{len} {elapsed} {msg}",
    )
    .expect("progress template")
    .progress_chars("=> ");
    let bar = |name: &str| {
        let b = bars.add(indicatif::ProgressBar::new(1));
        b.set_style(style.clone());
        b.set_prefix(name.to_owned());
        b
    };
    let (b1, b2, b3) = (bar("calibration"), bar("closed loop"), bar("scoring"));
    let show = |stage: Stage, done: usize, total: usize| {
        let b = match stage {
            Stage::Calibration => &b1,
            Stage::ClosedLoop => &b2,
            Stage::Scoring => &b3,
        };
        b.set_length(total as u64);
        b.set_position(done as u64);
        b
    };
    if let Some(n) = seeds {
        let first = match seed {
            Some(s) => s,
            None => {
                exobench::config::testbed::SimTestbed::load(&opts.testbed)?
                    .0
                    .seed
            }
        };
        let list = exobench::reproduce::seeds_from(first, n as usize);
        let (summary, _) = exobench::reproduce::reproduce_seeds(
            &opts,
            &defs,
            &list,
            &|seed, stage, done, total| {
                show(stage, done, total).set_message(format!("seed {seed}"))
            },
        )?;
        for b in [&b1, &b2, &b3] {
            b.finish();
        }
        for c in &summary.checks {
            eprintln!(
                "{} of {} seeds: {}",
                c.holds_on(),
                summary.seeds.len(),
                c.claim
            );
        }
        eprintln!(
            "reproduced {} seeds of {} subjects in {:.1} s; summary:",
            summary.seeds.len(),
            summary.subjects,
            t0.elapsed().as_secs_f64()
        );
        println!("{}", opts.out.join("seeds.md").display());
        return Ok(Outcome::Ok);
    }
    let summary = reproduce(&opts, &defs, &|stage, done, total| {
        show(stage, done, total);
    })?;
    for b in [&b1, &b2, &b3] {
        b.finish();
    }
    for c in &summary.checks {
        eprintln!("{}", c.line());
    }
    eprintln!(
        "reproduced {} subjects in {:.1} s; report:",
        summary.subjects,
        t0.elapsed().as_secs_f64()
    );
    println!("{}", summary.report.display());
    Ok(Outcome::Ok)
}
