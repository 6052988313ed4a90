//! The `exobench` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use clap::{Parser, Subcommand, ValueEnum};

use exobench::check::{check_file, expand, CheckOptions};
use exobench::format::{AngleSource, AngleUnit, GaitEvents, Tolerance, TrialName};
use exobench::ingest::{expand_inputs, ingest_mcap, ingest_tables, IngestOptions, Source};
use exobench::names;
use exobench::pi::gait::{gait_pi, Pairing};
use exobench::pi::PiFile;
use exobench::sim::cohort::{simulate, SimulateOptions};

#[derive(Parser)]
#[command(
    name = "exobench",
    version = exobench::version::BUILD,
    about = "EUROBENCH-style benchmarking of exoskeleton gait-phase estimation and control"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum PairingArg {
    /// As the upstream EUROBENCH gait-phase PI (k-th interval with k-th cycle).
    Upstream,
    /// Each interval with the gait cycle that contains it.
    Cycle,
}

#[derive(Clone, Copy, ValueEnum)]
enum UnitArg {
    Deg,
    Rad,
}

/// What a batch scores with: the PI definitions, and the facility's
/// protocols and testbeds that submissions name by id.
#[derive(clap::Args)]
struct FacilityArgs {
    /// PI definitions folder (default: pi_definitions/ if present here,
    /// else the built-in copies).
    #[arg(long)]
    definitions: Option<PathBuf>,
    /// A folder of the facility's protocols, `<id>.yaml`: a submission
    /// names its protocol by id (searched here, then among the built-in
    /// ones) or by a file inside its own folder. Repeat for more.
    #[arg(long)]
    protocols: Vec<PathBuf>,
    /// A folder of the facility's testbeds, as for `--protocols`.
    #[arg(long)]
    testbeds: Vec<PathBuf>,
}

impl FacilityArgs {
    /// The arguments that say the same to a child process.
    fn to_args(&self) -> Vec<String> {
        let mut args = Vec::new();
        if let Some(d) = &self.definitions {
            args.extend(["--definitions".into(), d.display().to_string()]);
        }
        for p in &self.protocols {
            args.extend(["--protocols".into(), p.display().to_string()]);
        }
        for t in &self.testbeds {
            args.extend(["--testbeds".into(), t.display().to_string()]);
        }
        args
    }

    fn facility(self) -> exobench::batch::Facility {
        exobench::batch::Facility {
            protocols: self.protocols,
            testbeds: self.testbeds,
        }
    }
}

/// Trials for the estimators: pairs of joint angles and gait events.
#[derive(clap::Args)]
struct TrialArgs {
    /// Joint angles CSV (EUROBENCH jointAngles); repeat, one per trial
    /// (for `cv`, one per subject), in the order of --events.
    #[arg(long, required = true)]
    angles: Vec<PathBuf>,
    /// Gait events YAML of the same trial; φ comes from them.
    #[arg(long, required = true)]
    events: Vec<PathBuf>,
    /// Columns of the six sagittal angles, `input=column` pairs, e.g.
    /// `l_hip=l_hip_x,l_knee=l_knee_x` (inputs: l_hip, l_knee, l_ankle,
    /// r_hip, r_knee, r_ankle; default the standardized `*_y` names).
    #[arg(long, default_value = "")]
    columns: String,
    /// Interpolate the angles onto this rate first, Hz.
    #[arg(long)]
    resample: Option<f64>,
}

impl TrialArgs {
    /// Each trial loaded, with its angles file.
    fn load(&self) -> anyhow::Result<Vec<(PathBuf, exobench::estimate::data::Loaded)>> {
        use exobench::estimate::data;
        if self.angles.len() != self.events.len() {
            bail!(
                "{} --angles but {} --events: give one events file per angles file",
                self.angles.len(),
                self.events.len()
            );
        }
        let map = data::ColumnMap::parse(&self.columns)?;
        self.angles
            .iter()
            .zip(&self.events)
            .map(|(a, e)| Ok((a.clone(), data::load(a, e, &map, self.resample)?)))
            .collect()
    }
}

#[derive(Subcommand)]
enum Command {
    /// Compute one PI, EUROBENCH style: inputs first, the output folder last;
    /// writes <out_dir>/<pi_name>.yaml.
    Pi {
        /// A gait PI (pi_gait_phase_duration, pi_cadence, pi_stride_time: from
        /// the gait events among the inputs) or a trial PI (pi_phase_accuracy,
        /// ...: from the run whose *_phase.csv is among the inputs, with the
        /// run's other files beside it).
        pi_name: String,
        /// Input files (the gait events file is picked among them), then the output folder.
        #[arg(required = true, num_args = 2..)]
        args: Vec<PathBuf>,
        /// How phase intervals are matched to gait cycles.
        #[arg(long, value_enum, default_value = "upstream")]
        pairing: PairingArg,
        /// Frame rate for gait events given as frame indices (CSV), Hz.
        #[arg(long, default_value_t = 100.0)]
        frame_rate: f64,
    },
    /// The reference experiment end to end on the embedded default: simulate
    /// each subject's calibration, ingest it, cross-validate and train the
    /// estimators, run the closed-loop trials with the subject's MLP in the
    /// loop, ingest and score everything, write the report.
    Reproduce {
        /// Output folder.
        #[arg(long, default_value = "outputs/reproduce")]
        out: PathBuf,
        /// Subjects (default: the protocol's 15).
        #[arg(long)]
        subjects: Option<u32>,
        /// Seed (default: the testbed's).
        #[arg(long)]
        seed: Option<u64>,
        /// The protocol.
        #[arg(long, default_value = exobench::defaults::PROTOCOL)]
        protocol: PathBuf,
        /// The simulated testbed.
        #[arg(long, default_value = exobench::defaults::SIM_TESTBED)]
        testbed: PathBuf,
        /// The device's testbed, whose ingest map reads the recordings.
        #[arg(long, default_value = exobench::defaults::DEVICE_TESTBED)]
        device: PathBuf,
        /// Factor on every trial's duration (1 = the protocol's).
        #[arg(long, default_value_t = 1.0)]
        duration_scale: f64,
    },
    /// Score every standardized run of a folder with every PI definition:
    /// one EUROBENCH PI file per run and PI, and a tidy table of all values,
    /// under <out>/<protocol id>/<version>/<score id>/.
    Score {
        /// Folder of standardized runs (what `ingest` wrote).
        input: PathBuf,
        /// The protocol (its id, version and PI parameter overrides).
        #[arg(long, default_value = exobench::defaults::PROTOCOL)]
        protocol: PathBuf,
        /// PI definitions folder (default: pi_definitions/ if present here,
        /// else the built-in copies).
        #[arg(long)]
        definitions: Option<PathBuf>,
        /// Output root.
        #[arg(long, default_value = "outputs")]
        out: PathBuf,
    },
    /// Score every submission below a root (folders with a submission.yaml:
    /// raw recordings and/or standardized runs): per-trial PI files,
    /// per-submission tables, leaderboards per protocol. Resumable; a bad
    /// trial is reported and the rest goes on (exit status 3 if any failed,
    /// 1 if the batch itself could not run).
    Batch {
        /// The submissions root.
        root: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "outputs/batch")]
        out: PathBuf,
        /// Trials scored at once (default: the machine's cores).
        #[arg(short = 'j', long)]
        jobs: Option<usize>,
        /// Only shard i of N (0-based, by a stable hash of each trial); then
        /// `exobench merge` the shards' outputs.
        #[arg(long)]
        shard: Option<exobench::batch::Shard>,
        #[command(flatten)]
        facility: FacilityArgs,
        /// Seconds a trial may take: each runs in a process of its own,
        /// stopped past this and listed as a failure; the batch goes on.
        #[arg(long, default_value_t = 900.0)]
        trial_timeout: f64,
    },
    /// One trial of a batch, as `batch` runs it in a process of its own.
    #[command(hide = true)]
    BatchTrial {
        /// The submissions root.
        root: PathBuf,
        /// The trial's submission folder.
        #[arg(long)]
        submission: PathBuf,
        /// The trial's name.
        #[arg(long)]
        trial: String,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        facility: FacilityArgs,
    },
    /// Combine the outputs of `batch --shard` runs into what one run writes.
    Merge {
        /// The shards' output folders (or one folder they all wrote to).
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "outputs/batch")]
        out: PathBuf,
        /// PI definitions folder (as for `batch`).
        #[arg(long)]
        definitions: Option<PathBuf>,
    },
    /// Simulate a protocol's cohort on the virtual Wearable Walker: one MCAP
    /// session recording per subject and trial, plus subject and condition files.
    Simulate {
        /// The protocol.
        #[arg(long, default_value = exobench::defaults::PROTOCOL)]
        protocol: PathBuf,
        /// The simulated testbed.
        #[arg(long, default_value = exobench::defaults::SIM_TESTBED)]
        testbed: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "outputs/sim")]
        out: PathBuf,
        /// Number of subjects (default: the protocol's).
        #[arg(long)]
        subjects: Option<u32>,
        /// Seed (default: the testbed's).
        #[arg(long)]
        seed: Option<u64>,
        /// Worker threads (default: the machine's cores).
        #[arg(long)]
        workers: Option<usize>,
    },
    /// Turn raw recordings (MCAP files, or folders of them) into standardized trials.
    Ingest {
        /// Recordings or folders.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// The testbed whose `ingest:` map reads them.
        #[arg(long, default_value = exobench::defaults::DEVICE_TESTBED)]
        testbed: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "outputs/standardized")]
        out: PathBuf,
        /// Keep every valid message before a cut or corruption, and say where it was.
        #[arg(long)]
        salvage: bool,
        /// Ingest again even when the manifest says nothing changed.
        #[arg(long)]
        force: bool,
        /// Stretches between gaps shorter than this are dropped, s.
        #[arg(long, default_value_t = 1.0)]
        min_segment: f64,
    },
    /// Cross-validate a phase estimator on one trial's joint angles and gait
    /// events (any lab's EUROBENCH pair): K contiguous folds of equal duration.
    Cv {
        #[command(flatten)]
        trials: TrialArgs,
        /// Which estimator.
        #[arg(long, value_enum)]
        estimator: exobench::estimate::Kind,
        /// Folds.
        #[arg(long, default_value_t = 5)]
        folds: usize,
        /// Seed of the network initialization.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Train a phase estimator on one or more trials (pairs of joint angles
    /// and gait events) and write a model file (JSON) the driver can load.
    Train {
        #[command(flatten)]
        trials: TrialArgs,
        /// Which estimator.
        #[arg(long, value_enum)]
        estimator: exobench::estimate::Kind,
        /// Seed of the network initialization.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The model file to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// Validate standardized or EUROBENCH files (or every file below folders)
    /// and print what each holds, or its errors.
    Check {
        /// Files or folders.
        #[arg(required = true)]
        paths: Vec<PathBuf>,
        /// Sagittal axis suffix of joint-angle columns in these files.
        #[arg(long, default_value = "y", value_parser = ["x", "y", "z"])]
        sagittal_axis: String,
        /// Declared unit of joint angles.
        #[arg(long, value_enum, default_value = "deg")]
        angle_unit: UnitArg,
        /// Explicit sagittal angle columns, `standard=source` pairs, e.g.
        /// `l_hip_y=hip_flexion_l,l_knee_y=knee_angle_l` (others follow --sagittal-axis).
        #[arg(long, default_value = "")]
        angle_map: String,
        /// Frame rate for gait events given as frame indices (CSV), Hz.
        #[arg(long, default_value_t = 100.0)]
        frame_rate: f64,
        /// Largest distance of a sample from the uniform time grid, fraction of a period.
        #[arg(long, default_value_t = 0.25)]
        jitter: f64,
    },
    /// Serve the simulated Wearable Walker over UDP in real time, in the
    /// device's wire format: the stand-in for the real exoskeleton. Prints
    /// the address it listens on, then, at the end, what it saw.
    DeviceSim {
        /// Address to listen on (default: the device testbed's
        /// `network.device`; port 0 picks a free one).
        #[arg(long)]
        listen: Option<String>,
        /// The simulated testbed.
        #[arg(long, default_value = exobench::defaults::SIM_TESTBED)]
        testbed: PathBuf,
        /// Which virtual subject walks.
        #[arg(long, default_value_t = 1)]
        subject: u32,
        /// Treadmill speed, km/h.
        #[arg(long, default_value_t = 2.0)]
        speed_kmh: f64,
        /// Stop after this many seconds (default: an hour of walking).
        #[arg(long)]
        duration: Option<f64>,
        /// Run this controller on the device itself, with the network the
        /// host pushes (commands in onboard mode; `drive --onboard`).
        #[arg(long, value_enum)]
        onboard: Option<ControllerArg>,
        /// The session key file (default: the device testbed's
        /// `network.key_file`; `exobench keygen` makes one).
        #[arg(long)]
        key: Option<PathBuf>,
    },
    /// Make a session key file for the device link: 32 random bytes as hex,
    /// readable by its owner only. Give the same file to the host and the
    /// device (the testbed's `network.key_file`, or `--key`).
    Keygen {
        /// The key file to create (it must not exist).
        #[arg(long)]
        out: PathBuf,
    },
    /// Drive a device with a controller in the loop and record the session
    /// (MCAP): the real device or `device-sim` over UDP, the simulated
    /// device in process, or the replay of a recorded session.
    Drive {
        /// `udp:<host:port>` (default: the testbed's `network.device`).
        #[arg(long, conflicts_with_all = ["sim", "replay"])]
        device: Option<String>,
        /// The simulated device in process, in real time (or `--fast`).
        #[arg(long, conflicts_with = "replay")]
        sim: bool,
        /// With `--sim`: as fast as possible on a virtual clock.
        #[arg(long, requires = "sim")]
        fast: bool,
        /// With `--sim`: the simulated testbed.
        #[arg(long, default_value = exobench::defaults::SIM_TESTBED)]
        sim_testbed: PathBuf,
        /// With `--sim`: which virtual subject walks.
        #[arg(long, default_value_t = 1)]
        subject: u32,
        /// With `--sim`: treadmill speed, km/h.
        #[arg(long, default_value_t = 2.0)]
        speed_kmh: f64,
        /// Replay a recorded session, or a standardized trial (its prefix or
        /// one of its files): its frames through the estimator and
        /// controller, the commands compared with the recorded ones.
        #[arg(long)]
        replay: Option<PathBuf>,
        /// The device testbed.
        #[arg(long, default_value = exobench::defaults::DEVICE_TESTBED)]
        testbed: PathBuf,
        /// The controller (default: a replay's recorded one, else blend).
        #[arg(long, value_enum)]
        controller: Option<ControllerArg>,
        /// A model file for φ̂ (default: a replay's recorded model, else the insoles' phase).
        #[arg(long)]
        model: Option<PathBuf>,
        /// The session recording.
        #[arg(long)]
        record: PathBuf,
        /// Seconds to drive (default: a whole replay, else 10).
        #[arg(long)]
        duration: Option<f64>,
        /// Where the live scores' PI files go (default: `<recording stem>_pi/`).
        #[arg(long)]
        scores: Option<PathBuf>,
        /// No live panel on the terminal (it shows when stderr is one).
        #[arg(long)]
        no_panel: bool,
        /// Stream the session to Foxglove (WebSocket) at HOST:PORT, e.g. 127.0.0.1:8765.
        #[arg(long)]
        foxglove: Option<std::net::SocketAddr>,
        /// A token every live viewer must give (`ws://HOST:PORT/?token=…`):
        /// 16 to 256 of letters, digits and -._~. Read from the environment
        /// variable EXOBENCH_FOXGLOVE_TOKEN when not given here, which keeps
        /// it out of the process list.
        #[arg(long, requires = "foxglove")]
        foxglove_token: Option<String>,
        /// A browser origin the live view admits besides this machine's
        /// pages, file:// and https://app.foxglove.dev (repeatable), e.g.
        /// https://lichtblick.example.org.
        #[arg(long, requires = "foxglove")]
        foxglove_origin: Vec<String>,
        /// φ̂ from the online trainer, retrained every 20 s beside the tick
        /// (starting from --model when it is an MLP).
        #[arg(long)]
        online: bool,
        /// The device runs the estimator and controller itself; the host
        /// pushes the network's weights (`device-sim --onboard`).
        #[arg(long)]
        onboard: bool,
        /// The session key file for a device over UDP (default: the
        /// testbed's `network.key_file`; `exobench keygen` makes one).
        #[arg(long)]
        key: Option<PathBuf>,
    },
    /// Write the built-in protocol, testbeds and PI definitions out for
    /// editing (DIR/protocols/, DIR/testbeds/, DIR/pi_definitions/). Run
    /// from DIR, exobench then reads them in place of the built-in copies.
    Defaults {
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
}

/// Controllers on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum ControllerArg {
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
fn controller_kind(c: ControllerArg) -> exobench::protocol::ControllerKind {
    use exobench::protocol::ControllerKind;
    match c {
        ControllerArg::None => ControllerKind::None,
        ControllerArg::Fsm => ControllerKind::Fsm,
        ControllerArg::Sfsm => ControllerKind::Sfsm,
        ControllerArg::Blend => ControllerKind::Blend,
    }
}

/// `exobench drive`: one session through [`exobench::driver::live::drive`];
/// Ctrl-C (or SIGTERM) ends it with zero torque and a finished recording.
fn drive(opts: &exobench::driver::live::DriveOptions) -> anyhow::Result<ExitCode> {
    use exobench::driver::SessionEnd;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing the Ctrl-C handler")?;
    }
    let r = exobench::driver::live::drive(opts, &stop)?;
    let s = &r.stats;
    let why = match r.end {
        SessionEnd::DeviceFinished => "the device finished",
        SessionEnd::Ticks => "the session's duration was reached",
        SessionEnd::Stopped => "stopped (signal)",
    };
    eprintln!(
        "drive: {} ({}{}); {} ticks, {} without a new frame, {} missed deadlines, watchdog tripped \
         {} times ({} ticks at zero torque); {} ticks recorded, {} dropped",
        why,
        r.controller.kind.name(),
        r.model
            .as_ref()
            .map(|m| format!(", φ̂ from {}", m.display()))
            .unwrap_or_default(),
        s.ticks,
        s.no_frame,
        s.missed_deadlines,
        s.watchdog_trips,
        s.fault_ticks,
        r.recording.ticks,
        r.recording.dropped,
    );
    let us = |x: f64| x * 1e6;
    eprintln!(
        "drive: tick work p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs; start lateness p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
        us(s.compute.quantile(0.5)),
        us(s.compute.quantile(0.99)),
        us(s.compute.max()),
        us(s.lateness.quantile(0.5)),
        us(s.lateness.quantile(0.99)),
        us(s.lateness.max()),
    );
    if let Some(l) = r.link {
        eprintln!("drive: link {l:?}");
    }
    let view = exobench::pi::live::LiveView {
        values: r.scores.clone(),
        ..Default::default()
    };
    let p = view.phase_scores().unwrap_or([f64::NAN; 4]);
    eprintln!(
        "scores: accuracy {:.2} % (last 5 s {:.2} %), RMSE {:.3} (last 5 s {:.3}); cuff force RMS {:.1} N; \
         transition peak torque rate {:.0} N.m/s; {} PI files in {}{}",
        p[2],
        p[0],
        p[3],
        p[1],
        view.column_mean(names::pi::INTERACTION_FORCE, "rms").unwrap_or(f64::NAN),
        view.column_mean(names::pi::TRANSITION_TORQUE_JERK, "transition_peak_rate")
            .unwrap_or(f64::NAN),
        r.scores.len(),
        r.scores_dir.display(),
        if r.unscored > 0 {
            format!(" ({} ticks not scored: the scorer fell behind)", r.unscored)
        } else {
            String::new()
        }
    );
    println!("{}", r.recording.path.display());
    if let Some(c) = r.replay {
        match c.first {
            None => eprintln!(
                "replay: {} commands compared, all identical to the recording",
                c.compared
            ),
            Some(d) => eprintln!(
                "replay: {} of {} commands differ from the recording (RMS {:.6} N.m, largest {:.6} N.m); first at {d}",
                c.differing, c.compared, c.rms_nm(), c.max_abs_nm
            ),
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// One cross-validation as a table.
fn print_cv(
    r: &exobench::estimate::cv::CvReport,
    angles: &std::path::Path,
    unlabelled: usize,
    folds: usize,
) {
    println!(
        "{}: {} on {} samples ({unlabelled} unlabelled left out), {folds} contiguous folds",
        angles.display(),
        r.estimator,
        r.samples
    );
    println!("fold  samples   rmse    accuracy  train s");
    for (i, f) in r.folds.iter().enumerate() {
        println!(
            "{:>4}  {:>7}  {:.4}  {:>7.2} %  {:.3}",
            i + 1,
            f.samples,
            f.rmse,
            100.0 * f.accuracy,
            f.train_seconds
        );
    }
    println!(
        "mean           {:.4}  {:>7.2} %  {:.3}",
        r.mean.rmse,
        100.0 * r.mean.accuracy,
        r.mean.train_seconds
    );
    println!(
        "confusion (rows true −1/0/+1, columns estimated): {:?}",
        r.confusion
    );
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            // 1: an error; 2 is clap's, for a usage error; 3 a batch that
            // partly failed.
            eprintln!("error: {}", report(&e));
            ExitCode::from(1)
        }
    }
}

/// A bar of `len` items named `unit`, with elapsed time and ETA.
fn progress_bar(len: u64, unit: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    let template = format!("{{bar:40}} {{pos}}/{{len}} {unit}, {{elapsed}} (eta {{eta}})");
    bar.set_style(
        indicatif::ProgressStyle::with_template(&template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// The cores this process may use.
fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The error and its causes on one line, each cause once: the library's
/// messages already end with the operating system's error they wrap, which
/// `{:#}` would print a second time.
fn report(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.ends_with(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Pi {
            pi_name,
            mut args,
            pairing,
            frame_rate,
        } => {
            let out_dir = args.pop().context("no output folder")?;
            if names::pi::TRIAL.contains(&pi_name.as_str()) {
                // A trial PI: the run is named by its phase file among the inputs.
                let suffix = format!("_{}.csv", names::TYPE_PHASE);
                let phase = args
                    .iter()
                    .find(|a| a.to_string_lossy().ends_with(&suffix))
                    .with_context(|| {
                        format!("{pi_name} reads a run: give its *{suffix} among the inputs")
                    })?;
                let text = phase.to_string_lossy();
                let prefix = PathBuf::from(&text[..text.len() - suffix.len()]);
                let defs = exobench::pi::definition::definitions_from(None)?;
                let def = defs
                    .get(&pi_name)
                    .with_context(|| format!("no definition of {pi_name}"))?;
                let samples = exobench::pi::sample::read_trial(&prefix)?;
                let value =
                    exobench::pi::engine::trial_pi(def, &Default::default(), &def.path, &samples)?
                        .context("not a trial PI")?;
                let out = out_dir.join(format!("{pi_name}.yaml"));
                PiFile::new(value).write(&out)?;
                println!("{}", out.display());
                return Ok(ExitCode::SUCCESS);
            }
            if !names::pi::ALL.contains(&pi_name.as_str()) {
                bail!(
                    "unknown PI `{pi_name}`; known: {}, {}",
                    names::pi::ALL.join(", "),
                    names::pi::TRIAL.join(", ")
                );
            }
            let events_file = pick_events(&args)?;
            let (events, _) = GaitEvents::read(&events_file, Some(frame_rate))?;
            events.validate(&events_file, None)?;
            let pairing = match pairing {
                PairingArg::Upstream => Pairing::Upstream,
                PairingArg::Cycle => Pairing::Cycle,
            };
            let value = gait_pi(&pi_name, &events, pairing).context("unknown PI")?;
            let out = out_dir.join(format!("{pi_name}.yaml"));
            PiFile::new(value).write(&out)?;
            println!("{}", out.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Cv {
            trials,
            estimator,
            folds,
            seed,
            json,
        } => {
            use exobench::estimate::{cv, AnyParams};
            let params = AnyParams::defaults(estimator, seed);
            let mut reports = Vec::new();
            for (a, loaded) in trials.load()? {
                let r = cv::cross_validate(&params, &loaded.data, folds)?;
                if !json {
                    print_cv(&r, &a, loaded.unlabelled, folds);
                }
                reports.push(r);
            }
            if reports.len() == 1 {
                if json {
                    println!("{}", serde_json::to_string(&reports[0])?);
                }
            } else {
                let o = cv::OverSubjects::new(reports);
                if json {
                    println!("{}", serde_json::to_string(&o)?);
                } else {
                    println!(
                        "over {} subjects: rmse {:.4} ± {:.4}, accuracy {:.2} ± {:.2} %",
                        o.subjects.len(),
                        o.mean.rmse,
                        o.sd.rmse,
                        100.0 * o.mean.accuracy,
                        100.0 * o.sd.accuracy
                    );
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Train {
            trials,
            estimator,
            seed,
            out,
        } => {
            use exobench::estimate::{cv::Scores, data, file::ModelFile, AnyParams, Dataset};
            let map = data::ColumnMap::parse(&trials.columns)?;
            let mut all = Dataset::default();
            for (_, l) in trials.load()? {
                all.rate_hz = l.data.rate_hz;
                all.x.extend(l.data.x);
                all.y.extend(l.data.y);
            }
            let params = AnyParams::defaults(estimator, seed);
            let start = std::time::Instant::now();
            let model = params.fit(&all)?;
            let s = Scores::of(&model, &all);
            let trained_on = trials
                .angles
                .iter()
                .chain(&trials.events)
                .map(|p| p.display().to_string())
                .collect();
            ModelFile::new(params, model, map.0.to_vec(), trained_on).write(&out)?;
            println!(
                "{} trained on {} samples in {:.2} s (training data: rmse {:.4}, accuracy {:.2} %): {}",
                estimator.name(),
                all.len(),
                start.elapsed().as_secs_f64(),
                s.rmse,
                100.0 * s.accuracy,
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Reproduce {
            out,
            subjects,
            seed,
            protocol,
            testbed,
            device,
            duration_scale,
        } => {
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
            let defs = exobench::pi::definition::definitions_from(None)?;
            let t0 = std::time::Instant::now();
            let bars = indicatif::MultiProgress::new();
            let style = indicatif::ProgressStyle::with_template(
                "{prefix:>12} [{bar:30}] {pos}/{len} {elapsed}",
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
            let summary = reproduce(&opts, &defs, &|stage, done, total| {
                let b = match stage {
                    Stage::Calibration => &b1,
                    Stage::ClosedLoop => &b2,
                    Stage::Scoring => &b3,
                };
                b.set_length(total as u64);
                b.set_position(done as u64);
            })?;
            for b in [&b1, &b2, &b3] {
                b.finish();
            }
            for c in &summary.checks {
                eprintln!(
                    "{} {}: {}",
                    if c.holds { "✓" } else { "✗" },
                    c.claim,
                    c.ours
                );
            }
            eprintln!(
                "reproduced {} subjects in {:.1} s; report:",
                summary.subjects,
                t0.elapsed().as_secs_f64()
            );
            println!("{}", summary.report.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Score {
            input,
            protocol,
            definitions,
            out,
        } => {
            use exobench::pi::engine::{score_dir, ScoreOptions};
            let p = exobench::protocol::Protocol::load(&protocol)?;
            let defs = exobench::pi::definition::definitions_from(definitions.as_deref())?;
            let opts = ScoreOptions {
                input,
                out,
                protocol_id: p.id.clone(),
                protocol_version: p.version.clone(),
                protocol_file: protocol,
                overrides: p.pi_parameters.clone(),
                workers: cores(),
                metadata: Default::default(),
                provenance: Default::default(),
            };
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
            Ok(ExitCode::SUCCESS)
        }
        Command::Batch {
            root,
            out,
            jobs,
            shard,
            facility,
            trial_timeout,
        } => {
            use exobench::batch::{run_batch, BatchOptions, Runner};
            let defs = exobench::pi::definition::definitions_from(facility.definitions.as_deref())?;
            if !(trial_timeout.is_finite() && trial_timeout > 0.0) {
                bail!("--trial-timeout {trial_timeout}: a number of seconds above 0");
            }
            // Each trial in a child process of this binary, so one that
            // never ends can be stopped.
            let mut args: Vec<String> = vec![
                "batch-trial".into(),
                root.display().to_string(),
                "--submission".into(),
                exobench::batch::SUBMISSION_ARG.into(),
                "--trial".into(),
                exobench::batch::TRIAL_ARG.into(),
                "--out".into(),
                out.display().to_string(),
            ];
            args.extend(facility.to_args());
            let opts = BatchOptions {
                root,
                out,
                workers: jobs.unwrap_or_else(cores),
                shard,
                facility: facility.facility(),
                runner: Runner::Process {
                    program: std::env::current_exe().context("finding the exobench binary")?,
                    args,
                    timeout: std::time::Duration::from_secs_f64(trial_timeout),
                },
            };
            let bar = progress_bar(0, "trials");
            let t0 = std::time::Instant::now();
            let s = run_batch(&opts, &defs, &|done, total| {
                bar.set_length(total as u64);
                bar.set_position(done as u64);
            })?;
            bar.finish_and_clear();
            eprintln!(
                "{} submissions, {} trials{}: {} scored, {} unchanged, {} failed, in {:.2} s",
                s.submissions,
                s.trials,
                shard.map_or(String::new(), |sh| format!(
                    " in shard {}/{}",
                    sh.index, sh.count
                )),
                s.scored,
                s.reused,
                s.failures.len(),
                t0.elapsed().as_secs_f64()
            );
            Ok(batch_outcome(&s.failures, &s.written))
        }
        Command::Merge {
            shards,
            out,
            definitions,
        } => {
            let defs = exobench::pi::definition::definitions_from(definitions.as_deref())?;
            let (n, failures, written) = exobench::batch::merge(&shards, &defs, &out)?;
            eprintln!(
                "merged {n} trial results from {} folders, {} failures",
                shards.len(),
                failures.len()
            );
            Ok(batch_outcome(&failures, &written))
        }
        Command::Simulate {
            protocol,
            testbed,
            out,
            subjects,
            seed,
            workers,
        } => {
            let opts = SimulateOptions {
                protocol,
                testbed,
                out: out.clone(),
                subjects,
                seed,
                workers: workers.unwrap_or_else(cores),
            };
            let bar = progress_bar(0, "sessions");
            let start = std::time::Instant::now();
            let summary = simulate(&opts, &|done, total| {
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
            Ok(ExitCode::SUCCESS)
        }
        Command::Ingest {
            inputs,
            testbed,
            out,
            salvage,
            force,
            min_segment,
        } => {
            let src = Source::load(&testbed)?;
            let opts = IngestOptions {
                out: out.clone(),
                salvage,
                force,
                min_segment_s: min_segment,
            };
            // MCAP recordings are one trial each; table files (CSV, .mot, .sto)
            // form one trial per folder given, and the table files given by
            // name one more, as the testbed's table map pairs them.
            let mut jobs: Vec<Vec<PathBuf>> = Vec::new();
            let mut explicit_tables = Vec::new();
            for input in &inputs {
                let is_mcap = |f: &PathBuf| exobench::ingest::is_recording(f);
                if input.is_dir() {
                    let (mcaps, tables): (Vec<PathBuf>, Vec<PathBuf>) =
                        expand_inputs(std::slice::from_ref(input))?
                            .into_iter()
                            .partition(is_mcap);
                    jobs.extend(mcaps.into_iter().map(|f| vec![f]));
                    if !tables.is_empty() {
                        jobs.push(tables);
                    }
                } else if is_mcap(input) {
                    jobs.push(vec![input.clone()]);
                } else {
                    explicit_tables.push(input.clone());
                }
            }
            if !explicit_tables.is_empty() {
                jobs.push(explicit_tables);
            }
            let bar = progress_bar(jobs.len() as u64, "trials");
            let (mut done, mut fresh, mut failed, mut messages) = (0, 0, 0, 0u64);
            let start = std::time::Instant::now();
            for job in &jobs {
                let first = &job[0];
                let result = if exobench::ingest::is_recording(first) {
                    ingest_mcap(first, &src, &opts)
                } else {
                    ingest_tables(job, &src, &opts)
                };
                match result {
                    Ok(r) if r.up_to_date => fresh += 1,
                    Ok(r) => {
                        done += 1;
                        messages += r.messages;
                        if let Some(cut) = &r.cut {
                            bar.suspend(|| println!("salvaged {}: cut at {cut}", first.display()));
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
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
        Command::DeviceSim {
            listen,
            testbed,
            subject,
            speed_kmh,
            duration,
            onboard,
            key,
        } => {
            use exobench::device::guard::{Guard, Limits};
            use exobench::device::udp::DeviceServer;
            use exobench::protocol::SpeedProfile;
            use exobench::sim::device::SimDevice;
            use exobench::testbed::SimTestbed;
            let (sim, device_testbed) = SimTestbed::load(&testbed)?;
            let listen = listen.unwrap_or_else(|| device_testbed.network.device.clone());
            let addr: std::net::SocketAddr = listen
                .parse()
                .with_context(|| format!("--listen {listen}: not an address"))?;
            let subjects = exobench::sim::subject::cohort(
                &sim.population,
                sim.seed,
                subject.max(1),
                sim.sensors.fsr_gain_sd,
            );
            let who = subjects.last().context("no subject")?;
            let dt = 1.0 / f64::from(device_testbed.rates.control_hz);
            let walk = duration.unwrap_or(3600.0) + 1.0;
            let mut dev = SimDevice::new(
                &sim,
                &device_testbed,
                who,
                SpeedProfile::treadmill(&[speed_kmh], walk, 2.0),
                dt,
                1,
            );
            let key = exobench::device::wire::Key::resolve(
                key.as_deref(),
                device_testbed.network.key_file.as_deref(),
                &testbed,
            )?;
            let server = DeviceServer::bind(addr, key)?;
            let mut guard = Guard::new(Limits::of(&device_testbed));
            println!("{}", server.local_addr());
            use std::io::Write;
            std::io::stdout().flush()?;
            let stop = std::sync::atomic::AtomicBool::new(false);
            let watchdog = f64::from(device_testbed.network.watchdog_ms) / 1000.0;
            let mut own = onboard.map(|k| {
                use exobench::control::Controller;
                use exobench::protocol::ControllerParams;
                exobench::device::onboard::Onboard::new(
                    Controller::new(ControllerParams::of(controller_kind(k)), &device_testbed),
                    exobench::phase::InsolePhase::new(
                        device_testbed.insoles.contact_on_n,
                        device_testbed.insoles.contact_off_n,
                    ),
                    dt,
                )
            });
            let c = server.run_with(
                &mut dev,
                &mut guard,
                dt,
                duration,
                watchdog,
                &stop,
                own.as_mut(),
            )?;
            let r = guard.report();
            eprintln!(
                "device-sim: {} frames sent, {} commands, {} controls, {} dropped ({} from \
                 other hosts), {} ticks without commands; {} weight updates taken, {} refused; \
                 safety: {} unauthentic, {} replayed, {} commands clamped, {} refused, {} \
                 watchdog trips",
                c.frames,
                c.commands,
                c.controls,
                c.dropped,
                c.foreign,
                c.watchdog_ticks,
                c.weight_updates,
                c.weights_refused,
                r.auth_failed,
                r.replayed,
                r.clamped,
                r.refused,
                r.watchdog
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Drive {
            device,
            sim,
            fast,
            sim_testbed,
            subject,
            speed_kmh,
            replay,
            testbed,
            controller,
            model,
            record,
            duration,
            scores,
            no_panel,
            foxglove,
            foxglove_token,
            foxglove_origin,
            online,
            onboard,
            key,
        } => {
            use exobench::driver::live::{DriveOptions, Source};
            use std::io::IsTerminal;
            let source = if sim {
                Source::Sim {
                    testbed: sim_testbed,
                    subject,
                    speed_kmh,
                    fast,
                }
            } else if let Some(p) = replay {
                Source::Replay(p)
            } else {
                let spec = match device {
                    Some(d) => d,
                    None => format!(
                        "udp:{}",
                        exobench::testbed::Testbed::load(&testbed)?.network.device
                    ),
                };
                let peer = spec
                    .strip_prefix("udp:")
                    .with_context(|| format!("--device {spec}: give udp:<host:port>"))?;
                Source::Udp(
                    peer.parse()
                        .with_context(|| format!("--device {spec}: not an address"))?,
                )
            };
            let controller = controller.map(controller_kind);
            drive(&DriveOptions {
                source,
                testbed,
                controller,
                model,
                record,
                duration,
                scores,
                panel: !no_panel && std::io::stderr().is_terminal(),
                foxglove,
                foxglove_access: exobench::record::foxglove::Access {
                    token: foxglove_token
                        .or_else(|| std::env::var("EXOBENCH_FOXGLOVE_TOKEN").ok())
                        .map(|t| exobench::record::foxglove::Token::new(&t))
                        .transpose()?,
                    origins: foxglove_origin,
                },
                online,
                onboard,
                key,
            })
        }
        Command::Check {
            paths,
            sagittal_axis,
            angle_unit,
            angle_map,
            frame_rate,
            jitter,
        } => {
            let unit = match angle_unit {
                UnitArg::Deg => AngleUnit::Degrees,
                UnitArg::Rad => AngleUnit::Radians,
            };
            let axis = sagittal_axis.chars().next().unwrap_or('y');
            let opts = CheckOptions {
                angles: AngleSource::sagittal_axis(axis, unit).with_map(&angle_map)?,
                frame_rate,
                tolerance: Tolerance { jitter },
            };
            let files = expand(&paths)?;
            let (mut ok, mut bad) = (0, 0);
            for f in &files {
                match check_file(f, &opts) {
                    Ok(r) => {
                        ok += 1;
                        println!("ok    {r}");
                    }
                    Err(e) => {
                        bad += 1;
                        println!("ERROR {e}");
                    }
                }
            }
            println!("{ok} valid, {bad} with errors");
            Ok(if bad == 0 {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
        Command::BatchTrial {
            root,
            submission,
            trial,
            out,
            facility,
        } => {
            let defs = exobench::pi::definition::definitions_from(facility.definitions.as_deref())?;
            let facility = facility.facility();
            if exobench::batch::score_trial(&root, &submission, &trial, &facility, &defs, &out)? {
                println!("{}", exobench::batch::REUSED);
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Keygen { out } => {
            exobench::device::wire::Key::create(&out)?;
            println!("{}", out.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Defaults { out } => {
            for p in exobench::defaults::write_all(&out)? {
                println!("{}", p.display());
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// The gait-events file among the PI's inputs: the one named `*gaitEvents*`,
/// or the only input.
fn pick_events(inputs: &[PathBuf]) -> anyhow::Result<PathBuf> {
    let named: Vec<&PathBuf> = inputs
        .iter()
        .filter(|p| {
            p.file_name()
                .and_then(|n| TrialName::parse(&n.to_string_lossy()).ok())
                .is_some_and(|n| n.kind.starts_with(names::TYPE_GAIT_EVENTS))
        })
        .collect();
    match (named.as_slice(), inputs) {
        ([one], _) => Ok((*one).clone()),
        ([], [only]) => Ok(only.clone()),
        ([], _) => bail!("no gait events file (named *_gaitEvents.yaml) among the inputs"),
        _ => bail!("several gait events files among the inputs; give one"),
    }
}

/// `batch` and `merge`: the failures on stderr, the files written on
/// stdout, and the exit status.
fn batch_outcome(failures: &[exobench::batch::Failure], written: &[PathBuf]) -> ExitCode {
    for f in failures {
        eprintln!("failed: {}: {}", f.id, f.reason);
    }
    for p in written {
        println!("{}", p.display());
    }
    if failures.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(exobench::batch::SOME_FAILED)
    }
}
