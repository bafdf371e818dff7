//! Any bytes given to the off reader: an error or a mesh, never a panic, a hang or an unchecked
//! allocation.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = tetray_io::off::read_bytes_with_report(data, "fuzz.off");
});
