//! Media that overlap in space: several cells on the same stretch of a ray.
//!
//! Meshes whose pieces overlap (the zones of an overset grid, blocks written with overlap, two meshes
//! placed in one scene) put a ray inside two or more cells at once. There the media are superposed:
//! extinctions add and so do emissions,
//!
//! ```text
//! τ(t) = Σ_k τ_k(t),        c(t) τ(t) = Σ_k c_k(t) τ_k(t),
//! ```
//!
//! which is the emission-absorption model with all the media present, so nothing is approximated by the
//! rule itself (compositing the pieces one after the other, in any order, is not: each would have to be
//! in front of the other). On a stretch where every medium is linear in `t` (between the
//! transfer-function nodes of every cell there), the total extinction is linear and the transmittance is
//! `exp(-D)` exactly as for one medium; the emission `Σ c_k τ_k` is quadratic, and [`superposed`]
//! integrates it against `e^{-φ}` with the 10-point Gauss–Legendre rule on sub-stretches of optical
//! depth at most 1 (the rule the single-medium formulas use up to depth 1, where their relative
//! truncation error is below 2·10⁻¹⁷; one degree more in the integrand keeps it at rounding level).
//! Beyond depth 64 (transmittance below 2·10⁻²⁸) the rest is one last sub-stretch.
//!
//! The renderer ([`crate::render`]) cuts a ray at every end of every segment and at every isosurface
//! where its paths overlap in depth, and hands each stretch covered by two or more cells to
//! [`super::Integrator::add_superposed`].

use super::piece::{non_negative, optical_thickness, PieceLight, GAUSS10};

/// One medium on a stretch of length `L`: extinction per unit length and emitted colour at both ends,
/// linear in between (as in [`super::piece::emission_absorption`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Medium {
    pub tau0: f64,
    pub tau1: f64,
    pub c0: [f64; 3],
    pub c1: [f64; 3],
}

/// Sub-stretches of unit optical depth before the rest is taken as one.
const MAX_UNIT_STRETCHES: usize = 64;
/// Optical thickness at the start beyond which the stretch is opaque at its very front.
const OPAQUE_FRONT: f64 = 1e300;

/// The light and transmittance of a stretch of length `length` where all of `media` are present.
/// Negative or NaN lengths and extinctions count as 0, as in [`super::piece::emission_absorption`].
///
/// ```
/// use tetray::integrate::piece::emission_absorption;
/// use tetray::integrate::superpose::{superposed, Medium};
///
/// // Two media of one colour are one medium with their extinctions added.
/// let c = [0.2, 0.5, 0.9];
/// let a = Medium { tau0: 0.3, tau1: 1.1, c0: c, c1: c };
/// let b = Medium { tau0: 0.7, tau1: 0.2, c0: c, c1: c };
/// let both = superposed(2.0, &[a, b]);
/// let one = emission_absorption(2.0, 1.0, 1.3, c, c);
/// assert!((both.transmittance - one.transmittance).abs() < 1e-15);
/// assert!((0..3).all(|k| (both.color[k] - one.color[k]).abs() < 1e-15));
/// ```
pub fn superposed(length: f64, media: &[Medium]) -> PieceLight {
    let length = non_negative(length);
    let thickness = |tau: f64| optical_thickness(length, non_negative(tau));
    let (mut b0, mut b1) = (0.0f64, 0.0f64);
    for m in media {
        b0 += thickness(m.tau0);
        b1 += thickness(m.tau1);
    }
    let (b0, b1) = (b0.min(f64::MAX), b1.min(f64::MAX));
    // Halves first, so that the sum cannot overflow.
    let depth = 0.5 * b0 + 0.5 * b1;
    let transmittance = (-depth).exp();
    if b0 >= OPAQUE_FRONT {
        // Opaque within 10⁻³⁰⁰ of the start (where the stretches below would be subnormal): the colour at
        // the front, each medium weighted by its extinction there.
        let largest = media.iter().map(|m| thickness(m.tau0)).fold(0.0, f64::max);
        let (mut color, mut weight) = ([0.0; 3], 0.0);
        for m in media {
            let w = thickness(m.tau0) / largest;
            weight += w;
            (0..3).for_each(|k| color[k] += w * m.c0[k]);
        }
        return PieceLight { color: color.map(|c| c / weight), transmittance };
    }
    // The optical depth from the start, φ(u) = b0 (u - u²/2) + b1 u²/2 (all terms non-negative), and where
    // it reaches `y`: the root of b0 u + a u² = y (a = (b1 - b0)/2) in the form that does not cancel.
    let phi = |u: f64| b0 * u * (1.0 - 0.5 * u) + 0.5 * b1 * u * u;
    let a = 0.5 * b1 - 0.5 * b0;
    let reach = |y: f64| {
        // sqrt(b0² + 4 a y), scaled so that nothing overflows.
        let scale = b0.max(2.0 * a.abs().sqrt() * y.sqrt()).max(f64::MIN_POSITIVE);
        let root = scale * ((b0 / scale).powi(2) + 4.0 * (a / scale) * (y / scale)).max(0.0).sqrt();
        (2.0 * y / (b0 + root)).clamp(0.0, 1.0)
    };
    let stretches = if depth <= 1.0 { 1 } else { (depth.ceil() as usize).min(MAX_UNIT_STRETCHES) };
    let mut color = [0.0; 3];
    let mut ua = 0.0;
    for j in 1..=stretches {
        let ub = if j == stretches { 1.0 } else { reach(j as f64).max(ua) };
        let h = ub - ua;
        if !(h > 0.0) {
            continue;
        }
        for (&x, &w) in GAUSS10.nodes.iter().zip(&GAUSS10.weights) {
            let u = ua + h * x;
            let v = 1.0 - u;
            let e = w * h * (-phi(u)).exp();
            if e == 0.0 {
                continue;
            }
            for m in media {
                // Each medium's emission density c_k τ_k L at u, with non-negative terms.
                let b = thickness(m.tau0) * v + thickness(m.tau1) * u;
                for (k, out) in color.iter_mut().enumerate() {
                    *out += (m.c0[k] * v + m.c1[k] * u) * b * e;
                }
            }
        }
        ua = ub;
    }
    PieceLight { color, transmittance }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::piece::emission_absorption;

    fn close(a: PieceLight, b: PieceLight, rel: f64) -> bool {
        let near = |x: f64, y: f64| (x - y).abs() <= rel * x.abs().max(y.abs()) + 1e-300;
        near(a.transmittance, b.transmittance) && (0..3).all(|k| near(a.color[k], b.color[k]))
    }

    /// Depths from nothing to opaque, with rising, falling and flat extinction.
    fn pieces() -> Vec<(f64, f64, f64)> {
        let mut v = Vec::new();
        for &depth in &[0.0, 1e-12, 1e-6, 1e-3, 0.02, 0.2, 0.7, 1.0, 1.5, 3.0, 10.0, 45.0, 200.0, 1e6, 1e200] {
            for &(r0, r1) in &[(1.0, 1.0), (0.0, 2.0), (2.0, 0.0), (0.3, 1.7), (1.9, 0.1)] {
                v.push((1.5, depth * r0 / 1.5, depth * r1 / 1.5));
            }
        }
        v
    }

    #[test]
    fn one_medium_is_the_closed_form() {
        let (c0, c1) = ([0.9, 0.1, 0.4], [0.2, 0.8, 0.4]);
        for (length, tau0, tau1) in pieces() {
            let got = superposed(length, &[Medium { tau0, tau1, c0, c1 }]);
            let want = emission_absorption(length, tau0, tau1, c0, c1);
            assert!(close(got, want, 1e-13), "L={length} tau=({tau0}, {tau1}): {got:?} against {want:?}");
        }
    }

    #[test]
    fn proportional_media_are_one_medium_of_their_mean_colour() {
        // τ_2 = k τ_1 everywhere: the emission Σ c_i τ_i is (c_1 + k c_2)/(1 + k) times the total extinction,
        // a single medium of linear colour, whatever the colours.
        let k = 0.6;
        let (ca0, ca1) = ([1.0, 0.0, 0.3], [0.0, 1.0, 0.3]);
        let (cb0, cb1) = ([0.1, 0.9, 0.9], [0.5, 0.5, 0.0]);
        let mean = |a: [f64; 3], b: [f64; 3]| [0, 1, 2].map(|i| (a[i] + k * b[i]) / (1.0 + k));
        for (length, tau0, tau1) in pieces() {
            let a = Medium { tau0, tau1, c0: ca0, c1: ca1 };
            let b = Medium { tau0: k * tau0, tau1: k * tau1, c0: cb0, c1: cb1 };
            let got = superposed(length, &[a, b]);
            let want = emission_absorption(length, (1.0 + k) * tau0, (1.0 + k) * tau1, mean(ca0, cb0), mean(ca1, cb1));
            assert!(close(got, want, 1e-12), "L={length} tau=({tau0}, {tau1}): {got:?} against {want:?}");
        }
    }

    #[test]
    fn crossing_media_match_fine_quadrature() {
        // One rising and one falling medium of different colours: a composite Simpson rule on 20000
        // intervals of the same integral, with φ in closed form.
        let a = Medium { tau0: 0.0, tau1: 3.0, c0: [1.0, 0.0, 0.0], c1: [1.0, 0.5, 0.0] };
        let b = Medium { tau0: 2.0, tau1: 0.1, c0: [0.0, 0.0, 1.0], c1: [0.0, 1.0, 1.0] };
        for &length in &[0.01, 0.5, 2.0, 7.0] {
            let got = superposed(length, &[a, b]);
            let (b0, b1) = ((a.tau0 + b.tau0) * length, (a.tau1 + b.tau1) * length);
            let n = 20000;
            let mut want = [0.0; 3];
            for i in 0..=n {
                let u = i as f64 / n as f64;
                let w = if i == 0 || i == n {
                    1.0
                } else if i % 2 == 1 {
                    4.0
                } else {
                    2.0
                } / (3.0 * n as f64);
                let e = (-(b0 * (u - 0.5 * u * u) + 0.5 * b1 * u * u)).exp();
                for m in [a, b] {
                    let tau = (m.tau0 * (1.0 - u) + m.tau1 * u) * length;
                    for k in 0..3 {
                        want[k] += w * (m.c0[k] * (1.0 - u) + m.c1[k] * u) * tau * e;
                    }
                }
            }
            for k in 0..3 {
                assert!((got.color[k] - want[k]).abs() < 1e-12, "L={length} channel {k}: {got:?} against {want:?}");
            }
            assert!((got.transmittance - (-(0.5 * b0 + 0.5 * b1)).exp()).abs() < 1e-16);
        }
    }

    #[test]
    fn clear_and_degenerate_media_emit_nothing() {
        let c = [1.0; 3];
        for got in [
            superposed(2.0, &[]),
            superposed(2.0, &[Medium { tau0: 0.0, tau1: 0.0, c0: c, c1: c }; 3]),
            superposed(-1.0, &[Medium { tau0: 1.0, tau1: 1.0, c0: c, c1: c }; 2]),
            superposed(f64::NAN, &[Medium { tau0: f64::NAN, tau1: -3.0, c0: c, c1: c }; 2]),
        ] {
            assert_eq!(got, PieceLight { color: [0.0; 3], transmittance: 1.0 });
        }
        // Infinite extinction is opaque, and shows the colour at the front.
        let got = superposed(1.0, &[Medium { tau0: f64::INFINITY, tau1: 1.0, c0: [0.5; 3], c1: [0.0; 3] }; 2]);
        assert_eq!(got.transmittance, 0.0);
        assert!((0..3).all(|k| (got.color[k] - 0.5).abs() < 1e-12), "{got:?}");
    }
}
