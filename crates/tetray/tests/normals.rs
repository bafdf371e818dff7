//! Smooth normals on a sphere: the isosurface `r² = 0.36` of a ball's tet mesh, whose true normal at
//! every point is radial. Smooth normals (point gradients interpolated in the cell) must be within a
//! stated angle of it and much closer than the flat ones (each cell's gradient); the engine's lit
//! surface must show exactly the normal the rule gives; and engine and brute-force reference must agree
//! to 1e-5 with either kind of normal, for isosurfaces and shaded volumes.

mod reference;

use reference::{compare, dot, meshes, norm, pixel_ray, sub, Reference};
use tetray::camera::{Camera, Orbit};
use tetray::frame::{Frame, ImageSize};
use tetray::integrate::surfaces::{cell_gradient, iso_crossings, Isosurface, Lighting, Normals};
use tetray::transfer::{ColorNode, OpacityNode, TransferFunction};
use tetray::walk::{walk_pixel, Flow, Scalars};
use tetray::{RenderSettings, Scene};

/// Points a side of the ball's grid: 12 cells across the diameter (8640 tets).
const BALL_POINTS: usize = 13;
/// How far the grid's surface is moved towards the sphere ([`meshes::ball`]).
const BALL_ROUNDING: f64 = 0.6;
/// The isosurface: the sphere of radius 0.6.
const ISO: f64 = 0.36;
/// The stated bound on the smooth normal's angle to the radial direction (degrees), for this mesh.
const SMOOTH_MAX_DEG: f64 = 3.0;

fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    (dot(a, b) / (norm(a) * norm(b))).clamp(-1.0, 1.0).acos().to_degrees()
}

/// The barycentric weights of `x` in the tetrahedron `p` (test code, independent of the engine's).
fn weights(p: [[f64; 3]; 4], x: [f64; 3]) -> [f64; 4] {
    let m = [sub(p[1], p[0]), sub(p[2], p[0]), sub(p[3], p[0])];
    let d = sub(x, p[0]);
    let det = |a: [f64; 3], b: [f64; 3], c: [f64; 3]| {
        a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])
    };
    let full = det(m[0], m[1], m[2]);
    let l1 = det(d, m[1], m[2]) / full;
    let l2 = det(m[0], d, m[2]) / full;
    let l3 = det(m[0], m[1], d) / full;
    [1.0 - l1 - l2 - l3, l1, l2, l3]
}

fn clear_transfer() -> TransferFunction {
    TransferFunction::new(vec![ColorNode { u: 0.0, rgb: [0.0; 3] }], vec![OpacityNode { u: 0.0, opacity: 0.0 }])
        .expect("valid")
}

#[test]
fn smooth_normals_of_a_sphere_are_radial_within_the_bound_and_the_engine_lights_with_them() {
    let scene = Scene::new(meshes::ball(BALL_POINTS, BALL_ROUNDING)).expect("scene");
    let field = scene.mesh.field("r2").unwrap();
    let gradients = scene.point_gradients(field);
    let isos = [Isosurface { value: ISO, rgb: [1.0; 3], opacity: 1.0 }];
    // Diffuse only: a pixel of the opaque white surface over a clear volume is |n̂ · view direction|.
    let cosine_only = Lighting { ambient: 0.0, diffuse: 1.0, specular: 0.0, shininess: 1.0 };
    let (mut smooth, mut flat) = (Vec::new(), Vec::new());
    let mut worst_pixel = 0.0f64;
    for (azimuth, orthographic) in [(30.0, false), (-70.0, true), (160.0, false)] {
        let orbit = Orbit { azimuth_deg: azimuth, elevation_deg: 25.0, zoom: 1.1, orthographic, ..Orbit::default() };
        let camera = Camera::orbit(&scene.mesh.bounds(), &orbit).unwrap();
        let size = ImageSize { width: 48, height: 40 };
        let mut settings = RenderSettings::new(camera, size);
        settings.field = Some("r2".into());
        settings.transfer = clear_transfer();
        settings.options.isosurfaces = isos.to_vec();
        settings.options.lighting = Some(cosine_only);
        let image = scene.render(&settings, Default::default()).unwrap().image;
        let frame = Frame::new(&scene.mesh, &scene.topology, &camera, size);
        let forward = reference::view_basis(&camera).2;
        for py in 0..size.height {
            for px in 0..size.width {
                let pixel = (py * size.width + px) as usize;
                let ray = pixel_ray(&camera, size.width, size.height, px, py);
                let mut first: Option<[f64; 3]> = None;
                let mut found = Vec::new();
                walk_pixel(&frame, Scalars::from_field(field), pixel, |seg| {
                    iso_crossings(seg, &isos, &mut found);
                    for &(t, _) in &found {
                        let x = ray.at(t);
                        let tet = scene.mesh.tets()[seg.cell as usize];
                        let p = tet.map(|v| scene.mesh.points()[v as usize]);
                        let w = weights(p, x);
                        let mut n = [0.0; 3];
                        for (&v, wv) in tet.iter().zip(w) {
                            let g = gradients.at(v);
                            (0..3).for_each(|a| n[a] += wv * g[a] as f64);
                        }
                        smooth.push(angle_deg(n, x));
                        let g =
                            cell_gradient(p, tet.map(|v| field.values[v as usize])).expect("a ball cell is not flat");
                        flat.push(angle_deg(g, x));
                        first.get_or_insert(n);
                    }
                    Flow::Continue
                });
                let shown = image.pixels[pixel][0] as f64;
                let expected = first.map_or(0.0, |n| (dot(n, forward) / norm(n)).abs());
                let e = (shown - expected).abs();
                worst_pixel = worst_pixel.max(e);
                assert!(e < 1e-5, "view az {azimuth}, pixel ({px}, {py}): engine {shown}, the rule {expected}");
            }
        }
    }
    let stats = |a: &[f64]| (a.iter().copied().fold(0.0, f64::max), a.iter().sum::<f64>() / a.len() as f64);
    let ((smax, smean), (fmax, fmean)) = (stats(&smooth), stats(&flat));
    eprintln!(
        "sphere r = 0.6 on a {BALL_POINTS}^3-point ball, {} crossings: angle to the radial normal, smooth max \
         {smax:.3}° mean {smean:.3}°, flat max {fmax:.3}° mean {fmean:.3}°; lit pixels within {worst_pixel:.1e} of \
         the rule",
        smooth.len()
    );
    assert!(smooth.len() > 800, "only {} crossings", smooth.len());
    assert!(smax < SMOOTH_MAX_DEG, "smooth normals up to {smax}° off radial (bound {SMOOTH_MAX_DEG}°)");
    assert!(
        smean * 3.0 < fmean && smax * 4.0 < fmax,
        "smooth ({smax}°, {smean}°) not much closer than flat ({fmax}°, {fmean}°)"
    );
}

#[test]
fn engine_and_reference_agree_on_a_sphere_with_either_normals() {
    let scene = Scene::new(meshes::ball(9, BALL_ROUNDING)).expect("scene");
    let transfer = TransferFunction::new(
        vec![ColorNode { u: 0.0, rgb: [0.9, 0.3, 0.1] }, ColorNode { u: 1.0, rgb: [0.2, 0.5, 1.0] }],
        vec![
            OpacityNode { u: 0.0, opacity: 0.2 },
            OpacityNode { u: 0.5, opacity: 1.0 },
            OpacityNode { u: 1.0, opacity: 0.1 },
        ],
    )
    .unwrap();
    let mut worst = [0.0f64; 2];
    for (i, normals) in [Normals::Flat, Normals::Smooth].into_iter().enumerate() {
        for (shade, iso) in [(false, true), (true, false), (true, true)] {
            for (azimuth, orthographic) in [(30.0, false), (-110.0, true)] {
                let orbit = Orbit { azimuth_deg: azimuth, zoom: 1.2, orthographic, ..Orbit::default() };
                let camera = Camera::orbit(&scene.mesh.bounds(), &orbit).unwrap();
                let mut s = RenderSettings::new(camera, ImageSize { width: 24, height: 20 });
                s.field = Some("r2".into());
                s.transfer = transfer.clone();
                s.unit_distance = Some(0.8);
                s.options.normals = normals;
                s.options.lighting = shade.then(Lighting::default);
                if iso {
                    s.options.isosurfaces = vec![
                        Isosurface { value: 0.27, rgb: [1.0, 0.9, 0.7], opacity: 0.6 },
                        Isosurface { value: 0.64, rgb: [0.6, 1.0, 0.6], opacity: 0.5 },
                    ];
                }
                let image = scene.render(&s, Default::default()).unwrap().image;
                let expected = Reference::new(&scene.mesh, &s).render(&s.camera, s.size.width, s.size.height);
                let d = compare(&image, &expected);
                worst[i] = worst[i].max(d.max);
                assert!(
                    d.max < 1e-5,
                    "{normals:?}, shade {shade}, iso {iso}, az {azimuth}: {:.3e} at {:?} channel {} (engine {}, reference {})",
                    d.max,
                    d.pixel,
                    d.channel,
                    d.engine,
                    d.reference
                );
            }
        }
    }
    eprintln!("sphere, engine against reference: flat {:.2e}, smooth {:.2e}", worst[0], worst[1]);
}

#[test]
fn gradients_follow_a_replaced_field_and_smooth_differs_from_flat() {
    // The gradients are cached per field; replacing the field must not reuse them.
    let mut scene = Scene::new(meshes::ball(7, BALL_ROUNDING)).expect("scene");
    let before = scene.point_gradients(scene.mesh.field("r2").unwrap());
    let doubled: Vec<f64> = scene.mesh.points().iter().map(|p| p[0]).collect();
    scene.mesh.add_field(tetray::Field::point("r2", doubled)).unwrap();
    let after = scene.point_gradients(scene.mesh.field("r2").unwrap());
    assert_ne!(before.as_slice(), after.as_slice(), "the replaced field's gradients were reused");
    // s = x: every point gradient points along +x.
    assert!(after.as_slice().iter().all(|g| g[0] > 0.0 && g[1].abs() < 1e-6 && g[2].abs() < 1e-6));
    // And the two rules give different images of the same surface.
    let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit::default()).unwrap();
    let mut s = RenderSettings::new(camera, ImageSize { width: 20, height: 20 });
    s.field = Some("f".into());
    scene.mesh.add_field(tetray::Field::point("f", scene.mesh.points().iter().map(|p| dot(*p, *p)).collect())).unwrap();
    s.transfer = clear_transfer();
    s.options.isosurfaces = vec![Isosurface { value: 0.3, rgb: [1.0; 3], opacity: 1.0 }];
    let smooth = scene.render(&s, Default::default()).unwrap().image;
    s.options.normals = Normals::Flat;
    let flat = scene.render(&s, Default::default()).unwrap().image;
    assert_ne!(smooth.pixels, flat.pixels);
}
