//! Which samples fall within ± `w` of a phase transition of the ground
//! truth, decided as soon as no later transition can change the answer.

use std::collections::VecDeque;

use crate::estimate::classify;

/// Tolerance on window edges, s (sample times are sums of periods).
pub(crate) const EDGE: f64 = 1e-9;

/// Transitions of the truth and the samples still waiting to learn whether
/// one is near them. A transition between samples i−1 and i is at the
/// midpoint of their times.
#[derive(Debug, Clone)]
pub(crate) struct TransitionWindows<T> {
    /// Half width of a window, s.
    pub w: f64,
    last: Option<(f64, i8)>,
    transitions: VecDeque<f64>,
    pending: VecDeque<(f64, T)>,
}

impl<T> TransitionWindows<T> {
    /// Windows of ± `w` seconds.
    pub fn new(w: f64) -> Self {
        TransitionWindows {
            w,
            last: None,
            transitions: VecDeque::new(),
            pending: VecDeque::new(),
        }
    }

    /// The truth φ at time `t`; returns the transition time when the class
    /// changed.
    pub fn truth(&mut self, t: f64, phi: f64) -> Option<f64> {
        if !phi.is_finite() {
            return None;
        }
        let c = classify(phi, 0.5);
        let mut at = None;
        if let Some((t0, c0)) = self.last {
            if c0 != c {
                let m = 0.5 * (t0 + t);
                self.transitions.push_back(m);
                at = Some(m);
            }
        }
        self.last = Some((t, c));
        at
    }

    /// A sample at time `t`, to be decided later.
    pub fn push(&mut self, t: f64, item: T) {
        self.pending.push_back((t, item));
    }

    fn near(&self, t: f64) -> bool {
        self.transitions
            .iter()
            .any(|&c| (c - t).abs() <= self.w + EDGE)
    }

    /// Hands every sample no future transition can reach (its time plus
    /// `w` before `now`) to `f` with whether it is in a window.
    pub fn ready(&mut self, now: f64, mut f: impl FnMut(T, bool)) {
        while self
            .pending
            .front()
            .is_some_and(|(t, _)| t + self.w + EDGE < now)
        {
            if let Some((t, item)) = self.pending.pop_front() {
                let near = self.near(t);
                f(item, near);
            }
        }
        // Transitions too old for any waiting sample.
        let oldest = self.pending.front().map_or(now, |(t, _)| *t);
        while self
            .transitions
            .front()
            .is_some_and(|&c| c < oldest - self.w - EDGE)
        {
            self.transitions.pop_front();
        }
    }

    /// The waiting samples, against the transitions known so far (what the
    /// batch over the same prefix decides).
    pub fn waiting(&self, mut f: impl FnMut(&T, bool)) {
        for (t, item) in &self.pending {
            f(item, self.near(*t));
        }
    }
}
