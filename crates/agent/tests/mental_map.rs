//! The mental map (SPEC 6) on hand-drawn maps.

#![allow(clippy::needless_range_loop)] // grid tests index rows, columns and cells together

use gridnav_agent::{InputScaling, MentalMap, OBSERVED_FREE, OBSERVED_WALL, UNOBSERVED};
use gridnav_env::{Action, Pos};
use gridnav_test_support::drawn::{env_on, world};

const ROOM: [&str; 7] = [
    "################",
    "#A.....#.......#",
    "#......#.......#",
    "#..x...#...x...#",
    "#..............#",
    "#......#.......#",
    "################",
];

fn idx(p: (usize, usize)) -> usize {
    p.0 * 16 + p.1
}

#[test]
fn first_observation_sets_every_layer() {
    let env = env_on(&ROOM);
    let mut m = MentalMap::new(16, 16);
    m.reset(env.observation());
    let fov = env.field_of_view();
    for i in 0..256 {
        let cell = env.grid().unwrap().cells()[i];
        if fov.is_visible(i) {
            let want = if cell.is_free() {
                OBSERVED_FREE
            } else {
                OBSERVED_WALL
            };
            assert_eq!(m.occupancy()[i], want, "cell {i}");
            assert_eq!(m.recency()[i], if cell.is_free() { 1.0 } else { 0.0 });
            if !cell.is_free() {
                assert_eq!(m.path()[i], -1.0, "observed walls are -1 in M_P");
            }
        } else {
            // Unseen cells stay unobserved unless they are cut off (here: none are).
            assert!(m.occupancy()[i] == UNOBSERVED || m.occupancy()[i] == OBSERVED_WALL);
        }
    }
    assert_eq!(m.path()[idx((1, 1))], 1.0, "the start cell counts once");
    assert_eq!(m.detections()[idx((3, 3))], 1.0, "the visible target is in M_T");
    assert_eq!(m.agent(), Pos::new(1, 1));
    let mut input = vec![0.0; 6 * 256];
    m.write_input(&mut input, InputScaling::RAW);
    assert_eq!(&input[..256], m.occupancy());
    assert_eq!(&input[256..512], m.path());
    assert_eq!(input[5 * 256..].iter().sum::<f32>(), 1.0);
    assert_eq!(input[5 * 256 + idx((1, 1))], 1.0);
    assert_eq!(input[4 * 256 + idx((3, 3))], 1.0);
}

#[test]
fn path_targets_and_recency_evolve_step_by_step() {
    let mut env = env_on(&ROOM);
    let mut m = MentalMap::new(16, 16);
    m.reset(env.observation());
    let s = env.step(Action::Right).unwrap();
    m.update(s.observation);
    assert_eq!(m.path()[idx((1, 2))], 1.0);
    assert_eq!(m.path()[idx((1, 1))], 1.0);
    assert_eq!(m.detections()[idx((3, 3))], 2.0, "detected twice");
    let s = env.step(Action::Left).unwrap();
    m.update(s.observation);
    assert_eq!(m.path()[idx((1, 1))], 2.0, "revisits count");
    // Walk onto the target: M_T resets there.
    for a in [Action::Down, Action::Down, Action::Right, Action::Right] {
        let s = env.step(a).unwrap();
        m.update(s.observation);
    }
    assert_eq!(env.agent(), Pos::new(3, 3));
    assert_eq!(
        m.detections()[idx((3, 3))],
        0.0,
        "entering a target cell resets M_T"
    );
    // A cell seen long ago decays by 0.99 per step; the far room was never seen from the
    // left, so M_R is 0 there.
    let seen_now = env.field_of_view();
    for i in 0..256 {
        if seen_now.is_visible(i) && env.grid().unwrap().cells()[i].is_free() {
            assert_eq!(m.recency()[i], 1.0);
        } else {
            assert!(m.recency()[i] < 1.0);
        }
    }
}

#[test]
fn recency_decays_by_099_per_step() {
    // A corridor: the agent walks away from its start and the start drops out of sight.
    let drawing = [
        "################",
        "#A#.............",
        "#.#.#############",
        "#...#",
        "#####",
    ];
    let mut env = env_on(&drawing.map(|r| &r[..r.len().min(16)]));
    let mut m = MentalMap::new(16, 16);
    m.reset(env.observation());
    let start = idx((1, 1));
    let mut expected = 1.0f32;
    for a in [
        Action::Down,
        Action::Down,
        Action::Right,
        Action::Right,
        Action::Up,
        Action::Up,
    ] {
        let s = env.step(a).unwrap();
        m.update(s.observation);
        if env.field_of_view().is_visible(start) {
            expected = 1.0;
        } else {
            expected *= 0.99;
        }
        assert!((m.recency()[start] - expected).abs() < 1e-6);
    }
    assert!(expected < 1.0, "the start dropped out of sight");
}

#[test]
fn unreachable_unobserved_cells_are_filled_as_walls() {
    // The agent sits in a closed room; the outside is unobserved but cannot be reached once
    // the room's walls are seen.
    let drawing = [
        "################",
        "#.....##########",
        "#.A...#........#",
        "#.....#........#",
        "#######........#",
        "#..............#",
        "################",
    ];
    let env = env_on(&drawing);
    let mut m = MentalMap::new(16, 16);
    m.reset(env.observation());
    for r in 0..16 {
        for c in 0..16 {
            let i = idx((r, c));
            let inside = (1..=3).contains(&r) && (1..=5).contains(&c);
            if inside {
                assert_eq!(m.occupancy()[i], OBSERVED_FREE, "({r}, {c})");
            } else {
                assert_eq!(
                    m.occupancy()[i],
                    OBSERVED_WALL,
                    "({r}, {c}) is cut off and filled"
                );
            }
        }
    }
    assert!(!m.has_unobserved());
    // Filled cells are not observed walls: M_P stays 0 there.
    assert_eq!(m.path()[idx((5, 5))], 0.0);
}

#[test]
fn a_drawn_world_has_the_agent_where_drawn() {
    let w = world(&ROOM);
    assert_eq!(w.agent, Pos::new(1, 1));
    assert_eq!(w.targets.len(), 2);
}

#[test]
fn terrain_layers_keep_what_was_seen() {
    use gridnav_env::{Cell, Env, Grid, Scenario, Target, World};
    let mut grid = Grid::filled(16, 16, Cell::Wall);
    for c in 1..15 {
        grid.set(Pos::new(1, c), if c < 8 { Cell::Meadow } else { Cell::Forest });
    }
    for r in 2..10 {
        grid.set(Pos::new(r, 14), Cell::Meadow);
    }
    let mut s = Scenario::detection();
    s.rows = 16;
    s.cols = 16;
    let world = World {
        grid,
        agent: Pos::new(1, 1),
        targets: vec![Target {
            pos: Pos::new(9, 14),
            is_true: true,
        }],
        separation: None,
    };
    let mut env = Env::new(s).unwrap();
    env.reset_world(world, 0).unwrap();
    let mut m = MentalMap::new(16, 16);
    m.reset(env.observation());
    for c in 1..15 {
        let i = idx((1, c));
        assert_eq!(m.meadow()[i], if c < 8 { 1.0 } else { 0.0 }, "M_t1 at column {c}");
        assert_eq!(m.forest()[i], if c < 8 { 0.0 } else { 1.0 }, "M_t2 at column {c}");
    }
    // The corridor down column 14 is out of sight from (1, 1): not in M_t1 yet.
    assert_eq!(m.meadow()[idx((5, 14))], 0.0);
    // Walk to the corridor's top and look down: it appears; walking back keeps it.
    for _ in 0..13 {
        let st = env.step(Action::Right).unwrap();
        m.update(st.observation);
    }
    assert_eq!(m.meadow()[idx((5, 14))], 1.0);
    for _ in 0..13 {
        let st = env.step(Action::Left).unwrap();
        m.update(st.observation);
    }
    assert_eq!(m.meadow()[idx((5, 14))], 1.0, "terrain layers persist");
    assert!(
        m.recency()[idx((5, 14))] < 1.0,
        "but M_R decays once out of sight"
    );
    let mut input = vec![0.0; 6 * 256];
    m.write_input(&mut input, InputScaling::RAW);
    assert_eq!(&input[2 * 256..3 * 256], m.meadow());
    assert_eq!(&input[3 * 256..4 * 256], m.forest());
    assert_eq!(&input[4 * 256..5 * 256], m.detections());
}
