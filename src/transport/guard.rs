//! The device's own safety layer: what the exoskeleton enforces whatever
//! the network says. A person wears the device, so the host's limits are
//! not enough: every command, from the host or the device's own controller,
//! passes [`Guard::apply`] before it reaches a motor.
//!
//! - The device starts disarmed: zero torque, motors off, until an arm.
//! - An emergency stop latches zero torque until the device restarts.
//! - A torque that is not finite (NaN, ±inf) is refused: zero torque.
//! - Torques are clamped to the testbed's torque limit, and their change per
//!   tick to its rate limit.
//! - A watchdog trip (no fresh heartbeat in time) disarms.
//!
//! Every refusal and clamp is counted in the [`DeviceReport`] the device
//! sends back in each frame, so the host records it.

use crate::device::{Command, Mode, ACTUATED, STATUS_ARMED, STATUS_ESTOP, STATUS_WATCHDOG};
use crate::transport::wire::{Control, DeviceReport};

/// The limits the device enforces (the testbed's `actuation`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest torque magnitude, N.m.
    pub torque_nm: f64,
    /// Largest change of torque, N.m/s.
    pub rate_nm_per_s: f64,
}

impl Limits {
    /// The limits of a testbed.
    pub fn of(t: &crate::config::testbed::Testbed) -> Limits {
        Limits {
            torque_nm: t.actuation.torque_limit_nm,
            rate_nm_per_s: t.actuation.torque_rate_limit_nm_per_s,
        }
    }
}

/// The device-side safety state.
#[derive(Debug, Clone)]
pub struct Guard {
    limits: Limits,
    armed: bool,
    estop: bool,
    tripped: bool,
    applied: [f64; ACTUATED],
    report: DeviceReport,
}

impl Guard {
    /// A disarmed guard.
    pub fn new(limits: Limits) -> Guard {
        Guard {
            limits,
            armed: false,
            estop: false,
            tripped: false,
            applied: [0.0; ACTUATED],
            report: DeviceReport::default(),
        }
    }

    /// Takes a control message (hello changes nothing).
    pub fn control(&mut self, op: Control) {
        match op {
            Control::Hello => {}
            Control::Arm if !self.estop => {
                self.armed = true;
                self.tripped = false;
            }
            Control::Arm => self.report.refused = self.report.refused.saturating_add(1),
            Control::Disarm => self.disarm(),
            Control::EmergencyStop => {
                self.estop = true;
                self.disarm();
            }
        }
    }

    fn disarm(&mut self) {
        self.armed = false;
        self.applied = [0.0; ACTUATED];
    }

    /// The watchdog tripped: disarmed, counted.
    pub fn watchdog_trip(&mut self) {
        self.report.watchdog = self.report.watchdog.saturating_add(1);
        self.tripped = true;
        self.disarm();
    }

    /// Whether torque is allowed.
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// The command that reaches the motors, `dt` seconds after the last one:
    /// zero torque and motors off unless armed; a non-finite torque refused;
    /// torques within the limits.
    pub fn apply(&mut self, cmd: &Command, dt: f64) -> Command {
        let off = Command {
            mode: Mode::Off,
            torque: [0.0; ACTUATED],
            ..*cmd
        };
        if cmd.mode == Mode::Off {
            self.applied = [0.0; ACTUATED];
            return off;
        }
        if !self.armed || cmd.torque.iter().any(|t| !t.is_finite()) {
            self.report.refused = self.report.refused.saturating_add(1);
            self.applied = [0.0; ACTUATED];
            return off;
        }
        let limit = self.limits.torque_nm;
        let step = self.limits.rate_nm_per_s * dt.max(0.0);
        let mut out = *cmd;
        let mut clamped = false;
        for (t, prev) in out.torque.iter_mut().zip(&self.applied) {
            let want = *t;
            let v = want.clamp(-limit, limit).clamp(prev - step, prev + step);
            // Counted past a nano-newton-metre: the host's own saturation at
            // the limits is not a clamp through rounding.
            clamped |= (v - want).abs() > 1e-9;
            *t = v;
        }
        if clamped {
            self.report.clamped = self.report.clamped.saturating_add(1);
        }
        self.applied = out.torque;
        out
    }

    /// Status flags for the frame.
    pub fn status(&self) -> u32 {
        let mut s = 0;
        if self.armed {
            s |= STATUS_ARMED;
        }
        if self.estop {
            s |= STATUS_ESTOP;
        }
        if self.tripped {
            s |= STATUS_WATCHDOG;
        }
        s
    }

    /// The counters so far.
    pub fn report(&self) -> DeviceReport {
        self.report
    }

    /// The counters, to add the link's refusals to.
    pub fn report_mut(&mut self) -> &mut DeviceReport {
        &mut self.report
    }
}
