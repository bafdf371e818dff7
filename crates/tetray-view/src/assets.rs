//! The page, embedded at build time: every file directly in `crates/tetray-view/web/` (`build.rs` lists
//! them), served by name with its content type. The Jupyter widget loads the same ES modules.

include!(concat!(env!("OUT_DIR"), "/assets.rs"));

/// An embedded file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Asset {
    pub name: &'static str,
    pub bytes: &'static [u8],
    pub content_type: &'static str,
}

/// The content type of a file name, by its extension.
pub fn content_type(name: &str) -> &'static str {
    match name.rsplit('.').next().unwrap_or("") {
        "html" => "text/html; charset=utf-8",
        "js" | "mjs" => "text/javascript; charset=utf-8",
        "css" => "text/css; charset=utf-8",
        "json" => "application/json",
        "svg" => "image/svg+xml",
        "png" => "image/png",
        "ico" => "image/x-icon",
        "txt" | "md" => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

/// The embedded file called `name` (`"index.html"`, `"viewer.js"`, ...).
pub fn get(name: &str) -> Option<Asset> {
    FILES.iter().find(|(n, _)| *n == name).map(|&(name, bytes)| Asset { name, bytes, content_type: content_type(name) })
}

/// All embedded files.
pub fn all() -> impl Iterator<Item = Asset> {
    FILES.iter().map(|&(name, bytes)| Asset { name, bytes, content_type: content_type(name) })
}
