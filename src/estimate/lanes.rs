//! The arithmetic under the networks: [`tansig`] and [`exp`] from plain
//! multiplications and additions, defined once over `Arith` so that the
//! same operations run on one f64 (`Scalar`) or on [`LANES`] of them in an
//! AVX2 register (`Avx2`, x86-64), lane by lane the same bits.

/// tanh, as (e^(2z) − 1) / (e^(2z) + 1) with [`exp`] below: within a few
/// units in the last place of `f64::tanh` in absolute terms (as Matlab's
/// `tansig`, 2 / (1 + e^(−2z)) − 1), and, being plain arithmetic without a
/// library call, several times faster over a layer and the same bits on
/// every machine.
#[inline(always)]
pub fn tansig(z: f64) -> f64 {
    tansig_in(Scalar, z)
}

/// e^x for |x| ≤ 700, by x = k·ln 2 + r, |r| ≤ ln 2 / 2, and the Taylor
/// polynomial of degree 12 in r (truncation below 2e-16 relative); 2^k from
/// its bits. Only multiplications and additions (no fused ones), so it
/// compiles to vector code over a layer and gives the same result
/// everywhere, unlike the platform's `exp`.
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    exp_in(Scalar, x)
}

/// 1.5·2^52: adding it rounds to an integer held in the low bits.
const SHIFT: f64 = 6_755_399_441_055_744.0;

/// The operations [`tansig`] and [`exp`] are made of, on one f64 or on
/// [`LANES`] of them in a vector register: one definition of both, so the
/// vector form is the scalar one lane by lane, bit for bit.
pub(super) trait Arith: Copy {
    type V: Copy;
    fn c(self, v: f64) -> Self::V;
    fn add(self, a: Self::V, b: Self::V) -> Self::V;
    fn sub(self, a: Self::V, b: Self::V) -> Self::V;
    fn mul(self, a: Self::V, b: Self::V) -> Self::V;
    fn div(self, a: Self::V, b: Self::V) -> Self::V;
    /// `z.clamp(−20, 20)`, a NaN kept.
    fn clamp20(self, z: Self::V) -> Self::V;
    /// `p · 2^k`, k the integer that adding [`SHIFT`] left in `m`'s low bits.
    fn times_two_to(self, p: Self::V, m: Self::V) -> Self::V;
}

/// One f64.
#[derive(Clone, Copy)]
pub(super) struct Scalar;

impl Arith for Scalar {
    type V = f64;
    #[inline(always)]
    fn c(self, v: f64) -> f64 {
        v
    }
    #[inline(always)]
    fn add(self, a: f64, b: f64) -> f64 {
        a + b
    }
    #[inline(always)]
    fn sub(self, a: f64, b: f64) -> f64 {
        a - b
    }
    #[inline(always)]
    fn mul(self, a: f64, b: f64) -> f64 {
        a * b
    }
    #[inline(always)]
    fn div(self, a: f64, b: f64) -> f64 {
        a / b
    }
    #[inline(always)]
    fn clamp20(self, z: f64) -> f64 {
        z.clamp(-20.0, 20.0)
    }
    #[inline(always)]
    fn times_two_to(self, p: f64, m: f64) -> f64 {
        let k = m.to_bits().wrapping_sub(SHIFT.to_bits());
        p * f64::from_bits(k.wrapping_add(1023) << 52)
    }
}

/// [`LANES`] f64 in one AVX2 register: the compiler does not vectorize
/// the scalar form's integer steps by itself.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(super) struct Avx2(pub(super) pulp::x86::V3);

#[cfg(target_arch = "x86_64")]
impl Arith for Avx2 {
    type V = pulp::f64x4;
    #[inline(always)]
    fn c(self, v: f64) -> Self::V {
        self.0.splat_f64x4(v)
    }
    #[inline(always)]
    fn add(self, a: Self::V, b: Self::V) -> Self::V {
        self.0.add_f64x4(a, b)
    }
    #[inline(always)]
    fn sub(self, a: Self::V, b: Self::V) -> Self::V {
        self.0.sub_f64x4(a, b)
    }
    #[inline(always)]
    fn mul(self, a: Self::V, b: Self::V) -> Self::V {
        self.0.mul_f64x4(a, b)
    }
    #[inline(always)]
    fn div(self, a: Self::V, b: Self::V) -> Self::V {
        self.0.div_f64x4(a, b)
    }
    #[inline(always)]
    fn clamp20(self, z: Self::V) -> Self::V {
        // The constant first: where either is NaN, the second is returned.
        let s = self.0;
        s.min_f64x4(s.splat_f64x4(20.0), s.max_f64x4(s.splat_f64x4(-20.0), z))
    }
    #[inline(always)]
    fn times_two_to(self, p: Self::V, m: Self::V) -> Self::V {
        let s = self.0;
        let k = s.wrapping_sub_u64x4(pulp::cast(m), s.splat_u64x4(SHIFT.to_bits()));
        let two_k = s.shl_const_u64x4::<52>(s.wrapping_add_u64x4(k, s.splat_u64x4(1023)));
        s.mul_f64x4(p, pulp::cast(two_k))
    }
}

/// [`tansig`] in `A`'s arithmetic.
#[inline(always)]
fn tansig_in<A: Arith>(a: A, z: A::V) -> A::V {
    // tanh(±19.1) rounds to ±1; the clamp keeps e^(2z) finite.
    let t = exp_in(a, a.mul(a.c(2.0), a.clamp20(z)));
    a.div(a.sub(t, a.c(1.0)), a.add(t, a.c(1.0)))
}

/// [`exp`] in `A`'s arithmetic.
#[inline(always)]
fn exp_in<A: Arith>(a: A, x: A::V) -> A::V {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    // ln 2 in two parts: k·LN2_HI is exact for |k| < 2^11.
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    const C: [f64; 13] = [
        1.0,
        1.0,
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5040.0,
        1.0 / 40320.0,
        1.0 / 362_880.0,
        1.0 / 3_628_800.0,
        1.0 / 39_916_800.0,
        1.0 / 479_001_600.0,
    ];
    let m = a.add(a.mul(x, a.c(LOG2E)), a.c(SHIFT));
    let k = a.sub(m, a.c(SHIFT));
    let r = a.sub(a.sub(x, a.mul(k, a.c(LN2_HI))), a.mul(k, a.c(LN2_LO)));
    // Estrin's scheme: the same polynomial in a shallow tree instead of
    // Horner's chain of twelve dependent steps (a layer's tanh are latency
    // bound). Each term is (C[i] + C[i+1]·r) + r²·(C[i+2] + C[i+3]·r).
    let r2 = a.mul(r, r);
    let r4 = a.mul(r2, r2);
    let r8 = a.mul(r4, r4);
    let c = a.add(estrin(a, &C[8..12], r, r2), a.mul(r4, a.c(C[12])));
    let (t0, t4) = (estrin(a, &C[0..4], r, r2), estrin(a, &C[4..8], r, r2));
    let p = a.add(a.add(t0, a.mul(r4, t4)), a.mul(r8, c));
    a.times_two_to(p, m)
}

/// (c₀ + c₁·r) + r²·(c₂ + c₃·r). A function, not a closure, so that it
/// inlines with the caller's vector instructions.
#[inline(always)]
fn estrin<A: Arith>(a: A, c: &[f64], r: A::V, r2: A::V) -> A::V {
    let lo = a.add(a.c(c[0]), a.mul(a.c(c[1]), r));
    let hi = a.add(a.c(c[2]), a.mul(a.c(c[3]), r));
    a.add(lo, a.mul(r2, hi))
}

/// [`tansig`] over [`LANES`] values at once.
pub(super) trait TanhLanes: Copy {
    fn tanh(self, z: [f64; LANES]) -> [f64; LANES];
}

impl TanhLanes for Scalar {
    #[inline(always)]
    fn tanh(self, mut z: [f64; LANES]) -> [f64; LANES] {
        tansig_all(&mut z);
        z
    }
}

#[cfg(target_arch = "x86_64")]
impl TanhLanes for Avx2 {
    #[inline(always)]
    fn tanh(self, z: [f64; LANES]) -> [f64; LANES] {
        pulp::cast(tansig_in(self, pulp::cast(z)))
    }
}

/// Inputs per call of the batched forward pass ([`super::net::Net::forward_rows`]):
/// one AVX2 vector of f64.
pub const LANES: usize = 4;

/// [`tansig`] over a layer's net inputs, in place.
#[inline(always)]
pub(super) fn tansig_all(z: &mut [f64]) {
    for v in z {
        *v = tansig(*v);
    }
}
