//! Normative sagittal gait as a function of gait phase and speed.
//!
//! **Kinematics.** Joint-angle templates over one gait cycle (heel strike of
//! the same leg at 0 %) at a comfortable speed (about 1.3 m/s), read off the
//! normative curves of Winter (*The Biomechanics and Motor Control of Human
//! Gait*, 1991, and *Biomechanics and Motor Control of Human Movement*, 4th
//! ed., 2009, appendix A) and Perry & Burnfield (*Gait Analysis*, 2010):
//! - hip: about 30° flexion at heel strike, extension peaking near −10° at
//!   50 % (push-off), flexion again from pre-swing to about 33° in late swing;
//! - knee: about 5° at heel strike, a loading-response flexion of about 18°
//!   near 12 %, near extension in mid stance, the swing peak of about 62° at
//!   72 %;
//! - ankle: plantarflexion to about −6° after heel strike, dorsiflexion to
//!   about 11° in late stance, the plantarflexion peak of about −17° at toe
//!   off (62 %), then neutral in swing.
//!
//! The knots are interpolated by a periodic Catmull–Rom curve and turned into
//! an 8-harmonic Fourier series, so angles are smooth with analytic first and
//! second derivatives (the exoskeleton's inertia needs accelerations).
//!
//! **Speed.** Three laws, each a compact fit to published values:
//! - cadence = 112 · (v / 1.3)^0.4 · √(0.90 / leg length) steps/min: the
//!   power law of cadence on speed (Grieve & Gear 1966, exponent about 0.4;
//!   Murray et al. 1984: about 112 steps/min at 1.3 m/s), and the pendulum
//!   scaling of cadence with leg length (Alexander 1984). It gives about 68
//!   steps/min at 1 km/h and 100 at 3.5 km/h, as seen on treadmills at those
//!   speeds (Dal et al. 2010; Chung & Wang 2010);
//! - stance fraction = 0.59 + 0.20 · exp(−v / 0.4): about 60 % of the cycle at
//!   comfortable speed and about 69 % at 1 km/h, so each double support shrinks
//!   from about 19 % to 10 % of the cycle as speed rises (Murray et al. 1964;
//!   Hebenstreit et al. 2015);
//! - range of motion scale = 0.70 + 0.30 · (1 − exp(−v / 0.45)): joint
//!   excursions shrink at slow speed, the knee's swing peak to about 55° near
//!   1 km/h (Lelas et al. 2003; Schwartz et al. 2008).
//!
//! The template's toe off (62 %) is moved to the speed's stance fraction by a
//! smooth monotone time warp, s = p − c·sin(2πp)/(2π).

use std::f64::consts::TAU;

/// Template toe off, fraction of the cycle.
pub const TEMPLATE_TOE_OFF: f64 = 0.62;

const HARMONICS: usize = 8;

/// Knots (cycle %, deg) of the normative curves at comfortable speed.
const HIP_KNOTS: [(f64, f64); 14] = [
    (0.0, 30.0),
    (10.0, 27.0),
    (20.0, 19.0),
    (30.0, 9.0),
    (40.0, 0.0),
    (50.0, -9.0),
    (55.0, -7.0),
    (60.0, 0.0),
    (65.0, 9.0),
    (70.0, 19.0),
    (75.0, 26.0),
    (85.0, 33.0),
    (90.0, 33.0),
    (95.0, 31.0),
];
const KNEE_KNOTS: [(f64, f64); 17] = [
    (0.0, 5.0),
    (5.0, 12.0),
    (12.0, 18.0),
    (20.0, 15.0),
    (30.0, 8.0),
    (40.0, 5.0),
    (45.0, 6.0),
    (50.0, 10.0),
    (55.0, 20.0),
    (60.0, 36.0),
    (65.0, 51.0),
    (70.0, 60.0),
    (73.0, 62.0),
    (80.0, 53.0),
    (85.0, 39.0),
    (90.0, 21.0),
    (95.0, 8.0),
];
const ANKLE_KNOTS: [(f64, f64); 17] = [
    (0.0, 0.0),
    (5.0, -5.0),
    (8.0, -6.0),
    (12.0, -2.0),
    (20.0, 4.0),
    (30.0, 7.0),
    (40.0, 10.0),
    (45.0, 11.0),
    (50.0, 8.0),
    (55.0, 0.0),
    (60.0, -12.0),
    (63.0, -17.0),
    (67.0, -14.0),
    (70.0, -8.0),
    (75.0, -2.0),
    (85.0, 1.0),
    (95.0, 1.0),
];

/// A smooth periodic curve over one cycle: a₀ + Σ aₖcos(2πks) + bₖsin(2πks).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fourier {
    /// Mean.
    pub a0: f64,
    a: [f64; HARMONICS],
    b: [f64; HARMONICS],
}

impl Fourier {
    /// Fits the series to periodic knots (cycle fraction in [0, 1), value),
    /// interpolated by a periodic Catmull–Rom curve.
    pub fn from_knots(knots: &[(f64, f64)]) -> Self {
        let n = knots.len();
        let at = |i: isize| -> (f64, f64) {
            let k = i.rem_euclid(n as isize) as usize;
            let wraps = i.div_euclid(n as isize) as f64;
            (knots[k].0 + wraps, knots[k].1)
        };
        let spline = |s: f64| -> f64 {
            let i = (0..n).rev().find(|&i| knots[i].0 <= s).unwrap_or(0) as isize;
            let (x0, y0) = at(i - 1);
            let (x1, y1) = at(i);
            let (x2, y2) = at(i + 1);
            let (x3, y3) = at(i + 2);
            let m1 = (y2 - y0) / (x2 - x0) * (x2 - x1);
            let m2 = (y3 - y1) / (x3 - x1) * (x2 - x1);
            let t = (s - x1) / (x2 - x1);
            let (t2, t3) = (t * t, t * t * t);
            (2.0 * t3 - 3.0 * t2 + 1.0) * y1
                + (t3 - 2.0 * t2 + t) * m1
                + (-2.0 * t3 + 3.0 * t2) * y2
                + (t3 - t2) * m2
        };
        // Fourier coefficients by a fine rectangle rule, exact for periodic data.
        let samples = 2000;
        let mut f = Fourier {
            a0: 0.0,
            a: [0.0; HARMONICS],
            b: [0.0; HARMONICS],
        };
        for j in 0..samples {
            let s = j as f64 / samples as f64;
            let y = spline(s);
            f.a0 += y / samples as f64;
            for k in 0..HARMONICS {
                let w = TAU * (k + 1) as f64 * s;
                f.a[k] += 2.0 * y * w.cos() / samples as f64;
                f.b[k] += 2.0 * y * w.sin() / samples as f64;
            }
        }
        f
    }

    /// Value and first and second derivatives with respect to the cycle fraction.
    pub fn eval(&self, s: f64) -> (f64, f64, f64) {
        let (s1, c1) = (TAU * s).sin_cos();
        let (mut sk, mut ck) = (s1, c1);
        let (mut y, mut dy, mut ddy) = (self.a0, 0.0, 0.0);
        for k in 0..HARMONICS {
            let w = TAU * (k + 1) as f64;
            y += self.a[k] * ck + self.b[k] * sk;
            dy += w * (-self.a[k] * sk + self.b[k] * ck);
            ddy -= w * w * (self.a[k] * ck + self.b[k] * sk);
            // Angle-addition recurrence for the next harmonic.
            (sk, ck) = (sk * c1 + ck * s1, ck * c1 - sk * s1);
        }
        (y, dy, ddy)
    }
}

/// The three joint templates of one leg (hip, knee, ankle), in degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitTemplate {
    /// Hip flexion.
    pub hip: Fourier,
    /// Knee flexion.
    pub knee: Fourier,
    /// Ankle dorsiflexion.
    pub ankle: Fourier,
}

impl GaitTemplate {
    /// The normative templates.
    pub fn normative() -> Self {
        let pct = |k: &[(f64, f64)]| k.iter().map(|(x, y)| (x / 100.0, *y)).collect::<Vec<_>>();
        GaitTemplate {
            hip: Fourier::from_knots(&pct(&HIP_KNOTS)),
            knee: Fourier::from_knots(&pct(&KNEE_KNOTS)),
            ankle: Fourier::from_knots(&pct(&ANKLE_KNOTS)),
        }
    }

    /// The joints in order hip, knee, ankle.
    pub fn joints(&self) -> [&Fourier; 3] {
        [&self.hip, &self.knee, &self.ankle]
    }
}

/// Cadence in steps per minute at speed `v` (m/s) for a leg length in m.
pub fn cadence_steps_per_min(v: f64, leg_length: f64) -> f64 {
    112.0 * (v.max(0.0) / 1.3).powf(0.4) * (0.90 / leg_length).sqrt()
}

/// Stance as a fraction of the gait cycle at speed `v` (m/s).
pub fn stance_fraction(v: f64) -> f64 {
    0.59 + 0.20 * (-v.max(0.0) / 0.4).exp()
}

/// Range-of-motion scale at speed `v` (m/s), 1 at comfortable speed.
pub fn amplitude_scale(v: f64) -> f64 {
    0.70 + 0.30 * (1.0 - (-v.max(0.0) / 0.45).exp())
}

/// The smooth time warp that moves the template's toe off to `stance`:
/// returns the template phase s and ds/dp, d²s/dp² for cycle phase p.
///
/// The warp stays monotone only for |c| < 1; c is clamped to ±0.85, which
/// places toe off exactly for stance fractions up to about 0.75 (speeds above
/// about 0.1 m/s) and as near as a monotone warp allows below.
pub fn warp(p: f64, stance: f64) -> (f64, f64, f64) {
    let c = ((stance - TEMPLATE_TOE_OFF) * TAU / (TAU * stance).sin()).clamp(-0.85, 0.85);
    let (sn, cs) = (TAU * p).sin_cos();
    (p - c * sn / TAU, 1.0 - c * cs, c * TAU * sn)
}
