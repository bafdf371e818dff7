//! GPU against CPU (the exact integrator, or `--integrator mip`), in one run: for each mesh (the NASA grids of
//! ../shared/data when present, and the default dataset grown to `--tets` cells), best of `--reps` frames
//! at each size, the wall time of a frame on each back end, cell steps per second, the fraction of pixels
//! the GPU handed back to the CPU, and the fraction whose ray needed exact arithmetic on the CPU (f64),
//! the floor below which no f32 certificate can go. bench/gpu.sh runs it.
//!
//! `cargo run --release -p tetray-gpu --example bench -- [--sizes 512,1024] [--reps 3] [--tets N] [--integrator exact|mip]`

use std::time::Instant;
use tetray::camera::{Camera, Orbit};
use tetray::frame::ImageSize;
use tetray::integrate::IntegratorKind;
use tetray::{RenderSettings, Scene};

fn main() {
    let mut sizes = vec![512u32, 1024];
    let (mut reps, mut tets) = (3usize, 1_000_000usize);
    let mut kind = IntegratorKind::Exact;
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let mut value = || it.next().unwrap_or_else(|| panic!("{a} needs a value"));
        match a.as_str() {
            "--sizes" => sizes = value().split(',').map(|s| s.parse().expect("a size")).collect(),
            "--reps" => reps = value().parse().expect("a count"),
            "--tets" => tets = value().parse().expect("a count"),
            "--integrator" => {
                kind = match value().as_str() {
                    "exact" => IntegratorKind::Exact,
                    "mip" => IntegratorKind::Mip,
                    other => panic!("--integrator: '{other}' is not exact or mip"),
                }
            }
            other => panic!("unknown argument {other}"),
        }
    }
    let gpu = tetray_gpu::Gpu::new().unwrap_or_else(|e| panic!("{e}"));
    println!("adapter: {}; integrator {kind:?}", gpu.adapter());
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    let mut meshes: Vec<(String, tetray::Mesh, String)> = Vec::new();
    for (folder, grid, q, field) in [
        ("blunt_fin", "bluntfinxyz.bin", "bluntfinq.bin", "density"),
        ("combustion_chamber", "combxyz.bin", "combq.bin", "density"),
        ("lox_post", "postxyz.bin", "postq.bin", "momentum_x"),
    ] {
        let path = data.join(folder).join(grid);
        if path.exists() {
            let options = tetray_io::ReadOptions { q_file: Some(data.join(folder).join(q)) };
            meshes.push((folder.into(), tetray_io::read(&path, &options).expect("read"), field.into()));
        } else {
            println!("{folder}: absent, skipped");
        }
    }
    // The default dataset at about `tets` cells (5 tets per hexahedron of an n x n x n/2 grid).
    let n = ((tets as f64 / 2.5).cbrt().round() as usize).max(4);
    meshes.push((
        format!("default {n}x{n}x{}", n / 2),
        tetray::structured::default_dataset_with_size([n, n, n / 2]),
        "density".into(),
    ));
    println!(
        "{:<26} {:>10} {:>6} {:>10} {:>10} {:>8} {:>14} {:>10} {:>16}",
        "mesh", "tets", "size", "cpu s", "gpu s", "cpu/gpu", "gpu steps/s", "fallback", "cpu exact rays"
    );
    for (name, mesh, field) in meshes {
        let count = mesh.tets().len();
        let scene = Scene::new(mesh).expect("scene");
        let camera =
            Camera::orbit(&scene.mesh.bounds(), &Orbit { azimuth_deg: 30.0, ..Orbit::default() }).expect("camera");
        for &size in &sizes {
            let mut settings = RenderSettings::new(camera, ImageSize { width: size, height: size });
            settings.options.integrator = kind;
            settings.field = Some(field.clone());
            let best = |f: &mut dyn FnMut()| {
                (0..reps)
                    .map(|_| {
                        let start = Instant::now();
                        f();
                        start.elapsed().as_secs_f64()
                    })
                    .fold(f64::INFINITY, f64::min)
            };
            let mut exact_rays = 0;
            let cpu = best(&mut || {
                exact_rays = scene.render(&settings, Default::default()).expect("cpu").stats.rays.exact_rays;
            });
            let mut stats = None;
            let gpu_s = best(&mut || {
                stats = Some(gpu.render(&scene, &settings).expect("gpu").1);
            });
            let stats = stats.expect("a frame");
            let active = (size as usize * size as usize).max(1);
            println!(
                "{name:<26} {count:>10} {size:>6} {cpu:>10.3} {gpu_s:>10.3} {:>8.2} {:>14.3e} {:>9.4}% {:>15.4}%",
                cpu / gpu_s,
                stats.gpu_cell_steps as f64 / stats.gpu_time.as_secs_f64(),
                100.0 * stats.fallback_pixels as f64 / active as f64,
                100.0 * exact_rays as f64 / active as f64
            );
        }
    }
}
