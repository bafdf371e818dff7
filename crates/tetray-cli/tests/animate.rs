//! Animations from the real `tetray` binary: orbits into numbered PNGs, APNG, GIF and MP4 read back, time
//! series with `--time` (the colour range over all steps, Prep I reused), bad specs, and Ctrl-C.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;
use std::process::{Command, Output};

fn tetray(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tetray")).args(args).current_dir(dir).output().expect("run tetray")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn decode_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let mut reader = png::Decoder::new(BufReader::new(File::open(path).unwrap())).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

/// Every frame of an animated PNG, with its size.
fn decode_apng(path: &Path) -> Vec<(u32, u32, Vec<u8>)> {
    let mut reader = png::Decoder::new(BufReader::new(File::open(path).unwrap())).read_info().unwrap();
    let frames = reader.info().animation_control().expect("an animated PNG").num_frames;
    let mut out = Vec::new();
    for _ in 0..frames {
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        out.push((info.width, info.height, buf));
    }
    out
}

fn decode_gif(path: &Path) -> Vec<(u32, u32, Vec<u8>)> {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options.read_info(File::open(path).unwrap()).unwrap();
    let mut out = Vec::new();
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        out.push((frame.width as u32, frame.height as u32, frame.buffer.to_vec()));
    }
    out
}

/// Files in `dir` (names).
fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    names
}

const ORBIT: [&str; 6] = ["render", "--size", "48x32", "--frames", "3", "--quiet"];

#[test]
fn an_orbit_into_apng_and_gif_holds_the_png_frames() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for out in ["o.png", "o.apng", "o.gif"] {
        let run = tetray(&[&ORBIT[..], &["-o", out]].concat(), d);
        assert!(run.status.success(), "{out}: {}", stderr(&run));
    }
    let pngs: Vec<_> = (0..3).map(|k| decode_png(&d.join(format!("o_{k:03}.png")))).collect();
    assert_ne!(pngs[0].2, pngs[1].2, "the orbit turns");
    let apng = decode_apng(&d.join("o.apng"));
    assert_eq!(apng.len(), 3);
    for (k, (frame, png)) in apng.iter().zip(&pngs).enumerate() {
        assert_eq!((frame.0, frame.1), (48, 32), "APNG frame {k}");
        assert!(frame.2 == png.2, "APNG frame {k} differs from o_{k:03}.png");
    }
    let gif = decode_gif(&d.join("o.gif"));
    assert_eq!(gif.len(), 3);
    for (k, (frame, png)) in gif.iter().zip(&pngs).enumerate() {
        assert_eq!((frame.0, frame.1), (48, 32), "GIF frame {k}");
        // 256 colours a frame: close to the PNG, not equal.
        let mean = frame.2.iter().zip(&png.2).map(|(a, b)| a.abs_diff(*b) as f64).sum::<f64>() / png.2.len() as f64;
        assert!(mean < 3.0, "GIF frame {k}: mean difference {mean} from the PNG");
    }
    // Nothing but the outputs (no temporary file left beside them).
    assert_eq!(listing(d), ["o.apng", "o.gif", "o_000.png", "o_001.png", "o_002.png"]);
}

#[test]
fn an_orbit_into_mp4_is_a_valid_h264_video() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let run = tetray(&[&ORBIT[..], &["-o", "o.mp4"]].concat(), d);
    assert!(run.status.success(), "{}", stderr(&run));
    let path = d.join("o.mp4");
    let size = std::fs::metadata(&path).unwrap().len();
    let mp4 = mp4::Mp4Reader::read_header(BufReader::new(File::open(&path).unwrap()), size).unwrap();
    assert_eq!(mp4.tracks().len(), 1);
    let track = mp4.tracks().values().next().unwrap();
    assert_eq!(track.media_type().unwrap(), mp4::MediaType::H264);
    assert_eq!((track.width(), track.height()), (48, 32));
    assert_eq!(track.sample_count(), 3);
    // The avcC box's parameter sets, which a decoder needs.
    assert!(track.sequence_parameter_set().unwrap().len() > 3 && !track.picture_parameter_set().unwrap().is_empty());
    // Decoded by FFmpeg when the machine has it.
    match Command::new("ffprobe").arg("-version").output() {
        Ok(o) if o.status.success() => {
            let probe = Command::new("ffprobe")
                .args(["-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries"])
                .args(["stream=nb_read_frames,width,height", "-of", "csv=p=0"])
                .arg(&path)
                .output()
                .unwrap();
            let text = String::from_utf8_lossy(&probe.stdout);
            assert!(probe.status.success() && text.trim() == "48,32,3", "ffprobe: {text} {:?}", probe);
        }
        _ => eprintln!("skipping the decode by ffprobe: ffprobe is not installed"),
    }
    // Odd sizes cannot be 4:2:0 video: refused before rendering.
    let odd = tetray(&["render", "--size", "47x32", "-o", "odd.mp4"], d);
    assert!(!odd.status.success() && stderr(&odd).contains("even width and height"), "{}", stderr(&odd));
    let transparent = tetray(&["render", "--size", "48x32", "--background", "transparent", "-o", "t.mp4"], d);
    assert!(stderr(&transparent).contains("no alpha"), "{}", stderr(&transparent));
    assert_eq!(listing(d), ["o.mp4"]);
}

/// The built-in dataset's grid as an ASCII legacy VTK file with one point field.
fn write_step(path: &Path, value: impl Fn([f64; 3]) -> f64) {
    let mesh = tetray::structured::default_dataset_with_size([9, 8, 7]);
    let mut text = format!(
        "# vtk DataFile Version 3.0\nstep\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS {} double\n",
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
    text += &format!("POINT_DATA {}\nSCALARS heat double 1\nLOOKUP_TABLE default\n", mesh.points().len());
    for p in mesh.points() {
        text += &format!("{}\n", value(*p));
    }
    std::fs::write(path, text).unwrap();
}

/// The built-in dataset's grid with one point field, its points moved by `warp` (a mesh that changes).
fn write_warped_step(path: &Path, warp: f64, value: impl Fn([f64; 3]) -> f64) {
    write_step(path, value);
    if warp != 1.0 {
        let mesh = tetray::structured::default_dataset_with_size([9, 8, 7]);
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        for (i, p) in mesh.points().iter().enumerate() {
            lines[5 + i] = format!("{} {} {}", p[0] * warp, p[1], p[2] * warp);
        }
        std::fs::write(path, lines.join("\n") + "\n").unwrap();
    }
}

/// Two steps of a field that moves and grows on a fixed mesh: step 1's range is twice step 0's.
fn two_steps(d: &Path) {
    write_step(&d.join("run_0.vtk"), |p| p[0] * p[0] + p[1]);
    write_step(&d.join("run_1.vtk"), |p| 2.0 * (p[1] * p[1] + p[2]));
}

/// A transfer function of the paper's format, so that no histogram is involved in the comparisons.
const TF: &str = "0 0 0 1 0.0\n128 0 1 0 0.6\n255 1 0 0 1.2\n";

#[test]
fn a_series_renders_each_step_over_the_range_of_all_steps_and_reuses_prep_one() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    two_steps(d);
    std::fs::write(d.join("t.tf"), TF).unwrap();
    let common = ["--size", "40x30", "--tf", "t.tf", "--colorbar"];
    let series =
        tetray(&[&["render", "run_*.vtk", "--time", "all", "-o", "s.png", "--stats"][..], &common].concat(), d);
    assert!(series.status.success(), "{}", stderr(&series));
    let stats = String::from_utf8_lossy(&series.stdout);
    assert!(stats.contains("Prep I: reused for 1 of 2 steps"), "{stats}");
    let per_step = tetray(
        &[&["render", "run_*.vtk", "--time", "0:1", "--range-per-step", "-o", "p.png"][..], &common].concat(),
        d,
    );
    assert!(per_step.status.success(), "{}", stderr(&per_step));
    // The range over both steps: step 0's low end, step 1's high end.
    let range_of = |f: &dyn Fn([f64; 3]) -> f64| {
        let mesh = tetray::structured::default_dataset_with_size([9, 8, 7]);
        let values: Vec<f64> = mesh.points().iter().map(|p| f(*p)).collect();
        (values.iter().cloned().fold(f64::INFINITY, f64::min), values.iter().cloned().fold(f64::NEG_INFINITY, f64::max))
    };
    let r0 = range_of(&|p| p[0] * p[0] + p[1]);
    let r1 = range_of(&|p| 2.0 * (p[1] * p[1] + p[2]));
    let (lo, hi) = (r0.0.min(r1.0), r0.1.max(r1.1));
    for (k, file) in ["run_0.vtk", "run_1.vtk"].iter().enumerate() {
        let (lo, hi) = (lo.to_string(), hi.to_string());
        let alone = format!("alone_{k}.png");
        let run = tetray(&[&["render", file, "--range", &lo, &hi, "-o", &alone][..], &common].concat(), d);
        assert!(run.status.success(), "{}", stderr(&run));
        let own = format!("own_{k}.png");
        let run = tetray(&[&["render", file, "-o", &own][..], &common].concat(), d);
        assert!(run.status.success(), "{}", stderr(&run));
        // Bit for bit: step 1 reused Prep I (its field mapped through the reordering) and still equals
        // the file rendered alone.
        let frame = decode_png(&d.join(format!("s_{k:03}.png")));
        assert!(frame == decode_png(&d.join(&alone)), "step {k} over the series' range differs from {alone}");
        let frame = decode_png(&d.join(format!("p_{k:03}.png")));
        assert!(frame == decode_png(&d.join(&own)), "step {k} over its own range differs from {own}");
    }
    assert_ne!(decode_png(&d.join("s_000.png")), decode_png(&d.join("p_000.png")), "the ranges differ");
}

#[test]
fn a_mesh_that_changes_gets_its_own_prep_one_and_renders_as_its_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_warped_step(&d.join("m_0.vtk"), 1.0, |p| p[0] + p[1]);
    write_warped_step(&d.join("m_1.vtk"), 1.2, |p| p[0] + p[1]);
    std::fs::write(d.join("t.tf"), TF).unwrap();
    // A fixed camera and range, so that each frame can equal its file rendered alone.
    let common =
        ["--size", "40x30", "--tf", "t.tf", "--range", "0", "3", "--position", "3,2,9", "--focal", "0.5,0.5,0.5"];
    let run = tetray(&[&["render", "m_*.vtk", "--time", "all", "-o", "m.png", "--stats"][..], &common].concat(), d);
    assert!(run.status.success(), "{}", stderr(&run));
    let stats = String::from_utf8_lossy(&run.stdout);
    assert!(stats.contains("Prep I: done for each of the 2 steps"), "{stats}");
    for k in 0..2 {
        let alone = format!("alone_{k}.png");
        let file = format!("m_{k}.vtk");
        let one = tetray(&[&["render", &file, "-o", &alone][..], &common].concat(), d);
        assert!(one.status.success(), "{}", stderr(&one));
        assert!(decode_png(&d.join(format!("m_{k:03}.png"))) == decode_png(&d.join(&alone)), "step {k}");
    }
    assert_ne!(decode_png(&d.join("m_000.png")), decode_png(&d.join("m_001.png")), "the mesh changed");
}

#[test]
fn the_statistics_json_says_which_steps_reused_prep_one() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    two_steps(d);
    let run =
        tetray(&["render", "run_*.vtk", "--time", "1,0", "--size", "24", "-o", "s.gif", "--stats-json", "s.json"], d);
    assert!(run.status.success(), "{}", stderr(&run));
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("s.json")).unwrap()).unwrap();
    let frames = json["frames"].as_array().unwrap();
    let steps: Vec<(u64, bool)> =
        frames.iter().map(|f| (f["step"].as_u64().unwrap(), f["prep1_reused"].as_bool().unwrap())).collect();
    assert_eq!(steps, [(1, false), (0, true)]);
    assert_eq!(decode_gif(&d.join("s.gif")).len(), 2);
}

#[test]
fn bad_time_specs_are_clear_errors_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    two_steps(d);
    for (spec, says) in [("5", "past the last step, 1"), ("1:0", "empty"), ("x", "'x' is not a step index")] {
        let run = tetray(&["render", "run_*.vtk", "--time", spec, "-o", "x.gif"], d);
        assert_eq!(run.status.code(), Some(1), "--time {spec}");
        let e = stderr(&run);
        assert!(e.contains(&format!("--time {spec}")) && e.contains(says), "--time {spec}: {e}");
    }
    let run = tetray(&["render", "--time", "all", "-o", "x.gif"], d);
    assert!(stderr(&run).contains("--time needs a series"), "{}", stderr(&run));
    let run = tetray(&["render", "-o", "x.avi"], d);
    assert!(stderr(&run).contains("unknown image format"), "{}", stderr(&run));
    assert_eq!(listing(d), ["run_0.vtk", "run_1.vtk"]);
}

/// Ctrl-C during an animation: the numbered PNG frames written so far stay, each complete; an animated
/// file is not left at all, nor any temporary file.
#[cfg(unix)]
#[test]
fn an_interrupt_keeps_complete_frames_and_leaves_no_broken_video() {
    use std::io::Read;
    use std::process::Stdio;
    use std::sync::{Arc, Mutex};
    use std::time::{Duration, Instant};
    for out in ["f.png", "f.apng"] {
        let dir = tempfile::tempdir().unwrap();
        // Frames of a megapixel print their progress, which tells when the second frame is under way.
        let mut child = Command::new(env!("CARGO_BIN_EXE_tetray"))
            .args(["render", "--size", "1024", "--frames", "50", "-o", out])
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
        while !String::from_utf8_lossy(&err.lock().unwrap()).contains("frame 2/50:") {
            assert!(start.elapsed() < Duration::from_secs(300), "no progress from the render");
            if let Some(status) = child.try_wait().unwrap() {
                panic!("the render ended before it could be interrupted: {status}");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let kill = Command::new("sh").args(["-c", &format!("kill -INT {}", child.id())]).status().expect("run sh");
        assert!(kill.success());
        let status = child.wait().unwrap();
        reader.join().unwrap();
        let err = String::from_utf8_lossy(&err.lock().unwrap()).into_owned();
        assert_eq!(status.code(), Some(130), "{err}");
        let left = listing(dir.path());
        if out == "f.png" {
            assert!(!left.is_empty() && left.len() < 50, "{left:?}");
            for name in &left {
                assert!(name.starts_with("f_") && name.ends_with(".png"), "{left:?}");
                assert_eq!(decode_png(&dir.path().join(name)).0, 1024, "{name} is complete");
            }
        } else {
            assert!(left.is_empty(), "files left behind: {left:?}");
        }
    }
}
