//! Train-mode BatchNorm (and the ReLU after it) on `[B, C, H, W]` `f32` slices, on every
//! rayon thread: per-channel statistics, the normalisation, and its backward step.
//!
//! burn's own `batch_norm_train` builds the layer from a dozen whole-tensor operations (two
//! transposed copies, reductions, broadcasts), each a pass over the activation and on
//! burn-flex each on one thread. Here the forward is two passes (statistics, then
//! normalise-scale-shift-ReLU) and the backward two (the two channel sums, then the input
//! gradient), split over channels or planes.

use rayon::prelude::*;

/// The layout of an activation: `batch` samples of `channels` planes of `plane = H * W`
/// contiguous values (NCHW).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Samples in the batch.
    pub batch: usize,
    /// Channels.
    pub channels: usize,
    /// Values per plane, `H * W`.
    pub plane: usize,
}

impl Layout {
    /// The layout of a tensor of shape `[B, C, H, W]`.
    pub fn of(dims: [usize; 4]) -> Self {
        Self {
            batch: dims[0],
            channels: dims[1],
            plane: dims[2] * dims[3],
        }
    }

    /// Values per channel, `B * H * W` (what the statistics average over).
    pub fn per_channel(&self) -> usize {
        self.batch * self.plane
    }

    /// All values.
    pub fn len(&self) -> usize {
        self.batch * self.channels * self.plane
    }

    /// Whether the activation is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The `batch` planes of channel `c` in `x`.
    fn planes<'a>(&self, x: &'a [f32], c: usize) -> impl Iterator<Item = &'a [f32]> + 'a {
        let (channels, plane) = (self.channels, self.plane);
        (0..self.batch).map(move |b| &x[(b * channels + c) * plane..][..plane])
    }
}

/// Per-channel mean and biased variance (what burn's BatchNorm normalises by and feeds its
/// running statistics), summed in `f64` in two passes. Returns `[mean..., variance...]`,
/// `2 C` values.
pub fn channel_stats(x: &[f32], layout: Layout) -> Vec<f32> {
    assert_eq!(
        x.len(),
        layout.len(),
        "channel_stats: {layout:?} against {} values",
        x.len()
    );
    let n = layout.per_channel().max(1) as f64;
    let stats: Vec<(f32, f32)> = (0..layout.channels)
        .into_par_iter()
        .map(|c| {
            let sum: f64 = layout
                .planes(x, c)
                .map(|p| p.iter().map(|&v| f64::from(v)).sum::<f64>())
                .sum();
            let mean = sum / n;
            let squares: f64 = layout
                .planes(x, c)
                .map(|p| {
                    p.iter()
                        .map(|&v| {
                            let d = f64::from(v) - mean;
                            d * d
                        })
                        .sum::<f64>()
                })
                .sum();
            (mean as f32, (squares / n) as f32)
        })
        .collect();
    let (mean, var): (Vec<f32>, Vec<f32>) = stats.into_iter().unzip();
    [mean, var].concat()
}

/// The per-channel affine map of the normalisation: `y = scale * x + shift` with
/// `scale = gamma / sqrt(var + epsilon)` and `shift = beta - mean * scale`, and the inverse
/// standard deviations.
struct Affine {
    scale: Vec<f32>,
    shift: Vec<f32>,
    inv_std: Vec<f32>,
}

impl Affine {
    fn new(stats: &[f32], gamma: &[f32], beta: &[f32], epsilon: f64) -> Self {
        let channels = gamma.len();
        assert!(
            stats.len() == 2 * channels && beta.len() == channels,
            "batch norm: {} statistics, {} gammas, {} betas",
            stats.len(),
            channels,
            beta.len()
        );
        let (mean, var) = stats.split_at(channels);
        let inv_std: Vec<f32> = var
            .iter()
            .map(|&v| (1.0 / (f64::from(v) + epsilon).sqrt()) as f32)
            .collect();
        let scale: Vec<f32> = gamma.iter().zip(&inv_std).map(|(g, s)| g * s).collect();
        let shift = beta
            .iter()
            .zip(mean)
            .zip(&scale)
            .map(|((b, m), s)| b - m * s)
            .collect();
        Self {
            scale,
            shift,
            inv_std,
        }
    }
}

/// `y = gamma (x - mean) / sqrt(var + epsilon) + beta`, then `max(y, 0)` where `relu`, with
/// `stats` from [`channel_stats`].
pub fn forward(
    x: &[f32],
    layout: Layout,
    stats: &[f32],
    gamma: &[f32],
    beta: &[f32],
    epsilon: f64,
    relu: bool,
) -> Vec<f32> {
    assert_eq!(
        x.len(),
        layout.len(),
        "batch norm: {layout:?} against {} values",
        x.len()
    );
    let affine = Affine::new(stats, gamma, beta, epsilon);
    let mut y = vec![0.0f32; x.len()];
    if layout.is_empty() {
        return y;
    }
    y.par_chunks_mut(layout.plane)
        .zip(x.par_chunks(layout.plane))
        .enumerate()
        .for_each(|(i, (y, x))| {
            let c = i % layout.channels;
            let (s, t) = (affine.scale[c], affine.shift[c]);
            if relu {
                for (y, &x) in y.iter_mut().zip(x) {
                    *y = (s * x + t).max(0.0);
                }
            } else {
                for (y, &x) in y.iter_mut().zip(x) {
                    *y = s * x + t;
                }
            }
        });
    y
}

/// The gradient `d` of the ReLU's output carried back to its input `z` (none where `z <= 0`);
/// `d` itself where there is no ReLU.
#[inline]
fn before_relu(d: f32, z: f32, relu: bool) -> f32 {
    if relu && z <= 0.0 { 0.0 } else { d }
}

/// Gradients of [`forward`] with respect to its input, `gamma` and `beta`, given the
/// gradient `dy` of its output (with `relu`, of the ReLU's output: the pre-activation's sign
/// is recomputed from `x`, nothing else kept). Returns `(dx, dgamma, dbeta)`.
#[allow(clippy::too_many_arguments)]
pub fn backward(
    x: &[f32],
    dy: &[f32],
    layout: Layout,
    stats: &[f32],
    gamma: &[f32],
    beta: &[f32],
    epsilon: f64,
    relu: bool,
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    assert!(
        x.len() == layout.len() && dy.len() == layout.len(),
        "batch norm backward: {layout:?} against {} and {} values",
        x.len(),
        dy.len()
    );
    let affine = Affine::new(stats, gamma, beta, epsilon);
    let mean = &stats[..layout.channels];
    let n = layout.per_channel().max(1) as f64;
    // Pass 1, per channel: sum(dz) and sum(dz * x_hat), dz the gradient before the ReLU.
    let sums: Vec<(f64, f64)> = (0..layout.channels)
        .into_par_iter()
        .map(|c| {
            let (s, t, m, inv) = (affine.scale[c], affine.shift[c], mean[c], affine.inv_std[c]);
            let mut dz_sum = 0.0f64;
            let mut dz_xhat = 0.0f64;
            for (xp, dp) in layout.planes(x, c).zip(layout.planes(dy, c)) {
                let (mut a, mut b) = (0.0f32, 0.0f32);
                for (&x, &d) in xp.iter().zip(dp) {
                    let dz = before_relu(d, s * x + t, relu);
                    a += dz;
                    b += dz * (x - m) * inv;
                }
                dz_sum += f64::from(a);
                dz_xhat += f64::from(b);
            }
            (dz_sum, dz_xhat)
        })
        .collect();
    let dbeta: Vec<f32> = sums.iter().map(|s| s.0 as f32).collect();
    let dgamma: Vec<f32> = sums.iter().map(|s| s.1 as f32).collect();
    // Pass 2: dx = gamma inv_std (dz - mean(dz) - x_hat mean(dz x_hat)).
    let mut dx = vec![0.0f32; x.len()];
    if layout.is_empty() {
        return (dx, dgamma, dbeta);
    }
    dx.par_chunks_mut(layout.plane)
        .zip(x.par_chunks(layout.plane).zip(dy.par_chunks(layout.plane)))
        .enumerate()
        .for_each(|(i, (dx, (x, dy)))| {
            let c = i % layout.channels;
            let (s, t, m, inv) = (affine.scale[c], affine.shift[c], mean[c], affine.inv_std[c]);
            let mean_dz = (sums[c].0 / n) as f32;
            let mean_dz_xhat = (sums[c].1 / n) as f32;
            for ((dx, &x), &d) in dx.iter_mut().zip(x).zip(dy) {
                let dz = before_relu(d, s * x + t, relu);
                let x_hat = (x - m) * inv;
                *dx = s * (dz - mean_dz - x_hat * mean_dz_xhat);
            }
        });
    (dx, dgamma, dbeta)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The layer by its definition, in f64: outputs and, by central differences of
    /// `sum(y * w)`, gradients.
    fn reference(x: &[f64], layout: Layout, gamma: &[f64], beta: &[f64], eps: f64, relu: bool) -> Vec<f64> {
        let n = layout.per_channel() as f64;
        let mut y = vec![0.0; x.len()];
        for c in 0..layout.channels {
            let idx: Vec<usize> = (0..layout.batch)
                .flat_map(|b| (0..layout.plane).map(move |i| (b * layout.channels + c) * layout.plane + i))
                .collect();
            let mean = idx.iter().map(|&i| x[i]).sum::<f64>() / n;
            let var = idx.iter().map(|&i| (x[i] - mean).powi(2)).sum::<f64>() / n;
            for &i in &idx {
                let v = gamma[c] * (x[i] - mean) / (var + eps).sqrt() + beta[c];
                y[i] = if relu { v.max(0.0) } else { v };
            }
        }
        y
    }

    fn data(layout: Layout) -> (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>) {
        let x: Vec<f32> = (0..layout.len())
            .map(|i| ((i * 7919 + 13) % 101) as f32 / 25.0 - 2.0)
            .collect();
        let w: Vec<f32> = (0..layout.len())
            .map(|i| ((i * 104_729) % 53) as f32 / 26.0 - 1.0)
            .collect();
        let gamma: Vec<f32> = (0..layout.channels).map(|c| 0.5 + c as f32 * 0.3).collect();
        let beta: Vec<f32> = (0..layout.channels).map(|c| c as f32 * 0.2 - 0.3).collect();
        (x, w, gamma, beta)
    }

    /// Outputs and all three gradients equal the definition's (finite differences in f64),
    /// with and without the ReLU, over uneven shapes.
    #[test]
    fn forward_and_backward_match_the_definition() {
        let eps = 1e-5;
        for layout in [
            Layout {
                batch: 3,
                channels: 4,
                plane: 5,
            },
            Layout {
                batch: 1,
                channels: 2,
                plane: 9,
            },
            Layout {
                batch: 2,
                channels: 3,
                plane: 1,
            },
        ] {
            for relu in [false, true] {
                let (x, w, gamma, beta) = data(layout);
                let stats = channel_stats(&x, layout);
                let y = forward(&x, layout, &stats, &gamma, &beta, eps, relu);
                let f64s = |v: &[f32]| v.iter().map(|&a| f64::from(a)).collect::<Vec<f64>>();
                let (x64, g64, b64, w64) = (f64s(&x), f64s(&gamma), f64s(&beta), f64s(&w));
                let want = reference(&x64, layout, &g64, &b64, eps, relu);
                for (a, b) in y.iter().zip(&want) {
                    assert!(
                        (f64::from(*a) - b).abs() < 1e-5,
                        "{layout:?} relu {relu}: y {a} vs {b}"
                    );
                }
                let (dx, dgamma, dbeta) = backward(&x, &w, layout, &stats, &gamma, &beta, eps, relu);
                let objective = |x: &[f64], g: &[f64], b: &[f64]| -> f64 {
                    reference(x, layout, g, b, eps, relu)
                        .iter()
                        .zip(&w64)
                        .map(|(y, w)| y * w)
                        .sum()
                };
                let h = 1e-6;
                let bump = |v: &[f64], i: usize, d: f64| {
                    let mut v = v.to_vec();
                    v[i] += d;
                    v
                };
                for (i, &got) in dx.iter().enumerate() {
                    let fd = (objective(&bump(&x64, i, h), &g64, &b64)
                        - objective(&bump(&x64, i, -h), &g64, &b64))
                        / (2.0 * h);
                    assert!(
                        (f64::from(got) - fd).abs() < 2e-4 * (1.0 + fd.abs()),
                        "{layout:?} relu {relu}: dx[{i}] {got} vs {fd}"
                    );
                }
                for c in 0..layout.channels {
                    let fg = (objective(&x64, &bump(&g64, c, h), &b64)
                        - objective(&x64, &bump(&g64, c, -h), &b64))
                        / (2.0 * h);
                    let fb = (objective(&x64, &g64, &bump(&b64, c, h))
                        - objective(&x64, &g64, &bump(&b64, c, -h)))
                        / (2.0 * h);
                    assert!(
                        (f64::from(dgamma[c]) - fg).abs() < 2e-4 * (1.0 + fg.abs()),
                        "dgamma[{c}] {} vs {fg}",
                        dgamma[c]
                    );
                    assert!(
                        (f64::from(dbeta[c]) - fb).abs() < 2e-4 * (1.0 + fb.abs()),
                        "dbeta[{c}] {} vs {fb}",
                        dbeta[c]
                    );
                }
            }
        }
    }
}
