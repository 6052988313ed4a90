//! What crosses back to Python: columns of numbers as little-endian
//! `f64` bytes (read by `numpy.frombuffer`), text columns coded, and PI
//! values as the PI files hold them.

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

/// A text column of many rows and few values: the values, and each row's
/// index into them as little-endian `u32` bytes (so a table of 80 000
/// rows crosses as a few hundred strings, not half a million).
pub(crate) type Coded<'py> = (Vec<String>, Bound<'py, PyBytes>);

/// `texts` coded as [`Coded`].
pub(crate) fn coded<'py, 'a>(py: Python<'py>, texts: impl Iterator<Item = &'a str>) -> Coded<'py> {
    let mut values: Vec<String> = Vec::new();
    let mut index: std::collections::HashMap<&'a str, u32> = std::collections::HashMap::new();
    let mut codes = Vec::new();
    for t in texts {
        let at = *index.entry(t).or_insert_with(|| {
            values.push(t.to_owned());
            values.len() as u32 - 1
        });
        codes.extend_from_slice(&at.to_le_bytes());
    }
    (values, PyBytes::new(py, &codes))
}

/// The scores table as columns: run, subject, condition, pi, row and
/// column [`Coded`], and the values as `f64` bytes.
pub(crate) type ScoreColumns<'py> = ([Coded<'py>; 6], Bound<'py, PyBytes>);
/// A PI value's row label, column label and value.
pub(crate) type PiRow = (String, String, f64);

pub(crate) fn f64_bytes<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyBytes> {
    let mut b = Vec::with_capacity(v.len() * 8);
    for x in v {
        b.extend_from_slice(&x.to_le_bytes());
    }
    PyBytes::new(py, &b)
}

/// A run's PI value: run prefix, PI, the value as [`value_dict`] gives it.
pub(crate) type RunValue<'py> = (String, String, Bound<'py, PyDict>);

/// A PI value as its PI file holds it: `type`, the labels the file has
/// (`label`, `row_label`, `col_label`) and `value` (a float, a list, a
/// list of rows; a `vector_of_*`'s entries as such dicts, without `type`).
pub(crate) fn value_dict<'py>(
    py: Python<'py>,
    v: &exobench::pi::PiValue,
) -> PyResult<Bound<'py, PyDict>> {
    use exobench::names::pi_file as k;
    use exobench::pi::PiValue;
    let d = PyDict::new(py);
    d.set_item(k::TYPE, v.type_name())?;
    let labels = |d: &Bound<'py, PyDict>, key: &str, l: &[String]| -> PyResult<()> {
        if !l.is_empty() {
            d.set_item(key, l)?;
        }
        Ok(())
    };
    let vector = |d: &Bound<'py, PyDict>, x: &exobench::pi::file::Vector| -> PyResult<()> {
        labels(d, k::LABEL, &x.label)?;
        d.set_item(k::VALUE, &x.value)
    };
    let matrix = |d: &Bound<'py, PyDict>, m: &exobench::pi::file::Matrix| -> PyResult<()> {
        labels(d, k::ROW_LABEL, &m.row_label)?;
        labels(d, k::COL_LABEL, &m.col_label)?;
        d.set_item(k::VALUE, &m.value)
    };
    match v {
        PiValue::Scalar(x) => d.set_item(k::VALUE, x)?,
        PiValue::String(t) => d.set_item(k::VALUE, t)?,
        PiValue::Vector(x) => vector(&d, x)?,
        PiValue::Matrix(m) => matrix(&d, m)?,
        PiValue::VectorOfVector { label, value } => {
            labels(&d, k::LABEL, label)?;
            d.set_item(k::VALUE, entries(py, value, &vector)?)?;
        }
        PiValue::VectorOfMatrix { label, value } => {
            labels(&d, k::LABEL, label)?;
            d.set_item(k::VALUE, entries(py, value, &matrix)?)?;
        }
    }
    Ok(d)
}

/// A `vector_of_*`'s entries: a dict of each, filled by `one`.
fn entries<'py, T>(
    py: Python<'py>,
    items: &[T],
    one: &dyn Fn(&Bound<'py, PyDict>, &T) -> PyResult<()>,
) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for x in items {
        let e = PyDict::new(py);
        one(&e, x)?;
        list.append(e)?;
    }
    Ok(list)
}
