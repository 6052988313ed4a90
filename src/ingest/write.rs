//! A segment written as standardized files: its tables (on every core),
//! and the ground-truth phase and gait events from the feet's contact.

use std::path::{Path, PathBuf};

use super::Source;
use crate::error::{Error, Result};
use crate::format::events::GaitEvents;
use crate::format::trial::{write_standard, FileKind};
use crate::format::{Table, TrialName};
use crate::names;
use crate::phase::{ContactDetector, InsolePhase};
use crate::read::align::Segment;

/// φ and gait events from each foot's vertical force (sole total or force
/// plate), with contact hysteresis `on`/`off` N, as [`InsolePhase`] does it.
pub fn contact_phase(
    time: &[f64],
    left: &[f64],
    right: &[f64],
    on: f64,
    off: f64,
) -> (Vec<f64>, GaitEvents) {
    let mut feet = [ContactDetector::new(on, off), ContactDetector::new(on, off)];
    let mut ev = GaitEvents::default();
    let mut phase = Vec::with_capacity(time.len());
    let mut last = crate::phase::DOUBLE_STANCE;
    for i in 0..time.len() {
        let mut contact = [false; 2];
        for (k, force) in [left[i], right[i]].into_iter().enumerate() {
            let before = feet[k].contact();
            let now = feet[k].update(force);
            contact[k] = now;
            // The first sample only sets the initial state (detectors start in contact).
            if i > 0 && now != before {
                let list = match (k, now) {
                    (0, true) => &mut ev.l_heel_strike,
                    (0, false) => &mut ev.l_toe_off,
                    (_, true) => &mut ev.r_heel_strike,
                    (_, false) => &mut ev.r_toe_off,
                };
                list.push(time[i]);
            }
        }
        last = InsolePhase::phase_of(contact, last);
        phase.push(last);
    }
    (phase, ev)
}

pub(super) fn write_segment(
    out: &Path,
    run: &TrialName,
    seg: &Segment,
    channels: &[crate::config::ingest_map::Channel],
    src: &Source,
    plates: Option<(&[f64], &[f64])>,
) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let mut tables: Vec<(PathBuf, FileKind, Table)> = Vec::new();
    // Group the channels by standardized file.
    let mut kinds: Vec<FileKind> = Vec::new();
    for c in channels {
        if !kinds.contains(&c.kind) {
            kinds.push(c.kind.clone());
        }
    }
    let column = |kind: &FileKind, col: &str| {
        channels
            .iter()
            .position(|c| &c.kind == kind && c.column == col)
            .map(|i| &seg.values[i])
    };
    let mut insoles: Option<Vec<[f64; 8]>> = None;
    for kind in &kinds {
        if *kind == FileKind::Phase {
            continue;
        }
        let mut t = Table {
            time: seg.time.clone(),
            ..Table::default()
        };
        for col in kind.required() {
            let v = column(kind, col).ok_or_else(|| {
                Error::in_field(
                    &src.path,
                    "ingest",
                    format!(
                        "{} needs `{col}`, which the map does not give",
                        kind.type_name()
                    ),
                )
            })?;
            t.columns.push((*col).to_owned());
            t.data.push(v.clone());
        }
        for col in kind.optional() {
            if let Some(v) = column(kind, col) {
                t.columns.push((*col).to_owned());
                t.data.push(v.clone());
            }
        }
        if *kind == FileKind::Insoles {
            insoles = Some(
                (0..seg.time.len())
                    .map(|i| std::array::from_fn(|k| t.data[k][i]))
                    .collect(),
            );
        }
        let p = out.join(run.with_kind(&kind.type_name(), "csv").to_string());
        tables.push((p, kind.clone(), t));
    }
    let feet: Option<(Vec<f64>, Vec<f64>, f64, f64)> = match (plates, insoles) {
        (Some((l, r)), _) => {
            let th = src.map.contact.as_ref().map_or(20.0, |c| c.threshold_n);
            Some((l.to_vec(), r.to_vec(), th, th))
        }
        (None, Some(fsr)) => Some((
            fsr.iter().map(|f| f[..4].iter().sum()).collect(),
            fsr.iter().map(|f| f[4..].iter().sum()).collect(),
            src.contact.0,
            src.contact.1,
        )),
        (None, None) => None,
    };
    if let Some((l, r, on, off)) = feet {
        let (phase, ev) = contact_phase(&seg.time, &l, &r, on, off);
        let mut t = Table {
            time: seg.time.clone(),
            columns: vec![names::PHASE.into()],
            data: vec![phase],
        };
        if let Some(est) = column(&FileKind::Phase, names::PHASE_ESTIMATE) {
            t.columns.push(names::PHASE_ESTIMATE.into());
            t.data
                .push(est.iter().map(|x| x.clamp(-1.0, 1.0)).collect());
        }
        let p = out.join(run.with_kind(names::TYPE_PHASE, "csv").to_string());
        tables.push((p, FileKind::Phase, t));
        let p = out.join(run.with_kind(names::TYPE_GAIT_EVENTS, "yaml").to_string());
        ev.write(&p)?;
        files.push(p);
    }
    write_tables(&tables)?;
    files.splice(0..0, tables.into_iter().map(|(p, _, _)| p));
    Ok(files)
}

/// Writes a trial's tables on every core (formatting the numbers is most of
/// an ingest's time after the reading); the first error in table order wins.
pub(super) fn write_tables(tables: &[(PathBuf, FileKind, Table)]) -> Result<()> {
    let workers = crate::work::cores();
    crate::work::map_ordered(tables, workers, |(p, k, t)| write_standard(p, k, t))
        .into_iter()
        .collect()
}
