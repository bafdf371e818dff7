//! `tetray::cells` on whole meshes: hexahedra, voxels, wedges, pyramids, tetrahedra and collapsed
//! hexahedra filling a box, numbered in a shuffled order. The split must be conforming (every interior
//! face shared by exactly two tets, so the boundary is exactly the box's squares, two triangles each), fill
//! the box's volume with positive tets, and render like the box built from tets by hand.

mod reference;

use reference::{pixel_ray, Ray};
use tetray::camera::{Camera, Orbit, Projection};
use tetray::cells::{split_hexahedron, tetrahedralize, vtk};
use tetray::frame::ImageSize;
use tetray::topology::Topology;
use tetray::transfer::{ColorNode, OpacityNode, TransferFunction};
use tetray::{Field, Mesh, RenderSettings, Scene};

/// What fills one unit cube of the grid.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Fill {
    Hexahedron,
    Voxel,
    /// Six pyramids on the cube's faces with their apex at its centre (a point of its own).
    Pyramids,
    /// The cube given as tetrahedra (cut by the same rule, so that it conforms).
    Tetrahedra,
    /// Two wedges cut along the diagonal (0,0)-(1,1) of the xy square; only in wedge columns.
    Wedges,
    /// The same two wedges written as hexahedra that repeat two corners each.
    CollapsedWedges,
}

/// Cells in VTK form.
struct Cells {
    points: Vec<[f64; 3]>,
    types: Vec<u8>,
    offsets: Vec<usize>,
    connectivity: Vec<u32>,
}

impl Cells {
    fn push(&mut self, cell_type: u8, nodes: &[u32]) {
        self.types.push(cell_type);
        self.connectivity.extend_from_slice(nodes);
        self.offsets.push(self.connectivity.len());
    }
}

/// A small deterministic generator (xorshift).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

/// The box `[0, n]` of unit cubes, filled by `fill(i, j, k)`, with its point ids shuffled by `seed`
/// (seed 0: grid order, x fastest).
fn build(n: [usize; 3], seed: u64, fill: impl Fn(usize, usize, usize) -> Fill) -> Cells {
    let [nx, ny, nz] = n;
    // Grid point (i, j, k) has id perm[i + (nx + 1) (j + (ny + 1) k)]: a shuffle, decided before any cell
    // is made, since the rule reads the final ids (cube centres are numbered after the grid points).
    let grid_points = (nx + 1) * (ny + 1) * (nz + 1);
    let mut perm: Vec<u32> = (0..grid_points as u32).collect();
    let mut rng = Rng(seed | 1);
    if seed != 0 {
        for i in (1..perm.len()).rev() {
            perm.swap(i, (rng.next() % (i as u64 + 1)) as usize);
        }
    }
    let id = |i: usize, j: usize, k: usize| perm[i + (nx + 1) * (j + (ny + 1) * k)];
    let mut c =
        Cells { points: vec![[0.0; 3]; grid_points], types: Vec::new(), offsets: vec![0], connectivity: Vec::new() };
    for k in 0..=nz {
        for j in 0..=ny {
            for i in 0..=nx {
                c.points[id(i, j, k) as usize] = [i as f64, j as f64, k as f64];
            }
        }
    }
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let corner = |d: usize| id(i + (d & 1), j + ((d >> 1) & 1), k + (d >> 2));
                // VTK hexahedron order from the x-fastest corner bits.
                let hex = [0, 1, 3, 2, 4, 5, 7, 6].map(corner);
                let p = |x: usize, y: usize, z: usize| corner(x + 2 * y + 4 * z);
                match fill(i, j, k) {
                    Fill::Hexahedron => c.push(vtk::HEXAHEDRON, &hex),
                    Fill::Voxel => c.push(vtk::VOXEL, &(0..8).map(corner).collect::<Vec<_>>()),
                    Fill::Tetrahedra => {
                        for t in split_hexahedron(hex) {
                            c.push(vtk::TETRA, &t);
                        }
                    }
                    Fill::Pyramids => {
                        let centre = c.points.len() as u32;
                        c.points.push([i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5]);
                        // The hexahedron's faces wound outwards, reversed: a VTK pyramid's base faces its apex.
                        for f in [[0, 4, 7, 3], [1, 2, 6, 5], [0, 1, 5, 4], [3, 7, 6, 2], [0, 3, 2, 1], [4, 5, 6, 7]] {
                            let base = [hex[f[3]], hex[f[2]], hex[f[1]], hex[f[0]]];
                            c.push(vtk::PYRAMID, &[base[0], base[1], base[2], base[3], centre]);
                        }
                    }
                    Fill::Wedges => {
                        // VTK's wedge: triangle 0-1-2 faces away from 3-4-5, so the bottom runs clockwise.
                        c.push(vtk::WEDGE, &[p(0, 0, 0), p(1, 1, 0), p(1, 0, 0), p(0, 0, 1), p(1, 1, 1), p(1, 0, 1)]);
                        c.push(vtk::WEDGE, &[p(0, 0, 0), p(0, 1, 0), p(1, 1, 0), p(0, 0, 1), p(0, 1, 1), p(1, 1, 1)]);
                    }
                    Fill::CollapsedWedges => {
                        let (a, b, cc, d) = (p(0, 0, 0), p(1, 0, 0), p(1, 1, 0), p(0, 1, 0));
                        let (e, f, g, h) = (p(0, 0, 1), p(1, 0, 1), p(1, 1, 1), p(0, 1, 1));
                        c.push(vtk::HEXAHEDRON, &[a, b, cc, cc, e, f, g, g]);
                        c.push(vtk::HEXAHEDRON, &[a, cc, d, d, e, g, h, h]);
                    }
                }
            }
        }
    }
    c
}

/// Wedge columns: (i, j) columns whose cubes are all wedge pairs, so their triangles meet triangles.
fn wedge_column(i: usize, j: usize) -> bool {
    (i + 2 * j) % 3 == 1
}

/// A named box of `n` cubes and what fills each cube.
type Filled = (&'static str, [usize; 3], Box<dyn Fn(usize, usize, usize) -> Fill>);

fn meshes() -> Vec<Filled> {
    vec![
        ("hexahedra", [4, 3, 3], Box::new(|i, j, k| if (i + j + k) % 4 == 0 { Fill::Voxel } else { Fill::Hexahedron })),
        (
            "wedges",
            [3, 3, 4],
            Box::new(|i, j, k| if (i + j * k) % 3 == 0 { Fill::CollapsedWedges } else { Fill::Wedges }),
        ),
        ("pyramids", [3, 2, 3], Box::new(|_, _, _| Fill::Pyramids)),
        (
            "mixed",
            [5, 4, 3],
            Box::new(|i, j, k| {
                if wedge_column(i, j) {
                    return if (i + k) % 2 == 0 { Fill::Wedges } else { Fill::CollapsedWedges };
                }
                [Fill::Hexahedron, Fill::Pyramids, Fill::Voxel, Fill::Tetrahedra][(i * 7 + j * 3 + k * 5) % 4]
            }),
        ),
    ]
}

fn split_mesh(cells: &Cells) -> Mesh {
    let split = tetrahedralize(&cells.types, &cells.offsets, &cells.connectivity).unwrap();
    Mesh::new(cells.points.clone(), split.tets).unwrap()
}

#[test]
fn every_mesh_splits_conformingly_under_any_numbering() {
    for (name, n, fill) in meshes() {
        let [nx, ny, nz] = n;
        for seed in [0, 1, 0x9e3779b97f4a7c15, 12345, 777] {
            let cells = build(n, seed, &fill);
            let split = tetrahedralize(&cells.types, &cells.offsets, &cells.connectivity).unwrap();
            if name == "wedges" || name == "mixed" {
                assert!(split.degenerate_tets > 0, "{name}: the collapsed hexahedra lose their flat tets");
            }
            let tets = split.tets.len();
            let mesh = Mesh::new(cells.points.clone(), split.tets).unwrap();
            let topology = Topology::build(&mesh).unwrap_or_else(|e| panic!("{name} seed {seed}: {e}"));
            // No crack and no overlap: the boundary is the box's unit squares, two triangles each.
            let squares = 2 * (nx * ny + ny * nz + nx * nz);
            assert_eq!(topology.boundary_faces().len(), 2 * squares, "{name} seed {seed}");
            assert_eq!(topology.connected_pieces(), 1, "{name} seed {seed}");
            // Every tet positive (cells valid in VTK's convention give positive tets), the box's volume.
            let volume6: Vec<f64> = (0..tets).map(|c| mesh.signed_volume6(c)).collect();
            assert!(volume6.iter().all(|&v| v > 0.0), "{name} seed {seed}: a flat or inverted tet");
            let volume: f64 = volume6.iter().sum::<f64>() / 6.0;
            assert!((volume - (nx * ny * nz) as f64).abs() < 1e-9, "{name} seed {seed}: volume {volume}");
        }
    }
}

fn tf(color: &[(f64, [f64; 3])], opacity: &[(f64, f64)]) -> TransferFunction {
    TransferFunction::new(
        color.iter().map(|&(u, rgb)| ColorNode { u, rgb }).collect(),
        opacity.iter().map(|&(u, opacity)| OpacityNode { u, opacity }).collect(),
    )
    .unwrap()
}

fn views(bounds: &tetray::mesh::Bounds) -> Vec<Camera> {
    [(30.0, 20.0, false), (-70.0, 35.0, true), (140.0, -25.0, false), (10.0, 80.0, true)]
        .into_iter()
        .map(|(azimuth_deg, elevation_deg, orthographic)| {
            let orbit = Orbit { azimuth_deg, elevation_deg, orthographic, ..Orbit::default() };
            Camera::orbit(bounds, &orbit).unwrap()
        })
        .collect()
}

fn render(mesh: Mesh, field: Vec<f64>, camera: Camera, transfer: &TransferFunction) -> Vec<[f32; 4]> {
    let scene = Scene::new(mesh.with_field(Field::point("s", field)).unwrap()).unwrap();
    let mut settings = RenderSettings::new(camera, ImageSize { width: 36, height: 30 });
    settings.field = Some("s".into());
    settings.transfer = transfer.clone();
    settings.range = Some((0.0, 6.0));
    settings.unit_distance = Some(1.0);
    settings.options.early_termination = None;
    let rendered = scene.render(&settings, Default::default()).unwrap();
    assert_eq!(rendered.stats.rays.failed_rays, 0);
    rendered.image.pixels
}

#[test]
fn split_meshes_render_like_the_box_built_from_tets_by_hand() {
    // A linear field is interpolated exactly by every tetrahedralization, so any two splits of the same
    // box give the same picture (to rounding), whatever the transfer function.
    let linear = |p: [f64; 3]| 0.3 * p[0] + 0.5 * p[1] + 0.7 * p[2];
    let transfer = tf(
        &[(0.0, [0.1, 0.2, 0.9]), (0.4, [0.9, 0.3, 0.1]), (1.0, [1.0, 1.0, 0.4])],
        &[(0.0, 0.05), (0.5, 0.6), (1.0, 0.2)],
    );
    let mut worst = 0.0f32;
    for (name, n, fill) in meshes() {
        let [nx, ny, nz] = n;
        // By hand: the structured grid's 5-tet split (mirrored by parity), in grid order.
        let points: Vec<[f64; 3]> = (0..(nx + 1) * (ny + 1) * (nz + 1))
            .map(|v| [(v % (nx + 1)) as f64, (v / (nx + 1) % (ny + 1)) as f64, (v / ((nx + 1) * (ny + 1))) as f64])
            .collect();
        let by_hand =
            Mesh::new(points, tetray::structured::structured_tets([nx + 1, ny + 1, nz + 1], |_, _, _| true)).unwrap();
        let cells = build(n, 0xdecaf, &fill);
        let split = split_mesh(&cells);
        for camera in views(&split.bounds()) {
            let a = render(by_hand.clone(), by_hand.points().iter().map(|&p| linear(p)).collect(), camera, &transfer);
            let b = render(split.clone(), split.points().iter().map(|&p| linear(p)).collect(), camera, &transfer);
            for (i, (p, q)) in a.iter().zip(&b).enumerate() {
                for c in 0..4 {
                    let d = (p[c] - q[c]).abs();
                    worst = worst.max(d);
                    assert!(d <= 1e-6, "{name}: pixel {i} channel {c}: by hand {p:?}, split {q:?}");
                }
            }
            assert!(a.iter().filter(|p| p[3] > 0.0).count() > 200, "{name}: the box is in view");
        }
    }
    eprintln!("split vs by-hand: largest difference {worst:e}");
}

/// The chord length of a ray through the box `[0, hi]` (slabs).
fn chord(ray: &Ray, hi: [f64; 3]) -> f64 {
    let (mut t0, mut t1) = (ray.t_min, f64::INFINITY);
    for ((&o, &d), &h) in ray.origin.iter().zip(&ray.dir).zip(&hi) {
        if d == 0.0 {
            if o <= 0.0 || o >= h {
                return 0.0;
            }
            continue;
        }
        let (a, b) = ((0.0 - o) / d, (h - o) / d);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t1 - t0).max(0.0)
}

#[test]
fn a_constant_hexahedral_mesh_gives_the_chord_length_law() {
    let (name, n, fill) = meshes().remove(0);
    let hi = n.map(|v| v as f64);
    let split = split_mesh(&build(n, 42, &fill));
    let rgb = [0.3, 0.6, 0.9];
    let opacity = 0.35; // per unit length, with unit distance 1
    let transfer = tf(&[(0.0, rgb)], &[(0.0, opacity)]);
    let mut cameras = views(&split.bounds());
    cameras.push(
        Camera::look_at(
            [2.03, 1.51, 9.0],
            [2.03, 1.51, 0.0],
            [0.0, 1.0, 0.0],
            Projection::Orthographic { parallel_scale: 2.6 },
        )
        .unwrap(),
    );
    let (mut inside, mut worst) = (0, 0.0f64);
    for camera in cameras {
        let image = render(split.clone(), vec![1.0; split.points().len()], camera, &transfer);
        for py in 0..30 {
            for px in 0..36 {
                let l = chord(&pixel_ray(&camera, 36, 30, px, py), hi);
                let alpha = -(-opacity * l).exp_m1();
                let got = image[(py * 36 + px) as usize];
                let e = (got[3] as f64 - alpha)
                    .abs()
                    .max((0..3).map(|c| (got[c] as f64 - rgb[c] * alpha).abs()).fold(0.0, f64::max));
                worst = worst.max(e);
                assert!(e <= 1e-6, "{name}: pixel ({px}, {py}): {got:?}, but L = {l} gives alpha {alpha}");
                inside += (l > 0.0) as usize;
            }
        }
    }
    assert!(inside > 2000, "{inside} pixels see the box");
    eprintln!("chord-length law on the split hexahedra: worst error {worst:e} over {inside} pixels");
}
