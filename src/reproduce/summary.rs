//! What a reproduction found: its rows over subjects, and the reference's
//! findings checked against them.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Serialize;

use crate::config::protocol::{NonInferiority, OnlineStart, Protocol, Published};
use crate::estimate::cv::{CvReport, Scores};
use crate::estimate::Kind;
use crate::names::pi as pin;
use crate::pi::aggregate::Score;
use crate::stats::compare::{fmt_p, non_inferior};
use crate::stats::MeanSd;

use super::paired::{pair, BySubject, PairedRow};

/// One estimator's cross-validation over subjects, with monotonicity.
#[derive(Debug, Clone, Serialize)]
pub struct EstimatorRow {
    /// Estimator.
    pub estimator: Kind,
    /// RMSE over subjects.
    pub rmse: MeanSd,
    /// Accuracy (%) over subjects.
    pub accuracy: MeanSd,
    /// Monotonicity of the out-of-fold estimate over subjects.
    pub monotonicity: MeanSd,
    /// Mean training time per fold, s.
    #[serde(with = "crate::format::number::json_f64")]
    pub train_seconds: f64,
}

/// An estimator in the loop trained on the whole calibration trial and
/// scored on it (the closed-loop table's training row), over subjects.
#[derive(Debug, Clone, Serialize)]
pub struct TrainingRow {
    /// Estimator.
    pub estimator: Kind,
    /// RMSE over subjects.
    pub rmse: MeanSd,
    /// Accuracy (%) over subjects.
    pub accuracy: MeanSd,
}

/// One closed-loop trial kind with one estimator in the loop, over
/// subjects.
#[derive(Debug, Clone, Serialize)]
pub struct TrialRow {
    /// Protocol trial id (`fsm_1kmh`, ...).
    pub trial: String,
    /// The estimator in the loop.
    pub estimator: Kind,
    /// Its condition in the scores.
    pub condition: String,
    /// Controller.
    pub controller: String,
    /// Accuracy (%) of the estimate in the loop.
    pub accuracy: MeanSd,
    /// Its RMSE.
    pub rmse: MeanSd,
    /// Transition peak torque rate, mean over the 4 actuated joints, N.m/s.
    pub peak_rate: MeanSd,
    /// Transition RMS torque rate, mean over joints, N.m/s.
    pub rms_rate: MeanSd,
    /// Transition LDLJ, mean over joints.
    pub ldlj: MeanSd,
    /// Interaction force RMS, mean over the 4 cuffs, N.
    pub force_rms: MeanSd,
    /// Interaction force RMS around transitions, mean over cuffs, N.
    pub force_transition: MeanSd,
}

/// A finding the reference reports, and whether ours shows it.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// What the reference shows.
    pub claim: String,
    /// Whether ours shows it.
    pub holds: bool,
    /// Our numbers.
    pub ours: String,
    /// What else the numbers say (empty if nothing).
    pub note: String,
}

impl Check {
    /// The check in one line: ✓ or ✗, the claim, our numbers.
    pub fn line(&self) -> String {
        format!(
            "{} {}: {}",
            if self.holds { "✓" } else { "✗" },
            self.claim,
            self.ours
        )
    }
}

/// One online session over subjects.
///
/// The network's own scores (`settled_*`, `network_assisted_*`, the
/// windowed and cumulative ones) are its running scores against the
/// insoles' φ; where it only observes they are not the controller's. The
/// assisted part's indicators (`assisted_*`, torque rate, forces) score the
/// φ̂ the controller ran on.
#[derive(Debug, Clone, Serialize)]
pub struct OnlineRow {
    /// The session's id.
    pub id: String,
    /// What it is.
    pub about: String,
    /// Not in the reference.
    pub beyond_the_paper: bool,
    /// Treadmill speed, km/h.
    #[serde(with = "crate::format::number::json_f64")]
    pub speed_kmh: f64,
    /// Unassisted part, s.
    #[serde(with = "crate::format::number::json_f64")]
    pub unassisted_s: f64,
    /// Assisted part, s.
    #[serde(with = "crate::format::number::json_f64")]
    pub assisted_s: f64,
    /// Controller of the assisted part.
    pub controller: String,
    /// Where the network started.
    pub start: OnlineStart,
    /// Whether the controller ran on the online network.
    pub drives: bool,
    /// Where the settled averages start, s into the session.
    #[serde(with = "crate::format::number::json_f64")]
    pub after_s: f64,
    /// The network's windowed accuracy (%), averaged from `after_s` on.
    pub settled_accuracy: MeanSd,
    /// Its windowed RMSE, averaged from `after_s` on.
    pub settled_rmse: MeanSd,
    /// The network's windowed accuracy (%), averaged over the assisted part.
    pub network_assisted_accuracy: MeanSd,
    /// Its windowed RMSE, averaged over the assisted part.
    pub network_assisted_rmse: MeanSd,
    /// Accuracy (%) over the last 5 s before assistance starts.
    pub unassisted_windowed_accuracy: MeanSd,
    /// Accuracy (%) over the last 5 s of the session.
    pub assisted_windowed_accuracy: MeanSd,
    /// Cumulative accuracy (%) at the end of the session.
    pub cumulative_accuracy: MeanSd,
    /// Cumulative RMSE at the end of the session.
    pub cumulative_rmse: MeanSd,
    /// The assisted part's phase accuracy (%), of the controller's φ̂.
    pub assisted_accuracy: MeanSd,
    /// Its RMSE.
    pub assisted_rmse: MeanSd,
    /// The assisted part's transition peak torque rate, mean over joints, N.m/s.
    pub peak_rate: MeanSd,
    /// Its cuff force RMS around transitions, mean over cuffs, N.
    pub force_transition: MeanSd,
    /// Its cuff force RMS, mean over cuffs, N.
    pub force_rms: MeanSd,
    /// Training cycles per subject (mean).
    #[serde(with = "crate::format::number::json_f64")]
    pub cycles: f64,
}

/// A session's measures by subject (see [`OnlineRow`]).
#[derive(Debug, Clone, Default)]
pub(super) struct SessionMeasures {
    pub(super) settled_accuracy: BySubject,
    pub(super) settled_rmse: BySubject,
    pub(super) network_assisted_accuracy: BySubject,
    pub(super) network_assisted_rmse: BySubject,
    pub(super) accuracy: BySubject,
    pub(super) rmse: BySubject,
    pub(super) peak_rate: BySubject,
    pub(super) force_transition: BySubject,
    pub(super) force_rms: BySubject,
}

/// The mean ± sd over subjects of values by subject.
pub(super) fn over(v: &BySubject) -> MeanSd {
    MeanSd::of_finite(&v.values().copied().collect::<Vec<_>>())
}

/// What the reproduction found.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The estimator in the loop of the closed-loop trials.
    pub in_the_loop: Kind,
    /// Subjects.
    pub subjects: usize,
    /// Seed.
    pub seed: u64,
    /// Cross-validation per estimator.
    pub estimators: Vec<EstimatorRow>,
    /// Each estimator in the loop on its own training data (the reference's
    /// first).
    pub training: Vec<TrainingRow>,
    /// Closed loop per estimator in the loop (the reference's first) and
    /// trial.
    pub trials: Vec<TrialRow>,
    /// The reference's findings.
    pub checks: Vec<Check>,
    /// The online-training sessions.
    pub online: Vec<OnlineRow>,
    /// Estimators and controllers compared subject by subject.
    pub paired: Vec<PairedRow>,
    /// Figures written (PNG and SVG), or why not.
    pub figures: std::result::Result<Vec<PathBuf>, String>,
    /// The scoring's folder.
    #[serde(skip)]
    pub scores_dir: PathBuf,
    /// The report.
    #[serde(skip)]
    pub report: PathBuf,
}

/// Values of `pi` at (`row`, `column`) by subject, for condition `cond`,
/// each the mean over `rows` when several rows are given.
fn per_subject(scores: &[Score], cond: &str, pi: &str, rows: &[&str], column: &str) -> BySubject {
    let mut by: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    for s in scores {
        if s.condition == cond && s.pi == pi && s.column == column && rows.contains(&s.row.as_str())
        {
            by.entry(s.subject.as_str()).or_default().push(s.value);
        }
    }
    by.into_iter()
        .map(|(s, v)| (s.to_owned(), v.iter().sum::<f64>() / v.len() as f64))
        .collect()
}

const JOINTS: [&str; 4] = ["l_hip", "l_knee", "r_hip", "r_knee"];
const CUFFS: [&str; 4] = ["l_thigh", "l_shin", "r_thigh", "r_shin"];

/// Condition `cond`'s [`super::paired::TRIAL_MEASURES`] by subject.
pub(super) fn trial_measures(cond: &str, scores: &[Score]) -> Vec<BySubject> {
    vec![
        per_subject(scores, cond, pin::PHASE_ACCURACY, &["all"], ""),
        per_subject(scores, cond, pin::PHASE_RMSE, &[""], ""),
        per_subject(
            scores,
            cond,
            pin::TRANSITION_TORQUE_JERK,
            &JOINTS,
            pin::TRANSITION_PEAK_RATE,
        ),
        per_subject(scores, cond, pin::INTERACTION_FORCE, &CUFFS, pin::FORCE_RMS),
    ]
}

/// Trial `i`'s row over subjects with `estimator` in the loop, scored as
/// condition `cond`; `measures` are its [`trial_measures`], the values the
/// paired comparisons take too.
pub(super) fn trial_row(
    protocol: &Protocol,
    i: usize,
    estimator: Kind,
    cond: &str,
    scores: &[Score],
    measures: &[BySubject],
) -> TrialRow {
    let t = &protocol.trials[i];
    let m = |pi: &str, rows: &[&str], col: &str| over(&per_subject(scores, cond, pi, rows, col));
    TrialRow {
        trial: t.id.clone(),
        estimator,
        condition: cond.to_owned(),
        controller: t.controller.clone(),
        accuracy: over(&measures[0]),
        rmse: over(&measures[1]),
        peak_rate: over(&measures[2]),
        rms_rate: m(
            pin::TRANSITION_TORQUE_JERK,
            &JOINTS,
            pin::TRANSITION_RMS_RATE,
        ),
        ldlj: m(pin::TRANSITION_TORQUE_JERK, &JOINTS, pin::TRANSITION_LDLJ),
        force_rms: over(&measures[3]),
        force_transition: m(pin::INTERACTION_FORCE, &CUFFS, pin::FORCE_RMS_TRANSITION),
    }
}

/// Mean over the trials of `controller` of `f`.
fn by_controller(trials: &[TrialRow], controller: &str, f: fn(&TrialRow) -> f64) -> f64 {
    let v: Vec<f64> = trials
        .iter()
        .filter(|t| t.controller == controller)
        .map(f)
        .collect();
    MeanSd::of_finite(&v).mean
}

/// The reference's findings about the estimators and the controllers,
/// with ours; those about an estimator the protocol does not calibrate are
/// left out.
pub(super) fn checks(
    est: &[EstimatorRow],
    trials: &[TrialRow],
    published: Option<&Published>,
    training: &TrainingRow,
) -> Vec<Check> {
    let find = |k: Kind| est.iter().find(|e| e.estimator == k);
    let (Some(lin), Some(mlp), Some(cls)) =
        (find(Kind::Linear), find(Kind::Mlp), find(Kind::MlpClass))
    else {
        return controller_checks(trials, training, published);
    };
    // A classifier's errors are one class step (1) or a left/right swap (2),
    // so at accuracy a its RMSE lies within [√(1−a), 2√(1−a)].
    let cv = published.and_then(|p| p.cross_validation.as_ref());
    let (pub_rmse, pub_acc) = cv
        .and_then(|c| {
            Some((
                *c.rmse.get(&Kind::MlpClass)?,
                *c.accuracy.get(&Kind::MlpClass)?,
            ))
        })
        .unwrap_or((f64::NAN, f64::NAN));
    let pub_max = 2.0 * (1.0 - pub_acc / 100.0).sqrt();
    let mut out = vec![
        Check {
            claim: "classifier accuracy above MLP above linear".into(),
            holds: cls.accuracy.mean > mlp.accuracy.mean && mlp.accuracy.mean > lin.accuracy.mean,
            ours: format!(
                "{:.2} % > {:.2} % > {:.2} %",
                cls.accuracy.mean, mlp.accuracy.mean, lin.accuracy.mean
            ),
            note: String::new(),
        },
        Check {
            claim: "MLP RMSE below linear below classifier".into(),
            holds: mlp.rmse.mean < lin.rmse.mean && lin.rmse.mean < cls.rmse.mean,
            ours: format!(
                "{:.3} < {:.3} < {:.3}",
                mlp.rmse.mean, lin.rmse.mean, cls.rmse.mean
            ),
            note: if pub_rmse > pub_max {
                format!(
                    "the published classifier RMSE ({pub_rmse}) is above the largest any classifier \
                     at its published accuracy can have (every error a left/right swap: \
                     2·√(1 − {:.4}) = {pub_max:.2}), so it was not computed from the same class \
                     decisions as the accuracy; ours is √(1 − accuracy) = {:.3}, i.e. its errors \
                     are one class step, as a classifier of the angles makes them",
                    pub_acc / 100.0,
                    (1.0 - cls.accuracy.mean / 100.0).sqrt()
                )
            } else {
                String::new()
            },
        },
        Check {
            claim: "the MLP more monotonic than the linear fit".into(),
            holds: mlp.monotonicity.mean < lin.monotonicity.mean,
            ours: format!(
                "{:.4} < {:.4}",
                mlp.monotonicity.mean, lin.monotonicity.mean
            ),
            note: if mlp.monotonicity.mean < lin.monotonicity.mean {
                String::new()
            } else {
                "an estimate's non-monotonicity over a transition is about its slope there times the \
                 angle error: the linear fit is shallow everywhere, the MLP ramps from one phase to the \
                 next over the spread of the contact instants, steeply; the published 0.0042 needs an \
                 estimate flat but for a step of a sample or two, i.e. contact instants the angles \
                 predict exactly, which on this testbed makes the networks 91–96 % accurate \
                 (exobench::guide::simulator)"
                    .into()
            },
        },
    ];
    out.extend(controller_checks(trials, training, published));
    out
}

/// The findings about the closed loop: every cell's accuracy against the
/// estimator's training row, each controller's hardest walking as
/// published, and the controllers' smoothness and forces. `trials` are the
/// rows with the reference's estimator in the loop.
fn controller_checks(
    trials: &[TrialRow],
    training: &TrainingRow,
    published: Option<&Published>,
) -> Vec<Check> {
    let mut out = Vec::new();
    if !trials.is_empty() {
        let below = trials
            .iter()
            .filter(|t| t.accuracy.mean < training.accuracy.mean)
            .count();
        let cells: Vec<String> = trials
            .iter()
            .map(|t| format!("{} {:.2}", t.trial, t.accuracy.mean))
            .collect();
        let accs: Vec<f64> = trials.iter().map(|t| t.accuracy.mean).collect();
        let (lo, hi) = accs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        out.push(Check {
            claim: format!(
                "closed-loop accuracy below calibration, cell by cell ({} in the loop against \
                 its training row)",
                training.estimator.name()
            ),
            holds: below == trials.len(),
            ours: format!(
                "{below} of {} cells below {:.2} %: {} %",
                trials.len(),
                training.accuracy.mean,
                cells.join(", ")
            ),
            note: if below == trials.len() {
                String::new()
            } else {
                format!(
                    "the cells lie from {:+.2} to {:+.2} points of the training row, so which side \
                     a cell falls on is the cohort's draw; the reference's lie 4 to 16 points \
                     below, a difference between the calibration and the closed-loop trials this \
                     testbed does not have (exobench::guide::simulator)",
                    lo - training.accuracy.mean,
                    hi - training.accuracy.mean
                )
            },
        });
    }
    // Each controller's hardest walking, where the published table has it
    // for the same estimator.
    let table = published
        .and_then(|p| p.closed_loop.as_ref())
        .filter(|c| c.estimator == training.estimator);
    if let Some(table) = table {
        // Each once, in the order of the trials.
        let mut controllers: Vec<&str> = Vec::new();
        for t in trials {
            if !controllers.contains(&t.controller.as_str()) {
                controllers.push(&t.controller);
            }
        }
        for c in controllers {
            let rows: Vec<&TrialRow> = trials
                .iter()
                .filter(|t| t.controller == c && table.trials.contains_key(&t.trial))
                .collect();
            let lowest = |f: &dyn Fn(&TrialRow) -> f64| {
                rows.iter()
                    .copied()
                    .min_by(|a, b| f(a).total_cmp(&f(b)))
                    .map(|t| t.trial.clone())
            };
            let theirs = lowest(&|t| table.trials[&t.trial].accuracy);
            let ours = lowest(&|t| t.accuracy.mean);
            let (Some(theirs), Some(ours)) = (theirs, ours) else {
                continue;
            };
            let listed: Vec<String> = rows
                .iter()
                .map(|t| format!("{} {:.2}", t.trial, t.accuracy.mean))
                .collect();
            out.push(Check {
                claim: format!(
                    "{c}'s hardest walking is {theirs} (published {:.2} %, the lowest of {c}'s)",
                    table.trials[&theirs].accuracy
                ),
                holds: ours == theirs,
                ours: format!("lowest {ours}: {} %", listed.join(", ")),
                note: if ours == theirs {
                    String::new()
                } else {
                    let a: Vec<f64> = rows.iter().map(|t| t.accuracy.mean).collect();
                    let spread = a.iter().copied().fold(f64::NEG_INFINITY, f64::max)
                        - a.iter().copied().fold(f64::INFINITY, f64::min);
                    format!(
                        "{c}'s cells lie within {spread:.2} points of each other here; what makes \
                         one walking harder in the reference (gait initiation overground, the \
                         wearer's response to a switch) is not modelled (exobench::guide::simulator)"
                    )
                },
            });
        }
    }
    let rate = |c| by_controller(trials, c, |t| t.peak_rate.mean);
    let (f, s, b) = (rate("fsm"), rate("sfsm"), rate("blend"));
    out.push(Check {
        claim: "FSM the highest transition torque rate, Blend the lowest".into(),
        holds: f > s && f > b && b < s,
        ours: format!("peak rate FSM {f:.0}, sFSM {s:.0}, Blend {b:.0} N.m/s"),
        note: if f > s && f > b && b >= s {
            "Blend's weight follows φ̂ sample by sample, and near transitions a steep estimate \
             (an MLP's) jumps by tenths between samples, while sFSM filters its switch"
                .into()
        } else {
            String::new()
        },
    });
    let force = |c| by_controller(trials, c, |t| t.force_rms.mean);
    let (ff, fb) = (force("fsm"), force("blend"));
    out.push(Check {
        claim: "Blend's interaction force below FSM's".into(),
        holds: fb < ff,
        ours: format!("RMS Blend {fb:.1} N < FSM {ff:.1} N"),
        note: String::new(),
    });
    out
}

/// One subject's calibration results: per estimator its CV report and the
/// monotonicity of its out-of-fold estimate, and the traces (the truth, then
/// each estimator's out-of-fold estimate) for the figures.
pub(super) struct SubjectCv {
    pub(super) per_estimator: Vec<(Kind, CvReport, f64)>,
    /// Each estimator in the loop scored on the trial it was trained on.
    pub(super) training: Vec<(Kind, Scores)>,
    pub(super) truth: Vec<f64>,
    pub(super) estimates: Vec<Vec<f64>>,
    pub(super) rate_hz: f64,
}

/// Cohen's d_z of the paired differences a − b: their mean over their sd.
fn d_z(a: &BySubject, b: &BySubject) -> f64 {
    let d: Vec<f64> = a
        .iter()
        .filter_map(|(s, x)| b.get(s).map(|y| x - y))
        .collect();
    let m = MeanSd::of_finite(&d);
    m.mean / m.sd
}

/// The protocol's non-inferiority claim, checked on the paired RMSE and
/// accuracy differences for each margin it gives (see [`NonInferiority`]):
/// `against` better (the signed-rank test at 5 % and the estimate on its
/// side), yet `estimator` within the margin.
pub(super) fn non_inferiority(
    n: &NonInferiority,
    per: &[(Kind, BySubject, BySubject)],
) -> Option<Check> {
    let find = |k: Kind| per.iter().find(|e| e.0 == k);
    let (e, a) = (find(n.estimator)?, find(n.against)?);
    let names = (e.0.name(), a.0.name());
    // (measure, margin, lower is better, the values of each)
    let parts = [
        ("RMSE", n.rmse, true, (&e.1, &a.1)),
        ("accuracy", n.accuracy, false, (&e.2, &a.2)),
    ];
    let (mut better, mut within) = (true, true);
    let (mut margins, mut ours) = (Vec::new(), Vec::new());
    for (measure, margin, lower, (x, y)) in &parts {
        let Some(margin) = margin else { continue };
        let row = pair("", "", (names.0, x), (names.1, y));
        let Some(r) = &row.result else {
            (better, within) = (false, false);
            ours.push(format!("{measure}: {}", crate::stats::compare::TOO_FEW));
            continue;
        };
        // `against` better: the difference on its side, and significant.
        better &= r.test.p < 1.0 - crate::stats::compare::LEVEL
            && (if *lower {
                r.hodges_lehmann > 0.0
            } else {
                r.hodges_lehmann < 0.0
            });
        within &= non_inferior(r, *margin, *lower);
        margins.push(format!(
            "{measure} {} by less than {margin}",
            if *lower { "above" } else { "below" }
        ));
        ours.push(format!(
            "{measure} {:+.3} [{:+.3}, {:+.3}] at {:.1} % (Wilcoxon p {}, d_z {:+.2})",
            r.hodges_lehmann,
            r.ci.low,
            r.ci.high,
            100.0 * r.ci_level,
            fmt_p(r.test.p),
            d_z(x, y)
        ));
    }
    let mut note = Vec::new();
    if !n.reason.is_empty() {
        note.push(format!("the margin: {}", n.reason));
    }
    if !better {
        note.push(format!(
            "{} is not significantly better on every measure with a margin",
            names.1
        ));
    }
    if !within {
        note.push(
            "an end of the interval passes its margin: these subjects do not rule out a larger \
             deficit"
                .to_owned(),
        );
    }
    Some(Check {
        claim: format!(
            "{} (the signed-rank test over subjects, then non-inferiority: {})",
            n.claim,
            margins.join(", ")
        ),
        holds: better && within,
        ours: format!(
            "{} − {}, Hodges–Lehmann over subjects: {}",
            names.0,
            names.1,
            ours.join("; ")
        ),
        note: note.join("; "),
    })
}

/// The reference's findings about its online session: the network's
/// windowed accuracy after the first seconds above every off-line
/// closed-loop cell, and its RMSE above theirs (`trials`: the reference
/// estimator's rows).
pub(super) fn online_checks(
    online: &[OnlineRow],
    trials: &[TrialRow],
    published: Option<&Published>,
) -> Vec<Check> {
    let Some(p) = published.and_then(|p| p.online.as_ref()) else {
        return Vec::new();
    };
    let Some(row) = online.iter().find(|o| o.id == p.session) else {
        return Vec::new();
    };
    let Some(best) = trials
        .iter()
        .max_by(|a, b| a.accuracy.mean.total_cmp(&b.accuracy.mean))
    else {
        return Vec::new();
    };
    let offline_rmse =
        MeanSd::of_finite(&trials.iter().map(|t| t.rmse.mean).collect::<Vec<_>>()).mean;
    let acc = &row.settled_accuracy;
    let rmse = &row.settled_rmse;
    vec![
        Check {
            claim: format!(
                "online accuracy above off-line: the network's windowed accuracy averaged from {} s \
                 on (published {} %) above every closed-loop cell (published at most {} %)",
                p.after_s, p.windowed_accuracy, p.offline_accuracy_at_most
            ),
            holds: acc.mean > best.accuracy.mean,
            ours: format!(
                "{:.2} ± {:.2} % (session `{}`) against the highest cell, {} {:.2} %",
                acc.mean, acc.sd, row.id, best.trial, best.accuracy.mean
            ),
            note: if acc.mean > best.accuracy.mean {
                String::new()
            } else {
                format!(
                    "{} training cycles of one sequential epoch each do not bring the network to \
                     the off-line fits here, and on this testbed no estimator of the six angles \
                     passes about 88 %, so a network of the last 20 s has nothing to gain on them \
                     (exobench::guide::simulator)",
                    row.cycles
                )
            },
        },
        Check {
            claim: "online RMSE above off-line (\"slightly larger than the one obtained off-line\")"
                .into(),
            holds: rmse.mean > offline_rmse,
            ours: format!(
                "{:.3} ± {:.3} against {offline_rmse:.3}, the closed-loop cells' mean",
                rmse.mean, rmse.sd
            ),
            note: String::new(),
        },
    ]
}
