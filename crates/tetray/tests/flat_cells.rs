//! Flat (zero-volume) tetrahedra pasted onto faces, as some mesh generators and repair tools leave them.
//! Pasted onto an interior face they make it shared by three or four cells: Prep I drops them (only those)
//! and renders the rest. Pasted onto a boundary face they share it with one cell and stay: the walk passes
//! through them. Either way the image equals the one of the mesh without them, and the reference's. A face
//! shared by three cells of positive volume stays an error that names them.

mod reference;

use reference::{compare, meshes, Reference};
use tetray::camera::{Camera, Orbit};
use tetray::frame::ImageSize;
use tetray::topology::{Topology, BOUNDARY_BIT, FACE_VERTICES};
use tetray::{Association, Field, Mesh, RenderSettings, Scene};

const TOLERANCE: f64 = 1e-5;

/// A box with dyadic coordinates (no jitter), so that the points pasted below are exactly coplanar.
fn base() -> Mesh {
    meshes::box_mesh([5, 5, 4], [0.0, 0.0, 0.0], [0.25, 0.25, 0.125], 0.0)
}

/// `base` with flat tets pasted: one on every 7th interior face (two, one each side, on every 21st), with
/// a fourth point `a + b - c` in the face's plane, and one on every 5th boundary face, with its fourth
/// point the midpoint of an edge. The flat cells are put among the others (each after the cell it is
/// pasted onto), with a cell value far outside the field's range, so that a cell field which did not
/// follow the renumbering would show. Returns the mesh and the ids of the flat cells on interior faces.
fn with_flat_cells(base: &Mesh, interior: bool, boundary: bool) -> (Mesh, Vec<u32>) {
    let topology = Topology::build(base).unwrap();
    let f = &base.field("f").unwrap().values;
    let c = &base.field("c").unwrap().values;
    let mut points = base.points().to_vec();
    let mut point_values = f.clone();
    let mut pasted: Vec<Vec<([u32; 4], f64, bool)>> = vec![Vec::new(); base.tets().len()];
    let (mut interior_faces, mut boundary_faces) = (0usize, 0usize);
    for (cell, neighbors) in topology.neighbors().iter().enumerate() {
        for (face, &across) in neighbors.iter().enumerate() {
            let [a, b, cc] = FACE_VERTICES[face].map(|l| base.tets()[cell][l]);
            let [pa, pb, pc] = [a, b, cc].map(|v| base.points()[v as usize]);
            if across & BOUNDARY_BIT != 0 {
                boundary_faces += 1;
                if boundary && boundary_faces % 5 == 0 {
                    let m = [0, 1, 2].map(|k| 0.5 * (pa[k] + pb[k]));
                    points.push(m);
                    point_values.push(0.5 * (f[a as usize] + f[b as usize]));
                    pasted[cell].push(([a, b, cc, points.len() as u32 - 1], c[cell], false));
                }
            } else if (across as usize) > cell {
                interior_faces += 1;
                if interior && interior_faces % 7 == 0 {
                    let sides = if interior_faces % 21 == 0 { 2 } else { 1 };
                    for side in 0..sides {
                        let (p, q, r) = if side == 0 { (pa, pb, pc) } else { (pb, pc, pa) };
                        points.push([0, 1, 2].map(|k| p[k] + q[k] - r[k]));
                        point_values.push(f[a as usize]);
                        pasted[cell].push(([cc, a, b, points.len() as u32 - 1], 1e9, true));
                    }
                }
            }
        }
    }
    let (mut tets, mut cell_values, mut flat_interior) = (Vec::new(), Vec::new(), Vec::new());
    for (cell, tet) in base.tets().iter().enumerate() {
        tets.push(*tet);
        cell_values.push(c[cell]);
        for &(flat, value, on_interior) in &pasted[cell] {
            if on_interior {
                flat_interior.push(tets.len() as u32);
            }
            tets.push(flat);
            cell_values.push(value);
        }
    }
    let mesh = Mesh::new(points, tets)
        .unwrap()
        .with_field(Field::point("f", point_values))
        .unwrap()
        .with_field(Field::cell("c", cell_values))
        .unwrap();
    assert!(mesh.tets().len() > base.tets().len() + 20, "too few flat cells pasted");
    let flat = (0..mesh.tets().len()).filter(|&c| mesh.is_flat(c)).count();
    assert_eq!(flat, mesh.tets().len() - base.tets().len(), "every pasted cell is exactly flat");
    (mesh, flat_interior)
}

fn settings(scene: &Scene, field: &str, orbit: &Orbit) -> RenderSettings {
    let mut s =
        RenderSettings::new(Camera::orbit(&scene.mesh.bounds(), orbit).unwrap(), ImageSize { width: 48, height: 40 });
    s.field = Some(field.to_string());
    s
}

fn views() -> Vec<Orbit> {
    [(30.0, 20.0, false), (-70.0, 40.0, true), (160.0, -25.0, false)]
        .map(|(az, el, orthographic)| Orbit {
            azimuth_deg: az,
            elevation_deg: el,
            orthographic,
            zoom: 1.2,
            ..Orbit::default()
        })
        .to_vec()
}

#[test]
fn flat_cells_on_interior_faces_are_dropped_and_the_image_is_the_same() {
    let base = base();
    let (mesh, flat_interior) = with_flat_cells(&base, true, false);
    // Without them the faces are shared by two cells at most.
    assert!(Topology::build(&mesh).is_err(), "the pasted cells should over-share faces");
    let scene = Scene::new(mesh).unwrap();
    assert_eq!(scene.dropped_cells, flat_interior);
    assert_eq!(scene.mesh.tets(), base.tets(), "the other cells keep their order");
    assert_eq!(scene.mesh.field("c").unwrap().values, base.field("c").unwrap().values, "cell data follows");
    let warning = scene.dropped_cells_warning().unwrap();
    assert!(warning.starts_with(&format!("dropped {} zero-volume cells", flat_interior.len())), "{warning}");
    let plain = Scene::new(base).unwrap();
    assert!(plain.dropped_cells.is_empty() && plain.dropped_cells_warning().is_none());
    for field in ["f", "c"] {
        for orbit in views() {
            let s = settings(&plain, field, &orbit);
            let expected = plain.render(&s, Default::default()).unwrap();
            let got = scene.render(&s, Default::default()).unwrap();
            assert!(got.stats.rays.active_pixels > 500);
            // The same cells in the same order, the same camera: the same pixels, bit for bit.
            assert_eq!(got.image.pixels, expected.image.pixels, "field {field}, {orbit:?}");
        }
    }
}

#[test]
fn flat_cells_on_interior_and_boundary_faces_render_as_the_mesh_without_them() {
    let base = base();
    let (mesh, flat_interior) = with_flat_cells(&base, true, true);
    let given = mesh.clone();
    let (scene, reordering) = Scene::new_reordered(mesh).unwrap();
    // Reported in the file's numbering, and the renumbering maps the kept cells back to the given mesh
    // without the dropped ones.
    assert_eq!(scene.dropped_cells, flat_interior);
    let kept: Vec<usize> = (0..given.tets().len()).filter(|c| !flat_interior.contains(&(*c as u32))).collect();
    assert_eq!(reordering.cells.len(), kept.len());
    let cells = &scene.mesh.field("c").unwrap().values;
    for (new, &old) in reordering.cells.iter().enumerate() {
        assert_eq!(cells[new], given.field("c").unwrap().values[kept[old as usize]]);
    }
    let plain = Scene::new(base.clone()).unwrap();
    let mut worst = 0.0f64;
    for field in ["f", "c"] {
        for orbit in views() {
            let s = settings(&plain, field, &orbit);
            let rendered = scene.render(&s, Default::default()).unwrap();
            assert_eq!(rendered.stats.rays.failed_rays, 0);
            let expected = plain.render(&s, Default::default()).unwrap();
            let reference = Reference::new(&base, &s).render(&s.camera, s.size.width, s.size.height);
            let (to_plain, to_reference) = (
                compare(&rendered.image, &expected.image.pixels.iter().map(|p| p.map(f64::from)).collect::<Vec<_>>()),
                compare(&rendered.image, &reference),
            );
            worst = worst.max(to_plain.max).max(to_reference.max);
            assert!(to_plain.max <= TOLERANCE, "field {field}, {orbit:?}: against the mesh without them {to_plain:?}");
            assert!(to_reference.max <= TOLERANCE, "field {field}, {orbit:?}: against the reference {to_reference:?}");
        }
    }
    eprintln!("flat cells pasted on interior and boundary faces: max difference {worst:.3e}");
}

#[test]
fn a_face_of_three_cells_of_positive_volume_is_still_refused() {
    // One tet of positive volume pasted onto an interior face, beside flat ones elsewhere: the error names
    // the face and its three cells, in the file's numbering, with or without renumbering.
    let base = base();
    let (mut flat, _) = with_flat_cells(&base, true, true);
    let topology = Topology::build(&base).unwrap();
    let (cell, face) = (0..base.tets().len())
        .flat_map(|c| (0..4).map(move |f| (c, f)))
        .find(|&(c, f)| topology.neighbors()[c][f] & BOUNDARY_BIT == 0)
        .unwrap();
    let neighbor = topology.neighbors()[cell][face];
    let mut face_vertices = FACE_VERTICES[face].map(|l| base.tets()[cell][l]);
    let apex = base.tets()[cell][face];
    let (mut points, mut tets, mut fields) = (flat.points().to_vec(), flat.tets().to_vec(), flat.fields().to_vec());
    // A point just beside the cell's apex: the new tet overlaps the cell and has positive volume.
    let p = flat.points()[apex as usize];
    points.push([p[0] + 0.01, p[1] + 0.02, p[2] + 0.005]);
    tets.push([face_vertices[0], face_vertices[1], face_vertices[2], points.len() as u32 - 1]);
    for f in &mut fields {
        match f.association {
            Association::Point => f.values.push(0.0),
            Association::Cell => f.values.push(0.0),
        }
    }
    flat = Mesh::new(points, tets).unwrap();
    for f in fields {
        flat.add_field(f).unwrap();
    }
    let new_cell = flat.tets().len() - 1;
    assert!(!flat.is_flat(new_cell));
    face_vertices.sort_unstable();
    // The cell ids of `cell` and its neighbour in the pasted mesh: find them by their vertices.
    let id = |t: [u32; 4]| flat.tets().iter().position(|&u| u == t).unwrap();
    let mut cells = [id(base.tets()[cell]), id(base.tets()[neighbor as usize]), new_cell];
    cells.sort_unstable();
    let expected = format!(
        "face ({}, {}, {}) is shared by 3 cells ({}, {}, {}); a face can be shared by at most two",
        face_vertices[0], face_vertices[1], face_vertices[2], cells[0], cells[1], cells[2]
    );
    assert_eq!(Scene::new(flat.clone()).err().unwrap().to_string(), expected);
    assert_eq!(Scene::new_reordered(flat).err().unwrap().to_string(), expected);
}

#[test]
fn three_flat_cells_alone_leave_no_mesh() {
    // Flat cells only, over-sharing a face: dropping them leaves nothing, which is the empty mesh's error.
    let points =
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0], [2.0, 1.0, 0.0], [1.0, 2.0, 0.0]];
    let mesh = Mesh::new(points, vec![[0, 1, 2, 3], [0, 1, 2, 4], [0, 1, 2, 5]]).unwrap();
    assert_eq!(Scene::new(mesh).err().unwrap().to_string(), "the mesh has no cells");
}
