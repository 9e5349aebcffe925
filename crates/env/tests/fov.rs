//! Line of sight (SPEC 3): agreement with libtcod and symmetry.

#![allow(clippy::needless_range_loop)] // grid tests index rows, columns and cells together

use gridnav_env::{Cell, Env, FieldOfView, Grid, LineOfSight, Pos, Scenario};
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixture {
    source: String,
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    cells: Vec<String>,
    agent: [usize; 2],
    visible: Vec<String>,
}

/// 48 maps and origins whose visible sets libtcod computed (`scripts/fov_libtcod.py`).
#[test]
fn agrees_with_libtcod_symmetric_shadowcast() {
    let text = include_str!("data/fov_libtcod.json");
    let fixture: Fixture = serde_json::from_str(text).unwrap();
    assert!(fixture.source.contains("FOV_SYMMETRIC_SHADOWCAST"));
    assert!(fixture.cases.len() >= 40);
    let mut fov = FieldOfView::new();
    for (k, case) in fixture.cases.iter().enumerate() {
        let grid = Grid::from_rows(&case.cells).unwrap();
        let origin = Pos::new(case.agent[0], case.agent[1]);
        fov.compute(&grid, origin);
        let mut diffs = Vec::new();
        for (r, row) in case.visible.iter().enumerate() {
            for (c, ch) in row.chars().enumerate() {
                let want = ch == '1';
                if fov.is_visible(r * grid.cols() + c) != want {
                    diffs.push((r, c, want));
                }
            }
        }
        assert!(
            diffs.is_empty(),
            "case {k}, origin {origin}: cells differing (row, col, libtcod): {diffs:?}"
        );
    }
}

/// Counts floor pairs (a, b) where a sees b, and those where b does not see a back, over a
/// deterministic spread of origins on real maps.
fn asymmetry(variant: LineOfSight) -> (usize, usize, Vec<String>) {
    let mut fov_a = FieldOfView::new();
    let mut fov_b = FieldOfView::new();
    let (mut pairs, mut one_way) = (0, 0);
    let mut examples = Vec::new();
    for (k, scenario) in [Scenario::sweep(), Scenario::detection()].into_iter().enumerate() {
        let mut env = Env::new(scenario).unwrap();
        for seed in 0..20u64 {
            env.reset(seed).unwrap();
            let g = &env.world().unwrap().grid;
            let free: Vec<usize> = (0..g.len()).filter(|&i| g.cells()[i].is_free()).collect();
            for j in (0..free.len()).step_by(97 + k + seed as usize) {
                let a = free[j];
                fov_a.compute_with(g, g.pos(a), variant);
                for &b in fov_a.cells() {
                    let b = b as usize;
                    if b != a && g.cells()[b].is_free() {
                        pairs += 1;
                        fov_b.compute_with(g, g.pos(b), variant);
                        if !fov_b.is_visible(a) {
                            one_way += 1;
                            examples.push(format!("seed {seed}: {} -> {}", g.pos(a), g.pos(b)));
                        }
                    }
                }
            }
        }
    }
    (pairs, one_way, examples)
}

/// Ford's exact variant: floor-to-floor visibility is symmetric, without exception.
#[test]
fn exact_variant_is_symmetric() {
    let (pairs, one_way, examples) = asymmetry(LineOfSight::ExactSymmetric);
    assert!(pairs > 10_000, "too few pairs checked: {pairs}");
    assert_eq!(one_way, 0, "one-way pairs: {examples:?}");
}

/// libtcod's variant (the default): symmetric but for rare half-integer rounding cases.
#[test]
fn libtcod_variant_is_symmetric_but_for_rounding() {
    let (pairs, one_way, examples) = asymmetry(LineOfSight::Libtcod);
    eprintln!("libtcod: {one_way} one-way of {pairs} pairs");
    assert!(pairs > 10_000, "too few pairs checked: {pairs}");
    assert!(
        (one_way as f64) < 1e-4 * pairs as f64,
        "{one_way} of {pairs} pairs are one-way: {:?}",
        &examples[..examples.len().min(10)]
    );
    // libtcod's rounding does make a few (15 of 553,397 here): none would mean this is not
    // libtcod's arithmetic but the exact one
    assert!(
        one_way > 0,
        "no one-way pair: the libtcod variant computes the exact one"
    );
}

/// The two variants differ only on a handful of cells per view.
#[test]
fn variants_differ_on_few_cells() {
    let mut env = Env::new(Scenario::detection()).unwrap();
    let (mut a, mut b) = (FieldOfView::new(), FieldOfView::new());
    let (mut cells, mut diff) = (0usize, 0usize);
    for seed in 0..50 {
        env.reset(seed).unwrap();
        let g = &env.world().unwrap().grid;
        for i in (0..g.len()).step_by(53).filter(|&i| g.cells()[i].is_free()) {
            a.compute_with(g, g.pos(i), LineOfSight::Libtcod);
            b.compute_with(g, g.pos(i), LineOfSight::ExactSymmetric);
            cells += a.cells().len();
            diff += (0..g.len())
                .filter(|&j| a.is_visible(j) != b.is_visible(j))
                .count();
        }
    }
    assert!(
        (diff as f64) < 0.01 * cells as f64,
        "{diff} of {cells} visible cells differ"
    );
    // and they are two variants: some cells do differ (this test would pass for one
    // variant run twice otherwise)
    assert!(diff > 0, "the two variants gave the same views on every cell");
}

#[test]
fn walls_are_lit_and_cast_shadows() {
    let rows = ["#########", "#.......#", "#.#.....#", "#.......#", "#########"];
    let g = Grid::from_rows(&rows).unwrap();
    let mut fov = FieldOfView::new();
    fov.compute(&g, Pos::new(2, 1));
    assert!(
        fov.is_visible(g.index(Pos::new(2, 2))),
        "a wall next to the agent is lit"
    );
    assert!(fov.is_visible(g.index(Pos::new(0, 0))), "border walls are lit");
    for col in 3..8 {
        assert!(
            !fov.is_visible(g.index(Pos::new(2, col))),
            "({col}) is behind the pillar"
        );
    }
    assert!(fov.is_visible(g.index(Pos::new(1, 2))) && fov.is_visible(g.index(Pos::new(3, 2))));
    assert!(
        fov.is_visible(g.index(Pos::new(1, 7))) == fov.is_visible(g.index(Pos::new(3, 7))),
        "mirror image"
    );
    assert_eq!(g.at(Pos::new(2, 2)), Cell::Wall);
}
