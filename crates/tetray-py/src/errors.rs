//! Engine and reader errors as Python exceptions, with the command line's messages.

use pyo3::create_exception;
use pyo3::exceptions::{
    PyException, PyFileExistsError, PyFileNotFoundError, PyIsADirectoryError, PyNotADirectoryError, PyOSError,
    PyPermissionError,
};
use pyo3::prelude::*;
use std::io::ErrorKind;
use std::path::Path;

create_exception!(
    _tetray,
    ReadError,
    PyOSError,
    "A mesh file could not be read: its message is the CLI's, `FILE: line N: ...` or `FILE: byte N: ...`."
);
create_exception!(_tetray, Cancelled, PyException, "The render was cancelled through a CancelToken.");

/// Sets `errno` on an OSError without changing its message (setting `strerror` or `filename` as well
/// would make `str()` show `[Errno N] ...` instead of the CLI's message).
fn set_errno(py: Python<'_>, err: &PyErr, errno: Option<i32>) {
    if let Some(code) = errno {
        let _ = err.value(py).setattr("errno", code);
    }
}

/// The OSError subclass Python would raise for this I/O error, with `message` as its text.
pub fn os_error(py: Python<'_>, e: &std::io::Error, message: String) -> PyErr {
    let err = match e.kind() {
        ErrorKind::NotFound => PyFileNotFoundError::new_err(message),
        ErrorKind::PermissionDenied => PyPermissionError::new_err(message),
        ErrorKind::AlreadyExists => PyFileExistsError::new_err(message),
        ErrorKind::IsADirectory => PyIsADirectoryError::new_err(message),
        ErrorKind::NotADirectory => PyNotADirectoryError::new_err(message),
        _ => PyOSError::new_err(message),
    };
    set_errno(py, &err, e.raw_os_error());
    err
}

/// Why `path` cannot be read, found again (the reader's error keeps only the text of the I/O error).
fn open_failure(path: &Path) -> Option<std::io::Error> {
    match std::fs::metadata(path) {
        Err(e) => Some(e),
        Ok(m) if m.is_dir() => Some(std::io::Error::from_raw_os_error(21)), // EISDIR
        Ok(_) => std::fs::File::open(path).err(),
    }
}

/// A reader error as `ReadError`, its message unchanged. A file that cannot be opened also gets `errno`
/// (the Python layer raises FileNotFoundError and friends from it); a file whose format
/// `tetray-io` does not know gets `unrecognised = True` (the Python layer then tries meshio).
pub fn read_error(py: Python<'_>, e: &tetray_io::ReadError, path: &Path, q: Option<&Path>) -> PyErr {
    let err = ReadError::new_err(e.to_string());
    let value = err.value(py);
    let mut unrecognised = false;
    if e.location.is_none() {
        let culprit = match q {
            Some(q) if e.file == q.display().to_string() => q,
            _ => path,
        };
        if let Some(io) = open_failure(culprit) {
            set_errno(py, &err, io.raw_os_error());
        }
    } else if q.is_none() && e.location == Some(tetray_io::Location::Byte(0)) {
        // Unknown to tetray-io: neither the first bytes nor the extension name a format it reads.
        let head = std::fs::File::open(path).and_then(|f| {
            use std::io::Read;
            let mut head = Vec::with_capacity(1024);
            f.take(1024).read_to_end(&mut head).map(|_| head)
        });
        if let Ok(head) = head {
            let is_q = path.extension().is_some_and(|x| x.eq_ignore_ascii_case("q"));
            unrecognised = !is_q && tetray_io::detect_format(path, &head).is_none();
        }
    }
    let _ = value.setattr("unrecognised", unrecognised);
    err
}
