//! Datasets from standardized files: the six sagittal angles of a
//! `jointAngles` CSV (any lab's, through a column map) and φ from the
//! trial's gait events (left foot down only → −1, both → 0, right only →
//! +1). Samples where a foot's state is unknown (before its first or after
//! its last event) or neither foot is down are left out and counted.

use std::path::Path;

use crate::error::{Error, Result};
use crate::estimate::{Dataset, INPUTS};
use crate::format::{read_csv, GaitEvents, TimeColumn};
use crate::names;

/// The six inputs' names, as keys of a column map.
pub const INPUT_KEYS: [&str; INPUTS] = ["l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle"];

/// Which column of the angles file holds each input.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ColumnMap(pub [String; INPUTS]);

impl Default for ColumnMap {
    /// The standardized names (`l_hip_y`, …).
    fn default() -> Self {
        ColumnMap(names::JOINT_ANGLE_COLUMNS.map(str::to_owned))
    }
}

impl ColumnMap {
    /// Parses `l_hip=l_hip_x,l_knee=…`; inputs not given keep their default.
    pub fn parse(s: &str) -> Result<ColumnMap> {
        let mut m = ColumnMap::default();
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| Error::Usage(format!("column map: `{part}` is not input=column")))?;
            let i = INPUT_KEYS
                .iter()
                .position(|x| *x == k.trim())
                .ok_or_else(|| {
                    Error::Usage(format!(
                        "column map: unknown input `{k}`; the inputs are {}",
                        INPUT_KEYS.join(", ")
                    ))
                })?;
            m.0[i] = v.trim().to_owned();
        }
        Ok(m)
    }
}

/// What loading left out.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Loaded {
    /// The samples kept.
    pub data: Dataset,
    /// Samples without a known stance (outside the events, or no foot down).
    pub unlabelled: usize,
}

/// A foot's state over time from its heel strikes and toe offs.
struct Foot(Vec<(f64, bool)>);

impl Foot {
    fn new(hs: &[f64], to: &[f64]) -> Foot {
        let mut ev: Vec<(f64, bool)> = hs
            .iter()
            .map(|&t| (t, true))
            .chain(to.iter().map(|&t| (t, false)))
            .collect();
        ev.sort_by(|a, b| a.0.total_cmp(&b.0));
        Foot(ev)
    }

    /// Down (true), up (false), or unknown outside the events.
    fn at(&self, t: f64) -> Option<bool> {
        let last = self.0.last()?;
        if t < self.0[0].0 || t > last.0 {
            return None;
        }
        let i = self.0.partition_point(|e| e.0 <= t);
        Some(self.0[i.max(1) - 1].1)
    }
}

/// φ at `t` from both feet's states.
fn phase(left: &Foot, right: &Foot, t: f64) -> Option<f64> {
    match (left.at(t)?, right.at(t)?) {
        (true, false) => Some(-1.0),
        (true, true) => Some(0.0),
        (false, true) => Some(1.0),
        (false, false) => None,
    }
}

/// Trials from pairs of joint-angles and gait-events files, in order (for
/// cross-validation, one per subject), with their angles file.
pub fn load_pairs(
    angles: &[std::path::PathBuf],
    events: &[std::path::PathBuf],
    map: &ColumnMap,
    resample: Option<f64>,
) -> Result<Vec<(std::path::PathBuf, Loaded)>> {
    if angles.len() != events.len() {
        return Err(Error::Usage(format!(
            "{} joint-angles files but {} gait-events files: give one events file per angles file",
            angles.len(),
            events.len()
        )));
    }
    angles
        .iter()
        .zip(events)
        .map(|(a, e)| Ok((a.clone(), load(a, e, map, resample)?)))
        .collect()
}

/// The trials' samples as one training set, in order.
pub fn concat(trials: impl IntoIterator<Item = Loaded>) -> Dataset {
    let mut all = Dataset::default();
    for l in trials {
        all.rate_hz = l.data.rate_hz;
        all.x.extend(l.data.x);
        all.y.extend(l.data.y);
    }
    all
}

/// Loads angles and events; with `resample`, the angles are first
/// interpolated linearly onto a grid at that rate.
pub fn load(
    angles: &Path,
    events: &Path,
    map: &ColumnMap,
    resample: Option<f64>,
) -> Result<Loaded> {
    let f = read_csv(angles, TimeColumn::Required)?;
    let t = &f.table;
    let mut cols = Vec::with_capacity(INPUTS);
    for name in &map.0 {
        cols.push(t.column(name).ok_or_else(|| {
            Error::in_field(
                angles,
                name.as_str(),
                format!("no such column; the file has {}", t.columns.join(", ")),
            )
        })?);
    }
    if t.time.len() < 2 {
        return Err(Error::in_field(angles, names::TIME, "fewer than 2 samples"));
    }
    let (ev, _) = GaitEvents::read(events, None)?;
    let left = Foot::new(&ev.l_heel_strike, &ev.l_toe_off);
    let right = Foot::new(&ev.r_heel_strike, &ev.r_toe_off);
    let duration = t.time[t.time.len() - 1] - t.time[0];
    let mut out = Loaded::default();
    out.data.rate_hz =
        resample.unwrap_or((t.time.len() - 1) as f64 / duration.max(f64::MIN_POSITIVE));
    let mut push = |time: f64, x: [f64; INPUTS], line: usize| -> Result<()> {
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(Error::content(
                angles,
                crate::error::Place::Line(line as u64),
                map.0[i].as_str(),
                "missing or not a number",
            ));
        }
        match phase(&left, &right, time) {
            Some(p) => {
                out.data.x.push(x);
                out.data.y.push(p);
            }
            None => out.unlabelled += 1,
        }
        Ok(())
    };
    match resample {
        None => {
            for (i, &ti) in t.time.iter().enumerate() {
                push(ti, std::array::from_fn(|k| cols[k][i]), f.line(i) as usize)?;
            }
        }
        Some(rate) => {
            if !(rate > 0.0 && rate.is_finite()) {
                return Err(Error::Usage(format!(
                    "resampling at {rate} Hz: give a rate above 0"
                )));
            }
            let n = (duration * rate + 1e-9).floor() as usize + 1;
            let mut i = 0;
            for k in 0..n {
                let tk = t.time[0] + k as f64 / rate;
                while i + 2 < t.time.len() && t.time[i + 1] <= tk {
                    i += 1;
                }
                let (t0, t1) = (t.time[i], t.time[i + 1]);
                let a = if t1 > t0 {
                    ((tk - t0) / (t1 - t0)).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                push(
                    tk,
                    std::array::from_fn(|c| cols[c][i] + a * (cols[c][i + 1] - cols[c][i])),
                    f.line(i) as usize,
                )?;
            }
        }
    }
    Ok(out)
}
