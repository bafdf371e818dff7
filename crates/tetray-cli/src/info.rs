//! `tetray info`: what a mesh holds, before rendering it.

use crate::CliError;
use clap::Args;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tetray::camera::{Camera, Orbit};
use tetray::frame::{Frame, ImageSize};
use tetray::{Association, Mesh, Scene};

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// Mesh file, or example:NAME for a dataset of `tetray fetch --list` (without one, the built-in default
    /// dataset).
    pub mesh: Option<PathBuf>,
    /// PLOT3D solution (Q) file to go with a PLOT3D grid.
    #[arg(long, value_name = "FILE")]
    pub q: Option<PathBuf>,
}

/// The image size the per-frame memory estimate is made for (the default of `tetray render`).
const ESTIMATE_SIZE: ImageSize = ImageSize { width: 512, height: 512 };

/// Reads the mesh (or builds the default one) with the reader's report.
fn load(mesh: Option<&Path>, q: Option<&Path>) -> Result<(Mesh, String, tetray_io::ReadReport, Duration), CliError> {
    let start = Instant::now();
    match mesh {
        None => {
            if q.is_some() {
                return Err(crate::fail("--q needs a PLOT3D grid file as the mesh"));
            }
            let mesh = tetray::structured::default_dataset();
            let report = tetray_io::ReadReport {
                cell_counts: vec![("hexahedron (structured, 5 tets each)".to_string(), mesh.tets().len() / 5)],
                ..Default::default()
            };
            Ok((mesh, "default dataset".to_string(), report, start.elapsed()))
        }
        Some(path) => {
            let options = tetray_io::ReadOptions { q_file: q.map(Path::to_path_buf) };
            let (mesh, report) = tetray_io::read_with_report(path, &options)?;
            Ok((mesh, path.display().to_string(), report, start.elapsed()))
        }
    }
}

fn mb(bytes: usize) -> f64 {
    bytes as f64 / 1048576.0
}

pub fn run(args: &InfoArgs) -> Result<(), CliError> {
    let (mesh, name, report, read_time) = load(args.mesh.as_deref(), args.q.as_deref())?;
    let scene = Scene::new(mesh).map_err(|e| crate::fail(format!("{name}: {e}")))?;
    let mesh = &scene.mesh;
    let b = mesh.bounds();
    println!("{name}");
    if let Some(format) = report.format {
        println!("  format          {}", format.name());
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
    println!("  pieces          {}", scene.topology.connected_pieces());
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
