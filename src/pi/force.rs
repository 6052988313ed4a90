//! `pi_interaction_force`: the force between the wearer and each cuff.
//!
//! Per cuff (rows l_thigh, l_shin, r_thigh, r_shin), columns
//! [`pin::INTERACTION_FORCE_LABELS`], of the force magnitude |f| (N; the
//! magnitude, so a lab's load-cell axes do not matter): RMS, peak and mean
//! over the trial; RMS within each true phase (left single, double, right
//! single stance); RMS over the samples within ± `window_s` (0.15 s) of any
//! phase transition. A transparent exoskeleton keeps all of them low.

use crate::estimate::classify;
use crate::names;
use crate::names::pi as pin;
use crate::pi::sample::TrialSample;
use crate::pi::sums::Sums;
use crate::pi::window::TransitionWindows;
use crate::pi::{Indicator, Matrix, PiValue};

const C: usize = 4;

/// See the module docs.
#[derive(Debug, Clone)]
pub struct InteractionForce {
    windows: TransitionWindows<[f64; C]>,
    all: Sums<C>,
    phase: [Sums<C>; 3],
    near: Sums<C>,
}

impl InteractionForce {
    /// Transition windows of ± `window_s` (0.15 s).
    pub fn new(window_s: f64) -> Self {
        InteractionForce {
            windows: TransitionWindows::new(window_s),
            all: Sums::default(),
            phase: [Sums::default(); 3],
            near: Sums::default(),
        }
    }
}

impl Indicator for InteractionForce {
    type Sample = TrialSample;
    fn name(&self) -> &'static str {
        pin::INTERACTION_FORCE
    }
    fn push(&mut self, s: &TrialSample) {
        if !s.time.is_finite() {
            return;
        }
        self.windows.truth(s.time, s.phi);
        let m: [f64; C] = std::array::from_fn(|c| {
            let f = s.cuff_force[c];
            (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt()
        });
        self.all.add(&m);
        if s.phi.is_finite() {
            self.phase[(classify(s.phi, 0.5) + 1) as usize].add(&m);
        }
        self.windows.push(s.time, m);
        let near = &mut self.near;
        self.windows.ready(s.time, |m, inside| {
            if inside {
                near.add(&m);
            }
        });
    }
    fn finish(&self) -> PiValue {
        let mut near = self.near;
        self.windows.waiting(|m, inside| {
            if inside {
                near.add(m);
            }
        });
        let rows = (0..C)
            .map(|c| {
                vec![
                    self.all.rms(c),
                    self.all.peak(c),
                    self.all.mean_abs(c),
                    self.phase[0].rms(c),
                    self.phase[1].rms(c),
                    self.phase[2].rms(c),
                    near.rms(c),
                ]
            })
            .collect();
        PiValue::Matrix(Matrix {
            row_label: names::CUFFS.iter().map(|s| (*s).to_owned()).collect(),
            col_label: pin::INTERACTION_FORCE_LABELS
                .iter()
                .map(|s| (*s).to_owned())
                .collect(),
            value: rows,
        })
    }
}
