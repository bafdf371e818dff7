//! Point gradients for smooth shading: the gradient of a point field at each point, as the
//! volume-weighted average of the constant gradients of the cells around it.
//!
//! A linear scalar has one gradient per tetrahedron, so normals taken from it are constant per cell and
//! isosurfaces look faceted. Averaging the cell gradients at each point, weighted by cell volume, and
//! interpolating the four point gradients linearly (barycentrically) inside each cell gives normals
//! that vary continuously across cells, as ParaView's contour normals do. The gradient of a point field
//! is a property of the mesh and the field, not of the view: [`crate::Scene`] computes it once per field
//! when a frame first needs it ([`crate::Scene::point_gradients`]) and keeps it; frames rotate the
//! interpolated normal into view space, which lighting needs anyway.
//!
//! **Precision.** Gradients are stored as `f32`, 12 bytes per point, divided by the largest point
//! gradient's length (a common factor, which no normal direction depends on) so that no field or mesh
//! scale can overflow them. Each component is then within `2^-24` of its `f64` value relative to its
//! point's gradient length, so an interpolated normal `n = Σ λ_i g_i` is off by at most
//! `2^-24 Σ λ_i |g_i|`, and its direction by at most `6e-8 · Σ λ_i |g_i| / |n|` radians. Points whose
//! gradient is below `1e-38` of the largest one keep no direction (they read as zero).
//!
//! Cells that carry no gradient (flat cells, or a NaN scalar at a vertex) take no part in the average;
//! a point without any other cell has a zero gradient, which leaves a surface there unlit.
//!
//! ```
//! use tetray::gradients::PointGradients;
//! use tetray::Mesh;
//!
//! // One tetrahedron and the linear field s = 2x - y: every point's gradient is (2, -1, 0).
//! let points = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
//! let mesh = Mesh::new(points.clone(), vec![[0, 1, 2, 3]]).unwrap();
//! let values: Vec<f64> = points.iter().map(|p| 2.0 * p[0] - p[1]).collect();
//! let gradients = PointGradients::compute(&mesh, &values);
//! let g = gradients.at(3);
//! assert!((g[0] / g[1] + 2.0).abs() < 1e-6 && g[2] == 0.0); // the direction (2, -1, 0), up to scale
//! ```

use crate::mesh::Mesh;
use rayon::prelude::*;

/// Cells per parallel batch: the per-cell gradients of one batch are computed in parallel, then added
/// to their points in cell order, so the sums (and the images) do not depend on the thread count.
const BATCH: usize = 1 << 16;

/// The gradient of a point field at every point of a mesh, up to a common positive factor (see the
/// module's precision note).
#[derive(Clone, Debug, PartialEq)]
pub struct PointGradients {
    gradients: Vec<[f32; 3]>,
}

impl PointGradients {
    /// The volume-weighted average of the cell gradients around each point of `mesh`, for the point
    /// field `values` (one per point).
    ///
    /// # Panics
    /// When `values` does not have one value per point (a caller's bug: fields are checked on entry).
    pub fn compute(mesh: &Mesh, values: &[f64]) -> PointGradients {
        PointGradients::from_sums(&PointGradients::sums(mesh, values))
    }

    /// The sums the average is made of, per point: `Σ w g` (three components) and `Σ w` over the cells
    /// around it, `w` the cell's volume (times 6). Sums of the cells of several meshes that share points
    /// (the parts of a partitioned mesh) add up to the whole mesh's, up to rounding.
    ///
    /// # Panics
    /// When `values` does not have one value per point.
    pub fn sums(mesh: &Mesh, values: &[f64]) -> Vec<[f64; 4]> {
        assert_eq!(values.len(), mesh.points().len(), "a point field has one value per point");
        let points = mesh.points();
        // Per point: Σ |6V| g and Σ |6V| (the 6 cancels).
        let mut sums = vec![[0.0f64; 4]; points.len()];
        let mut batch: Vec<Option<([f64; 3], f64)>> = Vec::with_capacity(BATCH.min(mesh.tets().len()));
        for (first, tets) in mesh.tets().chunks(BATCH).enumerate().map(|(i, t)| (i * BATCH, t)) {
            tets.par_iter()
                .map(|tet| {
                    let (gradient, det) =
                        gradient_and_det(tet.map(|v| points[v as usize]), tet.map(|v| values[v as usize]))?;
                    let weight = det.abs();
                    Some((gradient.map(|g| g * weight), weight))
                })
                .collect_into_vec(&mut batch);
            for (offset, cell) in batch.iter().enumerate() {
                let Some((weighted, weight)) = cell else { continue };
                for &v in &mesh.tets()[first + offset] {
                    let sum = &mut sums[v as usize];
                    sum[0] += weighted[0];
                    sum[1] += weighted[1];
                    sum[2] += weighted[2];
                    sum[3] += weight;
                }
            }
        }
        sums
    }

    /// The gradients of the per-point sums of [`PointGradients::sums`].
    pub fn from_sums(sums: &[[f64; 4]]) -> PointGradients {
        let averages: Vec<[f64; 3]> = sums
            .par_iter()
            .map(|s| if s[3] > 0.0 { [s[0] / s[3], s[1] / s[3], s[2] / s[3]] } else { [0.0; 3] })
            .collect();
        let largest = averages.par_iter().map(|g| length(*g)).filter(|l| l.is_finite()).reduce(|| 0.0, f64::max);
        let gradients = averages
            .par_iter()
            .map(|g| if largest > 0.0 && length(*g).is_finite() { g.map(|c| (c / largest) as f32) } else { [0.0; 3] })
            .collect();
        PointGradients { gradients }
    }

    /// The gradient at point `point` (world space, scaled by the common factor).
    #[inline]
    pub fn at(&self, point: u32) -> [f32; 3] {
        self.gradients[point as usize]
    }

    /// One gradient per point.
    pub fn as_slice(&self) -> &[[f32; 3]] {
        &self.gradients
    }

    /// Bytes held: 12 per point.
    pub fn memory_bytes(&self) -> usize {
        self.gradients.len() * std::mem::size_of::<[f32; 3]>()
    }
}

fn length(g: [f64; 3]) -> f64 {
    (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt()
}

/// The gradient of the linear function with values `s` at the tetrahedron `p`, and six times the
/// tetrahedron's signed volume; `None` for a flat cell or a non-finite gradient.
pub(crate) fn gradient_and_det(p: [[f64; 3]; 4], s: [f64; 4]) -> Option<([f64; 3], f64)> {
    let e = [1, 2, 3].map(|i| [p[i][0] - p[0][0], p[i][1] - p[0][1], p[i][2] - p[0][2]]);
    let ds = [s[1] - s[0], s[2] - s[0], s[3] - s[0]];
    let cross =
        |a: [f64; 3], b: [f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    // Solving e_i · g = ds_i by Cramer's rule: g = (ds0 e1×e2 + ds1 e2×e0 + ds2 e0×e1) / det.
    let (c12, c20, c01) = (cross(e[1], e[2]), cross(e[2], e[0]), cross(e[0], e[1]));
    let det = e[0][0] * c12[0] + e[0][1] * c12[1] + e[0][2] * c12[2];
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let g = [0, 1, 2].map(|k| (ds[0] * c12[k] + ds[1] * c20[k] + ds[2] * c01[k]) / det);
    g.iter().all(|c| c.is_finite()).then_some((g, det))
}

/// Barycentric coordinates in one tetrahedron, prepared once per cell: `λ(x)` for any point `x`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Barycentric {
    origin: [f64; 3],
    /// The rows of the inverse of `[p1 - p0, p2 - p0, p3 - p0]`: `λ_k = rows[k-1] · (x - p0)`.
    rows: [[f64; 3]; 3],
}

impl Barycentric {
    /// The coordinates of tetrahedron `p`, or `None` when it is flat.
    #[inline]
    pub(crate) fn new(p: [[f64; 3]; 4]) -> Option<Barycentric> {
        let e = [1, 2, 3].map(|i| [p[i][0] - p[0][0], p[i][1] - p[0][1], p[i][2] - p[0][2]]);
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
        };
        let (c12, c20, c01) = (cross(e[1], e[2]), cross(e[2], e[0]), cross(e[0], e[1]));
        let det = e[0][0] * c12[0] + e[0][1] * c12[1] + e[0][2] * c12[2];
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let inv = 1.0 / det;
        Some(Barycentric { origin: p[0], rows: [c12, c20, c01].map(|r| r.map(|c| c * inv)) })
    }

    /// The weights of the four vertices at `x` (they sum to 1; outside the cell some are negative).
    #[inline]
    pub(crate) fn weights(&self, x: [f64; 3]) -> [f64; 4] {
        let d = [x[0] - self.origin[0], x[1] - self.origin[1], x[2] - self.origin[2]];
        let l = self.rows.map(|r| r[0] * d[0] + r[1] * d[1] + r[2] * d[2]);
        [1.0 - l[0] - l[1] - l[2], l[0], l[1], l[2]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_linear_field_has_its_gradient_at_every_point() {
        let mesh = crate::structured::default_dataset_with_size([5, 4, 3]);
        let values: Vec<f64> = mesh.points().iter().map(|p| 3.0 * p[0] - 2.0 * p[1] + 0.5 * p[2] + 1.0).collect();
        let g = PointGradients::compute(&mesh, &values);
        let expected = [3.0, -2.0, 0.5];
        let len = length(expected);
        for p in 0..mesh.points().len() as u32 {
            let got = g.at(p);
            for k in 0..3 {
                assert!((got[k] as f64 - expected[k] / len).abs() < 1e-6, "point {p}: {got:?}");
            }
        }
    }

    #[test]
    fn the_average_is_weighted_by_volume() {
        // Two tetrahedra sharing the face (1, 2, 3); point 0 only in the first, point 4 only in the second,
        // which has three times the volume.
        let points = vec![[0.0, 0.0, -1.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 3.0]];
        let mesh = Mesh::new(points, vec![[0, 1, 2, 3], [4, 1, 2, 3]]).unwrap();
        let g = PointGradients::compute(&mesh, &[1.0, 0.0, 1.0, 0.0, 2.0]);
        // Cell gradients: (1, 0, -1) and (1, 0, 2/3). At the shared points:
        // ((1, 0, -1) + 3 (1, 0, 2/3)) / 4 = (1, 0, 1/4); the largest length is √2 (point 0).
        let s = 2f64.sqrt();
        let close = |got: [f32; 3], want: [f64; 3]| (0..3).all(|k| (got[k] as f64 - want[k]).abs() < 1e-7);
        assert!(close(g.at(1), [1.0 / s, 0.0, 0.25 / s]), "{:?}", g.at(1));
        assert_eq!(g.at(1), g.at(3));
        assert!(close(g.at(0), [1.0 / s, 0.0, -1.0 / s]), "{:?}", g.at(0));
        assert!(close(g.at(4), [1.0 / s, 0.0, 2.0 / 3.0 / s]), "{:?}", g.at(4));
    }

    #[test]
    fn cells_without_a_gradient_take_no_part() {
        let points = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]];
        let mesh = Mesh::new(points, vec![[0, 1, 2, 3], [0, 1, 2, 4]]).unwrap();
        // A NaN at point 4 removes the second cell: points 0..2 keep the first cell's gradient, 4 has none.
        let g = PointGradients::compute(&mesh, &[0.0, 0.0, 0.0, 1.0, f64::NAN]);
        assert_eq!(g.at(0), [0.0, 0.0, 1.0]);
        assert_eq!(g.at(4), [0.0; 3]);
        // A constant field has no gradient anywhere.
        let flat = PointGradients::compute(&mesh, &[2.0; 5]);
        assert!(flat.as_slice().iter().all(|g| *g == [0.0; 3]));
    }

    #[test]
    fn the_sums_do_not_depend_on_the_thread_count() {
        let mesh = crate::structured::default_dataset_with_size([20, 18, 16]);
        let values: Vec<f64> = mesh.points().iter().map(|p| (3.0 * p[0]).sin() * p[1] + p[2] * p[2]).collect();
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let three = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        let a = one.install(|| PointGradients::compute(&mesh, &values));
        let b = three.install(|| PointGradients::compute(&mesh, &values));
        assert_eq!(a, b);
    }

    #[test]
    fn barycentric_weights_reproduce_the_vertices() {
        let p = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.3, 0.2, 1.5]];
        let b = Barycentric::new(p).unwrap();
        for (i, q) in p.iter().enumerate() {
            let w = b.weights(*q);
            for (k, wk) in w.iter().enumerate() {
                assert!((wk - (i == k) as u8 as f64).abs() < 1e-15, "vertex {i}: {w:?}");
            }
        }
        assert!(Barycentric::new([[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0]]).is_none());
    }
}
