//! Arrays large enough for the readers' parallel paths: zlib and LZ4 arrays of hundreds of blocks
//! (inflated in parallel, in batches) and index arrays of several parallel tasks must read as the same
//! mesh as the raw file, and a block that expands to another size than its header says must be an error
//! naming that block and its byte offset in the file. A file of tetrahedra only is read without a list of
//! offsets and straight into the mesh's cells: that path must give the mesh the general one gives, and
//! the same errors, and a file large enough to be mapped must read as its bytes do.

use flate2::write::ZlibEncoder;
use std::io::Write;
use tetray::cells::{mesh_from_cells, VtkCells};
use tetray_io::{vtk_legacy, vtu, CellOffsets, Location};

/// Tets (i, i + 1, i + 2, i + 3) along a helix of points, with a point scalar.
struct Strip {
    points: Vec<[f64; 3]>,
    tets: Vec<[i64; 4]>,
    scalar: Vec<f32>,
}

fn strip(n_tets: usize) -> Strip {
    let points = (0..n_tets + 3)
        .map(|i| {
            let t = i as f64 * 0.7;
            [t.cos(), t.sin(), i as f64 * 0.01]
        })
        .collect();
    let tets = (0..n_tets as i64).map(|i| [i, i + 1, i + 2, i + 3]).collect();
    let scalar = (0..n_tets + 3).map(|i| (i as f32 * 0.01).sin()).collect();
    Strip { points, tets, scalar }
}

#[derive(Clone, Copy, PartialEq)]
enum Codec {
    Raw,
    Zlib,
    Lz4,
}

/// Where a block of the connectivity starts in the file, and how many bytes short to write it.
struct Tamper {
    block: usize,
    short_by: usize,
}

/// The strip as a VTU with appended raw data (UInt32 headers), compressed in `block`-byte blocks.
/// Returns the file and, with `tamper`, the file offset of the tampered block.
fn write_vtu(s: &Strip, codec: Codec, block: usize, tamper: Option<Tamper>) -> (Vec<u8>, Option<usize>) {
    let le = |v: &[f64]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let arrays: Vec<(&str, &str, usize, Vec<u8>)> = vec![
        ("scalar", "Float32", 1, s.scalar.iter().flat_map(|x| x.to_le_bytes()).collect()),
        ("Points", "Float64", 3, le(&s.points.iter().flatten().copied().collect::<Vec<_>>())),
        ("connectivity", "Int64", 1, s.tets.iter().flatten().flat_map(|x| x.to_le_bytes()).collect()),
        ("offsets", "Int64", 1, (1..=s.tets.len() as i64).flat_map(|i| (4 * i).to_le_bytes()).collect()),
        ("types", "UInt8", 1, vec![10u8; s.tets.len()]),
    ];
    let word = |v: usize| (v as u32).to_le_bytes();
    let mut appended = Vec::new();
    let mut offsets = Vec::new();
    let mut tampered_at = None;
    for (name, _, _, data) in &arrays {
        offsets.push(appended.len());
        if codec == Codec::Raw {
            appended.extend(word(data.len()));
            appended.extend(data);
            continue;
        }
        let chunks: Vec<&[u8]> = data.chunks(block).collect();
        let last = data.len() % block;
        let mut header: Vec<u8> = [chunks.len(), block, last].iter().flat_map(|&v| word(v)).collect();
        let mut body = Vec::new();
        let mut starts = Vec::new();
        for (b, chunk) in chunks.iter().enumerate() {
            let chunk = match &tamper {
                Some(t) if *name == "connectivity" && t.block == b => &chunk[..chunk.len() - t.short_by],
                _ => chunk,
            };
            let compressed = match codec {
                Codec::Lz4 => lz4_flex::block::compress(chunk),
                _ => {
                    let mut encoder = ZlibEncoder::new(Vec::new(), flate2::Compression::new(5));
                    encoder.write_all(chunk).unwrap();
                    encoder.finish().unwrap()
                }
            };
            header.extend(word(compressed.len()));
            starts.push(body.len());
            body.extend(compressed);
        }
        if let (Some(t), true) = (&tamper, *name == "connectivity") {
            tampered_at = Some(appended.len() + header.len() + starts[t.block]);
        }
        appended.extend(header);
        appended.extend(body);
    }
    let compressor = match codec {
        Codec::Raw => "",
        Codec::Zlib => " compressor=\"vtkZLibDataCompressor\"",
        Codec::Lz4 => " compressor=\"vtkLZ4DataCompressor\"",
    };
    let array = |k: usize| {
        let (name, ty, components, _) = &arrays[k];
        format!(
            "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"appended\" offset=\"{}\"/>\n",
            offsets[k]
        )
    };
    let xml = format!(
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt32\"{compressor}>\n\
         <UnstructuredGrid><Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n\
         <PointData>{}</PointData>\n<Points>{}</Points>\n<Cells>{}{}{}</Cells>\n\
         </Piece></UnstructuredGrid>\n<AppendedData encoding=\"raw\">\n_",
        s.points.len(),
        s.tets.len(),
        array(0),
        array(1),
        array(2),
        array(3),
        array(4),
    );
    let mut file = xml.into_bytes();
    let start = file.len();
    file.extend(appended);
    file.extend(b"\n</AppendedData>\n</VTKFile>\n");
    (file, tampered_at.map(|a| a + start))
}

#[test]
fn many_block_arrays_read_as_the_raw_file() {
    // 40 000 tets: the connectivity is 1.28 MB, 1250 blocks of 1 KiB (5 batches), the last one partial.
    let s = strip(40_000);
    let (raw, _) = write_vtu(&s, Codec::Raw, 0, None);
    let expected = vtu::read_bytes(&raw, "raw.vtu").unwrap();
    assert_eq!(expected.tets().len(), 40_000);
    assert_eq!(expected.tets()[39_999], [39_999, 40_000, 40_001, 40_002]);
    assert_eq!(expected.points()[7], s.points[7]);
    assert_eq!(expected.field("scalar").unwrap().values[9], f64::from(s.scalar[9]));
    for codec in [Codec::Zlib, Codec::Lz4] {
        for block in [1000, 1024, 32768] {
            let (file, _) = write_vtu(&s, codec, block, None);
            let mesh = vtu::read_bytes(&file, "c.vtu").unwrap();
            assert_eq!(mesh.points(), expected.points());
            assert_eq!(mesh.tets(), expected.tets());
            assert_eq!(mesh.fields(), expected.fields());
        }
    }
}

#[test]
fn a_block_that_expands_to_another_size_is_named_with_its_offset() {
    let s = strip(40_000);
    for codec in [Codec::Zlib, Codec::Lz4] {
        for block in [300, 900] {
            let (file, at) = write_vtu(&s, codec, 1024, Some(Tamper { block, short_by: 8 }));
            let e = vtu::read_bytes(&file, "c.vtu").unwrap_err();
            assert_eq!(e.location, Some(Location::Byte(at.unwrap() as u64)), "{e}");
            assert!(
                e.message.starts_with(&format!(
                    "DataArray 'connectivity': block {block} expands to 1016 bytes, expected 1024"
                )),
                "{e}"
            );
        }
    }
}

#[test]
fn a_bad_index_far_into_a_large_array_is_named() {
    let mut s = strip(200_000);
    s.tets[150_001][2] = 200_003; // one past the last point
    s.tets[190_000][0] = -1;
    let (file, _) = write_vtu(&s, Codec::Zlib, 32768, None);
    let e = vtu::read_bytes(&file, "c.vtu").unwrap_err();
    assert!(
        e.message.contains("connectivity entry 600006: point index 200003 is out of range: there are 200003 points"),
        "{e}"
    );
}

#[test]
fn large_legacy_binary_files_read_as_the_vtu() {
    let s = strip(150_000);
    let (raw, _) = write_vtu(&s, Codec::Raw, 0, None);
    let expected = vtu::read_bytes(&raw, "raw.vtu").unwrap();
    let mut file = format!(
        "# vtk DataFile Version 5.1\nstrip\nBINARY\nDATASET UNSTRUCTURED_GRID\nPOINTS {} double\n",
        s.points.len()
    )
    .into_bytes();
    file.extend(s.points.iter().flatten().flat_map(|x| x.to_be_bytes()));
    file.extend(format!("\nCELLS {} {}\nOFFSETS vtktypeint64\n", s.tets.len() + 1, 4 * s.tets.len()).as_bytes());
    file.extend((0..=s.tets.len() as i64).flat_map(|i| (4 * i).to_be_bytes()));
    file.extend(b"\nCONNECTIVITY vtktypeint64\n");
    let connectivity_at = file.len();
    file.extend(s.tets.iter().flatten().flat_map(|x| x.to_be_bytes()));
    file.extend(format!("\nCELL_TYPES {}\n", s.tets.len()).as_bytes());
    file.extend((0..s.tets.len()).flat_map(|_| 10i32.to_be_bytes()));
    file.extend(format!("\nPOINT_DATA {}\nSCALARS scalar float 1\nLOOKUP_TABLE default\n", s.points.len()).as_bytes());
    file.extend(s.scalar.iter().flat_map(|x| x.to_be_bytes()));
    file.push(b'\n');
    assert_eq!(vtk_legacy::read_grid(&file, "s.vtk").unwrap().cell_offsets, CellOffsets::Uniform(4));
    let mesh = vtk_legacy::read_bytes(&file, "s.vtk").unwrap();
    assert_eq!(mesh.points(), expected.points());
    assert_eq!(mesh.tets(), expected.tets());
    assert_eq!(mesh.fields(), expected.fields());
    // A bad index in the connectivity is named by its byte.
    let entry = 4 * 120_000 + 1;
    file[connectivity_at + 8 * entry..connectivity_at + 8 * entry + 8].copy_from_slice(&(-3i64).to_be_bytes());
    let e = vtk_legacy::read_bytes(&file, "s.vtk").unwrap_err();
    assert_eq!(e.location, Some(Location::Byte((connectivity_at + 8 * entry) as u64)), "{e}");
    assert!(e.message.contains("point index -3 is negative"), "{e}");
}

#[test]
fn tetrahedra_read_straight_as_the_general_split_reads_them() {
    // 200 000 tets: more than one parallel task of the mesh's checks and of the conversions.
    let s = strip(200_000);
    for codec in [Codec::Raw, Codec::Zlib] {
        let (file, _) = write_vtu(&s, codec, 32768, None);
        let grid = vtu::read_grid(&file, "s.vtu").unwrap();
        assert_eq!(grid.cell_offsets, CellOffsets::Uniform(4), "a file of tets needs no offsets");
        let offsets = grid.cell_offsets.listed(grid.num_cells());
        let cells = VtkCells { types: &grid.cell_types, offsets: &offsets, connectivity: &grid.connectivity };
        let general =
            mesh_from_cells(grid.points.clone(), cells, grid.point_data.clone(), grid.cell_data.clone()).unwrap().mesh;
        let direct = vtu::read_bytes(&file, "s.vtu").unwrap();
        assert_eq!(direct.points(), general.points());
        assert_eq!(direct.tets(), general.tets());
        assert_eq!(direct.fields(), general.fields());
        assert_eq!(direct.bounds(), general.bounds());
    }
}

#[test]
fn the_straight_path_names_the_first_bad_tetrahedron() {
    let mut s = strip(200_000);
    s.tets[170_000][3] = s.tets[170_000][1]; // a repeated point, in a later parallel task
    s.tets[150_001][2] = s.tets[150_001][0];
    let (file, _) = write_vtu(&s, Codec::Raw, 0, None);
    let e = vtu::read_bytes(&file, "s.vtu").unwrap_err();
    assert!(e.message.contains("cell 150001"), "{e}");
    assert!(e.message.contains("same point twice"), "{e}");
}

#[test]
fn a_mapped_file_reads_as_its_bytes() {
    // About 9 MB: above the size from which files are mapped instead of read.
    let s = strip(200_000);
    let (file, _) = write_vtu(&s, Codec::Raw, 0, None);
    assert!(file.len() > 4 << 20);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.vtu");
    std::fs::write(&path, &file).unwrap();
    let mapped = tetray_io::read(&path, &Default::default()).unwrap();
    let from_bytes = vtu::read_bytes(&file, "s.vtu").unwrap();
    assert_eq!(mapped.points(), from_bytes.points());
    assert_eq!(mapped.tets(), from_bytes.tets());
    assert_eq!(mapped.fields(), from_bytes.fields());
    // A truncated file (the appended data cut) is still an error, not a crash.
    std::fs::write(&path, &file[..file.len() / 2]).unwrap();
    let e = tetray_io::read(&path, &Default::default()).unwrap_err();
    assert!(e.to_string().contains("s.vtu"), "{e}");
}
