//! `tetray render --backend gpu` (the CLI built with `--features gpu`): the image equals `--backend cpu`'s
//! within 1e-4 (exact and MIP, both projections), the line on stderr says how many pixels went back to the
//! CPU, and what the GPU does not render is a clear error with no file. Needs a GPU adapter (CI: Mesa's lavapipe). Without the
//! feature, `--backend gpu` says how to build it.

use std::path::Path;
use std::process::{Command, Output};

fn tetray(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tetray")).arg("render").args(args).current_dir(dir).output().expect("tetray")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[cfg(not(feature = "gpu"))]
#[test]
fn without_the_feature_the_gpu_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = tetray(&["--backend", "gpu", "--integrator", "mip", "-o", "x.png"], dir.path());
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("built without the GPU back end"), "{}", stderr(&out));
    assert!(!dir.path().join("x.png").exists());
}

/// The float values of a `.npy` file that tetray wrote (little-endian f32).
#[cfg(feature = "gpu")]
fn npy(path: &Path) -> Vec<f32> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    bytes[10 + header..].chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect()
}

#[cfg(feature = "gpu")]
#[test]
fn the_gpu_renders_the_cpus_image() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for view in [
        &["--integrator", "mip", "--azimuth", "20"][..],
        &["--integrator", "mip", "--ortho", "--azimuth", "-50", "--elevation", "35"][..],
        &["--azimuth", "70", "--elevation", "-20"][..],
        &["--ortho", "--colormap", "inferno"][..],
    ] {
        let base = [&["--size", "64x48"][..], view].concat();
        let out = tetray(&[&base[..], &["-q", "-o", "c.png", "--float-output", "c.npy"]].concat(), d);
        assert!(out.status.success(), "{}", stderr(&out));
        let out = tetray(&[&base[..], &["--backend", "gpu", "-o", "g.png", "--float-output", "g.npy"]].concat(), d);
        assert!(out.status.success(), "{}", stderr(&out));
        assert!(stderr(&out).contains("pixels handed back to the CPU"), "{}", stderr(&out));
        let (cpu, gpu) = (npy(&d.join("c.npy")), npy(&d.join("g.npy")));
        assert_eq!(cpu.len(), gpu.len());
        let e = cpu.iter().zip(&gpu).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        assert!(e <= 1e-4, "{view:?}: {e:.3e} from the CPU's image");
        assert!(cpu.iter().any(|&v| v > 0.0), "the view misses the mesh");
    }
    // The paper's additive integrator is not on the GPU: an error, and no file.
    let out = tetray(&["--backend", "gpu", "--integrator", "bunyk", "-o", "x.png"], d);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("the bunyk integrator"), "{}", stderr(&out));
    assert!(!d.join("x.png").exists());
}

/// `tetray view --backend gpu` without the feature: the same clear error, before anything is served.
#[cfg(not(feature = "gpu"))]
#[test]
fn without_the_feature_the_viewer_on_the_gpu_is_a_clear_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_tetray"))
        .args(["view", "--backend", "gpu", "--no-browser"])
        .output()
        .expect("tetray");
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("built without the GPU back end"), "{}", stderr(&out));
}

/// `tetray view --backend gpu` opens the adapter, uploads the cells and serves: it says where its frames
/// are rendered before it prints the page's address.
#[cfg(feature = "gpu")]
#[test]
fn the_viewer_serves_frames_from_the_gpu() {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_tetray"))
        .args(["view", "--backend", "gpu", "--no-browser", "--size", "32x24"])
        .stderr(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("tetray view");
    let (send, receive) = std::sync::mpsc::channel();
    let stderr = child.stderr.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = send.send(line);
        }
    });
    let mut lines = Vec::new();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while !lines.iter().any(|l: &String| l.contains("frames on the GPU")) && std::time::Instant::now() < deadline {
        if let Ok(line) = receive.recv_timeout(std::time::Duration::from_millis(200)) {
            lines.push(line);
        }
        if let Ok(Some(status)) = child.try_wait() {
            panic!("tetray view exited ({status}): {lines:?}");
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    assert!(lines.iter().any(|l| l.contains("frames on the GPU (")), "{lines:?}");
}
