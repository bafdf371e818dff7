//! ParaView preset import against independent references: real presets from ParaView's
//! `Remoting/Views/ColorMaps.json` (and vtk.js's copy of it, `ColorMaps.json` of
//! `Sources/Rendering/Core/ColorTransferFunction`), sampled by tetray and compared on 10^4 points with
//! this test's own CIELAB and Msh conversions (`presets_reference`), and synthetic presets for what
//! ParaView's own presets rarely use (HSV, opacity points, steps).

mod presets_reference;

use presets_reference as reference;
use tetray::presets::{self, ColorSpace, Preset, SAMPLING_TOLERANCE};

/// Real presets, with ParaView's keys and values (reformatted onto fewer lines).
const PARAVIEW_PRESETS: &str = r#"[
  {
    "ColorSpace": "Diverging",
    "Name": "Cool to Warm",
    "NanColor": [1, 1, 0],
    "DefaultMap": true,
    "RGBPoints": [0, 0.23137254902, 0.298039215686, 0.752941176471,
                  0.5, 0.865, 0.865, 0.865,
                  1, 0.705882352941, 0.0156862745098, 0.149019607843]
  },
  {
    "ColorSpace": "Lab",
    "Creator": "Francesca Samsel",
    "Name": "Cool to Warm (Extended)",
    "DefaultMap": true,
    "NanColor": [0.25, 0, 0],
    "RGBPoints": [0, 0, 0, 0.34902, 0.03125, 0.039216, 0.062745, 0.380392, 0.0625, 0.062745, 0.117647, 0.411765,
      0.09375, 0.090196, 0.184314, 0.45098, 0.125, 0.12549, 0.262745, 0.501961, 0.15625, 0.160784, 0.337255, 0.541176,
      0.1875, 0.2, 0.396078, 0.568627, 0.21875, 0.239216, 0.454902, 0.6, 0.25, 0.286275, 0.521569, 0.65098,
      0.28125, 0.337255, 0.592157, 0.701961, 0.3125, 0.388235, 0.654902, 0.74902, 0.34375, 0.466667, 0.737255, 0.819608,
      0.375, 0.572549, 0.819608, 0.878431, 0.40625, 0.654902, 0.866667, 0.909804, 0.4375, 0.752941, 0.917647, 0.941176,
      0.46875, 0.823529, 0.956863, 0.968627, 0.5, 0.988235, 0.960784, 0.901961, 0.5, 0.941176, 0.984314, 0.988235,
      0.52, 0.988235, 0.945098, 0.85098, 0.54, 0.980392, 0.898039, 0.784314, 0.5625, 0.968627, 0.835294, 0.698039,
      0.59375, 0.94902, 0.733333, 0.588235, 0.625, 0.929412, 0.65098, 0.509804, 0.65625, 0.909804, 0.564706, 0.435294,
      0.6875, 0.878431, 0.458824, 0.352941, 0.71875, 0.839216, 0.388235, 0.286275, 0.75, 0.760784, 0.294118, 0.211765,
      0.78125, 0.701961, 0.211765, 0.168627, 0.8125, 0.65098, 0.156863, 0.129412, 0.84375, 0.6, 0.094118, 0.094118,
      0.875, 0.54902, 0.066667, 0.098039, 0.90625, 0.501961, 0.05098, 0.12549, 0.9375, 0.45098, 0.054902, 0.172549,
      0.96875, 0.4, 0.054902, 0.192157, 1, 0.34902, 0.070588, 0.211765]
  },
  {
    "ColorSpace": "RGB",
    "Name": "Black-Body Radiation",
    "DefaultMap": true,
    "NanColor": [0, 0.498039215686, 1],
    "RGBPoints": [0, 0, 0, 0, 0.4, 0.901960784314, 0, 0, 0.8, 0.901960784314, 0.901960784314, 0, 1, 1, 1, 1]
  },
  {
    "ColorSpace": "RGB",
    "Name": "X Ray",
    "DefaultMap": true,
    "NanColor": [1, 0, 0],
    "RGBPoints": [0, 1, 1, 1, 1, 0, 0, 0]
  },
  {
    "ColorSpace": "RGB",
    "Name": "Rainbow Desaturated",
    "NanColor": [1, 1, 0],
    "RGBPoints": [0, 0.278431372549, 0.278431372549, 0.858823529412, 0.143, 0, 0, 0.360784313725,
      0.285, 0, 1, 1, 0.429, 0, 0.501960784314, 0, 0.571, 1, 1, 0, 0.714, 1, 0.380392156863, 0,
      0.857, 0.419607843137, 0, 0, 1, 0.878431372549, 0.301960784314, 0.301960784314]
  },
  {
    "ColorSpace": "RGB",
    "Name": "Cold and Hot",
    "NanColor": [1, 1, 0],
    "RGBPoints": [0, 0, 1, 1, 0.45, 0, 0, 1, 0.5, 0, 0, 0.501960784314, 0.55, 1, 0, 0, 1, 1, 1, 0]
  },
  {
    "ColorSpace": "RGB",
    "Name": "Grayscale-DICOM-sigmoid",
    "NanColor": [1, 0, 0],
    "BelowRangeColor": [0, 0, 0],
    "AboveRangeColor": [1, 1, 1],
    "RGBPoints": [-1, 0.01798620996209156, 0.01798620996209156, 0.01798620996209156,
      -0.8666666666666667, 0.030275691986950463, 0.030275691986950463, 0.030275691986950463,
      -0.7333333333333334, 0.05053016223541345, 0.05053016223541345, 0.05053016223541345,
      -0.6, 0.08317269649392238, 0.08317269649392238, 0.08317269649392238,
      -0.4666666666666667, 0.13392788832407365, 0.13392788832407365, 0.13392788832407365,
      -0.33333333333333337, 0.2086085273260449, 0.2086085273260449, 0.2086085273260449,
      -0.19999999999999996, 0.31002551887238755, 0.31002551887238755, 0.31002551887238755,
      -0.06666666666666665, 0.4337256058045608, 0.4337256058045608, 0.4337256058045608,
      0.06666666666666665, 0.5662743941954392, 0.5662743941954392, 0.5662743941954392,
      0.19999999999999996, 0.6899744811276125, 0.6899744811276125, 0.6899744811276125,
      0.33333333333333326, 0.791391472673955, 0.791391472673955, 0.791391472673955,
      0.46666666666666656, 0.8660721116759263, 0.8660721116759263, 0.8660721116759263,
      0.6000000000000001, 0.9168273035060777, 0.9168273035060777, 0.9168273035060777,
      0.7333333333333334, 0.9494698377645865, 0.9494698377645865, 0.9494698377645865,
      0.8666666666666667, 0.9697243080130495, 0.9697243080130495, 0.9697243080130495,
      1, 0.9820137900379085, 0.9820137900379085, 0.9820137900379085]
  }
]"#;

fn all() -> Vec<Preset> {
    presets::parse_paraview(PARAVIEW_PRESETS).unwrap()
}

fn named(name: &str) -> Preset {
    presets::select_preset(all(), Some(name)).unwrap()
}

/// The reference colour of `preset` at u in [0, 1] (x mapped over the preset's range).
fn reference_color(p: &Preset, u: f64) -> [f64; 3] {
    let (lo, hi) = p.range();
    let x = lo + u * (hi - lo);
    reference::piecewise(&p.rgb_points, x, |a, b, t| match p.color_space {
        ColorSpace::Rgb => reference::lerp(a, b, t),
        ColorSpace::Lab => reference::lab_interpolate(a, b, t),
        ColorSpace::Diverging => reference::moreland(a, b, t),
        other => panic!("no reference for {other:?}"),
    })
}

/// Largest difference between the sampled transfer function and `reference` on 10^4 + 1 points, skipping
/// points within 1e-9 of a step.
fn worst(p: &Preset, reference: impl Fn(f64) -> [f64; 3]) -> f64 {
    let tf = p.transfer_function();
    let steps: Vec<f64> = p.rgb_points.windows(2).filter(|w| w[0].0 == w[1].0).map(|w| p.to_u(w[0].0)).collect();
    (0..=10000)
        .map(|k| k as f64 / 10000.0)
        .filter(|u| steps.iter().all(|s| (u - s).abs() > 1e-9))
        .map(|u| reference::distance(tf.color_at(u), reference(u)))
        .fold(0.0, f64::max)
}

#[test]
fn every_real_preset_is_within_the_bound_of_its_reference() {
    let presets = all();
    assert_eq!(presets.len(), 7);
    for p in &presets {
        let own = worst(p, |u| {
            let (lo, hi) = p.range();
            p.color_at(lo + u * (hi - lo))
        });
        assert!(own <= SAMPLING_TOLERANCE, "{}: {own} from its own interpolation", p.name);
        // The reference conversions differ from VTK's in the last digits of CIELAB's constants.
        let independent = worst(p, |u| reference_color(p, u));
        assert!(independent <= SAMPLING_TOLERANCE + 1e-4, "{}: {independent} from the reference", p.name);
        let nodes = p.transfer_function().color_nodes().len();
        assert!(nodes <= 4 * p.rgb_points.len() + 64, "{}: {nodes} nodes for {} points", p.name, p.rgb_points.len());
    }
}

#[test]
fn known_colours_of_real_presets() {
    let close = |a: [f64; 3], b: [f64; 3]| reference::distance(a, b) <= 1e-9;
    // Cool to Warm: its grey midpoint and ends exactly, Moreland's blues in between.
    let tf = named("Cool to Warm").transfer_function();
    assert!(close(tf.color_at(0.5), [0.865; 3]));
    assert!(close(tf.color_at(0.0), [0.23137254902, 0.298039215686, 0.752941176471]));
    assert!(close(tf.color_at(1.0), [0.705882352941, 0.0156862745098, 0.149019607843]));
    let quarter = tf.color_at(0.25).map(|c| (255.0 * c).round());
    assert!(quarter[2] > quarter[1] && quarter[1] > quarter[0], "{quarter:?} is a light blue");
    // Cool to Warm (Extended) has a step at 0.5: both sides are kept.
    let p = named("cool to warm (extended)");
    assert_eq!(p.color_space, ColorSpace::Lab);
    let tf = p.transfer_function();
    assert!(close(tf.sample(0.5, false).0, [0.988235, 0.960784, 0.901961]));
    assert!(close(tf.sample(0.5, true).0, [0.941176, 0.984314, 0.988235]));
    // X Ray runs from white down to black, linearly.
    let tf = named("X Ray").transfer_function();
    assert!(close(tf.color_at(0.25), [0.75; 3]));
    assert_eq!(tf.color_nodes().len(), 2);
    // The DICOM sigmoid spans [-1, 1]: u = 0.5 is x = 0, halfway between its two middle points.
    let p = named("Grayscale-DICOM-sigmoid");
    assert_eq!(p.range(), (-1.0, 1.0));
    let tf = p.transfer_function();
    assert!(close(tf.color_at(0.5), [0.5; 3]));
    assert!(close(tf.color_at(0.0), [0.01798620996209156; 3]));
    // NanColor is kept for the caller.
    assert_eq!(named("Black-Body Radiation").nan_color, Some([0.0, 0.498039215686, 1.0]));
}

#[test]
fn hsv_goes_the_plain_or_the_wrapped_way() {
    let preset = |space: &str, extra: &str| {
        let json =
            format!(r#"{{"Name": "h", "ColorSpace": "{space}", {extra} "RGBPoints": [0, 0, 0, 1, 1, 1, 0, 0]}}"#);
        presets::select_preset(presets::parse_paraview(&json).unwrap(), None).unwrap()
    };
    // Blue (hue 2/3) to red (hue 0): plainly through cyan, green and yellow, wrapped through magenta.
    let plain = preset("HSV", "");
    let wrapped = preset("Wrapped HSV", "");
    let flagged = preset("HSV", r#""HSVWrap": true,"#);
    for (p, mid, third) in [(&plain, [0.0, 1.0, 0.0], [0.0, 1.0, 1.0]), (&wrapped, [1.0, 0.0, 1.0], [0.5, 0.0, 1.0])] {
        let tf = p.transfer_function();
        assert!(reference::distance(tf.color_at(0.5), mid) <= SAMPLING_TOLERANCE, "{:?}", tf.color_at(0.5));
        // Hue is linear in u: a quarter of the way is hue 2/3 - 1/6 (cyan) or 2/3 + 1/12 (violet).
        let q = tf.color_at(0.25);
        assert!(reference::distance(q, third) <= SAMPLING_TOLERANCE, "{:?} vs {third:?}", q);
        // Against an exact HSV evaluation everywhere.
        let w = worst(p, |u| {
            let h = if p.color_space == (ColorSpace::Hsv { wrap: true }) {
                2.0 / 3.0 + u / 3.0
            } else {
                2.0 / 3.0 * (1.0 - u)
            };
            hue_to_rgb(h.rem_euclid(1.0))
        });
        assert!(w <= SAMPLING_TOLERANCE, "{:?}: {w}", p.color_space);
    }
    assert_eq!(flagged.color_space, ColorSpace::Hsv { wrap: true });
}

/// A fully saturated, full-value colour of hue `h` in [0, 1).
fn hue_to_rgb(h: f64) -> [f64; 3] {
    let f = |n: f64| {
        let k = (n + 6.0 * h) % 6.0;
        1.0 - (k.min(4.0 - k).clamp(0.0, 1.0))
    };
    [f(5.0), f(3.0), f(1.0)]
}

#[test]
fn opacity_points_follow_vtk_piecewise_function() {
    let json = r#"{"Name": "o", "ColorSpace": "RGB", "RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1],
        "Points": [0, 0, 0.5, 0,  0.25, 0.4, 0.3, 0.6,  0.6, 1, 0.5, 1,  1, 0.2, 0.5, 0]}"#;
    let p = presets::select_preset(presets::parse_paraview(json).unwrap(), None).unwrap();
    let tf = p.transfer_function();
    // Linear with the default midpoint; the curve's value at its midpoint is the average; a step at the
    // midpoint with sharpness 1.
    assert!((tf.opacity_at(0.125) - 0.2).abs() < 1e-12);
    let mid = 0.25 + 0.3 * 0.35;
    assert!((tf.opacity_at(mid) - 0.7).abs() <= SAMPLING_TOLERANCE, "{}", tf.opacity_at(mid));
    assert!((tf.opacity_at(0.79) - 1.0).abs() <= SAMPLING_TOLERANCE);
    assert_eq!(tf.opacity_at(0.81), 0.2);
    assert_eq!(tf.sample(0.8, false).1, 1.0);
    assert_eq!(tf.sample(0.8, true).1, 0.2);
    // Everywhere within the bound of vtkPiecewiseFunction (as this test writes it out).
    let vtk = |x: f64| {
        let pts = &p.opacity_points;
        let i = pts.iter().filter(|q| q.x <= x).count().clamp(1, pts.len() - 1) - 1;
        let (a, b) = (pts[i], pts[i + 1]);
        vtk_piecewise((x - a.x) / (b.x - a.x), a.y, b.y, a.midpoint, a.sharpness)
    };
    let worst = (0..=10000)
        .map(|k| k as f64 / 10000.0)
        .filter(|x| (x - 0.8).abs() > 1e-9)
        .map(|x| (tf.opacity_at(x) - vtk(x)).abs())
        .fold(0.0, f64::max);
    assert!(worst <= SAMPLING_TOLERANCE, "{worst}");
}

/// vtkPiecewiseFunction::GetTable's formula for one interval.
fn vtk_piecewise(s: f64, y1: f64, y2: f64, midpoint: f64, sharpness: f64) -> f64 {
    let m = midpoint.clamp(0.00001, 0.99999);
    let s = if s < m { 0.5 * s / m } else { 0.5 + 0.5 * (s - m) / (1.0 - m) };
    if sharpness > 0.99 {
        return if s < 0.5 { y1 } else { y2 };
    }
    if sharpness < 0.01 {
        return y1 + s * (y2 - y1);
    }
    let e = 1.0 + 10.0 * sharpness;
    let s = if s < 0.5 {
        0.5 * (2.0 * s).powf(e)
    } else if s > 0.5 {
        1.0 - 0.5 * (2.0 * (1.0 - s)).powf(e)
    } else {
        s
    };
    let slope = (1.0 - sharpness) * (y2 - y1);
    let v = (2.0 * s.powi(3) - 3.0 * s * s + 1.0) * y1
        + (-2.0 * s.powi(3) + 3.0 * s * s) * y2
        + (s.powi(3) - 2.0 * s * s + s) * slope
        + (s.powi(3) - s * s) * slope;
    v.clamp(y1.min(y2), y1.max(y2))
}

#[test]
fn step_colour_space_holds_each_points_colour() {
    let json = r#"{"Name": "s", "ColorSpace": "Step", "RGBPoints": [0, 1, 0, 0, 0.5, 0, 1, 0, 1, 0, 0, 1]}"#;
    let tf = presets::select_preset(presets::parse_paraview(json).unwrap(), None).unwrap().transfer_function();
    assert_eq!(tf.color_at(0.49), [1.0, 0.0, 0.0]);
    assert_eq!(tf.color_at(0.5), [0.0, 1.0, 0.0]);
    assert_eq!(tf.color_at(0.99), [0.0, 1.0, 0.0]);
    assert_eq!(tf.color_at(1.0), [0.0, 0.0, 1.0]);
}

#[test]
fn selection_and_errors_say_what_is_wrong() {
    let e = presets::select_preset(all(), None).unwrap_err().to_string();
    assert!(e.contains("7 presets") && e.contains("'Cool to Warm'"), "{e}");
    let e = presets::select_preset(all(), Some("Jet")).unwrap_err().to_string();
    assert!(e.contains("no preset named 'Jet'") && e.contains("'X Ray'"), "{e}");
    let bad = |json: &str| presets::parse_paraview(json).unwrap_err().to_string();
    let e = bad(r#"[{"Name": "a", "RGBPoints": [0, 0, 0, 0]}, {"Name": "b", "RGBPoints": [0, 0, 0]}]"#);
    assert!(e.contains("preset 1 ('b')") && e.contains("3 numbers"), "{e}");
    let e = bad(r#"{"Name": "c", "RGBPoints": [0, 0, 0, 0, 1, 1.5, 0, 0]}"#);
    assert!(e.contains("point 1 (x = 1)") && e.contains("[0, 1]"), "{e}");
    let e = bad(r#"{"Name": "d", "ColorSpace": "XYZ", "RGBPoints": [0, 0, 0, 0]}"#);
    assert!(e.contains("unknown ColorSpace 'XYZ'"), "{e}");
    let e = bad(r#"{"Name": "e", "IndexedColors": [1, 0, 0], "Annotations": [0, 0]}"#);
    assert!(e.contains("categorical"), "{e}");
    let e = bad(r#"{"Name": "f", "RGBPoints": [0, 0, 0, "x"]}"#);
    assert!(e.contains("RGBPoints[3]"), "{e}");
    let e = bad("[\n  {\"Name\": \"g\",\n   \"RGBPoints\": [0, 0, 0, 0,]\n  }\n]");
    assert!(e.contains("not valid JSON") && e.contains("line 3"), "{e}");
    let e = bad(r#"{"Name": "h", "RGBPoints": [0, 0, 0, 0], "Points": [0, 0.5, 2, 0]}"#);
    assert!(e.contains("midpoint 2"), "{e}");
    // Unsorted points are sorted, as VTK does.
    let p = presets::parse_paraview(r#"{"RGBPoints": [1, 1, 1, 1, 0, 0, 0, 0]}"#).unwrap().remove(0);
    assert_eq!(p.rgb_points[0].0, 0.0);
    assert_eq!(p.name, "preset 0");
}
