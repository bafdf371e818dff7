//! Simulation output as it comes: a [`Series`] of steps, each one mesh made of one or more pieces.
//!
//! [`Series::open`] takes a spec and lists its steps without reading a mesh (except a Gmsh file, whose
//! steps are only known once it is parsed, and a PLOT3D grid, read for its zones' header):
//!
//! | spec | steps | pieces of a step |
//! |---|---|---|
//! | `.pvd` collection | its timesteps, in time order | the datasets of that timestep (a `.pvtu` or `.vtm` among them expanded) |
//! | `.pvtu` parallel grid | one | its `<Piece>` files |
//! | `.vtm` multi-block | one | its leaf datasets, nested blocks flattened |
//! | glob `run_*.vtu`, printf `flow.%04d.vtk` | the matching files, by number (`a_2` before `a_10`); times are the numbers | one (or a collection's) |
//! | PLOT3D grid with a Q pattern (`q_file`: `flow_*.q`) | the Q files, by number | the grid's zones |
//! | Gmsh `.msh` with views at several time steps | every time step (integer tag), with its time (real tag) | one |
//! | any other mesh file | one | one |
//!
//! [`Series::read_step`] reads one step: its pieces merged by [`crate::pieces`] into one mesh (welded
//! where they share points), or only piece K with [`SeriesOptions::piece`]. A step of one file is read
//! exactly as [`crate::read_with_report`] reads that file, so that a step renders as the file alone does.
//!
//! Steps often share their geometry (a field that moves on a fixed mesh): [`same_geometry`] tells it
//! (bit-equal points and identical tetrahedra), so that a caller can keep what it built for the previous
//! step (the engine's Prep I) and take only the new fields; [`GeometryKey`] does the same from a hash, for
//! a caller that no longer holds the earlier mesh.

use crate::collections::{self, DeclaredArrays, PieceFile};
use crate::error::ReadError;
use crate::pieces::{merge, Piece};
use crate::{pattern, Format, ReadOptions, ReadReport};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use tetray::Mesh;

/// What a spec alone does not say.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SeriesOptions {
    /// Read only this piece (0-based) of each step: a `.pvtu` piece, a `.vtm` leaf block, a `.pvd` part,
    /// a PLOT3D zone.
    pub piece: Option<usize>,
    /// The PLOT3D solution of a PLOT3D grid: one Q file, or a glob or printf pattern of Q files (one step
    /// each).
    pub q_file: Option<PathBuf>,
}

/// What kind of spec a series was opened from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeriesKind {
    /// A `.pvd` collection.
    Collection,
    /// A `.pvtu` parallel unstructured grid.
    ParallelGrid,
    /// A `.vtm` multi-block dataset.
    MultiBlock,
    /// Numbered files matched by a glob or printf pattern.
    Numbered,
    /// A PLOT3D grid with one or more Q files.
    Plot3d,
    /// A Gmsh file with views at one or more time steps.
    Msh,
    /// One mesh file.
    Single,
}

impl SeriesKind {
    /// The kind's name for people.
    pub fn name(self) -> &'static str {
        match self {
            SeriesKind::Collection => "VTK collection (.pvd)",
            SeriesKind::ParallelGrid => "VTK parallel unstructured grid (.pvtu)",
            SeriesKind::MultiBlock => "VTK multi-block dataset (.vtm)",
            SeriesKind::Numbered => "numbered files",
            SeriesKind::Plot3d => "PLOT3D grid and solutions",
            SeriesKind::Msh => "Gmsh views",
            SeriesKind::Single => "one file",
        }
    }
}

/// One step of a series.
#[derive(Clone, Debug, PartialEq)]
pub struct StepInfo {
    /// Its place in [`Series::steps`].
    pub index: usize,
    /// Its time, where the spec gives one (a `.pvd` timestep, a Gmsh view's time, a numbered file's
    /// number).
    pub time: Option<f64>,
    /// The files it is read from: its pieces (for PLOT3D, the grid and its Q file).
    pub files: Vec<PathBuf>,
    /// A short name for people: the file name, or `time T` / `step N`.
    pub label: String,
}

/// A leaf block of a `.vtm` (or a piece of a `.pvtu`): its name path and its file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BlockInfo {
    /// `outer/inner` block names (or `BlockN` where a block has no name); empty for a `.pvtu` piece.
    pub name: String,
    pub file: PathBuf,
}

/// How a step is read.
#[derive(Clone, Debug)]
enum Source {
    /// Each step's pieces, each read as a file.
    Files(Vec<Vec<PieceFile>>),
    /// A Gmsh file: each step is an integer time step of its views.
    Msh { path: PathBuf, steps: Vec<i64> },
    /// A PLOT3D grid and each step's Q file.
    Plot3d { grid: PathBuf, q: Vec<Option<PathBuf>> },
}

/// A series of steps (see the module documentation).
///
/// ```
/// use std::sync::atomic::AtomicBool;
/// use tetray_io::series::{Series, SeriesOptions};
///
/// let dir = tempfile::tempdir().unwrap();
/// for (k, value) in [(2, 20), (10, 100)] {
///     let off = format!("4 1\n0 0 0 {value}\n1 0 0 1\n0 1 0 1\n0 0 1 1\n0 1 2 3\n");
///     std::fs::write(dir.path().join(format!("a_{k}.off")), off).unwrap();
/// }
/// let series = Series::open(&dir.path().join("a_*.off"), &SeriesOptions::default()).unwrap();
/// let times: Vec<_> = series.steps().iter().map(|s| s.time).collect();
/// assert_eq!(times, [Some(2.0), Some(10.0)]); // numerically, not a_10 before a_2
/// let (mesh, _) = series.read_step(1, &AtomicBool::new(false)).unwrap();
/// assert_eq!(mesh.fields()[0].values[0], 100.0);
/// ```
#[derive(Clone, Debug)]
pub struct Series {
    spec: PathBuf,
    kind: SeriesKind,
    steps: Vec<StepInfo>,
    blocks: Vec<BlockInfo>,
    source: Source,
    piece: Option<usize>,
}

fn file_label(path: &Path) -> String {
    path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned())
}

impl Series {
    /// Opens a series: lists its steps and pieces and checks that the files they name exist, reading
    /// no mesh (a Gmsh file is parsed once to find its time steps).
    pub fn open(spec: &Path, options: &SeriesOptions) -> Result<Series, ReadError> {
        let shown = spec.display().to_string();
        let q_pattern = options.q_file.as_deref().filter(|q| pattern::is_pattern(q));
        if pattern::is_pattern(spec) {
            if options.q_file.is_some() {
                return Err(ReadError::new(&shown, None, "a q file goes with one PLOT3D grid, not a pattern of files"));
            }
            let files = pattern::expand(spec)?;
            let all_numbered = files.iter().all(|f| f.number.is_some());
            let mut steps = Vec::new();
            for file in files {
                let time = if all_numbered { file.number.map(|n| n as f64) } else { None };
                steps.push((time, file_label(&file.path), collection_pieces(file.path)?));
            }
            return Self::from_files(spec, SeriesKind::Numbered, steps, options);
        }
        // The message the readers give for a file they cannot open, so that a series reads as the file.
        match std::fs::metadata(spec) {
            Err(e) => return Err(ReadError::new(&shown, None, format!("cannot read the file: {e}"))),
            Ok(m) if !m.is_file() => return Err(ReadError::new(&shown, None, "cannot read the file: it is a folder")),
            Ok(_) => {}
        }
        match collections::collection_kind(spec) {
            Some("pvd") => {
                if options.q_file.is_some() {
                    return Err(ReadError::new(
                        &shown,
                        None,
                        "a q file goes with a PLOT3D grid, not a .pvd collection",
                    ));
                }
                let steps = collections::read_pvd(spec)?
                    .into_iter()
                    .enumerate()
                    .map(|(i, s)| {
                        let label = match s.time {
                            Some(t) => format!("time {t}"),
                            None => format!("step {i}"),
                        };
                        (s.time, label, s.pieces)
                    })
                    .collect();
                return Self::from_files(spec, SeriesKind::Collection, steps, options);
            }
            Some(kind) => {
                if options.q_file.is_some() {
                    return Err(ReadError::new(&shown, None, "a q file goes with a PLOT3D grid, not a collection"));
                }
                let pieces = if kind == "pvtu" { collections::read_pvtu(spec)? } else { collections::read_vtm(spec)? };
                let kind = if kind == "pvtu" { SeriesKind::ParallelGrid } else { SeriesKind::MultiBlock };
                return Self::from_files(spec, kind, vec![(None, file_label(spec), pieces)], options);
            }
            None => {}
        }
        let format = detect_format_of(spec)?;
        if let Some(q) = q_pattern {
            if format != Some(Format::Plot3d) {
                return Err(ReadError::new(&shown, None, "a q file pattern goes with a PLOT3D grid (.x, .xyz, .bin)"));
            }
            let files = pattern::expand(q)?;
            let all_numbered = files.iter().all(|f| f.number.is_some());
            let steps = files
                .iter()
                .enumerate()
                .map(|(index, f)| StepInfo {
                    index,
                    time: if all_numbered { f.number.map(|n| n as f64) } else { None },
                    files: vec![spec.to_path_buf(), f.path.clone()],
                    label: file_label(&f.path),
                })
                .collect();
            let q = files.into_iter().map(|f| Some(f.path)).collect();
            return Ok(Series {
                spec: spec.to_path_buf(),
                kind: SeriesKind::Plot3d,
                steps,
                blocks: plot3d_zones(spec, options.piece)?,
                source: Source::Plot3d { grid: spec.to_path_buf(), q },
                piece: options.piece,
            });
        }
        if format == Some(Format::Msh) && options.q_file.is_none() {
            let bytes = crate::read_file(spec)?;
            let steps = crate::msh::time_steps(&bytes, &shown)?;
            if steps.len() > 1 {
                let infos = steps
                    .iter()
                    .enumerate()
                    .map(|(index, s)| StepInfo {
                        index,
                        time: Some(s.time),
                        files: vec![spec.to_path_buf()],
                        label: format!("step {} (time {})", s.step, s.time),
                    })
                    .collect();
                if options.piece.is_some_and(|k| k > 0) {
                    return Err(piece_out_of_range(&shown, options.piece.unwrap_or(0), 1));
                }
                return Ok(Series {
                    spec: spec.to_path_buf(),
                    kind: SeriesKind::Msh,
                    steps: infos,
                    blocks: Vec::new(),
                    source: Source::Msh { path: spec.to_path_buf(), steps: steps.iter().map(|s| s.step).collect() },
                    piece: None,
                });
            }
        }
        if format == Some(Format::Plot3d) {
            let mut files = vec![spec.to_path_buf()];
            files.extend(options.q_file.clone());
            return Ok(Series {
                spec: spec.to_path_buf(),
                kind: SeriesKind::Plot3d,
                steps: vec![StepInfo { index: 0, time: None, files, label: file_label(spec) }],
                blocks: plot3d_zones(spec, options.piece)?,
                source: Source::Plot3d { grid: spec.to_path_buf(), q: vec![options.q_file.clone()] },
                piece: options.piece,
            });
        }
        if options.q_file.is_some() {
            return Err(ReadError::at_byte(
                &shown,
                0,
                "a solution (q) file was given, but this is not a PLOT3D grid (expected a .x, .xyz or .bin grid file)",
            ));
        }
        let single = vec![PieceFile { path: spec.to_path_buf(), declared: None, block: String::new() }];
        Self::from_files(spec, SeriesKind::Single, vec![(None, file_label(spec), single)], options)
    }

    fn from_files(
        spec: &Path,
        kind: SeriesKind,
        steps: Vec<(Option<f64>, String, Vec<PieceFile>)>,
        options: &SeriesOptions,
    ) -> Result<Series, ReadError> {
        let shown = spec.display().to_string();
        if let Some(k) = options.piece {
            if let Some((_, label, pieces)) = steps.iter().find(|(_, _, p)| k >= p.len()) {
                let mut e = piece_out_of_range(&shown, k, pieces.len());
                if steps.len() > 1 {
                    e.message = format!("{} (at {label})", e.message);
                }
                return Err(e);
            }
        }
        let blocks = match kind {
            SeriesKind::ParallelGrid | SeriesKind::MultiBlock => {
                steps[0].2.iter().map(|p| BlockInfo { name: p.block.clone(), file: p.path.clone() }).collect()
            }
            _ => Vec::new(),
        };
        let infos = steps
            .iter()
            .enumerate()
            .map(|(index, (time, label, pieces))| StepInfo {
                index,
                time: *time,
                files: pieces.iter().map(|p| p.path.clone()).collect(),
                label: label.clone(),
            })
            .collect();
        Ok(Series {
            spec: spec.to_path_buf(),
            kind,
            steps: infos,
            blocks,
            source: Source::Files(steps.into_iter().map(|(_, _, p)| p).collect()),
            piece: options.piece,
        })
    }

    /// The spec the series was opened from.
    pub fn spec(&self) -> &Path {
        &self.spec
    }

    pub fn kind(&self) -> SeriesKind {
        self.kind
    }

    /// The steps, in order (by time where there are times).
    pub fn steps(&self) -> &[StepInfo] {
        &self.steps
    }

    /// The most pieces a step has: 1 for a single file, the zones of a PLOT3D grid.
    pub fn pieces(&self) -> usize {
        match &self.source {
            Source::Files(steps) => steps.iter().map(Vec::len).max().unwrap_or(0),
            Source::Msh { .. } => 1,
            Source::Plot3d { .. } => self.blocks.len().max(1),
        }
    }

    /// The blocks of a `.vtm`, the pieces of a `.pvtu` or the zones of a PLOT3D grid (empty for other
    /// specs).
    pub fn blocks(&self) -> &[BlockInfo] {
        &self.blocks
    }

    /// Reads step `index`: all its pieces merged into one mesh (or only [`SeriesOptions::piece`]), with
    /// the readers' cell counts (summed) and warnings (each prefixed with its piece's file name when
    /// there are several). Stops soon after `cancel` is set, with an error whose `cancelled` is true.
    pub fn read_step(&self, index: usize, cancel: &AtomicBool) -> Result<(Mesh, ReadReport), ReadError> {
        let shown = self.spec.display().to_string();
        if index >= self.steps.len() {
            return Err(ReadError::new(
                &shown,
                None,
                format!(
                    "step {index} is out of range: the series has {} steps (0 to {})",
                    self.steps.len(),
                    self.steps.len().saturating_sub(1)
                ),
            ));
        }
        let result = crate::cancel::with_flag(cancel, || self.read_step_inner(index));
        if cancel.load(Ordering::Relaxed) {
            return Err(ReadError::cancelled(shown));
        }
        result
    }

    /// [`Self::read_step`] under the cancel flag of the read already running on this thread.
    pub(crate) fn read_step_here(&self, index: usize) -> Result<(Mesh, ReadReport), ReadError> {
        self.read_step_inner(index)
    }

    fn read_step_inner(&self, index: usize) -> Result<(Mesh, ReadReport), ReadError> {
        match &self.source {
            Source::Files(steps) => {
                let pieces = &steps[index];
                let chosen: Vec<&PieceFile> = match self.piece {
                    Some(k) => vec![pieces
                        .get(k)
                        .ok_or_else(|| piece_out_of_range(&self.spec.display().to_string(), k, pieces.len()))?],
                    None => pieces.iter().collect(),
                };
                if let [one] = chosen.as_slice() {
                    return read_piece(one);
                }
                let mut report = ReadReport::default();
                let mut meshes = Vec::with_capacity(chosen.len());
                for piece in chosen {
                    let (mesh, piece_report) = read_piece(piece)?;
                    let name = piece.path.display().to_string();
                    report.format = report.format.or(piece_report.format);
                    for (cell, count) in piece_report.cell_counts {
                        match report.cell_counts.iter_mut().find(|(c, _)| *c == cell) {
                            Some((_, n)) => *n += count,
                            None => report.cell_counts.push((cell, count)),
                        }
                    }
                    report.warnings.extend(piece_report.warnings.into_iter().map(|w| format!("{name}: {w}")));
                    meshes.push(Piece { mesh, name });
                }
                let (mesh, warnings) = merge(meshes, &self.spec.display().to_string())?;
                report.warnings.extend(warnings);
                Ok((mesh, report))
            }
            Source::Msh { path, steps } => {
                let name = path.display().to_string();
                let bytes = crate::read_file(path)?;
                let (mesh, mut report) = crate::msh::read_bytes_at_step(&bytes, &name, steps[index])?;
                report.format = Some(Format::Msh);
                Ok((mesh, report))
            }
            Source::Plot3d { grid, q } if self.piece.is_none() => {
                let options = ReadOptions { q_file: q[index].clone() };
                crate::read_with_report(grid, &options)
            }
            Source::Plot3d { grid, q } => {
                let name = grid.display().to_string();
                let bytes = crate::read_file(grid)?;
                let q = match &q[index] {
                    Some(path) => Some((crate::read_file(path)?, path.display().to_string())),
                    None => None,
                };
                let q = q.as_ref().map(|(b, n)| (b.as_slice(), n.as_str()));
                let (mesh, mut report) = crate::plot3d::read_zones(&bytes, &name, q, self.piece)?;
                report.format = Some(Format::Plot3d);
                Ok((mesh, report))
            }
        }
    }
}

fn piece_out_of_range(spec: &str, k: usize, count: usize) -> ReadError {
    ReadError::new(
        spec,
        None,
        format!(
            "piece {k} is out of range: there {} {count} piece{} (0 to {})",
            if count == 1 { "is" } else { "are" },
            if count == 1 { "" } else { "s" },
            count.saturating_sub(1)
        ),
    )
}

/// The zones of a PLOT3D grid as blocks (the grid file is read for its header), checking `piece`.
fn plot3d_zones(grid: &Path, piece: Option<usize>) -> Result<Vec<BlockInfo>, ReadError> {
    let name = grid.display().to_string();
    let dims = crate::plot3d::zone_dims(&crate::read_file(grid)?, &name)?;
    if let Some(k) = piece.filter(|&k| k >= dims.len()) {
        let mut e = piece_out_of_range(&name, k, dims.len());
        e.message = e.message.replace("piece", "zone");
        return Err(e);
    }
    let zone = |(k, [a, b, c]): (usize, [usize; 3])| BlockInfo {
        name: format!("zone {k} ({a} x {b} x {c})"),
        file: grid.to_path_buf(),
    };
    Ok(dims.into_iter().enumerate().map(zone).collect())
}

/// The pieces a numbered file stands for (a `.pvtu` or `.vtm` expanded).
fn collection_pieces(path: PathBuf) -> Result<Vec<PieceFile>, ReadError> {
    match collections::collection_kind(&path) {
        Some("pvtu") => collections::read_pvtu(&path),
        Some("vtm") => collections::read_vtm(&path),
        Some(_) => Err(ReadError::new(
            path.display().to_string(),
            None,
            "a .pvd collection cannot be a step of a numbered series",
        )),
        None => Ok(vec![PieceFile { path, declared: None, block: String::new() }]),
    }
}

/// The format of a file from its first bytes (and else its extension), reading only its start.
fn detect_format_of(path: &Path) -> Result<Option<Format>, ReadError> {
    use std::io::Read;
    let name = path.display().to_string();
    let mut head = Vec::with_capacity(4096);
    std::fs::File::open(path)
        .and_then(|f| f.take(4096).read_to_end(&mut head))
        .map_err(|e| ReadError::new(&name, None, format!("cannot read the file: {e}")))?;
    Ok(crate::detect_format(path, &head))
}

/// Reads one piece; a `.pvtu` piece is checked to hold the arrays its collection declares.
fn read_piece(piece: &PieceFile) -> Result<(Mesh, ReadReport), ReadError> {
    let Some(declared) = &piece.declared else {
        return crate::read_with_report(&piece.path, &ReadOptions::default());
    };
    let name = piece.path.display().to_string();
    let bytes = crate::read_file(&piece.path)?;
    let grid = crate::vtu::read_grid(&bytes, &name)?;
    check_declared(&grid, declared, &name)?;
    let (mesh, mut report) = grid.into_mesh_with_report(&name)?;
    report.format = Some(Format::Vtu);
    Ok((mesh, report))
}

fn check_declared(grid: &crate::UnstructuredGrid, declared: &DeclaredArrays, name: &str) -> Result<(), ReadError> {
    let collection = declared.collection.display();
    for (what, names, arrays) in
        [("PPointData", &declared.point, &grid.point_data), ("PCellData", &declared.cell, &grid.cell_data)]
    {
        // The ghost array is taken out before the check, so it is never required.
        for wanted in names.iter().filter(|n| *n != "vtkGhostType") {
            if !arrays.iter().any(|a| a.name == *wanted) {
                let found: Vec<&str> = arrays.iter().map(|a| a.name.as_str()).collect();
                return Err(ReadError::new(
                    name,
                    None,
                    format!(
                        "{collection} declares the array '{wanted}' in its {what}, but this piece has no such array (it has: {})",
                        if found.is_empty() { "none".to_string() } else { found.join(", ") }
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Whether two meshes have the same geometry: bit-equal points in the same order and the same
/// tetrahedra (what the engine's Prep I depends on), whatever their fields.
pub fn same_geometry(a: &Mesh, b: &Mesh) -> bool {
    a.tets() == b.tets()
        && a.points().len() == b.points().len()
        && a.points().iter().zip(b.points()).all(|(p, q)| p.map(f64::to_bits) == q.map(f64::to_bits))
}

/// A fingerprint of a mesh's geometry (points and tetrahedra, not fields): equal keys mean the same
/// geometry as [`same_geometry`] tells it, up to a 64-bit hash collision. For a caller that keeps the
/// key of the last step instead of its mesh.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct GeometryKey {
    pub points: usize,
    pub tets: usize,
    pub hash: u64,
}

impl GeometryKey {
    pub fn of(mesh: &Mesh) -> GeometryKey {
        use std::hash::Hasher;
        let mut h = std::collections::hash_map::DefaultHasher::new();
        for p in mesh.points() {
            p.iter().for_each(|c| h.write_u64(c.to_bits()));
        }
        for t in mesh.tets() {
            t.iter().for_each(|&v| h.write_u32(v));
        }
        GeometryKey { points: mesh.points().len(), tets: mesh.tets().len(), hash: h.finish() }
    }
}
