//! A cursor over a file's bytes that reads lines and whitespace-separated tokens, and turns a byte
//! position into the location an error reports (the line is counted only when an error needs it).

use crate::error::{Location, ReadError};

pub(crate) struct Cursor<'a> {
    pub bytes: &'a [u8],
    pub pos: usize,
    pub name: &'a str,
    /// Report byte offsets instead of lines (legacy VTK BINARY files).
    pub binary: bool,
}

impl<'a> Cursor<'a> {
    pub fn new(bytes: &'a [u8], name: &'a str) -> Self {
        Cursor { bytes, pos: 0, name, binary: false }
    }

    pub fn location(&self, pos: usize) -> Location {
        if self.binary {
            Location::Byte(pos as u64)
        } else {
            Location::Line(line_of(self.bytes, pos))
        }
    }

    pub fn error(&self, pos: usize, message: impl Into<String>) -> ReadError {
        ReadError::new(self.name, Some(self.location(pos)), message)
    }

    pub fn remaining(&self) -> usize {
        self.bytes.len().saturating_sub(self.pos)
    }

    pub fn skip_whitespace(&mut self) {
        while self.pos < self.bytes.len() && self.bytes[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
    }

    /// Every 4096 bytes or so of tokens, a cancelled read ([`crate::cancel`]) moves the cursor to the end,
    /// so that the reader stops as at the end of its input.
    fn stop_if_cancelled(&mut self) {
        if self.pos & 0xfff < 16 && crate::cancel::requested() {
            self.pos = self.bytes.len();
        }
    }

    /// The next whitespace-separated token and where it starts, or `None` at the end of the file.
    pub fn token(&mut self) -> Option<(usize, &'a [u8])> {
        self.stop_if_cancelled();
        self.skip_whitespace();
        let start = self.pos;
        while self.pos < self.bytes.len() && !self.bytes[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        (self.pos > start).then(|| (start, &self.bytes[start..self.pos]))
    }

    /// The next non-blank line (without its line ending) and where it starts; the cursor is left just
    /// after the line's `\n`, where binary data begins.
    pub fn line(&mut self) -> Option<(usize, &'a [u8])> {
        self.stop_if_cancelled();
        self.skip_whitespace();
        if self.pos >= self.bytes.len() {
            return None;
        }
        self.raw_line()
    }

    /// The next line as it is, even if blank.
    pub fn raw_line(&mut self) -> Option<(usize, &'a [u8])> {
        if self.pos >= self.bytes.len() {
            return None;
        }
        let start = self.pos;
        let end = self.bytes[start..].iter().position(|&b| b == b'\n').map_or(self.bytes.len(), |i| start + i);
        self.pos = (end + 1).min(self.bytes.len());
        let mut line = &self.bytes[start..end];
        while let [rest @ .., last] = line {
            if last.is_ascii_whitespace() {
                line = rest;
            } else {
                break;
            }
        }
        Some((start, line))
    }

    /// Where the `index`-th token from `start` begins (used only to place an error).
    pub fn token_position(&self, start: usize, index: usize) -> usize {
        let mut probe = Cursor { bytes: self.bytes, pos: start, name: self.name, binary: self.binary };
        for _ in 0..index {
            if probe.token().is_none() {
                break;
            }
        }
        probe.skip_whitespace();
        probe.pos
    }
}

/// The 1-based line that byte `pos` is on.
pub(crate) fn line_of(bytes: &[u8], pos: usize) -> usize {
    1 + bytes[..pos.min(bytes.len())].iter().filter(|&&b| b == b'\n').count()
}

/// The first tokens of one line: a keyword line has a handful, and a "line" of binary garbage must not
/// make us allocate for millions.
pub(crate) fn tokens(line: &[u8]) -> Vec<&[u8]> {
    line.split(|b| b.is_ascii_whitespace()).filter(|t| !t.is_empty()).take(16).collect()
}

/// A token as an error message quotes it: at most 40 characters, unprintable bytes escaped.
pub(crate) fn show(token: &[u8]) -> String {
    let mut out = String::from("`");
    for &b in token.iter().take(40) {
        if b.is_ascii_graphic() || b == b' ' {
            out.push(b as char);
        } else {
            out.push_str(&format!("\\x{b:02x}"));
        }
    }
    if token.len() > 40 {
        out.push_str("...");
    }
    out.push('`');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_tokens_and_locations() {
        let text = b"first line\n\n  second  \r\nthird";
        let mut c = Cursor::new(text, "t");
        assert_eq!(c.line().map(|(_, l)| l), Some(&b"first line"[..]));
        let (pos, l) = c.line().unwrap();
        assert_eq!(l, b"second");
        assert_eq!(c.location(pos), Location::Line(3));
        assert_eq!(c.token().map(|(_, t)| t), Some(&b"third"[..]));
        assert_eq!(c.token(), None);
        assert_eq!(c.token_position(0, 2), 14);
        assert_eq!(show(b"a\x00b"), "`a\\x00b`");
    }
}
