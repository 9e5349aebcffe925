//! The network's input layers: the paper's six ([`MentalMap::write_input`]), or the six and
//! a seventh that carries the evidence Bayes' rule has gathered about each detection, for
//! students of the teachers that tell targets apart (`bayes:COST`), whose labels depend on
//! misses that no paper layer holds.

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
    /// The six and `P_T`: each detected cell's posterior of being the true target among the
    /// detected cells (Bayes' rule over Eqs. 1-2, [`Evidence`]), 0 where nothing was
    /// detected and where a miss ruled the cell out.
    Evidence,
}

/// The seventh layer's name.
pub const EVIDENCE_LAYER: &str = "P_T";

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
/// [`InputLayers::Evidence`], `P_T` from the evidence it gathers. Call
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
            // The threshold plays no part in the posteriors written.
            evidence: (layers == InputLayers::Evidence).then(|| Evidence::new(0.0, detection)),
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
    /// scaled as `scaling` says; `P_T` from the evidence observed so far.
    pub fn write(&self, map: &MentalMap, out: &mut [f32], scaling: InputScaling) {
        let n = map.len();
        assert_eq!(
            out.len(),
            self.layers.channels() * n,
            "input buffer must hold channels x rows x cols values"
        );
        map.write_input(&mut out[..INPUT_CHANNELS * n], scaling);
        if let Some(e) = &self.evidence {
            write_posteriors(e, map.targets(), &mut out[INPUT_CHANNELS * n..]);
        }
    }
}

/// `P_T` into `out` (`[rows, cols]`): each detected cell's posterior among the detected cells.
fn write_posteriors(evidence: &Evidence, targets: &[f32], out: &mut [f32]) {
    let llr = evidence.log_likelihood_ratios();
    if llr.len() != targets.len() {
        // Nothing observed yet: no evidence, no detection.
        out.fill(0.0);
        return;
    }
    let normaliser = evidence.normaliser(targets);
    for ((o, &t), &l) in out.iter_mut().zip(targets).zip(llr) {
        *o = if t > 0.0 {
            (l.exp() / normaliser) as f32
        } else {
            0.0
        };
    }
}
