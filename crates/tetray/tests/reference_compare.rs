//! The engine's float image against the brute-force reference renderer (`tests/reference`), per pixel
//! and channel, for convex, non-convex and disconnected meshes, point and cell data, orthographic and
//! perspective views (generic orbits and axis-aligned views whose pixel centres lie exactly on grid
//! vertices, edges and faces), transfer functions with colour and opacity nodes at different positions
//! and with steps, and both integrators. Early termination is off.

mod reference;

use reference::meshes;
use reference::transfers::{tf, tf_spread, tf_steps};
use reference::{compare, engine_light, Diff, Reference, V3};
use tetray::camera::{Camera, Orbit, Projection};
use tetray::frame::ImageSize;
use tetray::integrate::IntegratorKind;
use tetray::render::RenderOptions;
use tetray::transfer::TransferFunction;
use tetray::{Mesh, RenderSettings, Scene};

/// Per pixel and channel, engine (f32) against reference (f64).
const TOLERANCE: f64 = 1e-5;
/// Per pixel and channel, the engine's f64 light (walk and integrator, before rounding) against the
/// reference; both are accurate to about 1e-13.
const TOLERANCE_F64: f64 = 1e-9;

/// Nodes outside [0, 1] and a single (constant) opacity node.
fn tf_outside() -> TransferFunction {
    tf(&[(-0.2, [0.0, 0.1, 1.0]), (0.5, [0.7, 0.7, 0.2]), (1.3, [1.0, 0.5, 0.0])], &[(0.3, 1.2)])
}

/// Small opacities for the default unit distance (bounding-box diagonal / 100).
fn tf_faint() -> TransferFunction {
    tf(
        &[(0.2, [1.0, 0.2, 0.2]), (0.6, [0.2, 1.0, 0.2]), (0.9, [0.2, 0.2, 1.0])],
        &[(0.0, 0.002), (0.3, 0.03), (0.7, 0.005), (1.0, 0.04)],
    )
}

thread_local! {
    static F64_WORST: std::cell::Cell<f64> = const { std::cell::Cell::new(0.0) };
}

/// The field's range widened by 1% on each side, so that no cell value maps exactly onto an end node.
fn padded_range(scene: &Scene, field: &str) -> (f64, f64) {
    let (lo, hi) = scene.mesh.field(field).expect("field").finite_range().expect("finite values");
    (lo - 0.01 * (hi - lo), hi + 0.01 * (hi - lo))
}

/// Renders with the engine and the reference and returns the largest difference; also checks that no
/// ray failed.
fn check(scene: &Scene, settings: &RenderSettings, label: &str, failures: &mut Vec<String>) -> Diff {
    let rendered = scene.render(settings, Default::default()).expect("render");
    if rendered.stats.rays.failed_rays != 0 {
        failures.push(format!("{label}: {} failed rays", rendered.stats.rays.failed_rays));
    }
    let reference = Reference::new(&scene.mesh, settings);
    let expected = reference.render(&settings.camera, settings.size.width, settings.size.height);
    let d = compare(&rendered.image, &expected);
    if let Some(why) = reference::differs_from_one_ray(scene, settings, &rendered) {
        failures.push(format!("{label}: {why}"));
    }
    let light = engine_light(scene, settings);
    let mut e64 = 0.0f64;
    for (l, r) in light.iter().zip(&expected) {
        let got = [l.color[0], l.color[1], l.color[2], l.opacity];
        for k in 0..4 {
            let err = (got[k] - r[k]).abs();
            e64 = if err.is_nan() { f64::INFINITY } else { e64.max(err) };
        }
    }
    F64_WORST.with(|w| w.set(w.get().max(e64)));
    // The engine's f64 light (before the image's rounding to f32) agrees far more closely.
    if e64 > TOLERANCE_F64 {
        failures.push(format!("{label}: f64 light differs from the reference by {e64:.3e}"));
    }
    if d.max > TOLERANCE {
        failures.push(format!(
            "{label}: max error {:.3e} at pixel {:?} channel {} (engine {}, reference {})",
            d.max, d.pixel, d.channel, d.engine, d.reference
        ));
    }
    // A test against nothing would pass: make sure the view sees the mesh.
    assert!(rendered.stats.rays.active_pixels > 0, "{label}: the view misses the mesh");
    d
}

fn settings(
    camera: Camera,
    size: u32,
    field: &str,
    transfer: TransferFunction,
    kind: IntegratorKind,
) -> RenderSettings {
    let mut s = RenderSettings::new(camera, ImageSize { width: size, height: size });
    s.field = Some(field.to_string());
    s.transfer = transfer;
    s.options = RenderOptions { integrator: kind, early_termination: None, ..RenderOptions::default() };
    s
}

const VIEWS: [(f64, f64, f64); 6] =
    [(30.0, 20.0, 0.0), (0.0, 0.0, 0.0), (90.0, 0.0, 0.0), (-50.0, 65.0, 15.0), (160.0, -30.0, 0.0), (10.0, 90.0, 0.0)];

/// Every view, both projections and both integrators, the transfer functions taking turns.
fn orbit_cases(mesh: Mesh, name: &str, field: &str) {
    let scene = Scene::new(mesh).expect("scene");
    let bounds = scene.mesh.bounds();
    // Cell values at exactly the range ends would sit on the transfer functions' end nodes, which
    // `cell_value_on_a_transfer_function_node_renders` tests on its own; keep them off here.
    let cell_range = match scene.mesh.field(field).expect("field").association {
        tetray::Association::Cell => Some(padded_range(&scene, field)),
        tetray::Association::Point => None,
    };
    let mut failures = Vec::new();
    let mut worst = [0.0f64; 2];
    let mut n = 0;
    for (v, &(az, el, roll)) in VIEWS.iter().enumerate() {
        for orthographic in [true, false] {
            let orbit = Orbit {
                azimuth_deg: az,
                elevation_deg: el,
                roll_deg: roll,
                zoom: 1.2,
                orthographic,
                view_angle_deg: 30.0,
            };
            let camera = Camera::orbit(&bounds, &orbit).expect("camera");
            for (k, kind) in [IntegratorKind::Exact, IntegratorKind::Bunyk].into_iter().enumerate() {
                let (transfer, unit, range) = match (v + k) % 4 {
                    0 => (tf_spread(), Some(0.5), None),
                    1 => (tf_steps(), Some(0.7), None),
                    2 => (tf_outside(), Some(1.5), Some((0.2, 0.9))),
                    _ => (tf_faint(), None, None),
                };
                let mut s = settings(camera, 28, field, transfer, kind);
                s.unit_distance = unit;
                s.range = range.or(cell_range);
                let label =
                    format!("{name} view {v} ({az},{el},{roll}) ortho={orthographic} {kind:?} tf {}", (v + k) % 4);
                let d = check(&scene, &s, &label, &mut failures);
                worst[k] = worst[k].max(d.max);
                n += 1;
            }
        }
    }
    eprintln!(
        "{name}: {n} renders, max error exact {:.3e}, bunyk {:.3e}; f64 {:.3e}",
        worst[0],
        worst[1],
        F64_WORST.with(|w| w.get())
    );
    assert!(
        failures.is_empty(),
        "{name}: {} of {n} renders differ from the reference:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn convex_box_point_data_matches_reference() {
    orbit_cases(meshes::convex_box(), "convex box, point data", "f");
}

#[test]
fn convex_box_cell_data_matches_reference() {
    orbit_cases(meshes::convex_box(), "convex box, cell data", "c");
}

#[test]
fn notched_box_matches_reference() {
    orbit_cases(meshes::notched_box(), "notched box, point data", "f");
}

#[test]
fn l_shape_matches_reference() {
    orbit_cases(meshes::l_shape(), "L-shape, point data", "f");
    orbit_cases(meshes::l_shape(), "L-shape, cell data", "c");
}

#[test]
fn disconnected_boxes_match_reference() {
    orbit_cases(meshes::disconnected_boxes(), "disconnected boxes, point data", "f");
    orbit_cases(meshes::disconnected_boxes(), "disconnected boxes, cell data", "c");
}

/// Axis-aligned views of an unjittered grid whose spacing equals the pixel size (0.125), placed so that
/// pixel centres fall exactly on grid vertices, on edges, or on face centres (where the 5-tet split's
/// face diagonals cross). Every such ray lies in faces of several cells; the engine's symbolic
/// perturbation and the reference's numerical one must pick the same cells.
#[test]
fn axis_aligned_views_through_vertices_and_edges_match_reference() {
    let h = 0.125;
    let scene = Scene::new(meshes::exact_grid(8, h, h)).expect("scene");
    let size = 20u32;
    let ortho = Projection::Orthographic { parallel_scale: 0.5 * h * size as f64 };
    // (label, position, focal point, view up); pixel centres sit at (centre + (k - 9.5) h) along right
    // and up, so a centre coordinate of 0.5625 puts them on grid lines and 0.5 between them.
    let z_top = 5.0;
    let views: [(&str, V3, V3, V3); 9] = [
        ("down z, on vertices", [0.5625, 0.5625, z_top], [0.5625, 0.5625, 0.0], [0.0, 1.0, 0.0]),
        ("down z, on x-edges", [0.5625, 0.5, z_top], [0.5625, 0.5, 0.0], [0.0, 1.0, 0.0]),
        ("down z, on y-edges", [0.5, 0.5625, z_top], [0.5, 0.5625, 0.0], [0.0, 1.0, 0.0]),
        ("down z, on face centres", [0.5, 0.5, z_top], [0.5, 0.5, 0.0], [0.0, 1.0, 0.0]),
        ("up z, on vertices", [0.5625, 0.5625, -z_top], [0.5625, 0.5625, 0.0], [0.0, 1.0, 0.0]),
        ("up z, on vertices, rolled", [0.5625, 0.5625, -z_top], [0.5625, 0.5625, 0.0], [1.0, 0.0, 0.0]),
        ("down x, on vertices", [z_top, 0.5625, 0.0625], [0.0, 0.5625, 0.0625], [0.0, 0.0, 1.0]),
        ("down x, on edges", [z_top, 0.5, 0.0625], [0.0, 0.5, 0.0625], [0.0, 0.0, 1.0]),
        ("along -y, on vertices", [0.5625, z_top, 0.0625], [0.5625, 0.0, 0.0625], [0.0, 0.0, 1.0]),
    ];
    let mut failures = Vec::new();
    let mut worst = 0.0f64;
    let mut n = 0;
    for (label, pos, focal, up) in &views {
        let camera = Camera::look_at(*pos, *focal, *up, ortho).expect("camera");
        for field in ["f", "c"] {
            for kind in [IntegratorKind::Exact, IntegratorKind::Bunyk] {
                for (t, transfer) in [tf_spread(), tf_steps()].into_iter().enumerate() {
                    let mut s = settings(camera, size, field, transfer, kind);
                    s.unit_distance = Some(0.3);
                    s.range = Some(padded_range(&scene, field));
                    let name = format!("exact grid {label}, field {field}, {kind:?}, tf {t}");
                    worst = worst.max(check(&scene, &s, &name, &mut failures).max);
                    n += 1;
                }
            }
        }
    }
    // Perspective: with an odd image size the centre column and row of rays lie in the grid planes
    // x = 0.5 and y = 0.5 and the centre ray runs down a grid line.
    let persp = Projection::Perspective { view_angle_deg: 20.0 };
    for (label, pos) in
        [("perspective above the centre line", [0.5, 0.5, 3.0]), ("perspective below", [0.5, 0.5, -3.0])]
    {
        let camera = Camera::look_at(pos, [0.5, 0.5, 0.125], [0.0, 1.0, 0.0], persp).expect("camera");
        for field in ["f", "c"] {
            for kind in [IntegratorKind::Exact, IntegratorKind::Bunyk] {
                let mut s = settings(camera, 21, field, tf_steps(), kind);
                s.unit_distance = Some(0.3);
                s.range = Some(padded_range(&scene, field));
                let name = format!("exact grid {label}, field {field}, {kind:?}");
                worst = worst.max(check(&scene, &s, &name, &mut failures).max);
                n += 1;
            }
        }
    }
    eprintln!("axis-aligned exact grid: {n} renders, max error {worst:.3e}; f64 {:.3e}", F64_WORST.with(|w| w.get()));
    assert!(
        failures.is_empty(),
        "{} of {n} renders differ from the reference:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// A cell whose value is the field's minimum (or maximum) maps to u = 0 (or 1) exactly, where the
/// transfer function has a node: the segment's scalar is constant and sits on a breakpoint. The same
/// happens for point data whenever a segment's two ends have the same value on a node.
#[test]
fn cell_value_on_a_transfer_function_node_renders() {
    let scene = Scene::new(meshes::convex_box()).expect("scene");
    let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit { zoom: 1.2, ..Orbit::default() }).expect("camera");
    let mut failures = Vec::new();
    let mut n = 0;
    for kind in [IntegratorKind::Exact, IntegratorKind::Bunyk] {
        for (t, transfer) in [tf_spread(), tf_steps()].into_iter().enumerate() {
            let mut s = settings(camera, 24, "c", transfer, kind);
            s.unit_distance = Some(0.5);
            let label = format!("cell data, default range, {kind:?}, tf {t}");
            let result = std::panic::catch_unwind(|| {
                let mut f = Vec::new();
                let d = check(&scene, &s, &label, &mut f);
                (d, f)
            });
            match result {
                Ok((d, f)) => {
                    eprintln!("{label}: max error {:.3e}", d.max);
                    failures.extend(f);
                }
                Err(e) => {
                    let msg =
                        e.downcast_ref::<String>().cloned().or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()));
                    failures.push(format!("{label}: the render panicked: {}", msg.unwrap_or_default()));
                }
            }
            n += 1;
        }
    }
    assert!(failures.is_empty(), "{} of {n} renders failed:\n{}", failures.len(), failures.join("\n"));
}

/// Perspective eyes placed in the gaps between the disconnected boxes: only what lies in front of the eye
/// (t > 0) counts, so the boxes behind it must not show; and the eye looking at several boxes at once.
#[test]
fn eye_between_pieces_sees_only_what_is_in_front() {
    let scene = Scene::new(meshes::disconnected_boxes()).expect("scene");
    let wide = Projection::Perspective { view_angle_deg: 100.0 };
    let mut failures = Vec::new();
    let mut worst = 0.0f64;
    for (label, pos, focal) in [
        ("between A and B, looking at A", [0.45, 0.45, 0.6], [0.45, 0.45, 0.0]),
        ("between A and B, looking at B", [0.45, 0.45, 0.6], [0.5, 0.4, 1.0]),
        ("between B and C, looking at A and B", [0.3, 0.3, 1.4], [0.45, 0.45, 0.0]),
        ("between B and C, looking at C", [0.3, 0.3, 1.4], [0.0, 0.2, 2.0]),
    ] {
        let camera = Camera::look_at(pos, focal, [0.0, 1.0, 0.0], wide).expect("camera");
        for field in ["f", "c"] {
            for kind in [IntegratorKind::Exact, IntegratorKind::Bunyk] {
                let mut s = settings(camera, 28, field, tf_spread(), kind);
                s.unit_distance = Some(0.5);
                s.range = Some(padded_range(&scene, field));
                let name = format!("{label}, field {field}, {kind:?}");
                worst = worst.max(check(&scene, &s, &name, &mut failures).max);
            }
        }
    }
    eprintln!("eye between pieces: max error {worst:.3e}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// An orthographic camera placed inside the mesh: the whole line counts, in front of and behind the
/// camera's position.
#[test]
fn orthographic_camera_inside_the_mesh_counts_the_whole_line() {
    let scene = Scene::new(meshes::notched_box()).expect("scene");
    let mut failures = Vec::new();
    let mut worst = 0.0f64;
    for (pos, focal, up) in
        [([0.5, 0.35, 0.3], [0.5, 0.35, 0.0], [0.0, 1.0, 0.0]), ([0.45, 0.4, 0.35], [1.0, 0.9, 0.6], [0.0, 0.0, 1.0])]
    {
        let camera = Camera::look_at(pos, focal, up, Projection::Orthographic { parallel_scale: 0.7 }).expect("camera");
        for kind in [IntegratorKind::Exact, IntegratorKind::Bunyk] {
            let mut s = settings(camera, 28, "f", tf_steps(), kind);
            s.unit_distance = Some(0.5);
            let name = format!("ortho inside at {pos:?}, {kind:?}");
            worst = worst.max(check(&scene, &s, &name, &mut failures).max);
        }
    }
    eprintln!("orthographic camera inside the mesh: max error {worst:.3e}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The same mesh with every other cell's orientation reversed (two vertices swapped) renders the same.
#[test]
fn cell_orientation_does_not_matter() {
    let mesh = meshes::notched_box();
    let tets: Vec<[u32; 4]> =
        mesh.tets().iter().enumerate().map(|(c, t)| if c % 2 == 0 { [t[1], t[0], t[2], t[3]] } else { *t }).collect();
    let mut flipped = Mesh::new(mesh.points().to_vec(), tets).expect("mesh");
    for f in mesh.fields() {
        flipped.add_field(f.clone()).expect("field");
    }
    let (a, b) = (Scene::new(mesh).expect("scene"), Scene::new(flipped).expect("scene"));
    let mut failures = Vec::new();
    for (v, &(az, el, roll)) in VIEWS.iter().enumerate() {
        for orthographic in [true, false] {
            let orbit = Orbit {
                azimuth_deg: az,
                elevation_deg: el,
                roll_deg: roll,
                zoom: 1.2,
                orthographic,
                view_angle_deg: 30.0,
            };
            let camera = Camera::orbit(&a.mesh.bounds(), &orbit).expect("camera");
            let mut s = settings(camera, 28, "f", tf_spread(), IntegratorKind::Exact);
            s.unit_distance = Some(0.5);
            let label = format!("flipped cells, view {v}, ortho={orthographic}");
            check(&b, &s, &label, &mut failures);
            let (ia, ib) = (a.render(&s, Default::default()).unwrap(), b.render(&s, Default::default()).unwrap());
            if ia.image != ib.image {
                failures.push(format!("{label}: the image changes with cell orientation"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
