//! `exobench reproduce`: the reference experiment end to end on the
//! embedded default, every stage in its place.
//!
//! Per subject of the virtual cohort (jobs of the one work queue, on every
//! core, longest first: see `queue.rs`):
//! 1. the unassisted calibration trial is simulated through the driver and
//!    recorded (`raw/`, MCAP), then ingested (`standardized/`);
//! 2. the protocol's estimators (`calibration.estimators`, by name) are
//!    cross-validated on it (5 contiguous folds), with out-of-fold
//!    estimates kept for monotonicity, and the estimators in the loop
//!    (`calibration.in_the_loop`, the reference's, then
//!    `also_in_the_loop`) are trained on all of it (`models/`) and scored
//!    on it (the closed-loop table's training row);
//! 3. the closed-loop trials of the protocol are simulated with each of
//!    those models as the phase source of every controller (FSM and sFSM
//!    switch on its class, Blend weighs by its φ̂), recorded and ingested:
//!    the reference's estimator under the protocol's condition numbers, each
//!    further one under conditions numbered on after the protocol's trials;
//! 4. the protocol's online sessions are walked (`online.rs`), their
//!    assisted parts scored live by the same indicators.
//!
//! Each subject's standardized runs are scored ([`crate::pi::engine`]) once
//! its trials are in, while other subjects' still run; then the scoring's
//! files and tables are written, and the report (`report.rs` and
//! `figures.rs`, from the rows of `summary.rs`): `report.md` (and the same
//! as `report.html`) with the reference's tables beside ours (the
//! published figures are the protocol's `published:` data, each citing its
//! table or figure), and `summary.json` with every aggregate.
//!
//! `seeds.rs` runs all of it on several cohorts and tallies each finding
//! over them; the tally shipped with the build
//! (`src/guide/reproduction_seeds.json`) is printed beside each finding of
//! a single-seed report.

mod by_subject;
mod figures;
mod findings;
mod online;
mod paired;
mod queue;
mod report;
mod scoring;
mod seeds;
mod summary;
mod timings;

pub use seeds::{
    reproduce_seeds, seeds_from, shipped, SeedCheck, SeedCv, SeedTally, SeedsSummary, Spread,
};
pub use summary::{Check, EstimatorRow, OnlineRow, Summary, TrainingRow, TrialRow};
pub use timings::StageTime;

use by_subject::{BySubject, TrialMeasures};
use figures::figures;
use online::{online_rows, SessionResult};
use queue::run_subjects;
use report::report;
use scoring::{score_options, write_scoring};
use summary::{checks, trial_row, SubjectCv};
use timings::Timings;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::config::pi_definition::Definition;
use crate::config::protocol::ControllerKind;
use crate::config::protocol::Protocol;
use crate::config::testbed::{SimTestbed, Testbed};
use crate::error::{Error, Result};
use crate::estimate::cv::{cross_validate_predicting, CvReport, OverSubjects, Scores};
use crate::estimate::data::{load, ColumnMap};
use crate::estimate::file::ModelFile;
use crate::estimate::{AnyModel, AnyParams, Kind, ModelPhaseSource};
use crate::format::atomic::write_atomic;
use crate::format::TrialName;
use crate::ingest::{ingest_mcap, IngestOptions, Source};
use crate::pi::phase::Monotonicity;
use crate::pi::sample::TrialSample;
use crate::pi::Indicator;
use crate::record::McapRecorder;
use crate::sim::subject::{cohort, Subject};
use crate::simulate::cohort::{id2, session_meta, write_condition, write_conditions};
use crate::simulate::session::{profile_of, TrialSpec};
use crate::stats::MeanSd;
use crate::tick::Backpressure;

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
    /// Jobs being worked on now: alone, a calibration takes every core for
    /// its trainings (a model has the same bits on any number of threads).
    busy: AtomicUsize,
    /// The calibration trial.
    calib: usize,
    /// The closed-loop trials.
    closed: Vec<usize>,
    /// The estimators in the loop (see [`loop_estimators`]).
    in_loop: Vec<Kind>,
    /// Where the time goes.
    timings: &'a Timings,
}

/// The estimators in the loop of the closed-loop trials: the reference's,
/// then the further ones.
fn loop_estimators(p: &Protocol) -> Vec<Kind> {
    std::iter::once(p.calibration.in_the_loop)
        .chain(p.calibration.also_in_the_loop.iter().copied())
        .collect()
}

/// The condition number of closed-loop trial `closed[j]` with the `k`th
/// estimator in the loop: the protocol's own for the reference's, then
/// numbered on after the protocol's trials.
fn condition_of(protocol: &Protocol, closed: &[usize], k: usize, j: usize) -> u32 {
    if k == 0 {
        closed[j] as u32 + 1
    } else {
        (protocol.trials.len() + (k - 1) * closed.len() + j) as u32 + 1
    }
}

/// The model file of a subject's estimator in the loop.
fn model_file(ctx: &Ctx<'_>, subject: &Subject, kind: Kind) -> PathBuf {
    ctx.models
        .join(format!("subject_{}_{}.json", id2(subject.id), kind.name()))
}

/// Records trial `index` of `subject` as condition `cond` (its phase from
/// `model`, else the insoles) and ingests it; timed as `stage`.
fn record_and_ingest(
    ctx: &Ctx<'_>,
    subject: &Subject,
    index: usize,
    cond: u32,
    model: Option<(Kind, &AnyModel)>,
    stage: &str,
) -> Result<()> {
    let trial = &ctx.protocol.trials[index];
    let cond = id2(cond);
    let sid = id2(subject.id);
    let name = TrialName::new(&sid, &cond, "01", "session", "mcap");
    let path = ctx.raw.join(name.to_string());
    let spec = TrialSpec {
        sim: ctx.sim,
        testbed: ctx.testbed,
        subject,
        profile: profile_of(ctx.protocol, trial, subject),
        params: ctx.protocol.controller_of(trial),
        // A trial's stream whichever estimator is in the loop: the same
        // walking, so that the estimators compare subject by subject.
        stream: index as u64 + 1,
    };
    let mut meta = session_meta(ctx.protocol, ctx.sim, ctx.testbed, subject, &cond, trial);
    if let Some((kind, _)) = model {
        let file = model_file(ctx, subject, kind);
        meta.insert(
            crate::names::meta::MODEL.to_owned(),
            file.strip_prefix(&ctx.models)
                .unwrap_or(&file)
                .display()
                .to_string(),
        );
    }
    ctx.timings.time(
        &format!("{stage}: simulate and record"),
        || -> Result<()> {
            let mut rec = McapRecorder::create(&path, meta, Backpressure::Block)?;
            match model {
                Some((_, m)) => spec.run_with(&mut rec, ModelPhaseSource(m.clone()))?,
                None => spec.run(&mut rec)?,
            };
            rec.finish().map(|_| ())
        },
    )?;
    let io = IngestOptions {
        out: ctx.std.clone(),
        salvage: false,
        force: true,
        min_segment_s: 1.0,
    };
    ctx.timings.time(&format!("{stage}: ingest"), || {
        ingest_mcap(&path, ctx.source, &io)
    })?;
    Ok(())
}

/// Threads for the next training: every core (0) once this job is the
/// only one at work, else [`Ctx::train_threads`].
fn threads(ctx: &Ctx<'_>) -> usize {
    if ctx.busy.load(Ordering::Relaxed) <= 1 {
        0
    } else {
        ctx.train_threads
    }
}

/// Calibration of one subject: record, ingest, cross-validate the
/// protocol's estimators, train each estimator in the loop on everything
/// (scored on it too: the training row).
fn calibrate(
    ctx: &Ctx<'_>,
    subject: &Subject,
    calib: usize,
    seed: u64,
) -> Result<(SubjectCv, Vec<AnyModel>)> {
    record_and_ingest(ctx, subject, calib, calib as u32 + 1, None, "calibration")?;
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
        let params = AnyParams::defaults(kind, seed).with_threads(threads(ctx));
        let (report, oof) = ctx
            .timings
            .time(&format!("cross-validation: {}", kind.name()), || {
                cross_validate_predicting(&params, &data, ctx.folds)
            })?;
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
    let mut models = Vec::new();
    let mut training = Vec::new();
    for kind in loop_estimators(ctx.protocol) {
        let params = AnyParams::defaults(kind, seed).with_threads(threads(ctx));
        let model = ctx
            .timings
            .time(&format!("training for the loop: {}", kind.name()), || {
                params.fit(&data)
            })?;
        training.push((kind, Scores::of(&model, &data)));
        ModelFile::new(
            // The file records the threads a subject trains on when it is
            // not alone, so that its bytes do not depend on the schedule
            // (the weights do not depend on the threads).
            params.with_threads(ctx.train_threads),
            model.clone(),
            crate::names::JOINT_ANGLE_COLUMNS
                .iter()
                .map(|s| (*s).to_owned())
                .collect(),
            vec![angles.display().to_string()],
        )
        .write(&model_file(ctx, subject, kind))?;
        models.push(model);
    }
    let cv = SubjectCv {
        per_estimator: cv,
        training,
        truth: data.y.clone(),
        estimates,
        rate_hz: data.rate_hz,
    };
    Ok((cv, models))
}

/// The protocol, its trials and sessions scaled by `--duration-scale`.
fn scaled_protocol(opts: &ReproduceOptions) -> Result<Protocol> {
    let mut protocol = Protocol::load(&opts.protocol)?;
    for t in &mut protocol.trials {
        t.segment_s = t.segment_s.map(|s| s * opts.duration_scale);
        t.distance_m = t.distance_m.map(|d| d * opts.duration_scale);
    }
    for o in &mut protocol.online {
        o.unassisted_s *= opts.duration_scale;
        o.assisted_s *= opts.duration_scale;
    }
    Ok(protocol)
}

/// Makes the reproduction's own folders anew (a run before with more
/// subjects or trials would leave runs the scoring picks up) and writes
/// every condition's file.
fn prepare_folders(ctx: &Ctx<'_>, figures_dir: &Path) -> Result<()> {
    let (protocol, closed) = (ctx.protocol, &ctx.closed);
    for d in [&ctx.raw, &ctx.std, &ctx.models, &figures_dir.to_path_buf()] {
        if d.is_dir() {
            std::fs::remove_dir_all(d).map_err(|e| Error::io(d, e))?;
        }
    }
    for d in [&ctx.raw, &ctx.std, &ctx.models] {
        std::fs::create_dir_all(d).map_err(|e| Error::io(d, e))?;
    }
    write_conditions(protocol, &ctx.std)?;
    for (k, kind) in ctx.in_loop.iter().enumerate().skip(1) {
        for (j, &i) in closed.iter().enumerate() {
            write_condition(
                protocol,
                &protocol.trials[i],
                &format!("{}_with_{}", protocol.trials[i].id, kind.name()),
                &id2(condition_of(protocol, closed, k, j)),
                &ctx.std,
            )?;
        }
    }
    Ok(())
}

/// Cross-validation per estimator over subjects, with monotonicity.
fn estimator_rows(protocol: &Protocol, cvs: &[SubjectCv]) -> Vec<EstimatorRow> {
    protocol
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
        .collect()
}

/// Each estimator in the loop on its own training data, over subjects.
fn training_rows(in_loop: &[Kind], cvs: &[SubjectCv]) -> Vec<TrainingRow> {
    in_loop
        .iter()
        .map(|&kind| {
            let of = |f: fn(&Scores) -> f64| {
                MeanSd::of_finite(
                    &cvs.iter()
                        .filter_map(|s| s.training.iter().find(|t| t.0 == kind))
                        .map(|t| f(&t.1))
                        .collect::<Vec<_>>(),
                )
            };
            TrainingRow {
                estimator: kind,
                rmse: of(|s| s.rmse),
                accuracy: of(|s| 100.0 * s.accuracy),
            }
        })
        .collect()
}

/// Each calibrated estimator's cross-validated RMSE and accuracy (%) by
/// subject: every subject has every estimator.
fn estimator_measures(protocol: &Protocol, cvs: &[SubjectCv]) -> Vec<(Kind, BySubject, BySubject)> {
    protocol
        .calibration
        .estimators
        .iter()
        .map(|&kind| {
            let mut rmse = BySubject::new();
            let mut acc = BySubject::new();
            for (k, s) in cvs.iter().enumerate() {
                if let Some(e) = s.per_estimator.iter().find(|e| e.0 == kind) {
                    let id = crate::simulate::cohort::id2(k as u32 + 1);
                    rmse.insert(id.clone(), e.1.mean.rmse);
                    acc.insert(id, 100.0 * e.1.mean.accuracy);
                }
            }
            (kind, rmse, acc)
        })
        .collect()
}

/// What the runs and their scores show.
struct Rows {
    estimators: Vec<EstimatorRow>,
    training: Vec<TrainingRow>,
    trials: Vec<TrialRow>,
    /// The rows with the reference's estimator in the loop.
    reference: Vec<TrialRow>,
    online: Vec<summary::OnlineRow>,
    paired: Vec<paired::PairedRow>,
    checks: Vec<summary::Check>,
}

/// The rows, the paired comparisons and the reference's findings checked.
fn summarize(
    protocol: &Protocol,
    closed: &[usize],
    in_loop: &[Kind],
    cvs: &[SubjectCv],
    sessions: &[Vec<SessionResult>],
    scores: &[crate::pi::aggregate::Score],
) -> Rows {
    let estimators = estimator_rows(protocol, cvs);
    let training = training_rows(in_loop, cvs);
    // Each closed-loop trial's measures by subject, for its row and the
    // paired comparisons, per estimator in the loop.
    let by_trial: Vec<Vec<TrialMeasures>> = (0..in_loop.len())
        .map(|k| {
            (0..closed.len())
                .map(|j| TrialMeasures::of(&id2(condition_of(protocol, closed, k, j)), scores))
                .collect()
        })
        .collect();
    let trials: Vec<TrialRow> = in_loop
        .iter()
        .enumerate()
        .flat_map(|(k, &kind)| {
            let by = &by_trial[k];
            closed.iter().enumerate().map(move |(j, &i)| {
                let cond = id2(condition_of(protocol, closed, k, j));
                trial_row(protocol, i, kind, &cond, scores, &by[j])
            })
        })
        .collect();
    let by_estimator = estimator_measures(protocol, cvs);
    let mut paired_rows = paired::estimators(&by_estimator);
    for (k, kind) in in_loop.iter().enumerate() {
        paired_rows.extend(paired::controllers(
            protocol,
            closed,
            &by_trial[k],
            &format!(
                "controllers, closed loop, {} in the loop{}",
                kind.name(),
                if k == 0 { "" } else { " (beyond the paper)" }
            ),
        ));
    }
    let reference: Vec<TrialRow> = trials
        .iter()
        .filter(|t| t.estimator == protocol.calibration.in_the_loop)
        .cloned()
        .collect();
    let published = protocol.published.as_ref();
    let (online, online_paired) = online_rows(protocol, sessions, closed, &by_trial[0], published);
    paired_rows.extend(online_paired);
    let mut checks = checks(&estimators, &reference, published, &training[0]);
    if let Some(n) = &protocol.calibration.non_inferiority {
        checks.extend(summary::non_inferiority(n, &by_estimator));
    }
    checks.extend(summary::online_checks(&online, &reference, published));
    Rows {
        estimators,
        training,
        trials,
        reference,
        online,
        paired: paired_rows,
        checks,
    }
}

/// Writes `summary.json`, the report and its HTML page beside it.
fn write_reports(summary: &Summary, opts: &ReproduceOptions, protocol: &Protocol) -> Result<()> {
    let json = serde_json::to_string_pretty(summary)
        .map_err(|e| Error::Data(format!("cannot encode the summary: {e}")))?;
    write_atomic(&opts.out.join("summary.json"), json.as_bytes())?;
    let md = report(summary, opts, protocol.published.as_ref());
    write_atomic(&summary.report, md.as_bytes())?;
    // The same report for a browser: its tables, checks and figures.
    let html = crate::html::markdown_page(
        &md,
        maud::html! { "Built by exobench " (crate::version::BUILD) ", seed " (summary.seed) "." },
    );
    write_atomic(&opts.out.join("report.html"), html.as_bytes())?;
    write_atomic(
        &opts.out.join(crate::html::STYLE_FILE),
        crate::html::STYLE.as_bytes(),
    )?;
    write_atomic(
        &opts.out.join(crate::html::SCRIPT_FILE),
        crate::html::SCRIPT.as_bytes(),
    )
}

/// Runs the whole reproduction; `progress(stage, done, total)`.
pub fn reproduce(
    opts: &ReproduceOptions,
    defs: &BTreeMap<String, Definition>,
    progress: &(dyn Fn(Stage, usize, usize) + Sync),
) -> Result<Summary> {
    let protocol = scaled_protocol(opts)?;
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
    let timings = Timings::default();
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
        calib,
        closed: (0..protocol.trials.len()).filter(|&i| i != calib).collect(),
        in_loop: loop_estimators(&protocol),
        timings: &timings,
        busy: AtomicUsize::new(0),
    };
    let figures_dir = opts.out.join("figures");
    prepare_folders(&ctx, &figures_dir)?;
    let scoring = score_options(opts, &ctx, subjects.len())?;
    let worked = run_subjects(&ctx, &subjects, opts.workers, defs, &scoring, progress)?;
    let (cvs, sessions) = (worked.cvs, worked.sessions);
    progress(Stage::Scoring, 0, 1);
    let scored = timings.time("scoring: files and tables", || {
        write_scoring(&ctx, &scoring, defs, worked.scored)
    })?;
    progress(Stage::Scoring, 1, 1);
    let rows = timings.time("summary", || {
        summarize(
            &protocol,
            &ctx.closed,
            &ctx.in_loop,
            &cvs,
            &sessions,
            &scored.scores,
        )
    });
    let figures = timings.time("figures", || {
        figures(
            &figures_dir,
            &protocol,
            &ctx.std,
            &cvs[0],
            &rows.reference,
            sessions.first().and_then(|s| s.first()).map(|r| &r.trace),
        )
    });
    let mut checks = rows.checks;
    if let Some(shipped) = shipped().filter(|s| s.applies_to(opts, subjects.len())) {
        for c in &mut checks {
            c.seeds = shipped.tally(&c.claim);
        }
    }
    let summary = Summary {
        in_the_loop: protocol.calibration.in_the_loop,
        subjects: subjects.len(),
        seed: sim.seed,
        estimators: rows.estimators,
        training: rows.training,
        trials: rows.trials,
        checks,
        online: rows.online,
        paired: rows.paired,
        figures,
        scores_dir: scored.dir.clone(),
        report: opts.out.join("report.md"),
        stages: Vec::new(),
    };
    timings.time("report", || write_reports(&summary, opts, &protocol))?;
    let summary = Summary {
        stages: timings.into_stages(),
        ..summary
    };
    Ok(summary)
}
