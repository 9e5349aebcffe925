//! A square-kernel 2-D convolution as im2col and GEMM, forward and backward, on contiguous
//! NCHW `f32` slices.
//!
//! Samples go through in chunks whose im2col matrix fits [`COLUMN_BUDGET`]; within a chunk,
//! with `P = H' W'` output pixels per sample and `n` samples,
//!
//! - forward: `Y' [C_out, n P] = W [C_out, C_in k k] x cols [C_in k k, n P]`, then `Y'` is
//!   scattered to `[n, C_out, H', W']` (bias added on the way);
//! - weight gradient: `dW += dY' [C_out, n P] x colsᵀ`;
//! - input gradient: `dcols = Wᵀ x dY'`, then col2im adds each column back onto the input
//!   pixels it was read from;
//! - bias gradient: the row sums of `dY'`.
//!
//! One GEMM per chunk keeps the product's `n P` dimension in the thousands even in ResNet's
//! 2 x 2 and 4 x 4 stages, where a GEMM per sample (burn-flex's scheme) has 4 or 16 columns
//! and runs far from the machine's peak. The im2col and output buffers are reused from call
//! to call on each thread. [`forward`] and [`backward`] hand 3x3 stride-1 convolutions with
//! enough tiles to [`super::winograd`].

use super::epilogue::Epilogue;
use rayon::prelude::*;

use super::geometry::{ConvGeometry, ConvGradients, Wanted, check_lengths};
use super::matmul::{Accumulate, MatMut, MatRef, matmul};
use super::scratch::{COLUMNS, PRODUCT, Scratch};

/// The most `f32`s one chunk's im2col matrix may hold (4 MiB), unless [`MIN_COLUMNS`] needs
/// more: the `gemm` crate slows down by half and more once its right-hand matrix outgrows
/// the caches (measured on `64 x 576 x N` and `32 x 1152 x N` products, N = 512 to 8192).
pub const COLUMN_BUDGET: usize = 1 << 20;

/// The fewest columns a chunk's GEMM gets where the batch has them: narrower products (the
/// 2 x 2 and 4 x 4 stages, one sample at a time) leave the GEMM kernel idle.
pub const MIN_COLUMNS: usize = 512;

/// How im2col splits a batch into chunks, and which outputs a kernel tap reaches.
impl ConvGeometry {
    /// Samples per chunk: as many as [`COLUMN_BUDGET`] allows, at least one.
    fn samples_per_chunk(&self) -> usize {
        let by_budget = COLUMN_BUDGET / (self.patch_len() * self.out_plane()).max(1);
        let by_width = MIN_COLUMNS.div_ceil(self.out_plane().max(1));
        by_budget.max(by_width).clamp(1, self.batch.max(1))
    }

    /// The output indices `o < out_len` whose input index `o stride + tap - pad` falls inside
    /// `0..in_len`, as a range `lo..hi`.
    fn valid_outputs(&self, in_len: usize, out_len: usize, tap: usize) -> (usize, usize) {
        let s = self.stride;
        let lo = self.padding.saturating_sub(tap).div_ceil(s).min(out_len);
        let hi = (in_len + self.padding)
            .saturating_sub(tap)
            .div_ceil(s)
            .clamp(lo, out_len);
        (lo, hi)
    }

    /// The chunks of samples, as `(first, count)`.
    fn chunks(&self) -> impl Iterator<Item = (usize, usize)> {
        let step = self.samples_per_chunk();
        let batch = self.batch;
        (0..batch)
            .step_by(step)
            .map(move |first| (first, step.min(batch - first)))
    }
}

/// The convolution `y = W * x (+ b)` through im2col and GEMM, whatever the geometry (slices
/// and shapes as [`super::dispatch::forward`]).
pub(crate) fn forward(x: &[f32], weight: &[f32], bias: Option<&[f32]>, g: &ConvGeometry) -> Vec<f32> {
    forward_with(x, weight, bias, g, Epilogue::NONE)
}

/// [`forward`], then `epilogue` on each output plane as it is written.
pub(crate) fn forward_with(
    x: &[f32],
    weight: &[f32],
    bias: Option<&[f32]>,
    g: &ConvGeometry,
    epilogue: Epilogue,
) -> Vec<f32> {
    check_lengths(g, x, weight, bias);
    let p = g.out_plane();
    let mut y = vec![0.0; g.batch * g.channels_out * p];
    let mut columns = Scratch::take(&COLUMNS);
    let mut product = Scratch::take(&PRODUCT);
    for (first, count) in g.chunks() {
        let n = count * p;
        let cols = columns.get(g.patch_len() * n);
        im2col(x, g, first, count, cols);
        let yp = product.get(g.channels_out * n);
        matmul(
            MatMut::row_major(yp, g.channels_out, n),
            Accumulate::No,
            MatRef::row_major(weight, g.channels_out, g.patch_len()),
            MatRef::row_major(cols, g.patch_len(), n),
        );
        let out = &mut y[first * g.channels_out * p..(first + count) * g.channels_out * p];
        out.par_chunks_mut(p).enumerate().for_each(|(i, plane)| {
            let (s, c) = (i / g.channels_out, i % g.channels_out);
            let src = &yp[c * n + s * p..][..p];
            match bias {
                Some(b) => plane.iter_mut().zip(src).for_each(|(o, &v)| *o = v + b[c]),
                None => plane.copy_from_slice(src),
            }
            epilogue.apply(plane, (first * g.channels_out + i) * p, false);
        });
    }
    y
}

/// The gradients of [`forward`] that are `wanted`, through im2col and col2im whatever the
/// geometry (slices and shapes as [`super::dispatch::backward`]).
pub(crate) fn backward(
    x: &[f32],
    weight: &[f32],
    dy: &[f32],
    g: &ConvGeometry,
    wanted: Wanted,
) -> ConvGradients {
    let p = g.out_plane();
    let (co, patch) = (g.channels_out, g.patch_len());
    let mut grads = ConvGradients {
        input: wanted.input.then(|| vec![0.0; x.len()]),
        weight: wanted.weight.then(|| vec![0.0; weight.len()]),
        bias: wanted.bias.then(|| vec![0.0; co]),
    };
    if grads.input.is_some() || grads.weight.is_some() || grads.bias.is_some() {
        let mut columns = Scratch::take(&COLUMNS);
        let mut product = Scratch::take(&PRODUCT);
        for (first, count) in g.chunks() {
            let n = count * p;
            // dY' [C_out, n P]: the chunk's output gradient, channel-major.
            let dyp = product.get(co * n);
            dyp.par_chunks_mut(n).enumerate().for_each(|(c, row)| {
                for s in 0..count {
                    row[s * p..(s + 1) * p].copy_from_slice(&dy[((first + s) * co + c) * p..][..p]);
                }
            });
            let dyp = &*dyp;
            if let Some(db) = grads.bias.as_mut() {
                db.par_iter_mut()
                    .zip(dyp.par_chunks(n))
                    .for_each(|(d, row)| *d += row.iter().sum::<f32>());
            }
            let cols = columns.get(patch * n);
            if let Some(dw) = grads.weight.as_mut() {
                im2col(x, g, first, count, cols);
                let accumulate = if first == 0 {
                    Accumulate::No
                } else {
                    Accumulate::Yes
                };
                matmul(
                    MatMut::row_major(dw, co, patch),
                    accumulate,
                    MatRef::row_major(dyp, co, n),
                    MatRef::transposed(cols, n, patch),
                );
            }
            if let Some(dx) = grads.input.as_mut() {
                // The columns are spent: reuse them for dcols = Wᵀ dY'.
                matmul(
                    MatMut::row_major(cols, patch, n),
                    Accumulate::No,
                    MatRef::transposed(weight, patch, co),
                    MatRef::row_major(dyp, co, n),
                );
                col2im(cols, g, first, count, dx);
            }
        }
    }
    grads
}

/// Fills `cols` (`[C_in k k, count P]`, row `(c, kh, kw)`, column `(sample, y', x')`) with
/// the input pixels each output pixel of samples `first..first + count` reads, zero where
/// the window hangs over the padding.
fn im2col(x: &[f32], g: &ConvGeometry, first: usize, count: usize, cols: &mut [f32]) {
    let (k, ho, wo) = (g.kernel, g.out_height(), g.out_width());
    let p = ho * wo;
    let plane = g.in_plane();
    cols.par_chunks_mut(count * p).enumerate().for_each(|(row, dst)| {
        let (c, kh, kw) = (row / (k * k), (row / k) % k, row % k);
        let (y_lo, y_hi) = g.valid_outputs(g.height, ho, kh);
        let (x_lo, x_hi) = g.valid_outputs(g.width, wo, kw);
        for s in 0..count {
            let src = &x[((first + s) * g.channels_in + c) * plane..][..plane];
            let out = &mut dst[s * p..(s + 1) * p];
            out[..y_lo * wo].fill(0.0);
            out[y_hi * wo..].fill(0.0);
            for oy in y_lo..y_hi {
                let line = &mut out[oy * wo..(oy + 1) * wo];
                let src_row = &src[(oy * g.stride + kh - g.padding) * g.width..][..g.width];
                line[..x_lo].fill(0.0);
                line[x_hi..].fill(0.0);
                if g.stride == 1 {
                    let ix = x_lo + kw - g.padding;
                    line[x_lo..x_hi].copy_from_slice(&src_row[ix..ix + x_hi - x_lo]);
                } else {
                    for (ox, v) in line[x_lo..x_hi].iter_mut().enumerate() {
                        *v = src_row[(x_lo + ox) * g.stride + kw - g.padding];
                    }
                }
            }
        }
    });
}

/// The adjoint of [`im2col`]: writes into samples `first..first + count` of `dx`
/// (`[batch, C_in, H, W]`) the sum, over every column entry, of `dcols` at the input pixel
/// that entry was read from.
fn col2im(dcols: &[f32], g: &ConvGeometry, first: usize, count: usize, dx: &mut [f32]) {
    let (k, ho, wo) = (g.kernel, g.out_height(), g.out_width());
    let p = ho * wo;
    let n = count * p;
    let plane = g.in_plane();
    let ci = g.channels_in;
    dx[first * ci * plane..(first + count) * ci * plane]
        .par_chunks_mut(plane)
        .enumerate()
        .for_each(|(i, out)| {
            let (s, c) = (i / ci, i % ci);
            out.fill(0.0);
            for kh in 0..k {
                let (y_lo, y_hi) = g.valid_outputs(g.height, ho, kh);
                for kw in 0..k {
                    let (x_lo, x_hi) = g.valid_outputs(g.width, wo, kw);
                    let row = (c * k + kh) * k + kw;
                    let src = &dcols[row * n + s * p..][..p];
                    for oy in y_lo..y_hi {
                        let line = &src[oy * wo..(oy + 1) * wo];
                        let dst = &mut out[(oy * g.stride + kh - g.padding) * g.width..][..g.width];
                        if g.stride == 1 {
                            let ix = x_lo + kw - g.padding;
                            dst[ix..ix + x_hi - x_lo]
                                .iter_mut()
                                .zip(&line[x_lo..x_hi])
                                .for_each(|(d, &v)| *d += v);
                        } else {
                            for (ox, &v) in line[x_lo..x_hi].iter().enumerate() {
                                dst[(x_lo + ox) * g.stride + kw - g.padding] += v;
                            }
                        }
                    }
                }
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gemm_conv::test_support::{self, INPUT_AND_WEIGHT};

    #[test]
    fn forward_matches_the_definition() {
        test_support::check_forward("im2col", forward);
    }

    /// The backward pass is the adjoint of the forward one, every gradient.
    #[test]
    fn backward_is_the_adjoint_of_forward() {
        test_support::check_adjoint("im2col", backward);
    }

    /// im2col's multi-chunk accumulation: the weight gradient summed over chunks, the
    /// outputs and input gradients of each chunk, as one sample at a time.
    #[test]
    fn a_batch_split_into_chunks_computes_the_same() {
        let g = test_support::chunk_geometry();
        assert!(
            g.samples_per_chunk() < g.batch,
            "the test geometry takes several chunks"
        );
        test_support::chunked_equals_per_sample(
            "im2col",
            |x, w, g| forward(x, w, None, g),
            |x, w, dy, g| backward(x, w, dy, g, INPUT_AND_WEIGHT),
        );
    }
}
