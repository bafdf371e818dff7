//! An unstructured grid as VTK files store it (points, cells of any VTK type, named arrays), and its
//! conversion to a tetrahedral [`Mesh`]: the one place that decides which cell types become tetrahedra
//! and how arrays become fields, shared by the legacy VTK and the VTU readers.

use crate::error::{Location, ReadError};
use std::collections::{BTreeMap, HashSet};
use tetray::{Association, Field, Mesh, MeshError};

pub const VTK_TETRA: u8 = 10;
pub const VTK_QUADRATIC_TETRA: u8 = 24;

/// A named array with `components` values per point or per cell, tuple after tuple.
#[derive(Clone, Debug, PartialEq)]
pub struct DataArray {
    pub name: String,
    pub components: usize,
    pub values: Vec<f64>,
}

/// The cells of a file before conversion to tetrahedra. Every connectivity entry is a valid point index
/// (the readers check that); cell types are VTK's numbers.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UnstructuredGrid {
    pub points: Vec<[f64; 3]>,
    /// `cell_offsets[i]..cell_offsets[i + 1]` is cell `i`'s range in `connectivity`; one more entry than
    /// there are cells, starting at 0.
    pub cell_offsets: Vec<usize>,
    pub connectivity: Vec<u32>,
    pub cell_types: Vec<u8>,
    pub point_data: Vec<DataArray>,
    pub cell_data: Vec<DataArray>,
}

/// VTK's name of a cell type and its dimension, or `None` for a number VTK does not define.
pub fn cell_type_info(cell_type: u8) -> Option<(&'static str, u8)> {
    Some(match cell_type {
        0 => ("empty cell", 0),
        1 => ("vertex", 0),
        2 => ("poly-vertex", 0),
        3 => ("line", 1),
        4 => ("poly-line", 1),
        5 => ("triangle", 2),
        6 => ("triangle strip", 2),
        7 => ("polygon", 2),
        8 => ("pixel", 2),
        9 => ("quad", 2),
        10 => ("tetrahedron", 3),
        11 => ("voxel", 3),
        12 => ("hexahedron", 3),
        13 => ("wedge", 3),
        14 => ("pyramid", 3),
        15 => ("pentagonal prism", 3),
        16 => ("hexagonal prism", 3),
        21 => ("quadratic edge", 1),
        22 => ("quadratic triangle", 2),
        23 => ("quadratic quad", 2),
        24 => ("quadratic tetrahedron", 3),
        25 => ("quadratic hexahedron", 3),
        26 => ("quadratic wedge", 3),
        27 => ("quadratic pyramid", 3),
        28 => ("biquadratic quad", 2),
        29 => ("triquadratic hexahedron", 3),
        30 => ("quadratic-linear quad", 2),
        31 => ("quadratic-linear wedge", 3),
        32 => ("biquadratic-quadratic wedge", 3),
        33 => ("biquadratic-quadratic hexahedron", 3),
        34 => ("biquadratic triangle", 2),
        35 => ("cubic line", 1),
        36 => ("quadratic polygon", 2),
        37 => ("triquadratic pyramid", 3),
        41 => ("convex point set", 3),
        42 => ("polyhedron", 3),
        51 => ("parametric curve", 1),
        52 => ("parametric surface", 2),
        53 => ("parametric tri-surface", 2),
        54 => ("parametric quad-surface", 2),
        55 => ("parametric tetrahedron", 3),
        56 => ("parametric hexahedron", 3),
        60 => ("higher-order edge", 1),
        61 => ("higher-order triangle", 2),
        62 => ("higher-order quad", 2),
        63 => ("higher-order polygon", 2),
        64 => ("higher-order tetrahedron", 3),
        65 => ("higher-order wedge", 3),
        66 => ("higher-order pyramid", 3),
        67 => ("higher-order hexahedron", 3),
        68 => ("Lagrange curve", 1),
        69 => ("Lagrange triangle", 2),
        70 => ("Lagrange quadrilateral", 2),
        71 => ("Lagrange tetrahedron", 3),
        72 => ("Lagrange hexahedron", 3),
        73 => ("Lagrange wedge", 3),
        74 => ("Lagrange pyramid", 3),
        75 => ("Bezier curve", 1),
        76 => ("Bezier triangle", 2),
        77 => ("Bezier quadrilateral", 2),
        78 => ("Bezier tetrahedron", 3),
        79 => ("Bezier hexahedron", 3),
        80 => ("Bezier wedge", 3),
        81 => ("Bezier pyramid", 3),
        _ => return None,
    })
}

pub(crate) fn warn(file: &str, message: &str) {
    eprintln!("warning: {file}: {message}");
}

impl UnstructuredGrid {
    pub fn num_cells(&self) -> usize {
        self.cell_types.len()
    }

    /// Cell `i`'s type and point indices.
    pub fn cell(&self, i: usize) -> (u8, &[u32]) {
        (self.cell_types[i], &self.connectivity[self.cell_offsets[i]..self.cell_offsets[i + 1]])
    }

    /// Converts to a tetrahedral mesh (see [`crate`] for which cells are kept); `file` names the file in
    /// errors and warnings.
    pub fn into_mesh(self, file: &str) -> Result<Mesh, ReadError> {
        self.into_mesh_located(file, &|_| None)
    }

    /// As [`Self::into_mesh`], with `locate(i)` saying where in the file cell `i` is.
    pub(crate) fn into_mesh_located(
        self,
        file: &str,
        locate: &dyn Fn(usize) -> Option<Location>,
    ) -> Result<Mesh, ReadError> {
        let n_cells = self.num_cells();
        if self.cell_offsets.len() != n_cells + 1 {
            return Err(ReadError::new(
                file,
                None,
                format!("{} cell offsets for {n_cells} cells (expected {})", self.cell_offsets.len(), n_cells + 1),
            ));
        }
        let mut tets = Vec::with_capacity(n_cells);
        let mut kept = Vec::with_capacity(n_cells);
        let mut quadratic = 0usize;
        let mut skipped: BTreeMap<u8, usize> = BTreeMap::new();
        for i in 0..n_cells {
            let (start, end) = (self.cell_offsets[i], self.cell_offsets[i + 1]);
            let Some(nodes) = (start <= end).then(|| self.connectivity.get(start..end)).flatten() else {
                return Err(ReadError::new(
                    file,
                    locate(i),
                    format!("cell {i} has an invalid offset range {start}..{end}"),
                ));
            };
            let cell_type = self.cell_types[i];
            let Some((type_name, dimension)) = cell_type_info(cell_type) else {
                return Err(ReadError::new(
                    file,
                    locate(i),
                    format!("cell {i} has cell type {cell_type}, which is not a VTK cell type"),
                ));
            };
            let needed = match cell_type {
                VTK_TETRA => 4,
                VTK_QUADRATIC_TETRA => 10,
                _ if dimension == 3 => {
                    return Err(ReadError::new(
                        file,
                        locate(i),
                        format!(
                            "cell {i} is a {type_name} (VTK type {cell_type}): this cell type is not supported yet; \
                             only tetrahedra (10) and quadratic tetrahedra (24) can be read for now"
                        ),
                    ))
                }
                _ => {
                    *skipped.entry(cell_type).or_default() += 1;
                    continue;
                }
            };
            if nodes.len() != needed {
                return Err(ReadError::new(
                    file,
                    locate(i),
                    format!("cell {i} is a {type_name}, which has {needed} points, but it lists {}", nodes.len()),
                ));
            }
            let tet = [nodes[0], nodes[1], nodes[2], nodes[3]];
            if (0..4).any(|a| (a + 1..4).any(|b| tet[a] == tet[b])) {
                return Err(ReadError::new(
                    file,
                    locate(i),
                    format!("cell {i} ({type_name}) uses the same point twice: {tet:?}"),
                ));
            }
            if cell_type == VTK_QUADRATIC_TETRA {
                quadratic += 1;
            }
            tets.push(tet);
            kept.push(i);
        }
        let skipped_summary = skipped
            .iter()
            .map(|(&t, &n)| format!("{n} {}", cell_type_info(t).map_or("?", |(name, _)| name)))
            .collect::<Vec<_>>()
            .join(", ");
        if tets.is_empty() {
            let found = if n_cells == 0 {
                "the file has no cells".to_string()
            } else {
                format!("found only {skipped_summary} cell(s)")
            };
            return Err(ReadError::new(file, locate(0), format!("expected 3D cells (tetrahedra), {found}")));
        }
        if !skipped.is_empty() {
            warn(file, &format!("skipped {skipped_summary} cell(s): only 3D cells are rendered"));
        }
        if quadratic > 0 {
            warn(file, &format!("{quadratic} quadratic tetrahedra rendered through their corner nodes"));
        }

        let wrap = |e: MeshError, located: Option<Location>| ReadError::new(file, located, e.to_string());
        let mut mesh = Mesh::new(self.points, tets).map_err(|e| {
            let cell = match &e {
                MeshError::IndexOutOfRange { cell, .. } | MeshError::RepeatedVertex { cell, .. } => Some(kept[*cell]),
                _ => None,
            };
            wrap(e, cell.and_then(locate))
        })?;
        let mut names = HashSet::new();
        for array in self.point_data {
            add_array(&mut mesh, file, array, Association::Point, &mut names).map_err(|e| wrap(e, None))?;
        }
        for mut array in self.cell_data {
            if kept.len() != n_cells && array.values.len() == n_cells * array.components {
                let c = array.components;
                array.values = kept.iter().flat_map(|&i| array.values[i * c..(i + 1) * c].iter().copied()).collect();
            }
            add_array(&mut mesh, file, array, Association::Cell, &mut names).map_err(|e| wrap(e, None))?;
        }
        Ok(mesh)
    }
}

/// A field name not used yet: the array's own, else with the association or a number appended.
fn unique_name(name: &str, association: Association, names: &mut HashSet<String>) -> String {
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

/// One component becomes a field; three (a vector) become its magnitude under the array's name plus
/// `NAME_x`, `NAME_y`, `NAME_z`; other component counts are skipped with a warning.
pub(crate) fn add_array(
    mesh: &mut Mesh,
    file: &str,
    array: DataArray,
    association: Association,
    names: &mut HashSet<String>,
) -> Result<(), MeshError> {
    let make = |name: String, values: Vec<f64>| Field { name, association, values };
    match array.components {
        1 => mesh.add_field(make(unique_name(&array.name, association, names), array.values)),
        3 => {
            let magnitude =
                array.values.chunks_exact(3).map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).collect();
            mesh.add_field(make(unique_name(&array.name, association, names), magnitude))?;
            for (axis, suffix) in ["x", "y", "z"].iter().enumerate() {
                let values = array.values.iter().skip(axis).step_by(3).copied().collect();
                mesh.add_field(make(unique_name(&format!("{}_{suffix}", array.name), association, names), values))?;
            }
            Ok(())
        }
        n => {
            warn(
                file,
                &format!("array '{}' has {n} components; only scalars (1) and vectors (3) become fields", array.name),
            );
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_tets() -> UnstructuredGrid {
        UnstructuredGrid {
            points: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0]],
            cell_offsets: vec![0, 4, 7, 11],
            connectivity: vec![0, 1, 2, 3, 0, 1, 2, 1, 2, 3, 4],
            cell_types: vec![VTK_TETRA, 5, VTK_TETRA],
            point_data: vec![DataArray { name: "v".into(), components: 3, values: (0..15).map(f64::from).collect() }],
            cell_data: vec![DataArray { name: "v".into(), components: 1, values: vec![10.0, 20.0, 30.0] }],
        }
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
        grid.cell_offsets[3] = 17;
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
        assert!(grid.into_mesh("t").unwrap_err().message.contains("expected 3D cells"));
    }
}
