//! What a reproduction found: its rows over subjects, and the reference's
//! findings checked against them.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Serialize;

use crate::estimate::cv::CvReport;
use crate::estimate::Kind;
use crate::names::pi as pin;
use crate::pi::aggregate::Score;
use crate::protocol::{NonInferiority, OnlineSession, Protocol, Published};
use crate::sim::cohort::id2;
use crate::sim::session::{OnlinePoint, OnlineTrace};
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

/// One closed-loop trial kind over subjects.
#[derive(Debug, Clone, Serialize)]
pub struct TrialRow {
    /// Protocol trial id (`fsm_1kmh`, ...).
    pub trial: String,
    /// Controller.
    pub controller: String,
    /// Accuracy (%) of the MLP's estimate in the loop.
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

/// The online-training session over subjects: the running scores at the
/// end of the unassisted part and at the end of the session.
#[derive(Debug, Clone, Serialize)]
pub struct OnlineRow {
    /// The session's settings.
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
    /// Accuracy (%) over the last 5 s before assistance starts.
    pub unassisted_windowed_accuracy: MeanSd,
    /// Accuracy (%) over the last 5 s of the session.
    pub assisted_windowed_accuracy: MeanSd,
    /// Cumulative accuracy (%) at the end of the session.
    pub cumulative_accuracy: MeanSd,
    /// RMSE over the last 5 s before assistance starts.
    pub unassisted_windowed_rmse: MeanSd,
    /// RMSE over the last 5 s of the session.
    pub assisted_windowed_rmse: MeanSd,
    /// Cumulative RMSE at the end of the session.
    pub cumulative_rmse: MeanSd,
    /// Training cycles per subject (mean).
    #[serde(with = "crate::format::number::json_f64")]
    pub cycles: f64,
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
    /// Closed loop per trial.
    pub trials: Vec<TrialRow>,
    /// The reference's findings.
    pub checks: Vec<Check>,
    /// The online-training session, if the protocol has one.
    pub online: Option<OnlineRow>,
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

pub(super) fn online_row(o: &OnlineSession, traces: &[OnlineTrace]) -> OnlineRow {
    // The last point of the unassisted part, and the session's last.
    let before = |t: &OnlineTrace| {
        t.points
            .iter()
            .rev()
            .find(|p| !p.assisted)
            .or(t.points.first())
            .copied()
    };
    let last = |t: &OnlineTrace| t.points.last().copied();
    let over = |pick: &dyn Fn(&OnlineTrace) -> Option<OnlinePoint>, f: fn(&OnlinePoint) -> f64| {
        MeanSd::of_finite(
            &traces
                .iter()
                .filter_map(|t| pick(t).map(|p| f(&p)))
                .collect::<Vec<_>>(),
        )
    };
    OnlineRow {
        speed_kmh: o.speed_kmh,
        unassisted_s: o.unassisted_s,
        assisted_s: o.assisted_s,
        controller: o.controller.clone(),
        unassisted_windowed_accuracy: over(&before, |p| 100.0 * p.windowed_accuracy),
        assisted_windowed_accuracy: over(&last, |p| 100.0 * p.windowed_accuracy),
        cumulative_accuracy: over(&last, |p| 100.0 * p.cumulative_accuracy),
        unassisted_windowed_rmse: over(&before, |p| p.windowed_rmse),
        assisted_windowed_rmse: over(&last, |p| p.windowed_rmse),
        cumulative_rmse: over(&last, |p| p.cumulative_rmse),
        cycles: traces.iter().map(|t| t.cycles as f64).sum::<f64>() / traces.len() as f64,
    }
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

/// Trial `i`'s [`super::paired::TRIAL_MEASURES`] by subject.
pub(super) fn trial_measures(i: usize, scores: &[Score]) -> Vec<BySubject> {
    let cond = id2(i as u32 + 1);
    vec![
        per_subject(scores, &cond, pin::PHASE_ACCURACY, &["all"], ""),
        per_subject(scores, &cond, pin::PHASE_RMSE, &[""], ""),
        per_subject(
            scores,
            &cond,
            pin::TRANSITION_TORQUE_JERK,
            &JOINTS,
            "transition_peak_rate",
        ),
        per_subject(scores, &cond, pin::INTERACTION_FORCE, &CUFFS, "rms"),
    ]
}

/// Trial `i`'s row over subjects; `measures` are its
/// [`trial_measures`], the values the paired comparisons take too.
pub(super) fn trial_row(
    protocol: &Protocol,
    i: usize,
    scores: &[Score],
    measures: &[BySubject],
) -> TrialRow {
    let t = &protocol.trials[i];
    let cond = id2(i as u32 + 1);
    let over = |v: &BySubject| MeanSd::of_finite(&v.values().copied().collect::<Vec<_>>());
    let m = |pi: &str, rows: &[&str], col: &str| over(&per_subject(scores, &cond, pi, rows, col));
    TrialRow {
        trial: t.id.clone(),
        controller: t.controller.clone(),
        accuracy: over(&measures[0]),
        rmse: over(&measures[1]),
        peak_rate: over(&measures[2]),
        rms_rate: m(pin::TRANSITION_TORQUE_JERK, &JOINTS, "transition_rms_rate"),
        ldlj: m(pin::TRANSITION_TORQUE_JERK, &JOINTS, "transition_ldlj"),
        force_rms: over(&measures[3]),
        force_transition: m(pin::INTERACTION_FORCE, &CUFFS, "rms_transition"),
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
    in_loop: Kind,
) -> Vec<Check> {
    let find = |k: Kind| est.iter().find(|e| e.estimator == k);
    let looped = find(in_loop);
    let (Some(lin), Some(mlp), Some(cls)) =
        (find(Kind::Linear), find(Kind::Mlp), find(Kind::MlpClass))
    else {
        return controller_checks(trials, looped);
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
    out.extend(controller_checks(trials, looped));
    out
}

/// The findings about the closed loop: accuracy against calibration (with
/// the estimator in the loop, when it was cross-validated) and the
/// controllers' smoothness and forces.
fn controller_checks(trials: &[TrialRow], in_loop: Option<&EstimatorRow>) -> Vec<Check> {
    let mut out = Vec::new();
    let closed_acc =
        MeanSd::of_finite(&trials.iter().map(|t| t.accuracy.mean).collect::<Vec<_>>()).mean;
    if let Some(mlp) = in_loop {
        out.push(Check {
            claim: format!(
                "accuracy lower in closed loop than in calibration ({})",
                mlp.estimator.name()
            ),
            holds: closed_acc < mlp.accuracy.mean,
            ours: format!("{closed_acc:.2} % < {:.2} %", mlp.accuracy.mean),
            note: String::new(),
        });
    }
    let rate = |c| by_controller(trials, c, |t| t.peak_rate.mean);
    let (f, s, b) = (rate("fsm"), rate("sfsm"), rate("blend"));
    out.push(Check {
        claim: "FSM the highest transition torque rate, Blend the lowest".into(),
        holds: f > s && f > b && b < s,
        ours: format!("peak rate FSM {f:.0}, sFSM {s:.0}, Blend {b:.0} N.m/s"),
        note: if f > s && f > b && b >= s {
            "Blend's weight follows φ̂ sample by sample, and near transitions the MLP's φ̂ in the \
             loop jumps by tenths between samples (its steep ramp, the angle error and the \
             assisted gait's deflections), while sFSM filters its switch"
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
    pub(super) truth: Vec<f64>,
    pub(super) estimates: Vec<Vec<f64>>,
    pub(super) rate_hz: f64,
}

/// The protocol's non-inferiority claim, checked on the paired RMSE and
/// accuracy differences for each margin it gives (see [`NonInferiority`]).
pub(super) fn non_inferiority(
    n: &NonInferiority,
    per: &[(Kind, BySubject, BySubject)],
) -> Option<Check> {
    let find = |k: Kind| per.iter().find(|e| e.0 == k);
    let (e, a) = (find(n.estimator)?, find(n.against)?);
    let names = (e.0.name(), a.0.name());
    // (measure, margin, lower is better, the comparison)
    let parts = [
        (
            "RMSE",
            n.rmse,
            true,
            pair("", "", (names.0, &e.1), (names.1, &a.1)),
        ),
        (
            "accuracy",
            n.accuracy,
            false,
            pair("", "", (names.0, &e.2), (names.1, &a.2)),
        ),
    ];
    let mut holds = true;
    let (mut margins, mut ours) = (Vec::new(), Vec::new());
    for (measure, margin, lower, row) in &parts {
        let Some(margin) = margin else { continue };
        let Some(r) = &row.result else {
            holds = false;
            ours.push(format!("{measure}: {}", crate::stats::compare::TOO_FEW));
            continue;
        };
        holds &= non_inferior(r, *margin, *lower);
        margins.push(format!(
            "{measure} {} by less than {margin}",
            if *lower { "above" } else { "below" }
        ));
        ours.push(format!(
            "{measure} {:+.3} [{:+.3}, {:+.3}] at {:.1} % (Wilcoxon p {})",
            r.hodges_lehmann,
            r.ci.low,
            r.ci.high,
            100.0 * r.ci_level,
            fmt_p(r.test.p)
        ));
    }
    Some(Check {
        claim: format!("{} (non-inferiority: {})", n.claim, margins.join(", ")),
        holds,
        ours: format!(
            "{} − {}, Hodges–Lehmann over subjects: {}",
            names.0,
            names.1,
            ours.join("; ")
        ),
        note: if holds {
            String::new()
        } else {
            "an end of the interval passes its margin: these subjects do not rule out a larger \
             deficit"
                .into()
        },
    })
}
