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
    /// Whether the drawn move was a most likely one (the modal stratum).
    pub modal: bool,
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
    /// Of those, the ones whose drawn move was not the most likely one.
    pub kept_exploring: usize,
    /// Whether the kept decisions are a stratified subsample (modal and exploring
    /// decisions each uniform within its own stratum) rather than one uniform subsample.
    pub stratified: bool,
}

impl RolloutOutcome {
    /// The decisions a kept one stands for (its weight in the gradient's sum): the episode's
    /// decisions over those kept, or, stratified, its stratum's (`modal` or exploring) over
    /// those kept of it.
    pub fn weight_of(&self, modal: bool) -> f64 {
        if !self.stratified {
            return self.decisions as f64 / self.kept.max(1) as f64;
        }
        let (all, kept) = if modal {
            (self.modal, self.kept - self.kept_exploring)
        } else {
            (self.decisions - self.modal, self.kept_exploring)
        };
        all as f64 / kept.max(1) as f64
    }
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
    /// sampling); with `kept_exploring_per_episode`, of the modal decisions.
    pub kept_per_episode: usize,
    /// At most this many exploring decisions (another move than the most likely drawn) kept
    /// per episode besides, a stratum of its own; 0: one uniform subsample of all.
    pub kept_exploring_per_episode: usize,
}

/// One live episode of the lockstep.
struct Live {
    env: Env,
    map: MentalMap,
    session: ControllerSession,
    draws: ChaCha8Rng,
    outcome: RolloutOutcome,
    kept: Vec<KeptDecision>,
    /// The exploring stratum's reservoir (stratified subsampling only).
    kept_exploring: Vec<KeptDecision>,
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
                kept_exploring: 0,
                stratified: settings.kept_exploring_per_episode > 0,
            },
            kept: Vec::new(),
            kept_exploring: Vec::new(),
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
                    keep(e, decision, k, modal, &settings);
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
        e.outcome.kept_exploring = e.kept_exploring.len();
        e.kept.append(&mut e.kept_exploring);
        e.outcome.kept = e.kept.len();
        rollout.outcomes.push(e.outcome);
        rollout.kept.append(&mut e.kept);
    }
    rollout.seconds = start.elapsed().as_secs_f64();
    Ok(rollout)
}

/// Counts the decision and keeps it or not: one uniform subsample of the episode's
/// decisions, or, stratified, one of its modal decisions and one of its exploring ones
/// (each with its own capacity), by [`reservoir`].
fn keep(
    e: &mut Live,
    decision: (&[f32], MoveChoice, usize),
    episode: usize,
    modal: bool,
    settings: &RolloutSettings,
) {
    let (input, choice, drawn) = decision;
    e.outcome.decisions += 1;
    e.outcome.modal += usize::from(modal);
    let (kept, seen, capacity) = if !e.outcome.stratified {
        (&mut e.kept, e.outcome.decisions, settings.kept_per_episode)
    } else if modal {
        (&mut e.kept, e.outcome.modal, settings.kept_per_episode)
    } else {
        (
            &mut e.kept_exploring,
            e.outcome.decisions - e.outcome.modal,
            settings.kept_exploring_per_episode,
        )
    };
    let Some(slot) = reservoir(kept.len(), seen, capacity, &mut e.draws) else {
        return;
    };
    let decision = KeptDecision {
        input: input.to_vec(),
        choice,
        drawn,
        episode,
        modal,
    };
    match slot {
        None => kept.push(decision),
        Some(j) => kept[j] = decision,
    }
}

/// Reservoir sampling (Vitter's algorithm R): the `seen`-th item (from 1) of a stream, with
/// `len` of at most `capacity` kept so far, is appended (`Some(None)`) while there is room,
/// then replaces the kept one at `j` (`Some(Some(j))`) with probability `capacity / seen`,
/// else is dropped (`None`): the kept ones are a uniform subsample of all, whatever the
/// stream's length.
fn reservoir(len: usize, seen: usize, capacity: usize, draws: &mut ChaCha8Rng) -> Option<Option<usize>> {
    if len < capacity {
        return Some(None);
    }
    let j = draws.random_range(0..seen);
    (j < capacity).then_some(Some(j))
}

#[cfg(test)]
mod tests {
    use super::*;
    use gridnav_policies::TeacherPredictor;

    fn outcome(
        decisions: usize,
        modal: usize,
        kept: usize,
        kept_exploring: usize,
        stratified: bool,
    ) -> RolloutOutcome {
        RolloutOutcome {
            steps: decisions,
            truncated: false,
            decisions,
            modal,
            kept,
            kept_exploring,
            stratified,
        }
    }

    /// Worked by hand: 10 decisions, 7 of them modal, 4 kept of which 1 exploring. Uniform,
    /// each kept one stands for 10 / 4 = 2.5; stratified, a modal one for 7 / 3 and the
    /// exploring one for 3 / 1. Either way the kept weights sum to the episode's 10.
    #[test]
    fn a_kept_decision_stands_for_its_stratum() {
        let uniform = outcome(10, 7, 4, 1, false);
        assert_eq!(uniform.weight_of(true), 2.5);
        assert_eq!(uniform.weight_of(false), 2.5);
        let stratified = outcome(10, 7, 4, 1, true);
        assert!((stratified.weight_of(true) - 7.0 / 3.0).abs() < 1e-12);
        assert_eq!(stratified.weight_of(false), 3.0);
        let sum = 3.0 * stratified.weight_of(true) + stratified.weight_of(false);
        assert!((sum - 10.0).abs() < 1e-12);
    }

    #[test]
    fn the_reservoir_keeps_a_uniform_subsample() {
        // Items 1..=10 through a reservoir of 3, many times: each is kept about 3/10 of them.
        let mut draws = ChaCha8Rng::seed_from_u64(5);
        let mut kept_count = [0usize; 10];
        for _ in 0..20_000 {
            let mut kept: Vec<usize> = Vec::new();
            for item in 0..10 {
                match reservoir(kept.len(), item + 1, 3, &mut draws) {
                    Some(None) => kept.push(item),
                    Some(Some(j)) => kept[j] = item,
                    None => {}
                }
            }
            for k in kept {
                kept_count[k] += 1;
            }
        }
        for (item, &c) in kept_count.iter().enumerate() {
            let share = c as f64 / 20_000.0;
            assert!((share - 0.3).abs() < 0.02, "item {item} kept {share}");
        }
    }

    /// Stratified, every exploring decision is kept while its stratum has room, the modal
    /// ones are subsampled to their capacity, and the kept weights of an episode sum to its
    /// decisions; uniform, at most the capacity is kept of all.
    #[test]
    fn a_stratified_rollout_keeps_every_exploring_decision() {
        let scenario = Scenario::detection();
        let episodes: Vec<RolloutEpisode> = (0..2)
            .map(|k| RolloutEpisode {
                map_seed: 4100 + k,
                draw_seed: 77 + k,
            })
            .collect();
        for stratified in [false, true] {
            let settings = RolloutSettings {
                controller: ValueMapConfig::default(),
                temperature: 1.0,
                kept_per_episode: 4,
                kept_exploring_per_episode: if stratified { 10_000 } else { 0 },
            };
            let mut predictor = TeacherPredictor::new(1.0);
            let rollout = roll_out(&scenario, &episodes, &mut predictor, settings).unwrap();
            for (i, o) in rollout.outcomes.iter().enumerate() {
                let exploring = o.decisions - o.modal;
                assert!(exploring > 0, "episode {i}: temperature 1 explores");
                let kept: Vec<&KeptDecision> = rollout.kept.iter().filter(|d| d.episode == i).collect();
                assert_eq!(kept.len(), o.kept);
                let weights: f64 = kept.iter().map(|d| o.weight_of(d.modal)).sum();
                assert!(
                    (weights - o.decisions as f64).abs() < 1e-9,
                    "episode {i}: {weights}"
                );
                if stratified {
                    assert_eq!(o.kept_exploring, exploring, "episode {i}");
                    assert_eq!(o.kept - o.kept_exploring, o.modal.min(4), "episode {i}");
                    assert_eq!(kept.iter().filter(|d| !d.modal).count(), exploring);
                } else {
                    assert_eq!(o.kept, o.decisions.min(4), "episode {i}");
                }
            }
        }
    }
}
