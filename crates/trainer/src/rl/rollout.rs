//! Rollouts of the stochastic NN policy ([`crate::rl::policy`]) in lockstep: every episode
//! of an update advances together, so the network sees one batch per step, and each keeps
//! a uniform subsample of the decisions the network made (their inputs and moves) for the
//! update's gradient. Deterministic: the map, the sampled moves and the subsample all come
//! from seeded streams of the episode's [`RolloutEpisode`].

use crate::rl::policy::{MOVES, MoveChoice, move_logits, sample_move};
use gridnav_env::{Env, Scenario};
use gridnav_policies::{ControllerSession, MentalMap, Predictor, RunError, ValueMapConfig, start_episode};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// One episode to roll out: the map's seed and the seed of its own draws (moves and the
/// subsample), so that the `K` rollouts of one map differ only in those.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RolloutEpisode {
    /// The episode seed (the map, its targets and the detection draws).
    pub map_seed: u64,
    /// The seed of the policy's draws in this rollout.
    pub draw_seed: u64,
}

/// A decision the network made, kept for the gradient: the input it was given, the moves
/// open to it and the one it drew.
#[derive(Clone, Debug, PartialEq)]
pub struct KeptDecision {
    /// The network input, `[channels, rows, cols]`.
    pub input: Vec<f32>,
    /// The moves of the decision.
    pub choice: MoveChoice,
    /// The move drawn, an index into [`gridnav_env::Action::ALL`].
    pub drawn: usize,
    /// The rollout (an index into the rollout's episodes) it belongs to.
    pub episode: usize,
}

/// How one rolled-out episode went.
#[derive(Clone, Debug, PartialEq)]
pub struct RolloutOutcome {
    /// Steps to the true target, or the step limit.
    pub steps: usize,
    /// Whether the step limit cut it.
    pub truncated: bool,
    /// Decisions the network made (unsettled inputs).
    pub decisions: usize,
    /// Of those, the ones whose drawn move was the most likely one.
    pub modal: usize,
    /// Decisions kept for the gradient.
    pub kept: usize,
}

/// What a rollout of several episodes gives: each episode's outcome, the kept decisions of
/// all, and where the time went.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Rollout {
    /// One outcome per episode, in order.
    pub outcomes: Vec<RolloutOutcome>,
    /// The kept decisions, by episode.
    pub kept: Vec<KeptDecision>,
    /// Seconds in the network's forward passes.
    pub forward_seconds: f64,
    /// Seconds in all (the rest is the environment, the mental map and the controller).
    pub seconds: f64,
}

/// The settings of a rollout.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RolloutSettings {
    /// The controller that decides the settled inputs and walks to the drawn move's goal.
    pub controller: ValueMapConfig,
    /// The policy's temperature `tau`, in steps of encoded distance.
    pub temperature: f32,
    /// At most this many decisions kept per episode (a uniform subsample, reservoir
    /// sampling).
    pub kept_per_episode: usize,
}

/// One live episode of the lockstep.
struct Live {
    env: Env,
    map: MentalMap,
    session: ControllerSession,
    draws: ChaCha8Rng,
    outcome: RolloutOutcome,
    kept: Vec<KeptDecision>,
    done: bool,
}

/// The stochastic decision on a prediction `[rows * cols]`: a move drawn from the policy;
/// the controller then walks from the drawn neighbour. Where the drawn move enters a cell of
/// the largest prediction among the open moves, the controller decides on the prediction
/// as it is (exactly the deterministic NN policy's decision); otherwise on a copy in which the
/// other open moves' cells are 0 (infinitely far), so that its walk on the prediction starts
/// through the drawn neighbour and heads for the goal that lies beyond it. Returns the drawn
/// move, the moves open and the one drawn, and whether it was a most likely one.
fn draw_and_decide(
    live: &mut Live,
    prediction: &[f32],
    scratch: &mut Vec<f32>,
    temperature: f32,
) -> (gridnav_env::Action, MoveChoice, usize, bool) {
    let choice = MoveChoice::of(live.session.seen(&live.map));
    let logits = move_logits(prediction, &choice, temperature);
    let drawn = sample_move(&logits, &mut live.draws);
    let best = (0..MOVES)
        .filter(|&k| choice.open[k])
        .map(|k| logits[k])
        .fold(f32::NEG_INFINITY, f32::max);
    let modal = logits[drawn] >= best;
    let action = if modal {
        live.session.decide(&live.map, prediction)
    } else {
        scratch.clear();
        scratch.extend_from_slice(prediction);
        for k in (0..MOVES).filter(|&k| choice.open[k] && k != drawn) {
            scratch[choice.cells[k] as usize] = 0.0;
        }
        live.session.decide(&live.map, scratch)
    };
    (action, choice, drawn, modal)
}

/// Rolls out the stochastic policy of `predictor` on `episodes` of `scenario`, all at once.
pub fn roll_out(
    scenario: &Scenario,
    episodes: &[RolloutEpisode],
    predictor: &mut dyn Predictor,
    settings: RolloutSettings,
) -> Result<Rollout, RunError> {
    let start = Instant::now();
    let (rows, cols) = (scenario.rows, scenario.cols);
    let n = rows * cols;
    let input = predictor.input_spec();
    let channels = input.channels();
    let mut live = Vec::with_capacity(episodes.len());
    for e in episodes {
        let mut session = ControllerSession::for_scenario(settings.controller, &input, scenario)?;
        session.reset(e.map_seed);
        let mut env = Env::new(scenario.clone())?;
        let mut map = MentalMap::new(rows, cols);
        start_episode(&mut env, &mut map, e.map_seed)?;
        live.push(Live {
            env,
            map,
            session,
            draws: ChaCha8Rng::seed_from_u64(e.draw_seed),
            outcome: RolloutOutcome {
                steps: 0,
                truncated: false,
                decisions: 0,
                modal: 0,
                kept: 0,
            },
            kept: Vec::new(),
            done: false,
        });
    }
    let (mut inputs, mut batch, mut outputs, mut scratch) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut active: Vec<(usize, Option<usize>)> = Vec::with_capacity(live.len());
    let mut forward_seconds = 0.0;
    loop {
        active.clear();
        active.extend(
            live.iter()
                .enumerate()
                .filter(|(_, e)| !e.done)
                .map(|(k, _)| (k, None)),
        );
        if active.is_empty() {
            break;
        }
        inputs.resize(active.len() * channels * n, 0.0);
        batch.clear();
        let mut predicted = 0;
        for (slot, (k, at)) in active.iter_mut().enumerate() {
            let e = &mut live[*k];
            e.session.observe(&e.map);
            let block = &mut inputs[slot * channels * n..(slot + 1) * channels * n];
            e.session.write_input(&e.map, block);
            if e.session.needs_prediction() {
                batch.extend_from_slice(block);
                *at = Some(predicted);
                predicted += 1;
            }
        }
        if predicted > 0 {
            outputs.resize(predicted * n, 0.0);
            let t = Instant::now();
            predictor
                .predict(&batch, predicted, rows, cols, &mut outputs)
                .map_err(RunError::Predictor)?;
            forward_seconds += t.elapsed().as_secs_f64();
        }
        for &(k, at) in &active {
            let e = &mut live[k];
            let action = match at {
                None => e.session.decide(&e.map, &[]),
                Some(at) => {
                    let prediction = &outputs[at * n..(at + 1) * n];
                    let (action, choice, drawn, modal) =
                        draw_and_decide(e, prediction, &mut scratch, settings.temperature);
                    let decision = (&batch[at * channels * n..(at + 1) * channels * n], choice, drawn);
                    keep(e, decision, k, settings.kept_per_episode);
                    e.outcome.modal += usize::from(modal);
                    action
                }
            };
            let steps = e.env.steps() + 1;
            let step = e.env.step(action)?;
            if step.terminated || step.truncated {
                e.done = true;
                e.outcome.steps = steps;
                e.outcome.truncated = step.truncated;
            }
            e.map.update(step.observation);
        }
    }
    let mut rollout = Rollout {
        forward_seconds,
        ..Rollout::default()
    };
    for mut e in live {
        e.outcome.kept = e.kept.len();
        rollout.outcomes.push(e.outcome);
        rollout.kept.append(&mut e.kept);
    }
    rollout.seconds = start.elapsed().as_secs_f64();
    Ok(rollout)
}

/// Reservoir sampling (Vitter's algorithm R) of the episode's decisions: the `t`-th decision
/// (from 1) replaces a kept one with probability `capacity / t`, so the kept ones are a
/// uniform subsample of all, whatever the episode's length.
fn keep(e: &mut Live, decision: (&[f32], MoveChoice, usize), episode: usize, capacity: usize) {
    let (input, choice, drawn) = decision;
    e.outcome.decisions += 1;
    let t = e.outcome.decisions;
    let slot = if e.kept.len() < capacity {
        None
    } else {
        let j = e.draws.random_range(0..t);
        if j >= capacity {
            return;
        }
        Some(j)
    };
    let decision = KeptDecision {
        input: input.to_vec(),
        choice,
        drawn,
        episode,
    };
    match slot {
        None => e.kept.push(decision),
        Some(j) => e.kept[j] = decision,
    }
}
