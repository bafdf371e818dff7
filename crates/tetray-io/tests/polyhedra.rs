//! VTK polyhedra (type 42) in `.vtu`, in both face layouts: hexahedra written as polyhedra render like
//! the same hexahedra (a field linear in x, y, z is interpolated exactly by both splits); a genuinely
//! polyhedral mesh is watertight and keeps its volume; broken face streams name the file and the cell.

use tetray::camera::{Camera, Orbit};
use tetray::frame::ImageSize;
use tetray::{Mesh, RenderSettings, Scene};
use tetray_io::vtu;

fn ints(values: &[usize]) -> String {
    values.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(" ")
}

/// A `.vtu` of polyhedra or other cells. `faces[c]` is cell c's faces (empty for a non-polyhedron);
/// `new_layout` picks VTK 9.4's arrays instead of `faces`/`faceoffsets`.
/// A cell: its VTK type, its points and (for a polyhedron) its faces.
type Cell = (u8, Vec<usize>, Vec<Vec<usize>>);

fn vtu_file(points: &[[f64; 3]], cells: &[Cell], s: &[f64], new_layout: bool) -> String {
    let connectivity: Vec<usize> = cells.iter().flat_map(|c| c.1.clone()).collect();
    let offsets: Vec<usize> = cells
        .iter()
        .scan(0, |o, c| {
            *o += c.1.len();
            Some(*o)
        })
        .collect();
    let types: Vec<usize> = cells.iter().map(|c| c.0 as usize).collect();
    let mut face_arrays = String::new();
    if cells.iter().any(|c| c.0 == 42) {
        if new_layout {
            let (mut conn, mut face_ends, mut to_faces, mut cell_ends) = (vec![], vec![], vec![], vec![]);
            for (_, _, faces) in cells {
                for f in faces {
                    conn.extend(f);
                    face_ends.push(conn.len());
                    to_faces.push(face_ends.len() - 1);
                }
                cell_ends.push(to_faces.len());
            }
            for (name, v) in [
                ("face_connectivity", conn),
                ("face_offsets", face_ends),
                ("polyhedron_to_faces", to_faces),
                ("polyhedron_offsets", cell_ends),
            ] {
                face_arrays +=
                    &format!("<DataArray type=\"Int64\" Name=\"{name}\" format=\"ascii\">{}</DataArray>\n", ints(&v));
            }
        } else {
            let (mut stream, mut ends) = (vec![], vec![]);
            for (_, _, faces) in cells {
                if faces.is_empty() {
                    ends.push("-1".to_string());
                    continue;
                }
                stream.push(faces.len());
                for f in faces {
                    stream.push(f.len());
                    stream.extend(f);
                }
                ends.push(stream.len().to_string());
            }
            face_arrays +=
                &format!("<DataArray type=\"Int64\" Name=\"faces\" format=\"ascii\">{}</DataArray>\n", ints(&stream));
            face_arrays += &format!(
                "<DataArray type=\"Int64\" Name=\"faceoffsets\" format=\"ascii\">{}</DataArray>\n",
                ends.join(" ")
            );
        }
    }
    let p: Vec<String> = points.iter().flatten().map(|v| format!("{v:?}")).collect();
    let s: Vec<String> = s.iter().map(|v| format!("{v:?}")).collect();
    let c: Vec<String> = (0..cells.len()).map(|i| i.to_string()).collect();
    format!(
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\">\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"{}\" \
         NumberOfCells=\"{}\">\n<Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">{}</DataArray></Points>\n\
         <Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">{}</DataArray>\n\
         <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">{}</DataArray>\n\
         <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">{}</DataArray>\n{face_arrays}</Cells>\n\
         <PointData><DataArray type=\"Float64\" Name=\"s\" format=\"ascii\">{}</DataArray></PointData>\n\
         <CellData><DataArray type=\"Float64\" Name=\"c\" format=\"ascii\">{}</DataArray></CellData>\n\
         </Piece>\n</UnstructuredGrid>\n</VTKFile>\n",
        points.len(),
        cells.len(),
        p.join(" "),
        ints(&connectivity),
        ints(&offsets),
        ints(&types),
        s.join(" "),
        c.join(" ")
    )
}

/// The faces of a VTK hexahedron (outward), as local corner indices.
const HEX_FACES: [[usize; 4]; 6] = [[0, 4, 7, 3], [1, 2, 6, 5], [0, 1, 5, 4], [3, 7, 6, 2], [0, 3, 2, 1], [4, 5, 6, 7]];

/// A 3 x 2 x 2 block of hexahedra with a field linear in x, y and z; `as_polyhedra` writes them as type 42.
fn block(as_polyhedra: bool, new_layout: bool) -> String {
    let n = [3usize, 2, 2];
    let id = |i: usize, j: usize, k: usize| i + (n[0] + 1) * (j + (n[1] + 1) * k);
    let mut points = Vec::new();
    for k in 0..=n[2] {
        for j in 0..=n[1] {
            for i in 0..=n[0] {
                points.push([i as f64 + 0.1 * j as f64, j as f64, k as f64 * 0.8]);
            }
        }
    }
    let mut cells = Vec::new();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let hex = [
                    id(i, j, k),
                    id(i + 1, j, k),
                    id(i + 1, j + 1, k),
                    id(i, j + 1, k),
                    id(i, j, k + 1),
                    id(i + 1, j, k + 1),
                    id(i + 1, j + 1, k + 1),
                    id(i, j + 1, k + 1),
                ];
                if as_polyhedra {
                    cells.push((42, hex.to_vec(), HEX_FACES.iter().map(|f| f.map(|c| hex[c]).to_vec()).collect()));
                } else {
                    cells.push((12, hex.to_vec(), vec![]));
                }
            }
        }
    }
    let s: Vec<f64> = points.iter().map(|p| 0.3 * p[0] + 0.5 * p[1] + 0.25 * p[2] + 0.1).collect();
    vtu_file(&points, &cells, &s, new_layout)
}

fn render(mesh: &Mesh, field: &str) -> Vec<[f32; 4]> {
    let scene = Scene::new(mesh.clone()).unwrap();
    let camera =
        Camera::orbit(&scene.mesh.bounds(), &Orbit { azimuth_deg: 35.0, elevation_deg: 25.0, ..Orbit::default() })
            .unwrap();
    let mut settings = RenderSettings::new(camera, ImageSize { width: 40, height: 32 });
    settings.field = Some(field.to_string());
    settings.options.early_termination = None;
    let rendered = scene.render(&settings, Default::default()).unwrap();
    assert_eq!(rendered.stats.rays.failed_rays, 0);
    rendered.image.pixels.clone()
}

fn volume(mesh: &Mesh) -> f64 {
    (0..mesh.tets().len()).map(|t| mesh.signed_volume6(t) / 6.0).sum()
}

#[test]
fn hexahedra_as_polyhedra_render_like_hexahedra() {
    let hexes = vtu::read_bytes(block(false, false).as_bytes(), "hexes.vtu").unwrap();
    let old = vtu::read_bytes(block(true, false).as_bytes(), "old.vtu").unwrap();
    let new = vtu::read_bytes(block(true, true).as_bytes(), "new.vtu").unwrap();
    // Both face layouts give the same mesh.
    assert_eq!((old.points(), old.tets()), (new.points(), new.tets()));
    // 6 faces of 4 triangles each per cell, all positively oriented; the same volume as the hexahedra.
    assert_eq!(old.tets().len(), 12 * 24);
    assert!((0..old.tets().len()).all(|t| old.signed_volume6(t) > 0.0));
    assert!((volume(&old) - volume(&hexes)).abs() < 1e-12, "{} vs {}", volume(&old), volume(&hexes));
    // The added points carry the linear field exactly (the mean of a linear field's values is its value
    // at the mean of the positions).
    let s = &old.field("s").unwrap().values;
    for (p, &v) in old.points().iter().zip(s) {
        assert!((0.3 * p[0] + 0.5 * p[1] + 0.25 * p[2] + 0.1 - v).abs() < 1e-14, "{p:?}: {v}");
    }
    // Both splits interpolate the linear field exactly, so the images can differ only by rounding: in the
    // segment ends (ray-plane intersections with different faces) and the sums along the ray. Measured:
    // no difference at all on this mesh; the bound allows a few f32 ulps of values near 1 (6e-8 each),
    // since another camera could meet the extra internal faces at rounding-sensitive places.
    for field in ["s", "c"] {
        let (a, b) = (render(&hexes, field), render(&old, field));
        let worst = a.iter().zip(&b).flat_map(|(p, q)| (0..4).map(move |k| (p[k] - q[k]).abs())).fold(0.0f32, f32::max);
        eprintln!("field {field}: largest channel difference {worst:e}");
        assert!(worst <= 1e-6, "field {field}: images differ by {worst}");
        assert!(a.iter().any(|p| p[3] > 0.01), "the image shows the volume");
    }
}

/// Two pentagonal prisms stacked on their shared pentagon, as polyhedra.
fn pentagonal_tower(new_layout: bool) -> (String, f64) {
    let pentagon = [[0.0, 0.0], [2.0, 0.0], [3.0, 1.5], [1.0, 3.0], [-1.0, 1.5]];
    let points: Vec<[f64; 3]> =
        (0..3).flat_map(|z| pentagon.iter().map(move |p| [p[0], p[1], z as f64 * 1.5])).collect();
    let area = 0.5
        * (0..5)
            .map(|i| {
                let (a, b) = (pentagon[i], pentagon[(i + 1) % 5]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum::<f64>();
    let mut cells = Vec::new();
    for level in 0..2 {
        let bottom: Vec<usize> = (0..5).map(|i| 5 * level + i).collect();
        let top: Vec<usize> = (0..5).map(|i| 5 * (level + 1) + i).collect();
        let mut faces = vec![bottom.iter().rev().copied().collect::<Vec<_>>(), top.clone()];
        for i in 0..5 {
            faces.push(vec![bottom[i], bottom[(i + 1) % 5], top[(i + 1) % 5], top[i]]);
        }
        let vertices = bottom.iter().chain(&top).copied().collect();
        cells.push((42u8, vertices, faces));
    }
    let s: Vec<f64> = points.iter().map(|p| p[2]).collect();
    (vtu_file(&points, &cells, &s, new_layout), 2.0 * 1.5 * area)
}

#[test]
fn a_polyhedral_mesh_is_watertight_and_keeps_its_volume() {
    for new_layout in [false, true] {
        let (file, expected_volume) = pentagonal_tower(new_layout);
        let mesh = vtu::read_bytes(file.as_bytes(), "tower.vtu").unwrap();
        assert!((0..mesh.tets().len()).all(|t| mesh.signed_volume6(t) > 0.0));
        assert!((volume(&mesh) - expected_volume).abs() < 1e-12, "{} vs {expected_volume}", volume(&mesh));
        // The outer faces: 2 pentagons (5 triangles each) and 10 quadrilaterals (4 each); the shared
        // pentagon is cut the same way from both sides, so none of its triangles is a boundary face.
        let topology = tetray::topology::Topology::build(&mesh).unwrap();
        assert_eq!(topology.boundary_faces().len(), 2 * 5 + 10 * 4);
        // 15 points, 13 face points (2 caps, 10 sides, the shared pentagon once) and 2 cell points.
        assert_eq!(mesh.points().len(), 15 + 13 + 2);
        let c = &mesh.field("c").unwrap().values;
        assert_eq!(c.iter().filter(|&&v| v == 0.0).count(), c.iter().filter(|&&v| v == 1.0).count());
    }
}

#[test]
fn broken_polyhedra_name_the_file_and_the_cell() {
    let (good, _) = pentagonal_tower(false);
    let faces =
        |s: &str| s.split("Name=\"faces\" format=\"ascii\">").nth(1).unwrap().split('<').next().unwrap().to_string();
    let stream = faces(&good);
    let mut out_of_range: Vec<&str> = stream.split(' ').collect();
    let last = out_of_range.len() - 1;
    out_of_range[last] = "99";
    let short = stream.replacen("7 5 4 3 2 1 0", "7 2 4 3", 1);
    let (new, _) = pentagonal_tower(true);
    let cases = [
        (good.replace(&stream, &out_of_range.join(" ")), "cell 1 (a polyhedron): point index 99 is out of range"),
        (good.replace(&stream, &short), "cell 0 (a polyhedron): face 0 has 2 vertices; a face needs at least 3"),
        (
            good.replace(">38 76<", ">39 76<"),
            "cell 0 (a polyhedron): faceoffsets gives its faces 39 numbers, but its 7 faces take 38",
        ),
        (good.replace(">38 76<", ">38 90<"), "cell 1 (a polyhedron): expected a faceoffsets entry from 38 to 76"),
        (good.replace(">38 76<", ">-1 76<"), "cell 0 (a polyhedron): its faceoffsets entry is negative"),
        (
            new.replace(">0 1 2 3 4 5 6 7 8 9 10 11 12 13<", ">0 1 2 3 4 5 6 7 8 9 10 11 12 14<"),
            "cell 1 (a polyhedron): face 14 is not one of the 14 faces",
        ),
        (
            new.replace("Name=\"face_offsets\"", "Name=\"unused\""),
            "cell 0 is a polyhedron (VTK type 42), but <Cells> has no faces",
        ),
    ];
    for (file, expected) in cases {
        let e = std::panic::catch_unwind(|| vtu::read_bytes(file.as_bytes(), "bad.vtu"))
            .expect("no panic")
            .expect_err(expected);
        assert!(e.location.is_some() && e.to_string().starts_with("bad.vtu: "), "{e}");
        assert!(e.message.contains(expected), "expected {expected:?} in: {e}");
    }
}
