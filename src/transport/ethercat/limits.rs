//! A drive's own limits, the second layer under the host's clamps: every
//! one its dictionary has is written before OP from the testbed, read
//! back and compared, unless the section opts out of it by name. The
//! session prints, per drive, what was set, what the dictionary lacks, what
//! the testbed cannot give and each opt-out.
//!
//! | name | object | value |
//! |---|---|---|
//! | `max_torque` | 0x6072, else 0x60E0 and 0x60E1 | `actuation.torque_limit_nm` |
//! | `max_current` | 0x6073 | the same share of the rated current, or `max_current_permille` |
//! | `software_position_limits` | 0x607D:01/02 | the joint's range |
//! | `max_motor_speed` | 0x6080 (rpm) | `actuation.max_joint_speed_deg_s` through the gear, or `max_motor_speed_rpm` |
//! | `quick_stop_option` | 0x605A | 2 (quick-stop ramp, then switch on disabled), or the section's 0–3 |
//! | `abort_connection_option` | 0x6007 | 3 (quick stop), so that a lost bus ends as the host's own stop does |
//! | `sm_watchdog` | ESC 0x0400, 0x0420 | `safety.watchdog_ms`, in 100 µs steps |

use super::bus::{has, set, Setting};
use super::limit_spec::Limit;
use super::section::{DriveSpec, Scaling};
use crate::config::testbed::Testbed;
use crate::names::ACTUATED_JOINTS;
use ethercrab::SubDeviceRef;

/// The quick stop option written unless the section gives one: the
/// quick-stop ramp, then switch on disabled (CiA 402's own default).
pub const QUICK_STOP_OPTION: i16 = 2;
/// The abort connection option 0x6007 written: quick stop.
pub const ABORT_CONNECTION_OPTION: i16 = 3;
/// ESC watchdog divider for 100 µs steps: (2498 + 2) × 40 ns.
const WATCHDOG_DIVIDER: u16 = 2498;

/// The host's torque limit in thousandths of the drive's rated torque.
pub(super) fn host_max_permille(testbed: &Testbed, s: &Scaling) -> i16 {
    (testbed.actuation.torque_limit_nm / s.nm_per_permille.abs())
        .round()
        .min(f64::from(i16::MAX)) as i16
}

/// What became of each limit on one drive, for the session's line.
#[derive(Default)]
struct Outcome {
    set: Vec<String>,
    lacks: Vec<String>,
    not_given: Vec<&'static str>,
}

/// The drive's limits written and verified; the line the session prints
/// for it.
pub(super) async fn limits<S>(
    sd: &SubDeviceRef<'_, S>,
    d: &DriveSpec,
    testbed: &Testbed,
) -> std::result::Result<String, String>
where
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    let mut o = Outcome::default();
    for l in Limit::ALL {
        if !d.limits.opt_out.contains(&l) {
            one(sd, d, testbed, l, &mut o).await?;
        }
    }
    let mut line = format!("{} drive limits: {}", d.joint, o.set.join(", "));
    if !o.lacks.is_empty() {
        line += &format!("; not in its dictionary: {}", o.lacks.join(", "));
    }
    if !o.not_given.is_empty() {
        line += &format!("; not given by the testbed: {}", o.not_given.join(", "));
    }
    if !d.limits.opt_out.is_empty() {
        let names: Vec<&str> = d.limits.opt_out.iter().map(|l| l.name()).collect();
        line += &format!("; opted out: {}", names.join(", "));
    }
    Ok(line)
}

/// One limit written where the drive has it.
async fn one<S>(
    sd: &SubDeviceRef<'_, S>,
    d: &DriveSpec,
    testbed: &Testbed,
    l: Limit,
    o: &mut Outcome,
) -> std::result::Result<(), String>
where
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    let s = Scaling::of(d);
    let torque = host_max_permille(testbed, &s).max(0) as u16;
    match l {
        Limit::MaxTorque => {
            if has(sd, 0x6072, 0).await? {
                set(sd, 0x6072, 0, torque).await?;
                o.set.push(format!("0x6072 {torque}‰"));
            } else if has(sd, 0x60E0, 0).await? && has(sd, 0x60E1, 0).await? {
                set(sd, 0x60E0, 0, torque).await?;
                set(sd, 0x60E1, 0, torque).await?;
                o.set.push(format!("0x60E0/0x60E1 {torque}‰"));
            } else {
                o.lacks.push("0x6072 or 0x60E0/0x60E1 (max torque)".into());
            }
        }
        Limit::MaxCurrent => {
            let c = d.limits.max_current_permille.unwrap_or(torque);
            object(sd, (0x6073, 0), c, format!("0x6073 {c}‰"), o).await?;
        }
        Limit::SoftwarePositionLimits => {
            if has(sd, 0x607D, 1).await? && has(sd, 0x607D, 2).await? {
                let j = joint_range(testbed, &d.joint);
                let (a, b) = (s.count(j.0), s.count(j.1));
                let (lo, hi) = (fit(a.min(b))?, fit(a.max(b))?);
                set(sd, 0x607D, 1, lo).await?;
                set(sd, 0x607D, 2, hi).await?;
                o.set.push(format!("0x607D {lo}..{hi} counts"));
            } else {
                o.lacks.push("0x607D (software position limit)".into());
            }
        }
        Limit::MaxMotorSpeed => {
            let rpm = d.limits.max_motor_speed_rpm.or_else(|| {
                let deg_s = testbed.actuation.max_joint_speed_deg_s?;
                Some((deg_s / 360.0 * 60.0 * d.gear_ratio).round() as u32)
            });
            match rpm {
                Some(v) => object(sd, (0x6080, 0), v, format!("0x6080 {v} rpm"), o).await?,
                None => o.not_given.push("0x6080 (actuation.max_joint_speed_deg_s)"),
            }
        }
        Limit::QuickStopOption => {
            let q = d.limits.quick_stop_option.unwrap_or(QUICK_STOP_OPTION);
            object(sd, (0x605A, 0), q, format!("0x605A {q}"), o).await?;
        }
        Limit::AbortConnectionOption => {
            let a = ABORT_CONNECTION_OPTION;
            object(sd, (0x6007, 0), a, format!("0x6007 {a}"), o).await?;
        }
        Limit::SmWatchdog => {
            let steps = (testbed.safety.watchdog_ms.saturating_mul(10)).min(0xFFFF) as u16;
            register(sd, 0x0400, WATCHDOG_DIVIDER).await?;
            register(sd, 0x0420, steps).await?;
            o.set
                .push(format!("SM watchdog {} ms", f64::from(steps) / 10.0));
        }
    }
    Ok(())
}

/// An object written and read back where the drive has it, else named as
/// lacking.
async fn object<T: Setting, S>(
    sd: &SubDeviceRef<'_, S>,
    (index, sub): (u16, u8),
    value: T,
    said: String,
    o: &mut Outcome,
) -> std::result::Result<(), String>
where
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    if has(sd, index, sub).await? {
        set(sd, index, sub, value).await?;
        o.set.push(said);
    } else {
        o.lacks
            .push(format!("{index:#06X} ({})", super::objects::label(index)));
    }
    Ok(())
}

/// An ESC register written and read back.
async fn register<S>(
    sd: &SubDeviceRef<'_, S>,
    at: u16,
    value: u16,
) -> std::result::Result<(), String>
where
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    let fail = |e: ethercrab::error::Error| {
        format!(
            "ESC register {at:#06x} (watchdog): {}",
            super::bus::explain(&e)
        )
    };
    sd.register_write(at, value).await.map_err(fail)?;
    let back: u16 = sd.register_read(at).await.map_err(fail)?;
    if back != value {
        return Err(format!(
            "ESC register {at:#06x} (watchdog) reads back {back}, not the {value} written"
        ));
    }
    Ok(())
}

/// A count as 0x607D's i32.
fn fit(c: i64) -> std::result::Result<i32, String> {
    i32::try_from(c)
        .map_err(|_| format!("the joint's range is {c} counts, past what 0x607D (i32) holds"))
}

/// The joint's range in the testbed, rad.
fn joint_range(testbed: &Testbed, joint: &str) -> (f64, f64) {
    let k = ACTUATED_JOINTS
        .iter()
        .position(|j| *j == joint)
        .expect("checked by the section");
    testbed.joint_ranges_rad()[super::section::ACTUATED_INDEX[k]]
}
