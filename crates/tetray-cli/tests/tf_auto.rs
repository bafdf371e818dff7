//! `tetray tf auto` on every shared dataset (skipped with a message when ../shared/data is absent) and on
//! the built-in one: the transfer function it writes must render an image that is neither empty nor
//! saturated, and that differs from a plain one's (the engine's built-in viridis ramp, blind to the data).
//!
//! Bounds, on 96x96 renders in the default view (all pixels, including the background):
//! * not empty: at least 3% of the pixels have alpha > 0.02 ("covered");
//! * not saturated: the mean alpha of the covered pixels is between 0.15 and 0.9, and at most half of
//!   them have alpha > 0.95;
//! * different: over the pixels either render covers, the mean |alpha_auto - alpha_default| is >= 0.1.
//!
//! (Measured when written, on the 11 datasets: coverage 0.08 to 0.49, covered mean alpha 0.26 to 0.81, at
//! most 46% of the covered pixels above 0.95 (spx; the others 36% or less), alpha difference 0.24 to 0.77.)

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tetray(args: &[String], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tetray")).args(args).current_dir(dir).output().expect("run tetray")
}

fn ok(out: &Output, what: &str) {
    assert!(out.status.success(), "{what}: {}", String::from_utf8_lossy(&out.stderr));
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

/// The alpha channel of a premultiplied RGBA .npy written by `--float-output`.
fn npy_alpha(path: &Path) -> Vec<f32> {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
    assert!(header.contains("'<f4'") && header.contains(", 4)"), "{header}");
    bytes[10 + header_len..].chunks(16).map(|p| f32::from_le_bytes(p[12..16].try_into().unwrap())).collect()
}

struct Measure {
    coverage: f64,
    covered_mean: f64,
    saturated: f64,
}

fn measure(alpha: &[f32]) -> Measure {
    let covered: Vec<f32> = alpha.iter().cloned().filter(|&a| a > 0.02).collect();
    let n = covered.len().max(1) as f64;
    Measure {
        coverage: covered.len() as f64 / alpha.len() as f64,
        covered_mean: covered.iter().map(|&a| a as f64).sum::<f64>() / n,
        saturated: covered.iter().filter(|&&a| a > 0.95).count() as f64 / n,
    }
}

/// Runs `tf auto` and both renders for a dataset given by its arguments (mesh, --q, --scalar).
fn check(name: &str, data_args: &[String]) {
    let dir = tempfile::tempdir().unwrap();
    // `tetray <command...> <dataset arguments> <options...>`.
    let with = |command: &[&str], options: &[&str]| -> Vec<String> {
        let words = command.iter().map(|s| s.to_string());
        words.chain(data_args.iter().cloned()).chain(options.iter().map(|s| s.to_string())).collect()
    };
    let auto_args = with(&["tf", "auto"], &["-o", "tf.txt", "--histogram", "hist.png", "-q"]);
    ok(&tetray(&auto_args, dir.path()), "tf auto");
    let render = |tf: Option<&str>, out: &str| {
        let mut args = with(&["render"], &["--size", "96", "-q", "-o", "x.png", "--float-output", out]);
        if let Some(tf) = tf {
            args.extend(["--tf".to_string(), tf.to_string()]);
        }
        let out_run = tetray(&args, dir.path());
        ok(&out_run, "render");
        npy_alpha(&dir.path().join(out))
    };
    // A transfer function blind to the data: the engine's built-in viridis ramp (what `tetray render` used
    // before it chose one from the histogram itself).
    let plain = tetray::presets::TransferFile::new(tetray::transfer::TransferFunction::default_viridis());
    tetray::presets::write_transfer_file(&dir.path().join("plain.txt"), &plain).unwrap();
    let auto = render(Some("tf.txt"), "auto.npy");
    let default = render(Some("plain.txt"), "default.npy");
    let m = measure(&auto);
    let (mut diff, mut n) = (0.0, 0usize);
    for (a, d) in auto.iter().zip(&default) {
        if *a > 0.02 || *d > 0.02 {
            diff += (a - d).abs() as f64;
            n += 1;
        }
    }
    let diff = diff / n.max(1) as f64;
    eprintln!(
        "{name}: coverage {:.3}, covered mean alpha {:.3}, saturated {:.3}, alpha difference from the plain one {diff:.3}",
        m.coverage, m.covered_mean, m.saturated
    );
    assert!(m.coverage >= 0.03, "{name}: empty ({:.3} covered)", m.coverage);
    assert!((0.15..=0.9).contains(&m.covered_mean), "{name}: covered mean alpha {:.3}", m.covered_mean);
    assert!(m.saturated <= 0.5, "{name}: {:.3} of the covered pixels saturated", m.saturated);
    assert!(diff >= 0.1, "{name}: only {diff:.3} from a plain transfer function");
    // The histogram picture is there and is a PNG of the documented size.
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(dir.path().join("hist.png")).unwrap()));
    let info = decoder.read_info().unwrap();
    assert_eq!((info.info().width, info.info().height), (640, 320));
    // The file records the range it was made for.
    let text = std::fs::read_to_string(dir.path().join("tf.txt")).unwrap();
    assert!(text.contains("# tetray: range "), "{text}");
}

fn dataset(parts: &[&str]) -> Option<Vec<String>> {
    let data = shared_data()?;
    // Words after --scalar are field names; other words that are not options are files in the data folder.
    let mut out = Vec::new();
    for (i, p) in parts.iter().enumerate() {
        let is_name = i > 0 && parts[i - 1] == "--scalar";
        out.push(if p.starts_with("--") || is_name { p.to_string() } else { data.join(p).display().to_string() });
    }
    Some(out)
}

macro_rules! dataset_test {
    ($test:ident, $($part:expr),+) => {
        #[test]
        fn $test() {
            if let Some(args) = dataset(&[$($part),+]) {
                check(stringify!($test), &args);
            }
        }
    };
}

#[test]
fn default_dataset() {
    check("default dataset", &[]);
}

dataset_test!(blunt_fin, "blunt_fin/bluntfinxyz.bin", "--q", "blunt_fin/bluntfinq.bin");
dataset_test!(combustion_chamber, "combustion_chamber/combxyz.bin", "--q", "combustion_chamber/combq.bin");
// The LOx post's density is constant (1 everywhere): its velocity magnitude has structure.
dataset_test!(lox_post, "lox_post/postxyz.bin", "--q", "lox_post/postq.bin", "--scalar", "velocity_magnitude");
dataset_test!(spx, "spx/spx.vtk");
dataset_test!(vtk_post_pressure, "vtk_post_pressure_tets/post.vtk");
dataset_test!(vtk_cylinder, "vtk_cylinder_tets/CylinderLinear.vtk");
dataset_test!(vtk_small_tets_vtk, "vtk_small_tets/tetraMesh.vtk");
dataset_test!(vtk_small_tets_vtu, "vtk_small_tets/Tetrahedron.vtu");
dataset_test!(fea_bracket, "fea_bracket_quadtets/dataset.vtu");
dataset_test!(fire_ug, "fire_ug_hex/fire_ug.vtu");

#[test]
fn json_output_records_range_and_log_and_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let args: Vec<String> = ["tf", "auto", "--scalar", "radius", "--log-scale", "-o", "tf.json", "-q"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    ok(&tetray(&args, dir.path()), "tf auto json");
    let file = tetray::presets::parse_json(&std::fs::read_to_string(dir.path().join("tf.json")).unwrap()).unwrap();
    let mesh = tetray::structured::default_dataset();
    let range = mesh.field("radius").unwrap().finite_range().unwrap();
    assert_eq!(file.range, Some(range));
    assert!(file.log);
    assert!(file.description.unwrap().contains("'radius'"));
    assert!(file.transfer.opacity_nodes().iter().any(|n| n.opacity == 0.0));
    assert!(file.transfer.opacity_nodes().iter().any(|n| n.opacity > 0.0));
    assert_eq!(file.transfer.color_nodes(), &tetray::presets::colormap("viridis").unwrap()[..]);
}
