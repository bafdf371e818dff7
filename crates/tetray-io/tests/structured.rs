//! Structured VTK datasets (image data, rectilinear and structured grids, XML and legacy) read as the same
//! hexahedra written as an unstructured `.vtu`: the same mesh, bit for bit, and the same image. Ghost
//! cells and hidden points drop exactly their cells, in structured and unstructured files alike; broken
//! headers are refused with the file and the place.

use base64::Engine;
use std::path::Path;
use tetray::camera::{Camera, Orbit};
use tetray::frame::ImageSize;
use tetray::{Mesh, RenderSettings, Scene};
use tetray_io::{read, read_with_report, ReadOptions};

const DIMS: [usize; 3] = [4, 3, 3];

/// A grid of `DIMS` points: its points (i fastest), a point scalar `s`, a point vector `v` and a cell
/// scalar `c`, with optional ghost arrays.
struct Grid {
    kind: Kind,
    points: Vec<[f64; 3]>,
    xs: [Vec<f64>; 3],
    s: Vec<f64>,
    v: Vec<[f64; 3]>,
    c: Vec<f64>,
    point_ghost: Option<Vec<u8>>,
    cell_ghost: Option<Vec<u8>>,
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Image,
    Rectilinear,
    Curvilinear,
}

const ORIGIN: [f64; 3] = [-1.5, 0.25, 2.0];
const SPACING: [f64; 3] = [0.5, 0.75, 1.25];

fn grid(kind: Kind) -> Grid {
    let xs: [Vec<f64>; 3] = [0, 1, 2].map(|a| match kind {
        Kind::Image => (0..DIMS[a]).map(|i| ORIGIN[a] + i as f64 * SPACING[a]).collect(),
        _ => (0..DIMS[a]).map(|i| (i * i) as f64 * 0.3 + i as f64 + a as f64).collect(),
    });
    let mut points = Vec::new();
    for k in 0..DIMS[2] {
        for j in 0..DIMS[1] {
            for i in 0..DIMS[0] {
                let mut p = [xs[0][i], xs[1][j], xs[2][k]];
                if kind == Kind::Curvilinear {
                    // A sheared, bent grid: not rectilinear, still valid hexahedra.
                    p[0] += 0.2 * p[1] + 0.05 * (k as f64) * (j as f64);
                    p[2] += 0.1 * p[0];
                }
                points.push(p);
            }
        }
    }
    let s = points.iter().map(|p| p[0] * p[1] - 0.5 * p[2]).collect();
    let v = points.iter().map(|p| [p[2], -p[0], 0.5 * p[1]]).collect();
    let n_cells = (DIMS[0] - 1) * (DIMS[1] - 1) * (DIMS[2] - 1);
    let c = (0..n_cells).map(|i| (i * 7 % 5) as f64 + 0.5).collect();
    Grid { kind, points, xs, s, v, c, point_ghost: None, cell_ghost: None }
}

fn text(values: impl IntoIterator<Item = f64>) -> String {
    values.into_iter().map(|v| format!("{v:?}")).collect::<Vec<_>>().join(" ")
}

/// A DataArray, ascii or base64 binary (UInt32 size header).
fn array(name: &str, ty: &str, components: usize, values: &[f64], binary: bool) -> String {
    let name = if name.is_empty() { String::new() } else { format!(" Name=\"{name}\"") };
    if !binary {
        let values = if ty == "Float64" {
            text(values.iter().copied())
        } else {
            values.iter().map(|v| (*v as i64).to_string()).collect::<Vec<_>>().join(" ")
        };
        return format!(
            "<DataArray type=\"{ty}\"{name} NumberOfComponents=\"{components}\" format=\"ascii\">{values}</DataArray>\n"
        );
    }
    let mut raw = Vec::new();
    for &v in values {
        match ty {
            "Float64" => raw.extend(v.to_le_bytes()),
            "Int64" => raw.extend((v as i64).to_le_bytes()),
            "UInt8" => raw.push(v as u8),
            _ => unreachable!("type {ty}"),
        }
    }
    let mut data = (raw.len() as u32).to_le_bytes().to_vec();
    data.extend(raw);
    let encoded = base64::engine::general_purpose::STANDARD.encode(data);
    format!(
        "<DataArray type=\"{ty}\"{name} NumberOfComponents=\"{components}\" format=\"binary\">{encoded}</DataArray>\n"
    )
}

fn data_xml(g: &Grid, binary: bool) -> String {
    let v: Vec<f64> = g.v.iter().flatten().copied().collect();
    let mut point = array("s", "Float64", 1, &g.s, binary) + &array("v", "Float64", 3, &v, binary);
    if let Some(ghost) = &g.point_ghost {
        point += &array("vtkGhostType", "UInt8", 1, &ghost.iter().map(|&b| b as f64).collect::<Vec<_>>(), binary);
    }
    let mut cell = array("c", "Float64", 1, &g.c, binary);
    if let Some(ghost) = &g.cell_ghost {
        cell += &array("vtkGhostType", "UInt8", 1, &ghost.iter().map(|&b| b as f64).collect::<Vec<_>>(), binary);
    }
    format!("<PointData>\n{point}</PointData>\n<CellData>\n{cell}</CellData>\n")
}

fn extent() -> String {
    format!("0 {} 0 {} 0 {}", DIMS[0] - 1, DIMS[1] - 1, DIMS[2] - 1)
}

fn xml_structured(g: &Grid, binary: bool) -> String {
    let e = extent();
    let data = data_xml(g, binary);
    let (dataset, attributes, geometry) = match g.kind {
        Kind::Image => (
            "ImageData",
            format!(" Origin=\"{}\" Spacing=\"{}\" Direction=\"1 0 0 0 1 0 0 0 1\"", text(ORIGIN), text(SPACING)),
            String::new(),
        ),
        Kind::Rectilinear => (
            "RectilinearGrid",
            String::new(),
            format!(
                "<Coordinates>\n{}{}{}</Coordinates>\n",
                array("x", "Float64", 1, &g.xs[0], binary),
                array("y", "Float64", 1, &g.xs[1], binary),
                array("z", "Float64", 1, &g.xs[2], binary)
            ),
        ),
        Kind::Curvilinear => {
            let p: Vec<f64> = g.points.iter().flatten().copied().collect();
            ("StructuredGrid", String::new(), format!("<Points>\n{}</Points>\n", array("", "Float64", 3, &p, binary)))
        }
    };
    format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"{dataset}\" version=\"1.0\" byte_order=\"LittleEndian\" \
         header_type=\"UInt32\">\n<{dataset} WholeExtent=\"{e}\"{attributes}>\n<Piece Extent=\"{e}\">\n{data}{geometry}\
         </Piece>\n</{dataset}>\n</VTKFile>\n"
    )
}

fn legacy_structured(g: &Grid) -> String {
    let [ni, nj, nk] = DIMS;
    let mut t = "# vtk DataFile Version 3.0\ngrid\nASCII\n".to_string();
    match g.kind {
        Kind::Image => {
            t += &format!("DATASET STRUCTURED_POINTS\nDIMENSIONS {ni} {nj} {nk}\n");
            t += &format!("ORIGIN {}\nSPACING {}\n", text(ORIGIN), text(SPACING));
        }
        Kind::Rectilinear => {
            t += &format!("DATASET RECTILINEAR_GRID\nDIMENSIONS {ni} {nj} {nk}\n");
            for (a, axis) in ["X", "Y", "Z"].iter().enumerate() {
                t += &format!("{axis}_COORDINATES {} double\n{}\n", DIMS[a], text(g.xs[a].iter().copied()));
            }
        }
        Kind::Curvilinear => {
            t += &format!("DATASET STRUCTURED_GRID\nDIMENSIONS {ni} {nj} {nk}\n");
            t += &format!("POINTS {} double\n{}\n", g.points.len(), text(g.points.iter().flatten().copied()));
        }
    }
    t += &format!("CELL_DATA {}\nSCALARS c double 1\nLOOKUP_TABLE default\n{}\n", g.c.len(), text(g.c.iter().copied()));
    t += &format!("POINT_DATA {}\nSCALARS s double\nLOOKUP_TABLE default\n{}\n", g.s.len(), text(g.s.iter().copied()));
    t += &format!("VECTORS v double\n{}\n", text(g.v.iter().flatten().copied()));
    t
}

/// The hexahedra of the grid (VTK_HEXAHEDRON order, cells i fastest), skipping those `keep` refuses.
fn hexahedra(keep: impl Fn(usize) -> bool) -> Vec<(usize, [usize; 8])> {
    let id = |i: usize, j: usize, k: usize| i + DIMS[0] * (j + DIMS[1] * k);
    let mut out = Vec::new();
    for k in 0..DIMS[2] - 1 {
        for j in 0..DIMS[1] - 1 {
            for i in 0..DIMS[0] - 1 {
                let cell = i + (DIMS[0] - 1) * (j + (DIMS[1] - 1) * k);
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
                if keep(cell) {
                    out.push((cell, hex));
                }
            }
        }
    }
    out
}

/// The grid's hexahedra (those `keep` takes) as a `.vtu`, with the same arrays (ghost arrays too).
fn vtu(g: &Grid, keep: impl Fn(usize) -> bool, with_ghosts: bool) -> String {
    let hexes = hexahedra(keep);
    let connectivity: Vec<f64> = hexes.iter().flat_map(|(_, h)| h.map(|v| v as f64)).collect();
    let offsets: Vec<f64> = (1..=hexes.len()).map(|c| (8 * c) as f64).collect();
    let types = vec![12.0; hexes.len()];
    let sub = Grid {
        kind: g.kind,
        points: vec![],
        xs: g.xs.clone(),
        s: g.s.clone(),
        v: g.v.clone(),
        c: hexes.iter().map(|&(c, _)| g.c[c]).collect(),
        point_ghost: if with_ghosts { g.point_ghost.clone() } else { None },
        cell_ghost: if with_ghosts {
            g.cell_ghost.as_ref().map(|gh| hexes.iter().map(|&(c, _)| gh[c]).collect())
        } else {
            None
        },
    };
    let p: Vec<f64> = g.points.iter().flatten().copied().collect();
    format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\">\n\
         <UnstructuredGrid>\n<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n<Points>\n{}</Points>\n<Cells>\n{}{}{}</Cells>\n{}\
         </Piece>\n</UnstructuredGrid>\n</VTKFile>\n",
        g.points.len(),
        hexes.len(),
        array("", "Float64", 3, &p, false),
        array("connectivity", "Int64", 1, &connectivity, false),
        array("offsets", "Int64", 1, &offsets, false),
        array("types", "UInt8", 1, &types, false),
        data_xml(&sub, false)
    )
}

fn render(mesh: &Mesh, field: &str) -> Vec<[u32; 4]> {
    let scene = Scene::new(mesh.clone()).unwrap();
    let camera =
        Camera::orbit(&scene.mesh.bounds(), &Orbit { azimuth_deg: 35.0, elevation_deg: 25.0, ..Orbit::default() })
            .unwrap();
    let mut settings = RenderSettings::new(camera, ImageSize { width: 40, height: 32 });
    settings.field = Some(field.to_string());
    settings.options.early_termination = None;
    let rendered = scene.render(&settings, Default::default()).unwrap();
    assert_eq!(rendered.stats.rays.failed_rays, 0);
    rendered.image.pixels.iter().map(|p| p.map(f32::to_bits)).collect()
}

fn assert_same_mesh(a: &Mesh, b: &Mesh, label: &str) {
    assert_eq!(a.points(), b.points(), "{label}: points");
    assert_eq!(a.tets(), b.tets(), "{label}: tets");
    assert_eq!(a.fields().len(), b.fields().len(), "{label}: fields");
    for (fa, fb) in a.fields().iter().zip(b.fields()) {
        assert_eq!(fa.name, fb.name, "{label}");
        assert_eq!(fa.association, fb.association, "{label}: {}", fa.name);
        let bits = |f: &tetray::Field| f.values.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(fa), bits(fb), "{label}: field {}", fa.name);
    }
}

fn write(dir: &Path, name: &str, contents: &str) -> std::path::PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, contents).unwrap();
    path
}

#[test]
fn structured_files_read_as_the_same_hexahedra_as_a_vtu() {
    let dir = tempfile::tempdir().unwrap();
    let options = ReadOptions::default();
    for (kind, extension) in [(Kind::Image, "vti"), (Kind::Rectilinear, "vtr"), (Kind::Curvilinear, "vts")] {
        let g = grid(kind);
        let reference = read(&write(dir.path(), "hexahedra.vtu", &vtu(&g, |_| true, false)), &options).unwrap();
        assert!(reference.tets().len() >= 5 * g.c.len());
        let images = (render(&reference, "s"), render(&reference, "c"));
        let files = [
            (format!("ascii.{extension}"), xml_structured(&g, false)),
            (format!("binary.{extension}"), xml_structured(&g, true)),
            ("legacy.vtk".to_string(), legacy_structured(&g)),
        ];
        for (name, contents) in files {
            let (mesh, report) = read_with_report(&write(dir.path(), &name, &contents), &options).unwrap();
            let label = format!("{extension}: {name}");
            assert_same_mesh(&mesh, &reference, &label);
            assert_eq!(report.cell_counts, [("hexahedron".to_string(), g.c.len())], "{label}");
            assert_eq!((render(&mesh, "s"), render(&mesh, "c")), images, "{label}: images differ");
        }
    }
}

/// Cells (i fastest) that have point `p` as a corner.
fn cells_around(p: [usize; 3]) -> Vec<usize> {
    hexahedra(|_| true)
        .into_iter()
        .filter(|(_, hex)| hex.contains(&(p[0] + DIMS[0] * (p[1] + DIMS[1] * p[2]))))
        .map(|(c, _)| c)
        .collect()
}

#[test]
fn ghost_cells_and_hidden_points_lose_exactly_their_cells() {
    let dir = tempfile::tempdir().unwrap();
    let options = ReadOptions::default();
    let mut g = grid(Kind::Curvilinear);
    let hidden_point = [3, 1, 0];
    let mut point_ghost = vec![0u8; g.points.len()];
    point_ghost[hidden_point[0] + DIMS[0] * (hidden_point[1] + DIMS[1] * hidden_point[2])] = 2; // HIDDENPOINT
    point_ghost[0] = 1; // a duplicate point is kept
    let mut cell_ghost = vec![0u8; g.c.len()];
    cell_ghost[6] = 32; // HIDDENCELL
    cell_ghost[9] = 1; // DUPLICATECELL
    cell_ghost[10] = 8; // another bit (REFINEDCELL): kept
    g.point_ghost = Some(point_ghost);
    g.cell_ghost = Some(cell_ghost);
    let mut dropped = cells_around(hidden_point);
    dropped.extend([6, 9]);
    assert_eq!(dropped.len(), 4, "the hidden point is on 2 cells");
    let expected = read(&write(dir.path(), "kept.vtu", &vtu(&g, |c| !dropped.contains(&c), false)), &options).unwrap();
    for (name, contents) in [
        ("ghosts.vts", xml_structured(&g, false)),
        ("ghosts_binary.vts", xml_structured(&g, true)),
        ("ghosts.vtu", vtu(&g, |_| true, true)),
    ] {
        let (mesh, report) = read_with_report(&write(dir.path(), name, &contents), &options).unwrap();
        assert_same_mesh(&mesh, &expected, name);
        assert!(mesh.field("vtkGhostType").is_err(), "{name}: the ghost array is not a field");
        let warning = format!("{} of {} cells dropped as ghost or hidden cells", dropped.len(), g.c.len());
        assert!(report.warnings.iter().any(|w| w.starts_with(&warning)), "{name}: {:?}", report.warnings);
    }
}

/// The error names the file and a place in it.
fn refused(dir: &Path, name: &str, contents: &str) -> String {
    let path = write(dir, name, contents);
    let e = std::panic::catch_unwind(|| read(&path, &ReadOptions::default()))
        .unwrap_or_else(|_| panic!("{name}: panicked"))
        .err()
        .unwrap_or_else(|| panic!("{name}: was accepted"));
    let text = e.to_string();
    assert!(text.starts_with(&format!("{}: line ", path.display())), "{name}: {text}");
    assert!(e.location.is_some(), "{name}: {text}");
    text
}

#[test]
fn broken_structured_files_are_refused_with_the_file_and_place() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let g = grid(Kind::Curvilinear);
    let good = xml_structured(&g, false);
    let e = extent();
    let cases: Vec<(&str, String, &str)> = vec![
        ("flat.vts", good.replace(&e, "0 3 0 2 0 0"), "the dataset is 2D"),
        ("line.vti", xml_structured(&grid(Kind::Image), false).replace(&e, "0 3 0 0 0 0"), "the dataset is 1D"),
        ("negative.vts", good.replace(&e, "0 3 0 -2 0 2"), "negative dimension"),
        (
            "huge.vti",
            xml_structured(&grid(Kind::Image), false).replace(&e, "0 99999999 0 99999999 0 99999999"),
            "2^32 - 1 points",
        ),
        (
            "overflow.vti",
            xml_structured(&grid(Kind::Image), false).replace(&e, "0 1e300 0 2 0 2"),
            "expected WholeExtent to be 6 integers",
        ),
        ("mismatch.vts", good.replace(&e, "0 4 0 2 0 2"), "expected 135 values, found 108"),
        (
            "piece.vts",
            // A piece may cover part of the WholeExtent (as a parallel file's pieces do), not more.
            good.replacen(&format!("Piece Extent=\"{e}\""), "Piece Extent=\"0 9 0 2 0 2\"", 1),
            "is not inside the WholeExtent",
        ),
        ("truncated.vts", good[..good.len() / 2].to_string(), "invalid XML"),
        ("polydata.vtp", good.replace("StructuredGrid", "PolyData"), "polygonal data has no volume cells"),
        ("legacy_flat.vtk", legacy_structured(&g).replace("DIMENSIONS 4 3 3", "DIMENSIONS 4 3 1"), "the dataset is 2D"),
        (
            "legacy_negative.vtk",
            legacy_structured(&g).replace("DIMENSIONS 4 3 3", "DIMENSIONS 4 -3 3"),
            "at least 1 point",
        ),
        (
            "legacy_overflow.vtk",
            legacy_structured(&g)
                .replace("DIMENSIONS 4 3 3", "DIMENSIONS 4 3 99999999999999999999999999999999999999999"),
            "expected 3 integers after DIMENSIONS",
        ),
        (
            "legacy_mismatch.vtk",
            legacy_structured(&g).replace("DIMENSIONS 4 3 3", "DIMENSIONS 4 3 4"),
            "CELL_DATA has 12 tuples, but the file has 18 cells",
        ),
        (
            "legacy_truncated.vtk",
            legacy_structured(&grid(Kind::Rectilinear)).split("Z_COORDINATES").next().unwrap().to_string(),
            "expected X_COORDINATES, Y_COORDINATES and Z_COORDINATES",
        ),
        (
            "legacy_coordinates.vtk",
            legacy_structured(&grid(Kind::Rectilinear)).replace("Y_COORDINATES 3", "Y_COORDINATES 4"),
            "Y_COORDINATES has 4 values, but DIMENSIONS gives 3 points",
        ),
    ];
    for (name, contents, expected) in cases {
        let text = refused(d, name, &contents);
        assert!(text.contains(expected), "{name}: expected {expected:?} in: {text}");
    }
    // Every truncation of a structured file is refused or read, never a panic or a hang.
    for (name, contents) in [("t.vts", xml_structured(&g, true)), ("t.vtk", legacy_structured(&g))] {
        for n in (0..contents.len()).step_by(37) {
            let path = write(d, name, &contents[..n]);
            if let Err(e) = std::panic::catch_unwind(|| read(&path, &ReadOptions::default())).expect("no panic") {
                assert!(e.to_string().starts_with(&path.display().to_string()), "{e}");
            }
        }
    }
}
