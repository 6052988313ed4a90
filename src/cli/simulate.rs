//! `exobench simulate`: a protocol's cohort on the virtual Wearable Walker.

use std::path::PathBuf;

use super::{cores, progress_bar, Outcome};
use exobench::simulate::cohort::{simulate as run_cohort, SimulateOptions};

/// Simulate a protocol's cohort on the virtual Wearable Walker: one MCAP
/// session recording per subject and trial, plus subject and condition files.
#[derive(clap::Args)]
pub struct SimulateArgs {
    /// The protocol.
    #[arg(long, default_value = exobench::defaults::PROTOCOL)]
    pub protocol: PathBuf,
    /// The simulated testbed.
    #[arg(long, default_value = exobench::defaults::SIM_TESTBED)]
    pub testbed: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "outputs/sim")]
    pub out: PathBuf,
    /// Number of subjects (default: the protocol's).
    #[arg(long)]
    pub subjects: Option<u32>,
    /// Seed (default: the testbed's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    pub workers: Option<usize>,
}

/// `exobench simulate`.
pub fn simulate(args: SimulateArgs) -> anyhow::Result<Outcome> {
    let SimulateArgs {
        protocol,
        testbed,
        out,
        subjects,
        seed,
        workers,
    } = args;
    let opts = SimulateOptions {
        protocol,
        testbed,
        out: out.clone(),
        subjects,
        seed,
        workers: workers.unwrap_or_else(cores),
        cancel: Default::default(),
    };
    let bar = progress_bar(0, "sessions");
    let start = std::time::Instant::now();
    let summary = run_cohort(&opts, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    println!(
        "{} recordings in {} ({} ticks, {:.0} s simulated) in {:.2} s",
        summary.recordings.len(),
        out.display(),
        summary.ticks,
        summary.simulated_s,
        start.elapsed().as_secs_f64()
    );
    Ok(Outcome::Ok)
}
