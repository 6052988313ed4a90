//! What the trainers of a [`Net`] share ([`crate::estimate::lm`],
//! [`crate::estimate::scg`]): the training set, why a run stopped and what
//! it did, sums over samples in fixed blocks (the same bits on any number
//! of threads), and early stopping on validation as Matlab's.

use serde::{Deserialize, Serialize};

use crate::estimate::net::Net;

/// Why training stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stop {
    /// The epoch limit.
    Epochs,
    /// The training error reached the goal.
    Goal,
    /// The gradient fell below the minimum.
    MinGradient,
    /// μ exceeded its maximum: no step lowered the error.
    MuMax,
    /// The validation error rose `max_fail` times in a row.
    Validation,
    /// The caller cancelled ([`crate::work::Cancel`]): no model comes of it.
    Cancelled,
}

/// What a training run did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Epochs run.
    pub epochs: usize,
    /// Why it stopped.
    pub stop: Stop,
    /// Mean squared error on the training samples (scaled targets), final weights.
    pub train_mse: f64,
    /// The same on the validation samples (none without validation samples).
    pub val_mse: Option<f64>,
    /// Mean cross-entropy per training sample, for a softmax classifier
    /// (its `train_mse` is that of the class probabilities).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train_ce: Option<f64>,
    /// The same on the validation samples.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub val_ce: Option<f64>,
}

/// Where a training run's time went (not part of the report, which is
/// deterministic for a seed).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timing {
    /// Floating-point operations spent forming JᵀJ.
    pub jtj_flops: f64,
    /// Seconds spent in JᵀJ's products, summed over the threads that ran
    /// them.
    pub jtj_seconds: f64,
    /// Seconds spent in the whole run.
    pub seconds: f64,
}

/// A training set: inputs and targets, already scaled, row by row, and
/// which rows train and which validate.
pub struct TrainingSet<'a> {
    /// Inputs, `n × inputs`, row-major.
    pub x: &'a [f64],
    /// Targets, `n × outputs`, row-major.
    pub t: &'a [f64],
    /// Rows used for the steps.
    pub train: &'a [usize],
    /// Rows watched for early stopping (may be empty).
    pub val: &'a [usize],
}

/// Rows per block of a sum over samples: sums are formed per block and the
/// block sums added in order, so the bits do not depend on the thread count.
const BLOCK: usize = 512;

/// `f` over the blocks of `rows` on up to `threads` threads, the results in
/// block order.
pub(crate) fn per_block<T: Send>(
    rows: &[usize],
    threads: usize,
    f: impl Fn(&[usize]) -> T + Sync,
) -> Vec<T> {
    per_block_into(rows, threads, &mut [], 0, |r, _| f(r))
}

/// [`per_block`], each block also given its share of `out` (`stride`
/// values per row; none when `stride` is 0).
pub(crate) fn per_block_into<T: Send>(
    rows: &[usize],
    threads: usize,
    out: &mut [f64],
    stride: usize,
    f: impl Fn(&[usize], &mut [f64]) -> T + Sync,
) -> Vec<T> {
    let mut blocks: Vec<(&[usize], &mut [f64])> = Vec::new();
    let mut rest = out;
    for b in rows.chunks(BLOCK) {
        let (mine, tail) = std::mem::take(&mut rest).split_at_mut(b.len() * stride);
        blocks.push((b, mine));
        rest = tail;
    }
    if threads <= 1 || blocks.len() <= 1 {
        return blocks.into_iter().map(|(b, o)| f(b, o)).collect();
    }
    let per = blocks.len().div_ceil(threads);
    let f = &f;
    std::thread::scope(|s| {
        let handles: Vec<_> = blocks
            .chunks_mut(per)
            .map(|bs| s.spawn(move || bs.iter_mut().map(|(b, o)| f(b, o)).collect::<Vec<T>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a training worker panicked"))
            .collect()
    })
}

/// Training threads: `0` is every core.
pub(crate) fn threads_or_cores(threads: usize) -> usize {
    match threads {
        0 => crate::work::cores(),
        n => n,
    }
}

/// Sum of squared errors over `rows`.
pub(crate) fn sse(net: &Net, d: &TrainingSet<'_>, rows: &[usize], threads: usize) -> f64 {
    sse_keep(net, d, rows, threads, &mut [])
}

/// [`sse`], keeping every row's activations in `acts` ([`Net::neurons`]
/// per row) unless it is empty: the next Jacobian needs them.
pub(crate) fn sse_keep(
    net: &Net,
    d: &TrainingSet<'_>,
    rows: &[usize],
    threads: usize,
    acts: &mut [f64],
) -> f64 {
    let no = net.outputs();
    let n = net.neurons();
    let stride = if acts.is_empty() { 0 } else { n };
    per_block_into(rows, threads, acts, stride, |rows, out| {
        let mut scratch = vec![0.0; if stride == 0 { rows.len() * n } else { 0 }];
        let act = if stride == 0 { &mut scratch[..] } else { out };
        net.forward_rows(d.x, rows, act);
        let mut s = 0.0;
        for (&r, act) in rows.iter().zip(act.chunks_exact(n)) {
            for k in 0..no {
                let e = d.t[r * no + k] - act[n - no + k];
                s += e * e;
            }
        }
        s
    })
    .iter()
    .sum()
}

/// Early stopping on validation, as Matlab's: the best validation error so
/// far, its weights, and the epochs since without a better one (an equal
/// error neither resets nor counts).
pub(crate) struct ValidationStop {
    best: f64,
    /// The weights of the best validation error.
    pub best_w: Vec<f64>,
    fails: usize,
}

impl ValidationStop {
    /// Starting from the error `v` of weights `w`.
    pub fn new(v: f64, w: &[f64]) -> Self {
        ValidationStop {
            best: v,
            best_w: w.to_vec(),
            fails: 0,
        }
    }

    /// Records the validation error `v` of weights `w`; the failures in a row.
    pub fn fails_after(&mut self, v: f64, w: &[f64]) -> usize {
        if v < self.best {
            self.best = v;
            self.best_w.copy_from_slice(w);
            self.fails = 0;
        } else if v > self.best {
            self.fails += 1;
        }
        self.fails
    }
}
