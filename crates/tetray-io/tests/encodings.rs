//! The same two-tetrahedron mesh written in every encoding the readers support must read back as the
//! same mesh: legacy VTK ASCII and BINARY, classic and 5.x cells; VTU ascii, base64 binary, appended raw
//! and appended base64, each plain and zlib-compressed, with UInt32 and UInt64 headers, in both byte
//! orders; OFF.

mod common;

use common::*;
use tetray_io::{off, vtk_legacy, vtu};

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
    assert_eq!(encodings.len(), 2 + 3 * 16);
    for (label, bytes) in encodings {
        let mesh = vtu::read_bytes(&bytes, "two.vtu").unwrap_or_else(|e| panic!("{label}: {e}"));
        check(&mesh, &label);
    }
}

#[test]
fn raw_appended_data_may_hold_bytes_that_are_not_xml() {
    // `<`, `&`, `]]>` and invalid UTF-8 inside the raw section must not confuse the reader.
    let v =
        Vtu { format: Format::AppendedRaw, wide_header: false, compressed: false, big_endian: false, doubles: true };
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
    let v = Vtu { format: Format::Binary, wide_header: false, compressed: true, big_endian: false, doubles: false };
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
    let missing = dir.path().join("missing.vtk");
    let e = tetray_io::read(&missing, &options).unwrap_err();
    assert!(e.to_string().starts_with(&format!("{}: cannot read the file", missing.display())), "{e}");
}
