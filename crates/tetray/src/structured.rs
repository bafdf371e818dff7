//! Curvilinear (structured) grids split into tetrahedra, and the built-in default dataset.
//!
//! Each hexahedron becomes 5 tetrahedra: four corner tets and one central tet. Hexes alternate between the
//! two mirror-image splits by the parity of `i + j + k`, so that neighbouring hexes cut their shared quad
//! face along the same diagonal and the result is a conforming tetrahedral mesh (the split the seed paper's
//! datasets use: 5 tets per hex gives its Table 1 counts exactly).

use crate::error::MeshError;
use crate::mesh::{Field, Mesh, VertexId};

/// Corner numbering of a hex cell (VTK's): bit 0 of the corner is +i, bit 1 is +j, bit 2 is +k, but in
/// VTK's order `0:(0,0,0) 1:(1,0,0) 2:(1,1,0) 3:(0,1,0) 4:(0,0,1) 5:(1,0,1) 6:(1,1,1) 7:(0,1,1)`.
const HEX_CORNERS: [[usize; 3]; 8] =
    [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]];
/// Even parity: the central tet is (1, 3, 4, 6); every face diagonal touches corner 1, 3, 4 or 6.
const SPLIT_EVEN: [[usize; 4]; 5] = [[0, 1, 3, 4], [2, 3, 1, 6], [5, 4, 6, 1], [7, 6, 4, 3], [1, 3, 4, 6]];
/// Odd parity: the mirror image, central tet (0, 2, 5, 7).
const SPLIT_ODD: [[usize; 4]; 5] = [[1, 0, 2, 5], [3, 2, 0, 7], [4, 5, 7, 0], [6, 7, 5, 2], [0, 2, 5, 7]];

/// The 5-tet split of one hex given its 8 corner vertex ids in VTK order and the parity of `i + j + k`.
pub fn split_hex_5(corners: [VertexId; 8], odd: bool) -> [[VertexId; 4]; 5] {
    let split = if odd { &SPLIT_ODD } else { &SPLIT_EVEN };
    split.map(|t| t.map(|c| corners[c]))
}

/// Splits a structured grid of `dims = [ni, nj, nk]` points (i fastest) into tetrahedra. `keep_cell`
/// decides per hex `(i, j, k)` whether it is kept (PLOT3D's IBLANK removes cells).
pub fn structured_tets(dims: [usize; 3], mut keep_cell: impl FnMut(usize, usize, usize) -> bool) -> Vec<[VertexId; 4]> {
    let [ni, nj, nk] = dims;
    let id = |i: usize, j: usize, k: usize| (i + ni * (j + nj * k)) as VertexId;
    let cells = ni.saturating_sub(1) * nj.saturating_sub(1) * nk.saturating_sub(1);
    let mut tets = Vec::with_capacity(cells * 5);
    for k in 0..nk.saturating_sub(1) {
        for j in 0..nj.saturating_sub(1) {
            for i in 0..ni.saturating_sub(1) {
                if !keep_cell(i, j, k) {
                    continue;
                }
                let corners = HEX_CORNERS.map(|[di, dj, dk]| id(i + di, j + dj, k + dk));
                tets.extend(split_hex_5(corners, (i + j + k) % 2 == 1));
            }
        }
    }
    tets
}

/// The built-in default dataset: a curvilinear grid bent into a half annulus and twisted, about
/// 200 000 tetrahedra like the paper's datasets, with a scalar `density` made of a swirling wave and two
/// hot spots, and `radius` (distance from the axis).
pub fn default_dataset() -> Mesh {
    default_dataset_with_size([44, 36, 28])
}

/// The default dataset at another resolution (points per direction); used by tests and benchmarks.
pub fn default_dataset_with_size(dims: [usize; 3]) -> Mesh {
    let [ni, nj, nk] = dims;
    let mut points = Vec::with_capacity(ni * nj * nk);
    let mut density = Vec::with_capacity(ni * nj * nk);
    let mut radius = Vec::with_capacity(ni * nj * nk);
    for k in 0..nk {
        for j in 0..nj {
            for i in 0..ni {
                let (a, b, c) = (i as f64 / (ni - 1) as f64, j as f64 / (nj - 1) as f64, k as f64 / (nk - 1) as f64);
                // a: around the annulus (half a turn), b: across it, c: along its height, with a twist.
                let theta = std::f64::consts::PI * a;
                let twist = 0.6 * (a - 0.5);
                let (u, v) = (b - 0.5, c - 0.5);
                let (u, v) = (u * twist.cos() - v * twist.sin(), u * twist.sin() + v * twist.cos());
                let r = 2.0 + 1.1 * u + 0.15 * (3.0 * theta).sin() * v;
                let z = 1.6 * v + 0.3 * (2.0 * theta).sin();
                let p = [r * theta.cos(), r * theta.sin(), z];
                points.push(p);
                let spot = |q: [f64; 3], w: f64| {
                    let d2: f64 = (0..3).map(|n| (p[n] - q[n]).powi(2)).sum();
                    (-d2 / (w * w)).exp()
                };
                // Bands swirling around the arch, fading towards its skin, and two hot cores.
                let bands = 0.5 + 0.5 * (7.0 * theta + 9.0 * u).sin() * (4.0 * v + 2.0 * theta).cos();
                let core = 1.0 - 2.5 * (u * u + v * v);
                density
                    .push(0.55 * bands * core + 0.8 * spot([0.3, 2.2, 0.3], 0.5) + 0.6 * spot([-1.7, 1.0, -0.3], 0.4));
                radius.push(r);
            }
        }
    }
    let tets = structured_tets(dims, |_, _, _| true);
    let build = || -> Result<Mesh, MeshError> {
        Mesh::new(points, tets)?
            .with_field(Field::point("density", density))?
            .with_field(Field::point("radius", radius))
    };
    build().expect("the generated grid is valid by construction")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_splits_fill_the_unit_cube() {
        let cube: Vec<[f64; 3]> = HEX_CORNERS.iter().map(|c| c.map(|x| x as f64)).collect();
        for odd in [false, true] {
            let tets = split_hex_5([0, 1, 2, 3, 4, 5, 6, 7], odd);
            let mesh = Mesh::new(cube.clone(), tets.to_vec()).unwrap();
            let volume: f64 = (0..5).map(|c| mesh.signed_volume6(c).abs() / 6.0).sum();
            assert!((volume - 1.0).abs() < 1e-12, "odd={odd}: volume {volume}");
        }
    }

    #[test]
    fn default_dataset_has_the_papers_size() {
        let mesh = default_dataset();
        assert_eq!(mesh.tets().len(), 43 * 35 * 27 * 5);
        assert!((180_000..230_000).contains(&mesh.tets().len()));
        let range = mesh.field("density").unwrap().finite_range().unwrap();
        assert!(range.1 - range.0 > 0.5, "density range {range:?} has too little structure");
        // No folded cells: the warp keeps every tet positively or negatively oriented, never flat.
        let min_abs = (0..mesh.tets().len()).map(|c| mesh.signed_volume6(c).abs()).fold(f64::INFINITY, f64::min);
        assert!(min_abs > 0.0);
    }
}
