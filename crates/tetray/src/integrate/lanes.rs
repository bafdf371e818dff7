//! The exact integrator for the rays of [`crate::walk::lanes`], eight segments at once.
//!
//! A step of eight lanes yields one segment per ray, integrated in the vector lanes as [`Exact`]
//! integrates it: its first piece for all lanes at once (the whole segment when no breakpoint of the
//! transfer function lies inside, the common case: its ends' colour and opacity from the interval, the
//! piece's weights from [`super::piece::avx512::weights`], and the compositing), then the later pieces of
//! the segments that cross breakpoints, one round per piece ([`ExactLanes::later_pieces`]). Only a NaN or
//! infinite scalar goes to [`Exact`] itself, lane by lane. Every operation is the one [`Exact`] performs,
//! in its order, so each ray's light is the one-ray integrator's bit for bit. (The vector path keeps its
//! own end sample, `end_s` and the rest, in place of [`super::EndSample`], and only where a one-piece
//! segment ends strictly inside its interval: the same values.)

use super::{Exact, Integrator, Mip, PixelLight};
use crate::walk::lanes::{Batch, LaneConsumer, RAYS};
use crate::walk::{Flow, RayReport, Segment};
use std::arch::x86_64::*;

/// Intervals the vector path looks up in registers: up to 8 with one permute, 16 with a two-table permute,
/// 32 or 64 with two or four of those and blends (more fall back to [`Exact`]'s lookups, lane by lane;
/// vector gathers from the tables measured slower, 0.84 s of ray casting against 0.63 s, best of 5
/// interleaved, Blunt Fin at 512² with the 53-interval default transfer function).
const MAX_INTERVALS: usize = 64;

/// `table[h[l]]` for each lane, for a table of `MAX_INTERVALS` entries of which at most the first
/// `8 << CLASS` are used.
///
/// # Safety
/// The CPU must have AVX-512 F.
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn lookup<const CLASS: u8>(h: __m512i, table: &[f64; MAX_INTERVALS]) -> __m512d {
    let p = table.as_ptr();
    let pair = |k: usize| _mm512_permutex2var_pd(_mm512_loadu_pd(p.add(16 * k)), h, _mm512_loadu_pd(p.add(16 * k + 8)));
    match CLASS {
        0 => _mm512_permutexvar_pd(h, _mm512_loadu_pd(p)),
        1 => pair(0),
        _ => {
            let bit4 = _mm512_test_epi64_mask(h, _mm512_set1_epi64(16));
            let low = _mm512_mask_blend_pd(bit4, pair(0), pair(1));
            if CLASS == 2 {
                low
            } else {
                let high = _mm512_mask_blend_pd(bit4, pair(2), pair(3));
                _mm512_mask_blend_pd(_mm512_test_epi64_mask(h, _mm512_set1_epi64(32)), low, high)
            }
        }
    }
}

/// `x.clamp(lo, 1.0)` in each lane, as `f64::clamp` (a NaN stays NaN).
///
/// # Safety
/// The CPU must have AVX-512 F.
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn clamp_to_one(x: __m512d, lo: __m512d) -> __m512d {
    let one = _mm512_set1_pd(1.0);
    let x = _mm512_mask_blend_pd(_mm512_cmp_pd_mask::<_CMP_LT_OQ>(x, lo), x, lo);
    _mm512_mask_blend_pd(_mm512_cmp_pd_mask::<_CMP_GT_OQ>(x, one), x, one)
}

/// The interval `h[l]` of each lane, for `Interval::at` in the lanes.
#[derive(Clone, Copy)]
struct LaneInterval {
    h: __m512i,
    u0: __m512d,
    width: __m512d,
    /// The lanes whose interval has a width (else its start values hold).
    sloped: __mmask8,
}

impl LaneInterval {
    /// # Safety
    /// The CPU must have AVX-512 F.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn of<const CLASS: u8>(h: __m512i, t: &Tables) -> Self {
        let (u0, width) = (lookup::<CLASS>(h, &t.u0), lookup::<CLASS>(h, &t.iwidth));
        LaneInterval { h, u0, width, sloped: _mm512_cmp_pd_mask::<_CMP_GT_OQ>(width, _mm512_setzero_pd()) }
    }

    /// The fraction of the interval at `u`, clamped to [0, 1].
    ///
    /// # Safety
    /// The CPU must have AVX-512 F.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn fraction(&self, u: __m512d) -> __m512d {
        clamp_to_one(_mm512_div_pd(_mm512_sub_pd(u, self.u0), self.width), _mm512_setzero_pd())
    }

    /// The value of a quantity with tables `base` and `delta` at fraction `w`.
    ///
    /// # Safety
    /// The CPU must have AVX-512 F.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn value<const CLASS: u8>(
        &self,
        base: &[f64; MAX_INTERVALS],
        delta: &[f64; MAX_INTERVALS],
        w: __m512d,
    ) -> __m512d {
        let (base, delta) = (lookup::<CLASS>(self.h, base), lookup::<CLASS>(self.h, delta));
        _mm512_mask_blend_pd(self.sloped, base, _mm512_add_pd(base, _mm512_mul_pd(w, delta)))
    }
}

/// The transfer function and scalar mapping laid out for the vector path.
struct Tables {
    /// The mapping's `lo` and `hi - lo` (positive).
    lo: f64,
    width: f64,
    inv_unit: f64,
    /// Every opacity node times `inv_unit` is finite (and no node is -0): then every optical depth
    /// `opacity * inv_unit` is finite and non-negative, and the thicknesses need no guards.
    finite_tau: bool,
    breakpoints: Vec<f64>,
    /// How the tables are looked up ([`lookup`]): 0 for up to 8 intervals, 1 for 16, 2 for 32, 3 for 64.
    class: u8,
    /// The breakpoints again, padded to eight with infinity, for the permutes of split segments.
    bps: [f64; MAX_INTERVALS],
    /// Per interval (padded to eight): the breakpoints below and above it (minus and plus infinity at
    /// the ends), for the test that a segment lies strictly inside the interval its ray was in.
    below: [f64; MAX_INTERVALS],
    above: [f64; MAX_INTERVALS],
    /// Per interval (padded to eight): start, width, colour at the start and its change, opacity at the
    /// start and its change, and whether the interval has no width (then its start values hold).
    u0: [f64; MAX_INTERVALS],
    iwidth: [f64; MAX_INTERVALS],
    rgb0: [[f64; MAX_INTERVALS]; 3],
    rgb_delta: [[f64; MAX_INTERVALS]; 3],
    opacity0: [f64; MAX_INTERVALS],
    opacity_delta: [f64; MAX_INTERVALS],
}

impl Tables {
    fn new(exact: &Exact<'_>) -> Option<Tables> {
        let mapping = exact.shading.mapping;
        let width = mapping.hi - mapping.lo;
        let intervals = exact.shading.transfer.intervals();
        if !(width > 0.0) || intervals.len() > MAX_INTERVALS {
            return None;
        }
        let mut t = Tables {
            lo: mapping.lo,
            width,
            inv_unit: exact.inv_unit,
            finite_tau: exact.inv_unit.is_finite()
                && exact
                    .shading
                    .transfer
                    .opacity_nodes()
                    .iter()
                    .all(|n| n.opacity.is_sign_positive() && (n.opacity * exact.inv_unit).is_finite()),
            breakpoints: exact.shading.transfer.breakpoints().to_vec(),
            class: match intervals.len() {
                0..=8 => 0,
                9..=16 => 1,
                17..=32 => 2,
                _ => 3,
            },
            bps: [f64::INFINITY; MAX_INTERVALS],
            below: [f64::NEG_INFINITY; MAX_INTERVALS],
            above: [f64::INFINITY; MAX_INTERVALS],
            u0: [0.0; MAX_INTERVALS],
            iwidth: [0.0; MAX_INTERVALS],
            rgb0: [[0.0; MAX_INTERVALS]; 3],
            rgb_delta: [[0.0; MAX_INTERVALS]; 3],
            opacity0: [0.0; MAX_INTERVALS],
            opacity_delta: [0.0; MAX_INTERVALS],
        };
        for (i, &b) in t.breakpoints.iter().enumerate() {
            t.bps[i] = b;
            t.above[i] = b;
            t.below[i + 1] = b;
        }
        for (i, interval) in intervals.iter().enumerate() {
            let p = interval.parts();
            t.u0[i] = p.u0;
            t.iwidth[i] = p.width;
            for c in 0..3 {
                t.rgb0[c][i] = p.rgb0[c];
                t.rgb_delta[c][i] = p.rgb_delta[c];
            }
            t.opacity0[i] = p.opacity0;
            t.opacity_delta[i] = p.opacity_delta;
        }
        Some(t)
    }
}

/// The exact integrator's light for [`RAYS`] rays, one array per quantity, fed by the lanes.
pub(crate) struct ExactLanes<'e> {
    exact: &'e Exact<'e>,
    stop_at: f64,
    /// Boxed: taken out and put back around each vector call, which then moves a pointer only.
    tables: Option<Box<Tables>>,
    /// The scalar mapping has a width (else every segment goes to [`Exact`]).
    mapped: bool,
    color: [[f64; RAYS]; 3],
    opacity: [f64; RAYS],
    hint: [u64; RAYS],
    nan: [u64; RAYS],
    /// Where each ray's last vector segment ended: its scalar (NaN when there is none to reuse), and there
    /// the normalised scalar, the fraction of its interval, the opacity and the colour. The next segment
    /// starts at that scalar, in that interval, so these are its start's values bit for bit.
    end_s: [f64; RAYS],
    end_u: [f64; RAYS],
    end_w: [f64; RAYS],
    end_opacity: [f64; RAYS],
    end_rgb: [[f64; RAYS]; 3],
    /// Finished rays: (pixel, premultiplied RGBA, walk report, NaN segments skipped).
    pub done: Vec<(u32, [f32; 4], RayReport, u64)>,
}

impl<'e> ExactLanes<'e> {
    /// Rays integrated by `exact`, each stopped once its opacity reaches `stop_at`.
    pub fn new(exact: &'e Exact<'e>, stop_at: f64, capacity: usize) -> Self {
        ExactLanes {
            exact,
            stop_at,
            tables: Tables::new(exact).map(Box::new),
            mapped: exact.shading.mapping.hi - exact.shading.mapping.lo > 0.0,
            color: [[0.0; RAYS]; 3],
            opacity: [0.0; RAYS],
            hint: [0; RAYS],
            nan: [0; RAYS],
            end_s: [f64::NAN; RAYS],
            end_u: [0.0; RAYS],
            end_w: [0.0; RAYS],
            end_opacity: [0.0; RAYS],
            end_rgb: [[0.0; RAYS]; 3],
            done: Vec::with_capacity(capacity),
        }
    }

    /// One segment of lane `lane` by [`Exact`] itself (NaN scalars counted and skipped, as the renderer
    /// does), without the stop test.
    fn add_one(&mut self, lane: usize, seg: &Segment) {
        // The next segment's start is not known to the vector path.
        self.end_s[lane] = f64::NAN;
        if seg.s_in.is_nan() || seg.s_out.is_nan() {
            self.nan[lane] += 1;
            return;
        }
        let mut light = PixelLight {
            color: [0, 1, 2].map(|c| self.color[c][lane]),
            opacity: self.opacity[lane],
            hint: self.hint[lane] as u32,
            ..PixelLight::default()
        };
        self.exact.add_segment(&mut light, seg);
        for c in 0..3 {
            self.color[c][lane] = light.color[c];
        }
        self.opacity[lane] = light.opacity;
        self.hint[lane] = light.hint as u64;
    }

    /// [`LaneConsumer::segments`] with the vector path: every lane's segment as [`Exact`] integrates it.
    /// Its first piece (the whole segment when no breakpoint lies inside, the common case) is integrated
    /// here for all lanes at once, the later pieces of the lanes that cross breakpoints by
    /// [`ExactLanes::later_pieces`]. A piece deeper than the quadrature's range gets its weights from the
    /// scalar [`super::piece::piece_weights`], as in [`Exact`].
    ///
    /// # Safety
    /// The CPU must have AVX-512 F and DQ.
    #[target_feature(enable = "avx512f,avx512dq")]
    unsafe fn segments_avx512<const CLASS: u8>(&mut self, first: usize, mask: u8, batch: &Batch, t: &Tables) -> u8 {
        macro_rules! ld {
            ($a:expr) => {
                _mm512_loadu_pd($a.as_ptr())
            };
        }
        let zero = _mm512_setzero_pd();
        let one = _mm512_set1_pd(1.0);
        let (t_in, t_out, s_in, s_out) = (ld!(batch.t_in), ld!(batch.t_out), ld!(batch.s_in), ld!(batch.s_out));
        let nan =
            mask & (_mm512_cmp_pd_mask::<_CMP_UNORD_Q>(s_in, s_in) | _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(s_out, s_out));
        let length = _mm512_sub_pd(t_out, t_in);
        // `Exact::add` does nothing with a segment of no length.
        let work = mask & !nan & _mm512_cmp_pd_mask::<_CMP_GT_OQ>(length, zero);
        // `ScalarMapping::normalise`.
        let (lo, width) = (_mm512_set1_pd(t.lo), _mm512_set1_pd(t.width));
        // Lanes whose segment starts where their last kept end was (NaN never equals).
        let reuse = work & _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(s_in, ld!(self.end_s[first..]));
        let fresh = work & !reuse != 0;
        let u0 = if fresh { _mm512_div_pd(_mm512_sub_pd(s_in, lo), width) } else { ld!(self.end_u[first..]) };
        let u1 = _mm512_div_pd(_mm512_sub_pd(s_out, lo), width);
        let inf = _mm512_set1_pd(f64::INFINITY);
        let finite = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(_mm512_abs_pd(u0), inf)
            & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(_mm512_abs_pd(u1), inf);
        // The lanes integrated here; the others (an infinite scalar or length) go to `Exact`.
        let lanes = work & finite & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(length, inf);
        let increasing = _mm512_cmp_pd_mask::<_CMP_LE_OQ>(u0, u1);
        let u_lo = _mm512_mask_blend_pd(increasing, u1, u0);
        let u_hi = _mm512_mask_blend_pd(increasing, u0, u1);
        // `Exact`'s intervals of the first and last pieces in increasing order, `from` and `to`. Most
        // segments lie strictly inside the interval their ray was in (its hint): one test of its two
        // breakpoints; else `interval_from_above` by counting.
        let hint = _mm512_loadu_epi64(self.hint[first..].as_ptr() as *const i64);
        let permute = |h: __m512i, table: &[f64; MAX_INTERVALS]| lookup::<CLASS>(h, table);
        let in_hint = _mm512_cmple_epu64_mask(hint, _mm512_set1_epi64(t.breakpoints.len() as i64))
            & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(permute(hint, &t.below), u_lo)
            & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(u_hi, permute(hint, &t.above));
        let step = _mm512_set1_epi64(1);
        let (from, to) = if lanes & !in_hint == 0 {
            (hint, hint)
        } else if CLASS == 0 {
            // At most seven breakpoints: count them (`interval_from_above` gives the count at or below).
            let (mut at_or_below, mut below_hi) = (_mm512_setzero_si512(), _mm512_setzero_si512());
            for &b in &t.breakpoints {
                let b = _mm512_set1_pd(b);
                at_or_below =
                    _mm512_mask_add_epi64(at_or_below, _mm512_cmp_pd_mask::<_CMP_LE_OQ>(b, u_lo), at_or_below, step);
                below_hi = _mm512_mask_add_epi64(below_hi, _mm512_cmp_pd_mask::<_CMP_LT_OQ>(b, u_hi), below_hi, step);
            }
            (
                _mm512_mask_blend_epi64(in_hint, at_or_below, hint),
                _mm512_mask_blend_epi64(in_hint, _mm512_max_epu64(at_or_below, below_hi), hint),
            )
        } else {
            // `interval_from_above(bps, lo, hint)`: up from the hint while the breakpoint above is at or
            // below `lo` (`above` is infinite past the last), then down while the one below is not
            // (`below[0]` is minus infinity). Consecutive segments' scalars are close: a step or two.
            let search = lanes & !in_hint;
            let len = _mm512_set1_epi64(t.breakpoints.len() as i64);
            let mut from = _mm512_min_epu64(hint, len);
            loop {
                let up = search & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(permute(from, &t.above), u_lo);
                if up == 0 {
                    break;
                }
                from = _mm512_mask_add_epi64(from, up, from, step);
            }
            loop {
                let down = search & !_mm512_cmp_pd_mask::<_CMP_LE_OQ>(permute(from, &t.below), u_lo);
                if down == 0 {
                    break;
                }
                from = _mm512_mask_sub_epi64(from, down, from, step);
            }
            // Then `last`: up from `from` while the breakpoint above is below `hi`.
            let mut to = from;
            loop {
                let up = search & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(permute(to, &t.above), u_hi);
                if up == 0 {
                    break;
                }
                to = _mm512_mask_add_epi64(to, up, to, step);
            }
            (_mm512_mask_blend_epi64(in_hint, from, hint), _mm512_mask_blend_epi64(in_hint, to, hint))
        };
        // Lanes with breakpoints strictly inside: several pieces.
        let inner = _mm512_sub_epi64(to, from);
        let several = lanes & !_mm512_cmpeq_epi64_mask(inner, _mm512_setzero_si512());
        // The first piece: its interval, and its far end (the first inner breakpoint in ray order and the
        // fraction `((b - u0) / (u1 - u0)).clamp(0, 1)` there, or the segment's end).
        let h = _mm512_mask_blend_epi64(increasing, to, from);
        let du = _mm512_sub_pd(u1, u0);
        let (ub, fb) = if several == 0 {
            (u1, one)
        } else {
            let at_b = _mm512_mask_blend_epi64(increasing, _mm512_sub_epi64(to, step), from);
            let b = permute(at_b, &t.bps);
            let f = clamp_to_one(_mm512_div_pd(_mm512_sub_pd(b, u0), du), zero);
            (_mm512_mask_blend_pd(several, u1, b), _mm512_mask_blend_pd(several, one, f))
        };
        // `Interval::at` at both ends.
        let interval = LaneInterval::of::<CLASS>(h, t);
        // A kept start lies strictly inside the interval its end was in, which is the first piece's.
        let wa = if fresh { interval.fraction(u0) } else { ld!(self.end_w[first..]) };
        let wb = interval.fraction(ub);
        let oa = if fresh {
            interval.value::<CLASS>(&t.opacity0, &t.opacity_delta, wa)
        } else {
            ld!(self.end_opacity[first..])
        };
        let ob = interval.value::<CLASS>(&t.opacity0, &t.opacity_delta, wb);
        let rgb: [(__m512d, __m512d); 3] = std::array::from_fn(|c| {
            let ca = if fresh {
                interval.value::<CLASS>(&t.rgb0[c], &t.rgb_delta[c], wa)
            } else {
                ld!(self.end_rgb[c][first..])
            };
            (ca, interval.value::<CLASS>(&t.rgb0[c], &t.rgb_delta[c], wb))
        });
        // A clear piece emits and absorbs nothing (`Exact` skips it).
        let emits = lanes & (_mm512_cmp_pd_mask::<_CMP_GT_OQ>(oa, zero) | _mm512_cmp_pd_mask::<_CMP_GT_OQ>(ob, zero));
        if emits != 0 {
            // A whole segment's piece has length `length`, a first piece `(fb - 0) * length`.
            let part = if several == 0 {
                length
            } else {
                let part = _mm512_mul_pd(fb, length);
                _mm512_mask_blend_pd(
                    several,
                    length,
                    _mm512_maskz_mov_pd(_mm512_cmp_pd_mask::<_CMP_GT_OQ>(part, zero), part),
                )
            };
            self.composite(first, emits, part, rgb, oa, ob, t);
        }
        // The next segment starts at u1, in the last piece's interval.
        _mm512_mask_storeu_epi64(
            self.hint[first..].as_mut_ptr() as *mut i64,
            lanes,
            _mm512_mask_blend_epi64(increasing, from, to),
        );
        // The ends the next segments start from: one-piece segments that end strictly inside their interval
        // (which the next segment's first piece is then in); none for the other lanes.
        // (A segment inside its hint's interval ends strictly inside it.)
        let one_piece = lanes & !several;
        let kept = if one_piece & !in_hint == 0 {
            one_piece
        } else {
            one_piece
                & (in_hint
                    | _mm512_cmp_pd_mask::<_CMP_LT_OQ>(permute(h, &t.below), u1)
                        & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(u1, permute(h, &t.above)))
        };
        let store = |a: &mut [f64], v: __m512d| _mm512_mask_storeu_pd(a[first..].as_mut_ptr(), kept, v);
        _mm512_mask_storeu_pd(
            self.end_s[first..].as_mut_ptr(),
            mask,
            _mm512_mask_blend_pd(kept, _mm512_set1_pd(f64::NAN), s_out),
        );
        store(&mut self.end_u, u1);
        store(&mut self.end_w, wb);
        store(&mut self.end_opacity, ob);
        for (c, &(_, cb)) in rgb.iter().enumerate() {
            store(&mut self.end_rgb[c], cb);
        }
        if several != 0 {
            self.later_pieces::<CLASS>(first, several, [u0, u1, length, ub, fb], increasing, [from, to, inner], t);
        }
        let mut odd = nan | (work & !lanes);
        while odd != 0 {
            let l = odd.trailing_zeros() as usize;
            odd &= odd - 1;
            self.add_one(first + l, &batch.segment(l));
        }
        // The stop test of every lane but those whose scalar was NaN (as the renderer's).
        mask & !nan & _mm512_cmp_pd_mask::<_CMP_GE_OQ>(ld!(self.opacity[first..]), _mm512_set1_pd(self.stop_at))
    }

    /// `composite(light, piece::emission_absorption(part, oa / unit, ob / unit, ca, cb))` for the lanes
    /// of `emits`: the optical thicknesses, the weights (the quadrature in the lanes, deeper pieces by the
    /// scalar [`super::piece::piece_weights`]) and the compositing, in [`Exact`]'s operations. `part` must
    /// be positive or zero.
    ///
    /// # Safety
    /// The CPU must have AVX-512 F and DQ.
    #[target_feature(enable = "avx512f,avx512dq")]
    #[inline]
    #[allow(clippy::too_many_arguments)]
    unsafe fn composite(
        &mut self,
        first: usize,
        emits: u8,
        part: __m512d,
        rgb: [(__m512d, __m512d); 3],
        oa: __m512d,
        ob: __m512d,
        t: &Tables,
    ) {
        macro_rules! ld {
            ($a:expr) => {
                _mm512_loadu_pd($a.as_ptr())
            };
        }
        let zero = _mm512_setzero_pd();
        let one = _mm512_set1_pd(1.0);
        let inv_unit = _mm512_set1_pd(t.inv_unit);
        let finite_tau = t.finite_tau;
        let thickness = |o: __m512d| {
            let tau = _mm512_mul_pd(o, inv_unit);
            if finite_tau {
                // `non_negative` and the NaN test of `optical_thickness` change nothing here.
                return _mm512_min_pd(_mm512_mul_pd(part, tau), _mm512_set1_pd(f64::MAX));
            }
            let tau = _mm512_maskz_mov_pd(_mm512_cmp_pd_mask::<_CMP_GT_OQ>(tau, zero), tau);
            let b = _mm512_mul_pd(part, tau);
            let b = _mm512_maskz_mov_pd(_mm512_cmp_pd_mask::<_CMP_ORD_Q>(b, b), b);
            _mm512_min_pd(b, _mm512_set1_pd(f64::MAX))
        };
        let (b0, b1) = (thickness(oa), thickness(ob));
        let half = _mm512_set1_pd(0.5);
        let depth = _mm512_add_pd(_mm512_mul_pd(half, b0), _mm512_mul_pd(half, b1));
        let shallow = emits & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(depth, one);
        let [mut w0, mut w1, mut transmittance] =
            if shallow != 0 { super::piece::avx512::weights(b0, b1, depth, shallow) } else { [zero; 3] };
        let mut deep = emits & !shallow;
        if deep != 0 {
            let mut w = [[0.0f64; 8]; 5];
            for (slot, v) in w.iter_mut().zip([w0, w1, transmittance, b0, b1]) {
                _mm512_storeu_pd(slot.as_mut_ptr(), v);
            }
            while deep != 0 {
                let l = deep.trailing_zeros() as usize;
                deep &= deep - 1;
                (w[0][l], w[1][l], w[2][l]) = super::piece::piece_weights(w[3][l], w[4][l]);
            }
            [w0, w1, transmittance] = [ld!(w[0]), ld!(w[1]), ld!(w[2])];
        }
        let remaining = _mm512_sub_pd(one, ld!(self.opacity[first..]));
        for (c, &(ca, cb)) in rgb.iter().enumerate() {
            let piece = _mm512_add_pd(_mm512_mul_pd(ca, w0), _mm512_mul_pd(cb, w1));
            let color = _mm512_add_pd(ld!(self.color[c][first..]), _mm512_mul_pd(remaining, piece));
            _mm512_mask_storeu_pd(self.color[c][first..].as_mut_ptr(), emits, color);
        }
        let opacity = _mm512_sub_pd(one, _mm512_mul_pd(remaining, transmittance));
        _mm512_mask_storeu_pd(self.opacity[first..].as_mut_ptr(), emits, opacity);
    }

    /// The pieces after the first of the lanes of `several`, whose segments cross breakpoints, as
    /// [`Exact`]'s path for several pieces takes them: one round per piece, in ray order, each piece's
    /// ends looked up in its own interval and composited in turn. `ends` holds `[u0, u1, length, ua, fa]`
    /// (`ua`, `fa`: where the first piece ended), `bounds` `[from, to, inner]`.
    ///
    /// # Safety
    /// The CPU must have AVX-512 F and DQ.
    #[target_feature(enable = "avx512f,avx512dq")]
    #[inline(never)]
    unsafe fn later_pieces<const CLASS: u8>(
        &mut self,
        first: usize,
        several: u8,
        ends: [__m512d; 5],
        increasing: u8,
        bounds: [__m512i; 3],
        t: &Tables,
    ) {
        let [u0, u1, length, mut ua, mut fa] = ends;
        let [from, to, inner] = bounds;
        let zero = _mm512_setzero_pd();
        let one = _mm512_set1_pd(1.0);
        let step = _mm512_set1_epi64(1);
        let du = _mm512_sub_pd(u1, u0);
        let permute = |h: __m512i, table: &[f64; MAX_INTERVALS]| lookup::<CLASS>(h, table);
        let mut live = several;
        let mut k = step;
        while live != 0 {
            let last_piece = _mm512_cmpeq_epi64_mask(k, inner);
            // The k-th inner breakpoint in ray order and the fraction of the segment there, clamped to
            // [fa, 1]; or the segment's end.
            let at_b = _mm512_mask_blend_epi64(
                increasing,
                _mm512_sub_epi64(_mm512_sub_epi64(to, step), k),
                _mm512_add_epi64(from, k),
            );
            let b = permute(at_b, &t.bps);
            let f = clamp_to_one(_mm512_div_pd(_mm512_sub_pd(b, u0), du), fa);
            let ub = _mm512_mask_blend_pd(last_piece, b, u1);
            let fb = _mm512_mask_blend_pd(last_piece, f, one);
            let h = _mm512_mask_blend_epi64(increasing, _mm512_sub_epi64(to, k), _mm512_add_epi64(from, k));
            let interval = LaneInterval::of::<CLASS>(h, t);
            let (wa, wb) = (interval.fraction(ua), interval.fraction(ub));
            let opacity = |w| interval.value::<CLASS>(&t.opacity0, &t.opacity_delta, w);
            let (oa, ob) = (opacity(wa), opacity(wb));
            let emits =
                live & (_mm512_cmp_pd_mask::<_CMP_GT_OQ>(oa, zero) | _mm512_cmp_pd_mask::<_CMP_GT_OQ>(ob, zero));
            if emits != 0 {
                let rgb: [(__m512d, __m512d); 3] = std::array::from_fn(|c| {
                    let color = |w| interval.value::<CLASS>(&t.rgb0[c], &t.rgb_delta[c], w);
                    (color(wa), color(wb))
                });
                let part = _mm512_mul_pd(_mm512_sub_pd(fb, fa), length);
                let part = _mm512_maskz_mov_pd(_mm512_cmp_pd_mask::<_CMP_GT_OQ>(part, zero), part);
                self.composite(first, emits, part, rgb, oa, ob, t);
            }
            live &= !last_piece;
            (ua, fa) = (ub, fb);
            k = _mm512_add_epi64(k, step);
        }
    }
}

impl ExactLanes<'_> {
    /// [`LaneConsumer::segments`] for a transfer function of any size: each segment's ends are looked up
    /// lane by lane exactly as [`Exact`]'s one-piece path does (the interval the previous segment ended
    /// in, when the segment lies strictly inside it), and the pieces' weights and compositing run in the
    /// vector lanes.
    ///
    /// # Safety
    /// The CPU must have AVX-512 F and DQ.
    #[target_feature(enable = "avx512f,avx512dq")]
    unsafe fn segments_any_transfer(&mut self, first: usize, mask: u8, batch: &Batch) -> u8 {
        let exact = self.exact;
        let (transfer, mapping) = (exact.shading.transfer, exact.shading.mapping);
        let (bps, intervals) = (transfer.breakpoints(), transfer.intervals());
        let mut b = [[0.0f64; 8]; 3];
        let mut ends = [[[0.0f64; 8]; 3]; 2];
        let (mut integrate, mut careful, mut nan) = (0u8, 0u8, 0u8);
        let mut bits = mask;
        while bits != 0 {
            let l = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let bit = 1 << l;
            let seg = batch.segment(l);
            if seg.s_in.is_nan() || seg.s_out.is_nan() {
                nan |= bit;
                continue;
            }
            let length = seg.t_out - seg.t_in;
            if !(length > 0.0) {
                continue;
            }
            let (u0, u1) = (mapping.normalise(seg.s_in), mapping.normalise(seg.s_out));
            let (lo, hi) = if u0 <= u1 { (u0, u1) } else { (u1, u0) };
            let h = self.hint[first + l] as usize;
            if !(h <= bps.len() && (h == 0 || bps[h - 1] < lo) && (h == bps.len() || hi < bps[h])) {
                careful |= bit;
                continue;
            }
            let interval = &intervals[h];
            let ((ca, oa), (cb, ob)) = (interval.at(u0), interval.at(u1));
            if !(oa > 0.0 || ob > 0.0) {
                continue;
            }
            let piece = super::piece::thicknesses(length, oa * exact.inv_unit, ob * exact.inv_unit);
            if !(piece[2] <= 1.0) {
                careful |= bit;
                continue;
            }
            for k in 0..3 {
                b[k][l] = piece[k];
                ends[0][k][l] = ca[k];
                ends[1][k][l] = cb[k];
            }
            integrate |= bit;
        }
        if integrate != 0 {
            let ld = |a: &[f64]| _mm512_loadu_pd(a.as_ptr());
            let [w0, w1, transmittance] = super::piece::avx512::weights(ld(&b[0]), ld(&b[1]), ld(&b[2]), integrate);
            let one = _mm512_set1_pd(1.0);
            let remaining = _mm512_sub_pd(one, ld(&self.opacity[first..]));
            for c in 0..3 {
                let piece = _mm512_add_pd(_mm512_mul_pd(ld(&ends[0][c]), w0), _mm512_mul_pd(ld(&ends[1][c]), w1));
                let color = _mm512_add_pd(ld(&self.color[c][first..]), _mm512_mul_pd(remaining, piece));
                _mm512_mask_storeu_pd(self.color[c][first..].as_mut_ptr(), integrate, color);
            }
            let opacity = _mm512_sub_pd(one, _mm512_mul_pd(remaining, transmittance));
            _mm512_mask_storeu_pd(self.opacity[first..].as_mut_ptr(), integrate, opacity);
        }
        let mut odd = nan | careful;
        while odd != 0 {
            let l = odd.trailing_zeros() as usize;
            odd &= odd - 1;
            self.add_one(first + l, &batch.segment(l));
        }
        let mut stop = 0;
        let mut bits = mask & !nan;
        while bits != 0 {
            let l = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            stop |= ((self.opacity[first + l] >= self.stop_at) as u8) << l;
        }
        stop
    }
}

impl LaneConsumer for ExactLanes<'_> {
    fn begin(&mut self, lane: usize, _pixel: usize) {
        for c in 0..3 {
            self.color[c][lane] = 0.0;
        }
        self.opacity[lane] = 0.0;
        self.hint[lane] = 0;
        self.nan[lane] = 0;
        self.end_s[lane] = f64::NAN;
    }

    fn segment(&mut self, lane: usize, seg: &Segment) -> Flow {
        let nan = seg.s_in.is_nan() || seg.s_out.is_nan();
        self.add_one(lane, seg);
        if !nan && self.opacity[lane] >= self.stop_at {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }

    #[inline]
    fn segments(&mut self, first: usize, mask: u8, batch: &Batch) -> u8 {
        match self.tables.take() {
            Some(t) => {
                // SAFETY: the lanes run only where the CPU has AVX-512 F and DQ.
                let stop = unsafe {
                    match t.class {
                        0 => self.segments_avx512::<0>(first, mask, batch, &t),
                        1 => self.segments_avx512::<1>(first, mask, batch, &t),
                        2 => self.segments_avx512::<2>(first, mask, batch, &t),
                        _ => self.segments_avx512::<3>(first, mask, batch, &t),
                    }
                };
                self.tables = Some(t);
                stop
            }
            // SAFETY: as above.
            None if self.mapped => unsafe { self.segments_any_transfer(first, mask, batch) },
            None => crate::walk::lanes::segments_one_by_one(self, first, mask, batch),
        }
    }

    fn end(&mut self, lane: usize, pixel: usize, report: &RayReport) {
        let light = [self.color[0][lane], self.color[1][lane], self.color[2][lane], self.opacity[lane]];
        self.done.push((pixel as u32, light.map(|c| c as f32), *report, self.nan[lane]));
    }
}

/// Maximum intensity projection for [`RAYS`] rays, fed by the lanes: each ray's largest scalar, eight
/// segments at a time (the same `max` as [`Mip`], so the same pixels).
pub(crate) struct MipLanes<'m> {
    mip: &'m Mip<'m>,
    stop_at: f64,
    max_scalar: [f64; RAYS],
    nan: [u64; RAYS],
    /// Finished rays, as [`ExactLanes::done`].
    pub done: Vec<(u32, [f32; 4], RayReport, u64)>,
}

impl<'m> MipLanes<'m> {
    pub fn new(mip: &'m Mip<'m>, stop_at: f64, capacity: usize) -> Self {
        MipLanes {
            mip,
            stop_at,
            max_scalar: [f64::NEG_INFINITY; RAYS],
            nan: [0; RAYS],
            done: Vec::with_capacity(capacity),
        }
    }

    /// # Safety
    /// The CPU must have AVX-512 F.
    #[target_feature(enable = "avx512f")]
    unsafe fn segments_avx512(&mut self, first: usize, mask: u8, batch: &Batch) -> u8 {
        let (s_in, s_out) = (_mm512_loadu_pd(batch.s_in.as_ptr()), _mm512_loadu_pd(batch.s_out.as_ptr()));
        let nan =
            mask & (_mm512_cmp_pd_mask::<_CMP_UNORD_Q>(s_in, s_in) | _mm512_cmp_pd_mask::<_CMP_UNORD_Q>(s_out, s_out));
        let take = mask & !nan;
        let max = _mm512_loadu_pd(self.max_scalar[first..].as_ptr());
        let max = _mm512_max_pd(_mm512_max_pd(max, s_in), s_out);
        _mm512_mask_storeu_pd(self.max_scalar[first..].as_mut_ptr(), take, max);
        let mut odd = nan;
        while odd != 0 {
            let l = odd.trailing_zeros() as usize;
            odd &= odd - 1;
            self.nan[first + l] += 1;
        }
        // A projection stays transparent until it is finished: it stops only at a threshold of 0 or less.
        if 0.0 >= self.stop_at {
            take
        } else {
            0
        }
    }
}

impl LaneConsumer for MipLanes<'_> {
    fn begin(&mut self, lane: usize, _pixel: usize) {
        self.max_scalar[lane] = f64::NEG_INFINITY;
        self.nan[lane] = 0;
    }

    fn segment(&mut self, lane: usize, seg: &Segment) -> Flow {
        if seg.s_in.is_nan() || seg.s_out.is_nan() {
            self.nan[lane] += 1;
            return Flow::Continue;
        }
        self.max_scalar[lane] = self.max_scalar[lane].max(seg.s_in).max(seg.s_out);
        if 0.0 >= self.stop_at {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }

    #[inline]
    fn segments(&mut self, first: usize, mask: u8, batch: &Batch) -> u8 {
        // SAFETY: the lanes run only where the CPU has AVX-512 F.
        unsafe { self.segments_avx512(first, mask, batch) }
    }

    fn end(&mut self, lane: usize, pixel: usize, report: &RayReport) {
        let light = PixelLight { max_scalar: self.max_scalar[lane], ..PixelLight::default() };
        let rgba = self.mip.finish(&light);
        self.done.push((pixel as u32, rgba.map(|c| c as f32), *report, self.nan[lane]));
    }
}
