//! Softmax outputs with cross-entropy, trained by scaled conjugate gradient
//! (Møller 1993, "A scaled conjugate gradient algorithm for fast supervised
//! learning", Neural Networks 6:525–533): Matlab `patternnet`'s choice
//! (`softmax` output, `crossentropy` performance, `trainscg`), offered for
//! the classifier beside the reference's LM on one-hot targets.
//!
//! The network keeps its linear output layer; softmax is applied by the
//! loss, so a trained net's largest output is its most probable class.
//! LM needs a sum of squares and does not apply to cross-entropy, hence a
//! gradient method of its own; SCG needs no line search and, like LM, one
//! pass over the data per trial step.

use serde::{Deserialize, Serialize};

use super::net::Net;
use super::train::{per_block, Stop, Timing, TrainReport, TrainingSet, ValidationStop};
use crate::work::Cancel;

/// Scaled conjugate gradient settings; the defaults are Matlab's `trainscg`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScgParams {
    /// Largest number of epochs (1000).
    pub epochs: usize,
    /// Step for the second-derivative estimate, σ (5e-5).
    pub sigma: f64,
    /// Initial scale of the Hessian's regularization, λ (5e-7).
    pub lambda: f64,
    /// Training stops when the gradient norm falls below this (1e-6).
    pub min_grad: f64,
    /// Training stops after this many consecutive epochs without a better
    /// validation error, with the best-validation weights restored (6).
    pub max_fail: usize,
    /// Training stops when the training cross-entropy reaches this (0).
    pub goal: f64,
}

impl Default for ScgParams {
    fn default() -> Self {
        ScgParams {
            epochs: 1000,
            sigma: 5e-5,
            lambda: 5e-7,
            min_grad: 1e-6,
            max_fail: 6,
            goal: 0.0,
        }
    }
}

/// Softmax in place (shifted by the largest value, so it cannot overflow).
pub fn softmax(z: &mut [f64]) {
    let m = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut s = 0.0;
    for v in z.iter_mut() {
        *v = (*v - m).exp();
        s += *v;
    }
    for v in z.iter_mut() {
        *v /= s;
    }
}

/// Per block: cross-entropy sum, squared error of the probabilities, and
/// (when asked) the gradient sum.
type Part = (f64, f64, Option<Vec<f64>>);

/// Mean cross-entropy `−Σₖ tₖ ln pₖ` per sample over `rows`, the mean squared
/// error of the probabilities per output, and, with `grad`, the gradient of
/// the mean cross-entropy by the weights.
fn evaluate(
    net: &Net,
    d: &TrainingSet<'_>,
    rows: &[usize],
    threads: usize,
    grad: Option<&mut [f64]>,
) -> (f64, f64) {
    let (ni, no) = (net.inputs(), net.outputs());
    let (n, np) = (net.neurons(), net.w.len());
    let want = grad.is_some();
    let parts: Vec<Part> = per_block(rows, threads, |rows| {
        let mut act = vec![0.0; n];
        let mut delta = vec![0.0; n];
        let mut p = vec![0.0; no];
        let mut g1 = vec![0.0; np];
        let mut g = want.then(|| vec![0.0; np]);
        let (mut ce, mut se) = (0.0, 0.0);
        for &r in rows {
            net.forward(&d.x[r * ni..(r + 1) * ni], &mut act);
            p.copy_from_slice(&act[n - no..]);
            softmax(&mut p);
            let t = &d.t[r * no..(r + 1) * no];
            for k in 0..no {
                // ln p without underflow to −∞ for a hopeless sample.
                ce -= t[k] * p[k].max(1e-300).ln();
                se += (t[k] - p[k]) * (t[k] - p[k]);
            }
            if let Some(g) = g.as_mut() {
                // ∂(−Σ t ln softmax(z))/∂z = p − t (the targets sum to 1).
                for k in 0..no {
                    p[k] -= t[k];
                }
                net.gradient_of(&act, &p, &mut delta, &mut g1);
                for (a, b) in g.iter_mut().zip(&g1) {
                    *a += b;
                }
            }
        }
        (ce, se, g)
    });
    let q = rows.len().max(1) as f64;
    if let Some(out) = grad {
        out.fill(0.0);
        for (_, _, g) in &parts {
            for (a, b) in out.iter_mut().zip(g.as_deref().unwrap_or(&[])) {
                *a += b / q;
            }
        }
    }
    let ce: f64 = parts.iter().map(|p| p.0).sum();
    let se: f64 = parts.iter().map(|p| p.1).sum();
    (ce / q, se / (q * no as f64))
}

/// `out = w + a·p`.
fn axpy(out: &mut [f64], w: &[f64], a: f64, p: &[f64]) {
    for ((o, w), p) in out.iter_mut().zip(w).zip(p) {
        *o = w + a * p;
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Trains `net` in place: softmax outputs, mean cross-entropy, scaled
/// conjugate gradient (see [`ScgParams`]); the targets must be one-hot.
pub fn train_scg(
    net: &mut Net,
    d: &TrainingSet<'_>,
    p: &ScgParams,
    threads: usize,
    cancel: &Cancel,
) -> (TrainReport, Timing) {
    let start = std::time::Instant::now();
    let np = net.w.len();
    let threads = threads.max(1);
    let has_val = !d.val.is_empty();
    let mut g = vec![0.0; np];
    let (mut perf, _) = evaluate(net, d, d.train, threads, Some(&mut g));
    let mut r: Vec<f64> = g.iter().map(|v| -v).collect();
    let mut dir = r.clone();
    let mut g2 = vec![0.0; np];
    let mut trial = net.clone();
    let (mut lambda, mut lambdab) = (p.lambda, 0.0);
    let (mut success, mut delta) = (true, 0.0);
    let mut watch =
        has_val.then(|| ValidationStop::new(evaluate(net, d, d.val, threads, None).0, &net.w));
    let mut epoch = 0usize;
    let stop = loop {
        if cancel.is_cancelled() {
            break Stop::Cancelled;
        }
        if perf <= p.goal {
            break Stop::Goal;
        }
        if epoch >= p.epochs {
            break Stop::Epochs;
        }
        if dot(&g, &g).sqrt() < p.min_grad {
            break Stop::MinGradient;
        }
        let pp = dot(&dir, &dir);
        if success {
            // Curvature along the direction from a gradient difference.
            let sk = p.sigma / pp.sqrt();
            axpy(&mut trial.w, &net.w, sk, &dir);
            evaluate(&trial, d, d.train, threads, Some(&mut g2));
            delta = (0..np).map(|i| dir[i] * (g2[i] - g[i]) / sk).sum();
        }
        // Regularize; make the curvature positive if it is not.
        delta += (lambda - lambdab) * pp;
        if delta <= 0.0 {
            lambdab = 2.0 * (lambda - delta / pp);
            delta = -delta + lambda * pp;
            lambda = lambdab;
        }
        let mu = dot(&dir, &r);
        let alpha = mu / delta;
        axpy(&mut trial.w, &net.w, alpha, &dir);
        let (perf2, _) = evaluate(&trial, d, d.train, threads, None);
        // Comparison of the actual and the quadratic model's decrease (a
        // step into overflow counts as a plain failure).
        let cmp = if perf2.is_finite() {
            2.0 * delta * (perf - perf2) / (mu * mu)
        } else {
            -1.0
        };
        let ok = cmp >= 0.0;
        if ok {
            std::mem::swap(&mut net.w, &mut trial.w);
            perf = perf2;
            evaluate(net, d, d.train, threads, Some(&mut g));
            lambdab = 0.0;
            success = true;
            let rr_old = dot(&g, &r);
            let rr: f64 = dot(&g, &g);
            // r is −g; restart with steepest descent every np steps.
            if (epoch + 1).is_multiple_of(np) {
                for i in 0..np {
                    dir[i] = -g[i];
                }
            } else {
                let beta = (rr + rr_old) / mu;
                for i in 0..np {
                    dir[i] = -g[i] + beta * dir[i];
                }
            }
            for i in 0..np {
                r[i] = -g[i];
            }
            if cmp >= 0.75 {
                lambda *= 0.25;
            }
        } else {
            lambdab = lambda;
            success = false;
        }
        if cmp < 0.25 {
            lambda += delta * (1.0 - cmp) / pp;
        }
        epoch += 1;
        if !lambda.is_finite() || lambda > 1e100 {
            // No step along any direction lowers the error.
            break Stop::MuMax;
        }
        if let Some(w) = watch.as_mut() {
            if w.fails_after(evaluate(net, d, d.val, threads, None).0, &net.w) >= p.max_fail {
                break Stop::Validation;
            }
        }
    };
    if let Some(w) = &watch {
        net.w.copy_from_slice(&w.best_w);
    }
    let (tc, tm) = evaluate(net, d, d.train, threads, None);
    let val = has_val.then(|| evaluate(net, d, d.val, threads, None));
    let report = TrainReport {
        epochs: epoch,
        stop,
        train_mse: tm,
        val_mse: val.map(|v| v.1),
        train_ce: Some(tc),
        val_ce: val.map(|v| v.0),
    };
    let timing = Timing {
        seconds: start.elapsed().as_secs_f64(),
        ..Timing::default()
    };
    (report, timing)
}
