//! The one error type of the crate: which file, where in it, and what was expected there.

use std::fmt;

/// A place in a file: a line for text, a byte offset for binary data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Location {
    /// 1-based line number.
    Line(usize),
    /// 0-based byte offset from the start of the file.
    Byte(u64),
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Line(line) => write!(f, "line {line}"),
            Location::Byte(byte) => write!(f, "byte {byte}"),
        }
    }
}

/// Why a file could not be read. Displays as `FILE: line 12: MESSAGE` or `FILE: byte 4096: MESSAGE`
/// (or `FILE: MESSAGE` where no place in the file is to blame, as when it cannot be opened).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{file}: {}{message}", LocationPrefix(.location))]
pub struct ReadError {
    pub file: String,
    pub location: Option<Location>,
    pub message: String,
    /// The read was stopped through its cancel flag ([`crate::read_with_report_cancellable`]).
    pub cancelled: bool,
}

struct LocationPrefix<'a>(&'a Option<Location>);

impl fmt::Display for LocationPrefix<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(location) => write!(f, "{location}: "),
            None => Ok(()),
        }
    }
}

impl ReadError {
    pub fn new(file: impl Into<String>, location: Option<Location>, message: impl Into<String>) -> Self {
        ReadError { file: file.into(), location, message: message.into(), cancelled: false }
    }

    /// The error of a read stopped through its cancel flag.
    pub fn cancelled(file: impl Into<String>) -> Self {
        ReadError { cancelled: true, ..Self::new(file, None, "reading was cancelled") }
    }

    pub fn at_line(file: impl Into<String>, line: usize, message: impl Into<String>) -> Self {
        Self::new(file, Some(Location::Line(line)), message)
    }

    pub fn at_byte(file: impl Into<String>, byte: u64, message: impl Into<String>) -> Self {
        Self::new(file, Some(Location::Byte(byte)), message)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_names_file_place_and_message() {
        let e = ReadError::at_line("a.vtk", 12, "expected a number, found `x`");
        assert_eq!(e.to_string(), "a.vtk: line 12: expected a number, found `x`");
        let e = ReadError::at_byte("b.vtu", 4096, "corrupt zlib data");
        assert_eq!(e.to_string(), "b.vtu: byte 4096: corrupt zlib data");
        let e = ReadError::new("c.off", None, "cannot open");
        assert_eq!(e.to_string(), "c.off: cannot open");
    }
}
