//! A trial's result: its key (what its numbers depend on), its provenance
//! and where it is written.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::discover::{input_files, Manifest, Resolved, Submission, Trial};
use super::{OUTPUT_ALLOWANCE, OUTPUT_FACTOR};
use crate::defaults::sha256_config;
use crate::digest::{sha256_file, Digest};
use crate::error::{Error, Result};
use crate::pi::aggregate::Score;

/// A trial's numbers and what they belong to (`result.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialResult {
    /// Digest of everything the numbers depend on.
    pub key: String,
    /// The trial id.
    pub id: String,
    /// The submission's name.
    pub submission: String,
    /// The submitting lab, from the manifest.
    pub lab: String,
    /// The controller under test, from the manifest.
    pub controller: String,
    /// The phase estimator under test, from the manifest.
    pub estimator: String,
    /// The SHA-256 of the manifest's text; the manifest itself is written
    /// once per submission ([`SubmissionRecord`]), not into every result.
    pub manifest_sha256: String,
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
    /// What each condition of the scores was, in a reader's words (see
    /// [`crate::pi::aggregate::ConditionInfo::label`]), by condition id:
    /// from the condition files beside the trial's input; absent where
    /// there were none.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub conditions: BTreeMap<String, String>,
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

/// A submission's manifest as the batch's output keeps it, once, at
/// `submissions/<name>/`[`SUBMISSION_RECORD`]: what its results' digest
/// refers to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubmissionRecord {
    /// The SHA-256 of the manifest's text.
    pub sha256: String,
    /// The manifest.
    pub manifest: Manifest,
    /// What the folder holds that no trial reads ([`super::Unread`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ignored: Vec<String>,
}

/// The file name of a [`SubmissionRecord`] in a submission's output folder.
pub const SUBMISSION_RECORD: &str = "submission.json";

/// Writes a submission's [`SubmissionRecord`] below `out`.
/// with what it holds that no trial reads.
pub fn write_submission_record(
    out: &Path,
    sub: &Submission,
    r: &Resolved,
    ignored: &[String],
) -> Result<PathBuf> {
    let path = out
        .join("submissions")
        .join(&sub.name)
        .join(SUBMISSION_RECORD);
    let rec = SubmissionRecord {
        sha256: r.manifest_sha256.clone(),
        manifest: r.manifest.clone(),
        ignored: ignored.to_vec(),
    };
    let text = serde_json::to_vec_pretty(&rec)
        .map_err(|e| Error::Data(format!("cannot encode {}: {e}", path.display())))?;
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    crate::format::atomic::write_atomic(&path, &text)?;
    Ok(path)
}

/// The [`SubmissionRecord`] a result at `result` refers to (two folders up:
/// `submissions/<name>/<trial>/result.json`), checked against its digest.
pub fn read_submission_record(result: &Path, r: &TrialResult) -> Result<SubmissionRecord> {
    let path = result
        .parent()
        .and_then(Path::parent)
        .map(|d| d.join(SUBMISSION_RECORD))
        .unwrap_or_else(|| PathBuf::from(SUBMISSION_RECORD));
    let rec: SubmissionRecord = read_result(&path)?;
    if rec.sha256 != r.manifest_sha256 {
        return Err(Error::content(
            &path,
            crate::error::Place::File,
            "sha256",
            format!(
                "is {}, but {} refers to manifest {}: a result of another batch",
                rec.sha256,
                result.display(),
                r.manifest_sha256
            ),
        ));
    }
    Ok(rec)
}

/// The bytes of a trial's output folder `dir` plus `more` to come, checked
/// against [`OUTPUT_FACTOR`] times its `input` bytes plus
/// [`OUTPUT_ALLOWANCE`]: an error naming the folder and both sizes past it.
/// A trial's input is read within the readers' budgets
/// ([`crate::budget`]), so even a recording that decompresses to far more
/// than it holds writes at most what those let through before this check
/// refuses it.
pub fn check_output(dir: &Path, input: u64, more: u64) -> Result<u64> {
    fn below(d: &Path) -> Result<u64> {
        let mut n = 0;
        for e in std::fs::read_dir(d).map_err(|e| Error::io(d, e))? {
            let e = e.map_err(|e| Error::io(d, e))?;
            let m = e.metadata().map_err(|x| Error::io(&e.path(), x))?;
            n += if m.is_dir() {
                below(&e.path())?
            } else {
                m.len()
            };
        }
        Ok(n)
    }
    let wrote = if dir.exists() { below(dir)? } else { 0 } + more;
    let limit = input.saturating_mul(OUTPUT_FACTOR) + OUTPUT_ALLOWANCE;
    if wrote > limit {
        return Err(Error::content(
            dir,
            crate::error::Place::File,
            "",
            format!(
                "the trial's output would be {wrote} bytes for {input} bytes of input, \
                 past the bound of {OUTPUT_FACTOR}× its input plus {OUTPUT_ALLOWANCE} bytes"
            ),
        ));
    }
    Ok(wrote)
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
pub(super) struct ResultKey {
    pub key: String,
    pub id: String,
}

/// The trial's key (what its numbers depend on) and its provenance.
pub(super) fn trial_key(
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
        .text(&r.manifest_sha256)
        .text(&r.protocol_sha256)
        .text(if r.official { "official" } else { "own" })
        .text(defs_digest);
    Ok((h.hex(), prov))
}

/// A trial's output folder.
pub fn trial_dir(out: &Path, trial: &Trial, sub: &Submission) -> PathBuf {
    out.join("submissions").join(&sub.name).join(&trial.name)
}

/// A `result.json` (whole or only its identity) or another JSON record of
/// the batch's output.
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
