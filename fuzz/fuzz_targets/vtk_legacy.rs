//! Any bytes given to the vtk_legacy reader: an error or a mesh, never a panic, a hang or an unchecked
//! allocation.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = tetray_io::vtk_legacy::read_bytes_with_report(data, "fuzz.vtk");
});
