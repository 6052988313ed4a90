//! The MLP classifier: the regression's hidden layers with 3 outputs
//! (left single, double, right single stance) on one-hot targets.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::work::Cancel;

use super::mlp::{MlpParams, ScaledNet};
use super::scg::ScgParams;
use super::{classify, Dataset, Estimator, PhaseModel, INPUTS, THETA};

/// How the classifier's outputs are trained.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClassOutput {
    /// Linear outputs fitted to one-hot targets (scaled to [−1, 1]) by LM:
    /// the reference's classifier, the default.
    #[default]
    OneHotLm,
    /// Softmax outputs and cross-entropy, by scaled conjugate gradient:
    /// Matlab `patternnet`'s choice.
    Softmax,
}

/// MLP classifier settings: the regression's, with 3 outputs.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClassifierParams {
    /// Network, division and LM settings (3 outputs are added to `hidden`).
    pub mlp: MlpParams,
    /// One-hot targets by LM (default) or softmax with cross-entropy.
    pub output: ClassOutput,
    /// Scaled conjugate gradient settings, for `output: softmax`
    /// (Matlab's `trainscg` defaults).
    pub scg: ScgParams,
}

/// The trained classifier: outputs scored per class (left single, double,
/// right single stance); the largest wins.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassifierModel(pub ScaledNet);

/// φ of each class index.
const CLASS_PHI: [f64; 3] = [-1.0, 0.0, 1.0];

impl Estimator for ClassifierParams {
    type Model = ClassifierModel;
    fn fit_until(&self, data: &Dataset, cancel: &Cancel) -> Result<ClassifierModel> {
        data.check("MLP classifier", 20)?;
        let mut t = vec![0.0; data.len() * 3];
        for (i, y) in data.y.iter().enumerate() {
            let c = (classify(*y, THETA) + 1) as usize;
            t[i * 3 + c] = 1.0;
        }
        for c in 0..3 {
            if !(0..data.len()).any(|i| t[i * 3 + c] == 1.0) {
                return Err(Error::Data(format!(
                    "MLP classifier: no sample of class φ = {} in the data",
                    CLASS_PHI[c]
                )));
            }
        }
        let softmax = (self.output == ClassOutput::Softmax).then_some(&self.scg);
        ScaledNet::train(&self.mlp, data, &t, 3, softmax, cancel).map(|(n, _)| ClassifierModel(n))
    }
}

impl PhaseModel for ClassifierModel {
    fn predict(&self, x: &[f64; INPUTS]) -> f64 {
        CLASS_PHI[(self.class(x) + 1) as usize]
    }
    fn class(&self, x: &[f64; INPUTS]) -> i8 {
        let mut out = [0.0; 8];
        self.0.outputs(x, &mut out);
        let mut best = 0;
        for c in 1..3 {
            if out[c] > out[best] {
                best = c;
            }
        }
        best as i8 - 1
    }
}
