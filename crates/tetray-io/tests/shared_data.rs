//! The real files in `shared/data/*/`: counts, bounds and field ranges as their PROVENANCE.md gives them
//! (VTK 9.7's readings). Each test skips, saying so, when `shared/` is not there.

use std::path::PathBuf;
use tetray::Mesh;
use tetray_io::{read, ReadOptions};

fn data(path: &str) -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    let file = dir.join(path);
    if file.exists() {
        Some(file)
    } else {
        eprintln!("SKIPPED: {} is absent (shared/ data not available)", file.display());
        None
    }
}

/// `value` agrees with a PROVENANCE figure given to about 5 significant digits.
fn close(value: f64, expected: f64) -> bool {
    (value - expected).abs() <= 1e-4 * expected.abs().max(1e-3)
}

fn assert_range(mesh: &Mesh, field: &str, lo: f64, hi: f64) {
    let range = mesh.field(field).unwrap().finite_range().unwrap();
    assert!(close(range.0, lo) && close(range.1, hi), "field {field}: range {range:?}, expected [{lo}, {hi}]");
}

fn assert_bounds(mesh: &Mesh, min: [f64; 3], max: [f64; 3]) {
    let b = mesh.bounds();
    for i in 0..3 {
        assert!(close(b.min[i], min[i]) && close(b.max[i], max[i]), "bounds {b:?}, expected {min:?} {max:?}");
    }
}

fn names(mesh: &Mesh) -> Vec<&str> {
    mesh.fields().iter().map(|f| f.name.as_str()).collect()
}

fn open(path: &str) -> Option<Mesh> {
    let file = data(path)?;
    Some(read(&file, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}")))
}

fn open_plot3d(xyz: &str, q: &str) -> Option<Mesh> {
    let (xyz, q) = (data(xyz)?, data(q)?);
    let options = ReadOptions { q_file: Some(q) };
    Some(read(&xyz, &options).unwrap_or_else(|e| panic!("{e}")))
}

#[test]
fn spx_legacy_ascii() {
    let Some(mesh) = open("spx/spx.vtk") else { return };
    assert_eq!((mesh.points().len(), mesh.tets().len()), (2896, 12936));
    assert_eq!(names(&mesh), ["scalars"]);
    assert_range(&mesh, "scalars", 0.0, 2.254);
    assert_bounds(&mesh, [-2.96967, -3.47329, -4.6975], [2.96967, 3.47329, 4.6975]);
    assert!((0..mesh.tets().len()).all(|c| mesh.signed_volume6(c) > 0.0));
}

#[test]
fn spx_off() {
    let Some(mesh) = open("spx/SPX.OFF") else { return };
    assert_eq!((mesh.points().len(), mesh.tets().len()), (2896, 12936));
    assert_eq!(names(&mesh), ["scalar"]);
    assert_range(&mesh, "scalar", 0.2, 1.0);
    assert_bounds(&mesh, [4.06067, 0.0, -8.67], [10.0, 6.94658, 0.725]);
    let negative = (0..mesh.tets().len()).filter(|&c| mesh.signed_volume6(c) < 0.0).count();
    assert_eq!(negative, 12924);
    let volume: f64 = (0..mesh.tets().len()).map(|c| mesh.signed_volume6(c).abs() / 6.0).sum();
    assert!(close(volume, 118.382), "volume {volume}");
}

#[test]
fn post_legacy_binary_float_with_dataset_field_block() {
    let Some(mesh) = open("vtk_post_pressure_tets/post.vtk") else { return };
    assert_eq!((mesh.points().len(), mesh.tets().len()), (2288, 8750));
    assert_eq!(names(&mesh), ["Pressure"]);
    assert_range(&mesh, "Pressure", 0.355368, 1.64124);
    assert_bounds(&mesh, [-2.83993, -2.85685, 0.0], [2.8625, 2.85685, 1.12555]);
    assert!((0..mesh.tets().len()).all(|c| mesh.signed_volume6(c) > 0.0));
}

#[test]
fn cylinder_legacy_binary_double_with_vectors() {
    let Some(mesh) = open("vtk_cylinder_tets/CylinderLinear.vtk") else { return };
    assert_eq!((mesh.points().len(), mesh.tets().len()), (465, 1522));
    assert_eq!(names(&mesh), ["velocity", "velocity_x", "velocity_y", "velocity_z", "vel_norm"]);
    assert_range(&mesh, "velocity", 0.0, 1.0044);
    assert_range(&mesh, "vel_norm", 0.0, 1.0044);
    assert_bounds(&mesh, [-0.01, -0.01, 0.0], [0.01, 0.01, 0.1]);
    let (speed, norm) = (&mesh.field("velocity").unwrap().values, &mesh.field("vel_norm").unwrap().values);
    assert!(speed.iter().zip(norm).all(|(a, b)| (a - b).abs() < 1e-6), "|velocity| differs from vel_norm");
    assert!((0..mesh.tets().len()).all(|c| mesh.signed_volume6(c) > 0.0));
}

#[test]
fn tetra_mesh_legacy_ascii_int_scalars() {
    let Some(mesh) = open("vtk_small_tets/tetraMesh.vtk") else { return };
    assert_eq!((mesh.points().len(), mesh.tets().len()), (55, 160));
    assert_eq!(names(&mesh), ["scalars"]);
    assert_range(&mesh, "scalars", 0.0, 4.0);
    assert_bounds(&mesh, [-9.4657, -9.09061, -9.77107], [9.78032, 9.94653, 7.14072]);
    let negative = (0..mesh.tets().len()).filter(|&c| mesh.signed_volume6(c) < 0.0).count();
    assert_eq!(negative, 80);
}

#[test]
fn tetrahedron_vtu_appended_raw_uint64_header() {
    let Some(mesh) = open("vtk_small_tets/Tetrahedron.vtu") else { return };
    assert_eq!((mesh.points().len(), mesh.tets().len()), (35, 96));
    assert_eq!(names(&mesh), ["DistanceToCenter", "Polynomial"]);
    assert_range(&mesh, "DistanceToCenter", 0.0, 1.73205);
    assert_range(&mesh, "Polynomial", 1.0, 7.0);
    assert_bounds(&mesh, [0.0; 3], [2.0; 3]);
    let volume: f64 = (0..mesh.tets().len()).map(|c| mesh.signed_volume6(c) / 6.0).sum();
    assert!(close(volume, 8.0), "volume {volume}");
}

#[test]
fn fea_bracket_vtu_zlib_quadratic_tets_cell_data() {
    let Some(file) = data("fea_bracket_quadtets/dataset.vtu") else { return };
    let (mesh, report) = tetray_io::read_with_report(&file, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(report.cell_counts, vec![("quadratic tetrahedron".to_string(), 56786)]);
    assert_eq!(report.warnings, vec!["56786 quadratic tetrahedra rendered through their corner nodes".to_string()]);
    assert_eq!((mesh.points().len(), mesh.tets().len()), (102578, 56786));
    let name = "Equivalent (von-Mises) Stress (psi)";
    assert_eq!(names(&mesh), [name]);
    assert_eq!(mesh.field(name).unwrap().association, tetray::Association::Cell);
    assert_range(&mesh, name, 0.014035, 23.269);
    assert_bounds(&mesh, [-2.0, -2.0, 0.0], [2.0, 2.0, 3.25]);
}

#[test]
fn fire_vtu_hexahedra_are_split_conformingly() {
    let Some(file) = data("fire_ug_hex/fire_ug.vtu") else { return };
    let (mesh, report) = tetray_io::read_with_report(&file, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(report.cell_counts, vec![("hexahedron".to_string(), 10462)]);
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    let tets = mesh.tets().len();
    assert_eq!(mesh.points().len(), 12323);
    assert!((5 * 10462..=6 * 10462).contains(&tets), "{tets} tets");
    assert_bounds(&mesh, [0.0; 3], [6.0, 2.5, 2.4]);
    // The file's hexahedra are all mirrored (VTK's convention turned inside out), consistently, so every
    // tet is negative; they fill the room less its obstacles.
    let volume: f64 = (0..tets).map(|c| mesh.signed_volume6(c) / 6.0).sum();
    assert!((volume + 35.547498).abs() < 1e-5, "volume {volume}");
    assert!((0..tets).all(|c| mesh.signed_volume6(c) < 0.0));
    // Conforming: the tets' boundary is the hexahedra's boundary quads, two triangles each.
    let grid = tetray_io::vtu::read_grid(&std::fs::read(&file).unwrap(), "fire_ug.vtu").unwrap();
    let mut quads: Vec<[u32; 4]> = Vec::new();
    for i in 0..grid.num_cells() {
        let (_, v) = grid.cell(i);
        for f in [[0, 4, 7, 3], [1, 2, 6, 5], [0, 1, 5, 4], [3, 7, 6, 2], [0, 3, 2, 1], [4, 5, 6, 7]] {
            let mut key = f.map(|k| v[k]);
            key.sort_unstable();
            quads.push(key);
        }
    }
    quads.sort_unstable();
    let mut boundary_quads = 0;
    let mut i = 0;
    while i < quads.len() {
        let j = (i..quads.len()).find(|&j| quads[j] != quads[i]).unwrap_or(quads.len());
        assert!(j - i <= 2, "quad {:?} is shared by {} hexahedra", quads[i], j - i);
        boundary_quads += (j - i == 1) as usize;
        i = j;
    }
    let topology = tetray::topology::Topology::build(&mesh).unwrap();
    assert_eq!(topology.boundary_faces().len(), 2 * boundary_quads);
    assert_eq!(topology.connected_pieces(), 1);
    assert_eq!(names(&mesh), ["t", "uvw", "uvw_x", "uvw_y", "uvw_z", "u", "v", "w", "mfrac"]);
    for (name, lo, hi) in [
        ("t", 298.381, 692.24),
        ("uvw", 0.0099, 3.8223),
        ("u", -1.11364, 2.08402),
        ("v", -1.17424, 3.82203),
        ("w", -1.18166, 2.04785),
        ("mfrac", 0.0, 0.51559),
    ] {
        let (a, b) = mesh.field(name).unwrap().finite_range().unwrap();
        // `uvw`'s minimum is given to two digits only.
        let lo_ok = if name == "uvw" { (a - lo).abs() < 1e-4 } else { close(a, lo) };
        assert!(lo_ok && close(b, hi), "{name}: [{a}, {b}], expected [{lo}, {hi}]");
    }
}

/// Renders a small view of `mesh` (the orbit of the command line's defaults): no NaN anywhere in the
/// image, no failed ray, something drawn.
fn renders(mesh: Mesh, field: &str, label: &str) {
    use tetray::camera::{Camera, Orbit};
    use tetray::frame::ImageSize;
    let scene = tetray::Scene::new(mesh).unwrap_or_else(|e| panic!("{label}: {e}"));
    let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit::default()).unwrap();
    let mut settings = tetray::RenderSettings::new(camera, ImageSize { width: 48, height: 40 });
    settings.field = Some(field.to_string());
    let rendered = scene.render(&settings, Default::default()).unwrap_or_else(|e| panic!("{label}: {e}"));
    assert_eq!(rendered.stats.rays.failed_rays, 0, "{label}");
    assert!(rendered.stats.rays.active_pixels > 200, "{label}: {:?}", rendered.stats.rays);
    assert!(rendered.image.pixels.iter().flatten().all(|v| v.is_finite()), "{label}: NaN or inf in the image");
    assert!(rendered.image.pixels.iter().any(|p| p[3] > 0.01), "{label}: nothing drawn");
}

#[test]
fn every_unstructured_shared_dataset_opens_and_renders() {
    for (path, field) in [
        ("vtk_small_tets/tetraMesh.vtk", "scalars"),
        ("vtk_small_tets/Tetrahedron.vtu", "Polynomial"),
        ("vtk_cylinder_tets/CylinderLinear.vtk", "vel_norm"),
        ("vtk_post_pressure_tets/post.vtk", "Pressure"),
        ("spx/spx.vtk", "scalars"),
        ("spx/SPX.OFF", "scalar"),
        ("fea_bracket_quadtets/dataset.vtu", "Equivalent (von-Mises) Stress (psi)"),
        ("fire_ug_hex/fire_ug.vtu", "t"),
    ] {
        let Some(mesh) = open(path) else { continue };
        renders(mesh, field, path);
    }
}

fn q_fields() -> Vec<&'static str> {
    vec!["density", "momentum_x", "momentum_y", "momentum_z", "energy", "velocity_magnitude", "pressure"]
}

#[test]
fn blunt_fin_plot3d_with_trailing_q_bytes() {
    let Some(mesh) = open_plot3d("blunt_fin/bluntfinxyz.bin", "blunt_fin/bluntfinq.bin") else { return };
    assert_eq!((mesh.points().len(), mesh.tets().len()), (40960, 187395));
    assert_eq!(names(&mesh), q_fields());
    assert_bounds(&mesh, [-7.81575, 0.0, 0.0], [14.3622, 8.32756, 5.72425]);
    assert_range(&mesh, "density", 0.1926, 4.9775);
    assert_range(&mesh, "momentum_x", -2.1835, 5.7903);
    assert_range(&mesh, "momentum_y", -0.32525, 3.5454);
    assert_range(&mesh, "momentum_z", -3.7339, 1.5029);
    assert_range(&mesh, "energy", 0.768957, 25.161);
    let zero = (0..mesh.tets().len()).filter(|&c| mesh.signed_volume6(c) == 0.0).count();
    assert!(zero > 0, "PROVENANCE reports degenerate cells in this grid");
}

#[test]
fn combustion_chamber_plot3d() {
    let Some(mesh) = open_plot3d("combustion_chamber/combxyz.bin", "combustion_chamber/combq.bin") else { return };
    assert_eq!((mesh.points().len(), mesh.tets().len()), (47025, 215040));
    assert_eq!(names(&mesh), q_fields());
    assert_bounds(&mesh, [0.0, -5.66214, 23.3312], [16.51, 5.66214, 36.195]);
    assert_range(&mesh, "density", 0.197813, 0.710419);
    assert_range(&mesh, "momentum_x", -368.541, 368.378);
    assert_range(&mesh, "momentum_y", -392.29, 380.31);
    assert_range(&mesh, "momentum_z", -287.27, 297.851);
    assert_range(&mesh, "energy", 0.0, 0.0);
    // Derived fields follow their definitions.
    let f = |name: &str| &mesh.field(name).unwrap().values;
    let i = 1234;
    let m2 = f("momentum_x")[i].powi(2) + f("momentum_y")[i].powi(2) + f("momentum_z")[i].powi(2);
    assert!((f("velocity_magnitude")[i] - m2.sqrt() / f("density")[i]).abs() < 1e-9);
    assert!((f("pressure")[i] - 0.4 * (f("energy")[i] - 0.5 * m2 / f("density")[i])).abs() < 1e-9);
}

#[test]
fn lox_post_plot3d_with_iblank() {
    let Some(mesh) = open_plot3d("lox_post/postxyz.bin", "lox_post/postq.bin") else { return };
    assert_eq!((mesh.points().len(), mesh.tets().len()), (109744, 513375));
    assert_eq!(names(&mesh), q_fields());
    assert_bounds(&mesh, [-14.9868, -14.9967, 0.0], [15.0, 14.9967, 4.82053]);
    assert_range(&mesh, "density", 1.0, 1.0);
    assert_range(&mesh, "momentum_x", -0.215009, 1.36175);
    assert_range(&mesh, "momentum_y", -0.675631, 0.685404);
    assert_range(&mesh, "momentum_z", -0.424276, 0.305381);
    assert_range(&mesh, "energy", -0.541506, 4.39584);
}

#[test]
fn plot3d_grid_alone_has_no_fields() {
    let Some(file) = data("blunt_fin/bluntfinxyz.bin") else { return };
    let mesh = tetray_io::read_plot3d(&file, None).unwrap();
    assert_eq!(mesh.tets().len(), 187395);
    assert!(mesh.fields().is_empty());
}

#[test]
fn a_q_file_alone_is_explained() {
    let Some(file) = data("blunt_fin/bluntfinq.bin") else { return };
    // .bin is a grid extension, so this is read as a grid: the Q header (dims then 4 floats) fits no grid layout.
    let e = read(&file, &ReadOptions::default()).unwrap_err();
    assert!(e.to_string().starts_with(&format!("{}: byte 0: ", file.display())), "{e}");
    assert!(e.message.contains("looks like a solution (q) file for a 40 x 32 x 32 grid"), "{e}");
}
