//! An unstructured grid as VTK files store it (points, cells of any VTK type, named arrays), and its
//! conversion to a tetrahedral [`Mesh`]: the one place that decides which cell types become tetrahedra
//! (through [`tetray::cells::tetrahedralize`]) and how arrays become fields, shared by every reader of
//! unstructured cells (legacy VTK, VTU, Gmsh, TetGen).

use crate::error::{Location, ReadError};
use crate::ReadReport;
use std::collections::HashSet;
use tetray::cells::tetrahedralize;
use tetray::{Association, Field, Mesh, MeshError};

pub const VTK_TETRA: u8 = tetray::cells::vtk::TETRA;
pub const VTK_QUADRATIC_TETRA: u8 = tetray::cells::vtk::QUADRATIC_TETRA;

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

/// VTK's name of a cell type and its dimension, or `None` for a number VTK does not define (the table is
/// [`tetray::cells::cell_type_info`]'s).
pub fn cell_type_info(cell_type: u8) -> Option<(&'static str, u8)> {
    tetray::cells::cell_type_info(cell_type)
}

/// `n` cells of a VTK type, named for a message: "1 hexahedron", "2 hexahedra", "3 wedges".
pub(crate) fn count_name(n: usize, name: &str) -> String {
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
        (self.cell_types[i], &self.connectivity[self.cell_offsets[i]..self.cell_offsets[i + 1]])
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
        self,
        file: &str,
        locate: &dyn Fn(usize) -> Option<Location>,
        report: &mut ReadReport,
    ) -> Result<Mesh, ReadError> {
        let n_cells = self.num_cells();
        crate::cancel::check(file)?;
        let split = tetrahedralize(&self.cell_types, &self.cell_offsets, &self.connectivity)
            .map_err(|e| ReadError::new(file, e.cell().and_then(locate), e.to_string()))?;
        if report.cell_counts.is_empty() {
            report.cell_counts = split
                .cell_counts
                .iter()
                .map(|&(t, n)| (cell_type_info(t).map_or("?", |(name, _)| name).to_string(), n))
                .collect();
        }
        if split.tets.is_empty() {
            let found = if n_cells == 0 {
                "the file has no cells".to_string()
            } else if split.skipped.iter().map(|s| s.1).sum::<usize>() == n_cells {
                format!("found only {}", summary(&split.skipped))
            } else {
                format!(
                    "found only collapsed cells ({}) that repeat points and have no volume",
                    summary(&split.cell_counts)
                )
            };
            return Err(ReadError::new(
                file,
                locate(0),
                format!("expected 3D cells (tetrahedra, hexahedra, wedges, pyramids, ...), {found}"),
            ));
        }
        if !split.skipped.is_empty() {
            report.warn(format!("skipped {}: only 3D cells are rendered", summary(&split.skipped)));
        }
        if !split.corner_only.is_empty() {
            let their = if split.corner_only.iter().map(|c| c.1).sum::<usize>() == 1 { "its" } else { "their" };
            report.warn(format!("{} rendered through {their} corner nodes", summary(&split.corner_only)));
        }
        if split.degenerate_tets > 0 {
            let empty = if split.empty_cells > 0 {
                format!(", {} of which have no volume at all", split.empty_cells)
            } else {
                String::new()
            };
            report.warn(format!(
                "{} collapsed cells (listing a point twice) split without their {} flat tetrahedra{empty}",
                split.degenerate_cells, split.degenerate_tets
            ));
        }

        crate::cancel::check(file)?;
        let wrap = |e: MeshError, located: Option<Location>| ReadError::new(file, located, e.to_string());
        let cell_of_tet = split.cell_of_tet;
        let mut mesh = Mesh::new(self.points, split.tets).map_err(|e| {
            let cell = match &e {
                MeshError::IndexOutOfRange { cell, .. } | MeshError::RepeatedVertex { cell, .. } => {
                    Some(cell_of_tet[*cell] as usize)
                }
                _ => None,
            };
            wrap(e, cell.and_then(locate))
        })?;
        let mut names = HashSet::new();
        crate::cancel::check(file)?;
        for array in self.point_data {
            add_array(&mut mesh, array, Association::Point, &mut names, report).map_err(|e| wrap(e, None))?;
        }
        let identity = cell_of_tet.len() == n_cells && cell_of_tet.iter().enumerate().all(|(t, &c)| c as usize == t);
        for mut array in self.cell_data {
            let c = array.components;
            if !identity && array.values.len() == n_cells * c {
                array.values = cell_of_tet
                    .iter()
                    .flat_map(|&i| array.values[i as usize * c..(i as usize + 1) * c].iter().copied())
                    .collect();
            }
            add_array(&mut mesh, array, Association::Cell, &mut names, report).map_err(|e| wrap(e, None))?;
        }
        Ok(mesh)
    }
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

/// One component becomes a field; three (a vector) become its magnitude under the array's name plus
/// `NAME_x`, `NAME_y`, `NAME_z`; other component counts are skipped with a warning.
pub(crate) fn add_array(
    mesh: &mut Mesh,
    array: DataArray,
    association: Association,
    names: &mut HashSet<String>,
    report: &mut ReadReport,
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
            report.warn(format!(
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
            cell_offsets: vec![0, 8, 14, 22, 25],
            connectivity: hex.iter().chain(&wedge).chain(&collapsed).chain(&[0, 1, 2]).copied().collect(),
            cell_types: vec![12, 13, 12, 5],
            point_data: vec![],
            cell_data: vec![DataArray { name: "c".into(), components: 1, values: vec![1.0, 2.0, 3.0, 4.0] }],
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
