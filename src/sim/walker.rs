//! The intended walking motion of a virtual subject, tick by tick.
//!
//! One gait clock Φ counts strides of the left leg (heel strike at integer
//! Φ); the right leg runs half a cycle behind, plus the subject's personal
//! lag. The clock advances at the cadence of the current speed, each stride
//! with its own duration and amplitude factor (stride-to-stride variability;
//! amplitude factors blend linearly across a stride so angles stay smooth).
//! A leg is in stance from its heel strike to its toe off: nominally while
//! its cycle phase is below the stance fraction, each of the two instants
//! moved per stride by a random offset (`contact_timing_sd_s`), so contact
//! is not a fixed function of the joint angles. On top of that, a lag common
//! to every contact and lift-off (`contact_shift_sd_s`) wanders over a few
//! strides (AR(1) from stride to stride with correlation time
//! `contact_shift_tau_s`, blended linearly across each left stride so every
//! contact stays one interval): when a foot meets the ground also depends on
//! what the six sagittal angles do not see, pelvis height and tilt and where
//! the foot is placed, which drift rather than jump. The lag moves a weight
//! transfer as a whole without changing its length, and the angles are
//! unchanged (it has its own random stream). Both spreads are calibrated
//! against the reference's estimator accuracies ([`crate::guide::simulator`]).
//!
//! Loads: in single stance the stance foot carries body weight times a
//! double-hump modulation (±10 %, the classic vertical ground-reaction
//! shape); in double support weight passes from the trailing to the leading
//! foot along a smoothstep from the leading foot's actual strike to the
//! trailing foot's actual toe off (not from the gait clock: the insoles would
//! otherwise cross their thresholds at instants the angles predict exactly,
//! whatever the contact offsets).

use std::f64::consts::TAU;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::config::protocol::smoothstep;
use crate::config::testbed::Population;
use crate::model::JointVec;
use crate::sim::gait::{
    amplitude_scale, cadence_steps_per_min, stance_fraction, warp, GaitTemplate,
};
use crate::sim::subject::{normal, Subject};

/// Gravitational acceleration, m/s².
const G: f64 = 9.81;

/// One tick of intended motion and the true foot loading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumanSample {
    /// Intended joint angles, rad, standardized order.
    pub q: JointVec,
    /// Their rates, rad/s.
    pub qd: JointVec,
    /// Their accelerations, rad/s².
    pub qdd: JointVec,
    /// True foot contact (left, right).
    pub contact: [bool; 2],
    /// Progress through stance of each foot in [0, 1), if in stance.
    pub stance_progress: [Option<f64>; 2],
    /// Vertical ground reaction of each foot, N.
    pub grf: [f64; 2],
    /// Share of the weight on the left foot, in [0, 1].
    pub left_share: f64,
    /// Gait-cycle phase of each leg in [0, 1).
    pub cycle_phase: [f64; 2],
}

/// Generates a subject's intended motion.
#[derive(Debug, Clone)]
pub struct Walker {
    subject: Subject,
    template: GaitTemplate,
    means: [f64; 3],
    stride_cv: f64,
    amplitude_cv: f64,
    clock: f64,
    stride_factor: f64,
    amp_from: f64,
    amp_to: f64,
    /// Per leg: (heel-strike, toe-off) offsets, cycle fractions, of the
    /// current stride and of the next (drawn ahead: an early strike falls
    /// at the end of the stride before).
    timing: [[(f64, f64); 2]; 2],
    timing_sd_s: f64,
    /// The lag common to all contacts, s, at the start and end of the
    /// current left stride (blended across it, so contact and lift-off stay
    /// single crossings), its sd and correlation time, and its own random
    /// stream (so a zero sd leaves every other draw as it was).
    shift_from: f64,
    shift_to: f64,
    shift_sd_s: f64,
    shift_tau_s: f64,
    shift_rng: ChaCha8Rng,
    last_phase: [f64; 2],
    rng: ChaCha8Rng,
}

impl Walker {
    /// A walker for `subject`, starting in double support (right heel strike
    /// just happened), so a trial can start from standing. `stream` separates
    /// the random streams of a subject's trials.
    pub fn new(subject: &Subject, pop: &Population, stream: u64) -> Self {
        let template = GaitTemplate::normative();
        let means = [template.hip.a0, template.knee.a0, template.ankle.a0];
        let seed = subject.seed ^ stream.wrapping_mul(0xA24B_AED4_963E_E407);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let amp0 = normal(&mut rng, 1.0, pop.stride_amplitude_cv);
        let mut shift_rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_5A1F_7C0D_E11A);
        let shift0 = normal(&mut shift_rng, 0.0, pop.contact_shift_sd_s);
        Walker {
            subject: subject.clone(),
            template,
            means,
            stride_cv: pop.stride_cv,
            amplitude_cv: pop.stride_amplitude_cv,
            clock: 0.5 + subject.phase_lag + 0.01,
            stride_factor: 1.0,
            amp_from: amp0,
            amp_to: amp0,
            timing: [[(0.0, 0.0); 2]; 2],
            timing_sd_s: pop.contact_timing_sd_s,
            shift_from: shift0,
            shift_to: shift0,
            shift_sd_s: pop.contact_shift_sd_s,
            shift_tau_s: pop.contact_shift_tau_s,
            shift_rng,
            last_phase: [0.0, 1.0],
            rng,
        }
    }

    /// Contact offsets for a leg's stride at speed `v`: normal, sd
    /// `contact_timing_sd_s` over the stride time, within ±3 sd.
    fn draw_timing(&mut self, v: f64) -> (f64, f64) {
        let sd = self.timing_sd_s / self.stride_time(v).clamp(0.5, 5.0);
        let mut d = || normal(&mut self.rng, 0.0, sd).clamp(-3.0 * sd, 3.0 * sd);
        (d(), d())
    }

    /// Stride duration at speed `v`, s (before stride-to-stride variation).
    pub fn stride_time(&self, v: f64) -> f64 {
        let cadence =
            cadence_steps_per_min(v, self.subject.leg_length_m) * self.subject.cadence_scale;
        if cadence <= 0.0 {
            f64::INFINITY
        } else {
            120.0 / cadence
        }
    }

    /// Advances by `dt` at treadmill or walking speed `v` (m/s) and returns the sample.
    pub fn step(&mut self, dt: f64, v: f64) -> HumanSample {
        let stride = self.stride_time(v) * self.stride_factor;
        let rate = if stride.is_finite() {
            1.0 / stride
        } else {
            0.0
        };
        let before = self.clock.floor();
        self.clock += rate * dt;
        if self.clock.floor() > before {
            // A new left stride: its own duration and amplitude.
            self.stride_factor = normal(&mut self.rng, 1.0, self.stride_cv).max(0.8);
            self.amp_from = self.amp_to;
            self.amp_to = normal(&mut self.rng, 1.0, self.amplitude_cv);
            if self.shift_sd_s > 0.0 {
                // AR(1) over strides: the lag wanders with correlation time
                // `contact_shift_tau_s` and keeps its sd.
                let rho = (-stride.min(1e3) / self.shift_tau_s.max(1e-6)).exp();
                self.shift_from = self.shift_to;
                self.shift_to = rho * self.shift_to
                    + (1.0 - rho * rho).sqrt() * normal(&mut self.shift_rng, 0.0, self.shift_sd_s);
            }
        }
        if self.timing_sd_s > 0.0 {
            for leg in 0..2 {
                let p = self.leg_phase(leg);
                if p < self.last_phase[leg] {
                    // This leg began a stride: next becomes current.
                    self.timing[leg][0] = self.timing[leg][1];
                    self.timing[leg][1] = self.draw_timing(v);
                }
                self.last_phase[leg] = p;
            }
        }
        self.sample(v, rate)
    }

    fn leg_phase(&self, leg: usize) -> f64 {
        if leg == 0 {
            self.clock - self.clock.floor()
        } else {
            (self.clock - 0.5 - self.subject.phase_lag).rem_euclid(1.0)
        }
    }

    fn sample(&self, v: f64, rate: f64) -> HumanSample {
        let stance = stance_fraction(v);
        let scale = amplitude_scale(v);
        let frac = self.clock - self.clock.floor();
        let stride_amp = self.amp_from + (self.amp_to - self.amp_from) * frac;
        // The common lag as a cycle fraction (none while standing), over the
        // speed's stride time: continuous where one stride's factor jumps.
        let base = self.stride_time(v);
        let lag = self.shift_from + (self.shift_to - self.shift_from) * frac;
        let shift = if base.is_finite() { lag / base } else { 0.0 };
        let phases = [frac, self.leg_phase(1)];
        let mut q = JointVec::zeros();
        let mut qd = JointVec::zeros();
        let mut qdd = JointVec::zeros();
        let mut stance_progress = [None, None];
        // Each foot's stance duration, cycles, when in stance.
        let mut stance_len = [0.0; 2];
        for (leg, &p) in phases.iter().enumerate() {
            let (s, ds, dds) = warp(p, stance);
            for (j, f) in self.template.joints().iter().enumerate() {
                let k = 3 * leg + j;
                let amp = scale * stride_amp * self.subject.amplitude[k];
                let (y, dy, ddy) = f.eval(s);
                let deg = self.means[j] + amp * (y - self.means[j]) + self.subject.offset_deg[k];
                q[k] = deg.to_radians();
                qd[k] = (amp * dy * ds * rate).to_radians();
                qdd[k] = (amp * (ddy * ds * ds + dy * dds) * rate * rate).to_radians();
            }
            // This stride's contact [a, b), or the next stride's early strike.
            let ((a, b), (a_next, b_next)) = (self.timing[leg][0], self.timing[leg][1]);
            let (a, b, a_next, b_next) = (a + shift, b + shift, a_next + shift, b_next + shift);
            let (a, b) = (a, stance + b);
            if p >= a && p < b {
                stance_progress[leg] = Some(((p - a) / (b - a)).clamp(0.0, 1.0 - 1e-12));
                stance_len[leg] = b - a;
            } else if a_next < 0.0 && p - 1.0 >= a_next {
                let (a, b) = (a_next, stance + b_next);
                stance_progress[leg] = Some(((p - 1.0 - a) / (b - a)).clamp(0.0, 1.0 - 1e-12));
                stance_len[leg] = b - a;
            }
        }
        let contact = [stance_progress[0].is_some(), stance_progress[1].is_some()];
        let left_share = match contact {
            [true, false] => 1.0,
            [false, true] => 0.0,
            [true, true] => {
                // The foot that struck last takes over the weight between
                // its actual strike and the other foot's actual toe off, so
                // the insoles follow the contact instants, not the clock
                // that drives the angles.
                let (rl, rr) = (
                    stance_progress[0].unwrap_or(0.0),
                    stance_progress[1].unwrap_or(0.0),
                );
                let (lead, trail) = if rl < rr { (0, 1) } else { (1, 0) };
                let since = [rl, rr][lead] * stance_len[lead];
                let until = (1.0 - [rl, rr][trail]) * stance_len[trail];
                let u = if since + until > 0.0 {
                    since / (since + until)
                } else {
                    0.5
                };
                if lead == 0 {
                    smoothstep(u)
                } else {
                    1.0 - smoothstep(u)
                }
            }
            [false, false] => 0.5,
        };
        let weight = self.subject.mass_kg * G;
        let mut grf = [weight * left_share, weight * (1.0 - left_share)];
        for leg in 0..2 {
            if let Some(r) = stance_progress[leg] {
                // Double hump: +10 % near loading and push-off, −10 % mid stance.
                grf[leg] *= 1.0 + 0.1 * (TAU * r).cos();
            }
        }
        HumanSample {
            q,
            qd,
            qdd,
            contact,
            stance_progress,
            grf,
            left_share,
            cycle_phase: phases,
        }
    }

    /// The subject walked.
    pub fn subject(&self) -> &Subject {
        &self.subject
    }
}
