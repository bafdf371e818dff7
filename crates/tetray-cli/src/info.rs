//! `tetray info`: what a mesh holds, before rendering it; for a series (a `.pvd`, numbered files, a
//! PLOT3D grid with several Q files, a Gmsh file with several time steps) or a mesh in pieces (`.pvtu`,
//! `.vtm`, PLOT3D zones), its steps, pieces and blocks, and what the first and last steps share.

use crate::CliError;
use clap::Args;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};
use tetray::camera::{Camera, Orbit};
use tetray::frame::{Frame, ImageSize};
use tetray::{Association, Mesh, Scene};
use tetray_io::series::{Series, SeriesKind, SeriesOptions, StepInfo};

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// Mesh file, or example:NAME for a dataset of `tetray fetch --list` (without one, the built-in default
    /// dataset). Also a series or a mesh in pieces: a .pvd, .pvtu or .vtm file, or numbered files as a
    /// quoted glob ('run_*.vtu') or printf pattern ('flow.%04d.vtk').
    pub mesh: Option<PathBuf>,
    /// PLOT3D solution (Q) file to go with a PLOT3D grid, or a quoted pattern of Q files ('flow_*.q'),
    /// one time step each.
    #[arg(long, value_name = "FILE")]
    pub q: Option<PathBuf>,
    /// Only this piece of each step (0-based): a .pvtu piece, a .vtm block, a .pvd part, a PLOT3D zone.
    #[arg(long, value_name = "K")]
    pub piece: Option<usize>,
    /// The step to describe in full (0-based; default: the first).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub step: usize,
}

/// How many steps are listed one by one at each end of a long series.
const LISTED_STEPS: usize = 4;

/// The image size the per-frame memory estimate is made for (the default of `tetray render`).
const ESTIMATE_SIZE: ImageSize = ImageSize { width: 512, height: 512 };

/// Reads the mesh (or builds the default one) with the reader's report; for a file or a series, also
/// the series it was read from.
fn load(args: &InfoArgs) -> Result<(Mesh, String, tetray_io::ReadReport, Duration, Option<Series>), CliError> {
    let start = Instant::now();
    match args.mesh.as_deref() {
        None => {
            if args.q.is_some() {
                return Err(crate::fail("--q needs a PLOT3D grid file as the mesh"));
            }
            if args.piece.is_some() || args.step > 0 {
                return Err(crate::fail("--piece and --step need a mesh file or series"));
            }
            let mesh = tetray::structured::default_dataset();
            let report = tetray_io::ReadReport {
                cell_counts: vec![("hexahedron (structured, 5 tets each)".to_string(), mesh.tets().len() / 5)],
                ..Default::default()
            };
            Ok((mesh, "default dataset".to_string(), report, start.elapsed(), None))
        }
        Some(path) => {
            let options = SeriesOptions { piece: args.piece, q_file: args.q.clone() };
            let series = Series::open(path, &options)?;
            if args.step >= series.steps().len() {
                let n = series.steps().len();
                return Err(crate::fail(format!(
                    "{}: --step {} is out of range: the series has {n} step{} (0 to {})",
                    path.display(),
                    args.step,
                    if n == 1 { "" } else { "s" },
                    n - 1
                )));
            }
            let (mesh, report) = series.read_step(args.step, &AtomicBool::new(false))?;
            Ok((mesh, path.display().to_string(), report, start.elapsed(), Some(series)))
        }
    }
}

fn step_line(step: &StepInfo, kind: SeriesKind) -> String {
    let time = match step.time {
        Some(t) if !step.label.starts_with("time ") => format!("time {t}, "),
        _ => String::new(),
    };
    let files = match (step.files.as_slice(), kind) {
        ([one], _) => one.display().to_string(),
        ([grid, q], SeriesKind::Plot3d) => format!("{} with {}", grid.display(), q.display()),
        (many, _) => format!("{} pieces", many.len()),
    };
    format!("{:>5}  {}{} ({files})", step.index, time, step.label)
}

/// The series part of the report: steps, pieces, blocks, and what the first and last steps share.
fn describe_series(series: &Series, shown: &Mesh, shown_step: usize) -> Result<(), CliError> {
    let steps = series.steps();
    println!("  series          {}", series.kind().name());
    let times: Vec<f64> = steps.iter().filter_map(|s| s.time).collect();
    let span = match (times.first(), times.last()) {
        (Some(first), Some(last)) if times.len() == steps.len() => format!(", times {first} to {last}"),
        _ => String::new(),
    };
    println!("  steps           {}{span}", steps.len());
    if steps.len() > 1 {
        let listed = |s: &StepInfo| println!("    {}", step_line(s, series.kind()));
        if steps.len() <= 2 * LISTED_STEPS {
            steps.iter().for_each(listed);
        } else {
            steps[..LISTED_STEPS].iter().for_each(listed);
            println!("    ... {} more", steps.len() - 2 * LISTED_STEPS);
            steps[steps.len() - LISTED_STEPS..].iter().for_each(listed);
        }
    }
    let pieces = series.pieces();
    if pieces > 1 {
        println!("  parts           {pieces} per step (pieces, blocks or zones), merged into one mesh, welded where they share points");
    }
    if !series.blocks().is_empty() && pieces > 1 {
        println!("  blocks");
        for (k, block) in series.blocks().iter().enumerate() {
            let name = if block.name.is_empty() { String::new() } else { format!("{}  ", block.name) };
            println!("    {k:>3}  {name}{}", block.file.display());
        }
    }
    if steps.len() > 1 {
        // Only the first and the last step are compared: reading every step could take long.
        let other = if shown_step == steps.len() - 1 { 0 } else { steps.len() - 1 };
        let (mesh, _) = series.read_step(other, &AtomicBool::new(false))?;
        let geometry = if tetray_io::same_geometry(shown, &mesh) {
            "the same points and cells (a render reuses Prep I)"
        } else {
            "different points or cells"
        };
        let names = |m: &Mesh| m.fields().iter().map(|f| f.name.clone()).collect::<Vec<_>>();
        let (a, b) = (names(shown), names(&mesh));
        let fields = if a == b {
            "the same fields".to_string()
        } else {
            let only = |x: &[String], y: &[String]| x.iter().filter(|n| !y.contains(n)).cloned().collect::<Vec<_>>();
            format!(
                "fields only in step {shown_step}: [{}], only in step {other}: [{}]",
                only(&a, &b).join(", "),
                only(&b, &a).join(", ")
            )
        };
        println!("  shared          steps {shown_step} and {other}: {geometry}; {fields}");
    }
    Ok(())
}

fn mb(bytes: usize) -> f64 {
    bytes as f64 / 1048576.0
}

pub fn run(args: &InfoArgs) -> Result<(), CliError> {
    let (mesh, name, report, read_time, series) = load(args)?;
    let scene = Scene::new(mesh).map_err(|e| crate::fail(format!("{name}: {e}")))?;
    let mesh = &scene.mesh;
    let b = mesh.bounds();
    println!("{name}");
    if let Some(format) = report.format {
        println!("  format          {}", format.name());
    }
    if let Some(series) = series.as_ref().filter(|s| s.steps().len() > 1 || s.pieces() > 1) {
        describe_series(series, mesh, args.step)?;
        if series.steps().len() > 1 {
            println!("  step {}", series.steps()[args.step].label);
        }
    }
    if !report.cell_counts.is_empty() {
        let cells: Vec<String> = report.cell_counts.iter().map(|(t, n)| format!("{t}: {n}")).collect();
        println!("  cells in file   {}", cells.join(", "));
    }
    println!("  points          {}", mesh.points().len());
    println!("  tetrahedra      {}", mesh.tets().len());
    println!(
        "  bounds          x [{}, {}]  y [{}, {}]  z [{}, {}]",
        b.min[0], b.max[0], b.min[1], b.max[1], b.min[2], b.max[2]
    );
    println!("  boundary faces  {}", scene.topology.boundary_faces().len());
    let overlap = if scene.topology.pieces_may_overlap() {
        " (their bounding boxes overlap: each ray's segments are merged by depth)"
    } else {
        ""
    };
    println!("  pieces          {}{overlap}", scene.topology.connected_pieces());
    let (mut flat, mut inverted) = (0usize, 0usize);
    for c in 0..mesh.tets().len() {
        let v = mesh.signed_volume6(c);
        if v == 0.0 {
            flat += 1;
        } else if v < 0.0 {
            inverted += 1;
        }
    }
    println!("  zero-volume     {flat}");
    println!("  negatively oriented {inverted} (orientation does not matter to the renderer)");
    let mut sorted: Vec<[u64; 3]> = mesh.points().iter().map(|p| p.map(f64::to_bits)).collect();
    sorted.sort_unstable();
    let duplicates = sorted.windows(2).filter(|w| w[0] == w[1]).count();
    println!("  duplicated points {duplicates}");
    println!("  fields");
    for f in mesh.fields() {
        let kind = if f.association == Association::Point { "point" } else { "cell" };
        let nan = f.values.iter().filter(|v| v.is_nan()).count();
        let nan = if nan > 0 { format!(" ({nan} NaN, rendered transparent)") } else { String::new() };
        match f.finite_range() {
            Some((lo, hi)) => println!("    {:<24} {kind:<5} [{lo}, {hi}]{nan}", f.name),
            None => println!("    {:<24} {kind:<5} no finite values{nan}", f.name),
        }
    }
    let dropped = scene.dropped_cells_warning();
    if !report.warnings.is_empty() || dropped.is_some() {
        println!("  notes");
        for w in report.warnings.iter().chain(&dropped) {
            println!("    {w}");
        }
    }
    // Memory: what the engine holds for the mesh, and what one frame adds, measured by running Prep II for
    // the default view at the default size (the entry lists depend on the view).
    let (mesh_bytes, topology_bytes) = (mesh.memory_bytes(), scene.topology.memory_bytes());
    println!(
        "  engine memory   mesh {:.1} MB + topology {:.1} MB = {:.1} MB ({:.1} B/tet)",
        mb(mesh_bytes),
        mb(topology_bytes),
        mb(mesh_bytes + topology_bytes),
        scene.bytes_per_tet()
    );
    match Camera::orbit(&b, &Orbit::default()) {
        Ok(camera) => {
            let frame = Frame::new(mesh, &scene.topology, &camera, ESTIMATE_SIZE);
            let pixels = (ESTIMATE_SIZE.width * ESTIMATE_SIZE.height) as usize;
            let image = pixels * std::mem::size_of::<[f32; 4]>();
            let frame_bytes = frame.memory_bytes();
            println!(
                "  per frame       {:.1} MB at {}x{} in the default view: view-space points {:.1} MB (24 B/point), \
                 entry lists {:.1} MB ({} entries, 16 B each, and 4 B/pixel of offsets), float image {:.1} MB \
                 (16 B/pixel)",
                mb(frame_bytes + image),
                ESTIMATE_SIZE.width,
                ESTIMATE_SIZE.height,
                mb(mesh.points().len() * 24),
                mb(frame_bytes.saturating_sub(mesh.points().len() * 24)),
                frame.entry_count(),
                mb(image),
            );
        }
        Err(e) => println!("  per frame       (no default view: {e})"),
    }
    println!("  read {:.3} s, connectivity {:.3} s", read_time.as_secs_f64(), scene.connectivity_time.as_secs_f64());
    Ok(())
}
