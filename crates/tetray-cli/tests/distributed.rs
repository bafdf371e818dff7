//! `mpiexec -n N tetray render --distributed` (the CLI built with `--features mpi`): the image of N
//! ranks equals the single-process `tetray render` of the same arguments within 1e-6 per channel, for
//! 1 to 4 ranks, compact (Morton curve, METIS), random and striped partitions, both projections, the camera inside the mesh,
//! MIP, clipping with isosurfaces and flat lighting, smooth lighting; a `.pvtu` of N pieces, or N files matched by a pattern, give each rank its own; bad input ends the
//! whole job with a message. Needs
//! an MPI launcher (`.ci/run` installs OpenMPI). Without the feature, `--distributed` is a clear error.

use std::path::Path;
use std::process::{Command, Output};

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[cfg(not(feature = "mpi"))]
#[test]
fn without_mpi_distributed_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_tetray"))
        .args(["render", "--distributed", "-o", "x.png"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("built without MPI"), "{}", stderr(&out));
    assert!(!dir.path().join("x.png").exists());
}

#[cfg(feature = "mpi")]
#[path = "../../tetray-dist/tests/support/pieces.rs"]
mod pieces;

#[cfg(feature = "mpi")]
fn mpiexec(ranks: usize, args: &[&str], dir: &Path) -> Output {
    let mut cmd = Command::new("mpiexec");
    // OpenMPI refuses more ranks than cores, and root, unless told (MPICH ignores these).
    cmd.env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("OMPI_MCA_rmaps_base_oversubscribe", "1")
        .current_dir(dir);
    cmd.args(["-n", &ranks.to_string(), env!("CARGO_BIN_EXE_tetray"), "render", "--distributed"]).args(args);
    cmd.output().expect("mpiexec (install OpenMPI or MPICH)")
}

#[cfg(feature = "mpi")]
fn single(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tetray")).arg("render").args(args).current_dir(dir).output().expect("tetray")
}

/// The float values of a `.npy` file that tetray wrote (little-endian f32).
#[cfg(feature = "mpi")]
fn npy(path: &Path) -> Vec<f32> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    let header = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    bytes[10 + header..].chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect()
}

#[cfg(feature = "mpi")]
fn largest_difference(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len(), "image sizes");
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

#[cfg(feature = "mpi")]
#[test]
fn ranks_render_the_single_process_image() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A transfer function file without a range: the range is the field's over all ranks.
    std::fs::write(d.join("tf.txt"), "0 0.1 0.2 1.0 0.0\n128 1.0 0.5 0.0 0.4\n255 1.0 1.0 0.8 0.9\n").unwrap();
    let views: [(&str, &[&str]); 7] = [
        ("smooth shade", &["--shade", "--iso", "0.4", "--azimuth", "-30"]),
        ("orbit", &["--azimuth", "40", "--elevation", "25"]),
        (
            "clip, iso, shade",
            &["--clip", "0,1.2,0:0.2,-1,0.3", "--iso", "0.6:1,0.4,0.1:0.5", "--shade", "--normals", "flat"],
        ),
        ("tf file", &["--tf", "tf.txt", "--azimuth", "200"]),
        ("ortho", &["--ortho", "--azimuth", "-70"]),
        ("inside", &["--position", "0.5,0.45,0.5", "--focal", "1,0.6,0.7", "--view-angle", "70"]),
        ("mip", &["--integrator", "mip", "--azimuth", "120"]),
    ];
    for (view, extra) in views {
        let mut args: Vec<&str> = vec!["--size", "40x32", "-q", "-o", "s.png", "--float-output", "s.npy"];
        args.extend(extra);
        let out = single(&args, d);
        assert!(out.status.success(), "{view}: {}", stderr(&out));
        let expected = npy(&d.join("s.npy"));
        assert!(expected.iter().any(|&v| v > 0.0), "{view}: the view misses the mesh");
        for partition in ["sfc", "random", "striped", "metis"] {
            for ranks in 1..=4 {
                let mut args: Vec<&str> = vec!["--size", "40x32", "-q", "-o", "d.png", "--float-output", "d.npy"];
                args.extend(extra);
                args.extend(["--partition", partition]);
                let out = mpiexec(ranks, &args, d);
                assert!(out.status.success(), "{view} {partition} {ranks}: {}", stderr(&out));
                let e = largest_difference(&npy(&d.join("d.npy")), &expected);
                assert!(e <= 1e-6, "{view} {partition} {ranks} ranks: {e:.3e} from the single-process image");
                std::fs::remove_file(d.join("d.npy")).unwrap();
            }
            // Radix-k rounds in groups of 2 give the same image.
            if partition == "striped" {
                let mut args: Vec<&str> = vec!["--size", "40x32", "-q", "-o", "d.png", "--float-output", "d.npy"];
                args.extend(extra);
                args.extend(["--partition", partition, "--radix-k", "2"]);
                let out = mpiexec(4, &args, d);
                assert!(out.status.success(), "{view} radix-k: {}", stderr(&out));
                let e = largest_difference(&npy(&d.join("d.npy")), &expected);
                assert!(e <= 1e-6, "{view} {partition} radix-k 4 ranks: {e:.3e} from the single-process image");
            }
            if view != "orbit" && view != "mip" {
                break; // one partition for the other views
            }
        }
    }
}

#[cfg(feature = "mpi")]
#[test]
fn each_rank_renders_its_own_piece_of_a_pvtu() {
    use tetray_dist::partition::{extract, partition, Scheme};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mesh = tetray::structured::default_dataset_with_size([16, 13, 11]);
    pieces::write_vtu(&d.join("whole.vtu"), &mesh);
    std::fs::write(d.join("tf.txt"), "0 0.1 0.2 1.0 0.0\n128 1.0 0.5 0.0 0.4\n255 1.0 1.0 0.8 0.9\n").unwrap();
    // The single-process image and its view state (camera, transfer function, range), which the ranks
    // take: tetray's own transfer function would come from rank 0's piece alone.
    let base = ["--size", "40x32", "-q", "--azimuth", "30"];
    let mut args = vec!["whole.vtu", "-o", "s.png", "--float-output", "s.npy", "--save-state", "view.json"];
    args.extend(base);
    let out = single(&args, d);
    assert!(out.status.success(), "{}", stderr(&out));
    let expected = npy(&d.join("s.npy"));
    for ranks in [2, 3] {
        let owner = partition(&mesh, ranks, Scheme::Striped { stripes: 2 });
        let mut sources = String::new();
        for r in 0..ranks {
            pieces::write_vtu(&d.join(format!("part_{ranks}_{r}.vtu")), &extract(&mesh, &owner, r as u32).unwrap());
            sources.push_str(&format!("<Piece Source=\"part_{ranks}_{r}.vtu\"/>\n"));
        }
        let pvtu = format!("whole_{ranks}.pvtu");
        pieces::write_pvtu(&d.join(&pvtu), &sources);
        let mut args = vec![pvtu.as_str(), "--state", "view.json", "-o", "d.png", "--float-output", "d.npy", "--stats"];
        args.extend(["--stats-json", "stats.json", "-q"]);
        let out = mpiexec(ranks, &args, d);
        assert!(out.status.success(), "{ranks} ranks: {}", stderr(&out));
        // Each rank held its piece only, and the statistics file has every rank.
        let err = stderr(&out);
        let stats = std::fs::read_to_string(d.join("stats.json")).unwrap();
        for r in 0..ranks {
            let cells = owner.iter().filter(|&&o| o == r as u32).count();
            assert!(err.contains(&format!("rank {r}, read_s ")), "rank {r} of {ranks}: {err}");
            assert!(stats.contains(&format!("\"rank\": {r}, ")), "{stats}");
            assert!(stats.contains(&format!("\"cells\": {cells}, ")), "rank {r} of {ranks}: {stats}");
        }
        let e = largest_difference(&npy(&d.join("d.npy")), &expected);
        assert!(e <= 1e-6, "{ranks} ranks: {e:.3e} from the single-process image");
        // A transfer function file without a range: the range is the field's over all pieces.
        let tf_args = ["--tf", "tf.txt", "--size", "40x32", "--azimuth", "30", "-q", "--float-output"];
        let out = single(&[&["whole.vtu", "-o", "t.png"][..], &tf_args, &["t.npy"]].concat(), d);
        assert!(out.status.success(), "{}", stderr(&out));
        let out = mpiexec(ranks, &[&[pvtu.as_str(), "-o", "dt.png"][..], &tf_args, &["dt.npy"]].concat(), d);
        assert!(out.status.success(), "{ranks} ranks: {}", stderr(&out));
        let e = largest_difference(&npy(&d.join("dt.npy")), &npy(&d.join("t.npy")));
        assert!(e <= 1e-6, "{ranks} ranks, --tf: {e:.3e} from the single-process image");
        // One file per rank, by a pattern, in the order of the files' numbers.
        let pattern = format!("part_{ranks}_%d.vtu");
        let out =
            mpiexec(ranks, &[pattern.as_str(), "--state", "view.json", "-o", "p.png", "--float-output", "p.npy"], d);
        assert!(out.status.success(), "{ranks} ranks, {pattern}: {}", stderr(&out));
        let e = largest_difference(&npy(&d.join("p.npy")), &expected);
        assert!(e <= 1e-6, "{ranks} ranks, {pattern}: {e:.3e} from the single-process image");
        // As many files as ranks, or an error saying so.
        let out = mpiexec(ranks + 1, &[pattern.as_str(), "-o", "q.png"], d);
        assert!(!out.status.success() && !d.join("q.png").exists());
        let says = format!(
            "the pattern matches {ranks} files, and one file per rank needs as many as the ranks ({})",
            ranks + 1
        );
        assert!(stderr(&out).contains(&says), "{}", stderr(&out));
        // Without the state, tetray's own transfer function (from rank 0's piece) still renders.
        let out = mpiexec(ranks, &[pvtu.as_str(), "-o", "own.png", "-q", "--size", "24"], d);
        assert!(out.status.success() && d.join("own.png").exists(), "{ranks} ranks: {}", stderr(&out));
    }
}

#[cfg(feature = "mpi")]
#[test]
fn bad_input_ends_the_job_with_a_message_and_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = mpiexec(2, &["/nonexistent/mesh.vtu", "-o", "x.png"], d);
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(err.contains("rank") && err.contains("/nonexistent/mesh.vtu"), "{err}");
    let out = mpiexec(2, &["--scalar", "nothing", "-o", "x.png"], d);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("nothing"), "{}", stderr(&out));
    for (args, says) in [
        (&["--frames", "3", "-o", "x.png"][..], "--frames"),
        (&["-o", "x.gif"][..], "one image"),
        (&["--early-termination", "0.99", "-o", "x.png"][..], "early termination"),
    ] {
        let out = mpiexec(1, args, d);
        assert!(!out.status.success(), "{args:?}");
        assert!(stderr(&out).contains(says), "{args:?}: {}", stderr(&out));
    }
    assert!(std::fs::read_dir(d).unwrap().next().is_none(), "files left behind");
}
