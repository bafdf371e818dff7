//! # tetray-gpu: the exact walk on a GPU, every uncertain ray handed back
//!
//! A compute shader (WGSL, through wgpu: Vulkan, Metal, DX12; Mesa's lavapipe on a CPU) walks each
//! pixel's ray from cell to cell as [`tetray::walk`] does: from the entry list Prep II made on the CPU,
//! through the face shared with the next cell chosen by the signs of the ray's sides to the new cell's
//! three new edges, re-entering the mesh at the next listed face after it leaves.
//!
//! **Certificate.** The mesh's view-space points and the rays go to the GPU as pairs of f32 (`hi + lo`,
//! about 48 bits of the f64 values). Each edge side is evaluated in canonical edge order (by vertex id,
//! as the CPU does), the edge vector formed from both parts so that a small cell far from the eye keeps
//! its shape, with a bound on its error that covers the rounding of the arithmetic (whether or not the
//! driver contracts it into fused multiply-adds), of the inputs, and flushed denormals (`walk.wgsl`,
//! `side_sign`: `16 u P` plus the edge's own error, `u = 2^-24`, `P` the sum of the products'
//! magnitudes). A sign larger than the bound is the sign of the CPU's exact predicate
//! on its f64 points, so a ray whose every sign is certified takes the CPU's path, cell for cell. A ray
//! with any sign inside the bound (through or next to an edge or vertex), a path longer than the mesh or
//! more than 16 exits is flagged, and the CPU engine renders that pixel: every pixel's path is the exact
//! one. [`GpuStats::fallback_pixels`] counts them.
//!
//! **Integral.** The exact integrator's model (emission `c τ`, both linear inside a cell): each segment is
//! cut at the transfer function's breakpoints, and each piece is integrated by the 8-point Gauss-Legendre
//! rule on sub-pieces of optical depth at most 1, composited front to back, in f32. A segment's length
//! comes from view depths taken relative to a point of its entry face (both parts of each pair), so a
//! small cell far from the eye keeps its length. Maximum intensity projection keeps the largest scalar
//! met. Point and cell data, perspective and orthographic views, with the camera outside the mesh (inside
//! it, every pixel falls back); the bunyk integrator, early termination, clipping, isosurfaces and
//! lighting are refused with [`GpuError::Unsupported`] for now.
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

use std::time::{Duration, Instant};
use tetray::frame::{AnyRay, Frame};
use tetray::image::Image;
use tetray::integrate::{AnyIntegrator, Integrator, IntegratorKind, PixelLight, Shading};
use tetray::render::RayShader;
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
    #[error("the mesh is too large for one storage buffer of this adapter ({bytes} bytes of {what}, at most {limit})")]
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
    /// Uploading, the walk's dispatch and the read-back, as the CPU saw them.
    pub gpu_time: Duration,
    /// The CPU's share: Prep II before, the fallback rays and the colours after.
    pub cpu_time: Duration,
}

/// A GPU device ready for frames.
pub struct Gpu {
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter: String,
    pipeline: wgpu::ComputePipeline,
    max_binding: u64,
}

/// Per pixel, from the shader: status, steps, hash of the cell sequence, the largest scalar's bits.
pub const DONE: u32 = 0;
pub const EMPTY: u32 = 1;
pub const FALLBACK: u32 = 2;

/// Rays longer than this many cells are handed back (a correct walk is never longer than the mesh).
const BOUNDARY: u32 = 0x8000_0000;

impl Gpu {
    /// The first adapter wgpu finds (any backend, a discrete GPU preferred), with its device.
    pub fn new() -> Result<Gpu, GpuError> {
        pollster::block_on(Gpu::open())
    }

    async fn open() -> Result<Gpu, GpuError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let options = wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            ..Default::default()
        };
        let adapter = instance.request_adapter(&options).await.map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let name = format!("{} ({:?}, {})", info.name, info.backend, info.driver);
        let limits = adapter.limits();
        let descriptor =
            wgpu::DeviceDescriptor { label: Some("tetray"), required_limits: limits.clone(), ..Default::default() };
        let (device, queue) = adapter
            .request_device(&descriptor)
            .await
            .map_err(|e| GpuError::Device { adapter: name.clone(), message: e.to_string() })?;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("walk.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("walk.wgsl").into()),
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("walk"),
            layout: None,
            module: &module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        let max_binding = u64::from(limits.max_storage_buffer_binding_size);
        Ok(Gpu { device, queue, adapter: name, pipeline, max_binding })
    }

    /// The adapter's name, backend and driver.
    pub fn adapter(&self) -> &str {
        &self.adapter
    }

    /// Renders one frame: the walk on the GPU, the rays it hands back on the CPU. Supports what the
    /// module documentation says; anything else is [`GpuError::Unsupported`].
    pub fn render(&self, scene: &Scene, settings: &RenderSettings) -> Result<(Image, GpuStats), GpuError> {
        let o = &settings.options;
        if o.integrator == IntegratorKind::Bunyk {
            return Err(GpuError::Unsupported("the bunyk integrator (exact and maximum intensity projection only)"));
        }
        if o.early_termination.is_some() {
            return Err(GpuError::Unsupported("early termination"));
        }
        for (used, what) in [
            (!o.clip_planes.is_empty(), "clipping planes"),
            (!o.isosurfaces.is_empty(), "isosurfaces"),
            (o.lighting.is_some(), "lighting"),
        ] {
            if used {
                return Err(GpuError::Unsupported(what));
            }
        }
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
        let pixels = w as usize * h as usize;
        let integrator = AnyIntegrator::new(o.integrator, Shading { transfer: &settings.transfer, mapping });
        let mut stats = GpuStats { adapter: self.adapter.clone(), ..Default::default() };
        let inputs = Inputs::of(&frame, scalars, settings, &mapping);
        let mut cpu_time = cpu_start.elapsed();

        let gpu_start = Instant::now();
        let (results, lights) = if frame.eye_cells().is_empty() {
            self.walk(&inputs, w, h, &frame)?
        } else {
            (vec![[FALLBACK, 0, 0, 0]; pixels], vec![[0.0; 4]; pixels])
        };
        stats.gpu_time = gpu_start.elapsed();

        let cpu_start = Instant::now();
        let shader = RayShader::new(&frame, scalars, &integrator, o, None);
        let mut image = Image::try_new(w, h).map_err(RenderError::from)?;
        use rayon::prelude::*;
        let fallback: Vec<(usize, [f32; 4])> = results
            .par_iter()
            .enumerate()
            .filter(|(_, r)| r[0] == FALLBACK)
            .map(|(p, _)| (p, shader.shade_pixel(p).0))
            .collect();
        for (p, r) in results.iter().enumerate() {
            if r[0] == DONE {
                image.pixels[p] = match o.integrator {
                    IntegratorKind::Mip => {
                        let mut light = PixelLight::default();
                        light.max_scalar = f64::from(f32::from_bits(r[3]));
                        integrator.finish(&light).map(|c| c as f32)
                    }
                    _ => lights[p],
                };
                stats.gpu_cell_steps += u64::from(r[1]);
            }
        }
        stats.fallback_pixels = fallback.len();
        for (p, rgba) in fallback {
            image.pixels[p] = rgba;
        }
        cpu_time += cpu_start.elapsed();
        stats.cpu_time = cpu_time;
        Ok((image, stats))
    }

    /// [`Gpu::render`] as the CPU engine's [`tetray::Rendered`] (its statistics: the frame's time, the rays
    /// and the GPU's cell steps, the mapping), for code that handles both back ends alike; with the GPU's
    /// own figures.
    pub fn render_frame(
        &self,
        scene: &Scene,
        settings: &RenderSettings,
    ) -> Result<(tetray::Rendered, GpuStats), GpuError> {
        let (image, gpu) = self.render(scene, settings)?;
        let mut stats = tetray::FrameStats { ray_casting: gpu.gpu_time + gpu.cpu_time, ..Default::default() };
        stats.rays.rays = image.pixels.len() as u64;
        stats.rays.cell_steps = gpu.gpu_cell_steps;
        stats.mapping = scene.mapping(settings).ok().map(|(_, m)| m);
        Ok((tetray::Rendered { image, stats }, gpu))
    }

    /// The shader's result per pixel: status, steps, hash of the cell sequence, the largest scalar's bits.
    pub fn walk_results(&self, scene: &Scene, settings: &RenderSettings) -> Result<Vec<[u32; 4]>, GpuError> {
        let (scalars, mapping) = scene.mapping(settings)?;
        let frame = Frame::new(&scene.mesh, &scene.topology, &settings.camera, settings.size);
        let inputs = Inputs::of(&frame, scalars, settings, &mapping);
        Ok(self.walk(&inputs, settings.size.width, settings.size.height, &frame)?.0)
    }

    /// The shader's per-pixel results and lights (the exact integrator's premultiplied RGBA).
    fn walk(
        &self,
        inputs: &Inputs,
        w: u32,
        h: u32,
        frame: &Frame<'_>,
    ) -> Result<(Vec<[u32; 4]>, Vec<[f32; 4]>), GpuError> {
        let pixels = w as usize * h as usize;
        let storage = |what: &'static str, bytes: &[u8]| -> Result<wgpu::Buffer, GpuError> {
            if bytes.len() as u64 > self.max_binding {
                return Err(GpuError::TooLarge { what, bytes: bytes.len() as u64, limit: self.max_binding });
            }
            // wgpu refuses empty bindings: one zero word stands in.
            let contents: &[u8] = if bytes.is_empty() { &[0; 16] } else { bytes };
            Ok(self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(what),
                contents,
                usage: wgpu::BufferUsages::STORAGE,
            }))
        };
        let perspective = matches!(frame.camera.projection, tetray::camera::Projection::Perspective { .. });
        let max_steps = u32::try_from(frame.mesh.tets().len() + 1).unwrap_or(u32::MAX);
        let params: [u32; 12] = [
            w,
            h,
            perspective as u32,
            max_steps,
            inputs.mapping[0].to_bits(),
            inputs.mapping[1].to_bits(),
            inputs.mapping[2].to_bits(),
            inputs.exact as u32,
            inputs.breakpoints.len() as u32,
            inputs.cell_values.is_some() as u32,
            0,
            0,
        ];
        let params = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::cast_slice(&params),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let buffers = [
            storage("points", bytemuck::cast_slice(&inputs.points))?,
            storage("tets", bytemuck::cast_slice(frame.mesh.tets()))?,
            storage("across", bytemuck::cast_slice(&inputs.across))?,
            storage("boundary faces", bytemuck::cast_slice(&inputs.boundary))?,
            storage("entry offsets", bytemuck::cast_slice(&inputs.entry_offsets))?,
            storage("entries", bytemuck::cast_slice(&inputs.entries))?,
            storage("rays", bytemuck::cast_slice(&inputs.rays))?,
        ];
        let result_bytes = (pixels * 16) as u64;
        let result = self.buffer("result", result_bytes, wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC);
        let readback =
            self.buffer("readback", result_bytes, wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST);
        let mut entries = vec![wgpu::BindGroupEntry { binding: 0, resource: params.as_entire_binding() }];
        for (k, b) in buffers.iter().enumerate() {
            entries.push(wgpu::BindGroupEntry { binding: k as u32 + 1, resource: b.as_entire_binding() });
        }
        entries.push(wgpu::BindGroupEntry { binding: 8, resource: result.as_entire_binding() });
        let points_lo = storage("points (low parts)", bytemuck::cast_slice(&inputs.points_lo))?;
        entries.push(wgpu::BindGroupEntry { binding: 9, resource: points_lo.as_entire_binding() });
        let breakpoints = storage("breakpoints", bytemuck::cast_slice(&inputs.breakpoints))?;
        entries.push(wgpu::BindGroupEntry { binding: 10, resource: breakpoints.as_entire_binding() });
        let intervals = storage("intervals", bytemuck::cast_slice(&inputs.intervals))?;
        entries.push(wgpu::BindGroupEntry { binding: 11, resource: intervals.as_entire_binding() });
        let light = self.buffer("light", result_bytes, wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC);
        entries.push(wgpu::BindGroupEntry { binding: 12, resource: light.as_entire_binding() });
        let cells = storage("cell values", bytemuck::cast_slice(inputs.cell_values.as_deref().unwrap_or(&[])))?;
        entries.push(wgpu::BindGroupEntry { binding: 13, resource: cells.as_entire_binding() });
        let light_readback =
            self.buffer("light readback", result_bytes, wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST);
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("walk"),
            layout: &self.pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        let mut encoder = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("walk") });
        {
            let mut pass = encoder
                .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("walk"), timestamp_writes: None });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &bind_group, &[]);
            pass.dispatch_workgroups((pixels as u32).div_ceil(64), 1, 1);
        }
        encoder.copy_buffer_to_buffer(&result, 0, &readback, 0, result_bytes);
        encoder.copy_buffer_to_buffer(&light, 0, &light_readback, 0, result_bytes);
        self.queue.submit([encoder.finish()]);
        let results: Vec<u32> = self.read_back(&readback)?;
        let lights: Vec<f32> = self.read_back(&light_readback)?;
        Ok((
            results.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect(),
            lights.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect(),
        ))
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
        let slice = buffer.slice(..);
        let (send, receive) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = send.send(r);
        });
        self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| GpuError::Failed(e.to_string()))?;
        receive.recv().map_err(|e| GpuError::Failed(e.to_string()))?.map_err(|e| GpuError::Failed(e.to_string()))?;
        let data = slice.get_mapped_range().map_err(|e| GpuError::Failed(e.to_string()))?;
        Ok(bytemuck::cast_slice(&data).to_vec())
    }
}

/// The frame's arrays as the shader reads them.
struct Inputs {
    points: Vec<[f32; 4]>,
    points_lo: Vec<[f32; 4]>,
    /// lo, 1 / width of the scalar range, 1 / the unit distance.
    mapping: [f32; 3],
    exact: bool,
    breakpoints: Vec<f32>,
    /// Per interval: (u at its start, width, opacity at both ends), colour at its start, at its end.
    intervals: Vec<[f32; 12]>,
    /// The field's value per cell, for cell data.
    cell_values: Option<Vec<f32>>,
    across: Vec<[u32; 4]>,
    boundary: Vec<u32>,
    entry_offsets: Vec<u32>,
    entries: Vec<u32>,
    rays: Vec<[f32; 4]>,
}

impl Inputs {
    fn of(
        frame: &Frame<'_>,
        scalars: Scalars<'_>,
        settings: &RenderSettings,
        mapping: &tetray::transfer::ScalarMapping,
    ) -> Inputs {
        let width = mapping.hi - mapping.lo;
        let inv_width = if width > 0.0 { 1.0 / width } else { 0.0 };
        let mapping_f32 = [mapping.lo as f32, inv_width as f32, (1.0 / mapping.unit_distance) as f32];
        let transfer = &settings.transfer;
        let breakpoints = transfer.breakpoints().iter().map(|&b| b as f32).collect();
        let intervals = transfer
            .intervals()
            .iter()
            .map(|iv| {
                let (c0, c1) = (iv.rgb[0], iv.rgb[1]);
                let w = iv.u[1] - iv.u[0];
                let w = if w.is_finite() { w as f32 } else { 0.0 };
                [iv.u[0] as f32, w, iv.opacity[0] as f32, iv.opacity[1] as f32, c0[0] as f32, c0[1] as f32]
                    .into_iter()
                    .chain([c0[2] as f32, 0.0, c1[0] as f32, c1[1] as f32, c1[2] as f32, 0.0])
                    .collect::<Vec<f32>>()
                    .try_into()
                    .expect("12 values")
            })
            .collect();
        let exact = settings.options.integrator == IntegratorKind::Exact;
        let (point_values, cell_values) = match scalars {
            Scalars::Point(v) => (Some(v), None),
            Scalars::Cell(v) => (None, Some(v.iter().map(|&x| x as f32).collect())),
        };
        let points = frame
            .view_points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let s = point_values.map_or(0.0, |v| v[i]);
                [p[0] as f32, p[1] as f32, p[2] as f32, s as f32]
            })
            .collect();
        let points_lo = frame.view_points.iter().map(|p| [low(p[0]), low(p[1]), low(p[2]), 0.0]).collect();
        let topology = frame.topology;
        let across = (0..frame.mesh.tets().len() as u32)
            .map(|c| {
                std::array::from_fn(|k| match topology.across(c, k) {
                    Across::Cell(n) => n,
                    Across::Boundary(b) => BOUNDARY | b,
                })
            })
            .collect();
        let boundary = topology.boundary_faces().iter().map(|b| b.cell << 2 | u32::from(b.face)).collect();
        let (w, h) = (frame.size.width, frame.size.height);
        let mut entry_offsets = Vec::with_capacity(w as usize * h as usize + 1);
        let mut entries = Vec::new();
        let mut rays = Vec::with_capacity(w as usize * h as usize);
        entry_offsets.push(0);
        for y in 0..h {
            for x in 0..w {
                let p = (y * w + x) as usize;
                entries.extend(frame.entries(p).iter().map(|e| e.boundary_face));
                entry_offsets.push(entries.len() as u32);
                let (rx, ry) = match frame.ray(x, y) {
                    AnyRay::Perspective(r) => (r.x, r.y),
                    AnyRay::Ortho(r) => (r.x, r.y),
                };
                rays.push([rx as f32, ry as f32, low(rx), low(ry)]);
            }
        }
        Inputs {
            points,
            points_lo,
            mapping: mapping_f32,
            exact,
            breakpoints,
            intervals,
            cell_values,
            across,
            boundary,
            entry_offsets,
            entries,
            rays,
        }
    }
}

/// What f32 leaves of `x`: `x - (x as f32)`, so that the pair holds `x` to about 2^-48 of it.
fn low(x: f64) -> f32 {
    (x - f64::from(x as f32)) as f32
}
