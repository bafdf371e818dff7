//! The GPU walk against the CPU engine, on whatever adapter wgpu finds (CI: Mesa's lavapipe, installed by
//! `.ci/run`; without an adapter these tests fail, naming what is missing, rather than skip): certified
//! rays follow the CPU's cells exactly (the same number of steps and the same hash of the cell sequence),
//! the image is the CPU's within 1e-4 (and 1e-5 at the 99.9th percentile), maximum intensity projection
//! and the exact integral, fallback pixels are the CPU's bit for bit, for both projections.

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
    let gpu = gpu();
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
    assert!(certified > 0, "{name}: no ray was certified");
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
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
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

/// A camera inside the mesh: every pixel goes to the CPU (the eye's cells are not walked on the GPU yet),
/// and the image is the CPU's bit for bit.
#[test]
fn a_camera_inside_hands_every_ray_back() {
    let scene = Scene::new(tetray::structured::default_dataset_with_size([12, 10, 8])).unwrap();
    // The centroid of a cell in the middle of the list: inside the mesh.
    let tet = scene.mesh.tets()[scene.mesh.tets().len() / 2];
    let c = [0, 1, 2].map(|k| tet.iter().map(|&v| scene.mesh.points()[v as usize][k]).sum::<f64>() / 4.0);
    let camera = Camera {
        position: c,
        focal_point: [c[0] + 1.0, c[1] + 0.2, c[2] + 0.1],
        view_up: [0.0, 0.0, 1.0],
        projection: tetray::camera::Projection::Perspective { view_angle_deg: 60.0 },
    };
    let settings = mip(camera, 24);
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
