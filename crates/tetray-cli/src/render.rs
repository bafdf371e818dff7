//! `tetray render`.

use crate::interrupt::{self, Interrupted};
use crate::stats::{self, FrameRow};
use crate::tf_args::{choose_field, TransferArgs};
use crate::{fail, CliError};
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};
use tetray::annotate;
use tetray::camera::{Camera, Orbit, Projection};
use tetray::frame::ImageSize;
use tetray::image::Background;
use tetray::integrate::surfaces::{ClipPlane, Isosurface, Lighting};
use tetray::integrate::IntegratorKind;
use tetray::presets::TransferFile;
use tetray::render::{DegenerateFix, RenderControl, RenderOptions, TileReport};
use tetray::state::ViewState;
use tetray::{Mesh, RenderError, Scene};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum IntegratorArg {
    /// Exact emission-absorption, split at every transfer-function node (default).
    Exact,
    /// The seed paper's section 2.5 formula, as printed.
    Bunyk,
    /// Maximum intensity projection (exact per cell).
    Mip,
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

/// The options a state file fixes, so that they cannot be given with `--state`.
const STATE_FIXES: [&str; 26] = [
    "scalar",
    "frames",
    "azimuth",
    "elevation",
    "roll",
    "zoom",
    "ortho",
    "view_angle",
    "position",
    "focal",
    "up",
    "tf",
    "tf_preset",
    "colormap",
    "range",
    "log_scale",
    "opacity_scale",
    "unit_distance",
    "integrator",
    "early_termination",
    "iso",
    "shade",
    "clip",
    "colorbar",
    "outline",
    "background",
];

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Mesh file (.vtk, .vtu, .off, or a PLOT3D grid with --q). Without one, the built-in default dataset.
    pub mesh: Option<PathBuf>,
    /// PLOT3D solution (Q) file to go with a PLOT3D grid.
    #[arg(long, value_name = "FILE")]
    pub q: Option<PathBuf>,
    /// Field to render (default: the mesh's first field; PLOT3D: density).
    #[arg(long, value_name = "NAME")]
    pub scalar: Option<String>,
    /// Output PNG (with --frames N: NAME_000.png, NAME_001.png, ...).
    #[arg(short, long, default_value = "tetray.png", value_name = "FILE")]
    pub output: PathBuf,
    /// Also write the float image (premultiplied RGBA) to this .npy or .pfm file.
    #[arg(long, value_name = "FILE")]
    pub float_output: Option<PathBuf>,
    /// Image size, WIDTHxHEIGHT or a single number for a square (default 512x512, or the state's).
    #[arg(long, value_parser = parse_size)]
    pub size: Option<ImageSize>,
    /// Render the view a state file describes (written by `tetray view`, `--save-state` or the Python
    /// package): camera, field, transfer function, modes, background and annotations. `--size` may
    /// change its size; the options it fixes cannot be given with it.
    #[arg(long, value_name = "FILE", conflicts_with_all = STATE_FIXES)]
    pub state: Option<PathBuf>,
    /// Write the state of the (first) frame to FILE, for `--state`, `tetray view` or Python.
    #[arg(long, value_name = "FILE")]
    pub save_state: Option<PathBuf>,
    /// Keep the file's point and cell numbering: skips Prep I's spatial reordering, which makes the walk
    /// faster on meshes numbered without regard to space and never changes the image beyond rounding.
    #[arg(long)]
    pub no_reorder: bool,
    /// Render an orbit of N views (azimuth steps of 360/N degrees), doing Prep I once.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub frames: u32,
    /// Camera azimuth about the view-up axis, degrees.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    pub azimuth: f64,
    /// Camera elevation, degrees.
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
    pub elevation: f64,
    /// Camera roll about the view direction, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub roll: f64,
    /// Zoom factor (> 1 magnifies).
    #[arg(long, default_value_t = 1.0)]
    pub zoom: f64,
    /// Orthographic instead of perspective projection.
    #[arg(long)]
    pub ortho: bool,
    /// Perspective view angle (full, vertical), degrees.
    #[arg(long, default_value_t = 30.0)]
    pub view_angle: f64,
    /// Explicit camera position X,Y,Z (needs --focal; overrides azimuth/elevation/roll).
    #[arg(long, value_parser = parse_vec3, allow_negative_numbers = true)]
    pub position: Option<[f64; 3]>,
    /// Explicit focal point X,Y,Z.
    #[arg(long, value_parser = parse_vec3, allow_negative_numbers = true)]
    pub focal: Option<[f64; 3]>,
    /// Explicit view-up vector X,Y,Z (default 0,1,0).
    #[arg(long, value_parser = parse_vec3, allow_negative_numbers = true)]
    pub up: Option<[f64; 3]>,
    #[command(flatten)]
    pub transfer: TransferArgs,
    /// Opacity unit distance in world units (default: bounding-box diagonal / 100).
    #[arg(long)]
    pub unit_distance: Option<f64>,
    /// Integrator.
    #[arg(long, value_enum, default_value_t = IntegratorArg::Exact)]
    pub integrator: IntegratorArg,
    /// Stop each ray once its opacity reaches T (default 0.999 when given without a value).
    #[arg(long, value_name = "T", num_args = 0..=1, default_missing_value = "0.999")]
    pub early_termination: Option<f64>,
    /// An isosurface VALUE[:R,G,B[:OPACITY]] (data units; colour in [0, 1], default white; opacity in [0, 1],
    /// default 0.5), shaded with the cell gradient and composited in depth order with the volume. Repeatable.
    #[arg(long, value_name = "SPEC", value_parser = parse_iso, allow_negative_numbers = true)]
    pub iso: Vec<Isosurface>,
    /// Gradient lighting of the volume with a headlight (shaded volume rendering).
    #[arg(long)]
    pub shade: bool,
    /// A clipping plane PX,PY,PZ:NX,NY,NZ (a point and a normal, world coordinates); the side the normal
    /// points to is kept. Repeatable.
    #[arg(long, value_name = "PLANE", value_parser = parse_plane, allow_negative_numbers = true)]
    pub clip: Vec<ClipPlane>,
    /// Draw a colour bar with the scalar range and the field's name into the PNG.
    #[arg(long)]
    pub colorbar: bool,
    /// Draw the mesh's bounding box into the PNG.
    #[arg(long)]
    pub outline: bool,
    /// The seed paper's remedies for degenerate pixels, for comparison only (tetray needs none).
    #[arg(long, value_enum, default_value_t = DegenerateArg::None)]
    pub degenerate_fix: DegenerateArg,
    /// Background colour R,G,B in [0, 1], or `transparent` for a PNG with alpha.
    #[arg(long, default_value = "0,0,0", value_parser = parse_background)]
    pub background: Background,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Render coarse to fine (as an interactive viewer does; the image is the same).
    #[arg(long)]
    pub progressive: bool,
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

fn parse_size(s: &str) -> Result<ImageSize, String> {
    let parse = |t: &str| t.trim().parse::<u32>().map_err(|_| format!("'{t}' is not a whole number of pixels"));
    let (w, h) = match s.split_once(['x', 'X']) {
        Some((w, h)) => (parse(w)?, parse(h)?),
        None => {
            let n = parse(s)?;
            (n, n)
        }
    };
    if w == 0 || h == 0 || w > 32768 || h > 32768 {
        return Err(format!("image size {w}x{h} must be between 1x1 and 32768x32768"));
    }
    Ok(ImageSize { width: w, height: h })
}

fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').collect();
    let [x, y, z] = parts[..] else { return Err(format!("'{s}' is not X,Y,Z")) };
    let p =
        |t: &str| t.trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or(format!("'{t}' is not a finite number"));
    Ok([p(x)?, p(y)?, p(z)?])
}

fn parse_iso(s: &str) -> Result<Isosurface, String> {
    let parts: Vec<&str> = s.split(':').collect();
    if parts.is_empty() || parts.len() > 3 {
        return Err(format!("'{s}' is not VALUE[:R,G,B[:OPACITY]]"));
    }
    let value = parts[0]
        .trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or(format!("'{}' is not a finite iso-value", parts[0]))?;
    let rgb = match parts.get(1) {
        Some(c) => parse_vec3(c)?,
        None => [1.0; 3],
    };
    if rgb.iter().any(|c| !(0.0..=1.0).contains(c)) {
        return Err(format!("isosurface colour in '{s}' must have components in [0, 1]"));
    }
    let opacity = match parts.get(2) {
        Some(o) => o.trim().parse::<f64>().map_err(|_| format!("'{o}' is not a number"))?,
        None => 0.5,
    };
    if !(0.0..=1.0).contains(&opacity) {
        return Err(format!("isosurface opacity {opacity} must be in [0, 1]"));
    }
    Ok(Isosurface { value, rgb, opacity })
}

fn parse_plane(s: &str) -> Result<ClipPlane, String> {
    let Some((point, normal)) = s.split_once(':') else { return Err(format!("'{s}' is not PX,PY,PZ:NX,NY,NZ")) };
    let (point, normal) = (parse_vec3(point)?, parse_vec3(normal)?);
    if normal == [0.0; 3] {
        return Err(format!("clip plane '{s}' has a zero normal"));
    }
    Ok(ClipPlane { point, normal })
}

fn parse_background(s: &str) -> Result<Background, String> {
    if s.eq_ignore_ascii_case("transparent") {
        return Ok(Background::Transparent);
    }
    let c = parse_vec3(s)?;
    if c.iter().any(|v| !(0.0..=1.0).contains(v)) {
        return Err(format!("background '{s}' must have components in [0, 1]"));
    }
    Ok(Background::Color(c))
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

/// Reads the mesh (or builds the default one) and returns it with its name and read time.
pub fn load_mesh(mesh: Option<&Path>, q: Option<&Path>) -> Result<(Mesh, String, Duration), CliError> {
    let start = Instant::now();
    match mesh {
        None => {
            if q.is_some() {
                return Err(fail("--q needs a PLOT3D grid file as the mesh"));
            }
            Ok((tetray::structured::default_dataset(), "default dataset".to_string(), start.elapsed()))
        }
        Some(path) => {
            let options = tetray_io::ReadOptions { q_file: q.map(Path::to_path_buf) };
            let mesh = tetray_io::read(path, &options)?;
            Ok((mesh, path.display().to_string(), start.elapsed()))
        }
    }
}

/// Reads a state file; errors name the file and the place in it.
fn read_state(path: &Path) -> Result<ViewState, CliError> {
    let text = std::fs::read_to_string(path).map_err(|e| fail(format!("cannot read {}: {e}", path.display())))?;
    ViewState::parse(&text).map_err(|e| fail(format!("{}: {e}", path.display())))
}

/// The camera of frame `frame` of `args`'s orbit (or its explicit placement).
fn camera_of(args: &RenderArgs, bounds: &tetray::mesh::Bounds, frame: u32) -> Result<Camera, CliError> {
    Ok(match (args.position, args.focal) {
        (Some(position), Some(focal)) => {
            let projection = if args.ortho {
                Projection::Orthographic { parallel_scale: 0.5 * bounds.diagonal() / args.zoom }
            } else {
                Projection::Perspective { view_angle_deg: args.view_angle }
            };
            Camera::look_at(position, focal, args.up.unwrap_or([0.0, 1.0, 0.0]), projection)?
        }
        _ => {
            let orbit = Orbit {
                azimuth_deg: args.azimuth + 360.0 * frame as f64 / args.frames as f64,
                elevation_deg: args.elevation,
                roll_deg: args.roll,
                zoom: args.zoom,
                orthographic: args.ortho,
                view_angle_deg: args.view_angle,
            };
            Camera::orbit(bounds, &orbit)?
        }
    })
}

/// The state of frame `frame`: the state file's (with `--size`), or the one the options describe.
fn state_of(
    args: &RenderArgs,
    from_file: Option<&ViewState>,
    transfer: &TransferFile,
    field: &str,
    bounds: &tetray::mesh::Bounds,
    frame: u32,
) -> Result<ViewState, CliError> {
    if let Some(state) = from_file {
        let mut state = state.clone();
        if let Some(size) = args.size {
            state.size = size;
        }
        return Ok(state);
    }
    Ok(ViewState {
        field: Some(field.to_string()),
        size: args.size.unwrap_or(ImageSize { width: 512, height: 512 }),
        camera: camera_of(args, bounds, frame)?,
        transfer: transfer.clone(),
        unit_distance: args.unit_distance,
        options: RenderOptions {
            integrator: match args.integrator {
                IntegratorArg::Exact => IntegratorKind::Exact,
                IntegratorArg::Bunyk => IntegratorKind::Bunyk,
                IntegratorArg::Mip => IntegratorKind::Mip,
            },
            isosurfaces: args.iso.clone(),
            lighting: args.shade.then(Lighting::default),
            clip_planes: args.clip.clone(),
            early_termination: args.early_termination,
            ..RenderOptions::default()
        },
        background: args.background,
        colorbar: args.colorbar,
        outline: args.outline,
        ui: serde_json::Value::Null,
    })
}

pub fn run(args: &RenderArgs) -> Result<(), CliError> {
    if args.frames == 0 {
        return Err(fail("--frames must be at least 1"));
    }
    if let Some(t) = args.early_termination {
        if !(t > 0.0 && t <= 1.0) {
            return Err(fail(format!("--early-termination {t} must be in (0, 1]")));
        }
    }
    if matches!(args.integrator, IntegratorArg::Mip) && !args.iso.is_empty() {
        return Err(fail("--iso composites surfaces with the volume; it does not combine with --integrator mip"));
    }
    if args.position.is_some() != args.focal.is_some() {
        return Err(fail("--position and --focal go together"));
    }
    for path in [Some(&args.output), args.save_state.as_ref()].into_iter().flatten() {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            if !dir.is_dir() {
                return Err(fail(format!("output directory {} does not exist", dir.display())));
            }
        }
    }
    // A bad state or transfer-function file fails before the mesh is read.
    let from_file = args.state.as_deref().map(read_state).transpose()?;
    let png_output = args.output.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"));
    let annotated = match &from_file {
        Some(s) => s.colorbar || s.outline,
        None => args.colorbar || args.outline,
    };
    if annotated && !png_output {
        return Err(fail("a colour bar or outline (--colorbar, --outline) draws into a PNG: give -o a .png file"));
    }
    let transfer = match &from_file {
        Some(s) => s.transfer.clone(),
        None => args.transfer.load()?.0,
    };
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
    let (mut mesh, name, read_time) = load_mesh(args.mesh.as_deref(), args.q.as_deref())?;
    let scalar = match &from_file {
        Some(s) => s.field.as_deref(),
        None => args.scalar.as_deref(),
    };
    let field = choose_field(&mesh, scalar, &name)?.name.clone();
    // Errors in the view (an empty range, a bad camera) name the mesh and come before Prep I.
    let bounds = mesh.bounds();
    state_of(args, from_file.as_ref(), &transfer, &field, &bounds, 0)?
        .resolve(&mesh)
        .map_err(|e| fail(format!("{name}: {e}")))?;
    // Only the rendered field is needed from here on (a PLOT3D solution brings seven).
    mesh.retain_fields(|f| f.name == field);
    let (scene, reorder_time) = if args.no_reorder {
        (Scene::new(mesh), std::time::Duration::ZERO)
    } else {
        match Scene::new_reordered(mesh) {
            Ok((scene, reordering)) => (Ok(scene), reordering.time),
            Err(e) => (Err(e), std::time::Duration::ZERO),
        }
    };
    let scene = scene.map_err(|e| fail(format!("{name}: {e}")))?;
    let mut rows = Vec::new();
    for frame in 0..args.frames {
        if interrupt::interrupted() {
            return Err(Box::new(Interrupted));
        }
        let state = state_of(args, from_file.as_ref(), &transfer, &field, &bounds, frame)?;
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
    }
    if let Some(path) = &args.stats_json {
        tetray::image::write_atomically(path, stats::to_json(&scene, &rows).as_bytes())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_vectors_parse_or_explain() {
        assert_eq!(parse_size("640x480").unwrap(), ImageSize { width: 640, height: 480 });
        assert_eq!(parse_size("128").unwrap(), ImageSize { width: 128, height: 128 });
        assert!(parse_size("0x10").is_err());
        assert!(parse_size("axb").unwrap_err().contains("'a'"));
        assert_eq!(parse_vec3("1,-2,3.5").unwrap(), [1.0, -2.0, 3.5]);
        assert!(parse_vec3("1,2").is_err());
        assert!(parse_vec3("1,2,nan").is_err());
        assert_eq!(parse_background("transparent").unwrap(), Background::Transparent);
        assert_eq!(parse_iso("0.5").unwrap(), Isosurface { value: 0.5, rgb: [1.0; 3], opacity: 0.5 });
        assert_eq!(parse_iso("-2:1,0,0:1").unwrap(), Isosurface { value: -2.0, rgb: [1.0, 0.0, 0.0], opacity: 1.0 });
        assert!(parse_iso("1:2,0,0").is_err() && parse_iso("1:1,0,0:1.5").is_err() && parse_iso("x").is_err());
        assert_eq!(
            parse_plane("0,0,1:0,0,-1").unwrap(),
            ClipPlane { point: [0.0, 0.0, 1.0], normal: [0.0, 0.0, -1.0] }
        );
        assert!(parse_plane("0,0,1").is_err() && parse_plane("0,0,1:0,0,0").is_err());
        assert!(parse_background("2,0,0").is_err());
    }

    #[test]
    fn orbit_frames_are_numbered() {
        assert_eq!(numbered(Path::new("a/b.png"), 3, 10), PathBuf::from("a/b_003.png"));
        assert_eq!(numbered(Path::new("b.png"), 0, 1), PathBuf::from("b.png"));
        assert_eq!(numbered(Path::new("b.png"), 12, 2000), PathBuf::from("b_0012.png"));
    }
}
