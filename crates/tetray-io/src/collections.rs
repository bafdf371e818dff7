//! The small XML files of VTK that name other files: `.pvd` collections (time steps), `.pvtu` parallel
//! unstructured grids (pieces) and `.vtm` multi-block datasets (blocks).
//!
//! * `.pvd`: `<VTKFile type="Collection"><Collection><DataSet timestep="T" part="P" file="F"/>...`;
//!   datasets with the same timestep are the parts (pieces) of one step; steps are sorted by time (a
//!   dataset without a timestep belongs to one step without a time). A file that is itself a `.pvtu` or
//!   `.vtm` is expanded into its pieces.
//! * `.pvtu`: `<VTKFile type="PUnstructuredGrid"><PUnstructuredGrid>` with `PPointData`, `PCellData`
//!   (the arrays every piece must have), `PPoints` and one `<Piece Source="F"/>` per piece.
//! * `.vtm`: `<VTKFile type="vtkMultiBlockDataSet"><vtkMultiBlockDataSet>` with nested `<Block name=>`
//!   (and `<Piece>`, as multi-piece blocks write) and leaf `<DataSet name= file=>`; a dataset without a
//!   file is an empty block and skipped. Leaves may be any file tetray reads.
//!
//! File names are relative to the folder of the file that names them. A named file that does not exist
//! is an error at once (naming the collection, the line and the missing file), before any mesh is read.

use crate::error::ReadError;
use crate::text::line_of;
use roxmltree::{Document, Node};
use std::path::{Path, PathBuf};

/// A file to read as one piece of a step, and the arrays its collection declares for it (a `.pvtu`'s
/// `PPointData` and `PCellData`, checked against the piece when it is read).
#[derive(Clone, Debug, PartialEq)]
pub struct PieceFile {
    pub path: PathBuf,
    pub declared: Option<DeclaredArrays>,
    /// The block the piece is in (`outer/inner` names of a `.vtm`), empty elsewhere.
    pub block: String,
}

/// The arrays a `.pvtu` declares.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DeclaredArrays {
    pub collection: PathBuf,
    pub point: Vec<String>,
    pub cell: Vec<String>,
}

/// One step of a `.pvd`: its time and its pieces.
#[derive(Clone, Debug, PartialEq)]
pub struct CollectionStep {
    pub time: Option<f64>,
    pub pieces: Vec<PieceFile>,
}

/// Nesting of collections beyond this is refused (it also stops a file that names itself).
const MAX_DEPTH: usize = 8;

/// Whether a path names a collection by its extension: `pvd`, `pvtu` or `vtm`.
pub fn collection_kind(path: &Path) -> Option<&'static str> {
    let extension = path.extension()?.to_string_lossy().to_ascii_lowercase();
    match extension.as_str() {
        "pvd" => Some("pvd"),
        "pvtu" => Some("pvtu"),
        "vtm" => Some("vtm"),
        _ => None,
    }
}

struct Xml<'a> {
    name: String,
    bytes: &'a [u8],
    folder: PathBuf,
}

impl Xml<'_> {
    fn error(&self, node: Node, message: impl Into<String>) -> ReadError {
        ReadError::at_line(&self.name, line_of(self.bytes, node.range().start), message)
    }

    /// The file an attribute names, relative to this file's folder; it must exist.
    fn named_file(&self, node: Node, attribute: &str) -> Result<PathBuf, ReadError> {
        let tag = node.tag_name().name();
        let value = node
            .attribute(attribute)
            .ok_or_else(|| self.error(node, format!("expected a {attribute} attribute on <{tag}>")))?;
        if value.trim().is_empty() {
            return Err(self.error(node, format!("<{tag}> has an empty {attribute} attribute")));
        }
        let path = self.folder.join(value.trim());
        if !path.is_file() {
            return Err(self.error(
                node,
                format!("<{tag}> names the file {value:?}, which does not exist (looked for {})", path.display()),
            ));
        }
        Ok(path)
    }
}

/// Reads a collection file and hands its root's dataset element (checked to be of `dataset_type`) to
/// `read`.
fn with_collection<R>(
    path: &Path,
    dataset_type: &str,
    read: impl FnOnce(&Xml, Node) -> Result<R, ReadError>,
) -> Result<R, ReadError> {
    let bytes = crate::read_file(path)?;
    let name = path.display().to_string();
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        ReadError::at_line(&name, line_of(&bytes, e.valid_up_to()), "expected an XML text file, found invalid UTF-8")
    })?;
    let options = roxmltree::ParsingOptions { allow_dtd: false, ..Default::default() };
    let doc = Document::parse_with_options(text, options)
        .map_err(|e| ReadError::at_line(&name, e.pos().row as usize, format!("invalid XML: {e}")))?;
    let folder = path.parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let xml = Xml { name, bytes: &bytes, folder };
    let root = doc.root_element();
    if !root.has_tag_name("VTKFile") {
        return Err(xml.error(root, format!("expected a <VTKFile> root element, found <{}>", root.tag_name().name())));
    }
    match root.attribute("type") {
        Some(t) if t == dataset_type => {}
        Some(t) => return Err(xml.error(root, format!("expected type=\"{dataset_type}\" on <VTKFile>, found \"{t}\""))),
        None => return Err(xml.error(root, format!("expected a type=\"{dataset_type}\" attribute on <VTKFile>"))),
    }
    let dataset = root
        .children()
        .find(|n| n.has_tag_name(dataset_type))
        .ok_or_else(|| xml.error(root, format!("expected a <{dataset_type}> element inside <VTKFile>")))?;
    read(&xml, dataset)
}

/// The pieces a file stands for: a `.pvtu`'s or `.vtm`'s, else the file itself.
fn expand(path: PathBuf, block: &str, depth: usize) -> Result<Vec<PieceFile>, ReadError> {
    if depth > MAX_DEPTH {
        return Err(ReadError::new(
            path.display().to_string(),
            None,
            format!("collections nested more than {MAX_DEPTH} deep (does a file name itself?)"),
        ));
    }
    match collection_kind(&path) {
        Some("pvtu") => read_pvtu(&path),
        Some("vtm") => read_vtm_at(&path, block, depth + 1),
        Some(_) => {
            Err(ReadError::new(path.display().to_string(), None, "a .pvd collection cannot be a piece of a step"))
        }
        None => Ok(vec![PieceFile { path, declared: None, block: block.to_string() }]),
    }
}

/// A `.pvd` collection's steps, in time order.
pub fn read_pvd(path: &Path) -> Result<Vec<CollectionStep>, ReadError> {
    with_collection(path, "Collection", |xml, collection| {
        let mut steps: Vec<CollectionStep> = Vec::new();
        for dataset in collection.children().filter(|n| n.is_element()) {
            if !dataset.has_tag_name("DataSet") {
                continue;
            }
            let time = match dataset.attribute("timestep") {
                None => None,
                Some(t) => Some(t.trim().parse::<f64>().ok().filter(|t| t.is_finite()).ok_or_else(|| {
                    xml.error(dataset, format!("expected the timestep to be a finite number, found {t:?}"))
                })?),
            };
            let file = xml.named_file(dataset, "file")?;
            let pieces = expand(file, "", 1)?;
            match steps.iter_mut().find(|s| s.time.map(f64::to_bits) == time.map(f64::to_bits)) {
                Some(step) => step.pieces.extend(pieces),
                None => steps.push(CollectionStep { time, pieces }),
            }
        }
        if steps.is_empty() {
            return Err(xml.error(collection, "the collection names no <DataSet> file"));
        }
        // Stable: steps without a time keep their place before the timed ones.
        steps.sort_by(|a, b| a.time.unwrap_or(f64::NEG_INFINITY).total_cmp(&b.time.unwrap_or(f64::NEG_INFINITY)));
        Ok(steps)
    })
}

/// A `.pvtu`'s pieces, with the arrays it declares.
pub fn read_pvtu(path: &Path) -> Result<Vec<PieceFile>, ReadError> {
    with_collection(path, "PUnstructuredGrid", |xml, grid| {
        let names = |tag: &str| -> Vec<String> {
            grid.children()
                .filter(|n| n.has_tag_name(tag))
                .flat_map(|n| n.children().filter(|a| a.has_tag_name("PDataArray")))
                .filter_map(|a| a.attribute("Name").map(str::to_string))
                .collect()
        };
        let declared =
            DeclaredArrays { collection: path.to_path_buf(), point: names("PPointData"), cell: names("PCellData") };
        let mut pieces = Vec::new();
        for piece in grid.children().filter(|n| n.has_tag_name("Piece")) {
            let source = xml.named_file(piece, "Source")?;
            if collection_kind(&source).is_some() {
                return Err(xml.error(piece, "a .pvtu piece must be a .vtu file, not another collection"));
            }
            pieces.push(PieceFile { path: source, declared: Some(declared.clone()), block: String::new() });
        }
        if pieces.is_empty() {
            return Err(xml.error(grid, "the parallel grid names no <Piece Source=...> file"));
        }
        Ok(pieces)
    })
}

/// A `.vtm`'s leaf datasets, nested blocks flattened in document order.
pub fn read_vtm(path: &Path) -> Result<Vec<PieceFile>, ReadError> {
    read_vtm_at(path, "", 1)
}

fn read_vtm_at(path: &Path, outer: &str, depth: usize) -> Result<Vec<PieceFile>, ReadError> {
    with_collection(path, "vtkMultiBlockDataSet", |xml, top| {
        let mut pieces = Vec::new();
        leaves(xml, top, outer, depth, &mut pieces)?;
        if pieces.is_empty() {
            return Err(
                xml.error(top, "the multi-block dataset names no <DataSet file=...> (all its blocks are empty)")
            );
        }
        Ok(pieces)
    })
}

fn leaves(xml: &Xml, node: Node, block: &str, depth: usize, out: &mut Vec<PieceFile>) -> Result<(), ReadError> {
    if depth > MAX_DEPTH * 4 {
        return Err(xml.error(node, "blocks nested too deep"));
    }
    for child in node.children().filter(|n| n.is_element()) {
        let label = child
            .attribute("name")
            .map(str::to_string)
            .or_else(|| child.attribute("index").map(|i| format!("{}{i}", child.tag_name().name())))
            .unwrap_or_else(|| child.tag_name().name().to_string());
        let inner = if block.is_empty() { label } else { format!("{block}/{label}") };
        match child.tag_name().name() {
            "Block" | "Piece" => leaves(xml, child, &inner, depth + 1, out)?,
            "DataSet" => {
                if child.attribute("file").is_none_or(|f| f.trim().is_empty()) {
                    continue;
                }
                let file = xml.named_file(child, "file")?;
                out.extend(expand(file, &inner, depth)?);
            }
            _ => {}
        }
    }
    Ok(())
}
