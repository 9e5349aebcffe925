//! The environment (SPEC 4, paper Section II-A): reset, step, rewards, termination.

use crate::caves::World;
use crate::error::EnvError;
use crate::fov::FieldOfView;
use crate::geom::{Action, Pos};
use crate::grid::{Cell, Grid};
use crate::observation::Observation;
use crate::rng::{EpisodeRng, Stream, episode_rng};
use crate::scenario::{Goal, Scenario};
use rand::Rng;

/// What happened during one step, beyond the reward.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StepInfo {
    /// Whether the agent changed cell (false after a move into a wall).
    pub moved: bool,
    /// The target cleared by this step, if any (a false alarm, or any target in `clear-all`).
    pub cleared: Option<Pos>,
    /// Whether this step entered the true target.
    pub found_true_target: bool,
}

/// The result of [`Env::step`].
#[derive(Clone, Copy, Debug)]
pub struct Step<'a> {
    /// The observation after the move.
    pub observation: &'a Observation,
    /// The scenario's reward for this step.
    pub reward: f64,
    /// The episode reached its goal.
    pub terminated: bool,
    /// The episode hit `max_steps` without reaching its goal.
    pub truncated: bool,
    /// Events of this step.
    pub info: StepInfo,
}

/// A target's state during an episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TargetState {
    /// Its cell.
    pub pos: Pos,
    /// Whether it is the true target.
    pub is_true: bool,
    /// Whether the agent has cleared it.
    pub cleared: bool,
}

/// A grid-world environment for one scenario. Reusable across episodes; its buffers are
/// kept, so stepping allocates nothing.
#[derive(Debug)]
pub struct Env {
    scenario: Scenario,
    world: Option<World>,
    targets: Vec<TargetState>,
    /// Per cell: index into `targets`, or `NO_TARGET`.
    target_at: Vec<u8>,
    agent: Pos,
    rng: EpisodeRng,
    observation: Observation,
    steps: usize,
    remaining: usize,
    done: bool,
}

const NO_TARGET: u8 = u8::MAX;

impl Env {
    /// An environment for a validated scenario.
    pub fn new(scenario: Scenario) -> Result<Self, EnvError> {
        scenario.validate()?;
        if scenario.placement.targets >= NO_TARGET as usize {
            return Err(crate::ConfigError::Invalid {
                field: "placement.targets".into(),
                reason: format!("at most {} targets are supported", NO_TARGET - 1),
            }
            .into());
        }
        Ok(Self {
            scenario,
            world: None,
            targets: Vec::new(),
            target_at: Vec::new(),
            agent: Pos::new(0, 0),
            rng: episode_rng(0, Stream::Environment),
            observation: Observation::default(),
            steps: 0,
            remaining: 0,
            done: true,
        })
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Starts the episode of `seed`: generates its world and returns the first observation.
    pub fn reset(&mut self, seed: u64) -> Result<&Observation, EnvError> {
        self.reset_with_agent(seed, None)
    }

    /// Like [`Env::reset`], but with the agent moved to `agent` (for inspecting line of sight
    /// from a chosen cell). The targets stay where generation put them.
    pub fn reset_with_agent(&mut self, seed: u64, agent: Option<Pos>) -> Result<&Observation, EnvError> {
        self.rng = episode_rng(seed, Stream::Environment);
        let mut world = World::generate(&self.scenario, &mut self.rng, seed)?;
        if let Some(a) = agent {
            if world.grid.get(a).is_none_or(|c| !c.is_free()) {
                return Err(EnvError::BadAgent(a));
            }
            world.agent = a;
        }
        self.start(world);
        Ok(&self.observation)
    }

    /// Starts an episode on a given world (a hand-made map, or one kept from an earlier
    /// episode); `seed` seeds the detection draws. The agent and every target must be on
    /// distinct FREE cells.
    pub fn reset_world(&mut self, world: World, seed: u64) -> Result<&Observation, EnvError> {
        let g = &world.grid;
        if g.rows() != self.scenario.rows || g.cols() != self.scenario.cols {
            return Err(crate::ConfigError::Invalid {
                field: "rows".into(),
                reason: format!(
                    "the world is {}x{} but the scenario is {}x{}",
                    g.rows(),
                    g.cols(),
                    self.scenario.rows,
                    self.scenario.cols
                ),
            }
            .into());
        }
        if g.get(world.agent).is_none_or(|c| !c.is_free()) {
            return Err(EnvError::BadAgent(world.agent));
        }
        for (i, t) in world.targets.iter().enumerate() {
            let ok = g.get(t.pos).is_some_and(Cell::is_free)
                && t.pos != world.agent
                && world.targets[..i].iter().all(|u| u.pos != t.pos);
            if !ok {
                return Err(EnvError::BadTarget(t.pos));
            }
        }
        if world.targets.len() >= NO_TARGET as usize {
            return Err(EnvError::BadTarget(world.targets[0].pos));
        }
        self.rng = episode_rng(seed, Stream::Environment);
        self.start(world);
        Ok(&self.observation)
    }

    fn start(&mut self, world: World) {
        self.target_at.clear();
        self.target_at.resize(world.grid.len(), NO_TARGET);
        self.targets.clear();
        for (i, t) in world.targets.iter().enumerate() {
            self.target_at[world.grid.index(t.pos)] = i as u8;
            self.targets.push(TargetState {
                pos: t.pos,
                is_true: t.is_true,
                cleared: false,
            });
        }
        self.agent = world.agent;
        self.remaining = self.targets.len();
        self.steps = 0;
        self.done = false;
        self.world = Some(world);
        self.observation.forget_views();
        self.observe();
    }

    /// Takes one action. Errors if the episode is over or was never started.
    pub fn step(&mut self, action: Action) -> Result<Step<'_>, EnvError> {
        if self.done {
            return Err(EnvError::EpisodeOver);
        }
        let grid = &self.world.as_ref().ok_or(EnvError::EpisodeOver)?.grid;
        let mut info = StepInfo::default();
        if let Some(next) = grid.neighbour(self.agent, action)
            && grid.at(next).is_free()
        {
            self.agent = next;
            info.moved = true;
        }
        let cell = grid.at(self.agent);
        let rewards = &self.scenario.rewards;
        let mut reward = match cell {
            Cell::Meadow => rewards.meadow_step.unwrap_or(rewards.step),
            Cell::Forest => rewards.forest_step.unwrap_or(rewards.step),
            _ => rewards.step,
        };
        let mut terminated = false;
        let here = self.target_at[grid.index(self.agent)];
        if here != NO_TARGET && !self.targets[here as usize].cleared {
            let t = &mut self.targets[here as usize];
            if t.is_true && self.scenario.goal == Goal::FindTrueTarget {
                info.found_true_target = true;
                reward += rewards.find_true_target;
                terminated = true;
            } else {
                t.cleared = true;
                self.remaining -= 1;
                info.cleared = Some(t.pos);
                reward += if t.is_true {
                    rewards.find_true_target
                } else {
                    rewards.clear_target
                };
                terminated = self.scenario.goal == Goal::ClearAll && self.remaining == 0;
            }
        }
        self.steps += 1;
        let truncated = !terminated && self.steps >= self.scenario.max_steps;
        self.done = terminated || truncated;
        self.observe();
        Ok(Step {
            observation: &self.observation,
            reward,
            terminated,
            truncated,
            info,
        })
    }

    /// Line of sight, then detection of each visible uncleared target (Eqs. 1-2).
    fn observe(&mut self) {
        let Some(world) = self.world.as_ref() else {
            return;
        };
        let grid = &world.grid;
        self.observation
            .look(grid, self.agent, self.scenario.line_of_sight);
        let detection = &self.scenario.detection;
        for t in &self.targets {
            let index = grid.index(t.pos);
            if t.cleared || !self.observation.field_of_view().is_visible(index) {
                continue;
            }
            let p = detection.probability(t.is_true, grid.at(t.pos).terrain(), t.pos.distance(self.agent));
            // Draw only when the outcome is uncertain, so scenarios without detection use no
            // randomness here.
            let seen = p >= 1.0 || (p > 0.0 && self.rng.random_bool(p));
            if seen {
                self.observation.detect(t.pos);
            }
        }
    }

    /// The current observation.
    pub fn observation(&self) -> &Observation {
        &self.observation
    }

    /// The agent's cell.
    pub fn agent(&self) -> Pos {
        self.agent
    }

    /// Actions taken so far this episode.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Whether the episode has ended (terminated or truncated).
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Ground truth of the current episode (full map, start, targets), for rendering and
    /// oracles. Policies must not read it. `None` before the first reset.
    pub fn world(&self) -> Option<&World> {
        self.world.as_ref()
    }

    /// The full map of the current episode.
    pub fn grid(&self) -> Option<&Grid> {
        self.world.as_ref().map(|w| &w.grid)
    }

    /// Targets and whether each is cleared.
    pub fn targets(&self) -> &[TargetState] {
        &self.targets
    }

    /// The cells visible now (ground-truth view of the field of view).
    pub fn field_of_view(&self) -> &FieldOfView {
        self.observation.field_of_view()
    }

    /// The current moment as one JSON object (`cargo xtask map --json`): `rows`, `cols`,
    /// `cells` (one string per row, `Grid::to_rows`), `agent`, `targets` and `true_target` as
    /// `[row, col]`, and `visible` (one string of `0`/`1` per row: the field of view). `None`
    /// before the first reset.
    pub fn moment_json(&self) -> Option<String> {
        #[derive(serde::Serialize)]
        struct MomentJson {
            rows: usize,
            cols: usize,
            cells: Vec<String>,
            agent: [usize; 2],
            targets: Vec<[usize; 2]>,
            true_target: Option<[usize; 2]>,
            visible: Vec<String>,
        }
        let world = self.world()?;
        let grid = &world.grid;
        let fov = self.field_of_view();
        let rc = |p: Pos| [p.row, p.col];
        let visible = (0..grid.rows())
            .map(|r| {
                (0..grid.cols())
                    .map(|c| {
                        if fov.is_visible(r * grid.cols() + c) {
                            '1'
                        } else {
                            '0'
                        }
                    })
                    .collect()
            })
            .collect();
        let moment = MomentJson {
            rows: grid.rows(),
            cols: grid.cols(),
            cells: grid.to_rows(),
            agent: rc(self.agent()),
            targets: world.targets.iter().map(|t| rc(t.pos)).collect(),
            true_target: world.true_target().map(rc),
            visible,
        };
        Some(serde_json::to_string(&moment).expect("plain numbers and strings"))
    }
}
