//! Finding the submissions below a root, reading and resolving their
//! manifests, and listing their trials.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::MANIFEST;
use crate::config::protocol::Protocol;
use crate::defaults::sha256_config;
use crate::digest::{sha256, sha256_file};
use crate::error::{Error, Result};
use crate::format::folder::{self, Kind, Rule};
use crate::format::naming::TrialName;
use crate::format::yaml::parse_typed;
use crate::pi::engine::find_runs;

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
    /// The SHA-256 of its text: how results refer to it.
    pub manifest_sha256: String,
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
    /// Refused before anything is read, with why (two inputs that make
    /// the same trial).
    Refused(String),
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
pub(super) fn resolve(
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

/// The most bytes a `submission.yaml` may have: a few one-line fields.
pub const MANIFEST_BYTES: u64 = 16 * 1024;
/// The most characters of a manifest's lab, controller and estimator.
pub const NAME_CHARS: usize = 200;
/// The most characters of a manifest's description.
pub const DESCRIPTION_CHARS: usize = 1000;

/// A manifest's text: a regular file (a link, a FIFO or a device is
/// refused before it is opened), of at most [`MANIFEST_BYTES`], checked
/// before reading and while reading.
fn manifest_text(path: &Path) -> Result<String> {
    let bytes = crate::budget::read_unlinked(path, MANIFEST_BYTES)?;
    String::from_utf8(bytes).map_err(|e| Error::in_field(path, "", format!("not UTF-8 text: {e}")))
}

pub(super) fn load_manifest(
    dir: &Path,
    facility: &Facility,
    official: &std::collections::BTreeSet<String>,
) -> Result<Resolved> {
    let path = dir.join(MANIFEST);
    let text = manifest_text(&path)?;
    let manifest: Manifest = parse_typed(&text, &path)?;
    for (field, v, max) in [
        ("lab", &manifest.lab, NAME_CHARS),
        ("controller", &manifest.controller, NAME_CHARS),
        ("estimator", &manifest.estimator, NAME_CHARS),
        ("description", &manifest.description, DESCRIPTION_CHARS),
    ] {
        if v.trim().is_empty() && field != "description" {
            return Err(Error::in_field(&path, field, "empty"));
        }
        // It reaches the tables and leaderboards: one line, no markup tricks.
        crate::format::escape::one_line(v, max).map_err(|m| Error::in_field(&path, field, m))?;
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
        manifest_sha256: sha256(text.as_bytes()),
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
    if !root.is_dir() {
        return Err(Error::in_field(root, "", "not a folder of submissions"));
    }
    // The root itself must list: else there is no batch to speak of.
    folder::list(root, Rule::BELOW)?;
    let mut found = Vec::new();
    walk(root, 0, &mut found);
    let official = facility.protocol_digests()?;
    Ok(found
        .into_iter()
        .map(|(dir, problem)| match problem {
            None => submission_at(root, dir, facility, &official),
            // A folder that cannot be searched is a failure of its own:
            // the labs beside it are scored.
            Some(why) => Submission {
                name: name_below(root, &dir),
                dir,
                resolved: Err(why),
            },
        })
        .collect())
}

/// The most folders below the root a submission may be.
pub const MAX_DEPTH: usize = 16;
/// The most entries a folder of the submissions may have.
pub const MAX_ENTRIES: usize = 10_000;

/// The folders with a manifest below `dir` (`depth` below the root), and
/// those that cannot be searched, with why.
fn walk(dir: &Path, depth: usize, out: &mut Vec<(PathBuf, Option<String>)>) {
    // Whatever the entry is: a link or a FIFO named so is this
    // submission's failure, not a folder to walk on into.
    if std::fs::symlink_metadata(dir.join(MANIFEST)).is_ok() {
        out.push((dir.to_path_buf(), None));
        return;
    }
    if depth >= MAX_DEPTH {
        let why = format!(
            "{}: more than {MAX_DEPTH} folders below the root: not searched",
            dir.display()
        );
        out.push((dir.to_path_buf(), Some(why)));
        return;
    }
    match folder::list_at_most(dir, Rule::BELOW, MAX_ENTRIES) {
        Ok(entries) => {
            for e in entries.into_iter().filter(|e| e.kind == Kind::Dir) {
                walk(&e.path, depth + 1, out);
            }
        }
        Err(e) => out.push((dir.to_path_buf(), Some(format!("cannot be searched: {e}")))),
    }
}

/// A folder's path below the root, `/`-separated (`root` for the root).
fn name_below(root: &Path, dir: &Path) -> String {
    let name = dir
        .strip_prefix(root)
        .unwrap_or(dir)
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/");
    if name.is_empty() {
        "root".into()
    } else {
        name
    }
}

/// The submission in `dir` below `root`: its name (its path below the
/// root, every folder's name checked against the name grammar) and its
/// manifest resolved.
pub(super) fn submission_at(
    root: &Path,
    dir: PathBuf,
    facility: &Facility,
    official: &std::collections::BTreeSet<String>,
) -> Submission {
    let name = name_below(root, &dir);
    let named = (name != "root")
        .then_some(name.as_str())
        .into_iter()
        .flat_map(|n| n.split('/'))
        .try_for_each(crate::names::grammar::word)
        .map_err(|m| {
            format!(
                "{}: the folder's name breaks the name grammar: {m}",
                dir.display()
            )
        });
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
    for e in folder::list_at_most(&sub.dir, Rule::SUBMISSION, MAX_ENTRIES)? {
        if e.is_file_with("mcap") {
            files.push(e.path);
        } else if e.kind == Kind::Other {
            // A FIFO would hold the trial until its deadline, a device
            // would be read without end: whatever its name (a run's other
            // files are opened by name), nothing in the folder is one.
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
    Ok(refuse_twins(out))
}

/// What a submission folder holds that no trial reads.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Unread {
    /// Entries of the folder that are not its manifest, its testbed or
    /// protocol, a trial's or a run's file, or a subject's or condition's
    /// file: listed, not read (`session2/ (a folder)`, `notes.txt`).
    pub ignored: Vec<String>,
    /// Trial-named entries discovery does not take (in a subfolder, a link,
    /// not a regular file, a run's file without its run): each a failure,
    /// `(id, why)`, the id its path below the root.
    pub refused: Vec<(String, String)>,
}

/// Whether a name is a trial's: a recording, or a file of a run.
fn trial_named(name: &str) -> bool {
    name.ends_with(".mcap") || TrialName::parse(name).is_ok_and(|n| n.run.is_some())
}

/// What submission `sub` holds that no trial reads, once its trials are
/// listed ([`trials_of`] took the folder: no link or special file is at
/// its top). Subfolders are searched for trial-named entries, within
/// [`MAX_DEPTH`] and [`MAX_ENTRIES`], nothing followed or opened.
pub fn unread_of(sub: &Submission) -> Result<Unread> {
    let mut out = Unread::default();
    let entries = folder::list_at_most(&sub.dir, Rule::SUBMISSION, MAX_ENTRIES)?;
    let runs: std::collections::BTreeSet<String> = find_runs(&sub.dir)?
        .iter()
        .map(TrialName::run_prefix)
        .collect();
    // The manifest's testbed and protocol, where they are the submission's
    // own files: the entry of the folder each is in, or is.
    let used: Vec<std::ffi::OsString> = sub
        .resolved
        .as_ref()
        .map(|r| vec![r.testbed.as_path(), r.protocol_file.as_path()])
        .unwrap_or_default()
        .into_iter()
        .filter_map(|p| p.strip_prefix(&sub.dir).ok())
        .filter_map(|rel| rel.components().next())
        .map(|c| c.as_os_str().to_owned())
        .collect();
    for e in entries {
        let id = format!("{}/{}", sub.name, e.name);
        let is_used = e
            .path
            .file_name()
            .is_some_and(|n| used.iter().any(|u| u == n));
        if e.kind == Kind::Dir {
            if !is_used {
                out.ignored.push(format!("{}/ (a folder)", e.name));
            }
            search_below(&e.path, &id, 1, &mut out);
            continue;
        }
        let taken = e.name == super::MANIFEST || e.name.ends_with(".mcap") || is_used;
        if taken {
            continue;
        }
        match TrialName::parse(&e.name) {
            Ok(n) if n.run.is_none() => {
                // A subject's or a condition's file: read with its trials.
                if n.kind == crate::names::TYPE_SUBJECT_INFO
                    || n.kind == crate::names::TYPE_CONDITION
                {
                    continue;
                }
                out.ignored.push(e.name);
            }
            Ok(n) if runs.contains(&n.run_prefix()) => {}
            Ok(n) => out.refused.push((
                id,
                format!(
                    "{}: a run's file without its run's {}_{}.csv: not scored",
                    e.path.display(),
                    n.run_prefix(),
                    crate::names::TYPE_PHASE
                ),
            )),
            Err(_) => out.ignored.push(e.name),
        }
    }
    Ok(out)
}

/// Trial-named entries below the submission's subfolder `dir` (`id` below
/// the root, `depth` below the submission), each a refusal; a nested
/// submission is one too.
fn search_below(dir: &Path, id: &str, depth: usize, out: &mut Unread) {
    let refuse = |out: &mut Unread, id: String, why: String| out.refused.push((id, why));
    if std::fs::symlink_metadata(dir.join(super::MANIFEST)).is_ok() {
        let why = format!(
            "{}: a submission inside a submission is not taken (put it beside, not inside, \
             the folder with the other submission.yaml)",
            dir.display()
        );
        return refuse(out, id.to_owned(), why);
    }
    if depth >= MAX_DEPTH {
        return;
    }
    let Ok(read) = std::fs::read_dir(dir) else {
        return out
            .ignored
            .push(format!("{id} (a folder that cannot be searched)"));
    };
    for e in read.take(MAX_ENTRIES).flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let below = format!("{id}/{name}");
        let Ok(t) = e.file_type() else { continue };
        if t.is_dir() {
            search_below(&e.path(), &below, depth + 1, out);
        } else if trial_named(&name) {
            let what = if t.is_symlink() {
                "a symbolic link in a subfolder"
            } else if t.is_file() {
                "in a subfolder"
            } else {
                "not a regular file, in a subfolder"
            };
            let why = format!(
                "{}: {what}: not taken (trials are read from the submission's own folder, \
                 beside its submission.yaml)",
                e.path().display()
            );
            refuse(out, below, why);
        }
    }
}

/// Two inputs that make one trial id (a recording beside the standardized
/// files of the same run) are refused together: one trial, a failure
/// naming both, so no input is scored under another's name and no row is
/// counted twice.
fn refuse_twins(trials: Vec<Trial>) -> Vec<Trial> {
    let what = |t: &Trial| match &t.input {
        TrialInput::Recording(p) => p
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
        TrialInput::Standardized(run) => format!("the standardized run {}_*", run.run_prefix()),
        TrialInput::Refused(_) => String::new(),
    };
    let mut out: Vec<Trial> = Vec::with_capacity(trials.len());
    let mut at: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    for t in trials {
        match at.get(&t.id).map(|&i| &mut out[i]) {
            Some(first) => {
                let why = match &first.input {
                    TrialInput::Refused(why) => format!("{why}, {}", what(&t)),
                    _ => format!(
                        "{}: two inputs make this trial: {}, {}",
                        t.id,
                        what(first),
                        what(&t)
                    ),
                };
                first.input = TrialInput::Refused(why);
            }
            None => {
                at.insert(t.id.clone(), out.len());
                out.push(t);
            }
        }
    }
    for t in &mut out {
        if let TrialInput::Refused(why) = &mut t.input {
            why.push_str(" (rename all but one)");
        }
    }
    out
}

/// The trial's input files: the recording, or every file of the run.
pub(super) fn input_files(trial: &Trial, sub: &Submission) -> Result<Vec<PathBuf>> {
    Ok(match &trial.input {
        TrialInput::Recording(p) => vec![p.clone()],
        TrialInput::Refused(_) => Vec::new(),
        TrialInput::Standardized(run) => {
            let pre = format!("{}_", run.run_prefix());
            folder::list_at_most(&sub.dir, Rule::SUBMISSION, MAX_ENTRIES)?
                .into_iter()
                .filter(|e| e.kind == Kind::File && e.name.starts_with(&pre))
                .map(|e| e.path)
                .collect()
        }
    })
}
