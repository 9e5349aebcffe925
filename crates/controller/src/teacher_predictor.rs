//! The flawless predictor (`nn-perfect`): the teacher's destination map computed from the
//! network's own input layers, to show what the NN policy's controller does when every
//! prediction is right. For the seven layers with `C_T`, `bayes:COST`'s map from them: the
//! proof that those layers carry everything its labels depend on.

use crate::input::standing_span;
use crate::input::{InputLayers, InputSpec};
use crate::predictor::Predictor;
use gridnav_agent::{BLOCKED, DistanceMap, Padded, UNREACHABLE};
use gridnav_agent::{INPUT_CHANNELS, UNOBSERVED};
use gridnav_teachers::PredictError;
use gridnav_teachers::{Weights, combine_terms, destination_value};

/// A flawless stand-in for the U-Net: the teacher's own destination map `D'` (the weighted
/// policy's Eq. 3 and Eq. 7), computed from the input layers. With it, `NnPolicy` shows what
/// the controller does when every prediction is right: the mark that training aims at.
#[derive(Clone, Debug)]
pub struct TeacherPredictor {
    weights: Weights,
    theta: f32,
    targets: DistanceMap,
    unobserved: DistanceMap,
    template: Vec<u32>,
    /// `bayes:COST`'s cost, reading the standing layer `C_T`; `None`: the weighted teacher.
    bayes: Option<f32>,
    /// The candidates of the last sample with their head starts, reused.
    sources: Vec<(u32, usize)>,
}

impl TeacherPredictor {
    /// The teacher with the weights of `theta` (the paper trains on theta = 1).
    pub fn new(theta: f32) -> Self {
        Self {
            weights: Weights::from_theta(theta),
            theta,
            targets: DistanceMap::new(),
            unobserved: DistanceMap::new(),
            template: Vec::new(),
            bayes: None,
            sources: Vec::new(),
        }
    }

    /// `bayes:COST`'s map from the seven layers with `C_T` ([`InputLayers::Standing`]): the
    /// candidates are the cells with `C_T > 0`, each `COST * ln(1 / p_min) * (1 - C_T)`
    /// steps farther in `D_T` (`COST * ln(p_best / p)`, as [`gridnav_teachers::Belief::with_cost`]
    /// computes it from its own evidence), theta = 1's weights.
    pub fn bayes(cost: f32) -> Self {
        Self {
            bayes: Some(cost),
            ..Self::new(1.0)
        }
    }
}

impl Predictor for TeacherPredictor {
    fn name(&self) -> String {
        match self.bayes {
            // The names of `PolicySpec::NnPerfect`.
            Some(cost) => format!("nn-perfect:bayes:{cost}"),
            None if self.theta == 1.0 => "nn-perfect".into(),
            None => format!("nn-perfect:weighted:{}", self.theta),
        }
    }

    fn input_spec(&self) -> InputSpec {
        let layers = if self.bayes.is_some() {
            InputLayers::Standing
        } else {
            InputLayers::Paper
        };
        InputSpec::new(layers, gridnav_agent::InputScaling::RAW)
    }

    fn predict(
        &mut self,
        inputs: &[f32],
        batch: usize,
        rows: usize,
        cols: usize,
        out: &mut [f32],
    ) -> Result<(), PredictError> {
        let n = rows * cols;
        let shape = Padded { rows, cols };
        let channels = self.input_spec().channels();
        for b in 0..batch {
            let layers = &inputs[b * channels * n..(b + 1) * channels * n];
            let (occupancy, path, targets) = (&layers[..n], &layers[n..2 * n], &layers[4 * n..5 * n]);
            self.template.clear();
            self.template.resize(shape.len(), BLOCKED);
            for (i, &o) in occupancy.iter().enumerate() {
                if o > 0.0 {
                    self.template[shape.pad(i)] = UNREACHABLE;
                }
            }
            match self.bayes {
                Some(cost) => {
                    let standing = &layers[INPUT_CHANNELS * n..(INPUT_CHANNELS + 1) * n];
                    let span = standing_span() * f64::from(cost);
                    self.sources.clear();
                    self.sources.extend(
                        (0..n)
                            .filter(|&i| standing[i] > 0.0)
                            .map(|i| (((1.0 - f64::from(standing[i])) * span).round() as u32, i)),
                    );
                    self.targets
                        .compute_with_offsets(shape, &self.template, &mut self.sources);
                }
                None => self.targets.compute(shape, &self.template, |i| targets[i] > 0.0),
            }
            self.unobserved
                .compute(shape, &self.template, |i| occupancy[i] == UNOBSERVED);
            let terms = self.targets.terms().zip(self.unobserved.terms());
            for (i, (t, u)) in terms.enumerate() {
                let d = combine_terms(self.weights, t, u, path[i]);
                out[b * n + i] = destination_value(occupancy[i], d);
            }
        }
        Ok(())
    }
}
