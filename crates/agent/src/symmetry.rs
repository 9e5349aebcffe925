//! The symmetries of the square grid, and a prediction averaged over them.
//!
//! Everything the teacher's destination map depends on is unchanged by turning or mirroring
//! the map: the cave generator draws every orientation alike, line of sight and the detection
//! curves depend on Euclidean distance, and the BFS of SPEC 7 is 4-neighbour with uniform
//! cost. So the label is equivariant: for each of the eight symmetries `T` of the square,
//! `D'(T x) = T D'(x)` (tested on the teacher's own maps). The U-Net is not: its stride-2
//! layers sample one corner of each 2 x 2 block, and nothing ties its filters to their
//! mirror images. [`Symmetries`] averages a prediction over a subgroup of `k` symmetries
//! (test-time augmentation): the network sees the `k` transformed inputs in one batch and
//! each prediction is mapped back before the mean, which removes the part of the network's
//! error that is not equivariant, at `k` forward passes per decision.

use serde::{Deserialize, Serialize};

/// One of the eight symmetries of a square grid, as the map it applies to cell positions.
/// The first four also map any `rows x cols` grid onto itself; the last four need a square.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Symmetry {
    /// `(r, c) -> (r, c)`.
    Identity,
    /// A half turn: `(r, c) -> (rows - 1 - r, cols - 1 - c)`.
    HalfTurn,
    /// Upside down: `(r, c) -> (rows - 1 - r, c)`.
    MirrorRows,
    /// Left to right: `(r, c) -> (r, cols - 1 - c)`.
    MirrorCols,
    /// About the main diagonal: `(r, c) -> (c, r)`.
    Transpose,
    /// About the other diagonal: `(r, c) -> (n - 1 - c, n - 1 - r)`.
    AntiTranspose,
    /// A quarter turn clockwise: `(r, c) -> (c, n - 1 - r)`.
    QuarterTurn,
    /// Three quarter turns clockwise: `(r, c) -> (n - 1 - c, r)`.
    ThreeQuarterTurn,
}

impl Symmetry {
    /// All eight, ordered so that the first 1, 2, 4 and 8 are each a group: `{identity}`,
    /// `{identity, half turn}`, the four that keep a rectangle's shape, all of them.
    pub const ALL: [Symmetry; 8] = [
        Symmetry::Identity,
        Symmetry::HalfTurn,
        Symmetry::MirrorRows,
        Symmetry::MirrorCols,
        Symmetry::Transpose,
        Symmetry::AntiTranspose,
        Symmetry::QuarterTurn,
        Symmetry::ThreeQuarterTurn,
    ];

    /// The flat index (row-major, `rows x cols`) that cell index `i` is sent to. For the
    /// last four symmetries the grid must be square.
    #[inline]
    pub fn index(self, i: usize, rows: usize, cols: usize) -> usize {
        let (r, c) = (i / cols, i % cols);
        let (r2, c2) = match self {
            Symmetry::Identity => (r, c),
            Symmetry::HalfTurn => (rows - 1 - r, cols - 1 - c),
            Symmetry::MirrorRows => (rows - 1 - r, c),
            Symmetry::MirrorCols => (r, cols - 1 - c),
            Symmetry::Transpose => (c, r),
            Symmetry::AntiTranspose => (cols - 1 - c, rows - 1 - r),
            Symmetry::QuarterTurn => (c, rows - 1 - r),
            Symmetry::ThreeQuarterTurn => (cols - 1 - c, r),
        };
        r2 * cols + c2
    }

    /// Writes `src` (`[channels, rows, cols]`) turned or mirrored into `dst` (the same
    /// shape): `dst[ch][T(p)] = src[ch][p]`.
    ///
    /// # Panics
    /// If a slice's length is not a multiple of `rows * cols` or the two differ.
    pub fn transform(self, src: &[f32], rows: usize, cols: usize, dst: &mut [f32]) {
        let n = rows * cols;
        assert!(
            src.len() == dst.len() && src.len().is_multiple_of(n),
            "planes of rows x cols"
        );
        for (s, d) in src.chunks_exact(n).zip(dst.chunks_exact_mut(n)) {
            for (i, &v) in s.iter().enumerate() {
                d[self.index(i, rows, cols)] = v;
            }
        }
    }

    /// Adds `pred` (`[rows, cols]`, a prediction made on a transformed input) mapped back to
    /// the untransformed grid into `acc`: `acc[p] += pred[T(p)]`.
    ///
    /// # Panics
    /// If a slice's length is not `rows * cols`.
    pub fn add_back(self, pred: &[f32], rows: usize, cols: usize, acc: &mut [f32]) {
        assert!(
            pred.len() == rows * cols && acc.len() == rows * cols,
            "one rows x cols plane"
        );
        for (i, a) in acc.iter_mut().enumerate() {
            *a += pred[self.index(i, rows, cols)];
        }
    }
}

/// A controller averages over symmetries that do not map the scenario's grid onto itself
/// ([`Symmetries::fit`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("a prediction averaged over {count} symmetries needs a square grid, not {rows} x {cols}")]
pub struct UnfitSymmetries {
    /// The symmetries asked for.
    pub count: usize,
    /// The grid's rows.
    pub rows: usize,
    /// The grid's columns.
    pub cols: usize,
}

/// How many of the grid's symmetries a prediction is averaged over: 1 (the network's own
/// prediction), 2, 4 or 8 ([`Symmetry::ALL`]'s first `k`). Eight need a square grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "usize", into = "usize")]
pub struct Symmetries(u8);

impl TryFrom<usize> for Symmetries {
    type Error = String;

    fn try_from(k: usize) -> Result<Self, String> {
        Symmetries::new(k).ok_or_else(|| format!("{k} symmetries: expected 1, 2, 4 or 8"))
    }
}

impl From<Symmetries> for usize {
    fn from(s: Symmetries) -> usize {
        s.count()
    }
}

impl Symmetries {
    /// The network's own prediction: no averaging (the paper).
    pub const NONE: Symmetries = Symmetries(1);
    /// All eight symmetries of the square.
    pub const ALL: Symmetries = Symmetries(8);

    /// `k` symmetries, if `k` is 1, 2, 4 or 8.
    pub fn new(k: usize) -> Option<Self> {
        matches!(k, 1 | 2 | 4 | 8).then_some(Symmetries(k as u8))
    }

    /// How many: the forward passes per decision.
    pub fn count(self) -> usize {
        self.0 as usize
    }

    /// The symmetries averaged over.
    pub fn members(self) -> &'static [Symmetry] {
        &Symmetry::ALL[..self.count()]
    }

    /// Whether they map a `rows x cols` grid onto itself: all of them on a square, the first
    /// four on any rectangle.
    pub fn fit(self, rows: usize, cols: usize) -> bool {
        rows == cols || self.count() <= 4
    }

    /// Writes the `k` transformed copies of one network input (`input`: `[channels, rows,
    /// cols]`) into `batch` (`[k, channels, rows, cols]`).
    ///
    /// # Panics
    /// If the lengths disagree, or the symmetries do not [`fit`](Self::fit) the grid.
    pub fn write_inputs(self, input: &[f32], rows: usize, cols: usize, batch: &mut [f32]) {
        assert!(
            self.fit(rows, cols),
            "{} symmetries need a square grid",
            self.count()
        );
        assert_eq!(batch.len(), self.count() * input.len(), "k copies of the input");
        for (s, dst) in self.members().iter().zip(batch.chunks_exact_mut(input.len())) {
            s.transform(input, rows, cols, dst);
        }
    }

    /// The mean of the `k` predictions in `batch` (`[k, rows, cols]`, made on the inputs of
    /// [`Symmetries::write_inputs`]), each mapped back to the untransformed grid, into `out`
    /// (`[rows, cols]`).
    ///
    /// # Panics
    /// If the lengths disagree.
    pub fn average(self, batch: &[f32], rows: usize, cols: usize, out: &mut [f32]) {
        let n = rows * cols;
        assert_eq!(batch.len(), self.count() * n, "k predictions");
        out.fill(0.0);
        for (s, pred) in self.members().iter().zip(batch.chunks_exact(n)) {
            s.add_back(pred, rows, cols, out);
        }
        let k = self.count() as f32;
        out.iter_mut().for_each(|v| *v /= k);
    }
}

impl Symmetries {
    /// Whether this is [`Symmetries::NONE`] (for serde's `skip_serializing_if`).
    pub fn is_none(&self) -> bool {
        *self == Symmetries::NONE
    }
}

impl Default for Symmetries {
    /// [`Symmetries::NONE`].
    fn default() -> Self {
        Symmetries::NONE
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each symmetry is a bijection of the cells, and the first 1, 2, 4 and 8 are closed
    /// under composition (a group): averaging over them treats every member alike.
    #[test]
    fn the_members_are_bijections_and_each_prefix_a_group() {
        let (rows, cols) = (5, 5);
        let n = rows * cols;
        let perm = |s: Symmetry| (0..n).map(|i| s.index(i, rows, cols)).collect::<Vec<_>>();
        for s in Symmetry::ALL {
            let mut p = perm(s);
            p.sort_unstable();
            assert_eq!(p, (0..n).collect::<Vec<_>>(), "{s:?}");
        }
        for k in [1, 2, 4, 8] {
            let members = Symmetries::new(k).unwrap().members();
            let perms: Vec<Vec<usize>> = members.iter().map(|&s| perm(s)).collect();
            for a in &perms {
                for b in &perms {
                    let ab: Vec<usize> = (0..n).map(|i| a[b[i]]).collect();
                    assert!(perms.contains(&ab), "the first {k} are not closed");
                }
            }
        }
    }

    /// The four shape-keeping symmetries map a rectangle onto itself.
    #[test]
    fn four_fit_a_rectangle_eight_need_a_square() {
        let (rows, cols) = (3, 7);
        for s in Symmetries::new(4).unwrap().members() {
            let mut p: Vec<usize> = (0..rows * cols).map(|i| s.index(i, rows, cols)).collect();
            p.sort_unstable();
            assert_eq!(p, (0..rows * cols).collect::<Vec<_>>(), "{s:?}");
        }
        assert!(Symmetries::new(4).unwrap().fit(rows, cols));
        assert!(!Symmetries::ALL.fit(rows, cols) && Symmetries::ALL.fit(4, 4));
        assert_eq!(Symmetries::new(3), None);
    }

    /// A quarter turn done four times is the identity, and the transforms move values
    /// where the names say.
    #[test]
    fn a_quarter_turn_turns_clockwise() {
        // 2 x 2: [a b; c d] turned clockwise is [c a; d b].
        let src = [1.0, 2.0, 3.0, 4.0];
        let mut dst = [0.0; 4];
        Symmetry::QuarterTurn.transform(&src, 2, 2, &mut dst);
        assert_eq!(dst, [3.0, 1.0, 4.0, 2.0]);
        let mut x: Vec<f32> = (0..9).map(|v| v as f32).collect();
        let start = x.clone();
        let mut y = vec![0.0; 9];
        for _ in 0..4 {
            Symmetry::QuarterTurn.transform(&x, 3, 3, &mut y);
            std::mem::swap(&mut x, &mut y);
        }
        assert_eq!(x, start);
    }

    /// Averaging an equivariant predictor's outputs gives its plain prediction back, and an
    /// arbitrary one's the mean of its mapped-back outputs.
    #[test]
    fn averaging_an_equivariant_prediction_changes_nothing() {
        let (rows, cols) = (4, 4);
        let n = rows * cols;
        let plain: Vec<f32> = (0..n).map(|i| (i * 7 % 11) as f32 / 10.0).collect();
        for k in [1, 2, 4, 8] {
            let sym = Symmetries::new(k).unwrap();
            // An equivariant "network": the prediction on T x is T of the plain one.
            let mut batch = vec![0.0; k * n];
            for (s, b) in sym.members().iter().zip(batch.chunks_exact_mut(n)) {
                s.transform(&plain, rows, cols, b);
            }
            let mut out = vec![0.0; n];
            sym.average(&batch, rows, cols, &mut out);
            for (a, b) in out.iter().zip(&plain) {
                assert!((a - b).abs() < 1e-6, "k = {k}");
            }
        }
    }
}
