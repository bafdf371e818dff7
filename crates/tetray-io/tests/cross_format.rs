//! One mixed mesh (hexahedra, a voxel, wedges, pyramids, tetrahedra and collapsed hexahedra filling a box)
//! written by this test in every format the readers know: legacy VTK ASCII (classic cells) and BINARY (5.x
//! cells), VTU ascii, base64 + zlib, appended raw + LZ4 and appended base64, Gmsh MSH 2.2 and 4.1, ASCII
//! and binary, and, from the engine's split, TetGen and OFF. Every file must read back as the same
//! tetrahedral mesh and render the same image, bit for bit.

use base64::Engine;
use flate2::write::ZlibEncoder;
use std::io::Write;
use std::path::Path;
use tetray::camera::{Camera, Orbit};
use tetray::cells::{split_hexahedron, tetrahedralize, vtk};
use tetray::frame::ImageSize;
use tetray::{Mesh, RenderSettings, Scene};

/// Cells in VTK form, with a point field `s` and a cell field `c`, all values exact in float32.
struct Spec {
    points: Vec<[f64; 3]>,
    types: Vec<u8>,
    cells: Vec<Vec<u32>>,
    s: Vec<f64>,
    c: Vec<f64>,
}

fn spec() -> Spec {
    let [nx, ny, nz] = [3usize, 2, 2];
    let id = |i: usize, j: usize, k: usize| (i + (nx + 1) * (j + (ny + 1) * k)) as u32;
    let mut points = Vec::new();
    for k in 0..=nz {
        for j in 0..=ny {
            for i in 0..=nx {
                points.push([i as f64, j as f64, k as f64]);
            }
        }
    }
    let (mut types, mut cells) = (Vec::new(), Vec::new());
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let corner = |d: usize| id(i + (d & 1), j + ((d >> 1) & 1), k + (d >> 2));
                let hex = [0, 1, 3, 2, 4, 5, 7, 6].map(corner);
                let p = |x: usize, y: usize, z: usize| corner(x + 2 * y + 4 * z);
                let mut push = |t: u8, v: &[u32]| {
                    types.push(t);
                    cells.push(v.to_vec());
                };
                match (i, j, k) {
                    // A column of wedges (one pair of them collapsed hexahedra) at i = 1.
                    (1, _, 0) => {
                        push(vtk::WEDGE, &[p(0, 0, 0), p(1, 1, 0), p(1, 0, 0), p(0, 0, 1), p(1, 1, 1), p(1, 0, 1)]);
                        push(vtk::WEDGE, &[p(0, 0, 0), p(0, 1, 0), p(1, 1, 0), p(0, 0, 1), p(0, 1, 1), p(1, 1, 1)]);
                    }
                    (1, _, _) => {
                        let (a, b, cc, d) = (p(0, 0, 0), p(1, 0, 0), p(1, 1, 0), p(0, 1, 0));
                        let (e, f, g, h) = (p(0, 0, 1), p(1, 0, 1), p(1, 1, 1), p(0, 1, 1));
                        push(vtk::HEXAHEDRON, &[a, b, cc, cc, e, f, g, g]);
                        push(vtk::HEXAHEDRON, &[a, cc, d, d, e, g, h, h]);
                    }
                    (0, 0, 0) => push(vtk::VOXEL, &(0..8).map(corner).collect::<Vec<_>>()),
                    (2, 1, _) => {
                        let centre = points.len() as u32;
                        points.push([i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5]);
                        for f in [[0, 4, 7, 3], [1, 2, 6, 5], [0, 1, 5, 4], [3, 7, 6, 2], [0, 3, 2, 1], [4, 5, 6, 7]] {
                            push(vtk::PYRAMID, &[hex[f[3]], hex[f[2]], hex[f[1]], hex[f[0]], centre]);
                        }
                    }
                    (0, 1, 1) => {
                        for t in split_hexahedron(hex) {
                            push(vtk::TETRA, &t);
                        }
                    }
                    _ => push(vtk::HEXAHEDRON, &hex),
                }
            }
        }
    }
    let s = points.iter().map(|p| 0.25 * p[0] + 0.5 * p[1] + 0.125 * p[2]).collect();
    let c = (0..types.len()).map(|i| i as f64).collect();
    Spec { points, types, cells, s, c }
}

impl Spec {
    fn offsets(&self) -> Vec<usize> {
        let mut o = vec![0];
        for c in &self.cells {
            o.push(o.last().unwrap() + c.len());
        }
        o
    }
    fn connectivity(&self) -> Vec<u32> {
        self.cells.iter().flatten().copied().collect()
    }
    fn lines(values: impl IntoIterator<Item = String>) -> String {
        values.into_iter().collect::<Vec<_>>().join("\n") + "\n"
    }
}

// ---- legacy VTK -------------------------------------------------------------------------------------

fn legacy_ascii(m: &Spec) -> Vec<u8> {
    let mut t = String::from("# vtk DataFile Version 3.0\nmixed\nASCII\nDATASET UNSTRUCTURED_GRID\n");
    t += &format!("POINTS {} double\n", m.points.len());
    t += &Spec::lines(m.points.iter().map(|p| format!("{} {} {}", p[0], p[1], p[2])));
    let size: usize = m.cells.iter().map(|c| c.len() + 1).sum();
    t += &format!("CELLS {} {size}\n", m.cells.len());
    t += &Spec::lines(
        m.cells
            .iter()
            .map(|c| format!("{} {}", c.len(), c.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(" "))),
    );
    t += &format!("CELL_TYPES {}\n", m.types.len());
    t += &Spec::lines(m.types.iter().map(|v| v.to_string()));
    t += &format!("POINT_DATA {}\nSCALARS s double 1\nLOOKUP_TABLE default\n", m.points.len());
    t += &Spec::lines(m.s.iter().map(|v| v.to_string()));
    t += &format!("CELL_DATA {}\nSCALARS c double\nLOOKUP_TABLE default\n", m.types.len());
    t += &Spec::lines(m.c.iter().map(|v| v.to_string()));
    t.into_bytes()
}

fn legacy_binary(m: &Spec) -> Vec<u8> {
    let mut b = b"# vtk DataFile Version 5.1\nmixed\nBINARY\nDATASET UNSTRUCTURED_GRID\n".to_vec();
    b.extend(format!("POINTS {} float\n", m.points.len()).as_bytes());
    m.points.iter().flatten().for_each(|&x| b.extend((x as f32).to_be_bytes()));
    let (offsets, connectivity) = (m.offsets(), m.connectivity());
    b.extend(format!("\nCELLS {} {}\nOFFSETS vtktypeint64\n", offsets.len(), connectivity.len()).as_bytes());
    offsets.iter().for_each(|&o| b.extend((o as i64).to_be_bytes()));
    b.extend(b"\nCONNECTIVITY vtktypeint64\n");
    connectivity.iter().for_each(|&v| b.extend((v as i64).to_be_bytes()));
    b.extend(format!("\nCELL_TYPES {}\n", m.types.len()).as_bytes());
    m.types.iter().for_each(|&t| b.extend((t as i32).to_be_bytes()));
    b.extend(format!("\nPOINT_DATA {}\nSCALARS s float 1\nLOOKUP_TABLE default\n", m.points.len()).as_bytes());
    m.s.iter().for_each(|&x| b.extend((x as f32).to_be_bytes()));
    b.extend(format!("\nCELL_DATA {}\nSCALARS c double 1\nLOOKUP_TABLE default\n", m.types.len()).as_bytes());
    m.c.iter().for_each(|&x| b.extend(x.to_be_bytes()));
    b.push(b'\n');
    b
}

// ---- VTU --------------------------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq)]
enum Vtu {
    Ascii,
    Base64Zlib,
    AppendedRawLz4,
    AppendedBase64,
}

fn vtu(m: &Spec, how: Vtu) -> Vec<u8> {
    let engine = base64::engine::general_purpose::STANDARD;
    let compressor = match how {
        Vtu::Base64Zlib => " compressor=\"vtkZLibDataCompressor\"",
        Vtu::AppendedRawLz4 => " compressor=\"vtkLZ4DataCompressor\"",
        _ => "",
    };
    // Data with its size header, or compressed in blocks of 64 bytes with the compression header.
    let pack = |data: Vec<u8>| -> (Vec<u8>, Vec<u8>) {
        let word = |v: usize| (v as u32).to_le_bytes();
        if compressor.is_empty() {
            return ([&word(data.len())[..], &data].concat(), Vec::new());
        }
        let chunks: Vec<&[u8]> = data.chunks(64).collect();
        let mut header = [word(chunks.len()), word(64), word(data.len() % 64)].concat();
        let mut body = Vec::new();
        for chunk in chunks {
            let block = if how == Vtu::AppendedRawLz4 {
                lz4_flex::block::compress(chunk)
            } else {
                let mut z = ZlibEncoder::new(Vec::new(), flate2::Compression::default());
                z.write_all(chunk).unwrap();
                z.finish().unwrap()
            };
            header.extend(word(block.len()));
            body.extend(block);
        }
        (header, body)
    };
    let mut appended = Vec::new();
    let mut array = |name: &str, ty: &str, components: usize, values: Vec<f64>| -> String {
        let bytes: Vec<u8> = match ty {
            "Float64" => values.iter().flat_map(|v| v.to_le_bytes()).collect(),
            "Float32" => values.iter().flat_map(|&v| (v as f32).to_le_bytes()).collect(),
            "Int64" => values.iter().flat_map(|&v| (v as i64).to_le_bytes()).collect(),
            _ => values.iter().map(|&v| v as u8).collect(),
        };
        let head = format!("<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{components}\"");
        match how {
            Vtu::Ascii => format!(
                "{head} format=\"ascii\">{}</DataArray>\n",
                values.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(" ")
            ),
            Vtu::Base64Zlib => {
                let (h, b) = pack(bytes);
                format!("{head} format=\"binary\">{}{}</DataArray>\n", engine.encode(h), engine.encode(b))
            }
            Vtu::AppendedRawLz4 | Vtu::AppendedBase64 => {
                let offset = appended.len();
                let (h, b) = pack(bytes);
                if how == Vtu::AppendedBase64 {
                    appended.extend(engine.encode([h, b].concat()).as_bytes());
                } else {
                    appended.extend(h);
                    appended.extend(b);
                }
                format!("{head} format=\"appended\" offset=\"{offset}\"/>\n")
            }
        }
    };
    let mut x = format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt32\"{compressor}>\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n",
        m.points.len(),
        m.types.len()
    );
    x += "<PointData>\n";
    x += &array("s", "Float32", 1, m.s.clone());
    x += "</PointData>\n<CellData>\n";
    x += &array("c", "Float64", 1, m.c.clone());
    x += "</CellData>\n<Points>\n";
    x += &array("Points", "Float64", 3, m.points.iter().flatten().copied().collect());
    x += "</Points>\n<Cells>\n";
    x += &array("connectivity", "Int64", 1, m.connectivity().iter().map(|&v| v as f64).collect());
    x += &array("offsets", "Int64", 1, m.offsets()[1..].iter().map(|&v| v as f64).collect());
    x += &array("types", "UInt8", 1, m.types.iter().map(|&v| v as f64).collect());
    x += "</Cells>\n</Piece>\n</UnstructuredGrid>\n";
    let mut out = x.into_bytes();
    if matches!(how, Vtu::AppendedRawLz4 | Vtu::AppendedBase64) {
        let encoding = if how == Vtu::AppendedBase64 { "base64" } else { "raw" };
        out.extend(format!("<AppendedData encoding=\"{encoding}\">\n_").as_bytes());
        out.extend(appended);
        out.extend(b"\n</AppendedData>\n");
    }
    out.extend(b"</VTKFile>\n");
    out
}

// ---- Gmsh MSH ---------------------------------------------------------------------------------------

/// A cell as a Gmsh element: its type and nodes in Gmsh's order.
fn gmsh_element(t: u8, v: &[u32]) -> (i32, Vec<u32>) {
    match t {
        vtk::TETRA => (4, v.to_vec()),
        vtk::HEXAHEDRON => (5, v.to_vec()),
        vtk::VOXEL => (5, [0, 1, 3, 2, 4, 5, 7, 6].iter().map(|&k| v[k]).collect()),
        // Gmsh's prism faces the other way from VTK's wedge.
        vtk::WEDGE => (6, [0, 2, 1, 3, 5, 4].iter().map(|&k| v[k]).collect()),
        vtk::PYRAMID => (7, v.to_vec()),
        _ => unreachable!("cell type {t}"),
    }
}

fn msh(m: &Spec, v4: bool, binary: bool) -> Vec<u8> {
    let mut out = format!("$MeshFormat\n{} {} 8\n", if v4 { "4.1" } else { "2.2" }, binary as u8).into_bytes();
    if binary {
        out.extend(1i32.to_le_bytes());
        out.push(b'\n');
    }
    out.extend(b"$EndMeshFormat\n");
    // Node tags are sparse but in the points' order: 7, 10, 13, ...
    let node_tag = |i: u32| 3 * i as u64 + 7;
    let tag = |out: &mut Vec<u8>, v: u64, newline: bool| {
        if binary {
            if v4 {
                out.extend(v.to_le_bytes());
            } else {
                out.extend((v as i32).to_le_bytes());
            }
        } else {
            out.extend(format!("{v}{}", if newline { "\n" } else { " " }).as_bytes());
        }
    };
    let int = |out: &mut Vec<u8>, v: i32| {
        if binary {
            out.extend(v.to_le_bytes());
        } else {
            out.extend(format!("{v} ").as_bytes());
        }
    };
    let double = |out: &mut Vec<u8>, v: f64| {
        if binary {
            out.extend(v.to_le_bytes());
        } else {
            out.extend(format!("{v} ").as_bytes());
        }
    };
    let nl = |out: &mut Vec<u8>| {
        if !binary {
            out.push(b'\n');
        }
    };
    let end = |out: &mut Vec<u8>, section: &str| {
        if binary {
            out.push(b'\n');
        }
        out.extend(format!("$End{section}\n").as_bytes());
    };
    let n = m.points.len() as u64;
    let elements: Vec<(i32, Vec<u32>)> = m.types.iter().zip(&m.cells).map(|(&t, v)| gmsh_element(t, v)).collect();
    out.extend(b"$Nodes\n");
    if v4 {
        for v in [1, n, node_tag(0), node_tag(n as u32 - 1)] {
            tag(&mut out, v, false);
        }
        nl(&mut out);
        [3, 1, 0].iter().for_each(|&v| int(&mut out, v));
        tag(&mut out, n, true);
        (0..n as u32).for_each(|i| tag(&mut out, node_tag(i), true));
        for p in &m.points {
            p.iter().for_each(|&x| double(&mut out, x));
            nl(&mut out);
        }
    } else {
        out.extend(format!("{n}\n").as_bytes());
        for (i, p) in m.points.iter().enumerate() {
            tag(&mut out, node_tag(i as u32), false);
            p.iter().for_each(|&x| double(&mut out, x));
            nl(&mut out);
        }
    }
    end(&mut out, "Nodes");
    out.extend(b"$Elements\n");
    if v4 {
        // One block per element type, elements in the cells' order within it: so keep the cells' order
        // by giving each run of one type its own block.
        let mut runs: Vec<(i32, Vec<usize>)> = Vec::new();
        for (e, (t, _)) in elements.iter().enumerate() {
            match runs.last_mut() {
                Some((rt, list)) if rt == t => list.push(e),
                _ => runs.push((*t, vec![e])),
            }
        }
        for v in [runs.len() as u64, elements.len() as u64, 1, elements.len() as u64] {
            tag(&mut out, v, false);
        }
        nl(&mut out);
        for (t, list) in &runs {
            [3, 1, *t].iter().for_each(|&v| int(&mut out, v));
            tag(&mut out, list.len() as u64, true);
            for &e in list {
                tag(&mut out, e as u64 + 1, false);
                elements[e].1.iter().for_each(|&v| tag(&mut out, node_tag(v), false));
                nl(&mut out);
            }
        }
    } else {
        out.extend(format!("{}\n", elements.len()).as_bytes());
        for (e, (t, nodes)) in elements.iter().enumerate() {
            if binary {
                [*t, 1, 2].iter().for_each(|&v| out.extend(v.to_le_bytes()));
                int(&mut out, e as i32 + 1);
            } else {
                out.extend(format!("{} {t} 2 ", e + 1).as_bytes());
            }
            int(&mut out, 1);
            int(&mut out, 1);
            nodes.iter().for_each(|&v| tag(&mut out, node_tag(v), false));
            nl(&mut out);
        }
    }
    end(&mut out, "Elements");
    for (section, name, values, tag_of) in [
        ("NodeData", "s", &m.s, &(|i: usize| node_tag(i as u32)) as &dyn Fn(usize) -> u64),
        ("ElementData", "c", &m.c, &|i: usize| i as u64 + 1),
    ] {
        out.extend(format!("${section}\n1\n\"{name}\"\n1\n0.0\n3\n0\n1\n{}\n", values.len()).as_bytes());
        for (i, &v) in values.iter().enumerate() {
            if binary {
                out.extend((tag_of(i) as i32).to_le_bytes());
                out.extend(v.to_le_bytes());
            } else {
                out.extend(format!("{} {v}\n", tag_of(i)).as_bytes());
            }
        }
        end(&mut out, section);
    }
    out
}

// ---- TetGen and OFF, from the engine's split ----------------------------------------------------------

fn tetgen(m: &Spec) -> (Vec<u8>, Vec<u8>) {
    let split = tetrahedralize(&m.types, &m.offsets(), &m.connectivity()).unwrap();
    let mut node = format!("{} 3 1 0\n", m.points.len());
    for (i, (p, s)) in m.points.iter().zip(&m.s).enumerate() {
        node += &format!("{} {} {} {} {s}\n", i + 1, p[0], p[1], p[2]);
    }
    let mut ele = format!("{} 4 1\n", split.tets.len());
    for (i, (t, &cell)) in split.tets.iter().zip(&split.cell_of_tet).enumerate() {
        ele += &format!("{} {} {} {} {} {}\n", i + 1, t[0] + 1, t[1] + 1, t[2] + 1, t[3] + 1, m.c[cell as usize]);
    }
    (node.into_bytes(), ele.into_bytes())
}

fn off(m: &Spec) -> Vec<u8> {
    let split = tetrahedralize(&m.types, &m.offsets(), &m.connectivity()).unwrap();
    let mut t = format!("{}\n{}\n", m.points.len(), split.tets.len());
    for (p, s) in m.points.iter().zip(&m.s) {
        t += &format!("{} {} {} {s}\n", p[0], p[1], p[2]);
    }
    for v in &split.tets {
        t += &format!("{} {} {} {}\n", v[0], v[1], v[2], v[3]);
    }
    t.into_bytes()
}

fn render(mesh: &Mesh, field: &str) -> Vec<[u32; 4]> {
    let scene = Scene::new(mesh.clone()).unwrap();
    let camera =
        Camera::orbit(&scene.mesh.bounds(), &Orbit { azimuth_deg: 35.0, elevation_deg: 25.0, ..Orbit::default() })
            .unwrap();
    let mut settings = RenderSettings::new(camera, ImageSize { width: 48, height: 40 });
    settings.field = Some(field.to_string());
    settings.options.early_termination = None;
    let rendered = scene.render(&settings, Default::default()).unwrap();
    assert_eq!(rendered.stats.rays.failed_rays, 0);
    rendered.image.pixels.iter().map(|p| p.map(f32::to_bits)).collect()
}

#[test]
fn every_format_reads_the_same_mesh_and_renders_the_same_image() {
    let m = spec();
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, bytes: &[u8]| {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        path
    };
    let (node, ele) = tetgen(&m);
    write("mixed.node", &node);
    // (file, point field, cell field) for each format.
    let files = [
        (write("legacy_ascii.vtk", &legacy_ascii(&m)), "s", Some("c")),
        (write("legacy_binary.vtk", &legacy_binary(&m)), "s", Some("c")),
        (write("ascii.vtu", &vtu(&m, Vtu::Ascii)), "s", Some("c")),
        (write("base64_zlib.vtu", &vtu(&m, Vtu::Base64Zlib)), "s", Some("c")),
        (write("appended_raw_lz4.vtu", &vtu(&m, Vtu::AppendedRawLz4)), "s", Some("c")),
        (write("appended_base64.vtu", &vtu(&m, Vtu::AppendedBase64)), "s", Some("c")),
        (write("v22_ascii.msh", &msh(&m, false, false)), "s", Some("c")),
        (write("v22_binary.msh", &msh(&m, false, true)), "s", Some("c")),
        (write("v41_ascii.msh", &msh(&m, true, false)), "s", Some("c")),
        (write("v41_binary.msh", &msh(&m, true, true)), "s", Some("c")),
        (write("mixed.ele", &ele), "attribute_1", Some("region")),
        (write("mixed.off", &off(&m)), "scalar", None),
    ];
    // The first format's mesh, point-field image and cell-field image.
    type Reference = (Mesh, Vec<[u32; 4]>, Vec<[u32; 4]>);
    let mut reference: Option<Reference> = None;
    for (path, point_field, cell_field) in &files {
        let label = path.file_name().unwrap().to_string_lossy().into_owned();
        let mesh = tetray_io::read(Path::new(path), &Default::default()).unwrap_or_else(|e| panic!("{e}"));
        let point_image = render(&mesh, point_field);
        let cell_image = cell_field.map(|c| render(&mesh, c));
        match &reference {
            None => {
                assert!(point_image.iter().filter(|p| p[3] != 0).count() > 300, "{label}: the mesh is in view");
                reference = Some((mesh, point_image, cell_image.expect("the first format has cell data")));
            }
            Some((first, first_points, first_cells)) => {
                assert_eq!(mesh.points(), first.points(), "{label}: points");
                assert_eq!(mesh.tets(), first.tets(), "{label}: tets");
                assert_eq!(mesh.field(point_field).unwrap().values, first.field("s").unwrap().values, "{label}");
                assert!(&point_image == first_points, "{label}: the point-field image differs");
                if let Some(cell_image) = cell_image {
                    assert_eq!(mesh.field(cell_field.unwrap()).unwrap().values, first.field("c").unwrap().values);
                    assert!(&cell_image == first_cells, "{label}: the cell-field image differs");
                }
            }
        }
    }
    let (mesh, ..) = reference.unwrap();
    let volume: f64 = (0..mesh.tets().len()).map(|c| mesh.signed_volume6(c) / 6.0).sum();
    assert!((volume - 12.0).abs() < 1e-12, "the mixed box has volume {volume}");
    let topology = tetray::topology::Topology::build(&mesh).unwrap();
    assert_eq!(topology.boundary_faces().len(), 2 * 2 * (3 * 2 + 2 * 2 + 3 * 2));
}
