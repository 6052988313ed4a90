//! Gait-phase estimators: φ from the six sagittal joint angles.
//!
//! Read first: this file (the shared shape), then the estimators, one file
//! each (`linear.rs`, `mlp.rs`, `classifier.rs`), then [`net`] (the network;
//! `lanes.rs` its arithmetic) and [`lm`] (its Levenberg–Marquardt
//! training), then [`cv`] (cross-validation).
//!
//! Every estimator has one shape: a serde `Params` with documented defaults
//! that implements [`Estimator`] (`params.fit(&data) -> Result<Model>`), and
//! a `Model` that implements [`PhaseModel`] (`predict(&x)`, φ̂ for one
//! sample of angles). The three of the reference:
//! - [`LinearParams`]: least squares of φ on the 6 angles plus a bias (faer QR);
//! - [`MlpParams`]: the 6-8-6-3-1 regression network, trained with LM;
//! - [`ClassifierParams`]: the same hidden layers with 3 outputs (left
//!   single, double, right single stance) on one-hot targets, trained with
//!   LM as the reference did, or (`output: softmax`, `--estimator
//!   mlp-softmax`) with softmax and cross-entropy by scaled conjugate
//!   gradient ([`scg`]), as Matlab's `patternnet`.
//!
//! A regression's φ̂ is classified by the threshold θ = 0.1 ([`classify`]);
//! the classifier's class is mapped back to φ ∈ {−1, 0, 1} for its RMSE.

mod classifier;
pub mod cv;
pub mod data;
pub mod file;
mod lanes;
mod linear;
pub mod lm;
mod mlp;
pub mod net;
pub mod online;
pub mod scale;
pub mod scg;
pub mod train;

use serde::{Deserialize, Serialize};

pub use classifier::{ClassOutput, ClassifierModel, ClassifierParams};
pub use linear::{LinearModel, LinearParams};
pub use mlp::{raw_net, Division, MlpModel, MlpParams, ScaledNet, Training};

use crate::error::{Error, Result};
use crate::work::Cancel;
use scg::ScgParams;

/// Joint angles per sample: l_hip, l_knee, l_ankle, r_hip, r_knee, r_ankle.
pub const INPUTS: usize = 6;

/// The reference's threshold θ between single and double stance.
pub const THETA: f64 = 0.1;

/// Samples to learn from or to test on.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Dataset {
    /// Joint angles, deg, in [`INPUTS`] order.
    pub x: Vec<[f64; INPUTS]>,
    /// Ground-truth φ ∈ {−1, 0, 1}.
    pub y: Vec<f64>,
    /// Sampling rate, Hz (for durations).
    pub rate_hz: f64,
}

impl Dataset {
    /// Samples.
    pub fn len(&self) -> usize {
        self.y.len()
    }

    /// No samples.
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }

    /// The samples at `idx`, in that order.
    pub fn select(&self, idx: &[usize]) -> Dataset {
        Dataset {
            x: idx.iter().map(|&i| self.x[i]).collect(),
            y: idx.iter().map(|&i| self.y[i]).collect(),
            rate_hz: self.rate_hz,
        }
    }

    /// A short digest of the samples (SHA-256 of their bytes), for model metadata.
    pub fn hash(&self) -> String {
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        for (x, y) in self.x.iter().zip(&self.y) {
            for v in x {
                h.update(v.to_le_bytes());
            }
            h.update(y.to_le_bytes());
        }
        h.finalize()
            .iter()
            .take(16)
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    fn check(&self, what: &str, min: usize) -> Result<()> {
        if self.len() < min || self.x.len() != self.y.len() {
            return Err(Error::Data(format!(
                "{what} needs at least {min} samples with angles and φ; got {} angles and {} labels",
                self.x.len(),
                self.y.len()
            )));
        }
        if let Some(i) = (0..self.len())
            .find(|&i| !self.y[i].is_finite() || self.x[i].iter().any(|v| !v.is_finite()))
        {
            return Err(Error::Data(format!(
                "{what}: sample {i} is not finite ({:?}, φ {})",
                self.x[i], self.y[i]
            )));
        }
        Ok(())
    }
}

/// Class of a regression output: +1 above θ, −1 below −θ, 0 between
/// (θ itself is double stance).
pub fn classify(phi: f64, theta: f64) -> i8 {
    if phi > theta {
        1
    } else if phi < -theta {
        -1
    } else {
        0
    }
}

/// A trained estimator.
pub trait PhaseModel: Send + Sync {
    /// φ̂ for one sample of angles (deg).
    fn predict(&self, x: &[f64; INPUTS]) -> f64;
    /// The stance class for one sample: −1, 0 or +1.
    fn class(&self, x: &[f64; INPUTS]) -> i8 {
        classify(self.predict(x), THETA)
    }
}

/// Parameters that can fit a model.
pub trait Estimator {
    /// What fitting produces.
    type Model: PhaseModel + Serialize + for<'de> Deserialize<'de> + Clone;
    /// Fits a model to `data`.
    fn fit(&self, data: &Dataset) -> Result<Self::Model> {
        self.fit_until(data, &Cancel::default())
    }
    /// [`Estimator::fit`] until `cancel` is set: an iterative training
    /// checks it before each epoch and then ends with
    /// [`crate::Error::Interrupted`].
    fn fit_until(&self, data: &Dataset, cancel: &Cancel) -> Result<Self::Model>;
}

/// The estimators by name (protocol data: [`crate::config::protocol::EstimatorKind`]).
pub use crate::config::protocol::EstimatorKind as Kind;

/// Any estimator's parameters, for files and the command line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "estimator", rename_all = "kebab-case")]
pub enum AnyParams {
    /// Linear regression.
    Linear(LinearParams),
    /// MLP regression.
    Mlp(MlpParams),
    /// MLP classifier.
    MlpClass(ClassifierParams),
}

impl AnyParams {
    /// The defaults of `kind`, with `seed` where it applies.
    pub fn defaults(kind: Kind, seed: u64) -> AnyParams {
        match kind {
            Kind::Linear => AnyParams::Linear(LinearParams::default()),
            Kind::Mlp => AnyParams::Mlp(MlpParams {
                seed,
                ..MlpParams::default()
            }),
            Kind::MlpClass | Kind::MlpSoftmax => AnyParams::MlpClass(ClassifierParams {
                mlp: MlpParams {
                    seed,
                    ..MlpParams::default()
                },
                output: if kind == Kind::MlpSoftmax {
                    ClassOutput::Softmax
                } else {
                    ClassOutput::OneHotLm
                },
                scg: ScgParams::default(),
            }),
        }
    }

    /// The same with `threads` training threads (0: all cores; the model
    /// does not depend on it).
    pub fn with_threads(mut self, threads: usize) -> AnyParams {
        match &mut self {
            AnyParams::Linear(_) => {}
            AnyParams::Mlp(p) => p.threads = threads,
            AnyParams::MlpClass(p) => p.mlp.threads = threads,
        }
        self
    }

    /// Which estimator.
    pub fn kind(&self) -> Kind {
        match self {
            AnyParams::Linear(_) => Kind::Linear,
            AnyParams::Mlp(_) => Kind::Mlp,
            AnyParams::MlpClass(p) => match p.output {
                ClassOutput::OneHotLm => Kind::MlpClass,
                ClassOutput::Softmax => Kind::MlpSoftmax,
            },
        }
    }

    /// Fits the estimator.
    pub fn fit(&self, data: &Dataset) -> Result<AnyModel> {
        self.fit_until(data, &Cancel::default())
    }

    /// [`AnyParams::fit`] until `cancel` is set ([`Estimator::fit_until`]).
    pub fn fit_until(&self, data: &Dataset, cancel: &Cancel) -> Result<AnyModel> {
        Ok(match self {
            AnyParams::Linear(p) => AnyModel::Linear(p.fit_until(data, cancel)?),
            AnyParams::Mlp(p) => AnyModel::Mlp(p.fit_until(data, cancel)?),
            AnyParams::MlpClass(p) => AnyModel::MlpClass(p.fit_until(data, cancel)?),
        })
    }
}

/// Any trained model, as stored in a model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "estimator", rename_all = "kebab-case")]
pub enum AnyModel {
    /// Linear regression.
    Linear(LinearModel),
    /// MLP regression.
    Mlp(MlpModel),
    /// MLP classifier.
    MlpClass(ClassifierModel),
}

impl PhaseModel for AnyModel {
    fn predict(&self, x: &[f64; INPUTS]) -> f64 {
        match self {
            AnyModel::Linear(m) => m.predict(x),
            AnyModel::Mlp(m) => m.predict(x),
            AnyModel::MlpClass(m) => m.predict(x),
        }
    }
    fn class(&self, x: &[f64; INPUTS]) -> i8 {
        match self {
            AnyModel::Linear(m) => m.class(x),
            AnyModel::Mlp(m) => m.class(x),
            AnyModel::MlpClass(m) => m.class(x),
        }
    }
}

/// φ̂ for the driver from a trained model (e.g. read from a model file):
/// the frame's angles in degrees through [`PhaseModel::predict`], limited
/// to [−1, 1]. Allocation-free: the models predict on the stack.
#[derive(Debug, Clone)]
pub struct ModelPhaseSource(pub AnyModel);

impl crate::tick::PhaseSource for ModelPhaseSource {
    fn estimate(&mut self, frame: &crate::device::SensorFrame) -> f64 {
        let x: [f64; INPUTS] = std::array::from_fn(|j| frame.q[j].to_degrees());
        self.0.predict(&x).clamp(-1.0, 1.0)
    }
    fn network(&self) -> Option<(u64, crate::tick::Weights)> {
        match &self.0 {
            AnyModel::Mlp(m) => m.raw_net().map(|n| (1, n.into())),
            _ => None,
        }
    }
}
