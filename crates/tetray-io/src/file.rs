//! A file's bytes, as the readers see them: mapped into memory where the file is large enough for it to
//! pay, read into a buffer otherwise.
//!
//! **Why map.** Reading copies every byte from the page cache into freshly allocated memory, whose pages
//! the kernel first zeroes: for a 200 MiB VTU that took 110 to 320 ms here, against 18 ms to map the same
//! file and touch every page. The readers decode from the mapping directly, and dropping it costs
//! nothing but the mapping. The pages are not populated up front (`MAP_POPULATE`): faulting them in from
//! the decoding threads, which share the work, measured faster on this 2-core machine (bench/read.sh).
//!
//! **The one risk.** A mapped file truncated by another process while it is being read ends this process
//! with `SIGBUS`, as it would for any program that maps its input (ripgrep, git). Output files are never
//! mapped, so an interrupted read leaves nothing half-written. Set `TETRAY_NO_MMAP=1` to read instead.

use crate::error::ReadError;
use std::io::Read;
use std::ops::Deref;
use std::path::Path;

/// Files below this size are read: mapping has a fixed cost that small files do not repay.
const MAP_FROM_BYTES: u64 = 1 << 20;

/// The bytes of a file: mapped read-only or read into memory.
pub(crate) enum FileBytes {
    Mapped(memmap2::Mmap),
    Read(Vec<u8>),
}

impl Deref for FileBytes {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        match self {
            FileBytes::Mapped(map) => map,
            FileBytes::Read(bytes) => bytes,
        }
    }
}

impl FileBytes {
    /// The bytes as a slice (what `&*bytes` gives; for closures that want a named method).
    pub(crate) fn as_slice(&self) -> &[u8] {
        self
    }
}

/// The bytes of the file at `path`, mapped when it is a regular file of at least 1 MiB (and
/// `TETRAY_NO_MMAP` is not set), read otherwise. A read is in chunks, so that a cancelled read stops.
pub(crate) fn read_file(path: &Path) -> Result<FileBytes, ReadError> {
    let name = path.display().to_string();
    let fail = |e: std::io::Error| ReadError::new(&name, None, format!("cannot read the file: {e}"));
    let file = std::fs::File::open(path).map_err(fail)?;
    let metadata = file.metadata().map_err(fail)?;
    let len = metadata.len();
    // Read or mapped, the file's bytes become arrays of about their size (more when compressed): refuse
    // a file larger than the memory available with the figures, not the allocator's abort.
    tetray::memory::Estimate::new("reading the file")
        .with("its bytes", len)
        .check()
        .map_err(|e| ReadError::new(&name, None, e.to_string()))?;
    if metadata.is_file() && len >= MAP_FROM_BYTES && std::env::var_os("TETRAY_NO_MMAP").is_none() {
        // SAFETY: the map is read-only and private to this reader; the bytes may change only if another
        // process writes the file while it is read, the risk the module documentation states.
        if let Ok(map) = unsafe { memmap2::MmapOptions::new().map(&file) } {
            return Ok(FileBytes::Mapped(map));
        }
    }
    let mut bytes = Vec::with_capacity(len as usize);
    let mut file = file;
    while (&mut file).take(16 << 20).read_to_end(&mut bytes).map_err(fail)? > 0 {
        crate::cancel::check(&name)?;
    }
    Ok(FileBytes::Read(bytes))
}
