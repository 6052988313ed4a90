//! The statistics every output shares, each decided once.

use serde::Serialize;

/// Mean and sample standard deviation: the one `mean ± sd` of exobench
/// (cross-validation over subjects, the aggregate tables, the leaderboards,
/// the reproduction's report).
///
/// - `sd` divides by n − 1. With fewer than two values it is NaN, and is
///   written as NaN: one subject has no spread to report, and 0 would claim
///   there is none.
/// - [`MeanSd::of`] takes every value as it is: a NaN among them makes the
///   mean and the sd NaN (an undefined input leaves the statistic
///   undefined; a leaderboard ranks it last).
/// - [`MeanSd::of_finite`] leaves out the values that are not finite, and
///   `n` counts the others: for reports that show `n` beside each figure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanSd {
    /// Mean (NaN of no values).
    #[serde(with = "crate::format::number::json_f64")]
    pub mean: f64,
    /// Sample standard deviation (NaN for fewer than two values).
    #[serde(with = "crate::format::number::json_f64")]
    pub sd: f64,
    /// Values taken.
    pub n: usize,
}

impl MeanSd {
    /// Of every value of `v`.
    pub fn of(v: &[f64]) -> MeanSd {
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let sd = if n > 1 {
            (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            f64::NAN
        };
        MeanSd { mean, sd, n }
    }

    /// Of the finite values of `v`.
    pub fn of_finite(v: &[f64]) -> MeanSd {
        let finite: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        MeanSd::of(&finite)
    }
}
