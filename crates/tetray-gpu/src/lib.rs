//! # tetray-gpu: the exact walk on a GPU, every uncertain ray handed back
//!
//! A compute shader (WGSL, through wgpu: Vulkan, Metal, DX12; Mesa's lavapipe on a CPU) walks each
//! pixel's ray from cell to cell as [`tetray::walk`] does: from the entry list Prep II made on the CPU,
//! through the face shared with the next cell chosen by the signs of the ray's sides to the new cell's
//! three new edges, re-entering the mesh at the next listed face after it leaves.
//!
//! **Certificate.** Every edge side the walk needs is the 2D cross product of the edge's two vertices
//! projected along the ray (each vertex's offset from the ray at its own depth, `p - p.z d`; Aman et
//! al.'s per-ray 2D basis). A vertex is projected once per ray, when the walk meets it. The view-space
//! points and the rays go up in pieces (x and y as `hi + lo` pairs of f32; depth and the ray's direction
//! as two 12-bit pieces and an f32 rest, all within `4 u^2` of the f64 values), so that the products in a
//! projection are exact and the large cancellation of a vertex near the ray far from the eye costs
//! nothing, whether or not the driver contracts into fused multiply-adds. Each projected coordinate
//! carries a bound on its error (each sum rounds by at most `u` of itself, `u = 2^-24`), and each side a
//! bound covering its own rounding (with or without FMA), the projections' errors and flushed denormals
//! (`walk.wgsl`, `project_coord` and `side_of`). A sign larger than its bound is the sign of the CPU's
//! exact predicate on its f64 points, so a ray whose every sign is certified takes the CPU's path, cell
//! for cell. Sides are evaluated in canonical edge order (by vertex id, as the CPU does). A ray with any
//! sign inside the bound (through or next to an edge or vertex), a path longer than the mesh or more
//! than 16 exits is flagged, and the CPU engine renders that pixel: every pixel's path is the exact one.
//! [`GpuStats::fallback_pixels`] counts them.
//!
//! **Integral.** The exact integrator's model (emission `c τ`, both linear inside a cell): each segment is
//! cut at the transfer function's breakpoints, and each piece is integrated by the 8-point Gauss-Legendre
//! rule on sub-pieces of optical depth at most 1, composited front to back, in f32. A segment's length
//! comes from view depths taken relative to a point of its entry face (both parts of each pair), so a
//! small cell far from the eye keeps its length. Maximum intensity projection keeps the largest scalar
//! met. Point and cell data, perspective and orthographic views. A camera inside the mesh is walked
//! from the eye as the CPU walks it (the eye's cell first, left through the face the ray crosses ahead
//! of the eye, by the exact side of its plane the CPU computes once); an eye on a face, edge or vertex
//! (in several cells) hands every pixel to the CPU. Clipping planes cut each ray's segments to the
//! distances the CPU's shader keeps ([`RayShader::kept_distances`]). The bunyk integrator, early
//! termination, isosurfaces and lighting are refused with [`GpuError::Unsupported`] for now.
//!
//! **Structure.** The rays go in chunks (at most [`GpuOptions::chunk_rays`] each); a chunk is walked in
//! rounds of at most [`GpuOptions::step_budget`] cell steps per ray, each ray resuming where the last
//! round left it, so that no dispatch runs long enough for a driver to kill it. After each chunk its
//! fallback rays are cast on the CPU and [`RenderControl::on_tile`] hears of its pixels; a progressive
//! frame walks the coarse pixels first (the CPU's passes), and [`RenderControl::cancel`] stops it
//! between rounds. A cell is one 32-byte record (its vertices and neighbours), a point two 16-byte
//! ones; either array, when larger than one storage binding of the adapter, is split over up to four.
//!
//! **Modules.** `walk.wgsl` is the shader; `layout` builds what it reads on the CPU (points in pieces,
//! cell records, each chunk's rays and entry lists, the dispatch words); `chunks` orders the rays and
//! cuts them into chunks; `dispatch` runs a frame's rounds; this file holds the API.
//!
//! ```no_run
//! use tetray::camera::{Camera, Orbit};
//! use tetray::frame::ImageSize;
//! use tetray::integrate::IntegratorKind;
//! use tetray::{RenderSettings, Scene};
//!
//! let scene = Scene::new(tetray::structured::default_dataset()).unwrap();
//! let camera = Camera::orbit(&scene.mesh.bounds(), &Orbit::default()).unwrap();
//! let mut settings = RenderSettings::new(camera, ImageSize { width: 256, height: 256 });
//! settings.options.integrator = IntegratorKind::Exact;
//! let gpu = tetray_gpu::Gpu::new().unwrap(); // an error naming what is missing where there is no adapter
//! let (image, stats) = gpu.render(&scene, &settings).unwrap();
//! println!("{} of {} pixels on the CPU", stats.fallback_pixels, image.pixels.len());
//! ```

mod chunks;
mod dispatch;
mod layout;

use chunks::{bounding_rect, pixel_order, split_chunks};
use dispatch::{Walk, STATE_BYTES};
use layout::{cell_records, eye_words, most_entries, pair, pieces, ray_xy, too_far, transfer_intervals, FrameParams};
use rayon::prelude::*;
use std::time::{Duration, Instant};
use tetray::frame::{AnyRay, Frame};
use tetray::image::Image;
use tetray::integrate::{AnyIntegrator, Integrator, IntegratorKind, PixelLight, Shading};
use tetray::render::{Cancelled, RayShader, RenderControl, TileReport};
use tetray::walk::Scalars;
use tetray::{RenderError, RenderSettings, Scene};
use wgpu::util::DeviceExt;

/// Why the GPU could not render a frame.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter: no GPU, or no Vulkan/Metal/DX12 driver (on Linux without a GPU, Mesa's lavapipe:
    /// Debian's `mesa-vulkan-drivers`).
    #[error(
        "no GPU adapter found ({0}); on Linux without a GPU, install Mesa's lavapipe (Debian: mesa-vulkan-drivers)"
    )]
    NoAdapter(String),
    #[error("the GPU adapter {adapter} refused a device: {message}")]
    Device { adapter: String, message: String },
    #[error("the GPU back end does not render {0} yet")]
    Unsupported(&'static str),
    #[error("the mesh is too large for this adapter ({bytes} bytes of {what}, at most {limit})")]
    TooLarge { what: &'static str, bytes: u64, limit: u64 },
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error("the GPU failed: {0}")]
    Failed(String),
}

/// What a GPU frame did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GpuStats {
    /// The adapter (name and driver).
    pub adapter: String,
    /// Pixels whose ray the GPU could not certify, rendered by the CPU engine.
    pub fallback_pixels: usize,
    /// Cell steps of the rays the GPU finished.
    pub gpu_cell_steps: u64,
    /// Uploading, the walk's dispatches and the read-backs, as the CPU saw them.
    pub gpu_time: Duration,
    /// The walk's compute passes as the GPU timed them (timestamp queries), where the adapter has them.
    pub pass_time: Option<Duration>,
    /// Chunks of rays, and dispatches (rounds of all chunks together).
    pub chunks: usize,
    pub dispatches: usize,
    /// Storage bindings the cells and the points went up in (more than one where an array is larger
    /// than the adapter's largest binding).
    pub cell_parts: usize,
    pub point_parts: usize,
    /// The CPU's share: Prep II before, the fallback rays and the colours after.
    pub cpu_time: Duration,
}

/// How the GPU splits its work.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GpuOptions {
    /// Rays per chunk: the unit of progress reports, of cancelling, and of the per-ray buffers' size.
    pub chunk_rays: u32,
    /// Cell steps per ray in one dispatch; a ray still walking after them resumes in the next round.
    pub step_budget: u32,
    /// The largest storage binding to use, at most the adapter's (`None`: the adapter's). Smaller
    /// values split the mesh over more bindings (the tests force this).
    pub max_binding: Option<u64>,
}

impl Default for GpuOptions {
    fn default() -> Self {
        GpuOptions { chunk_rays: 1 << 18, step_budget: 1 << 12, max_binding: None }
    }
}

/// A scene's cells on the GPU ([`Gpu::upload`]): uploaded once, they serve every frame of that scene
/// (only the points, in view space, go up per frame).
pub struct GpuMesh {
    cells: Vec<wgpu::Buffer>,
    cell_shift: u32,
    boundary: wgpu::Buffer,
    parts: usize,
    /// The scene's cell array (address and length), to refuse a frame of another scene. Only a check
    /// against mix-ups: a scene rebuilt in the same place with as many cells would pass it, so callers
    /// upload again whenever they make a new scene.
    tets: (usize, usize),
}

impl GpuMesh {
    /// Storage bindings the cells went up in.
    pub fn cell_parts(&self) -> usize {
        self.parts
    }

    fn check(&self, scene: &Scene) -> Result<(), GpuError> {
        let tets = scene.mesh.tets();
        if (tets.as_ptr() as usize, tets.len()) != self.tets {
            return Err(GpuError::Failed("this GpuMesh was uploaded from another scene".into()));
        }
        Ok(())
    }
}

/// A GPU device ready for frames.
pub struct Gpu {
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter: String,
    walk: wgpu::ComputePipeline,
    probe: wgpu::ComputePipeline,
    max_binding: u64,
    timestamps: bool,
    options: GpuOptions,
}

/// Per pixel, from the shader: status, steps, hash of the cell sequence, the largest scalar's bits.
pub const DONE: u32 = 0;
pub const EMPTY: u32 = 1;
pub const FALLBACK: u32 = 2;

/// Parts a cell or point array may be split over (bindings 1-4 and 5-8 of walk.wgsl).
const PARTS: usize = 4;

impl Gpu {
    /// The first adapter wgpu finds (any backend, a discrete GPU preferred), with its device.
    pub fn new() -> Result<Gpu, GpuError> {
        Gpu::with_options(GpuOptions::default())
    }

    /// [`Gpu::new`] with chunks, step budget and binding size of one's own.
    pub fn with_options(options: GpuOptions) -> Result<Gpu, GpuError> {
        if options.chunk_rays == 0 || options.step_budget == 0 {
            return Err(GpuError::Failed("chunk_rays and step_budget must be at least 1".into()));
        }
        pollster::block_on(Gpu::open(options))
    }

    async fn open(options: GpuOptions) -> Result<Gpu, GpuError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let request = wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            ..Default::default()
        };
        let adapter = instance.request_adapter(&request).await.map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let name = format!("{} ({:?}, {})", info.name, info.backend, info.driver);
        let limits = adapter.limits();
        let timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let descriptor = wgpu::DeviceDescriptor {
            label: Some("tetray"),
            required_limits: limits.clone(),
            required_features: if timestamps { wgpu::Features::TIMESTAMP_QUERY } else { wgpu::Features::empty() },
            ..Default::default()
        };
        let (device, queue) = adapter
            .request_device(&descriptor)
            .await
            .map_err(|e| GpuError::Device { adapter: name.clone(), message: e.to_string() })?;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("walk.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("walk.wgsl").into()),
        });
        let pipeline = |entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: None,
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let (walk, probe) = (pipeline("main"), pipeline("probe"));
        let adapter_binding = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        let max_binding = options.max_binding.map_or(adapter_binding, |m| m.clamp(64, adapter_binding));
        Ok(Gpu { device, queue, adapter: name, walk, probe, max_binding, timestamps, options })
    }

    /// The adapter's name, backend and driver.
    pub fn adapter(&self) -> &str {
        &self.adapter
    }

    /// Renders one frame: the walk on the GPU, the rays it hands back on the CPU. Supports what the
    /// module documentation says; anything else is [`GpuError::Unsupported`].
    pub fn render(&self, scene: &Scene, settings: &RenderSettings) -> Result<(Image, GpuStats), GpuError> {
        self.render_with(scene, settings, RenderControl::default())
    }

    /// [`Gpu::render`], progressive when the settings ask for it (the coarse pixels first), with a report
    /// per chunk of rays to `control.on_tile` and a stop at the next round once `control.cancel` is set
    /// ([`GpuError::Render`] of [`RenderError::Cancelled`]).
    pub fn render_with(
        &self,
        scene: &Scene,
        settings: &RenderSettings,
        control: RenderControl<'_>,
    ) -> Result<(Image, GpuStats), GpuError> {
        refuse_unsupported(settings)?;
        let start = Instant::now();
        let mesh = self.upload(scene)?;
        let upload = start.elapsed();
        let (image, mut stats) = self.render_uploaded(&mesh, scene, settings, control)?;
        stats.gpu_time += upload;
        Ok((image, stats))
    }

    /// The scene's cells and their neighbours on the GPU, for [`Gpu::render_uploaded`]'s frames.
    pub fn upload(&self, scene: &Scene) -> Result<GpuMesh, GpuError> {
        let (cells, cell_shift) = self.parts("cells", &cell_records(&scene.mesh, &scene.topology))?;
        let boundary: Vec<u32> =
            scene.topology.boundary_faces().iter().map(|b| b.cell << 2 | u32::from(b.face)).collect();
        let tets = scene.mesh.tets();
        Ok(GpuMesh {
            parts: (2 * tets.len()).div_ceil(1 << cell_shift),
            cells,
            cell_shift,
            boundary: self.storage("boundary faces", bytemuck::cast_slice(&boundary))?,
            tets: (tets.as_ptr() as usize, tets.len()),
        })
    }

    /// [`Gpu::render_with`] on cells uploaded before ([`Gpu::upload`] of the same scene; another scene's
    /// is an error): what a sequence of frames of one scene calls.
    pub fn render_uploaded(
        &self,
        mesh: &GpuMesh,
        scene: &Scene,
        settings: &RenderSettings,
        control: RenderControl<'_>,
    ) -> Result<(Image, GpuStats), GpuError> {
        mesh.check(scene)?;
        refuse_unsupported(settings)?;
        let o = &settings.options;
        check_cancel(control)?;
        let cpu_start = Instant::now();
        let (scalars, mapping) = scene.mapping(settings)?;
        let values = match scalars {
            Scalars::Point(v) | Scalars::Cell(v) => v,
        };
        if values.iter().any(|v| v.is_nan()) {
            return Err(GpuError::Unsupported("fields with NaN values"));
        }
        let frame = Frame::new(&scene.mesh, &scene.topology, &settings.camera, settings.size);
        let (w, h) = (settings.size.width, settings.size.height);
        let integrator = AnyIntegrator::new(o.integrator, Shading { transfer: &settings.transfer, mapping });
        let shader = RayShader::new(&frame, scalars, &integrator, o, None);
        let mut image = Image::try_new(w, h).map_err(RenderError::from)?;
        let mut stats = GpuStats { adapter: self.adapter.clone(), ..Default::default() };
        let order = pixel_order(w, h, o.progressive);
        let on_gpu = frame.eye_cells().len() <= 1 && !too_far(&frame);
        let mut walk = if on_gpu { Some(self.start_walk(mesh, &frame, scalars, settings, &mapping)?) } else { None };
        if let Some(walk) = &walk {
            (stats.cell_parts, stats.point_parts) = (mesh.parts, walk.point_parts);
        }
        let chunk = self.chunk_rays();
        let chunks = split_chunks(&order, chunk, w, o.progressive);
        let tiles_total = chunks.len();
        stats.cpu_time = cpu_start.elapsed();
        for (done, &(pass, range)) in chunks.iter().enumerate() {
            let pixels = &order[range.0..range.1];
            let results = match walk.as_mut() {
                Some(walk) => {
                    let start = Instant::now();
                    let r = walk.run(self, &frame, pixels, Some(&shader), control, &mut stats)?;
                    stats.gpu_time += start.elapsed();
                    r
                }
                None => vec![([FALLBACK, 0, 0, 0], [0.0; 4]); pixels.len()],
            };
            let cpu_start = Instant::now();
            let fallback: Vec<(u32, [f32; 4])> = pixels
                .par_iter()
                .zip(&results)
                .filter(|(_, r)| r.0[0] == FALLBACK)
                .map(|(&p, _)| (p, shader.shade_pixel(p as usize).0))
                .collect();
            let mut report = Vec::with_capacity(pixels.len());
            for (&p, (r, light)) in pixels.iter().zip(&results) {
                let rgba = match r[0] {
                    FALLBACK => continue,
                    _ => {
                        stats.gpu_cell_steps += u64::from(r[1]);
                        match o.integrator {
                            IntegratorKind::Mip if r[0] == DONE => {
                                let mut light = PixelLight::default();
                                // The shader's "nothing met" (every segment clipped away) is -f32::MAX.
                                let largest = f32::from_bits(r[3]);
                                light.max_scalar =
                                    if largest == -f32::MAX { f64::NEG_INFINITY } else { f64::from(largest) };
                                integrator.finish(&light).map(|c| c as f32)
                            }
                            IntegratorKind::Mip => [0.0; 4],
                            _ => *light,
                        }
                    }
                };
                report.push((p, rgba));
            }
            stats.fallback_pixels += fallback.len();
            report.extend(fallback);
            for &(p, rgba) in &report {
                image.pixels[p as usize] = rgba;
            }
            stats.cpu_time += cpu_start.elapsed();
            if let Some(cb) = control.on_tile {
                let rect = bounding_rect(pixels, w);
                cb(&TileReport {
                    pass,
                    passes: if o.progressive { 4 } else { 1 },
                    rect,
                    pixels: &report,
                    tiles_done: done + 1,
                    tiles_total,
                });
            }
            check_cancel(control)?;
        }
        Ok((image, stats))
    }

    /// [`Gpu::render_uploaded`] as the CPU engine's [`tetray::Rendered`] (its statistics: the frame's
    /// time, the rays and the GPU's cell steps, the mapping), for code that handles both back ends alike;
    /// with the GPU's own figures.
    pub fn render_frame(
        &self,
        mesh: &GpuMesh,
        scene: &Scene,
        settings: &RenderSettings,
        control: RenderControl<'_>,
    ) -> Result<(tetray::Rendered, GpuStats), GpuError> {
        let (image, gpu) = self.render_uploaded(mesh, scene, settings, control)?;
        let mut stats = tetray::FrameStats { ray_casting: gpu.gpu_time + gpu.cpu_time, ..Default::default() };
        stats.rays.rays = image.pixels.len() as u64;
        stats.rays.cell_steps = gpu.gpu_cell_steps;
        stats.mapping = scene.mapping(settings).ok().map(|(_, m)| m);
        Ok((tetray::Rendered { image, stats }, gpu))
    }

    /// The shader's result per pixel (row-major): status, steps, hash of the cell sequence, the largest
    /// scalar's bits. Every pixel is [`FALLBACK`] where the frame cannot go to the GPU (an eye in several cells).
    pub fn walk_results(&self, scene: &Scene, settings: &RenderSettings) -> Result<Vec<[u32; 4]>, GpuError> {
        let (scalars, mapping) = scene.mapping(settings)?;
        let frame = Frame::new(&scene.mesh, &scene.topology, &settings.camera, settings.size);
        let (w, h) = (settings.size.width, settings.size.height);
        let mut out = vec![[FALLBACK, 0, 0, 0]; w as usize * h as usize];
        if frame.eye_cells().len() > 1 || too_far(&frame) {
            return Ok(out);
        }
        let mesh = self.upload(scene)?;
        let mut walk = self.start_walk(&mesh, &frame, scalars, settings, &mapping)?;
        let order: Vec<u32> = (0..w * h).collect();
        let mut stats = GpuStats::default();
        for range in order.chunks(self.chunk_rays() as usize) {
            let results = walk.run(self, &frame, range, None, RenderControl::default(), &mut stats)?;
            for (&p, r) in range.iter().zip(results) {
                out[p as usize] = r.0;
            }
        }
        Ok(out)
    }

    /// The certificate alone: for each (ray, edge `i -> j`), the side the shader computes and its
    /// certified sign (`1.0`, `-1.0`, or `0.0` where its bound cannot settle it), on the frame's view
    /// points. For the tests, which hold every certified sign against the CPU's exact predicate.
    pub fn probe_sides(&self, frame: &Frame<'_>, probes: &[(AnyRay, u32, u32)]) -> Result<Vec<[f32; 2]>, GpuError> {
        if probes.is_empty() {
            return Ok(Vec::new());
        }
        let (points, shift) = self.point_parts(frame, None)?;
        let p = FrameParams { point_shift: shift, cell_shift: shift, eye: [u32::MAX, 0, 0], ..Default::default() };
        let params = self.params(frame, &p, 0);
        let records: Vec<[f32; 4]> = probes
            .iter()
            .flat_map(|&(ray, i, j)| {
                let (x, y) = ray_xy(&ray);
                let (x, y) = (pieces(x), pieces(y));
                [[x[0], x[1], x[2], y[0]], [y[1], y[2], f32::from_bits(i), f32::from_bits(j)]]
            })
            .collect();
        let input = self.storage("probes", bytemuck::cast_slice(&records))?;
        let bytes = probes.len() as u64 * 8;
        let output = self.buffer("probed", bytes, wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC);
        let readback =
            self.buffer("probed readback", bytes, wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST);
        let mut entries = vec![wgpu::BindGroupEntry { binding: 0, resource: params.as_entire_binding() }];
        for (k, b) in points.iter().enumerate() {
            entries.push(wgpu::BindGroupEntry { binding: 5 + k as u32, resource: b.as_entire_binding() });
        }
        entries.push(wgpu::BindGroupEntry { binding: 20, resource: input.as_entire_binding() });
        entries.push(wgpu::BindGroupEntry { binding: 21, resource: output.as_entire_binding() });
        let group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("probe"),
            layout: &self.probe.get_bind_group_layout(0),
            entries: &entries,
        });
        let mut encoder = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.probe);
            pass.set_bind_group(0, &group, &[]);
            pass.dispatch_workgroups((probes.len() as u32).div_ceil(64), 1, 1);
        }
        encoder.copy_buffer_to_buffer(&output, 0, &readback, 0, bytes);
        self.queue.submit([encoder.finish()]);
        let values: Vec<f32> = self.read_back(&readback)?;
        Ok(values.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
    }

    /// Rays per chunk: the option, within what one binding holds of the per-ray state.
    fn chunk_rays(&self) -> u32 {
        let fit = (self.max_binding / STATE_BYTES).max(1);
        self.options.chunk_rays.min(u32::try_from(fit).unwrap_or(u32::MAX)).max(1)
    }

    /// The frame's uploads and the buffers its chunks reuse.
    fn start_walk<'m>(
        &self,
        mesh: &'m GpuMesh,
        frame: &Frame<'_>,
        scalars: Scalars<'_>,
        settings: &RenderSettings,
        mapping: &tetray::transfer::ScalarMapping,
    ) -> Result<Walk<'m>, GpuError> {
        let point_values = match scalars {
            Scalars::Point(v) => Some(v),
            Scalars::Cell(_) => None,
        };
        let (points, point_shift) = self.point_parts(frame, point_values)?;
        let cell_values: Vec<f32> = match scalars {
            Scalars::Cell(v) => v.iter().map(|&x| x as f32).collect(),
            Scalars::Point(_) => Vec::new(),
        };
        let transfer = &settings.transfer;
        let breakpoints: Vec<f32> = transfer.breakpoints().iter().map(|&b| b as f32).collect();
        let intervals = transfer_intervals(transfer);
        let width = mapping.hi - mapping.lo;
        let inv_width = if width > 0.0 { 1.0 / width } else { 0.0 };
        let map = [mapping.lo as f32, inv_width as f32, (1.0 / mapping.unit_distance) as f32];
        let exact = settings.options.integrator == IntegratorKind::Exact;
        let chunk = u64::from(self.chunk_rays());
        let (w, h) = (frame.size.width, frame.size.height);
        let rays = chunk.min(u64::from(w) * u64::from(h));
        let most_entries = most_entries(frame, rays as usize).max(1) as u64;
        let storage = wgpu::BufferUsages::STORAGE;
        let copy = wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST;
        for (what, bytes) in [("per-ray state", rays * STATE_BYTES), ("entry lists", most_entries * 4)] {
            if bytes > self.max_binding {
                return Err(GpuError::TooLarge { what, bytes, limit: self.max_binding });
            }
        }
        let walk = Walk {
            point_parts: (2 * frame.view_points.len()).div_ceil(1 << point_shift),
            params: FrameParams {
                point_shift,
                cell_shift: mesh.cell_shift,
                map,
                exact,
                breakpoints: breakpoints.len() as u32,
                cell_data: !cell_values.is_empty(),
                clip: !settings.options.clip_planes.is_empty(),
                eye: eye_words(frame, scalars),
            },
            points,
            mesh,
            cell_values: self.storage("cell values", bytemuck::cast_slice(&cell_values))?,
            breakpoints: self.storage("breakpoints", bytemuck::cast_slice(&breakpoints))?,
            intervals: self.storage("intervals", bytemuck::cast_slice(&intervals))?,
            pixels: self.buffer("rays", rays * 48, storage | copy),
            entries: self.buffer("entries", most_entries * 4, storage | copy),
            out: self.buffer("out", rays * 32, storage | copy),
            out_readback: self.buffer(
                "out readback",
                rays * 32,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
            state: self.buffer("state", rays * STATE_BYTES, storage),
            pending: self.buffer("pending", 4, storage | copy),
            small_readback: self.buffer(
                "pending readback",
                32,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
            timestamps: self.timestamps.then(|| {
                let set = self.device.create_query_set(&wgpu::QuerySetDescriptor {
                    label: Some("walk pass"),
                    ty: wgpu::QueryType::Timestamp,
                    count: 2,
                });
                let resolve =
                    self.buffer("timestamps", 256, wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC);
                (set, resolve)
            }),
        };
        Ok(walk)
    }

    /// The uniform parameters of a chunk's dispatches (walk.wgsl's `Params`), at round 0.
    fn params(&self, frame: &Frame<'_>, p: &FrameParams, chunk_len: u32) -> wgpu::Buffer {
        let words = p.words(frame, chunk_len, 0, self.options.step_budget);
        self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::cast_slice(&words),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        })
    }

    /// The frame's points (two vec4s each, walk.wgsl's layout), in parts.
    fn point_parts(&self, frame: &Frame<'_>, values: Option<&[f64]>) -> Result<(Vec<wgpu::Buffer>, u32), GpuError> {
        let records: Vec<[f32; 4]> = frame
            .view_points
            .par_iter()
            .enumerate()
            .flat_map_iter(|(i, p)| {
                let z = pieces(p[2]);
                let (x, y) = (pair(p[0]), pair(p[1]));
                let s = values.map_or(0.0, |v| v[i] as f32);
                [[x[0], y[0], z[0], z[1]], [x[1], y[1], z[2], s]]
            })
            .collect();
        self.parts("points", &records)
    }

    /// `records` (vec4s) over up to [`PARTS`] storage buffers of 2^shift vec4s each, and the shift.
    fn parts<T: bytemuck::Pod>(&self, what: &'static str, records: &[T]) -> Result<(Vec<wgpu::Buffer>, u32), GpuError> {
        let per_part = (self.max_binding / 16).max(1);
        let shift = (63 - per_part.leading_zeros()).min(30);
        let part_len = 1usize << shift;
        let bytes = std::mem::size_of_val(records) as u64;
        if records.len().div_ceil(part_len) > PARTS {
            return Err(GpuError::TooLarge { what, bytes, limit: PARTS as u64 * part_len as u64 * 16 });
        }
        let mut buffers: Vec<wgpu::Buffer> =
            records.chunks(part_len).map(|c| self.storage(what, bytemuck::cast_slice(c))).collect::<Result<_, _>>()?;
        while buffers.len() < PARTS {
            buffers.push(self.storage(what, &[])?);
        }
        Ok((buffers, shift))
    }

    /// A storage buffer holding `bytes` (one zero vec4 where it is empty: wgpu refuses empty bindings).
    fn storage(&self, what: &'static str, bytes: &[u8]) -> Result<wgpu::Buffer, GpuError> {
        if bytes.len() as u64 > self.max_binding {
            return Err(GpuError::TooLarge { what, bytes: bytes.len() as u64, limit: self.max_binding });
        }
        let contents: &[u8] = if bytes.is_empty() { &[0; 16] } else { bytes };
        Ok(self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(what),
            contents,
            usage: wgpu::BufferUsages::STORAGE,
        }))
    }

    /// A buffer of `size` bytes for `usage`, not mapped.
    fn buffer(&self, label: &str, size: u64, usage: wgpu::BufferUsages) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        })
    }

    /// The contents of a mappable buffer, once the GPU is done with it.
    fn read_back<T: bytemuck::Pod>(&self, buffer: &wgpu::Buffer) -> Result<Vec<T>, GpuError> {
        self.read_back_range(buffer, buffer.size())
    }

    /// The first `bytes` of a mappable buffer, once the GPU is done with it (unmapped again after).
    fn read_back_range<T: bytemuck::Pod>(&self, buffer: &wgpu::Buffer, bytes: u64) -> Result<Vec<T>, GpuError> {
        let slice = buffer.slice(..bytes);
        let (send, receive) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = send.send(r);
        });
        self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| GpuError::Failed(e.to_string()))?;
        receive.recv().map_err(|e| GpuError::Failed(e.to_string()))?.map_err(|e| GpuError::Failed(e.to_string()))?;
        let data = slice.get_mapped_range().map_err(|e| GpuError::Failed(e.to_string()))?;
        let values = bytemuck::cast_slice(&data).to_vec();
        drop(data);
        buffer.unmap();
        Ok(values)
    }
}

/// What the GPU back end does not render yet, refused with the reason.
fn refuse_unsupported(settings: &RenderSettings) -> Result<(), GpuError> {
    let o = &settings.options;
    if o.integrator == IntegratorKind::Bunyk {
        return Err(GpuError::Unsupported("the bunyk integrator (exact and maximum intensity projection only)"));
    }
    if o.early_termination.is_some() {
        return Err(GpuError::Unsupported("early termination"));
    }
    for (used, what) in [(!o.isosurfaces.is_empty(), "isosurfaces"), (o.lighting.is_some(), "lighting")] {
        if used {
            return Err(GpuError::Unsupported(what));
        }
    }
    Ok(())
}

/// `Err` once the caller has asked to stop.
fn check_cancel(control: RenderControl<'_>) -> Result<(), GpuError> {
    match control.cancel {
        Some(flag) if flag.load(std::sync::atomic::Ordering::Relaxed) => Err(RenderError::from(Cancelled).into()),
        _ => Ok(()),
    }
}
