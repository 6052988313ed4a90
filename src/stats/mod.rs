//! The statistics every output shares, each decided once: [`MeanSd`] and
//! the [`Stat`]s a definition declares here, the comparisons with their
//! uncertainty in [`compare`].

pub mod compare;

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

/// A statistic a PI definition may declare for its aggregation (its
/// `aggregations.runs` and `aggregations.subjects` lists).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stat {
    /// Mean ([`MeanSd`]).
    Mean,
    /// Sample standard deviation ([`MeanSd`]: NaN for one value).
    Sd,
    /// Median (the mean of the two middle values of an even count).
    Median,
    /// Smallest value.
    Min,
    /// Largest value.
    Max,
    /// Sum (counts over runs, say).
    Sum,
    /// How many values.
    Count,
}

impl Stat {
    /// Every statistic, as definitions spell them.
    pub const ALL: [Stat; 7] = [
        Stat::Mean,
        Stat::Sd,
        Stat::Median,
        Stat::Min,
        Stat::Max,
        Stat::Sum,
        Stat::Count,
    ];

    /// The name definitions and tables use.
    pub fn name(self) -> &'static str {
        match self {
            Stat::Mean => "mean",
            Stat::Sd => "sd",
            Stat::Median => "median",
            Stat::Min => "min",
            Stat::Max => "max",
            Stat::Sum => "sum",
            Stat::Count => "count",
        }
    }

    /// Whether it stands for the values (a level a next stage can take up
    /// and a leaderboard can rank), rather than their spread or number.
    pub fn is_level(self) -> bool {
        !matches!(self, Stat::Sd | Stat::Count)
    }

    /// The statistic of `v`; as [`MeanSd::of`], a NaN among the values
    /// makes every statistic but the count NaN. NaN of no values (the
    /// count: 0; the sum: 0).
    pub fn of(self, v: &[f64]) -> f64 {
        let nan = v.iter().any(|x| x.is_nan());
        match self {
            Stat::Mean => MeanSd::of(v).mean,
            Stat::Sd => MeanSd::of(v).sd,
            Stat::Count => v.len() as f64,
            Stat::Sum => v.iter().sum(),
            _ if nan || v.is_empty() => f64::NAN,
            Stat::Median => {
                let mut s = v.to_vec();
                s.sort_by(f64::total_cmp);
                let n = s.len();
                if n % 2 == 1 {
                    s[n / 2]
                } else {
                    (s[n / 2 - 1] + s[n / 2]) / 2.0
                }
            }
            Stat::Min => v.iter().copied().fold(f64::INFINITY, f64::min),
            Stat::Max => v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}
