//! The order rays are walked in and the chunks they go in: row by row, or the CPU's progressive passes
//! (coarse pixels first), each chunk within one pass.

use tetray::render::progressive_pass;

/// The pixels in the order they are walked: row by row, or by progressive pass and then row by row.
pub(crate) fn pixel_order(w: u32, h: u32, progressive: bool) -> Vec<u32> {
    let mut order: Vec<u32> = (0..w * h).collect();
    if progressive {
        order.sort_by_key(|&p| progressive_pass(p % w, p / w));
    }
    order
}

/// Chunks of at most `chunk` rays of `order`, none spanning two progressive passes: (pass, range).
pub(crate) fn split_chunks(order: &[u32], chunk: u32, w: u32, progressive: bool) -> Vec<(usize, (usize, usize))> {
    let pass_of = |p: u32| if progressive { progressive_pass(p % w, p / w) } else { 0 };
    let mut chunks = Vec::new();
    let mut start = 0;
    while start < order.len() {
        let pass = pass_of(order[start]);
        let mut end = start;
        while end < order.len() && end - start < chunk as usize && pass_of(order[end]) == pass {
            end += 1;
        }
        chunks.push((pass, (start, end)));
        start = end;
    }
    chunks
}

/// The smallest rectangle `[x0, y0, x1, y1)` holding `pixels`.
pub(crate) fn bounding_rect(pixels: &[u32], w: u32) -> [u32; 4] {
    let mut r = [u32::MAX, u32::MAX, 0, 0];
    for &p in pixels {
        let (x, y) = (p % w, p / w);
        r = [r[0].min(x), r[1].min(y), r[2].max(x + 1), r[3].max(y + 1)];
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_follow_the_passes_and_the_size() {
        let order = pixel_order(16, 16, true);
        let chunks = split_chunks(&order, 50, 16, true);
        let mut covered = 0;
        for &(pass, (a, b)) in &chunks {
            assert!(b - a <= 50 && b > a);
            assert!(order[a..b].iter().all(|&p| progressive_pass(p % 16, p / 16) == pass));
            covered += b - a;
        }
        assert_eq!(covered, 256);
        assert_eq!(chunks.first().unwrap().0, 0);
        assert_eq!(chunks.last().unwrap().0, 3);
        assert_eq!(split_chunks(&pixel_order(10, 3, false), 7, 10, false).len(), 5);
        assert_eq!(bounding_rect(&[3, 25], 10), [3, 0, 6, 3]);
    }
}
