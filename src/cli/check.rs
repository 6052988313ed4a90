//! `exobench check`: validate files and say what each holds.

use std::path::PathBuf;

use clap::ValueEnum;

use super::Outcome;
use exobench::check::{check_file, expand, CheckOptions};
use exobench::format::{AngleSource, AngleUnit, Tolerance};

/// A unit of joint angles.
#[derive(Clone, Copy, ValueEnum)]
pub enum UnitArg {
    /// Degrees.
    Deg,
    /// Radians.
    Rad,
}

/// Validate standardized or EUROBENCH files (or every file below folders)
/// and print what each holds, or its errors.
#[derive(clap::Args)]
pub struct CheckArgs {
    /// Files or folders.
    #[arg(required = true)]
    pub paths: Vec<PathBuf>,
    /// Sagittal axis suffix of joint-angle columns in these files.
    #[arg(long, default_value = "y", value_parser = ["x", "y", "z"])]
    pub sagittal_axis: String,
    /// Declared unit of joint angles.
    #[arg(long, value_enum, default_value = "deg")]
    pub angle_unit: UnitArg,
    /// Explicit sagittal angle columns, `standard=source` pairs, e.g.
    /// `l_hip_y=hip_flexion_l,l_knee_y=knee_angle_l` (others follow --sagittal-axis).
    #[arg(long, default_value = "")]
    pub angle_map: String,
    /// Frame rate for gait events given as frame indices (CSV), Hz.
    #[arg(long, default_value_t = 100.0)]
    pub frame_rate: f64,
    /// Largest distance of a sample from the uniform time grid, fraction of a period.
    #[arg(long, default_value_t = 0.25)]
    pub jitter: f64,
}

/// `exobench check`.
pub fn check(args: CheckArgs) -> anyhow::Result<Outcome> {
    let CheckArgs {
        paths,
        sagittal_axis,
        angle_unit,
        angle_map,
        frame_rate,
        jitter,
    } = args;
    let unit = match angle_unit {
        UnitArg::Deg => AngleUnit::Degrees,
        UnitArg::Rad => AngleUnit::Radians,
    };
    let axis = sagittal_axis.chars().next().unwrap_or('y');
    let opts = CheckOptions {
        angles: AngleSource::sagittal_axis(axis, unit).with_map(&angle_map)?,
        frame_rate,
        tolerance: Tolerance { jitter },
    };
    let files = expand(&paths)?;
    let (mut ok, mut bad) = (0, 0);
    for f in &files {
        match check_file(f, &opts) {
            Ok(r) => {
                ok += 1;
                println!("ok    {r}");
            }
            Err(e) => {
                bad += 1;
                println!("ERROR {e}");
            }
        }
    }
    println!("{ok} valid, {bad} with errors");
    Ok(if bad == 0 {
        Outcome::Ok
    } else {
        Outcome::Failed
    })
}
