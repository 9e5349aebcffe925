//! Generation invariants of SPEC 2, over 1,000 seeds per scenario (CI), or as many as
//! `GRIDNAV_INVARIANT_SEEDS` says for a run at scale:
//! `GRIDNAV_INVARIANT_SEEDS=10000 cargo test --release -p gridnav-env --test generation`.

#![allow(clippy::needless_range_loop)] // grid tests index rows, columns and cells together

use gridnav_env::{Cell, Env, PlacementMethod, Pos, Scenario};
use gridnav_test_support::invariants::{free_regions, has_diagonal_gap};

/// Seeds per scenario: 1,000 unless `GRIDNAV_INVARIANT_SEEDS` is set.
fn seeds() -> u64 {
    match std::env::var("GRIDNAV_INVARIANT_SEEDS") {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|_| panic!("GRIDNAV_INVARIANT_SEEDS must be a count, not `{v}`")),
        Err(_) => 1000,
    }
}

fn check_world(scenario: &Scenario, seed: u64) {
    let mut env = Env::new(scenario.clone()).unwrap();
    env.reset(seed).unwrap();
    let w = env.world().unwrap();
    let g = &w.grid;
    let ctx = format!("{} seed {seed}", scenario.name);
    assert_eq!((g.rows(), g.cols()), (scenario.rows, scenario.cols), "{ctx}");
    assert_eq!(
        free_regions(g),
        1,
        "{ctx}: FREE cells must form one 4-connected region"
    );
    for r in 0..g.rows() {
        for c in 0..g.cols() {
            let p = Pos::new(r, c);
            if g.on_border(p) {
                assert_eq!(g.at(p), Cell::Wall, "{ctx}: border cell {p} is not WALL");
            }
            if scenario.terrain.enabled {
                assert_ne!(g.at(p), Cell::Free, "{ctx}: FREE cell {p} without terrain");
            } else {
                assert!(
                    matches!(g.at(p), Cell::Wall | Cell::Free),
                    "{ctx}: terrain at {p}"
                );
            }
        }
    }
    assert!(!has_diagonal_gap(g), "{ctx}: diagonal gap");
    let fraction = g.free_count() as f64 / g.len() as f64;
    assert!(
        (0.35..=0.70).contains(&fraction),
        "{ctx}: free fraction {fraction}"
    );
    assert!(g.at(w.agent).is_free(), "{ctx}: agent on a wall");
    assert_eq!(w.targets.len(), scenario.placement.targets, "{ctx}");
    for (i, t) in w.targets.iter().enumerate() {
        assert!(g.at(t.pos).is_free(), "{ctx}: target on a wall");
        assert_ne!(t.pos, w.agent, "{ctx}: target on the agent");
        assert!(
            w.targets[..i].iter().all(|u| u.pos != t.pos),
            "{ctx}: two targets share a cell"
        );
    }
    if let Some(max) = scenario.placement.max_separation {
        for t in &w.targets {
            assert!(
                t.pos.distance(w.agent) <= max,
                "{ctx}: target {} beyond max_separation {max}",
                t.pos
            );
        }
    }
    if scenario.placement.method == PlacementMethod::TabuDisk {
        // 64x64 caves always hold 10 targets at the full separation.
        let sep = w.separation.unwrap();
        assert_eq!(sep, scenario.placement.min_separation, "{ctx}: separation shrank");
        for (i, t) in w.targets.iter().enumerate() {
            assert!(
                t.pos.distance(w.agent) >= sep,
                "{ctx}: target {} too near the agent",
                t.pos
            );
            for u in &w.targets[..i] {
                assert!(
                    t.pos.distance(u.pos) >= sep,
                    "{ctx}: targets {} and {} too close",
                    t.pos,
                    u.pos
                );
            }
        }
    }
    // Detection probabilities (Eqs. 1-2) from every FREE cell to every target lie in [0, 1].
    for t in &w.targets {
        let terrain = g.at(t.pos).terrain();
        for (i, cell) in g.cells().iter().enumerate() {
            if cell.is_free() {
                let d = t.pos.distance(Pos::new(i / g.cols(), i % g.cols()));
                let p = scenario.detection.probability(t.is_true, terrain, d);
                assert!(
                    (0.0..=1.0).contains(&p),
                    "{ctx}: detection probability {p} at distance {d}"
                );
            }
        }
    }
    let trues = w.targets.iter().filter(|t| t.is_true).count();
    assert_eq!(
        trues,
        usize::from(scenario.placement.true_target),
        "{ctx}: true targets"
    );
}

#[test]
fn detection_worlds_hold_the_invariants() {
    let s = Scenario::detection();
    for seed in 0..seeds() {
        check_world(&s, seed);
    }
}

#[test]
fn sweep_worlds_hold_the_invariants() {
    let s = Scenario::sweep();
    for seed in 0..seeds() {
        check_world(&s, seed);
    }
}

/// Every rung of the ladder below the paper's scenario (whose test is above): the same
/// invariants on 16 x 16 and 32 x 32 maps, the targets at the rung's full separation.
#[test]
fn ladder_worlds_hold_the_invariants() {
    for name in Scenario::LADDER.into_iter().filter(|&n| n != "detection") {
        let s = Scenario::builtin(name).unwrap();
        for seed in 0..seeds() {
            check_world(&s, seed);
        }
    }
}

#[test]
fn random_walk_placement_holds_the_invariants_and_clusters() {
    let mut s = Scenario::detection();
    s.placement.method = PlacementMethod::RandomWalk;
    let tabu = Scenario::detection();
    let (mut walk_spread, mut tabu_spread) = (0.0, 0.0);
    for seed in 0..200 {
        check_world(&s, seed);
        let spread = |sc: &Scenario| {
            let mut env = Env::new(sc.clone()).unwrap();
            env.reset(seed).unwrap();
            let t = &env.world().unwrap().targets;
            let mut sum = 0.0;
            for a in t {
                for b in t {
                    sum += a.pos.distance(b.pos);
                }
            }
            sum / (t.len() * t.len()) as f64
        };
        walk_spread += spread(&s);
        tabu_spread += spread(&tabu);
    }
    assert!(
        walk_spread < 0.6 * tabu_spread,
        "random-walk targets should cluster: mean pair distance {walk_spread} vs tabu-disk {tabu_spread}"
    );
}

#[test]
fn same_seed_same_world_different_seed_different_world() {
    for s in [Scenario::detection(), Scenario::sweep()] {
        let mut a = Env::new(s.clone()).unwrap();
        let mut b = Env::new(s.clone()).unwrap();
        for seed in 0..seeds() {
            a.reset(seed).unwrap();
            b.reset(seed).unwrap();
            assert_eq!(a.world(), b.world(), "seed {seed}");
        }
        a.reset(1).unwrap();
        b.reset(2).unwrap();
        assert_ne!(a.world().unwrap().grid, b.world().unwrap().grid);
    }
}

#[test]
fn small_grids_generate_and_hold_their_targets() {
    let mut s = Scenario::sweep();
    s.rows = 16;
    s.cols = 24;
    for seed in 0..200 {
        let mut env = Env::new(s.clone()).unwrap();
        env.reset(seed).unwrap();
        let w = env.world().unwrap();
        assert_eq!(free_regions(&w.grid), 1);
        assert_eq!(w.targets.len(), 10);
        assert!(!has_diagonal_gap(&w.grid));
    }
}
