//! The commands, one module each: a module only turns its arguments into
//! the library's options, calls the library, and prints what it did.

mod batch;
mod check;
mod defaults;
mod device;
mod drive;
mod estimate;
mod ethercat;
mod ingest;
mod live;
mod pi;
mod reproduce;
mod score;
mod simulate;

use std::ffi::OsString;
use std::path::Path;

use clap::{Parser, Subcommand, ValueEnum};

/// How a command ended, for the exit status.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Everything done.
    Ok,
    /// It ran, and found errors (files that did not check or ingest).
    Failed,
    /// A batch in which some trials failed (each is a row of `failures.csv`).
    PartlyFailed,
}

#[derive(Parser)]
#[command(
    name = "exobench",
    version = exobench::version::BUILD,
    about = "EUROBENCH-style benchmarking of exoskeleton gait-phase estimation and control"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Compute one PI, EUROBENCH style: inputs first, the output folder last;
    /// writes <out_dir>/<pi_name>.yaml.
    Pi(pi::PiArgs),
    /// The reference experiment end to end on the embedded default: simulate
    /// each subject's calibration, ingest it, cross-validate and train the
    /// estimators, run the closed-loop trials with the subject's linear
    /// regression in the loop (as the reference did) and again with its MLP,
    /// walk the online-training sessions, ingest and score everything, write
    /// the report.
    Reproduce(reproduce::ReproduceArgs),
    /// Score every standardized run of a folder with every PI definition:
    /// one EUROBENCH PI file per run and PI, and a tidy table of all values,
    /// under <out>/<protocol id>/<version>/<score id>/.
    Score(score::ScoreArgs),
    /// Score every submission below a root (folders with a submission.yaml:
    /// raw recordings and/or standardized runs): per-trial PI files,
    /// per-submission tables, leaderboards per protocol. Resumable; a bad
    /// trial is reported and the rest goes on (exit status 3 if any failed,
    /// 1 if the batch itself could not run).
    Batch(batch::BatchArgs),
    /// One trial of a batch, as `batch` runs it in a process of its own.
    #[command(hide = true)]
    BatchTrial(batch::BatchTrialArgs),
    /// Make EUROBENCH's entry points in DIR: `run_pi` and one `run_<pi id>`
    /// per PI definition, each a link to this binary (a container image's
    /// build runs it; no shell needed).
    #[command(hide = true)]
    EntryPoints(pi::EntryPointsArgs),
    /// Combine the outputs of `batch --shard` runs into what one run writes.
    Merge(batch::MergeArgs),
    /// Build the results site (static HTML that works opened from disk:
    /// boards, submissions, PI definitions, the data behind every table)
    /// from a batch's or a merge's output folder.
    Site(batch::SiteCmdArgs),
    /// Simulate a protocol's cohort on the virtual Wearable Walker: one MCAP
    /// session recording per subject and trial, plus subject and condition files.
    Simulate(simulate::SimulateArgs),
    /// Turn raw recordings (MCAP files, or folders of them) into standardized trials.
    Ingest(ingest::IngestArgs),
    /// Cross-validate a phase estimator on one trial's joint angles and gait
    /// events (any lab's EUROBENCH pair): K contiguous folds of equal duration.
    Cv(estimate::CvArgs),
    /// Train a phase estimator on one or more trials (pairs of joint angles
    /// and gait events) and write a model file (JSON) the driver can load.
    Train(estimate::TrainArgs),
    /// Validate standardized or EUROBENCH files (or every file below folders)
    /// and print what each holds, or its errors.
    Check(check::CheckArgs),
    /// Serve the simulated Wearable Walker over UDP in real time, in the
    /// device's wire format: the stand-in for the real exoskeleton. Prints
    /// the address it listens on, then, at the end, what it saw.
    DeviceSim(device::DeviceSimArgs),
    /// Make a session key file for the device link: 32 random bytes as hex,
    /// readable by its owner only. Give the same file to the host and the
    /// device (the testbed's `device.udp.key_file`, or `--key`).
    Keygen(device::KeygenArgs),
    /// Drive a device with a controller in the loop and record the session
    /// (MCAP): the real device or `device-sim` over UDP, the simulated
    /// device in process, or the replay of a recorded session.
    Drive(drive::DriveArgs),
    /// The EtherCAT bus of CiA 402 drives, as exobench's MainDevice sees it
    /// (`ethercat scan IFACE`).
    Ethercat(ethercat::EthercatArgs),
    /// Watch a lab's own ROS 2 session and score it live (`live --ros2`):
    /// its topics recorded as they come, scored with the live indicators,
    /// PI files at the end. Publishes on no ROS topic.
    Live(live::LiveArgs),
    /// Write the built-in protocol, testbeds and PI definitions out for
    /// editing (DIR/protocols/, DIR/testbeds/, DIR/pi_definitions/). Run
    /// from DIR, exobench then reads them in place of the built-in copies.
    Defaults(defaults::DefaultsArgs),
}

/// The command line, read from `argv[0]` too: EUROBENCH runs a PI as
/// `run_<pi id> ARGS...` (links to this binary, made by `entry-points`),
/// which is `exobench pi <pi id> ARGS...`; `run_pi ARGS...` is `exobench pi ARGS...`.
pub fn parse() -> Cli {
    Cli::parse_from(with_entry_point(std::env::args_os().collect()))
}

/// `args` with an entry point's name (`argv[0]`) turned into the command.
fn with_entry_point(mut args: Vec<OsString>) -> Vec<OsString> {
    let called = args
        .first()
        .and_then(|a| Path::new(a).file_name())
        .and_then(|n| n.to_str())
        .unwrap_or_default()
        .to_owned();
    let command: Vec<OsString> = match called.strip_prefix("run_") {
        Some("pi") => vec!["exobench".into(), "pi".into()],
        Some(pi) if pi.starts_with("pi_") => vec!["exobench".into(), "pi".into(), pi.into()],
        _ => return args,
    };
    args.splice(0..1.min(args.len()), command);
    args
}

/// Runs the command.
pub fn run(cli: Cli) -> anyhow::Result<Outcome> {
    match cli.command {
        Command::Pi(a) => pi::pi(a),
        Command::Reproduce(a) => reproduce::reproduce(a),
        Command::Score(a) => score::score(a),
        Command::Batch(a) => batch::batch(a),
        Command::BatchTrial(a) => batch::batch_trial(a),
        Command::EntryPoints(a) => pi::entry_points(a),
        Command::Merge(a) => batch::merge(a),
        Command::Site(a) => batch::site(a),
        Command::Simulate(a) => simulate::simulate(a),
        Command::Ingest(a) => ingest::ingest(a),
        Command::Cv(a) => estimate::cv(a),
        Command::Train(a) => estimate::train(a),
        Command::Check(a) => check::check(a),
        Command::DeviceSim(a) => device::device_sim(a),
        Command::Keygen(a) => device::keygen(a),
        Command::Drive(a) => drive::drive(a),
        Command::Ethercat(a) => ethercat::ethercat(a),
        Command::Live(a) => live::live(a),
        Command::Defaults(a) => defaults::defaults(a),
    }
}

/// Where a live session's scores go and who watches it: `drive`'s and
/// `live`'s.
#[derive(clap::Args)]
pub struct ViewArgs {
    /// Where the live scores' PI files go (default: `<recording stem>_pi/`).
    #[arg(long)]
    pub scores: Option<std::path::PathBuf>,
    /// No live panel on the terminal (it shows when stderr is one).
    #[arg(long)]
    pub no_panel: bool,
    /// Stream the session to Foxglove (WebSocket) at HOST:PORT, e.g. 127.0.0.1:8765.
    #[arg(long)]
    pub foxglove: Option<std::net::SocketAddr>,
    /// A token every live viewer must give (`ws://HOST:PORT/?token=…`):
    /// 16 to 256 of letters, digits and -._~. Read from the environment
    /// variable EXOBENCH_FOXGLOVE_TOKEN when not given here, which keeps
    /// it out of the process list.
    #[arg(long, requires = "foxglove")]
    pub foxglove_token: Option<String>,
    /// A browser origin the live view admits besides this machine's
    /// pages, file:// and https://app.foxglove.dev (repeatable), e.g.
    /// https://lichtblick.example.org.
    #[arg(long, requires = "foxglove")]
    pub foxglove_origin: Vec<String>,
}

impl ViewArgs {
    /// Whether the panel shows: asked for, and stderr a terminal.
    pub fn panel(&self) -> bool {
        use std::io::IsTerminal;
        !self.no_panel && std::io::stderr().is_terminal()
    }

    /// Who may watch the live view.
    pub fn access(&self) -> anyhow::Result<exobench::foxglove::Access> {
        Ok(exobench::foxglove::Access {
            token: self
                .foxglove_token
                .clone()
                .or_else(|| std::env::var("EXOBENCH_FOXGLOVE_TOKEN").ok())
                .map(|t| exobench::foxglove::Token::new(&t))
                .transpose()?,
            origins: self.foxglove_origin.clone(),
        })
    }
}

/// A bar of `len` items named `unit`, with elapsed time and ETA.
pub fn progress_bar(len: u64, unit: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    let template = format!("{{bar:40}} {{pos}}/{{len}} {unit}, {{elapsed}} (eta {{eta}})");
    bar.set_style(
        indicatif::ProgressStyle::with_template(&template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

pub use exobench::work::cores;

/// Controllers on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ControllerArg {
    /// No torque.
    None,
    /// Instant switch between LGF and RGF.
    Fsm,
    /// Smoothed switch.
    Sfsm,
    /// Continuous blend from φ̂.
    Blend,
}

/// The library's controller kind.
pub fn controller_kind(c: ControllerArg) -> exobench::config::protocol::ControllerKind {
    use exobench::config::protocol::ControllerKind;
    match c {
        ControllerArg::None => ControllerKind::None,
        ControllerArg::Fsm => ControllerKind::Fsm,
        ControllerArg::Sfsm => ControllerKind::Sfsm,
        ControllerArg::Blend => ControllerKind::Blend,
    }
}
