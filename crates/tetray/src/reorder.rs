//! Spatial reordering of points and cells (part of Prep I), for memory locality of the walk.
//!
//! A ray visits cells that are neighbours in space. When the file numbers points and cells in an order
//! unrelated to space (unstructured generators, partitioners, concatenated blocks), consecutive steps
//! touch memory far apart and the walk waits on cache misses. Renumbering both along a Morton (Z-order)
//! curve puts cells that are close in space close in memory. The image does not depend on the numbering
//! (edge signs are exact, and ties are broken from coordinates only), except for rounding in the last
//! bits of distances and interpolation weights.

use crate::error::MeshError;
use crate::mesh::{Association, Field, Mesh, VertexId};
use rayon::prelude::*;

/// The renumbering applied: `points[new] = old` and `cells[new] = old`, and the time it took.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Reordering {
    pub points: Vec<u32>,
    pub cells: Vec<u32>,
    pub time: std::time::Duration,
}

impl Reordering {
    /// Takes the cells `dropped` (sorted ids in the new numbering) out of the renumbering: `cells` then
    /// maps the remaining new cells, numbered on from 0, to the old ones without the dropped, also numbered
    /// on from 0 in their old order. Returns the dropped cells' old ids, sorted.
    pub fn drop_cells(&mut self, dropped: &[u32]) -> Vec<u32> {
        let mut old_dropped = vec![false; self.cells.len()];
        let mut dropped_old_ids: Vec<u32> = dropped.iter().map(|&new| self.cells[new as usize]).collect();
        for &old in &dropped_old_ids {
            old_dropped[old as usize] = true;
        }
        // The rank of each kept old cell among the kept ones.
        let mut rank = vec![0u32; self.cells.len()];
        let mut kept = 0u32;
        for (old, &gone) in old_dropped.iter().enumerate() {
            rank[old] = kept;
            kept += u32::from(!gone);
        }
        self.cells =
            self.cells.iter().filter(|&&old| !old_dropped[old as usize]).map(|&old| rank[old as usize]).collect();
        dropped_old_ids.sort_unstable();
        dropped_old_ids
    }

    /// `field` (in the numbering before the reordering, without dropped cells) in the new numbering:
    /// `values[new] = old_values[points[new]]` (or `cells[new]`), as the reordered mesh's own fields
    /// are. A field of another length than the renumbering is returned unchanged (the caller checks
    /// lengths: [`crate::Scene::replace_fields`]).
    pub fn apply_to_field(&self, field: Field) -> Field {
        let order = match field.association {
            Association::Point => &self.points,
            Association::Cell => &self.cells,
        };
        if order.len() != field.values.len() {
            return field;
        }
        let values = order.iter().map(|&old| field.values[old as usize]).collect();
        Field { values, ..field }
    }

    /// `error` (from the renumbered mesh) with its point and cell ids in the original numbering, so that
    /// it names the places in the file; lists of ids are sorted, as the topology reports them.
    pub fn error_in_original_numbering(&self, error: MeshError) -> MeshError {
        let point = |v: u32| self.points.get(v as usize).copied().unwrap_or(v);
        let cell = |c: u32| self.cells.get(c as usize).copied().unwrap_or(c);
        match error {
            MeshError::NonManifoldFace { vertices, count, cells } => {
                let mut vertices = vertices.map(point);
                vertices.sort_unstable();
                let mut cells: Vec<u32> = cells.into_iter().map(cell).collect();
                cells.sort_unstable();
                MeshError::NonManifoldFace { vertices, count, cells }
            }
            MeshError::NonFinitePoint { point: p, coords } => {
                MeshError::NonFinitePoint { point: point(p as u32) as usize, coords }
            }
            MeshError::IndexOutOfRange { cell: c, index, points } => {
                MeshError::IndexOutOfRange { cell: cell(c as u32) as usize, index, points }
            }
            MeshError::RepeatedVertex { cell: c, vertices } => {
                MeshError::RepeatedVertex { cell: cell(c as u32) as usize, vertices: vertices.map(point) }
            }
            other => other,
        }
    }
}

/// Spreads the low 21 bits of `x` to every third bit.
#[inline]
fn spread(x: u64) -> u64 {
    let mut x = x & 0x1f_ffff;
    x = (x | (x << 32)) & 0x1f00000000ffff;
    x = (x | (x << 16)) & 0x1f0000ff0000ff;
    x = (x | (x << 8)) & 0x100f00f00f00f00f;
    x = (x | (x << 4)) & 0x10c30c30c30c30c3;
    (x | (x << 2)) & 0x1249249249249249
}

/// The 63-bit Morton code of `p` in a grid of 2^21 cells per axis over `[min, min + size]`.
#[inline]
fn morton(p: [f64; 3], min: [f64; 3], scale: [f64; 3]) -> u64 {
    let q = |k: usize| (((p[k] - min[k]) * scale[k]).clamp(0.0, 2_097_151.0)) as u64;
    spread(q(0)) | (spread(q(1)) << 1) | (spread(q(2)) << 2)
}

/// Sort keys: the top 32 bits of the Morton code above the 32-bit index (8 bytes a key instead of 16; 32
/// bits of the curve still separate 2^32 positions, far finer than any cache cares about).
#[inline]
fn key(code: u64, index: usize) -> u64 {
    ((code >> 31) << 32) | index as u64
}

/// The mesh renumbered along a Morton curve: points by their position, cells by their lowest point. Fields
/// follow their points or cells. Returns the renumbering so that callers can map ids back. Consumes the
/// mesh so that each old array is freed as soon as its new one exists.
pub fn reorder(mesh: Mesh) -> (Mesh, Reordering) {
    // Without a flag nothing can cancel it.
    reorder_cancellable(mesh, None).expect("not cancellable")
}

/// [`reorder`], stopping between its passes once `cancel` is set (the mesh is then gone).
pub fn reorder_cancellable(
    mesh: Mesh,
    cancel: Option<&std::sync::atomic::AtomicBool>,
) -> Result<(Mesh, Reordering), crate::render::Cancelled> {
    let check = || crate::render::check_cancel(cancel);
    let start = std::time::Instant::now();
    let bounds = mesh.bounds();
    let scale: [f64; 3] = [0, 1, 2].map(|k| {
        let size = bounds.max[k] - bounds.min[k];
        if size > 0.0 {
            2_097_151.0 / size
        } else {
            0.0
        }
    });
    let (points, tets, fields) = mesh.into_parts();
    let low_index = |k: u64| (k & 0xffff_ffff) as u32;

    let mut keys: Vec<u64> =
        points.par_iter().enumerate().map(|(i, &p)| key(morton(p, bounds.min, scale), i)).collect();
    check()?;
    keys.par_sort_unstable();
    check()?;
    let point_old: Vec<u32> = keys.par_iter().map(|&k| low_index(k)).collect();
    drop(keys);
    let mut point_new = vec![0u32; points.len()];
    for (new, &old) in point_old.iter().enumerate() {
        point_new[old as usize] = new as u32;
    }

    // Cells follow their lowest renumbered vertex: as local as their centroids' curve order, and it reads a
    // 4-byte table instead of the cells' 24-byte points (this pass is bound by memory latency).
    let mut keys: Vec<u64> = tets
        .par_iter()
        .enumerate()
        .map(|(c, tet)| (u64::from(tet.iter().map(|&v| point_new[v as usize]).min().unwrap_or(0)) << 32) | c as u64)
        .collect();
    check()?;
    keys.par_sort_unstable();
    check()?;
    let cell_old: Vec<u32> = keys.par_iter().map(|&k| low_index(k)).collect();
    drop(keys);

    let new_points: Vec<[f64; 3]> = point_old.par_iter().map(|&old| points[old as usize]).collect();
    drop(points);
    check()?;
    let new_tets: Vec<[VertexId; 4]> =
        cell_old.par_iter().map(|&old| tets[old as usize].map(|v| point_new[v as usize])).collect();
    drop(tets);
    check()?;
    let fields = fields
        .into_iter()
        .map(|f| {
            let old: &[u32] = match f.association {
                Association::Point => &point_old,
                Association::Cell => &cell_old,
            };
            let values = old.par_iter().map(|&o| f.values[o as usize]).collect();
            Field { name: f.name, association: f.association, values }
        })
        .collect();
    // A permutation of a valid mesh is valid: no need to check it again.
    let reordered = Mesh::from_valid_parts(new_points, new_tets, fields);
    Ok((reordered, Reordering { points: point_old, cells: cell_old, time: start.elapsed() }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morton_interleaves_bits() {
        assert_eq!(spread(0b101), 0b1000001);
        assert_eq!(morton([1.0, 0.0, 0.0], [0.0; 3], [1.0; 3]), 1);
        assert_eq!(morton([0.0, 1.0, 0.0], [0.0; 3], [1.0; 3]), 2);
        assert_eq!(morton([0.0, 0.0, 1.0], [0.0; 3], [1.0; 3]), 4);
        assert_eq!(morton([3.0, 3.0, 3.0], [0.0; 3], [1.0; 3]), 63);
    }

    #[test]
    fn reordering_is_a_permutation_that_keeps_cells_and_fields() {
        // A randomly numbered grid: the reordering must keep every cell (as a set of positions) with its
        // values, and put spatial neighbours closer in memory than the shuffled order did.
        let dims = [8usize, 7, 6];
        let mut points = Vec::new();
        for k in 0..=dims[2] {
            for j in 0..=dims[1] {
                for i in 0..=dims[0] {
                    points.push([i as f64, j as f64 * 1.5, k as f64 * 0.5]);
                }
            }
        }
        let tets = crate::structured::structured_tets(dims, |_, _, _| true);
        // Shuffle point and cell numbering with a fixed permutation.
        let n = points.len();
        let perm: Vec<usize> = (0..n).map(|i| (i * 7919) % n).collect();
        assert_eq!(
            {
                let mut p = perm.clone();
                p.sort();
                p
            },
            (0..n).collect::<Vec<_>>()
        );
        let mut inverse = vec![0; n];
        for (new, &old) in perm.iter().enumerate() {
            inverse[old] = new;
        }
        let shuffled_points: Vec<[f64; 3]> = perm.iter().map(|&old| points[old]).collect();
        let mut shuffled_tets: Vec<[u32; 4]> = tets.iter().map(|t| t.map(|v| inverse[v as usize] as u32)).collect();
        shuffled_tets.reverse();
        let values: Vec<f64> = shuffled_points.iter().map(|p| p[0] + 10.0 * p[1] + 100.0 * p[2]).collect();
        let cell_values: Vec<f64> = (0..shuffled_tets.len()).map(|c| c as f64).collect();
        let mesh = Mesh::new(shuffled_points, shuffled_tets)
            .unwrap()
            .with_field(Field::point("p", values))
            .unwrap()
            .with_field(Field::cell("c", cell_values))
            .unwrap();
        let (reordered, map) = reorder(mesh.clone());
        assert_eq!(reordered.points().len(), mesh.points().len());
        assert_eq!(reordered.tets().len(), mesh.tets().len());
        for (new, &old) in map.points.iter().enumerate() {
            assert_eq!(reordered.points()[new], mesh.points()[old as usize]);
            assert_eq!(reordered.field("p").unwrap().values[new], mesh.field("p").unwrap().values[old as usize]);
        }
        for (new, &old) in map.cells.iter().enumerate() {
            let positions = |m: &Mesh, c: usize| {
                let mut p: Vec<[u64; 3]> =
                    m.tets()[c].iter().map(|&v| m.points()[v as usize].map(f64::to_bits)).collect();
                p.sort();
                p
            };
            assert_eq!(positions(&reordered, new), positions(&mesh, old as usize));
            assert_eq!(reordered.field("c").unwrap().values[new], old as f64);
        }
        // Locality: the mean index distance between a cell's vertices shrinks.
        let spread_of = |m: &Mesh| {
            m.tets().iter().map(|t| (t.iter().max().unwrap() - t.iter().min().unwrap()) as f64).sum::<f64>()
                / m.tets().len() as f64
        };
        assert!(spread_of(&reordered) < 0.75 * spread_of(&mesh), "{} vs {}", spread_of(&reordered), spread_of(&mesh));
    }

    #[test]
    fn topology_errors_name_the_original_points_and_cells() {
        // Three tets on the face (1, 2, 3), whose points lie far from the others so that the renumbering
        // moves them past the apexes; the error must name the file's ids either way.
        let points = vec![
            [-1.0, -1.0, -1.0],
            [9.0, 9.0, 8.0],
            [8.0, 9.0, 9.0],
            [9.0, 8.0, 9.0],
            [0.0, 0.0, 0.5],
            [0.5, 0.0, 0.0],
        ];
        let tets = vec![[5, 1, 2, 3], [0, 1, 2, 3], [4, 1, 2, 3]];
        let mesh = Mesh::new(points, tets).unwrap();
        let (_, map) = reorder(mesh.clone());
        assert_ne!(map.points, (0..6).collect::<Vec<u32>>(), "the example should be renumbered");
        let expected = "face (1, 2, 3) is shared by 3 cells (0, 1, 2); a face can be shared by at most two";
        assert_eq!(crate::Scene::new(mesh.clone()).err().unwrap().to_string(), expected);
        assert_eq!(crate::Scene::new_reordered(mesh).err().unwrap().to_string(), expected);
    }
}
