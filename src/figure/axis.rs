//! Axis ranges that neither hide nor exaggerate, and the axes' text.

use crate::format::number::fmt_f64;

/// The y range for `values` (NaN and infinities left out): their extent
/// with 8 % of it either side. A constant series gets a range around it of
/// a tenth of its size (at least 1), rather than one that magnifies
/// rounding into a slope; [`equal_note`] then says so in the figure.
pub fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = extent(values);
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if equal(lo, hi) {
        let half = (0.1 * lo.abs()).max(1.0);
        return (lo - half, hi + half);
    }
    let pad = 0.08 * (hi - lo);
    (lo - pad, hi + pad)
}

/// The finite values' least and greatest (infinite when there are none).
fn extent(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        })
}

/// Whether two ends are the same value to 9 significant digits: what no
/// axis could show as a difference.
fn equal(lo: f64, hi: f64) -> bool {
    hi - lo <= 1e-9 * lo.abs().max(hi.abs()).max(1e-300)
}

/// "All values are equal: 100." when every finite value of `values` is
/// (to 9 significant digits), else `None`.
pub fn equal_note(values: impl Iterator<Item = f64>) -> Option<String> {
    let v: Vec<f64> = values.filter(|v| v.is_finite()).collect();
    let (lo, hi) = extent(v.iter().copied());
    (v.len() > 1 && equal(lo, hi)).then(|| format!("All values are equal: {}.", tick(lo)))
}

/// An axis tick's text: at most 6 decimals, never "-0".
pub fn tick(v: f64) -> String {
    let r = (v * 1e6).round() / 1e6;
    fmt_f64(if r == 0.0 { 0.0 } else { r })
}

/// A value as a reader reads it: four significant digits (integers from
/// 1000), no trailing zeros, never "-0".
pub fn short(v: f64) -> String {
    if !v.is_finite() {
        return fmt_f64(v);
    }
    let digits = if v == 0.0 {
        0
    } else {
        3 - v.abs().log10().floor() as i32
    };
    let r = format!("{:.*}", digits.clamp(0, 12) as usize, v);
    let r = if r.contains('.') {
        r.trim_end_matches('0').trim_end_matches('.')
    } else {
        &r
    };
    if r.trim_start_matches('-').chars().all(|c| c == '0') {
        "0".into()
    } else {
        r.to_owned()
    }
}

/// `text` in lines of at most `width` characters, broken at spaces; a word
/// longer than a line is cut into lines of its own, so no line is longer.
pub fn wrap(text: &str, width: usize) -> Vec<String> {
    let width = width.max(1);
    let mut lines: Vec<String> = Vec::new();
    let words = text.split_whitespace().flat_map(|w| {
        let chars: Vec<char> = w.chars().collect();
        chars
            .chunks(width)
            .map(|c| c.iter().collect::<String>())
            .collect::<Vec<_>>()
    });
    for word in words {
        let word = word.as_str();
        match lines.last_mut() {
            Some(l) if l.chars().count() + 1 + word.chars().count() <= width => {
                l.push(' ');
                l.push_str(word);
            }
            _ => lines.push(word.to_owned()),
        }
    }
    lines
}
