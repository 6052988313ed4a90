//! Levenberg–Marquardt training of a [`Net`] as Matlab's `trainlm` does
//! it. The step solves the damped normal equations (JᵀJ + μI) Δ = Jᵀe with
//! faer (the lower triangle of JᵀJ by a triangular matrix product over the
//! transposed Jacobian, then a Cholesky factorization, which reads only
//! that triangle).

use faer::linalg::matmul::triangular::BlockStructure;
use faer::linalg::solvers::Solve;
use faer::{Accum, Mat, Par, Side};
use serde::{Deserialize, Serialize};

use crate::estimate::net::Net;
use crate::estimate::train::{
    sse, sse_keep, threads_or_cores, Stop, Timing, TrainReport, TrainingSet, ValidationStop,
};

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

/// Columns of Jᵀ per block of the normal equations.
const NE_COLS: usize = 2048;

/// JᵀJ and Jᵀe from Jᵀ (`np` × m, column-major) and e: one product per
/// block of [`NE_COLS`] columns, each on one thread, the blocks shared out
/// over `threads` and summed in block order. A product split by a parallel
/// matmul sums in an order that depends on the thread count, so a model
/// would depend on the machine's cores; fixed blocks keep the bits.
fn normal_equations(
    jt: &[f64],
    e: &[f64],
    np: usize,
    threads: usize,
    parts: &mut [(Mat<f64>, Mat<f64>)],
    jtj: &mut Mat<f64>,
    g: &mut Mat<f64>,
) {
    let m = e.len();
    let product = |b: usize, part: &mut (Mat<f64>, Mat<f64>)| {
        let cols = b * NE_COLS..((b + 1) * NE_COLS).min(m);
        let jb = faer::MatRef::from_column_major_slice(
            &jt[cols.start * np..cols.end * np],
            np,
            cols.len(),
        );
        let eb = faer::MatRef::from_column_major_slice(&e[cols.clone()], cols.len(), 1);
        // Only the lower triangle: JᵀJ is symmetric, and the Cholesky
        // factorization below reads no other (half the products).
        faer::linalg::matmul::triangular::matmul(
            &mut part.0,
            BlockStructure::TriangularLower,
            Accum::Replace,
            jb,
            BlockStructure::Rectangular,
            jb.transpose(),
            BlockStructure::Rectangular,
            1.0,
            Par::Seq,
        );
        faer::linalg::matmul::matmul(&mut part.1, Accum::Replace, jb, eb, 1.0, Par::Seq);
    };
    let nb = parts.len();
    if threads <= 1 || nb <= 1 {
        for (b, part) in parts.iter_mut().enumerate() {
            product(b, part);
        }
    } else {
        let per = nb.div_ceil(threads);
        let product = &product;
        std::thread::scope(|s| {
            for (k, group) in parts.chunks_mut(per).enumerate() {
                s.spawn(move || {
                    for (i, part) in group.iter_mut().enumerate() {
                        product(k * per + i, part);
                    }
                });
            }
        });
    }
    jtj.fill(0.0);
    g.fill(0.0);
    for (a, b) in parts.iter() {
        *jtj += a;
        *g += b;
    }
}

/// Jᵀ (one column per row and output) and the errors of the training rows
/// under the current weights, whose activations are `acts`: rows shared out
/// over `threads` threads (each column is computed alone: the same bits
/// either way).
fn jacobian(
    net: &Net,
    d: &TrainingSet<'_>,
    threads: usize,
    acts: &[f64],
    jt: &mut [f64],
    e: &mut [f64],
) {
    let (no, n, np) = (net.outputs(), net.neurons(), net.w.len());
    let per = d.train.len().div_ceil(threads);
    let columns =
        move |rows: &[usize], jt_part: &mut [f64], e_part: &mut [f64], act_part: &[f64]| {
            let mut delta = vec![0.0; n];
            for (c, &r) in rows.iter().enumerate() {
                let act = &act_part[c * n..(c + 1) * n];
                for k in 0..no {
                    let col = c * no + k;
                    net.gradient(act, k, &mut delta, &mut jt_part[col * np..(col + 1) * np]);
                    e_part[col] = d.t[r * no + k] - act[n - no + k];
                }
            }
        };
    if threads <= 1 {
        // On the caller's thread: no spawn per epoch, and its CPU time is
        // the caller's.
        return columns(d.train, jt, e, acts);
    }
    std::thread::scope(|s| {
        for (((rows, jt_part), e_part), act_part) in d
            .train
            .chunks(per)
            .zip(jt.chunks_mut(per * no * np))
            .zip(e.chunks_mut(per * no))
            .zip(acts.chunks(per * n))
        {
            s.spawn(move || columns(rows, jt_part, e_part, act_part));
        }
    });
}

/// Trains `net` in place with Levenberg–Marquardt (see [`LmParams`]); the
/// error is the mean squared error over all outputs of the training rows.
/// The Jacobian and error sums run on `threads` threads (`0`: every core).
pub fn train_lm(
    net: &mut Net,
    d: &TrainingSet<'_>,
    p: &LmParams,
    threads: usize,
) -> (TrainReport, Timing) {
    let start = std::time::Instant::now();
    let no = net.outputs();
    let n = net.neurons();
    let np = net.w.len();
    let m = d.train.len() * no;
    // Jᵀ: one column per (row, output), so each gradient is contiguous;
    // a plain buffer, so the columns can be filled on several threads.
    let mut jt = vec![0.0; np * m];
    let mut e = vec![0.0; m];
    let threads = threads_or_cores(threads).clamp(1, d.train.len().max(1));
    let mut jtj = Mat::<f64>::zeros(np, np);
    let mut g = Mat::<f64>::zeros(np, 1);
    let mut parts: Vec<(Mat<f64>, Mat<f64>)> = (0..m.div_ceil(NE_COLS))
        .map(|_| (Mat::zeros(np, np), Mat::zeros(np, 1)))
        .collect();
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
        if perf <= p.goal {
            break Stop::Goal;
        }
        if epoch >= p.epochs {
            break Stop::Epochs;
        }
        jacobian(net, d, threads, &acts, &mut jt, &mut e);
        let t0 = std::time::Instant::now();
        normal_equations(&jt, &e, np, threads, &mut parts, &mut jtj, &mut g);
        secs += t0.elapsed().as_secs_f64();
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
