// The walk of one pixel's ray per invocation, from its entry list (Prep II, the CPU's), every edge side
// certified in f32 (see lib.rs, "Certificate"), resumable: a dispatch takes at most `budget` cell steps
// per ray and leaves the rest of the ray in `state` for the next round. A side whose sign the bound
// cannot settle ends the ray as FALLBACK, for the exact CPU engine. Maximum intensity projection: the
// largest scalar met (at the entry and at each exit point). The exact integrator: each segment cut at the
// transfer function's breakpoints into pieces where colour and extinction are linear, each piece
// integrated by the 8-point Gauss-Legendre rule on sub-pieces of optical depth at most 1, front to back.

struct Params {
    width: u32,
    height: u32,
    perspective: u32,
    // Cell steps of one ray beyond which it is handed back (a correct walk never takes more).
    max_steps: u32,
    // The scalar mapping u = (s - lo) * inv_width, and 1 / the unit distance.
    lo: f32,
    inv_width: f32,
    inv_unit: f32,
    // 0: maximum intensity projection; 1: the exact emission-absorption integral.
    exact: u32,
    breakpoints: u32,
    // 1: the field is cell data (`cell_values`), constant in each cell; 0: point data.
    cell_data: u32,
    // log2 of the vec4s in each part of the cell and point records (the parts are bindings 1-4, 5-8).
    cell_shift: u32,
    point_shift: u32,
    // This dispatch: the chunk's `chunk_len` rays (one per slot of `pixels`, `out` and `state`), round
    // `round` of them, at most `budget` cell steps each.
    // 1: clipping planes, each ray keeping the distances `keep` (its record's third vec4).
    clip: u32,
    chunk_len: u32,
    budget: u32,
    round: u32,
    // A perspective eye strictly inside one cell: that cell (NONE otherwise), the field's value at the
    // eye, and per local face the exact side of its plane the eye is on (2 bits each: 1 +, 2 -, 0 in it).
    eye_cell: u32,
    eye_scalar: f32,
    eye_planes: u32,
    _pad2: u32,
}

// One interval of the transfer function: (u at its start, its width, opacity at both ends), and the
// colours at both ends. Values are linear in u inside it and constant beyond its ends.
struct Interval {
    ends: vec4<f32>,
    rgb0: vec4<f32>,
    rgb1: vec4<f32>,
}

@group(0) @binding(0) var<uniform> params: Params;
// Per cell, two vec4s: its four vertex ids, and across each local face the neighbour cell or
// BOUNDARY | the boundary face's index. Split into parts of 2^cell_shift vec4s (one storage binding
// each), so that a mesh larger than one binding still goes up.
@group(0) @binding(1) var<storage, read> cells0: array<vec4<u32>>;
@group(0) @binding(2) var<storage, read> cells1: array<vec4<u32>>;
@group(0) @binding(3) var<storage, read> cells2: array<vec4<u32>>;
@group(0) @binding(4) var<storage, read> cells3: array<vec4<u32>>;
// Per point, two vec4s of its view-space position (see `project`): (x hi, y hi, z1, z2) and
// (x lo, y lo, z lo, scalar). In parts of 2^point_shift vec4s.
@group(0) @binding(5) var<storage, read> points0: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read> points1: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read> points2: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read> points3: array<vec4<f32>>;
// Per cell, its value (cell data).
@group(0) @binding(9) var<storage, read> cell_values: array<f32>;
// Per boundary face: cell << 2 | local face.
@group(0) @binding(10) var<storage, read> boundary: array<u32>;
// Per ray of the chunk, three vec4s: its x in three pieces and the index of its first entry in `entries`
// (bits), its y in three pieces and the end of its entries (bits), and the distances it keeps after
// clipping (lo, hi, 0, 0).
@group(0) @binding(11) var<storage, read> pixels: array<vec4<f32>>;
// The chunk's entry lists, one after the other: boundary faces in order of depth.
@group(0) @binding(12) var<storage, read> entries: array<u32>;
// The transfer function: its breakpoints (u, ascending) and the intervals between them (one more).
@group(0) @binding(13) var<storage, read> breakpoints: array<f32>;
@group(0) @binding(14) var<storage, read> intervals: array<Interval>;
// Per ray of the chunk, two vec4s: (status, cell steps, hash of the cell sequence, the largest scalar's bits), and
// the exact integrator's premultiplied RGBA (bits).
@group(0) @binding(16) var<storage, read_write> out: array<vec4<u32>>;
// Per ray of the chunk, STATE_WORDS / 4 vec4s: where an unfinished ray stands (see `save`).
@group(0) @binding(17) var<storage, read_write> state: array<vec4<u32>>;
// The rays of this dispatch left unfinished.
@group(0) @binding(18) var<storage, read_write> pending: array<atomic<u32>>;

const BOUNDARY: u32 = 0x80000000u;
const NONE: u32 = 0xffffffffu;
const DONE: u32 = 0u;
const EMPTY: u32 = 1u;
const FALLBACK: u32 = 2u;
const MAX_CONSUMED: u32 = 16u;
// vec4s of state per ray: 24 words of the walk, 16 consumed boundary faces.
const STATE_VEC4S: u32 = 10u;
// 2^-24: the unit roundoff of f32.
const U: f32 = 5.9604645e-8;
// Absolute error allowances for flushed denormals: per projected coordinate, per side.
const TINY_COORD: f32 = 1e-36;
const TINY_SIDE: f32 = 1e-30;

fn cell_vec4(i: u32) -> vec4<u32> {
    let j = i & ((1u << params.cell_shift) - 1u);
    switch i >> params.cell_shift {
        case 0u: { return cells0[j]; }
        case 1u: { return cells1[j]; }
        case 2u: { return cells2[j]; }
        default: { return cells3[j]; }
    }
}

fn point_vec4(i: u32) -> vec4<f32> {
    let j = i & ((1u << params.point_shift) - 1u);
    switch i >> params.point_shift {
        case 0u: { return points0[j]; }
        case 1u: { return points1[j]; }
        case 2u: { return points2[j]; }
        default: { return points3[j]; }
    }
}

fn tet_of(cell: u32) -> vec4<u32> {
    return cell_vec4(2u * cell);
}

fn across_of(cell: u32) -> vec4<u32> {
    return cell_vec4(2u * cell + 1u);
}

// The ray, in pieces: x = rx.x + rx.y + rx.z, the same for y. rx.x and rx.y have at most 12 significant
// bits each (so their products with a point's z1, z2 are exact in f32), rx.z is an f32.
var<private> rx: vec3<f32>;
var<private> ry: vec3<f32>;

// One coordinate of a point's projection along the ray, with a bound on its error: perspective,
// h + l - z r (the point's offset from the ray at its own depth, z = z1 + z2 + zl); orthographic,
// h + l - r. The products z_i r_j of the 12-bit pieces are exact, so the large cancellation of a point
// near the ray far from the eye costs nothing, whether or not the driver contracts into FMA; each sum
// rounds by at most u of itself, and the inputs' pieces are within 4 u^2 of the f64 values.
fn project_coord(h: f32, l: f32, z1: f32, z2: f32, zl: f32, r: vec3<f32>) -> vec2<f32> {
    var s: f32;
    var e: f32;
    var input: f32;
    if params.perspective != 0u {
        s = h - z1 * r.x;
        e = abs(s);
        s = s - z1 * r.y;
        e += abs(s);
        s = s - z2 * r.x;
        e += abs(s);
        s = s + l;
        e += abs(s);
        s = s - z2 * r.y;
        e += abs(s);
        let zh = z1 + z2;
        let rh = r.x + r.y;
        let t1 = zh * r.z;
        let t2 = zl * rh;
        s = s - t1;
        e += abs(s);
        s = s - t2;
        e += abs(s);
        // The rounded products, the dropped zl * r.z, and the inputs' own error.
        input = U * (abs(t1) + abs(t2)) + abs(zl * r.z) + 16.0 * U * U * (abs(h) + abs(zh * rh));
    } else {
        s = h - r.x;
        e = abs(s);
        s = s - r.y;
        e += abs(s);
        s = s + l;
        e += abs(s);
        s = s - r.z;
        e += abs(s);
        input = 16.0 * U * U * (abs(h) + abs(r.x + r.y));
    }
    return vec2<f32>(s, 2.0 * U * e + 1.001 * input + TINY_COORD);
}

// Point i projected along the ray: (x, y, the error bound of each).
fn project(i: u32) -> vec3<f32> {
    return vertex_at(i).p;
}

// What the walk needs of a vertex, from one read of its two records: its projection along the ray
// (x, y, the error bound of each), its depth as a pair (hi, lo; z1 + z2 is exact in f32), its scalar.
struct Vertex {
    p: vec3<f32>,
    z: vec2<f32>,
    s: f32,
}

fn vertex_at(i: u32) -> Vertex {
    let a = point_vec4(2u * i);
    let b = point_vec4(2u * i + 1u);
    let x = project_coord(a.x, b.x, a.z, a.w, b.z, rx);
    let y = project_coord(a.y, b.y, a.z, a.w, b.z, ry);
    return Vertex(vec3<f32>(x.x, y.x, max(x.y, y.y)), vec2<f32>(a.z + a.w, b.z), b.w);
}

// The certified sign (+1, -1) of the side of the edge from projected point a to projected point b, with
// its value, or sign 0 when the bound cannot settle it. The side (det[a, b, d] in perspective,
// orient2d(a, b, ray) in orthographic views) is the 2D cross product of the projections; the bound covers
// its rounding, with or without FMA, and the projections' errors.
fn side_of(a: vec3<f32>, b: vec3<f32>) -> vec2<f32> {
    let l = a.x * b.y;
    let r = a.y * b.x;
    let det = l - r;
    let carried = a.z * (abs(b.x) + abs(b.y)) + b.z * (abs(a.x) + abs(a.y)) + 2.0 * a.z * b.z;
    let bound = 4.0 * U * (abs(l) + abs(r)) + 1.001 * carried + TINY_SIDE;
    var sign = 0.0;
    if det > bound {
        sign = 1.0;
    } else if det < -bound {
        sign = -1.0;
    }
    return vec2<f32>(det, sign);
}

// The side of the edge between points i and j (projected as pi, pj), evaluated in the order of their ids
// (canonical, as the CPU's edge_side) and negated back.
fn edge(i: u32, j: u32, pi: vec3<f32>, pj: vec3<f32>) -> vec2<f32> {
    if i < j {
        return side_of(pi, pj);
    }
    return -side_of(pj, pi);
}

var<private> color: vec3<f32>;
var<private> opacity: f32;

// Colour (rgb) and opacity (w) of interval k at u.
fn interval_at(k: u32, u: f32) -> vec4<f32> {
    let iv = intervals[k];
    if !(iv.ends.y > 0.0) {
        return vec4<f32>(iv.rgb0.xyz, iv.ends.z);
    }
    let w = clamp((u - iv.ends.x) / iv.ends.y, 0.0, 1.0);
    return vec4<f32>(mix(iv.rgb0.xyz, iv.rgb1.xyz, w), mix(iv.ends.z, iv.ends.w, w));
}

// Composites a piece of length `len` whose colour goes from c0 to c1 and extinction from k0 to k1
// (per unit length), behind what the ray holds: Gauss-Legendre on sub-pieces of optical depth at most 1.
fn add_piece(len: f32, k0: f32, k1: f32, c0: vec3<f32>, c1: vec3<f32>) {
    if !(len > 0.0) || (k0 <= 0.0 && k1 <= 0.0) {
        return;
    }
    var x = array<f32, 8>(0.019855072, 0.10166676, 0.2372338, 0.40828268, 0.5917173, 0.7627662, 0.89833325, 0.9801449);
    var wt = array<f32, 8>(0.050614268, 0.11119052, 0.15685332, 0.18134189, 0.18134189, 0.15685332, 0.11119052, 0.050614268);
    let depth = 0.5 * (k0 + k1) * len;
    let n = u32(clamp(ceil(depth), 1.0, 64.0));
    let step = len / f32(n);
    for (var j = 0u; j < n; j++) {
        if opacity > 0.9999999 {
            return;
        }
        let fa = f32(j) / f32(n);
        let fb = f32(j + 1u) / f32(n);
        let ka = mix(k0, k1, fa);
        let kb = mix(k0, k1, fb);
        let ca = mix(c0, c1, fa);
        let cb = mix(c0, c1, fb);
        let b0 = ka * step;
        let b1 = kb * step;
        let alpha = 0.5 * (b1 - b0);
        var w0 = 0.0;
        var w1 = 0.0;
        for (var i = 0u; i < 8u; i++) {
            let u = x[i];
            let e = wt[i] * (b0 + 2.0 * alpha * u) * exp(-(b0 * u + alpha * u * u));
            w0 += (1.0 - u) * e;
            w1 += u * e;
        }
        let t = exp(-0.5 * (b0 + b1));
        let keep = 1.0 - opacity;
        color += keep * (ca * w0 + cb * w1);
        opacity = 1.0 - keep * t;
    }
}

// A segment of length `len` from scalar s0 to s1: cut at the breakpoints, each piece composited.
fn add_segment(len: f32, s0: f32, s1: f32) {
    let u0 = (s0 - params.lo) * params.inv_width;
    let u1 = (s1 - params.lo) * params.inv_width;
    let lo = min(u0, u1);
    let hi = max(u0, u1);
    var first = 0u;
    while first < params.breakpoints && breakpoints[first] <= lo {
        first += 1u;
    }
    var last = first;
    while last < params.breakpoints && breakpoints[last] < hi {
        last += 1u;
    }
    let inner = last - first;
    let increasing = u1 >= u0;
    var ua = u0;
    var fa = 0.0;
    for (var k = 0u; k <= inner; k++) {
        var ub = u1;
        var fb = 1.0;
        if k < inner {
            var b = breakpoints[first + k];
            if !increasing {
                b = breakpoints[last - 1u - k];
            }
            ub = b;
            fb = clamp((b - u0) / (u1 - u0), fa, 1.0);
        }
        var interval = first + k;
        if !increasing {
            interval = last - k;
        }
        let a = interval_at(interval, ua);
        let z = interval_at(interval, ub);
        add_piece((fb - fa) * len, a.w * params.inv_unit, z.w * params.inv_unit, a.xyz, z.xyz);
        ua = ub;
        fa = fb;
    }
}

// The distances along the ray that clipping keeps (lo, hi; empty when lo > hi).
var<private> keep: vec2<f32>;

// A segment from distance t0, of length `len`, scalar s0 to s1: clipped to `keep` as the CPU's
// `RayShader::shade_segment` clips (the part kept, its scalars interpolated), then integrated, or its
// scalars kept by maximum intensity projection (without clipping, the walk keeps them at every face).
fn take_segment(t0: f32, len: f32, s0: f32, s1: f32) {
    var a = s0;
    var b = s1;
    var l = len;
    if params.clip != 0u {
        let t1 = t0 + len;
        if t0 < keep.x || t1 > keep.y {
            let c0 = max(t0, keep.x);
            let c1 = min(t1, keep.y);
            if c0 >= c1 {
                return;
            }
            if len > 0.0 {
                a = s0 + (c0 - t0) / len * (s1 - s0);
                b = s0 + (c1 - t0) / len * (s1 - s0);
            }
            l = c1 - c0;
        }
        walk.largest = max(walk.largest, max(a, b));
    }
    if params.exact != 0u {
        add_segment(l, a, b);
    }
}

// Depth of point i relative to point r, from both parts of each (small for nearby points).
fn depth_from(i: vec2<f32>, r: vec2<f32>) -> f32 {
    return (i.x - r.x) + (i.y - r.y);
}

fn face_local(face: u32, k: u32) -> u32 {
    // FACE_VERTICES of tetray::topology: [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]].
    var table = array<u32, 12>(1u, 2u, 3u, 0u, 3u, 2u, 0u, 1u, 3u, 0u, 2u, 1u);
    return table[face * 3u + k];
}

fn vertex(tet: vec4<u32>, local: u32) -> u32 {
    var v = array<u32, 4>(tet.x, tet.y, tet.z, tet.w);
    return v[local];
}

// Where a ray stands between rounds (the `state` words, in this order).
struct Walk {
    status: u32,
    finished: u32,
    // 1: inside cell `cell`, entered through the face `ids` with weights `w_in` and scalar `s_in`; 0:
    // between two runs of cells, at entry `e` of the list; 2: at the eye, in `params.eye_cell`.
    inside: u32,
    e: u32,
    cell: u32,
    ids: array<u32, 3>,
    steps: u32,
    hash: u32,
    largest: f32,
    n_consumed: u32,
    s_in: f32,
    w_in: array<f32, 3>,
    consumed: array<u32, 16>,
}

var<private> walk: Walk;

fn save(slot: u32) {
    let b = slot * STATE_VEC4S;
    state[b] = vec4<u32>(walk.status, walk.finished, walk.inside, walk.e);
    state[b + 1u] = vec4<u32>(walk.cell, walk.ids[0], walk.ids[1], walk.ids[2]);
    state[b + 2u] = vec4<u32>(walk.steps, walk.hash, bitcast<u32>(walk.largest), walk.n_consumed);
    state[b + 3u] = bitcast<vec4<u32>>(vec4<f32>(walk.s_in, walk.w_in[0], walk.w_in[1], walk.w_in[2]));
    state[b + 4u] = bitcast<vec4<u32>>(vec4<f32>(color, opacity));
    for (var k = 0u; k < 4u; k++) {
        state[b + 5u + k] = vec4<u32>(walk.consumed[4u * k], walk.consumed[4u * k + 1u], walk.consumed[4u * k + 2u], walk.consumed[4u * k + 3u]);
    }
}

fn load(slot: u32) {
    let b = slot * STATE_VEC4S;
    let s0 = state[b];
    let s1 = state[b + 1u];
    let s2 = state[b + 2u];
    let s3 = bitcast<vec4<f32>>(state[b + 3u]);
    let s4 = bitcast<vec4<f32>>(state[b + 4u]);
    walk.status = s0.x;
    walk.finished = s0.y;
    walk.inside = s0.z;
    walk.e = s0.w;
    walk.cell = s1.x;
    walk.ids = array<u32, 3>(s1.y, s1.z, s1.w);
    walk.steps = s2.x;
    walk.hash = s2.y;
    walk.largest = bitcast<f32>(s2.z);
    walk.n_consumed = s2.w;
    walk.s_in = s3.x;
    walk.w_in = array<f32, 3>(s3.y, s3.z, s3.w);
    color = s4.xyz;
    opacity = s4.w;
    for (var k = 0u; k < 4u; k++) {
        let c = state[b + 5u + k];
        walk.consumed[4u * k] = c.x;
        walk.consumed[4u * k + 1u] = c.y;
        walk.consumed[4u * k + 2u] = c.z;
        walk.consumed[4u * k + 3u] = c.w;
    }
}

// Ends the ray as FALLBACK.
fn give_up() {
    walk.status = FALLBACK;
    walk.finished = 1u;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let slot = gid.x;
    if slot >= params.chunk_len {
        return;
    }
    let r0 = pixels[3u * slot];
    let r1 = pixels[3u * slot + 1u];
    keep = pixels[3u * slot + 2u].xy;
    rx = r0.xyz;
    ry = r1.xyz;
    let last = bitcast<u32>(r1.w);
    if params.round == 0u {
        walk.status = EMPTY;
        walk.finished = 0u;
        walk.inside = select(0u, 2u, params.eye_cell != NONE);
        walk.e = bitcast<u32>(r0.w);
        walk.steps = 0u;
        walk.hash = 0u;
        walk.largest = -3.4028235e38;
        walk.n_consumed = 0u;
        color = vec3<f32>(0.0);
        opacity = 0.0;
    } else {
        load(slot);
        if walk.finished != 0u {
            return;
        }
    }
    var length = 1.0;
    if params.perspective != 0u {
        let x = rx.x + rx.y + rx.z;
        let y = ry.x + ry.y + ry.z;
        length = sqrt(x * x + y * y + 1.0);
    }
    // The entry face's vertices (projected, depth, scalar), and the sides of its edges (in winding
    // order, ids[0] -> ids[1], ids[1] -> ids[2], ids[2] -> ids[0]).
    var proj: array<vec3<f32>, 3>;
    var depth: array<vec2<f32>, 3>;
    var scalar: array<f32, 3>;
    var sides: array<vec2<f32>, 3>;
    var tet = vec4<u32>(0u);
    if walk.inside == 1u {
        tet = tet_of(walk.cell);
        for (var c = 0u; c < 3u; c++) {
            let v = vertex_at(walk.ids[c]);
            proj[c] = v.p;
            depth[c] = v.z;
            scalar[c] = v.s;
        }
        for (var c = 0u; c < 3u; c++) {
            let n = (c + 1u) % 3u;
            sides[c] = edge(walk.ids[c], walk.ids[n], proj[c], proj[n]);
        }
    }
    var budget = params.budget;
    loop {
        if walk.finished != 0u {
            break;
        }
        if walk.inside == 2u {
            // The eye's cell, as the CPU's `leave_eye`: the first face (in local order) that the ray
            // crosses ahead of the eye, its sides of one sign and the eye on that side of its plane.
            walk.inside = 0u;
            let cell = params.eye_cell;
            let eye_tet = tet_of(cell);
            var exit = 4u;
            for (var local = 0u; local < 4u && exit == 4u && walk.finished == 0u; local++) {
                let plane = (params.eye_planes >> (2u * local)) & 3u;
                if plane == 0u {
                    continue;
                }
                for (var c = 0u; c < 3u; c++) {
                    walk.ids[c] = vertex(eye_tet, face_local(local, c));
                    let v = vertex_at(walk.ids[c]);
                    proj[c] = v.p;
                    depth[c] = v.z;
                    scalar[c] = v.s;
                }
                var positive = false;
                var negative = false;
                var unsure = false;
                for (var c = 0u; c < 3u; c++) {
                    let n = (c + 1u) % 3u;
                    sides[c] = edge(walk.ids[c], walk.ids[n], proj[c], proj[n]);
                    positive = positive || sides[c].y > 0.0;
                    negative = negative || sides[c].y < 0.0;
                    unsure = unsure || sides[c].y == 0.0;
                }
                if positive && negative {
                    continue;
                }
                if unsure {
                    give_up();
                } else if positive == (plane == 1u) {
                    exit = local;
                }
            }
            if walk.finished != 0u {
                break;
            }
            if exit == 4u {
                continue;
            }
            walk.status = DONE;
            walk.steps += 1u;
            walk.hash = walk.hash * 31u + cell + 1u;
            let total = sides[0].x + sides[1].x + sides[2].x;
            walk.w_in = array<f32, 3>(sides[1].x / total, sides[2].x / total, sides[0].x / total);
            var s_out = walk.w_in[0] * scalar[0] + walk.w_in[1] * scalar[1] + walk.w_in[2] * scalar[2];
            if params.cell_data != 0u {
                s_out = params.eye_scalar;
            }
            if params.clip == 0u {
                walk.largest = max(walk.largest, max(params.eye_scalar, s_out));
            }
            if params.exact != 0u || params.clip != 0u {
                // From the eye (depth 0) to the crossing.
                let z_out = walk.w_in[0] * (depth[0].x + depth[0].y) + walk.w_in[1] * (depth[1].x + depth[1].y)
                    + walk.w_in[2] * (depth[2].x + depth[2].y);
                take_segment(0.0, max(z_out, 0.0) * length, params.eye_scalar, s_out);
            }
            let next = vertex(across_of(cell), exit);
            if (next & BOUNDARY) != 0u {
                walk.consumed[walk.n_consumed] = next & ~BOUNDARY;
                walk.n_consumed += 1u;
                continue;
            }
            walk.cell = next;
            tet = tet_of(next);
            walk.s_in = s_out;
            if params.cell_data != 0u {
                walk.s_in = cell_values[next];
            }
            walk.inside = 1u;
            continue;
        }
        if walk.inside == 0u {
            // The next listed entry face the ray has not already left through.
            var found = false;
            while walk.e < last && !found {
                let bf = entries[walk.e];
                walk.e += 1u;
                found = true;
                for (var c = 0u; c < walk.n_consumed; c++) {
                    if walk.consumed[c] == bf {
                        found = false;
                    }
                }
                if found {
                    walk.cell = boundary[bf] >> 2u;
                    let entry_local = boundary[bf] & 3u;
                    tet = tet_of(walk.cell);
                    for (var c = 0u; c < 3u; c++) {
                        walk.ids[c] = vertex(tet, face_local(entry_local, c));
                        let v = vertex_at(walk.ids[c]);
                        proj[c] = v.p;
                        depth[c] = v.z;
                        scalar[c] = v.s;
                    }
                }
            }
            if !found {
                walk.finished = 1u;
                break;
            }
            for (var c = 0u; c < 3u; c++) {
                let n = (c + 1u) % 3u;
                sides[c] = edge(walk.ids[c], walk.ids[n], proj[c], proj[n]);
            }
            if sides[0].y == 0.0 || sides[0].y != sides[1].y || sides[1].y != sides[2].y {
                give_up();
                break;
            }
            // The scalar where the ray enters: barycentric weights are the sides of the opposite edges.
            let total = sides[0].x + sides[1].x + sides[2].x;
            walk.w_in = array<f32, 3>(sides[1].x / total, sides[2].x / total, sides[0].x / total);
            walk.s_in = walk.w_in[0] * scalar[0] + walk.w_in[1] * scalar[1] + walk.w_in[2] * scalar[2];
            if params.cell_data != 0u {
                walk.s_in = cell_values[walk.cell];
            }
            if params.clip == 0u {
                walk.largest = max(walk.largest, walk.s_in);
            }
            walk.status = DONE;
            walk.inside = 1u;
        }
        if budget == 0u {
            break;
        }
        budget -= 1u;
        walk.steps += 1u;
        if walk.steps > params.max_steps {
            // Longer than the mesh, which a correct walk never is.
            give_up();
            break;
        }
        walk.hash = walk.hash * 31u + walk.cell + 1u;
        let apex = tet.x ^ tet.y ^ tet.z ^ tet.w ^ walk.ids[0] ^ walk.ids[1] ^ walk.ids[2];
        let va = vertex_at(apex);
        let pa = va.p;
        let a = array<vec2<f32>, 3>(
            edge(apex, walk.ids[0], pa, proj[0]),
            edge(apex, walk.ids[1], pa, proj[1]),
            edge(apex, walk.ids[2], pa, proj[2]),
        );
        if a[0].y == 0.0 || a[1].y == 0.0 || a[2].y == 0.0 {
            give_up();
            break;
        }
        // Candidate k, the face (apex, v[k], v[k+1]), is crossed when apex -> v[k] has the sign of
        // v[k] -> v[k+1] and v[k+1] -> apex the same: exactly one is.
        var k = 3u;
        var crossings = 0u;
        for (var c = 0u; c < 3u; c++) {
            let n = (c + 1u) % 3u;
            if a[c].y == sides[c].y && -a[n].y == sides[c].y {
                k = c;
                crossings += 1u;
            }
        }
        if crossings != 1u {
            give_up();
            break;
        }
        let n = (k + 1u) % 3u;
        // The exit face (apex, v[k], v[k+1]) with sides apex -> v[k], v[k] -> v[k+1], v[k+1] -> apex.
        let s01 = a[k].x;
        let s12 = sides[k].x;
        let s20 = -a[n].x;
        let sum = s01 + s12 + s20;
        let w_out = vec3<f32>(s12 / sum, s20 / sum, s01 / sum);
        var s_out = w_out.x * va.s + w_out.y * scalar[k] + w_out.z * scalar[n];
        if params.cell_data != 0u {
            s_out = walk.s_in;
        }
        if params.clip == 0u {
            walk.largest = max(walk.largest, s_out);
        }
        let da = va.z;
        if params.exact != 0u || params.clip != 0u {
            // The segment's length from depths relative to one of the entry face's points, so that a
            // small cell far from the eye keeps its length; its start's distance for clipping.
            let r = depth[0];
            let z_in = walk.w_in[0] * depth_from(depth[0], r) + walk.w_in[1] * depth_from(depth[1], r)
                + walk.w_in[2] * depth_from(depth[2], r);
            let z_out = w_out.x * depth_from(da, r) + w_out.y * depth_from(depth[k], r) + w_out.z * depth_from(depth[n], r);
            let t_in = ((r.x + r.y) + z_in) * length;
            take_segment(t_in, max(z_out - z_in, 0.0) * length, walk.s_in, s_out);
        }
        walk.s_in = s_out;
        // The slot m = k - 1 (mod 3) takes the apex, as the CPU's exit_face does.
        let m = (k + 2u) % 3u;
        let left_out = walk.ids[m];
        // The exit face's weights in its slots (m, m + 1, m + 2) = (apex, v[k], v[k+1]).
        walk.w_in[m] = w_out.x;
        walk.w_in[(m + 1u) % 3u] = w_out.y;
        walk.w_in[(m + 2u) % 3u] = w_out.z;
        walk.ids[m] = apex;
        proj[m] = pa;
        depth[m] = da;
        scalar[m] = va.s;
        sides[m] = a[k];
        sides[(m + 2u) % 3u] = -a[n];
        var local = 0u;
        if tet.y == left_out { local = 1u; }
        if tet.z == left_out { local = 2u; }
        if tet.w == left_out { local = 3u; }
        let next = vertex(across_of(walk.cell), local);
        if (next & BOUNDARY) != 0u {
            if walk.n_consumed == MAX_CONSUMED {
                give_up();
                break;
            }
            walk.consumed[walk.n_consumed] = next & ~BOUNDARY;
            walk.n_consumed += 1u;
            walk.inside = 0u;
            continue;
        }
        walk.cell = next;
        tet = tet_of(walk.cell);
        if params.cell_data != 0u {
            walk.s_in = cell_values[walk.cell];
        }
    }
    if walk.finished != 0u {
        out[2u * slot] = vec4<u32>(walk.status, walk.steps, walk.hash, bitcast<u32>(walk.largest));
        out[2u * slot + 1u] = bitcast<vec4<u32>>(vec4<f32>(color, opacity));
        // So that a later round's `load` sees the ray finished.
        state[slot * STATE_VEC4S] = vec4<u32>(walk.status, 1u, 0u, 0u);
    } else {
        atomicAdd(&pending[0], 1u);
        save(slot);
    }
}

// The certificate alone, for the tests: per probe, a ray (x and y in three pieces, as in `pixels`) and
// an edge (i, j); out, the certified side (value, sign or 0).
@group(0) @binding(20) var<storage, read> probes: array<vec4<f32>>;
@group(0) @binding(21) var<storage, read_write> probed: array<vec2<f32>>;

@compute @workgroup_size(64)
fn probe(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if k >= arrayLength(&probed) {
        return;
    }
    let a = probes[2u * k];
    let b = probes[2u * k + 1u];
    rx = a.xyz;
    ry = vec3<f32>(a.w, b.x, b.y);
    let i = bitcast<u32>(b.z);
    let j = bitcast<u32>(b.w);
    probed[k] = edge(i, j, project(i), project(j));
}
