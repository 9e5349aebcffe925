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
//! filters transposed and rotated by 180 degrees), so it runs here too, and the weight
//! gradient is the adjoint of the tile transforms: `dU_t = dM_t x V_tᵀ` with `dM = A dY Aᵀ`,
//! then `dW = Gᵀ dU G`.
//!
//! With at least two samples per thread, each thread takes whole samples through the input
//! transform, its 16 GEMMs and the output transform, so that its tiles and products stay in
//! its own caches; smaller batches split each step across the threads instead.

use super::epilogue::Epilogue;
use rayon::prelude::*;

use super::geometry::ConvGeometry;
use super::matmul::{Accumulate, MatMut, MatRef, matmul_serial};
use super::scratch::{COLUMNS, PRODUCT, Scratch};

/// Products per tile: the 4 x 4 transformed patch.
const TAPS: usize = 16;

/// The most `f32`s one chunk's transformed input may hold (4 MiB), so that each of the
/// GEMMs' right-hand matrices (one tap's share of it) stays in cache.
const TILE_BUDGET: usize = 1 << 20;

/// How a Winograd convolution splits its batch: its taps per tile and the fewest tiles (GEMM
/// columns) a chunk gets where the batch has them.
#[derive(Clone, Copy, Debug)]
pub(super) struct Tiling {
    /// Products per tile (16 for F(2x2, 3x3), 36 for F(4x4, 3x3)).
    pub taps: usize,
    /// The fewest tiles per chunk.
    pub min_tiles: usize,
}

/// F(2 x 2, 3 x 3)'s tiling.
const F2: Tiling = Tiling {
    taps: TAPS,
    min_tiles: 256,
};

impl Tiling {
    /// Samples per chunk for transformed data of `channels` channels and `tiles` tiles per
    /// sample: as many as [`TILE_BUDGET`] allows, but at least `min_tiles` tiles, at least
    /// one sample and at most the batch.
    pub(super) fn samples_per_chunk(self, g: &ConvGeometry, channels: usize, tiles: usize) -> usize {
        let by_budget = TILE_BUDGET / (self.taps * channels * tiles).max(1);
        by_budget
            .max(self.min_tiles.div_ceil(tiles))
            .clamp(1, g.batch.max(1))
    }

    /// `dU_t [C_out, C_in] = Σ dM_t x V_tᵀ` over the batch, in chunks of
    /// [`Tiling::samples_per_chunk`] samples, laid out `[taps][C_out][C_in]`: the weight
    /// gradient in the Winograd domain, before `dW = Gᵀ dU G`. `transform_input(first, count,
    /// v)` writes the chunk's transformed input `V` (`[C_in][taps][n]`, `n` its tiles),
    /// `pull_back(first, count, dm)` its pulled-back output gradient `dM` (`[C_out][taps][n]`);
    /// the `taps` GEMMs run in parallel.
    pub(super) fn weight_products(
        self,
        g: &ConvGeometry,
        tiles: usize,
        transform_input: impl Fn(usize, usize, &mut [f32]),
        pull_back: impl Fn(usize, usize, &mut [f32]),
    ) -> Vec<f32> {
        let (ci, co, taps) = (g.channels_in, g.channels_out, self.taps);
        let chunk = self.samples_per_chunk(g, ci.max(co), tiles);
        let mut du = vec![0.0f32; taps * co * ci];
        let mut v_buf = Scratch::take(&COLUMNS);
        let mut m_buf = Scratch::take(&PRODUCT);
        for first in (0..g.batch).step_by(chunk) {
            let count = chunk.min(g.batch - first);
            let n = count * tiles;
            let v = v_buf.get(ci * taps * n);
            transform_input(first, count, v);
            let v = &*v;
            let dm = m_buf.get(co * taps * n);
            pull_back(first, count, dm);
            let dm = &*dm;
            let accumulate = if first == 0 {
                Accumulate::No
            } else {
                Accumulate::Yes
            };
            // dU_t [C_out, C_in] (+)= dM_t [C_out, n] x V_tᵀ [n, C_in], the taps in parallel.
            du.par_chunks_mut(co * ci).enumerate().for_each(|(t, dut)| {
                matmul_serial(
                    MatMut::row_major(dut, co, ci),
                    accumulate,
                    MatRef::strided(&dm[t * n..], co, n, taps * n, 1),
                    MatRef::strided(&v[t * n..], n, ci, 1, taps * n),
                );
            });
        }
        du
    }

    /// Runs a convolution of `g` (`tiles` tiles per image, `channels_in` transformed) into a
    /// new `y` (`[B, C_out, H, W]`) as `chunk(first, count, out, threads)` calls over the
    /// batch, each chunk's output then through `epilogue` while it is in cache: with at least
    /// two samples per thread, each thread takes whole samples (its transformed tiles and
    /// products stay in its own caches); otherwise chunks of [`Tiling::samples_per_chunk`]
    /// samples, each spread over every thread.
    pub(super) fn over_batch<F>(
        self,
        g: &ConvGeometry,
        tiles: usize,
        epilogue: Epilogue,
        chunk: F,
    ) -> Vec<f32>
    where
        F: Fn(usize, usize, &mut [f32], Threads) + Sync,
    {
        let sample = g.channels_out * g.out_plane();
        let mut y = vec![0.0; g.batch * sample];
        let run = |first: usize, out: &mut [f32], threads: Threads| {
            chunk(first, out.len() / sample, out, threads);
            epilogue.apply(out, first * sample, threads == Threads::All);
        };
        let threads = rayon::current_num_threads();
        if g.batch >= 2 * threads {
            let per_task = self.min_tiles.div_ceil(tiles).clamp(1, g.batch / threads);
            y.par_chunks_mut(per_task * sample)
                .enumerate()
                .for_each(|(k, out)| run(k * per_task, out, Threads::One));
        } else {
            let per_chunk = self.samples_per_chunk(g, g.channels_in, tiles);
            for (k, out) in y.chunks_mut(per_chunk * sample).enumerate() {
                run(k * per_chunk, out, Threads::All);
            }
        }
        y
    }
}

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

/// The convolution `y = W * x (+ b)`, as [`super::dispatch::forward`] (same slices and shapes).
pub fn forward(x: &[f32], weight: &[f32], bias: Option<&[f32]>, g: &ConvGeometry) -> Vec<f32> {
    assert!(computes(g), "Winograd F(2x2, 3x3) of {g:?}");
    let u = transform_filters(weight, g.channels_out, g.channels_in, Orientation::AsStored);
    convolve(x, &u, bias, g, Epilogue::NONE)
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
    convolve(dy, &u, None, &transposed, Epilogue::NONE)
}

/// Which filters [`transform_filters`] transforms.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Orientation {
    /// `W [C_out, C_in, 3, 3]` as stored: the forward convolution.
    AsStored,
    /// `W'[i, o, kh, kw] = W[o, i, 2 - kh, 2 - kw]`: the convolution that is the input
    /// gradient.
    Rotated,
}

/// The weight gradient `dW [C_out, C_in, 3, 3]` of the convolution of `g` at input `x` given
/// `dy`, in the Winograd domain: with `V` the transformed input tiles and `dM = A dY Aᵀ` the
/// output gradient's tiles pulled back through the output transform, `dU_t = dM_t x V_tᵀ`
/// (16 GEMMs summed over tiles) and `dW = Gᵀ dU G`: the adjoint of `Y = Aᵀ [(G g Gᵀ) ⊙ V] A`.
pub fn weight_gradient(x: &[f32], dy: &[f32], g: &ConvGeometry) -> Vec<f32> {
    assert!(computes(g), "Winograd F(2x2, 3x3) of {g:?}");
    let (ci, co) = (g.channels_in, g.channels_out);
    let (h, w) = (g.height, g.width);
    assert_eq!(x.len(), g.batch * ci * h * w, "input length");
    assert_eq!(dy.len(), g.batch * co * h * w, "output gradient length");
    let tiles = h.div_ceil(2) * w.div_ceil(2);
    let du = F2.weight_products(
        g,
        tiles,
        |first, count, v| transform_input(x, g, first, count, v, Threads::All),
        |first, count, dm| pull_back_output_gradient(dy, g, first, count, dm),
    );
    // dW = Gᵀ dU G: rows dU0 + (dU1 + dU2) / 2, (dU1 - dU2) / 2, (dU1 + dU2) / 2 + dU3.
    let mut dw = vec![0.0f32; co * ci * 9];
    dw.par_chunks_mut(ci * 9).enumerate().for_each(|(o, dst)| {
        for i in 0..ci {
            let at = |t: usize| du[(t * co + o) * ci + i];
            let pull = |u0: f32, u1: f32, u2: f32, u3: f32| {
                [u0 + 0.5 * (u1 + u2), 0.5 * (u1 - u2), 0.5 * (u1 + u2) + u3]
            };
            // Gᵀ dU, column by column q: cols[q] holds rows 0..3 of column q.
            let cols: [[f32; 3]; 4] = std::array::from_fn(|q| pull(at(q), at(4 + q), at(8 + q), at(12 + q)));
            // (Gᵀ dU) G, row by row.
            let out = &mut dst[i * 9..][..9];
            for (a, taps) in out.chunks_exact_mut(3).enumerate() {
                taps.copy_from_slice(&pull(cols[0][a], cols[1][a], cols[2][a], cols[3][a]));
            }
        }
    });
    dw
}

/// `dM = A dY Aᵀ` for every 2 x 2 tile of the output gradient of samples `first..first +
/// count` (the adjoint of the output transform), laid out `[C_out][16][count tiles]`: with
/// `A dY` = rows y0, y0 + y1, y0 - y1, -y1, and the same on the columns.
fn pull_back_output_gradient(dy: &[f32], g: &ConvGeometry, first: usize, count: usize, dm: &mut [f32]) {
    let (co, h, w) = (g.channels_out, g.height, g.width);
    let (th, tw) = (h.div_ceil(2), w.div_ceil(2));
    let tiles = th * tw;
    let n = count * tiles;
    dm.par_chunks_mut(TAPS * n).enumerate().for_each_init(
        || vec![0.0f32; 12 * tw],
        |buf, (c, dc)| {
            let (split, rows) = buf.split_at_mut(4 * tw);
            for s in 0..count {
                let src = &dy[((first + s) * co + c) * h * w..][..h * w];
                for ty in 0..th {
                    // split: [row r][even, odd columns][tw] of the output rows 2 ty + r.
                    split.fill(0.0);
                    for r in 0..2 {
                        let oy = 2 * ty + r;
                        if oy >= h {
                            continue;
                        }
                        let (even, odd) = split[2 * r * tw..][..2 * tw].split_at_mut(tw);
                        let pairs = src[oy * w..][..w].chunks_exact(2);
                        if let &[last] = pairs.remainder() {
                            even[w / 2] = last;
                        }
                        for ((e, o), pair) in even.iter_mut().zip(odd.iter_mut()).zip(pairs) {
                            *e = pair[0];
                            *o = pair[1];
                        }
                    }
                    // A dY: rows y0, y0 + y1, y0 - y1, -y1 (each an even and an odd half).
                    let (y0, y1) = split.split_at(2 * tw);
                    let (r0, rest) = rows.split_at_mut(2 * tw);
                    let (r1, r2) = rest.split_at_mut(2 * tw);
                    for j in 0..2 * tw {
                        r0[j] = y0[j] + y1[j];
                        r1[j] = y0[j] - y1[j];
                        r2[j] = -y1[j];
                    }
                    let base = s * tiles + ty * tw;
                    for (r, row) in [y0, &*r0, &*r1, &*r2].into_iter().enumerate() {
                        let (even, odd) = row.split_at(tw);
                        let at = |q: usize| (4 * r + q) * n + base;
                        dc[at(0)..][..tw].copy_from_slice(even);
                        combine(&mut dc[at(1)..][..tw], even, odd, |a, b| a + b);
                        combine(&mut dc[at(2)..][..tw], even, odd, |a, b| a - b);
                        combine(&mut dc[at(3)..][..tw], odd, odd, |a, _| -a);
                    }
                }
            }
        },
    );
}

/// `U = G g Gᵀ` for every filter of `weight` (`[co, ci, 3, 3]`) in the given orientation,
/// laid out `[outputs][16][inputs]` (the GEMM for tap `t` reads row `t` of each output
/// channel's block).
pub(super) fn transform_filters(weight: &[f32], co: usize, ci: usize, orientation: Orientation) -> Vec<f32> {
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

/// The convolution of `x` by filters already transformed into `u` (`[C_out][16][C_in]`), then
/// `epilogue` on each chunk of samples as it is written.
pub(super) fn convolve(
    x: &[f32],
    u: &[f32],
    bias: Option<&[f32]>,
    g: &ConvGeometry,
    epilogue: Epilogue,
) -> Vec<f32> {
    let (ci, co) = (g.channels_in, g.channels_out);
    let (h, w) = (g.height, g.width);
    assert_eq!(x.len(), g.batch * ci * h * w, "input length");
    assert_eq!(u.len(), co * TAPS * ci, "transformed filter length");
    let tiles = h.div_ceil(2) * w.div_ceil(2);
    F2.over_batch(g, tiles, epilogue, |first, count, out, threads| {
        convolve_chunk(x, u, bias, g, first, count, out, threads);
    })
}

/// Whether a step spreads its work over every rayon thread or runs on the caller's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Threads {
    All,
    One,
}

impl Threads {
    /// `f(scratch, (i, chunk))` for every `len`-long chunk of `data`, with a scratch buffer of
    /// `scratch` floats per thread, reused across that thread's chunks (zero only when new:
    /// `f` writes what it reads).
    pub(super) fn for_each_chunk<F>(self, data: &mut [f32], len: usize, scratch: usize, f: F)
    where
        F: Fn(&mut Vec<f32>, (usize, &mut [f32])) + Send + Sync,
    {
        match self {
            Threads::All => data
                .par_chunks_mut(len)
                .enumerate()
                .for_each_init(|| vec![0.0f32; scratch], f),
            Threads::One => {
                let mut buf = vec![0.0f32; scratch];
                data.chunks_mut(len)
                    .enumerate()
                    .for_each(|item| f(&mut buf, item));
            }
        }
    }
}

/// Samples `first..first + count` of [`convolve`], into `out` (`[count, C_out, H, W]`).
#[allow(clippy::too_many_arguments)]
fn convolve_chunk(
    x: &[f32],
    u: &[f32],
    bias: Option<&[f32]>,
    g: &ConvGeometry,
    first: usize,
    count: usize,
    out: &mut [f32],
    threads: Threads,
) {
    let (ci, co) = (g.channels_in, g.channels_out);
    let n = count * g.height.div_ceil(2) * g.width.div_ceil(2);
    let mut v_buf = Scratch::take(&COLUMNS);
    let mut m_buf = Scratch::take(&PRODUCT);
    let v = v_buf.get(ci * TAPS * n);
    transform_input(x, g, first, count, v, threads);
    let v = &*v;
    let m = m_buf.get(TAPS * co * n);
    // M_t [C_out, n] = U_t [C_out, C_in] x V_t [C_in, n].
    threads.for_each_chunk(m, co * n, 0, |_, (t, mt)| {
        matmul_serial(
            MatMut::row_major(mt, co, n),
            Accumulate::No,
            MatRef::strided(&u[t * ci..], co, ci, TAPS * ci, 1),
            MatRef::strided(&v[t * n..], ci, n, TAPS * n, 1),
        );
    });
    transform_output(m, g, count, bias, out, threads);
}

/// `V = Bᵀ d B` for every 4 x 4 patch of samples `first..first + count` (patches start at
/// every even row and column, minus the padding), laid out `[C_in][16][count tiles]`.
///
/// Vectorised along each row of tiles: the four input rows it reads are split into even and
/// odd (padded) columns, `Bᵀ d` is four line-wide combinations of them, and each of the 16
/// outputs is then one unit-stride combination of those lines, written as a contiguous run.
fn transform_input(x: &[f32], g: &ConvGeometry, first: usize, count: usize, v: &mut [f32], threads: Threads) {
    let (ci, h, w) = (g.channels_in, g.height, g.width);
    let (th, tw) = (h.div_ceil(2), w.div_ceil(2));
    let tiles = th * tw;
    let n = count * tiles;
    // Padded column j holds input column j - 1; tile t reads padded columns 2t .. 2t + 3,
    // that is even[t], odd[t], even[t + 1], odd[t + 1] with even[k] = padded[2k].
    let half = tw + 1;
    let run = |buf: &mut Vec<f32>, (c, vc): (usize, &mut [f32])| {
        let (lines, e) = buf.split_at_mut(8 * half);
        for s in 0..count {
            let src = &x[((first + s) * ci + c) * h * w..][..h * w];
            for ty in 0..th {
                // lines: [row r][even, odd][half] for the input rows 2 ty - 1 + r.
                for (r, pair) in lines.chunks_exact_mut(2 * half).enumerate() {
                    let (even, odd) = pair.split_at_mut(half);
                    even.fill(0.0);
                    odd.fill(0.0);
                    if let Some(iy) = (2 * ty + r).checked_sub(1).filter(|&iy| iy < h) {
                        let row = &src[iy * w..][..w];
                        // Input column ix sits at padded ix + 1: even ix -> odd[ix / 2], odd
                        // ix -> even[(ix + 1) / 2].
                        let pairs = row.chunks_exact(2);
                        if let &[last] = pairs.remainder() {
                            odd[w / 2] = last;
                        }
                        for ((o, e), pair) in odd.iter_mut().zip(&mut even[1..]).zip(pairs) {
                            *o = pair[0];
                            *e = pair[1];
                        }
                    }
                }
                // Bᵀ d: rows d0 - d2, d1 + d2, d2 - d1, d1 - d3, on the even and odd halves.
                let (l0, rest) = lines.split_at(2 * half);
                let (l1, rest) = rest.split_at(2 * half);
                let (l2, l3) = rest.split_at(2 * half);
                let (e0, rest) = e.split_at_mut(2 * half);
                let (e1, rest) = rest.split_at_mut(2 * half);
                let (e2, e3) = rest.split_at_mut(2 * half);
                for j in 0..2 * half {
                    e0[j] = l0[j] - l2[j];
                    e1[j] = l1[j] + l2[j];
                    e2[j] = l2[j] - l1[j];
                    e3[j] = l1[j] - l3[j];
                }
                // (Bᵀ d) B on each row: even[t] - even[t + 1], odd[t] + even[t + 1],
                // even[t + 1] - odd[t], odd[t] - odd[t + 1].
                let base = s * tiles + ty * tw;
                for (r, er) in [&*e0, &*e1, &*e2, &*e3].into_iter().enumerate() {
                    let (even, odd) = er.split_at(half);
                    let (ev0, ev1, od0, od1) = (&even[..tw], &even[1..], &odd[..tw], &odd[1..]);
                    let row = |q: usize| (4 * r + q) * n + base;
                    combine(&mut vc[row(0)..][..tw], ev0, ev1, |a, b| a - b);
                    combine(&mut vc[row(1)..][..tw], od0, ev1, |a, b| a + b);
                    combine(&mut vc[row(2)..][..tw], ev1, od0, |a, b| a - b);
                    combine(&mut vc[row(3)..][..tw], od0, od1, |a, b| a - b);
                }
            }
        }
    };
    threads.for_each_chunk(v, TAPS * n, 16 * half, run);
}

/// `out[i] = f(a[i], b[i])`, in a form the compiler vectorises.
#[inline(always)]
fn combine(out: &mut [f32], a: &[f32], b: &[f32], f: impl Fn(f32, f32) -> f32) {
    for ((o, &a), &b) in out.iter_mut().zip(a).zip(b) {
        *o = f(a, b);
    }
}

/// `Y = Aᵀ M A` (+ bias) for every tile, into `out` (`[count, C_out, H, W]`), vectorised
/// over all the tiles of an image at once: `Aᵀ M` is 8 unit-stride combinations of the 16
/// product rows, `(Aᵀ M) A` 4 more, interleaved into the image at the end.
fn transform_output(
    m: &[f32],
    g: &ConvGeometry,
    count: usize,
    bias: Option<&[f32]>,
    out: &mut [f32],
    threads: Threads,
) {
    let (co, h, w) = (g.channels_out, g.height, g.width);
    let (th, tw) = (h.div_ceil(2), w.div_ceil(2));
    let tiles = th * tw;
    let n = count * tiles;
    let run = |buf: &mut Vec<f32>, (i, plane): (usize, &mut [f32])| {
        let (s, c) = (i / co, i % co);
        let b = bias.map_or(0.0, |b| b[c]);
        let row = |t: usize| &m[(t * co + c) * n + s * tiles..][..tiles];
        let (a, y) = buf.split_at_mut(8 * tiles);
        // Aᵀ M: rows m0 + m1 + m2 (top) and m1 - m2 - m3 (bottom), per column q.
        for q in 0..4 {
            let (m0, m1, m2, m3) = (row(q), row(4 + q), row(8 + q), row(12 + q));
            let (top, bottom) = a.split_at_mut(4 * tiles);
            let top = &mut top[q * tiles..][..tiles];
            for (((o, &x0), &x1), &x2) in top.iter_mut().zip(m0).zip(m1).zip(m2) {
                *o = x0 + x1 + x2;
            }
            let bottom = &mut bottom[q * tiles..][..tiles];
            for (((o, &x1), &x2), &x3) in bottom.iter_mut().zip(m1).zip(m2).zip(m3) {
                *o = x1 - x2 - x3;
            }
        }
        // (Aᵀ M) A: columns a0 + a1 + a2 (left) and a1 - a2 - a3 (right), plus the bias.
        for r in 0..2 {
            let half = &a[4 * r * tiles..][..4 * tiles];
            let (q0, q1, q2, q3) = (
                &half[..tiles],
                &half[tiles..2 * tiles],
                &half[2 * tiles..3 * tiles],
                &half[3 * tiles..],
            );
            let (left, right) = y[2 * r * tiles..][..2 * tiles].split_at_mut(tiles);
            for ((((lo, ro), &x0), &x1), (&x2, &x3)) in left
                .iter_mut()
                .zip(right.iter_mut())
                .zip(q0)
                .zip(q1)
                .zip(q2.iter().zip(q3))
            {
                *lo = x0 + x1 + x2 + b;
                *ro = x1 - x2 - x3 + b;
            }
        }
        // Interleave: y[(2 r + q) tiles + t] is pixel (2 ty + r, 2 tx + q) of tile t.
        for oy in 0..h {
            let (ty, r) = (oy / 2, oy % 2);
            let line = &mut plane[oy * w..(oy + 1) * w];
            let left = &y[(2 * r) * tiles + ty * tw..][..tw];
            let right = &y[(2 * r + 1) * tiles + ty * tw..][..tw];
            for (pair, (&even, &odd)) in line.chunks_mut(2).zip(left.iter().zip(right)) {
                pair[0] = even;
                if let Some(second) = pair.get_mut(1) {
                    *second = odd;
                }
            }
        }
    };
    threads.for_each_chunk(out, h * w, 12 * tiles, run);
}
