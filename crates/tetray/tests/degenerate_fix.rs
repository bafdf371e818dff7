//! The paper's remedies for degenerate pixels (section 2.7), kept for comparison: they find the pixels
//! whose rays needed the tie rule and replace them, and on a medium where every ray has the same chord they
//! change nothing.

use tetray::camera::{Camera, Projection};
use tetray::frame::ImageSize;
use tetray::render::DegenerateFix;
use tetray::transfer::{ColorNode, OpacityNode, TransferFunction};
use tetray::{Field, Mesh, RenderSettings, Scene};

#[test]
fn averaging_and_supersampling_patch_exactly_the_tie_pixels() {
    // A 4x4x4 grid of unit hexes viewed straight down z: pixel centres fall on every vertex and edge.
    let n = 4;
    let mut points = Vec::new();
    for k in 0..=n {
        for j in 0..=n {
            for i in 0..=n {
                points.push([i as f64, j as f64, k as f64]);
            }
        }
    }
    let count = points.len();
    let tets = tetray::structured::structured_tets([n + 1; 3], |_, _, _| true);
    let mesh = Mesh::new(points, tets).unwrap().with_field(Field::point("c", vec![1.0; count])).unwrap();
    let scene = Scene::new(mesh).unwrap();
    // 8 pixels per unit, centred on the vertex (2, 2): pixel centres fall on multiples of 1/8, so on every
    // vertex, edge and face plane that is parallel to z.
    let size = ImageSize { width: 33, height: 33 };
    let c = 2.0;
    let camera = Camera::look_at(
        [c, c, 10.0],
        [c, c, 0.0],
        [0.0, 1.0, 0.0],
        Projection::Orthographic { parallel_scale: 33.0 / 16.0 },
    )
    .unwrap();
    let mut settings = RenderSettings::new(camera, size);
    settings.transfer =
        TransferFunction::new(vec![ColorNode { u: 0.0, rgb: [1.0; 3] }], vec![OpacityNode { u: 0.0, opacity: 0.3 }])
            .unwrap();
    settings.unit_distance = Some(1.0);
    settings.range = Some((0.0, 2.0));
    let exact = scene.render(&settings, Default::default()).unwrap();
    assert!(exact.stats.rays.tie_rays > 0, "the view must put pixel centres on vertices and edges");
    assert_eq!(exact.stats.rays.fixed_pixels, 0);
    for fix in [DegenerateFix::Average, DegenerateFix::Supersample] {
        settings.options.degenerate_fix = fix;
        let fixed = scene.render(&settings, Default::default()).unwrap();
        let (patched, ties) = (fixed.stats.rays.fixed_pixels, exact.stats.rays.tie_rays);
        match fix {
            // A pixel whose eight neighbours are all degenerate (where grid lines cross) keeps its value.
            DegenerateFix::Average => assert!(patched > ties / 2 && patched < ties, "{patched} of {ties}"),
            _ => assert_eq!(patched, ties),
        }
        // Inside the square every ray has chord 4, so patched pixels keep their exact value.
        for y in 2..31 {
            for x in 2..31 {
                let i = y * 33 + x;
                let (a, b) = (exact.image.pixels[i][3], fixed.image.pixels[i][3]);
                assert!((a - b).abs() < 1e-6, "{fix:?} pixel ({x}, {y}): {a} vs {b}");
            }
        }
    }
}
