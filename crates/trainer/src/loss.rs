//! The training loss: the SPEC's masked RMSE between the prediction and the teacher's `D'`
//! (SPEC 8), or the same RMSE between their logarithms, which weighs the small differences
//! between neighbouring cells far from every goal (where `D' = 1 / (D + 1)` is small and the
//! controller's walk still follows its ordering) as much as those near one.

use gridnav_unet::burn::prelude::*;
use serde::{Deserialize, Serialize};

/// Which loss a training run minimises (and its validation reports).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TrainLoss {
    /// SPEC 8: `sqrt(Σ mask (P - D')² / Σ mask)`.
    #[default]
    Rmse,
    /// `sqrt(Σ mask (ln max(P, floor) - ln max(D', floor))² / Σ mask)`: a relative error,
    /// `ln D' = -ln(D + 1)`, so that a neighbour one step nearer a goal differs by about
    /// `1 / (D + 1)` wherever it is. Cells with `D'` below `floor` (farther than `1 / floor -
    /// 1` steps, or unreachable: `D' = 0`) count as at `floor`.
    LogRmse {
        /// The smallest value compared, in (0, 1).
        floor: f64,
    },
}

impl TrainLoss {
    /// Why the loss's settings are invalid, if they are.
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            TrainLoss::Rmse => Ok(()),
            TrainLoss::LogRmse { floor } if floor > 0.0 && floor < 1.0 => Ok(()),
            TrainLoss::LogRmse { floor } => Err(format!("`loss.floor` = {floor} must be in (0, 1)")),
        }
    }

    /// The values the loss compares: `x` itself, or `ln max(x, floor)`. Shapes unchanged.
    pub fn compared(&self, x: Tensor<4>) -> Tensor<4> {
        match *self {
            TrainLoss::Rmse => x,
            TrainLoss::LogRmse { floor } => x.clamp_min(floor as f32).log(),
        }
    }

    /// The loss of `prediction` against `target` over the cells where `mask` is 1; all three
    /// `[B, 1, H, W]`, the result `[1]`.
    pub fn of(&self, prediction: Tensor<4>, target: Tensor<4>, mask: Tensor<4>) -> Tensor<1> {
        gridnav_unet::masked_rmse(self.compared(prediction), self.compared(target), mask)
    }
}

/// SPEC 8's masked RMSE (`gridnav_unet::masked_rmse`, the paper's training loss) of one
/// `prediction` `[rows, cols]` against the sample's `D'` and mask, computed by the same
/// tensor code as training.
pub fn sample_rmse(prediction: &[f32], sample: &gridnav_generator::Sample, rows: usize, cols: usize) -> f32 {
    let device = Device::flex();
    let tensor = |v: &[f32]| Tensor::<4>::from_data(TensorData::new(v.to_vec(), [1, 1, rows, cols]), &device);
    let loss = gridnav_unet::masked_rmse(tensor(prediction), tensor(&sample.target), tensor(&sample.mask));
    loss.into_data()
        .try_to_vec::<f32>()
        .ok()
        .and_then(|v| v.first().copied())
        .unwrap_or(f32::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;
    use gridnav_unet::burn::tensor::TensorData;

    fn tensor(values: &[f32]) -> Tensor<4> {
        Tensor::from_data(
            TensorData::new(values.to_vec(), [1, 1, 1, values.len()]),
            &Device::flex(),
        )
    }

    fn value(t: Tensor<1>) -> f32 {
        t.into_data().try_to_vec::<f32>().unwrap()[0]
    }

    /// The log loss is the RMSE of the logarithms over the mask, values below the floor
    /// counted at the floor; the plain one is SPEC 8's.
    #[test]
    fn the_losses_are_rmse_of_values_and_of_logarithms() {
        let (p, t, m) = (
            [0.5f32, 0.05, 0.001, 0.9],
            [0.25f32, 0.1, 0.0, 0.1],
            [1.0f32, 1.0, 1.0, 0.0],
        );
        let floor = 0.01f32;
        let log = |v: f32| v.max(floor).ln();
        let want_log = ((0..3).map(|i| (log(p[i]) - log(t[i])).powi(2)).sum::<f32>() / 3.0).sqrt();
        let want = ((0..3).map(|i| (p[i] - t[i]).powi(2)).sum::<f32>() / 3.0).sqrt();
        let loss = TrainLoss::LogRmse { floor: floor.into() };
        let got_log = value(loss.of(tensor(&p), tensor(&t), tensor(&m)));
        let got = value(TrainLoss::Rmse.of(tensor(&p), tensor(&t), tensor(&m)));
        assert!((got_log - want_log).abs() < 1e-5, "{got_log} against {want_log}");
        assert!((got - want).abs() < 1e-6, "{got} against {want}");
        // Far cells count: a prediction off by a factor of 2 at D' = 0.02 costs what it costs
        // at D' = 0.5 (ln 2), where the plain loss hardly sees the first.
        let (near, far) = (tensor(&[0.5]), tensor(&[0.02]));
        let one = tensor(&[1.0]);
        let log_near = value(loss.of(near.clone() * 2.0, near.clone(), one.clone()));
        let log_far = value(loss.of(far.clone() * 2.0, far.clone(), one.clone()));
        assert!((log_near - log_far).abs() < 1e-5 && (log_near - 2f32.ln()).abs() < 1e-5);
        assert!(value(TrainLoss::Rmse.of(far.clone() * 2.0, far, one)) < 0.03);
        assert!(TrainLoss::LogRmse { floor: 0.0 }.validate().is_err());
        assert!(TrainLoss::LogRmse { floor: 1.0 }.validate().is_err());
        assert!(loss.validate().is_ok());
    }
}
