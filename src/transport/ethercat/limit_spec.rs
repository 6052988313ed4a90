//! The section's word on a drive's own limits (`limits:` of a drive):
//! which to leave out, and the values the testbed does not give. Written
//! to the drive by `limits.rs`.

use serde::Deserialize;

/// The section's word on a drive's limits.
#[derive(Debug, Clone, PartialEq, Eq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Limits not written, by name; the session prints each.
    #[serde(default)]
    pub opt_out: Vec<Limit>,
    /// Max current 0x6073, thousandths of the rated current (default: the
    /// torque limit's thousandths of the rated torque).
    #[serde(default)]
    pub max_current_permille: Option<u16>,
    /// Max motor speed 0x6080, rpm (default: from the testbed's
    /// `actuation.max_joint_speed_deg_s`).
    #[serde(default)]
    pub max_motor_speed_rpm: Option<u32>,
    /// Quick stop option code 0x605A, 0 to 3: each ends in switch on
    /// disabled, with the power stage off (default 2).
    #[serde(default)]
    pub quick_stop_option: Option<i16>,
}

/// One of a drive's limits, by the name an opt-out gives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
#[allow(missing_docs)]
pub enum Limit {
    MaxTorque,
    MaxCurrent,
    SoftwarePositionLimits,
    MaxMotorSpeed,
    QuickStopOption,
    AbortConnectionOption,
    SmWatchdog,
}

impl Limit {
    /// Every limit, in the order they are written.
    pub const ALL: [Limit; 7] = [
        Limit::MaxTorque,
        Limit::MaxCurrent,
        Limit::SoftwarePositionLimits,
        Limit::MaxMotorSpeed,
        Limit::QuickStopOption,
        Limit::AbortConnectionOption,
        Limit::SmWatchdog,
    ];

    /// Its name in the section.
    pub fn name(self) -> &'static str {
        match self {
            Limit::MaxTorque => "max_torque",
            Limit::MaxCurrent => "max_current",
            Limit::SoftwarePositionLimits => "software_position_limits",
            Limit::MaxMotorSpeed => "max_motor_speed",
            Limit::QuickStopOption => "quick_stop_option",
            Limit::AbortConnectionOption => "abort_connection_option",
            Limit::SmWatchdog => "sm_watchdog",
        }
    }
}
