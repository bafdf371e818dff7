//! `Scene::replace_fields`: a later time step's fields mapped onto a prepared scene equal the fields of the
//! same step prepared from scratch, with and without the spatial reordering, and with cells dropped.

use tetray::{Field, Mesh, Scene};

/// A grid numbered against space (so that the reordering moves things), with a flat tetrahedron pasted
/// onto an inner face when `flat` (so that Prep I drops a cell).
fn mesh(flat: bool) -> Mesh {
    // A lattice (grid planes are exact), 5 x 4 x 3 cubes of six tetrahedra.
    let dims = [5usize, 4, 3];
    let mut lattice = Vec::new();
    for k in 0..=dims[2] {
        for j in 0..=dims[1] {
            for i in 0..=dims[0] {
                lattice.push([i as f64, j as f64 * 1.5, k as f64 * 0.5]);
            }
        }
    }
    let base = Mesh::new(lattice, tetray::structured::structured_tets(dims, |_, _, _| true)).unwrap();
    let n = base.points().len();
    let perm: Vec<usize> = (0..n).map(|i| (i * 37) % n).collect();
    let mut inverse = vec![0u32; n];
    for (new, &old) in perm.iter().enumerate() {
        inverse[old] = new as u32;
    }
    let mut points: Vec<[f64; 3]> = perm.iter().map(|&old| base.points()[old]).collect();
    let mut tets: Vec<[u32; 4]> = base.tets().iter().rev().map(|t| t.map(|v| inverse[v as usize])).collect();
    if flat {
        // A point inside the first face in a grid plane that two cells share: a zero-volume cell pasted onto an inner face
        // (the test checks that Prep I dropped it).
        let mut faces = std::collections::HashMap::new();
        let inner = tets
            .iter()
            .flat_map(|t| [[t[0], t[1], t[2]], [t[0], t[1], t[3]], [t[0], t[2], t[3]], [t[1], t[2], t[3]]])
            .find(|f| {
                let mut key = *f;
                key.sort_unstable();
                let [a, b, c] = f.map(|v| points[v as usize]);
                let axis_aligned = (0..3).any(|k| a[k] == b[k] && b[k] == c[k]);
                *faces.entry(key).and_modify(|n| *n += 1).or_insert(1) == 2 && axis_aligned
            })
            .expect("a grid has inner faces in its grid planes");
        let [a, b, c] = inner.map(|v| points[v as usize]);
        // Exactly in the face's plane: the coordinate the three points share is copied, not averaged.
        points.push([0, 1, 2].map(|k| if a[k] == b[k] && b[k] == c[k] { a[k] } else { (a[k] + b[k] + c[k]) / 3.0 }));
        tets.insert(tets.len() / 2, [inner[0], inner[1], inner[2], points.len() as u32 - 1]);
    }
    Mesh::new(points, tets).unwrap()
}

fn with_step(mut mesh: Mesh, step: f64) -> Mesh {
    let p: Vec<f64> = mesh.points().iter().map(|p| p[0] + step * p[1] - p[2] * p[2]).collect();
    let c: Vec<f64> = (0..mesh.tets().len()).map(|c| (c as f64 * step).sin()).collect();
    mesh.add_field(Field::point("p", p)).unwrap();
    mesh.add_field(Field::cell("c", c)).unwrap();
    mesh
}

#[test]
fn replaced_fields_equal_a_fresh_prep_one() {
    for flat in [false, true] {
        for reorder in [false, true] {
            let (mut scene, reordering) = Scene::prepare(with_step(mesh(flat), 1.0), reorder, None).unwrap();
            assert_eq!(!scene.dropped_cells.is_empty(), flat, "flat {flat}: {:?}", scene.dropped_cells);
            let later = with_step(mesh(flat), 2.5);
            let (fresh, _) = Scene::prepare(later.clone(), reorder, None).unwrap();
            let revision = scene.mesh.revision();
            scene.replace_fields(later.fields().to_vec(), reordering.as_ref()).unwrap();
            assert_ne!(scene.mesh.revision(), revision, "cached gradients must see the change");
            for name in ["p", "c"] {
                assert_eq!(
                    scene.mesh.field(name).unwrap(),
                    fresh.mesh.field(name).unwrap(),
                    "field {name}, flat {flat}, reorder {reorder}"
                );
            }
            assert_eq!(scene.mesh.points(), fresh.mesh.points());
        }
    }
}

#[test]
fn a_field_of_the_wrong_length_is_refused_and_changes_nothing() {
    let (mut scene, reordering) = Scene::prepare(with_step(mesh(false), 1.0), true, None).unwrap();
    let before = scene.mesh.fields().to_vec();
    let short = Field::point("p", vec![0.0; 3]);
    let e = scene.replace_fields(vec![short], reordering.as_ref()).unwrap_err().to_string();
    assert!(e.contains('p') && e.contains('3'), "{e}");
    assert_eq!(scene.mesh.fields(), &before[..]);
}
