//! What every VTK XML file shares, whatever its dataset: the `<VTKFile>` header (byte order, size header
//! type, compressor), raw or base64 `<AppendedData>`, and the decoding of one `DataArray` in any of its
//! encodings. The unstructured reader ([`crate::vtu`]) and the structured one ([`crate::structured`]) both
//! read their arrays through [`XmlFile::array`], so every encoding one supports the other does too.
//!
//! Raw appended data is not XML, so it is never given to the XML parser: the document is cut at the
//! `<AppendedData>` start tag, closed by hand and parsed; the data is then read from the file's bytes
//! after the `_`. Offsets in errors are byte offsets in the file (for data) or lines (for the XML).

use crate::error::{Location, ReadError};
use crate::grid::DataArray;
use crate::numeric::{
    decode, decode_base64, fill_decoded, parse_ascii, parse_count, ByteOrder, Number, ScalarType, Values,
};
use crate::text::{line_of, show};
use crate::ReadReport;
use flate2::{Decompress, FlushDecompress, Status};
use rayon::prelude::*;
use roxmltree::{Document, Node};
use std::borrow::Cow;

/// A piece's point and cell arrays.
pub(crate) type PieceArrays = (Vec<DataArray>, Vec<DataArray>);

/// The `<PointData>` and `<CellData>` arrays of a piece of `n_points` points and `n_cells` cells.
pub(crate) fn read_point_and_cell_arrays(
    x: &XmlFile,
    piece: Node,
    n_points: u64,
    n_cells: u64,
    report: &mut ReadReport,
) -> Result<PieceArrays, ReadError> {
    let mut arrays = (Vec::new(), Vec::new());
    for (tag, n, out) in [("PointData", n_points, &mut arrays.0), ("CellData", n_cells, &mut arrays.1)] {
        let Some(section) = child(piece, tag) else { continue };
        for (k, node) in data_arrays(section).enumerate() {
            let name = node.attribute("Name").map_or_else(|| format!("{tag}{k}"), str::to_string);
            if node.attribute("type") == Some("String") {
                report.warn(format!("string array '{name}' skipped"));
                continue;
            }
            let components = x.components(node)?;
            let count = n.checked_mul(components).ok_or_else(|| x.line_error(node, "too many values"))?;
            let (values, _) = x.array(node, count)?;
            out.push(DataArray { name, components: components as usize, values });
        }
    }
    Ok(arrays)
}

/// Parses a VTK XML file's document and header and hands them to `read`, which reads its dataset (the
/// document borrows the text that `split_appended` may have had to rebuild, hence the closure).
pub(crate) fn with_document<R>(
    bytes: &[u8],
    name: &str,
    read: impl FnOnce(&XmlFile, Node) -> Result<R, ReadError>,
) -> Result<R, ReadError> {
    let (xml, data_start) = split_appended(bytes, name)?;
    let options = roxmltree::ParsingOptions { allow_dtd: false, ..Default::default() };
    let doc = Document::parse_with_options(&xml, options)
        .map_err(|e| ReadError::at_line(name, e.pos().row as usize, format!("invalid XML: {e}")))?;
    let root = doc.root_element();
    let err = |n: Node, message: String| ReadError::at_line(name, line_of(bytes, n.range().start), message);
    if !root.has_tag_name("VTKFile") {
        return Err(err(root, format!("expected a <VTKFile> root element, found <{}>", root.tag_name().name())));
    }
    let order = match root.attribute("byte_order").unwrap_or("LittleEndian") {
        "LittleEndian" => ByteOrder::Little,
        "BigEndian" => ByteOrder::Big,
        other => return Err(err(root, format!("expected byte_order LittleEndian or BigEndian, found {other:?}"))),
    };
    let header = match root.attribute("header_type").unwrap_or("UInt32") {
        "UInt32" => 4,
        "UInt64" => 8,
        other => return Err(err(root, format!("expected header_type UInt32 or UInt64, found {other:?}"))),
    };
    let compressor = match root.attribute("compressor").unwrap_or("") {
        "" => Compressor::None,
        "vtkZLibDataCompressor" => Compressor::Zlib,
        "vtkLZ4DataCompressor" => Compressor::Lz4,
        other => {
            let supported = "expected vtkZLibDataCompressor, vtkLZ4DataCompressor or none";
            return Err(err(root, format!("compressor {other:?} is not supported: {supported}")));
        }
    };
    let appended = match (data_start, child(root, "AppendedData")) {
        (Some(start), Some(node)) => match node.attribute("encoding").unwrap_or("raw") {
            "raw" => Appended::Raw { start },
            "base64" => {
                let end = bytes[start..].iter().position(|&b| b == b'<').map_or(bytes.len(), |i| start + i);
                Appended::Base64 { start, end }
            }
            other => return Err(err(node, format!("expected AppendedData encoding raw or base64, found {other:?}"))),
        },
        _ => Appended::None,
    };
    let mut appended_offsets: Vec<u64> = root
        .descendants()
        .filter(|n| n.has_tag_name("DataArray") && n.attribute("format") == Some("appended"))
        .filter_map(|n| n.attribute("offset").and_then(|o| parse_count(o.trim().as_bytes())))
        .collect();
    appended_offsets.sort_unstable();
    appended_offsets.dedup();
    let file = XmlFile { name, file: bytes, xml: &xml, order, header, compressor, appended, appended_offsets };
    read(&file, root)
}

/// The most a zlib stream can expand (deflate's limit is about 1032:1), used to refuse a size claim the
/// compressed bytes cannot possibly hold before allocating for it.
const MAX_ZLIB_RATIO: u64 = 1100;
/// The most an LZ4 block can expand: each extra byte of a match length adds 255.
const MAX_LZ4_RATIO: u64 = 256;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Compressor {
    None,
    Zlib,
    Lz4,
}

impl Compressor {
    fn name(self) -> &'static str {
        match self {
            Compressor::None => "none",
            Compressor::Zlib => "zlib",
            Compressor::Lz4 => "LZ4",
        }
    }
}

enum Appended {
    None,
    /// File offset of the first byte after the `_`.
    Raw {
        start: usize,
    },
    /// File offsets of the base64 text after the `_`.
    Base64 {
        start: usize,
        end: usize,
    },
}

pub(crate) struct XmlFile<'a> {
    pub(crate) name: &'a str,
    pub(crate) file: &'a [u8],
    xml: &'a str,
    order: ByteOrder,
    header: usize,
    compressor: Compressor,
    appended: Appended,
    /// Sorted offsets of all appended arrays, to find where a base64 array ends.
    appended_offsets: Vec<u64>,
}

fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack.windows(needle.len()).position(|w| w == needle)
}

/// Splits the file into the XML to parse and where the appended data lies.
fn split_appended<'a>(bytes: &'a [u8], name: &str) -> Result<(Cow<'a, str>, Option<usize>), ReadError> {
    let utf8 = |b: &'a [u8]| {
        std::str::from_utf8(b).map_err(|e| {
            ReadError::at_byte(
                name,
                e.valid_up_to() as u64,
                "expected UTF-8 XML text, found a byte that is not (raw binary outside <AppendedData>?)",
            )
        })
    };
    let Some(tag) = find(bytes, b"<AppendedData") else {
        return Ok((Cow::Borrowed(utf8(bytes)?), None));
    };
    let Some(gt) = bytes[tag..].iter().position(|&b| b == b'>').map(|i| tag + i) else {
        return Err(ReadError::at_byte(
            name,
            tag as u64,
            "expected `>` to close the <AppendedData> tag, found the end of the file",
        ));
    };
    let head = utf8(&bytes[..=gt])?;
    if bytes[gt - 1] == b'/' {
        return Ok((Cow::Owned(format!("{head}</VTKFile>")), None));
    }
    let mut i = gt + 1;
    while i < bytes.len() && bytes[i].is_ascii_whitespace() {
        i += 1;
    }
    if bytes.get(i) != Some(&b'_') {
        let found = bytes.get(i).map_or("the end of the file".to_string(), |b| show(&[*b]));
        return Err(ReadError::at_byte(
            name,
            i as u64,
            format!("expected `_` to start the appended data, found {found}"),
        ));
    }
    Ok((Cow::Owned(format!("{head}</AppendedData></VTKFile>")), Some(i + 1)))
}

pub(crate) fn child<'a, 'i>(node: Node<'a, 'i>, tag: &str) -> Option<Node<'a, 'i>> {
    node.children().find(|n| n.has_tag_name(tag))
}

pub(crate) fn data_arrays<'a, 'i>(node: Node<'a, 'i>) -> impl Iterator<Item = Node<'a, 'i>> {
    node.children().filter(|n| n.has_tag_name("DataArray"))
}

impl<'a> XmlFile<'a> {
    /// The line a node starts on.
    pub(crate) fn location_of(&self, node: Node) -> Location {
        Location::Line(line_of(self.file, node.range().start))
    }

    pub(crate) fn line_error(&self, node: Node, message: impl Into<String>) -> ReadError {
        ReadError::at_line(self.name, line_of(self.file, node.range().start), message)
    }

    pub(crate) fn count_attribute(&self, node: Node, attribute: &str) -> Result<u64, ReadError> {
        let value = node.attribute(attribute).ok_or_else(|| {
            self.line_error(node, format!("expected a {attribute} attribute on <{}>", node.tag_name().name()))
        })?;
        parse_count(value.trim().as_bytes()).ok_or_else(|| {
            self.line_error(node, format!("expected {attribute} to be a count, found {}", show(value.as_bytes())))
        })
    }

    pub(crate) fn components(&self, node: Node) -> Result<u64, ReadError> {
        if node.attribute("NumberOfComponents").is_none() {
            return Ok(1);
        }
        match self.count_attribute(node, "NumberOfComponents")? {
            0 => Err(self.line_error(node, "expected NumberOfComponents of at least 1, found 0")),
            n => Ok(n),
        }
    }

    /// Reads one piece's points and cells into `grid` and returns its point and cell arrays.
    /// Decodes a DataArray that must hold `count` values; also returns where its data is, for errors.
    pub(crate) fn array(&self, node: Node, count: u64) -> Result<(Vec<f64>, Location), ReadError> {
        self.array_of(node, Some(count))
    }

    /// Decodes a DataArray whose length nothing else gives (a polyhedron face stream): as many values as
    /// its text holds, or as its size or compression header says (checked against the bytes, as always).
    pub(crate) fn array_any(&self, node: Node) -> Result<(Vec<f64>, Location), ReadError> {
        self.array_of(node, None)
    }

    fn array_of(&self, node: Node, count: Option<u64>) -> Result<(Vec<f64>, Location), ReadError> {
        let (values, at) = self.values_of(node, count)?;
        Ok((values.into_f64(), at))
    }

    /// As [`Self::array`], leaving binary data as its bytes (borrowed from the file where they lie
    /// uncompressed in it) for the caller to convert in one pass into what it needs.
    pub(crate) fn values(&self, node: Node, count: u64) -> Result<(Values<'a>, Location), ReadError> {
        self.values_of(node, Some(count))
    }

    fn values_of(&self, node: Node, count: Option<u64>) -> Result<(Values<'a>, Location), ReadError> {
        match self.lazy_values_of(node, count, false)? {
            (LazyValues::Ready(values), at) => Ok((values, at)),
            // Only a lazy read leaves blocks compressed.
            (LazyValues::Compressed(_), _) => unreachable!("blocks left compressed by an eager read"),
        }
    }

    /// As [`Self::values`], leaving raw appended zlib or LZ4 blocks compressed (once checked) for
    /// [`LazyValues::map_parallel`] to inflate and convert together, block by block, without the array's
    /// bytes in between.
    pub(crate) fn lazy_values(&self, node: Node, count: u64) -> Result<(LazyValues<'a>, Location), ReadError> {
        self.lazy_values_of(node, Some(count), true)
    }

    fn lazy_values_of(
        &self,
        node: Node,
        count: Option<u64>,
        lazy: bool,
    ) -> Result<(LazyValues<'a>, Location), ReadError> {
        let label = match (node.attribute("Name"), node.parent_element()) {
            (Some(name), _) => format!("DataArray '{name}'"),
            (None, Some(parent)) => format!("the DataArray in <{}>", parent.tag_name().name()),
            (None, None) => "DataArray".to_string(),
        };
        let type_name =
            node.attribute("type").ok_or_else(|| self.line_error(node, format!("{label} has no type attribute")))?;
        let ty = ScalarType::from_vtk_xml(type_name).ok_or_else(|| {
            self.line_error(
                node,
                format!("{label}: expected a type Int8 .. UInt64, Float32 or Float64, found {type_name:?}"),
            )
        })?;
        let expected = match count {
            Some(count) => Some(
                count
                    .checked_mul(ty.size() as u64)
                    .filter(|&b| usize::try_from(b).is_ok())
                    .ok_or_else(|| self.line_error(node, format!("{label}: {count} values is too many")))?,
            ),
            None => None,
        };
        let text = || {
            let children: Vec<_> = node.children().filter(|n| n.is_text()).map(|n| n.range()).collect();
            let start = children.first().map_or(node.range().start, |r| r.start);
            (children, start)
        };
        let (raw, at): (Cow<'a, [u8]>, usize) = match node.attribute("format") {
            Some("ascii") => {
                let (children, start) = text();
                return Ok((
                    LazyValues::Ready(Values::Parsed(self.ascii(node, &label, &children, count, ty)?)),
                    Location::Line(line_of(self.file, start)),
                ));
            }
            Some("binary") => {
                let (children, start) = text();
                let encoded: Vec<u8> =
                    children.iter().flat_map(|r| self.xml.as_bytes()[r.clone()].iter().copied()).collect();
                let decoded = decode_base64(&encoded)
                    .map_err(|e| ReadError::at_byte(self.name, start as u64, format!("{label}: {e}")))?;
                (Cow::Owned(self.unpack(&decoded, expected, &label, start)?.into_owned()), start)
            }
            Some("appended") => {
                let offset =
                    node.attribute("offset").and_then(|o| parse_count(o.trim().as_bytes())).ok_or_else(|| {
                        self.line_error(node, format!("{label}: expected an offset attribute with a count"))
                    })?;
                match self.appended {
                    Appended::None => {
                        return Err(
                            self.line_error(node, format!("{label} is appended, but the file has no <AppendedData>"))
                        )
                    }
                    Appended::Raw { start } => {
                        let at = (start as u64).saturating_add(offset);
                        if at > self.file.len() as u64 {
                            return Err(
                                self.line_error(node, format!("{label}: offset {offset} is past the end of the file"))
                            );
                        }
                        let at = at as usize;
                        let data = &self.file[at..];
                        if !lazy {
                            (self.unpack(data, expected, &label, at)?, at)
                        } else {
                            match self.unpack_lazily(data, expected, &label, at)? {
                                Unpacked::Bytes(bytes) => (bytes, at),
                                Unpacked::Blocks(spans) => match even_block_size(&spans, ty) {
                                    Some(block_size) => {
                                        let (codec, order, file) = (self.compressor, self.order, self.name);
                                        let blocks =
                                            Compressed { data, spans, block_size, codec, ty, order, file, label, at };
                                        return Ok((LazyValues::Compressed(blocks), Location::Byte(at as u64)));
                                    }
                                    // Blocks of uneven sizes are inflated whole, as by an eager read.
                                    None => (self.unpack(data, expected, &label, at)?, at),
                                },
                            }
                        }
                    }
                    Appended::Base64 { start, end } => {
                        let at = (start as u64).saturating_add(offset);
                        if at > end as u64 {
                            return Err(self.line_error(
                                node,
                                format!("{label}: offset {offset} is past the end of the appended data"),
                            ));
                        }
                        let next = self
                            .appended_offsets
                            .iter()
                            .find(|&&o| o > offset)
                            .map_or(end as u64, |&o| (start as u64 + o).min(end as u64));
                        let decoded = decode_base64(&self.file[at as usize..next as usize])
                            .map_err(|e| ReadError::at_byte(self.name, at, format!("{label}: {e}")))?;
                        (Cow::Owned(self.unpack(&decoded, expected, &label, at as usize)?.into_owned()), at as usize)
                    }
                }
            }
            other => {
                return Err(self
                    .line_error(node, format!("{label}: expected format ascii, binary or appended, found {other:?}")))
            }
        };
        if raw.len() % ty.size() != 0 {
            let message =
                format!("{label}: {} bytes of data is not a whole number of {} values", raw.len(), ty.vtk_name());
            return Err(ReadError::at_byte(self.name, at as u64, message));
        }
        Ok((LazyValues::Ready(Values::Binary { bytes: raw, ty, order: self.order }), Location::Byte(at as u64)))
    }

    fn ascii(
        &self,
        node: Node,
        label: &str,
        children: &[std::ops::Range<usize>],
        count: Option<u64>,
        ty: ScalarType,
    ) -> Result<Vec<f64>, ReadError> {
        let xml = self.xml.as_bytes();
        let total: usize = children.iter().map(|r| r.len()).sum();
        let mut values = Vec::with_capacity((count.unwrap_or(u64::MAX) as usize).min(total / 2 + 1));
        for range in children {
            let mut i = range.start;
            while i < range.end {
                if xml[i].is_ascii_whitespace() {
                    i += 1;
                    continue;
                }
                let start = i;
                while i < range.end && !xml[i].is_ascii_whitespace() {
                    i += 1;
                }
                let token = &xml[start..i];
                let at = || line_of(self.file, start);
                if let Some(count) = count.filter(|&c| values.len() as u64 == c) {
                    return Err(ReadError::at_line(
                        self.name,
                        at(),
                        format!("{label}: expected {count} values, found more"),
                    ));
                }
                let value = parse_ascii(token, ty).ok_or_else(|| {
                    ReadError::at_line(
                        self.name,
                        at(),
                        format!("{label}: expected a {} value, found {}", ty.vtk_name(), show(token)),
                    )
                })?;
                values.push(value);
            }
        }
        if let Some(count) = count.filter(|&c| (values.len() as u64) < c) {
            return Err(self.line_error(node, format!("{label}: expected {count} values, found {}", values.len())));
        }
        Ok(values)
    }

    fn header_word(&self, data: &[u8], i: usize) -> Option<u64> {
        let bytes = data.get(i * self.header..(i + 1) * self.header)?;
        let ty = if self.header == 4 { ScalarType::U32 } else { ScalarType::U64 };
        Some(decode(bytes, ty, self.order)[0] as u64)
    }

    /// The `expected` bytes of an array's data from its binary form (size header, then the data or its
    /// zlib blocks). `at` is the file offset of the data, for errors.
    /// `expected` is `None` when the array's length is whatever its header says.
    fn unpack<'d>(
        &self,
        data: &'d [u8],
        expected: Option<u64>,
        label: &str,
        at: usize,
    ) -> Result<Cow<'d, [u8]>, ReadError> {
        match self.unpack_lazily(data, expected, label, at)? {
            Unpacked::Bytes(bytes) => Ok(bytes),
            Unpacked::Blocks(spans) => {
                // Every block's size was checked against what its compressed bytes can give, so this is
                // bounded by the file's size.
                let mut out = vec![0u8; spans.iter().map(|s| s.2 as usize).sum()];
                inflate_blocks(&spans, data, &mut out, self.compressor, self.name)
                    .map_err(|e| in_file(e, label, at))?;
                Ok(Cow::Owned(out))
            }
        }
    }

    /// As [`Self::unpack`], leaving compressed data as its checked blocks (start, end and inflated size
    /// in `data`).
    fn unpack_lazily<'d>(
        &self,
        data: &'d [u8],
        expected: Option<u64>,
        label: &str,
        at: usize,
    ) -> Result<Unpacked<'d>, ReadError> {
        let err = |message: String| ReadError::at_byte(self.name, at as u64, format!("{label}: {message}"));
        let h = self.header;
        if self.compressor == Compressor::None {
            let size = self
                .header_word(data, 0)
                .ok_or_else(|| err(format!("expected a {h}-byte size header, found {} bytes", data.len())))?;
            if let Some(expected) = expected.filter(|&e| e != size) {
                return Err(err(format!("expected {expected} bytes of data, the header says {size}")));
            }
            let body = &data[h..];
            if (body.len() as u64) < size {
                return Err(err(format!("expected {size} bytes of data, found only {}", body.len())));
            }
            return Ok(Unpacked::Bytes(Cow::Borrowed(&body[..size as usize])));
        }
        let word =
            |i: usize| self.header_word(data, i).ok_or_else(|| err("the compression header is truncated".into()));
        let (blocks, block_size, last_size) = (word(0)?, word(1)?, word(2)?);
        if blocks > (data.len() / h) as u64 {
            return Err(err(format!(
                "the compression header claims {blocks} blocks, more than the {} bytes left could describe",
                data.len()
            )));
        }
        let blocks = blocks as usize;
        let header_len = (3 + blocks) * h;
        if data.len() < header_len {
            return Err(err(format!(
                "the compression header of {blocks} blocks needs {header_len} bytes, found {}",
                data.len()
            )));
        }
        let last = if last_size == 0 { block_size } else { last_size };
        let total = match blocks {
            0 => Some(0),
            n => block_size.checked_mul(n as u64 - 1).and_then(|t| t.checked_add(last)),
        };
        if total.is_none() || expected.is_some_and(|e| total != Some(e)) {
            let expected = expected.map_or("a size that fits".to_string(), |e| e.to_string());
            return Err(err(format!(
                "expected {expected} bytes of data, the compression header says {blocks} blocks of {block_size} (last {last})"
            )));
        }
        // Check every block's claims before allocating anything for the whole array: the blocks must lie
        // in the data, and none may claim more than its codec can expand its bytes to.
        let (ratio, codec) = match self.compressor {
            Compressor::Lz4 => (MAX_LZ4_RATIO, self.compressor.name()),
            _ => (MAX_ZLIB_RATIO, self.compressor.name()),
        };
        let mut spans = Vec::with_capacity(blocks);
        let mut position = header_len;
        for b in 0..blocks {
            let compressed = word(3 + b)?;
            let size = if b + 1 == blocks { last } else { block_size };
            let end =
                (position as u64).checked_add(compressed).filter(|&e| e <= data.len() as u64).ok_or_else(|| {
                    err(format!(
                        "block {b} claims {compressed} compressed bytes, but only {} remain",
                        data.len() - position
                    ))
                })? as usize;
            if size > compressed.saturating_mul(ratio).saturating_add(64) {
                return Err(err(format!(
                    "block {b} claims {size} bytes from {compressed} compressed bytes, more than {codec} can expand to"
                )));
            }
            spans.push((position, end, size));
            position = end;
        }
        Ok(Unpacked::Blocks(spans))
    }
}

/// An array's values from [`XmlFile::lazy_values`]: decoded or in their binary bytes, or still in
/// their compressed blocks.
pub(crate) enum LazyValues<'a> {
    Ready(Values<'a>),
    Compressed(Compressed<'a>),
}

/// Why [`LazyValues::map_parallel`] failed: the index of the first value the conversion refused, or
/// a block that would not inflate.
pub(crate) enum MapError {
    At(usize),
    Read(ReadError),
}

impl MapError {
    /// The error, with `refused` saying what is wrong with the value at an index.
    pub(crate) fn or_value(self, refused: impl FnOnce(usize) -> ReadError) -> ReadError {
        match self {
            MapError::At(i) => refused(i),
            MapError::Read(e) => e,
        }
    }
}

/// An array's compressed blocks, checked against the data and of even size (every block but the last
/// holds `block_size` bytes, a whole number of values; the last no more), so that block `b` holds
/// values `b * block_size / size ..`.
pub(crate) struct Compressed<'a> {
    data: &'a [u8],
    spans: Vec<(usize, usize, u64)>,
    block_size: usize,
    codec: Compressor,
    ty: ScalarType,
    order: ByteOrder,
    /// For errors: the file, the array and the file offset of `data`.
    file: &'a str,
    label: String,
    at: usize,
}

/// The size of every block of `spans` but the last, if the blocks can be read as [`Compressed`] ones
/// with values of `ty`.
fn even_block_size(spans: &[(usize, usize, u64)], ty: ScalarType) -> Option<usize> {
    let (last, before) = spans.split_last()?;
    let block_size = spans[0].2 as usize;
    let last = last.2 as usize;
    let even = block_size > 0
        && block_size.is_multiple_of(ty.size())
        && last.is_multiple_of(ty.size())
        && last <= block_size
        && before.iter().all(|s| s.2 as usize == block_size);
    even.then_some(block_size)
}

impl LazyValues<'_> {
    /// As [`Values::map_parallel`]; compressed blocks are inflated and converted together, on all cores,
    /// each block's values straight into their place, batch after batch (the read's cancel flag is looked
    /// at between batches). The first failing block (a corrupt one, or one with a value the conversion
    /// refuses) is reported.
    pub(crate) fn map_parallel<T: Copy + Default + Send>(
        &self,
        convert: impl Fn(Number) -> Option<T> + Sync,
    ) -> Result<Vec<T>, MapError> {
        self.map_parallel_indexed(|_, n| convert(n))
    }

    /// Whether `accept(i, value)` holds for every value, looked at on all cores without holding the values
    /// (a compressed array's blocks are inflated batch after batch, as [`Self::map_parallel`] does):
    /// `Err(MapError::At(i))` names the first value it refuses.
    pub(crate) fn check_parallel(&self, accept: impl Fn(usize, Number) -> bool + Sync) -> Result<(), MapError> {
        // `()` takes no memory, so the "output" costs nothing.
        self.map_parallel_indexed(|i, n| accept(i, n).then_some(())).map(drop)
    }

    /// As [`Self::map_parallel`], `convert` given each value's index too.
    pub(crate) fn map_parallel_indexed<T: Copy + Default + Send>(
        &self,
        convert: impl Fn(usize, Number) -> Option<T> + Sync,
    ) -> Result<Vec<T>, MapError> {
        let c = match self {
            LazyValues::Ready(values) => return values.map_parallel_indexed(convert).map_err(MapError::At),
            LazyValues::Compressed(c) => c,
        };
        let size = c.ty.size();
        let per_block = c.block_size / size;
        let n: usize = c.spans.iter().map(|s| s.2 as usize / size).sum();
        let mut out = tetray::memory::zeroed_for_filling::<T>(n);
        let batches = out.chunks_mut(per_block * BLOCKS_PER_BATCH).zip(c.spans.chunks(BLOCKS_PER_BATCH));
        for (batch, (values, spans)) in batches.enumerate() {
            let first = batch * BLOCKS_PER_BATCH;
            let failed = values
                .par_chunks_mut(per_block)
                .zip(spans)
                .enumerate()
                .map_init(
                    || vec![0u8; c.block_size],
                    |scratch, (k, (dst, &(start, end, bytes)))| {
                        let (b, bytes) = (first + k, &mut scratch[..bytes as usize]);
                        if let Err(e) = inflate_block(&c.data[start..end], bytes, c.codec) {
                            return Some((b, MapError::Read(block_error(e, b, start, bytes.len(), c))));
                        }
                        fill_decoded(bytes, c.ty, c.order, (first + k) * per_block, dst, &convert)
                            .err()
                            .map(|i| (b, MapError::At(b * per_block + i)))
                    },
                )
                .flatten()
                .min_by_key(|(b, _)| *b);
            if let Some((_, e)) = failed {
                return Err(e);
            }
            crate::cancel::check(c.file).map_err(MapError::Read)?;
        }
        Ok(out)
    }

    /// Value `i` as an `f64` (for messages), or NaN past the end or in a block that does not inflate.
    pub(crate) fn get(&self, i: usize) -> f64 {
        let c = match self {
            LazyValues::Ready(values) => return values.get(i),
            LazyValues::Compressed(c) => c,
        };
        let size = c.ty.size();
        let (b, k) = (i / (c.block_size / size), i % (c.block_size / size));
        let Some(&(start, end, bytes)) = c.spans.get(b) else { return f64::NAN };
        let mut block = vec![0u8; bytes as usize];
        match inflate_block(&c.data[start..end], &mut block, c.codec) {
            Ok(()) => crate::numeric::value_at(&block, k * size, c.ty, c.order).unwrap_or(f64::NAN),
            Err(_) => f64::NAN,
        }
    }
}

/// The error of block `b` (at `start` in the data, `size` bytes inflated) of a compressed array.
fn block_error(e: BlockError, b: usize, start: usize, size: usize, c: &Compressed) -> ReadError {
    let message = match e {
        BlockError::Corrupt(e) => format!("corrupt {} data in block {b}: {e}", c.codec.name()),
        BlockError::Size(found) => format!("block {b} expands to {found}, expected {size} bytes"),
    };
    in_file(ReadError::at_byte(c.file, start as u64, message), &c.label, c.at)
}

/// An array's data after its size or compression header.
enum Unpacked<'d> {
    Bytes(Cow<'d, [u8]>),
    /// Compressed blocks: start and end in the data, inflated size; checked against the data.
    Blocks(Vec<(usize, usize, u64)>),
}

/// A block error placed in an array's data (`label`, at file offset `at`), placed in the file.
fn in_file(mut e: ReadError, label: &str, at: usize) -> ReadError {
    if let Some(Location::Byte(b)) = &mut e.location {
        *b += at as u64;
    }
    if !e.cancelled {
        e.message = format!("{label}: {}", e.message);
    }
    e
}

/// Blocks inflated by one parallel batch: enough work to share out, small enough that a cancelled read
/// stops soon (VTK's blocks are 32 KiB, so a batch is 8 MiB of output).
const BLOCKS_PER_BATCH: usize = 256;

/// Inflates the compressed blocks `spans` (start and end in `data`, inflated size; checked against
/// `data` by the caller) into `out`, which has exactly their total size, block `b` right after block
/// `b - 1`. The blocks are independent streams, so they are inflated in parallel, each straight into its
/// place. An error is the first bad block's, as `(block, message)`. The read's cancel flag (which lives on
/// this thread, not the pool's) is looked at between batches.
fn inflate_blocks(
    spans: &[(usize, usize, u64)],
    data: &[u8],
    out: &mut [u8],
    codec: Compressor,
    file: &str,
) -> Result<(), ReadError> {
    let mut destinations = Vec::with_capacity(spans.len());
    let mut rest = out;
    for &(_, _, size) in spans {
        let (block, after) = rest.split_at_mut(size as usize);
        destinations.push(block);
        rest = after;
    }
    for (batch, (destinations, spans)) in
        destinations.chunks_mut(BLOCKS_PER_BATCH).zip(spans.chunks(BLOCKS_PER_BATCH)).enumerate()
    {
        let first = batch * BLOCKS_PER_BATCH;
        let failed = destinations
            .par_iter_mut()
            .zip(spans)
            .enumerate()
            .filter_map(|(k, (dst, &(start, end, _)))| {
                inflate_block(&data[start..end], dst, codec).err().map(|e| (first + k, start, e))
            })
            .min_by_key(|&(b, ..)| b);
        if let Some((b, start, e)) = failed {
            let message = match e {
                BlockError::Corrupt(e) => format!("corrupt {} data in block {b}: {e}", codec.name()),
                BlockError::Size(found) => {
                    format!("block {b} expands to {found}, expected {} bytes", spans[b - first].2)
                }
            };
            return Err(ReadError::at_byte(file, start as u64, message));
        }
        crate::cancel::check(file)?;
    }
    Ok(())
}

/// What is wrong with a compressed block.
enum BlockError {
    /// The codec's own complaint.
    Corrupt(String),
    /// How much it expands to instead ("40 bytes", "more than 60 bytes").
    Size(String),
}

/// Inflates one block into `dst`, which it must fill exactly.
fn inflate_block(block: &[u8], dst: &mut [u8], codec: Compressor) -> Result<(), BlockError> {
    let size = dst.len();
    let produced = match codec {
        Compressor::Lz4 => {
            lz4_flex::block::decompress_into(block, dst).map_err(|e| BlockError::Corrupt(e.to_string()))?
        }
        _ => {
            let mut stream = Decompress::new(true);
            let status = stream
                .decompress(block, dst, FlushDecompress::Finish)
                .map_err(|e| BlockError::Corrupt(e.to_string()))?;
            let produced = stream.total_out() as usize;
            match status {
                Status::StreamEnd => produced,
                // The output is full and the stream goes on.
                _ if produced == size => return Err(BlockError::Size(format!("more than {size} bytes"))),
                _ => {
                    let message = format!("the stream is cut off after {produced} bytes");
                    return Err(BlockError::Corrupt(message));
                }
            }
        }
    };
    if produced != size {
        return Err(BlockError::Size(format!("{produced} bytes")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Read, Write};

    /// `data` cut into blocks of `block` bytes (the last one shorter), each compressed on its own: the
    /// compressed stream and the spans `inflate_blocks` takes.
    fn compress(data: &[u8], block: usize, codec: Compressor) -> (Vec<u8>, Vec<(usize, usize, u64)>) {
        let (mut stream, mut spans) = (Vec::new(), Vec::new());
        for chunk in data.chunks(block) {
            let compressed = match codec {
                Compressor::Lz4 => lz4_flex::block::compress(chunk),
                _ => {
                    let mut encoder = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::new(5));
                    encoder.write_all(chunk).unwrap();
                    encoder.finish().unwrap()
                }
            };
            spans.push((stream.len(), stream.len() + compressed.len(), chunk.len() as u64));
            stream.extend(compressed);
        }
        (stream, spans)
    }

    /// Bytes that compress like a field does, not like zeros: a slowly varying sequence of floats.
    fn sample(n: usize) -> Vec<u8> {
        (0..n / 4).flat_map(|i| ((i as f32 * 0.001).sin() * 100.0).round().to_le_bytes()).chain([7u8; 3]).collect()
    }

    #[test]
    fn blocks_inflated_in_parallel_equal_the_serial_inflation() {
        // More blocks than a batch, and a last block that is shorter than the others.
        let data = sample(3 * BLOCKS_PER_BATCH * 64 + 16);
        for codec in [Compressor::Zlib, Compressor::Lz4] {
            let (stream, spans) = compress(&data, 64, codec);
            assert!(spans.len() > 2 * BLOCKS_PER_BATCH && spans.last().unwrap().2 < 64, "{}", spans.len());
            let mut serial = Vec::new();
            for &(start, end, size) in &spans {
                let block = &stream[start..end];
                match codec {
                    Compressor::Lz4 => serial.extend(lz4_flex::block::decompress(block, size as usize).unwrap()),
                    _ => {
                        flate2::read::ZlibDecoder::new(block).read_to_end(&mut serial).unwrap();
                    }
                }
            }
            let mut parallel = vec![0u8; data.len()];
            inflate_blocks(&spans, &stream, &mut parallel, codec, "t.vtu").unwrap();
            assert_eq!(serial, data, "{codec:?}");
            assert_eq!(parallel, data, "{codec:?}");
        }
    }

    #[test]
    fn a_block_whose_size_lies_is_an_error_at_its_offset() {
        let data = sample(20 * 64 + 10);
        for codec in [Compressor::Zlib, Compressor::Lz4] {
            let (stream, spans) = compress(&data, 64, codec);
            let inflate = |spans: &[(usize, usize, u64)]| {
                let mut out = vec![0u8; spans.iter().map(|s| s.2 as usize).sum()];
                inflate_blocks(spans, &stream, &mut out, codec, "t.vtu").unwrap_err()
            };
            // Block 5 claims a byte less than it holds, block 9 a byte more: block 5 is named, at its start.
            let mut lying = spans.clone();
            lying[5].2 -= 1;
            lying[9].2 += 1;
            let e = inflate(&lying);
            assert_eq!(e.location, Some(Location::Byte(spans[5].0 as u64)), "{codec:?}: {e}");
            assert!(e.message.starts_with("block 5 expands to") || e.message.contains("in block 5"), "{codec:?}: {e}");
            lying[5].2 += 1;
            let e = inflate(&lying);
            assert_eq!(e.location, Some(Location::Byte(spans[9].0 as u64)), "{codec:?}: {e}");
            // The last, short block claims a full block's size.
            let mut lying = spans.clone();
            lying.last_mut().unwrap().2 = 64;
            let e = inflate(&lying);
            assert_eq!(e.location, Some(Location::Byte(spans[20].0 as u64)), "{codec:?}: {e}");
            // A corrupt block among good ones.
            let mut corrupt = stream.clone();
            corrupt[spans[3].0 + 2..spans[3].1].fill(0xFF);
            let mut out = vec![0u8; data.len()];
            let e = inflate_blocks(&spans, &corrupt, &mut out, codec, "t.vtu").unwrap_err();
            assert_eq!(e.location, Some(Location::Byte(spans[3].0 as u64)), "{codec:?}: {e}");
        }
        // zlib says which way the size is wrong.
        let (stream, mut spans) = compress(&data, 64, Compressor::Zlib);
        spans[2].2 = 63;
        let mut out = vec![0u8; spans.iter().map(|s| s.2 as usize).sum()];
        let e = inflate_blocks(&spans, &stream, &mut out, Compressor::Zlib, "t.vtu").unwrap_err();
        assert_eq!(e.message, "block 2 expands to more than 63 bytes, expected 63 bytes");
        spans[2].2 = 65;
        let mut out = vec![0u8; spans.iter().map(|s| s.2 as usize).sum()];
        let e = inflate_blocks(&spans, &stream, &mut out, Compressor::Zlib, "t.vtu").unwrap_err();
        assert_eq!(e.message, "block 2 expands to 64 bytes, expected 65 bytes");
    }

    #[test]
    fn a_cancelled_read_stops_between_batches() {
        let data = sample(2 * BLOCKS_PER_BATCH * 64);
        let (stream, spans) = compress(&data, 64, Compressor::Zlib);
        let mut out = vec![0u8; data.len()];
        let flag = std::sync::atomic::AtomicBool::new(true);
        let e = crate::cancel::with_flag(&flag, || inflate_blocks(&spans, &stream, &mut out, Compressor::Zlib, "t"))
            .unwrap_err();
        assert!(e.cancelled, "{e}");
        // The first batch was inflated, the second was not.
        assert_eq!(out[..BLOCKS_PER_BATCH * 64], data[..BLOCKS_PER_BATCH * 64]);
        assert!(out[BLOCKS_PER_BATCH * 64..].iter().all(|&b| b == 0));
    }

    #[test]
    fn compressed_values_convert_block_by_block_as_the_inflated_bytes_do() {
        // Int64 values 0, 1, 2, ... in blocks of 64 values, the last one partial.
        let values: Vec<u8> =
            (0..(3 * BLOCKS_PER_BATCH * 64 + 10) as i64).flat_map(|v| (v % 5000).to_le_bytes()).collect();
        let (stream, spans) = compress(&values, 512, Compressor::Zlib);
        assert_eq!(even_block_size(&spans, ScalarType::I64), Some(512));
        assert_eq!(even_block_size(&spans, ScalarType::F32), Some(512));
        fn lazy<'d>(data: &'d [u8], spans: &[(usize, usize, u64)]) -> LazyValues<'d> {
            let (ty, codec, order) = (ScalarType::I64, Compressor::Zlib, ByteOrder::Little);
            let (spans, label) = (spans.to_vec(), "DataArray 'c'".to_string());
            let c = Compressed { data, spans, block_size: 512, codec, ty, order, file: "t.vtu", label, at: 100 };
            LazyValues::Compressed(c)
        }
        let convert = |v: Number| v.whole_below(5000).map(|i| i as u32);
        let ready = Values::Binary { bytes: values.clone().into(), ty: ScalarType::I64, order: ByteOrder::Little };
        let expected = ready.map_parallel(convert).unwrap();
        let compressed = lazy(&stream, &spans);
        assert_eq!(compressed.map_parallel(convert).ok(), Some(expected));
        assert_eq!(compressed.get(64 * 500 + 7), ((64 * 500 + 7) % 5000) as f64);
        // A value the conversion refuses is named by its index in the array.
        let strict = |v: Number| v.whole_below(4000).map(|i| i as u32);
        let Err(MapError::At(i)) = compressed.map_parallel(strict) else { panic!("expected a refused value") };
        assert_eq!(i, 4000);
        // A corrupt block is named, with its offset in the file.
        let mut corrupt = stream.clone();
        corrupt[spans[400].0 + 2..spans[400].1].fill(0xFF);
        let Err(MapError::Read(e)) = lazy(&corrupt, &spans).map_parallel(convert) else {
            panic!("expected a corrupt block")
        };
        assert_eq!(e.location, Some(Location::Byte(100 + spans[400].0 as u64)), "{e}");
        assert!(e.message.starts_with("DataArray 'c': corrupt zlib data in block 400"), "{e}");
        assert!(lazy(&corrupt, &spans).get(400 * 64).is_nan());
        // Blocks of other sizes are not read this way.
        let mut uneven = spans.clone();
        uneven[3].2 = 256;
        assert_eq!(even_block_size(&uneven, ScalarType::I64), None);
        let (_, odd) = compress(&values, 500, Compressor::Zlib);
        assert_eq!(even_block_size(&odd, ScalarType::I64), None);
        assert_eq!(even_block_size(&[], ScalarType::I64), None);
    }
}
