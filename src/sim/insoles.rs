//! FSR insole signals: 4 sensors per sole (heel, first and fifth metatarsal
//! heads, toe) from the foot's loading.
//!
//! The centre of pressure rolls from heel to toe through stance (Perry &
//! Burnfield 2010: heel contact to about 30–50 % of stance, forefoot from
//! about 15 %, toe from about 50 % to toe off), so each sensor's share of the
//! sole force is a bump over stance progress. FSRs see only part of the load
//! (they cover a fraction of the sole; `sensors.fsr_coverage`), each with its own gain,
//! white noise, a mean-reverting baseline drift (readings clipped at zero), an occasional
//! missed stance (the sensor reads nothing for a whole stance: a small disc
//! under a pressure pattern that moves from step to step; calibrated, with
//! the coverage, so that the insoles' double support has the share that
//! gives the reference's estimator accuracies) and occasional
//! spurious readings in swing (a brief bump). These are the irregularities
//! that make real insole phase labels imperfect.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::testbed::SensorNoise;
use crate::sim::subject::normal;
use crate::sim::walker::HumanSample;

/// Share of sensor `i` (heel, met1, met5, toe) at stance progress `r`.
fn shares(r: f64) -> [f64; 4] {
    let bump = |c: f64, w: f64| (-((r - c) / w).powi(2)).exp();
    let heel = bump(0.0, 0.28);
    let met1 = bump(0.62, 0.26);
    let met5 = bump(0.52, 0.26) * 0.8;
    let toe = bump(0.92, 0.14);
    let sum = heel + met1 + met5 + toe;
    [heel / sum, met1 / sum, met5 / sum, toe / sum]
}

/// The 8 FSRs of a subject's insoles.
#[derive(Debug, Clone)]
pub struct Insoles {
    gain: [f64; 8],
    drift: [f64; 8],
    missed: [bool; 8],
    spurious_left: [f64; 8],
    in_stance: [bool; 2],
    noise: SensorNoise,
    max_force: f64,
    rng: ChaCha8Rng,
}

impl Insoles {
    /// Insoles with per-sensor gains, a noise model and a random stream.
    pub fn new(gain: [f64; 8], noise: SensorNoise, max_force: f64, seed: u64) -> Self {
        Insoles {
            gain,
            drift: [0.0; 8],
            missed: [false; 8],
            spurious_left: [0.0; 8],
            in_stance: [true; 2],
            noise,
            max_force,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// The 8 readings (N) for one tick of `dt` seconds.
    pub fn step(&mut self, h: &HumanSample, dt: f64) -> [f64; 8] {
        let mut out = [0.0; 8];
        for foot in 0..2 {
            let stance = h.stance_progress[foot];
            let starts = stance.is_some() && !self.in_stance[foot];
            let ends = stance.is_none() && self.in_stance[foot];
            self.in_stance[foot] = stance.is_some();
            for k in 0..4 {
                let i = 4 * foot + k;
                if starts {
                    self.missed[i] = self.rng.random::<f64>() < self.noise.fsr_missed_contact_prob;
                }
                if ends && self.rng.random::<f64>() < self.noise.fsr_spurious_prob {
                    // A false reading some time in the coming swing, 30 to 80 ms long.
                    self.spurious_left[i] = -self.rng.random_range(0.05..0.25);
                }
                let mut f = match stance {
                    Some(r) if !self.missed[i] => {
                        h.grf[foot] * shares(r)[k] * self.noise.fsr_coverage * self.gain[i]
                    }
                    _ => 0.0,
                };
                if self.spurious_left[i] < 0.0 {
                    self.spurious_left[i] += dt;
                    if self.spurious_left[i] >= 0.0 {
                        self.spurious_left[i] = self.rng.random_range(0.03..0.08);
                    }
                } else if self.spurious_left[i] > 0.0 {
                    f += 60.0 * self.gain[i];
                    self.spurious_left[i] = (self.spurious_left[i] - dt).max(0.0);
                }
                let relax = dt / self.noise.fsr_drift_tau_s.max(dt);
                self.drift[i] = (self.drift[i] * (1.0 - relax)
                    + normal(
                        &mut self.rng,
                        0.0,
                        self.noise.fsr_drift_n_per_sqrt_s * dt.sqrt(),
                    ))
                .clamp(-20.0, 20.0);
                let v = f + self.drift[i] + normal(&mut self.rng, 0.0, self.noise.fsr_noise_n);
                out[i] = v.clamp(0.0, self.max_force);
            }
        }
        out
    }
}
