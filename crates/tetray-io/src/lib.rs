//! # tetray-io: mesh files in, a validated [`tetray::Mesh`] out
//!
//! The first stage of the pipeline (file -> mesh -> topology -> frame -> rays -> image): this crate reads
//! the file formats of the irregular-grid volume-rendering literature into the engine's tetrahedral mesh,
//! and nothing else. It depends on the engine's mesh types only, never on rendering code, and the engine
//! depends on no file format.
//!
//! | format | module | files |
//! |---|---|---|
//! | legacy VTK, ASCII and BINARY | [`vtk_legacy`] | `.vtk` |
//! | VTK XML unstructured grid (ascii, base64, appended, zlib) | [`vtu`] | `.vtu` |
//! | PLOT3D binary grid and solution | [`plot3d`] | `.x`, `.xyz`, `.bin`, ... and `.q` |
//! | Silva et al.'s OFF tetra format | [`off`] | `.off` |
//!
//! [`read`] picks the reader from the file's first bytes (`# vtk DataFile`, `<VTKFile`) and otherwise
//! from its extension. Each module also reads bytes (`read_bytes`), for tests and for callers that hold
//! the file already.
//!
//! ## Cells
//! The engine renders tetrahedra. VTK_TETRA (10) cells are taken as they are; VTK_QUADRATIC_TETRA (24)
//! cells through their 4 corner nodes (one warning on stderr says how many); 0D, 1D and 2D cells beside
//! them are skipped (one warning says how many of which); any other 3D cell type (hexahedron, wedge,
//! pyramid, voxel, ...) is an error naming the cell and its type, for now. PLOT3D's structured grids are
//! split into 5 tetrahedra per hexahedron. Cell data follows the cells that are kept.
//!
//! ## Fields
//! A one-component array becomes a field of its name; a three-component one (a vector) becomes its
//! magnitude under the array's name plus `NAME_x`, `NAME_y`, `NAME_z`. A name already taken gets
//! `_point` or `_cell` appended.
//!
//! ## Errors
//! Bad input never panics, hangs or makes the reader allocate from a size it has not checked against
//! the bytes that could hold it: every count read from a header is capped by what the rest of the file
//! can hold (for zlib blocks, by the most zlib can expand). Every [`ReadError`] names the file, the place
//! in it ([`Location::Line`] for text, [`Location::Byte`] for binary data) and what was expected there
//! and what was found instead. Errors from [`tetray::Mesh::new`] and [`tetray::Mesh::add_field`] are passed on
//! inside a `ReadError` with the file's name.

pub mod error;
pub mod grid;
mod numeric;
pub mod off;
pub mod plot3d;
mod text;
pub mod vtk_legacy;
pub mod vtu;

pub use error::{Location, ReadError};
pub use grid::{DataArray, UnstructuredGrid};
pub use plot3d::read_plot3d;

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
    Plot3d,
    Off,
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
        return Some(Format::Vtu);
    }
    let extension = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    match extension.as_str() {
        "vtk" => Some(Format::VtkLegacy),
        "vtu" => Some(Format::Vtu),
        "off" => Some(Format::Off),
        e if PLOT3D_EXTENSIONS.contains(&e) => Some(Format::Plot3d),
        _ => None,
    }
}

pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>, ReadError> {
    std::fs::read(path)
        .map_err(|e| ReadError::new(path.display().to_string(), None, format!("cannot read the file: {e}")))
}

/// Reads a mesh file (see the crate documentation for the formats). `options.q_file` is the solution of a
/// PLOT3D grid and an error for any other format.
pub fn read(path: &Path, options: &ReadOptions) -> Result<Mesh, ReadError> {
    let name = path.display().to_string();
    let bytes = read_file(path)?;
    let format = detect_format(path, &bytes);
    if options.q_file.is_some() && format != Some(Format::Plot3d) {
        return Err(ReadError::at_byte(
            &name,
            0,
            "a solution (q) file was given, but this is not a PLOT3D grid (expected a .x, .xyz or .bin grid file)",
        ));
    }
    match format {
        Some(Format::VtkLegacy) => vtk_legacy::read_bytes(&bytes, &name),
        Some(Format::Vtu) => vtu::read_bytes(&bytes, &name),
        Some(Format::Off) => off::read_bytes(&bytes, &name),
        Some(Format::Plot3d) => {
            let q = match &options.q_file {
                Some(q) => Some((read_file(q)?, q.display().to_string())),
                None => None,
            };
            plot3d::read_bytes(&bytes, &name, q.as_ref().map(|(b, n)| (b.as_slice(), n.as_str())))
        }
        None if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("q")) => Err(ReadError::at_byte(
            &name,
            0,
            "this looks like a PLOT3D solution (.q) file: read its grid file and give this one as the q file",
        )),
        None => Err(ReadError::at_byte(
            &name,
            0,
            "unrecognised file format: expected a legacy VTK file (`# vtk DataFile`), a VTU file (`<VTKFile`), an OFF \
             tetra file (.off) or a PLOT3D grid (.x, .xyz, .bin)",
        )),
    }
}
