//! Gait-phase identification PIs: accuracy, confusion, RMSE, their windowed
//! and cumulative course over time, and monotonicity, each of φ̂ against the
//! insoles' ground truth φ.
//!
//! Samples without a finite φ or φ̂ are skipped (a trial without an
//! estimate scores NaN). Classes: φ̂ by the threshold θ ([`classify`]); the
//! ground truth is already −1, 0 or +1.

use std::collections::VecDeque;

use crate::estimate::classify;
use crate::names::pi as pin;
use crate::pi::sample::TrialSample;
use crate::pi::{Indicator, Matrix, PiValue, Vector};

fn labels(l: &[&str]) -> Vec<String> {
    l.iter().map(|s| (*s).to_owned()).collect()
}

/// Class index 0, 1, 2 (φ = −1, 0, +1) of the truth and of the estimate.
fn classes(s: &TrialSample, theta: f64) -> Option<(usize, usize)> {
    (s.phi.is_finite() && s.phi_hat.is_finite()).then(|| {
        (
            (classify(s.phi, 0.5) + 1) as usize,
            (classify(s.phi_hat, theta) + 1) as usize,
        )
    })
}

/// Confusion counts, the shared state of accuracy and confusion.
#[derive(Debug, Clone, Default, PartialEq)]
struct Counts {
    /// `[truth][estimate]`.
    confusion: [[u64; 3]; 3],
}

impl Counts {
    fn push(&mut self, s: &TrialSample, theta: f64) {
        if let Some((t, e)) = classes(s, theta) {
            self.confusion[t][e] += 1;
        }
    }
    fn accuracy(&self) -> [f64; 4] {
        let pct = |hit: u64, all: u64| {
            if all == 0 {
                f64::NAN
            } else {
                100.0 * hit as f64 / all as f64
            }
        };
        let all: u64 = self.confusion.iter().flatten().sum();
        let hit: u64 = (0..3).map(|c| self.confusion[c][c]).sum();
        let mut out = [pct(hit, all), 0.0, 0.0, 0.0];
        for c in 0..3 {
            out[c + 1] = pct(self.confusion[c][c], self.confusion[c].iter().sum());
        }
        out
    }
}

/// `pi_phase_accuracy`: % of samples whose class from φ̂ (threshold θ)
/// equals the truth, overall and per true class (recall).
#[derive(Debug, Clone)]
pub struct PhaseAccuracy {
    /// θ (0.1).
    pub theta: f64,
    counts: Counts,
}

impl PhaseAccuracy {
    /// With threshold θ.
    pub fn new(theta: f64) -> Self {
        PhaseAccuracy {
            theta,
            counts: Counts::default(),
        }
    }
}

impl Indicator for PhaseAccuracy {
    type Sample = TrialSample;
    fn name(&self) -> &'static str {
        pin::PHASE_ACCURACY
    }
    fn push(&mut self, s: &TrialSample) {
        self.counts.push(s, self.theta);
    }
    fn finish(&self) -> PiValue {
        PiValue::Vector(Vector {
            label: labels(&pin::PHASE_ACCURACY_LABELS),
            value: self.counts.accuracy().to_vec(),
        })
    }
}

/// `pi_phase_confusion`: sample counts, rows the true class, columns the
/// class of φ̂.
#[derive(Debug, Clone)]
pub struct PhaseConfusion {
    /// θ (0.1).
    pub theta: f64,
    counts: Counts,
}

impl PhaseConfusion {
    /// With threshold θ.
    pub fn new(theta: f64) -> Self {
        PhaseConfusion {
            theta,
            counts: Counts::default(),
        }
    }
}

impl Indicator for PhaseConfusion {
    type Sample = TrialSample;
    fn name(&self) -> &'static str {
        pin::PHASE_CONFUSION
    }
    fn push(&mut self, s: &TrialSample) {
        self.counts.push(s, self.theta);
    }
    fn finish(&self) -> PiValue {
        PiValue::Matrix(Matrix {
            row_label: labels(&pin::PHASE_CLASSES),
            col_label: labels(&pin::PHASE_CLASSES),
            value: self
                .counts
                .confusion
                .iter()
                .map(|r| r.iter().map(|&c| c as f64).collect())
                .collect(),
        })
    }
}

/// `pi_phase_rmse`: √(mean (φ̂ − φ)²).
#[derive(Debug, Clone, Default)]
pub struct PhaseRmse {
    sse: f64,
    n: u64,
}

impl PhaseRmse {
    /// Nothing pushed yet.
    pub fn new() -> Self {
        PhaseRmse::default()
    }
}

fn rmse(sse: f64, n: u64) -> f64 {
    if n == 0 {
        f64::NAN
    } else {
        (sse / n as f64).sqrt()
    }
}

impl Indicator for PhaseRmse {
    type Sample = TrialSample;
    fn name(&self) -> &'static str {
        pin::PHASE_RMSE
    }
    fn push(&mut self, s: &TrialSample) {
        if s.phi.is_finite() && s.phi_hat.is_finite() {
            self.sse += (s.phi_hat - s.phi) * (s.phi_hat - s.phi);
            self.n += 1;
        }
    }
    fn finish(&self) -> PiValue {
        PiValue::Scalar(rmse(self.sse, self.n))
    }
}

/// `pi_phase_over_time`: every `step_s` of trial time, the accuracy (%) and
/// RMSE over the last `window_s` and over everything so far; one row each,
/// columns [`pin::PHASE_OVER_TIME_LABELS`]. What online training reports
/// as it runs, scored the same way afterwards.
#[derive(Debug, Clone)]
pub struct PhaseOverTime {
    theta: f64,
    window_s: f64,
    step_s: f64,
    /// (time, correct, squared error) of the samples in the window.
    recent: VecDeque<(f64, bool, f64)>,
    win: (u64, u64, f64),
    all: (u64, u64, f64),
    next_row: Option<f64>,
    rows: Vec<Vec<f64>>,
}

impl PhaseOverTime {
    /// Threshold θ, a window of `window_s` (5 s), a row every `step_s` (1 s).
    pub fn new(theta: f64, window_s: f64, step_s: f64) -> Self {
        PhaseOverTime {
            theta,
            window_s,
            step_s: step_s.max(1e-6),
            recent: VecDeque::new(),
            win: (0, 0, 0.0),
            all: (0, 0, 0.0),
            next_row: None,
            rows: Vec::new(),
        }
    }
}

impl Indicator for PhaseOverTime {
    type Sample = TrialSample;
    fn name(&self) -> &'static str {
        pin::PHASE_OVER_TIME
    }
    fn push(&mut self, s: &TrialSample) {
        let Some((t, e)) = classes(s, self.theta) else {
            return;
        };
        let ok = t == e;
        let se = (s.phi_hat - s.phi) * (s.phi_hat - s.phi);
        for acc in [&mut self.win, &mut self.all] {
            acc.0 += 1;
            acc.1 += u64::from(ok);
            acc.2 += se;
        }
        self.recent.push_back((s.time, ok, se));
        // The window is (t − window_s, t]; a microsecond of slack, so that
        // the same samples on grids rounded differently (device time, or
        // the standardized file's) fall on the same side of its edge.
        while let Some(&(t0, ok0, se0)) = self.recent.front() {
            if t0 > s.time - self.window_s + 1e-6 {
                break;
            }
            self.win.0 -= 1;
            self.win.1 -= u64::from(ok0);
            self.win.2 -= se0;
            self.recent.pop_front();
        }
        if self.win.0 == 0 {
            // Rounding left over from subtraction must not outlive the window.
            self.win.2 = 0.0;
        }
        let next = *self.next_row.get_or_insert(s.time + self.step_s);
        if s.time + 1e-9 >= next {
            let pct = |a: (u64, u64, f64)| 100.0 * a.1 as f64 / a.0.max(1) as f64;
            self.rows.push(vec![
                s.time,
                pct(self.win),
                rmse(self.win.2.max(0.0), self.win.0),
                pct(self.all),
                rmse(self.all.2, self.all.0),
            ]);
            self.next_row = Some(next + self.step_s);
        }
    }
    fn finish(&self) -> PiValue {
        PiValue::Matrix(Matrix {
            row_label: Vec::new(),
            col_label: labels(&pin::PHASE_OVER_TIME_LABELS),
            value: self.rows.clone(),
        })
    }
}

/// `pi_monotonicity`: around each double stance between opposite single
/// stances (a −1 → 0 → +1 or +1 → 0 → −1 transition of the truth), the RMSE
/// between φ̂ over a window of `cycle_fraction` (¼) of the mean stride,
/// centred on the double stance, and the same samples sorted in the
/// transition's direction; the mean over transitions. 0 for an estimate
/// that only rises (or falls) through the transition.
///
/// Streaming: the mean stride is that of the strides completed when the
/// transition's double stance ends (a stride: from one entry into left
/// single stance to the next); transitions before the first complete stride
/// are not scored, and a window is scored once its last sample is in.
#[derive(Debug, Clone)]
pub struct Monotonicity {
    cycle_fraction: f64,
    /// (time, φ̂) of the last few seconds.
    recent: VecDeque<(f64, f64)>,
    keep_s: f64,
    last_class: Option<i8>,
    /// The single stance before the current double stance, and when it began.
    before: Option<i8>,
    ds_start: f64,
    left_entries: Vec<f64>,
    /// Transitions waiting for their window: (centre, half width, rising).
    pending: VecDeque<(f64, f64, bool)>,
    sum: f64,
    n: u64,
}

impl Monotonicity {
    /// With the window a `cycle_fraction` (0.25) of the mean stride.
    pub fn new(cycle_fraction: f64) -> Self {
        Monotonicity {
            cycle_fraction,
            recent: VecDeque::new(),
            keep_s: 4.0,
            last_class: None,
            before: None,
            ds_start: f64::NAN,
            left_entries: Vec::new(),
            pending: VecDeque::new(),
            sum: 0.0,
            n: 0,
        }
    }

    fn mean_stride(&self) -> Option<f64> {
        let e = &self.left_entries;
        (e.len() >= 2).then(|| (e[e.len() - 1] - e[0]) / (e.len() - 1) as f64)
    }

    /// RMSE of the window's φ̂ against itself sorted.
    fn score(&self, centre: f64, half: f64, rising: bool) -> Option<f64> {
        let mut w: Vec<f64> = self
            .recent
            .iter()
            .filter(|(t, v)| (t - centre).abs() <= half + 1e-9 && v.is_finite())
            .map(|(_, v)| *v)
            .collect();
        if w.len() < 2 {
            return None;
        }
        let orig = w.clone();
        w.sort_by(f64::total_cmp);
        if !rising {
            w.reverse();
        }
        let se: f64 = orig.iter().zip(&w).map(|(a, b)| (a - b) * (a - b)).sum();
        Some((se / w.len() as f64).sqrt())
    }
}

impl Indicator for Monotonicity {
    type Sample = TrialSample;
    fn name(&self) -> &'static str {
        pin::MONOTONICITY
    }
    fn push(&mut self, s: &TrialSample) {
        if !s.phi.is_finite() {
            return;
        }
        self.recent.push_back((s.time, s.phi_hat));
        while self
            .recent
            .front()
            .is_some_and(|(t, _)| *t < s.time - self.keep_s)
        {
            self.recent.pop_front();
        }
        let c = classify(s.phi, 0.5);
        if let Some(prev) = self.last_class.filter(|&p| p != c) {
            if c == -1 {
                self.left_entries.push(s.time);
            }
            if prev != 0 && c == 0 {
                self.before = Some(prev);
                self.ds_start = s.time;
            } else if prev == 0 && c != 0 {
                if let (Some(b), Some(stride)) = (self.before, self.mean_stride()) {
                    if b == -c {
                        let half = 0.5 * self.cycle_fraction * stride;
                        // Keep enough history for the widest window.
                        self.keep_s = self.keep_s.max(4.0 * half);
                        let centre = 0.5 * (self.ds_start + s.time);
                        self.pending.push_back((centre, half, c > b));
                    }
                }
                self.before = None;
            } else {
                // Straight from one single stance to the other.
                self.before = None;
            }
        }
        self.last_class = Some(c);
        while let Some(&(centre, half, rising)) = self.pending.front() {
            if s.time < centre + half - 1e-9 {
                break;
            }
            if let Some(v) = self.score(centre, half, rising) {
                self.sum += v;
                self.n += 1;
            }
            self.pending.pop_front();
        }
    }
    fn finish(&self) -> PiValue {
        PiValue::Scalar(if self.n == 0 {
            f64::NAN
        } else {
            self.sum / self.n as f64
        })
    }
}
