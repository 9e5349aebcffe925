//! Distance maps, Eqs. 3-7, tie-breaking, oracles (SPEC 7, 10), and the hand-written
//! policies' episodes.

#![allow(clippy::needless_range_loop)] // grid tests index rows, columns and cells together

use gridnav_agent::Padded;
use gridnav_agent::{DistanceMap, MentalMap, UNREACHABLE};
use gridnav_env::{Action, Env, Grid, Pos, Scenario};
use gridnav_teachers::{Greedy, Policy, Runner, Weighted, Weights, best_neighbour, destination_value};
use gridnav_teachers::{held_karp, oracle_path, oracle_steps, shortest_path, true_distances};
use gridnav_test_support::drawn::{env_on, sweep16, world};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, RngSeed, TestRunner};

/// Brute-force multi-source distances by repeated relaxation to a fixed point.
fn brute_force(rows: usize, cols: usize, passable: &[bool], sources: &[bool]) -> Vec<u32> {
    let n = rows * cols;
    let mut d = vec![UNREACHABLE; n];
    for i in 0..n {
        if sources[i] && passable[i] {
            d[i] = 0;
        }
    }
    loop {
        let mut changed = false;
        for i in 0..n {
            if !passable[i] {
                continue;
            }
            let (r, c) = (i / cols, i % cols);
            let mut best = d[i];
            let mut consider = |j: usize| {
                if d[j] != UNREACHABLE && d[j] + 1 < best {
                    best = d[j] + 1;
                }
            };
            if r > 0 {
                consider(i - cols);
            }
            if r + 1 < rows {
                consider(i + cols);
            }
            if c > 0 {
                consider(i - 1);
            }
            if c + 1 < cols {
                consider(i + 1);
            }
            if best < d[i] {
                d[i] = best;
                changed = true;
            }
        }
        if !changed {
            return d;
        }
    }
}

fn runner() -> TestRunner {
    TestRunner::new(Config {
        cases: 300,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(7),
        failure_persistence: None,
        ..Config::default()
    })
}

#[test]
fn bfs_equals_brute_force_on_random_grids() {
    let strategy = (1usize..12, 1usize..12).prop_flat_map(|(r, c)| {
        (
            Just(r),
            Just(c),
            prop::collection::vec((any::<bool>(), 0u8..10), r * c),
        )
    });
    runner()
        .run(&strategy, |(rows, cols, cells)| {
            let passable: Vec<bool> = cells.iter().map(|&(p, _)| p).collect();
            let sources: Vec<bool> = cells.iter().map(|&(_, s)| s == 0).collect();
            let shape = Padded { rows, cols };
            let mut template = shape.blocked_template();
            for i in 0..rows * cols {
                if passable[i] {
                    template[shape.pad(i)] = UNREACHABLE;
                }
            }
            let mut d = DistanceMap::new();
            d.compute(shape, &template, |i| sources[i]);
            prop_assert_eq!(d.to_vec(), brute_force(rows, cols, &passable, &sources));
            prop_assert_eq!(
                d.has_source(),
                (0..rows * cols).any(|i| sources[i] && passable[i])
            );
            Ok(())
        })
        .unwrap();
}

#[test]
fn weights_follow_equations_4_to_6() {
    assert_eq!(
        Weights::from_theta(1.0),
        Weights {
            target: 2.0,
            unobserved: 1.0,
            path: 1.0
        }
    );
    assert_eq!(
        Weights::from_theta(0.0),
        Weights {
            target: 1.0,
            unobserved: 1.0,
            path: 1.0
        }
    );
    assert_eq!(
        Weights::from_theta(-1.5),
        Weights {
            target: 1.0,
            unobserved: 2.5,
            path: 1.0
        }
    );
    assert_eq!(Weights::from_theta(0.25).target, 1.25);
}

#[test]
fn combined_and_destination_maps_follow_equations_3_and_7() {
    let env = env_on(&[
        "################",
        "#A.....#.......#",
        "#......#.......#",
        "#..x...#.......#",
        "#..............#",
        "#......#.......#",
        "################",
    ]);
    let mut m = MentalMap::new(16, 16);
    m.reset(env.observation());
    for theta in [-1.0f32, 0.0, 1.0, 2.0] {
        let mut w = Weighted::new(theta);
        w.compute(&m);
        let wt = Weights::from_theta(theta);
        let mut combined = vec![0.0; 256];
        let mut dest = vec![0.0; 256];
        w.combined(&m, &mut combined);
        w.destination_map(&m, &mut dest);
        for i in 0..256 {
            let dt = w.target_distance().get(i);
            let du = w.unobserved_distance().get(i);
            let term = |d: u32| if d == UNREACHABLE { f32::INFINITY } else { d as f32 };
            let mut want = wt.path * m.path()[i];
            if dt != 0 {
                want += wt.target * term(dt);
            }
            if du != 0 {
                want += wt.unobserved * term(du);
            }
            assert_eq!(combined[i], want, "Eq. 3 at {i}");
            assert_eq!(w.combined_at(&m, i), want);
            let d7 = if m.occupancy()[i] == 0.0 {
                0.0
            } else {
                1.0 / (want + 1.0)
            };
            assert_eq!(dest[i], d7, "Eq. 7 at {i}");
            assert!((0.0..=1.0).contains(&dest[i]));
        }
    }
    assert_eq!(destination_value(0.0, 3.0), 0.0);
    assert_eq!(destination_value(1.0, 3.0), 0.25);
    assert_eq!(destination_value(0.5, f32::INFINITY), 0.0);
}

#[test]
fn no_source_contributes_zero_and_m_p_alone_guides() {
    // A fully visible room with no target: D_T and D_U have no source, D = w_p M_P.
    let mut env = env_on(&["################", "#A......#", "#########"]);
    let mut m = MentalMap::new(16, 16);
    m.reset(env.observation());
    assert!(!m.has_unobserved() && !m.has_known_targets());
    let mut w = Weighted::new(1.0);
    let mut combined = vec![0.0; 256];
    w.compute(&m);
    w.combined(&m, &mut combined);
    assert_eq!(&combined[..], m.path(), "D = M_P when neither map has a source");
    // The agent moves to the least-visited neighbour: right, then back is penalised.
    assert_eq!(w.act(&m), Action::Right);
    let s = env.step(Action::Right).unwrap();
    m.update(s.observation);
    assert_eq!(w.act(&m), Action::Right, "left was visited, right was not");
}

#[test]
fn ties_are_broken_in_action_order() {
    let env = env_on(&["################", "#...#", "#.A.#", "#...#", "#####"]);
    let mut m = MentalMap::new(16, 16);
    m.reset(env.observation());
    assert_eq!(best_neighbour(&m, |_| 1.0), Action::Up);
    let below = 3 * 16 + 2;
    assert_eq!(
        best_neighbour(&m, |i| if i == below { 0.0 } else { 1.0 }),
        Action::Down
    );
    let left = 2 * 16 + 1;
    let right = 2 * 16 + 3;
    assert_eq!(
        best_neighbour(&m, |i| if i == left || i == right { 0.0 } else { 1.0 }),
        Action::Left
    );
    assert_eq!(
        best_neighbour(&m, |_| f32::INFINITY),
        Action::Up,
        "all infinite: first action"
    );
}

#[test]
fn greedy_goes_for_a_known_target_and_otherwise_explores() {
    let env = env_on(&["################", "#..x.A.........#", "################"]);
    let mut m = MentalMap::new(16, 16);
    m.reset(env.observation());
    assert!(m.has_known_targets());
    assert_eq!(Greedy::new().act(&m), Action::Left);
}

#[test]
fn policies_never_move_into_known_walls() {
    for scenario in [Scenario::detection(), Scenario::sweep()] {
        let mut env = Env::new(scenario).unwrap();
        let mut m = MentalMap::new(64, 64);
        let mut policies: Vec<Box<dyn Policy>> = vec![
            Box::new(Greedy::new()),
            Box::new(Weighted::new(-1.0)),
            Box::new(Weighted::new(0.0)),
            Box::new(Weighted::new(1.0)),
        ];
        for seed in 0..40 {
            for p in &mut policies {
                env.reset(seed).unwrap();
                m.reset(env.observation());
                for _ in 0..300 {
                    let a = p.act(&m);
                    let next = env.grid().unwrap().neighbour(env.agent(), a).unwrap();
                    let i = next.row * 64 + next.col;
                    assert!(m.occupancy()[i] > 0.0, "{} moved into a known wall", p.name());
                    let s = env.step(a).unwrap();
                    let done = s.terminated || s.truncated;
                    m.update(s.observation);
                    if done {
                        break;
                    }
                }
            }
        }
    }
}

#[test]
fn cached_distance_maps_act_like_fresh_ones() {
    let mut env = Env::new(Scenario::detection()).unwrap();
    let mut m = MentalMap::new(64, 64);
    for seed in 0..10 {
        env.reset(seed).unwrap();
        m.reset(env.observation());
        let mut cached = Weighted::new(1.0);
        for _ in 0..500 {
            let a = cached.act(&m);
            assert_eq!(a, Weighted::new(1.0).act(&m), "seed {seed}");
            let s = env.step(a).unwrap();
            let done = s.terminated || s.truncated;
            m.update(s.observation);
            if done {
                break;
            }
        }
    }
}

/// theta = -1 and theta = 1 finish every one of 200 sweep maps. theta = 0, the paper's
/// "indecisive" setting, wanders until path history pushes it out of pockets of unvisited
/// cells; on seeds 0..200 one episode (seed 5) needs 4,173 steps (measured with max_steps
/// raised: `cargo xtask run --policy weighted --theta 0 --seed 5 --scenario` a sweep file
/// with `max_steps = 100000`), so under SPEC 4's max_steps = 4000 it is truncated, and that
/// is reported, never hidden. The assertion allows it and at most one more.
#[test]
fn sweep_episodes_end_within_max_steps_and_above_the_oracle() {
    let mut runner = Runner::new(Scenario::sweep()).unwrap();
    for theta in [-1.0, 0.0, 1.0] {
        let mut truncated = Vec::new();
        for seed in 0..200 {
            let r = runner.run(&mut Weighted::new(theta), seed).unwrap();
            assert!(
                r.steps >= r.oracle_steps,
                "theta {theta} seed {seed}: beat the oracle"
            );
            assert_eq!(r.path.len(), r.steps + 1);
            assert!(r.terminated != r.truncated, "an episode ends one way");
            if r.truncated {
                assert_eq!(r.steps, 4000);
                truncated.push(seed);
            } else {
                assert_eq!(r.cleared.len(), 10);
            }
        }
        if theta == 0.0 {
            assert!(truncated.len() <= 2, "theta 0: truncated on seeds {truncated:?}");
        } else {
            assert!(
                truncated.is_empty(),
                "theta {theta}: truncated on seeds {truncated:?}"
            );
        }
    }
}

#[test]
fn detection_episodes_stay_above_the_oracle() {
    let mut runner = Runner::new(Scenario::detection()).unwrap();
    for seed in 0..60 {
        let oracle = runner.run_oracle(seed).unwrap();
        assert!(oracle.terminated);
        assert_eq!(
            oracle.steps, oracle.oracle_steps,
            "the oracle walks its own bound"
        );
        for p in [
            Box::new(Greedy::new()) as Box<dyn Policy>,
            Box::new(Weighted::new(1.0)),
        ] {
            let mut p = p;
            let r = runner.run(p.as_mut(), seed).unwrap();
            assert!(r.steps >= r.oracle_steps, "seed {seed}");
            if r.terminated {
                assert_eq!(
                    *r.cleared.last().unwrap(),
                    runner.env().world().unwrap().true_target().unwrap()
                );
            }
        }
    }
}

#[test]
fn held_karp_equals_brute_force_over_orders() {
    let mut env = Env::new(Scenario::sweep()).unwrap();
    for seed in 0..15 {
        env.reset(seed).unwrap();
        let w = env.world().unwrap();
        let targets: Vec<Pos> = w.targets.iter().take(6).map(|t| t.pos).collect();
        let (order, len) = held_karp(&w.grid, w.agent, &targets).unwrap();
        let nodes: Vec<Pos> = std::iter::once(w.agent).chain(targets.iter().copied()).collect();
        let d: Vec<Vec<u32>> = nodes
            .iter()
            .map(|&p| {
                let dist = true_distances(&w.grid, p);
                nodes.iter().map(|&q| dist[w.grid.index(q)]).collect()
            })
            .collect();
        let mut best = u32::MAX;
        let mut perm: Vec<usize> = (0..targets.len()).collect();
        permute(&mut perm, 0, &mut |p| {
            let mut at = 0;
            let mut total = 0;
            for &k in p {
                total += d[at][k + 1];
                at = k + 1;
            }
            best = best.min(total);
        });
        assert_eq!(len, best as usize, "seed {seed}");
        let mut at = 0;
        let mut total = 0;
        for &k in &order {
            total += d[at][k + 1];
            at = k + 1;
        }
        assert_eq!(total as usize, len, "the order realises the length");
    }
}

fn permute(v: &mut Vec<usize>, k: usize, f: &mut impl FnMut(&[usize])) {
    if k == v.len() {
        f(v);
        return;
    }
    for i in k..v.len() {
        v.swap(k, i);
        permute(v, k + 1, f);
        v.swap(k, i);
    }
}

#[test]
fn oracle_paths_are_walkable_and_as_long_as_the_bound() {
    for scenario in [Scenario::sweep(), Scenario::detection()] {
        let goal = scenario.goal;
        let mut env = Env::new(scenario).unwrap();
        for seed in 0..30 {
            env.reset(seed).unwrap();
            let w = env.world().unwrap();
            let path = oracle_path(w, goal).unwrap();
            assert_eq!(path.len() - 1, oracle_steps(w, goal).unwrap());
            for pair in path.windows(2) {
                assert_eq!(pair[0].distance_squared(pair[1]), 1);
                assert!(w.grid.at(pair[1]).is_free());
            }
        }
    }
    let g = Grid::from_rows(&["#####", "#...#", "#####"]).unwrap();
    assert_eq!(
        shortest_path(&g, Pos::new(1, 1), Pos::new(1, 3)).unwrap(),
        vec![Pos::new(1, 1), Pos::new(1, 2), Pos::new(1, 3)]
    );
    let _ = (sweep16(), world(&["A"]));
}

/// The belief teacher with threshold 0 keeps every detected cell, so it is weighted theta = 1
/// step for step; with a positive threshold it leaves out ruled-out cells and so walks other
/// paths on some maps, and it never drops the true target (every episode still ends on it).
#[test]
fn the_belief_teacher_is_the_teacher_at_threshold_zero_and_keeps_the_true_target() {
    use gridnav_teachers::Belief;
    let mut runner = Runner::new(Scenario::detection()).unwrap();
    let mut differ = 0;
    for seed in 0..30 {
        let teacher = runner.run(&mut Weighted::new(1.0), seed).unwrap();
        let zero = runner.run(&mut Belief::new(0.0), seed).unwrap();
        assert_eq!(zero.path, teacher.path, "seed {seed}");
        let mut policy = Belief::new(0.1);
        let belief = runner.run(&mut policy, seed).unwrap();
        assert!(belief.terminated, "seed {seed}: the true target was not found");
        // Eq. 1 never rules the true target out: a miss inside its certain radius cannot happen.
        let world = runner.env().world().unwrap();
        let t = world.true_target().unwrap();
        let llr = policy.log_likelihood_ratios()[t.row * world.grid.cols() + t.col];
        assert!(
            llr.is_finite(),
            "seed {seed}: the true target's log-likelihood ratio is {llr}"
        );
        differ += usize::from(belief.path != teacher.path);
    }
    assert!(differ > 0, "the threshold never changed a path");
}

/// `run_to` stops at the asked step with the same agent as a whole run's path there, and an
/// episode that ends sooner is an error saying its length.
#[test]
fn run_to_stops_at_the_step_asked() {
    use gridnav_teachers::{RunError, Runner};
    let mut runner = Runner::new(Scenario::detection()).unwrap();
    let whole = runner.run(&mut Weighted::new(1.0), 5).unwrap();
    let k = whole.steps / 2;
    runner.run_to(&mut Weighted::new(1.0), 5, k).unwrap();
    assert_eq!(runner.env().agent(), whole.path[k]);
    assert_eq!(runner.map().agent(), whole.path[k]);
    let e = runner
        .run_to(&mut Weighted::new(1.0), 5, whole.steps + 10)
        .unwrap_err();
    assert!(
        matches!(e, RunError::Ended { seed: 5, steps } if steps == whole.steps),
        "{e}"
    );
}

/// Sources with head starts: every cell's distance is the least of offset plus BFS distance
/// over the sources, on mental maps part-way through episodes; all offsets 0 is the plain
/// multi-source BFS.
#[test]
fn offset_sources_give_the_least_offset_distance() {
    use gridnav_agent::{DistanceMap, UNREACHABLE};
    use gridnav_teachers::Runner;
    let mut runner = Runner::new(Scenario::detection()).unwrap();
    for seed in 0..12u64 {
        runner.run_to(&mut Weighted::new(1.0), seed, 15).unwrap();
        let map = runner.map();
        let free: Vec<usize> = (0..map.len()).filter(|&i| map.occupancy()[i] > 0.0).collect();
        let picks: Vec<(u32, usize)> = (0..4)
            .map(|k| {
                (
                    (seed as u32 * 7 + k * 5) % 13,
                    free[(seed as usize * 131 + k as usize * 977) % free.len()],
                )
            })
            .collect();
        let mut sources = picks.clone();
        let mut offset = DistanceMap::new();
        offset.compute_with_offsets(map.padded(), map.bfs_template(), &mut sources);
        let mut single = DistanceMap::new();
        let mut want = vec![UNREACHABLE; map.len()];
        for &(o, s) in &picks {
            single.compute_from(map.padded(), map.bfs_template(), s);
            for (w, d) in want.iter_mut().zip(single.iter()) {
                if d != UNREACHABLE {
                    *w = (*w).min(d + o);
                }
            }
        }
        assert_eq!(offset.to_vec(), want, "seed {seed}");
        let mut zero: Vec<(u32, usize)> = picks.iter().map(|&(_, s)| (0, s)).collect();
        offset.compute_with_offsets(map.padded(), map.bfs_template(), &mut zero);
        let mut plain = DistanceMap::new();
        plain.compute(map.padded(), map.bfs_template(), |i| {
            picks.iter().any(|&(_, s)| s == i)
        });
        assert_eq!(offset.to_vec(), plain.to_vec(), "seed {seed}");
    }
}
