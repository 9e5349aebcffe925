//! A teacher that tells targets apart: weighted theta = 1 (Eq. 3) whose known targets are only
//! the detected cells that may still be the true one, by Bayes' rule over Eqs. 1-2.
//!
//! Every step, each visible FREE cell's log-likelihood ratio of "the true target is here"
//! against "a false alarm is here" takes in what was seen: `ln(p_T / p_F)` if a target was
//! detected there this step, `ln((1 - p_T) / (1 - p_F))` if not, with `p_T` Eq. 1 and `p_F`
//! Eq. 2 at the cell's distance and terrain. Inside Eq. 1's certain radius a true target is
//! always detected, so a miss there rules the cell out for good (`-inf`); far away, and in
//! FOREST, a false alarm is the likelier to be detected, so a detection there counts against
//! the cell. Evidence gathered before a cell's first detection counts as well. The posterior of
//! a detected cell `c` (one with `M_T > 0`) being the true target, if one of them is, is
//! `exp(llr_c) / sum_j exp(llr_j)` over the detected cells; those whose posterior is below
//! `threshold` are left out of `D_T`'s sources (so a cell ruled out is, and a lone detected
//! cell that is not ruled out is kept).
//! Threshold 0 is the teacher, step for step. (Counting the targets not detected yet in the
//! denominator, each at odds 1, drops a lone early detection and was worse on `detection-val`:
//! docs/experiments.md.)

use crate::distance::DistanceMap;
use crate::mental_map::MentalMap;
use crate::policy::{Policy, Teacher, Weights, best_neighbour, combine_terms, destination_value};
use gridnav_env::{Action, DetectionConfig, Terrain};

/// Weighted theta = 1 with the targets that Bayes' rule has not ruled out.
#[derive(Clone, Debug)]
pub struct Belief {
    threshold: f32,
    detection: DetectionConfig,
    weights: Weights,
    /// Per cell, the log-likelihood ratio true target : false alarm of what was seen there.
    llr: Vec<f64>,
    /// `M_T` of the step before, to tell this step's detections.
    previous: Vec<f32>,
    /// The step the evidence and distance maps were last brought up to: the map's episode,
    /// the agent's cell and its visit count (which grows every step).
    computed: Option<((u64, u64, u64), usize, f32)>,
    /// `D_T` over the detected cells still in the running.
    target_distance: DistanceMap,
    unobserved_distance: DistanceMap,
}

impl Belief {
    /// The policy that drops detected cells whose posterior of being the true target is
    /// below `threshold`, with the paper's detection curves (the `detection` scenario's).
    pub fn new(threshold: f32) -> Self {
        Self::with_detection(threshold, DetectionConfig::default())
    }

    /// The policy for a scenario's detection curves.
    pub fn with_detection(threshold: f32, detection: DetectionConfig) -> Self {
        Self {
            threshold,
            detection,
            weights: Weights::from_theta(1.0),
            llr: Vec::new(),
            previous: Vec::new(),
            computed: None,
            target_distance: DistanceMap::new(),
            unobserved_distance: DistanceMap::new(),
        }
    }

    /// The posterior threshold.
    pub fn threshold(&self) -> f32 {
        self.threshold
    }

    /// The log-likelihood ratio of each cell (row-major).
    pub fn log_likelihood_ratios(&self) -> &[f64] {
        &self.llr
    }

    /// Takes in this step's observation, as the mental map holds it: the FREE cells seen now
    /// (`M_R = 1`) and the detections (`M_T` grew).
    fn observe(&mut self, map: &MentalMap) {
        let n = map.len();
        if self.llr.len() != n {
            self.llr = vec![0.0; n];
            self.previous = vec![0.0; n];
        }
        let agent = map.agent();
        let cols = map.cols();
        let (targets, recency) = (map.targets(), map.recency());
        for i in 0..n {
            if recency[i] != 1.0 || i == map.agent_index() {
                continue;
            }
            let terrain = if map.meadow()[i] == 1.0 {
                Terrain::Meadow
            } else if map.forest()[i] == 1.0 {
                Terrain::Forest
            } else {
                continue; // no terrain: every target is detected, nothing to learn
            };
            let cell = gridnav_env::Pos::new(i / cols, i % cols);
            let d = cell.distance(agent);
            let p_true = self.detection.probability(true, Some(terrain), d);
            let p_false = self.detection.probability(false, Some(terrain), d);
            let detected = targets[i] > self.previous[i];
            if detected {
                self.llr[i] += (p_true / p_false).ln();
            } else if p_true >= 1.0 {
                self.llr[i] = f64::NEG_INFINITY;
            } else {
                self.llr[i] += ((1.0 - p_true) / (1.0 - p_false)).ln();
            }
        }
        self.previous.copy_from_slice(targets);
    }

    /// Whether detected cell `i` is still a candidate for the true target.
    fn in_running(&self, targets: &[f32], i: usize, normaliser: f64) -> bool {
        targets[i] > 0.0 && (self.llr[i].exp() / normaliser) as f32 >= self.threshold
    }
}

impl Policy for Belief {
    fn name(&self) -> String {
        format!("belief:{}", self.threshold)
    }

    fn reset(&mut self, _episode_seed: u64) {
        self.llr.clear();
        self.previous.clear();
        self.computed = None;
    }

    fn act(&mut self, map: &MentalMap) -> Action {
        Teacher::compute(self, map);
        let (w, t, u) = (self.weights, &self.target_distance, &self.unobserved_distance);
        best_neighbour(map, |i| combine_terms(w, t.term(i), u.term(i), map.path()[i]))
    }
}

impl Teacher for Belief {
    fn compute(&mut self, map: &MentalMap) {
        let a = map.agent_index();
        let step = (map.target_key(), a, map.path()[a]);
        if self.computed == Some(step) {
            return;
        }
        self.computed = Some(step);
        self.observe(map);
        let targets = map.targets();
        let normaliser: f64 = targets
            .iter()
            .zip(&self.llr)
            .filter(|(t, _)| **t > 0.0)
            .map(|(_, l)| l.exp())
            .sum();
        // Every detected cell ruled out: none is the true target, so (above threshold 0) all
        // are dropped and the policy explores.
        let normaliser = normaliser.max(f64::MIN_POSITIVE);
        let mut td = std::mem::take(&mut self.target_distance);
        {
            let this = &*self;
            td.compute(map.padded(), map.bfs_template(), |i| {
                this.in_running(targets, i, normaliser)
            });
        }
        self.target_distance = td;
        self.unobserved_distance.unobserved(map);
    }

    fn destination_map(&self, map: &MentalMap, out: &mut [f32]) {
        let (w, t, u) = (self.weights, &self.target_distance, &self.unobserved_distance);
        for (i, (o, &occupancy)) in out.iter_mut().zip(map.occupancy()).enumerate() {
            *o = destination_value(occupancy, combine_terms(w, t.term(i), u.term(i), map.path()[i]));
        }
    }
}
