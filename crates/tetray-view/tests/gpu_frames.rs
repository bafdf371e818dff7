//! The viewer's frames on the GPU (feature `gpu`; on the machine's adapter, Mesa's lavapipe in CI): a
//! model with [`tetray_view::GpuFrames`] renders the CPU engine's image within 1e-4, progressive frames
//! report every pixel once, and a state the GPU does not render (lighting) is the CPU's frame bit for
//! bit.

#![cfg(feature = "gpu")]

use std::sync::{Arc, Mutex};
use tetray::frame::ImageSize;
use tetray::integrate::IntegratorKind;
use tetray::render::{RenderControl, TileReport};
use tetray_view::{GpuFrames, Model};

#[test]
fn the_viewer_renders_on_the_gpu_what_the_gpu_renders() {
    let mesh = tetray::structured::default_dataset_with_size([14, 12, 8]);
    let cpu = Model::with_default_view(mesh, "grid", ImageSize { width: 48, height: 36 }).unwrap();
    let scene = Arc::new(tetray::Scene::new(cpu.mesh().clone()).unwrap());
    let frames = GpuFrames::new(&scene).unwrap_or_else(|e| panic!("{e}"));
    let gpu = Model::from_scene(scene, "grid", cpu.initial_state().clone()).unwrap().with_frames(Arc::new(frames));
    let mut settings = gpu.initial_state().resolve(gpu.mesh()).unwrap().settings;
    for integrator in [IntegratorKind::Exact, IntegratorKind::Mip] {
        settings.options.integrator = integrator;
        settings.options.progressive = true;
        let reported = Mutex::new(vec![0u8; 48 * 36]);
        let on_tile = |t: &TileReport<'_>| {
            let mut seen = reported.lock().unwrap();
            for &(p, _) in t.pixels {
                seen[p as usize] += 1;
            }
        };
        let on_gpu = gpu.render(&settings, RenderControl { cancel: None, on_tile: Some(&on_tile) }).unwrap();
        let on_cpu = gpu.scene().render(&settings, Default::default()).unwrap();
        let worst = on_gpu
            .image
            .pixels
            .iter()
            .zip(&on_cpu.image.pixels)
            .flat_map(|(a, b)| (0..4).map(move |k| (a[k] - b[k]).abs()))
            .fold(0.0f32, f32::max);
        assert!(worst <= 1e-4, "{integrator:?}: max error {worst:.3e} against the CPU");
        assert!(on_cpu.image.pixels.iter().any(|p| p[3] > 0.0));
        assert!(
            reported.into_inner().unwrap().iter().all(|&n| n == 1),
            "{integrator:?}: a pixel reported other than once"
        );
        // The GPU's frame and not the CPU's: its f32 arithmetic leaves some pixels a rounding apart.
        assert!(on_gpu.image.pixels != on_cpu.image.pixels, "{integrator:?}: the CPU's pixels bit for bit");
    }
    // Lighting is not rendered on the GPU: the CPU's frame, bit for bit.
    settings.options.integrator = IntegratorKind::Exact;
    settings.options.lighting = Some(Default::default());
    let lit = gpu.render(&settings, Default::default()).unwrap();
    let cpu_lit = gpu.scene().render(&settings, Default::default()).unwrap();
    assert!(lit
        .image
        .pixels
        .iter()
        .zip(&cpu_lit.image.pixels)
        .all(|(a, b)| a.map(f32::to_bits) == b.map(f32::to_bits)));
}
