//! Scalar histograms, logarithmic scalar ranges, and automatic transfer functions.
//!
//! # Logarithmic ranges: [`LogScale`]
//! For a positive range `[lo, hi]` the logarithmic mapping is
//! `u = (log10 s - log10 lo) / (log10 hi - log10 lo)`; values `s <= 0` (and below `lo`) clamp to the
//! transfer function's first node, values above `hi` to its last, as with the linear mapping. The engine's
//! [`crate::transfer::ScalarMapping`] is linear, and its exact integrator relies on `u` being linear along
//! each piece of a ray, which a logarithm is not. [`LogScale::linear_transfer_function`] therefore turns a
//! transfer function over logarithmic `u` into one over the linear `u` of the same range, subdividing each
//! interval until it is within [`crate::presets::SAMPLING_TOLERANCE`] of the logarithmic one; rendering
//! that with the linear mapping of `[lo, hi]` is the logarithmic rendering, to that bound, and stays exact
//! for what it renders. (A `log` flag in `ScalarMapping` applying [`LogScale::normalise`] per sample would
//! do the same without the resampling, but the integrator would then have to split pieces at the data
//! values of the nodes and interpolate in `log s`.)
//!
//! # Histograms: [`Histogram`]
//! Bins of equal width in `u` (so in `log10 s` for a logarithmic range) over the range; what falls outside
//! it is counted apart, non-finite values (and non-positive ones on a logarithmic range) too.
//! [`Histogram::of_field`] measures how much of the mesh's *volume* holds each value, exactly for the
//! linear interpolation the renderer uses, which is what rays see; [`Histogram::new`] counts given values,
//! optionally weighted (for instance by [`volume_weights`]). Counting points would mislead: curvilinear
//! CFD grids put most of their points in thin boundary layers, and a field with few distinct values
//! takes every value between them inside the cells.
//!
//! # Automatic transfer functions: [`auto_transfer`]
//! The paper's authors generated transfer functions from histograms; ours puts opacity where the data
//! has structure rather than where most of the volume sits:
//! 1. the volume fractions `p` of the bins ([`Histogram::of_field`]) are smoothed (Gaussian, [`AutoOptions::smoothing`] bins), giving
//!    a density `d` relative to a uniform distribution (`d = 1` everywhere for uniform data);
//! 2. bins above [`AutoOptions::clear_above`] times the peak density (the dominant mode or modes: free
//!    stream, background) get no opacity; below it the weight is `1 - ln(1 + d) / ln(1 + d_clear)`, which is
//!    1 where the data is rare. Since the volume holding values near `s` is the integral of
//!    `1 / |grad s|` over the isosurface `s`, rare values are where the field changes fast (shocks,
//!    boundary layers, flame fronts) or small features, the places worth seeing;
//! 3. the weight is multiplied by `(1 - tail) + tail * distance from the mode` (distance normalised to 1 at
//!    the farther end, [`AutoOptions::tail_weight`]), which emphasises the tails of the distribution and
//!    is exactly zero at the dominant mode; data with no rare values (nearly uniform) gets this ramp
//!    alone;
//! 4. the opacities are scaled so that the expected optical depth along a ray, the mean chord length
//!    (Cauchy: `4 V / S`, in unit distances, [`mean_chord`]) times the volume-weighted mean extinction
//!    `sum p_b o_b`, is [`AutoOptions::target_depth`] (1 by default: a typical ray keeps `1/e` of its
//!    light), with no opacity above [`AutoOptions::max_opacity`];
//! 5. the curve is sampled at the bin centres and thinned to at most [`AutoOptions::max_nodes`] nodes
//!    (within 1% of its maximum when that suffices), keeping the exact zero at the mode; colours are the
//!    chosen colour map over the whole range, so a colour bar of the range reads right.

use crate::mesh::{Association, Field, Mesh};
use crate::presets::{sample_adaptive, simplify, SAMPLING_TOLERANCE};
use crate::topology::{Topology, FACE_VERTICES};
use crate::transfer::{ColorNode, OpacityNode, TransferFunction};
use std::sync::atomic::{AtomicBool, Ordering};

/// Why a histogram, a logarithmic range or an automatic transfer function cannot be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum HistogramError {
    #[error("scalar range [{0}, {1}] must be finite with low < high")]
    BadRange(f64, f64),
    #[error("a logarithmic scale needs a positive range; [{0}, {1}] is not (lo must be > 0)")]
    NonPositiveRange(f64, f64),
    #[error("a histogram needs at least one bin")]
    NoBins,
    #[error("{weights} weights for {values} values")]
    WeightsLength { values: usize, weights: usize },
    #[error("no value (with positive weight) falls in the range [{0}, {1}]")]
    Empty(f64, f64),
    #[error("cancelled")]
    Cancelled,
}

/// The logarithmic mapping of a positive range `[lo, hi]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LogScale {
    pub lo: f64,
    pub hi: f64,
    log_lo: f64,
    log_span: f64,
}

impl LogScale {
    /// Checks that `0 < lo < hi`, both finite.
    pub fn new(lo: f64, hi: f64) -> Result<LogScale, HistogramError> {
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(HistogramError::BadRange(lo, hi));
        }
        if lo <= 0.0 {
            return Err(HistogramError::NonPositiveRange(lo, hi));
        }
        let log_lo = lo.log10();
        Ok(LogScale { lo, hi, log_lo, log_span: hi.log10() - log_lo })
    }

    /// `u = (log10 s - log10 lo) / (log10 hi - log10 lo)`; `-inf` for `s <= 0`, NaN for NaN.
    #[inline]
    pub fn normalise(&self, s: f64) -> f64 {
        if s > 0.0 {
            (s.log10() - self.log_lo) / self.log_span
        } else if s.is_nan() {
            f64::NAN
        } else {
            f64::NEG_INFINITY
        }
    }

    /// The scalar at logarithmic position `u`: `lo * (hi / lo)^u`.
    #[inline]
    pub fn value(&self, u: f64) -> f64 {
        10f64.powf(self.log_lo + u * self.log_span)
    }

    /// Linear `u` (of the same range) of the scalar at logarithmic position `u`.
    fn linear_u(&self, u: f64) -> f64 {
        ((self.value(u) - self.lo) / (self.hi - self.lo)).clamp(-1e300, 1e300)
    }

    /// The transfer function over linear `u` that, rendered with the linear mapping of `[lo, hi]`, shows
    /// `tf` over logarithmic `u`: every colour within [`SAMPLING_TOLERANCE`] per channel and every
    /// opacity within [`SAMPLING_TOLERANCE`] times the largest opacity. Steps stay steps.
    pub fn linear_transfer_function(&self, tf: &TransferFunction) -> TransferFunction {
        let max_opacity = tf.opacity_nodes().iter().map(|n| n.opacity).fold(0.0, f64::max);
        let h = 0.5 * SAMPLING_TOLERANCE;
        let tol = [h, h, h, h * max_opacity.max(f64::MIN_POSITIVE)];
        let intervals = tf.intervals();
        let pack = |rgb: [f64; 3], o: f64| [rgb[0], rgb[1], rgb[2], o];
        let mut samples: Vec<(f64, [f64; 4])> = Vec::new();
        if intervals.len() == 2 {
            // A single breakpoint: constant on both sides (possibly a step there).
            let x = self.linear_u(intervals[0].u[0]);
            samples.push((x, pack(intervals[0].rgb[0], intervals[0].opacity[0])));
            samples.push((x, pack(intervals[1].rgb[0], intervals[1].opacity[0])));
        }
        for iv in &intervals[1..intervals.len() - 1] {
            let (x0, x1) = (self.linear_u(iv.u[0]), self.linear_u(iv.u[1]));
            let start = pack(iv.rgb[0], iv.opacity[0]);
            if samples.last() != Some(&(x0, start)) {
                samples.push((x0, start));
            }
            if x1.partial_cmp(&x0) != Some(std::cmp::Ordering::Greater) {
                samples.push((x1, pack(iv.rgb[1], iv.opacity[1])));
                continue;
            }
            let at = |x: f64| {
                let v = self.normalise(self.lo + x * (self.hi - self.lo)).clamp(iv.u[0], iv.u[1]);
                let (rgb, o) = iv.at(v);
                pack(rgb, o)
            };
            sample_adaptive(&at, x0, x1, tol, &mut samples);
        }
        let thinned = simplify(&samples, tol);
        let color = thinned
            .iter()
            .map(|&(u, v)| ColorNode { u, rgb: [v[0].clamp(0.0, 1.0), v[1].clamp(0.0, 1.0), v[2].clamp(0.0, 1.0)] })
            .collect();
        let opacity = thinned.iter().map(|&(u, v)| OpacityNode { u, opacity: v[3].max(0.0) }).collect();
        TransferFunction::new(color, opacity).expect("resampled nodes are valid")
    }
}

/// A histogram of scalar values (optionally weighted) over a range.
#[derive(Clone, Debug, PartialEq)]
pub struct Histogram {
    /// The range the bins span.
    pub range: (f64, f64),
    /// Bins are equal in `log10 s` instead of `s`.
    pub log: bool,
    /// Total weight per bin.
    pub counts: Vec<f64>,
    /// Weight of values below / above the range.
    pub below: f64,
    pub above: f64,
    /// Values that cannot be placed: NaN or infinite, or not positive on a logarithmic range.
    pub unplaced: usize,
}

impl Histogram {
    /// Bins `values` (each with its weight, or 1) over `range` into `bins` equal bins in `u`. A value equal
    /// to the top of the range goes into the last bin.
    pub fn new(
        values: &[f64],
        weights: Option<&[f64]>,
        range: (f64, f64),
        bins: usize,
        log: bool,
    ) -> Result<Histogram, HistogramError> {
        let (lo, hi) = range;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(HistogramError::BadRange(lo, hi));
        }
        if bins == 0 {
            return Err(HistogramError::NoBins);
        }
        if let Some(w) = weights {
            if w.len() != values.len() {
                return Err(HistogramError::WeightsLength { values: values.len(), weights: w.len() });
            }
        }
        let scale = if log { Some(LogScale::new(lo, hi)?) } else { None };
        let mut h = Histogram { range, log, counts: vec![0.0; bins], below: 0.0, above: 0.0, unplaced: 0 };
        for (i, &s) in values.iter().enumerate() {
            let w = weights.map_or(1.0, |w| w[i]);
            let u = match scale {
                Some(l) if s > 0.0 && s.is_finite() => l.normalise(s),
                Some(_) => {
                    h.unplaced += 1;
                    continue;
                }
                None if s.is_finite() => (s - lo) / (hi - lo),
                None => {
                    h.unplaced += 1;
                    continue;
                }
            };
            if u < 0.0 {
                h.below += w;
            } else if u > 1.0 {
                h.above += w;
            } else {
                h.counts[((u * bins as f64) as usize).min(bins - 1)] += w;
            }
        }
        Ok(h)
    }

    /// The histogram of the *volume* of the mesh at each value of `field`: a cell field puts each cell's
    /// volume in the bin of its value; a point field, which the renderer interpolates linearly inside each
    /// tetrahedron, spreads each cell's volume over the values it takes inside, exactly (the volume of a
    /// tetrahedron below a level is piecewise cubic in the level, a B-spline cumulative distribution with
    /// the four vertex values as knots). Vertex values closer than 1e-6 of the range are moved apart by that
    /// much (far below a bin) to keep the formula stable. `unplaced` counts cells with a non-finite value;
    /// on a logarithmic range volume at values <= 0 goes to `below`.
    pub fn of_field(
        mesh: &Mesh,
        field: &Field,
        range: (f64, f64),
        bins: usize,
        log: bool,
    ) -> Result<Histogram, HistogramError> {
        Histogram::of_field_cancellable(mesh, field, range, bins, log, None)
    }

    /// [`Histogram::of_field`], stopping with [`HistogramError::Cancelled`] soon after `cancel` is set (it
    /// looks every 65536 cells).
    pub fn of_field_cancellable(
        mesh: &Mesh,
        field: &Field,
        range: (f64, f64),
        bins: usize,
        log: bool,
        cancel: Option<&AtomicBool>,
    ) -> Result<Histogram, HistogramError> {
        let cancelled = |c: usize| c % 65536 == 0 && cancel.is_some_and(|f| f.load(Ordering::Relaxed));
        let (lo, hi) = range;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return Err(HistogramError::BadRange(lo, hi));
        }
        if bins == 0 {
            return Err(HistogramError::NoBins);
        }
        let scale = if log { Some(LogScale::new(lo, hi)?) } else { None };
        let mut h = Histogram { range, log, counts: vec![0.0; bins], below: 0.0, above: 0.0, unplaced: 0 };
        let volume = |c: usize| mesh.signed_volume6(c).abs() / 6.0;
        // Sums in fixed point, so that the histogram (and a transfer function made from it) is the same
        // bit for bit whatever the order of the cells (Prep I's renumbering, or none).
        let sum = FixedSum::for_largest((0..mesh.tets().len()).map(volume).fold(0.0, f64::max));
        let (mut counts, mut below_sum, mut above_sum) = (vec![0i128; bins], 0i128, 0i128);
        let u_of = |s: f64| match scale {
            Some(l) => l.normalise(s),
            None => (s - lo) / (hi - lo),
        };
        let bin_of = |s: f64| ((u_of(s) * bins as f64).floor().max(0.0) as usize).min(bins - 1);
        if field.association == Association::Cell {
            for (c, &s) in field.values.iter().enumerate() {
                if cancelled(c) {
                    return Err(HistogramError::Cancelled);
                }
                let (v, u) = (volume(c), u_of(s));
                if !s.is_finite() {
                    h.unplaced += 1;
                } else if u < 0.0 {
                    below_sum += sum.quantum(v);
                } else if u > 1.0 {
                    above_sum += sum.quantum(v);
                } else {
                    counts[bin_of(s)] += sum.quantum(v);
                }
            }
            sum.finish(&mut h, &counts, below_sum, above_sum);
            return Ok(h);
        }
        let edges: Vec<f64> = (0..=bins)
            .map(|j| match (j, scale) {
                (0, _) => lo,
                (j, _) if j == bins => hi,
                (j, Some(l)) => l.value(j as f64 / bins as f64),
                (j, None) => lo + (hi - lo) * j as f64 / bins as f64,
            })
            .collect();
        let delta = 1e-6 * (hi - lo);
        for (c, tet) in mesh.tets().iter().enumerate() {
            if cancelled(c) {
                return Err(HistogramError::Cancelled);
            }
            let mut s = tet.map(|p| field.values[p as usize]);
            if s.iter().any(|x| !x.is_finite()) {
                h.unplaced += 1;
                continue;
            }
            let v = volume(c);
            if v == 0.0 {
                continue;
            }
            s.sort_by(f64::total_cmp);
            for k in 1..4 {
                s[k] = s[k].max(s[k - 1] + delta);
            }
            let below = tet_cdf(&s, lo);
            below_sum += sum.quantum(v * below);
            above_sum += sum.quantum(v * (1.0 - tet_cdf(&s, hi)));
            if s[3] < lo || s[0] > hi {
                continue;
            }
            let (b0, b1) = (bin_of(s[0].max(lo)), bin_of(s[3].min(hi)));
            let mut prev = if b0 == 0 { below } else { tet_cdf(&s, edges[b0]) };
            for b in b0..=b1 {
                let next = tet_cdf(&s, edges[b + 1]);
                counts[b] += sum.quantum(v * (next - prev).max(0.0));
                prev = next;
            }
        }
        sum.finish(&mut h, &counts, below_sum, above_sum);
        Ok(h)
    }

    pub fn bins(&self) -> usize {
        self.counts.len()
    }

    /// The `u` of bin `b`'s centre.
    pub fn u_center(&self, b: usize) -> f64 {
        (b as f64 + 0.5) / self.counts.len() as f64
    }

    /// Total weight inside the range.
    pub fn total(&self) -> f64 {
        self.counts.iter().sum()
    }
}

/// Order-free sums of non-negative terms no larger than a known bound: each term is rounded to a multiple
/// of 2^-52 of the bound and added as an integer, and integer addition does not depend on the order.
#[derive(Clone, Copy, Debug)]
struct FixedSum {
    scale: f64,
}

impl FixedSum {
    fn for_largest(largest: f64) -> FixedSum {
        let scale = if largest > 0.0 && largest.is_finite() { 2f64.powi(52) / largest } else { 1.0 };
        FixedSum { scale: if scale.is_finite() { scale } else { 1.0 } }
    }

    fn quantum(&self, x: f64) -> i128 {
        (x * self.scale).round() as i128
    }

    fn value(&self, q: i128) -> f64 {
        q as f64 / self.scale
    }

    fn finish(&self, h: &mut Histogram, counts: &[i128], below: i128, above: i128) {
        h.counts = counts.iter().map(|&q| self.value(q)).collect();
        h.below = self.value(below);
        h.above = self.value(above);
    }
}

/// The fraction of a tetrahedron's volume where the linear interpolation of the vertex values `s` (sorted,
/// distinct) is at most `x`.
fn tet_cdf(s: &[f64; 4], x: f64) -> f64 {
    let [s0, s1, s2, s3] = *s;
    if x <= s0 {
        return 0.0;
    }
    if x >= s3 {
        return 1.0;
    }
    let (d10, d20, d30, d21, d31, d32) = (s1 - s0, s2 - s0, s3 - s0, s2 - s1, s3 - s1, s3 - s2);
    let f = if x <= s1 {
        (x - s0).powi(3) / (d10 * d20 * d30)
    } else if x >= s2 {
        1.0 - (s3 - x).powi(3) / (d30 * d31 * d32)
    } else if d10 >= d32 {
        (x - s0).powi(3) / (d10 * d20 * d30) - (x - s1).powi(3) / (d10 * d21 * d31)
    } else {
        1.0 - (s3 - x).powi(3) / (d30 * d31 * d32) + (s2 - x).powi(3) / (d32 * d20 * d21)
    };
    f.clamp(0.0, 1.0)
}

/// Each value's share of the mesh volume: for a point field a quarter of the volume of each cell around
/// the point, for a cell field the cell's volume.
pub fn volume_weights(mesh: &Mesh, field: &Field) -> Vec<f64> {
    let volume = |c: usize| mesh.signed_volume6(c).abs() / 6.0;
    match field.association {
        Association::Cell => (0..mesh.tets().len()).map(volume).collect(),
        Association::Point => {
            let mut w = vec![0.0; mesh.points().len()];
            for (c, tet) in mesh.tets().iter().enumerate() {
                let v = 0.25 * volume(c);
                for &p in tet {
                    w[p as usize] += v;
                }
            }
            w
        }
    }
}

/// The mean length of the chords random lines cut through the mesh, Cauchy's `4 V / S` (exact for convex
/// meshes, an estimate otherwise), in world units.
pub fn mean_chord(mesh: &Mesh, topology: &Topology) -> f64 {
    let points = mesh.points();
    let volume = |c: usize| mesh.signed_volume6(c).abs() / 6.0;
    let area = |f: &crate::topology::BoundaryFace| {
        let tet = mesh.tets()[f.cell as usize];
        let [a, b, c] = FACE_VERTICES[f.face as usize].map(|l| points[tet[l] as usize]);
        let (u, v) = ([0, 1, 2].map(|k| b[k] - a[k]), [0, 1, 2].map(|k| c[k] - a[k]));
        let n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
        0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
    };
    // Fixed-point sums (two passes: the largest term, then the sum): the same bits whatever the order of
    // cells and faces.
    let cells = || (0..mesh.tets().len()).map(volume);
    let faces = || topology.boundary_faces().iter().map(area);
    let sum = FixedSum::for_largest(cells().fold(0.0, f64::max));
    let volume = sum.value(cells().map(|v| sum.quantum(v)).sum());
    let sum = FixedSum::for_largest(faces().fold(0.0, f64::max));
    let area = sum.value(faces().map(|a| sum.quantum(a)).sum());
    if area > 0.0 {
        4.0 * volume / area
    } else {
        0.0
    }
}

/// Settings of [`auto_transfer`]; see the module documentation for what each does.
#[derive(Clone, Debug, PartialEq)]
pub struct AutoOptions {
    /// Colours over the whole range (default: viridis).
    pub colormap: Vec<ColorNode>,
    /// Gaussian smoothing of the histogram, standard deviation in bins (default 2).
    pub smoothing: f64,
    /// Bins denser than this fraction of the peak are clear (default 0.2).
    pub clear_above: f64,
    /// Weight of the distance from the dominant mode, in [0, 1] (default 0.7).
    pub tail_weight: f64,
    /// Expected optical depth along a mean chord (default 1).
    pub target_depth: f64,
    /// Mean chord length in opacity unit distances (default 40: a cube is 38.5 units of diagonal/100).
    pub mean_chord: f64,
    /// Largest opacity (extinction per unit distance) any node gets (default 20).
    pub max_opacity: f64,
    /// At most this many opacity nodes (default 48).
    pub max_nodes: usize,
}

impl Default for AutoOptions {
    fn default() -> Self {
        AutoOptions {
            colormap: crate::presets::colormap("viridis").expect("viridis is built in"),
            smoothing: 2.0,
            clear_above: 0.2,
            tail_weight: 0.7,
            target_depth: 1.0,
            mean_chord: 40.0,
            max_opacity: 20.0,
            max_nodes: 48,
        }
    }
}

/// An automatic transfer function and how it was made.
#[derive(Clone, Debug, PartialEq)]
pub struct AutoTransfer {
    pub transfer: TransferFunction,
    /// The opacity shape per bin, in [0, 1], before scaling.
    pub shape: Vec<f64>,
    /// Opacity per unit of shape (before the cap).
    pub scale: f64,
    /// `u` of the dominant mode (where opacity is zero).
    pub mode_u: f64,
    /// Mean chord times the volume-weighted mean opacity of the final transfer function.
    pub expected_depth: f64,
}

/// Gaussian smoothing with the kernel renormalised at the ends.
fn smooth(p: &[f64], sigma: f64) -> Vec<f64> {
    if sigma.is_nan() || sigma <= 0.0 {
        return p.to_vec();
    }
    let reach = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> = (-reach..=reach).map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp()).collect();
    (0..p.len() as isize)
        .map(|b| {
            let (mut sum, mut norm) = (0.0, 0.0);
            for (j, k) in (-reach..=reach).enumerate() {
                let i = b + k;
                if i >= 0 && (i as usize) < p.len() {
                    sum += kernel[j] * p[i as usize];
                    norm += kernel[j];
                }
            }
            sum / norm
        })
        .collect()
}

/// Builds an automatic transfer function from a histogram (see the module documentation).
pub fn auto_transfer(histogram: &Histogram, options: &AutoOptions) -> Result<AutoTransfer, HistogramError> {
    let bins = histogram.bins();
    let total = histogram.total();
    if total.is_nan() || total <= 0.0 {
        return Err(HistogramError::Empty(histogram.range.0, histogram.range.1));
    }
    let p: Vec<f64> = histogram.counts.iter().map(|c| c / total).collect();
    let density: Vec<f64> = smooth(&p, options.smoothing).iter().map(|q| q * bins as f64).collect();
    let (mode, peak) = density.iter().enumerate().fold((0, 0.0), |m, (b, &d)| if d > m.1 { (b, d) } else { m });
    let mode_u = histogram.u_center(mode);
    let clear = options.clear_above * peak;
    let far = mode_u.max(1.0 - mode_u);
    let distance = |b: usize| (histogram.u_center(b) - mode_u).abs() / far;
    let tail = options.tail_weight.clamp(0.0, 1.0);
    let mut shape: Vec<f64> = (0..bins)
        .map(|b| {
            if density[b] >= clear {
                0.0
            } else {
                (1.0 - (1.0 + density[b]).ln() / (1.0 + clear).ln()) * ((1.0 - tail) + tail * distance(b))
            }
        })
        .collect();
    // Nothing rare (nearly uniform data): a ramp away from the mode.
    if shape.iter().all(|&s| s == 0.0) {
        shape = (0..bins).map(distance).collect();
    }
    let max_shape = shape.iter().cloned().fold(0.0, f64::max);
    if max_shape > 0.0 {
        shape.iter_mut().for_each(|s| *s /= max_shape);
    }

    // Scale: mean chord * sum p min(k shape, max) = target depth.
    let omax = options.max_opacity;
    let depth = |k: f64| options.mean_chord * (0..bins).map(|b| p[b] * (k * shape[b]).min(omax)).sum::<f64>();
    let min_shape = shape.iter().cloned().filter(|&s| s > 0.0).fold(f64::INFINITY, f64::min);
    let k_all = if min_shape.is_finite() { omax / min_shape } else { 0.0 };
    let scale = if k_all == 0.0 || depth(k_all) <= options.target_depth {
        k_all
    } else {
        let (mut lo, mut hi) = (0.0, k_all);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if depth(mid) < options.target_depth {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    let opacity_at = |b: usize| (scale * shape[b]).min(omax);

    // Nodes at the bin centres (and the ends), thinned on each side of the mode so that its zero stays.
    let mut points: Vec<(f64, [f64; 1])> = Vec::with_capacity(bins + 2);
    points.push((0.0, [opacity_at(0)]));
    points.extend((0..bins).map(|b| (histogram.u_center(b), [opacity_at(b)])));
    points.push((1.0, [opacity_at(bins - 1)]));
    let mode_index = mode + 1;
    let top = points.iter().map(|p| p.1[0]).fold(0.0, f64::max).max(f64::MIN_POSITIVE);
    let mut tol = 0.01 * top;
    let thinned = loop {
        let mut left = simplify(&points[..=mode_index], [tol]);
        let right = simplify(&points[mode_index..], [tol]);
        left.extend_from_slice(&right[1..]);
        if left.len() <= options.max_nodes.max(3) || tol > top {
            break left;
        }
        tol *= 1.5;
    };
    let opacity: Vec<OpacityNode> = thinned.into_iter().map(|(u, [o])| OpacityNode { u, opacity: o }).collect();
    let transfer = TransferFunction::new(options.colormap.clone(), opacity).expect("automatic nodes are valid");
    let expected_depth =
        options.mean_chord * (0..bins).map(|b| p[b] * transfer.opacity_at(histogram.u_center(b))).sum::<f64>();
    Ok(AutoTransfer { transfer, shape, scale, mode_u, expected_depth })
}

/// An automatic transfer function for unweighted `values` over `range` with `bins` bins and the default
/// options (viridis, target depth 1 along a 40-unit chord).
pub fn auto_transfer_function(
    values: &[f64],
    range: (f64, f64),
    bins: usize,
) -> Result<TransferFunction, HistogramError> {
    let histogram = Histogram::new(values, None, range, bins, false)?;
    Ok(auto_transfer(&histogram, &AutoOptions::default())?.transfer)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_scale_maps_decades_and_rejects_non_positive_ranges() {
        let l = LogScale::new(0.1, 1000.0).unwrap();
        assert!((l.normalise(1.0) - 0.25).abs() < 1e-15);
        assert!((l.normalise(100.0) - 0.75).abs() < 1e-15);
        assert_eq!(l.normalise(0.0), f64::NEG_INFINITY);
        assert_eq!(l.normalise(-3.0), f64::NEG_INFINITY);
        assert!((l.value(0.5) - 10.0).abs() < 1e-12);
        assert_eq!(LogScale::new(0.0, 1.0), Err(HistogramError::NonPositiveRange(0.0, 1.0)));
        assert_eq!(LogScale::new(-1.0, 1.0), Err(HistogramError::NonPositiveRange(-1.0, 1.0)));
        assert!(matches!(LogScale::new(2.0, 1.0), Err(HistogramError::BadRange(..))));
        let e = LogScale::new(0.0, 5.0).unwrap_err().to_string();
        assert!(e.contains("positive") && e.contains("[0, 5]"), "{e}");
    }

    #[test]
    fn linear_resampling_reproduces_the_logarithmic_transfer_function() {
        let tf = TransferFunction::parse_paper_format("0 0 0 1 0\n100 1 0 0 2\n100 0 1 0 3\n255 1 1 1 5\n").unwrap();
        let l = LogScale::new(1e-3, 1e3).unwrap();
        let lin = l.linear_transfer_function(&tf);
        let mut worst = (0.0f64, 0.0f64);
        for i in 0..=20000 {
            // Sample evenly in log s, away from the step (which moves by nothing but is a discontinuity).
            let v = i as f64 / 20000.0;
            if (v - 100.0 / 255.0).abs() < 1e-9 {
                continue;
            }
            let s = l.value(v);
            let x = (s - l.lo) / (l.hi - l.lo);
            let (c, o) = tf.sample(v, true);
            let (c2, o2) = lin.sample(x, true);
            for k in 0..3 {
                worst.0 = worst.0.max((c[k] - c2[k]).abs());
            }
            worst.1 = worst.1.max((o - o2).abs());
        }
        assert!(worst.0 <= SAMPLING_TOLERANCE && worst.1 <= SAMPLING_TOLERANCE * 5.0, "{worst:?}");
        // The step is still a step, at the scalar of u = 100/255.
        let x = (l.value(100.0 / 255.0) - l.lo) / (l.hi - l.lo);
        assert_eq!(lin.sample(x, false).1, 2.0);
        assert_eq!(lin.sample(x, true).1, 3.0);
        assert!(lin.breakpoints().len() < 400, "{} nodes", lin.breakpoints().len());
    }

    #[test]
    fn histogram_bins_weights_and_outliers() {
        let v = [0.0, 0.5, 1.0, 2.0, -1.0, f64::NAN, 0.25];
        let w = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];
        let h = Histogram::new(&v, Some(&w), (0.0, 1.0), 4, false).unwrap();
        assert_eq!(h.counts, vec![1.0, 7.0, 2.0, 3.0]);
        assert_eq!((h.below, h.above, h.unplaced), (5.0, 4.0, 1));
        let h = Histogram::new(&[0.01, 0.1, 1.0, 10.0, 0.0], None, (0.01, 10.0), 3, true).unwrap();
        assert_eq!(h.counts, vec![1.0, 1.0, 2.0]);
        assert_eq!(h.unplaced, 1);
        assert!(Histogram::new(&v, Some(&w[..2]), (0.0, 1.0), 4, false).is_err());
        assert!(Histogram::new(&v, None, (1.0, 1.0), 4, false).is_err());
        assert!(Histogram::new(&v, None, (0.0, 1.0), 0, false).is_err());
    }

    #[test]
    fn the_volume_below_a_level_matches_sampling() {
        // Points of a tetrahedron on a lattice of barycentric coordinates (a fine, symmetric quadrature).
        let lattice = |s: [f64; 4], x: f64| {
            let n = 60;
            let (mut below, mut all) = (0.0, 0.0);
            for a in 0..=n {
                for b in 0..=n - a {
                    for c in 0..=n - a - b {
                        let d = n - a - b - c;
                        let v = (a as f64 * s[0] + b as f64 * s[1] + c as f64 * s[2] + d as f64 * s[3]) / n as f64;
                        all += 1.0;
                        if v <= x {
                            below += 1.0;
                        }
                    }
                }
            }
            below / all
        };
        for s in [[0.0, 1.0, 2.5, 4.0], [0.0, 0.1, 3.9, 4.0], [0.0, 0.5, 0.7, 4.0]] {
            for k in 0..=40 {
                let x = -0.2 + 4.4 * k as f64 / 40.0;
                let (exact, approx) = (tet_cdf(&s, x), lattice(s, x));
                assert!((exact - approx).abs() < 0.02, "{s:?} at {x}: {exact} vs {approx}");
            }
        }
        // Repeated values, separated as `of_field` separates them, against the Beta distributions of the
        // merged barycentric weights: [0, 2, 2, 2] is 2 (1 - Beta(1, 3)), [1, 1, 3, 3] is 1 + 2 Beta(2, 2).
        for k in 0..=40 {
            let x = -0.2 + 4.4 * k as f64 / 40.0;
            let t = (x / 2.0).clamp(0.0, 1.0);
            let f = tet_cdf(&[0.0, 2.0, 2.0 + 1e-6, 2.0 + 2e-6], x);
            assert!((f - t.powi(3)).abs() < 1e-5, "at {x}: {f}");
            let t = ((x - 1.0) / 2.0).clamp(0.0, 1.0);
            let f = tet_cdf(&[1.0, 1.0 + 1e-6, 3.0, 3.0 + 1e-6], x);
            assert!((f - (3.0 * t * t - 2.0 * t.powi(3))).abs() < 1e-5, "at {x}: {f}");
        }
        // Monotone, from 0 to 1.
        let s = [0.0, 1.0 + 1e-6, 1.0 + 2e-6, 5.0];
        let f: Vec<f64> = (0..=1000).map(|k| tet_cdf(&s, -0.5 + 6.0 * k as f64 / 1000.0)).collect();
        assert!(f.windows(2).all(|w| w[1] >= w[0] - 1e-9) && f[0] == 0.0 && f[1000] == 1.0);
    }

    #[test]
    fn field_histograms_hold_the_mesh_volume() {
        let mesh = crate::structured::default_dataset_with_size([8, 7, 6]);
        let volume: f64 = (0..mesh.tets().len()).map(|c| mesh.signed_volume6(c).abs() / 6.0).sum();
        let field = mesh.field("density").unwrap();
        let range = field.finite_range().unwrap();
        let h = Histogram::of_field(&mesh, field, range, 64, false).unwrap();
        assert!((h.total() - volume).abs() < 1e-9 * volume, "{} vs {volume}", h.total());
        assert!(h.below.abs() < 1e-12 && h.above.abs() < 1e-12);
        // A narrower range sends the rest below and above; a cell field puts each cell in one bin.
        let mid = 0.5 * (range.0 + range.1);
        let h = Histogram::of_field(&mesh, field, (mid, range.1), 64, false).unwrap();
        assert!((h.total() + h.below + h.above - volume).abs() < 1e-9 * volume);
        assert!(h.below > 0.0);
        let cells = Field::cell("c", (0..mesh.tets().len()).map(|c| c as f64).collect());
        let h = Histogram::of_field(&mesh, &cells, (0.0, mesh.tets().len() as f64), 10, false).unwrap();
        assert!((h.total() - volume).abs() < 1e-9 * volume);
        // Logarithmic: positive values only.
        let radius = mesh.field("radius").unwrap();
        let r = radius.finite_range().unwrap();
        let h = Histogram::of_field(&mesh, radius, r, 32, true).unwrap();
        assert!((h.total() - volume).abs() < 1e-9 * volume);
    }

    /// A field mostly at one value (free stream) with a rare tail and a secondary population.
    fn free_stream_values() -> Vec<f64> {
        let mut v = Vec::new();
        let mut x = 0.3f64;
        for i in 0..20000 {
            x = (x * 997.0 + 0.123).fract();
            v.push(match i % 10 {
                0 => 0.6 + 0.4 * x,         // rare tail up to 1
                1 => 0.05 + 0.1 * x,        // secondary population
                _ => 0.3 + 0.02 * x - 0.01, // the dominant mode at 0.3
            });
        }
        v
    }

    #[test]
    fn automatic_opacity_is_zero_at_the_mode_and_emphasises_the_tail() {
        let v = free_stream_values();
        let h = Histogram::new(&v, None, (0.0, 1.0), 256, false).unwrap();
        let auto = auto_transfer(&h, &AutoOptions::default()).unwrap();
        let tf = &auto.transfer;
        assert!((auto.mode_u - 0.3).abs() < 0.01, "mode at {}", auto.mode_u);
        assert_eq!(tf.opacity_at(auto.mode_u), 0.0);
        // Clear around the mode, opaque in the tail, more at the far end than next to the mode.
        assert!(tf.opacity_at(0.3) < 1e-3);
        assert!(tf.opacity_at(0.8) > 0.0);
        assert!(tf.opacity_at(0.95) > tf.opacity_at(0.5));
        assert!(tf.opacity_nodes().len() <= 48);
        assert!((auto.expected_depth - 1.0).abs() < 0.1, "expected depth {}", auto.expected_depth);
        // Colours are viridis over the range.
        assert_eq!(tf.color_at(0.0), crate::presets::colormap("viridis").unwrap()[0].rgb);
        // The convenience function gives the same thing.
        assert_eq!(&auto_transfer_function(&v, (0.0, 1.0), 256).unwrap(), tf);
    }

    #[test]
    fn uniform_data_gets_a_ramp_away_from_the_mode_and_empty_data_is_an_error() {
        let v: Vec<f64> = (0..10000).map(|i| i as f64 / 9999.0).collect();
        let h = Histogram::new(&v, None, (0.0, 1.0), 64, false).unwrap();
        let auto = auto_transfer(&h, &AutoOptions::default()).unwrap();
        assert!(auto.transfer.opacity_nodes().iter().any(|n| n.opacity > 0.0));
        assert_eq!(auto.transfer.opacity_at(auto.mode_u), 0.0);
        let h = Histogram::new(&[5.0], None, (0.0, 1.0), 8, false).unwrap();
        assert!(matches!(auto_transfer(&h, &AutoOptions::default()), Err(HistogramError::Empty(..))));
    }

    #[test]
    fn volume_weights_and_mean_chord_of_a_box() {
        let (n, size) = (3usize, [2.0, 3.0, 4.0]);
        let mut points = Vec::new();
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let g = [i, j, k].map(|c| c as f64 / (n - 1) as f64);
                    points.push([0, 1, 2].map(|a| g[a] * size[a]));
                }
            }
        }
        let values: Vec<f64> = points.iter().map(|p| p[0]).collect();
        let mesh = Mesh::new(points, crate::structured::structured_tets([n; 3], |_, _, _| true))
            .unwrap()
            .with_field(Field::point("x", values))
            .unwrap();
        let topology = Topology::build(&mesh).unwrap();
        let w = volume_weights(&mesh, mesh.field("x").unwrap());
        let total: f64 = w.iter().sum();
        assert!((total - 24.0).abs() < 1e-12, "{total}");
        let box_chord = 4.0 * 24.0 / (2.0 * (6.0 + 12.0 + 8.0));
        let chord = mean_chord(&mesh, &topology);
        assert!((chord - box_chord).abs() < 1e-12, "{chord} vs {box_chord}");
    }
}
