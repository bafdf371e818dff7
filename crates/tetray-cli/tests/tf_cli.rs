//! `tetray tf list | convert | plot` and the errors of `tetray tf auto`, through the real binary.

use std::path::Path;
use std::process::{Command, Output};

fn tetray(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tetray")).args(args).current_dir(dir).output().expect("run tetray")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn png_size(path: &Path) -> (u32, u32) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let reader = decoder.read_info().unwrap();
    (reader.info().width, reader.info().height)
}

/// Two real ParaView presets (from its ColorMaps.json) and one with opacity points.
const PRESETS: &str = r#"[
  {"ColorSpace": "Diverging", "Name": "Cool to Warm", "NanColor": [1, 1, 0],
   "RGBPoints": [0, 0.23137254902, 0.298039215686, 0.752941176471, 0.5, 0.865, 0.865, 0.865,
                 1, 0.705882352941, 0.0156862745098, 0.149019607843]},
  {"ColorSpace": "RGB", "Name": "Black-Body Radiation", "NanColor": [0, 0.498039215686, 1],
   "RGBPoints": [0, 0, 0, 0, 0.4, 0.901960784314, 0, 0, 0.8, 0.901960784314, 0.901960784314, 0, 1, 1, 1, 1]},
  {"ColorSpace": "Lab", "Name": "Glow", "RGBPoints": [0, 0, 0, 0.3, 1, 1, 0.8, 0.2],
   "Points": [0, 0, 0.5, 0, 0.6, 0.1, 0.5, 0.5, 1, 2, 0.5, 0]}
]"#;

#[test]
fn list_shows_the_built_in_maps_and_a_files_presets() {
    let dir = tempfile::tempdir().unwrap();
    let out = tetray(&["tf", "list"], dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    for name in tetray::presets::names() {
        assert!(text.contains(name), "{text}");
    }
    std::fs::write(dir.path().join("p.json"), PRESETS).unwrap();
    let out = tetray(&["tf", "list", "p.json"], dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("3 preset(s)") && text.contains("Cool to Warm") && text.contains("Diverging"), "{text}");
    assert!(text.contains("3 opacity points"), "{text}");
}

#[test]
fn convert_imports_a_paraview_preset_that_render_then_uses() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("p.json"), PRESETS).unwrap();
    let out = tetray(&["tf", "convert", "p.json", "--tf-preset", "Cool to Warm", "-o", "cw.txt"], dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    let out = tetray(&["render", "--size", "48", "--tf", "cw.txt", "-o", "cw.png", "-q"], dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(png_size(&dir.path().join("cw.png")), (48, 48));
    // To JSON, with the opacity points of the preset and a recorded range.
    let out =
        tetray(&["tf", "convert", "p.json", "--tf-preset", "glow", "--range", "0.1", "2", "-o", "g.json"], dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    let f = tetray::presets::parse_json(&std::fs::read_to_string(dir.path().join("g.json")).unwrap()).unwrap();
    assert_eq!(f.range, Some((0.1, 2.0)));
    assert_eq!(f.transfer.opacity_at(1.0), 2.0);
    assert!((f.transfer.opacity_at(0.3) - 0.05).abs() < 1e-12);
    // A colour map swapped in, and a paper-format file read back from JSON.
    let out = tetray(&["tf", "convert", "g.json", "--colormap", "plasma", "-o", "g.txt"], dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    let back = tetray::presets::read_transfer_file(&dir.path().join("g.txt"), None).unwrap();
    assert_eq!(back.range, Some((0.1, 2.0)));
    assert_eq!(back.transfer.color_at(0.0), tetray::presets::colormap("plasma").unwrap()[0].rgb);
    // Errors name the file and the preset.
    let out = tetray(&["tf", "convert", "p.json", "-o", "x.txt"], dir.path());
    assert!(!out.status.success());
    assert!(stderr(&out).contains("p.json") && stderr(&out).contains("3 presets"), "{}", stderr(&out));
    let out = tetray(&["tf", "convert", "p.json", "--tf-preset", "Jet", "-o", "x.txt"], dir.path());
    assert!(stderr(&out).contains("no preset named 'Jet'"), "{}", stderr(&out));
    assert!(!dir.path().join("x.txt").exists());
    let out = tetray(&["tf", "convert", "g.json", "--log-scale", "--range", "0", "1", "-o", "x.txt"], dir.path());
    assert!(!out.status.success() && stderr(&out).contains("positive"), "{}", stderr(&out));
}

#[test]
fn plot_draws_any_transfer_function_over_the_histogram() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("p.json"), PRESETS).unwrap();
    let args = [
        "tf",
        "plot",
        "--scalar",
        "radius",
        "--tf",
        "p.json",
        "--tf-preset",
        "Black-Body Radiation",
        "--log-scale",
        "-o",
        "plot.png",
        "--size",
        "400x200",
    ];
    let out = tetray(&args, dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(png_size(&dir.path().join("plot.png")), (400, 200));
    let out = tetray(&["tf", "plot", "--colormap", "nope", "-o", "p2.png"], dir.path());
    assert!(!out.status.success() && stderr(&out).contains("nope"), "{}", stderr(&out));
    // density of the default dataset goes below 0: no logarithmic range without --range.
    let out = tetray(&["tf", "plot", "--log-scale", "-o", "p3.png"], dir.path());
    assert!(!out.status.success() && stderr(&out).contains("positive range"), "{}", stderr(&out));
    assert!(!dir.path().join("p3.png").exists());
}

#[test]
fn auto_options_and_errors() {
    let dir = tempfile::tempdir().unwrap();
    let auto = |extra: &[&str]| {
        let mut args = vec!["tf", "auto", "-q"];
        args.extend_from_slice(extra);
        tetray(&args, dir.path())
    };
    // A logarithmic auto transfer function needs a positive range: the error says which and suggests one.
    let out = auto(&["--log-scale", "-o", "a.json"]);
    let e = stderr(&out);
    assert!(!out.status.success() && e.contains("positive range") && e.contains("smallest positive value"), "{e}");
    assert!(!dir.path().join("a.json").exists());
    let out = auto(&["--log-scale", "--range", "0.01", "1.25", "--colormap", "inferno", "-o", "a.json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let f = tetray::presets::parse_json(&std::fs::read_to_string(dir.path().join("a.json")).unwrap()).unwrap();
    assert!(f.log && f.range == Some((0.01, 1.25)));
    assert_eq!(f.transfer.color_at(1.0), tetray::presets::colormap("inferno").unwrap().last().unwrap().rgb);
    // Counting values instead of volume gives another transfer function.
    let out = auto(&["--by-count", "-o", "b.json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = auto(&["-o", "c.json", "--depth", "3"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let read = |n: &str| tetray::presets::parse_json(&std::fs::read_to_string(dir.path().join(n)).unwrap()).unwrap();
    let (b, c) = (read("b.json"), read("c.json"));
    assert_ne!(b.transfer, c.transfer);
    // A deeper target is more opaque.
    let out = auto(&["-o", "d.json"]);
    assert!(out.status.success());
    let d = read("d.json");
    assert!(c.transfer.opacity_at(0.9) > d.transfer.opacity_at(0.9));
    // Bad options fail before any file is written.
    for (args, needle) in [
        (&["--colormap", "rainbow", "-o", "x.txt"][..], "rainbow"),
        (&["--bins", "0", "-o", "x.txt"][..], "--bins"),
        (&["--depth", "0", "-o", "x.txt"][..], "--depth"),
        (&["--scalar", "nope", "-o", "x.txt"][..], "nope"),
        (&["-o", "missing/x.txt"][..], "does not exist"),
        (&["--range", "2", "1", "-o", "x.txt"][..], "low < high"),
    ] {
        let out = auto(args);
        assert!(!out.status.success(), "{args:?}");
        assert!(stderr(&out).contains(needle), "{args:?}: {}", stderr(&out));
    }
    assert!(!dir.path().join("x.txt").exists());
    // The summary goes to stderr without -q.
    let out = tetray(&["tf", "auto", "-o", "e.txt", "--histogram", "e.png"], dir.path());
    assert!(out.status.success());
    let e = stderr(&out);
    assert!(e.contains("wrote e.txt") && e.contains("expected optical depth") && e.contains("wrote e.png"), "{e}");
}
