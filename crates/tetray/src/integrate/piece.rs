//! Exact emission–absorption integral over one piece of a ray.
//!
//! # The model
//!
//! On a straight piece of a ray of length `L`, parametrised by `t ∈ [0, L]`,
//! both the extinction coefficient `τ(t) ≥ 0` (per unit length) and the emitted
//! colour `c(t) ≥ 0` (three channels) vary linearly, as they do inside a linearly
//! interpolated tetrahedron. With emission density `c(t) τ(t)` (so an opaque
//! region shows colour `c`), the light leaving the piece towards `t = 0` and the
//! transmittance are
//!
//! ```text
//! C = ∫_0^L c(t) τ(t) exp(-∫_0^t τ) dt,        T = exp(-(τ0 + τ1) L / 2).
//! ```
//!
//! With `u = t/L`, `b0 = τ0 L`, `b1 = τ1 L`, the optical depth from the start is
//! `φ(u) = β u + α u²` with `β = b0`, `α = (b1 - b0)/2`, and the total optical
//! depth is `D = φ(1) = (b0 + b1)/2 = β + α`. Because `c` is linear in `u`,
//!
//! ```text
//! C = c0 W0 + c1 W1,   W0 = ∫_0^1 (1-u) φ'(u) e^{-φ(u)} du = 1 - F,
//!                      W1 = ∫_0^1    u  φ'(u) e^{-φ(u)} du = F - T,
//! F(β, α) = ∫_0^1 exp(-β u - α u²) du
//! ```
//!
//! (integration by parts; this is `C = c0 - c1 T + (c1 - c0) F`). Both weights
//! are integrals of non-negative functions, so for non-negative colours `C` has
//! no cancellation once `W0` and `W1` are known to good *relative* accuracy.
//! Computing them is the whole job of this module.
//!
//! # Closed forms
//!
//! Williams & Max (1992, "A volume density optical model") and Moreland & Angel
//! (2004, "A fast high accuracy volume renderer for unstructured data") give `F`
//! through the scaled complementary error function and Dawson's integral:
//!
//! ```text
//! α > 0:  y0 = β/(2√α), y1 = y0 + √α,   F = √(π/α)/2 · (erfcx(y0) - erfcx(y1) e^{-D})
//! α < 0:  g = √(-α), c = β/(2g),        F = (daw(c) - e^{-D} daw(c - g)) / g
//! α = 0:                                F = -expm1(-β)/β
//! ```
//!
//! Used naively they fail in two ways. When `D` is small, the two terms in the
//! bracket nearly cancel (relative error ≈ ε/√|α| when `β ≲ √|α|`), and
//! `1 - F`, `F - T` cancel again. When `|α| ≪ β²` the arguments of erfcx/daw
//! become huge (even infinite) although `F` is just `-expm1(-β)/β`.
//!
//! # Regimes
//!
//! Let `s = max(D, β/2)`; on the physical domain `β ≤ 2D`, so `s = D` there, and
//! `s` bounds `β`, `|α|` and `max φ` by `2s`. Pieces are always physical
//! (`b0, b1 ≥ 0`), and there `φ` is increasing, so `0 ≤ φ ≤ D` on [0, 1].
//!
//! * `s ≤ 1`: Gauss–Legendre applied directly to `W0` and `W1` (and to `F`).
//!   The integrands are a linear function times `e^{-φ}`, so the error falls
//!   fast with the number of nodes; summing positive terms keeps full relative
//!   accuracy all the way down to `D = 0` (where `C = 0`, `T = 1` exactly),
//!   which the closed forms cannot do. [`emission_absorption`] takes the
//!   fewest nodes that keep the relative truncation error of `W0`, `W1` below
//!   2·10⁻¹⁷: 6 for `D ≤ 0.02`, 8 for `D ≤ 0.2`, and 10 up to `D = 1`, where
//!   it is 2.2·10⁻¹⁶ (worst over the shapes of physical pieces, against
//!   40-digit quadrature). As it runs once per piece, its `e^{-φ}` at the
//!   nodes is not the library `exp` but a polynomial, within 1 ulp on the
//!   range `[0, D]` the rule can meet: fitted on [0, 0.02] and [0, 0.2] for
//!   the 6- and 8-point rules; for the 10-point rule, `-φ = k ln 2 + r` with a
//!   polynomial in `|r| ≤ ln 2 / 2`, scaled by `2^k` in the exponent bits.
//!   Having no branches, it runs over two nodes at a time in SIMD, or four with fused multiply-adds
//!   where the CPU has AVX2 and FMA (`avx2`, chosen at run time; the same tests hold both).
//!   [`gaussian_transmittance_integral`] and [`emission_absorption_reference`]
//!   keep the simple scheme, with the library `exp`: 5 nodes for `s ≤ 10⁻³`
//!   (exact through degree 9, relative error `O(s⁴)` ≈ 4·10⁻¹⁹ at the switch)
//!   and 10 nodes above.
//! * `s > 1`: the closed forms. Here `e^{-D} < e^{-1}` and `φ ≥ D u²` give
//!   `1 - F ≥ 0.25`, so neither the bracket nor `1 - F` cancels by more than a
//!   factor of a few, and `F - T` loses at most a factor ≈ 3 (at `D = 1`,
//!   `τ1 = 0`). The remaining error is that of erfcx/daw (≲ 4·10⁻¹⁵ relative in
//!   the `errorfunctions` port of the Faddeeva package). If `|α| ≤ 10⁻¹⁸ β²` the
//!   α = 0 formula is used instead: the neglected term `α ∫u² e^{-βu}` is then
//!   below 6·10⁻¹⁸ relative (as `β > 1/2` here), and the erfcx/daw arguments,
//!   which grow like `β/√|α|`, stay below 5·10⁸.
//!
//! Nothing overflows: products `τ L` are clamped to `f64::MAX`, sums are formed
//! as `0.5 a + 0.5 b`, and every special-function argument is bounded as above;
//! for huge `D`, `T` underflows to 0, `F → 0` and `C → c0`.
//!
//! The transmittance `T = e^{-D}`: for `D ≤ 1` the fast path evaluates it with
//! the same polynomial `exp` as its nodes (within 1 ulp of the library's, so
//! within 2 ulps of the reference); above, and in the reference everywhere, a
//! Taylor polynomial for `D ≤ 2·10⁻³` and the library `exp` beyond.

use errorfunctions::RealErrorFunctions;

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx512;

/// Light emitted and transmittance of one piece with linear extinction and colour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PieceLight {
    /// Light emitted by the piece towards its start, per channel.
    pub color: [f64; 3],
    /// Fraction of the light entering at the far end that leaves at the start.
    pub transmittance: f64,
}

/// Up to this size (`max(D, β/2)`) [`gaussian_transmittance_integral`] and the reference weights use the
/// 5-point Gauss–Legendre rule.
const SMALL_DEPTH: f64 = 1e-3;
/// Up to this size the 10-point rule is used; beyond it, the closed forms.
const QUADRATURE_DEPTH: f64 = 1.0;
/// Up to these depths the fast weights use the 6- and 8-point rules (then the 10-point rule up to
/// [`QUADRATURE_DEPTH`]); the relative truncation error at each is below 2·10⁻¹⁷.
const GAUSS6_DEPTH: f64 = 0.02;
const GAUSS8_DEPTH: f64 = 0.2;
/// `|α| ≤ ALPHA_NEGLIGIBLE β²` counts as α = 0 in the closed-form regime.
const ALPHA_NEGLIGIBLE: f64 = 1e-18;

/// √π / 2.
const HALF_SQRT_PI: f64 = 0.886_226_925_452_757_9;

/// Gauss–Legendre nodes and weights mapped to [0, 1] (weights sum to 1), correctly rounded from 50-digit
/// values (Newton's method on the Legendre recurrence); `gauss_rules_are_exact` checks them.
pub(crate) struct Rule<const N: usize> {
    pub(crate) nodes: [f64; N],
    pub(crate) weights: [f64; N],
}

const GAUSS5: Rule<5> = Rule {
    nodes: [0.046910077030668004, 0.23076534494715845, 0.5, 0.7692346550528415, 0.953089922969332],
    weights: [0.11846344252809454, 0.23931433524968324, 0.28444444444444444, 0.23931433524968324, 0.11846344252809454],
};

const GAUSS6: Rule<6> = Rule {
    nodes: [
        0.03376524289842399,
        0.16939530676686773,
        0.38069040695840156,
        0.6193095930415985,
        0.8306046932331322,
        0.966234757101576,
    ],
    weights: [
        0.08566224618958518,
        0.1803807865240693,
        0.23395696728634552,
        0.23395696728634552,
        0.1803807865240693,
        0.08566224618958518,
    ],
};

const GAUSS8: Rule<8> = Rule {
    nodes: [
        0.019855071751231884,
        0.10166676129318664,
        0.2372337950418355,
        0.4082826787521751,
        0.591717321247825,
        0.7627662049581645,
        0.8983332387068134,
        0.9801449282487681,
    ],
    weights: [
        0.05061426814518813,
        0.11119051722668724,
        0.15685332293894363,
        0.181341891689181,
        0.181341891689181,
        0.15685332293894363,
        0.11119051722668724,
        0.05061426814518813,
    ],
};

pub(crate) const GAUSS10: Rule<10> = Rule {
    nodes: [
        0.01304673574141414,
        0.06746831665550775,
        0.1602952158504878,
        0.2833023029353764,
        0.4255628305091844,
        0.5744371694908156,
        0.7166976970646236,
        0.8397047841495122,
        0.9325316833444922,
        0.9869532642585859,
    ],
    weights: [
        0.03333567215434407,
        0.0747256745752903,
        0.10954318125799102,
        0.13463335965499817,
        0.14776211235737644,
        0.14776211235737644,
        0.13463335965499817,
        0.10954318125799102,
        0.0747256745752903,
        0.03333567215434407,
    ],
};

/// A Gauss–Legendre rule prepared for the weights: at node `u` (with `v = 1 - u`), `φ(u) = b0 phi0 + b1 phi1`
/// and the rule's terms for `W0`, `W1` are `(b0 w00 + b1 w01) e^{-φ}` and `(b0 w01 + b1 w11) e^{-φ}`.
struct WeightRule<const N: usize> {
    phi0: [f64; N],
    phi1: [f64; N],
    w00: [f64; N],
    w01: [f64; N],
    w11: [f64; N],
}

impl<const N: usize> WeightRule<N> {
    const fn new(rule: &Rule<N>) -> Self {
        let mut r = WeightRule { phi0: [0.0; N], phi1: [0.0; N], w00: [0.0; N], w01: [0.0; N], w11: [0.0; N] };
        let mut i = 0;
        while i < N {
            let (u, w) = (rule.nodes[i], rule.weights[i]);
            let v = 1.0 - u;
            // φ(u) = b0 (u - u²/2) + b1 u²/2, φ'(u) = b0 v + b1 u: all terms non-negative.
            r.phi0[i] = u * (0.5 + 0.5 * v);
            r.phi1[i] = 0.5 * u * u;
            r.w00[i] = w * v * v;
            r.w01[i] = w * u * v;
            r.w11[i] = w * u * u;
            i += 1;
        }
        r
    }
}

const WEIGHTS6: WeightRule<6> = WeightRule::new(&GAUSS6);
const WEIGHTS8: WeightRule<8> = WeightRule::new(&GAUSS8);
const WEIGHTS10: WeightRule<10> = WeightRule::new(&GAUSS10);

/// `q` of `e^{-x} ≈ 1 - x + x² q(x)` on `[0, 0.02]` (relative error 5·10⁻¹⁹), highest degree first:
/// the Chebyshev interpolant of `(e^{-x} - 1 + x)/x²` (mpmath `chebyfit`, 50 digits, on the interval
/// widened by 10⁻⁴ for rounding). `fast_exp_is_within_two_ulps` checks all three polynomials.
const EXP_NEG_002: [f64; 5] =
    [0.0013790074522379092, -0.008333160614743346, 0.041666665433555364, -0.1666666666635844, 0.4999999999999988];
/// The same on `[0, 0.2]` (relative error 1.8·10⁻¹⁸).
const EXP_NEG_02: [f64; 8] = [
    -2.54448763604675e-06,
    2.4733895857459428e-05,
    -0.00019840132063857942,
    0.0013888878262889126,
    -0.008333333279359971,
    0.0416666666653191,
    -0.16666666666665383,
    0.5,
];
/// `q` of `e^r ≈ 1 + r + r² q(r)` on `|r| ≤ ln 2 / 2` (relative error 1.6·10⁻¹⁷), from `(e^r - 1 - r)/r²`.
const EXP_REDUCED: [f64; 10] = [
    2.510038549551032e-08,
    2.7620088445409746e-07,
    2.7557268459997064e-06,
    2.4801521295954376e-05,
    0.00019841269863053618,
    0.0013888888917213717,
    0.008333333333330062,
    0.04166666666662413,
    0.16666666666666669,
    0.5000000000000001,
];

/// Exact emission-absorption integral over a piece of length `length` where extinction goes linearly from
/// `tau0` to `tau1` and colour from `c0` to `c1`.
///
/// The colour is the light leaving the piece at its start (`tau0`, `c0`) from
/// emission inside the piece; composite front to back with
/// `C_total += T_total * C`, `T_total *= T`.
///
/// Negative (or NaN) `length`, `tau0`, `tau1` are treated as 0. Infinite
/// values are tolerated (`τ L` is clamped to `f64::MAX`, and `∞ · 0` counts as
/// 0). Colours are used as given; for finite colours the result is finite and,
/// for non-negative colours, `0 ≤ C ≤ max(c0, c1) (1 - T)` up to rounding.
#[inline]
pub fn emission_absorption(length: f64, tau0: f64, tau1: f64, c0: [f64; 3], c1: [f64; 3]) -> PieceLight {
    piece_light(length, tau0, tau1, c0, c1, piece_weights)
}

/// [`emission_absorption`] the simple way, kept as its reference: the 5- and 10-point Gauss–Legendre rules
/// with the library `exp` where [`emission_absorption`] uses its ladder of rules and polynomial `exp`
/// (the closed forms for `D > 1` are the same code in both; the transmittances agree within 2 ulps).
///
/// It is as accurate, and several times slower for `10⁻³ < D ≤ 1`.
pub fn emission_absorption_reference(length: f64, tau0: f64, tau1: f64, c0: [f64; 3], c1: [f64; 3]) -> PieceLight {
    piece_light(length, tau0, tau1, c0, c1, piece_weights_reference)
}

#[inline(always)]
fn piece_light(
    length: f64,
    tau0: f64,
    tau1: f64,
    c0: [f64; 3],
    c1: [f64; 3],
    weights: fn(f64, f64) -> (f64, f64, f64),
) -> PieceLight {
    let length = non_negative(length);
    let b0 = optical_thickness(length, non_negative(tau0));
    let b1 = optical_thickness(length, non_negative(tau1));
    let (w0, w1, transmittance) = weights(b0, b1);
    let mut color = [0.0; 3];
    for ((out, &a), &b) in color.iter_mut().zip(&c0).zip(&c1) {
        // Both weights are non-negative: no cancellation for non-negative colours.
        *out = a * w0 + b * w1;
    }
    PieceLight { color, transmittance }
}

/// F(beta, alpha) above (public for tests).
///
/// `F(β, α) = ∫_0^1 exp(-β u - α u²) du`, accurate to a few ulps relative on
/// the domain `β ≥ 0`, `β + α ≥ 0` (the exponent is non-positive on [0, 1];
/// physical pieces have `α ≥ -β/2`). Outside it the arguments are projected
/// onto it: `β < 0` is treated as 0 and `α < -β` as `-β`, so the result is
/// always in [0, 1]. Infinite arguments are clamped to `f64::MAX`; a NaN `β`
/// counts as 0 and a NaN `α` as 0.
pub fn gaussian_transmittance_integral(beta: f64, alpha: f64) -> f64 {
    let beta = non_negative(beta).min(f64::MAX);
    let alpha = if alpha.is_nan() { 0.0 } else { alpha };
    let alpha = alpha.max(-beta).min(f64::MAX);
    let depth = beta + alpha; // may round to +inf, which only ever enters exp(-depth)
    let size = depth.max(0.5 * beta);
    if size <= SMALL_DEPTH {
        gauss_f(&GAUSS5, beta, alpha)
    } else if size <= QUADRATURE_DEPTH {
        gauss_f(&GAUSS10, beta, alpha)
    } else {
        closed_form_f(beta, alpha, depth)
    }
}

/// Section 2.5 of Bunyk, Kaufman & Silva, as printed: opacity O and colour C accumulated additively.
/// Returns (C_n, O_n) given accumulated (C_c, O_c), segment length dz, colour c_c, c_n and opacity o_c, o_n
/// (per unit length) at the two ends.
///
/// (B. Bunyk, A. Kaufman, C. Silva, "Simple, fast, and robust ray casting of
/// irregular grids", 1997.) This is the exact integral of the additive model `dO/dz = o(z)`,
/// `dC/dz = c(z) (1 - O(z))` with `c` and `o` linear over the segment:
///
/// ```text
/// O_n = O_c + (o_c + o_n) dz / 2
/// C_n = C_c - (c_c + c_n)(O_c - 1) dz / 2 - (3 c_c o_c + 5 c_n o_c + c_c o_n + 3 c_n o_n) dz² / 24
/// ```
///
/// Nothing is clamped, to stay faithful to the paper: once `O(z)` exceeds 1
/// the factor `1 - O(z)` is negative and colour is *subtracted*. Callers that
/// want a physical result should stop accumulating (or clamp) at `O = 1`.
pub fn bunyk_step(
    color_acc: [f64; 3],
    opacity_acc: f64,
    dz: f64,
    c_c: [f64; 3],
    c_n: [f64; 3],
    o_c: f64,
    o_n: f64,
) -> ([f64; 3], f64) {
    let opacity = opacity_acc + (o_c + o_n) * dz / 2.0;
    let mut color = [0.0; 3];
    for i in 0..3 {
        color[i] = color_acc[i]
            - (c_c[i] + c_n[i]) * (opacity_acc - 1.0) * dz / 2.0
            - (3.0 * c_c[i] * o_c + 5.0 * c_n[i] * o_c + c_c[i] * o_n + 3.0 * c_n[i] * o_n) * dz * dz / 24.0;
    }
    (color, opacity)
}

/// `x` if it is positive, else 0 (also for NaN).
pub(crate) fn non_negative(x: f64) -> f64 {
    if x > 0.0 {
        x
    } else {
        0.0
    }
}

/// `length · tau` for non-negative inputs, with `∞ · 0 = 0` and overflow
/// clamped to `f64::MAX` (which is opaque for every purpose here).
pub(crate) fn optical_thickness(length: f64, tau: f64) -> f64 {
    let b = length * tau;
    if b.is_nan() {
        0.0
    } else {
        b.min(f64::MAX)
    }
}

/// `[b0, b1, D]` of a piece as [`emission_absorption`] computes them: the optical thicknesses of its two
/// ends and the depth `b0/2 + b1/2` that chooses the weights' rule (for code that computes the weights
/// elsewhere, bit for bit the same).
#[inline]
pub(crate) fn thicknesses(length: f64, tau0: f64, tau1: f64) -> [f64; 3] {
    let length = non_negative(length);
    let b0 = optical_thickness(length, non_negative(tau0));
    let b1 = optical_thickness(length, non_negative(tau1));
    [b0, b1, 0.5 * b0 + 0.5 * b1]
}

/// `(W0, W1, T)` for optical thicknesses `b0 = τ0 L`, `b1 = τ1 L` (both in
/// `[0, f64::MAX]`), so that `C = c0 W0 + c1 W1`.
#[inline]
pub(crate) fn piece_weights(b0: f64, b1: f64) -> (f64, f64, f64) {
    // Halves first, so that the sum cannot overflow.
    let depth = 0.5 * b0 + 0.5 * b1;
    #[cfg(target_arch = "x86_64")]
    if depth <= QUADRATURE_DEPTH
        && std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("fma")
    {
        // SAFETY: the CPU has just been found to support AVX2 and FMA.
        return unsafe { avx2::weights(b0, b1, depth) };
    }
    portable_piece_weights(b0, b1, depth)
}

/// [`piece_weights`] on any CPU: two nodes at a time. Out of line: it only runs where AVX2 is missing
/// (and for depths above 1).
#[inline(never)]
fn portable_piece_weights(b0: f64, b1: f64, depth: f64) -> (f64, f64, f64) {
    // φ is increasing, so every exponent is in [0, D]: each rule gets an `exp` just good enough there,
    // and T = e^{-D} takes the same one (within 1 ulp of the library's).
    let (exp, w0, w1) = if depth <= GAUSS6_DEPTH {
        let exp = |x| exp_neg_poly(x, &EXP_NEG_002);
        let (w0, w1) = fast_gauss_weights(&WEIGHTS6, b0, b1, exp);
        (exp(depth), w0, w1)
    } else if depth <= GAUSS8_DEPTH {
        let exp = |x| exp_neg_poly(x, &EXP_NEG_02);
        let (w0, w1) = fast_gauss_weights(&WEIGHTS8, b0, b1, exp);
        (exp(depth), w0, w1)
    } else if depth <= QUADRATURE_DEPTH {
        let (w0, w1) = fast_gauss_weights(&WEIGHTS10, b0, b1, exp_neg_reduced);
        (exp_neg_reduced(depth), w0, w1)
    } else {
        return closed_form_weights(b0, b1, depth, exp_neg(depth));
    };
    (w0, w1, exp)
}

/// [`piece_weights`] as [`emission_absorption_reference`] computes them.
fn piece_weights_reference(b0: f64, b1: f64) -> (f64, f64, f64) {
    let depth = 0.5 * b0 + 0.5 * b1;
    let transmittance = exp_neg(depth);
    if depth <= SMALL_DEPTH {
        let (w0, w1) = gauss_weights(&GAUSS5, b0, b1);
        (w0, w1, transmittance)
    } else if depth <= QUADRATURE_DEPTH {
        let (w0, w1) = gauss_weights(&GAUSS10, b0, b1);
        (w0, w1, transmittance)
    } else {
        closed_form_weights(b0, b1, depth, transmittance)
    }
}

/// `(W0, W1, T)` from the closed form of `F`, for `D > 1`.
fn closed_form_weights(b0: f64, b1: f64, depth: f64, transmittance: f64) -> (f64, f64, f64) {
    let alpha = 0.5 * b1 - 0.5 * b0;
    let f = closed_form_f(b0, alpha, depth);
    // F ≤ 0.75 here, and F ≥ T mathematically; the max only guards rounding.
    (1.0 - f, (f - transmittance).max(0.0), transmittance)
}

/// [`gauss_weights`] with a prepared rule and the given `exp(-x)` (all terms non-negative, as there).
#[inline(always)]
fn fast_gauss_weights<const N: usize>(
    rule: &WeightRule<N>,
    b0: f64,
    b1: f64,
    exp_neg: impl Fn(f64) -> f64,
) -> (f64, f64) {
    let [s00, s01, s11] = lane_sums(rule, b0, b1, exp_neg).map(|lanes| lanes[0] + lanes[1]);
    (b0 * s00 + b1 * s01, b0 * s01 + b1 * s11)
}

/// `Σ w00 e^{-φ}`, `Σ w01 e^{-φ}`, `Σ w11 e^{-φ}` over the nodes of `rule`, each split into its sums over
/// even and odd nodes, which two-lane SIMD computes side by side. Not inlined on purpose: storing the
/// result is what leads LLVM to vectorize over pairs of nodes (inlined, it pairs `b0` with `b1` and
/// leaves `exp` scalar).
#[inline(never)]
fn lane_sums<const N: usize>(rule: &WeightRule<N>, b0: f64, b1: f64, exp_neg: impl Fn(f64) -> f64) -> [[f64; 2]; 3] {
    let e: [f64; N] = std::array::from_fn(|i| exp_neg(b0 * rule.phi0[i] + b1 * rule.phi1[i]));
    // -0.0 is the exact identity of addition, so the first additions fold away.
    let mut sums = [[-0.0; 2]; 3];
    for (pair, e) in e.chunks_exact(2).enumerate() {
        for (lane, &e) in e.iter().enumerate() {
            let i = 2 * pair + lane;
            sums[0][lane] += rule.w00[i] * e;
            sums[1][lane] += rule.w01[i] * e;
            sums[2][lane] += rule.w11[i] * e;
        }
    }
    sums
}

/// Gauss–Legendre approximation of `W0 = ∫(1-u) φ' e^{-φ}` and
/// `W1 = ∫u φ' e^{-φ}`, with `φ` and `φ'` written as sums of non-negative
/// terms so that nothing cancels however small `b0` and `b1` are.
fn gauss_weights<const N: usize>(rule: &Rule<N>, b0: f64, b1: f64) -> (f64, f64) {
    let mut w0 = 0.0;
    let mut w1 = 0.0;
    for (&u, &w) in rule.nodes.iter().zip(&rule.weights) {
        let v = 1.0 - u;
        // φ(u) = b0 (u - u²/2) + b1 u²/2 and φ'(u) = b0 (1-u) + b1 u.
        let phi = b0 * u * (0.5 + 0.5 * v) + 0.5 * b1 * u * u;
        let emission = w * (b0 * v + b1 * u) * exp_neg(phi);
        w0 += v * emission;
        w1 += u * emission;
    }
    (w0, w1)
}

/// `exp(-x)` for `x >= 0`: a Taylor polynomial where it is exact to rounding (x <= 2e-3, error below
/// x^6/720 < 1e-19), which covers the small-depth rule and saves most of its `exp` calls.
#[inline]
fn exp_neg(x: f64) -> f64 {
    if x <= 2e-3 {
        1.0 - x * (1.0 - x * (0.5 - x * (1.0 / 6.0 - x * (1.0 / 24.0 - x * (1.0 / 120.0)))))
    } else {
        (-x).exp()
    }
}

/// `exp(-x)` as `1 - x + x² q(x)` (Horner), for `x` in the interval `q` was fitted on.
#[inline(always)]
fn exp_neg_poly<const D: usize>(x: f64, q: &[f64; D]) -> f64 {
    1.0 + x * (-1.0 + x * horner(x, q))
}

/// The polynomial with coefficients `q` (highest degree first) at `x`.
#[inline(always)]
fn horner<const D: usize>(x: f64, q: &[f64; D]) -> f64 {
    let mut p = q[0];
    for &c in &q[1..] {
        p = p * x + c;
    }
    p
}

/// `exp(-x)` for `0 ≤ x ≤ 2`, within 1 ulp, without branches or integer conversions: `-x = k ln 2 + r`
/// with `|r| ≤ ln 2 / 2`, a polynomial for `e^r`, and `2^k` added to its exponent field.
#[inline(always)]
fn exp_neg_reduced(x: f64) -> f64 {
    // Adding 1.5·2⁵² rounds to an integer k, which then sits in the low bits of the mantissa.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    // ln 2 split so that k·LN2_HI and -x - k·LN2_HI are exact (Sterbenz) for the small k here.
    const LN2_HI: f64 = 0.693_147_180_369_123_8;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let shifted = SHIFT - x * std::f64::consts::LOG2_E;
    let k = shifted - SHIFT;
    let r = (-x - k * LN2_HI) - k * LN2_LO;
    let p = 1.0 + r * (1.0 + r * horner(r, &EXP_REDUCED));
    // Shifting the bits of `shifted` left by 52 leaves k << 52 (mod 2⁶⁴): adding it scales p by 2^k.
    f64::from_bits(p.to_bits().wrapping_add(shifted.to_bits() << 52))
}

/// Gauss–Legendre approximation of `F(β, α)`.
fn gauss_f<const N: usize>(rule: &Rule<N>, beta: f64, alpha: f64) -> f64 {
    rule.nodes.iter().zip(&rule.weights).map(|(&u, &w)| w * (-(u * (beta + alpha * u))).exp()).sum()
}

/// Closed forms of `F(β, α)` (Williams & Max 1992), for `max(D, β/2) > 1`
/// with `β ≥ 0`, `α ≥ -β`, and `depth = β + α` (passed in so that it is the
/// same rounded value the caller uses for the transmittance).
fn closed_form_f(beta: f64, alpha: f64, depth: f64) -> f64 {
    // Also catches β² overflowing, where α is negligible a fortiori. β > 0
    // here, since α = β = 0 would mean D = 0.
    if alpha.abs() <= ALPHA_NEGLIGIBLE * beta * beta {
        return -(-beta).exp_m1() / beta;
    }
    let tail = (-depth).exp();
    if alpha > 0.0 {
        // Completing the square: βu + αu² = (√α u + y0)² - y0².
        let s = alpha.sqrt();
        let y0 = beta / (2.0 * s);
        let y1 = y0 + s;
        HALF_SQRT_PI / s * (y0.erfcx() - y1.erfcx() * tail)
    } else {
        // βu + αu² = c² - (c - g u)² with g = √(-α), c = β/(2g); the end point
        // maps to c - g = (β + 2α)/(2g), which is negative only off the physical domain.
        let g = (-alpha).sqrt();
        let c = beta / (2.0 * g);
        (c.dawson() - tail * (c - g).dawson()) / g
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // ---------------------------------------------------------------------
    // Independent reference quadrature: adaptive Gauss–Kronrod (G7/K15) with
    // compensated (Neumaier) summation. Written from the QUADPACK constants;
    // `kronrod_rule_is_exact` checks them.
    // ---------------------------------------------------------------------

    const XGK: [f64; 8] = [
        0.9914553711208126,
        0.9491079123427585,
        0.8648644233597691,
        0.7415311855993945,
        0.5860872354676911,
        0.4058451513773972,
        0.20778495500789848,
        0.0,
    ];
    const WGK: [f64; 8] = [
        0.022935322010529224,
        0.06309209262997856,
        0.10479001032225019,
        0.14065325971552592,
        0.1690047266392679,
        0.19035057806478542,
        0.20443294007529889,
        0.20948214108472782,
    ];
    /// Gauss weights for the odd-indexed Kronrod nodes (and the centre).
    const WG: [f64; 4] = [0.1294849661688697, 0.27970539148927664, 0.3818300505051189, 0.4179591836734694];

    /// Neumaier's compensated sum.
    #[derive(Default, Clone, Copy)]
    struct Sum {
        s: f64,
        c: f64,
    }

    impl Sum {
        fn add(&mut self, x: f64) {
            let t = self.s + x;
            if self.s.abs() >= x.abs() {
                self.c += (self.s - t) + x;
            } else {
                self.c += (x - t) + self.s;
            }
            self.s = t;
        }
        fn value(self) -> f64 {
            self.s + self.c
        }
    }

    /// (Kronrod estimate, |Kronrod - Gauss|) on [a, b].
    fn gk15(f: &dyn Fn(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
        let centre = 0.5 * (a + b);
        let half = 0.5 * (b - a);
        let fc = f(centre);
        let mut k = Sum::default();
        let mut g = Sum::default();
        k.add(WGK[7] * fc);
        g.add(WG[3] * fc);
        for i in 0..7 {
            let dx = half * XGK[i];
            let pair = f(centre - dx) + f(centre + dx);
            k.add(WGK[i] * pair);
            if i % 2 == 1 {
                g.add(WG[i / 2] * pair);
            }
        }
        let k = k.value() * half;
        let g = g.value() * half;
        (k, (k - g).abs())
    }

    fn adapt(f: &dyn Fn(f64) -> f64, a: f64, b: f64, floor: f64, depth: u32, acc: &mut Sum) {
        let (k, err) = gk15(f, a, b);
        // |K - G| grossly overestimates the error of K for smooth integrands,
        // so a 1e-13 relative bound on it leaves K accurate to ~1e-16.
        if err <= 1e-13 * k.abs() || err <= floor || depth >= 60 {
            acc.add(k);
        } else {
            let m = 0.5 * (a + b);
            adapt(f, a, m, floor, depth + 1, acc);
            adapt(f, m, b, floor, depth + 1, acc);
        }
    }

    /// ∫_a^b f, to ~1e-16 relative for the non-negative integrands used here.
    ///
    /// All integrands here that can be sharply peaked (large optical depth)
    /// peak at `a`, so [a, b] is first cut geometrically towards `a`
    /// (widths (b-a)/2, /4, ..., /2^80): no peak, however narrow, can then
    /// slip between the nodes of the first rules applied.
    fn integrate(f: &dyn Fn(f64) -> f64, a: f64, b: f64) -> f64 {
        if b <= a {
            return 0.0;
        }
        let mut cuts = vec![a];
        for k in (0..=80).rev() {
            cuts.push(a + (b - a) * 0.5f64.powi(k));
        }
        // A crude first pass only sets an absolute floor far below anything
        // that matters, so that negligible regions are not refined forever.
        let mut crude = Sum::default();
        for w in cuts.windows(2) {
            crude.add(gk15(f, w[0], w[1]).0.abs());
        }
        let floor = 1e-22 * crude.value();
        let mut acc = Sum::default();
        for w in cuts.windows(2) {
            adapt(f, w[0], w[1], floor, 0, &mut acc);
        }
        acc.value()
    }

    /// C for one channel, integrating the original integral over t directly;
    /// the inner ∫_0^t τ is the trapezoid rule, exact for a linear τ.
    fn reference_direct(length: f64, tau0: f64, tau1: f64, c0: f64, c1: f64) -> f64 {
        let f = |t: f64| {
            let x = t / length;
            let tau = tau0 * (1.0 - x) + tau1 * x;
            let depth = 0.5 * t * (tau0 + tau);
            (c0 * (1.0 - x) + c1 * x) * tau * (-depth).exp()
        };
        integrate(&f, 0.0, length)
    }

    /// C for one channel, integrating over the optical depth s = ∫_0^t τ
    /// instead (C = ∫_0^D c(u(s)) e^{-s} ds), with s = r² to remove the
    /// square-root behaviour of u(s) at s = 0 when τ0 = 0. Usable for any D.
    fn reference_by_depth(length: f64, tau0: f64, tau1: f64, c0: f64, c1: f64) -> f64 {
        let beta = length * tau0;
        let alpha = 0.5 * (length * tau1) - 0.5 * beta;
        let depth = 0.5 * (length * tau0) + 0.5 * (length * tau1);
        // Beyond s = 60 the integrand is below e^-60 of its peak.
        let top = depth.min(60.0).sqrt();
        let f = |r: f64| {
            let s = r * r;
            // Root of β u + α u² = s, in the form without cancellation and
            // without overflow for β up to 1e300.
            let root = if alpha >= 0.0 {
                beta.hypot(2.0 * (alpha * s).sqrt())
            } else {
                let q = 2.0 * (-alpha * s).sqrt();
                (beta - q).max(0.0).sqrt() * (beta + q).sqrt()
            };
            let den = beta + root;
            let u = if den > 0.0 { (2.0 * s / den).min(1.0) } else { 0.0 };
            (c0 * (1.0 - u) + c1 * u) * (-s).exp() * 2.0 * r
        };
        integrate(&f, 0.0, top)
    }

    fn rel_err(x: f64, reference: f64) -> f64 {
        if x == reference {
            0.0
        } else {
            (x - reference).abs() / reference.abs()
        }
    }

    #[test]
    fn kronrod_rule_is_exact() {
        // K15 integrates degree ≤ 22 exactly, G7 degree ≤ 13, on [-1, 1].
        for k in (0..=22).step_by(2) {
            let f = |x: f64| x.powi(k);
            let (kr, diff) = gk15(&f, -1.0, 1.0);
            let exact = 2.0 / (k as f64 + 1.0);
            assert!((kr - exact).abs() < 1e-15, "K15 degree {k}");
            if k <= 13 {
                assert!(diff < 1e-15, "G7 degree {k}");
            }
        }
    }

    const TAUS: [f64; 21] = [
        0.0, 1e-300, 1e-14, 1e-9, 1e-4, 0.01, 0.1, 0.45, 0.9, 1.0, 1.3, 2.0, 4.0, 10.0, 37.0, 150.0, 1e3, 1e5, 1e8,
        1e12, 1e300,
    ];
    const LENGTHS: [f64; 3] = [1e-3, 1.0, 3.0];
    /// Channel 0 isolates W0, channel 1 W1, channel 2 is a generic ramp.
    const C0: [f64; 3] = [1.0, 0.0, 0.25];
    const C1: [f64; 3] = [0.0, 1.0, 0.8];

    /// Max errors measured (2 reference quadratures × 1323 pieces × 3 channels):
    /// absolute 7.2e-16 for C and 1 - T; relative 2.6e-15 for C overall and
    /// 8.9e-16 where D ≤ 1 (D down to 5e-304). Asserted with margin.
    #[test]
    fn matches_reference_quadrature() {
        let mut max_abs: f64 = 0.0;
        let mut max_rel: f64 = 0.0;
        let mut max_rel_small: f64 = 0.0;
        let mut worst = String::new();
        for &length in &LENGTHS {
            for &tau0 in &TAUS {
                for &tau1 in &TAUS {
                    let got = emission_absorption(length, tau0, tau1, C0, C1);
                    let depth = 0.5 * (length * tau0) + 0.5 * (length * tau1);
                    // T: the inner integral of a linear τ, and 1 - T = ∫ τ e^{-∫τ}.
                    // Within 2 ulps of the library's exp (the fast path's polynomial exp is within 1).
                    assert!(rel_err(got.transmittance, (-depth).exp()) <= 4.5e-16, "T at depth {depth}");
                    let mut channel_refs = [[0.0; 3]; 2];
                    for ch in 0..3 {
                        channel_refs[0][ch] = reference_by_depth(length, tau0, tau1, C0[ch], C1[ch]);
                        // The direct t-quadrature would need ~log2(D) bisections of a
                        // peak of width 1/D; keep it to D ≤ 1e6.
                        channel_refs[1][ch] = if depth <= 1e6 {
                            reference_direct(length, tau0, tau1, C0[ch], C1[ch])
                        } else {
                            channel_refs[0][ch]
                        };
                    }
                    for refs in &channel_refs {
                        let opacity = refs[0] + refs[1];
                        let abs_t = ((1.0 - got.transmittance) - opacity).abs();
                        max_abs = max_abs.max(abs_t);
                        assert!(abs_t < 1e-15, "1-T: L={length} {tau0} {tau1}");
                        for (ch, (&value, &want)) in got.color.iter().zip(refs).enumerate() {
                            let abs = (value - want).abs();
                            max_abs = max_abs.max(abs);
                            assert!(abs < 1e-14, "abs: L={length} {tau0} {tau1} ch{ch}");
                            // Relative accuracy wherever the value is a normal number
                            // well above underflow.
                            if want > 1e-290 {
                                let rel = rel_err(value, want);
                                if rel > max_rel {
                                    max_rel = rel;
                                    worst = format!("L={length} tau0={tau0} tau1={tau1} ch{ch}");
                                }
                                if depth <= 1.0 {
                                    max_rel_small = max_rel_small.max(rel);
                                }
                                assert!(rel < 1e-13, "rel {rel:e}: L={length} {tau0} {tau1} ch{ch}");
                            } else {
                                assert!(value <= 1e-280);
                            }
                        }
                    }
                }
            }
        }
        println!("max abs {max_abs:e}, max rel {max_rel:e} ({worst}), max rel for D<=1 {max_rel_small:e}");
        assert!(max_rel_small < 1e-14);
    }

    /// Pseudo-random pieces, log-uniform optical thicknesses in [1e-8, 1e3]
    /// concentrated around the switches, against the optical-depth quadrature.
    /// Max errors measured: absolute 6.1e-16, relative 1.9e-15.
    #[test]
    fn random_pieces_match_reference() {
        let mut state: u64 = 0x2545_f491_4f6c_dd1d;
        let mut uniform = || {
            // xorshift64*: deterministic, good enough to spread samples.
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut max_abs, mut max_rel) = (0.0f64, 0.0f64);
        for _ in 0..4000 {
            let b0 = if uniform() < 0.1 { 0.0 } else { 10f64.powf(-8.0 + 11.0 * uniform()) };
            let b1 = if uniform() < 0.1 {
                0.0
            } else if uniform() < 0.2 {
                b0 * (1.0 + 1e-6 * (uniform() - 0.5))
            } else {
                10f64.powf(-8.0 + 11.0 * uniform())
            };
            let length = 0.5 + uniform();
            let (tau0, tau1) = (b0 / length, b1 / length);
            let got = emission_absorption(length, tau0, tau1, C0, C1);
            for ch in 0..3 {
                let want = reference_by_depth(length, tau0, tau1, C0[ch], C1[ch]);
                let abs = (got.color[ch] - want).abs();
                max_abs = max_abs.max(abs);
                max_rel = max_rel.max(rel_err(got.color[ch], want));
                assert!(rel_err(got.color[ch], want) < 1e-13, "{length} {tau0} {tau1} ch{ch}");
            }
        }
        println!("random: max abs {max_abs:e}, max rel {max_rel:e}");
    }

    /// F against direct quadrature, including off-physical α ∈ [-β, -β/2).
    /// Max relative error measured: 1.6e-15.
    #[test]
    fn gaussian_integral_matches_quadrature() {
        let betas = [0.0, 1e-12, 1e-4, 1e-3, 0.01, 0.5, 1.0, 2.0, 3.0, 10.0, 100.0, 1e4];
        let mut max_rel: f64 = 0.0;
        for &beta in &betas {
            let mut alphas = vec![0.0, 1e-300, 1e-20, 1e-10, 1e-4, 0.01, 0.3, 1.0, 2.5, 10.0, 1e3, 1e6];
            for frac in [1e-12, 1e-6, 0.01, 0.3, 0.5, 0.7, 0.99, 1.0] {
                alphas.push(-frac * beta);
            }
            for &alpha in &alphas {
                let got = gaussian_transmittance_integral(beta, alpha);
                let reference = integrate(&|u: f64| (-(u * (beta + alpha * u))).exp(), 0.0, 1.0);
                let rel = rel_err(got, reference);
                max_rel = max_rel.max(rel);
                assert!(rel < 5e-14, "F({beta}, {alpha}) = {got}, want {reference}");
            }
        }
        println!("F max rel {max_rel:e}");
    }

    #[test]
    fn gaussian_integral_special_values() {
        assert_eq!(gaussian_transmittance_integral(0.0, 0.0), 1.0);
        let f = gaussian_transmittance_integral(2.0, 0.0);
        assert!(rel_err(f, -(-2.0f64).exp_m1() / 2.0) < 1e-15);
        // ∫ e^{-αu²} = √(π/α) erf(√α)/2; α = 4: erf(2) = 0.9953222650189527.
        let f = gaussian_transmittance_integral(0.0, 4.0);
        assert!(rel_err(f, 0.886_226_925_452_757_9 / 2.0 * 0.995_322_265_018_952_7) < 1e-15);
        // Projection onto the domain: β < 0 → 0, α < -β → -β.
        assert_eq!(gaussian_transmittance_integral(-1.0, 0.0), 1.0);
        assert_eq!(gaussian_transmittance_integral(3.0, -7.0), gaussian_transmittance_integral(3.0, -3.0));
    }

    #[test]
    fn homogeneous_piece_is_exact() {
        let mut max_rel: f64 = 0.0;
        for &length in &[1e-3, 0.7, 1.0, 2.0] {
            for &tau in &TAUS {
                let c = [0.3, 1.0, 7.5];
                let got = emission_absorption(length, tau, tau, c, c);
                let opacity = -(-(length * tau)).exp_m1();
                for (&value, &colour) in got.color.iter().zip(&c) {
                    let want = colour * opacity;
                    let rel = rel_err(value, want);
                    max_rel = max_rel.max(rel);
                    assert!(rel <= 1e-15, "L={length} tau={tau}: {value} vs {want}");
                }
                assert!(rel_err(got.transmittance, (-(length * tau)).exp()) <= 1e-15);
            }
        }
        println!("homogeneous max rel {max_rel:e}");
    }

    fn next_up(x: f64) -> f64 {
        f64::from_bits(x.to_bits() + 1)
    }

    #[test]
    fn continuous_across_regime_switches() {
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(1e-300);
        // Depth switches, for several shapes (share s of the optical depth at
        // the start): F at the exact threshold and the next float up.
        for &threshold in &[SMALL_DEPTH, QUADRATURE_DEPTH] {
            for share in [0.0, 0.2, 0.5, 0.8, 1.0] {
                let f = |d: f64| {
                    let beta = 2.0 * d * share;
                    gaussian_transmittance_integral(beta, d - beta)
                };
                let (lo, hi) = (f(threshold), f(next_up(threshold)));
                assert!(close(lo, hi), "F at {threshold} share {share}: {lo} {hi}");
                let w = |d: f64| piece_weights(2.0 * d * share, 2.0 * d * (1.0 - share));
                let (lo, hi) = (w(threshold), w(next_up(threshold)));
                assert!(close(lo.0, hi.0) && close(lo.1, hi.1), "W at {threshold}: {lo:?} {hi:?}");
                // And through the public API, 1e-14 apart in depth.
                let light = |d: f64| emission_absorption(2.0, d * share, d * (1.0 - share), C0, C1);
                let (lo, hi) = (light(threshold * (1.0 - 1e-14)), light(threshold * (1.0 + 1e-14)));
                for ch in 0..3 {
                    assert!(close(lo.color[ch], hi.color[ch]), "C at {threshold}");
                }
            }
        }
        // The α ≈ 0 switch inside the closed forms, and the sign of α.
        for &beta in &[1.5, 5.0, 100.0, 1e5] {
            let edge = ALPHA_NEGLIGIBLE * beta * beta;
            let f0 = gaussian_transmittance_integral(beta, 0.0);
            for alpha in [edge, next_up(edge), -edge, -next_up(edge), 1e-300, -1e-300] {
                let f = gaussian_transmittance_integral(beta, alpha);
                assert!(close(f, f0), "beta {beta} alpha {alpha}: {f} vs {f0}");
            }
            // Small but non-negligible α: both closed forms against the series
            // F ≈ M0 - α M2, M2 = ∫u² e^{-βu}.
            let m2 = integrate(&|u: f64| u * u * (-beta * u).exp(), 0.0, 1.0);
            for alpha in [1e-8 * beta * beta, -1e-8 * beta * beta] {
                let f = gaussian_transmittance_integral(beta, alpha);
                assert!(close(f, f0 - alpha * m2), "beta {beta} alpha {alpha}");
            }
        }
    }

    #[test]
    fn splitting_a_piece_composites_exactly() {
        let mut max_abs: f64 = 0.0;
        let taus = [0.0, 1e-6, 0.01, 0.3, 1.0, 1.9, 2.5, 8.0, 40.0, 1e4];
        let (c0, c1) = ([0.9, 0.1, 0.5], [0.2, 1.0, 0.5]);
        for &length in &[1e-2, 1.0, 1.7] {
            for &tau0 in &taus {
                for &tau1 in &taus {
                    let whole = emission_absorption(length, tau0, tau1, c0, c1);
                    let tau_m = 0.5 * (tau0 + tau1);
                    let c_m = [0, 1, 2].map(|i| 0.5 * (c0[i] + c1[i]));
                    let first = emission_absorption(length / 2.0, tau0, tau_m, c0, c_m);
                    let second = emission_absorption(length / 2.0, tau_m, tau1, c_m, c1);
                    let t = first.transmittance * second.transmittance;
                    max_abs = max_abs.max((t - whole.transmittance).abs());
                    assert!((t - whole.transmittance).abs() < 1e-15);
                    for ch in 0..3 {
                        let c = first.color[ch] + first.transmittance * second.color[ch];
                        let err = (c - whole.color[ch]).abs();
                        max_abs = max_abs.max(err);
                        assert!(err < 1e-13, "L={length} {tau0} {tau1}: {c} vs {}", whole.color[ch]);
                        assert!(rel_err(c, whole.color[ch]) < 1e-13 || whole.color[ch] < 1e-290);
                    }
                }
            }
        }
        println!("splitting max abs {max_abs:e}");
    }

    #[test]
    fn zero_depth_and_clamped_inputs() {
        let c = [0.5, 1.0, 2.0];
        let none = PieceLight { color: [0.0; 3], transmittance: 1.0 };
        assert_eq!(emission_absorption(0.0, 5.0, 7.0, c, c), none);
        assert_eq!(emission_absorption(3.0, 0.0, 0.0, c, c), none);
        assert_eq!(emission_absorption(-3.0, 5.0, 7.0, c, c), none);
        assert_eq!(emission_absorption(3.0, -5.0, -7.0, c, c), none);
        assert_eq!(emission_absorption(3.0, -5.0, 2.0, c, c), emission_absorption(3.0, 0.0, 2.0, c, c));
        // Tiny depth: C ≈ c0 (b0/3 + b1/6) + c1 (b0/6 + b1/3).
        let (l, t0, t1) = (1.0, 3e-13, 1e-13);
        let got = emission_absorption(l, t0, t1, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        assert!(rel_err(got.color[0], t0 / 3.0 + t1 / 6.0) < 1e-12);
        assert!(rel_err(got.color[1], t0 / 6.0 + t1 / 3.0) < 1e-12);
    }

    #[test]
    fn finite_for_extreme_inputs() {
        let values =
            [0.0, 5e-324, 1e-300, 1e-10, 0.5, 1.0, 1e10, 1e300, f64::MAX, f64::INFINITY, -1.0, -1e300, f64::NAN];
        let colours = [[0.0, 1.0, 1e300], [1e300, 0.0, 1.0]];
        for &length in &values {
            for &tau0 in &values {
                for &tau1 in &values {
                    for (a, b) in [(0, 1), (1, 0), (0, 0)] {
                        let (c0, c1) = (colours[a], colours[b]);
                        let got = emission_absorption(length, tau0, tau1, c0, c1);
                        let t = got.transmittance;
                        assert!((0.0..=1.0).contains(&t), "{length} {tau0} {tau1}: T={t}");
                        // 1 - T, without the rounding of 1 - t for tiny depths.
                        let l = non_negative(length);
                        let depth = 0.5 * optical_thickness(l, non_negative(tau0))
                            + 0.5 * optical_thickness(l, non_negative(tau1));
                        let opacity = -(-depth).exp_m1();
                        for ch in 0..3 {
                            let c = got.color[ch];
                            // (Subnormal weights have few digits: allow for that.)
                            let c_max = c0[ch].max(c1[ch]);
                            let bound = c_max * (opacity * (1.0 + 1e-14) + 1e-300);
                            assert!(c.is_finite() && c >= 0.0 && c <= bound, "{length} {tau0} {tau1}: C={c}");
                        }
                    }
                }
            }
        }
        for &beta in &values {
            for &alpha in &values {
                let f = gaussian_transmittance_integral(beta, alpha);
                assert!((0.0..=1.0).contains(&f), "F({beta}, {alpha}) = {f}");
            }
        }
        // Huge depth: everything is absorbed right at the start, C → c0.
        let got = emission_absorption(1.0, 1e300, 1e300, [0.3, 0.6, 0.9], [1.0; 3]);
        assert_eq!(got.transmittance, 0.0);
        assert_eq!(got.color, [0.3, 0.6, 0.9]);
        let got = emission_absorption(1.0, 0.0, 1e300, [0.3, 0.6, 0.9], [1.0; 3]);
        assert!(rel_err(got.color[0], 0.3) < 1e-15);
    }

    /// `P_N(x)` and `P_N'(x)` by the three-term recurrence.
    fn legendre(n: usize, x: f64) -> (f64, f64) {
        let (mut p0, mut p1) = (1.0, x);
        for k in 1..n {
            let k = k as f64;
            (p0, p1) = (p1, ((2.0 * k + 1.0) * x * p1 - k * p0) / (k + 1.0));
        }
        (p1, n as f64 * (x * p1 - p0) / (x * x - 1.0))
    }

    /// Each rule integrates `u^k` exactly (to rounding) for `k < 2N` but not `k = 2N`, and agrees with the
    /// rule computed here by Newton's method on `P_N` (nodes `x = 2u - 1`, weights `1/((1 - x²) P_N'²)`).
    /// In double precision the nodes near ±1 pin down `1 - x²`, and so the weights, to only ~10⁻¹⁵, hence
    /// the loose bound on the weights; the moments check them tightly. Max errors measured: 4.2e-16
    /// relative on the moments, 0.5 ulp (of 1) on the nodes, 7.5 ulps on the weights.
    #[test]
    fn gauss_rules_are_exact() {
        fn check<const N: usize>(rule: &Rule<N>, worst: &mut [f64; 3]) {
            for k in 0..=2 * N {
                let mut sum = Sum::default();
                for (&u, &w) in rule.nodes.iter().zip(&rule.weights) {
                    sum.add(w * u.powi(k as i32));
                }
                let rel = rel_err(sum.value(), 1.0 / (k as f64 + 1.0));
                if k < 2 * N {
                    worst[0] = worst[0].max(rel);
                    assert!(rel < 5e-16, "N={N}: degree {k} off by {rel:e}");
                } else {
                    // The error there is 1/binomial(2N, N)², 2.9e-11 for N = 10.
                    assert!(rel > 1e-12, "N={N} integrates degree {k}: not a {N}-point Gauss rule");
                }
            }
            for i in 0..N {
                let mut x = -(std::f64::consts::PI * (4 * i + 3) as f64 / (4 * N + 2) as f64).cos();
                for _ in 0..50 {
                    let (p, dp) = legendre(N, x);
                    x -= p / dp;
                }
                let (_, dp) = legendre(N, x);
                let weight = 1.0 / ((1.0 - x * x) * dp * dp);
                let node_err = (x - (2.0 * rule.nodes[i] - 1.0)).abs() / f64::EPSILON;
                let weight_err = rel_err(rule.weights[i], weight) / f64::EPSILON;
                worst[1] = worst[1].max(node_err);
                worst[2] = worst[2].max(weight_err);
                assert!(node_err <= 2.0, "N={N} node {i}: {node_err} ulps");
                assert!(weight_err <= 32.0, "N={N} weight {i}: {weight_err} ulps");
            }
        }
        let mut worst = [0.0; 3];
        check(&GAUSS5, &mut worst);
        check(&GAUSS6, &mut worst);
        check(&GAUSS8, &mut worst);
        check(&GAUSS10, &mut worst);
        println!("rules: moments {:e}, nodes {:.2} ulps, weights {:.2} ulps", worst[0], worst[1], worst[2]);
    }

    /// The fast `exp(-x)` of each rule against `f64::exp` over its range (widened as in the fit), at random,
    /// log-spaced and special points (0, subnormal, the switches of `k` in the reduced one).
    /// Max error measured: 1 ulp (last-bit differences) on each range.
    /// The fast weight kernels this CPU can run, by name: the portable one, and the AVX2 one where the CPU
    /// has AVX2 and FMA (so that both are tested against the reference wherever they can run).
    fn fast_kernels() -> Vec<(&'static str, fn(f64, f64) -> (f64, f64, f64))> {
        let mut kernels: Vec<(&'static str, fn(f64, f64) -> (f64, f64, f64))> =
            vec![("portable", |b0, b1| portable_piece_weights(b0, b1, 0.5 * b0 + 0.5 * b1))];
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            kernels.push(("dispatched (AVX2)", piece_weights));
        } else {
            println!("this CPU lacks AVX2/FMA: only the portable kernel is tested");
        }
        kernels
    }

    #[test]
    fn fast_exp_is_within_two_ulps() {
        let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut uniform = || {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
        };
        let ulps = |got: f64, want: f64| (got - want).abs() / (next_up(want) - want);
        let exps: [(f64, &dyn Fn(f64) -> f64); 3] = [
            (GAUSS6_DEPTH * 1.0001, &|x| exp_neg_poly(x, &EXP_NEG_002)),
            (GAUSS8_DEPTH * 1.0001, &|x| exp_neg_poly(x, &EXP_NEG_02)),
            (2.0, &exp_neg_reduced),
        ];
        let mut report = Vec::new();
        for (top, exp) in exps {
            let mut xs = vec![0.0, 5e-324, f64::MIN_POSITIVE, 1e-300, 1e-17, f64::EPSILON, top];
            for j in 1..=5 {
                // Where k = round(x / ln 2) steps.
                let edge = j as f64 * std::f64::consts::LN_2 / 2.0;
                if edge < top {
                    let mut x = edge;
                    for _ in 0..8 {
                        x = f64::from_bits(x.to_bits() - 1);
                    }
                    for _ in 0..16 {
                        xs.push(x);
                        x = next_up(x);
                    }
                }
            }
            for _ in 0..200_000 {
                xs.push(top * uniform());
                xs.push(top * 10f64.powf(-20.0 * uniform()));
            }
            let mut worst: f64 = 0.0;
            for x in xs {
                let err = ulps(exp(x), (-x).exp());
                worst = worst.max(err);
                assert!(err <= 2.0, "exp(-{x}) on [0, {top}]: {} vs {}: {err} ulps", exp(x), (-x).exp());
            }
            assert_eq!(exp(0.0), 1.0);
            report.push(format!("[0, {top}]: {worst:.3} ulps"));
        }
        println!("fast exp: {}", report.join(", "));
    }

    /// The fast weights against the simple reference implementation over random and edge-case pieces:
    /// the same transmittance, and weights and colours within 4e-15 relative.
    /// Max relative difference measured: 7.9e-16.
    #[test]
    fn fast_weights_match_reference_implementation() {
        let mut state: u64 = 0x1234_5678_9abc_def1;
        let mut uniform = || {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
        };
        let shares = [0.0, 1e-300, 1e-9, 0.1, 0.25, 0.5, 0.75, 0.9, 1.0 - 1e-9, 1.0];
        let mut pieces = vec![(0.0, 0.0), (5e-324, 0.0), (0.0, 5e-324), (1e-300, 3e-300), (1e-12, 0.0)];
        for threshold in [SMALL_DEPTH, GAUSS6_DEPTH, GAUSS8_DEPTH, QUADRATURE_DEPTH] {
            let below = f64::from_bits(threshold.to_bits() - 1);
            for depth in [below, threshold, next_up(threshold)] {
                for share in shares {
                    pieces.push((2.0 * depth * share, 2.0 * depth * (1.0 - share)));
                }
            }
        }
        for _ in 0..100_000 {
            // Log-uniform depth over [1e-9, 10], 30% of them within 1% of a switch.
            let depth = if uniform() < 0.3 {
                [SMALL_DEPTH, GAUSS6_DEPTH, GAUSS8_DEPTH, QUADRATURE_DEPTH][(4.0 * uniform()) as usize]
                    * (1.0 + 0.02 * (uniform() - 0.5))
            } else {
                10f64.powf(-9.0 + 10.0 * uniform())
            };
            let share = if uniform() < 0.2 { shares[(10.0 * uniform()) as usize] } else { uniform() };
            pieces.push((2.0 * depth * share, 2.0 * depth * (1.0 - share)));
        }
        let mut max_rel: f64 = 0.0;
        let mut worst = (0.0, 0.0);
        for (kernel, fast_weights) in fast_kernels() {
            for &(b0, b1) in &pieces {
                let fast = fast_weights(b0, b1);
                let slow = piece_weights_reference(b0, b1);
                assert!(
                    rel_err(fast.2, slow.2) <= 4.5e-16,
                    "{kernel}: T for b0={b0} b1={b1}: {} vs {}",
                    fast.2,
                    slow.2
                );
                for (got, want) in [(fast.0, slow.0), (fast.1, slow.1)] {
                    // (Subnormal weights have few digits.)
                    let rel = if want > 1e-290 { rel_err(got, want) } else { (got - want).abs() / 1e-290 };
                    if rel > max_rel {
                        max_rel = rel;
                        worst = (b0, b1);
                    }
                    assert!(rel <= 4e-15, "{kernel}: b0={b0} b1={b1}: {fast:?} vs {slow:?}");
                }
                // And through the public functions, with a length that is not 1.
                let length = 0.05;
                let (c0, c1) = ([0.2, 1.0, 0.0], [0.7, 0.0, 1.0]);
                let got = emission_absorption(length, b0 / length, b1 / length, c0, c1);
                let want = emission_absorption_reference(length, b0 / length, b1 / length, c0, c1);
                assert!(rel_err(got.transmittance, want.transmittance) <= 4.5e-16, "T: b0={b0} b1={b1}");
                for ch in 0..3 {
                    let (got, want) = (got.color[ch], want.color[ch]);
                    let rel = if want > 1e-290 { rel_err(got, want) } else { (got - want).abs() / 1e-290 };
                    assert!(rel <= 4e-15, "C: b0={b0} b1={b1} ch{ch}: {got} vs {want}");
                }
            }
        }
        println!("fast vs reference weights: max rel {max_rel:e} at b0={} b1={}", worst.0, worst.1);
    }

    /// The fast weights at the top of each of their regimes, where each rule's truncation error is largest,
    /// against the Gauss–Kronrod reference for `W0` and `W1` themselves; and continuity across the switches.
    /// Max relative error measured: 3.5e-16.
    #[test]
    fn fast_ladder_matches_quadrature_at_regime_ends() {
        // (b0, b1) with share `share` of 2D in b0, nudged to the side of `threshold` wanted.
        let split = |threshold: f64, share: f64, above: bool| {
            let depth = if above { next_up(threshold) } else { threshold };
            let mut b = [2.0 * depth * share, 2.0 * depth * (1.0 - share)];
            let big = usize::from(share <= 0.5);
            while (0.5 * b[0] + 0.5 * b[1] > threshold) != above {
                b[big] = f64::from_bits(if above { b[big].to_bits() + 1 } else { b[big].to_bits() - 1 });
            }
            (b[0], b[1])
        };
        let mut max_rel: f64 = 0.0;
        for (kernel, piece_weights) in fast_kernels() {
            for threshold in [GAUSS6_DEPTH, GAUSS8_DEPTH, QUADRATURE_DEPTH] {
                for share in [0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 1.0] {
                    let (b0, b1) = split(threshold, share, false);
                    // φ and φ' as sums of non-negative terms, as in the module.
                    let phi = |u: f64| b0 * u * (1.0 - 0.5 * u) + 0.5 * b1 * u * u;
                    let dphi = |u: f64| b0 * (1.0 - u) + b1 * u;
                    let w0 = integrate(&|u: f64| (1.0 - u) * dphi(u) * (-phi(u)).exp(), 0.0, 1.0);
                    let w1 = integrate(&|u: f64| u * dphi(u) * (-phi(u)).exp(), 0.0, 1.0);
                    let got = piece_weights(b0, b1);
                    for (value, want) in [(got.0, w0), (got.1, w1)] {
                        let rel = rel_err(value, want);
                        max_rel = max_rel.max(rel);
                        assert!(rel < 1.5e-15, "{kernel}: D={threshold} share {share}: {value} vs {want} ({rel:e})");
                    }
                    let (a0, a1) = split(threshold, share, true);
                    let above = piece_weights(a0, a1);
                    assert!(
                        rel_err(above.0, got.0) < 1e-14 && rel_err(above.1, got.1) < 1e-14,
                        "switch at {threshold}"
                    );
                }
            }
        }
        println!("fast ladder at regime ends: max rel {max_rel:e}");
    }

    #[test]
    fn bunyk_step_matches_numerical_integration() {
        // (C_c, O_c, dz, c_c, c_n, o_c, o_n); the last two cases take O past 1.
        let cases = [
            ([0.0; 3], 0.0, 0.1, [1.0, 0.5, 0.0], [0.0, 0.5, 1.0], 0.3, 0.9),
            ([0.2, 0.1, 0.3], 0.4, 0.5, [0.3, 0.2, 0.9], [0.8, 0.1, 0.4], 1.2, 0.1),
            ([0.1, 0.1, 0.1], 0.7, 2.0, [1.0, 0.2, 0.6], [0.5, 0.9, 0.0], 0.6, 1.4),
            ([0.0; 3], 0.0, 3.0, [1.0, 1.0, 0.0], [1.0, 0.0, 1.0], 1.0, 2.0),
        ];
        for (n, &(c_acc, o_acc, dz, c_c, c_n, o_c, o_n)) in cases.iter().enumerate() {
            let (color, opacity) = bunyk_step(c_acc, o_acc, dz, c_c, c_n, o_c, o_n);
            let o_lin = |z: f64| o_c + (o_n - o_c) * z / dz;
            let big_o = |z: f64| o_acc + integrate(&o_lin, 0.0, z);
            assert!((opacity - big_o(dz)).abs() < 1e-14, "case {n}: O");
            if n >= 2 {
                assert!(opacity > 1.0, "case {n} should pass O = 1");
            }
            for ch in 0..3 {
                // The additive model integrates c (1 - O), which may be negative:
                // integrate the two signed parts separately.
                let c_lin = |z: f64| c_c[ch] + (c_n[ch] - c_c[ch]) * z / dz;
                let plus = integrate(&|z: f64| c_lin(z), 0.0, dz);
                let minus = integrate(&|z: f64| c_lin(z) * big_o(z), 0.0, dz);
                let want = c_acc[ch] + plus - minus;
                assert!((color[ch] - want).abs() < 1e-13, "case {n} ch {ch}: {} vs {want}", color[ch]);
            }
        }
        // With O past 1 the colour decreases along the step, as documented.
        let (c, o) = bunyk_step([0.0; 3], 1.5, 1.0, [1.0; 3], [1.0; 3], 0.5, 0.5);
        assert!(o > 1.5 && c[0] < 0.0);
    }
}
