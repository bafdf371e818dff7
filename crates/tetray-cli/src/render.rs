//! `tetray render`.

use crate::interrupt::{self, Interrupted};
use crate::stats::{self, FrameRow};
use crate::view_args::ViewOptions;
use crate::{fail, CliError};
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};
use tetray::annotate;
use tetray::frame::ImageSize;
use tetray::render::{DegenerateFix, RenderControl, TileReport, WalkMode};
use tetray::{Mesh, PrepError, RenderError, Scene};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum WalkArg {
    Auto,
    OneRay,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum DegenerateArg {
    /// Keep every ray's exact result (default).
    None,
    /// The paper's local averaging of pixels whose ray hit a vertex, edge or face exactly.
    Average,
    /// The paper's supersampling of those pixels (four rays each).
    Supersample,
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Mesh file (.vtk, .vtu, .off, or a PLOT3D grid with --q), or example:NAME for a dataset of `tetray
    /// fetch --list` (fetched when missing, with its --q and --scalar). Without one, the built-in default dataset.
    pub mesh: Option<PathBuf>,
    /// PLOT3D solution (Q) file to go with a PLOT3D grid.
    #[arg(long, value_name = "FILE")]
    pub q: Option<PathBuf>,
    #[command(flatten)]
    pub view: ViewOptions,
    /// Output PNG (with --frames N: NAME_000.png, NAME_001.png, ...).
    #[arg(short, long, default_value = "tetray.png", value_name = "FILE")]
    pub output: PathBuf,
    /// Also write the float image (premultiplied RGBA) to this .npy or .pfm file.
    #[arg(long, value_name = "FILE")]
    pub float_output: Option<PathBuf>,
    /// Write the state of the (first) frame to FILE, for `--state`, `tetray view` or Python.
    #[arg(long, value_name = "FILE")]
    pub save_state: Option<PathBuf>,
    /// Keep the file's point and cell numbering: skips Prep I's spatial reordering, which makes the walk
    /// faster on meshes numbered without regard to space and never changes the image beyond rounding.
    #[arg(long)]
    pub no_reorder: bool,
    /// Render an orbit of N views (azimuth steps of 360/N degrees), doing Prep I once.
    #[arg(long, default_value_t = 1, value_name = "N", conflicts_with = "state")]
    pub frames: u32,
    /// The seed paper's remedies for degenerate pixels, for comparison only (tetray needs none).
    #[arg(long, value_enum, default_value_t = DegenerateArg::None)]
    pub degenerate_fix: DegenerateArg,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Render coarse to fine (as an interactive viewer does; the image is the same).
    #[arg(long)]
    pub progressive: bool,
    /// How rays are walked: eight at a time in AVX-512 lanes where the CPU and view allow (auto), or one
    /// at a time (one-ray, to compare: the image is the same bit for bit).
    #[arg(long, value_enum, default_value_t = WalkArg::Auto)]
    pub walk: WalkArg,
    /// Print the paper's Table 2 figures for each frame.
    #[arg(long)]
    pub stats: bool,
    /// Write the statistics as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub stats_json: Option<PathBuf>,
    /// No progress output.
    #[arg(short, long)]
    pub quiet: bool,
}

/// `out.png` -> `out_007.png` for frame 7 of an orbit.
fn numbered(path: &Path, frame: u32, frames: u32) -> PathBuf {
    if frames <= 1 {
        return path.to_path_buf();
    }
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let digits = (frames - 1).to_string().len().max(3);
    let name = match path.extension() {
        Some(ext) => format!("{stem}_{frame:0digits$}.{}", ext.to_string_lossy()),
        None => format!("{stem}_{frame:0digits$}"),
    };
    path.with_file_name(name)
}

/// Reads the mesh (or builds the default one) and returns it with its name, read time and the reader's
/// warnings (printed on stderr as they come, and kept for the statistics).
pub fn load_mesh(mesh: Option<&Path>, q: Option<&Path>) -> Result<(Mesh, String, Duration, Vec<String>), CliError> {
    let start = Instant::now();
    match mesh {
        None => {
            if q.is_some() {
                return Err(fail("--q needs a PLOT3D grid file as the mesh"));
            }
            Ok((tetray::structured::default_dataset(), "default dataset".to_string(), start.elapsed(), Vec::new()))
        }
        Some(path) => {
            let options = tetray_io::ReadOptions { q_file: q.map(Path::to_path_buf) };
            let name = path.display().to_string();
            // Ctrl-C stops the read part-way (once `interrupt::install` has run; otherwise it ends the process).
            let (mesh, report) = tetray_io::read_with_report_cancellable(path, &options, &interrupt::INTERRUPTED)
                .map_err(|e| if e.cancelled { Box::new(Interrupted) as CliError } else { e.into() })?;
            for warning in &report.warnings {
                eprintln!("warning: {name}: {warning}");
            }
            Ok((mesh, name, start.elapsed(), report.warnings))
        }
    }
}

/// " (a PLOT3D grid's fields are in its solution file: --q FILE)" for a PLOT3D grid read without one.
pub fn plot3d_hint(mesh_path: Option<&Path>, q: Option<&Path>, mesh: &Mesh) -> &'static str {
    let is_plot3d = || {
        let path = mesh_path?;
        let mut head = [0u8; 64];
        let n = std::io::Read::read(&mut std::fs::File::open(path).ok()?, &mut head).ok()?;
        Some(matches!(tetray_io::detect_format(path, &head[..n]), Some(tetray_io::Format::Plot3d)))
    };
    if q.is_none() && mesh.fields().is_empty() && is_plot3d() == Some(true) {
        " (a PLOT3D grid's fields are in its solution file: --q FILE)"
    } else {
        ""
    }
}

pub fn run(args: &RenderArgs) -> Result<(), CliError> {
    if args.frames == 0 {
        return Err(fail("--frames must be at least 1"));
    }
    for path in [Some(&args.output), args.save_state.as_ref()].into_iter().flatten() {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            if !dir.is_dir() {
                return Err(fail(format!("output directory {} does not exist", dir.display())));
            }
        }
    }
    // A bad state or transfer-function file fails before the mesh is read.
    let loaded = args.view.load()?;
    let png_output = args.output.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if args.view.annotated(&loaded) && !png_output {
        return Err(fail("a colour bar or outline (--colorbar, --outline) draws into a PNG: give -o a .png file"));
    }
    if let Some(n) = args.threads {
        if n == 0 {
            return Err(fail("--threads must be at least 1"));
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| fail(format!("cannot start {n} threads: {e}")))?;
    }

    // From here on, Ctrl-C stops the render cleanly (see `interrupt`).
    interrupt::install();
    let (mut mesh, name, read_time, mut warnings) = load_mesh(args.mesh.as_deref(), args.q.as_deref())?;
    let choice = args.view.field_choice(&loaded, &mesh, &name)?;
    if let Some(note) = choice.note() {
        if !args.quiet {
            eprintln!("{name}: {note}{}", plot3d_hint(args.mesh.as_deref(), args.q.as_deref(), &mesh));
        }
    }
    if choice.field() == tetray::defaults::UNIFORM_FIELD {
        tetray::defaults::uniform_field(&mut mesh).map_err(|e| fail(format!("{name}: {e}")))?;
    }
    let field = choice.field().to_string();
    // Errors in the view (an empty range, a bad camera) name the mesh and come before Prep I (tetray's
    // own transfer function, made after it, always resolves).
    let bounds = mesh.bounds();
    if !loaded.chosen && !matches!(choice, tetray::defaults::FieldChoice::Uniform { .. }) {
        args.view.state(&loaded, &field, &bounds, 0.0)?.resolve(&mesh).map_err(|e| fail(format!("{name}: {e}")))?;
    }
    // Only the rendered field is needed from here on (a PLOT3D solution brings seven).
    mesh.retain_fields(|f| f.name == field);
    // Prep I: its memory checked first, stopped part-way by Ctrl-C.
    let (scene, reordering) =
        Scene::prepare(mesh, !args.no_reorder, Some(&interrupt::INTERRUPTED)).map_err(|e| match e {
            PrepError::Cancelled(_) => Box::new(Interrupted) as CliError,
            e => fail(format!("{name}: {e}")),
        })?;
    let reorder_time = reordering.map_or(Duration::ZERO, |r| r.time);
    if let Some(warning) = scene.dropped_cells_warning() {
        eprintln!("warning: {name}: {warning}");
        warnings.push(warning);
    }
    let mut loaded = loaded;
    args.view.choose_transfer(&mut loaded, &scene, &choice, &name)?;
    // tetray's colour bar goes only into PNG output (one asked for with --colorbar needs a PNG, above).
    loaded.chosen &= png_output;
    let mut rows = Vec::new();
    for frame in 0..args.frames {
        if interrupt::interrupted() {
            return Err(Box::new(Interrupted));
        }
        let state = args.view.state(&loaded, &field, &bounds, 360.0 * frame as f64 / args.frames as f64)?;
        if frame == 0 {
            if let Some(path) = &args.save_state {
                tetray::image::write_atomically(path, state.to_json().as_bytes())?;
            }
        }
        let resolved = state.resolve(&scene.mesh).map_err(|e| fail(format!("{name}: {e}")))?;
        let mut settings = resolved.settings.clone();
        // Neither changes what a state describes: the same pixels in another order, and the paper's
        // remedy kept for comparison.
        settings.options.progressive = args.progressive;
        settings.options.walk = match args.walk {
            WalkArg::Auto => WalkMode::Auto,
            WalkArg::OneRay => WalkMode::OneRay,
        };
        settings.options.degenerate_fix = match args.degenerate_fix {
            DegenerateArg::None => DegenerateFix::None,
            DegenerateArg::Average => DegenerateFix::Average,
            DegenerateArg::Supersample => DegenerateFix::Supersample,
        };
        let last_percent = AtomicUsize::new(0);
        let progress = |t: &TileReport<'_>| {
            let percent = 100 * t.tiles_done / t.tiles_total;
            if percent >= last_percent.load(Ordering::Relaxed) + 10 {
                last_percent.store(percent, Ordering::Relaxed);
                eprint!("\rframe {}/{}: {percent:3}%", frame + 1, args.frames);
            }
        };
        let show_progress = !args.quiet && state.size.width as u64 * state.size.height as u64 >= 1 << 20;
        let control = RenderControl {
            cancel: Some(&interrupt::INTERRUPTED),
            on_tile: if show_progress { Some(&progress) } else { None },
        };
        let rendered = scene.render(&settings, control);
        if show_progress {
            eprintln!();
        }
        let rendered = rendered.map_err(|e| match e {
            RenderError::Cancelled(_) => Box::new(Interrupted) as CliError,
            e => fail(format!("{name}: {e}")),
        })?;
        let out = numbered(&args.output, frame, args.frames);
        if state.colorbar || state.outline {
            let ImageSize { width, height } = state.size;
            annotate::write_png(&out, &state.rgba8(&rendered.image, &resolved, &bounds), width, height)?;
        } else {
            rendered.image.save(&out, state.background)?;
        }
        if let Some(float_out) = &args.float_output {
            rendered.image.save(&numbered(float_out, frame, args.frames), state.background)?;
        }
        let row = FrameRow::new(&name, &scene, read_time, reorder_time, &settings, &rendered, &out);
        if args.stats {
            if frame == 0 {
                println!("{}", stats::header());
            }
            println!("{}", row.table_line());
        } else if !args.quiet {
            eprintln!("wrote {}", out.display());
        }
        rows.push(row);
    }
    if args.stats {
        println!("{}", stats::footer(&scene, &rows));
        for warning in &warnings {
            println!("warning: {warning}");
        }
    }
    if let Some(path) = &args.stats_json {
        tetray::image::write_atomically(path, stats::to_json(&scene, &rows, &warnings).as_bytes())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orbit_frames_are_numbered() {
        assert_eq!(numbered(Path::new("a/b.png"), 3, 10), PathBuf::from("a/b_003.png"));
        assert_eq!(numbered(Path::new("b.png"), 0, 1), PathBuf::from("b.png"));
        assert_eq!(numbered(Path::new("b.png"), 12, 2000), PathBuf::from("b_0012.png"));
    }
}
