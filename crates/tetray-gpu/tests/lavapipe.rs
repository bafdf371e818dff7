//! The GPU walk against the CPU engine, on whatever adapter wgpu finds (CI: Mesa's lavapipe, installed by
//! `.ci/run`; without an adapter these tests fail, naming what is missing, rather than skip): certified
//! rays follow the CPU's cells exactly (the same number of steps and the same hash of the cell sequence),
//! the image is the CPU's within 1e-4 (and 1e-5 at the 99.9th percentile), maximum intensity projection
//! and the exact integral, fallback pixels are the CPU's bit for bit, for both projections; every sign
//! the certificate settles is the exact predicate's; grid-aligned views with rays through vertices and
//! edges, flat cells and a camera inside lose no ray; a mesh split over several bindings, a step budget
//! of a few cells and small chunks give the same walks and image; progressive frames report every pixel
//! once, and cancelling stops them.

use tetray::camera::{Camera, Orbit};
use tetray::frame::{Frame, ImageSize};
use tetray::integrate::IntegratorKind;
use tetray::walk::{walk_pixel, Flow, Segment};
use tetray::{RenderSettings, Scene};

fn gpu() -> tetray_gpu::Gpu {
    tetray_gpu::Gpu::new().unwrap_or_else(|e| panic!("{e}"))
}

/// The CPU walk's steps and cell-sequence hash for every pixel, as the shader computes them.
fn cpu_walks(scene: &Scene, settings: &RenderSettings) -> Vec<(u32, u32)> {
    let frame = Frame::new(&scene.mesh, &scene.topology, &settings.camera, settings.size);
    let (scalars, _) = scene.mapping(settings).unwrap();
    (0..settings.size.width as usize * settings.size.height as usize)
        .map(|p| {
            let (mut steps, mut hash) = (0u32, 0u32);
            walk_pixel(&frame, scalars, p, |seg: &Segment| {
                steps += 1;
                hash = hash.wrapping_mul(31).wrapping_add(seg.cell + 1);
                Flow::Continue
            });
            (steps, hash)
        })
        .collect()
}

fn check(name: &str, scene: &Scene, settings: &RenderSettings) -> (usize, usize) {
    let counts = check_on(&gpu(), name, scene, settings);
    assert!(counts.0 > 0, "{name}: no ray was certified");
    counts
}

/// [`check`] on a GPU of one's own options.
fn check_on(gpu: &tetray_gpu::Gpu, name: &str, scene: &Scene, settings: &RenderSettings) -> (usize, usize) {
    let results = gpu.walk_results(scene, settings).unwrap();
    let cpu = cpu_walks(scene, settings);
    let mut certified = 0;
    for (p, (r, c)) in results.iter().zip(&cpu).enumerate() {
        match r[0] {
            tetray_gpu::DONE => {
                certified += 1;
                assert_eq!((r[1], r[2]), *c, "{name}: pixel {p}: the GPU's cells differ from the CPU's");
            }
            tetray_gpu::EMPTY => assert_eq!(c.0, 0, "{name}: pixel {p}: the GPU found no entry, the CPU walked"),
            _ => {}
        }
    }
    let (image, stats) = gpu.render(scene, settings).unwrap();
    let single = scene.render(settings, Default::default()).unwrap().image;
    let mut errors = Vec::new();
    for (p, (a, b)) in image.pixels.iter().zip(&single.pixels).enumerate() {
        if results[p][0] == tetray_gpu::FALLBACK {
            assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits), "{name}: fallback pixel {p}");
        }
        errors.extend((0..4).map(|k| (a[k] - b[k]).abs()));
    }
    errors.sort_by(f32::total_cmp);
    let worst = errors.last().copied().unwrap_or(0.0);
    let p999 = errors[(errors.len() as f64 * 0.999) as usize - 1];
    eprintln!(
        "{name} on {}: {certified} certified rays, {} fallback pixels, max error {worst:.3e}, 99.9th percentile {p999:.3e}",
        stats.adapter, stats.fallback_pixels
    );
    assert!(worst <= 1e-4, "{name}: max error {worst:.3e} against the CPU");
    assert!(p999 <= 1e-5, "{name}: 99.9th percentile error {p999:.3e} against the CPU");
    (certified, stats.fallback_pixels)
}

fn mip(camera: Camera, size: u32) -> RenderSettings {
    let mut s = RenderSettings::new(camera, ImageSize { width: size, height: size });
    s.options.integrator = IntegratorKind::Mip;
    s
}

#[test]
fn certified_rays_take_the_cpus_cells_and_the_image_is_the_cpus() {
    let scene = Scene::new(tetray::structured::default_dataset_with_size([20, 16, 12])).unwrap();
    let bounds = scene.mesh.bounds();
    for (name, orbit) in [
        ("perspective", Orbit { azimuth_deg: 35.0, elevation_deg: 20.0, ..Orbit::default() }),
        ("orthographic", Orbit { azimuth_deg: -60.0, elevation_deg: 40.0, orthographic: true, ..Orbit::default() }),
        // Along an axis, orthographic: rays in the planes of many faces.
        ("along an axis", Orbit { azimuth_deg: 0.0, elevation_deg: 0.0, orthographic: true, ..Orbit::default() }),
    ] {
        let camera = Camera::orbit(&bounds, &orbit).unwrap();
        check(&format!("{name}, mip"), &scene, &mip(camera, 64));
        let exact = RenderSettings::new(camera, ImageSize { width: 64, height: 64 });
        check(&format!("{name}, exact"), &scene, &exact);
    }
}

/// The largest case: about 45 000 tets at 256², perspective, the exact integral.
#[test]
fn a_mesh_of_45_000_tets_at_256_squared() {
    let scene = Scene::new(tetray::structured::default_dataset_with_size([30, 24, 14])).unwrap();
    assert!(scene.mesh.tets().len() > 40_000);
    let camera =
        Camera::orbit(&scene.mesh.bounds(), &Orbit { azimuth_deg: -20.0, elevation_deg: 30.0, ..Orbit::default() })
            .unwrap();
    let (certified, fallback) =
        check("45 000 tets, 256², exact", &scene, &RenderSettings::new(camera, ImageSize { width: 256, height: 256 }));
    assert!(fallback * 1000 <= certified + fallback, "{fallback} of {} rays handed back", certified + fallback);
}

/// Clipping planes: each ray keeps the CPU's part of itself (the segments cut where a plane crosses
/// them, their scalars interpolated), both integrators and projections; the cells walked are the same.
#[test]
fn clipping_keeps_the_cpus_part_of_each_ray() {
    use tetray::integrate::surfaces::ClipPlane;
    let scene = Scene::new(tetray::structured::default_dataset_with_size([20, 16, 12])).unwrap();
    let bounds = scene.mesh.bounds();
    let c = bounds.center();
    let planes = vec![
        ClipPlane { point: c, normal: [1.0, 0.3, 0.2] },
        ClipPlane { point: [c[0], c[1] - 0.2 * bounds.diagonal(), c[2]], normal: [0.0, -1.0, 0.4] },
    ];
    for orthographic in [false, true] {
        let orbit = Orbit { azimuth_deg: 40.0, elevation_deg: 25.0, orthographic, ..Orbit::default() };
        let camera = Camera::orbit(&bounds, &orbit).unwrap();
        for kind in [IntegratorKind::Mip, IntegratorKind::Exact] {
            let mut settings = mip(camera, 64);
            settings.options.integrator = kind;
            let unclipped = scene.render(&settings, Default::default()).unwrap().image;
            settings.options.clip_planes = planes.clone();
            check(&format!("clipped, orthographic {orthographic}, {kind:?}"), &scene, &settings);
            let clipped = scene.render(&settings, Default::default()).unwrap().image;
            let changed = clipped.pixels.iter().zip(&unclipped.pixels).filter(|(a, b)| a != b).count();
            assert!(changed > 200, "the planes change only {changed} pixels");
        }
    }
}

/// Cell data: each cell's value, constant along its segment.
#[test]
fn cell_data_takes_the_cpus_cells_and_colours() {
    let mut mesh = tetray::structured::default_dataset_with_size([16, 12, 10]);
    let values: Vec<f64> = (0..mesh.tets().len()).map(|c| ((c * 7919) % 1000) as f64 / 1000.0).collect();
    mesh.add_field(tetray::Field::cell("c", values)).unwrap();
    let scene = Scene::new(mesh).unwrap();
    let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit { azimuth_deg: 50.0, ..Orbit::default() }).unwrap();
    for kind in [IntegratorKind::Mip, IntegratorKind::Exact] {
        let mut settings = mip(camera, 48);
        settings.options.integrator = kind;
        settings.field = Some("c".into());
        check(&format!("cell data, {kind:?}"), &scene, &settings);
    }
}

/// The seed paper's NASA grids (../shared/data), when they are there.
#[test]
fn the_nasa_grids_take_the_cpus_cells() {
    // TETRAY_SHARED_DATA: where bench/gpu_device.sh carries the grids to a machine without ../shared.
    let data = std::env::var_os("TETRAY_SHARED_DATA")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    for (folder, grid, q, field) in [
        ("blunt_fin", "bluntfinxyz.bin", "bluntfinq.bin", "density"),
        ("combustion_chamber", "combxyz.bin", "combq.bin", "density"),
        ("lox_post", "postxyz.bin", "postq.bin", "momentum_x"),
    ] {
        let path = data.join(folder).join(grid);
        if !path.exists() {
            eprintln!("skipped {folder}: {} is absent (the shared datasets)", path.display());
            continue;
        }
        let options = tetray_io::ReadOptions { q_file: Some(data.join(folder).join(q)) };
        let scene = Scene::new(tetray_io::read(&path, &options).unwrap()).unwrap();
        let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit { azimuth_deg: 30.0, ..Orbit::default() }).unwrap();
        for kind in [IntegratorKind::Mip, IntegratorKind::Exact] {
            let mut settings = mip(camera, 48);
            settings.options.integrator = kind;
            settings.field = Some(field.into());
            check(&format!("{folder}, {kind:?}"), &scene, &settings);
        }
    }
}

/// A camera inside the mesh, strictly inside a cell: the GPU walks from the eye as the CPU does (the
/// eye's cell first, leaving through the face crossed ahead), for both integrators. At a vertex the eye
/// is in several cells, and every pixel goes to the CPU, bit for bit.
#[test]
fn a_camera_inside_walks_from_the_eye() {
    let scene = Scene::new(tetray::structured::default_dataset_with_size([12, 10, 8])).unwrap();
    let tets = scene.mesh.tets();
    let points = scene.mesh.points();
    let look = |c: [f64; 3]| Camera {
        position: c,
        focal_point: [c[0] + 1.0, c[1] + 0.2, c[2] + 0.1],
        view_up: [0.0, 0.0, 1.0],
        projection: tetray::camera::Projection::Perspective { view_angle_deg: 60.0 },
    };
    // The centroid of a cell in the middle of the list: inside the mesh, in that cell alone.
    let tet = tets[tets.len() / 2];
    let centroid = [0, 1, 2].map(|k| tet.iter().map(|&v| points[v as usize][k]).sum::<f64>() / 4.0);
    let camera = look(centroid);
    let frame = Frame::new(&scene.mesh, &scene.topology, &camera, ImageSize { width: 24, height: 24 });
    assert_eq!(frame.eye_cells().len(), 1);
    for kind in [IntegratorKind::Mip, IntegratorKind::Exact] {
        let mut settings = mip(camera, 24);
        settings.options.integrator = kind;
        let (certified, _) = check(&format!("eye in a cell, {kind:?}"), &scene, &settings);
        assert!(certified > 24 * 24 / 2, "{certified} rays certified from the eye");
    }
    // One of that cell's vertices, inside the mesh: the eye is in every cell around it.
    let settings = mip(look(points[tet[0] as usize]), 24);
    let frame = Frame::new(&scene.mesh, &scene.topology, &settings.camera, settings.size);
    assert!(frame.eye_cells().len() > 1, "the vertex is in {} cells", frame.eye_cells().len());
    let (image, stats) = gpu().render(&scene, &settings).unwrap();
    let cpu = scene.render(&settings, Default::default()).unwrap().image;
    assert_eq!(stats.fallback_pixels, 24 * 24);
    assert!(image.pixels.iter().zip(&cpu.pixels).all(|(a, b)| a.map(f32::to_bits) == b.map(f32::to_bits)));
    assert!(cpu.pixels.iter().any(|p| p[3] > 0.0), "the view from inside shows nothing");
}

#[test]
fn what_is_not_built_yet_is_refused() {
    let scene = Scene::new(tetray::structured::default_dataset_with_size([6, 5, 4])).unwrap();
    let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit::default()).unwrap();
    let mut settings = RenderSettings::new(camera, ImageSize { width: 8, height: 8 });
    settings.options.integrator = IntegratorKind::Bunyk;
    let e = gpu().render(&scene, &settings).unwrap_err();
    assert!(e.to_string().contains("the bunyk integrator"), "{e}");
    settings.options.integrator = IntegratorKind::Exact;
    settings.options.early_termination = Some(0.99);
    let e = gpu().render(&scene, &settings).unwrap_err();
    assert!(e.to_string().contains("early termination"), "{e}");
}

/// A unit grid of `n` hexes a side (5 tets each) with a linear point field `f`, and optionally its
/// layer `flat` of cells squashed to zero volume (its upper points moved onto its lower ones).
fn lattice(n: usize, flat: Option<usize>) -> Scene {
    let dims = [n + 1; 3];
    let mut points = Vec::new();
    for k in 0..=n {
        for j in 0..=n {
            for i in 0..=n {
                let z = match flat {
                    Some(f) if k > f => (k - 1) as f64,
                    _ => k as f64,
                };
                points.push([i as f64, j as f64, z]);
            }
        }
    }
    let values = points.iter().map(|p| 0.1 * p[0] + 0.2 * p[1] + 0.3 * p[2]).collect();
    let mut mesh = tetray::Mesh::new(points, tetray::structured::structured_tets(dims, |_, _, _| true)).unwrap();
    mesh.add_field(tetray::Field::point("f", values)).unwrap();
    Scene::new(mesh).unwrap()
}

/// Every sign the certificate settles is the sign of the CPU's exact predicate, for rays aimed exactly
/// at vertices and edge midpoints and moved off them by a few ulps to 1e-3, perspective and orthographic;
/// exact zeros are never settled.
#[test]
fn certified_signs_are_the_exact_predicates() {
    use tetray::predicates::{OrthoRay, PerspectiveRay, PredicateCounts, ViewRay};
    let gpu = gpu();
    let scene = Scene::new(tetray::structured::default_dataset_with_size([10, 8, 6])).unwrap();
    let bounds = scene.mesh.bounds();
    for orthographic in [false, true] {
        let orbit = Orbit { azimuth_deg: 25.0, elevation_deg: 15.0, orthographic, ..Orbit::default() };
        let camera = Camera::orbit(&bounds, &orbit).unwrap();
        let frame = Frame::new(&scene.mesh, &scene.topology, &camera, ImageSize { width: 32, height: 32 });
        let points = &frame.view_points;
        let mut probes = Vec::new();
        let tets = scene.mesh.tets();
        for c in (0..tets.len()).step_by(7) {
            let t = tets[c];
            let edges = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)].map(|(a, b)| (t[a], t[b]));
            // Aim at each vertex and each edge's midpoint, then a little off.
            let mut targets: Vec<[f64; 3]> = t.iter().map(|&v| points[v as usize]).collect();
            targets.extend(edges.iter().map(|&(a, b)| {
                let (p, q) = (points[a as usize], points[b as usize]);
                [0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1]), 0.5 * (p[2] + q[2])]
            }));
            for (k, target) in targets.iter().enumerate() {
                let (x, y) =
                    if orthographic { (target[0], target[1]) } else { (target[0] / target[2], target[1] / target[2]) };
                let scale = x.abs().max(y.abs()).max(1e-3);
                for offset in [0.0, 1e-16, -3e-15, 1e-12, -1e-9, 1e-7, 1e-5, -1e-3] {
                    let (x, y) = (x + offset * scale, y - 0.5 * offset * scale * (k % 3) as f64);
                    let ray = if orthographic {
                        tetray::frame::AnyRay::Ortho(OrthoRay { x, y })
                    } else {
                        tetray::frame::AnyRay::Perspective(PerspectiveRay::new(x, y))
                    };
                    for &(a, b) in &edges {
                        probes.push((ray, a, b));
                        probes.push((ray, b, a));
                    }
                }
            }
        }
        let sides = gpu.probe_sides(&frame, &probes).unwrap();
        let (mut certified, mut zeros) = (0usize, 0usize);
        for ((ray, a, b), [value, sign]) in probes.iter().zip(&sides) {
            let (lo, hi, flip) = if a < b { (*a, *b, 1.0) } else { (*b, *a, -1.0) };
            let (p, q) = (points[lo as usize], points[hi as usize]);
            let mut counts = PredicateCounts::default();
            let exact = flip
                * match ray {
                    tetray::frame::AnyRay::Ortho(r) => r.side(p, q, &mut counts),
                    tetray::frame::AnyRay::Perspective(r) => r.side(p, q, &mut counts),
                }
                .value;
            // The CPU's value is exact in sign (filtered, or from its exact predicate).
            if exact == 0.0 {
                zeros += 1;
                assert_eq!(*sign, 0.0, "an exact zero was certified as {sign} (ray {ray:?}, edge {a} -> {b})");
            } else if *sign != 0.0 {
                certified += 1;
                assert_eq!(
                    *sign,
                    exact.signum() as f32,
                    "wrong sign: GPU {value} against {exact} (ray {ray:?}, edge {a} -> {b})"
                );
            }
        }
        let total = probes.len();
        eprintln!("orthographic {orthographic}: {certified} of {total} sides certified, {zeros} exact zeros");
        // Both outcomes occur: the probes reach the bound from both sides.
        assert!(certified > total / 2, "only {certified} of {total} certified");
        assert!(certified < total, "every probe was certified: the rays do not reach the edges");
    }
}

/// Views of a unit grid whose pixel centres lie on its vertices and edges (along the axes, a face and a
/// body diagonal, orthographic and perspective from a lattice point), and a grid with a layer of flat
/// cells: certified rays take the CPU's cells, the others go back to the CPU, no pixel is lost.
#[test]
fn grid_aligned_views_and_flat_cells_lose_no_ray() {
    use tetray::camera::Projection;
    let n = 6;
    let size = 2 * n as u32 + 5;
    let c = n as f64 / 2.0;
    let ortho = |dir: [f64; 3], up: [f64; 3]| {
        let position = [c - 20.0 * dir[0], c - 20.0 * dir[1], c - 20.0 * dir[2]];
        // Pixels half a grid step wide: with an odd size the centre ray passes through (c, c, c).
        let projection = Projection::Orthographic { parallel_scale: 0.5 * size as f64 / 2.0 };
        Camera::look_at(position, [c; 3], up, projection).unwrap()
    };
    let views = [
        ("along +z", ortho([0.0, 0.0, 1.0], [0.0, 1.0, 0.0])),
        ("along -x", ortho([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0])),
        ("face diagonal", ortho([1.0, 1.0, 0.0], [0.0, 0.0, 1.0])),
        ("body diagonal", ortho([1.0, 1.0, 1.0], [0.0, 0.0, 1.0])),
        (
            "perspective from a lattice point",
            Camera::look_at(
                [c, c, c + 16.0],
                [c; 3],
                [0.0, 1.0, 0.0],
                Projection::Perspective { view_angle_deg: 40.0 },
            )
            .unwrap(),
        ),
    ];
    let gpu = gpu();
    let (mut certified, mut fallback) = (0, 0);
    for flat in [None, Some(2)] {
        let scene = lattice(n, flat);
        for (name, camera) in views {
            for kind in [IntegratorKind::Mip, IntegratorKind::Exact] {
                let mut settings = mip(camera, size);
                settings.options.integrator = kind;
                settings.field = Some("f".into());
                let (c, f) = check_on(&gpu, &format!("{name}, flat layer {flat:?}, {kind:?}"), &scene, &settings);
                certified += c;
                fallback += f;
            }
        }
    }
    assert!(fallback > 0, "no ray through a vertex or an edge was handed back: the views miss the lattice");
    assert!(certified > 0, "no ray was certified");
}

/// A mesh split over four bindings, a step budget of a few cells (rays resumed over many rounds) and
/// chunks of a few hundred rays: the same walks, bit for bit, and the same image.
#[test]
fn a_split_mesh_a_small_budget_and_small_chunks_change_nothing() {
    let scene = Scene::new(tetray::structured::default_dataset_with_size([16, 12, 10])).unwrap();
    let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit { azimuth_deg: 40.0, ..Orbit::default() }).unwrap();
    let settings = RenderSettings::new(camera, ImageSize { width: 40, height: 36 });
    let plain = gpu();
    let cells_bytes = scene.mesh.tets().len() as u64 * 32;
    let split = tetray_gpu::Gpu::with_options(tetray_gpu::GpuOptions {
        chunk_rays: 300,
        step_budget: 3,
        // Parts of a power of two of vec4s: a quarter of the cells' bytes, rounded down, needs four.
        max_binding: Some(cells_bytes / 3),
    })
    .unwrap();
    assert_eq!(split.walk_results(&scene, &settings).unwrap(), plain.walk_results(&scene, &settings).unwrap());
    let (a, sa) = split.render(&scene, &settings).unwrap();
    let (b, sb) = plain.render(&scene, &settings).unwrap();
    assert!(a.pixels.iter().zip(&b.pixels).all(|(p, q)| p.map(f32::to_bits) == q.map(f32::to_bits)));
    assert_eq!(sa.fallback_pixels, sb.fallback_pixels);
    assert_eq!(sa.chunks, (40 * 36usize).div_ceil(300));
    assert_eq!((sa.cell_parts, sb.cell_parts), (4, 1));
    assert!(
        sa.dispatches > 5 * sa.chunks,
        "{} dispatches for {} chunks: the budget did not bite",
        sa.dispatches,
        sa.chunks
    );
    assert_eq!(sb.dispatches, 1);
    check_on(&split, "split, small budget", &scene, &settings);
    // Cells uploaded once serve frames of other views of the same scene, and refuse another scene's.
    let mesh = split.upload(&scene).unwrap();
    assert_eq!(mesh.cell_parts(), 4);
    for azimuth in [40.0, 130.0] {
        let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit { azimuth_deg: azimuth, ..Orbit::default() }).unwrap();
        let view = RenderSettings::new(camera, ImageSize { width: 40, height: 36 });
        let (once, _) = split.render_uploaded(&mesh, &scene, &view, Default::default()).unwrap();
        let (fresh, _) = plain.render(&scene, &view).unwrap();
        assert!(once.pixels.iter().zip(&fresh.pixels).all(|(p, q)| p.map(f32::to_bits) == q.map(f32::to_bits)));
    }
    let other = Scene::new(tetray::structured::default_dataset_with_size([6, 5, 4])).unwrap();
    let e = split.render_uploaded(&mesh, &other, &settings, Default::default()).unwrap_err();
    assert!(e.to_string().contains("uploaded from another scene"), "{e}");
    // Too large for four parts: a clear error, not a crash.
    let tiny = tetray_gpu::Gpu::with_options(tetray_gpu::GpuOptions {
        max_binding: Some(cells_bytes / 16),
        ..Default::default()
    })
    .unwrap();
    let e = tiny.render(&scene, &settings).unwrap_err();
    assert!(
        matches!(e, tetray_gpu::GpuError::TooLarge { .. }) && e.to_string().contains("too large for this adapter"),
        "{e}"
    );
}

/// A progressive frame walks the coarse pixels first and reports each pixel once, with the image of a
/// plain frame; setting the cancel flag stops it after the chunk in hand.
#[test]
fn progressive_frames_report_every_pixel_once_and_cancel_stops() {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Mutex;
    use tetray::render::{RenderControl, TileReport};
    let scene = Scene::new(tetray::structured::default_dataset_with_size([12, 10, 8])).unwrap();
    let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit::default()).unwrap();
    let mut settings = RenderSettings::new(camera, ImageSize { width: 48, height: 40 });
    let gpu = tetray_gpu::Gpu::with_options(tetray_gpu::GpuOptions { chunk_rays: 256, ..Default::default() }).unwrap();
    let (plain, _) = gpu.render(&scene, &settings).unwrap();
    settings.options.progressive = true;
    let reports = Mutex::new(Vec::new());
    let on_tile =
        |t: &TileReport<'_>| reports.lock().unwrap().push((t.pass, t.tiles_done, t.tiles_total, t.pixels.to_vec()));
    let control = RenderControl { cancel: None, on_tile: Some(&on_tile) };
    let (image, _) = gpu.render_with(&scene, &settings, control).unwrap();
    assert!(image.pixels.iter().zip(&plain.pixels).all(|(p, q)| p.map(f32::to_bits) == q.map(f32::to_bits)));
    let reports = reports.into_inner().unwrap();
    let mut seen = vec![0u32; 48 * 40];
    let mut last_pass = 0;
    for (k, (pass, done, total, pixels)) in reports.iter().enumerate() {
        assert!(*pass >= last_pass, "pass {pass} after pass {last_pass}");
        last_pass = *pass;
        assert_eq!((*done, *total), (k + 1, reports.len()));
        for &(p, rgba) in pixels {
            seen[p as usize] += 1;
            assert_eq!(rgba.map(f32::to_bits), plain.pixels[p as usize].map(f32::to_bits));
        }
    }
    assert_eq!(reports[0].0, 0);
    assert!(seen.iter().all(|&n| n == 1), "a pixel reported other than once");
    let cancel = AtomicBool::new(false);
    let count = Mutex::new(0);
    let stop = |_: &TileReport<'_>| {
        *count.lock().unwrap() += 1;
        cancel.store(true, Ordering::Relaxed);
    };
    let control = RenderControl { cancel: Some(&cancel), on_tile: Some(&stop) };
    let e = gpu.render_with(&scene, &settings, control).unwrap_err();
    assert!(matches!(e, tetray_gpu::GpuError::Render(tetray::RenderError::Cancelled(_))), "{e}");
    assert_eq!(*count.lock().unwrap(), 1);
}
