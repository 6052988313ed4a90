//! Paired comparisons over the reproduction's subjects: every subject is
//! calibrated with every estimator and walks every closed-loop trial, so
//! estimators and controllers are compared subject by subject (Wilcoxon's
//! signed-rank test, the median difference and the Hodges–Lehmann interval,
//! [`crate::stats::compare`]), Holm-adjusted over each table.

use serde::Serialize;

use super::by_subject::{BySubject, TrialMeasures};
use crate::config::protocol::Protocol;
use crate::estimate::Kind;
use crate::stats::compare::{holm, signed_rank, Paired};

/// One paired comparison: `a` against `b` on a measure.
#[derive(Debug, Clone, Serialize)]
pub struct PairedRow {
    /// The table it belongs to (Holm adjusts within it).
    pub table: String,
    /// What is compared (`RMSE`, `accuracy (%)`, ...).
    pub measure: String,
    /// The first (differences are a − b).
    pub a: String,
    /// The second.
    pub b: String,
    /// The comparison; none with fewer than 3 subjects.
    pub result: Option<Paired>,
    /// Its p, Holm-adjusted over the table (NaN without a result).
    #[serde(with = "crate::format::number::json_f64")]
    pub p_holm: f64,
}

/// `a` against `b` over the subjects both have.
pub(super) fn pair(
    table: &str,
    measure: &str,
    a: (&str, &BySubject),
    b: (&str, &BySubject),
) -> PairedRow {
    let (x, y): (Vec<f64>, Vec<f64>) =
        a.1.iter()
            .filter_map(|(s, v)| b.1.get(s).map(|w| (*v, *w)))
            .unzip();
    PairedRow {
        table: table.to_owned(),
        measure: measure.to_owned(),
        a: a.0.to_owned(),
        b: b.0.to_owned(),
        result: signed_rank(&x, &y),
        p_holm: f64::NAN,
    }
}

/// Holm over the rows of one table.
pub(super) fn adjust(rows: &mut [PairedRow]) {
    let p: Vec<f64> = rows
        .iter()
        .map(|r| r.result.map_or(f64::NAN, |x| x.test.p))
        .collect();
    for (r, q) in rows.iter_mut().zip(holm(&p)) {
        r.p_holm = q;
    }
}

/// Estimators over the subjects' cross-validation: every pair, on RMSE and
/// accuracy. `per` is, per estimator, (RMSE, accuracy %) by subject.
pub(super) fn estimators(per: &[(Kind, BySubject, BySubject)]) -> Vec<PairedRow> {
    let mut rows = Vec::new();
    for (i, a) in per.iter().enumerate() {
        for b in &per[i + 1..] {
            for (measure, x, y) in [("RMSE", &a.1, &b.1), ("accuracy (%)", &a.2, &b.2)] {
                rows.push(pair(
                    "estimators, cross-validation",
                    measure,
                    (a.0.name(), x),
                    (b.0.name(), y),
                ));
            }
        }
    }
    adjust(&mut rows);
    rows
}

/// Controllers over the subjects' closed-loop trials: every pair of trials
/// of the same walking (speeds, terrain) with different controllers, on
/// each of the [`TrialMeasures`]; `per[i]` are trial `trials[i]`'s by
/// subject; the rows go in `table`.
pub(super) fn controllers(
    protocol: &Protocol,
    trials: &[usize],
    per: &[TrialMeasures],
    table: &str,
) -> Vec<PairedRow> {
    let walking = |i: usize| {
        let t = &protocol.trials[i];
        format!(
            "{:?} {:?} {:?}",
            t.terrain,
            t.speeds_kmh,
            t.distance_m.map(|d| d.to_bits())
        )
    };
    let mut rows = Vec::new();
    for (x, &i) in trials.iter().enumerate() {
        for (y, &j) in trials.iter().enumerate().skip(x + 1) {
            let (ti, tj) = (&protocol.trials[i], &protocol.trials[j]);
            if walking(i) != walking(j) || ti.controller == tj.controller {
                continue;
            }
            for ((measure, a), (_, b)) in per[x].named().into_iter().zip(per[y].named()) {
                rows.push(pair(table, measure, (&ti.id, a), (&tj.id, b)));
            }
        }
    }
    adjust(&mut rows);
    rows
}
