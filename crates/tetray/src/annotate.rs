//! Drawing into 8-bit RGBA images: a colour bar, a bounding-box outline, text, and the histogram plot of
//! `tetray tf auto`.
//!
//! Buffers are row-major from the top-left, 4 bytes per pixel, straight (not premultiplied) alpha, as
//! [`crate::image::Image::to_rgba8`] returns them; every function panics if `rgba.len()` is not
//! `width * height * 4`. Colours are `[r, g, b, a]` and are composited *over* what is there. Coordinates
//! are continuous pixels: pixel `(i, j)` covers `[i, i + 1) x [j, j + 1)` (its centre is `(i + 0.5, j +
//! 0.5)`), the convention of [`crate::frame::Frame::ray_at`], so [`project`] puts a world point where the
//! renderer draws it. Anything outside the image is clipped.
//!
//! Text uses the 5x7 cell of the X11 "misc-fixed" font `5x7` (`-Misc-Fixed-Medium-R-Normal--7-70-75-75-C-50`,
//! shipped by X.Org and Debian's `xfonts-base`), whose BDF says `COPYRIGHT "Public domain font. Share and
//! enjoy."`; its glyphs for ASCII 32 to 126 are [`FONT_5X7`], one byte per row, bit 4 the leftmost
//! column. Other characters are drawn as `?`.
//!
//! For the lead: after `let mut rgba = rendered.image.to_rgba8(background);`
//! ```ignore
//! annotate::draw_colorbar(&mut rgba, w, h, &built.display, built.range, built.log, &field_name);
//! annotate::draw_bounds(&mut rgba, w, h, &settings.camera, &scene.mesh.bounds(), [255, 255, 255, 160]);
//! annotate::write_png(&path, &rgba, w, h)?;
//! ```

use crate::camera::{dot, sub, Camera, Projection};
use crate::frame::ImageSize;
use crate::histogram::{Histogram, LogScale};
use crate::mesh::Bounds;
use crate::transfer::TransferFunction;
use std::path::Path;

/// Glyph cell width and height of [`FONT_5X7`], and the advance from one character to the next.
pub const GLYPH_WIDTH: u32 = 5;
pub const GLYPH_HEIGHT: u32 = 7;
pub const GLYPH_ADVANCE: u32 = 6;

/// An RGBA buffer with its size, to draw into.
pub struct Canvas<'a> {
    pub rgba: &'a mut [u8],
    pub width: u32,
    pub height: u32,
}

fn to_u8(x: f64) -> u8 {
    (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

/// An engine colour (RGB in [0, 1]) as an opaque 8-bit colour, rounded as the PNG writer rounds.
pub fn rgb8(rgb: [f64; 3]) -> [u8; 4] {
    [to_u8(rgb[0]), to_u8(rgb[1]), to_u8(rgb[2]), 255]
}

impl<'a> Canvas<'a> {
    /// Wraps a buffer; panics unless it holds `width * height` RGBA pixels.
    pub fn new(rgba: &'a mut [u8], width: u32, height: u32) -> Canvas<'a> {
        assert_eq!(rgba.len(), width as usize * height as usize * 4, "the RGBA buffer does not match {width}x{height}");
        Canvas { rgba, width, height }
    }

    /// Composites `color` over pixel `(x, y)`; outside the image nothing happens.
    pub fn blend(&mut self, x: i64, y: i64, color: [u8; 4]) {
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 {
            return;
        }
        let i = (y as usize * self.width as usize + x as usize) * 4;
        let px = &mut self.rgba[i..i + 4];
        let sa = color[3] as f64 / 255.0;
        if sa >= 1.0 {
            px.copy_from_slice(&color);
            return;
        }
        let da = px[3] as f64 / 255.0;
        let oa = sa + da * (1.0 - sa);
        if oa <= 0.0 {
            return;
        }
        for k in 0..3 {
            let c = (color[k] as f64 * sa + px[k] as f64 * da * (1.0 - sa)) / oa;
            px[k] = (c + 0.5).min(255.0) as u8;
        }
        px[3] = (oa * 255.0 + 0.5) as u8;
    }

    /// Fills the rectangle of `w x h` pixels whose top-left pixel is `(x, y)`.
    pub fn fill_rect(&mut self, x: i64, y: i64, w: i64, h: i64, color: [u8; 4]) {
        let (x0, y0) = (x.max(0), y.max(0));
        let (x1, y1) = ((x + w).min(self.width as i64), (y + h).min(self.height as i64));
        for py in y0..y1 {
            for px in x0..x1 {
                self.blend(px, py, color);
            }
        }
    }

    /// A one-pixel line from `p0` to `p1` (continuous pixel coordinates), clipped to the image; every
    /// pixel the segment passes through at half-pixel steps is drawn once, both end pixels included.
    pub fn line(&mut self, p0: [f64; 2], p1: [f64; 2], color: [u8; 4]) {
        let (w, h) = (self.width as f64, self.height as f64);
        let Some((a, b)) = clip_segment(p0, p1, [0.0, 0.0], [w, h]) else { return };
        let steps = ((b[0] - a[0]).abs().max((b[1] - a[1]).abs()) * 2.0).ceil() as usize + 1;
        let mut last = None;
        for i in 0..=steps {
            let t = i as f64 / steps as f64;
            let x = ((a[0] + t * (b[0] - a[0])).floor() as i64).min(self.width as i64 - 1);
            let y = ((a[1] + t * (b[1] - a[1])).floor() as i64).min(self.height as i64 - 1);
            if last != Some((x, y)) {
                self.blend(x, y, color);
                last = Some((x, y));
            }
        }
    }

    /// Draws `text` with its top-left corner at pixel `(x, y)`, each font pixel a `scale x scale` block;
    /// returns the width drawn ([`text_width`]).
    pub fn text(&mut self, x: i64, y: i64, text: &str, color: [u8; 4], scale: u32) -> u32 {
        let s = scale.max(1) as i64;
        for (n, ch) in text.chars().enumerate() {
            let glyph = glyph(ch);
            let gx = x + n as i64 * GLYPH_ADVANCE as i64 * s;
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..GLYPH_WIDTH as i64 {
                    if bits >> (GLYPH_WIDTH as i64 - 1 - col) & 1 == 1 {
                        self.fill_rect(gx + col * s, y + row as i64 * s, s, s, color);
                    }
                }
            }
        }
        text_width(text, scale)
    }
}

/// The glyph of `ch` in [`FONT_5X7`] (`?` for characters it lacks).
pub fn glyph(ch: char) -> &'static [u8; 7] {
    let code = ch as u32;
    let index = if (32..127).contains(&code) { code - 32 } else { '?' as u32 - 32 };
    &FONT_5X7[index as usize]
}

/// Width in pixels of `text` drawn at `scale` (no trailing gap).
pub fn text_width(text: &str, scale: u32) -> u32 {
    let n = text.chars().count() as u32;
    if n == 0 {
        0
    } else {
        (n * GLYPH_ADVANCE - 1) * scale.max(1)
    }
}

/// Clips the segment to the box `[lo, hi]` (Liang-Barsky); `None` when nothing of it is inside.
fn clip_segment(p0: [f64; 2], p1: [f64; 2], lo: [f64; 2], hi: [f64; 2]) -> Option<([f64; 2], [f64; 2])> {
    if !(p0.iter().chain(p1.iter()).all(|c| c.is_finite())) {
        return None;
    }
    let d = [p1[0] - p0[0], p1[1] - p0[1]];
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for k in 0..2 {
        for (p, q) in [(-d[k], p0[k] - lo[k]), (d[k], hi[k] - p0[k])] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    Some(([p0[0] + t0 * d[0], p0[1] + t0 * d[1]], [p0[0] + t1 * d[0], p0[1] + t1 * d[1]]))
}

/// A short tick label: up to 4 significant digits, scientific notation below 1e-3 and from 1e5 up.
pub fn format_tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    let trim = |s: String| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    if (1e-3..1e5).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        let s = trim(format!("{v:.decimals$}"));
        if s == "-0" {
            "0".into()
        } else {
            s
        }
    } else {
        let s = format!("{v:.3e}");
        let (mantissa, exponent) = s.split_once('e').unwrap_or((&s, "0"));
        format!("{}e{}", trim(mantissa.to_string()), exponent)
    }
}

/// Where [`draw_colorbar`] put things, in pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct ColorbarLayout {
    /// The colour strip: left, top, width, height (the height is odd, so its middle row is `u` = 0.5).
    pub bar: [u32; 4],
    /// Each tick's row (at the bar's edge) and its label.
    pub ticks: Vec<(u32, String)>,
    /// The title's top-left pixel and its text.
    pub title: ([u32; 2], String),
    /// The font scale used.
    pub scale: u32,
}

/// How [`draw_colorbar_with`] draws.
#[derive(Clone, Debug, PartialEq)]
pub struct ColorbarStyle {
    /// Text, tick and frame colour.
    pub text: [u8; 4],
    /// A panel behind the bar and its labels, or none.
    pub backdrop: Option<[u8; 4]>,
    /// Font scale; `None`: 1 below 512 pixels, then one more per 256.
    pub scale: Option<u32>,
    /// Number of ticks (at least 2); `None`: 5, 3 or 2, as the height allows.
    pub ticks: Option<usize>,
}

impl Default for ColorbarStyle {
    fn default() -> Self {
        ColorbarStyle { text: [255, 255, 255, 255], backdrop: Some([0, 0, 0, 110]), scale: None, ticks: None }
    }
}

/// Draws a vertical colour bar at the right edge: the transfer function's colours from `u` = 0 (bottom)
/// to 1 (top), ticks labelled with the scalar values of `range` (logarithmic positions when `log`), and
/// `label` (the field name) above it. `tf` is the transfer function as the user wrote it (over
/// logarithmic `u` when `log`). Returns where it drew, or `None` when the image is under 32x32.
pub fn draw_colorbar(
    rgba: &mut [u8],
    width: u32,
    height: u32,
    tf: &TransferFunction,
    range: (f64, f64),
    log: bool,
    label: &str,
) -> Option<ColorbarLayout> {
    draw_colorbar_with(rgba, width, height, tf, range, log, label, &ColorbarStyle::default())
}

/// [`draw_colorbar`] with a style.
#[allow(clippy::too_many_arguments)]
pub fn draw_colorbar_with(
    rgba: &mut [u8],
    width: u32,
    height: u32,
    tf: &TransferFunction,
    range: (f64, f64),
    log: bool,
    label: &str,
    style: &ColorbarStyle,
) -> Option<ColorbarLayout> {
    let mut canvas = Canvas::new(rgba, width, height);
    if width < 32 || height < 32 {
        return None;
    }
    let small = width.min(height);
    let scale = style.scale.unwrap_or(1 + small.saturating_sub(256) / 256).max(1);
    let char_h = GLYPH_HEIGHT * scale;
    let margin = (small / 64).max(3);
    let gap = 2 * scale;
    let tick_len = 3 * scale;
    // Half a line more than the title needs: the top tick's label is centred on the bar's top edge.
    let title_h = char_h + char_h / 2 + 2 * gap;
    let mut bar_h = ((height as f64 * 0.6) as u32).min(height.saturating_sub(2 * margin + title_h + char_h));
    if bar_h % 2 == 0 {
        bar_h = bar_h.saturating_sub(1);
    }
    if bar_h < 9 {
        return None;
    }
    let bar_w = (small / 40).max(4);
    let n_ticks = style.ticks.unwrap_or(if bar_h >= 10 * char_h {
        5
    } else if bar_h >= 4 * char_h {
        3
    } else {
        2
    });
    let n_ticks = n_ticks.max(2);
    let value_at = |u: f64| {
        if log {
            LogScale::new(range.0, range.1).map_or(f64::NAN, |l| l.value(u))
        } else {
            range.0 + u * (range.1 - range.0)
        }
    };
    let labels: Vec<String> = (0..n_ticks).map(|k| format_tick(value_at(k as f64 / (n_ticks - 1) as f64))).collect();
    let label_w = labels.iter().map(|l| text_width(l, scale)).max().unwrap_or(0);
    let block_w = bar_w + tick_len + gap + label_w;
    if block_w + 2 * margin > width {
        return None;
    }
    let bar_x = width - margin - block_w;
    let bar_y = (height - bar_h + title_h) / 2;
    let mut title = if log { format!("{label} (log)") } else { label.to_string() };
    let max_chars = ((width - 2 * margin) / (GLYPH_ADVANCE * scale)) as usize;
    if title.chars().count() > max_chars {
        title = title.chars().take(max_chars.saturating_sub(1)).collect::<String>() + "~";
    }
    let title_w = text_width(&title, scale);
    let title_x = (width - margin).saturating_sub(title_w).min(bar_x);
    let title_y = bar_y - title_h + gap;
    if let Some(backdrop) = style.backdrop {
        let left = title_x.min(bar_x) as i64 - gap as i64 - 1;
        let top = title_y as i64 - gap as i64;
        let right = (width - margin + gap) as i64;
        let bottom = (bar_y + bar_h) as i64 + (char_h / 2 + gap) as i64 + 1;
        canvas.fill_rect(left, top, right - left, bottom - top, backdrop);
    }
    for row in 0..bar_h {
        let u = 1.0 - (row as f64 + 0.5) / bar_h as f64;
        canvas.fill_rect(bar_x as i64, (bar_y + row) as i64, bar_w as i64, 1, rgb8(tf.color_at(u)));
    }
    // A frame just outside the strip.
    let (x0, y0, x1, y1) =
        (bar_x as f64 - 0.5, bar_y as f64 - 0.5, (bar_x + bar_w) as f64 + 0.5, (bar_y + bar_h) as f64 + 0.5);
    let frame = [style.text[0], style.text[1], style.text[2], style.text[3] / 2];
    for (a, b) in [([x0, y0], [x1, y0]), ([x1, y0], [x1, y1]), ([x1, y1], [x0, y1]), ([x0, y1], [x0, y0])] {
        canvas.line(a, b, frame);
    }
    let mut ticks = Vec::with_capacity(n_ticks);
    for (k, text) in labels.into_iter().enumerate() {
        let u = k as f64 / (n_ticks - 1) as f64;
        let row = bar_y + ((1.0 - u) * (bar_h - 1) as f64).round() as u32;
        canvas.fill_rect((bar_x + bar_w) as i64, row as i64, tick_len as i64, scale as i64, style.text);
        let ty = (row as i64 - (char_h / 2) as i64).clamp(0, (height - char_h) as i64);
        canvas.text((bar_x + bar_w + tick_len + gap) as i64, ty, &text, style.text, scale);
        ticks.push((row, text));
    }
    canvas.text(title_x as i64, title_y as i64, &title, style.text, scale);
    Some(ColorbarLayout { bar: [bar_x, bar_y, bar_w, bar_h], ticks, title: ([title_x, title_y], title), scale })
}

/// The 12 edges of a box as pairs of corner indices; corner `i` takes the maximum in x when bit 0 of `i`
/// is set, in y for bit 1, in z for bit 2 (see [`box_corners`]).
pub const BOX_EDGES: [[usize; 2]; 12] =
    [[0, 1], [2, 3], [4, 5], [6, 7], [0, 2], [1, 3], [4, 6], [5, 7], [0, 4], [1, 5], [2, 6], [3, 7]];

/// The 8 corners of `bounds` in [`BOX_EDGES`]' order.
pub fn box_corners(bounds: &Bounds) -> [[f64; 3]; 8] {
    std::array::from_fn(|i| [0, 1, 2].map(|k| if i >> k & 1 == 1 { bounds.max[k] } else { bounds.min[k] }))
}

/// Draws the 12 edges between 8 corners already projected to pixels (corner order of [`box_corners`]).
pub fn draw_box_outline(rgba: &mut [u8], width: u32, height: u32, corners_px: &[[f64; 2]; 8], color: [u8; 4]) {
    let mut canvas = Canvas::new(rgba, width, height);
    for [a, b] in BOX_EDGES {
        canvas.line(corners_px[a], corners_px[b], color);
    }
}

/// View-space coordinates of a world point (x right, y up, z along the view direction from the eye).
fn view_coordinates(camera: &Camera, p: [f64; 3]) -> [f64; 3] {
    let [right, up, forward] = camera.basis();
    let d = sub(p, camera.position);
    [dot(d, right), dot(d, up), dot(d, forward)]
}

fn view_to_pixel(camera: &Camera, size: ImageSize, v: [f64; 3]) -> [f64; 2] {
    let (w, h) = (size.width as f64, size.height as f64);
    let (x, y, pixel) = match camera.projection {
        Projection::Perspective { view_angle_deg } => {
            (v[0] / v[2], v[1] / v[2], 2.0 * (0.5 * view_angle_deg).to_radians().tan() / h)
        }
        Projection::Orthographic { parallel_scale } => (v[0], v[1], 2.0 * parallel_scale / h),
    };
    [x / pixel + 0.5 * w, 0.5 * h - y / pixel]
}

/// Where the renderer draws world point `p` (continuous pixels from the top-left), or `None` when a
/// perspective camera has it behind the eye.
pub fn project(camera: &Camera, size: ImageSize, p: [f64; 3]) -> Option<[f64; 2]> {
    let v = view_coordinates(camera, p);
    if matches!(camera.projection, Projection::Perspective { .. })
        && v[2].partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
    {
        return None;
    }
    Some(view_to_pixel(camera, size, v))
}

/// Draws the outline of `bounds` as `camera` sees it. Edges passing behind a perspective eye are cut at
/// a near plane in front of it, so a camera inside the box still gets the visible parts.
pub fn draw_bounds(rgba: &mut [u8], width: u32, height: u32, camera: &Camera, bounds: &Bounds, color: [u8; 4]) {
    let size = ImageSize { width, height };
    let corners = box_corners(bounds).map(|p| view_coordinates(camera, p));
    let perspective = matches!(camera.projection, Projection::Perspective { .. });
    let near = 1e-6 * bounds.diagonal().max(f64::MIN_POSITIVE);
    let mut canvas = Canvas::new(rgba, width, height);
    for [i, j] in BOX_EDGES {
        let (mut a, mut b) = (corners[i], corners[j]);
        if perspective {
            if a[2] < near && b[2] < near {
                continue;
            }
            let cut = |p: [f64; 3], q: [f64; 3]| {
                let t = (near - p[2]) / (q[2] - p[2]);
                [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1]), near]
            };
            if a[2] < near {
                a = cut(a, b);
            } else if b[2] < near {
                b = cut(b, a);
            }
        }
        canvas.line(view_to_pixel(camera, size, a), view_to_pixel(camera, size, b), color);
    }
}

/// Encodes an RGBA buffer as a PNG.
pub fn encode_png(rgba: &[u8], width: u32, height: u32) -> Vec<u8> {
    assert_eq!(rgba.len(), width as usize * height as usize * 4, "the RGBA buffer does not match {width}x{height}");
    let mut bytes = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut bytes, width, height);
        encoder.set_color(png::ColorType::Rgba);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().expect("PNG header into memory");
        writer.write_image_data(rgba).expect("PNG data into memory");
    }
    bytes
}

/// Writes an RGBA buffer as a PNG, atomically ([`crate::image::write_atomically`]).
pub fn write_png(path: &Path, rgba: &[u8], width: u32, height: u32) -> Result<(), crate::image::WriteError> {
    crate::image::write_atomically(path, &encode_png(rgba, width, height))
}

/// A picture of a histogram with a transfer function: bars of the logarithm of each bin's weight (grey),
/// the opacity curve scaled to its maximum (orange), the colours in a strip below, the range under it,
/// and `label` with the largest opacity at the top. `tf` is over the histogram's `u`.
pub fn histogram_plot(histogram: &Histogram, tf: &TransferFunction, label: &str, width: u32, height: u32) -> Vec<u8> {
    let mut rgba = vec![0u8; width as usize * height as usize * 4];
    let mut c = Canvas::new(&mut rgba, width, height);
    c.fill_rect(0, 0, width as i64, height as i64, [24, 24, 30, 255]);
    let text = [230, 230, 230, 255];
    let (ml, mr, mt) = (8i64, 8i64, 16i64);
    let strip_h = 10i64;
    let mb = strip_h + 22;
    let (pw, ph) = (width as i64 - ml - mr, height as i64 - mt - mb);
    if pw < 8 || ph < 8 {
        return rgba;
    }
    let max_o = tf.opacity_nodes().iter().map(|n| n.opacity).fold(0.0, f64::max);
    let mut title = format!("{label}   log(volume) per bin; opacity (max {})", format_tick(max_o));
    let fits = (pw.max(0) as u32 / GLYPH_ADVANCE) as usize;
    if title.chars().count() > fits {
        // Keep the end (the opacity scale), cut the start of the label.
        let tail: String =
            title.chars().rev().take(fits.saturating_sub(1)).collect::<Vec<_>>().into_iter().rev().collect();
        title = format!("~{tail}");
    }
    c.text(ml, 4, &title, text, 1);
    c.fill_rect(ml, mt, pw, ph, [36, 36, 44, 255]);
    let positive = histogram.counts.iter().cloned().filter(|&x| x > 0.0);
    let (min_pos, max_c) = positive.fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
    let bins = histogram.bins();
    if max_c > 0.0 {
        let norm = (1.0 + max_c / min_pos).ln();
        for (b, &count) in histogram.counts.iter().enumerate() {
            if count <= 0.0 {
                continue;
            }
            let frac = (1.0 + count / min_pos).ln() / norm;
            let x0 = ml + (b as i64 * pw) / bins as i64;
            let x1 = (ml + ((b as i64 + 1) * pw) / bins as i64).max(x0 + 1);
            let bar = (frac * ph as f64).round().max(1.0) as i64;
            c.fill_rect(x0, mt + ph - bar, x1 - x0, bar, [140, 140, 155, 255]);
        }
    }
    if max_o > 0.0 {
        let at = |x: i64| {
            let u = (x - ml) as f64 / (pw - 1).max(1) as f64;
            [x as f64 + 0.5, (mt + ph) as f64 - 0.5 - (tf.opacity_at(u) / max_o) * (ph - 1) as f64]
        };
        for x in ml..ml + pw - 1 {
            let (a, b) = (at(x), at(x + 1));
            c.line(a, b, [255, 160, 40, 255]);
            c.line([a[0], a[1] - 1.0], [b[0], b[1] - 1.0], [255, 160, 40, 255]);
        }
    }
    for x in 0..pw {
        let u = x as f64 / (pw - 1).max(1) as f64;
        c.fill_rect(ml + x, mt + ph + 2, 1, strip_h, rgb8(tf.color_at(u)));
    }
    let (lo, hi) = histogram.range;
    let y = mt + ph + 2 + strip_h + 3;
    c.text(ml, y, &format_tick(lo), text, 1);
    let hi_text = format_tick(hi);
    c.text(ml + pw - text_width(&hi_text, 1) as i64, y, &hi_text, text, 1);
    if histogram.log {
        let mid = "log scale";
        c.text(ml + (pw - text_width(mid, 1) as i64) / 2, y, mid, text, 1);
    }
    rgba
}

/// The X11 misc-fixed 5x7 font (public domain), ASCII 32 (' ') to 126 ('~'): 7 rows per glyph, top row
/// first, bit 4 the leftmost of 5 columns. Extracted from Debian's xfonts-base 5x7.pcf with pcf2bdf.
pub const FONT_5X7: [[u8; 7]; 95] = [
    [0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00], // ' '
    [0x04, 0x04, 0x04, 0x04, 0x00, 0x04, 0x00], // '!'
    [0x0a, 0x0a, 0x0a, 0x00, 0x00, 0x00, 0x00], // '"'
    [0x00, 0x0a, 0x1f, 0x0a, 0x1f, 0x0a, 0x00], // '#'
    [0x00, 0x0e, 0x14, 0x0e, 0x05, 0x0e, 0x00], // '$'
    [0x10, 0x12, 0x04, 0x08, 0x12, 0x02, 0x00], // '%'
    [0x00, 0x08, 0x14, 0x08, 0x14, 0x0a, 0x00], // '&'
    [0x04, 0x04, 0x04, 0x00, 0x00, 0x00, 0x00], // "'"
    [0x04, 0x08, 0x08, 0x08, 0x08, 0x04, 0x00], // '('
    [0x08, 0x04, 0x04, 0x04, 0x04, 0x08, 0x00], // ')'
    [0x00, 0x0a, 0x04, 0x0e, 0x04, 0x0a, 0x00], // '*'
    [0x00, 0x04, 0x04, 0x1f, 0x04, 0x04, 0x00], // '+'
    [0x00, 0x00, 0x00, 0x00, 0x06, 0x04, 0x08], // ','
    [0x00, 0x00, 0x00, 0x1e, 0x00, 0x00, 0x00], // '-'
    [0x00, 0x00, 0x00, 0x00, 0x0c, 0x0c, 0x00], // '.'
    [0x00, 0x02, 0x04, 0x08, 0x10, 0x00, 0x00], // '/'
    [0x04, 0x0a, 0x0a, 0x0a, 0x0a, 0x04, 0x00], // '0'
    [0x04, 0x0c, 0x04, 0x04, 0x04, 0x0e, 0x00], // '1'
    [0x0c, 0x12, 0x02, 0x04, 0x08, 0x1e, 0x00], // '2'
    [0x1e, 0x02, 0x0c, 0x02, 0x12, 0x0c, 0x00], // '3'
    [0x04, 0x0c, 0x14, 0x1e, 0x04, 0x04, 0x00], // '4'
    [0x1e, 0x10, 0x1c, 0x02, 0x12, 0x0c, 0x00], // '5'
    [0x0c, 0x10, 0x1c, 0x12, 0x12, 0x0c, 0x00], // '6'
    [0x1e, 0x02, 0x04, 0x04, 0x08, 0x08, 0x00], // '7'
    [0x0c, 0x12, 0x0c, 0x12, 0x12, 0x0c, 0x00], // '8'
    [0x0c, 0x12, 0x12, 0x0e, 0x02, 0x0c, 0x00], // '9'
    [0x00, 0x0c, 0x0c, 0x00, 0x0c, 0x0c, 0x00], // ':'
    [0x00, 0x0c, 0x0c, 0x00, 0x0c, 0x08, 0x10], // ';'
    [0x00, 0x02, 0x04, 0x08, 0x04, 0x02, 0x00], // '<'
    [0x00, 0x00, 0x1e, 0x00, 0x1e, 0x00, 0x00], // '='
    [0x00, 0x08, 0x04, 0x02, 0x04, 0x08, 0x00], // '>'
    [0x04, 0x0a, 0x02, 0x04, 0x00, 0x04, 0x00], // '?'
    [0x0c, 0x12, 0x16, 0x16, 0x10, 0x0c, 0x00], // '@'
    [0x0c, 0x12, 0x12, 0x1e, 0x12, 0x12, 0x00], // 'A'
    [0x1c, 0x12, 0x1c, 0x12, 0x12, 0x1c, 0x00], // 'B'
    [0x0c, 0x12, 0x10, 0x10, 0x12, 0x0c, 0x00], // 'C'
    [0x1c, 0x12, 0x12, 0x12, 0x12, 0x1c, 0x00], // 'D'
    [0x1e, 0x10, 0x1c, 0x10, 0x10, 0x1e, 0x00], // 'E'
    [0x1e, 0x10, 0x1c, 0x10, 0x10, 0x10, 0x00], // 'F'
    [0x0c, 0x12, 0x10, 0x16, 0x12, 0x0e, 0x00], // 'G'
    [0x12, 0x12, 0x1e, 0x12, 0x12, 0x12, 0x00], // 'H'
    [0x0e, 0x04, 0x04, 0x04, 0x04, 0x0e, 0x00], // 'I'
    [0x02, 0x02, 0x02, 0x02, 0x12, 0x0c, 0x00], // 'J'
    [0x12, 0x14, 0x18, 0x18, 0x14, 0x12, 0x00], // 'K'
    [0x10, 0x10, 0x10, 0x10, 0x10, 0x1e, 0x00], // 'L'
    [0x12, 0x1e, 0x1e, 0x12, 0x12, 0x12, 0x00], // 'M'
    [0x12, 0x1a, 0x1a, 0x16, 0x16, 0x12, 0x00], // 'N'
    [0x0c, 0x12, 0x12, 0x12, 0x12, 0x0c, 0x00], // 'O'
    [0x1c, 0x12, 0x12, 0x1c, 0x10, 0x10, 0x00], // 'P'
    [0x0c, 0x12, 0x12, 0x12, 0x1a, 0x0c, 0x02], // 'Q'
    [0x1c, 0x12, 0x12, 0x1c, 0x14, 0x12, 0x00], // 'R'
    [0x0c, 0x12, 0x08, 0x04, 0x12, 0x0c, 0x00], // 'S'
    [0x0e, 0x04, 0x04, 0x04, 0x04, 0x04, 0x00], // 'T'
    [0x12, 0x12, 0x12, 0x12, 0x12, 0x0c, 0x00], // 'U'
    [0x12, 0x12, 0x12, 0x12, 0x0c, 0x0c, 0x00], // 'V'
    [0x12, 0x12, 0x12, 0x1e, 0x1e, 0x12, 0x00], // 'W'
    [0x12, 0x12, 0x0c, 0x0c, 0x12, 0x12, 0x00], // 'X'
    [0x0a, 0x0a, 0x0a, 0x04, 0x04, 0x04, 0x00], // 'Y'
    [0x1e, 0x02, 0x04, 0x08, 0x10, 0x1e, 0x00], // 'Z'
    [0x0e, 0x08, 0x08, 0x08, 0x08, 0x0e, 0x00], // '['
    [0x00, 0x10, 0x08, 0x04, 0x02, 0x00, 0x00], // '\\'
    [0x0e, 0x02, 0x02, 0x02, 0x02, 0x0e, 0x00], // ']'
    [0x04, 0x0a, 0x00, 0x00, 0x00, 0x00, 0x00], // '^'
    [0x00, 0x00, 0x00, 0x00, 0x00, 0x1e, 0x00], // '_'
    [0x08, 0x04, 0x00, 0x00, 0x00, 0x00, 0x00], // '`'
    [0x00, 0x00, 0x0e, 0x12, 0x16, 0x0a, 0x00], // 'a'
    [0x10, 0x10, 0x1c, 0x12, 0x12, 0x1c, 0x00], // 'b'
    [0x00, 0x00, 0x0c, 0x10, 0x10, 0x0c, 0x00], // 'c'
    [0x02, 0x02, 0x0e, 0x12, 0x12, 0x0e, 0x00], // 'd'
    [0x00, 0x00, 0x0c, 0x16, 0x18, 0x0c, 0x00], // 'e'
    [0x04, 0x0a, 0x08, 0x1c, 0x08, 0x08, 0x00], // 'f'
    [0x00, 0x00, 0x0e, 0x12, 0x0c, 0x10, 0x0e], // 'g'
    [0x10, 0x10, 0x1c, 0x12, 0x12, 0x12, 0x00], // 'h'
    [0x04, 0x00, 0x0c, 0x04, 0x04, 0x0e, 0x00], // 'i'
    [0x02, 0x00, 0x02, 0x02, 0x02, 0x0a, 0x04], // 'j'
    [0x10, 0x10, 0x14, 0x18, 0x14, 0x12, 0x00], // 'k'
    [0x0c, 0x04, 0x04, 0x04, 0x04, 0x0e, 0x00], // 'l'
    [0x00, 0x00, 0x14, 0x1e, 0x12, 0x12, 0x00], // 'm'
    [0x00, 0x00, 0x1c, 0x12, 0x12, 0x12, 0x00], // 'n'
    [0x00, 0x00, 0x0c, 0x12, 0x12, 0x0c, 0x00], // 'o'
    [0x00, 0x00, 0x1c, 0x12, 0x12, 0x1c, 0x10], // 'p'
    [0x00, 0x00, 0x0e, 0x12, 0x12, 0x0e, 0x02], // 'q'
    [0x00, 0x00, 0x1c, 0x12, 0x10, 0x10, 0x00], // 'r'
    [0x00, 0x00, 0x0e, 0x18, 0x06, 0x1c, 0x00], // 's'
    [0x08, 0x08, 0x1c, 0x08, 0x08, 0x06, 0x00], // 't'
    [0x00, 0x00, 0x12, 0x12, 0x12, 0x0e, 0x00], // 'u'
    [0x00, 0x00, 0x0a, 0x0a, 0x0a, 0x04, 0x00], // 'v'
    [0x00, 0x00, 0x12, 0x12, 0x1e, 0x1e, 0x00], // 'w'
    [0x00, 0x00, 0x12, 0x0c, 0x0c, 0x12, 0x00], // 'x'
    [0x00, 0x00, 0x12, 0x12, 0x0a, 0x04, 0x08], // 'y'
    [0x00, 0x00, 0x1e, 0x04, 0x08, 0x1e, 0x00], // 'z'
    [0x02, 0x04, 0x0c, 0x04, 0x04, 0x02, 0x00], // '{'
    [0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x00], // '|'
    [0x08, 0x04, 0x06, 0x04, 0x04, 0x08, 0x00], // '}'
    [0x0a, 0x14, 0x00, 0x00, 0x00, 0x00, 0x00], // '~'
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Orbit;

    fn pixel(rgba: &[u8], width: u32, x: u32, y: u32) -> [u8; 4] {
        let i = (y as usize * width as usize + x as usize) * 4;
        rgba[i..i + 4].try_into().unwrap()
    }

    #[test]
    fn colour_bar_shows_the_transfer_function_and_its_labels() {
        let tf = TransferFunction::default_viridis();
        let (w, h) = (200, 160);
        let mut rgba = vec![0u8; w as usize * h as usize * 4];
        let layout = draw_colorbar(&mut rgba, w, h, &tf, (0.25, 4.0), false, "density").unwrap();
        let [bx, by, bw, bh] = layout.bar;
        assert_eq!(bh % 2, 1);
        assert!(bx + bw <= w && by + bh <= h);
        // The middle row is u = 0.5, the top row near 1, the bottom row near 0.
        assert_eq!(pixel(&rgba, w, bx + bw / 2, by + bh / 2), rgb8(tf.color_at(0.5)));
        assert_eq!(pixel(&rgba, w, bx, by), rgb8(tf.color_at(1.0 - 0.5 / bh as f64)));
        assert_eq!(pixel(&rgba, w, bx + bw - 1, by + bh - 1), rgb8(tf.color_at(0.5 / bh as f64)));
        // Tick labels for the ends of the range, top tick at the top of the bar.
        assert_eq!(layout.ticks.first().unwrap().1, "0.25");
        assert_eq!(layout.ticks.last().unwrap().1, "4");
        assert_eq!(layout.ticks.last().unwrap().0, by);
        assert_eq!(layout.ticks.first().unwrap().0, by + bh - 1);
        // Text pixels where the title is: white strokes inside its box, and the title names the field.
        let ([tx, ty], title) = &layout.title;
        assert_eq!(title, "density");
        let white = (0..7).flat_map(|dy| (0..text_width(title, 1)).map(move |dx| (tx + dx, ty + dy)));
        let lit = white.filter(|&(x, y)| pixel(&rgba, w, x, y) == [255, 255, 255, 255]).count();
        assert!(lit > 20, "{lit} title pixels");
        // Left of the panel nothing was touched.
        assert_eq!(pixel(&rgba, w, 5, h / 2), [0, 0, 0, 0]);
        // A logarithmic bar labels logarithmic positions and says so.
        let mut rgba = vec![0u8; w as usize * h as usize * 4];
        let layout = draw_colorbar(&mut rgba, w, h, &tf, (0.01, 100.0), true, "p").unwrap();
        let labels: Vec<&str> = layout.ticks.iter().map(|t| t.1.as_str()).collect();
        assert_eq!(labels, ["0.01", "0.1", "1", "10", "100"]);
        assert_eq!(layout.title.1, "p (log)");
        // Too small an image gets no bar, and no change.
        let mut tiny = vec![7u8; 20 * 20 * 4];
        assert!(draw_colorbar(&mut tiny, 20, 20, &tf, (0.0, 1.0), false, "x").is_none());
        assert!(tiny.iter().all(|&b| b == 7));
    }

    #[test]
    fn lines_pass_through_the_corners_and_clip() {
        let (w, h) = (64, 48);
        let mut rgba = vec![0u8; w as usize * h as usize * 4];
        let corners: [[f64; 2]; 8] = [
            [10.2, 10.7],
            [50.5, 12.1],
            [12.9, 40.3],
            [48.4, 38.6],
            [20.5, 5.5],
            [58.0, 8.0],
            [-30.0, 30.0], // off the image: its edges are clipped
            [55.5, 47.9],
        ];
        draw_box_outline(&mut rgba, w, h, &corners, [255, 0, 0, 255]);
        for (i, c) in corners.iter().enumerate() {
            if c[0] >= 0.0 && c[1] >= 0.0 {
                assert_eq!(pixel(&rgba, w, c[0] as u32, c[1] as u32), [255, 0, 0, 255], "corner {i}");
            }
        }
        // The middle of edge 0-1 is drawn; a point off every edge is not.
        let m = [0.5 * (corners[0][0] + corners[1][0]), 0.5 * (corners[0][1] + corners[1][1])];
        assert_eq!(pixel(&rgba, w, m[0] as u32, m[1] as u32), [255, 0, 0, 255]);
        assert_eq!(pixel(&rgba, w, 30, 25), [0, 0, 0, 0]);
        // The clipped edge 2-6 reaches the left border at its crossing.
        let t = (0.0 - corners[2][0]) / (corners[6][0] - corners[2][0]);
        let y = corners[2][1] + t * (corners[6][1] - corners[2][1]);
        assert_eq!(pixel(&rgba, w, 0, y as u32), [255, 0, 0, 255]);
        // Lines wholly outside, or with non-finite ends, draw nothing.
        let mut blank = vec![0u8; w as usize * h as usize * 4];
        let mut c = Canvas::new(&mut blank, w, h);
        c.line([-5.0, -5.0], [-1.0, 100.0], [255; 4]);
        c.line([f64::NAN, 1.0], [3.0, 3.0], [255; 4]);
        assert!(blank.iter().all(|&b| b == 0));
    }

    #[test]
    fn alpha_is_composited_over_straight_rgba() {
        let mut px = vec![0u8, 0, 0, 0, 0, 0, 255, 255];
        let mut c = Canvas::new(&mut px, 2, 1);
        c.blend(0, 0, [200, 100, 50, 128]);
        c.blend(1, 0, [255, 0, 0, 128]);
        c.blend(5, 0, [255; 4]);
        assert_eq!(&px[..4], &[200, 100, 50, 128]);
        assert_eq!(&px[4..], &[128, 0, 127, 255]);
    }

    #[test]
    fn the_outline_encloses_the_rendered_volume() {
        let mesh = crate::structured::default_dataset_with_size([10, 8, 6]);
        let bounds = mesh.bounds();
        let scene = crate::Scene::new(mesh).unwrap();
        for orbit in [Orbit::default(), Orbit { orthographic: true, azimuth_deg: 70.0, ..Orbit::default() }] {
            let camera = Camera::orbit(&bounds, &orbit).unwrap();
            let size = ImageSize { width: 80, height: 60 };
            let mut settings = crate::RenderSettings::new(camera, size);
            settings.transfer = TransferFunction::parse_paper_format("0 1 1 1 50\n255 1 1 1 50\n").unwrap();
            let image = scene.render(&settings, Default::default()).unwrap().image;
            let px: Vec<[f64; 2]> = box_corners(&bounds).iter().map(|&p| project(&camera, size, p).unwrap()).collect();
            let (x0, x1) = px.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[0]), b.max(p[0])));
            let (y0, y1) = px.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[1]), b.max(p[1])));
            let mut lit = 0;
            for y in 0..size.height {
                for x in 0..size.width {
                    if image.pixels[(y * size.width + x) as usize][3] > 0.5 {
                        lit += 1;
                        let (cx, cy) = (x as f64 + 0.5, y as f64 + 0.5);
                        assert!(cx >= x0 && cx <= x1 && cy >= y0 && cy <= y1, "pixel ({x}, {y}) outside the box");
                    }
                }
            }
            assert!(lit > 200);
            // The box is tight: the volume reaches near each side of the projected box.
            let mut rgba = image.to_rgba8(crate::image::Background::Transparent);
            draw_bounds(&mut rgba, size.width, size.height, &camera, &bounds, [255, 0, 0, 255]);
            assert!(rgba.chunks(4).filter(|p| p == &[255, 0, 0, 255]).count() > 100);
        }
    }

    #[test]
    fn a_camera_inside_the_box_still_gets_its_visible_edges() {
        let bounds = Bounds { min: [-1.0; 3], max: [1.0; 3] };
        let p = Projection::Perspective { view_angle_deg: 60.0 };
        let camera = Camera::look_at([0.0, 0.0, 0.9], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0], p).unwrap();
        let (w, h) = (64, 64);
        let mut rgba = vec![0u8; w as usize * h as usize * 4];
        draw_bounds(&mut rgba, w, h, &camera, &bounds, [0, 255, 0, 255]);
        // The far face's square is in view.
        let c = project(&camera, ImageSize { width: w, height: h }, [1.0, 1.0, -1.0]).unwrap();
        assert_eq!(pixel(&rgba, w, c[0] as u32, c[1] as u32), [0, 255, 0, 255]);
        assert!(project(&camera, ImageSize { width: w, height: h }, [1.0, 1.0, 1.0]).is_none());
    }

    #[test]
    fn ticks_font_and_plot() {
        assert_eq!(format_tick(0.0), "0");
        assert_eq!(format_tick(0.125), "0.125");
        assert_eq!(format_tick(1.0), "1");
        assert_eq!(format_tick(-2.5), "-2.5");
        assert_eq!(format_tick(12345.678), "12346");
        assert_eq!(format_tick(1.5e-5), "1.5e-5");
        assert_eq!(format_tick(2.0e7), "2e7");
        assert_eq!(format_tick(0.333333333), "0.3333");
        assert_eq!(glyph('A'), &[0x0c, 0x12, 0x12, 0x1e, 0x12, 0x12, 0x00]);
        assert_eq!(glyph('\u{e9}'), glyph('?'));
        assert_eq!(text_width("ab", 2), 22);
        let values: Vec<f64> = (0..1000).map(|i| (i as f64 / 999.0).powi(3)).collect();
        let hist = Histogram::new(&values, None, (0.0, 1.0), 64, false).unwrap();
        let tf = TransferFunction::default_viridis();
        let rgba = histogram_plot(&hist, &tf, "x", 320, 160);
        assert_eq!(rgba.len(), 320 * 160 * 4);
        assert!(rgba.chunks(4).any(|p| p == [255, 160, 40, 255]), "opacity curve");
        assert!(rgba.chunks(4).any(|p| p == [140, 140, 155, 255]), "histogram bars");
        assert!(rgba.chunks(4).any(|p| p == rgb8(tf.color_at(0.0))), "colour strip");
        let png = encode_png(&rgba, 320, 160);
        assert_eq!(&png[1..4], b"PNG");
    }
}
