//! The episode runner: a policy on `(scenario, seed)` from reset to the end.

use crate::oracle::{OracleError, oracle_path, oracle_steps, path_actions};
use crate::policy::Policy;
use gridnav_agent::MentalMap;
use gridnav_env::{Env, EnvError, Pos, Scenario, Step};
use serde::{Deserialize, Serialize};

/// Errors of a run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The environment failed (bad scenario, generation).
    #[error(transparent)]
    Env(#[from] EnvError),
    /// No oracle exists for the world.
    #[error(transparent)]
    Oracle(#[from] OracleError),
    /// The policy's model failed to predict.
    #[error("the policy's predictor failed")]
    Predictor(#[source] crate::policy::PredictError),
    /// A controller averages over symmetries that do not map the scenario's grid onto
    /// itself.
    #[error(transparent)]
    Symmetries(#[from] gridnav_agent::UnfitSymmetries),
    /// [`Runner::run_to`] was asked for a step the episode does not reach.
    #[error("the episode of seed {seed} ends after {steps} steps")]
    Ended {
        /// The episode.
        seed: u64,
        /// Its length.
        steps: usize,
    },
}

/// What happened in one episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// The episode seed.
    pub seed: u64,
    /// Actions taken until the episode ended.
    pub steps: usize,
    /// Sum of rewards.
    pub total_reward: f64,
    /// The goal was reached.
    pub terminated: bool,
    /// `max_steps` was hit first.
    pub truncated: bool,
    /// The agent's cell before the first step and after each step (`steps + 1` entries).
    pub path: Vec<Pos>,
    /// Targets in the order they were cleared (the true target last, if found).
    pub cleared: Vec<Pos>,
    /// The oracle's lower bound for this world (SPEC 10).
    pub oracle_steps: usize,
}

impl EpisodeRecord {
    /// The episode as one JSON object (`cargo xtask run --json`): `policy`, `seed`, `steps`,
    /// `terminated`, `truncated`, `oracle_steps`, and `path` and `cleared` as `[row, col]`
    /// pairs.
    pub fn to_json(&self, policy: &str) -> String {
        #[derive(Serialize)]
        struct RunJson<'a> {
            policy: &'a str,
            seed: u64,
            steps: usize,
            terminated: bool,
            truncated: bool,
            oracle_steps: usize,
            path: Vec<[usize; 2]>,
            cleared: Vec<[usize; 2]>,
        }
        let rc = |p: &Pos| [p.row, p.col];
        serde_json::to_string(&RunJson {
            policy,
            seed: self.seed,
            steps: self.steps,
            terminated: self.terminated,
            truncated: self.truncated,
            oracle_steps: self.oracle_steps,
            path: self.path.iter().map(rc).collect(),
            cleared: self.cleared.iter().map(rc).collect(),
        })
        .expect("plain numbers and strings")
    }

    /// One line on the episode of `policy` in the scenario named `scenario`: its steps, how it
    /// ended, the oracle's steps and the targets cleared.
    pub fn describe(&self, policy: &str, scenario: &str) -> String {
        format!(
            "{policy} on {scenario} seed {}: {} steps ({}), oracle {} steps (x{:.2}), {} targets cleared",
            self.seed,
            self.steps,
            if self.terminated {
                "goal reached"
            } else {
                "truncated at max_steps"
            },
            self.oracle_steps,
            self.oracle_ratio(),
            self.cleared.len()
        )
    }

    /// Adds one environment step: its reward, what it cleared or found, the agent's new cell,
    /// and, if the episode ended, how (`steps_so_far` is the environment's step count).
    /// Returns whether the episode ended.
    pub fn absorb(&mut self, step: &Step<'_>, steps_so_far: usize) -> bool {
        self.total_reward += step.reward;
        if let Some(p) = step.info.cleared {
            self.cleared.push(p);
        }
        let agent = step.observation.agent();
        if step.info.found_true_target {
            self.cleared.push(agent);
        }
        self.path.push(agent);
        let ended = step.terminated || step.truncated;
        if ended {
            self.terminated = step.terminated;
            self.truncated = step.truncated;
            self.steps = steps_so_far;
        }
        ended
    }

    /// Steps relative to the oracle's lower bound (at least 1 for any policy).
    pub fn oracle_ratio(&self) -> f64 {
        self.steps as f64 / self.oracle_steps.max(1) as f64
    }
}

/// Starts the episode of `seed`: resets `env` and `map` to its first observation and returns
/// its record before the first step, with the oracle's lower bound. Every driver of episodes
/// (the runner, the lockstep run) starts one this way.
pub fn start_episode(env: &mut Env, map: &mut MentalMap, seed: u64) -> Result<EpisodeRecord, RunError> {
    let first = env.reset(seed)?;
    map.reset(first);
    let world = env.world().expect("reset succeeded");
    let oracle = oracle_steps(world, env.scenario().goal)?;
    Ok(EpisodeRecord {
        seed,
        steps: 0,
        total_reward: 0.0,
        terminated: false,
        truncated: false,
        path: vec![env.agent()],
        cleared: Vec::new(),
        oracle_steps: oracle,
    })
}

/// An environment and a mental map, reused from episode to episode (one per thread).
#[derive(Debug)]
pub struct Runner {
    env: Env,
    map: MentalMap,
}

impl Runner {
    /// A runner for a scenario.
    pub fn new(scenario: Scenario) -> Result<Self, EnvError> {
        let (rows, cols) = (scenario.rows, scenario.cols);
        Ok(Self {
            env: Env::new(scenario)?,
            map: MentalMap::new(rows, cols),
        })
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        self.env.scenario()
    }

    /// Runs `policy` on the episode of `seed` to its end.
    pub fn run(&mut self, policy: &mut dyn Policy, seed: u64) -> Result<EpisodeRecord, RunError> {
        self.run_observed(policy, seed, |_, _, _| {})
    }

    /// Like [`Runner::run`], calling `observe(env, map, policy)` after the reset and after
    /// every step, once the mental map is updated (for animations).
    pub fn run_observed(
        &mut self,
        policy: &mut dyn Policy,
        seed: u64,
        mut observe: impl FnMut(&Env, &MentalMap, &dyn Policy),
    ) -> Result<EpisodeRecord, RunError> {
        let mut record = start_episode(&mut self.env, &mut self.map, seed)?;
        policy.reset(seed);
        observe(&self.env, &self.map, &*policy);
        loop {
            let action = policy.act(&self.map);
            if let Some(e) = policy.take_error() {
                return Err(RunError::Predictor(e));
            }
            let steps = self.env.steps() + 1;
            let step = self.env.step(action)?;
            let ended = record.absorb(&step, steps);
            self.map.update(step.observation);
            observe(&self.env, &self.map, &*policy);
            if ended {
                return Ok(record);
            }
        }
    }

    /// Runs `policy` on the episode of `seed` for `steps` steps and stops there, leaving the
    /// environment and the mental map ([`Runner::map`]) at that moment; an episode that ends
    /// first is [`RunError::Ended`].
    pub fn run_to(&mut self, policy: &mut dyn Policy, seed: u64, steps: usize) -> Result<(), RunError> {
        let first = self.env.reset(seed)?;
        self.map.reset(first);
        policy.reset(seed);
        for k in 0..steps {
            let action = policy.act(&self.map);
            if let Some(e) = policy.take_error() {
                return Err(RunError::Predictor(e));
            }
            let step = self.env.step(action)?;
            let ended = step.terminated || step.truncated;
            self.map.update(step.observation);
            if ended {
                return Err(RunError::Ended { seed, steps: k + 1 });
            }
        }
        Ok(())
    }

    /// Walks the oracle's route (which knows the true map) on the episode of `seed`.
    pub fn run_oracle(&mut self, seed: u64) -> Result<EpisodeRecord, RunError> {
        self.env.reset(seed)?;
        let world = self.env.world().expect("reset succeeded");
        let goal = self.env.scenario().goal;
        let oracle = oracle_steps(world, goal)?;
        let actions = path_actions(&oracle_path(world, goal)?);
        let mut policy = Replay { actions, next: 0 };
        let mut record = self.run(&mut policy, seed)?;
        record.oracle_steps = oracle;
        Ok(record)
    }

    /// The environment (for ground truth after a run).
    pub fn env(&self) -> &Env {
        &self.env
    }

    /// The mental map of the last step.
    pub fn map(&self) -> &MentalMap {
        &self.map
    }
}

/// Replays a fixed list of actions (the oracle's).
struct Replay {
    actions: Vec<gridnav_env::Action>,
    next: usize,
}

impl Policy for Replay {
    fn name(&self) -> String {
        "oracle".into()
    }

    fn act(&mut self, _map: &MentalMap) -> gridnav_env::Action {
        let a = self
            .actions
            .get(self.next)
            .copied()
            .unwrap_or(gridnav_env::Action::Up);
        self.next += 1;
        a
    }
}
