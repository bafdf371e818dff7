//! Downloading into the cache (feature `download`): ureq over rustls, one file at a time, written aside,
//! hashed while it streams, checked, synced and renamed into place.

use crate::{hex, url_of, Cache, DataFile, Dataset, FetchError, FileState, LocalDataset};
use sha2::{Digest, Sha256};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How far one download has come, for a progress display.
#[derive(Debug)]
pub struct Progress<'a> {
    /// The dataset the file belongs to.
    pub dataset: &'a str,
    /// The file.
    pub file: &'a DataFile,
    /// Where it comes from.
    pub url: &'a str,
    /// Bytes received so far (0 when the download starts).
    pub received: u64,
    /// Time since the request was sent.
    pub elapsed: Duration,
    /// Whether the file is complete and verified (the last report of a download).
    pub done: bool,
}

type ProgressFn = dyn Fn(&Progress<'_>) + Send + Sync;

/// Fetches datasets into a [`Cache`]: what is there and verified is used as it is (no request is made),
/// what is missing or differs is downloaded.
///
/// ```no_run
/// // Downloads the Blunt Fin (1.3 MB) into the user's cache unless it is there already.
/// let registry = tetray_fetch::Registry::builtin();
/// let local = tetray_fetch::Fetcher::from_env()?.fetch(registry.dataset("blunt_fin")?)?;
/// println!("{} --q {}", local.mesh.display(), local.q.unwrap().display());
/// # Ok::<(), tetray_fetch::FetchError>(())
/// ```
pub struct Fetcher {
    cache: Cache,
    base_url: Option<String>,
    connect_timeout: Duration,
    read_timeout: Duration,
    progress: Option<Box<ProgressFn>>,
}

impl Fetcher {
    /// A fetcher into `cache` from the registry's upstream URLs, with timeouts of 30 s to connect and 60 s
    /// for each read.
    pub fn new(cache: Cache) -> Fetcher {
        Fetcher {
            cache,
            base_url: None,
            connect_timeout: Duration::from_secs(30),
            read_timeout: Duration::from_secs(60),
            progress: None,
        }
    }

    /// The cache of [`Cache::from_env`], and the base URL `$TETRAY_DATA_URL` when that is set.
    pub fn from_env() -> Result<Fetcher, FetchError> {
        Ok(Fetcher::new(Cache::from_env()?).base_url(crate::base_url_from_env()))
    }

    /// Downloads `{base}/{file name}` instead of the upstream URLs (a mirror; `http://` is allowed).
    pub fn base_url(mut self, base: Option<String>) -> Fetcher {
        self.base_url = base;
        self
    }

    /// The longest wait for a connection (and for the name to resolve).
    pub fn connect_timeout(mut self, timeout: Duration) -> Fetcher {
        self.connect_timeout = timeout;
        self
    }

    /// The longest wait for any one read of the response: a server that stalls fails the download.
    pub fn read_timeout(mut self, timeout: Duration) -> Fetcher {
        self.read_timeout = timeout;
        self
    }

    /// Called when a download starts, as it goes (at most every 100 ms) and when it is done.
    pub fn on_progress(mut self, report: impl Fn(&Progress<'_>) + Send + Sync + 'static) -> Fetcher {
        self.progress = Some(Box::new(report));
        self
    }

    /// The cache it fetches into.
    pub fn cache(&self) -> &Cache {
        &self.cache
    }

    /// The URL `file` would be downloaded from.
    pub fn url_of(&self, file: &DataFile) -> String {
        url_of(file, self.base_url.as_deref())
    }

    /// Every file of `dataset` in the cache, downloading those that are missing or differ.
    pub fn fetch(&self, dataset: &Dataset) -> Result<LocalDataset, FetchError> {
        let agent = self.agent();
        for file in &dataset.files {
            self.fetch_file_with(&agent, dataset, file)?;
        }
        Ok(self.cache.paths(dataset))
    }

    /// One file of `dataset` in the cache, downloaded if it is missing or differs; its path.
    pub fn fetch_file(&self, dataset: &Dataset, file: &DataFile) -> Result<PathBuf, FetchError> {
        self.fetch_file_with(&self.agent(), dataset, file)
    }

    fn agent(&self) -> ureq::Agent {
        // rustls with ring: aws-lc-rs (ureq's default provider) needs cmake and a longer build. rustls
        // deprecates ring's provider for lacking post-quantum key exchange; the files are public and their
        // integrity rests on the registered sha256, not on the channel.
        #[allow(deprecated)]
        let provider = rustls::crypto::ring::default_provider();
        let tls = ureq::tls::TlsConfig::builder()
            .provider(ureq::tls::TlsProvider::Rustls)
            .root_certs(ureq::tls::RootCerts::WebPki)
            .unversioned_rustls_crypto_provider(Arc::new(provider))
            .build();
        ureq::Agent::config_builder()
            .tls_config(tls)
            .user_agent(concat!("tetray-fetch/", env!("CARGO_PKG_VERSION")))
            .timeout_resolve(Some(self.connect_timeout))
            .timeout_connect(Some(self.connect_timeout))
            .timeout_per_read(Some(self.read_timeout))
            .timeout_per_write(Some(self.read_timeout))
            .build()
            .new_agent()
    }

    fn fetch_file_with(&self, agent: &ureq::Agent, dataset: &Dataset, file: &DataFile) -> Result<PathBuf, FetchError> {
        let path = self.cache.path_of(file);
        if self.cache.check(file) == FileState::Verified {
            return Ok(path);
        }
        let url = self.url_of(file);
        let failed = |reason: String| FetchError::Download {
            dataset: dataset.name.clone(),
            file: file.name.clone(),
            url: url.clone(),
            reason,
        };
        // The registry's names are relative paths under the root, so there is a parent.
        let dir = path.parent().expect("a cache path has a parent");
        std::fs::create_dir_all(dir).map_err(|error| FetchError::Io {
            path: dir.to_path_buf(),
            action: "create the cache directory",
            error,
        })?;
        // Beside the final name (the same file system, so the rename is atomic); removed when dropped,
        // which every early return below does.
        let base = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let mut part = tempfile::Builder::new()
            .prefix(&format!(".{base}."))
            .suffix(".part")
            .tempfile_in(dir)
            .map_err(|error| FetchError::Io { path: dir.to_path_buf(), action: "create a file in", error })?;

        let start = Instant::now();
        let report = |received: u64, done: bool| {
            if let Some(progress) = &self.progress {
                let elapsed = start.elapsed();
                progress(&Progress { dataset: &dataset.name, file, url: &url, received, elapsed, done });
            }
        };
        report(0, false);
        let response = agent.get(&url).call().map_err(|e| failed(describe(&e)))?;
        let mut body = response.into_body().into_reader();
        let mut hasher = Sha256::new();
        let mut buffer = vec![0u8; 1 << 16];
        let mut received: u64 = 0;
        let mut last_report = Instant::now();
        loop {
            let n = match body.read(&mut buffer) {
                Ok(0) => break,
                Ok(n) => n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => {
                    return Err(failed(format!(
                        "the transfer broke off after {received} of {} bytes: {}",
                        file.size,
                        describe_io(&e)
                    )))
                }
            };
            received += n as u64;
            if received > file.size {
                return Err(failed(format!("the server sent more than the registered {} bytes", file.size)));
            }
            hasher.update(&buffer[..n]);
            part.write_all(&buffer[..n]).map_err(|error| write_error(part.path(), error))?;
            if last_report.elapsed() >= Duration::from_millis(100) {
                last_report = Instant::now();
                report(received, false);
            }
        }
        if received < file.size {
            return Err(failed(format!("the connection closed after {received} of {} bytes", file.size)));
        }
        let found = hex(&hasher.finalize());
        if found != file.sha256 {
            return Err(FetchError::HashMismatch {
                dataset: dataset.name.clone(),
                file: file.name.clone(),
                url: url.clone(),
                expected: file.sha256.clone(),
                found,
            });
        }
        part.flush().map_err(|error| write_error(part.path(), error))?;
        part.as_file().sync_all().map_err(|error| write_error(part.path(), error))?;
        part.persist(&path).map_err(|e| FetchError::Io {
            path: path.clone(),
            action: "move the downloaded file into place",
            error: e.error,
        })?;
        sync_directory(dir);
        report(received, true);
        Ok(path)
    }
}

fn write_error(path: &Path, error: std::io::Error) -> FetchError {
    FetchError::Io { path: path.to_path_buf(), action: "write the download to", error }
}

/// The rename is durable once the directory is synced; where that is not possible (Windows) the file is
/// still complete, only the rename might be lost in a crash, and the next use downloads it again.
fn sync_directory(dir: &Path) {
    #[cfg(unix)]
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    #[cfg(not(unix))]
    let _ = dir;
}

fn describe(error: &ureq::Error) -> String {
    match error {
        ureq::Error::StatusCode(code) => format!("the server answered HTTP {code}"),
        ureq::Error::Timeout(what) => format!("timed out ({what})"),
        ureq::Error::Io(e) => describe_io(e),
        other => other.to_string(),
    }
}

fn describe_io(error: &std::io::Error) -> String {
    // ureq wraps its own errors (timeouts among them) in io::Error while the body is read.
    match error.get_ref().and_then(|inner| inner.downcast_ref::<ureq::Error>()) {
        Some(inner) => describe(inner),
        None => error.to_string(),
    }
}
