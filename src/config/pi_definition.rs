//! PI definitions (`pi_definitions/*.yaml`) and the trial indicators built
//! from them.
//!
//! A definition is data: id, version, description, formula, inputs,
//! parameters with defaults, output type, unit and aggregations. The engine
//! builds each trial PI from its definition's parameters, overridden by the
//! protocol's; a parameter the code needs and the definition lacks, or an
//! override the definition does not declare, is an error naming the file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::defaults;
use crate::digest::Digest;
use crate::error::{Error, Result};
use crate::format::trial::FileKind;
use crate::format::yaml::{parse_typed, read_typed};
use crate::names;
use crate::stats::Stat;

/// One input of a PI: a standardized file type and what of it is read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Input {
    /// File type (`phase`, `jointTorques`, `wrench_l_thigh`, `gaitEvents`, ...).
    #[serde(rename = "type")]
    pub kind: String,
    /// Columns read.
    #[serde(default)]
    pub columns: Vec<String>,
    /// Keys read (YAML inputs).
    #[serde(default)]
    pub keys: Vec<String>,
}

/// A parameter value: a number or a word.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Param {
    /// A number.
    Number(f64),
    /// A word (e.g. `pairing: upstream`).
    Text(String),
}

/// How the PI is aggregated, and what the aggregate tables and the
/// leaderboards compute.
///
/// ```yaml
/// aggregations:
///   run: over the run's samples   # what the indicator computes within a run (for readers)
///   runs: [mean, sd]              # over a subject's runs of a condition
///   subjects: [mean, sd]          # over the subjects' values
/// ```
///
/// The first statistic of `runs` is the subject's value, which `subjects`
/// takes up; the first of `subjects` is what a leaderboard ranks. Both must
/// be levels (mean, median, min, max, sum), not sd or count. Statistics:
/// [`Stat`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Aggregations {
    /// Within a run: what the indicator computes over the run's samples,
    /// steps or transitions (its own state machine), described.
    pub run: String,
    /// Over a subject's runs of a condition.
    pub runs: Vec<Stat>,
    /// Over subjects, of each subject's value.
    pub subjects: Vec<Stat>,
}

impl Aggregations {
    fn check(&self, path: &Path) -> Result<()> {
        for (key, stats) in [("runs", &self.runs), ("subjects", &self.subjects)] {
            let field = format!("aggregations.{key}");
            let Some(first) = stats.first() else {
                return Err(Error::in_field(
                    path,
                    field,
                    "name at least one statistic (mean, sd, median, min, max, sum, count)",
                ));
            };
            if !first.is_level() {
                return Err(Error::in_field(
                    path,
                    field,
                    format!(
                        "the first statistic is the value taken up and ranked: mean, median, \
                         min, max or sum, not {}",
                        first.name()
                    ),
                ));
            }
            if let Some(d) = stats
                .iter()
                .enumerate()
                .find(|(i, s)| stats[..*i].contains(s))
            {
                return Err(Error::in_field(
                    path,
                    field,
                    format!("{} is named twice", d.1.name()),
                ));
            }
        }
        Ok(())
    }
}

/// A PI definition file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Definition {
    /// The EUROBENCH PI name, also the file stem.
    pub id: String,
    /// Version.
    pub version: String,
    /// What it measures.
    pub description: String,
    /// The formula in words and symbols.
    pub formula: String,
    /// Inputs.
    pub inputs: Vec<Input>,
    /// Parameters and their defaults.
    #[serde(default)]
    pub parameters: BTreeMap<String, Param>,
    /// EUROBENCH output type.
    pub output_type: String,
    /// Labels of a vector output.
    #[serde(default)]
    pub labels: Vec<String>,
    /// Row labels of a matrix output.
    #[serde(default)]
    pub row_labels: Vec<String>,
    /// Column labels of a matrix output.
    #[serde(default)]
    pub col_labels: Vec<String>,
    /// Unit.
    pub unit: String,
    /// Aggregations.
    pub aggregations: Aggregations,
    /// Which way is better, for leaderboards: `higher` or `lower` for every
    /// value, or per label (a vector's labels, a matrix's column labels),
    /// e.g. `{default: lower, transition_ldlj: higher}`. Absent: the values
    /// are listed, not ranked.
    #[serde(default)]
    pub better: Option<Better>,
    /// The value a results site plots per controller and condition: a
    /// vector's label or a matrix's column label (averaged over the
    /// matrix's rows). Absent: the PI is tabled, not plotted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub headline: Option<String>,
    /// How far a value may move between two builds of this PI (another
    /// compiler, another libm) and still be the same result: what a test
    /// plan's comparison allows. Absent: [`Tolerance::DEFAULT`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<Tolerance>,
    /// Where it was read from (not in the file).
    #[serde(skip)]
    pub path: PathBuf,
}

/// Two values `a` (produced) and `b` (expected) are the same result when
/// `|a − b| ≤ absolute + relative · |b|`, or both are NaN, or both the
/// same infinity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerance {
    /// Allowed difference near zero, in the PI's unit.
    #[serde(default)]
    pub absolute: f64,
    /// Allowed difference as a share of the expected value.
    #[serde(default)]
    pub relative: f64,
}

impl Tolerance {
    /// The default: a relative 1e-9 (a few thousand ulps, what reordered
    /// sums and another libm's last bit leave) and an absolute 1e-12 for
    /// values that should be zero. Exobench writes each number with the
    /// digits that read back exactly, so the file adds nothing to this.
    pub const DEFAULT: Tolerance = Tolerance {
        absolute: 1e-12,
        relative: 1e-9,
    };

    /// Whether `got` is `want` within this tolerance.
    pub fn allows(&self, got: f64, want: f64) -> bool {
        if got.is_nan() || want.is_nan() {
            return got.is_nan() && want.is_nan();
        }
        if got.is_infinite() || want.is_infinite() {
            return got == want;
        }
        (got - want).abs() <= self.absolute + self.relative * want.abs()
    }
}

/// Which way a PI's values are better.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Better {
    /// One direction for every value.
    All(Direction),
    /// By label (`default` for the rest).
    ByLabel(BTreeMap<String, Direction>),
}

/// A ranking direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Larger is better.
    Higher,
    /// Smaller is better.
    Lower,
}

impl Definition {
    /// Whether the value at (`row`, `column`) of the scores table is one
    /// its [`Definition::headline`] averages.
    pub fn is_headline(&self, row: &str, column: &str) -> bool {
        self.headline.as_deref().is_some_and(|h| {
            if column.is_empty() {
                row == h
            } else {
                column == h
            }
        })
    }

    /// The unit of the output labelled `label` (a vector's label or a
    /// matrix's column label): the definition's `unit`, or, where it lists
    /// one per label (`N.m/s, N.m`), that label's.
    pub fn unit_of(&self, label: &str) -> &str {
        if !self.unit.contains(',') {
            return self.unit.trim();
        }
        let labels = if self.col_labels.is_empty() {
            &self.labels
        } else {
            &self.col_labels
        };
        labels
            .iter()
            .position(|l| l == label)
            .and_then(|i| self.unit.split(',').nth(i))
            .map_or("", str::trim)
    }

    /// The direction of the value at (`row`, `column`) of the scores table
    /// (a vector's label is its row, a matrix's column label its column).
    pub fn direction(&self, row: &str, column: &str) -> Option<Direction> {
        match self.better.as_ref()? {
            Better::All(d) => Some(*d),
            Better::ByLabel(m) => m
                .get(column)
                .or_else(|| m.get(row))
                .or_else(|| m.get("default"))
                .copied(),
        }
    }
}

const OUTPUT_TYPES: [&str; 6] = [
    "scalar",
    "vector",
    "matrix",
    "vector_of_vector",
    "vector_of_matrix",
    "string",
];

/// The built-in definitions (the shipped `pi_definitions/`), by id; each
/// one's path is `builtin:pi_definitions/<id>.yaml`.
pub fn embedded_definitions() -> Result<BTreeMap<String, Definition>> {
    let mut out = BTreeMap::new();
    for (name, text) in defaults::builtin_folder(defaults::DEFINITIONS) {
        let path = PathBuf::from(format!(
            "{}{}/{name}",
            defaults::BUILTIN,
            defaults::DEFINITIONS
        ));
        let d = Definition::checked(parse_typed(text, &path)?, &path)?;
        out.insert(d.id.clone(), d);
    }
    Ok(out)
}

/// The definitions of `dir`; without one, the working folder's
/// `pi_definitions/` when it has one, else the built-in copies. A `dir` of
/// `builtin:pi_definitions` is the built-in copies.
pub fn definitions_from(dir: Option<&Path>) -> Result<BTreeMap<String, Definition>> {
    let builtin = format!("{}{}", defaults::BUILTIN, defaults::DEFINITIONS);
    match dir {
        Some(d) if d.as_os_str() == builtin.as_str() => embedded_definitions(),
        Some(d) => load_definitions(d),
        None if Path::new(defaults::DEFINITIONS).is_dir() => {
            load_definitions(Path::new(defaults::DEFINITIONS))
        }
        None => embedded_definitions(),
    }
}

/// The content digest of a set of definitions (what they say, never where
/// they were read from): part of every score id and result key.
pub fn definitions_digest(defs: &BTreeMap<String, Definition>) -> String {
    Digest::new().value(defs).hex()
}

impl Definition {
    /// Reads and checks one definition.
    pub fn load(path: &Path) -> Result<Definition> {
        Definition::checked(read_typed(path)?, path)
    }

    fn checked(mut d: Definition, path: &Path) -> Result<Definition> {
        d.path = path.to_owned();
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        // The id names output files and entry points (`run_<id>`).
        names::grammar::kind(&d.id).map_err(|why| Error::in_field(path, "id", why))?;
        if d.id != stem {
            return Err(Error::in_field(
                path,
                "id",
                format!("`{}` differs from the file name `{stem}`", d.id),
            ));
        }
        d.aggregations.check(path)?;
        if !OUTPUT_TYPES.contains(&d.output_type.as_str()) {
            return Err(Error::in_field(
                path,
                "output_type",
                format!("`{}`: one of {}", d.output_type, OUTPUT_TYPES.join(", ")),
            ));
        }
        if d.inputs.is_empty() {
            return Err(Error::in_field(path, "inputs", "no inputs"));
        }
        if let Some(Better::ByLabel(m)) = &d.better {
            let known = |k: &str| {
                k == "default"
                    || d.labels
                        .iter()
                        .chain(&d.row_labels)
                        .chain(&d.col_labels)
                        .any(|l| l == k)
            };
            if let Some(k) = m.keys().find(|k| !known(k)) {
                return Err(Error::in_field(
                    path,
                    format!("better.{k}"),
                    "not a label of this PI (nor `default`)",
                ));
            }
        }
        if let Some(h) = &d.headline {
            let labels = if d.col_labels.is_empty() {
                &d.labels
            } else {
                &d.col_labels
            };
            if !labels.contains(h) {
                return Err(Error::in_field(
                    path,
                    "headline",
                    format!("`{h}` is not a label (a vector's, or a matrix's column) of this PI"),
                ));
            }
        }
        if let Some(t) = &d.tolerance {
            for (key, v) in [("absolute", t.absolute), ("relative", t.relative)] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(Error::in_field(
                        path,
                        format!("tolerance.{key}"),
                        format!("{v} is not a finite number ≥ 0"),
                    ));
                }
            }
        }
        for (i, input) in d.inputs.iter().enumerate() {
            let known =
                input.kind == names::TYPE_GAIT_EVENTS || FileKind::from_type(&input.kind).is_some();
            if !known {
                return Err(Error::in_field(
                    path,
                    format!("inputs[{i}].type"),
                    format!("`{}` is not a standardized file type", input.kind),
                ));
            }
        }
        Ok(d)
    }

    /// The tolerance a comparison of this PI's values allows.
    pub fn tolerance(&self) -> Tolerance {
        self.tolerance.unwrap_or(Tolerance::DEFAULT)
    }

    /// A number parameter, from `overrides` if there, else the definition.
    pub fn number(&self, key: &str, overrides: &BTreeMap<String, Param>) -> Result<f64> {
        match overrides.get(key).or_else(|| self.parameters.get(key)) {
            Some(Param::Number(v)) => Ok(*v),
            Some(Param::Text(t)) => Err(Error::in_field(
                &self.path,
                format!("parameters.{key}"),
                format!("`{t}` is not a number"),
            )),
            None => Err(Error::in_field(
                &self.path,
                format!("parameters.{key}"),
                "missing: the PI needs it",
            )),
        }
    }
}

/// Every definition in `dir`, by id.
pub fn load_definitions(dir: &Path) -> Result<BTreeMap<String, Definition>> {
    let mut out = BTreeMap::new();
    let entries = crate::format::folder::list(dir, crate::format::folder::Rule::GIVEN)?;
    for e in entries
        .iter()
        .filter(|e| e.is_file_with("yaml") || e.is_file_with("yml"))
    {
        let d = Definition::load(&e.path)?;
        out.insert(d.id.clone(), d);
    }
    Ok(out)
}
