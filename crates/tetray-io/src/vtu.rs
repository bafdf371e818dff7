//! VTK XML unstructured grids (`.vtu`).
//!
//! Supported: `DataArray`s with `format="ascii"`, `"binary"` (base64, with its UInt32 or UInt64 size
//! header) and `"appended"` (`<AppendedData encoding="raw">` or `"base64"`); `header_type` UInt32/UInt64;
//! `byte_order` LittleEndian/BigEndian; `compressor="vtkZLibDataCompressor"` or `"vtkLZ4DataCompressor"`
//! (the header is `[blocks, block size, last block size, compressed sizes...]`, each block a zlib stream
//! or a raw LZ4 block, as VTK's `LZ4_compress_fast` writes it); types Int8 .. UInt64,
//! Float32, Float64; several `<Piece>`s (concatenated). `PointData`/`CellData` arrays become fields (see
//! [`crate::grid`]).
//!
//! The header and the arrays are decoded by [`crate::vtk_xml`], which the structured datasets share.
//!
//! **Speed.** A large file is mapped, not copied (see [`crate::read`]). A compressed array's blocks are
//! independent streams: they are inflated in parallel (rayon), each straight into its place. The offsets,
//! the connectivity and the cell types are inflated and converted block by block, without the array's
//! bytes in between; raw uncompressed data is converted from the file's bytes where they lie. Offsets of
//! cells with k nodes each (a file of tetrahedra: 4, 8, 12, ...) are checked without being held
//! ([`crate::grid::CellOffsets::Uniform`]), and a file of tetrahedra only has its connectivity taken as
//! the mesh's tets without a copy ([`tetray::cells::mesh_from_tets`]). Every conversion runs on all
//! cores, into memory advised as huge pages ([`tetray::memory::zeroed_for_filling`]).
//!
//! **Polyhedra** (VTK type 42) take their faces from the `<Cells>` section, in either layout VTK writes:
//! `faces` and `faceoffsets` (up to VTK 9.3: per polyhedron, its face count and then each face as its
//! vertex count and vertices; `faceoffsets` is the end of each cell's stream, -1 for other cells), or VTK
//! 9.4's `face_connectivity`, `face_offsets`, `polyhedron_to_faces` and `polyhedron_offsets` (also
//! spelled `FaceConnectivity`, ...). They are split as [`crate::grid`] describes.
//!
//! Not supported: the LZMA compressor, `String` arrays (skipped with a warning), other dataset types
//! (`PolyData` is refused: it has no volume cells; `ImageData`, `RectilinearGrid` and `StructuredGrid` are
//! [`crate::structured`]'s; the parallel `P*` files and `.vtm` blocks are [`crate::collections`]'s, whose
//! pieces are read here).

use crate::error::{Location, ReadError};
use crate::grid::{print_warnings, DataArray, PolyhedronFaces, UnstructuredGrid};
use crate::numeric::vertex_index;
use crate::text::line_of;
use crate::vtk_xml::{child, data_arrays, read_point_and_cell_arrays, with_document, LazyValues, PieceArrays, XmlFile};
use crate::ReadReport;
use roxmltree::Node;
use tetray::cells::vtk;
use tetray::Mesh;

/// Reads a VTU file's bytes; `name` names it in errors and in the warnings printed on stderr.
pub fn read_bytes(bytes: &[u8], name: &str) -> Result<Mesh, ReadError> {
    let (mesh, report) = read_bytes_with_report(bytes, name)?;
    print_warnings(name, &report);
    Ok(mesh)
}

/// As [`read_bytes`], returning the warnings and cell counts instead of printing them.
pub fn read_bytes_with_report(bytes: &[u8], name: &str) -> Result<(Mesh, ReadReport), ReadError> {
    let mut report = ReadReport::default();
    let (grid, pieces) = parse(bytes, name, &mut report)?;
    // Cell errors point at the `types` array of the piece the cell is in.
    let locate =
        |cell: usize| pieces.iter().rev().find(|(first, _)| *first <= cell).map(|&(_, line)| Location::Line(line));
    let mesh = grid.into_mesh_located(name, &locate, &mut report)?;
    Ok((mesh, report))
}

/// As [`read_bytes_with_report`], freeing the file's bytes once they are decoded, before the cells are
/// split: the bytes and the mesh are then never held at once ([`crate::read`]'s peak memory).
pub(crate) fn read_owned_with_report(
    bytes: crate::file::FileBytes,
    name: &str,
) -> Result<(Mesh, ReadReport), ReadError> {
    let mut report = ReadReport::default();
    let (grid, pieces) = parse(&bytes, name, &mut report)?;
    drop(bytes);
    let locate =
        |cell: usize| pieces.iter().rev().find(|(first, _)| *first <= cell).map(|&(_, line)| Location::Line(line));
    let mesh = grid.into_mesh_located(name, &locate, &mut report)?;
    Ok((mesh, report))
}

/// Reads the cells as the file stores them, without converting them to tetrahedra.
pub fn read_grid(bytes: &[u8], name: &str) -> Result<UnstructuredGrid, ReadError> {
    Ok(parse(bytes, name, &mut ReadReport::default())?.0)
}

fn parse(
    bytes: &[u8],
    name: &str,
    report: &mut ReadReport,
) -> Result<(UnstructuredGrid, Vec<(usize, usize)>), ReadError> {
    with_document(bytes, name, |x, root| {
        match root.attribute("type") {
            Some("UnstructuredGrid") => {}
            Some(other) => return Err(x.line_error(root, wrong_dataset(other))),
            None => return Err(x.line_error(root, "expected a type=\"UnstructuredGrid\" attribute on <VTKFile>")),
        }
        parse_grid(x, root, report)
    })
}

/// Why a VTK XML file of another dataset type is not read as an unstructured grid.
pub(crate) fn wrong_dataset(found: &str) -> String {
    match found {
        "PolyData" => "expected a volume dataset, found type=\"PolyData\": polygonal data has no volume cells to \
                       render (unstructured, structured and rectilinear grids and image data are supported)"
            .to_string(),
        "ImageData" | "RectilinearGrid" | "StructuredGrid" => format!(
            "expected type=\"UnstructuredGrid\", found \"{found}\": read this file with tetray_io::read or \
             tetray_io::structured"
        ),
        other => format!(
            "expected type=\"UnstructuredGrid\", \"StructuredGrid\", \"RectilinearGrid\" or \"ImageData\", found \
             \"{other}\": only these datasets are supported"
        ),
    }
}

fn parse_grid(
    x: &XmlFile,
    root: Node,
    report: &mut ReadReport,
) -> Result<(UnstructuredGrid, Vec<(usize, usize)>), ReadError> {
    let line = |n: Node| line_of(x.file, n.range().start);
    let err = |n: Node, message: String| x.line_error(n, message);
    let grid_node =
        child(root, "UnstructuredGrid").ok_or_else(|| err(root, "expected an <UnstructuredGrid> element".into()))?;
    let mut grid = UnstructuredGrid::default();
    let mut piece_types = Vec::new();
    let mut piece_arrays: Vec<PieceArrays> = Vec::new();
    for piece in grid_node.children().filter(|n| n.has_tag_name("Piece")) {
        piece_types.push((grid.num_cells(), line(piece)));
        piece_arrays.push(read_piece(x, piece, &mut grid, &mut piece_types, report)?);
    }
    if piece_arrays.is_empty() {
        return Err(err(grid_node, "expected a <Piece> element in <UnstructuredGrid>".into()));
    }
    (grid.point_data, grid.cell_data) = merge_piece_arrays(piece_arrays, report);
    Ok((grid, piece_types))
}

/// One piece's arrays as the mesh's; with several pieces, only arrays every piece has are kept.
fn merge_piece_arrays(mut pieces: Vec<PieceArrays>, report: &mut ReadReport) -> PieceArrays {
    if pieces.len() == 1 {
        return pieces.pop().expect("one piece, checked above");
    }
    let mut merge = |select: &dyn Fn(&PieceArrays) -> &Vec<DataArray>| -> Vec<DataArray> {
        let mut out = Vec::new();
        for first in select(&pieces[0]) {
            let matching: Vec<&DataArray> = pieces
                .iter()
                .filter_map(|p| select(p).iter().find(|a| a.name == first.name && a.components == first.components))
                .collect();
            if matching.len() == pieces.len() {
                let values = matching.iter().flat_map(|a| a.values.iter().copied()).collect();
                out.push(DataArray { name: first.name.clone(), components: first.components, values });
            } else {
                report.warn(format!("array '{}' is missing from some pieces and was dropped", first.name));
            }
        }
        out
    };
    (merge(&|p| &p.0), merge(&|p| &p.1))
}

fn read_piece(
    x: &XmlFile,
    piece: Node,
    grid: &mut UnstructuredGrid,
    piece_types: &mut [(usize, usize)],
    report: &mut ReadReport,
) -> Result<PieceArrays, ReadError> {
    let n_points = x.count_attribute(piece, "NumberOfPoints")?;
    let n_cells = x.count_attribute(piece, "NumberOfCells")?;
    let base = grid.points.len();
    if n_points > 0 {
        let points = child(piece, "Points")
            .and_then(|p| data_arrays(p).next())
            .ok_or_else(|| x.line_error(piece, format!("expected a <Points> DataArray for {n_points} points")))?;
        if x.components(points)? != 3 {
            return Err(x.line_error(points, "expected the points DataArray to have NumberOfComponents=\"3\""));
        }
        let count = n_points.checked_mul(3).ok_or_else(|| x.line_error(piece, "too many points"))?;
        let (values, at) = x.values(points, count)?;
        let points = values.points().map_err(|bad| {
            let message = format!("point {} has a non-finite coordinate {}", bad / 3, values.get(bad));
            ReadError::new(x.name, Some(at), message)
        })?;
        if grid.points.is_empty() {
            grid.points = points;
        } else {
            grid.points.extend_from_slice(&points);
        }
    }
    let total_points = grid.points.len();
    if total_points > u32::MAX as usize {
        return Err(x.line_error(piece, format!("{total_points} points is too many (at most {})", u32::MAX)));
    }
    if n_cells > 0 {
        let cells = child(piece, "Cells")
            .ok_or_else(|| x.line_error(piece, format!("expected <Cells> for {n_cells} cells")))?;
        let named = |wanted: &str| {
            data_arrays(cells)
                .find(|n| n.attribute("Name") == Some(wanted))
                .ok_or_else(|| x.line_error(cells, format!("expected a DataArray named \"{wanted}\" in <Cells>")))
        };
        let (offsets_node, connectivity_node, types_node) =
            (named("offsets")?, named("connectivity")?, named("types")?);
        if let Some(entry) = piece_types.last_mut() {
            entry.1 = line_of(x.file, types_node.range().start);
        }
        let (raw_offsets, at) = x.lazy_values(offsets_node, n_cells)?;
        let start = grid.connectivity.len();
        let cells_before = grid.num_cells();
        // Cells of k nodes each (a file of tetrahedra: 4) need no list: offset i is k (i + 1). Looked at
        // without holding the offsets.
        let k = raw_offsets.get(0);
        let uniform = n_cells > 0
            && k >= 1.0
            && k.fract() == 0.0
            && raw_offsets.check_parallel(|i, o| o.whole_below(u64::MAX) == Some(k as u64 * (i as u64 + 1))).is_ok();
        let n_connectivity = if uniform {
            grid.cell_offsets.push_uniform(k as usize, cells_before, n_cells as usize);
            n_cells * k as u64
        } else {
            // Compressed offsets that are not uniform are inflated again, whole (mixed cells are rarer
            // and smaller than tetrahedral files).
            let raw_offsets = match raw_offsets {
                LazyValues::Ready(values) => values,
                LazyValues::Compressed(_) => x.values(offsets_node, n_cells)?.0,
            };
            let offsets = grid.cell_offsets.as_listed_mut(cells_before);
            let mut previous = 0;
            // Straight into the grid's offsets, as the grid's (after the pieces before), each checked not
            // to decrease.
            raw_offsets
                .map_extend(offsets, |o| {
                    let o = o.whole_below(u64::MAX).filter(|&o| o >= previous)?;
                    previous = o;
                    usize::try_from(o).ok()?.checked_add(start)
                })
                .map_err(|i| {
                    let previous = if i == 0 { 0.0 } else { raw_offsets.get(i - 1) };
                    ReadError::new(
                        x.name,
                        Some(at),
                        format!(
                            "offset {i}: expected an integer of at least {previous} (offsets never decrease), found {}",
                            raw_offsets.get(i)
                        ),
                    )
                })?;
            previous
        };
        let (raw_connectivity, at) = x.lazy_values(connectivity_node, n_connectivity)?;
        let piece_points = total_points - base;
        let connectivity = raw_connectivity
            .map_parallel(|v| v.whole_below(piece_points as u64).map(|i| i as u32 + base as u32))
            .map_err(|e| {
                e.or_value(|j| {
                    let e = vertex_index(raw_connectivity.get(j), piece_points).err().unwrap_or_default();
                    ReadError::new(x.name, Some(at), format!("connectivity entry {j}: {e} in this piece"))
                })
            })?;
        drop(raw_connectivity);
        if grid.connectivity.is_empty() {
            grid.connectivity = connectivity;
        } else {
            grid.connectivity.extend_from_slice(&connectivity);
        }
        // The offsets were checked against the connectivity's length by its size above.
        let (raw_types, at) = x.lazy_values(types_node, n_cells)?;
        let types = raw_types.map_parallel(|t| t.whole_below(256).map(|t| t as u8)).map_err(|e| {
            e.or_value(|i| {
                let message = format!("cell {i} has cell type {}, which is not a VTK cell type", raw_types.get(i));
                ReadError::new(x.name, Some(at), message)
            })
        })?;
        grid.cell_types.extend_from_slice(&types);
        let first_cell = grid.num_cells() - types.len();
        read_polyhedra(x, cells, &types, (first_cell, base, piece_points), &mut grid.polyhedra)?;
    }
    read_point_and_cell_arrays(x, piece, n_points, n_cells, report)
}

/// A whole number at least 0 from an integer array, or `None`.
fn whole(v: f64) -> Option<usize> {
    (v >= 0.0 && v.fract() == 0.0 && v < usize::MAX as f64).then_some(v as usize)
}

/// Reads the faces of a piece's polyhedra (cells of `types` that are 42) from either layout (see the
/// module documentation) into `faces`. `first_cell`, `base` and `n_points` place the piece in the grid.
fn read_polyhedra(
    x: &XmlFile,
    cells: Node,
    types: &[u8],
    (first_cell, base, n_points): (usize, usize, usize),
    faces: &mut PolyhedronFaces,
) -> Result<(), ReadError> {
    let polyhedron = |i: usize| types[i] == vtk::POLYHEDRON;
    let Some(first) = (0..types.len()).find(|&i| polyhedron(i)) else { return Ok(()) };
    let named = |names: &[&str]| data_arrays(cells).find(|n| n.attribute("Name").is_some_and(|a| names.contains(&a)));
    let at = |location: Location, cell: usize, message: String| {
        ReadError::new(x.name, Some(location), format!("cell {} (a polyhedron): {message}", first_cell + cell))
    };
    let vertex = |v: f64, location: Location, cell: usize| {
        vertex_index(v, n_points).map(|i| i + base as u32).map_err(|e| at(location, cell, format!("{e} in this piece")))
    };
    let mut face_vertices: Vec<Vec<u32>> = Vec::new();
    if let (Some(stream_node), Some(ends_node)) = (named(&["faces"]), named(&["faceoffsets"])) {
        let (ends, ends_at) = x.array(ends_node, types.len() as u64)?;
        let (stream, stream_at) = x.array_any(stream_node)?;
        let mut start = 0;
        for (i, &end) in ends.iter().enumerate() {
            if end < 0.0 {
                if polyhedron(i) {
                    return Err(at(ends_at, i, "its faceoffsets entry is negative: it has no faces".into()));
                }
                continue;
            }
            let end = whole(end).filter(|&e| e >= start && e <= stream.len()).ok_or_else(|| {
                let message = format!(
                    "expected a faceoffsets entry from {start} to {} (the faces array's length), found {end}",
                    stream.len()
                );
                at(ends_at, i, message)
            })?;
            if !polyhedron(i) {
                start = end;
                continue;
            }
            // The cell's stream: its face count, then each face as its vertex count and vertices.
            let cell = &stream[start..end];
            let count = |k: usize, what: &str| {
                cell.get(k).copied().and_then(whole).ok_or_else(|| {
                    let found = cell.get(k).map_or("the end of its faces".to_string(), |v| v.to_string());
                    at(
                        stream_at,
                        i,
                        format!("expected {what} at entry {} of the faces array, found {found}", start + k),
                    )
                })
            };
            let n_faces = count(0, "the number of faces")?;
            let mut k = 1;
            face_vertices.clear();
            for f in 0..n_faces {
                let n = count(k, "a face's number of vertices")?;
                if n < 3 {
                    return Err(at(stream_at, i, format!("face {f} has {n} vertices; a face needs at least 3")));
                }
                let ids = cell.get(k + 1..k + 1 + n).ok_or_else(|| {
                    at(
                        stream_at,
                        i,
                        format!("face {f} has {n} vertices, but its faces end after {} numbers", cell.len()),
                    )
                })?;
                face_vertices.push(ids.iter().map(|&v| vertex(v, stream_at, i)).collect::<Result<_, _>>()?);
                k += 1 + n;
            }
            if k != cell.len() {
                return Err(at(
                    ends_at,
                    i,
                    format!("faceoffsets gives its faces {} numbers, but its {n_faces} faces take {k}", cell.len()),
                ));
            }
            faces.push(first_cell + i, face_vertices.iter().map(Vec::as_slice));
            start = end;
        }
        return Ok(());
    }
    let layout = [
        named(&["face_connectivity", "FaceConnectivity"]),
        named(&["face_offsets", "FaceOffsets"]),
        named(&["polyhedron_to_faces", "PolyhedronToFaces"]),
        named(&["polyhedron_offsets", "PolyhedronOffsets"]),
    ];
    let [Some(connectivity_node), Some(face_ends_node), Some(to_faces_node), Some(cell_ends_node)] = layout else {
        return Err(x.line_error(
            cells,
            format!(
                "cell {} is a polyhedron (VTK type 42), but <Cells> has no faces: expected `faces` and `faceoffsets` \
                 or `face_connectivity`, `face_offsets`, `polyhedron_to_faces` and `polyhedron_offsets` arrays",
                first_cell + first
            ),
        ));
    };
    let (face_connectivity, connectivity_at) = x.array_any(connectivity_node)?;
    let (face_ends, face_ends_at) = x.array_any(face_ends_node)?;
    let (to_faces, to_faces_at) = x.array_any(to_faces_node)?;
    let (cell_ends, cell_ends_at) = x.array(cell_ends_node, types.len() as u64)?;
    let ends = |values: &[f64], length: usize, location: Location, what: &str| -> Result<Vec<usize>, ReadError> {
        let mut out = vec![0];
        for (i, &v) in values.iter().enumerate() {
            let previous = out[out.len() - 1];
            out.push(whole(v).filter(|&e| e >= previous && e <= length).ok_or_else(|| {
                ReadError::new(
                    x.name,
                    Some(location),
                    format!("{what} {i}: expected an offset from {previous} to {length} (offsets never decrease), found {v}"),
                )
            })?);
        }
        Ok(out)
    };
    let face_ends = ends(&face_ends, face_connectivity.len(), face_ends_at, "face_offsets entry")?;
    let cell_ends = ends(&cell_ends, to_faces.len(), cell_ends_at, "polyhedron_offsets entry")?;
    let n_faces = face_ends.len() - 1;
    for i in (0..types.len()).filter(|&i| polyhedron(i)) {
        face_vertices.clear();
        for &face in &to_faces[cell_ends[i]..cell_ends[i + 1]] {
            let f = whole(face).filter(|&f| f < n_faces).ok_or_else(|| {
                at(to_faces_at, i, format!("face {face} is not one of the {n_faces} faces of face_offsets"))
            })?;
            let ids = &face_connectivity[face_ends[f]..face_ends[f + 1]];
            if ids.len() < 3 {
                return Err(at(
                    face_ends_at,
                    i,
                    format!("face {f} has {} vertices; a face needs at least 3", ids.len()),
                ));
            }
            face_vertices.push(ids.iter().map(|&v| vertex(v, connectivity_at, i)).collect::<Result<_, _>>()?);
        }
        faces.push(first_cell + i, face_vertices.iter().map(Vec::as_slice));
    }
    Ok(())
}
