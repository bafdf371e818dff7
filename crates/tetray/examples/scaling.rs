//! Scaling: Prep I, engine memory and a full frame on large generated meshes.
//!
//! ```sh
//! cargo run --release -p tetray --example scaling -- 1M 10M            # both kinds, 1024x1024
//! cargo run --release -p tetray --example scaling -- 100M --kind random --size 512 --json out.json
//! ```
//!
//! Two kinds of mesh are generated in memory, at the sizes (target tet counts) given:
//!
//! * `structured`: the built-in default dataset (a warped, twisted half annulus split 5 tets per hexahedron,
//!   [`tetray::structured::default_dataset_with_size`]) at a resolution that gives about N tets. Its vertex
//!   and cell numbering follow the grid, so neighbours are close in memory.
//! * `random`: a jittered grid in the unit cube split the same way, then with its cells shuffled and its
//!   vertices renumbered by a random permutation: the same kind of topology as a Delaunay mesh of jittered
//!   points, without any locality in the numbering (the worst case for caches).
//!
//! For each case it prints the memory estimate first and refuses, politely, when the estimate exceeds
//! `MemAvailable` in /proc/meminfo. Each case runs in its own child process so that its peak RSS is its own.
//! Reported: generation time, Prep I (`Scene::new`: face connectivity), engine bytes per tet
//! (`Scene::bytes_per_tet`), peak RSS, and one frame (default orbit camera, default transfer function, exact
//! integrator): Prep II, ray casting, cell steps and cell steps per second per thread.

use rayon::prelude::*;
use std::process::{Command, ExitCode};
use std::time::Instant;
use tetray::camera::{Camera, Orbit};
use tetray::frame::ImageSize;
use tetray::mesh::{Field, Mesh};
use tetray::{RenderSettings, Scene};

/// Bytes per tet at Prep I's peak: the mesh (16 B of cell indices plus about 0.2 points per tet at 24 B and
/// 8 B per field), Prep I's 4 face records of 12 B per tet with 12 B per point of bucket counts and starts,
/// and the 16 B/tet neighbour table: about 90. Measured at 99.5 M random tets: 8.84 GB, 89 B/tet; the
/// `of est.` column shows how close.
const ESTIMATE_BYTES_PER_TET: f64 = 100.0;
/// Fixed part of the estimate: the binary, the thread pool, the frame and the image.
const ESTIMATE_FIXED_BYTES: f64 = 100.0 * 1048576.0;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Structured,
    Random,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Structured => "structured",
            Kind::Random => "random",
        }
    }
    fn parse(s: &str) -> Option<Kind> {
        match s {
            "structured" => Some(Kind::Structured),
            "random" => Some(Kind::Random),
            _ => None,
        }
    }
}

struct Options {
    sizes: Vec<u64>,
    kinds: Vec<Kind>,
    image: u32,
    json: Option<String>,
    child: bool,
}

const USAGE: &str = "usage: scaling SIZE... [--kind structured|random|both] [--size PIXELS] [--json FILE]
  SIZE: target tetrahedra, e.g. 1M, 10M, 100M, 250k, 2000000 (default: 1M 10M)";

/// `1M` -> 1 000 000, `2.5k` -> 2 500, `100000` -> 100 000.
fn parse_count(s: &str) -> Option<u64> {
    let (num, mult) = match s.chars().last()? {
        'k' | 'K' => (&s[..s.len() - 1], 1e3),
        'm' | 'M' => (&s[..s.len() - 1], 1e6),
        'g' | 'G' => (&s[..s.len() - 1], 1e9),
        _ => (s, 1.0),
    };
    let v: f64 = num.parse().ok()?;
    (v.is_finite() && v * mult >= 5.0).then(|| (v * mult).round() as u64)
}

fn parse_args() -> Result<Options, String> {
    let mut o = Options {
        sizes: Vec::new(),
        kinds: vec![Kind::Structured, Kind::Random],
        image: 1024,
        json: None,
        child: false,
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "-h" | "--help" => return Err(USAGE.to_string()),
            "--kind" => {
                let k = args.next().ok_or("--kind needs a value")?;
                o.kinds = match k.as_str() {
                    "both" => vec![Kind::Structured, Kind::Random],
                    other => vec![Kind::parse(other).ok_or(format!("unknown kind '{other}'\n{USAGE}"))?],
                };
            }
            "--size" => {
                let v = args.next().ok_or("--size needs a value")?;
                o.image =
                    v.parse().ok().filter(|&n: &u32| (1..=16384).contains(&n)).ok_or(format!("bad --size {v}"))?;
            }
            "--json" => o.json = Some(args.next().ok_or("--json needs a file")?),
            "--child" => o.child = true,
            s => o.sizes.push(parse_count(s).ok_or(format!("'{s}' is not a tet count\n{USAGE}"))?),
        }
    }
    if o.sizes.is_empty() {
        o.sizes = vec![1_000_000, 10_000_000];
    }
    Ok(o)
}

/// `MemAvailable` from /proc/meminfo, in bytes.
fn mem_available() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    Some(line.split_whitespace().nth(1)?.parse::<u64>().ok()? * 1024)
}

fn gb(b: f64) -> f64 {
    b / 1073741824.0
}

/// SplitMix64: a counter-based generator, so points can be jittered in parallel and reproducibly.
fn splitmix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}
fn unit(x: u64) -> f64 {
    (x >> 11) as f64 / (1u64 << 53) as f64
}

/// Fisher-Yates with SplitMix64.
fn shuffle<T>(v: &mut [T], seed: u64) {
    let mut state = seed;
    for i in (1..v.len()).rev() {
        state = splitmix(state);
        let j = (((state >> 32) * (i as u64 + 1)) >> 32) as usize; // in [0, i], for i < 2^32
        v.swap(i, j);
    }
}

/// Grid dimensions (points per direction) with about `tets` tetrahedra at 5 per hexahedron, in the
/// proportions `aspect`.
fn dims_for(tets: u64, aspect: [f64; 3]) -> [usize; 3] {
    let hexes = tets as f64 / 5.0;
    let s = (hexes / (aspect[0] * aspect[1] * aspect[2])).cbrt();
    aspect.map(|a| ((a * s).round() as usize).max(1) + 1)
}

fn structured_mesh(tets: u64) -> Mesh {
    // The default dataset's proportions (44 x 36 x 28 points).
    tetray::structured::default_dataset_with_size(dims_for(tets, [43.0, 35.0, 27.0]))
}

fn random_mesh(tets: u64) -> Mesh {
    let dims = dims_for(tets, [1.0, 1.0, 1.0]);
    let [ni, nj, nk] = dims;
    let h = [0, 1, 2].map(|d| 1.0 / (dims[d] - 1) as f64);
    // Jitter interior points by up to 0.15 of the spacing: no cell folds over, but no two cells are alike.
    let points: Vec<[f64; 3]> = (0..ni * nj * nk)
        .into_par_iter()
        .map(|n| {
            let ijk = [n % ni, (n / ni) % nj, n / (ni * nj)];
            let mut p = [0, 1, 2].map(|d| ijk[d] as f64 * h[d]);
            for d in 0..3 {
                if ijk[d] > 0 && ijk[d] + 1 < dims[d] {
                    p[d] += 0.3 * h[d] * (unit(splitmix(3 * n as u64 + d as u64)) - 0.5);
                }
            }
            p
        })
        .collect();
    let mut cells = tetray::structured::structured_tets(dims, |_, _, _| true);
    shuffle(&mut cells, 0x5EED_CE11);
    let mut perm: Vec<u32> = (0..points.len() as u32).collect();
    shuffle(&mut perm, 0x5EED_0001);
    cells.par_iter_mut().for_each(|t| *t = t.map(|v| perm[v as usize]));
    let mut renumbered = vec![[0.0; 3]; points.len()];
    for (old, p) in points.into_iter().enumerate() {
        renumbered[perm[old] as usize] = p;
    }
    drop(perm);
    // A smooth field with some structure: waves and two blobs.
    let density: Vec<f64> = renumbered
        .par_iter()
        .map(|p| {
            let blob = |c: [f64; 3], w: f64| {
                (-((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)) / (w * w)).exp()
            };
            0.35 + 0.25 * (9.0 * p[0]).sin() * (7.0 * p[1] + 3.0 * p[2]).cos()
                + 0.6 * blob([0.3, 0.6, 0.4], 0.2)
                + 0.4 * blob([0.75, 0.3, 0.7], 0.15)
        })
        .collect();
    Mesh::new(renumbered, cells)
        .and_then(|m| m.with_field(Field::point("density", density)))
        .expect("the generated mesh is valid by construction")
}

fn run_child(kind: Kind, target: u64, image: u32) -> Result<String, Box<dyn std::error::Error>> {
    let start = Instant::now();
    let mesh = match kind {
        Kind::Structured => structured_mesh(target),
        Kind::Random => random_mesh(target),
    };
    let generate = start.elapsed();
    let (tets, points) = (mesh.tets().len(), mesh.points().len());
    eprintln!(
        "  {} {}: generated {tets} tets, {points} points in {:.2} s",
        kind.name(),
        target,
        generate.as_secs_f64()
    );
    // Prep I, with the spatial reordering unless TETRAY_NO_REORDER is set.
    let (scene, reorder_s) = if std::env::var_os("TETRAY_NO_REORDER").is_some() {
        (Scene::new(mesh)?, 0.0)
    } else {
        let (scene, reordering) = Scene::new_reordered(mesh)?;
        (scene, reordering.time.as_secs_f64())
    };
    eprintln!("  Prep I: reorder {reorder_s:.2} s, connectivity {:.2} s", scene.connectivity_time.as_secs_f64());
    let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit::default())?;
    let mut settings = RenderSettings::new(camera, ImageSize { width: image, height: image });
    settings.field = Some("density".to_string());
    let rendered = scene.render(&settings, Default::default())?;
    let s = &rendered.stats;
    let threads = rayon::current_num_threads();
    let rc = s.ray_casting.as_secs_f64();
    let steps_per_core = s.rays.cell_steps as f64 / rc.max(1e-9) / threads as f64;
    let peak = tetray::memory::peak_rss_bytes().unwrap_or(0);
    Ok(format!(
        "{{\"kind\": \"{}\", \"target_tets\": {target}, \"tets\": {tets}, \"points\": {points}, \"image\": {image}, \"generate_s\": {}, \"reorder_s\": {reorder_s}, \"prep1_s\": {}, \"bytes_per_tet\": {}, \"mesh_bytes\": {}, \"topology_bytes\": {}, \"boundary_faces\": {}, \"prep2_s\": {}, \"ray_casting_s\": {rc}, \"active_pixels\": {}, \"cell_steps\": {}, \"failed_rays\": {}, \"steps_per_second_per_core\": {steps_per_core}, \"threads\": {threads}, \"frame_bytes\": {}, \"peak_rss_bytes\": {peak}}}",
        kind.name(),
        generate.as_secs_f64(),
        reorder_s + scene.connectivity_time.as_secs_f64(),
        scene.bytes_per_tet(),
        scene.mesh.memory_bytes(),
        scene.topology.memory_bytes(),
        scene.topology.boundary_faces().len(),
        s.prep2.as_secs_f64(),
        s.rays.active_pixels,
        s.rays.cell_steps,
        s.rays.failed_rays,
        s.frame_bytes,
    ))
}

/// Pulls a number out of the flat JSON object the child prints.
fn field(json: &str, key: &str) -> f64 {
    let pat = format!("\"{key}\": ");
    json.find(&pat)
        .and_then(|i| {
            let rest = &json[i + pat.len()..];
            let end = rest.find([',', '}']).unwrap_or(rest.len());
            rest[..end].trim().parse().ok()
        })
        .unwrap_or(f64::NAN)
}

fn main() -> ExitCode {
    let opts = match parse_args() {
        Ok(o) => o,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    if opts.child {
        let (kind, target) = (opts.kinds[0], opts.sizes[0]);
        return match run_child(kind, target, opts.image) {
            Ok(json) => {
                println!("RESULT {json}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("{} {target}: {e}", kind.name());
                ExitCode::FAILURE
            }
        };
    }

    let exe = std::env::current_exe().expect("the path of this program");
    let threads = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    println!("tetray scaling: {}x{} frames, exact integrator, {threads} threads", opts.image, opts.image);
    let mut rows = Vec::new();
    for &target in &opts.sizes {
        for &kind in &opts.kinds {
            let estimate = ESTIMATE_BYTES_PER_TET * target as f64 + ESTIMATE_FIXED_BYTES;
            let available = mem_available();
            println!(
                "{} {target} tets: needs about {:.1} GB ({ESTIMATE_BYTES_PER_TET:.0} B/tet at Prep I's peak){}",
                kind.name(),
                gb(estimate),
                available.map(|a| format!(", {:.1} GB available", gb(a as f64))).unwrap_or_default()
            );
            if let Some(a) = available {
                if estimate > a as f64 {
                    println!(
                        "  skipped: this machine has {:.1} GB available and the case needs about {:.1} GB; \
                         free some memory or try a smaller size",
                        gb(a as f64),
                        gb(estimate)
                    );
                    rows.push(format!(
                        "{{\"kind\": \"{}\", \"target_tets\": {target}, \"skipped\": \"needs about {:.1} GB, {:.1} GB available\"}}",
                        kind.name(),
                        gb(estimate),
                        gb(a as f64)
                    ));
                    continue;
                }
            }
            let out = Command::new(&exe)
                .args(["--child", "--kind", kind.name(), "--size", &opts.image.to_string(), &target.to_string()])
                .stderr(std::process::Stdio::inherit())
                .output();
            let json = match out {
                Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout)
                    .lines()
                    .find_map(|l| l.strip_prefix("RESULT ").map(str::to_string)),
                Ok(o) => {
                    println!("  failed: {}", o.status);
                    None
                }
                Err(e) => {
                    println!("  could not start {}: {e}", exe.display());
                    None
                }
            };
            let Some(json) = json else { continue };
            let json = json.trim_end_matches('}').to_string() + &format!(", \"estimate_bytes\": {estimate}}}");
            println!(
                "  {:>11.0} tets  gen {:>6.2} s  Prep I {:>6.2} s  {:>5.1} B/tet  peak RSS {:>7.0} MB ({:.2} of est.)  \
                 Prep II {:>6.3} s  R.C. {:>7.3} s  {:>11.0} steps  {:>5.2} Msteps/s/core  failed {}",
                field(&json, "tets"),
                field(&json, "generate_s"),
                field(&json, "prep1_s"),
                field(&json, "bytes_per_tet"),
                field(&json, "peak_rss_bytes") / 1048576.0,
                field(&json, "peak_rss_bytes") / estimate,
                field(&json, "prep2_s"),
                field(&json, "ray_casting_s"),
                field(&json, "cell_steps"),
                field(&json, "steps_per_second_per_core") / 1e6,
                field(&json, "failed_rays"),
            );
            rows.push(json);
        }
    }
    if let Some(path) = &opts.json {
        let text = format!("[\n  {}\n]\n", rows.join(",\n  "));
        if let Err(e) = std::fs::write(path, text) {
            eprintln!("cannot write {path}: {e}");
            return ExitCode::FAILURE;
        }
        println!("wrote {path}");
    }
    ExitCode::SUCCESS
}
