//! A protocol's online training: how the network is retrained while the
//! subject walks (the `online:` defaults and a trial's `training:`). Data
//! here; [`crate::estimate::online`] trains.

use serde::{Deserialize, Serialize};

/// How each training cycle updates the network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum OnlineMode {
    /// Per-sample gradient steps with momentum, in buffer order (`trains`).
    Sequential,
    /// One momentum step per epoch on the buffer's mean gradient.
    Batch,
    /// Levenberg–Marquardt on all data seen (up to `history_s`).
    Lm {
        /// Epochs per cycle (at most).
        epochs: usize,
    },
}

/// What each training step lowers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Objective {
    /// The squared phase error (the reference's).
    Phase,
    /// The reference's future work: the squared phase error plus, within
    /// `window_s` of a transition of the insoles' phase, the squared step of
    /// φ̂ between consecutive samples, weighted by the cuff force and the
    /// joint torque rate measured there (each relative to its mean over the
    /// buffer) times `weight`. Blend's torque moves with φ̂, so a step of φ̂
    /// where the user pushes on the cuffs is what this penalizes; the
    /// forces exist only while the control is active.
    Transitions {
        /// Weight of the transition term against the phase error.
        weight: f64,
        /// Half-width of the window around a transition, s.
        window_s: f64,
    },
}

/// Online training settings; defaults are the reference's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OnlineParams {
    /// Hidden layers (8, 6, 3).
    pub hidden: Vec<usize>,
    /// Length of the circular buffer, s of samples (20).
    pub buffer_s: f64,
    /// Time between training cycles, s (20).
    pub period_s: f64,
    /// The update of a cycle (sequential).
    pub mode: OnlineMode,
    /// Epochs per cycle for the gradient modes (1).
    pub epochs: usize,
    /// Learning rate (0.01).
    pub lr: f64,
    /// Momentum (0.9).
    pub mc: f64,
    /// Samples kept for the LM mode, s (600).
    pub history_s: f64,
    /// What a step lowers (the phase error).
    pub objective: Objective,
    /// Window of the windowed scores, s (5).
    pub window_s: f64,
    /// Seed of the initial weights (1).
    pub seed: u64,
    /// Train inside the tick at the scheduled time, without a thread (false).
    /// For simulated sessions on a virtual clock: training then takes no
    /// session time and the new weights run from the next tick, so a
    /// session is the same bits on every run. It blocks the tick, so never
    /// for a real device.
    pub synchronous: bool,
}

impl Default for OnlineParams {
    fn default() -> Self {
        OnlineParams {
            hidden: vec![8, 6, 3],
            buffer_s: 20.0,
            period_s: 20.0,
            mode: OnlineMode::Sequential,
            epochs: 1,
            lr: 0.01,
            mc: 0.9,
            history_s: 600.0,
            objective: Objective::Phase,
            window_s: 5.0,
            seed: 1,
            synchronous: false,
        }
    }
}

/// Where an online session's network starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OnlineStart {
    /// Small random weights, made from the first full buffer (the
    /// reference's).
    Random,
    /// The subject's MLP trained on its calibration trial.
    Calibration,
}

/// An online-training session: unassisted walking, then assisted, on a
/// treadmill at one speed, the phase estimate retrained as the subject
/// walks.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OnlineSession {
    /// Name (report rows, `summary.json`).
    pub id: String,
    /// What the session is, with the reference's section when it is one.
    pub about: String,
    /// Not in the reference: reported as beyond it.
    #[serde(default)]
    pub beyond_the_paper: bool,
    /// Treadmill speed, km/h.
    pub speed_kmh: f64,
    /// Unassisted part, s.
    pub unassisted_s: f64,
    /// Assisted part, s.
    pub assisted_s: f64,
    /// The controller of the assisted part (one of the protocol's).
    pub controller: String,
    /// Where the network starts.
    pub start: OnlineStart,
    /// Whether the controller takes φ̂ from the online network; if not, the
    /// network only observes and the controller runs on the estimator in
    /// the loop of the closed-loop trials (the reference's).
    #[serde(default)]
    pub drives: bool,
    /// Another session (its id) this one is compared with, subject by
    /// subject, over the assisted part.
    #[serde(default)]
    pub against: Option<String>,
    /// Online training settings (the reference's when absent).
    #[serde(default)]
    pub training: OnlineParams,
}
