//! Bad input: the hostile corpus in `tests/hostile/` (each file must be refused with the file's name, a
//! place in it and the reason listed here), and truncated or mutated versions of valid files (which must
//! never panic, and when refused must say where).

mod common;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use tetray_io::{msh, off, plot3d, read, tetgen, vtk_legacy, vtu, ReadError, ReadOptions};

/// Every file of the corpus and what its error must say. `make_corpus.py` describes how each is broken.
const EXPECTED: &[(&str, &str)] = &[
    ("msh22_binary_bad_byte_order.msh", "expected the integer 1 that gives the byte order"),
    ("msh22_binary_bad_data_size.msh", "expected data-size 8 (the size of a double), found 4"),
    ("msh22_binary_huge_block.msh", "expected 1 to 2 elements with 0 to 64 tags, found 1000000000"),
    ("msh22_binary_inf_coordinate.msh", "node 4 has a non-finite coordinate inf"),
    ("msh22_binary_truncated.msh", "5 nodes need at least 140 bytes, but only 71 remain"),
    ("msh41_ascii_count_mismatch.msh", "the section header announces 6 nodes, but its blocks hold 5"),
    ("msh41_ascii_negative_count.msh", "expected an integer for the number of elements in block 0, found `-2`"),
    ("msh41_binary_bad_data_size.msh", "expected data-size 4 or 8 (the size of size_t), found 2"),
    ("msh41_binary_block_overflow.msh", "node block 0 has 6 nodes, more than the 5 the section header announces"),
    ("msh41_binary_huge_entities.msh", "1099511627776 entities need at least"),
    ("msh41_binary_huge_nodes.msh", "1099511627776 nodes need at least"),
    ("msh41_binary_truncated.msh", "5 nodes need at least 160 bytes, but only 121 remain"),
    ("msh_bad_file_type.msh", "expected file-type 0 (ASCII) or 1 (binary), found `7`"),
    ("msh_duplicate_node_tag.msh", "node tag 2 appears twice"),
    ("msh_elements_before_nodes.msh", "expected `$Nodes` before `$Elements`"),
    ("msh_empty.msh", "expected `$MeshFormat`, found an empty file"),
    ("msh_huge_node_count.msh", "1000000000000 nodes need at least 8000000000000 bytes"),
    ("msh_missing_end.msh", "expected `$EndNodes`, found `$Elements`"),
    ("msh_missing_node.msh", "element 2 refers to node 9, which is not in `$Nodes`"),
    ("msh_nan_coordinate.msh", "node 3 has a non-finite coordinate NaN"),
    ("msh_negative_node_tag.msh", "The tag of node 2 is -3, which is negative"),
    ("msh_no_elements.msh", "expected an `$Elements` section, found the end of the file"),
    ("msh_no_header.msh", "expected `$MeshFormat`, found `$Nodes`"),
    ("msh_nodes_end_early.msh", "expected an integer for the tag of node 3, found `$EndNodes`"),
    ("msh_only_triangles.msh", "found only 2 triangles"),
    ("msh_repeated_vertex.msh", "cell 0 (tetrahedron) uses the same point twice"),
    ("msh_too_many_element_tags.msh", "element 1: expected 0 to 64 tags, found 1000"),
    ("msh_truncated_nodes.msh", "5 nodes need at least 40 bytes, but only 24 remain"),
    ("msh_unclosed_section.msh", "section `$Comments` has no `$EndComments` line"),
    ("msh_unknown_element_type.msh", "element type 99 is not supported"),
    ("msh_version_3.msh", "expected MSH version 2.2 or 4.1, found `3.0`"),
    ("msh_version_4_0.msh", "MSH 4.0 files are not supported"),
    ("msh_view_duplicate_entry.msh", "view 'T': node 2 has two entries"),
    ("msh_view_no_integer_tags.msh", "expected at least 3 integer tags (time step, components, entries), found 1"),
    ("msh_view_too_many_entries.msh", "view 'T': expected at most 5 entries (one per node), found 6"),
    ("msh_view_unknown_node.msh", "view 'T': entry 4 is for node 9, which the mesh does not have"),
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
    ("p3d_multigrid.x", "zone 1 of the 2 zones the header lists (2 x 2 x 2 points) is truncated"),
    ("p3d_nan.x", "point 1 has a non-finite coordinate"),
    ("p3d_negative_dims.x", "fit no such layout"),
    ("p3d_q_mismatch.x", "this solution is for a 3 x 3 x 3 grid, but the grid is 2 x 2 x 3"),
    ("p3d_truncated.x", "fit no such layout"),
    ("tetgen_2d.ele", "expected dimension 3, found 2"),
    (
        "tetgen_empty.ele",
        "expected the header `<tetrahedra> <nodes per tetrahedron> <attributes>`, found the end of the file",
    ),
    (
        "tetgen_empty_node.ele",
        "expected the header `<points> <dimension> <attributes> <boundary markers>`, found the end",
    ),
    ("tetgen_extra_value.ele", "expected the end of the line of tetrahedron 0, found `9`"),
    ("tetgen_first_index.ele", "expected the first point to be numbered 0 or 1, found 5"),
    ("tetgen_float_index.ele", "expected an integer for node 1 of tetrahedron 1, found `3.5`"),
    ("tetgen_gap.ele", "point 2 is numbered 4, expected 3"),
    ("tetgen_huge_count.ele", "1000000000000 tetrahedra of 5 values each need at least"),
    ("tetgen_nan.ele", "point 2 has a non-finite coordinate NaN"),
    ("tetgen_negative_index.ele", "tetrahedron 1: point index -2 is out of range"),
    ("tetgen_no_tets.ele", "the .ele file lists no tetrahedra"),
    ("tetgen_out_of_range.ele", "tetrahedron 1: point index 6 is out of range: there are 5 points, numbered from 1"),
    ("tetgen_repeated_vertex.ele", "cell 1 (tetrahedron) uses the same point twice"),
    ("tetgen_three_nodes.ele", "expected 4 or 10 nodes per tetrahedron, found 3"),
    ("tetgen_trailing.ele", "expected the end of the file after 2 tetrahedra, found `3`"),
    ("tetgen_truncated.ele", "2 tetrahedra of 5 values each need at least 19 bytes, but only 10 follow"),
    ("tetgen_truncated_padded.ele", "expected the line of tetrahedron 1, found the end of the file"),
    ("vtk_5x_decreasing_offsets.vtk", "offsets start at 0 and never decrease"),
    ("vtk_bad_magic.vtk", "expected `# vtk DataFile Version x.y`, found `this is not a VTK file`"),
    ("vtk_binary_huge_field.vtk", "claims 1000000000000 values, but only 166 bytes remain"),
    ("vtk_binary_huge_points.vtk", "POINTS claims 3000000000000 values"),
    ("vtk_binary_out_of_range.vtk", "point index 2147483647 is out of range"),
    ("vtk_binary_string_field.vtk", "string arrays in BINARY files are not supported"),
    ("vtk_binary_truncated.vtk", "POINTS claims 15 values, but only 37 bytes remain"),
    ("vtk_cell_count_prefix.vtk", "CELLS claims its 2 cells take 10 numbers, but they take 8"),
    ("vtk_cell_types_before_cells.vtk", "expected CELLS before CELL_TYPES"),
    ("vtk_collapsed_only.vtk", "found only collapsed cells (1 hexahedron) that repeat points and have no volume"),
    ("vtk_empty.vtk", "found an empty file"),
    ("vtk_garbage_token.vtk", "expected a number for POINTS (value 14 of 15), found `1abc`"),
    ("vtk_hexahedron_seven_points.vtk", "cell 0 is a hexahedron, which has 8 points, but it lists 7"),
    ("vtk_huge_cells.vtk", "CELLS claims 5000000000000 values"),
    ("vtk_huge_field_tuples.vtk", "is too many values"),
    ("vtk_huge_points.vtk", "POINTS claims 3000000000000 values"),
    ("vtk_index_out_of_range.vtk", "cell 1: point index 5 is out of range"),
    ("vtk_missing_cell_types.vtk", "expected a CELL_TYPES section, found the end of the file"),
    ("vtk_nan_coordinate.vtk", "point 2 has a non-finite coordinate NaN"),
    ("vtk_negative_cell_type.vtk", "cell 0 has cell type -1, which is not a VTK cell type"),
    ("vtk_negative_index.vtk", "cell 1: point index -4 is negative"),
    (
        "vtk_only_triangles.vtk",
        "expected 3D cells (tetrahedra, hexahedra, wedges, pyramids, ...), found only 2 triangles",
    ),
    ("vtk_overflowing_count.vtk", "expected the number of points, found `99999999999999999999999`"),
    ("vtk_polydata.vtk", "polygonal data has no volume cells to render"),
    ("vtk_polyhedron.vtk", "cell 0 is a polyhedron (VTK type 42): the file gives no faces for it"),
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
    ("vtu_lz4_corrupt.vtu", "corrupt LZ4 data in block 0"),
    (
        "vtu_lz4_impossible_ratio.vtu",
        "block 0 claims 12000000000 bytes from 4 compressed bytes, more than LZ4 can expand to",
    ),
    ("vtu_lz4_short_block.vtu", "block 0 expands to 40 bytes, expected 60"),
    ("vtu_lz4_truncated_block.vtu", "block 0 claims 62 compressed bytes, but only 54 remain"),
    ("vtu_lzma.vtu", "compressor \"vtkLZMADataCompressor\" is not supported"),
    ("vtu_missing_cells.vtu", "expected <Cells> for 2 cells"),
    ("vtu_nan_point.vtu", "point 2 has a non-finite coordinate NaN"),
    ("vtu_negative_index.vtu", "connectivity entry 7: point index -1 is negative"),
    ("vtu_non_utf8.vtu", "expected UTF-8 XML text"),
    ("vtu_polydata.vtu", "polygonal data has no volume cells to render"),
    ("vtu_random.vtu", "expected UTF-8 XML text"),
    ("vtu_size_header_lies.vtu", "expected 60 bytes of data, the header says 1000000000"),
    ("vtu_too_few_values.vtu", "expected 15 values, found 14"),
    ("vtu_truncated_appended.vtu", "expected 60 bytes of data, found only 28"),
    ("vtu_truncated_binary.vtu", "expected 60 bytes of data, found only 40"),
    ("vtu_unknown_cell_type.vtu", "cell 1 has cell type 200, which is not a VTK cell type"),
    ("vtu_unknown_data_type.vtu", "found \"Float128\""),
    ("vtu_wedge.vtu", "cell 1 is a wedge, which has 6 points, but it lists 4"),
    ("vtu_zlib_huge_blocks.vtu", "claims 4294967295 blocks"),
    ("vtu_zlib_impossible_ratio.vtu", "more than zlib can expand to"),
    ("vtu_zlib_many_blocks.vtu", "block 1 claims 10000 compressed bytes, but only 0 remain"),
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
    // `.q` solutions and TetGen `.node` files are read with their grid or `.ele` file, not on their own.
    files.retain(|f| !matches!(f.extension().and_then(|e| e.to_str()), Some("py" | "md" | "q" | "node")));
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
                let node = path.with_extension("node");
                let file = if e.file == q.display().to_string() {
                    q.display().to_string()
                } else if e.file == node.display().to_string() {
                    node.display().to_string()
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

/// The TetGen seed pair: a `.node` and an `.ele` file of two tets (NaN attribute, region attribute).
const TETGEN_NODE: &str = "# two tets\n5 3 1 0\n1 0 0 0 1\n2 1 0 0 2\n3 0 1 0 nan\n4 0 0 1 4\n5 1 1 1 5\n";
const TETGEN_ELE: &str = "2 4 1\n1 1 2 3 4 10\n2 2 3 4 5 20 # region\n";

/// Reads `bytes` as the format its label's extension names (a TetGen file with the seed's other half).
fn read_as(label: &str, bytes: &[u8]) -> Result<tetray::Mesh, ReadError> {
    match label.rsplit('.').next() {
        Some("vtk") => vtk_legacy::read_bytes(bytes, label),
        Some("vtu") => vtu::read_bytes(bytes, label),
        Some("off") => off::read_bytes(bytes, label),
        Some("msh") => msh::read_bytes(bytes, label),
        Some("ele") => tetgen::read_bytes(TETGEN_NODE.as_bytes(), "two.node", bytes, label),
        Some("node") => tetgen::read_bytes(bytes, label, TETGEN_ELE.as_bytes(), "two.ele"),
        _ => plot3d::read_bytes(bytes, label, None),
    }
}

/// Reads every variant; none may panic, and every refusal must be located (in the variant's file, or
/// for a TetGen file possibly in its unchanged sibling, which a changed count can make wrong).
fn survive(label: &str, variants: impl Iterator<Item = Vec<u8>>) -> (usize, usize) {
    let (mut tried, mut refused) = (0, 0);
    for (k, bytes) in variants.enumerate() {
        tried += 1;
        let result = catch_unwind(|| read_as(label, &bytes));
        match result {
            Err(_) => panic!("{label}: variant {k} ({} bytes) panicked", bytes.len()),
            Ok(Err(e)) => {
                refused += 1;
                let file =
                    if ["two.node", "two.ele"].contains(&e.file.as_str()) { e.file.clone() } else { label.into() };
                assert_located(&e, &file, &format!("{label} variant {k}"));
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
    seeds.push(("two.ele".into(), TETGEN_ELE.as_bytes().to_vec()));
    seeds.push(("two.node".into(), TETGEN_NODE.as_bytes().to_vec()));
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
