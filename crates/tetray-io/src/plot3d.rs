//! PLOT3D whole-file binary grids (`.x`, `.xyz`, `.bin`, ...) and solutions (`.q`).
//!
//! The format has no magic number, so the layout is found by trying each one: byte order (big or little
//! endian), Fortran record markers (4-byte lengths around each record) or none, a leading block count or
//! none, float32 or float64, IBLANK or none. A layout fits when the dims it reads are plausible and the
//! size it implies matches the file (checked record markers decide at once). Trailing bytes after the
//! expected size are tolerated when they are fewer than one float32 block (the Blunt Fin Q file has 484
//! trailing zero bytes); an exact fit is preferred.
//!
//! A grid file holds one zone (block) or several: a zone count, every zone's ni nj nk, then each zone's
//! x, y, z blocks (i fastest) and IBLANK, one Fortran record per zone where there are markers. Each zone
//! is split into 5 tetrahedra per hexahedron by [`tetray::structured::structured_tets`]; with IBLANK, a
//! hexahedron is dropped when any of its 8 points has IBLANK 0 (a hole: blanked points make their cells
//! vanish, they do not render as zero). Other IBLANK values are kept: 1 is a field point, and overset
//! codes write negative values (-k: interpolated from zone k) or 2 for fringe points, whose data is
//! valid. A zone IBLANK removes entirely is left out with a warning; every zone removed is an error. The
//! zones become one mesh through [`crate::pieces`]: points of different zones are joined only where
//! coordinates and fields are bit-identical (abutting zones that share their interface points), and
//! zones that overlap in space stay apart (the engine composites the overlap in depth). [`read_zones`]
//! reads one zone alone.
//!
//! The Q file's five variables (rho, rho u, rho v, rho w, e), per zone as the grid's, become the fields
//! `density`, `momentum_x`, `momentum_y`, `momentum_z`, `energy`, plus `velocity_magnitude` = |rho u| /
//! rho and `pressure` = (gamma - 1) (e - |rho u|^2 / (2 rho)) with gamma = 1.4. Where rho is 0 the
//! derived fields are NaN.
//!
//! Not supported: 2D grids, ASCII (formatted) files, per-zone precision or IBLANK changes.

use crate::error::ReadError;
use crate::numeric::{decode, ByteOrder, ScalarType};
use crate::pieces::{merge, Piece};
use crate::ReadReport;
use std::path::Path;
use tetray::structured::structured_tets;
use tetray::{Field, Mesh};

/// Ratio of specific heats used for `pressure`.
pub const GAMMA: f64 = 1.4;

/// Reads a PLOT3D grid file and, optionally, its solution file.
pub fn read_plot3d(xyz: &Path, q: Option<&Path>) -> Result<Mesh, ReadError> {
    let xyz_name = xyz.display().to_string();
    let xyz_bytes = crate::read_file(xyz)?;
    let q_data = match q {
        Some(path) => Some((crate::read_file(path)?, path.display().to_string())),
        None => None,
    };
    read_bytes(&xyz_bytes, &xyz_name, q_data.as_ref().map(|(b, n)| (b.as_slice(), n.as_str())))
}

/// Reads a grid's bytes and optionally a solution's (`(bytes, name)`); names are used in errors.
pub fn read_bytes(xyz: &[u8], xyz_name: &str, q: Option<(&[u8], &str)>) -> Result<Mesh, ReadError> {
    Ok(read_bytes_with_report(xyz, xyz_name, q)?.0)
}

/// As [`read_bytes`], with the count of hexahedra kept (each split into 5 tetrahedra; IBLANK may have
/// removed others).
pub fn read_bytes_with_report(
    xyz: &[u8],
    xyz_name: &str,
    q: Option<(&[u8], &str)>,
) -> Result<(Mesh, ReadReport), ReadError> {
    read_zones(xyz, xyz_name, q, None)
}

/// The dims of each zone (block) of a grid file, in the file's order.
pub fn zone_dims(xyz: &[u8], xyz_name: &str) -> Result<Vec<[usize; 3]>, ReadError> {
    Ok(detect_grid(xyz, xyz_name)?.zones.iter().map(|z| z.dims).collect())
}

/// As [`read_bytes_with_report`], reading only zone `zone` (0-based) when it is given.
pub fn read_zones(
    xyz: &[u8],
    xyz_name: &str,
    q: Option<(&[u8], &str)>,
    zone: Option<usize>,
) -> Result<(Mesh, ReadReport), ReadError> {
    let layout = detect_grid(xyz, xyz_name)?;
    let count = layout.zones.len();
    let multi = count > 1;
    let selected: Vec<usize> = match zone {
        Some(k) if k < count => vec![k],
        Some(k) => {
            return Err(ReadError::at_byte(
                xyz_name,
                0,
                format!(
                    "zone {k} is out of range: the grid has {count} zone{} (0 to {})",
                    if count == 1 { "" } else { "s" },
                    count - 1
                ),
            ))
        }
        None => (0..count).collect(),
    };
    let mut tets_total = 0u64;
    for &z in &selected {
        let [ni, nj, nk] = layout.zones[z].dims;
        let hexes = (ni - 1) as u64 * (nj - 1) as u64 * (nk - 1) as u64;
        let which = if multi { format!("zone {z} of the grid is") } else { "the grid is".to_string() };
        if hexes == 0 {
            return Err(ReadError::at_byte(
                xyz_name,
                0,
                format!("{which} {ni} x {nj} x {nk} points, which has no hexahedra"),
            ));
        }
        tets_total = tets_total.saturating_add(hexes.saturating_mul(5));
    }
    if tets_total > 1 << 31 {
        return Err(ReadError::at_byte(
            xyz_name,
            0,
            format!("the grid's {} hexahedra make more than 2^31 tetrahedra", tets_total / 5),
        ));
    }
    let solution = match q {
        Some((q_bytes, q_name)) => Some((read_solution(q_bytes, q_name, &layout)?, q_name)),
        None => None,
    };
    let real = if layout.real == 4 { ScalarType::F32 } else { ScalarType::F64 };
    let mut report = ReadReport::default();
    let mut pieces = Vec::with_capacity(selected.len());
    let mut blanked = Vec::new();
    let mut kept_hexes = 0;
    for &z in &selected {
        crate::cancel::check(xyz_name)?;
        let zone = layout.zones[z];
        let n = zone.points();
        let [ni, nj, _] = zone.dims;
        let block = n * layout.real;
        let coordinates: Vec<Vec<f64>> = (0..3)
            .map(|axis| decode(&xyz[zone.data + axis * block..zone.data + (axis + 1) * block], real, layout.order))
            .collect();
        let mut points = Vec::with_capacity(n);
        let columns = coordinates[0].iter().zip(&coordinates[1]).zip(&coordinates[2]);
        for (i, ((&x, &y), &z)) in columns.enumerate() {
            let p = [x, y, z];
            if let Some(axis) = p.iter().position(|c| !c.is_finite()) {
                let at = zone.data + axis * block + i * layout.real;
                let of = if multi { format!(" of zone {z}") } else { String::new() };
                return Err(ReadError::at_byte(
                    xyz_name,
                    at as u64,
                    format!("point {i}{of} has a non-finite coordinate {p:?}"),
                ));
            }
            points.push(p);
        }
        drop(coordinates);
        let iblank: Option<Vec<f64>> = layout.iblank.then(|| {
            let start = zone.data + 3 * block;
            decode(&xyz[start..start + 4 * n], ScalarType::I32, layout.order)
        });
        // IBLANK 0 is a hole; 1 a field point; other values (negative: interpolated from the zone they
        // name, as overset codes write fringes) are points with valid data, so their cells are kept.
        let tets = structured_tets(zone.dims, |i, j, k| {
            let Some(iblank) = &iblank else { return true };
            (0..8).all(|c| iblank[(i + (c & 1)) + ni * ((j + ((c >> 1) & 1)) + nj * (k + (c >> 2)))] != 0.0)
        });
        if tets.is_empty() {
            if !multi {
                return Err(ReadError::at_byte(
                    xyz_name,
                    (zone.data + 3 * block) as u64,
                    "IBLANK removes every hexahedron of the grid",
                ));
            }
            blanked.push((z, zone.data + 3 * block));
            continue;
        }
        kept_hexes += tets.len() / 5;
        let mut mesh = Mesh::new(points, tets).map_err(|e| ReadError::at_byte(xyz_name, 0, e.to_string()))?;
        if let Some((fields, q_name)) = &solution {
            for field in &fields[z] {
                mesh.add_field(field.clone()).map_err(|e| ReadError::at_byte(*q_name, 0, e.to_string()))?;
            }
        }
        pieces.push(Piece { mesh, name: format!("{xyz_name} zone {z}") });
    }
    if pieces.is_empty() {
        let at = blanked.first().map_or(0, |&(_, at)| at);
        return Err(ReadError::at_byte(xyz_name, at as u64, "IBLANK removes every hexahedron of every zone"));
    }
    report.cell_counts.push(("hexahedron".to_string(), kept_hexes));
    if multi {
        let dims: Vec<String> = selected
            .iter()
            .map(|&z| {
                let [a, b, c] = layout.zones[z].dims;
                format!("{a} x {b} x {c}")
            })
            .collect();
        report.warn(format!(
            "{} of the grid's {count} zones read ({}) as one mesh: points of different zones are joined only where \
             their coordinates and fields are bit-identical; overlapping zones are composited in depth",
            selected.len(),
            dims.join(", ")
        ));
    }
    for (z, _) in &blanked {
        report.warn(format!("IBLANK removes every hexahedron of zone {z}; the zone is left out"));
    }
    let (mesh, warnings) = merge(pieces, xyz_name)?;
    report.warnings.extend(warnings);
    Ok((mesh, report))
}

#[derive(Clone, Debug, PartialEq, Eq)]
struct GridLayout {
    order: ByteOrder,
    markers: bool,
    block_count: bool,
    zones: Vec<Zone>,
    /// Bytes per real: 4 or 8.
    real: usize,
    iblank: bool,
    /// Size of the file this layout implies.
    expected: u64,
}

/// A zone (block) of a grid: its dims and the offset of its x block.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Zone {
    dims: [usize; 3],
    data: usize,
}

impl Zone {
    fn points(&self) -> usize {
        self.dims.iter().product()
    }
}

impl GridLayout {
    /// Points of the smallest zone (trailing bytes are tolerated up to one float32 block of it).
    fn least_points(&self) -> usize {
        self.zones.iter().map(Zone::points).min().unwrap_or(0)
    }
}

enum Candidate {
    Grid(GridLayout),
    /// A multi-grid file whose header announces zones the file is too short for; `marked` when record
    /// markers around the header vouch for it (then no looser layout is tried).
    Truncated {
        zone: usize,
        zones: usize,
        dims: [u64; 3],
        at: u64,
        needed: u64,
        len: u64,
        marked: bool,
    },
    /// A 2D grid.
    TwoD([u64; 2]),
}

fn int_at(b: &[u8], offset: usize, order: ByteOrder) -> Option<i64> {
    crate::numeric::value_at(b, offset, ScalarType::I32, order).map(|v| v as i64)
}

/// `k` plausible dims (each at least 1) at `offset`, with their product, when the product of the dims
/// could fit in a file of `len` bytes.
fn dims_at<const K: usize>(b: &[u8], offset: usize, order: ByteOrder) -> Option<([u64; K], u64)> {
    let (dims, product) = loose_dims_at::<K>(b, offset, order)?;
    (product.checked_mul(4 * K as u64)? <= b.len() as u64).then_some((dims, product))
}

/// As [`dims_at`], without the check against the file's length (to describe a truncated file).
fn loose_dims_at<const K: usize>(b: &[u8], offset: usize, order: ByteOrder) -> Option<([u64; K], u64)> {
    let mut dims = [0u64; K];
    let mut product = 1u64;
    for (d, dim) in dims.iter_mut().enumerate() {
        let v = int_at(b, offset + 4 * d, order)?;
        if v < 1 {
            return None;
        }
        *dim = v as u64;
        product = product.checked_mul(v as u64)?;
    }
    Some((dims, product))
}

/// The dims of `zones` zones listed from `offset`, when all are plausible (`loose`: without the check
/// against the file's length).
fn zones_at(b: &[u8], offset: usize, zones: usize, order: ByteOrder, loose: bool) -> Option<Vec<([u64; 3], u64)>> {
    (0..zones)
        .map(|k| {
            if loose {
                loose_dims_at::<3>(b, offset + 12 * k, order)
            } else {
                dims_at::<3>(b, offset + 12 * k, order)
            }
        })
        .collect()
}

const KINDS: [(usize, bool); 4] = [(4, false), (4, true), (8, false), (8, true)];

fn grid_candidates(b: &[u8]) -> Vec<Candidate> {
    let len = b.len() as u64;
    let mut out = Vec::new();
    for order in [ByteOrder::Big, ByteOrder::Little] {
        let grid = |markers, block_count, zones: Vec<Zone>, real, iblank, expected| {
            Candidate::Grid(GridLayout { order, markers, block_count, zones, real, iblank, expected })
        };
        let zone = |dims: [u64; 3], data: usize| Zone { dims: dims.map(|d| d as usize), data };
        let per_point = |real: usize, iblank: bool| (3 * real + if iblank { 4 } else { 0 }) as u64;
        // No record markers, no block count: ni nj nk, then the data.
        if let Some((dims, n)) = dims_at::<3>(b, 0, order) {
            for (real, iblank) in KINDS {
                out.push(grid(false, false, vec![zone(dims, 12)], real, iblank, 12 + n * per_point(real, iblank)));
            }
        }
        // No record markers, a block count first, then every zone's dims, then the zones one after another.
        if let Some(blocks) = int_at(b, 0, order).filter(|&nb| nb >= 1 && 4 + 12 * nb as u64 <= len) {
            let blocks = blocks as usize;
            let first = 4 + 12 * blocks;
            if let Some(all) = zones_at(b, 4, blocks, order, false) {
                for (real, iblank) in KINDS {
                    let mut at = first as u64;
                    let mut zones = Vec::with_capacity(blocks);
                    for &(dims, n) in &all {
                        zones.push(zone(dims, at as usize));
                        at = at.saturating_add(n.saturating_mul(per_point(real, iblank)));
                    }
                    out.push(grid(false, true, zones, real, iblank, at));
                }
            }
            if blocks > 1 {
                if let Some(all) = zones_at(b, 4, blocks, order, true) {
                    // The smallest layout (float32, no IBLANK): where does it run past the end?
                    let mut at = first as u64;
                    for (k, &(dims, n)) in all.iter().enumerate() {
                        let needed = n.saturating_mul(per_point(4, false));
                        if at.saturating_add(needed) > len {
                            out.push(Candidate::Truncated {
                                zone: k,
                                zones: blocks,
                                dims,
                                at,
                                needed,
                                len,
                                marked: false,
                            });
                            break;
                        }
                        at += needed;
                    }
                }
            }
        }
        // Fortran record markers: each record is [length] data [length].
        let marker = |offset: usize| int_at(b, offset, order);
        if marker(0) == Some(12) && marker(16) == Some(12) {
            if let Some((dims, n)) = dims_at::<3>(b, 4, order) {
                if let Some(r) = marker(20).filter(|&r| r > 0) {
                    for (real, iblank) in KINDS {
                        if r as u64 == n * per_point(real, iblank) && marker(24 + r as usize) == Some(r) {
                            out.push(grid(true, false, vec![zone(dims, 24)], real, iblank, 28 + r as u64));
                        }
                    }
                }
            }
        }
        if marker(0) == Some(4) && marker(8) == Some(4) {
            if let Some(blocks) = marker(4).filter(|&nb| nb >= 1 && 16 + 12 * nb as u64 <= len) {
                let (blocks, dims_record) = (blocks as usize, 12 * blocks);
                if marker(12) == Some(dims_record) && marker(16 + dims_record as usize) == Some(dims_record) {
                    if let Some(all) = zones_at(b, 16, blocks, order, true) {
                        marked_zones(b, order, &all, 20 + dims_record as usize, &mut out);
                    }
                }
            }
        }
        if marker(0) == Some(8) && marker(12) == Some(8) {
            if let Some((dims, _)) = dims_at::<2>(b, 4, order) {
                out.push(Candidate::TwoD(dims));
            }
        }
        // 2D, no markers: ni nj, then x, y (and IBLANK); exact sizes only.
        if let Some((dims, n)) = dims_at::<2>(b, 0, order) {
            for (real, iblank) in KINDS {
                if 8 + n * (2 * real as u64 + if iblank { 4 } else { 0 }) == len {
                    out.push(Candidate::TwoD(dims));
                }
            }
        }
    }
    out
}

/// Zones in Fortran records from `at`, one record each; the kind (precision, IBLANK) is the one the
/// first record's length gives. A record that is missing or cut short is a truncated candidate.
fn marked_zones(b: &[u8], order: ByteOrder, all: &[([u64; 3], u64)], first: usize, out: &mut Vec<Candidate>) {
    let len = b.len() as u64;
    let marker = |offset: u64| if offset > len { None } else { int_at(b, offset as usize, order) };
    let per_point = |real: usize, iblank: bool| (3 * real + if iblank { 4 } else { 0 }) as u64;
    let Some(r0) = marker(first as u64) else { return };
    for (real, iblank) in KINDS {
        if all[0].1.checked_mul(per_point(real, iblank)) != Some(r0 as u64) {
            continue;
        }
        let mut at = first as u64;
        let mut zones = Vec::with_capacity(all.len());
        for (k, &(dims, n)) in all.iter().enumerate() {
            let r = n.saturating_mul(per_point(real, iblank));
            let whole =
                marker(at) == Some(r as i64) && at.saturating_add(8 + r) <= len && marker(at + 4 + r) == Some(r as i64);
            if !whole {
                out.push(Candidate::Truncated {
                    zone: k,
                    zones: all.len(),
                    dims,
                    at,
                    needed: 8 + r,
                    len,
                    marked: true,
                });
                return;
            }
            zones.push(Zone { dims: dims.map(|d| d as usize), data: at as usize + 4 });
            at += 8 + r;
        }
        out.push(Candidate::Grid(GridLayout {
            order,
            markers: true,
            block_count: true,
            zones,
            real,
            iblank,
            expected: at,
        }));
    }
}

fn describe_ints(b: &[u8]) -> String {
    if b.len() < 4 {
        return format!("the file is only {} bytes long", b.len());
    }
    let show =
        |order| (0..4).filter_map(|k| int_at(b, 4 * k, order)).map(|v| v.to_string()).collect::<Vec<_>>().join(" ");
    format!("its first integers read {} big-endian and {} little-endian", show(ByteOrder::Big), show(ByteOrder::Little))
}

fn detect_grid(b: &[u8], name: &str) -> Result<GridLayout, ReadError> {
    let len = b.len() as u64;
    let candidates = grid_candidates(b);
    let grids = || candidates.iter().filter_map(|c| if let Candidate::Grid(g) = c { Some(g) } else { None });
    if let Some(g) = grids().find(|g| g.markers).or_else(|| grids().find(|g| g.expected == len)) {
        return Ok(g.clone());
    }
    for c in &candidates {
        if let Candidate::TwoD([ni, nj]) = c {
            return Err(ReadError::at_byte(
                name,
                0,
                format!("this is a 2D PLOT3D grid ({ni} x {nj}); only 3D grids can be read"),
            ));
        }
    }
    let truncated = |marked_only: bool| {
        candidates.iter().find_map(|c| match c {
            Candidate::Truncated { zone, zones, dims: [ni, nj, nk], at, needed, len, marked }
                if *marked || !marked_only =>
            {
                Some(ReadError::at_byte(
                    name,
                    *at,
                    format!(
                        "zone {zone} of the {zones} zones the header lists ({ni} x {nj} x {nk} points) is truncated: \
                         it needs at least {needed} bytes from here, but the file ends at byte {len}"
                    ),
                ))
            }
            _ => None,
        })
    };
    if let Some(e) = truncated(true) {
        return Err(e);
    }
    // Tolerate trailing bytes, fewer than one float32 block, after the largest layout that fits.
    let tolerant = grids()
        .filter(|g| g.expected < len && len - g.expected < 4 * g.least_points() as u64)
        .max_by_key(|g| g.expected);
    if let Some(g) = tolerant {
        return Ok(g.clone());
    }
    if let Some(e) = truncated(false) {
        return Err(e);
    }
    if let Some([ni, nj, nk]) = looks_like_solution(b) {
        return Err(ReadError::at_byte(
            name,
            0,
            format!(
                "expected a PLOT3D grid, found what looks like a solution (q) file for a {ni} x {nj} x {nk} grid: \
                 read the grid file and give this one as the q file"
            ),
        ));
    }
    Err(ReadError::at_byte(
        name,
        0,
        format!(
            "expected a 3D binary PLOT3D grid (optionally a zone count, then ni nj nk per zone, then each zone's x, \
             y, z as float32 or float64, optionally IBLANK, with or without Fortran record markers), found {len} \
             bytes that fit no such layout ({})",
            describe_ints(b)
        ),
    ))
}

/// The dims of a whole-file Q solution without record markers, if `b` looks like one.
fn looks_like_solution(b: &[u8]) -> Option<[u64; 3]> {
    let len = b.len() as u64;
    for order in [ByteOrder::Big, ByteOrder::Little] {
        if let Some((dims, n)) = dims_at::<3>(b, 0, order) {
            for real in [4u64, 8] {
                let expected = 12 + 4 * real + 5 * n * real;
                if len >= expected && len - expected < 4 * n {
                    return Some(dims);
                }
            }
        }
    }
    None
}

/// A Q file's layout: where each zone's five variable blocks start, and their precision.
struct QLayout {
    order: ByteOrder,
    real: usize,
    data: Vec<usize>,
    expected: u64,
}

fn q_candidates(b: &[u8], grid: &GridLayout) -> Vec<QLayout> {
    let zones = grid.zones.len();
    let mut out = Vec::new();
    for order in [grid.order, if grid.order == ByteOrder::Big { ByteOrder::Little } else { ByteOrder::Big }] {
        let int = |offset| int_at(b, offset, order);
        let dims_match = |offset: usize| {
            grid.zones.iter().enumerate().all(|(k, z)| {
                dims_at::<3>(b, offset + 12 * k, order).is_some_and(|(d, _)| d == z.dims.map(|d| d as u64))
            })
        };
        for block_count in [grid.block_count, !grid.block_count] {
            if !block_count && zones > 1 {
                continue;
            }
            // No markers: [zones] dims..., then per zone fsmach alpha re time and 5 blocks.
            let h = if block_count { 4 } else { 0 };
            if (!block_count || int(0) == Some(zones as i64)) && dims_match(h) {
                for real in [4usize, 8] {
                    let mut at = (h + 12 * zones) as u64;
                    let mut data = Vec::with_capacity(zones);
                    for z in &grid.zones {
                        data.push((at + 4 * real as u64) as usize);
                        at = at.saturating_add(4 * real as u64 + 5 * z.points() as u64 * real as u64);
                    }
                    out.push(QLayout { order, real, data, expected: at });
                }
            }
            // Markers: [4][zones][4]  [12 zones][dims...][12 zones], then per zone [4r][4 reals][4r]
            // [5nr][data][5nr].
            let h = if block_count { 12 } else { 0 };
            let ok_prefix = !block_count || (int(0) == Some(4) && int(4) == Some(zones as i64) && int(8) == Some(4));
            let dims_record = 12 * zones as i64;
            if ok_prefix
                && int(h) == Some(dims_record)
                && dims_match(h + 4)
                && int(h + 4 + dims_record as usize) == Some(dims_record)
            {
                let mut at = h + 8 + dims_record as usize;
                let Some(r) = int(at).filter(|&r| r == 16 || r == 32) else { continue };
                let real = r as usize / 4;
                let mut data = Vec::with_capacity(zones);
                let mut whole = true;
                for z in &grid.zones {
                    if int(at) != Some(r) || int(at + 4 + r as usize) != Some(r) {
                        whole = false;
                        break;
                    }
                    at += 8 + r as usize;
                    let size = 5 * z.points() as u64 * real as u64;
                    if int(at) != Some(size as i64) || int(at + 4 + size as usize) != Some(size as i64) {
                        whole = false;
                        break;
                    }
                    data.push(at + 4);
                    at += 8 + size as usize;
                }
                if whole {
                    out.push(QLayout { order, real, data, expected: at as u64 });
                }
            }
        }
    }
    out
}

/// The fields of each zone from a Q file.
fn read_solution(b: &[u8], name: &str, grid: &GridLayout) -> Result<Vec<Vec<Field>>, ReadError> {
    let len = b.len() as u64;
    let candidates = q_candidates(b, grid);
    let slack = 4 * grid.least_points() as u64;
    let layout = candidates
        .iter()
        .find(|q| q.expected == len)
        .or_else(|| candidates.iter().filter(|q| q.expected < len && len - q.expected < slack).max_by_key(|q| q.expected))
        .ok_or_else(|| {
            let zones = grid.zones.len();
            let [ni, nj, nk] = grid.zones[0].dims;
            let dims = grid.zones[0].dims.map(|d| d as u64);
            if zones > 1 {
                return ReadError::at_byte(
                    name,
                    0,
                    format!(
                        "expected a PLOT3D solution for the grid's {zones} zones (a zone count of {zones}, their dims, \
                         then 4 reals and 5 blocks per zone), found {len} bytes that fit no such layout ({})",
                        describe_ints(b)
                    ),
                );
            }
            let n = grid.zones[0].points();
            for offset in [0, 4] {
                if let Some(([a, b_, c], _)) = dims_at::<3>(b, offset, grid.order).filter(|(d, _)| *d != dims) {
                    return ReadError::at_byte(
                        name,
                        offset as u64,
                        format!("this solution is for a {a} x {b_} x {c} grid, but the grid is {ni} x {nj} x {nk}"),
                    );
                }
            }
            ReadError::at_byte(
                name,
                0,
                format!(
                    "expected a PLOT3D solution for the {ni} x {nj} x {nk} grid (dims, 4 reals, 5 blocks of {n} reals), \
                     found {len} bytes that fit no such layout ({})",
                    describe_ints(b)
                ),
            )
        })?;
    let real = if layout.real == 4 { ScalarType::F32 } else { ScalarType::F64 };
    let mut out = Vec::with_capacity(grid.zones.len());
    for (zone, &data) in grid.zones.iter().zip(&layout.data) {
        crate::cancel::check(name)?;
        let n = zone.points();
        let block = n * layout.real;
        let variable = |k: usize| decode(&b[data + k * block..data + (k + 1) * block], real, layout.order);
        let (rho, mx, my, mz, e) = (variable(0), variable(1), variable(2), variable(3), variable(4));
        let finite_or_nan = |v: f64| if v.is_finite() { v } else { f64::NAN };
        let mut speed = Vec::with_capacity(n);
        let mut pressure = Vec::with_capacity(n);
        for i in 0..n {
            let momentum2 = mx[i] * mx[i] + my[i] * my[i] + mz[i] * mz[i];
            speed.push(finite_or_nan(momentum2.sqrt() / rho[i]));
            pressure.push(finite_or_nan((GAMMA - 1.0) * (e[i] - 0.5 * momentum2 / rho[i])));
        }
        out.push(vec![
            Field::point("density", rho),
            Field::point("momentum_x", mx),
            Field::point("momentum_y", my),
            Field::point("momentum_z", mz),
            Field::point("energy", e),
            Field::point("velocity_magnitude", speed),
            Field::point("pressure", pressure),
        ]);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2x2x3 grid (2 hexes) in the given layout.
    fn grid_file(order: ByteOrder, markers: bool, real: usize, iblank: Option<[i32; 12]>) -> Vec<u8> {
        let int = |v: i32| match order {
            ByteOrder::Big => v.to_be_bytes().to_vec(),
            ByteOrder::Little => v.to_le_bytes().to_vec(),
        };
        let float = |v: f64| match (order, real) {
            (ByteOrder::Big, 4) => (v as f32).to_be_bytes().to_vec(),
            (ByteOrder::Little, 4) => (v as f32).to_le_bytes().to_vec(),
            (ByteOrder::Big, _) => v.to_be_bytes().to_vec(),
            (ByteOrder::Little, _) => v.to_le_bytes().to_vec(),
        };
        let mut dims = Vec::new();
        for d in [2, 2, 3] {
            dims.extend(int(d));
        }
        let mut data = Vec::new();
        for axis in 0..3 {
            for k in 0..3 {
                for j in 0..2 {
                    for i in 0..2 {
                        data.extend(float([i, j, k][axis] as f64 * 1.5));
                    }
                }
            }
        }
        if let Some(ib) = iblank {
            for v in ib {
                data.extend(int(v));
            }
        }
        let mut out = Vec::new();
        for record in [dims, data] {
            if markers {
                out.extend(int(record.len() as i32));
            }
            out.extend(&record);
            if markers {
                out.extend(int(record.len() as i32));
            }
        }
        out
    }

    #[test]
    fn every_layout_is_detected() {
        for order in [ByteOrder::Big, ByteOrder::Little] {
            for markers in [false, true] {
                for real in [4, 8] {
                    for iblank in [None, Some([1; 12])] {
                        let file = grid_file(order, markers, real, iblank);
                        let layout = detect_grid(&file, "g").unwrap();
                        assert_eq!(
                            (layout.order, layout.markers, layout.real, layout.iblank),
                            (order, markers, real, iblank.is_some())
                        );
                        let mesh = read_bytes(&file, "g", None).unwrap();
                        assert_eq!(mesh.tets().len(), 10);
                        assert_eq!(mesh.points()[11], [1.5, 1.5, 3.0]);
                    }
                }
            }
        }
    }

    #[test]
    fn iblank_zero_drops_the_hexes_touching_it() {
        let mut ib = [1; 12];
        ib[11] = 0; // a corner of the upper hex only
        let mesh = read_bytes(&grid_file(ByteOrder::Big, false, 4, Some(ib)), "g", None).unwrap();
        assert_eq!(mesh.tets().len(), 5);
        ib[5] = 0; // on the shared face: both hexes go
        let e = read_bytes(&grid_file(ByteOrder::Big, false, 4, Some(ib)), "g", None).unwrap_err();
        assert!(e.message.contains("IBLANK removes every"), "{e}");
    }

    #[test]
    fn solution_fields_are_derived() {
        let grid = grid_file(ByteOrder::Little, false, 4, None);
        let mut q = Vec::new();
        for d in [2i32, 2, 3] {
            q.extend(d.to_le_bytes());
        }
        for v in [0.5f32, 0.0, 1e6, 0.0] {
            q.extend(v.to_le_bytes());
        }
        for (k, v) in [2.0f32, 6.0, 0.0, 8.0, 30.0].iter().enumerate() {
            for i in 0..12 {
                q.extend(if k == 0 && i == 3 { 0.0f32 } else { *v }.to_le_bytes());
            }
        }
        q.extend([0u8; 20]); // trailing bytes, fewer than one float32 block
        let mesh = read_bytes(&grid, "g", Some((&q, "q"))).unwrap();
        let speed = &mesh.field("velocity_magnitude").unwrap().values;
        assert!((speed[0] - 5.0).abs() < 1e-12);
        assert!(speed[3].is_nan());
        let pressure = &mesh.field("pressure").unwrap().values;
        assert!((pressure[0] - 0.4 * (30.0 - 0.5 * 100.0 / 2.0)).abs() < 1e-5);
        q.truncate(40);
        let e = read_bytes(&grid, "g", Some((&q, "q"))).unwrap_err();
        assert_eq!(e.file, "q");
    }

    #[test]
    fn absurd_headers_are_refused_without_allocating() {
        let mut file = Vec::new();
        for d in [i32::MAX, i32::MAX, i32::MAX] {
            file.extend(d.to_be_bytes());
        }
        file.extend([0u8; 64]);
        let e = read_bytes(&file, "g", None).unwrap_err();
        assert!(e.message.contains("fit no such layout"), "{e}");
        let e = read_bytes(&[], "g", None).unwrap_err();
        assert!(e.message.contains("fit no such layout"), "{e}");
    }
}
