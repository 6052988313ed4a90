//! The scoring engine: every run of a standardized folder through every
//! PI of the definitions, in parallel, into EUROBENCH PI files and one tidy
//! table.
//!
//! Output layout, under `<out>/<protocol id>/<protocol version>/<score id>/`:
//! - `trials/<run>/<pi>.yaml`: one EUROBENCH PI file per run and PI;
//! - `scores.csv`: `run;subject;condition;pi;row;column;value`, one line per
//!   number (scalars; vectors by element label; matrices by row and column
//!   label; a `vector_of_vector` by entry label and element, a
//!   `vector_of_matrix` with `entry/row` as the row);
//! - `scores.parquet`, `by_subject.{csv,parquet}`, `by_condition.{csv,parquet}`:
//!   the table and its aggregates ([`crate::pi::aggregate`]);
//! - `metadata.json`: exobench version, git commit and whether the checkout
//!   had changes, the protocol's SHA-256, a digest of the definitions, every
//!   input file's SHA-256, and what the caller adds (testbed, seed).
//!
//! The score id is a digest of the protocol, the definitions, the caller's
//! metadata and the input files, so the same inputs land in the same folder
//! and changed ones never overwrite an earlier scoring.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::config::pi_definition::{definitions_digest, Definition, Param};
use crate::defaults::sha256_config;
use crate::digest::{sha256_file, Digest};
use crate::error::{Error, Result};
use crate::format::atomic::write_atomic;
use crate::format::naming::TrialName;
use crate::format::number::fmt_f64;
use crate::format::GaitEvents;
use crate::names;
use crate::pi::aggregate::{read_conditions, write_aggregates, Aggregate, Score};
use crate::pi::gait::{gait_pi, Pairing};
use crate::pi::registry::build;
use crate::pi::sample::read_trial;
use crate::pi::{PiFile, PiValue};
use crate::work::{map_ordered_until, Cancel};
use std::sync::atomic::{AtomicUsize, Ordering};

impl ScoreOptions {
    /// `input` scored into `out` as the protocol file `protocol` asks (its
    /// id, version and PI parameters), on `workers` threads: what
    /// `exobench score` runs.
    pub fn for_protocol(
        input: PathBuf,
        out: PathBuf,
        protocol: PathBuf,
        workers: usize,
    ) -> Result<ScoreOptions> {
        let p = crate::config::protocol::Protocol::load(&protocol)?;
        Ok(ScoreOptions {
            input,
            out,
            protocol_id: p.id,
            protocol_version: p.version,
            protocol_file: protocol,
            overrides: p.pi_parameters,
            workers,
            metadata: BTreeMap::new(),
            provenance: BTreeMap::new(),
            cancel: Cancel::default(),
            only: None,
        })
    }
}

/// What to score and where.
#[derive(Debug, Clone)]
pub struct ScoreOptions {
    /// Folder of standardized runs.
    pub input: PathBuf,
    /// Output root.
    pub out: PathBuf,
    /// Protocol id and version (the output folders).
    pub protocol_id: String,
    /// Protocol version.
    pub protocol_version: String,
    /// The protocol file (named in errors about its overrides).
    pub protocol_file: PathBuf,
    /// PI parameter overrides from the protocol, by PI id.
    pub overrides: BTreeMap<String, BTreeMap<String, Param>>,
    /// Worker threads.
    pub workers: usize,
    /// More for `metadata.json` that the score id depends on (e.g. the
    /// testbed's hash, the seed).
    pub metadata: BTreeMap<String, String>,
    /// Where inputs came from (paths, `builtin:` names), recorded in
    /// `metadata.json` but not part of the score id.
    pub provenance: BTreeMap<String, String>,
    /// Ends the scoring early, between runs (nothing is written then).
    pub cancel: Cancel,
    /// Only this run of `input` (its prefix, `subject_01_cond_01_run_01`);
    /// `None`: every run.
    pub only: Option<String>,
}

impl Score {
    /// Appends `run;subject;condition;pi;row;column;value` and a newline:
    /// the scores table's line.
    pub fn push_csv_row(&self, out: &mut String) {
        for field in [
            &self.run,
            &self.subject,
            &self.condition,
            &self.pi,
            &self.row,
            &self.column,
        ] {
            out.push_str(field);
            out.push(';');
        }
        out.push_str(&fmt_f64(self.value));
        out.push('\n');
    }
}

/// What a scoring wrote.
#[derive(Debug, Clone)]
pub struct Scored {
    /// The output folder of this scoring.
    pub dir: PathBuf,
    /// Runs scored.
    pub runs: usize,
    /// Every number.
    pub scores: Vec<Score>,
    /// Per condition across subjects ([`crate::pi::aggregate`]).
    pub aggregates: Vec<Aggregate>,
    /// Each run's PI values, as its PI files hold them, by run prefix.
    pub per_run: Vec<RunScores>,
}

/// The runs of `dir`: every `<prefix>_phase.csv`, sorted.
pub fn find_runs(dir: &Path) -> Result<Vec<TrialName>> {
    let suffix = format!("_{}.csv", names::TYPE_PHASE);
    let mut out = Vec::new();
    for e in crate::format::folder::list(dir, crate::format::folder::Rule::GIVEN)? {
        if e.kind == crate::format::folder::Kind::File && e.name.ends_with(&suffix) {
            out.push(TrialName::parse(&e.name)?);
        }
    }
    out.sort_by_key(|n| n.run_prefix());
    Ok(out)
}

/// Every value of `v` with its row and column labels (indices where it
/// has none), as the scores tables hold them.
pub fn flatten(v: &PiValue) -> Vec<(String, String, f64)> {
    let label = |l: &[String], i: usize| l.get(i).cloned().unwrap_or_else(|| i.to_string());
    match v {
        PiValue::Scalar(x) => vec![(String::new(), String::new(), *x)],
        PiValue::Vector(v) => v
            .value
            .iter()
            .enumerate()
            .map(|(i, x)| (label(&v.label, i), String::new(), *x))
            .collect(),
        PiValue::Matrix(m) => m
            .value
            .iter()
            .enumerate()
            .flat_map(|(i, r)| {
                r.iter()
                    .enumerate()
                    .map(move |(j, x)| (label(&m.row_label, i), label(&m.col_label, j), *x))
            })
            .collect(),
        // Entry label as the row, each element as a column.
        PiValue::VectorOfVector {
            label: entries,
            value,
        } => value
            .iter()
            .enumerate()
            .flat_map(|(i, v)| {
                let row = label(entries, i);
                v.value
                    .iter()
                    .enumerate()
                    .map(move |(j, x)| (row.clone(), label(&v.label, j), *x))
            })
            .collect(),
        // `entry/row` as the row.
        PiValue::VectorOfMatrix {
            label: entries,
            value,
        } => value
            .iter()
            .enumerate()
            .flat_map(|(i, m)| {
                let entry = label(entries, i);
                m.value.iter().enumerate().flat_map(move |(r, cells)| {
                    let row = format!("{entry}/{}", label(&m.row_label, r));
                    cells
                        .iter()
                        .enumerate()
                        .map(move |(c, x)| (row.clone(), label(&m.col_label, c), *x))
                })
            })
            .collect(),
        // Text is in the PI file only.
        PiValue::String(_) => Vec::new(),
    }
}

/// One PI of a run's files, as EUROBENCH's `run_pi` computes it. A trial
/// PI reads the run whose `*_phase.csv` is among `inputs` (its other files
/// beside it) with the definition's parameters; a gait PI reads the gait
/// events among the inputs (the file named `*_gaitEvents*`, or the only
/// input; `frame_rate` for events given as frame indices).
pub fn pi_of_inputs(
    pi_name: &str,
    inputs: &[PathBuf],
    defs: &BTreeMap<String, Definition>,
    frame_rate: f64,
    pairing: Pairing,
) -> Result<PiValue> {
    if names::pi::TRIAL.contains(&pi_name) {
        let suffix = format!("_{}.csv", names::TYPE_PHASE);
        let phase = inputs
            .iter()
            .find(|a| a.to_string_lossy().ends_with(&suffix))
            .ok_or_else(|| {
                Error::Usage(format!(
                    "{pi_name} reads a run: give its *{suffix} among the inputs"
                ))
            })?;
        let text = phase.to_string_lossy();
        let prefix = PathBuf::from(&text[..text.len() - suffix.len()]);
        let def = defs
            .get(pi_name)
            .ok_or_else(|| Error::Usage(format!("no definition of {pi_name}")))?;
        let samples = read_trial(&prefix)?;
        return trial_pi(def, &Default::default(), &def.path, &samples)?
            .ok_or_else(|| Error::Usage(format!("{pi_name} is not a trial PI")));
    }
    if !names::pi::ALL.contains(&pi_name) {
        return Err(Error::Usage(format!(
            "unknown PI `{pi_name}`; known: {}, {}",
            names::pi::ALL.join(", "),
            names::pi::TRIAL.join(", ")
        )));
    }
    let file = gait_events_among(inputs)?;
    let (events, _) = GaitEvents::read(&file, Some(frame_rate))?;
    events.validate(&file, None)?;
    gait_pi(pi_name, &events, pairing)
        .ok_or_else(|| Error::Usage(format!("unknown PI `{pi_name}`")))
}

/// The gait-events file among a PI's inputs: the one named `*gaitEvents*`,
/// or the only input.
fn gait_events_among(inputs: &[PathBuf]) -> Result<PathBuf> {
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
        ([], _) => Err(Error::Usage(
            "no gait events file (named *_gaitEvents.yaml) among the inputs".into(),
        )),
        _ => Err(Error::Usage(
            "several gait events files among the inputs; give one".into(),
        )),
    }
}

/// The value of trial PI `def` (parameters overridden by `overrides` from
/// `overrides_file`) over a run's samples; None for a gait-event PI.
pub fn trial_pi(
    def: &Definition,
    overrides: &BTreeMap<String, Param>,
    overrides_file: &Path,
    samples: &[crate::pi::sample::TrialSample],
) -> Result<Option<PiValue>> {
    Ok(build(def, overrides, overrides_file)?.map(|mut pi| {
        for s in samples {
            pi.push(s);
        }
        pi.finish()
    }))
}

/// One run's PI values, by PI id in the definitions' order, and the
/// SHA-256 of each of its files: a run scored, before anything is written.
#[derive(Debug, Clone)]
pub struct RunScores {
    /// The run.
    pub name: TrialName,
    /// Its value per PI (the PIs it has the data for).
    pub values: Vec<(String, PiValue)>,
    /// Its files' SHA-256, by file name.
    pub inputs: Vec<(String, String)>,
}

impl RunScores {
    /// Its numbers, as the scores table holds them.
    fn scores(&self) -> Vec<Score> {
        let mut out = Vec::new();
        for (id, value) in &self.values {
            for (row, column, v) in flatten(value) {
                out.push(Score {
                    run: self.name.run_prefix(),
                    subject: self.name.subject.clone().unwrap_or_default(),
                    condition: self.name.condition.clone().unwrap_or_default(),
                    pi: id.clone(),
                    row,
                    column,
                    value: v,
                });
            }
        }
        out
    }

    /// Writes its PI files under `dir/trials/<run>/`.
    fn write(&self, dir: &Path) -> Result<()> {
        let run_dir = dir.join("trials").join(self.name.run_prefix());
        for (id, value) in &self.values {
            PiFile::new(value.clone()).write(&run_dir.join(format!("{id}.yaml")))?;
        }
        Ok(())
    }
}

/// Scores run `name` of `opts.input` with every definition, writing
/// nothing; `files` are the run's files (by name), whose SHA-256 it takes.
pub fn evaluate_run(
    name: &TrialName,
    files: &[(String, PathBuf)],
    opts: &ScoreOptions,
    defs: &BTreeMap<String, Definition>,
) -> Result<RunScores> {
    let prefix = opts.input.join(name.run_prefix());
    let samples = read_trial(&prefix)?;
    let events_path = PathBuf::from(format!(
        "{}_{}.yaml",
        prefix.display(),
        names::TYPE_GAIT_EVENTS
    ));
    let events = if events_path.exists() {
        Some(GaitEvents::read(&events_path, None)?.0)
    } else {
        None
    };
    let none = BTreeMap::new();
    let mut values = Vec::new();
    for (id, def) in defs {
        let over = opts.overrides.get(id).unwrap_or(&none);
        let value = match trial_pi(def, over, &opts.protocol_file, &samples)? {
            Some(v) => v,
            // A gait PI, from the run's gait events.
            None => match events
                .as_ref()
                .and_then(|ev| gait_pi(id, ev, Pairing::Upstream))
            {
                Some(v) => v,
                None => continue,
            },
        };
        values.push((id.clone(), value));
    }
    let mut inputs = Vec::new();
    for (file, path) in files {
        inputs.push((file.clone(), sha256_file(path)?));
    }
    Ok(RunScores {
        name: name.clone(),
        values,
        inputs,
    })
}

/// Scores one run of `opts.input` with every definition, writing its PI
/// files under `dir/trials/<run>/`; returns its numbers.
pub fn score_run(
    name: &TrialName,
    opts: &ScoreOptions,
    defs: &BTreeMap<String, Definition>,
    dir: &Path,
) -> Result<Vec<Score>> {
    let run = evaluate_run(name, &[], opts, defs)?;
    run.write(dir)?;
    Ok(run.scores())
}

/// The files of each run in `dir` (by name, with their paths): those
/// whose name starts with the run's prefix and `_`.
pub fn run_files(dir: &Path, runs: &[TrialName]) -> Result<Vec<Vec<(String, PathBuf)>>> {
    let prefixes: Vec<String> = runs
        .iter()
        .map(|r| format!("{}_", r.run_prefix()))
        .collect();
    let mut out = vec![Vec::new(); runs.len()];
    let entries = crate::format::folder::list(dir, crate::format::folder::Rule::GIVEN)?;
    for e in entries {
        if e.kind != crate::format::folder::Kind::File {
            continue;
        }
        if let Some(k) = prefixes
            .iter()
            .position(|pre| e.name.starts_with(pre.as_str()))
        {
            out[k].push((e.name, e.path));
        }
    }
    Ok(out)
}

/// Digest of the protocol, definitions and inputs: the score id. Content
/// only: the same files give the same id wherever they were read from.
fn score_id(
    opts: &ScoreOptions,
    defs: &BTreeMap<String, Definition>,
    inputs: &BTreeMap<String, String>,
) -> String {
    Digest::new()
        .text(&opts.protocol_id)
        .text(&opts.protocol_version)
        .value(&opts.overrides)
        .value(&opts.metadata)
        .text(&definitions_digest(defs))
        .value(inputs)
        .short(12)
}

fn write_metadata(
    opts: &ScoreOptions,
    defs: &BTreeMap<String, Definition>,
    runs: usize,
    inputs: &BTreeMap<String, String>,
    dir: &Path,
) -> Result<()> {
    let meta = serde_json::json!({
        "exobench": crate::version::VERSION,
        "build": crate::version::BUILD,
        "git_commit": crate::version::COMMIT,
        "git_dirty": crate::version::DIRTY,
        "protocol": {
            "id": opts.protocol_id,
            "version": opts.protocol_version,
            "file": crate::defaults::origin(&opts.protocol_file),
            "sha256": sha256_config(&opts.protocol_file).ok(),
            "pi_parameters": opts.overrides,
        },
        "pi_definitions": {
            "ids": defs.keys().collect::<Vec<_>>(),
            "sha256": definitions_digest(defs),
        },
        "input": opts.input.display().to_string(),
        "inputs_sha256": inputs,
        "runs": runs,
        "more": opts.metadata,
        "provenance": opts.provenance,
    });
    let text = serde_json::to_string_pretty(&meta)
        .map_err(|e| Error::Data(format!("cannot encode the metadata: {e}")))?;
    write_atomic(&dir.join("metadata.json"), text.as_bytes())
}

/// Scores every run of `opts.input` with every definition in `defs`.
pub fn score_dir(opts: &ScoreOptions, defs: &BTreeMap<String, Definition>) -> Result<Scored> {
    score_dir_telling(opts, defs, &|_, _| {})
}

/// [`score_dir`], calling `progress(done, total)` as each run is scored
/// (before the files are written).
pub fn score_dir_telling(
    opts: &ScoreOptions,
    defs: &BTreeMap<String, Definition>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Scored> {
    for id in opts.overrides.keys() {
        if !defs.contains_key(id) {
            return Err(Error::in_field(
                &opts.protocol_file,
                format!("pi_parameters.{id}"),
                "no PI definition has this id",
            ));
        }
    }
    let mut runs = find_runs(&opts.input)?;
    if let Some(only) = &opts.only {
        runs.retain(|r| r.run_prefix() == *only);
        if runs.is_empty() {
            return Err(Error::in_field(
                &opts.input,
                "",
                format!("no standardized run `{only}` (no {only}_phase.csv) in this folder"),
            ));
        }
    }
    if runs.is_empty() {
        return Err(Error::in_field(
            &opts.input,
            "",
            "no standardized runs (no *_phase.csv) in this folder",
        ));
    }
    let files = run_files(&opts.input, &runs)?;
    let done = AtomicUsize::new(0);
    let parts = map_ordered_until(
        runs.iter().zip(&files),
        opts.workers,
        &opts.cancel,
        "scoring runs",
        |(r, f)| {
            let scored = evaluate_run(r, f, opts, defs);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, runs.len());
            scored
        },
    )?;
    write_scores(opts, defs, parts.into_iter().collect::<Result<Vec<_>>>()?)
}

/// Writes the scoring of `runs` (every run of `opts.input`, each scored by
/// [`evaluate_run`] with all its files): each run's PI files, the scores
/// table, its aggregates and the metadata, in the score id's folder.
pub fn write_scores(
    opts: &ScoreOptions,
    defs: &BTreeMap<String, Definition>,
    mut runs: Vec<RunScores>,
) -> Result<Scored> {
    runs.sort_by_key(|r| r.name.run_prefix());
    let inputs: BTreeMap<String, String> =
        runs.iter().flat_map(|r| r.inputs.iter().cloned()).collect();
    let id = score_id(opts, defs, &inputs);
    let dir = opts
        .out
        .join(&opts.protocol_id)
        .join(&opts.protocol_version)
        .join(&id);
    // The PI files (thousands, each synced: the disk's time) while the
    // tables are computed (the CPU's): the two overlap.
    let (files, tables) = std::thread::scope(|s| {
        let files = s.spawn(|| -> Result<()> {
            for r in crate::work::map_ordered(&runs, opts.workers, |r| r.write(&dir)) {
                r?;
            }
            Ok(())
        });
        let tables = (|| -> Result<(Vec<Score>, Vec<Aggregate>)> {
            let scores: Vec<Score> = runs.iter().flat_map(RunScores::scores).collect();
            let mut csv = String::from("run;subject;condition;pi;row;column;value\n");
            for s in &scores {
                s.push_csv_row(&mut csv);
            }
            write_atomic(&dir.join("scores.csv"), csv.as_bytes())?;
            let mut cond_ids: Vec<&str> = scores.iter().map(|s| s.condition.as_str()).collect();
            cond_ids.sort_unstable();
            cond_ids.dedup();
            let conds = read_conditions(&opts.input, &cond_ids)?;
            let aggregates = write_aggregates(&scores, &conds, defs, &dir)?;
            Ok((scores, aggregates))
        })();
        let files = files
            .join()
            .unwrap_or_else(|p| std::panic::resume_unwind(p));
        (files, tables)
    });
    // A run's PI files first, as when they were written before the tables.
    files?;
    let (scores, aggregates) = tables?;
    write_metadata(opts, defs, runs.len(), &inputs, &dir)?;
    Ok(Scored {
        dir,
        runs: runs.len(),
        scores,
        aggregates,
        per_run: runs,
    })
}
