//! Series, pieces and blocks: `.pvtu`, `.vtm` and `.pvd` collections and numbered files, written in
//! tempdirs from one small mesh, read back through `tetray_io::series` and compared with the mesh they
//! were split from; and the errors for collections that point at nothing or do not match.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use tetray::{Association, Field, Mesh};
use tetray_io::series::{same_geometry, GeometryKey, Series, SeriesKind, SeriesOptions};

const DIMS: [usize; 3] = [4, 3, 3];

/// A 4 x 3 x 3 point box (12 hexahedra, 60 tetrahedra) with a point field `f`, linear in x, y, z plus
/// `shift`, and a cell field `c`, the tetrahedron's index.
fn box_mesh(shift: f64) -> Mesh {
    let [ni, nj, nk] = DIMS;
    let mut points = Vec::new();
    for k in 0..nk {
        for j in 0..nj {
            for i in 0..ni {
                points.push([i as f64 * 0.5, j as f64 * 0.75, k as f64 * 1.25]);
            }
        }
    }
    let tets = tetray::structured::structured_tets(DIMS, |_, _, _| true);
    let f = points.iter().map(|p| p[0] + 2.0 * p[1] + 3.0 * p[2] + shift).collect();
    let c = (0..tets.len()).map(|i| i as f64).collect();
    Mesh::new(points, tets).unwrap().with_field(Field::point("f", f)).unwrap().with_field(Field::cell("c", c)).unwrap()
}

/// Writes the tets `range` of `mesh` (with only the points they use) as an ASCII `.vtu`, plus `ghosts`:
/// more tets written after them with vtkGhostType 1 (duplicate cells, owned by another piece).
fn write_piece(path: &Path, mesh: &Mesh, range: std::ops::Range<usize>, ghosts: std::ops::Range<usize>) {
    let cells: Vec<usize> = range.clone().chain(ghosts.clone()).collect();
    let mut local = std::collections::BTreeMap::new();
    for &c in &cells {
        for v in mesh.tets()[c] {
            let next = local.len();
            local.entry(v).or_insert(next);
        }
    }
    let mut order: Vec<(u32, usize)> = local.iter().map(|(&v, &l)| (v, l)).collect();
    order.sort_by_key(|&(_, l)| l);
    let join = |v: Vec<String>| v.join(" ");
    let points = join(order.iter().map(|&(v, _)| mesh.points()[v as usize].map(|x| x.to_string()).join(" ")).collect());
    let connectivity = join(cells.iter().flat_map(|&c| mesh.tets()[c].map(|v| local[&v].to_string())).collect());
    let offsets = join((1..=cells.len()).map(|i| (4 * i).to_string()).collect());
    let types = join(cells.iter().map(|_| "10".to_string()).collect());
    let mut point_data = String::new();
    let mut cell_data = String::new();
    for field in mesh.fields() {
        let values = match field.association {
            Association::Point => join(order.iter().map(|&(v, _)| field.values[v as usize].to_string()).collect()),
            Association::Cell => join(cells.iter().map(|&c| field.values[c].to_string()).collect()),
        };
        let array =
            format!("<DataArray type=\"Float64\" Name=\"{}\" format=\"ascii\">{values}</DataArray>\n", field.name);
        match field.association {
            Association::Point => point_data += &array,
            Association::Cell => cell_data += &array,
        }
    }
    if !ghosts.is_empty() {
        let flags = join(cells.iter().map(|&c| if ghosts.contains(&c) { "1" } else { "0" }.to_string()).collect());
        cell_data += &format!("<DataArray type=\"UInt8\" Name=\"vtkGhostType\" format=\"ascii\">{flags}</DataArray>\n");
    }
    let xml = format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\">\n<UnstructuredGrid>\n\
         <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n<PointData>\n{point_data}</PointData>\n\
         <CellData>\n{cell_data}</CellData>\n<Points>\n\
         <DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">{points}</DataArray>\n</Points>\n\
         <Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">{connectivity}</DataArray>\n\
         <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">{offsets}</DataArray>\n\
         <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">{types}</DataArray>\n</Cells>\n\
         </Piece>\n</UnstructuredGrid>\n</VTKFile>\n",
        order.len(),
        cells.len()
    );
    std::fs::write(path, xml).unwrap();
}

fn write_pvtu(path: &Path, pieces: &[&str], point_arrays: &[&str]) {
    let arrays: String =
        point_arrays.iter().map(|n| format!("<PDataArray type=\"Float64\" Name=\"{n}\"/>\n")).collect();
    let sources: String = pieces.iter().map(|p| format!("<Piece Source=\"{p}\"/>\n")).collect();
    let xml = format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PUnstructuredGrid\" version=\"1.0\">\n\
         <PUnstructuredGrid GhostLevel=\"1\">\n<PPointData>\n{arrays}</PPointData>\n\
         <PCellData><PDataArray type=\"Float64\" Name=\"c\"/></PCellData>\n\
         <PPoints><PDataArray type=\"Float64\" NumberOfComponents=\"3\"/></PPoints>\n{sources}\
         </PUnstructuredGrid>\n</VTKFile>\n"
    );
    std::fs::write(path, xml).unwrap();
}

type Shape = (BTreeSet<Vec<[u64; 3]>>, BTreeSet<([u64; 3], u64)>);

/// The tets of a mesh as sets of vertex coordinates with their cell value (order-free), and the point
/// field at every used point.
fn shape(mesh: &Mesh) -> Shape {
    let c = &mesh.field("c").unwrap().values;
    let f = &mesh.field("f").unwrap().values;
    let tets = mesh
        .tets()
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let mut corners: Vec<[u64; 3]> = t.iter().map(|&v| mesh.points()[v as usize].map(f64::to_bits)).collect();
            corners.sort();
            corners.push([c[i].to_bits(); 3]);
            corners
        })
        .collect();
    let values = mesh
        .tets()
        .iter()
        .flatten()
        .map(|&v| (mesh.points()[v as usize].map(f64::to_bits), f[v as usize].to_bits()))
        .collect();
    (tets, values)
}

fn read_all(series: &Series, step: usize) -> (Mesh, tetray_io::ReadReport) {
    series.read_step(step, &AtomicBool::new(false)).unwrap()
}

fn open(spec: &Path) -> Series {
    Series::open(spec, &SeriesOptions::default()).unwrap()
}

#[test]
fn pvtu_pieces_with_ghost_layers_weld_back_into_the_unsplit_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = box_mesh(0.0);
    let n = mesh.tets().len();
    // Three pieces; the middle ones carry a ghost layer of their neighbours' cells.
    write_piece(&dir.path().join("p0.vtu"), &mesh, 0..20, 20..25);
    write_piece(&dir.path().join("p1.vtu"), &mesh, 20..41, 15..20);
    write_piece(&dir.path().join("p2.vtu"), &mesh, 41..n, 0..0);
    let pvtu = dir.path().join("all.pvtu");
    write_pvtu(&pvtu, &["p0.vtu", "p1.vtu", "p2.vtu"], &["f"]);
    let series = open(&pvtu);
    assert_eq!(series.kind(), SeriesKind::ParallelGrid);
    assert_eq!((series.steps().len(), series.pieces(), series.blocks().len()), (1, 3, 3));
    let (merged, report) = read_all(&series, 0);
    assert_eq!(merged.tets().len(), n, "ghost cells are dropped, nothing counted twice");
    assert_eq!(merged.points().len(), mesh.points().len(), "interface points are welded");
    assert_eq!(shape(&merged), shape(&mesh));
    assert!(report.warnings.iter().any(|w| w.contains("p0.vtu: 5 of 25 cells dropped as ghost")), "{report:?}");
    // Conforming: the merged box has the boundary of the unsplit one (two triangles per boundary quad).
    let boundary = |m: &Mesh| tetray::topology::Topology::build(m).unwrap().boundary_faces().len();
    assert_eq!(boundary(&merged), boundary(&mesh));

    // --piece K reads only piece K; out of range names the count.
    let one = Series::open(&pvtu, &SeriesOptions { piece: Some(2), ..Default::default() }).unwrap();
    assert_eq!(read_all(&one, 0).0.tets().len(), n - 41);
    let e = Series::open(&pvtu, &SeriesOptions { piece: Some(3), ..Default::default() }).unwrap_err();
    assert!(e.message.contains("piece 3 is out of range: there are 3 pieces (0 to 2)"), "{e}");
    assert_eq!(e.file, pvtu.display().to_string());
}

#[test]
fn pvtu_errors_name_the_file_and_the_place() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = box_mesh(0.0);
    write_piece(&dir.path().join("p0.vtu"), &mesh, 0..30, 0..0);
    let pvtu = dir.path().join("all.pvtu");
    // A piece that does not exist: refused at open, with the line of its <Piece>.
    write_pvtu(&pvtu, &["p0.vtu", "gone.vtu"], &["f"]);
    let e = Series::open(&pvtu, &SeriesOptions::default()).unwrap_err();
    assert_eq!((e.file.as_str(), e.location), (pvtu.to_str().unwrap(), Some(tetray_io::Location::Line(10))), "{e}");
    assert!(e.message.contains("names the file \"gone.vtu\", which does not exist"), "{e}");
    // A declared array a piece lacks.
    write_pvtu(&pvtu, &["p0.vtu"], &["f", "pressure"]);
    let e = open(&pvtu).read_step(0, &AtomicBool::new(false)).unwrap_err();
    assert!(e.file.ends_with("p0.vtu"), "{e}");
    assert!(
        e.message
            .contains("declares the array 'pressure' in its PPointData, but this piece has no such array (it has: f)"),
        "{e}"
    );
    // Bad XML.
    std::fs::write(
        &pvtu,
        "<VTKFile type=\"PUnstructuredGrid\">\n<PUnstructuredGrid>\n<Piece Source=\"p0.vtu\">\n</VTKFile>",
    )
    .unwrap();
    let e = Series::open(&pvtu, &SeriesOptions::default()).unwrap_err();
    assert!(e.message.starts_with("invalid XML"), "{e}");
    assert!(matches!(e.location, Some(tetray_io::Location::Line(4))), "{e}");
    // A truncated piece: the piece's own reader names it.
    write_pvtu(&pvtu, &["p0.vtu"], &["f"]);
    let text = std::fs::read_to_string(dir.path().join("p0.vtu")).unwrap();
    std::fs::write(dir.path().join("p0.vtu"), &text[..text.len() / 2]).unwrap();
    let e = open(&pvtu).read_step(0, &AtomicBool::new(false)).unwrap_err();
    assert!(e.file.ends_with("p0.vtu") && e.location.is_some(), "{e}");
}

#[test]
fn vtm_blocks_are_flattened_and_merged() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = box_mesh(0.0);
    std::fs::create_dir(dir.path().join("blocks")).unwrap();
    write_piece(&dir.path().join("blocks/a.vtu"), &mesh, 0..30, 0..0);
    write_piece(&dir.path().join("blocks/b.vtu"), &mesh, 30..mesh.tets().len(), 0..0);
    let vtm = dir.path().join("multi.vtm");
    std::fs::write(
        &vtm,
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"vtkMultiBlockDataSet\" version=\"1.0\">\n<vtkMultiBlockDataSet>\n\
         <Block index=\"0\" name=\"fluid\">\n<DataSet index=\"0\" name=\"lower\" file=\"blocks/a.vtu\"/>\n\
         <Block index=\"1\"><DataSet index=\"0\" file=\"blocks/b.vtu\"/></Block>\n</Block>\n\
         <DataSet index=\"1\" name=\"empty\"/>\n</vtkMultiBlockDataSet>\n</VTKFile>\n",
    )
    .unwrap();
    let series = open(&vtm);
    assert_eq!(series.kind(), SeriesKind::MultiBlock);
    let names: Vec<&str> = series.blocks().iter().map(|b| b.name.as_str()).collect();
    assert_eq!(names, ["fluid/lower", "fluid/Block1/DataSet0"]);
    let (merged, _) = read_all(&series, 0);
    assert_eq!(merged.points().len(), mesh.points().len());
    assert_eq!(shape(&merged), shape(&mesh));
    // A block whose file is missing.
    std::fs::remove_file(dir.path().join("blocks/b.vtu")).unwrap();
    let e = Series::open(&vtm, &SeriesOptions::default()).unwrap_err();
    assert!(e.message.contains("\"blocks/b.vtu\", which does not exist") && e.location.is_some(), "{e}");
}

#[test]
fn pvd_steps_have_their_times_fields_and_shared_geometry() {
    let dir = tempfile::tempdir().unwrap();
    let n = box_mesh(0.0).tets().len();
    for (k, shift) in [0.0, 10.0, 20.0].iter().enumerate() {
        let mut mesh = box_mesh(*shift);
        if k == 2 {
            // The last step's mesh has moved a point.
            let mut points = mesh.points().to_vec();
            points[5][2] += 0.125;
            let fields = mesh.fields().to_vec();
            mesh = Mesh::new(points, mesh.tets().to_vec()).unwrap();
            fields.into_iter().for_each(|f| mesh.add_field(f).unwrap());
        }
        write_piece(&dir.path().join(format!("s{k}_0.vtu")), &mesh, 0..30, 0..0);
        write_piece(&dir.path().join(format!("s{k}_1.vtu")), &mesh, 30..n, 0..0);
    }
    // Written out of time order, two parts per step.
    let pvd = dir.path().join("run.pvd");
    let mut datasets = String::new();
    for (k, t) in [(2, "2.5"), (0, "0"), (1, "1e-1")] {
        for part in 0..2 {
            datasets += &format!("<DataSet timestep=\"{t}\" part=\"{part}\" file=\"s{k}_{part}.vtu\"/>\n");
        }
    }
    std::fs::write(
        &pvd,
        format!("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n{datasets}</Collection>\n</VTKFile>\n"),
    )
    .unwrap();
    let series = open(&pvd);
    let times: Vec<Option<f64>> = series.steps().iter().map(|s| s.time).collect();
    assert_eq!(times, [Some(0.0), Some(0.1), Some(2.5)]);
    assert_eq!(series.pieces(), 2);
    assert_eq!(series.steps()[1].files, [dir.path().join("s1_0.vtu"), dir.path().join("s1_1.vtu")]);
    let meshes: Vec<Mesh> = (0..3).map(|s| read_all(&series, s).0).collect();
    for (k, shift) in [0.0, 10.0, 20.0].iter().enumerate() {
        let f = &meshes[k].field("f").unwrap().values;
        let p = meshes[k].points()[0];
        assert_eq!(f[0], p[0] + 2.0 * p[1] + 3.0 * p[2] + shift, "step {k}");
    }
    assert!(same_geometry(&meshes[0], &meshes[1]));
    assert_eq!(GeometryKey::of(&meshes[0]), GeometryKey::of(&meshes[1]));
    assert!(!same_geometry(&meshes[1], &meshes[2]), "a moved point changes the geometry");
    assert_ne!(GeometryKey::of(&meshes[1]), GeometryKey::of(&meshes[2]));
    // Step out of range, and a .pvd pointing at nothing.
    let e = series.read_step(3, &AtomicBool::new(false)).unwrap_err();
    assert!(e.message.contains("step 3 is out of range: the series has 3 steps"), "{e}");
    std::fs::write(&pvd, "<VTKFile type=\"Collection\">\n<Collection>\n<DataSet timestep=\"0\" file=\"nope.vtu\"/>\n</Collection>\n</VTKFile>").unwrap();
    let e = Series::open(&pvd, &SeriesOptions::default()).unwrap_err();
    assert_eq!(e.location, Some(tetray_io::Location::Line(3)), "{e}");
    assert!(e.message.contains("\"nope.vtu\", which does not exist"), "{e}");
    std::fs::write(&pvd, "<VTKFile type=\"Collection\">\n<Collection>\n</Collection>\n</VTKFile>").unwrap();
    let e = Series::open(&pvd, &SeriesOptions::default()).unwrap_err();
    assert!(e.message.contains("names no <DataSet> file"), "{e}");
    std::fs::write(&pvd, "<VTKFile type=\"Collection\">\n<Collection>\n<DataSet timestep=\"soon\" file=\"s0_0.vtu\"/></Collection></VTKFile>").unwrap();
    let e = Series::open(&pvd, &SeriesOptions::default()).unwrap_err();
    assert!(e.message.contains("timestep to be a finite number, found \"soon\""), "{e}");
}

#[test]
fn numbered_files_sort_by_number_and_single_steps_read_as_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = box_mesh(0.0);
    let n = mesh.tets().len();
    let mut written: Vec<PathBuf> = Vec::new();
    for k in [10, 2, 1] {
        let path = dir.path().join(format!("a_{k}.vtu"));
        write_piece(&path, &box_mesh(k as f64), 0..n, 0..0);
        written.push(path);
    }
    std::fs::write(dir.path().join("a_3.txt"), "not part of the series").unwrap();
    let series = open(&dir.path().join("a_*.vtu"));
    assert_eq!(series.kind(), SeriesKind::Numbered);
    let labels: Vec<&str> = series.steps().iter().map(|s| s.label.as_str()).collect();
    assert_eq!(labels, ["a_1.vtu", "a_2.vtu", "a_10.vtu"]);
    let times: Vec<Option<f64>> = series.steps().iter().map(|s| s.time).collect();
    assert_eq!(times, [Some(1.0), Some(2.0), Some(10.0)]);
    // A step of one file is that file, as tetray_io::read reads it.
    let (step, _) = read_all(&series, 2);
    let alone = tetray_io::read(&written[0], &tetray_io::ReadOptions::default()).unwrap();
    assert_eq!((step.points(), step.tets(), step.fields()), (alone.points(), alone.tets(), alone.fields()));
    // printf patterns, with and without a width.
    for (k, name) in [(3, "flow.0003.vtu"), (12, "flow.0012.vtu"), (7, "flow.07.vtu")] {
        write_piece(&dir.path().join(name), &box_mesh(k as f64), 0..n, 0..0);
    }
    let fixed = open(&dir.path().join("flow.%04d.vtu"));
    assert_eq!(fixed.steps().iter().map(|s| s.time.unwrap()).collect::<Vec<_>>(), [3.0, 12.0]);
    let any = open(&dir.path().join("flow.%d.vtu"));
    assert_eq!(any.steps().iter().map(|s| s.time.unwrap()).collect::<Vec<_>>(), [3.0, 7.0, 12.0]);
    // A pattern that matches nothing.
    let e = Series::open(&dir.path().join("b_*.vtu"), &SeriesOptions::default()).unwrap_err();
    assert!(e.message.contains("the pattern matches no file"), "{e}");
    assert!(e.file.ends_with("b_*.vtu"), "{e}");
    let e = Series::open(&dir.path().join("missing.vtu"), &SeriesOptions::default()).unwrap_err();
    assert!(e.message.starts_with("cannot read the file"), "{e}");
}

#[test]
fn cancelled_steps_say_so() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = box_mesh(0.0);
    write_piece(&dir.path().join("one.vtu"), &mesh, 0..mesh.tets().len(), 0..0);
    let series = open(&dir.path().join("one.vtu"));
    assert_eq!((series.kind(), series.steps().len(), series.pieces()), (SeriesKind::Single, 1, 1));
    let e = series.read_step(0, &AtomicBool::new(true)).unwrap_err();
    assert!(e.cancelled, "{e}");
}

#[test]
fn every_gmsh_time_step_is_a_step() {
    let dir = tempfile::tempdir().unwrap();
    let mut msh = String::from(
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n5\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n5 1 1 1\n$EndNodes\n\
         $Elements\n2\n1 4 2 1 1 1 2 3 4\n2 4 2 1 1 2 3 4 5\n$EndElements\n\
         $ElementData\n1\n\"p\"\n1\n0.0\n3\n0\n1\n2\n1 100\n2 200\n$EndElementData\n",
    );
    // Written out of step order: steps 2, 0, 1 at times 1.0, 0.0, 0.5.
    for (step, time) in [(2, 1.0), (0, 0.0), (1, 0.5)] {
        msh += &format!("$NodeData\n1\n\"T\"\n1\n{time}\n3\n{step}\n1\n5\n");
        for node in 1..=5 {
            msh += &format!("{node} {}\n", 10 * step + node);
        }
        msh += "$EndNodeData\n";
    }
    let path = dir.path().join("steps.msh");
    std::fs::write(&path, msh).unwrap();
    let series = open(&path);
    assert_eq!(series.kind(), SeriesKind::Msh);
    let times: Vec<Option<f64>> = series.steps().iter().map(|s| s.time).collect();
    assert_eq!(times, [Some(0.0), Some(0.5), Some(1.0)]);
    for step in 0..3 {
        let (mesh, report) = read_all(&series, step);
        let expected: Vec<f64> = (1..=5).map(|node| (10 * step + node) as f64).collect();
        assert_eq!(mesh.field("T").unwrap().values, expected, "step {step}");
        // `p` is given at step 0 only: later steps carry it, and say so.
        assert_eq!(mesh.field("p").unwrap().values, [100.0, 200.0], "step {step}");
        let carried = report.warnings.iter().any(|w| w.contains("view 'p' has no values at step"));
        assert_eq!(carried, step > 0, "{report:?}");
    }
    assert!(same_geometry(&read_all(&series, 0).0, &read_all(&series, 2).0));
    // A plain read still takes the last section of each view in the file (step 1 here).
    let last = tetray_io::read(&path, &tetray_io::ReadOptions::default()).unwrap();
    assert_eq!(last.field("T").unwrap().values, [11.0, 12.0, 13.0, 14.0, 15.0]);
}
