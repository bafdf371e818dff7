//! # tetray-io: mesh files in, a validated [`tetray::Mesh`] out
//!
//! The first stage of the pipeline (file -> mesh -> topology -> frame -> rays -> image): this crate reads
//! the file formats of the irregular-grid volume-rendering literature and of the meshers scientists use
//! into the engine's tetrahedral mesh, and nothing else. It depends on the engine's mesh types (and its
//! cell splitter, [`tetray::cells`]) only, never on rendering code, and the engine depends on no file
//! format.
//!
//! | format | module | files |
//! |---|---|---|
//! | legacy VTK, ASCII and BINARY (unstructured, structured and rectilinear grids, structured points) | [`vtk_legacy`] | `.vtk` |
//! | VTK XML unstructured grid (ascii, base64, appended, zlib, LZ4) | [`vtu`] | `.vtu` |
//! | VTK XML image data, rectilinear and structured grids (the same encodings) | [`structured`] | `.vti`, `.vtr`, `.vts` |
//! | Gmsh MSH 2.2 and 4.1, ASCII and binary | [`msh`] | `.msh` |
//! | TetGen node and element files | [`tetgen`] | `.node` + `.ele` |
//! | PLOT3D binary grid and solution | [`plot3d`] | `.x`, `.xyz`, `.bin`, ... and `.q` |
//! | Silva et al.'s OFF tetra format | [`off`] | `.off` |
//! | VTK parallel unstructured and structured datasets (pieces, merged) | [`collections`], [`series`] | `.pvtu`, `.pvts`, `.pvtr`, `.pvti` + pieces |
//! | VTK multi-block dataset (leaf blocks, merged) | [`collections`], [`series`] | `.vtm` + block files |
//! | VTK collection (time steps) | [`collections`], [`series`] | `.pvd` + step files |
//! | numbered files (glob or printf pattern) | [`pattern`], [`series`] | `run_*.vtu`, `flow.%04d.vtk` |
//!
//! [`read`] picks the reader from the file's first bytes (`# vtk DataFile`, `<VTKFile`, `$MeshFormat`) and
//! otherwise from its extension; a TetGen `x.ele` is read with its sibling `x.node` (and `x.node` with
//! `x.ele`). Each module also reads bytes (`read_bytes`), for tests, fuzzing and callers that hold the
//! file already. [`read_with_report`] also returns a [`ReadReport`]: the file's cells by type as it stores
//! them (before splitting) and the warnings, which [`read`] prints on stderr instead.
//!
//! ## Series, pieces and blocks
//! Simulation output comes as time series and in pieces: [`series::Series`] opens a `.pvd`, `.pvtu`,
//! `.vtm`, a numbered glob or printf pattern, a PLOT3D grid with a pattern of Q files, or a Gmsh file
//! with views at several time steps, lists its steps without reading them, and reads one step at a time,
//! its pieces merged into one mesh by [`pieces`] (points welded where coordinates and point fields are
//! bit-identical). [`same_geometry`] tells a caller when a step can reuse what was built for the last.
//! [`read`] reads a parallel file (`.pvtu`, `.pvts`, `.pvtr`, `.pvti`) or a `.vtm` as its merged
//! pieces, and a `.pvd` as its first step. PLOT3D multi-grid files are read zone by zone into one mesh
//! ([`plot3d`]).
//!
//! ## Cells
//! The engine renders tetrahedra. Tetrahedra are taken as they are; pyramids, wedges, hexahedra, voxels
//! and pentagonal and hexagonal prisms are split by [`tetray::cells`] into conforming tetrahedra
//! (Dompierre et al.'s rule: every quad face is cut through its smallest global vertex id, so neighbours
//! agree); quadratic, Lagrange and Bezier cells through their corner nodes (one warning says how many);
//! 0D, 1D and 2D cells beside them are skipped (one warning says how many of which); the other 3D types
//! (convex point sets, parametric cells) are an error naming the cell and its type. Cells that repeat a
//! point (collapsed hexahedra) are split and their flat tets dropped, with a warning. Polyhedra (VTK type
//! 42, with their faces from a `.vtu`) are split with a point added at each face of more than 3 vertices
//! (shared by both cells of the face) and one at each cell's vertex mean; point data there is the mean of
//! the same vertices' values, so linear fields stay exact (see [`grid`]). VTK's structured datasets
//! (image data, rectilinear and structured grids, XML or legacy) are read as their hexahedra and split
//! like an unstructured file's; 2D and 1D ones are refused; PolyData is refused (no volume cells).
//! PLOT3D's structured grids are split into 5 tetrahedra per hexahedron. Cell data is copied to every
//! tetrahedron of its cell. A `vtkGhostType` array drops duplicate and hidden cells, and cells on hidden
//! points, in every VTK reader (see [`grid`]).
//!
//! ## Fields
//! A one-component array becomes a field of its name; a three-component one (a vector) becomes its
//! magnitude under the array's name plus `NAME_x`, `NAME_y`, `NAME_z`. A name already taken gets
//! `_point` or `_cell` appended. NaN values are kept (the renderer treats them as transparent); only
//! coordinates must be finite.
//!
//! ## Reading speed
//! Files of 1 MiB and more are mapped into memory (memmap2) instead of copied out of the page cache, and
//! decoded from the mapping on all cores into memory advised as huge pages; a file of tetrahedra only
//! goes straight into the mesh without a list of offsets or a copy of its connectivity. A mapped file that
//! another process truncates while it is read ends the process with `SIGBUS`, as with any program that
//! maps its input; `TETRAY_NO_MMAP=1` reads files instead. `bench/read.sh` measures all of this against
//! VTK's readers (README, "Performance").
//!
//! ## Errors
//! Bad input never panics, hangs or makes the reader allocate from a size it has not checked against
//! the bytes that could hold it: every count read from a header is capped by what the rest of the file
//! can hold (for zlib blocks, by the most zlib can expand; for LZ4, by the most LZ4 can). Every
//! [`ReadError`] names the file, the place in it ([`Location::Line`] for text, [`Location::Byte`] for
//! binary data) and what was expected there and what was found instead. Errors from [`tetray::Mesh::new`]
//! and [`tetray::Mesh::add_field`] are passed on inside a `ReadError` with the file's name.

mod cancel;
pub(crate) use file::read_file;
pub mod collections;
pub mod error;
mod file;
pub mod grid;
pub mod msh;
mod numeric;
pub mod off;
pub mod pattern;
pub mod pieces;
pub mod plot3d;
pub mod series;
pub mod structured;
pub mod tetgen;
mod text;
pub mod vtk_legacy;
mod vtk_xml;
pub mod vtu;

pub use error::{Location, ReadError};
pub use grid::{CellOffsets, DataArray, PolyhedronFaces, UnstructuredGrid};
pub use plot3d::read_plot3d;
pub use series::{same_geometry, GeometryKey, Series, SeriesOptions, StepInfo};

use std::path::{Path, PathBuf};
use tetray::Mesh;

/// What a file alone does not say.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ReadOptions {
    /// The PLOT3D solution (`.q`) file that goes with a PLOT3D grid.
    pub q_file: Option<PathBuf>,
}

/// The formats [`read`] knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    VtkLegacy,
    Vtu,
    /// VTK XML image data, rectilinear grid or structured grid (`.vti`, `.vtr`, `.vts`).
    VtkXmlStructured,
    Plot3d,
    Off,
    Msh,
    TetGen,
}

impl Format {
    /// The format's name for people.
    pub fn name(self) -> &'static str {
        match self {
            Format::VtkLegacy => "legacy VTK",
            Format::Vtu => "VTK XML unstructured grid (VTU)",
            Format::VtkXmlStructured => "VTK XML image data, rectilinear or structured grid (VTI, VTR, VTS)",
            Format::Plot3d => "PLOT3D",
            Format::Off => "OFF tetrahedra",
            Format::Msh => "Gmsh MSH",
            Format::TetGen => "TetGen .node/.ele",
        }
    }
}

/// What reading found besides the mesh.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReadReport {
    /// The format read, when known (set by [`read_with_report`]).
    pub format: Option<Format>,
    /// The cells as the file stores them, before any split into tetrahedra: `(type name, count)` in the
    /// format's own names (VTK's for VTK files, Gmsh's for MSH files), by ascending type number.
    pub cell_counts: Vec<(String, usize)>,
    /// What was skipped, approximated or chosen (one message each, without the file's name).
    pub warnings: Vec<String>,
}

impl ReadReport {
    pub(crate) fn warn(&mut self, message: impl Into<String>) {
        self.warnings.push(message.into());
    }
}

/// Extensions of PLOT3D grid files.
const PLOT3D_EXTENSIONS: [&str; 8] = ["x", "xyz", "bin", "p3d", "g", "grd", "xyzb", "fmt"];

/// The format of a file, from its first bytes and else its extension; `None` when neither tells.
pub fn detect_format(path: &Path, bytes: &[u8]) -> Option<Format> {
    let head = &bytes[..bytes.len().min(1024)];
    let start = head.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(head.len());
    let head = &head[start..];
    if head.len() >= 14 && head[..14].eq_ignore_ascii_case(b"# vtk DataFile") {
        return Some(Format::VtkLegacy);
    }
    if head.starts_with(b"<") && head.windows(8).any(|w| w == b"<VTKFile") {
        return Some(match vtk_xml_dataset(bytes) {
            Some("ImageData" | "RectilinearGrid" | "StructuredGrid") => Format::VtkXmlStructured,
            _ => Format::Vtu,
        });
    }
    if head.starts_with(b"$MeshFormat") {
        return Some(Format::Msh);
    }
    let extension = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    match extension.as_str() {
        "vtk" => Some(Format::VtkLegacy),
        "vtu" => Some(Format::Vtu),
        "vti" | "vtr" | "vts" => Some(Format::VtkXmlStructured),
        "off" => Some(Format::Off),
        "msh" => Some(Format::Msh),
        "node" | "ele" => Some(Format::TetGen),
        e if PLOT3D_EXTENSIONS.contains(&e) => Some(Format::Plot3d),
        _ => None,
    }
}

/// The `type` attribute of a VTK XML file's `<VTKFile>` tag, looked up without parsing the document.
fn vtk_xml_dataset(bytes: &[u8]) -> Option<&str> {
    let start = bytes.windows(8).take(4096).position(|w| w == b"<VTKFile")?;
    let tag = &bytes[start..];
    let tag = &tag[..tag.iter().take(4096).position(|&b| b == b'>')?];
    let at = tag.windows(6).position(|w| w == b" type=" || w == b"\ttype=" || w == b"\ntype=")? + 6;
    let quote = *tag.get(at)?;
    let value = &tag[at + 1..];
    std::str::from_utf8(&value[..value.iter().position(|&b| b == quote)?]).ok()
}

/// Reads a mesh file (see the crate documentation for the formats). `options.q_file` is the solution of a
/// PLOT3D grid and an error for any other format. Warnings are printed on stderr (`warning: FILE: ...`).
pub fn read(path: &Path, options: &ReadOptions) -> Result<Mesh, ReadError> {
    let (mesh, report) = read_with_report(path, options)?;
    grid::print_warnings(&path.display().to_string(), &report);
    Ok(mesh)
}

/// As [`read_with_report`], stopping soon after `cancel` is set (from another thread: a Ctrl-C handler)
/// with an error whose `cancelled` is true. The reader looks at the flag between chunks of the file's
/// bytes, every few thousand tokens of a text file and between the stages of building the mesh.
///
/// ```
/// use std::sync::atomic::AtomicBool;
///
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("one.off");
/// std::fs::write(&path, "4 1\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n0 1 2 3\n").unwrap();
/// let options = tetray_io::ReadOptions::default();
/// let (mesh, _) = tetray_io::read_with_report_cancellable(&path, &options, &AtomicBool::new(false)).unwrap();
/// assert_eq!(mesh.tets().len(), 1);
/// let e = tetray_io::read_with_report_cancellable(&path, &options, &AtomicBool::new(true)).unwrap_err();
/// assert!(e.cancelled && e.to_string().ends_with("reading was cancelled"));
/// ```
pub fn read_with_report_cancellable(
    path: &Path,
    options: &ReadOptions,
    cancel: &std::sync::atomic::AtomicBool,
) -> Result<(Mesh, ReadReport), ReadError> {
    let result = cancel::with_flag(cancel, || read_with_report(path, options));
    // A reader that saw the flag stopped as if its input had ended: whatever it returned, it was cancelled.
    if cancel.load(std::sync::atomic::Ordering::Relaxed) {
        return Err(ReadError::cancelled(path.display().to_string()));
    }
    result
}

/// A `.pvtu`, `.vtm` or `.pvd` read as one mesh: its pieces merged (see [`series`]); a `.pvd` of several
/// steps gives its first, with a warning.
fn read_collection(path: &Path, options: &ReadOptions) -> Result<(Mesh, ReadReport), ReadError> {
    if options.q_file.is_some() {
        return Err(ReadError::new(
            path.display().to_string(),
            None,
            "a solution (q) file was given, but this is a VTK collection, not a PLOT3D grid",
        ));
    }
    let series = Series::open(path, &SeriesOptions::default())?;
    let (mesh, mut report) = series.read_step_here(0)?;
    if series.steps().len() > 1 {
        let first = &series.steps()[0].label;
        report.warn(format!(
            "the collection has {} steps; the first ({first}) is read (tetray_io::series reads the others)",
            series.steps().len()
        ));
    }
    Ok((mesh, report))
}

/// As [`read`], returning the warnings (instead of printing them) and the file's cell counts.
pub fn read_with_report(path: &Path, options: &ReadOptions) -> Result<(Mesh, ReadReport), ReadError> {
    let name = path.display().to_string();
    if collections::collection_kind(path).is_some() {
        return read_collection(path, options);
    }
    let bytes = read_file(path)?;
    let format = detect_format(path, &bytes);
    if options.q_file.is_some() && format != Some(Format::Plot3d) {
        return Err(ReadError::at_byte(
            &name,
            0,
            "a solution (q) file was given, but this is not a PLOT3D grid (expected a .x, .xyz or .bin grid file)",
        ));
    }
    let (mesh, mut report) = match format {
        Some(Format::VtkLegacy) => vtk_legacy::read_owned_with_report(bytes, &name),
        Some(Format::Vtu) => vtu::read_owned_with_report(bytes, &name),
        Some(Format::VtkXmlStructured) => structured::read_bytes_with_report(&bytes, &name),
        Some(Format::Off) => off::read_bytes_with_report(&bytes, &name),
        Some(Format::Msh) => msh::read_bytes_with_report(&bytes, &name),
        Some(Format::TetGen) => {
            let is_ele = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("ele"));
            let sibling = path.with_extension(if is_ele { "node" } else { "ele" });
            let sibling_bytes = read_file(&sibling).map_err(|mut e| {
                e.message = format!(
                    "{} (a TetGen {} file is read with its sibling {})",
                    e.message,
                    if is_ele { ".ele" } else { ".node" },
                    sibling.display()
                );
                e
            })?;
            let sibling_name = sibling.display().to_string();
            if is_ele {
                tetgen::read_bytes_with_report(&sibling_bytes, &sibling_name, &bytes, &name)
            } else {
                tetgen::read_bytes_with_report(&bytes, &name, &sibling_bytes, &sibling_name)
            }
        }
        Some(Format::Plot3d) => {
            let q = match &options.q_file {
                Some(q) => Some((read_file(q)?, q.display().to_string())),
                None => None,
            };
            plot3d::read_bytes_with_report(&bytes, &name, q.as_ref().map(|(b, n)| (b.as_slice(), n.as_str())))
        }
        None if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("q")) => Err(ReadError::at_byte(
            &name,
            0,
            "this looks like a PLOT3D solution (.q) file: read its grid file and give this one as the q file",
        )),
        None => Err(ReadError::at_byte(
            &name,
            0,
            "unrecognised file format: expected a legacy VTK file (`# vtk DataFile`), a VTU file (`<VTKFile`), a Gmsh \
             file (`$MeshFormat`, .msh), a TetGen .node/.ele pair, an OFF tetra file (.off) or a PLOT3D grid (.x, \
             .xyz, .bin)",
        )),
    }?;
    report.format = format;
    for field in mesh.fields() {
        let nan = field.values.iter().filter(|v| v.is_nan()).count();
        if nan > 0 {
            let (n, of) =
                (field.values.len(), if field.association == tetray::Association::Point { "point" } else { "cell" });
            report
                .warn(format!("field '{}' has {nan} NaN values of {n} ({of} data), rendered transparent", field.name));
        }
    }
    Ok((mesh, report))
}
