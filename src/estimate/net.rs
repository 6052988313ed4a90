//! A small feed-forward network (tanh hidden layers, linear output), its
//! Jacobian by backpropagation and Nguyen–Widrow initialization. Its
//! training is [`crate::estimate::lm`] (Levenberg–Marquardt, as Matlab's
//! `trainlm`) and [`crate::estimate::scg`], on what they share in
//! [`crate::estimate::train`].
//!
//! Weights are one flat vector, layer by layer: the layer's weight matrix
//! row by row (outputs × inputs), then its biases.

#[cfg(target_arch = "x86_64")]
use super::lanes::Avx2;
pub use super::lanes::{exp, tansig, LANES};
use super::lanes::{tansig_all, Scalar, TanhLanes};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// One layer of fixed sizes: bias plus weights times inputs, summed in the
/// order [`Net::forward`] sums them, then tanh if `tanh`.
#[inline(always)]
fn dense<const NI: usize, const NO: usize>(w: &[f64], prev: &[f64; NI], tanh: bool) -> [f64; NO] {
    let (wm, b) = w.split_at(NO * NI);
    let mut z = [0.0; NO];
    for ((z, row), b) in z.iter_mut().zip(wm.chunks_exact(NI)).zip(b) {
        *z = row.iter().zip(prev).fold(*b, |s, (w, a)| s + w * a);
    }
    if tanh {
        tansig_all(&mut z);
    }
    z
}

/// [`dense`] for [`LANES`] inputs at once, lane by lane the same operations
/// in the same order (the same bits), so the compiler computes the lanes
/// in one vector; `tanh` is [`tansig`] over the lanes.
#[inline(always)]
fn dense_lanes<const NI: usize, const NO: usize>(
    w: &[f64],
    prev: &[[f64; LANES]; NI],
    tanh: Option<impl TanhLanes>,
) -> [[f64; LANES]; NO] {
    let (wm, b) = w.split_at(NO * NI);
    let mut z = [[0.0; LANES]; NO];
    for ((z, row), b) in z.iter_mut().zip(wm.chunks_exact(NI)).zip(b) {
        *z = [*b; LANES];
        for (w, a) in row.iter().zip(prev) {
            for (z, a) in z.iter_mut().zip(a) {
                *z += w * a;
            }
        }
    }
    // All of the layer's net inputs first, then tanh over them: each tanh is
    // a long chain of dependent steps, and independent chains overlap.
    if let Some(t) = tanh {
        for z in &mut z {
            *z = t.tanh(*z);
        }
    }
    z
}

/// A 6-8-6-3-K network with an affine map on each input and output folded
/// into its first and last layers, weights stored input-major so that each
/// layer's neurons are computed side by side: the per-sample prediction
/// path, built once per model (see [`crate::estimate::ScaledNet`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Folded<const K: usize> {
    w1: [[f64; 8]; 6],
    b1: [f64; 8],
    w2: [[f64; 6]; 8],
    b2: [f64; 6],
    w3: [[f64; 3]; 6],
    b3: [f64; 3],
    w4: [[f64; K]; 3],
    b4: [f64; K],
}

/// One layer's gradient (`no` rows of `ni` weights, then `no` biases) from
/// its inputs `prev` and deltas `d`. Inlined: called with constant sizes,
/// the loops are the compiler's to unroll.
#[inline(always)]
fn layer_grad(ni: usize, no: usize, prev: &[f64], d: &[f64], g: &mut [f64]) {
    let prev = &prev[..ni];
    for i in 0..no {
        let di = d[i];
        let row = &mut g[i * ni..(i + 1) * ni];
        for j in 0..ni {
            row[j] = di * prev[j];
        }
        g[no * ni + i] = di;
    }
}

/// The deltas `dprev` of a tanh layer's `ni` neurons (activations `prev`)
/// from the next layer's `no` deltas `d` through its weights `w`.
#[inline(always)]
fn back(ni: usize, no: usize, w: &[f64], d: &[f64], prev: &[f64], dprev: &mut [f64]) {
    for j in 0..ni {
        let mut s = 0.0;
        for i in 0..no {
            s += w[i * ni + j] * d[i];
        }
        dprev[j] = s * (1.0 - prev[j] * prev[j]);
    }
}

/// `W` (row-major, `NO` × `NI`, biases after) transposed, and the biases.
fn transposed<const NI: usize, const NO: usize>(w: &[f64]) -> ([[f64; NO]; NI], [f64; NO]) {
    let mut t = [[0.0; NO]; NI];
    for (o, row) in w[..NO * NI].chunks_exact(NI).enumerate() {
        for (j, v) in row.iter().enumerate() {
            t[j][o] = *v;
        }
    }
    (t, w[NO * NI..NO * (NI + 1)].try_into().expect("NO biases"))
}

/// `b + Σⱼ wⱼ xⱼ` for every neuron, summed in input order.
#[inline(always)]
fn dense_t<const NI: usize, const NO: usize>(
    w: &[[f64; NO]; NI],
    b: &[f64; NO],
    x: &[f64; NI],
) -> [f64; NO] {
    let mut z = *b;
    for (wj, xj) in w.iter().zip(x) {
        for (z, w) in z.iter_mut().zip(wj) {
            *z += w * xj;
        }
    }
    z
}

impl<const K: usize> Folded<K> {
    /// The network `net` (sizes 6-8-6-3-K, else `None`) seeing input `j` as
    /// `gain_in[j]·x + off_in[j]` and giving output `k` as
    /// `gain_out[k]·y + off_out[k]`.
    pub fn new(
        net: &Net,
        gain_in: &[f64; 6],
        off_in: &[f64; 6],
        gain_out: &[f64; K],
        off_out: &[f64; K],
    ) -> Option<Folded<K>> {
        if net.sizes[..] != [6, 8, 6, 3, K] {
            return None;
        }
        let (w1, w) = net.w.split_at(8 * 7);
        let (w2, w) = w.split_at(6 * 9);
        let (w3, w4) = w.split_at(3 * 7);
        let (mut w1, mut b1) = transposed::<6, 8>(w1);
        for (j, wj) in w1.iter_mut().enumerate() {
            for (o, w) in wj.iter_mut().enumerate() {
                b1[o] += *w * off_in[j];
                *w *= gain_in[j];
            }
        }
        let (w2, b2) = transposed::<8, 6>(w2);
        let (w3, b3) = transposed::<6, 3>(w3);
        let (mut w4, mut b4) = transposed::<3, K>(w4);
        for k in 0..K {
            for wj in w4.iter_mut() {
                wj[k] *= gain_out[k];
            }
            b4[k] = b4[k] * gain_out[k] + off_out[k];
        }
        Some(Folded {
            w1,
            b1,
            w2,
            b2,
            w3,
            b3,
            w4,
            b4,
        })
    }

    /// The outputs for one sample.
    #[inline]
    pub fn eval(&self, x: &[f64; 6]) -> [f64; K] {
        let mut h1 = dense_t(&self.w1, &self.b1, x);
        tansig_all(&mut h1);
        let mut h2 = dense_t(&self.w2, &self.b2, &h1);
        tansig_all(&mut h2);
        let mut h3 = dense_t(&self.w3, &self.b3, &h2);
        tansig_all(&mut h3);
        dense_t(&self.w4, &self.b4, &h3)
    }
}

/// Layer sizes and weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Net {
    /// Layer sizes, inputs first, outputs last (the reference: 6, 8, 6, 3, 1).
    pub sizes: Vec<usize>,
    /// Weights and biases, layer by layer (see the module docs).
    pub w: Vec<f64>,
}

impl From<Net> for crate::tick::Weights {
    fn from(n: Net) -> Self {
        crate::tick::Weights {
            sizes: n.sizes,
            w: n.w,
        }
    }
}

/// Activations kept on the stack up to this many neurons in all.
const STACK: usize = 64;

impl Net {
    /// The same network with an affine map folded into its first layer (input
    /// `j` seen as `gain_in[j]·x + off_in[j]`) and into its last (output `k`
    /// given as `gain_out[k]·y + off_out[k]`): a plain network on raw values,
    /// which a device can run without knowing any scaling (the weight
    /// updates of [`crate::transport::wire`]). `None` when the maps' lengths do
    /// not match the network's inputs and outputs.
    pub fn with_affine(
        &self,
        gain_in: &[f64],
        off_in: &[f64],
        gain_out: &[f64],
        off_out: &[f64],
    ) -> Option<Net> {
        let (ni, no) = (self.inputs(), self.outputs());
        if self.sizes.len() < 2
            || gain_in.len() != ni
            || off_in.len() != ni
            || gain_out.len() != no
            || off_out.len() != no
            || self.w.len() != Net::count(&self.sizes)
        {
            return None;
        }
        let mut w = self.w.clone();
        // First layer: rows of `ni` weights, then its biases.
        let h = self.sizes[1];
        for o in 0..h {
            for j in 0..ni {
                let wj = w[o * ni + j];
                w[h * ni + o] += wj * off_in[j];
                w[o * ni + j] = wj * gain_in[j];
            }
        }
        // Last layer (the same layer when there is no hidden one).
        let l = self.sizes.len() - 1;
        let nin = self.sizes[l - 1];
        let start = w.len() - no * (nin + 1);
        for k in 0..no {
            for j in 0..nin {
                w[start + k * nin + j] *= gain_out[k];
            }
            let b = start + no * nin + k;
            w[b] = w[b] * gain_out[k] + off_out[k];
        }
        Some(Net {
            sizes: self.sizes.clone(),
            w,
        })
    }

    /// Number of weights and biases for these layer sizes.
    pub fn count(sizes: &[usize]) -> usize {
        sizes.windows(2).map(|l| l[1] * (l[0] + 1)).sum()
    }

    /// Neurons in all layers, inputs included (the activation buffer length).
    pub fn neurons(&self) -> usize {
        self.sizes.iter().sum()
    }

    /// Inputs.
    pub fn inputs(&self) -> usize {
        self.sizes[0]
    }

    /// Outputs.
    pub fn outputs(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Forward pass: `act` (length [`Net::neurons`]) receives every layer's
    /// activations, inputs first; the outputs are its last entries.
    pub fn forward(&self, x: &[f64], act: &mut [f64]) {
        // The reference's shapes, with sizes known to the compiler: about a
        // third faster, the same bits (the same operations in the same order).
        match self.sizes[..] {
            [6, 8, 6, 3, 1] => return self.forward_reference::<1>(x, act),
            [6, 8, 6, 3, 3] => return self.forward_reference::<3>(x, act),
            _ => {}
        }
        let n0 = self.sizes[0];
        act[..n0].copy_from_slice(&x[..n0]);
        let (mut wo, mut ao) = (0usize, 0usize);
        let last = self.sizes.len() - 2;
        for (l, pair) in self.sizes.windows(2).enumerate() {
            let (ni, no) = (pair[0], pair[1]);
            let (prev, next) = act[ao..].split_at_mut(ni);
            let wl = &self.w[wo..wo + no * ni];
            let bl = &self.w[wo + no * ni..wo + no * (ni + 1)];
            let next = &mut next[..no];
            for ((z, row), b) in next.iter_mut().zip(wl.chunks_exact(ni)).zip(bl) {
                *z = row.iter().zip(prev.iter()).fold(*b, |s, (w, a)| s + w * a);
            }
            // All of the layer's net inputs first, then tanh over them at
            // once: independent, so they run side by side.
            if l != last {
                tansig_all(next);
            }
            wo += no * (ni + 1);
            ao += ni;
        }
    }

    /// [`Net::forward`] of the rows `rows` of `x` (row-major, [`Net::inputs`]
    /// per row) into `act` ([`Net::neurons`] per row, in `rows`' order),
    /// [`LANES`] rows at a time for the reference's shapes: the same bits
    /// as one row at a time.
    pub fn forward_rows(&self, x: &[f64], rows: &[usize], act: &mut [f64]) {
        let n = self.neurons();
        let k = match self.sizes[..] {
            [6, 8, 6, 3, 1] => 1,
            [6, 8, 6, 3, 3] => 3,
            _ => 0,
        };
        let whole = if k > 0 { rows.len() / LANES * LANES } else { 0 };
        let (done, tail) = act[..rows.len() * n].split_at_mut(whole * n);
        if k > 0 {
            let groups = rows[..whole]
                .chunks_exact(LANES)
                .zip(done.chunks_exact_mut(LANES * n));
            // With AVX2, tanh in its registers; elsewhere compiled again with
            // the CPU's vector instructions where it has them. Plain
            // multiplications and additions, never fused: the same bits
            // either way.
            #[cfg(target_arch = "x86_64")]
            if let Some(simd) = pulp::x86::V3::try_new() {
                simd.vectorize(
                    #[inline(always)]
                    || self.forward_groups(x, k, groups, Avx2(simd)),
                );
                return self.forward_tail(x, &rows[whole..], tail);
            }
            pulp::Arch::new().dispatch(
                #[inline(always)]
                || self.forward_groups(x, k, groups, Scalar),
            );
        }
        self.forward_tail(x, &rows[whole..], tail);
    }

    /// The rows after the last whole group of [`LANES`], one at a time.
    fn forward_tail(&self, x: &[f64], rows: &[usize], act: &mut [f64]) {
        let (ni, n) = (self.inputs(), self.neurons());
        for (&r, act) in rows.iter().zip(act.chunks_exact_mut(n)) {
            self.forward(&x[r * ni..(r + 1) * ni], act);
        }
    }

    /// [`Net::forward_lanes`] of each group of [`LANES`] rows.
    #[inline(always)]
    fn forward_groups<'a>(
        &self,
        x: &[f64],
        k: usize,
        groups: impl Iterator<Item = (&'a [usize], &'a mut [f64])>,
        tanh: impl TanhLanes,
    ) {
        for (four, act) in groups {
            if k == 1 {
                self.forward_lanes::<1>(x, four, act, tanh);
            } else {
                self.forward_lanes::<3>(x, four, act, tanh);
            }
        }
    }

    /// [`Net::forward_reference`] of [`LANES`] rows.
    #[inline(always)]
    fn forward_lanes<const K: usize>(
        &self,
        x: &[f64],
        rows: &[usize],
        act: &mut [f64],
        tanh: impl TanhLanes,
    ) {
        let mut x0 = [[0.0; LANES]; 6];
        for (l, &r) in rows.iter().enumerate() {
            for (j, v) in x[r * 6..r * 6 + 6].iter().enumerate() {
                x0[j][l] = *v;
            }
        }
        let (w1, w) = self.w.split_at(8 * 7);
        let (w2, w) = w.split_at(6 * 9);
        let (w3, w4) = w.split_at(3 * 7);
        let h1 = dense_lanes::<6, 8>(w1, &x0, Some(tanh));
        let h2 = dense_lanes::<8, 6>(w2, &h1, Some(tanh));
        let h3 = dense_lanes::<6, 3>(w3, &h2, Some(tanh));
        let o = dense_lanes::<3, K>(w4, &h3, None::<Scalar>);
        let n = 6 + 8 + 6 + 3 + K;
        for (l, act) in act.chunks_exact_mut(n).enumerate() {
            let mut at = 0;
            for layer in [&x0[..], &h1[..], &h2[..], &h3[..], &o[..]] {
                for v in layer {
                    act[at] = v[l];
                    at += 1;
                }
            }
        }
    }

    /// The outputs for one input, without allocating for nets of up to 64
    /// neurons.
    pub fn eval(&self, x: &[f64], out: &mut [f64]) {
        // The reference's shapes without keeping the hidden activations.
        match self.sizes[..] {
            [6, 8, 6, 3, 1] => return self.eval_reference::<1>(x, out),
            [6, 8, 6, 3, 3] => return self.eval_reference::<3>(x, out),
            _ => {}
        }
        let n = self.neurons();
        let k = self.outputs();
        if n <= STACK {
            let mut act = [0.0; STACK];
            self.forward(x, &mut act[..n]);
            out[..k].copy_from_slice(&act[n - k..n]);
        } else {
            let mut act = vec![0.0; n];
            self.forward(x, &mut act);
            out[..k].copy_from_slice(&act[n - k..]);
        }
    }

    /// The layers of 6-8-6-3-K, sizes known to the compiler.
    #[inline(always)]
    fn reference<const K: usize>(&self, x: &[f64; 6]) -> ([f64; 8], [f64; 6], [f64; 3], [f64; K]) {
        let (w1, w) = self.w.split_at(8 * 7);
        let (w2, w) = w.split_at(6 * 9);
        let (w3, w4) = w.split_at(3 * 7);
        let h1 = dense::<6, 8>(w1, x, true);
        let h2 = dense::<8, 6>(w2, &h1, true);
        let h3 = dense::<6, 3>(w3, &h2, true);
        let o = dense::<3, K>(w4, &h3, false);
        (h1, h2, h3, o)
    }

    /// [`Net::eval`] for 6-8-6-3-K.
    #[inline(never)]
    fn eval_reference<const K: usize>(&self, x: &[f64], out: &mut [f64]) {
        let x: &[f64; 6] = x[..6].try_into().expect("6 inputs");
        out[..K].copy_from_slice(&self.reference::<K>(x).3);
    }

    /// [`Net::forward`] for 6-8-6-3-K.
    fn forward_reference<const K: usize>(&self, x: &[f64], act: &mut [f64]) {
        let x: &[f64; 6] = x[..6].try_into().expect("6 inputs");
        let (h1, h2, h3, o) = self.reference::<K>(x);
        let (a0, a) = act.split_at_mut(6);
        let (a1, a) = a.split_at_mut(8);
        let (a2, a) = a.split_at_mut(6);
        let (a3, a4) = a.split_at_mut(3);
        a0.copy_from_slice(x);
        a1.copy_from_slice(&h1);
        a2.copy_from_slice(&h2);
        a3.copy_from_slice(&h3);
        a4[..K].copy_from_slice(&o);
    }

    /// Gradient of output `k` with respect to every weight, from the
    /// activations of a forward pass; `delta` is scratch of [`Net::neurons`].
    pub fn gradient(&self, act: &[f64], k: usize, delta: &mut [f64], grad: &mut [f64]) {
        let out = self.neurons() - self.outputs();
        delta[out..out + self.outputs()].fill(0.0);
        delta[out + k] = 1.0; // linear output layer
        self.backprop(act, delta, grad);
    }

    /// Gradient of `Σₖ doutₖ · outputₖ` with respect to every weight, where
    /// `dout` is the derivative of a loss by the (linear) outputs: what a
    /// loss other than squared error (cross-entropy) needs.
    pub fn gradient_of(&self, act: &[f64], dout: &[f64], delta: &mut [f64], grad: &mut [f64]) {
        let out = self.neurons() - self.outputs();
        delta[out..out + self.outputs()].copy_from_slice(&dout[..self.outputs()]);
        self.backprop(act, delta, grad);
    }

    /// Backpropagation from the output deltas already in `delta`.
    fn backprop(&self, act: &[f64], delta: &mut [f64], grad: &mut [f64]) {
        // The reference's shapes, sizes known to the compiler, as in
        // `forward`: the same operations in the same order.
        match self.sizes[..] {
            [6, 8, 6, 3, 1] => return self.backprop_reference::<1>(act, delta, grad),
            [6, 8, 6, 3, 3] => return self.backprop_reference::<3>(act, delta, grad),
            _ => {}
        }
        let layers = self.sizes.len() - 1;
        // Offsets of each layer's activations and weights.
        let mut a_off = [0usize; 16];
        let mut w_off = [0usize; 16];
        for l in 0..layers {
            a_off[l + 1] = a_off[l] + self.sizes[l];
            w_off[l + 1] = w_off[l] + self.sizes[l + 1] * (self.sizes[l] + 1);
        }
        for l in (0..layers).rev() {
            let (ni, no) = (self.sizes[l], self.sizes[l + 1]);
            let prev = &act[a_off[l]..a_off[l] + ni];
            let (dprev, dcur) = delta[a_off[l]..].split_at_mut(ni);
            let dcur = &dcur[..no];
            layer_grad(ni, no, prev, dcur, &mut grad[w_off[l]..w_off[l + 1]]);
            if l > 0 {
                back(ni, no, &self.w[w_off[l]..], dcur, prev, dprev);
            }
        }
    }

    /// [`Net::backprop`] for 6-8-6-3-K.
    fn backprop_reference<const K: usize>(&self, act: &[f64], delta: &mut [f64], grad: &mut [f64]) {
        // Activations, deltas and weights per layer: 6, 8, 6, 3, K neurons.
        let (a0, a) = act.split_at(6);
        let (a1, a) = a.split_at(8);
        let (a2, a) = a.split_at(6);
        let a3 = &a[..3];
        let (_, d) = delta.split_at_mut(6);
        let (d1, d) = d.split_at_mut(8);
        let (d2, d) = d.split_at_mut(6);
        let (d3, d4) = d.split_at_mut(3);
        let (g1, g) = grad.split_at_mut(8 * 7);
        let (g2, g) = g.split_at_mut(6 * 9);
        let (g3, g4) = g.split_at_mut(3 * 7);
        let (w2, w) = self.w[8 * 7..].split_at(6 * 9);
        let (w3, w4) = w.split_at(3 * 7);
        layer_grad(3, K, a3, &d4[..K], g4);
        back(3, K, w4, &d4[..K], a3, d3);
        layer_grad(6, 3, a2, d3, g3);
        back(6, 3, w3, d3, a2, d2);
        layer_grad(8, 6, a1, d2, g2);
        back(8, 6, w2, d2, a1, d1);
        layer_grad(6, 8, a0, d1, g1);
    }

    /// Nguyen–Widrow initialization as Matlab's `initnw`, for inputs in
    /// [−1, 1]: each tanh layer of S neurons on R inputs gets rows of norm
    /// 0.7·S^(1/R) in random directions and biases spread evenly over
    /// [−0.7·S^(1/R), 0.7·S^(1/R)] (sign of the first weight), both scaled to
    /// tanh's active input range [−2, 2]; the linear output layer, which has
    /// no active range, gets uniform weights and biases in [−1, 1] (`rands`).
    pub fn nguyen_widrow(sizes: &[usize], rng: &mut impl Rng) -> Net {
        let mut w = Vec::with_capacity(Net::count(sizes));
        let last = sizes.len() - 2;
        for (l, pair) in sizes.windows(2).enumerate() {
            let (r, s) = (pair[0], pair[1]);
            let mut rows: Vec<Vec<f64>> = (0..s)
                .map(|_| (0..r).map(|_| rng.random_range(-1.0..=1.0)).collect())
                .collect();
            if l == last {
                for row in &rows {
                    w.extend_from_slice(row);
                }
                w.extend((0..s).map(|_| rng.random_range(-1.0..=1.0)));
                continue;
            }
            let mag = 0.7 * (s as f64).powf(1.0 / r as f64);
            for row in &mut rows {
                let norm = row.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-12);
                for v in row.iter_mut() {
                    *v *= 2.0 * mag / norm;
                }
            }
            for row in &rows {
                w.extend_from_slice(row);
            }
            for (i, row) in rows.iter().enumerate() {
                let lin = if s == 1 {
                    1.0
                } else {
                    -1.0 + 2.0 * i as f64 / (s - 1) as f64
                };
                w.push(2.0 * mag * lin * row[0].signum());
            }
        }
        Net {
            sizes: sizes.to_vec(),
            w,
        }
    }
}
