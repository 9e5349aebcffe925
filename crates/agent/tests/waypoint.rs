//! Waypoint actions (SPEC 4): every action moves the agent while the episode runs, a walk
//! ends where its destination is reached or seen, and the returned sums are the steps'.

use gridnav_agent::{MentalMap, WAYPOINT_ACTIONS, Waypoint, WaypointKind, Waypoints, sector};
use gridnav_env::{Env, Pos, Scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The eight neighbours of a cell, clockwise from north, are the eight sectors in order.
#[test]
fn sectors_go_clockwise_from_north() {
    let agent = Pos::new(5, 5);
    let ring = [(4, 5), (4, 6), (5, 6), (6, 6), (6, 5), (6, 4), (5, 4), (4, 4)];
    for (k, (r, c)) in ring.into_iter().enumerate() {
        assert_eq!(sector(agent, Pos::new(r, c)), k, "({r}, {c})");
    }
    for (i, w) in Waypoint::ALL.into_iter().enumerate() {
        assert_eq!(Waypoint::from_index(i), Some(w));
        assert_eq!(w.index(), i);
    }
    assert_eq!(Waypoint::from_index(WAYPOINT_ACTIONS), None);
}

/// Random waypoint actions on every rung of the ladder: each takes at least one step while
/// the episode runs, its reward is the sum of its steps' (the rung's step reward each), and its walk ends where
/// its destination was reached or seen, or with the episode.
#[test]
fn random_waypoints_move_and_end_where_they_should() {
    let mut waypoints = Waypoints::new();
    for name in Scenario::LADDER {
        let scenario = Scenario::builtin(name).unwrap();
        let mut env = Env::new(scenario.clone()).unwrap();
        let mut map = MentalMap::new(scenario.rows, scenario.cols);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for seed in 0..8 {
            map.reset(env.reset(seed).unwrap());
            while !env.is_done() {
                let w = Waypoint::ALL[rng.random_range(0..WAYPOINT_ACTIONS)];
                waypoints.update(&map);
                let planned = waypoints.destination(w);
                let before = env.steps();
                let walk = waypoints.walk(&mut env, &mut map, w).unwrap();
                let ctx = format!("{name} seed {seed} step {before} {w:?}");
                assert!(walk.steps >= 1, "{ctx}: no step");
                assert_eq!(env.steps(), before + walk.steps, "{ctx}");
                let summed = scenario.rewards.step * walk.steps as f64;
                assert!(
                    (walk.reward - summed).abs() < 1e-9,
                    "{ctx}: reward {}",
                    walk.reward
                );
                assert_eq!(walk.terminated || walk.truncated, env.is_done(), "{ctx}");
                let Some((kind, dest)) = planned else { continue };
                assert_eq!(
                    walk.destination,
                    Some(Pos::new(dest / scenario.cols, dest % scenario.cols)),
                    "{ctx}"
                );
                let reached = match kind {
                    WaypointKind::Unobserved => map.occupancy()[dest] != 0.5,
                    WaypointKind::Detected => map.agent_index() == dest || map.detections()[dest] == 0.0,
                };
                assert!(
                    reached || env.is_done(),
                    "{ctx}: the walk stopped short of {dest}"
                );
            }
        }
    }
}

/// Heading for a detection while there is one, else for the nearest unobserved cell, is
/// the greedy policy: without detection noise it finds the single target of every
/// `find-16` and `find-32` map, no slower than the step limit allows.
#[test]
fn always_a_detection_first_finds_every_single_target() {
    let mut waypoints = Waypoints::new();
    let w = Waypoint {
        kind: WaypointKind::Detected,
        sector: 0,
    };
    for name in ["find-16", "find-32"] {
        let scenario = Scenario::builtin(name).unwrap();
        let mut env = Env::new(scenario.clone()).unwrap();
        let mut map = MentalMap::new(scenario.rows, scenario.cols);
        for seed in 0..100 {
            map.reset(env.reset(seed).unwrap());
            let mut walk = Default::default();
            while !env.is_done() {
                walk = waypoints.walk(&mut env, &mut map, w).unwrap();
            }
            let walk: gridnav_agent::Walk = walk;
            assert!(walk.terminated && walk.found_true_target, "{name} seed {seed}");
        }
    }
}
