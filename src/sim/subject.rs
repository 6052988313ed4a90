//! The virtual cohort: anthropometry and personal gait style, drawn from the
//! simulated testbed's seed.
//!
//! Subject k is drawn from its own random stream, seeded by (seed, k), so a
//! subject is the same whether 3 or 15 are simulated. Stature is normal
//! around the population mean (the reference cohort: 1.76 ± 0.04 m); leg
//! length (trochanteric height) is 0.530 of stature (Winter 2009, table 4.1);
//! body mass follows from a normal body-mass index.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::config::testbed::Population;

/// One virtual subject.
#[derive(Debug, Clone, PartialEq)]
pub struct Subject {
    /// 1-based identifier.
    pub id: u32,
    /// Stature, m.
    pub height_m: f64,
    /// Trochanteric height, m.
    pub leg_length_m: f64,
    /// Body mass, kg.
    pub mass_kg: f64,
    /// Age, years (recorded in the subject file, no effect on gait).
    pub age: f64,
    /// Joint-angle offsets, deg, standardized joint order.
    pub offset_deg: [f64; 6],
    /// Range-of-motion scale per joint, standardized order.
    pub amplitude: [f64; 6],
    /// Personal cadence scale.
    pub cadence_scale: f64,
    /// Extra lag of the right leg behind half a cycle, fraction of the cycle.
    pub phase_lag: f64,
    /// Gain of each of the 8 FSRs (left heel..toe, right heel..toe).
    pub fsr_gain: [f64; 8],
    /// Seed of this subject's stream.
    pub seed: u64,
}

/// Normal sample, clamped to ±3 sd so that no draw is absurd.
pub fn normal(rng: &mut impl Rng, mean: f64, sd: f64) -> f64 {
    if sd <= 0.0 {
        return mean;
    }
    let n: f64 = Normal::new(0.0, 1.0).map(|d| d.sample(rng)).unwrap_or(0.0);
    mean + sd * n.clamp(-3.0, 3.0)
}

/// The stream of subject `id` under `seed`.
pub fn subject_seed(seed: u64, id: u32) -> u64 {
    // SplitMix64 step: distinct, well-mixed seeds for neighbouring ids.
    let mut z = seed ^ (u64::from(id).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Subject {
    /// Draws subject `id` of `pop`.
    pub fn draw(id: u32, pop: &Population, seed: u64, fsr_gain_sd: f64) -> Self {
        let s = subject_seed(seed, id);
        let mut rng = ChaCha8Rng::seed_from_u64(s);
        let height = normal(&mut rng, pop.height_mean_m, pop.height_sd_m);
        let bmi = normal(&mut rng, pop.bmi_mean, pop.bmi_sd);
        let asym = normal(&mut rng, 0.0, pop.asymmetry_sd);
        let mut offset = [0.0; 6];
        let mut amplitude = [0.0; 6];
        for j in 0..3 {
            let o = normal(&mut rng, 0.0, pop.offset_sd_deg);
            let a = normal(&mut rng, 1.0, pop.amplitude_sd);
            // Left and right share the style, with a small personal asymmetry.
            offset[j] = o + normal(&mut rng, 0.0, pop.offset_sd_deg * 0.25);
            offset[j + 3] = o + normal(&mut rng, 0.0, pop.offset_sd_deg * 0.25);
            amplitude[j] = a * (1.0 + asym / 2.0);
            amplitude[j + 3] = a * (1.0 - asym / 2.0);
        }
        let mut fsr_gain = [1.0; 8];
        for g in &mut fsr_gain {
            *g = normal(&mut rng, 1.0, fsr_gain_sd).max(0.3);
        }
        Subject {
            id,
            height_m: height,
            leg_length_m: height * pop.leg_length_ratio,
            mass_kg: bmi * height * height,
            age: rng.random_range(22.0..40.0f64).round(),
            offset_deg: offset,
            amplitude,
            cadence_scale: normal(&mut rng, 1.0, pop.cadence_sd),
            phase_lag: normal(&mut rng, 0.0, pop.asymmetry_sd / 3.0),
            fsr_gain,
            seed: s,
        }
    }
}

/// The cohort of `n` subjects (ids 1..=n).
pub fn cohort(pop: &Population, seed: u64, n: u32, fsr_gain_sd: f64) -> Vec<Subject> {
    (1..=n)
        .map(|id| Subject::draw(id, pop, seed, fsr_gain_sd))
        .collect()
}
