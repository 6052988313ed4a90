//! Scoring the reproduction's standardized runs: each subject's once its
//! trials are in (a job of the queue), then every run's files and tables.

use std::collections::BTreeMap;
use std::path::Path;

use crate::config::pi_definition::Definition;
use crate::error::Result;
use crate::format::TrialName;
use crate::pi::engine::{
    evaluate_run, find_runs, run_files, write_scores, RunScores, ScoreOptions,
};
use crate::sim::subject::Subject;
use crate::simulate::cohort::id2;

use super::{Ctx, ReproduceOptions};

/// Scores the standardized runs of `subject` (each with its files' digests).
pub(super) fn score_subject(
    std: &Path,
    subject: &Subject,
    opts: &ScoreOptions,
    defs: &BTreeMap<String, Definition>,
) -> Result<Vec<RunScores>> {
    let sid = id2(subject.id);
    let runs: Vec<TrialName> = find_runs(std)?
        .into_iter()
        .filter(|r| r.subject.as_deref() == Some(sid.as_str()))
        .collect();
    let files = run_files(std, &runs)?;
    runs.iter()
        .zip(&files)
        .map(|(r, f)| evaluate_run(r, f, opts, defs))
        .collect()
}

/// Writes the scoring of every standardized run: those `scored` already,
/// and any other the folder holds (scored here).
pub(super) fn write_scoring(
    ctx: &Ctx<'_>,
    opts: &ScoreOptions,
    defs: &BTreeMap<String, Definition>,
    scored: Vec<RunScores>,
) -> Result<crate::pi::engine::Scored> {
    let mut by_run: BTreeMap<String, RunScores> = scored
        .into_iter()
        .map(|r| (r.name.run_prefix(), r))
        .collect();
    let runs = find_runs(&ctx.std)?;
    let rest: Vec<TrialName> = runs
        .iter()
        .filter(|r| !by_run.contains_key(&r.run_prefix()))
        .cloned()
        .collect();
    for (r, f) in rest.iter().zip(run_files(&ctx.std, &rest)?) {
        by_run.insert(r.run_prefix(), evaluate_run(r, &f, opts, defs)?);
    }
    write_scores(opts, defs, by_run.into_values().collect())
}

/// The scoring of the standardized trials, with what they were made from.
pub(super) fn score_options(
    opts: &ReproduceOptions,
    ctx: &Ctx<'_>,
    subjects: usize,
) -> Result<ScoreOptions> {
    let protocol = ctx.protocol;
    Ok(ScoreOptions {
        input: ctx.std.clone(),
        out: opts.out.join("scores"),
        protocol_id: protocol.id.clone(),
        protocol_version: protocol.version.clone(),
        protocol_file: opts.protocol.clone(),
        overrides: protocol.pi_parameters.clone(),
        workers: opts.workers,
        metadata: BTreeMap::from([
            (
                "testbed_sha256".to_owned(),
                crate::defaults::sha256_config(&opts.testbed)?,
            ),
            (
                "device_sha256".to_owned(),
                crate::defaults::sha256_config(&opts.device)?,
            ),
            ("seed".to_owned(), ctx.sim.seed.to_string()),
            ("subjects".to_owned(), subjects.to_string()),
            ("duration_scale".to_owned(), opts.duration_scale.to_string()),
            ("folds".to_owned(), opts.folds.to_string()),
        ]),
        provenance: BTreeMap::from([
            ("testbed".to_owned(), crate::defaults::origin(&opts.testbed)),
            ("device".to_owned(), crate::defaults::origin(&opts.device)),
        ]),
        cancel: crate::work::Cancel::default(),
        only: None,
    })
}
