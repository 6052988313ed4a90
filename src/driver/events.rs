//! What the host-side safety layer ([`super::safety`]) keeps of a
//! session: why a stop latched, each event with its tick, and the counts.

use crate::device::{DeviceFault, Holding, ACTUATED};

/// Why the stop latched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopCause {
    /// The operator's stop key.
    Operator,
    /// SIGINT or SIGTERM.
    Signal,
    /// No good frame within the watchdog's time.
    Watchdog,
    /// The device reported a fault or its own latched stop (its status
    /// flags).
    DeviceFault(u32),
}

/// What happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    /// Armed.
    Armed,
    /// Disarmed (the session's end, or on request).
    Disarmed,
    /// An arm was asked for while stopped, or before any good frame.
    ArmRefused,
    /// An arm was asked for with channels from a replay, not on a bench.
    ArmRefusedReplay,
    /// The stop latched.
    Stopped(StopCause),
    /// The operator left a stop (disarmed).
    Reset,
    /// A run of ticks whose commands had a torque that is not finite (sent
    /// as zero torque) began; the joints, bit k for joint k.
    NonFinite(u8),
    /// A run of ticks whose commands were clamped began; the joints.
    Clamped(u8),
    /// A run of frames with a value that is not finite (not taken) began.
    BadFrame,
    /// The device reported a fault with what it concerns (the stop
    /// follows).
    Device(DeviceFault),
}

/// One event, at its tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyEvent {
    /// The driver's tick.
    pub tick: u64,
    /// Host time, s.
    pub time: f64,
    /// What happened.
    pub kind: EventKind,
}

impl std::fmt::Display for SafetyEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let joints = |m: u8| {
            (0..ACTUATED)
                .filter(|k| m & (1 << k) != 0)
                .map(|k| crate::names::ACTUATED_JOINTS[k])
                .collect::<Vec<_>>()
                .join(", ")
        };
        let what = match self.kind {
            EventKind::Armed => "armed".to_owned(),
            EventKind::Disarmed => "disarmed".to_owned(),
            EventKind::ArmRefused => "arm refused (stopped, or no good frame yet)".to_owned(),
            EventKind::ArmRefusedReplay => {
                "arm refused: channels come from a replay, and the session is not on a bench"
                    .to_owned()
            }
            EventKind::Stopped(StopCause::Operator) => "stop: the operator".to_owned(),
            EventKind::Stopped(StopCause::Signal) => "stop: a signal".to_owned(),
            EventKind::Stopped(StopCause::Watchdog) => "stop: the watchdog".to_owned(),
            EventKind::Stopped(StopCause::DeviceFault(s)) => {
                format!("stop: the device's fault (status {s:#x})")
            }
            EventKind::Reset => "reset by the operator".to_owned(),
            EventKind::NonFinite(m) => format!("torque not finite: {}", joints(m)),
            EventKind::Clamped(m) => format!("torque clamped: {}", joints(m)),
            EventKind::BadFrame => "frame not finite".to_owned(),
            EventKind::Device(d) => format!("device fault: {d}"),
        };
        write!(f, "tick {} ({:.3} s): {what}", self.tick, self.time)
    }
}

/// The layer's counts since the session started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SafetyCounts {
    /// Times armed.
    pub armed: u64,
    /// Ticks whose command was clamped.
    pub clamped: u64,
    /// Ticks whose command had a torque that is not finite.
    pub non_finite: u64,
    /// Frames not taken: a value not finite.
    pub bad_frames: u64,
    /// Stops latched.
    pub stops: u64,
    /// Of those, by the watchdog.
    pub watchdog: u64,
    /// Of those, by a device fault.
    pub device_faults: u64,
    /// Arms refused.
    pub arm_refused: u64,
    /// Ticks whose command went out not armed (disarmed, stopped, or armed
    /// with a drive not yet enabled).
    pub unarmed_ticks: u64,
    /// Of those, armed with a drive not yet enabled ([`Holding`]).
    pub holding_ticks: u64,
    /// The last such tick's drive, for the summary.
    pub last_holding: Option<Holding>,
    /// Ticks whose command went out in the stop.
    pub stopped_ticks: u64,
}
