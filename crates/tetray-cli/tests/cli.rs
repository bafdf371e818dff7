//! Runs the real `tetray` binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tetray(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tetray")).args(args).current_dir(dir).output().expect("run tetray")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn shared_data() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    if p.is_dir() {
        Some(p)
    } else {
        eprintln!("skipping: ../shared/data is not present");
        None
    }
}

fn decode_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    (info.width, info.height, buf)
}

#[test]
fn default_render_writes_a_png_with_something_in_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = tetray(&["render", "--size", "96x64", "-o", "default.png", "--stats"], dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    let (w, h, rgba) = decode_png(&dir.path().join("default.png"));
    assert_eq!((w, h), (96, 64));
    let background = [rgba[0], rgba[1], rgba[2]];
    let lit = rgba.chunks(4).filter(|p| (0..3).any(|k| p[k].abs_diff(background[k]) > 8)).count();
    assert!(lit > 300 && lit < 96 * 64, "{lit} lit pixels");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("default dataset") && stdout.contains("96x64") && stdout.contains("B/tet"), "{stdout}");
}

/// The README's first command's picture is not dim: floors between what it measured at 7bccd48, before
/// tetray chose the transfer function (over the left three quarters: coverage 0.147, mean luminance 68,
/// channel spread 13-39, no colour bar), and after (0.184, 104, 66-68, a colour bar).
#[test]
fn the_first_picture_is_bright_colourful_and_has_a_colour_bar() {
    let dir = tempfile::tempdir().unwrap();
    let out = tetray(&["render", "-o", "tetray.png"], dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    let (w, h, rgba) = decode_png(&dir.path().join("tetray.png"));
    assert_eq!((w, h), (512, 512));
    let px = |x: u32, y: u32| -> [f64; 3] {
        let i = 4 * (y * w + x) as usize;
        [rgba[i] as f64, rgba[i + 1] as f64, rgba[i + 2] as f64]
    };
    let background = px(0, 0);
    assert_eq!(background, [31.0, 31.0, 38.0], "the default background (0.12, 0.12, 0.15)");
    // The volume: the left three quarters (the colour bar is at the right edge).
    let mut covered = Vec::new();
    for y in 0..h {
        for x in 0..w * 3 / 4 {
            let p = px(x, y);
            if (0..3).any(|k| (p[k] - background[k]).abs() > 8.0) {
                covered.push(p);
            }
        }
    }
    let coverage = covered.len() as f64 / (w * h * 3 / 4) as f64;
    let n = covered.len() as f64;
    let luminance = covered.iter().map(|p| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]).sum::<f64>() / n;
    let spread = (0..3).map(|k| {
        let mean = covered.iter().map(|p| p[k]).sum::<f64>() / n;
        (covered.iter().map(|p| (p[k] - mean).powi(2)).sum::<f64>() / n).sqrt()
    });
    let spread: Vec<f64> = spread.collect();
    assert!(coverage > 0.165, "coverage {coverage}");
    assert!(luminance > 85.0, "mean luminance {luminance}");
    assert!(spread.iter().all(|&s| s > 45.0), "channel spread {spread:?}");
    // The colour bar: a column at the right whose bottom is the cool end and top the warm end.
    let bar = (w * 3 / 4..w).any(|x| {
        let column: Vec<[f64; 3]> = (0..h).map(|y| px(x, y)).filter(|p| (p[0] - p[2]).abs() > 60.0).collect();
        column.len() > 100 && column.first().is_some_and(|p| p[0] > p[2]) && column.last().is_some_and(|p| p[2] > p[0])
    });
    assert!(bar, "no colour bar from blue (bottom) to red (top) at the right");
}

/// The built-in dataset's grid as an ASCII legacy VTK file with the given point fields.
fn write_grid_vtk(path: &Path, fields: &[(&str, &dyn Fn(usize) -> f64)]) {
    let mesh = tetray::structured::default_dataset_with_size([9, 8, 7]);
    let mut text = format!(
        "# vtk DataFile Version 3.0\ngrid\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS {} double\n",
        mesh.points().len()
    );
    for p in mesh.points() {
        text += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    let tets = mesh.tets();
    text += &format!("CELLS {} {}\n", tets.len(), 5 * tets.len());
    for t in tets {
        text += &format!("4 {} {} {} {}\n", t[0], t[1], t[2], t[3]);
    }
    text += &format!("CELL_TYPES {}\n{}", tets.len(), "10\n".repeat(tets.len()));
    if !fields.is_empty() {
        text += &format!("POINT_DATA {}\n", mesh.points().len());
    }
    for (name, value) in fields {
        text += &format!("SCALARS {name} double 1\nLOOKUP_TABLE default\n");
        for i in 0..mesh.points().len() {
            text += &format!("{}\n", value(i));
        }
    }
    std::fs::write(path, text).unwrap();
}

/// The fraction of pixels that differ from the corner pixel (the background) by more than 8.
fn coverage(path: &Path) -> f64 {
    let (_, _, rgba) = decode_png(path);
    let background = [rgba[0], rgba[1], rgba[2]];
    let covered = rgba.chunks(4).filter(|p| (0..3).any(|k| p[k].abs_diff(background[k]) > 8)).count();
    covered as f64 / (rgba.len() / 4) as f64
}

#[test]
fn meshes_without_a_varying_field_render_their_shape_with_a_note() {
    let dir = tempfile::tempdir().unwrap();
    let flat = |_: usize| 1.0;
    let ramp = |i: usize| i as f64;
    write_grid_vtk(&dir.path().join("none.vtk"), &[]);
    write_grid_vtk(&dir.path().join("constant.vtk"), &[("material", &flat)]);
    write_grid_vtk(&dir.path().join("second.vtk"), &[("material", &flat), ("t", &ramp)]);
    for (file, note) in [
        ("none.vtk", "the mesh has no field: rendering its shape as a uniform medium"),
        ("constant.vtk", "no field varies ('material' is constant (1)): rendering the shape as a uniform medium"),
        ("second.vtk", "field 'material' is constant (1): rendering 't', the first field that varies"),
    ] {
        let out = tetray(&["render", file, "--size", "64", "-o", "out.png"], dir.path());
        assert!(out.status.success(), "{file}: {}", stderr(&out));
        assert!(stderr(&out).contains(note), "{file}: {}", stderr(&out));
        assert!(!stderr(&out).contains("--q"), "{file}: the PLOT3D hint is for PLOT3D grids: {}", stderr(&out));
        let covered = coverage(&dir.path().join("out.png"));
        assert!(covered > 0.1, "{file}: coverage {covered}");
    }
    // A named constant field keeps its error: the user asked for a mapping of an empty range.
    let out = tetray(&["render", "constant.vtk", "--scalar", "material", "--size", "64", "-o", "x.png"], dir.path());
    assert!(!out.status.success() && stderr(&out).contains("constant"), "{}", stderr(&out));
    assert!(!dir.path().join("x.png").exists());
}

#[test]
fn a_plot3d_grid_without_its_solution_renders_its_shape_and_names_q() {
    let Some(data) = shared_data() else { return };
    let dir = tempfile::tempdir().unwrap();
    let xyz = data.join("blunt_fin/bluntfinxyz.bin");
    let out = tetray(&["render", xyz.to_str().unwrap(), "--size", "48", "-o", "grid.png"], dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(err.contains("the mesh has no field: rendering its shape as a uniform medium"), "{err}");
    assert!(err.contains("--q FILE"), "{err}");
    assert!(coverage(&dir.path().join("grid.png")) > 0.05);
    // The LOX post's density is identically 1: the first field that varies is taken, and named.
    let (xyz, q) = (data.join("lox_post/postxyz.bin"), data.join("lox_post/postq.bin"));
    let args = ["render", xyz.to_str().unwrap(), "--q", q.to_str().unwrap(), "--size", "48", "-o", "lox.png"];
    let out = tetray(&args, dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("field 'density' is constant (1): rendering 'momentum_x'"), "{}", stderr(&out));
}

#[test]
fn orbit_frames_stats_json_and_float_output() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "render",
        "--size",
        "32",
        "--frames",
        "3",
        "-o",
        "o.png",
        "--float-output",
        "o.npy",
        "--stats-json",
        "s.json",
        "-q",
    ];
    let out = tetray(&args, dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    for k in 0..3 {
        assert!(dir.path().join(format!("o_{k:03}.png")).exists());
        assert!(dir.path().join(format!("o_{k:03}.npy")).exists());
    }
    let json = std::fs::read_to_string(dir.path().join("s.json")).unwrap();
    assert_eq!(json.matches("\"ray_casting_s\"").count(), 3);
    assert!(json.contains("\"failed_rays\": 0"));
    // Different azimuths give different pictures.
    assert_ne!(
        std::fs::read(dir.path().join("o_000.png")).unwrap(),
        std::fs::read(dir.path().join("o_001.png")).unwrap()
    );
}

#[test]
fn renumbering_is_reported_and_changes_no_pixel() {
    // The default dataset is grid-ordered, so the renumbering really moves points and cells.
    let dir = tempfile::tempdir().unwrap();
    let run = |extra: &[&str], png: &str, json: &str| {
        let mut args = vec!["render", "--size", "48", "-o", png, "--stats-json", json, "-q"];
        args.extend_from_slice(extra);
        let out = tetray(&args, dir.path());
        assert!(out.status.success(), "{}", stderr(&out));
        std::fs::read_to_string(dir.path().join(json)).unwrap()
    };
    let reordered = run(&[], "a.png", "a.json");
    let kept = run(&["--no-reorder"], "b.png", "b.json");
    assert!(reordered.contains("\"reorder_s\": ") && !reordered.contains("\"reorder_s\": 0,"), "{reordered}");
    assert!(kept.contains("\"reorder_s\": 0,"), "{kept}");
    let (a, b) = (decode_png(&dir.path().join("a.png")), decode_png(&dir.path().join("b.png")));
    assert_eq!((a.0, a.1), (b.0, b.1));
    let worst = a.2.iter().zip(&b.2).map(|(x, y)| x.abs_diff(*y)).max().unwrap();
    assert!(worst <= 1, "8-bit images differ by {worst}");
    assert!(a.2.iter().any(|&v| v > 0), "empty image");
}

#[test]
fn bad_inputs_fail_clearly_and_leave_no_output() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("bad.tf"), "0 0 0 0 0\n10 1 1 1\n").unwrap();
    std::fs::write(
        dir.path().join("broken.vtk"),
        "# vtk DataFile Version 3.0\nx\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 float\n0 0 0 1 0\n",
    )
    .unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["render", "--tf", "bad.tf", "-o", "x.png"], "bad.tf: line 2"),
        (&["render", "missing.vtk", "-o", "x.png"], "missing.vtk"),
        (&["render", "broken.vtk", "-o", "x.png"], "broken.vtk"),
        (&["render", "--scalar", "nope", "-o", "x.png"], "no field named 'nope'"),
        (&["render", "--range", "1", "0", "-o", "x.png"], "range"),
        (&["render", "-o", "x.bmp", "--size", "8"], "unknown image format"),
        (&["render", "-o", "nodir/x.png"], "does not exist"),
        (&["render", "--frames", "0", "-o", "x.png"], "--frames"),
        (&["render", "--position", "0,0,5", "-o", "x.png"], "--position and --focal"),
        (&["render", "--position", "0,0,5", "--focal", "0,0,5", "-o", "x.png"], "same point"),
    ];
    for (args, needle) in cases {
        let out = tetray(args, dir.path());
        assert_eq!(out.status.code(), Some(1), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(needle), "{args:?}: expected '{needle}' in: {}", stderr(&out));
    }
    let usage = tetray(&["render", "--size", "0x5"], dir.path());
    assert_eq!(usage.status.code(), Some(2));
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left.len(), 2, "only the two input files remain: {left:?}");
}

#[test]
fn renders_a_shared_dataset_with_stats() {
    let Some(data) = shared_data() else { return };
    let dir = tempfile::tempdir().unwrap();
    let mesh = data.join("vtk_post_pressure_tets/post.vtk");
    let out = tetray(
        &["render", mesh.to_str().unwrap(), "--scalar", "Pressure", "--size", "64", "--stats", "-o", "p.png"],
        dir.path(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let row = stdout.lines().find(|l| l.contains("post.vtk")).expect("a stats row");
    let failed: u64 = row.split_whitespace().nth(11).unwrap().parse().unwrap();
    assert_eq!(failed, 0, "{row}");
    let info = tetray(&["info", mesh.to_str().unwrap()], dir.path());
    assert!(info.status.success(), "{}", stderr(&info));
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(text.contains("8750") && text.contains("Pressure"), "{text}");
}

/// Ctrl-C mid-render: the command stops after the tiles in progress, says so, exits with 130 and writes
/// nothing (no image, no partial file, no stats).
#[cfg(unix)]
#[test]
fn an_interrupt_stops_the_render_and_writes_nothing() {
    use std::io::Read;
    use std::process::Stdio;
    use std::sync::{Arc, Mutex};
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    // Large enough that the render is still going when its progress passes 10 % (it shows progress from
    // one megapixel up).
    let mut child = Command::new(env!("CARGO_BIN_EXE_tetray"))
        .args(["render", "--size", "4096", "-o", "out.png", "--stats-json", "stats.json"])
        .current_dir(dir.path())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run tetray");
    let err = Arc::new(Mutex::new(Vec::new()));
    let reader = {
        let (err, mut pipe) = (Arc::clone(&err), child.stderr.take().unwrap());
        std::thread::spawn(move || {
            let mut buf = [0u8; 256];
            while let Ok(n) = pipe.read(&mut buf) {
                if n == 0 {
                    break;
                }
                err.lock().unwrap().extend_from_slice(&buf[..n]);
            }
        })
    };
    let start = Instant::now();
    while !String::from_utf8_lossy(&err.lock().unwrap()).contains("10%") {
        assert!(start.elapsed() < Duration::from_secs(300), "no progress from the render");
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the render ended before it could be interrupted: {status}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    // (The shell's own `kill`: no procps needed.)
    let kill = Command::new("sh").args(["-c", &format!("kill -INT {}", child.id())]).status().expect("run sh");
    assert!(kill.success());
    let status = child.wait().unwrap();
    reader.join().unwrap();
    let err = String::from_utf8_lossy(&err.lock().unwrap()).into_owned();
    assert_eq!(status.code(), Some(130), "{err}");
    assert!(err.contains("tetray: interrupted"), "{err}");
    assert!(!err.contains("100%"), "the render ran to the end: {err}");
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert!(left.is_empty(), "files left behind: {left:?}");
}

#[test]
fn a_saved_state_renders_the_same_pixels_and_a_bad_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let first = [
        "render",
        "--size",
        "80x60",
        "--azimuth",
        "70",
        "--elevation",
        "-10",
        "--colormap",
        "magma",
        "--log-scale",
        "--range",
        "0.01",
        "1.2",
        "--iso",
        "0.4:1,0.5,0:0.6",
        "--clip",
        "0,0,0:1,0.2,0",
        "--colorbar",
        "--outline",
        "-o",
        "a.png",
        "--float-output",
        "a.npy",
        "--save-state",
        "view.json",
        "-q",
    ];
    let out = tetray(&first, d);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = tetray(&["render", "--state", "view.json", "-o", "b.png", "--float-output", "b.npy", "-q"], d);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(std::fs::read(d.join("a.npy")).unwrap(), std::fs::read(d.join("b.npy")).unwrap());
    assert_eq!(std::fs::read(d.join("a.png")).unwrap(), std::fs::read(d.join("b.png")).unwrap());
    let state = std::fs::read_to_string(d.join("view.json")).unwrap();
    assert!(state.contains("\"tetray_state\": 1") && state.contains("\"log\": true"), "{state}");

    // --size changes the state's size and nothing else; view options cannot be mixed in.
    let out = tetray(&["render", "--state", "view.json", "--size", "40x30", "-o", "c.png", "-q"], d);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(decode_png(&d.join("c.png")).0, 40);
    let out = tetray(&["render", "--state", "view.json", "--azimuth", "3"], d);
    assert!(!out.status.success() && stderr(&out).contains("--azimuth"), "{}", stderr(&out));

    std::fs::write(d.join("bad.json"), state.replace("\"integrator\": \"exact\"", "\"integrator\": \"fast\"")).unwrap();
    let out = tetray(&["render", "--state", "bad.json", "-o", "bad.png"], d);
    let e = stderr(&out);
    assert!(out.status.code() == Some(1) && e.contains("bad.json: integrator: 'fast'"), "{e}");
    assert!(!d.join("bad.png").exists());
    let out = tetray(&["render", "--state", "missing.json"], d);
    assert!(out.status.code() == Some(1) && stderr(&out).contains("cannot read missing.json"), "{}", stderr(&out));
}

#[test]
fn normals_are_smooth_by_default_flat_on_request_and_kept_in_states() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let view = ["render", "--size", "48x40", "--iso", "0.4:1,1,1:1", "--shade", "-q"];
    let run = |extra: &[&str]| tetray(&[&view[..], extra].concat(), d);
    let out = run(&["-o", "default.png", "--float-output", "default.npy"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = run(&["--normals", "smooth", "-o", "smooth.png", "--float-output", "smooth.npy"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = run(&["--normals", "flat", "-o", "flat.png", "--float-output", "flat.npy", "--save-state", "flat.json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let read = |name: &str| std::fs::read(d.join(name)).unwrap();
    assert_eq!(read("default.npy"), read("smooth.npy"), "smooth is the default");
    assert_ne!(read("smooth.npy"), read("flat.npy"), "flat normals change the image");
    let state = std::fs::read_to_string(d.join("flat.json")).unwrap();
    assert!(state.contains("\"normals\": \"flat\""), "{state}");
    let out = tetray(&["render", "--state", "flat.json", "-o", "again.png", "--float-output", "again.npy", "-q"], d);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(read("again.npy"), read("flat.npy"), "the state keeps flat normals");
    // A state fixes the normals; bad values are refused, and nothing is written.
    let out = tetray(&["render", "--state", "flat.json", "--normals", "smooth", "-o", "mixed.png"], d);
    assert!(!out.status.success() && stderr(&out).contains("--normals"), "{}", stderr(&out));
    let out = run(&["--normals", "phong", "-o", "phong.png"]);
    assert!(!out.status.success() && stderr(&out).contains("phong"), "{}", stderr(&out));
    std::fs::write(d.join("bad.json"), state.replace("\"normals\": \"flat\"", "\"normals\": 3")).unwrap();
    let out = tetray(&["render", "--state", "bad.json", "-o", "bad.png"], d);
    let e = stderr(&out);
    assert!(
        out.status.code() == Some(1) && e.contains("bad.json: normals: expected \"smooth\" or \"flat\", found 3"),
        "{e}"
    );
    assert!(!d.join("mixed.png").exists() && !d.join("phong.png").exists() && !d.join("bad.png").exists());
}
