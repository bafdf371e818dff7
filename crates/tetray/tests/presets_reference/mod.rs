//! Reference colour conversions for the preset tests, written apart from `tetray::presets`: matrix form,
//! CIE's exact ε and κ for CIELAB, Moreland's interpolation as his 2009 paper gives it in pseudo-code.
//! VTK's definitions fix the sRGB matrices and round the D65 white to (0.9505, 1, 1.089); we use those
//! numbers, since they are part of what "Lab in ParaView" means.
#![allow(dead_code)]

use std::f64::consts::PI;

const TO_XYZ: [[f64; 3]; 3] = [[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]];
const FROM_XYZ: [[f64; 3]; 3] = [[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]];
const WHITE: [f64; 3] = [0.9505, 1.0, 1.089];
const EPSILON: f64 = 216.0 / 24389.0;
const KAPPA: f64 = 24389.0 / 27.0;

fn mul(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2])
}

pub fn lab(rgb: [f64; 3]) -> [f64; 3] {
    let linear = rgb.map(|c| if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) });
    let xyz = mul(&TO_XYZ, linear);
    let f = |i: usize| {
        let t = xyz[i] / WHITE[i];
        if t > EPSILON {
            t.powf(1.0 / 3.0)
        } else {
            (KAPPA * t + 16.0) / 116.0
        }
    };
    let (fx, fy, fz) = (f(0), f(1), f(2));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

pub fn rgb(lab: [f64; 3]) -> [f64; 3] {
    let fy = (lab[0] + 16.0) / 116.0;
    let f = [lab[1] / 500.0 + fy, fy, fy - lab[2] / 200.0];
    let xyz = [0, 1, 2].map(|i| {
        let t3 = f[i].powi(3);
        WHITE[i] * if t3 > EPSILON { t3 } else { (116.0 * f[i] - 16.0) / KAPPA }
    });
    let c = mul(&FROM_XYZ, xyz).map(|c| if c <= 0.0031308 { 12.92 * c } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 });
    // Out of gamut: scale the brightest component down to 1, then cut negatives (VTK's rule).
    let top = c.iter().cloned().fold(f64::MIN, f64::max);
    let c = if top > 1.0 { c.map(|x| x / top) } else { c };
    c.map(|x| x.max(0.0))
}

pub fn lerp(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [0, 1, 2].map(|k| a[k] * (1.0 - t) + b[k] * t)
}

pub fn lab_interpolate(c1: [f64; 3], c2: [f64; 3], t: f64) -> [f64; 3] {
    rgb(lerp(lab(c1), lab(c2), t))
}

/// (M, s, h) of an RGB colour.
fn msh(c: [f64; 3]) -> [f64; 3] {
    let [l, a, b] = lab(c);
    let m = (l * l + a * a + b * b).sqrt();
    let s = if m > 0.001 { (l / m).acos() } else { 0.0 };
    let h = if s > 0.001 { b.atan2(a) } else { 0.0 };
    [m, s, h]
}

fn from_msh([m, s, h]: [f64; 3]) -> [f64; 3] {
    rgb([m * s.cos(), m * s.sin() * h.cos(), m * s.sin() * h.sin()])
}

fn adjust_hue([m, s, h]: [f64; 3], m_unsaturated: f64) -> f64 {
    if m >= m_unsaturated {
        h
    } else {
        let spin = s * (m_unsaturated.powi(2) - m * m).sqrt() / (m * s.sin());
        if h > -PI / 3.0 {
            h + spin
        } else {
            h - spin
        }
    }
}

/// Moreland's InterpolateColor (the paper's pseudo-code), plus the shorter hue arc.
pub fn moreland(c1: [f64; 3], c2: [f64; 3], t: f64) -> [f64; 3] {
    let (mut a, mut b, mut t) = (msh(c1), msh(c2), t);
    let mut dh = (a[2] - b[2]).abs();
    if dh > PI {
        dh = 2.0 * PI - dh;
    }
    if a[1] > 0.05 && b[1] > 0.05 && dh > 0.33 * PI {
        let mid = a[0].max(b[0]).max(88.0);
        if t < 0.5 {
            b = [mid, 0.0, 0.0];
            t *= 2.0;
        } else {
            a = [mid, 0.0, 0.0];
            t = 2.0 * t - 1.0;
        }
    }
    if a[1] < 0.05 && b[1] > 0.05 {
        a[2] = adjust_hue(b, a[0]);
    } else if b[1] < 0.05 && a[1] > 0.05 {
        b[2] = adjust_hue(a, b[0]);
    }
    if b[2] - a[2] > PI {
        a[2] += 2.0 * PI;
    } else if a[2] - b[2] > PI {
        b[2] += 2.0 * PI;
    }
    from_msh(lerp(a, b, t))
}

/// The largest per-channel difference.
pub fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max)
}

/// Piecewise interpolation of `(x, rgb)` points with `interp` between neighbours, clamped at the ends,
/// the upper side at a repeated x.
pub fn piecewise(points: &[(f64, [f64; 3])], x: f64, interp: impl Fn([f64; 3], [f64; 3], f64) -> [f64; 3]) -> [f64; 3] {
    let n = points.iter().filter(|p| p.0 <= x).count();
    if n == 0 {
        return points[0].1;
    }
    if n == points.len() {
        return points[n - 1].1;
    }
    let (a, b) = (points[n - 1], points[n]);
    interp(a.1, b.1, (x - a.0) / (b.0 - a.0))
}
