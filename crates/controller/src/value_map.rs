//! From prediction to action (SPEC 9, paper Section IV-B, Algorithm 1): the persistent value
//! map that turns a predicted destination map into a step (Eqs. 10-12), and the teacher's
//! walk on a prediction. The policy that drives it is [`crate::nn::NnPolicy`].

use crate::controller::{Reduction, Ties, ValueMapConfig};
use gridnav_agent::{DistanceMap, UNREACHABLE};
use gridnav_agent::{MentalMap, UNOBSERVED};
use gridnav_env::{Action, EpisodeRng};
use gridnav_teachers::best_neighbour;
use rand::Rng;
use std::collections::BinaryHeap;

/// The persistent value map `V` of one episode, with reusable buffers.
#[derive(Clone, Debug, Default)]
pub struct ValueMap {
    config: ValueMapConfig,
    values: Vec<f32>,
    from_agent: DistanceMap,
    from_destination: DistanceMap,
    candidates: Vec<(usize, f64)>,
    heap: BinaryHeap<(u32, u32)>,
    destination: Option<usize>,
    walk_visits: Vec<u32>,
    walk_trail: Vec<usize>,
}

impl ValueMap {
    /// An empty value map.
    pub fn new(config: ValueMapConfig) -> Self {
        Self {
            config,
            ..Self::default()
        }
    }

    /// The controller's settings.
    pub fn config(&self) -> &ValueMapConfig {
        &self.config
    }

    /// Sets every value to 0 (start of an episode).
    pub fn reset(&mut self, cells: usize) {
        self.values.clear();
        self.values.resize(cells, 0.0);
        self.destination = None;
    }

    /// The values `V`, row-major.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// The destination `c_d` sampled on the last update.
    pub fn destination(&self) -> Option<usize> {
        self.destination
    }

    /// One step of Algorithm 1: candidates (line 4), sampling by Eqs. 8-9 (line 5), `D_P`
    /// (line 6), Eqs. 10-11 (lines 7-8), the exact propagation of Eq. 12 (lines 9-10), and the
    /// move to the traversable neighbour with the largest value (line 11); each step as the
    /// [`ValueMapConfig`] says; without a teacher layer, so [`Ties::Teacher`] goes in
    /// action order.
    pub fn update(&mut self, map: &MentalMap, prediction: &[f32], rng: &mut EpisodeRng) -> Action {
        self.update_with_teacher_layer(map, prediction, None, rng)
    }

    /// [`ValueMap::update`] for a residual student, whose teacher layer (`[rows, cols]`, if
    /// it has one) breaks the ties of [`Ties::Teacher`].
    pub fn update_with_teacher_layer(
        &mut self,
        map: &MentalMap,
        prediction: &[f32],
        teacher_layer: Option<&[f32]>,
        rng: &mut EpisodeRng,
    ) -> Action {
        let n = map.len();
        assert_eq!(prediction.len(), n, "one prediction value per cell");
        if self.values.len() != n {
            self.reset(n);
        }
        let config = self.config;
        let o = map.occupancy();
        // Line 4: the cells with the highest prediction (traversable ones only).
        let max = (0..n)
            .filter(|&i| o[i] > 0.0)
            .map(|i| prediction[i])
            .fold(f32::NEG_INFINITY, f32::max);
        self.from_agent.from_cell(map, map.agent_index());
        // Walk mode: the first goal on the teacher's walk over the prediction, if any.
        let walked = config.walk.and_then(|steps| {
            teacher_walk(
                map,
                prediction,
                steps as usize,
                &mut self.walk_visits,
                &mut self.walk_trail,
            )
        });
        let destination = match walked {
            Some(d) => d,
            None => self.draw_destination(map, prediction, max, rng),
        };
        self.destination = Some(destination);
        // Line 6: D_P, distances from the destination.
        self.from_destination.from_cell(map, destination);
        // Lines 7-8.
        let (gamma, reduction) = if walked.is_some() {
            (0.0, Reduction::Off)
        } else {
            (config.gamma, Reduction::Recency)
        };
        temporary_values(map, &mut self.values, &self.from_destination, gamma, reduction);
        // Lines 9-10, Eq. 12 solved exactly.
        propagate(map, &mut self.values, config.mu, &mut self.heap);
        // Line 11.
        let v = &self.values;
        let tie_break = match config.ties {
            Ties::Order => None,
            Ties::Prediction => Some(prediction),
            Ties::Teacher => teacher_layer,
        };
        match tie_break {
            None => best_neighbour(map, |i| -v[i]),
            Some(t) => best_neighbour(map, |i| (-v[i], -t[i])),
        }
    }

    /// Line 5: the destination among the candidates (traversable cells within the tolerance
    /// of the maximum `max`, reachable from the agent), by Eqs. 8-9; the
    /// agent's own cell when there is none. Needs `from_agent` computed.
    fn draw_destination(
        &mut self,
        map: &MentalMap,
        prediction: &[f32],
        max: f32,
        rng: &mut EpisodeRng,
    ) -> usize {
        let o = map.occupancy();
        self.candidates.clear();
        let mut total = 0.0f64;
        for i in 0..map.len() {
            if o[i] > 0.0 && prediction[i] >= max - self.config.tolerance {
                let d = self.from_agent.get(i);
                if d != UNREACHABLE {
                    // Eqs. 8-9: p(c) proportional to P(c) / (d(c) + 1), d the BFS distance
                    // from the agent.
                    let w = prediction[i].max(0.0) as f64 / (d as f64 + 1.0);
                    total += w;
                    self.candidates.push((i, w));
                }
            }
        }
        if self.candidates.is_empty() {
            return map.agent_index();
        }
        if total <= 0.0 {
            // A flat zero prediction: every candidate is equally likely.
            return self.candidates[rng.random_range(0..self.candidates.len())].0;
        }
        let mut u = rng.random::<f64>() * total;
        for &(i, w) in &self.candidates {
            if u < w {
                return i;
            }
            u -= w;
        }
        self.candidates[self.candidates.len() - 1].0
    }
}

/// Whether the walk of [`teacher_walk`] stops at cell `i`: an unobserved cell
/// (`M_O = 0.5`) or a known target (`M_T > 0`).
fn is_goal(map: &MentalMap, i: usize) -> bool {
    map.occupancy()[i] == UNOBSERVED || map.detections()[i] > 0.0
}

/// The teacher's walk on a prediction: from the agent, each step to the traversable
/// neighbour with the smallest `1 / P - 1 + v` (the distance `D` that Eq. 7's
/// `P = 1 / (D + 1)` encodes, plus `v`, the walk's own entries into the cell, as `M_P`
/// counts the agent's), ties in action order, until it enters a goal (an unobserved cell or
/// a known target), which it returns; `None` after `max_steps` steps without one. With a
/// flawless prediction this is the weighted policy's own path on the current map. `visits`
/// is scratch space (all zero, one per cell once sized), left as found; `trail` receives the
/// walk's cells in order (cleared first).
pub fn teacher_walk(
    map: &MentalMap,
    prediction: &[f32],
    max_steps: usize,
    visits: &mut Vec<u32>,
    trail: &mut Vec<usize>,
) -> Option<usize> {
    visits.resize(map.len(), 0);
    trail.clear();
    let mut at = map.agent_index();
    let mut found = None;
    for _ in 0..max_steps {
        let mut best: Option<(usize, f32)> = None;
        for (_, n) in map.neighbours(at) {
            let p = prediction[n];
            let distance = if p > 0.0 { 1.0 / p - 1.0 } else { f32::INFINITY };
            let d = distance + visits[n] as f32;
            if best.is_none_or(|(_, b)| d < b) {
                best = Some((n, d));
            }
        }
        let Some((n, _)) = best else { break };
        at = n;
        visits[at] += 1;
        trail.push(at);
        if is_goal(map, at) {
            found = Some(at);
            break;
        }
    }
    for &i in trail.iter() {
        visits[i] = 0;
    }
    found
}

/// Eqs. 10-11 in place: `V'(c) = lambda(c) (gamma V(c) + 1 / (D_P(c) + 1))` with
/// `lambda(c) = 1` where `M_T > 0`, else `1 - M_R(c)` (Eq. 10, [`Reduction::Recency`]; 1
/// everywhere with [`Reduction::Off`]); 0 on known walls and where `D_P` is infinite the
/// distance term is 0.
pub fn temporary_values(
    map: &MentalMap,
    values: &mut [f32],
    from_destination: &DistanceMap,
    gamma: f32,
    reduction: Reduction,
) {
    let (o, t, r) = (map.occupancy(), map.detections(), map.recency());
    for (i, v) in values.iter_mut().enumerate() {
        if o[i] <= 0.0 {
            *v = 0.0;
            continue;
        }
        // Eq. 10
        let lambda = if reduction == Reduction::Off || t[i] > 0.0 {
            1.0
        } else {
            1.0 - r[i]
        };
        let d = from_destination.get(i);
        let near = if d == UNREACHABLE {
            0.0
        } else {
            1.0 / (d as f32 + 1.0)
        };
        // Eq. 11
        *v = lambda * (gamma * *v + near);
    }
}

/// Eq. 12 solved exactly: `V''(c) = max over traversable s of V'(s) mu^dist(s, c)`, `dist`
/// through traversable cells; the fixed point of `V''(c) = max(V'(c), mu max_n V''(n))`. A
/// Dijkstra search in the max-product semiring: cells leave a max-heap in decreasing order of
/// value, and each offers `mu` times its value to its neighbours. Non-negative `f32` values
/// order like their bit patterns, which the heap uses as keys.
pub fn propagate(map: &MentalMap, values: &mut [f32], mu: f32, heap: &mut BinaryHeap<(u32, u32)>) {
    let (rows, cols) = (map.rows(), map.cols());
    heap.clear();
    for (i, &v) in values.iter().enumerate() {
        if v > 0.0 && map.traversable(i) {
            heap.push((v.to_bits(), i as u32));
        }
    }
    while let Some((bits, i)) = heap.pop() {
        let i = i as usize;
        let v = f32::from_bits(bits);
        if v < values[i] {
            continue; // stale entry
        }
        let offer = v * mu;
        let (r, c) = (i / cols, i % cols);
        let mut relax = |j: usize| {
            if map.traversable(j) && offer > values[j] {
                values[j] = offer;
                heap.push((offer.to_bits(), j as u32));
            }
        };
        if r > 0 {
            relax(i - cols);
        }
        if r + 1 < rows {
            relax(i + cols);
        }
        if c > 0 {
            relax(i - 1);
        }
        if c + 1 < cols {
            relax(i + 1);
        }
    }
}
