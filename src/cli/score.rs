//! `exobench score`: every standardized run of a folder with every PI.

use std::path::PathBuf;

use super::{cores, Outcome};

/// Score every standardized run of a folder with every PI definition:
/// one EUROBENCH PI file per run and PI, and a tidy table of all values,
/// under <out>/<protocol id>/<version>/<score id>/.
#[derive(clap::Args)]
pub struct ScoreArgs {
    /// Folder of standardized runs (what `ingest` wrote).
    pub input: PathBuf,
    /// The protocol (its id, version and PI parameter overrides).
    #[arg(long, default_value = exobench::defaults::PROTOCOL)]
    pub protocol: PathBuf,
    /// PI definitions folder (default: pi_definitions/ if present here,
    /// else the built-in copies).
    #[arg(long)]
    pub definitions: Option<PathBuf>,
    /// Output root.
    #[arg(long, default_value = "outputs")]
    pub out: PathBuf,
}

/// `exobench score`.
pub fn score(args: ScoreArgs) -> anyhow::Result<Outcome> {
    let ScoreArgs {
        input,
        protocol,
        definitions,
        out,
    } = args;
    use exobench::pi::engine::{score_dir, ScoreOptions};
    let opts = ScoreOptions::for_protocol(input, out, protocol, cores())?;
    let defs = exobench::config::pi_definition::definitions_from(definitions.as_deref())?;
    let t0 = std::time::Instant::now();
    let r = score_dir(&opts, &defs)?;
    eprintln!(
        "scored {} runs with {} PIs in {:.2} s: {} values",
        r.runs,
        defs.len(),
        t0.elapsed().as_secs_f64(),
        r.scores.len()
    );
    println!("{}", r.dir.display());
    Ok(Outcome::Ok)
}
