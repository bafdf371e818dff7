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

use rayon::prelude::*;
use std::time::{Duration, Instant};
use tetray::frame::{AnyRay, Frame};
use tetray::image::Image;
use tetray::integrate::{AnyIntegrator, Integrator, IntegratorKind, PixelLight, Shading};
use tetray::render::{progressive_pass, Cancelled, RayShader, RenderControl, TileReport};
use tetray::topology::Across;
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

/// Marks a boundary face in the cells' neighbour words.
const BOUNDARY: u32 = 0x8000_0000;
/// Words of state per ray (walk.wgsl, STATE_VEC4S).
const STATE_BYTES: u64 = 160;
/// Parts a cell or point array may be split over (bindings 1-4 and 5-8 of walk.wgsl).
const PARTS: usize = 4;
/// Beyond this, view coordinates times the ray's slope could overflow the f32 side: every ray falls back.
const FAR: f64 = 1e18;

/// One ray's record in a chunk: the walk's status, steps, hash, largest scalar; its light.
type RayResult = ([u32; 4], [f32; 4]);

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

/// One frame on the GPU: the scene's cells, what the frame uploaded, and the buffers its chunks reuse.
struct Walk<'m> {
    params: FrameParams,
    /// Non-empty parts of the points.
    point_parts: usize,
    mesh: &'m GpuMesh,
    points: Vec<wgpu::Buffer>,
    cell_values: wgpu::Buffer,
    breakpoints: wgpu::Buffer,
    intervals: wgpu::Buffer,
    pixels: wgpu::Buffer,
    entries: wgpu::Buffer,
    out: wgpu::Buffer,
    out_readback: wgpu::Buffer,
    state: wgpu::Buffer,
    pending: wgpu::Buffer,
    small_readback: wgpu::Buffer,
    timestamps: Option<(wgpu::QuerySet, wgpu::Buffer)>,
}

impl Walk<'_> {
    /// Walks the rays of `pixels` (at most a chunk) to their ends, round after round.
    #[allow(clippy::too_many_arguments)]
    fn run(
        &mut self,
        gpu: &Gpu,
        frame: &Frame<'_>,
        pixels: &[u32],
        shader: Option<&RayShader<'_>>,
        control: RenderControl<'_>,
        stats: &mut GpuStats,
    ) -> Result<Vec<RayResult>, GpuError> {
        let n = pixels.len() as u32;
        let (records, entries) = chunk_records(frame, pixels, shader);
        gpu.queue.write_buffer(&self.pixels, 0, bytemuck::cast_slice(&records));
        if !entries.is_empty() {
            gpu.queue.write_buffer(&self.entries, 0, bytemuck::cast_slice(&entries));
        }
        let params = gpu.params(frame, &self.params, n);
        let mut group = vec![wgpu::BindGroupEntry { binding: 0, resource: params.as_entire_binding() }];
        for (k, b) in self.mesh.cells.iter().enumerate() {
            group.push(wgpu::BindGroupEntry { binding: 1 + k as u32, resource: b.as_entire_binding() });
        }
        for (k, b) in self.points.iter().enumerate() {
            group.push(wgpu::BindGroupEntry { binding: 5 + k as u32, resource: b.as_entire_binding() });
        }
        for (binding, b) in [
            (9, &self.cell_values),
            (10, &self.mesh.boundary),
            (11, &self.pixels),
            (12, &self.entries),
            (13, &self.breakpoints),
            (14, &self.intervals),
            (16, &self.out),
            (17, &self.state),
            (18, &self.pending),
        ] {
            group.push(wgpu::BindGroupEntry { binding, resource: b.as_entire_binding() });
        }
        let bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("walk"),
            layout: &gpu.walk.get_bind_group_layout(0),
            entries: &group,
        });
        stats.chunks += 1;
        // A ray takes at most max_steps steps, so at most this many rounds (and one to see it finished).
        let most_rounds = (frame.mesh.tets().len() as u64 + 1).div_ceil(u64::from(gpu.options.step_budget)) + 2;
        let mut round = 0u32;
        loop {
            let words = self.params.words(frame, n, round, gpu.options.step_budget);
            gpu.queue.write_buffer(&params, 0, bytemuck::cast_slice(&words));
            gpu.queue.write_buffer(&self.pending, 0, &[0; 4]);
            let mut encoder =
                gpu.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("walk") });
            {
                let timestamp_writes = self.timestamps.as_ref().map(|(set, _)| wgpu::ComputePassTimestampWrites {
                    query_set: set,
                    beginning_of_pass_write_index: Some(0),
                    end_of_pass_write_index: Some(1),
                });
                let mut pass =
                    encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("walk"), timestamp_writes });
                pass.set_pipeline(&gpu.walk);
                pass.set_bind_group(0, &bind_group, &[]);
                pass.dispatch_workgroups(n.div_ceil(64), 1, 1);
            }
            if let Some((set, resolve)) = &self.timestamps {
                encoder.resolve_query_set(set, 0..2, resolve, 0);
                encoder.copy_buffer_to_buffer(resolve, 0, &self.small_readback, 0, 16);
            }
            encoder.copy_buffer_to_buffer(&self.pending, 0, &self.small_readback, 16, 4);
            gpu.queue.submit([encoder.finish()]);
            let small: Vec<u32> = gpu.read_back(&self.small_readback)?;
            stats.dispatches += 1;
            if self.timestamps.is_some() {
                let begin = u64::from(small[0]) | u64::from(small[1]) << 32;
                let end = u64::from(small[2]) | u64::from(small[3]) << 32;
                let ns = end.saturating_sub(begin) as f64 * f64::from(gpu.queue.get_timestamp_period());
                *stats.pass_time.get_or_insert(Duration::ZERO) += Duration::from_nanos(ns as u64);
            }
            if small[4] == 0 {
                break;
            }
            check_cancel(control)?;
            round += 1;
            if u64::from(round) > most_rounds {
                return Err(GpuError::Failed(format!("{} rays still walking after {round} rounds", small[4])));
            }
        }
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        let bytes = u64::from(n) * 32;
        encoder.copy_buffer_to_buffer(&self.out, 0, &self.out_readback, 0, bytes);
        gpu.queue.submit([encoder.finish()]);
        let words: Vec<u32> = gpu.read_back_range(&self.out_readback, bytes)?;
        Ok(words
            .chunks_exact(8)
            .map(|c| ([c[0], c[1], c[2], c[3]], [c[4], c[5], c[6], c[7]].map(f32::from_bits)))
            .collect())
    }
}

/// What a frame's dispatches share of walk.wgsl's `Params`.
#[derive(Clone, Copy, Debug, Default)]
struct FrameParams {
    point_shift: u32,
    cell_shift: u32,
    /// The scalar mapping's lo, 1 / its width, 1 / the unit distance.
    map: [f32; 3],
    exact: bool,
    breakpoints: u32,
    cell_data: bool,
    /// Clipping planes: each ray's record has the distances it keeps.
    clip: bool,
    /// [`eye_words`].
    eye: [u32; 3],
}

impl FrameParams {
    /// walk.wgsl's `Params` for round `round` of a chunk of `chunk_len` rays, as 20 words.
    fn words(&self, frame: &Frame<'_>, chunk_len: u32, round: u32, budget: u32) -> [u32; 20] {
        let perspective = matches!(frame.camera.projection, tetray::camera::Projection::Perspective { .. });
        let max_steps = u32::try_from(frame.mesh.tets().len() + 1).unwrap_or(u32::MAX);
        [
            frame.size.width,
            frame.size.height,
            perspective as u32,
            max_steps,
            self.map[0].to_bits(),
            self.map[1].to_bits(),
            self.map[2].to_bits(),
            self.exact as u32,
            self.breakpoints,
            self.cell_data as u32,
            self.cell_shift,
            self.point_shift,
            self.clip as u32,
            chunk_len,
            budget,
            round,
            self.eye[0],
            self.eye[1],
            self.eye[2],
            0,
        ]
    }
}

/// walk.wgsl's eye words: the cell a perspective eye is strictly inside (`u32::MAX` for none), the field's
/// value there, and per local face of that cell the exact side of the face's plane the eye is on (the
/// CPU's `ViewRay::ahead` for either sign of the sides: 2 bits each, 1 +, 2 -, 0 neither).
fn eye_words(frame: &Frame<'_>, scalars: Scalars<'_>) -> [u32; 3] {
    use tetray::predicates::ViewRay;
    let (&[cell], AnyRay::Perspective(ray)) = (frame.eye_cells(), frame.ray(0, 0)) else {
        return [u32::MAX, 0, 0];
    };
    let tet = frame.mesh.tets()[cell as usize];
    let mut planes = 0;
    for (local, verts) in tetray::topology::FACE_VERTICES.iter().enumerate() {
        let [a, b, c] = verts.map(|l| frame.view_points[tet[l] as usize]);
        let side = if ray.ahead(a, b, c, 1) {
            1
        } else if ray.ahead(a, b, c, -1) {
            2
        } else {
            0
        };
        planes |= side << (2 * local);
    }
    [cell, (tetray::walk::eye_scalar_at(frame, scalars, cell) as f32).to_bits(), planes]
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

/// Whether the frame's coordinates are too large for the f32 side (every ray then falls back).
fn too_far(frame: &Frame<'_>) -> bool {
    let points = frame.view_points.iter().flatten().fold(0.0f64, |m, c| m.max(c.abs()));
    let (w, h) = (frame.size.width, frame.size.height);
    let slope = [(0, 0), (w - 1, 0), (0, h - 1), (w - 1, h - 1)]
        .iter()
        .map(|&(x, y)| {
            let (rx, ry) = ray_xy(&frame.ray(x, y));
            rx.abs().max(ry.abs())
        })
        .fold(0.0f64, f64::max);
    !(points * (1.0 + slope) < FAR)
}

/// The pixels in the order they are walked: row by row, or by progressive pass and then row by row.
fn pixel_order(w: u32, h: u32, progressive: bool) -> Vec<u32> {
    let mut order: Vec<u32> = (0..w * h).collect();
    if progressive {
        order.sort_by_key(|&p| progressive_pass(p % w, p / w));
    }
    order
}

/// Chunks of at most `chunk` rays of `order`, none spanning two progressive passes: (pass, range).
fn split_chunks(order: &[u32], chunk: u32, w: u32, progressive: bool) -> Vec<(usize, (usize, usize))> {
    let pass_of = |p: u32| if progressive { progressive_pass(p % w, p / w) } else { 0 };
    let mut chunks = Vec::new();
    let mut start = 0;
    while start < order.len() {
        let pass = pass_of(order[start]);
        let mut end = start;
        while end < order.len() && end - start < chunk as usize && pass_of(order[end]) == pass {
            end += 1;
        }
        chunks.push((pass, (start, end)));
        start = end;
    }
    chunks
}

/// The smallest rectangle `[x0, y0, x1, y1)` holding `pixels`.
fn bounding_rect(pixels: &[u32], w: u32) -> [u32; 4] {
    let mut r = [u32::MAX, u32::MAX, 0, 0];
    for &p in pixels {
        let (x, y) = (p % w, p / w);
        r = [r[0].min(x), r[1].min(y), r[2].max(x + 1), r[3].max(y + 1)];
    }
    r
}

/// The most entries of any chunk of `chunk` consecutive pixels of any order: bounded by the largest
/// `chunk` lists of the frame.
fn most_entries(frame: &Frame<'_>, chunk: usize) -> usize {
    let pixels = frame.size.width as usize * frame.size.height as usize;
    let mut counts: Vec<usize> = (0..pixels).map(|p| frame.entries(p).len()).collect();
    if chunk < counts.len() {
        counts.select_nth_unstable_by(chunk, |a, b| b.cmp(a));
        counts.truncate(chunk);
    }
    counts.iter().sum()
}

/// The chunk's ray records (walk.wgsl's `pixels`) and entry lists.
fn chunk_records(frame: &Frame<'_>, pixels: &[u32], shader: Option<&RayShader<'_>>) -> (Vec<[f32; 4]>, Vec<u32>) {
    let w = frame.size.width;
    let mut records = Vec::with_capacity(pixels.len() * 3);
    let mut entries = Vec::new();
    for &p in pixels {
        let first = entries.len() as u32;
        entries.extend(frame.entries(p as usize).iter().map(|e| e.boundary_face));
        let (x, y) = ray_xy(&frame.ray(p % w, p / w));
        let (x, y) = (pieces(x), pieces(y));
        records.push([x[0], x[1], x[2], f32::from_bits(first)]);
        records.push([y[0], y[1], y[2], f32::from_bits(entries.len() as u32)]);
        // The distances clipping keeps, finite in f32 (the shader's arithmetic need not keep infinities).
        let (lo, hi) = shader.map_or((f64::NEG_INFINITY, f64::INFINITY), |s| s.kept_distances(p as usize));
        let finite = |t: f64| t.clamp(-f64::from(f32::MAX), f64::from(f32::MAX)) as f32;
        records.push([finite(lo), finite(hi), 0.0, 0.0]);
    }
    (records, entries)
}

/// Per cell, its vertices and its neighbour across each face (walk.wgsl's `cells`).
fn cell_records(mesh: &tetray::Mesh, topology: &tetray::topology::Topology) -> Vec<[u32; 4]> {
    mesh.tets()
        .par_iter()
        .enumerate()
        .flat_map_iter(|(c, &tet)| {
            let across = std::array::from_fn(|k| match topology.across(c as u32, k) {
                Across::Cell(n) => n,
                Across::Boundary(b) => BOUNDARY | b,
            });
            [tet, across]
        })
        .collect()
}

/// Per interval of the transfer function: (u at its start, width, opacity at both ends), colour at its
/// start, at its end.
fn transfer_intervals(transfer: &tetray::transfer::TransferFunction) -> Vec<[f32; 12]> {
    transfer
        .intervals()
        .iter()
        .map(|iv| {
            let (c0, c1) = (iv.rgb[0], iv.rgb[1]);
            let w = iv.u[1] - iv.u[0];
            let w = if w.is_finite() { w as f32 } else { 0.0 };
            [
                iv.u[0] as f32,
                w,
                iv.opacity[0] as f32,
                iv.opacity[1] as f32,
                c0[0] as f32,
                c0[1] as f32,
                c0[2] as f32,
                0.0,
                c1[0] as f32,
                c1[1] as f32,
                c1[2] as f32,
                0.0,
            ]
        })
        .collect()
}

/// The ray's view-plane coordinates: the direction's (x, y) in perspective, the origin's orthographic.
fn ray_xy(ray: &AnyRay) -> (f64, f64) {
    match ray {
        AnyRay::Perspective(r) => (r.x, r.y),
        AnyRay::Ortho(r) => (r.x, r.y),
    }
}

/// `x` as an f32 pair `hi + lo`, within about `2^-48 |x|`.
fn pair(x: f64) -> [f32; 2] {
    let hi = x as f32;
    [hi, (x - f64::from(hi)) as f32]
}

/// `x` in three pieces: two of at most 12 significant bits (exact in f32, and so is their product with
/// another such piece) and the f32 of the rest, together within `4 u^2 |x|` of it (`u = 2^-24`).
fn pieces(x: f64) -> [f32; 3] {
    // Zero, below f64's normal range (within the shader's allowance for flushed denormals), or not
    // finite (such frames never reach the GPU: `too_far`).
    if !(x.abs() >= f64::MIN_POSITIVE) || !x.is_finite() {
        return [x as f32, 0.0, 0.0];
    }
    // The top 12 significant bits (the sign, the exponent and 11 of the 52 stored bits), then the next
    // 12 on the same grid (multiples of 2^(e - 23), e the exponent of x), so that the two add exactly in
    // f32; the differences are exact in f64.
    let a = f64::from_bits(x.to_bits() & !((1u64 << 41) - 1));
    let grid = f64::from_bits(a.abs().to_bits() & (0x7ff << 52)) * 2f64.powi(-23);
    let b = ((x - a) / grid).trunc() * grid;
    [a as f32, b as f32, (x - a - b) as f32]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pieces_hold_the_value_and_multiply_exactly() {
        for &x in &[1.0, -3.7, 1234.5678e-3, 9.87654321e5, -1e-20, 0.0, std::f64::consts::PI] {
            let [a, b, c] = pieces(x);
            let sum = f64::from(a) + f64::from(b) + f64::from(c);
            assert!((sum - x).abs() <= 4.0 * 2f64.powi(-48) * x.abs(), "{x}: {sum}");
            for &y in &[0.3, -7.25, 1e3 + 1.0 / 3.0] {
                let [d, e, _] = pieces(y);
                for (p, q) in [(a, d), (a, e), (b, d), (b, e)] {
                    assert_eq!(f64::from(p * q), f64::from(p) * f64::from(q), "{p} * {q} is not exact in f32");
                }
            }
            // The two 12-bit pieces add exactly in f32.
            assert_eq!(f64::from(a + b), f64::from(a) + f64::from(b));
        }
    }

    #[test]
    fn chunks_follow_the_passes_and_the_size() {
        let order = pixel_order(16, 16, true);
        let chunks = split_chunks(&order, 50, 16, true);
        let mut covered = 0;
        for &(pass, (a, b)) in &chunks {
            assert!(b - a <= 50 && b > a);
            assert!(order[a..b].iter().all(|&p| progressive_pass(p % 16, p / 16) == pass));
            covered += b - a;
        }
        assert_eq!(covered, 256);
        assert_eq!(chunks.first().unwrap().0, 0);
        assert_eq!(chunks.last().unwrap().0, 3);
        assert_eq!(split_chunks(&pixel_order(10, 3, false), 7, 10, false).len(), 5);
        assert_eq!(bounding_rect(&[3, 25], 10), [3, 0, 6, 3]);
    }
}
