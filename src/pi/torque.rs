//! `pi_transition_torque_jerk`: how abruptly the commanded torque of each
//! actuated joint changes around the phase transitions of the ground truth.
//!
//! Per joint (rows l_hip, l_knee, r_hip, r_knee), columns
//! [`pin::TORQUE_JERK_LABELS`]:
//! - the torque rate dτ/dt (N.m/s) by backward differences, placed at the
//!   midpoint of its two samples: its RMS and peak |dτ/dt| over the samples
//!   within ± `window_s` (0.15 s) of any transition, and its RMS over the
//!   whole trial;
//! - the largest single-step change |Δτ| (N.m) over the trial;
//! - the log dimensionless jerk of the torque over each transition window,
//!   the mean over transitions: LDLJ = −ln( D³ / max|τ'|² · ∫ τ'''² dt ),
//!   D the window's duration (Hogan & Sternad 2009, "Sensitivity of
//!   smoothness measures to movement duration, amplitude, and arrests", J.
//!   Mot. Behav. 41:529; in the speed-based form of Balasubramanian et al.
//!   2015, J. NeuroEng. Rehabil. 12:112, with the torque in the place of the
//!   position). A minimum-jerk change of torque over the window gives
//!   −ln(204.8) = −5.32; an instant step at 100 Hz and ± 0.15 s about −12;
//!   the closer to zero, the smoother.
//!
//! The "jerk" of the name is the reference's: torque is force, so its rate
//! is the jerk the wearer feels.

use std::collections::VecDeque;

use crate::names;
use crate::names::pi as pin;
use crate::pi::sample::TrialSample;
use crate::pi::sums::Sums;
use crate::pi::window::{TransitionWindows, EDGE};
use crate::pi::{Indicator, Matrix, PiValue};

const J: usize = 4;

/// See the module docs.
#[derive(Debug, Clone)]
pub struct TransitionTorqueJerk {
    windows: TransitionWindows<[f64; J]>,
    prev: Option<(f64, [f64; J])>,
    trial: Sums<J>,
    near: Sums<J>,
    max_step: [f64; J],
    /// (time, torque) of the last moments, for the LDLJ windows.
    recent: VecDeque<(f64, [f64; J])>,
    /// Transition centres waiting for their window to fill.
    centres: VecDeque<f64>,
    ldlj_sum: [f64; J],
    ldlj_n: [u64; J],
}

impl TransitionTorqueJerk {
    /// Windows of ± `window_s` (0.15 s) around each transition.
    pub fn new(window_s: f64) -> Self {
        TransitionTorqueJerk {
            windows: TransitionWindows::new(window_s),
            prev: None,
            trial: Sums::default(),
            near: Sums::default(),
            max_step: [0.0; J],
            recent: VecDeque::new(),
            centres: VecDeque::new(),
            ldlj_sum: [0.0; J],
            ldlj_n: [0; J],
        }
    }

    fn ldlj_window(&mut self, centre: f64) {
        let w = self.windows.w;
        let win: Vec<&(f64, [f64; J])> = self
            .recent
            .iter()
            .filter(|(t, _)| (t - centre).abs() <= w + EDGE)
            .collect();
        for j in 0..J {
            let tau: Vec<f64> = win.iter().map(|(_, x)| x[j]).collect();
            let times: Vec<f64> = win.iter().map(|(t, _)| *t).collect();
            if let Some(v) = ldlj(&times, &tau) {
                self.ldlj_sum[j] += v;
                self.ldlj_n[j] += 1;
            }
        }
    }
}

/// Log dimensionless jerk of `x` sampled at `t` (uniformly), with `x` in
/// the place of the position: None for fewer than 5 samples, a gap in the
/// samples, a non-finite value, or no change at all.
pub fn ldlj(t: &[f64], x: &[f64]) -> Option<f64> {
    let n = x.len();
    if n < 5 || x.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let d = t[n - 1] - t[0];
    let dt = d / (n - 1) as f64;
    if dt.is_nan() || dt <= 0.0 || t.windows(2).any(|w| ((w[1] - w[0]) - dt).abs() > 0.25 * dt) {
        return None;
    }
    let peak = x
        .windows(2)
        .map(|w| ((w[1] - w[0]) / dt).abs())
        .fold(0.0, f64::max);
    if peak == 0.0 {
        return None;
    }
    let jerk2: f64 = x
        .windows(4)
        .map(|w| {
            let j3 = (w[3] - 3.0 * w[2] + 3.0 * w[1] - w[0]) / (dt * dt * dt);
            j3 * j3 * dt
        })
        .sum();
    Some(-(d.powi(3) / (peak * peak) * jerk2).ln())
}

impl Indicator for TransitionTorqueJerk {
    type Sample = TrialSample;
    fn name(&self) -> &'static str {
        pin::TRANSITION_TORQUE_JERK
    }
    fn push(&mut self, s: &TrialSample) {
        if !s.time.is_finite() {
            return;
        }
        if let Some(c) = self.windows.truth(s.time, s.phi) {
            self.centres.push_back(c);
        }
        let tau = s.torque_cmd;
        if let Some((t0, tau0)) = self.prev {
            let dt = s.time - t0;
            if dt > 0.0 {
                let mut rate = [f64::NAN; J];
                for j in 0..J {
                    let step = tau[j] - tau0[j];
                    if step.is_finite() {
                        rate[j] = step / dt;
                        self.max_step[j] = self.max_step[j].max(step.abs());
                    }
                }
                self.trial.add(&rate);
                self.windows.push(0.5 * (t0 + s.time), rate);
            }
        }
        self.prev = Some((s.time, tau));
        let near = &mut self.near;
        self.windows.ready(s.time, |r, inside| {
            if inside {
                near.add(&r);
            }
        });
        // LDLJ per transition, once its window is complete.
        self.recent.push_back((s.time, tau));
        let w = self.windows.w;
        while let Some(&c) = self.centres.front() {
            if s.time + EDGE < c + w {
                break;
            }
            self.ldlj_window(c);
            self.centres.pop_front();
        }
        let keep_from = self.centres.front().map_or(s.time, |c| c.min(s.time)) - w - 0.05;
        while self.recent.front().is_some_and(|(t, _)| *t < keep_from) {
            self.recent.pop_front();
        }
    }
    fn finish(&self) -> PiValue {
        let mut near = self.near;
        self.windows.waiting(|r, inside| {
            if inside {
                near.add(r);
            }
        });
        let rows = (0..J)
            .map(|j| {
                let ldlj = if self.ldlj_n[j] == 0 {
                    f64::NAN
                } else {
                    self.ldlj_sum[j] / self.ldlj_n[j] as f64
                };
                let peak = near.peak(j);
                let step = if self.trial.count(j) == 0 {
                    f64::NAN
                } else {
                    self.max_step[j]
                };
                vec![near.rms(j), peak, step, self.trial.rms(j), ldlj]
            })
            .collect();
        PiValue::Matrix(Matrix {
            row_label: names::ACTUATED_JOINTS
                .iter()
                .map(|s| (*s).to_owned())
                .collect(),
            col_label: pin::TORQUE_JERK_LABELS
                .iter()
                .map(|s| (*s).to_owned())
                .collect(),
            value: rows,
        })
    }
}
