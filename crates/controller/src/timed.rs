//! Where an evaluation's time goes: a [`Predictor`] wrapper that counts and times its batches
//! by size (`eval` prints its report on stderr).

use crate::input::InputSpec;
use crate::predictor::Predictor;
use gridnav_teachers::PredictError;
use std::time::Instant;

/// The batch-size ranges of [`TimedPredictor::report`], by their upper bounds 1, 3, 7, 15,
/// 31, 63 and any.
const RANGES: [&str; 7] = ["1", "2-3", "4-7", "8-15", "16-31", "32-63", "64+"];

/// A predictor that counts its batches by size and times them.
pub struct TimedPredictor<'a> {
    inner: &'a mut dyn Predictor,
    /// By batch-size range ([`RANGES`]): batches, samples, seconds.
    buckets: [(usize, usize, f64); 7],
}

impl<'a> TimedPredictor<'a> {
    /// Times `inner`.
    pub fn new(inner: &'a mut dyn Predictor) -> Self {
        Self {
            inner,
            buckets: [(0, 0, 0.0); 7],
        }
    }

    /// Samples predicted and seconds spent so far.
    pub fn totals(&self) -> (usize, f64) {
        (
            self.buckets.iter().map(|b| b.1).sum(),
            self.buckets.iter().map(|b| b.2).sum(),
        )
    }

    /// One paragraph: the forward-pass samples (one per decision that needed the network:
    /// a settled input's needs none), the time in the model, and per batch-size range the
    /// batches, samples and milliseconds per sample.
    pub fn report(&self) -> String {
        let (samples, seconds) = self.totals();
        let mut text = format!(
            "nn: {samples} forward passes, {seconds:.1} s in the U-Net ({:.1} ms each); by batch size:",
            1e3 * seconds / samples.max(1) as f64
        );
        for (range, &(batches, n, secs)) in RANGES.iter().zip(&self.buckets) {
            if batches > 0 {
                text += &format!(
                    " {range}: {batches} batches, {n} samples, {:.1} ms/sample, {secs:.1} s;",
                    1e3 * secs / n as f64
                );
            }
        }
        text
    }
}

impl Predictor for TimedPredictor<'_> {
    fn name(&self) -> String {
        self.inner.name()
    }

    fn predict(
        &mut self,
        inputs: &[f32],
        batch: usize,
        rows: usize,
        cols: usize,
        out: &mut [f32],
    ) -> Result<(), PredictError> {
        let start = Instant::now();
        let result = self.inner.predict(inputs, batch, rows, cols, out);
        let bucket = (usize::BITS - batch.max(1).leading_zeros()) as usize - 1;
        let b = &mut self.buckets[bucket.min(RANGES.len() - 1)];
        b.0 += 1;
        b.1 += batch;
        b.2 += start.elapsed().as_secs_f64();
        result
    }

    fn input_spec(&self) -> InputSpec {
        self.inner.input_spec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::teacher_predictor::TeacherPredictor;

    #[test]
    fn batches_are_counted_in_their_size_range() {
        let mut inner = TeacherPredictor::new(1.0);
        let mut timed = TimedPredictor::new(&mut inner);
        let (rows, cols) = (4, 4);
        let n = rows * cols;
        for batch in [1, 2, 3, 64, 100] {
            let inputs = vec![0.5; batch * gridnav_agent::INPUT_CHANNELS * n];
            let mut out = vec![0.0; batch * n];
            timed.predict(&inputs, batch, rows, cols, &mut out).unwrap();
        }
        assert_eq!(timed.totals().0, 170);
        let report = timed.report();
        assert!(report.starts_with("nn: 170 forward passes"), "{report}");
        assert!(report.contains(" 1: 1 batches, 1 samples"), "{report}");
        assert!(report.contains(" 2-3: 2 batches, 5 samples"), "{report}");
        assert!(report.contains(" 64+: 2 batches, 164 samples"), "{report}");
        assert!(!report.contains("4-7"), "{report}");
    }
}
