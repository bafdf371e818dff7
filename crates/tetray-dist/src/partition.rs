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
    /// METIS's k-way partition of the cells' dual graph (cells joined by their shared faces): compact
    /// parts with few faces between them, what a graph partitioner gives a solver (feature `metis`).
    #[cfg(feature = "metis")]
    Metis,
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
        #[cfg(feature = "metis")]
        Scheme::Metis => metis_parts(mesh, ranks),
    }
}

/// [`Scheme::Metis`]: the dual graph in compressed rows, partitioned by METIS (vendored, built from
/// source by the `metis` crate). METIS seeds its own generator, so every rank gets the same parts.
#[cfg(feature = "metis")]
fn metis_parts(mesh: &Mesh, ranks: usize) -> Vec<u32> {
    let n = mesh.tets().len();
    if ranks == 1 || n <= ranks {
        return (0..n).map(|c| (c % ranks) as u32).collect();
    }
    // Each face's two cells: faces keyed by their sorted vertices.
    let mut faces: Vec<([u32; 3], u32)> = Vec::with_capacity(4 * n);
    for (c, t) in mesh.tets().iter().enumerate() {
        for skip in 0..4 {
            let mut f = [0u32; 3];
            let mut k = 0;
            for (i, &v) in t.iter().enumerate() {
                if i != skip {
                    f[k] = v;
                    k += 1;
                }
            }
            f.sort_unstable();
            faces.push((f, c as u32));
        }
    }
    faces.sort_unstable();
    let mut neighbours: Vec<Vec<metis::Idx>> = vec![Vec::new(); n];
    for pair in faces.windows(2) {
        if pair[0].0 == pair[1].0 {
            let (a, b) = (pair[0].1 as usize, pair[1].1 as usize);
            neighbours[a].push(b as metis::Idx);
            neighbours[b].push(a as metis::Idx);
        }
    }
    let mut xadj: Vec<metis::Idx> = Vec::with_capacity(n + 1);
    xadj.push(0);
    let mut adjncy = Vec::new();
    for list in &neighbours {
        adjncy.extend_from_slice(list);
        xadj.push(adjncy.len() as metis::Idx);
    }
    let mut part = vec![0 as metis::Idx; n];
    let parted = match metis::Graph::new(1, ranks as metis::Idx, &xadj, &adjncy) {
        Ok(graph) => graph.part_kway(&mut part).is_ok(),
        Err(_) => false,
    };
    match parted {
        true => part.into_iter().map(|p| p as u32).collect(),
        // METIS refuses only inputs this graph cannot be (it is symmetric, without self-loops): fall back
        // to compact parts rather than fail a frame.
        false => partition(mesh, ranks, Scheme::SpaceFillingCurve),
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

    fn schemes() -> Vec<Scheme> {
        let mut all = vec![Scheme::SpaceFillingCurve, Scheme::Random { seed: 7 }, Scheme::Striped { stripes: 3 }];
        #[cfg(feature = "metis")]
        all.push(Scheme::Metis);
        all
    }

    /// Faces between cells of different ranks.
    fn interface_faces(mesh: &Mesh, owner: &[u32]) -> usize {
        let topology = tetray::topology::Topology::build(mesh).unwrap();
        (0..mesh.tets().len())
            .flat_map(|c| (0..4).map(move |k| (c, k)))
            .filter(|&(c, k)| match topology.across(c as u32, k) {
                tetray::topology::Across::Cell(d) => owner[c] != owner[d as usize],
                tetray::topology::Across::Boundary(_) => false,
            })
            .count()
            / 2
    }

    #[cfg(feature = "metis")]
    #[test]
    fn metis_cuts_fewer_faces_than_the_curve_and_far_fewer_than_random() {
        let mesh = tetray::structured::default_dataset_with_size([14, 12, 10]);
        for ranks in [2, 3, 4, 8] {
            let cut = |scheme| interface_faces(&mesh, &partition(&mesh, ranks, scheme));
            let (metis, curve, random) =
                (cut(Scheme::Metis), cut(Scheme::SpaceFillingCurve), cut(Scheme::Random { seed: 7 }));
            eprintln!("{ranks} ranks: faces cut by metis {metis}, curve {curve}, random {random}");
            assert!(
                metis > 0 && metis <= curve && 4 * metis < random,
                "{ranks}: metis {metis}, curve {curve}, random {random}"
            );
            // The same parts every time: every rank computes them on its own.
            assert_eq!(partition(&mesh, ranks, Scheme::Metis), partition(&mesh, ranks, Scheme::Metis));
        }
    }

    #[test]
    fn every_scheme_uses_every_rank_and_extracts_all_cells_once() {
        let mesh = mesh();
        for scheme in schemes() {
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
