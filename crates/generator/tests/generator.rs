//! The label stream: Eq. 7 labels, determinism, independence from the consumer's pace.

use gridnav_env::{Cell, Env, Grid, Pos, Scenario, Target, World};
use gridnav_generator::{Generator, GeneratorConfig, GeneratorError, LabelSource, label};
use gridnav_policies::{MentalMap, TeacherSpec, Weighted};

fn config() -> GeneratorConfig {
    GeneratorConfig {
        shuffle_buffer: 64,
        queue: 8,
        seed: 5,
        ..GeneratorConfig::default()
    }
}

/// The shipped model's stream: a residual student of `bayes:3` over `belief:0.01`'s layer.
fn residual_config() -> GeneratorConfig {
    GeneratorConfig {
        teacher: TeacherSpec::Bayes(3.0),
        input_layers: gridnav_policies::InputLayers::Standing,
        input_teacher: Some(TeacherSpec::Belief(0.01)),
        ..config()
    }
}

#[test]
fn the_label_of_a_hand_built_map_is_equation_7() {
    // A closed corridor `A . . x`: everything is seen at once, nothing is left unobserved,
    // so D = w_t D_T + w_p M_P = 2 D_T + M_P for theta = 1, and D' = 1 / (D + 1).
    let mut s = Scenario::detection();
    s.rows = 16;
    s.cols = 16;
    let mut grid = Grid::filled(16, 16, Cell::Wall);
    for c in 1..=4 {
        grid.set(Pos::new(1, c), Cell::Meadow);
    }
    let world = World {
        grid,
        agent: Pos::new(1, 1),
        targets: vec![Target {
            pos: Pos::new(1, 4),
            is_true: true,
        }],
        separation: None,
    };
    let mut env = Env::new(s).unwrap();
    env.reset_world(world, 0).unwrap();
    let mut map = MentalMap::new(16, 16);
    map.reset(env.observation());
    let sample = label(&map, &mut Weighted::new(1.0), gridnav_policies::InputScaling::RAW);
    let at = |c: usize| 16 + c;
    // D_T = 3, 2, 1, 0 and M_P = 1, 0, 0, 0 -> D = 7, 4, 2, 0.
    for (c, want) in [(1, 1.0 / 8.0), (2, 1.0 / 5.0), (3, 1.0 / 3.0), (4, 1.0)] {
        assert_eq!(sample.target[at(c)], want, "column {c}");
        assert_eq!(sample.mask[at(c)], 1.0);
    }
    for i in 0..256 {
        if !(17..=20).contains(&i) {
            assert_eq!(sample.target[i], 0.0, "walls get 0");
            assert_eq!(sample.mask[i], 0.0, "walls are masked out");
        }
    }
    assert_eq!(sample.input[5 * 256 + at(1)], 1.0, "agent layer");
    assert_eq!(sample.input[4 * 256 + at(4)], 1.0, "target layer");
}

fn take(generator: &mut Generator, n: usize, pause: impl Fn(usize) -> u64) -> Vec<gridnav_generator::Sample> {
    (0..n)
        .map(|k| {
            std::thread::sleep(std::time::Duration::from_micros(pause(k)));
            generator.next_sample().unwrap()
        })
        .collect()
}

#[test]
fn same_seed_same_stream_at_any_pace() {
    let mut a = Generator::start(&config()).unwrap();
    let fast = take(&mut a, 300, |_| 0);
    let mut b = Generator::start(&config()).unwrap();
    // A consumer that stalls now and then, so the workers run ahead and fill their queues.
    let slow = take(&mut b, 300, |k| if k % 37 == 0 { 20_000 } else { 0 });
    assert!(fast == slow, "the stream depends on the consumer's pace");
    assert_eq!(b.position(), 300);
    let mut other = Generator::start(&GeneratorConfig { seed: 6, ..config() }).unwrap();
    assert!(
        take(&mut other, 50, |_| 0) != fast[..50],
        "another seed gives another stream"
    );
}

#[test]
fn skipping_resumes_the_stream() {
    let mut a = Generator::start(&config()).unwrap();
    let all = take(&mut a, 120, |_| 0);
    let mut b = Generator::start(&config()).unwrap();
    b.skip(70).unwrap();
    let rest = take(&mut b, 50, |_| 0);
    assert!(
        rest == all[70..],
        "skip(n) continues exactly where n samples left off"
    );
}

#[test]
fn samples_are_well_formed_and_shuffled() {
    let mut g = Generator::start(&config()).unwrap();
    let samples = take(&mut g, 200, |_| 0);
    let n = 64 * 64;
    for s in &samples {
        assert_eq!((s.input.len(), s.target.len(), s.mask.len()), (6 * n, n, n));
        assert!(s.target.iter().all(|v| (0.0..=1.0).contains(v)));
        assert!(s.mask.iter().all(|&m| m == 0.0 || m == 1.0));
        assert_eq!(s.input[5 * n..].iter().sum::<f32>(), 1.0, "one agent");
        for i in 0..n {
            if s.mask[i] == 0.0 {
                assert_eq!(s.target[i], 0.0);
            }
        }
    }
    // The unshuffled source gives consecutive steps of one episode; the shuffle mixes them.
    let mut src = LabelSource::new(&config(), 0).unwrap();
    let a = src.next_sample().unwrap();
    let b = src.next_sample().unwrap();
    let agent = |s: &gridnav_generator::Sample| s.input[5 * n..].iter().position(|&v| v == 1.0).unwrap();
    let step = |x: usize, y: usize| (x / 64).abs_diff(y / 64) + (x % 64).abs_diff(y % 64);
    assert!(
        step(agent(&a), agent(&b)) <= 1,
        "consecutive raw samples are one move apart"
    );
    let jumps = samples
        .windows(2)
        .filter(|w| step(agent(&w[0]), agent(&w[1])) > 1)
        .count();
    assert!(
        jumps > 150,
        "shuffled neighbours should rarely be one move apart ({jumps} jumps of 199)"
    );
}

#[test]
fn bad_configs_are_errors() {
    assert!(
        Generator::start(&GeneratorConfig {
            workers: 0,
            ..config()
        })
        .is_err()
    );
    let e = Generator::start(&GeneratorConfig {
        input_scaling: gridnav_policies::InputScaling {
            path: f32::NAN,
            targets: 1.0,
        },
        ..config()
    })
    .err()
    .expect("a NaN scaling is refused")
    .to_string();
    assert!(e.contains("input_scaling.path"), "{e}");
    assert!(LabelSource::on_seeds(&config(), vec![]).is_err());
}

/// A worker whose episode cannot be generated hands its typed error to the consumer, with
/// the cause attached once (not flattened into a string, not printed twice).
#[test]
fn a_failing_worker_reports_its_cause() {
    // Maps must hit a narrow free fraction in one draw: some episodes can, most cannot.
    let mut scenario = Scenario::detection();
    // (Detection maps' free fractions spread over about 0.58-0.68.)
    scenario.caves.min_free_fraction = 0.60;
    scenario.caves.max_free_fraction = 0.65;
    scenario.caves.max_redraws = 1;
    let failure = (0..200)
        .find_map(|seed| {
            let config = GeneratorConfig {
                scenario: scenario.clone(),
                seed,
                shuffle_buffer: 1,
                ..config()
            };
            let mut g = Generator::start(&config).ok()?; // the first episodes must generate
            (0..5_000).find_map(|_| g.next_sample().err())
        })
        .expect("some stream meets a map that cannot be generated");
    let GeneratorError::Worker { source, .. } = &failure else {
        panic!("expected a worker error, got {failure:?}");
    };
    assert!(
        matches!(
            **source,
            GeneratorError::Env(gridnav_env::EnvError::Generation { .. })
        ),
        "{source:?}"
    );
    let mut chain = vec![failure.to_string()];
    let mut cause = std::error::Error::source(&failure);
    while let Some(c) = cause {
        chain.push(c.to_string());
        cause = c.source();
    }
    let text = chain.join(": ");
    assert_eq!(text.matches("no map with a free fraction").count(), 1, "{text}");
    assert!(text.starts_with("label worker"), "{text}");
}

/// The episode cap starts a new episode after `max_episode_steps` labelled steps, so a
/// teacher stuck in a loop cannot fill the stream; below the cap nothing changes.
#[test]
fn episodes_are_cut_at_the_cap() {
    let capped = GeneratorConfig {
        max_episode_steps: 20,
        ..config()
    };
    let mut source = LabelSource::new(&capped, 0).unwrap();
    for _ in 0..200 {
        source.next_sample().unwrap();
    }
    // 200 samples of at most 20 steps each: at least 10 episodes (the first included).
    assert!(source.episodes() >= 10, "{} episodes", source.episodes());
    let mut whole = LabelSource::new(&config(), 0).unwrap();
    let mut loose = LabelSource::new(
        &GeneratorConfig {
            max_episode_steps: 100_000,
            ..config()
        },
        0,
    )
    .unwrap();
    for _ in 0..500 {
        assert_eq!(whole.next_sample().unwrap(), loose.next_sample().unwrap());
    }
}

/// `belief = 0` labels as the paper's teacher does, sample for sample; a positive threshold
/// changes some labels (cells ruled out are no longer targets in `D'`), and a threshold
/// outside [0, 1] or a theta other than 1 is refused, naming the field.
#[test]
fn the_belief_teacher_labels_as_the_teacher_at_zero_and_otherwise_differs() {
    let source = |belief: Option<f32>| {
        let c = GeneratorConfig {
            teacher: belief.map_or(TeacherSpec::default(), TeacherSpec::Belief),
            ..config()
        };
        let mut s = LabelSource::new(&c, 0).unwrap();
        (0..600).map(|_| s.next_sample().unwrap()).collect::<Vec<_>>()
    };
    let teacher = source(None);
    let zero = source(Some(0.0));
    assert!(
        teacher
            .iter()
            .zip(&zero)
            .all(|(a, b)| a.target == b.target && a.input == b.input)
    );
    let belief = source(Some(0.1));
    let differ = teacher
        .iter()
        .zip(&belief)
        .filter(|(a, b)| a.target != b.target)
        .count();
    assert!(
        differ > 0,
        "the belief teacher never labelled differently in 600 steps"
    );
    let bad = GeneratorConfig {
        teacher: TeacherSpec::Belief(1.5),
        ..config()
    };
    let e = Generator::start(&bad).err().expect("refused").to_string();
    assert!(e.contains("teacher") && e.contains("[0, 1]"), "{e}");
    // The older spelling reads into `teacher`; a belief threshold with another theta is refused.
    let older: GeneratorConfig = serde_json::from_str(r#"{"theta": 1.0, "belief": 0.1}"#).unwrap();
    assert_eq!(older.teacher, TeacherSpec::Belief(0.1));
    let older: GeneratorConfig = serde_json::from_str(r#"{"theta": 1.0, "bayes": 3.0}"#).unwrap();
    assert_eq!(older.teacher, TeacherSpec::Bayes(3.0));
    let older: GeneratorConfig = serde_json::from_str(r#"{"theta": -0.5}"#).unwrap();
    assert_eq!(older.teacher, TeacherSpec::Weighted(-0.5));
    for bad in [
        r#"{"theta": 0.5, "belief": 0.1}"#,
        r#"{"teacher": "weighted:1", "theta": 1.0}"#,
    ] {
        let e = serde_json::from_str::<GeneratorConfig>(bad)
            .unwrap_err()
            .to_string();
        assert!(e.contains("teacher"), "{e}");
    }
    let json = serde_json::to_string(&GeneratorConfig {
        teacher: TeacherSpec::Bayes(3.0),
        ..config()
    })
    .unwrap();
    assert!(json.contains(r#""teacher":"bayes:3""#), "{json}");
    assert_eq!(
        serde_json::from_str::<GeneratorConfig>(&json).unwrap().teacher,
        TeacherSpec::Bayes(3.0)
    );
}

/// With `belief_filter` the label is a function of the input: the paper teacher's `D'` of
/// the sample's own six layers (what `nn-perfect` computes from them), sample for sample;
/// without it the belief teacher's labels are not (they depend on evidence the input lacks).
/// A filter without a `belief:THRESHOLD` teacher is refused.
#[test]
fn belief_filtered_inputs_carry_everything_their_label_depends_on() {
    use gridnav_policies::{INPUT_CHANNELS, Predictor, TeacherPredictor};
    let samples = |belief_filter| {
        let c = GeneratorConfig {
            teacher: TeacherSpec::Belief(0.1),
            belief_filter,
            ..config()
        };
        let mut s = LabelSource::new(&c, 0).unwrap();
        (0..600).map(|_| s.next_sample().unwrap()).collect::<Vec<_>>()
    };
    let (rows, cols) = (64, 64);
    let mut perfect = TeacherPredictor::new(1.0);
    let mut out = vec![0.0; rows * cols];
    let mut label_of_input = |input: &[f32]| {
        perfect.predict(input, 1, rows, cols, &mut out).unwrap();
        out.clone()
    };
    let filtered = samples(true);
    for (k, s) in filtered.iter().enumerate() {
        assert_eq!(s.input.len(), INPUT_CHANNELS * rows * cols);
        assert_eq!(label_of_input(&s.input), s.target, "sample {k}");
    }
    let unfiltered = samples(false);
    let mismatched = unfiltered
        .iter()
        .filter(|s| label_of_input(&s.input) != s.target)
        .count();
    assert!(mismatched > 0, "without the filter every label matched its input");
    let bad = GeneratorConfig {
        belief_filter: true,
        ..config()
    };
    let e = Generator::start(&bad).err().expect("refused").to_string();
    assert!(e.contains("belief_filter"), "{e}");
}

/// With `symmetries = 8` the stream is the plain stream's samples in the same order, each
/// turned or mirrored (input, label and mask by the same symmetry) by one of the eight,
/// all of which occur; it is as reproducible as the plain one, the same after a skip, and
/// refused on a grid the symmetries do not fit.
#[test]
fn augmented_samples_are_the_plain_ones_turned() {
    use gridnav_policies::{Symmetries, Symmetry};
    let augmented = GeneratorConfig {
        symmetries: Symmetries::ALL,
        ..config()
    };
    let plain = take(&mut Generator::start(&config()).unwrap(), 120, |_| 0);
    let turned = take(&mut Generator::start(&augmented).unwrap(), 120, |_| 0);
    let mut seen = [0usize; 8];
    let turn = |s: Symmetry, v: &[f32]| {
        let mut out = vec![0.0; v.len()];
        s.transform(v, 64, 64, &mut out);
        out
    };
    for (p, t) in plain.iter().zip(&turned) {
        let k = Symmetry::ALL
            .iter()
            .position(|&s| turn(s, &p.input) == t.input)
            .expect("each augmented input is a plain one turned");
        let s = Symmetry::ALL[k];
        assert_eq!(turn(s, &p.target), t.target, "the label turns with its input");
        assert_eq!(turn(s, &p.mask), t.mask, "the mask turns with its input");
        seen[k] += 1;
    }
    assert!(seen.iter().all(|&c| c > 0), "every symmetry occurs: {seen:?}");
    assert!(
        turned == take(&mut Generator::start(&augmented).unwrap(), 120, |_| 0),
        "the same seed turns the same way"
    );
    let mut resumed = Generator::start(&augmented).unwrap();
    resumed.skip(70).unwrap();
    assert!(
        take(&mut resumed, 50, |_| 0) == turned[70..],
        "skip(n) resumes the turns too"
    );
    let mut wide = config();
    wide.scenario.cols = 48;
    let e = Generator::start(&GeneratorConfig {
        symmetries: Symmetries::ALL,
        ..wide
    })
    .err()
    .expect("eight symmetries of a 64 x 48 grid are refused")
    .to_string();
    assert!(e.contains("symmetries"), "{e}");
}

/// `bayes:3`'s labels depend on the misses, which the six paper layers do not hold; with
/// `input_layers = "standing"` they are a function of the seven: `D'` rebuilt from `M_O`,
/// `M_P`, `M_T` and `C_T` alone (`TeacherPredictor::bayes`: the candidates are the cells with
/// `C_T > 0`, each `3 ln(100) (1 - C_T)` steps farther) is the label, sample for sample.
/// `C_T` is a standing: 0 where nothing was detected, in [0, 1], exactly 1 for the likeliest
/// candidate when there is one.
#[test]
fn evidence_inputs_carry_everything_the_bayesian_label_depends_on() {
    use gridnav_policies::{INPUT_CHANNELS, InputLayers, Predictor, TeacherPredictor};
    let c = GeneratorConfig {
        teacher: TeacherSpec::Bayes(3.0),
        input_layers: InputLayers::Standing,
        ..config()
    };
    let mut source = LabelSource::new(&c, 0).unwrap();
    let (rows, cols) = (64, 64);
    let n = rows * cols;
    let mut perfect = TeacherPredictor::bayes(3.0);
    let mut rebuilt = vec![0.0; n];
    let (mut weighed, mut dropped) = (0, 0);
    for k in 0..600 {
        let s = source.next_sample().unwrap();
        assert_eq!(s.input.len(), (INPUT_CHANNELS + 1) * n);
        let (detected, standing) = (&s.input[4 * n..5 * n], &s.input[6 * n..]);
        for (&c, &t) in standing.iter().zip(detected) {
            assert!((0.0..=1.0).contains(&c), "sample {k}: C_T = {c}");
            assert!(
                t > 0.0 || c == 0.0,
                "sample {k}: a standing where nothing was detected"
            );
        }
        let candidates: Vec<f32> = standing.iter().copied().filter(|&c| c > 0.0).collect();
        let best = candidates.iter().copied().fold(0.0f32, f32::max);
        assert!(
            candidates.is_empty() || best == 1.0,
            "sample {k}: the likeliest stands at {best}"
        );
        perfect.predict(&s.input, 1, rows, cols, &mut rebuilt).unwrap();
        assert_eq!(rebuilt, s.target, "sample {k}");
        // What sets this teacher apart from theta = 1: a detected cell left out, a candidate
        // weighed (its head start rounds to at least one step).
        dropped += usize::from(detected.iter().filter(|&&t| t > 0.0).count() > candidates.len());
        weighed += usize::from(candidates.iter().any(|&c| 3.0 * 100f32.ln() * (1.0 - c) >= 0.5));
    }
    assert!(
        weighed > 0 && dropped > 0,
        "{weighed} states weighed candidates, {dropped} dropped one"
    );
}

/// The level gate is exact: a residual student of `bayes:3` over `belief:0.01`'s layer (the
/// shipped model's stream) records `level_gate`, and wherever its input is settled (no
/// candidate stands below the likeliest: `C_T` 0 or 1 in every cell) the label is the teacher
/// layer itself, value for value, so the controller loses nothing by acting on that layer
/// there. Both kinds of state occur (settled ones about half of a long stream's), and where
/// a state is not settled the two maps differ in most. No other stream records the gate.
#[test]
fn where_the_candidates_stand_level_the_label_is_the_teacher_layer() {
    use gridnav_policies::InputLayers;
    let c = residual_config();
    let spec = c.input_spec();
    assert!(spec.level_gate, "{spec:?}");
    let mut source = LabelSource::new(&c, 0).unwrap();
    let n = 64 * 64;
    let (mut settled, mut differ, total) = (0, 0, 400);
    for k in 0..total {
        let s = source.next_sample().unwrap();
        match spec.settled(&s.input) {
            Some(layer) => {
                settled += 1;
                assert_eq!(layer.len(), n);
                assert_eq!(
                    layer,
                    &s.target[..],
                    "sample {k}: settled, but the label is not the teacher layer"
                );
            }
            None => differ += usize::from(s.input[7 * n..] != s.target[..]),
        }
    }
    assert!(
        settled >= total / 20 && differ >= total / 2,
        "{settled} of {total} samples settled, {differ} unsettled ones with a label of their own"
    );
    // A gated student's stream without the settled states: none is left, the others as they
    // come (the same labels of the same teacher's walk).
    let mut skipping = LabelSource::new(
        &GeneratorConfig {
            skip_settled: true,
            ..c.clone()
        },
        0,
    )
    .unwrap();
    let mut plain = LabelSource::new(&c, 0).unwrap();
    for k in 0..60 {
        let s = skipping.next_sample().unwrap();
        assert!(spec.settled(&s.input).is_none(), "sample {k} is settled");
        let same = loop {
            let p = plain.next_sample().unwrap();
            if spec.settled(&p.input).is_none() {
                break p;
            }
        };
        assert_eq!(s.target, same.target, "sample {k}");
    }
    for other in [
        GeneratorConfig {
            teacher: TeacherSpec::Bayes(3.0),
            input_layers: InputLayers::Standing,
            input_teacher: Some(TeacherSpec::Weighted(1.0)),
            ..config()
        },
        GeneratorConfig {
            teacher: TeacherSpec::Belief(0.01),
            input_layers: InputLayers::Standing,
            input_teacher: Some(TeacherSpec::Belief(0.01)),
            ..config()
        },
        GeneratorConfig {
            teacher: TeacherSpec::Bayes(3.0),
            input_layers: InputLayers::Standing,
            ..config()
        },
        config(),
    ] {
        let spec = other.input_spec();
        assert!(!spec.level_gate, "{spec:?}");
        let e = GeneratorConfig {
            skip_settled: true,
            ..other
        }
        .validate()
        .unwrap_err()
        .to_string();
        assert!(e.contains("skip_settled"), "{e}");
    }
}

/// A source on fixed seeds (the validation set) keeps every step with `skip_settled`: the
/// same samples as without it, so that an episode with no unsettled state cannot hold it up.
#[test]
fn a_fixed_seed_source_keeps_the_settled_states() {
    let c = residual_config();
    let skipping = GeneratorConfig {
        skip_settled: true,
        ..c.clone()
    };
    let (mut a, mut b) = (
        LabelSource::on_seeds(&c, vec![9000]).unwrap(),
        LabelSource::on_seeds(&skipping, vec![9000]).unwrap(),
    );
    let mut settled = 0;
    for _ in 0..200 {
        let (x, y) = (a.next_sample().unwrap(), b.next_sample().unwrap());
        settled += usize::from(c.input_spec().settled(&x.input).is_some());
        assert_eq!(x.target, y.target);
    }
    assert!(settled > 0);
}
