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
            window_s: 5.0,
            seed: 1,
            synchronous: false,
        }
    }
}
