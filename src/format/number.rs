//! The fixed number format of every file exobench writes.
//!
//! Numbers are written in plain decimal notation (never an exponent) with
//! the fewest digits that read back to the identical `f64`, so a write → read
//! round trip is exact and the same value always prints the same text.

/// Formats `x` in the project's fixed format; non-finite values as `NaN`, `Inf`, `-Inf`.
pub fn fmt_f64(x: f64) -> String {
    let mut s = String::new();
    push_f64(&mut s, x);
    s
}

/// Appends `x` in the project's fixed format (as [`fmt_f64`]) without an
/// allocation per number: the tables' writer formats millions of them.
///
/// The digits come from `zmij` (the shortest that read back exactly, as the
/// standard library's `Display`, but faster); its exponent forms
/// and its trailing `.0` are rewritten to `Display`'s plain decimals.
pub fn push_f64(out: &mut String, x: f64) {
    if x.is_nan() {
        out.push_str("NaN");
    } else if x.is_infinite() {
        out.push_str(if x > 0.0 { "Inf" } else { "-Inf" });
    } else if x == 0.0 {
        // Negative zero prints as "-0"; it carries no meaning in a measurement.
        out.push('0');
    } else {
        let mut buf = zmij::Buffer::new();
        let s = buf.format_finite(x);
        // Far from 1 zmij writes an exponent; and where two shortest forms
        // are equally near (a tie) it may pick the other one.
        if s.contains('e') || may_tie(s, x) {
            use std::fmt::Write;
            let _ = write!(out, "{x}");
        } else {
            out.push_str(s.strip_suffix(".0").unwrap_or(s));
        }
    }
}

/// Whether `x` could lie exactly halfway between two shortest forms of
/// `digits` (zmij's output for it). Two forms of n significant digits both
/// reading back as `x` are less than an ulp apart, so n ≥ 16; and `x` is
/// then their midpoint only if its exact decimal expansion has at most
/// n + 1 ≤ 18 significant digits. Arbitrary measurements have dozens, so
/// this is rare and cheap.
fn may_tie(digits: &str, x: f64) -> bool {
    let significant = digits
        .bytes()
        .filter(u8::is_ascii_digit)
        .skip_while(|&b| b == b'0')
        .count();
    // A trailing ".0" is not significant.
    let significant = significant - usize::from(digits.ends_with(".0"));
    if significant < 16 {
        return false;
    }
    let bits = x.abs().to_bits();
    let biased = (bits >> 52) as i32;
    let mut m = bits & ((1u64 << 52) - 1);
    let mut e = if biased == 0 {
        -1074
    } else {
        m |= 1u64 << 52;
        biased - 1075
    };
    let tz = m.trailing_zeros();
    m >>= tz;
    e += tz as i32;
    if e >= 0 {
        // An integer: exact in few digits.
        return true;
    }
    // x = m / 2^k = m·5^k / 10^k: its exact digits are those of m·5^k.
    let k = (-e) as u32;
    k <= 27 && u128::from(m) * 5u128.pow(k) < 10u128.pow(18)
}

/// A JSON number that may be NaN or infinite: finite values as JSON
/// numbers, the others as the strings `NaN`, `Inf`, `-Inf` (JSON has no
/// such numbers, and `null` would not read back as itself). For
/// `#[serde(with = "crate::format::number::json_f64")]`.
pub mod json_f64 {
    use serde::{Deserialize, Deserializer, Serializer};

    /// Writes `x`.
    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        if x.is_finite() {
            s.serialize_f64(*x)
        } else {
            s.serialize_str(&super::fmt_f64(*x))
        }
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Repr {
        Number(f64),
        Text(String),
    }

    /// Reads a number, or `NaN`, `Inf`, `-Inf`.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        match Repr::deserialize(d)? {
            Repr::Number(x) => Ok(x),
            Repr::Text(t) => match t.as_str() {
                "NaN" => Ok(f64::NAN),
                "Inf" => Ok(f64::INFINITY),
                "-Inf" => Ok(f64::NEG_INFINITY),
                other => Err(serde::de::Error::custom(format!(
                    "`{other}` is not a number (NaN, Inf and -Inf are written as text)"
                ))),
            },
        }
    }
}
