//! `exobench batch`: every submission of a facility scored the same way.
//!
//! A submission is a folder with a `submission.yaml` ([`Manifest`]: lab,
//! device testbed, protocol, controller and estimator under test) and its
//! trials: raw recordings (`*.mcap`, ingested with the testbed's map) and
//! standardized runs (`*_phase.csv` with the run's other files). A trial is
//! the unit of work: workers take trials in turn, so memory holds a few
//! trials, not the submissions.
//!
//! Per trial, under `<out>/submissions/<submission>/<trial>/`: the
//! standardized files of a recording (`standardized/`), one EUROBENCH PI
//! file per run and PI (`trials/<run>/<pi>.yaml`) and `result.json` (its
//! key and every number). The key is a digest of the trial's input files,
//! the testbed, the protocol, the PI definitions and the exobench version: a
//! trial whose key is unchanged is not scored again. A trial that fails is
//! reported with its reason and the batch goes on.
//!
//! Then ([`finish`]): per submission `scores.csv`, the leaderboards
//! ([`leaderboard`]) and `failures.csv`. With `--shard i/N` a run takes only
//! the trials whose stable hash falls in shard i ([`shard_of`]) and leaves
//! the finishing to `exobench merge`, which reads every shard's results and
//! writes what a single run writes.

pub mod leaderboard;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use serde::{Deserialize, Serialize};

use crate::config::pi_definition::{definitions_digest, Definition};
use crate::config::protocol::Protocol;
use crate::defaults::sha256_config;
use crate::digest::{sha256, sha256_file, Digest};
use crate::error::{Error, Result};
use crate::format::atomic::write_atomic;
use crate::format::folder::{self, Kind, Rule};
use crate::format::naming::TrialName;
use crate::format::yaml::read_typed;
use crate::ingest::{ingest_mcap, IngestOptions, Source};
use crate::pi::aggregate::Score;
use crate::pi::engine::{find_runs, score_run, ScoreOptions};

/// The manifest file of a submission folder.
pub const MANIFEST: &str = "submission.yaml";
/// A trial's result file.
pub const RESULT: &str = "result.json";
/// Exit status of `batch` and `merge` when some trials failed (they are
/// listed; everything else was written): distinct from 1, the batch itself
/// failing, so schedulers can tell the two apart.
pub const SOME_FAILED: u8 = 3;

/// `submission.yaml`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The submitting lab.
    pub lab: String,
    /// The device's testbed (its ingest map reads the recordings): an id of
    /// the facility's testbeds (`wearable_walker`), or a YAML file inside
    /// the submission folder.
    pub testbed: PathBuf,
    /// The protocol: an id of the facility's protocols (`exosmooth`), or a
    /// YAML file inside the submission folder.
    pub protocol: PathBuf,
    /// The controller under test.
    pub controller: String,
    /// The phase estimator under test.
    pub estimator: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
}

/// A submission's manifest with its files found and loaded.
#[derive(Debug, Clone)]
pub struct Resolved {
    /// The manifest.
    pub manifest: Manifest,
    /// The testbed file.
    pub testbed: PathBuf,
    /// The protocol file.
    pub protocol_file: PathBuf,
    /// The protocol.
    pub protocol: Protocol,
    /// The SHA-256 of the protocol's text.
    pub protocol_sha256: String,
    /// Whether it is one of the facility's protocols, compared by content:
    /// only those trials are ranked on the facility's boards.
    pub official: bool,
}

/// One submission folder.
#[derive(Debug, Clone)]
pub struct Submission {
    /// Its path below the root, `/`-separated: its name in the outputs.
    pub name: String,
    /// The folder.
    pub dir: PathBuf,
    /// The manifest, or why it is not usable.
    pub resolved: std::result::Result<Resolved, String>,
}

/// What a trial is made of.
#[derive(Debug, Clone, PartialEq)]
pub enum TrialInput {
    /// A raw recording.
    Recording(PathBuf),
    /// A standardized run in the submission folder.
    Standardized(TrialName),
}

/// One unit of work.
#[derive(Debug, Clone)]
pub struct Trial {
    /// Index of its submission.
    pub submission: usize,
    /// `<submission>/<trial>`: stable across machines, what shards hash.
    pub id: String,
    /// Its folder name in the outputs.
    pub name: String,
    /// Its input.
    pub input: TrialInput,
}

/// A trial's numbers and what they belong to (`result.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialResult {
    /// Digest of everything the numbers depend on.
    pub key: String,
    /// The trial id.
    pub id: String,
    /// The submission's name.
    pub submission: String,
    /// Its manifest.
    pub manifest: Manifest,
    /// Protocol id.
    pub protocol_id: String,
    /// Protocol version.
    pub protocol_version: String,
    /// The SHA-256 of the protocol's text.
    #[serde(default)]
    pub protocol_sha256: String,
    /// Scored with one of the facility's protocols (else ranked on a board
    /// of its own).
    #[serde(default)]
    pub official: bool,
    /// The runs scored (a recording may split at gaps).
    pub runs: Vec<String>,
    /// Every number.
    pub scores: Vec<Score>,
    /// What the numbers were computed from and by.
    #[serde(default)]
    pub provenance: Provenance,
}

/// What a trial's numbers were computed from and by, for whoever publishes
/// them: the build, the digests of the configuration and of every input.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// The exobench build ([`crate::version::BUILD`]).
    pub exobench: String,
    /// The SHA-256 of the testbed file's text.
    pub testbed_sha256: String,
    /// The digest of the PI definitions.
    pub definitions_sha256: String,
    /// Every input file: its name in the submission folder and its SHA-256.
    pub inputs: Vec<InputFile>,
    /// The container image the trial was scored in ([`image`]), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image: Option<String>,
}

/// The environment variable that names the container image a batch runs
/// in: its id or digest (`sha256:<hex>`, `name@sha256:<hex>`). A container
/// cannot read its own image's digest, so whoever starts it passes it:
/// `docker run -e EXOBENCH_IMAGE=$(docker image inspect -f '{{.Id}}' IMAGE) ...`.
pub const IMAGE_ENV: &str = "EXOBENCH_IMAGE";

/// What a result records of the image it was scored in: [`IMAGE_ENV`]'s
/// value where set (one word of printable ASCII, at most 256 characters,
/// else an error); else `unknown` where this process is in a container
/// (Docker's `/.dockerenv`, Podman's `/run/.containerenv`); else none.
pub fn image() -> Result<Option<String>> {
    match std::env::var(IMAGE_ENV) {
        Ok(v) if !v.is_empty() => {
            let word = v.len() <= 256 && v.bytes().all(|b| b.is_ascii_graphic());
            if word {
                Ok(Some(v))
            } else {
                Err(Error::Data(format!(
                    "{IMAGE_ENV}: `{}` is not an image id or digest (one word of \
                     printable ASCII, at most 256 characters)",
                    v.escape_debug()
                )))
            }
        }
        Err(std::env::VarError::NotUnicode(_)) => {
            Err(Error::Data(format!("{IMAGE_ENV}: not UTF-8")))
        }
        _ => Ok(["/.dockerenv", "/run/.containerenv"]
            .iter()
            .any(|p| Path::new(p).exists())
            .then(|| "unknown".to_owned())),
    }
}

/// One input file of a trial.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct InputFile {
    /// Its name in the submission folder.
    pub file: String,
    /// Its SHA-256.
    pub sha256: String,
}

/// Only the identity of a `result.json`, read without its scores: to find
/// a result still valid, or two shards' results for one trial.
#[derive(Deserialize)]
struct ResultKey {
    key: String,
    id: String,
}

/// A trial that could not be scored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// The trial id (or the submission's name when it has no usable manifest or trials).
    pub id: String,
    /// Why.
    pub reason: String,
}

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
    /// Only this shard's trials, and no finishing (see [`merge`]).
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
fn run_child(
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
    if !dir.starts_with(root) || !dir.join(MANIFEST).is_file() {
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

/// What a batch did.
#[derive(Debug, Clone, Default)]
pub struct BatchSummary {
    /// Submissions found.
    pub submissions: usize,
    /// Trials of this run (of its shard).
    pub trials: usize,
    /// Trials scored now.
    pub scored: usize,
    /// Trials whose earlier result still held.
    pub reused: usize,
    /// What failed, in trial order.
    pub failures: Vec<Failure>,
    /// Files the finishing wrote (none for a shard).
    pub written: Vec<PathBuf>,
}

/// Where a submission's protocol and testbed may come from besides its own
/// folder: the facility's folders of protocols and testbeds (each file
/// named by its id, `<id>.yaml`), then the built-in defaults.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Facility {
    /// Folders of protocols, in the order they are searched.
    pub protocols: Vec<PathBuf>,
    /// Folders of testbeds.
    pub testbeds: Vec<PathBuf>,
}

impl Facility {
    /// The SHA-256 of every protocol of the facility's (its folders' and
    /// the built-in ones).
    pub fn protocol_digests(&self) -> Result<std::collections::BTreeSet<String>> {
        let mut out: std::collections::BTreeSet<String> =
            crate::defaults::builtin_folder("protocols")
                .map(|(_, text)| sha256(text.as_bytes()))
                .collect();
        for d in &self.protocols {
            for e in folder::list(d, Rule::GIVEN)? {
                if e.is_file_with("yaml") {
                    out.insert(sha256_file(&e.path)?);
                }
            }
        }
        Ok(out)
    }
}

/// A manifest's `testbed:` or `protocol:`: an id of the facility's (a
/// file `<id>.yaml` in one of `folders`, then the built-in
/// `<builtin>/<id>.yaml`), or a relative path inside the submission folder
/// `dir` (no `..`, not absolute, no link out of it). Nothing else is read:
/// no file of the working folder, none outside the root.
fn resolve(
    dir: &Path,
    manifest: &Path,
    field: &str,
    value: &Path,
    folders: &[PathBuf],
    builtin: &str,
) -> Result<PathBuf> {
    let text = value.to_string_lossy();
    let is_id = crate::names::grammar::word(&text).is_ok()
        && !text.ends_with(".yaml")
        && !text.ends_with(".yml");
    if is_id {
        for f in folders {
            let p = f.join(format!("{text}.yaml"));
            if p.is_file() {
                return Ok(p);
            }
        }
        let name = format!("{builtin}/{text}.yaml");
        if crate::defaults::builtin(&name).is_some() {
            return Ok(PathBuf::from(format!("{}{name}", crate::defaults::BUILTIN)));
        }
        return Err(Error::in_field(
            manifest,
            field,
            format!("`{text}`: no {builtin} of that id at this facility"),
        ));
    }
    let inside = !value.as_os_str().is_empty()
        && value
            .components()
            .all(|c| matches!(c, std::path::Component::Normal(_)));
    if !inside {
        return Err(Error::in_field(
            manifest,
            field,
            format!(
                "`{text}`: give a file inside the submission folder (a relative path, no `..`) \
                 or an id of the facility's {builtin}"
            ),
        ));
    }
    let p = dir.join(value);
    // A link may not lead out of the submission folder.
    let (real, base) = match (p.canonicalize(), dir.canonicalize()) {
        (Ok(r), Ok(b)) => (r, b),
        _ => {
            return Err(Error::in_field(
                manifest,
                field,
                format!("`{text}` not found in the submission folder"),
            ))
        }
    };
    if !real.starts_with(&base) || !real.is_file() {
        return Err(Error::in_field(
            manifest,
            field,
            format!("`{text}` is not a file of the submission folder"),
        ));
    }
    Ok(p)
}

fn load_manifest(
    dir: &Path,
    facility: &Facility,
    official: &std::collections::BTreeSet<String>,
) -> Result<Resolved> {
    let path = dir.join(MANIFEST);
    let manifest: Manifest = read_typed(&path)?;
    for (field, v) in [
        ("lab", &manifest.lab),
        ("controller", &manifest.controller),
        ("estimator", &manifest.estimator),
    ] {
        if v.trim().is_empty() {
            return Err(Error::in_field(&path, field, "empty"));
        }
        // It reaches the tables and leaderboards: one line, no markup tricks.
        crate::format::escape::one_line(v, 200).map_err(|m| Error::in_field(&path, field, m))?;
    }

    let testbed = resolve(
        dir,
        &path,
        "testbed",
        &manifest.testbed,
        &facility.testbeds,
        "testbeds",
    )?;
    let protocol_file = resolve(
        dir,
        &path,
        "protocol",
        &manifest.protocol,
        &facility.protocols,
        "protocols",
    )?;
    let protocol = Protocol::load(&protocol_file)?;
    let protocol_sha256 = sha256_config(&protocol_file)?;
    Ok(Resolved {
        manifest,
        testbed,
        protocol_file,
        protocol,
        official: official.contains(&protocol_sha256),
        protocol_sha256,
    })
}

/// Every submission below `root` (any folder with a `submission.yaml`), in
/// path order. Links are not followed (so discovery stays below the root
/// and ends); a submission whose folder names break the name grammar is
/// listed with that as its failure.
pub fn discover(root: &Path, facility: &Facility) -> Result<Vec<Submission>> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
        if dir.join(MANIFEST).is_file() {
            out.push(dir.to_path_buf());
            return Ok(());
        }
        for e in folder::list(dir, Rule::BELOW)? {
            if e.kind == Kind::Dir {
                walk(&e.path, out)?;
            }
        }
        Ok(())
    }
    if !root.is_dir() {
        return Err(Error::in_field(root, "", "not a folder of submissions"));
    }
    let mut dirs = Vec::new();
    walk(root, &mut dirs)?;
    let official = facility.protocol_digests()?;
    Ok(dirs
        .into_iter()
        .map(|dir| submission_at(root, dir, facility, &official))
        .collect())
}

/// The submission in `dir` below `root`: its name (its path below the
/// root, every folder's name checked against the name grammar) and its
/// manifest resolved.
fn submission_at(
    root: &Path,
    dir: PathBuf,
    facility: &Facility,
    official: &std::collections::BTreeSet<String>,
) -> Submission {
    let name = dir
        .strip_prefix(root)
        .unwrap_or(&dir)
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/");
    let named = name
        .split('/')
        .filter(|c| !c.is_empty())
        .try_for_each(crate::names::grammar::word)
        .map_err(|m| {
            format!(
                "{}: the folder's name breaks the name grammar: {m}",
                dir.display()
            )
        });
    let name = if name.is_empty() { "root".into() } else { name };
    let resolved =
        named.and_then(|()| load_manifest(&dir, facility, official).map_err(|e| e.to_string()));
    Submission {
        name,
        dir,
        resolved,
    }
}

/// The trials of submission `index`: its recordings, then its standardized runs.
/// A folder holding a symbolic link is refused whole: nothing is read
/// through a link, which could lead anywhere.
pub fn trials_of(sub: &Submission, index: usize) -> Result<Vec<Trial>> {
    let mut out = Vec::new();
    let mut files: Vec<PathBuf> = Vec::new();
    let phase = format!("_{}.csv", crate::names::TYPE_PHASE);
    for e in folder::list(&sub.dir, Rule::SUBMISSION)? {
        if e.is_file_with("mcap") {
            files.push(e.path);
        } else if e.kind == Kind::Other && (e.name.ends_with(".mcap") || e.name.ends_with(&phase)) {
            // A FIFO would hold the trial until its deadline, a device
            // would be read without end.
            return Err(Error::in_field(
                &e.path,
                "",
                "not a regular file (a FIFO, socket or device): not read",
            ));
        }
    }
    for f in files {
        let name = f
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        // The trial's output folder is named after it.
        crate::names::grammar::word(&name).map_err(|m| {
            Error::in_field(
                &f,
                "",
                format!("the file name breaks the name grammar: {m}"),
            )
        })?;
        out.push(Trial {
            submission: index,
            id: format!("{}/{name}", sub.name),
            name,
            input: TrialInput::Recording(f),
        });
    }
    for run in find_runs(&sub.dir)? {
        let name = run.run_prefix();
        out.push(Trial {
            submission: index,
            id: format!("{}/{name}", sub.name),
            name,
            input: TrialInput::Standardized(run),
        });
    }
    Ok(out)
}

/// The trial's input files: the recording, or every file of the run.
fn input_files(trial: &Trial, sub: &Submission) -> Result<Vec<PathBuf>> {
    Ok(match &trial.input {
        TrialInput::Recording(p) => vec![p.clone()],
        TrialInput::Standardized(run) => {
            let pre = format!("{}_", run.run_prefix());
            folder::list(&sub.dir, Rule::SUBMISSION)?
                .into_iter()
                .filter(|e| e.kind == Kind::File && e.name.starts_with(&pre))
                .map(|e| e.path)
                .collect()
        }
    })
}

/// The trial's key (what its numbers depend on) and its provenance.
fn trial_key(
    trial: &Trial,
    sub: &Submission,
    r: &Resolved,
    defs_digest: &str,
) -> Result<(String, Provenance)> {
    let mut prov = Provenance {
        exobench: crate::version::BUILD.to_owned(),
        testbed_sha256: sha256_config(&r.testbed)?,
        definitions_sha256: defs_digest.to_owned(),
        inputs: Vec::new(),
        image: image()?,
    };
    let mut h = Digest::new();
    // The build, so changed code rescores.
    h.text(&crate::version::build_digest()).text(&trial.id);
    for f in input_files(trial, sub)? {
        let file = f
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let sha256 = sha256_file(&f)?;
        h.text(&file).text(&sha256);
        prov.inputs.push(InputFile { file, sha256 });
    }
    h.text(&prov.testbed_sha256)
        .text(&r.protocol_sha256)
        .text(if r.official { "official" } else { "own" })
        .text(defs_digest);
    Ok((h.hex(), prov))
}

/// A trial's output folder.
pub fn trial_dir(out: &Path, trial: &Trial, sub: &Submission) -> PathBuf {
    out.join("submissions").join(&sub.name).join(&trial.name)
}

/// Scores one trial and writes its result, or finds the result still
/// valid: whether it was reused.
fn process(
    trial: &Trial,
    sub: &Submission,
    defs: &BTreeMap<String, Definition>,
    defs_digest: &str,
    out: &Path,
) -> Result<bool> {
    let r = sub.resolved.as_ref().map_err(|e| Error::Data(e.clone()))?;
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
    };
    let mut scores = Vec::new();
    for run in &runs {
        scores.extend(score_run(run, &opts, defs, &dir)?);
    }
    let result = TrialResult {
        key,
        id: trial.id.clone(),
        submission: sub.name.clone(),
        manifest: r.manifest.clone(),
        protocol_id: r.protocol.id.clone(),
        protocol_version: r.protocol.version.clone(),
        protocol_sha256: r.protocol_sha256.clone(),
        official: r.official,
        runs: runs.iter().map(TrialName::run_prefix).collect(),
        scores,
        provenance,
    };
    let text = serde_json::to_vec(&result)
        .map_err(|e| Error::Data(format!("cannot encode {}: {e}", result_path.display())))?;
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
            Ok(t) if t.is_empty() => summary.failures.push(Failure {
                id: s.name.clone(),
                reason: format!(
                    "{}: no trials (no *.mcap recording, no *_phase.csv run)",
                    s.dir.display()
                ),
            }),
            Ok(t) => trials.extend(t),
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
            let path = opts
                .out
                .join(format!("shard_{}_of_{}.json", sh.index, sh.count));
            let text = serde_json::to_vec_pretty(&summary.failures)
                .map_err(|e| Error::Data(format!("cannot encode {}: {e}", path.display())))?;
            write_atomic(&path, &text)?;
            summary.written.push(path);
        }
        None => summary.written = finish(&results, &summary.failures, defs, &opts.out)?,
    }
    Ok(summary)
}

/// A `result.json`, whole or only its identity.
pub fn read_result<T: serde::de::DeserializeOwned>(p: &Path) -> Result<T> {
    let bytes = std::fs::read(p).map_err(|e| Error::io(p, e))?;
    serde_json::from_slice(&bytes).map_err(|e| {
        Error::content(
            p,
            crate::error::Place::File,
            "",
            format!("not a trial result: {e}"),
        )
    })
}

/// Every `result.json` below `dir/submissions` as (id, key, path), and the
/// failures of every `shard_*.json` in `dir`.
fn collect(
    dir: &Path,
    results: &mut Vec<(String, String, PathBuf)>,
    failures: &mut Vec<Failure>,
) -> Result<()> {
    fn walk(d: &Path, results: &mut Vec<(String, String, PathBuf)>) -> Result<()> {
        if !d.is_dir() {
            return Ok(());
        }
        for e in folder::list(d, Rule::OUTPUT)? {
            let p = e.path;
            if e.kind == Kind::Dir {
                if e.name == "standardized" || e.name == "trials" {
                    continue;
                }
                walk(&p, results)?;
            } else if e.kind == Kind::File && e.name == RESULT {
                let r: ResultKey = read_result(&p)?;
                results.push((r.id, r.key, p));
            }
        }
        Ok(())
    }
    walk(&dir.join("submissions"), results)?;
    for e in folder::list(dir, Rule::OUTPUT)? {
        let p = e.path;
        let is_shard = e.name.starts_with("shard_") && e.name.ends_with(".json");
        if e.kind == Kind::File && is_shard {
            let bytes = std::fs::read(&p).map_err(|e| Error::io(&p, e))?;
            let f: Vec<Failure> = serde_json::from_slice(&bytes).map_err(|e| {
                Error::content(
                    &p,
                    crate::error::Place::File,
                    "",
                    format!("not a shard summary: {e}"),
                )
            })?;
            failures.extend(f);
        }
    }
    Ok(())
}

/// `exobench merge`: the shards' results (each folder a shard's `--out`,
/// or one folder all shards wrote to) finished into `out` as a single run
/// finishes. Returns the results merged, the failures and the files written.
pub fn merge(
    shards: &[PathBuf],
    defs: &BTreeMap<String, Definition>,
    out: &Path,
) -> Result<(usize, Vec<Failure>, Vec<PathBuf>)> {
    let (found, failures) = gather(shards)?;
    let results: Vec<(String, PathBuf)> = found.into_iter().map(|r| (r.id, r.path)).collect();
    let written = finish(&results, &failures, defs, out)?;
    Ok((results.len(), failures, written))
}

/// Where one trial's result is.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct Found {
    /// The trial id.
    pub id: String,
    /// Its result's key.
    pub key: String,
    /// Its `result.json`.
    pub path: PathBuf,
}

/// Every trial result below the batch output folders `dirs` (a shard's
/// each, or one), in trial-id order, and the shards' failures: an error
/// when one trial has two different results.
pub fn gather(dirs: &[PathBuf]) -> Result<(Vec<Found>, Vec<Failure>)> {
    let mut found = Vec::new();
    let mut failures = Vec::new();
    for s in dirs {
        collect(s, &mut found, &mut failures)?;
    }
    found.sort();
    found.dedup_by(|a, b| a.0 == b.0 && a.1 == b.1);
    if let Some(w) = found.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(Error::Data(format!(
            "trial {} has two different results among the shards ({} and {}, scored from different inputs): merge shards of one batch",
            w[0].0,
            w[0].2.display(),
            w[1].2.display()
        )));
    }
    failures.sort_by(|a, b| a.id.cmp(&b.id));
    failures.dedup();
    let found = found
        .into_iter()
        .map(|(id, key, path)| Found { id, key, path })
        .collect();
    Ok((found, failures))
}

/// The batch's outputs from its trials' results (trial id, `result.json`),
/// read one at a time in trial order: per submission `scores.csv` and
/// `paired.csv` (its conditions compared), the leaderboards, `failures.csv`.
pub fn finish(
    results: &[(String, PathBuf)],
    failures: &[Failure],
    defs: &BTreeMap<String, Definition>,
    out: &Path,
) -> Result<Vec<PathBuf>> {
    // Every trial is done: what a killed run left anywhere below is stale.
    crate::format::atomic::remove_stale_temps(out)?;
    let mut written = Vec::new();
    let mut sorted: Vec<&(String, PathBuf)> = results.iter().collect();
    sorted.sort();
    let mut acc = leaderboard::Accumulator::default();
    // A submission's trials are contiguous in id order: its table is
    // written when the next submission starts.
    let mut table: Option<(String, String)> = None;
    let mut flush = |table: &mut Option<(String, String)>| -> Result<()> {
        if let Some((sub, csv)) = table.take() {
            let p = out.join("submissions").join(sub).join("scores.csv");
            write_atomic(&p, csv.as_bytes())?;
            written.push(p);
        }
        Ok(())
    };
    for (_, path) in sorted {
        let r: TrialResult = read_result(path)?;
        // A result names the folder its table goes to: the name grammar, or
        // an error (a result.json is a file, and files can be crafted).
        r.submission
            .split('/')
            .try_for_each(crate::names::grammar::word)
            .map_err(|m| Error::in_field(path, "submission", m))?;
        if table.as_ref().is_none_or(|t| t.0 != r.submission) {
            flush(&mut table)?;
            table = Some((
                r.submission.clone(),
                String::from("trial;run;subject;condition;pi;row;column;value\n"),
            ));
        }
        if let Some((_, csv)) = &mut table {
            let trial = r.id.rsplit('/').next().unwrap_or("");
            for s in &r.scores {
                csv.push_str(trial);
                csv.push(';');
                s.push_csv_row(csv);
            }
        }
        acc.add(&r, defs);
    }
    flush(&mut table)?;
    for (sub, csv) in acc.paired(defs) {
        // Named by the results checked above: the grammar's words only.
        let p = out.join("submissions").join(sub).join("paired.csv");
        write_atomic(&p, csv.as_bytes())?;
        written.push(p);
    }
    written.extend(leaderboard::write(acc, defs, &out.join("leaderboard"))?);
    let mut csv = String::from("trial;reason\n");
    for f in failures {
        // One line per failure: the reason's line breaks flattened, then
        // quoted where it has a separator.
        let reason = f.reason.replace(['\n', '\r'], " ");
        csv.push_str(&format!(
            "{};{}\n",
            crate::format::escape::csv_field(&f.id),
            crate::format::escape::csv_field(&reason)
        ));
    }
    let p = out.join("failures.csv");
    write_atomic(&p, csv.as_bytes())?;
    written.push(p);
    Ok(written)
}
