//! Any bytes given to the PLOT3D reader: the first 4 bytes (little-endian) give the length of the grid
//! file; the rest after it, if any, is the solution (q) file.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if data.len() < 4 {
        return;
    }
    let (head, rest) = data.split_at(4);
    let n = u32::from_le_bytes([head[0], head[1], head[2], head[3]]) as usize;
    let (xyz, q) = rest.split_at(n.min(rest.len()));
    let q = (!q.is_empty()).then_some((q, "fuzz.q"));
    let _ = tetray_io::plot3d::read_bytes_with_report(xyz, "fuzz.x", q);
});
