//! The reproduction's one queue of jobs: every subject's calibration, its
//! closed-loop trials and online sessions, and the scoring of its runs,
//! each job waiting for the ones it needs ([`run_subjects`]).

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

use crate::config::pi_definition::Definition;
use crate::error::Result;
use crate::estimate::AnyModel;
use crate::pi::engine::{RunScores, ScoreOptions};
use crate::sim::subject::Subject;
use crate::simulate::cohort::write_subject_info;
use crate::work::Ended;

use super::online::{online_session, SessionResult};
use super::scoring::score_subject;
use super::summary::SubjectCv;
use super::{calibrate, condition_of, record_and_ingest, Ctx, Stage};

/// Every subject's calibration, closed-loop trials and online sessions,
/// and the scoring of its runs, as jobs of the one queue on `workers`
/// threads: the calibrations in subject order, the online sessions per
/// session, per subject, and every run scored.
///
/// Longest work first: every calibration (cross-validation, the bulk of
/// the work), then each subject's closed-loop trials and online sessions,
/// one job each, then each subject's scoring. A job waits for the ones it
/// needs (a trial for its subject's models, a scoring for its subject's
/// trials), which the queue has handed out before it; so the last jobs
/// are short ones, and no core idles while one subject ends.
pub(super) fn run_subjects(
    ctx: &Ctx<'_>,
    subjects: &[Subject],
    workers: usize,
    defs: &BTreeMap<String, Definition>,
    scoring: &ScoreOptions,
    progress: &(dyn Fn(Stage, usize, usize) + Sync),
) -> Result<Worked> {
    let (protocol, seed) = (ctx.protocol, ctx.sim.seed);
    let (calib, closed, in_loop) = (ctx.calib, &ctx.closed, &ctx.in_loop);
    let (calibrated, looped) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let n = subjects.len();
    let total_loop = n * closed.len() * in_loop.len();
    let jobs = jobs(n, in_loop.len(), closed.len(), protocol.online.len());
    let ended = Ended::new(jobs.len());
    let models: Vec<OnceLock<Vec<AnyModel>>> = subjects.iter().map(|_| OnceLock::new()).collect();
    let run = |job: &Job| -> Done {
        // A subject's trials and sessions run only once its calibration
        // has succeeded (see below), which set its models.
        let models_of = |i: usize| models[i].get().expect("a calibrated subject's models");
        match *job {
            Job::Calibrate(i) => Done::Calibrated((|| {
                write_subject_info(&subjects[i], ctx.sim, &ctx.std)?;
                let (cv, m) = calibrate(ctx, &subjects[i], calib, seed)?;
                let _ = models[i].set(m);
                progress(
                    Stage::Calibration,
                    calibrated.fetch_add(1, Ordering::Relaxed) + 1,
                    n,
                );
                Ok(cv)
            })()),
            Job::Loop(i, k, j) => Done::Looped((|| {
                let cond = condition_of(protocol, closed, k, j);
                let stage = format!("closed loop with {}", in_loop[k].name());
                let model = Some((in_loop[k], &models_of(i)[k]));
                record_and_ingest(ctx, &subjects[i], closed[j], cond, model, &stage)?;
                progress(
                    Stage::ClosedLoop,
                    looped.fetch_add(1, Ordering::Relaxed) + 1,
                    total_loop,
                );
                Ok(())
            })()),
            Job::Online(i, k) => {
                let o = &protocol.online[k];
                Done::Online(
                    k,
                    ctx.timings.time(&format!("online: {}", o.id), || {
                        online_session(ctx, &subjects[i], k, o, in_loop, models_of(i), defs)
                    }),
                )
            }
            Job::Score(i) => Done::Scored(ctx.timings.time("scoring", || {
                score_subject(&ctx.std, &subjects[i], scoring, defs)
            })),
        }
    };
    let done = crate::work::map_ordered(jobs.iter().enumerate(), workers, |(at, job)| {
        let guard = ended.guard(at);
        // What this job needs has been handed out already: wait for it;
        // if it failed, its error is reported, and this job has nothing to do.
        if !needs(&jobs, at).all(|before| ended.wait(before)) {
            return Done::Skipped;
        }
        ctx.busy.fetch_add(1, Ordering::Relaxed);
        let d = run(job);
        ctx.busy.fetch_sub(1, Ordering::Relaxed);
        if d.ok() {
            guard.succeeded();
        }
        d
    });
    let mut worked = Worked {
        cvs: Vec::new(),
        sessions: protocol.online.iter().map(|_| Vec::new()).collect(),
        scored: Vec::new(),
    };
    for d in done {
        match d {
            Done::Calibrated(r) => worked.cvs.push(r?),
            Done::Looped(r) => r?,
            Done::Online(k, r) => worked.sessions[k].push(r?),
            Done::Scored(r) => worked.scored.extend(r?),
            Done::Skipped => {}
        }
    }
    Ok(worked)
}

/// The queue's jobs, in order (see [`run_subjects`]), for `n` subjects.
fn jobs(n: usize, in_loop: usize, closed: usize, online: usize) -> Vec<Job> {
    let mut jobs: Vec<Job> = (0..n).map(Job::Calibrate).collect();
    for i in 0..n {
        for k in 0..in_loop {
            jobs.extend((0..closed).map(|j| Job::Loop(i, k, j)));
        }
        jobs.extend((0..online).map(|k| Job::Online(i, k)));
    }
    jobs.extend((0..n).map(Job::Score));
    jobs
}

/// The jobs that job `at` waits for, by their place in `jobs`: a
/// subject's trials and sessions need its calibration, its scoring its
/// trials.
fn needs(jobs: &[Job], at: usize) -> impl Iterator<Item = usize> + '_ {
    let subject = |j: &Job| match *j {
        Job::Calibrate(i) | Job::Loop(i, ..) | Job::Online(i, _) | Job::Score(i) => i,
    };
    let i = subject(&jobs[at]);
    jobs[..at].iter().enumerate().filter_map(move |(b, job)| {
        let needed = matches!(
            (&jobs[at], job),
            (Job::Loop(..) | Job::Online(..), Job::Calibrate(_)) | (Job::Score(_), Job::Loop(..))
        );
        (needed && subject(job) == i).then_some(b)
    })
}

/// A job of [`run_subjects`]'s queue, by subject index.
enum Job {
    /// Record, ingest and calibrate: cross-validation, and the models for
    /// the loop.
    Calibrate(usize),
    /// One closed-loop trial: the subject's k-th model in the loop (`k`)
    /// on the j-th closed-loop trial (`j`).
    Loop(usize, usize, usize),
    /// One online session.
    Online(usize, usize),
    /// Scoring the subject's runs.
    Score(usize),
}

/// What a [`Job`] gave.
enum Done {
    Calibrated(Result<SubjectCv>),
    Looped(Result<()>),
    /// The session's place in the protocol, and its result.
    Online(usize, Result<SessionResult>),
    Scored(Result<Vec<RunScores>>),
    /// A job it needed failed.
    Skipped,
}

impl Done {
    fn ok(&self) -> bool {
        match self {
            Done::Calibrated(r) => r.is_ok(),
            Done::Looped(r) => r.is_ok(),
            Done::Online(_, r) => r.is_ok(),
            Done::Scored(r) => r.is_ok(),
            Done::Skipped => false,
        }
    }
}

/// What [`run_subjects`] gives: per subject, its calibration and its
/// online sessions (per session), and every run scored.
pub(super) struct Worked {
    pub(super) cvs: Vec<SubjectCv>,
    pub(super) sessions: Vec<Vec<SessionResult>>,
    pub(super) scored: Vec<RunScores>,
}
