//! What each rank of a distributed render starts from, as the command lines (`tetray render
//! --distributed`, `tetray-mpi`) read it: its own piece of a file in as many pieces as there are ranks
//! (the `.pvtu` of a solver run on as many ranks), or its share of a mesh that every rank reads; and the
//! few figures the ranks must agree on before they render (the bounds, the range, rank 0's choices).

use crate::comm::Communicator;
use std::path::Path;
use tetray::mesh::Bounds;
use tetray::Mesh;

/// This rank's own piece, where the input comes in one piece per rank: a glob or printf pattern
/// (`part_*.vtu`, `out.%04d.vtk`) whose files, in their numbers' order, are the ranks' (it must match as
/// many files as there are ranks), or a file in as many pieces as there are ranks (a `.pvtu`, a `.vtm`).
/// `None` for anything else (a single file, or a number of pieces other than the ranks'), which every
/// rank then reads whole.
pub fn own_piece<C: Communicator>(comm: &C, path: &Path, q: Option<&Path>) -> Result<Option<Mesh>, String> {
    if tetray_io::pattern::is_pattern(path) {
        let files = tetray_io::pattern::expand(path).map_err(|e| e.to_string())?;
        if files.len() != comm.size() {
            return Err(format!(
                "{}: the pattern matches {} files, and one file per rank needs as many as the ranks ({}): run \
                 mpiexec -n {}",
                path.display(),
                files.len(),
                comm.size(),
                files.len()
            ));
        }
        let options = tetray_io::ReadOptions { q_file: q.map(Path::to_path_buf) };
        return tetray_io::read(&files[comm.rank()].path, &options).map(Some).map_err(|e| e.to_string());
    }
    let options = tetray_io::SeriesOptions { piece: None, q_file: q.map(Path::to_path_buf) };
    let pieces = tetray_io::Series::open(path, &options).map_err(|e| e.to_string())?.pieces();
    if pieces < 2 || pieces != comm.size() {
        return Ok(None);
    }
    let options = tetray_io::SeriesOptions { piece: Some(comm.rank()), q_file: q.map(Path::to_path_buf) };
    let series = tetray_io::Series::open(path, &options).map_err(|e| e.to_string())?;
    let cancel = std::sync::atomic::AtomicBool::new(false);
    Ok(Some(series.read_step(0, &cancel).map_err(|e| e.to_string())?.0))
}

/// The bounding box of all ranks' meshes together.
pub fn global_bounds<C: Communicator>(comm: &C, mine: Bounds) -> Bounds {
    let all = all_numbers(comm, &[mine.min[0], mine.min[1], mine.min[2], mine.max[0], mine.max[1], mine.max[2]]);
    let mut b = Bounds { min: [f64::INFINITY; 3], max: [f64::NEG_INFINITY; 3] };
    for v in all {
        for k in 0..3 {
            b.min[k] = b.min[k].min(v[k]);
            b.max[k] = b.max[k].max(v[3 + k]);
        }
    }
    b
}

/// The finite range of a field over all ranks (`None` where no rank has a finite value). Every rank
/// names the same field; a rank without it counts as having no values.
pub fn global_range<C: Communicator>(comm: &C, mesh: &Mesh, field: &str) -> Option<(f64, f64)> {
    let mine = mesh.field(field).ok().and_then(|f| f.finite_range()).unwrap_or((f64::INFINITY, f64::NEG_INFINITY));
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in all_numbers(comm, &[mine.0, mine.1]) {
        (lo, hi) = (lo.min(v[0]), hi.max(v[1]));
    }
    (lo <= hi).then_some((lo, hi))
}

/// Rank 0's `bytes`, on every rank (what rank 0 decided: a field's name, a view state).
pub fn from_rank0<C: Communicator>(comm: &C, bytes: Vec<u8>) -> Vec<u8> {
    comm.all_gather(bytes).swap_remove(0)
}

/// Every rank's `numbers` (the same count on each).
fn all_numbers<C: Communicator>(comm: &C, numbers: &[f64]) -> Vec<Vec<f64>> {
    let bytes = numbers.iter().flat_map(|x| x.to_le_bytes()).collect();
    comm.all_gather(bytes)
        .iter()
        .map(|b| b.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::comm::InProcess;

    #[test]
    fn ranks_agree_on_bounds_ranges_and_rank_0s_choice() {
        let results = InProcess::run(3, |comm| {
            let r = comm.rank() as f64;
            let mine = Bounds { min: [r, -r, 0.0], max: [r + 1.0, 1.0, 2.0 * r] };
            let points = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
            let mut mesh = Mesh::new(points, vec![[0, 1, 2, 3]]).unwrap();
            // Rank 1's values are all NaN: it adds nothing to the range.
            let values = if comm.rank() == 1 { vec![f64::NAN; 4] } else { vec![r, r + 0.5, r, r] };
            mesh.add_field(tetray::Field::point("s", values)).unwrap();
            let said = format!("rank {}", comm.rank()).into_bytes();
            (global_bounds(comm, mine), global_range(comm, &mesh, "s"), from_rank0(comm, said))
        });
        for (bounds, range, said) in results {
            assert_eq!(bounds, Bounds { min: [0.0, -2.0, 0.0], max: [3.0, 1.0, 4.0] });
            assert_eq!(range, Some((0.0, 2.5)));
            assert_eq!(said, b"rank 0");
        }
    }
}
