//! Writers of the same two-tetrahedron mesh in every encoding, shared by the tests.
#![allow(dead_code)]

use base64::Engine;
use flate2::write::ZlibEncoder;
use std::io::Write;
use tetray::{Association, Mesh};

// Values exact in float32, so that float and double files give the same mesh.
pub const POINTS: [[f64; 3]; 5] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0]];
pub const TETS: [[u32; 4]; 2] = [[0, 1, 2, 3], [1, 2, 3, 4]];
pub const TEMPERATURE: [f64; 5] = [1.5, 2.5, -3.0, 4.25, 0.0];
pub const VELOCITY: [[f64; 3]; 5] =
    [[1.0, 2.0, 2.0], [0.0, 3.0, 4.0], [2.0, 3.0, 6.0], [1.0, 4.0, 8.0], [0.0, 0.0, 0.0]];
pub const PRESSURE: [f64; 2] = [10.0, 20.0];

pub fn check(mesh: &Mesh, label: &str) {
    assert_eq!(mesh.points(), &POINTS, "{label}");
    assert_eq!(mesh.tets(), &TETS, "{label}");
    let names: Vec<_> = mesh.fields().iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["temperature", "velocity", "velocity_x", "velocity_y", "velocity_z", "pressure"], "{label}");
    assert_eq!(mesh.field("temperature").unwrap().values, TEMPERATURE, "{label}");
    assert_eq!(mesh.field("velocity").unwrap().values, [3.0, 5.0, 7.0, 9.0, 0.0], "{label}");
    assert_eq!(mesh.field("velocity_z").unwrap().values, VELOCITY.map(|v| v[2]), "{label}");
    let pressure = mesh.field("pressure").unwrap();
    assert_eq!((pressure.association, pressure.values.as_slice()), (Association::Cell, &PRESSURE[..]), "{label}");
}

pub fn flat(v: &[[f64; 3]]) -> Vec<f64> {
    v.iter().flatten().copied().collect()
}

pub fn text(values: &[f64]) -> String {
    values.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(" ")
}

// ---- legacy VTK -------------------------------------------------------------------------------------

#[derive(Clone, Copy)]
pub enum Cells {
    Classic,
    V5,
}

pub fn legacy(binary: bool, cells: Cells, vectors_as_field: bool) -> Vec<u8> {
    let mut out = Vec::new();
    let line = |out: &mut Vec<u8>, s: &str| {
        out.extend_from_slice(s.as_bytes());
        out.push(b'\n');
    };
    let floats = |out: &mut Vec<u8>, v: &[f64]| {
        if binary {
            v.iter().for_each(|x| out.extend((*x as f32).to_be_bytes()));
            out.push(b'\n');
        } else {
            out.extend(text(v).as_bytes());
            out.push(b'\n');
        }
    };
    let doubles = |out: &mut Vec<u8>, v: &[f64]| {
        if binary {
            v.iter().for_each(|x| out.extend(x.to_be_bytes()));
            out.push(b'\n');
        } else {
            out.extend(text(v).as_bytes());
            out.push(b'\n');
        }
    };
    let ints = |out: &mut Vec<u8>, v: &[i64], wide: bool| {
        if binary {
            for &x in v {
                if wide {
                    out.extend(x.to_be_bytes());
                } else {
                    out.extend((x as i32).to_be_bytes());
                }
            }
            out.push(b'\n');
        } else {
            out.extend(v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join("\n").as_bytes());
            out.push(b'\n');
        }
    };
    line(&mut out, "# vtk DataFile Version 5.1");
    line(&mut out, "two tets");
    line(&mut out, if binary { "BINARY" } else { "ASCII" });
    line(&mut out, "DATASET UNSTRUCTURED_GRID");
    line(&mut out, "FIELD FieldData 2");
    line(&mut out, "TIME 1 1 double");
    doubles(&mut out, &[4.5]);
    line(&mut out, "CYCLE 1 1 int");
    ints(&mut out, &[7], false);
    line(&mut out, "POINTS 5 float");
    floats(&mut out, &flat(&POINTS));
    // VTK 9 writes information keys after an array, in ASCII even in BINARY files, ending at a blank line.
    line(&mut out, "METADATA");
    line(&mut out, "INFORMATION 1");
    line(&mut out, "NAME L2_NORM_RANGE LOCATION vtkDataArray");
    line(&mut out, "DATA 2 0 1.73205");
    line(&mut out, "");
    match cells {
        Cells::Classic => {
            line(&mut out, "CELLS 2 10");
            ints(&mut out, &[4, 0, 1, 2, 3, 4, 1, 2, 3, 4], false);
        }
        Cells::V5 => {
            line(&mut out, "CELLS 3 8");
            line(&mut out, "OFFSETS vtktypeint64");
            ints(&mut out, &[0, 4, 8], true);
            line(&mut out, "CONNECTIVITY vtktypeint64");
            ints(&mut out, &[0, 1, 2, 3, 1, 2, 3, 4], true);
        }
    }
    line(&mut out, "CELL_TYPES 2");
    ints(&mut out, &[10, 10], false);
    line(&mut out, "POINT_DATA 5");
    line(&mut out, "SCALARS temperature float 1");
    line(&mut out, "LOOKUP_TABLE default");
    floats(&mut out, &TEMPERATURE);
    line(&mut out, "NORMALS normals float");
    floats(&mut out, &[0.0; 15]);
    if vectors_as_field {
        line(&mut out, "FIELD FieldData 1");
        line(&mut out, "velocity 3 5 double");
        doubles(&mut out, &flat(&VELOCITY));
        line(&mut out, "METADATA");
        line(&mut out, "INFORMATION 0");
        line(&mut out, "");
    } else {
        line(&mut out, "VECTORS velocity float");
        floats(&mut out, &flat(&VELOCITY));
    }
    line(&mut out, "TEXTURE_COORDINATES tc 2 float");
    floats(&mut out, &[0.25; 10]);
    line(&mut out, "CELL_DATA 2");
    line(&mut out, "SCALARS pressure double");
    line(&mut out, "LOOKUP_TABLE default");
    doubles(&mut out, &PRESSURE);
    line(&mut out, "LOOKUP_TABLE my_table 2");
    if binary {
        out.extend([0u8, 0, 0, 255, 255, 255, 255, 255]);
        out.push(b'\n');
    } else {
        floats(&mut out, &[0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0]);
    }
    line(&mut out, "TENSORS stress float");
    floats(&mut out, &[1.0; 18]);
    out
}

// ---- VTU --------------------------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Format {
    Ascii,
    Binary,
    AppendedRaw,
    AppendedBase64,
}

#[derive(Clone, Copy, Debug)]
pub struct Vtu {
    pub format: Format,
    pub wide_header: bool,
    pub compressed: bool,
    /// With `compressed`: LZ4 blocks (vtkLZ4DataCompressor) instead of zlib.
    pub lz4: bool,
    pub big_endian: bool,
    pub doubles: bool,
}

struct Array {
    name: &'static str,
    ty: &'static str,
    components: usize,
    values: Vec<f64>,
}

impl Vtu {
    fn scalar(&self, ty: &str, v: f64) -> Vec<u8> {
        macro_rules! bytes {
            ($x:expr) => {
                if self.big_endian {
                    $x.to_be_bytes().to_vec()
                } else {
                    $x.to_le_bytes().to_vec()
                }
            };
        }
        match ty {
            "Float32" => bytes!(v as f32),
            "Float64" => bytes!(v),
            "Int32" => bytes!(v as i32),
            "Int64" => bytes!(v as i64),
            "UInt8" => vec![v as u8],
            _ => unreachable!("test writer type {ty}"),
        }
    }

    fn header_word(&self, v: usize) -> Vec<u8> {
        if self.wide_header {
            self.scalar("Int64", v as f64)
        } else {
            self.scalar("Int32", v as f64)
        }
    }

    /// An array's binary form: the size header and data, or the compression header and zlib blocks
    /// (blocks of 16 bytes, so that there are several and the last one is short). Returned as the
    /// header and the body, which base64 encodes apart when compressed, as VTK does.
    fn binary(&self, data: &[u8]) -> (Vec<u8>, Vec<u8>) {
        if !self.compressed {
            let mut all = self.header_word(data.len());
            all.extend(data);
            return (all, Vec::new());
        }
        let block = 16;
        let chunks: Vec<&[u8]> = data.chunks(block).collect();
        let mut header = self.header_word(chunks.len());
        header.extend(self.header_word(block));
        header.extend(self.header_word(if data.len() % block == 0 { 0 } else { data.len() % block }));
        let mut body = Vec::new();
        for chunk in &chunks {
            let compressed = if self.lz4 {
                lz4_flex::block::compress(chunk)
            } else {
                let mut encoder = ZlibEncoder::new(Vec::new(), flate2::Compression::default());
                encoder.write_all(chunk).unwrap();
                encoder.finish().unwrap()
            };
            header.extend(self.header_word(compressed.len()));
            body.extend(compressed);
        }
        (header, body)
    }

    pub fn write(&self) -> Vec<u8> {
        let real = if self.doubles { "Float64" } else { "Float32" };
        let arrays = |group: &str| -> Vec<Array> {
            match group {
                "PointData" => vec![
                    Array { name: "temperature", ty: real, components: 1, values: TEMPERATURE.to_vec() },
                    Array { name: "velocity", ty: "Float32", components: 3, values: flat(&VELOCITY) },
                ],
                "CellData" => vec![Array { name: "pressure", ty: "Float64", components: 1, values: PRESSURE.to_vec() }],
                "Points" => vec![Array { name: "Points", ty: real, components: 3, values: flat(&POINTS) }],
                _ => vec![
                    Array {
                        name: "connectivity",
                        ty: "Int64",
                        components: 1,
                        values: vec![0.0, 1.0, 2.0, 3.0, 1.0, 2.0, 3.0, 4.0],
                    },
                    Array { name: "offsets", ty: "Int32", components: 1, values: vec![4.0, 8.0] },
                    Array { name: "types", ty: "UInt8", components: 1, values: vec![10.0, 10.0] },
                ],
            }
        };
        let engine = base64::engine::general_purpose::STANDARD;
        let mut appended: Vec<u8> = Vec::new();
        let mut xml = String::new();
        let order = if self.big_endian { "BigEndian" } else { "LittleEndian" };
        let header = if self.wide_header { "UInt64" } else { "UInt32" };
        let compressor = match (self.compressed, self.lz4) {
            (false, _) => "",
            (true, false) => " compressor=\"vtkZLibDataCompressor\"",
            (true, true) => " compressor=\"vtkLZ4DataCompressor\"",
        };
        xml += &format!("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"{order}\" header_type=\"{header}\"{compressor}>\n");
        xml += "<UnstructuredGrid>\n<Piece NumberOfPoints=\"5\" NumberOfCells=\"2\">\n";
        for group in ["PointData", "CellData", "Points", "Cells"] {
            xml += &format!("<{group}>\n");
            for a in arrays(group) {
                let data: Vec<u8> = a.values.iter().flat_map(|&v| self.scalar(a.ty, v)).collect();
                let (format, content, offset) = match self.format {
                    Format::Ascii => ("ascii", text(&a.values), String::new()),
                    Format::Binary => {
                        let (h, b) = self.binary(&data);
                        (
                            "binary",
                            format!(
                                "{}{}",
                                engine.encode(h),
                                if b.is_empty() { String::new() } else { engine.encode(b) }
                            ),
                            String::new(),
                        )
                    }
                    Format::AppendedRaw => {
                        let offset = format!(" offset=\"{}\"", appended.len());
                        let (h, b) = self.binary(&data);
                        appended.extend(h);
                        appended.extend(b);
                        ("appended", String::new(), offset)
                    }
                    Format::AppendedBase64 => {
                        let offset = format!(" offset=\"{}\"", appended.len());
                        let (h, b) = self.binary(&data);
                        appended.extend(engine.encode(h).as_bytes());
                        if !b.is_empty() {
                            appended.extend(engine.encode(b).as_bytes());
                        }
                        ("appended", String::new(), offset)
                    }
                };
                xml += &format!(
                    "<DataArray type=\"{}\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"{format}\"{offset}>\n{content}\n</DataArray>\n",
                    a.ty, a.name, a.components
                );
            }
            xml += &format!("</{group}>\n");
        }
        xml += "</Piece>\n</UnstructuredGrid>\n";
        let mut out = xml.into_bytes();
        if matches!(self.format, Format::AppendedRaw | Format::AppendedBase64) {
            let encoding = if self.format == Format::AppendedRaw { "raw" } else { "base64" };
            out.extend(format!("<AppendedData encoding=\"{encoding}\">\n   _").as_bytes());
            out.extend(&appended);
            out.extend(b"\n</AppendedData>\n");
        }
        out.extend(b"</VTKFile>\n");
        out
    }
}

/// Every encoding of the two-tetrahedron mesh, with a label.
pub fn all_encodings() -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for binary in [false, true] {
        for cells in [Cells::Classic, Cells::V5] {
            for vectors_as_field in [false, true] {
                let label =
                    format!("legacy binary={binary} 5.x={} field={vectors_as_field}", matches!(cells, Cells::V5));
                out.push((label + ".vtk", legacy(binary, cells, vectors_as_field)));
            }
        }
    }
    for format in [Format::Ascii, Format::Binary, Format::AppendedRaw, Format::AppendedBase64] {
        for wide_header in [false, true] {
            for (compressed, lz4) in [(false, false), (true, false), (true, true)] {
                for big_endian in [false, true] {
                    for doubles in [false, true] {
                        if format == Format::Ascii && (wide_header || compressed || big_endian) {
                            continue;
                        }
                        let v = Vtu { format, wide_header, compressed, lz4, big_endian, doubles };
                        out.push((format!("{v:?}.vtu"), v.write()));
                    }
                }
            }
        }
    }
    for v4 in [false, true] {
        for (binary, big_endian) in [(false, false), (true, false), (true, true)] {
            out.push((format!("msh v4={v4} binary={binary} big_endian={big_endian}.msh"), msh(v4, binary, big_endian)));
        }
    }
    out
}

// ---- Gmsh MSH ---------------------------------------------------------------------------------------

/// The two-tet mesh as MSH 2.2 or 4.1, ASCII or binary: sparse node tags (10, 20, ...), a boundary
/// triangle (skipped by the reader), physical names, a comment, in 4.1 an `$Entities` section, and
/// the three views (temperature, velocity on nodes, pressure on the two tets), temperature given for
/// two time steps (the last wins).
pub fn msh(v4: bool, binary: bool, big_endian: bool) -> Vec<u8> {
    let mut out = Vec::new();
    let put = |out: &mut Vec<u8>, s: &str| out.extend_from_slice(s.as_bytes());
    macro_rules! b {
        ($x:expr) => {
            if big_endian {
                $x.to_be_bytes().to_vec()
            } else {
                $x.to_le_bytes().to_vec()
            }
        };
    }
    // A "size_t" in 4.1 and an "int" in 2.2, as binary bytes or as text.
    let tag = |out: &mut Vec<u8>, v: u64| {
        if !binary {
            out.extend(format!("{v} ").as_bytes());
        } else if v4 {
            out.extend(b!(v));
        } else {
            out.extend(b!(v as i32));
        }
    };
    let int = |out: &mut Vec<u8>, v: i32| {
        if binary {
            out.extend(b!(v));
        } else {
            out.extend(format!("{v} ").as_bytes());
        }
    };
    let double = |out: &mut Vec<u8>, v: f64| {
        if binary {
            out.extend(b!(v));
        } else {
            out.extend(format!("{v} ").as_bytes());
        }
    };
    // Binary sections hold no line breaks but the one before their `$End` line.
    let nl = |out: &mut Vec<u8>| {
        if !binary {
            out.push(b'\n')
        }
    };
    let end = |out: &mut Vec<u8>, section: &str| {
        if binary {
            out.push(b'\n');
        }
        out.extend(format!("$End{section}\n").as_bytes());
    };
    put(&mut out, &format!("$MeshFormat\n{} {} 8\n", if v4 { "4.1" } else { "2.2" }, binary as u8));
    if binary {
        out.extend(b!(1i32));
        out.push(b'\n');
    }
    put(&mut out, "$EndMeshFormat\n$PhysicalNames\n1\n3 1 \"solid\"\n$EndPhysicalNames\n");
    put(&mut out, "$Comments\nwritten by the tetray-io tests\n$EndComments\n");
    let node_tag = |i: usize| 10 * (i as u64 + 1);
    if v4 {
        // One volume with physical tag 1 bounded by surface 1; one surface.
        put(&mut out, "$Entities\n");
        for n in [0u64, 0, 1, 1] {
            tag(&mut out, n);
        }
        nl(&mut out);
        for (d, bounded) in [(2, false), (3, true)] {
            int(&mut out, 1);
            for v in [0.0, 0.0, 0.0, 1.0, 1.0, 1.0] {
                double(&mut out, v);
            }
            tag(&mut out, if d == 3 { 1 } else { 0 });
            if d == 3 {
                int(&mut out, 1);
            }
            tag(&mut out, bounded as u64);
            if bounded {
                int(&mut out, -1);
            }
            nl(&mut out);
        }
        end(&mut out, "Entities");
        put(&mut out, "$Nodes\n");
        for v in [1, 5, 10, 50] {
            tag(&mut out, v);
        }
        nl(&mut out);
        for v in [3, 1, 0] {
            int(&mut out, v);
        }
        tag(&mut out, 5);
        nl(&mut out);
        for i in 0..5 {
            tag(&mut out, node_tag(i));
            nl(&mut out);
        }
        for p in POINTS {
            p.iter().for_each(|&x| double(&mut out, x));
            nl(&mut out);
        }
        end(&mut out, "Nodes");
        put(&mut out, "$Elements\n");
        for v in [2, 3, 1, 3] {
            tag(&mut out, v);
        }
        nl(&mut out);
        for v in [2, 1, 2] {
            int(&mut out, v);
        }
        tag(&mut out, 1);
        nl(&mut out);
        [3u64, 10, 20, 30].iter().for_each(|&v| tag(&mut out, v));
        nl(&mut out);
        for v in [3, 1, 4] {
            int(&mut out, v);
        }
        tag(&mut out, 2);
        nl(&mut out);
        for (e, t) in TETS.iter().enumerate() {
            tag(&mut out, e as u64 + 1);
            t.iter().for_each(|&v| tag(&mut out, node_tag(v as usize)));
            nl(&mut out);
        }
        end(&mut out, "Elements");
    } else {
        put(&mut out, "$Nodes\n5\n");
        for (i, p) in POINTS.iter().enumerate() {
            tag(&mut out, node_tag(i));
            p.iter().for_each(|&x| double(&mut out, x));
            nl(&mut out);
        }
        end(&mut out, "Nodes");
        put(&mut out, "$Elements\n3\n");
        let element = |out: &mut Vec<u8>, number: i32, ty: i32, nodes: &[u64]| {
            if binary {
                // A block of one element with 2 tags.
                for v in [ty, 1, 2] {
                    out.extend(b!(v));
                }
            }
            int(out, number);
            if !binary {
                int(out, ty);
                int(out, 2);
            }
            int(out, 1);
            int(out, 1);
            nodes.iter().for_each(|&v| tag(out, v));
            if !binary {
                out.push(b'\n');
            }
        };
        element(&mut out, 3, 2, &[10, 20, 30]);
        for (e, t) in TETS.iter().enumerate() {
            element(&mut out, e as i32 + 1, 4, &t.map(|v| node_tag(v as usize)));
        }
        end(&mut out, "Elements");
    }
    let view = |out: &mut Vec<u8>, section: &str, name: &str, step: i32, comps: usize, entries: &[(u64, Vec<f64>)]| {
        put(
            out,
            &format!("${section}\n1\n\"{name}\"\n1\n{}\n3\n{step}\n{comps}\n{}\n", step as f64 * 0.5, entries.len()),
        );
        for (t, values) in entries {
            if binary {
                out.extend(b!(*t as i32));
            } else {
                out.extend(format!("{t} ").as_bytes());
            }
            values.iter().for_each(|&v| double(out, v));
            if !binary {
                out.push(b'\n');
            }
        }
        if binary {
            out.push(b'\n');
        }
        put(out, &format!("$End{section}\n"));
    };
    let temperature = |scale: f64| (0..5).map(|i| (node_tag(i), vec![TEMPERATURE[i] * scale])).collect::<Vec<_>>();
    view(&mut out, "NodeData", "temperature", 0, 1, &temperature(7.0));
    view(&mut out, "NodeData", "temperature", 1, 1, &temperature(1.0));
    let velocity: Vec<(u64, Vec<f64>)> = (0..5).map(|i| (node_tag(i), VELOCITY[i].to_vec())).collect();
    view(&mut out, "NodeData", "velocity", 0, 3, &velocity);
    view(&mut out, "ElementData", "pressure", 0, 1, &[(1, vec![PRESSURE[0]]), (2, vec![PRESSURE[1]])]);
    out
}

// ---- TetGen -----------------------------------------------------------------------------------------

/// The two-tet mesh as a TetGen pair, 1-based, the temperature as a point attribute, the pressure as the
/// region attribute, with comments.
pub fn tetgen() -> (Vec<u8>, Vec<u8>) {
    let mut node = String::from("# Node count, 3 dim, 1 attribute, 1 boundary marker\n5 3 1 1\n");
    for (i, (p, t)) in POINTS.iter().zip(TEMPERATURE).enumerate() {
        node += &format!("{} {} {} {} {t} {}\n", i + 1, p[0], p[1], p[2], i % 2);
    }
    let mut ele = String::from("2 4 1\n");
    for (i, (t, p)) in TETS.iter().zip(PRESSURE).enumerate() {
        ele += &format!("  {}  {} {} {} {}  {p} # tet\n", i + 1, t[0] + 1, t[1] + 1, t[2] + 1, t[3] + 1);
    }
    (node.into_bytes(), ele.into_bytes())
}
