//! Multi-grid PLOT3D files: every zone read, IBLANK applied per zone, abutting zones joined, overlapping
//! ones kept apart, each zone's Q block; a grid with a series of Q files; truncated and fully blanked
//! files refused with the file and the byte. The NASA LOX post (../shared/data, skipped when absent) split
//! into two zones reads back as the single-zone file.

use std::collections::BTreeSet;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use tetray::Mesh;
use tetray_io::plot3d;
use tetray_io::series::{same_geometry, Series, SeriesKind, SeriesOptions};

#[derive(Clone)]
struct Zone {
    dims: [usize; 3],
    points: Vec<[f64; 3]>,
    iblank: Vec<i32>,
}

/// A zone of `dims` points from `origin` with spacing 0.5 (exact in float32), IBLANK 1 everywhere.
fn zone(dims: [usize; 3], origin: [f64; 3]) -> Zone {
    let mut points = Vec::new();
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                points.push([origin[0] + 0.5 * i as f64, origin[1] + 0.5 * j as f64, origin[2] + 0.5 * k as f64]);
            }
        }
    }
    Zone { dims, iblank: vec![1; points.len()], points }
}

#[derive(Clone, Copy, Debug)]
struct Layout {
    big_endian: bool,
    markers: bool,
    real: usize,
    iblank: bool,
    block_count: bool,
}

impl Layout {
    fn int(&self, v: i64) -> Vec<u8> {
        if self.big_endian {
            (v as i32).to_be_bytes().to_vec()
        } else {
            (v as i32).to_le_bytes().to_vec()
        }
    }
    fn real(&self, v: f64) -> Vec<u8> {
        match (self.big_endian, self.real) {
            (true, 4) => (v as f32).to_be_bytes().to_vec(),
            (false, 4) => (v as f32).to_le_bytes().to_vec(),
            (true, _) => v.to_be_bytes().to_vec(),
            (false, _) => v.to_le_bytes().to_vec(),
        }
    }
    fn record(&self, out: &mut Vec<u8>, body: Vec<u8>) {
        if self.markers {
            out.extend(self.int(body.len() as i64));
        }
        let len = body.len();
        out.extend(body);
        if self.markers {
            out.extend(self.int(len as i64));
        }
    }
    fn header(&self, out: &mut Vec<u8>, dims: &[[usize; 3]]) {
        if self.block_count {
            self.record(out, self.int(dims.len() as i64));
        }
        self.record(out, dims.iter().flatten().flat_map(|&d| self.int(d as i64)).collect());
    }

    fn grid(&self, zones: &[Zone]) -> Vec<u8> {
        let mut out = Vec::new();
        self.header(&mut out, &zones.iter().map(|z| z.dims).collect::<Vec<_>>());
        for z in zones {
            let mut body = Vec::new();
            for axis in 0..3 {
                z.points.iter().for_each(|p| body.extend(self.real(p[axis])));
            }
            if self.iblank {
                z.iblank.iter().for_each(|&b| body.extend(self.int(b as i64)));
            }
            self.record(&mut out, body);
        }
        out
    }

    /// A Q file whose five variables at each point are functions of its coordinates (so zones agree
    /// where they share points) times `scale`.
    fn solution(&self, zones: &[Zone], scale: f64) -> Vec<u8> {
        let mut out = Vec::new();
        self.header(&mut out, &zones.iter().map(|z| z.dims).collect::<Vec<_>>());
        for z in zones {
            self.record(&mut out, [0.5, 0.0, 1e6, scale].iter().flat_map(|&v| self.real(v)).collect());
            let mut body = Vec::new();
            for variable in 0..5 {
                z.points.iter().for_each(|p| {
                    body.extend(self.real(scale * (1.0 + variable as f64 + p[0] + 2.0 * p[1] + 4.0 * p[2])))
                });
            }
            self.record(&mut out, body);
        }
        out
    }
}

fn layouts() -> Vec<Layout> {
    let mut out = Vec::new();
    for big_endian in [true, false] {
        for markers in [false, true] {
            for real in [4, 8] {
                for iblank in [false, true] {
                    out.push(Layout { big_endian, markers, real, iblank, block_count: true });
                }
            }
        }
    }
    out
}

/// The tetrahedra as sets of corner coordinates (order-free), with their density at each corner.
fn shape(mesh: &Mesh) -> BTreeSet<Vec<[u64; 4]>> {
    let density = mesh.field("density").ok().map(|f| &f.values);
    mesh.tets()
        .iter()
        .map(|t| {
            let mut corners: Vec<[u64; 4]> = t
                .iter()
                .map(|&v| {
                    let [x, y, z] = mesh.points()[v as usize].map(f64::to_bits);
                    [x, y, z, density.map_or(0, |d| d[v as usize].to_bits())]
                })
                .collect();
            corners.sort();
            corners
        })
        .collect()
}

fn used_points(mesh: &Mesh) -> usize {
    mesh.tets().iter().flatten().collect::<BTreeSet<_>>().len()
}

#[test]
fn overlapping_zones_with_iblank_equal_the_zones_read_alone() {
    let mut a = zone([4, 3, 3], [0.0, 0.0, 0.0]);
    a.iblank[0] = 0; // a corner: its one hexahedron goes
    let mut b = zone([3, 3, 4], [0.25, 0.25, 0.25]); // overlaps a, shares no point with it
    b.iblank[4] = -1; // fringe points (interpolated from zone 1): kept
    b.iblank[5] = 2;
    b.iblank[13] = 0; // the centre of the 3 x 3 x 4 grid's second layer: all 8 hexahedra around it go
    for layout in layouts() {
        let grid = layout.grid(&[a.clone(), b.clone()]);
        let q = layout.solution(&[a.clone(), b.clone()], 1.0);
        let (mesh, report) = plot3d::read_bytes_with_report(&grid, "two.x", Some((&q, "two.q"))).unwrap();
        let hexes_a = if layout.iblank { 12 - 1 } else { 12 };
        let hexes_b = if layout.iblank { 12 - 8 } else { 12 };
        assert_eq!(mesh.tets().len(), 5 * (hexes_a + hexes_b), "{layout:?}");
        assert_eq!(report.cell_counts, [("hexahedron".to_string(), hexes_a + hexes_b)], "{layout:?}");
        assert!(report.warnings.iter().any(|w| w.contains("2 of the grid's 2 zones read")), "{report:?}");
        assert_eq!(mesh.points().len(), used_points(&mesh), "no unused points after merging");
        // The same zones written as single-zone files, read alone.
        let mut alone = BTreeSet::new();
        let mut points = 0;
        for z in [&a, &b] {
            let single = Layout { block_count: false, ..layout };
            let g = single.grid(std::slice::from_ref(z));
            let q = single.solution(std::slice::from_ref(z), 1.0);
            let m = plot3d::read_bytes(&g, "one.x", Some((&q, "one.q"))).unwrap();
            points += used_points(&m);
            alone.extend(shape(&m));
        }
        assert_eq!(shape(&mesh), alone, "{layout:?}");
        assert_eq!(mesh.points().len(), points, "overlapping zones share no point: nothing welded");
        // Unblanked, the engine sees two pieces that overlap, and so merges their rays' segments by depth.
        // (Blanked, zone b keeps only its top layer, above zone a.)
        let scene = tetray::Scene::new(mesh.clone()).unwrap();
        assert_eq!(scene.topology.pieces_may_overlap(), !layout.iblank, "{layout:?}");
        assert!(scene.topology.connected_pieces() >= 2, "{layout:?}");
        // One zone alone.
        let (only_b, _) = plot3d::read_zones(&grid, "two.x", Some((&q, "two.q")), Some(1)).unwrap();
        assert_eq!(only_b.tets().len(), 5 * hexes_b);
        let e = plot3d::read_zones(&grid, "two.x", None, Some(2)).unwrap_err();
        assert!(e.message.contains("zone 2 is out of range: the grid has 2 zones (0 to 1)"), "{e}");
    }
}

#[test]
fn abutting_zones_are_joined_where_points_and_fields_agree() {
    // b starts on a's last i-plane (9 points shared), at an even i (4), so that the 5-tetrahedron split of
    // the hexahedra on both sides cuts the interface quads along the same diagonals.
    let a = zone([5, 3, 3], [0.0, 0.0, 0.0]);
    let b = zone([3, 3, 3], [2.0, 0.0, 0.0]);
    let layout = Layout { big_endian: true, markers: false, real: 4, iblank: false, block_count: true };
    let grid = layout.grid(&[a.clone(), b.clone()]);
    let q = layout.solution(&[a.clone(), b.clone()], 1.0);
    let mesh = plot3d::read_bytes(&grid, "g", Some((&q, "q"))).unwrap();
    assert_eq!(mesh.points().len(), 45 + 27 - 9);
    // Conforming: the joined box (3 x 1 x 1 in steps of 0.5) has the boundary of one 6 x 2 x 2 grid.
    let boundary = tetray::topology::Topology::build(&mesh).unwrap().boundary_faces().len();
    assert_eq!(boundary, 2 * 2 * (6 * 2 + 6 * 2 + 2 * 2));
    // Fields that disagree at the interface keep the zones apart there.
    let mut q = q;
    let last = q.len() - 4;
    q[last..].copy_from_slice(&99.0f32.to_be_bytes()); // zone b's last energy value: its (2, 2, 2) corner
    let apart = plot3d::read_bytes(&grid, "g", Some((&q, "q"))).unwrap();
    assert_eq!(apart.points().len(), 45 + 27 - 9, "the changed point is not on the interface");
    let mut q = layout.solution(&[a, b.clone()], 1.0);
    let interface_energy = q.len() - 4 * 27; // zone b's energy block starts with point (0, 0, 0): shared
    q[interface_energy..interface_energy + 4].copy_from_slice(&99.0f32.to_be_bytes());
    let apart = plot3d::read_bytes(&grid, "g", Some((&q, "q"))).unwrap();
    assert_eq!(apart.points().len(), 45 + 27 - 8);
}

#[test]
fn truncated_and_fully_blanked_multi_grids_are_refused() {
    let a = zone([4, 3, 3], [0.0, 0.0, 0.0]);
    let b = zone([3, 3, 4], [5.0, 0.0, 0.0]);
    for markers in [false, true] {
        let layout = Layout { big_endian: false, markers, real: 4, iblank: false, block_count: true };
        let mut grid = layout.grid(&[a.clone(), b.clone()]);
        grid.truncate(grid.len() - 20);
        let e = plot3d::read_bytes(&grid, "cut.x", None).map(|m| m.points().len()).unwrap_err();
        assert_eq!(e.file, "cut.x");
        assert!(e.message.contains("zone 1 of the 2 zones the header lists (3 x 3 x 4 points) is truncated"), "{e}");
        let header = if markers { 12 + 8 + 24 } else { 4 + 24 };
        let zone_a = if markers { 8 + 36 * 12 } else { 36 * 12 };
        assert_eq!(e.location, Some(tetray_io::Location::Byte(header + zone_a)), "{e}");
    }
    let layout = Layout { big_endian: false, markers: true, real: 8, iblank: true, block_count: true };
    let (mut a0, mut b0) = (a.clone(), b.clone());
    a0.iblank = vec![0; 36];
    let (_, report) = plot3d::read_bytes_with_report(&layout.grid(&[a0.clone(), b0.clone()]), "g", None).unwrap();
    assert!(report.warnings.iter().any(|w| w.contains("IBLANK removes every hexahedron of zone 0")), "{report:?}");
    b0.iblank = vec![0; 36];
    let e = plot3d::read_bytes(&layout.grid(&[a0, b0]), "g", None).unwrap_err();
    assert!(e.message.contains("IBLANK removes every hexahedron of every zone"), "{e}");
    // A solution for another number of zones.
    let grid = layout.grid(&[a.clone(), b.clone()]);
    let q = layout.solution(&[a], 1.0);
    let e = plot3d::read_bytes(&grid, "g", Some((&q, "one.q"))).unwrap_err();
    assert_eq!(e.file, "one.q");
    assert!(e.message.contains("expected a PLOT3D solution for the grid's 2 zones"), "{e}");
}

#[test]
fn a_grid_with_a_series_of_q_files() {
    let dir = tempfile::tempdir().unwrap();
    let zones = [zone([4, 3, 3], [0.0, 0.0, 0.0]), zone([3, 3, 4], [0.25, 0.25, 0.25])];
    let layout = Layout { big_endian: true, markers: true, real: 4, iblank: true, block_count: true };
    std::fs::write(dir.path().join("grid.x"), layout.grid(&zones)).unwrap();
    for k in [10, 1, 2] {
        std::fs::write(dir.path().join(format!("flow_{k}.q")), layout.solution(&zones, k as f64)).unwrap();
    }
    let options = SeriesOptions { q_file: Some(dir.path().join("flow_*.q")), ..Default::default() };
    let series = Series::open(&dir.path().join("grid.x"), &options).unwrap();
    assert_eq!(series.kind(), SeriesKind::Plot3d);
    assert_eq!(series.steps().iter().map(|s| s.time.unwrap()).collect::<Vec<_>>(), [1.0, 2.0, 10.0]);
    assert_eq!(series.pieces(), 2);
    assert_eq!(series.blocks()[1].name, "zone 1 (3 x 3 x 4)");
    let read = |k| series.read_step(k, &AtomicBool::new(false)).unwrap().0;
    let (first, last) = (read(0), read(2));
    assert!(same_geometry(&first, &last));
    let density = |m: &Mesh| m.field("density").unwrap().values[0];
    assert_eq!((density(&first), density(&last)), (1.0, 10.0));
    // Zone 1 alone, and a zone that is not there.
    let options = SeriesOptions { piece: Some(1), q_file: Some(dir.path().join("flow_%d.q")) };
    let one = Series::open(&dir.path().join("grid.x"), &options).unwrap();
    assert_eq!(one.read_step(1, &AtomicBool::new(false)).unwrap().0.tets().len(), 12 * 5);
    let options = SeriesOptions { piece: Some(5), ..Default::default() };
    let e = Series::open(&dir.path().join("grid.x"), &options).unwrap_err();
    assert!(e.message.contains("zone 5 is out of range: there are 2 zones"), "{e}");
    let options = SeriesOptions { q_file: Some(dir.path().join("none_*.q")), ..Default::default() };
    let e = Series::open(&dir.path().join("grid.x"), &options).unwrap_err();
    assert!(e.message.contains("the pattern matches no file"), "{e}");
}

/// Reads big-endian int32 at `at`.
fn be_i32(b: &[u8], at: usize) -> i32 {
    i32::from_be_bytes(b[at..at + 4].try_into().unwrap())
}

#[test]
fn lox_post_split_into_two_zones_reads_as_the_single_zone_file() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/lox_post");
    let (xyz, q) = (dir.join("postxyz.bin"), dir.join("postq.bin"));
    if !xyz.exists() || !q.exists() {
        eprintln!("skipped: {} is absent (see shared/data/README.md)", dir.display());
        return;
    }
    let single = tetray_io::read_plot3d(&xyz, Some(&q)).unwrap();
    // Big-endian float32 with IBLANK, no markers, no block count: ni nj nk, x, y, z, IBLANK.
    let grid = std::fs::read(&xyz).unwrap();
    let solution = std::fs::read(&q).unwrap();
    let dims = [0, 1, 2].map(|k| be_i32(&grid, 4 * k) as usize);
    let n = dims.iter().product::<usize>();
    // Split along i at an even plane (so every hexahedron keeps its split parity), sharing that plane.
    let cut = 2 * (dims[0] / 4);
    let ranges = [0..cut + 1, cut..dims[0]];
    let pick = |block: &[u8], size: usize, range: &std::ops::Range<usize>| -> Vec<u8> {
        let mut out = Vec::new();
        for jk in 0..n / dims[0] {
            for i in range.clone() {
                let at = (jk * dims[0] + i) * size;
                out.extend_from_slice(&block[at..at + size]);
            }
        }
        out
    };
    let mut two = 2i32.to_be_bytes().to_vec();
    let mut two_q = two.clone();
    for r in &ranges {
        for d in [r.len(), dims[1], dims[2]] {
            two.extend((d as i32).to_be_bytes());
            two_q.extend((d as i32).to_be_bytes());
        }
    }
    for r in &ranges {
        for block in 0..4 {
            two.extend(pick(&grid[12 + block * 4 * n..12 + (block + 1) * 4 * n], 4, r));
        }
        two_q.extend_from_slice(&solution[12..28]);
        for variable in 0..5 {
            two_q.extend(pick(&solution[28 + variable * 4 * n..28 + (variable + 1) * 4 * n], 4, r));
        }
    }
    let (zones, report) = plot3d::read_bytes_with_report(&two, "two.x", Some((&two_q, "two.q"))).unwrap();
    assert!(report.warnings.iter().any(|w| w.contains("2 of the grid's 2 zones")), "{report:?}");
    assert_eq!(zones.tets().len(), single.tets().len());
    assert_eq!(zones.points().len(), used_points(&single), "the shared plane is welded");
    assert_eq!(shape(&zones), shape(&single));
}
