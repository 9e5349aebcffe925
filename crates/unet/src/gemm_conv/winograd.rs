//! Winograd's minimal filtering F(2 x 2, 3 x 3) for the 3 x 3, stride-1, padding-1
//! convolutions that make up most of the U-Net (Lavin and Gray, "Fast Algorithms for
//! Convolutional Neural Networks", 2016).
//!
//! Each 2 x 2 block of outputs ("tile") is `Y = Aᵀ [(G g Gᵀ) ⊙ (Bᵀ d B)] A` for the 4 x 4
//! input patch `d` and each 3 x 3 filter `g`: summed over input channels, the elementwise
//! products become 16 independent GEMMs `M_t [C_out, tiles] = U_t [C_out, C_in] x V_t [C_in,
//! tiles]`, with 16 multiplications per tile and channel pair instead of the 36 of direct
//! convolution (2.25x fewer), and a transformed input 4x the input's size instead of
//! im2col's 9x. The input gradient of such a convolution is itself one (of `dY` by the
//! filters transposed and rotated by 180 degrees), so it runs here too.

use rayon::prelude::*;

use super::kernel::ConvGeometry;
use super::matmul::{Accumulate, MatMut, MatRef, matmul_serial};

/// Products per tile: the 4 x 4 transformed patch.
const TAPS: usize = 16;

/// The most `f32`s one chunk's transformed input may hold (4 MiB), so that each of the 16
/// GEMMs' right-hand matrices (1/16 of it) stays in cache.
const TILE_BUDGET: usize = 1 << 20;

/// The fewest tiles (GEMM columns) a chunk gets where the batch has them.
const MIN_TILES: usize = 256;

/// The fewest tiles (batch x tiles per image) for which Winograd runs: below, the filter
/// transform (per call, as large as 16/9 of the weights) and GEMMs only a few columns wide
/// cost more than the multiplications saved, and im2col + GEMM runs instead.
pub const MIN_WINOGRAD_TILES: usize = 64;

/// Whether F(2 x 2, 3 x 3) computes this convolution: 3 x 3, stride 1, padding 1, and at
/// least [`MIN_WINOGRAD_TILES`] tiles in the batch.
pub fn applies(g: &ConvGeometry) -> bool {
    let tiles = g.batch * g.height.div_ceil(2) * g.width.div_ceil(2);
    computes(g) && tiles >= MIN_WINOGRAD_TILES
}

/// Whether F(2 x 2, 3 x 3) can compute this convolution at all: 3 x 3, stride 1, padding 1.
pub fn computes(g: &ConvGeometry) -> bool {
    g.kernel == 3 && g.stride == 1 && g.padding == 1
}

/// The convolution `y = W * x (+ b)`, as [`super::kernel::forward`] (same slices and shapes).
pub fn forward(x: &[f32], weight: &[f32], bias: Option<&[f32]>, g: &ConvGeometry) -> Vec<f32> {
    assert!(computes(g), "Winograd F(2x2, 3x3) of {g:?}");
    let u = transform_filters(weight, g.channels_out, g.channels_in, Orientation::AsStored);
    convolve(x, &u, bias, g)
}

/// The input gradient `dx [B, C_in, H, W]` of the convolution of `g` given `dy [B, C_out, H,
/// W]`: the convolution of `dy` by `W` with its channel axes swapped and its taps rotated by
/// 180 degrees.
pub fn input_gradient(dy: &[f32], weight: &[f32], g: &ConvGeometry) -> Vec<f32> {
    assert!(computes(g), "Winograd F(2x2, 3x3) of {g:?}");
    let (co, ci) = (g.channels_out, g.channels_in);
    let u = transform_filters(weight, co, ci, Orientation::Rotated);
    let transposed = ConvGeometry {
        channels_in: co,
        channels_out: ci,
        height: g.out_height(),
        width: g.out_width(),
        ..*g
    };
    convolve(dy, &u, None, &transposed)
}

/// Which filters [`transform_filters`] transforms.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Orientation {
    /// `W [C_out, C_in, 3, 3]` as stored: the forward convolution.
    AsStored,
    /// `W'[i, o, kh, kw] = W[o, i, 2 - kh, 2 - kw]`: the convolution that is the input
    /// gradient.
    Rotated,
}

/// `U = G g Gᵀ` for every filter of `weight` (`[co, ci, 3, 3]`) in the given orientation,
/// laid out `[outputs][16][inputs]` (the GEMM for tap `t` reads row `t` of each output
/// channel's block).
fn transform_filters(weight: &[f32], co: usize, ci: usize, orientation: Orientation) -> Vec<f32> {
    let (outputs, inputs) = match orientation {
        Orientation::AsStored => (co, ci),
        Orientation::Rotated => (ci, co),
    };
    let mut u = vec![0.0; outputs * TAPS * inputs];
    u.par_chunks_mut(TAPS * inputs).enumerate().for_each(|(o, dst)| {
        for i in 0..inputs {
            let f: [f32; 9] = match orientation {
                Orientation::AsStored => weight[(o * ci + i) * 9..][..9].try_into().expect("9 taps"),
                Orientation::Rotated => {
                    let src = &weight[(i * ci + o) * 9..][..9];
                    std::array::from_fn(|k| src[8 - k])
                }
            };
            // G g: rows g0, (g0 + g1 + g2) / 2, (g0 - g1 + g2) / 2, g2.
            let mut h = [[0.0f32; 3]; 4];
            for c in 0..3 {
                let (g0, g1, g2) = (f[c], f[3 + c], f[6 + c]);
                h[0][c] = g0;
                h[1][c] = 0.5 * (g0 + g1 + g2);
                h[2][c] = 0.5 * (g0 - g1 + g2);
                h[3][c] = g2;
            }
            // (G g) Gᵀ, the same on the columns.
            for (r, row) in h.iter().enumerate() {
                let [a, b, c] = *row;
                let out = [a, 0.5 * (a + b + c), 0.5 * (a - b + c), c];
                for (q, v) in out.into_iter().enumerate() {
                    dst[(4 * r + q) * inputs + i] = v;
                }
            }
        }
    });
    u
}

/// The convolution of `x` by filters already transformed into `u` (`[C_out][16][C_in]`).
fn convolve(x: &[f32], u: &[f32], bias: Option<&[f32]>, g: &ConvGeometry) -> Vec<f32> {
    let (ci, co) = (g.channels_in, g.channels_out);
    let (h, w) = (g.height, g.width);
    assert_eq!(x.len(), g.batch * ci * h * w, "input length");
    assert_eq!(u.len(), co * TAPS * ci, "transformed filter length");
    let tiles = h.div_ceil(2) * w.div_ceil(2);
    let by_budget = TILE_BUDGET / (TAPS * ci * tiles).max(1);
    let chunk = by_budget.max(MIN_TILES.div_ceil(tiles)).clamp(1, g.batch.max(1));
    let mut y = vec![0.0; g.batch * co * h * w];
    let mut v = Vec::new();
    let mut m = Vec::new();
    for first in (0..g.batch).step_by(chunk) {
        let count = chunk.min(g.batch - first);
        let n = count * tiles;
        v.resize(ci * TAPS * n, 0.0);
        m.resize(TAPS * co * n, 0.0);
        transform_input(x, g, first, count, &mut v);
        // M_t [C_out, n] = U_t [C_out, C_in] x V_t [C_in, n], the 16 products in parallel.
        m.par_chunks_mut(co * n).enumerate().for_each(|(t, mt)| {
            matmul_serial(
                MatMut::row_major(mt, co, n),
                Accumulate::No,
                MatRef::strided(&u[t * ci..], co, ci, TAPS * ci, 1),
                MatRef::strided(&v[t * n..], ci, n, TAPS * n, 1),
            );
        });
        let plane = h * w;
        let out = &mut y[first * co * plane..(first + count) * co * plane];
        transform_output(&m, g, count, bias, out);
    }
    y
}

/// `V = Bᵀ d B` for every 4 x 4 patch of samples `first..first + count` (patches start at
/// every even row and column, minus the padding), laid out `[C_in][16][count tiles]`.
/// Vectorised along the rows: `Bᵀ d` is four line-wide combinations of the four input rows a
/// row of tiles reads, and each of the 16 outputs is then one contiguous run of tiles.
fn transform_input(x: &[f32], g: &ConvGeometry, first: usize, count: usize, v: &mut [f32]) {
    let (ci, h, w) = (g.channels_in, g.height, g.width);
    let (th, tw) = (h.div_ceil(2), w.div_ceil(2));
    let tiles = th * tw;
    let n = count * tiles;
    // A padded line: entry j holds input column j - 1, zero outside the image.
    let wp = 2 * tw + 2;
    v.par_chunks_mut(TAPS * n).enumerate().for_each_init(
        || vec![0.0f32; 8 * wp],
        |buf, (c, vc)| {
            let (lines, e) = buf.split_at_mut(4 * wp);
            for s in 0..count {
                let src = &x[((first + s) * ci + c) * h * w..][..h * w];
                for ty in 0..th {
                    for (r, line) in lines.chunks_exact_mut(wp).enumerate() {
                        match (2 * ty + r).checked_sub(1).filter(|&iy| iy < h) {
                            Some(iy) => {
                                line[0] = 0.0;
                                line[1..=w].copy_from_slice(&src[iy * w..][..w]);
                                line[w + 1..].fill(0.0);
                            }
                            None => line.fill(0.0),
                        }
                    }
                    // Bᵀ d: rows d0 - d2, d1 + d2, d2 - d1, d1 - d3.
                    let (l0, rest) = lines.split_at(wp);
                    let (l1, rest) = rest.split_at(wp);
                    let (l2, l3) = rest.split_at(wp);
                    let (e0, rest) = e.split_at_mut(wp);
                    let (e1, rest) = rest.split_at_mut(wp);
                    let (e2, e3) = rest.split_at_mut(wp);
                    for j in 0..wp {
                        e0[j] = l0[j] - l2[j];
                        e1[j] = l1[j] + l2[j];
                        e2[j] = l2[j] - l1[j];
                        e3[j] = l1[j] - l3[j];
                    }
                    // (Bᵀ d) B: the same on the four columns 2 tx .. 2 tx + 3 of each tile.
                    let base = s * tiles + ty * tw;
                    for (r, er) in [&*e0, &*e1, &*e2, &*e3].into_iter().enumerate() {
                        let row = |q: usize| (4 * r + q) * n + base;
                        let out = &mut vc[row(0)..][..tw];
                        out.iter_mut()
                            .enumerate()
                            .for_each(|(t, o)| *o = er[2 * t] - er[2 * t + 2]);
                        let out = &mut vc[row(1)..][..tw];
                        out.iter_mut()
                            .enumerate()
                            .for_each(|(t, o)| *o = er[2 * t + 1] + er[2 * t + 2]);
                        let out = &mut vc[row(2)..][..tw];
                        out.iter_mut()
                            .enumerate()
                            .for_each(|(t, o)| *o = er[2 * t + 2] - er[2 * t + 1]);
                        let out = &mut vc[row(3)..][..tw];
                        out.iter_mut()
                            .enumerate()
                            .for_each(|(t, o)| *o = er[2 * t + 1] - er[2 * t + 3]);
                    }
                }
            }
        },
    );
}

/// `Y = Aᵀ M A` (+ bias) for every tile, into `out` (`[count, C_out, H, W]`), vectorised
/// along each row of tiles as [`transform_input`] is.
fn transform_output(m: &[f32], g: &ConvGeometry, count: usize, bias: Option<&[f32]>, out: &mut [f32]) {
    let (co, h, w) = (g.channels_out, g.height, g.width);
    let (th, tw) = (h.div_ceil(2), w.div_ceil(2));
    let tiles = th * tw;
    let n = count * tiles;
    out.par_chunks_mut(h * w).enumerate().for_each_init(
        || vec![0.0f32; 8 * tw],
        |buf, (i, plane)| {
            let (s, c) = (i / co, i % co);
            let b = bias.map_or(0.0, |b| b[c]);
            for ty in 0..th {
                let base = s * tiles + ty * tw;
                let row = |t: usize| &m[(t * co + c) * n + base..][..tw];
                // Aᵀ M: rows m0 + m1 + m2 and m1 - m2 - m3, for each of the 4 columns q.
                let (a0, a1) = buf.split_at_mut(4 * tw);
                for q in 0..4 {
                    let (m0, m1, m2, m3) = (row(q), row(4 + q), row(8 + q), row(12 + q));
                    let top = &mut a0[q * tw..][..tw];
                    let bottom = &mut a1[q * tw..][..tw];
                    for t in 0..tw {
                        top[t] = m0[t] + m1[t] + m2[t];
                        bottom[t] = m1[t] - m2[t] - m3[t];
                    }
                }
                // (Aᵀ M) A: columns a0 + a1 + a2 and a1 - a2 - a3.
                for (r, a) in [&*a0, &*a1].into_iter().enumerate() {
                    let oy = 2 * ty + r;
                    if oy >= h {
                        continue;
                    }
                    let (q0, q1, q2, q3) = (&a[..tw], &a[tw..2 * tw], &a[2 * tw..3 * tw], &a[3 * tw..]);
                    let line = &mut plane[oy * w..(oy + 1) * w];
                    for (t, pair) in line.chunks_mut(2).enumerate() {
                        pair[0] = q0[t] + q1[t] + q2[t] + b;
                        if let Some(second) = pair.get_mut(1) {
                            *second = q1[t] - q2[t] - q3[t] + b;
                        }
                    }
                }
            }
        },
    );
}

#[cfg(test)]
mod tests {
    use super::super::kernel;
    use super::*;

    fn values(n: usize, seed: usize) -> Vec<f32> {
        (0..n)
            .map(|i| (((i + seed) * 7919) % 101) as f32 / 50.0 - 1.0)
            .collect()
    }

    fn geometry(batch: usize, ci: usize, h: usize, w: usize, co: usize) -> ConvGeometry {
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

    /// Winograd's result equals the im2col + GEMM convolution's, on even and odd sizes,
    /// a 1 x 1 and a 2 x 2 image (one tile, mostly padding) and a batch split into chunks.
    #[test]
    fn winograd_equals_im2col() {
        for g in [
            geometry(2, 5, 8, 8, 4),
            geometry(3, 4, 7, 9, 6),
            geometry(4, 16, 2, 2, 8),
            geometry(2, 3, 1, 1, 2),
            geometry(9, 64, 16, 16, 3),
        ] {
            let x = values(g.batch * g.channels_in * g.height * g.width, 1);
            let wt = values(g.channels_out * g.channels_in * 9, 2);
            let b = values(g.channels_out, 3);
            let want = kernel::im2col_forward(&x, &wt, Some(&b), &g);
            let got = forward(&x, &wt, Some(&b), &g);
            let err = got
                .iter()
                .zip(&want)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(err < 1e-4, "{g:?}: differs by {err}");
        }
    }

    /// The input gradient through the rotated filters equals im2col's (col2im of `Wᵀ dY`).
    #[test]
    fn winograd_input_gradient_equals_im2col() {
        for g in [
            geometry(2, 5, 8, 8, 4),
            geometry(3, 4, 7, 9, 6),
            geometry(4, 16, 2, 2, 8),
        ] {
            let x = values(g.batch * g.channels_in * g.height * g.width, 4);
            let wt = values(g.channels_out * g.channels_in * 9, 5);
            let dy = values(g.batch * g.channels_out * g.height * g.width, 6);
            let got = input_gradient(&dy, &wt, &g);
            let want = kernel::im2col_input_gradient(&x, &wt, &dy, &g);
            let err = got
                .iter()
                .zip(&want)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(err < 1e-4, "{g:?}: differs by {err}");
        }
    }
}
