//! `exobench reproduce`: the reference experiment end to end on the
//! embedded default, every stage in its place.
//!
//! Per subject of the virtual cohort (subjects in parallel):
//! 1. the unassisted calibration trial is simulated through the driver and
//!    recorded (`raw/`, MCAP), then ingested (`standardized/`);
//! 2. the three estimators are cross-validated on it (5 contiguous folds),
//!    with out-of-fold estimates kept for monotonicity, and the MLP is
//!    trained on all of it (`models/`);
//! 3. the closed-loop trials of the protocol are simulated with that MLP as
//!    the phase source of every controller (FSM and sFSM switch on its
//!    class, Blend weighs by its φ̂), recorded and ingested.
//!
//! Then every standardized run is scored ([`crate::pi::engine`]) and the
//! report is written: `report.md` with the reference's tables beside ours,
//! and `summary.json` with every aggregate.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use serde::Serialize;

use crate::error::{Error, Result};
use crate::estimate::cv::{cross_validate_predicting, CvReport, OverSubjects};
use crate::estimate::data::{load, ColumnMap};
use crate::estimate::file::ModelFile;
use crate::estimate::online::OnlineNet;
use crate::estimate::{AnyModel, AnyParams, Kind, ModelPhaseSource};
use crate::format::atomic::write_atomic;
use crate::format::TrialName;
use crate::ingest::{ingest_mcap, IngestOptions, Source};
use crate::names::pi as pin;
use crate::pi::aggregate::Score;
use crate::pi::definition::Definition;
use crate::pi::engine::{score_dir, ScoreOptions};
use crate::pi::phase::Monotonicity;
use crate::pi::sample::TrialSample;
use crate::pi::Indicator;
use crate::protocol::ControllerKind;
use crate::protocol::ControllerParams;
use crate::protocol::{OnlineSession, Protocol, SpeedProfile};
use crate::record::{Backpressure, McapRecorder};
use crate::sim::cohort::{id2, session_meta, write_conditions, write_subject_info};
use crate::sim::session::{profile_of, OnlinePoint, OnlineTrace, TrialSpec};
use crate::sim::subject::{cohort, Subject};
use crate::stats::MeanSd;
use crate::testbed::{SimTestbed, Testbed};

/// What to reproduce and where.
#[derive(Debug, Clone)]
pub struct ReproduceOptions {
    /// The protocol.
    pub protocol: PathBuf,
    /// The simulated testbed.
    pub testbed: PathBuf,
    /// The device's testbed (its ingest map).
    pub device: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Subjects (default: the protocol's).
    pub subjects: Option<u32>,
    /// Seed (default: the testbed's).
    pub seed: Option<u64>,
    /// Worker threads.
    pub workers: usize,
    /// Cross-validation folds.
    pub folds: usize,
    /// Factor on every trial's duration and distance (1; shorter for tests).
    pub duration_scale: f64,
}

/// The stages, for progress reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Calibration trials simulated, ingested and estimators evaluated.
    Calibration,
    /// Closed-loop trials simulated and ingested.
    ClosedLoop,
    /// Scoring.
    Scoring,
}

/// The reference's published figures (Lippi, Camardella, Filippeschi,
/// Porcini): cross-validated RMSE and accuracy (%) per estimator, and the
/// monotonicity of the linear fit and the MLP.
pub const PUBLISHED_CV: [(&str, f64, f64); 3] = [
    ("linear", 0.51, 82.56),
    ("mlp", 0.37, 84.57),
    ("mlp-class", 0.75, 87.04),
];
/// Published monotonicity: linear, MLP.
pub const PUBLISHED_MONOTONICITY: [(&str, f64); 2] = [("linear", 0.0491), ("mlp", 0.0042)];

/// One estimator's cross-validation over subjects, with monotonicity.
#[derive(Debug, Clone, Serialize)]
pub struct EstimatorRow {
    /// Estimator.
    pub estimator: String,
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
    /// Figures written (PNG and SVG), or why not.
    pub figures: std::result::Result<Vec<PathBuf>, String>,
    /// The scoring's folder.
    #[serde(skip)]
    pub scores_dir: PathBuf,
    /// The report.
    #[serde(skip)]
    pub report: PathBuf,
}

struct Ctx<'a> {
    protocol: &'a Protocol,
    sim: &'a SimTestbed,
    testbed: &'a Testbed,
    source: &'a Source,
    raw: PathBuf,
    std: PathBuf,
    models: PathBuf,
    folds: usize,
    /// Threads per training: one when the subjects already share the cores.
    train_threads: usize,
}

/// One subject's calibration results: per estimator its CV report and the
/// monotonicity of its out-of-fold estimate, and the traces (the truth, then
/// each estimator's out-of-fold estimate) for the figures.
struct SubjectCv {
    per_estimator: Vec<(CvReport, f64)>,
    truth: Vec<f64>,
    estimates: Vec<Vec<f64>>,
    rate_hz: f64,
}

/// A subject's calibration and, if the protocol has one, online session.
type SubjectResult = (SubjectCv, Option<OnlineTrace>);

fn record_and_ingest(
    ctx: &Ctx<'_>,
    subject: &Subject,
    index: usize,
    model: Option<&AnyModel>,
) -> Result<()> {
    let trial = &ctx.protocol.trials[index];
    let cond = id2(index as u32 + 1);
    let sid = id2(subject.id);
    let name = TrialName::new(&sid, &cond, "01", "session", "mcap");
    let path = ctx.raw.join(name.to_string());
    let spec = TrialSpec {
        sim: ctx.sim,
        testbed: ctx.testbed,
        subject,
        profile: profile_of(ctx.protocol, trial, subject),
        params: ctx.protocol.controller_of(trial),
        stream: index as u64 + 1,
    };
    let meta = session_meta(ctx.protocol, ctx.sim, ctx.testbed, subject, &cond, trial);
    let mut rec = McapRecorder::create(&path, meta, Backpressure::Block)?;
    match model {
        Some(m) => spec.run_with(&mut rec, ModelPhaseSource(m.clone()))?,
        None => spec.run(&mut rec)?,
    };
    rec.finish()?;
    let io = IngestOptions {
        out: ctx.std.clone(),
        salvage: false,
        force: true,
        min_segment_s: 1.0,
    };
    ingest_mcap(&path, ctx.source, &io)?;
    Ok(())
}

/// Calibration of one subject: record, ingest, cross-validate the three
/// estimators, train the MLP on everything.
fn calibrate(
    ctx: &Ctx<'_>,
    subject: &Subject,
    calib: usize,
    seed: u64,
) -> Result<(SubjectCv, AnyModel)> {
    record_and_ingest(ctx, subject, calib, None)?;
    let prefix = ctx.std.join(format!(
        "subject_{}_cond_{}_run_01",
        id2(subject.id),
        id2(calib as u32 + 1)
    ));
    let angles = PathBuf::from(format!("{}_jointAngles.csv", prefix.display()));
    let events = PathBuf::from(format!("{}_gaitEvents.yaml", prefix.display()));
    let data = load(&angles, &events, &ColumnMap::default(), None)?.data;
    let mut cv = Vec::new();
    let mut estimates = Vec::new();
    for kind in [Kind::Linear, Kind::Mlp, Kind::MlpClass] {
        let params = AnyParams::defaults(kind, seed).with_threads(ctx.train_threads);
        let (report, oof) = cross_validate_predicting(&params, &data, ctx.folds)?;
        let mut mono = Monotonicity::new(0.25);
        for (i, (y, p)) in data.y.iter().zip(&oof).enumerate() {
            mono.push(&TrialSample {
                time: i as f64 / data.rate_hz,
                phi: *y,
                phi_hat: *p,
                ..TrialSample::default()
            });
        }
        let m = match mono.finish() {
            crate::pi::PiValue::Scalar(v) => v,
            _ => f64::NAN,
        };
        cv.push((report, m));
        estimates.push(oof);
    }
    let params = AnyParams::defaults(Kind::Mlp, seed).with_threads(ctx.train_threads);
    let model = params.fit(&data)?;
    ModelFile::new(
        params,
        model.clone(),
        crate::names::JOINT_ANGLE_COLUMNS
            .iter()
            .map(|s| (*s).to_owned())
            .collect(),
        vec![angles.display().to_string()],
    )
    .write(
        &ctx.models
            .join(format!("subject_{}_mlp.json", id2(subject.id))),
    )?;
    let cv = SubjectCv {
        per_estimator: cv,
        truth: data.y.clone(),
        estimates,
        rate_hz: data.rate_hz,
    };
    Ok((cv, model))
}

/// Runs the whole reproduction; `progress(stage, done, total)`.
pub fn reproduce(
    opts: &ReproduceOptions,
    defs: &BTreeMap<String, Definition>,
    progress: &(dyn Fn(Stage, usize, usize) + Sync),
) -> Result<Summary> {
    let mut protocol = Protocol::load(&opts.protocol)?;
    for t in &mut protocol.trials {
        t.segment_s = t.segment_s.map(|s| s * opts.duration_scale);
        t.distance_m = t.distance_m.map(|d| d * opts.duration_scale);
    }
    if let Some(o) = &mut protocol.online {
        o.unassisted_s *= opts.duration_scale;
        o.assisted_s *= opts.duration_scale;
    }
    let (mut sim, testbed) = SimTestbed::load(&opts.testbed)?;
    if let Some(s) = opts.seed {
        sim.seed = s;
    }
    let source = Source::load(&opts.device)?;
    let n = opts.subjects.unwrap_or(protocol.subjects);
    if n == 0 {
        return Err(Error::Usage("a reproduction has at least 1 subject".into()));
    }
    let calib = protocol
        .trials
        .iter()
        .position(|t| protocol.controller_of(t).kind == ControllerKind::None)
        .ok_or_else(|| {
            Error::in_field(
                &opts.protocol,
                "trials",
                "no unassisted (calibration) trial",
            )
        })?;
    let subjects = cohort(&sim.population, sim.seed, n, sim.sensors.fsr_gain_sd);
    let ctx = Ctx {
        protocol: &protocol,
        sim: &sim,
        testbed: &testbed,
        source: &source,
        raw: opts.out.join("raw"),
        std: opts.out.join("standardized"),
        models: opts.out.join("models"),
        folds: opts.folds,
        train_threads: if opts.workers > 1 && subjects.len() > 1 {
            1
        } else {
            0
        },
    };
    // A run before with more subjects or trials would leave runs the
    // scoring picks up: these folders are this reproduction's own, and all
    // of their content is made again below.
    let figures_dir = opts.out.join("figures");
    for d in [&ctx.raw, &ctx.std, &ctx.models, &figures_dir] {
        if d.is_dir() {
            std::fs::remove_dir_all(d).map_err(|e| Error::io(d, e))?;
        }
    }
    for d in [&ctx.raw, &ctx.std, &ctx.models] {
        std::fs::create_dir_all(d).map_err(|e| Error::io(d, e))?;
    }
    write_conditions(&protocol, &ctx.std)?;
    let closed: Vec<usize> = (0..protocol.trials.len()).filter(|&i| i != calib).collect();
    let (calibrated, looped) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let total_loop = subjects.len() * closed.len();
    let workers = opts.workers.clamp(1, subjects.len());
    let per_subject =
        crate::work::map_ordered(&subjects, workers, |subject| -> Result<SubjectResult> {
            write_subject_info(subject, &sim, &ctx.std)?;
            let (cv, model) = calibrate(&ctx, subject, calib, sim.seed)?;
            progress(
                Stage::Calibration,
                calibrated.fetch_add(1, Ordering::Relaxed) + 1,
                subjects.len(),
            );
            for &i in &closed {
                record_and_ingest(&ctx, subject, i, Some(&model))?;
                progress(
                    Stage::ClosedLoop,
                    looped.fetch_add(1, Ordering::Relaxed) + 1,
                    total_loop,
                );
            }
            let online = match &protocol.online {
                Some(o) => Some(online_session(&ctx, subject, o, &model)?),
                None => None,
            };
            Ok((cv, online))
        });
    let mut cvs: Vec<SubjectCv> = Vec::new();
    let mut traces: Vec<OnlineTrace> = Vec::new();
    for r in per_subject {
        let (cv, online) = r?;
        cvs.push(cv);
        traces.extend(online);
    }
    let online = protocol
        .online
        .as_ref()
        .filter(|_| !traces.is_empty())
        .map(|o| online_row(o, &traces));
    progress(Stage::Scoring, 0, 1);
    let score_opts = ScoreOptions {
        input: ctx.std.clone(),
        out: opts.out.join("scores"),
        protocol_id: protocol.id.clone(),
        protocol_version: protocol.version.clone(),
        protocol_file: opts.protocol.clone(),
        overrides: protocol.pi_parameters.clone(),
        workers: opts.workers,
        metadata: BTreeMap::from([
            (
                "testbed_sha256".to_owned(),
                crate::defaults::sha256_config(&opts.testbed)?,
            ),
            (
                "device_sha256".to_owned(),
                crate::defaults::sha256_config(&opts.device)?,
            ),
            ("seed".to_owned(), sim.seed.to_string()),
            ("subjects".to_owned(), subjects.len().to_string()),
            ("duration_scale".to_owned(), opts.duration_scale.to_string()),
            ("folds".to_owned(), opts.folds.to_string()),
        ]),
        provenance: BTreeMap::from([
            ("testbed".to_owned(), crate::defaults::origin(&opts.testbed)),
            ("device".to_owned(), crate::defaults::origin(&opts.device)),
        ]),
    };
    let scored = score_dir(&score_opts, defs)?;
    progress(Stage::Scoring, 1, 1);

    let estimators: Vec<EstimatorRow> = (0..3)
        .map(|e| {
            let reports: Vec<CvReport> = cvs.iter().map(|s| s.per_estimator[e].0.clone()).collect();
            let over = OverSubjects::new(reports.clone());
            EstimatorRow {
                estimator: over.estimator.clone(),
                rmse: MeanSd::of_finite(&reports.iter().map(|r| r.mean.rmse).collect::<Vec<_>>()),
                accuracy: MeanSd::of_finite(
                    &reports
                        .iter()
                        .map(|r| 100.0 * r.mean.accuracy)
                        .collect::<Vec<_>>(),
                ),
                monotonicity: MeanSd::of_finite(
                    &cvs.iter().map(|s| s.per_estimator[e].1).collect::<Vec<_>>(),
                ),
                train_seconds: over.mean.train_seconds,
            }
        })
        .collect();
    let trials: Vec<TrialRow> = closed
        .iter()
        .map(|&i| trial_row(&protocol, i, &scored.scores))
        .collect();
    let checks = checks(&estimators, &trials);
    let figures = figures(
        &figures_dir,
        &protocol,
        &ctx.std,
        &cvs[0],
        &trials,
        traces.first(),
    );
    let summary = Summary {
        subjects: subjects.len(),
        seed: sim.seed,
        estimators,
        trials,
        checks,
        online,
        figures,
        scores_dir: scored.dir.clone(),
        report: opts.out.join("report.md"),
    };
    let json = serde_json::to_string_pretty(&summary)
        .map_err(|e| Error::Data(format!("cannot encode the summary: {e}")))?;
    write_atomic(&opts.out.join("summary.json"), json.as_bytes())?;
    let md = report(&summary, opts);
    write_atomic(&summary.report, md.as_bytes())?;
    Ok(summary)
}

/// The protocol's online-training session for one subject, the estimate
/// starting from the subject's calibration MLP.
fn online_session(
    ctx: &Ctx<'_>,
    subject: &Subject,
    o: &OnlineSession,
    model: &AnyModel,
) -> Result<OnlineTrace> {
    let initial = match model {
        AnyModel::Mlp(m) => Some(OnlineNet::from(&m.0)),
        _ => None,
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
        stream: ctx.protocol.trials.len() as u64 + 1,
    };
    let assist = ctx
        .protocol
        .controllers
        .get(&o.controller)
        .copied()
        .unwrap_or_else(|| ControllerParams::of(ControllerKind::None));
    spec.run_online(&o.training, initial, o.unassisted_s, assist)
}

fn online_row(o: &OnlineSession, traces: &[OnlineTrace]) -> OnlineRow {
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

/// Values of `pi` at (`row`, `column`) per subject, for condition `cond`,
/// each the mean over `rows` when several rows are given.
fn per_subject(scores: &[Score], cond: &str, pi: &str, rows: &[&str], column: &str) -> Vec<f64> {
    let mut by: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    for s in scores {
        if s.condition == cond && s.pi == pi && s.column == column && rows.contains(&s.row.as_str())
        {
            by.entry(s.subject.as_str()).or_default().push(s.value);
        }
    }
    by.values()
        .map(|v| v.iter().sum::<f64>() / v.len() as f64)
        .collect()
}

fn trial_row(protocol: &Protocol, i: usize, scores: &[Score]) -> TrialRow {
    let t = &protocol.trials[i];
    let cond = id2(i as u32 + 1);
    let joints = ["l_hip", "l_knee", "r_hip", "r_knee"];
    let cuffs = ["l_thigh", "l_shin", "r_thigh", "r_shin"];
    let m = |pi: &str, rows: &[&str], col: &str| {
        MeanSd::of_finite(&per_subject(scores, &cond, pi, rows, col))
    };
    TrialRow {
        trial: t.id.clone(),
        controller: t.controller.clone(),
        accuracy: m(pin::PHASE_ACCURACY, &["all"], ""),
        rmse: m(pin::PHASE_RMSE, &[""], ""),
        peak_rate: m(pin::TRANSITION_TORQUE_JERK, &joints, "transition_peak_rate"),
        rms_rate: m(pin::TRANSITION_TORQUE_JERK, &joints, "transition_rms_rate"),
        ldlj: m(pin::TRANSITION_TORQUE_JERK, &joints, "transition_ldlj"),
        force_rms: m(pin::INTERACTION_FORCE, &cuffs, "rms"),
        force_transition: m(pin::INTERACTION_FORCE, &cuffs, "rms_transition"),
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

fn checks(est: &[EstimatorRow], trials: &[TrialRow]) -> Vec<Check> {
    let (lin, mlp, cls) = (&est[0], &est[1], &est[2]);
    // A classifier's errors are one class step (1) or a left/right swap (2),
    // so at accuracy a its RMSE lies within [√(1−a), 2√(1−a)].
    let (_, pub_rmse, pub_acc) = PUBLISHED_CV[2];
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
    let closed_acc =
        MeanSd::of_finite(&trials.iter().map(|t| t.accuracy.mean).collect::<Vec<_>>()).mean;
    out.push(Check {
        claim: "accuracy lower in closed loop than in calibration (MLP)".into(),
        holds: closed_acc < mlp.accuracy.mean,
        ours: format!("{closed_acc:.2} % < {:.2} %", mlp.accuracy.mean),
        note: String::new(),
    });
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

fn pm(m: &MeanSd, digits: usize) -> String {
    format!("{:.*} ± {:.*}", digits, m.mean, digits, m.sd)
}

fn report(s: &Summary, opts: &ReproduceOptions) -> String {
    let mut r = String::new();
    r.push_str(
        "# exobench reproduction: gait phases from joint angles on the virtual Wearable Walker\n\n",
    );
    r.push_str(&format!(
        "{} virtual subjects (seed {}), protocol `{}`, testbed `{}`, {}-fold contiguous cross-validation. \
         Mean ± standard deviation over subjects. Scores: `{}`.\n\n",
        s.subjects,
        s.seed,
        crate::defaults::origin(&opts.protocol),
        crate::defaults::origin(&opts.testbed),
        opts.folds,
        s.scores_dir.display()
    ));
    r.push_str("## Cross-validated phase estimation (calibration trial)\n\n");
    r.push_str("| estimator | RMSE | published | accuracy (%) | published | monotonicity | published | training per fold (s) |\n");
    r.push_str("|---|---|---|---|---|---|---|---|\n");
    for e in &s.estimators {
        let (prmse, pacc) = PUBLISHED_CV
            .iter()
            .find(|p| p.0 == e.estimator)
            .map_or((f64::NAN, f64::NAN), |p| (p.1, p.2));
        let pmono = PUBLISHED_MONOTONICITY
            .iter()
            .find(|p| p.0 == e.estimator)
            .map_or("—".to_owned(), |p| format!("{}", p.1));
        r.push_str(&format!(
            "| {} | {} | {prmse} | {} | {pacc} | {} | {pmono} | {:.3} |\n",
            e.estimator,
            pm(&e.rmse, 3),
            pm(&e.accuracy, 2),
            pm(&e.monotonicity, 4),
            e.train_seconds
        ));
    }
    r.push_str("\n## Closed loop: the subject's MLP in the loop of every controller\n\n");
    r.push_str("| trial | accuracy (%) | RMSE | peak torque rate (N.m/s) | RMS torque rate (N.m/s) | LDLJ | cuff force RMS (N) | around transitions (N) |\n");
    r.push_str("|---|---|---|---|---|---|---|---|\n");
    for t in &s.trials {
        r.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
            t.trial,
            pm(&t.accuracy, 2),
            pm(&t.rmse, 3),
            pm(&t.peak_rate, 0),
            pm(&t.rms_rate, 0),
            pm(&t.ldlj, 2),
            pm(&t.force_rms, 1),
            pm(&t.force_transition, 1)
        ));
    }
    r.push_str(
        "\nTorque rates, LDLJ and forces are means over the four actuated joints and the four cuffs; \
         the published closed-loop figures are not in exobench's summary of the reference, so they are not \
         printed beside ours.\n\n## The reference's findings\n\n",
    );
    for c in &s.checks {
        r.push_str(&format!(
            "- {} {}: {}\n",
            if c.holds { "✓" } else { "✗" },
            c.claim,
            c.ours
        ));
        if !c.note.is_empty() {
            r.push_str(&format!("  ({})\n", c.note));
        }
    }
    r.push_str(
        "\nA ✗ is a difference of the virtual testbed from the real experiment; the remedy is in the \
         simulator (testbeds/wearable_walker_sim.yaml), never in the indicator.\n\n",
    );
    if let Some(o) = &s.online {
        r.push_str(&format!(
            "## Online training\n\n{:.0} s unassisted, then {:.0} s with {} on a treadmill at {} km/h; \
             the estimate starts from each subject's calibration MLP and is retrained every cycle \
             (the protocol's `online.training`; {:.1} cycles per subject).\n\n\
             | | accuracy (%) | RMSE |\n|---|---|---|\n\
             | last 5 s before assistance | {} | {} |\n\
             | last 5 s of the session | {} | {} |\n\
             | cumulative, whole session | {} | {} |\n\n",
            o.unassisted_s,
            o.assisted_s,
            o.controller,
            o.speed_kmh,
            o.cycles,
            pm(&o.unassisted_windowed_accuracy, 2),
            pm(&o.unassisted_windowed_rmse, 3),
            pm(&o.assisted_windowed_accuracy, 2),
            pm(&o.assisted_windowed_rmse, 3),
            pm(&o.cumulative_accuracy, 2),
            pm(&o.cumulative_rmse, 3),
        ));
    }
    r.push_str("## Figures\n\n");
    match &s.figures {
        Ok(files) => {
            for f in files
                .iter()
                .filter(|f| f.extension().is_some_and(|e| e == "png"))
            {
                let name = f
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                r.push_str(&format!("![{name}](figures/{name})\n\n"));
            }
            r.push_str("Each also as SVG beside it.\n");
        }
        Err(why) => r.push_str(&format!("No figures: {why}.\n")),
    }
    r
}

/// Mean of `signal` around each entry of the truth into double stance
/// (± `half` s), on the samples' grid.
fn around_transitions(
    samples: &[TrialSample],
    signal: impl Fn(&TrialSample) -> f64,
    half: f64,
) -> Vec<(f64, f64)> {
    let rate = if samples.len() > 1 {
        (samples.len() - 1) as f64 / (samples[samples.len() - 1].time - samples[0].time)
    } else {
        100.0
    };
    let k = (half * rate).round() as usize;
    let mut sum = vec![0.0; 2 * k + 1];
    let mut n = 0usize;
    for i in 1..samples.len() {
        let entry = samples[i - 1].phi != 0.0 && samples[i].phi == 0.0;
        if entry && i >= k && i + k < samples.len() {
            for (j, v) in sum.iter_mut().enumerate() {
                *v += signal(&samples[i - k + j]);
            }
            n += 1;
        }
    }
    sum.iter()
        .enumerate()
        .map(|(j, v)| ((j as f64 - k as f64) / rate, v / n.max(1) as f64))
        .collect()
}

/// The report's figures; Err with why when none could be drawn.
fn figures(
    dir: &std::path::Path,
    protocol: &Protocol,
    std_dir: &std::path::Path,
    first: &SubjectCv,
    trials: &[TrialRow],
    online: Option<&OnlineTrace>,
) -> std::result::Result<Vec<PathBuf>, String> {
    use crate::report::{draw, Chart, Series};
    crate::report::font().map_err(str::to_owned)?;
    let mut files = Vec::new();
    let mut out = |c: Chart, stem: &str| -> std::result::Result<(), String> {
        files.extend(draw(&c, &dir.join(stem)).map_err(|e| e.to_string())?);
        Ok(())
    };
    let names = ["linear", "MLP", "classifier"];
    // Estimates over a few strides from the middle of the calibration.
    let n = first.truth.len();
    let (a, b) = (n / 2, (n / 2 + (4.0 * first.rate_hz) as usize).min(n));
    let trace = |v: &[f64], from: usize, to: usize| -> Vec<(f64, f64)> {
        (from..to)
            .map(|i| (i as f64 / first.rate_hz, v[i]))
            .collect()
    };
    let mut series = vec![Series {
        name: "truth (insoles)".into(),
        points: trace(&first.truth, a, b),
        markers: false,
    }];
    for (name, est) in names.iter().zip(&first.estimates) {
        series.push(Series {
            name: format!("{name} (out of fold)"),
            points: trace(est, a, b),
            markers: false,
        });
    }
    out(
        Chart {
            title: "Subject 1, calibration: estimates against the truth".into(),
            x_label: "time (s)".into(),
            y_label: "phase φ".into(),
            series: series.clone(),
        },
        "estimates",
    )?;
    // A close-up of the first double stance of that stretch.
    if let Some(i) = (a + 1..b).find(|&i| first.truth[i - 1] != 0.0 && first.truth[i] == 0.0) {
        let w = (0.3 * first.rate_hz) as usize;
        let (c0, c1) = (i.saturating_sub(w), (i + 2 * w).min(n));
        let mut close = vec![Series {
            name: "truth (insoles)".into(),
            points: trace(&first.truth, c0, c1),
            markers: false,
        }];
        for (name, est) in names.iter().zip(&first.estimates).take(2) {
            close.push(Series {
                name: (*name).into(),
                points: trace(est, c0, c1),
                markers: true,
            });
        }
        out(
            Chart {
                title: "Monotonicity close-up: one transition".into(),
                x_label: "time (s)".into(),
                y_label: "phase φ".into(),
                series: close,
            },
            "monotonicity",
        )?;
    }
    // Torque and cuff force around transitions, subject 1 at 3.5 km/h.
    let mut torque = Vec::new();
    let mut force = Vec::new();
    for (i, t) in protocol.trials.iter().enumerate() {
        if t.speeds_kmh != [3.5] || t.controller == "none" {
            continue;
        }
        let prefix = std_dir.join(format!("subject_01_cond_{}_run_01", id2(i as u32 + 1)));
        let Ok(samples) = crate::pi::sample::read_trial(&prefix) else {
            continue;
        };
        torque.push(Series {
            name: t.controller.clone(),
            points: around_transitions(&samples, |s| s.torque_cmd[1], 0.3),
            markers: false,
        });
        force.push(Series {
            name: t.controller.clone(),
            points: around_transitions(
                &samples,
                |s| s.cuff_force[1].iter().map(|v| v * v).sum::<f64>().sqrt(),
                0.3,
            ),
            markers: false,
        });
    }
    out(
        Chart {
            title: "Left knee torque command around entries into double stance (3.5 km/h)".into(),
            x_label: "time from the transition (s)".into(),
            y_label: "torque (N.m)".into(),
            series: torque,
        },
        "torque_transitions",
    )?;
    out(
        Chart {
            title: "Left shin cuff force around entries into double stance (3.5 km/h)".into(),
            x_label: "time from the transition (s)".into(),
            y_label: "|force| (N)".into(),
            series: force,
        },
        "force_transitions",
    )?;
    // Controllers across subjects: x = the trial's place (1 km/h, 3.5 km/h, overground).
    let per = |f: fn(&TrialRow) -> f64| -> Vec<Series> {
        ["fsm", "sfsm", "blend"]
            .iter()
            .map(|c| Series {
                name: (*c).to_owned(),
                points: trials
                    .iter()
                    .filter(|t| t.controller == *c)
                    .enumerate()
                    .map(|(k, t)| (k as f64, f(t)))
                    .collect(),
                markers: true,
            })
            .collect()
    };
    out(
        Chart {
            title: "Transition peak torque rate, mean over subjects".into(),
            x_label: "trial: 0 = 1 km/h, 1 = 3.5 km/h, 2 = overground".into(),
            y_label: "N.m/s".into(),
            series: per(|t| t.peak_rate.mean),
        },
        "controllers_torque_rate",
    )?;
    out(
        Chart {
            title: "Cuff interaction force RMS, mean over subjects".into(),
            x_label: "trial: 0 = 1 km/h, 1 = 3.5 km/h, 2 = overground".into(),
            y_label: "N".into(),
            series: per(|t| t.force_rms.mean),
        },
        "controllers_force",
    )?;
    if let Some(t) = online {
        let pts = |f: fn(&OnlinePoint) -> f64| -> Vec<(f64, f64)> {
            t.points.iter().map(|p| (p.time, f(p))).collect()
        };
        let start = t.points.iter().find(|p| p.assisted).map_or(0.0, |p| p.time);
        let series = |a: fn(&OnlinePoint) -> f64, b: fn(&OnlinePoint) -> f64, top: f64| {
            vec![
                Series {
                    name: "last 5 s".into(),
                    points: pts(a),
                    markers: false,
                },
                Series {
                    name: "cumulative".into(),
                    points: pts(b),
                    markers: false,
                },
                Series {
                    name: "assistance starts".into(),
                    points: vec![(start, 0.0), (start, top)],
                    markers: false,
                },
            ]
        };
        out(
            Chart {
                title: "Online training, subject 1: accuracy".into(),
                x_label: "session time (s)".into(),
                y_label: "accuracy (%)".into(),
                series: series(
                    |p| 100.0 * p.windowed_accuracy,
                    |p| 100.0 * p.cumulative_accuracy,
                    100.0,
                ),
            },
            "online_accuracy",
        )?;
        out(
            Chart {
                title: "Online training, subject 1: RMSE".into(),
                x_label: "session time (s)".into(),
                y_label: "RMSE".into(),
                series: series(|p| p.windowed_rmse, |p| p.cumulative_rmse, 1.0),
            },
            "online_rmse",
        )?;
    }
    Ok(files)
}
