//! The mental map (SPEC 6) along teachers' episodes: against a brute-force reference, its
//! written input at every step, and a model's input spec with the teacher layer (the
//! agent's state, the teachers and the controller's input together, hence here at the
//! facade; the hand-drawn tests live in gridnav-agent).

#![allow(clippy::needless_range_loop)] // grid tests index rows, columns and cells together

use gridnav_env::{Action, Env, Scenario, Stream, episode_rng};
use gridnav_policies::{InputScaling, MentalMap, Policy, Weighted};
use rand::Rng;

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
