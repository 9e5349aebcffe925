//! Dynamics and rewards (SPEC 4), observation contents (SPEC 3), determinism.

#![allow(clippy::needless_range_loop)] // grid tests index rows, columns and cells together

use gridnav_env::{
    Action, Cell, Env, EnvError, Goal, Grid, Layer, Pos, Scenario, Stream, Target, World, episode_rng,
};
use rand::Rng;

/// A 16x16 room: walls on the border, `cell` inside.
fn room(cell: Cell) -> Grid {
    let mut g = Grid::filled(16, 16, Cell::Wall);
    for r in 1..15 {
        for c in 1..15 {
            g.set(Pos::new(r, c), cell);
        }
    }
    g
}

fn world(grid: Grid, agent: Pos, targets: &[(Pos, bool)]) -> World {
    World {
        grid,
        agent,
        targets: targets
            .iter()
            .map(|&(pos, is_true)| Target { pos, is_true })
            .collect(),
        separation: None,
    }
}

fn small(mut s: Scenario) -> Scenario {
    s.rows = 16;
    s.cols = 16;
    s
}

#[test]
fn a_move_into_a_wall_leaves_the_agent_in_place() {
    for scenario in [Scenario::detection(), Scenario::sweep()] {
        let mut env = Env::new(scenario).unwrap();
        for seed in 0..1000 {
            env.reset(seed).unwrap();
            let mut rng = episode_rng(seed, Stream::Policy);
            let grid = env.grid().unwrap().clone();
            for _ in 0..100 {
                let before = env.agent();
                let a = Action::ALL[rng.random_range(0..4)];
                let target = grid.neighbour(before, a).unwrap();
                let s = env.step(a).unwrap();
                let (moved, done) = (s.info.moved, s.terminated || s.truncated);
                if grid.at(target).is_free() {
                    assert!(moved);
                    assert_eq!(env.agent(), target);
                } else {
                    assert!(!moved, "seed {seed}: moved into a wall");
                    assert_eq!(env.agent(), before, "seed {seed}: moved into a wall");
                }
                if done {
                    break;
                }
            }
        }
    }
}

#[test]
fn same_seed_and_actions_give_the_same_episode() {
    let run = |seed: u64| {
        let mut env = Env::new(Scenario::detection()).unwrap();
        env.reset(seed).unwrap();
        let mut rng = episode_rng(99, Stream::Policy);
        let mut trace = Vec::new();
        for _ in 0..500 {
            let s = env.step(Action::ALL[rng.random_range(0..4)]).unwrap();
            let mut layers = vec![0.0; 6 * 64 * 64];
            s.observation.write_layers(&mut layers);
            trace.push((
                s.reward,
                s.terminated,
                s.truncated,
                s.info,
                s.observation.detections().to_vec(),
                layers,
            ));
            if s.terminated || s.truncated {
                break;
            }
        }
        trace
    };
    for seed in [0, 3, 17] {
        assert_eq!(run(seed), run(seed), "seed {seed}");
    }
}

#[test]
fn sweep_clears_every_target_and_ends_when_all_are() {
    let s = small(Scenario::sweep());
    let mut env = Env::new(s).unwrap();
    let targets = [(Pos::new(1, 3), false), (Pos::new(1, 5), false)];
    env.reset_world(world(room(Cell::Free), Pos::new(1, 1), &targets), 0)
        .unwrap();
    let r1 = env.step(Action::Right).unwrap();
    assert_eq!(r1.info.cleared, None);
    let r2 = env.step(Action::Right).unwrap();
    assert_eq!(r2.info.cleared, Some(Pos::new(1, 3)));
    assert!(!r2.terminated);
    env.step(Action::Right).unwrap();
    let last = env.step(Action::Right).unwrap();
    assert_eq!(last.info.cleared, Some(Pos::new(1, 5)));
    assert!(last.terminated && !last.truncated);
    assert_eq!(env.steps(), 4);
    assert!(matches!(env.step(Action::Up), Err(EnvError::EpisodeOver)));
    assert!(env.targets().iter().all(|t| t.cleared));
}

#[test]
fn detection_clears_false_alarms_and_ends_on_the_true_target() {
    let mut s = small(Scenario::detection());
    s.rewards.clear_target = 100.0;
    s.rewards.find_true_target = 1000.0;
    s.rewards.meadow_step = Some(-1.0);
    s.rewards.forest_step = Some(-10.0);
    let mut grid = room(Cell::Meadow);
    grid.set(Pos::new(1, 2), Cell::Forest);
    let mut env = Env::new(s).unwrap();
    let targets = [(Pos::new(1, 2), false), (Pos::new(1, 3), true)];
    env.reset_world(world(grid, Pos::new(1, 1), &targets), 0).unwrap();
    let a = env.step(Action::Right).unwrap();
    assert_eq!(a.info.cleared, Some(Pos::new(1, 2)));
    assert_eq!(a.reward, -10.0 + 100.0, "forest step plus a cleared false alarm");
    assert!(!a.terminated);
    let b = env.step(Action::Right).unwrap();
    assert!(b.info.found_true_target && b.terminated);
    assert_eq!(b.reward, -1.0 + 1000.0);
    assert_eq!(b.info.cleared, None);
}

#[test]
fn max_steps_truncates_and_says_so() {
    let mut s = small(Scenario::sweep());
    s.max_steps = 5;
    let mut env = Env::new(s).unwrap();
    env.reset_world(
        world(room(Cell::Free), Pos::new(1, 1), &[(Pos::new(10, 10), false)]),
        0,
    )
    .unwrap();
    for k in 1..=5 {
        let st = env.step(Action::Up).unwrap();
        assert_eq!(st.truncated, k == 5, "step {k}");
        assert!(!st.terminated);
        assert_eq!(st.reward, -1.0);
    }
    assert!(env.is_done());
    assert!(env.step(Action::Up).is_err());
}

#[test]
fn the_observation_holds_only_what_is_visible() {
    let mut env = Env::new(Scenario::detection()).unwrap();
    for seed in 0..50 {
        let obs = env.reset(seed).unwrap().clone();
        let n = 64 * 64;
        let mut layers = vec![0.0f32; 6 * n];
        obs.write_layers(&mut layers);
        let fov = env.field_of_view();
        let grid = env.grid().unwrap();
        for i in 0..n {
            let seen = fov.is_visible(i);
            assert_eq!(obs.cell(i).is_some(), seen);
            let wall = layers[i] == 1.0;
            let free = layers[n + i] == 1.0;
            assert_eq!(wall, seen && grid.cells()[i] == Cell::Wall);
            assert_eq!(free, seen && grid.cells()[i].is_free());
            assert_eq!(layers[4 * n + i] == 1.0, seen && grid.cells()[i] == Cell::Meadow);
            assert_eq!(layers[5 * n + i] == 1.0, seen && grid.cells()[i] == Cell::Forest);
            assert_eq!(layers[2 * n + i] == 1.0, obs.layer_value(Layer::Targets, i));
            if layers[2 * n + i] == 1.0 {
                assert!(seen, "a target detected out of sight");
            }
        }
        assert_eq!(
            layers[3 * n..4 * n].iter().sum::<f32>(),
            1.0,
            "agent layer is one-hot"
        );
        let a = obs.agent();
        assert_eq!(layers[3 * n + a.row * 64 + a.col], 1.0);
    }
}

#[test]
fn sweep_detects_every_visible_target() {
    let mut env = Env::new(Scenario::sweep()).unwrap();
    for seed in 0..100 {
        env.reset(seed).unwrap();
        let obs = env.observation();
        let visible: Vec<Pos> = env
            .targets()
            .iter()
            .filter(|t| env.field_of_view().is_visible(t.pos.row * 64 + t.pos.col))
            .map(|t| t.pos)
            .collect();
        assert_eq!(obs.detections(), &visible[..]);
    }
}

#[test]
fn reset_world_rejects_bad_worlds() {
    let mut env = Env::new(small(Scenario::sweep())).unwrap();
    let bad_agent = world(room(Cell::Free), Pos::new(0, 0), &[(Pos::new(3, 3), false)]);
    assert!(matches!(
        env.reset_world(bad_agent, 0),
        Err(EnvError::BadAgent(_))
    ));
    let bad_target = world(room(Cell::Free), Pos::new(1, 1), &[(Pos::new(0, 3), false)]);
    assert!(matches!(
        env.reset_world(bad_target, 0),
        Err(EnvError::BadTarget(_))
    ));
    let twice = world(
        room(Cell::Free),
        Pos::new(1, 1),
        &[(Pos::new(3, 3), false), (Pos::new(3, 3), false)],
    );
    assert!(matches!(env.reset_world(twice, 0), Err(EnvError::BadTarget(_))));
    assert!(matches!(env.step(Action::Up), Err(EnvError::EpisodeOver)));
    let _ = Goal::ClearAll;
}

/// The environment remembers each cell's field of view for the episode's grid: what it
/// shows at every step, revisits and bumps into walls included, equals line of sight
/// computed afresh from the agent's cell, over several episodes of one environment (a new
/// grid each) and both line-of-sight variants.
#[test]
fn remembered_fields_of_view_equal_fresh_ones() {
    use gridnav_env::{FieldOfView, LineOfSight};
    for variant in [LineOfSight::Libtcod, LineOfSight::ExactSymmetric] {
        let scenario = Scenario {
            line_of_sight: variant,
            ..Scenario::detection()
        };
        let mut env = Env::new(scenario).unwrap();
        let mut fresh = FieldOfView::new();
        let mut rng = episode_rng(7, Stream::Policy);
        let mut revisits = 0;
        for seed in [1, 2, 3] {
            env.reset(seed).unwrap();
            let mut seen = std::collections::HashSet::new();
            for step in 0..400 {
                let s = env.step(Action::ALL[rng.random_range(0..4)]).unwrap();
                let (done, visible) = (s.terminated || s.truncated, s.observation.visible().to_vec());
                let grid = env.grid().unwrap();
                fresh.compute_with(grid, env.agent(), variant);
                assert_eq!(visible, fresh.cells(), "{variant:?} seed {seed} step {step}");
                revisits += usize::from(!seen.insert(env.agent()));
                if done {
                    break;
                }
            }
        }
        assert!(
            revisits > 100,
            "the walk returns to cells it has seen ({revisits})"
        );
    }
}
