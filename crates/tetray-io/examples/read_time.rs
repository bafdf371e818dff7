//! Times one read of a mesh file, for `bench/read.py`: `tetray_io::read_with_report` (the file's bytes,
//! decoding, the split into tetrahedra and the engine's mesh validation: everything `tetray render`
//! counts as `read_s`), then prints one JSON line with the time, the mesh's size and the process's peak
//! RSS. One read per process, so that the peak is this read's alone.
//!
//! ```sh
//! cargo run --release -p tetray-io --example read_time -- mesh.vtu
//! ```

use std::time::Instant;

fn main() {
    let Some(path) = std::env::args_os().nth(1) else {
        eprintln!("usage: read_time MESH");
        std::process::exit(2);
    };
    let rss_before = tetray::memory::peak_rss_bytes().unwrap_or(0);
    let start = Instant::now();
    let result = tetray_io::read_with_report(path.as_ref(), &tetray_io::ReadOptions::default());
    let read_s = start.elapsed().as_secs_f64();
    let (mesh, _) = match result {
        Ok(read) => read,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    };
    let peak = tetray::memory::peak_rss_bytes().unwrap_or(0);
    println!(
        "{{\"read_s\": {read_s}, \"points\": {}, \"tets\": {}, \"fields\": {}, \"threads\": {}, \"rss_before_bytes\": {rss_before}, \"peak_rss_bytes\": {peak}}}",
        mesh.points().len(),
        mesh.tets().len(),
        mesh.fields().len(),
        std::thread::available_parallelism().map_or(1, |n| n.get()),
    );
}
