//! Structured VTK datasets: image data (`.vti`), rectilinear grids (`.vtr`) and structured grids
//! (`.vts`) in VTK XML, and the legacy `STRUCTURED_POINTS`, `RECTILINEAR_GRID` and `STRUCTURED_GRID`
//! datasets ([`crate::vtk_legacy`] reads those into a [`StructuredGrid`] too).
//!
//! A grid of `ni x nj x nk` points (VTK's order: i fastest, then j, then k) is read as its
//! `(ni - 1)(nj - 1)(nk - 1)` hexahedra: cell `(i, j, k)` is the hexahedron of the 8 points around it in
//! `VTK_HEXAHEDRON` order, and cells are numbered i fastest too. The hexahedra then go through
//! [`crate::grid`] like those of an unstructured file (the same split, the same fields, the same
//! `vtkGhostType` rule), so a structured file and a `.vtu` of the same hexahedra give the same mesh. A
//! grid with one point in some direction (a 2D image) has no volume cells and is refused.
//!
//! Points: image data from `WholeExtent`, `Origin`, `Spacing` and `Direction` (a row-major 3 x 3 matrix;
//! point `(i, j, k)` of the extent is `Origin + Direction (i sx, j sy, k sz)`); rectilinear grids from
//! their `<Coordinates>` (the x, y and z arrays, in that order); structured grids from `<Points>`. Arrays
//! in every encoding [`crate::vtu`] reads ([`crate::vtk_xml`] decodes both).
//!
//! A file's one piece may cover part of the `WholeExtent` (its `Extent`), as the pieces of a parallel
//! `.pvts`, `.pvtr` or `.pvti` do ([`crate::collections`] reads those and welds the pieces).
//!
//! Not supported: files of several pieces (refused).

use crate::error::{Location, ReadError};
use crate::grid::{print_warnings, CellOffsets, DataArray, UnstructuredGrid};
use crate::text::show;
use crate::vtk_xml::{child, data_arrays, read_point_and_cell_arrays, with_document, XmlFile};
use crate::ReadReport;
use roxmltree::Node;
use tetray::cells::vtk;
use tetray::Mesh;

/// A structured grid: `dims` points along i, j and k, listed i fastest, with their point arrays and the
/// arrays of the cells (one tuple per hexahedron, i fastest).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StructuredGrid {
    pub dims: [usize; 3],
    pub points: Vec<[f64; 3]>,
    pub point_data: Vec<DataArray>,
    pub cell_data: Vec<DataArray>,
}

impl StructuredGrid {
    /// The grid's hexahedra as unstructured cells (see the module documentation for their order).
    pub fn into_unstructured(self) -> UnstructuredGrid {
        let [ni, nj, nk] = self.dims;
        let id = |i: usize, j: usize, k: usize| (i + ni * (j + nj * k)) as u32;
        let n_cells = ni.saturating_sub(1) * nj.saturating_sub(1) * nk.saturating_sub(1);
        let mut connectivity = Vec::with_capacity(8 * n_cells);
        for k in 0..nk.saturating_sub(1) {
            for j in 0..nj.saturating_sub(1) {
                for i in 0..ni.saturating_sub(1) {
                    connectivity.extend([
                        id(i, j, k),
                        id(i + 1, j, k),
                        id(i + 1, j + 1, k),
                        id(i, j + 1, k),
                        id(i, j, k + 1),
                        id(i + 1, j, k + 1),
                        id(i + 1, j + 1, k + 1),
                        id(i, j + 1, k + 1),
                    ]);
                }
            }
        }
        UnstructuredGrid {
            points: self.points,
            cell_offsets: CellOffsets::Uniform(8),
            connectivity,
            cell_types: vec![vtk::HEXAHEDRON; n_cells],
            point_data: self.point_data,
            cell_data: self.cell_data,
            ..Default::default()
        }
    }

    /// Converts to a tetrahedral mesh, through [`Self::into_unstructured`]; `file` names the file in errors
    /// and in the warnings, which go to `report`.
    pub(crate) fn into_mesh_reported(self, file: &str, report: &mut ReadReport) -> Result<Mesh, ReadError> {
        self.into_unstructured().into_mesh_located(file, &|_| None, report)
    }
}

/// Checks the point counts of a structured dataset read from a file: at least 2 points in every direction
/// (else it is 2D, 1D or empty and has no volume cells), vertex ids that fit the mesh's 32 bits, and
/// memory for the points and the hexahedra. Returns the counts and the numbers of points and cells.
pub(crate) fn check_dims(
    dims: [i128; 3],
    file: &str,
    at: Option<Location>,
    what: &str,
) -> Result<([usize; 3], usize, usize), ReadError> {
    let shape = format!("{} x {} x {} points", dims[0], dims[1], dims[2]);
    let err = |message: String| ReadError::new(file, at, message);
    if dims.iter().any(|&d| d < 1) {
        return Err(err(format!("{what} is {shape}: expected at least 1 point in every direction")));
    }
    let flat = dims.iter().filter(|&&d| d == 1).count();
    if flat > 0 {
        let dimension = ["3D", "2D", "1D", "0D"][flat];
        return Err(err(format!(
            "{what} is {shape}: the dataset is {dimension}, so it has no volume cells to render (only 3D grids can be)"
        )));
    }
    let points = dims.iter().try_fold(1i128, |p, &d| p.checked_mul(d)).filter(|&p| p < u32::MAX as i128);
    let Some(points) = points else {
        return Err(err(format!("{what} is {shape}: more than the 2^32 - 1 points a mesh can number")));
    };
    let cells = (dims[0] - 1) * (dims[1] - 1) * (dims[2] - 1);
    // The points, the hexahedra's connectivity and offsets, then up to 6 tets of 16 bytes per hexahedron.
    tetray::memory::Estimate::new(format!("reading a grid of {shape}"))
        .with("its points", points as u64 * 24)
        .with("its hexahedra", cells as u64 * (32 + 8 + 1))
        .with("their tetrahedra", cells as u64 * 6 * (16 + 4))
        .check()
        .map_err(|e| err(e.to_string()))?;
    Ok((dims.map(|d| d as usize), points as usize, cells as usize))
}

/// Reads a structured VTK XML file's bytes (image data, rectilinear or structured grid); `name` names it
/// in errors and in the warnings printed on stderr.
pub fn read_bytes(bytes: &[u8], name: &str) -> Result<Mesh, ReadError> {
    let (mesh, report) = read_bytes_with_report(bytes, name)?;
    print_warnings(name, &report);
    Ok(mesh)
}

/// As [`read_bytes`], returning the warnings and cell counts instead of printing them.
pub fn read_bytes_with_report(bytes: &[u8], name: &str) -> Result<(Mesh, ReadReport), ReadError> {
    let mut report = ReadReport::default();
    let grid = read_grid_reported(bytes, name, &mut report)?;
    let mesh = grid.into_mesh_reported(name, &mut report)?;
    Ok((mesh, report))
}

/// Reads the grid as the file stores it, without converting it to tetrahedra.
pub fn read_grid(bytes: &[u8], name: &str) -> Result<StructuredGrid, ReadError> {
    read_grid_reported(bytes, name, &mut ReadReport::default())
}

fn read_grid_reported(bytes: &[u8], name: &str, report: &mut ReadReport) -> Result<StructuredGrid, ReadError> {
    with_document(bytes, name, |x, root| {
        let dataset = root.attribute("type").unwrap_or("");
        if !matches!(dataset, "ImageData" | "RectilinearGrid" | "StructuredGrid") {
            let message = if dataset == "UnstructuredGrid" {
                "expected type=\"ImageData\", \"RectilinearGrid\" or \"StructuredGrid\", found \"UnstructuredGrid\": \
                 read this file with tetray_io::vtu"
                    .to_string()
            } else {
                crate::vtu::wrong_dataset(dataset)
            };
            return Err(x.line_error(root, message));
        }
        let grid_node = child(root, dataset)
            .ok_or_else(|| x.line_error(root, format!("expected a <{dataset}> element in <VTKFile>")))?;
        let whole = extent(x, grid_node, "WholeExtent")?;
        let pieces: Vec<Node> = grid_node.children().filter(|n| n.has_tag_name("Piece")).collect();
        let piece = match pieces.as_slice() {
            [piece] => *piece,
            [] => return Err(x.line_error(grid_node, format!("expected a <Piece> element in <{dataset}>"))),
            [_, second, ..] => {
                return Err(x.line_error(
                    *second,
                    format!(
                        "{} pieces: only files of one piece (covering the WholeExtent) are supported",
                        pieces.len()
                    ),
                ))
            }
        };
        // A piece of a parallel file (.pvts, .pvtr, .pvti) covers part of the WholeExtent: its own Extent.
        let (own, what) = match piece.attribute("Extent") {
            Some(_) => (extent(x, piece, "Extent")?, "the piece's Extent"),
            None => (whole, "the WholeExtent"),
        };
        if (0..3).any(|a| own[2 * a] < whole[2 * a] || own[2 * a + 1] > whole[2 * a + 1]) {
            return Err(x.line_error(
                piece,
                format!(
                    "the piece's Extent {} is not inside the WholeExtent {}",
                    show_extent(&own),
                    show_extent(&whole)
                ),
            ));
        }
        let counts = [0, 1, 2].map(|a| i128::from(own[2 * a + 1]) - i128::from(own[2 * a]) + 1);
        let at = Some(x.location_of(if piece.attribute("Extent").is_some() { piece } else { grid_node }));
        let (dims, n_points, n_cells) = check_dims(counts, name, at, &format!("{what} {}", show_extent(&own)))?;
        let points = match dataset {
            "ImageData" => image_points(x, grid_node, &own, dims)?,
            "RectilinearGrid" => rectilinear_points(x, piece, dims)?,
            _ => {
                let node = child(piece, "Points").and_then(|p| data_arrays(p).next()).ok_or_else(|| {
                    x.line_error(piece, format!("expected a <Points> DataArray for {n_points} points"))
                })?;
                if x.components(node)? != 3 {
                    return Err(x.line_error(node, "expected the points DataArray to have NumberOfComponents=\"3\""));
                }
                let (values, at) = x.array(node, 3 * n_points as u64)?;
                if let Some(bad) = values.iter().position(|v| !v.is_finite()) {
                    let message = format!("point {} has a non-finite coordinate {}", bad / 3, values[bad]);
                    return Err(ReadError::new(name, Some(at), message));
                }
                values.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
            }
        };
        let (point_data, cell_data) = read_point_and_cell_arrays(x, piece, n_points as u64, n_cells as u64, report)?;
        Ok(StructuredGrid { dims, points, point_data, cell_data })
    })
}

fn show_extent(e: &[i64; 6]) -> String {
    format!("{} {} {} {} {} {}", e[0], e[1], e[2], e[3], e[4], e[5])
}

/// Six integers `x0 x1 y0 y1 z0 z1` from an attribute.
fn extent(x: &XmlFile, node: Node, attribute: &str) -> Result<[i64; 6], ReadError> {
    let numbers = numbers(x, node, attribute, 6)?;
    let mut out = [0i64; 6];
    for (o, v) in out.iter_mut().zip(&numbers) {
        if v.fract() != 0.0 || v.abs() > 1e15 {
            return Err(x.line_error(node, format!("expected {attribute} to be 6 integers, found {v}")));
        }
        *o = *v as i64;
    }
    for a in 0..3 {
        if out[2 * a + 1] < out[2 * a] {
            let message = format!(
                "{attribute} {}: the extent's end {} is before its start {} (negative dimension)",
                show_extent(&out),
                out[2 * a + 1],
                out[2 * a]
            );
            return Err(x.line_error(node, message));
        }
    }
    Ok(out)
}

/// `count` finite numbers from an attribute.
fn numbers(x: &XmlFile, node: Node, attribute: &str, count: usize) -> Result<Vec<f64>, ReadError> {
    let text = node.attribute(attribute).ok_or_else(|| {
        x.line_error(node, format!("expected a {attribute} attribute on <{}>", node.tag_name().name()))
    })?;
    let values: Vec<f64> = text.split_whitespace().filter_map(|t| t.parse().ok()).collect();
    if values.len() != count || text.split_whitespace().count() != count || values.iter().any(|v| !v.is_finite()) {
        return Err(x.line_error(
            node,
            format!("expected {attribute} to be {count} finite numbers, found {}", show(text.as_bytes())),
        ));
    }
    Ok(values)
}

fn image_points(x: &XmlFile, node: Node, whole: &[i64; 6], dims: [usize; 3]) -> Result<Vec<[f64; 3]>, ReadError> {
    let optional = |attribute: &str, count: usize, default: &[f64]| {
        if node.attribute(attribute).is_some() {
            numbers(x, node, attribute, count)
        } else {
            Ok(default.to_vec())
        }
    };
    let origin = optional("Origin", 3, &[0.0; 3])?;
    let spacing = optional("Spacing", 3, &[1.0; 3])?;
    let d = optional("Direction", 9, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])?;
    let mut points = Vec::with_capacity(dims.iter().product());
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let index = [i as i64 + whole[0], j as i64 + whole[2], k as i64 + whole[4]];
                let s = [0, 1, 2].map(|a| index[a] as f64 * spacing[a]);
                points.push([0, 1, 2].map(|r| origin[r] + d[3 * r] * s[0] + d[3 * r + 1] * s[1] + d[3 * r + 2] * s[2]));
            }
        }
    }
    Ok(points)
}

fn rectilinear_points(x: &XmlFile, piece: Node, dims: [usize; 3]) -> Result<Vec<[f64; 3]>, ReadError> {
    let coordinates = child(piece, "Coordinates")
        .ok_or_else(|| x.line_error(piece, "expected <Coordinates> with the x, y and z coordinate arrays"))?;
    let arrays: Vec<Node> = data_arrays(coordinates).collect();
    if arrays.len() != 3 {
        return Err(x.line_error(
            coordinates,
            format!("expected 3 DataArrays (x, y, z) in <Coordinates>, found {}", arrays.len()),
        ));
    }
    let mut axes = Vec::with_capacity(3);
    for (a, node) in arrays.iter().enumerate() {
        let (values, at) = x.array(*node, dims[a] as u64)?;
        if let Some(bad) = values.iter().position(|v| !v.is_finite()) {
            let message = format!("{} coordinate {bad} is not finite: {}", ["x", "y", "z"][a], values[bad]);
            return Err(ReadError::new(x.name, Some(at), message));
        }
        axes.push(values);
    }
    let mut points = Vec::with_capacity(dims.iter().product());
    for &z in &axes[2] {
        for &y in &axes[1] {
            points.extend(axes[0].iter().map(|&x| [x, y, z]));
        }
    }
    Ok(points)
}
