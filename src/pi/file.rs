//! EUROBENCH PI files: one YAML file per indicator.
//!
//! The writer follows the EUROBENCH PI output spec: `type` quoted
//! (`'scalar'`, `'vector'`, `'matrix'`, `'vector_of_vector'`,
//! `'vector_of_matrix'`, `'string'`), labels and values as flow lists,
//! matrices as lists of rows, `vector_of_*` values as a block list of
//! entries each with its own labels and values, numbers in the fixed format
//! and `NaN` for undefined values.
//!
//! The reader also accepts what upstream repositories wrote: unquoted types,
//! `value: [x]` under `scalar`, `NaN`/`nan`/`.nan`, numbers inside strings
//! (`[0.90 1.68]`), Octave matrices (`[1 2; 3 4]`), rows written as strings,
//! `raw_label` for `row_label`, a `vector` whose values are rows (read as a
//! matrix), extra keys such as `measure_unit` (kept), and a file with no
//! `type` that maps names to lists (read as a `vector_of_vector`).

use std::path::Path;

use crate::config::pi_definition::Tolerance;
use crate::error::{Error, Place, Result};
use crate::format::atomic::write_atomic;
use crate::format::info::quote;
use crate::format::number::fmt_f64;
use crate::format::yaml::Yaml;
use crate::names::pi_file as K;

/// A labelled vector.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Vector {
    /// Optional labels, one per value.
    pub label: Vec<String>,
    /// The values.
    pub value: Vec<f64>,
}

/// A labelled matrix, row-major.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Matrix {
    /// Optional row labels.
    pub row_label: Vec<String>,
    /// Optional column labels.
    pub col_label: Vec<String>,
    /// Rows of values.
    pub value: Vec<Vec<f64>>,
}

/// The value of a PI, by EUROBENCH type.
#[derive(Debug, Clone, PartialEq)]
pub enum PiValue {
    /// One number.
    Scalar(f64),
    /// A vector.
    Vector(Vector),
    /// A matrix.
    Matrix(Matrix),
    /// Labelled vectors.
    VectorOfVector {
        /// One label per entry.
        label: Vec<String>,
        /// The entries.
        value: Vec<Vector>,
    },
    /// Labelled matrices.
    VectorOfMatrix {
        /// One label per entry.
        label: Vec<String>,
        /// The entries.
        value: Vec<Matrix>,
    },
    /// A text.
    String(String),
}

impl PiValue {
    /// How this value (produced) differs from `expected` beyond `tol`: the
    /// first difference, named by place (type, labels, count, or the value
    /// at a label), or `None` when they are the same result. Labels and
    /// texts must match exactly; numbers within the tolerance.
    pub fn mismatch(&self, expected: &PiValue, tol: &Tolerance) -> Option<String> {
        if self.type_name() != expected.type_name() {
            return Some(format!(
                "type {} where {} was expected",
                self.type_name(),
                expected.type_name()
            ));
        }
        let (got, want) = (self.places(), expected.places());
        for (g, w) in got.iter().zip(&want) {
            if g.0 != w.0 {
                return Some(format!("`{}` where `{}` was expected", g.0, w.0));
            }
            let same = match (&g.1, &w.1) {
                (Ok(a), Ok(b)) => tol.allows(*a, *b),
                (a, b) => a == b,
            };
            if !same {
                let show = |v: &std::result::Result<f64, String>| match v {
                    Ok(x) => fmt_f64(*x),
                    Err(t) => format!("{t:?}"),
                };
                return Some(format!(
                    "{}: {} where {} was expected (tolerance: absolute {}, relative {})",
                    g.0,
                    show(&g.1),
                    show(&w.1),
                    tol.absolute,
                    tol.relative
                ));
            }
        }
        (got.len() != want.len())
            .then(|| format!("{} values where {} were expected", got.len(), want.len()))
    }

    /// Every value with the labels that place it (`row/column`, `entry/label`,
    /// or an index where there is no label): numbers, or a string's text.
    fn places(&self) -> Vec<(String, std::result::Result<f64, String>)> {
        fn name(labels: &[String], i: usize) -> String {
            labels.get(i).cloned().unwrap_or_else(|| format!("[{i}]"))
        }
        fn vector(
            pre: &str,
            v: &Vector,
            out: &mut Vec<(String, std::result::Result<f64, String>)>,
        ) {
            for (i, x) in v.value.iter().enumerate() {
                out.push((format!("{pre}{}", name(&v.label, i)), Ok(*x)));
            }
        }
        fn matrix(
            pre: &str,
            m: &Matrix,
            out: &mut Vec<(String, std::result::Result<f64, String>)>,
        ) {
            for (r, row) in m.value.iter().enumerate() {
                for (c, x) in row.iter().enumerate() {
                    let place = format!("{pre}{}/{}", name(&m.row_label, r), name(&m.col_label, c));
                    out.push((place, Ok(*x)));
                }
            }
        }
        let mut out = Vec::new();
        match self {
            PiValue::Scalar(x) => out.push(("value".to_owned(), Ok(*x))),
            PiValue::Vector(v) => vector("", v, &mut out),
            PiValue::Matrix(m) => matrix("", m, &mut out),
            PiValue::VectorOfVector { label, value } => {
                for (i, v) in value.iter().enumerate() {
                    vector(&format!("{}/", name(label, i)), v, &mut out);
                }
            }
            PiValue::VectorOfMatrix { label, value } => {
                for (i, m) in value.iter().enumerate() {
                    matrix(&format!("{}/", name(label, i)), m, &mut out);
                }
            }
            PiValue::String(t) => out.push(("value".to_owned(), Err(t.clone()))),
        }
        out
    }

    /// The EUROBENCH type name.
    pub fn type_name(&self) -> &'static str {
        match self {
            PiValue::Scalar(_) => "scalar",
            PiValue::Vector(_) => "vector",
            PiValue::Matrix(_) => "matrix",
            PiValue::VectorOfVector { .. } => "vector_of_vector",
            PiValue::VectorOfMatrix { .. } => "vector_of_matrix",
            PiValue::String(_) => "string",
        }
    }
}

/// A PI file: the value plus any extra keys (e.g. `measure_unit`).
#[derive(Debug, Clone, PartialEq)]
pub struct PiFile {
    /// The value.
    pub value: PiValue,
    /// Other keys, as text, in file order.
    pub extra: Vec<(String, String)>,
}

impl PiFile {
    /// A PI file with no extra keys.
    pub fn new(value: PiValue) -> Self {
        PiFile {
            value,
            extra: Vec::new(),
        }
    }

    /// Reads a PI file.
    pub fn read(path: &Path) -> Result<Self> {
        Self::from_yaml(&Yaml::read(path)?, path)
    }

    /// Interprets a parsed YAML document as a PI file.
    pub fn from_yaml(doc: &Yaml, path: &Path) -> Result<Self> {
        let Some(map) = doc.as_map() else {
            return Err(Error::in_field(
                path,
                "",
                "expected a mapping with `type` and `value`",
            ));
        };
        let known = [
            K::TYPE,
            K::VALUE,
            K::LABEL,
            K::ROW_LABEL,
            K::RAW_LABEL,
            K::COL_LABEL,
        ];
        let extra = map
            .iter()
            .filter(|(k, _)| !known.contains(&k.as_str()))
            .map(|(k, v)| (k.clone(), v.as_text().unwrap_or_else(|| format!("{v:?}"))))
            .collect();
        let Some(ty) = doc.get(K::TYPE) else {
            return untyped(map, path).map(|value| PiFile {
                value,
                extra: Vec::new(),
            });
        };
        let ty = ty
            .as_text()
            .ok_or_else(|| Error::in_field(path, K::TYPE, "expected a type name"))?;
        let value = doc
            .get(K::VALUE)
            .ok_or_else(|| Error::in_field(path, K::VALUE, "missing"))?;
        let value = match ty.trim().to_ascii_lowercase().as_str() {
            "scalar" => PiValue::Scalar(value.as_f64().ok_or_else(|| {
                Error::in_field(path, K::VALUE, "a scalar PI needs one number")
            })?),
            "vector" => {
                // Some writers put rows under `vector`; keep the numbers as a matrix.
                if matches!(value, Yaml::Seq(v) if v.iter().any(|x| matches!(x, Yaml::Seq(_)))) {
                    PiValue::Matrix(matrix(doc, path, K::VALUE)?)
                } else {
                    PiValue::Vector(vector(doc, path, K::VALUE)?)
                }
            }
            "matrix" => PiValue::Matrix(matrix(doc, path, K::VALUE)?),
            "vector_of_vector" => {
                let (label, items) = entries(doc, path)?;
                let value = items
                    .iter()
                    .enumerate()
                    .map(|(i, e)| entry_vector(e, path, i))
                    .collect::<Result<_>>()?;
                PiValue::VectorOfVector { label, value }
            }
            "vector_of_matrix" => {
                let (label, items) = entries(doc, path)?;
                let value = items
                    .iter()
                    .map(|e| matrix(e, path, K::VALUE))
                    .collect::<Result<_>>()?;
                PiValue::VectorOfMatrix { label, value }
            }
            "string" => PiValue::String(
                value
                    .as_text()
                    .ok_or_else(|| Error::in_field(path, K::VALUE, "a string PI needs one text"))?,
            ),
            other => {
                return Err(Error::in_field(
                    path,
                    K::TYPE,
                    format!("unknown PI type `{other}` (scalar, vector, matrix, vector_of_vector, vector_of_matrix, string)"),
                ))
            }
        };
        Ok(PiFile { value, extra })
    }

    /// The YAML text the writer produces.
    pub fn to_yaml(&self) -> String {
        let mut s = format!("type: '{}'\n", self.value.type_name());
        for (k, v) in &self.extra {
            s.push_str(&format!("{}: {}\n", quote(k), quote(v)));
        }
        match &self.value {
            PiValue::Scalar(x) => s.push_str(&format!("value: {}\n", fmt_f64(*x))),
            PiValue::String(t) => s.push_str(&format!("value: {}\n", quote(t))),
            PiValue::Vector(v) => write_vector(&mut s, v, ""),
            PiValue::Matrix(m) => write_matrix(&mut s, m, ""),
            PiValue::VectorOfVector { label, value } => {
                write_entries(&mut s, label, value, write_vector)
            }
            PiValue::VectorOfMatrix { label, value } => {
                write_entries(&mut s, label, value, write_matrix)
            }
        }
        s
    }

    /// Writes the PI file atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.to_yaml().as_bytes())
    }
}

fn flow_numbers(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| fmt_f64(*x)).collect();
    format!("[{}]", parts.join(", "))
}

fn labels(s: &mut String, indent: &str, key: &str, l: &[String]) {
    if l.is_empty() {
        return;
    }
    let parts: Vec<String> = l.iter().map(|x| quote(x)).collect();
    s.push_str(&format!("{indent}{key}: [{}]\n", parts.join(", ")));
}

/// A `vector_of_*` value: the labels, then a block list of entries.
fn write_entries<T>(
    s: &mut String,
    label: &[String],
    items: &[T],
    write: fn(&mut String, &T, &str),
) {
    labels(s, "", K::LABEL, label);
    s.push_str("value:\n");
    for it in items {
        let mut inner = String::new();
        write(&mut inner, it, "    ");
        s.push_str("  - ");
        s.push_str(inner.trim_start());
    }
}

fn write_vector(s: &mut String, v: &Vector, indent: &str) {
    labels(s, indent, K::LABEL, &v.label);
    s.push_str(&format!("{indent}value: {}\n", flow_numbers(&v.value)));
}

fn write_matrix(s: &mut String, m: &Matrix, indent: &str) {
    labels(s, indent, K::ROW_LABEL, &m.row_label);
    labels(s, indent, K::COL_LABEL, &m.col_label);
    let rows: Vec<String> = m.value.iter().map(|r| flow_numbers(r)).collect();
    s.push_str(&format!("{indent}value: [{}]\n", rows.join(", ")));
}

fn label_list(doc: &Yaml, path: &Path, key: &str) -> Result<Vec<String>> {
    match doc.get(key) {
        None => Ok(Vec::new()),
        Some(v) => v
            .as_text_list()
            .ok_or_else(|| Error::in_field(path, key, "expected a list of labels")),
    }
}

fn numbers(v: &Yaml, path: &Path, key: &str) -> Result<Vec<f64>> {
    v.as_f64_list()
        .map_err(|(i, m)| Error::content(path, Place::Record(i), key, m))
}

fn vector(doc: &Yaml, path: &Path, key: &str) -> Result<Vector> {
    let value = numbers(doc.get(key).unwrap_or(&Yaml::Null), path, key)?;
    let label = label_list(doc, path, K::LABEL)?;
    check_labels(path, K::LABEL, &label, value.len())?;
    Ok(Vector { label, value })
}

fn check_labels(path: &Path, key: &str, label: &[String], n: usize) -> Result<()> {
    if !label.is_empty() && label.len() != n {
        return Err(Error::in_field(
            path,
            key,
            format!("{} labels for {} values", label.len(), n),
        ));
    }
    Ok(())
}

fn matrix(doc: &Yaml, path: &Path, key: &str) -> Result<Matrix> {
    let v = doc.get(key).unwrap_or(&Yaml::Null);
    let rows: Vec<Vec<f64>> = match v {
        // Octave style: one string `a b; c d`, possibly inside a flow list.
        Yaml::String(t) => octave_rows(t, path, key)?,
        Yaml::Seq(items) if octave_in_list(items).is_some() => {
            octave_rows(octave_in_list(items).unwrap_or_default(), path, key)?
        }
        Yaml::Seq(items) => items
            .iter()
            .enumerate()
            .map(|(i, r)| {
                r.as_f64_list().map_err(|(_, m)| {
                    Error::content(path, Place::Record(i), key, format!("row {i}: {m}"))
                })
            })
            .collect::<Result<_>>()?,
        Yaml::Null => Vec::new(),
        _ => return Err(Error::in_field(path, key, "expected a list of rows")),
    };
    if let Some(i) = rows.iter().position(|r| r.len() != rows[0].len()) {
        return Err(Error::content(
            path,
            Place::Record(i),
            key,
            format!(
                "row {i} has {} values, row 0 has {}",
                rows[i].len(),
                rows[0].len()
            ),
        ));
    }
    let mut row_label = label_list(doc, path, K::ROW_LABEL)?;
    if row_label.is_empty() {
        row_label = label_list(doc, path, K::RAW_LABEL)?;
    }
    let col_label = label_list(doc, path, K::COL_LABEL)?;
    check_labels(path, K::ROW_LABEL, &row_label, rows.len())?;
    check_labels(
        path,
        K::COL_LABEL,
        &col_label,
        rows.first().map_or(0, Vec::len),
    )?;
    Ok(Matrix {
        row_label,
        col_label,
        value: rows,
    })
}

/// The Octave matrix string of a one-element flow list, `[1 2; 3 4]`.
fn octave_in_list(items: &[Yaml]) -> Option<&str> {
    match items {
        [Yaml::String(t)] if t.contains(';') => Some(t),
        _ => None,
    }
}

fn octave_rows(t: &str, path: &Path, key: &str) -> Result<Vec<Vec<f64>>> {
    t.trim()
        .trim_start_matches('[')
        .trim_end_matches(']')
        .split(';')
        .filter(|r| !r.trim().is_empty())
        .enumerate()
        .map(|(i, r)| {
            Yaml::String(r.to_owned()).as_f64_list().map_err(|(_, m)| {
                Error::content(path, Place::Record(i), key, format!("row {i}: {m}"))
            })
        })
        .collect()
}

fn entries(doc: &Yaml, path: &Path) -> Result<(Vec<String>, Vec<Yaml>)> {
    let label = label_list(doc, path, K::LABEL)?;
    let items = match doc.get(K::VALUE) {
        Some(Yaml::Seq(v)) => v.clone(),
        Some(Yaml::Null) | None => Vec::new(),
        Some(_) => {
            return Err(Error::in_field(
                path,
                K::VALUE,
                "expected a list of entries",
            ))
        }
    };
    check_labels(path, K::LABEL, &label, items.len())?;
    Ok((label, items))
}

fn entry_vector(e: &Yaml, path: &Path, i: usize) -> Result<Vector> {
    match e {
        Yaml::Map(_) => vector(e, path, K::VALUE),
        other => numbers(other, path, K::VALUE)
            .map(|value| Vector {
                label: Vec::new(),
                value,
            })
            .map_err(|err| match err {
                Error::Content {
                    path,
                    field,
                    message,
                    ..
                } => Error::Content {
                    path,
                    place: Place::Record(i),
                    field,
                    message,
                },
                e => e,
            }),
    }
}

fn untyped(map: &[(String, Yaml)], path: &Path) -> Result<PiValue> {
    let mut label = Vec::new();
    let mut value = Vec::new();
    for (k, v) in map {
        label.push(k.clone());
        value.push(Vector {
            label: Vec::new(),
            value: numbers(v, path, k)?,
        });
    }
    if label.is_empty() {
        return Err(Error::in_field(
            path,
            K::TYPE,
            "missing, and the file holds no lists of numbers",
        ));
    }
    Ok(PiValue::VectorOfVector { label, value })
}
