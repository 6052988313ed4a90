//! Matlab's `mapminmax`: each row (feature) mapped linearly onto [−1, 1]
//! from the range seen in the training data; a constant row is passed
//! through unchanged, as the reference's preprocessing does.

use serde::{Deserialize, Serialize};

/// Per-feature linear map `y = gain · (x − xmin) − 1`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MinMax {
    /// Smallest value per feature in the fitting data.
    pub xmin: Vec<f64>,
    /// Largest value per feature.
    pub xmax: Vec<f64>,
}

impl MinMax {
    /// The ranges of `rows` (each of `dim` values).
    pub fn fit<'a>(dim: usize, rows: impl Iterator<Item = &'a [f64]>) -> MinMax {
        let mut m = MinMax {
            xmin: vec![f64::INFINITY; dim],
            xmax: vec![f64::NEG_INFINITY; dim],
        };
        for r in rows {
            for (j, &v) in r.iter().take(dim).enumerate() {
                m.xmin[j] = m.xmin[j].min(v);
                m.xmax[j] = m.xmax[j].max(v);
            }
        }
        m
    }

    /// The identity on `dim` features (every row constant, so passed through).
    pub fn identity(dim: usize) -> MinMax {
        MinMax {
            xmin: vec![0.0; dim],
            xmax: vec![0.0; dim],
        }
    }

    fn constant(&self, j: usize) -> bool {
        // NaN ranges count as constant too.
        self.xmax[j].partial_cmp(&self.xmin[j]) != Some(std::cmp::Ordering::Greater)
    }

    /// Forward map of one value of feature `j`.
    #[inline]
    pub fn apply(&self, j: usize, x: f64) -> f64 {
        if self.constant(j) {
            x
        } else {
            2.0 * (x - self.xmin[j]) / (self.xmax[j] - self.xmin[j]) - 1.0
        }
    }

    /// Inverse map of one value of feature `j`.
    #[inline]
    pub fn reverse(&self, j: usize, y: f64) -> f64 {
        if self.constant(j) {
            y
        } else {
            (y + 1.0) * 0.5 * (self.xmax[j] - self.xmin[j]) + self.xmin[j]
        }
    }

    /// The forward map of feature `j` as `(gain, offset)`: `gain·x + offset`.
    pub fn forward_affine(&self, j: usize) -> (f64, f64) {
        if self.constant(j) {
            (1.0, 0.0)
        } else {
            let r = self.xmax[j] - self.xmin[j];
            (2.0 / r, -2.0 * self.xmin[j] / r - 1.0)
        }
    }

    /// The inverse map of feature `j` as `(gain, offset)`.
    pub fn reverse_affine(&self, j: usize) -> (f64, f64) {
        if self.constant(j) {
            (1.0, 0.0)
        } else {
            let h = 0.5 * (self.xmax[j] - self.xmin[j]);
            (h, h + self.xmin[j])
        }
    }
}
