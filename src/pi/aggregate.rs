//! Aggregation of a scoring's tidy table, as each PI's definition declares
//! it ([`crate::config::pi_definition::Aggregations`]): per condition and subject,
//! the statistics over a subject's runs of a condition; then per condition
//! across subjects, the statistics over each subject's value (the first
//! statistic over its runs).
//!
//! A condition's controller, terrain, speed and trial come from the
//! standardized folder's `condition_YY.yaml` (empty where a run has none),
//! so the groups read as controller × subject × speed.
//!
//! polars holds the tidy table and writes every table as Parquet.
//!
//! Files, beside `scores.csv`, each written under a temporary name and
//! renamed:
//! - `scores.parquet`: the tidy table with the condition's columns;
//! - `by_subject.{csv,parquet}`: `condition, trial, controller, terrain,
//!   speed_kmh, subject, pi, row, column, statistic, value, runs`, a row
//!   per statistic the definition declares over runs;
//! - `by_condition.{csv,parquet}`: `condition, trial, controller, terrain,
//!   speed_kmh, pi, row, column, statistic, value, subjects`, a row per
//!   statistic declared over subjects (sd NaN for one subject,
//!   [`crate::stats::MeanSd`]).

use std::collections::BTreeMap;
use std::path::Path;

use polars_core::df;
use polars_core::prelude::*;
use polars_io::prelude::ParquetWriter;

use crate::config::pi_definition::Definition;
use crate::error::{Error, Result};
use crate::format::atomic::write_atomic;
use crate::format::info::Condition;
use crate::stats::Stat;

/// One scored number.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Score {
    /// Run prefix (`subject_01_cond_02_run_01`).
    pub run: String,
    /// Subject (`01`).
    pub subject: String,
    /// Condition (`02`).
    pub condition: String,
    /// PI id.
    pub pi: String,
    /// Row label (or index) of the value, empty for scalars.
    pub row: String,
    /// Column label (or index), empty for scalars and vectors.
    pub column: String,
    /// The value (NaN and ±inf round-trip through JSON as themselves).
    #[serde(with = "crate::format::number::json_f64")]
    pub value: f64,
}
use crate::format::number::fmt_f64;

/// What a condition was, as its file says.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ConditionInfo {
    /// Trial id (the condition file's `trial` key), if any.
    pub trial: String,
    /// Controller.
    pub controller: String,
    /// Terrain.
    pub terrain: String,
    /// Treadmill speed, km/h; `None` overground.
    pub speed_kmh: Option<f64>,
}

impl ConditionInfo {
    /// What the condition was, in a reader's words: the controller by the
    /// reference's name, the speed, the terrain (`FSM, 1 km/h, treadmill`;
    /// `Blend, overground`); empty when the file says none of them.
    pub fn label(&self) -> String {
        let controller = crate::names::condition::controller_label(&self.controller).to_owned();
        let speed = self
            .speed_kmh
            .map(|v| format!("{} km/h", crate::format::number::fmt_f64(v)));
        [Some(controller), speed, Some(self.terrain.clone())]
            .into_iter()
            .flatten()
            .filter(|s| !s.is_empty())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The condition files of a standardized folder, by condition id (`01`);
/// conditions without a file are absent.
pub fn read_conditions(dir: &Path, ids: &[&str]) -> Result<BTreeMap<String, ConditionInfo>> {
    let mut out = BTreeMap::new();
    for id in ids {
        let path = dir.join(format!("condition_{id}.yaml"));
        if !path.exists() {
            continue;
        }
        let c = Condition::read(&path)?;
        let trial = c
            .extra
            .iter()
            .find(|(k, _)| k == "trial")
            .map(|(_, v)| v.clone())
            .unwrap_or_default();
        out.insert(
            (*id).to_owned(),
            ConditionInfo {
                trial,
                controller: c.controller,
                terrain: c.terrain,
                speed_kmh: c.speed_kmh,
            },
        );
    }
    Ok(out)
}

/// One row of the per-condition table: a statistic the PI's definition
/// declares over subjects, of the subjects' values.
#[derive(Debug, Clone, PartialEq)]
pub struct Aggregate {
    /// Condition id.
    pub condition: String,
    /// The condition's file.
    pub info: ConditionInfo,
    /// PI id.
    pub pi: String,
    /// Row label.
    pub row: String,
    /// Column label.
    pub column: String,
    /// Which statistic.
    pub statistic: Stat,
    /// Its value ([`Stat::of`]: sd NaN for one subject).
    pub value: f64,
    /// Subjects.
    pub subjects: u32,
}

fn polars_err(file: &Path, e: PolarsError) -> Error {
    Error::in_field(file, "", format!("aggregating the scores: {e}"))
}

/// The tidy table as a data frame, with the condition's columns.
pub fn tidy_frame(
    scores: &[Score],
    conds: &BTreeMap<String, ConditionInfo>,
) -> PolarsResult<DataFrame> {
    let none = ConditionInfo::default();
    let n = scores.len();
    let mut text: [Vec<String>; 9] = std::array::from_fn(|_| Vec::with_capacity(n));
    let (mut speed, mut value) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for s in scores {
        let c = conds.get(&s.condition).unwrap_or(&none);
        let fields = [
            &s.run,
            &s.subject,
            &s.condition,
            &c.trial,
            &c.controller,
            &c.terrain,
            &s.pi,
            &s.row,
            &s.column,
        ];
        for (v, f) in text.iter_mut().zip(fields) {
            v.push(f.clone());
        }
        speed.push(c.speed_kmh);
        value.push(s.value);
    }
    let [run, subject, condition, trial, controller, terrain, pi, row, column] = text;
    df!(
        "run" => run,
        "subject" => subject,
        "condition" => condition,
        "trial" => trial,
        "controller" => controller,
        "terrain" => terrain,
        "speed_kmh" => speed,
        "pi" => pi,
        "row" => row,
        "column" => column,
        "value" => value,
    )
}

/// A group's key: the condition's columns, the subject (empty across
/// subjects), then the value's. Ordered as the tables are sorted: text in
/// byte order, a missing speed after every speed.
#[derive(Debug, Clone, PartialEq)]
struct Key {
    condition: String,
    info: ConditionInfo,
    subject: String,
    pi: String,
    row: String,
    column: String,
}

impl Key {
    fn cmp(&self, o: &Key) -> std::cmp::Ordering {
        let speed = |k: &Key| (k.info.speed_kmh.is_none(), k.info.speed_kmh.unwrap_or(0.0));
        (
            &self.condition,
            &self.info.trial,
            &self.info.controller,
            &self.info.terrain,
        )
            .cmp(&(
                &o.condition,
                &o.info.trial,
                &o.info.controller,
                &o.info.terrain,
            ))
            .then_with(|| {
                let (a, b) = (speed(self), speed(o));
                a.0.cmp(&b.0).then(a.1.total_cmp(&b.1))
            })
            .then_with(|| {
                (&self.subject, &self.pi, &self.row, &self.column)
                    .cmp(&(&o.subject, &o.pi, &o.row, &o.column))
            })
    }
}

/// `values` grouped by key, groups in key order.
fn grouped(mut items: Vec<(Key, f64)>) -> Vec<(Key, Vec<f64>)> {
    // A stable sort keeps each group's values in the order they came.
    items.sort_by(|a, b| a.0.cmp(&b.0));
    let mut out: Vec<(Key, Vec<f64>)> = Vec::new();
    for (k, v) in items {
        match out.last_mut() {
            Some((last, vs)) if *last == k => vs.push(v),
            _ => out.push((k, vec![v])),
        }
    }
    out
}

/// Per condition and subject: a statistic over the subject's runs.
#[derive(Debug, Clone, PartialEq)]
struct SubjectStat {
    key: Key,
    statistic: Stat,
    value: f64,
    runs: u32,
}

/// The aggregation of `pi`: its definition's, else the mean over runs,
/// then mean and sd over subjects.
fn aggregations_of<'a>(
    defs: &'a BTreeMap<String, Definition>,
    pi: &str,
) -> (&'a [Stat], &'a [Stat]) {
    const RUNS: [Stat; 1] = [Stat::Mean];
    const SUBJECTS: [Stat; 2] = [Stat::Mean, Stat::Sd];
    defs.get(pi).map_or((&RUNS, &SUBJECTS), |d| {
        (&d.aggregations.runs[..], &d.aggregations.subjects[..])
    })
}

fn by_subject(
    scores: &[Score],
    conds: &BTreeMap<String, ConditionInfo>,
    defs: &BTreeMap<String, Definition>,
) -> Vec<SubjectStat> {
    let none = ConditionInfo::default();
    let items = scores
        .iter()
        .map(|s| {
            let key = Key {
                condition: s.condition.clone(),
                info: conds.get(&s.condition).unwrap_or(&none).clone(),
                subject: s.subject.clone(),
                pi: s.pi.clone(),
                row: s.row.clone(),
                column: s.column.clone(),
            };
            (key, s.value)
        })
        .collect();
    grouped(items)
        .into_iter()
        .flat_map(|(key, v)| {
            let (runs, _) = aggregations_of(defs, &key.pi);
            runs.iter()
                .map(|&st| SubjectStat {
                    key: key.clone(),
                    statistic: st,
                    value: st.of(&v),
                    runs: v.len() as u32,
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Per condition across subjects, from each subject's value (the first
/// statistic over its runs).
fn by_condition(subjects: &[SubjectStat], defs: &BTreeMap<String, Definition>) -> Vec<Aggregate> {
    let items = subjects
        .iter()
        .filter(|s| Some(&s.statistic) == aggregations_of(defs, &s.key.pi).0.first())
        .map(|s| {
            let key = Key {
                subject: String::new(),
                ..s.key.clone()
            };
            (key, s.value)
        })
        .collect();
    grouped(items)
        .into_iter()
        .flat_map(|(k, v)| {
            let (_, over) = aggregations_of(defs, &k.pi);
            over.iter()
                .map(|&st| Aggregate {
                    condition: k.condition.clone(),
                    info: k.info.clone(),
                    pi: k.pi.clone(),
                    row: k.row.clone(),
                    column: k.column.clone(),
                    statistic: st,
                    value: st.of(&v),
                    subjects: v.len() as u32,
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

/// One table's columns, for its CSV text and its data frame.
enum Col {
    Text(&'static str, Vec<String>),
    Number(&'static str, Vec<Option<f64>>),
    Count(&'static str, Vec<u32>),
}

fn condition_cols<'a>(
    keys: impl Iterator<Item = &'a ConditionInfo> + Clone,
    conds: Vec<String>,
) -> Vec<Col> {
    let text = |f: fn(&ConditionInfo) -> &String| keys.clone().map(|i| f(i).clone()).collect();
    vec![
        Col::Text("condition", conds),
        Col::Text("trial", text(|i| &i.trial)),
        Col::Text("controller", text(|i| &i.controller)),
        Col::Text("terrain", text(|i| &i.terrain)),
        Col::Number("speed_kmh", keys.clone().map(|i| i.speed_kmh).collect()),
    ]
}

fn subject_table(rows: &[SubjectStat]) -> Vec<Col> {
    let text = |f: fn(&Key) -> &String| rows.iter().map(|r| f(&r.key).clone()).collect();
    let mut cols = condition_cols(rows.iter().map(|r| &r.key.info), text(|k| &k.condition));
    cols.extend([
        Col::Text("subject", text(|k| &k.subject)),
        Col::Text("pi", text(|k| &k.pi)),
        Col::Text("row", text(|k| &k.row)),
        Col::Text("column", text(|k| &k.column)),
        Col::Text(
            "statistic",
            rows.iter().map(|r| r.statistic.name().to_owned()).collect(),
        ),
        Col::Number("value", rows.iter().map(|r| Some(r.value)).collect()),
        Col::Count("runs", rows.iter().map(|r| r.runs).collect()),
    ]);
    cols
}

fn condition_table(rows: &[Aggregate]) -> Vec<Col> {
    let text = |f: fn(&Aggregate) -> &String| rows.iter().map(|r| f(r).clone()).collect();
    let mut cols = condition_cols(rows.iter().map(|r| &r.info), text(|r| &r.condition));
    cols.extend([
        Col::Text("pi", text(|r| &r.pi)),
        Col::Text("row", text(|r| &r.row)),
        Col::Text("column", text(|r| &r.column)),
        Col::Text(
            "statistic",
            rows.iter().map(|r| r.statistic.name().to_owned()).collect(),
        ),
        Col::Number("value", rows.iter().map(|r| Some(r.value)).collect()),
        Col::Count("subjects", rows.iter().map(|r| r.subjects).collect()),
    ]);
    cols
}

/// A table as `;`-separated text: strings as they are, numbers as
/// EUROBENCH files write them, missing values empty.
fn to_csv(cols: &[Col], height: usize) -> String {
    let name = |c: &Col| match c {
        Col::Text(n, _) | Col::Number(n, _) | Col::Count(n, _) => *n,
    };
    let mut out = cols.iter().map(name).collect::<Vec<_>>().join(";");
    out.push('\n');
    for i in 0..height {
        for (j, c) in cols.iter().enumerate() {
            if j > 0 {
                out.push(';');
            }
            match c {
                Col::Text(_, v) => out.push_str(&v[i]),
                Col::Number(_, v) => {
                    if let Some(x) = v[i] {
                        out.push_str(&fmt_f64(x));
                    }
                }
                Col::Count(_, v) => out.push_str(&v[i].to_string()),
            }
        }
        out.push('\n');
    }
    out
}

fn to_frame(cols: Vec<Col>) -> PolarsResult<DataFrame> {
    let height = match cols.first() {
        Some(Col::Text(_, v)) => v.len(),
        _ => 0,
    };
    DataFrame::new(
        height,
        cols.into_iter()
            .map(|c| match c {
                Col::Text(n, v) => Column::new(n.into(), v),
                Col::Number(n, v) => Column::new(n.into(), v),
                Col::Count(n, v) => Column::new(n.into(), v),
            })
            .collect(),
    )
}

fn parquet(df: &mut DataFrame) -> PolarsResult<Vec<u8>> {
    let mut buf = Vec::new();
    ParquetWriter::new(&mut buf).finish(df)?;
    Ok(buf)
}

/// Aggregates `scores` as their PIs' definitions declare (`defs`) and
/// writes the tables of the module docs into `dir`; returns the
/// per-condition rows.
pub fn write_aggregates(
    scores: &[Score],
    conds: &BTreeMap<String, ConditionInfo>,
    defs: &BTreeMap<String, Definition>,
    dir: &Path,
) -> Result<Vec<Aggregate>> {
    let table = dir.join("scores.parquet");
    let mut tidy = tidy_frame(scores, conds).map_err(|e| polars_err(&table, e))?;
    write_atomic(
        &table,
        &parquet(&mut tidy).map_err(|e| polars_err(&table, e))?,
    )?;
    let subjects = by_subject(scores, conds, defs);
    let groups = by_condition(&subjects, defs);
    let tables = [
        ("by_subject", subject_table(&subjects), subjects.len()),
        ("by_condition", condition_table(&groups), groups.len()),
    ];
    for (name, cols, height) in tables {
        write_atomic(
            &dir.join(format!("{name}.csv")),
            to_csv(&cols, height).as_bytes(),
        )?;
        let pq = dir.join(format!("{name}.parquet"));
        let mut df = to_frame(cols).map_err(|e| polars_err(&pq, e))?;
        write_atomic(&pq, &parquet(&mut df).map_err(|e| polars_err(&pq, e))?)?;
    }
    Ok(groups)
}
