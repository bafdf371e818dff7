//! Real MPI (the `mpi` feature): `mpiexec -n N tetray-mpi` for N = 1..4 gives the same image, bit for
//! bit, as the same partition composited through the in-process communicator, and the single-process
//! image within 1e-6. Needs an MPI launcher (`.ci/run` installs OpenMPI): without one these tests fail
//! rather than skip, since the feature was asked for.
#![cfg(feature = "mpi")]

use std::process::Command;
#[path = "support/pieces.rs"]
mod pieces;
use pieces::{write_pvtu, write_vtu};
use tetray::camera::{Camera, Orbit};
use tetray::frame::ImageSize;
use tetray::integrate::IntegratorKind;
use tetray::{RenderSettings, Scene};
use tetray_dist::comm::{Communicator, InProcess};
use tetray_dist::partition::{extract, partition, Scheme};

fn mpiexec(ranks: usize, args: &[&str]) -> std::process::Output {
    let mut cmd = Command::new("mpiexec");
    // OpenMPI refuses more ranks than cores, and root, unless told (MPICH ignores these).
    cmd.env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("OMPI_MCA_rmaps_base_oversubscribe", "1");
    cmd.args(["-n", &ranks.to_string(), env!("CARGO_BIN_EXE_tetray-mpi")]).args(args);
    cmd.output().expect("mpiexec (install OpenMPI or MPICH)")
}

fn settings(mip: bool) -> RenderSettings {
    let mesh_bounds = tetray::structured::default_dataset().bounds();
    let camera = Camera::orbit(&mesh_bounds, &Orbit { azimuth_deg: 40.0, elevation_deg: 25.0, ..Orbit::default() })
        .expect("camera");
    let mut s = RenderSettings::new(camera, ImageSize { width: 48, height: 40 });
    if mip {
        s.options.integrator = IntegratorKind::Mip;
    }
    s
}

#[test]
fn mpi_ranks_composite_as_the_in_process_ranks_do() {
    let mesh = tetray::structured::default_dataset();
    let dir = std::env::temp_dir().join(format!("tetray-mpi-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let single = Scene::new(mesh.clone()).expect("scene");
    for (name, scheme) in [
        ("sfc", Scheme::SpaceFillingCurve),
        ("striped", Scheme::Striped { stripes: 5 }),
        ("random", Scheme::Random { seed: 11 }),
    ] {
        for ranks in 1..=4 {
            let mip = ranks == 3;
            let s = settings(mip);
            let raw = dir.join(format!("{name}_{ranks}.f32"));
            let mut args = vec!["--size", "48x40", "--azimuth", "40", "--elevation", "25", "--partition", name];
            if mip {
                args.push("--mip");
            }
            let raw_arg = raw.display().to_string();
            args.extend(["--raw", &raw_arg]);
            let out = mpiexec(ranks, &args);
            assert!(out.status.success(), "{name} {ranks} ranks: {}", String::from_utf8_lossy(&out.stderr));
            let bytes = std::fs::read(&raw).expect("raw image");
            let mpi: Vec<f32> = bytes.chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect();
            let owner = partition(&mesh, ranks, scheme);
            let in_process = InProcess::run(ranks, |comm| {
                let scene = Scene::new(extract(&mesh, &owner, comm.rank() as u32).unwrap()).unwrap();
                tetray_dist::render(comm, &scene, &s).unwrap().0
            });
            let image = in_process[0].as_ref().expect("rank 0's image");
            let expected: Vec<f32> = image.pixels.iter().flatten().copied().collect();
            assert_eq!(mpi.len(), expected.len(), "{name} {ranks} ranks: image size");
            let differing = mpi.iter().zip(&expected).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
            assert_eq!(differing, 0, "{name} {ranks} ranks: {differing} values differ from the in-process ranks'");
            let whole = single.render(&s, Default::default()).expect("render").image;
            let e = whole.pixels.iter().flatten().zip(&mpi).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
            assert!(e <= 1e-6, "{name} {ranks} ranks: {e:.3e} from the single-process image");
            assert!(expected.iter().any(|&v| v > 0.0), "the view misses the mesh");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Radix-k over MPI gives the image of radix-k through the in-process ranks, bit for bit.
#[test]
fn radix_k_over_mpi_is_radix_k_in_process() {
    let mesh = tetray::structured::default_dataset();
    let dir = std::env::temp_dir().join(format!("tetray-mpi-radix-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let s = settings(false);
    for ranks in 1..=4 {
        let raw = dir.join(format!("radix_{ranks}.f32"));
        let raw_arg = raw.display().to_string();
        let args = ["--size", "48x40", "--azimuth", "40", "--elevation", "25", "--partition", "striped"];
        let out = mpiexec(ranks, &[&args[..], &["--radix-k", "2", "--raw", &raw_arg]].concat());
        assert!(out.status.success(), "{ranks} ranks: {}", String::from_utf8_lossy(&out.stderr));
        let bytes = std::fs::read(&raw).expect("raw image");
        let mpi: Vec<f32> = bytes.chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect();
        let owner = partition(&mesh, ranks, Scheme::Striped { stripes: 5 });
        let in_process = InProcess::run(ranks, |comm| {
            let scene = Scene::new(extract(&mesh, &owner, comm.rank() as u32).unwrap()).unwrap();
            tetray_dist::render_with(comm, &scene, &s, tetray_dist::Compositor::RadixK { radix: 2 }).unwrap().0
        });
        let expected: Vec<f32> =
            in_process[0].as_ref().expect("rank 0's image").pixels.iter().flatten().copied().collect();
        let differing = mpi.iter().zip(&expected).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
        assert_eq!((mpi.len(), differing), (expected.len(), 0), "{ranks} ranks");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn every_rank_reports_its_figures_in_the_stats_file() {
    let path = std::env::temp_dir().join(format!("tetray-mpi-stats-{}.json", std::process::id()));
    let out = mpiexec(4, &["--size", "32x32", "--partition", "striped", "--stats-json", &path.display().to_string()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&path).expect("stats file");
    std::fs::remove_file(&path).ok();
    for rank in 0..4 {
        assert!(text.contains(&format!("\"rank\": {rank},")), "rank {rank} missing from {text}");
    }
    assert_eq!(text.matches("\"failed_rays\": 0,").count(), 4, "{text}");
    // Striped parts: every rank sends fragments to the others.
    assert_eq!(text.matches("\"bytes_sent\": 0,").count(), 0, "{text}");
}

#[test]
fn a_failing_rank_ends_the_job_with_a_message() {
    let out = mpiexec(2, &["/nonexistent/mesh.vtu", "--size", "8x8"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("tetray-mpi: rank") && stderr.contains("/nonexistent/mesh.vtu"), "{stderr}");
}

#[test]
fn each_rank_reads_its_own_piece_of_a_pvtu() {
    let mesh = tetray::structured::default_dataset_with_size([16, 13, 11]);
    let dir = std::env::temp_dir().join(format!("tetray-mpi-pvtu-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let settings = {
        let camera =
            Camera::orbit(&mesh.bounds(), &Orbit { azimuth_deg: 40.0, elevation_deg: 25.0, ..Orbit::default() })
                .expect("camera");
        let mut s = RenderSettings::new(camera, ImageSize { width: 48, height: 40 });
        s.field = Some("density".into());
        s
    };
    let whole = Scene::new(mesh.clone()).expect("scene").render(&settings, Default::default()).expect("render").image;
    for ranks in [2, 3] {
        // The pieces a solver on `ranks` ranks would write: a striped partition, so that rays cross them often.
        let owner = partition(&mesh, ranks, Scheme::Striped { stripes: 2 });
        let mut sources = String::new();
        for r in 0..ranks {
            write_vtu(&dir.join(format!("part_{ranks}_{r}.vtu")), &extract(&mesh, &owner, r as u32).expect("part"));
            sources.push_str(&format!("<Piece Source=\"part_{ranks}_{r}.vtu\"/>\n"));
        }
        let pvtu = dir.join(format!("whole_{ranks}.pvtu"));
        write_pvtu(&pvtu, &sources);
        let raw = dir.join(format!("pvtu_{ranks}.f32"));
        let out = mpiexec(
            ranks,
            &[
                &pvtu.display().to_string(),
                "--size",
                "48x40",
                "--azimuth",
                "40",
                "--elevation",
                "25",
                "--stats",
                "--raw",
                &raw.display().to_string(),
            ],
        );
        assert!(out.status.success(), "{ranks} ranks: {}", String::from_utf8_lossy(&out.stderr));
        // Each rank held its piece only, not the whole mesh.
        let stderr = String::from_utf8_lossy(&out.stderr);
        for r in 0..ranks {
            let cells = owner.iter().filter(|&&o| o == r as u32).count();
            assert!(stderr.contains(&format!("rank {r}, cells {cells},")), "rank {r} of {ranks}: {stderr}");
        }
        let bytes = std::fs::read(&raw).expect("raw image");
        let got: Vec<f32> = bytes.chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect();
        let e = whole.pixels.iter().flatten().zip(&got).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        assert_eq!(got.len(), whole.pixels.len() * 4);
        assert!(e <= 1e-6, "{ranks} ranks: {e:.3e} from the single-process image");
    }
    std::fs::remove_dir_all(&dir).ok();
}
