//! One time step of a standardized trial as the trial indicators see it,
//! and the reader that joins a run's files into such steps.
//!
//! The driver's live scoring builds the same [`TrialSample`] from its tick,
//! so live and batch scoring push the same thing into the same indicators.

use std::path::{Path, PathBuf};

use crate::error::Result;
use crate::format::trial::{read_standard, FileKind, StandardFile};
use crate::format::Tolerance;
use crate::names;

/// One time step of a trial. Missing signals are NaN.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialSample {
    /// Time, s.
    pub time: f64,
    /// Ground-truth phase from the insoles: −1, 0 or +1.
    pub phi: f64,
    /// The estimator's φ̂.
    pub phi_hat: f64,
    /// Commanded torque of the actuated joints (l_hip, l_knee, r_hip,
    /// r_knee), N.m.
    pub torque_cmd: [f64; 4],
    /// Interaction force vector of each cuff (l_thigh, l_shin, r_thigh,
    /// r_shin), N.
    pub cuff_force: [[f64; 3]; 4],
}

impl Default for TrialSample {
    fn default() -> Self {
        TrialSample {
            time: f64::NAN,
            phi: f64::NAN,
            phi_hat: f64::NAN,
            torque_cmd: [f64::NAN; 4],
            cuff_force: [[f64::NAN; 3]; 4],
        }
    }
}

/// Reads a run's `phase.csv` (required), `jointTorques.csv` and the four
/// `wrench_<cuff>.csv` (when present) from `<prefix>_<type>.csv` and joins
/// them row by row. The files must share the time column (ingestion writes
/// them on one grid); a file that does not names its first differing line.
pub fn read_trial(prefix: &Path) -> Result<Vec<TrialSample>> {
    let path = |kind: &FileKind| -> PathBuf {
        PathBuf::from(format!("{}_{}.csv", prefix.display(), kind.type_name()))
    };
    let tol = Tolerance::default();
    let phase_path = path(&FileKind::Phase);
    let phase = read_standard(&phase_path, FileKind::Phase, tol)?;
    let time = phase.table.time.clone();
    let mut out: Vec<TrialSample> = time
        .iter()
        .map(|&t| TrialSample {
            time: t,
            ..TrialSample::default()
        })
        .collect();
    let col = |f: &StandardFile, name: &str| f.table.column(name).map(<[f64]>::to_vec);
    let phi = col(&phase, names::PHASE).unwrap_or_default();
    let phi_hat = col(&phase, names::PHASE_ESTIMATE);
    for (i, s) in out.iter_mut().enumerate() {
        s.phi = phi[i];
        s.phi_hat = phi_hat.as_ref().map_or(f64::NAN, |v| v[i]);
    }
    let optional = |kind: FileKind| -> Result<Option<StandardFile>> {
        let p = path(&kind);
        if !p.exists() {
            return Ok(None);
        }
        let f = read_standard(&p, kind, tol)?;
        crate::format::table::same_time(&p, &time, &f.table.time)?;
        Ok(Some(f))
    };
    if let Some(f) = optional(FileKind::JointTorques)? {
        for (j, c) in names::JOINT_TORQUE_COLUMNS[4..].iter().enumerate() {
            if let Some(v) = f.table.column(c) {
                for (s, x) in out.iter_mut().zip(v) {
                    s.torque_cmd[j] = *x;
                }
            }
        }
    }
    for (k, cuff) in names::CUFFS.iter().enumerate() {
        if let Some(f) = optional(FileKind::Wrench((*cuff).to_owned()))? {
            for (a, c) in names::WRENCH_COLUMNS[..3].iter().enumerate() {
                let v = f.table.column(c).unwrap_or_default();
                for (s, x) in out.iter_mut().zip(v) {
                    s.cuff_force[k][a] = *x;
                }
            }
        }
    }
    Ok(out)
}
