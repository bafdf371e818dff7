//! Any cell list given to `tetray::cells::tetrahedralize`: bytes read as cells of `type, node count,
//! nodes...` over 16 points. An error or a split whose tets have four distinct vertices of their own
//! cell, one source cell each; never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (mut types, mut offsets, mut connectivity) = (Vec::new(), vec![0usize], Vec::new());
    let mut i = 0;
    while i + 2 <= data.len() {
        let (t, n) = (data[i], data[i + 1] as usize % 32);
        i += 2;
        let end = (i + n).min(data.len());
        connectivity.extend(data[i..end].iter().map(|&b| (b % 16) as u32));
        offsets.push(connectivity.len());
        types.push(t);
        i = end;
    }
    let Ok(split) = tetray::cells::tetrahedralize(&types, &offsets, &connectivity) else { return };
    assert_eq!(split.tets.len(), split.cell_of_tet.len());
    for (tet, &cell) in split.tets.iter().zip(&split.cell_of_tet) {
        let nodes = &connectivity[offsets[cell as usize]..offsets[cell as usize + 1]];
        assert!(tet.iter().all(|v| nodes.contains(v)), "{tet:?} is not made of cell {cell}'s nodes {nodes:?}");
        assert!((0..4).all(|a| (a + 1..4).all(|b| tet[a] != tet[b])), "{tet:?} repeats a vertex");
    }
});
