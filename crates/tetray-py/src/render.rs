//! Rendering from Python: the GIL is released for the whole frame, the engine renders on a scoped thread
//! (with rayon over all cores), and the calling thread polls a tile counter, re-attaching to Python every
//! `poll_interval` to call the progress callback and to check for signals. An exception there (Ctrl-C's
//! KeyboardInterrupt, or one the callback raises) sets the cancel flag; the engine stops at its next tile
//! and the exception is raised.

use crate::errors::Cancelled;
use crate::{value_error, Camera, CancelToken, Mesh, TransferFunction};
use numpy::ndarray::Array3;
use numpy::PyArray3;
use pyo3::exceptions::{PyMemoryError, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::Duration;
use tetray::defaults::{FieldChoice, TransferRequest};
use tetray::frame::ImageSize;
use tetray::integrate::surfaces::{ClipPlane, Isosurface, Lighting, Normals};
use tetray::integrate::IntegratorKind;
use tetray::render::{DegenerateFix, RenderControl, RenderOptions, TileReport};
use tetray::{RenderError, RenderSettings, Rendered};

/// Premultiplied RGBA pixels as a (h, w, 4) float32 array, without copying them.
fn image_array(py: Python<'_>, image: tetray::image::Image) -> PyResult<Bound<'_, PyArray3<f32>>> {
    let (w, h) = (image.width as usize, image.height as usize);
    let mut pixels = std::mem::ManuallyDrop::new(image.pixels);
    let (ptr, len, cap) = (pixels.as_mut_ptr(), pixels.len(), pixels.capacity());
    // SAFETY: `[f32; 4]` has the size of four `f32`s and their alignment, so the allocation is a valid
    // `Vec<f32>` of four times the length and capacity; `pixels` is not used or dropped after this.
    let flat = unsafe { Vec::from_raw_parts(ptr as *mut f32, len * 4, cap * 4) };
    let array = Array3::from_shape_vec((h, w, 4), flat).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(PyArray3::from_owned_array(py, array))
}

fn stats_dict<'py>(
    py: Python<'py>,
    mesh: &Mesh,
    settings: &RenderSettings,
    field: &str,
    rendered: &Rendered,
) -> PyResult<Bound<'py, PyDict>> {
    let s = &rendered.stats;
    let scene = mesh.scene();
    let d = PyDict::new(py);
    let threads = rayon::current_num_threads();
    d.set_item("width", settings.size.width)?;
    d.set_item("height", settings.size.height)?;
    d.set_item("points", scene.mesh.points().len())?;
    d.set_item("tets", scene.mesh.tets().len())?;
    d.set_item("read_s", mesh.read_s())?;
    d.set_item("connectivity_s", scene.connectivity_time.as_secs_f64())?;
    d.set_item("prep2_s", s.prep2.as_secs_f64())?;
    d.set_item("ray_casting_s", s.ray_casting.as_secs_f64())?;
    d.set_item("rays", s.rays.rays)?;
    d.set_item("active_pixels", s.rays.active_pixels)?;
    d.set_item("cell_steps", s.rays.cell_steps)?;
    d.set_item(
        "steps_per_second_per_core",
        s.rays.cell_steps as f64 / s.ray_casting.as_secs_f64().max(1e-9) / threads as f64,
    )?;
    d.set_item("tie_rays", s.rays.tie_rays)?;
    d.set_item("exact_rays", s.rays.exact_rays)?;
    d.set_item("planar_rays", s.rays.planar_rays)?;
    d.set_item("failed_rays", s.rays.failed_rays)?;
    d.set_item("nan_segments", s.rays.nan_segments)?;
    d.set_item("fixed_pixels", s.rays.fixed_pixels)?;
    d.set_item("visible_boundary_faces", s.visible_boundary_faces)?;
    d.set_item("entries", s.entry_count)?;
    d.set_item("frame_bytes", s.frame_bytes)?;
    d.set_item("bytes_per_tet", scene.bytes_per_tet())?;
    d.set_item("peak_rss_bytes", tetray::memory::peak_rss_bytes())?;
    d.set_item("threads", threads)?;
    d.set_item("integrator", format!("{:?}", settings.options.integrator).to_lowercase())?;
    d.set_item("scalar", field)?;
    d.set_item("warnings", mesh.warnings.clone())?;
    if let Some(m) = s.mapping {
        d.set_item("range", (m.lo, m.hi))?;
        d.set_item("unit_distance", m.unit_distance)?;
    }
    Ok(d)
}

/// Renders one frame of `mesh`; returns `(rgba, stats)` with `rgba` a (height, width, 4) float32 array of
/// premultiplied colour and opacity and `stats` the CLI's `--stats-json` figures.
///
/// `scalar` None and `transfer` None take the CLI's defaults (`tetray::defaults`: the first field that
/// varies, a transfer function made from its histogram, the uniform medium when no field varies). `progress`
/// is called on this thread as `progress(tiles_done, tiles_total)` whenever the count has changed, at most
/// every `poll_interval` seconds, and when the render ends (all tiles, or fewer if it was stopped). Raises ValueError (the CLI's message), `Cancelled`
/// when `cancel` was set, KeyboardInterrupt on Ctrl-C, or whatever `progress` raised.
#[pyfunction]
#[pyo3(signature = (mesh, camera, transfer, width, height, scalar = None, state = None, integrator = "exact", range = None, unit_distance = None, early_termination = None, progressive = false, tile_size = 16, isosurfaces = Vec::new(), shade = false, lighting = None, normals = "smooth", clip_planes = Vec::new(), degenerate_fix = "none", progress = None, cancel = None, poll_interval = 0.02, backend = "cpu"))]
#[allow(clippy::too_many_arguments)]
pub fn render<'py>(
    py: Python<'py>,
    mesh: &Mesh,
    camera: &Camera,
    transfer: Option<&TransferFunction>,
    width: u32,
    height: u32,
    scalar: Option<String>,
    state: Option<String>,
    integrator: &str,
    range: Option<(f64, f64)>,
    unit_distance: Option<f64>,
    early_termination: Option<f64>,
    progressive: bool,
    tile_size: u32,
    isosurfaces: Vec<(f64, [f64; 3], f64)>,
    shade: bool,
    lighting: Option<(f64, f64, f64, f64)>,
    normals: &str,
    clip_planes: Vec<([f64; 3], [f64; 3])>,
    degenerate_fix: &str,
    progress: Option<Py<PyAny>>,
    cancel: Option<&CancelToken>,
    poll_interval: f64,
    backend: &str,
) -> PyResult<(Bound<'py, PyArray3<f32>>, Bound<'py, PyDict>)> {
    if !matches!(backend, "cpu" | "gpu") {
        return Err(value_error(format!("backend must be 'cpu' or 'gpu', not '{backend}'")));
    }
    let integrator = match integrator {
        "exact" => IntegratorKind::Exact,
        "bunyk" => IntegratorKind::Bunyk,
        "mip" => IntegratorKind::Mip,
        other => return Err(value_error(format!("integrator must be 'exact', 'bunyk' or 'mip', not '{other}'"))),
    };
    let normals = match normals {
        "smooth" => Normals::Smooth,
        "flat" => Normals::Flat,
        other => return Err(value_error(format!("normals must be 'smooth' or 'flat', not '{other}'"))),
    };
    let degenerate_fix = match degenerate_fix {
        "none" => DegenerateFix::None,
        "average" => DegenerateFix::Average,
        "supersample" => DegenerateFix::Supersample,
        other => {
            return Err(value_error(format!(
                "degenerate_fix must be 'none', 'average' or 'supersample', not '{other}'"
            )))
        }
    };
    // The CLI's checks of --iso and --clip.
    if integrator == IntegratorKind::Mip && !isosurfaces.is_empty() {
        return Err(value_error(
            "isosurfaces are composited with the volume; they do not combine with integrator 'mip'",
        ));
    }
    let mut surfaces = Vec::with_capacity(isosurfaces.len());
    for (value, rgb, opacity) in isosurfaces {
        if !value.is_finite() {
            return Err(value_error(format!("'{value}' is not a finite iso-value")));
        }
        if rgb.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return Err(value_error(format!("isosurface colour {rgb:?} must have components in [0, 1]")));
        }
        if !(0.0..=1.0).contains(&opacity) {
            return Err(value_error(format!("isosurface opacity {opacity} must be in [0, 1]")));
        }
        surfaces.push(Isosurface { value, rgb, opacity });
    }
    let mut planes = Vec::with_capacity(clip_planes.len());
    for (point, normal) in clip_planes {
        if point.iter().chain(&normal).any(|c| !c.is_finite()) {
            return Err(value_error(format!("clip plane {point:?}:{normal:?} has a non-finite component")));
        }
        if normal == [0.0; 3] {
            return Err(value_error(format!("clip plane {point:?}:{normal:?} has a zero normal")));
        }
        planes.push(ClipPlane { point, normal });
    }
    // `--shade` is the engine's default headlight; `lighting` gives its four constants.
    let lighting = match lighting {
        Some((ambient, diffuse, specular, shininess)) => Some(Lighting { ambient, diffuse, specular, shininess }),
        None => shade.then(Lighting::default),
    };
    if let Some(t) = early_termination {
        if !(t > 0.0 && t <= 1.0) {
            return Err(value_error(format!("early_termination {t} must be in (0, 1]")));
        }
    }
    if tile_size == 0 {
        return Err(value_error("tile_size must be at least 1"));
    }
    if !(poll_interval.is_finite() && poll_interval > 0.0) {
        return Err(value_error(format!("poll_interval {poll_interval} must be finite and > 0")));
    }
    let scene = mesh.scene();
    // The CLI's defaults (`tetray::defaults`): the first field that varies, and without a transfer
    // function the one made from its histogram (or the uniform medium when no field varies).
    let choice = match &scalar {
        Some(name) => FieldChoice::Field { name: name.clone(), note: None },
        None => tetray::defaults::choose_field(&scene.mesh, None).map_err(|e| value_error(mesh.prefixed(e)))?,
    };
    let mut settings = RenderSettings::new(camera.inner, ImageSize { width, height });
    settings.field = Some(choice.field().to_string());
    let uniform = matches!(choice, FieldChoice::Uniform { .. });
    let mut range = range;
    match transfer {
        Some(t) if !uniform => settings.transfer = t.inner.clone(),
        _ if state.is_some() => {}
        _ => {
            scene.mesh.field(choice.field()).map_err(|e| value_error(mesh.prefixed(e)))?;
            let request = TransferRequest { range, log: false, colormap: None, unit_distance };
            let file =
                tetray::defaults::transfer(&scene, &choice, &request).map_err(|e| value_error(mesh.prefixed(e)))?;
            settings.transfer = file.transfer;
            range = file.range;
        }
    }
    settings.range = range;
    settings.unit_distance = unit_distance;
    settings.options = RenderOptions {
        integrator,
        early_termination,
        progressive,
        tile_size,
        degenerate_fix,
        isosurfaces: surfaces,
        lighting,
        normals,
        clip_planes: planes,
        ..RenderOptions::default()
    };
    let mut field_name = choice.field().to_string();
    if let Some(text) = state {
        // A saved view (`tetray view`, `tetray render --save-state`): its settings replace the others,
        // resolved the way the CLI resolves them, so the pixels are the CLI's.
        let state = tetray::state::ViewState::parse(&text).map_err(|e| value_error(format!("state: {e}")))?;
        let resolved = state.resolve(&scene.mesh).map_err(|e| value_error(mesh.prefixed(e)))?;
        let (progressive, tile_size, degenerate_fix) =
            (settings.options.progressive, settings.options.tile_size, settings.options.degenerate_fix);
        settings = resolved.settings;
        settings.options.progressive = progressive;
        settings.options.tile_size = tile_size;
        settings.options.degenerate_fix = degenerate_fix;
        field_name = resolved.field;
    }
    let (width, height) = (settings.size.width, settings.size.height);
    let gpu = if backend == "gpu" { Some(open_gpu()?) } else { None };

    // The engine's flag is this render's own: Ctrl-C or a failing callback must not leave the caller's
    // token set. The token is copied into it now and at every poll.
    let token = cancel.map(|c| c.flag.clone());
    let token_set = || token.as_ref().is_some_and(|t| t.load(Ordering::Relaxed));
    let cancel_flag = AtomicBool::new(token_set());
    let passes = if progressive { 4 } else { 1 };
    // The engine's total arrives with the first tile (the GPU's chunks of rays are its tiles); until then,
    // the CPU engine's count made here.
    let total = AtomicUsize::new((width.div_ceil(tile_size) as usize) * (height.div_ceil(tile_size) as usize) * passes);
    let done = AtomicUsize::new(0);
    let on_tile = |t: &TileReport<'_>| {
        total.store(t.tiles_total, Ordering::Relaxed);
        done.fetch_max(t.tiles_done, Ordering::Relaxed);
    };
    let poll = Duration::from_secs_f64(poll_interval);

    let (result, py_error) = py.detach(|| {
        std::thread::scope(|s| {
            let (tx, rx) = mpsc::channel::<()>();
            let (scene, settings, cancel_flag, on_tile) = (&scene, &settings, &cancel_flag, &on_tile);
            let worker = s.spawn(move || {
                let control = RenderControl { cancel: Some(cancel_flag), on_tile: Some(on_tile) };
                let result = match gpu {
                    None => scene.render(settings, control).map(|r| (r, None)).map_err(FrameError::Engine),
                    Some(gpu) => gpu_frame(gpu, scene, settings, control),
                };
                let _ = tx.send(());
                result
            });
            let mut py_error: Option<PyErr> = None;
            let mut reported = None;
            loop {
                let finished = !matches!(rx.recv_timeout(poll), Err(RecvTimeoutError::Timeout));
                if token_set() {
                    cancel_flag.store(true, Ordering::Relaxed);
                }
                if py_error.is_none() {
                    // Every tile's report happens before the worker's message, so a finished render's count
                    // is final: all tiles, or fewer when it was cancelled.
                    let count = (done.load(Ordering::Relaxed), total.load(Ordering::Relaxed));
                    let outcome = Python::attach(|py| -> PyResult<()> {
                        py.check_signals()?;
                        if let Some(callback) = &progress {
                            if reported != Some(count) {
                                reported = Some(count);
                                callback.call1(py, count)?;
                            }
                        }
                        Ok(())
                    });
                    if let Err(e) = outcome {
                        cancel_flag.store(true, Ordering::Relaxed);
                        py_error = Some(e);
                    }
                }
                if finished {
                    break;
                }
            }
            let result = worker.join().map_err(|panic| {
                let message = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown panic".to_string());
                format!("the renderer panicked: {message}")
            });
            (result, py_error)
        })
    });
    if let Some(e) = py_error {
        return Err(e);
    }
    let (rendered, gpu_stats) = match result.map_err(PyRuntimeError::new_err)? {
        Ok(r) => r,
        Err(FrameError::Engine(RenderError::Cancelled(c))) => return Err(Cancelled::new_err(c.to_string())),
        Err(FrameError::Engine(e @ RenderError::Memory(_))) => return Err(PyMemoryError::new_err(mesh.prefixed(e))),
        // The CLI's message: `NAME: error` for a mesh read from a file.
        Err(FrameError::Engine(e)) => return Err(value_error(mesh.prefixed(e))),
        Err(FrameError::Value(e)) => return Err(value_error(mesh.prefixed(e))),
        Err(FrameError::Runtime(e)) => return Err(PyRuntimeError::new_err(mesh.prefixed(e))),
    };
    let stats = stats_dict(py, mesh, &settings, &field_name, &rendered)?;
    if let Some(gpu_stats) = gpu_stats {
        stats.set_item("gpu", gpu_dict(py, &gpu_stats)?)?;
    }
    Ok((image_array(py, rendered.image)?, stats))
}

/// Why a frame's worker failed: the engine's error (the GPU's too, where it is one), or the GPU's own.
#[cfg_attr(not(feature = "gpu"), allow(dead_code))]
enum FrameError {
    Engine(RenderError),
    /// What the GPU back end does not render: ValueError.
    Value(String),
    /// No adapter, a device that failed: RuntimeError.
    Runtime(String),
}

#[cfg(feature = "gpu")]
type GpuBackend = tetray_gpu::Gpu;
#[cfg(feature = "gpu")]
type GpuFigures = tetray_gpu::GpuStats;
/// Without the `gpu` feature there is no GPU to hold.
#[cfg(not(feature = "gpu"))]
type GpuBackend = std::convert::Infallible;
#[cfg(not(feature = "gpu"))]
type GpuFigures = std::convert::Infallible;

/// The GPU back end ([`tetray_gpu::Gpu`], opened once per process); without the `gpu` feature, an error.
fn open_gpu() -> PyResult<&'static GpuBackend> {
    #[cfg(not(feature = "gpu"))]
    {
        Err(PyRuntimeError::new_err(
            "this tetray was built without the GPU back end (the native module's `gpu` feature)",
        ))
    }
    #[cfg(feature = "gpu")]
    {
        use std::sync::OnceLock;
        static GPU: OnceLock<Result<tetray_gpu::Gpu, String>> = OnceLock::new();
        let gpu = GPU.get_or_init(|| tetray_gpu::Gpu::new().map_err(|e| e.to_string()));
        gpu.as_ref().map_err(|e| PyRuntimeError::new_err(e.clone()))
    }
}

/// One frame on the GPU, with its figures: progressive, reported and cancellable as the CPU's.
fn gpu_frame(
    gpu: &GpuBackend,
    scene: &tetray::Scene,
    settings: &RenderSettings,
    control: RenderControl<'_>,
) -> Result<(Rendered, Option<GpuFigures>), FrameError> {
    #[cfg(not(feature = "gpu"))]
    {
        let _ = (scene, settings, control);
        match *gpu {}
    }
    #[cfg(feature = "gpu")]
    {
        let frame = gpu.upload(scene).and_then(|mesh| gpu.render_frame(&mesh, scene, settings, control));
        frame.map(|(r, s)| (r, Some(s))).map_err(|e| match e {
            tetray_gpu::GpuError::Render(e) => FrameError::Engine(e),
            e @ tetray_gpu::GpuError::Unsupported(_) => FrameError::Value(e.to_string()),
            e => FrameError::Runtime(e.to_string()),
        })
    }
}

/// `stats["gpu"]`: the adapter, the pixels handed back to the CPU, the time on each side.
fn gpu_dict<'py>(py: Python<'py>, stats: &GpuFigures) -> PyResult<Bound<'py, PyDict>> {
    #[cfg(not(feature = "gpu"))]
    {
        let _ = py;
        match *stats {}
    }
    #[cfg(feature = "gpu")]
    {
        let gpu = PyDict::new(py);
        gpu.set_item("adapter", &stats.adapter)?;
        gpu.set_item("fallback_pixels", stats.fallback_pixels)?;
        gpu.set_item("gpu_s", stats.gpu_time.as_secs_f64())?;
        gpu.set_item("cpu_s", stats.cpu_time.as_secs_f64())?;
        gpu.set_item("pass_s", stats.pass_time.map(|t| t.as_secs_f64()))?;
        gpu.set_item("dispatches", stats.dispatches)?;
        Ok(gpu)
    }
}
