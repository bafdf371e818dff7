//! An unstructured grid as VTK files store it (points, cells of any VTK type, named arrays), and its
//! conversion to a tetrahedral [`Mesh`] by [`tetray::cells::mesh_from_cells`], the engine's one
//! conversion (which cell types become tetrahedra, how arrays become fields) that every reader of
//! unstructured cells (legacy VTK, VTU, Gmsh, TetGen), the structured VTK datasets (as hexahedra) and the
//! Python bindings share. This module adds the file's name and the place in it to errors, and two things
//! only files have:
//!
//! ## Ghost cells and blanking
//! A 1-component `vtkGhostType` array (VTK's ghost and blanking bits) is not a field: a cell whose cell
//! value has `DUPLICATECELL` (1) or `HIDDENCELL` (32) set is dropped, and so is every cell that uses a
//! point whose point value has `HIDDENPOINT` (2) set. The cells are split first and their tetrahedra
//! dropped after, so the kept cells are split exactly as without the dropped ones, and errors number the
//! cells as the file does.
//!
//! ## Polyhedra
//! VTK polyhedra (type 42) come with their faces ([`PolyhedronFaces`]). Each is split conformingly with
//! added points: every face of more than 3 vertices gets a point at its vertex mean, one per distinct face
//! (faces are identified by their sorted vertex set, so the two cells sharing a face share the point), and
//! is cut into the triangles (face point, v_i, v_i+1); a triangular face is used as it is (the rule
//! depends on the face alone, so its neighbour does the same). Each cell gets a point at the mean of its
//! distinct vertices, and every face triangle joined to it is a tetrahedron, oriented positively by its
//! coordinates (tets of exactly zero volume are dropped with a warning). This is exact for cells that are
//! star-shaped with respect to their vertex mean, which convex cells always are. Point data at an added
//! point is the mean of the same vertices' values, so a field linear in x, y, z is interpolated exactly;
//! cell data is copied to every tetrahedron of the cell.

use crate::error::{Location, ReadError};
use crate::ReadReport;
use std::collections::HashMap;
use tetray::cells::{mesh_from_cells, vtk, CellError, CellMeshError, VtkCells};
use tetray::{Field, Mesh, MeshError};

pub(crate) use tetray::cells::count_name;
pub use tetray::cells::{unique_name, DataArray};

pub const VTK_TETRA: u8 = tetray::cells::vtk::TETRA;
pub const VTK_QUADRATIC_TETRA: u8 = tetray::cells::vtk::QUADRATIC_TETRA;

/// The cells of a file before conversion to tetrahedra. Every connectivity entry is a valid point index
/// (the readers check that); cell types are VTK's numbers.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UnstructuredGrid {
    pub points: Vec<[f64; 3]>,
    /// Where each cell's nodes lie in `connectivity`.
    pub cell_offsets: CellOffsets,
    pub connectivity: Vec<u32>,
    pub cell_types: Vec<u8>,
    pub point_data: Vec<DataArray>,
    pub cell_data: Vec<DataArray>,
    /// The faces of the polyhedra (VTK type 42) among the cells.
    pub polyhedra: PolyhedronFaces,
}

/// Where each cell's nodes lie in an [`UnstructuredGrid`]'s `connectivity`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CellOffsets {
    /// Cell `i` is `connectivity[k * i..k * (i + 1)]`: every cell has `k` nodes, as in a file of
    /// tetrahedra only, and no list is held (a reader finds this while it checks the file's offsets).
    Uniform(usize),
    /// Cell `i` is `connectivity[offsets[i]..offsets[i + 1]]`: one more entry than there are cells,
    /// starting at 0.
    Listed(Vec<usize>),
}

impl Default for CellOffsets {
    /// No cells.
    fn default() -> Self {
        CellOffsets::Listed(vec![0])
    }
}

impl CellOffsets {
    /// Cell `i`'s range in the connectivity.
    pub fn range(&self, i: usize) -> std::ops::Range<usize> {
        match self {
            CellOffsets::Uniform(k) => k * i..k * (i + 1),
            CellOffsets::Listed(offsets) => offsets[i]..offsets[i + 1],
        }
    }

    /// How many cells there are, given the connectivity's length.
    pub fn cells(&self, connectivity_len: usize) -> usize {
        match self {
            CellOffsets::Uniform(k) => connectivity_len / k,
            CellOffsets::Listed(offsets) => offsets.len().saturating_sub(1),
        }
    }

    /// The offsets of `n_cells` cells as a list (written out for uniform ones).
    pub fn listed(&self, n_cells: usize) -> std::borrow::Cow<'_, [usize]> {
        match self {
            CellOffsets::Uniform(k) => (0..=n_cells).map(|i| k * i).collect::<Vec<_>>().into(),
            CellOffsets::Listed(offsets) => offsets.as_slice().into(),
        }
    }

    /// Appends `n_cells` cells of `k` nodes each, after `n_before` cells (whose nodes end at
    /// `connectivity_before`), staying uniform where both are.
    pub(crate) fn push_uniform(&mut self, k: usize, n_before: usize, n_cells: usize) {
        match self {
            CellOffsets::Uniform(j) if *j == k || n_before == 0 => *j = k,
            CellOffsets::Listed(_) if n_before == 0 => *self = CellOffsets::Uniform(k),
            _ => {
                let mut offsets = self.listed(n_before).into_owned();
                let end = *offsets.last().expect("a list of offsets starts at 0");
                offsets.extend((1..=n_cells).map(|i| end + k * i));
                *self = CellOffsets::Listed(offsets);
            }
        }
    }

    /// The list of offsets to append to (written out for uniform ones), for `n_cells` cells so far.
    pub(crate) fn as_listed_mut(&mut self, n_cells: usize) -> &mut Vec<usize> {
        if let CellOffsets::Uniform(_) = self {
            *self = CellOffsets::Listed(self.listed(n_cells).into_owned());
        }
        match self {
            CellOffsets::Listed(offsets) => offsets,
            CellOffsets::Uniform(_) => unreachable!("written out above"),
        }
    }
}

/// The faces of a grid's polyhedra: polyhedron `p` is cell `cells[p]`, and its faces are faces
/// `cell_faces[p]..cell_faces[p + 1]`; face `f` has the vertices `vertices[face_offsets[f]..face_offsets[f +
/// 1]]`. Both offset lists have one more entry than they delimit, starting at 0 (the default, empty, has
/// none). The readers check that every vertex is a point of the grid and that every face has 3 or more.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PolyhedronFaces {
    pub cells: Vec<usize>,
    pub cell_faces: Vec<usize>,
    pub face_offsets: Vec<usize>,
    pub vertices: Vec<u32>,
}

impl PolyhedronFaces {
    /// Appends the faces of polyhedron `cell` (cells must come in ascending order).
    pub fn push<'f>(&mut self, cell: usize, faces: impl IntoIterator<Item = &'f [u32]>) {
        if self.cell_faces.is_empty() {
            self.cell_faces.push(0);
            self.face_offsets.push(0);
        }
        self.cells.push(cell);
        for face in faces {
            self.vertices.extend_from_slice(face);
            self.face_offsets.push(self.vertices.len());
        }
        self.cell_faces.push(self.face_offsets.len() - 1);
    }

    /// The faces of polyhedron `p` (the `p`-th polyhedron, not cell `p`).
    pub fn faces(&self, p: usize) -> impl Iterator<Item = &[u32]> {
        (self.cell_faces[p]..self.cell_faces[p + 1])
            .map(move |f| &self.vertices[self.face_offsets[f]..self.face_offsets[f + 1]])
    }
}

/// VTK's ghost bits (`vtkDataSetAttributes`): a duplicated or hidden cell, a hidden point.
const DUPLICATECELL: u8 = 1;
const HIDDENCELL: u8 = 32;
const HIDDENPOINT: u8 = 2;
const GHOST_ARRAY: &str = "vtkGhostType";

/// VTK's name of a cell type and its dimension, or `None` for a number VTK does not define (the table is
/// [`tetray::cells::cell_type_info`]'s).
pub fn cell_type_info(cell_type: u8) -> Option<(&'static str, u8)> {
    tetray::cells::cell_type_info(cell_type)
}

/// Prints a reader's warnings the way [`crate::read`] always has: `warning: FILE: MESSAGE` on stderr.
pub(crate) fn print_warnings(file: &str, report: &ReadReport) {
    for message in &report.warnings {
        eprintln!("warning: {file}: {message}");
    }
}

impl UnstructuredGrid {
    pub fn num_cells(&self) -> usize {
        self.cell_types.len()
    }

    /// Cell `i`'s type and point indices.
    pub fn cell(&self, i: usize) -> (u8, &[u32]) {
        (self.cell_types[i], &self.connectivity[self.cell_offsets.range(i)])
    }

    /// Converts to a tetrahedral mesh (see [`crate`] for which cells are kept and how they are split);
    /// `file` names the file in errors and in the warnings printed on stderr.
    pub fn into_mesh(self, file: &str) -> Result<Mesh, ReadError> {
        let (mesh, report) = self.into_mesh_with_report(file)?;
        print_warnings(file, &report);
        Ok(mesh)
    }

    /// As [`Self::into_mesh`], returning the warnings and the cell counts instead of printing them.
    pub fn into_mesh_with_report(self, file: &str) -> Result<(Mesh, ReadReport), ReadError> {
        let mut report = ReadReport::default();
        let mesh = self.into_mesh_located(file, &|_| None, &mut report)?;
        Ok((mesh, report))
    }

    /// As [`Self::into_mesh`], with `locate(i)` saying where in the file cell `i` is. Warnings go to
    /// `report`, and so do the cell counts unless the reader gave its own (in its format's names).
    pub(crate) fn into_mesh_located(
        mut self,
        file: &str,
        locate: &dyn Fn(usize) -> Option<Location>,
        report: &mut ReadReport,
    ) -> Result<Mesh, ReadError> {
        crate::cancel::check(file)?;
        if report.cell_counts.is_empty() {
            let mut counts = [0usize; 256];
            self.cell_types.iter().for_each(|&t| counts[t as usize] += 1);
            report.cell_counts = (0..256)
                .filter(|&t| counts[t] > 0)
                .map(|t| (cell_type_info(t as u8).map_or("?", |(name, _)| name).to_string(), counts[t]))
                .collect();
        }
        let dropped = self.ghost_cells();
        let n_cells = self.num_cells();
        // Polyhedra become tetrahedra here (with added points); `origin[c]` is the file's cell of cell c.
        let origin = if self.cell_types.contains(&vtk::POLYHEDRON) {
            let (origin, flat) = self.split_polyhedra().map_err(|(cell, message)| {
                ReadError::new(file, locate(cell), format!("cell {cell} is a polyhedron (VTK type 42): {message}"))
            })?;
            if flat > 0 {
                report.warn(format!("{flat} tetrahedra of zero volume dropped from polyhedra"));
            }
            origin
        } else {
            Vec::new()
        };
        let mut built = self.cells_into_mesh().map_err(|e| {
            let e = renumber(e, &origin);
            ReadError::new(file, e.cell().and_then(locate), e.to_string())
        })?;
        crate::cancel::check(file)?;
        report.warnings.extend(std::mem::take(&mut built.warnings));
        let Some(dropped) = dropped else { return Ok(built.mesh) };
        // Drop the ghosts' tetrahedra after the split, so that the other cells are split as they would be.
        let keep: Vec<bool> = built
            .mesh
            .tets()
            .iter()
            .enumerate()
            .map(|(t, _)| {
                let c = built.cell_of(t);
                !dropped[origin.get(c).map_or(c, |&o| o as usize)]
            })
            .collect();
        let n_dropped = dropped.iter().filter(|&&d| d).count();
        if keep.iter().all(|&k| !k) {
            return Err(ReadError::new(
                file,
                locate(0),
                format!("all {n_cells} cells are ghost or hidden cells ({GHOST_ARRAY}): nothing is left to render"),
            ));
        }
        report.warn(format!(
            "{n_dropped} of {n_cells} cells dropped as ghost or hidden cells ({GHOST_ARRAY} flags them, or a point of theirs)"
        ));
        let mesh = built.mesh;
        let tets = mesh.tets().iter().zip(&keep).filter(|(_, &k)| k).map(|(t, _)| *t).collect();
        let mut kept =
            Mesh::new(mesh.points().to_vec(), tets).map_err(|e| ReadError::new(file, None, e.to_string()))?;
        for field in mesh.fields() {
            let values = match field.association {
                tetray::Association::Point => field.values.clone(),
                tetray::Association::Cell => {
                    field.values.iter().zip(&keep).filter(|(_, &k)| k).map(|(v, _)| *v).collect()
                }
            };
            kept.add_field(Field { name: field.name.clone(), association: field.association, values })
                .map_err(|e| ReadError::new(file, None, e.to_string()))?;
        }
        Ok(kept)
    }

    /// The cells as a tetrahedral mesh: straight from the connectivity when every cell is a linear
    /// tetrahedron of 4 nodes (most large files), through [`mesh_from_cells`]'s split otherwise.
    fn cells_into_mesh(self) -> Result<tetray::cells::CellMesh, CellMeshError> {
        let n_cells = self.num_cells();
        let all_tets = self.cell_offsets == CellOffsets::Uniform(4)
            && self.connectivity.len() == 4 * n_cells
            && self.cell_types.iter().all(|&t| t == vtk::TETRA);
        if all_tets {
            return tetray::cells::mesh_from_tets(
                self.points,
                tets_of(self.connectivity),
                self.point_data,
                self.cell_data,
            );
        }
        let offsets = self.cell_offsets.listed(n_cells);
        let cells = VtkCells { types: &self.cell_types, offsets: &offsets, connectivity: &self.connectivity };
        mesh_from_cells(self.points, cells, self.point_data, self.cell_data)
    }

    /// Takes the `vtkGhostType` arrays out of the data and returns which cells they drop, if any.
    fn ghost_cells(&mut self) -> Option<Vec<bool>> {
        let take = |arrays: &mut Vec<DataArray>| {
            let i = arrays.iter().position(|a| a.name == GHOST_ARRAY && a.components == 1)?;
            Some(arrays.remove(i).values)
        };
        let (cell_ghosts, point_ghosts) = (take(&mut self.cell_data), take(&mut self.point_data));
        if cell_ghosts.is_none() && point_ghosts.is_none() {
            return None;
        }
        let bits = |v: f64| if (0.0..=255.0).contains(&v) { v as u8 } else { 0 };
        let hidden_point = |p: u32| {
            point_ghosts.as_ref().is_some_and(|g| g.get(p as usize).is_some_and(|&v| bits(v) & HIDDENPOINT != 0))
        };
        let dropped = (0..self.num_cells())
            .map(|c| {
                let flagged = cell_ghosts
                    .as_ref()
                    .is_some_and(|g| g.get(c).is_some_and(|&v| bits(v) & (DUPLICATECELL | HIDDENCELL) != 0));
                flagged || self.cell(c).1.iter().any(|&p| hidden_point(p))
            })
            .collect();
        Some(dropped)
    }

    /// Replaces every polyhedron by its tetrahedra (VTK type 10 cells), adding the face and cell points and
    /// their point data, and repeating the cell data; returns the file's cell of each new cell and the
    /// number of flat tets dropped, or the polyhedron at fault and why.
    fn split_polyhedra(&mut self) -> Result<(Vec<u32>, usize), (usize, String)> {
        let n_points = self.points.len();
        let faces = std::mem::take(&mut self.polyhedra);
        let mut polyhedron_of_cell = HashMap::new();
        for (p, &c) in faces.cells.iter().enumerate() {
            polyhedron_of_cell.insert(c, p);
        }
        // Each added point is the mean of these original points (positions and point data alike).
        let mut recipes: Vec<Vec<u32>> = Vec::new();
        let mut face_points: HashMap<Vec<u32>, u32> = HashMap::new();
        let (mut types, mut offsets, mut connectivity, mut origin) = (Vec::new(), vec![0], Vec::new(), Vec::new());
        let mut flat = 0;
        for c in 0..self.num_cells() {
            let (t, nodes) = self.cell(c);
            if t != vtk::POLYHEDRON {
                types.push(t);
                connectivity.extend_from_slice(nodes);
                offsets.push(connectivity.len());
                origin.push(c as u32);
                continue;
            }
            let p = *polyhedron_of_cell.get(&c).ok_or((c, "the file gives no faces for it".to_string()))?;
            let mut vertices: Vec<u32> = faces.faces(p).flatten().copied().collect();
            vertices.sort_unstable();
            vertices.dedup();
            if faces.faces(p).count() < 4 || vertices.len() < 4 {
                return Err((
                    c,
                    format!("{} faces on {} vertices do not enclose a volume", faces.faces(p).count(), vertices.len()),
                ));
            }
            let centre = (n_points + recipes.len()) as u32;
            recipes.push(vertices);
            let centre_at = centroid(&self.points, &recipes[recipes.len() - 1]);
            for face in faces.faces(p) {
                let mut triangles = Vec::with_capacity(face.len());
                if face.len() == 3 {
                    triangles.push([face[0], face[1], face[2]]);
                } else {
                    let mut key = face.to_vec();
                    key.sort_unstable();
                    let next = (n_points + recipes.len()) as u32;
                    let point = *face_points.entry(key).or_insert(next);
                    if point == next {
                        recipes.push(face.to_vec());
                    }
                    for i in 0..face.len() {
                        triangles.push([point, face[i], face[(i + 1) % face.len()]]);
                    }
                }
                for [a, b, d] in triangles {
                    let at = |v: u32| {
                        if (v as usize) < n_points {
                            self.points[v as usize]
                        } else {
                            centroid(&self.points, &recipes[v as usize - n_points])
                        }
                    };
                    let volume6 = orient(at(a), at(b), at(d), centre_at);
                    let tet = if volume6 > 0.0 {
                        [a, b, d, centre]
                    } else if volume6 < 0.0 {
                        [a, d, b, centre]
                    } else {
                        flat += 1;
                        continue;
                    };
                    types.push(vtk::TETRA);
                    connectivity.extend_from_slice(&tet);
                    offsets.push(connectivity.len());
                    origin.push(c as u32);
                }
            }
        }
        for recipe in &recipes {
            self.points.push(centroid(&self.points[..n_points], recipe));
        }
        for array in &mut self.point_data {
            let k = array.components;
            if array.values.len() != n_points * k {
                continue; // a wrong length is the mesh's error to report
            }
            for recipe in &recipes {
                for j in 0..k {
                    let sum: f64 = recipe.iter().map(|&v| array.values[v as usize * k + j]).sum();
                    array.values.push(sum / recipe.len() as f64);
                }
            }
        }
        for array in &mut self.cell_data {
            let k = array.components;
            if array.values.len() == self.cell_types.len() * k {
                array.values =
                    origin.iter().flat_map(|&c| array.values[c as usize * k..(c as usize + 1) * k].to_vec()).collect();
            }
        }
        (self.cell_types, self.cell_offsets, self.connectivity) = (types, CellOffsets::Listed(offsets), connectivity);
        Ok((origin, flat))
    }
}

/// A connectivity of 4 nodes per cell as tetrahedra: the same allocation where its capacity allows
/// (the readers size it exactly), a copy otherwise.
fn tets_of(connectivity: Vec<u32>) -> Vec<[u32; 4]> {
    match bytemuck::allocation::try_cast_vec(connectivity) {
        Ok(tets) => tets,
        Err((_, connectivity)) => connectivity.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect(),
    }
}

/// The mean of some points.
fn centroid(points: &[[f64; 3]], of: &[u32]) -> [f64; 3] {
    let mut sum = [0.0; 3];
    for &v in of {
        (0..3).for_each(|a| sum[a] += points[v as usize][a]);
    }
    sum.map(|s| s / of.len() as f64)
}

/// Six times the signed volume of the tet (a, b, c, d), as [`Mesh::signed_volume6`] computes it.
fn orient(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> f64 {
    let sub = |p: [f64; 3], q: [f64; 3]| [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
    let (u, v, w) = (sub(b, a), sub(c, a), sub(d, a));
    u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) + u[2] * (v[0] * w[1] - v[1] * w[0])
}

/// An error of the split cells, with the cell numbered as in the file (`origin` maps split cells to the
/// file's; empty when nothing was split before).
fn renumber(mut e: CellMeshError, origin: &[u32]) -> CellMeshError {
    let cell = match &mut e {
        CellMeshError::Cells(
            CellError::BadOffsets { cell, .. }
            | CellError::UnknownType { cell, .. }
            | CellError::Unsupported { cell, .. }
            | CellError::NodeCount { cell, .. }
            | CellError::RepeatedVertex { cell, .. },
        ) => cell,
        CellMeshError::Mesh(MeshError::IndexOutOfRange { cell, .. } | MeshError::RepeatedVertex { cell, .. }) => cell,
        _ => return e,
    };
    if let Some(&o) = origin.get(*cell) {
        *cell = o as usize;
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_tets() -> UnstructuredGrid {
        UnstructuredGrid {
            points: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0]],
            cell_offsets: CellOffsets::Listed(vec![0, 4, 7, 11]),
            connectivity: vec![0, 1, 2, 3, 0, 1, 2, 1, 2, 3, 4],
            cell_types: vec![VTK_TETRA, 5, VTK_TETRA],
            point_data: vec![DataArray { name: "v".into(), components: 3, values: (0..15).map(f64::from).collect() }],
            cell_data: vec![DataArray { name: "v".into(), components: 1, values: vec![10.0, 20.0, 30.0] }],
            ..Default::default()
        }
    }

    #[test]
    fn uniform_offsets_stay_uniform_until_a_piece_is_not() {
        let mut offsets = CellOffsets::default();
        offsets.push_uniform(4, 0, 2);
        assert_eq!(offsets, CellOffsets::Uniform(4));
        offsets.push_uniform(4, 2, 3);
        assert_eq!(offsets, CellOffsets::Uniform(4));
        assert_eq!((offsets.range(4), offsets.cells(20)), (16..20, 5));
        // A piece of 8-node cells after 5 tets: the list is written out and goes on.
        offsets.push_uniform(8, 5, 2);
        assert_eq!(offsets, CellOffsets::Listed(vec![0, 4, 8, 12, 16, 20, 28, 36]));
        assert_eq!((offsets.range(6), offsets.cells(36)), (28..36, 7));
        let mut offsets = CellOffsets::Uniform(4);
        offsets.as_listed_mut(2).push(11);
        assert_eq!(offsets, CellOffsets::Listed(vec![0, 4, 8, 11]));
        assert_eq!(CellOffsets::Uniform(4).listed(3).as_ref(), [0, 4, 8, 12]);
    }

    #[test]
    fn all_tetrahedra_take_the_straight_path_with_the_same_result() {
        let points = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0]];
        let grid = |cell_offsets| UnstructuredGrid {
            points: points.clone(),
            cell_offsets,
            connectivity: vec![0, 1, 2, 3, 1, 2, 3, 4],
            cell_types: vec![VTK_TETRA, VTK_TETRA],
            cell_data: vec![DataArray { name: "c".into(), components: 1, values: vec![1.0, 2.0] }],
            ..Default::default()
        };
        let straight = grid(CellOffsets::Uniform(4)).into_mesh("t").unwrap();
        let split = grid(CellOffsets::Listed(vec![0, 4, 8])).into_mesh("t").unwrap();
        assert_eq!((straight.points(), straight.tets()), (split.points(), split.tets()));
        assert_eq!((straight.fields(), straight.bounds()), (split.fields(), split.bounds()));
        // Errors name the same cell either way.
        let mut bad = grid(CellOffsets::Uniform(4));
        bad.connectivity[7] = 2;
        let e = bad.into_mesh("t").unwrap_err();
        let mut bad = grid(CellOffsets::Listed(vec![0, 4, 8]));
        bad.connectivity[7] = 2;
        assert_eq!(e.message, bad.into_mesh("t").unwrap_err().message);
        assert!(e.message.contains("cell 1 (tetrahedron) uses the same point twice"), "{e}");
    }

    #[test]
    fn lower_dimensional_cells_are_skipped_and_cell_data_follows() {
        let mesh = two_tets().into_mesh("t").unwrap();
        assert_eq!(mesh.tets(), &[[0, 1, 2, 3], [1, 2, 3, 4]]);
        let names: Vec<_> = mesh.fields().iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["v", "v_x", "v_y", "v_z", "v_cell"]);
        assert_eq!(mesh.field("v_cell").unwrap().values, vec![10.0, 30.0]);
        assert_eq!(mesh.field("v_y").unwrap().values, vec![1.0, 4.0, 7.0, 10.0, 13.0]);
        assert!((mesh.field("v").unwrap().values[1] - (9.0f64 + 16.0 + 25.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn quadratic_tets_keep_their_corners() {
        let mut grid = two_tets();
        grid.points.extend([[0.5, 0.0, 0.0]; 6]);
        grid.connectivity.splice(7..11, [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]);
        grid.cell_offsets.as_listed_mut(3)[3] = 17;
        grid.cell_types[2] = VTK_QUADRATIC_TETRA;
        grid.point_data.clear();
        let mesh = grid.into_mesh("t").unwrap();
        assert_eq!(mesh.tets(), &[[0, 1, 2, 3], [1, 2, 3, 4]]);
        assert_eq!(mesh.points().len(), 11);
        let mut grid = two_tets();
        grid.cell_types[2] = VTK_QUADRATIC_TETRA;
        assert!(grid.into_mesh("t").unwrap_err().message.contains("has 10 points, but it lists 4"));
    }

    #[test]
    fn other_3d_cells_are_refused_by_name() {
        let mut grid = two_tets();
        grid.cell_types[2] = 12;
        let e = grid.into_mesh("t").unwrap_err();
        assert!(e.message.contains("cell 2 is a hexahedron"), "{e}");
        let mut grid = two_tets();
        grid.cell_types[1] = 99;
        assert!(grid.into_mesh("t").unwrap_err().message.contains("not a VTK cell type"));
        let mut grid = two_tets();
        grid.connectivity[3] = 0;
        assert!(grid.into_mesh("t").unwrap_err().message.contains("same point twice"));
        let mut grid = two_tets();
        grid.cell_types = vec![5, 5, 5];
        let e = grid.into_mesh("t").unwrap_err();
        assert!(
            e.message
                .contains("expected 3D cells (tetrahedra, hexahedra, wedges, pyramids, ...), found only 3 triangles"),
            "{e}"
        );
        let mut grid = two_tets();
        grid.cell_types[0] = 42;
        assert!(grid.into_mesh("t").unwrap_err().message.contains("cell 0 is a polyhedron (VTK type 42)"));
    }

    #[test]
    fn hexahedra_and_wedges_are_split_and_reported() {
        // A unit cube as a hexahedron, and a wedge on its top face; then a collapsed hexahedron (a wedge).
        let mut points: Vec<[f64; 3]> =
            (0..8).map(|c| [(c & 1) as f64, ((c >> 1) & 1) as f64, (c >> 2) as f64]).collect();
        points.extend((0..4).map(|c| [(c & 1) as f64, (c >> 1) as f64, 2.0]));
        // Points are numbered x fastest, so the VTK hexahedron is 0 1 3 2 4 5 7 6. Above it, the top face is
        // cut by the rule's diagonal 4-7 into a wedge and a hexahedron collapsed into a wedge.
        let hex = [0, 1, 3, 2, 4, 5, 7, 6];
        let wedge = [4, 7, 5, 8, 11, 9];
        let collapsed = [4, 7, 6, 6, 8, 11, 10, 10];
        let grid = UnstructuredGrid {
            points,
            cell_offsets: CellOffsets::Listed(vec![0, 8, 14, 22, 25]),
            connectivity: hex.iter().chain(&wedge).chain(&collapsed).chain(&[0, 1, 2]).copied().collect(),
            cell_types: vec![12, 13, 12, 5],
            point_data: vec![],
            cell_data: vec![DataArray { name: "c".into(), components: 1, values: vec![1.0, 2.0, 3.0, 4.0] }],
            ..Default::default()
        };
        let (mesh, report) = grid.into_mesh_with_report("t").unwrap();
        let counts: Vec<(&str, usize)> = report.cell_counts.iter().map(|(n, c)| (n.as_str(), *c)).collect();
        assert_eq!(counts, [("triangle", 1), ("hexahedron", 2), ("wedge", 1)]);
        assert!(report.warnings.iter().any(|w| w == "skipped 1 triangle: only 3D cells are rendered"), "{report:?}");
        assert!(report.warnings.iter().any(|w| w.starts_with("1 collapsed cells")), "{report:?}");
        let per_cell: Vec<f64> = mesh.field("c").unwrap().values.clone();
        assert_eq!(per_cell.len(), mesh.tets().len());
        assert_eq!(per_cell.iter().filter(|&&v| v == 2.0).count(), 3);
        assert_eq!(per_cell.iter().filter(|&&v| v == 3.0).count(), 3);
        let volume: f64 = (0..mesh.tets().len()).map(|c| mesh.signed_volume6(c) / 6.0).sum();
        // The cube (1), the wedge (1/2) and the collapsed hexahedron, also a wedge (1/2); all positive.
        assert!((volume - 2.0).abs() < 1e-12, "{volume}");
        assert!((0..mesh.tets().len()).all(|c| mesh.signed_volume6(c) > 0.0));
        // Conforming: a 1 x 1 x 2 box has 10 unit squares on its boundary, two triangles each.
        assert_eq!(tetray::topology::Topology::build(&mesh).unwrap().boundary_faces().len(), 20);
        assert_eq!(count_name(2, "hexahedron"), "2 hexahedra");
        assert_eq!(count_name(3, "vertex"), "3 vertices");
    }
}
