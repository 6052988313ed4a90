//! Running sums of a signal's magnitude per channel (a cuff's force, a
//! joint's torque rate), for the indicators' RMS, mean and peak: finite
//! values only, and NaN for a channel that had none.

/// The sums of `N` channels.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sums<const N: usize> {
    sq: [f64; N],
    abs: [f64; N],
    n: [u64; N],
    peak: [f64; N],
}

impl<const N: usize> Default for Sums<N> {
    fn default() -> Self {
        Sums {
            sq: [0.0; N],
            abs: [0.0; N],
            n: [0; N],
            peak: [0.0; N],
        }
    }
}

impl<const N: usize> Sums<N> {
    /// Adds one value per channel; a value that is not finite is passed over.
    pub(crate) fn add(&mut self, v: &[f64; N]) {
        for (c, &x) in v.iter().enumerate() {
            if x.is_finite() {
                self.sq[c] += x * x;
                self.abs[c] += x.abs();
                self.n[c] += 1;
                self.peak[c] = self.peak[c].max(x.abs());
            }
        }
    }

    /// Values taken on channel `c`.
    pub(crate) fn count(&self, c: usize) -> u64 {
        self.n[c]
    }

    fn per(&self, c: usize, v: f64) -> f64 {
        if self.n[c] == 0 {
            f64::NAN
        } else {
            v / self.n[c] as f64
        }
    }

    /// Root mean square of channel `c`.
    pub(crate) fn rms(&self, c: usize) -> f64 {
        self.per(c, self.sq[c]).sqrt()
    }

    /// Mean magnitude of channel `c`.
    pub(crate) fn mean_abs(&self, c: usize) -> f64 {
        self.per(c, self.abs[c])
    }

    /// Largest magnitude of channel `c`.
    pub(crate) fn peak(&self, c: usize) -> f64 {
        if self.n[c] == 0 {
            f64::NAN
        } else {
            self.peak[c]
        }
    }
}
