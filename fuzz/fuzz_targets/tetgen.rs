//! Any bytes given to the TetGen reader: the `.node` file, a NUL byte, then the `.ele` file (text files
//! hold no NUL). Without a NUL, the bytes are the `.ele` file of a fixed `.node` file of five points.
#![no_main]

use libfuzzer_sys::fuzz_target;

const NODE: &[u8] = b"5 3 1 0\n1 0 0 0 1\n2 1 0 0 2\n3 0 1 0 3\n4 0 0 1 4\n5 1 1 1 5\n";

fuzz_target!(|data: &[u8]| {
    let (node, ele) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (NODE, data),
    };
    let _ = tetray_io::tetgen::read_bytes_with_report(node, "fuzz.node", ele, "fuzz.ele");
});
