//! Eight rays walked at once: the steady step of [`super::RayCursor`] (a path inside the mesh, its face's
//! sides all certain) computed for eight rays (perspective or orthographic) in the lanes of AVX-512
//! registers, everything else (entering, re-entering, leaving, a side the fast filter cannot certify,
//! ties) by the one-ray cursor itself.
//!
//! The lanes run the same floating-point operations in the same order as [`super::exit_face`] and
//! [`super::Walker::exit_point`] (products and sums, no fused multiply-add, one division per weight), so
//! every segment is bit for bit the segment of the one-ray walk, and so is the image: what the lanes
//! share is the instructions, not the arithmetic. A lane whose step the vector code cannot take (the
//! fan filter fails, the exit is not found, the crossing is only symbolic, the path is longer than the
//! mesh) hands its state back to its cursor, which takes that one step the careful way; the lane then
//! resumes.
//!
//! Lanes are independent: each walks its own ray through its own cells, so no lane waits for another
//! and rays of a tile need not be coherent. When a ray ends its lane takes the next pixel of the tile.

use super::{certain, Face, Flow, Path, PathEnd, RayCursor, RayReport, Scalars, Segment};
use crate::frame::{AnyRay, Frame};
use crate::predicates::{OrthoRay, PerspectiveRay, ViewRay, ORIENT2D_BOUND};
use crate::topology::BOUNDARY_BIT;
use std::arch::x86_64::*;

const LANES: usize = 8;

/// Groups of eight lanes stepped one after the other, so that several rays' loads are in flight.
pub const GROUPS: usize = 2;

/// Rays in flight at once: the consumer's lane numbers are below this.
pub const RAYS: usize = LANES * GROUPS;

/// Whether this CPU runs the lanes (AVX-512 F and DQ), checked once.
pub fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512dq")
}

/// The steady state of the eight lanes, one array per quantity (the vector registers' layout).
#[repr(C, align(64))]
#[derive(Default)]
struct Lanes {
    cell: [u64; LANES],
    /// The crossed face: its vertex ids, view-space points, scalars and edge side values, by slot.
    ids: [[u64; LANES]; 3],
    px: [[f64; LANES]; 3],
    py: [[f64; LANES]; 3],
    pz: [[f64; LANES]; 3],
    sc: [[f64; LANES]; 3],
    side: [[f64; LANES]; 3],
    t_in: [f64; LANES],
    s_in: [f64; LANES],
    /// The ray: direction (x, y, 1), its length and the fan filter's bound.
    rx: [f64; LANES],
    ry: [f64; LANES],
    length: [f64; LANES],
    bound: [f64; LANES],
    /// Steps on the current path, as [`RayCursor`] counts them.
    path_steps: [u64; LANES],
    /// `path_steps` when the lane was loaded: the steps since then are the segments it emitted, for the
    /// cursor's report.
    loaded_steps: [u64; LANES],
}

/// The segments of one step of eight lanes, one array per field: lane `l` of the batch is
/// `Segment { t_in: t_in[l], t_out: t_out[l], s_in: s_in[l], s_out: s_out[l], cell: cell[l] }`.
#[repr(C, align(64))]
#[derive(Debug, Default)]
pub struct Batch {
    pub t_in: [f64; LANES],
    pub t_out: [f64; LANES],
    pub s_in: [f64; LANES],
    pub s_out: [f64; LANES],
    pub cell: [u64; LANES],
}

impl Batch {
    /// Lane `l`'s segment.
    #[inline]
    pub fn segment(&self, l: usize) -> Segment {
        Segment {
            t_in: self.t_in[l],
            t_out: self.t_out[l],
            s_in: self.s_in[l],
            s_out: self.s_out[l],
            cell: self.cell[l] as u32,
        }
    }
}

/// A ray the lanes walk: what they hold of it, and which step they run.
pub trait LaneRay: ViewRay {
    /// The step's side formula: orthographic (`OrthoRay::fan_sides`) or perspective.
    const ORTHO: bool;
    /// The ray of a frame's [`AnyRay`] of this projection.
    fn of(ray: AnyRay) -> Option<Self>;
    /// x, y (the direction's, or the orthographic line's), the distance per unit of view depth, and the
    /// fan filter's per-frame bound (perspective; orthographic rays bound each side by its own products).
    fn lane(&self) -> [f64; 4];
    /// Whether the vector step's filter can certify this ray's sides at all.
    fn fan_filter(&self) -> bool;
}

impl LaneRay for PerspectiveRay {
    const ORTHO: bool = false;
    fn of(ray: AnyRay) -> Option<Self> {
        match ray {
            AnyRay::Perspective(r) => Some(r),
            AnyRay::Ortho(_) => None,
        }
    }
    fn lane(&self) -> [f64; 4] {
        [self.x, self.y, self.length, self.fan_bound]
    }
    fn fan_filter(&self) -> bool {
        self.fan_bound.is_finite()
    }
}

impl LaneRay for OrthoRay {
    const ORTHO: bool = true;
    fn of(ray: AnyRay) -> Option<Self> {
        match ray {
            AnyRay::Ortho(r) => Some(r),
            AnyRay::Perspective(_) => None,
        }
    }
    fn lane(&self) -> [f64; 4] {
        // `distance_at_depth(z)` is z itself, and z * 1 is z bit for bit.
        [self.x, self.y, 1.0, 0.0]
    }
    fn fan_filter(&self) -> bool {
        true
    }
}

/// One pixel's walk in a lane.
struct Slot<'e, R: LaneRay> {
    pixel: usize,
    cursor: RayCursor<'e, R>,
}

/// Whether `cursor` is in the state the vector step continues: on a path, with three certain sides, and a
/// ray the fan filter can certify (point scalars are checked once per call).
fn steady<R: LaneRay>(cursor: &RayCursor<'_, R>) -> bool {
    cursor.ray.fan_filter() && cursor.path.as_ref().is_some_and(|p| p.face.sides.iter().all(|s| s.value != 0.0))
}

impl Lanes {
    fn load<R: LaneRay>(&mut self, l: usize, cursor: &RayCursor<'_, R>) {
        let path = cursor.path.as_ref().expect("a steady cursor is on a path");
        self.cell[l] = path.cell as u64;
        for k in 0..3 {
            self.ids[k][l] = path.face.ids[k] as u64;
            self.px[k][l] = path.face.points[k][0];
            self.py[k][l] = path.face.points[k][1];
            self.pz[k][l] = path.face.points[k][2];
            self.sc[k][l] = path.face.scalars[k];
            self.side[k][l] = path.face.sides[k].value;
        }
        self.t_in[l] = path.t_in;
        self.s_in[l] = path.s_in;
        [self.rx[l], self.ry[l], self.length[l], self.bound[l]] = cursor.ray.lane();
        self.path_steps[l] = cursor.path_steps as u64;
        self.loaded_steps[l] = self.path_steps[l];
    }

    /// Gives lane `l`'s state back to its cursor (its path, if `on_path`, and its step count).
    fn store<R: LaneRay>(&self, l: usize, cursor: &mut RayCursor<'_, R>, on_path: bool) {
        cursor.state.report.steps += self.path_steps[l] - self.loaded_steps[l];
        if !on_path {
            return;
        }
        let k3 = [0, 1, 2];
        cursor.path = Some(Path {
            cell: self.cell[l] as u32,
            face: Face {
                ids: k3.map(|k| self.ids[k][l] as u32),
                points: k3.map(|k| [self.px[k][l], self.py[k][l], self.pz[k][l]]),
                scalars: k3.map(|k| self.sc[k][l]),
                sides: k3.map(|k| certain(self.side[k][l])),
            },
            t_in: self.t_in[l],
            s_in: self.s_in[l],
        });
        cursor.path_steps = self.path_steps[l] as usize;
    }
}

/// What the lanes hand their segments to: one accumulator per lane (`lane` is below [`RAYS`]).
pub trait LaneConsumer {
    /// Lane `lane` starts the ray of `pixel`.
    fn begin(&mut self, lane: usize, pixel: usize);
    /// The next segment of lane `lane`'s ray, in order along it.
    fn segment(&mut self, lane: usize, segment: &Segment) -> Flow;
    /// The next segments of lanes `first + l` for each bit `l` of `mask`, one per lane; returns the
    /// lanes that stop. By default, [`LaneConsumer::segment`] lane by lane.
    #[inline]
    fn segments(&mut self, first: usize, mask: u8, batch: &Batch) -> u8 {
        segments_one_by_one(self, first, mask, batch)
    }
    /// Lane `lane`'s ray of `pixel` is done.
    fn end(&mut self, lane: usize, pixel: usize, report: &RayReport);
}

/// [`LaneConsumer::segments`] by [`LaneConsumer::segment`], lane by lane (its default, and the fallback
/// of consumers whose vector path does not apply).
#[inline]
pub fn segments_one_by_one<C: LaneConsumer + ?Sized>(consumer: &mut C, first: usize, mask: u8, batch: &Batch) -> u8 {
    let mut stop = 0;
    let mut bits = mask;
    while bits != 0 {
        let l = bits.trailing_zeros() as usize;
        bits &= bits - 1;
        if consumer.segment(first + l, &batch.segment(l)) == Flow::Stop {
            stop |= 1 << l;
        }
    }
    stop
}

/// Walks the rays of `pixels` (row-major indices into `frame`, perspective or orthographic), [`RAYS`] at
/// a time, handing each ray's segments to `consumer` in order. Each pixel gets exactly the segments, flow
/// and report of [`super::walk_pixel`]; pixels finish in no particular order.
///
/// # Panics
/// If the CPU lacks AVX-512 ([`available`]).
pub fn walk_pixels(frame: &Frame<'_>, scalars: Scalars<'_>, pixels: &[u32], consumer: &mut impl LaneConsumer) {
    match frame.camera.projection {
        crate::camera::Projection::Perspective { .. } => walk_rays::<PerspectiveRay>(frame, scalars, pixels, consumer),
        crate::camera::Projection::Orthographic { .. } => walk_rays::<OrthoRay>(frame, scalars, pixels, consumer),
    }
}

/// [`walk_pixels`] for the frame's kind of ray `R`.
fn walk_rays<R: LaneRay>(frame: &Frame<'_>, scalars: Scalars<'_>, pixels: &[u32], consumer: &mut impl LaneConsumer) {
    assert!(available(), "walk::lanes needs AVX-512 F and DQ");
    let width = frame.size.width;
    let ray_of = |pixel: usize| -> R {
        R::of(frame.ray(pixel as u32 % width, pixel as u32 / width)).expect("the frame's rays are of its projection")
    };
    let Scalars::Point(values) = scalars else {
        // Cell scalars never make a lane steady: every step is the cursor's.
        for &pixel in pixels {
            let pixel = pixel as usize;
            consumer.begin(0, pixel);
            let mut cursor = RayCursor::new(frame, ray_of(pixel), frame.entries(pixel));
            while cursor.advance(frame, scalars, &mut |seg| consumer.segment(0, seg)) {}
            consumer.end(0, pixel, &cursor.state.report);
        }
        return;
    };
    let mut next_pixel = pixels.iter();
    let mut slots: [Option<Slot<'_, R>>; RAYS] = std::array::from_fn(|_| None);
    let mut lanes: [Lanes; GROUPS] = Default::default();
    let mut batch: [Batch; GROUPS] = Default::default();
    let limit = frame.mesh.tets().len() as u64 + 1;
    // Lanes whose ray is in `lanes`; lanes that must take their next step by the cursor.
    let mut in_lanes = [0u8; GROUPS];
    let mut careful = [0u8; GROUPS];
    loop {
        // Every lane not in the vector state is brought to a steady path by its cursor (or ends, and
        // takes the next pixel), so that the vector steps have as many lanes as there are rays left.
        for g in 0..GROUPS {
            let mut idle = !in_lanes[g];
            while idle != 0 {
                let l = idle.trailing_zeros() as usize;
                idle &= idle - 1;
                let i = g * LANES + l;
                let slot = &mut slots[i];
                loop {
                    let Some(s) = slot else {
                        let Some(&pixel) = next_pixel.next() else { break };
                        let pixel = pixel as usize;
                        consumer.begin(i, pixel);
                        *slot =
                            Some(Slot { pixel, cursor: RayCursor::new(frame, ray_of(pixel), frame.entries(pixel)) });
                        continue;
                    };
                    if careful[g] & (1 << l) == 0 && steady(&s.cursor) {
                        lanes[g].load(l, &s.cursor);
                        in_lanes[g] |= 1 << l;
                        break;
                    }
                    careful[g] &= !(1 << l);
                    if !s.cursor.advance(frame, scalars, &mut |seg| consumer.segment(i, seg)) {
                        consumer.end(i, s.pixel, &s.cursor.state.report);
                        *slot = None;
                    }
                }
            }
        }
        if in_lanes == [0; GROUPS] {
            return;
        }
        // The groups' steps are independent: the core overlaps one's loads with another's arithmetic.
        let mut exits = [(0u8, 0u8); GROUPS];
        for g in 0..GROUPS {
            if in_lanes[g] != 0 {
                // SAFETY: the CPU has the features (asserted above); every index the step loads with
                // comes from the mesh and its topology (cells, their vertices and neighbours), all in
                // bounds of the slices.
                exits[g] = unsafe {
                    step::<R>(
                        &mut lanes[g],
                        in_lanes[g],
                        frame.mesh.tets().as_ptr() as *const i64,
                        frame.view_points.as_ptr() as *const f64,
                        values.as_ptr(),
                        frame.topology.neighbors().as_ptr() as *const u32,
                        limit,
                        &mut batch[g],
                    )
                };
            }
        }
        for g in 0..GROUPS {
            let (taken, boundary) = exits[g];
            let stopped = if taken != 0 { consumer.segments(g * LANES, taken, &batch[g]) } else { 0 };
            // Lanes that leave the vector state: declined, stopped, or out through the boundary.
            let mut leaving = (in_lanes[g] & !taken) | stopped | boundary;
            while leaving != 0 {
                let l = leaving.trailing_zeros() as usize;
                leaving &= leaving - 1;
                let bit = 1 << l;
                let slot = &mut slots[g * LANES + l];
                let s = slot.as_mut().expect("a lane in the vector state has a pixel");
                in_lanes[g] &= !bit;
                if taken & bit == 0 {
                    lanes[g].store(l, &mut s.cursor, true);
                    careful[g] |= bit;
                } else if stopped & bit != 0 {
                    lanes[g].store(l, &mut s.cursor, false);
                    s.cursor.finish(PathEnd::Stopped);
                    consumer.end(g * LANES + l, s.pixel, &s.cursor.state.report);
                    *slot = None;
                } else {
                    lanes[g].store(l, &mut s.cursor, false);
                    let b = (lanes[g].cell[l] as u32) & !BOUNDARY_BIT;
                    if frame.is_listed(b) {
                        s.cursor.state.consumed.push(b);
                    }
                    s.cursor.path = None;
                }
            }
        }
    }
}

/// Eight 64-bit words `base[index[l] + offset]`, by scalar loads (a vector gather is slower here).
#[inline(always)]
unsafe fn gather_epi64(base: *const i64, index: __m512i, offset: usize) -> __m512i {
    let mut at = [0u64; LANES];
    _mm512_storeu_epi64(at.as_mut_ptr() as *mut i64, index);
    let v = at.map(|i| *base.add(i as usize + offset));
    _mm512_set_epi64(v[7], v[6], v[5], v[4], v[3], v[2], v[1], v[0])
}

/// Eight doubles `base[index[l] + offset]`, as [`gather_epi64`].
#[inline(always)]
unsafe fn gather_pd(base: *const f64, index: __m512i, offset: usize) -> __m512d {
    let mut at = [0u64; LANES];
    _mm512_storeu_epi64(at.as_mut_ptr() as *mut i64, index);
    let v = at.map(|i| *base.add(i as usize + offset));
    _mm512_set_pd(v[7], v[6], v[5], v[4], v[3], v[2], v[1], v[0])
}

/// One step of the lanes in `active`; returns the lanes it took and, of those, the ones that left the mesh.
/// A lane taken has its segment in `out`, its step counted, and its face moved to the exit face; then it
/// is in the next cell, or, leaving the mesh, has `BOUNDARY_BIT | boundary face` as its cell. A lane not
/// taken is left as it was.
///
/// # Safety
/// The CPU must have AVX-512 F and DQ; `tets`, `points`, `values` and `neighbors` must be the mesh's
/// tetrahedra, the frame's view points, the point scalars and the topology's neighbours, and every active
/// lane's cell and face ids valid in them.
#[target_feature(enable = "avx512f,avx512dq")]
#[allow(clippy::too_many_arguments)]
unsafe fn step<R: LaneRay>(
    s: &mut Lanes,
    active: __mmask8,
    tets: *const i64,
    points: *const f64,
    values: *const f64,
    neighbors: *const u32,
    limit: u64,
    out: &mut Batch,
) -> (__mmask8, __mmask8) {
    macro_rules! ld {
        ($a:expr) => {
            _mm512_load_pd($a.as_ptr())
        };
    }
    macro_rules! ldi {
        ($a:expr) => {
            _mm512_load_epi64($a.as_ptr() as *const i64)
        };
    }
    let zero = _mm512_setzero_pd();
    // Inactive lanes read element 0 (every array the step reads is non-empty when a lane is active).
    let cell = _mm512_maskz_mov_epi64(active, ldi!(s.cell));
    // The tetrahedron as two 64-bit words: vertices (0, 1) and (2, 3).
    let c2 = _mm512_slli_epi64::<1>(cell);
    let t01 = gather_epi64(tets, c2, 0);
    let t23 = gather_epi64(tets, c2, 1);
    let low = _mm512_set1_epi64(0xffff_ffff);
    let t1 = _mm512_srli_epi64::<32>(t01);
    let t2 = _mm512_and_si512(t23, low);
    let t3 = _mm512_srli_epi64::<32>(t23);
    let ids = [ldi!(s.ids[0]), ldi!(s.ids[1]), ldi!(s.ids[2])];
    // The apex: what is left of xoring the cell's four ids and the face's three.
    let x = _mm512_xor_si512(t01, t23);
    let x = _mm512_and_si512(_mm512_xor_si512(x, _mm512_srli_epi64::<32>(x)), low);
    let apex = _mm512_xor_si512(_mm512_xor_si512(x, ids[0]), _mm512_xor_si512(ids[1], ids[2]));
    let apex = _mm512_maskz_mov_epi64(active, apex);
    let apex3 = _mm512_add_epi64(apex, _mm512_slli_epi64::<1>(apex));
    let ax = gather_pd(points, apex3, 0);
    let ay = gather_pd(points, apex3, 1);
    let az = gather_pd(points, apex3, 2);
    let a_scalar = gather_pd(values, apex, 0);
    let (rx, ry) = (ld!(s.rx), ld!(s.ry));
    let px = [ld!(s.px[0]), ld!(s.px[1]), ld!(s.px[2])];
    let py = [ld!(s.py[0]), ld!(s.py[1]), ld!(s.py[2])];
    let pz = [ld!(s.pz[0]), ld!(s.pz[1]), ld!(s.pz[2])];
    let (a, certified): ([__m512d; 3], __mmask8) = if R::ORTHO {
        // `OrthoRay::fan_sides`: the apex's translation shared by the three edges, each side bounded by
        // its own products (`ORIENT2D_BOUND`), in the same operations and order.
        let (dx, dy) = (_mm512_sub_pd(ax, rx), _mm512_sub_pd(ay, ry));
        let bound = _mm512_set1_pd(ORIENT2D_BOUND);
        let mut certified = 0xff;
        let a = std::array::from_fn(|k| {
            let l = _mm512_mul_pd(dx, _mm512_sub_pd(py[k], ry));
            let r = _mm512_mul_pd(dy, _mm512_sub_pd(px[k], rx));
            let det = _mm512_sub_pd(l, r);
            let limit = _mm512_mul_pd(bound, _mm512_add_pd(_mm512_abs_pd(l), _mm512_abs_pd(r)));
            certified &= _mm512_cmp_pd_mask::<_CMP_GT_OQ>(_mm512_abs_pd(det), limit);
            det
        });
        (a, certified)
    } else {
        // `PerspectiveRay::fan_sides`: m = d × apex, then m · v[k].
        let m0 = _mm512_sub_pd(_mm512_mul_pd(ry, az), ay);
        let m1 = _mm512_sub_pd(ax, _mm512_mul_pd(rx, az));
        let m2 = _mm512_sub_pd(_mm512_mul_pd(rx, ay), _mm512_mul_pd(ry, ax));
        let a: [__m512d; 3] = std::array::from_fn(|k| {
            _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(m0, px[k]), _mm512_mul_pd(m1, py[k])), _mm512_mul_pd(m2, pz[k]))
        });
        let bound = ld!(s.bound);
        let certified = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(_mm512_abs_pd(a[0]), bound)
            & _mm512_cmp_pd_mask::<_CMP_GT_OQ>(_mm512_abs_pd(a[1]), bound)
            & _mm512_cmp_pd_mask::<_CMP_GT_OQ>(_mm512_abs_pd(a[2]), bound);
        (a, certified)
    };
    // "Same sign as the entry face" bits; the exit is the one k with bit k set and bit k + 1 clear.
    let side = [ld!(s.side[0]), ld!(s.side[1]), ld!(s.side[2])];
    let positive = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(side[0], zero);
    let same = a.map(|a| !(_mm512_cmp_pd_mask::<_CMP_GT_OQ>(a, zero) ^ positive));
    let k0 = same[0] & !same[1];
    let k1 = same[1] & !same[2];
    let k2 = same[2] & !same[0];
    let found = k0 | k1 | k2;
    // Exit k replaces slot PREV[k] by the apex (slot 2 for k = 0, 0 for 1, 1 for 2), whose sides become
    // a[k] (apex -> v[k]) and, on the slot before it, -a[k + 1] (v[k + 1] -> apex).
    let neg = |v: __m512d| _mm512_xor_pd(v, _mm512_set1_pd(-0.0));
    let new_side = [
        _mm512_mask_blend_pd(k1, _mm512_mask_blend_pd(k2, side[0], neg(a[0])), a[1]),
        _mm512_mask_blend_pd(k0, _mm512_mask_blend_pd(k2, side[1], a[2]), neg(a[1])),
        _mm512_mask_blend_pd(k0, _mm512_mask_blend_pd(k1, side[2], neg(a[2])), a[0]),
    ];
    let replaced = [k1, k2, k0];
    let left_out = _mm512_mask_blend_epi64(k0, _mm512_mask_blend_epi64(k1, ids[1], ids[0]), ids[2]);
    let local = _mm512_mask_blend_epi64(
        _mm512_cmpeq_epi64_mask(t3, left_out),
        _mm512_mask_blend_epi64(
            _mm512_cmpeq_epi64_mask(t2, left_out),
            _mm512_maskz_mov_epi64(_mm512_cmpeq_epi64_mask(t1, left_out), _mm512_set1_epi64(1)),
            _mm512_set1_epi64(2),
        ),
        _mm512_set1_epi64(3),
    );
    let new_pz: [__m512d; 3] = std::array::from_fn(|k| _mm512_mask_blend_pd(replaced[k], pz[k], az));
    let sc = [ld!(s.sc[0]), ld!(s.sc[1]), ld!(s.sc[2])];
    let new_sc: [__m512d; 3] = std::array::from_fn(|k| _mm512_mask_blend_pd(replaced[k], sc[k], a_scalar));
    // `barycentric` of the exit face's sides, then its depth and scalar as `Walker::exit_point`.
    let sum = _mm512_add_pd(_mm512_add_pd(new_side[0], new_side[1]), new_side[2]);
    let abs_sum = _mm512_abs_pd(sum);
    let crossing = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(abs_sum, zero)
        & _mm512_cmp_pd_mask::<_CMP_LT_OQ>(abs_sum, _mm512_set1_pd(f64::INFINITY));
    let w = [_mm512_div_pd(new_side[1], sum), _mm512_div_pd(new_side[2], sum), _mm512_div_pd(new_side[0], sum)];
    let dot = |v: [__m512d; 3]| {
        _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(w[0], v[0]), _mm512_mul_pd(w[1], v[1])), _mm512_mul_pd(w[2], v[2]))
    };
    let z = dot(new_pz);
    let s_out = dot(new_sc);
    let steps = _mm512_add_epi64(ldi!(s.path_steps), _mm512_set1_epi64(1));
    let in_limit = _mm512_cmple_epu64_mask(steps, _mm512_set1_epi64(limit as i64));
    let taken = active & certified & found & crossing & in_limit;
    // The topology's word across the exit face.
    let slot = _mm512_add_epi64(_mm512_slli_epi64::<2>(cell), local);
    let slot = _mm512_maskz_mov_epi64(taken, slot);
    let mut at = [0u64; LANES];
    _mm512_storeu_epi64(at.as_mut_ptr() as *mut i64, slot);
    let n = at.map(|i| *neighbors.add(i as usize) as i64);
    let next = _mm512_set_epi64(n[7], n[6], n[5], n[4], n[3], n[2], n[1], n[0]);
    let boundary = taken & _mm512_test_epi64_mask(next, _mm512_set1_epi64(BOUNDARY_BIT as i64));
    // The segment; as `Walker::exit_point`, distances never run backwards.
    let t_in = ld!(s.t_in);
    let t_out = _mm512_max_pd(_mm512_mul_pd(z, ld!(s.length)), t_in);
    let s_in = ld!(s.s_in);
    _mm512_store_pd(out.t_in.as_mut_ptr(), t_in);
    _mm512_store_pd(out.t_out.as_mut_ptr(), t_out);
    _mm512_store_pd(out.s_in.as_mut_ptr(), s_in);
    _mm512_store_pd(out.s_out.as_mut_ptr(), s_out);
    _mm512_store_epi64(out.cell.as_mut_ptr() as *mut i64, cell);
    // Into the next cell (or onto the boundary face, for the caller).
    // (Masked stores rather than blends: the untaken lanes' memory already holds their values.)
    _mm512_mask_store_epi64(s.cell.as_mut_ptr() as *mut i64, taken, next);
    _mm512_mask_store_pd(s.t_in.as_mut_ptr(), taken, t_out);
    _mm512_mask_store_pd(s.s_in.as_mut_ptr(), taken, s_out);
    // Commit the taken lanes.
    for k in 0..3 {
        let r = replaced[k] & taken;
        _mm512_mask_store_epi64(s.ids[k].as_mut_ptr() as *mut i64, r, apex);
        _mm512_mask_store_pd(s.px[k].as_mut_ptr(), r, ax);
        _mm512_mask_store_pd(s.py[k].as_mut_ptr(), r, ay);
        _mm512_mask_store_pd(s.pz[k].as_mut_ptr(), r, az);
        _mm512_mask_store_pd(s.sc[k].as_mut_ptr(), r, a_scalar);
        _mm512_mask_store_pd(s.side[k].as_mut_ptr(), taken, new_side[k]);
    }
    _mm512_mask_store_epi64(s.path_steps.as_mut_ptr() as *mut i64, taken, steps);
    (taken, boundary)
}
