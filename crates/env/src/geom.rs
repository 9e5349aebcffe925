//! Positions on the grid and the four movement actions (SPEC 1).

use serde::{Deserialize, Serialize};

/// A cell coordinate, `(row, col)`, row 0 at the top.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Pos {
    /// Row index, 0 at the top.
    pub row: usize,
    /// Column index, 0 at the left.
    pub col: usize,
}

impl Pos {
    /// A position from its row and column.
    pub const fn new(row: usize, col: usize) -> Self {
        Self { row, col }
    }

    /// Euclidean distance between the centres of two cells (the `d` of Eqs. 1-2).
    pub fn distance(self, other: Pos) -> f64 {
        let dr = self.row as f64 - other.row as f64;
        let dc = self.col as f64 - other.col as f64;
        (dr * dr + dc * dc).sqrt()
    }

    /// Squared Euclidean distance, exact in integers.
    pub fn distance_squared(self, other: Pos) -> usize {
        let dr = self.row.abs_diff(other.row);
        let dc = self.col.abs_diff(other.col);
        dr * dr + dc * dc
    }
}

/// Why a text is not a position (`ROW,COL`).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("`{0}` is not of the form ROW,COL with non-negative integers")]
pub struct ParsePosError(pub String);

impl std::str::FromStr for Pos {
    type Err = ParsePosError;

    /// Reads `ROW,COL` (spaces around either number allowed), e.g. `12,40`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || ParsePosError(s.to_owned());
        let (r, c) = s.split_once(',').ok_or_else(bad)?;
        let num = |x: &str| x.trim().parse::<usize>().map_err(|_| bad());
        Ok(Pos::new(num(r)?, num(c)?))
    }
}

impl std::fmt::Display for Pos {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "({}, {})", self.row, self.col)
    }
}

/// One of the four moves. The order of [`Action::ALL`] is the order used everywhere,
/// and ties between equally good moves are always broken by it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Action {
    /// `row - 1`.
    Up,
    /// `row + 1`.
    Down,
    /// `col - 1`.
    Left,
    /// `col + 1`.
    Right,
}

impl Action {
    /// All actions in tie-breaking order.
    pub const ALL: [Action; 4] = [Action::Up, Action::Down, Action::Left, Action::Right];

    /// The `(row, col)` offset of this move.
    pub const fn delta(self) -> (isize, isize) {
        match self {
            Action::Up => (-1, 0),
            Action::Down => (1, 0),
            Action::Left => (0, -1),
            Action::Right => (0, 1),
        }
    }

    /// The index of this action in [`Action::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }
}
