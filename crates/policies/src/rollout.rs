//! Rollout improvement of the Bayesian teacher (Bertsekas' rollout, the policy-improvement
//! step of expert iteration, Anthony et al. 2017): at each decision the policy simulates its
//! base policy, `bayes:3` ([`crate::belief::Belief`]), in worlds sampled to agree with what
//! the agent knows, once per option (go on with the base policy, or walk straight to one of
//! the likeliest detected cells first), and takes an option other than the base policy only
//! where its paired saving over the sampled worlds is clear ([`RolloutConfig::margin`]).
//!
//! A sampled world ([`WorldSampler`]) keeps every observed cell of the mental map, fills the
//! unobserved ones from a fresh cave of the scenario's generator (terrain included), joins
//! its FREE regions to the agent's by tunnels through unobserved cells (the generator's caves
//! are one region), and places the targets: the true one at a detected cell with probability
//! proportional to the cell's likelihood ratio (Eqs. 1-2 over what was seen,
//! [`crate::evidence`]) or, in proportion to the number of targets never detected, at a cell
//! never detected (weighed by its own likelihood ratio: a cell seen up close without a
//! detection is unlikely); every other detected cell is a false alarm, and the targets never
//! detected are placed likewise. The options are decided again whenever the set of
//! candidates changes (a detection, a candidate ruled out or cleared). Common random numbers:
//! every option runs in the same worlds with the same detection draws.
//!
//! The policy is costly by design (options x worlds x the rest of an episode per decision);
//! it is a teacher to measure, not a run-time policy. Its simulations allocate per decision
//! (a world each), never per simulated step.

use crate::belief::Belief;
use crate::distance::DistanceMap;
use crate::evidence::BAYES_THRESHOLD;
use crate::mental_map::{MentalMap, OBSERVED_FREE, OBSERVED_WALL};
use crate::policy::{Policy, Teacher, best_neighbour};
use gridnav_env::{
    Action, Cell, Env, EnvError, EpisodeRng, Grid, Pos, Scenario, Target, World, caves, paint_terrain,
};
use rand::Rng;
use std::collections::VecDeque;

/// The settings of [`Rollout`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RolloutConfig {
    /// Sampled worlds per option (the `K` of `rollout:K`).
    pub worlds: usize,
    /// Detected cells, likeliest first, that each get a walk-there-first option.
    pub candidates: usize,
    /// Steps after which a simulation stops, counted as that many.
    pub horizon: usize,
    /// `bayes:COST`'s cost of the base policy.
    pub cost: f32,
    /// Standard errors by which an option's paired saving over the base policy must be
    /// below zero for the option to be taken.
    pub margin: f64,
}

impl Default for RolloutConfig {
    fn default() -> Self {
        Self {
            worlds: 8,
            candidates: 3,
            horizon: 500,
            cost: 3.0,
            margin: 2.0,
        }
    }
}

/// What the agent does until the next decision.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Plan {
    /// The base policy's move.
    Base,
    /// The shortest walk to this detected cell (row-major index).
    Goto(usize),
}

/// Samples worlds that agree with a mental map (see the module docs).
#[derive(Clone, Debug)]
pub struct WorldSampler {
    scenario: Scenario,
    weights: Vec<f64>,
    reached: Vec<bool>,
    parent: Vec<u32>,
    queue: VecDeque<u32>,
}

impl WorldSampler {
    /// A sampler for the scenario's generator and target count.
    pub fn new(scenario: Scenario) -> Self {
        Self {
            scenario,
            weights: Vec::new(),
            reached: Vec::new(),
            parent: Vec::new(),
            queue: VecDeque::new(),
        }
    }

    /// A world that agrees with `map`: `llr` the per-cell log-likelihood ratios of the
    /// evidence, `ever_detected` how many distinct cells were ever detected (cleared ones
    /// included), `start` the agent's first cell (no target lies within the placement's
    /// separation of it). `None` where the generator fails or no cell can hold the true
    /// target (every detected cell ruled out and none left unseen).
    pub fn sample(
        &mut self,
        map: &MentalMap,
        llr: &[f64],
        ever_detected: usize,
        start: Pos,
        rng: &mut EpisodeRng,
    ) -> Option<World> {
        let (rows, cols) = (map.rows(), map.cols());
        let seed = rng.random::<u64>();
        let mut grid = caves(&self.scenario.caves, rows, cols, rng, seed).ok()?;
        if self.scenario.terrain.enabled {
            paint_terrain(&mut grid, &self.scenario.terrain, rng);
        }
        let occupancy = map.occupancy();
        for (i, cell) in grid.cells_mut().iter_mut().enumerate() {
            if occupancy[i] == OBSERVED_WALL {
                *cell = Cell::Wall;
            } else if occupancy[i] == OBSERVED_FREE {
                *cell = if map.meadow()[i] == 1.0 {
                    Cell::Meadow
                } else if map.forest()[i] == 1.0 {
                    Cell::Forest
                } else {
                    Cell::Free
                };
            }
        }
        let agent = map.agent();
        let a = map.agent_index();
        self.connect(&mut grid, occupancy, a, rng);
        let targets = map.detections();
        let n = rows * cols;
        // Cells that may hold a target never detected: reachable, never stood on, not
        // detected, at least the placement's separation from the agent's first cell.
        let separation = self.scenario.placement.min_separation;
        self.weights.clear();
        self.weights.resize(n, 0.0);
        let mut pool = 0.0;
        for (i, w) in self.weights.iter_mut().enumerate() {
            let far = Pos::new(i / cols, i % cols).distance(start) >= separation;
            if self.reached[i]
                && grid.cells()[i].is_free()
                && targets[i] == 0.0
                && map.path()[i] == 0.0
                && far
            {
                *w = llr.get(i).map_or(1.0, |l| l.exp());
                pool += *w;
            }
        }
        let detected: Vec<usize> = (0..n).filter(|&i| targets[i] > 0.0).collect();
        let total = self.scenario.placement.targets;
        let undetected = total.saturating_sub(ever_detected.max(detected.len()));
        // The true target: a detected cell by its likelihood ratio, or one never detected at
        // odds equal to the pool's mean ratio each.
        let mean_pool = if pool > 0.0 {
            pool / self.weights.iter().filter(|w| **w > 0.0).count() as f64
        } else {
            0.0
        };
        let detected_weights: Vec<f64> = detected
            .iter()
            .map(|&i| llr.get(i).map_or(1.0, |l| l.exp()))
            .collect();
        let undetected_weight = undetected as f64 * mean_pool;
        let sum: f64 = detected_weights.iter().sum::<f64>() + undetected_weight;
        let mut true_cell = None;
        if sum > 0.0 {
            let mut u = rng.random::<f64>() * sum;
            for (&i, &w) in detected.iter().zip(&detected_weights) {
                if u < w {
                    true_cell = Some(i);
                    break;
                }
                u -= w;
            }
        }
        let mut placed = Vec::with_capacity(total);
        let true_undetected = true_cell.is_none() && undetected > 0 && pool > 0.0;
        for &i in &detected {
            placed.push(Target {
                pos: grid.pos(i),
                is_true: Some(i) == true_cell,
            });
        }
        let mut undetected_left = undetected;
        if true_undetected {
            let i = self.draw(rng, &mut pool)?;
            placed.push(Target {
                pos: grid.pos(i),
                is_true: true,
            });
            undetected_left -= 1;
        } else if true_cell.is_none() {
            return None;
        }
        // The false alarms never detected: over the same cells, by the same odds (a cell seen
        // up close without a detection is unlikely to hold any target).
        for _ in 0..undetected_left {
            let Some(i) = self.draw(rng, &mut pool) else { break };
            placed.push(Target {
                pos: grid.pos(i),
                is_true: false,
            });
        }
        Some(World {
            grid,
            agent,
            targets: placed,
            separation: None,
        })
    }

    /// Joins every FREE region of the sampled grid to the agent's, as the generator's caves are
    /// one region: each region the agent cannot reach gets the shortest tunnel through
    /// unobserved cells to the cells it can (an unobserved region walled off by observed
    /// walls alone is filled). Observed cells are never changed.
    fn connect(&mut self, grid: &mut Grid, occupancy: &[f32], agent: usize, rng: &mut EpisodeRng) {
        let n = grid.len();
        let unknown = |i: usize| occupancy[i] == crate::mental_map::UNOBSERVED;
        self.reached.clear();
        self.reached.resize(n, false);
        self.parent.clear();
        self.parent.resize(n, u32::MAX);
        flood(grid, &mut self.reached, &mut self.queue, agent);
        loop {
            // A breadth-first search from every reached cell through unobserved cells (WALL
            // or FREE) to the nearest FREE cell not reached.
            self.queue.clear();
            self.parent.fill(u32::MAX);
            for i in 0..n {
                if self.reached[i] {
                    self.queue.push_back(i as u32);
                    self.parent[i] = i as u32;
                }
            }
            let mut found = None;
            while let Some(i) = self.queue.pop_front() {
                let i = i as usize;
                for j in grid.neighbour_indices(i).into_iter().flatten() {
                    let open = grid.cells()[j].is_free() || (unknown(j) && !grid.on_border(grid.pos(j)));
                    if self.parent[j] != u32::MAX || !open {
                        continue;
                    }
                    self.parent[j] = i as u32;
                    if grid.cells()[j].is_free() {
                        found = Some(j);
                        break;
                    }
                    self.queue.push_back(j as u32);
                }
                if found.is_some() {
                    break;
                }
            }
            let Some(end) = found else { break };
            // Carve the tunnel, then take in the region it reached.
            let mut k = self.parent[end] as usize;
            while !self.reached[k] {
                grid.cells_mut()[k] = if self.scenario.terrain.enabled {
                    if rng.random::<bool>() {
                        Cell::Meadow
                    } else {
                        Cell::Forest
                    }
                } else {
                    Cell::Free
                };
                self.reached[k] = true;
                k = self.parent[k] as usize;
            }
            flood(grid, &mut self.reached, &mut self.queue, end);
        }
        // Regions no tunnel reaches (behind observed walls) cannot be part of the cave.
        for i in 0..n {
            if !self.reached[i] && grid.cells()[i].is_free() && unknown(i) {
                grid.cells_mut()[i] = Cell::Wall;
            }
        }
    }

    /// A cell drawn by the weights, then taken out of the pool.
    fn draw(&mut self, rng: &mut EpisodeRng, pool: &mut f64) -> Option<usize> {
        if *pool <= 0.0 {
            return None;
        }
        let mut u = rng.random::<f64>() * *pool;
        let mut last = None;
        for (i, w) in self.weights.iter().enumerate() {
            if *w > 0.0 {
                last = Some(i);
                if u < *w {
                    break;
                }
                u -= *w;
            }
        }
        let i = last?;
        *pool -= self.weights[i];
        self.weights[i] = 0.0;
        Some(i)
    }
}

/// Marks every FREE cell 4-connected to `start` in `reached`.
fn flood(grid: &Grid, reached: &mut [bool], queue: &mut VecDeque<u32>, start: usize) {
    queue.clear();
    reached[start] = true;
    queue.push_back(start as u32);
    while let Some(i) = queue.pop_front() {
        for j in grid.neighbour_indices(i as usize).into_iter().flatten() {
            if !reached[j] && grid.cells()[j].is_free() {
                reached[j] = true;
                queue.push_back(j as u32);
            }
        }
    }
}

/// The rollout policy over `bayes:COST` (see the module docs).
pub struct Rollout {
    config: RolloutConfig,
    base: Belief,
    sampler: WorldSampler,
    env: Env,
    sim_map: Option<MentalMap>,
    sim_base: Belief,
    /// The candidates of a simulated step, reused.
    sim_candidates: Vec<usize>,
    goal_distance: DistanceMap,
    plan: Plan,
    /// The candidates when the plan was made (row-major indices, sorted).
    planned_for: Vec<usize>,
    candidates: Vec<usize>,
    /// Per cell, whether a target was ever detected there (cleared ones included).
    ever_detected: Vec<bool>,
    start: Option<Pos>,
    episode_seed: u64,
    decisions: u64,
}

impl Rollout {
    /// The rollout policy for a scenario (its generator samples the worlds, its detection
    /// curves weigh the evidence); an invalid scenario is an error.
    pub fn new(config: RolloutConfig, scenario: Scenario) -> Result<Self, EnvError> {
        let base = Belief::with_detection(BAYES_THRESHOLD, scenario.detection.clone()).weighed(config.cost);
        let env = Env::new(scenario.clone())?;
        Ok(Self {
            config,
            sim_base: base.clone(),
            base,
            sampler: WorldSampler::new(scenario),
            env,
            sim_map: None,
            sim_candidates: Vec::new(),
            goal_distance: DistanceMap::new(),
            plan: Plan::Base,
            planned_for: Vec::new(),
            candidates: Vec::new(),
            ever_detected: Vec::new(),
            start: None,
            episode_seed: 0,
            decisions: 0,
        })
    }

    /// Chooses the plan for the current candidates: the base policy, or a walk to one of the
    /// likeliest candidates whose paired saving over the sampled worlds is at least
    /// `margin` standard errors below zero (the largest such saving).
    fn decide(&mut self, map: &MentalMap) {
        self.decisions += 1;
        if self.candidates.is_empty() {
            self.plan = Plan::Base;
            return;
        }
        let llr = self.base.log_likelihood_ratios().to_vec();
        let mut ranked = self.candidates.clone();
        ranked.sort_by(|&i, &j| llr[j].total_cmp(&llr[i]));
        ranked.truncate(self.config.candidates);
        let mut options = vec![Plan::Base];
        options.extend(ranked.into_iter().map(Plan::Goto));
        // Steps of each option in each world (rows: worlds).
        let mut costs: Vec<Vec<f64>> = Vec::with_capacity(self.config.worlds);
        let start = self.start.unwrap_or(map.agent());
        let ever_detected = self.ever_detected.iter().filter(|d| **d).count();
        for k in 0..self.config.worlds {
            let seed = self
                .episode_seed
                .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                .wrapping_add(self.decisions << 8)
                .wrapping_add(k as u64);
            let mut rng = gridnav_env::episode_rng(seed, gridnav_env::Stream::Policy);
            let Some(world) = self.sampler.sample(map, &llr, ever_detected, start, &mut rng) else {
                continue;
            };
            let row = options
                .iter()
                .map(|option| self.simulate(map, world.clone(), seed, *option) as f64)
                .collect();
            costs.push(row);
        }
        // An option replaces the base policy only where its paired saving is clear: its
        // mean difference below minus `margin` standard errors.
        let worlds = costs.len() as f64;
        let mut best = 0;
        let mut best_mean = 0.0;
        if worlds >= 2.0 {
            for o in 1..options.len() {
                let diffs = costs.iter().map(|row| row[o] - row[0]);
                let mean = diffs.clone().sum::<f64>() / worlds;
                let var = diffs.map(|d| (d - mean).powi(2)).sum::<f64>() / (worlds - 1.0);
                let se = (var / worlds).sqrt();
                if mean + self.config.margin * se < 0.0 && mean < best_mean {
                    best = o;
                    best_mean = mean;
                }
            }
        }
        self.plan = options[best];
    }

    /// Steps the option takes in one sampled world (the horizon if it does not finish).
    fn simulate(&mut self, map: &MentalMap, world: World, seed: u64, option: Plan) -> usize {
        if self.env.reset_world(world, seed).is_err() {
            return self.config.horizon;
        }
        let sim_map = match &mut self.sim_map {
            Some(m) => {
                m.clone_from(map);
                m
            }
            slot => slot.insert(map.clone()),
        };
        self.sim_base.clone_from(&self.base);
        let mut goal = match option {
            Plan::Goto(c) => Some(c),
            Plan::Base => None,
        };
        for steps in 1..=self.config.horizon {
            let action = match goal {
                Some(c) => walk_to(&mut self.goal_distance, sim_map, c),
                None => self.sim_base.act(sim_map),
            };
            let Ok(step) = self.env.step(action) else {
                return self.config.horizon;
            };
            if step.terminated {
                return steps;
            }
            if step.truncated {
                return self.config.horizon;
            }
            sim_map.update(step.observation);
            if goal.is_some() {
                self.sim_base.compute(sim_map);
                candidates_of(&self.sim_base, sim_map, &mut self.sim_candidates);
                if self.sim_candidates != self.planned_for {
                    goal = None;
                }
            }
        }
        self.config.horizon
    }
}

/// The first move of the shortest walk over `map` to cell `goal` (row-major), by a BFS from
/// the goal into `distance`.
fn walk_to(distance: &mut DistanceMap, map: &MentalMap, goal: usize) -> Action {
    distance.from_cell(map, goal);
    best_neighbour(map, |i| distance.term(i))
}

/// The detected cells of `map` still in the running by `belief`'s evidence, in index order.
fn candidates_of(belief: &Belief, map: &MentalMap, out: &mut Vec<usize>) {
    out.clear();
    let evidence = belief.evidence();
    let targets = map.detections();
    let normaliser = evidence.normaliser(targets);
    out.extend(evidence.candidates(targets, normaliser));
}

impl Policy for Rollout {
    fn name(&self) -> String {
        format!("rollout:{}", self.config.worlds)
    }

    fn reset(&mut self, episode_seed: u64) {
        self.base.reset(episode_seed);
        self.episode_seed = episode_seed;
        self.decisions = 0;
        self.plan = Plan::Base;
        self.planned_for.clear();
        self.ever_detected.clear();
        self.start = None;
    }

    fn act(&mut self, map: &MentalMap) -> Action {
        if self.start.is_none() {
            self.start = Some(map.agent());
            self.ever_detected = vec![false; map.len()];
        }
        for (seen, &t) in self.ever_detected.iter_mut().zip(map.detections()) {
            *seen |= t > 0.0;
        }
        self.base.compute(map);
        candidates_of(&self.base, map, &mut self.candidates);
        if self.decisions == 0 || self.candidates != self.planned_for {
            self.planned_for.clone_from(&self.candidates);
            self.decide(map);
        }
        match self.plan {
            Plan::Base => self.base.act(map),
            Plan::Goto(c) => walk_to(&mut self.goal_distance, map, c),
        }
    }
}
