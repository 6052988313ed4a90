//! Finishing: the trials' results gathered (from one run or its shards)
//! into the tables, leaderboards and failures.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::result::{read_result, ResultKey, TrialResult};
use super::{leaderboard, Failure, RESULT};
use crate::config::pi_definition::Definition;
use crate::error::{Error, Result};
use crate::format::atomic::write_atomic;
use crate::format::folder::{self, Kind, Rule};

/// Every `result.json` below `dir/submissions` as (id, key, path), and the
/// failures of every `shard_*.json` in `dir`.
pub(super) fn collect(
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
