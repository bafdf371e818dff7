//! The "OFF" tetrahedral format of Silva et al.'s volume-rendering tools (`.off`, e.g. `SPX.OFF`).
//!
//! Whitespace-separated ASCII: the number of vertices, the number of tetrahedra, then `x y z scalar` for
//! each vertex and four 0-based vertex indices for each tetrahedron. There is no `OFF` keyword and no
//! per-cell count. The scalar becomes the point field `scalar`. Anything but whitespace after the last
//! tetrahedron is an error (it means the counts are wrong).

use crate::error::ReadError;
use crate::numeric::{parse_ascii, parse_count, vertex_index, ScalarType};
use crate::text::{show, Cursor};
use crate::ReadReport;
use tetray::{Field, Mesh};

/// Reads an OFF tetra file's bytes; `name` names it in errors.
pub fn read_bytes(bytes: &[u8], name: &str) -> Result<Mesh, ReadError> {
    Ok(read_bytes_with_report(bytes, name)?.0)
}

/// As [`read_bytes`], with the cell count (OFF files give no warnings).
pub fn read_bytes_with_report(bytes: &[u8], name: &str) -> Result<(Mesh, ReadReport), ReadError> {
    let mut c = Cursor::new(bytes, name);
    let count = |c: &mut Cursor, what: &str| -> Result<(usize, u64), ReadError> {
        match c.token() {
            Some((pos, t)) => parse_count(t)
                .map(|n| (pos, n))
                .ok_or_else(|| c.error(pos, format!("expected {what}, found {}", show(t)))),
            None => Err(c.error(bytes.len(), format!("expected {what}, found the end of the file"))),
        }
    };
    let (pos, n_vertices) = count(&mut c, "the number of vertices")?;
    let (_, n_tets) = count(&mut c, "the number of tetrahedra")?;
    // Every value takes at least one character and one separator: refuse counts the file cannot hold
    // before allocating for them.
    let values = n_vertices.saturating_add(n_tets).saturating_mul(4);
    let remaining = c.remaining() as u64;
    if values.saturating_mul(2) > remaining + 1 {
        return Err(c.error(
            pos,
            format!("{n_vertices} vertices and {n_tets} tetrahedra need at least {values} numbers, but only {remaining} bytes follow"),
        ));
    }
    let number = |c: &mut Cursor, what: &dyn Fn() -> String, ty: ScalarType| -> Result<(usize, f64), ReadError> {
        let kind = if ty.is_float() { "a number" } else { "an integer" };
        match c.token() {
            Some((pos, t)) => parse_ascii(t, ty)
                .map(|v| (pos, v))
                .ok_or_else(|| c.error(pos, format!("expected {kind} for {}, found {}", what(), show(t)))),
            None => Err(c.error(bytes.len(), format!("expected {kind} for {}, found the end of the file", what()))),
        }
    };
    let n_vertices = n_vertices as usize;
    let mut points = Vec::with_capacity(n_vertices);
    let mut scalar = Vec::with_capacity(n_vertices);
    for v in 0..n_vertices {
        let mut p = [0.0; 3];
        for (axis, coordinate) in p.iter_mut().enumerate() {
            let (pos, x) = number(&mut c, &|| format!("coordinate {axis} of vertex {v}"), ScalarType::F64)?;
            if !x.is_finite() {
                return Err(c.error(pos, format!("vertex {v} has a non-finite coordinate {x}")));
            }
            *coordinate = x;
        }
        points.push(p);
        scalar.push(number(&mut c, &|| format!("the scalar of vertex {v}"), ScalarType::F64)?.1);
    }
    let mut tets = Vec::with_capacity(n_tets as usize);
    for t in 0..n_tets as usize {
        let mut tet = [0u32; 4];
        let mut first = 0;
        for (k, vertex) in tet.iter_mut().enumerate() {
            let (pos, index) = number(&mut c, &|| format!("vertex {k} of tetrahedron {t}"), ScalarType::I64)?;
            if k == 0 {
                first = pos;
            }
            *vertex = vertex_index(index, n_vertices).map_err(|e| c.error(pos, format!("tetrahedron {t}: {e}")))?;
        }
        if (0..4).any(|a| (a + 1..4).any(|b| tet[a] == tet[b])) {
            return Err(c.error(first, format!("tetrahedron {t} uses the same vertex twice: {tet:?}")));
        }
        tets.push(tet);
    }
    if let Some((pos, t)) = c.token() {
        return Err(c.error(pos, format!("expected the end of the file after {n_tets} tetrahedra, found {}", show(t))));
    }
    let wrap = |e: tetray::MeshError| c.error(0, e.to_string());
    let report = ReadReport { cell_counts: vec![("tetrahedron".to_string(), tets.len())], ..Default::default() };
    let mesh = Mesh::new(points, tets).map_err(wrap)?.with_field(Field::point("scalar", scalar)).map_err(wrap)?;
    Ok((mesh, report))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Location;

    const TWO_TETS: &str = "5\n2\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n1 1 1 5\n0 1 2 3\n1 2 3 4\n";

    #[test]
    fn reads_points_tets_and_scalar() {
        let mesh = read_bytes(TWO_TETS.as_bytes(), "t.off").unwrap();
        assert_eq!(mesh.tets(), &[[0, 1, 2, 3], [1, 2, 3, 4]]);
        assert_eq!(mesh.field("scalar").unwrap().values, vec![1.0, 2.0, 3.0, 4.0, 5.0]);
    }

    #[test]
    fn errors_name_the_line() {
        let e = read_bytes(TWO_TETS.replace("1 2 3 4", "1 2 3 5").as_bytes(), "t.off").unwrap_err();
        assert_eq!(e.location, Some(Location::Line(9)));
        assert!(e.to_string().starts_with("t.off: line 9: tetrahedron 1: point index 5 is out of range"), "{e}");
        let e = read_bytes(TWO_TETS.replace("2\n0 0 0 1", "3\n0 0 0 1").as_bytes(), "t.off").unwrap_err();
        assert!(e.message.contains("need at least 32 numbers, but only 57 bytes follow"), "{e}");
        let e = read_bytes(
            TWO_TETS.replace("1 2 3 4\n", "1 2 3 4\n\n\n\n\n\n\n\n\n").replace("2\n0 0 0 1", "3\n0 0 0 1").as_bytes(),
            "t.off",
        )
        .unwrap_err();
        assert!(e.message.contains("vertex 0 of tetrahedron 2, found the end of the file"), "{e}");
        let e = read_bytes(TWO_TETS.replace("2\n0 0 0 1", "1\n0 0 0 1").as_bytes(), "t.off").unwrap_err();
        assert!(e.message.contains("expected the end of the file"), "{e}");
    }
}
