//! Lockstep evaluation of the NN policy: every live episode of a suite advances together, so
//! the predictor sees one batch per step instead of one sample.

use crate::controller::ValueMapConfig;
use crate::predictor::Predictor;
use crate::session::ControllerSession;
use gridnav_agent::MentalMap;
use gridnav_env::{Env, Scenario};
use gridnav_teachers::{EpisodeRecord, RunError, start_episode};

/// One episode of the batch: its environment, mental map and controller session.
struct Live {
    env: Env,
    map: MentalMap,
    session: ControllerSession,
    record: EpisodeRecord,
    done: bool,
}

/// Runs the NN policy (`predictor` + value map with `controller`) on every seed at once. The
/// records equal those of [`gridnav_teachers::Runner::run`] with [`crate::NnPolicy`] on the same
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
    lockstep(scenario, seeds, predictor, controllers, on_step, |_, _, _| {})
}

/// [`run_lockstep`] that shows `visit(episode, map, input)` every state the NN policy decides
/// in: the mental map of episode `episode` (an index into `seeds`) just before its move, and
/// the network input it was given there (`[channels, rows, cols]` of the predictor's
/// [`InputSpec`](crate::InputSpec), the untransformed sample). This is how on-policy
/// (DAgger-style) training data is collected: the states the learned policy itself reaches,
/// to be labelled by the teacher. The records equal `run_lockstep`'s.
pub fn run_lockstep_visiting(
    scenario: &Scenario,
    seeds: &[u64],
    predictor: &mut dyn Predictor,
    controller: ValueMapConfig,
    visit: impl FnMut(usize, &MentalMap, &[f32]),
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
    mut visit: impl FnMut(usize, &MentalMap, &[f32]),
) -> Result<Vec<Vec<EpisodeRecord>>, RunError> {
    let (rows, cols) = (scenario.rows, scenario.cols);
    let n = rows * cols;
    let input = predictor.input_spec();
    let channels = input.channels();
    let mut live = Vec::with_capacity(seeds.len() * controllers.len());
    for (&controller, &seed) in controllers.iter().flat_map(|c| seeds.iter().map(move |s| (c, s))) {
        let mut session = ControllerSession::for_scenario(controller, &input, scenario)?;
        session.reset(seed);
        let mut env = Env::new(scenario.clone())?;
        let mut map = MentalMap::new(rows, cols);
        let record = start_episode(&mut env, &mut map, seed)?;
        live.push(Live {
            env,
            map,
            session,
            record,
            done: false,
        });
    }
    let mut inputs = Vec::new();
    let mut batch = Vec::new();
    let mut outputs = Vec::new();
    // Each live episode, the first sample of its block in `inputs` and, where its decision
    // needs a prediction, the first of its block in the batch the predictor sees.
    let mut active: Vec<(usize, usize, Option<usize>)> = Vec::with_capacity(live.len());
    loop {
        active.clear();
        let mut samples = 0;
        for (k, e) in live.iter().enumerate() {
            if !e.done {
                active.push((k, samples, None));
                samples += e.session.samples();
            }
        }
        if active.is_empty() {
            break;
        }
        inputs.resize(samples * channels * n, 0.0);
        let mut predicted = 0;
        for (k, first, slot) in &mut active {
            let e = &mut live[*k];
            let count = e.session.samples();
            e.session.observe(&e.map);
            let block = &mut inputs[*first * channels * n..(*first + count) * channels * n];
            e.session.write_input(&e.map, block);
            if e.session.needs_prediction() {
                *slot = Some(predicted);
                predicted += count;
            }
        }
        if predicted > 0 {
            // Only the blocks that need a prediction; all of them as written when none is
            // settled.
            let fed: &[f32] = if predicted == samples {
                &inputs
            } else {
                batch.clear();
                for &(k, first, slot) in &active {
                    if slot.is_some() {
                        let count = live[k].session.samples();
                        batch
                            .extend_from_slice(&inputs[first * channels * n..(first + count) * channels * n]);
                    }
                }
                &batch
            };
            outputs.resize(predicted * n, 0.0);
            predictor
                .predict(fed, predicted, rows, cols, &mut outputs)
                .map_err(RunError::Predictor)?;
        }
        for &(k, first, slot) in &active {
            let e = &mut live[k];
            visit(
                k,
                &e.map,
                &inputs[first * channels * n..(first + 1) * channels * n],
            );
            let block = match slot {
                Some(at) => &outputs[at * n..(at + e.session.samples()) * n],
                None => &[][..],
            };
            let action = e.session.decide(&e.map, block);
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
