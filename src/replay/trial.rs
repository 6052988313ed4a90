//! A standardized trial replayed: its files read back onto one grid of
//! ticks.

use std::path::{Path, PathBuf};

use super::RecordedTick;
use crate::device::{SensorFrame, ACTUATED};
use crate::error::{Error, Result};
use crate::format::trial::{read_standard, FileKind};
use crate::format::Tolerance;
use crate::names::{self, CUFFS};

/// A standardized trial's ticks: its frames on the trial's grid
/// (angles from `jointAngles.csv`, deg → rad; velocities by central
/// differences, as the files hold none; FSRs from `insoles.csv`;
/// measured and commanded torques from `jointTorques.csv` and cuff
/// wrenches from `wrench_<cuff>.csv` where present). Every tick is a
/// new frame. The commands are compared with the `_cmd` columns; the
/// comparison cannot be bit for bit (the files are interpolated onto
/// the grid and rounded), see [`super::Comparison::rms_nm`].
pub(super) fn ticks(prefix: &Path) -> Result<Vec<RecordedTick>> {
    let file =
        |kind: &FileKind| PathBuf::from(format!("{}_{}.csv", prefix.display(), kind.type_name()));
    let tol = Tolerance::default();
    let angles_path = file(&FileKind::JointAngles);
    let angles = read_standard(&angles_path, FileKind::JointAngles, tol)?;
    let time = angles.table.time.clone();
    let n = time.len();
    let mut ticks: Vec<RecordedTick> = (0..n)
        .map(|i| RecordedTick {
            frame: SensorFrame {
                seq: i as u64,
                time: time[i],
                ..SensorFrame::default()
            },
            fresh: true,
            command: [f64::NAN; ACTUATED],
            mode: None,
            host_time: time[i] - time[0],
        })
        .collect();
    for (j, c) in names::JOINT_ANGLE_COLUMNS.iter().enumerate() {
        let v = angles.table.column(c).unwrap_or_default();
        for (t, x) in ticks.iter_mut().zip(v) {
            t.frame.q[j] = x.to_radians();
        }
    }
    for i in 0..n {
        let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
        let dt = time[b] - time[a];
        for j in 0..6 {
            ticks[i].frame.qd[j] = if dt > 0.0 {
                (ticks[b].frame.q[j] - ticks[a].frame.q[j]) / dt
            } else {
                0.0
            };
        }
    }
    let aligned = |kind: FileKind| -> Result<Option<crate::format::trial::StandardFile>> {
        let p = file(&kind);
        if !p.exists() {
            return Ok(None);
        }
        let f = read_standard(&p, kind, tol)?;
        crate::format::table::same_time(&p, &time, &f.table.time)?;
        Ok(Some(f))
    };
    let insoles_path = file(&FileKind::Insoles);
    let insoles = aligned(FileKind::Insoles)?.ok_or_else(|| {
        Error::in_field(
            &insoles_path,
            "",
            "a replay needs the insoles (the driver's φ comes from them)",
        )
    })?;
    for (k, c) in names::INSOLE_COLUMNS.iter().enumerate() {
        let v = insoles.table.column(c).unwrap_or_default();
        for (t, x) in ticks.iter_mut().zip(v) {
            t.frame.fsr[k] = *x;
        }
    }
    if let Some(f) = aligned(FileKind::JointTorques)? {
        for (k, c) in names::JOINT_TORQUE_COLUMNS.iter().enumerate() {
            if let Some(v) = f.table.column(c) {
                for (t, x) in ticks.iter_mut().zip(v) {
                    if k < ACTUATED {
                        t.frame.torque[k] = *x;
                    } else {
                        t.command[k - ACTUATED] = *x;
                    }
                }
            }
        }
    }
    for (c, cuff) in CUFFS.iter().enumerate() {
        if let Some(f) = aligned(FileKind::Wrench((*cuff).to_owned()))? {
            for (k, col) in names::WRENCH_COLUMNS.iter().enumerate() {
                if let Some(v) = f.table.column(col) {
                    for (t, x) in ticks.iter_mut().zip(v) {
                        t.frame.wrench[c][k] = *x;
                    }
                }
            }
        }
    }
    if ticks.is_empty() {
        return Err(Error::in_field(
            &angles_path,
            names::TIME,
            "no rows to replay",
        ));
    }
    Ok(ticks)
}
