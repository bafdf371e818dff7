//! `tetray render`.

use crate::interrupt::{self, Interrupted};
use crate::progress::Progress;
use crate::stats::{self, FrameRow};
use crate::steps::SelectedSteps;
use crate::view_args::ViewOptions;
use crate::{fail, CliError};
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tetray::annotate;
use tetray::frame::ImageSize;
use tetray::image::Background;
use tetray::render::{DegenerateFix, RenderControl, TileReport, WalkMode};
use tetray::reorder::Reordering;
use tetray::{Mesh, PrepError, RenderError, Scene};
use tetray_anim::{AnimationFile, OutputFormat};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum WalkArg {
    Auto,
    OneRay,
}

/// Where frames are rendered.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BackendArg {
    /// The exact CPU engine (default).
    Cpu,
    /// The walk on a GPU through wgpu, every ray it cannot certify rendered by the CPU engine (a build with
    /// the `gpu` feature; the exact integrator and MIP).
    Gpu,
}

/// The back end a render uses, opened once.
enum Backend {
    Cpu,
    #[cfg(feature = "gpu")]
    Gpu(tetray_gpu::Gpu),
}

impl Backend {
    fn open(arg: BackendArg) -> Result<Backend, CliError> {
        match arg {
            BackendArg::Cpu => Ok(Backend::Cpu),
            #[cfg(feature = "gpu")]
            BackendArg::Gpu => Ok(Backend::Gpu(tetray_gpu::Gpu::new()?)),
            #[cfg(not(feature = "gpu"))]
            BackendArg::Gpu => Err(fail(
                "this tetray was built without the GPU back end: build it with `cargo build --release -p tetray-cli \
                 --features gpu`",
            )),
        }
    }
}

/// One frame on the GPU, and the line that says what the GPU did.
#[cfg(feature = "gpu")]
fn gpu_frame(
    gpu: &tetray_gpu::Gpu,
    mesh: &mut Option<tetray_gpu::GpuMesh>,
    scene: &Scene,
    settings: &tetray::RenderSettings,
    control: RenderControl<'_>,
) -> Result<(tetray::Rendered, String), tetray_gpu::GpuError> {
    let mesh = match mesh {
        Some(mesh) => mesh,
        None => mesh.insert(gpu.upload(scene)?),
    };
    let (rendered, gpu_stats) = gpu.render_frame(mesh, scene, settings, control)?;
    let passes = match gpu_stats.pass_time {
        Some(t) => format!(" (compute passes {:.3} s)", t.as_secs_f64()),
        None => String::new(),
    };
    let note = format!(
        "gpu: {}: {} of {} pixels handed back to the CPU; GPU {:.3} s{passes}, CPU {:.3} s; {} chunks, {} dispatches",
        gpu_stats.adapter,
        gpu_stats.fallback_pixels,
        rendered.image.pixels.len(),
        gpu_stats.gpu_time.as_secs_f64(),
        gpu_stats.cpu_time.as_secs_f64(),
        gpu_stats.chunks,
        gpu_stats.dispatches,
    );
    Ok((rendered, note))
}

/// How `--distributed` splits one mesh that every rank reads.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum PartitionArg {
    /// Compact parts along a space-filling (Morton) curve of the cell centroids.
    Sfc,
    /// Every cell to a random rank (a ray enters each rank many times).
    Random,
    /// Slabs dealt out in turn, five per rank (many re-entries).
    Striped,
    /// METIS's k-way partition of the cells' dual graph (compact parts, few faces between them).
    Metis,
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
    /// Output: a PNG (several frames: NAME_000.png, NAME_001.png, ...), an animated PNG (.apng), a GIF
    /// (.gif), an MP4 video (.mp4, H.264), or the float image (.npy, .pfm).
    #[arg(short, long, default_value = "tetray.png", value_name = "FILE")]
    pub output: PathBuf,
    /// The output's format (png: numbered frames, apng, gif, mp4), when -o's extension does not say it.
    #[arg(long, value_name = "FORMAT", value_parser = parse_format)]
    pub format: Option<OutputFormat>,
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
    /// Render an orbit of N views (azimuth steps of 360/N degrees), doing Prep I once. With --time: one
    /// frame per step, the camera turning 360/N degrees from each step to the next.
    #[arg(long, default_value_t = 1, value_name = "N", conflicts_with = "state")]
    pub frames: u32,
    /// Render the steps of a time series, the mesh being a series (.pvd, .pvtu, .vtm, a pattern such as
    /// 'run_*.vtu' or 'flow.%04d.vtk', a PLOT3D grid with a --q pattern, a Gmsh file with several steps):
    /// `all`, `A:B` (steps A to B, both included; `A:` or `:B` open), or a list `i,j,k`. These are step
    /// indices from 0, not times (`tetray info` lists the steps). The colour range is the range over all
    /// the chosen steps unless --range or --range-per-step.
    #[arg(long, value_name = "STEPS")]
    pub time: Option<String>,
    /// With --time: map each step's own range instead of the range over all the steps.
    #[arg(long, requires = "time")]
    pub range_per_step: bool,
    /// Only piece K (from 0) of each step of a series (a .pvtu piece, a .vtm block).
    #[arg(long, value_name = "K")]
    pub piece: Option<usize>,
    /// Frames per second of an animated PNG, GIF or MP4.
    #[arg(long, default_value_t = 12, value_name = "N")]
    pub fps: u16,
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
    /// Where frames are rendered: cpu (the exact engine) or gpu (the walk on a GPU through wgpu, uncertain
    /// rays on the CPU; a build with the `gpu` feature: the exact integrator and MIP).
    #[arg(long, value_enum, default_value_t = BackendArg::Cpu)]
    pub backend: BackendArg,
    /// Render with the ranks of an MPI job: `mpiexec -n N tetray render --distributed ...` (a build with
    /// the `mpi` feature). A file of N pieces gives each rank its piece; otherwise every rank reads the
    /// mesh and keeps its part (--partition). Rank 0 writes the image.
    #[arg(long)]
    pub distributed: bool,
    /// With --distributed, how a mesh that every rank reads is split among them.
    #[arg(long, value_enum, default_value_t = PartitionArg::Sfc, requires = "distributed")]
    pub partition: PartitionArg,
    /// With --distributed, composite by radix-k rounds in groups of at most K ranks instead of one direct
    /// send (the scaling path beyond a few hundred ranks; the image is the same).
    #[arg(long, value_name = "K", requires = "distributed", value_parser = clap::value_parser!(u32).range(2..))]
    pub radix_k: Option<u32>,
}

fn parse_format(s: &str) -> Result<OutputFormat, String> {
    match OutputFormat::from_name(s) {
        Some(f @ (OutputFormat::Png | OutputFormat::Apng | OutputFormat::Gif | OutputFormat::Mp4)) => Ok(f),
        _ => Err(format!("'{s}' is not png, apng, gif or mp4")),
    }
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

/// Where each frame's mesh comes from: one mesh (an orbit of `--frames` views), or the steps of a series
/// (`--time`).
enum Source {
    Single,
    Series(SelectedSteps),
}

/// One frame of the animation: which selected step (its position in the list) and the camera's turn.
struct FramePlan {
    step: usize,
    azimuth: f64,
}

/// The frames of a render: without `--time`, an orbit of `frames` views of the one mesh; with it, one
/// frame per selected step, the camera turning 360/`frames` degrees from each to the next (so a plain
/// `--time all` keeps the camera still, and `--frames 36` turns it a full circle every 36 steps).
fn plan_frames(steps: usize, frames: u32, series: bool) -> Vec<FramePlan> {
    let count = if series { steps } else { frames as usize };
    (0..count)
        .map(|k| FramePlan { step: if series { k } else { 0 }, azimuth: 360.0 * k as f64 / frames as f64 })
        .collect()
}

pub fn run(args: &RenderArgs) -> Result<(), CliError> {
    if args.frames == 0 {
        return Err(fail("--frames must be at least 1"));
    }
    if args.fps == 0 {
        return Err(fail("--fps must be at least 1"));
    }
    for path in [Some(&args.output), args.save_state.as_ref()].into_iter().flatten() {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            if !dir.is_dir() {
                return Err(fail(format!("output directory {} does not exist", dir.display())));
            }
        }
    }
    let format = OutputFormat::choose(&args.output, args.format)?;
    // A bad state or transfer-function file fails before the mesh is read.
    let loaded = args.view.load()?;
    let size = output_size(args, &loaded, format)?;
    if args.distributed {
        return distributed(args);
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
    let source = match (&args.time, &args.mesh) {
        (Some(time), Some(mesh)) => Source::Series(SelectedSteps::open(mesh, args.q.as_deref(), args.piece, time)?),
        (Some(_), None) => return Err(fail("--time needs a series as the mesh (.pvd, a pattern run_*.vtu, ...)")),
        (None, _) if args.piece.is_some() => return Err(fail("--piece needs --time (the steps of a series)")),
        (None, _) => Source::Single,
    };

    let backend = Backend::open(args.backend)?;
    // From here on, Ctrl-C stops the render cleanly (see `interrupt`).
    interrupt::install();
    let (mut mesh, name, read_time, mut warnings, first_geometry) = match &source {
        Source::Single => {
            let (mesh, name, read_time, warnings) = load_mesh(args.mesh.as_deref(), args.q.as_deref())?;
            (mesh, name, read_time, warnings, None)
        }
        Source::Series(steps) => {
            let step = steps.read(steps.selected[0])?;
            for warning in &step.warnings {
                eprintln!("warning: {}: {warning}", steps.name);
            }
            (step.mesh, steps.name.clone(), step.read_time, step.warnings, Some(step.geometry))
        }
    };
    let choice = args.view.field_choice(&loaded, &mesh, &name)?;
    if let Some(note) = choice.note() {
        if !args.quiet {
            eprintln!("{name}: {note}{}", plot3d_hint(args.mesh.as_deref(), args.q.as_deref(), &mesh));
        }
    }
    let uniform = choice.field() == tetray::defaults::UNIFORM_FIELD;
    if uniform {
        tetray::defaults::uniform_field(&mut mesh).map_err(|e| fail(format!("{name}: {e}")))?;
    }
    let field = choice.field().to_string();
    // Errors in the view (an empty range, a bad camera) name the mesh and come before Prep I (tetray's
    // own transfer function, made after it, always resolves).
    let bounds = mesh.bounds();
    if !loaded.chosen && !matches!(choice, tetray::defaults::FieldChoice::Uniform { .. }) {
        args.view.state(&loaded, &field, &bounds, 0.0)?.resolve(&mesh).map_err(|e| fail(format!("{name}: {e}")))?;
    }
    // The colour range over the whole series, unless --range, the state or --range-per-step fixes it.
    let mut loaded = loaded;
    let series_range = match &source {
        Source::Series(steps) if steps.selected.len() > 1 && !args.range_per_step && !uniform => {
            let given = match &loaded.from_file {
                Some(state) => state.transfer.range,
                None => loaded.transfer.range,
            };
            match given {
                Some(_) => None,
                None => {
                    let range = steps.field_range(&field, &mesh)?;
                    if let (Some((lo, hi)), false) = (range, args.quiet) {
                        eprintln!("{name}: '{field}' over {} steps spans [{lo}, {hi}]", steps.selected.len());
                    }
                    range
                }
            }
        }
        _ => None,
    };
    if let Some(range) = series_range {
        loaded.transfer.range = Some(range);
        if let Some(state) = &mut loaded.from_file {
            state.transfer.range = Some(range);
        }
    }
    // Only the rendered field is needed from here on (a PLOT3D solution brings seven).
    mesh.retain_fields(|f| f.name == field);
    // Prep I: its memory checked first, stopped part-way by Ctrl-C.
    let (mut scene, mut reordering) = prepare(mesh, args.no_reorder, &name)?;
    let mut reorder_time = reordering.as_ref().map_or(Duration::ZERO, |r| r.time);
    if let Some(warning) = scene.dropped_cells_warning() {
        eprintln!("warning: {name}: {warning}");
        warnings.push(warning);
    }
    // tetray's transfer function is made once, from the first step's histogram (over the series' range),
    // so that every frame maps values to the same colours and opacities.
    let chose = loaded.chosen;
    args.view.choose_transfer(&mut loaded, &scene, &choice, series_range, &name)?;
    if chose && args.range_per_step && args.view.transfer.range.is_none() {
        // Each step's own range, mapped onto the same transfer function.
        loaded.transfer.range = None;
    }
    // tetray's colour bar goes only into 8-bit output (one asked for with --colorbar needs it, above).
    loaded.chosen &= format != OutputFormat::Float;

    let steps_len = match &source {
        Source::Single => 1,
        Source::Series(steps) => steps.selected.len(),
    };
    let plan = plan_frames(steps_len, args.frames, matches!(source, Source::Series(_)));
    let frame_count = plan.len() as u32;
    let mut animation = match format.is_single_file() {
        true => Some(AnimationFile::create(&args.output, format, size.width, size.height, frame_count, args.fps)?),
        false => None,
    };
    let progress = Progress::new(frame_count as u64, args.quiet);
    let mut rows = Vec::new();
    let mut reused_steps = Vec::new();
    std::thread::scope(|scope| -> Result<(), CliError> {
        let mut ahead = match &source {
            Source::Series(steps) => Some(steps.read_ahead(scope, steps.selected[1..].to_vec())),
            Source::Single => None,
        };
        let mut geometry = first_geometry;
        // The scene's cells on the GPU, uploaded with its first frame and kept until the scene changes.
        #[cfg(feature = "gpu")]
        let mut gpu_mesh: Option<tetray_gpu::GpuMesh> = None;
        let mut current_step = 0;
        let mut step_read_time = read_time;
        let mut prep1_reused = false;
        for (frame, plan) in plan.iter().enumerate() {
            if interrupt::interrupted() {
                return Err(Box::new(Interrupted));
            }
            if plan.step != current_step {
                // The next step, read on the background thread while the previous one rendered.
                let (Source::Series(steps), Some(receive)) = (&source, &ahead) else {
                    unreachable!("only a series has several steps")
                };
                let step = receive.recv().map_err(|_| Box::new(Interrupted) as CliError)??;
                let label = steps.describe(step.index).0;
                for warning in &step.warnings {
                    progress.note(&format!("warning: {label}: {warning}"));
                }
                let mut mesh = step.mesh;
                if uniform {
                    tetray::defaults::uniform_field(&mut mesh).map_err(|e| fail(format!("{label}: {e}")))?;
                }
                if let Err(e) = mesh.field(&field) {
                    return Err(fail(format!("{label}: {e} (step {} of {name})", step.index)));
                }
                mesh.retain_fields(|f| f.name == field);
                prep1_reused = geometry.as_ref() == Some(&step.geometry);
                if prep1_reused {
                    scene
                        .replace_fields(mesh.fields().to_vec(), reordering.as_ref())
                        .map_err(|e| fail(format!("{label}: {e}")))?;
                    reused_steps.push(step.index);
                    reorder_time = Duration::ZERO;
                } else {
                    (scene, reordering) = prepare(mesh, args.no_reorder, &label)?;
                    // The GPU's copy of the cells was the last scene's.
                    #[cfg(feature = "gpu")]
                    {
                        gpu_mesh = None;
                    }
                    reorder_time = reordering.as_ref().map_or(Duration::ZERO, |r| r.time);
                    if let Some(warning) = scene.dropped_cells_warning() {
                        progress.note(&format!("warning: {label}: {warning}"));
                    }
                    geometry = Some(step.geometry);
                }
                step_read_time = step.read_time;
                current_step = plan.step;
            }
            progress.start_frame();
            let state = args.view.state(&loaded, &field, &bounds, plan.azimuth)?;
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
            let large = state.size.width as u64 * state.size.height as u64 >= 1 << 20;
            let on_tile = |t: &TileReport<'_>| progress.tiles(frame as u64, t.tiles_done, t.tiles_total, large);
            let control = RenderControl { cancel: Some(&interrupt::INTERRUPTED), on_tile: Some(&on_tile) };
            let rendered = match &backend {
                Backend::Cpu => scene.render(&settings, control).map_err(|e| match e {
                    RenderError::Cancelled(_) => Box::new(Interrupted) as CliError,
                    e => fail(format!("{name}: {e}")),
                })?,
                #[cfg(feature = "gpu")]
                Backend::Gpu(gpu) => {
                    let (rendered, note) =
                        gpu_frame(gpu, &mut gpu_mesh, &scene, &settings, control).map_err(|e| match e {
                            tetray_gpu::GpuError::Render(RenderError::Cancelled(_)) => {
                                Box::new(Interrupted) as CliError
                            }
                            e => fail(format!("{name}: {e}")),
                        })?;
                    if !args.quiet {
                        progress.note(&note);
                    }
                    rendered
                }
            };
            let out = match format {
                OutputFormat::Png | OutputFormat::Float => numbered(&args.output, frame as u32, frame_count),
                _ => args.output.clone(),
            };
            match (&mut animation, format) {
                (Some(animation), _) => animation.add_frame(&state.rgba8(&rendered.image, &resolved, &bounds))?,
                // Streamed from the float image, without an 8-bit copy of it.
                (None, _) if !(state.colorbar || state.outline) => rendered.image.save(&out, state.background)?,
                (None, _) => {
                    let ImageSize { width, height } = state.size;
                    annotate::write_png(&out, &state.rgba8(&rendered.image, &resolved, &bounds), width, height)?
                }
            }
            if let Some(float_out) = &args.float_output {
                rendered.image.save(&numbered(float_out, frame as u32, frame_count), state.background)?;
            }
            let mut row = FrameRow::new(&name, &scene, step_read_time, reorder_time, &settings, &rendered, &out);
            if let Source::Series(steps) = &source {
                let index = steps.selected[plan.step];
                let (label, time) = steps.describe(index);
                row.step = Some(stats::StepRow { index, label, time, prep1_reused });
                if prep1_reused {
                    row.connectivity = Duration::ZERO;
                }
            }
            progress.frame_done();
            if args.stats {
                if frame == 0 {
                    progress.note_stdout(&stats::header());
                }
                progress.note_stdout(&row.table_line());
            } else if animation.is_none() {
                progress.note(&format!("wrote {}", out.display()));
            }
            rows.push(row);
        }
        // The reader has nothing left to read.
        ahead.take();
        Ok(())
    })?;
    progress.finish();
    if let Some(animation) = animation {
        let out = animation.finish()?;
        if !args.quiet {
            eprintln!("wrote {} ({frame_count} frames)", out.display());
        }
    }
    if args.stats {
        println!("{}", stats::footer(&scene, &rows));
        if let Source::Series(steps) = &source {
            println!("{}", stats::reuse_line(steps.selected.len(), &reused_steps));
        }
        for warning in &warnings {
            println!("warning: {warning}");
        }
    }
    if let Some(path) = &args.stats_json {
        tetray::image::write_atomically(path, stats::to_json(&scene, &rows, &warnings).as_bytes())?;
    }
    Ok(())
}

/// The image size the output gets, checked against what its format can hold (and a colour bar or
/// outline against a float output, which has no 8-bit image to draw into).
pub(crate) fn output_size(
    args: &RenderArgs,
    loaded: &crate::view_args::LoadedView,
    format: OutputFormat,
) -> Result<ImageSize, CliError> {
    if args.view.annotated(loaded) && format == OutputFormat::Float {
        return Err(fail(
            "a colour bar or outline (--colorbar, --outline) draws into an 8-bit image: give -o a .png, .apng, .gif or .mp4 file",
        ));
    }
    let size = match (&loaded.from_file, args.view.size) {
        (_, Some(size)) => size,
        (Some(state), None) => state.size,
        (None, None) => ImageSize { width: 512, height: 512 },
    };
    let transparent = match &loaded.from_file {
        Some(state) => state.background == Background::Transparent,
        None => args.view.background == Background::Transparent,
    };
    format.check(size.width, size.height, transparent).map_err(|e| fail(format!("{} (--size, --background)", e)))?;
    Ok(size)
}

#[cfg(feature = "mpi")]
fn distributed(args: &RenderArgs) -> Result<(), CliError> {
    crate::distributed::run(args)
}

#[cfg(not(feature = "mpi"))]
fn distributed(_: &RenderArgs) -> Result<(), CliError> {
    Err(fail(
        "this tetray was built without MPI: build it with `cargo build --release -p tetray-cli --features mpi` \
         (needs OpenMPI or MPICH, and libclang) and run it under `mpiexec -n N`",
    ))
}

/// Prep I: its memory checked first, stopped part-way by Ctrl-C; errors name `name`.
pub(crate) fn prepare(mesh: Mesh, no_reorder: bool, name: &str) -> Result<(Scene, Option<Reordering>), CliError> {
    Scene::prepare(mesh, !no_reorder, Some(&interrupt::INTERRUPTED)).map_err(|e| match e {
        PrepError::Cancelled(_) => Box::new(Interrupted) as CliError,
        e => fail(format!("{name}: {e}")),
    })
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
