//! Gmsh MSH files (`.msh`): versions 2.2 and 4.1, ASCII and binary (either byte order).
//!
//! Read: `$MeshFormat`, `$Nodes`, `$Elements`, `$NodeData` and `$ElementData`; `$Entities` is parsed to
//! be skipped (4.1 binary), and every other section (`$PhysicalNames`, `$Periodic`, `$Comments`, ...) is
//! read past to its `$End` line, as Gmsh itself does.
//!
//! * **Nodes** keep their order in the file; their tags (any positive numbers, sparse or unordered) are
//!   mapped to point indices. 4.1 parametric coordinates are read past.
//! * **Elements**: tetrahedra (type 4), hexahedra (5), prisms (6, turned into VTK's wedge order 0 2 1 3 5
//!   4, since Gmsh's triangle 0-1-2 faces the other way) and pyramids (7) are split by
//!   [`tetray::cells`]; their higher-order versions (11 and 29-31 tetrahedra, 12, 17, 92, 93 hexahedra,
//!   13 and 18 prisms, 14 and 19 pyramids) through their corner nodes, with a warning; points, lines,
//!   triangles and quadrangles of any order are skipped with a warning, as for VTK files.
//! * **Views** (`$NodeData`, `$ElementData`) become fields named by the view's first string tag: one
//!   component a scalar, three a vector (magnitude and components), others skipped with a warning. A
//!   view given for several time steps (several sections with the same name) keeps the last one in the
//!   file, with a note; [`time_steps`] lists the steps (integer tag, and time from the real tag) and
//!   [`read_bytes_at_step`] reads the views of one, which is how [`crate::series`] makes every step of
//!   the file a step of a series. Nodes or elements a view gives no value for get NaN, which renders transparent.
//!   `$ElementNodeData` is skipped with a warning.
//!
//! Not supported: MSH 1, 3 and 4.0 (re-save with Gmsh as 4.1 or 2.2), element types beyond the table
//! below. Errors give lines in ASCII files and byte offsets in binary ones.

use crate::error::{Location, ReadError};
use crate::grid::{count_name, print_warnings, CellOffsets, DataArray, UnstructuredGrid};
use crate::numeric::{decode, parse_ascii, parse_count, ByteOrder, ScalarType};
use crate::text::{line_of, show, tokens, Cursor};
use crate::ReadReport;
use std::collections::{BTreeMap, HashMap};
use tetray::cells::vtk;
use tetray::Mesh;

/// A Gmsh element type: its name's shape, node count, dimension, the VTK type of its linear form, and
/// its corner count.
struct ElementType {
    shape: &'static str,
    nodes: usize,
    vtk_type: u8,
    corners: usize,
}

fn element_type(t: i64) -> Option<ElementType> {
    let (shape, nodes, vtk_type, corners) = match t {
        1 => ("line", 2, 3, 2),
        2 => ("triangle", 3, 5, 3),
        3 => ("quadrangle", 4, 9, 4),
        4 => ("tetrahedron", 4, vtk::TETRA, 4),
        5 => ("hexahedron", 8, vtk::HEXAHEDRON, 8),
        6 => ("prism", 6, vtk::WEDGE, 6),
        7 => ("pyramid", 5, vtk::PYRAMID, 5),
        8 => ("line", 3, 3, 2),
        9 => ("triangle", 6, 5, 3),
        10 => ("quadrangle", 9, 9, 4),
        11 => ("tetrahedron", 10, vtk::TETRA, 4),
        12 => ("hexahedron", 27, vtk::HEXAHEDRON, 8),
        13 => ("prism", 18, vtk::WEDGE, 6),
        14 => ("pyramid", 14, vtk::PYRAMID, 5),
        15 => ("point", 1, 1, 1),
        16 => ("quadrangle", 8, 9, 4),
        17 => ("hexahedron", 20, vtk::HEXAHEDRON, 8),
        18 => ("prism", 15, vtk::WEDGE, 6),
        19 => ("pyramid", 13, vtk::PYRAMID, 5),
        20 => ("triangle", 9, 5, 3),
        21 => ("triangle", 10, 5, 3),
        22 => ("triangle", 12, 5, 3),
        23 => ("triangle", 15, 5, 3),
        24 => ("triangle", 15, 5, 3),
        25 => ("triangle", 21, 5, 3),
        26 => ("line", 4, 3, 2),
        27 => ("line", 5, 3, 2),
        28 => ("line", 6, 3, 2),
        29 => ("tetrahedron", 20, vtk::TETRA, 4),
        30 => ("tetrahedron", 35, vtk::TETRA, 4),
        31 => ("tetrahedron", 56, vtk::TETRA, 4),
        92 => ("hexahedron", 64, vtk::HEXAHEDRON, 8),
        93 => ("hexahedron", 125, vtk::HEXAHEDRON, 8),
        _ => return None,
    };
    Some(ElementType { shape, nodes, vtk_type, corners })
}

impl ElementType {
    fn name(&self) -> String {
        format!("{}-node {}", self.nodes, self.shape)
    }
    fn is_3d(&self) -> bool {
        matches!(self.vtk_type, vtk::TETRA | vtk::HEXAHEDRON | vtk::WEDGE | vtk::PYRAMID)
    }
}

/// Reads an MSH file's bytes; `name` names it in errors and in the warnings printed on stderr.
pub fn read_bytes(bytes: &[u8], name: &str) -> Result<Mesh, ReadError> {
    let (mesh, report) = read_bytes_with_report(bytes, name)?;
    print_warnings(name, &report);
    Ok(mesh)
}

/// As [`read_bytes`], returning the warnings and the element counts (in Gmsh's names) instead of
/// printing them.
pub fn read_bytes_with_report(bytes: &[u8], name: &str) -> Result<(Mesh, ReadReport), ReadError> {
    read_with_choice(bytes, name, StepChoice::Last)
}

/// One time step of a file's views: the integer tag that numbers it and the real tag that gives its time
/// (that of the first view in the file at this step).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeStep {
    pub step: i64,
    pub time: f64,
}

/// The time steps of a file's views, by ascending step (one, step 0 at time 0, when it has no views).
pub fn time_steps(bytes: &[u8], name: &str) -> Result<Vec<TimeStep>, ReadError> {
    let mut report = ReadReport::default();
    let parsed = parse(bytes, name, &mut report, StepChoice::Last)?;
    Ok(if parsed.steps.is_empty() { vec![TimeStep { step: 0, time: 0.0 }] } else { parsed.steps })
}

/// As [`read_bytes_with_report`], with the views of time step `step` (the integer tag; see
/// [`time_steps`]): each view's section at that step, or, for a view the file gives no values for at
/// that step, its latest earlier one (with a warning); a view that starts later is left out.
pub fn read_bytes_at_step(bytes: &[u8], name: &str, step: i64) -> Result<(Mesh, ReadReport), ReadError> {
    read_with_choice(bytes, name, StepChoice::Step(step))
}

/// Which section of a view given at several time steps becomes its field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum StepChoice {
    /// The last in the file (with a note), as a single-file read has always done.
    Last,
    /// The one at this step (or the latest before it).
    Step(i64),
}

fn read_with_choice(bytes: &[u8], name: &str, choice: StepChoice) -> Result<(Mesh, ReadReport), ReadError> {
    let mut report = ReadReport::default();
    let Parsed { grid, positions, binary, .. } = parse(bytes, name, &mut report, choice)?;
    let locate = |cell: usize| {
        positions
            .get(cell)
            .map(|&pos| if binary { Location::Byte(pos as u64) } else { Location::Line(line_of(bytes, pos)) })
    };
    let mesh = grid.into_mesh_located(name, &locate, &mut report)?;
    Ok((mesh, report))
}

/// Node or element tags to indices: a table when the tags are dense, a hash map otherwise.
enum TagMap {
    Dense { min: u64, slots: Vec<u32> },
    Sparse(HashMap<u64, u32>),
}

impl TagMap {
    /// Builds the map, or returns the index of the first repeated tag.
    fn new(tags: &[u64]) -> Result<TagMap, usize> {
        let (min, max) = tags.iter().fold((u64::MAX, 0), |(lo, hi), &t| (lo.min(t), hi.max(t)));
        if tags.is_empty() || max - min <= 2 * tags.len() as u64 + 1024 {
            let mut slots = vec![u32::MAX; if tags.is_empty() { 0 } else { (max - min + 1) as usize }];
            for (i, &t) in tags.iter().enumerate() {
                let slot = &mut slots[(t - min) as usize];
                if *slot != u32::MAX {
                    return Err(i);
                }
                *slot = i as u32;
            }
            Ok(TagMap::Dense { min, slots })
        } else {
            let mut map = HashMap::with_capacity(tags.len());
            for (i, &t) in tags.iter().enumerate() {
                if map.insert(t, i as u32).is_some() {
                    return Err(i);
                }
            }
            Ok(TagMap::Sparse(map))
        }
    }

    fn get(&self, tag: u64) -> Option<u32> {
        match self {
            TagMap::Dense { min, slots } => {
                tag.checked_sub(*min).and_then(|k| slots.get(k as usize)).copied().filter(|&i| i != u32::MAX)
            }
            TagMap::Sparse(map) => map.get(&tag).copied(),
        }
    }
}

/// One `$NodeData` or `$ElementData` section.
struct View {
    name: String,
    on_nodes: bool,
    step: i64,
    time: f64,
    components: usize,
    /// The nodes or elements (indices) the view gives values for, and their tuples, as in the file: a
    /// view is only made dense (NaN elsewhere) when it is kept, so that memory follows the file's size.
    indices: Vec<u32>,
    values: Vec<f64>,
    /// Where the section starts.
    pos: usize,
}

struct Msh<'a> {
    c: Cursor<'a>,
    binary: bool,
    order: ByteOrder,
    /// `size_t` in 4.1 binary files: 4 or 8 bytes.
    size_t: usize,
    v4: bool,
}

impl<'a> Msh<'a> {
    fn err(&self, pos: usize, message: impl Into<String>) -> ReadError {
        self.c.error(pos, message)
    }

    fn remaining(&self) -> u64 {
        self.c.remaining() as u64
    }

    /// The next non-blank text line, or an error saying what was expected.
    fn line(&mut self, expected: &dyn Fn() -> String) -> Result<(usize, &'a [u8]), ReadError> {
        self.c
            .line()
            .ok_or_else(|| self.err(self.c.bytes.len(), format!("expected {}, found the end of the file", expected())))
    }

    /// A text line holding one count (the 2.2 section sizes and the data sections' tag counts).
    fn count_line(&mut self, expected: &dyn Fn() -> String) -> Result<(usize, u64), ReadError> {
        let (pos, line) = self.line(expected)?;
        let t = tokens(line);
        match t.as_slice() {
            [one] => parse_count(one).map(|n| (pos, n)),
            _ => None,
        }
        .ok_or_else(|| self.err(pos, format!("expected {}, found {}", expected(), show(line))))
    }

    /// `n` bytes of binary data.
    fn take(&mut self, n: usize, what: &dyn Fn() -> String) -> Result<(usize, &'a [u8]), ReadError> {
        let pos = self.c.pos;
        match self.c.bytes.get(pos..pos + n) {
            Some(b) => {
                self.c.pos += n;
                Ok((pos, b))
            }
            None => Err(self.err(
                pos,
                format!(
                    "expected {} ({n} bytes), found only {} bytes before the end of the file",
                    what(),
                    self.remaining()
                ),
            )),
        }
    }

    fn token(&mut self, what: &dyn Fn() -> String, ty: ScalarType) -> Result<(usize, f64), ReadError> {
        let kind = if ty.is_float() { "a number" } else { "an integer" };
        match self.c.token() {
            Some((pos, t)) => parse_ascii(t, ty)
                .map(|v| (pos, v))
                .ok_or_else(|| self.err(pos, format!("expected {kind} for {}, found {}", what(), show(t)))),
            None => {
                Err(self.err(self.c.bytes.len(), format!("expected {kind} for {}, found the end of the file", what())))
            }
        }
    }

    fn binary_value(&mut self, what: &dyn Fn() -> String, ty: ScalarType) -> Result<(usize, f64), ReadError> {
        let order = self.order;
        let (pos, b) = self.take(ty.size(), what)?;
        Ok((pos, decode(b, ty, order)[0]))
    }

    /// An `int` (4 bytes in binary files).
    fn int(&mut self, what: &dyn Fn() -> String) -> Result<(usize, i64), ReadError> {
        let (pos, v) =
            if self.binary { self.binary_value(what, ScalarType::I32)? } else { self.token(what, ScalarType::I64)? };
        Ok((pos, v as i64))
    }

    /// A `size_t` (4.1: `data-size` bytes in binary files), or a non-negative integer.
    fn size(&mut self, what: &dyn Fn() -> String) -> Result<(usize, u64), ReadError> {
        let ty = if self.size_t == 4 { ScalarType::U32 } else { ScalarType::U64 };
        let (pos, v) = if self.binary { self.binary_value(what, ty)? } else { self.token(what, ScalarType::U64)? };
        Ok((pos, v as u64))
    }

    fn double(&mut self, what: &dyn Fn() -> String) -> Result<(usize, f64), ReadError> {
        if self.binary {
            self.binary_value(what, ScalarType::F64)
        } else {
            self.token(what, ScalarType::F64)
        }
    }

    /// A node or element tag: `size_t` in 4.1, `int` in 2.2; positive.
    fn tag(&mut self, what: &dyn Fn() -> String) -> Result<(usize, u64), ReadError> {
        let (pos, v) = if self.v4 {
            self.size(what)?
        } else {
            let (pos, v) = self.int(what)?;
            if v < 0 {
                return Err(self.err(pos, format!("{} is {v}, which is negative", capitalised(&what()))));
            }
            (pos, v as u64)
        };
        Ok((pos, v))
    }

    /// Refuses `count` records of at least `bytes_each` bytes that the rest of the file cannot hold.
    fn check_room(&self, pos: usize, count: u64, bytes_each: u64, what: &str) -> Result<(), ReadError> {
        let need = count.saturating_mul(bytes_each);
        if need > self.remaining() {
            return Err(self.err(
                pos,
                format!("{count} {what} need at least {need} bytes, but only {} remain in the file", self.remaining()),
            ));
        }
        Ok(())
    }

    /// Bytes a value takes at least: its size in binary files, a character and a separator in ASCII ones.
    fn least(&self, binary_size: usize) -> u64 {
        if self.binary {
            binary_size as u64
        } else {
            2
        }
    }

    /// Expects the `$End<section>` line.
    fn end_of(&mut self, section: &str) -> Result<(), ReadError> {
        let want = format!("$End{section}");
        let (pos, line) = self.line(&|| format!("`{want}`"))?;
        if line != want.as_bytes() {
            return Err(self.err(pos, format!("expected `{want}`, found {}", show(line))));
        }
        Ok(())
    }

    /// Reads past a section to the line after its `$End<section>`.
    fn skip_section(&mut self, section: &str, start: usize) -> Result<(), ReadError> {
        let want = format!("$End{section}");
        if self.binary {
            let rest = &self.c.bytes[self.c.pos..];
            if let Some(i) = rest.windows(want.len()).position(|w| w == want.as_bytes()) {
                self.c.pos += i + want.len();
                self.c.raw_line();
                return Ok(());
            }
        } else {
            while let Some((_, line)) = self.c.line() {
                if line == want.as_bytes() {
                    return Ok(());
                }
            }
        }
        Err(self.err(start, format!("section `${section}` has no `{want}` line")))
    }
}

struct Nodes {
    points: Vec<[f64; 3]>,
    tags: TagMap,
}

struct Elements {
    cell_types: Vec<u8>,
    offsets: Vec<usize>,
    connectivity: Vec<u32>,
    tags: TagMap,
    positions: Vec<usize>,
    /// Elements by Gmsh type.
    counts: BTreeMap<i64, usize>,
}

/// A parsed file: its cells with the chosen views as arrays, where each element is, whether it is binary,
/// and the time steps of its views.
struct Parsed {
    grid: UnstructuredGrid,
    positions: Vec<usize>,
    binary: bool,
    steps: Vec<TimeStep>,
}

fn parse(bytes: &[u8], name: &str, report: &mut ReadReport, choice: StepChoice) -> Result<Parsed, ReadError> {
    let mut m = Msh { c: Cursor::new(bytes, name), binary: false, order: ByteOrder::Little, size_t: 8, v4: false };
    match m.c.line() {
        Some((_, l)) if l == b"$MeshFormat" => {}
        Some((pos, l)) => return Err(m.err(pos, format!("expected `$MeshFormat`, found {}", show(l)))),
        None => return Err(m.err(0, "expected `$MeshFormat`, found an empty file")),
    }
    let (pos, line) = m.line(&|| "the format line `version file-type data-size`".into())?;
    let t = tokens(line);
    let [version, file_type, data_size] = t.as_slice() else {
        return Err(m.err(pos, format!("expected the format line `version file-type data-size`, found {}", show(line))));
    };
    m.v4 = match *version {
        b"2" | b"2.0" | b"2.1" | b"2.2" => false,
        b"4.1" => true,
        b"4" | b"4.0" => {
            return Err(m.err(pos, "MSH 4.0 files are not supported: re-save the mesh with Gmsh as version 4.1 or 2.2"))
        }
        other => return Err(m.err(pos, format!("expected MSH version 2.2 or 4.1, found {}", show(other)))),
    };
    m.binary = match *file_type {
        b"0" => false,
        b"1" => true,
        other => return Err(m.err(pos, format!("expected file-type 0 (ASCII) or 1 (binary), found {}", show(other)))),
    };
    let data_size = parse_count(data_size).unwrap_or(0);
    if m.binary {
        if m.v4 && data_size != 4 && data_size != 8 {
            return Err(m.err(pos, format!("expected data-size 4 or 8 (the size of size_t), found {data_size}")));
        }
        if !m.v4 && data_size != 8 {
            return Err(m.err(pos, format!("expected data-size 8 (the size of a double), found {data_size}")));
        }
        m.size_t = data_size as usize;
        // The integer 1, in the writer's byte order.
        let (one_pos, one) = m.take(4, &|| "the integer 1 that gives the byte order".into())?;
        m.order = if one == 1i32.to_le_bytes() {
            ByteOrder::Little
        } else if one == 1i32.to_be_bytes() {
            ByteOrder::Big
        } else {
            return Err(
                m.err(one_pos, format!("expected the integer 1 that gives the byte order, found {}", show(one)))
            );
        };
        m.c.raw_line();
        m.c.binary = true;
    }
    m.end_of("MeshFormat")?;

    let mut nodes: Option<Nodes> = None;
    let mut elements: Option<Elements> = None;
    let mut views: Vec<View> = Vec::new();
    while let Some((pos, line)) = m.c.line() {
        let Some(section) = line.strip_prefix(b"$") else {
            return Err(m.err(pos, format!("expected a section (`$Nodes`, `$Elements`, ...), found {}", show(line))));
        };
        let section = String::from_utf8_lossy(section).into_owned();
        match section.as_str() {
            "Nodes" => {
                if nodes.is_some() {
                    return Err(m.err(pos, "a second `$Nodes` section"));
                }
                nodes = Some(if m.v4 { nodes_v4(&mut m)? } else { nodes_v2(&mut m)? });
                m.end_of("Nodes")?;
            }
            "Elements" => {
                let Some(n) = &nodes else {
                    return Err(m.err(pos, "expected `$Nodes` before `$Elements`"));
                };
                if elements.is_some() {
                    return Err(m.err(pos, "a second `$Elements` section"));
                }
                elements = Some(if m.v4 { elements_v4(&mut m, n)? } else { elements_v2(&mut m, n)? });
                m.end_of("Elements")?;
            }
            "NodeData" | "ElementData" => {
                let on_nodes = section == "NodeData";
                let entities = match (on_nodes, &nodes, &elements) {
                    (true, Some(n), _) => (n.points.len(), &n.tags),
                    (false, _, Some(e)) => (e.cell_types.len(), &e.tags),
                    _ => {
                        let first = if on_nodes { "$Nodes" } else { "$Elements" };
                        return Err(m.err(pos, format!("expected `{first}` before `${section}`")));
                    }
                };
                let view = view(&mut m, on_nodes, entities.0, entities.1)?;
                m.end_of(&section)?;
                views.push(view);
            }
            "Entities" if m.v4 && m.binary => {
                skip_entities(&mut m)?;
                m.end_of("Entities")?;
            }
            "ElementNodeData" => {
                report.warn("`$ElementNodeData` views (values per element node) are not supported and were skipped");
                m.skip_section(&section, pos)?;
            }
            _ => m.skip_section(&section, pos)?,
        }
    }
    let end = bytes.len();
    let nodes = nodes.ok_or_else(|| m.err(end, "expected a `$Nodes` section, found the end of the file"))?;
    let elements = elements.ok_or_else(|| m.err(end, "expected an `$Elements` section, found the end of the file"))?;

    report.cell_counts = elements
        .counts
        .iter()
        .map(|(&t, &n)| (element_type(t).map_or_else(|| format!("type {t}"), |e| e.name()), n))
        .collect();
    let higher: Vec<String> = elements
        .counts
        .iter()
        .filter_map(|(&t, &n)| {
            element_type(t).filter(|e| e.is_3d() && e.nodes > e.corners).map(|e| count_name(n, &e.name()))
        })
        .collect();
    if !higher.is_empty() {
        let single = elements
            .counts
            .iter()
            .filter(|(&t, _)| element_type(t).is_some_and(|e| e.is_3d() && e.nodes > e.corners))
            .map(|(_, &n)| n)
            .sum::<usize>()
            == 1;
        let their = if single { "its" } else { "their" };
        report.warn(format!("{} rendered through {their} corner nodes", higher.join(", ")));
    }

    let mut steps: Vec<TimeStep> = Vec::new();
    for v in &views {
        if !steps.iter().any(|s| s.step == v.step) {
            steps.push(TimeStep { step: v.step, time: v.time });
        }
    }
    steps.sort_by_key(|s| s.step);
    // Views: per name (and association), the last section in the file, or the one at the chosen step
    // (else the latest before it); with the number of sections of that name.
    let mut last: HashMap<(&str, bool), (usize, usize)> = HashMap::new();
    for (i, v) in views.iter().enumerate() {
        let wanted = match choice {
            StepChoice::Last => true,
            StepChoice::Step(s) => v.step <= s,
        };
        let entry = last.entry((v.name.as_str(), v.on_nodes)).or_insert((usize::MAX, 0));
        entry.1 += 1;
        let better = match (choice, entry.0) {
            (_, usize::MAX) | (StepChoice::Last, _) => true,
            (StepChoice::Step(_), kept) => v.step >= views[kept].step,
        };
        if wanted && better {
            entry.0 = i;
        }
    }
    // Dense fields of partial views are refused beyond 4 values per byte of file (a full view already
    // takes at least 12 bytes per value in the file).
    let budget = 4 * bytes.len() as u64 + (1 << 20);
    let mut dense = 0u64;
    let (mut point_data, mut cell_data) = (Vec::new(), Vec::new());
    for (i, v) in views.iter().enumerate() {
        let (kept, sections) = last[&(v.name.as_str(), v.on_nodes)];
        if kept != i {
            continue;
        }
        match choice {
            StepChoice::Last if sections > 1 => report.warn(format!(
                "view '{}' has {sections} time steps; the last in the file (step {}, time {}) is used",
                v.name, v.step, v.time
            )),
            StepChoice::Step(s) if v.step != s => report.warn(format!(
                "view '{}' has no values at step {s}; those of step {} (time {}) are used",
                v.name, v.step, v.time
            )),
            _ => {}
        }
        let (total, what) =
            if v.on_nodes { (nodes.points.len(), "nodes") } else { (elements.cell_types.len(), "elements") };
        if v.indices.len() < total {
            let given = v.indices.len();
            report.warn(format!("view '{}' gives values for {given} of {total} {what}; the others are NaN", v.name));
        }
        dense += (total * v.components) as u64;
        if dense > budget {
            return Err(m.err(
                v.pos,
                format!(
                    "view '{}': the views would take {dense} values, more than a file of {} bytes can justify",
                    v.name,
                    bytes.len()
                ),
            ));
        }
        let c = v.components;
        let mut values = vec![f64::NAN; total * c];
        for (k, &index) in v.indices.iter().enumerate() {
            values[index as usize * c..(index as usize + 1) * c].copy_from_slice(&v.values[k * c..(k + 1) * c]);
        }
        let array = DataArray { name: v.name.clone(), components: c, values };
        if v.on_nodes {
            point_data.push(array);
        } else {
            cell_data.push(array);
        }
    }

    let grid = UnstructuredGrid {
        points: nodes.points,
        cell_offsets: CellOffsets::Listed(elements.offsets),
        connectivity: elements.connectivity,
        cell_types: elements.cell_types,
        point_data,
        cell_data,
        ..Default::default()
    };
    Ok(Parsed { grid, positions: elements.positions, binary: m.binary, steps })
}

fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    c.next().map_or_else(String::new, |f| f.to_uppercase().chain(c).collect())
}

/// Checks a node's coordinates and stores it.
fn push_point(m: &Msh, points: &mut Vec<[f64; 3]>, p: [f64; 3], pos: usize, tag: u64) -> Result<(), ReadError> {
    if let Some(x) = p.iter().find(|x| !x.is_finite()) {
        return Err(m.err(pos, format!("node {tag} has a non-finite coordinate {x}")));
    }
    points.push(p);
    Ok(())
}

fn node_map(m: &Msh, tags: &[u64], positions: &[usize]) -> Result<TagMap, ReadError> {
    TagMap::new(tags).map_err(|i| m.err(positions[i], format!("node tag {} appears twice", tags[i])))
}

/// 2.2: `count`, then `tag x y z` per node.
fn nodes_v2(m: &mut Msh) -> Result<Nodes, ReadError> {
    let (pos, n) = m.count_line(&|| "the number of nodes".into())?;
    m.check_room(pos, n, if m.binary { 28 } else { 8 }, "nodes")?;
    let n = n as usize;
    let mut points = Vec::with_capacity(n);
    let mut tags = Vec::with_capacity(n);
    let mut positions = Vec::with_capacity(n);
    for i in 0..n {
        let (at, tag) = m.tag(&|| format!("the tag of node {i}"))?;
        let mut p = [0.0; 3];
        for (axis, x) in p.iter_mut().enumerate() {
            *x = m.double(&|| format!("coordinate {axis} of node {tag}"))?.1;
        }
        push_point(m, &mut points, p, at, tag)?;
        tags.push(tag);
        positions.push(at);
    }
    Ok(Nodes { tags: node_map(m, &tags, &positions)?, points })
}

/// 4.1: `blocks nodes min max`, then per block `dim tag parametric count`, the block's tags, its
/// coordinates.
fn nodes_v4(m: &mut Msh) -> Result<Nodes, ReadError> {
    let (pos, blocks) = m.size(&|| "the number of node blocks".into())?;
    let (_, n) = m.size(&|| "the number of nodes".into())?;
    m.size(&|| "the smallest node tag".into())?;
    m.size(&|| "the largest node tag".into())?;
    let size_t = m.size_t;
    m.check_room(pos, n, m.least(size_t) + 3 * m.least(8), "nodes")?;
    m.check_room(pos, blocks, 3 * m.least(4) + m.least(size_t), "node blocks")?;
    let n = n as usize;
    let mut points = Vec::with_capacity(n);
    let mut tags = Vec::with_capacity(n);
    let mut positions = Vec::with_capacity(n);
    for b in 0..blocks {
        let (bpos, dim) = m.int(&|| format!("the dimension of node block {b}"))?;
        m.int(&|| format!("the entity tag of node block {b}"))?;
        let (_, parametric) = m.int(&|| format!("the parametric flag of node block {b}"))?;
        let (_, count) = m.size(&|| format!("the number of nodes in block {b}"))?;
        if !(0..=3).contains(&dim) || !(0..=1).contains(&parametric) {
            return Err(m.err(bpos, format!("node block {b}: expected a dimension 0 to 3 and a parametric flag 0 or 1, found {dim} and {parametric}")));
        }
        if count > (n - tags.len()) as u64 {
            return Err(m.err(
                bpos,
                format!("node block {b} has {count} nodes, more than the {n} the section header announces"),
            ));
        }
        let extra = if parametric == 1 { dim as usize } else { 0 };
        m.check_room(bpos, count, m.least(size_t) + (3 + extra as u64) * m.least(8), "nodes")?;
        let first = tags.len();
        for i in 0..count as usize {
            let (at, tag) = m.tag(&|| format!("the tag of node {i} of block {b}"))?;
            tags.push(tag);
            positions.push(at);
        }
        for i in 0..count as usize {
            let tag = tags[first + i];
            let mut p = [0.0; 3];
            let mut at = 0;
            for (axis, x) in p.iter_mut().enumerate() {
                let (pos, v) = m.double(&|| format!("coordinate {axis} of node {tag}"))?;
                if axis == 0 {
                    at = pos;
                }
                *x = v;
            }
            for k in 0..extra {
                m.double(&|| format!("parametric coordinate {k} of node {tag}"))?;
            }
            push_point(m, &mut points, p, at, tag)?;
        }
    }
    if tags.len() != n {
        return Err(m.err(pos, format!("the section header announces {n} nodes, but its blocks hold {}", tags.len())));
    }
    Ok(Nodes { tags: node_map(m, &tags, &positions)?, points })
}

/// Element lists being built.
struct ElementSink<'n> {
    nodes: &'n Nodes,
    out: Elements,
    raw_tags: Vec<u64>,
    scratch: Vec<u32>,
}

impl<'n> ElementSink<'n> {
    fn new(nodes: &'n Nodes, n: usize) -> Self {
        ElementSink {
            nodes,
            out: Elements {
                cell_types: Vec::with_capacity(n),
                offsets: {
                    let mut o = Vec::with_capacity(n + 1);
                    o.push(0);
                    o
                },
                connectivity: Vec::with_capacity(n * 4),
                tags: TagMap::Sparse(HashMap::new()),
                positions: Vec::with_capacity(n),
                counts: BTreeMap::new(),
            },
            raw_tags: Vec::with_capacity(n),
            scratch: Vec::new(),
        }
    }

    /// Reads the nodes of one element of type `ty` and stores it.
    fn element(&mut self, m: &mut Msh, pos: usize, tag: u64, ty: i64, et: &ElementType) -> Result<(), ReadError> {
        self.scratch.clear();
        for k in 0..et.nodes {
            let (at, node) = m.tag(&|| format!("node {k} of element {tag}"))?;
            if k < et.corners {
                let index = self.nodes.tags.get(node).ok_or_else(|| {
                    m.err(at, format!("element {tag} refers to node {node}, which is not in `$Nodes`"))
                })?;
                self.scratch.push(index);
            }
        }
        if et.vtk_type == vtk::WEDGE {
            // Gmsh's prism: triangle 0-1-2 faces 3-4-5; VTK's wedge: it faces away.
            self.scratch.swap(1, 2);
            self.scratch.swap(4, 5);
        }
        self.out.connectivity.extend_from_slice(&self.scratch);
        self.out.offsets.push(self.out.connectivity.len());
        self.out.cell_types.push(et.vtk_type);
        self.out.positions.push(pos);
        *self.out.counts.entry(ty).or_default() += 1;
        self.raw_tags.push(tag);
        Ok(())
    }

    fn finish(mut self, m: &Msh) -> Result<Elements, ReadError> {
        let positions = &self.out.positions;
        self.out.tags = TagMap::new(&self.raw_tags)
            .map_err(|i| m.err(positions[i], format!("element tag {} appears twice", self.raw_tags[i])))?;
        Ok(self.out)
    }
}

fn known_type(m: &Msh, pos: usize, ty: i64) -> Result<ElementType, ReadError> {
    element_type(ty).ok_or_else(|| {
        m.err(pos, format!("element type {ty} is not supported (points, lines, triangles, quadrangles, tetrahedra, hexahedra, prisms and pyramids up to their Gmsh high-order forms are)"))
    })
}

/// 2.2: `count`, then per element `tag type ntags tags... nodes...` (ASCII) or blocks of `type count
/// ntags` followed by `tag tags... nodes...` per element (binary).
fn elements_v2(m: &mut Msh, nodes: &Nodes) -> Result<Elements, ReadError> {
    let (pos, n) = m.count_line(&|| "the number of elements".into())?;
    m.check_room(pos, n, if m.binary { 12 } else { 8 }, "elements")?;
    let mut sink = ElementSink::new(nodes, n as usize);
    let mut read = 0u64;
    while read < n {
        if m.binary {
            let (hpos, ty) = m.int(&|| format!("the type of element block at element {read}"))?;
            let (_, count) = m.int(&|| "the number of elements in the block".into())?;
            let (_, ntags) = m.int(&|| "the number of tags of the block's elements".into())?;
            let et = known_type(m, hpos, ty)?;
            if count < 1 || count as u64 > n - read || !(0..=64).contains(&ntags) {
                return Err(m.err(
                    hpos,
                    format!(
                        "element block: expected 1 to {} elements with 0 to 64 tags, found {count} with {ntags}",
                        n - read
                    ),
                ));
            }
            m.check_room(hpos, count as u64, 4 * (1 + ntags as u64 + et.nodes as u64), "elements")?;
            for _ in 0..count {
                let (at, tag) = m.tag(&|| format!("the tag of element {read}"))?;
                for k in 0..ntags {
                    m.int(&|| format!("tag {k} of element {tag}"))?;
                }
                sink.element(m, at, tag, ty, &et)?;
                read += 1;
            }
        } else {
            let (at, tag) = m.tag(&|| format!("the tag of element {read}"))?;
            let (tpos, ty) = m.int(&|| format!("the type of element {tag}"))?;
            let et = known_type(m, tpos, ty)?;
            let (npos, ntags) = m.int(&|| format!("the number of tags of element {tag}"))?;
            if !(0..=64).contains(&ntags) {
                return Err(m.err(npos, format!("element {tag}: expected 0 to 64 tags, found {ntags}")));
            }
            for k in 0..ntags {
                m.int(&|| format!("tag {k} of element {tag}"))?;
            }
            sink.element(m, at, tag, ty, &et)?;
            read += 1;
        }
    }
    sink.finish(m)
}

/// 4.1: `blocks elements min max`, then per block `dim tag type count` and `tag nodes...` per element.
fn elements_v4(m: &mut Msh, nodes: &Nodes) -> Result<Elements, ReadError> {
    let (pos, blocks) = m.size(&|| "the number of element blocks".into())?;
    let (_, n) = m.size(&|| "the number of elements".into())?;
    m.size(&|| "the smallest element tag".into())?;
    m.size(&|| "the largest element tag".into())?;
    let size_t = m.size_t;
    m.check_room(pos, n, 2 * m.least(size_t), "elements")?;
    m.check_room(pos, blocks, 3 * m.least(4) + m.least(size_t), "element blocks")?;
    let mut sink = ElementSink::new(nodes, n as usize);
    for b in 0..blocks {
        m.int(&|| format!("the dimension of element block {b}"))?;
        m.int(&|| format!("the entity tag of element block {b}"))?;
        let (tpos, ty) = m.int(&|| format!("the element type of block {b}"))?;
        let et = known_type(m, tpos, ty)?;
        let (cpos, count) = m.size(&|| format!("the number of elements in block {b}"))?;
        let before = sink.raw_tags.len() as u64;
        if count > n - before {
            return Err(m.err(
                cpos,
                format!("element block {b} has {count} elements, more than the {n} the section header announces"),
            ));
        }
        m.check_room(cpos, count, (1 + et.nodes as u64) * m.least(size_t), "elements")?;
        for i in 0..count {
            let (at, tag) = m.tag(&|| format!("the tag of element {i} of block {b}"))?;
            sink.element(m, at, tag, ty, &et)?;
        }
    }
    if sink.raw_tags.len() as u64 != n {
        return Err(m.err(
            pos,
            format!("the section header announces {n} elements, but its blocks hold {}", sink.raw_tags.len()),
        ));
    }
    sink.finish(m)
}

/// 4.1 binary `$Entities`: counts per dimension, then points (`tag x y z nphys phys...`) and curves,
/// surfaces, volumes (`tag box(6) nphys phys... nbound bound...`).
fn skip_entities(m: &mut Msh) -> Result<(), ReadError> {
    let mut counts = [0u64; 4];
    for (d, c) in counts.iter_mut().enumerate() {
        let (pos, n) = m.size(&|| format!("the number of entities of dimension {d}"))?;
        m.check_room(pos, n, 4 + 24 + m.size_t as u64, "entities")?;
        *c = n;
    }
    for (d, &count) in counts.iter().enumerate() {
        for e in 0..count {
            let what = || format!("entity {e} of dimension {d}");
            m.int(&what)?;
            for _ in 0..if d == 0 { 3 } else { 6 } {
                m.double(&what)?;
            }
            let lists = if d == 0 { 1 } else { 2 };
            for _ in 0..lists {
                let (pos, k) = m.size(&what)?;
                m.check_room(pos, k, 4, "entity tags")?;
                m.take(4 * k as usize, &what)?;
            }
        }
    }
    Ok(())
}

/// A `$NodeData` or `$ElementData` section: string tags (the first is the name), real tags (the first is
/// the time), integer tags (time step, components, entries), then `tag value...` per entry.
fn view(m: &mut Msh, on_nodes: bool, total: usize, map: &TagMap) -> Result<View, ReadError> {
    let section = if on_nodes { "NodeData" } else { "ElementData" };
    let (pos, n_strings) = m.count_line(&|| format!("the number of string tags of `${section}`"))?;
    m.check_room(pos, n_strings, 2, "string tags")?;
    let mut name = None;
    for _ in 0..n_strings {
        let (_, line) = m.line(&|| "a string tag".into())?;
        let text = String::from_utf8_lossy(line);
        let text = text.trim();
        let text = text.strip_prefix('"').and_then(|t| t.strip_suffix('"')).unwrap_or(text);
        name.get_or_insert_with(|| text.to_string());
    }
    let name = name.unwrap_or_else(|| format!("{section}{pos}"));
    let (rpos, n_reals) = m.count_line(&|| format!("the number of real tags of view '{name}'"))?;
    m.check_room(rpos, n_reals, 2, "real tags")?;
    let mut time = 0.0;
    for k in 0..n_reals {
        let (at, line) = m.line(&|| "a real tag".into())?;
        let value = std::str::from_utf8(line).ok().and_then(|t| t.trim().parse::<f64>().ok());
        let value = value.ok_or_else(|| {
            m.err(at, format!("expected a number for real tag {k} of view '{name}', found {}", show(line)))
        })?;
        if k == 0 {
            time = value;
        }
    }
    let (ipos, n_ints) = m.count_line(&|| format!("the number of integer tags of view '{name}'"))?;
    m.check_room(ipos, n_ints, 2, "integer tags")?;
    let mut ints = Vec::new();
    for k in 0..n_ints {
        let (at, line) = m.line(&|| "an integer tag".into())?;
        let value = std::str::from_utf8(line).ok().and_then(|t| t.trim().parse::<i64>().ok());
        ints.push(value.ok_or_else(|| {
            m.err(at, format!("expected an integer for integer tag {k} of view '{name}', found {}", show(line)))
        })?);
    }
    if ints.len() < 3 {
        return Err(m.err(
            ipos,
            format!(
                "view '{name}': expected at least 3 integer tags (time step, components, entries), found {}",
                ints.len()
            ),
        ));
    }
    let (step, components, entries) = (ints[0], ints[1], ints[2]);
    if !(1..=64).contains(&components) {
        return Err(m.err(ipos, format!("view '{name}': expected 1 to 64 components, found {components}")));
    }
    if entries < 0 || entries as u64 > total as u64 {
        return Err(m.err(
            ipos,
            format!(
                "view '{name}': expected at most {total} entries (one per {}), found {entries}",
                if on_nodes { "node" } else { "element" }
            ),
        ));
    }
    let components = components as usize;
    m.check_room(ipos, entries as u64, m.least(4) + components as u64 * m.least(8), "values")?;
    let entries = entries as usize;
    let thing = if on_nodes { "node" } else { "element" };
    let mut indices = Vec::with_capacity(entries);
    let mut positions = Vec::with_capacity(entries);
    let mut values = Vec::with_capacity(entries * components);
    for e in 0..entries {
        let (at, tag) = m.int(&|| format!("the {thing} tag of entry {e} of view '{name}'"))?;
        let index = u64::try_from(tag).ok().and_then(|t| map.get(t)).ok_or_else(|| {
            m.err(at, format!("view '{name}': entry {e} is for {thing} {tag}, which the mesh does not have"))
        })?;
        indices.push(index);
        positions.push((at, tag));
        for k in 0..components {
            values.push(m.double(&|| format!("component {k} of {thing} {tag} in view '{name}'"))?.1);
        }
    }
    let mut order: Vec<usize> = (0..entries).collect();
    order.sort_unstable_by_key(|&e| (indices[e], e));
    if let Some(w) = order.windows(2).find(|w| indices[w[0]] == indices[w[1]]) {
        let (at, tag) = positions[w[1]];
        return Err(m.err(at, format!("view '{name}': {thing} {tag} has two entries")));
    }
    Ok(View { name, on_nodes, step, time, components, indices, values, pos })
}

#[cfg(test)]
mod tests {
    use super::*;

    const V2: &str = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$PhysicalNames\n1\n3 1 \"solid\"\n$EndPhysicalNames\n\
        $Nodes\n5\n10 0 0 0\n20 1 0 0\n30 0 1 0\n40 0 0 1\n50 1 1 1\n$EndNodes\n\
        $Elements\n3\n1 2 2 0 1 10 20 30\n2 4 2 1 1 10 20 30 40\n3 4 2 1 1 20 30 40 50\n$EndElements\n\
        $NodeData\n1\n\"T\"\n1\n0.0\n3\n0\n1\n5\n10 1\n20 2\n30 3\n40 4\n50 nan\n$EndNodeData\n\
        $NodeData\n1\n\"T\"\n1\n1.5\n3\n1\n1\n4\n10 5\n20 6\n30 7\n40 8\n$EndNodeData\n\
        $ElementData\n1\n\"p\"\n1\n0.0\n3\n0\n1\n2\n2 100\n3 200\n$EndElementData\n";

    #[test]
    fn reads_2_2_ascii_with_views_and_time_steps() {
        let (mesh, report) = read_bytes_with_report(V2.as_bytes(), "t.msh").unwrap();
        assert_eq!(mesh.tets(), &[[0, 1, 2, 3], [1, 2, 3, 4]]);
        let t = &mesh.field("T").unwrap().values;
        assert_eq!(&t[..4], &[5.0, 6.0, 7.0, 8.0]);
        assert!(t[4].is_nan());
        assert_eq!(mesh.field("p").unwrap().values, vec![100.0, 200.0]);
        let counts: Vec<(&str, usize)> = report.cell_counts.iter().map(|(n, c)| (n.as_str(), *c)).collect();
        assert_eq!(counts, [("3-node triangle", 1), ("4-node tetrahedron", 2)]);
        assert!(
            report
                .warnings
                .iter()
                .any(|w| w.contains("view 'T' has 2 time steps; the last in the file (step 1, time 1.5)")),
            "{report:?}"
        );
        assert!(report.warnings.iter().any(|w| w.contains("skipped 1 triangle")), "{report:?}");
    }

    #[test]
    fn errors_name_the_line() {
        let e = read_bytes(V2.replace("1 20 30 40 50", "1 20 30 40 60").as_bytes(), "t.msh").unwrap_err();
        assert_eq!(e.location, Some(Location::Line(20)), "{e}");
        assert!(e.message.contains("element 3 refers to node 60, which is not in `$Nodes`"), "{e}");
        let e = read_bytes(V2.replace("2.2 0 8", "4 0 8").as_bytes(), "t.msh").unwrap_err();
        assert!(e.message.contains("MSH 4.0 files are not supported"), "{e}");
        let e = read_bytes(V2.replace("50 1 1 1", "50 1 inf 1").as_bytes(), "t.msh").unwrap_err();
        assert!(e.message.contains("node 50 has a non-finite coordinate inf"), "{e}");
        let e = read_bytes(V2.replace("$Nodes\n5", "$Nodes\n500").as_bytes(), "t.msh").unwrap_err();
        assert!(e.message.contains("500 nodes need at least 4000 bytes"), "{e}");
    }

    #[test]
    fn partial_views_cannot_blow_up_memory() {
        // 100 000 nodes (binary 4.1, 3.2 MB), then tiny views of 64 components giving one value each:
        // each would be 6.4 M values dense. They are refused once the total passes 4 values per byte.
        let n = 100_000u64;
        let mut f = b"$MeshFormat\n4.1 1 8\n".to_vec();
        f.extend(1i32.to_le_bytes());
        f.extend(b"\n$EndMeshFormat\n$Nodes\n");
        [1, n, 1, n].iter().for_each(|v| f.extend(v.to_le_bytes()));
        [3i32, 1, 0].iter().for_each(|v| f.extend(v.to_le_bytes()));
        f.extend(n.to_le_bytes());
        (1..=n).for_each(|t| f.extend(t.to_le_bytes()));
        (0..n).for_each(|i| [i as f64, (i % 7) as f64, (i % 11) as f64].iter().for_each(|x| f.extend(x.to_le_bytes())));
        f.extend(b"\n$EndNodes\n$Elements\n");
        [1u64, 1, 1, 1].iter().for_each(|v| f.extend(v.to_le_bytes()));
        [3i32, 1, 4].iter().for_each(|v| f.extend(v.to_le_bytes()));
        [1u64, 1, 1, 2, 3, 4].iter().for_each(|v| f.extend(v.to_le_bytes()));
        f.extend(b"\n$EndElements\n");
        for k in 0..10 {
            f.extend(format!("$NodeData\n1\n\"v{k}\"\n1\n0\n3\n0\n64\n1\n").as_bytes());
            f.extend(1i32.to_le_bytes());
            (0..64).for_each(|_| f.extend(1.0f64.to_le_bytes()));
            f.extend(b"\n$EndNodeData\n");
        }
        let e = read_bytes(&f, "big.msh").unwrap_err();
        assert!(e.message.contains("the views would take"), "{e}");
        assert!(matches!(e.location, Some(Location::Byte(_))), "{e}");
    }

    #[test]
    fn second_order_tetrahedra_keep_their_corners() {
        let mut f = String::from("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n10\n");
        let p = [
            [0, 0, 0],
            [2, 0, 0],
            [0, 2, 0],
            [0, 0, 2],
            [1, 0, 0],
            [1, 1, 0],
            [0, 1, 0],
            [0, 0, 1],
            [0, 1, 1],
            [1, 0, 1],
        ];
        for (i, q) in p.iter().enumerate() {
            f += &format!("{} {} {} {}\n", i + 1, q[0], q[1], q[2]);
        }
        f += "$EndNodes\n$Elements\n1\n1 11 2 0 1 1 2 3 4 5 6 7 8 9 10\n$EndElements\n";
        let (mesh, report) = read_bytes_with_report(f.as_bytes(), "q.msh").unwrap();
        assert_eq!(mesh.tets(), &[[0, 1, 2, 3]]);
        assert_eq!(report.cell_counts, vec![("10-node tetrahedron".to_string(), 1)]);
        assert_eq!(report.warnings, vec!["1 10-node tetrahedron rendered through its corner nodes".to_string()]);
    }
}
