//! Validation of time-indexed tables, with errors that name file, line and column.

use crate::error::{Error, Place, Result};
use crate::format::number::fmt_f64;
use crate::format::table::CsvFile;
use crate::format::yaml::parse_number;
use crate::names;

/// What the time column says about the sampling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sampling {
    /// Number of samples.
    pub samples: usize,
    /// Sampling rate in Hz: (samples − 1) / duration, robust to rounded timestamps.
    pub rate_hz: f64,
    /// Time of the last sample minus time of the first, s.
    pub duration_s: f64,
    /// First sample time, s.
    pub start_s: f64,
    /// Largest distance of a sample from the uniform grid, as a fraction of the period.
    pub max_jitter: f64,
}

/// Tolerances of the validators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Largest accepted distance of a sample from the uniform time grid, as a
    /// fraction of the sampling period. The default 0.25 accepts timestamps
    /// rounded to 1 ms at 120 Hz (seen in real files) and rejects a dropped sample.
    pub jitter: f64,
}

impl Default for Tolerance {
    fn default() -> Self {
        Tolerance { jitter: 0.25 }
    }
}

/// Checks the time column: present, finite, strictly increasing and
/// uniformly sampled within `tol`; returns the sampling found.
pub fn check_time(f: &CsvFile, tol: Tolerance) -> Result<Sampling> {
    let col = f
        .time_column
        .clone()
        .unwrap_or_else(|| names::TIME.to_owned());
    let t = &f.table.time;
    if f.time_column.is_none() {
        return Err(Error::in_field(&f.path, col, "no time column"));
    }
    if t.len() < 2 {
        return Err(Error::in_field(
            &f.path,
            col,
            format!(
                "{} samples: at least 2 are needed to tell a sampling rate",
                t.len()
            ),
        ));
    }
    check_increasing(f)?;
    let n = t.len();
    let duration = t[n - 1] - t[0];
    let period = duration / (n - 1) as f64;
    let rate = 1.0 / period;
    let mut worst = (0.0f64, 0usize);
    for (i, &ti) in t.iter().enumerate() {
        let dev = ((ti - t[0]) - i as f64 * period).abs() / period;
        if dev > worst.0 {
            worst = (dev, i);
        }
    }
    if worst.0 > tol.jitter {
        let i = worst.1;
        // Name the first step that is off, which is where the gap or burst is.
        let step = (1..n)
            .find(|&k| ((t[k] - t[k - 1]) / period - 1.0).abs() > tol.jitter)
            .unwrap_or(i);
        return Err(Error::content(
            &f.path,
            Place::Line(f.line(step)),
            col,
            format!(
                "sampling is not uniform: the mean rate is {:.3} Hz, but the step from {} to {} s is {:.2} periods (a gap or a burst); tolerance {:.0} % of a period",
                rate,
                fmt_f64(t[step - 1]),
                fmt_f64(t[step]),
                (t[step] - t[step - 1]) / period,
                tol.jitter * 100.0
            ),
        ));
    }
    Ok(Sampling {
        samples: n,
        rate_hz: rate,
        duration_s: duration,
        start_s: t[0],
        max_jitter: worst.0,
    })
}

/// Checks that the time column is finite and strictly increasing.
pub fn check_increasing(f: &CsvFile) -> Result<()> {
    let col = f
        .time_column
        .clone()
        .unwrap_or_else(|| names::TIME.to_owned());
    let t = &f.table.time;
    for i in 0..t.len() {
        if !t[i].is_finite() {
            return Err(Error::content(
                &f.path,
                Place::Line(f.line(i)),
                col,
                "time is missing",
            ));
        }
        if i > 0 && t[i] <= t[i - 1] {
            let what = if t[i] == t[i - 1] {
                "repeats"
            } else {
                "goes back from"
            };
            return Err(Error::content(
                &f.path,
                Place::Line(f.line(i)),
                col,
                format!(
                    "time {} {what} {} on line {}: time must increase strictly",
                    fmt_f64(t[i]),
                    fmt_f64(t[i - 1]),
                    f.line(i - 1)
                ),
            ));
        }
    }
    Ok(())
}

/// Checks that none of `columns` (columns that hold numbers) was read as
/// text: names the line and the first cell that is not a number (quoted,
/// escaped and cut short, as it comes from the file).
pub fn require_numbers(f: &CsvFile, columns: &[&str]) -> Result<()> {
    for (name, cells) in &f.text_columns {
        if !columns.contains(&name.as_str()) {
            continue;
        }
        let i = cells
            .iter()
            .position(|c| !c.is_empty() && parse_number(c).is_none())
            .unwrap_or(0);
        let cell: String = cells
            .get(i)
            .map_or("", String::as_str)
            .chars()
            .take(40)
            .collect();
        return Err(Error::content(
            &f.path,
            Place::Line(f.line(i)),
            name.clone(),
            format!("`{}` is not a number", cell.escape_debug()),
        ));
    }
    Ok(())
}

/// Checks that every column in `required` is present.
pub fn require_columns(f: &CsvFile, required: &[&str]) -> Result<()> {
    for c in required {
        if f.table.index_of(c).is_none() {
            let why = if f.text_columns.iter().any(|(n, _)| n == c) {
                "holds text where numbers are required".to_owned()
            } else {
                format!("missing (the file has {})", f.header().join(", "))
            };
            return Err(Error::in_field(&f.path, *c, why));
        }
    }
    Ok(())
}

/// Checks that `column` has no missing or non-finite cell.
pub fn require_finite(f: &CsvFile, column: &str) -> Result<()> {
    let Some(v) = f.table.column(column) else {
        return require_columns(f, &[column]);
    };
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        let what = if v[i].is_nan() {
            "empty or NaN"
        } else {
            "infinite"
        };
        return Err(Error::content(
            &f.path,
            Place::Line(f.line(i)),
            column,
            format!("{what} cell in a required column"),
        ));
    }
    Ok(())
}

/// Checks that `column` stays within `[lo, hi]` (`unit` for the message).
pub fn require_bounds(f: &CsvFile, column: &str, lo: f64, hi: f64, unit: &str) -> Result<()> {
    let Some(v) = f.table.column(column) else {
        return require_columns(f, &[column]);
    };
    if let Some(i) = v.iter().position(|x| *x < lo || *x > hi) {
        return Err(Error::content(
            &f.path,
            Place::Line(f.line(i)),
            column,
            format!(
                "{} {unit} is outside the physical range {}..{} {unit}",
                fmt_f64(v[i]),
                fmt_f64(lo),
                fmt_f64(hi)
            ),
        ));
    }
    Ok(())
}
