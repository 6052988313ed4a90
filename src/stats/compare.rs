//! Comparisons with their uncertainty: the one implementation behind every
//! comparison exobench makes (leaderboards, a submission's conditions, the
//! reproduction's estimators and controllers).
//!
//! - **Interval of a mean** ([`mean_ci`]): 95 %. With 3 to 9 values, the t
//!   interval (mean ± t₀.₉₇₅,ₙ₋₁ · sd/√n); with 10 or more, the percentile
//!   bootstrap over the values (9 999 resamples, seeded; the percentiles
//!   interpolated linearly, as NumPy's). Fewer than 3 values: none.
//! - **Unpaired difference** ([`permutation_test`]): the two-sided
//!   permutation test of the difference of means, exact over every
//!   partition when there are at most 9 999 of them, else 9 999 random
//!   ones (seeded), p = (count + 1) / (9 999 + 1); two-sided as twice the
//!   smaller one-sided p, at most 1 (SciPy's `permutation_test`).
//! - **Paired difference** ([`signed_rank`]): Wilcoxon's signed-rank test
//!   on the differences, zeros dropped; exact for at most 25 differences
//!   without ties, else the normal approximation with the tie correction
//!   (SciPy's `wilcoxon`, `zero_method="wilcox"`, no continuity
//!   correction); the median difference; the Hodges–Lehmann estimate
//!   (the median of the Walsh averages) and its 95 % interval from the
//!   signed-rank distribution (exact, as R's `wilcox.test(conf.int =
//!   TRUE)`, or from the normal approximation).
//! - **Several tests at once** ([`holm`]): Holm's step-down adjustment.
//! - **Tie groups** ([`tie_groups`]): the entries not distinguishable from
//!   the best at the 5 % level (permutation tests against it, Holm-adjusted
//!   over the comparisons), then the same from the best of the rest, down
//!   the board.
//!
//! Written by hand on top of `statrs` (the t and normal quantiles): no
//! crate has the exact signed-rank distribution, the Hodges–Lehmann
//! interval, SciPy's permutation and percentile conventions or Holm's
//! adjustment; golden tests compare them with SciPy and with values
//! checked by hand (`tests/data/stats/`).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, Normal, StudentsT};

use crate::stats::{MeanSd, Stat};

/// Confidence level of every interval, and 1 − the level of every test.
pub const LEVEL: f64 = 0.95;
/// Fewest values that get an interval or a test.
pub const MIN_N: usize = 3;
/// From this many values, a mean's interval is bootstrapped.
pub const BOOTSTRAP_FROM: usize = 10;
/// Resamples of a bootstrap, and random partitions of a permutation test.
pub const RESAMPLES: usize = 9999;
/// Most differences for the exact signed-rank distribution.
pub const EXACT_SIGNED_RANK: usize = 25;

/// Why a value has no interval or test.
pub const TOO_FEW: &str = "fewer than 3 subjects: no interval, no test";

/// An interval and how it was made.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// Lower end.
    #[serde(with = "crate::format::number::json_f64")]
    pub low: f64,
    /// Upper end.
    #[serde(with = "crate::format::number::json_f64")]
    pub high: f64,
    /// The method, in words.
    pub method: &'static str,
}

/// A seed for the resampling of one comparison, from its description: the
/// same comparison resamples the same way in every run and every shard.
pub fn seed_of(context: &str) -> u64 {
    crate::digest::sha256_u64(context.as_bytes())
}

/// The `q`-th quantile (0..1) of sorted `v`, interpolated linearly between
/// order statistics (NumPy's default).
fn quantile(v: &[f64], q: f64) -> f64 {
    let h = q * (v.len() - 1) as f64;
    let (i, f) = (h.floor() as usize, h - h.floor());
    if i + 1 < v.len() {
        v[i] + f * (v[i + 1] - v[i])
    } else {
        v[i]
    }
}

/// The 95 % t interval of a mean from its summary (Student's t with n − 1
/// degrees of freedom); `None` for fewer than [`MIN_N`] values or a mean
/// or deviation that is not finite. [`mean_ci`]'s for 3 to 9 values, and
/// what a summary without its values allows.
pub fn t_interval(m: &MeanSd) -> Option<Interval> {
    if m.n < MIN_N || !m.mean.is_finite() || !m.sd.is_finite() {
        return None;
    }
    let t = StudentsT::new(0.0, 1.0, (m.n - 1) as f64)
        .ok()?
        .inverse_cdf(0.5 + LEVEL / 2.0);
    let half = t * m.sd / (m.n as f64).sqrt();
    Some(Interval {
        low: m.mean - half,
        high: m.mean + half,
        method: "t interval",
    })
}

/// The 95 % interval of the mean of `v` (see the module docs); `None` for
/// fewer than [`MIN_N`] values or any that is not finite.
pub fn mean_ci(v: &[f64], seed: u64) -> Option<Interval> {
    let n = v.len();
    if n < MIN_N || v.iter().any(|x| !x.is_finite()) {
        return None;
    }
    if n < BOOTSTRAP_FROM {
        return t_interval(&MeanSd::of(v));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut means: Vec<f64> = (0..RESAMPLES)
        .map(|_| (0..n).map(|_| v[rng.random_range(0..n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    let a = (1.0 - LEVEL) / 2.0;
    Some(Interval {
        low: quantile(&means, a),
        high: quantile(&means, 1.0 - a),
        method: "percentile bootstrap, 9999 resamples",
    })
}

/// A test's outcome.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Test {
    /// The statistic (difference of means; for the signed-rank test the
    /// smaller of the signed rank sums).
    #[serde(with = "crate::format::number::json_f64")]
    pub statistic: f64,
    /// Two-sided p-value.
    #[serde(with = "crate::format::number::json_f64")]
    pub p: f64,
    /// The method, in words.
    pub method: &'static str,
}

/// Two-sided p from the null distribution's counts at or below and at or
/// above the observed statistic (SciPy's convention).
fn two_sided(less: usize, greater: usize, total: usize, adjust: usize) -> f64 {
    let p = |c: usize| (c + adjust) as f64 / (total + adjust) as f64;
    (2.0 * p(less).min(p(greater))).min(1.0)
}

/// Calls `f` with every subset of `k` of `0..n`, as a mask of chosen flags.
fn each_subset(n: usize, k: usize, mut f: impl FnMut(&[bool])) {
    let mut idx: Vec<usize> = (0..k).collect();
    let mut mask = vec![false; n];
    loop {
        mask.iter_mut().for_each(|m| *m = false);
        idx.iter().for_each(|&i| mask[i] = true);
        f(&mask);
        // The next combination in lexicographic order.
        let Some(i) = (0..k).rev().find(|&i| idx[i] != i + n - k) else {
            return;
        };
        idx[i] += 1;
        for j in i + 1..k {
            idx[j] = idx[j - 1] + 1;
        }
    }
}

/// Partitions of `n` values into groups of `k` and `n − k`, if at most `cap`.
fn partitions(n: usize, k: usize, cap: usize) -> Option<usize> {
    let mut c: u128 = 1;
    for i in 0..k.min(n - k) {
        c = c * (n - i) as u128 / (i + 1) as u128;
        if c > cap as u128 {
            return None;
        }
    }
    Some(c as usize)
}

/// The two-sided permutation test of mean(a) − mean(b) (see the module
/// docs); `None` when either has fewer than [`MIN_N`] values.
pub fn permutation_test(a: &[f64], b: &[f64], seed: u64) -> Option<Test> {
    if a.len() < MIN_N || b.len() < MIN_N || a.iter().chain(b).any(|x| !x.is_finite()) {
        return None;
    }
    let pooled: Vec<f64> = a.iter().chain(b).copied().collect();
    let (n, k) = (pooled.len(), a.len());
    let total: f64 = pooled.iter().sum();
    let stat = |sum_a: f64| sum_a / k as f64 - (total - sum_a) / (n - k) as f64;
    let observed = stat(a.iter().sum());
    let gamma = (100.0 * f64::EPSILON * observed).abs();
    let (mut less, mut greater) = (0usize, 0usize);
    let mut tally = |s: f64| {
        less += usize::from(s <= observed + gamma);
        greater += usize::from(s >= observed - gamma);
    };
    match partitions(n, k, RESAMPLES) {
        Some(count) => {
            each_subset(n, k, |mask| {
                let s: f64 = pooled
                    .iter()
                    .zip(mask)
                    .filter(|(_, m)| **m)
                    .map(|(x, _)| x)
                    .sum();
                tally(stat(s));
            });
            Some(Test {
                statistic: observed,
                p: two_sided(less, greater, count, 0),
                method: "exact permutation test, difference of means",
            })
        }
        None => {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut v = pooled.clone();
            for _ in 0..RESAMPLES {
                // A partial Fisher–Yates shuffle draws the first group.
                for i in 0..k {
                    let j = rng.random_range(i..n);
                    v.swap(i, j);
                }
                tally(stat(v[..k].iter().sum()));
            }
            Some(Test {
                statistic: observed,
                p: two_sided(less, greater, RESAMPLES, 1),
                method: "permutation test, 9999 random partitions, difference of means",
            })
        }
    }
}

/// Holm's step-down adjustment of `p` (NaN stays NaN and is not counted).
pub fn holm(p: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..p.len()).filter(|&i| !p[i].is_nan()).collect();
    order.sort_by(|&i, &j| p[i].total_cmp(&p[j]));
    let m = order.len();
    let mut out = vec![f64::NAN; p.len()];
    let mut running: f64 = 0.0;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * p[i]).min(1.0));
        out[i] = running;
    }
    out
}

/// A paired comparison of `a` against `b` (the same subjects, in order).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Paired {
    /// Pairs.
    pub n: usize,
    /// Median of the differences a − b.
    #[serde(with = "crate::format::number::json_f64")]
    pub median_difference: f64,
    /// Hodges–Lehmann estimate of the difference.
    #[serde(with = "crate::format::number::json_f64")]
    pub hodges_lehmann: f64,
    /// Its interval, at `ci_level`.
    pub ci: Interval,
    /// The interval's confidence level: what the exact distribution's
    /// order statistics achieve nearest above 95 % (below it for 5 pairs
    /// or fewer, where no interval reaches 95 %), or 0.95 approximated.
    #[serde(with = "crate::format::number::json_f64")]
    pub ci_level: f64,
    /// Wilcoxon's signed-rank test.
    pub test: Test,
}

/// Ranks of `v` from 1, ties given their mean rank; and Σ(t³ − t) over tie groups.
fn midranks(v: &[f64]) -> (Vec<f64>, f64) {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
    let mut ranks = vec![0.0; v.len()];
    let mut ties = 0.0;
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let r = (i + j) as f64 / 2.0 + 1.0;
        idx[i..=j].iter().for_each(|&k| ranks[k] = r);
        let t = (j - i + 1) as f64;
        ties += t * t * t - t;
        i = j + 1;
    }
    (ranks, ties)
}

/// How many subsets of 1..=n sum to each w in 0..=n(n+1)/2: the exact
/// null distribution of the signed-rank sum, times 2ⁿ.
fn signed_rank_counts(n: usize) -> Vec<f64> {
    let max = n * (n + 1) / 2;
    let mut c = vec![0.0; max + 1];
    c[0] = 1.0;
    for k in 1..=n {
        for w in (k..=max).rev() {
            c[w] += c[w - k];
        }
    }
    c
}

/// Wilcoxon's signed-rank test of `a − b`, with the median difference and
/// the Hodges–Lehmann estimate and interval (see the module docs); `None`
/// for fewer than [`MIN_N`] pairs or non-zero differences.
pub fn signed_rank(a: &[f64], b: &[f64]) -> Option<Paired> {
    if a.len() != b.len() || a.iter().chain(b).any(|x| !x.is_finite()) {
        return None;
    }
    let all: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let d: Vec<f64> = all.iter().copied().filter(|x| *x != 0.0).collect();
    let n = d.len();
    if n < MIN_N {
        return None;
    }
    let abs: Vec<f64> = d.iter().map(|x| x.abs()).collect();
    let (ranks, ties) = midranks(&abs);
    // A fold from +0: an empty float sum is −0, which prints as "-0".
    let w_plus = d
        .iter()
        .zip(&ranks)
        .filter(|(x, _)| **x > 0.0)
        .fold(0.0, |s, (_, r)| s + r);
    let total = (n * (n + 1)) as f64 / 2.0;
    let t = w_plus.min(total - w_plus);
    let exact = n <= EXACT_SIGNED_RANK && ties == 0.0;
    let mean = total / 2.0;
    let sd = ((n * (n + 1) * (2 * n + 1)) as f64 / 24.0 - ties / 48.0).sqrt();
    let normal = Normal::new(0.0, 1.0).ok()?;
    let counts = exact.then(|| signed_rank_counts(n));
    let p = match &counts {
        Some(c) => {
            let all = 2f64.powi(n as i32);
            let below: f64 = c[..=t as usize].iter().sum();
            (2.0 * below / all).min(1.0)
        }
        None => (2.0 * normal.cdf((t - mean) / sd)).min(1.0),
    };
    // Walsh averages, sorted: the Hodges–Lehmann estimate is their median.
    let mut walsh = Vec::with_capacity(n * (n + 1) / 2);
    for i in 0..n {
        for j in i..n {
            walsh.push((d[i] + d[j]) / 2.0);
        }
    }
    walsh.sort_by(f64::total_cmp);
    let m = walsh.len();
    let alpha = 1.0 - LEVEL;
    // The order statistic of the Walsh averages at the interval's ends: the
    // smallest q with P(W ≤ q) ≥ α/2 (R's qsignrank), at least 1.
    let (q, level) = match &counts {
        Some(c) => {
            let all = 2f64.powi(n as i32);
            let mut cum = 0.0;
            let mut q = 0;
            for (w, x) in c.iter().enumerate() {
                cum += x / all;
                if cum >= alpha / 2.0 {
                    q = w;
                    break;
                }
            }
            let q = q.max(1);
            // What the interval achieves: 1 − 2·P(W ≤ q − 1), as R reports it.
            (q, 1.0 - 2.0 * c[..q].iter().sum::<f64>() / all)
        }
        None => {
            let z = normal.inverse_cdf(1.0 - alpha / 2.0);
            (((mean - z * sd).round() as usize).max(1), LEVEL)
        }
    };
    let q = q.min(m);
    Some(Paired {
        n,
        median_difference: Stat::Median.of(&all),
        hodges_lehmann: Stat::Median.of(&walsh),
        ci_level: level,
        ci: Interval {
            low: walsh[q - 1],
            high: walsh[m - q],
            method: if exact {
                "Hodges–Lehmann, exact signed-rank interval"
            } else {
                "Hodges–Lehmann, normal-approximation interval"
            },
        },
        test: Test {
            statistic: t,
            p,
            method: if exact {
                "Wilcoxon signed-rank, exact"
            } else {
                "Wilcoxon signed-rank, normal approximation with tie correction"
            },
        },
    })
}

/// Whether `a` is not worse than `b` by `margin` or more, from the
/// interval of the paired difference a − b: its upper end below `margin`
/// where lower is better, its lower end above −`margin` where higher is.
pub fn non_inferior(p: &Paired, margin: f64, lower_is_better: bool) -> bool {
    if lower_is_better {
        p.ci.high < margin
    } else {
        p.ci.low > -margin
    }
}

/// An entry's place in the tie groups.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Group {
    /// 1 for the best's group, then down the board.
    pub group: usize,
    /// Holm-adjusted p of the test against the group's first (NaN for it).
    #[serde(with = "crate::format::number::json_f64")]
    pub p_holm: f64,
}

/// Tie groups of entries given best first, each with its values (see the
/// module docs): `None` for an entry with fewer than [`MIN_N`] values,
/// which is not tested. `seed` seeds every permutation test, with the
/// entries' indices.
pub fn tie_groups(entries: &[&[f64]], seed: u64) -> Vec<Option<Group>> {
    let mut out: Vec<Option<Group>> = vec![None; entries.len()];
    let eligible = |v: &[f64]| v.len() >= MIN_N && v.iter().all(|x| x.is_finite());
    let mut group = 0;
    loop {
        let Some(lead) = (0..entries.len()).find(|&i| out[i].is_none() && eligible(entries[i]))
        else {
            return out;
        };
        group += 1;
        out[lead] = Some(Group {
            group,
            p_holm: f64::NAN,
        });
        let rest: Vec<usize> = (lead + 1..entries.len())
            .filter(|&i| out[i].is_none() && eligible(entries[i]))
            .collect();
        let p: Vec<f64> = rest
            .iter()
            .map(|&i| {
                permutation_test(
                    entries[lead],
                    entries[i],
                    seed ^ ((lead as u64) << 32 | i as u64),
                )
                .map_or(f64::NAN, |t| t.p)
            })
            .collect();
        for (k, adj) in holm(&p).into_iter().enumerate() {
            if adj >= 1.0 - LEVEL {
                out[rest[k]] = Some(Group { group, p_holm: adj });
            }
        }
    }
}

/// A p-value for a table: three decimals, or two significant digits below 0.001.
pub fn fmt_p(p: f64) -> String {
    if p.is_nan() {
        "—".into()
    } else if p >= 1e-3 {
        format!("{p:.3}")
    } else {
        format!("{p:.1e}")
    }
}
