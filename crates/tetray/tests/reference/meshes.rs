//! Small test meshes: a convex box, non-convex shapes, and disconnected pieces, each carrying the point
//! field `f` (an analytic function: linear plus sine terms) and the cell field `c` (the same function at
//! the cell centroid).

use super::V3;
use tetray::structured::structured_tets;
use tetray::{Field, Mesh};

/// The analytic scalar of the test meshes.
pub fn analytic_scalar(p: V3) -> f64 {
    0.3 + 0.8 * p[0] - 0.5 * p[1]
        + 0.6 * p[2]
        + 0.25 * (3.0 * p[0] + 1.0).sin() * (2.0 * p[1]).sin()
        + 0.15 * (4.0 * p[2]).cos()
}

/// A deterministic value in [-1, 1] for jittering grid point `(i, j, k)` along `axis`.
fn hash(i: usize, j: usize, k: usize, axis: usize) -> f64 {
    let x = (12.9898 * i as f64 + 78.233 * j as f64 + 37.719 * k as f64 + 11.13 * axis as f64).sin() * 43758.5453;
    2.0 * (x - x.floor()) - 1.0
}

/// Points of a structured grid (i fastest). Interior points are moved by up to `jitter` grid spacings
/// per axis, which keeps every cell of the 5-tet split positively shaped for `jitter` <= 0.12; boundary
/// points stay on the box faces.
pub fn grid_points(dims: [usize; 3], origin: V3, spacing: V3, jitter: f64) -> Vec<V3> {
    let mut pts = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let idx = [i, j, k];
                let p = [0, 1, 2].map(|a| {
                    let interior = (0..3).all(|b| idx[b] > 0 && idx[b] + 1 < dims[b]);
                    let off = if interior { jitter * hash(i, j, k, a) } else { 0.0 };
                    origin[a] + (idx[a] as f64 + off) * spacing[a]
                });
                pts.push(p);
            }
        }
    }
    pts
}

/// Adds the point field `f` and the cell field `c` (the analytic scalar at cell centroids).
pub fn with_fields(points: Vec<V3>, tets: Vec<[u32; 4]>) -> Mesh {
    let f: Vec<f64> = points.iter().map(|&p| analytic_scalar(p)).collect();
    let c: Vec<f64> = tets
        .iter()
        .map(|t| {
            let mut m = [0.0; 3];
            for &v in t {
                for a in 0..3 {
                    m[a] += 0.25 * points[v as usize][a];
                }
            }
            analytic_scalar(m)
        })
        .collect();
    let mesh = Mesh::new(points, tets).expect("valid test mesh");
    assert!((0..mesh.tets().len()).all(|c| mesh.signed_volume6(c).abs() > 1e-9), "test mesh has a flat cell");
    mesh.with_field(Field::point("f", f))
        .and_then(|m| m.with_field(Field::cell("c", c)))
        .expect("fields have the right length")
}

/// Points and cells of a structured box, with a cell filter.
fn grid_part(
    dims: [usize; 3],
    origin: V3,
    spacing: V3,
    jitter: f64,
    keep: impl FnMut(usize, usize, usize) -> bool,
) -> (Vec<V3>, Vec<[u32; 4]>) {
    (grid_points(dims, origin, spacing, jitter), structured_tets(dims, keep))
}

/// A convex box of `5 * (dims - 1)^3`-ish tets.
pub fn box_mesh(dims: [usize; 3], origin: V3, spacing: V3, jitter: f64) -> Mesh {
    let (p, t) = grid_part(dims, origin, spacing, jitter, |_, _, _| true);
    with_fields(p, t)
}

/// The default convex box: 4 x 4 x 3 hexes over [0, 1] x [0, 0.9] x [0, 0.6], jittered (240 tets).
pub fn convex_box() -> Mesh {
    box_mesh([5, 5, 4], [0.0, 0.0, 0.0], [0.25, 0.225, 0.2], 0.1)
}

/// A box with a slot cut from its top: 5 x 3 x 3 hexes, the middle column removed in the upper two
/// layers, so rays across the slot leave the mesh and enter it again (195 tets).
pub fn notched_box() -> Mesh {
    let (p, t) = grid_part([6, 4, 4], [0.0, 0.0, 0.0], [0.2, 0.25, 0.2], 0.1, |i, _, k| !(i == 2 && k >= 1));
    with_fields(p, t)
}

/// An L-shaped prism: 4 x 4 x 2 hexes with the 2 x 2 corner at high x and y removed (120 tets; some
/// grid points are unused).
pub fn l_shape() -> Mesh {
    let (p, t) = grid_part([5, 5, 3], [0.0, 0.0, 0.0], [0.25, 0.25, 0.3], 0.1, |i, j, _| !(i >= 2 && j >= 2));
    with_fields(p, t)
}

/// Three separate boxes at different depths (along z) that overlap in projection along z.
pub fn disconnected_boxes() -> Mesh {
    let parts = [
        grid_part([4, 4, 3], [0.0, 0.0, 0.0], [0.3, 0.3, 0.2], 0.1, |_, _, _| true),
        grid_part([3, 4, 3], [0.3, 0.15, 0.8], [0.35, 0.25, 0.2], 0.1, |_, _, _| true),
        grid_part([4, 3, 2], [-0.4, -0.1, 1.6], [0.3, 0.35, 0.3], 0.0, |_, _, _| true),
    ];
    let (mut points, mut tets) = (Vec::new(), Vec::new());
    for (p, t) in parts {
        let base = points.len() as u32;
        points.extend(p);
        tets.extend(t.into_iter().map(|tet| tet.map(|v| v + base)));
    }
    with_fields(points, tets)
}

/// An unjittered box whose grid spacing is `h` in x and y, for views with pixel centres on its vertices
/// and edges: `n x n x 2` hexes from the origin (`10 n^2` tets).
pub fn exact_grid(n: usize, h: f64, dz: f64) -> Mesh {
    box_mesh([n + 1, n + 1, 3], [0.0, 0.0, 0.0], [h, h, dz], 0.0)
}

/// A ball about the origin: the structured grid of `[-1, 1]^3` with `n` points a side, each point moved
/// along its ray from the centre by `(1 - b) + b |p|_inf / |p|_2`, which takes the cube's surface
/// `b` of the way to the unit sphere (`b = 1`: onto it); carrying the point field `r2 = |p|^2`, whose
/// isosurfaces are spheres. Panics if a cell is squashed to under a fifth of its grid volume.
pub fn ball(n: usize, b: f64) -> Mesh {
    let h = 2.0 / (n - 1) as f64;
    let grid = grid_points([n; 3], [-1.0; 3], [h; 3], 0.0);
    let points: Vec<V3> = grid
        .iter()
        .map(|&p| {
            let cube = p.iter().fold(0.0f64, |m, c| m.max(c.abs()));
            let sphere = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            if sphere == 0.0 {
                p
            } else {
                p.map(|c| c * ((1.0 - b) + b * cube / sphere))
            }
        })
        .collect();
    let tets = structured_tets([n; 3], |_, _, _| true);
    let before = Mesh::new(grid, tets.clone()).expect("valid grid");
    let r2: Vec<f64> = points.iter().map(|p| p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).collect();
    let mesh = Mesh::new(points, tets).expect("valid ball");
    // Well-shaped cells only: none flattened to under a fifth of its volume in the grid, or turned over.
    let squashed =
        (0..mesh.tets().len()).filter(|&c| !(mesh.signed_volume6(c) / before.signed_volume6(c) > 0.2)).count();
    assert_eq!(squashed, 0, "{squashed} cells of the ball are squashed flat or inside out");
    mesh.with_field(Field::point("r2", r2)).expect("one value per point")
}
