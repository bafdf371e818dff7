//! Closed-form checks of the engine, and the properties of the frame renderer (threads, progressive
//! passes, cancellation, progress reports).
//!
//! The closed-form checks read the engine's f64 light per pixel (the walk and the integrator, as
//! `render::shade_pixel` drives them) to compare at 1e-9, and check that the float image holds exactly
//! those values rounded to f32.

mod reference;

use reference::{engine_light, meshes, pixel_ray, Ray, RefTransfer};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use tetray::camera::{Camera, Orbit, Projection};
use tetray::frame::ImageSize;
use tetray::integrate::{IntegratorKind, PixelLight};
use tetray::render::{RenderControl, RenderOptions, TileReport};
use tetray::transfer::{ColorNode, OpacityNode, TransferFunction};
use tetray::{Field, Mesh, RenderError, RenderSettings, Rendered, Scene};

fn tf(color: &[(f64, [f64; 3])], opacity: &[(f64, f64)]) -> TransferFunction {
    TransferFunction::new(
        color.iter().map(|&(u, rgb)| ColorNode { u, rgb }).collect(),
        opacity.iter().map(|&(u, opacity)| OpacityNode { u, opacity }).collect(),
    )
    .expect("valid transfer function")
}

fn settings(camera: Camera, w: u32, h: u32, field: &str, transfer: TransferFunction) -> RenderSettings {
    let mut s = RenderSettings::new(camera, ImageSize { width: w, height: h });
    s.field = Some(field.to_string());
    s.transfer = transfer;
    s.options.early_termination = None;
    s
}

/// Renders, and checks the float image is the f64 light rounded to f32, channel by channel.
fn render_both(scene: &Scene, s: &RenderSettings) -> (Rendered, Vec<PixelLight>) {
    let rendered = scene.render(s, Default::default()).expect("render");
    assert_eq!(rendered.stats.rays.failed_rays, 0);
    let light = engine_light(scene, s);
    for (i, (p, l)) in rendered.image.pixels.iter().zip(&light).enumerate() {
        let want = [l.color[0] as f32, l.color[1] as f32, l.color[2] as f32, l.opacity as f32];
        assert_eq!(
            p.map(f32::to_bits),
            want.map(f32::to_bits),
            "pixel {i}: image {p:?} is not the f64 light {l:?} as f32"
        );
    }
    (rendered, light)
}

/// The chord length of a ray through the box `[lo, hi]` (slabs). A ray parallel to a slab and exactly
/// on its boundary plane counts as inside when the engine's symbolic move of orthographic rays,
/// `(ε, ε²)` along (right, up), takes it inside.
fn chord(ray: &Ray, lo: [f64; 3], hi: [f64; 3]) -> (f64, f64) {
    let (mut t0, mut t1) = (ray.t_min, f64::INFINITY);
    for k in 0..3 {
        let (o, d) = (ray.origin[k], ray.dir[k]);
        if d == 0.0 {
            let push = if ray.right[k] != 0.0 { ray.right[k] } else { ray.up[k] };
            let inside = (o > lo[k] && o < hi[k]) || (o == lo[k] && push > 0.0) || (o == hi[k] && push < 0.0);
            if !inside {
                return (0.0, 0.0);
            }
            continue;
        }
        let (a, b) = ((lo[k] - o) / d, (hi[k] - o) / d);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    if t1 > t0 {
        (t0, t1)
    } else {
        (0.0, 0.0)
    }
}

fn views_of(bounds: &tetray::mesh::Bounds) -> Vec<(String, Camera)> {
    let mut v = Vec::new();
    for (az, el, roll, ortho, zoom) in [
        (30.0, 20.0, 0.0, true, 1.0),
        (-60.0, 45.0, 10.0, true, 1.3),
        (30.0, 20.0, 0.0, false, 1.0),
        (135.0, -40.0, 0.0, false, 1.4),
        (200.0, 70.0, -20.0, false, 0.8),
    ] {
        let orbit = Orbit {
            azimuth_deg: az,
            elevation_deg: el,
            roll_deg: roll,
            zoom,
            orthographic: ortho,
            view_angle_deg: 30.0,
        };
        v.push((format!("orbit az {az} el {el} roll {roll} ortho {ortho}"), Camera::orbit(bounds, &orbit).unwrap()));
    }
    v
}

// ---------------------------------------------------------------------------------------------------
// (a) constant scalar in a cube: alpha = 1 - exp(-tau L)

#[test]
fn constant_field_in_a_cube_gives_the_chord_length_law() {
    let base = meshes::box_mesh([5, 5, 5], [0.0; 3], [0.25; 3], 0.1);
    let n = base.points().len();
    let mesh = base.with_field(Field::point("k", vec![0.5; n])).unwrap();
    let scene = Scene::new(mesh).unwrap();
    let (lo, hi) = ([0.0; 3], [1.0; 3]);
    let rgb = [0.3, 0.6, 0.9];
    let mut views = views_of(&scene.mesh.bounds());
    let ortho = |s: f64| Projection::Orthographic { parallel_scale: s };
    // Straight down z with pixel centres at generic positions, and with pixel centres exactly on the
    // cube's faces and grid lines (spacing 0.125 = pixel size): x and y in {-0.625, ..., 1.75}.
    views.push((
        "down z, generic".into(),
        Camera::look_at([0.513, 0.529, 5.0], [0.513, 0.529, 0.0], [0.0, 1.0, 0.0], ortho(0.8)).unwrap(),
    ));
    views.push((
        "down z, on faces".into(),
        Camera::look_at([0.5625, 0.5625, 5.0], [0.5625, 0.5625, 0.0], [0.0, 1.0, 0.0], ortho(1.25)).unwrap(),
    ));
    views.push((
        "up z, on faces, rolled".into(),
        Camera::look_at([0.5625, 0.5625, -5.0], [0.5625, 0.5625, 0.0], [1.0, 1.0, 0.0], ortho(1.25)).unwrap(),
    ));
    views.push((
        "along -x, on faces".into(),
        Camera::look_at([5.0, 0.5625, 0.4375], [0.0, 0.5625, 0.4375], [0.0, 0.0, 1.0], ortho(1.25)).unwrap(),
    ));
    let mut worst = (0.0f64, 0.0f64);
    let mut inside_pixels = 0;
    for (unit, opacity) in [(Some(1.0), 1.3), (None, 0.013)] {
        for (name, camera) in &views {
            let mut s = settings(*camera, 20, 20, "k", tf(&[(0.0, rgb)], &[(0.0, opacity)]));
            s.range = Some((0.0, 1.0));
            s.unit_distance = unit;
            let tau = opacity / unit.unwrap_or(3f64.sqrt() / 100.0);
            let (rendered, light) = render_both(&scene, &s);
            for py in 0..20 {
                for px in 0..20 {
                    let i = (py * 20 + px) as usize;
                    let (t0, t1) = chord(&pixel_ray(camera, 20, 20, px, py), lo, hi);
                    let l = t1 - t0;
                    let alpha = -(-tau * l).exp_m1();
                    let got = light[i];
                    let ea = (got.opacity - alpha).abs();
                    let ec = (0..3).map(|k| (got.color[k] - rgb[k] * alpha).abs()).fold(0.0, f64::max);
                    assert!(
                        ea <= 1e-9,
                        "{name}, unit {unit:?}: pixel ({px}, {py}) alpha {} but 1 - exp(-tau L) = {alpha} (L = {l})",
                        got.opacity
                    );
                    assert!(
                        ec <= 1e-9,
                        "{name}, unit {unit:?}: pixel ({px}, {py}) colour {:?} but {alpha} * {rgb:?} (error {ec:.3e})",
                        got.color
                    );
                    worst = (worst.0.max(ea), worst.1.max(ec));
                    if l == 0.0 {
                        assert_eq!(rendered.image.pixels[i], [0.0; 4], "{name}: pixel ({px}, {py}) misses the cube");
                    } else {
                        inside_pixels += 1;
                    }
                }
            }
        }
    }
    assert!(inside_pixels > 1000);
    eprintln!("constant cube: max alpha error {:.3e}, max colour error {:.3e}", worst.0, worst.1);
}

// ---------------------------------------------------------------------------------------------------
// (b) a linear field through a slab with a linear opacity ramp

#[test]
fn linear_field_through_a_slab_matches_the_closed_form() {
    let base = meshes::box_mesh([5, 5, 3], [0.0; 3], [0.25, 0.25, 0.2], 0.1);
    let lin = |p: [f64; 3]| 0.2 + 0.5 * p[0] + 0.3 * p[1] + 1.5 * p[2];
    let values = base.points().iter().map(|&p| lin(p)).collect();
    let mesh = base.with_field(Field::point("lin", values)).unwrap();
    let scene = Scene::new(mesh).unwrap();
    let (lo, hi) = ([0.0; 3], [1.0, 1.0, 0.4]);
    let colors = [(0.0, [0.1, 0.2, 0.9]), (0.3, [0.9, 0.3, 0.1]), (0.55, [0.2, 0.9, 0.3]), (1.0, [1.0, 1.0, 0.5])];
    let transfer = tf(&colors, &[(0.0, 0.5), (1.0, 3.0)]);
    let reference_tf = RefTransfer::new(&transfer);
    let (range, unit) = ((0.0, 2.0), 0.5);
    let tau_of = |s: f64| (0.5 + 2.5 * (s - range.0) / (range.1 - range.0)) / unit;
    let mut views = views_of(&scene.mesh.bounds());
    views.push((
        "down z".into(),
        Camera::look_at(
            [0.51, 0.52, 3.0],
            [0.51, 0.52, 0.0],
            [0.0, 1.0, 0.0],
            Projection::Orthographic { parallel_scale: 0.7 },
        )
        .unwrap(),
    ));
    let mut worst = (0.0f64, 0.0f64);
    for (name, camera) in &views {
        let mut s = settings(*camera, 24, 24, "lin", transfer.clone());
        s.range = Some(range);
        s.unit_distance = Some(unit);
        let (_, light) = render_both(&scene, &s);
        for py in 0..24 {
            for px in 0..24 {
                let ray = pixel_ray(camera, 24, 24, px, py);
                let (t0, t1) = chord(&ray, lo, hi);
                let l = t1 - t0;
                let got = light[(py * 24 + px) as usize];
                if l == 0.0 {
                    assert_eq!((got.color, got.opacity), ([0.0; 3], 0.0));
                    continue;
                }
                let (s0, s1) = (lin(ray.at(t0)), lin(ray.at(t1)));
                let (tau0, tau1) = (tau_of(s0), tau_of(s1));
                // ∫ of a linear extinction.
                let depth = 0.5 * (tau0 + tau1) * l;
                let alpha = -(-depth).exp_m1();
                // Colour: ∫ c(u(t)) τ(t) exp(-D(t)) dt with D(t) in closed form, split at colour nodes.
                let scalar = |x: f64| s0 + (s1 - s0) * x / l;
                let mut cuts = vec![0.0, l];
                for &(u, _) in &colors {
                    let x = (u * (range.1 - range.0) + range.0 - s0) / (s1 - s0) * l;
                    if x > 0.0 && x < l {
                        cuts.push(x);
                    }
                }
                cuts.sort_by(f64::total_cmp);
                let mut color = [0.0; 3];
                for w in cuts.windows(2) {
                    let f = |x: f64| {
                        let c = reference_tf.color((scalar(x) - range.0) / (range.1 - range.0));
                        let e = (tau0 + (tau1 - tau0) * x / l) * (-(tau0 * x + 0.5 * (tau1 - tau0) * x * x / l)).exp();
                        [c[0] * e, c[1] * e, c[2] * e]
                    };
                    let i = reference::integrate(&f, w[0], w[1], 1e-14);
                    for k in 0..3 {
                        color[k] += i[k];
                    }
                }
                let ea = (got.opacity - alpha).abs();
                let ec = (0..3).map(|k| (got.color[k] - color[k]).abs()).fold(0.0, f64::max);
                worst = (worst.0.max(ea), worst.1.max(ec));
                assert!(
                    ea <= 1e-9,
                    "{name}: pixel ({px}, {py}) alpha {} but closed form {alpha} (error {ea:.3e})",
                    got.opacity
                );
                assert!(
                    ec <= 1e-9,
                    "{name}: pixel ({px}, {py}) colour {:?} but quadrature {color:?} (error {ec:.3e})",
                    got.color
                );
            }
        }
    }
    eprintln!("linear slab: max alpha error {:.3e}, max colour error {:.3e}", worst.0, worst.1);
}

// ---------------------------------------------------------------------------------------------------
// (c) the paper's integrator by hand

/// Tet A = (0,0,0) (1,0,0) (0,1,0) (0,0,1); tet B shares A's slanted face and has its apex at (1,1,1).
/// The field is s = z in both. The ray x = 0.2, y = 0.3 along +z crosses A for z in [0, 0.5] and B for
/// z in [0.5, 0.9].
fn two_tets(with_b: bool) -> Scene {
    let points = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0]];
    let mut tets = vec![[0, 1, 2, 3]];
    if with_b {
        tets.push([1, 2, 3, 4]);
    }
    let s = points.iter().map(|p| p[2]).collect();
    Scene::new(Mesh::new(points, tets).unwrap().with_field(Field::point("z", s)).unwrap()).unwrap()
}

fn bunyk_settings(opacity: [f64; 2]) -> RenderSettings {
    let camera = Camera::look_at(
        [0.2, 0.3, -5.0],
        [0.2, 0.3, 0.0],
        [0.0, 1.0, 0.0],
        Projection::Orthographic { parallel_scale: 0.1 },
    )
    .unwrap();
    let mut s = settings(
        camera,
        1,
        1,
        "z",
        tf(&[(0.0, [0.2, 0.4, 0.6]), (1.0, [1.0, 0.5, 0.0])], &[(0.0, opacity[0]), (1.0, opacity[1])]),
    );
    s.range = Some((0.0, 1.0));
    s.unit_distance = Some(1.0);
    s.options.integrator = IntegratorKind::Bunyk;
    s
}

#[test]
fn bunyk_single_segment_matches_the_papers_formula_by_hand() {
    // Thin segment: z 0 -> 0.5, u 0 -> 0.5, so c_c = (0.2, 0.4, 0.6), c_n = (0.6, 0.45, 0.3),
    // o_c = 0.4, o_n = 0.8, Δz = 0.5, C_c = O_c = 0:
    //   O_n = ½(0.4 + 0.8)·0.5 = 0.3
    //   C_n = ½(c_c + c_n)·0.5 - (3c_c·0.4 + 5c_n·0.4 + c_c·0.8 + 3c_n·0.8)·0.25/24
    //   red: 0.2 - 3.04/96, green: 0.2125 - 2.78/96, blue: 0.225 - 2.52/96.
    // Thick segment, opacity 3 -> 5 per unit: o_c = 3, o_n = 4, O_n = 1.75 (past 1):
    //   red: 0.2 - 18.8/96, green: 0.2125 - 17.35/96, blue: 0.225 - 15.9/96.
    let scene = two_tets(false);
    for (opacity, want) in [
        ([0.4, 1.2], [0.2 - 3.04 / 96.0, 0.2125 - 2.78 / 96.0, 0.225 - 2.52 / 96.0, 0.3]),
        ([3.0, 5.0], [0.2 - 18.8 / 96.0, 0.2125 - 17.35 / 96.0, 0.225 - 15.9 / 96.0, 1.75]),
    ] {
        let s = bunyk_settings(opacity);
        let (rendered, light) = render_both(&scene, &s);
        let got = [light[0].color[0], light[0].color[1], light[0].color[2], light[0].opacity];
        for k in 0..4 {
            assert!(
                (got[k] - want[k]).abs() <= 1e-12,
                "opacity {opacity:?}: channel {k} is {} but the paper's formula gives {}",
                got[k],
                want[k]
            );
        }
        // The float image keeps the raw opacity, even above 1; only the PNG clamps.
        assert_eq!(rendered.image.pixels[0][3], want[3] as f32);
        if want[3] > 1.0 {
            assert!(rendered.image.pixels[0][3] > 1.0);
            let png = rendered.image.to_rgba8(tetray::image::Background::Transparent);
            assert_eq!(png[3], 255);
        }
    }
}

#[test]
fn bunyk_two_segments_subtract_colour_once_opacity_passes_one() {
    let scene = two_tets(true);
    let s = bunyk_settings([3.0, 5.0]);
    // Segment A as above: C = (0.2 - 18.8/96, 0.2125 - 17.35/96, 0.225 - 15.9/96), O = 1.75.
    let (c_a, o_a) = ([0.2 - 18.8 / 96.0, 0.2125 - 17.35 / 96.0, 0.225 - 15.9 / 96.0], 1.75);
    // Segment B: z 0.5 -> 0.9, u 0.5 -> 0.9, Δz = 0.4, o_c = 4, o_n = 4.8,
    // c_c = (0.6, 0.45, 0.3), c_n = (0.92, 0.49, 0.06).
    let (dz, o_c, o_n) = (0.4, 4.0, 4.8);
    let (c_c, c_n) = ([0.6, 0.45, 0.3], [0.92, 0.49, 0.06]);
    let want_o = o_a + 0.5 * (o_c + o_n) * dz;
    let want_c: Vec<f64> = (0..3)
        .map(|k| {
            c_a[k]
                - 0.5 * (c_c[k] + c_n[k]) * (o_a - 1.0) * dz
                - (3.0 * c_c[k] * o_c + 5.0 * c_n[k] * o_c + c_c[k] * o_n + 3.0 * c_n[k] * o_n) * dz * dz / 24.0
        })
        .collect();
    let (rendered, light) = render_both(&scene, &s);
    assert_eq!(rendered.stats.rays.cell_steps, 2);
    assert!((light[0].opacity - want_o).abs() <= 1e-12, "opacity {} but {want_o}", light[0].opacity);
    for k in 0..3 {
        assert!((light[0].color[k] - want_c[k]).abs() <= 1e-12, "channel {k}: {} but {}", light[0].color[k], want_c[k]);
        assert!(want_c[k] < c_a[k], "the second segment subtracts colour");
    }
}

/// The reference's closed form is the integral the paper says it is: C = ∫ c(z)(1 - O(z)) dz with c, o
/// linear on the segment (a check of `reference::bunyk_update` itself).
#[test]
fn papers_closed_form_is_the_integral_it_claims() {
    for &(c_acc, o_acc, dz, c_c, c_n, o_c, o_n) in &[
        ([0.0; 3], 0.0, 0.5, [0.2, 0.4, 0.6], [0.6, 0.45, 0.3], 0.4, 0.8),
        ([0.1, -0.2, 0.3], 1.4, 1.7, [1.0, 0.0, 0.5], [0.0, 1.0, 0.25], 3.0, 0.2),
    ] {
        let (c, o) = reference::bunyk_update(c_acc, o_acc, dz, c_c, c_n, o_c, o_n);
        let opacity_at = |z: f64| o_acc + o_c * z + 0.5 * (o_n - o_c) * z * z / dz;
        let f = |z: f64| {
            let w = z / dz;
            let k = 1.0 - opacity_at(z);
            [0, 1, 2].map(|i| (c_c[i] * (1.0 - w) + c_n[i] * w) * k)
        };
        let integral = reference::integrate(&f, 0.0, dz, 1e-14);
        assert!((o - opacity_at(dz)).abs() < 1e-13);
        for k in 0..3 {
            assert!(
                (c[k] - c_acc[k] - integral[k]).abs() < 1e-12,
                "closed form {} vs quadrature {}",
                c[k] - c_acc[k],
                integral[k]
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------------
// (d) threads, progressive passes, cancellation, progress reports

fn determinism_scene() -> (Scene, RenderSettings) {
    let scene = Scene::new(tetray::structured::default_dataset_with_size([14, 12, 10])).unwrap();
    let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit::default()).unwrap();
    let mut s = RenderSettings::new(camera, ImageSize { width: 80, height: 56 });
    s.options = RenderOptions { tile_size: 16, early_termination: None, ..RenderOptions::default() };
    (scene, s)
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(f)
}

fn bits(r: &Rendered) -> Vec<[u32; 4]> {
    r.image.pixels.iter().map(|p| p.map(f32::to_bits)).collect()
}

#[test]
fn images_are_bit_identical_for_any_thread_count_and_pass_order() {
    let (scene, base) = determinism_scene();
    for kind in [IntegratorKind::Exact, IntegratorKind::Bunyk] {
        let mut s = base.clone();
        s.options.integrator = kind;
        let one = in_pool(1, || scene.render(&s, Default::default()).unwrap());
        let four = in_pool(4, || scene.render(&s, Default::default()).unwrap());
        assert!(one.stats.rays.active_pixels > 0);
        assert_eq!(one.stats.rays.failed_rays, 0);
        assert_eq!(one.stats.rays, four.stats.rays, "{kind:?}: ray statistics differ between 1 and 4 threads");
        assert!(bits(&one) == bits(&four), "{kind:?}: 1 and 4 threads give different images");
        let mut p = s.clone();
        p.options.progressive = true;
        let progressive = in_pool(4, || scene.render(&p, Default::default()).unwrap());
        assert_eq!(one.stats.rays, progressive.stats.rays);
        assert!(bits(&one) == bits(&progressive), "{kind:?}: progressive and single-pass images differ");
        let mut t = s.clone();
        t.options.tile_size = 7;
        let other_tiles = in_pool(3, || scene.render(&t, Default::default()).unwrap());
        assert!(bits(&one) == bits(&other_tiles), "{kind:?}: the tile size changes the image");
    }
}

#[test]
fn cancelling_returns_cancelled() {
    let (scene, s) = determinism_scene();
    let cancel = AtomicBool::new(true);
    let calls = Mutex::new(0usize);
    let on_tile = |_: &TileReport<'_>| *calls.lock().unwrap() += 1;
    let r = scene.render(&s, RenderControl { cancel: Some(&cancel), on_tile: Some(&on_tile) });
    assert!(
        matches!(r, Err(RenderError::Cancelled(_))),
        "a render cancelled up front returned {:?}",
        r.as_ref().map(|_| ())
    );
    assert_eq!(*calls.lock().unwrap(), 0, "no tile should run once cancelled");

    // Cancel from the progress callback after the first tile (one thread, so the rest have not started).
    let cancel = AtomicBool::new(false);
    let calls = Mutex::new(0usize);
    let on_tile = |_: &TileReport<'_>| {
        *calls.lock().unwrap() += 1;
        cancel.store(true, Ordering::Relaxed);
    };
    let r = in_pool(1, || scene.render(&s, RenderControl { cancel: Some(&cancel), on_tile: Some(&on_tile) }));
    assert!(
        matches!(r, Err(RenderError::Cancelled(_))),
        "a render cancelled mid-way returned {:?}",
        r.as_ref().map(|_| ())
    );
    assert_eq!(*calls.lock().unwrap(), 1);

    // Not cancelled: renders.
    let cancel = AtomicBool::new(false);
    assert!(scene.render(&s, RenderControl { cancel: Some(&cancel), on_tile: None }).is_ok());
}

#[test]
fn progress_is_reported_once_per_tile_with_the_final_pixels() {
    let (scene, base) = determinism_scene();
    let (w, h, ts) = (base.size.width, base.size.height, base.options.tile_size);
    let tiles = (w.div_ceil(ts) * h.div_ceil(ts)) as usize;
    for progressive in [false, true] {
        let mut s = base.clone();
        s.options.progressive = progressive;
        let passes = if progressive { 4 } else { 1 };
        type Report = (usize, usize, [u32; 4], Vec<(u32, [f32; 4])>, usize, usize);
        let reports: Mutex<Vec<Report>> = Mutex::new(Vec::new());
        let on_tile = |t: &TileReport<'_>| {
            reports.lock().unwrap().push((t.pass, t.passes, t.rect, t.pixels.to_vec(), t.tiles_done, t.tiles_total));
        };
        let rendered =
            in_pool(4, || scene.render(&s, RenderControl { cancel: None, on_tile: Some(&on_tile) }).unwrap());
        let reports = reports.into_inner().unwrap();
        assert_eq!(reports.len(), tiles * passes, "progressive {progressive}: one report per tile and pass");
        let mut done: Vec<usize> = reports.iter().map(|r| r.4).collect();
        done.sort_unstable();
        assert_eq!(done, (1..=tiles * passes).collect::<Vec<_>>(), "tiles_done counts each tile once");
        let mut per_pass: HashMap<(usize, [u32; 4]), usize> = HashMap::new();
        let mut seen = vec![0u32; (w * h) as usize];
        for (pass, np, rect, pixels, _, total) in &reports {
            assert_eq!((*np, *total), (passes, tiles * passes));
            *per_pass.entry((*pass, *rect)).or_default() += 1;
            for &(i, rgba) in pixels {
                let (x, y) = (i % w, i / w);
                assert!(
                    x >= rect[0] && x < rect[2] && y >= rect[1] && y < rect[3],
                    "pixel {i} outside its tile {rect:?}"
                );
                seen[i as usize] += 1;
                assert_eq!(
                    rgba.map(f32::to_bits),
                    rendered.image.pixels[i as usize].map(f32::to_bits),
                    "reported pixel {i} differs from the image"
                );
            }
        }
        assert_eq!(per_pass.len(), tiles * passes);
        assert!(per_pass.values().all(|&c| c == 1), "a tile was reported twice in one pass");
        assert!(seen.iter().all(|&c| c == 1), "progressive {progressive}: every pixel is reported exactly once");
    }
}
