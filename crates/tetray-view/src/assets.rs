//! The page, embedded at build time: every page file directly in `crates/tetray-view/web/` (`build.rs`
//! lists them: `.html`, `.js`, `.css`, images), served by name with its content type, and the notebook
//! widget's one-file bundle of the same modules, joined by the rule of `web/bundle.md`
//! ([`widget_bundle`]).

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
        "svg" => "image/svg+xml",
        "png" => "image/png",
        "ico" => "image/x-icon",
        _ => "application/octet-stream",
    }
}

/// Files embedded for the bundle rule but not served.
const NOT_SERVED: [&str; 1] = ["bundle.list"];

fn asset(name: &'static str, bytes: &'static [u8]) -> Asset {
    Asset { name, bytes, content_type: content_type(name) }
}

/// The served file called `name` (`"index.html"`, `"viewer.js"`, ...).
pub fn get(name: &str) -> Option<Asset> {
    all().find(|a| a.name == name)
}

/// All served files.
pub fn all() -> impl Iterator<Item = Asset> {
    FILES.iter().filter(|(n, _)| !NOT_SERVED.contains(n)).map(|&(name, bytes)| asset(name, bytes))
}

/// The first line of the widget bundle.
pub const BUNDLE_HEADER: &str =
    "// tetray view: the notebook widget's module, joined from web/ by the rule of web/bundle.md. Do not edit.\n";

const EXPORT_PREFIXES: [&str; 5] =
    ["export function ", "export async function ", "export class ", "export const ", "export let "];

/// Why the modules could not be joined: the file and line, and what the rule expects.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("web bundle: {0}")]
pub struct BundleError(pub String);

/// The module names of a `bundle.list` text: one per line, blank lines and `#` comments skipped.
pub fn module_list(text: &str) -> Vec<&str> {
    text.split('\n').map(str::trim).filter(|l| !l.is_empty() && !l.starts_with('#')).collect()
}

/// The sibling module an import line names, when it has the one accepted form
/// `import { a, b } from "./name.js";`.
fn imported_module(line: &str) -> Option<&str> {
    let l = line.trim_end();
    if !l.starts_with("import { ") || !l.ends_with(".js\";") {
        return None;
    }
    let at = l.find(" } from \"./")?;
    let name = &l[at + " } from \"./".len()..l.len() - 2];
    let names = &l["import { ".len()..at];
    if name.contains('/') || names.contains(" as ") || names.contains('{') || names.contains('}') {
        return None;
    }
    Some(name)
}

/// Joins `names` (in order; the last keeps its exports) into one ES module by the rule of
/// `web/bundle.md`: sibling imports dropped, `export` dropped from the others' top-level declarations.
pub fn bundle(names: &[&str], read: impl Fn(&str) -> Option<String>) -> Result<String, BundleError> {
    let mut seen: Vec<&str> = Vec::new();
    let mut out = String::from(BUNDLE_HEADER);
    for (index, &name) in names.iter().enumerate() {
        let last = index + 1 == names.len();
        let text = read(name).ok_or_else(|| BundleError(format!("bundle.list names {name}, which is not there")))?;
        let text = text.replace("\r\n", "\n");
        let mut lines: Vec<&str> = text.split('\n').collect();
        if lines.last() == Some(&"") {
            lines.pop();
        }
        out.push_str(&format!("// ---- {name} ----\n"));
        for (i, line) in lines.iter().enumerate() {
            let place = format!("{name}:{}", i + 1);
            if line.starts_with("import") {
                let Some(from) = imported_module(line) else {
                    return Err(BundleError(format!(
                        "{place}: an import must be one line: import {{ a, b }} from \"./sibling.js\";"
                    )));
                };
                if !seen.contains(&from) {
                    return Err(BundleError(format!(
                        "{place}: imports {from}, which is not listed before {name} in bundle.list"
                    )));
                }
                continue;
            }
            if !last && line.starts_with("export") {
                if !EXPORT_PREFIXES.iter().any(|p| line.starts_with(p)) {
                    return Err(BundleError(format!(
                        "{place}: only the last module may have this export (others: export function|class|const|let)"
                    )));
                }
                out.push_str(&line["export ".len()..]);
                out.push('\n');
                continue;
            }
            out.push_str(line);
            out.push('\n');
        }
        seen.push(name);
    }
    Ok(out)
}

/// The notebook widget's module: the embedded modules joined as `bundle.list` says.
pub fn widget_bundle() -> Result<String, BundleError> {
    let file =
        |name: &str| FILES.iter().find(|(n, _)| *n == name).map(|(_, b)| String::from_utf8_lossy(b).into_owned());
    let list = file("bundle.list").ok_or_else(|| BundleError("web/bundle.list was not embedded".into()))?;
    bundle(&module_list(&list), file)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bundle_rule_drops_imports_and_inner_exports_and_names_bad_lines() {
        let files = |name: &str| match name {
            "a.js" => Some("// @ts-check\r\nexport const x = 1;\nexport function f() {}\n  export nothing\n".into()),
            "b.js" => Some("import { x, f } from \"./a.js\";\nexport default { x };\n".into()),
            "c.js" => Some("export { x };\n".into()),
            "d.js" => Some("import { y } from \"./b.js\";\n".into()),
            "e.js" => Some("import * as a from \"./a.js\";\n".into()),
            _ => None,
        };
        let out = bundle(&["a.js", "b.js"], files).unwrap();
        assert_eq!(
            out,
            format!(
                "{BUNDLE_HEADER}// ---- a.js ----\n// @ts-check\nconst x = 1;\nfunction f() {{}}\n  export nothing\n\
                 // ---- b.js ----\nexport default {{ x }};\n"
            )
        );
        assert!(bundle(&["c.js", "b.js"], files).unwrap_err().0.starts_with("c.js:1: only the last"));
        assert!(bundle(&["a.js", "d.js"], files).unwrap_err().0.contains("not listed before d.js"));
        assert!(bundle(&["a.js", "e.js"], files).unwrap_err().0.starts_with("e.js:1: an import must be one line"));
        assert!(bundle(&["a.js", "z.js"], files).unwrap_err().0.contains("z.js"));
        assert_eq!(module_list("# c\n\n a.js \nb.js\n"), vec!["a.js", "b.js"]);
    }

    #[test]
    fn bundle_list_is_embedded_but_not_served() {
        assert!(get("bundle.list").is_none());
        assert!(FILES.iter().any(|(n, _)| *n == "bundle.list"));
        assert!(all().all(|a| !a.name.ends_with(".md") && !a.name.ends_with(".json")));
    }
}
