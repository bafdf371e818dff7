//! Prep I (paper section 2.1): face connectivity, rebuilt once per mesh.
//!
//! Instead of the paper's per-vertex `referredBy` lists searched linearly, every cell's four faces are
//! keyed by their sorted vertex triple and sorted in parallel (O(n log n)); equal neighbours in the sorted
//! order are the two cells sharing a face, singletons are boundary faces, and a run of three or more is a
//! non-manifold face, which is an error naming it.
//!
//! Face `f` of a tetrahedron is the face opposite its vertex `f`.

use crate::error::MeshError;
use crate::mesh::{CellId, Mesh};
use rayon::prelude::*;

/// Marks a `neighbors` entry as a boundary face; the low 31 bits index [`Topology::boundary_faces`].
pub const BOUNDARY_BIT: u32 = 1 << 31;

/// The local vertex indices of face `f` (opposite vertex `f`).
pub const FACE_VERTICES: [[usize; 3]; 4] = [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]];

/// A face on the mesh's boundary: which cell owns it and which of its faces it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoundaryFace {
    pub cell: CellId,
    pub face: u8,
}

/// Cell-to-cell adjacency across faces, and the boundary faces.
#[derive(Clone, Debug)]
pub struct Topology {
    /// For each cell and face: the neighbouring cell, or `BOUNDARY_BIT | boundary face index`.
    neighbors: Vec<[u32; 4]>,
    boundary_faces: Vec<BoundaryFace>,
}

/// What lies across a face.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Across {
    Cell(CellId),
    Boundary(u32),
}

impl Topology {
    /// Rebuilds connectivity. Fails on a face shared by three or more cells.
    pub fn build(mesh: &Mesh) -> Result<Topology, MeshError> {
        let tets = mesh.tets();
        // (sorted vertex triple, cell << 2 | face): 16 bytes per face, sorted in parallel.
        let mut faces: Vec<([u32; 3], u32)> = tets
            .par_iter()
            .enumerate()
            .flat_map_iter(|(c, tet)| {
                (0..4).map(move |f| {
                    let mut key = FACE_VERTICES[f].map(|l| tet[l]);
                    key.sort_unstable();
                    (key, ((c as u32) << 2) | f as u32)
                })
            })
            .collect();
        faces.par_sort_unstable();

        let mut neighbors = vec![[0u32; 4]; tets.len()];
        let mut boundary_faces = Vec::new();
        let mut i = 0;
        while i < faces.len() {
            let mut j = i + 1;
            while j < faces.len() && faces[j].0 == faces[i].0 {
                j += 1;
            }
            let (c0, f0) = ((faces[i].1 >> 2) as usize, (faces[i].1 & 3) as usize);
            match j - i {
                1 => {
                    neighbors[c0][f0] = BOUNDARY_BIT | boundary_faces.len() as u32;
                    boundary_faces.push(BoundaryFace { cell: c0 as u32, face: f0 as u8 });
                }
                2 => {
                    let (c1, f1) = ((faces[i + 1].1 >> 2) as usize, (faces[i + 1].1 & 3) as usize);
                    neighbors[c0][f0] = c1 as u32;
                    neighbors[c1][f1] = c0 as u32;
                }
                count => {
                    return Err(MeshError::NonManifoldFace {
                        vertices: faces[i].0,
                        count,
                        cells: faces[i..j].iter().map(|f| f.1 >> 2).collect(),
                    })
                }
            }
            i = j;
        }
        Ok(Topology { neighbors, boundary_faces })
    }

    /// What lies across face `face` of `cell`.
    #[inline]
    pub fn across(&self, cell: CellId, face: usize) -> Across {
        let n = self.neighbors[cell as usize][face];
        if n & BOUNDARY_BIT != 0 {
            Across::Boundary(n & !BOUNDARY_BIT)
        } else {
            Across::Cell(n)
        }
    }

    pub fn neighbors(&self) -> &[[u32; 4]] {
        &self.neighbors
    }
    pub fn boundary_faces(&self) -> &[BoundaryFace] {
        &self.boundary_faces
    }

    /// Number of connected pieces (cells linked through shared faces).
    pub fn connected_pieces(&self) -> usize {
        let n = self.neighbors.len();
        let mut seen = vec![false; n];
        let mut stack = Vec::new();
        let mut pieces = 0;
        for start in 0..n {
            if seen[start] {
                continue;
            }
            pieces += 1;
            seen[start] = true;
            stack.push(start);
            while let Some(c) = stack.pop() {
                for &nb in &self.neighbors[c] {
                    if nb & BOUNDARY_BIT == 0 && !seen[nb as usize] {
                        seen[nb as usize] = true;
                        stack.push(nb as usize);
                    }
                }
            }
        }
        pieces
    }

    /// Bytes held by the adjacency arrays.
    pub fn memory_bytes(&self) -> usize {
        self.neighbors.len() * 16 + self.boundary_faces.len() * std::mem::size_of::<BoundaryFace>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::structured::structured_tets;

    fn grid_mesh(dims: [usize; 3]) -> Mesh {
        let mut points = Vec::new();
        for k in 0..dims[2] {
            for j in 0..dims[1] {
                for i in 0..dims[0] {
                    points.push([i as f64, j as f64, k as f64]);
                }
            }
        }
        Mesh::new(points, structured_tets(dims, |_, _, _| true)).unwrap()
    }

    #[test]
    fn structured_split_is_conforming() {
        let (ni, nj, nk) = (4, 3, 5);
        let topo = Topology::build(&grid_mesh([ni + 1, nj + 1, nk + 1])).unwrap();
        // Only the box's own faces are boundary: two triangles per boundary quad.
        let quads = 2 * (ni * nj + nj * nk + ni * nk);
        assert_eq!(topo.boundary_faces().len(), 2 * quads);
        assert_eq!(topo.connected_pieces(), 1);
        // Adjacency is symmetric.
        for (c, n) in topo.neighbors().iter().enumerate() {
            for &nb in n {
                if nb & BOUNDARY_BIT == 0 {
                    assert!(topo.neighbors()[nb as usize].contains(&(c as u32)));
                }
            }
        }
    }

    #[test]
    fn three_cells_on_one_face_is_an_error_naming_it() {
        let points =
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 1.0, 1.0]];
        let mesh = Mesh::new(points, vec![[0, 1, 2, 3], [0, 1, 2, 4], [2, 1, 0, 5]]).unwrap();
        let err = Topology::build(&mesh).unwrap_err();
        assert_eq!(
            err.to_string(),
            "face (0, 1, 2) is shared by 3 cells (0, 1, 2); a face can be shared by at most two"
        );
    }

    #[test]
    fn disconnected_pieces_are_counted() {
        let points = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [5.0, 0.0, 0.0],
            [6.0, 0.0, 0.0],
            [5.0, 1.0, 0.0],
            [5.0, 0.0, 1.0],
        ];
        let mesh = Mesh::new(points, vec![[0, 1, 2, 3], [4, 5, 6, 7]]).unwrap();
        let topo = Topology::build(&mesh).unwrap();
        assert_eq!(topo.connected_pieces(), 2);
        assert_eq!(topo.boundary_faces().len(), 8);
    }
}
