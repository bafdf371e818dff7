//! Distributed frames through the in-process communicator against the single-process render of the
//! whole mesh: the same image within 1e-6 per channel, for 1 to 4 ranks, compact, random and striped
//! partitions, both projections, the camera outside and inside the mesh, the exact and MIP integrators,
//! and clipping, isosurfaces and lighting (flat and smooth normals).

use std::path::Path;
use tetray::camera::{Camera, Orbit, Projection};
use tetray::frame::ImageSize;
use tetray::integrate::IntegratorKind;
use tetray::{Mesh, RenderSettings, Scene};
use tetray_dist::comm::{Communicator, InProcess};
use tetray_dist::partition::{extract, partition, Scheme};
use tetray_dist::{DistError, RankStats};

const TOLERANCE: f32 = 1e-6;

fn schemes() -> Vec<Scheme> {
    let mut all = vec![Scheme::SpaceFillingCurve, Scheme::Random { seed: 11 }, Scheme::Striped { stripes: 5 }];
    #[cfg(feature = "metis")]
    all.push(Scheme::Metis);
    all
}

/// Renders `settings` over `ranks` ranks of `mesh` cut by `scheme`: the image and every rank's figures.
fn distributed(
    mesh: &Mesh,
    ranks: usize,
    scheme: Scheme,
    settings: &RenderSettings,
) -> (tetray::image::Image, Vec<RankStats>) {
    let owner = partition(mesh, ranks, scheme);
    let results = InProcess::run(ranks, |comm| {
        let scene = Scene::new(extract(mesh, &owner, comm.rank() as u32).expect("part")).expect("scene");
        tetray_dist::render(comm, &scene, settings).expect("distributed render")
    });
    let mut stats = Vec::new();
    let mut image = None;
    for (i, s) in results {
        image = image.or(i);
        stats.push(s);
    }
    (image.expect("rank 0 has the image"), stats)
}

fn max_error(a: &tetray::image::Image, b: &tetray::image::Image) -> f32 {
    a.pixels.iter().zip(&b.pixels).flat_map(|(p, q)| (0..4).map(move |k| (p[k] - q[k]).abs())).fold(0.0, f32::max)
}

fn check_mesh(name: &str, mesh: &Mesh, field: Option<&str>, size: u32, orbits: usize) {
    let whole = Scene::new(mesh.clone()).expect("scene");
    let bounds = mesh.bounds();
    let centre = bounds.center();
    let mut cameras: Vec<(String, Camera)> = [(30.0, 20.0, false), (-60.0, 45.0, true), (120.0, -15.0, false)]
        .iter()
        .take(orbits)
        .map(|&(az, el, ortho)| {
            let orbit = Orbit { azimuth_deg: az, elevation_deg: el, orthographic: ortho, ..Orbit::default() };
            (format!("orbit ({az},{el}) ortho={ortho}"), Camera::orbit(&bounds, &orbit).expect("camera"))
        })
        .collect();
    cameras.push((
        "inside".into(),
        Camera {
            position: centre,
            focal_point: [centre[0] + 1.0, centre[1] + 0.3, centre[2] + 0.2],
            view_up: [0.0, 0.0, 1.0],
            projection: Projection::Perspective { view_angle_deg: 60.0 },
        },
    ));
    let mut failures = Vec::new();
    let mut worst = 0.0f32;
    let mut fragments_seen = 0;
    for (c, (label, camera)) in cameras.iter().enumerate() {
        let kind = if c == 1 { IntegratorKind::Mip } else { IntegratorKind::Exact };
        let mut settings = RenderSettings::new(*camera, ImageSize { width: size, height: size });
        settings.field = field.map(str::to_string);
        settings.options.integrator = kind;
        let single = whole.render(&settings, Default::default()).expect("render").image;
        for scheme in schemes() {
            for ranks in 1..=4 {
                let (image, stats) = distributed(mesh, ranks, scheme, &settings);
                let e = max_error(&image, &single);
                worst = worst.max(e);
                if e > TOLERANCE || e.is_nan() {
                    failures.push(format!("{name} {label} {kind:?} {scheme:?} {ranks} ranks: max error {e:.3e}"));
                }
                if stats.iter().any(|s| s.failed_rays > 0) {
                    failures.push(format!("{name} {label} {scheme:?} {ranks} ranks: failed rays"));
                }
                // The parts' walks together are the whole walk's, step for step.
                let steps: u64 = stats.iter().map(|s| s.cell_steps).sum();
                let whole_steps = whole.render(&settings, Default::default()).expect("render").stats.rays.cell_steps;
                if steps != whole_steps {
                    failures.push(format!(
                        "{name} {label} {scheme:?} {ranks} ranks: {steps} cell steps, not {whole_steps}"
                    ));
                }
                fragments_seen = fragments_seen.max(stats.iter().map(|s| s.fragments_per_pixel[7]).sum::<u64>());
            }
        }
    }
    eprintln!("{name}: max error {worst:.3e}; pixels with 7+ fragments on a rank's tiles: {fragments_seen}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // Striped and random partitions do make rays cross ranks many times.
    assert!(fragments_seen > 0, "no ray met 7 or more fragments: the partitions are too kind");
}

#[test]
fn the_default_dataset_in_pieces_is_the_whole() {
    check_mesh("default dataset", &tetray::structured::default_dataset_with_size([14, 12, 10]), None, 40, 3);
}

/// A NASA grid of the seed paper from the shared datasets, or `None` (with a message) when absent.
fn nasa(folder: &str, grid: &str, q: &str) -> Option<Mesh> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data").join(folder);
    if !dir.join(grid).exists() {
        eprintln!("skipped: {} is absent (the shared datasets are not here)", dir.join(grid).display());
        return None;
    }
    let options = tetray_io::ReadOptions { q_file: Some(dir.join(q)) };
    Some(tetray_io::read(&dir.join(grid), &options).expect("NASA grid"))
}

#[test]
fn the_nasa_grids_in_pieces_are_the_whole() {
    if let Some(mesh) = nasa("blunt_fin", "bluntfinxyz.bin", "bluntfinq.bin") {
        check_mesh("blunt fin", &mesh, Some("density"), 32, 3);
    }
    if let Some(mesh) = nasa("combustion_chamber", "combxyz.bin", "combq.bin") {
        check_mesh("combustion chamber", &mesh, Some("density"), 24, 1);
    }
    // The LOX post's density is constant: its first momentum varies.
    if let Some(mesh) = nasa("lox_post", "postxyz.bin", "postq.bin") {
        check_mesh("lox post", &mesh, Some("momentum_x"), 24, 1);
    }
}

/// Clipping planes, isosurfaces and lighting are applied per run and composite as on one process, with
/// smooth normals too (the point gradients' sums shared at the ranks' common points): the default dataset
/// with a plane, isosurfaces, lit volume, over every partition.
#[test]
fn clipping_isosurfaces_and_lighting_composite_as_the_whole() {
    use tetray::integrate::surfaces::{ClipPlane, Isosurface, Lighting, Normals};
    let mesh = tetray::structured::default_dataset_with_size([14, 12, 10]);
    let whole = Scene::new(mesh.clone()).expect("scene");
    let bounds = mesh.bounds();
    let (lo, hi) = mesh.default_field().expect("a field").finite_range().expect("a range");
    let camera =
        Camera::orbit(&bounds, &Orbit { azimuth_deg: 35.0, elevation_deg: 30.0, ..Orbit::default() }).expect("camera");
    let mut settings = RenderSettings::new(camera, ImageSize { width: 40, height: 40 });
    let centre = bounds.center();
    let variants: [(&str, fn(&mut tetray::render::RenderOptions, [f64; 3], (f64, f64))); 4] = [
        ("smooth lighting and an isosurface", |o, _, (lo, hi)| {
            o.isosurfaces = vec![Isosurface { value: lo + 0.4 * (hi - lo), rgb: [0.9, 0.6, 0.2], opacity: 0.5 }];
            o.lighting = Some(Lighting::default());
            o.normals = Normals::Smooth;
        }),
        ("clip", |o, c, _| o.clip_planes = vec![ClipPlane { point: c, normal: [0.3, -1.0, 0.2] }]),
        ("isosurfaces", |o, _, (lo, hi)| {
            o.isosurfaces = vec![
                Isosurface { value: lo + 0.3 * (hi - lo), rgb: [0.9, 0.3, 0.1], opacity: 0.5 },
                Isosurface { value: lo + 0.7 * (hi - lo), rgb: [0.1, 0.5, 0.9], opacity: 0.3 },
            ];
            o.normals = Normals::Flat;
        }),
        ("everything", |o, c, (lo, hi)| {
            o.clip_planes = vec![ClipPlane { point: c, normal: [-1.0, 0.2, 0.1] }];
            o.isosurfaces = vec![Isosurface { value: 0.5 * (lo + hi), rgb: [0.8, 0.8, 0.2], opacity: 0.6 }];
            o.lighting = Some(Lighting::default());
            o.normals = Normals::Flat;
        }),
    ];
    let mut failures = Vec::new();
    let mut worst = 0.0f32;
    for (name, set) in variants {
        settings.options = Default::default();
        set(&mut settings.options, centre, (lo, hi));
        let single = whole.render(&settings, Default::default()).expect("render").image;
        // The variant changes the image (so that the test sees what it applies).
        let mut plain = settings.clone();
        plain.options = Default::default();
        let unchanged = whole.render(&plain, Default::default()).expect("render").image;
        assert!(max_error(&single, &unchanged) > 1e-2, "{name} does not change the image");
        for scheme in schemes() {
            for ranks in 1..=4 {
                let (image, _) = distributed(&mesh, ranks, scheme, &settings);
                let e = max_error(&image, &single);
                worst = worst.max(e);
                if e > TOLERANCE || e.is_nan() {
                    failures.push(format!("{name} {scheme:?} {ranks} ranks: max error {e:.3e}"));
                }
            }
        }
    }
    eprintln!("clipping, isosurfaces, lighting: max error {worst:.3e}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Radix-k rounds composite as direct send does: the single-process image within 1e-6, for 1 to 8 ranks
/// (one round, two, three; a prime of 5 and 7 ranks a round of its own), radix 2 and 4, exact and MIP,
/// over partitions that a ray enters many times; and the lists shrink as abutting runs merge.
#[test]
fn radix_k_rounds_composite_as_direct_send() {
    use tetray_dist::{render_with, Compositor};
    assert_eq!(tetray_dist::render::radix_k_rounds(8, 2), [2, 2, 2]);
    assert_eq!(tetray_dist::render::radix_k_rounds(8, 4), [4, 2]);
    assert_eq!(tetray_dist::render::radix_k_rounds(12, 4), [3, 4]);
    assert_eq!(tetray_dist::render::radix_k_rounds(7, 4), [7]);
    assert_eq!(tetray_dist::render::radix_k_rounds(1, 4), Vec::<usize>::new());
    let mesh = tetray::structured::default_dataset_with_size([14, 12, 10]);
    let whole = Scene::new(mesh.clone()).expect("scene");
    let camera = Camera::orbit(&mesh.bounds(), &Orbit { azimuth_deg: 25.0, elevation_deg: 35.0, ..Orbit::default() })
        .expect("camera");
    let mut failures = Vec::new();
    let mut worst = 0.0f32;
    for kind in [IntegratorKind::Exact, IntegratorKind::Mip] {
        let mut settings = RenderSettings::new(camera, ImageSize { width: 36, height: 30 });
        settings.options.integrator = kind;
        let single = whole.render(&settings, Default::default()).expect("render").image;
        for scheme in [Scheme::Striped { stripes: 3 }, Scheme::Random { seed: 5 }] {
            for ranks in 1..=8 {
                let owner = partition(&mesh, ranks, scheme);
                for radix in [2, 4] {
                    let results = InProcess::run(ranks, |comm| {
                        let scene =
                            Scene::new(extract(&mesh, &owner, comm.rank() as u32).expect("part")).expect("scene");
                        render_with(comm, &scene, &settings, Compositor::RadixK { radix }).expect("radix-k")
                    });
                    let image = results.iter().find_map(|(i, _)| i.clone()).expect("rank 0's image");
                    let e = max_error(&image, &single);
                    worst = worst.max(e);
                    if e > TOLERANCE || e.is_nan() {
                        failures.push(format!("{kind:?} {scheme:?} {ranks} ranks radix {radix}: max error {e:.3e}"));
                    }
                    // Abutting runs merged on the way: the final lists are shorter than direct send's.
                    if kind == IntegratorKind::Exact && ranks == 8 && matches!(scheme, Scheme::Striped { .. }) {
                        let direct = InProcess::run(ranks, |comm| {
                            let scene = Scene::new(extract(&mesh, &owner, comm.rank() as u32).unwrap()).unwrap();
                            tetray_dist::render(comm, &scene, &settings).unwrap().1
                        });
                        let many = |s: &[RankStats]| {
                            s.iter().map(|s| s.fragments_per_pixel[2..].iter().sum::<u64>()).sum::<u64>()
                        };
                        let radix_stats: Vec<RankStats> = results.into_iter().map(|(_, s)| s).collect();
                        assert!(
                            many(&radix_stats) < many(&direct),
                            "radix {radix}: {} pixels with 2+ fragments at the end, direct send {}",
                            many(&radix_stats),
                            many(&direct)
                        );
                    }
                }
            }
        }
    }
    eprintln!("radix-k: max error {worst:.3e}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn what_does_not_composite_is_refused() {
    let mesh = tetray::structured::default_dataset_with_size([6, 5, 4]);
    let camera = Camera::orbit(&mesh.bounds(), &Orbit::default()).expect("camera");
    let mut settings = RenderSettings::new(camera, ImageSize { width: 8, height: 8 });
    let scene = Scene::new(mesh).expect("scene");
    settings.options.integrator = IntegratorKind::Bunyk;
    let e = InProcess::run(1, |comm| tetray_dist::render(comm, &scene, &settings).err()).pop().flatten();
    assert!(matches!(e, Some(DistError::Integrator(IntegratorKind::Bunyk))), "{e:?}");
    settings.options.integrator = IntegratorKind::Exact;
    settings.options.early_termination = Some(0.99);
    let e = InProcess::run(2, |comm| tetray_dist::render(comm, &scene, &settings).err().map(|e| e.to_string()));
    assert_eq!(e[0].as_deref(), Some("distributed rendering does not apply early termination yet"));
}

#[test]
fn neighbouring_ranks_agree_on_where_a_ray_crosses_between_them() {
    // Where one rank's run ends and the next rank's begins (the ray crossing an interface face), both
    // ranks place the crossing by the engine's canonical formula of the face's points: the same distance
    // bit for bit, whatever the parts' numbering (renumbered here as `tetray render` renumbers them), so
    // runs never overlap and sorting by where they start is the ray's order.
    let mesh = tetray::structured::default_dataset_with_size([14, 12, 10]);
    let camera = Camera::orbit(&mesh.bounds(), &Orbit { azimuth_deg: 35.0, elevation_deg: 25.0, ..Orbit::default() })
        .expect("camera");
    for ranks in [2, 3] {
        let owner = partition(&mesh, ranks, Scheme::Striped { stripes: 3 });
        let mut settings = RenderSettings::new(camera, ImageSize { width: 40, height: 40 });
        let whole = Scene::new(mesh.clone()).expect("scene");
        let (_, mapping) = whole.mapping(&settings).expect("mapping");
        settings.range = Some((mapping.lo, mapping.hi));
        settings.unit_distance = Some(mapping.unit_distance);
        let per_rank: Vec<_> = (0..ranks as u32)
            .map(|r| {
                let part = extract(&mesh, &owner, r).expect("part");
                let scene = Scene::prepare(part, true, None).expect("scene").0;
                tetray_dist::fragment::render_fragments(&scene, &settings).expect("fragments")
            })
            .collect();
        let scale = mesh.bounds().diagonal();
        let (mut equal, mut crossings, mut worst) = (0, 0, 0.0f64);
        for p in 0..1600 {
            let mut all: Vec<(f64, f64)> =
                per_rank.iter().flat_map(|f| f.of_pixel(p).iter().map(|x| (x.t_in, x.t_out))).collect();
            all.sort_by(|a, b| a.0.total_cmp(&b.0));
            for w in all.windows(2) {
                // Runs in start order never overlap by more than rounding.
                assert!(w[1].0 >= w[0].1 - 1e-12 * scale, "pixel {p}: runs {:?} and {:?} overlap", w[0], w[1]);
                let gap = (w[1].0 - w[0].1).abs();
                if gap < 1e-9 * scale {
                    crossings += 1;
                    equal += (w[1].0.to_bits() == w[0].1.to_bits()) as usize;
                    worst = worst.max(gap / scale);
                }
            }
        }
        eprintln!(
            "{ranks} ranks: {crossings} crossings between ranks, {equal} bit for bit equal, worst gap {worst:.3e} \
             of the diagonal"
        );
        assert!(crossings > 100);
        assert_eq!(
            equal, crossings,
            "{ranks} ranks: crossings between ranks placed differently (worst gap {worst:.3e})"
        );
    }
}
