//! tetray's transfer-function files: the JSON form, the paper's text format with `# tetray:` lines, and
//! reading and writing them (and ParaView presets) from files, with errors that name file and entry.

use std::path::PathBuf;
use tetray::presets::{self, TransferFile};
use tetray::transfer::TransferFunction;

const EXAMPLE: &str = r#"{
  "description": "an example",
  "color": [[0, 0.267, 0.005, 0.329], [0.5, 0.1, 0.6, 0.5], [1, 0.993, 0.906, 0.144]],
  "opacity": [[0, 0], [0.5, 0.2], [0.5, 1], [1, 4]],
  "range": [0.2, 1.4],
  "log": false
}"#;

/// A scratch directory, removed when dropped.
struct Scratch(PathBuf);
impl Scratch {
    fn new(name: &str) -> Scratch {
        let dir = std::env::temp_dir().join(format!("tetray-presets-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }
    fn file(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }
}
impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn json_reads_every_field_and_round_trips_exactly() {
    let f = presets::parse_json(EXAMPLE).unwrap();
    assert_eq!(f.range, Some((0.2, 1.4)));
    assert!(!f.log);
    assert_eq!(f.description.as_deref(), Some("an example"));
    assert_eq!(f.transfer.color_at(0.25), [0.1835, 0.3025, 0.4145]);
    // The opacity step at 0.5.
    assert_eq!(f.transfer.sample(0.5, false).1, 0.2);
    assert_eq!(f.transfer.sample(0.5, true).1, 1.0);
    let again = presets::parse_json(&presets::to_json(&f)).unwrap();
    assert_eq!(again, f);
    // Awkward numbers survive too.
    let tf =
        TransferFunction::parse_paper_format("0 0.1 0.2 0.3 1e-7\n255 0.3333333333333333 1 1 12345.678\n").unwrap();
    let f =
        TransferFile { transfer: tf, range: Some((1e-300, 3e8)), log: true, description: Some("\"quoted\"\n".into()) };
    assert_eq!(presets::parse_json(&presets::to_json(&f)).unwrap(), f);
    // Node positions i / 255 (a JSON reader that rounds carelessly changes their last digit).
    let tf = TransferFunction::new(presets::colormap("viridis").unwrap(), presets::default_opacity()).unwrap();
    let f = TransferFile::new(tf);
    assert_eq!(presets::parse_json(&presets::to_json(&f)).unwrap(), f);
}

#[test]
fn a_colormap_name_and_the_default_opacity_can_stand_in() {
    let f = presets::parse_json(r#"{"colormap": "inferno"}"#).unwrap();
    assert_eq!(f.transfer.color_nodes(), &presets::colormap("inferno").unwrap()[..]);
    assert_eq!(f.transfer.opacity_nodes(), &presets::default_opacity()[..]);
    assert_eq!((f.range, f.log), (None, false));
    let f = presets::parse_json(r#"{"colormap": "Cool-Warm", "opacity": [[0, 1]], "range": [1, 100], "log": true}"#)
        .unwrap();
    assert!(f.log);
    assert_eq!(f.transfer.opacity_at(0.7), 1.0);
}

#[test]
fn json_errors_name_the_entry() {
    let bad = |json: &str| presets::parse_json(json).unwrap_err().to_string();
    let e = bad(r#"{"color": [[0, 0, 0, 0], [1, 1, 1]], "opacity": [[0, 1]]}"#);
    assert!(e.contains("color[1]") && e.contains("[u, r, g, b]"), "{e}");
    let e = bad(r#"{"color": [[0, 0, 0, 0], [1, 1, 2, 1]], "opacity": [[0, 1]]}"#);
    assert!(e.contains("color[1]") && e.contains("[0, 1]"), "{e}");
    let e = bad(r#"{"color": [[0, 0, 0, 0]], "opacity": [[0.5, 1], [0.2, 1]]}"#);
    assert!(e.contains("opacity[1]") && e.contains("non-decreasing"), "{e}");
    let e = bad(r#"{"color": [[0, 0, 0, 0]], "opacity": [[0, -1]]}"#);
    assert!(e.contains("opacity[0]") && e.contains(">= 0"), "{e}");
    let e = bad(r#"{"colour": [[0, 0, 0, 0]]}"#);
    assert!(e.contains("unknown key 'colour'"), "{e}");
    let e = bad(r#"{"color": [[0, 0, 0, 0]], "colormap": "viridis"}"#);
    assert!(e.contains("not both"), "{e}");
    let e = bad(r#"{"colormap": "jet"}"#);
    assert!(e.contains("'jet' is not built in") && e.contains("viridis"), "{e}");
    let e = bad(r#"{"colormap": "viridis", "range": [1, 0]}"#);
    assert!(e.contains("lo < hi"), "{e}");
    let e = bad(r#"{"colormap": "viridis", "range": [0, 10], "log": true}"#);
    assert!(e.contains("positive"), "{e}");
    let e = bad(r#"{"colormap": "viridis", "range": [1, 2, 3]}"#);
    assert!(e.contains("3 numbers"), "{e}");
    let e = bad("{\n  \"colormap\": \"viridis\",\n  \"log\": tru\n}");
    assert!(e.contains("not valid JSON") && e.contains("at line"), "{e}");
    let e = bad(r#"{}"#);
    assert!(e.contains("'color' nodes or a 'colormap'"), "{e}");
}

#[test]
fn paper_format_carries_range_and_log_in_comments() {
    let f = presets::parse_json(EXAMPLE).unwrap();
    let f = TransferFile { range: Some((0.5, 50.0)), log: true, ..f };
    let text = presets::to_paper(&f);
    assert!(text.contains("# tetray: range 0.5 50.0\n# tetray: log\n"), "{text}");
    // Other readers see comments; ours sees the settings. The opacity step survives as two lines.
    assert!(text.contains("127.5 0.1 0.6 0.5 0.2\n127.5 0.1 0.6 0.5 1\n"), "{text}");
    let plain = TransferFunction::parse_paper_format(&text).unwrap();
    let back = presets::parse_paper(&text).unwrap();
    assert_eq!((back.range, back.log), (Some((0.5, 50.0)), true));
    for tf in [&plain, &back.transfer] {
        for u in [0.0, 0.2, 0.5, 0.7, 1.0] {
            for above in [false, true] {
                let (a, b) = (tf.sample(u, above), f.transfer.sample(u, above));
                assert!((a.1 - b.1).abs() < 1e-12 && (0..3).all(|k| (a.0[k] - b.0[k]).abs() < 1e-12), "{u} {above}");
            }
        }
    }
    let e = presets::parse_paper("# tetray: zoom 3\n0 0 0 0 0\n").unwrap_err().to_string();
    assert!(e.contains("line 1") && e.contains("unknown tetray directive 'zoom 3'"), "{e}");
    let e = presets::parse_paper("# tetray: range 0 1\n# tetray: log\n0 0 0 0 0\n").unwrap_err().to_string();
    assert!(e.contains("positive"), "{e}");
}

#[test]
fn files_are_told_apart_and_errors_name_them() {
    let dir = Scratch::new("files");
    // tetray JSON.
    let json = dir.file("a.json", EXAMPLE);
    assert_eq!(presets::read_transfer_file(&json, None).unwrap().range, Some((0.2, 1.4)));
    // The paper's format (any extension).
    let paper = dir.file("a.tf", "# tetray: range 1 2\n0 0 0 0 0\n255 1 1 1 2\n");
    let f = presets::read_transfer_file(&paper, None).unwrap();
    assert_eq!((f.range, f.transfer.opacity_at(0.5)), (Some((1.0, 2.0)), 1.0));
    // A ParaView file with several presets, chosen by name; a single object needs no name.
    let pv = dir.file(
        "pv.json",
        r#"[{"Name": "A", "ColorSpace": "RGB", "RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1]},
            {"Name": "B", "ColorSpace": "Lab", "RGBPoints": [-5, 1, 0, 0, 5, 0, 0, 1]}]"#,
    );
    let f = presets::read_transfer_file(&pv, Some("B")).unwrap();
    assert_eq!(f.range, None);
    assert_eq!(f.transfer.color_at(0.0), [1.0, 0.0, 0.0]);
    assert!(f.description.unwrap().contains("'B'"));
    let e = presets::read_transfer_file(&pv, None).unwrap_err().to_string();
    assert!(e.starts_with(&pv.display().to_string()) && e.contains("2 presets"), "{e}");
    let single = dir.file("one.json", r#"{"Name": "X", "RGBPoints": [0, 0, 0, 0, 1, 1, 1, 1]}"#);
    assert!(presets::read_transfer_file(&single, None).is_ok());
    // Errors name the file and what is wrong.
    let broken = dir.file("broken.json", r#"{"color": [[0, 0, 0]], "opacity": [[0, 1]]}"#);
    let e = presets::read_transfer_file(&broken, None).unwrap_err().to_string();
    assert!(e.starts_with(&broken.display().to_string()) && e.contains("color[0]"), "{e}");
    let e = presets::read_transfer_file(&paper, Some("B")).unwrap_err().to_string();
    assert!(e.contains("ParaView preset files only"), "{e}");
    let e = presets::read_transfer_file(&dir.0.join("missing.tf"), None).unwrap_err().to_string();
    assert!(e.contains("cannot read transfer function") && e.contains("missing.tf"), "{e}");
    let bad_paper = dir.file("bad.txt", "0 0 0 0 0\n10 1 1 x 1\n");
    let e = presets::read_transfer_file(&bad_paper, None).unwrap_err().to_string();
    assert!(e.contains("bad.txt: line 2: 'x' is not a number"), "{e}");
}

#[test]
fn writing_picks_the_format_by_extension() {
    let dir = Scratch::new("write");
    let f = presets::parse_json(EXAMPLE).unwrap();
    for name in ["out.json", "out.txt", "out.tf"] {
        let path = dir.0.join(name);
        presets::write_transfer_file(&path, &f).unwrap();
        let back = presets::read_transfer_file(&path, None).unwrap();
        assert_eq!(back.range, f.range, "{name}");
        for k in 0..=100 {
            let u = k as f64 / 100.0;
            let (a, b) = (back.transfer.color_at(u), f.transfer.color_at(u));
            assert!((0..3).all(|c| (a[c] - b[c]).abs() < 1e-12), "{name} at {u}");
            assert!((back.transfer.opacity_at(u) - f.transfer.opacity_at(u)).abs() < 1e-12, "{name} at {u}");
        }
    }
    assert!(std::fs::read_to_string(dir.0.join("out.txt")).unwrap().contains("# tetray: range 0.2 1.4"));
    // Nodes outside [0, 1] cannot go into the paper's format.
    let wide = TransferFunction::new(
        vec![tetray::transfer::ColorNode { u: -0.5, rgb: [0.0; 3] }],
        vec![tetray::transfer::OpacityNode { u: 0.0, opacity: 1.0 }],
    )
    .unwrap();
    let e = presets::write_transfer_file(&dir.0.join("wide.txt"), &TransferFile::new(wide)).unwrap_err().to_string();
    assert!(e.contains("outside [0, 1]") && e.contains(".json"), "{e}");
    assert!(!dir.0.join("wide.txt").exists());
}
