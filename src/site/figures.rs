//! The site's figures, one per headline PI ([`Definition::headline`]):
//! each submission per condition on a board (its mean over subjects and
//! that mean's 95 % interval, as the board's table has them), and a
//! submission's subjects against the board's.

use std::collections::BTreeMap;

use super::{Spread, ALL};
use crate::batch::leaderboard::Entry;
use crate::config::pi_definition::{Definition, Direction};
use crate::figure::{quantity, Category, Dot, DotGroup, Dots, Figure, Plot, Strip, StripGroup};
use crate::stats::compare::{mean_ci, seed_of};

/// The condition ids in order, as the reader's categories: the label from
/// the condition's file where the batch read one, the id beneath.
fn categories(ids: &[String], labels: &BTreeMap<String, String>) -> Vec<Category> {
    ids.iter()
        .map(|id| Category {
            label: labels
                .get(id)
                .cloned()
                .unwrap_or_else(|| format!("condition {id}")),
            id: id.clone(),
        })
        .collect()
}

/// The y axis's text for `def`'s headline: the PI's name, its label and
/// unit (`phase accuracy, all (%)`).
fn headline_axis(def: &Definition, headline: &str) -> String {
    let name = def.id.strip_prefix("pi_").unwrap_or(&def.id);
    quantity(&format!("{name}, {headline}"), def.unit_of(headline))
}

/// `s` with its first letter in capitals, for a title.
fn capital(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}

/// Which way the headline is better: a vector's label is its row, a
/// matrix's column label its column.
fn headline_direction(def: &Definition, headline: &str) -> Option<Direction> {
    if def.col_labels.is_empty() {
        def.direction(headline, "")
    } else {
        def.direction("", headline)
    }
}

/// What the headline of a matrix PI is: the mean of its rows.
fn rows_note(def: &Definition) -> String {
    if def.row_labels.is_empty() {
        String::new()
    } else {
        format!(
            " Each subject's value is the mean of the rows {}.",
            def.row_labels.join(", ")
        )
    }
}

/// A board's figures: per headline PI, each submission's mean over its
/// subjects per condition, with its 95 % interval. A vector's or scalar's
/// headline is the board's own value and interval; a matrix's headline
/// (the mean of its rows per subject) gets the same interval method over
/// the subjects' row means.
pub(super) fn board(
    board: &(String, String),
    entries: &[Entry],
    spread: &Spread,
    defs: &BTreeMap<String, Definition>,
    labels: &BTreeMap<String, String>,
) -> Vec<(String, Figure)> {
    let mut out = Vec::new();
    for def in defs.values() {
        let Some(headline) = &def.headline else {
            continue;
        };
        let mine: Vec<&Entry> = entries
            .iter()
            .filter(|e| e.pi == def.id && e.condition != ALL && def.is_headline(&e.row, &e.column))
            .collect();
        if mine.is_empty() {
            continue;
        }
        let mut conds: Vec<String> = mine.iter().map(|e| e.condition.clone()).collect();
        conds.sort_unstable();
        conds.dedup();
        // Submissions in the order of their names; the legend says who.
        let mut who: BTreeMap<&str, String> = BTreeMap::new();
        for e in &mine {
            who.entry(e.submission.as_str())
                .or_insert_with(|| format!("{}: {}, {}", e.lab, e.controller, e.estimator));
        }
        let matrix = !def.row_labels.is_empty();
        let per_subject = spread.get(&(board.0.clone(), board.1.clone(), def.id.clone()));
        let mut methods: Vec<&'static str> = Vec::new();
        let mut subjects: Vec<usize> = Vec::new();
        let groups: Vec<DotGroup> = who
            .iter()
            .map(|(sub, name)| DotGroup {
                name: name.clone(),
                points: conds
                    .iter()
                    .map(|cond| {
                        if !matrix {
                            let e = mine
                                .iter()
                                .find(|e| e.submission == *sub && &e.condition == cond)?;
                            subjects.push(e.subjects);
                            if let Some(i) = &e.interval {
                                methods.push(i.method);
                            }
                            return Some(Dot {
                                value: e.value,
                                interval: e.interval.as_ref().map(|i| (i.low, i.high)),
                            });
                        }
                        let vals: Vec<f64> = per_subject?
                            .get(cond)?
                            .iter()
                            .filter(|(s, _, _)| s == sub)
                            .map(|v| v.2)
                            .collect();
                        if vals.is_empty() {
                            return None;
                        }
                        subjects.push(vals.len());
                        let seed = seed_of(&format!(
                            "{}/{}/{}/rows/{headline}/{cond}/{sub}",
                            board.0, board.1, def.id
                        ));
                        let ci = mean_ci(&vals, seed);
                        if let Some(i) = &ci {
                            methods.push(i.method);
                        }
                        Some(Dot {
                            value: vals.iter().sum::<f64>() / vals.len() as f64,
                            interval: ci.map(|i| (i.low, i.high)),
                        })
                    })
                    .collect(),
            })
            .collect();
        methods.sort_unstable();
        methods.dedup();
        let n = match (subjects.iter().min(), subjects.iter().max()) {
            (Some(a), Some(b)) if a == b => format!("{a} subjects"),
            (Some(a), Some(b)) => format!("{a} to {b} subjects"),
            _ => "its subjects".into(),
        };
        let (interval, whiskers) = if methods.is_empty() {
            ("", "No interval: fewer than 3 subjects.".to_owned())
        } else {
            (
                ", 95 % interval",
                format!(
                    "Whiskers: the 95 % interval of the mean ({}).",
                    methods.join("; ")
                ),
            )
        };
        out.push((
            def.id.clone(),
            Figure {
                title: format!(
                    "{} per condition: each submission's mean over {n}{interval}",
                    capital(&headline_axis(def, headline)),
                ),
                subtitle: format!(
                    "{whiskers}{} From {}; the values are in the table below.",
                    rows_note(def),
                    def.id
                ),
                x_label: "condition".into(),
                y_label: headline_axis(def, headline),
                better: headline_direction(def, headline),
                plot: Plot::Dots(Dots {
                    categories: categories(&conds, labels),
                    groups,
                }),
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
    labels: &BTreeMap<String, String>,
) -> Vec<(String, Figure)> {
    let mut out = Vec::new();
    for ((protocol, version, pi), by_cond) in spread {
        if (protocol, version) != (&board.0, &board.1) {
            continue;
        }
        let Some(def) = defs.get(pi) else {
            continue;
        };
        let Some(headline) = def.headline.as_ref() else {
            continue;
        };
        let ours = by_cond.values().flatten().any(|(s, _, _)| s == submission);
        if !ours {
            continue;
        }
        let conds: Vec<String> = by_cond.keys().cloned().collect();
        let pick = |mine: bool| -> Vec<Vec<f64>> {
            by_cond
                .values()
                .map(|vals| {
                    vals.iter()
                        .filter(|(s, _, _)| (s == submission) == mine)
                        .map(|v| v.2)
                        .collect()
                })
                .collect()
        };
        out.push((
            pi.clone(),
            Figure {
                title: format!(
                    "{} per condition: each subject of this submission and of the board's others",
                    capital(&headline_axis(def, headline))
                ),
                subtitle: format!(
                    "Each subject's mean over its runs.{} From {pi}; the values are in the table \
                     below.",
                    rows_note(def)
                ),
                x_label: "condition".into(),
                y_label: headline_axis(def, headline),
                better: headline_direction(def, headline),
                plot: Plot::Strip(Strip {
                    categories: categories(&conds, labels),
                    groups: vec![
                        StripGroup {
                            name: "the board's other submissions".into(),
                            values: pick(false),
                        },
                        StripGroup {
                            name: "this submission".into(),
                            values: pick(true),
                        },
                    ],
                }),
            },
        ));
    }
    out
}
