//! The value map of Algorithm 1 (SPEC 9) and the neural-network policy with a perfect
//! predictor.

#![allow(clippy::needless_range_loop)] // grid tests index rows, columns and cells together

use gridnav_agent::{DistanceMap, MentalMap};
use gridnav_controller::{NnPolicy, Reduction, TeacherPredictor, ValueMap, ValueMapConfig};
use gridnav_controller::{propagate, temporary_values};
use gridnav_env::{DetectionConfig, Scenario, Stream, episode_rng};
use gridnav_teachers::{Runner, Weighted};
use gridnav_test_support::drawn::env_on;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, RngSeed, TestRunner};

const OPEN: [&str; 8] = [
    "################",
    "#..............#",
    "#..............#",
    "#......A.......#",
    "#......#.......#",
    "#..............#",
    "#..............#",
    "################",
];

fn map_of(drawing: &[&str]) -> MentalMap {
    let env = env_on(drawing);
    let mut m = MentalMap::new(16, 16);
    m.reset(env.observation());
    m
}

/// Brute force Eq. 12: iterate `V''(c) = max(V'(c), mu max_n V''(n))` to a fixed point.
fn iterate(map: &MentalMap, v: &[f32], mu: f32) -> Vec<f32> {
    let (rows, cols) = (map.rows(), map.cols());
    let mut cur: Vec<f32> = (0..v.len())
        .map(|i| if map.traversable(i) { v[i] } else { 0.0 })
        .collect();
    loop {
        let mut next = cur.clone();
        for i in 0..cur.len() {
            if !map.traversable(i) {
                continue;
            }
            let (r, c) = (i / cols, i % cols);
            let mut best = 0.0f32;
            for (dr, dc) in [(-1i32, 0i32), (1, 0), (0, -1), (0, 1)] {
                let (rr, cc) = (r as i32 + dr, c as i32 + dc);
                if rr >= 0 && cc >= 0 && (rr as usize) < rows && (cc as usize) < cols {
                    let j = rr as usize * cols + cc as usize;
                    if map.traversable(j) {
                        best = best.max(cur[j]);
                    }
                }
            }
            next[i] = cur[i].max(mu * best);
        }
        if next == cur {
            return cur;
        }
        cur = next;
    }
}

#[test]
fn exact_propagation_equals_iteration_to_convergence() {
    let m = map_of(&OPEN);
    let mut runner = TestRunner::new(Config {
        cases: 200,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(11),
        failure_persistence: None,
        ..Config::default()
    });
    let strategy = prop::collection::vec(prop_oneof![3 => Just(0.0f32), 1 => 0.0f32..2.0], 256);
    runner
        .run(&strategy, |v| {
            let want = iterate(&m, &v, 0.95);
            let mut got = v.clone();
            for i in 0..256 {
                if !m.traversable(i) {
                    got[i] = 0.0;
                }
            }
            propagate(&m, &mut got, 0.95, &mut Default::default());
            for i in 0..256 {
                prop_assert!(
                    (got[i] - want[i]).abs() <= 1e-6 * want[i].max(1.0),
                    "cell {}: {} vs {}",
                    i,
                    got[i],
                    want[i]
                );
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn equations_10_and_11_on_hand_built_layers() {
    let m = map_of(&OPEN);
    let mut d = DistanceMap::new();
    let dest = 16 + 1;
    d.from_cell(&m, dest);
    let mut v: Vec<f32> = (0..256).map(|i| (i % 7) as f32 * 0.1).collect();
    let before = v.clone();
    temporary_values(&m, &mut v, &d, 0.99, Reduction::Recency);
    for i in 0..256 {
        if m.occupancy()[i] == 0.0 {
            assert_eq!(v[i], 0.0);
            continue;
        }
        let lambda = if m.detections()[i] > 0.0 {
            1.0
        } else {
            1.0 - m.recency()[i]
        };
        let near = 1.0 / (d.get(i) as f32 + 1.0);
        assert_eq!(v[i], lambda * (0.99 * before[i] + near), "cell {i}");
    }
    // Free cells in view were just seen (M_R = 1) and hold no target: lambda = 0, V' = 0;
    // the shadow behind the pillar keeps its value.
    let mut kept = 0;
    for i in 0..256 {
        if m.recency()[i] == 1.0 && m.detections()[i] == 0.0 {
            assert_eq!(v[i], 0.0, "cell {i} is in view");
        } else if m.occupancy()[i] > 0.0 {
            assert!(v[i] > 0.0, "cell {i} is out of view");
            kept += 1;
        }
    }
    assert!(kept > 0, "the pillar casts a shadow");
}

/// Eqs. 8-9: with three equal maxima at BFS distances d, the destination is drawn with
/// probability proportional to 1 / (d + 1). 20,000 draws; tolerance 4.5 standard errors.
#[test]
fn destination_sampling_follows_equations_8_and_9() {
    let m = map_of(&OPEN);
    let agent = m.agent_index();
    let cells = [agent - 16 * 2, agent + 5, agent - 16 * 2 - 6];
    let mut prediction = vec![0.1f32; 256];
    for &c in &cells {
        prediction[c] = 0.9;
    }
    let mut d = DistanceMap::new();
    d.from_cell(&m, agent);
    let w: Vec<f64> = cells.iter().map(|&c| 1.0 / (d.get(c) as f64 + 1.0)).collect();
    let total: f64 = w.iter().sum();
    let mut rng = episode_rng(3, Stream::Policy);
    let mut counts = [0usize; 3];
    let draws = 20_000;
    for _ in 0..draws {
        let mut vm = ValueMap::new(ValueMapConfig::paper());
        vm.update(&m, &prediction, &mut rng);
        let k = cells
            .iter()
            .position(|&c| Some(c) == vm.destination())
            .expect("a candidate");
        counts[k] += 1;
    }
    for k in 0..3 {
        let p = w[k] / total;
        let rate = counts[k] as f64 / draws as f64;
        let tol = 4.5 * (p * (1.0 - p) / draws as f64).sqrt();
        assert!(
            (rate - p).abs() <= tol,
            "cell {k}: rate {rate:.4}, Eqs. 8-9 {p:.4}, tolerance {tol:.4}"
        );
    }
}

/// The controller works when the predictions are right: with the teacher's own D' the NN
/// policy with the default controller finishes 20 detection episodes, none truncated, on a
/// par with the teacher (at most 1.1x its steps in all; the paper's controller needs about
/// 1.3x).
#[test]
fn a_perfect_predictor_finishes_detection_episodes() {
    let mut runner = Runner::new(Scenario::detection()).unwrap();
    let (mut nn_total, mut teacher_total) = (0usize, 0usize);
    for seed in 2000..2020 {
        let nn = runner
            .run(&mut NnPolicy::new(TeacherPredictor::new(1.0)), seed)
            .unwrap();
        assert!(nn.terminated && !nn.truncated, "seed {seed}: {} steps", nn.steps);
        assert!(nn.steps >= nn.oracle_steps);
        nn_total += nn.steps;
        teacher_total += runner.run(&mut Weighted::new(1.0), seed).unwrap().steps;
    }
    let ratio = nn_total as f64 / teacher_total as f64;
    eprintln!(
        "perfect-predictor NN: {nn_total} steps, weighted theta=1: {teacher_total} steps, ratio {ratio:.3}"
    );
    assert!(ratio <= 1.1, "ratio {ratio}");
}

#[test]
fn the_nn_policy_is_reproducible() {
    let mut runner = Runner::new(Scenario::detection()).unwrap();
    let a = runner
        .run(&mut NnPolicy::new(TeacherPredictor::new(1.0)), 2042)
        .unwrap();
    let b = runner
        .run(&mut NnPolicy::new(TeacherPredictor::new(1.0)), 2042)
        .unwrap();
    assert_eq!(a, b);
}

/// On a scenario whose detection curves are not the defaults, the one-episode policy (`run`)
/// and the lockstep run (`eval`) weigh evidence by the scenario's curves alike, so the belief
/// filter keeps the same detections and the episodes agree; with the default curves in the
/// one-episode policy (as it had them before) they do not.
#[test]
fn run_and_lockstep_agree_on_a_scenario_with_other_detection_curves() {
    let mut scenario = Scenario::detection();
    scenario.detection.meadow.true_a = 2.0;
    scenario.detection.forest.true_a = 1.0;
    scenario.detection.false_alarm_peak = 0.95;
    let seeds: Vec<u64> = (9000..9004).collect();
    let controller: ValueMapConfig = "paper/walk=128/belief=0.1".parse().unwrap();
    let mut predictor = TeacherPredictor::new(1.0);
    let batched =
        gridnav_controller::run_lockstep(&scenario, &seeds, &mut predictor, controller, |_| {}).unwrap();
    let mut runner = Runner::new(scenario.clone()).unwrap();
    let mut differs = 0;
    for (rec, &seed) in batched.iter().zip(&seeds) {
        let mut policy = NnPolicy::for_scenario(TeacherPredictor::new(1.0), controller, &scenario).unwrap();
        assert_eq!(*rec, runner.run(&mut policy, seed).unwrap(), "seed {seed}");
        let default = Scenario {
            detection: DetectionConfig::default(),
            ..scenario.clone()
        };
        let mut wrong = NnPolicy::for_scenario(TeacherPredictor::new(1.0), controller, &default).unwrap();
        differs += usize::from(runner.run(&mut wrong, seed).unwrap().path != rec.path);
    }
    assert!(differs > 0, "the curves should matter on these seeds");
}

/// Lockstep batching changes nothing: the same records as one episode at a time, with the
/// belief filter as without it, and with the prediction averaged over symmetries (a block of
/// samples per episode in the batch).
#[test]
fn lockstep_equals_one_episode_at_a_time() {
    let scenario = Scenario::detection();
    let seeds: Vec<u64> = (2000..2006).collect();
    let filtered = ValueMapConfig {
        belief: Some(0.1),
        ..ValueMapConfig::default()
    };
    let averaged: ValueMapConfig = "paper/walk=128/symmetries=8".parse().unwrap();
    for controller in [ValueMapConfig::default(), filtered, averaged] {
        let mut predictor = TeacherPredictor::new(1.0);
        let batched =
            gridnav_controller::run_lockstep(&scenario, &seeds, &mut predictor, controller, |_| {}).unwrap();
        assert_eq!(batched.len(), seeds.len(), "one record per seed");
        let mut runner = Runner::new(scenario.clone()).unwrap();
        for (rec, &seed) in batched.iter().zip(&seeds) {
            let single = runner
                .run(
                    &mut NnPolicy::for_scenario(
                        TeacherPredictor::new(1.0),
                        controller,
                        &Scenario::detection(),
                    )
                    .unwrap(),
                    seed,
                )
                .unwrap();
            assert_eq!(*rec, single, "seed {seed}, controller {controller}");
        }
    }
}

/// The belief filter hides ruled-out detections from the network and the controller only:
/// with a threshold of 0 nothing is hidden, so the episodes are those without a filter; with
/// 0.1 some episodes of the detection scenario (false alarms in FOREST and far away) differ.
#[test]
fn the_belief_filter_changes_only_what_bayes_rules_out() {
    let mut runner = Runner::new(Scenario::detection()).unwrap();
    let with = |belief| ValueMapConfig {
        belief,
        ..ValueMapConfig::default()
    };
    let mut differ = 0;
    for seed in 3000..3012 {
        let mut run = |c| {
            runner
                .run(
                    &mut NnPolicy::for_scenario(TeacherPredictor::new(1.0), c, &Scenario::detection())
                        .unwrap(),
                    seed,
                )
                .unwrap()
        };
        let (plain, zero, filtered) = (run(with(None)), run(with(Some(0.0))), run(with(Some(0.1))));
        assert_eq!(plain, zero, "seed {seed}: threshold 0 keeps every detection");
        differ += usize::from(plain.path != filtered.path);
    }
    assert!(differ > 0, "the filter changed no episode of 12");
}

/// A predictor that fails after a few answers, as a model on a broken device would.
struct FailingPredictor {
    answers_left: usize,
    inner: TeacherPredictor,
}

impl gridnav_controller::Predictor for FailingPredictor {
    fn name(&self) -> String {
        "failing".into()
    }

    fn predict(
        &mut self,
        inputs: &[f32],
        batch: usize,
        rows: usize,
        cols: usize,
        out: &mut [f32],
    ) -> Result<(), gridnav_teachers::PredictError> {
        if self.answers_left == 0 {
            return Err("the device is gone".into());
        }
        self.answers_left -= 1;
        self.inner.predict(inputs, batch, rows, cols, out)
    }
}

/// A failing predictor ends the episode with its error, one at a time and in lockstep,
/// instead of the policy acting on a prediction it never got.
#[test]
fn a_failing_predictor_ends_the_run_with_its_error() {
    let failing = || FailingPredictor {
        answers_left: 5,
        inner: TeacherPredictor::new(1.0),
    };
    let mut runner = Runner::new(Scenario::detection()).unwrap();
    let err = runner.run(&mut NnPolicy::new(failing()), 2001).unwrap_err();
    assert!(matches!(err, gridnav_teachers::RunError::Predictor(_)), "{err:?}");
    assert_eq!(
        std::error::Error::source(&err).unwrap().to_string(),
        "the device is gone"
    );
    let err = gridnav_controller::run_lockstep(
        &Scenario::detection(),
        &[2001, 2002],
        &mut failing(),
        ValueMapConfig::default(),
        |_| {},
    )
    .unwrap_err();
    assert!(matches!(err, gridnav_teachers::RunError::Predictor(_)), "{err:?}");
}

/// Every controller setting survives a round trip through its text form, and the paper's is
/// the default.
#[test]
fn controller_specs_round_trip() {
    assert_eq!(ValueMapConfig::default(), ValueMapConfig::tuned());
    assert_eq!(ValueMapConfig::paper().to_string(), "paper");
    assert_eq!(ValueMapConfig::tuned().to_string(), "paper/walk=128/ties=teacher");
    for ties in ["order", "prediction", "teacher"] {
        let c: ValueMapConfig = format!("paper/ties={ties}").parse().unwrap();
        assert_eq!(c.to_string().parse::<ValueMapConfig>().unwrap(), c, "{ties}");
    }
    let all = ValueMapConfig {
        gamma: 0.5,
        mu: 0.9,
        tolerance: 0.01,
        walk: Some(64),
        belief: Some(0.1),
        symmetries: gridnav_agent::Symmetries::ALL,
        ties: gridnav_controller::Ties::Prediction,
    };
    let text = all.to_string();
    assert_eq!(text.parse::<ValueMapConfig>().unwrap(), all, "{text}");
    for bad in [
        "",
        "tuned",
        "paper/gamma",
        "paper/gamma=x",
        "paper/mu=2",
        "paper/walk=0",
        "paper/walk=4000000000",
        "paper/walk=-3",
        "paper/waypoint=0.01",
        "paper/steering=prediction",
        "paper/belief=1.5",
        "paper/belief=yes",
        "paper/symmetries=3",
        "paper/symmetries=16",
        "paper/ties=random",
        "paper/colour=red",
    ] {
        let e = bad.parse::<ValueMapConfig>().unwrap_err();
        assert!(!e.is_empty(), "{bad}");
    }
}

/// Lockstep evaluation passes its controller on: the same records as one episode at a time
/// with that controller.
#[test]
fn lockstep_uses_its_controller() {
    let controller: ValueMapConfig = "paper/gamma=0.9/ties=prediction".parse().unwrap();
    let scenario = Scenario::detection();
    let seeds: Vec<u64> = (2000..2004).collect();
    let mut predictor = TeacherPredictor::new(1.0);
    let batched =
        gridnav_controller::run_lockstep(&scenario, &seeds, &mut predictor, controller, |_| {}).unwrap();
    assert_eq!(batched.len(), seeds.len(), "one record per seed");
    let mut runner = Runner::new(scenario).unwrap();
    for (rec, &seed) in batched.iter().zip(&seeds) {
        let single = runner
            .run(
                &mut NnPolicy::for_scenario(TeacherPredictor::new(1.0), controller, &Scenario::detection())
                    .unwrap(),
                seed,
            )
            .unwrap();
        assert_eq!(*rec, single, "seed {seed}");
    }
}

/// The teacher's walk on the teacher's own `D'` begins with the teacher's move, steps only
/// between neighbouring traversable cells, and ends on a goal (an unobserved cell or a known
/// target): at every state of ten test-suite episodes.
#[test]
fn the_walk_on_a_perfect_prediction_starts_with_the_teachers_move() {
    use gridnav_controller::teacher_walk;
    let mut runner = Runner::new(Scenario::detection()).unwrap();
    let mut teacher = Weighted::new(1.0);
    let (mut prediction, mut visits, mut trail) = (Vec::new(), Vec::new(), Vec::new());
    let mut states = 0;
    for seed in 2000..2010 {
        runner
            .run_observed(&mut Weighted::new(1.0), seed, |_, map, _| {
                prediction.resize(map.len(), 0.0);
                teacher.compute(map);
                teacher.destination_map(map, &mut prediction);
                let goal = teacher_walk(map, &prediction, 256, &mut visits, &mut trail);
                let cols = map.cols();
                let (dr, dc) = gridnav_teachers::Policy::act(&mut teacher, map).delta();
                let a = map.agent();
                let next = (a.row as isize + dr) as usize * cols + (a.col as isize + dc) as usize;
                assert_eq!(
                    trail.first().copied(),
                    Some(next),
                    "seed {seed}: the teacher's move"
                );
                let mut at = map.agent_index();
                for &cell in &trail {
                    let (dr, dc) = (
                        (cell / cols).abs_diff(at / cols),
                        (cell % cols).abs_diff(at % cols),
                    );
                    assert_eq!(dr + dc, 1, "seed {seed}: one neighbour at a time");
                    assert!(map.traversable(cell), "seed {seed}: never into a known wall");
                    at = cell;
                }
                if let Some(g) = goal {
                    assert_eq!(trail.last(), Some(&g), "seed {seed}: the goal ends the walk");
                    assert!(
                        map.occupancy()[g] == gridnav_agent::UNOBSERVED || map.detections()[g] > 0.0,
                        "seed {seed}: a goal is unobserved or a known target"
                    );
                } else {
                    assert_eq!(trail.len(), 256, "seed {seed}: no goal only after all its steps");
                }
                assert!(
                    visits.iter().all(|&v| v == 0),
                    "seed {seed}: scratch left as found"
                );
                states += 1;
            })
            .unwrap();
    }
    assert!(states > 1000, "{states} states");
}

/// Walk mode with the teacher's own `D'` finishes the test-suite map on which the teacher
/// itself wanders until `max_steps` (seed 2070: all observed, no target known, it fills the
/// map with its path), because there the paper's step takes over.
#[test]
fn walk_mode_finishes_the_map_where_the_teacher_is_stuck() {
    let walk: ValueMapConfig = "paper/walk=128".parse().unwrap();
    let mut runner = Runner::new(Scenario::detection()).unwrap();
    let teacher = runner.run(&mut Weighted::new(1.0), 2070).unwrap();
    assert!(teacher.truncated, "the teacher is stuck on seed 2070");
    let nn = runner
        .run(
            &mut NnPolicy::for_scenario(TeacherPredictor::new(1.0), walk, &Scenario::detection()).unwrap(),
            2070,
        )
        .unwrap();
    assert!(
        nn.terminated,
        "walk mode finds the true target ({} steps)",
        nn.steps
    );
}

/// Several controllers in one lockstep run give each controller's own records, as if run
/// alone.
#[test]
fn lockstep_with_several_controllers_equals_one_run_each() {
    use gridnav_controller::{run_lockstep, run_lockstep_controllers};
    let scenario = Scenario::detection();
    let seeds: Vec<u64> = (2000..2004).collect();
    // Controllers with one, four and two samples per episode in each batch.
    let controllers = [
        ValueMapConfig::paper(),
        "paper/walk=128/symmetries=4".parse().unwrap(),
        "paper/symmetries=2".parse().unwrap(),
    ];
    let mut predictor = TeacherPredictor::new(1.0);
    let together = run_lockstep_controllers(&scenario, &seeds, &mut predictor, &controllers, |_| {}).unwrap();
    assert_eq!(together.len(), controllers.len(), "one list per controller");
    for (records, &controller) in together.iter().zip(&controllers) {
        let alone = run_lockstep(&scenario, &seeds, &mut predictor, controller, |_| {}).unwrap();
        assert_eq!(*records, alone, "controller {controller}");
    }
    assert_ne!(
        together[0], together[1],
        "the two controllers differ on these maps"
    );
}

/// The visiting lockstep shows each episode's mental map once per decision, in the state the
/// policy decided in (the agent on its recorded path), and its records equal the plain
/// lockstep's.
#[test]
fn lockstep_visiting_shows_every_decision_state_once() {
    use gridnav_controller::{Predictor as _, run_lockstep, run_lockstep_visiting};
    let scenario = Scenario::detection();
    let seeds: Vec<u64> = (2000..2003).collect();
    let mut predictor = TeacherPredictor::new(1.0);
    let mut seen: Vec<Vec<gridnav_env::Pos>> = vec![Vec::new(); seeds.len()];
    let scaling = predictor.input_spec().scaling;
    let records = run_lockstep_visiting(
        &scenario,
        &seeds,
        &mut predictor,
        ValueMapConfig::tuned(),
        |episode, map, input| {
            // The input shown is the one the policy was given in that state.
            assert_eq!(input, &map.input(scaling)[..], "episode {episode}");
            seen[episode].push(map.agent());
        },
    )
    .unwrap();
    let plain = run_lockstep(&scenario, &seeds, &mut predictor, ValueMapConfig::tuned(), |_| {}).unwrap();
    assert_eq!(records, plain);
    for (record, agents) in records.iter().zip(&seen) {
        assert_eq!(
            agents.len(),
            record.steps,
            "one state per step, seed {}",
            record.seed
        );
        assert_eq!(agents[..], record.path[..record.steps], "seed {}", record.seed);
    }
}

/// A flawless seven-layer model: the NN policy fed `bayes:3`'s map rebuilt from the evidence
/// layers it writes (`TeacherPredictor::bayes`) walks the episodes of the controller fed that
/// teacher's own map (`nn-perfect:bayes:3`), one episode at a time and in lockstep (timed or
/// not, as `eval` runs it): the
/// evidence the NN policy gathers at run time is the teacher's, step for step.
#[test]
fn the_evidence_layers_the_nn_policy_writes_are_the_teachers_evidence() {
    use gridnav_controller::TeacherFed;
    use gridnav_teachers::TeacherSpec;
    let scenario = Scenario::detection();
    let seeds: Vec<u64> = (30000..30006).collect();
    let controller: ValueMapConfig = "paper/walk=128/ties=prediction".parse().unwrap();
    let mut predictor = TeacherPredictor::bayes(3.0);
    let batched =
        gridnav_controller::run_lockstep(&scenario, &seeds, &mut predictor, controller, |_| {}).unwrap();
    // As `eval` runs it: through the timing wrapper, which passes the layers on.
    let mut timed = gridnav_controller::TimedPredictor::new(&mut predictor);
    let timed_run =
        gridnav_controller::run_lockstep(&scenario, &seeds, &mut timed, controller, |_| {}).unwrap();
    assert_eq!(timed_run, batched);
    let mut runner = Runner::new(scenario.clone()).unwrap();
    for (rec, &seed) in batched.iter().zip(&seeds) {
        let single = runner
            .run(
                &mut NnPolicy::for_scenario(TeacherPredictor::bayes(3.0), controller, &Scenario::detection())
                    .unwrap(),
                seed,
            )
            .unwrap();
        let fed = runner
            .run(
                &mut TeacherFed::new(TeacherSpec::Bayes(3.0), controller, &Scenario::detection()),
                seed,
            )
            .unwrap();
        assert_eq!(*rec, single, "seed {seed}: lockstep against one episode");
        assert_eq!(
            single.path, fed.path,
            "seed {seed}: rebuilt from the layers against the teacher's own map"
        );
    }
    let fed = TeacherFed::new(TeacherSpec::Bayes(3.0), controller, &Scenario::detection());
    assert_eq!(gridnav_teachers::Policy::name(&fed), "nn-perfect:bayes:3");
}

/// `bayes:3`'s map (`TeacherPredictor::bayes`) behind the eight layers of a residual student
/// of `bayes:3` over `belief:0.01`: it reads the first seven, counts the samples it is asked
/// for, and declares the level gate or not.
struct GatedBayes {
    inner: TeacherPredictor,
    gate: bool,
    seven: Vec<f32>,
    samples: usize,
}

impl GatedBayes {
    fn new(gate: bool) -> Self {
        Self {
            inner: TeacherPredictor::bayes(3.0),
            gate,
            seven: Vec::new(),
            samples: 0,
        }
    }
}

impl gridnav_controller::Predictor for GatedBayes {
    fn name(&self) -> String {
        "gated".into()
    }

    fn input_spec(&self) -> gridnav_controller::InputSpec {
        use gridnav_agent::InputScaling;
        use gridnav_controller::{InputLayers, InputSpec};
        use gridnav_teachers::TeacherSpec;
        InputSpec {
            teacher: Some(TeacherSpec::Belief(0.01)),
            level_gate: self.gate,
            ..InputSpec::new(InputLayers::Standing, InputScaling::RAW)
        }
    }

    fn predict(
        &mut self,
        inputs: &[f32],
        batch: usize,
        rows: usize,
        cols: usize,
        out: &mut [f32],
    ) -> Result<(), gridnav_teachers::PredictError> {
        let n = rows * cols;
        self.samples += batch;
        self.seven.clear();
        for sample in inputs.chunks(8 * n).take(batch) {
            self.seven.extend_from_slice(&sample[..7 * n]);
        }
        self.inner.predict(&self.seven, batch, rows, cols, out)
    }
}

/// The level gate: where a residual student's input is settled, the controller acts on the
/// teacher layer and asks the network nothing. With a flawless model of `bayes:3` the gated
/// policy walks the ungated one's episodes step for step (the layer is the label there), one
/// episode at a time and in lockstep, and the model is asked for a part of the decisions
/// only.
#[test]
fn settled_inputs_are_decided_on_the_teacher_layer_without_a_forward_pass() {
    let scenario = Scenario::detection();
    let seeds: Vec<u64> = (30000..30006).collect();
    let controller = ValueMapConfig::tuned();
    let (mut open, mut shut) = (GatedBayes::new(false), GatedBayes::new(true));
    let plain = gridnav_controller::run_lockstep(&scenario, &seeds, &mut open, controller, |_| {}).unwrap();
    let batched = gridnav_controller::run_lockstep(&scenario, &seeds, &mut shut, controller, |_| {}).unwrap();
    assert_eq!(batched, plain);
    let decisions: usize = plain.iter().map(|r| r.steps).sum();
    assert_eq!(
        open.samples, decisions,
        "without the gate, one sample per decision"
    );
    assert!(
        shut.samples > 0 && shut.samples < decisions * 3 / 4,
        "the gated model was asked for {} of {decisions} decisions",
        shut.samples
    );
    let mut runner = Runner::new(scenario.clone()).unwrap();
    for (rec, &seed) in batched.iter().zip(&seeds) {
        let mut policy = NnPolicy::for_scenario(GatedBayes::new(true), controller, &scenario).unwrap();
        assert_eq!(runner.run(&mut policy, seed).unwrap(), *rec, "seed {seed}");
    }
}

/// `ties=teacher` breaks walk mode's ties by a residual student's teacher layer: fed
/// `bayes:3`'s maps behind a gated student's eight layers, the controller ends the two-cell
/// loop of detection seed 30001 (4,000 steps in action order, the loop of
/// `ties_broken_by_the_prediction_end_the_two_cell_loop`). For a model without a teacher
/// layer it is action order, record for record.
#[test]
fn ties_broken_by_the_teacher_layer_end_the_loop_and_are_action_order_without_one() {
    let scenario = Scenario::detection();
    let teacher: ValueMapConfig = "paper/walk=128/ties=teacher".parse().unwrap();
    let order: ValueMapConfig = "paper/walk=128".parse().unwrap();
    let mut gated = GatedBayes::new(true);
    let ended = gridnav_controller::run_lockstep(&scenario, &[30001], &mut gated, teacher, |_| {}).unwrap();
    assert!(
        ended[0].terminated && ended[0].steps < 500,
        "{} steps",
        ended[0].steps
    );
    let looped = gridnav_controller::run_lockstep(&scenario, &[30001], &mut gated, order, |_| {}).unwrap();
    assert!(
        looped[0].steps > 1000,
        "{} steps in action order",
        looped[0].steps
    );
    let seeds: Vec<u64> = (2000..2004).collect();
    let mut six = TeacherPredictor::new(1.0);
    let by_teacher = gridnav_controller::run_lockstep(&scenario, &seeds, &mut six, teacher, |_| {}).unwrap();
    let by_order = gridnav_controller::run_lockstep(&scenario, &seeds, &mut six, order, |_| {}).unwrap();
    assert_eq!(by_teacher, by_order);
}
