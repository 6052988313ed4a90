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

mod discover;
mod merge;
mod result;
mod run;

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

pub use discover::{
    discover, trials_of, unread_of, Facility, Manifest, Resolved, Submission, Trial, TrialInput,
    Unread, DESCRIPTION_CHARS, MANIFEST_BYTES, MAX_DEPTH, MAX_ENTRIES, NAME_CHARS,
};
pub use merge::{finish, gather, merge, Found};
pub use result::{
    check_output, image, read_result, read_submission_record, trial_dir, InputFile, Provenance,
    SubmissionRecord, TrialResult, IMAGE_ENV, SUBMISSION_RECORD,
};
pub use run::{
    run_batch, score_trial, shard_of, BatchOptions, Runner, Shard, REUSED, SUBMISSION_ARG,
    TRIAL_ARG,
};

/// The manifest file of a submission folder.
pub const MANIFEST: &str = "submission.yaml";
/// A trial's result file.
pub const RESULT: &str = "result.json";
/// A trial's output (standardized files, PI files, its result) is at most
/// this many times its input's bytes, plus [`OUTPUT_ALLOWANCE`]; past it
/// the trial fails and its output is removed ([`check_output`]). A
/// simulated recording's ingest writes about 1.6 times its bytes.
pub const OUTPUT_FACTOR: u64 = 8;
/// Bytes a trial may write whatever its input's size: its result and PI
/// files, which depend on the protocol, not on the input (about 34 KB for
/// `exosmooth`).
pub const OUTPUT_ALLOWANCE: u64 = 256 << 10;
/// Exit status of `batch` and `merge` when some trials failed (they are
/// listed; everything else was written): distinct from 1, the batch itself
/// failing, so schedulers can tell the two apart.
pub const SOME_FAILED: u8 = 3;

/// A trial that could not be scored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// The trial id (or the submission's name when it has no usable manifest or trials).
    pub id: String,
    /// Why.
    pub reason: String,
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
    /// Per submission (by name, in discovery order), what its folder holds
    /// that no trial reads.
    pub ignored: Vec<(String, Vec<String>)>,
    /// Files the finishing wrote (none for a shard).
    pub written: Vec<PathBuf>,
}
