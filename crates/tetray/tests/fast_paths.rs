//! The fast paths against the simple ones they stand beside: the walk with its per-frame fan filter
//! against the walk with the per-edge exact test only, a mesh renumbered for locality
//! ([`Scene::new_reordered`]) against the same mesh in its file order; and the resumable walk
//! ([`RayCursor`]) paused, interleaved and stopped against the walk of each ray whole.

mod reference;

use reference::meshes;
use tetray::camera::{Camera, Orbit, Projection};
use tetray::frame::{AnyRay, Frame, ImageSize};
use tetray::predicates::PerspectiveRay;
use tetray::walk::{walk_ray, Flow, RayCursor, Scalars, Segment};
use tetray::{Field, Mesh, RenderSettings, Scene};

/// Every segment of pixel `pixel`'s ray, walked with `ray`.
fn segments(frame: &Frame<'_>, scalars: Scalars<'_>, ray: &PerspectiveRay, pixel: usize) -> Vec<Segment> {
    let mut out = Vec::new();
    let report = walk_ray(frame, scalars, ray, pixel, |s| {
        out.push(*s);
        Flow::Continue
    });
    assert!(!report.failed, "pixel {pixel}: the walk failed");
    out
}

#[test]
fn fan_filter_walks_the_same_cells_as_the_exact_edge_test() {
    // Generic orbits, and an axis-aligned view of an unjittered grid whose centre ray runs down a vertex
    // column (ties everywhere): the fast filter must hand those to the exact test.
    let cases: Vec<(Mesh, Camera)> = vec![
        (meshes::convex_box(), Camera::orbit(&meshes::convex_box().bounds(), &Orbit::default()).unwrap()),
        (
            meshes::notched_box(),
            Camera::orbit(&meshes::notched_box().bounds(), &Orbit { azimuth_deg: 75.0, ..Orbit::default() }).unwrap(),
        ),
        (
            meshes::exact_grid(4, 0.25, 0.3),
            Camera::look_at(
                [0.5, 0.5, 3.0],
                [0.5, 0.5, 0.0],
                [0.0, 1.0, 0.0],
                Projection::Perspective { view_angle_deg: 30.0 },
            )
            .unwrap(),
        ),
    ];
    let size = ImageSize { width: 41, height: 41 };
    let mut compared = 0;
    for (c, (mesh, camera)) in cases.iter().enumerate() {
        let scene = Scene::new(mesh.clone()).unwrap();
        let frame = Frame::new(&scene.mesh, &scene.topology, camera, size);
        let scalars = Scalars::from_field(scene.mesh.field("f").unwrap());
        for pixel in 0..(size.width * size.height) as usize {
            let (px, py) = ((pixel % 41) as u32, (pixel / 41) as u32);
            let AnyRay::Perspective(fast) = frame.ray(px, py) else { panic!("perspective camera") };
            assert!(fast.fan_bound.is_finite(), "the frame enables the fan filter");
            // The same ray with the fan filter off: every edge goes through the careful test.
            let careful = PerspectiveRay::new(fast.x, fast.y);
            let (a, b) = (segments(&frame, scalars, &fast, pixel), segments(&frame, scalars, &careful, pixel));
            assert_eq!(a.len(), b.len(), "case {c}, pixel {pixel}");
            for (x, y) in a.iter().zip(&b) {
                assert_eq!(x.cell, y.cell, "case {c}, pixel {pixel}");
                for (p, q) in [(x.t_in, y.t_in), (x.t_out, y.t_out), (x.s_in, y.s_in), (x.s_out, y.s_out)] {
                    assert!((p - q).abs() <= 1e-12 * (1.0 + q.abs()), "case {c}, pixel {pixel}: {p} vs {q}");
                }
            }
            compared += a.len();
        }
    }
    assert!(compared > 5000, "only {compared} segments compared");
}

#[test]
fn a_renumbered_mesh_renders_the_same_image() {
    // A grid mesh with its points and cells numbered at random: renumbering for locality changes ids only.
    let base = meshes::box_mesh([7, 6, 5], [0.0, 0.0, 0.0], [0.2, 0.25, 0.3], 0.1);
    let n = base.points().len();
    let perm: Vec<usize> = (0..n).map(|i| (i * 104_729) % n).collect();
    let mut inverse = vec![0u32; n];
    for (new, &old) in perm.iter().enumerate() {
        inverse[old] = new as u32;
    }
    let points = perm.iter().map(|&old| base.points()[old]).collect();
    let m = base.tets().len();
    let cell_order: Vec<usize> = (0..m).map(|i| (i * 7_919) % m).collect();
    let tets = cell_order.iter().map(|&c| base.tets()[c].map(|v| inverse[v as usize])).collect();
    let values = perm.iter().map(|&old| base.field("f").unwrap().values[old]).collect();
    let shuffled = Mesh::new(points, tets).unwrap().with_field(Field::point("f", values)).unwrap();

    let plain = Scene::new(shuffled.clone()).unwrap();
    let (reordered, map) = Scene::new_reordered(shuffled).unwrap();
    assert_ne!(map.points, (0..n as u32).collect::<Vec<_>>(), "the renumbering changed nothing");
    for orbit in [Orbit::default(), Orbit { orthographic: true, elevation_deg: -35.0, ..Orbit::default() }] {
        let camera = Camera::orbit(&plain.mesh.bounds(), &orbit).unwrap();
        let mut settings = RenderSettings::new(camera, ImageSize { width: 48, height: 40 });
        settings.field = Some("f".into());
        let a = plain.render(&settings, Default::default()).unwrap();
        let b = reordered.render(&settings, Default::default()).unwrap();
        assert_eq!(a.stats.rays.cell_steps, b.stats.rays.cell_steps);
        assert!(a.stats.rays.active_pixels > 500);
        let worst = a
            .image
            .pixels
            .iter()
            .zip(&b.image.pixels)
            .flat_map(|(p, q)| (0..4).map(move |k| (p[k] - q[k]).abs()))
            .fold(0.0f32, f32::max);
        assert!(worst <= 1e-6, "images differ by {worst}");
    }
}

#[test]
fn the_resumable_walk_pauses_resumes_and_stops_anywhere() {
    // Rays that leave and re-enter (a notch, two boxes) and a camera inside the mesh. Two pixels' cursors
    // advanced alternately must each give their own ray's walk (a cursor holds all of its state), in
    // distance order; a consumer that stops after k segments gets exactly the first k, and the cursor
    // ends there.
    let inside = Camera::look_at(
        [0.5, 0.4, 0.45],
        [3.0, 2.0, 1.0],
        [0.0, 0.0, 1.0],
        Projection::Perspective { view_angle_deg: 60.0 },
    );
    let cases: Vec<(Mesh, Camera)> = vec![
        (
            meshes::notched_box(),
            Camera::orbit(&meshes::notched_box().bounds(), &Orbit { azimuth_deg: 75.0, ..Orbit::default() }).unwrap(),
        ),
        (
            meshes::disconnected_boxes(),
            Camera::orbit(&meshes::disconnected_boxes().bounds(), &Orbit::default()).unwrap(),
        ),
        (meshes::convex_box(), inside.unwrap()),
    ];
    let size = ImageSize { width: 33, height: 29 };
    let (mut compared, mut stopped, mut reentering) = (0, 0, 0);
    for (c, (mesh, camera)) in cases.iter().enumerate() {
        let scene = Scene::new(mesh.clone()).unwrap();
        let frame = Frame::new(&scene.mesh, &scene.topology, camera, size);
        assert_eq!(c == 2, !frame.eye_cells().is_empty(), "case {c}: the eye should be inside only in the last case");
        let scalars = Scalars::from_field(scene.mesh.field("f").unwrap());
        let ray = |pixel: usize| {
            let AnyRay::Perspective(ray) = frame.ray((pixel % 33) as u32, (pixel / 33) as u32) else { panic!() };
            ray
        };
        let pixels = (size.width * size.height) as usize;
        let whole: Vec<Vec<Segment>> = (0..pixels).map(|p| segments(&frame, scalars, &ray(p), p)).collect();
        for (p, segs) in whole.iter().enumerate() {
            for pair in segs.windows(2) {
                assert!(pair[0].t_in <= pair[0].t_out && pair[0].t_out <= pair[1].t_in, "case {c}, pixel {p}");
            }
            reentering += usize::from(segs.windows(2).any(|w| w[1].t_in > w[0].t_out));
        }
        for a in (0..pixels - 1).step_by(2) {
            let b = a + 1;
            let (mut got_a, mut got_b) = (Vec::new(), Vec::new());
            let (mut walk_a, mut walk_b) =
                (RayCursor::new(&frame, ray(a), frame.entries(a)), RayCursor::new(&frame, ray(b), frame.entries(b)));
            let (mut more_a, mut more_b) = (true, true);
            while more_a || more_b {
                if more_a {
                    more_a = walk_a.advance(&frame, scalars, &mut collect(&mut got_a, usize::MAX));
                }
                if more_b {
                    more_b = walk_b.advance(&frame, scalars, &mut collect(&mut got_b, usize::MAX));
                }
            }
            assert_eq!(got_a, whole[a], "case {c}, pixel {a}");
            assert_eq!(got_b, whole[b], "case {c}, pixel {b}");
            assert_eq!(walk_a.report().steps, whole[a].len() as u64);
            compared += got_a.len() + got_b.len();
        }
        for (p, segs) in whole.iter().enumerate() {
            for k in [1, 3, segs.len() / 2].into_iter().filter(|&k| k > 0 && k < segs.len()) {
                let mut got = Vec::new();
                let mut cursor = RayCursor::new(&frame, ray(p), frame.entries(p));
                let mut emit = collect(&mut got, k);
                let mut calls = 0;
                while cursor.advance(&frame, scalars, &mut emit) {
                    calls += 1;
                    assert!(calls <= 10 * scene.mesh.tets().len(), "case {c}, pixel {p}: the cursor does not end");
                }
                // Once done, it stays done.
                assert!(!cursor.advance(&frame, scalars, &mut emit));
                drop(emit);
                assert_eq!(got, segs[..k], "case {c}, pixel {p}, stop after {k}");
                assert_eq!(cursor.report().steps, k as u64);
                stopped += 1;
            }
        }
    }
    assert!(
        compared > 3000 && stopped > 500 && reentering > 20,
        "{compared} segments, {stopped} stops, {reentering} re-entering rays"
    );
}

/// A consumer that keeps the segments and stops after `stop_after` of them.
fn collect(out: &mut Vec<Segment>, stop_after: usize) -> impl FnMut(&Segment) -> Flow + '_ {
    move |s: &Segment| {
        out.push(*s);
        if out.len() >= stop_after {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }
}

/// The views of the eight-ray tests: generic orbits of several meshes, perspective and orthographic, views
/// whose pixel centres run down vertex columns (ties), and an eye inside the mesh.
fn lane_cases() -> Vec<(&'static str, Mesh, Camera)> {
    let orbit = |mesh: &Mesh, azimuth_deg: f64| {
        Camera::orbit(&mesh.bounds(), &Orbit { azimuth_deg, ..Orbit::default() }).unwrap()
    };
    let perspective = Projection::Perspective { view_angle_deg: 30.0 };
    let mut cases: Vec<(&'static str, Mesh, Camera)> = vec![];
    for (name, mesh, azimuth) in [
        ("convex box", meshes::convex_box(), 30.0),
        ("notched box", meshes::notched_box(), 75.0),
        ("L shape", meshes::l_shape(), 200.0),
        ("disconnected boxes", meshes::disconnected_boxes(), 10.0),
        ("ball", meshes::ball(9, 0.5), 45.0),
    ] {
        // Every case carries the reference fields `f` (point) and `c` (cell).
        let mesh = meshes::with_fields(mesh.points().to_vec(), mesh.tets().to_vec());
        let camera = orbit(&mesh, azimuth);
        let ortho = Camera::orbit(
            &mesh.bounds(),
            &Orbit { azimuth_deg: azimuth + 20.0, orthographic: true, ..Orbit::default() },
        )
        .unwrap();
        cases.push((name, mesh.clone(), camera));
        cases.push((name, mesh, ortho));
    }
    let grid = meshes::exact_grid(4, 0.25, 0.3);
    cases.push((
        "vertex columns",
        grid.clone(),
        Camera::look_at([0.5, 0.5, 3.0], [0.5, 0.5, 0.0], [0.0, 1.0, 0.0], perspective).unwrap(),
    ));
    // Orthographic along the columns: the odd image's centre ray runs down the column through (0.5, 0.5).
    let columns = Projection::Orthographic { parallel_scale: 0.6 };
    cases.push((
        "vertex columns, orthographic",
        grid,
        Camera::look_at([0.5, 0.5, 3.0], [0.5, 0.5, 0.0], [0.0, 1.0, 0.0], columns).unwrap(),
    ));
    let inside = meshes::convex_box();
    let c = inside.bounds().center();
    let eye = Camera::look_at(
        c,
        [c[0] + 1.0, c[1] + 0.3, c[2] + 0.2],
        [0.0, 0.0, 1.0],
        Projection::Perspective { view_angle_deg: 70.0 },
    );
    cases.push(("eye inside", inside, eye.unwrap()));
    cases
}

/// Records each lane's segments and stops a ray after `stop_after(pixel)` of them.
#[cfg(target_arch = "x86_64")]
struct Recorder {
    current: Vec<Option<(usize, Vec<Segment>)>>,
    stop_after: fn(usize) -> usize,
    finished: std::collections::BTreeMap<usize, (Vec<Segment>, tetray::walk::RayReport)>,
}

#[cfg(target_arch = "x86_64")]
impl tetray::walk::lanes::LaneConsumer for Recorder {
    fn begin(&mut self, lane: usize, pixel: usize) {
        assert!(self.current[lane].is_none(), "lane {lane} began pixel {pixel} before its ray ended");
        self.current[lane] = Some((pixel, Vec::new()));
    }
    fn segment(&mut self, lane: usize, segment: &Segment) -> Flow {
        let (pixel, segments) = self.current[lane].as_mut().expect("a segment of a lane with a ray");
        segments.push(*segment);
        if segments.len() >= (self.stop_after)(*pixel) {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }
    fn end(&mut self, lane: usize, pixel: usize, report: &tetray::walk::RayReport) {
        let (began, segments) = self.current[lane].take().expect("a ray ends after it began");
        assert_eq!(began, pixel, "lane {lane}");
        assert!(self.finished.insert(pixel, (segments, *report)).is_none(), "pixel {pixel} walked twice");
    }
}

#[cfg(target_arch = "x86_64")]
#[test]
fn eight_rays_at_once_give_each_pixel_the_segments_of_its_one_ray_walk() {
    if !tetray::walk::lanes::available() {
        println!("skipped: this CPU lacks AVX-512, so the lanes never run here");
        return;
    }
    let size = ImageSize { width: 37, height: 29 };
    let n = (size.width * size.height) as usize;
    // Every ray to its end, and rays stopped after a few segments (the lanes must stop exactly there).
    let rules: [fn(usize) -> usize; 2] = [|_| usize::MAX, |p| if p % 3 == 0 { usize::MAX } else { p % 7 + 1 }];
    let (mut compared, mut segments_compared, mut ties) = (0, 0, 0);
    for (name, mesh, camera) in lane_cases() {
        // A field with NaN at some points, and the cell field: the lanes hand on what the walk gives.
        let f = &mesh.field("f").unwrap().values;
        let holes: Vec<f64> = f.iter().enumerate().map(|(i, &v)| if i % 11 == 5 { f64::NAN } else { v }).collect();
        let mesh = mesh.with_field(Field::point("holes", holes)).unwrap();
        let scene = Scene::new(mesh).unwrap();
        let frame = Frame::new(&scene.mesh, &scene.topology, &camera, size);
        for field in ["f", "holes", "c"] {
            let scalars = Scalars::from_field(scene.mesh.field(field).unwrap());
            for stop_after in rules {
                // The pixels in a scrambled order: lanes finish in any order.
                let pixels: Vec<u32> = (0..n).map(|i| ((i * 389) % n) as u32).collect();
                let mut recorder = Recorder {
                    current: vec![None; tetray::walk::lanes::RAYS],
                    stop_after,
                    finished: Default::default(),
                };
                tetray::walk::lanes::walk_pixels(&frame, scalars, &pixels, &mut recorder);
                assert_eq!(recorder.finished.len(), n, "{name}: every pixel walked once");
                for (pixel, (got, report)) in &recorder.finished {
                    let mut expected = Vec::new();
                    let one_ray = tetray::walk::walk_pixel(&frame, scalars, *pixel, |s| {
                        expected.push(*s);
                        if expected.len() >= stop_after(*pixel) {
                            Flow::Stop
                        } else {
                            Flow::Continue
                        }
                    });
                    let bits = |s: &Segment| {
                        [s.t_in.to_bits(), s.t_out.to_bits(), s.s_in.to_bits(), s.s_out.to_bits(), s.cell as u64]
                    };
                    assert_eq!(
                        got.iter().map(bits).collect::<Vec<_>>(),
                        expected.iter().map(bits).collect::<Vec<_>>(),
                        "{name}, field {field}, pixel {pixel}: segments"
                    );
                    assert_eq!(report, &one_ray, "{name}, field {field}, pixel {pixel}: report");
                    assert!(!report.failed, "{name}: pixel {pixel} failed");
                    segments_compared += got.len();
                    ties += (report.predicates.ties > 0) as usize;
                }
                compared += 1;
            }
        }
    }
    assert!(compared == 13 * 3 * 2 && segments_compared > 200_000, "{compared} cases, {segments_compared} segments");
    assert!(ties > 0, "the vertex-column view exercised the tie rule");
}

/// A transfer function of `n` colour and opacity nodes spread over [0, 1], the opacity nodes offset from
/// the colour nodes: `2n` intervals or so (the lanes' integral looks up 5 nodes' with one two-table
/// permute, 12 nodes' with two, 30 nodes' with four; 40 nodes' are past its tables, lane by lane).
fn many_nodes(n: usize) -> tetray::transfer::TransferFunction {
    use tetray::transfer::{ColorNode, OpacityNode, TransferFunction};
    let u = |i: usize| i as f64 / (n - 1) as f64;
    TransferFunction::new(
        (0..n).map(|i| ColorNode { u: u(i), rgb: [u(i), 1.0 - u(i), (3.0 * u(i)).fract()] }).collect(),
        (0..n)
            .map(|i| OpacityNode { u: (u(i) + 0.03).min(1.0), opacity: if i % 4 == 1 { 0.0 } else { 0.5 + u(i) } })
            .collect(),
    )
    .unwrap()
}

/// Three colour and two opacity nodes: few enough intervals for the lanes' integral to look them up with
/// one permute.
fn few_nodes() -> tetray::transfer::TransferFunction {
    use tetray::transfer::{ColorNode, OpacityNode, TransferFunction};
    TransferFunction::new(
        vec![
            ColorNode { u: 0.0, rgb: [0.1, 0.2, 0.9] },
            ColorNode { u: 0.45, rgb: [0.9, 0.8, 0.1] },
            ColorNode { u: 1.0, rgb: [1.0, 0.1, 0.1] },
        ],
        vec![OpacityNode { u: 0.3, opacity: 0.4 }, OpacityNode { u: 0.8, opacity: 3.0 }],
    )
    .unwrap()
}

#[test]
fn eight_ray_images_are_the_one_ray_images_bit_for_bit() {
    use tetray::integrate::IntegratorKind;
    if !tetray::walk::lanes_available() {
        println!("note: this CPU lacks AVX-512, so both renders walk one ray at a time");
    }
    let size = ImageSize { width: 45, height: 33 };
    let mut failures = Vec::new();
    let mut renders = 0;
    for (name, mesh, camera) in lane_cases() {
        let scene = Scene::new(mesh).unwrap();
        for (integrator, early_termination, field, transfer, progressive) in [
            (IntegratorKind::Exact, None, "f", None, false),
            (IntegratorKind::Exact, Some(0.5), "f", None, true),
            (IntegratorKind::Exact, None, "f", Some(many_nodes(12)), false),
            // Past 32 intervals (four-table lookups) and past 64 (lane by lane).
            (IntegratorKind::Exact, None, "f", Some(many_nodes(30)), false),
            (IntegratorKind::Exact, None, "f", Some(many_nodes(40)), false),
            (IntegratorKind::Exact, None, "f", Some(few_nodes()), false),
            (IntegratorKind::Exact, Some(0.9), "f", Some(few_nodes()), true),
            (IntegratorKind::Exact, Some(0.99), "f", Some(many_nodes(5)), false),
            (IntegratorKind::Exact, None, "c", None, false),
            (IntegratorKind::Mip, None, "f", None, false),
            (IntegratorKind::Bunyk, None, "f", None, false),
        ] {
            let mut settings = RenderSettings::new(camera, size);
            settings.field = Some(field.into());
            if let Some(t) = transfer {
                settings.transfer = t;
            }
            // Dense enough that many pieces are past the fast quadrature's depth.
            settings.unit_distance = Some(scene.mesh.bounds().diagonal() / 40.0);
            settings.options.integrator = integrator;
            settings.options.early_termination = early_termination;
            settings.options.progressive = progressive;
            let rendered = scene.render(&settings, Default::default()).unwrap();
            assert!(rendered.stats.rays.active_pixels > 100, "{name}: the mesh is in view");
            if let Some(why) = reference::differs_from_one_ray(&scene, &settings, &rendered) {
                failures.push(format!("{name}, {integrator:?}, ET {early_termination:?}, field {field}: {why}"));
            }
            renders += 1;
        }
    }
    assert!(failures.is_empty(), "{} of {renders} renders:\n{}", failures.len(), failures.join("\n"));
}

/// Long rays (a fine grid, most of a ray's segments in one interval): the lanes' integral starts nearly
/// every segment from where the last one ended, kept rather than evaluated again, and the image is still
/// the one-ray image bit for bit, both projections and both ways of looking up the transfer function.
#[test]
fn segments_started_from_the_last_end_give_the_one_ray_image() {
    let scene = Scene::new(tetray::structured::default_dataset_with_size([40, 32, 20])).unwrap();
    let mut failures = Vec::new();
    // Both of the integral's lookups: in registers (few intervals) and lane by lane (many).
    for (orthographic, transfer) in [(false, few_nodes()), (true, few_nodes()), (false, many_nodes(12))] {
        let orbit = Orbit { azimuth_deg: 35.0, elevation_deg: 25.0, orthographic, ..Orbit::default() };
        let camera = Camera::orbit(&scene.mesh.bounds(), &orbit).unwrap();
        let mut settings = RenderSettings::new(camera, ImageSize { width: 64, height: 48 });
        settings.transfer = transfer;
        settings.unit_distance = Some(scene.mesh.bounds().diagonal() / 4.0);
        let rendered = scene.render(&settings, Default::default()).unwrap();
        assert!(rendered.stats.rays.cell_steps > 50 * rendered.stats.rays.active_pixels, "rays too short");
        if let Some(why) = reference::differs_from_one_ray(&scene, &settings, &rendered) {
            failures.push(format!("orthographic {orthographic}: {why}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Scalars that sit exactly on a step of the transfer function: the point field takes only the values 0,
/// 1/2 and 1, so many faces carry 1/2 at all three vertices and many segments end exactly on the step's
/// breakpoint, where the intervals on its two sides give different values. A segment ending there must not
/// hand its end's value (from the interval below or above) to the next one, which may go the other way;
/// the lanes' integral still gives the one-ray image bit for bit.
#[test]
fn segments_that_end_on_a_step_give_the_one_ray_image() {
    use tetray::transfer::{ColorNode, OpacityNode, TransferFunction};
    let grid = meshes::exact_grid(6, 0.2, 0.25);
    let values: Vec<f64> = (0..grid.points().len()).map(|i| [0.0, 0.5, 1.0, 0.5, 0.5][i * 7 % 5]).collect();
    let mesh = grid.with_field(Field::point("steps", values)).unwrap();
    let scene = Scene::new(mesh).unwrap();
    let step = TransferFunction::new(
        vec![
            ColorNode { u: 0.0, rgb: [0.1, 0.2, 0.9] },
            ColorNode { u: 0.5, rgb: [0.2, 0.9, 0.3] },
            ColorNode { u: 0.5, rgb: [0.9, 0.3, 0.1] },
            ColorNode { u: 1.0, rgb: [1.0, 0.9, 0.8] },
        ],
        vec![
            OpacityNode { u: 0.0, opacity: 0.3 },
            OpacityNode { u: 0.5, opacity: 0.6 },
            OpacityNode { u: 0.5, opacity: 4.0 },
            OpacityNode { u: 1.0, opacity: 1.0 },
        ],
    )
    .unwrap();
    let mut failures = Vec::new();
    let mut on_step = 0;
    for (azimuth_deg, orthographic) in [(30.0, false), (75.0, true), (200.0, false)] {
        let orbit = Orbit { azimuth_deg, elevation_deg: 35.0, orthographic, ..Orbit::default() };
        let camera = Camera::orbit(&scene.mesh.bounds(), &orbit).unwrap();
        let size = ImageSize { width: 48, height: 40 };
        let mut settings = RenderSettings::new(camera, size);
        settings.field = Some("steps".into());
        settings.range = Some((0.0, 1.0));
        settings.transfer = step.clone();
        settings.unit_distance = Some(scene.mesh.bounds().diagonal() / 10.0);
        let rendered = scene.render(&settings, Default::default()).unwrap();
        if let Some(why) = reference::differs_from_one_ray(&scene, &settings, &rendered) {
            failures.push(format!("azimuth {azimuth_deg}, orthographic {orthographic}: {why}"));
        }
        // That the case is what it says: segments that end exactly on the step.
        if orthographic {
            continue;
        }
        let frame = Frame::new(&scene.mesh, &scene.topology, &camera, size);
        let f = &scene.mesh.field("steps").unwrap().values;
        for pixel in 0..(size.width * size.height) as usize {
            let AnyRay::Perspective(ray) = frame.ray(pixel as u32 % size.width, pixel as u32 / size.width) else {
                continue;
            };
            let segs = segments(&frame, Scalars::Point(f), &ray, pixel);
            on_step += segs.windows(2).filter(|w| w[0].s_out == 0.5 && w[1].t_out > w[1].t_in).count();
        }
    }
    assert!(on_step > 100, "only {on_step} segments end exactly on the step");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
