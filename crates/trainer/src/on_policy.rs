//! On-policy (DAgger-style) training data, the paper's future work: the states the NN policy
//! itself reaches, each labelled with its teacher's destination map `D'` (Eq. 7) for that
//! state, mixed into the teacher's label stream.
//!
//! The teacher's stream only shows the model states on the teacher's own paths; a learned
//! policy that strays from them (a wrong turn, a loop) meets states the model never saw,
//! where its predictions are worst. Every [`OnPolicyConfig::every`] steps the trainer rolls
//! the NN policy out (the current weight average, the default controller) on
//! [`OnPolicyConfig::episodes`] fresh episodes, labels a seeded reservoir sample of the states
//! it decided in, and draws [`OnPolicyConfig::fraction`] of every batch from them until the
//! next rollout. Rollout seeds derive from the stream's seed and the rollout's step, the
//! weights from the same run, so a run is as deterministic with it as without.

use crate::predictor::UnetPredictor;
use gridnav_generator::{Sample, episode_seed, label_written};
use gridnav_policies::{MentalMap, Summary, Symmetries, ValueMapConfig, run_lockstep_visiting};
use gridnav_unet::Unet;
use gridnav_unet::burn::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Mixed into the stream's seed for rollout episodes, so they never repeat the teacher's.
const ROLLOUT_SALT: u64 = 0x6f6e_2d70_6f6c_6963; // "on-polic"

/// How much on-policy data goes into training, and how it is collected.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OnPolicyConfig {
    /// Fraction of every batch drawn from the latest rollout's states (rounded to whole
    /// samples); 0 turns on-policy data off.
    pub fraction: f64,
    /// Steps between rollouts (a multiple of the run's `checkpoint_every`, so a resumed run
    /// finds the rollout's weights in its checkpoint). The first rollout is at step 0.
    pub every: u64,
    /// Episodes per rollout, run in lockstep (one batched forward pass per step).
    pub episodes: usize,
    /// States kept from a rollout (a uniform, seeded reservoir sample of all it visited);
    /// each holds its six input layers, `D'` and the mask (8 x 4,096 floats at 64 x 64).
    pub buffer: usize,
    /// Steps after which a rollout episode is cut: a stuck learned policy would otherwise
    /// run to the scenario's `max_steps` and fill the reservoir with one episode.
    pub max_episode_steps: usize,
}

impl Default for OnPolicyConfig {
    fn default() -> Self {
        Self {
            fraction: 0.0,
            every: 200,
            episodes: 16,
            buffer: 1024,
            max_episode_steps: 1000,
        }
    }
}

impl OnPolicyConfig {
    /// Whether on-policy data is used.
    pub fn enabled(&self) -> bool {
        self.fraction > 0.0
    }

    /// Samples of a batch of `batch` drawn from the rollout (at least 1 when enabled, at most
    /// `batch - 1`: the teacher's stream always has a share).
    pub fn per_batch(&self, batch: usize) -> usize {
        if !self.enabled() || batch < 2 {
            return 0;
        }
        ((self.fraction * batch as f64).round() as usize).clamp(1, batch - 1)
    }

    /// The step of the latest rollout at or before `step`.
    pub fn rollout_step(&self, step: u64) -> u64 {
        step - step % self.every.max(1)
    }

    /// Checks the values against the run's `checkpoint_every`; the message names the field.
    pub fn validate(&self, checkpoint_every: u64) -> Result<(), String> {
        if !(0.0..1.0).contains(&self.fraction) {
            return Err(format!(
                "`on_policy.fraction` = {} must be in [0, 1)",
                self.fraction
            ));
        }
        if !self.enabled() {
            return Ok(());
        }
        for (field, v) in [
            ("on_policy.every", self.every),
            ("on_policy.episodes", self.episodes as u64),
            ("on_policy.buffer", self.buffer as u64),
            ("on_policy.max_episode_steps", self.max_episode_steps as u64),
        ] {
            if v == 0 {
                return Err(format!("`{field}` must be at least 1"));
            }
        }
        if !self.every.is_multiple_of(checkpoint_every) {
            return Err(format!(
                "`on_policy.every` = {} must be a multiple of `checkpoint_every` = {checkpoint_every}",
                self.every
            ));
        }
        Ok(())
    }
}

/// What one rollout did: a line of the run's `rollouts.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct OnPolicyRollout {
    /// The training step it was made at (with the weight average of that step).
    pub step: u64,
    /// The NN policy's episodes: steps, truncations (cut at `max_episode_steps` included).
    pub summary: Summary,
    /// States the policy decided in, over all episodes.
    pub states: u64,
    /// States labelled and kept.
    pub kept: usize,
}

/// The header line of `rollouts.csv`.
pub const ROLLOUTS_HEADER: &str = "step,episodes,mean_steps,median_steps,truncated,states,kept";

impl std::fmt::Display for OnPolicyRollout {
    /// The line `train` prints for a rollout.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "on-policy rollout at step {}: NN policy {:.1} mean / {:.1} median steps over {} episodes \
             ({} cut), {} states, {} kept",
            self.step,
            self.summary.mean,
            self.summary.median,
            self.summary.episodes,
            self.summary.truncated,
            self.states,
            self.kept
        )
    }
}

impl OnPolicyRollout {
    /// Its `rollouts.csv` line (no newline).
    pub fn csv_line(&self) -> String {
        format!(
            "{},{},{:.1},{:.1},{},{},{}",
            self.step,
            self.summary.episodes,
            self.summary.mean,
            self.summary.median,
            self.summary.truncated,
            self.states,
            self.kept
        )
    }
}

/// The labelled states of the latest rollout, from which batches draw.
#[derive(Clone, Debug, Default)]
pub struct OnPolicyBuffer {
    samples: Vec<Sample>,
}

impl OnPolicyBuffer {
    /// Rolls the NN policy of `policy` (eval mode, on the plain `device`) out for the rollout
    /// at `step` and labels what it kept. `generator` gives the scenario, the teacher's
    /// theta, the input scaling and the stream seed.
    pub fn collect(
        config: &OnPolicyConfig,
        generator: &gridnav_generator::GeneratorConfig,
        policy: &Unet,
        step: u64,
        device: &Device,
    ) -> Result<(Self, OnPolicyRollout), gridnav_policies::RunError> {
        let mut scenario = generator.scenario.clone();
        scenario.max_steps = scenario.max_steps.min(config.max_episode_steps);
        let index = step / config.every.max(1);
        let stream = generator.seed ^ ROLLOUT_SALT;
        let seeds: Vec<u64> = (0..config.episodes as u64)
            .map(|j| episode_seed(stream, index as usize, j))
            .collect();
        let mut predictor = UnetPredictor::from_model(policy.clone(), generator.input_spec(), device)
            .map_err(|e| gridnav_policies::RunError::Predictor(e.into()))?;
        // One teacher per episode, brought up to every state of it: a teacher that weighs
        // evidence (`bayes:COST`) keeps its own, gathered step by step.
        let mut teachers: Vec<_> = seeds
            .iter()
            .map(|&seed| {
                let mut teacher = generator.teacher();
                teacher.reset(seed);
                teacher
            })
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(stream);
        rng.set_stream(index);
        let capacity = config.buffer;
        let mut samples: Vec<Sample> = Vec::with_capacity(capacity);
        let mut visited = 0u64;
        let mut keep = |episode: usize, map: &MentalMap, input: &[f32]| {
            let teacher = teachers[episode].as_mut();
            // Algorithm R: after `visited` states each is in the reservoir with equal chance.
            let slot = if samples.len() < capacity {
                Some(samples.len())
            } else {
                let j = rng.random_range(0..=visited);
                (j < capacity as u64).then_some(j as usize)
            };
            visited += 1;
            match slot {
                Some(slot) => {
                    let s = label_written(input, map, teacher);
                    if slot == samples.len() {
                        samples.push(s);
                    } else {
                        samples[slot] = s;
                    }
                }
                None => teacher.compute(map),
            }
        };
        let records = run_lockstep_visiting(
            &scenario,
            &seeds,
            &mut predictor,
            ValueMapConfig::default(),
            &mut keep,
        )?;
        let rollout = OnPolicyRollout {
            step,
            summary: Summary::of(&records),
            states: visited,
            kept: samples.len(),
        };
        Ok((Self { samples }, rollout))
    }

    /// States held.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// `n` samples drawn uniformly with replacement, for training step `step` of a stream
    /// with seed `seed`: the same draw whenever that step is trained. With `symmetries`
    /// (the label stream's augmentation) each drawn sample is turned by one of them, drawn
    /// from the same RNG after its pick, as the teacher's stream turns its samples; a
    /// `(rows, cols)` grid.
    pub fn draw(
        &self,
        seed: u64,
        step: u64,
        n: usize,
        symmetries: Symmetries,
        grid: (usize, usize),
    ) -> Vec<Sample> {
        if self.samples.is_empty() {
            return Vec::new();
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ ROLLOUT_SALT ^ 0xd7a3);
        rng.set_stream(step);
        let mut scratch = Sample::default();
        (0..n)
            .map(|_| {
                let mut sample = self.samples[rng.random_range(0..self.samples.len())].clone();
                if symmetries != Symmetries::NONE {
                    let k = rng.random_range(0..symmetries.count());
                    sample.turn(symmetries.members()[k], grid, &mut scratch);
                }
                sample
            })
            .collect()
    }
}
