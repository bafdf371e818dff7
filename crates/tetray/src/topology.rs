//! Prep I (paper section 2.1): face connectivity, rebuilt once per mesh.
//!
//! Instead of the paper's per-vertex `referredBy` lists searched linearly, every cell's four faces are
//! keyed by their sorted vertex triple and put in sorted order: into buckets by their lowest vertex (a
//! counting sort), each bucket then sorted on its own, in parallel. Equal neighbours in that order are the
//! two cells sharing a face, singletons are boundary faces, and a run of three or more is a non-manifold
//! face, which is an error naming it. ([`Topology::build_by_sorting`] does the same with one global
//! sort, the simple way; the tests hold the two to the same result.)
//!
//! Face `f` of a tetrahedron is the face opposite its vertex `f`.

use crate::error::MeshError;
use crate::mesh::{CellId, Mesh};
use crate::render::check_cancel;
use crate::PrepError;
use rayon::prelude::*;
use std::sync::atomic::AtomicBool;

/// Marks a `neighbors` entry as a boundary face; the low 31 bits index [`Topology::boundary_faces`].
pub const BOUNDARY_BIT: u32 = 1 << 31;

/// Meshes with at most this many points pack a face's vertex triple into 63 bits.
const PACKED_POINTS: usize = 1 << 21;

/// Writes each cell's four faces, `record(sorted vertex triple, cell << 2 | face)`, into `faces`.
fn fill_faces<R: Send>(tets: &[[u32; 4]], faces: &mut [R], record: impl Fn([u32; 3], u32) -> R + Sync) {
    faces.par_chunks_mut(4).zip(tets.par_iter()).enumerate().for_each(|(c, (out, tet))| {
        for (f, slot) in out.iter_mut().enumerate() {
            let mut key = FACE_VERTICES[f].map(|l| tet[l]);
            key.sort_unstable();
            *slot = record(key, ((c as u32) << 2) | f as u32);
        }
    });
}

/// Links the cells of sorted face records: equal keys next to each other are a shared face, a lone key a
/// boundary face, three or more an error naming the face (`vertices` unpacks a record's triple).
fn link<R, K: PartialEq>(
    cells: usize,
    faces: &[R],
    key: impl Fn(&R) -> K,
    payload: impl Fn(&R) -> u32,
    vertices: impl Fn(&R) -> [u32; 3],
) -> Result<Topology, MeshError> {
    let mut topology = Topology { neighbors: vec![[0u32; 4]; cells], boundary_faces: Vec::new(), piece_of: None };
    topology.link_run(faces, key, payload, vertices)?;
    Ok(topology)
}

impl Topology {
    /// [`link`] for one sorted run of records (the whole array, or one bucket), appending its boundary
    /// faces.
    fn link_run<R, K: PartialEq>(
        &mut self,
        faces: &[R],
        key: impl Fn(&R) -> K,
        payload: impl Fn(&R) -> u32,
        vertices: impl Fn(&R) -> [u32; 3],
    ) -> Result<(), MeshError> {
        let (neighbors, boundary_faces) = (&mut self.neighbors, &mut self.boundary_faces);
        let mut i = 0;
        while i < faces.len() {
            let mut j = i + 1;
            while j < faces.len() && key(&faces[j]) == key(&faces[i]) {
                j += 1;
            }
            let (c0, f0) = ((payload(&faces[i]) >> 2) as usize, (payload(&faces[i]) & 3) as usize);
            match j - i {
                1 => {
                    neighbors[c0][f0] = BOUNDARY_BIT | boundary_faces.len() as u32;
                    boundary_faces.push(BoundaryFace { cell: c0 as u32, face: f0 as u8 });
                }
                2 => {
                    let (c1, f1) = ((payload(&faces[i + 1]) >> 2) as usize, (payload(&faces[i + 1]) & 3) as usize);
                    neighbors[c0][f0] = c1 as u32;
                    neighbors[c1][f1] = c0 as u32;
                }
                count => {
                    return Err(MeshError::NonManifoldFace {
                        vertices: vertices(&faces[i]),
                        count,
                        cells: faces[i..j].iter().map(|f| payload(f) >> 2).collect(),
                    })
                }
            }
            i = j;
        }
        Ok(())
    }
}

/// The cells to drop so that no face is shared by more than two cells: the zero-volume cells (exactly, by
/// [`Mesh::is_flat`]) among those sharing a face with two or more others, as mesh generators and repair
/// tools leave flat tetrahedra pasted onto faces. Sorted, without repeats; empty when no face is shared by
/// three or more cells. A face that keeps three or more cells of non-zero volume is an error naming the
/// face and all its cells. Other flat cells are not touched: the walk passes through them.
///
/// This is the slow path of Prep I, taken only when [`Topology::build`] has met an over-shared face: one
/// global sort of all faces, so that every such face is seen, not only the first.
pub fn flat_cells_on_shared_faces(mesh: &Mesh) -> Result<Vec<CellId>, MeshError> {
    flat_cells_cancellable(mesh, None).map_err(PrepError::into_mesh_error)
}

/// [`flat_cells_on_shared_faces`], stopping once `cancel` is set.
pub(crate) fn flat_cells_cancellable(mesh: &Mesh, cancel: Option<&AtomicBool>) -> Result<Vec<CellId>, PrepError> {
    let tets = mesh.tets();
    let mut faces: Vec<([u32; 3], u32)> = vec![([0; 3], 0); tets.len() * 4];
    fill_faces(tets, &mut faces, |key, payload| (key, payload >> 2));
    check_cancel(cancel)?;
    faces.par_sort_unstable();
    check_cancel(cancel)?;
    let mut dropped = Vec::new();
    for run in faces.chunk_by(|a, b| a.0 == b.0).filter(|run| run.len() > 2) {
        let flat: Vec<CellId> = run.iter().map(|f| f.1).filter(|&c| mesh.is_flat(c as usize)).collect();
        if run.len() - flat.len() > 2 {
            return Err(MeshError::NonManifoldFace {
                vertices: run[0].0,
                count: run.len(),
                cells: run.iter().map(|f| f.1).collect(),
            }
            .into());
        }
        dropped.extend(flat);
    }
    dropped.sort_unstable();
    dropped.dedup();
    Ok(dropped)
}

/// The local vertex indices of face `f` (opposite vertex `f`).
pub const FACE_VERTICES: [[usize; 3]; 4] = [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]];

/// A face on the mesh's boundary: which cell owns it and which of its faces it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoundaryFace {
    pub cell: CellId,
    pub face: u8,
}

/// Prep I's connectivity by buckets: each face goes to the bucket of its lowest vertex (a counting sort,
/// two passes over the cells), with its two other vertices and `cell << 2 | face` in 12 bytes; each
/// bucket (a few dozen faces) is then sorted on its own, in parallel. Buckets in vertex order, each sorted
/// by (second vertex, third vertex, payload), are exactly the global sort's order, so the topology and the
/// numbering of the boundary faces are the same; but the work is linear, the sorts are small and local,
/// and the records are 12 bytes for any number of points.
fn build_bucketed(mesh: &Mesh, cancel: Option<&AtomicBool>) -> Result<Topology, PrepError> {
    use std::sync::atomic::{AtomicU32, Ordering::Relaxed};
    let tets = mesh.tets();
    let points = mesh.points().len();
    // A face's lowest vertex: a cell with sorted vertices a < b < c < d gives a three faces and b one.
    let lowest = |tet: &[u32; 4]| {
        let mut v = *tet;
        v.sort_unstable();
        (v[0], v[1])
    };
    let counts: Vec<AtomicU32> = (0..points).into_par_iter().map(|_| AtomicU32::new(0)).collect();
    tets.par_iter().for_each(|tet| {
        let (a, b) = lowest(tet);
        counts[a as usize].fetch_add(3, Relaxed);
        counts[b as usize].fetch_add(1, Relaxed);
    });
    // Bucket starts (usize: a mesh may have more than 2^32 faces); the counters become fill cursors.
    let mut starts = Vec::with_capacity(points + 1);
    let mut total = 0usize;
    for c in &counts {
        starts.push(total);
        total += c.swap(0, Relaxed) as usize;
    }
    starts.push(total);
    check_cancel(cancel)?;
    // Records [second vertex, third vertex, payload]: a plain array compares in that order.
    let mut faces: Vec<[AtomicU32; 3]> =
        (0..total).into_par_iter().map(|_| [AtomicU32::new(0), AtomicU32::new(0), AtomicU32::new(0)]).collect();
    tets.par_iter().enumerate().for_each(|(c, tet)| {
        for (f, local) in FACE_VERTICES.iter().enumerate() {
            let mut key = local.map(|l| tet[l]);
            key.sort_unstable();
            let slot = &faces[starts[key[0] as usize] + counts[key[0] as usize].fetch_add(1, Relaxed) as usize];
            slot[0].store(key[1], Relaxed);
            slot[1].store(key[2], Relaxed);
            slot[2].store(((c as u32) << 2) | f as u32, Relaxed);
        }
    });
    drop(counts);
    check_cancel(cancel)?;
    // Sort the buckets, in parallel over runs of vertices (each through a small buffer: the records stay
    // atomics, which cost nothing once the array is owned again).
    const VERTICES_PER_TASK: usize = 4096;
    let mut rest: &mut [[AtomicU32; 3]] = &mut faces;
    let mut chunks = Vec::with_capacity(points / VERTICES_PER_TASK + 1);
    for first in (0..points).step_by(VERTICES_PER_TASK) {
        let last = (first + VERTICES_PER_TASK).min(points);
        let (chunk, tail) = std::mem::take(&mut rest).split_at_mut(starts[last] - starts[first]);
        chunks.push((first, chunk));
        rest = tail;
    }
    chunks.into_par_iter().for_each(|(first, chunk)| {
        // Once cancelled, the remaining chunks are skipped (the records are dropped unsorted).
        if check_cancel(cancel).is_err() {
            return;
        }
        let base = starts[first];
        let mut buffer: Vec<[u32; 3]> = Vec::new();
        for v in first..(first + VERTICES_PER_TASK).min(points) {
            let bucket = &mut chunk[starts[v] - base..starts[v + 1] - base];
            buffer.clear();
            buffer.extend(bucket.iter_mut().map(|r| r.each_mut().map(|a| *a.get_mut())));
            buffer.sort_unstable();
            for (r, sorted) in bucket.iter_mut().zip(&buffer) {
                for (a, &x) in r.iter_mut().zip(sorted) {
                    *a.get_mut() = x;
                }
            }
        }
    });
    check_cancel(cancel)?;
    let faces: Vec<[u32; 3]> = faces.into_iter().map(|r| r.map(AtomicU32::into_inner)).collect();
    // Link, bucket by bucket: the same runs, in the same order, as over the globally sorted records.
    let mut topology = Topology { neighbors: vec![[0u32; 4]; tets.len()], boundary_faces: Vec::new(), piece_of: None };
    for v in 0..points {
        if v % 65536 == 0 {
            check_cancel(cancel)?;
        }
        topology.link_run(&faces[starts[v]..starts[v + 1]], |r| [r[0], r[1]], |r| r[2], |r| [v as u32, r[0], r[1]])?;
    }
    Ok(topology)
}

/// Cell-to-cell adjacency across faces, and the boundary faces.
#[derive(Clone, Debug)]
pub struct Topology {
    /// For each cell and face: the neighbouring cell, or `BOUNDARY_BIT | boundary face index`.
    neighbors: Vec<[u32; 4]>,
    boundary_faces: Vec<BoundaryFace>,
    /// Each cell's connected piece, kept only when two pieces may overlap in space
    /// ([`Topology::pieces_may_overlap`]).
    piece_of: Option<Vec<u32>>,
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
        Topology::build_cancellable(mesh, None).map_err(PrepError::into_mesh_error)
    }

    /// [`Topology::build`], stopping between chunks of its work once `cancel` is set.
    pub fn build_cancellable(mesh: &Mesh, cancel: Option<&AtomicBool>) -> Result<Topology, PrepError> {
        Ok(build_bucketed(mesh, cancel)?.with_overlaps(mesh))
    }

    /// [`Topology::build`] by one global sort of all face records (the simple way, kept to test the
    /// bucketed build against: both give the same topology, boundary faces in the same order).
    pub fn build_by_sorting(mesh: &Mesh) -> Result<Topology, MeshError> {
        Ok(Topology::build_with(mesh, mesh.points().len() <= PACKED_POINTS)?.with_overlaps(mesh))
    }

    fn build_with(mesh: &Mesh, packed: bool) -> Result<Topology, MeshError> {
        let tets = mesh.tets();
        // Every cell's four faces as (sorted vertex triple, cell << 2 | face), sorted in parallel, filled in
        // place (collecting an unindexed parallel iterator would hold the array twice at its peak). With
        // fewer than 2^21 points the triple packs into 63 bits and a face takes 12 bytes instead of 16:
        // this array is Prep I's peak. Both layouts sort into the same order.
        if packed {
            let mut faces: Vec<[u32; 3]> = vec![[0; 3]; tets.len() * 4];
            fill_faces(tets, &mut faces, |key, payload| {
                let packed = (u64::from(key[0]) << 42) | (u64::from(key[1]) << 21) | u64::from(key[2]);
                [(packed >> 32) as u32, packed as u32, payload]
            });
            faces.par_sort_unstable();
            link(
                tets.len(),
                &faces,
                |f| [f[0], f[1]],
                |f| f[2],
                |f| {
                    let packed = (u64::from(f[0]) << 32) | u64::from(f[1]);
                    [(packed >> 42) as u32, ((packed >> 21) & 0x1f_ffff) as u32, (packed & 0x1f_ffff) as u32]
                },
            )
        } else {
            let mut faces: Vec<([u32; 3], u32)> = vec![([0; 3], 0); tets.len() * 4];
            fill_faces(tets, &mut faces, |key, payload| (key, payload));
            faces.par_sort_unstable();
            link(tets.len(), &faces, |f| f.0, |f| f.1, |f| f.0)
        }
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
        self.piece_labels().0
    }

    /// Whether two connected pieces of the mesh have overlapping bounding boxes, so that a ray may be
    /// inside both at once (overset zones, overlapping blocks, two meshes in one scene). The renderer then
    /// merges each ray's segments by depth and superposes the media where they overlap
    /// ([`crate::integrate::superpose`]); a mesh in one piece, or in pieces apart, is walked path after
    /// path as the seed paper does.
    ///
    /// ```
    /// use tetray::{topology::Topology, Mesh};
    ///
    /// let tet = |o: [f64; 3]| [o, [o[0] + 1.0, o[1], o[2]], [o[0], o[1] + 1.0, o[2]], [o[0], o[1], o[2] + 1.0]];
    /// let two = |b: [f64; 3]| {
    ///     let points = [tet([0.0; 3]), tet(b)].concat();
    ///     Topology::build(&Mesh::new(points, vec![[0, 1, 2, 3], [4, 5, 6, 7]]).unwrap()).unwrap()
    /// };
    /// assert!(two([0.2, 0.2, 0.2]).pieces_may_overlap());
    /// assert!(!two([3.0, 0.0, 0.0]).pieces_may_overlap());
    /// ```
    pub fn pieces_may_overlap(&self) -> bool {
        self.piece_of.is_some()
    }

    /// The connected piece of `cell` when pieces may overlap ([`Topology::pieces_may_overlap`]).
    #[inline]
    pub fn piece_of(&self, cell: CellId) -> Option<u32> {
        self.piece_of.as_ref().map(|p| p[cell as usize])
    }

    /// The number of connected pieces and each cell's piece, numbered in order of their first cell.
    fn piece_labels(&self) -> (usize, Vec<u32>) {
        const UNSEEN: u32 = u32::MAX;
        let n = self.neighbors.len();
        let mut label = vec![UNSEEN; n];
        let mut stack = Vec::new();
        let mut pieces = 0u32;
        for start in 0..n {
            if label[start] != UNSEEN {
                continue;
            }
            label[start] = pieces;
            stack.push(start);
            while let Some(c) = stack.pop() {
                for &nb in &self.neighbors[c] {
                    if nb & BOUNDARY_BIT == 0 && label[nb as usize] == UNSEEN {
                        label[nb as usize] = pieces;
                        stack.push(nb as usize);
                    }
                }
            }
            pieces += 1;
        }
        (pieces as usize, label)
    }

    /// Keeps the cells' pieces when two of them have overlapping bounding boxes.
    fn with_overlaps(mut self, mesh: &Mesh) -> Topology {
        let (count, label) = self.piece_labels();
        if count > 1 && bounding_boxes_overlap(mesh, &label, count) {
            self.piece_of = Some(label);
        }
        self
    }

    /// Bytes held by the adjacency arrays.
    pub fn memory_bytes(&self) -> usize {
        self.neighbors.len() * 16
            + self.boundary_faces.len() * std::mem::size_of::<BoundaryFace>()
            + self.piece_of.as_ref().map_or(0, |p| p.len() * 4)
    }
}

/// Whether the bounding boxes of two of the `count` pieces (`label`: each cell's) overlap with positive
/// volume. Boxes that only touch do not count: cells there share at most a face's plane.
fn bounding_boxes_overlap(mesh: &Mesh, label: &[u32], count: usize) -> bool {
    let mut boxes = vec![([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]); count];
    for (tet, &piece) in mesh.tets().iter().zip(label) {
        let (lo, hi) = &mut boxes[piece as usize];
        for &v in tet {
            let p = mesh.points()[v as usize];
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    }
    // Sweep along x: each box against those starting before it ends. Past a budget of pairs (a mesh in
    // very many small pieces), say they may overlap: that is only slower, never wrong.
    boxes.sort_by(|a, b| a.0[0].total_cmp(&b.0[0]));
    let mut pairs = 0usize;
    for (i, (lo, hi)) in boxes.iter().enumerate() {
        for (lo2, hi2) in &boxes[i + 1..] {
            if lo2[0] >= hi[0] {
                break;
            }
            pairs += 1;
            if pairs > 10_000_000 || (0..3).all(|k| lo2[k] < hi[k] && lo[k] < hi2[k]) {
                return true;
            }
        }
    }
    false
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
        for built in [Topology::build_with(&mesh, true), Topology::build_with(&mesh, false), Topology::build(&mesh)] {
            let err = built.unwrap_err();
            assert_eq!(
                err.to_string(),
                "face (0, 1, 2) is shared by 3 cells (0, 1, 2); a face can be shared by at most two"
            );
        }
    }

    #[test]
    fn packed_and_wide_face_records_give_the_same_topology() {
        // Shuffled vertex ids up to near 2^21, so that the packed keys use all their bits.
        let base = grid_mesh([6, 5, 4]);
        let n = base.points().len() as u32;
        let id = |v: u32| (v * 7919) % n + ((1 << 21) - n);
        let mut points = vec![[0.0; 3]; 1 << 21];
        for (v, p) in base.points().iter().enumerate() {
            points[id(v as u32) as usize] = *p;
        }
        let tets = base.tets().iter().map(|t| t.map(id)).collect();
        let mesh = Mesh::new(points, tets).unwrap();
        let (packed, wide) = (Topology::build_with(&mesh, true).unwrap(), Topology::build_with(&mesh, false).unwrap());
        assert_eq!(packed.neighbors, wide.neighbors);
        assert_eq!(packed.boundary_faces, wide.boundary_faces);
        assert!(packed.boundary_faces.len() > 50);
        let bucketed = Topology::build(&mesh).unwrap();
        assert_eq!(bucketed.neighbors, wide.neighbors);
        assert_eq!(bucketed.boundary_faces, wide.boundary_faces);
    }

    #[test]
    fn bucketed_build_equals_the_global_sort() {
        // Meshes with interior and boundary faces, cells in scrambled order and with scrambled vertex order
        // (so that a face's lowest vertex is any of its three), several pieces, and a vertex used by no cell.
        let base = grid_mesh([7, 6, 5]);
        let n = base.tets().len();
        let mut tets: Vec<[u32; 4]> = (0..n).map(|c| base.tets()[(c * 7919) % n]).collect();
        for (c, t) in tets.iter_mut().enumerate() {
            t.rotate_left(c % 4);
            if c % 3 == 0 {
                t.swap(0, 1);
                t.swap(2, 3);
            }
        }
        let mut points = base.points().to_vec();
        let offset = points.len() as u32 + 1;
        points.push([100.0, 100.0, 100.0]);
        points.extend(base.points().iter().map(|p| [p[0] + 20.0, p[1], p[2]]));
        tets.extend(base.tets().iter().rev().map(|t| t.map(|v| v + offset)));
        let mesh = Mesh::new(points, tets).unwrap();
        let (bucketed, sorted) = (Topology::build(&mesh).unwrap(), Topology::build_by_sorting(&mesh).unwrap());
        assert_eq!(bucketed.neighbors, sorted.neighbors);
        assert_eq!(bucketed.boundary_faces, sorted.boundary_faces);
        assert_eq!(bucketed.connected_pieces(), 2);
        assert!(bucketed.boundary_faces.len() > 100 && bucketed.neighbors.len() > 200);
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
