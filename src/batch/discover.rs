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
use crate::format::yaml::read_typed;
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

pub(super) fn load_manifest(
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
pub(super) fn submission_at(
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
pub(super) fn input_files(trial: &Trial, sub: &Submission) -> Result<Vec<PathBuf>> {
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
