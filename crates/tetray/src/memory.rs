//! Memory: what this process has used (for the statistics) and what it may still take, so that a frame
//! or a Prep I too large for the machine is refused with the figures before anything is allocated,
//! instead of the allocator aborting the process part-way.
//!
//! Available memory is the least of what the system reports: `MemAvailable` of `/proc/meminfo`, the
//! address-space limit (`RLIMIT_AS`, `ulimit -v`) less the address space in use (`VmSize`), and the
//! cgroup's `memory.max` less its `memory.current` (v2, this process's cgroup and its parents). Where none
//! is known (not Linux), nothing is refused by estimate; the big buffers are still allocated fallibly
//! ([`try_zeroed`]), so an estimate that is short gives an error too.
//!
//! ```
//! use tetray::frame::ImageSize;
//! use tetray::memory::{frame_estimate, Estimate};
//!
//! let estimate = frame_estimate(1000, ImageSize { width: 32768, height: 32768 });
//! assert_eq!(estimate.total(), 1000 * 24 + (32768u64 * 32768 + 1) * 4 + 32768u64 * 32768 * 32);
//! // Refused against 3.9 GB, with the figures:
//! let refused = estimate.check_against(Some(3_900_000_000)).unwrap_err();
//! assert!(refused.to_string().starts_with("a 32768x32768 frame needs 38.7 GB ("), "{refused}");
//! assert!(refused.to_string().ends_with("), 3.9 GB available"), "{refused}");
//! assert!(Estimate::new("nothing").check_against(Some(0)).is_ok());
//! ```

use crate::frame::ImageSize;

/// Peak resident set size of this process in bytes (`VmHWM`).
pub fn peak_rss_bytes() -> Option<u64> {
    status_kib("VmHWM:").map(|kib| kib * 1024)
}

/// A `kB` figure of `/proc/self/status`.
fn status_kib(key: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(key))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// `MemAvailable` of `/proc/meminfo`, in bytes.
fn mem_available() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    Some(line.split_whitespace().nth(1)?.parse::<u64>().ok()? * 1024)
}

/// The soft address-space limit less the address space in use, when there is a limit.
fn address_space_left() -> Option<u64> {
    let limits = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = limits.lines().find(|l| l.starts_with("Max address space"))?;
    let soft: u64 = line["Max address space".len()..].split_whitespace().next()?.parse().ok()?;
    Some(soft.saturating_sub(status_kib("VmSize:")? * 1024))
}

/// The least of `memory.max - memory.current` over this process's cgroup (v2) and its parents.
fn cgroup_left() -> Option<u64> {
    let cgroup = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let path = cgroup.lines().find_map(|l| l.strip_prefix("0::"))?.trim();
    let mut dir = std::path::PathBuf::from("/sys/fs/cgroup").join(path.trim_start_matches('/'));
    let mut least: Option<u64> = None;
    loop {
        let read = |name: &str| std::fs::read_to_string(dir.join(name)).ok().and_then(|s| s.trim().parse::<u64>().ok());
        if let (Some(max), Some(current)) = (read("memory.max"), read("memory.current")) {
            let left = max.saturating_sub(current);
            least = Some(least.map_or(left, |l| l.min(left)));
        }
        if dir == std::path::Path::new("/sys/fs/cgroup") || !dir.pop() {
            break;
        }
    }
    least
}

/// Bytes this process can still allocate, as far as the system says (see the module's documentation);
/// `None` when it says nothing.
pub fn available_bytes() -> Option<u64> {
    [mem_available(), address_space_left(), cgroup_left()].into_iter().flatten().min()
}

/// `1234567890` -> `"1.2 GB"` (decimal units, as `free -h --si` and file managers show them).
pub fn format_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{:.1} kB", b / 1e3)
    }
}

/// What a piece of work will allocate, part by part.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Estimate {
    /// The work, for the message: "a 4096x4096 frame", "Prep I".
    pub what: String,
    /// `(what the bytes are for, bytes)`.
    pub parts: Vec<(String, u64)>,
}

/// Refused: `what` needs `needed` bytes and only `available` are there.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{what} needs {} ({parts}), {} available", format_bytes(*.needed), format_bytes(*.available))]
pub struct OutOfMemory {
    pub what: String,
    pub needed: u64,
    pub available: u64,
    /// The estimate's parts, as text: "float image 17.2 GB, entry offsets 4.3 GB".
    pub parts: String,
}

impl Estimate {
    pub fn new(what: impl Into<String>) -> Estimate {
        Estimate { what: what.into(), parts: Vec::new() }
    }

    /// Adds a part.
    pub fn with(mut self, part: impl Into<String>, bytes: u64) -> Estimate {
        self.parts.push((part.into(), bytes));
        self
    }

    pub fn total(&self) -> u64 {
        self.parts.iter().map(|p| p.1).fold(0, u64::saturating_add)
    }

    /// Refuses the work when it needs more than `available` bytes (`None`: unknown, never refused).
    pub fn check_against(&self, available: Option<u64>) -> Result<(), OutOfMemory> {
        match available {
            Some(available) if self.total() > available => Err(OutOfMemory {
                what: self.what.clone(),
                needed: self.total(),
                available,
                parts: self
                    .parts
                    .iter()
                    .map(|(p, b)| format!("{p} {}", format_bytes(*b)))
                    .collect::<Vec<_>>()
                    .join(", "),
            }),
            _ => Ok(()),
        }
    }

    /// [`Estimate::check_against`] the memory available now ([`available_bytes`]).
    pub fn check(&self) -> Result<(), OutOfMemory> {
        self.check_against(available_bytes())
    }
}

/// What one frame of `size` over a mesh of `points` points allocates, before its entry lists are known:
/// the view-space points (24 B a point), the entry offsets (4 B a pixel), the entry lists (assumed one
/// entry a pixel: 24 B while sorted, 16 B kept), and the float image (16 B a pixel). These are the
/// figures `tetray info` reports.
pub fn frame_estimate(points: usize, size: ImageSize) -> Estimate {
    let pixels = size.width as u64 * size.height as u64;
    Estimate::new(format!("a {}x{} frame", size.width, size.height))
        .with("view-space points", points as u64 * 24)
        .with("entry offsets", (pixels + 1) * 4)
        .with("entry lists (one entry a pixel assumed)", pixels * 16)
        .with("float image", pixels * 16)
}

/// What Prep I allocates beyond the mesh for `points` points and `tets` tetrahedra: the connectivity's
/// face records (12 B a face, 4 faces a tet) and vertex buckets (12 B a point), and the adjacency it
/// keeps (16 B a tet). (The renumbering before it takes less: keys and a copy of the arrays.)
pub fn prep_estimate(points: usize, tets: usize) -> Estimate {
    Estimate::new(format!("Prep I of {tets} tetrahedra"))
        .with("face records", tets as u64 * 48)
        .with("vertex buckets", points as u64 * 12)
        .with("adjacency", tets as u64 * 16)
}

/// A vector of `len` copies of `value`, or the error of `what` needing its bytes, instead of the
/// allocator's abort when the memory is not there.
pub fn try_filled<T: Clone>(what: &str, len: usize, value: T) -> Result<Vec<T>, OutOfMemory> {
    let mut v = Vec::new();
    if v.try_reserve_exact(len).is_err() {
        let needed = (len as u64).saturating_mul(std::mem::size_of::<T>() as u64);
        return Err(OutOfMemory {
            what: what.to_string(),
            needed,
            available: available_bytes().unwrap_or(0),
            parts: "the allocation failed".to_string(),
        });
    }
    v.resize(len, value);
    Ok(v)
}

/// [`try_filled`] with zeros (`Default`).
pub fn try_zeroed<T: Clone + Default>(what: &str, len: usize) -> Result<Vec<T>, OutOfMemory> {
    try_filled(what, len, T::default())
}

/// `len` zeros (`Default`) for a large array about to be filled: as `vec![T::default(); len]` (whose
/// pages the kernel supplies zeroed on first touch), and on Linux advised as transparent huge pages
/// (`MADV_HUGEPAGE`) where the system allows them on request, so that filling it takes one page fault per
/// 2 MiB instead of per 4 KiB. Reading a 5 M-tet mesh spent most of its time in such faults.
pub fn zeroed_for_filling<T: Clone + Default>(len: usize) -> Vec<T> {
    let v = vec![T::default(); len];
    advise_huge_pages(&v);
    v
}

/// Asks for the 2 MiB-aligned part of `v`'s memory to be backed by huge pages (Linux; a no-op
/// elsewhere, for small arrays, or where the system refuses).
fn advise_huge_pages<T>(v: &[T]) {
    #[cfg(target_os = "linux")]
    {
        const HUGE: usize = 2 << 20;
        let start = v.as_ptr() as usize;
        let end = start + std::mem::size_of_val(v);
        let (from, to) = (start.next_multiple_of(HUGE), end / HUGE * HUGE);
        if to > from {
            // SAFETY: the range lies inside `v`'s allocation, and MADV_HUGEPAGE is advice that changes
            // how pages are supplied, never their contents.
            unsafe { libc::madvise(from as *mut libc::c_void, to - from, libc::MADV_HUGEPAGE) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn available_memory_is_known_on_linux_and_below_the_machine() {
        if cfg!(target_os = "linux") {
            let available = available_bytes().expect("Linux reports MemAvailable");
            assert!(available > 0 && available <= mem_available().unwrap());
        }
    }

    #[test]
    fn a_failed_allocation_is_an_error_with_its_size() {
        let e = try_zeroed::<[f32; 4]>("a float image", usize::MAX / 32).unwrap_err();
        assert!(e.to_string().starts_with("a float image needs "), "{e}");
        assert_eq!(try_zeroed::<u32>("x", 3).unwrap(), vec![0, 0, 0]);
        // Large enough for the huge-page advice; zeros either way.
        let big = zeroed_for_filling::<[f64; 3]>(1 << 20);
        assert!(big.len() == 1 << 20 && big.iter().all(|p| *p == [0.0; 3]));
        assert_eq!(format_bytes(17_300_000_000), "17.3 GB");
        assert_eq!(format_bytes(52_800_000), "52.8 MB");
    }
}
