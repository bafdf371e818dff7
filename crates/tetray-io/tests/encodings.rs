//! The same two-tetrahedron mesh written in every encoding the readers support must read back as the
//! same mesh: legacy VTK ASCII and BINARY, classic and 5.x cells; VTU ascii, base64 binary, appended raw
//! and appended base64, each plain, zlib- and LZ4-compressed, with UInt32 and UInt64 headers, in both
//! byte orders; Gmsh MSH 2.2 and 4.1, ASCII and binary in both byte orders; TetGen; OFF. NaN field values
//! pass through every reader.

mod common;

use common::*;
use tetray_io::{msh, off, tetgen, vtk_legacy, vtu};

#[test]
fn legacy_encodings_agree() {
    for binary in [false, true] {
        for cells in [Cells::Classic, Cells::V5] {
            for vectors_as_field in [false, true] {
                let label =
                    format!("legacy binary={binary} 5.x={} field={vectors_as_field}", matches!(cells, Cells::V5));
                let bytes = legacy(binary, cells, vectors_as_field);
                let mesh = vtk_legacy::read_bytes(&bytes, "two.vtk").unwrap_or_else(|e| panic!("{label}: {e}"));
                check(&mesh, &label);
            }
        }
    }
}

#[test]
fn vtu_encodings_agree() {
    let encodings: Vec<_> = all_encodings().into_iter().filter(|(label, _)| label.ends_with(".vtu")).collect();
    assert_eq!(encodings.len(), 2 + 3 * 24);
    for (label, bytes) in encodings {
        let mesh = vtu::read_bytes(&bytes, "two.vtu").unwrap_or_else(|e| panic!("{label}: {e}"));
        check(&mesh, &label);
    }
}

#[test]
fn raw_appended_data_may_hold_bytes_that_are_not_xml() {
    // `<`, `&`, `]]>` and invalid UTF-8 inside the raw section must not confuse the reader.
    let v = Vtu {
        format: Format::AppendedRaw,
        wide_header: false,
        compressed: false,
        lz4: false,
        big_endian: false,
        doubles: true,
    };
    let mut bytes = v.write();
    let tag = bytes.windows(13).position(|w| w == b"<AppendedData").unwrap();
    let start = tag + bytes[tag..].iter().position(|&b| b == b'_').unwrap() + 1;
    // The first array is `temperature` (Float64): a 4-byte header, then 5 values; replace the last one.
    let tricky = [b'<', b'&', b']', b']', b'>', b'<', 0xFF, 0x3F];
    bytes[start + 4 + 32..start + 4 + 40].copy_from_slice(&tricky);
    let mesh = vtu::read_bytes(&bytes, "two.vtu").unwrap();
    assert_eq!(mesh.field("temperature").unwrap().values[4], f64::from_le_bytes(tricky));
    assert!(std::str::from_utf8(&bytes).is_err());
    let mut compressed = Vtu { compressed: true, ..v }.write();
    check(&vtu::read_bytes(&compressed, "two.vtu").unwrap(), "compressed raw");
    compressed.truncate(compressed.len() - 40);
    let e = vtu::read_bytes(&compressed, "two.vtu").unwrap_err();
    assert!(e.to_string().starts_with("two.vtu: byte "), "{e}");
}

#[test]
fn off_matches_the_geometry() {
    let mut text = String::from("5\n2\n");
    for (p, s) in POINTS.iter().zip(TEMPERATURE) {
        text += &format!("{} {} {} {s}\n", p[0], p[1], p[2]);
    }
    for t in TETS {
        text += &format!("{} {} {} {}\n", t[0], t[1], t[2], t[3]);
    }
    let mesh = off::read_bytes(text.as_bytes(), "two.off").unwrap();
    assert_eq!((mesh.points(), mesh.tets()), (&POINTS[..], &TETS[..]));
    assert_eq!(mesh.field("scalar").unwrap().values, TEMPERATURE);
}

#[test]
fn read_dispatches_by_magic_and_extension() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, bytes: &[u8]| {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        path
    };
    let options = tetray_io::ReadOptions::default();
    // Magic bytes win over a misleading extension.
    let vtk = write("legacy.dat", &legacy(true, Cells::Classic, false));
    check(&tetray_io::read(&vtk, &options).unwrap(), "legacy by magic");
    let v = Vtu {
        format: Format::Binary,
        wide_header: false,
        compressed: true,
        lz4: false,
        big_endian: false,
        doubles: false,
    };
    let xml = write("grid.xml", &v.write());
    check(&tetray_io::read(&xml, &options).unwrap(), "vtu by magic");
    let off = write("mesh.OFF", b"4\n1\n0 0 0 1\n1 0 0 1\n0 1 0 1\n0 0 1 1\n0 1 2 3\n");
    assert_eq!(tetray_io::read(&off, &options).unwrap().tets().len(), 1);
    let unknown = write("mesh.unknown", b"hello");
    let e = tetray_io::read(&unknown, &options).unwrap_err();
    assert!(e.message.contains("unrecognised file format"), "{e}");
    let with_q = tetray_io::ReadOptions { q_file: Some(dir.path().join("x.q")) };
    let e = tetray_io::read(&vtk, &with_q).unwrap_err();
    assert!(e.message.contains("not a PLOT3D grid"), "{e}");
    let m = write("mesh.dat", &msh(true, true, false));
    let (mesh, report) = tetray_io::read_with_report(&m, &options).unwrap();
    check(&mesh, "msh by magic");
    assert_eq!(report.format, Some(tetray_io::Format::Msh));
    let (node, ele) = tetgen();
    write("pair.node", &node);
    let ele_path = write("pair.ele", &ele);
    for path in [ele_path.clone(), dir.path().join("pair.node")] {
        let (mesh, report) = tetray_io::read_with_report(&path, &options).unwrap();
        assert_eq!((mesh.points(), mesh.tets()), (&POINTS[..], &TETS[..]));
        assert_eq!(report.format, Some(tetray_io::Format::TetGen));
    }
    let lonely = write("lonely.ele", &ele);
    let e = tetray_io::read(&lonely, &options).unwrap_err();
    assert!(e.message.contains("a TetGen .ele file is read with its sibling"), "{e}");
    assert!(e.file.ends_with("lonely.node"), "{e}");
    let missing = dir.path().join("missing.vtk");
    let e = tetray_io::read(&missing, &options).unwrap_err();
    assert!(e.to_string().starts_with(&format!("{}: cannot read the file", missing.display())), "{e}");
}

#[test]
fn msh_encodings_agree() {
    for v4 in [false, true] {
        for (binary, big_endian) in [(false, false), (true, false), (true, true)] {
            let label = format!("msh v4={v4} binary={binary} big_endian={big_endian}");
            let (mesh, report) = msh::read_bytes_with_report(&msh(v4, binary, big_endian), "two.msh")
                .unwrap_or_else(|e| panic!("{label}: {e}"));
            check(&mesh, &label);
            let counts: Vec<(&str, usize)> = report.cell_counts.iter().map(|(n, c)| (n.as_str(), *c)).collect();
            assert_eq!(counts, [("3-node triangle", 1), ("4-node tetrahedron", 2)], "{label}");
            assert!(
                report.warnings.iter().any(|w| w.contains("view 'temperature' has 2 time steps; the last in the file (step 1, time 0.5)")),
                "{label}: {:?}",
                report.warnings
            );
            assert!(
                report.warnings.iter().any(|w| w.contains("'pressure' gives values for 2 of 3 elements")),
                "{label}"
            );
        }
    }
}

#[test]
fn tetgen_matches_the_mesh() {
    let (node, ele) = tetgen();
    let (mesh, report) = tetgen::read_bytes_with_report(&node, "two.node", &ele, "two.ele").unwrap();
    assert_eq!((mesh.points(), mesh.tets()), (&POINTS[..], &TETS[..]));
    assert_eq!(mesh.field("attribute_1").unwrap().values, TEMPERATURE);
    assert_eq!(mesh.field("region").unwrap().values, PRESSURE);
    assert!(report.warnings.is_empty(), "{report:?}");
}

#[test]
fn nan_field_values_pass_through_every_reader() {
    // A NaN scalar is a hole in the data, not a broken file: every reader keeps it.
    let nan_first = |mesh: &tetray::Mesh, field: &str, label: &str| {
        let values = &mesh.field(field).unwrap_or_else(|e| panic!("{label}: {e}")).values;
        assert!(values[0].is_nan(), "{label}: {values:?}");
        assert!(values[1..].iter().all(|v| v.is_finite()), "{label}: {values:?}");
    };
    let replace = |bytes: Vec<u8>, from: &[u8], to: &[u8]| -> Vec<u8> {
        let at = bytes.windows(from.len()).rposition(|w| w == from).expect("pattern in the file");
        [&bytes[..at], to, &bytes[at + from.len()..]].concat()
    };
    // Legacy VTK: ASCII text `nan`, and a binary float NaN.
    let ascii = replace(legacy(false, Cells::Classic, false), b"1.5 2.5", b"nan 2.5");
    nan_first(&vtk_legacy::read_bytes(&ascii, "nan.vtk").unwrap(), "temperature", "legacy ascii");
    let binary = replace(legacy(true, Cells::Classic, false), &1.5f32.to_be_bytes(), &f32::NAN.to_be_bytes());
    nan_first(&vtk_legacy::read_bytes(&binary, "nan.vtk").unwrap(), "temperature", "legacy binary");
    // VTU: ascii and raw appended.
    let v = Vtu {
        format: Format::Ascii,
        wide_header: false,
        compressed: false,
        lz4: false,
        big_endian: false,
        doubles: true,
    };
    let ascii = replace(v.write(), b"1.5 2.5", b"NaN 2.5");
    nan_first(&vtu::read_bytes(&ascii, "nan.vtu").unwrap(), "temperature", "vtu ascii");
    let raw = Vtu { format: Format::AppendedRaw, ..v };
    let bytes = replace(raw.write(), &1.5f64.to_le_bytes(), &f64::NAN.to_le_bytes());
    nan_first(&vtu::read_bytes(&bytes, "nan.vtu").unwrap(), "temperature", "vtu raw");
    // MSH: ASCII `nan` and a binary NaN; OFF; TetGen.
    let ascii = replace(msh(false, false, false), b"10 1.5 ", b"10 nan ");
    nan_first(&msh::read_bytes(&ascii, "nan.msh").unwrap(), "temperature", "msh ascii");
    let binary = replace(msh(true, true, false), &1.5f64.to_le_bytes(), &f64::NAN.to_le_bytes());
    nan_first(&msh::read_bytes(&binary, "nan.msh").unwrap(), "temperature", "msh binary");
    let off = b"4\n1\n0 0 0 nan\n1 0 0 1\n0 1 0 1\n0 0 1 1\n0 1 2 3\n";
    nan_first(&off::read_bytes(off, "nan.off").unwrap(), "scalar", "off");
    let (node, ele) = tetgen();
    let node = replace(node, b"0 0 0 1.5", b"0 0 0 nan");
    nan_first(&tetgen::read_bytes(&node, "nan.node", &ele, "nan.ele").unwrap(), "attribute_1", "tetgen");
}
