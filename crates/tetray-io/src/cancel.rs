//! Stopping a read part-way ([`crate::read_with_report_cancellable`]): the flag is set from another
//! thread (a Ctrl-C handler, Python's signal check) and the reader, which runs on one thread, looks at
//! it between chunks of work: while reading the file's bytes, every few thousand tokens of a text file,
//! and between the stages of building the mesh. A reader that sees it stops as if its input had ended;
//! whatever that makes it return, the read then reports [`ReadError::cancelled`].

use crate::error::ReadError;
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};

thread_local! {
    /// The flag of the read running on this thread, if it has one.
    static FLAG: Cell<Option<*const AtomicBool>> = const { Cell::new(None) };
}

/// Runs `read` with `flag` as this thread's cancel flag.
pub(crate) fn with_flag<T>(flag: &AtomicBool, read: impl FnOnce() -> T) -> T {
    struct Restore(Option<*const AtomicBool>);
    impl Drop for Restore {
        fn drop(&mut self) {
            FLAG.with(|f| f.set(self.0));
        }
    }
    let _restore = Restore(FLAG.with(|f| f.replace(Some(flag as *const AtomicBool))));
    read()
}

/// Whether the read on this thread has been asked to stop.
pub(crate) fn requested() -> bool {
    // SAFETY: the pointer is set only by `with_flag`, from a reference that outlives the call it wraps,
    // and is restored before `with_flag` returns (or unwinds).
    FLAG.with(|f| f.get().is_some_and(|p| unsafe { &*p }.load(Ordering::Relaxed)))
}

/// `Err(ReadError::cancelled(file))` once the read has been asked to stop.
pub(crate) fn check(file: &str) -> Result<(), ReadError> {
    if requested() {
        Err(ReadError::cancelled(file))
    } else {
        Ok(())
    }
}
