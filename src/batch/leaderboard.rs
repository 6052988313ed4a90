//! Leaderboards across submissions, one per protocol.
//!
//! For every value a PI definition ranks (its `better`), per condition and
//! over all conditions (`all`): each submission's mean over its subjects of
//! each subject's mean over runs, the sample standard deviation over
//! subjects and their number; submissions ranked by the mean in the
//! definition's direction (equal means share a rank; a value that is not a
//! number ranks last).
//!
//! With their uncertainty ([`crate::stats::compare`]): every ranked value
//! with 3 subjects or more has the 95 % interval of its mean over subjects,
//! and a tie group: the submissions not distinguishable from the board's
//! best (permutation tests of the difference of subject means against it,
//! Holm-adjusted, 5 %) share group 1, then the same from the best of the
//! rest, down the board. Different labs have different subjects, so these
//! comparisons are unpaired. A value with fewer than 3 subjects gets no
//! interval and no group, and its row says so. Every resampling is seeded
//! by the value's and the submissions' names.
//!
//! Written as `<protocol>_<version>.csv` (every row), `.json` (every row,
//! with the methods) and `.md` (the `all` rankings).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::batch::TrialResult;
use crate::config::pi_definition::{Definition, Direction};
use crate::error::Result;
use crate::format::atomic::write_atomic;
use crate::format::escape::{csv_field, md_cell, md_code};
use crate::format::number::fmt_f64;
use crate::stats::compare::{
    holm, mean_ci, seed_of, signed_rank, tie_groups, Group, Interval, Paired, TOO_FEW,
};
use crate::stats::Stat;

/// How tie groups are formed, as the outputs name it.
pub const TIE_RULE: &str = "tie groups: not distinguishable from the group's first at 5 % \
    (two-sided permutation tests of the difference of subject means, Holm-adjusted), \
    formed from the best down";
/// How the intervals are made, as the outputs name it.
pub const INTERVAL_RULE: &str = "95 % interval of the mean over subjects: the t interval \
    for 3 to 9 subjects, the percentile bootstrap (9999 resamples, seeded) from 10";

/// The condition label of the pooled rows.
pub const ALL: &str = "all";

/// Between a board's version and the digest of a protocol that is not the
/// facility's: `exosmooth_1.0+lab-1a2b3c4d`.
pub const OWN: &str = "+lab-";

/// One submission's place for one value.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Entry {
    /// PI id.
    pub pi: String,
    /// Row label (vector label, matrix row), empty for scalars.
    pub row: String,
    /// Column label, empty for scalars and vectors.
    pub column: String,
    /// Condition id, or [`ALL`].
    pub condition: String,
    /// 1 is best.
    pub rank: usize,
    /// The submission.
    pub submission: String,
    /// Its lab, controller and estimator.
    pub lab: String,
    /// Controller under test.
    pub controller: String,
    /// Estimator under test.
    pub estimator: String,
    /// Which statistic over subjects is ranked: the first the PI's
    /// definition declares over subjects, of each subject's value (the
    /// first it declares over runs).
    pub statistic: Stat,
    /// Its value.
    #[serde(with = "crate::format::number::json_f64")]
    pub value: f64,
    /// Sample standard deviation over subjects, when the definition
    /// declares it (else NaN; NaN for one subject).
    #[serde(with = "crate::format::number::json_f64")]
    pub sd: f64,
    /// Subjects.
    pub subjects: usize,
    /// The 95 % interval of the mean over subjects (none for fewer than 3).
    pub interval: Option<Interval>,
    /// Its tie group (none for fewer than 3 subjects, or a value that is
    /// not a number).
    pub tie: Option<Group>,
}

/// Key of one ranked value: (pi, row, column, condition).
type Value = (String, String, String, String);

/// Per condition, each subject's value.
type ByCondition<'a> = BTreeMap<&'a str, BTreeMap<&'a str, f64>>;

/// Per subject: the run values, in trial-id order.
type Subjects = BTreeMap<String, Vec<f64>>;

/// The leaderboards being gathered, one trial result at a time: per
/// protocol, value and submission, each subject's run values.
/// Its size is that of the leaderboards, not of the trials.
#[derive(Debug, Default)]
pub struct Accumulator {
    acc: BTreeMap<(String, String), BTreeMap<Value, BTreeMap<String, Subjects>>>,
    who: BTreeMap<String, (String, String, String)>,
}

/// The board (protocol id, version) a result is ranked on. A lab's own
/// copy of a protocol (other parameters, same id) is ranked on a board of
/// its own, named by its digest.
pub fn board_of(r: &TrialResult) -> (String, String) {
    let version = if r.official {
        r.protocol_version.clone()
    } else {
        format!(
            "{}{OWN}{}",
            r.protocol_version,
            r.protocol_sha256.get(..8).unwrap_or("")
        )
    };
    (r.protocol_id.clone(), version)
}

impl Accumulator {
    /// Adds a trial's ranked values (those with a direction in `defs`).
    /// Results must come in trial-id order, so that sums add up the same
    /// way whatever order they were produced in (one run, or shards).
    pub fn add(&mut self, r: &TrialResult, defs: &BTreeMap<String, Definition>) {
        self.who.insert(
            r.submission.clone(),
            (r.lab.clone(), r.controller.clone(), r.estimator.clone()),
        );
        let proto = self.acc.entry(board_of(r)).or_default();
        for s in &r.scores {
            let Some(def) = defs.get(&s.pi) else { continue };
            if def.direction(&s.row, &s.column).is_none() {
                continue;
            }
            for cond in [s.condition.as_str(), ALL] {
                let e = proto
                    .entry((
                        s.pi.clone(),
                        s.row.clone(),
                        s.column.clone(),
                        cond.to_owned(),
                    ))
                    .or_default()
                    .entry(r.submission.clone())
                    .or_default()
                    .entry(s.subject.clone())
                    .or_default();
                e.push(s.value);
            }
        }
    }

    /// Within each submission, its conditions compared pairwise on every
    /// ranked value, over the subjects that walked both (Wilcoxon's
    /// signed-rank test and the Hodges–Lehmann interval, Holm-adjusted
    /// over the submission's table), as CSV text per submission.
    pub fn paired(&self, defs: &BTreeMap<String, Definition>) -> BTreeMap<String, String> {
        let mut rows: BTreeMap<&str, Vec<(String, Option<Paired>)>> = BTreeMap::new();
        for values in self.acc.values() {
            // Per value and submission: per condition, each subject's value.
            let mut by: BTreeMap<(&str, &str, &str, &str), ByCondition> = BTreeMap::new();
            for ((pi, row, column, condition), subs) in values {
                if condition == ALL {
                    continue;
                }
                let per_subject = defs[pi]
                    .aggregations
                    .runs
                    .first()
                    .copied()
                    .unwrap_or(Stat::Mean);
                for (sub, subjects) in subs {
                    let e = by
                        .entry((sub, pi, row, column))
                        .or_default()
                        .entry(condition)
                        .or_default();
                    for (subject, runs) in subjects {
                        e.insert(subject, per_subject.of(runs));
                    }
                }
            }
            for ((sub, pi, row, column), conds) in by {
                let conds: Vec<(&&str, &BTreeMap<&str, f64>)> = conds.iter().collect();
                for (i, (ca, a)) in conds.iter().enumerate() {
                    for (cb, b) in &conds[i + 1..] {
                        let (x, y): (Vec<f64>, Vec<f64>) = a
                            .iter()
                            .filter_map(|(s, v)| b.get(s).map(|w| (*v, *w)))
                            .unzip();
                        let key = format!(
                            "{};{};{};{ca};{cb};{}",
                            csv_field(pi),
                            csv_field(row),
                            csv_field(column),
                            x.len()
                        );
                        rows.entry(sub)
                            .or_default()
                            .push((key, signed_rank(&x, &y)));
                    }
                }
            }
        }
        let mut out = BTreeMap::new();
        for (sub, rs) in rows {
            let p: Vec<f64> = rs
                .iter()
                .map(|r| r.1.map_or(f64::NAN, |x| x.test.p))
                .collect();
            let mut csv = String::from(
                "pi;row;column;condition_a;condition_b;subjects;median_difference;hodges_lehmann;\
                 ci_low;ci_high;ci_level;interval;w;p;p_holm;test;note\n",
            );
            for ((key, r), adj) in rs.iter().zip(holm(&p)) {
                match r {
                    Some(x) => {
                        let _ = writeln!(
                            csv,
                            "{key};{};{};{};{};{};{};{};{};{};{};",
                            fmt_f64(x.median_difference),
                            fmt_f64(x.hodges_lehmann),
                            fmt_f64(x.ci.low),
                            fmt_f64(x.ci.high),
                            fmt_f64(x.ci_level),
                            x.ci.method,
                            fmt_f64(x.test.statistic),
                            fmt_f64(x.test.p),
                            fmt_f64(adj),
                            x.test.method
                        );
                    }
                    None => {
                        let _ = writeln!(csv, "{key};;;;;;;;;;;{TOO_FEW}");
                    }
                }
            }
            out.insert(sub.to_owned(), csv);
        }
        out
    }

    /// The leaderboards, by (protocol id, version), each in value order.
    pub fn entries(
        self,
        defs: &BTreeMap<String, Definition>,
    ) -> BTreeMap<(String, String), Vec<Entry>> {
        let mut out = BTreeMap::new();
        for (proto, values) in self.acc {
            let mut entries = Vec::new();
            for ((pi, row, column, condition), subs) in values {
                let dir = defs[&pi]
                    .direction(&row, &column)
                    .unwrap_or(Direction::Lower);
                let agg = &defs[&pi].aggregations;
                let (per_subject, ranked_by) = (
                    agg.runs.first().copied().unwrap_or(Stat::Mean),
                    agg.subjects.first().copied().unwrap_or(Stat::Mean),
                );
                let with_sd = agg.subjects.contains(&Stat::Sd);
                let mut ranked: Vec<(String, f64, f64, Vec<f64>)> = subs
                    .into_iter()
                    .map(|(sub, subjects)| {
                        let values: Vec<f64> =
                            subjects.values().map(|runs| per_subject.of(runs)).collect();
                        let sd = if with_sd {
                            Stat::Sd.of(&values)
                        } else {
                            f64::NAN
                        };
                        (sub, ranked_by.of(&values), sd, values)
                    })
                    .collect();
                // Best first; a mean that is not a number last; then by name.
                let score = |m: f64| match (m.is_nan(), dir) {
                    (true, _) => f64::INFINITY,
                    (false, Direction::Lower) => m,
                    (false, Direction::Higher) => -m,
                };
                ranked.sort_by(|a, b| score(a.1).total_cmp(&score(b.1)).then(a.0.cmp(&b.0)));
                // Seeded by what is compared, so a board is the same in any run or shard.
                let context = format!("{}/{}/{pi}/{row}/{column}/{condition}", proto.0, proto.1);
                let values: Vec<&[f64]> = ranked.iter().map(|r| r.3.as_slice()).collect();
                let ties = tie_groups(&values, seed_of(&context));
                let mut rank = 0;
                for (i, ((sub, mean, sd, values), tie)) in ranked.iter().zip(ties).enumerate() {
                    if i == 0 || score(*mean) != score(ranked[i - 1].1) {
                        rank = i + 1;
                    }
                    let (lab, controller, estimator) = self.who[sub].clone();
                    entries.push(Entry {
                        pi: pi.clone(),
                        row: row.clone(),
                        column: column.clone(),
                        condition: condition.clone(),
                        rank,
                        submission: sub.clone(),
                        lab,
                        controller,
                        estimator,
                        statistic: ranked_by,
                        value: *mean,
                        sd: *sd,
                        subjects: values.len(),
                        interval: mean_ci(values, seed_of(&format!("{context}/{sub}"))),
                        tie,
                    });
                }
            }
            out.insert(proto, entries);
        }
        out
    }
}

/// Writes every protocol's leaderboard into `dir`; returns the files.
pub fn write(
    acc: Accumulator,
    defs: &BTreeMap<String, Definition>,
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for ((id, version), entries) in acc.entries(defs) {
        let files = render(&id, &version, &entries)?;
        for (ext, bytes) in [
            ("csv", files.csv.as_bytes()),
            ("json", files.json.as_slice()),
            ("md", files.md.as_bytes()),
        ] {
            let p = dir.join(format!("{}.{ext}", files.stem));
            write_atomic(&p, bytes)?;
            written.push(p);
        }
    }
    Ok(written)
}

/// A board's files, as text.
#[derive(Debug, Clone)]
pub struct BoardFiles {
    /// `<protocol>_<version>`: the files' name.
    pub stem: String,
    /// Every row.
    pub csv: String,
    /// Every row, with the methods.
    pub json: Vec<u8>,
    /// The `all` rankings.
    pub md: String,
}

/// The files of protocol `id` version `version`'s board of `entries`.
pub fn render(id: &str, version: &str, entries: &[Entry]) -> Result<BoardFiles> {
    let stem = format!("{id}_{version}");
    Ok(BoardFiles {
        csv: board_csv(entries),
        json: board_json(id, version, entries)?,
        md: board_md(id, version, &stem, entries),
        stem,
    })
}

/// The board as CSV: every entry, per condition.
fn board_csv(entries: &[Entry]) -> String {
    let mut csv = String::from(
        "pi;row;column;condition;rank;submission;lab;controller;estimator;statistic;value;sd;subjects;\
         ci_low;ci_high;interval;tie_group;p_holm;tie_test;note\n",
    );
    for e in entries {
        let (lo, hi, method) = e
            .interval
            .map_or((f64::NAN, f64::NAN, ""), |i| (i.low, i.high, i.method));
        let (group, p) = e.tie.map_or((String::new(), f64::NAN), |g| {
            (g.group.to_string(), g.p_holm)
        });
        let _ = writeln!(
            csv,
            "{};{};{};{};{};{};{};{};{};{};{};{};{};{};{};{};{};{};{};{}",
            csv_field(&e.pi),
            csv_field(&e.row),
            csv_field(&e.column),
            csv_field(&e.condition),
            e.rank,
            csv_field(&e.submission),
            csv_field(&e.lab),
            csv_field(&e.controller),
            csv_field(&e.estimator),
            e.statistic.name(),
            fmt_f64(e.value),
            fmt_f64(e.sd),
            e.subjects,
            fmt_f64(lo),
            fmt_f64(hi),
            method,
            group,
            fmt_f64(p),
            if e.tie.is_some() {
                "permutation vs group's first, Holm, 5 %"
            } else {
                ""
            },
            note(e),
        );
    }
    csv
}

/// The board as Markdown: all conditions pooled, one row per PI.
fn board_md(id: &str, version: &str, stem: &str, entries: &[Entry]) -> String {
    let own = if version.contains(OWN) {
        "Scored with a protocol of this id that is not the facility's (its content differs: other PI parameters, say), so ranked here, apart from the facility's board.\n\n"
    } else {
        ""
    };
    let mut md = format!(
        "# Leaderboard: protocol `{id}` version {version}\n\n{own}All conditions pooled: each submission's statistic over subjects (of each subject's value over runs), as the PI's definition declares its aggregation (mean over runs, then mean ± sd over subjects, for most), best first, with [the {INTERVAL_RULE}] and its {TIE_RULE}. Per condition: `{stem}.csv` and `{stem}.json`.\n\n| PI | value | ranking |\n|---|---|---|\n"
    );
    let mut rows: BTreeMap<(&str, &str, &str), Vec<&Entry>> = BTreeMap::new();
    for e in entries.iter().filter(|e| e.condition == ALL) {
        rows.entry((&e.pi, &e.row, &e.column)).or_default().push(e);
    }
    for ((pi, row, column), es) in rows {
        let label = [row, column]
            .iter()
            .filter(|s| !s.is_empty())
            .copied()
            .collect::<Vec<_>>()
            .join(" / ");
        let ranking = es
            .iter()
            .map(|e| {
                let sd = if e.sd.is_nan() {
                    String::new()
                } else {
                    format!(" ± {:.4}", e.sd)
                };
                let ci = e
                    .interval
                    .map(|i| format!(" [{:.4}, {:.4}]", i.low, i.high))
                    .unwrap_or_default();
                let tie = match e.tie {
                    Some(g) => format!(", tie group {}", g.group),
                    None => format!(", {}", note(e)),
                };
                format!(
                    "{}. {} ({} / {}): {} {:.4}{sd}{ci}, {} subj.{tie}",
                    e.rank,
                    md_cell(&e.submission),
                    md_cell(&e.controller),
                    md_cell(&e.estimator),
                    e.statistic.name(),
                    e.value,
                    e.subjects
                )
            })
            .collect::<Vec<_>>()
            .join("<br>");
        let _ = writeln!(
            md,
            "| `{}` | {} | {ranking} |",
            md_code(pi),
            md_cell(&label)
        );
    }
    md
}

/// The board as JSON: its rules and every entry.
fn board_json(id: &str, version: &str, entries: &[Entry]) -> Result<Vec<u8>> {
    // Serialized from the entries as they are: a JSON value tree of
    // every entry would be several times the board's size.
    #[derive(serde::Serialize)]
    struct Board<'a> {
        protocol: &'a str,
        version: &'a str,
        intervals: &'a str,
        ties: &'a str,
        entries: &'a [Entry],
    }
    let board = Board {
        protocol: id,
        version,
        intervals: INTERVAL_RULE,
        ties: TIE_RULE,
        entries,
    };
    let mut json = serde_json::to_vec_pretty(&board)
        .map_err(|e| crate::error::Error::Data(format!("cannot encode the board: {e}")))?;
    json.push(b'\n');
    Ok(json)
}

/// Why a row has no interval or group (empty when it has both).
fn note(e: &Entry) -> &'static str {
    if e.subjects < crate::stats::compare::MIN_N {
        TOO_FEW
    } else if e.tie.is_none() {
        "not a number: not tested"
    } else {
        ""
    }
}
