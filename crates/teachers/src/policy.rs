//! Hand-written policies (SPEC 7, paper Section III-C): greedy and weighted, and the
//! destination map of Eq. 7 that the U-Net learns.

use gridnav_agent::DistanceMap;
use gridnav_agent::MentalMap;
use gridnav_env::{Action, EpisodeRng, Stream, episode_rng};
use rand::Rng;

/// Why a policy's model could not answer ([`Policy::take_error`], a failed
/// `Predictor` (gridnav-controller)): the error of its own library.
pub type PredictError = Box<dyn std::error::Error + Send + Sync>;

/// Chooses a move from the mental map. Implementations are deterministic given the map and
/// the seed passed to [`Policy::reset`].
pub trait Policy {
    /// A short name for tables (`greedy`, `weighted:1`, ...).
    fn name(&self) -> String;
    /// Called at the start of every episode with the episode seed.
    fn reset(&mut self, _episode_seed: u64) {}
    /// The action for the current mental map.
    fn act(&mut self, map: &MentalMap) -> Action;
    /// Named per-cell layers of the last decision worth drawing (row-major, values in
    /// `[0, 1]` after normalising by their maximum), e.g. the NN policy's prediction and
    /// value map. Empty by default.
    fn inspect(&self) -> Vec<(&'static str, &[f32])> {
        Vec::new()
    }
    /// The error that kept the last [`Policy::act`] from deciding (a failed model), taken
    /// out; the runner ends the episode with it. Hand-written policies never fail.
    fn take_error(&mut self) -> Option<PredictError> {
        None
    }
}

/// A hand-written policy whose destination map `D'` (Eq. 7) labels states for the U-Net: the
/// label stream's teacher.
pub trait Teacher: Policy {
    /// Brings the policy's distance maps up to date with `map`; calling it again for the same
    /// step changes nothing (the move of [`Policy::act`] then uses them).
    fn compute(&mut self, map: &MentalMap);
    /// `D'` of the last [`Teacher::compute`], into `out` (`rows * cols`).
    fn destination_map(&self, map: &MentalMap, out: &mut [f32]);
}

impl Teacher for Weighted {
    fn compute(&mut self, map: &MentalMap) {
        Weighted::compute(self, map);
    }

    fn destination_map(&self, map: &MentalMap, out: &mut [f32]) {
        Weighted::destination_map(self, map, out);
    }
}

/// The move to the traversable neighbour (`M_O > 0`) with the smallest `score` (a number, or
/// a tuple compared lexicographically); ties, and
/// the case where every score is infinite, go to the first in action order. Moves into known
/// walls are never chosen; if every neighbour is a known wall (impossible on a connected map),
/// the first action is returned.
pub fn best_neighbour<K: PartialOrd + Copy>(map: &MentalMap, score: impl Fn(usize) -> K) -> Action {
    let mut best: Option<(Action, K)> = None;
    for (action, i) in map.neighbours(map.agent_index()) {
        let s = score(i);
        if best.is_none_or(|(_, b)| s < b) {
            best = Some((action, s));
        }
    }
    best.map_or(Action::ALL[0], |(action, _)| action)
}

/// The greedy policy `pi_G`: towards the nearest known target if there is one (`D_T`), else
/// towards the nearest unobserved cell (`D_U`).
#[derive(Clone, Debug, Default)]
pub struct Greedy {
    distances: DistanceMap,
}

impl Greedy {
    /// A greedy policy.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Policy for Greedy {
    fn name(&self) -> String {
        "greedy".into()
    }

    fn act(&mut self, map: &MentalMap) -> Action {
        if map.has_known_targets() {
            self.distances.targets(map);
        } else {
            self.distances.unobserved(map);
        }
        let d = &self.distances;
        best_neighbour(map, |i| d.term(i))
    }
}

/// The random policy: a step action drawn uniformly at every step, from the episode's own
/// policy stream (the same episode seed, the same walk): the floor every learned policy must
/// clear.
#[derive(Clone, Debug)]
pub struct RandomPolicy {
    rng: EpisodeRng,
}

impl Default for RandomPolicy {
    fn default() -> Self {
        Self {
            rng: episode_rng(0, Stream::Policy),
        }
    }
}

impl RandomPolicy {
    /// A random policy; [`Policy::reset`] seeds it for each episode.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Policy for RandomPolicy {
    fn name(&self) -> String {
        "random".into()
    }

    fn reset(&mut self, episode_seed: u64) {
        self.rng = episode_rng(episode_seed, Stream::Policy);
    }

    fn act(&mut self, _map: &MentalMap) -> Action {
        Action::ALL[self.rng.random_range(0..Action::ALL.len())]
    }
}

/// The weights of Eq. 3.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weights {
    /// `w_t`, on the target distance `D_T`.
    pub target: f32,
    /// `w_u`, on the unobserved distance `D_U`.
    pub unobserved: f32,
    /// `w_p`, on the path history `M_P`.
    pub path: f32,
}

impl Weights {
    /// Eqs. 4-6: `theta > 0` favours exploitation (targets), `theta < 0` exploration.
    pub fn from_theta(theta: f32) -> Self {
        Self {
            // Eq. 4
            target: if theta >= 0.0 { 1.0 + theta } else { 1.0 },
            // Eq. 5
            unobserved: if theta >= 0.0 { 1.0 } else { 1.0 - theta },
            // Eq. 6
            path: 1.0,
        }
    }
}

/// The weighted policy `pi_W`: towards smaller `D = w_t D_T + w_u D_U + w_p M_P` (Eq. 3).
#[derive(Clone, Debug)]
pub struct Weighted {
    theta: f32,
    weights: Weights,
    target_distance: DistanceMap,
    unobserved_distance: DistanceMap,
}

impl Weighted {
    /// The weighted policy with the weights of Eqs. 4-6 for `theta`.
    pub fn new(theta: f32) -> Self {
        Self {
            theta,
            weights: Weights::from_theta(theta),
            target_distance: DistanceMap::new(),
            unobserved_distance: DistanceMap::new(),
        }
    }

    /// The exploration/exploitation parameter.
    pub fn theta(&self) -> f32 {
        self.theta
    }

    /// The weights in use.
    pub fn weights(&self) -> Weights {
        self.weights
    }

    /// Recomputes `D_T` and `D_U` for the map (done by [`Policy::act`]).
    pub fn compute(&mut self, map: &MentalMap) {
        self.target_distance.targets(map);
        self.unobserved_distance.unobserved(map);
    }

    /// Eq. 3 at one cell, from the last [`Weighted::compute`]: infinite where a map with a
    /// source cannot reach the cell.
    #[inline]
    pub fn combined_at(&self, map: &MentalMap, index: usize) -> f32 {
        combine_terms(
            self.weights,
            self.target_distance.term(index),
            self.unobserved_distance.term(index),
            map.path()[index],
        )
    }

    /// Eq. 3 over the whole grid into `out` (`rows * cols`), from the last compute.
    pub fn combined(&self, map: &MentalMap, out: &mut [f32]) {
        let w = self.weights;
        let terms = self.target_distance.terms().zip(self.unobserved_distance.terms());
        for ((o, (t, u)), &p) in out.iter_mut().zip(terms).zip(map.path()) {
            *o = combine_terms(w, t, u, p);
        }
    }

    /// The destination map `D'` of Eq. 7 for the last compute, into `out` (`rows * cols`).
    pub fn destination_map(&self, map: &MentalMap, out: &mut [f32]) {
        self.combined(map, out);
        for (v, &o) in out.iter_mut().zip(map.occupancy()) {
            *v = destination_value(o, *v);
        }
    }

    /// The `D_T` of the last compute.
    pub fn target_distance(&self) -> &DistanceMap {
        &self.target_distance
    }

    /// The `D_U` of the last compute.
    pub fn unobserved_distance(&self) -> &DistanceMap {
        &self.unobserved_distance
    }
}

/// Eq. 3 at one cell: `w_t D_T + w_u D_U + w_p M_P`, where a zero term (no source, or the
/// source itself) adds nothing even with an infinite weight product elsewhere.
#[inline]
pub fn combine_terms(w: Weights, target: f32, unobserved: f32, path: f32) -> f32 {
    let mut d = w.path * path;
    if target != 0.0 {
        d += w.target * target;
    }
    if unobserved != 0.0 {
        d += w.unobserved * unobserved;
    }
    d
}

/// Eq. 7 at one cell: `0` where `M_O = 0` (WALL), else `1 / (D + 1)` (0 where `D` is
/// infinite).
#[inline]
pub fn destination_value(occupancy: f32, combined: f32) -> f32 {
    if occupancy == 0.0 {
        0.0
    } else {
        1.0 / (combined + 1.0)
    }
}

impl Policy for Weighted {
    fn name(&self) -> String {
        format!("weighted:{}", self.theta)
    }

    fn act(&mut self, map: &MentalMap) -> Action {
        self.compute(map);
        best_neighbour(map, |i| self.combined_at(map, i))
    }
}
