//! The input: points, tetrahedra and the scalar fields defined on them.
//!
//! Coordinates and scalars are stored as `f64`. The paper measured a 32-bit and a 64-bit build; we keep
//! one precision because the walk's exact predicates and the integrator want `f64` anyway, and points
//! are a small share of the memory (about 0.2 points per tetrahedron on curvilinear grids, so 5 bytes per
//! tet), which is dominated by the cell and adjacency arrays (32 bytes per tet).

use crate::error::MeshError;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// A vertex index. `u32` halves the memory of the cell arrays; meshes are limited to 2^31 cells and
/// 2^32 - 1 points (checked on construction).
pub type VertexId = u32;
/// A tetrahedron index.
pub type CellId = u32;

/// Where a field's values live.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Association {
    /// One value per point, interpolated linearly inside each tetrahedron.
    Point,
    /// One value per cell, constant inside it (rendered without interpolation across cells).
    Cell,
}

/// A named scalar field. `NaN` values are allowed: a segment that meets one is transparent.
#[derive(Clone, Debug, PartialEq)]
pub struct Field {
    pub name: String,
    pub association: Association,
    pub values: Vec<f64>,
}

impl Field {
    pub fn point(name: impl Into<String>, values: Vec<f64>) -> Self {
        Field { name: name.into(), association: Association::Point, values }
    }
    pub fn cell(name: impl Into<String>, values: Vec<f64>) -> Self {
        Field { name: name.into(), association: Association::Cell, values }
    }

    /// The smallest and largest finite value, or `None` when there is none.
    pub fn finite_range(&self) -> Option<(f64, f64)> {
        let mut range: Option<(f64, f64)> = None;
        for &v in self.values.iter().filter(|v| v.is_finite()) {
            range = Some(match range {
                None => (v, v),
                Some((lo, hi)) => (lo.min(v), hi.max(v)),
            });
        }
        range
    }
}

/// A validated tetrahedral mesh: every index in range, every coordinate finite, every field the right
/// length. Orientation does not matter (the walk never uses it) and zero-volume cells are allowed.
#[derive(Clone, Debug)]
pub struct Mesh {
    points: Vec<[f64; 3]>,
    tets: Vec<[VertexId; 4]>,
    fields: Vec<Field>,
    /// Bounds of the points that cells use, computed once (the arrays never change after validation).
    bounds: Bounds,
    /// Changes whenever the fields do, so that what is derived from a field (a scene's cached point
    /// gradients) can tell it is still current.
    revision: u64,
}

/// A source of revisions no two meshes or field changes share (the value only tells "changed").
fn next_revision() -> u64 {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

/// Axis-aligned bounds of the points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Bounds {
    pub fn center(&self) -> [f64; 3] {
        [0, 1, 2].map(|i| 0.5 * (self.min[i] + self.max[i]))
    }
    pub fn diagonal(&self) -> f64 {
        (0..3).map(|i| (self.max[i] - self.min[i]).powi(2)).sum::<f64>().sqrt()
    }
}

impl Mesh {
    /// Builds a mesh, checking indices and coordinates. Errors name the offending cell or point.
    pub fn new(points: Vec<[f64; 3]>, tets: Vec<[VertexId; 4]>) -> Result<Mesh, MeshError> {
        if points.len() >= u32::MAX as usize {
            return Err(MeshError::TooManyPoints(points.len()));
        }
        if tets.len() > (1usize << 31) {
            return Err(MeshError::TooManyCells(tets.len()));
        }
        if tets.is_empty() {
            return Err(MeshError::Empty);
        }
        // The checks run on all cores (a file reader's mesh has millions of cells); each finds the first
        // offender, as a sequential scan would.
        if let Some(i) = points.par_iter().position_first(|p| p.iter().any(|c| !c.is_finite())) {
            return Err(MeshError::NonFinitePoint { point: i, coords: points[i] });
        }
        // One pass over the cells checks them and marks the points they use, for the bounds.
        let n = points.len() as u64;
        let bad = |t: &[VertexId; 4]| {
            t.iter().any(|&v| v as u64 >= n)
                || t[0] == t[1]
                || t[0] == t[2]
                || t[0] == t[3]
                || t[1] == t[2]
                || t[1] == t[3]
                || t[2] == t[3]
        };
        let bounds = match used_points(points.len(), &tets, bad) {
            Ok(used) => bounds_of_used(&points, &used),
            Err(c) => {
                let tet = tets[c];
                if let Some(&v) = tet.iter().find(|&&v| v as u64 >= n) {
                    return Err(MeshError::IndexOutOfRange { cell: c, index: v as u64, points: points.len() });
                }
                return Err(MeshError::RepeatedVertex { cell: c, vertices: tet });
            }
        };
        Ok(Mesh { points, tets, fields: Vec::new(), bounds, revision: next_revision() })
    }

    /// A mesh from parts already known to be valid (a permutation of a valid mesh).
    pub(crate) fn from_valid_parts(points: Vec<[f64; 3]>, tets: Vec<[VertexId; 4]>, fields: Vec<Field>) -> Mesh {
        let bounds = used_bounds(&points, &tets);
        Mesh { points, tets, fields, bounds, revision: next_revision() }
    }

    /// The mesh's arrays, for code that rebuilds it.
    pub(crate) fn into_parts(self) -> (Vec<[f64; 3]>, Vec<[VertexId; 4]>, Vec<Field>) {
        let Mesh { points, tets, fields, .. } = self;
        (points, tets, fields)
    }

    /// Adds a field, checking that it has one value per point or per cell. A field with the same name
    /// replaces the old one.
    pub fn add_field(&mut self, field: Field) -> Result<(), MeshError> {
        let expected = match field.association {
            Association::Point => self.points.len(),
            Association::Cell => self.tets.len(),
        };
        if field.values.len() != expected {
            return Err(MeshError::FieldLength {
                name: field.name,
                association: field.association,
                expected,
                found: field.values.len(),
            });
        }
        self.fields.retain(|f| f.name != field.name);
        self.fields.push(field);
        self.revision = next_revision();
        Ok(())
    }

    /// Keeps only the fields for which `keep` is true (a renderer that needs one field frees the rest).
    pub fn retain_fields(&mut self, keep: impl FnMut(&Field) -> bool) {
        self.fields.retain(keep);
        self.revision = next_revision();
    }

    pub fn with_field(mut self, field: Field) -> Result<Mesh, MeshError> {
        self.add_field(field)?;
        Ok(self)
    }

    pub fn points(&self) -> &[[f64; 3]] {
        &self.points
    }
    pub fn tets(&self) -> &[[VertexId; 4]] {
        &self.tets
    }
    pub fn fields(&self) -> &[Field] {
        &self.fields
    }

    /// The field called `name`, or an error listing the fields there are.
    pub fn field(&self, name: &str) -> Result<&Field, MeshError> {
        self.fields.iter().find(|f| f.name == name).ok_or_else(|| MeshError::NoSuchField {
            name: name.to_string(),
            available: self.fields.iter().map(|f| f.name.clone()).collect(),
        })
    }

    /// The field to render when the user names none: the first one, if any.
    pub fn default_field(&self) -> Option<&Field> {
        self.fields.first()
    }

    pub fn bounds(&self) -> Bounds {
        self.bounds
    }

    /// Identifies the mesh's current fields: it changes whenever a field is added, replaced or removed
    /// (and differs between meshes built separately), so a value derived from a field can be cached
    /// against it.
    pub fn revision(&self) -> u64 {
        self.revision
    }

    /// Six times the signed volume of cell `c` (positive when vertex 3 sees 0, 1, 2 counter-clockwise).
    pub fn signed_volume6(&self, c: usize) -> f64 {
        let [a, b, cc, d] = self.tets[c].map(|v| self.points[v as usize]);
        let sub = |p: [f64; 3], q: [f64; 3]| [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
        let (u, v, w) = (sub(b, a), sub(cc, a), sub(d, a));
        u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) + u[2] * (v[0] * w[1] - v[1] * w[0])
    }

    /// Whether cell `c` has exactly zero volume (its four points coplanar, by Shewchuk's exact `orient3d`,
    /// not an epsilon).
    pub fn is_flat(&self, c: usize) -> bool {
        let coord = |v: VertexId| {
            let p = self.points[v as usize];
            robust::Coord3D { x: p[0], y: p[1], z: p[2] }
        };
        let [a, b, cc, d] = self.tets[c];
        robust::orient3d(coord(a), coord(b), coord(cc), coord(d)) == 0.0
    }

    /// The mesh without the cells in `dropped` (sorted ids, no repeats): the other cells keep their order
    /// and are numbered on from 0, cell fields follow them, points stay as they are (bounds are those of
    /// the points still used). Fails only when no cell is left.
    pub(crate) fn without_cells(self, dropped: &[crate::mesh::CellId]) -> Result<Mesh, MeshError> {
        let (points, tets, fields) = self.into_parts();
        let mut keep = vec![true; tets.len()];
        for &c in dropped {
            keep[c as usize] = false;
        }
        let tets: Vec<[VertexId; 4]> = tets.into_iter().zip(&keep).filter(|(_, &k)| k).map(|(t, _)| t).collect();
        if tets.is_empty() {
            return Err(MeshError::Empty);
        }
        let fields = fields
            .into_iter()
            .map(|f| match f.association {
                Association::Point => f,
                Association::Cell => {
                    let values = f.values.into_iter().zip(&keep).filter(|(_, &k)| k).map(|(v, _)| v).collect();
                    Field { values, ..f }
                }
            })
            .collect();
        Ok(Mesh::from_valid_parts(points, tets, fields))
    }

    /// Bytes held by the mesh's arrays (points, cells, fields).
    pub fn memory_bytes(&self) -> usize {
        self.points.len() * 24 + self.tets.len() * 16 + self.fields.iter().map(|f| f.values.len() * 8).sum::<usize>()
    }
}

/// Bounds of the points used by cells (unused points do not count). Marking used points first keeps the
/// pass over points sequential, which matters when the cells number their vertices at random.
fn used_bounds(points: &[[f64; 3]], tets: &[[VertexId; 4]]) -> Bounds {
    let used = used_points(points.len(), tets, |_| false).expect("no cell is refused");
    bounds_of_used(points, &used)
}

/// Which of `n_points` points the cells use, marked on all cores; or the first cell that `refuse`s
/// (looked at before it is marked: a refused cell may point past the points).
fn used_points(
    n_points: usize,
    tets: &[[VertexId; 4]],
    refuse: impl Fn(&[VertexId; 4]) -> bool + Sync,
) -> Result<Vec<AtomicBool>, usize> {
    let used: Vec<AtomicBool> = (0..n_points).map(|_| AtomicBool::new(false)).collect();
    // Every write stores `true`, so plain relaxed stores suffice.
    let refused = tets.par_chunks(CHECK_CHUNK).enumerate().find_map_first(|(k, chunk)| {
        for (i, tet) in chunk.iter().enumerate() {
            if refuse(tet) {
                return Some(k * CHECK_CHUNK + i);
            }
            tet.iter().for_each(|&v| used[v as usize].store(true, Ordering::Relaxed));
        }
        None
    });
    match refused {
        Some(c) => Err(c),
        None => Ok(used),
    }
}

/// The bounds of the points marked `used`. min and max are exact, so they do not depend on how the
/// points are shared out among the cores.
fn bounds_of_used(points: &[[f64; 3]], used: &[AtomicBool]) -> Bounds {
    let empty = Bounds { min: [f64::INFINITY; 3], max: [f64::NEG_INFINITY; 3] };
    let grow = |b: &mut Bounds, min: &[f64; 3], max: &[f64; 3]| {
        for i in 0..3 {
            b.min[i] = b.min[i].min(min[i]);
            b.max[i] = b.max[i].max(max[i]);
        }
    };
    points
        .par_chunks(CHECK_CHUNK)
        .zip(used.par_chunks(CHECK_CHUNK))
        .map(|(points, used)| {
            let mut b = empty;
            for (p, _) in points.iter().zip(used).filter(|(_, u)| u.load(Ordering::Relaxed)) {
                grow(&mut b, p, p);
            }
            b
        })
        .reduce(
            || empty,
            |mut a, b| {
                grow(&mut a, &b.min, &b.max);
                a
            },
        )
}

/// Cells or points per task of the checks above: enough to outweigh handing them out.
const CHECK_CHUNK: usize = 1 << 14;
