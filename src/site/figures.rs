//! The site's figures, one per headline PI ([`Definition::headline`]):
//! each controller per condition on a board, and a submission's subjects
//! against the board's spread.

use std::collections::BTreeMap;

use super::{Spread, ALL};
use crate::batch::leaderboard::Entry;
use crate::config::pi_definition::Definition;
use crate::report::{Chart, Series, Style};

/// The mean of the finite values, NaN for none.
fn mean(v: &[f64]) -> f64 {
    let f: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if f.is_empty() {
        f64::NAN
    } else {
        f.iter().sum::<f64>() / f.len() as f64
    }
}

/// A board's figures: per headline PI, each controller's mean over its
/// submissions (each submission's value averaged over the PI's rows) per
/// condition, as (PI id, chart).
pub(super) fn board(
    entries: &[Entry],
    defs: &BTreeMap<String, Definition>,
) -> Vec<(String, Chart)> {
    let mut out = Vec::new();
    for def in defs.values() {
        let Some(headline) = &def.headline else {
            continue;
        };
        // (controller, condition) → submission → row values.
        let mut by: BTreeMap<(&str, &str), BTreeMap<&str, Vec<f64>>> = BTreeMap::new();
        for e in entries
            .iter()
            .filter(|e| e.pi == def.id && e.condition != ALL && def.is_headline(&e.row, &e.column))
        {
            by.entry((e.controller.as_str(), e.condition.as_str()))
                .or_default()
                .entry(e.submission.as_str())
                .or_default()
                .push(e.value);
        }
        if by.is_empty() {
            continue;
        }
        let conds: Vec<String> = {
            let mut c: Vec<&str> = by.keys().map(|k| k.1).collect();
            c.sort_unstable();
            c.dedup();
            c.into_iter().map(str::to_owned).collect()
        };
        let mut series: BTreeMap<&str, Vec<(f64, f64)>> = BTreeMap::new();
        for ((controller, cond), subs) in &by {
            let x = conds.iter().position(|c| c == cond).unwrap_or(0) as f64;
            let per_sub: Vec<f64> = subs.values().map(|v| mean(v)).collect();
            series
                .entry(controller)
                .or_default()
                .push((x, mean(&per_sub)));
        }
        out.push((
            def.id.clone(),
            Chart {
                title: format!("{}: {headline} per controller", def.id),
                x_label: "condition".into(),
                y_label: headline.clone(),
                x_categories: conds,
                series: series
                    .into_iter()
                    .map(|(name, points)| Series {
                        name: name.to_owned(),
                        points,
                        style: Style::LineAndMarkers,
                    })
                    .collect(),
            },
        ));
    }
    out
}

/// A submission's figures: per headline PI of its board, every subject of
/// the board's other submissions and this one's subjects, per condition.
pub(super) fn spread(
    spread: &Spread,
    board: &(String, String),
    submission: &str,
    defs: &BTreeMap<String, Definition>,
) -> Vec<(String, Chart)> {
    let mut out = Vec::new();
    for ((protocol, version, pi), by_cond) in spread {
        if (protocol, version) != (&board.0, &board.1) {
            continue;
        }
        let Some(headline) = defs.get(pi).and_then(|d| d.headline.as_ref()) else {
            continue;
        };
        let ours = by_cond.values().flatten().any(|(s, _, _)| s == submission);
        if !ours {
            continue;
        }
        let conds: Vec<String> = by_cond.keys().cloned().collect();
        let (mut others, mut mine) = (Vec::new(), Vec::new());
        for (i, vals) in by_cond.values().enumerate() {
            for (s, _, v) in vals {
                if s == submission {
                    mine.push((i as f64 + 0.12, *v));
                } else {
                    others.push((i as f64 - 0.12, *v));
                }
            }
        }
        out.push((
            pi.clone(),
            Chart {
                title: format!("{pi}: {headline}, each subject"),
                x_label: "condition".into(),
                y_label: headline.clone(),
                x_categories: conds,
                series: vec![
                    Series {
                        name: "the board's other submissions".into(),
                        points: others,
                        style: Style::Markers,
                    },
                    Series {
                        name: "this submission".into(),
                        points: mine,
                        style: Style::Markers,
                    },
                ],
            },
        ));
    }
    out
}
