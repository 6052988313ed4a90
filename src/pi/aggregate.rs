//! Aggregation of a scoring's tidy table with polars: per condition and
//! subject (the mean over a subject's runs of a condition), then per
//! condition across subjects (mean, sample standard deviation, count).
//!
//! A condition's controller, terrain, speed and trial come from the
//! standardized folder's `condition_YY.yaml` (empty where a run has none),
//! so the groups read as controller × subject × speed.
//!
//! Files, beside `scores.csv`, each written under a temporary name and
//! renamed:
//! - `scores.parquet`: the tidy table with the condition's columns;
//! - `by_subject.{csv,parquet}`: `condition, trial, controller, terrain,
//!   speed_kmh, subject, pi, row, column, mean, runs`;
//! - `by_condition.{csv,parquet}`: `condition, trial, controller, terrain,
//!   speed_kmh, pi, row, column, mean, sd, subjects` (sd empty for one
//!   subject).

use std::collections::BTreeMap;
use std::path::Path;

use polars::prelude::*;

use crate::error::{Error, Result};
use crate::format::atomic::write_atomic;
use crate::format::info::Condition;
use crate::format::number::fmt_f64;
use crate::pi::engine::Score;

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

/// One group of [`by_condition`]: the mean over subjects of their means.
#[derive(Debug, Clone, PartialEq)]
pub struct Aggregate {
    /// Condition id.
    pub condition: String,
    /// What the condition was.
    pub info: ConditionInfo,
    /// PI id.
    pub pi: String,
    /// Row label.
    pub row: String,
    /// Column label.
    pub column: String,
    /// Mean over subjects.
    pub mean: f64,
    /// Sample standard deviation over subjects (`None` for one subject).
    pub sd: Option<f64>,
    /// Subjects.
    pub subjects: u32,
}

fn polars_err(file: &Path, e: PolarsError) -> Error {
    Error::in_field(file, "", format!("aggregating the scores: {e}"))
}

const CONDITION_KEYS: [&str; 5] = ["condition", "trial", "controller", "terrain", "speed_kmh"];
const VALUE_KEYS: [&str; 3] = ["pi", "row", "column"];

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

fn keys(extra: &[&str]) -> Vec<Expr> {
    CONDITION_KEYS
        .iter()
        .chain(extra)
        .chain(VALUE_KEYS.iter())
        .map(|k| col(*k))
        .collect()
}

fn sorted(lf: LazyFrame, extra: &[&str]) -> LazyFrame {
    let by: Vec<PlSmallStr> = CONDITION_KEYS
        .iter()
        .chain(extra)
        .chain(VALUE_KEYS.iter())
        .map(|k| PlSmallStr::from(*k))
        .collect();
    lf.sort(by, SortMultipleOptions::default().with_nulls_last(true))
}

/// Per condition and subject: the mean over the subject's runs.
pub fn by_subject(tidy: &DataFrame) -> PolarsResult<DataFrame> {
    let lf = tidy.clone().lazy().group_by(keys(&["subject"])).agg([
        col("value").mean().alias("mean"),
        col("value").count().cast(DataType::UInt32).alias("runs"),
    ]);
    sorted(lf, &["subject"]).collect()
}

/// Per condition across subjects, from [`by_subject`].
pub fn by_condition(by_subject: &DataFrame) -> PolarsResult<DataFrame> {
    let lf = by_subject.clone().lazy().group_by(keys(&[])).agg([
        col("mean").mean().alias("mean"),
        col("mean").std(1).alias("sd"),
        col("mean").count().cast(DataType::UInt32).alias("subjects"),
    ]);
    sorted(lf, &[]).collect()
}

/// A frame as `;`-separated text: strings as they are, numbers as
/// EUROBENCH files write them, nulls empty.
pub fn to_csv(df: &DataFrame) -> PolarsResult<String> {
    let cols = df.columns();
    let mut out = cols
        .iter()
        .map(|c| c.name().as_str())
        .collect::<Vec<_>>()
        .join(";");
    out.push('\n');
    for i in 0..df.height() {
        for (j, c) in cols.iter().enumerate() {
            if j > 0 {
                out.push(';');
            }
            match c.get(i)? {
                AnyValue::Null => {}
                AnyValue::String(s) => out.push_str(s),
                AnyValue::StringOwned(s) => out.push_str(&s),
                AnyValue::Float64(x) => out.push_str(&fmt_f64(x)),
                v => out.push_str(&v.to_string()),
            }
        }
        out.push('\n');
    }
    Ok(out)
}

fn parquet(df: &mut DataFrame) -> PolarsResult<Vec<u8>> {
    let mut buf = Vec::new();
    ParquetWriter::new(&mut buf).finish(df)?;
    Ok(buf)
}

/// Aggregates `scores` and writes the tables of the module docs into
/// `dir`; returns the per-condition groups.
pub fn write_aggregates(
    scores: &[Score],
    conds: &BTreeMap<String, ConditionInfo>,
    dir: &Path,
) -> Result<Vec<Aggregate>> {
    let table = dir.join("scores.parquet");
    let mut tidy = tidy_frame(scores, conds).map_err(|e| polars_err(&table, e))?;
    write_atomic(
        &table,
        &parquet(&mut tidy).map_err(|e| polars_err(&table, e))?,
    )?;
    let mut subj = by_subject(&tidy).map_err(|e| polars_err(&dir.join("by_subject.csv"), e))?;
    let mut cond = by_condition(&subj).map_err(|e| polars_err(&dir.join("by_condition.csv"), e))?;
    for (name, df) in [("by_subject", &mut subj), ("by_condition", &mut cond)] {
        let csv = dir.join(format!("{name}.csv"));
        write_atomic(
            &csv,
            to_csv(df).map_err(|e| polars_err(&csv, e))?.as_bytes(),
        )?;
        let pq = dir.join(format!("{name}.parquet"));
        write_atomic(&pq, &parquet(df).map_err(|e| polars_err(&pq, e))?)?;
    }
    read_groups(&cond).map_err(|e| polars_err(&dir.join("by_condition.csv"), e))
}

fn read_groups(df: &DataFrame) -> PolarsResult<Vec<Aggregate>> {
    let text = |name: &str, i: usize| -> PolarsResult<String> {
        Ok(match df.column(name)?.get(i)? {
            AnyValue::String(s) => s.to_owned(),
            AnyValue::StringOwned(s) => s.to_string(),
            _ => String::new(),
        })
    };
    let number = |name: &str, i: usize| -> PolarsResult<Option<f64>> {
        Ok(df.column(name)?.get(i)?.extract::<f64>())
    };
    (0..df.height())
        .map(|i| {
            Ok(Aggregate {
                condition: text("condition", i)?,
                info: ConditionInfo {
                    trial: text("trial", i)?,
                    controller: text("controller", i)?,
                    terrain: text("terrain", i)?,
                    speed_kmh: number("speed_kmh", i)?,
                },
                pi: text("pi", i)?,
                row: text("row", i)?,
                column: text("column", i)?,
                mean: number("mean", i)?.unwrap_or(f64::NAN),
                sd: number("sd", i)?.filter(|x| x.is_finite()),
                subjects: number("subjects", i)?.unwrap_or(0.0) as u32,
            })
        })
        .collect()
}
