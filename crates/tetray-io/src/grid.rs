//! An unstructured grid as VTK files store it (points, cells of any VTK type, named arrays), and its
//! conversion to a tetrahedral [`Mesh`] by [`tetray::cells::mesh_from_cells`], the engine's one
//! conversion (which cell types become tetrahedra, how arrays become fields) that every reader of
//! unstructured cells (legacy VTK, VTU, Gmsh, TetGen) and the Python bindings share. This module adds
//! the file's name and the place in it to errors.

use crate::error::{Location, ReadError};
use crate::ReadReport;
use tetray::cells::{mesh_from_cells, VtkCells};
use tetray::Mesh;

pub(crate) use tetray::cells::count_name;
pub use tetray::cells::{unique_name, DataArray};

pub const VTK_TETRA: u8 = tetray::cells::vtk::TETRA;
pub const VTK_QUADRATIC_TETRA: u8 = tetray::cells::vtk::QUADRATIC_TETRA;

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
        crate::cancel::check(file)?;
        let cells = VtkCells { types: &self.cell_types, offsets: &self.cell_offsets, connectivity: &self.connectivity };
        let built = mesh_from_cells(self.points, cells, self.point_data, self.cell_data)
            .map_err(|e| ReadError::new(file, e.cell().and_then(locate), e.to_string()))?;
        if report.cell_counts.is_empty() {
            report.cell_counts = built
                .cell_counts
                .iter()
                .map(|&(t, n)| (cell_type_info(t).map_or("?", |(name, _)| name).to_string(), n))
                .collect();
        }
        crate::cancel::check(file)?;
        report.warnings.extend(built.warnings);
        Ok(built.mesh)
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
