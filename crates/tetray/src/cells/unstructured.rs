//! A mesh from VTK-style cells of any type and their arrays: the one conversion that the file readers
//! (`tetray-io`), the Python bindings and library users share, so that a mesh built from arrays renders
//! exactly like the same mesh read from a file.

use super::{cell_type_info, tetrahedralize, CellError, Split};
use crate::mesh::VertexId;
use crate::{Association, Field, Mesh, MeshError};
use std::collections::HashSet;

/// A named array of a grid: `components` values per point or per cell, tuple after tuple.
#[derive(Clone, Debug, PartialEq)]
pub struct DataArray {
    pub name: String,
    pub components: usize,
    pub values: Vec<f64>,
}

/// Cells laid out as VTK's `vtkUnstructuredGrid` (and PyVista's `UnstructuredGrid`) holds them: cell `i`
/// has the VTK type `types[i]` and the nodes `connectivity[offsets[i]..offsets[i + 1]]`, so `offsets` has
/// one more entry than there are cells.
#[derive(Clone, Copy, Debug)]
pub struct VtkCells<'a> {
    pub types: &'a [u8],
    pub offsets: &'a [usize],
    pub connectivity: &'a [VertexId],
}

/// A tetrahedral mesh made from VTK cells, with what the conversion did.
#[derive(Clone, Debug)]
pub struct CellMesh {
    /// The split cells with the arrays as fields; cell fields hold each cell's value on each of its tets.
    pub mesh: Mesh,
    /// The cell each of the mesh's tets comes from (an index into the input cells); empty when tet `t`
    /// is input cell `t` for every `t` (every cell a tetrahedron): [`CellMesh::cell_of`] reads it either way.
    pub cell_of_tet: Vec<u32>,
    /// Cells of each VTK type in the input, by ascending type.
    pub cell_counts: Vec<(u8, usize)>,
    /// What was skipped or approximated, one sentence each: lower-dimensional cells, higher-order cells
    /// taken through their corners, collapsed cells, arrays that are neither scalars nor vectors.
    pub warnings: Vec<String>,
}

impl CellMesh {
    /// The input cell that tet `t` comes from.
    pub fn cell_of(&self, t: usize) -> usize {
        self.cell_of_tet.get(t).map_or(t, |&c| c as usize)
    }
}

/// Why cells and arrays could not become a mesh.
#[derive(Debug, thiserror::Error)]
pub enum CellMeshError {
    /// A cell has an unknown or unsupported type, a wrong node count, bad offsets or a repeated point.
    #[error(transparent)]
    Cells(#[from] CellError),
    /// No cell gives a tetrahedron; `found` says what there is instead.
    #[error("expected 3D cells (tetrahedra, hexahedra, wedges, pyramids, ...), {found}")]
    NoVolume { found: String },
    /// The engine refused the mesh or a field. An index out of range names the input cell.
    #[error(transparent)]
    Mesh(#[from] MeshError),
}

impl CellMeshError {
    /// The input cell the error points at: the cell at fault, or the first cell when no cell has volume.
    pub fn cell(&self) -> Option<usize> {
        match self {
            CellMeshError::Cells(e) => e.cell(),
            CellMeshError::NoVolume { .. } => Some(0),
            CellMeshError::Mesh(MeshError::IndexOutOfRange { cell, .. }) => Some(*cell),
            CellMeshError::Mesh(_) => None,
        }
    }
}

/// Builds a tetrahedral mesh from points, VTK cells of any type and their point and cell arrays.
///
/// Cells are split by [`tetrahedralize`] (see [`crate::cells`]); cells of dimension 0 to 2 are skipped,
/// higher-order cells are taken through their corners and collapsed cells lose their flat tets, each with
/// a warning. Arrays become fields by [`add_array`]: a scalar is a field, a vector its magnitude plus
/// `NAME_x`, `NAME_y`, `NAME_z`; a cell array has one tuple per input cell and is copied to every tet of
/// its cell. Errors name the input cell where there is one.
///
/// ```
/// use tetray::cells::{mesh_from_cells, vtk, DataArray, VtkCells};
///
/// // A unit cube as a hexahedron (points 0-7, x fastest), a wedge on it (8-11 above it), a triangle.
/// let points: Vec<[f64; 3]> = (0..12).map(|c| [(c & 1) as f64, ((c >> 1) & 1) as f64, (c >> 2) as f64]).collect();
/// let cells = VtkCells {
///     types: &[vtk::HEXAHEDRON, vtk::WEDGE, 5],
///     offsets: &[0, 8, 14, 17],
///     connectivity: &[0, 1, 3, 2, 4, 5, 7, 6, 4, 7, 5, 8, 11, 9, 0, 1, 2],
/// };
/// let pressure = DataArray { name: "pressure".into(), components: 1, values: vec![1.0, 2.0, 3.0] };
/// let built = mesh_from_cells(points, cells, vec![], vec![pressure]).unwrap();
/// assert_eq!(built.cell_of_tet, [0, 0, 0, 0, 0, 0, 1, 1, 1]); // 6 tets from the hexahedron, 3 from the wedge
/// assert_eq!(built.mesh.field("pressure").unwrap().values, [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0]);
/// assert_eq!(built.warnings, ["skipped 1 triangle: only 3D cells are rendered"]);
/// ```
pub fn mesh_from_cells(
    points: Vec<[f64; 3]>,
    cells: VtkCells<'_>,
    point_data: Vec<DataArray>,
    cell_data: Vec<DataArray>,
) -> Result<CellMesh, CellMeshError> {
    let n_cells = cells.types.len();
    let split = tetrahedralize(cells.types, cells.offsets, cells.connectivity)?;
    // Every node of every cell, not only the corners kept, must be a point: a bad index is a bad cell.
    for cell in 0..n_cells {
        let nodes = &cells.connectivity[cells.offsets[cell]..cells.offsets[cell + 1]];
        if let Some(&index) = nodes.iter().find(|&&v| v as usize >= points.len()) {
            return Err(MeshError::IndexOutOfRange { cell, index: index.into(), points: points.len() }.into());
        }
    }
    let mut warnings = Vec::new();
    check_volume(&split, n_cells)?;
    warn_cells(&split, &mut warnings);
    let Split { tets, mut cell_of_tet, cell_counts, .. } = split;
    if cell_of_tet.len() == n_cells && cell_of_tet.iter().enumerate().all(|(t, &c)| c as usize == t) {
        cell_of_tet = Vec::new();
    }
    let mesh = Mesh::new(points, tets)?;
    let mesh = with_arrays(mesh, point_data, cell_data, &cell_of_tet, n_cells, &mut warnings)?;
    Ok(CellMesh { mesh, cell_of_tet, cell_counts, warnings })
}

/// As [`mesh_from_cells`] for cells that are all linear tetrahedra (VTK type 10), given as such: what a
/// reader builds when a file's cells are all tetrahedra, without the offsets and types a mixed grid needs.
/// Cell arrays have one tuple per tet; `cell_of_tet` is empty.
///
/// ```
/// use tetray::cells::{mesh_from_tets, DataArray};
///
/// let points = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
/// let density = DataArray { name: "density".into(), components: 1, values: vec![1.0, 2.0, 3.0, 4.0] };
/// let built = mesh_from_tets(points, vec![[0, 1, 2, 3]], vec![density], vec![]).unwrap();
/// assert_eq!(built.mesh.tets().len(), 1);
/// assert_eq!(built.cell_of(0), 0);
/// assert_eq!(built.cell_counts, [(10, 1)]);
/// ```
pub fn mesh_from_tets(
    points: Vec<[f64; 3]>,
    tets: Vec<[VertexId; 4]>,
    point_data: Vec<DataArray>,
    cell_data: Vec<DataArray>,
) -> Result<CellMesh, CellMeshError> {
    let n_cells = tets.len();
    if n_cells >= u32::MAX as usize {
        return Err(CellError::TooManyCells(n_cells).into());
    }
    if n_cells == 0 {
        return Err(CellMeshError::NoVolume { found: "found no cells".to_string() });
    }
    // `Mesh::new` checks what `tetrahedralize` would (indices, repeated points), naming the same cell.
    let mesh = Mesh::new(points, tets).map_err(|e| match e {
        MeshError::RepeatedVertex { cell, vertices } => {
            CellMeshError::Cells(CellError::RepeatedVertex { cell, name: "tetrahedron", vertices })
        }
        other => other.into(),
    })?;
    let mut warnings = Vec::new();
    let mesh = with_arrays(mesh, point_data, cell_data, &[], n_cells, &mut warnings)?;
    Ok(CellMesh { mesh, cell_of_tet: Vec::new(), cell_counts: vec![(super::vtk::TETRA, n_cells)], warnings })
}

/// The mesh with the arrays as fields ([`add_array`]); a cell array has one tuple per input cell and is
/// copied to every tet of its cell (`cell_of_tet`, empty for one tet per cell).
fn with_arrays(
    mut mesh: Mesh,
    point_data: Vec<DataArray>,
    cell_data: Vec<DataArray>,
    cell_of_tet: &[u32],
    n_cells: usize,
    warnings: &mut Vec<String>,
) -> Result<Mesh, CellMeshError> {
    let mut names = HashSet::new();
    for array in point_data {
        add_array(&mut mesh, array, Association::Point, &mut names, warnings)?;
    }
    for mut array in cell_data {
        let c = array.components;
        if matches!(c, 1 | 3) && array.values.len() != n_cells * c {
            let found = array.values.len() / c;
            return Err(MeshError::FieldLength {
                name: array.name,
                association: Association::Cell,
                expected: n_cells,
                found,
            }
            .into());
        }
        if !cell_of_tet.is_empty() && array.values.len() == n_cells * c {
            array.values = cell_of_tet
                .iter()
                .flat_map(|&i| array.values[i as usize * c..(i as usize + 1) * c].iter().copied())
                .collect();
        }
        add_array(&mut mesh, array, Association::Cell, &mut names, warnings)?;
    }
    Ok(mesh)
}

/// An error when the split has no tetrahedron, saying what the cells were instead.
fn check_volume(split: &Split, n_cells: usize) -> Result<(), CellMeshError> {
    if !split.tets.is_empty() {
        return Ok(());
    }
    let found = if n_cells == 0 {
        "found no cells".to_string()
    } else if split.skipped.iter().map(|s| s.1).sum::<usize>() == n_cells {
        format!("found only {}", summary(&split.skipped))
    } else {
        format!("found only collapsed cells ({}) that repeat points and have no volume", summary(&split.cell_counts))
    };
    Err(CellMeshError::NoVolume { found })
}

/// The split's warnings: skipped lower-dimensional cells, corner-only cells, collapsed cells.
fn warn_cells(split: &Split, warnings: &mut Vec<String>) {
    if !split.skipped.is_empty() {
        warnings.push(format!("skipped {}: only 3D cells are rendered", summary(&split.skipped)));
    }
    if !split.corner_only.is_empty() {
        let their = if split.corner_only.iter().map(|c| c.1).sum::<usize>() == 1 { "its" } else { "their" };
        warnings.push(format!("{} rendered through {their} corner nodes", summary(&split.corner_only)));
    }
    if split.degenerate_tets > 0 {
        let empty = if split.empty_cells > 0 {
            format!(", {} of which have no volume at all", split.empty_cells)
        } else {
            String::new()
        };
        warnings.push(format!(
            "{} collapsed cells (listing a point twice) split without their {} flat tetrahedra{empty}",
            split.degenerate_cells, split.degenerate_tets
        ));
    }
}

/// `n` cells of a VTK type, named for a message: "1 hexahedron", "2 hexahedra", "3 wedges".
pub fn count_name(n: usize, name: &str) -> String {
    if n == 1 {
        return format!("1 {name}");
    }
    let plural = if let Some(stem) = name.strip_suffix("hedron") {
        format!("{stem}hedra")
    } else if let Some(stem) = name.strip_suffix("vertex") {
        format!("{stem}vertices")
    } else {
        format!("{name}s")
    };
    format!("{n} {plural}")
}

fn summary(counts: &[(u8, usize)]) -> String {
    counts
        .iter()
        .map(|&(t, n)| count_name(n, cell_type_info(t).map_or("cell of unknown type", |(name, _)| name)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A field name not used yet: the array's own, else with the association or a number appended.
pub fn unique_name(name: &str, association: Association, names: &mut HashSet<String>) -> String {
    let base = if name.is_empty() { "unnamed" } else { name };
    let suffix = if association == Association::Point { "point" } else { "cell" };
    let mut candidate = base.to_string();
    let mut n = 1;
    while names.contains(&candidate) {
        candidate = if n == 1 { format!("{base}_{suffix}") } else { format!("{base}_{suffix}{n}") };
        n += 1;
    }
    names.insert(candidate.clone());
    candidate
}

/// Adds an array as fields under names not in `names` yet: one component becomes a field; three (a
/// vector) become its magnitude under the array's name plus `NAME_x`, `NAME_y`, `NAME_z`; other component
/// counts are skipped with a warning. Values are per point or per tet of `mesh`.
pub fn add_array(
    mesh: &mut Mesh,
    array: DataArray,
    association: Association,
    names: &mut HashSet<String>,
    warnings: &mut Vec<String>,
) -> Result<(), MeshError> {
    let make = |name: String, values: Vec<f64>| Field { name, association, values };
    match array.components {
        1 => mesh.add_field(make(unique_name(&array.name, association, names), array.values)),
        3 => {
            // On all cores: a file's vector field has millions of values.
            use rayon::prelude::*;
            let of_tuples = |f: &(dyn Fn(&[f64]) -> f64 + Sync)| {
                const RUN: usize = 1 << 14;
                let mut out = crate::memory::zeroed_for_filling(array.values.len() / 3);
                out.par_chunks_mut(RUN).zip(array.values.par_chunks(3 * RUN)).for_each(|(dst, src)| {
                    dst.iter_mut().zip(src.chunks_exact(3)).for_each(|(d, v)| *d = f(v));
                });
                out
            };
            let magnitude = of_tuples(&|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt());
            mesh.add_field(make(unique_name(&array.name, association, names), magnitude))?;
            for (axis, suffix) in ["x", "y", "z"].iter().enumerate() {
                let values = of_tuples(&|v| v[axis]);
                mesh.add_field(make(unique_name(&format!("{}_{suffix}", array.name), association, names), values))?;
            }
            Ok(())
        }
        n => {
            warnings.push(format!(
                "array '{}' has {n} components; only scalars (1) and vectors (3) become fields",
                array.name
            ));
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cells::vtk;

    /// A hexahedron (the unit cube), a wedge on its top face, a pyramid below it and a tetrahedron on the
    /// wedge, all positively oriented, and a triangle.
    fn mixed() -> (Vec<[f64; 3]>, Vec<u8>, Vec<usize>, Vec<u32>) {
        // Points 0-7 the cube and 8-11 the square above it, x fastest; 12 the pyramid's apex, 13 the tet's.
        let mut points: Vec<[f64; 3]> =
            (0..12).map(|c| [(c & 1) as f64, ((c >> 1) & 1) as f64, (c >> 2) as f64]).collect();
        points.extend([[0.5, 0.5, -1.0], [0.0, 0.0, 3.0]]);
        let cells: [(u8, &[u32]); 5] = [
            (vtk::HEXAHEDRON, &[0, 1, 3, 2, 4, 5, 7, 6]),
            (vtk::WEDGE, &[4, 7, 5, 8, 11, 9]),
            (vtk::PYRAMID, &[0, 2, 3, 1, 12]),
            (vtk::TETRA, &[8, 9, 11, 13]),
            (5, &[0, 1, 2]),
        ];
        let mut offsets = vec![0];
        let mut connectivity = vec![];
        for (_, nodes) in cells {
            connectivity.extend_from_slice(nodes);
            offsets.push(connectivity.len());
        }
        (points, cells.map(|c| c.0).to_vec(), offsets, connectivity)
    }

    #[test]
    fn mixed_cells_become_tets_with_their_cell_data_and_warnings() {
        let (points, types, offsets, connectivity) = mixed();
        let cells = VtkCells { types: &types, offsets: &offsets, connectivity: &connectivity };
        let id = DataArray { name: "id".into(), components: 1, values: vec![10.0, 11.0, 12.0, 13.0, 14.0] };
        let velocity = DataArray { name: "v".into(), components: 3, values: (0..42).map(f64::from).collect() };
        let built = mesh_from_cells(points, cells, vec![velocity], vec![id]).unwrap();
        let split = tetrahedralize(&types, &offsets, &connectivity).unwrap();
        assert_eq!(built.mesh.tets(), &split.tets[..]);
        assert_eq!(built.cell_of_tet, split.cell_of_tet);
        let per_tet: Vec<f64> = split.cell_of_tet.iter().map(|&c| 10.0 + c as f64).collect();
        assert_eq!(built.mesh.field("id").unwrap().values, per_tet);
        assert!(per_tet.contains(&13.0) && !per_tet.contains(&14.0));
        let names: Vec<&str> = built.mesh.fields().iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["v", "v_x", "v_y", "v_z", "id"]);
        assert_eq!(built.mesh.field("v_y").unwrap().values[13], 40.0);
        assert_eq!(built.warnings, ["skipped 1 triangle: only 3D cells are rendered"]);
        assert_eq!(built.cell_counts, [(5, 1), (10, 1), (12, 1), (13, 1), (14, 1)]);
        // The column's volume: the cube 1, the wedge 1/2, the pyramid 1/3, the tet 1/6; every tet positive.
        let mesh = &built.mesh;
        assert!((0..mesh.tets().len()).all(|t| mesh.signed_volume6(t) > 0.0));
        let volume: f64 = (0..mesh.tets().len()).map(|t| mesh.signed_volume6(t) / 6.0).sum();
        assert!((volume - 2.0).abs() < 1e-12, "{volume}");
    }

    #[test]
    fn errors_name_the_input_cell() {
        let (points, types, offsets, mut connectivity) = mixed();
        let build = |types: &[u8], connectivity: &[u32], cell_data: Vec<DataArray>| {
            let cells = VtkCells { types, offsets: &offsets, connectivity };
            mesh_from_cells(points.clone(), cells, vec![], cell_data).unwrap_err()
        };
        // The tetrahedron is cell 3 and its tet comes after the others' 10 or 11: the message names the cell.
        connectivity[offsets[3] + 3] = 99;
        let e = build(&types, &connectivity, vec![]);
        assert_eq!(e.to_string(), "cell 3 refers to point 99, but there are only 14 points");
        assert_eq!(e.cell(), Some(3));
        connectivity[offsets[3] + 3] = 13;
        // The nodes of skipped cells are checked too.
        connectivity[offsets[4]] = 14;
        assert_eq!(build(&types, &connectivity, vec![]).cell(), Some(4));
        connectivity[offsets[4]] = 0;
        // Cell arrays have one value per input cell, not per tet.
        let short = DataArray { name: "p".into(), components: 1, values: vec![1.0; 4] };
        let e = build(&types, &connectivity, vec![short]);
        assert_eq!(e.to_string(), "field 'p' has 4 values, but the mesh has 5 cells");
        let mut wrong = types.clone();
        wrong[1] = vtk::PYRAMID;
        let e = build(&wrong, &connectivity, vec![]);
        assert_eq!(e.to_string(), "cell 1 is a pyramid, which has 5 points, but it lists 6");
        assert_eq!(e.cell(), Some(1));
        let e = build(&[5, 5, 9, 1, 3], &connectivity, vec![]);
        assert_eq!(
            e.to_string(),
            "expected 3D cells (tetrahedra, hexahedra, wedges, pyramids, ...), found only 1 vertex, 1 line, \
             2 triangles, 1 quad"
        );
        assert_eq!(e.cell(), Some(0));
    }
}
