//! The network's input layers: the paper's six ([`MentalMap::write_input`]), or the six and
//! a seventh that carries the evidence Bayes' rule has gathered about each detection, for
//! students of the teachers that tell targets apart (`bayes:COST`), whose labels depend on
//! misses that no paper layer holds.
//!
//! The seventh layer `C_T` is each detected cell's standing among the candidates for the
//! true target: with `p` its posterior among the detected cells (Eqs. 1-2, Bayes' rule,
//! [`Evidence`]) and `p_best` the likeliest one's, `C_T = 1 - ln(p_best / p) / ln(1 / p_min)`
//! for a candidate (`p >= p_min`, `p_min` = [`BAYES_THRESHOLD`], 0.01), 0 for a cell that is
//! not one (nothing detected, ruled out, or below `p_min`). So the likeliest candidate is 1,
//! the others fall linearly in log odds, and `bayes:COST`'s head start of a candidate is
//! `COST * ln(1 / p_min) * (1 - C_T)`. (A plain posterior layer, tried first, left the
//! network to find out from values around 0.1 whether any candidate is left, the switch
//! that turns every unobserved cell's label from near 0 to 1; a fine-tune stalled at a
//! validation loss of 0.19 there: docs/experiments.md.)

use crate::evidence::BAYES_THRESHOLD;
use crate::evidence::Evidence;
use crate::mental_map::{INPUT_CHANNELS, InputScaling, MentalMap};
use gridnav_env::DetectionConfig;
use serde::{Deserialize, Serialize};

/// Which layers the network sees, recorded in a model's checkpoint.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InputLayers {
    /// The paper's six: `[M_O, M_P, M_t1, M_t2, M_T, M_A]`.
    #[default]
    Paper,
    /// The six and `C_T`: each detected cell's standing among the candidates for the true
    /// target (Bayes' rule over Eqs. 1-2; the module's documentation), 1 for the likeliest, 0
    /// for a cell that is not a candidate.
    Evidence,
}

/// The seventh layer's name.
pub const EVIDENCE_LAYER: &str = "C_T";

/// `ln(1 / p_min)`: the log odds over which a candidate's standing falls from 1 to 0.
pub fn standing_span() -> f64 {
    (1.0 / f64::from(BAYES_THRESHOLD)).ln()
}

impl InputLayers {
    /// The number of layers (the U-Net's input channels).
    pub fn channels(self) -> usize {
        match self {
            InputLayers::Paper => INPUT_CHANNELS,
            InputLayers::Evidence => INPUT_CHANNELS + 1,
        }
    }

    /// The layers for a model of `channels` input channels: 6 the paper's, 7 with evidence.
    pub fn for_channels(channels: usize) -> Option<Self> {
        [InputLayers::Paper, InputLayers::Evidence]
            .into_iter()
            .find(|l| l.channels() == channels)
    }

    /// The name in configs and manifests (`paper`, `evidence`).
    pub fn name(self) -> &'static str {
        match self {
            InputLayers::Paper => "paper",
            InputLayers::Evidence => "evidence",
        }
    }
}

impl std::fmt::Display for InputLayers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Writes one episode's network inputs, step by step: the mental map's six layers and, for
/// [`InputLayers::Evidence`], `C_T` from the evidence it gathers. Call
/// [`InputWriter::observe`] once per step (every step: the evidence counts each step's misses),
/// then [`InputWriter::write`]. Reuses its buffers: after the first step it allocates nothing.
#[derive(Clone, Debug)]
pub struct InputWriter {
    layers: InputLayers,
    evidence: Option<Evidence>,
}

impl InputWriter {
    /// A writer of `layers`, with the detection scenario's curves.
    pub fn new(layers: InputLayers) -> Self {
        Self::with_detection(layers, DetectionConfig::default())
    }

    /// A writer of `layers` for a scenario's detection curves.
    pub fn with_detection(layers: InputLayers, detection: DetectionConfig) -> Self {
        Self {
            layers,
            // The candidates as `bayes:COST` takes them.
            evidence: (layers == InputLayers::Evidence).then(|| Evidence::new(BAYES_THRESHOLD, detection)),
        }
    }

    /// The layers written.
    pub fn layers(&self) -> InputLayers {
        self.layers
    }

    /// Forgets the episode.
    pub fn reset(&mut self) {
        if let Some(e) = &mut self.evidence {
            e.reset();
        }
    }

    /// Takes in this step's observation, as the mental map holds it (once per step).
    pub fn observe(&mut self, map: &MentalMap) {
        if let Some(e) = &mut self.evidence {
            e.observe(map);
        }
    }

    /// Writes the input of `map` into `out` (`[channels, rows, cols]`), `M_P` and `M_T`
    /// scaled as `scaling` says; `C_T` from the evidence observed so far.
    pub fn write(&self, map: &MentalMap, out: &mut [f32], scaling: InputScaling) {
        let n = map.len();
        assert_eq!(
            out.len(),
            self.layers.channels() * n,
            "input buffer must hold channels x rows x cols values"
        );
        map.write_input(&mut out[..INPUT_CHANNELS * n], scaling);
        if let Some(e) = &self.evidence {
            write_standing(e, map.detections(), &mut out[INPUT_CHANNELS * n..]);
        }
    }
}

/// `C_T` into `out` (`[rows, cols]`): each candidate's standing, 0 elsewhere.
fn write_standing(evidence: &Evidence, targets: &[f32], out: &mut [f32]) {
    out.fill(0.0);
    let llr = evidence.log_likelihood_ratios();
    if llr.len() != targets.len() {
        return; // nothing observed yet: no evidence, no detection
    }
    let candidates = evidence.candidates(targets, evidence.normaliser(targets));
    let best = evidence.best(candidates.clone());
    let span = standing_span();
    for i in candidates {
        // Posteriors sum to 1, so a second candidate at p_min leaves the best below 1 and
        // every standing above 0; the floor keeps a candidate distinct from none.
        out[i] = ((1.0 - (best - llr[i]) / span) as f32).max(f32::MIN_POSITIVE);
    }
}
