//! Downloads from a loopback HTTP server written here (std::net, one thread per connection): generated
//! files through a registry of their own, the shared datasets through the built-in registry, and servers
//! that misbehave (wrong bytes, a connection dropped mid-body, too many bytes, 404, a stall).
#![cfg(feature = "download")]

use std::io::{BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tetray_fetch::{Cache, FetchError, Fetcher, Registry};

/// What the server answers to one request.
struct Reply {
    status: u16,
    body: Vec<u8>,
    /// The Content-Length sent (default: the body's length).
    declared: Option<usize>,
    /// Wait this long before answering.
    stall: Option<Duration>,
}

impl Reply {
    fn ok(body: Vec<u8>) -> Reply {
        Reply { status: 200, body, declared: None, stall: None }
    }
    fn not_found() -> Reply {
        Reply { status: 404, body: b"not found".to_vec(), declared: None, stall: None }
    }
}

type Handler = dyn Fn(&str) -> Reply + Send + Sync;

/// A file's name in the cache and its bytes.
type NamedBytes = (String, Vec<u8>);

struct Server {
    base: String,
    /// Paths of the requests received, in order.
    requests: Arc<Mutex<Vec<String>>>,
}

impl Server {
    /// Serves `handler` on 127.0.0.1 at a free port. The accepting thread lives as long as the test
    /// process; every connection answers one request and closes.
    fn start(handler: impl Fn(&str) -> Reply + Send + Sync + 'static) -> Server {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let base = format!("http://{}", listener.local_addr().unwrap());
        let requests = Arc::new(Mutex::new(Vec::new()));
        let handler: Arc<Handler> = Arc::new(handler);
        let seen = requests.clone();
        std::thread::spawn(move || {
            for stream in listener.incoming().flatten() {
                let (handler, seen) = (handler.clone(), seen.clone());
                std::thread::spawn(move || answer(stream, &*handler, &seen));
            }
        });
        Server { base, requests }
    }

    /// Serves the files under `root` at their relative paths.
    fn files(root: PathBuf) -> Server {
        Server::start(move |path| match std::fs::read(root.join(path.trim_start_matches('/'))) {
            Ok(bytes) => Reply::ok(bytes),
            Err(_) => Reply::not_found(),
        })
    }

    fn request_count(&self) -> usize {
        self.requests.lock().unwrap().len()
    }
}

fn answer(stream: TcpStream, handler: &Handler, seen: &Mutex<Vec<String>>) {
    let mut reader = BufReader::new(stream.try_clone().unwrap());
    let mut request_line = String::new();
    if reader.read_line(&mut request_line).is_err() {
        return;
    }
    // The rest of the head, up to the empty line.
    let mut line = String::new();
    while reader.read_line(&mut line).map(|n| n > 2).unwrap_or(false) {
        line.clear();
    }
    let path = request_line.split_whitespace().nth(1).unwrap_or("/").to_string();
    seen.lock().unwrap().push(path.clone());
    let reply = handler(&path);
    if let Some(wait) = reply.stall {
        std::thread::sleep(wait);
    }
    let mut stream = stream;
    let head = format!(
        "HTTP/1.1 {} X\r\nContent-Length: {}\r\nContent-Type: application/octet-stream\r\nConnection: close\r\n\r\n",
        reply.status,
        reply.declared.unwrap_or(reply.body.len())
    );
    let _ = stream.write_all(head.as_bytes());
    let _ = stream.write_all(&reply.body);
    let _ = stream.flush();
    // Dropping the stream closes the connection, mid-body when fewer bytes were sent than declared.
}

/// Bytes that differ from file to file and do not compress into anything special.
fn generated(len: usize, seed: u64) -> Vec<u8> {
    let mut x = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (0..len)
        .map(|_| {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (x >> 56) as u8
        })
        .collect()
}

fn sha256(bytes: &[u8]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f");
    std::fs::write(&path, bytes).unwrap();
    tetray_fetch::sha256_of_file(&path).unwrap()
}

/// A registry of one dataset `tiny` with the files `tiny/mesh.bin` (300 kB) and `tiny/q.bin`, whose
/// upstream URLs are `{upstream}/up/...`.
fn tiny(upstream: &str) -> (Registry, Vec<NamedBytes>) {
    let files =
        vec![("tiny/mesh.bin".to_string(), generated(300_000, 1)), ("tiny/q.bin".to_string(), generated(777, 2))];
    let entries: Vec<String> = files
        .iter()
        .map(|(name, bytes)| {
            format!(
                r#"{{"name": "{name}", "url": "{upstream}/up/{name}", "size": {}, "sha256": "{}"}}"#,
                bytes.len(),
                sha256(bytes)
            )
        })
        .collect();
    let json = format!(
        r#"{{"datasets": [{{"name": "tiny", "description": "generated", "mesh": "tiny/mesh.bin", "q": "tiny/q.bin",
            "scalar": "s", "files": [{}]}}]}}"#,
        entries.join(", ")
    );
    (Registry::from_json(&json, "tiny.json").unwrap(), files)
}

/// Every file under `dir` (hidden ones too: a stray temporary download would be one).
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(entries) = std::fs::read_dir(dir) {
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                out.extend(files_under(&path));
            } else {
                out.push(path);
            }
        }
    }
    out
}

fn fetcher(cache: &Path, base: Option<&str>) -> Fetcher {
    Fetcher::new(Cache::new(cache))
        .base_url(base.map(str::to_string))
        .connect_timeout(Duration::from_secs(5))
        .read_timeout(Duration::from_secs(5))
}

#[test]
fn a_mirror_serves_the_files_once_and_the_cache_serves_them_after() {
    let (registry, files) = tiny("http://127.0.0.1:9"); // upstream unused: the mirror's base URL replaces it
    let mirror = tempfile::tempdir().unwrap();
    for (name, bytes) in &files {
        std::fs::create_dir_all(mirror.path().join(name).parent().unwrap()).unwrap();
        std::fs::write(mirror.path().join(name), bytes).unwrap();
    }
    let server = Server::files(mirror.path().to_path_buf());
    let cache = tempfile::tempdir().unwrap();
    let reports = Arc::new(AtomicUsize::new(0));
    let finished = Arc::new(Mutex::new(Vec::new()));
    let (r, f) = (reports.clone(), finished.clone());
    let fetcher = fetcher(cache.path(), Some(&format!("{}/", server.base))).on_progress(move |p| {
        r.fetch_add(1, Ordering::Relaxed);
        if p.done {
            f.lock().unwrap().push((p.file.name.clone(), p.received, p.url.to_string()));
        }
    });
    let dataset = registry.dataset("tiny").unwrap();
    let local = fetcher.fetch(dataset).unwrap();
    assert_eq!(local.mesh, cache.path().join("tiny").join("mesh.bin"));
    assert_eq!(local.q.as_deref(), Some(cache.path().join("tiny").join("q.bin").as_path()));
    assert_eq!(local.scalar.as_deref(), Some("s"));
    for (name, bytes) in &files {
        assert_eq!(&std::fs::read(cache.path().join(name)).unwrap(), bytes, "{name}");
    }
    assert_eq!(*server.requests.lock().unwrap(), ["/tiny/mesh.bin", "/tiny/q.bin"]);
    assert_eq!(files_under(cache.path()).len(), 2, "{:?}", files_under(cache.path()));
    let finished = finished.lock().unwrap().clone();
    assert_eq!(finished[0], ("tiny/mesh.bin".to_string(), 300_000, format!("{}/tiny/mesh.bin", server.base)));
    assert!(reports.load(Ordering::Relaxed) >= 4, "a start and an end per file");

    // Again: both files are verified in the cache and no request reaches the server.
    assert_eq!(fetcher.fetch(dataset).unwrap(), local);
    assert_eq!(server.request_count(), 2);
    assert!(Cache::new(cache.path()).is_cached(dataset));

    // A cached file that was changed is not used: it is downloaded again.
    std::fs::write(&local.mesh, generated(300_000, 3)).unwrap();
    assert!(!Cache::new(cache.path()).is_cached(dataset));
    fetcher.fetch(dataset).unwrap();
    assert_eq!(server.request_count(), 3);
    assert_eq!(std::fs::read(&local.mesh).unwrap(), files[0].1);
}

#[test]
fn without_a_mirror_the_registered_url_is_used() {
    let files: Arc<Mutex<Vec<NamedBytes>>> = Arc::new(Mutex::new(Vec::new()));
    let served = files.clone();
    let server = Server::start(move |path| {
        let files = served.lock().unwrap();
        match files.iter().find(|(name, _)| format!("/up/{name}") == path) {
            Some((_, bytes)) => Reply::ok(bytes.clone()),
            None => Reply::not_found(),
        }
    });
    let (registry, generated) = tiny(&server.base);
    *files.lock().unwrap() = generated;
    let cache = tempfile::tempdir().unwrap();
    fetcher(cache.path(), None).fetch(registry.dataset("tiny").unwrap()).unwrap();
    assert_eq!(*server.requests.lock().unwrap(), ["/up/tiny/mesh.bin", "/up/tiny/q.bin"]);
}

/// Fetches `tiny` from a server answering `reply` for the mesh file and returns the error; checks that
/// nothing at all is left in the cache.
fn failure(reply: impl Fn(&[u8]) -> Reply + Send + Sync + 'static, read_timeout: Duration) -> (String, FetchError) {
    let (registry, files) = tiny("http://127.0.0.1:9");
    let mesh = files[0].1.clone();
    let server = Server::start(move |_| reply(&mesh));
    let cache = tempfile::tempdir().unwrap();
    let fetcher = fetcher(cache.path(), Some(&server.base)).read_timeout(read_timeout);
    let error = fetcher.fetch(registry.dataset("tiny").unwrap()).unwrap_err();
    assert_eq!(files_under(cache.path()), Vec::<PathBuf>::new(), "a failed download leaves no file");
    assert_eq!(server.request_count(), 1, "the first file failed, the second was not asked for");
    (server.base, error)
}

#[test]
fn a_wrong_hash_is_refused_and_stores_nothing() {
    let (base, error) = failure(|mesh| Reply::ok(mesh.iter().map(|b| b ^ 1).collect()), Duration::from_secs(5));
    let message = error.to_string();
    assert!(matches!(error, FetchError::HashMismatch { .. }), "{message}");
    let (registry, files) = tiny("http://127.0.0.1:9");
    let expected = &registry.dataset("tiny").unwrap().files[0].sha256;
    let found = sha256(&files[0].1.iter().map(|b| b ^ 1).collect::<Vec<u8>>());
    assert_eq!(
        message,
        format!(
            "tiny: tiny/mesh.bin downloaded from {base}/tiny/mesh.bin is not the registered file: its sha256 is \
             {found}, expected {expected}; nothing was stored"
        )
    );
}

#[test]
fn a_connection_dropped_mid_body_fails_and_stores_nothing() {
    let (base, error) = failure(
        |mesh| Reply { status: 200, body: mesh[..120_000].to_vec(), declared: Some(mesh.len()), stall: None },
        Duration::from_secs(5),
    );
    let message = error.to_string();
    assert!(
        message.starts_with(&format!("tiny: cannot download tiny/mesh.bin from {base}/tiny/mesh.bin: ")),
        "{message}"
    );
    // ureq notices the early close against the Content-Length; the reason says how far it came.
    assert!(message.contains("of 300000 bytes"), "{message}");
}

#[test]
fn more_bytes_than_registered_fail() {
    let (_, error) =
        failure(|mesh| Reply::ok(mesh.iter().chain(mesh.iter().take(10)).copied().collect()), Duration::from_secs(5));
    assert!(error.to_string().ends_with("the server sent more than the registered 300000 bytes"), "{error}");
}

#[test]
fn an_http_error_names_the_status() {
    let (base, error) = failure(|_| Reply::not_found(), Duration::from_secs(5));
    assert_eq!(
        error.to_string(),
        format!("tiny: cannot download tiny/mesh.bin from {base}/tiny/mesh.bin: the server answered HTTP 404")
    );
}

#[test]
fn a_stalled_server_times_out() {
    let start = Instant::now();
    let (_, error) = failure(
        |mesh| Reply { status: 200, body: mesh.to_vec(), declared: None, stall: Some(Duration::from_secs(8)) },
        Duration::from_millis(500),
    );
    assert!(start.elapsed() < Duration::from_secs(6), "took {:?}", start.elapsed());
    assert!(error.to_string().contains("timed out"), "{error}");
}

#[test]
fn a_refused_connection_fails_with_the_url() {
    // A port that was free a moment ago: nothing listens there.
    let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let (registry, _) = tiny("http://127.0.0.1:9");
    let cache = tempfile::tempdir().unwrap();
    let base = format!("http://127.0.0.1:{port}");
    let error = fetcher(cache.path(), Some(&base)).fetch(registry.dataset("tiny").unwrap()).unwrap_err();
    assert!(error.to_string().starts_with(&format!("tiny: cannot download tiny/mesh.bin from {base}/tiny/mesh.bin: ")));
    assert_eq!(files_under(cache.path()), Vec::<PathBuf>::new());
}

#[test]
fn the_shared_datasets_match_the_builtin_registry() {
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    if !shared.is_dir() {
        eprintln!("skipping: {} is absent (the shared datasets live beside the repository)", shared.display());
        return;
    }
    let server = Server::files(shared);
    let cache = tempfile::tempdir().unwrap();
    let registry = Registry::builtin();
    let fetcher = fetcher(cache.path(), Some(&server.base));
    let mut files = 0;
    for dataset in registry.datasets() {
        // Every registered size and sha256 is the shared file's: a mismatch would fail here.
        let local = fetcher.fetch(dataset).unwrap_or_else(|e| panic!("{e}"));
        assert!(local.mesh.is_file());
        files += dataset.files.len();
    }
    assert_eq!(server.request_count(), files);
    assert_eq!(files_under(cache.path()).len(), files);
}
