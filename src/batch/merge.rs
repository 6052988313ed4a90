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

/// A shard's file: `shard_<i>_of_<n>.started` as it starts, then its
/// summary `shard_<i>_of_<n>.json`, written last, atomically, by a shard
/// that ran to its end: the summary is what says the shard finished.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct ShardFile {
    index: u32,
    count: u32,
    finished: bool,
}

impl ShardFile {
    fn parse(name: &str) -> Option<ShardFile> {
        let rest = name.strip_prefix("shard_")?;
        let (rest, finished) = match rest.strip_suffix(".json") {
            Some(r) => (r, true),
            None => (rest.strip_suffix(".started")?, false),
        };
        let (i, n) = rest.split_once("_of_")?;
        Some(ShardFile {
            index: i.parse().ok()?,
            count: n.parse().ok()?,
            finished,
        })
    }
}

/// Every `result.json` below `dir/submissions` as (id, key, path), the
/// failures of every `shard_<i>_of_<n>.json` in `dir`, and every shard file.
fn collect(
    dir: &Path,
    results: &mut Vec<(String, String, PathBuf)>,
    failures: &mut Vec<Failure>,
    shards: &mut Vec<(ShardFile, PathBuf)>,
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
        let Some(shard) = ShardFile::parse(&e.name).filter(|_| e.kind == Kind::File) else {
            continue;
        };
        shards.push((shard, p.clone()));
        if shard.finished {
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

/// Refuses a merge before every shard has finished: every shard `0..n`
/// of one count `n` must have its summary, or its results may be partial
/// (a task still running, killed or cancelled), and a leaderboard from them
/// would silently lack trials. A folder a run without `--shard` finished
/// (its `failures.csv`, written last) has no shard files and needs none.
fn check_finished(dirs: &[PathBuf], shards: &[(ShardFile, PathBuf)]) -> Result<()> {
    let folders = || {
        dirs.iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let Some((first, first_path)) = shards.first() else {
        if let Some(d) = dirs.iter().find(|d| !d.join("failures.csv").is_file()) {
            return Err(Error::Data(format!(
                "{}: no shard has started or finished here (no shard_<i>_of_<n>.json or .started) and no run finished it (no failures.csv): not a batch's output",
                d.display()
            )));
        }
        return Ok(());
    };
    if let Some((_, p)) = shards.iter().find(|(s, _)| s.count != first.count) {
        return Err(Error::Data(format!(
            "{} and {}: shards of batches split differently; merge the shards of one batch",
            first_path.display(),
            p.display()
        )));
    }
    let n = first.count;
    let finished = |i: u32| shards.iter().any(|(s, _)| s.index == i && s.finished);
    let started = |i: u32| shards.iter().any(|(s, _)| s.index == i);
    let missing: Vec<u32> = (0..n).filter(|&i| !finished(i)).collect();
    if missing.is_empty() {
        return Ok(());
    }
    let list = |which: &[u32]| {
        which
            .iter()
            .map(u32::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    };
    let cut: Vec<u32> = missing.iter().copied().filter(|&i| started(i)).collect();
    let unseen: Vec<u32> = missing.iter().copied().filter(|&i| !started(i)).collect();
    let mut why = Vec::new();
    if !cut.is_empty() {
        let names = |name: fn(&super::Shard) -> String| {
            cut.iter()
                .map(|&index| name(&super::Shard { index, count: n }))
                .collect::<Vec<_>>()
                .join(", ")
        };
        why.push(format!(
            "shard {} of {n} started and has not finished ({}, no {}): still running, or killed or cancelled, so its output may be partial",
            list(&cut),
            names(super::Shard::started_name),
            names(super::Shard::summary_name)
        ));
    }
    if !unseen.is_empty() {
        why.push(format!("shard {} of {n} has not started", list(&unseen)));
    }
    Err(Error::Data(format!(
        "{}: {}; run them (--shard i/{n}) to their end, then merge",
        folders(),
        why.join("; ")
    )))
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
/// when a shard has not finished or one trial has two different results.
pub fn gather(dirs: &[PathBuf]) -> Result<(Vec<Found>, Vec<Failure>)> {
    let mut found = Vec::new();
    let mut failures = Vec::new();
    let mut shards = Vec::new();
    for s in dirs {
        collect(s, &mut found, &mut failures, &mut shards)?;
    }
    check_finished(dirs, &shards)?;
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
