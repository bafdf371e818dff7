//! The adversarial suite of the robustness issue: views and meshes built to hit every degenerate case
//! of the walk, checked optically.
//!
//! The optical check throughout: a constant field, a transfer function with one colour node (rgb 0) and
//! one opacity node, so that each pixel's opacity is `1 - exp(-tau L)` where `L` is the length of the
//! ray inside the mesh. `L` is computed here by brute force, independently of the walk: the ray is
//! clipped against every tetrahedron and the lengths are summed (for a mesh of non-overlapping cells,
//! the chord through their union). The engine's opacity is read in f64 (`walk_pixel` and the `Exact`
//! integrator, as `render::shade_pixel` drives them) and must match within [`ALPHA_TOLERANCE`]; a pixel
//! that is too dark lost a cell, one that is too bright counted one twice.
//!
//! Degenerate rays (through vertices, along edges, in face planes) are what the suite is about, so the
//! brute force has to know what the engine promises for them: the ray is moved symbolically by
//! `(eps, eps^2)` along view x and y (for perspective rays, their direction). In the limit, the moved
//! ray's length inside a cell is the unmoved ray's clipped length when the moved ray passes through the
//! cell's interior, else 0; and it passes through the interior exactly when, for every face plane that
//! contains the unmoved ray, the move goes to the cell's side of that plane (the sign of the plane
//! normal's view x component, or if that is 0 its y component). Both the containment and those signs
//! are decided with exact predicates (`robust`) on the engine's own view-space points
//! (`Frame::view_points`), so the brute force and the engine see the same geometry; the lengths are
//! plain f64 clipping. Flat cells have no interior and contribute nothing.
//!
//! Every view also checks that no ray failed, nothing is NaN, no cell is walked twice, flat cells get
//! zero-length segments, the f32 image holds the f64 opacity, and (for views whose pixel centres lie
//! exactly on vertices) that the tie rule was exercised (`tie_rays > 0`).
//!
//! The cases: (1) structured grids seen along the axes, face and body diagonals with pixel centres on
//! vertices and edges, orthographic and perspective; (2) the same scaled by 2^-20, 2^20, 1e-6, 1e6 and
//! moved by 1e6 and 1e9; (3) inverted cells (bit-identical images) and zero-volume cells inside the mesh
//! and on its boundary; (4) a constant cube against the analytic chord; (5) tunnels, cavities,
//! disconnected and touching boxes; (6) the eye inside a cell, on faces, edges and vertices, in a
//! cavity, between pieces, a rounding error from a boundary face, and 1e4 to 1e7 away; (7) a property
//! test over random jittered, scrambled grids and random views. `ADVERSARIAL_DUMP=dir` writes every
//! failure of a test to `dir/<test>.txt` (the panic message shows a summary and the first few).

mod reference;

use proptest::prelude::*;
use reference::{meshes, pixel_ray, Ray, V3};
use robust::{Coord, Coord3D};
use tetray::camera::{Camera, Orbit, Projection};
use tetray::frame::{AnyRay, Frame, ImageSize};
use tetray::integrate::{Exact, Integrator, PixelLight, Shading};
use tetray::render::RayStats;
use tetray::transfer::{ColorNode, OpacityNode, TransferFunction};
use tetray::walk::{walk_pixel, Flow, RayReport, Segment};
use tetray::{Field, Mesh, RenderSettings, Scene};

/// Per pixel, engine opacity (f64) against `1 - exp(-tau L)`.
const ALPHA_TOLERANCE: f64 = 1e-6;

// ---------------------------------------------------------------------------------------------------
// Meshes

type Part = (Vec<V3>, Vec<[u32; 4]>);

/// An unjittered structured box of `cells` hexes (5 tets each) from `origin` with spacing `h`, keeping
/// the hexes `keep` accepts.
fn grid_part(cells: [usize; 3], origin: V3, h: V3, keep: impl FnMut(usize, usize, usize) -> bool) -> Part {
    let dims = cells.map(|c| c + 1);
    (meshes::grid_points(dims, origin, h, 0.0), tetray::structured::structured_tets(dims, keep))
}

/// Several parts as one mesh, each with its own points (parts never share a vertex id).
fn join(parts: Vec<Part>) -> Part {
    let (mut points, mut tets) = (Vec::new(), Vec::new());
    for (p, t) in parts {
        let base = points.len() as u32;
        points.extend(p);
        tets.extend(t.into_iter().map(|tet| tet.map(|v| v + base)));
    }
    (points, tets)
}

/// The mesh with the constant point field `one` (the rendered one) and a cell field.
fn constant_mesh((points, tets): Part) -> Mesh {
    let (np, nc) = (points.len(), tets.len());
    Mesh::new(points, tets)
        .expect("valid mesh")
        .with_field(Field::point("one", vec![0.5; np]))
        .and_then(|m| m.with_field(Field::cell("cell", vec![0.5; nc])))
        .expect("fields")
}

fn cube_part(n: usize, h: f64) -> Part {
    grid_part([n; 3], [0.0; 3], [h; 3], |_, _, _| true)
}

/// SplitMix64: a small deterministic generator for the random meshes.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Reorders the vertices of about `fraction` of the cells: odd permutations (one swap, inverting the
/// cell) and, for the rest of the chosen cells, even ones (a 3-cycle, same orientation, other faces
/// order). Returns how many were inverted.
fn scramble(tets: &mut [[u32; 4]], rng: &mut Rng, fraction: f64) -> usize {
    let mut inverted = 0;
    for t in tets.iter_mut() {
        if rng.unit() >= fraction {
            continue;
        }
        let (a, b) = match rng.below(6) {
            0 => (0, 1),
            1 => (0, 2),
            2 => (0, 3),
            3 => (1, 2),
            4 => (1, 3),
            _ => (2, 3),
        };
        if rng.below(3) == 0 {
            // Even: rotate three of the four.
            let c = (0..4).find(|&k| k != a && k != b).unwrap();
            let v = t[a];
            t[a] = t[b];
            t[b] = t[c];
            t[c] = v;
        } else {
            t.swap(a, b);
            inverted += 1;
        }
    }
    inverted
}

// ---------------------------------------------------------------------------------------------------
// Views

#[derive(Clone, Debug)]
struct View {
    label: String,
    camera: Camera,
    size: ImageSize,
    /// Pixel centres sit exactly on mesh vertices: the tie rule must be exercised.
    expect_ties: bool,
}

/// An orthographic view looking along `dir` at `focal` with pixels `pixel` wide: with odd sizes the
/// centre pixel's ray passes through `focal`.
#[allow(clippy::too_many_arguments)]
fn ortho(label: &str, focal: V3, dir: V3, up: V3, pixel: f64, w: u32, h: u32, expect_ties: bool) -> View {
    let position = [0, 1, 2].map(|k| focal[k] - 8.0 * dir[k]);
    let projection = Projection::Orthographic { parallel_scale: pixel * h as f64 / 2.0 };
    View {
        label: label.to_string(),
        camera: Camera::look_at(position, focal, up, projection).expect("camera"),
        size: ImageSize { width: w, height: h },
        expect_ties,
    }
}

#[allow(clippy::too_many_arguments)]
fn perspective(label: &str, eye: V3, focal: V3, up: V3, angle_deg: f64, w: u32, h: u32, expect_ties: bool) -> View {
    View {
        label: label.to_string(),
        camera: Camera::look_at(eye, focal, up, Projection::Perspective { view_angle_deg: angle_deg }).expect("camera"),
        size: ImageSize { width: w, height: h },
        expect_ties,
    }
}

/// A view angle (degrees) for which the engine's pixel size at unit depth, `2 tan(angle / 2) / height`,
/// comes out as exactly `pixel` (a dyadic number), so that perspective rays through pixel centres have
/// exactly representable directions `(k pixel, j pixel, 1)`.
fn exact_view_angle(pixel: f64, height: u32) -> f64 {
    let target = pixel * height as f64 / 2.0;
    let start = 2.0 * target.atan().to_degrees();
    for step in 0..20000u64 {
        for candidate in [f64::from_bits(start.to_bits() + step), f64::from_bits(start.to_bits() - step)] {
            if 2.0 * (0.5 * candidate).to_radians().tan() / height as f64 == pixel {
                return candidate;
            }
        }
    }
    // This platform's tan never lands on it: the rays are then only near the vertices off the centre row
    // and column (which still lie exactly in grid planes).
    start
}

/// Views of a grid of spacing `h` whose pixel centres fall on grid vertices and edges: `focal` is a grid
/// vertex, orthographic pixels are `h / 2` (every second pixel centre on a vertex), along the axes, face
/// and body diagonals; perspective eyes on lattice points `persp_dist` from `focal`, with a pixel size
/// making the rays hit grid vertices at depth `persp_dist - 2 h` (the near face of a box reaching `2 h`
/// from `focal`), and the centre row and column of rays in grid planes.
fn lattice_views(focal: V3, h: f64, size: u32, persp_dist: f64) -> Vec<View> {
    let p = h / 2.0;
    let add = |a: V3, b: V3| [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
    let (x, y, z) = ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]);
    let neg = |a: V3| a.map(|c| -c);
    let mut v = vec![
        ortho("ortho +z up y", focal, z, y, p, size, size, true),
        ortho("ortho -z up x", focal, neg(z), x, p, size, size, true),
        ortho("ortho +x up z", focal, x, z, p, size, size, true),
        ortho("ortho -x up -y", focal, neg(x), neg(y), p, size, size, true),
        ortho("ortho +y up z", focal, y, z, p, size, size, true),
        ortho("ortho -y up x", focal, neg(y), x, p, size, size, true),
        ortho("ortho +z, pixel = spacing", focal, z, y, h, size / 2 + 1, size / 2 + 1, true),
        ortho("ortho +z, off-centre vertex", add(focal, [h, -h, 0.0]), z, y, p, size, size, true),
        ortho("ortho +y, non-square", focal, y, x, p, size, (size * 2 / 3) | 1, true),
        // Even sizes: pixel centres at half pixels, so the focal point moves by half a pixel.
        ortho("ortho -z, even size", add(focal, [0.5 * p, 0.5 * p, 0.0]), neg(z), y, p, size - 1, size - 1, true),
        // Rays along +z, but the image turned by 45 degrees: near ties only.
        ortho("ortho +z rolled 45", focal, z, [1.0, 1.0, 0.0], p, size, size, false),
        // Face diagonals: the centre column (and row) of rays still passes exactly through vertices.
        ortho("ortho face diagonal (1,1,0)", focal, [1.0, 1.0, 0.0], z, p, size, size, true),
        ortho("ortho face diagonal (1,-1,0)", focal, [1.0, -1.0, 0.0], z, p, size, size, true),
        ortho("ortho face diagonal (0,1,1)", focal, [0.0, 1.0, 1.0], x, p, size, size, true),
        ortho("ortho face diagonal (-1,0,1)", focal, [-1.0, 0.0, 1.0], y, p, size, size, true),
        // Body diagonals: the centre ray passes through the vertices on the diagonal.
        ortho("ortho body diagonal (1,1,1)", focal, [1.0, 1.0, 1.0], z, p, size, size, true),
        ortho("ortho body diagonal (-1,1,-1)", focal, [-1.0, 1.0, -1.0], y, p, size, size, true),
        ortho("ortho body diagonal (1,-1,1)", focal, [1.0, -1.0, 1.0], x, p, size, size, true),
    ];
    // Perspective from lattice eyes, with a unit-depth pixel size of p / (persp_dist - 2 h): a dyadic
    // number when persp_dist - 2 h is a power of two, so that rays through pixel centres have exactly
    // representable directions and meet grid vertices (every second pixel) at that depth.
    let near = persp_dist - 2.0 * h;
    let unit_pixel = p / near;
    let angle = exact_view_angle(unit_pixel, size);
    for (label, axis, up) in [
        ("perspective from +z", z, y),
        ("perspective from -z", neg(z), x),
        ("perspective from +x", x, z),
        ("perspective from -y", neg(y), z),
    ] {
        let eye = add(focal, axis.map(|c| c * persp_dist));
        v.push(perspective(label, eye, focal, up, angle, size, size, true));
        // Off the centre line by one grid step: the centre column of rays lies in a grid plane still.
        let side = if axis[0] == 0.0 { x } else { y };
        let eye2 = add(eye, side.map(|c| c * h));
        let focal2 = add(focal, side.map(|c| c * h));
        v.push(perspective(&format!("{label}, eye off-centre"), eye2, focal2, up, angle, size, size, true));
    }
    // Perspective along a body diagonal from a lattice eye: the centre ray runs through the diagonal's
    // vertices.
    let k = (0.75 * persp_dist / h).round() * h;
    let eye = add(focal, [k; 3]);
    v.push(perspective("perspective along (-1,-1,-1)", eye, focal, z, 45.0, size, size, true));
    v
}

/// Orbit views at generic angles (no exact ties expected).
fn orbit_views(mesh: &Mesh, size: u32) -> Vec<View> {
    let mut v = Vec::new();
    for (az, el, roll, orthographic, zoom) in [
        (30.0, 20.0, 0.0, true, 1.2),
        (-63.0, 47.0, 11.0, true, 1.5),
        (30.0, 20.0, 0.0, false, 1.2),
        (137.0, -41.0, 0.0, false, 1.4),
        (201.0, 71.0, -23.0, false, 0.9),
    ] {
        let orbit =
            Orbit { azimuth_deg: az, elevation_deg: el, roll_deg: roll, zoom, orthographic, view_angle_deg: 30.0 };
        v.push(View {
            label: format!("orbit az {az} el {el} roll {roll} ortho {orthographic}"),
            camera: Camera::orbit(&mesh.bounds(), &orbit).expect("camera"),
            size: ImageSize { width: size, height: size },
            expect_ties: false,
        });
    }
    v
}

// ---------------------------------------------------------------------------------------------------
// The brute force

fn c3(p: V3) -> Coord3D<f64> {
    Coord3D { x: p[0], y: p[1], z: p[2] }
}
fn c2(x: f64, y: f64) -> Coord<f64> {
    Coord { x, y }
}
fn orient3d(a: V3, b: V3, c: V3, d: V3) -> f64 {
    robust::orient3d(c3(a), c3(b), c3(c), c3(d))
}
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The length inside each cell of the symbolically moved `ray` (see the module comment), in view space:
/// `(cell, length)` for every cell with a positive length.
fn brute_force(points: &[V3], tets: &[[u32; 4]], ray: AnyRay) -> Vec<(u32, f64)> {
    // The line o + s d, s > s_min; `far` is a second point on it; lengths are s-intervals times |d|.
    let (o, d, s_min, d_len) = match ray {
        AnyRay::Ortho(r) => ([r.x, r.y, 0.0], [0.0, 0.0, 1.0], f64::NEG_INFINITY, 1.0),
        AnyRay::Perspective(r) => ([0.0; 3], [r.x, r.y, 1.0], 0.0, (r.x * r.x + r.y * r.y + 1.0).sqrt()),
    };
    let far = [o[0] + d[0], o[1] + d[1], o[2] + d[2]];
    let mut out = Vec::new();
    'cells: for (c, tet) in tets.iter().enumerate() {
        let p = tet.map(|v| points[v as usize]);
        // Quick rejections, strictly outside only.
        match ray {
            AnyRay::Ortho(r) => {
                if p.iter().all(|q| q[0] < r.x)
                    || p.iter().all(|q| q[0] > r.x)
                    || p.iter().all(|q| q[1] < r.y)
                    || p.iter().all(|q| q[1] > r.y)
                {
                    continue;
                }
            }
            AnyRay::Perspective(r) => {
                let margin = |q: &V3| 1e-9 * (q[0].abs() + q[1].abs() + q[2].abs());
                let ux = |q: &V3| q[0] - r.x * q[2];
                let uy = |q: &V3| q[1] - r.y * q[2];
                if p.iter().all(|q| ux(q) > margin(q))
                    || p.iter().all(|q| ux(q) < -margin(q))
                    || p.iter().all(|q| uy(q) > margin(q))
                    || p.iter().all(|q| uy(q) < -margin(q))
                    || p.iter().all(|q| q[2] < -margin(q))
                {
                    continue;
                }
            }
        }
        if orient3d(p[0], p[1], p[2], p[3]) == 0.0 {
            continue; // flat: no interior
        }
        let (mut lo, mut hi) = (s_min, f64::INFINITY);
        for l in 0..4 {
            let f: Vec<V3> = (0..4).filter(|&k| k != l).map(|k| p[k]).collect();
            let (a, b, cc) = (f[0], f[1], f[2]);
            // n = (b - a) x (cc - a); n . (p_l - a) = -orient3d(a, b, cc, p_l): the cell's side.
            let inward = -sign(orient3d(a, b, cc, p[l]));
            if orient3d(a, b, cc, o) == 0.0 && orient3d(a, b, cc, far) == 0.0 {
                // The ray lies in this face's plane: the symbolic move decides, exactly.
                let nx = robust::orient2d(c2(a[1], a[2]), c2(b[1], b[2]), c2(cc[1], cc[2]));
                let ny = robust::orient2d(c2(a[2], a[0]), c2(b[2], b[0]), c2(cc[2], cc[0]));
                let lex = if nx != 0.0 { sign(nx) } else { sign(ny) };
                assert!(lex != 0.0, "a plane containing the ray has a normal along the ray");
                if lex * inward < 0.0 {
                    continue 'cells;
                }
                continue;
            }
            let (e1, e2) = (reference::sub(b, a), reference::sub(cc, a));
            let n = reference::scale(reference::cross(e1, e2), inward);
            let alpha = reference::dot(n, reference::sub(o, a));
            let beta = reference::dot(n, d);
            if beta == 0.0 {
                if alpha < 0.0 {
                    continue 'cells;
                }
            } else if beta > 0.0 {
                lo = lo.max(-alpha / beta);
            } else {
                hi = hi.min(-alpha / beta);
            }
        }
        if hi > lo {
            out.push((c as u32, (hi - lo) * d_len));
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------------
// The check

fn constant_tf(opacity: f64) -> TransferFunction {
    TransferFunction::new(vec![ColorNode { u: 0.0, rgb: [0.0; 3] }], vec![OpacityNode { u: 0.0, opacity }])
        .expect("transfer function")
}

fn settings_for(view: &View, unit: f64, field: &str) -> RenderSettings {
    let mut s = RenderSettings::new(view.camera, view.size);
    s.field = Some(field.to_string());
    s.transfer = constant_tf(1.0);
    s.range = Some((0.0, 1.0));
    s.unit_distance = Some(unit);
    s.options.early_termination = None;
    s
}

/// What one view gave.
struct Outcome {
    /// Engine opacity per pixel (f64).
    alpha: Vec<f64>,
    /// Brute-force length per pixel.
    length: Vec<f64>,
    image_bits: Vec<[u32; 4]>,
    stats: RayStats,
    /// Largest |alpha - (1 - exp(-tau L))|.
    worst: f64,
    /// Longest segment the walk emitted in a flat cell.
    flat_segment: f64,
    failures: Vec<String>,
}

/// Renders `view` (f32 image and statistics) and walks every pixel in f64, comparing with the brute
/// force. `unit` is the opacity unit distance; the transfer function's opacity is 1, so tau = 1 / unit.
fn run_view(scene: &Scene, view: &View, unit: f64, field: &str) -> Outcome {
    run_view_against(scene, view, unit, field, None)
}

/// [`run_view`], with the expected length taken from the analytic chord through the box `[lo, hi]` (in
/// world space, from the camera's fields) instead of the brute force, when `chord_box` is given: for
/// meshes that fill a box exactly but whose view-space points, rounded by the rotation, overlap by a
/// rounding error (exactly flat cells that are no longer flat after it), where a sum over cells would
/// count the overlap.
fn run_view_against(scene: &Scene, view: &View, unit: f64, field: &str, chord_box: Option<(V3, V3)>) -> Outcome {
    let label = &view.label;
    let s = settings_for(view, unit, field);
    let tau = 1.0 / unit;
    let mut failures = Vec::new();
    let rendered = scene.render(&s, Default::default()).expect("render");
    if let Some(why) = reference::differs_from_one_ray(scene, &s, &rendered) {
        failures.push(format!("{label}: {why}"));
    }
    let stats = rendered.stats.rays;
    if stats.failed_rays != 0 {
        failures.push(format!("{label}: {} failed rays", stats.failed_rays));
    }
    if stats.nan_segments != 0 {
        failures.push(format!("{label}: {} NaN segments", stats.nan_segments));
    }
    if view.expect_ties && stats.tie_rays == 0 {
        failures.push(format!("{label}: a vertex-exact view had no tie ray (the tie rule was not exercised)"));
    }
    let (scalars, mapping) = scene.mapping(&s).expect("mapping");
    let frame = Frame::new(&scene.mesh, &scene.topology, &s.camera, s.size);
    let exact = Exact::new(Shading { transfer: &s.transfer, mapping });
    let flat: Vec<bool> = (0..scene.mesh.tets().len()).map(|c| scene.mesh.signed_volume6(c) == 0.0).collect();
    let scale = scene.mesh.bounds().diagonal();
    let (w, h) = (view.size.width, view.size.height);
    let (mut alphas, mut lengths) = (Vec::new(), Vec::new());
    let (mut worst, mut flat_segment) = (0.0f64, 0.0f64);
    for py in 0..h {
        for px in 0..w {
            let pixel = (py * w + px) as usize;
            let mut light = PixelLight::default();
            let mut segments: Vec<Segment> = Vec::new();
            let report = walk_pixel(&frame, scalars, pixel, |seg| {
                exact.add_segment(&mut light, seg);
                segments.push(*seg);
                Flow::Continue
            });
            let cells = brute_force(&frame.view_points, scene.mesh.tets(), frame.ray(px, py));
            let length: f64 = match chord_box {
                Some((lo, hi)) => box_chord(&pixel_ray(&view.camera, w, h, px, py), lo, hi),
                None => cells.iter().map(|c| c.1).sum(),
            };
            let expected = -(-tau * length).exp_m1();
            let alpha = light.opacity;
            let error = (alpha - expected).abs();
            worst = worst.max(if error.is_nan() { f64::INFINITY } else { error });
            let at = format!("{label}: pixel ({px}, {py})");
            if report.failed {
                failures.push(format!("{at}: the walk failed ({})", describe(&report, &segments, &cells, scale)));
            }
            if !alpha.is_finite() || light.color.iter().any(|c| !c.is_finite()) {
                failures.push(format!("{at}: non-finite light {light:?}"));
            } else if error > ALPHA_TOLERANCE {
                let verdict =
                    if alpha < expected { "too dark (a cell was missed)" } else { "too bright (counted twice)" };
                failures.push(format!(
                    "{at}: {verdict}: alpha {alpha:.9} but 1 - exp(-tau L) = {expected:.9}; optical depth {:.9} vs \
                     tau L = {:.9}; {}",
                    -(-alpha).ln_1p(),
                    tau * length,
                    describe(&report, &segments, &cells, scale)
                ));
            }
            let mut seen: Vec<u32> = segments.iter().map(|s| s.cell).collect();
            seen.sort_unstable();
            if seen.windows(2).any(|p| p[0] == p[1]) {
                failures.push(format!("{at}: a cell was walked twice: {seen:?}"));
            }
            for seg in &segments {
                if flat[seg.cell as usize] {
                    flat_segment = flat_segment.max(seg.t_out - seg.t_in);
                    if seg.t_out - seg.t_in > 1e-12 * scale {
                        failures.push(format!(
                            "{at}: flat cell {} has a segment of length {}",
                            seg.cell,
                            seg.t_out - seg.t_in
                        ));
                    }
                }
                if seg.t_out < seg.t_in || seg.t_out.is_nan() || seg.t_in.is_nan() {
                    failures.push(format!("{at}: segment runs backwards: {seg:?}"));
                }
            }
            let image = rendered.image.pixels[pixel];
            if image[3] != alpha as f32 {
                failures.push(format!("{at}: image alpha {} is not the walk's {alpha} as f32", image[3]));
            }
            alphas.push(alpha);
            lengths.push(length);
        }
    }
    Outcome {
        alpha: alphas,
        length: lengths,
        image_bits: rendered.image.pixels.iter().map(|p| p.map(f32::to_bits)).collect(),
        stats,
        worst,
        flat_segment,
        failures,
    }
}

/// The walk's cells against the brute force's, for failure messages.
fn describe(report: &RayReport, segments: &[Segment], cells: &[(u32, f64)], scale: f64) -> String {
    let walked: f64 = segments.iter().map(|s| s.t_out - s.t_in).sum();
    let brute: f64 = cells.iter().map(|c| c.1).sum();
    let tiny = 1e-12 * scale;
    let engine: Vec<u32> = segments.iter().filter(|s| s.t_out - s.t_in > tiny).map(|s| s.cell).collect();
    let brute_cells: Vec<u32> = cells.iter().filter(|c| c.1 > tiny).map(|c| c.0).collect();
    let missed: Vec<(u32, f64)> =
        cells.iter().filter(|c| c.1 > tiny && !engine.contains(&c.0)).map(|c| (c.0, c.1)).collect();
    let extra: Vec<(u32, f64)> = segments
        .iter()
        .filter(|s| s.t_out - s.t_in > tiny && !brute_cells.contains(&s.cell))
        .map(|s| (s.cell, s.t_out - s.t_in))
        .collect();
    format!(
        "walked length {walked:.9} vs brute force {brute:.9}; (cell, length) missed by the walk {missed:?}, walked \
         but not in the brute force {extra:?}; {} segments; exact tests {}, ties {}, planar {}, failed {}",
        segments.len(),
        report.predicates.exact,
        report.predicates.ties,
        report.planar_crossings,
        report.failed
    )
}

/// Totals over the views of one test, and the failures of all of them.
#[derive(Default)]
struct Tally {
    views: usize,
    rays: u64,
    active: u64,
    ties: u64,
    exact: u64,
    planar: u64,
    worst: f64,
    failures: Vec<String>,
}

impl Tally {
    fn add(&mut self, o: &Outcome) {
        self.views += 1;
        self.rays += o.stats.rays;
        self.active += o.stats.active_pixels;
        self.ties += o.stats.tie_rays;
        self.exact += o.stats.exact_rays;
        self.planar += o.stats.planar_rays;
        self.worst = self.worst.max(o.worst);
        self.failures.extend(o.failures.iter().cloned());
    }
    fn run(&mut self, scene: &Scene, view: &View, unit: f64) -> Outcome {
        let o = run_view(scene, view, unit, "one");
        self.add(&o);
        o
    }
    /// [`Tally::run`] against the analytic chord through the unit cube.
    fn run_unit_cube(&mut self, scene: &Scene, view: &View, unit: f64) -> Outcome {
        let o = run_view_against(scene, view, unit, "one", Some(([0.0; 3], [1.0; 3])));
        self.add(&o);
        o
    }
    fn fail(&mut self, message: String) {
        self.failures.push(message);
    }
    fn finish(self, name: &str) {
        eprintln!(
            "{name}: {} views, {} rays ({} active), tie rays {}, exact rays {}, planar rays {}, max alpha error {:.3e}",
            self.views, self.rays, self.active, self.ties, self.exact, self.planar, self.worst
        );
        if let Ok(dir) = std::env::var("ADVERSARIAL_DUMP") {
            let path = std::path::Path::new(&dir).join(format!("{}.txt", name.replace([' ', ','], "_")));
            std::fs::write(path, self.failures.join("\n")).expect("dump");
        }
        if !self.failures.is_empty() {
            // Failures per view (the text before ": pixel"), then the first ones in full.
            let mut per_view: Vec<(String, usize)> = Vec::new();
            for f in &self.failures {
                let view = f.split(": pixel").next().unwrap_or(f).to_string();
                match per_view.iter_mut().find(|(v, _)| *v == view) {
                    Some(e) => e.1 += 1,
                    None => per_view.push((view, 1)),
                }
            }
            let summary: Vec<String> = per_view.iter().map(|(v, n)| format!("  {n:4} x {v}")).collect();
            let shown: Vec<&str> = self.failures.iter().take(12).map(|s| s.as_str()).collect();
            panic!(
                "{name}: {} failures in {} views:\n{}\nfirst {}:\n{}",
                self.failures.len(),
                per_view.len(),
                summary.join("\n"),
                shown.len(),
                shown.join("\n")
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------------
// Sanity of the brute force itself

#[test]
fn brute_force_conventions() {
    // robust's orient3d is positive when d is below the plane of counter-clockwise a, b, c.
    let (a, b, c) = ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
    assert!(orient3d(a, b, c, [0.0, 0.0, -1.0]) > 0.0);
    // A unit cube of 5 tets seen along z: every ray through its interior has length 1, and rays exactly
    // on its faces or edges count as inside when the move (+x first, then +y) goes inside.
    let (points, tets) = cube_part(1, 1.0);
    for (x, y, want) in [
        (0.3, 0.6, 1.0),
        (0.5, 0.5, 1.0), // through the face diagonals' crossing
        (0.0, 0.5, 1.0), // on the face x = 0, moved to +x: inside
        (1.0, 0.5, 0.0), // on the face x = 1, moved to +x: outside
        (0.5, 0.0, 1.0), // on y = 0, moved along +y (second order): inside
        (0.5, 1.0, 0.0),
        (0.0, 0.0, 1.0), // on the edge: inside
        (1.0, 0.0, 0.0),
        (0.0, 1.0, 0.0),
    ] {
        let ray = AnyRay::Ortho(tetray::predicates::OrthoRay { x, y });
        let cells = brute_force(&points, &tets, ray);
        let total: f64 = cells.iter().map(|c| c.1).sum();
        assert!((total - want).abs() < 1e-15, "ray ({x}, {y}): length {total}, want {want}, cells {cells:?}");
    }
}

// ---------------------------------------------------------------------------------------------------
// 1. Structured grids, pixel centres exactly on vertices and edges

#[test]
fn structured_grids_with_pixel_centres_on_vertices_and_edges() {
    let mut tally = Tally::default();
    // A cube of 4^3 hexes, spacing 1/4, looked at through its centre vertex.
    let cube = Scene::new(constant_mesh(cube_part(4, 0.25))).unwrap();
    for view in lattice_views([0.5; 3], 0.25, 17, 2.5) {
        tally.run(&cube, &view, 1.0);
    }
    let pixel = 2.0 * (0.5 * exact_view_angle(1.0 / 16.0, 17)).to_radians().tan() / 17.0;
    eprintln!(
        "perspective pixel size at unit depth {pixel} (exactly 1/16, so exact ray directions: {})",
        pixel == 0.0625
    );
    // A box of 3 x 5 x 2 hexes with three spacings (all multiples of the 1/16 pixel), odd hex counts so
    // that the other split parity meets the centre, looked at through an off-centre vertex.
    let boxed =
        Scene::new(constant_mesh(grid_part([3, 5, 2], [0.0; 3], [0.25, 0.125, 0.1875], |_, _, _| true))).unwrap();
    for view in lattice_views([0.25, 0.25, 0.1875], 0.125, 17, 1.25) {
        tally.run(&boxed, &view, 0.5);
    }
    tally.finish("structured grids, vertex-exact views");
}

// ---------------------------------------------------------------------------------------------------
// 2. Scaled and translated meshes

/// The mesh and camera moved by `x -> s x + t`.
fn transformed(part: &Part, view: &View, s: f64, t: f64) -> (Part, View) {
    let f = |p: V3| p.map(|c| s * c + t);
    let points = part.0.iter().map(|&p| f(p)).collect();
    let mut v = view.clone();
    v.camera.position = f(view.camera.position);
    v.camera.focal_point = f(view.camera.focal_point);
    if let Projection::Orthographic { parallel_scale } = &mut v.camera.projection {
        *parallel_scale *= s;
    }
    ((points, part.1.clone()), v)
}

#[test]
fn scaled_and_translated_grids_give_the_same_image() {
    let base_part = cube_part(4, 0.25);
    let base = Scene::new(constant_mesh(base_part.clone())).unwrap();
    let views: Vec<View> = lattice_views([0.5; 3], 0.25, 17, 2.5)
        .into_iter()
        .filter(|v| {
            ["ortho +z up y", "ortho -x up -y", "ortho face diagonal (1,1,0)", "ortho body diagonal (1,1,1)"]
                .contains(&v.label.as_str())
                || v.label == "perspective from +z"
                || v.label == "perspective from -y, eye off-centre"
        })
        .chain(orbit_views(&base.mesh, 17).into_iter().step_by(2))
        .collect();
    let mut tally = Tally::default();
    let originals: Vec<Outcome> = views.iter().map(|v| tally.run(&base, v, 1.0)).collect();
    // (scale, offset): powers of two and offsets at which the lattice stays exactly representable leave
    // the lattice views' view-space points exactly scaled or unchanged, so their images must not change
    // by a bit; 1e-6 and 1e6 round every coordinate. The orbit cameras are rounded too unless the scale
    // is a power of two and there is no offset.
    for (s, t, exact) in [
        (2f64.powi(-20), 0.0f64, true),
        (2f64.powi(20), 0.0, true),
        (1e-6, 0.0, false),
        (1e6, 0.0, false),
        (1.0, 1e6, true),
        (1.0, 1e9, true),
        (2f64.powi(-20), 1e6, true),
    ] {
        // Rounding moves points and cameras by up to u = ulp(|t| + s) / 2 (relative to the mesh size s);
        // chord ends then move by about 2 u / cos(angle to the face). With tau L about 1, an allowance of
        // 100 u / s on alpha covers faces down to cos = 0.02.
        let u = f64::EPSILON * (t.abs() + s) / s;
        for (view, original) in views.iter().zip(&originals) {
            let (part, mut v) = transformed(&base_part, view, s, t);
            let scene = Scene::new(constant_mesh(part)).unwrap();
            v.label = format!("{} scaled by {s:e}, moved by {t:e}", view.label);
            let identical = exact && (view.expect_ties || (t == 0.0 && s.log2().fract() == 0.0));
            // Rounded coordinates turn exact ties into near ties.
            v.expect_ties = view.expect_ties && identical;
            // tau = 1 / (unit s): the optical depth stays that of the original.
            let o = tally.run(&scene, &v, s);
            if identical && o.image_bits != original.image_bits {
                let differ = o.image_bits.iter().zip(&original.image_bits).filter(|(a, b)| a != b).count();
                tally.fail(format!("{}: {differ} pixels differ from the untransformed image", v.label));
            }
            // Vertex-exact views that got rounded: a pixel centre moved off a boundary plane the ray lay in
            // can gain or lose its whole chord, so only the brute force (in run_view) judges them.
            if !identical && view.expect_ties {
                continue;
            }
            let tolerance = if identical { 0.0 } else { 1e-6 + 100.0 * u };
            for (i, (a, b)) in o.alpha.iter().zip(&original.alpha).enumerate() {
                if (a - b).abs() > tolerance {
                    tally.fail(format!(
                        "{}: pixel {i}: alpha {a} but {b} untransformed (lengths {} and {}, tolerance {tolerance:e})",
                        v.label,
                        o.length[i] / s,
                        original.length[i]
                    ));
                }
            }
        }
    }
    tally.finish("scaled and translated grids");
}

/// A non-dyadic grid (spacing 0.1) 1e9 from the origin: every coordinate is rounded to the f64 grid of
/// spacing 2^-23 (about 1.2e-7) there, and the camera too.
#[test]
fn a_grid_far_from_the_origin_keeps_every_ray() {
    let near_part = grid_part([4, 3, 3], [0.3, -0.2, 0.1], [0.1, 0.13, 0.11], |_, _, _| true);
    let near = Scene::new(constant_mesh(near_part.clone())).unwrap();
    let mut tally = Tally::default();
    for offset in [1e6, 1e9] {
        let far_part = (near_part.0.iter().map(|p| p.map(|c| c + offset)).collect(), near_part.1.clone());
        let far = Scene::new(constant_mesh(far_part)).unwrap();
        for (mut vn, mut vf) in orbit_views(&near.mesh, 17).into_iter().zip(orbit_views(&far.mesh, 17)) {
            vf.label = format!("{} at offset {offset:e}", vf.label);
            vn.label = format!("{} at the origin", vn.label);
            // unit 0.2: the optical depth is about 2 through the box.
            let on = tally.run(&near, &vn, 0.2);
            let of = tally.run(&far, &vf, 0.2);
            // Against the mesh at the origin: points and the camera are each off by up to half a unit in
            // the last place, u = ulp(offset) / 2 (3e-8 at 1e9); a chord's ends move by about 4 u / cos(angle
            // to the face), and the rays at the silhouette can also graze on or off. With tau = 5 per unit,
            // 2e-5 on alpha allows a factor 30 for grazing ends (none at 1e6, where u is 6e-11, whose
            // allowance covers 1e-7 too).
            let tolerance = if offset >= 1e9 { 2e-5 } else { 1e-7 };
            let mut worst = 0.0f64;
            for (i, (a, b)) in of.alpha.iter().zip(&on.alpha).enumerate() {
                let e = (a - b).abs();
                worst = worst.max(e);
                if e > tolerance {
                    tally.fail(format!(
                        "{}: pixel {i}: alpha {a} vs {b} at the origin (brute-force lengths {} and {})",
                        vf.label, of.length[i], on.length[i]
                    ));
                }
            }
            eprintln!("{}: max alpha difference to the mesh at the origin {worst:.3e}", vf.label);
        }
    }
    tally.finish("grid far from the origin");
}

// ---------------------------------------------------------------------------------------------------
// 3. Inverted and flat cells

#[test]
fn inverted_cells_leave_the_image_bit_identical() {
    let mut tally = Tally::default();
    let base_part = cube_part(4, 0.25);
    let base = Scene::new(constant_mesh(base_part.clone())).unwrap();
    let jittered_points = meshes::grid_points([5; 3], [0.0; 3], [0.25; 3], 0.12);
    let jittered = Scene::new(constant_mesh((jittered_points.clone(), base_part.1.clone()))).unwrap();
    let views: Vec<View> = lattice_views([0.5; 3], 0.25, 17, 2.5).into_iter().step_by(2).collect();
    let views_j: Vec<View> = orbit_views(&jittered.mesh, 17);
    for seed in 1..=3u64 {
        let mut rng = Rng(seed);
        let mut tets = base_part.1.clone();
        let inverted = scramble(&mut tets, &mut rng, 0.5);
        assert!(inverted > 10);
        for (scene0, points, views) in [(&base, &base_part.0, &views), (&jittered, &jittered_points, &views_j)] {
            let scene = Scene::new(constant_mesh((points.clone(), tets.clone()))).unwrap();
            for view in views {
                let a = run_view(scene0, view, 1.0, "one");
                let mut v = view.clone();
                v.label = format!("{}, seed {seed}, {inverted} cells inverted", view.label);
                let b = tally.run(&scene, &v, 1.0);
                if a.image_bits != b.image_bits {
                    let differ: Vec<usize> =
                        (0..a.image_bits.len()).filter(|&i| a.image_bits[i] != b.image_bits[i]).collect();
                    let worst = differ.iter().map(|&i| (a.alpha[i] - b.alpha[i]).abs()).fold(0.0, f64::max);
                    tally.fail(format!(
                        "{}: {} pixels differ from the unscrambled mesh (largest alpha difference {worst:.3e}; \
                         first pixels {:?})",
                        v.label,
                        differ.len(),
                        &differ[..differ.len().min(8)]
                    ));
                }
                // The same with the constant cell field.
                let (ca, cb) = (run_view(scene0, view, 1.0, "cell"), run_view(&scene, &v, 1.0, "cell"));
                tally.failures.extend(cb.failures.iter().cloned());
                if ca.image_bits != cb.image_bits {
                    tally.fail(format!("{}, cell field: the image differs from the unscrambled mesh", v.label));
                }
            }
        }
    }
    tally.finish("inverted cells");
}

/// A grid whose point layers at the given z indices repeat the previous layer's z: the hexes between are
/// flat (zero thickness), their 5 tets each of zero volume.
fn grid_with_flat_layers(cells: [usize; 3], h: f64, repeat: &[usize]) -> Part {
    let dims = cells.map(|c| c + 1);
    let mut z = Vec::new();
    let mut level = 0.0;
    for k in 0..dims[2] {
        if k > 0 && !repeat.contains(&k) {
            level += h;
        }
        z.push(level);
    }
    let mut points = Vec::new();
    for &zk in &z {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                points.push([i as f64 * h, j as f64 * h, zk]);
            }
        }
    }
    (points, tetray::structured::structured_tets(dims, |_, _, _| true))
}

/// Caps some faces with flat tets: for a chosen face (a, b, c) of cell (a, b, c, d), a new point m on the
/// face, (a + b + 2c) / 4, and the cell replaced by (m, b, c, d), (a, m, c, d), (a, b, m, d) and the flat
/// (a, b, c, m), which takes over the face. `boundary` chooses boundary faces, else interior ones.
fn cap_faces(part: &Part, rng: &mut Rng, count: usize, boundary: bool) -> Part {
    let (mut points, tets) = part.clone();
    let key = |t: &[u32; 4], l: usize| {
        let mut f: Vec<u32> = (0..4).filter(|&k| k != l).map(|k| t[k]).collect();
        f.sort_unstable();
        f
    };
    let mut uses = std::collections::HashMap::new();
    for t in &tets {
        for l in 0..4 {
            *uses.entry(key(t, l)).or_insert(0usize) += 1;
        }
    }
    let mut choice: Vec<Option<usize>> = vec![None; tets.len()];
    let mut picked = 0;
    for _ in 0..100 * count {
        if picked == count {
            break;
        }
        let c = rng.below(tets.len());
        let l = rng.below(4);
        if choice[c].is_none() && (uses[&key(&tets[c], l)] == 1) == boundary {
            choice[c] = Some(l);
            picked += 1;
        }
    }
    assert_eq!(picked, count, "not enough faces to cap");
    let mut out: Vec<[u32; 4]> = Vec::new();
    for (c, t) in tets.iter().enumerate() {
        let Some(l) = choice[c] else {
            out.push(*t);
            continue;
        };
        let d = t[l];
        let f: Vec<u32> = (0..4).filter(|&k| k != l).map(|k| t[k]).collect();
        let (a, b, cc) = (f[0], f[1], f[2]);
        let (pa, pb, pc) = (points[a as usize], points[b as usize], points[cc as usize]);
        let m = points.len() as u32;
        points.push([0, 1, 2].map(|k| (pa[k] + pb[k] + 2.0 * pc[k]) / 4.0));
        out.extend([[m, b, cc, d], [a, m, cc, d], [a, b, m, d], [a, b, cc, m]]);
    }
    (points, out)
}

fn flat_count(part: &Part) -> usize {
    let m = Mesh::new(part.0.clone(), part.1.clone()).unwrap();
    (0..m.tets().len()).filter(|&c| m.signed_volume6(c) == 0.0).count()
}

/// Runs the lattice views and `orbits` generic views over `part` (a mesh filling the unit cube), as is
/// and with half its cells scrambled, against the analytic chord, and reports the longest segment the
/// walk gave a flat cell.
fn flat_cases(tally: &mut Tally, name: &str, part: &Part, orbits: usize, lattice: bool) {
    for flip in [false, true] {
        let mut part = part.clone();
        if flip {
            scramble(&mut part.1, &mut Rng(11), 0.5);
        }
        let flats = flat_count(&part);
        let scene = Scene::new(constant_mesh(part)).unwrap();
        let mut views = Vec::new();
        if lattice {
            views = lattice_views([0.5; 3], 0.25, 17, 2.5);
            views.retain(|v| !v.label.contains("off-centre") && !v.label.contains("rolled"));
        }
        let mut orbit = orbit_views(&scene.mesh, 17);
        orbit.extend(orbit_views(&scene.mesh, 17).into_iter().map(|mut v| {
            // The same orbits mirrored, to see the other sides.
            let c = scene.mesh.bounds().center();
            v.camera.position = [0, 1, 2].map(|k| 2.0 * c[k] - v.camera.position[k]);
            v.label = format!("{} mirrored", v.label);
            v
        }));
        views.extend(orbit.into_iter().take(orbits));
        let mut worst_flat = 0.0f64;
        for view in &views {
            let mut v = view.clone();
            v.label = format!("{name}{}: {}", if flip { ", scrambled" } else { "" }, view.label);
            let o = tally.run_unit_cube(&scene, &v, 1.0);
            worst_flat = worst_flat.max(o.flat_segment);
        }
        eprintln!("{name} (scrambled {flip}): {flats} flat cells, longest flat segment {worst_flat:e}");
    }
}

/// Zero-volume cells inside the mesh: layers of hexes of zero thickness (a point layer repeating the
/// previous one's z), and flat tets capping interior faces (a new point on the face). They must add
/// nothing, and the walk must pass through them.
#[test]
fn zero_volume_cells_contribute_nothing() {
    let mut tally = Tally::default();
    let h = 0.25;
    let interior_layer = grid_with_flat_layers([4, 4, 5], h, &[3]); // flat at z = 0.5
    let adjacent_layers = grid_with_flat_layers([4, 4, 6], h, &[2, 3]); // two flat layers at z = 0.25
    let caps = cap_faces(&cube_part(4, h), &mut Rng(7), 80, false);
    for (name, part) in
        [("interior flat layer", &interior_layer), ("two adjacent flat layers", &adjacent_layers), ("flat caps", &caps)]
    {
        assert!(flat_count(part) >= 80, "{name}: {} flat cells", flat_count(part));
        flat_cases(&mut tally, name, part, 10, true);
    }
    // Near-flat caps on a jittered grid: the cap point is rounded off the face's plane, so the caps are
    // slivers of either orientation with volumes of the order of the rounding error.
    let jittered = (meshes::grid_points([5; 3], [0.0; 3], [h; 3], 0.12), cube_part(4, h).1);
    flat_cases(&mut tally, "near-flat caps, jittered", &cap_faces(&jittered, &mut Rng(8), 80, false), 10, false);
    tally.finish("zero-volume cells inside");
}

/// Zero-volume cells on the boundary: flat layers at the bottom and top of a box, and flat caps on
/// boundary faces. A flat cell's faces are listed whatever their side; but in a rotated view the
/// view-space points are rounded and an exactly flat cell is no longer flat there.
#[test]
fn zero_volume_cells_on_the_boundary() {
    let mut tally = Tally::default();
    let h = 0.25;
    let layers = grid_with_flat_layers([4, 4, 6], h, &[1, 6]); // flat at z = 0 and z = 1
    let caps = cap_faces(&cube_part(4, h), &mut Rng(9), 60, true);
    for (name, part) in [("flat boundary layers", &layers), ("flat caps on boundary faces", &caps)] {
        assert!(flat_count(part) >= 60);
        flat_cases(&mut tally, name, part, 10, true);
    }
    let jittered = (meshes::grid_points([5; 3], [0.0; 3], [h; 3], 0.12), cube_part(4, h).1);
    flat_cases(
        &mut tally,
        "near-flat boundary caps, jittered",
        &cap_faces(&jittered, &mut Rng(10), 60, true),
        10,
        false,
    );
    tally.finish("zero-volume cells on the boundary");
}

// ---------------------------------------------------------------------------------------------------
// 4. A cube of constant scalar: the analytic chord

/// The chord of `ray` through the box `[lo, hi]` (slabs). A ray parallel to a slab and exactly on its
/// boundary plane is inside when the symbolic move `(eps, eps^2)` along (right, up) takes it inside.
fn box_chord(ray: &Ray, lo: V3, hi: V3) -> f64 {
    let (mut t0, mut t1) = (ray.t_min, f64::INFINITY);
    for k in 0..3 {
        let (o, d) = (ray.origin[k], ray.dir[k]);
        if d == 0.0 {
            let push = if ray.right[k] != 0.0 { ray.right[k] } else { ray.up[k] };
            let inside = (o > lo[k] && o < hi[k]) || (o == lo[k] && push > 0.0) || (o == hi[k] && push < 0.0);
            if !inside {
                return 0.0;
            }
            continue;
        }
        let (a, b) = ((lo[k] - o) / d, (hi[k] - o) / d);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t1 - t0).max(0.0)
}

#[test]
fn constant_cube_shows_the_chord_length_law_in_every_view() {
    let mut tally = Tally::default();
    let h = 0.25;
    let exact = constant_mesh(cube_part(4, h));
    let jittered = constant_mesh((meshes::grid_points([5; 3], [0.0; 3], [h; 3], 0.12), cube_part(4, h).1));
    for (name, mesh) in [("lattice cube", exact), ("jittered cube", jittered)] {
        let scene = Scene::new(mesh).unwrap();
        let mut views = lattice_views([0.5; 3], h, 17, 2.5);
        views.extend(orbit_views(&scene.mesh, 17));
        // Eyes inside the cube, and on its faces (looking straight in, so that the eye stays exactly on the
        // face in view space).
        for (i, (eye, focal)) in [
            ([0.37, 0.52, 0.61], [0.0, 0.1, 0.2]),
            ([0.37, 0.52, 0.61], [1.0, 0.9, 0.3]),
            ([0.4, 0.45, 1.0], [0.4, 0.45, 0.0]),
            ([0.4, 0.45, 0.0], [0.4, 0.45, 1.0]),
        ]
        .into_iter()
        .enumerate()
        {
            views.push(perspective(&format!("eye inside {i}"), eye, focal, [0.0, 1.0, 0.0], 80.0, 17, 17, false));
        }
        for view in &views {
            let mut v = view.clone();
            v.label = format!("{name}: {}", view.label);
            if name == "jittered cube" {
                v.expect_ties = false;
            }
            let o = tally.run(&scene, &v, 1.0);
            // The analytic chord, in world space from the camera's fields.
            let (w, hh) = (v.size.width, v.size.height);
            for py in 0..hh {
                for px in 0..w {
                    let i = (py * w + px) as usize;
                    let l = box_chord(&pixel_ray(&v.camera, w, hh, px, py), [0.0; 3], [1.0; 3]);
                    let expected = -(-l).exp_m1();
                    if (o.alpha[i] - expected).abs() > ALPHA_TOLERANCE {
                        tally.fail(format!(
                            "{}: pixel ({px}, {py}): alpha {} but the analytic chord {l} gives {expected} (brute \
                             force {}): {}",
                            v.label,
                            o.alpha[i],
                            o.length[i],
                            if o.alpha[i] < expected { "too dark" } else { "too bright" }
                        ));
                    }
                }
            }
        }
    }
    tally.finish("constant cube");
}

// ---------------------------------------------------------------------------------------------------
// 5. Holes, cavities, pieces, touching pieces

#[test]
fn holes_cavities_pieces_and_touching_boxes() {
    let mut tally = Tally::default();
    let h = 0.25;
    let all = |_: usize, _: usize, _: usize| true;
    let cases: Vec<(&str, Part)> = vec![
        // A tunnel along z through the hex column (1, 2), and one along x through (j, k) = (2, 2).
        ("tunnel along z", grid_part([4; 3], [0.0; 3], [h; 3], |i, j, _| !(i == 1 && j == 2))),
        ("tunnel along x", grid_part([4; 3], [0.0; 3], [h; 3], |_, j, k| !(j == 2 && k == 2))),
        // An internal cavity of 2 x 2 x 2 hexes, and one of a single hex.
        ("cavity 2^3", grid_part([4; 3], [0.0; 3], [h; 3], |i, j, k| ![i, j, k].iter().all(|&c| c == 1 || c == 2))),
        ("cavity 1", grid_part([4; 3], [0.0; 3], [h; 3], |i, j, k| (i, j, k) != (2, 1, 2))),
        // Disconnected boxes, separated by one grid step, overlapping in projection along x, y and z.
        (
            "disconnected",
            join(vec![
                grid_part([2, 4, 2], [0.0; 3], [h; 3], all),
                grid_part([2, 2, 2], [0.75, 0.0, 0.0], [h; 3], all),
                grid_part([4, 2, 1], [0.0, 0.25, 0.75], [h; 3], all),
            ]),
        ),
        // Touching boxes: the shared face x = 0.5 has its points twice, so it is boundary for both.
        (
            "touching on a face",
            join(vec![grid_part([2, 4, 4], [0.0; 3], [h; 3], all), grid_part([2, 4, 4], [0.5, 0.0, 0.0], [h; 3], all)]),
        ),
        // Touching with different triangulations of the shared face (the second box has spacing 1/8 in y
        // and z there), and boxes touching only along an edge and at a vertex.
        (
            "touching, non-matching faces",
            join(vec![
                grid_part([2, 4, 4], [0.0; 3], [h; 3], all),
                grid_part([2, 8, 8], [0.5, 0.0, 0.0], [h, 0.125, 0.125], all),
            ]),
        ),
        (
            "touching on an edge and a vertex",
            join(vec![
                grid_part([2, 2, 4], [0.0; 3], [h; 3], all),
                grid_part([2, 2, 4], [0.5, 0.5, 0.0], [h; 3], all),
                grid_part([2, 2, 2], [0.0, 0.5, 0.5], [h; 3], all),
            ]),
        ),
        // A stack of four slabs each touching the next: rays along z cross three touching faces.
        (
            "stacked touching slabs",
            join((0..4).map(|k| grid_part([4, 4, 1], [0.0, 0.0, k as f64 * h], [h; 3], all)).collect()),
        ),
    ];
    for (name, part) in cases {
        for flip in [false, true] {
            let mut part = part.clone();
            if flip {
                scramble(&mut part.1, &mut Rng(5), 0.5);
            }
            let scene = Scene::new(constant_mesh(part)).unwrap();
            let mut views = lattice_views([0.5; 3], h, 17, 2.5);
            if flip {
                views = views.into_iter().step_by(2).collect();
            }
            views.extend(orbit_views(&scene.mesh, 17).into_iter().take(3));
            for view in &views {
                let mut v = view.clone();
                v.label = format!("{name}{}: {}", if flip { ", scrambled" } else { "" }, view.label);
                tally.run(&scene, &v, 1.0);
            }
        }
    }
    tally.finish("holes, cavities, pieces");
}

// ---------------------------------------------------------------------------------------------------
// 6. The camera anywhere

/// Wide perspective views from `eye` in the six axis directions and two diagonals.
fn all_around(label: &str, eye: V3, angle: f64) -> Vec<View> {
    let dirs: [(V3, V3); 8] = [
        ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ([-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 1.0, 0.0], [1.0, 0.0, 0.0]),
        ([0.0, -1.0, 0.0], [0.0, 0.0, 1.0]),
        ([0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
        ([0.0, 0.0, -1.0], [1.0, 0.0, 0.0]),
        ([1.0, 1.0, 1.0], [0.0, 0.0, 1.0]),
        ([-0.3, 0.7, -0.2], [0.0, 1.0, 0.0]),
    ];
    dirs.iter()
        .map(|&(d, up)| {
            let focal = [0, 1, 2].map(|k| eye[k] + d[k]);
            perspective(&format!("{label}, looking along {d:?}"), eye, focal, up, angle, 17, 17, false)
        })
        .collect()
}

/// The cube [-1, 1]^3 of 4^3 hexes (spacing 1/2), as in camera_inside.rs.
fn centred_cube() -> Scene {
    let (points, tets) = cube_part(4, 0.5);
    let points: Vec<V3> = points.into_iter().map(|p| p.map(|c| c - 1.0)).collect();
    Scene::new(constant_mesh((points, tets))).unwrap()
}

/// The box [0, 1]^3 of 4^3 hexes with a cavity of 2^3 hexes, [0.25, 0.75]^3.
fn hollow_cube() -> Scene {
    Scene::new(constant_mesh(grid_part([4; 3], [0.0; 3], [0.25; 3], |i, j, k| {
        ![i, j, k].iter().all(|&c| c == 1 || c == 2)
    })))
    .unwrap()
}

/// Two boxes and a small one, with gaps between them.
fn three_pieces() -> Scene {
    let all = |_: usize, _: usize, _: usize| true;
    let h = 0.25;
    Scene::new(constant_mesh(join(vec![
        grid_part([4, 4, 4], [0.0; 3], [h; 3], all),
        grid_part([4, 4, 4], [1.5, 0.0, 0.0], [h; 3], all),
        grid_part([2, 2, 2], [1.0, 1.5, 0.0], [h; 3], all),
    ])))
    .unwrap()
}

/// Perspective eyes inside a cell, exactly on interior faces (not on their edges), in a cavity, between
/// pieces, and in the planes of boundary faces outside the mesh: the first path starts in the cell
/// containing the eye (either one for an eye on a shared face), or at the faces in front of it.
#[test]
fn camera_inside_a_cell_on_an_interior_face_in_a_cavity_or_between_pieces() {
    let mut tally = Tally::default();
    let cube = centred_cube();
    let axes = |v: Vec<View>| -> Vec<View> { v.into_iter().take(6).collect() };
    for (label, eye) in [
        ("eye inside a cell", [0.13, -0.07, 0.21]),
        ("eye on a hex face", [0.1, 0.35, 0.0]),
        ("eye on a diagonal face inside a hex", [0.125, 0.125, 0.25]),
        ("eye in a boundary face's plane, outside", [1.0, 1.3, 0.15]),
        ("eye in the planes of two boundary faces, outside", [1.0, 1.3, 1.0]),
    ] {
        let views = all_around(label, eye, 90.0);
        // Outside the mesh in boundary planes, the eye keeps its place in view space only in axis views.
        let views = if label.contains("outside") { axes(views) } else { views };
        for view in views {
            tally.run(&cube, &view, 1.0);
        }
    }
    let hollow = hollow_cube();
    for (label, eye) in [("eye at the cavity centre", [0.5, 0.5, 0.5]), ("eye in the cavity", [0.41, 0.57, 0.36])] {
        for view in all_around(label, eye, 100.0) {
            tally.run(&hollow, &view, 1.0);
        }
    }
    let pieces = three_pieces();
    for (label, eye) in
        [("eye between pieces", [1.25, 0.5, 0.5]), ("eye between pieces, on their planes", [1.25, 0.25, 0.75])]
    {
        for view in all_around(label, eye, 100.0) {
            tally.run(&pieces, &view, 1.0);
        }
    }
    tally.finish("camera inside a cell, on an interior face, in a cavity, between pieces");
}

/// Perspective eyes exactly on a boundary face (not on its edges): of a convex box, of a cavity, of one
/// of several pieces, looking along the axes (so that in view space the eye is still exactly on the
/// face). The rays going into the mesh start in the cell under the eye; the others leave at once.
#[test]
fn camera_exactly_on_a_boundary_face() {
    let mut tally = Tally::default();
    let (cube, hollow, pieces) = (centred_cube(), hollow_cube(), three_pieces());
    for (scene, label, eye) in [
        (&cube, "eye on a boundary face", [1.0, 0.3, 0.15]),
        (&cube, "eye on another boundary face", [-0.35, 0.6, -1.0]),
        (&hollow, "eye on a cavity wall", [0.25, 0.4, 0.55]),
        (&pieces, "eye on a piece's face, facing the other", [1.0, 0.4, 0.55]),
    ] {
        for view in all_around(label, eye, 100.0).into_iter().take(6) {
            tally.run(scene, &view, 1.0);
        }
    }
    tally.finish("camera exactly on a boundary face");
}

/// Perspective eyes exactly on a mesh vertex or edge (interior, on the boundary, on a cavity's corner,
/// on a separate piece's corner): every cell around the vertex or edge contains the eye, and each ray
/// must start in the one it goes into.
#[test]
fn camera_on_a_vertex_or_an_edge() {
    let mut tally = Tally::default();
    let cube = centred_cube();
    for (label, eye) in [
        ("eye on an interior vertex", [0.0, 0.0, 0.0]),
        ("eye on another interior vertex", [0.5, -0.5, 0.5]),
        ("eye on a hex edge", [0.25, 0.0, 0.0]),
        ("eye on a face diagonal edge", [0.25, 0.25, 0.0]),
        ("eye on a boundary edge", [1.0, 1.0, 0.2]),
        ("eye on a boundary vertex", [1.0, 1.0, 1.0]),
    ] {
        for view in all_around(label, eye, 90.0) {
            tally.run(&cube, &view, 1.0);
        }
    }
    for view in all_around("eye on a cavity corner", [0.75, 0.75, 0.25], 100.0) {
        tally.run(&hollow_cube(), &view, 1.0);
    }
    for view in all_around("eye on a piece's vertex, facing the other", [1.0, 0.5, 0.5], 100.0) {
        tally.run(&three_pieces(), &view, 1.0);
    }
    tally.finish("camera on a vertex or an edge");
}

/// Eyes put exactly on a boundary face in world space, seen in rotated (rounded) views: in view space the
/// eye is then a rounding error (about 1e-19) in front of or behind the face's plane. Behind, it is inside
/// the cell; in front, the face is listed and the rays crossing it enter the mesh at a distance of about
/// 1e-18, which must count as in front of the eye.
#[test]
fn camera_a_rounding_error_away_from_a_boundary_face() {
    let mut tally = Tally::default();
    let cube = centred_cube();
    let hollow = hollow_cube();
    let pieces = three_pieces();
    for (scene, label, eye) in [
        (&cube, "eye on a boundary face", [1.0, 0.3, 0.15]),
        (&cube, "eye on another boundary face", [-0.35, 0.6, -1.0]),
        (&hollow, "eye on a cavity wall", [0.25, 0.4, 0.55]),
        (&pieces, "eye on a piece's face, facing the other", [1.0, 0.4, 0.55]),
    ] {
        for d in [[-0.3, 0.7, -0.2], [0.8, -0.5, 0.3], [-1.0, 0.2, 0.1], [0.1, 0.2, 1.0], [0.3, -0.1, -1.0]] {
            let focal = [0, 1, 2].map(|k| eye[k] + d[k]);
            let v = perspective(
                &format!("{label}, looking along {d:?}"),
                eye,
                focal,
                [0.0, 1.0, 0.0],
                100.0,
                17,
                17,
                false,
            );
            tally.run(scene, &v, 1.0);
        }
    }
    tally.finish("camera a rounding error away from a boundary face");
}

#[test]
fn camera_far_away_with_a_tiny_view_angle() {
    let mut tally = Tally::default();
    let scene = Scene::new(constant_mesh(cube_part(4, 0.25))).unwrap();
    let c = [0.5; 3];
    for distance in [1e4f64, 1e5, 1e6, 1e7] {
        // The cube's bounding sphere (radius 0.87) fills the image.
        let angle = 2.0 * (0.9 / distance).atan().to_degrees();
        for (d, up, ties) in [
            ([0.0, 0.0, 1.0], [0.0, 1.0, 0.0], true),
            ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0], true),
            ([1.0, 1.0, 1.0], [0.0, 0.0, 1.0], false),
            ([0.3, -0.8, 0.5], [0.0, 0.0, 1.0], false),
        ] {
            let n = reference::norm(d);
            let eye = [0, 1, 2].map(|k| c[k] + distance * d[k] / n);
            // Axis views put the eye on a lattice line (exact): the centre row and column of rays lie in
            // grid planes.
            let label = format!("eye at {distance:e} along {d:?}");
            tally.run(&scene, &perspective(&label, eye, c, up, angle, 17, 17, ties), 1.0);
            let dir = d.map(|x| -x * distance / (8.0 * n));
            let ortho_view = ortho(&format!("ortho {label}"), c, dir, up, 0.125, 17, 17, ties);
            tally.run(&scene, &ortho_view, 1.0);
        }
    }
    tally.finish("camera far away");
}

// ---------------------------------------------------------------------------------------------------
// 7. Random meshes and views

/// A structured grid of `cells` hexes with spacing `h`, interior points jittered by up to `jitter`
/// spacings (pseudo-randomly by `seed`), and about `flip` of the cells scrambled.
fn random_mesh(cells: [usize; 3], jitter: f64, seed: u64, flip: f64) -> Mesh {
    let mut rng = Rng(seed);
    let dims = cells.map(|c| c + 1);
    let h = 0.25;
    let mut points = meshes::grid_points(dims, [0.0; 3], [h; 3], 0.0);
    for (n, p) in points.iter_mut().enumerate() {
        let idx = [n % dims[0], (n / dims[0]) % dims[1], n / (dims[0] * dims[1])];
        if (0..3).all(|a| idx[a] > 0 && idx[a] + 1 < dims[a]) {
            for c in p.iter_mut() {
                *c += jitter * h * (2.0 * rng.unit() - 1.0);
            }
        }
    }
    let mut tets = tetray::structured::structured_tets(dims, |_, _, _| true);
    scramble(&mut tets, &mut rng, flip);
    constant_mesh((points, tets))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]
    #[test]
    fn random_meshes_and_views_keep_every_ray(
        seed in 0u64..1_000_000,
        cells in prop::array::uniform3(1usize..4),
        jitter in prop_oneof![Just(0.0), 0.0f64..0.12],
        flip in 0.0f64..1.0,
        azimuth in -180.0f64..180.0,
        elevation in -89.0f64..89.0,
        roll in 0.0f64..360.0,
        zoom in 0.6f64..2.0,
        orthographic in any::<bool>(),
        kind in 0u8..3,
        eye in prop::array::uniform3(0.02f64..0.98),
    ) {
        let mesh = random_mesh(cells, jitter, seed, flip);
        let scene = Scene::new(mesh).unwrap();
        let mut view = match kind {
            // A vertex-exact view along an axis or a diagonal from the lattice views (random pick).
            0 => {
                let mut views = lattice_views([0.25; 3], 0.25, 17, 2.5);
                views.swap_remove((seed as usize) % views.len())
            }
            // A generic orbit.
            1 => {
                let orbit = Orbit { azimuth_deg: azimuth, elevation_deg: elevation, roll_deg: roll, zoom, orthographic, view_angle_deg: 30.0 };
                View {
                    label: format!("orbit {orbit:?}"),
                    camera: Camera::orbit(&scene.mesh.bounds(), &orbit).unwrap(),
                    size: ImageSize { width: 17, height: 13 },
                    expect_ties: false,
                }
            }
            // An eye at a random point inside the mesh's box, looking in a random direction.
            _ => {
                let b = scene.mesh.bounds();
                let e = [0, 1, 2].map(|k| b.min[k] + eye[k] * (b.max[k] - b.min[k]));
                let (a, el) = (azimuth.to_radians(), elevation.to_radians());
                let focal = [e[0] + a.cos() * el.cos(), e[1] + a.sin() * el.cos(), e[2] + el.sin()];
                let up = if el.abs() > 1.0 { [1.0, 0.0, 0.0] } else { [0.0, 0.0, 1.0] };
                perspective(&format!("eye at {e:?}"), e, focal, up, 30.0 + zoom * 40.0, 17, 13, false)
            }
        };
        view.expect_ties = false;
        view.label = format!("seed {seed}, cells {cells:?}, jitter {jitter}, flip {flip}: {}", view.label);
        let o = run_view(&scene, &view, 0.5, "one");
        prop_assert!(o.failures.is_empty(), "{}", o.failures[..o.failures.len().min(10)].join("\n"));
    }
}

// ---------------------------------------------------------------------------------------------------
// 8. Energy check on real data

/// Random orbit views (seeded), perspective and orthographic alternately.
fn random_views(mesh: &Mesh, count: usize, size: u32, seed: u64) -> Vec<View> {
    let mut rng = Rng(seed);
    (0..count)
        .map(|k| {
            let orbit = Orbit {
                azimuth_deg: -180.0 + 360.0 * rng.unit(),
                elevation_deg: -89.0 + 178.0 * rng.unit(),
                roll_deg: 360.0 * rng.unit(),
                zoom: 0.9 + 1.6 * rng.unit(),
                orthographic: k % 2 == 1,
                view_angle_deg: 30.0,
            };
            View {
                label: format!("random view {k}: {orbit:?}"),
                camera: Camera::orbit(&mesh.bounds(), &orbit).expect("camera"),
                size: ImageSize { width: size, height: size },
                expect_ties: false,
            }
        })
        .collect()
}

/// With constant opacity and no colour, each pixel's optical depth is tau times the ray's length inside
/// the mesh, brute-forced over every cell, on the shared datasets from random views.
#[test]
fn real_datasets_optical_depth_is_the_chord_length() {
    let mut meshes = Vec::new();
    if let Some(spx) = reference::files::spx_path() {
        meshes.push(("SPX", reference::files::read_off(&spx), 12, 32));
    }
    if let Some(fin) = reference::files::read_blunt_fin() {
        meshes.push(("Blunt Fin", fin, 4, 20));
    }
    for (name, mesh, views, size) in meshes {
        let count = mesh.points().len();
        let mesh = mesh.with_field(Field::point("one", vec![1.0; count])).expect("field");
        let unit = mesh.bounds().diagonal() / 4.0;
        let scene = Scene::new(mesh).expect("scene");
        let mut tally = Tally::default();
        for view in random_views(&scene.mesh, views, size, 7) {
            tally.add(&run_view(&scene, &view, unit, "one"));
        }
        assert!(tally.active > 0, "{name}: no ray met the mesh");
        tally.finish(&format!("{name} energy check"));
    }
}
