//! The fixed number format of every file exobench writes.
//!
//! Numbers are written in plain decimal notation (never an exponent) with
//! the fewest digits that read back to the identical `f64`, so a write → read
//! round trip is exact and the same value always prints the same text.

/// Formats `x` in the project's fixed format; non-finite values as `NaN`, `Inf`, `-Inf`.
pub fn fmt_f64(x: f64) -> String {
    if x.is_nan() {
        "NaN".to_owned()
    } else if x.is_infinite() {
        if x > 0.0 { "Inf" } else { "-Inf" }.to_owned()
    } else if x == 0.0 {
        // Negative zero prints as "-0"; it carries no meaning in a measurement.
        "0".to_owned()
    } else {
        format!("{x}")
    }
}
