//! Meshes whose connected pieces overlap in space (overset zones, overlapping blocks): the engine merges
//! each ray's segments by depth and superposes the media where cells of two pieces share a stretch
//! (`integrate::superpose`). Checked against the reference renderer, which finds the connected pieces
//! itself and applies the same rule by adaptive quadrature; and pieces that only share a bounding box
//! composite exactly as the seed paper's path-after-path walk does.

mod reference;

use reference::meshes::{grid_points, with_fields};
use reference::transfers::{tf_spread, tf_steps};
use reference::{compare, engine_light, Reference, V3};
use tetray::camera::{Camera, Orbit, Projection};
use tetray::frame::ImageSize;
use tetray::integrate::surfaces::{ClipPlane, Isosurface, Lighting, Normals};
use tetray::integrate::IntegratorKind;
use tetray::render::RenderOptions;
use tetray::structured::structured_tets;
use tetray::transfer::TransferFunction;
use tetray::{Mesh, RenderSettings, Scene};

/// Per pixel and channel, engine (f32) against reference (f64), as in `reference_compare.rs`.
const TOLERANCE: f64 = 1e-5;

/// Joins structured boxes `(dims, origin, spacing, jitter, rotation about z in degrees, keep)` into one
/// mesh of separate connected pieces.
#[allow(clippy::type_complexity)]
fn pieces(parts: Vec<([usize; 3], V3, V3, f64, f64, Box<dyn FnMut(usize, usize, usize) -> bool>)>) -> Mesh {
    let (mut points, mut tets) = (Vec::new(), Vec::new());
    for (dims, origin, spacing, jitter, degrees, keep) in parts {
        let base = points.len() as u32;
        let (s, c) = degrees.to_radians().sin_cos();
        points.extend(grid_points(dims, origin, spacing, jitter).into_iter().map(|p| {
            let (x, y) = (p[0] - origin[0], p[1] - origin[1]);
            [origin[0] + c * x - s * y, origin[1] + s * x + c * y, p[2]]
        }));
        tets.extend(structured_tets(dims, keep).into_iter().map(|t| t.map(|v| v + base)));
    }
    with_fields(points, tets)
}

/// Two boxes that interpenetrate, the second turned by 20 degrees so that no faces are parallel.
fn interpenetrating() -> Mesh {
    pieces(vec![
        ([5, 5, 4], [0.0, 0.0, 0.0], [0.25, 0.225, 0.2], 0.1, 0.0, Box::new(|_, _, _| true)),
        ([4, 4, 4], [0.45, 0.2, 0.25], [0.22, 0.25, 0.2], 0.08, 20.0, Box::new(|_, _, _| true)),
    ])
}

/// A staircase corner of the unit cube (the hexes with `i + j + k <= 3`) and a small box in the empty
/// opposite corner: their bounding boxes overlap, the pieces do not.
fn corner_and_box() -> Mesh {
    pieces(vec![
        ([5, 5, 5], [0.0, 0.0, 0.0], [0.25, 0.25, 0.25], 0.0, 0.0, Box::new(|i, j, k| i + j + k <= 3)),
        ([3, 3, 3], [0.76, 0.77, 0.78], [0.1, 0.1, 0.1], 0.0, 0.0, Box::new(|_, _, _| true)),
    ])
}

fn settings(camera: Camera, field: &str, transfer: TransferFunction, kind: IntegratorKind) -> RenderSettings {
    let mut s = RenderSettings::new(camera, ImageSize { width: 30, height: 30 });
    s.field = Some(field.to_string());
    s.transfer = transfer;
    s.unit_distance = Some(0.6);
    s.options = RenderOptions { integrator: kind, early_termination: None, ..RenderOptions::default() };
    s
}

fn orbit(scene: &Scene, azimuth_deg: f64, elevation_deg: f64, orthographic: bool) -> Camera {
    let o = Orbit { azimuth_deg, elevation_deg, roll_deg: 0.0, zoom: 1.2, orthographic, view_angle_deg: 30.0 };
    Camera::orbit(&scene.mesh.bounds(), &o).expect("camera")
}

/// The engine against the reference: returns the largest difference, and how far the seed paper's
/// compositing (each path in entry order, `engine_light`) is from the reference, for the same settings.
fn check(scene: &Scene, s: &RenderSettings, label: &str, failures: &mut Vec<String>) -> (f64, f64) {
    let rendered = scene.render(s, Default::default()).expect("render");
    assert!(rendered.stats.rays.active_pixels > 0, "{label}: the view misses the mesh");
    if rendered.stats.rays.failed_rays != 0 {
        failures.push(format!("{label}: {} failed rays", rendered.stats.rays.failed_rays));
    }
    if let Some(why) = reference::differs_from_one_ray(scene, s, &rendered) {
        failures.push(format!("{label}: {why}"));
    }
    let expected = Reference::new(&scene.mesh, s).render(&s.camera, s.size.width, s.size.height);
    let d = compare(&rendered.image, &expected);
    if d.max > TOLERANCE {
        failures.push(format!(
            "{label}: max error {:.3e} at pixel {:?} channel {} (engine {}, reference {})",
            d.max, d.pixel, d.channel, d.engine, d.reference
        ));
    }
    let sequential = engine_light(scene, s)
        .iter()
        .zip(&expected)
        .flat_map(|(l, r)| {
            let got = [l.color[0], l.color[1], l.color[2], l.opacity];
            (0..4).map(move |k| (got[k] - r[k]).abs())
        })
        .fold(0.0, f64::max);
    (d.max, sequential)
}

#[test]
fn overlapping_pieces_match_the_superposition_reference() {
    let scene = Scene::new(interpenetrating()).expect("scene");
    assert!(scene.topology.pieces_may_overlap() && scene.topology.connected_pieces() == 2);
    let mut failures = Vec::new();
    let (mut worst, mut sequential_worst) = (0.0f64, 0.0f64);
    let mut n = 0;
    for (v, &(az, el)) in [(30.0, 20.0), (0.0, 0.0), (-50.0, 65.0), (160.0, -30.0)].iter().enumerate() {
        for orthographic in [false, true] {
            let camera = orbit(&scene, az, el, orthographic);
            for (k, kind) in [IntegratorKind::Exact, IntegratorKind::Bunyk, IntegratorKind::Mip].into_iter().enumerate()
            {
                for field in ["f", "c"] {
                    let transfer = if (v + k) % 2 == 0 { tf_spread() } else { tf_steps() };
                    let s = settings(camera, field, transfer, kind);
                    let label = format!("view ({az},{el}) ortho={orthographic} {kind:?} field {field}");
                    let (d, sequential) = check(&scene, &s, &label, &mut failures);
                    worst = worst.max(d);
                    if kind == IntegratorKind::Exact {
                        sequential_worst = sequential_worst.max(sequential);
                    }
                    n += 1;
                }
            }
        }
    }
    eprintln!("{n} renders: max error {worst:.3e}; compositing path after path is off by {sequential_worst:.3e}");
    assert!(failures.is_empty(), "{} of {n} renders failed:\n{}", failures.len(), failures.join("\n"));
    // The rule matters here: the seed paper's order would be visibly wrong.
    assert!(sequential_worst > 1e-2, "the pieces hardly overlap: {sequential_worst:.3e}");
}

#[test]
fn overlapping_pieces_with_lighting_isosurfaces_and_clipping() {
    let scene = Scene::new(interpenetrating()).expect("scene");
    let (lo, hi) = scene.mesh.field("f").expect("f").finite_range().expect("range");
    let mut failures = Vec::new();
    let mut n = 0;
    for (az, el) in [(30.0, 20.0), (-70.0, 40.0)] {
        for orthographic in [false, true] {
            let camera = orbit(&scene, az, el, orthographic);
            for normals in [Normals::Smooth, Normals::Flat] {
                for case in 0..3 {
                    let mut s = settings(camera, "f", tf_spread(), IntegratorKind::Exact);
                    s.options.normals = normals;
                    s.options.lighting = Some(Lighting::default());
                    if case >= 1 {
                        s.options.isosurfaces = vec![
                            Isosurface { value: lo + 0.35 * (hi - lo), rgb: [0.2, 0.9, 0.3], opacity: 0.4 },
                            Isosurface { value: lo + 0.7 * (hi - lo), rgb: [0.9, 0.9, 0.9], opacity: 0.7 },
                        ];
                    }
                    if case == 2 {
                        s.options.lighting = None;
                        s.options.clip_planes = vec![ClipPlane { point: [0.55, 0.4, 0.3], normal: [0.3, -1.0, 0.4] }];
                    }
                    let label = format!("view ({az},{el}) ortho={orthographic} {normals:?} case {case}");
                    check(&scene, &s, &label, &mut failures);
                    n += 1;
                }
            }
        }
    }
    assert!(failures.is_empty(), "{} of {n} renders failed:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn a_camera_inside_both_pieces_sees_both() {
    let scene = Scene::new(interpenetrating()).expect("scene");
    let mut failures = Vec::new();
    // (0.62, 0.45, 0.42) is inside both boxes; look across the overlap in several directions.
    let eye = [0.62, 0.45, 0.42];
    for (k, target) in [[2.0, 0.5, 0.3], [-1.0, 0.3, 0.5], [0.6, 2.0, 0.9], [0.3, -0.5, -1.0]].into_iter().enumerate() {
        let camera = Camera {
            position: eye,
            focal_point: target,
            view_up: [0.0, 0.0, 1.0],
            projection: Projection::Perspective { view_angle_deg: 70.0 },
        };
        let kind = if k % 2 == 0 { IntegratorKind::Exact } else { IntegratorKind::Bunyk };
        let s = settings(camera, if k < 2 { "f" } else { "c" }, tf_spread(), kind);
        check(&scene, &s, &format!("inside, towards {target:?}"), &mut failures);
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn pieces_apart_in_depth_composite_as_one_path_after_another() {
    let scene = Scene::new(corner_and_box()).expect("scene");
    // Their boxes overlap, so every ray is merged by depth; but no two cells share a stretch of any ray.
    assert!(scene.topology.pieces_may_overlap());
    let mut failures = Vec::new();
    let mut both = 0;
    for (az, el) in [(45.0, 35.0), (135.0, 35.0), (225.0, 35.0), (315.0, 35.0), (45.0, -35.0), (225.0, -35.0)] {
        for orthographic in [false, true] {
            let camera = orbit(&scene, az, el, orthographic);
            for field in ["f", "c"] {
                let s = settings(camera, field, tf_steps(), IntegratorKind::Exact);
                let label = format!("view ({az},{el}) ortho={orthographic} field {field}");
                check(&scene, &s, &label, &mut failures);
                // Bit for bit the seed paper's compositing, path after path in entry order.
                let rendered = scene.render(&s, Default::default()).expect("render");
                for (p, (got, l)) in rendered.image.pixels.iter().zip(engine_light(&scene, &s)).enumerate() {
                    let want = [l.color[0], l.color[1], l.color[2], l.opacity].map(|c| c as f32);
                    if got.map(f32::to_bits) != want.map(f32::to_bits) {
                        failures.push(format!("{label}: pixel {p} is {got:?}, path after path {want:?}"));
                        break;
                    }
                }
                // Rays through both pieces exist in the diagonal views (entries in two pieces).
                let frame = tetray::frame::Frame::new(&scene.mesh, &scene.topology, &s.camera, s.size);
                both += (0..(s.size.width * s.size.height) as usize)
                    .filter(|&p| {
                        let cells: Vec<u32> = frame
                            .entries(p)
                            .iter()
                            .map(|e| scene.topology.boundary_faces()[e.boundary_face as usize].cell)
                            .collect();
                        let pieces: std::collections::HashSet<_> =
                            cells.iter().map(|&c| scene.topology.piece_of(c)).collect();
                        pieces.len() > 1
                    })
                    .count();
            }
        }
    }
    assert!(both > 0, "no ray passes through both pieces");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn meshes_in_one_piece_or_apart_are_not_merged() {
    // The flag that turns merging on: not for one piece, nor for pieces whose boxes are apart.
    let one =
        Scene::new(pieces(vec![([4, 4, 3], [0.0; 3], [0.3; 3], 0.1, 0.0, Box::new(|_, _, _| true))])).expect("scene");
    assert!(!one.topology.pieces_may_overlap() && one.topology.piece_of(0).is_none());
    let apart = Scene::new(pieces(vec![
        ([3, 3, 3], [0.0; 3], [0.3; 3], 0.0, 0.0, Box::new(|_, _, _| true)),
        ([3, 3, 3], [0.0, 0.0, 0.6], [0.3; 3], 0.0, 0.0, Box::new(|_, _, _| true)),
    ]))
    .expect("scene");
    assert!(!apart.topology.pieces_may_overlap());
    assert_eq!(apart.topology.connected_pieces(), 2);
}
