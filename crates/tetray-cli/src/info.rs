//! `tetray info`: what a mesh holds, before rendering it.

use crate::render::load_mesh;
use crate::CliError;
use clap::Args;
use std::path::PathBuf;
use tetray::{Association, Scene};

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// Mesh file (without one, the built-in default dataset).
    pub mesh: Option<PathBuf>,
    /// PLOT3D solution (Q) file to go with a PLOT3D grid.
    #[arg(long, value_name = "FILE")]
    pub q: Option<PathBuf>,
}

pub fn run(args: &InfoArgs) -> Result<(), CliError> {
    let (mesh, name, read_time) = load_mesh(args.mesh.as_deref(), args.q.as_deref())?;
    let scene = Scene::new(mesh).map_err(|e| crate::fail(format!("{name}: {e}")))?;
    let mesh = &scene.mesh;
    let b = mesh.bounds();
    println!("{name}");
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
        match f.finite_range() {
            Some((lo, hi)) => println!(
                "    {:<24} {kind:<5} [{lo}, {hi}]{}",
                f.name,
                if nan > 0 { format!(" ({nan} NaN)") } else { String::new() }
            ),
            None => println!("    {:<24} {kind:<5} no finite values", f.name),
        }
    }
    println!(
        "  engine memory   {:.1} B/tet ({:.1} MB) plus per frame about 24 B/point and 16 B per pixel entry",
        scene.bytes_per_tet(),
        (mesh.memory_bytes() + scene.topology.memory_bytes()) as f64 / 1048576.0
    );
    println!("  read {:.3} s, connectivity {:.3} s", read_time.as_secs_f64(), scene.connectivity_time.as_secs_f64());
    Ok(())
}
