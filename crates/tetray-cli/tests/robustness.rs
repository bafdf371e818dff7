//! What a new user's files and machines do to `tetray`, run through the real binary: flat cells pasted
//! onto faces, renders too large for the memory there is, Ctrl-C during reading and Prep I, and reader
//! warnings in the statistics.

use std::path::Path;
use std::process::{Command, Output};

fn tetray(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tetray")).args(args).current_dir(dir).output().expect("run tetray")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A legacy VTK file of tetrahedra with the point field `s`.
fn write_vtk(path: &Path, points: &[[f64; 3]], tets: &[[u32; 4]]) {
    let mut text =
        format!("# vtk DataFile Version 3.0\ntest\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS {} double\n", points.len());
    for p in points {
        text += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    text += &format!("CELLS {} {}\n", tets.len(), tets.len() * 5);
    for t in tets {
        text += &format!("4 {} {} {} {}\n", t[0], t[1], t[2], t[3]);
    }
    text += &format!("CELL_TYPES {}\n", tets.len());
    text += &"10\n".repeat(tets.len());
    text += &format!("POINT_DATA {}\nSCALARS s double 1\nLOOKUP_TABLE default\n", points.len());
    for (i, p) in points.iter().enumerate() {
        text += &format!("{}\n", p[0] + 0.5 * p[1] - p[2] + 0.01 * i as f64);
    }
    std::fs::write(path, text).unwrap();
}

/// Two tets on the face (0, 1, 2), and points for a flat tet (5, in that face's plane) and a real one (6).
fn points() -> Vec<[f64; 3]> {
    vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
        [0.25, 0.25, 0.0],
        [0.2, 0.2, 0.5],
    ]
}

#[test]
fn flat_cells_on_a_shared_face_are_dropped_with_a_warning_and_a_real_third_cell_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let base = [[0, 1, 2, 3], [0, 1, 2, 4]];
    write_vtk(&dir.path().join("plain.vtk"), &points(), &base);
    write_vtk(&dir.path().join("flat.vtk"), &points(), &[base[0], [2, 1, 0, 5], base[1]]);
    write_vtk(&dir.path().join("three.vtk"), &points(), &[base[0], [2, 1, 0, 5], base[1], [0, 1, 2, 6]]);
    for (mesh, out) in [("plain.vtk", "plain.png"), ("flat.vtk", "flat.png")] {
        let o = tetray(&["render", mesh, "--size", "64", "--no-reorder", "-o", out], dir.path());
        assert!(o.status.success(), "{}", stderr(&o));
        let dropped = stderr(&o)
            .contains("warning: flat.vtk: dropped 1 zero-volume cell that shares a face with two other cells (1)");
        assert_eq!(dropped, mesh == "flat.vtk", "{}", stderr(&o));
    }
    assert_eq!(
        std::fs::read(dir.path().join("plain.png")).unwrap(),
        std::fs::read(dir.path().join("flat.png")).unwrap()
    );
    let o = tetray(&["render", "flat.vtk", "--size", "64", "-o", "reordered.png"], dir.path());
    assert!(o.status.success() && stderr(&o).contains("dropped 1 zero-volume cell"), "{}", stderr(&o));
    let o = tetray(&["info", "flat.vtk"], dir.path());
    assert!(String::from_utf8_lossy(&o.stdout).contains("dropped 1 zero-volume cell"), "{o:?}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("tetrahedra      2"), "{o:?}");
    // A third cell of positive volume on the face: refused, naming the face and its cells.
    let o = tetray(&["render", "three.vtk", "--size", "64", "-o", "three.png"], dir.path());
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains(
            "three.vtk: face (0, 1, 2) is shared by 4 cells (0, 1, 2, 3); a face can be shared by at most two"
        ),
        "{}",
        stderr(&o)
    );
    assert!(!dir.path().join("three.png").exists());
}

/// A render too large for an address-space limit (`ulimit -v`, 1.5 GB) is refused before anything is
/// allocated: the figures, exit status 1, no abort, no file.
#[cfg(target_os = "linux")]
#[test]
fn a_render_too_large_for_the_memory_is_refused_with_the_figures() {
    let dir = tempfile::tempdir().unwrap();
    let bin = env!("CARGO_BIN_EXE_tetray");
    let run = |size: &str, out: &str| {
        let script = format!("ulimit -v 1500000 && exec '{bin}' render --size {size} -o {out} -q");
        Command::new("sh").args(["-c", &script]).current_dir(dir.path()).output().expect("run sh")
    };
    let o = run("16384", "big.png");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("default dataset: a 16384x16384 frame needs 9.7 GB (view-space points"), "{err}");
    assert!(err.contains("float image 4.3 GB") && err.contains(" available"), "{err}");
    assert!(!err.contains("memory allocation"), "{err}");
    // The number available is below the limit.
    let figure: Vec<&str> = err.trim_end().rsplit("), ").next().unwrap().split(' ').collect();
    let scale = match figure[1] {
        "GB" => 1e9,
        "MB" => 1e6,
        _ => 1e3,
    };
    let available = figure[0].parse::<f64>().unwrap() * scale;
    assert!(available > 0.0 && available < 1.5e9 && figure[2] == "available", "{err}");
    assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none(), "a file was left");
    // Under the same limit a small frame renders.
    let o = run("64", "small.png");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.path().join("small.png").exists());
}

/// A legacy VTK (ASCII) file of `n`³ unit hexahedra with the point field `s`: at `n` = 100, 5 million
/// tetrahedra, which take seconds to read and seconds more for Prep I.
fn write_big_vtk(path: &Path, n: usize) {
    use std::fmt::Write;
    let m = n + 1;
    let mut text =
        format!("# vtk DataFile Version 3.0\nbig\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS {} float\n", m * m * m);
    for k in 0..m {
        for j in 0..m {
            for i in 0..m {
                writeln!(text, "{i} {j} {k}").unwrap();
            }
        }
    }
    writeln!(text, "CELLS {} {}", n * n * n, 9 * n * n * n).unwrap();
    let id = |i: usize, j: usize, k: usize| i + m * (j + m * k);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let corners = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)];
                text += "8";
                for (a, b, c) in corners {
                    write!(text, " {}", id(i + a, j + b, k + c)).unwrap();
                }
                text += "\n";
            }
        }
    }
    writeln!(text, "CELL_TYPES {}", n * n * n).unwrap();
    text += &"12\n".repeat(n * n * n);
    writeln!(text, "POINT_DATA {}\nSCALARS s float 1\nLOOKUP_TABLE default", m * m * m).unwrap();
    for p in 0..m * m * m {
        writeln!(text, "{}", p % 997).unwrap();
    }
    std::fs::write(path, text).unwrap();
}

/// Ctrl-C while reading, renumbering and building the connectivity of a large mesh: each stops within a
/// fraction of a second, with status 130, and writes nothing. The moments come from an uninterrupted run's
/// `--stats-json` (the middle of each stage).
#[cfg(unix)]
#[test]
fn an_interrupt_during_reading_and_prep_one_stops_promptly_and_writes_nothing() {
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("big.vtk");
    // 1.7 M hexahedra (10.4 M tets): reading must take long enough to be interrupted in the middle.
    write_big_vtk(&mesh, 120);
    let work = dir.path().join("work");
    std::fs::create_dir(&work).unwrap();
    let args = ["render", mesh.to_str().unwrap(), "--size", "8", "-q", "-o", "out.png", "--stats-json", "stats.json"];
    let full = tetray(&args, &work);
    assert!(full.status.success(), "{}", stderr(&full));
    let stats = std::fs::read_to_string(work.join("stats.json")).unwrap();
    let figure = |key: &str| -> f64 {
        let at = stats.find(&format!("\"{key}\": ")).unwrap() + key.len() + 4;
        stats[at..].split([',', '}']).next().unwrap().trim().parse().unwrap()
    };
    let (read, reorder, connectivity) = (figure("read_s"), figure("reorder_s"), figure("connectivity_s"));
    eprintln!("uninterrupted: read {read:.2} s, renumbering {reorder:.2} s, connectivity {connectivity:.2} s");
    assert!(read > 0.5 && connectivity > 0.5, "the mesh is too small to interrupt: {stats}");
    for f in std::fs::read_dir(&work).unwrap() {
        std::fs::remove_file(f.unwrap().path()).unwrap();
    }
    for (stage, mut at) in [
        ("reading", 0.5 * read),
        ("renumbering", read + 0.5 * reorder),
        ("connectivity", read + reorder + 0.5 * connectivity),
    ] {
        // The machine's load varies between runs: a run that ends before its interrupt is tried again,
        // interrupted sooner.
        let (out, took) = loop {
            let mut child = Command::new(env!("CARGO_BIN_EXE_tetray"))
                .args(args)
                .current_dir(&work)
                .stderr(std::process::Stdio::piped())
                .spawn()
                .expect("run tetray");
            std::thread::sleep(Duration::from_secs_f64(at));
            if child.try_wait().unwrap().is_some() {
                assert!(at > 0.2, "{stage}: the run ends too soon to interrupt");
                at *= 0.7;
                for f in std::fs::read_dir(&work).unwrap() {
                    std::fs::remove_file(f.unwrap().path()).unwrap();
                }
                continue;
            }
            let kill = Command::new("sh").args(["-c", &format!("kill -INT {}", child.id())]).status().expect("run sh");
            assert!(kill.success());
            let signalled = Instant::now();
            let out = child.wait_with_output().unwrap();
            break (out, signalled.elapsed().as_secs_f64());
        };
        let err = stderr(&out);
        eprintln!("{stage}: interrupted {at:.2} s in, stopped {took:.3} s after the signal");
        assert_eq!(out.status.code(), Some(130), "{stage}: {err}");
        assert!(err.contains("tetray: interrupted"), "{stage}: {err}");
        assert!(took < 1.5, "{stage}: took {took:.2} s to stop");
        let left: Vec<_> = std::fs::read_dir(&work).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert!(left.is_empty(), "{stage}: files left behind: {left:?}");
    }
}

/// Reader warnings (skipped cells, NaN values) and the dropped flat cells go into `--stats` and
/// `--stats-json`, not only stderr.
#[test]
fn warnings_go_into_the_statistics() {
    let dir = tempfile::tempdir().unwrap();
    // The flat-cell mesh of above, plus a triangle (skipped) and a NaN in the field.
    let mut points = points();
    points.truncate(6);
    let mut text =
        format!("# vtk DataFile Version 3.0\nw\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS {} double\n", points.len());
    for p in &points {
        text += &format!("{} {} {}\n", p[0], p[1], p[2]);
    }
    text += "CELLS 4 19\n4 0 1 2 3\n4 2 1 0 5\n4 0 1 2 4\n3 0 1 3\nCELL_TYPES 4\n10\n10\n10\n5\n";
    text += "POINT_DATA 6\nSCALARS s double 1\nLOOKUP_TABLE default\n0 1 2 nan 4 5\n";
    std::fs::write(dir.path().join("w.vtk"), text).unwrap();
    let o = tetray(&["render", "w.vtk", "--size", "16", "--stats", "--stats-json", "s.json"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let expected = [
        "skipped 1 triangle: only 3D cells are rendered",
        "field 's' has 1 NaN values of 6 (point data), rendered transparent",
        "dropped 1 zero-volume cell that shares a face with two other cells (1): at most two cells can share a face",
    ];
    let stdout = String::from_utf8_lossy(&o.stdout);
    let json = std::fs::read_to_string(dir.path().join("s.json")).unwrap();
    let listed = json.lines().find(|l| l.trim_start().starts_with("\"warnings\"")).unwrap();
    for w in expected {
        assert!(stderr(&o).contains(&format!("warning: w.vtk: {w}")), "{}", stderr(&o));
        assert!(stdout.contains(&format!("warning: {w}")), "{stdout}");
        assert!(listed.contains(&format!("\"{w}\"")), "{listed}");
    }
    // A clean mesh has none.
    let o = tetray(&["render", "--size", "16", "-q", "--stats-json", "clean.json"], dir.path());
    assert!(o.status.success());
    assert!(std::fs::read_to_string(dir.path().join("clean.json")).unwrap().contains("\"warnings\": [],"));
}
