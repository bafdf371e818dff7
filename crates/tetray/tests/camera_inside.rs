//! A perspective camera inside the mesh: every ray starts in the cell that contains the eye.

use tetray::camera::{Camera, Projection};
use tetray::frame::{AnyRay, Frame, ImageSize};
use tetray::transfer::{ColorNode, OpacityNode, TransferFunction};
use tetray::{Field, Mesh, RenderSettings, Scene};

fn cube(n: usize) -> Mesh {
    let mut points = Vec::new();
    for k in 0..=n {
        for j in 0..=n {
            for i in 0..=n {
                points.push([i, j, k].map(|c| -1.0 + 2.0 * c as f64 / n as f64));
            }
        }
    }
    let tets = tetray::structured::structured_tets([n + 1; 3], |_, _, _| true);
    let count = points.len();
    Mesh::new(points, tets).unwrap().with_field(Field::point("one", vec![1.0; count])).unwrap()
}

/// Distance from `o` along unit `d` to the boundary of [-1, 1]^3 (o inside).
fn exit_distance(o: [f64; 3], d: [f64; 3]) -> f64 {
    (0..3)
        .map(|k| {
            if d[k] > 0.0 {
                (1.0 - o[k]) / d[k]
            } else if d[k] < 0.0 {
                (-1.0 - o[k]) / d[k]
            } else {
                f64::INFINITY
            }
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn eye_inside_a_constant_cube_sees_exactly_the_distance_to_the_wall() {
    let scene = Scene::new(cube(4)).unwrap();
    let eye = [0.13, -0.07, 0.21];
    for focal in [[1.0, 0.3, 0.2], [0.13, -0.07, -3.0], [-2.0, 1.0, 1.5]] {
        let camera =
            Camera::look_at(eye, focal, [0.0, 1.0, 0.0], Projection::Perspective { view_angle_deg: 70.0 }).unwrap();
        let size = ImageSize { width: 24, height: 20 };
        let mut settings = RenderSettings::new(camera, size);
        let tau = 0.7;
        settings.transfer = TransferFunction::new(
            vec![ColorNode { u: 0.0, rgb: [1.0; 3] }],
            vec![OpacityNode { u: 0.0, opacity: tau }],
        )
        .unwrap();
        settings.range = Some((0.0, 2.0));
        settings.unit_distance = Some(1.0);
        let rendered = scene.render(&settings, Default::default()).unwrap();
        assert_eq!(rendered.stats.rays.failed_rays, 0);
        assert_eq!(rendered.stats.rays.active_pixels, (size.width * size.height) as u64);
        let frame = Frame::new(&scene.mesh, &scene.topology, &camera, size);
        assert!(!frame.eye_cells().is_empty());
        let [r, u, f] = camera.basis();
        for py in 0..size.height {
            for px in 0..size.width {
                let AnyRay::Perspective(ray) = frame.ray(px, py) else { unreachable!() };
                let d = [0, 1, 2].map(|k| (ray.x * r[k] + ray.y * u[k] + f[k]) / ray.length);
                let expected = 1.0 - (-tau * exit_distance(eye, d)).exp();
                let got = rendered.image.pixels[(py * size.width + px) as usize][3] as f64;
                assert!((got - expected).abs() < 1e-6, "pixel ({px}, {py}): alpha {got}, expected {expected}");
            }
        }
    }
}
