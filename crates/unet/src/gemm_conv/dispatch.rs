//! Which path computes a convolution. The 3 x 3 stride-1 layers run Winograd: in training
//! F(4 x 4, 3 x 3) where it trains ([`winograd4::trains`]: from 4 x 4 images on, with enough
//! tiles to pay for transforming the filters on every call), for the forward pass, the input
//! gradient (itself a 3 x 3 convolution, of `dy` by the rotated filters) and the weight
//! gradient, and F(2 x 2, 3 x 3) elsewhere ([`winograd::applies`]); im2col and GEMM run
//! everything else. Inference ([`inference`]) runs F(4 x 4, 3 x 3) wherever it applies
//! ([`winograd4::applies`]), with the transformed filters from a cache and an epilogue fused
//! into the output.

use rayon::prelude::*;
use std::sync::Arc;

use super::epilogue::Epilogue;
use super::filter_cache::Transform;
use super::geometry::{ConvGeometry, ConvGradients, Wanted, check_lengths};
use super::winograd::Orientation;
use super::{im2col, winograd, winograd4};

/// The convolution `y = W * x (+ b)`. Slices: `x` `[batch, channels_in, height, width]`,
/// `weight` `[channels_out, channels_in, kernel, kernel]`, `bias` `[channels_out]`; the
/// result is `[batch, channels_out, H', W']`.
///
/// # Panics
/// If a slice's length disagrees with `g`.
pub fn forward(x: &[f32], weight: &[f32], bias: Option<&[f32]>, g: &ConvGeometry) -> Vec<f32> {
    check_lengths(g, x, weight, bias);
    if trains_large(g) {
        winograd4::forward(x, weight, bias, g)
    } else if winograd::applies(g) {
        winograd::forward(x, weight, bias, g)
    } else {
        im2col::forward(x, weight, bias, g)
    }
}

/// The inference convolution: the same as [`forward`], with the transformed filters from `filters(transform, make)` (a cache, or `make()`), and
/// `epilogue` applied to the output as it is written.
///
/// # Panics
/// If a slice's length disagrees with `g` (the epilogue's residual: the output's).
pub fn inference(
    x: &[f32],
    weight: &[f32],
    bias: Option<&[f32]>,
    g: &ConvGeometry,
    filters: impl FnOnce(Transform, &dyn Fn() -> Vec<f32>) -> Arc<Vec<f32>>,
    epilogue: Epilogue,
) -> Vec<f32> {
    check_lengths(g, x, weight, bias);
    if let Some(r) = epilogue.residual {
        assert_eq!(
            r.len(),
            g.batch * g.channels_out * g.out_plane(),
            "residual length"
        );
    }
    let (co, ci) = (g.channels_out, g.channels_in);
    if large(g) {
        let u = filters(Transform::F4, &|| {
            winograd4::transform_filters(weight, co, ci, Orientation::AsStored)
        });
        winograd4::convolve(x, &u, bias, g, epilogue)
    } else if winograd::applies(g) {
        let u = filters(Transform::F2, &|| {
            winograd::transform_filters(weight, co, ci, Orientation::AsStored)
        });
        winograd::convolve(x, &u, bias, g, epilogue)
    } else {
        im2col::forward_with(x, weight, bias, g, epilogue)
    }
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
    let f4 = trains_large(g);
    if !f4 && !winograd::applies(g) {
        return im2col::backward(x, weight, dy, g, wanted);
    }
    // A 3 x 3 stride-1 convolution's input gradient is a Winograd convolution of dy, its
    // weight gradient a sum of products in the Winograd domain, its bias gradient the
    // channel sums of dy.
    let input_gradient = || {
        if f4 {
            winograd4::input_gradient(dy, weight, g)
        } else {
            winograd::input_gradient(dy, weight, g)
        }
    };
    ConvGradients {
        input: wanted.input.then(input_gradient),
        weight: wanted.weight.then(|| {
            if f4 {
                winograd4::weight_gradient(x, dy, g)
            } else {
                winograd::weight_gradient(x, dy, g)
            }
        }),
        bias: wanted.bias.then(|| channel_sums(dy, g.channels_out, p)),
    }
}

/// Whether F(4 x 4, 3 x 3) computes `g`: it applies, and the process has not asked for
/// [`super::WinogradTiles::Small`].
fn large(g: &ConvGeometry) -> bool {
    super::large_tiles() && winograd4::applies(g)
}

/// Whether training's convolution of `g` (forward pass and gradients) runs F(4 x 4, 3 x 3):
/// it [`winograd4::trains`], and the process has not asked for
/// [`super::WinogradTiles::Small`].
fn trains_large(g: &ConvGeometry) -> bool {
    super::large_tiles() && winograd4::trains(g)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gemm_conv::test_support::{
        self, INPUT_AND_WEIGHT, on_pools, values, winograd_geometry as geometry,
    };
    use crate::gemm_conv::{im2col, winograd};

    /// The dispatch (Winograd where it applies, im2col elsewhere) against the definition.
    #[test]
    fn forward_matches_the_definition() {
        on_pools(|| test_support::check_forward("dispatch", forward));
    }

    /// The inference dispatch (F(4 x 4, 3 x 3), F(2 x 2, 3 x 3) or im2col) against the
    /// definition.
    #[test]
    fn inference_matches_the_definition() {
        on_pools(|| {
            test_support::check_forward("inference", |x, w, b, g| {
                inference(x, w, b, g, |_, make| Arc::new(make()), Epilogue::NONE)
            });
        });
    }

    /// The test geometries reach all three inference paths.
    #[test]
    fn the_test_geometries_reach_every_inference_path() {
        let gs = test_support::geometries();
        assert!(gs.iter().any(winograd4::applies));
        assert!(gs.iter().any(|g| !winograd4::applies(g) && winograd::applies(g)));
        assert!(gs.iter().any(|g| !winograd4::applies(g) && !winograd::applies(g)));
    }

    /// The dispatch's backward pass is the adjoint of its forward one, every gradient.
    #[test]
    fn backward_is_the_adjoint_of_forward() {
        on_pools(|| test_support::check_adjoint("dispatch", backward));
    }

    /// Chunking on the path the dispatch picks for this 3 x 3 geometry (Winograd).
    #[test]
    fn a_batch_split_into_chunks_computes_the_same() {
        assert!(winograd::applies(&test_support::chunk_geometry()));
        test_support::chunked_equals_per_sample(
            "dispatch",
            |x, w, g| forward(x, w, None, g),
            |x, w, dy, g| backward(x, w, dy, g, INPUT_AND_WEIGHT),
        );
    }

    /// Winograd geometries: even and odd sizes, a 2 x 2 and a 1 x 1 image (one tile, mostly padding), and a batch
    /// split into chunks and over threads.
    fn winograd_geometries() -> [ConvGeometry; 5] {
        [
            geometry(2, 5, 8, 8, 4),
            geometry(3, 4, 7, 9, 6),
            geometry(4, 16, 2, 2, 8),
            geometry(2, 3, 1, 1, 2),
            geometry(9, 64, 16, 16, 3),
        ]
    }

    /// An input, filters and an output gradient for `g`, from `seed`.
    fn data(g: &ConvGeometry, seed: usize) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        let x = values(g.batch * g.channels_in * g.height * g.width, seed);
        let wt = values(g.channels_out * g.channels_in * 9, seed + 1);
        let dy = values(g.batch * g.channels_out * g.height * g.width, seed + 2);
        (x, wt, dy)
    }

    fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
        a.iter().zip(b).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max)
    }

    /// Both branches of `convolve` are reached by the geometries on the two pools.
    #[test]
    fn the_test_geometries_reach_both_branches() {
        let per_sample = |threads: usize| winograd_geometries().iter().any(|g| g.batch >= 2 * threads);
        let chunked = |threads: usize| winograd_geometries().iter().any(|g| g.batch < 2 * threads);
        assert!(per_sample(1) && chunked(4));
    }

    /// Winograd's result equals the im2col + GEMM convolution's.
    #[test]
    fn winograd_equals_im2col() {
        on_pools(winograd_equals_im2col_here);
    }

    fn winograd_equals_im2col_here() {
        for g in winograd_geometries() {
            let (x, wt, _) = data(&g, 1);
            let b = values(g.channels_out, 3);
            let want = im2col::forward(&x, &wt, Some(&b), &g);
            let err = max_abs_diff(&winograd::forward(&x, &wt, Some(&b), &g), &want);
            assert!(err < 1e-4, "{g:?}: differs by {err}");
        }
    }

    /// The weight gradient in the Winograd domain equals im2col's (`dY' colsᵀ`).
    #[test]
    fn winograd_weight_gradient_equals_im2col() {
        on_pools(winograd_weight_gradient_equals_im2col_here);
    }

    fn winograd_weight_gradient_equals_im2col_here() {
        for g in winograd_geometries() {
            let (x, wt, dy) = data(&g, 7);
            let want = im2col::backward(&x, &wt, &dy, &g, INPUT_AND_WEIGHT)
                .weight
                .unwrap();
            let scale = want.iter().fold(1.0f32, |m, v| m.max(v.abs()));
            let err = max_abs_diff(&winograd::weight_gradient(&x, &dy, &g), &want);
            assert!(err < 1e-5 * scale, "{g:?}: differs by {err} (largest {scale})");
        }
    }

    /// The input gradient through the rotated filters equals im2col's (col2im of `Wᵀ dY`).
    #[test]
    fn winograd_input_gradient_equals_im2col() {
        on_pools(winograd_input_gradient_equals_im2col_here);
    }

    fn winograd_input_gradient_equals_im2col_here() {
        for g in winograd_geometries() {
            let (x, wt, dy) = data(&g, 4);
            let want = im2col::backward(&x, &wt, &dy, &g, INPUT_AND_WEIGHT)
                .input
                .unwrap();
            let err = max_abs_diff(&winograd::input_gradient(&dy, &wt, &g), &want);
            assert!(err < 1e-4, "{g:?}: differs by {err}");
        }
    }
}
