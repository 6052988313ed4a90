//! `exobench simulate`: the cohort of a protocol as session recordings.
//!
//! For every subject and every trial of the protocol, one simulated session
//! through the driver, recorded to `subject_XX_cond_YY_run_01_session.mcap`; plus
//! `subject_XX_info.yaml` per subject and `condition_YY.yaml` per trial.
//! Subjects run in parallel; each file depends only on the seed, the subject
//! and the trial, so the same seed gives the same bytes however the work is
//! scheduled.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::config::protocol::Protocol;
use crate::config::testbed::{SimTestbed, Testbed};
use crate::error::{Error, Result};
use crate::format::{Condition, SubjectInfo, TrialName};
use crate::names::meta;
use crate::record::McapRecorder;
use crate::sim::subject::{cohort, Subject};
use crate::simulate::session::{profile_of, TrialSpec};
use crate::tick::Backpressure;

/// What `simulate` runs.
#[derive(Debug, Clone)]
pub struct SimulateOptions {
    /// The protocol file.
    pub protocol: PathBuf,
    /// The simulated testbed file.
    pub testbed: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Subjects to simulate (default: the protocol's).
    pub subjects: Option<u32>,
    /// Seed (default: the testbed's).
    pub seed: Option<u64>,
    /// Worker threads.
    pub workers: usize,
    /// Ends the cohort early, between sessions: those under way end (their
    /// recordings are whole), no other starts.
    pub cancel: crate::work::Cancel,
}

/// What `simulate` wrote.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SimulateSummary {
    /// Recordings written.
    pub recordings: Vec<PathBuf>,
    /// Driver ticks over all sessions.
    pub ticks: u64,
    /// Simulated time over all sessions, s.
    pub simulated_s: f64,
}

/// One finished session: the recording, its ticks and its simulated duration.
type Session = (PathBuf, u64, f64);

/// Two-digit identifiers as EUROBENCH files use them.
pub fn id2(n: u32) -> String {
    format!("{n:02}")
}

/// Runs the cohort. `progress(done, total)` is called after each session.
pub fn simulate(
    opts: &SimulateOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SimulateSummary> {
    let protocol = Protocol::load(&opts.protocol)?;
    let (mut sim, testbed) = SimTestbed::load(&opts.testbed)?;
    if let Some(s) = opts.seed {
        sim.seed = s;
    }
    let n = opts.subjects.unwrap_or(protocol.subjects);
    if n == 0 {
        return Err(Error::Usage("a cohort has at least 1 subject".into()));
    }
    let subjects = cohort(&sim.population, sim.seed, n, sim.sensors.fsr_gain_sd);
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::io(&opts.out, e))?;
    write_conditions(&protocol, &opts.out)?;
    let total = subjects.len() * protocol.trials.len();
    let done = AtomicUsize::new(0);
    let runs = crate::work::map_ordered_until(
        &subjects,
        opts.workers,
        &opts.cancel,
        "simulating subjects",
        |subject| {
            run_subject(
                &protocol,
                &sim,
                &testbed,
                subject,
                &opts.out,
                &opts.cancel,
                &|| progress(done.fetch_add(1, Ordering::Relaxed) + 1, total),
            )
        },
    )?;
    let mut summary = SimulateSummary::default();
    for files in runs {
        for (p, ticks, secs) in files? {
            summary.recordings.push(p);
            summary.ticks += ticks;
            summary.simulated_s += secs;
        }
    }
    Ok(summary)
}

/// Writes `subject_XX_info.yaml` of a virtual subject into `out`.
pub fn write_subject_info(subject: &Subject, sim: &SimTestbed, out: &Path) -> Result<()> {
    let sid = id2(subject.id);
    SubjectInfo {
        id: sid.clone(),
        age: Some(subject.age),
        gender: None,
        height_m: Some((subject.height_m * 1000.0).round() / 1000.0),
        mass_kg: Some((subject.mass_kg * 10.0).round() / 10.0),
        leg_length_m: Some((subject.leg_length_m * 1000.0).round() / 1000.0),
        extra: vec![(
            "source".into(),
            format!("exobench virtual cohort, seed {}", sim.seed),
        )],
    }
    .write(&out.join(format!("subject_{sid}_info.yaml")))
}

/// Writes `condition_YY.yaml` for every trial of `protocol` into `out`.
pub fn write_conditions(protocol: &Protocol, out: &Path) -> Result<()> {
    for (i, trial) in protocol.trials.iter().enumerate() {
        write_condition(protocol, trial, &trial.id, &id2(i as u32 + 1), out)?;
    }
    Ok(())
}

/// Writes condition `cond`'s file: `trial` walked, under the name `id`.
pub fn write_condition(
    protocol: &Protocol,
    trial: &crate::config::protocol::Trial,
    id: &str,
    cond: &str,
    out: &Path,
) -> Result<()> {
    let params = protocol.controller_of(trial);
    let c = Condition {
        controller: params.kind.name().to_owned(),
        speed_kmh: (trial.speeds_kmh.len() == 1).then(|| trial.speeds_kmh[0]),
        terrain: trial.terrain.name().to_owned(),
        protocol_id: protocol.id.clone(),
        protocol_version: protocol.version.clone(),
        extra: vec![("trial".into(), id.to_owned())],
    };
    c.write(&out.join(format!("condition_{cond}.yaml")))
}

/// The metadata a session recording of `trial` (condition `cond`) carries.
pub fn session_meta(
    protocol: &Protocol,
    sim: &SimTestbed,
    testbed: &Testbed,
    subject: &Subject,
    cond: &str,
    trial: &crate::config::protocol::Trial,
) -> BTreeMap<String, String> {
    let params = protocol.controller_of(trial);
    BTreeMap::from([
        (meta::SUBJECT.to_owned(), id2(subject.id)),
        (meta::CONDITION.to_owned(), cond.to_owned()),
        (meta::TRIAL.to_owned(), trial.id.clone()),
        (meta::CONTROLLER.to_owned(), params.kind.name().to_owned()),
        (
            meta::CONTROLLER_PARAMS.to_owned(),
            serde_json::to_string(&params).unwrap_or_default(),
        ),
        (
            "protocol".to_owned(),
            format!("{} {}", protocol.id, protocol.version),
        ),
        (meta::TESTBED.to_owned(), testbed.name.clone()),
        ("seed".to_owned(), sim.seed.to_string()),
    ])
}

fn run_subject(
    protocol: &Protocol,
    sim: &SimTestbed,
    testbed: &Testbed,
    subject: &Subject,
    out: &Path,
    cancel: &crate::work::Cancel,
    step: &dyn Fn(),
) -> Result<Vec<Session>> {
    let sid = id2(subject.id);
    write_subject_info(subject, sim, out)?;
    let mut files = Vec::new();
    for (i, trial) in protocol.trials.iter().enumerate() {
        let cond = id2(i as u32 + 1);
        cancel.check(|| format!("simulating subject {sid} before condition {cond}"))?;
        let name = TrialName::new(&sid, &cond, "01", "session", "mcap");
        let path = out.join(name.to_string());
        let params = protocol.controller_of(trial);
        let spec = TrialSpec {
            sim,
            testbed,
            subject,
            profile: profile_of(protocol, trial, subject),
            params,
            stream: i as u64 + 1,
        };
        let meta = session_meta(protocol, sim, testbed, subject, &cond, trial);
        let mut rec = McapRecorder::create(&path, meta, Backpressure::Block)?;
        let stats = spec.run(&mut rec)?;
        let summary = rec.finish()?;
        files.push((summary.path, stats.ticks, spec.profile.duration()));
        step();
    }
    Ok(files)
}
