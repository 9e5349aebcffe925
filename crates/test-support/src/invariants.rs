//! Invariants of generated maps, for property tests in several crates.

use gridnav_env::{Grid, Pos};

/// Whether any 2x2 window is a diagonal gap, exactly its two cells on one diagonal FREE
/// (SPEC 2 forbids them). Written here on its own, not with the generator's code, so that
/// the property tests check the generator against an independent reading of the rule.
pub fn has_diagonal_gap(grid: &Grid) -> bool {
    let free = |r: usize, c: usize| grid.at(Pos::new(r, c)).is_free();
    (0..grid.rows().saturating_sub(1)).any(|r| {
        (0..grid.cols().saturating_sub(1)).any(|c| {
            let (tl, tr, bl, br) = (free(r, c), free(r, c + 1), free(r + 1, c), free(r + 1, c + 1));
            (tl && br && !tr && !bl) || (tr && bl && !tl && !br)
        })
    })
}

/// Number of 4-connected FREE regions.
pub fn free_regions(grid: &Grid) -> usize {
    let mut seen = vec![false; grid.len()];
    let mut regions = 0;
    let mut stack = Vec::new();
    for s in 0..grid.len() {
        if seen[s] || !grid.cells()[s].is_free() {
            continue;
        }
        regions += 1;
        seen[s] = true;
        stack.push(s);
        while let Some(i) = stack.pop() {
            for n in grid.neighbour_indices(i).into_iter().flatten() {
                if !seen[n] && grid.cells()[n].is_free() {
                    seen[n] = true;
                    stack.push(n);
                }
            }
        }
    }
    regions
}
