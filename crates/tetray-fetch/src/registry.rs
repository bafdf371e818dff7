//! The registry: each dataset's files (cache name, upstream URL, size, sha256) and how to open it.

use crate::FetchError;
use serde_json::{Map, Value};
use std::collections::HashMap;

/// The built-in registry's text: `datasets.json` beside this crate's `Cargo.toml`.
pub const BUILTIN_JSON: &str = include_str!("../datasets.json");

/// One file of a dataset, as the registry lists it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DataFile {
    /// Its place in the cache and under a mirror (`$TETRAY_DATA_URL/<name>`): a relative path with `/`,
    /// e.g. `blunt_fin/bluntfinxyz.bin`.
    pub name: String,
    /// Where it comes from, with the upstream commit pinned.
    pub url: String,
    /// Its length in bytes.
    pub size: u64,
    /// Its SHA-256, 64 lowercase hex digits.
    pub sha256: String,
}

/// A dataset: its files and how to open them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Dataset {
    /// The name users type (`tetray fetch NAME`, `example:NAME`, `tetray.examples.load("NAME")`):
    /// lowercase letters, digits and `_`.
    pub name: String,
    /// One line saying what it is.
    pub description: String,
    /// The file to open as the mesh (one of `files`).
    pub mesh: String,
    /// The PLOT3D solution to go with the mesh (one of `files`), if any.
    pub q: Option<String>,
    /// A field worth rendering first.
    pub scalar: Option<String>,
    /// Every file the dataset needs.
    pub files: Vec<DataFile>,
}

impl Dataset {
    /// The registry entry of one of its files, by cache name.
    pub fn file(&self, name: &str) -> Option<&DataFile> {
        self.files.iter().find(|f| f.name == name)
    }

    /// The bytes of all its files.
    pub fn size(&self) -> u64 {
        self.files.iter().map(|f| f.size).sum()
    }
}

/// The list of datasets: the built-in one ([`Registry::builtin`]) or one read from JSON.
///
/// ```
/// let registry = tetray_fetch::Registry::builtin();
/// let fin = registry.dataset("blunt_fin").unwrap();
/// assert_eq!(fin.mesh, "blunt_fin/bluntfinxyz.bin");
/// assert_eq!(fin.q.as_deref(), Some("blunt_fin/bluntfinq.bin"));
/// assert!(registry.dataset("blunt-fin").unwrap_err().to_string().contains("blunt_fin"));
/// ```
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Registry {
    datasets: Vec<Dataset>,
}

impl Registry {
    /// The datasets tetray knows (`datasets.json`, compiled in).
    pub fn builtin() -> Registry {
        // A test parses the built-in registry (and checks it against the shared files), so this cannot fail.
        Registry::from_json(BUILTIN_JSON, "datasets.json").expect("the built-in datasets.json is valid")
    }

    /// The registry of the file `$TETRAY_DATA_REGISTRY` when that is set (for tests and private mirrors),
    /// else the built-in one.
    pub fn from_env() -> Result<Registry, FetchError> {
        match std::env::var_os("TETRAY_DATA_REGISTRY").filter(|v| !v.is_empty()) {
            None => Ok(Registry::builtin()),
            Some(path) => {
                let path = std::path::PathBuf::from(path);
                let text = std::fs::read_to_string(&path).map_err(|error| FetchError::Io {
                    path: path.clone(),
                    action: "read the registry ($TETRAY_DATA_REGISTRY)",
                    error,
                })?;
                Registry::from_json(&text, &path.display().to_string())
            }
        }
    }

    /// Reads a registry in the form of `datasets.json`; errors name `source` and the place in the JSON
    /// (`datasets[1].files[0].sha256: ...`).
    ///
    /// ```
    /// let json = r#"{"datasets": [{"name": "tiny", "description": "a test", "mesh": "tiny/a.vtk",
    ///     "files": [{"name": "tiny/a.vtk", "url": "https://example.org/a.vtk", "size": 3,
    ///                "sha256": "BA7816BF8F01CFEA414140DE5DAE2223B00361A396177A9CB410FF61F20015AD"}]}]}"#;
    /// let registry = tetray_fetch::Registry::from_json(json, "my.json").unwrap();
    /// assert_eq!(registry.dataset("tiny").unwrap().files[0].sha256,
    ///            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    /// let bad = json.replace("\"size\": 3", "\"size\": -3");
    /// assert_eq!(tetray_fetch::Registry::from_json(&bad, "my.json").unwrap_err().to_string(),
    ///            "my.json: datasets[0].files[0].size: expected a whole number of bytes, found -3");
    /// ```
    pub fn from_json(text: &str, source: &str) -> Result<Registry, FetchError> {
        let bad = |place: &str, message: String| FetchError::Registry {
            source_name: source.to_string(),
            place: place.to_string(),
            message,
        };
        let root: Value = serde_json::from_str(text)
            .map_err(|e| bad(&format!("line {} column {}", e.line(), e.column()), format!("not valid JSON: {e}")))?;
        let root = object(&root, "the top level").map_err(|m| bad("top level", m))?;
        known_keys(root, &["datasets"]).map_err(|m| bad("top level", m))?;
        let list = root.get("datasets").ok_or_else(|| bad("top level", "no \"datasets\" list".into()))?;
        let list = list.as_array().ok_or_else(|| bad("datasets", format!("expected a list, found {list}")))?;
        let mut datasets = Vec::with_capacity(list.len());
        let mut files_seen: HashMap<String, (String, DataFile)> = HashMap::new();
        for (i, entry) in list.iter().enumerate() {
            let place = format!("datasets[{i}]");
            let dataset = parse_dataset(entry, &place).map_err(|(p, m)| bad(&p, m))?;
            if datasets.iter().any(|d: &Dataset| d.name == dataset.name) {
                return Err(bad(&format!("{place}.name"), format!("a second dataset named '{}'", dataset.name)));
            }
            for (j, file) in dataset.files.iter().enumerate() {
                let seen = files_seen.entry(file.name.clone()).or_insert((dataset.name.clone(), file.clone()));
                if seen.1.size != file.size || seen.1.sha256 != file.sha256 {
                    return Err(bad(
                        &format!("{place}.files[{j}]"),
                        format!("{} is also a file of '{}' with another size or sha256", file.name, seen.0),
                    ));
                }
            }
            datasets.push(dataset);
        }
        Ok(Registry { datasets })
    }

    /// The datasets, in the registry's order.
    pub fn datasets(&self) -> &[Dataset] {
        &self.datasets
    }

    /// The dataset of that name, if any.
    pub fn get(&self, name: &str) -> Option<&Dataset> {
        self.datasets.iter().find(|d| d.name == name)
    }

    /// The dataset of that name, or an error listing the names there are.
    pub fn dataset(&self, name: &str) -> Result<&Dataset, FetchError> {
        self.get(name).ok_or_else(|| FetchError::UnknownDataset {
            name: name.to_string(),
            known: self.datasets.iter().map(|d| d.name.clone()).collect(),
        })
    }

    /// The registry as JSON in the form [`Registry::from_json`] reads (what the Python module gets).
    pub fn to_json(&self) -> String {
        let datasets: Vec<Value> = self
            .datasets
            .iter()
            .map(|d| {
                let mut entry = Map::new();
                entry.insert("name".into(), d.name.clone().into());
                entry.insert("description".into(), d.description.clone().into());
                entry.insert("mesh".into(), d.mesh.clone().into());
                if let Some(q) = &d.q {
                    entry.insert("q".into(), q.clone().into());
                }
                if let Some(scalar) = &d.scalar {
                    entry.insert("scalar".into(), scalar.clone().into());
                }
                let files = d
                    .files
                    .iter()
                    .map(|f| serde_json::json!({"name": f.name, "url": f.url, "size": f.size, "sha256": f.sha256}))
                    .collect();
                entry.insert("files".into(), Value::Array(files));
                Value::Object(entry)
            })
            .collect();
        serde_json::to_string_pretty(&serde_json::json!({ "datasets": datasets }))
            .expect("a JSON value always serialises")
    }
}

type Placed<T> = Result<T, (String, String)>;

fn parse_dataset(entry: &Value, place: &str) -> Placed<Dataset> {
    let at = |key: &str| format!("{place}.{key}");
    let fields = object(entry, "a dataset").map_err(|m| (place.to_string(), m))?;
    known_keys(fields, &["name", "description", "mesh", "q", "scalar", "files"]).map_err(|m| (place.to_string(), m))?;
    let name = string(fields, "name", place)?;
    if name.is_empty() || !name.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_') {
        return Err((at("name"), format!("'{name}' is not a name of lowercase letters, digits and '_'")));
    }
    let description = string(fields, "description", place)?;
    let mesh = string(fields, "mesh", place)?;
    let q = optional_string(fields, "q", place)?;
    let scalar = optional_string(fields, "scalar", place)?;
    let list = fields.get("files").ok_or_else(|| (place.to_string(), "no \"files\" list".to_string()))?;
    let list = list
        .as_array()
        .filter(|l| !l.is_empty())
        .ok_or_else(|| (at("files"), format!("expected a non-empty list of files, found {}", short(list))))?;
    let mut files: Vec<DataFile> = Vec::with_capacity(list.len());
    for (j, file) in list.iter().enumerate() {
        let file = parse_file(file, &format!("{place}.files[{j}]"))?;
        if files.iter().any(|f| f.name == file.name) {
            return Err((format!("{place}.files[{j}].name"), format!("{} is listed twice", file.name)));
        }
        files.push(file);
    }
    for (key, value) in [("mesh", Some(&mesh)), ("q", q.as_ref())] {
        if let Some(value) = value {
            if !files.iter().any(|f| &f.name == value) {
                return Err((at(key), format!("'{value}' is not one of the dataset's files")));
            }
        }
    }
    Ok(Dataset { name, description, mesh, q, scalar, files })
}

fn parse_file(file: &Value, place: &str) -> Placed<DataFile> {
    let at = |key: &str| format!("{place}.{key}");
    let fields = object(file, "a file").map_err(|m| (place.to_string(), m))?;
    known_keys(fields, &["name", "url", "size", "sha256"]).map_err(|m| (place.to_string(), m))?;
    let name = string(fields, "name", place)?;
    // The name becomes a path under the cache directory and a mirror's URL: plain relative components only.
    let plain = |c: &str| {
        !c.is_empty() && !c.starts_with('.') && c.bytes().all(|b| b.is_ascii_alphanumeric() || b"._-".contains(&b))
    };
    if !name.split('/').all(plain) {
        return Err((
            at("name"),
            format!("'{name}' is not a relative path of names made of letters, digits, '.', '_' and '-'"),
        ));
    }
    let url = string(fields, "url", place)?;
    if !(url.starts_with("https://") || url.starts_with("http://")) {
        return Err((at("url"), format!("'{url}' is not an http:// or https:// URL")));
    }
    let size = fields.get("size").ok_or_else(|| (place.to_string(), "no \"size\"".to_string()))?;
    let size = size
        .as_u64()
        .ok_or_else(|| (at("size"), format!("expected a whole number of bytes, found {}", short(size))))?;
    let sha256 = string(fields, "sha256", place)?.to_ascii_lowercase();
    if sha256.len() != 64 || !sha256.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err((at("sha256"), format!("expected 64 hex digits, found '{sha256}'")));
    }
    Ok(DataFile { name, url, size, sha256 })
}

fn object<'a>(value: &'a Value, what: &str) -> Result<&'a Map<String, Value>, String> {
    value.as_object().ok_or_else(|| format!("{what} is a JSON object, found {}", short(value)))
}

/// Unknown keys are refused (a misspelt `sha256` must not pass unnoticed); keys starting with `_` are
/// comments.
fn known_keys(fields: &Map<String, Value>, known: &[&str]) -> Result<(), String> {
    match fields.keys().find(|k| !k.starts_with('_') && !known.contains(&k.as_str())) {
        Some(key) => Err(format!("unknown key \"{key}\" (known: {})", known.join(", "))),
        None => Ok(()),
    }
}

fn string(fields: &Map<String, Value>, key: &str, place: &str) -> Placed<String> {
    match fields.get(key) {
        None => Err((place.to_string(), format!("no \"{key}\""))),
        Some(Value::String(s)) => Ok(s.clone()),
        Some(other) => Err((format!("{place}.{key}"), format!("expected a string, found {}", short(other)))),
    }
}

fn optional_string(fields: &Map<String, Value>, key: &str, place: &str) -> Placed<Option<String>> {
    match fields.get(key) {
        None | Some(Value::Null) => Ok(None),
        Some(_) => string(fields, key, place).map(Some),
    }
}

/// A JSON value for an error message, cut short.
fn short(value: &Value) -> String {
    let text = value.to_string();
    match text.char_indices().nth(60) {
        Some((cut, _)) => format!("{}...", &text[..cut]),
        None => text,
    }
}
