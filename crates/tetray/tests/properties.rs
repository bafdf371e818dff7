//! Property tests: random meshes and random views never lose a ray, never produce NaN, and the optical
//! depth of a constant medium equals the length of the ray inside the mesh, computed by brute force.

use proptest::prelude::*;
use tetray::camera::{Camera, Orbit};
use tetray::frame::{AnyRay, Frame, ImageSize};
use tetray::transfer::{ColorNode, OpacityNode, TransferFunction};
use tetray::{Field, Mesh, RenderSettings, Scene};

/// A structured grid of `n`^3 hexes on [0, 1]^3 with interior points jittered (pseudo-randomly, by `seed`).
fn jittered_grid(n: usize, jitter: f64, seed: u64) -> Mesh {
    let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    let mut rand = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    };
    let h = 1.0 / n as f64;
    let mut points = Vec::new();
    for k in 0..=n {
        for j in 0..=n {
            for i in 0..=n {
                let p = [i, j, k].map(|c| c as f64 * h);
                let interior = [i, j, k].iter().all(|&c| c > 0 && c < n);
                points.push(if interior { p.map(|x| x + jitter * h * rand()) } else { p });
            }
        }
    }
    let count = points.len();
    let tets = tetray::structured::structured_tets([n + 1; 3], |_, _, _| true);
    Mesh::new(points, tets).unwrap().with_field(Field::point("c", vec![0.5; count])).unwrap()
}

/// Length of the line `o + t d` (t > t_min) inside tetrahedron `p`, by clipping against its four planes.
fn clip_length(p: [[f64; 3]; 4], o: [f64; 3], d: [f64; 3], t_min: f64) -> f64 {
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let cross =
        |a: [f64; 3], b: [f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let (mut lo, mut hi) = (t_min, f64::INFINITY);
    for i in 0..4 {
        let f: Vec<[f64; 3]> = (0..4).filter(|&j| j != i).map(|j| p[j]).collect();
        let mut n = cross(sub(f[1], f[0]), sub(f[2], f[0]));
        if dot(n, sub(p[i], f[0])) > 0.0 {
            n = n.map(|x| -x); // outward
        }
        let (num, den) = (dot(n, sub(f[0], o)), dot(n, d));
        if den == 0.0 {
            if num < 0.0 {
                return 0.0;
            }
        } else if den > 0.0 {
            hi = hi.min(num / den);
        } else {
            lo = lo.max(num / den);
        }
    }
    (hi - lo).max(0.0)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn constant_medium_optical_depth_is_the_chord_length(
        seed in 0u64..1000,
        n in 2usize..4,
        azimuth in -180.0f64..180.0,
        elevation in -89.0f64..89.0,
        roll in 0.0f64..360.0,
        zoom in 0.7f64..2.0,
        orthographic in any::<bool>(),
    ) {
        let scene = Scene::new(jittered_grid(n, 0.3, seed)).unwrap();
        let orbit = Orbit { azimuth_deg: azimuth, elevation_deg: elevation, roll_deg: roll, zoom, orthographic, ..Orbit::default() };
        let camera = Camera::orbit(&scene.mesh.bounds(), &orbit).unwrap();
        let size = ImageSize { width: 17, height: 13 };
        let tau = 0.9;
        let mut settings = RenderSettings::new(camera, size);
        settings.transfer = TransferFunction::new(vec![ColorNode { u: 0.0, rgb: [0.0; 3] }], vec![OpacityNode { u: 0.0, opacity: tau }]).unwrap();
        settings.unit_distance = Some(1.0);
        settings.range = Some((0.0, 1.0));
        let rendered = scene.render(&settings, Default::default()).unwrap();
        prop_assert_eq!(rendered.stats.rays.failed_rays, 0);

        let frame = Frame::new(&scene.mesh, &scene.topology, &camera, size);
        let [r, u, f] = camera.basis();
        let tets: Vec<[[f64; 3]; 4]> = scene.mesh.tets().iter().map(|t| t.map(|v| scene.mesh.points()[v as usize])).collect();
        for py in 0..size.height {
            for px in 0..size.width {
                let (o, d, t_min) = match frame.ray(px, py) {
                    AnyRay::Perspective(ray) => (camera.position, [0, 1, 2].map(|k| (ray.x * r[k] + ray.y * u[k] + f[k]) / ray.length), 0.0),
                    AnyRay::Ortho(ray) => ([0, 1, 2].map(|k| camera.position[k] + ray.x * r[k] + ray.y * u[k]), f, f64::NEG_INFINITY),
                };
                let chord: f64 = tets.iter().map(|&p| clip_length(p, o, d, t_min)).sum();
                let alpha = rendered.image.pixels[(py * size.width + px) as usize][3] as f64;
                prop_assert!(alpha.is_finite());
                let expected = 1.0 - (-tau * chord).exp();
                prop_assert!((alpha - expected).abs() < 2e-6, "pixel ({}, {}): alpha {} expected {} (chord {})", px, py, alpha, expected, chord);
            }
        }
    }
}
