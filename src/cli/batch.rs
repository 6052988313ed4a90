//! `exobench batch`, `merge` and the hidden `batch-trial`: a facility's
//! submissions scored trial by trial, each in a process of its own.

use std::path::PathBuf;

use anyhow::{bail, Context};

use super::{cores, progress_bar, Outcome};

/// What a batch scores with: the PI definitions, and the facility's
/// protocols and testbeds that submissions name by id.
#[derive(clap::Args)]
pub struct FacilityArgs {
    /// PI definitions folder (default: pi_definitions/ if present here,
    /// else the built-in copies).
    #[arg(long)]
    pub definitions: Option<PathBuf>,
    /// A folder of the facility's protocols, `<id>.yaml`: a submission
    /// names its protocol by id (searched here, then among the built-in
    /// ones) or by a file inside its own folder. Repeat for more.
    #[arg(long)]
    pub protocols: Vec<PathBuf>,
    /// A folder of the facility's testbeds, as for `--protocols`.
    #[arg(long)]
    pub testbeds: Vec<PathBuf>,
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

/// How a results site is built (`batch --site`, `site`).
#[derive(clap::Args)]
pub struct SiteArgs {
    /// Show subject ids in the site as pseudonyms keyed by KEY_FILE (64 hex
    /// digits; `exobench keygen` makes one): the same key gives the same
    /// pseudonyms. Without KEY_FILE, a fresh random key: other pseudonyms
    /// at every build.
    #[arg(long, num_args = 0..=1, value_name = "KEY_FILE")]
    pub pseudonymize: Option<Option<PathBuf>>,
}

impl SiteArgs {
    fn key(&self) -> anyhow::Result<Option<exobench::transport::wire::Key>> {
        use exobench::transport::wire::Key;
        Ok(match &self.pseudonymize {
            None => None,
            Some(None) => Some(Key::generate()?),
            Some(Some(p)) => Some(Key::read(p)?),
        })
    }
}

/// Builds the site of batch output `batch` into `out`, and says so.
fn build_site(
    batch: PathBuf,
    out: PathBuf,
    pseudonyms: Option<exobench::transport::wire::Key>,
    defs: &std::collections::BTreeMap<String, exobench::config::pi_definition::Definition>,
) -> anyhow::Result<()> {
    let opts = exobench::site::SiteOptions {
        batch,
        out,
        pseudonyms,
    };
    let s = exobench::site::build(&opts, defs)?;
    if let Some(why) = &s.no_figures {
        eprintln!("site: no figures: {why}");
    }
    eprintln!(
        "site: {} boards, {} submissions, {} files in {}",
        s.boards,
        s.submissions,
        s.written.len(),
        opts.out.display()
    );
    println!("{}", opts.out.join("index.html").display());
    Ok(())
}

/// Build the results site (static HTML, works opened from disk) of a batch's
/// (or a merge's) output folder.
#[derive(clap::Args)]
pub struct SiteCmdArgs {
    /// The batch's output folder.
    pub batch: PathBuf,
    /// The site folder.
    #[arg(long, default_value = "outputs/site")]
    pub out: PathBuf,
    /// PI definitions folder (as for `batch`).
    #[arg(long)]
    pub definitions: Option<PathBuf>,
    #[command(flatten)]
    pub site: SiteArgs,
}

/// `exobench site`.
pub fn site(args: SiteCmdArgs) -> anyhow::Result<Outcome> {
    let defs = exobench::config::pi_definition::definitions_from(args.definitions.as_deref())?;
    build_site(args.batch, args.out, args.site.key()?, &defs)?;
    Ok(Outcome::Ok)
}

/// Score every submission below a root (folders with a submission.yaml:
/// raw recordings and/or standardized runs): per-trial PI files,
/// per-submission tables, leaderboards per protocol. Resumable; a bad
/// trial is reported and the rest goes on (exit status 3 if any failed,
/// 1 if the batch itself could not run).
#[derive(clap::Args)]
pub struct BatchArgs {
    /// The submissions root.
    pub root: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "outputs/batch")]
    pub out: PathBuf,
    /// Trials scored at once (default: the machine's cores).
    #[arg(short = 'j', long)]
    pub jobs: Option<usize>,
    /// Only shard i of N (0-based, by a stable hash of each trial); then
    /// `exobench merge` the shards' outputs.
    #[arg(long)]
    pub shard: Option<exobench::batch::Shard>,
    #[command(flatten)]
    pub facility: FacilityArgs,
    /// Seconds a trial may take: each runs in a process of its own,
    /// stopped past this and listed as a failure; the batch goes on.
    #[arg(long, default_value_t = 900.0)]
    pub trial_timeout: f64,
    /// Also build the results site into this folder (not with --shard:
    /// build it with `site` after `merge`).
    #[arg(long, value_name = "DIR", conflicts_with = "shard")]
    pub site: Option<PathBuf>,
    /// With --site: subject ids as keyed pseudonyms, as `site --pseudonymize`.
    #[arg(long, num_args = 0..=1, value_name = "KEY_FILE", requires = "site")]
    pub pseudonymize: Option<Option<PathBuf>>,
    /// Exit 0, not 3, when some trials failed (they are still listed in
    /// failures.csv and on stderr): for a scheduler that retries or fails
    /// a job on any other exit status, such as a Kubernetes Job.
    #[arg(long)]
    pub ok_with_failures: bool,
}

/// `exobench batch`.
pub fn batch(args: BatchArgs) -> anyhow::Result<Outcome> {
    let BatchArgs {
        root,
        out,
        jobs,
        shard,
        facility,
        trial_timeout,
        site,
        pseudonymize,
        ok_with_failures,
    } = args;
    use exobench::batch::{run_batch, BatchOptions, Runner};
    // The key is read (or made) before the batch runs, so a bad one stops it at once.
    let site_args = SiteArgs { pseudonymize };
    let key = site_args.key()?;
    let defs = exobench::config::pi_definition::definitions_from(facility.definitions.as_deref())?;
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
    for (name, list) in &s.ignored {
        eprintln!("{name}: ignored: {}", list.join(", "));
    }
    let outcome = batch_outcome(&s.failures, &s.written, ok_with_failures);
    if let Some(dir) = site {
        build_site(opts.out.clone(), dir, key, &defs)?;
    }
    Ok(outcome)
}

/// One trial of a batch, as `batch` runs it in a process of its own.
#[derive(clap::Args)]
pub struct BatchTrialArgs {
    /// The submissions root.
    pub root: PathBuf,
    /// The trial's submission folder.
    #[arg(long)]
    pub submission: PathBuf,
    /// The trial's name.
    #[arg(long)]
    pub trial: String,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub facility: FacilityArgs,
}

/// `exobench batch-trial`.
pub fn batch_trial(args: BatchTrialArgs) -> anyhow::Result<Outcome> {
    let BatchTrialArgs {
        root,
        submission,
        trial,
        out,
        facility,
    } = args;
    let defs = exobench::config::pi_definition::definitions_from(facility.definitions.as_deref())?;
    let facility = facility.facility();
    if exobench::batch::score_trial(&root, &submission, &trial, &facility, &defs, &out)? {
        println!("{}", exobench::batch::REUSED);
    }
    Ok(Outcome::Ok)
}

/// Combine the outputs of `batch --shard` runs into what one run writes.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// The shards' output folders (or one folder they all wrote to).
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "outputs/batch")]
    pub out: PathBuf,
    /// PI definitions folder (as for `batch`).
    #[arg(long)]
    pub definitions: Option<PathBuf>,
    /// Exit 0, not 3, when some trials failed (they are still listed in
    /// failures.csv and on stderr): for a scheduler that retries or fails
    /// a job on any other exit status, such as a Kubernetes Job.
    #[arg(long)]
    pub ok_with_failures: bool,
}

/// `exobench merge`.
pub fn merge(args: MergeArgs) -> anyhow::Result<Outcome> {
    let MergeArgs {
        shards,
        out,
        definitions,
        ok_with_failures,
    } = args;
    let defs = exobench::config::pi_definition::definitions_from(definitions.as_deref())?;
    let (n, failures, written) = exobench::batch::merge(&shards, &defs, &out)?;
    eprintln!(
        "merged {n} trial results from {} folder{}, {} failures",
        shards.len(),
        if shards.len() == 1 { "" } else { "s" },
        failures.len()
    );
    Ok(batch_outcome(&failures, &written, ok_with_failures))
}

/// `batch` and `merge`: the failures on stderr, the files written on
/// stdout, and the exit status.
fn batch_outcome(
    failures: &[exobench::batch::Failure],
    written: &[PathBuf],
    ok_with_failures: bool,
) -> Outcome {
    for f in failures {
        eprintln!("failed: {}: {}", f.id, f.reason);
    }
    for p in written {
        println!("{}", p.display());
    }
    if failures.is_empty() || ok_with_failures {
        Outcome::Ok
    } else {
        Outcome::PartlyFailed
    }
}
