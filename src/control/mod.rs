//! Transparency controllers: gravity and inertia compensation switched or
//! blended between the LGF and RGF models by the gait phase.
//!
//! - **FSM**: LGF while left single stance is detected, RGF while right
//!   single stance is; double stance keeps the last model. The switch is
//!   instantaneous.
//! - **sFSM**: the FSM's target weight followed through a first-order lag
//!   with time constant `time_constant_s`.
//! - **Blend**: the LGF weight is a continuous function of the estimated
//!   phase φ̂ ∈ [−1, 1] (−1 left single stance, +1 right): linear-clamped
//!   w = clamp(½ − φ̂ / (2·width), 0, 1), or sigmoid w = 1 / (1 + exp(gain·φ̂)).
//!
//! τ = w·τ_LGF + (1 − w)·τ_RGF on hips and knees, then saturated at the
//! device's torque limit and rate limit. A command that would push a joint
//! already at or beyond its range further out is refused (zero on that
//! joint). φ̂ comes from any [`PhaseSource`]: the insoles' detected phase
//! before a trained estimator exists, a trained estimator after.
//!
//! Joint accelerations for the inertia terms are the measured velocities
//! differentiated and passed through two cascaded first-order low-passes at
//! `accel_filter_hz` (one stage lets sensor noise through as torque jitter
//! that would drown the switching transients). Every step is allocation-free.

use crate::config::protocol::{BlendLaw, ControllerKind, ControllerParams};
use crate::config::testbed::Testbed;
use crate::device::{SensorFrame, ACTUATED};
use crate::model::exo::idx;
use crate::model::{ExoModel, Grounded, JointVec};
use crate::phase::InsolePhase;
use crate::tick::{ControlOutput, PhaseSource};

/// Joint index (standardized order) of each actuated joint.
pub const ACTUATED_JOINTS: [usize; ACTUATED] = [idx::L_HIP, idx::L_KNEE, idx::R_HIP, idx::R_KNEE];

/// φ̂ from the insoles' contact detection (no trained estimator).
#[derive(Debug, Clone, Copy)]
pub struct InsolePhaseSource(pub InsolePhase);

impl PhaseSource for InsolePhaseSource {
    fn estimate(&mut self, frame: &SensorFrame) -> f64 {
        self.0.update(frame.time, &frame.fsr).phase
    }
}

/// A controller instance.
#[derive(Debug, Clone)]
pub struct Controller {
    params: ControllerParams,
    model: ExoModel,
    torque_limit: f64,
    rate_limit: f64,
    range: [(f64, f64); 6],
    weight: f64,
    /// The model the last detected single stance asks for (1 LGF, 0 RGF).
    target: f64,
    last: [f64; ACTUATED],
    qd_prev: Option<[f64; 6]>,
    /// First and second filter stage of the acceleration estimate.
    qdd_stage: [f64; 6],
    qdd: [f64; 6],
}

impl Controller {
    /// The device was given zero torque instead of this controller's
    /// command (a fault): the rate limit ramps up again from zero.
    pub fn zero_output(&mut self) {
        self.last = [0.0; ACTUATED];
    }

    /// A controller for a testbed; the model is the testbed's nominal one.
    pub fn new(params: ControllerParams, testbed: &Testbed) -> Self {
        Controller {
            params,
            model: ExoModel::from_testbed(testbed),
            torque_limit: testbed.actuation.torque_limit_nm,
            rate_limit: testbed.actuation.torque_rate_limit_nm_per_s,
            range: testbed.joint_ranges_rad(),
            weight: 0.5,
            target: 0.5,
            last: [0.0; ACTUATED],
            qd_prev: None,
            qdd_stage: [0.0; 6],
            qdd: [0.0; 6],
        }
    }

    /// The parameters.
    pub fn params(&self) -> &ControllerParams {
        &self.params
    }

    /// Updates the single-stance target from φ̂; double stance keeps it.
    fn update_target(&mut self, phase: f64) -> f64 {
        let th = self.params.threshold;
        if phase < -th {
            self.target = 1.0;
        } else if phase > th {
            self.target = 0.0;
        }
        self.target
    }

    /// One control step over `dt` seconds.
    pub fn step(&mut self, frame: &SensorFrame, phase_hat: f64, dt: f64) -> ControlOutput {
        // Acceleration estimate, updated every step whatever the controller.
        if let Some(prev) = self.qd_prev {
            let a = 1.0 - (-std::f64::consts::TAU * self.params.accel_filter_hz * dt).exp();
            let stages = self.qdd_stage.iter_mut().zip(self.qdd.iter_mut());
            for ((now, before), (stage, out)) in frame.qd.iter().zip(&prev).zip(stages) {
                let raw = (now - before) / dt;
                *stage += a * (raw - *stage);
                *out += a * (*stage - *out);
            }
        }
        self.qd_prev = Some(frame.qd);
        let phase = if phase_hat.is_finite() {
            phase_hat.clamp(-1.0, 1.0)
        } else {
            0.0
        };
        self.weight = match self.params.kind {
            ControllerKind::None => self.weight,
            ControllerKind::Fsm => self.update_target(phase),
            ControllerKind::Sfsm => {
                let target = self.update_target(phase);
                let a = 1.0 - (-dt / self.params.time_constant_s.max(1e-6)).exp();
                self.weight + a * (target - self.weight)
            }
            ControllerKind::Blend => match self.params.law {
                BlendLaw::Linear => {
                    (0.5 - phase / (2.0 * self.params.width.max(1e-6))).clamp(0.0, 1.0)
                }
                BlendLaw::Sigmoid => 1.0 / (1.0 + (self.params.gain * phase).exp()),
            },
        };
        let mut out = ControlOutput {
            weight: self.weight,
            ..ControlOutput::default()
        };
        let mut wanted = [0.0; ACTUATED];
        if self.params.kind != ControllerKind::None {
            let q = JointVec::from_column_slice(&frame.q);
            // Gravity only: velocity and acceleration terms left out.
            let (qd, qdd) = if self.params.compensate_inertia {
                (
                    JointVec::from_column_slice(&frame.qd),
                    JointVec::from_column_slice(&self.qdd),
                )
            } else {
                (JointVec::zeros(), JointVec::zeros())
            };
            let l = self.model.compensation(Grounded::Left, &q, &qd, &qdd);
            let r = self.model.compensation(Grounded::Right, &q, &qd, &qdd);
            for (k, &j) in ACTUATED_JOINTS.iter().enumerate() {
                wanted[k] = self.weight * l[j] + (1.0 - self.weight) * r[j];
            }
        }
        for (k, &j) in ACTUATED_JOINTS.iter().enumerate() {
            let mut t = wanted[k];
            // NaN fails every comparison below and would pass: refused.
            if !t.is_finite() {
                t = 0.0;
                out.refused |= 1 << k;
            }
            if t.abs() > self.torque_limit {
                t = t.signum() * self.torque_limit;
                out.saturated |= 1 << k;
            }
            let step = self.rate_limit * dt;
            if (t - self.last[k]).abs() > step {
                t = self.last[k] + (t - self.last[k]).signum() * step;
                out.saturated |= 1 << k;
            }
            let (lo, hi) = self.range[j];
            if (frame.q[j] >= hi && t > 0.0) || (frame.q[j] <= lo && t < 0.0) {
                t = 0.0;
                out.refused |= 1 << k;
            }
            out.torque[k] = t;
        }
        self.last = out.torque;
        out
    }
}
