//! A protocol's controllers: which one, and its parameters (the
//! `controllers:` entries). Data here; [`crate::control`] runs them.

use serde::{Deserialize, Serialize};

/// Which controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// No torque: the unassisted (transparent-off) condition.
    None,
    /// Finite-state machine, instantaneous switch.
    Fsm,
    /// Finite-state machine with a smoothed switch.
    Sfsm,
    /// Continuous blend from φ̂.
    Blend,
}

impl ControllerKind {
    /// Name as in conditions and file names.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::None => "none",
            ControllerKind::Fsm => "fsm",
            ControllerKind::Sfsm => "sfsm",
            ControllerKind::Blend => "blend",
        }
    }

    /// The controller of that [`ControllerKind::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        use ControllerKind::{Blend, Fsm, None as Off, Sfsm};
        [Off, Fsm, Sfsm, Blend]
            .into_iter()
            .find(|k| k.name() == name)
    }
}

/// The Blend controller's weight law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum BlendLaw {
    /// Linear between −width and +width, clamped outside.
    #[default]
    Linear,
    /// Logistic in φ̂.
    Sigmoid,
}

fn default_threshold() -> f64 {
    0.1
}
fn default_tau() -> f64 {
    0.08
}
fn default_width() -> f64 {
    1.0
}
fn default_gain() -> f64 {
    5.0
}
fn default_true() -> bool {
    true
}
fn default_accel_hz() -> f64 {
    8.0
}

/// Controller parameters (a protocol's `controllers:` entries).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerParams {
    /// Which controller.
    pub kind: ControllerKind,
    /// |φ̂| above this is single stance (FSM, sFSM). Default 0.1, the reference's θ.
    #[serde(default = "default_threshold")]
    pub threshold: f64,
    /// sFSM switch time constant, s. Default 0.08.
    #[serde(default = "default_tau")]
    pub time_constant_s: f64,
    /// Blend law. Default linear.
    #[serde(default)]
    pub law: BlendLaw,
    /// Linear law's half width in φ̂. Default 1 (w = (1 − φ̂)/2).
    #[serde(default = "default_width")]
    pub width: f64,
    /// Sigmoid law's gain. Default 5.
    #[serde(default = "default_gain")]
    pub gain: f64,
    /// Compensate inertia as well as gravity. Default true.
    #[serde(default = "default_true")]
    pub compensate_inertia: bool,
    /// Cut-off of each of the two low-pass stages of the acceleration estimate, Hz.
    /// Default 8, well below the Nyquist frequency of a 100 Hz loop.
    #[serde(default = "default_accel_hz")]
    pub accel_filter_hz: f64,
}

impl ControllerParams {
    /// Defaults for a kind.
    pub fn of(kind: ControllerKind) -> Self {
        ControllerParams {
            kind,
            threshold: default_threshold(),
            time_constant_s: default_tau(),
            law: BlendLaw::Linear,
            width: default_width(),
            gain: default_gain(),
            compensate_inertia: true,
            accel_filter_hz: default_accel_hz(),
        }
    }
}
