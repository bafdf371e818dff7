//! `tetray fetch`, and `example:NAME` where a mesh file is expected: the datasets of `tetray-fetch`,
//! downloaded into the cache when missing (feature `fetch`), opened with their PLOT3D solution and field.

use crate::{fail, CliError};
use clap::Args;
use std::path::{Path, PathBuf};
use tetray_fetch::{Cache, Dataset, LocalDataset, Registry};

/// What names a dataset where a mesh file is expected: `tetray render example:blunt_fin`.
pub const PREFIX: &str = "example:";

#[derive(Args, Debug)]
pub struct FetchArgs {
    /// Datasets to fetch into the cache (see --list); prints the path of each of their files.
    #[arg(value_name = "NAME", required_unless_present_any = ["list", "all"])]
    pub names: Vec<String>,
    /// List the datasets: name, size, whether they are in the cache, what they are.
    #[arg(long, conflicts_with_all = ["names", "all"])]
    pub list: bool,
    /// Fetch every dataset.
    #[arg(long, conflicts_with = "names")]
    pub all: bool,
    /// No download messages on stderr.
    #[arg(short, long)]
    pub quiet: bool,
}

fn mb(bytes: u64) -> f64 {
    bytes as f64 / 1e6
}

pub fn run(args: &FetchArgs) -> Result<(), CliError> {
    let registry = Registry::from_env()?;
    let cache = Cache::from_env()?;
    if args.list {
        println!("datasets (tetray fetch NAME, or example:NAME as a mesh; cache {}):", cache.root().display());
        for d in registry.datasets() {
            let state = if cache.is_cached(d) { "cached" } else { "" };
            println!("  {:<20} {:>6.1} MB  {:<6}  {}", d.name, mb(d.size()), state, d.description);
        }
        return Ok(());
    }
    let datasets: Vec<&Dataset> = if args.all {
        registry.datasets().iter().collect()
    } else {
        args.names.iter().map(|n| registry.dataset(n)).collect::<Result<_, _>>()?
    };
    for dataset in datasets {
        for file in obtain(dataset, &cache, args.quiet)?.files {
            println!("{}", file.display());
        }
    }
    Ok(())
}

/// Resolves `example:NAME` in a command's mesh argument: the dataset's mesh in the cache (fetched when
/// missing), its solution unless `--q` was given, and its field unless `scalar` is already set (`None`
/// when a state file fixes the field). A mesh path that does not exist but looks like a dataset's name
/// gets an error saying so.
pub fn resolve_mesh(
    mesh: &mut Option<PathBuf>,
    q: &mut Option<PathBuf>,
    scalar: Option<&mut Option<String>>,
    quiet: bool,
) -> Result<(), CliError> {
    let Some(path) = mesh.as_deref() else { return Ok(()) };
    let Some(name) = path.to_str().and_then(|p| p.strip_prefix(PREFIX)) else {
        return check_missing_path(path);
    };
    let registry = Registry::from_env()?;
    let dataset = registry.dataset(name)?;
    let local = obtain(dataset, &Cache::from_env()?, quiet)?;
    *mesh = Some(local.mesh);
    if q.is_none() {
        *q = local.q;
    }
    if let Some(scalar) = scalar.filter(|s| s.is_none()) {
        *scalar = local.scalar;
    }
    Ok(())
}

/// A mesh path that does not exist but is a dataset's name, or the name of one of its files: the error
/// points at `example:NAME`. Anything else is left to the readers.
fn check_missing_path(path: &Path) -> Result<(), CliError> {
    if path.exists() {
        return Ok(());
    }
    // A broken registry file must not hide the reader's "no such file".
    let Ok(registry) = Registry::from_env() else { return Ok(()) };
    let given = path.to_string_lossy();
    let file_name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let matching = registry
        .datasets()
        .iter()
        .find(|d| d.name == given || d.files.iter().any(|f| f.name.rsplit('/').next() == Some(file_name.as_str())));
    match matching {
        Some(d) => Err(fail(format!(
            "{given}: no such file; tetray has a dataset '{}' ({}): use {PREFIX}{} as the mesh, which fetches it \
             with its solution and field (tetray fetch --list lists them)",
            d.name, d.description, d.name
        ))),
        None => Ok(()),
    }
}

/// The dataset's paths in the cache, downloading what is missing.
#[cfg(feature = "fetch")]
fn obtain(dataset: &Dataset, cache: &Cache, quiet: bool) -> Result<LocalDataset, CliError> {
    use std::io::IsTerminal;
    let mut fetcher = tetray_fetch::Fetcher::new(cache.clone()).base_url(tetray_fetch::base_url_from_env());
    if !quiet {
        let terminal = std::io::stderr().is_terminal();
        fetcher = fetcher.on_progress(move |p| report(p, terminal));
    }
    Ok(fetcher.fetch(dataset)?)
}

/// A line when a download starts; on a terminal, the bytes and rate as it goes.
#[cfg(feature = "fetch")]
fn report(p: &tetray_fetch::Progress<'_>, terminal: bool) {
    if p.received == 0 && !p.done {
        eprintln!("tetray: fetching {} ({:.1} MB) from {}", p.file.name, mb(p.file.size), p.url);
    } else if terminal {
        let rate = mb(p.received) / p.elapsed.as_secs_f64().max(1e-3);
        let end = if p.done { ", verified\n" } else { "" };
        eprint!("\r  {:.1} of {:.1} MB, {rate:.1} MB/s{end}", mb(p.received), mb(p.file.size));
    }
}

#[cfg(not(feature = "fetch"))]
fn obtain(dataset: &Dataset, cache: &Cache, _quiet: bool) -> Result<LocalDataset, CliError> {
    cache.local(dataset).map_err(|e| {
        fail(format!(
            "{e}, and this tetray was built without the feature `fetch` that downloads datasets (cargo's \
             --no-default-features): build it with the default features (cargo install --path crates/tetray-cli)"
        ))
    })
}
