//! The network's input layers: the paper's six ([`MentalMap::write_input`]), or the six and
//! a seventh that carries the evidence Bayes' rule has gathered about each detection, for
//! students of the teachers that tell targets apart (`bayes:COST`), whose labels depend on
//! misses that no paper layer holds; a residual student's input adds a teacher's own `D'`
//! as its last layer. [`InputSpec`] says which, and is recorded with a model.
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

use gridnav_agent::BAYES_THRESHOLD;
use gridnav_agent::Evidence;
use gridnav_agent::{INPUT_CHANNELS, INPUT_LAYERS, InputScaling, MentalMap};
use gridnav_env::DetectionConfig;
use gridnav_teachers::Teacher;
use gridnav_teachers::TeacherSpec;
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
    /// for a cell that is not a candidate. Written `standing` (older configs and manifests:
    /// `evidence`).
    #[serde(alias = "evidence")]
    Standing,
}

/// The seventh layer's name.
pub const STANDING_LAYER: &str = "C_T";

/// `ln(1 / p_min)`: the log odds over which a candidate's standing falls from 1 to 0.
pub fn standing_span() -> f64 {
    (1.0 / f64::from(BAYES_THRESHOLD)).ln()
}

impl InputLayers {
    /// The number of layers (the U-Net's input channels).
    pub fn channels(self) -> usize {
        match self {
            InputLayers::Paper => INPUT_CHANNELS,
            InputLayers::Standing => INPUT_CHANNELS + 1,
        }
    }

    /// The layers for a model of `channels` input channels: 6 the paper's, 7 with `C_T`.
    pub fn for_channels(channels: usize) -> Option<Self> {
        [InputLayers::Paper, InputLayers::Standing]
            .into_iter()
            .find(|l| l.channels() == channels)
    }

    /// The name in configs and manifests (`paper`, `standing`).
    pub fn name(self) -> &'static str {
        match self {
            InputLayers::Paper => "paper",
            InputLayers::Standing => "standing",
        }
    }
}

impl std::fmt::Display for InputLayers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A model's input, recorded in its checkpoint's manifest: which layers in which order, how
/// `M_P` and `M_T` are scaled, and what the computed layers are computed with (the detection
/// curves and `p_min` of `C_T`; the teacher of a residual student's layer). Whoever feeds the
/// model builds its [`InputWriter`] from this, so a model is fed as it was trained.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputSpec {
    /// The paper's six layers, or those and `C_T`.
    pub layers: InputLayers,
    /// A residual student's last layer: the destination map `D'` this teacher computes on the
    /// mental map (the model adds its correction to it). `None`: no such layer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub teacher: Option<TeacherSpec>,
    /// The scaling of `M_P` and `M_T`.
    pub scaling: InputScaling,
    /// The detection curves `C_T` weighs detections and misses by (Eqs. 1-2), and a teacher
    /// layer that weighs evidence.
    #[serde(default)]
    pub detection: DetectionConfig,
    /// `C_T`'s `p_min`: the posterior below which a detected cell is no candidate.
    #[serde(default = "default_threshold")]
    pub threshold: f32,
    /// The level gate of a residual student whose label is known where the candidates stand
    /// level ([`InputSpec::level_gate_holds`]: its teacher layer `belief:p_min`, its label
    /// `bayes:COST`): where no candidate stands below the likeliest (`C_T` 0 or 1 in every
    /// cell, no candidate at all included), every head start `COST * ln(p_best / p)` is 0 and
    /// the label is the teacher layer itself, so the controller acts on that layer there and
    /// no forward pass is run ([`InputSpec::settled`]). The training stream sets it.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub level_gate: bool,
}

fn default_threshold() -> f32 {
    BAYES_THRESHOLD
}

impl Default for InputSpec {
    /// The paper's six layers, unscaled.
    fn default() -> Self {
        Self::new(InputLayers::Paper, InputScaling::RAW)
    }
}

impl InputSpec {
    /// `layers` scaled by `scaling`, `C_T` on the built-in detection curves at `p_min` 0.01,
    /// no teacher layer.
    pub fn new(layers: InputLayers, scaling: InputScaling) -> Self {
        Self {
            layers,
            teacher: None,
            scaling,
            detection: DetectionConfig::default(),
            threshold: BAYES_THRESHOLD,
            level_gate: false,
        }
    }

    /// Whether a student of `label` on this input has a label known where the candidates
    /// stand level ([`InputSpec::level_gate`]): the layers with `C_T`, the teacher layer
    /// `belief:p_min` and the label `bayes:COST`, all at `C_T`'s `p_min`, which `bayes:COST`
    /// takes at [`BAYES_THRESHOLD`].
    pub fn level_gate_holds(&self, label: TeacherSpec) -> bool {
        self.gate_input() && matches!(label, TeacherSpec::Bayes(_))
    }

    /// The input half of [`InputSpec::level_gate_holds`]: `C_T` at [`BAYES_THRESHOLD`] and
    /// the teacher layer `belief:p_min`.
    fn gate_input(&self) -> bool {
        self.layers == InputLayers::Standing
            && self.threshold == BAYES_THRESHOLD
            && self.teacher == Some(TeacherSpec::Belief(BAYES_THRESHOLD))
    }

    /// Refuses a manifest's [`InputSpec::level_gate`] on an input where it cannot be exact
    /// (another teacher layer or threshold, no `C_T`): there the controller would act on the
    /// teacher layer where the model's correction is needed. The label half of the condition
    /// (a `bayes:COST` label) is the training stream's, which sets the gate only then.
    pub fn check_level_gate(&self) -> Result<(), String> {
        if self.level_gate && !self.gate_input() {
            return Err(format!(
                "`level_gate` is set for an input ({}) on which it is not exact: it needs the standing layer C_T at p_min {BAYES_THRESHOLD} and the teacher layer belief:{BAYES_THRESHOLD}",
                self.describe()
            ));
        }
        Ok(())
    }

    /// The teacher layer of `input` (one sample, `[channels, rows, cols]`) where the label is
    /// known to be that layer ([`InputSpec::level_gate`]): with the gate, where no cell of
    /// `C_T` lies strictly between 0 and 1. `None` without the gate or where a candidate
    /// stands below the likeliest (the network's correction is needed).
    pub fn settled<'a>(&self, input: &'a [f32]) -> Option<&'a [f32]> {
        if !self.level_gate || self.layers != InputLayers::Standing {
            return None;
        }
        let teacher = self.teacher_channel()?;
        let n = input.len() / self.channels();
        let standing = &input[INPUT_CHANNELS * n..(INPUT_CHANNELS + 1) * n];
        let level = standing.iter().all(|&c| c <= 0.0 || c >= 1.0);
        level.then(|| &input[teacher * n..(teacher + 1) * n])
    }

    /// The spec of a model saved before manifests recorded it: its layers follow from its
    /// input channel count (6 the paper's, 7 with `C_T`), the rest from the defaults.
    pub fn for_channels(channels: usize, scaling: InputScaling) -> Option<Self> {
        InputLayers::for_channels(channels).map(|layers| Self::new(layers, scaling))
    }

    /// The number of input channels.
    pub fn channels(&self) -> usize {
        self.layers.channels() + usize::from(self.teacher.is_some())
    }

    /// The channel of the teacher layer, if there is one (the last).
    pub fn teacher_channel(&self) -> Option<usize> {
        self.teacher.map(|_| self.layers.channels())
    }

    /// The layers' names, in channel order (`M_O` ... `M_A`, `C_T`, `D'_weighted:1`).
    pub fn layer_names(&self) -> Vec<String> {
        let mut names: Vec<String> = INPUT_LAYERS.iter().map(ToString::to_string).collect();
        if self.layers == InputLayers::Standing {
            names.push(STANDING_LAYER.into());
        }
        if let Some(t) = self.teacher {
            names.push(format!("D'_{t}"));
        }
        names
    }

    /// A short text form for tables and errors: `paper`, `standing`, `standing+belief:0.01`.
    pub fn describe(&self) -> String {
        match self.teacher {
            Some(t) => format!("{}+{t}", self.layers),
            None => self.layers.to_string(),
        }
    }
}

/// Writes one episode's network inputs, step by step, as an [`InputSpec`] says: the mental
/// map's six layers and, where the spec has them, `C_T` from the evidence it gathers and a
/// teacher's `D'`. Call [`InputWriter::observe`] once per step (every step: the evidence
/// counts each step's misses), then [`InputWriter::write`]. Reuses its buffers: after the
/// first step it allocates nothing.
pub struct InputWriter {
    spec: InputSpec,
    evidence: Option<Evidence>,
    teacher: Option<Box<dyn Teacher + Send + Sync>>,
}

impl std::fmt::Debug for InputWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("InputWriter")
            .field("spec", &self.spec)
            .finish_non_exhaustive()
    }
}

impl InputWriter {
    /// The writer of a model's input.
    pub fn of(spec: &InputSpec) -> Self {
        Self {
            // The candidates as `bayes:COST` takes them.
            evidence: (spec.layers == InputLayers::Standing)
                .then(|| Evidence::new(spec.threshold, spec.detection.clone())),
            teacher: spec.teacher.map(|t| t.build(&spec.detection)),
            spec: spec.clone(),
        }
    }

    /// The input written.
    pub fn spec(&self) -> &InputSpec {
        &self.spec
    }

    /// The number of channels written.
    pub fn channels(&self) -> usize {
        self.spec.channels()
    }

    /// Forgets the episode (`seed`: the episode's, for a teacher layer that draws).
    pub fn reset(&mut self, seed: u64) {
        if let Some(e) = &mut self.evidence {
            e.reset();
        }
        if let Some(t) = &mut self.teacher {
            t.reset(seed);
        }
    }

    /// Takes in this step's observation, as the mental map holds it (once per step).
    pub fn observe(&mut self, map: &MentalMap) {
        if let Some(e) = &mut self.evidence {
            e.observe(map);
        }
    }

    /// Writes the input of `map` into `out` (`[channels, rows, cols]`), `M_P` and `M_T`
    /// scaled as the spec says; `C_T` from the evidence observed so far; a teacher layer
    /// computed on `map`.
    pub fn write(&mut self, map: &MentalMap, out: &mut [f32]) {
        let n = map.len();
        assert_eq!(
            out.len(),
            self.spec.channels() * n,
            "input buffer must hold channels x rows x cols values"
        );
        map.write_input(&mut out[..INPUT_CHANNELS * n], self.spec.scaling);
        let mut next = INPUT_CHANNELS * n;
        if let Some(e) = &self.evidence {
            write_standing(e, map.detections(), &mut out[next..next + n]);
            next += n;
        }
        if let Some(t) = &mut self.teacher {
            t.compute(map);
            t.destination_map(map, &mut out[next..next + n]);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The gated input of the shipped residual student.
    fn gated() -> InputSpec {
        InputSpec {
            teacher: Some(TeacherSpec::Belief(BAYES_THRESHOLD)),
            level_gate: true,
            ..InputSpec::new(InputLayers::Standing, InputScaling::RAW)
        }
    }

    /// A manifest that switches the level gate on for an input where it is not exact (a
    /// hand-edited or older one) is refused with one line; the shipped student's passes.
    #[test]
    fn a_level_gate_where_it_cannot_be_exact_is_refused() {
        gated().check_level_gate().unwrap();
        let wrong_teacher = InputSpec {
            teacher: Some(TeacherSpec::Weighted(1.0)),
            ..gated()
        };
        let wrong_threshold = InputSpec {
            threshold: 0.05,
            ..gated()
        };
        let no_standing = InputSpec {
            layers: InputLayers::Paper,
            ..gated()
        };
        for spec in [wrong_teacher, wrong_threshold, no_standing] {
            let e = spec.check_level_gate().unwrap_err();
            assert!(e.contains("`level_gate`") && !e.contains('\n'), "{e}");
        }
        let ungated = InputSpec {
            teacher: Some(TeacherSpec::Weighted(1.0)),
            level_gate: false,
            ..gated()
        };
        ungated.check_level_gate().unwrap();
    }
}
