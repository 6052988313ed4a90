//! What a protocol calibrates and what its reference published: the
//! estimators cross-validated on the calibration trial, the one run in the
//! loop of the closed-loop trials, and the published figures with the
//! table or figure of the paper each comes from. Data here;
//! [`crate::reproduce`] runs it and sets ours beside theirs.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// The estimators by name, as in model files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorKind {
    /// Linear regression.
    Linear,
    /// MLP regression 6-8-6-3-1.
    Mlp,
    /// MLP classifier 6-8-6-3-3 on one-hot targets by LM.
    MlpClass,
    /// The same classifier with softmax and cross-entropy by SCG.
    MlpSoftmax,
}

impl EstimatorKind {
    /// Every estimator.
    pub const ALL: [EstimatorKind; 4] = [
        EstimatorKind::Linear,
        EstimatorKind::Mlp,
        EstimatorKind::MlpClass,
        EstimatorKind::MlpSoftmax,
    ];

    /// The estimator of a [`EstimatorKind::name`].
    pub fn from_name(name: &str) -> Option<EstimatorKind> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The name, as in model files.
    pub fn name(self) -> &'static str {
        match self {
            EstimatorKind::Linear => "linear",
            EstimatorKind::Mlp => "mlp",
            EstimatorKind::MlpClass => "mlp-class",
            EstimatorKind::MlpSoftmax => "mlp-softmax",
        }
    }
}

/// The calibration: which estimators, and which runs in the loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// Cross-validated on every subject's calibration trial, in this order.
    pub estimators: Vec<EstimatorKind>,
    /// Trained on the whole calibration trial and run in the loop of the
    /// closed-loop trials: the reference's (its table "OnlineLin").
    pub in_the_loop: EstimatorKind,
    /// Further estimators trained the same way and run in the loop of the
    /// same trials, reported as beyond the reference (and the start of an
    /// online session that starts from the calibration).
    #[serde(default)]
    pub also_in_the_loop: Vec<EstimatorKind>,
    /// A claim that one estimator is not worse than another, checked on
    /// the subjects' paired results by stated margins.
    #[serde(default)]
    pub non_inferiority: Option<NonInferiority>,
}

/// "`estimator` is not worse than `against`": its RMSE above the other's by
/// less than `rmse`, its accuracy below by less than `accuracy` points
/// (each margin given is checked; at least one), each judged by the upper
/// (lower) end of the 95 % interval of the paired difference over subjects
/// (Hodges–Lehmann, [`crate::stats::compare`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NonInferiority {
    /// The estimator claimed not worse.
    pub estimator: EstimatorKind,
    /// The one it is compared with.
    pub against: EstimatorKind,
    /// RMSE margin.
    #[serde(default)]
    pub rmse: Option<f64>,
    /// Accuracy margin, percentage points.
    #[serde(default)]
    pub accuracy: Option<f64>,
    /// The claim, in the reference's words.
    pub claim: String,
    /// Why the margins are what they are (printed with the check).
    #[serde(default)]
    pub reason: String,
}

impl Default for Calibration {
    fn default() -> Self {
        Calibration {
            estimators: vec![
                EstimatorKind::Linear,
                EstimatorKind::Mlp,
                EstimatorKind::MlpClass,
            ],
            in_the_loop: EstimatorKind::Mlp,
            also_in_the_loop: Vec::new(),
            non_inferiority: None,
        }
    }
}

/// Cross-validated RMSE and accuracy (%) by estimator, as published.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PublishedCv {
    /// The paper's table (its LaTeX label) and what it shows.
    pub cite: String,
    /// RMSE by estimator.
    pub rmse: BTreeMap<EstimatorKind, f64>,
    /// Accuracy, %, by estimator.
    pub accuracy: BTreeMap<EstimatorKind, f64>,
}

/// One published figure by estimator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PublishedByEstimator {
    /// The paper's table or figure (its LaTeX label) and what it shows.
    pub cite: String,
    /// The figure by estimator.
    pub value: BTreeMap<EstimatorKind, f64>,
}

/// What the reference published, each figure with its source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Published {
    /// The cross-validation table.
    #[serde(default)]
    pub cross_validation: Option<PublishedCv>,
    /// Monotonicity of the estimates.
    #[serde(default)]
    pub monotonicity: Option<PublishedByEstimator>,
    /// The closed-loop table.
    #[serde(default)]
    pub closed_loop: Option<PublishedClosedLoop>,
    /// The online-training result.
    #[serde(default)]
    pub online: Option<PublishedOnline>,
}

/// One published RMSE and accuracy.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PublishedCell {
    /// RMSE.
    pub rmse: f64,
    /// Accuracy, %.
    pub accuracy: f64,
}

/// The closed-loop table: one estimator trained on the whole calibration
/// trial (its training row), then in the loop of each trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PublishedClosedLoop {
    /// The paper's table (its LaTeX label) and what it shows.
    pub cite: String,
    /// The estimator in the loop.
    pub estimator: EstimatorKind,
    /// Its scores on the calibration trial it was trained on.
    pub training: PublishedCell,
    /// Its scores in the loop, by the protocol's trial id.
    pub trials: BTreeMap<String, PublishedCell>,
}

/// The online-training result: the accuracy over a sliding window,
/// averaged from `after_s` into the session, and the off-line accuracies it
/// beat.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PublishedOnline {
    /// The paper's figures (their LaTeX labels) and what they show.
    pub cite: String,
    /// The protocol's online session that reproduces it (its id).
    pub session: String,
    /// Windowed accuracy, %, averaged from `after_s` on.
    pub windowed_accuracy: f64,
    /// Where the average starts, s into the session.
    pub after_s: f64,
    /// The off-line accuracies it is above: at most this, %.
    pub offline_accuracy_at_most: f64,
}
