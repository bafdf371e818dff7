//! TetGen's node and element files (`x.node` + `x.ele`), as `tetgen` writes them.
//!
//! * `.node`: a header `<points> <dimension (3)> <attributes> <boundary markers (0 or 1)>`, then one line
//!   per point: `<index> <x> <y> <z> [attributes...] [marker]`.
//! * `.ele`: a header `<tetrahedra> <nodes per tetrahedron (4 or 10)> <attributes>`, then one line per
//!   tetrahedron: `<index> <node>... [attributes...]`. Ten nodes are a quadratic tetrahedron (`-o2`),
//!   corners first; it is rendered through its corners.
//!
//! `#` starts a comment anywhere on a line; blank lines are ignored. Points are numbered from 0 or from 1,
//! as the first point of the `.node` file says (TetGen's `-z`), and consecutively from there; the `.ele`
//! file's node indices use the same base. Point attributes become the point fields `attribute_1`,
//! `attribute_2`, ...; the tetrahedra's first attribute (TetGen's region attribute, `-A`) becomes the cell
//! field `region`, further ones `region_2`, ... Boundary markers are read past. Anything but comments
//! after the last point or tetrahedron is an error (it means the counts are wrong).

use crate::error::ReadError;
use crate::grid::{print_warnings, CellOffsets, DataArray, UnstructuredGrid};
use crate::numeric::{parse_ascii, parse_count, ScalarType};
use crate::text::{line_of, show};
use crate::ReadReport;
use tetray::cells::vtk;
use tetray::Mesh;

/// Reads a `.node` and an `.ele` file's bytes; the names are used in errors and in the warnings printed
/// on stderr.
pub fn read_bytes(node: &[u8], node_name: &str, ele: &[u8], ele_name: &str) -> Result<Mesh, ReadError> {
    let (mesh, report) = read_bytes_with_report(node, node_name, ele, ele_name)?;
    print_warnings(ele_name, &report);
    Ok(mesh)
}

/// As [`read_bytes`], returning the warnings and cell counts instead of printing them.
pub fn read_bytes_with_report(
    node: &[u8],
    node_name: &str,
    ele: &[u8],
    ele_name: &str,
) -> Result<(Mesh, ReadReport), ReadError> {
    let (points, point_data, base) = read_nodes(node, node_name)?;
    let n_points = points.len();
    let mut lines = Lines { bytes: ele, pos: 0, name: ele_name };
    let (hpos, header) = lines.next_record().ok_or_else(|| {
        lines.error(
            ele.len(),
            "expected the header `<tetrahedra> <nodes per tetrahedron> <attributes>`, found the end of the file",
        )
    })?;
    let mut h = header_values(&lines, hpos, header, 3, "<tetrahedra> <nodes per tetrahedron> <attributes>")?;
    let n_tets = h.remove(0);
    let per = h.first().copied().unwrap_or(4);
    let n_attributes = h.get(1).copied().unwrap_or(0);
    if per != 4 && per != 10 {
        return Err(lines.error(hpos, format!("expected 4 or 10 nodes per tetrahedron, found {per}")));
    }
    if n_tets == 0 {
        return Err(lines.error(hpos, "the .ele file lists no tetrahedra"));
    }
    let per_line = n_attributes.saturating_add(1 + per);
    lines.check_room(hpos, n_tets, per_line, "tetrahedra")?;
    let (n_tets, per, n_attributes) = (n_tets as usize, per as usize, n_attributes as usize);
    let mut connectivity = Vec::with_capacity(n_tets * per);
    let mut attributes = vec![Vec::with_capacity(n_tets); n_attributes];
    let mut starts = Vec::with_capacity(n_tets);
    for t in 0..n_tets {
        let (pos, record) = lines.expect_record(&format!("tetrahedron {t}"))?;
        starts.push(pos);
        let mut values = Values { lines: &lines, pos, tokens: tokens(record), what: format!("tetrahedron {t}") };
        values.integer("its index")?;
        for k in 0..per {
            let (at, v) = values.integer_at(&format!("node {k}"))?;
            if v < base as i64 || v - base as i64 >= n_points as i64 {
                return Err(lines.error(
                    at,
                    format!(
                        "tetrahedron {t}: point index {v} is out of range: there are {n_points} points, numbered from {base}"
                    ),
                ));
            }
            connectivity.push((v - base as i64) as u32);
        }
        for (k, column) in attributes.iter_mut().enumerate() {
            column.push(values.number(&format!("attribute {}", k + 1))?);
        }
        values.end()?;
    }
    lines.expect_end(&format!("{n_tets} tetrahedra"))?;
    let cell_data = attributes
        .into_iter()
        .enumerate()
        .map(|(k, values)| DataArray {
            name: if k == 0 { "region".to_string() } else { format!("region_{}", k + 1) },
            components: 1,
            values,
        })
        .collect();
    let cell_type = if per == 4 { vtk::TETRA } else { vtk::QUADRATIC_TETRA };
    let grid = UnstructuredGrid {
        points,
        cell_offsets: CellOffsets::Uniform(per),
        connectivity,
        cell_types: vec![cell_type; n_tets],
        point_data,
        cell_data,
        ..Default::default()
    };
    let mut report = ReadReport::default();
    let locate = |t: usize| starts.get(t).map(|&pos| crate::Location::Line(line_of(ele, pos)));
    let mesh = grid.into_mesh_located(ele_name, &locate, &mut report)?;
    Ok((mesh, report))
}

/// The points, their attributes as arrays, and the index of the first point (0 or 1).
type Nodes = (Vec<[f64; 3]>, Vec<DataArray>, u32);

fn read_nodes(bytes: &[u8], name: &str) -> Result<Nodes, ReadError> {
    let mut lines = Lines { bytes, pos: 0, name };
    let layout = "<points> <dimension> <attributes> <boundary markers>";
    let (hpos, header) = lines.next_record().ok_or_else(|| {
        lines.error(bytes.len(), format!("expected the header `{layout}`, found the end of the file"))
    })?;
    let h = header_values(&lines, hpos, header, 4, layout)?;
    let n_points = h[0];
    let dimension = h.get(1).copied().unwrap_or(3);
    let n_attributes = h.get(2).copied().unwrap_or(0);
    let markers = h.get(3).copied().unwrap_or(0);
    if dimension != 3 {
        return Err(lines.error(
            hpos,
            format!("expected dimension 3, found {dimension} (2D .node files are Triangle's, not TetGen's)"),
        ));
    }
    if markers > 1 {
        return Err(lines.error(hpos, format!("expected 0 or 1 boundary markers, found {markers}")));
    }
    if n_points == 0 {
        return Err(lines.error(hpos, "the .node file lists no points"));
    }
    lines.check_room(hpos, n_points, n_attributes.saturating_add(4 + markers), "points")?;
    let (n_points, n_attributes) = (n_points as usize, n_attributes as usize);
    let mut points = Vec::with_capacity(n_points);
    let mut attributes = vec![Vec::with_capacity(n_points); n_attributes];
    let mut base = 0i64;
    for i in 0..n_points {
        let (pos, record) = lines.expect_record(&format!("point {i}"))?;
        let mut values = Values { lines: &lines, pos, tokens: tokens(record), what: format!("point {i}") };
        let (at, index) = values.integer_at("its index")?;
        if i == 0 {
            if index != 0 && index != 1 {
                return Err(lines.error(at, format!("expected the first point to be numbered 0 or 1, found {index}")));
            }
            base = index;
        } else if index != base + i as i64 {
            return Err(lines.error(
                at,
                format!(
                    "point {i} is numbered {index}, expected {}: points are numbered consecutively",
                    base + i as i64
                ),
            ));
        }
        let mut p = [0.0; 3];
        for (axis, c) in p.iter_mut().enumerate() {
            let (at, x) = values.number_at(&format!("coordinate {axis}"))?;
            if !x.is_finite() {
                return Err(lines.error(at, format!("point {i} has a non-finite coordinate {x}")));
            }
            *c = x;
        }
        points.push(p);
        for (k, column) in attributes.iter_mut().enumerate() {
            column.push(values.number(&format!("attribute {}", k + 1))?);
        }
        if markers == 1 {
            values.integer("its boundary marker")?;
        }
        values.end()?;
    }
    lines.expect_end(&format!("{n_points} points"))?;
    let point_data = attributes
        .into_iter()
        .enumerate()
        .map(|(k, values)| DataArray { name: format!("attribute_{}", k + 1), components: 1, values })
        .collect();
    Ok((points, point_data, base as u32))
}

/// The counts of a header line (at least one, at most `max`).
fn header_values(lines: &Lines, pos: usize, record: &[u8], max: usize, layout: &str) -> Result<Vec<u64>, ReadError> {
    let mut out = Vec::new();
    for (at, token) in tokens(record) {
        if out.len() == max {
            return Err(lines.error(pos + at, format!("expected the header `{layout}`, found more: {}", show(token))));
        }
        out.push(parse_count(token).ok_or_else(|| {
            lines.error(pos + at, format!("expected a count in the header `{layout}`, found {}", show(token)))
        })?);
    }
    Ok(out)
}

/// The whitespace-separated tokens of a record with their offsets in it.
fn tokens(record: &[u8]) -> impl Iterator<Item = (usize, &[u8])> {
    let mut i = 0;
    std::iter::from_fn(move || {
        while i < record.len() && record[i].is_ascii_whitespace() {
            i += 1;
        }
        let start = i;
        while i < record.len() && !record[i].is_ascii_whitespace() {
            i += 1;
        }
        (i > start).then(|| (start, &record[start..i]))
    })
}

/// Lines of a file without their comments, blank ones skipped.
struct Lines<'a> {
    bytes: &'a [u8],
    pos: usize,
    name: &'a str,
}

impl<'a> Lines<'a> {
    fn error(&self, pos: usize, message: impl Into<String>) -> ReadError {
        ReadError::at_line(self.name, line_of(self.bytes, pos), message)
    }

    /// The next line with something other than a comment, without the comment, and where it starts.
    fn next_record(&mut self) -> Option<(usize, &'a [u8])> {
        while self.pos < self.bytes.len() {
            let start = self.pos;
            let end = self.bytes[start..].iter().position(|&b| b == b'\n').map_or(self.bytes.len(), |i| start + i);
            self.pos = (end + 1).min(self.bytes.len());
            let line = &self.bytes[start..end];
            let line = &line[..line.iter().position(|&b| b == b'#').unwrap_or(line.len())];
            if line.iter().any(|b| !b.is_ascii_whitespace()) {
                return Some((start, line));
            }
        }
        None
    }

    fn expect_record(&mut self, what: &str) -> Result<(usize, &'a [u8]), ReadError> {
        self.next_record().ok_or_else(|| {
            self.error(self.bytes.len(), format!("expected the line of {what}, found the end of the file"))
        })
    }

    fn expect_end(&mut self, after: &str) -> Result<(), ReadError> {
        match self.next_record() {
            None => Ok(()),
            Some((pos, line)) => {
                let first = tokens(line).next().map_or(&b""[..], |(_, t)| t);
                Err(self.error(pos, format!("expected the end of the file after {after}, found {}", show(first))))
            }
        }
    }

    /// Refuses a count of records the rest of the file cannot hold (each value takes at least a character
    /// and a separator) before anything is allocated for it.
    fn check_room(&self, pos: usize, count: u64, per_record: u64, what: &str) -> Result<(), ReadError> {
        let remaining = (self.bytes.len() - self.pos) as u64;
        if count.saturating_mul(per_record).saturating_mul(2) > remaining + 1 {
            return Err(self.error(
                pos,
                format!(
                    "{count} {what} of {per_record} values each need at least {} bytes, but only {remaining} follow",
                    count.saturating_mul(per_record).saturating_mul(2).saturating_sub(1)
                ),
            ));
        }
        Ok(())
    }
}

/// The values of one record, read in order.
struct Values<'l, 'a, I> {
    lines: &'l Lines<'a>,
    pos: usize,
    tokens: I,
    what: String,
}

impl<'a, I: Iterator<Item = (usize, &'a [u8])>> Values<'_, 'a, I> {
    fn next(&mut self, of: &str, ty: ScalarType) -> Result<(usize, f64), ReadError> {
        let kind = if ty.is_float() { "a number" } else { "an integer" };
        match self.tokens.next() {
            Some((at, token)) => parse_ascii(token, ty).map(|v| (self.pos + at, v)).ok_or_else(|| {
                self.lines
                    .error(self.pos + at, format!("expected {kind} for {of} of {}, found {}", self.what, show(token)))
            }),
            None => Err(self
                .lines
                .error(self.pos, format!("expected {kind} for {of} of {}, found the end of the line", self.what))),
        }
    }
    fn integer_at(&mut self, of: &str) -> Result<(usize, i64), ReadError> {
        self.next(of, ScalarType::I64).map(|(at, v)| (at, v as i64))
    }
    fn integer(&mut self, of: &str) -> Result<i64, ReadError> {
        Ok(self.integer_at(of)?.1)
    }
    fn number_at(&mut self, of: &str) -> Result<(usize, f64), ReadError> {
        self.next(of, ScalarType::F64)
    }
    fn number(&mut self, of: &str) -> Result<f64, ReadError> {
        Ok(self.number_at(of)?.1)
    }
    fn end(&mut self) -> Result<(), ReadError> {
        match self.tokens.next() {
            None => Ok(()),
            Some((at, token)) => Err(self
                .lines
                .error(self.pos + at, format!("expected the end of the line of {}, found {}", self.what, show(token)))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Location;

    const NODE: &str = "# two tets\n5 3 1 1\n1 0 0 0 10 0\n2 1 0 0 20 1\n3 0 1 0 nan 0 # NaN attribute\n\
                        4 0 0 1 40 0\n5 1 1 1 50 1\n";
    const ELE: &str = "2 4 1\n1 1 2 3 4 7\n2 2 3 4 5 -1\n";

    #[test]
    fn reads_points_tets_attributes_and_regions() {
        let (mesh, report) = read_bytes_with_report(NODE.as_bytes(), "t.node", ELE.as_bytes(), "t.ele").unwrap();
        assert_eq!(mesh.tets(), &[[0, 1, 2, 3], [1, 2, 3, 4]]);
        assert_eq!(mesh.points()[4], [1.0, 1.0, 1.0]);
        let a = &mesh.field("attribute_1").unwrap().values;
        assert!(a[2].is_nan() && a[4] == 50.0);
        assert_eq!(mesh.field("region").unwrap().values, vec![7.0, -1.0]);
        assert_eq!(report.cell_counts, vec![("tetrahedron".to_string(), 2)]);
        // Zero-based numbering, no attributes, no markers.
        let node = "4 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1\n";
        let mesh = read_bytes(node.as_bytes(), "z.node", b"1 4 0\n0 0 1 2 3\n", "z.ele").unwrap();
        assert_eq!(mesh.tets(), &[[0, 1, 2, 3]]);
        assert!(mesh.fields().is_empty());
    }

    #[test]
    fn errors_name_the_file_and_line() {
        let e = read_bytes(NODE.as_bytes(), "t.node", ELE.replace("2 3 4 5 -1", "2 3 4 6 -1").as_bytes(), "t.ele")
            .unwrap_err();
        assert_eq!((e.file.as_str(), e.location), ("t.ele", Some(Location::Line(3))));
        assert!(e.message.contains("point index 6 is out of range: there are 5 points, numbered from 1"), "{e}");
        let e = read_bytes(NODE.replace("4 0 0 1 40 0", "7 0 0 1 40 0").as_bytes(), "t.node", ELE.as_bytes(), "t.ele")
            .unwrap_err();
        assert_eq!((e.file.as_str(), e.location), ("t.node", Some(Location::Line(6))));
        assert!(e.message.contains("point 3 is numbered 7, expected 4"), "{e}");
        let e = read_bytes(NODE.as_bytes(), "t.node", b"2 4 1\n1 1 2 3 4 7\n", "t.ele").unwrap_err();
        assert!(e.message.contains("2 tetrahedra of 6 values each need at least 23 bytes"), "{e}");
        let e =
            read_bytes(NODE.as_bytes(), "t.node", ELE.replace("2 3 4 5", "2 3 3 5").as_bytes(), "t.ele").unwrap_err();
        assert!(e.message.contains("cell 1 (tetrahedron) uses the same point twice"), "{e}");
        assert_eq!(e.location, Some(Location::Line(3)));
    }

    #[test]
    fn counts_near_the_integer_limits_are_refused() {
        // Found by fuzzing: `4 + attributes` overflowed.
        let node = b"5 3 18446744073709551613 0\n1 0 0 0\n";
        let e = read_bytes(node, "t.node", ELE.as_bytes(), "t.ele").unwrap_err();
        assert!(e.message.contains("need at least"), "{e}");
        let e = read_bytes(NODE.as_bytes(), "t.node", b"1 4 18446744073709551615\n1 1 2 3 4\n", "t.ele").unwrap_err();
        assert!(e.message.contains("need at least"), "{e}");
        let ele = "1 4 0\n1 1 2 3 -9223372036854775808\n";
        let e = read_bytes(NODE.as_bytes(), "t.node", ele.as_bytes(), "t.ele").unwrap_err();
        assert!(e.message.contains("is out of range"), "{e}");
    }

    #[test]
    fn ten_node_tets_are_read_through_their_corners() {
        let mut node = String::from("10 3 0 0\n");
        let p = [
            [0, 0, 0],
            [2, 0, 0],
            [0, 2, 0],
            [0, 0, 2],
            [1, 0, 0],
            [1, 1, 0],
            [0, 1, 0],
            [0, 0, 1],
            [1, 0, 1],
            [0, 1, 1],
        ];
        for (i, q) in p.iter().enumerate() {
            node += &format!("{i} {} {} {}\n", q[0], q[1], q[2]);
        }
        let (mesh, report) =
            read_bytes_with_report(node.as_bytes(), "q.node", b"1 10 0\n0 0 1 2 3 4 5 6 7 8 9\n", "q.ele").unwrap();
        assert_eq!(mesh.tets(), &[[0, 1, 2, 3]]);
        assert_eq!(report.warnings, vec!["1 quadratic tetrahedron rendered through its corner nodes".to_string()]);
    }
}
