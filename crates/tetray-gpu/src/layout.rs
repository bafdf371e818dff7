//! What the shader reads, laid out on the CPU (walk.wgsl's bindings): the points in pieces, the cells'
//! records, each chunk's ray records and entry lists, the transfer function's intervals, the dispatch
//! words and the eye's.

use rayon::prelude::*;
use tetray::frame::{AnyRay, Frame};
use tetray::render::RayShader;
use tetray::topology::Across;
use tetray::walk::Scalars;

/// Marks a boundary face in the cells' neighbour words.
pub(crate) const BOUNDARY: u32 = 0x8000_0000;
/// Beyond this, view coordinates times the ray's slope could overflow the f32 side: every ray falls back.
const FAR: f64 = 1e18;

/// What a frame's dispatches share of walk.wgsl's `Params`.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct FrameParams {
    pub(crate) point_shift: u32,
    pub(crate) cell_shift: u32,
    /// The scalar mapping's lo, 1 / its width, 1 / the unit distance.
    pub(crate) map: [f32; 3],
    pub(crate) exact: bool,
    pub(crate) breakpoints: u32,
    pub(crate) cell_data: bool,
    /// Clipping planes: each ray's record has the distances it keeps.
    pub(crate) clip: bool,
    /// [`eye_words`].
    pub(crate) eye: [u32; 3],
}

impl FrameParams {
    /// walk.wgsl's `Params` for round `round` of a chunk of `chunk_len` rays, as 20 words.
    pub(crate) fn words(&self, frame: &Frame<'_>, chunk_len: u32, round: u32, budget: u32) -> [u32; 20] {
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
pub(crate) fn eye_words(frame: &Frame<'_>, scalars: Scalars<'_>) -> [u32; 3] {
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

/// Whether the frame's coordinates are too large for the f32 side (every ray then falls back).
pub(crate) fn too_far(frame: &Frame<'_>) -> bool {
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

/// The most entries of any chunk of `chunk` consecutive pixels of any order: bounded by the largest
/// `chunk` lists of the frame.
pub(crate) fn most_entries(frame: &Frame<'_>, chunk: usize) -> usize {
    let pixels = frame.size.width as usize * frame.size.height as usize;
    let mut counts: Vec<usize> = (0..pixels).map(|p| frame.entries(p).len()).collect();
    if chunk < counts.len() {
        counts.select_nth_unstable_by(chunk, |a, b| b.cmp(a));
        counts.truncate(chunk);
    }
    counts.iter().sum()
}

/// The chunk's ray records (walk.wgsl's `pixels`) and entry lists.
pub(crate) fn chunk_records(
    frame: &Frame<'_>,
    pixels: &[u32],
    shader: Option<&RayShader<'_>>,
) -> (Vec<[f32; 4]>, Vec<u32>) {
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
pub(crate) fn cell_records(mesh: &tetray::Mesh, topology: &tetray::topology::Topology) -> Vec<[u32; 4]> {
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
pub(crate) fn transfer_intervals(transfer: &tetray::transfer::TransferFunction) -> Vec<[f32; 12]> {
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
pub(crate) fn ray_xy(ray: &AnyRay) -> (f64, f64) {
    match ray {
        AnyRay::Perspective(r) => (r.x, r.y),
        AnyRay::Ortho(r) => (r.x, r.y),
    }
}

/// `x` as an f32 pair `hi + lo`, within about `2^-48 |x|`.
pub(crate) fn pair(x: f64) -> [f32; 2] {
    let hi = x as f32;
    [hi, (x - f64::from(hi)) as f32]
}

/// `x` in three pieces: two of at most 12 significant bits (exact in f32, and so is their product with
/// another such piece) and the f32 of the rest, together within `4 u^2 |x|` of it (`u = 2^-24`).
pub(crate) fn pieces(x: f64) -> [f32; 3] {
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
}
