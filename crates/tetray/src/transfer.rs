//! Piecewise-linear transfer functions: scalar -> colour (RGB) and opacity.
//!
//! Node positions are in normalised scalar units `u` in [0, 1]: the data value `s` maps to
//! `u = (s - lo) / (hi - lo)` for the scalar range `[lo, hi]` (the data's range unless the user fixes one).
//! Outside the first and last node the end values hold. Colour and opacity have separate node lists (the
//! paper's file format gives both at the same positions; ParaView's presets do not), and the exact
//! integrator splits each segment at every node of either list.
//!
//! Opacity is an extinction coefficient per *unit distance*: a region of opacity `o` and thickness `d`
//! lets `exp(-o d / unit_distance)` of the light through. The unit distance defaults to the mesh's
//! bounding-box diagonal / 100, like VTK's scalar opacity unit distance, so a transfer function looks the
//! same on meshes of any size.

use std::fmt;

/// One colour node: position `u` and RGB in [0, 1].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColorNode {
    pub u: f64,
    pub rgb: [f64; 3],
}

/// One opacity node: position `u` and opacity (extinction per unit distance, >= 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OpacityNode {
    pub u: f64,
    pub opacity: f64,
}

/// A transfer function with validated, sorted nodes.
#[derive(Clone, Debug, PartialEq)]
pub struct TransferFunction {
    color: Vec<ColorNode>,
    opacity: Vec<OpacityNode>,
    /// Every node position of either list, sorted and without repeats: where segments are split.
    breakpoints: Vec<f64>,
    /// Colour and opacity at both ends of each interval between breakpoints, taken from inside it:
    /// `intervals[k]` spans `breakpoints[k - 1]..breakpoints[k]`; 0 and `len` are the constant ends. Inside
    /// an interval both are linear, so the integrator interpolates here instead of searching the nodes.
    intervals: Vec<Interval>,
}

/// Colour and opacity at the two ends of an interval between breakpoints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    pub u: [f64; 2],
    pub rgb: [[f64; 3]; 2],
    pub opacity: [f64; 2],
    /// Width and end-to-end differences, once (the same values the formula would compute each time).
    width: f64,
    rgb_delta: [f64; 3],
    opacity_delta: f64,
}

/// See [`Interval::parts`].
pub(crate) struct IntervalParts {
    pub u0: f64,
    pub width: f64,
    pub rgb0: [f64; 3],
    pub rgb_delta: [f64; 3],
    pub opacity0: f64,
    pub opacity_delta: f64,
}

impl Interval {
    fn new(u: [f64; 2], rgb: [[f64; 3]; 2], opacity: [f64; 2]) -> Interval {
        Interval {
            u,
            rgb,
            opacity,
            width: u[1] - u[0],
            rgb_delta: [0, 1, 2].map(|k| rgb[1][k] - rgb[0][k]),
            opacity_delta: opacity[1] - opacity[0],
        }
    }

    /// What [`Interval::at`] computes from: the start, the width, the start's colour and opacity and
    /// their end-to-end differences (for vector code that must compute the same values).
    pub(crate) fn parts(&self) -> IntervalParts {
        IntervalParts {
            u0: self.u[0],
            width: self.width,
            rgb0: self.rgb[0],
            rgb_delta: self.rgb_delta,
            opacity0: self.opacity[0],
            opacity_delta: self.opacity_delta,
        }
    }

    /// Colour and opacity at `u` inside the interval; its ends give the end values exactly.
    #[inline]
    pub fn at(&self, u: f64) -> ([f64; 3], f64) {
        if !(self.width > 0.0) {
            return (self.rgb[0], self.opacity[0]);
        }
        let w = ((u - self.u[0]) / self.width).clamp(0.0, 1.0);
        ([0, 1, 2].map(|k| self.rgb[0][k] + w * self.rgb_delta[k]), self.opacity[0] + w * self.opacity_delta)
    }
}

/// Why a transfer function was rejected; `line` is 1-based when the nodes came from a file.
#[derive(Clone, Debug, PartialEq)]
pub struct TransferFunctionError {
    pub line: Option<usize>,
    pub message: String,
}

impl fmt::Display for TransferFunctionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "line {line}: {}", self.message),
            None => f.write_str(&self.message),
        }
    }
}
impl std::error::Error for TransferFunctionError {}

fn tf_error(line: Option<usize>, message: impl Into<String>) -> TransferFunctionError {
    TransferFunctionError { line, message: message.into() }
}

impl TransferFunction {
    /// Builds a transfer function. Node positions must be finite and non-decreasing (two nodes at the
    /// same position make a step), colours in [0, 1], opacities finite and >= 0, each list non-empty.
    pub fn new(color: Vec<ColorNode>, opacity: Vec<OpacityNode>) -> Result<Self, TransferFunctionError> {
        if color.is_empty() || opacity.is_empty() {
            return Err(tf_error(None, "a transfer function needs at least one colour node and one opacity node"));
        }
        for (i, n) in color.iter().enumerate() {
            if !n.u.is_finite() {
                return Err(tf_error(None, format!("colour node {i} has a non-finite position {}", n.u)));
            }
            if n.rgb.iter().any(|c| !(0.0..=1.0).contains(c)) {
                return Err(tf_error(
                    None,
                    format!("colour node {i} has {:?}; colour components must be in [0, 1]", n.rgb),
                ));
            }
        }
        for (i, n) in opacity.iter().enumerate() {
            if !n.u.is_finite() {
                return Err(tf_error(None, format!("opacity node {i} has a non-finite position {}", n.u)));
            }
            if !(n.opacity.is_finite() && n.opacity >= 0.0) {
                return Err(tf_error(
                    None,
                    format!("opacity node {i} has opacity {}; it must be finite and >= 0", n.opacity),
                ));
            }
        }
        if color.windows(2).any(|w| w[1].u < w[0].u) || opacity.windows(2).any(|w| w[1].u < w[0].u) {
            return Err(tf_error(None, "node positions must be in non-decreasing order"));
        }
        let mut breakpoints: Vec<f64> = color.iter().map(|n| n.u).chain(opacity.iter().map(|n| n.u)).collect();
        breakpoints.sort_by(f64::total_cmp);
        breakpoints.dedup();
        let mut tf = TransferFunction { color, opacity, breakpoints, intervals: Vec::new() };
        let bps = &tf.breakpoints;
        let constant = |u: f64, above: bool| {
            let (rgb, o) = tf.sample(u, above);
            Interval::new([u, u], [rgb, rgb], [o, o])
        };
        let mut intervals = vec![constant(bps[0], false)];
        for k in 1..bps.len() {
            let (lo, hi) = (tf.sample(bps[k - 1], true), tf.sample(bps[k], false));
            intervals.push(Interval::new([bps[k - 1], bps[k]], [lo.0, hi.0], [lo.1, hi.1]));
        }
        intervals.push(constant(bps[bps.len() - 1], true));
        tf.intervals = intervals;
        Ok(tf)
    }

    /// Reads the seed paper's format: one node per line, `scalar r g b opacity`, the scalar in [0, 255]
    /// (the data range scaled to 0..255), r g b in [0, 1], opacity per unit distance. `#` starts a comment.
    pub fn parse_paper_format(text: &str) -> Result<Self, TransferFunctionError> {
        let mut color = Vec::new();
        let mut opacity = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let content = raw.split('#').next().unwrap_or("").trim();
            if content.is_empty() {
                continue;
            }
            let numbers: Vec<f64> = content
                .split_whitespace()
                .map(|w| w.parse::<f64>().map_err(|_| tf_error(Some(line), format!("'{w}' is not a number"))))
                .collect::<Result<_, _>>()?;
            let [s, r, g, b, o] = numbers[..] else {
                return Err(tf_error(
                    Some(line),
                    format!("expected 5 numbers 'scalar r g b opacity', found {}", numbers.len()),
                ));
            };
            if !(0.0..=255.0).contains(&s) {
                return Err(tf_error(Some(line), format!("scalar {s} is outside [0, 255]")));
            }
            if let Some(prev) = color.last().map(|n: &ColorNode| n.u * 255.0) {
                if s < prev {
                    return Err(tf_error(
                        Some(line),
                        format!("scalar {s} comes after {prev}; nodes must be in increasing order"),
                    ));
                }
            }
            if [r, g, b].iter().any(|c| !(0.0..=1.0).contains(c)) {
                return Err(tf_error(Some(line), format!("colour ({r}, {g}, {b}) must have components in [0, 1]")));
            }
            if !(o.is_finite() && o >= 0.0) {
                return Err(tf_error(Some(line), format!("opacity {o} must be finite and >= 0")));
            }
            color.push(ColorNode { u: s / 255.0, rgb: [r, g, b] });
            opacity.push(OpacityNode { u: s / 255.0, opacity: o });
        }
        if color.is_empty() {
            return Err(tf_error(None, "the transfer function file has no nodes"));
        }
        TransferFunction::new(color, opacity)
    }

    /// Writes the paper's format (colour and opacity sampled at every breakpoint).
    pub fn to_paper_format(&self) -> String {
        let mut out = String::from("# tetray transfer function: scalar(0..255) r g b opacity\n");
        for &u in &self.breakpoints {
            // A step has two values at one position: write the side below, then the side above.
            let (below, above) = (self.sample(u, false), self.sample(u, true));
            let sides = if below == above { vec![above] } else { vec![below, above] };
            for (c, o) in sides {
                out += &format!("{} {} {} {} {}\n", u * 255.0, c[0], c[1], c[2], o);
            }
        }
        out
    }

    /// The built-in default: viridis colours with an opacity ramp that leaves the lowest quarter of the range
    /// clear (usually free stream or background) and grows towards the top.
    pub fn default_viridis() -> Self {
        // Viridis (van der Walt & Smith, matplotlib) sampled at 9 points; linear RGB interpolation between
        // them stays within 0.01 of the original map.
        const VIRIDIS: [[f64; 3]; 9] = [
            [0.267004, 0.004874, 0.329415],
            [0.282623, 0.140926, 0.457517],
            [0.253935, 0.265254, 0.529983],
            [0.206756, 0.371758, 0.553117],
            [0.163625, 0.471133, 0.558148],
            [0.127568, 0.566949, 0.550556],
            [0.134692, 0.658636, 0.517649],
            [0.266941, 0.748751, 0.440573],
            [0.993248, 0.906157, 0.143936],
        ];
        let color = VIRIDIS.iter().enumerate().map(|(i, &rgb)| ColorNode { u: i as f64 / 8.0, rgb }).collect();
        let opacity = vec![
            OpacityNode { u: 0.0, opacity: 0.0 },
            OpacityNode { u: 0.25, opacity: 0.0 },
            OpacityNode { u: 0.6, opacity: 0.8 },
            OpacityNode { u: 1.0, opacity: 6.0 },
        ];
        TransferFunction::new(color, opacity).expect("the built-in nodes are valid")
    }

    pub fn color_nodes(&self) -> &[ColorNode] {
        &self.color
    }
    pub fn opacity_nodes(&self) -> &[OpacityNode] {
        &self.opacity
    }
    /// Node positions of both lists, sorted, without repeats.
    pub fn breakpoints(&self) -> &[f64] {
        &self.breakpoints
    }
    /// The intervals between breakpoints (see the field's doc): `breakpoints().len() + 1` of them.
    pub fn intervals(&self) -> &[Interval] {
        &self.intervals
    }

    /// Colour and opacity at `u`, approaching from above (`from_above`) or below: at a step (two nodes at
    /// the same position) the two sides differ.
    pub fn sample(&self, u: f64, from_above: bool) -> ([f64; 3], f64) {
        (
            eval_piecewise(
                &self.color,
                u,
                from_above,
                |n| n.u,
                |n| n.rgb,
                |a, b, w| [0, 1, 2].map(|k| a[k] + w * (b[k] - a[k])),
            ),
            eval_piecewise(&self.opacity, u, from_above, |n| n.u, |n| n.opacity, |a, b, w| a + w * (b - a)),
        )
    }

    /// Colour at normalised scalar `u` (clamped to the end nodes).
    pub fn color_at(&self, u: f64) -> [f64; 3] {
        self.sample(u, true).0
    }

    /// Opacity at normalised scalar `u` (clamped to the end nodes).
    pub fn opacity_at(&self, u: f64) -> f64 {
        self.sample(u, true).1
    }
}

fn eval_piecewise<N: Copy, V: Copy>(
    nodes: &[N],
    u: f64,
    from_above: bool,
    pos: impl Fn(&N) -> f64,
    val: impl Fn(&N) -> V,
    lerp: impl Fn(V, V, f64) -> V,
) -> V {
    let i = if from_above { nodes.partition_point(|n| pos(n) <= u) } else { nodes.partition_point(|n| pos(n) < u) };
    if i == 0 {
        return val(&nodes[0]);
    }
    if i == nodes.len() {
        return val(&nodes[nodes.len() - 1]);
    }
    let (a, b) = (&nodes[i - 1], &nodes[i]);
    lerp(val(a), val(b), (u - pos(a)) / (pos(b) - pos(a)))
}

/// How data values reach the transfer function: the scalar range and the opacity unit distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScalarMapping {
    pub lo: f64,
    pub hi: f64,
    /// Distance (world units) over which opacity 1 attenuates light by a factor e.
    pub unit_distance: f64,
}

impl ScalarMapping {
    /// Normalised scalar `u` of data value `s`. A range of zero width maps everything to 0.
    #[inline]
    pub fn normalise(&self, s: f64) -> f64 {
        let width = self.hi - self.lo;
        if width > 0.0 {
            (s - self.lo) / width
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_format_round_trip_and_interpolation() {
        let tf =
            TransferFunction::parse_paper_format("# c\n0 0 0 0 0\n127.5 1 0.5 0 2 # mid\n\n255 1 1 1 4\n").unwrap();
        assert_eq!(tf.breakpoints(), &[0.0, 0.5, 1.0]);
        assert_eq!(tf.color_at(0.25), [0.5, 0.25, 0.0]);
        assert_eq!(tf.opacity_at(0.75), 3.0);
        assert_eq!(tf.opacity_at(-1.0), 0.0);
        assert_eq!(tf.opacity_at(2.0), 4.0);
        let again = TransferFunction::parse_paper_format(&tf.to_paper_format()).unwrap();
        assert_eq!(again, tf);
    }

    #[test]
    fn paper_format_errors_name_the_line() {
        let e = TransferFunction::parse_paper_format("0 0 0 0 0\n10 1 1 x 1\n").unwrap_err();
        assert_eq!(e.line, Some(2));
        assert!(e.to_string().contains("'x' is not a number"), "{e}");
        let e = TransferFunction::parse_paper_format("0 0 0 0\n").unwrap_err();
        assert!(e.to_string().contains("line 1: expected 5 numbers"), "{e}");
        let e = TransferFunction::parse_paper_format("300 0 0 0 0\n").unwrap_err();
        assert!(e.to_string().contains("outside [0, 255]"), "{e}");
        let e = TransferFunction::parse_paper_format("10 0 0 0 0\n5 0 0 0 0\n").unwrap_err();
        assert_eq!(e.line, Some(2));
        let e = TransferFunction::parse_paper_format("0 0 2 0 0\n").unwrap_err();
        assert!(e.to_string().contains("[0, 1]"), "{e}");
        let e = TransferFunction::parse_paper_format("0 0 0 0 -1\n").unwrap_err();
        assert!(e.to_string().contains(">= 0"), "{e}");
        assert!(TransferFunction::parse_paper_format("# nothing\n").is_err());
    }

    #[test]
    fn steps_survive_a_round_trip() {
        let tf = TransferFunction::parse_paper_format("0 0 0 0 0\n100 0 0 0 0.5\n100 1 1 1 2\n255 1 1 1 1\n").unwrap();
        let again = TransferFunction::parse_paper_format(&tf.to_paper_format()).unwrap();
        for u in [0.2, 99.9 / 255.0, 100.1 / 255.0, 0.9] {
            assert_eq!(again.sample(u, true), tf.sample(u, true), "at {u}");
        }
    }

    #[test]
    fn step_nodes_are_allowed() {
        let tf = TransferFunction::parse_paper_format("0 0 0 0 0\n100 0 0 0 0\n100 1 1 1 1\n255 1 1 1 1\n").unwrap();
        assert_eq!(tf.opacity_at(99.0 / 255.0), 0.0);
        assert_eq!(tf.opacity_at(101.0 / 255.0), 1.0);
    }
}
