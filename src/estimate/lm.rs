//! Levenberg–Marquardt training of a [`Net`] as Matlab's `trainlm` does
//! it. The step solves the damped normal equations (JᵀJ + μI) Δ = Jᵀe with
//! faer: the lower triangle of JᵀJ by triangular matrix products over
//! blocks of the transposed Jacobian (f32 products, f64 sums of the
//! blocks; the estimators guide says why and what it changes), then a
//! Cholesky factorization in f64, which reads only that triangle.

use faer::linalg::matmul::triangular::BlockStructure;
use faer::linalg::solvers::Solve;
use faer::{Accum, Mat, Par, Side};
use serde::{Deserialize, Serialize};

use crate::estimate::net::Net;
use crate::estimate::train::{
    sse, sse_keep, threads_or_cores, Stop, Timing, TrainReport, TrainingSet, ValidationStop,
};
use crate::work::Cancel;

/// Levenberg–Marquardt settings; the defaults are Matlab's `trainlm`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LmParams {
    /// Largest number of epochs (1000).
    pub epochs: usize,
    /// Initial damping μ (1e-3).
    pub mu: f64,
    /// Factor on μ after a step that lowered the error (0.1).
    pub mu_dec: f64,
    /// Factor on μ after a step that did not (10).
    pub mu_inc: f64,
    /// Training stops when μ exceeds this (1e10).
    pub mu_max: f64,
    /// Training stops when the gradient norm falls below this (1e-7).
    pub min_grad: f64,
    /// Training stops after this many consecutive epochs without a better
    /// validation error, with the best-validation weights restored (6).
    pub max_fail: usize,
    /// Training stops when the training error reaches this (0).
    pub goal: f64,
}

impl Default for LmParams {
    fn default() -> Self {
        LmParams {
            epochs: 1000,
            mu: 1e-3,
            mu_dec: 0.1,
            mu_inc: 10.0,
            mu_max: 1e10,
            min_grad: 1e-7,
            max_fail: 6,
            goal: 0.0,
        }
    }
}

/// Training rows per block of the normal equations: small enough that a
/// block's Jacobian stays in a core's cache between being computed and
/// being multiplied, few enough that f32 sums over a block stay accurate.
const NE_ROWS: usize = 256;

/// One block's share of the normal equations: the lower triangle of its
/// JᵀJ (f32 products) and its Jᵀe (f64).
struct Part {
    jtj: Mat<f32>,
    g: Vec<f64>,
    /// Seconds in the block's product.
    secs: f64,
}

/// Every block's [`Part`], and one block's Jᵀ per thread (`np` × (rows ×
/// outputs), column-major) to compute it in.
struct Blocks {
    parts: Vec<Part>,
    scratch: Vec<Vec<f32>>,
}

/// JᵀJ (lower triangle) and Jᵀe of the training rows under the current
/// weights, whose activations are `acts`, block by block of [`NE_ROWS`]
/// rows: each block's Jacobian columns are computed (in f64) and stored in
/// f32, then multiplied at once, while they are in cache. A block's
/// products run in f32, twice as many per instruction, and its sum is
/// added to the total in f64. The blocks are shared out over `threads` and
/// summed in block order, so the bits do not depend on the thread count.
/// Jᵀe is summed in f64 throughout: it is the step's right side and the
/// gradient the stopping rule reads. Returns the seconds in the products.
fn normal_equations(
    net: &Net,
    d: &TrainingSet<'_>,
    acts: &[f64],
    threads: usize,
    blocks: &mut Blocks,
    jtj: &mut Mat<f64>,
    g: &mut Mat<f64>,
) -> f64 {
    let (no, n, np) = (net.outputs(), net.neurons(), net.w.len());
    let block = |b: usize, part: &mut Part, jt: &mut [f32]| {
        let first = b * NE_ROWS;
        let rows = &d.train[first..(first + NE_ROWS).min(d.train.len())];
        let m = rows.len() * no;
        let mut delta = vec![0.0; n];
        let mut grad = vec![0.0; np];
        part.g.fill(0.0);
        for (c, &r) in rows.iter().enumerate() {
            let act = &acts[(first + c) * n..(first + c + 1) * n];
            for k in 0..no {
                let col = c * no + k;
                net.gradient(act, k, &mut delta, &mut grad);
                let e = d.t[r * no + k] - act[n - no + k];
                for ((dst, gi), &v) in jt[col * np..(col + 1) * np]
                    .iter_mut()
                    .zip(part.g.iter_mut())
                    .zip(&grad)
                {
                    *dst = v as f32;
                    *gi += v * e;
                }
            }
        }
        let t0 = std::time::Instant::now();
        let jb = faer::MatRef::from_column_major_slice(&jt[..m * np], np, m);
        // Only the lower triangle: JᵀJ is symmetric, and the Cholesky
        // factorization reads no other (half the products).
        faer::linalg::matmul::triangular::matmul(
            &mut part.jtj,
            BlockStructure::TriangularLower,
            Accum::Replace,
            jb,
            BlockStructure::Rectangular,
            jb.transpose(),
            BlockStructure::Rectangular,
            1.0f32,
            Par::Seq,
        );
        part.secs = t0.elapsed().as_secs_f64();
    };
    let Blocks { parts, scratch } = blocks;
    let nb = parts.len();
    if threads <= 1 || nb <= 1 {
        // On the caller's thread: no spawn per epoch, and its CPU time is
        // the caller's.
        for (b, part) in parts.iter_mut().enumerate() {
            block(b, part, &mut scratch[0]);
        }
    } else {
        let per = nb.div_ceil(threads);
        let block = &block;
        std::thread::scope(|s| {
            for (k, (group, jt)) in parts.chunks_mut(per).zip(scratch.iter_mut()).enumerate() {
                s.spawn(move || {
                    for (i, part) in group.iter_mut().enumerate() {
                        block(k * per + i, part, jt);
                    }
                });
            }
        });
    }
    jtj.fill(0.0);
    g.fill(0.0);
    let mut secs = 0.0;
    for p in parts.iter() {
        for j in 0..np {
            // Column j's lower part, as contiguous slices: the adds vectorize.
            let from = &p.jtj.col_as_slice(j)[j..];
            for (t, &v) in jtj.col_as_slice_mut(j)[j..].iter_mut().zip(from) {
                *t += f64::from(v);
            }
            g[(j, 0)] += p.g[j];
        }
        secs += p.secs;
    }
    secs
}

/// Trains `net` in place with Levenberg–Marquardt (see [`LmParams`]); the
/// error is the mean squared error over all outputs of the training rows.
/// The Jacobian and error sums run on `threads` threads (`0`: every core).
/// `cancel` is checked before each epoch.
pub fn train_lm(
    net: &mut Net,
    d: &TrainingSet<'_>,
    p: &LmParams,
    threads: usize,
    cancel: &Cancel,
) -> (TrainReport, Timing) {
    let start = std::time::Instant::now();
    let no = net.outputs();
    let n = net.neurons();
    let np = net.w.len();
    let m = d.train.len() * no;
    let threads = threads_or_cores(threads).clamp(1, d.train.len().max(1));
    let mut jtj = Mat::<f64>::zeros(np, np);
    let mut g = Mat::<f64>::zeros(np, 1);
    let mut blocks = Blocks {
        parts: (0..d.train.len().div_ceil(NE_ROWS))
            .map(|_| Part {
                jtj: Mat::zeros(np, np),
                g: vec![0.0; np],
                secs: 0.0,
            })
            .collect(),
        scratch: vec![vec![0.0f32; np * NE_ROWS * no]; threads],
    };
    let q = m.max(1) as f64;
    let qv = (d.val.len() * no).max(1) as f64;
    let mut mu = p.mu;
    // Activations of the training rows under the current weights, and
    // under the trial weights: an accepted trial's are the next Jacobian's.
    let mut acts = vec![0.0; d.train.len() * n];
    let mut acts_trial = acts.clone();
    let mut perf = sse_keep(net, d, d.train, threads, &mut acts) / q;
    let has_val = !d.val.is_empty();
    let mut watch = has_val.then(|| ValidationStop::new(sse(net, d, d.val, threads) / qv, &net.w));
    let mut trial = net.clone();
    let (mut flops, mut secs) = (0.0, 0.0);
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
        secs += normal_equations(net, d, &acts, threads, &mut blocks, &mut jtj, &mut g);
        // The lower triangle's products, diagonal included.
        flops += (np * (np + 1)) as f64 * m as f64;
        let gnorm = 2.0 * (0..np).map(|i| g[(i, 0)] * g[(i, 0)]).sum::<f64>().sqrt() / q;
        if gnorm < p.min_grad {
            break Stop::MinGradient;
        }
        let mut stepped = false;
        while mu <= p.mu_max {
            let mut a = jtj.clone();
            for i in 0..np {
                a[(i, i)] += mu;
            }
            let ok = a.llt(Side::Lower).ok().map(|llt| llt.solve(&g));
            if let Some(dx) = ok {
                for i in 0..np {
                    trial.w[i] = net.w[i] + dx[(i, 0)];
                }
                let perf2 = sse_keep(&trial, d, d.train, threads, &mut acts_trial) / q;
                if perf2.is_finite() && perf2 < perf {
                    std::mem::swap(&mut net.w, &mut trial.w);
                    std::mem::swap(&mut acts, &mut acts_trial);
                    perf = perf2;
                    mu = (mu * p.mu_dec).max(1e-20);
                    stepped = true;
                    break;
                }
            }
            mu *= p.mu_inc;
        }
        epoch += 1;
        if !stepped {
            break Stop::MuMax;
        }
        if let Some(w) = watch.as_mut() {
            if w.fails_after(sse(net, d, d.val, threads) / qv, &net.w) >= p.max_fail {
                break Stop::Validation;
            }
        }
    };
    if let Some(w) = &watch {
        // Matlab returns the weights of the best validation error.
        net.w.copy_from_slice(&w.best_w);
    }
    let report = TrainReport {
        epochs: epoch,
        stop,
        train_mse: sse(net, d, d.train, threads) / q,
        val_mse: has_val.then(|| sse(net, d, d.val, threads) / qv),
        train_ce: None,
        val_ce: None,
    };
    let timing = Timing {
        jtj_flops: flops,
        jtj_seconds: secs,
        seconds: start.elapsed().as_secs_f64(),
    };
    (report, timing)
}
