//! The weights of [`super::avx2::weights`] for eight pieces at once, one piece per AVX-512 lane.
//!
//! The AVX2 kernel spreads one piece's quadrature nodes over four lanes; this one takes the nodes one
//! after the other for eight pieces side by side, with the same rules, polynomials and fused operations,
//! and keeps each piece's four partial sums apart exactly as the AVX2 kernel's four lanes hold them,
//! adding them in the same order at the end. So every piece gets the AVX2 kernel's result bit for bit
//! (held by `eight_pieces_at_once_are_the_avx2_kernel_bit_for_bit`), which is what makes the eight-ray
//! renderer's image the one-ray renderer's.

use super::avx2::{Lanes, LANES10, LANES6, LANES8};
use super::{EXP_NEG_002, EXP_NEG_02, EXP_REDUCED, GAUSS6_DEPTH, GAUSS8_DEPTH};
use std::arch::x86_64::*;

/// `(W0, W1, T)` of [`super::piece_weights`] for the lanes of `mask`, whose depths `b0/2 + b1/2` must be
/// at most [`super::QUADRATURE_DEPTH`]; other lanes are 0.
///
/// # Safety
/// The CPU must have AVX-512 F and DQ.
#[target_feature(enable = "avx512f,avx512dq")]
pub(crate) unsafe fn weights(b0: __m512d, b1: __m512d, depth: __m512d, mask: __mmask8) -> [__m512d; 3] {
    let small = mask & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(depth, _mm512_set1_pd(GAUSS6_DEPTH));
    let medium = mask & !small & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(depth, _mm512_set1_pd(GAUSS8_DEPTH));
    let large = mask & !small & !medium;
    let mut out = [_mm512_setzero_pd(); 3];
    let mut take = |m: __mmask8, w: [__m512d; 3]| {
        for (o, w) in out.iter_mut().zip(w) {
            *o = _mm512_mask_blend_pd(m, *o, w);
        }
    };
    if small != 0 {
        take(small, rule(&LANES6, b0, b1, |x| exp_neg_poly(x, &EXP_NEG_002), depth));
    }
    if medium != 0 {
        take(medium, rule(&LANES8, b0, b1, |x| exp_neg_poly(x, &EXP_NEG_02), depth));
    }
    if large != 0 {
        take(large, rule(&LANES10, b0, b1, |x| exp_neg_reduced(x), depth));
    }
    out
}

/// One rule for all eight lanes: node by node, into four partial sums per weight as the AVX2 kernel's
/// lanes hold them. Without a free lane for `e^{-D}` (the 8-node rule) the transmittance is the portable
/// polynomial of the depth, as there.
#[target_feature(enable = "avx512f,avx512dq")]
#[inline]
fn rule<const V: usize>(
    lanes: &Lanes<V>,
    b0: __m512d,
    b1: __m512d,
    exp_neg: impl Fn(__m512d) -> __m512d,
    depth: __m512d,
) -> [__m512d; 3] {
    let zero = _mm512_setzero_pd();
    let (mut s00, mut s01, mut s11) = ([zero; 4], [zero; 4], [zero; 4]);
    let mut transmittance = None;
    // Node by node, unrolled by hand (a loop kept the sums in memory): every test below is on the
    // constant rule and folds away.
    macro_rules! node {
        ($i:expr) => {
            if $i < 4 * V {
                let (v, k) = ($i / 4, $i % 4);
                let (w00, w01, w11) = (lanes.w00[v][k], lanes.w01[v][k], lanes.w11[v][k]);
                let is_t = lanes.transmittance_lane == Some($i);
                // A lane past the rule's nodes adds exactly nothing (+0 to sums that are never -0).
                if is_t || w00 != 0.0 || w01 != 0.0 || w11 != 0.0 {
                    let phi = _mm512_fmadd_pd(
                        b0,
                        _mm512_set1_pd(lanes.phi0[v][k]),
                        _mm512_mul_pd(b1, _mm512_set1_pd(lanes.phi1[v][k])),
                    );
                    let e = exp_neg(phi);
                    if is_t {
                        transmittance = Some(e);
                    } else {
                        s00[k] = _mm512_fmadd_pd(_mm512_set1_pd(w00), e, s00[k]);
                        s01[k] = _mm512_fmadd_pd(_mm512_set1_pd(w01), e, s01[k]);
                        s11[k] = _mm512_fmadd_pd(_mm512_set1_pd(w11), e, s11[k]);
                    }
                }
            }
        };
    }
    node!(0);
    node!(1);
    node!(2);
    node!(3);
    node!(4);
    node!(5);
    node!(6);
    node!(7);
    node!(8);
    node!(9);
    node!(10);
    node!(11);
    // The AVX2 kernel's `sum`: (lane 0 + lane 2) + (lane 1 + lane 3).
    let sum = |s: [__m512d; 4]| _mm512_add_pd(_mm512_add_pd(s[0], s[2]), _mm512_add_pd(s[1], s[3]));
    let (s00, s01, s11) = (sum(s00), sum(s01), sum(s11));
    let transmittance = transmittance.unwrap_or_else(|| portable_exp_neg_poly(depth, &EXP_NEG_02));
    let w0 = _mm512_add_pd(_mm512_mul_pd(b0, s00), _mm512_mul_pd(b1, s01));
    let w1 = _mm512_add_pd(_mm512_mul_pd(b0, s01), _mm512_mul_pd(b1, s11));
    [w0, w1, transmittance]
}

/// [`super::exp_neg_poly`] (the portable one: separate products and sums).
#[target_feature(enable = "avx512f,avx512dq")]
#[inline]
fn portable_exp_neg_poly<const D: usize>(x: __m512d, q: &[f64; D]) -> __m512d {
    let mut p = _mm512_set1_pd(q[0]);
    for &c in &q[1..] {
        p = _mm512_add_pd(_mm512_mul_pd(p, x), _mm512_set1_pd(c));
    }
    let one = _mm512_set1_pd(1.0);
    _mm512_add_pd(one, _mm512_mul_pd(x, _mm512_add_pd(_mm512_set1_pd(-1.0), _mm512_mul_pd(x, p))))
}

/// The AVX2 kernel's `exp_neg_poly`, eight lanes.
#[target_feature(enable = "avx512f,avx512dq")]
#[inline]
fn exp_neg_poly<const D: usize>(x: __m512d, q: &[f64; D]) -> __m512d {
    let p = horner(x, q);
    let one = _mm512_set1_pd(1.0);
    _mm512_fmadd_pd(x, _mm512_fmsub_pd(x, p, one), one)
}

#[target_feature(enable = "avx512f,avx512dq")]
#[inline]
fn horner<const D: usize>(x: __m512d, q: &[f64; D]) -> __m512d {
    let mut p = _mm512_set1_pd(q[0]);
    for &c in &q[1..] {
        p = _mm512_fmadd_pd(p, x, _mm512_set1_pd(c));
    }
    p
}

/// The AVX2 kernel's `exp_neg_reduced`, eight lanes.
#[target_feature(enable = "avx512f,avx512dq")]
#[inline]
fn exp_neg_reduced(x: __m512d) -> __m512d {
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    const LN2_HI: f64 = 0.693_147_180_369_123_8;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let shift = _mm512_set1_pd(SHIFT);
    let shifted = _mm512_fnmadd_pd(x, _mm512_set1_pd(std::f64::consts::LOG2_E), shift);
    let k = _mm512_sub_pd(shifted, shift);
    let r = _mm512_fnmadd_pd(
        k,
        _mm512_set1_pd(LN2_LO),
        _mm512_fnmadd_pd(k, _mm512_set1_pd(LN2_HI), _mm512_sub_pd(_mm512_setzero_pd(), x)),
    );
    let one = _mm512_set1_pd(1.0);
    let p = _mm512_fmadd_pd(r, _mm512_fmadd_pd(r, horner(r, &EXP_REDUCED), one), one);
    let scale = _mm512_slli_epi64::<52>(_mm512_castpd_si512(shifted));
    _mm512_castsi512_pd(_mm512_add_epi64(_mm512_castpd_si512(p), scale))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eight_pieces_at_once_are_the_avx2_kernel_bit_for_bit() {
        if !(crate::walk::lanes::available()
            && std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma"))
        {
            println!("skipped: this CPU lacks AVX-512, so the kernel never runs here");
            return;
        }
        let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut uniform = || {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut checked = [0usize; 3];
        for round in 0..20_000 {
            // Depths over all three rules, their edges and tiny values; b0 and b1 apart or equal.
            let pair = |u: f64, v: f64, round: usize| -> (f64, f64) {
                // Just past the first two rules' edges, and up to the last one's, the domain's end.
                let top = [2e-2 * 1.0000001, 2e-1 * 1.0000001, 1.0][round % 3];
                let scale = if round.is_multiple_of(7) { 10f64.powf(-30.0 * u) } else { 1.0 };
                let b0 = 2.0 * top * u * scale;
                let b1 = if round.is_multiple_of(5) { b0 } else { (2.0 * top - b0).max(0.0) * v };
                (b0, b1)
            };
            let mut b0 = [0.0; 8];
            let mut b1 = [0.0; 8];
            for l in 0..8 {
                (b0[l], b1[l]) = pair(uniform(), uniform(), round + l);
            }
            // Rounding can take the sum an ulp past the domain's end, which both kernels assume it is not.
            let depth: [f64; 8] = std::array::from_fn(|l| (0.5 * b0[l] + 0.5 * b1[l]).min(1.0));
            let mut got = [[0.0; 8]; 3];
            // SAFETY: AVX-512 F and DQ were detected above.
            unsafe {
                let w = weights(
                    _mm512_loadu_pd(b0.as_ptr()),
                    _mm512_loadu_pd(b1.as_ptr()),
                    _mm512_loadu_pd(depth.as_ptr()),
                    0xff,
                );
                for (g, w) in got.iter_mut().zip(w) {
                    _mm512_storeu_pd(g.as_mut_ptr(), w);
                }
            }
            for l in 0..8 {
                // SAFETY: AVX2 and FMA were detected above.
                let want = unsafe { super::super::avx2::weights(b0[l], b1[l], depth[l]) };
                let got = (got[0][l], got[1][l], got[2][l]);
                assert_eq!(
                    [got.0, got.1, got.2].map(f64::to_bits),
                    [want.0, want.1, want.2].map(f64::to_bits),
                    "b0 {} b1 {} depth {}: {got:?} against {want:?}",
                    b0[l],
                    b1[l],
                    depth[l]
                );
                checked[if depth[l] <= GAUSS6_DEPTH {
                    0
                } else if depth[l] <= GAUSS8_DEPTH {
                    1
                } else {
                    2
                }] += 1;
            }
        }
        assert!(checked.iter().all(|&n| n > 10_000), "every rule checked: {checked:?}");
    }
}
