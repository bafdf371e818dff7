//! One rank's part of an image: for every pixel, the fragments of its ray in the rank's cells.
//!
//! A fragment is one contiguous run of the ray through the rank's cells, integrated on its own from
//! nothing: where it starts and ends, and its light. The emission-absorption integral over a run is
//! associative, so compositing a ray's fragments front to back (each rank's, sorted by where they start)
//! gives the light of the whole ray, exactly up to the rounding of the re-associated sums. For a
//! conforming mesh fragments never overlap in depth: ranks share faces, not volume.

use rayon::prelude::*;
use tetray::frame::Frame;
use tetray::gradients::PointGradients;
use tetray::integrate::{AnyIntegrator, IntegratorKind, Shading};
use tetray::render::{RayShader, Run};
use tetray::{RenderError, RenderSettings, Scene};

/// A run of a ray through one rank's cells.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fragment {
    pub t_in: f64,
    pub t_out: f64,
    /// Premultiplied colour and opacity of the run (exact integrator), or the largest scalar in `rgba[0]`
    /// (maximum intensity projection).
    pub rgba: [f64; 4],
}

/// Bytes of one fragment on the wire.
pub const FRAGMENT_BYTES: usize = 48;

impl Fragment {
    pub fn write(&self, out: &mut Vec<u8>) {
        for x in [self.t_in, self.t_out, self.rgba[0], self.rgba[1], self.rgba[2], self.rgba[3]] {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }

    /// The fragment at the start of `bytes` (at least [`FRAGMENT_BYTES`] long).
    pub fn read(bytes: &[u8]) -> Fragment {
        let f = |k: usize| f64::from_le_bytes(bytes[8 * k..8 * k + 8].try_into().expect("8 bytes"));
        Fragment { t_in: f(0), t_out: f(1), rgba: [f(2), f(3), f(4), f(5)] }
    }
}

/// Every pixel's fragments (row-major), in ray order per pixel.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Fragments {
    /// Pixel `p`'s fragments are `fragments[offsets[p]..offsets[p + 1]]`.
    pub offsets: Vec<usize>,
    pub fragments: Vec<Fragment>,
    /// Rays whose walk failed (always 0 unless there is a bug).
    pub failed_rays: u64,
    /// Segments walked.
    pub cell_steps: u64,
}

impl Fragments {
    pub fn of_pixel(&self, p: usize) -> &[Fragment] {
        &self.fragments[self.offsets[p]..self.offsets[p + 1]]
    }
}

/// The integrators whose runs composite exactly: the emission-absorption integral (`exact`) and the
/// maximum. The paper's additive formula (`bunyk`) is not offered: its colour depends on the opacity
/// accumulated before a run in a way a fragment's four numbers do not carry.
pub fn supported(kind: IntegratorKind) -> bool {
    matches!(kind, IntegratorKind::Exact | IntegratorKind::Mip)
}

/// The fragments of every pixel through `scene` (one rank's cells). `settings` must give the range and
/// the unit distance (the whole mesh's, the same on every rank: see [`crate::render::resolve`]).
/// Clipping, isosurfaces and lighting are applied as on one process, with flat normals (each cell's own
/// gradient; [`render_fragments_with`] takes smooth ones); early termination is not (a run does not know
/// what lies in front of it).
pub fn render_fragments(scene: &Scene, settings: &RenderSettings) -> Result<Fragments, RenderError> {
    render_fragments_with(scene, settings, None)
}

/// As [`render_fragments`], lighting with the point gradients `gradients` (smooth normals; the whole
/// mesh's at the points this rank shares with others: see [`crate::render::render`]).
pub fn render_fragments_with(
    scene: &Scene,
    settings: &RenderSettings,
    gradients: Option<&PointGradients>,
) -> Result<Fragments, RenderError> {
    let (scalars, mapping) = scene.mapping(settings)?;
    let frame = Frame::new(&scene.mesh, &scene.topology, &settings.camera, settings.size);
    let integrator = AnyIntegrator::new(settings.options.integrator, Shading { transfer: &settings.transfer, mapping });
    let shader = RayShader::new(&frame, scalars, &integrator, &settings.options, gradients);
    let mip = settings.options.integrator == IntegratorKind::Mip;
    let (w, h) = (settings.size.width as usize, settings.size.height as usize);
    let rows: Vec<(Vec<Vec<Fragment>>, u64, u64)> = (0..h)
        .into_par_iter()
        .map(|y| {
            let (mut failed, mut steps) = (0, 0);
            let mut runs: Vec<Run> = Vec::new();
            let row = (0..w)
                .map(|x| {
                    runs.clear();
                    let (report, _) = shader.shade_pixel_runs(y * w + x, &mut runs);
                    failed += report.failed as u64;
                    steps += report.steps;
                    runs.iter()
                        .map(|run| {
                            let light = &run.light;
                            let rgba = if mip {
                                [light.max_scalar, 0.0, 0.0, 0.0]
                            } else {
                                [light.color[0], light.color[1], light.color[2], light.opacity]
                            };
                            Fragment { t_in: run.t_in, t_out: run.t_out, rgba }
                        })
                        .collect()
                })
                .collect();
            (row, failed, steps)
        })
        .collect();
    let mut result = Fragments { offsets: Vec::with_capacity(w * h + 1), ..Default::default() };
    result.offsets.push(0);
    for (row, failed, steps) in rows {
        result.failed_rays += failed;
        result.cell_steps += steps;
        for pixel in row {
            result.fragments.extend(pixel);
            result.offsets.push(result.fragments.len());
        }
    }
    Ok(result)
}

/// A pixel's light from its fragments (any order, from any ranks): sorted by where they start and
/// composited front to back (exact), or their maximum (MIP: then `rgba[0]` is the largest scalar, and
/// the caller maps it to a colour).
pub fn composite(fragments: &mut [Fragment], mip: bool) -> [f64; 4] {
    if mip {
        let max = fragments.iter().map(|f| f.rgba[0]).fold(f64::NEG_INFINITY, f64::max);
        return [max, 0.0, 0.0, 0.0];
    }
    fragments.sort_by(|a, b| a.t_in.total_cmp(&b.t_in).then(a.t_out.total_cmp(&b.t_out)));
    let (mut color, mut opacity) = ([0.0; 3], 0.0f64);
    for f in fragments.iter() {
        // As the engine composites a piece behind what a ray holds.
        let t = 1.0 - opacity;
        (0..3).for_each(|k| color[k] += t * f.rgba[k]);
        opacity = 1.0 - t * (1.0 - f.rgba[3]);
    }
    [color[0], color[1], color[2], opacity]
}
