//! `exobench ethercat`: the EtherCAT bus, seen from the MainDevice.

use clap::{Args, Subcommand};

use super::Outcome;
use exobench::transport::ethercat::bus;

/// `exobench ethercat …`.
#[derive(Args)]
pub struct EthercatArgs {
    #[command(subcommand)]
    command: EthercatCommand,
}

#[derive(Subcommand)]
enum EthercatCommand {
    /// List every SubDevice on the bus at IFACE: position, configured
    /// address, identity, name, state and PDO map. Brings the bus to
    /// PRE-OP and exchanges no process data. Needs root or CAP_NET_RAW.
    Scan {
        /// The network interface of the bus.
        interface: String,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
}

/// Runs `exobench ethercat`.
pub fn ethercat(a: EthercatArgs) -> anyhow::Result<Outcome> {
    match a.command {
        EthercatCommand::Scan { interface, json } => {
            let found = bus::scan(&interface)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&found)?);
            } else {
                print!("{}", bus::render(&found));
            }
            Ok(Outcome::Ok)
        }
    }
}
