//! Numbered series of files given as a glob (`run_*.vtu`, `step_??.vtk`) or a printf pattern
//! (`flow.%04d.vtk`, `out_%d.vtu`), matched against the names in one folder.
//!
//! Only the file-name part may hold wildcards (`*` any run of characters, `?` one character) or the one
//! `%d` / `%0Nd` conversion; the folder is taken as it is. The matches are sorted by their number: for a
//! printf pattern the digits `%d` matched, for a glob the last run of digits in the characters the
//! wildcards matched (else in the whole name), compared as numbers (`a_2` before `a_10`), then by name.

use crate::error::ReadError;
use std::path::{Path, PathBuf};

/// A file of a numbered series and its number (`None` when its name has no digits).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Numbered {
    pub path: PathBuf,
    pub number: Option<u64>,
}

/// Whether `spec`'s file name is a glob or printf pattern rather than a file's name.
pub fn is_pattern(spec: &Path) -> bool {
    let name = file_name(spec);
    name.contains(['*', '?']) || printf(&name).is_some()
}

fn file_name(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

/// The parts of a printf pattern: text before, the digit count (0: any), text after.
fn printf(name: &str) -> Option<(&str, usize, &str)> {
    let at = name.find('%')?;
    let rest = &name[at + 1..];
    let digits_end = rest.find(|c: char| !c.is_ascii_digit())?;
    if !rest[digits_end..].starts_with('d') {
        return None;
    }
    let width = &rest[..digits_end];
    let fixed = if width.is_empty() {
        0
    } else if width.starts_with('0') {
        width.parse().ok()?
    } else {
        // `%4d` pads with spaces: not a file-name pattern anyone writes.
        return None;
    };
    let after = &rest[digits_end + 1..];
    (!after.contains('%')).then_some((&name[..at], fixed, after))
}

/// The files in `spec`'s folder whose names match its pattern, sorted by number; an error naming the
/// pattern when none does or the folder cannot be listed.
pub fn expand(spec: &Path) -> Result<Vec<Numbered>, ReadError> {
    let name = file_name(spec);
    let shown = spec.display().to_string();
    let folder = match spec.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if folder.to_string_lossy().contains(['*', '?']) {
        return Err(ReadError::new(&shown, None, "wildcards are only supported in the file name, not in its folder"));
    }
    let entries = std::fs::read_dir(&folder)
        .map_err(|e| ReadError::new(&shown, None, format!("cannot list the folder {}: {e}", folder.display())))?;
    let mut found = Vec::new();
    for entry in entries.flatten() {
        let candidate = entry.file_name().to_string_lossy().into_owned();
        // `Some(number)` when the name matches, the number itself `None` when it has no digits.
        let matched = match printf(&name) {
            Some((before, width, after)) => match_printf(&candidate, before, width, after).map(|d| d.parse().ok()),
            None => match_glob(name.as_bytes(), candidate.as_bytes())
                .map(|wild| last_number(&wild).or_else(|| last_number(&candidate))),
        };
        if let Some(number) = matched {
            if entry.path().is_file() {
                found.push(Numbered { path: folder.join(&candidate), number });
            }
        }
    }
    if found.is_empty() {
        return Err(ReadError::new(&shown, None, format!("the pattern matches no file in {}", folder.display())));
    }
    found.sort_by(|a, b| (a.number.is_none(), a.number, &a.path).cmp(&(b.number.is_none(), b.number, &b.path)));
    Ok(found)
}

/// The digits a printf pattern's `%d` matched in `name`, if it matches.
fn match_printf(name: &str, before: &str, width: usize, after: &str) -> Option<String> {
    let middle = name.strip_prefix(before)?.strip_suffix(after)?;
    let ok = !middle.is_empty() && middle.bytes().all(|b| b.is_ascii_digit()) && (width == 0 || middle.len() == width);
    ok.then(|| middle.to_string())
}

/// The characters the wildcards of `pattern` matched in `name` (joined), if it matches. Backtracks over
/// `*` the classic way; names are short, so the worst case does not matter.
fn match_glob(pattern: &[u8], name: &[u8]) -> Option<String> {
    fn go(p: &[u8], n: &[u8], wild: &mut Vec<u8>) -> bool {
        match p.first() {
            None => n.is_empty(),
            Some(b'*') => {
                for take in 0..=n.len() {
                    let mark = wild.len();
                    wild.extend_from_slice(&n[..take]);
                    if go(&p[1..], &n[take..], wild) {
                        return true;
                    }
                    wild.truncate(mark);
                }
                false
            }
            Some(b'?') => {
                let Some(&c) = n.first() else { return false };
                wild.push(c);
                if go(&p[1..], &n[1..], wild) {
                    return true;
                }
                wild.pop();
                false
            }
            Some(&c) => n.first() == Some(&c) && go(&p[1..], &n[1..], wild),
        }
    }
    let mut wild = Vec::new();
    go(pattern, name, &mut wild).then(|| String::from_utf8_lossy(&wild).into_owned())
}

/// The last run of ASCII digits in `text`, as a number (saturating runs too long for u64 are `None`).
fn last_number(text: &str) -> Option<u64> {
    let bytes = text.as_bytes();
    let end = bytes.iter().rposition(|b| b.is_ascii_digit())? + 1;
    let start = bytes[..end].iter().rposition(|b| !b.is_ascii_digit()).map_or(0, |i| i + 1);
    text[start..end].parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn globs_and_printf_patterns_match() {
        assert_eq!(match_glob(b"run_*.vtu", b"run_10.vtu").as_deref(), Some("10"));
        assert_eq!(match_glob(b"run_*.vtu", b"run_10.vtk"), None);
        assert_eq!(match_glob(b"s??.vtk", b"s07.vtk").as_deref(), Some("07"));
        assert_eq!(match_glob(b"*a*", b"banana").as_deref(), Some("bnana"));
        assert_eq!(printf("flow.%04d.vtk"), Some(("flow.", 4, ".vtk")));
        assert_eq!(printf("out_%d.vtu"), Some(("out_", 0, ".vtu")));
        assert_eq!(printf("100%.vtu"), None);
        assert_eq!(match_printf("flow.0012.vtk", "flow.", 4, ".vtk").as_deref(), Some("0012"));
        assert_eq!(match_printf("flow.012.vtk", "flow.", 4, ".vtk"), None);
        assert_eq!(match_printf("out_x.vtu", "out_", 0, ".vtu"), None);
        assert_eq!(last_number("a_12_b3"), Some(3));
        assert_eq!(last_number("abc"), None);
    }
}
