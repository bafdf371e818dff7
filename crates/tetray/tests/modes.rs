//! Rendering modes against the brute-force reference (`tests/reference`): maximum intensity projection,
//! isosurfaces composited with the volume, shaded volume rendering and clipping planes, each lit with
//! smooth and with flat normals; and the isosurface of a linear field landing exactly on its plane.

mod reference;

use reference::{compare, meshes, pixel_ray, Reference};
use tetray::camera::{Camera, Orbit};
use tetray::frame::{Frame, ImageSize};
use tetray::integrate::surfaces::{iso_crossings, ClipPlane, Isosurface, Lighting, Normals};
use tetray::integrate::IntegratorKind;
use tetray::transfer::{ColorNode, OpacityNode, TransferFunction};
use tetray::walk::{walk_pixel, Flow, Scalars};
use tetray::{Field, Mesh, RenderSettings, Scene};

const TOLERANCE: f64 = 1e-5;

fn transfer() -> TransferFunction {
    TransferFunction::new(
        vec![
            ColorNode { u: 0.0, rgb: [0.1, 0.2, 0.9] },
            ColorNode { u: 0.4, rgb: [0.9, 0.3, 0.1] },
            ColorNode { u: 1.0, rgb: [1.0, 1.0, 0.5] },
        ],
        vec![
            OpacityNode { u: 0.1, opacity: 0.3 },
            OpacityNode { u: 0.6, opacity: 1.5 },
            OpacityNode { u: 1.0, opacity: 0.8 },
        ],
    )
    .expect("valid")
}

/// Renders `settings` on each view with the engine and the reference; returns the worst difference.
fn check_views(scene: &Scene, base: &RenderSettings, label: &str) -> f64 {
    let mut worst = 0.0f64;
    let mut failures = Vec::new();
    for (az, el, roll, orthographic) in
        [(30.0, 20.0, 0.0, false), (-60.0, 45.0, 10.0, true), (150.0, -30.0, 0.0, false), (0.0, 90.0, 0.0, true)]
    {
        let orbit =
            Orbit { azimuth_deg: az, elevation_deg: el, roll_deg: roll, zoom: 1.3, orthographic, view_angle_deg: 30.0 };
        let mut s = base.clone();
        s.camera = Camera::orbit(&scene.mesh.bounds(), &orbit).expect("camera");
        let rendered = scene.render(&s, Default::default()).expect("render");
        assert_eq!(rendered.stats.rays.failed_rays, 0);
        assert!(rendered.stats.rays.active_pixels > 0, "{label}: the view misses the mesh");
        let expected = Reference::new(&scene.mesh, &s).render(&s.camera, s.size.width, s.size.height);
        let d = compare(&rendered.image, &expected);
        worst = worst.max(d.max);
        if d.max > TOLERANCE {
            failures.push(format!(
                "{label}, view az {az} el {el} ortho {orthographic}: max error {:.3e} at pixel {:?} channel {} (engine {}, reference {})",
                d.max, d.pixel, d.channel, d.engine, d.reference
            ));
        }
    }
    eprintln!("{label}: max error {worst:.3e}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    worst
}

fn base_settings(scene: &Scene, field: &str) -> RenderSettings {
    let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit::default()).expect("camera");
    let mut s = RenderSettings::new(camera, ImageSize { width: 26, height: 22 });
    s.field = Some(field.to_string());
    s.transfer = transfer();
    s.unit_distance = Some(0.5);
    s
}

#[test]
fn maximum_intensity_projection_matches_the_reference() {
    for (name, mesh) in [("convex box", meshes::convex_box()), ("disconnected boxes", meshes::disconnected_boxes())] {
        let scene = Scene::new(mesh).expect("scene");
        for field in ["f", "c"] {
            let mut s = base_settings(&scene, field);
            s.options.integrator = IntegratorKind::Mip;
            check_views(&scene, &s, &format!("MIP, {name}, field {field}"));
        }
    }
}

#[test]
fn isosurfaces_composite_with_the_volume_in_depth_order() {
    let cases = [("convex box", meshes::convex_box()), ("notched box", meshes::notched_box())];
    for ((name, mesh), normals) in cases.into_iter().flat_map(|c| [(c.clone(), Normals::Smooth), (c, Normals::Flat)]) {
        let name = format!("{name}, {normals:?} normals");
        let scene = Scene::new(mesh).expect("scene");
        let (lo, hi) = scene.mesh.field("f").unwrap().finite_range().unwrap();
        let mut s = base_settings(&scene, "f");
        s.options.normals = normals;
        s.options.isosurfaces = vec![
            Isosurface { value: lo + 0.3 * (hi - lo), rgb: [0.2, 0.9, 0.3], opacity: 0.4 },
            Isosurface { value: lo + 0.7 * (hi - lo), rgb: [0.9, 0.9, 0.9], opacity: 0.8 },
        ];
        check_views(&scene, &s, &format!("isosurfaces, {name}"));
        // Opaque surfaces over a clear volume: only the nearest surface shows.
        s.transfer = TransferFunction::new(
            vec![ColorNode { u: 0.0, rgb: [0.0; 3] }],
            vec![OpacityNode { u: 0.0, opacity: 0.0 }],
        )
        .unwrap();
        s.options.isosurfaces[0].opacity = 1.0;
        check_views(&scene, &s, &format!("opaque isosurfaces, {name}"));
    }
}

#[test]
fn shaded_volume_rendering_matches_the_reference() {
    let scene = Scene::new(meshes::convex_box()).expect("scene");
    for kind in [IntegratorKind::Exact, IntegratorKind::Bunyk] {
        for normals in [Normals::Smooth, Normals::Flat] {
            let mut s = base_settings(&scene, "f");
            s.options.integrator = kind;
            s.options.lighting = Some(Lighting::default());
            s.options.normals = normals;
            check_views(&scene, &s, &format!("shaded volume, {kind:?}, {normals:?} normals"));
        }
    }
}

#[test]
fn clipping_planes_cut_the_rays_like_a_brute_force_cut() {
    let cases = [("convex box", meshes::convex_box()), ("disconnected boxes", meshes::disconnected_boxes())];
    for ((name, mesh), normals) in cases.into_iter().flat_map(|c| [(c.clone(), Normals::Smooth), (c, Normals::Flat)]) {
        let name = format!("{name}, {normals:?} normals");
        let scene = Scene::new(mesh).expect("scene");
        let c = scene.mesh.bounds().center();
        let mut s = base_settings(&scene, "f");
        s.options.normals = normals;
        s.options.clip_planes = vec![ClipPlane { point: c, normal: [0.3, -1.0, 0.4] }];
        check_views(&scene, &s, &format!("one clip plane, {name}"));
        // Shaded, so that the lighting's rule on clipped segments is compared too.
        s.options.lighting = Some(Lighting::default());
        check_views(&scene, &s, &format!("one clip plane, shaded, {name}"));
        s.options.clip_planes.push(ClipPlane { point: [c[0] - 0.2, c[1], c[2]], normal: [1.0, 0.2, 0.0] });
        s.options.isosurfaces = vec![Isosurface { value: 0.8, rgb: [0.9, 0.9, 0.2], opacity: 0.6 }];
        check_views(&scene, &s, &format!("two clip planes and a surface, {name}"));
        // Planes that keep nothing leave an empty image.
        s.options.clip_planes = vec![ClipPlane { point: [0.0, 0.0, 1e3], normal: [0.0, 0.0, 1.0] }];
        let rendered = scene.render(&s, Default::default()).unwrap();
        assert!(rendered.image.pixels.iter().all(|p| *p == [0.0; 4]));
    }
}

#[test]
fn the_isosurface_of_a_linear_field_lands_on_its_plane() {
    // f = 0.7 x - 0.2 y + 0.4 z on a jittered box: the iso-surface f = v is a plane.
    let mesh = meshes::convex_box();
    let f = |p: [f64; 3]| 0.7 * p[0] - 0.2 * p[1] + 0.4 * p[2];
    let values = mesh.points().iter().map(|&p| f(p)).collect();
    let mesh = Mesh::new(mesh.points().to_vec(), mesh.tets().to_vec())
        .unwrap()
        .with_field(Field::point("lin", values))
        .unwrap();
    let scene = Scene::new(mesh).unwrap();
    let v = 0.45;
    let isos = [Isosurface { value: v, rgb: [1.0; 3], opacity: 1.0 }];
    let mut hits = 0;
    for orthographic in [false, true] {
        let orbit = Orbit { azimuth_deg: 35.0, elevation_deg: 25.0, zoom: 1.2, orthographic, ..Orbit::default() };
        let camera = Camera::orbit(&scene.mesh.bounds(), &orbit).unwrap();
        let size = ImageSize { width: 31, height: 29 };
        let frame = Frame::new(&scene.mesh, &scene.topology, &camera, size);
        let scalars = Scalars::from_field(scene.mesh.field("lin").unwrap());
        let mut found = Vec::new();
        for py in 0..size.height {
            for px in 0..size.width {
                let ray = pixel_ray(&camera, size.width, size.height, px, py);
                walk_pixel(&frame, scalars, (py * size.width + px) as usize, |seg| {
                    iso_crossings(seg, &isos, &mut found);
                    for &(t, _) in &found {
                        let e = (f(ray.at(t)) - v).abs();
                        assert!(e < 1e-9, "pixel ({px}, {py}): the crossing is {e:e} off the plane");
                        hits += 1;
                    }
                    Flow::Continue
                });
            }
        }
    }
    assert!(hits > 200, "only {hits} rays met the surface");
}
