// One invocation per pixel: the ray's walk through the mesh from its entry list (Prep II, the CPU's),
// with every edge side certified in f32 (see lib.rs, "Certificate"). A side whose sign the bound cannot
// settle ends the ray as `FALLBACK`, for the exact CPU engine. Maximum intensity projection: the largest
// scalar met (at the entry and at each exit point). The exact integrator: each segment cut at the transfer
// function's breakpoints into pieces where colour and extinction are linear, each piece integrated by the
// 8-point Gauss-Legendre rule on sub-pieces of optical depth at most 1, composited front to back.

struct Params {
    width: u32,
    height: u32,
    perspective: u32,
    max_steps: u32,
    // The scalar mapping u = (s - lo) * inv_width, and 1 / the unit distance.
    lo: f32,
    inv_width: f32,
    inv_unit: f32,
    // 0: maximum intensity projection; 1: the exact emission-absorption integral.
    exact: u32,
    breakpoints: u32,
    // 1: the field is cell data (`cell_values`), constant in each cell; 0: point data (`points[i].w`).
    cell_data: u32,
    _pad1: u32,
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
// View-space point and its scalar.
@group(0) @binding(1) var<storage, read> points: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> tets: array<vec4<u32>>;
// Per cell and local face: the neighbour cell, or BOUNDARY | the boundary face's index.
@group(0) @binding(3) var<storage, read> across: array<vec4<u32>>;
// Per boundary face: cell << 2 | local face.
@group(0) @binding(4) var<storage, read> boundary: array<u32>;
@group(0) @binding(5) var<storage, read> entry_offsets: array<u32>;
@group(0) @binding(6) var<storage, read> entries: array<u32>;
// Per pixel: the ray's x, y (view plane) as f32 pairs: x hi, y hi, x lo, y lo.
@group(0) @binding(7) var<storage, read> rays: array<vec4<f32>>;
// Per pixel: status, cell steps, hash of the cell sequence, the largest scalar's bits.
@group(0) @binding(8) var<storage, read_write> result: array<vec4<u32>>;
// The low parts of the view-space points (x, y, z, 0): point = hi + lo.
@group(0) @binding(9) var<storage, read> points_lo: array<vec4<f32>>;
// The transfer function: its breakpoints (u, ascending) and the intervals between them (one more).
@group(0) @binding(10) var<storage, read> breakpoints: array<f32>;
@group(0) @binding(11) var<storage, read> intervals: array<Interval>;
// Per pixel, the exact integrator's premultiplied RGBA.
@group(0) @binding(12) var<storage, read_write> light_out: array<vec4<f32>>;
// Per cell, its value (cell data).
@group(0) @binding(13) var<storage, read> cell_values: array<f32>;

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

// View depth of point i relative to point r, from both parts of each (small for nearby points).
fn depth_from(i: u32, r: u32) -> f32 {
    return (points[i].z - points[r].z) + (points_lo[i].z - points_lo[r].z);
}

const BOUNDARY: u32 = 0x80000000u;
const DONE: u32 = 0u;
const EMPTY: u32 = 1u;
const FALLBACK: u32 = 2u;
const MAX_CONSUMED: u32 = 16u;
// 2^-24: the unit roundoff of f32.
const U: f32 = 5.9604645e-8;

var<private> ray: vec4<f32>;

// The certified sign (+1, -1) of the side of the ray with respect to the directed edge from point i to
// point j, with its value, or sign 0 when the bound cannot settle it. Points (and the rays' x, y) come as
// f32 pairs hi + lo that hold their f64 values to about 2^-48: the edge e = b - a is formed from both
// parts, so that a small cell far from the eye keeps its shape, and the side is d · (a × e) (perspective,
// equal to d · (a × b)) or the 2D cross product of a - r and b - r (orthographic). The bound covers the
// rounding of the arithmetic, with or without contraction into FMA, of the inputs, and flushed denormals.
fn side_sign(i: u32, j: u32) -> vec2<f32> {
    let ah = points[i].xyz;
    let al = points_lo[i].xyz;
    let bh = points[j].xyz;
    let bl = points_lo[j].xyz;
    var det: f32;
    var bound: f32;
    if params.perspective != 0u {
        let e = (bh - ah) + (bl - al);
        let cx = ah.y * e.z - ah.z * e.y;
        let cy = ah.z * e.x - ah.x * e.z;
        let cz = ah.x * e.y - ah.y * e.x;
        det = ray.x * cx + ray.y * cy + cz;
        let magnitude = abs(ray.x) * (abs(ah.y * e.z) + abs(ah.z * e.y)) + abs(ray.y) * (abs(ah.z * e.x) + abs(ah.x * e.z))
            + abs(ah.x * e.y) + abs(ah.y * e.x);
        // |d| |a| times the error of e: its rounding, and the pairs' own.
        let reach = (abs(ray.x) + abs(ray.y) + 1.0) * (abs(ah.x) + abs(ah.y) + abs(ah.z));
        let e_error = 2.0 * U * (abs(e.x) + abs(e.y) + abs(e.z))
            + 4.0 * U * U * (abs(ah.x) + abs(ah.y) + abs(ah.z) + abs(bh.x) + abs(bh.y) + abs(bh.z));
        bound = 16.0 * U * magnitude + 2.0 * reach * e_error + 1e-30;
    } else {
        let ax = (ah.x - ray.x) + (al.x - ray.z);
        let ay = (ah.y - ray.y) + (al.y - ray.w);
        let bx = (bh.x - ray.x) + (bl.x - ray.z);
        let by = (bh.y - ray.y) + (bl.y - ray.w);
        det = ax * by - ay * bx;
        let magnitude = abs(ax * by) + abs(ay * bx);
        let far = 4.0 * U * U * (abs(ah.x) + abs(ah.y) + abs(bh.x) + abs(bh.y) + 2.0 * (abs(ray.x) + abs(ray.y)));
        let error = 2.0 * U * (abs(ax) + abs(ay) + abs(bx) + abs(by)) + far;
        bound = 16.0 * U * magnitude + 2.0 * (abs(ax) + abs(ay) + abs(bx) + abs(by)) * error + 1e-30;
    }
    var sign = 0.0;
    if det > bound {
        sign = 1.0;
    } else if det < -bound {
        sign = -1.0;
    }
    return vec2<f32>(det, sign);
}

// The side of the edge between points i and j, evaluated in the order of their ids (canonical, as the
// CPU's edge_side) and negated back.
fn edge(i: u32, j: u32) -> vec2<f32> {
    if i < j {
        return side_sign(i, j);
    }
    let s = side_sign(j, i);
    return -s;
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

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let pixel = gid.x;
    if pixel >= params.width * params.height {
        return;
    }
    ray = rays[pixel];
    color = vec3<f32>(0.0);
    opacity = 0.0;
    var length = 1.0;
    if params.perspective != 0u {
        length = sqrt(ray.x * ray.x + ray.y * ray.y + 1.0);
    }
    var status = EMPTY;
    var steps = 0u;
    var hash = 0u;
    var largest = -3.4028235e38;
    var consumed: array<u32, 16>;
    var n_consumed = 0u;
    let first = entry_offsets[pixel];
    let last = entry_offsets[pixel + 1u];
    for (var e = first; e < last; e++) {
        if status == FALLBACK {
            break;
        }
        let bf = entries[e];
        var skip = false;
        for (var c = 0u; c < n_consumed; c++) {
            if consumed[c] == bf {
                skip = true;
            }
        }
        if skip {
            continue;
        }
        var cell = boundary[bf] >> 2u;
        let entry_local = boundary[bf] & 3u;
        var tet = tets[cell];
        var ids = array<u32, 3>(
            vertex(tet, face_local(entry_local, 0u)),
            vertex(tet, face_local(entry_local, 1u)),
            vertex(tet, face_local(entry_local, 2u)),
        );
        var sides = array<vec2<f32>, 3>(edge(ids[0], ids[1]), edge(ids[1], ids[2]), edge(ids[2], ids[0]));
        if sides[0].y == 0.0 || sides[0].y != sides[1].y || sides[1].y != sides[2].y {
            status = FALLBACK;
            break;
        }
        // The scalar where the ray enters: barycentric weights are the sides of the opposite edges.
        let total = sides[0].x + sides[1].x + sides[2].x;
        var w_in = array<f32, 3>(sides[1].x / total, sides[2].x / total, sides[0].x / total);
        var s_in = w_in[0] * points[ids[0]].w + w_in[1] * points[ids[1]].w + w_in[2] * points[ids[2]].w;
        if params.cell_data != 0u {
            s_in = cell_values[cell];
        }
        largest = max(largest, s_in);
        status = DONE;
        var left = false;
        for (var step = 0u; step < params.max_steps; step++) {
            steps += 1u;
            hash = hash * 31u + cell + 1u;
            let apex = tet.x ^ tet.y ^ tet.z ^ tet.w ^ ids[0] ^ ids[1] ^ ids[2];
            let a = array<vec2<f32>, 3>(edge(apex, ids[0]), edge(apex, ids[1]), edge(apex, ids[2]));
            if a[0].y == 0.0 || a[1].y == 0.0 || a[2].y == 0.0 {
                status = FALLBACK;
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
                status = FALLBACK;
                break;
            }
            let n = (k + 1u) % 3u;
            // The exit face (apex, v[k], v[k+1]) with sides apex -> v[k], v[k] -> v[k+1], v[k+1] -> apex.
            let s01 = a[k].x;
            let s12 = sides[k].x;
            let s20 = -a[n].x;
            let sum = s01 + s12 + s20;
            let w_out = vec3<f32>(s12 / sum, s20 / sum, s01 / sum);
            var s_out = w_out.x * points[apex].w + w_out.y * points[ids[k]].w + w_out.z * points[ids[n]].w;
            if params.cell_data != 0u {
                s_out = s_in;
            }
            largest = max(largest, s_out);
            if params.exact != 0u {
                // The segment's length from depths relative to one of the entry face's points, so that a
                // small cell far from the eye keeps its length.
                let r = ids[0];
                let z_in = w_in[0] * depth_from(ids[0], r) + w_in[1] * depth_from(ids[1], r) + w_in[2] * depth_from(ids[2], r);
                let z_out = w_out.x * depth_from(apex, r) + w_out.y * depth_from(ids[k], r) + w_out.z * depth_from(ids[n], r);
                add_segment(max(z_out - z_in, 0.0) * length, s_in, s_out);
            }
            s_in = s_out;
            // The slot m = k - 1 (mod 3) takes the apex, as the CPU's exit_face does.
            let m = (k + 2u) % 3u;
            let left_out = ids[m];
            // The exit face's weights in its slots (m, m + 1, m + 2) = (apex, v[k], v[k+1]).
            w_in[m] = w_out.x;
            w_in[(m + 1u) % 3u] = w_out.y;
            w_in[(m + 2u) % 3u] = w_out.z;
            ids[m] = apex;
            sides[m] = a[k];
            sides[(m + 2u) % 3u] = -a[n];
            var local = 0u;
            if tet.y == left_out { local = 1u; }
            if tet.z == left_out { local = 2u; }
            if tet.w == left_out { local = 3u; }
            let next = across[cell][local];
            if (next & BOUNDARY) != 0u {
                if n_consumed == MAX_CONSUMED {
                    status = FALLBACK;
                } else {
                    consumed[n_consumed] = next & ~BOUNDARY;
                    n_consumed += 1u;
                }
                left = true;
                break;
            }
            cell = next;
            tet = tets[cell];
            if params.cell_data != 0u {
                s_in = cell_values[cell];
            }
        }
        if !left && status != FALLBACK {
            // Past the step budget: longer than the mesh, which a correct walk never is.
            status = FALLBACK;
        }
    }
    result[pixel] = vec4<u32>(status, steps, hash, bitcast<u32>(largest));
    light_out[pixel] = vec4<f32>(color, opacity);
}
