//! Pieces and blocks made one mesh: the pieces of a `.pvtu`, the leaf blocks of a `.vtm`, the parts of a
//! `.pvd` step, the zones of a multi-grid PLOT3D file.
//!
//! Points and tetrahedra are concatenated, piece after piece. A point of a later piece is **welded** to
//! a point of an earlier one when their coordinates are bit-identical and every point field has the same
//! value at both (bit-identical, or NaN at both), so the pieces of a partitioned mesh become one
//! conforming mesh and the walk crosses piece interfaces as interior faces. Nothing else is welded:
//! zones that overlap in space (overset grids) stay separate meshes inside one, and the engine
//! composites the overlap in depth. Points within one piece are never welded to each other (the piece's
//! reader decided those), and points no tetrahedron uses (those of dropped ghost cells) are left out.
//!
//! Fields are matched by name and association. A field some pieces lack is kept, with NaN on those
//! pieces (rendered transparent) and a warning naming them; a name that is point data in one piece and
//! cell data in another is an error naming both files. A single piece is returned as it was read.

use crate::error::ReadError;
use std::collections::HashMap;
use tetray::{Association, Field, Mesh};

/// One piece to merge: its mesh and the name of its file (for warnings and errors).
pub struct Piece {
    pub mesh: Mesh,
    pub name: String,
}

/// Merges pieces into one mesh as the module documentation says; `collection` names the file they came
/// from (the `.pvtu`, `.vtm`, ...) in errors. Returns the mesh and the warnings.
pub fn merge(mut pieces: Vec<Piece>, collection: &str) -> Result<(Mesh, Vec<String>), ReadError> {
    let mut warnings = Vec::new();
    if pieces.is_empty() {
        return Err(ReadError::new(collection, None, "there are no pieces to read"));
    }
    if pieces.len() == 1 {
        return Ok((pieces.pop().map(|p| p.mesh).expect("one piece"), warnings));
    }
    // The fields: (name, association) in order of first appearance, and which pieces have each.
    let mut fields: Vec<(String, Association)> = Vec::new();
    for (p, piece) in pieces.iter().enumerate() {
        for f in piece.mesh.fields() {
            if let Some(&(_, other)) = fields.iter().find(|(n, _)| *n == f.name) {
                if other != f.association {
                    let first = pieces[..p]
                        .iter()
                        .find(|q| q.mesh.fields().iter().any(|g| g.name == f.name))
                        .map_or("an earlier piece", |q| q.name.as_str());
                    return Err(ReadError::new(
                        &piece.name,
                        None,
                        format!(
                            "field '{}' is {} data here but {} data in {first}: the pieces of {collection} do not \
                             match",
                            f.name,
                            association_name(f.association),
                            association_name(other)
                        ),
                    ));
                }
            } else {
                fields.push((f.name.clone(), f.association));
            }
        }
    }
    for (name, association) in &fields {
        let lacking: Vec<&str> = pieces
            .iter()
            .filter(|p| !p.mesh.fields().iter().any(|f| f.name == *name))
            .map(|p| p.name.as_str())
            .collect();
        if !lacking.is_empty() {
            warnings.push(format!(
                "field '{name}' ({} data) is missing from {} of {} pieces ({}): NaN there (rendered transparent)",
                association_name(*association),
                lacking.len(),
                pieces.len(),
                lacking.join(", ")
            ));
        }
    }
    let point_fields: Vec<&str> =
        fields.iter().filter(|(_, a)| *a == Association::Point).map(|(n, _)| n.as_str()).collect();
    let cell_fields: Vec<&str> =
        fields.iter().filter(|(_, a)| *a == Association::Cell).map(|(n, _)| n.as_str()).collect();

    let total_points: usize = pieces.iter().map(|p| p.mesh.points().len()).sum();
    let total_tets: usize = pieces.iter().map(|p| p.mesh.tets().len()).sum();
    let mut points: Vec<[f64; 3]> = Vec::with_capacity(total_points);
    let mut point_values: Vec<Vec<f64>> = vec![Vec::with_capacity(total_points); point_fields.len()];
    let mut cell_values: Vec<Vec<f64>> = vec![Vec::with_capacity(total_tets); cell_fields.len()];
    let mut tets = Vec::with_capacity(total_tets);
    // Welding: the first merged point at each coordinate, and a chain through the others there.
    let mut first_at: HashMap<[u64; 3], u32> = HashMap::with_capacity(total_points);
    let mut next_at: Vec<u32> = Vec::with_capacity(total_points);
    let mut owner: Vec<u32> = Vec::with_capacity(total_points);
    const NONE: u32 = u32::MAX;
    for (p, piece) in pieces.iter().enumerate() {
        crate::cancel::check(collection)?;
        let mesh = &piece.mesh;
        let columns: Vec<Option<&[f64]>> = point_fields
            .iter()
            .map(|name| mesh.fields().iter().find(|f| f.name == *name).map(|f| f.values.as_slice()))
            .collect();
        let value = |column: &Option<&[f64]>, i: usize| column.map_or(f64::NAN, |c| c[i]);
        let mut used = vec![false; mesh.points().len()];
        mesh.tets().iter().flatten().for_each(|&v| used[v as usize] = true);
        let mut index = vec![NONE; mesh.points().len()];
        for (i, point) in mesh.points().iter().enumerate() {
            if !used[i] {
                continue;
            }
            let key = point.map(f64::to_bits);
            let mut candidate = first_at.get(&key).copied().unwrap_or(NONE);
            while candidate != NONE {
                let c = candidate as usize;
                let agree = owner[c] != p as u32
                    && columns
                        .iter()
                        .zip(&point_values)
                        .all(|(column, merged)| same_value(value(column, i), merged[c]));
                if agree {
                    break;
                }
                candidate = next_at[c];
            }
            if candidate == NONE {
                candidate = points.len() as u32;
                points.push(*point);
                owner.push(p as u32);
                next_at.push(first_at.insert(key, candidate).unwrap_or(NONE));
                for (column, merged) in columns.iter().zip(&mut point_values) {
                    merged.push(value(column, i));
                }
            }
            index[i] = candidate;
        }
        tets.extend(mesh.tets().iter().map(|t| t.map(|v| index[v as usize])));
        for (name, merged) in cell_fields.iter().zip(&mut cell_values) {
            match mesh.fields().iter().find(|f| f.name == *name) {
                Some(f) => merged.extend_from_slice(&f.values),
                None => merged.resize(merged.len() + mesh.tets().len(), f64::NAN),
            }
        }
    }
    drop(pieces);
    let fail = |e: tetray::MeshError| ReadError::new(collection, None, format!("merging the pieces: {e}"));
    let mut mesh = Mesh::new(points, tets).map_err(fail)?;
    // Add the fields in their order of first appearance.
    let (mut point_values, mut cell_values) = (point_values.into_iter(), cell_values.into_iter());
    for (name, association) in fields {
        let values = match association {
            Association::Point => point_values.next(),
            Association::Cell => cell_values.next(),
        };
        let values = values.expect("one column per field of each association");
        mesh.add_field(Field { name, association, values }).map_err(fail)?;
    }
    Ok((mesh, warnings))
}

fn same_value(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

fn association_name(association: Association) -> &'static str {
    match association {
        Association::Point => "point",
        Association::Cell => "cell",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tet(shift: f64, t: [f64; 4]) -> Mesh {
        let points = vec![[shift, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        Mesh::new(points, vec![[0, 1, 2, 3]]).unwrap().with_field(Field::point("t", t.to_vec())).unwrap()
    }

    #[test]
    fn shared_points_weld_only_where_the_fields_agree() {
        let a = Piece { mesh: tet(0.0, [1.0, 2.0, 3.0, 4.0]), name: "a".into() };
        // Same three points 1, 2, 3; point 2 has another value, so it stays apart.
        let b = Piece { mesh: tet(2.0, [9.0, 2.0, 7.0, 4.0]), name: "b".into() };
        let (mesh, warnings) = merge(vec![a, b], "c").unwrap();
        assert!(warnings.is_empty());
        assert_eq!(mesh.points().len(), 6);
        assert_eq!(mesh.tets(), &[[0, 1, 2, 3], [4, 1, 5, 3]]);
        assert_eq!(mesh.field("t").unwrap().values, [1.0, 2.0, 3.0, 4.0, 9.0, 7.0]);
    }

    #[test]
    fn missing_fields_become_nan_and_mismatched_ones_are_refused() {
        let a = Piece { mesh: tet(0.0, [1.0; 4]), name: "a".into() };
        let mut lone = Mesh::new(tet(0.0, [0.0; 4]).points().to_vec(), vec![[0, 1, 2, 3]]).unwrap();
        lone.add_field(Field::cell("p", vec![5.0])).unwrap();
        let b = Piece { mesh: lone, name: "b".into() };
        let (mesh, warnings) = merge(vec![a, b], "c").unwrap();
        assert_eq!(mesh.points().len(), 8, "NaN on one side only: nothing welds");
        assert!(warnings[0].contains("field 't' (point data) is missing from 1 of 2 pieces (b)"), "{warnings:?}");
        assert!(mesh.field("p").unwrap().values[0].is_nan());
        let a = Piece { mesh: tet(0.0, [1.0; 4]), name: "a".into() };
        let mut cell_t = Mesh::new(tet(0.0, [0.0; 4]).points().to_vec(), vec![[0, 1, 2, 3]]).unwrap();
        cell_t.add_field(Field::cell("t", vec![5.0])).unwrap();
        let e = merge(vec![a, Piece { mesh: cell_t, name: "b".into() }], "c").unwrap_err();
        assert_eq!(e.file, "b");
        assert!(e.message.contains("field 't' is cell data here but point data in a"), "{e}");
    }
}
