//! GPU against CPU (the exact integrator, or `--integrator mip`), in one run: for each mesh (the NASA grids of
//! ../shared/data when present, and the default dataset grown to each of `--tets` cells), best of `--reps`
//! frames at each size (the GPU's on cells uploaded once per mesh, whose time is printed first): the wall
//! time of a frame on each back end and the GPU's frames per second; the
//! GPU's compute passes as its timestamps saw them, where the adapter has timestamp queries; GPU cell
//! steps per second of pass time (of the GPU's wall time without timestamps); the fraction of pixels the
//! GPU handed back to the CPU, and the fraction whose ray needed exact arithmetic on the CPU (f64), the
//! floor below which no f32 certificate can go; the bindings the cells went up in. bench/gpu.sh runs it.
//!
//! `cargo run --release -p tetray-gpu --example bench -- [--sizes 512,1024] [--reps 3] [--tets N[,N...]] [--integrator exact|mip]`

use std::time::Instant;
use tetray::camera::{Camera, Orbit};
use tetray::frame::ImageSize;
use tetray::integrate::IntegratorKind;
use tetray::{RenderSettings, Scene};

fn main() {
    let mut sizes = vec![512u32, 1024];
    let (mut reps, mut tets) = (3usize, vec![1_000_000usize]);
    let mut kind = IntegratorKind::Exact;
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        let mut value = || it.next().unwrap_or_else(|| panic!("{a} needs a value"));
        match a.as_str() {
            "--sizes" => sizes = value().split(',').map(|s| s.parse().expect("a size")).collect(),
            "--reps" => reps = value().parse().expect("a count"),
            "--tets" => tets = value().split(',').map(|s| s.parse().expect("a count")).collect(),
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
    // TETRAY_SHARED_DATA: where bench/gpu_device.sh carries the grids to a machine without ../shared.
    let data = std::env::var_os("TETRAY_SHARED_DATA")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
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
    println!(
        "{:<26} {:>10} {:>6} {:>9} {:>9} {:>8} {:>8} {:>9} {:>12} {:>10} {:>11} {:>5}",
        "mesh",
        "tets",
        "size",
        "cpu s",
        "gpu s",
        "gpu fps",
        "cpu/gpu",
        "pass s",
        "gpu steps/s",
        "fallback",
        "cpu exact",
        "parts"
    );
    let generated = tets.iter().map(|&t| {
        // The default dataset at about `t` cells (5 tets per hexahedron of an n x n x n/2 grid), made
        // when its turn comes so that only one is in memory.
        let n = ((t as f64 / 2.5).cbrt().round() as usize).max(4);
        (
            format!("default {n}x{n}x{}", n / 2),
            tetray::structured::default_dataset_with_size([n, n, n / 2]),
            "density".to_string(),
        )
    });
    for (name, mesh, field) in meshes.into_iter().chain(generated) {
        let count = mesh.tets().len();
        let scene = Scene::new(mesh).expect("scene");
        // The cells go up once per mesh, as for the frames of an orbit or the viewer.
        let start = Instant::now();
        let uploaded = gpu.upload(&scene).expect("upload");
        println!("{name}: cells uploaded in {:.3} s", start.elapsed().as_secs_f64());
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
                stats = Some(gpu.render_uploaded(&uploaded, &scene, &settings, Default::default()).expect("gpu").1);
            });
            let stats = stats.expect("a frame");
            let active = (size as usize * size as usize).max(1);
            let pass = stats.pass_time.map_or("-".to_string(), |t| format!("{:.4}", t.as_secs_f64()));
            let walk_time = stats.pass_time.unwrap_or(stats.gpu_time).as_secs_f64();
            println!(
                "{name:<26} {count:>10} {size:>6} {cpu:>9.3} {gpu_s:>9.3} {:>8.2} {:>8.2} {pass:>9} {:>12.3e} {:>9.4}% {:>10.4}% {:>5}",
                1.0 / gpu_s,
                cpu / gpu_s,
                stats.gpu_cell_steps as f64 / walk_time,
                100.0 * stats.fallback_pixels as f64 / active as f64,
                100.0 * exact_rays as f64 / active as f64,
                stats.cell_parts,
            );
        }
    }
}
