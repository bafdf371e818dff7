//! Integrators (paper section 2.5 and beyond): turn the segments of a ray into colour and opacity.
//!
//! * [`Exact`] (the default) integrates the emission-absorption model
//!   `I = ∫ c(t) τ(t) exp(-∫₀ᵗ τ) dt` exactly: each segment is split at every colour and opacity node it
//!   crosses, and on each piece, where the scalar, colour and extinction are all linear in `t`, the
//!   closed form of [`piece::emission_absorption`] applies. Emission density is `c·τ`, so an opaque region
//!   shows the transfer function's colour.
//! * [`Bunyk`] is section 2.5 as printed: colour and opacity taken linearly between the segment's ends
//!   (no splitting at nodes), accumulated additively. Its opacity can pass 1; then `1 - O` turns negative
//!   and later segments *subtract* colour. We keep the formula as printed; the float image keeps the raw
//!   values and the PNG clamps them to [0, 1].
//! * [`Mip`] is maximum intensity projection, exact per cell: the scalar is linear in a cell, so its
//!   maximum along a segment is at one of its ends. The pixel shows the transfer function's colour at the
//!   ray's maximum, opaque.
//!
//! Where pieces of a mesh overlap in space, [`Integrator::add_superposed`] takes a stretch of the ray
//! covered by several cells, their media superposed ([`superpose`]).
//!
//! Gradient lighting ([`Lit`]) scales and offsets the emitted colour. Its two factors are given at the
//! segment's entry and exit ([`SegmentLit`]) and are linear in between; on each piece the integrator
//! lights the colour at the piece's two ends with the factors there and takes the lit colour linear
//! between them, so colour stays linear along each piece and the exact integral still applies. With flat
//! normals both ends have the same factors and this is the constant lighting of the cell. Isosurfaces
//! and clipping planes are applied to the segments before they reach an integrator ([`surfaces`],
//! [`crate::render`]).

#[cfg(target_arch = "x86_64")]
pub(crate) mod lanes;
pub mod piece;
pub mod superpose;
pub mod surfaces;

use crate::transfer::{Interval, ScalarMapping, TransferFunction};
use crate::walk::Segment;

/// A ray's accumulated light, front to back: premultiplied colour and opacity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelLight {
    pub color: [f64; 3],
    pub opacity: f64,
    /// Integrator scratch carried from one segment to the next (the exact integrator's breakpoint index).
    pub hint: u32,
    /// Largest scalar met so far (maximum intensity projection).
    pub max_scalar: f64,
    /// The transfer function as the exact integrator evaluated it where the last segment ended: the next
    /// segment of a path starts at the same scalar, so it need not be evaluated again.
    end: EndSample,
}

/// A transfer-function sample kept from one segment to the next.
#[derive(Clone, Copy, Debug, PartialEq)]
struct EndSample {
    /// The raw scalar, compared bit for bit.
    scalar: f64,
    /// It normalised, and its colour and opacity in interval `interval` (`u32::MAX`: nothing kept).
    u: f64,
    color: [f64; 3],
    opacity: f64,
    interval: u32,
}

impl EndSample {
    const NONE: EndSample = EndSample { scalar: 0.0, u: 0.0, color: [0.0; 3], opacity: 0.0, interval: u32::MAX };

    /// A segment starting at scalar `s`: its normalised value, and whether it starts where this sample
    /// was taken.
    #[inline(always)]
    fn start(&self, s: f64, mapping: &ScalarMapping) -> (f64, bool) {
        if self.interval != u32::MAX && self.scalar.to_bits() == s.to_bits() {
            (self.u, true)
        } else {
            (mapping.normalise(s), false)
        }
    }

    /// Colour and opacity at the start `u` (from [`EndSample::start`], `kept` its flag) in interval `i`.
    #[inline(always)]
    fn at(&self, kept: bool, i: usize, interval: &Interval, u: f64) -> ([f64; 3], f64) {
        if kept && self.interval == i as u32 {
            (self.color, self.opacity)
        } else {
            interval.at(u)
        }
    }
}

impl Default for PixelLight {
    fn default() -> Self {
        PixelLight { color: [0.0; 3], opacity: 0.0, hint: 0, max_scalar: f64::NEG_INFINITY, end: EndSample::NONE }
    }
}

/// Lighting of one segment's emission: `c' = scale · c + offset` in every channel (constant per cell).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lit {
    pub scale: f64,
    pub offset: f64,
}

impl Lit {
    /// No lighting: the transfer function's colour as it is.
    pub const NONE: Lit = Lit { scale: 1.0, offset: 0.0 };

    #[inline]
    fn apply(&self, c: [f64; 3]) -> [f64; 3] {
        c.map(|x| self.scale * x + self.offset)
    }
}

/// The lighting of one segment: the factors where it starts and where it ends, linear in between.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentLit {
    pub entry: Lit,
    pub exit: Lit,
}

impl SegmentLit {
    /// No lighting anywhere on the segment.
    pub const NONE: SegmentLit = SegmentLit { entry: Lit::NONE, exit: Lit::NONE };

    /// The same lighting all along (a cell's constant gradient).
    pub const fn constant(lit: Lit) -> SegmentLit {
        SegmentLit { entry: lit, exit: lit }
    }

    /// The factors at fraction `f` of the segment (0 at the entry, 1 at the exit). Constant lighting
    /// gives its factors back exactly, whatever `f`.
    #[inline]
    pub fn at(&self, f: f64) -> Lit {
        Lit {
            scale: self.entry.scale + f * (self.exit.scale - self.entry.scale),
            offset: self.entry.offset + f * (self.exit.offset - self.entry.offset),
        }
    }

    /// The lighting of the part of the segment between fractions `f0` and `f1`.
    #[inline]
    pub fn between(&self, f0: f64, f1: f64) -> SegmentLit {
        SegmentLit { entry: self.at(f0), exit: self.at(f1) }
    }
}

/// Turns segments into light. Implementations are stateless so one serves all threads.
pub trait Integrator: Sync {
    /// Adds one segment (already known to have finite scalars) behind what `light` holds.
    fn add_segment(&self, light: &mut PixelLight, segment: &Segment) {
        self.add_lit_segment(light, segment, SegmentLit::NONE);
    }
    /// [`Integrator::add_segment`] with the segment's emission lit.
    fn add_lit_segment(&self, light: &mut PixelLight, segment: &Segment, lit: SegmentLit);
    /// Adds a stretch of the ray where several cells overlap (pieces of a mesh that overlap in space):
    /// `parts` all have the same `t_in` and `t_out` and finite scalars, and their media are superposed
    /// ([`superpose`]).
    fn add_superposed(&self, light: &mut PixelLight, parts: &[(Segment, SegmentLit)]);
    /// The pixel's premultiplied RGBA once the ray is done.
    fn finish(&self, light: &PixelLight) -> [f64; 4] {
        [light.color[0], light.color[1], light.color[2], light.opacity]
    }
}

/// Which integrator to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum IntegratorKind {
    #[default]
    Exact,
    Bunyk,
    /// Maximum intensity projection.
    Mip,
}

/// What the integrators need besides the segment: the transfer function and how scalars reach it.
#[derive(Clone, Copy, Debug)]
pub struct Shading<'a> {
    pub transfer: &'a TransferFunction,
    pub mapping: ScalarMapping,
}

/// The seed paper's additive integrator.
pub struct Bunyk<'a>(pub Shading<'a>);
/// Maximum intensity projection.
pub struct Mip<'a>(pub Shading<'a>);

/// The exact emission-absorption integrator.
pub struct Exact<'a> {
    shading: Shading<'a>,
    /// `1 / unit_distance`, once rather than per segment.
    inv_unit: f64,
}

impl<'a> Exact<'a> {
    /// The exact integrator for this transfer function and scalar mapping.
    pub fn new(shading: Shading<'a>) -> Self {
        Exact { shading, inv_unit: 1.0 / shading.mapping.unit_distance }
    }

    /// One segment; `LIT` is false when `lit` is [`SegmentLit::NONE`], which then costs nothing.
    #[inline]
    fn add<const LIT: bool>(&self, light: &mut PixelLight, seg: &Segment, lit: SegmentLit) {
        let length = seg.t_out - seg.t_in;
        if !(length > 0.0) {
            return;
        }
        let Shading { transfer, mapping } = self.shading;
        // Where the previous segment ended, this one usually starts: the same scalar, bit for bit.
        let end = light.end;
        let (u0, kept) = end.start(seg.s_in, &mapping);
        let u1 = mapping.normalise(seg.s_out);
        let inv_unit = self.inv_unit;
        // Breakpoints strictly inside (u0, u1), visited in ray order.
        let bps = transfer.breakpoints();
        let (lo, hi) = if u0 <= u1 { (u0, u1) } else { (u1, u0) };
        // Most segments lie strictly inside the interval where the previous one ended: one piece, and the
        // same arithmetic as the general case below.
        let h = light.hint as usize;
        if h <= bps.len() && (h == 0 || bps[h - 1] < lo) && (h == bps.len() || hi < bps[h]) {
            let interval = &transfer.intervals()[h];
            let (ca, oa) = end.at(kept, h, interval, u0);
            let (cb, ob) = interval.at(u1);
            light.end = EndSample { scalar: seg.s_out, u: u1, color: cb, opacity: ob, interval: h as u32 };
            if oa > 0.0 || ob > 0.0 {
                let (ca, cb) = if LIT { (lit.entry.apply(ca), lit.exit.apply(cb)) } else { (ca, cb) };
                composite(light, piece::emission_absorption(length, oa * inv_unit, ob * inv_unit, ca, cb));
            }
            return;
        }
        // (Several pieces: the next segment evaluates its start afresh.)
        light.end = EndSample::NONE;
        // Consecutive segments of a ray have continuous scalars, so the breakpoint counts are found by
        // stepping from the previous segment's (kept in `light.hint`) rather than by a search.
        let first = interval_from_above(bps, lo, light.hint as usize);
        // A constant scalar sitting on a node has first == last + 1: no breakpoint inside.
        let mut last = first;
        while last < bps.len() && bps[last] < hi {
            last += 1;
        }
        // The next segment starts at u1.
        light.hint = if u1 >= u0 { last } else { first } as u32;
        let inner = &bps[first..last];
        let increasing = u1 >= u0;
        let intervals = transfer.intervals();
        let mut ua = u0;
        let mut fa = 0.0;
        for k in 0..=inner.len() {
            let (ub, fb) = if k == inner.len() {
                (u1, 1.0)
            } else {
                let b = if increasing { inner[k] } else { inner[inner.len() - 1 - k] };
                (b, ((b - u0) / (u1 - u0)).clamp(fa, 1.0))
            };
            // The interval this piece lies in; evaluating inside it gives each side of a step node its own
            // value.
            let interval = &intervals[if increasing { first + k } else { last - k }];
            let (ca, oa) = interval.at(ua);
            let (cb, ob) = interval.at(ub);
            // A clear piece emits and absorbs nothing (exactly: C = 0, T = 1).
            if oa > 0.0 || ob > 0.0 {
                let (ca, cb) = if LIT { (lit.at(fa).apply(ca), lit.at(fb).apply(cb)) } else { (ca, cb) };
                composite(light, piece::emission_absorption((fb - fa) * length, oa * inv_unit, ob * inv_unit, ca, cb));
            }
            ua = ub;
            fa = fb;
        }
    }
}

/// Puts `piece` behind what `light` holds.
#[inline]
fn composite(light: &mut PixelLight, piece: piece::PieceLight) {
    let t = 1.0 - light.opacity;
    for c in 0..3 {
        light.color[c] += t * piece.color[c];
    }
    light.opacity = 1.0 - t * piece.transmittance;
}

impl Integrator for Exact<'_> {
    fn add_segment(&self, light: &mut PixelLight, seg: &Segment) {
        self.add::<false>(light, seg, SegmentLit::NONE);
    }
    fn add_lit_segment(&self, light: &mut PixelLight, seg: &Segment, lit: SegmentLit) {
        self.add::<true>(light, seg, lit);
    }
    fn add_superposed(&self, light: &mut PixelLight, parts: &[(Segment, SegmentLit)]) {
        light.end = EndSample::NONE;
        let Some((first, _)) = parts.first() else { return };
        let length = first.t_out - first.t_in;
        if !(length > 0.0) {
            return;
        }
        let Shading { transfer, mapping } = self.shading;
        let (bps, intervals) = (transfer.breakpoints(), transfer.intervals());
        let us: Vec<(f64, f64)> =
            parts.iter().map(|(seg, _)| (mapping.normalise(seg.s_in), mapping.normalise(seg.s_out))).collect();
        // Cut where any part's scalar crosses a node: between the cuts every medium is linear.
        let mut cuts = vec![0.0, 1.0];
        for &(u0, u1) in &us {
            let (lo, hi) = if u0 <= u1 { (u0, u1) } else { (u1, u0) };
            cuts.extend(bps.iter().filter(|&&b| lo < b && b < hi).map(|&b| ((b - u0) / (u1 - u0)).clamp(0.0, 1.0)));
        }
        cuts.sort_by(f64::total_cmp);
        cuts.dedup();
        let mut media = Vec::with_capacity(parts.len());
        for w in cuts.windows(2) {
            let (fa, fb) = (w[0], w[1]);
            if !(fb > fa) {
                continue;
            }
            media.clear();
            for (&(u0, u1), (_, lit)) in us.iter().zip(parts) {
                let at = |f: f64| if f == 1.0 { u1 } else { u0 + f * (u1 - u0) };
                // The interval the part lies in on this cut, evaluated at both ends (so that each side of a
                // step node has its own value).
                let i = interval_from_above(bps, at(0.5 * (fa + fb)), light.hint as usize);
                light.hint = i as u32;
                let ((ca, oa), (cb, ob)) = (intervals[i].at(at(fa)), intervals[i].at(at(fb)));
                if oa > 0.0 || ob > 0.0 {
                    media.push(superpose::Medium {
                        tau0: oa * self.inv_unit,
                        tau1: ob * self.inv_unit,
                        c0: lit.at(fa).apply(ca),
                        c1: lit.at(fb).apply(cb),
                    });
                }
            }
            let part_length = (fb - fa) * length;
            composite(
                light,
                match media.as_slice() {
                    [] => continue,
                    [m] => piece::emission_absorption(part_length, m.tau0, m.tau1, m.c0, m.c1),
                    all => superpose::superposed(part_length, all),
                },
            );
        }
    }
}

impl Integrator for Bunyk<'_> {
    fn add_lit_segment(&self, light: &mut PixelLight, seg: &Segment, lit: SegmentLit) {
        let dz = seg.t_out - seg.t_in;
        if !(dz > 0.0) {
            return;
        }
        let Shading { transfer, mapping } = self.0;
        let end = light.end;
        let (u0, kept) = end.start(seg.s_in, &mapping);
        let u1 = mapping.normalise(seg.s_out);
        let inv_unit = 1.0 / mapping.unit_distance;
        // Both ends from the transfer function's intervals (colour and opacity are linear inside each),
        // found by stepping from where the previous segment ended rather than by a search; the start is
        // usually where the previous segment ended, and kept from it.
        let i0 = interval_from_above(transfer.breakpoints(), u0, light.hint as usize);
        let i1 = interval_from_above(transfer.breakpoints(), u1, i0);
        light.hint = i1 as u32;
        let intervals = transfer.intervals();
        let (c0, o0) = end.at(kept, i0, &intervals[i0], u0);
        let (c1, o1) = intervals[i1].at(u1);
        light.end = EndSample { scalar: seg.s_out, u: u1, color: c1, opacity: o1, interval: i1 as u32 };
        let (cc, cn) = (lit.entry.apply(c0), lit.exit.apply(c1));
        let (oc, on) = (o0 * inv_unit, o1 * inv_unit);
        let (color, opacity) = piece::bunyk_step(light.color, light.opacity, dz, cc, cn, oc, on);
        light.color = color;
        light.opacity = opacity;
    }
    /// The paper's step with the media added: emission (its colour term is an emission per unit length)
    /// and opacity at both ends are the sums over the parts.
    fn add_superposed(&self, light: &mut PixelLight, parts: &[(Segment, SegmentLit)]) {
        light.end = EndSample::NONE;
        let Some((first, _)) = parts.first() else { return };
        let dz = first.t_out - first.t_in;
        if !(dz > 0.0) {
            return;
        }
        let Shading { transfer, mapping } = self.0;
        let (bps, intervals) = (transfer.breakpoints(), transfer.intervals());
        let inv_unit = 1.0 / mapping.unit_distance;
        let (mut cc, mut cn, mut oc, mut on) = ([0.0; 3], [0.0; 3], 0.0, 0.0);
        for (seg, lit) in parts {
            let (u0, u1) = (mapping.normalise(seg.s_in), mapping.normalise(seg.s_out));
            let (i0, i1) = (interval_from_above(bps, u0, 0), interval_from_above(bps, u1, 0));
            let ((c0, o0), (c1, o1)) = (intervals[i0].at(u0), intervals[i1].at(u1));
            let (c0, c1) = (lit.entry.apply(c0), lit.exit.apply(c1));
            (0..3).for_each(|k| {
                cc[k] += c0[k];
                cn[k] += c1[k];
            });
            oc += o0 * inv_unit;
            on += o1 * inv_unit;
        }
        let (color, opacity) = piece::bunyk_step(light.color, light.opacity, dz, cc, cn, oc, on);
        light.color = color;
        light.opacity = opacity;
    }
}

/// The interval holding `u`, approaching from above: the number of breakpoints at or below `u`, found by
/// stepping from `hint`.
#[inline]
fn interval_from_above(bps: &[f64], u: f64, hint: usize) -> usize {
    let mut i = hint.min(bps.len());
    while i < bps.len() && bps[i] <= u {
        i += 1;
    }
    while i > 0 && !(bps[i - 1] <= u) {
        i -= 1;
    }
    i
}

impl Integrator for Mip<'_> {
    fn add_lit_segment(&self, light: &mut PixelLight, seg: &Segment, _lit: SegmentLit) {
        // Linear in the cell: the segment's maximum is at one of its ends.
        light.max_scalar = light.max_scalar.max(seg.s_in).max(seg.s_out);
    }
    /// The largest scalar of all the parts: the order of the cells does not matter.
    fn add_superposed(&self, light: &mut PixelLight, parts: &[(Segment, SegmentLit)]) {
        for (seg, lit) in parts {
            self.add_lit_segment(light, seg, *lit);
        }
    }
    fn finish(&self, light: &PixelLight) -> [f64; 4] {
        if light.max_scalar == f64::NEG_INFINITY {
            return [0.0; 4];
        }
        let c = self.0.transfer.color_at(self.0.mapping.normalise(light.max_scalar));
        [c[0], c[1], c[2], 1.0]
    }
}

/// The integrator chosen by an [`IntegratorKind`], as one value.
pub enum AnyIntegrator<'a> {
    Exact(Exact<'a>),
    Bunyk(Bunyk<'a>),
    Mip(Mip<'a>),
}

impl<'a> AnyIntegrator<'a> {
    pub fn new(kind: IntegratorKind, shading: Shading<'a>) -> Self {
        match kind {
            IntegratorKind::Exact => AnyIntegrator::Exact(Exact::new(shading)),
            IntegratorKind::Bunyk => AnyIntegrator::Bunyk(Bunyk(shading)),
            IntegratorKind::Mip => AnyIntegrator::Mip(Mip(shading)),
        }
    }

    fn get(&self) -> &dyn Integrator {
        match self {
            AnyIntegrator::Exact(i) => i,
            AnyIntegrator::Bunyk(i) => i,
            AnyIntegrator::Mip(i) => i,
        }
    }
}

impl Integrator for AnyIntegrator<'_> {
    fn add_segment(&self, light: &mut PixelLight, segment: &Segment) {
        self.get().add_segment(light, segment);
    }
    fn add_lit_segment(&self, light: &mut PixelLight, segment: &Segment, lit: SegmentLit) {
        self.get().add_lit_segment(light, segment, lit);
    }
    fn add_superposed(&self, light: &mut PixelLight, parts: &[(Segment, SegmentLit)]) {
        self.get().add_superposed(light, parts);
    }
    fn finish(&self, light: &PixelLight) -> [f64; 4] {
        self.get().finish(light)
    }
}
