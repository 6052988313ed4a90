//! `exobench defaults`: the built-in protocol, testbeds and PI definitions written out.

use std::path::PathBuf;

use super::Outcome;

/// Write the built-in protocol, testbeds and PI definitions out for
/// editing (DIR/protocols/, DIR/testbeds/, DIR/pi_definitions/). Run
/// from DIR, exobench then reads them in place of the built-in copies.
#[derive(clap::Args)]
pub struct DefaultsArgs {
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
}

/// `exobench defaults`.
pub fn defaults(args: DefaultsArgs) -> anyhow::Result<Outcome> {
    let DefaultsArgs { out } = args;
    for p in exobench::defaults::write_all(&out)? {
        println!("{}", p.display());
    }
    Ok(Outcome::Ok)
}
