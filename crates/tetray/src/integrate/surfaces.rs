//! What rays meet besides the volume: isosurfaces, clipping planes, and gradient lighting.
//!
//! * **Isosurfaces.** The scalar is linear along each segment, so a segment whose end values straddle an
//!   iso-value crosses it exactly once, at `t = t_in + (v - s_in) / (s_out - s_in) · (t_out - t_in)`. The
//!   segment is split there, the volume integrated on each side, and the surface composited in between,
//!   so surfaces and volume are in exact depth order. A segment counts a crossing when the iso-value lies in
//!   `(s_in, s_out]` or `[s_out, s_in)`: a surface through a shared face is counted once.
//! * **Normals** ([`Normals`]). With `Smooth` (the default, for point data) the normal at a point of a
//!   cell is the linear (barycentric) interpolation of the four point gradients of
//!   [`crate::gradients`], as ParaView's contour normals are: isosurfaces and shading vary smoothly
//!   across cells. With `Flat` it is the cell's own constant gradient (a linear scalar has one per cell),
//!   and every cell shows as a facet. A zero or undefined normal leaves the surface unlit.
//! * **Lighting.** The light is a headlight along the view direction, two-sided (`|n · l|`), with
//!   ambient, diffuse and Blinn-Phong specular terms ([`Lighting`]). An isosurface is lit with the normal
//!   at its crossing. The volume (`--shade`) is lit, for the exact integral to apply, as the rule of
//!   [`crate::integrate::SegmentLit`] says: the lighting factors are evaluated with the normal where the
//!   ray enters and leaves the cell (or the part of it that clipping keeps) and are linear in between.
//! * **Clipping planes** cut the rays, not the cells: each ray keeps the part of itself on the kept side of
//!   every plane, so the cut shows the field at the cut.

use super::{Lit, PixelLight};
use crate::walk::Segment;

/// One isosurface: where the scalar equals `value` (data units), drawn with colour `rgb` and opacity
/// `opacity` in [0, 1] (the fraction of light it stops).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Isosurface {
    pub value: f64,
    pub rgb: [f64; 3],
    pub opacity: f64,
}

/// A clipping plane in world coordinates: the half-space `normal · (x - point) >= 0` is kept.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClipPlane {
    pub point: [f64; 3],
    pub normal: [f64; 3],
}

/// Which normals lighting uses (point data; cell data has no gradient inside a cell and stays unlit).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Normals {
    /// Point gradients (the volume-weighted average of the cells around each point) interpolated
    /// linearly inside each cell.
    #[default]
    Smooth,
    /// Each cell's constant gradient: faceted surfaces.
    Flat,
}

/// Headlight material: `c' = c (ambient + diffuse |n·l|) + specular |n·l|^shininess`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    pub ambient: f64,
    pub diffuse: f64,
    pub specular: f64,
    pub shininess: f64,
}

impl Default for Lighting {
    fn default() -> Self {
        Lighting { ambient: 0.3, diffuse: 0.7, specular: 0.2, shininess: 20.0 }
    }
}

impl Lighting {
    /// The lighting of a surface with normal direction `gradient` (view space; the light looks along +z).
    /// A zero gradient has no direction: it is left unlit.
    pub fn lit(&self, gradient: Option<[f64; 3]>) -> Lit {
        let Some(g) = gradient else { return Lit::NONE };
        let norm = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        if !(norm > 0.0) || !norm.is_finite() {
            return Lit::NONE;
        }
        let cos = (g[2] / norm).abs();
        Lit { scale: self.ambient + self.diffuse * cos, offset: self.specular * cos.powf(self.shininess) }
    }
}

/// The gradient of the linear function with values `s` at the tetrahedron `p`, or `None` for a flat cell
/// (or a gradient too large to be finite, which lighting leaves unlit either way).
pub fn cell_gradient(p: [[f64; 3]; 4], s: [f64; 4]) -> Option<[f64; 3]> {
    crate::gradients::gradient_and_det(p, s).map(|(g, _)| g)
}

/// The isosurface crossings of a segment, in ray order: `(t, index into isos)`.
pub fn iso_crossings(seg: &Segment, isos: &[Isosurface], out: &mut Vec<(f64, usize)>) {
    out.clear();
    let (a, b) = (seg.s_in, seg.s_out);
    if a == b {
        return;
    }
    for (k, iso) in isos.iter().enumerate() {
        let v = iso.value;
        if (a < v && v <= b) || (b <= v && v < a) {
            let w = (v - a) / (b - a);
            out.push((seg.t_in + w * (seg.t_out - seg.t_in), k));
        }
    }
    out.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
}

/// The part `[t0, t1]` of a segment, with its scalars interpolated (linear along the segment).
pub fn sub_segment(seg: &Segment, t0: f64, t1: f64) -> Segment {
    let length = seg.t_out - seg.t_in;
    let at = |t: f64| {
        if length > 0.0 {
            seg.s_in + (t - seg.t_in) / length * (seg.s_out - seg.s_in)
        } else {
            seg.s_in
        }
    };
    Segment { t_in: t0, t_out: t1, s_in: at(t0), s_out: at(t1), cell: seg.cell }
}

/// Composites a surface of colour `rgb` and opacity `opacity` behind what `light` holds.
pub fn composite_surface(light: &mut PixelLight, rgb: [f64; 3], opacity: f64) {
    let t = 1.0 - light.opacity;
    for k in 0..3 {
        light.color[k] += t * opacity * rgb[k];
    }
    light.opacity = 1.0 - t * (1.0 - opacity);
}

/// The interval of distances `[lo, hi]` a ray keeps after clipping by `planes` (given in view space), for a
/// ray from `origin` along the unit `direction` (view space). Empty when `lo > hi`.
pub fn clip_interval(planes: &[ClipPlane], origin: [f64; 3], direction: [f64; 3]) -> (f64, f64) {
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for plane in planes {
        let nu = dot(plane.normal, direction);
        let offset = [0, 1, 2].map(|k| origin[k] - plane.point[k]);
        let no = dot(plane.normal, offset);
        if nu > 0.0 {
            lo = lo.max(-no / nu);
        } else if nu < 0.0 {
            hi = hi.min(-no / nu);
        } else if no < 0.0 {
            return (f64::INFINITY, f64::NEG_INFINITY);
        }
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_of_a_linear_field_is_exact() {
        let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.3, 0.1, 1.5]];
        let f = |q: [f64; 3]| 2.0 * q[0] - 3.0 * q[1] + 0.5 * q[2] + 7.0;
        let g = cell_gradient(p, p.map(f)).unwrap();
        for (a, b) in g.iter().zip([2.0, -3.0, 0.5]) {
            assert!((a - b).abs() < 1e-14, "{g:?}");
        }
        assert!(cell_gradient([[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [0.0; 4]).is_none());
    }

    #[test]
    fn crossings_are_ordered_and_counted_once_per_shared_face() {
        let isos = [
            Isosurface { value: 0.5, rgb: [1.0; 3], opacity: 0.5 },
            Isosurface { value: 0.2, rgb: [1.0; 3], opacity: 0.5 },
        ];
        let seg = Segment { t_in: 1.0, t_out: 2.0, s_in: 0.0, s_out: 1.0, cell: 0 };
        let mut out = Vec::new();
        iso_crossings(&seg, &isos, &mut out);
        assert_eq!(out, vec![(1.2, 1), (1.5, 0)]);
        // Ending exactly on the value counts; starting on it does not.
        let a = Segment { t_in: 0.0, t_out: 1.0, s_in: 0.0, s_out: 0.5, cell: 0 };
        let b = Segment { t_in: 1.0, t_out: 2.0, s_in: 0.5, s_out: 1.0, cell: 1 };
        iso_crossings(&a, &isos[..1], &mut out);
        assert_eq!(out.len(), 1);
        iso_crossings(&b, &isos[..1], &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn clip_interval_keeps_the_positive_side() {
        let planes = [ClipPlane { point: [0.0, 0.0, 2.0], normal: [0.0, 0.0, 1.0] }];
        assert_eq!(clip_interval(&planes, [0.0; 3], [0.0, 0.0, 1.0]), (2.0, f64::INFINITY));
        let (lo, hi) = clip_interval(&planes, [0.0; 3], [1.0, 0.0, 0.0]);
        assert!(lo > hi, "a ray in the plane's parallel below it is cut away");
    }
}
