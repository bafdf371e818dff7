//! # tetray-fetch: the example datasets, one call away
//!
//! The datasets of the seed paper (the NASA Blunt Fin, Combustion Chamber and Liquid Oxygen Post) and the
//! other meshes tetray is tested on, fetched by name from the public repositories they come from, checked
//! against their SHA-256 and kept in a cache directory, as `pyvista.examples` does. It is the one source
//! of truth for `tetray fetch`, `tetray render example:NAME` and Python's `tetray.examples` (which
//! downloads through pooch into the same cache).
//!
//! * [`Registry`]: each dataset's files (name in the cache, upstream URL with the commit pinned, size,
//!   sha256), the file to open as the mesh, its PLOT3D solution and a field worth rendering. The built-in
//!   one is `datasets.json` beside this crate's manifest; `$TETRAY_DATA_REGISTRY` names another.
//! * [`Cache`]: where the files live: `$TETRAY_DATA_DIR`, else the platform's cache directory, the one
//!   pooch's `os_cache("tetray")` gives ([`default_cache_dir`]). A file in the cache is used only when its
//!   size and sha256 are the registered ones.
//! * [`Fetcher`] (feature `download`): downloads what is missing over HTTPS (ureq, rustls), or from
//!   `$TETRAY_DATA_URL/<name in the cache>` when that is set (a mirror, or the test suite's loopback
//!   server). A file is written aside, hashed while it streams, checked, synced and renamed into place:
//!   whatever fails (HTTP error, a connection dropped mid-body, a wrong hash, a full disk, a stalled
//!   server: every read has a timeout), no file is left at its final name and no temporary file stays.
//!
//! This crate knows nothing of meshes: it hands over paths, which `tetray-io` reads.
//!
//! ```
//! use tetray_fetch::{Cache, Registry};
//! let registry = Registry::builtin();
//! let cache = Cache::new(tempfile::tempdir()?.path());
//! let fin = registry.dataset("blunt_fin")?;
//! assert!(!cache.is_cached(fin));
//! // Without the files, `local` says what is missing and where it would be.
//! let missing = cache.local(fin).unwrap_err().to_string();
//! assert!(missing.contains("blunt_fin/bluntfinxyz.bin is not in the cache"), "{missing}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#[cfg(feature = "download")]
mod download;
mod registry;

#[cfg(feature = "download")]
pub use download::{Fetcher, Progress};
pub use registry::{DataFile, Dataset, Registry, BUILTIN_JSON};

use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::{Path, PathBuf};

/// What went wrong; each message names the dataset, file, URL or registry place it is about.
#[derive(Debug, thiserror::Error)]
pub enum FetchError {
    /// A registry that is not in the form of `datasets.json`.
    #[error("{source_name}: {place}: {message}")]
    Registry { source_name: String, place: String, message: String },
    /// No dataset of that name.
    #[error("no dataset named '{name}'; the datasets are: {}", known.join(", "))]
    UnknownDataset { name: String, known: Vec<String> },
    /// Neither `$TETRAY_DATA_DIR` nor the platform's cache directory is known.
    #[error("no cache directory for the datasets: set TETRAY_DATA_DIR ({reason})")]
    NoCacheDir { reason: String },
    /// A file or directory could not be read, created, written or renamed.
    #[error("{}: cannot {action}: {error}", path.display())]
    Io { path: PathBuf, action: &'static str, error: std::io::Error },
    /// The download failed: an HTTP error, a connection refused, dropped or timed out, the wrong length.
    #[error("{dataset}: cannot download {file} from {url}: {reason}")]
    Download { dataset: String, file: String, url: String, reason: String },
    /// The bytes downloaded are not the registered file.
    #[error(
        "{dataset}: {file} downloaded from {url} is not the registered file: its sha256 is {found}, \
         expected {expected}; nothing was stored"
    )]
    HashMismatch { dataset: String, file: String, url: String, expected: String, found: String },
    /// A file is missing from the cache (or differs from the registry) and this build does not download.
    #[error("{dataset}: {file} is not in the cache {} ({state})", cache.display())]
    NotCached { dataset: String, file: String, cache: PathBuf, state: String },
}

/// The cache directory the platform gives, the one pooch's `os_cache("tetray")` (platformdirs'
/// `user_cache_dir("tetray")`) gives, so that Python and the command line share one cache:
/// `$XDG_CACHE_HOME/tetray` when that is set (platformdirs 4 does so on macOS too), else `~/.cache/tetray`
/// on Linux and other Unix systems, `~/Library/Caches/tetray` on macOS, and
/// `%LOCALAPPDATA%\tetray\tetray\Cache` on Windows (platformdirs' author and app name, then `Cache`).
pub fn default_cache_dir() -> Result<PathBuf, FetchError> {
    let var = |name: &str| std::env::var_os(name).filter(|v| !v.to_string_lossy().trim().is_empty());
    let no_dir = |reason: &str| FetchError::NoCacheDir { reason: reason.to_string() };
    if cfg!(windows) {
        let base = var("LOCALAPPDATA").ok_or_else(|| no_dir("LOCALAPPDATA is not set"))?;
        return Ok(PathBuf::from(base).join("tetray").join("tetray").join("Cache"));
    }
    if let Some(base) = var("XDG_CACHE_HOME") {
        // platformdirs (4.x) honours it on macOS too.
        return Ok(PathBuf::from(base).join("tetray"));
    }
    let home = PathBuf::from(var("HOME").ok_or_else(|| no_dir("HOME is not set"))?);
    if cfg!(target_os = "macos") {
        Ok(home.join("Library").join("Caches").join("tetray"))
    } else {
        Ok(home.join(".cache").join("tetray"))
    }
}

/// A dataset whose files are all in the cache, checked: the paths to open it with.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LocalDataset {
    /// The dataset's name.
    pub name: String,
    /// The mesh file.
    pub mesh: PathBuf,
    /// Its PLOT3D solution, if it has one.
    pub q: Option<PathBuf>,
    /// A field worth rendering first, if the registry names one.
    pub scalar: Option<String>,
    /// Every file, in the registry's order.
    pub files: Vec<PathBuf>,
}

/// What the cache holds for one registered file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FileState {
    /// Not there.
    Missing,
    /// There, with the registered size and sha256.
    Verified,
    /// There, but not the registered file (a different size or sha256): it will be downloaded again.
    Differs { size: u64, sha256: String },
    /// There but unreadable.
    Unreadable(String),
}

/// The directory the dataset files are kept in, each at its registry name (`blunt_fin/bluntfinq.bin`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Cache {
    root: PathBuf,
}

impl Cache {
    /// The cache in `root` (created when a file is first downloaded).
    pub fn new(root: impl Into<PathBuf>) -> Cache {
        Cache { root: root.into() }
    }

    /// `$TETRAY_DATA_DIR` when that is set, else [`default_cache_dir`].
    pub fn from_env() -> Result<Cache, FetchError> {
        match std::env::var_os("TETRAY_DATA_DIR").filter(|v| !v.is_empty()) {
            Some(dir) => Ok(Cache::new(dir)),
            None => default_cache_dir().map(Cache::new),
        }
    }

    /// The directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Where `file` is (or would be) kept.
    pub fn path_of(&self, file: &DataFile) -> PathBuf {
        // Registry names are checked to be plain relative components joined by '/'.
        file.name.split('/').fold(self.root.clone(), |path, part| path.join(part))
    }

    /// Whether `file` is in the cache with its registered size and sha256 (hashing it: a few ms a MB).
    pub fn check(&self, file: &DataFile) -> FileState {
        let path = self.path_of(file);
        let size = match std::fs::metadata(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return FileState::Missing,
            Err(e) => return FileState::Unreadable(e.to_string()),
            Ok(m) if !m.is_file() => return FileState::Unreadable("not a plain file".into()),
            Ok(m) => m.len(),
        };
        if size != file.size {
            return FileState::Differs { size, sha256: String::new() };
        }
        match sha256_of_file(&path) {
            Ok(sha256) if sha256 == file.sha256 => FileState::Verified,
            Ok(sha256) => FileState::Differs { size, sha256 },
            Err(e) => FileState::Unreadable(e.to_string()),
        }
    }

    /// Whether every file of `dataset` is in the cache, verified.
    pub fn is_cached(&self, dataset: &Dataset) -> bool {
        dataset.files.iter().all(|f| self.check(f) == FileState::Verified)
    }

    /// The paths of `dataset` when all its files are in the cache and verified, else
    /// [`FetchError::NotCached`] for the first that is not.
    pub fn local(&self, dataset: &Dataset) -> Result<LocalDataset, FetchError> {
        for file in &dataset.files {
            let state = match self.check(file) {
                FileState::Verified => continue,
                FileState::Missing => "missing".to_string(),
                FileState::Differs { size, .. } if size != file.size => {
                    format!("{size} bytes there, {} registered", file.size)
                }
                FileState::Differs { sha256, .. } => format!("sha256 {sha256} there, {} registered", file.sha256),
                FileState::Unreadable(e) => format!("unreadable: {e}"),
            };
            return Err(FetchError::NotCached {
                dataset: dataset.name.clone(),
                file: file.name.clone(),
                cache: self.root.clone(),
                state,
            });
        }
        Ok(self.paths(dataset))
    }

    /// The paths `dataset`'s files have in this cache, whether or not they are there.
    pub fn paths(&self, dataset: &Dataset) -> LocalDataset {
        let path = |name: &str| dataset.file(name).map(|f| self.path_of(f));
        LocalDataset {
            name: dataset.name.clone(),
            // The registry checks that mesh and q name files of the dataset.
            mesh: path(&dataset.mesh).expect("the registry's mesh is one of its files"),
            q: dataset.q.as_deref().and_then(path),
            scalar: dataset.scalar.clone(),
            files: dataset.files.iter().map(|f| self.path_of(f)).collect(),
        }
    }
}

/// The URL `file` is downloaded from: `{base_url}/{file.name}` with a mirror's base URL (as
/// `$TETRAY_DATA_URL` gives), else the registry's upstream URL.
///
/// ```
/// let registry = tetray_fetch::Registry::builtin();
/// let file = &registry.dataset("spx").unwrap().files[0];
/// assert_eq!(tetray_fetch::url_of(file, Some("http://127.0.0.1:8000/")), "http://127.0.0.1:8000/spx/spx.vtk");
/// assert!(tetray_fetch::url_of(file, None).starts_with("https://raw.githubusercontent.com/VisTrails/"));
/// ```
pub fn url_of(file: &DataFile, base_url: Option<&str>) -> String {
    match base_url {
        Some(base) => format!("{}/{}", base.trim_end_matches('/'), file.name),
        None => file.url.clone(),
    }
}

/// `$TETRAY_DATA_URL`, if set: the base URL that replaces the registry's upstream URLs.
pub fn base_url_from_env() -> Option<String> {
    std::env::var("TETRAY_DATA_URL").ok().filter(|v| !v.trim().is_empty())
}

/// The SHA-256 of a file, in lowercase hex.
pub fn sha256_of_file(path: &Path) -> std::io::Result<String> {
    let mut file = std::fs::File::open(path)?;
    let mut hasher = Sha256::new();
    let mut buffer = vec![0u8; 1 << 16];
    loop {
        match file.read(&mut buffer) {
            Ok(0) => return Ok(hex(&hasher.finalize())),
            Ok(n) => hasher.update(&buffer[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
}

pub(crate) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hashes_are_lowercase_hex_sha256() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("abc");
        std::fs::write(&path, b"abc").unwrap();
        assert_eq!(sha256_of_file(&path).unwrap(), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    }

    #[test]
    fn the_builtin_registry_opens_every_dataset_through_its_own_files() {
        let registry = Registry::builtin();
        assert!(registry.datasets().len() >= 10);
        for name in ["blunt_fin", "combustion_chamber", "lox_post"] {
            let d = registry.dataset(name).unwrap();
            assert!(d.q.is_some() && d.files.len() == 2, "{name}");
            assert!(d
                .files
                .iter()
                .all(|f| f.url.contains("/pyvista/vtk-data/126ee906165a8b2f984f08259a4a2d32cf3b3409/")));
        }
        // The text the Python module gets reads back as the same registry.
        assert_eq!(Registry::from_json(&registry.to_json(), "to_json").unwrap(), registry);
    }

    #[test]
    fn a_cached_file_counts_only_with_its_registered_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::new(dir.path());
        let file = DataFile {
            name: "d/abc.txt".into(),
            url: "https://example.org/abc.txt".into(),
            size: 3,
            sha256: "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad".into(),
        };
        assert_eq!(cache.path_of(&file), dir.path().join("d").join("abc.txt"));
        assert_eq!(cache.check(&file), FileState::Missing);
        std::fs::create_dir(dir.path().join("d")).unwrap();
        std::fs::write(cache.path_of(&file), b"abd").unwrap();
        assert!(matches!(cache.check(&file), FileState::Differs { size: 3, .. }));
        std::fs::write(cache.path_of(&file), b"abcd").unwrap();
        assert_eq!(cache.check(&file), FileState::Differs { size: 4, sha256: String::new() });
        std::fs::write(cache.path_of(&file), b"abc").unwrap();
        assert_eq!(cache.check(&file), FileState::Verified);
    }

    #[test]
    fn registry_errors_name_the_place() {
        let entry = format!(
            r#"{{"name": "a", "description": "", "mesh": "a/m.vtk",
                "files": [{{"name": "a/m.vtk", "url": "https://x/m.vtk", "size": 1, "sha256": "{}"}}]}}"#,
            "0".repeat(64)
        );
        let document = |entries: &[&str]| format!("{{\"datasets\": [{}]}}", entries.join(", "));
        let parse = |text: String| Registry::from_json(&text, "r.json").map_err(|e| e.to_string());
        assert!(parse(document(&[&entry])).is_ok());
        let edited = |from: &str, to: &str| document(&[&entry.replace(from, to)]);
        let cases = [
            (
                edited(&"0".repeat(64), "abc"),
                "r.json: datasets[0].files[0].sha256: expected 64 hex digits, found 'abc'",
            ),
            (
                edited("\"a/m.vtk\", \"url\"", "\"../m.vtk\", \"url\""),
                "r.json: datasets[0].files[0].name: '../m.vtk' is",
            ),
            (
                edited("\"mesh\": \"a/m.vtk\"", "\"mesh\": \"a/n.vtk\""),
                "r.json: datasets[0].mesh: 'a/n.vtk' is not one",
            ),
            (edited("\"sha256\"", "\"sha265\""), "r.json: datasets[0].files[0]: unknown key \"sha265\""),
            (edited("\"name\": \"a\"", "\"name\": \"A b\""), "r.json: datasets[0].name: 'A b' is not a name"),
            (edited("https://", "ftp://"), "r.json: datasets[0].files[0].url: 'ftp://x/m.vtk' is not"),
            (edited("\"size\": 1", "\"size\": 1.5"), "r.json: datasets[0].files[0].size: expected a whole number"),
            (document(&[&entry, &entry]), "r.json: datasets[1].name: a second dataset named 'a'"),
            ("{\"datasets\": [".to_string(), "r.json: line 1 column 14: not valid JSON"),
        ];
        for (text, expected) in cases {
            let message = parse(text).unwrap_err();
            assert!(message.starts_with(expected), "{message}\n  expected to start with: {expected}");
        }
    }
}
