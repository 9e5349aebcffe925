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

use rayon::prelude::*;

use super::matmul::{Accumulate, MatMut, MatRef, matmul};
use super::scratch::{COLUMNS, PRODUCT, Scratch};
use super::winograd;

/// The most `f32`s one chunk's im2col matrix may hold (4 MiB), unless [`MIN_COLUMNS`] needs
/// more: the `gemm` crate slows down by half and more once its right-hand matrix outgrows
/// the caches (measured on `64 x 576 x N` and `32 x 1152 x N` products, N = 512 to 8192).
pub const COLUMN_BUDGET: usize = 1 << 20;

/// The fewest columns a chunk's GEMM gets where the batch has them: narrower products (the
/// 2 x 2 and 4 x 4 stages, one sample at a time) leave the GEMM kernel idle.
pub const MIN_COLUMNS: usize = 512;

/// The shapes of one convolution: input `[batch, channels_in, height, width]`, weight
/// `[channels_out, channels_in, kernel, kernel]`, the same stride and zero padding on both
/// axes, no dilation, no groups.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvGeometry {
    /// Samples.
    pub batch: usize,
    /// Input channels.
    pub channels_in: usize,
    /// Input rows.
    pub height: usize,
    /// Input columns.
    pub width: usize,
    /// Output channels.
    pub channels_out: usize,
    /// Kernel side.
    pub kernel: usize,
    /// Stride on both axes.
    pub stride: usize,
    /// Zero padding on each of the four sides.
    pub padding: usize,
}

impl ConvGeometry {
    /// The geometry of a convolution of an input of shape `x` by a weight of shape `w`, or
    /// `None` where this kernel does not compute it (non-square kernel, channel mismatch,
    /// zero stride, a kernel larger than the padded input).
    pub fn from_shapes(x: &[usize], w: &[usize], stride: usize, padding: usize) -> Option<Self> {
        let (&[batch, channels_in, height, width], &[channels_out, w_in, kh, kw]) = (x, w) else {
            return None;
        };
        let fits = kh == kw
            && w_in == channels_in
            && stride > 0
            && kh > 0
            && kh <= height + 2 * padding
            && kh <= width + 2 * padding;
        fits.then_some(Self {
            batch,
            channels_in,
            height,
            width,
            channels_out,
            kernel: kh,
            stride,
            padding,
        })
    }

    /// Output rows `H' = (H + 2 pad - k) / stride + 1`.
    pub fn out_height(&self) -> usize {
        (self.height + 2 * self.padding - self.kernel) / self.stride + 1
    }

    /// Output columns `W'`.
    pub fn out_width(&self) -> usize {
        (self.width + 2 * self.padding - self.kernel) / self.stride + 1
    }

    /// The output shape `[batch, channels_out, H', W']`.
    pub fn out_shape(&self) -> [usize; 4] {
        [self.batch, self.channels_out, self.out_height(), self.out_width()]
    }

    fn out_plane(&self) -> usize {
        self.out_height() * self.out_width()
    }

    fn in_plane(&self) -> usize {
        self.height * self.width
    }

    /// Rows of the im2col matrix: `C_in k k`.
    fn patch_len(&self) -> usize {
        self.channels_in * self.kernel * self.kernel
    }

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

/// Which gradients a backward pass computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Wanted {
    /// The input's.
    pub input: bool,
    /// The weight's.
    pub weight: bool,
    /// The bias's.
    pub bias: bool,
}

/// What a backward pass returns: each gradient that was [`Wanted`], in the shape of its
/// tensor, flattened.
#[derive(Debug, Default)]
pub struct ConvGradients {
    /// `[batch, channels_in, height, width]`.
    pub input: Option<Vec<f32>>,
    /// `[channels_out, channels_in, kernel, kernel]`.
    pub weight: Option<Vec<f32>>,
    /// `[channels_out]`.
    pub bias: Option<Vec<f32>>,
}

/// The convolution `y = W * x (+ b)`. Slices: `x` `[batch, channels_in, height, width]`,
/// `weight` `[channels_out, channels_in, kernel, kernel]`, `bias` `[channels_out]`; the
/// result is `[batch, channels_out, H', W']`.
///
/// # Panics
/// If a slice's length disagrees with `g`.
pub fn forward(x: &[f32], weight: &[f32], bias: Option<&[f32]>, g: &ConvGeometry) -> Vec<f32> {
    check_lengths(g, x, weight, bias);
    if winograd::applies(g) {
        winograd::forward(x, weight, bias, g)
    } else {
        im2col_forward(x, weight, bias, g)
    }
}

/// [`forward`] through im2col and GEMM, whatever the geometry.
pub(crate) fn im2col_forward(x: &[f32], weight: &[f32], bias: Option<&[f32]>, g: &ConvGeometry) -> Vec<f32> {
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
        });
    }
    y
}

/// The gradients of `y = W * x + b` given `dy = dL/dy` (`[batch, channels_out, H', W']`),
/// for the inputs and weight of [`forward`].
///
/// # Panics
/// If a slice's length disagrees with `g`.
pub fn backward(x: &[f32], weight: &[f32], dy: &[f32], g: &ConvGeometry, wanted: Wanted) -> ConvGradients {
    check_lengths(g, x, weight, None);
    let p = g.out_plane();
    assert_eq!(dy.len(), g.batch * g.channels_out * p, "output gradient length");
    backward_with(x, weight, dy, g, wanted, winograd::applies(g))
}

/// The input and weight gradients of [`forward`] through im2col and col2im whatever the
/// geometry (tests compare the Winograd paths with them).
#[cfg(test)]
pub(crate) fn im2col_backward(x: &[f32], weight: &[f32], dy: &[f32], g: &ConvGeometry) -> ConvGradients {
    let wanted = Wanted {
        input: true,
        weight: true,
        bias: false,
    };
    backward_with(x, weight, dy, g, wanted, false)
}

fn backward_with(
    x: &[f32],
    weight: &[f32],
    dy: &[f32],
    g: &ConvGeometry,
    wanted: Wanted,
    winograd: bool,
) -> ConvGradients {
    let p = g.out_plane();
    let (co, patch) = (g.channels_out, g.patch_len());
    // A 3 x 3 stride-1 convolution's input gradient is a Winograd convolution of dy, and its
    // weight gradient a sum of products in the Winograd domain; its bias gradient the
    // channel sums of dy. Everything else goes through im2col.
    let mut grads = ConvGradients {
        input: (wanted.input && !winograd).then(|| vec![0.0; x.len()]),
        weight: (wanted.weight && !winograd).then(|| vec![0.0; weight.len()]),
        bias: (wanted.bias && !winograd).then(|| vec![0.0; co]),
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
    if winograd {
        grads.input = wanted.input.then(|| winograd::input_gradient(dy, weight, g));
        grads.weight = wanted.weight.then(|| winograd::weight_gradient(x, dy, g));
        grads.bias = wanted.bias.then(|| channel_sums(dy, co, p));
    }
    grads
}

/// `Σ_b Σ_p dy[b, c, p]` for every channel `c` of `dy` (`[B, channels, plane]`).
fn channel_sums(dy: &[f32], channels: usize, plane: usize) -> Vec<f32> {
    let mut sums = vec![0.0f32; channels];
    sums.par_iter_mut().enumerate().for_each(|(c, sum)| {
        *sum = dy
            .chunks_exact(plane)
            .skip(c)
            .step_by(channels)
            .map(|row| row.iter().sum::<f32>())
            .sum();
    });
    sums
}

fn check_lengths(g: &ConvGeometry, x: &[f32], weight: &[f32], bias: Option<&[f32]>) {
    assert_eq!(x.len(), g.batch * g.channels_in * g.in_plane(), "input length");
    assert_eq!(weight.len(), g.channels_out * g.patch_len(), "weight length");
    if let Some(b) = bias {
        assert_eq!(b.len(), g.channels_out, "bias length");
    }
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
pub(crate) mod tests {
    use super::*;

    /// The convolution straight from its definition, in f64.
    fn naive(x: &[f32], w: &[f32], b: Option<&[f32]>, g: &ConvGeometry) -> Vec<f64> {
        let (ho, wo, k) = (g.out_height(), g.out_width(), g.kernel);
        let mut y = vec![0.0f64; g.batch * g.channels_out * ho * wo];
        for s in 0..g.batch {
            for co in 0..g.channels_out {
                for oy in 0..ho {
                    for ox in 0..wo {
                        let mut acc = b.map_or(0.0, |b| b[co] as f64);
                        for c in 0..g.channels_in {
                            for kh in 0..k {
                                for kw in 0..k {
                                    let iy = (oy * g.stride + kh) as isize - g.padding as isize;
                                    let ix = (ox * g.stride + kw) as isize - g.padding as isize;
                                    if iy < 0 || ix < 0 || iy >= g.height as isize || ix >= g.width as isize {
                                        continue;
                                    }
                                    let xv = x[((s * g.channels_in + c) * g.height + iy as usize) * g.width
                                        + ix as usize];
                                    let wv = w[((co * g.channels_in + c) * k + kh) * k + kw];
                                    acc += xv as f64 * wv as f64;
                                }
                            }
                        }
                        y[((s * g.channels_out + co) * ho + oy) * wo + ox] = acc;
                    }
                }
            }
        }
        y
    }

    /// `n` deterministic values in [-1, 1] from `seed`.
    pub(crate) fn values(n: usize, seed: usize) -> Vec<f32> {
        (0..n)
            .map(|i| (((i + seed) * 7919) % 101) as f32 / 50.0 - 1.0)
            .collect()
    }

    fn max_diff(a: &[f32], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(&a, &b)| (a as f64 - b).abs())
            .fold(0.0, f64::max)
    }

    /// Every kind of convolution the U-Net has, plus odd sizes and a kernel wider than the
    /// padding on a tiny input.
    fn geometries() -> Vec<ConvGeometry> {
        [
            (2, 5, 9, 7, 4, 3, 1, 1),
            (3, 4, 8, 8, 6, 3, 2, 1),
            (2, 3, 12, 10, 5, 7, 2, 3),
            (2, 6, 7, 9, 3, 1, 2, 0),
            (1, 2, 2, 2, 3, 3, 1, 1),
            (2, 3, 5, 5, 2, 5, 1, 0),
            (4, 3, 8, 8, 5, 3, 1, 1),
            (5, 4, 9, 7, 3, 3, 1, 1),
        ]
        .into_iter()
        .map(
            |(batch, channels_in, height, width, channels_out, kernel, stride, padding)| ConvGeometry {
                batch,
                channels_in,
                height,
                width,
                channels_out,
                kernel,
                stride,
                padding,
            },
        )
        .collect()
    }

    #[test]
    fn forward_matches_the_definition() {
        for g in geometries() {
            let x = values(g.batch * g.channels_in * g.height * g.width, 1);
            let w = values(g.channels_out * g.patch_len(), 2);
            let b = values(g.channels_out, 3);
            let got = forward(&x, &w, Some(&b), &g);
            let err = max_diff(&got, &naive(&x, &w, Some(&b), &g));
            assert!(err < 1e-4, "{g:?}: forward differs by {err}");
        }
    }

    /// The backward pass is the adjoint of the forward one: for random `v`, the gradient of
    /// `<v, conv(x, w, b)>` with respect to each argument equals the directional derivative
    /// (exact, since the convolution is linear in each argument).
    #[test]
    fn backward_is_the_adjoint_of_forward() {
        let all = Wanted {
            input: true,
            weight: true,
            bias: true,
        };
        for g in geometries() {
            let x = values(g.batch * g.channels_in * g.height * g.width, 4);
            let w = values(g.channels_out * g.patch_len(), 5);
            let b = values(g.channels_out, 6);
            let v = values(g.batch * g.channels_out * g.out_plane(), 7);
            let grads = backward(&x, &w, &v, &g, all);
            let dot = |y: &[f64]| y.iter().zip(&v).map(|(a, &b)| a * b as f64).sum::<f64>();
            let dot32 =
                |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(&a, &b)| a as f64 * b as f64).sum::<f64>();
            // <v, conv(dx_dir, w, 0)> = <grad_x, dx_dir> for a direction dx_dir; likewise w, b.
            let dir_x = values(x.len(), 8);
            let dir_w = values(w.len(), 9);
            let dir_b = values(b.len(), 10);
            let cases = [
                (
                    "input",
                    dot(&naive(&dir_x, &w, None, &g)),
                    dot32(grads.input.as_ref().unwrap(), &dir_x),
                ),
                (
                    "weight",
                    dot(&naive(&x, &dir_w, None, &g)),
                    dot32(grads.weight.as_ref().unwrap(), &dir_w),
                ),
                (
                    "bias",
                    dot(&naive(&vec![0.0; x.len()], &w, Some(&dir_b), &g)),
                    dot32(grads.bias.as_ref().unwrap(), &dir_b),
                ),
            ];
            for (name, want, got) in cases {
                assert!(
                    (want - got).abs() <= 1e-4 * want.abs().max(1.0),
                    "{g:?}: {name} gradient: {got} against {want}"
                );
            }
        }
    }

    type Forward = fn(&[f32], &[f32], &ConvGeometry) -> Vec<f32>;
    type Backward = fn(&[f32], &[f32], &[f32], &ConvGeometry) -> ConvGradients;

    fn all_gradients(x: &[f32], w: &[f32], dy: &[f32], g: &ConvGeometry) -> ConvGradients {
        let wanted = Wanted {
            input: true,
            weight: true,
            bias: false,
        };
        backward(x, w, dy, g, wanted)
    }

    /// Chunking (several GEMMs over slices of the batch) gives what one GEMM gives, on the
    /// path the dispatch picks for this 3 x 3 geometry (Winograd) and on im2col's
    /// multi-chunk accumulation itself.
    #[test]
    fn a_batch_split_into_chunks_computes_the_same() {
        let paths: [(&str, Forward, Backward); 2] = [
            ("dispatch", |x, w, g| forward(x, w, None, g), all_gradients),
            ("im2col", |x, w, g| im2col_forward(x, w, None, g), im2col_backward),
        ];
        for (path, forward, backward) in paths {
            chunked_equals_per_sample(path, forward, backward);
        }
    }

    fn chunked_equals_per_sample(path: &str, forward: Forward, backward: Backward) {
        // 64 x 64 x 32 inputs, 3 x 3: 288 x 4096 columns per sample, so 3 samples per chunk
        // at a budget of 2^22 floats, 1 at 2^20.
        let g = ConvGeometry {
            batch: 7,
            channels_in: 32,
            height: 64,
            width: 64,
            channels_out: 2,
            kernel: 3,
            stride: 1,
            padding: 1,
        };
        assert!(g.samples_per_chunk() < g.batch);
        let x = values(g.batch * g.channels_in * g.height * g.width, 11);
        let w = values(g.channels_out * g.patch_len(), 12);
        let v = values(g.batch * g.channels_out * g.out_plane(), 13);
        let all = forward(&x, &w, &g);
        let grads = backward(&x, &w, &v, &g);
        let per_sample = |s: usize| {
            let one = ConvGeometry { batch: 1, ..g };
            let xs = &x[s * x.len() / 7..(s + 1) * x.len() / 7];
            let vs = &v[s * v.len() / 7..(s + 1) * v.len() / 7];
            (forward(xs, &w, &one), backward(xs, &w, vs, &one))
        };
        let mut dw = vec![0.0f64; w.len()];
        for s in 0..7 {
            let (y, gs) = per_sample(s);
            let close = |a: &[f32], b: &[f32]| {
                a.iter().zip(b).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max) < 1e-4
            };
            assert!(
                close(&y, &all[s * y.len()..(s + 1) * y.len()]),
                "{path}: sample {s} output"
            );
            let dx = gs.input.unwrap();
            let chunked = &grads.input.as_ref().unwrap()[s * dx.len()..(s + 1) * dx.len()];
            assert!(close(&dx, chunked), "{path}: sample {s} input gradient");
            dw.iter_mut()
                .zip(gs.weight.unwrap())
                .for_each(|(a, b)| *a += b as f64);
        }
        let err = max_diff(grads.weight.as_ref().unwrap(), &dw);
        assert!(err < 1e-2, "{path}: chunked weight gradient differs by {err}");
    }

    #[test]
    fn shapes_this_kernel_does_not_compute_are_refused() {
        assert!(ConvGeometry::from_shapes(&[1, 3, 8, 8], &[4, 3, 3, 3], 1, 1).is_some());
        assert!(ConvGeometry::from_shapes(&[1, 3, 8, 8], &[4, 2, 3, 3], 1, 1).is_none());
        assert!(ConvGeometry::from_shapes(&[1, 3, 8, 8], &[4, 3, 3, 1], 1, 1).is_none());
        assert!(ConvGeometry::from_shapes(&[1, 3, 8, 8], &[4, 3, 3, 3], 0, 1).is_none());
        assert!(ConvGeometry::from_shapes(&[1, 3, 2, 2], &[4, 3, 5, 5], 1, 1).is_none());
        assert!(ConvGeometry::from_shapes(&[3, 8, 8], &[4, 3, 3, 3], 1, 1).is_none());
    }
}
