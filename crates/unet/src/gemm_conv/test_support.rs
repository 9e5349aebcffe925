//! Test helpers shared by the convolution paths' tests: the definition in f64, deterministic
//! values, the test geometries and the checks every path must pass.

use super::geometry::{ConvGeometry, ConvGradients, Wanted};

/// A convolution with an optional bias: `(x, weight, bias, geometry) -> y`.
pub(crate) type ForwardBias = fn(&[f32], &[f32], Option<&[f32]>, &ConvGeometry) -> Vec<f32>;
/// A convolution without bias.
pub(crate) type Forward = fn(&[f32], &[f32], &ConvGeometry) -> Vec<f32>;
/// A backward pass computing what is wanted.
pub(crate) type BackwardWanted = fn(&[f32], &[f32], &[f32], &ConvGeometry, Wanted) -> ConvGradients;
/// A backward pass computing the input and weight gradients.
pub(crate) type Backward = fn(&[f32], &[f32], &[f32], &ConvGeometry) -> ConvGradients;

/// The input and weight gradients.
pub(crate) const INPUT_AND_WEIGHT: Wanted = Wanted {
    input: true,
    weight: true,
    bias: false,
};

/// The convolution straight from its definition, in f64.
pub(crate) fn naive(x: &[f32], w: &[f32], b: Option<&[f32]>, g: &ConvGeometry) -> Vec<f64> {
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

pub(crate) fn max_diff(a: &[f32], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&a, &b)| (a as f64 - b).abs())
        .fold(0.0, f64::max)
}

/// Every kind of convolution the U-Net has, plus odd sizes and a kernel wider than the
/// padding on a tiny input; among the 3 x 3 stride-1 ones, some for each Winograd tile (a
/// batch of 2 x 2 images, as the last encoder stage, runs F(2x2, 3x3) at inference).
pub(crate) fn geometries() -> Vec<ConvGeometry> {
    [
        (2, 5, 9, 7, 4, 3, 1, 1),
        (3, 4, 8, 8, 6, 3, 2, 1),
        (2, 3, 12, 10, 5, 7, 2, 3),
        (2, 6, 7, 9, 3, 1, 2, 0),
        (1, 2, 2, 2, 3, 3, 1, 1),
        (2, 3, 5, 5, 2, 5, 1, 0),
        (4, 3, 8, 8, 5, 3, 1, 1),
        (5, 4, 9, 7, 3, 3, 1, 1),
        (64, 3, 2, 2, 4, 3, 1, 1),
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

/// Checks `forward` (no bias: `forward(x, w, g)`, with bias through `with_bias`) against the
/// definition on every test geometry.
pub(crate) fn check_forward(path: &str, forward: ForwardBias) {
    for g in geometries() {
        let x = values(g.batch * g.channels_in * g.height * g.width, 1);
        let w = values(g.channels_out * g.patch_len(), 2);
        let b = values(g.channels_out, 3);
        let got = forward(&x, &w, Some(&b), &g);
        let err = max_diff(&got, &naive(&x, &w, Some(&b), &g));
        assert!(err < 1e-4, "{path} {g:?}: forward differs by {err}");
    }
}

/// The backward pass is the adjoint of the forward one: for random `v`, the gradient of
/// `<v, conv(x, w, b)>` with respect to each argument equals the directional derivative
/// (exact, since the convolution is linear in each argument).
pub(crate) fn check_adjoint(path: &str, backward: BackwardWanted) {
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
        let dot32 = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(&a, &b)| a as f64 * b as f64).sum::<f64>();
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
                "{path} {g:?}: {name} gradient: {got} against {want}"
            );
        }
    }
}

/// A 3 x 3 batch of 7 samples of 32 channels at 64 x 64: 288 x 4096 im2col columns per
/// sample, so several chunks at im2col's budget.
pub(crate) fn chunk_geometry() -> ConvGeometry {
    ConvGeometry {
        batch: 7,
        channels_in: 32,
        height: 64,
        width: 64,
        channels_out: 2,
        kernel: 3,
        stride: 1,
        padding: 1,
    }
}

/// Chunking (several GEMMs over slices of the batch) gives what one call per sample gives.
pub(crate) fn chunked_equals_per_sample(path: &str, forward: Forward, backward: Backward) {
    // 64 x 64 x 32 inputs, 3 x 3: 288 x 4096 columns per sample, so 3 samples per chunk
    // at a budget of 2^22 floats, 1 at 2^20.
    let g = chunk_geometry();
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
        let close =
            |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max) < 1e-4;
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

/// A 3 x 3, stride-1, padding-1 geometry (the Winograd paths').
pub(crate) fn winograd_geometry(batch: usize, ci: usize, h: usize, w: usize, co: usize) -> ConvGeometry {
    ConvGeometry {
        batch,
        channels_in: ci,
        height: h,
        width: w,
        channels_out: co,
        kernel: 3,
        stride: 1,
        padding: 1,
    }
}

/// Runs `check` inside rayon pools of 1 and 4 threads, so that both branches of a Winograd
/// convolution's batch split (whole samples per thread when the batch holds two per thread,
/// chunks on all threads otherwise) run for the test geometries whatever this machine's core
/// count.
pub(crate) fn on_pools(check: impl Fn() + Send + Sync) {
    for threads in [1, 4] {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a thread pool")
            .install(&check);
    }
}
