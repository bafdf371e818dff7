//! `mpiexec -n N tetray-mpi [MESH] [options]`: one image of a mesh rendered by N MPI ranks. A file in
//! N pieces (a `.pvtu` of N pieces, for one) gives each rank its own piece; otherwise every rank reads the
//! mesh (or builds the default dataset) and keeps the cells a partition gives it. Rank 0 writes the image.
//! For the tests and benchmarks of distributed rendering, with the engine's defaults only; `mpiexec -n N
//! tetray render --distributed` (the CLI built with its `mpi` feature) takes every option of `tetray render`.

use std::path::PathBuf;
use std::process::ExitCode;
use tetray::camera::{Camera, Orbit};
use tetray::frame::ImageSize;
use tetray::integrate::IntegratorKind;
use tetray::{RenderSettings, Scene};
use tetray_dist::comm::Communicator;
use tetray_dist::input::{from_rank0, global_bounds, own_piece};
use tetray_dist::mpi_comm::Mpi;
use tetray_dist::partition::{extract, partition, Scheme};

const USAGE: &str =
    "usage: mpiexec -n N tetray-mpi [MESH [--q Q] | --grid NX,NY,NZ] [--field F] [--size WxH] [--azimuth DEG] \
[--elevation DEG] [--mip] [--partition sfc|random|striped|metis] [--radix-k K] [-o OUT.png] [--raw OUT.f32] [--stats] \
[--stats-json OUT.json]";

struct Args {
    mesh: Option<PathBuf>,
    q: Option<PathBuf>,
    /// Points per axis of the default dataset, when there is no mesh file.
    grid: Option<[usize; 3]>,
    field: Option<String>,
    size: (u32, u32),
    azimuth: f64,
    elevation: f64,
    mip: bool,
    scheme: Scheme,
    compositor: tetray_dist::Compositor,
    png: Option<PathBuf>,
    raw: Option<PathBuf>,
    stats: bool,
    stats_json: Option<PathBuf>,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        mesh: None,
        q: None,
        grid: None,
        field: None,
        size: (256, 256),
        azimuth: 30.0,
        elevation: 20.0,
        mip: false,
        scheme: Scheme::SpaceFillingCurve,
        compositor: tetray_dist::Compositor::DirectSend,
        png: None,
        raw: None,
        stats: false,
        stats_json: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        let mut value = |name: &str| it.next().ok_or_else(|| format!("{name} needs a value\n{USAGE}"));
        let number = |name: &str, v: String| v.parse::<f64>().map_err(|_| format!("{name}: '{v}' is not a number"));
        match arg.as_str() {
            "--q" => a.q = Some(value("--q")?.into()),
            "--field" => a.field = Some(value("--field")?),
            "--grid" => {
                let v = value("--grid")?;
                let n: Vec<usize> = v.split(',').filter_map(|x| x.parse().ok()).filter(|&n| n >= 2).collect();
                a.grid = Some(n.try_into().map_err(|_| format!("--grid: '{v}' is not three sizes of at least 2"))?);
            }
            "--size" => {
                let v = value("--size")?;
                let (w, h) = v.split_once('x').ok_or_else(|| format!("--size: '{v}' is not WxH"))?;
                let parse = |s: &str| s.parse::<u32>().map_err(|_| format!("--size: '{v}' is not WxH"));
                a.size = (parse(w)?, parse(h)?);
            }
            "--azimuth" => a.azimuth = number("--azimuth", value("--azimuth")?)?,
            "--elevation" => a.elevation = number("--elevation", value("--elevation")?)?,
            "--mip" => a.mip = true,
            "--partition" => {
                a.scheme = match value("--partition")?.as_str() {
                    "sfc" => Scheme::SpaceFillingCurve,
                    "random" => Scheme::Random { seed: 11 },
                    "striped" => Scheme::Striped { stripes: 5 },
                    "metis" => Scheme::Metis,
                    other => return Err(format!("--partition: '{other}' is not sfc, random, striped or metis")),
                }
            }
            "--radix-k" => {
                let v = value("--radix-k")?;
                let radix = v.parse::<usize>().ok().filter(|&k| k >= 2);
                let radix = radix.ok_or_else(|| format!("--radix-k: '{v}' is not a group size of at least 2"))?;
                a.compositor = tetray_dist::Compositor::RadixK { radix };
            }
            "-o" => a.png = Some(value("-o")?.into()),
            "--raw" => a.raw = Some(value("--raw")?.into()),
            "--stats" => a.stats = true,
            "--stats-json" => a.stats_json = Some(value("--stats-json")?.into()),
            "-h" | "--help" => return Err(USAGE.to_string()),
            s if s.starts_with('-') => return Err(format!("unknown option {s}\n{USAGE}")),
            _ if a.mesh.is_none() => a.mesh = Some(arg.into()),
            _ => return Err(format!("one mesh only\n{USAGE}")),
        }
    }
    Ok(a)
}

fn run(comm: &Mpi, a: &Args) -> Result<(), String> {
    let piece = match &a.mesh {
        Some(path) => own_piece(comm, path, a.q.as_deref())?,
        None => None,
    };
    let (part, bounds, field) = match piece {
        Some(piece) => {
            // Rank 0's choice of field, for every rank.
            let choice = tetray::defaults::choose_field(&piece, a.field.as_deref()).map_err(|e| e.to_string())?;
            let field = String::from_utf8_lossy(&from_rank0(comm, choice.field().as_bytes().to_vec())).into_owned();
            let bounds = global_bounds(comm, piece.bounds());
            (piece, bounds, field)
        }
        None => {
            let mesh = match &a.mesh {
                None => match a.grid {
                    Some(dims) => tetray::structured::default_dataset_with_size(dims),
                    None => tetray::structured::default_dataset(),
                },
                Some(path) => {
                    let options = tetray_io::ReadOptions { q_file: a.q.clone() };
                    tetray_io::read(path, &options).map_err(|e| e.to_string())?
                }
            };
            // The field tetray's defaults choose (density when it varies, else the first that varies).
            let field = tetray::defaults::choose_field(&mesh, a.field.as_deref()).map_err(|e| e.to_string())?;
            let field = field.field().to_string();
            let owner = partition(&mesh, comm.size(), a.scheme);
            let part = extract(&mesh, &owner, comm.rank() as u32).map_err(|e| e.to_string())?;
            (part, mesh.bounds(), field)
        }
    };
    let scene = Scene::new(part).map_err(|e| format!("rank {}: {e}", comm.rank()))?;
    let orbit = Orbit { azimuth_deg: a.azimuth, elevation_deg: a.elevation, ..Orbit::default() };
    let camera = Camera::orbit(&bounds, &orbit).map_err(|e| e.to_string())?;
    let mut settings = RenderSettings::new(camera, ImageSize { width: a.size.0, height: a.size.1 });
    settings.field = Some(field);
    if a.mip {
        settings.options.integrator = IntegratorKind::Mip;
    }
    let (image, stats) = tetray_dist::render_with(comm, &scene, &settings, a.compositor).map_err(|e| e.to_string())?;
    // This rank's figures: a line on stderr for --stats, and JSON gathered on rank 0 for --stats-json.
    let figures = stats.figures(scene.mesh.tets().len());
    if a.stats {
        let line: Vec<String> = figures.iter().map(|(k, v)| format!("{k} {v}")).collect();
        // One write per line, so that the ranks' lines do not interleave.
        use std::io::Write;
        std::io::stderr().write_all(format!("{}\n", line.join(", ")).as_bytes()).ok();
    }
    let json: Vec<String> = figures.iter().map(|(k, v)| format!("\"{k}\": {v}")).collect();
    let json = format!("{{{}}}", json.join(", "));
    if let Some(all) = comm.gather(json.into_bytes()) {
        if let Some(path) = &a.stats_json {
            let ranks: Vec<String> = all.iter().map(|b| String::from_utf8_lossy(b).into_owned()).collect();
            let text = format!("{{\"ranks\": [\n  {}\n]}}\n", ranks.join(",\n  "));
            write_aside(path, text.as_bytes())?;
        }
    }
    if let Some(image) = image {
        if let Some(path) = &a.raw {
            let bytes: Vec<u8> = image.pixels.iter().flatten().flat_map(|c| c.to_le_bytes()).collect();
            write_aside(path, &bytes)?;
        }
        if let Some(path) = &a.png {
            image.save(path, tetray::image::Background::default()).map_err(|e| format!("{}: {e}", path.display()))?;
        }
    }
    Ok(())
}

/// Writes `bytes` beside `path` and renames the file into place: a failure leaves no half-written file.
fn write_aside(path: &std::path::Path, bytes: &[u8]) -> Result<(), String> {
    let name = path.file_name().ok_or_else(|| format!("{}: not a file name", path.display()))?;
    let aside = path.with_file_name(format!(".{}.partial", name.to_string_lossy()));
    std::fs::write(&aside, bytes).and_then(|()| std::fs::rename(&aside, path)).map_err(|e| {
        std::fs::remove_file(&aside).ok();
        format!("{}: {e}", path.display())
    })
}

fn main() -> ExitCode {
    let args = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("tetray-mpi: {e}");
            return ExitCode::from(2);
        }
    };
    let Some((_universe, comm)) = Mpi::world() else {
        eprintln!("tetray-mpi: MPI could not be initialised");
        return ExitCode::FAILURE;
    };
    match run(&comm, &args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tetray-mpi: rank {}: {e}", comm.rank());
            // One rank's failure must not leave the others waiting in an exchange.
            comm.abort(1)
        }
    }
}
