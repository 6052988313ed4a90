//! The CiA 402 drive state machine, seen from the MainDevice: the state a
//! statusword (0x6041) says, and the controlword (0x6040) that takes a
//! drive one step toward the state the host wants. One [`Drive`] per drive,
//! stepped once per cycle with the statusword just read.

/// A drive's state, from its statusword.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// Not ready to switch on (booting).
    NotReady,
    /// Switch on disabled: no power stage.
    SwitchOnDisabled,
    /// Ready to switch on.
    Ready,
    /// Switched on: power stage on, no torque.
    SwitchedOn,
    /// Operation enabled: torque follows the target.
    Enabled,
    /// Quick stop active: stopping on the quick-stop ramp.
    QuickStop,
    /// Fault reaction active.
    FaultReaction,
    /// Fault.
    Fault,
}

impl State {
    /// The state a statusword says.
    pub fn of(statusword: u16) -> State {
        match (statusword & 0x4F, statusword & 0x6F) {
            (0x08, _) => State::Fault,
            (0x0F, _) => State::FaultReaction,
            (0x40, _) => State::SwitchOnDisabled,
            (0x00, _) => State::NotReady,
            (_, 0x21) => State::Ready,
            (_, 0x23) => State::SwitchedOn,
            (_, 0x27) => State::Enabled,
            (_, 0x07) => State::QuickStop,
            // Bits a state does not define: treat as not ready.
            _ => State::NotReady,
        }
    }

    /// As recorded: 0 not ready … 7 fault.
    pub fn code(self) -> u32 {
        self as u32
    }

    /// Its name in the drive's manual.
    pub fn name(self) -> &'static str {
        match self {
            State::NotReady => "not ready to switch on",
            State::SwitchOnDisabled => "switch on disabled",
            State::Ready => "ready to switch on",
            State::SwitchedOn => "switched on",
            State::Enabled => "operation enabled",
            State::QuickStop => "quick stop active",
            State::FaultReaction => "fault reaction active",
            State::Fault => "fault",
        }
    }

    /// Whether the drive is in fault, or reacting to one.
    pub fn faulted(self) -> bool {
        matches!(self, State::Fault | State::FaultReaction)
    }
}

/// Controlword commands (CiA 402, bits 0–3 and 7).
pub mod control {
    /// Disable voltage: to switch on disabled.
    pub const DISABLE_VOLTAGE: u16 = 0x0000;
    /// Quick stop.
    pub const QUICK_STOP: u16 = 0x0002;
    /// Shutdown: to ready to switch on.
    pub const SHUTDOWN: u16 = 0x0006;
    /// Switch on (and disable operation): to switched on.
    pub const SWITCH_ON: u16 = 0x0007;
    /// Enable operation.
    pub const ENABLE: u16 = 0x000F;
    /// Fault reset, on its rising edge.
    pub const FAULT_RESET: u16 = 0x0080;
}

/// What the host wants of a drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// Power stage off.
    Off,
    /// Switched on, no torque: before the arm and after the disarm.
    On,
    /// Operation enabled: armed.
    Enabled,
    /// Quick stop, latched.
    QuickStop,
}

/// One drive's side of the state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Drive {
    target: Target,
    /// Whether a fault may be reset (only while bringing the drive up,
    /// before the session: a fault in it latches the stop).
    may_reset: bool,
}

impl Default for Drive {
    fn default() -> Self {
        Drive {
            target: Target::On,
            may_reset: true,
        }
    }
}

impl Drive {
    /// What the host wants now.
    pub fn target(&self) -> Target {
        self.target
    }

    /// Wants `t`. A quick stop, once asked, stays until the power stage
    /// is switched off.
    pub fn want(&mut self, t: Target) {
        if self.target != Target::QuickStop || t == Target::Off {
            self.target = t;
        }
    }

    /// Wants operation enabled whatever it wanted before: the operator's
    /// arm. It and [`Drive::release`] are the operator's acts, the only
    /// ones that leave a latched quick stop.
    pub fn rearm(&mut self) {
        self.target = Target::Enabled;
    }

    /// Switched on, no torque, whatever it wanted before: the operator's
    /// reset of a stop, which leaves a latched quick stop for the next arm.
    pub fn release(&mut self) {
        self.target = Target::On;
    }

    /// From now on a fault is not reset.
    pub fn no_more_resets(&mut self) {
        self.may_reset = false;
    }

    /// The controlword for cycle number `cycle`, after one whose
    /// statusword said `state`. The same for the same arguments, however
    /// often asked.
    pub fn controlword(&self, state: State, cycle: u64) -> u16 {
        use control::*;
        if state.faulted() {
            // The reset acts on a rising edge: low on even cycles, high on odd.
            if self.may_reset && state == State::Fault && self.target != Target::QuickStop {
                return if cycle % 2 == 1 {
                    FAULT_RESET
                } else {
                    DISABLE_VOLTAGE
                };
            }
            return DISABLE_VOLTAGE;
        }
        match self.target {
            Target::Off => DISABLE_VOLTAGE,
            Target::QuickStop => match state {
                State::Enabled | State::QuickStop => QUICK_STOP,
                _ => DISABLE_VOLTAGE,
            },
            Target::On => match state {
                State::SwitchOnDisabled | State::NotReady => SHUTDOWN,
                // Also from enabled: switch on is "disable operation".
                _ => SWITCH_ON,
            },
            Target::Enabled => match state {
                State::SwitchOnDisabled | State::NotReady => SHUTDOWN,
                State::Ready => SWITCH_ON,
                State::QuickStop => QUICK_STOP,
                _ => ENABLE,
            },
        }
    }
}
