//! The seam between a policy and a network (SPEC 9): the [`Predictor`] trait that maps the
//! mental map's input layers to a destination map, and its error type. Nothing here knows
//! burn: the U-Net implements [`Predictor`] in `gridnav-trainer`; the flawless stand-in is
//! [`crate::teacher_predictor::TeacherPredictor`].

use crate::input::InputSpec;
use gridnav_teachers::PredictError;

/// Something that maps network inputs to destination maps: the U-Net, or a stand-in.
pub trait Predictor {
    /// A short name for tables.
    fn name(&self) -> String;
    /// Predicts a batch. `inputs` is `[batch, channels, rows, cols]` row-major, `channels`
    /// those of [`Predictor::input_spec`] (the layout of [`crate::input::InputWriter`]); `out`
    /// receives `[batch, rows, cols]`, values in
    /// `[0, 1]`, higher meaning "go there". An error leaves `out` unspecified.
    fn predict(
        &mut self,
        inputs: &[f32],
        batch: usize,
        rows: usize,
        cols: usize,
        out: &mut [f32],
    ) -> Result<(), PredictError>;
    /// The input the predictor expects (its layers, their scaling, what the computed ones are
    /// computed with): the paper's six layers, unscaled, unless it says otherwise.
    fn input_spec(&self) -> InputSpec {
        InputSpec::default()
    }
}
