//! The fast weights of [`super::piece_weights`] with AVX2 and FMA: the same rules and polynomial `exp`s,
//! four nodes at a time with fused multiply-adds, and the transmittance in a spare lane.
//!
//! The portable code does two nodes at a time (SSE2, the x86-64 baseline). Fused operations and the order
//! of the final sums change the rounding, not the error bounds: the module's tests hold this kernel to the
//! portable one and to the reference quadrature with the same tolerances. Used only when the CPU reports
//! AVX2 and FMA at run time. (A version with all eight nodes in one AVX-512 vector was measured slower on
//! this project's Sapphire Rapids machine, perhaps because it makes one dependency chain where this
//! makes two.)

use super::{
    EXP_NEG_002, EXP_NEG_02, EXP_REDUCED, GAUSS6_DEPTH, GAUSS8_DEPTH, QUADRATURE_DEPTH, WEIGHTS10, WEIGHTS6, WEIGHTS8,
};
use std::arch::x86_64::*;

/// A rule laid out in vectors of four lanes: `φ = b0 phi0 + b1 phi1` and the three weight rows per lane.
/// Lanes past the rule's nodes have zero weights; the transmittance lane (if any) has `phi0 = phi1 = 1/2`,
/// so its `e^{-φ}` is `e^{-D}`.
pub(super) struct Lanes<const V: usize> {
    pub(super) phi0: [[f64; 4]; V],
    pub(super) phi1: [[f64; 4]; V],
    pub(super) w00: [[f64; 4]; V],
    pub(super) w01: [[f64; 4]; V],
    pub(super) w11: [[f64; 4]; V],
    /// The lane (counted over all vectors) holding `e^{-D}`, if the rule left one free.
    pub(super) transmittance_lane: Option<usize>,
}

impl<const V: usize> Lanes<V> {
    const fn new<const N: usize>(rule: &super::WeightRule<N>) -> Self {
        let mut l = Lanes {
            phi0: [[0.0; 4]; V],
            phi1: [[0.0; 4]; V],
            w00: [[0.0; 4]; V],
            w01: [[0.0; 4]; V],
            w11: [[0.0; 4]; V],
            transmittance_lane: if N < 4 * V { Some(N) } else { None },
        };
        let mut i = 0;
        while i < N {
            let (v, k) = (i / 4, i % 4);
            l.phi0[v][k] = rule.phi0[i];
            l.phi1[v][k] = rule.phi1[i];
            l.w00[v][k] = rule.w00[i];
            l.w01[v][k] = rule.w01[i];
            l.w11[v][k] = rule.w11[i];
            i += 1;
        }
        if N < 4 * V {
            l.phi0[N / 4][N % 4] = 0.5;
            l.phi1[N / 4][N % 4] = 0.5;
        }
        l
    }
}

pub(super) const LANES6: Lanes<2> = Lanes::new(&WEIGHTS6);
pub(super) const LANES8: Lanes<2> = Lanes::new(&WEIGHTS8);
pub(super) const LANES10: Lanes<3> = Lanes::new(&WEIGHTS10);

/// `(W0, W1, T)` as [`super::piece_weights`] defines them, for `depth = b0/2 + b1/2 ≤ 1`. Callers must
/// have checked that the CPU supports AVX2 and FMA (which is what makes the call `unsafe`).
#[target_feature(enable = "avx2,fma")]
pub(super) fn weights(b0: f64, b1: f64, depth: f64) -> (f64, f64, f64) {
    debug_assert!(depth <= QUADRATURE_DEPTH);
    if depth <= GAUSS6_DEPTH {
        rule(&LANES6, b0, b1, |x| exp_neg_poly(x, &EXP_NEG_002), || 0.0)
    } else if depth <= GAUSS8_DEPTH {
        // Eight nodes fill the vector: the transmittance takes the scalar polynomial, as in the portable code.
        rule(&LANES8, b0, b1, |x| exp_neg_poly(x, &EXP_NEG_02), || super::exp_neg_poly(depth, &EXP_NEG_02))
    } else {
        rule(&LANES10, b0, b1, |x| exp_neg_reduced(x), || 0.0)
    }
}

#[target_feature(enable = "avx2,fma")]
#[inline]
fn rule<const V: usize>(
    lanes: &Lanes<V>,
    b0: f64,
    b1: f64,
    exp_neg: impl Fn(__m256d) -> __m256d,
    scalar_transmittance: impl Fn() -> f64,
) -> (f64, f64, f64) {
    {
        let (vb0, vb1) = (_mm256_set1_pd(b0), _mm256_set1_pd(b1));
        let (mut s00, mut s01, mut s11) = (_mm256_setzero_pd(), _mm256_setzero_pd(), _mm256_setzero_pd());
        let mut exps = [[0.0; 4]; V];
        for v in 0..V {
            // SAFETY: unaligned loads and stores of whole `[f64; 4]` arrays.
            let load = |a: &[f64; 4]| unsafe { _mm256_loadu_pd(a.as_ptr()) };
            let phi = _mm256_fmadd_pd(vb0, load(&lanes.phi0[v]), _mm256_mul_pd(vb1, load(&lanes.phi1[v])));
            let e = exp_neg(phi);
            s00 = _mm256_fmadd_pd(load(&lanes.w00[v]), e, s00);
            s01 = _mm256_fmadd_pd(load(&lanes.w01[v]), e, s01);
            s11 = _mm256_fmadd_pd(load(&lanes.w11[v]), e, s11);
            if lanes.transmittance_lane.is_some() {
                unsafe { _mm256_storeu_pd(exps[v].as_mut_ptr(), e) };
            }
        }
        let (s00, s01, s11) = (sum(s00), sum(s01), sum(s11));
        let transmittance = match lanes.transmittance_lane {
            Some(l) => exps[l / 4][l % 4],
            None => scalar_transmittance(),
        };
        (b0 * s00 + b1 * s01, b0 * s01 + b1 * s11, transmittance)
    }
}

/// The sum of the four lanes.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn sum(v: __m256d) -> f64 {
    let pair = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd::<1>(v));
    _mm_cvtsd_f64(_mm_add_sd(pair, _mm_unpackhi_pd(pair, pair)))
}

/// [`super::exp_neg_poly`] in four lanes, Horner with fused multiply-adds.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn exp_neg_poly<const D: usize>(x: __m256d, q: &[f64; D]) -> __m256d {
    {
        let p = horner(x, q);
        _mm256_fmadd_pd(x, _mm256_fmsub_pd(x, p, _mm256_set1_pd(1.0)), _mm256_set1_pd(1.0))
    }
}

#[target_feature(enable = "avx2,fma")]
#[inline]
fn horner<const D: usize>(x: __m256d, q: &[f64; D]) -> __m256d {
    {
        let mut p = _mm256_set1_pd(q[0]);
        for &c in &q[1..] {
            p = _mm256_fmadd_pd(p, x, _mm256_set1_pd(c));
        }
        p
    }
}

/// [`super::exp_neg_reduced`] in four lanes: `-x = k ln 2 + r`, a polynomial for `e^r`, `2^k` added to
/// the exponent field.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn exp_neg_reduced(x: __m256d) -> __m256d {
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    const LN2_HI: f64 = 0.693_147_180_369_123_8;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    {
        let shift = _mm256_set1_pd(SHIFT);
        let shifted = _mm256_fnmadd_pd(x, _mm256_set1_pd(std::f64::consts::LOG2_E), shift);
        let k = _mm256_sub_pd(shifted, shift);
        // -x - k ln2_hi is exact (k ln2_hi is, and the two are within a factor 2); then the low part.
        let r = _mm256_fnmadd_pd(
            k,
            _mm256_set1_pd(LN2_LO),
            _mm256_fnmadd_pd(k, _mm256_set1_pd(LN2_HI), _mm256_sub_pd(_mm256_setzero_pd(), x)),
        );
        let one = _mm256_set1_pd(1.0);
        let p = _mm256_fmadd_pd(r, _mm256_fmadd_pd(r, horner(r, &EXP_REDUCED), one), one);
        let scale = _mm256_slli_epi64::<52>(_mm256_castpd_si256(shifted));
        _mm256_castsi256_pd(_mm256_add_epi64(_mm256_castpd_si256(p), scale))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `exp(-x)` in four lanes at `x`, by `exp`.
    #[target_feature(enable = "avx2,fma")]
    fn lanes(exp: impl Fn(__m256d) -> __m256d, x: [f64; 4]) -> [f64; 4] {
        let mut out = [0.0; 4];
        // SAFETY: unaligned load and store of `[f64; 4]` arrays.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), exp(_mm256_loadu_pd(x.as_ptr()))) };
        out
    }

    /// The vector `exp`s within 2 ulps of the library's over the ranges their rules use (the portable ones
    /// are held to the same in `fast_exp_is_within_two_ulps`).
    #[test]
    fn vector_exps_are_within_two_ulps() {
        if !(std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")) {
            println!("skipped: this CPU lacks AVX2/FMA, so the kernel never runs here");
            return;
        }
        let ulps = |got: f64, want: f64| (got - want).abs() / (f64::from_bits(want.to_bits() + 1) - want);
        let mut state: u64 = 0x2545_f491_4f6c_dd1d;
        let mut uniform = || {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 11) as f64 / (1u64 << 53) as f64
        };
        let checks: [(f64, fn(__m256d) -> __m256d); 3] = [
            (GAUSS6_DEPTH * 1.0001, |x| unsafe { exp_neg_poly(x, &EXP_NEG_002) }),
            (GAUSS8_DEPTH * 1.0001, |x| unsafe { exp_neg_poly(x, &EXP_NEG_02) }),
            (2.0, |x| unsafe { exp_neg_reduced(x) }),
        ];
        for (top, exp) in checks {
            let mut worst: f64 = 0.0;
            for i in 0..100_000 {
                let x = match i {
                    0 => [0.0, 5e-324, 1e-300, top],
                    _ => [top * uniform(), top * uniform(), top * 10f64.powf(-20.0 * uniform()), top * uniform()],
                };
                // SAFETY: AVX2 and FMA were detected above.
                let got = unsafe { lanes(exp, x) };
                for (g, x) in got.into_iter().zip(x) {
                    let err = ulps(g, (-x).exp());
                    worst = worst.max(err);
                    assert!(err <= 2.0, "exp(-{x}) on [0, {top}]: {g}: {err} ulps");
                }
            }
            println!("vector exp on [0, {top}]: {worst:.3} ulps");
        }
    }
}
