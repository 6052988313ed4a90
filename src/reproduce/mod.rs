//! `exobench reproduce`: the reference experiment end to end on the
//! embedded default, every stage in its place.
//!
//! Per subject of the virtual cohort (subjects in parallel):
//! 1. the unassisted calibration trial is simulated through the driver and
//!    recorded (`raw/`, MCAP), then ingested (`standardized/`);
//! 2. the protocol's estimators (`calibration.estimators`, by name) are
//!    cross-validated on it (5 contiguous folds), with out-of-fold
//!    estimates kept for monotonicity, and the estimator in the loop
//!    (`calibration.in_the_loop`) is trained on all of it (`models/`);
//! 3. the closed-loop trials of the protocol are simulated with that model
//!    as the phase source of every controller (FSM and sFSM switch on its
//!    class, Blend weighs by its φ̂), recorded and ingested.
//!
//! Then every standardized run is scored ([`crate::pi::engine`]) and the
//! report is written (`report.rs` and `figures.rs`, from the rows of
//! `summary.rs`): `report.md` with the
//! reference's tables beside ours (the published figures are the protocol's
//! `published:` data, each citing its table or figure), and `summary.json`
//! with every aggregate.

mod figures;
mod paired;
mod report;
mod summary;

pub use summary::{Check, EstimatorRow, OnlineRow, Summary, TrialRow};

use figures::figures;
use report::report;
use summary::{checks, online_row, trial_measures, trial_row, SubjectCv};

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::error::{Error, Result};
use crate::estimate::cv::{cross_validate_predicting, CvReport, OverSubjects};
use crate::estimate::data::{load, ColumnMap};
use crate::estimate::file::ModelFile;
use crate::estimate::online::OnlineNet;
use crate::estimate::{AnyModel, AnyParams, Kind, ModelPhaseSource};
use crate::format::atomic::write_atomic;
use crate::format::TrialName;
use crate::ingest::{ingest_mcap, IngestOptions, Source};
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
use crate::sim::session::{profile_of, OnlineTrace, TrialSpec};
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
    for &kind in &ctx.protocol.calibration.estimators {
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
        cv.push((kind, report, m));
        estimates.push(oof);
    }
    let in_loop = ctx.protocol.calibration.in_the_loop;
    let params = AnyParams::defaults(in_loop, seed).with_threads(ctx.train_threads);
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
    .write(&ctx.models.join(format!(
        "subject_{}_{}.json",
        id2(subject.id),
        in_loop.name()
    )))?;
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
    let per_subject = crate::work::map_ordered(
        &subjects,
        opts.workers,
        |subject| -> Result<SubjectResult> {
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
        },
    );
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

    let estimators: Vec<EstimatorRow> = protocol
        .calibration
        .estimators
        .iter()
        .map(|&kind| {
            let of = |s: &SubjectCv| s.per_estimator.iter().find(|e| e.0 == kind).cloned();
            let per: Vec<(Kind, CvReport, f64)> = cvs.iter().filter_map(of).collect();
            let reports: Vec<CvReport> = per.iter().map(|e| e.1.clone()).collect();
            let over = OverSubjects::new(reports.clone());
            EstimatorRow {
                estimator: kind,
                rmse: MeanSd::of_finite(&reports.iter().map(|r| r.mean.rmse).collect::<Vec<_>>()),
                accuracy: MeanSd::of_finite(
                    &reports
                        .iter()
                        .map(|r| 100.0 * r.mean.accuracy)
                        .collect::<Vec<_>>(),
                ),
                monotonicity: MeanSd::of_finite(&per.iter().map(|e| e.2).collect::<Vec<_>>()),
                train_seconds: over.mean.train_seconds,
            }
        })
        .collect();
    // Each closed-loop trial's measures by subject, for its row and the
    // paired comparisons.
    let by_trial: Vec<Vec<paired::BySubject>> = closed
        .iter()
        .map(|&i| trial_measures(i, &scored.scores))
        .collect();
    let trials: Vec<TrialRow> = closed
        .iter()
        .zip(&by_trial)
        .map(|(&i, m)| trial_row(&protocol, i, &scored.scores, m))
        .collect();
    // Subject by subject: every subject has every estimator and trial.
    let by_estimator: Vec<(Kind, paired::BySubject, paired::BySubject)> = protocol
        .calibration
        .estimators
        .iter()
        .map(|&kind| {
            let mut rmse = paired::BySubject::new();
            let mut acc = paired::BySubject::new();
            for (k, s) in cvs.iter().enumerate() {
                if let Some(e) = s.per_estimator.iter().find(|e| e.0 == kind) {
                    let id = crate::sim::cohort::id2(k as u32 + 1);
                    rmse.insert(id.clone(), e.1.mean.rmse);
                    acc.insert(id, 100.0 * e.1.mean.accuracy);
                }
            }
            (kind, rmse, acc)
        })
        .collect();
    let mut paired_rows = paired::estimators(&by_estimator);
    paired_rows.extend(paired::controllers(&protocol, &closed, &by_trial));
    let mut checks = checks(
        &estimators,
        &trials,
        protocol.published.as_ref(),
        protocol.calibration.in_the_loop,
    );
    if let Some(n) = &protocol.calibration.non_inferiority {
        checks.extend(summary::non_inferiority(n, &by_estimator));
    }
    let figures = figures(
        &figures_dir,
        &protocol,
        &ctx.std,
        &cvs[0],
        &trials,
        traces.first(),
    );
    let summary = Summary {
        in_the_loop: protocol.calibration.in_the_loop,
        subjects: subjects.len(),
        seed: sim.seed,
        estimators,
        trials,
        checks,
        online,
        paired: paired_rows,
        figures,
        scores_dir: scored.dir.clone(),
        report: opts.out.join("report.md"),
    };
    let json = serde_json::to_string_pretty(&summary)
        .map_err(|e| Error::Data(format!("cannot encode the summary: {e}")))?;
    write_atomic(&opts.out.join("summary.json"), json.as_bytes())?;
    let md = report(&summary, opts, protocol.published.as_ref());
    write_atomic(&summary.report, md.as_bytes())?;
    Ok(summary)
}

/// The protocol's online-training session for one subject, the estimate
/// starting from the subject's calibration network when it is an MLP.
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
