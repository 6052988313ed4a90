//! `exobench pi`: one PI of a run's files, as EUROBENCH's `run_pi`.

use std::path::PathBuf;

use anyhow::Context;
use clap::ValueEnum;

use super::Outcome;
use exobench::pi::gait::Pairing;
use exobench::pi::PiFile;

/// Compute one PI, EUROBENCH style: inputs first, the output folder last;
/// writes <out_dir>/<pi_name>.yaml.
#[derive(clap::Args)]
pub struct PiArgs {
    /// A gait PI (pi_gait_phase_duration, pi_cadence, pi_stride_time: from
    /// the gait events among the inputs) or a trial PI (pi_phase_accuracy,
    /// ...: from the run whose *_phase.csv is among the inputs, with the
    /// run's other files beside it).
    pub pi_name: String,
    /// Input files (the gait events file is picked among them), then the output folder.
    #[arg(required = true, num_args = 2..)]
    pub args: Vec<PathBuf>,
    /// How phase intervals are matched to gait cycles.
    #[arg(long, value_enum, default_value = "upstream")]
    pub pairing: PairingArg,
    /// Frame rate for gait events given as frame indices (CSV), Hz.
    #[arg(long, default_value_t = 100.0)]
    pub frame_rate: f64,
}

/// How phase intervals are matched to gait cycles.
#[derive(Clone, Copy, ValueEnum)]
pub enum PairingArg {
    /// As the upstream EUROBENCH gait-phase PI (k-th interval with k-th cycle).
    Upstream,
    /// Each interval with the gait cycle that contains it.
    Cycle,
}

/// `exobench pi`.
pub fn pi(a: PiArgs) -> anyhow::Result<Outcome> {
    let mut inputs = a.args;
    let out_dir = inputs.pop().context("no output folder")?;
    let pairing = match a.pairing {
        PairingArg::Upstream => Pairing::Upstream,
        PairingArg::Cycle => Pairing::Cycle,
    };
    let defs = exobench::config::pi_definition::definitions_from(None)?;
    let value =
        exobench::pi::engine::pi_of_inputs(&a.pi_name, &inputs, &defs, a.frame_rate, pairing)?;
    let out = out_dir.join(format!("{}.yaml", a.pi_name));
    PiFile::new(value).write(&out)?;
    println!("{}", out.display());
    Ok(Outcome::Ok)
}

/// Make EUROBENCH's entry points in DIR.
#[derive(clap::Args)]
pub struct EntryPointsArgs {
    /// The folder (an image's working folder); made if absent.
    pub dir: PathBuf,
}

/// `exobench entry-points`: `run_pi` and `run_<id>` per definition, links
/// to this binary, which reads its command from the name it is called by.
pub fn entry_points(a: EntryPointsArgs) -> anyhow::Result<Outcome> {
    let defs = exobench::config::pi_definition::definitions_from(None)?;
    let exe = std::env::current_exe().context("the path of this binary")?;
    std::fs::create_dir_all(&a.dir).with_context(|| format!("{}", a.dir.display()))?;
    // Definition ids are checked names (letters, digits, `_`), so each
    // link is a plain file name inside DIR.
    for name in
        std::iter::once("run_pi".to_owned()).chain(defs.keys().map(|id| format!("run_{id}")))
    {
        let link = a.dir.join(&name);
        if let Ok(m) = std::fs::symlink_metadata(&link) {
            anyhow::ensure!(
                m.file_type().is_symlink(),
                "{}: exists and is not a link; not replaced",
                link.display()
            );
            std::fs::remove_file(&link).with_context(|| format!("{}", link.display()))?;
        }
        symlink(&exe, &link).with_context(|| format!("{}", link.display()))?;
        println!("{}", link.display());
    }
    Ok(Outcome::Ok)
}

#[cfg(unix)]
fn symlink(target: &std::path::Path, link: &std::path::Path) -> std::io::Result<()> {
    std::os::unix::fs::symlink(target, link)
}

#[cfg(not(unix))]
fn symlink(_: &std::path::Path, _: &std::path::Path) -> std::io::Result<()> {
    Err(std::io::Error::other("entry points are links: Unix only"))
}
