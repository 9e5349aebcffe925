//! A teacher that tells targets apart: weighted theta = 1 (Eq. 3) whose known targets are only
//! the detected cells that may still be the true one, by Bayes' rule over Eqs. 1-2
//! ([`gridnav_agent`]): those whose posterior is below `threshold` are left out of `D_T`'s
//! sources (so a cell ruled out is, and a lone detected cell that is not ruled out is kept).
//! Far away, and in FOREST, a false alarm is the likelier to be detected, so a detection
//! there counts against the cell. Evidence gathered before a cell's first detection counts as
//! well. Threshold 0 is the teacher, step for step. (Counting the targets not detected yet in
//! the denominator, each at odds 1, drops a lone early detection and was worse on
//! `detection-val`: docs/experiments.md.)

use crate::policy::{Policy, Teacher, Weights, best_neighbour, combine_terms, destination_value};
use gridnav_agent::DistanceMap;
use gridnav_agent::Evidence;
use gridnav_agent::MentalMap;
use gridnav_env::{Action, DetectionConfig};

/// Weighted theta = 1 with the targets that Bayes' rule has not ruled out.
#[derive(Clone, Debug)]
pub struct Belief {
    weights: Weights,
    evidence: Evidence,
    /// Steps of `D_T` per unit of log posterior odds against the likeliest candidate
    /// ([`Belief::with_cost`]); 0: every candidate at its plain distance.
    cost: f32,
    /// The candidates of the last compute with their head starts, reused.
    sources: Vec<(u32, usize)>,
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
            weights: Weights::from_theta(1.0),
            evidence: Evidence::new(threshold, detection),
            cost: 0.0,
            sources: Vec::new(),
            computed: None,
            target_distance: DistanceMap::new(),
            unobserved_distance: DistanceMap::new(),
        }
    }

    /// Weighs the candidates by their posterior as well: each detected cell in the running
    /// is `cost * ln(p_best / p)` steps farther in `D_T` than it is (`p` its posterior,
    /// `p_best` the likeliest candidate's), so a doubtful detection draws the agent only
    /// when it is much nearer than a likely one. The detection scenario's curves.
    pub fn with_cost(threshold: f32, cost: f32) -> Self {
        Self::new(threshold).weighed(cost)
    }

    /// This policy with its candidates weighed by their posterior, `cost` steps of `D_T`
    /// per unit of log posterior odds ([`Belief::with_cost`]).
    pub fn weighed(self, cost: f32) -> Self {
        Self { cost, ..self }
    }

    /// The posterior threshold.
    pub fn threshold(&self) -> f32 {
        self.evidence.threshold()
    }

    /// The evidence gathered so far this episode.
    pub fn evidence(&self) -> &Evidence {
        &self.evidence
    }

    /// The log-likelihood ratio of each cell (row-major).
    pub fn log_likelihood_ratios(&self) -> &[f64] {
        self.evidence.log_likelihood_ratios()
    }
}

impl Policy for Belief {
    fn name(&self) -> String {
        if self.cost > 0.0 {
            format!("bayes:{}", self.cost)
        } else {
            format!("belief:{}", self.evidence.threshold())
        }
    }

    fn reset(&mut self, _episode_seed: u64) {
        self.evidence.reset();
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
        self.evidence.observe(map);
        let targets = map.detections();
        // Every detected cell ruled out: none is the true target, so (above threshold 0) all
        // are dropped and the policy explores.
        let normaliser = self.evidence.normaliser(targets);
        let evidence = &self.evidence;
        if self.cost > 0.0 {
            let llr = evidence.log_likelihood_ratios();
            self.sources.clear();
            let candidates = evidence.candidates(targets, normaliser);
            let best = evidence.best(candidates.clone());
            let cost = f64::from(self.cost);
            self.sources
                .extend(candidates.map(|i| (((best - llr[i]) * cost).round() as u32, i)));
            self.target_distance
                .compute_with_offsets(map.padded(), map.bfs_template(), &mut self.sources);
        } else {
            self.target_distance
                .compute(map.padded(), map.bfs_template(), |i| {
                    evidence.in_running(targets, i, normaliser)
                });
        }
        self.unobserved_distance.unobserved(map);
    }

    fn destination_map(&self, map: &MentalMap, out: &mut [f32]) {
        let (w, t, u) = (self.weights, &self.target_distance, &self.unobserved_distance);
        for (i, (o, &occupancy)) in out.iter_mut().zip(map.occupancy()).enumerate() {
            *o = destination_value(occupancy, combine_terms(w, t.term(i), u.term(i), map.path()[i]));
        }
    }
}
