//! Bad input: the hostile corpus in `tests/hostile/` (each file must be refused with the file's name, a
//! place in it and the reason listed here), and truncated or mutated versions of valid files (which must
//! never panic, and when refused must say where).

mod common;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use tetray_io::{off, plot3d, read, vtk_legacy, vtu, ReadError, ReadOptions};

/// Every file of the corpus and what its error must say. `make_corpus.py` describes how each is broken.
const EXPECTED: &[(&str, &str)] = &[
    ("off_empty.off", "expected the number of vertices, found the end of the file"),
    ("off_float_index.off", "expected an integer for vertex 2 of tetrahedron 1, found `3.5`"),
    ("off_garbage.off", "expected a number for coordinate 1 of vertex 2, found `one`"),
    ("off_huge_count.off", "1000000000000 vertices and 1 tetrahedra need at least"),
    ("off_index_out_of_range.off", "point index 5 is out of range: there are 5 points"),
    ("off_nan.off", "vertex 2 has a non-finite coordinate NaN"),
    ("off_negative_index.off", "point index -3 is negative"),
    ("off_repeated_vertex.off", "tetrahedron 1 uses the same vertex twice"),
    ("off_trailing_data.off", "expected the end of the file after 2 tetrahedra, found `5`"),
    ("off_truncated.off", "5 vertices and 2 tetrahedra need at least 28 numbers"),
    ("off_truncated_padded.off", "vertex 2 of tetrahedron 1, found the end of the file"),
    ("p3d_2d.x", "2D PLOT3D grid (3 x 3)"),
    ("p3d_bad_markers.x", "fit no such layout"),
    ("p3d_empty.x", "the file is only 0 bytes long"),
    ("p3d_flat.x", "2 x 2 x 1 points, which has no hexahedra"),
    ("p3d_garbage.x", "fit no such layout"),
    ("p3d_huge_dims.x", "fit no such layout"),
    ("p3d_multigrid.x", "multi-grid PLOT3D file with 2 blocks; only single grids are supported"),
    ("p3d_nan.x", "point 1 has a non-finite coordinate"),
    ("p3d_negative_dims.x", "fit no such layout"),
    ("p3d_q_mismatch.x", "this solution is for a 3 x 3 x 3 grid, but the grid is 2 x 2 x 3"),
    ("p3d_truncated.x", "fit no such layout"),
    ("vtk_5x_decreasing_offsets.vtk", "offsets start at 0 and never decrease"),
    ("vtk_bad_magic.vtk", "expected `# vtk DataFile Version x.y`, found `this is not a VTK file`"),
    ("vtk_binary_huge_field.vtk", "claims 1000000000000 values, but only 166 bytes remain"),
    ("vtk_binary_huge_points.vtk", "POINTS claims 3000000000000 values"),
    ("vtk_binary_out_of_range.vtk", "point index 2147483647 is out of range"),
    ("vtk_binary_string_field.vtk", "string arrays in BINARY files are not supported"),
    ("vtk_binary_truncated.vtk", "POINTS claims 15 values, but only 37 bytes remain"),
    ("vtk_cell_count_prefix.vtk", "CELLS claims its 2 cells take 10 numbers, but they take 8"),
    ("vtk_cell_types_before_cells.vtk", "expected CELLS before CELL_TYPES"),
    ("vtk_empty.vtk", "found an empty file"),
    ("vtk_garbage_token.vtk", "expected a number for POINTS (value 14 of 15), found `1abc`"),
    ("vtk_hexahedron.vtk", "cell 0 is a hexahedron (VTK type 12): this cell type is not supported yet"),
    ("vtk_huge_cells.vtk", "CELLS claims 5000000000000 values"),
    ("vtk_huge_field_tuples.vtk", "is too many values"),
    ("vtk_huge_points.vtk", "POINTS claims 3000000000000 values"),
    ("vtk_index_out_of_range.vtk", "cell 1: point index 5 is out of range"),
    ("vtk_missing_cell_types.vtk", "expected a CELL_TYPES section, found the end of the file"),
    ("vtk_nan_coordinate.vtk", "point 2 has a non-finite coordinate NaN"),
    ("vtk_negative_cell_type.vtk", "cell 0 has cell type -1, which is not a VTK cell type"),
    ("vtk_negative_index.vtk", "cell 1: point index -4 is negative"),
    ("vtk_only_triangles.vtk", "expected 3D cells (tetrahedra), found only 2 triangle cell(s)"),
    ("vtk_overflowing_count.vtk", "expected the number of points, found `99999999999999999999999`"),
    ("vtk_polydata.vtk", "only unstructured grids are supported"),
    ("vtk_repeated_vertex.vtk", "cell 0 (tetrahedron) uses the same point twice"),
    ("vtk_scalars_outside_data.vtk", "SCALARS outside POINT_DATA or CELL_DATA"),
    ("vtk_truncated_points.vtk", "POINTS claims 15 values, but only 18 bytes remain"),
    ("vtk_unknown_cell_type.vtk", "cell 1 has cell type 99, which is not a VTK cell type"),
    ("vtk_unknown_data_type.vtk", "expected a data type (float, double, int, unsigned_char, ...), found `quaternion`"),
    ("vtk_unknown_keyword.vtk", "expected a section keyword"),
    ("vtk_wrong_cell_count.vtk", "expected an integer for CELLS (value 11 of 15), found `CELL_TYPES`"),
    ("vtk_wrong_node_count.vtk", "cell 0 is a tetrahedron, which has 4 points, but it lists 3"),
    ("vtk_wrong_point_data_count.vtk", "POINT_DATA has 6 tuples, but the file has 5 points"),
    ("vtu_appended_no_underscore.vtu", "expected `_` to start the appended data, found `x`"),
    ("vtu_appended_offset_past_end.vtu", "offset 99999999 is past the end of the file"),
    ("vtu_appended_without_section.vtu", "is appended, but the file has no <AppendedData>"),
    ("vtu_bad_base64.vtu", "invalid base64"),
    ("vtu_bad_xml.vtu", "invalid XML"),
    ("vtu_base64_wrong_length.vtu", "base64 text has 87 characters, which is not a multiple of 4"),
    ("vtu_corrupt_zlib.vtu", "corrupt zlib data in block 0"),
    ("vtu_decreasing_offsets.vtu", "offset 1: expected an integer of at least 8 (offsets never decrease), found 4"),
    ("vtu_dtd_entities.vtu", "invalid XML"),
    ("vtu_garbage_value.vtu", "DataArray 's': expected a Float32 value, found `x`"),
    ("vtu_huge_components.vtu", "expected NumberOfComponents to be a count"),
    ("vtu_huge_points.vtu", "expected 3000000000000 values, found 15"),
    ("vtu_index_out_of_range.vtu", "connectivity entry 7: point index 5 is out of range"),
    ("vtu_lz4.vtu", "compressor \"vtkLZ4DataCompressor\" is not supported"),
    ("vtu_missing_cells.vtu", "expected <Cells> for 2 cells"),
    ("vtu_nan_point.vtu", "point 2 has a non-finite coordinate NaN"),
    ("vtu_negative_index.vtu", "connectivity entry 7: point index -1 is negative"),
    ("vtu_non_utf8.vtu", "expected UTF-8 XML text"),
    ("vtu_polydata.vtu", "only unstructured grids are supported"),
    ("vtu_random.vtu", "expected UTF-8 XML text"),
    ("vtu_size_header_lies.vtu", "expected 60 bytes of data, the header says 1000000000"),
    ("vtu_too_few_values.vtu", "expected 15 values, found 14"),
    ("vtu_truncated_appended.vtu", "expected 60 bytes of data, found only 28"),
    ("vtu_truncated_binary.vtu", "expected 60 bytes of data, found only 40"),
    ("vtu_unknown_cell_type.vtu", "cell 1 has cell type 200, which is not a VTK cell type"),
    ("vtu_unknown_data_type.vtu", "found \"Float128\""),
    ("vtu_wedge.vtu", "cell 1 is a wedge (VTK type 13): this cell type is not supported yet"),
    ("vtu_zlib_huge_blocks.vtu", "claims 4294967295 blocks"),
    ("vtu_zlib_impossible_ratio.vtu", "more than zlib can expand to"),
    ("vtu_zlib_truncated_block.vtu", "block 0 claims 18 compressed bytes, but only 12 remain"),
    ("vtu_zlib_wrong_size.vtu", "expected 60 bytes of data, the compression header says 1 blocks of 64"),
];

/// The error names the file and a place in it: `FILE: line N: ...` or `FILE: byte N: ...`.
fn assert_located(e: &ReadError, file: &str, context: &str) {
    let text = e.to_string();
    let rest = text
        .strip_prefix(&format!("{file}: "))
        .unwrap_or_else(|| panic!("{context}: error does not start with the file name: {text}"));
    let place = rest
        .strip_prefix("line ")
        .or_else(|| rest.strip_prefix("byte "))
        .unwrap_or_else(|| panic!("{context}: no location: {text}"));
    let digits = place.chars().take_while(char::is_ascii_digit).count();
    assert!(digits > 0 && place[digits..].starts_with(": "), "{context}: malformed location: {text}");
    assert!(e.location.is_some(), "{context}");
}

#[test]
fn every_hostile_file_is_refused_with_its_name_place_and_reason() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/hostile");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.retain(|f| !matches!(f.extension().and_then(|e| e.to_str()), Some("py" | "md" | "q")));
    files.sort();
    let names: Vec<String> = files.iter().map(|f| f.file_name().unwrap().to_string_lossy().into_owned()).collect();
    let listed: Vec<&str> = EXPECTED.iter().map(|(name, _)| *name).collect();
    assert_eq!(names, listed, "tests/hostile and EXPECTED must list the same files");
    let mut failures = Vec::new();
    for (path, (name, expected)) in files.iter().zip(EXPECTED) {
        let q = path.with_extension("q");
        let options = ReadOptions { q_file: q.exists().then_some(q.clone()) };
        match catch_unwind(|| read(path, &options)) {
            Err(_) => failures.push(format!("{name}: PANICKED")),
            Ok(Ok(_)) => failures.push(format!("{name}: was accepted")),
            Ok(Err(e)) => {
                let file = if e.file == q.display().to_string() {
                    q.display().to_string()
                } else {
                    path.display().to_string()
                };
                if let Err(p) = catch_unwind(AssertUnwindSafe(|| assert_located(&e, &file, name))) {
                    failures.push(p.downcast_ref::<String>().cloned().unwrap_or_default());
                } else if !e.message.contains(expected) {
                    failures.push(format!("{name}: expected a message containing {expected:?}, got: {e}"));
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} hostile files misbehaved:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}

/// Reads `bytes` as the format its label's extension names.
fn read_as(label: &str, bytes: &[u8]) -> Result<tetray::Mesh, ReadError> {
    match label.rsplit('.').next() {
        Some("vtk") => vtk_legacy::read_bytes(bytes, label),
        Some("vtu") => vtu::read_bytes(bytes, label),
        Some("off") => off::read_bytes(bytes, label),
        _ => plot3d::read_bytes(bytes, label, None),
    }
}

/// Reads every variant; none may panic, and every refusal must be located.
fn survive(label: &str, variants: impl Iterator<Item = Vec<u8>>) -> (usize, usize) {
    let (mut tried, mut refused) = (0, 0);
    for (k, bytes) in variants.enumerate() {
        tried += 1;
        let result = catch_unwind(|| read_as(label, &bytes));
        match result {
            Err(_) => panic!("{label}: variant {k} ({} bytes) panicked", bytes.len()),
            Ok(Err(e)) => {
                refused += 1;
                assert_located(&e, label, &format!("{label} variant {k}"));
            }
            Ok(Ok(_)) => {}
        }
    }
    (tried, refused)
}

/// A small deterministic generator (xorshift), so failures reproduce.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

fn seeds() -> Vec<(String, Vec<u8>)> {
    let mut seeds = common::all_encodings();
    seeds.push(("two.off".into(), b"5\n2\n0 0 0 1\n1 0 0 2\n0 1 0 3\n0 0 1 4\n1 1 1 5\n0 1 2 3\n1 2 3 4\n".to_vec()));
    let mut grid = Vec::new();
    for d in [2i32, 2, 3] {
        grid.extend(d.to_be_bytes());
    }
    for v in 0..36 {
        grid.extend((v as f32).to_be_bytes());
    }
    grid.extend([0, 0, 0, 1].repeat(12)); // IBLANK 1 everywhere
    seeds.push(("two.x".into(), grid));
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    for small in ["vtk_small_tets/tetraMesh.vtk", "vtk_small_tets/Tetrahedron.vtu", "vtk_post_pressure_tets/post.vtk"] {
        match std::fs::read(shared.join(small)) {
            Ok(bytes) => seeds.push((small.to_string(), bytes)),
            Err(_) => {
                eprintln!("SKIPPED: {small} is absent (shared/ data not available); fuzzing the generated files only")
            }
        }
    }
    seeds
}

#[test]
fn truncated_files_never_panic() {
    let mut total = (0, 0);
    for (label, bytes) in seeds() {
        assert!(read_as(&label, &bytes).is_ok(), "{label}: the seed itself must read");
        let step = (bytes.len() / 1500).max(1);
        let (t, r) = survive(&label, (0..bytes.len()).step_by(step).map(|n| bytes[..n].to_vec()));
        total = (total.0 + t, total.1 + r);
    }
    eprintln!("{} truncations tried, {} refused", total.0, total.1);
    assert!(total.1 > total.0 * 9 / 10, "most truncations must be refused: {total:?}");
}

#[test]
fn mutated_files_never_panic() {
    let mut rng = Rng(0x9e3779b97f4a7c15);
    let interesting = [0u8, 0xff, b'<', b'>', b'-', b'9', b'\n', b' ', b'e', b'.', b'=', 0x80, 0x7f];
    let mut total = (0, 0);
    for (label, bytes) in seeds() {
        let variants: Vec<Vec<u8>> = (0..400)
            .map(|_| {
                let mut v = bytes.clone();
                for _ in 0..1 + rng.next() % 3 {
                    let at = (rng.next() % v.len() as u64) as usize;
                    v[at] = if rng.next() % 2 == 0 {
                        interesting[(rng.next() % interesting.len() as u64) as usize]
                    } else {
                        rng.next() as u8
                    };
                }
                v
            })
            .collect();
        let (t, r) = survive(&label, variants.into_iter());
        total = (total.0 + t, total.1 + r);
    }
    eprintln!("{} mutations tried, {} refused", total.0, total.1);
    assert!(total.1 > 0);
}
