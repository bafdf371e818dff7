//! Renders a real dataset, the SPX tetrahedral mesh (`shared/data/spx/SPX.OFF`), when the shared data
//! folder is present; skips with a message when it is not.
//!
//! SPX.OFF is Silva's text format: the vertex count, the tet count, then `x y z scalar` per vertex and
//! four 0-based vertex indices per tet. Its tets are not consistently oriented (12924 negative, 12
//! positive), which the engine must not mind.

mod reference;

use reference::files::{read_off, spx_path};
use reference::{compare, Reference};

use tetray::camera::{Camera, Orbit};
use tetray::frame::ImageSize;
use tetray::integrate::IntegratorKind;
use tetray::transfer::{ColorNode, OpacityNode, TransferFunction};
use tetray::{RenderSettings, Rendered, Scene};

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(f)
}

fn bits(r: &Rendered) -> Vec<[u32; 4]> {
    r.image.pixels.iter().map(|p| p.map(f32::to_bits)).collect()
}

#[test]
fn spx_renders_completely_and_deterministically() {
    let Some(path) = spx_path() else { return };
    let scene = Scene::new(read_off(&path)).expect("SPX is a manifold tet mesh");
    let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit::default()).unwrap();
    let threads = std::thread::available_parallelism().map_or(4, |n| n.get()).max(2);
    for kind in [IntegratorKind::Exact, IntegratorKind::Bunyk] {
        let mut s = RenderSettings::new(camera, ImageSize { width: 128, height: 128 });
        s.options.integrator = kind;
        let one = in_pool(1, || scene.render(&s, Default::default()).unwrap());
        let many = in_pool(threads, || scene.render(&s, Default::default()).unwrap());
        assert_eq!(one.stats.rays.failed_rays, 0, "{kind:?}: failed rays");
        assert_eq!(one.stats.rays.nan_segments, 0);
        assert!(one.image.pixels.iter().all(|p| p.iter().all(|c| c.is_finite())), "{kind:?}: non-finite pixels");
        assert_eq!(one.stats.rays.active_pixels, many.stats.rays.active_pixels);
        assert_eq!(one.stats.rays, many.stats.rays, "{kind:?}: 1 and {threads} threads walk differently");
        assert!(bits(&one) == bits(&many), "{kind:?}: 1 and {threads} threads give different images");
        let covered = one.image.pixels.iter().filter(|p| p[3] > 0.0).count() as f64 / (128.0 * 128.0);
        let active = one.stats.rays.active_pixels as f64 / (128.0 * 128.0);
        eprintln!(
            "SPX {kind:?}: coverage {covered:.4}, active pixels {active:.4}, {} cell steps",
            one.stats.rays.cell_steps
        );
        // Measured with the default orbit camera: the mesh covers 0.1804 of the image (active pixels),
        // and 0.0956 has alpha > 0: the default transfer function is clear below u = 0.1, and much of
        // SPX sits at its minimum scalar. The reference comparison below checks the silhouette itself.
        assert!((0.14..0.24).contains(&active), "{kind:?}: active pixel fraction {active} outside 0.14..0.24");
        assert!((0.06..0.14).contains(&covered), "{kind:?}: coverage {covered} outside 0.06..0.14");
        assert!(active >= covered);
    }
}

#[test]
fn spx_matches_the_reference_renderer() {
    let Some(path) = spx_path() else { return };
    let scene = Scene::new(read_off(&path)).expect("scene");
    let transfer = TransferFunction::new(
        vec![
            ColorNode { u: 0.0, rgb: [0.1, 0.3, 0.9] },
            ColorNode { u: 0.4, rgb: [0.9, 0.8, 0.2] },
            ColorNode { u: 1.0, rgb: [1.0, 0.1, 0.1] },
        ],
        vec![
            OpacityNode { u: 0.1, opacity: 0.01 },
            OpacityNode { u: 0.55, opacity: 0.06 },
            OpacityNode { u: 0.9, opacity: 0.02 },
        ],
    )
    .unwrap();
    let mut worst = 0.0f64;
    let mut failures = Vec::new();
    for (az, el, ortho) in [(30.0, 20.0, false), (-70.0, 40.0, true)] {
        let orbit = Orbit { azimuth_deg: az, elevation_deg: el, orthographic: ortho, ..Orbit::default() };
        let camera = Camera::orbit(&scene.mesh.bounds(), &orbit).unwrap();
        for kind in [IntegratorKind::Exact, IntegratorKind::Bunyk] {
            let mut s = RenderSettings::new(camera, ImageSize { width: 24, height: 24 });
            s.transfer = transfer.clone();
            s.options.integrator = kind;
            s.options.early_termination = None;
            let rendered = scene.render(&s, Default::default()).unwrap();
            assert_eq!(rendered.stats.rays.failed_rays, 0);
            let expected = Reference::new(&scene.mesh, &s).render(&camera, 24, 24);
            let d = compare(&rendered.image, &expected);
            worst = worst.max(d.max);
            if d.max > 1e-5 {
                failures.push(format!("az {az} el {el} ortho {ortho} {kind:?}: max error {:.3e} at {:?} channel {} (engine {}, reference {})", d.max, d.pixel, d.channel, d.engine, d.reference));
            }
        }
    }
    eprintln!("SPX against the reference: max error {worst:.3e}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
