//! PLOT3D whole-file binary grids (`.x`, `.xyz`, `.bin`, ...) and solutions (`.q`).
//!
//! The format has no magic number, so the layout is found by trying each one: byte order (big or little
//! endian), Fortran record markers (4-byte lengths around each record) or none, a leading block count or
//! none, float32 or float64, IBLANK or none. A layout fits when the dims it reads are plausible and the
//! size it implies matches the file (checked record markers decide at once). Trailing bytes after the
//! expected size are tolerated when they are fewer than one float32 block (the Blunt Fin Q file has 484
//! trailing zero bytes); an exact fit is preferred.
//!
//! The grid (x, y, z blocks, i fastest) is split into 5 tetrahedra per hexahedron by
//! [`tetray::structured::structured_tets`]; with IBLANK, a hexahedron is dropped when any of its 8 points
//! has IBLANK 0. The Q file's five variables (rho, rho u, rho v, rho w, e) become the fields `density`,
//! `momentum_x`, `momentum_y`, `momentum_z`, `energy`, plus `velocity_magnitude` = |rho u| / rho and
//! `pressure` = (gamma - 1) (e - |rho u|^2 / (2 rho)) with gamma = 1.4. Where rho is 0 the derived fields
//! are NaN.
//!
//! Not supported: multi-grid files with more than one block, 2D grids, ASCII (formatted) files.

use crate::error::ReadError;
use crate::numeric::{decode, ByteOrder, ScalarType};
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
    let layout = detect_grid(xyz, xyz_name)?;
    let n = layout.points();
    let [ni, nj, nk] = layout.dims;
    let hexes = (ni - 1) as u64 * (nj - 1) as u64 * (nk - 1) as u64;
    if hexes == 0 {
        return Err(ReadError::at_byte(
            xyz_name,
            0,
            format!("the grid is {ni} x {nj} x {nk} points, which has no hexahedra"),
        ));
    }
    if hexes.saturating_mul(5) > 1 << 31 {
        return Err(ReadError::at_byte(
            xyz_name,
            0,
            format!("the grid's {hexes} hexahedra make more than 2^31 tetrahedra"),
        ));
    }
    let real = if layout.real == 4 { ScalarType::F32 } else { ScalarType::F64 };
    let block = n * layout.real;
    let coordinates: Vec<Vec<f64>> = (0..3)
        .map(|axis| decode(&xyz[layout.data + axis * block..layout.data + (axis + 1) * block], real, layout.order))
        .collect();
    let mut points = Vec::with_capacity(n);
    let columns = coordinates[0].iter().zip(&coordinates[1]).zip(&coordinates[2]);
    for (i, ((&x, &y), &z)) in columns.enumerate() {
        let p = [x, y, z];
        if let Some(axis) = p.iter().position(|c| !c.is_finite()) {
            let at = layout.data + axis * block + i * layout.real;
            return Err(ReadError::at_byte(
                xyz_name,
                at as u64,
                format!("point {i} has a non-finite coordinate {p:?}"),
            ));
        }
        points.push(p);
    }
    drop(coordinates);
    let iblank: Option<Vec<f64>> = layout.iblank.then(|| {
        let start = layout.data + 3 * block;
        decode(&xyz[start..start + 4 * n], ScalarType::I32, layout.order)
    });
    let tets = structured_tets(layout.dims, |i, j, k| {
        let Some(iblank) = &iblank else { return true };
        (0..8).all(|c| iblank[(i + (c & 1)) + ni * ((j + ((c >> 1) & 1)) + nj * (k + (c >> 2)))] != 0.0)
    });
    if tets.is_empty() {
        return Err(ReadError::at_byte(
            xyz_name,
            (layout.data + 3 * block) as u64,
            "IBLANK removes every hexahedron of the grid",
        ));
    }
    let mut report = ReadReport::default();
    report.cell_counts.push(("hexahedron".to_string(), tets.len() / 5));
    let mut mesh = Mesh::new(points, tets).map_err(|e| ReadError::at_byte(xyz_name, 0, e.to_string()))?;
    if let Some((q_bytes, q_name)) = q {
        for field in read_solution(q_bytes, q_name, &layout)? {
            mesh.add_field(field).map_err(|e| ReadError::at_byte(q_name, 0, e.to_string()))?;
        }
    }
    Ok((mesh, report))
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct GridLayout {
    order: ByteOrder,
    markers: bool,
    block_count: bool,
    dims: [usize; 3],
    /// Bytes per real: 4 or 8.
    real: usize,
    iblank: bool,
    /// Offset of the x block.
    data: usize,
    /// Size of the file this layout implies.
    expected: u64,
}

impl GridLayout {
    fn points(&self) -> usize {
        self.dims.iter().product()
    }
}

enum Candidate {
    Grid(GridLayout),
    /// A multi-grid file with this many blocks.
    Multi(u64),
    /// A 2D grid.
    TwoD([u64; 2]),
}

fn int_at(b: &[u8], offset: usize, order: ByteOrder) -> Option<i64> {
    crate::numeric::value_at(b, offset, ScalarType::I32, order).map(|v| v as i64)
}

/// `k` plausible dims (each at least 1) at `offset`, with their product, when the product of the dims
/// could fit in a file of `len` bytes.
fn dims_at<const K: usize>(b: &[u8], offset: usize, order: ByteOrder) -> Option<([u64; K], u64)> {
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
    (product.checked_mul(4 * K as u64)? <= b.len() as u64).then_some((dims, product))
}

const KINDS: [(usize, bool); 4] = [(4, false), (4, true), (8, false), (8, true)];

fn grid_candidates(b: &[u8]) -> Vec<Candidate> {
    let len = b.len() as u64;
    let mut out = Vec::new();
    for order in [ByteOrder::Big, ByteOrder::Little] {
        let grid = |markers, block_count, dims: [u64; 3], real, iblank, data: usize, expected| {
            Candidate::Grid(GridLayout {
                order,
                markers,
                block_count,
                dims: dims.map(|d| d as usize),
                real,
                iblank,
                data,
                expected,
            })
        };
        let per_point = |real: usize, iblank: bool| (3 * real + if iblank { 4 } else { 0 }) as u64;
        // No record markers, no block count: ni nj nk, then the data.
        if let Some((dims, n)) = dims_at::<3>(b, 0, order) {
            for (real, iblank) in KINDS {
                out.push(grid(false, false, dims, real, iblank, 12, 12 + n * per_point(real, iblank)));
            }
        }
        // No record markers, a block count first.
        if let Some(blocks) = int_at(b, 0, order).filter(|&nb| nb >= 1 && 4 + 12 * nb as u64 <= len) {
            if blocks == 1 {
                if let Some((dims, n)) = dims_at::<3>(b, 4, order) {
                    for (real, iblank) in KINDS {
                        out.push(grid(false, true, dims, real, iblank, 16, 16 + n * per_point(real, iblank)));
                    }
                }
            } else {
                let total = (0..blocks as usize)
                    .try_fold(0u64, |t, k| dims_at::<3>(b, 4 + 12 * k, order).and_then(|(_, n)| t.checked_add(n)));
                if let Some(total) = total {
                    for (real, iblank) in KINDS {
                        if 4 + 12 * blocks as u64 + total * per_point(real, iblank) == len {
                            out.push(Candidate::Multi(blocks as u64));
                        }
                    }
                }
            }
        }
        // Fortran record markers: each record is [length] data [length].
        let marker = |offset: usize| int_at(b, offset, order);
        let data_record = |dims: [u64; 3], n: u64, block_count: bool, at: usize, out: &mut Vec<Candidate>| {
            let Some(r) = marker(at).filter(|&r| r > 0) else { return };
            let r = r as u64;
            for (real, iblank) in KINDS {
                if r == n * per_point(real, iblank) && marker(at + 4 + r as usize) == Some(r as i64) {
                    out.push(grid(true, block_count, dims, real, iblank, at + 4, at as u64 + 8 + r));
                }
            }
        };
        if marker(0) == Some(12) && marker(16) == Some(12) {
            if let Some((dims, n)) = dims_at::<3>(b, 4, order) {
                data_record(dims, n, false, 20, &mut out);
            }
        }
        if marker(0) == Some(4) && marker(8) == Some(4) {
            if let Some(blocks) = marker(4).filter(|&nb| nb >= 1 && 16 + 12 * nb as u64 <= len) {
                let dims_record = 12 * blocks;
                if marker(12) == Some(dims_record) && marker(16 + dims_record as usize) == Some(dims_record) {
                    if blocks > 1 {
                        out.push(Candidate::Multi(blocks as u64));
                    } else if let Some((dims, n)) = dims_at::<3>(b, 16, order) {
                        data_record(dims, n, true, 32, &mut out);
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
    let grids = || candidates.iter().filter_map(|c| if let Candidate::Grid(g) = c { Some(*g) } else { None });
    if let Some(g) = grids().find(|g| g.markers).or_else(|| grids().find(|g| g.expected == len)) {
        return Ok(g);
    }
    for c in &candidates {
        match c {
            Candidate::Multi(blocks) => {
                return Err(ReadError::at_byte(
                    name,
                    0,
                    format!(
                    "this is a multi-grid PLOT3D file with {blocks} blocks; only single grids are supported for now"
                ),
                ))
            }
            Candidate::TwoD([ni, nj]) => {
                return Err(ReadError::at_byte(
                    name,
                    0,
                    format!("this is a 2D PLOT3D grid ({ni} x {nj}); only 3D grids can be read"),
                ))
            }
            Candidate::Grid(_) => {}
        }
    }
    // Tolerate trailing bytes, fewer than one float32 block, after the largest layout that fits.
    let tolerant =
        grids().filter(|g| g.expected < len && len - g.expected < 4 * g.points() as u64).max_by_key(|g| g.expected);
    tolerant.ok_or_else(|| {
        if let Some([ni, nj, nk]) = looks_like_solution(b) {
            return ReadError::at_byte(
                name,
                0,
                format!(
                    "expected a PLOT3D grid, found what looks like a solution (q) file for a {ni} x {nj} x {nk} grid: \
                     read the grid file and give this one as the q file"
                ),
            );
        }
        ReadError::at_byte(
            name,
            0,
            format!(
                "expected a 3D single-grid binary PLOT3D file (ni nj nk, then x, y, z as float32 or float64, optionally \
                 IBLANK, with or without Fortran record markers), found {len} bytes that fit no such layout ({})",
                describe_ints(b)
            ),
        )
    })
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

/// A Q file's layout: where the five variable blocks start and their precision.
struct QLayout {
    order: ByteOrder,
    real: usize,
    data: usize,
    expected: u64,
}

fn q_candidates(b: &[u8], grid: &GridLayout) -> Vec<QLayout> {
    let n = grid.points() as u64;
    let dims = grid.dims.map(|d| d as u64);
    let mut out = Vec::new();
    for order in [grid.order, if grid.order == ByteOrder::Big { ByteOrder::Little } else { ByteOrder::Big }] {
        let int = |offset| int_at(b, offset, order);
        let dims_match = |offset: usize| dims_at::<3>(b, offset, order).is_some_and(|(d, _)| d == dims);
        for block_count in [grid.block_count, !grid.block_count] {
            // No markers: [1] ni nj nk, fsmach alpha re time, then 5 blocks.
            let h = if block_count { 4 } else { 0 };
            if (!block_count || int(0) == Some(1)) && dims_match(h) {
                for real in [4usize, 8] {
                    let data = h + 12 + 4 * real;
                    out.push(QLayout { order, real, data, expected: data as u64 + 5 * n * real as u64 });
                }
            }
            // Markers: [4][1][4]  [12][dims][12]  [4r][4 reals][4r]  [5nr][data][5nr].
            let h = if block_count { 12 } else { 0 };
            let ok_prefix = !block_count || (int(0) == Some(4) && int(4) == Some(1) && int(8) == Some(4));
            if ok_prefix && int(h) == Some(12) && dims_match(h + 4) && int(h + 16) == Some(12) {
                let at = h + 20;
                if let Some(r) = int(at).filter(|&r| r == 16 || r == 32) {
                    let real = r as usize / 4;
                    if int(at + 4 + r as usize) == Some(r) {
                        let at = at + 8 + r as usize;
                        let size = 5 * n * real as u64;
                        if int(at) == Some(size as i64) {
                            out.push(QLayout { order, real, data: at + 4, expected: at as u64 + 8 + size });
                        }
                    }
                }
            }
        }
    }
    out
}

fn read_solution(b: &[u8], name: &str, grid: &GridLayout) -> Result<Vec<Field>, ReadError> {
    let len = b.len() as u64;
    let n = grid.points();
    let candidates = q_candidates(b, grid);
    let layout = candidates
        .iter()
        .find(|q| q.expected == len)
        .or_else(|| candidates.iter().filter(|q| q.expected < len && len - q.expected < 4 * n as u64).max_by_key(|q| q.expected))
        .ok_or_else(|| {
            let [ni, nj, nk] = grid.dims;
            let dims = grid.dims.map(|d| d as u64);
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
    let block = n * layout.real;
    let variable = |k: usize| decode(&b[layout.data + k * block..layout.data + (k + 1) * block], real, layout.order);
    let (rho, mx, my, mz, e) = (variable(0), variable(1), variable(2), variable(3), variable(4));
    let finite_or_nan = |v: f64| if v.is_finite() { v } else { f64::NAN };
    let mut speed = Vec::with_capacity(n);
    let mut pressure = Vec::with_capacity(n);
    for i in 0..n {
        let momentum2 = mx[i] * mx[i] + my[i] * my[i] + mz[i] * mz[i];
        speed.push(finite_or_nan(momentum2.sqrt() / rho[i]));
        pressure.push(finite_or_nan((GAMMA - 1.0) * (e[i] - 0.5 * momentum2 / rho[i])));
    }
    Ok(vec![
        Field::point("density", rho),
        Field::point("momentum_x", mx),
        Field::point("momentum_y", my),
        Field::point("momentum_z", mz),
        Field::point("energy", e),
        Field::point("velocity_magnitude", speed),
        Field::point("pressure", pressure),
    ])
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
