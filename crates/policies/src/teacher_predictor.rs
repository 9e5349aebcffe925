//! The flawless predictor (`nn-perfect`): the teacher's destination map computed from the
//! network's own input layers, to show what the NN policy's controller does when every
//! prediction is right.

use crate::distance::{BLOCKED, DistanceMap, Padded, UNREACHABLE};
use crate::mental_map::{INPUT_CHANNELS, UNOBSERVED};
use crate::policy::{Weights, combine_terms, destination_value};
use crate::predictor::{PredictError, Predictor};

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
        }
    }
}

impl Predictor for TeacherPredictor {
    fn name(&self) -> String {
        format!("nn-perfect:{}", self.theta)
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
        for b in 0..batch {
            let layers = &inputs[b * INPUT_CHANNELS * n..(b + 1) * INPUT_CHANNELS * n];
            let (occupancy, path, targets) = (&layers[..n], &layers[n..2 * n], &layers[4 * n..5 * n]);
            self.template.clear();
            self.template.resize(shape.len(), BLOCKED);
            for (i, &o) in occupancy.iter().enumerate() {
                if o > 0.0 {
                    self.template[shape.pad(i)] = UNREACHABLE;
                }
            }
            self.targets.compute(shape, &self.template, |i| targets[i] > 0.0);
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
