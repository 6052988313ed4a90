//! The protocol's online-training sessions: each walked per subject, its
//! assisted part scored live by the same indicators as the trials, and its
//! rows over subjects, with the paired comparisons a session asks for.

use std::collections::BTreeMap;

use super::by_subject::{over, TrialMeasures};
use super::paired::{adjust, pair, PairedRow};
use super::summary::{OnlineRow, SessionMeasures};
use super::Ctx;
use crate::config::pi_definition::Definition;
use crate::config::protocol::{
    ControllerKind, ControllerParams, OnlineSession, OnlineStart, Protocol, Published,
    SpeedProfile, Terrain,
};
use crate::error::Result;
use crate::estimate::online::OnlineNet;
use crate::estimate::{AnyModel, Kind, ModelPhaseSource};
use crate::names::pi as pin;
use crate::pi::live::LiveScorer;
use crate::pi::PiValue;
use crate::sim::subject::Subject;
use crate::simulate::cohort::id2;
use crate::simulate::session::{OnlinePoint, OnlineRun, OnlineTrace, TrialSpec};
use crate::stats::MeanSd;
use crate::tick::Backpressure;

/// One subject's walk of one session.
pub(super) struct SessionResult {
    /// The online network's running scores.
    pub(super) trace: OnlineTrace,
    /// Every trial indicator over the assisted part.
    pub(super) assisted: BTreeMap<String, PiValue>,
}

/// Walks session `o` (the protocol's `index`th) for `subject`: the network starts from small random
/// weights or the subject's calibration MLP (`models`, in the order of
/// `kinds`), and either drives the controller or only observes it running
/// on the reference's estimator in the loop (`models[0]`).
pub(super) fn online_session(
    ctx: &Ctx<'_>,
    subject: &Subject,
    index: usize,
    o: &OnlineSession,
    kinds: &[Kind],
    models: &[AnyModel],
    defs: &BTreeMap<String, Definition>,
) -> Result<SessionResult> {
    let initial = match o.start {
        OnlineStart::Random => None,
        OnlineStart::Calibration => kinds.iter().zip(models).find_map(|(k, m)| match (k, m) {
            (Kind::Mlp, AnyModel::Mlp(m)) => Some(OnlineNet::from(&m.0)),
            _ => None,
        }),
    };
    let spec = TrialSpec {
        sim: ctx.sim,
        testbed: ctx.testbed,
        subject,
        profile: SpeedProfile::treadmill(
            &[o.speed_kmh],
            o.unassisted_s + o.assisted_s,
            ctx.protocol.ramp_s,
        ),
        params: ControllerParams::of(ControllerKind::None),
        // Each session its own stream after the trials'.
        stream: (ctx.protocol.trials.len() + 1 + index) as u64,
    };
    let assist = ctx
        .protocol
        .controllers
        .get(&o.controller)
        .copied()
        .unwrap_or_else(|| ControllerParams::of(ControllerKind::None));
    let observe: Option<Box<dyn crate::tick::PhaseSource + Send>> = match (o.drives, models.first())
    {
        (false, Some(m)) => Some(Box::new(ModelPhaseSource(m.clone()))),
        _ => None,
    };
    let run = OnlineRun {
        params: o.training.clone(),
        initial,
        unassisted_s: o.unassisted_s,
        assist,
        observe,
    };
    // Blocking: a simulated session waits for its scorer, so nothing is dropped.
    let mut scorer = LiveScorer::start(defs, f64::INFINITY, Backpressure::Block)?;
    let trace = spec.run_online(run, &mut scorer)?;
    Ok(SessionResult {
        trace,
        assisted: scorer.finish(),
    })
}

/// The mean of `pi`'s values at rows `rows` (all rows when empty) and
/// column `column`.
fn value_of(values: &BTreeMap<String, PiValue>, pi: &str, rows: &[&str], column: &str) -> f64 {
    let Some(v) = values.get(pi) else {
        return f64::NAN;
    };
    let cells: Vec<f64> = crate::pi::engine::flatten(v)
        .into_iter()
        .filter(|(r, c, _)| (rows.is_empty() || rows.contains(&r.as_str())) && c == column)
        .map(|x| x.2)
        .collect();
    MeanSd::of_finite(&cells).mean
}

/// The online network's windowed scores averaged over the points from
/// `after_s` on at which it had estimated: (accuracy %, RMSE).
fn settled(t: &OnlineTrace, after_s: f64, assisted_only: bool) -> (f64, f64) {
    let p: Vec<_> = t
        .points
        .iter()
        .filter(|p| p.scored && p.time >= after_s && (p.assisted || !assisted_only))
        .collect();
    if p.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = p.len() as f64;
    (
        100.0 * p.iter().map(|p| p.windowed_accuracy).sum::<f64>() / n,
        p.iter().map(|p| p.windowed_rmse).sum::<f64>() / n,
    )
}

/// The rows over subjects of every session, and the paired comparisons:
/// a session against the one it names (`against`), over the assisted part,
/// and the published session's online network against the off-line
/// closed-loop trial of the same controller and speed (`reference`, the
/// reference estimator's measures of `closed`, by subject).
pub(super) fn online_rows(
    protocol: &Protocol,
    sessions: &[Vec<SessionResult>],
    closed: &[usize],
    reference: &[TrialMeasures],
    published: Option<&Published>,
) -> (Vec<OnlineRow>, Vec<PairedRow>) {
    let after_s = published
        .and_then(|p| p.online.as_ref())
        .map_or(0.0, |o| o.after_s);
    let measures: Vec<SessionMeasures> = sessions
        .iter()
        .map(|per| session_measures(per, after_s))
        .collect();
    let rows: Vec<OnlineRow> = protocol
        .online
        .iter()
        .zip(sessions)
        .zip(&measures)
        .map(|((o, per), m)| OnlineRow::new(o, per, m, after_s))
        .collect();
    let mut paired = against_named(protocol, &measures);
    if let Some(p) = published.and_then(|p| p.online.as_ref()) {
        paired.extend(against_offline(
            protocol, closed, reference, &measures, &p.session,
        ));
    }
    (rows, paired)
}

/// One session's measures by subject.
fn session_measures(per: &[SessionResult], after_s: f64) -> SessionMeasures {
    let mut m = SessionMeasures::default();
    for (k, r) in per.iter().enumerate() {
        let id = id2(k as u32 + 1);
        let (acc, rmse) = settled(&r.trace, after_s, false);
        m.settled_accuracy.insert(id.clone(), acc);
        m.settled_rmse.insert(id.clone(), rmse);
        let (acc, rmse) = settled(&r.trace, after_s, true);
        m.network_assisted_accuracy.insert(id.clone(), acc);
        m.network_assisted_rmse.insert(id.clone(), rmse);
        let v = &r.assisted;
        let joints = &crate::names::ACTUATED_JOINTS;
        let cuffs = &crate::names::CUFFS;
        m.accuracy
            .insert(id.clone(), value_of(v, pin::PHASE_ACCURACY, &["all"], ""));
        m.rmse
            .insert(id.clone(), value_of(v, pin::PHASE_RMSE, &[], ""));
        m.peak_rate.insert(
            id.clone(),
            value_of(
                v,
                pin::TRANSITION_TORQUE_JERK,
                joints,
                pin::TRANSITION_PEAK_RATE,
            ),
        );
        m.force_transition.insert(
            id.clone(),
            value_of(v, pin::INTERACTION_FORCE, cuffs, pin::FORCE_RMS_TRANSITION),
        );
        m.force_rms.insert(
            id,
            value_of(v, pin::INTERACTION_FORCE, cuffs, pin::FORCE_RMS),
        );
    }
    m
}

/// Each session against the one it names, over the assisted part.
fn against_named(protocol: &Protocol, measures: &[SessionMeasures]) -> Vec<PairedRow> {
    let mut paired = Vec::new();
    for (k, o) in protocol.online.iter().enumerate() {
        let Some(against) = &o.against else { continue };
        let Some(b) = protocol.online.iter().position(|s| &s.id == against) else {
            continue;
        };
        let table = format!(
            "online training, assisted part: {} against {}",
            o.id, against
        );
        let (ma, mb) = (&measures[k], &measures[b]);
        let mut rows: Vec<PairedRow> = [
            ("accuracy (%)", &ma.accuracy, &mb.accuracy),
            ("RMSE", &ma.rmse, &mb.rmse),
            (
                "peak transition torque rate (N.m/s)",
                &ma.peak_rate,
                &mb.peak_rate,
            ),
            (
                "cuff force RMS around transitions (N)",
                &ma.force_transition,
                &mb.force_transition,
            ),
            ("cuff force RMS (N)", &ma.force_rms, &mb.force_rms),
        ]
        .into_iter()
        .map(|(measure, x, y)| pair(&table, measure, (&o.id, x), (against, y)))
        .collect();
        adjust(&mut rows);
        paired.extend(rows);
    }
    paired
}

/// The published session's network against the off-line estimator in the
/// loop of the same walking.
fn against_offline(
    protocol: &Protocol,
    closed: &[usize],
    reference: &[TrialMeasures],
    measures: &[SessionMeasures],
    session: &str,
) -> Vec<PairedRow> {
    let Some(k) = protocol.online.iter().position(|s| s.id == session) else {
        return Vec::new();
    };
    let o = &protocol.online[k];
    let same = closed.iter().position(|&i| {
        let t = &protocol.trials[i];
        t.controller == o.controller
            && t.terrain == Terrain::Treadmill
            && t.speeds_kmh == [o.speed_kmh]
    });
    let Some(j) = same else {
        return Vec::new();
    };
    let table = format!(
        "online network ({}, assisted part) against the off-line {} in the loop",
        o.id,
        protocol.calibration.in_the_loop.name()
    );
    let id = &protocol.trials[closed[j]].id;
    let mut rows = vec![
        pair(
            &table,
            "accuracy (%)",
            (&o.id, &measures[k].network_assisted_accuracy),
            (id, &reference[j].accuracy),
        ),
        pair(
            &table,
            "RMSE",
            (&o.id, &measures[k].network_assisted_rmse),
            (id, &reference[j].rmse),
        ),
    ];
    adjust(&mut rows);
    rows
}

impl OnlineRow {
    fn new(
        o: &OnlineSession,
        per: &[SessionResult],
        m: &SessionMeasures,
        after_s: f64,
    ) -> OnlineRow {
        let traces: Vec<&OnlineTrace> = per.iter().map(|r| &r.trace).collect();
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
        let of = |pick: &dyn Fn(&OnlineTrace) -> Option<OnlinePoint>,
                  f: fn(&OnlinePoint) -> f64| {
            MeanSd::of_finite(
                &traces
                    .iter()
                    .filter_map(|t| pick(t).filter(|p| p.scored).map(|p| f(&p)))
                    .collect::<Vec<_>>(),
            )
        };
        OnlineRow {
            id: o.id.clone(),
            about: o.about.clone(),
            beyond_the_paper: o.beyond_the_paper,
            speed_kmh: o.speed_kmh,
            unassisted_s: o.unassisted_s,
            assisted_s: o.assisted_s,
            controller: o.controller.clone(),
            start: o.start,
            drives: o.drives,
            after_s,
            settled_accuracy: over(&m.settled_accuracy),
            settled_rmse: over(&m.settled_rmse),
            network_assisted_accuracy: over(&m.network_assisted_accuracy),
            network_assisted_rmse: over(&m.network_assisted_rmse),
            unassisted_windowed_accuracy: of(&before, |p| 100.0 * p.windowed_accuracy),
            assisted_windowed_accuracy: of(&last, |p| 100.0 * p.windowed_accuracy),
            cumulative_accuracy: of(&last, |p| 100.0 * p.cumulative_accuracy),
            cumulative_rmse: of(&last, |p| p.cumulative_rmse),
            assisted_accuracy: over(&m.accuracy),
            assisted_rmse: over(&m.rmse),
            peak_rate: over(&m.peak_rate),
            force_transition: over(&m.force_transition),
            force_rms: over(&m.force_rms),
            cycles: traces.iter().map(|t| t.cycles as f64).sum::<f64>()
                / traces.len().max(1) as f64,
        }
    }
}
