//! What an inference convolution does to its output while the output is still in cache: the
//! residual addition and the ReLU that follow most of the U-Net's convolutions once their
//! BatchNorms are folded in (`relu(conv(x))`, and a ResNet block's `relu(conv(x) + identity)`).
//! Fused, they cost no pass of their own over the activations and no tensor of their own.

use rayon::prelude::*;

/// `y <- relu(y + residual)`, either part optional, on a convolution's output.
#[derive(Clone, Copy, Debug, Default)]
pub struct Epilogue<'a> {
    /// Added element by element: a tensor of the output's shape, `[B, C_out, H', W']`, as a
    /// slice.
    pub residual: Option<&'a [f32]>,
    /// Whether `max(0, .)` follows.
    pub relu: bool,
}

impl Epilogue<'_> {
    /// Nothing: the convolution's output as it is.
    pub const NONE: Epilogue<'static> = Epilogue {
        residual: None,
        relu: false,
    };

    /// Whether it changes nothing.
    pub fn is_none(&self) -> bool {
        self.residual.is_none() && !self.relu
    }

    /// Applies it to `out`, the output's values from position `offset` on (of the whole
    /// output, `[B, C_out, H', W']` flattened); over every rayon thread if `parallel`.
    pub fn apply(&self, out: &mut [f32], offset: usize, parallel: bool) {
        if self.is_none() {
            return;
        }
        let residual = self.residual.map(|r| &r[offset..][..out.len()]);
        if parallel {
            const RUN: usize = 1 << 14;
            out.par_chunks_mut(RUN).enumerate().for_each(|(k, run)| {
                self.apply_run(run, residual.map(|r| &r[k * RUN..][..run.len()]));
            });
        } else {
            self.apply_run(out, residual);
        }
    }

    /// The element-wise work on one run of outputs and the residual's values at the same
    /// positions.
    fn apply_run(&self, out: &mut [f32], residual: Option<&[f32]>) {
        match (residual, self.relu) {
            (Some(r), true) => out.iter_mut().zip(r).for_each(|(y, &r)| *y = (*y + r).max(0.0)),
            (Some(r), false) => out.iter_mut().zip(r).for_each(|(y, &r)| *y += r),
            (None, true) => out.iter_mut().for_each(|y| *y = y.max(0.0)),
            (None, false) => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Serial and parallel, with and without a residual: `relu(y + r)` element by element,
    /// reading the residual at the output's own positions.
    #[test]
    fn applies_the_residual_at_the_outputs_positions_and_the_relu() {
        let n = 40_000;
        let y: Vec<f32> = (0..n).map(|i| (i % 7) as f32 - 3.0).collect();
        let r: Vec<f32> = (0..n).map(|i| (i % 5) as f32 - 2.5).collect();
        let offset = 1_000;
        for parallel in [false, true] {
            let mut out = y[offset..].to_vec();
            Epilogue {
                residual: Some(&r),
                relu: true,
            }
            .apply(&mut out, offset, parallel);
            for (i, v) in out.iter().enumerate() {
                assert_eq!(*v, (y[offset + i] + r[offset + i]).max(0.0));
            }
            let mut out = y.clone();
            Epilogue {
                residual: None,
                relu: true,
            }
            .apply(&mut out, 0, parallel);
            assert!(out.iter().zip(&y).all(|(o, v)| *o == v.max(0.0)));
            let mut out = y.clone();
            Epilogue::NONE.apply(&mut out, 0, parallel);
            assert_eq!(out, y);
        }
    }
}
