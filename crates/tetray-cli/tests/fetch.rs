//! `tetray fetch` and `example:NAME`, run as the real binary against a loopback HTTP server written here:
//! a generated mesh through a registry of its own ($TETRAY_DATA_REGISTRY), and the shared datasets
//! through the built-in registry. Every run gets its own cache ($TETRAY_DATA_DIR).
#![cfg(feature = "fetch")]

use std::io::{BufRead, BufReader, Write};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// Serves the files under `root` (each connection one request, then closed), or with `corrupt` those
/// files with every byte changed; counts the requests.
fn serve(root: PathBuf, corrupt: bool) -> (String, Arc<AtomicUsize>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let base = format!("http://{}", listener.local_addr().unwrap());
    let requests = Arc::new(AtomicUsize::new(0));
    let count = requests.clone();
    std::thread::spawn(move || {
        for mut stream in listener.incoming().flatten() {
            let mut reader = BufReader::new(stream.try_clone().unwrap());
            let mut request = String::new();
            let _ = reader.read_line(&mut request);
            let mut line = String::new();
            while reader.read_line(&mut line).map(|n| n > 2).unwrap_or(false) {
                line.clear();
            }
            count.fetch_add(1, Ordering::Relaxed);
            let path = request.split_whitespace().nth(1).unwrap_or("/").trim_start_matches('/').to_string();
            let (status, body) = match std::fs::read(root.join(path)) {
                Ok(bytes) if corrupt => (200, bytes.iter().map(|b| b ^ 0x55).collect()),
                Ok(bytes) => (200, bytes),
                Err(_) => (404, b"not found".to_vec()),
            };
            let head = format!("HTTP/1.1 {status} X\r\nContent-Length: {}\r\nConnection: close\r\n\r\n", body.len());
            let _ = stream.write_all(head.as_bytes()).and_then(|()| stream.write_all(&body));
        }
    });
    (base, requests)
}

/// A cube of 5 tetrahedra as legacy VTK with two point fields, `first` and `second`.
fn cube_vtk() -> String {
    let points = "0 0 0\n1 0 0\n0 1 0\n1 1 0\n0 0 1\n1 0 1\n0 1 1\n1 1 1\n";
    let tets = [[0, 1, 2, 4], [1, 2, 3, 7], [1, 4, 5, 7], [2, 4, 6, 7], [1, 2, 4, 7]];
    let cells: String = tets.iter().map(|t| format!("4 {} {} {} {}\n", t[0], t[1], t[2], t[3])).collect();
    format!(
        "# vtk DataFile Version 3.0\ncube\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 8 float\n{points}CELLS 5 25\n{cells}\
         CELL_TYPES 5\n10\n10\n10\n10\n10\nPOINT_DATA 8\nSCALARS first float 1\nLOOKUP_TABLE default\n0 1 2 3 4 5 6 7\n\
         SCALARS second float 1\nLOOKUP_TABLE default\n7 6 5 4 3 2 1 0\n"
    )
}

struct Fixture {
    /// The files the server serves: `cube/cube.vtk`.
    mirror: tempfile::TempDir,
    /// The registry naming them (dataset `cube`, field `second`).
    registry: PathBuf,
    cache: tempfile::TempDir,
    work: tempfile::TempDir,
}

fn fixture() -> Fixture {
    let mirror = tempfile::tempdir().unwrap();
    std::fs::create_dir(mirror.path().join("cube")).unwrap();
    let vtk = cube_vtk();
    std::fs::write(mirror.path().join("cube/cube.vtk"), &vtk).unwrap();
    let sha256 = tetray_fetch::sha256_of_file(&mirror.path().join("cube/cube.vtk")).unwrap();
    let registry = mirror.path().join("registry.json");
    let json = format!(
        r#"{{"datasets": [{{"name": "cube", "description": "five tets", "mesh": "cube/cube.vtk", "scalar": "second",
            "files": [{{"name": "cube/cube.vtk", "url": "https://example.invalid/cube.vtk", "size": {}, "sha256": "{sha256}"}}]}}]}}"#,
        vtk.len()
    );
    std::fs::write(&registry, json).unwrap();
    Fixture { mirror, registry, cache: tempfile::tempdir().unwrap(), work: tempfile::tempdir().unwrap() }
}

fn tetray(args: &[&str], dir: &Path, env: &[(&str, &Path)], base: &str) -> Output {
    let mut command = Command::new(env!("CARGO_BIN_EXE_tetray"));
    command.args(args).current_dir(dir).env("TETRAY_DATA_URL", base).env_remove("TETRAY_DATA_REGISTRY");
    for (name, value) in env {
        command.env(name, value);
    }
    command.output().expect("run tetray")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let path = entry.path();
        if path.is_dir() {
            out.extend(files_under(&path));
        } else {
            out.push(path);
        }
    }
    out
}

#[test]
fn fetch_lists_downloads_once_and_example_names_open_with_their_field() {
    let f = fixture();
    let (base, requests) = serve(f.mirror.path().to_path_buf(), false);
    let env = [("TETRAY_DATA_REGISTRY", f.registry.as_path()), ("TETRAY_DATA_DIR", f.cache.path())];
    let run = |args: &[&str]| tetray(args, f.work.path(), &env, &base);

    let list = run(&["fetch", "--list"]);
    assert!(list.status.success(), "{}", text(&list.stderr));
    let line =
        |out: &Output| text(&out.stdout).lines().find(|l| l.trim_start().starts_with("cube ")).unwrap().to_string();
    assert!(line(&list).contains("five tets") && !line(&list).contains("cached"), "{}", text(&list.stdout));

    let fetched = run(&["fetch", "cube"]);
    assert!(fetched.status.success(), "{}", text(&fetched.stderr));
    let cached = f.cache.path().join("cube").join("cube.vtk");
    assert_eq!(text(&fetched.stdout).trim(), cached.display().to_string());
    assert!(text(&fetched.stderr).contains(&format!("fetching cube/cube.vtk (0.0 MB) from {base}/cube/cube.vtk")));
    assert_eq!(std::fs::read_to_string(&cached).unwrap(), cube_vtk());
    assert_eq!(requests.load(Ordering::Relaxed), 1);
    assert!(line(&run(&["fetch", "--list"])).contains("cached"));

    // From the cache: no request, no message; the registry's field unless --scalar says otherwise.
    let render = run(&["render", "example:cube", "--size", "16", "-o", "a.png", "--save-state", "a.json"]);
    assert!(render.status.success(), "{}", text(&render.stderr));
    assert!(!text(&render.stderr).contains("fetching"), "{}", text(&render.stderr));
    let state = std::fs::read_to_string(f.work.path().join("a.json")).unwrap();
    assert!(state.contains("\"field\": \"second\""), "{state}");
    let render =
        run(&["render", "example:cube", "--scalar", "first", "--size", "16", "-o", "b.png", "--save-state", "b.json"]);
    assert!(render.status.success(), "{}", text(&render.stderr));
    assert!(std::fs::read_to_string(f.work.path().join("b.json")).unwrap().contains("\"field\": \"first\""));
    let info = run(&["info", "example:cube"]);
    assert!(info.status.success() && text(&info.stdout).contains("tetrahedra      5"), "{}", text(&info.stdout));
    assert_eq!(requests.load(Ordering::Relaxed), 1);
}

#[test]
fn a_wrong_hash_fails_and_leaves_nothing_in_the_cache() {
    let f = fixture();
    let (base, _) = serve(f.mirror.path().to_path_buf(), true);
    let env = [("TETRAY_DATA_REGISTRY", f.registry.as_path()), ("TETRAY_DATA_DIR", f.cache.path())];
    for args in [&["fetch", "cube"][..], &["render", "example:cube", "-o", "x.png"][..]] {
        let out = tetray(args, f.work.path(), &env, &base);
        assert_eq!(out.status.code(), Some(1));
        let stderr = text(&out.stderr);
        assert!(
            stderr.contains(&format!("tetray: error: cube: cube/cube.vtk downloaded from {base}/cube/cube.vtk is not the registered file: its sha256 is ")),
            "{stderr}"
        );
        assert_eq!(files_under(f.cache.path()), Vec::<PathBuf>::new());
        assert!(!f.work.path().join("x.png").exists());
    }
}

#[test]
fn unknown_names_and_missing_paths_point_at_the_datasets() {
    let f = fixture();
    let env = [("TETRAY_DATA_REGISTRY", f.registry.as_path()), ("TETRAY_DATA_DIR", f.cache.path())];
    let error = |args: &[&str]| {
        let out = tetray(args, f.work.path(), &env, "http://127.0.0.1:9");
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        text(&out.stderr)
    };
    assert!(error(&["render", "example:cub"]).contains("no dataset named 'cub'; the datasets are: cube"));
    assert!(error(&["fetch", "cub"]).contains("no dataset named 'cub'"));
    for missing in ["cube", "some/where/cube.vtk"] {
        let message = error(&["render", missing]);
        assert!(
            message.contains(&format!(
                "tetray: error: {missing}: no such file; tetray has a dataset 'cube' (five tets): use example:cube"
            )),
            "{message}"
        );
    }
    // Not a dataset: the reader's own error.
    assert!(error(&["info", "other.vtk"]).contains("other.vtk: cannot read the file"));
}

#[test]
fn the_papers_blunt_fin_renders_by_name_from_the_shared_files() {
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    if !shared.is_dir() {
        eprintln!("skipping: {} is absent (the shared datasets live beside the repository)", shared.display());
        return;
    }
    let (base, requests) = serve(shared, false);
    let (cache, work) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let out = tetray(
        &["render", "example:blunt_fin", "--size", "48", "--stats", "-o", "fin.png"],
        work.path(),
        &[("TETRAY_DATA_DIR", cache.path())],
        &base,
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(stdout.contains("bluntfinxyz.bin") && stdout.contains("48x48"), "{stdout}");
    assert!(work.path().join("fin.png").is_file());
    assert_eq!(requests.load(Ordering::Relaxed), 2, "the grid and its solution");
}
