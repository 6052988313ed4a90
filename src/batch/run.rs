//! Running the trials: in this process or each in a child, in shards,
//! one trial scored and its result written.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use super::discover::{
    discover, input_files, submission_at, trials_of, unread_of, Facility, Submission, Trial,
    TrialInput,
};
use super::merge::finish;
use super::result::{
    check_output, image, trial_dir, trial_key, write_submission_record, ResultKey, TrialResult,
};
use super::{BatchSummary, Failure, MANIFEST, RESULT};
use crate::config::pi_definition::{definitions_digest, Definition};
use crate::error::{Error, Result};
use crate::format::atomic::write_atomic;
use crate::format::naming::TrialName;
use crate::ingest::{ingest_mcap, IngestOptions, Source};
use crate::pi::aggregate::Score;
use crate::pi::engine::{score_run, ScoreOptions};

/// Shard `i` of `n` (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard.
    pub index: u32,
    /// Shards in all.
    pub count: u32,
}

impl std::str::FromStr for Shard {
    type Err = String;
    /// `i/N` with 0 ≤ i < N.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("`{s}`: give the shard as i/N, e.g. 0/4"))?;
        let index: u32 = i
            .trim()
            .parse()
            .map_err(|_| format!("`{i}` is not a shard number"))?;
        let count: u32 = n
            .trim()
            .parse()
            .map_err(|_| format!("`{n}` is not a shard count"))?;
        if count == 0 || index >= count {
            return Err(format!("shard {index}/{count}: need 0 <= i < N"));
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// The file in a batch's output where this shard says it has finished
    /// (written last) and lists its failures.
    pub fn summary_name(&self) -> String {
        format!("shard_{}_of_{}.json", self.index, self.count)
    }

    /// The file this shard writes as it starts and removes once its
    /// summary is written: left behind, it says the shard was cut short.
    pub fn started_name(&self) -> String {
        format!("shard_{}_of_{}.started", self.index, self.count)
    }
}

/// The shard a trial id falls in, of `count`: the first 8 bytes of its
/// SHA-256, so it is the same on every machine and in every run.
pub fn shard_of(id: &str, count: u32) -> u32 {
    (crate::digest::sha256_u64(id.as_bytes()) % u64::from(count.max(1))) as u32
}

/// What to score and where.
#[derive(Debug, Clone)]
pub struct BatchOptions {
    /// The submissions root.
    pub root: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Trials scored at once.
    pub workers: usize,
    /// Only this shard's trials, and no finishing (see [`super::merge()`]).
    pub shard: Option<Shard>,
    /// The facility's protocols and testbeds, by id.
    pub facility: Facility,
    /// Where each trial runs.
    pub runner: Runner,
}

/// Where a trial runs.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum Runner {
    /// In this process, on a worker thread (no time limit).
    #[default]
    InProcess,
    /// In a child process of `program` with `args`, in which
    /// [`SUBMISSION_ARG`] and [`TRIAL_ARG`] stand for the trial's submission
    /// folder and name; the child scores the trial with [`score_trial`]
    /// and prints [`REUSED`] when its result was still valid. A trial that
    /// runs past `timeout` is stopped (the child killed) and is a failure;
    /// the batch goes on.
    Process {
        /// The program (the exobench binary).
        program: PathBuf,
        /// Its arguments.
        args: Vec<String>,
        /// The longest a trial may take.
        timeout: std::time::Duration,
    },
}

/// In [`Runner::Process`]'s arguments: the trial's submission folder.
pub const SUBMISSION_ARG: &str = "{submission}";
/// In [`Runner::Process`]'s arguments: the trial's name.
pub const TRIAL_ARG: &str = "{trial}";
/// What a child prints when the trial's earlier result still held.
pub const REUSED: &str = "reused";

/// Runs one trial in a child process (see [`Runner::Process`]): whether its
/// result was reused.
pub(super) fn run_child(
    program: &Path,
    args: &[String],
    timeout: std::time::Duration,
    trial: &Trial,
    sub: &Submission,
) -> Result<bool> {
    use std::process::{Command, Stdio};
    let dir = sub.dir.to_string_lossy();
    let args: Vec<String> = args
        .iter()
        .map(|a| {
            a.replace(SUBMISSION_ARG, &dir)
                .replace(TRIAL_ARG, &trial.name)
        })
        .collect();
    let mut child = Command::new(program)
        .args(&args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| Error::io(program, e))?;
    // The pipes are read on threads, so a chatty child cannot block on them.
    fn drain<R: std::io::Read + Send + 'static>(p: Option<R>) -> std::thread::JoinHandle<String> {
        std::thread::spawn(move || {
            let mut s = String::new();
            if let Some(mut p) = p {
                let _ = p.read_to_string(&mut s);
            }
            s
        })
    }
    let out_t = drain(child.stdout.take());
    let err_t = drain(child.stderr.take());
    let start = std::time::Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().map_err(|e| Error::io(program, e))? {
            break st;
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            let _ = (out_t.join(), err_t.join());
            return Err(Error::Data(format!(
                "{}: timed out after {:.1} s: stopped",
                trial.id,
                timeout.as_secs_f64()
            )));
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    let stdout = out_t.join().unwrap_or_default();
    let stderr = err_t.join().unwrap_or_default();
    if status.success() {
        Ok(stdout.lines().any(|l| l.trim() == REUSED))
    } else {
        let why = stderr.trim();
        Err(Error::Data(if why.is_empty() {
            format!("{}: the trial's process ended with {status}", trial.id)
        } else {
            why.strip_prefix("error: ").unwrap_or(why).to_owned()
        }))
    }
}

/// Scores one trial, as a child process of [`Runner::Process`] does: the
/// submission in `dir` (below `root`), its trial named `name`. Whether its
/// earlier result was reused.
pub fn score_trial(
    root: &Path,
    dir: &Path,
    name: &str,
    facility: &Facility,
    defs: &BTreeMap<String, Definition>,
    out: &Path,
) -> Result<bool> {
    if !dir.starts_with(root) || std::fs::symlink_metadata(dir.join(MANIFEST)).is_err() {
        return Err(Error::in_field(dir, "", "not a submission below the root"));
    }
    let sub = submission_at(
        root,
        dir.to_path_buf(),
        facility,
        &facility.protocol_digests()?,
    );
    let trial = trials_of(&sub, 0)?
        .into_iter()
        .find(|t| t.name == name)
        .ok_or_else(|| Error::in_field(&sub.dir, "", format!("no trial `{name}`")))?;
    process(&trial, &sub, defs, &definitions_digest(defs), out)
}

/// The labels of the conditions of `scores`, from their condition files:
/// beside the trial's recording, in its standardized folder, or at the top
/// of its submission (the first folder that has a condition's file).
fn condition_labels(
    scores: &[Score],
    standardized: &Path,
    input: &TrialInput,
    submission: &Path,
) -> Result<BTreeMap<String, String>> {
    let mut ids: Vec<&str> = scores.iter().map(|s| s.condition.as_str()).collect();
    ids.sort_unstable();
    ids.dedup();
    let mut dirs: Vec<&Path> = Vec::new();
    if let TrialInput::Recording(p) = input {
        dirs.extend(p.parent());
    }
    dirs.extend([standardized, submission]);
    let mut out = BTreeMap::new();
    for dir in dirs {
        let missing: Vec<&str> = ids
            .iter()
            .copied()
            .filter(|i| !out.contains_key(*i))
            .collect();
        for (id, info) in crate::pi::aggregate::read_conditions(dir, &missing)? {
            let label = info.label();
            if !label.is_empty() {
                out.insert(id, label);
            }
        }
    }
    Ok(out)
}

/// Scores one trial and writes its result, or finds the result still
/// valid: whether it was reused.
pub(super) fn process(
    trial: &Trial,
    sub: &Submission,
    defs: &BTreeMap<String, Definition>,
    defs_digest: &str,
    out: &Path,
) -> Result<bool> {
    let r = sub.resolved.as_ref().map_err(|e| Error::Data(e.clone()))?;
    if let TrialInput::Refused(why) = &trial.input {
        return Err(Error::Data(why.clone()));
    }
    let dir = trial_dir(out, trial, sub);
    // A run killed outright left its temporary files here; this trial's
    // folder is this worker's alone.
    crate::format::atomic::remove_stale_temps(&dir)?;
    let (key, provenance) = trial_key(trial, sub, r, defs_digest)?;
    let result_path = dir.join(RESULT);
    if std::fs::read(&result_path)
        .ok()
        .and_then(|b| serde_json::from_slice::<ResultKey>(&b).ok())
        .is_some_and(|p| p.key == key)
    {
        return Ok(true);
    }
    let (input, runs) = match &trial.input {
        TrialInput::Recording(p) => {
            let src = Source::load(&r.testbed)?;
            let std_dir = dir.join("standardized");
            let opts = IngestOptions {
                out: std_dir.clone(),
                salvage: false,
                force: true,
                min_segment_s: 1.0,
            };
            // The runs of this ingest, not whatever an earlier one left.
            let report = ingest_mcap(p, &src, &opts)?;
            let runs = report
                .runs
                .iter()
                .map(|r| TrialName::parse(&format!("{r}_{}.csv", crate::names::TYPE_PHASE)))
                .collect::<Result<Vec<_>>>()?;
            (std_dir, runs)
        }
        TrialInput::Standardized(run) => (sub.dir.clone(), vec![run.clone()]),
        TrialInput::Refused(why) => return Err(Error::Data(why.clone())),
    };
    let opts = ScoreOptions {
        input,
        out: dir.clone(),
        protocol_id: r.protocol.id.clone(),
        protocol_version: r.protocol.version.clone(),
        protocol_file: r.protocol_file.clone(),
        overrides: r.protocol.pi_parameters.clone(),
        workers: 1,
        metadata: BTreeMap::new(),
        provenance: BTreeMap::new(),
        cancel: crate::work::Cancel::default(),
        only: None,
    };
    let mut scores = Vec::new();
    for run in &runs {
        scores.extend(score_run(run, &opts, defs, &dir)?);
    }
    let conditions = condition_labels(&scores, &opts.input, &trial.input, &sub.dir)?;
    let result = TrialResult {
        key,
        id: trial.id.clone(),
        submission: sub.name.clone(),
        lab: r.manifest.lab.clone(),
        controller: r.manifest.controller.clone(),
        estimator: r.manifest.estimator.clone(),
        manifest_sha256: r.manifest_sha256.clone(),
        protocol_id: r.protocol.id.clone(),
        protocol_version: r.protocol.version.clone(),
        protocol_sha256: r.protocol_sha256.clone(),
        official: r.official,
        runs: runs.iter().map(TrialName::run_prefix).collect(),
        scores,
        conditions,
        provenance,
    };
    let text = serde_json::to_vec(&result)
        .map_err(|e| Error::Data(format!("cannot encode {}: {e}", result_path.display())))?;
    let mut input = 0;
    for f in input_files(trial, sub)? {
        input += std::fs::metadata(&f).map_err(|e| Error::io(&f, e))?.len();
    }
    if let Err(e) = check_output(&dir, input, text.len() as u64) {
        // What broke the bound is not kept.
        std::fs::remove_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        return Err(e);
    }
    write_atomic(&result_path, &text)?;
    Ok(false)
}

/// Runs the batch; `progress(done, total)` after each trial.
pub fn run_batch(
    opts: &BatchOptions,
    defs: &BTreeMap<String, Definition>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<BatchSummary> {
    // A bad image name stops the batch here, not each trial.
    image()?;
    if let Some(sh) = opts.shard {
        // Rerun, the shard is unfinished until it ends: a merge meanwhile
        // must not take its earlier summary for this run's, and can name
        // the shard it waits for.
        let path = opts.out.join(sh.summary_name());
        if path.exists() {
            std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
        }
        let started = serde_json::json!({
            "pid": std::process::id(),
            "submissions": opts.root.display().to_string(),
        });
        write_atomic(
            &opts.out.join(sh.started_name()),
            started.to_string().as_bytes(),
        )?;
    }
    let subs = discover(&opts.root, &opts.facility)?;
    let mut summary = BatchSummary {
        submissions: subs.len(),
        ..BatchSummary::default()
    };
    let mut trials = Vec::new();
    for (i, s) in subs.iter().enumerate() {
        if let Err(e) = &s.resolved {
            // Nothing of it can be scored without its testbed and protocol.
            summary.failures.push(Failure {
                id: s.name.clone(),
                reason: e.clone(),
            });
            continue;
        }
        match trials_of(s, i) {
            Ok(t) => {
                if t.is_empty() {
                    summary.failures.push(Failure {
                        id: s.name.clone(),
                        reason: format!(
                            "{}: no trials (no *.mcap recording, no *_phase.csv run)",
                            s.dir.display()
                        ),
                    });
                }
                trials.extend(t);
                // Nothing in a submission is passed over without a word.
                let unread = unread_of(s)?;
                for (id, reason) in unread.refused {
                    summary.failures.push(Failure { id, reason });
                }
                if !unread.ignored.is_empty() {
                    summary.ignored.push((s.name.clone(), unread.ignored));
                }
            }
            Err(e) => summary.failures.push(Failure {
                id: s.name.clone(),
                reason: e.to_string(),
            }),
        }
    }
    if let Some(sh) = opts.shard {
        trials.retain(|t| shard_of(&t.id, sh.count) == sh.index);
        // A submission-level failure belongs to the shard of its name.
        summary
            .failures
            .retain(|f| shard_of(&f.id, sh.count) == sh.index);
    }
    summary.trials = trials.len();
    // Each submission's manifest once, which its results refer to by digest.
    let mut with_trials: Vec<usize> = trials.iter().map(|t| t.submission).collect();
    with_trials.dedup();
    for i in with_trials {
        if let Ok(r) = &subs[i].resolved {
            let ignored = summary
                .ignored
                .iter()
                .find(|(name, _)| *name == subs[i].name)
                .map_or(&[][..], |(_, list)| &list[..]);
            write_submission_record(&opts.out, &subs[i], r, ignored)?;
        }
    }
    let digest = definitions_digest(defs);
    let done = AtomicUsize::new(0);
    let outcomes: Vec<Result<bool>> = crate::work::map_ordered(&trials, opts.workers, |t| {
        let sub = &subs[t.submission];
        let r = match &opts.runner {
            Runner::InProcess => process(t, sub, defs, &digest, &opts.out),
            Runner::Process {
                program,
                args,
                timeout,
            } => run_child(program, args, *timeout, t, sub),
        };
        progress(done.fetch_add(1, Ordering::Relaxed) + 1, trials.len());
        r
    });
    // Only where each result is: the finishing reads them again one by
    // one, so memory does not grow with the trials.
    let mut results = Vec::new();
    for (t, o) in trials.iter().zip(outcomes) {
        let path = trial_dir(&opts.out, t, &subs[t.submission]).join(RESULT);
        match o {
            Ok(reused) => {
                if reused {
                    summary.reused += 1;
                } else {
                    summary.scored += 1;
                }
                results.push((t.id.clone(), path));
            }
            Err(e) => {
                // An earlier result no longer holds: gone, so that a merge
                // of this folder sees what this run saw.
                if path.exists() {
                    std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
                }
                summary.failures.push(Failure {
                    id: t.id.clone(),
                    reason: e.to_string(),
                });
            }
        }
    }
    summary.failures.sort_by(|a, b| a.id.cmp(&b.id));
    match opts.shard {
        Some(sh) => {
            let path = opts.out.join(sh.summary_name());
            let text = serde_json::to_vec_pretty(&summary.failures)
                .map_err(|e| Error::Data(format!("cannot encode {}: {e}", path.display())))?;
            write_atomic(&path, &text)?;
            summary.written.push(path);
            // Gone already where the same shard ran twice at once.
            let started = opts.out.join(sh.started_name());
            match std::fs::remove_file(&started) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(Error::io(&started, e))
                }
                _ => {}
            }
        }
        None => summary.written = finish(&results, &summary.failures, defs, &opts.out)?,
    }
    Ok(summary)
}
