//! Winograd's F(4 x 4, 3 x 3) for the inference forward pass of the 3 x 3, stride-1,
//! padding-1 convolutions on images of at least 4 x 4 (Lavin and Gray, "Fast Algorithms for
//! Convolutional Neural Networks", 2016, with the interpolation points 0, +-1, +-2).
//!
//! Each 4 x 4 block of outputs ("tile") is `Y = Aᵀ [(G g Gᵀ) ⊙ (Bᵀ d B)] A` for the 6 x 6
//! input patch `d` (patches start every 4 rows and columns, minus the padding): 36 GEMMs
//! `M_t [C_out, tiles] = U_t [C_out, C_in] x V_t [C_in, tiles]`, 36 multiplications per tile
//! and channel pair where F(2 x 2, 3 x 3) ([`super::winograd`]) needs 64 for the same 16
//! outputs and direct convolution 144: 1.78x fewer than F(2 x 2, 3 x 3), with a transformed
//! input 2.25x the input's size instead of 4x.
//!
//! Its rounding error is larger than F(2 x 2, 3 x 3)'s (the transforms hold coefficients up
//! to 8 and 1/24), still a few `f32` ulps of the outputs' scale (the tests bound it), and it
//! computes the same convolution, so training runs it too ([`trains`]): for the forward pass,
//! the input gradient ([`input_gradient`], a convolution of the output gradient) and the
//! weight gradient ([`weight_gradient`], in its domain). The filters' transform `U = G g Gᵀ`
//! is four times the weights' size; an inference model keeps it between calls
//! ([`super::FilterCache`]), training makes it afresh on each call.
//!
//! The transforms run on whole images at a time: the 36 patch values of every tile are
//! gathered into 36 rows (one per patch position, a lane per tile), and `Bᵀ d B` and
//! `Aᵀ M A` are then unit-stride combinations of whole rows, which the compiler vectorises.

use super::epilogue::Epilogue;
use super::geometry::ConvGeometry;
use super::matmul::{Accumulate, MatMut, MatRef, matmul_serial};
use super::scratch::{COLUMNS, PRODUCT, Scratch};
use super::winograd::{Orientation, Threads, Tiling};
use multiversion::multiversion;

/// Products per tile: the 6 x 6 transformed patch.
pub(crate) const TAPS: usize = 36;

/// The side of a patch (and of `B`): 6.
const PATCH: usize = 6;

/// The side of a tile of outputs: 4.
const TILE: usize = 4;

/// How the batch is split: 36 taps, chunks of at least 128 tiles.
const F4: Tiling = Tiling {
    taps: TAPS,
    min_tiles: 128,
};

/// The fewest tiles in a batch for which F(4 x 4, 3 x 3) runs: below, GEMMs only a few
/// columns wide over a transformed filter 4x the weights' size cost more than the
/// multiplications saved.
pub const MIN_TILES_IN_BATCH: usize = 16;

/// Whether F(4 x 4, 3 x 3) computes this convolution: 3 x 3, stride 1, padding 1, an image
/// of at least 4 x 4 (on 2 x 2 a 6 x 6 patch would be mostly padding) and at least
/// [`MIN_TILES_IN_BATCH`] tiles in the batch.
pub fn applies(g: &ConvGeometry) -> bool {
    computes(g) && g.height >= TILE && g.width >= TILE && g.batch * tiles_of(g) >= MIN_TILES_IN_BATCH
}

/// The fewest tiles in a batch for which training runs F(4 x 4, 3 x 3): it transforms the
/// filters afresh on every call (forward and input gradient), which on a small image with
/// many channels (the encoder's 4 x 4 stage, 256 channels, one tile per image) costs more
/// than the multiplications saved.
pub const MIN_TRAINING_TILES: usize = 128;

/// Whether training's convolutions (forward, input and weight gradient) run F(4 x 4, 3 x 3)
/// for `g`: where it [`applies`], with at least [`MIN_TRAINING_TILES`] tiles in the batch.
pub fn trains(g: &ConvGeometry) -> bool {
    applies(g) && g.batch * tiles_of(g) >= MIN_TRAINING_TILES
}

/// Whether F(4 x 4, 3 x 3) can compute this convolution at all: 3 x 3, stride 1, padding 1.
pub fn computes(g: &ConvGeometry) -> bool {
    g.kernel == 3 && g.stride == 1 && g.padding == 1
}

/// Tiles per image.
fn tiles_of(g: &ConvGeometry) -> usize {
    g.height.div_ceil(TILE) * g.width.div_ceil(TILE)
}

/// The convolution `y = W * x (+ b)`, as [`super::dispatch::forward`] (same slices and
/// shapes), transforming the filters on the way.
pub fn forward(x: &[f32], weight: &[f32], bias: Option<&[f32]>, g: &ConvGeometry) -> Vec<f32> {
    let u = transform_filters(weight, g.channels_out, g.channels_in, Orientation::AsStored);
    convolve(x, &u, bias, g, Epilogue::NONE)
}

/// The input gradient `dx [B, C_in, H, W]` of the convolution of `g` given `dy [B, C_out, H,
/// W]`: the convolution of `dy` by `W` with its channel axes swapped and its taps rotated by
/// 180 degrees (`W'[i, o, kh, kw] = W[o, i, 2 - kh, 2 - kw]`), itself 3 x 3, stride 1,
/// padding 1, so F(4 x 4, 3 x 3) computes it as it does the forward pass.
pub fn input_gradient(dy: &[f32], weight: &[f32], g: &ConvGeometry) -> Vec<f32> {
    assert!(computes(g), "Winograd F(4x4, 3x3) of {g:?}");
    let u = transform_filters(weight, g.channels_out, g.channels_in, Orientation::Rotated);
    let transposed = ConvGeometry {
        channels_in: g.channels_out,
        channels_out: g.channels_in,
        height: g.out_height(),
        width: g.out_width(),
        ..*g
    };
    convolve(dy, &u, None, &transposed, Epilogue::NONE)
}

/// The weight gradient `dW [C_out, C_in, 3, 3]` of the convolution of `g` at input `x` given
/// `dy`, in F(4 x 4, 3 x 3)'s domain: with `V` the transformed 6 x 6 input patches and
/// `dM = A dY Aᵀ` the output gradient's 4 x 4 tiles pulled back through the output
/// transform, `dU_t = dM_t x V_tᵀ` (36 GEMMs summed over tiles) and `dW = Gᵀ dU G`: the
/// adjoint of `Y = Aᵀ [(G g Gᵀ) ⊙ V] A`.
pub fn weight_gradient(x: &[f32], dy: &[f32], g: &ConvGeometry) -> Vec<f32> {
    use rayon::prelude::*;
    assert!(computes(g), "Winograd F(4x4, 3x3) of {g:?}");
    let (ci, co) = (g.channels_in, g.channels_out);
    let (h, w) = (g.height, g.width);
    assert_eq!(x.len(), g.batch * ci * h * w, "input length");
    assert_eq!(dy.len(), g.batch * co * h * w, "output gradient length");
    let du = F4.weight_products(
        g,
        tiles_of(g),
        |first, count, v| transform_input(x, g, first, count, v, Threads::All),
        |first, count, dm| pull_back_output_gradient(dy, g, first, count, dm),
    );
    // dW = Gᵀ dU G, each filter's 6 x 6 dU (tap 6 r + q at row r, column q).
    let mut dw = vec![0.0f32; co * ci * 9];
    dw.par_chunks_mut(ci * 9).enumerate().for_each(|(o, dst)| {
        for i in 0..ci {
            let at = |t: usize| du[(t * co + o) * ci + i];
            // Gᵀ dU, column by column q: cols[q] holds rows 0..3 of column q.
            let cols: [[f32; 3]; PATCH] =
                std::array::from_fn(|q| g_transpose_times(std::array::from_fn(|r| at(PATCH * r + q))));
            // (Gᵀ dU) G, row by row.
            let out = &mut dst[i * 9..][..9];
            for (a, taps) in out.chunks_exact_mut(3).enumerate() {
                taps.copy_from_slice(&g_transpose_times(std::array::from_fn(|q| cols[q][a])));
            }
        }
    });
    dw
}

/// `Gᵀ v` for one 6-vector `v` (the adjoint of [`g_times`]).
fn g_transpose_times(v: [f32; PATCH]) -> [f32; 3] {
    let (sum12, diff12) = (v[1] + v[2], v[2] - v[1]);
    let (sum34, diff34) = (v[3] + v[4], v[3] - v[4]);
    [
        v[0] / 4.0 - sum12 / 6.0 + sum34 / 24.0,
        diff12 / 6.0 + diff34 / 12.0,
        -sum12 / 6.0 + sum34 / 6.0 + v[5],
    ]
}

/// `dM = A dY Aᵀ` for every 4 x 4 tile of the output gradient of samples `first..first +
/// count` (the adjoint of the output transform, zero beyond the image), laid out
/// `[C_out][36][count tiles]` as [`transform_input`] lays out `V`: per channel and tile row,
/// the tiles' 16 outputs split into rows `[p][q][tx]`, then [`a_expand`] on the columns `q`
/// and on the rows `p`, lane by lane over the row's tiles.
fn pull_back_output_gradient(dy: &[f32], g: &ConvGeometry, first: usize, count: usize, dm: &mut [f32]) {
    use rayon::prelude::*;
    let (co, h, w) = (g.channels_out, g.height, g.width);
    let (th, tw) = (h.div_ceil(TILE), w.div_ceil(TILE));
    let tiles = th * tw;
    let n = count * tiles;
    dm.par_chunks_mut(TAPS * n).enumerate().for_each_init(
        || vec![0.0f32; (TILE * TILE + TILE * PATCH) * tw],
        |buf, (c, dc)| {
            let (split, e) = buf.split_at_mut(TILE * TILE * tw);
            for s in 0..count {
                let src = &dy[((first + s) * co + c) * h * w..][..h * w];
                for ty in 0..th {
                    // split[(4 p + q) tw + tx] = dy(4 ty + p, 4 tx + q), zero outside.
                    split.fill(0.0);
                    for p in 0..TILE {
                        let oy = TILE * ty + p;
                        if oy >= h {
                            break;
                        }
                        let rows = &mut split[TILE * p * tw..][..TILE * tw];
                        for (tx, quad) in src[oy * w..][..w].chunks(TILE).enumerate() {
                            for (q, &value) in quad.iter().enumerate() {
                                rows[q * tw + tx] = value;
                            }
                        }
                    }
                    // E[p][j] = Σ_q dY[p][q] Aᵀ[q][j], rows [6 p + j][tx].
                    for p in 0..TILE {
                        a_expand(&split[TILE * p * tw..], tw, &mut e[PATCH * p * tw..], tw, tw);
                    }
                    // dM[i][j] = Σ_p Aᵀ[p][i] E[p][j], into tap 6 i + j of this tile row.
                    let base = s * tiles + ty * tw;
                    for j in 0..PATCH {
                        a_expand(&e[j * tw..], PATCH * tw, &mut dc[j * n + base..], PATCH * n, tw);
                    }
                }
            }
        },
    );
}

/// `o_i = Σ_p Aᵀ[p][i] y_p` lane by lane (the adjoint of [`a_transpose`]), for four input
/// rows `src[p ss..][..len]` into six output rows `dst[i ds..][..len]`: `y0`, `y0 + y1 + y2 +
/// y3`, `y0 - y1 + y2 - y3`, `y0 + 2 y1 + 4 y2 + 8 y3`, `y0 - 2 y1 + 4 y2 - 8 y3`, `y3`.
#[multiversion(targets = "simd")]
fn a_expand(src: &[f32], ss: usize, dst: &mut [f32], ds: usize, len: usize) {
    let y0 = &src[..len];
    let y1 = &src[ss..][..len];
    let y2 = &src[2 * ss..][..len];
    let y3 = &src[3 * ss..][..len];
    let [o0, o1, o2, o3, o4, o5] = six_rows(dst, ds, len);
    for j in 0..len {
        let (a, b, c, d) = (y0[j], y1[j], y2[j], y3[j]);
        let (sum02, sum13) = (a + c, b + d);
        let (near, far) = (a + 4.0 * c, 2.0 * b + 8.0 * d);
        o0[j] = a;
        o1[j] = sum02 + sum13;
        o2[j] = sum02 - sum13;
        o3[j] = near + far;
        o4[j] = near - far;
        o5[j] = d;
    }
}

/// `U = G g Gᵀ` for every filter of `weight` (`[co, ci, 3, 3]`) in the given orientation
/// (as stored, or rotated and transposed for the input gradient: the rotation is read in
/// place, no copy of the weights), laid out `[outputs][36][inputs]` (the GEMM for tap `t`
/// reads row `t` of each output channel's block), with
///
/// ```text
/// G = [  1/4     0     0  ]
///     [ -1/6  -1/6  -1/6  ]
///     [ -1/6   1/6  -1/6  ]
///     [ 1/24  1/12   1/6  ]
///     [ 1/24 -1/12   1/6  ]
///     [    0     0     1  ]
/// ```
pub fn transform_filters(weight: &[f32], co: usize, ci: usize, orientation: Orientation) -> Vec<f32> {
    use rayon::prelude::*;
    assert_eq!(weight.len(), co * ci * 9, "weight length");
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
            // G g, column by column: h[r][c] for the six rows r of G.
            let mut h = [[0.0f32; 3]; PATCH];
            for c in 0..3 {
                let column = g_times([f[c], f[3 + c], f[6 + c]]);
                for (r, v) in column.into_iter().enumerate() {
                    h[r][c] = v;
                }
            }
            // (G g) Gᵀ, row by row.
            for (r, row) in h.iter().enumerate() {
                for (q, v) in g_times(*row).into_iter().enumerate() {
                    dst[(PATCH * r + q) * inputs + i] = v;
                }
            }
        }
    });
    u
}

/// `G v` for one 3-vector `v`, by multiplications with the rows' constants (a division per
/// coefficient made the per-call transform of training cost as much as the GEMMs it saves on
/// the small images).
fn g_times([a, b, c]: [f32; 3]) -> [f32; PATCH] {
    const SIXTH: f32 = 1.0 / 6.0;
    const TWELFTH: f32 = 1.0 / 12.0;
    const TWENTY_FOURTH: f32 = 1.0 / 24.0;
    let (outer, inner) = ((a + c) * SIXTH, b * SIXTH);
    let (outer2, inner2) = (a * TWENTY_FOURTH + c * SIXTH, b * TWELFTH);
    [
        a * 0.25,
        -(outer + inner),
        inner - outer,
        outer2 + inner2,
        outer2 - inner2,
        c,
    ]
}

/// The convolution of `x` by filters already transformed into `u` (`[C_out][36][C_in]`, from
/// [`transform_filters`]), then `epilogue` on each chunk of samples as it is written. Shapes
/// as [`super::dispatch::forward`].
pub fn convolve(
    x: &[f32],
    u: &[f32],
    bias: Option<&[f32]>,
    g: &ConvGeometry,
    epilogue: Epilogue,
) -> Vec<f32> {
    assert!(computes(g), "Winograd F(4x4, 3x3) of {g:?}");
    let (ci, co) = (g.channels_in, g.channels_out);
    let plane = g.height * g.width;
    assert_eq!(x.len(), g.batch * ci * plane, "input length");
    assert_eq!(u.len(), co * TAPS * ci, "transformed filter length");
    F4.over_batch(g, tiles_of(g), epilogue, |first, count, out, threads| {
        convolve_chunk(x, u, bias, g, first, count, out, threads);
    })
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
    let n = count * tiles_of(g);
    let mut v_buf = Scratch::take(&COLUMNS);
    let mut m_buf = Scratch::take(&PRODUCT);
    // The transformed input, then (once the GEMMs have read it) the output tiles.
    let v = v_buf.get((ci * TAPS * n).max(co * TILE * TILE * n));
    transform_input(x, g, first, count, &mut v[..ci * TAPS * n], threads);
    let m = m_buf.get(TAPS * co * n);
    {
        let v = &v[..ci * TAPS * n];
        // M_t [C_out, n] = U_t [C_out, C_in] x V_t [C_in, n].
        threads.for_each_chunk(m, co * n, 0, |_, (t, mt)| {
            matmul_serial(
                MatMut::row_major(mt, co, n),
                Accumulate::No,
                MatRef::strided(&u[t * ci..], co, ci, TAPS * ci, 1),
                MatRef::strided(&v[t * n..], ci, n, TAPS * n, 1),
            );
        });
    }
    let y = &mut v[..co * TILE * TILE * n];
    transform_output(m, g, count, bias, y, threads);
    scatter_output(y, g, count, out, threads);
}

/// Lanes (tiles, of one or more samples) the transforms combine at a time: whole images,
/// several of them where an image has fewer tiles, so that a 4 x 4 image's single tile is
/// not a loop of one.
fn samples_per_group(tiles: usize, count: usize) -> usize {
    (256 / tiles).clamp(1, count.max(1))
}

/// Rows `dst[i ds..][..len]` for `i` in `0..6`, as six disjoint slices (the outputs of
/// [`b_transpose`] and [`a_expand`]).
#[inline(always)]
fn six_rows(dst: &mut [f32], ds: usize, len: usize) -> [&mut [f32]; PATCH] {
    let (o0, rest) = dst.split_at_mut(ds);
    let (o1, rest) = rest.split_at_mut(ds);
    let (o2, rest) = rest.split_at_mut(ds);
    let (o3, rest) = rest.split_at_mut(ds);
    let (o4, o5) = rest.split_at_mut(ds);
    [
        &mut o0[..len],
        &mut o1[..len],
        &mut o2[..len],
        &mut o3[..len],
        &mut o4[..len],
        &mut o5[..len],
    ]
}

/// `o_j = Σ_k Bᵀ[j][k] d_k` lane by lane, for six input rows `src[k ss..][..len]` into six
/// output rows `dst[j ds..][..len]`, with
///
/// ```text
/// Bᵀ = [ 4   0  -5   0   1   0 ]
///      [ 0  -4  -4   1   1   0 ]
///      [ 0   4  -4  -1   1   0 ]
///      [ 0  -2  -1   2   1   0 ]
///      [ 0   2  -1  -2   1   0 ]
///      [ 0   4   0  -5   0   1 ]
/// ```
#[multiversion(targets = "simd")]
fn b_transpose(src: &[f32], ss: usize, dst: &mut [f32], ds: usize, len: usize) {
    let d0 = &src[..len];
    let d1 = &src[ss..][..len];
    let d2 = &src[2 * ss..][..len];
    let d3 = &src[3 * ss..][..len];
    let d4 = &src[4 * ss..][..len];
    let d5 = &src[5 * ss..][..len];
    let [o0, o1, o2, o3, o4, o5] = six_rows(dst, ds, len);
    for j in 0..len {
        let (a0, a1, a2, a3, a4, a5) = (d0[j], d1[j], d2[j], d3[j], d4[j], d5[j]);
        // Shared terms: a4 - 4 a2 and a3 - 4 a1; a4 - a2 and 2 (a3 - a1).
        let (p, q) = (a4 - 4.0 * a2, a3 - 4.0 * a1);
        let (r, s) = (a4 - a2, 2.0 * (a3 - a1));
        o0[j] = 4.0 * a0 - 5.0 * a2 + a4;
        o1[j] = p + q;
        o2[j] = p - q;
        o3[j] = r + s;
        o4[j] = r - s;
        o5[j] = 4.0 * a1 - 5.0 * a3 + a5;
    }
}

/// `y_p = Σ_i Aᵀ[p][i] m_i + bias` lane by lane, for six input rows `src[i ss..][..len]` into
/// four output rows `dst[p ds..][..len]`, with
///
/// ```text
/// Aᵀ = [ 1   1   1   1   1   0 ]
///      [ 0   1  -1   2  -2   0 ]
///      [ 0   1   1   4   4   0 ]
///      [ 0   1  -1   8  -8   1 ]
/// ```
#[multiversion(targets = "simd")]
fn a_transpose(src: &[f32], ss: usize, dst: &mut [f32], ds: usize, len: usize, bias: f32) {
    let m0 = &src[..len];
    let m1 = &src[ss..][..len];
    let m2 = &src[2 * ss..][..len];
    let m3 = &src[3 * ss..][..len];
    let m4 = &src[4 * ss..][..len];
    let m5 = &src[5 * ss..][..len];
    let (y0, rest) = dst.split_at_mut(ds);
    let (y1, rest) = rest.split_at_mut(ds);
    let (y2, y3) = rest.split_at_mut(ds);
    let (y0, y1, y2, y3) = (&mut y0[..len], &mut y1[..len], &mut y2[..len], &mut y3[..len]);
    for j in 0..len {
        let (sum12, diff12) = (m1[j] + m2[j], m1[j] - m2[j]);
        let (sum34, diff34) = (m3[j] + m4[j], m3[j] - m4[j]);
        y0[j] = m0[j] + sum12 + sum34 + bias;
        y1[j] = diff12 + 2.0 * diff34 + bias;
        y2[j] = sum12 + 4.0 * sum34 + bias;
        y3[j] = diff12 + 8.0 * diff34 + m5[j] + bias;
    }
}

/// `V = Bᵀ d B` for every 6 x 6 patch of samples `first..first + count`, laid out
/// `[C_in][36][count tiles]`. Per channel and group of samples
/// ([`samples_per_group`]): the patches' 36 positions gathered into rows `P[r][k][lane]`,
/// then `Bᵀ` on the patch rows `r` (one combination of runs `6 L` long), then `B` on the
/// columns `k` (six of runs `L` long), written straight into `V`.
fn transform_input(x: &[f32], g: &ConvGeometry, first: usize, count: usize, v: &mut [f32], threads: Threads) {
    let (ci, h, w) = (g.channels_in, g.height, g.width);
    let (th, tw) = (h.div_ceil(TILE), w.div_ceil(TILE));
    let tiles = th * tw;
    let n = count * tiles;
    let group = samples_per_group(tiles, count);
    let most = group * tiles;
    // A padded row: column j holds input column j - 1, zero beyond the image (columns 0 and
    // w + 1.. are never written: the scratch buffer starts zeroed), and two more zeros for
    // `gather_patch_columns`.
    let padded_len = TILE * tw + TILE;
    let run = |buf: &mut Vec<f32>, (c, vc): (usize, &mut [f32])| {
        let (padded, rest) = buf.split_at_mut(padded_len);
        let (p, d) = rest.split_at_mut(TAPS * most);
        for s0 in (0..count).step_by(group) {
            let samples = group.min(count - s0);
            let lanes = samples * tiles;
            // P[6 r + k][lane] = padded input (4 ty - 1 + r, 4 tx - 1 + k) of the lane's tile.
            for s in 0..samples {
                let src = &x[((first + s0 + s) * ci + c) * h * w..][..h * w];
                for ty in 0..th {
                    let lane0 = s * tiles + ty * tw;
                    for r in 0..PATCH {
                        let row = &mut p[PATCH * r * lanes..][..PATCH * lanes];
                        let Some(iy) = (TILE * ty + r).checked_sub(1).filter(|&iy| iy < h) else {
                            for k in 0..PATCH {
                                row[k * lanes + lane0..][..tw].fill(0.0);
                            }
                            continue;
                        };
                        padded[1..=w].copy_from_slice(&src[iy * w..][..w]);
                        gather_patch_columns(padded, row, lanes, lane0, tw);
                    }
                }
            }
            // D[i] = Σ_r Bᵀ[i][r] P[r], each row [k][lane].
            b_transpose(p, PATCH * lanes, d, PATCH * lanes, PATCH * lanes);
            // V[6 i + j] = Σ_k Bᵀ[j][k] D[i][k], at this group's lanes of V.
            for i in 0..PATCH {
                b_transpose(
                    &d[PATCH * i * lanes..],
                    lanes,
                    &mut vc[PATCH * i * n + s0 * tiles..],
                    n,
                    lanes,
                );
            }
        }
    };
    threads.for_each_chunk(v, TAPS * n, padded_len + 2 * TAPS * most, run);
}

/// Patch column `k` of every tile of one padded input row into row `k` of a tile row's
/// patch rows: `row[k lanes + lane0 + tx] = padded[4 tx + k]` for `tx` in `0..tw` and `k` in
/// `0..6` (`padded` at least `4 tw + 4` long). Written as one pass of stride-4 loads, which
/// the compiler turns into vector shuffles, instead of six strided copies.
#[multiversion(targets = "simd")]
fn gather_patch_columns(padded: &[f32], row: &mut [f32], lanes: usize, lane0: usize, tw: usize) {
    let (o0, rest) = row.split_at_mut(lanes);
    let (o1, rest) = rest.split_at_mut(lanes);
    let (o2, rest) = rest.split_at_mut(lanes);
    let (o3, rest) = rest.split_at_mut(lanes);
    let (o4, o5) = rest.split_at_mut(lanes);
    let quads = padded[..TILE * tw].chunks_exact(TILE);
    let next = padded[TILE..TILE * tw + TILE].chunks_exact(TILE);
    let outs = o0[lane0..][..tw]
        .iter_mut()
        .zip(&mut o1[lane0..][..tw])
        .zip(&mut o2[lane0..][..tw])
        .zip(&mut o3[lane0..][..tw])
        .zip(o4[lane0..][..tw].iter_mut().zip(&mut o5[lane0..][..tw]));
    for ((q, n), ((((a, b), c), d), (e, f))) in quads.zip(next).zip(outs) {
        (*a, *b, *c, *d, *e, *f) = (q[0], q[1], q[2], q[3], n[0], n[1]);
    }
}

/// `Y = Aᵀ M A` (+ bias) for every tile, into `y` (`[C_out][16][count tiles]`, row `4 p + q`
/// the output at `(4 ty + p, 4 tx + q)` of each tile): per output channel and group of
/// samples, `Aᵀ` on the product rows `i` of each column `j`, then `A` on the columns.
fn transform_output(
    m: &[f32],
    g: &ConvGeometry,
    count: usize,
    bias: Option<&[f32]>,
    y: &mut [f32],
    threads: Threads,
) {
    let co = g.channels_out;
    let tiles = tiles_of(g);
    let n = count * tiles;
    let group = samples_per_group(tiles, count);
    let most = group * tiles;
    let run = |buf: &mut Vec<f32>, (c, yc): (usize, &mut [f32])| {
        let b = bias.map_or(0.0, |b| b[c]);
        for s0 in (0..count).step_by(group) {
            let lanes = group.min(count - s0) * tiles;
            let off = s0 * tiles;
            // R[p][j] = Σ_i Aᵀ[p][i] M[6 i + j]: the rows i of column j are taps j, 6 + j, ...,
            // 30 + j, 6 C_out n apart.
            let r = &mut buf[..TILE * PATCH * lanes];
            for j in 0..PATCH {
                a_transpose(
                    &m[(j * co + c) * n + off..],
                    PATCH * co * n,
                    &mut r[j * lanes..],
                    PATCH * lanes,
                    lanes,
                    0.0,
                );
            }
            // Y[4 p + q] = Σ_j Aᵀ[q][j] R[p][j] + bias.
            for p in 0..TILE {
                a_transpose(
                    &r[PATCH * p * lanes..],
                    lanes,
                    &mut yc[TILE * p * n + off..],
                    n,
                    lanes,
                    b,
                );
            }
        }
    };
    threads.for_each_chunk(y, TILE * TILE * n, TILE * PATCH * most, run);
}

/// Writes the output tiles `y` (`[C_out][16][count tiles]`) into `out` (`[count, C_out, H,
/// W]`): output (4 ty + p, 4 tx + q) of a tile is its row `4 p + q`.
fn scatter_output(y: &[f32], g: &ConvGeometry, count: usize, out: &mut [f32], threads: Threads) {
    let (co, h, w) = (g.channels_out, g.height, g.width);
    let tw = w.div_ceil(TILE);
    let tiles = tiles_of(g);
    let n = count * tiles;
    let run = |_: &mut Vec<f32>, (i, plane): (usize, &mut [f32])| {
        let (s, c) = (i / co, i % co);
        let yc = &y[c * TILE * TILE * n..][..TILE * TILE * n];
        for oy in 0..h {
            let (ty, p) = (oy / TILE, oy % TILE);
            let at = s * tiles + ty * tw;
            let row = |q: usize| &yc[(TILE * p + q) * n + at..][..tw];
            let (y0, y1, y2, y3) = (row(0), row(1), row(2), row(3));
            let line = &mut plane[oy * w..(oy + 1) * w];
            let mut quads = line.chunks_exact_mut(TILE);
            for (quad, (((&a, &b), &c), &d)) in (&mut quads).zip(y0.iter().zip(y1).zip(y2).zip(y3)) {
                quad.copy_from_slice(&[a, b, c, d]);
            }
            let full = w / TILE;
            for (q, value) in quads.into_remainder().iter_mut().enumerate() {
                *value = [y0, y1, y2, y3][q][full];
            }
        }
    };
    threads.for_each_chunk(out, h * w, 0, run);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gemm_conv::test_support::{max_diff, naive, on_pools, values, winograd_geometry as geometry};

    /// Sizes that are multiples of 4 and sizes that are not (partial tiles at the right and
    /// bottom), a 4 x 4 image (one tile), a batch split over threads and one in chunks.
    fn geometries() -> [ConvGeometry; 6] {
        [
            geometry(2, 5, 8, 8, 4),
            geometry(3, 4, 7, 9, 6),
            geometry(5, 16, 4, 4, 8),
            geometry(2, 3, 5, 6, 2),
            geometry(9, 64, 16, 16, 3),
            geometry(1, 8, 64, 64, 5),
        ]
    }

    /// The result equals the definition's (in f64) to within a few f32 ulps of its scale,
    /// with and without a bias.
    #[test]
    fn forward_matches_the_definition() {
        on_pools(|| {
            for g in geometries() {
                let x = values(g.batch * g.channels_in * g.height * g.width, 1);
                let w = values(g.channels_out * g.channels_in * 9, 2);
                let b = values(g.channels_out, 3);
                for bias in [None, Some(&b[..])] {
                    let want = naive(&x, &w, bias, &g);
                    let scale = want.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                    let err = max_diff(&forward(&x, &w, bias, &g), &want);
                    assert!(
                        err < 2e-6 * scale * (g.channels_in as f64).sqrt(),
                        "{g:?}: differs by {err} (scale {scale})"
                    );
                }
            }
        });
    }

    /// The weight gradient in F(4 x 4, 3 x 3)'s domain equals the definition's
    /// (`dW[o, i, a, b] = Σ dy[o, y, x] x[i, y + a - 1, x + b - 1]`, in f64) to within f32
    /// rounding of its scale, on every test geometry (partial tiles, one tile, chunks).
    #[test]
    fn weight_gradient_matches_the_definition() {
        on_pools(|| {
            for g in geometries() {
                let x = values(g.batch * g.channels_in * g.height * g.width, 11);
                let dy = values(g.batch * g.channels_out * g.height * g.width, 12);
                let (h, w, ci, co) = (g.height, g.width, g.channels_in, g.channels_out);
                let mut want = vec![0.0f64; co * ci * 9];
                for b in 0..g.batch {
                    for o in 0..co {
                        for i in 0..ci {
                            for a in 0..3 {
                                for c in 0..3 {
                                    let mut sum = 0.0f64;
                                    for y in 0..h {
                                        for xx in 0..w {
                                            let (iy, ix) = (y + a, xx + c);
                                            if iy < 1 || ix < 1 || iy > h || ix > w {
                                                continue;
                                            }
                                            let d = dy[((b * co + o) * h + y) * w + xx] as f64;
                                            sum += d * x[((b * ci + i) * h + iy - 1) * w + ix - 1] as f64;
                                        }
                                    }
                                    want[((o * ci + i) * 3 + a) * 3 + c] += sum;
                                }
                            }
                        }
                    }
                }
                let got = weight_gradient(&x, &dy, &g);
                let scale = want.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                let err = max_diff(&got, &want);
                let bound = 2e-6 * scale * ((g.batch * h * w) as f64).sqrt();
                assert!(
                    err < bound,
                    "{g:?}: differs by {err} (scale {scale}, bound {bound})"
                );
            }
        });
    }

    /// Where it applies: the U-Net's 3 x 3 stride-1 layers from 4 x 4 on; not on 2 x 2 images,
    /// other kernels or strides, or a batch of too few tiles.
    #[test]
    fn applies_to_the_u_nets_3x3_layers_from_4x4_on() {
        assert!(applies(&geometry(1, 16, 64, 64, 16)));
        assert!(applies(&geometry(16, 256, 4, 4, 256)));
        assert!(!applies(&geometry(15, 256, 4, 4, 256)));
        assert!(!applies(&geometry(64, 512, 2, 2, 512)));
        assert!(!applies(&ConvGeometry {
            stride: 2,
            ..geometry(4, 8, 16, 16, 8)
        }));
        assert!(!applies(&ConvGeometry {
            kernel: 1,
            padding: 0,
            ..geometry(4, 8, 16, 16, 8)
        }));
    }
}
