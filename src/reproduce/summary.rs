//! What a reproduction found: its rows over subjects, and the reference's
//! findings checked against them.

use std::path::PathBuf;

use serde::Serialize;

use crate::config::protocol::{NonInferiority, OnlineStart, Protocol, Published};
use crate::estimate::cv::{CvReport, Scores};
use crate::estimate::Kind;
use crate::names::{pi as pin, ACTUATED_JOINTS, CUFFS};
use crate::pi::aggregate::Score;
use crate::stats::compare::{fmt_p, non_inferior};
use crate::stats::MeanSd;

use super::by_subject::{over, per_subject, BySubject, TrialMeasures};
use super::findings::{fill, findings, Texts};
use super::paired::{pair, PairedRow};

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
    /// On how many seeds of the shipped summary over seeds it holds, where
    /// that summary is of this configuration.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seeds: Option<super::SeedTally>,
}

impl Check {
    /// The check in one line: ✓ or ✗, the claim, our numbers; then, where
    /// the shipped summary over seeds applies, on how many it holds. A check
    /// that holds here and not on every seed is marked seed-dependent.
    pub fn line(&self) -> String {
        let mark = match (self.holds, self.seeds) {
            (true, Some(t)) if t.holds_on < t.of => "✓ seed-dependent:",
            (true, _) => "✓",
            (false, _) => "✗",
        };
        let over = self.seeds.map_or(String::new(), |t| {
            format!(" [holds on {} of {} seeds]", t.holds_on, t.of)
        });
        format!("{mark} {}: {}{over}", self.claim, self.ours)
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
    /// Figures written, or why not.
    pub figures: std::result::Result<Vec<Drawn>, String>,
    /// The scoring's folder.
    #[serde(skip)]
    pub scores_dir: PathBuf,
    /// The report.
    #[serde(skip)]
    pub report: PathBuf,
    /// Where the time went, per stage (not in `summary.json`: it is no
    /// result).
    #[serde(skip)]
    pub stages: Vec<super::StageTime>,
}

/// Trial `i`'s row over subjects with `estimator` in the loop, scored as
/// condition `cond`; `measures` are its [`TrialMeasures`], the values the
/// paired comparisons take too.
pub(super) fn trial_row(
    protocol: &Protocol,
    i: usize,
    estimator: Kind,
    cond: &str,
    scores: &[Score],
    measures: &TrialMeasures,
) -> TrialRow {
    let t = &protocol.trials[i];
    let m = |pi: &str, rows: &[&str], col: &str| over(&per_subject(scores, cond, pi, rows, col));
    TrialRow {
        trial: t.id.clone(),
        estimator,
        condition: cond.to_owned(),
        controller: t.controller.clone(),
        accuracy: over(&measures.accuracy),
        rmse: over(&measures.rmse),
        peak_rate: over(&measures.peak_rate),
        rms_rate: m(
            pin::TRANSITION_TORQUE_JERK,
            &ACTUATED_JOINTS,
            pin::TRANSITION_RMS_RATE,
        ),
        ldlj: m(
            pin::TRANSITION_TORQUE_JERK,
            &ACTUATED_JOINTS,
            pin::TRANSITION_LDLJ,
        ),
        force_rms: over(&measures.force_rms),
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

/// A finding's check from its texts, filled with `values`: whether it
/// holds, and whether its note applies.
fn check(t: &Texts, holds: bool, noted: bool, values: &[(&str, &str)]) -> Check {
    Check {
        claim: fill(&t.claim, values),
        holds,
        ours: fill(&t.ours, values),
        note: if noted {
            fill(&t.note, values)
        } else {
            String::new()
        },
        seeds: None,
    }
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
    let f = findings();
    let (a, r, m) = (
        |e: &EstimatorRow| format!("{:.2}", e.accuracy.mean),
        |e: &EstimatorRow| format!("{:.3}", e.rmse.mean),
        |e: &EstimatorRow| format!("{:.4}", e.monotonicity.mean),
    );
    let monotonic = mlp.monotonicity.mean < lin.monotonicity.mean;
    let mut out = vec![
        check(
            &f.accuracy_order,
            cls.accuracy.mean > mlp.accuracy.mean && mlp.accuracy.mean > lin.accuracy.mean,
            false,
            &[("cls", &a(cls)), ("mlp", &a(mlp)), ("lin", &a(lin))],
        ),
        check(
            &f.rmse_order,
            mlp.rmse.mean < lin.rmse.mean && lin.rmse.mean < cls.rmse.mean,
            pub_rmse > pub_max,
            &[
                ("mlp", &r(mlp)),
                ("lin", &r(lin)),
                ("cls", &r(cls)),
                ("pub_rmse", &pub_rmse.to_string()),
                ("pub_acc", &format!("{:.4}", pub_acc / 100.0)),
                ("pub_max", &format!("{pub_max:.2}")),
                (
                    "ours",
                    &format!("{:.3}", (1.0 - cls.accuracy.mean / 100.0).sqrt()),
                ),
            ],
        ),
        check(
            &f.monotonicity,
            monotonic,
            !monotonic,
            &[("mlp", &m(mlp)), ("lin", &m(lin))],
        ),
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
    let f = findings();
    let mut out = Vec::new();
    if !trials.is_empty() {
        let below = trials
            .iter()
            .filter(|t| t.accuracy.mean < training.accuracy.mean)
            .count();
        let (lo, hi) = trials
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
                (a.min(t.accuracy.mean), b.max(t.accuracy.mean))
            });
        out.push(check(
            &f.below_calibration,
            below == trials.len(),
            below != trials.len(),
            &[
                ("estimator", training.estimator.name()),
                ("below", &below.to_string()),
                ("cells", &trials.len().to_string()),
                ("training", &format!("{:.2}", training.accuracy.mean)),
                ("list", &accuracies(trials.iter())),
                ("lo", &format!("{:+.2}", lo - training.accuracy.mean)),
                ("hi", &format!("{:+.2}", hi - training.accuracy.mean)),
            ],
        ));
    }
    out.extend(hardest_walking(trials, training, published));
    let rate = |c| by_controller(trials, c, |t| t.peak_rate.mean);
    let (fsm, sfsm, blend) = (rate("fsm"), rate("sfsm"), rate("blend"));
    out.push(check(
        &f.torque_rate_order,
        fsm > sfsm && fsm > blend && blend < sfsm,
        fsm > sfsm && fsm > blend && blend >= sfsm,
        &[
            ("fsm", &format!("{fsm:.0}")),
            ("sfsm", &format!("{sfsm:.0}")),
            ("blend", &format!("{blend:.0}")),
        ],
    ));
    let force = |c| by_controller(trials, c, |t| t.force_rms.mean);
    let (ff, fb) = (force("fsm"), force("blend"));
    out.push(check(
        &f.blend_force,
        fb < ff,
        false,
        &[("blend", &format!("{fb:.1}")), ("fsm", &format!("{ff:.1}"))],
    ));
    out
}

/// Trials and their accuracies, `trial 12.34, …`.
fn accuracies<'a>(rows: impl Iterator<Item = &'a TrialRow>) -> String {
    let cells: Vec<String> = rows
        .map(|t| format!("{} {:.2}", t.trial, t.accuracy.mean))
        .collect();
    cells.join(", ")
}

/// Each controller's hardest walking, where the published table has it
/// for the same estimator, in the order of the trials.
fn hardest_walking(
    trials: &[TrialRow],
    training: &TrainingRow,
    published: Option<&Published>,
) -> Vec<Check> {
    let Some(table) = published
        .and_then(|p| p.closed_loop.as_ref())
        .filter(|c| c.estimator == training.estimator)
    else {
        return Vec::new();
    };
    let mut controllers: Vec<&str> = Vec::new();
    for t in trials {
        if !controllers.contains(&t.controller.as_str()) {
            controllers.push(&t.controller);
        }
    }
    let mut out = Vec::new();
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
        let a: Vec<f64> = rows.iter().map(|t| t.accuracy.mean).collect();
        let spread = a.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - a.iter().copied().fold(f64::INFINITY, f64::min);
        out.push(check(
            &findings().hardest_walking,
            ours == theirs,
            ours != theirs,
            &[
                ("controller", c),
                (
                    "published",
                    &format!("{:.2}", table.trials[&theirs].accuracy),
                ),
                ("theirs", &theirs),
                ("ours", &ours),
                ("list", &accuracies(rows.iter().copied())),
                ("spread", &format!("{spread:.2}")),
            ],
        ));
    }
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
    let t = &findings().non_inferiority;
    for (measure, margin, lower, (x, y)) in &parts {
        let Some(margin) = margin else { continue };
        let row = pair("", "", (names.0, x), (names.1, y));
        let Some(r) = &row.result else {
            (better, within) = (false, false);
            let too_few = crate::stats::compare::TOO_FEW;
            ours.push(fill(
                &t.too_few,
                &[("measure", measure), ("too_few", too_few)],
            ));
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
        let side = if *lower { "above" } else { "below" };
        margins.push(fill(
            &t.margin,
            &[
                ("measure", measure),
                ("side", side),
                ("margin", &margin.to_string()),
            ],
        ));
        ours.push(fill(
            &t.measure,
            &[
                ("measure", measure),
                ("hl", &format!("{:+.3}", r.hodges_lehmann)),
                ("low", &format!("{:+.3}", r.ci.low)),
                ("high", &format!("{:+.3}", r.ci.high)),
                ("level", &format!("{:.1}", 100.0 * r.ci_level)),
                ("p", &fmt_p(r.test.p)),
                ("d_z", &format!("{:+.2}", d_z(x, y))),
            ],
        ));
    }
    let mut note = Vec::new();
    if !n.reason.is_empty() {
        note.push(fill(&t.reason, &[("reason", &n.reason)]));
    }
    if !better {
        note.push(fill(&t.not_better, &[("against", names.1)]));
    }
    if !within {
        note.push(t.wide.clone());
    }
    let values = [
        ("claim", n.claim.as_str()),
        ("margins", &margins.join(", ")),
        ("estimator", names.0),
        ("against", names.1),
        ("measures", &ours.join("; ")),
    ];
    Some(Check {
        claim: fill(&t.claim, &values),
        holds: better && within,
        ours: fill(&t.ours, &values),
        note: note.join("; "),
        seeds: None,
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
    let f = findings();
    let above = acc.mean > best.accuracy.mean;
    vec![
        check(
            &f.online_accuracy,
            above,
            !above,
            &[
                ("after_s", &p.after_s.to_string()),
                ("published", &p.windowed_accuracy.to_string()),
                ("offline", &p.offline_accuracy_at_most.to_string()),
                ("mean", &format!("{:.2}", acc.mean)),
                ("sd", &format!("{:.2}", acc.sd)),
                ("session", &row.id),
                ("trial", &best.trial),
                ("best", &format!("{:.2}", best.accuracy.mean)),
                ("cycles", &row.cycles.to_string()),
            ],
        ),
        check(
            &f.online_rmse,
            rmse.mean > offline_rmse,
            false,
            &[
                ("mean", &format!("{:.3}", rmse.mean)),
                ("sd", &format!("{:.3}", rmse.sd)),
                ("offline", &format!("{offline_rmse:.3}")),
            ],
        ),
    ]
}

/// A figure of the report: its files and its words.
#[derive(Debug, Clone, Serialize)]
pub struct Drawn {
    /// The PNG, then the SVG.
    pub files: Vec<PathBuf>,
    /// Its title.
    pub title: String,
    /// What it shows, in words (its alt text).
    pub desc: String,
}
