//! The shared datasets, read by the tests themselves (the engine crate cannot use the readers crate):
//! just enough of the OFF and PLOT3D formats for the files in `../shared/data`.

use std::path::PathBuf;
use tetray::{Field, Mesh};

/// `../shared/data/REL` when it exists; otherwise says why the test skips and returns `None`.
pub fn shared_file(rel: &str) -> Option<PathBuf> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data").join(rel);
    if path.is_file() {
        Some(path)
    } else {
        eprintln!("skipping: {} is absent (the shared data folder is not mounted)", path.display());
        None
    }
}

pub fn spx_path() -> Option<PathBuf> {
    shared_file("spx/SPX.OFF")
}

/// Parses SPX.OFF into a mesh with the point field `scalar`.
pub fn read_off(path: &PathBuf) -> Mesh {
    let text = std::fs::read_to_string(path).expect("readable SPX.OFF");
    let mut words = text.split_ascii_whitespace();
    let mut next = |what: &str| -> &str { words.next().unwrap_or_else(|| panic!("SPX.OFF ends before {what}")) };
    let nverts: usize = next("the vertex count").parse().expect("vertex count");
    let ntets: usize = next("the tet count").parse().expect("tet count");
    let mut points = Vec::with_capacity(nverts);
    let mut scalars = Vec::with_capacity(nverts);
    for v in 0..nverts {
        let mut xyzs = [0.0; 4];
        for x in &mut xyzs {
            *x = next("a vertex").parse().unwrap_or_else(|e| panic!("vertex {v}: {e}"));
        }
        points.push([xyzs[0], xyzs[1], xyzs[2]]);
        scalars.push(xyzs[3]);
    }
    let mut tets = Vec::with_capacity(ntets);
    for t in 0..ntets {
        let mut ids = [0u32; 4];
        for id in &mut ids {
            *id = next("a tet").parse().unwrap_or_else(|e| panic!("tet {t}: {e}"));
        }
        tets.push(ids);
    }
    assert_eq!((points.len(), tets.len()), (2896, 12936), "SPX.OFF has the documented size");
    Mesh::new(points, tets).expect("valid mesh").with_field(Field::point("scalar", scalars)).expect("field")
}

/// The Blunt Fin grid (big-endian float32 PLOT3D, no IBLANK, see its PROVENANCE.md) split into 5 tets per
/// hex, with the density from the solution file.
pub fn read_blunt_fin() -> Option<Mesh> {
    let (xyz, q) = (shared_file("blunt_fin/bluntfinxyz.bin")?, shared_file("blunt_fin/bluntfinq.bin")?);
    let (xyz, q) = (std::fs::read(xyz).expect("readable grid"), std::fs::read(q).expect("readable solution"));
    let int = |b: &[u8], i: usize| i32::from_be_bytes(b[4 * i..4 * i + 4].try_into().unwrap()) as usize;
    let float = |b: &[u8], i: usize| f32::from_be_bytes(b[4 * i..4 * i + 4].try_into().unwrap()) as f64;
    let dims = [int(&xyz, 0), int(&xyz, 1), int(&xyz, 2)];
    assert_eq!(dims, [40, 32, 32], "the documented grid size");
    let n = dims.iter().product::<usize>();
    let points = (0..n).map(|i| [float(&xyz, 3 + i), float(&xyz, 3 + n + i), float(&xyz, 3 + 2 * n + i)]).collect();
    // Solution: 3 dims, 4 reference values, then rho first.
    let density = (0..n).map(|i| float(&q, 7 + i)).collect();
    let tets = tetray::structured::structured_tets(dims, |_, _, _| true);
    Some(Mesh::new(points, tets).expect("valid mesh").with_field(Field::point("density", density)).expect("field"))
}
