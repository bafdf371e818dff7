//! `tetray info` on series and meshes in pieces, through the real binary: steps, times, parts, blocks,
//! what the first and last steps share, `--piece` and `--step`, and the errors for bad ones.

use std::path::Path;
use std::process::{Command, Output};

fn tetray(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tetray")).args(args).current_dir(dir).output().expect("run tetray")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// One tetrahedron (0,0,0) (1,0,0) (0,1,0) plus `apex`, with the point field `t` = `t0` at every point,
/// as an ASCII `.vtu`.
fn vtu(apex: [f64; 3], t0: f64) -> String {
    let [x, y, z] = apex;
    format!(
        "<VTKFile type=\"UnstructuredGrid\"><UnstructuredGrid><Piece NumberOfPoints=\"4\" NumberOfCells=\"1\">\
         <PointData><DataArray type=\"Float64\" Name=\"t\" format=\"ascii\">{t0} {t0} {t0} {t0}</DataArray></PointData>\
         <Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">0 0 0 1 0 0 0 1 0 {x} {y} {z}</DataArray></Points>\
         <Cells><DataArray type=\"Int32\" Name=\"connectivity\" format=\"ascii\">0 1 2 3</DataArray>\
         <DataArray type=\"Int32\" Name=\"offsets\" format=\"ascii\">4</DataArray>\
         <DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">10</DataArray></Cells></Piece></UnstructuredGrid></VTKFile>\n"
    )
}

#[test]
fn info_shows_steps_times_parts_and_what_they_share() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Each step: two tets on either side of the z = 0 triangle, as two pieces of a .pvtu.
    let mut datasets = String::new();
    for k in 0..3 {
        std::fs::write(d.join(format!("s{k}_a.vtu")), vtu([0.0, 0.0, 1.0], k as f64)).unwrap();
        std::fs::write(d.join(format!("s{k}_b.vtu")), vtu([0.0, 0.0, -1.0], k as f64)).unwrap();
        std::fs::write(
            d.join(format!("s{k}.pvtu")),
            format!(
                "<VTKFile type=\"PUnstructuredGrid\"><PUnstructuredGrid><PPointData><PDataArray Name=\"t\"/></PPointData>\
                 <Piece Source=\"s{k}_a.vtu\"/><Piece Source=\"s{k}_b.vtu\"/></PUnstructuredGrid></VTKFile>"
            ),
        )
        .unwrap();
        datasets += &format!("<DataSet timestep=\"{}\" file=\"s{k}.pvtu\"/>\n", 0.5 * k as f64);
    }
    std::fs::write(
        d.join("run.pvd"),
        format!("<VTKFile type=\"Collection\"><Collection>\n{datasets}</Collection></VTKFile>"),
    )
    .unwrap();
    let out = tetray(&["info", "run.pvd"], d);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(text.contains("series          VTK collection (.pvd)"), "{text}");
    assert!(text.contains("steps           3, times 0 to 1"), "{text}");
    assert!(text.contains("    1  time 0.5 (2 pieces)"), "{text}");
    assert!(text.contains("parts           2 per step"), "{text}");
    assert!(text.contains("shared          steps 0 and 2: the same points and cells"), "{text}");
    assert!(text.contains("; the same fields"), "{text}");
    // Welded: 5 points, 2 tets, one connected piece.
    assert!(text.contains("points          5\n") && text.contains("tetrahedra      2\n"), "{text}");
    assert!(text.contains("  pieces          1\n"), "{text}");

    // One piece of the parallel grid, its blocks listed.
    let out = tetray(&["info", "s1.pvtu"], d);
    let text = stdout(&out);
    assert!(out.status.success() && text.contains("blocks") && text.contains("s1_b.vtu"), "{text}");
    let out = tetray(&["info", "s1.pvtu", "--piece", "1"], d);
    assert!(stdout(&out).contains("tetrahedra      1\n"), "{}", stdout(&out));
    let out = tetray(&["info", "s1.pvtu", "--piece", "2"], d);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("s1.pvtu: piece 2 is out of range: there are 2 pieces (0 to 1)"), "{}", stderr(&out));

    // A numbered series by glob, the last step in full; a step out of range.
    let out = tetray(&["info", "s*_a.vtu", "--step", "2"], d);
    let text = stdout(&out);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(text.contains("series          numbered files") && text.contains("step s2_a.vtu"), "{text}");
    assert!(text.contains("t                        point [2, 2]"), "{text}");
    let out = tetray(&["info", "s*_a.vtu", "--step", "3"], d);
    assert!(stderr(&out).contains("--step 3 is out of range: the series has 3 steps (0 to 2)"), "{}", stderr(&out));
    // Steps with other fields: said.
    std::fs::write(d.join("m_0.vtu"), vtu([0.0, 0.0, 1.0], 1.0)).unwrap();
    std::fs::write(d.join("m_1.vtu"), vtu([0.0, 0.0, 1.0], 1.0).replace("Name=\"t\"", "Name=\"u\"")).unwrap();
    let text = stdout(&tetray(&["info", "m_%d.vtu"], d));
    assert!(
        text.contains("the same points and cells") && text.contains("fields only in step 0: [t], only in step 1: [u]"),
        "{text}"
    );
    let out = tetray(&["info", "nothing_*.vtu"], d);
    assert!(!out.status.success() && stderr(&out).contains("the pattern matches no file"), "{}", stderr(&out));
}

#[cfg(unix)]
#[test]
fn info_into_a_closed_pipe_ends_quietly() {
    use std::os::unix::process::ExitStatusExt;
    // The reader goes away before tetray prints (as `tetray info ... | head -0` does).
    let mut child = Command::new(env!("CARGO_BIN_EXE_tetray"))
        .arg("info")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run tetray");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.signal(), Some(libc_sigpipe()), "{:?}: {err}", out.status);
}

/// SIGPIPE's number (13 on Linux and the BSDs).
#[cfg(unix)]
fn libc_sigpipe() -> i32 {
    13
}
