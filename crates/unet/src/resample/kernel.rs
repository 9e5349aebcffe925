//! The kernels of [`super`] on `f32` slices, every output plane on rayon's pool.

use rayon::prelude::*;

/// The shape of a `[B, C, H, W]` tensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Planes {
    /// Samples.
    pub batch: usize,
    /// Channels.
    pub channels: usize,
    /// Rows.
    pub height: usize,
    /// Columns.
    pub width: usize,
}

impl Planes {
    /// Values of one `H x W` plane.
    pub fn plane(&self) -> usize {
        self.height * self.width
    }

    /// Values of the whole tensor.
    pub fn len(&self) -> usize {
        self.batch * self.channels * self.plane()
    }
}

/// The side of [`max_pool_3x3_s2`]'s output for an input side `n`: `(n - 1) / 2 + 1`, as
/// PyTorch's and burn's `max_pool2d(kernel 3, stride 2, padding 1)`.
pub fn pooled_side(n: usize) -> usize {
    (n.max(1) - 1) / 2 + 1
}

/// ResNet's stem pooling: the maximum of each 3 x 3 window at stride 2, the padding of 1
/// never chosen (negative infinity), of `x` `[B, C, H, W]` (shape `s`); the result
/// `[B, C, H', W']` with the sides of [`pooled_side`].
pub fn max_pool_3x3_s2(x: &[f32], s: Planes) -> Vec<f32> {
    assert_eq!(x.len(), s.len(), "max-pool input length");
    let (h, w) = (s.height, s.width);
    let (oh, ow) = (pooled_side(h), pooled_side(w));
    let mut y = vec![0.0f32; s.batch * s.channels * oh * ow];
    if y.is_empty() {
        return y;
    }
    y.par_chunks_mut(oh * ow)
        .zip(x.par_chunks(h * w))
        .for_each(|(out, src)| {
            for oy in 0..oh {
                let rows = (2 * oy).saturating_sub(1)..(2 * oy + 2).min(h);
                for ox in 0..ow {
                    let cols = (2 * ox).saturating_sub(1)..(2 * ox + 2).min(w);
                    let mut m = f32::NEG_INFINITY;
                    for iy in rows.clone() {
                        for &v in &src[iy * w..][cols.clone()] {
                            m = m.max(v);
                        }
                    }
                    out[oy * ow + ox] = m;
                }
            }
        });
    y
}

/// The decoder's input: `x` `[B, C_x, h, w]` (shape `s`) upsampled to `2h x 2w` by nearest
/// neighbour (each value into a 2 x 2 block) with the channels of `skip` (`[B, C_s, 2h, 2w]`,
/// `skip_channels` of them, none where `skip_channels` is 0) after its own; the result
/// `[B, C_x + C_s, 2h, 2w]`.
pub fn upsample2x_cat(x: &[f32], s: Planes, skip: &[f32], skip_channels: usize) -> Vec<f32> {
    assert_eq!(x.len(), s.len(), "upsampling input length");
    let (h, w) = (s.height, s.width);
    let big = 4 * h * w;
    assert_eq!(skip.len(), s.batch * skip_channels * big, "skip length");
    let channels = s.channels + skip_channels;
    let mut y = vec![0.0f32; s.batch * channels * big];
    if y.is_empty() {
        return y;
    }
    y.par_chunks_mut(big).enumerate().for_each(|(i, out)| {
        let (b, c) = (i / channels, i % channels);
        if c < s.channels {
            let src = &x[(b * s.channels + c) * h * w..][..h * w];
            for (row, pair) in src.chunks_exact(w).zip(out.chunks_exact_mut(4 * w)) {
                let (top, bottom) = pair.split_at_mut(2 * w);
                for (o, &v) in top.chunks_exact_mut(2).zip(row) {
                    o[0] = v;
                    o[1] = v;
                }
                bottom.copy_from_slice(top);
            }
        } else {
            let k = c - s.channels;
            out.copy_from_slice(&skip[(b * skip_channels + k) * big..][..big]);
        }
    });
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(n: usize, seed: usize) -> Vec<f32> {
        (0..n)
            .map(|i| ((i * 2654435761 + seed) % 1000) as f32 / 100.0 - 5.0)
            .collect()
    }

    /// The pooling against its definition, on even and odd sides and a 1 x 1 image.
    #[test]
    fn max_pool_is_the_maximum_of_each_clipped_window() {
        for (h, w) in [(8, 8), (7, 5), (1, 1), (2, 3)] {
            let s = Planes {
                batch: 2,
                channels: 3,
                height: h,
                width: w,
            };
            let x = values(s.len(), h * 31 + w);
            let y = max_pool_3x3_s2(&x, s);
            let (oh, ow) = (pooled_side(h), pooled_side(w));
            assert_eq!(y.len(), 6 * oh * ow);
            for p in 0..6 {
                for oy in 0..oh {
                    for ox in 0..ow {
                        let mut m = f32::NEG_INFINITY;
                        for dy in -1i64..=1 {
                            for dx in -1i64..=1 {
                                let (iy, ix) = (2 * oy as i64 + dy, 2 * ox as i64 + dx);
                                if (0..h as i64).contains(&iy) && (0..w as i64).contains(&ix) {
                                    m = m.max(x[p * h * w + iy as usize * w + ix as usize]);
                                }
                            }
                        }
                        assert_eq!(y[(p * oh + oy) * ow + ox], m, "{h}x{w} plane {p} ({oy}, {ox})");
                    }
                }
            }
        }
    }

    /// Each upsampled value at its 2 x 2 block, the skip's channels after, sample by sample.
    #[test]
    fn upsampling_repeats_each_value_and_appends_the_skip() {
        let s = Planes {
            batch: 2,
            channels: 3,
            height: 3,
            width: 4,
        };
        let x = values(s.len(), 1);
        for skip_channels in [0, 2] {
            let skip = values(2 * skip_channels * 48, 2);
            let y = upsample2x_cat(&x, s, &skip, skip_channels);
            let c = 3 + skip_channels;
            assert_eq!(y.len(), 2 * c * 48);
            for b in 0..2 {
                for k in 0..c {
                    for oy in 0..6 {
                        for ox in 0..8 {
                            let want = if k < 3 {
                                x[((b * 3 + k) * 3 + oy / 2) * 4 + ox / 2]
                            } else {
                                skip[((b * skip_channels + k - 3) * 6 + oy) * 8 + ox]
                            };
                            assert_eq!(y[((b * c + k) * 6 + oy) * 8 + ox], want);
                        }
                    }
                }
            }
        }
    }
}
