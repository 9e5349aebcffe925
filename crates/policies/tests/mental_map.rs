//! The mental map (SPEC 6) on hand-drawn maps, and against a brute-force reference.

#![allow(clippy::needless_range_loop)] // grid tests index rows, columns and cells together

mod common;

use common::{env_on, world};
use gridnav_env::{Action, Env, Pos, Scenario, Stream, episode_rng};
use gridnav_policies::{InputScaling, MentalMap, OBSERVED_FREE, OBSERVED_WALL, Policy, UNOBSERVED, Weighted};
use rand::Rng;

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

/// A brute-force mental map: the SPEC's rules applied literally, with a full flood fill on
/// every step.
struct Reference {
    o: Vec<f32>,
    p: Vec<f32>,
    t: Vec<f32>,
    r: Vec<f32>,
}

impl Reference {
    fn new(n: usize) -> Self {
        Self {
            o: vec![0.5; n],
            p: vec![0.0; n],
            t: vec![0.0; n],
            r: vec![0.0; n],
        }
    }

    fn update(&mut self, env: &Env) {
        let obs = env.observation();
        let (rows, cols) = (obs.rows(), obs.cols());
        let a = obs.agent().row * cols + obs.agent().col;
        self.p[a] += 1.0;
        for v in &mut self.r {
            *v *= 0.99;
        }
        for i in 0..rows * cols {
            if let Some(cell) = obs.cell(i) {
                if cell.is_free() {
                    self.o[i] = 1.0;
                    self.r[i] = 1.0;
                } else {
                    self.o[i] = 0.0;
                    self.p[i] = -1.0;
                }
            }
        }
        self.t[a] = 0.0;
        for d in obs.detections() {
            self.t[d.row * cols + d.col] += 1.0;
        }
        let mut seen = vec![false; rows * cols];
        let mut stack = vec![a];
        seen[a] = true;
        while let Some(i) = stack.pop() {
            let (r, c) = (i / cols, i % cols);
            let mut n = Vec::new();
            if r > 0 {
                n.push(i - cols);
            }
            if r + 1 < rows {
                n.push(i + cols);
            }
            if c > 0 {
                n.push(i - 1);
            }
            if c + 1 < cols {
                n.push(i + 1);
            }
            for j in n {
                if !seen[j] && self.o[j] > 0.0 {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        for i in 0..rows * cols {
            if self.o[i] == 0.5 && !seen[i] {
                self.o[i] = 0.0;
            }
        }
    }
}

#[test]
fn matches_a_brute_force_reference_over_many_episodes() {
    for (k, scenario) in [Scenario::detection(), Scenario::sweep()].into_iter().enumerate() {
        let mut env = Env::new(scenario).unwrap();
        let mut m = MentalMap::new(64, 64);
        for seed in 0..30u64 {
            env.reset(seed).unwrap();
            m.reset(env.observation());
            let mut reference = Reference::new(64 * 64);
            reference.update(&env);
            let mut rng = episode_rng(seed + 100 * k as u64, Stream::Policy);
            let mut policy = Weighted::new(1.0);
            for step in 0..400 {
                assert_eq!(m.occupancy(), &reference.o[..], "M_O, seed {seed} step {step}");
                assert_eq!(m.path(), &reference.p[..], "M_P, seed {seed} step {step}");
                assert_eq!(m.detections(), &reference.t[..], "M_T, seed {seed} step {step}");
                assert_eq!(m.recency(), &reference.r[..], "M_R, seed {seed} step {step}");
                // Mix policy moves with random ones to reach odd configurations.
                let a = if rng.random_bool(0.3) {
                    Action::ALL[rng.random_range(0..4)]
                } else {
                    policy.act(&m)
                };
                let s = env.step(a).unwrap();
                let done = s.terminated || s.truncated;
                m.update(s.observation);
                reference.update(&env);
                if done {
                    break;
                }
            }
        }
    }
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

#[test]
fn input_vector_equals_the_written_input_at_every_step_and_scaling() {
    let mut env = Env::new(Scenario::detection()).unwrap();
    let first = env.reset(31).unwrap();
    let mut m = MentalMap::new(64, 64);
    m.reset(first);
    let mut teacher = Weighted::new(1.0);
    // a buffer full of garbage: write_input must overwrite every value
    let mut written = vec![7.0; 6 * 64 * 64];
    for step in 0..300 {
        for (ps, ts) in [(1.0, 1.0), (0.25, 0.5)] {
            let scaling = InputScaling {
                path: ps,
                targets: ts,
            };
            m.write_input(&mut written, scaling);
            assert_eq!(m.input(scaling), written, "step {step}, scaling ({ps}, {ts})");
        }
        let st = env.step(teacher.act(&m)).unwrap();
        let done = st.terminated || st.truncated;
        m.update(st.observation);
        if done {
            break;
        }
    }
}

/// A model's input spec reads back from its JSON (the manifest's `input` block), fills what
/// an older block lacks with the defaults, and its writer writes the paper's six layers,
/// `C_T` and a residual student's teacher layer, the last being the teacher's own `D'` of
/// the map, exactly.
#[test]
fn an_input_spec_round_trips_and_writes_the_teacher_layer() {
    use gridnav_env::{DetectionConfig, Env, Scenario};
    use gridnav_policies::{
        BAYES_THRESHOLD, INPUT_CHANNELS, InputLayers, InputScaling, InputSpec, InputWriter, MentalMap,
        Policy, TeacherSpec, Weighted,
    };
    let spec = InputSpec {
        teacher: Some(TeacherSpec::Weighted(1.0)),
        ..InputSpec::new(
            InputLayers::Standing,
            InputScaling {
                path: 0.5,
                targets: 1.0,
            },
        )
    };
    assert_eq!(spec.channels(), INPUT_CHANNELS + 2);
    assert_eq!(spec.teacher_channel(), Some(INPUT_CHANNELS + 1));
    assert_eq!(
        spec.layer_names().last().map(String::as_str),
        Some("D'_weighted:1")
    );
    let json = serde_json::to_string(&spec).unwrap();
    assert_eq!(serde_json::from_str::<InputSpec>(&json).unwrap(), spec);
    let older: InputSpec =
        serde_json::from_str(r#"{"layers": "paper", "scaling": {"path": 1.0, "targets": 1.0}}"#).unwrap();
    assert_eq!(older, InputSpec::default());
    assert_eq!(
        (older.detection, older.threshold),
        (DetectionConfig::default(), BAYES_THRESHOLD)
    );
    assert!(
        serde_json::from_str::<InputSpec>(
            r#"{"layers": "paper", "scaling": {"path": 1, "targets": 1}, "colour": 1}"#
        )
        .is_err()
    );

    let scenario = Scenario::detection();
    let mut env = Env::new(scenario.clone()).unwrap();
    let mut map = MentalMap::new(scenario.rows, scenario.cols);
    map.reset(env.reset(7).unwrap());
    let mut writer = InputWriter::of(&spec);
    writer.reset(7);
    let mut walker = Weighted::new(1.0);
    let n = map.len();
    let mut out = vec![0.0; spec.channels() * n];
    let mut want = vec![0.0; n];
    for _ in 0..40 {
        writer.observe(&map);
        writer.write(&map, &mut out);
        walker.compute(&map);
        walker.destination_map(&map, &mut want);
        assert_eq!(
            &out[(INPUT_CHANNELS + 1) * n..],
            &want[..],
            "the teacher layer is its D'"
        );
        let mut six = vec![0.0; INPUT_CHANNELS * n];
        map.write_input(&mut six, spec.scaling);
        assert_eq!(&out[..INPUT_CHANNELS * n], &six[..], "the paper's six, scaled");
        let step = env.step(walker.act(&map)).unwrap();
        if step.terminated || step.truncated {
            break;
        }
        map.update(step.observation);
    }
}
