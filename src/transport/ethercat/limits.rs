//! The limits a testbed names for a drive (0x6072 torque, 0x6073 current,
//! 0x6080 motor speed, 0x607D software position limits, 0x605A quick stop
//! option), written, read back and compared.

use ethercrab::SubDeviceRef;

use super::bus::set;
use super::section::{DriveSpec, Scaling};
use crate::config::testbed::Testbed;
use crate::names::ACTUATED_JOINTS;

/// The host's torque limit in thousandths of the drive's rated torque.
pub(super) fn host_max_permille(testbed: &Testbed, s: &Scaling) -> i16 {
    (testbed.actuation.torque_limit_nm / s.nm_per_permille.abs())
        .round()
        .min(f64::from(i16::MAX)) as i16
}

/// The limits the testbed names for this drive, written and verified.
pub(super) async fn limits<S>(
    sd: &SubDeviceRef<'_, S>,
    d: &DriveSpec,
    testbed: &Testbed,
) -> std::result::Result<(), String>
where
    S: std::ops::Deref<Target = ethercrab::SubDevice>,
{
    let l = &d.limits;
    let s = Scaling::of(d);
    if l.max_torque {
        let permille = host_max_permille(testbed, &s).max(0) as u16;
        set(sd, 0x6072, 0, permille).await?;
    }
    if let Some(c) = l.max_current_permille {
        set(sd, 0x6073, 0, c).await?;
    }
    if let Some(v) = l.max_motor_speed {
        set(sd, 0x6080, 0, v).await?;
    }
    if l.software_position_limits {
        let j = joint_range(testbed, &d.joint);
        let (a, b) = (s.count(j.0), s.count(j.1));
        let (lo, hi) = (a.min(b), a.max(b));
        let fit = |c: i64| {
            i32::try_from(c).map_err(|_| {
                format!("the joint's range is {c} counts, past what 0x607D (i32) holds")
            })
        };
        set(sd, 0x607D, 1, fit(lo)?).await?;
        set(sd, 0x607D, 2, fit(hi)?).await?;
    }
    if let Some(q) = l.quick_stop_option {
        set(sd, 0x605A, 0, q).await?;
    }
    Ok(())
}

/// The joint's range in the testbed, rad.
fn joint_range(testbed: &Testbed, joint: &str) -> (f64, f64) {
    let k = ACTUATED_JOINTS
        .iter()
        .position(|j| *j == joint)
        .expect("checked by the section");
    testbed.joint_ranges_rad()[super::section::ACTUATED_INDEX[k]]
}
