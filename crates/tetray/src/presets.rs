//! Colour maps and transfer-function files: the built-in perceptual colour maps, ParaView colour-map
//! preset import, and tetray's own JSON transfer functions.
//!
//! Everything here ends as [`ColorNode`]s and [`OpacityNode`]s, which the engine interpolates linearly in
//! RGB (and the exact integrator integrates exactly). Colour maps defined in another space are therefore
//! *sampled*: each interval between the source's nodes is split adaptively until linear RGB interpolation
//! between the samples stays within a stated bound of the source's own interpolation, and the samples are
//! then thinned again within the same budget, so that the integrator, which splits rays at every node,
//! gets as few nodes as the bound allows.
//!
//! # Built-in colour maps: [`colormap`], [`names`]
//! * `viridis`, `inferno`, `magma`, `plasma`: the maps of van der Walt, Smith and Firing for matplotlib
//!   (released CC0). The source is matplotlib 3.10.9, `lib/matplotlib/_cm_listed.py`, whose 256-entry
//!   tables are stored here in part: we keep the fewest entries (chosen by dynamic programming) such that
//!   linear RGB interpolation between them, with entry `i` at `u = i / 255`, is within
//!   [`BUILTIN_TOLERANCE`] = 1/512 (half an 8-bit step) of every one of the 256 entries, hence of the
//!   piecewise-linear map through all of them. The stored values are the table's, digit for digit.
//! * `cool-warm` (also `coolwarm`): Kenneth Moreland's diverging map (*Diverging Color Maps for Scientific
//!   Visualization*, ISVC 2009), from RGB (0.230, 0.299, 0.754) to (0.706, 0.016, 0.150) interpolated in
//!   his Msh space with a white midpoint. It is not stored: it is computed with the same `Diverging`
//!   interpolation as ParaView presets (below) and sampled within [`BUILTIN_TOLERANCE`] like the others.
//!   It reproduces Moreland's published 33-entry 8-bit table to within one step.
//!
//! # ParaView presets: [`parse_paraview`], [`Preset`]
//! A preset file (ParaView's *Export* of a colour map, or its own `ColorMaps.json`) holds one JSON object
//! or a list of them, with `Name`, `ColorSpace`, `RGBPoints` (`[x, r, g, b, ...]`), optionally `Points`
//! (opacity, `[x, y, midpoint, sharpness, ...]`), `NanColor` and `HSVWrap`; other keys are ignored.
//! Points are sorted by `x` as VTK sorts them; a repeated `x` is a step.
//! Positions `x` are mapped from the preset's own range (the first and last `RGBPoints` position, which
//! also maps the opacity points) to `u` in [0, 1], so a preset spans whatever scalar range it is used
//! with, as ParaView does when it applies a preset to data. Colours between points follow VTK's
//! `vtkColorTransferFunction` for each `ColorSpace`:
//! * `RGB`: linear in RGB (kept exactly, no sampling).
//! * `Lab`, `CIELAB`: linear in CIELAB, with VTK's sRGB and D65 white point (0.9505, 1, 1.089).
//!   `Lab/CIEDE2000` is read as `Lab` (an approximation: VTK follows a CIEDE2000 path there).
//! * `Diverging`: Moreland's interpolation in Msh (polar CIELAB): between two distinct saturated colours
//!   more than 0.33π apart in hue a white of magnitude max(M1, M2, 88) is put at the middle, and the hue of
//!   an unsaturated end is spun as in his paper (`vtkColorTransferFunctionAdjustHue`). As in VTK 9.3 and
//!   later ("consider hue is circular"), hue is interpolated along the shorter arc.
//! * `HSV`: linear in HSV, hue interpolated as a plain number in [0, 1] (so blue to red passes through
//!   cyan, green and yellow, as ParaView's rainbow presets do); `Wrapped HSV`, or `"HSVWrap": true`, takes
//!   the shorter way round the hue circle instead (through magenta from blue to red), as VTK's `HSVWrap`.
//! * `Step`: each interval keeps the colour of its lower point (a step at every point).
//!
//! Opacity `Points` follow `vtkPiecewiseFunction`: in each interval the parameter is first bent at the
//! lower point's `midpoint` (the curve reaches the average of the two values there), then `sharpness` 0 is
//! linear, 1 is a step at the midpoint, and values between use VTK's squeezed Hermite curve. Curves are
//! sampled within [`SAMPLING_TOLERANCE`] times the largest opacity; steps are kept as steps. Opacity
//! values are used as tetray's extinction per unit distance (see [`crate::transfer`]); a preset without
//! `Points` gets [`default_opacity`].
//!
//! Error bound: sampled colours are within [`SAMPLING_TOLERANCE`] = 1e-3 of the source's interpolation on
//! every RGB channel (half of it for the adaptive sampling, which is checked at 7 points inside every
//! piece, half for the thinning, which is exact); the tests check it on 10^4 points per preset.
//!
//! # tetray's JSON transfer functions: [`parse_json`], [`to_json`]
//! ```json
//! {
//!   "color":   [[0, 0.267, 0.005, 0.329], [1, 0.993, 0.906, 0.144]],
//!   "opacity": [[0, 0], [0.5, 0.2], [1, 4]],
//!   "range":   [0.2, 1.4],
//!   "log":     false,
//!   "description": "any text"
//! }
//! ```
//! `color` holds `[u, r, g, b]` nodes (r g b in [0, 1]) and `opacity` holds `[u, o]` nodes (extinction
//! per unit distance, >= 0), both with `u` non-decreasing (two nodes at one `u` make a step). Instead of
//! `color`, `"colormap": "viridis"` names a built-in map. `opacity` may be left out: it then is
//! [`default_opacity`]. `range` (optional) fixes the scalar range that `u` in [0, 1] spans (the field's
//! range otherwise), and `log: true` makes `u` logarithmic in the scalar (see
//! [`crate::histogram::LogScale`]; the range must then be positive). `description` is kept and ignored.
//! Other keys are errors, so a misspelt key is not silently dropped. [`read_transfer_file`] reads this,
//! a ParaView preset file, or the paper's text format (by content and extension), and
//! [`write_transfer_file`] writes JSON (`.json`) or the paper's format (any other extension, with
//! `# tetray: range LO HI` and `# tetray: log` comment lines that other readers ignore).

use crate::transfer::{ColorNode, OpacityNode, TransferFunction};
use serde_json::Value;
use std::f64::consts::PI;
use std::fmt;
use std::path::Path;

/// How far linear RGB interpolation between the nodes of a built-in map may be from its definition (the
/// matplotlib maps' 256-entry tables, Moreland's Msh interpolation), per channel: 1/512.
pub const BUILTIN_TOLERANCE: f64 = 1.0 / 512.0;

/// How far sampled colours may be from the interpolation they replace, per RGB channel (and, for
/// opacity curves, as a fraction of the largest opacity).
pub const SAMPLING_TOLERANCE: f64 = 1e-3;

/// The built-in colour maps, in the order `tetray tf list` shows them.
pub fn names() -> &'static [&'static str] {
    &["viridis", "inferno", "magma", "plasma", "cool-warm"]
}

/// The nodes of a built-in colour map over `u` in [0, 1], by name (case-insensitive; `coolwarm` and
/// `cool to warm` are accepted for `cool-warm`). `None` for an unknown name.
pub fn colormap(name: &str) -> Option<Vec<ColorNode>> {
    let table = |t: &[(u8, [f64; 3])]| t.iter().map(|&(i, rgb)| ColorNode { u: i as f64 / 255.0, rgb }).collect();
    match name.trim().to_ascii_lowercase().replace(['_', ' '], "-").as_str() {
        "viridis" => Some(table(&VIRIDIS)),
        "inferno" => Some(table(&INFERNO)),
        "magma" => Some(table(&MAGMA)),
        "plasma" => Some(table(&PLASMA)),
        "cool-warm" | "coolwarm" | "cool-to-warm" => Some(cool_warm()),
        _ => None,
    }
}

/// The opacity used with a colour map that brings none: clear over the lowest quarter of the range
/// (usually free stream or background), rising to 0.8 at 0.6 and 6 at the top (the engine's default).
pub fn default_opacity() -> Vec<OpacityNode> {
    TransferFunction::default_viridis().opacity_nodes().to_vec()
}

/// Moreland's cool-warm map, sampled from its Msh definition.
fn cool_warm() -> Vec<ColorNode> {
    let (cool, warm) = ([0.230, 0.299, 0.754], [0.706, 0.016, 0.150]);
    let preset = Preset {
        name: "cool-warm".into(),
        color_space: ColorSpace::Diverging,
        rgb_points: vec![(0.0, cool), (1.0, warm)],
        opacity_points: Vec::new(),
        nan_color: None,
    };
    preset.color_nodes_within(BUILTIN_TOLERANCE)
}

// ---------------------------------------------------------------------------------------------------------
// Colour spaces, as VTK's vtkMath and vtkColorTransferFunction define them.

/// sRGB (components in [0, 1]) to CIELAB with VTK's constants: the sRGB transfer curve, VTK's RGB to XYZ
/// matrix and the D65 white (0.9505, 1, 1.089).
pub fn rgb_to_lab(rgb: [f64; 3]) -> [f64; 3] {
    let lin = rgb.map(|c| if c > 0.04045 { ((c + 0.055) / 1.055).powf(2.4) } else { c / 12.92 });
    let [r, g, b] = lin;
    let xyz = [
        r * 0.4124 + g * 0.3576 + b * 0.1805,
        r * 0.2126 + g * 0.7152 + b * 0.0722,
        r * 0.0193 + g * 0.1192 + b * 0.9505,
    ];
    let f = |t: f64| if t > 0.008856 { t.cbrt() } else { 7.787 * t + 16.0 / 116.0 };
    let (fx, fy, fz) = (f(xyz[0] / 0.9505), f(xyz[1]), f(xyz[2] / 1.089));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// CIELAB to sRGB, the inverse of [`rgb_to_lab`], clipped to the gamut as VTK does: a colour with a
/// component above 1 is scaled down by its largest component, then negative components become 0.
pub fn lab_to_rgb(lab: [f64; 3]) -> [f64; 3] {
    let fy = (lab[0] + 16.0) / 116.0;
    let (fx, fz) = (lab[1] / 500.0 + fy, fy - lab[2] / 200.0);
    let finv = |t: f64| if t * t * t > 0.008856 { t * t * t } else { (t - 16.0 / 116.0) / 7.787 };
    let (x, y, z) = (0.9505 * finv(fx), finv(fy), 1.089 * finv(fz));
    let lin = [
        x * 3.2406 + y * -1.5372 + z * -0.4986,
        x * -0.9689 + y * 1.8758 + z * 0.0415,
        x * 0.0557 + y * -0.2040 + z * 1.0570,
    ];
    let mut rgb = lin.map(|c| if c > 0.0031308 { 1.055 * c.powf(1.0 / 2.4) - 0.055 } else { 12.92 * c });
    let max = rgb[0].max(rgb[1]).max(rgb[2]);
    if max > 1.0 {
        rgb = rgb.map(|c| c / max);
    }
    rgb.map(|c| c.max(0.0))
}

/// CIELAB to Moreland's Msh (magnitude, saturation angle, hue angle), as VTK computes it.
pub fn lab_to_msh(lab: [f64; 3]) -> [f64; 3] {
    let m = (lab[0] * lab[0] + lab[1] * lab[1] + lab[2] * lab[2]).sqrt();
    let s = if m > 0.001 { (lab[0] / m).clamp(-1.0, 1.0).acos() } else { 0.0 };
    let h = if s > 0.001 { lab[2].atan2(lab[1]) } else { 0.0 };
    [m, s, h]
}

/// Msh to CIELAB.
pub fn msh_to_lab(msh: [f64; 3]) -> [f64; 3] {
    let [m, s, h] = msh;
    [m * s.cos(), m * s.sin() * h.cos(), m * s.sin() * h.sin()]
}

/// RGB to HSV, all components in [0, 1] (hue 0 is red), as vtkMath::RGBToHSV.
pub fn rgb_to_hsv(rgb: [f64; 3]) -> [f64; 3] {
    let [r, g, b] = rgb;
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let mut hsv = [0.0, 0.0, max];
    if max > 0.0 && max != min {
        hsv[1] = (max - min) / max;
        let d = max - min;
        hsv[0] = if r == max {
            (g - b) / d / 6.0
        } else if g == max {
            1.0 / 3.0 + (b - r) / d / 6.0
        } else {
            2.0 / 3.0 + (r - g) / d / 6.0
        };
        if hsv[0] < 0.0 {
            hsv[0] += 1.0;
        }
    }
    hsv
}

/// HSV to RGB, the inverse of [`rgb_to_hsv`], as vtkMath::HSVToRGB.
pub fn hsv_to_rgb(hsv: [f64; 3]) -> [f64; 3] {
    let [h, s, v] = hsv;
    let sixth = 1.0 / 6.0;
    let (r, g, b) = if h > sixth && h <= 2.0 * sixth {
        ((2.0 * sixth - h) / sixth, 1.0, 0.0)
    } else if h > 2.0 * sixth && h <= 0.5 {
        (0.0, 1.0, (h - 2.0 * sixth) / sixth)
    } else if h > 0.5 && h <= 4.0 * sixth {
        (0.0, (4.0 * sixth - h) / sixth, 1.0)
    } else if h > 4.0 * sixth && h <= 5.0 * sixth {
        ((h - 4.0 * sixth) / sixth, 0.0, 1.0)
    } else if h > 5.0 * sixth && h <= 1.0 {
        (1.0, 0.0, (1.0 - h) / sixth)
    } else {
        (1.0, h / sixth, 0.0)
    };
    [r, g, b].map(|c| ((s * c + (1.0 - s)) * v).clamp(0.0, 1.0))
}

/// The smallest angle between two hue angles (radians).
fn angle_diff(a: f64, b: f64) -> f64 {
    let mut d = (a - b).abs() % (2.0 * PI);
    if d > PI {
        d = 2.0 * PI - d;
    }
    d
}

/// Moreland's hue for the unsaturated end of an interpolation towards the saturated colour `msh`.
fn adjust_hue(msh: [f64; 3], unsaturated_m: f64) -> f64 {
    if msh[0] >= unsaturated_m - 0.1 {
        return msh[2];
    }
    let spin = msh[1] * (unsaturated_m * unsaturated_m - msh[0] * msh[0]).sqrt() / (msh[0] * msh[1].sin());
    if msh[2] > -0.3 * PI {
        msh[2] + spin
    } else {
        msh[2] - spin
    }
}

/// Moreland's diverging interpolation between `c1` (at `s` = 0) and `c2` (at 1), as
/// vtkColorTransferFunctionInterpolateDiverging, with hue taken along the shorter arc.
pub fn interpolate_diverging(s: f64, c1: [f64; 3], c2: [f64; 3]) -> [f64; 3] {
    let mut m1 = lab_to_msh(rgb_to_lab(c1));
    let mut m2 = lab_to_msh(rgb_to_lab(c2));
    let mut s = s;
    if m1[1] > 0.05 && m2[1] > 0.05 && angle_diff(m1[2], m2[2]) > 0.33 * PI {
        let mid = m1[0].max(m2[0]).max(88.0);
        if s < 0.5 {
            m2 = [mid, 0.0, 0.0];
            s *= 2.0;
        } else {
            m1 = [mid, 0.0, 0.0];
            s = 2.0 * s - 1.0;
        }
    }
    if m1[1] < 0.05 && m2[1] > 0.05 {
        m1[2] = adjust_hue(m2, m1[0]);
    } else if m2[1] < 0.05 && m1[1] > 0.05 {
        m2[2] = adjust_hue(m1, m2[0]);
    }
    if (m2[2] - m1[2]).abs() > PI {
        if m1[2] < m2[2] {
            m1[2] += 2.0 * PI;
        } else {
            m2[2] += 2.0 * PI;
        }
    }
    let m = [0, 1, 2].map(|k| (1.0 - s) * m1[k] + s * m2[k]);
    lab_to_rgb(msh_to_lab(m))
}

/// How a preset's colours are interpolated between its points.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColorSpace {
    Rgb,
    /// CIELAB (`Lab`, `CIELAB`; also `Lab/CIEDE2000`, approximated).
    Lab,
    /// Moreland's Msh interpolation.
    Diverging,
    /// HSV; `wrap` takes the shorter way round the hue circle (ParaView's `Wrapped HSV`, VTK's `HSVWrap`).
    Hsv {
        wrap: bool,
    },
    /// Piecewise constant: the lower point's colour.
    Step,
}

impl ColorSpace {
    /// Colour at `s` in [0, 1] between `c1` and `c2`.
    pub fn interpolate(self, s: f64, c1: [f64; 3], c2: [f64; 3]) -> [f64; 3] {
        let lerp = |a: [f64; 3], b: [f64; 3]| [0, 1, 2].map(|k| a[k] + s * (b[k] - a[k]));
        match self {
            ColorSpace::Rgb => lerp(c1, c2),
            ColorSpace::Lab => lab_to_rgb(lerp(rgb_to_lab(c1), rgb_to_lab(c2))),
            ColorSpace::Diverging => interpolate_diverging(s, c1, c2),
            ColorSpace::Hsv { wrap } => {
                let (mut h1, mut h2) = (rgb_to_hsv(c1), rgb_to_hsv(c2));
                if wrap && (h1[0] - h2[0]).abs() > 0.5 {
                    if h1[0] > h2[0] {
                        h1[0] -= 1.0;
                    } else {
                        h2[0] -= 1.0;
                    }
                }
                let mut h = lerp(h1, h2);
                if h[0] < 0.0 {
                    h[0] += 1.0;
                }
                hsv_to_rgb(h)
            }
            ColorSpace::Step => {
                if s < 1.0 {
                    c1
                } else {
                    c2
                }
            }
        }
    }

    /// The name ParaView writes.
    pub fn paraview_name(self) -> &'static str {
        match self {
            ColorSpace::Rgb => "RGB",
            ColorSpace::Lab => "Lab",
            ColorSpace::Diverging => "Diverging",
            ColorSpace::Hsv { wrap: false } => "HSV",
            ColorSpace::Hsv { wrap: true } => "Wrapped HSV",
            ColorSpace::Step => "Step",
        }
    }
}

/// `vtkPiecewiseFunction` between `(y1 at s = 0)` and `(y2 at s = 1)` with the lower point's midpoint and
/// sharpness.
pub fn piecewise_value(s: f64, y1: f64, y2: f64, midpoint: f64, sharpness: f64) -> f64 {
    let midpoint = midpoint.clamp(0.00001, 0.99999);
    let mut s = if s < midpoint { 0.5 * s / midpoint } else { 0.5 + 0.5 * (s - midpoint) / (1.0 - midpoint) };
    if sharpness > 0.99 {
        return if s < 0.5 { y1 } else { y2 };
    }
    if sharpness < 0.01 {
        return (1.0 - s) * y1 + s * y2;
    }
    if s < 0.5 {
        s = 0.5 * (s * 2.0).powf(1.0 + 10.0 * sharpness);
    } else if s > 0.5 {
        s = 1.0 - 0.5 * ((1.0 - s) * 2.0).powf(1.0 + 10.0 * sharpness);
    }
    let (ss, sss) = (s * s, s * s * s);
    let h1 = 2.0 * sss - 3.0 * ss + 1.0;
    let h2 = -2.0 * sss + 3.0 * ss;
    let h3 = sss - 2.0 * ss + s;
    let h4 = sss - ss;
    let t = (1.0 - sharpness) * (y2 - y1);
    (h1 * y1 + h2 * y2 + h3 * t + h4 * t).clamp(y1.min(y2), y1.max(y2))
}

// ---------------------------------------------------------------------------------------------------------
// Sampling: curves in other spaces -> piecewise-linear nodes within a bound.

/// Deepest bisection of one piece (2^-24 of an interval).
const MAX_DEPTH: u32 = 24;
/// Longest run of samples one simplified chord may replace.
const MAX_SPAN: usize = 512;

/// Appends samples of `f` on `(a, b]` to `out` (the caller has pushed `(a, f(a))`) so that linear
/// interpolation between consecutive samples is within `tol` of `f` at 7 check points inside every piece.
pub(crate) fn sample_adaptive<const N: usize>(
    f: &dyn Fn(f64) -> [f64; N],
    a: f64,
    b: f64,
    tol: [f64; N],
    out: &mut Vec<(f64, [f64; N])>,
) {
    const INITIAL: usize = 4;
    let mut prev = (a, f(a));
    for k in 1..=INITIAL {
        let x = if k == INITIAL { b } else { a + (b - a) * k as f64 / INITIAL as f64 };
        let v = f(x);
        refine(f, prev, (x, v), tol, 0, out);
        prev = (x, v);
    }
}

fn refine<const N: usize>(
    f: &dyn Fn(f64) -> [f64; N],
    (a, fa): (f64, [f64; N]),
    (b, fb): (f64, [f64; N]),
    tol: [f64; N],
    depth: u32,
    out: &mut Vec<(f64, [f64; N])>,
) {
    let close = (1..8).all(|k| {
        let w = k as f64 / 8.0;
        let y = f(a + w * (b - a));
        (0..N).all(|c| (fa[c] + w * (fb[c] - fa[c]) - y[c]).abs() <= tol[c])
    });
    if close || depth >= MAX_DEPTH {
        out.push((b, fb));
        return;
    }
    let m = 0.5 * (a + b);
    let fm = f(m);
    refine(f, (a, fa), (m, fm), tol, depth + 1, out);
    refine(f, (m, fm), (b, fb), tol, depth + 1, out);
}

/// Drops samples that linear interpolation between the kept ones reproduces within `tol`. Steps (two
/// samples at one position) are kept. The kept samples are a subset, so the result is within `tol` of
/// the input polyline everywhere, not only at its samples.
pub(crate) fn simplify<const N: usize>(points: &[(f64, [f64; N])], tol: [f64; N]) -> Vec<(f64, [f64; N])> {
    let Some(&first) = points.first() else { return Vec::new() };
    let mut out = vec![first];
    let chord_ok = |i: usize, j: usize| {
        let ((xa, ya), (xb, yb)) = (points[i], points[j]);
        (i + 1..j).all(|k| {
            let w = (points[k].0 - xa) / (xb - xa);
            (0..N).all(|c| (ya[c] + w * (yb[c] - ya[c]) - points[k].1[c]).abs() <= tol[c])
        })
    };
    let mut i = 0;
    while i + 1 < points.len() {
        if points[i + 1].0 == points[i].0 {
            // A step (or a repeated sample): keep both sides unless they are the same.
            if points[i + 1].1 != points[i].1 {
                out.push(points[i + 1]);
            }
            i += 1;
            continue;
        }
        let mut j = i + 1;
        while j + 1 < points.len() && points[j + 1].0 > points[j].0 && j + 1 - i <= MAX_SPAN && chord_ok(i, j + 1) {
            j += 1;
        }
        out.push(points[j]);
        i = j;
    }
    out
}

// ---------------------------------------------------------------------------------------------------------
// ParaView presets.

/// An opacity point of a ParaView preset (`Points`): position, value, and the shape of the curve to the
/// next point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OpacityPoint {
    pub x: f64,
    pub y: f64,
    pub midpoint: f64,
    pub sharpness: f64,
}

/// A ParaView colour-map preset, as read (positions in the preset's own units).
#[derive(Clone, Debug, PartialEq)]
pub struct Preset {
    pub name: String,
    pub color_space: ColorSpace,
    /// `(x, [r, g, b])`, sorted by `x` (a repeated `x` is a step).
    pub rgb_points: Vec<(f64, [f64; 3])>,
    /// The opacity points, sorted by `x`; empty when the preset has none.
    pub opacity_points: Vec<OpacityPoint>,
    /// The colour ParaView gives NaN values (tetray draws NaN as transparent).
    pub nan_color: Option<[f64; 3]>,
}

/// A malformed file's content; `Display` says what and where (entry index, line).
#[derive(Clone, Debug, PartialEq)]
pub struct FormatError {
    pub message: String,
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}
impl std::error::Error for FormatError {}

fn format_error(message: impl Into<String>) -> FormatError {
    FormatError { message: message.into() }
}

/// Finds where `x` falls among sorted positions: `Err(index)` to clamp to an end point, `Ok(i)` for the
/// interval `i..i + 1`. At a repeated position the upper side wins, as in the engine.
fn locate(xs: impl Fn(usize) -> f64, len: usize, x: f64) -> Result<usize, usize> {
    let mut lo = 0;
    let mut hi = len;
    while lo < hi {
        let mid = (lo + hi) / 2;
        if xs(mid) <= x {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    // lo = number of positions <= x.
    if lo == 0 {
        Err(0)
    } else if lo == len {
        Err(len - 1)
    } else {
        Ok(lo - 1)
    }
}

impl Preset {
    /// The preset's own range: its first and last colour point.
    pub fn range(&self) -> (f64, f64) {
        (self.rgb_points[0].0, self.rgb_points[self.rgb_points.len() - 1].0)
    }

    /// `u` in [0, 1] of position `x` (0 for a preset whose range is a single point).
    pub fn to_u(&self, x: f64) -> f64 {
        let (lo, hi) = self.range();
        if hi > lo {
            (x - lo) / (hi - lo)
        } else {
            0.0
        }
    }

    /// The colour at `x` exactly as the preset's colour space interpolates it (ends clamp).
    pub fn color_at(&self, x: f64) -> [f64; 3] {
        let p = &self.rgb_points;
        match locate(|i| p[i].0, p.len(), x) {
            Err(i) => p[i].1,
            Ok(i) => {
                let (x1, c1) = p[i];
                let (x2, c2) = p[i + 1];
                self.color_space.interpolate((x - x1) / (x2 - x1), c1, c2)
            }
        }
    }

    /// The opacity at `x` as vtkPiecewiseFunction evaluates it, or `None` without opacity points.
    pub fn opacity_at(&self, x: f64) -> Option<f64> {
        let p = &self.opacity_points;
        if p.is_empty() {
            return None;
        }
        Some(match locate(|i| p[i].x, p.len(), x) {
            Err(i) => p[i].y,
            Ok(i) => {
                piecewise_value((x - p[i].x) / (p[i + 1].x - p[i].x), p[i].y, p[i + 1].y, p[i].midpoint, p[i].sharpness)
            }
        })
    }

    /// The colours as engine nodes over `u` in [0, 1], within [`SAMPLING_TOLERANCE`] of
    /// [`Preset::color_at`].
    pub fn color_nodes(&self) -> Vec<ColorNode> {
        self.color_nodes_within(SAMPLING_TOLERANCE)
    }

    /// [`Preset::color_nodes`] within `tolerance` per channel.
    pub fn color_nodes_within(&self, tolerance: f64) -> Vec<ColorNode> {
        let p = &self.rgb_points;
        let half = [0.5 * tolerance; 3];
        let mut samples: Vec<(f64, [f64; 3])> = vec![(self.to_u(p[0].0), p[0].1)];
        for w in p.windows(2) {
            let ((x1, c1), (x2, c2)) = (w[0], w[1]);
            let (u1, u2) = (self.to_u(x1), self.to_u(x2));
            if x2 == x1 {
                samples.push((u2, c2));
                continue;
            }
            match self.color_space {
                ColorSpace::Rgb => samples.push((u2, c2)),
                ColorSpace::Step => {
                    samples.push((u2, c1));
                    samples.push((u2, c2));
                }
                space => {
                    let f = |u: f64| space.interpolate(((u - u1) / (u2 - u1)).clamp(0.0, 1.0), c1, c2);
                    sample_adaptive(&f, u1, u2, half, &mut samples);
                    // The interval ends on its point's own colour (the conversions round it slightly).
                    if let Some(last) = samples.last_mut() {
                        last.1 = c2;
                    }
                }
            }
        }
        let tol = if self.color_space == ColorSpace::Rgb { [0.0; 3] } else { half };
        simplify(&samples, tol)
            .into_iter()
            .map(|(u, rgb)| ColorNode { u, rgb: rgb.map(|c| c.clamp(0.0, 1.0)) })
            .collect()
    }

    /// The opacity points as engine nodes over `u` (mapped by the colour points' range), within
    /// [`SAMPLING_TOLERANCE`] times the largest opacity of [`Preset::opacity_at`]; `None` without points.
    pub fn opacity_nodes(&self) -> Option<Vec<OpacityNode>> {
        let p = &self.opacity_points;
        if p.is_empty() {
            return None;
        }
        let max = p.iter().map(|q| q.y).fold(0.0, f64::max);
        let half = [0.5 * SAMPLING_TOLERANCE * max.max(f64::MIN_POSITIVE)];
        let mut samples: Vec<(f64, [f64; 1])> = vec![(self.to_u(p[0].x), [p[0].y])];
        for w in p.windows(2) {
            let (a, b) = (w[0], w[1]);
            let (u1, u2) = (self.to_u(a.x), self.to_u(b.x));
            if b.x == a.x {
                samples.push((u2, [b.y]));
                continue;
            }
            if a.sharpness > 0.99 {
                // A step at the midpoint.
                let um = u1 + a.midpoint.clamp(0.00001, 0.99999) * (u2 - u1);
                samples.push((um, [a.y]));
                samples.push((um, [b.y]));
                samples.push((u2, [b.y]));
            } else if a.sharpness < 0.01 {
                // Linear on each side of the midpoint.
                let um = u1 + a.midpoint.clamp(0.00001, 0.99999) * (u2 - u1);
                samples.push((um, [0.5 * (a.y + b.y)]));
                samples.push((u2, [b.y]));
            } else {
                let f = |u: f64| {
                    [piecewise_value(((u - u1) / (u2 - u1)).clamp(0.0, 1.0), a.y, b.y, a.midpoint, a.sharpness)]
                };
                sample_adaptive(&f, u1, u2, half, &mut samples);
                if let Some(last) = samples.last_mut() {
                    last.1 = [b.y];
                }
            }
        }
        Some(simplify(&samples, half).into_iter().map(|(u, [o])| OpacityNode { u, opacity: o.max(0.0) }).collect())
    }

    /// The preset as a transfer function over `u` in [0, 1]: its colours, and its opacity or else
    /// [`default_opacity`].
    pub fn transfer_function(&self) -> TransferFunction {
        let opacity = self.opacity_nodes().unwrap_or_else(default_opacity);
        TransferFunction::new(self.color_nodes(), opacity).expect("sampled preset nodes are valid")
    }
}

/// Reads a ParaView preset file's text: one preset object or a list of them. Errors name the preset
/// (index and name) and the entry.
pub fn parse_paraview(text: &str) -> Result<Vec<Preset>, FormatError> {
    let value: Value = serde_json::from_str(text).map_err(|e| format_error(format!("not valid JSON: {e}")))?;
    paraview_from_value(&value)
}

fn paraview_from_value(value: &Value) -> Result<Vec<Preset>, FormatError> {
    let objects: Vec<&Value> = match value {
        Value::Array(items) => items.iter().collect(),
        Value::Object(_) => vec![value],
        _ => return Err(format_error("a ParaView preset file holds a JSON object or a list of objects")),
    };
    if objects.is_empty() {
        return Err(format_error("the preset list is empty"));
    }
    objects.iter().enumerate().map(|(i, v)| preset_from_value(i, v)).collect()
}

fn numbers(value: &Value, what: &str) -> Result<Vec<f64>, FormatError> {
    let items = value.as_array().ok_or_else(|| format_error(format!("{what} must be a list of numbers")))?;
    items
        .iter()
        .enumerate()
        .map(|(k, v)| {
            v.as_f64()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format_error(format!("{what}[{k}] is {v}, not a finite number")))
        })
        .collect()
}

/// Accepts a colour component that rounding pushed just outside [0, 1].
fn unit_component(c: f64) -> Option<f64> {
    if (-1e-6..=1.0 + 1e-6).contains(&c) {
        Some(c.clamp(0.0, 1.0))
    } else {
        None
    }
}

fn preset_from_value(index: usize, value: &Value) -> Result<Preset, FormatError> {
    let obj = value.as_object().ok_or_else(|| format_error(format!("preset {index} is not a JSON object")))?;
    let name = match obj.get("Name") {
        None => format!("preset {index}"),
        Some(Value::String(s)) => s.clone(),
        Some(v) => return Err(format_error(format!("preset {index}: Name is {v}, not a string"))),
    };
    let who = format!("preset {index} ('{name}')");
    let err = |m: String| format_error(format!("{who}: {m}"));
    let wrap = match obj.get("HSVWrap") {
        None => false,
        Some(Value::Bool(b)) => *b,
        Some(v) if v.as_f64().is_some() => v.as_f64() != Some(0.0),
        Some(v) => return Err(err(format!("HSVWrap is {v}, not true or false"))),
    };
    let color_space = match obj.get("ColorSpace") {
        None => ColorSpace::Rgb,
        Some(Value::String(s)) => match s.to_ascii_lowercase().as_str() {
            "rgb" => ColorSpace::Rgb,
            "lab" | "cielab" | "lab/ciede2000" => ColorSpace::Lab,
            "diverging" => ColorSpace::Diverging,
            "hsv" => ColorSpace::Hsv { wrap },
            "wrapped hsv" => ColorSpace::Hsv { wrap: true },
            "step" => ColorSpace::Step,
            _ => {
                return Err(err(format!(
                    "unknown ColorSpace '{s}' (expected RGB, HSV, Wrapped HSV, Lab, CIELAB, Lab/CIEDE2000, Diverging or Step)"
                )))
            }
        },
        Some(v) => return Err(err(format!("ColorSpace is {v}, not a string"))),
    };
    let Some(points) = obj.get("RGBPoints") else {
        return Err(err(if obj.contains_key("IndexedColors") {
            "is a categorical map (IndexedColors); only continuous presets (RGBPoints) can be used".to_string()
        } else {
            "has no RGBPoints".to_string()
        }));
    };
    let flat = numbers(points, "RGBPoints").map_err(|e| err(e.message))?;
    if flat.is_empty() || flat.len() % 4 != 0 {
        return Err(err(format!("RGBPoints has {} numbers; it needs x, r, g, b for each point", flat.len())));
    }
    let mut rgb_points = Vec::with_capacity(flat.len() / 4);
    for (k, q) in flat.chunks(4).enumerate() {
        let rgb = [q[1], q[2], q[3]].map(unit_component);
        let [Some(r), Some(g), Some(b)] = rgb else {
            return Err(err(format!(
                "RGBPoints point {k} (x = {}) has colour ({}, {}, {}); components must be in [0, 1]",
                q[0], q[1], q[2], q[3]
            )));
        };
        rgb_points.push((q[0], [r, g, b]));
    }
    // VTK sorts the points it is given; so do we (stably, so that steps keep their order).
    rgb_points.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut opacity_points = Vec::new();
    if let Some(points) = obj.get("Points") {
        let flat = numbers(points, "Points").map_err(|e| err(e.message))?;
        if flat.len() % 4 != 0 {
            return Err(err(format!(
                "Points has {} numbers; it needs x, opacity, midpoint, sharpness for each point",
                flat.len()
            )));
        }
        for (k, q) in flat.chunks(4).enumerate() {
            if q[1] < 0.0 {
                return Err(err(format!("Points point {k} (x = {}) has opacity {} < 0", q[0], q[1])));
            }
            if !(0.0..=1.0).contains(&q[2]) || !(0.0..=1.0).contains(&q[3]) {
                return Err(err(format!(
                    "Points point {k} (x = {}) has midpoint {} and sharpness {}; both must be in [0, 1]",
                    q[0], q[2], q[3]
                )));
            }
            opacity_points.push(OpacityPoint { x: q[0], y: q[1], midpoint: q[2], sharpness: q[3] });
        }
        opacity_points.sort_by(|a, b| a.x.total_cmp(&b.x));
    }
    let nan_color = match obj.get("NanColor") {
        None => None,
        Some(v) => {
            let c = numbers(v, "NanColor").map_err(|e| err(e.message))?;
            match c[..] {
                [r, g, b] | [r, g, b, _] => Some([r, g, b].map(|x| x.clamp(0.0, 1.0))),
                _ => return Err(err(format!("NanColor has {} numbers, not 3", c.len()))),
            }
        }
    };
    Ok(Preset { name, color_space, rgb_points, opacity_points, nan_color })
}

/// Picks a preset by name (exact, else ignoring case). Without a name the file must hold exactly one.
pub fn select_preset(mut presets: Vec<Preset>, name: Option<&str>) -> Result<Preset, FormatError> {
    let listing = |p: &[Preset]| {
        let mut names: Vec<String> = p.iter().take(12).map(|p| format!("'{}'", p.name)).collect();
        if p.len() > 12 {
            names.push(format!("and {} more", p.len() - 12));
        }
        names.join(", ")
    };
    match name {
        None if presets.len() == 1 => Ok(presets.remove(0)),
        None => Err(format_error(format!(
            "the file holds {} presets ({}); choose one by name",
            presets.len(),
            listing(&presets)
        ))),
        Some(name) => {
            let found = presets
                .iter()
                .position(|p| p.name == name)
                .or_else(|| presets.iter().position(|p| p.name.eq_ignore_ascii_case(name)));
            match found {
                Some(i) => Ok(presets.swap_remove(i)),
                None => Err(format_error(format!("no preset named '{name}'; the file has {}", listing(&presets)))),
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------------------
// tetray's transfer-function files.

/// A transfer function with the mapping settings a file can carry.
#[derive(Clone, Debug, PartialEq)]
pub struct TransferFile {
    /// Nodes over `u` (logarithmic `u` when `log`).
    pub transfer: TransferFunction,
    /// The scalar range `u` in [0, 1] spans; `None`: the field's range.
    pub range: Option<(f64, f64)>,
    /// `u` is logarithmic in the scalar.
    pub log: bool,
    /// Free text (JSON `description`; written as comments in the paper's format, and not read back there).
    pub description: Option<String>,
}

impl TransferFile {
    /// A plain transfer function with no range or log setting.
    pub fn new(transfer: TransferFunction) -> Self {
        TransferFile { transfer, range: None, log: false, description: None }
    }
}

fn check_range(range: (f64, f64), log: bool) -> Result<(), String> {
    let (lo, hi) = range;
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(format!("range [{lo}, {hi}] must be finite with lo < hi"));
    }
    if log && lo <= 0.0 {
        return Err(format!("range [{lo}, {hi}] must be positive (lo > 0) for a logarithmic mapping"));
    }
    Ok(())
}

/// Reads tetray's JSON transfer-function format (see the module documentation).
pub fn parse_json(text: &str) -> Result<TransferFile, FormatError> {
    let value: Value = serde_json::from_str(text).map_err(|e| format_error(format!("not valid JSON: {e}")))?;
    tetray_from_value(&value)
}

fn node_list<const N: usize>(value: &Value, key: &str, form: &str) -> Result<Vec<[f64; N]>, FormatError> {
    let items = value.as_array().ok_or_else(|| format_error(format!("'{key}' must be a list of {form} nodes")))?;
    let mut out = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        let nums: Option<Vec<f64>> =
            item.as_array().and_then(|a| a.iter().map(|v| v.as_f64().filter(|x| x.is_finite())).collect());
        match nums {
            Some(n) if n.len() == N => out.push(std::array::from_fn(|k| n[k])),
            _ => return Err(format_error(format!("{key}[{i}]: expected {form} ({N} finite numbers), found {item}"))),
        }
    }
    if out.is_empty() {
        return Err(format_error(format!("'{key}' has no nodes")));
    }
    for i in 1..out.len() {
        if out[i][0] < out[i - 1][0] {
            return Err(format_error(format!(
                "{key}[{i}]: u = {} comes after u = {}; nodes must be in non-decreasing order",
                out[i][0],
                out[i - 1][0]
            )));
        }
    }
    Ok(out)
}

/// Reads tetray's JSON transfer-function format from an already parsed JSON value (as embedded in a
/// view state).
pub fn tetray_from_value(value: &Value) -> Result<TransferFile, FormatError> {
    let obj = value.as_object().ok_or_else(|| format_error("a tetray transfer function is a JSON object"))?;
    const KEYS: [&str; 6] = ["color", "colormap", "opacity", "range", "log", "description"];
    if let Some(k) = obj.keys().find(|k| !KEYS.contains(&k.as_str())) {
        return Err(format_error(format!("unknown key '{k}' (expected {})", KEYS.join(", "))));
    }
    let color = match (obj.get("color"), obj.get("colormap")) {
        (Some(_), Some(_)) => return Err(format_error("give 'color' or 'colormap', not both")),
        (None, None) => return Err(format_error("a transfer function needs 'color' nodes or a 'colormap'")),
        (None, Some(Value::String(name))) => colormap(name).ok_or_else(|| {
            format_error(format!("colormap '{name}' is not built in (built in: {})", names().join(", ")))
        })?,
        (None, Some(v)) => return Err(format_error(format!("'colormap' is {v}, not a name"))),
        (Some(v), None) => {
            let nodes = node_list::<4>(v, "color", "[u, r, g, b]")?;
            let mut color = Vec::with_capacity(nodes.len());
            for (i, [u, r, g, b]) in nodes.into_iter().enumerate() {
                if [r, g, b].iter().any(|c| !(0.0..=1.0).contains(c)) {
                    return Err(format_error(format!(
                        "color[{i}]: colour ({r}, {g}, {b}) must have components in [0, 1]"
                    )));
                }
                color.push(ColorNode { u, rgb: [r, g, b] });
            }
            color
        }
    };
    let opacity = match obj.get("opacity") {
        None => default_opacity(),
        Some(v) => {
            let nodes = node_list::<2>(v, "opacity", "[u, opacity]")?;
            let mut opacity = Vec::with_capacity(nodes.len());
            for (i, [u, o]) in nodes.into_iter().enumerate() {
                if o < 0.0 {
                    return Err(format_error(format!("opacity[{i}]: opacity {o} must be >= 0")));
                }
                opacity.push(OpacityNode { u, opacity: o });
            }
            opacity
        }
    };
    let log = match obj.get("log") {
        None => false,
        Some(Value::Bool(b)) => *b,
        Some(v) => return Err(format_error(format!("'log' is {v}, not true or false"))),
    };
    let range = match obj.get("range") {
        None | Some(Value::Null) => None,
        Some(v) => {
            let r = numbers(v, "range")?;
            let [lo, hi] = r[..] else {
                return Err(format_error(format!("'range' has {} numbers; expected [lo, hi]", r.len())));
            };
            check_range((lo, hi), log).map_err(format_error)?;
            Some((lo, hi))
        }
    };
    let description = match obj.get("description") {
        None => None,
        Some(Value::String(s)) => Some(s.clone()),
        Some(v) => return Err(format_error(format!("'description' is {v}, not a string"))),
    };
    let transfer = TransferFunction::new(color, opacity).map_err(|e| format_error(e.to_string()))?;
    Ok(TransferFile { transfer, range, log, description })
}

/// Writes tetray's JSON format, one node per line; numbers are written so that they read back exactly.
pub fn to_json(file: &TransferFile) -> String {
    let num = |x: f64| format!("{x:?}");
    let mut out = String::from("{\n");
    if let Some(d) = &file.description {
        out += &format!("  \"description\": {},\n", Value::String(d.clone()));
    }
    if let Some((lo, hi)) = file.range {
        out += &format!("  \"range\": [{}, {}],\n", num(lo), num(hi));
    }
    out += &format!("  \"log\": {},\n", file.log);
    let color: Vec<String> = file
        .transfer
        .color_nodes()
        .iter()
        .map(|n| format!("    [{}, {}, {}, {}]", num(n.u), num(n.rgb[0]), num(n.rgb[1]), num(n.rgb[2])))
        .collect();
    out += &format!("  \"color\": [\n{}\n  ],\n", color.join(",\n"));
    let opacity: Vec<String> =
        file.transfer.opacity_nodes().iter().map(|n| format!("    [{}, {}]", num(n.u), num(n.opacity))).collect();
    out += &format!("  \"opacity\": [\n{}\n  ]\n}}\n", opacity.join(",\n"));
    out
}

/// Reads the paper's text format, with tetray's optional `# tetray: range LO HI` and `# tetray: log`
/// comment lines.
pub fn parse_paper(text: &str) -> Result<TransferFile, FormatError> {
    let mut range = None;
    let mut log = false;
    for (i, line) in text.lines().enumerate() {
        let Some(comment) = line.trim().strip_prefix('#') else { continue };
        let Some(directive) = comment.trim().strip_prefix("tetray:") else { continue };
        let words: Vec<&str> = directive.split_whitespace().collect();
        match words[..] {
            ["log"] | ["log", "true"] => log = true,
            ["log", "false"] => log = false,
            ["range", lo, hi] => match (lo.parse::<f64>(), hi.parse::<f64>()) {
                (Ok(lo), Ok(hi)) => range = Some((lo, hi)),
                _ => return Err(format_error(format!("line {}: range '{lo} {hi}' is not two numbers", i + 1))),
            },
            _ => {
                return Err(format_error(format!(
                    "line {}: unknown tetray directive '{}' (expected 'range LO HI' or 'log')",
                    i + 1,
                    directive.trim()
                )))
            }
        }
    }
    if let Some(r) = range {
        check_range(r, log).map_err(format_error)?;
    }
    let transfer = TransferFunction::parse_paper_format(text).map_err(|e| format_error(e.to_string()))?;
    Ok(TransferFile { transfer, range, log, description: None })
}

/// Writes the paper's text format with the range and log setting as `# tetray:` comment lines. Node
/// positions must lie in [0, 1] (the format's 0..255).
pub fn to_paper(file: &TransferFile) -> String {
    let mut out = String::new();
    if let Some(d) = &file.description {
        for line in d.lines() {
            out += &format!("# {line}\n");
        }
    }
    if let Some((lo, hi)) = file.range {
        out += &format!("# tetray: range {lo:?} {hi:?}\n");
    }
    if file.log {
        out += "# tetray: log\n";
    }
    // Written here rather than by `TransferFunction::to_paper_format`, which samples each breakpoint from
    // above only and so loses steps: a step is two lines at the same scalar, below then above.
    out += "# tetray transfer function: scalar(0..255) r g b opacity\n";
    let line = |u: f64, (c, o): ([f64; 3], f64)| format!("{} {} {} {} {}\n", u * 255.0, c[0], c[1], c[2], o);
    for &u in file.transfer.breakpoints() {
        let (below, above) = (file.transfer.sample(u, false), file.transfer.sample(u, true));
        let differ = |a: f64, b: f64| (a - b).abs() > 1e-12 * a.abs().max(b.abs()).max(1.0);
        if differ(below.1, above.1) || (0..3).any(|k| differ(below.0[k], above.0[k])) {
            out += &line(u, below);
        }
        out += &line(u, above);
    }
    out
}

/// Why a transfer-function file could not be read or written; the message starts with the path.
#[derive(Debug, thiserror::Error)]
pub enum TransferFileError {
    #[error("cannot read transfer function {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
    #[error(transparent)]
    Write(#[from] crate::image::WriteError),
}

fn is_json(path: &Path, text: &str) -> bool {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    ext.as_deref() == Some("json") || text.trim_start().starts_with(['{', '['])
}

/// Reads a transfer-function file: a ParaView preset file (a list of presets, or an object with
/// `RGBPoints`; `preset` picks one by name), tetray's JSON (`.json`, or text starting with `{`), or else
/// the paper's text format. A ParaView preset spans the field's range (`range` is `None`).
pub fn read_transfer_file(path: &Path, preset: Option<&str>) -> Result<TransferFile, TransferFileError> {
    let shown = path.display().to_string();
    let text =
        std::fs::read_to_string(path).map_err(|source| TransferFileError::Read { path: shown.clone(), source })?;
    let invalid = |e: FormatError| TransferFileError::Invalid { path: shown.clone(), message: e.message };
    if is_json(path, &text) {
        let value: Value =
            serde_json::from_str(&text).map_err(|e| invalid(format_error(format!("not valid JSON: {e}"))))?;
        let paraview = value.is_array() || value.get("RGBPoints").is_some();
        if paraview {
            let chosen = select_preset(paraview_from_value(&value).map_err(invalid)?, preset).map_err(invalid)?;
            let mut file = TransferFile::new(chosen.transfer_function());
            file.description =
                Some(format!("ParaView preset '{}' ({})", chosen.name, chosen.color_space.paraview_name()));
            return Ok(file);
        }
        if preset.is_some() {
            return Err(invalid(format_error("a preset name applies to ParaView preset files only")));
        }
        return tetray_from_value(&value).map_err(invalid);
    }
    if preset.is_some() {
        return Err(invalid(format_error("a preset name applies to ParaView preset files only")));
    }
    parse_paper(&text).map_err(invalid)
}

/// Writes `file` as JSON (`.json`) or in the paper's format (any other extension), atomically.
pub fn write_transfer_file(path: &Path, file: &TransferFile) -> Result<(), TransferFileError> {
    let json = path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let text = if json {
        to_json(file)
    } else {
        if let Some(n) = file.transfer.breakpoints().iter().find(|u| !(0.0..=1.0).contains(*u)) {
            return Err(TransferFileError::Invalid {
                path: path.display().to_string(),
                message: format!(
                    "node position u = {n} is outside [0, 1], which the paper's format cannot hold; write .json"
                ),
            });
        }
        to_paper(file)
    };
    Ok(crate::image::write_atomically(path, text.as_bytes())?)
}

// ---------------------------------------------------------------------------------------------------------
// The matplotlib tables (see the module documentation for the source and the bound).

/// matplotlib's `_viridis_data`: 23 of its 256 entries (entry index, r, g, b).
const VIRIDIS: [(u8, [f64; 3]); 23] = [
    (0, [0.267004, 0.004874, 0.329415]),
    (7, [0.276022, 0.044167, 0.370164]),
    (20, [0.283197, 0.11568, 0.436115]),
    (32, [0.278826, 0.17549, 0.483397]),
    (44, [0.265145, 0.232956, 0.516599]),
    (58, [0.241237, 0.296485, 0.539709]),
    (78, [0.203063, 0.379716, 0.553925]),
    (110, [0.151918, 0.500685, 0.557587]),
    (131, [0.124395, 0.578002, 0.548287]),
    (142, [0.119699, 0.61849, 0.536347]),
    (150, [0.128087, 0.647749, 0.523491]),
    (158, [0.150148, 0.676631, 0.506589]),
    (166, [0.185783, 0.704891, 0.485273]),
    (176, [0.24607, 0.73891, 0.452024]),
    (187, [0.327796, 0.77398, 0.40664]),
    (200, [0.440137, 0.811138, 0.340967]),
    (215, [0.585678, 0.846661, 0.249897]),
    (233, [0.772852, 0.877868, 0.131109]),
    (239, [0.83527, 0.886029, 0.102646]),
    (243, [0.876168, 0.891125, 0.09525]),
    (247, [0.916242, 0.896091, 0.100717]),
    (252, [0.964894, 0.902323, 0.123941]),
    (255, [0.993248, 0.906157, 0.143936]),
];
/// matplotlib's `_inferno_data`: 30 of its 256 entries (entry index, r, g, b).
const INFERNO: [(u8, [f64; 3]); 30] = [
    (0, [0.001462, 0.000466, 0.013866]),
    (3, [0.004547, 0.003392, 0.030909]),
    (11, [0.022447, 0.017199, 0.097327]),
    (19, [0.056449, 0.034569, 0.168414]),
    (28, [0.104551, 0.047008, 0.25343]),
    (36, [0.15585, 0.044559, 0.325338]),
    (42, [0.197297, 0.0384, 0.367535]),
    (48, [0.238273, 0.036621, 0.396353]),
    (56, [0.290763, 0.045644, 0.418637]),
    (67, [0.360284, 0.069247, 0.431497]),
    (81, [0.447428, 0.101597, 0.43108]),
    (96, [0.54092, 0.134729, 0.415123]),
    (111, [0.633998, 0.168992, 0.383704]),
    (126, [0.724103, 0.20967, 0.337424]),
    (141, [0.807082, 0.262692, 0.278898]),
    (155, [0.873741, 0.326906, 0.216886]),
    (169, [0.92647, 0.405389, 0.150292]),
    (182, [0.961293, 0.488716, 0.084289]),
    (192, [0.978422, 0.557937, 0.034931]),
    (196, [0.982881, 0.586606, 0.024661]),
    (200, [0.985952, 0.61575, 0.025592]),
    (204, [0.987622, 0.64532, 0.039886]),
    (210, [0.987464, 0.690366, 0.07999]),
    (219, [0.981173, 0.759135, 0.156863]),
    (227, [0.969783, 0.820825, 0.238686]),
    (234, [0.956834, 0.874129, 0.323974]),
    (240, [0.947594, 0.917399, 0.410665]),
    (245, [0.947937, 0.949318, 0.491426]),
    (250, [0.961812, 0.975924, 0.571925]),
    (255, [0.988362, 0.998364, 0.644924]),
];
/// matplotlib's `_magma_data`: 24 of its 256 entries (entry index, r, g, b).
const MAGMA: [(u8, [f64; 3]); 24] = [
    (0, [0.001462, 0.000466, 0.013866]),
    (4, [0.00595, 0.004843, 0.03713]),
    (12, [0.024792, 0.020715, 0.100676]),
    (26, [0.083446, 0.056225, 0.220755]),
    (35, [0.12938, 0.067935, 0.305443]),
    (44, [0.184801, 0.065732, 0.387973]),
    (50, [0.225302, 0.060445, 0.431742]),
    (56, [0.265447, 0.060237, 0.46184]),
    (64, [0.316654, 0.07169, 0.48538]),
    (76, [0.390384, 0.100379, 0.501864]),
    (93, [0.494258, 0.141462, 0.507988]),
    (110, [0.600868, 0.177743, 0.500394]),
    (126, [0.703532, 0.210638, 0.479049]),
    (142, [0.804752, 0.249911, 0.442102]),
    (154, [0.874176, 0.291859, 0.406205]),
    (164, [0.921884, 0.341098, 0.377376]),
    (173, [0.953099, 0.397563, 0.361438]),
    (181, [0.971582, 0.45421, 0.36103]),
    (189, [0.983485, 0.51328, 0.374198]),
    (199, [0.992196, 0.587502, 0.406299]),
    (211, [0.996775, 0.675541, 0.461314]),
    (225, [0.996727, 0.776795, 0.541039]),
    (241, [0.992089, 0.89147, 0.647116]),
    (255, [0.987053, 0.991438, 0.749504]),
];
/// matplotlib's `_plasma_data`: 22 of its 256 entries (entry index, r, g, b).
const PLASMA: [(u8, [f64; 3]); 22] = [
    (0, [0.050383, 0.029803, 0.527975]),
    (3, [0.086222, 0.026125, 0.542658]),
    (9, [0.140603, 0.021687, 0.566959]),
    (21, [0.227983, 0.016007, 0.604867]),
    (37, [0.331426, 0.006261, 0.641316]),
    (50, [0.41158, 0.000577, 0.65773]),
    (60, [0.471457, 0.005678, 0.659897]),
    (68, [0.517933, 0.021563, 0.654109]),
    (77, [0.568201, 0.055778, 0.639477]),
    (91, [0.640959, 0.116492, 0.602065]),
    (111, [0.731862, 0.205013, 0.531601]),
    (134, [0.819651, 0.306812, 0.448306]),
    (158, [0.896131, 0.415712, 0.366407]),
    (179, [0.949217, 0.517763, 0.295662]),
    (197, [0.980556, 0.613039, 0.234646]),
    (213, [0.993814, 0.704741, 0.183043]),
    (225, [0.992505, 0.777967, 0.152855]),
    (234, [0.984031, 0.835315, 0.142528]),
    (243, [0.968443, 0.894564, 0.147014]),
    (250, [0.951726, 0.941671, 0.152925]),
    (253, [0.944152, 0.961916, 0.146861]),
    (255, [0.940015, 0.975158, 0.131326]),
];
