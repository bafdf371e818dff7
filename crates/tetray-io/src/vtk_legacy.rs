//! Legacy VTK files (`.vtk`), `DATASET UNSTRUCTURED_GRID`, `STRUCTURED_GRID` (`DIMENSIONS`, `POINTS`),
//! `RECTILINEAR_GRID` (`DIMENSIONS`, `X_COORDINATES`, `Y_COORDINATES`, `Z_COORDINATES`) or
//! `STRUCTURED_POINTS` (`DIMENSIONS`, `ORIGIN`, `SPACING` or `ASPECT_RATIO`), ASCII or BINARY
//! (big-endian). Structured datasets become hexahedra as [`crate::structured`] describes.
//!
//! Supported: `POINTS` of any numeric type; `CELLS` in the classic layout (`CELLS n size`, then `k i0 ..
//! ik-1` per cell) and the 5.x layout (`CELLS noffsets nconnectivity` with `OFFSETS` and `CONNECTIVITY`
//! arrays); `CELL_TYPES`; in `POINT_DATA` / `CELL_DATA`: `SCALARS` (with or without a `LOOKUP_TABLE`
//! line), `VECTORS` and `FIELD` arrays become fields (see [`crate::grid`]); `NORMALS`,
//! `TEXTURE_COORDINATES`, `TENSORS`, `TENSORS6`, `COLOR_SCALARS`, `LOOKUP_TABLE`, `GLOBAL_IDS`,
//! `PEDIGREE_IDS`, `METADATA` blocks and dataset-level `FIELD` data are read past. Binary data starts right
//! after the newline that ends its keyword line.
//!
//! Not supported: `POLYDATA` (refused: no volume cells), polyhedra (VTK type 42: the legacy face stream
//! in `CELLS` is not read, and such a cell is refused as having no faces), string arrays in BINARY files
//! (skipped in ASCII ones), and `long` is taken as 8 bytes (what VTK writes on 64-bit Linux and macOS).

use crate::error::{Location, ReadError};
use crate::grid::{print_warnings, CellOffsets, DataArray, UnstructuredGrid};
use crate::numeric::{parse_ascii, parse_count, vertex_index, ByteOrder, ScalarType, Values};
use crate::text::{line_of, show, tokens, Cursor};
use crate::ReadReport;
use std::borrow::Cow;
use tetray::Mesh;

/// Reads a legacy VTK file's bytes; `name` names it in errors and in the warnings printed on stderr.
pub fn read_bytes(bytes: &[u8], name: &str) -> Result<Mesh, ReadError> {
    let (mesh, report) = read_bytes_with_report(bytes, name)?;
    print_warnings(name, &report);
    Ok(mesh)
}

/// As [`read_bytes`], returning the warnings and cell counts instead of printing them.
pub fn read_bytes_with_report(bytes: &[u8], name: &str) -> Result<(Mesh, ReadReport), ReadError> {
    let parsed = parse(bytes, name)?;
    into_mesh(parsed, bytes, name)
}

/// The parsed grid as a mesh; `bytes` are the file's, where an ASCII file's cell errors find their line.
fn into_mesh(parsed: Parsed, bytes: &[u8], name: &str) -> Result<(Mesh, ReadReport), ReadError> {
    let cursor = Cursor { bytes, pos: 0, name, binary: parsed.binary };
    let locate = |i: usize| -> Option<Location> {
        let types_start = parsed.types_start?;
        Some(if parsed.binary {
            Location::Byte((types_start + 4 * i) as u64)
        } else {
            Location::Line(line_of(bytes, cursor.token_position(types_start, i)))
        })
    };
    let mut report = ReadReport::default();
    let mesh = parsed.grid.into_mesh_located(name, &locate, &mut report)?;
    Ok((mesh, report))
}

/// As [`read_bytes_with_report`]; a BINARY file's bytes are freed once they are decoded, before the cells
/// are split, so that the bytes and the mesh are never held at once ([`crate::read`]'s peak memory).
/// (An ASCII file's bytes are kept: its cell errors name lines, found in them.)
pub(crate) fn read_owned_with_report(
    bytes: crate::file::FileBytes,
    name: &str,
) -> Result<(Mesh, ReadReport), ReadError> {
    let parsed = parse(&bytes, name)?;
    if !parsed.binary {
        return into_mesh(parsed, &bytes, name);
    }
    drop(bytes);
    // A BINARY file's cell errors are placed by byte, which needs no bytes.
    into_mesh(parsed, &[], name)
}

/// Reads the cells as the file stores them, without converting them to tetrahedra.
pub fn read_grid(bytes: &[u8], name: &str) -> Result<UnstructuredGrid, ReadError> {
    Ok(parse(bytes, name)?.grid)
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ValueType {
    Number(ScalarType),
    Bit,
    /// `string`, `utf8_string`, `variant`: read past in ASCII files only.
    Text,
}

fn value_type(token: &[u8]) -> Option<ValueType> {
    use ScalarType::*;
    let lower = String::from_utf8_lossy(token).to_ascii_lowercase();
    Some(ValueType::Number(match lower.as_str() {
        "bit" => return Some(ValueType::Bit),
        "string" | "utf8_string" | "variant" => return Some(ValueType::Text),
        "unsigned_char" | "vtktypeuint8" => U8,
        "char" | "signed_char" | "vtktypeint8" => I8,
        "unsigned_short" | "vtktypeuint16" => U16,
        "short" | "vtktypeint16" => I16,
        "unsigned_int" | "vtktypeuint32" => U32,
        "int" | "vtktypeint32" => I32,
        "unsigned_long" | "unsigned_long_long" | "vtktypeuint64" => U64,
        "long" | "long_long" | "vtktypeint64" | "vtkidtype" => I64,
        "float" | "vtktypefloat32" => F32,
        "double" | "vtktypefloat64" => F64,
        _ => return None,
    }))
}

struct Parsed {
    grid: UnstructuredGrid,
    binary: bool,
    /// Where CELL_TYPES starts (`None` for structured datasets, whose cells the file does not list).
    types_start: Option<usize>,
}

/// Legacy VTK percent-encodes unusual characters in names (`%20` for a space).
fn decode_name(token: &[u8]) -> String {
    let mut out = Vec::with_capacity(token.len());
    let mut i = 0;
    while i < token.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        if token[i] == b'%' && i + 2 < token.len() {
            if let (Some(h), Some(l)) = (hex(token[i + 1]), hex(token[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(token[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

struct Legacy<'a> {
    c: Cursor<'a>,
}

impl<'a> Legacy<'a> {
    fn err(&self, pos: usize, message: impl Into<String>) -> ReadError {
        self.c.error(pos, message)
    }

    /// Where the `index`-th value of an array that starts at `start` is.
    fn value_position(&self, start: usize, index: usize, ty: ValueType) -> usize {
        match (self.c.binary, ty) {
            (true, ValueType::Number(t)) => start + index * t.size(),
            (true, _) => start + index / 8,
            (false, _) => self.c.token_position(start, index),
        }
    }

    /// The next non-blank line split into tokens, or an error saying what was expected there.
    fn expect_line(&mut self, expected: &str) -> Result<(usize, Vec<&'a [u8]>), ReadError> {
        match self.c.line() {
            Some((pos, line)) => Ok((pos, tokens(line))),
            None => Err(self.err(self.c.bytes.len(), format!("expected {expected}, found the end of the file"))),
        }
    }

    /// If the next line starts with `keyword`, consumes it and returns its tokens.
    fn peek_keyword(&mut self, keyword: &str) -> Option<(usize, Vec<&'a [u8]>)> {
        let saved = self.c.pos;
        if let Some((pos, line)) = self.c.line() {
            let toks = tokens(line);
            if toks.first().is_some_and(|t| t.eq_ignore_ascii_case(keyword.as_bytes())) {
                return Some((pos, toks));
            }
        }
        self.c.pos = saved;
        None
    }

    fn count(&self, toks: &[&[u8]], i: usize, pos: usize, what: &str) -> Result<u64, ReadError> {
        match toks.get(i) {
            Some(t) => parse_count(t).ok_or_else(|| self.err(pos, format!("expected {what}, found {}", show(t)))),
            None => Err(self.err(pos, format!("expected {what} after `{}`", String::from_utf8_lossy(toks[0])))),
        }
    }

    fn value_type(&self, toks: &[&[u8]], i: usize, pos: usize) -> Result<ValueType, ReadError> {
        match toks.get(i) {
            Some(t) => value_type(t).ok_or_else(|| {
                self.err(
                    pos,
                    format!("expected a data type (float, double, int, unsigned_char, ...), found {}", show(t)),
                )
            }),
            None => Err(self.err(pos, format!("expected a data type after `{}`", String::from_utf8_lossy(toks[0])))),
        }
    }

    fn name(&self, toks: &[&[u8]], pos: usize) -> Result<String, ReadError> {
        toks.get(1)
            .map(|t| decode_name(t))
            .ok_or_else(|| self.err(pos, format!("expected a name after `{}`", String::from_utf8_lossy(toks[0]))))
    }

    /// Reads `count` values of type `ty` for `what` (a text array yields no values), checking before
    /// allocating that the rest of the file can hold them. Returns the values and where they start.
    fn values(&mut self, count: u64, ty: ValueType, what: &str, at: usize) -> Result<(Vec<f64>, usize), ReadError> {
        let (values, start) = self.raw_values(count, ty, what, at)?;
        Ok((values.into_f64(), start))
    }

    /// As [`Self::values`], leaving binary numbers as the file's bytes for the caller to convert in one
    /// pass into what it needs.
    fn raw_values(
        &mut self,
        count: u64,
        ty: ValueType,
        what: &str,
        at: usize,
    ) -> Result<(Values<'a>, usize), ReadError> {
        let remaining = self.c.remaining() as u64;
        let start = self.c.pos;
        if self.c.binary {
            let bytes = match ty {
                ValueType::Number(t) => count.checked_mul(t.size() as u64),
                ValueType::Bit => Some(count.div_ceil(8)),
                ValueType::Text => {
                    return Err(self.err(at, format!("{what}: string arrays in BINARY files are not supported")))
                }
            };
            let bytes = bytes.filter(|&b| b <= remaining).ok_or_else(|| {
                self.err(at, format!("{what} claims {count} values, but only {remaining} bytes remain in the file"))
            })? as usize;
            let data: &'a [u8] = &self.c.bytes[start..start + bytes];
            self.c.pos += bytes;
            let values = match ty {
                ValueType::Number(t) => Values::Binary { bytes: Cow::Borrowed(data), ty: t, order: ByteOrder::Big },
                _ => Values::Parsed((0..count as usize).map(|i| f64::from((data[i / 8] >> (7 - i % 8)) & 1)).collect()),
            };
            return Ok((values, start));
        }
        // ASCII: every value takes at least one character and one separator.
        if count.saturating_mul(2) > remaining + 1 {
            return Err(
                self.err(at, format!("{what} claims {count} values, but only {remaining} bytes remain in the file"))
            );
        }
        if ty == ValueType::Text {
            for k in 0..count {
                if self.c.raw_line().is_none() {
                    return Err(self.err(self.c.bytes.len(), format!("expected {count} strings for {what}, found {k}")));
                }
            }
            return Ok((Values::Parsed(Vec::new()), start));
        }
        let (scalar, kind) = match ty {
            ValueType::Number(t) => (t, if t.is_float() { "a number" } else { "an integer" }),
            _ => (ScalarType::U8, "0 or 1"),
        };
        let mut values = Vec::with_capacity(count as usize);
        for k in 0..count {
            let Some((pos, token)) = self.c.token() else {
                return Err(self.err(
                    self.c.bytes.len(),
                    format!("expected {count} values for {what}, found only {k} before the end of the file"),
                ));
            };
            let value = parse_ascii(token, scalar).filter(|&v| ty != ValueType::Bit || v <= 1.0).ok_or_else(|| {
                self.err(pos, format!("expected {kind} for {what} (value {} of {count}), found {}", k + 1, show(token)))
            })?;
            values.push(value);
        }
        Ok((Values::Parsed(values), start))
    }

    /// Integer-valued arrays (cell layouts) may be stored as any numeric type; they must hold integers.
    fn integer_type(&self, ty: ValueType, pos: usize, what: &str) -> Result<ValueType, ReadError> {
        match ty {
            ValueType::Number(_) => Ok(ty),
            _ => Err(self.err(pos, format!("{what} must be a numeric type"))),
        }
    }

    fn skip_metadata(&mut self) {
        // METADATA blocks (INFORMATION, COMPONENT_NAMES) are ASCII even in BINARY files and end at a blank line.
        while let Some((_, line)) = self.c.raw_line() {
            if line.iter().all(u8::is_ascii_whitespace) {
                break;
            }
        }
    }
}

fn parse(bytes: &[u8], name: &str) -> Result<Parsed, ReadError> {
    let mut p = Legacy { c: Cursor::new(bytes, name) };
    let header = p.c.raw_line();
    if !header.is_some_and(|(_, l)| l.len() >= 22 && l[..22].eq_ignore_ascii_case(b"# vtk DataFile Version")) {
        let found = header.map_or("an empty file".to_string(), |(_, l)| show(l));
        return Err(p.err(0, format!("expected `# vtk DataFile Version x.y`, found {found}")));
    }
    if p.c.raw_line().is_none() {
        return Err(p.err(bytes.len(), "expected a title line, found the end of the file"));
    }
    let (pos, toks) = p.expect_line("ASCII or BINARY")?;
    p.c.binary = match toks.first().map(|t| t.to_ascii_uppercase()) {
        Some(t) if t == b"ASCII" => false,
        Some(t) if t == b"BINARY" => true,
        _ => {
            return Err(
                p.err(pos, format!("expected ASCII or BINARY, found {}", show(toks.first().copied().unwrap_or(b""))))
            )
        }
    };
    let (pos, toks) = p.expect_line("DATASET UNSTRUCTURED_GRID")?;
    let is = |t: Option<&&[u8]>, word: &str| t.is_some_and(|t| t.eq_ignore_ascii_case(word.as_bytes()));
    if !is(toks.first(), "DATASET") {
        return Err(p.err(
            pos,
            format!("expected DATASET UNSTRUCTURED_GRID, found {}", show(toks.first().copied().unwrap_or(b""))),
        ));
    }
    let dataset = toks.get(1).map(|t| String::from_utf8_lossy(t).to_ascii_uppercase()).unwrap_or_default();
    let structured = match dataset.as_str() {
        "UNSTRUCTURED_GRID" => false,
        "STRUCTURED_POINTS" | "RECTILINEAR_GRID" | "STRUCTURED_GRID" => true,
        "POLYDATA" => {
            return Err(p.err(
                pos,
                "expected a volume dataset, found DATASET POLYDATA: polygonal data has no volume cells to render \
                 (UNSTRUCTURED_GRID, STRUCTURED_GRID, RECTILINEAR_GRID and STRUCTURED_POINTS are supported)",
            ))
        }
        _ => {
            let found = toks.get(1).map_or("nothing".to_string(), |t| show(t));
            return Err(p.err(
                pos,
                format!(
                    "expected DATASET UNSTRUCTURED_GRID, STRUCTURED_GRID, RECTILINEAR_GRID or STRUCTURED_POINTS, found \
                     DATASET {found}"
                ),
            ));
        }
    };
    // Structured datasets: DIMENSIONS, and the geometry that gives the points.
    let mut dimensions: Option<([usize; 3], usize, usize)> = None;
    let mut origin = [0.0; 3];
    let mut spacing = [1.0; 3];
    let mut axes: [Option<Vec<f64>>; 3] = [None, None, None];

    let mut points: Option<Vec<[f64; 3]>> = None;
    let mut cells: Option<(CellOffsets, Vec<u32>)> = None;
    let mut cell_types: Option<(Vec<u8>, usize)> = None;
    let mut point_data = Vec::new();
    let mut cell_data = Vec::new();
    // The attribute section being read: point or cell data, and its tuple count.
    let mut section: Option<(bool, u64)> = None;

    while let Some((pos, line)) = p.c.line() {
        let toks = tokens(line);
        let keyword = String::from_utf8_lossy(toks[0]).to_ascii_uppercase();
        match keyword.as_str() {
            "POINTS" => {
                if points.is_some() {
                    return Err(p.err(pos, "a second POINTS section"));
                }
                let n = p.count(&toks, 1, pos, "the number of points")?;
                let ty = p.value_type(&toks, 2, pos)?;
                let ty = p.integer_type(ty, pos, "POINTS")?;
                let count = n.checked_mul(3).ok_or_else(|| p.err(pos, format!("{n} points is too many")))?;
                let (values, start) = p.raw_values(count, ty, "POINTS", pos)?;
                let decoded = values.points().map_err(|bad| {
                    let at = p.value_position(start, bad, ty);
                    p.err(at, format!("point {} has a non-finite coordinate {}", bad / 3, values.get(bad)))
                })?;
                points = Some(decoded);
            }
            "DIMENSIONS" if structured => {
                if dimensions.is_some() {
                    return Err(p.err(pos, "a second DIMENSIONS line"));
                }
                let mut dims = [0i128; 3];
                for (a, d) in dims.iter_mut().enumerate() {
                    let token = toks.get(a + 1).copied().unwrap_or(b"");
                    *d = std::str::from_utf8(token).ok().and_then(|t| t.parse().ok()).ok_or_else(|| {
                        p.err(pos, format!("expected 3 integers after DIMENSIONS, found {}", show(token)))
                    })?;
                }
                let at = Some(p.c.location(pos));
                dimensions = Some(crate::structured::check_dims(dims, name, at, &format!("DATASET {dataset}"))?);
            }
            "ORIGIN" | "SPACING" | "ASPECT_RATIO" if dataset == "STRUCTURED_POINTS" => {
                let mut v = [0.0; 3];
                for (a, x) in v.iter_mut().enumerate() {
                    let token = toks.get(a + 1).copied().unwrap_or(b"");
                    *x = parse_ascii(token, ScalarType::F64).filter(|x| x.is_finite()).ok_or_else(|| {
                        p.err(pos, format!("expected 3 finite numbers after {keyword}, found {}", show(token)))
                    })?;
                }
                if keyword == "ORIGIN" { origin = v } else { spacing = v }
            }
            "X_COORDINATES" | "Y_COORDINATES" | "Z_COORDINATES" if dataset == "RECTILINEAR_GRID" => {
                let Some((dims, ..)) = dimensions else {
                    return Err(p.err(pos, format!("expected DIMENSIONS before {keyword}")));
                };
                let a = (keyword.as_bytes()[0] - b'X') as usize;
                let n = p.count(&toks, 1, pos, "the number of coordinates")?;
                if n != dims[a] as u64 {
                    return Err(p.err(pos, format!("{keyword} has {n} values, but DIMENSIONS gives {} points", dims[a])));
                }
                let ty = p.value_type(&toks, 2, pos)?;
                let ty = p.integer_type(ty, pos, &keyword)?;
                let (values, start) = p.values(n, ty, &keyword, pos)?;
                if let Some(bad) = values.iter().position(|v| !v.is_finite()) {
                    return Err(p.err(p.value_position(start, bad, ty), format!("{keyword} value {bad} is not finite")));
                }
                axes[a] = Some(values);
            }
            "CELLS" | "CELL_TYPES" if structured => {
                return Err(p.err(pos, format!("{keyword} in DATASET {dataset}, whose cells are given by DIMENSIONS")));
            }
            "CELLS" => {
                let Some(n_points) = points.as_ref().map(Vec::len) else {
                    return Err(p.err(pos, "expected POINTS before CELLS"));
                };
                if cells.is_some() {
                    return Err(p.err(pos, "a second CELLS section"));
                }
                let a = p.count(&toks, 1, pos, "the number of cells")?;
                let b = p.count(&toks, 2, pos, "the size of the cell list")?;
                let int = ValueType::Number(ScalarType::I32);
                cells = Some(if let Some((opos, otoks)) = p.peek_keyword("OFFSETS") {
                    read_cells_5x(&mut p, a, b, n_points, opos, &otoks)?
                } else {
                    read_cells_classic(&mut p, a, b, n_points, pos, int)?
                });
            }
            "CELL_TYPES" => {
                let Some(n_cells) = cells.as_ref().map(|(offsets, connectivity)| offsets.cells(connectivity.len())) else {
                    return Err(p.err(pos, "expected CELLS before CELL_TYPES"));
                };
                if cell_types.is_some() {
                    return Err(p.err(pos, "a second CELL_TYPES section"));
                }
                let n = p.count(&toks, 1, pos, "the number of cell types")?;
                if n != n_cells as u64 {
                    return Err(p.err(pos, format!("CELL_TYPES has {n} entries, but CELLS has {n_cells} cells")));
                }
                let ty = ValueType::Number(ScalarType::I32);
                let (values, start) = p.raw_values(n, ty, "CELL_TYPES", pos)?;
                let types = values.map_parallel(|t| t.whole_below(256).map(|t| t as u8)).map_err(|i| {
                    let v = values.get(i);
                    p.err(p.value_position(start, i, ty), format!("cell {i} has cell type {v}, which is not a VTK cell type"))
                })?;
                cell_types = Some((types, start));
            }
            "POINT_DATA" | "CELL_DATA" => {
                let n = p.count(&toks, 1, pos, "the number of tuples")?;
                let is_point = keyword == "POINT_DATA";
                let expected = match (structured, is_point) {
                    (true, true) => dimensions.map(|d| d.1),
                    (true, false) => dimensions.map(|d| d.2),
                    (false, true) => points.as_ref().map(|v| v.len()),
                    (false, false) => cells.as_ref().map(|(offsets, connectivity)| offsets.cells(connectivity.len())),
                };
                let thing = if is_point { "points" } else { "cells" };
                match expected {
                    None => return Err(p.err(pos, format!("{keyword} comes before the {thing} are defined"))),
                    Some(e) if e as u64 != n => return Err(p.err(pos, format!("{keyword} has {n} tuples, but the file has {e} {thing}"))),
                    _ => section = Some((is_point, n)),
                }
            }
            "METADATA" => p.skip_metadata(),
            "FIELD" => {
                let n_arrays = p.count(&toks, 2, pos, "the number of arrays")?;
                let mut read = 0;
                while read < n_arrays {
                    let (apos, atoks) = p.expect_line("a field array (NAME COMPONENTS TUPLES TYPE)")?;
                    if atoks[0].eq_ignore_ascii_case(b"METADATA") {
                        p.skip_metadata();
                        continue;
                    }
                    read += 1;
                    if atoks[0] == b"NULL_ARRAY" {
                        continue;
                    }
                    let name = decode_name(atoks[0]);
                    let components = p.count(&atoks, 1, apos, "the number of components")?;
                    let tuples = p.count(&atoks, 2, apos, "the number of tuples")?;
                    let ty = p.value_type(&atoks, 3, apos)?;
                    let count = components.checked_mul(tuples).ok_or_else(|| {
                        p.err(apos, format!("field array '{name}': {components} components x {tuples} tuples is too many values"))
                    })?;
                    let (values, _) = p.values(count, ty, &format!("field array '{name}'"), apos)?;
                    if let Some((is_point, n)) = section {
                        if tuples != n {
                            return Err(p.err(apos, format!("field array '{name}' has {tuples} tuples, expected {n}")));
                        }
                        if ty != ValueType::Text && components > 0 {
                            let array = DataArray { name, components: components as usize, values };
                            if is_point { point_data.push(array) } else { cell_data.push(array) }
                        }
                    }
                }
            }
            "SCALARS" | "VECTORS" | "NORMALS" | "TEXTURE_COORDINATES" | "TENSORS" | "TENSORS6" | "COLOR_SCALARS"
            | "LOOKUP_TABLE" | "GLOBAL_IDS" | "PEDIGREE_IDS" => {
                let Some((is_point, n)) = section else {
                    return Err(p.err(pos, format!("{keyword} outside POINT_DATA or CELL_DATA")));
                };
                let name = p.name(&toks, pos)?;
                let (components, ty, keep) = match keyword.as_str() {
                    "SCALARS" => {
                        let ty = p.value_type(&toks, 2, pos)?;
                        let components = if toks.len() > 3 { p.count(&toks, 3, pos, "the number of components")? } else { 1 };
                        p.peek_keyword("LOOKUP_TABLE");
                        (components, ty, true)
                    }
                    "VECTORS" => (3, p.value_type(&toks, 2, pos)?, true),
                    "NORMALS" => (3, p.value_type(&toks, 2, pos)?, false),
                    "TENSORS" => (9, p.value_type(&toks, 2, pos)?, false),
                    "TENSORS6" => (6, p.value_type(&toks, 2, pos)?, false),
                    "TEXTURE_COORDINATES" => (p.count(&toks, 2, pos, "the texture dimension")?, p.value_type(&toks, 3, pos)?, false),
                    "GLOBAL_IDS" | "PEDIGREE_IDS" => (1, p.value_type(&toks, 2, pos)?, false),
                    "COLOR_SCALARS" => {
                        let ty = if p.c.binary { ScalarType::U8 } else { ScalarType::F32 };
                        (p.count(&toks, 2, pos, "the number of colour components")?, ValueType::Number(ty), false)
                    }
                    _ => {
                        // A LOOKUP_TABLE section: `size` RGBA entries.
                        let ty = if p.c.binary { ScalarType::U8 } else { ScalarType::F32 };
                        let size = p.count(&toks, 2, pos, "the lookup table size")?;
                        let count = size.checked_mul(4).ok_or_else(|| p.err(pos, "too many values"))?;
                        p.values(count, ValueType::Number(ty), "LOOKUP_TABLE", pos)?;
                        continue;
                    }
                };
                let count = n
                    .checked_mul(components)
                    .ok_or_else(|| p.err(pos, format!("{keyword} {name}: {components} components x {n} tuples is too many values")))?;
                let (values, _) = p.values(count, ty, &format!("{keyword} {name}"), pos)?;
                if keep && ty != ValueType::Text && components > 0 {
                    let array = DataArray { name, components: components as usize, values };
                    if is_point { point_data.push(array) } else { cell_data.push(array) }
                }
            }
            _ => {
                return Err(p.err(
                    pos,
                    format!(
                        "expected a section keyword (POINTS, CELLS, CELL_TYPES, POINT_DATA, CELL_DATA, SCALARS, VECTORS, FIELD, ...), found {}",
                        show(toks[0])
                    ),
                ))
            }
        }
    }

    let end = bytes.len();
    if structured {
        let (dims, n_points, _) =
            dimensions.ok_or_else(|| p.err(end, "expected a DIMENSIONS line, found the end of the file"))?;
        let points = match dataset.as_str() {
            "STRUCTURED_POINTS" => {
                let mut out = Vec::with_capacity(n_points);
                for k in 0..dims[2] {
                    for j in 0..dims[1] {
                        for i in 0..dims[0] {
                            let ijk = [i, j, k];
                            out.push([0, 1, 2].map(|a| origin[a] + ijk[a] as f64 * spacing[a]));
                        }
                    }
                }
                out
            }
            "RECTILINEAR_GRID" => {
                let [Some(xs), Some(ys), Some(zs)] = axes else {
                    return Err(p.err(
                        end,
                        "expected X_COORDINATES, Y_COORDINATES and Z_COORDINATES, found the end of the file",
                    ));
                };
                let mut out = Vec::with_capacity(n_points);
                for &z in &zs {
                    for &y in &ys {
                        out.extend(xs.iter().map(|&x| [x, y, z]));
                    }
                }
                out
            }
            _ => {
                let points =
                    points.ok_or_else(|| p.err(end, "expected a POINTS section, found the end of the file"))?;
                if points.len() != n_points {
                    return Err(
                        p.err(end, format!("POINTS has {} points, but DIMENSIONS gives {n_points}", points.len()))
                    );
                }
                points
            }
        };
        let grid = crate::structured::StructuredGrid { dims, points, point_data, cell_data }.into_unstructured();
        return Ok(Parsed { grid, binary: p.c.binary, types_start: None });
    }
    let points = points.ok_or_else(|| p.err(end, "expected a POINTS section, found the end of the file"))?;
    let (cell_offsets, connectivity) =
        cells.ok_or_else(|| p.err(end, "expected a CELLS section, found the end of the file"))?;
    let (cell_types, types_start) =
        cell_types.ok_or_else(|| p.err(end, "expected a CELL_TYPES section, found the end of the file"))?;
    let grid = UnstructuredGrid {
        points,
        cell_offsets,
        connectivity,
        cell_types,
        point_data,
        cell_data,
        ..Default::default()
    };
    Ok(Parsed { grid, binary: p.c.binary, types_start: Some(types_start) })
}

/// `CELLS n size` followed by `k i0 .. ik-1` for each cell (binary: int32).
fn read_cells_classic(
    p: &mut Legacy<'_>,
    n: u64,
    size: u64,
    n_points: usize,
    pos: usize,
    ty: ValueType,
) -> Result<(CellOffsets, Vec<u32>), ReadError> {
    if n > size {
        return Err(p.err(
            pos,
            format!("CELLS claims {n} cells in a list of {size} numbers, but every cell takes at least one"),
        ));
    }
    let (data, start) = p.values(size, ty, "CELLS", pos)?;
    let mut offsets = Vec::with_capacity(n as usize + 1);
    offsets.push(0);
    let mut connectivity = Vec::with_capacity(data.len());
    let mut i = 0usize;
    for cell in 0..n as usize {
        let Some(&k) = data.get(i) else {
            let at = p.value_position(start, i, ty);
            return Err(
                p.err(at, format!("CELLS claims {n} cells in {size} numbers, but the numbers run out at cell {cell}"))
            );
        };
        if k.fract() != 0.0 || k < 0.0 || i as f64 + 1.0 + k > data.len() as f64 {
            let at = p.value_position(start, i, ty);
            let left = data.len() - i - 1;
            return Err(p.err(at, format!("cell {cell}: expected a point count of at most {left}, found {k}")));
        }
        for (j, &v) in data.iter().enumerate().skip(i + 1).take(k as usize) {
            let index = vertex_index(v, n_points)
                .map_err(|e| p.err(p.value_position(start, j, ty), format!("cell {cell}: {e}")))?;
            connectivity.push(index);
        }
        i += 1 + k as usize;
        offsets.push(connectivity.len());
    }
    if i != data.len() {
        let at = p.value_position(start, i, ty);
        return Err(p.err(at, format!("CELLS claims its {n} cells take {size} numbers, but they take {i}")));
    }
    Ok((CellOffsets::Listed(offsets), connectivity))
}

/// VTK 5.x: `CELLS noffsets nconnectivity`, `OFFSETS type` with the offsets, `CONNECTIVITY type` with the
/// point indices.
fn read_cells_5x(
    p: &mut Legacy<'_>,
    n_offsets: u64,
    n_connectivity: u64,
    n_points: usize,
    opos: usize,
    otoks: &[&[u8]],
) -> Result<(CellOffsets, Vec<u32>), ReadError> {
    let ty = p.value_type(otoks, 1, opos)?;
    let ty = p.integer_type(ty, opos, "OFFSETS")?;
    let (raw_offsets, ostart) = p.raw_values(n_offsets, ty, "OFFSETS", opos)?;
    let (cpos, ctoks) = p.expect_line("CONNECTIVITY")?;
    if !ctoks[0].eq_ignore_ascii_case(b"CONNECTIVITY") {
        return Err(p.err(cpos, format!("expected CONNECTIVITY, found {}", show(ctoks[0]))));
    }
    let cty = p.value_type(&ctoks, 1, cpos)?;
    let cty = p.integer_type(cty, cpos, "CONNECTIVITY")?;
    let (raw_connectivity, cstart) = p.raw_values(n_connectivity, cty, "CONNECTIVITY", cpos)?;
    let connectivity = || {
        raw_connectivity.map_parallel(|v| v.whole_below(n_points as u64).map(|i| i as u32)).map_err(|j| {
            let e = vertex_index(raw_connectivity.get(j), n_points).err().unwrap_or_default();
            p.err(p.value_position(cstart, j, cty), e)
        })
    };
    // Cells of k nodes each (a file of tetrahedra: 4) need no list: offset i is k i, up to the end.
    let k = raw_offsets.get(1);
    let uniform = n_offsets >= 2
        && k >= 1.0
        && (n_offsets - 1).checked_mul(k as u64) == Some(n_connectivity)
        && raw_offsets
            .map_parallel_indexed(|i, o| (o.whole_below(u64::MAX) == Some(k as u64 * i as u64)).then_some(()))
            .is_ok();
    if uniform {
        return Ok((CellOffsets::Uniform(k as usize), connectivity()?));
    }
    // Offsets start at 0, never decrease and stay within the connectivity.
    let (mut previous, mut first) = (0, true);
    let mut offsets = raw_offsets
        .map(|o| {
            let o = o.whole_below(n_connectivity.saturating_add(1)).filter(|&o| o >= previous && (o == 0 || !first))?;
            (previous, first) = (o, false);
            Some(o as usize)
        })
        .map_err(|i| {
            let previous = if i == 0 { 0.0 } else { raw_offsets.get(i - 1) };
            let at = p.value_position(ostart, i, ty);
            p.err(
                at,
                format!("offset {i}: expected a value from {previous} to {n_connectivity} (offsets start at 0 and never decrease), found {}", raw_offsets.get(i)),
            )
        })?;
    if offsets.is_empty() {
        offsets.push(0);
    }
    let last = *offsets.last().expect("offsets has at least one entry, pushed above");
    if last as u64 != n_connectivity {
        let at = p.value_position(ostart, offsets.len() - 1, ty);
        return Err(p.err(at, format!("the last offset is {last}, but CONNECTIVITY has {n_connectivity} entries")));
    }
    Ok((CellOffsets::Listed(offsets), connectivity()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_percent_decoded() {
        assert_eq!(decode_name(b"Von%20Mises"), "Von Mises");
        assert_eq!(decode_name(b"100%"), "100%");
        assert_eq!(decode_name(b"a%2"), "a%2");
    }

    const ASCII_5X: &str = "# vtk DataFile Version 5.1\nt\nASCII\nDATASET UNSTRUCTURED_GRID\n\
        POINTS 5 float\n0 0 0 1 0 0 0 1 0 0 0 1 1 1 1\n\
        CELLS 3 8\nOFFSETS vtktypeint64\n0 4 8\nCONNECTIVITY vtktypeint64\n0 1 2 3 1 2 3 4\n\
        CELL_TYPES 2\n10\n10\nCELL_DATA 2\nSCALARS c int 1\n7 8\n\
        POINT_DATA 5\nNORMALS n float\n0 0 1 0 0 1 0 0 1 0 0 1 0 0 1\nSCALARS s double\nLOOKUP_TABLE default\n1 2 3 4 5\n";

    #[test]
    fn reads_the_5x_cell_layout() {
        let mesh = read_bytes(ASCII_5X.as_bytes(), "t.vtk").unwrap();
        assert_eq!(mesh.tets(), &[[0, 1, 2, 3], [1, 2, 3, 4]]);
        assert_eq!(mesh.field("c").unwrap().values, vec![7.0, 8.0]);
        assert_eq!(mesh.field("s").unwrap().values, vec![1.0, 2.0, 3.0, 4.0, 5.0]);
    }

    #[test]
    fn errors_point_at_the_line() {
        let bad = ASCII_5X.replace("0 1 2 3 1 2 3 4", "0 1 2 3 1 2 3 9");
        let e = read_bytes(bad.as_bytes(), "t.vtk").unwrap_err();
        assert_eq!(e.location, Some(Location::Line(11)), "{e}");
        assert!(e.message.contains("out of range"), "{e}");
        let bad = ASCII_5X.replace("CELL_TYPES 2\n10\n10", "CELL_TYPES 2\n10\n12");
        let e = read_bytes(bad.as_bytes(), "t.vtk").unwrap_err();
        assert_eq!(e.location, Some(Location::Line(14)), "{e}");
        assert!(e.message.contains("cell 1 is a hexahedron, which has 8 points, but it lists 4"), "{e}");
    }
}
