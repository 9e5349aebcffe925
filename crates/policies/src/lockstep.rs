//! Lockstep evaluation of the NN policy: every live episode of a suite advances together, so
//! the predictor sees one batch per step instead of one sample.

use crate::controller::ValueMapConfig;
use crate::evidence::BeliefFilter;
use crate::input::InputWriter;
use crate::mental_map::MentalMap;
use crate::oracle::oracle_steps;
use crate::predictor::Predictor;
use crate::runner::{EpisodeRecord, RunError};
use crate::symmetry::Symmetries;
use crate::value_map::ValueMap;
use gridnav_env::{Env, EpisodeRng, Scenario, Stream, episode_rng};

struct Live {
    env: Env,
    map: MentalMap,
    values: ValueMap,
    rng: EpisodeRng,
    record: EpisodeRecord,
    done: bool,
    /// The belief filter of the controller ([`ValueMapConfig::belief`]), if on.
    filter: Option<BeliefFilter>,
    /// The writer of the predictor's input layers.
    writer: InputWriter,
}

/// Runs the NN policy (`predictor` + value map with `controller`) on every seed at once. The
/// records equal those of [`crate::Runner::run`] with [`crate::NnPolicy`] on the same
/// predictor and controller, episode by episode; `on_step(live)` is called after every batched
/// step with the number of episodes still running after it.
pub fn run_lockstep(
    scenario: &Scenario,
    seeds: &[u64],
    predictor: &mut dyn Predictor,
    controller: ValueMapConfig,
    on_step: impl FnMut(usize),
) -> Result<Vec<EpisodeRecord>, RunError> {
    let mut records = run_lockstep_controllers(scenario, seeds, predictor, &[controller], on_step)?;
    Ok(records.pop().expect("one controller"))
}

/// [`run_lockstep`] for several controllers at once: every seed under every controller
/// advances together, so the predictor sees one larger batch per step (fewer, more
/// efficient forward passes than one run per controller). Returns one list of records per
/// controller, each equal to `run_lockstep` with that controller alone.
pub fn run_lockstep_controllers(
    scenario: &Scenario,
    seeds: &[u64],
    predictor: &mut dyn Predictor,
    controllers: &[ValueMapConfig],
    on_step: impl FnMut(usize),
) -> Result<Vec<Vec<EpisodeRecord>>, RunError> {
    lockstep(scenario, seeds, predictor, controllers, on_step, |_, _| {})
}

/// [`run_lockstep`] that shows `visit(episode, map)` every state the NN policy decides in:
/// the mental map of episode `episode` (an index into `seeds`) just before its move. This is
/// how on-policy (DAgger-style) training data is collected: the states the learned policy
/// itself reaches, to be labelled by the teacher. The records equal `run_lockstep`'s.
pub fn run_lockstep_visiting(
    scenario: &Scenario,
    seeds: &[u64],
    predictor: &mut dyn Predictor,
    controller: ValueMapConfig,
    visit: impl FnMut(usize, &MentalMap),
) -> Result<Vec<EpisodeRecord>, RunError> {
    let mut records = lockstep(scenario, seeds, predictor, &[controller], |_| {}, visit)?;
    Ok(records.pop().expect("one controller"))
}

fn lockstep(
    scenario: &Scenario,
    seeds: &[u64],
    predictor: &mut dyn Predictor,
    controllers: &[ValueMapConfig],
    mut on_step: impl FnMut(usize),
    mut visit: impl FnMut(usize, &MentalMap),
) -> Result<Vec<Vec<EpisodeRecord>>, RunError> {
    let (rows, cols) = (scenario.rows, scenario.cols);
    let n = rows * cols;
    if let Some(c) = controllers.iter().find(|c| !c.symmetries.fit(rows, cols)) {
        return Err(RunError::Symmetries(crate::symmetry::UnfitSymmetries {
            count: c.symmetries.count(),
            rows,
            cols,
        }));
    }
    let layers = predictor.input_layers();
    let channels = layers.channels();
    let mut live = Vec::with_capacity(seeds.len() * controllers.len());
    for (&controller, &seed) in controllers.iter().flat_map(|c| seeds.iter().map(move |s| (c, s))) {
        let mut env = Env::new(scenario.clone())?;
        let mut map = MentalMap::new(rows, cols);
        map.reset(env.reset(seed)?);
        let oracle = oracle_steps(env.world().expect("reset succeeded"), scenario.goal)?;
        let record = EpisodeRecord {
            seed,
            steps: 0,
            total_reward: 0.0,
            terminated: false,
            truncated: false,
            path: vec![env.agent()],
            cleared: Vec::new(),
            oracle_steps: oracle,
        };
        let mut values = ValueMap::new(controller);
        values.reset(n);
        let filter = controller
            .belief
            .map(|t| BeliefFilter::new(t, scenario.detection.clone()));
        live.push(Live {
            filter,
            writer: InputWriter::with_detection(layers, scenario.detection.clone()),
            env,
            map,
            values,
            rng: episode_rng(seed, Stream::Policy),
            record,
            done: false,
        });
    }
    let scaling = predictor.input_scaling();
    let mut inputs = Vec::new();
    let mut outputs = Vec::new();
    // One episode's untransformed input and its averaged prediction, for controllers that
    // average over symmetries.
    let mut single = vec![0.0; channels * n];
    let mut mean = vec![0.0; n];
    let mut active = Vec::with_capacity(live.len());
    loop {
        // Each live episode with the first sample of its block in the batch.
        active.clear();
        let mut samples = 0;
        for (k, e) in live.iter().enumerate() {
            if !e.done {
                active.push((k, samples));
                samples += e.values.config().symmetries.count();
            }
        }
        if active.is_empty() {
            break;
        }
        inputs.resize(samples * channels * n, 0.0);
        outputs.resize(samples * n, 0.0);
        for &(k, first) in &active {
            let e = &mut live[k];
            let symmetries = e.values.config().symmetries;
            // The evidence layer weighs every detection, filtered or not.
            e.writer.observe(&e.map);
            // The map the network sees and the controller acts on (filtered once per step).
            let seen = match &mut e.filter {
                Some(f) => f.filter(&e.map),
                None => &e.map,
            };
            let block = &mut inputs[first * channels * n..(first + symmetries.count()) * channels * n];
            if symmetries == Symmetries::NONE {
                e.writer.write(seen, block, scaling);
            } else {
                e.writer.write(seen, &mut single, scaling);
                symmetries.write_inputs(&single, rows, cols, block);
            }
        }
        predictor
            .predict(&inputs, samples, rows, cols, &mut outputs)
            .map_err(RunError::Predictor)?;
        for &(k, first) in &active {
            let e = &mut live[k];
            visit(k, &e.map);
            let symmetries = e.values.config().symmetries;
            let block = &outputs[first * n..(first + symmetries.count()) * n];
            let prediction = if symmetries == Symmetries::NONE {
                block
            } else {
                symmetries.average(block, rows, cols, &mut mean);
                &mean
            };
            let seen = e
                .filter
                .as_ref()
                .map_or(&e.map, |f| f.last().expect("filtered above"));
            let action = e.values.update(seen, prediction, &mut e.rng);
            let steps = e.env.steps() + 1;
            let step = e.env.step(action)?;
            e.done = e.record.absorb(&step, steps);
            e.map.update(step.observation);
        }
        on_step(live.iter().filter(|e| !e.done).count());
    }
    let mut records = live.into_iter().map(|e| e.record);
    Ok(controllers
        .iter()
        .map(|_| records.by_ref().take(seeds.len()).collect())
        .collect())
}
