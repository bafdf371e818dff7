//! Embeds the page: every page file directly in `web/` (`.html`, `.js`, `.css`, images; not its
//! subfolders, which hold the page's tests and tools) and `bundle.list` become entries of
//! `assets::FILES`, so a module added to the page is served without a code change.

use std::fmt::Write;
use std::path::Path;

const EMBEDDED: [&str; 6] = [".html", ".js", ".css", ".svg", ".png", ".ico"];

fn main() {
    let web = Path::new(&std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR")).join("web");
    println!("cargo:rerun-if-changed={}", web.display());
    let mut names: Vec<String> = std::fs::read_dir(&web)
        .map(|dir| {
            dir.filter_map(|e| e.ok())
                .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
                .filter_map(|e| e.file_name().into_string().ok())
                .filter(|n| !n.starts_with('.'))
                .filter(|n| n == "bundle.list" || EMBEDDED.iter().any(|ext| n.ends_with(ext)))
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    let mut code = String::from("pub(crate) static FILES: &[(&str, &[u8])] = &[\n");
    for name in names {
        let path = web.join(&name);
        writeln!(code, "    ({name:?}, include_bytes!({:?})),", path.display().to_string()).unwrap();
    }
    code.push_str("];\n");
    let out = Path::new(&std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("assets.rs");
    std::fs::write(out, code).expect("writing the asset list");
}
