//! The linear regression: least squares of φ on the six angles plus a
//! bias (faer's QR).

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::work::Cancel;

use faer::linalg::solvers::SolveLstsq;
use faer::Mat;

use super::{Dataset, Estimator, PhaseModel, INPUTS};

/// Linear regression settings (none needed: least squares has one answer).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinearParams {}

/// φ̂ = b + Σ wᵢ xᵢ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearModel {
    /// One weight per angle.
    pub w: [f64; INPUTS],
    /// Bias.
    pub b: f64,
}

impl Estimator for LinearParams {
    type Model = LinearModel;
    /// One least-squares solve: too short to be worth cancelling.
    fn fit_until(&self, data: &Dataset, _: &Cancel) -> Result<LinearModel> {
        data.check("linear regression", INPUTS + 1)?;
        let n = data.len();
        let a = Mat::<f64>::from_fn(
            n,
            INPUTS + 1,
            |i, j| {
                if j < INPUTS {
                    data.x[i][j]
                } else {
                    1.0
                }
            },
        );
        let y = Mat::<f64>::from_fn(n, 1, |i, _| data.y[i]);
        let sol = a.col_piv_qr().solve_lstsq(&y);
        let mut w = [0.0; INPUTS];
        for (j, v) in w.iter_mut().enumerate() {
            *v = sol[(j, 0)];
        }
        Ok(LinearModel {
            w,
            b: sol[(INPUTS, 0)],
        })
    }
}

impl PhaseModel for LinearModel {
    fn predict(&self, x: &[f64; INPUTS]) -> f64 {
        self.b + self.w.iter().zip(x).map(|(w, x)| w * x).sum::<f64>()
    }
}
