//! The standardized CSV types of a run and their readers and writers.
//!
//! | type | columns (after `time`, s) | unit |
//! |---|---|---|
//! | `jointAngles` | `l_hip_y l_knee_y l_ankle_y r_hip_y r_knee_y r_ankle_y` | deg, flexion (ankle: dorsiflexion) positive |
//! | `jointTorques` | measured `l_hip_y l_knee_y r_hip_y r_knee_y`, commanded the same with `_cmd` | N.m |
//! | `insoles` | `l_heel l_met1 l_met5 l_toe r_heel r_met1 r_met5 r_toe` | N |
//! | `wrench_<cuff>` | `force_x force_y force_z torque_x torque_y torque_z` | N, N.m |
//! | `phase` | `phase` (ground truth), optional `phase_estimate` | −1, 0, +1 |
//!
//! Joint angles from other labs are mapped onto these columns by
//! [`AngleSource`]: the lab's sagittal axis suffix (`_x`, `_y`, `_z`) or
//! explicit column names, and the declared unit.

use std::path::Path;

use crate::error::{Error, Result};
use crate::format::table::{read_csv, write_csv, CsvFile, Table, TimeColumn};
use crate::format::validate::{
    check_time, require_bounds, require_columns, require_finite, require_numbers, Sampling,
    Tolerance,
};
use crate::names;

/// A standardized CSV file type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FileKind {
    /// `jointAngles.csv`.
    JointAngles,
    /// `jointTorques.csv`.
    JointTorques,
    /// `insoles.csv`.
    Insoles,
    /// `wrench_<cuff>.csv`; the cuff name as in the file name.
    Wrench(String),
    /// `phase.csv`.
    Phase,
}

/// Physical bound on any joint angle, degrees: beyond it a value is a unit
/// or wrapping error, whatever the joint.
pub const ANGLE_LIMIT_DEG: f64 = 180.0;

impl FileKind {
    /// The kind named by a file type, if it is one of the standardized CSV types.
    pub fn from_type(kind: &str) -> Option<FileKind> {
        match kind {
            names::TYPE_JOINT_ANGLES => Some(FileKind::JointAngles),
            names::TYPE_JOINT_TORQUES => Some(FileKind::JointTorques),
            names::TYPE_INSOLES => Some(FileKind::Insoles),
            names::TYPE_PHASE => Some(FileKind::Phase),
            k => k
                .strip_prefix(names::TYPE_WRENCH)
                .and_then(|c| c.strip_prefix('_'))
                .filter(|c| !c.is_empty())
                .map(|c| FileKind::Wrench(c.to_owned())),
        }
    }

    /// The file type as in file names.
    pub fn type_name(&self) -> String {
        match self {
            FileKind::JointAngles => names::TYPE_JOINT_ANGLES.into(),
            FileKind::JointTorques => names::TYPE_JOINT_TORQUES.into(),
            FileKind::Insoles => names::TYPE_INSOLES.into(),
            FileKind::Wrench(c) => format!("{}_{c}", names::TYPE_WRENCH),
            FileKind::Phase => names::TYPE_PHASE.into(),
        }
    }

    /// Columns every file of this kind must have, in file order.
    pub fn required(&self) -> &'static [&'static str] {
        match self {
            FileKind::JointAngles => &names::JOINT_ANGLE_COLUMNS,
            // Measured torques; a lab's inverse dynamics has no command.
            FileKind::JointTorques => &names::JOINT_TORQUE_COLUMNS[..4],
            FileKind::Insoles => &names::INSOLE_COLUMNS,
            FileKind::Wrench(_) => &names::WRENCH_COLUMNS,
            FileKind::Phase => &names::PHASE_COLUMNS[..1],
        }
    }

    /// Whether a trial may lack this file: only the cuffs and the torques,
    /// since each feeds only the indicators that read it, where φ (the
    /// insoles) and the angles (φ̂'s) feed them all. A live grid leaves such
    /// a channel out when it does not come; ingest, when it has no samples.
    pub fn can_be_left_out(&self) -> bool {
        matches!(self, FileKind::Wrench(_) | FileKind::JointTorques)
    }

    /// Columns a file of this kind may add.
    pub fn optional(&self) -> &'static [&'static str] {
        match self {
            FileKind::Phase => &names::PHASE_COLUMNS[1..],
            FileKind::JointTorques => &names::JOINT_TORQUE_COLUMNS[4..],
            _ => &[],
        }
    }
}

/// A standardized file, read and validated.
#[derive(Debug, Clone)]
pub struct StandardFile {
    /// The kind.
    pub kind: FileKind,
    /// The table, columns in standard order.
    pub table: Table,
    /// What the time column says.
    pub sampling: Sampling,
}

/// Reads a standardized file of `kind` and validates it: time, required
/// columns complete, angles within ±180°, phase within [−1, 1].
pub fn read_standard(path: &Path, kind: FileKind, tol: Tolerance) -> Result<StandardFile> {
    let f = read_csv(path, TimeColumn::Required)?;
    validate_standard(&f, &kind, tol)?;
    let mut table = Table {
        time: f.table.time.clone(),
        ..Table::default()
    };
    for c in kind.required().iter().chain(kind.optional()) {
        if let Some(v) = f.table.column(c) {
            table.columns.push((*c).to_owned());
            table.data.push(v.to_vec());
        }
    }
    let sampling = check_time(&f, tol)?;
    Ok(StandardFile {
        kind,
        table,
        sampling,
    })
}

fn validate_standard(f: &CsvFile, kind: &FileKind, tol: Tolerance) -> Result<()> {
    check_time(f, tol)?;
    let known: Vec<&str> = kind
        .required()
        .iter()
        .chain(kind.optional())
        .copied()
        .collect();
    require_numbers(f, &known)?;
    require_columns(f, kind.required())?;
    for c in kind.required() {
        require_finite(f, c)?;
    }
    match kind {
        FileKind::JointAngles => {
            for c in kind.required() {
                require_bounds(f, c, -ANGLE_LIMIT_DEG, ANGLE_LIMIT_DEG, "deg")?;
            }
        }
        FileKind::Phase => {
            for c in names::PHASE_COLUMNS {
                if f.table.column(c).is_some() {
                    require_bounds(f, c, -1.0, 1.0, "")?;
                }
            }
            if let Some(v) = f.table.column(names::PHASE) {
                if let Some(i) = v.iter().position(|x| ![-1.0, 0.0, 1.0].contains(x)) {
                    return Err(Error::content(
                        &f.path,
                        crate::error::Place::Line(f.line(i)),
                        names::PHASE,
                        "the ground-truth phase must be -1, 0 or 1",
                    ));
                }
            }
        }
        _ => {}
    }
    Ok(())
}

/// Writes a standardized file: the table must hold exactly the kind's
/// required columns (plus optional ones) in standard order.
pub fn write_standard(path: &Path, kind: &FileKind, table: &Table) -> Result<()> {
    let req = kind.required();
    let opt = kind.optional();
    let ok = table.columns.len() >= req.len()
        && table.columns.iter().zip(req).all(|(a, b)| a == b)
        && table.columns[req.len()..]
            .iter()
            .zip(opt)
            .all(|(a, b)| a == b)
        && table.columns.len() <= req.len() + opt.len();
    if !ok {
        return Err(Error::Usage(format!(
            "{}: a {} file has columns {}; got {}",
            path.display(),
            kind.type_name(),
            req.iter()
                .chain(opt)
                .copied()
                .collect::<Vec<_>>()
                .join(", "),
            table.columns.join(", ")
        )));
    }
    write_csv(path, table)
}

/// Unit of angles in a source file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AngleUnit {
    /// Degrees.
    #[default]
    Degrees,
    /// Radians.
    Radians,
}

/// How a lab's joint-angle file maps onto the standardized columns.
#[derive(Debug, Clone, PartialEq)]
pub struct AngleSource {
    /// Source column for each of [`names::JOINT_ANGLE_COLUMNS`], in order.
    pub columns: [String; 6],
    /// Declared unit of the source.
    pub unit: AngleUnit,
}

impl AngleSource {
    /// The EUROBENCH layout `<side>_<joint>_<axis>` with the lab's sagittal axis.
    pub fn sagittal_axis(axis: char, unit: AngleUnit) -> Self {
        let cols = names::JOINT_ANGLE_COLUMNS.map(|c| {
            let stem = c.strip_suffix("_y").unwrap_or(c);
            format!("{stem}_{axis}")
        });
        AngleSource {
            columns: cols,
            unit,
        }
    }
}

impl AngleSource {
    /// Applies `std=source` pairs (comma-separated), e.g.
    /// `l_hip_y=hip_flexion_l,l_knee_y=knee_angle_l`, on top of `self`.
    pub fn with_map(mut self, map: &str) -> Result<Self> {
        for pair in map.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (std_name, src) = pair
                .split_once('=')
                .map(|(a, b)| (a.trim(), b.trim()))
                .filter(|(a, b)| !a.is_empty() && !b.is_empty())
                .ok_or_else(|| {
                    Error::Usage(format!("angle map entry `{pair}` is not `standard=source`"))
                })?;
            let i = names::JOINT_ANGLE_COLUMNS
                .iter()
                .position(|c| *c == std_name)
                .ok_or_else(|| {
                    Error::Usage(format!(
                        "angle map: `{std_name}` is not a standardized column ({})",
                        names::JOINT_ANGLE_COLUMNS.join(", ")
                    ))
                })?;
            self.columns[i] = src.to_owned();
        }
        Ok(self)
    }
}

impl Default for AngleSource {
    fn default() -> Self {
        Self::sagittal_axis('y', AngleUnit::Degrees)
    }
}

/// Reads joint angles from any lab's file through `src`, into standardized
/// columns in degrees, validated like a standardized file.
pub fn read_joint_angles(path: &Path, src: &AngleSource, tol: Tolerance) -> Result<StandardFile> {
    let f = read_csv(path, TimeColumn::Required)?;
    let sampling = check_time(&f, tol)?;
    let cols: Vec<&str> = src.columns.iter().map(String::as_str).collect();
    require_columns(&f, &cols)?;
    let scale = match src.unit {
        AngleUnit::Degrees => 1.0,
        AngleUnit::Radians => 180.0 / std::f64::consts::PI,
    };
    let mut table = Table {
        time: f.table.time.clone(),
        ..Table::default()
    };
    for (std_name, src_name) in names::JOINT_ANGLE_COLUMNS.iter().zip(&cols) {
        require_finite(&f, src_name)?;
        let lim = ANGLE_LIMIT_DEG / scale;
        require_bounds(
            &f,
            src_name,
            -lim,
            lim,
            if scale == 1.0 { "deg" } else { "rad" },
        )?;
        table.columns.push((*std_name).to_owned());
        table.data.push(
            f.table
                .column(src_name)
                .unwrap_or(&[])
                .iter()
                .map(|x| x * scale)
                .collect(),
        );
    }
    Ok(StandardFile {
        kind: FileKind::JointAngles,
        table,
        sampling,
    })
}
