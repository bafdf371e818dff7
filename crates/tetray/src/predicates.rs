//! Exact, tie-free edge tests between a ray and a mesh edge (the paper's section 2.6, made robust).
//!
//! Everything the walk decides rests on one quantity per (ray, edge): the *side* of the oriented edge
//! `a -> b` as seen along the ray, the permuted inner product of their Plücker coordinates. In view space
//! (rays along +z) it is, for an orthographic ray through `q = (x, y)`,
//! `orient2d(a.xy, b.xy, q)`, and for a perspective ray from the eye at the origin with direction `d`,
//! `det[a, b, d]`. A ray crosses triangle `(p0, p1, p2)` exactly when its three edge sides
//! `side(p0,p1), side(p1,p2), side(p2,p0)` have one sign, and the sides are then the (unnormalised)
//! barycentric weights of the crossing point: `p2`'s weight is `side(p0, p1)` and so on.
//!
//! Watertightness comes from three rules:
//! 1. Two cells sharing an edge must agree on its side. The careful path ([`ViewRay::side`], used through
//!    `frame::edge_side`) orients each edge from its lower to its higher vertex id and negates for the
//!    other direction, so even the values agree (REFERENCES.md); the fast path ([`ViewRay::fan_sides`])
//!    evaluates another formula, and agrees in sign because every sign it returns is the exact one.
//! 2. The sign is exact: a floating-point filter (Shewchuk's error bounds per edge, or for the fast path
//!    a bound computed once per frame from the largest view coordinate) and, when it cannot decide,
//!    Shewchuk's adaptive exact predicates (the `robust` crate).
//! 3. An exact zero (the ray meets the edge's line) is broken by Simulation of Simplicity: the ray is moved
//!    symbolically by `(ε, ε²)` in view x and y. The sign of each side is then that of the first non-zero
//!    coefficient of the perturbation, each an exact 2x2 determinant. Because the perturbed ray is a real
//!    line, every cell it meets has exactly two crossed faces, so the walk can never miss an exit or
//!    choose two. The only edges whose side stays zero are those lying along the ray's direction
//!    (parallel to it in orthographic views, pointing at the eye in perspective); every face containing
//!    such an edge is seen edge-on, and no perturbed ray crosses it.

use robust::Coord;

const EPS: f64 = f64::EPSILON * 0.5;
/// Shewchuk's `ccwerrboundA`.
pub(crate) const ORIENT2D_BOUND: f64 = (3.0 + 16.0 * EPS) * EPS;
/// Shewchuk's `o3derrboundA`.
const ORIENT3D_BOUND: f64 = (7.0 + 56.0 * EPS) * EPS;

/// The side of one oriented edge for one ray: its value (a barycentric weight; exact in sign) and its
/// symbolic sign after tie-breaking (`0` only for edges along the ray).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Side {
    pub value: f64,
    pub sign: i8,
}

impl std::ops::Neg for Side {
    type Output = Side;
    #[inline]
    fn neg(self) -> Side {
        Side { value: -self.value, sign: -self.sign }
    }
}

/// Counts of how often a ray needed more than the floating-point filter.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PredicateCounts {
    /// Sides whose sign needed exact arithmetic.
    pub exact: u32,
    /// Sides that were exactly zero and took the symbolic tie rule (the ray meets the edge's line; edges
    /// parallel to the ray, zero for every ray, are not counted).
    pub ties: u32,
}

/// A ray in view space, with its edge test.
pub trait ViewRay: Copy + Send + Sync {
    /// The side of the oriented edge `a -> b`, with ties broken symbolically.
    fn side(&self, a: [f64; 3], b: [f64; 3], counts: &mut PredicateCounts) -> Side;
    /// Distance along the ray (world units) of the point on it at view depth `z`.
    fn distance_at_depth(&self, z: f64) -> f64;
    /// Whether the ray's crossing of the crossed triangle `(a, b, c)`, whose three sides have the
    /// symbolic sign `sign`, lies ahead of the ray's start. Exact: rounding of the crossing's distance
    /// never decides it. A triangle whose plane holds the start is never ahead.
    fn ahead(&self, a: [f64; 3], b: [f64; 3], c: [f64; 3], sign: i8) -> bool;
    /// Where the ray starts: 0 at the eye, or minus infinity for an orthographic line.
    fn start(&self) -> f64;
    /// The side values of the three edges `apex -> v[k]` (the walk's only new edges per cell), by a
    /// cheaper formula and filter than [`ViewRay::side`], or `None` when that filter cannot certify all
    /// three signs (the caller then uses [`ViewRay::side`]). Every value returned is non-zero with the
    /// exact sign ([`certain`] makes it a [`Side`]), so the fast and the careful paths always agree; the
    /// values may differ from [`ViewRay::side`]'s by rounding.
    fn fan_sides(&self, apex: [f64; 3], v: [[f64; 3]; 3]) -> Option<[f64; 3]>;
}

/// A side whose value's sign is known to be exact and non-zero.
#[inline]
pub fn certain(value: f64) -> Side {
    Side { value, sign: if value > 0.0 { 1 } else { -1 } }
}

#[inline]
fn sign_of(x: f64) -> i8 {
    if x > 0.0 {
        1
    } else if x < 0.0 {
        -1
    } else {
        0
    }
}

/// Exact sign of `p*q - r*s` (a 2x2 determinant), via `robust::orient2d` with one point at the origin.
#[inline]
fn det2_sign(p: f64, q: f64, r: f64, s: f64) -> i8 {
    // orient2d(A, B, 0) = A.x * B.y - A.y * B.x with A = (p, r), B = (s, q).
    sign_of(robust::orient2d(Coord { x: p, y: r }, Coord { x: s, y: q }, Coord { x: 0.0, y: 0.0 }))
}

/// An orthographic ray through `(x, y)` in view space, along +z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrthoRay {
    pub x: f64,
    pub y: f64,
}

impl ViewRay for OrthoRay {
    #[inline]
    fn side(&self, a: [f64; 3], b: [f64; 3], counts: &mut PredicateCounts) -> Side {
        let (ax, ay, bx, by) = (a[0] - self.x, a[1] - self.y, b[0] - self.x, b[1] - self.y);
        let (l, r) = (ax * by, ay * bx);
        let det = l - r;
        let bound = ORIENT2D_BOUND * (l.abs() + r.abs());
        if det > bound || -det > bound {
            return Side { value: det, sign: sign_of(det) };
        }
        counts.exact += 1;
        let exact =
            robust::orient2d(Coord { x: a[0], y: a[1] }, Coord { x: b[0], y: b[1] }, Coord { x: self.x, y: self.y });
        if exact != 0.0 {
            return Side { value: exact, sign: sign_of(exact) };
        }
        // d/dx of the side is a.y - b.y, d/dy is b.x - a.x: signs of differences are exact in floating point.
        let sign = match sign_of(a[1] - b[1]) {
            0 => sign_of(b[0] - a[0]),
            s => s,
        };
        // An edge parallel to the ray is zero for every ray (its faces are edge-on); that is not a tie.
        counts.ties += (sign != 0) as u32;
        Side { value: 0.0, sign }
    }
    #[inline]
    fn distance_at_depth(&self, z: f64) -> f64 {
        z
    }
    #[inline]
    fn ahead(&self, _a: [f64; 3], _b: [f64; 3], _c: [f64; 3], _sign: i8) -> bool {
        // Orthographic rays are whole lines.
        true
    }
    #[inline]
    fn start(&self) -> f64 {
        f64::NEG_INFINITY
    }
    #[inline]
    fn fan_sides(&self, apex: [f64; 3], v: [[f64; 3]; 3]) -> Option<[f64; 3]> {
        // The same formula and filter as `side`, with the apex's translation shared by the three edges.
        let (ax, ay) = (apex[0] - self.x, apex[1] - self.y);
        let mut out = [0.0; 3];
        let mut ok = true;
        for (o, p) in out.iter_mut().zip(v) {
            let (l, r) = (ax * (p[1] - self.y), ay * (p[0] - self.x));
            let det = l - r;
            ok &= det.abs() > ORIENT2D_BOUND * (l.abs() + r.abs());
            *o = det;
        }
        ok.then_some(out)
    }
}

/// A perspective ray from the eye (the view-space origin) along `d = (x, y, 1)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PerspectiveRay {
    pub x: f64,
    pub y: f64,
    /// `|d|`, to turn the view depth of a point on the ray into a distance.
    pub length: f64,
    /// Error bound of [`ViewRay::fan_sides`]'s formula for points within the frame's coordinate bound
    /// (see [`PerspectiveRay::with_point_bound`]); infinite (the fast filter never decides) until set.
    pub fan_bound: f64,
}

/// Relative error bound of `(d × a) · b` evaluated in floating point (no fused operations), against the
/// sum of the six products' magnitudes: `γ2 + γ3 + γ2 γ3 < 5.01 u` with `u = 2^-53`, rounded up well.
const FAN_RELATIVE_BOUND: f64 = 6.0 * EPS;

impl PerspectiveRay {
    pub fn new(x: f64, y: f64) -> Self {
        PerspectiveRay { x, y, length: (x * x + y * y + 1.0).sqrt(), fan_bound: f64::INFINITY }
    }

    /// Enables the fast fan filter for points whose view coordinates are all at most `max_abs` in
    /// magnitude. The six products of `(d × a) · b` are each at most `max(1, |x|, |y|) · max_abs²`, which
    /// bounds the rounding error of the whole expression (plus a margin for underflow) once per frame,
    /// instead of per edge as [`ViewRay::side`] does.
    pub fn with_point_bound(mut self, max_abs: f64) -> Self {
        let d = self.x.abs().max(self.y.abs()).max(1.0);
        let bound = FAN_RELATIVE_BOUND * 6.0 * d * max_abs * max_abs;
        // Below ~1e-290 products may be subnormal and the relative analysis fails: keep the slow path.
        self.fan_bound = if bound.is_finite() { bound.max(1e-290) } else { f64::INFINITY };
        self
    }
}

impl ViewRay for PerspectiveRay {
    #[inline]
    fn side(&self, a: [f64; 3], b: [f64; 3], counts: &mut PredicateCounts) -> Side {
        // det[a, b, d] = d · (a × b)
        let cx = a[1] * b[2] - a[2] * b[1];
        let cy = a[2] * b[0] - a[0] * b[2];
        let cz = a[0] * b[1] - a[1] * b[0];
        let det = self.x * cx + self.y * cy + cz;
        let permanent = self.x.abs() * ((a[1] * b[2]).abs() + (a[2] * b[1]).abs())
            + self.y.abs() * ((a[2] * b[0]).abs() + (a[0] * b[2]).abs())
            + (a[0] * b[1]).abs()
            + (a[1] * b[0]).abs();
        let bound = ORIENT3D_BOUND * permanent;
        if det > bound || -det > bound {
            return Side { value: det, sign: sign_of(det) };
        }
        counts.exact += 1;
        let exact = robust::orient3d(
            robust::Coord3D { x: a[0], y: a[1], z: a[2] },
            robust::Coord3D { x: b[0], y: b[1], z: b[2] },
            robust::Coord3D { x: self.x, y: self.y, z: 1.0 },
            robust::Coord3D { x: 0.0, y: 0.0, z: 0.0 },
        );
        if exact != 0.0 {
            return Side { value: exact, sign: sign_of(exact) };
        }
        // Perturb d by (ε, ε², 0): the coefficients are (a × b).x and (a × b).y.
        let sign = match det2_sign(a[1], b[2], a[2], b[1]) {
            0 => det2_sign(a[2], b[0], a[0], b[2]),
            s => s,
        };
        // An edge pointing at the eye is zero for every ray (its faces are edge-on); that is not a tie.
        counts.ties += (sign != 0) as u32;
        Side { value: 0.0, sign }
    }
    #[inline]
    fn distance_at_depth(&self, z: f64) -> f64 {
        z * self.length
    }
    #[inline]
    fn ahead(&self, a: [f64; 3], b: [f64; 3], c: [f64; 3], sign: i8) -> bool {
        // The crossing is s·d with s = λ_c det[a, b, c] / det[a, b, d] and λ_c > 0, so s > 0 exactly when
        // det[a, b, c] (the eye's side of the plane) has the sign of the sides.
        let coord = |p: [f64; 3]| robust::Coord3D { x: p[0], y: p[1], z: p[2] };
        let plane = robust::orient3d(coord(a), coord(b), coord(c), coord([0.0; 3]));
        plane != 0.0 && (plane > 0.0) == (sign > 0)
    }
    #[inline]
    fn start(&self) -> f64 {
        0.0
    }
    #[inline]
    fn fan_sides(&self, apex: [f64; 3], v: [[f64; 3]; 3]) -> Option<[f64; 3]> {
        // det[a, b, d] = b · (d × a): one cross product per apex instead of one per edge, and a bound
        // that is a per-frame constant instead of a per-edge permanent.
        let m = [self.y * apex[2] - apex[1], apex[0] - self.x * apex[2], self.x * apex[1] - self.y * apex[0]];
        let values = v.map(|p| m[0] * p[0] + m[1] * p[1] + m[2] * p[2]);
        let ok = values.iter().fold(true, |ok, s| ok & (s.abs() > self.fan_bound));
        ok.then_some(values)
    }
}

/// Whether a triangle with edge sides `(s01, s12, s20)` is crossed by the ray.
#[inline]
pub fn crosses(s01: Side, s12: Side, s20: Side) -> bool {
    s01.sign != 0 && s01.sign == s12.sign && s12.sign == s20.sign
}

/// The crossing point of a crossed triangle, as normalised barycentric weights of `(p0, p1, p2)`.
/// Returns `None` when all three weights are zero (a ray lying in the triangle's plane, crossing it only
/// symbolically); the caller then treats the crossing as a point it already knows.
#[inline]
pub fn barycentric(s01: Side, s12: Side, s20: Side) -> Option<[f64; 3]> {
    let sum = s01.value + s12.value + s20.value;
    // Zero, infinite or NaN (written so that it compiles to two float compares).
    if !(sum.abs() > 0.0 && sum.abs() < f64::INFINITY) {
        return None;
    }
    Some([s12.value / sum, s20.value / sum, s01.value / sum])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ortho_side_is_antisymmetric_and_exact_on_ties() {
        let mut c = PredicateCounts::default();
        let ray = OrthoRay { x: 0.5, y: 0.5 };
        let (a, b) = ([0.0, 0.0, 0.0], [1.0, 1.0, 0.0]);
        let s = ray.side(a, b, &mut c);
        assert_eq!(s.value, 0.0);
        assert_eq!(c.ties, 1);
        let t = ray.side(b, a, &mut c);
        assert_eq!(s.sign, -t.sign);
        assert_ne!(s.sign, 0);
    }

    #[test]
    fn a_ray_through_a_shared_vertex_crosses_exactly_one_triangle_of_a_fan() {
        // Six triangles around the vertex at the origin; the ray passes exactly through it.
        let mut c = PredicateCounts::default();
        let centre = [0.0, 0.0, 0.0];
        let ring: Vec<[f64; 3]> = (0..6)
            .map(|k| {
                let a = k as f64 * std::f64::consts::PI / 3.0;
                [a.cos(), a.sin(), 0.0]
            })
            .collect();
        for ray in [OrthoRay { x: 0.0, y: 0.0 }] {
            let mut crossed = 0;
            for k in 0..6 {
                let (p1, p2) = (ring[k], ring[(k + 1) % 6]);
                // Vertex ids: centre 0, ring 1..=6; orient each edge from the lower id.
                let ids = [0usize, k + 1, (k + 1) % 6 + 1];
                let pts = [centre, p1, p2];
                let side = |i: usize, j: usize, c: &mut PredicateCounts| {
                    if ids[i] < ids[j] {
                        ray.side(pts[i], pts[j], c)
                    } else {
                        -ray.side(pts[j], pts[i], c)
                    }
                };
                if crosses(side(0, 1, &mut c), side(1, 2, &mut c), side(2, 0, &mut c)) {
                    crossed += 1;
                }
            }
            assert_eq!(crossed, 1);
        }
    }

    #[test]
    fn perspective_side_matches_the_determinant() {
        let mut c = PredicateCounts::default();
        let ray = PerspectiveRay::new(0.1, -0.2);
        let (a, b) = ([1.0, 2.0, 3.0], [-1.0, 0.5, 4.0]);
        let s = ray.side(a, b, &mut c);
        let d = [0.1, -0.2, 1.0];
        let expected = d[0] * (a[1] * b[2] - a[2] * b[1])
            + d[1] * (a[2] * b[0] - a[0] * b[2])
            + d[2] * (a[0] * b[1] - a[1] * b[0]);
        assert!((s.value - expected).abs() < 1e-12);
        // An edge through the ray: a and b both on the ray's line.
        let ray = PerspectiveRay::new(0.0, 0.0);
        let s = ray.side([0.0, 1.0, 1.0], [0.0, -1.0, 1.0], &mut c);
        assert_eq!(s.value, 0.0);
        assert_ne!(s.sign, 0);
        // An edge pointing at the eye stays zero.
        let s = ray.side([0.3, 0.2, 1.0], [0.6, 0.4, 2.0], &mut c);
        assert_eq!(s.sign, 0);
    }

    /// A small deterministic generator (xorshift), so the test needs no dependency.
    fn rng(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn fan_sides_agree_with_the_careful_side_wherever_they_decide() {
        // Generic and near-degenerate fans (the third point on the plane through the ray and the apex, or
        // on the ray itself, perturbed by a few ulps): every sign the fast filter certifies must be the
        // exact one, and where it cannot certify it must say so.
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut decided = 0;
        let mut undecided = 0;
        for case in 0..20000 {
            let r = |s: &mut u64| 2.0 * rng(s) - 1.0;
            let (x, y) = (0.4 * r(&mut state), 0.4 * r(&mut state));
            let point = |s: &mut u64| [10.0 * r(s), 10.0 * r(s), 20.0 + 10.0 * r(s)];
            let apex = point(&mut state);
            let mut v = [point(&mut state), point(&mut state), point(&mut state)];
            if case % 2 == 1 {
                // v[2] = apex + λ d (+ a tiny nudge): the edge apex -> v[2] meets the ray's line or nearly.
                let lambda = 5.0 * r(&mut state);
                let nudge = [0.0, 1e-15, -3e-16][case % 3];
                v[2] = [apex[0] + lambda * x + nudge, apex[1] + lambda * y, apex[2] + lambda];
            }
            let bound = 45.0;
            let ray = PerspectiveRay::new(x, y).with_point_bound(bound);
            let mut counts = PredicateCounts::default();
            let careful = v.map(|p| ray.side(apex, p, &mut counts));
            match ray.fan_sides(apex, v) {
                Some(fast) => {
                    decided += 1;
                    let fast = fast.map(certain);
                    for k in 0..3 {
                        assert_eq!(fast[k].sign, careful[k].sign, "case {case}, edge {k}");
                        let scale = careful[k].value.abs().max(1e-300);
                        assert!((fast[k].value - careful[k].value).abs() <= 1e-9 * scale + 1e-12, "case {case}");
                    }
                }
                None => {
                    undecided += 1;
                    assert!(careful.iter().any(|c| c.value.abs() <= ray.fan_bound), "case {case} refused needlessly");
                }
            }
            // Orthographic fans use the same filter as `side`: same signs whenever they decide.
            let ortho = OrthoRay { x: 10.0 * x, y: 10.0 * y };
            if let Some(fast) = ortho.fan_sides(apex, v) {
                let fast = fast.map(certain);
                for k in 0..3 {
                    assert_eq!(fast[k].sign, ortho.side(apex, v[k], &mut counts).sign, "ortho case {case}");
                }
            }
        }
        assert!(decided >= 9000 && undecided >= 1000, "decided {decided}, undecided {undecided}");
        // An unbounded ray never takes the fast path.
        let ray = PerspectiveRay::new(0.1, 0.2);
        assert!(ray.fan_sides([1.0, 2.0, 30.0], [[3.0, 1.0, 25.0], [0.0, 1.0, 40.0], [2.0, -1.0, 35.0]]).is_none());
    }
}
