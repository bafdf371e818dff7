//! Which rank holds which cells, and each rank's own mesh.
//!
//! A partition is any map from cells to ranks: compositing is exact whatever its shape, so the shapes
//! here range from what a solver would give (a space-filling curve) to the worst a ray can meet (random
//! cells, thin stripes that a ray enters and leaves many times).

use tetray::{Field, Mesh, MeshError};

/// How [`partition`] shares the cells out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scheme {
    /// Contiguous runs of cells along a Morton curve through their centroids (compact parts).
    SpaceFillingCurve,
    /// Each cell to a rank drawn from a hash of its id and `seed` (every cell a part of its own, nearly).
    Random { seed: u64 },
    /// `stripes` slabs along x per rank, dealt out in turn (a ray crosses every rank many times).
    Striped { stripes: usize },
}

/// The rank of every cell of `mesh` among `ranks`.
pub fn partition(mesh: &Mesh, ranks: usize, scheme: Scheme) -> Vec<u32> {
    let n = mesh.tets().len();
    let ranks = ranks.max(1);
    let centroid = |c: usize| {
        let t = mesh.tets()[c];
        let p = t.map(|v| mesh.points()[v as usize]);
        [0, 1, 2].map(|k| 0.25 * (p[0][k] + p[1][k] + p[2][k] + p[3][k]))
    };
    // Cells in an order, then cut into `chunks` equal runs dealt out to the ranks in turn.
    let deal = |order: Vec<usize>, chunks: usize| {
        let mut owner = vec![0u32; n];
        for (i, &c) in order.iter().enumerate() {
            owner[c] = ((i * chunks / n.max(1)) % ranks) as u32;
        }
        owner
    };
    match scheme {
        Scheme::SpaceFillingCurve => {
            let b = mesh.bounds();
            let scale = [0, 1, 2].map(|k| {
                let extent = b.max[k] - b.min[k];
                if extent > 0.0 {
                    ((1u64 << 21) - 1) as f64 / extent
                } else {
                    0.0
                }
            });
            let mut keyed: Vec<(u64, usize)> = (0..n)
                .map(|c| {
                    let p = centroid(c);
                    let q = [0, 1, 2].map(|k| ((p[k] - b.min[k]) * scale[k]) as u64);
                    (spread(q[0]) | spread(q[1]) << 1 | spread(q[2]) << 2, c)
                })
                .collect();
            keyed.sort_unstable();
            deal(keyed.into_iter().map(|(_, c)| c).collect(), ranks)
        }
        Scheme::Random { seed } => (0..n).map(|c| (mix(c as u64 ^ mix(seed)) % ranks as u64) as u32).collect(),
        Scheme::Striped { stripes } => {
            let mut order: Vec<usize> = (0..n).collect();
            order.sort_by(|&a, &b| centroid(a)[0].total_cmp(&centroid(b)[0]));
            deal(order, ranks * stripes.max(1))
        }
    }
}

/// The cells of `mesh` that `owner` gives to `rank`, with the points they use and every field's values
/// there. Points keep their relative order (the new numbering increases with the old), so the walk's
/// edges, oriented by vertex id, have the same orientation on every rank.
pub fn extract(mesh: &Mesh, owner: &[u32], rank: u32) -> Result<Mesh, MeshError> {
    let mut used = vec![false; mesh.points().len()];
    let cells: Vec<usize> = (0..mesh.tets().len()).filter(|&c| owner[c] == rank).collect();
    for &c in &cells {
        for v in mesh.tets()[c] {
            used[v as usize] = true;
        }
    }
    let mut new_id = vec![u32::MAX; used.len()];
    let mut points = Vec::new();
    for (v, _) in used.iter().enumerate().filter(|(_, &u)| u) {
        new_id[v] = points.len() as u32;
        points.push(mesh.points()[v]);
    }
    let tets = cells.iter().map(|&c| mesh.tets()[c].map(|v| new_id[v as usize])).collect();
    let mut part = Mesh::new(points, tets)?;
    for field in mesh.fields() {
        let values = match field.association {
            tetray::Association::Point => field.values.iter().zip(&used).filter(|(_, &u)| u).map(|(&x, _)| x).collect(),
            tetray::Association::Cell => cells.iter().map(|&c| field.values[c]).collect(),
        };
        part.add_field(Field { name: field.name.clone(), association: field.association, values })?;
    }
    Ok(part)
}

/// The bits of `x` (21 of them) spread to every third bit.
fn spread(x: u64) -> u64 {
    let mut x = x & 0x1f_ffff;
    x = (x | x << 32) & 0x1f00000000ffff;
    x = (x | x << 16) & 0x1f0000ff0000ff;
    x = (x | x << 8) & 0x100f00f00f00f00f;
    x = (x | x << 4) & 0x10c30c30c30c30c3;
    (x | x << 2) & 0x1249249249249249
}

/// A 64-bit mixing function (splitmix64's finaliser).
fn mix(mut x: u64) -> u64 {
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d049bb133111eb);
    x ^ (x >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mesh() -> Mesh {
        tetray::structured::default_dataset_with_size([7, 6, 5])
    }

    #[test]
    fn every_scheme_uses_every_rank_and_extracts_all_cells_once() {
        let mesh = mesh();
        for scheme in [Scheme::SpaceFillingCurve, Scheme::Random { seed: 7 }, Scheme::Striped { stripes: 3 }] {
            for ranks in 1..=4 {
                let owner = partition(&mesh, ranks, scheme);
                let mut total = 0;
                for r in 0..ranks as u32 {
                    let part = extract(&mesh, &owner, r).unwrap();
                    assert!(!part.tets().is_empty(), "{scheme:?}: rank {r} of {ranks} holds nothing");
                    total += part.tets().len();
                    // Same cells as the original, point for point, and fields that follow them.
                    let first = owner.iter().position(|&o| o == r).unwrap();
                    let original = mesh.tets()[first].map(|v| mesh.points()[v as usize]);
                    assert_eq!(part.tets()[0].map(|v| part.points()[v as usize]), original);
                    assert_eq!(part.fields().len(), mesh.fields().len());
                }
                assert_eq!(total, mesh.tets().len());
            }
        }
    }

    #[test]
    fn stripes_deal_slabs_in_turn() {
        let mesh = mesh();
        let owner = partition(&mesh, 2, Scheme::Striped { stripes: 4 });
        // Along x the owner changes 2 * 4 - 1 times.
        let mut order: Vec<usize> = (0..mesh.tets().len()).collect();
        let cx = |c: usize| mesh.tets()[c].iter().map(|&v| mesh.points()[v as usize][0]).sum::<f64>();
        order.sort_by(|&a, &b| cx(a).total_cmp(&cx(b)));
        let changes = order.windows(2).filter(|w| owner[w[0]] != owner[w[1]]).count();
        assert_eq!(changes, 7);
    }

    #[test]
    fn spread_interleaves() {
        assert_eq!(spread(0b111), 0b1001001);
        assert_eq!(spread(1 << 20), 1 << 60);
    }
}
