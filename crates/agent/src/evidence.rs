//! Telling targets apart by Bayes' rule over Eqs. 1-2 (the belief teacher's evidence, and the
//! belief filter of the NN policy's input).
//!
//! Every step, each visible FREE cell's log-likelihood ratio of "the true target is here"
//! against "a false alarm is here" takes in what was seen: `ln(p_T / p_F)` if a target was
//! detected there this step, `ln((1 - p_T) / (1 - p_F))` if not, with `p_T` Eq. 1 and `p_F`
//! Eq. 2 at the cell's distance and terrain. Inside Eq. 1's certain radius a true target is
//! always detected, so a miss there rules the cell out for good (`-inf`). The posterior of a
//! detected cell `c` (one with `M_T > 0`) being the true target, if one of them is, is
//! `exp(llr_c) / sum_j exp(llr_j)` over the detected cells; a cell whose posterior is below
//! the threshold is out of the running.

use crate::mental_map::MentalMap;
use gridnav_env::{DetectionConfig, Terrain};

/// The posterior below which `bayes:COST` drops a detected cell (`belief:0.01`'s), and the
/// seventh input layer's floor.
pub const BAYES_THRESHOLD: f32 = 0.01;

/// The evidence of one episode: per cell, the log-likelihood ratio true target : false alarm
/// of what was seen there.
#[derive(Clone, Debug)]
pub struct Evidence {
    threshold: f32,
    detection: DetectionConfig,
    /// Per cell, the log-likelihood ratio (row-major).
    llr: Vec<f64>,
    /// `M_T` of the step before, to tell this step's detections.
    previous: Vec<f32>,
}

impl Evidence {
    /// Evidence that keeps detected cells with a posterior of at least `threshold`, for a
    /// scenario's detection curves.
    pub fn new(threshold: f32, detection: DetectionConfig) -> Self {
        Self {
            threshold,
            detection,
            llr: Vec::new(),
            previous: Vec::new(),
        }
    }

    /// The posterior threshold.
    pub fn threshold(&self) -> f32 {
        self.threshold
    }

    /// Forgets the episode.
    pub fn reset(&mut self) {
        self.llr.clear();
        self.previous.clear();
    }

    /// The log-likelihood ratio of each cell (row-major).
    pub fn log_likelihood_ratios(&self) -> &[f64] {
        &self.llr
    }

    /// Takes in this step's observation, as the mental map holds it: the FREE cells seen now
    /// (`M_R = 1`) and the detections (`M_T` grew). Call it once per step.
    pub fn observe(&mut self, map: &MentalMap) {
        let n = map.len();
        if self.llr.len() != n {
            self.llr = vec![0.0; n];
            self.previous = vec![0.0; n];
        }
        let agent = map.agent();
        let cols = map.cols();
        let (targets, recency) = (map.detections(), map.recency());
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

    /// `sum_j exp(llr_j)` over the detected cells of `targets` (`M_T`), at least the smallest
    /// positive float (every detected cell ruled out: none is the true target, so above
    /// threshold 0 all are dropped).
    pub fn normaliser(&self, targets: &[f32]) -> f64 {
        let sum: f64 = targets
            .iter()
            .zip(&self.llr)
            .filter(|(t, _)| **t > 0.0)
            .map(|(_, l)| l.exp())
            .sum();
        sum.max(f64::MIN_POSITIVE)
    }

    /// Whether detected cell `i` is still a candidate for the true target, `normaliser` from
    /// [`Evidence::normaliser`] of the same `targets`.
    pub fn in_running(&self, targets: &[f32], i: usize, normaliser: f64) -> bool {
        targets[i] > 0.0 && (self.llr[i].exp() / normaliser) as f32 >= self.threshold
    }

    /// The detected cells still in the running ([`Evidence::in_running`]), in index order.
    pub fn candidates<'a>(
        &'a self,
        targets: &'a [f32],
        normaliser: f64,
    ) -> impl Iterator<Item = usize> + Clone + 'a {
        (0..targets.len()).filter(move |&i| self.in_running(targets, i, normaliser))
    }

    /// The largest log-likelihood ratio among `candidates` (the likeliest one's; `-inf` for
    /// none).
    pub fn best(&self, candidates: impl Iterator<Item = usize>) -> f64 {
        candidates.map(|i| self.llr[i]).fold(f64::NEG_INFINITY, f64::max)
    }
}

/// The NN policy's belief filter (controller setting `belief=THRESHOLD`): a copy of the mental
/// map whose `M_T` holds only the detected cells still in the running, the map the network
/// sees and the controller acts on. With it the destination map the network is asked for is
/// the belief teacher's (weighted theta = 1 over the cells in the running), a function of
/// the six input layers it is given.
#[derive(Clone, Debug)]
pub struct BeliefFilter {
    evidence: Evidence,
    filtered: Option<MentalMap>,
}

impl BeliefFilter {
    /// The filter that keeps detected cells with a posterior of at least `threshold`.
    pub fn new(threshold: f32, detection: DetectionConfig) -> Self {
        Self {
            evidence: Evidence::new(threshold, detection),
            filtered: None,
        }
    }

    /// Forgets the episode.
    pub fn reset(&mut self) {
        self.evidence.reset();
    }

    /// Takes in this step's observation (call it once per step) and returns the filtered
    /// map. Reuses its buffers: after the first step it allocates nothing.
    pub fn filter(&mut self, map: &MentalMap) -> &MentalMap {
        self.evidence.observe(map);
        let filtered = match &mut self.filtered {
            Some(f) => {
                f.clone_from(map);
                f
            }
            slot => slot.insert(map.clone()),
        };
        let targets = map.detections();
        let normaliser = self.evidence.normaliser(targets);
        let evidence = &self.evidence;
        filtered.retain_targets(|i| evidence.in_running(targets, i, normaliser));
        filtered
    }

    /// The map of the last [`BeliefFilter::filter`] (none before the first).
    pub fn last(&self) -> Option<&MentalMap> {
        self.filtered.as_ref()
    }
}
