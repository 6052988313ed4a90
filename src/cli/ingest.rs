//! `exobench ingest`: recordings and tables to standardized trials.

use std::path::PathBuf;

use super::{progress_bar, Outcome};
use exobench::ingest::{ingest_trial, trials_of_inputs, IngestOptions, Source};

/// Turn raw recordings (MCAP files, or folders of them) into standardized trials.
#[derive(clap::Args)]
pub struct IngestArgs {
    /// Recordings or folders.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// The testbed whose `ingest:` map reads them.
    #[arg(long, default_value = exobench::defaults::DEVICE_TESTBED)]
    pub testbed: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "outputs/standardized")]
    pub out: PathBuf,
    /// Keep every valid message before a cut or corruption, and say where it was.
    #[arg(long)]
    pub salvage: bool,
    /// Ingest again even when the manifest says nothing changed.
    #[arg(long)]
    pub force: bool,
    /// Stretches between gaps shorter than this are dropped, s.
    #[arg(long, default_value_t = 1.0)]
    pub min_segment: f64,
}

/// `exobench ingest`.
pub fn ingest(args: IngestArgs) -> anyhow::Result<Outcome> {
    let IngestArgs {
        inputs,
        testbed,
        out,
        salvage,
        force,
        min_segment,
    } = args;
    let src = Source::load(&testbed)?;
    let opts = IngestOptions {
        out: out.clone(),
        salvage,
        force,
        min_segment_s: min_segment,
    };
    let jobs = trials_of_inputs(&inputs)?;
    let bar = progress_bar(jobs.len() as u64, "trials");
    let (mut done, mut fresh, mut failed, mut messages) = (0, 0, 0, 0u64);
    let start = std::time::Instant::now();
    for job in &jobs {
        let first = &job[0];
        let result = ingest_trial(job, &src, &opts);
        match result {
            Ok(r) if r.up_to_date => fresh += 1,
            Ok(r) => {
                done += 1;
                messages += r.messages;
                if let Some(cut) = &r.cut {
                    bar.suspend(|| println!("salvaged {}: cut at {cut}", first.display()));
                }
                if !r.left_out.is_empty() {
                    let files: Vec<&str> =
                        r.left_out.iter().map(|k| k.trim_end_matches('.')).collect();
                    bar.suspend(|| {
                        println!(
                            "{}: left out {}: no samples (the indicators that read them are not scored)",
                            first.display(),
                            files.join(", ")
                        )
                    });
                }
                let gaps: usize = r.channels.values().map(|c| c.gaps.len()).sum();
                if gaps > 0 || r.runs.len() > 1 {
                    bar.suspend(|| {
                        println!(
                            "{}: {gaps} gaps, split into {} runs",
                            first.display(),
                            r.runs.len()
                        )
                    });
                }
            }
            Err(e) => {
                failed += 1;
                bar.suspend(|| println!("ERROR {e}"));
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    println!(
        "{done} ingested ({messages} messages), {fresh} up to date, {failed} failed, into {} in {:.2} s",
        out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(if failed == 0 {
        Outcome::Ok
    } else {
        Outcome::Failed
    })
}
