//! The frame renderer: pixels in tiles over all cores, each ray walked and integrated independently.
//!
//! Every pixel's value depends only on its own ray, so the image is bit-identical whatever the thread count
//! or tile order. Rendering is shaped for an interactive viewer: it can be cancelled between tiles,
//! reports each tile as it finishes, and can go coarse to fine (every 8th pixel first, then every 4th, ...)
//! so that a viewer can show a usable picture early.
//!
//! Where the mesh's connected pieces may overlap in space ([`crate::topology::Topology::pieces_may_overlap`]),
//! each ray is walked whole and its segments merged by depth before they are integrated, the media of
//! cells sharing a stretch superposed ([`crate::integrate::superpose`]); rays whose paths do not overlap
//! are composited path after path, exactly as in a mesh of one piece.

use crate::camera::{dot, sub};
use crate::frame::{AnyRay, Frame};
use crate::gradients::{Barycentric, PointGradients};
use crate::image::Image;
use crate::integrate::surfaces::{
    cell_gradient, clip_interval, composite_surface, iso_crossings, sub_segment, ClipPlane, Isosurface, Lighting,
    Normals,
};
use crate::integrate::{AnyIntegrator, Integrator, IntegratorKind, PixelLight, SegmentLit, Shading};
use crate::walk::{walk_pixel, walk_pixel_canonical, walk_ray_entries, Flow, RayReport, Scalars, Segment};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// How to render a frame.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    pub integrator: IntegratorKind,
    /// Stop a ray once its opacity reaches this value (e.g. 0.999); `None` walks every ray to the end.
    pub early_termination: Option<f64>,
    /// Tile edge in pixels.
    pub tile_size: u32,
    /// Coarse-to-fine passes (strides 8, 4, 2, 1) instead of one pass.
    pub progressive: bool,
    /// The seed paper's remedies for "bad" pixels (section 2.7), for comparison only: tetray walks every
    /// ray exactly, so by default nothing is patched.
    pub degenerate_fix: DegenerateFix,
    /// Isosurfaces composited in depth order with the volume (point data only), lit with the normal at
    /// the crossing ([`RenderOptions::normals`]).
    pub isosurfaces: Vec<Isosurface>,
    /// Gradient lighting of the volume (shaded volume rendering) with a headlight; `None` is unshaded.
    pub lighting: Option<Lighting>,
    /// The normals of isosurfaces and shading: interpolated point gradients (`Smooth`, the default) or
    /// each cell's constant gradient (`Flat`).
    pub normals: Normals,
    /// Clipping planes (world coordinates): each ray keeps its part on the kept side of all of them.
    pub clip_planes: Vec<ClipPlane>,
    /// How rays are walked (the same image either way).
    pub walk: WalkMode,
}

/// How the renderer walks its rays. Both modes give the same image bit for bit; `OneRay` is there to
/// compare them and to measure.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum WalkMode {
    /// Eight rays at a time in vector lanes ([`crate::walk::lanes`]) where the CPU has AVX-512 and the
    /// frame allows (point data, no clipping, isosurfaces or lighting; perspective or orthographic);
    /// otherwise one at a time.
    #[default]
    Auto,
    /// One ray at a time ([`crate::walk::RayCursor`]).
    OneRay,
}

/// What to do with pixels whose ray passed exactly through a vertex or along an edge or face (the rays
/// the paper calls degenerate: here, rays that needed the symbolic tie rule).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DegenerateFix {
    /// Keep the exact result (the default).
    #[default]
    None,
    /// Replace the pixel by the mean of its non-degenerate 8-neighbours (the paper's local averaging).
    Average,
    /// Replace the pixel by the mean of four rays at its quarter points (the paper's supersampling).
    Supersample,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            integrator: IntegratorKind::Exact,
            early_termination: None,
            tile_size: 16,
            progressive: false,
            degenerate_fix: DegenerateFix::None,
            isosurfaces: Vec::new(),
            lighting: None,
            normals: Normals::Smooth,
            clip_planes: Vec::new(),
            walk: WalkMode::Auto,
        }
    }
}

impl RenderOptions {
    /// Whether a frame with these options lights anything with smooth normals, and so needs the point
    /// gradients of a point field ([`crate::gradients`]). MIP shows no lighting.
    pub fn needs_point_gradients(&self) -> bool {
        self.normals == Normals::Smooth
            && self.integrator != IntegratorKind::Mip
            && (self.lighting.is_some() || !self.isosurfaces.is_empty())
    }
}

/// A finished tile, as reported to the progress callback.
#[derive(Clone, Debug)]
pub struct TileReport<'a> {
    /// Pass number (0 for a single pass; 0..4 coarse to fine when progressive).
    pub pass: usize,
    pub passes: usize,
    /// Tile rectangle in pixels: `[x0, y0, x1, y1)`.
    pub rect: [u32; 4],
    /// The pixels this tile computed in this pass: (row-major index, premultiplied RGBA).
    pub pixels: &'a [(u32, [f32; 4])],
    /// Tiles finished so far over all passes, and the total.
    pub tiles_done: usize,
    pub tiles_total: usize,
}

/// Hooks into a running render.
#[derive(Clone, Copy, Default)]
pub struct RenderControl<'a> {
    /// Set to true (from any thread) to stop at the next tile.
    pub cancel: Option<&'a AtomicBool>,
    /// Called once per finished tile, from worker threads.
    pub on_tile: Option<&'a (dyn Fn(&TileReport<'_>) + Sync)>,
}

/// The render was cancelled through [`RenderControl::cancel`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("rendering was cancelled")]
pub struct Cancelled;

/// `Err(Cancelled)` once `cancel` is set: the check Prep I makes between its chunks of work.
#[inline]
pub(crate) fn check_cancel(cancel: Option<&AtomicBool>) -> Result<(), Cancelled> {
    match cancel {
        Some(flag) if flag.load(Ordering::Relaxed) => Err(Cancelled),
        _ => Ok(()),
    }
}

/// Ray statistics of one frame (the degenerate-ray figures of the paper's section 2.7 and more).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayStats {
    pub rays: u64,
    /// Rays that met the mesh.
    pub active_pixels: u64,
    /// Segments walked (one per cell per ray).
    pub cell_steps: u64,
    /// Rays where an edge test needed exact arithmetic.
    pub exact_rays: u64,
    /// Rays where an edge test was an exact tie and took the symbolic rule.
    pub tie_rays: u64,
    /// Rays with a crossing placed by the planar fallback (ray in a face's plane).
    pub planar_rays: u64,
    /// Rays whose walk could not continue. Always 0 unless there is a bug.
    pub failed_rays: u64,
    /// Segments skipped because a scalar was NaN.
    pub nan_segments: u64,
    /// Pixels replaced by a [`DegenerateFix`].
    pub fixed_pixels: u64,
}

impl RayStats {
    fn add(&mut self, r: &RayReport, nan_segments: u64) {
        self.rays += 1;
        self.active_pixels += r.active as u64;
        self.cell_steps += r.steps;
        self.exact_rays += (r.predicates.exact > 0) as u64;
        self.tie_rays += (r.predicates.ties > 0) as u64;
        self.planar_rays += (r.planar_crossings > 0) as u64;
        self.failed_rays += r.failed as u64;
        self.nan_segments += nan_segments;
    }
    fn merge(&mut self, o: &RayStats) {
        self.rays += o.rays;
        self.active_pixels += o.active_pixels;
        self.cell_steps += o.cell_steps;
        self.exact_rays += o.exact_rays;
        self.tie_rays += o.tie_rays;
        self.planar_rays += o.planar_rays;
        self.failed_rays += o.failed_rays;
        self.nan_segments += o.nan_segments;
        self.fixed_pixels += o.fixed_pixels;
    }
}

/// Everything between the walk and the integrator, per segment: NaN cells skipped, clipping, isosurfaces,
/// lighting, early termination.
pub struct RayShader<'a> {
    frame: &'a Frame<'a>,
    scalars: Scalars<'a>,
    integrator: &'a AnyIntegrator<'a>,
    stop_at: f64,
    isosurfaces: &'a [Isosurface],
    lighting: Option<Lighting>,
    /// Isosurfaces are always lit; by the volume's lighting when it has one.
    surface_lighting: Lighting,
    /// The clipping planes in view space.
    clip_planes: Vec<ClipPlane>,
    /// Point gradients (world space) for smooth normals; `None`: each cell's own gradient.
    point_gradients: Option<&'a [[f32; 3]]>,
    /// The view basis (right, up, forward), which turns world-space normals into view space.
    basis: [[f64; 3]; 3],
    /// No clipping, isosurfaces or lighting: segments go straight to the integrator.
    plain: bool,
    /// Plain, and walked eight rays at a time ([`WalkMode::Auto`]).
    lanes: bool,
    /// The mesh's pieces may overlap in space: rays are merged by depth ([`RayShader::shade_overlapping`]).
    overlapping: bool,
}

/// Whether the lanes can walk this frame's rays: point scalars on a CPU with AVX-512, either projection
/// (see [`crate::walk::lanes`]).
fn lanes_suit(frame: &Frame<'_>, scalars: Scalars<'_>) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        let _ = frame;
        matches!(scalars, Scalars::Point(_)) && crate::walk::lanes::available()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (frame, scalars);
        false
    }
}

/// [`RayShader::shade_plain`]'s accumulation, one ray per lane.
#[cfg(target_arch = "x86_64")]
struct LaneShading<'s, I> {
    integrator: &'s I,
    stop_at: f64,
    lights: [PixelLight; crate::walk::lanes::RAYS],
    nan: [u64; crate::walk::lanes::RAYS],
    done: Vec<(u32, [f32; 4], RayReport, u64)>,
}

#[cfg(target_arch = "x86_64")]
impl<I: Integrator> crate::walk::lanes::LaneConsumer for LaneShading<'_, I> {
    #[inline]
    fn begin(&mut self, lane: usize, _pixel: usize) {
        self.lights[lane] = PixelLight::default();
        self.nan[lane] = 0;
    }

    #[inline(always)]
    fn segment(&mut self, lane: usize, seg: &Segment) -> Flow {
        if seg.s_in.is_nan() || seg.s_out.is_nan() {
            self.nan[lane] += 1;
            return Flow::Continue;
        }
        let light = &mut self.lights[lane];
        self.integrator.add_segment(light, seg);
        if light.opacity >= self.stop_at {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }

    fn end(&mut self, lane: usize, pixel: usize, report: &RayReport) {
        let rgba = self.integrator.finish(&self.lights[lane]);
        self.done.push((pixel as u32, rgba.map(|c| c as f32), *report, self.nan[lane]));
    }
}

/// The normal inside one cell, for lighting (see [`crate::integrate::surfaces`]).
enum CellNormals {
    /// No direction anywhere: cell data, a flat cell.
    None,
    /// The cell's own gradient (view space).
    Flat(Option<[f64; 3]>),
    /// The four point gradients (world space), interpolated with the cell's barycentric coordinates.
    Smooth { barycentric: Barycentric, gradients: [[f64; 3]; 4] },
}

impl<'a> RayShader<'a> {
    /// The shader of one frame. `point_gradients`, of the frame's point field, gives smooth normals (see
    /// [`RenderOptions::needs_point_gradients`]); without them lighting uses each cell's gradient.
    pub fn new(
        frame: &'a Frame<'a>,
        scalars: Scalars<'a>,
        integrator: &'a AnyIntegrator<'a>,
        options: &'a RenderOptions,
        point_gradients: Option<&'a PointGradients>,
    ) -> Self {
        let [right, up, forward] = frame.camera.basis();
        let eye = frame.camera.position;
        let to_view = |v: [f64; 3]| [dot(v, right), dot(v, up), dot(v, forward)];
        let clip_planes: Vec<ClipPlane> = options
            .clip_planes
            .iter()
            .map(|p| ClipPlane { point: to_view(sub(p.point, eye)), normal: to_view(p.normal) })
            .collect();
        let plain = clip_planes.is_empty() && options.isosurfaces.is_empty() && options.lighting.is_none();
        let overlapping = frame.topology.pieces_may_overlap();
        RayShader {
            frame,
            scalars,
            integrator,
            stop_at: options.early_termination.unwrap_or(f64::INFINITY),
            isosurfaces: &options.isosurfaces,
            lighting: options.lighting,
            surface_lighting: options.lighting.unwrap_or_default(),
            plain,
            lanes: plain && !overlapping && options.walk == WalkMode::Auto && lanes_suit(frame, scalars),
            overlapping,
            clip_planes,
            point_gradients: point_gradients.map(PointGradients::as_slice),
            basis: [right, up, forward],
        }
    }

    /// The distances along pixel `pixel`'s ray (row-major) that the clipping planes keep: `(lo, hi)`,
    /// infinite without planes, empty when `lo > hi`. For other back ends that clip as this shader does.
    pub fn kept_distances(&self, pixel: usize) -> (f64, f64) {
        let w = self.frame.size.width as usize;
        self.kept_interval(&RayLine::of(self.frame.ray((pixel % w) as u32, (pixel / w) as u32)))
    }

    /// Walks and integrates the ray of pixel `pixel` (row-major).
    pub fn shade_pixel(&self, pixel: usize) -> ([f32; 4], RayReport, u64) {
        let w = self.frame.size.width as usize;
        let ray = self.frame.ray((pixel % w) as u32, (pixel / w) as u32);
        self.shade(ray, RaySource::Pixel(pixel))
    }

    /// Walks and integrates any ray, finding its entry faces by search (for rays off the pixel centres).
    pub fn shade_ray(&self, ray: AnyRay) -> ([f32; 4], RayReport, u64) {
        let entries = self.frame.entries_for_ray(&ray);
        self.shade(ray, RaySource::Ray(ray, &entries))
    }

    /// Walks `source`, handing each segment to `emit`; generic so that the plain path inlines into the walk.
    fn walk(&self, source: RaySource<'_>, emit: impl FnMut(&Segment) -> Flow) -> RayReport {
        match source {
            RaySource::Pixel(pixel) => walk_pixel(self.frame, self.scalars, pixel, emit),
            RaySource::Ray(AnyRay::Ortho(r), entries) => walk_ray_entries(self.frame, self.scalars, &r, entries, emit),
            RaySource::Ray(AnyRay::Perspective(r), entries) => {
                walk_ray_entries(self.frame, self.scalars, &r, entries, emit)
            }
        }
    }

    /// The normals inside `cell` (point data only: cell data has no gradient inside a cell).
    fn cell_normals(&self, cell: u32) -> CellNormals {
        let Scalars::Point(values) = self.scalars else { return CellNormals::None };
        let tet = self.frame.mesh.tets()[cell as usize];
        let p = tet.map(|v| self.frame.view_points[v as usize]);
        match self.point_gradients {
            None => CellNormals::Flat(cell_gradient(p, tet.map(|v| values[v as usize]))),
            Some(g) => match Barycentric::new(p) {
                Some(barycentric) => {
                    CellNormals::Smooth { barycentric, gradients: tet.map(|v| g[v as usize].map(f64::from)) }
                }
                None => CellNormals::None,
            },
        }
    }

    /// The normal (view space, not normalised) at the view-space point `x` of a cell.
    fn normal_at(&self, normals: &CellNormals, x: [f64; 3]) -> Option<[f64; 3]> {
        match normals {
            CellNormals::None => None,
            CellNormals::Flat(g) => *g,
            CellNormals::Smooth { barycentric, gradients: g } => {
                let w = barycentric.weights(x);
                let n = [0, 1, 2].map(|k| w[0] * g[0][k] + w[1] * g[1][k] + w[2] * g[2][k] + w[3] * g[3][k]);
                Some(self.basis.map(|axis| dot(n, axis)))
            }
        }
    }

    /// The volume lighting of `seg` under `lighting`: constant for flat normals, else the factors at its
    /// two ends.
    fn segment_lit(&self, lighting: &Lighting, normals: &CellNormals, seg: &Segment, line: &RayLine) -> SegmentLit {
        match normals {
            CellNormals::Smooth { .. } => SegmentLit {
                entry: lighting.lit(self.normal_at(normals, line.at(seg.t_in))),
                exit: lighting.lit(self.normal_at(normals, line.at(seg.t_out))),
            },
            _ => SegmentLit::constant(lighting.lit(self.normal_at(normals, [0.0; 3]))),
        }
    }

    fn shade(&self, ray: AnyRay, source: RaySource<'_>) -> ([f32; 4], RayReport, u64) {
        if self.overlapping {
            return self.shade_overlapping(ray, source);
        }
        if self.plain {
            // The common case, one call per cell step: dispatched once per ray to a walk with the integrator
            // compiled into it.
            return match self.integrator {
                AnyIntegrator::Exact(i) => self.shade_plain(i, source),
                AnyIntegrator::Bunyk(i) => self.shade_plain(i, source),
                AnyIntegrator::Mip(i) => self.shade_plain(i, source),
            };
        }
        self.shade_general(ray, source)
    }

    /// The pixels `pixels` shaded as [`RayShader::shade_pixel`] does, eight rays at a time: (index, RGBA,
    /// report, NaN segments) in pixel order. Only for a shader with `lanes` set.
    #[cfg(target_arch = "x86_64")]
    fn shade_lanes(&self, pixels: &[u32]) -> Vec<(u32, [f32; 4], RayReport, u64)> {
        fn run<I: Integrator>(
            shader: &RayShader<'_>,
            integrator: &I,
            pixels: &[u32],
        ) -> Vec<(u32, [f32; 4], RayReport, u64)> {
            let mut lanes = LaneShading {
                integrator,
                stop_at: shader.stop_at,
                lights: [PixelLight::default(); crate::walk::lanes::RAYS],
                nan: [0; crate::walk::lanes::RAYS],
                done: Vec::with_capacity(pixels.len()),
            };
            crate::walk::lanes::walk_pixels(shader.frame, shader.scalars, pixels, &mut lanes);
            lanes.done.sort_unstable_by_key(|d| d.0);
            lanes.done
        }
        match self.integrator {
            AnyIntegrator::Exact(i) => {
                // Eight segments at a time as well (`integrate::lanes`).
                let mut lanes = crate::integrate::lanes::ExactLanes::new(i, self.stop_at, pixels.len());
                crate::walk::lanes::walk_pixels(self.frame, self.scalars, pixels, &mut lanes);
                lanes.done.sort_unstable_by_key(|d| d.0);
                lanes.done
            }
            AnyIntegrator::Bunyk(i) => run(self, i, pixels),
            AnyIntegrator::Mip(i) => {
                let mut lanes = crate::integrate::lanes::MipLanes::new(i, self.stop_at, pixels.len());
                crate::walk::lanes::walk_pixels(self.frame, self.scalars, pixels, &mut lanes);
                lanes.done.sort_unstable_by_key(|d| d.0);
                lanes.done
            }
        }
    }

    #[cfg(not(target_arch = "x86_64"))]
    fn shade_lanes(&self, _pixels: &[u32]) -> Vec<(u32, [f32; 4], RayReport, u64)> {
        unreachable!("lanes are x86-64 only")
    }

    /// The ray of `pixel` as its runs through the cells walked (see [`Run`]), appended to `runs` in ray
    /// order, with clipping, isosurfaces and lighting applied as [`RayShader::shade_pixel`] applies them,
    /// but not early termination (a run does not know what lies in front of it), and each run integrated
    /// from nothing: so that runs of other meshes (another rank's cells: `tetray-dist`) can be merged with
    /// them by depth and composited front to back. The paths of pieces that overlap in depth are not
    /// superposed here. Returns the walk's report and the segments skipped for NaN scalars.
    pub fn shade_pixel_runs(&self, pixel: usize, runs: &mut Vec<Run>) -> (RayReport, u64) {
        let w = self.frame.size.width as usize;
        let line = RayLine::of(self.frame.ray((pixel % w) as u32, (pixel / w) as u32));
        let keep = self.kept_interval(&line);
        let first = runs.len();
        let mut crossings = Vec::new();
        let mut nan = 0u64;
        let mut parts = Runs { integrator: self.integrator, runs };
        // Runs start and end on boundary faces, placed canonically so that a mesh sharing the face (another
        // rank's part) places the crossing at the same distance, bit for bit.
        let report = walk_pixel_canonical(self.frame, self.scalars, pixel, |seg: &Segment| {
            if seg.s_in.is_nan() || seg.s_out.is_nan() {
                nan += 1;
                return Flow::Continue;
            }
            let continues = parts.runs.len() > first
                && parts.runs.last().is_some_and(|run| run.t_out.to_bits() == seg.t_in.to_bits());
            if !continues {
                parts.runs.push(Run { t_in: seg.t_in, t_out: seg.t_in, light: PixelLight::default() });
            }
            if self.plain {
                let run = parts.runs.last_mut().expect("opened above");
                self.integrator.add_segment(&mut run.light, seg);
            } else if seg.t_in < keep.1 {
                self.shade_segment(seg, &line, keep, &mut crossings, &mut parts);
            }
            parts.runs.last_mut().expect("opened above").t_out = seg.t_out;
            Flow::Continue
        });
        (report, nan)
    }

    /// [`RayShader::shade`] without clipping, isosurfaces or lighting.
    fn shade_plain(&self, integrator: &impl Integrator, source: RaySource<'_>) -> ([f32; 4], RayReport, u64) {
        let mut light = PixelLight::default();
        let mut nan = 0u64;
        let report = self.walk(source, |seg: &Segment| {
            if seg.s_in.is_nan() || seg.s_out.is_nan() {
                nan += 1;
                return Flow::Continue;
            }
            integrator.add_segment(&mut light, seg);
            if light.opacity >= self.stop_at {
                Flow::Stop
            } else {
                Flow::Continue
            }
        });
        let rgba = integrator.finish(&light);
        (rgba.map(|c| c as f32), report, nan)
    }

    /// [`RayShader::shade`] with clipping planes, isosurfaces or lighting.
    fn shade_general(&self, ray: AnyRay, source: RaySource<'_>) -> ([f32; 4], RayReport, u64) {
        let mut out = Compositing { integrator: self.integrator, light: PixelLight::default() };
        let mut nan = 0u64;
        let line = RayLine::of(ray);
        let keep = self.kept_interval(&line);
        let mut crossings = Vec::new();
        let report = self.walk(source, |seg: &Segment| {
            if seg.s_in.is_nan() || seg.s_out.is_nan() {
                nan += 1;
                return Flow::Continue;
            }
            // Past the clipping planes' far end: later paths start further still.
            if seg.t_in >= keep.1 {
                return Flow::Stop;
            }
            self.shade_segment(seg, &line, keep, &mut crossings, &mut out);
            if out.light.opacity >= self.stop_at {
                Flow::Stop
            } else {
                Flow::Continue
            }
        });
        let rgba = self.integrator.finish(&out.light);
        (rgba.map(|c| c as f32), report, nan)
    }

    /// The part of the ray on the kept side of every clipping plane.
    fn kept_interval(&self, line: &RayLine) -> (f64, f64) {
        if self.clip_planes.is_empty() {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            clip_interval(&self.clip_planes, line.origin, line.direction)
        }
    }

    /// One segment (finite scalars) clipped to `keep`, cut at its isosurfaces and lit, into `out`.
    fn shade_segment(
        &self,
        seg: &Segment,
        line: &RayLine,
        keep: (f64, f64),
        crossings: &mut Vec<(f64, usize)>,
        out: &mut impl ShadedParts,
    ) {
        let (keep_lo, keep_hi) = keep;
        let seg = if seg.t_in < keep_lo || seg.t_out > keep_hi {
            let (t0, t1) = (seg.t_in.max(keep_lo), seg.t_out.min(keep_hi));
            if t0 >= t1 {
                return;
            }
            sub_segment(seg, t0, t1)
        } else {
            *seg
        };
        iso_crossings(&seg, self.isosurfaces, crossings);
        let normals = if self.lighting.is_some() || !crossings.is_empty() {
            self.cell_normals(seg.cell)
        } else {
            CellNormals::None
        };
        let lit = match &self.lighting {
            Some(lighting) => self.segment_lit(lighting, &normals, &seg, line),
            None => SegmentLit::NONE,
        };
        if crossings.is_empty() {
            out.volume(&seg, lit);
            return;
        }
        // The volume's lighting stays linear along the whole segment: each part takes its share.
        let length = seg.t_out - seg.t_in;
        let fraction = |t: f64| if length > 0.0 { (t - seg.t_in) / length } else { 0.0 };
        let mut t = seg.t_in;
        for &(t_iso, k) in crossings.iter() {
            out.volume(&sub_segment(&seg, t, t_iso), lit.between(fraction(t), fraction(t_iso)));
            let iso = &self.isosurfaces[k];
            let surface_lit = self.surface_lighting.lit(self.normal_at(&normals, line.at(t_iso)));
            out.surface(t_iso, iso.rgb.map(|c| surface_lit.scale * c + surface_lit.offset), iso.opacity);
            t = t_iso;
        }
        out.volume(&sub_segment(&seg, t, seg.t_out), lit.between(fraction(t), 1.0));
    }

    /// [`RayShader::shade`] where the mesh's pieces may overlap ([`crate::topology::Topology::pieces_may_overlap`]):
    /// the whole ray is walked first. If its paths do not overlap in depth its parts are composited in
    /// order, exactly as [`RayShader::shade_general`] would; else the ray is cut at every end of every part
    /// and every surface, and each stretch covered by several cells gets their media superposed.
    fn shade_overlapping(&self, ray: AnyRay, source: RaySource<'_>) -> ([f32; 4], RayReport, u64) {
        let mut nan = 0u64;
        let line = RayLine::of(ray);
        let keep = self.kept_interval(&line);
        let mut segments: Vec<Segment> = Vec::new();
        let report = self.walk(source, |seg: &Segment| {
            if seg.s_in.is_nan() || seg.s_out.is_nan() {
                nan += 1;
            } else if seg.t_in < keep.1 {
                segments.push(*seg);
            }
            Flow::Continue
        });
        let mut far = f64::NEG_INFINITY;
        let overlapping = segments.iter().any(|seg| {
            let before = seg.t_in < far;
            far = far.max(seg.t_out);
            before
        });
        let mut crossings = Vec::new();
        let light = if !overlapping {
            let mut out = Compositing { integrator: self.integrator, light: PixelLight::default() };
            for seg in &segments {
                if self.plain {
                    out.integrator.add_segment(&mut out.light, seg);
                } else {
                    self.shade_segment(seg, &line, keep, &mut crossings, &mut out);
                }
                if out.light.opacity >= self.stop_at {
                    break;
                }
            }
            out.light
        } else {
            let mut parts = Collected::default();
            for seg in &segments {
                self.shade_segment(seg, &line, keep, &mut crossings, &mut parts);
            }
            parts.composite(self.integrator, self.stop_at)
        };
        let rgba = self.integrator.finish(&light);
        (rgba.map(|c| c as f32), report, nan)
    }
}

/// A run of a ray through the cells walked: consecutive segments, each starting where the last ended
/// (bit for bit), and their light integrated from nothing (what [`RayShader::shade_pixel_runs`] gives).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Run {
    /// Where the run starts and ends along the ray (the walk's segments, before clipping).
    pub t_in: f64,
    pub t_out: f64,
    pub light: PixelLight,
}

/// Parts composited into the run they belong to.
struct Runs<'i, 'o, I> {
    integrator: &'i I,
    runs: &'o mut Vec<Run>,
}

impl<I: Integrator> ShadedParts for Runs<'_, '_, I> {
    fn volume(&mut self, seg: &Segment, lit: SegmentLit) {
        let run = self.runs.last_mut().expect("a run is opened before its parts");
        self.integrator.add_lit_segment(&mut run.light, seg, lit);
    }
    fn surface(&mut self, _t: f64, rgb: [f64; 3], opacity: f64) {
        let run = self.runs.last_mut().expect("a run is opened before its parts");
        composite_surface(&mut run.light, rgb, opacity);
    }
}

/// Where [`RayShader::shade_segment`] puts the parts of a segment, in ray order.
trait ShadedParts {
    /// A part of the volume, with its lighting.
    fn volume(&mut self, seg: &Segment, lit: SegmentLit);
    /// An isosurface at distance `t`, lit colour `rgb`.
    fn surface(&mut self, t: f64, rgb: [f64; 3], opacity: f64);
}

/// Parts composited as they come (paths that do not overlap in depth).
struct Compositing<'i, I> {
    integrator: &'i I,
    light: PixelLight,
}

impl<I: Integrator> ShadedParts for Compositing<'_, I> {
    fn volume(&mut self, seg: &Segment, lit: SegmentLit) {
        self.integrator.add_lit_segment(&mut self.light, seg, lit);
    }
    fn surface(&mut self, _t: f64, rgb: [f64; 3], opacity: f64) {
        composite_surface(&mut self.light, rgb, opacity);
    }
}

/// Parts of paths that overlap in depth, kept to be merged.
#[derive(Default)]
struct Collected {
    volume: Vec<(Segment, SegmentLit)>,
    surfaces: Vec<(f64, [f64; 3], f64)>,
}

impl ShadedParts for Collected {
    fn volume(&mut self, seg: &Segment, lit: SegmentLit) {
        if seg.t_out > seg.t_in {
            self.volume.push((*seg, lit));
        }
    }
    fn surface(&mut self, t: f64, rgb: [f64; 3], opacity: f64) {
        self.surfaces.push((t, rgb, opacity));
    }
}

impl Collected {
    /// Merges the parts by depth: cut at every end of every part and at every surface, each stretch of
    /// one part integrated as usual, each stretch of several with their media superposed, the surfaces
    /// composited where they are. Stops once the opacity reaches `stop_at`.
    fn composite(mut self, integrator: &impl Integrator, stop_at: f64) -> PixelLight {
        let mut light = PixelLight::default();
        self.volume.sort_by(|a, b| a.0.t_in.total_cmp(&b.0.t_in));
        // Stable: surfaces at one distance keep the order their cells gave them.
        self.surfaces.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut cuts: Vec<f64> = self.volume.iter().flat_map(|(s, _)| [s.t_in, s.t_out]).collect();
        cuts.extend(self.surfaces.iter().map(|s| s.0));
        cuts.sort_by(f64::total_cmp);
        cuts.dedup();
        let (mut next_part, mut next_surface) = (0, 0);
        let mut active: Vec<(Segment, SegmentLit)> = Vec::new();
        let mut stretch: Vec<(Segment, SegmentLit)> = Vec::new();
        for (i, &a) in cuts.iter().enumerate() {
            while let Some(&(t, rgb, opacity)) = self.surfaces.get(next_surface) {
                if t > a {
                    break;
                }
                composite_surface(&mut light, rgb, opacity);
                next_surface += 1;
            }
            if light.opacity >= stop_at {
                break;
            }
            let Some(&b) = cuts.get(i + 1) else { break };
            active.retain(|(s, _)| s.t_out > a);
            while let Some(part) = self.volume.get(next_part) {
                if part.0.t_in > a {
                    break;
                }
                active.push(*part);
                next_part += 1;
            }
            match active.as_slice() {
                [] => {}
                // A whole part alone: as if nothing overlapped.
                [(seg, lit)] if seg.t_in == a && seg.t_out == b => integrator.add_lit_segment(&mut light, seg, *lit),
                parts => {
                    stretch.clear();
                    stretch.extend(parts.iter().map(|(seg, lit)| {
                        let length = seg.t_out - seg.t_in;
                        let (fa, fb) = ((a - seg.t_in) / length, (b - seg.t_in) / length);
                        (sub_segment(seg, a, b), lit.between(fa, fb))
                    }));
                    if let [(seg, lit)] = stretch.as_slice() {
                        integrator.add_lit_segment(&mut light, seg, *lit);
                    } else {
                        integrator.add_superposed(&mut light, &stretch);
                    }
                }
            }
            if light.opacity >= stop_at {
                break;
            }
        }
        light
    }
}

/// A ray as a line in view space: the point at distance `t` is `origin + t direction`.
struct RayLine {
    origin: [f64; 3],
    direction: [f64; 3],
}

impl RayLine {
    fn of(ray: AnyRay) -> RayLine {
        match ray {
            AnyRay::Ortho(r) => RayLine { origin: [r.x, r.y, 0.0], direction: [0.0, 0.0, 1.0] },
            AnyRay::Perspective(r) => {
                RayLine { origin: [0.0; 3], direction: [r.x / r.length, r.y / r.length, 1.0 / r.length] }
            }
        }
    }

    #[inline]
    fn at(&self, t: f64) -> [f64; 3] {
        [0, 1, 2].map(|k| self.origin[k] + t * self.direction[k])
    }
}

/// Where a ray's entry faces come from.
#[derive(Clone, Copy)]
enum RaySource<'e> {
    /// A pixel centre: the frame's entry list.
    Pixel(usize),
    /// Any ray, with its entries found by search.
    Ray(AnyRay, &'e [crate::frame::Entry]),
}

/// Applies the paper's remedy to the degenerate pixels (for comparison with its approach only).
fn fix_degenerate_pixels(shader: &RayShader<'_>, fix: DegenerateFix, image: &mut Image, degenerate: &[u32]) -> u64 {
    let (w, h) = (image.width as i64, image.height as i64);
    let is_bad: std::collections::HashSet<u32> = degenerate.iter().copied().collect();
    let fixed: Vec<(u32, [f32; 4])> = degenerate
        .par_iter()
        .filter_map(|&index| {
            let (x, y) = ((index as i64) % w, (index as i64) / w);
            let mut sum = [0.0f64; 4];
            let mut n = 0;
            match fix {
                DegenerateFix::None => return None,
                DegenerateFix::Average => {
                    for (dx, dy) in (-1..=1).flat_map(|dy| (-1..=1).map(move |dx| (dx, dy))) {
                        let (nx, ny) = (x + dx, y + dy);
                        let neighbour = (ny * w + nx) as u32;
                        if (dx, dy) == (0, 0) || nx < 0 || ny < 0 || nx >= w || ny >= h || is_bad.contains(&neighbour) {
                            continue;
                        }
                        let p = image.pixels[neighbour as usize];
                        (0..4).for_each(|k| sum[k] += p[k] as f64);
                        n += 1;
                    }
                }
                DegenerateFix::Supersample => {
                    for (ox, oy) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
                        let (p, _, _) = shader.shade_ray(shader.frame.ray_at(x as f64 + ox, y as f64 + oy));
                        (0..4).for_each(|k| sum[k] += p[k] as f64);
                        n += 1;
                    }
                }
            }
            (n > 0).then(|| (index, sum.map(|v| (v / n as f64) as f32)))
        })
        .collect();
    for &(index, p) in &fixed {
        image.pixels[index as usize] = p;
    }
    fixed.len() as u64
}

/// The pass (0 = coarsest, 3 = finest) that pixel `(x, y)` belongs to in a coarse-to-fine render:
/// every 8th pixel of every 8th row first, then every 4th, 2nd, and the rest. Other back ends (the GPU's)
/// order their progressive frames by it too.
pub fn progressive_pass(x: u32, y: u32) -> usize {
    match (x | y).trailing_zeros() {
        z if z >= 3 => 0,
        2 => 1,
        1 => 2,
        _ => 3,
    }
}

/// Renders one frame. Fails when cancelled, or when the memory for the image is not there (checked
/// against what is available, then allocated fallibly). When the options light anything with smooth
/// normals ([`RenderOptions::needs_point_gradients`]) and the field is point data, `point_gradients` are
/// the field's ([`crate::Scene::point_gradients`] keeps them from frame to frame); `None` (or gradients of
/// another length) computes them for this frame.
pub fn render_frame(
    frame: &Frame<'_>,
    scalars: Scalars<'_>,
    shading: Shading<'_>,
    options: &RenderOptions,
    point_gradients: Option<&PointGradients>,
    control: RenderControl<'_>,
) -> Result<(Image, RayStats), crate::RenderError> {
    let integrator = AnyIntegrator::new(options.integrator, shading);
    let computed;
    let point_gradients = match scalars {
        Scalars::Point(values) if options.needs_point_gradients() => match point_gradients {
            Some(g) if g.as_slice().len() == values.len() => Some(g),
            _ => {
                computed = PointGradients::compute(frame.mesh, values);
                Some(&computed)
            }
        },
        _ => None,
    };
    let shader = RayShader::new(frame, scalars, &integrator, options, point_gradients);
    let (w, h) = (frame.size.width, frame.size.height);
    let ts = options.tile_size.max(1);
    let tiles: Vec<[u32; 4]> = (0..h.div_ceil(ts))
        .flat_map(|ty| {
            (0..w.div_ceil(ts)).map(move |tx| [tx * ts, ty * ts, ((tx + 1) * ts).min(w), ((ty + 1) * ts).min(h)])
        })
        .collect();
    let passes = if options.progressive { 4 } else { 1 };
    let tiles_total = tiles.len() * passes;
    let done = std::sync::atomic::AtomicUsize::new(0);
    // Each tile writes its pixels into the image as it finishes (one short lock per tile), so no copy of
    // the whole image is held besides the image itself.
    // The entry lists are known now: the image is the last large allocation of the frame.
    let pixels = w as u64 * h as u64;
    crate::memory::Estimate::new(format!("a {w}x{h} frame"))
        .with("float image", pixels * 16)
        .with("its 8-bit copy for the PNG", pixels * 4)
        .check()?;
    let image = std::sync::Mutex::new(Image::try_new(w, h)?);
    let mut stats = RayStats::default();
    let degenerate = std::sync::Mutex::new(Vec::<u32>::new());
    for pass in 0..passes {
        let results: Vec<Option<RayStats>> = tiles
            .par_iter()
            .map(|&rect| {
                if control.cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                    return None;
                }
                let mut pixels = Vec::with_capacity(((rect[2] - rect[0]) * (rect[3] - rect[1])) as usize);
                let mut tile_stats = RayStats::default();
                let mut record = |index: u32, rgba: [f32; 4], report: &RayReport, nan: u64| {
                    tile_stats.add(report, nan);
                    if report.predicates.ties > 0 {
                        degenerate.lock().unwrap_or_else(|e| e.into_inner()).push(index);
                    }
                    pixels.push((index, rgba));
                };
                let in_pass = |x: u32, y: u32| !options.progressive || progressive_pass(x, y) == pass;
                if shader.lanes {
                    let list: Vec<u32> = (rect[1]..rect[3])
                        .flat_map(|y| (rect[0]..rect[2]).filter(move |&x| in_pass(x, y)).map(move |x| y * w + x))
                        .collect();
                    for (index, rgba, report, nan) in shader.shade_lanes(&list) {
                        record(index, rgba, &report, nan);
                    }
                } else {
                    for y in rect[1]..rect[3] {
                        for x in rect[0]..rect[2] {
                            if in_pass(x, y) {
                                let index = y * w + x;
                                let (rgba, report, nan) = shader.shade_pixel(index as usize);
                                record(index, rgba, &report, nan);
                            }
                        }
                    }
                }
                {
                    let mut image = image.lock().unwrap_or_else(|e| e.into_inner());
                    for &(i, rgba) in &pixels {
                        image.pixels[i as usize] = rgba;
                    }
                }
                let tiles_done = done.fetch_add(1, Ordering::Relaxed) + 1;
                if let Some(cb) = control.on_tile {
                    cb(&TileReport { pass, passes, rect, pixels: &pixels, tiles_done, tiles_total });
                }
                Some(tile_stats)
            })
            .collect();
        for r in results {
            let Some(tile_stats) = r else { return Err(Cancelled.into()) };
            stats.merge(&tile_stats);
        }
    }
    let mut image = image.into_inner().unwrap_or_else(|e| e.into_inner());
    if options.degenerate_fix != DegenerateFix::None {
        let mut degenerate = degenerate.into_inner().unwrap_or_else(|e| e.into_inner());
        degenerate.sort_unstable();
        stats.fixed_pixels = fix_degenerate_pixels(&shader, options.degenerate_fix, &mut image, &degenerate);
    }
    Ok((image, stats))
}

#[cfg(test)]
mod tests {
    use super::progressive_pass;

    #[test]
    fn progressive_passes_cover_every_pixel_once_coarse_first() {
        let mut counts = [0usize; 4];
        for y in 0..16 {
            for x in 0..16 {
                counts[progressive_pass(x, y)] += 1;
            }
        }
        assert_eq!(counts, [4, 12, 48, 192]);
        assert_eq!(progressive_pass(0, 0), 0);
        assert_eq!(progressive_pass(8, 16), 0);
        assert_eq!(progressive_pass(4, 8), 1);
        assert_eq!(progressive_pass(3, 8), 3);
    }
}
