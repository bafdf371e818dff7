//! Compositing traffic of distributed frames: for a mesh cut along a space-filling curve into N parts
//! (N = 1, 2, 4, ... up to 64, the ranks as threads of this process), the fragments per active pixel and
//! the bytes each rank sends, measured at a given image size; then a model for 64 to 4096 ranks at that
//! size: fragments per active pixel fitted as `a N^b` over the measured N, bytes per rank
//! `pixels x fpp x 48 B / N`, and exchange time at an assumed injection bandwidth. Radix-k (groups of 4)
//! is measured beside direct send (bytes per rank), and both counts of messages per rank are given.
//!
//! `cargo run --release -p tetray-dist --example traffic -- [MESH [Q]] [--size WxH] [--bandwidth GB/s]`
//! (the default dataset without a mesh). bench/dist.sh runs it on the NASA grids.

use tetray::camera::{Camera, Orbit};
use tetray::frame::ImageSize;
use tetray::{RenderSettings, Scene};
use tetray_dist::comm::{Communicator, InProcess};
use tetray_dist::fragment::FRAGMENT_BYTES;
use tetray_dist::partition::{extract, partition, Scheme};
use tetray_dist::render::radix_k_rounds;
use tetray_dist::Compositor;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut paths = Vec::new();
    let (mut size, mut bandwidth) = ((1920u32, 1080u32), 10.0f64);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--size" => {
                let v = it.next().expect("--size WxH");
                let (w, h) = v.split_once('x').expect("--size WxH");
                size = (w.parse().expect("width"), h.parse().expect("height"));
            }
            "--bandwidth" => bandwidth = it.next().expect("--bandwidth GB/s").parse().expect("a number"),
            p => paths.push(std::path::PathBuf::from(p)),
        }
    }
    let mesh = match paths.as_slice() {
        [] => tetray::structured::default_dataset(),
        [mesh, rest @ ..] => {
            let options = tetray_io::ReadOptions { q_file: rest.first().cloned() };
            tetray_io::read(mesh, &options).unwrap_or_else(|e| panic!("{e}"))
        }
    };
    let camera = Camera::orbit(&mesh.bounds(), &Orbit::default()).expect("camera");
    let settings = RenderSettings::new(camera, ImageSize { width: size.0, height: size.1 });
    println!("{} tets, {}x{} image, space-filling-curve partitions", mesh.tets().len(), size.0, size.1);
    println!(
        "{:>6} {:>12} {:>10} {:>14} {:>12} {:>18} {:>14}",
        "ranks", "active px", "frag/px", "bytes/rank", "frame s", "radix-4 bytes/rank", "msgs direct/r4"
    );
    let mut fits = Vec::new();
    for ranks in [1usize, 2, 4, 8, 16, 32, 64] {
        let owner = partition(&mesh, ranks, Scheme::SpaceFillingCurve);
        let run = |compositor| {
            InProcess::run(ranks, |comm| {
                let scene = Scene::new(extract(&mesh, &owner, comm.rank() as u32).expect("part")).expect("scene");
                tetray_dist::render_with(comm, &scene, &settings, compositor).expect("render").1
            })
        };
        let start = std::time::Instant::now();
        let stats = run(Compositor::DirectSend);
        let seconds = start.elapsed().as_secs_f64();
        let radix = run(Compositor::RadixK { radix: 4 });
        let active: u64 = stats.iter().map(|s| s.fragments_per_pixel.iter().skip(1).sum::<u64>()).sum();
        let fragments: usize = stats.iter().map(|s| s.fragments).sum();
        let fpp = fragments as f64 / active.max(1) as f64;
        let per_rank =
            |s: &[tetray_dist::RankStats]| s.iter().map(|s| s.bytes_sent).sum::<usize>() as f64 / ranks as f64;
        let (bytes, radix_bytes) = (per_rank(&stats), per_rank(&radix));
        let messages = radix_k_rounds(ranks, 4).iter().map(|k| k - 1).sum::<usize>();
        let counts = format!("{}/{messages}", ranks - 1);
        println!("{ranks:>6} {active:>12} {fpp:>10.3} {bytes:>14.0} {seconds:>12.3} {radix_bytes:>18.0} {counts:>14}");
        if ranks >= 2 {
            fits.push(((ranks as f64).ln(), fpp.ln(), active as f64));
        }
    }
    // Least squares of ln fpp = ln a + b ln N.
    let n = fits.len() as f64;
    let (sx, sy) = (fits.iter().map(|f| f.0).sum::<f64>(), fits.iter().map(|f| f.1).sum::<f64>());
    let sxx = fits.iter().map(|f| f.0 * f.0).sum::<f64>();
    let sxy = fits.iter().map(|f| f.0 * f.1).sum::<f64>();
    let b = (n * sxy - sx * sy) / (n * sxx - sx * sx);
    let a = ((sy - b * sx) / n).exp();
    let active = fits.last().map_or(0.0, |f| f.2);
    println!(
        "model: fragments per active pixel = {a:.3} N^{b:.3}; {active:.0} active pixels; {bandwidth} GB/s per rank"
    );
    println!("{:>6} {:>10} {:>16} {:>14} {:>16}", "ranks", "frag/px", "MB sent/rank", "exchange ms", "msgs direct/r4");
    for ranks in [64usize, 256, 1024, 4096] {
        let fpp = a * (ranks as f64).powf(b);
        let bytes = active * fpp * FRAGMENT_BYTES as f64 / ranks as f64;
        let messages = radix_k_rounds(ranks, 4).iter().map(|k| k - 1).sum::<usize>();
        let counts = format!("{}/{messages}", ranks - 1);
        println!("{ranks:>6} {fpp:>10.2} {:>16.3} {:>14.3} {counts:>16}", bytes / 1e6, bytes / (bandwidth * 1e9) * 1e3);
    }
}
