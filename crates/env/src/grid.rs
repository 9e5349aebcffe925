//! The grid of cells (SPEC 1): WALL or FREE, a FREE cell optionally with a terrain.

use crate::geom::{Action, Pos};
use serde::{Deserialize, Serialize};

/// The state of one cell. `Free`, `Meadow` and `Forest` are all traversable; the last two
/// carry a terrain (SPEC 1), which only scenarios with terrain use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[repr(u8)]
pub enum Cell {
    /// An obstacle. Moves into it leave the agent in place; it blocks line of sight.
    #[default]
    Wall,
    /// Traversable, without terrain.
    Free,
    /// Traversable, MEADOW terrain (targets are easier to detect here).
    Meadow,
    /// Traversable, FOREST terrain (targets are harder to detect here).
    Forest,
}

/// Terrain of a traversable cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Terrain {
    /// Open ground.
    Meadow,
    /// Covered ground.
    Forest,
}

impl Cell {
    /// Whether the agent can stand on this cell.
    #[inline]
    pub const fn is_free(self) -> bool {
        !matches!(self, Cell::Wall)
    }

    /// The terrain of a traversable cell, `None` for WALL and plain FREE.
    #[inline]
    pub const fn terrain(self) -> Option<Terrain> {
        match self {
            Cell::Meadow => Some(Terrain::Meadow),
            Cell::Forest => Some(Terrain::Forest),
            Cell::Wall | Cell::Free => None,
        }
    }

    /// The character used by text drawings and `map --json`: `#` WALL, `.` FREE,
    /// `m` MEADOW, `f` FOREST.
    pub const fn symbol(self) -> char {
        match self {
            Cell::Wall => '#',
            Cell::Free => '.',
            Cell::Meadow => 'm',
            Cell::Forest => 'f',
        }
    }

    /// The inverse of [`Cell::symbol`].
    pub const fn from_symbol(c: char) -> Option<Cell> {
        match c {
            '#' => Some(Cell::Wall),
            '.' => Some(Cell::Free),
            'm' => Some(Cell::Meadow),
            'f' => Some(Cell::Forest),
            _ => None,
        }
    }
}

/// A rectangular grid of cells, stored row-major: cell `(r, c)` is at index `r * cols + c`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Grid {
    rows: usize,
    cols: usize,
    cells: Vec<Cell>,
}

impl Grid {
    /// A grid of the given size filled with `fill`.
    pub fn filled(rows: usize, cols: usize, fill: Cell) -> Self {
        Self {
            rows,
            cols,
            cells: vec![fill; rows * cols],
        }
    }

    /// Parses a drawing made of [`Cell::symbol`] characters, one string per row (for tests
    /// and hand-made maps). Returns `None` if rows differ in length or a character is unknown.
    pub fn from_rows<S: AsRef<str>>(rows: &[S]) -> Option<Self> {
        let cols = rows.first()?.as_ref().chars().count();
        let mut cells = Vec::with_capacity(rows.len() * cols);
        for row in rows {
            let row = row.as_ref();
            if row.chars().count() != cols {
                return None;
            }
            for c in row.chars() {
                cells.push(Cell::from_symbol(c)?);
            }
        }
        Some(Self {
            rows: rows.len(),
            cols,
            cells,
        })
    }

    /// Number of rows.
    #[inline]
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    #[inline]
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Number of cells, `rows * cols`.
    #[inline]
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// Whether the grid has no cells.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// All cells, row-major.
    #[inline]
    pub fn cells(&self) -> &[Cell] {
        &self.cells
    }

    /// All cells, row-major, mutable.
    #[inline]
    pub fn cells_mut(&mut self) -> &mut [Cell] {
        &mut self.cells
    }

    /// Row-major index of a position.
    #[inline]
    pub fn index(&self, pos: Pos) -> usize {
        pos.row * self.cols + pos.col
    }

    /// Position of a row-major index.
    #[inline]
    pub fn pos(&self, index: usize) -> Pos {
        Pos::new(index / self.cols, index % self.cols)
    }

    /// Whether a position lies inside the grid.
    #[inline]
    pub fn contains(&self, pos: Pos) -> bool {
        pos.row < self.rows && pos.col < self.cols
    }

    /// Whether a position lies on the outer border.
    #[inline]
    pub fn on_border(&self, pos: Pos) -> bool {
        pos.row == 0 || pos.col == 0 || pos.row + 1 == self.rows || pos.col + 1 == self.cols
    }

    /// The cell at `pos`. Panics if `pos` is outside the grid; use [`Grid::get`] otherwise.
    #[inline]
    pub fn at(&self, pos: Pos) -> Cell {
        self.cells[self.index(pos)]
    }

    /// The cell at `pos`, `None` outside the grid.
    #[inline]
    pub fn get(&self, pos: Pos) -> Option<Cell> {
        self.contains(pos).then(|| self.at(pos))
    }

    /// Sets the cell at `pos` (inside the grid).
    #[inline]
    pub fn set(&mut self, pos: Pos, cell: Cell) {
        let i = self.index(pos);
        self.cells[i] = cell;
    }

    /// The neighbour of `pos` in the direction of `action`, `None` outside the grid.
    #[inline]
    pub fn neighbour(&self, pos: Pos, action: Action) -> Option<Pos> {
        let (dr, dc) = action.delta();
        let row = pos.row.checked_add_signed(dr)?;
        let col = pos.col.checked_add_signed(dc)?;
        let next = Pos::new(row, col);
        self.contains(next).then_some(next)
    }

    /// The 4-neighbours of a row-major index inside the grid, in action order
    /// (`None` where the neighbour would fall outside).
    #[inline]
    pub fn neighbour_indices(&self, index: usize) -> [Option<usize>; 4] {
        let (r, c) = (index / self.cols, index % self.cols);
        [
            (r > 0).then(|| index - self.cols),
            (r + 1 < self.rows).then(|| index + self.cols),
            (c > 0).then(|| index - 1),
            (c + 1 < self.cols).then(|| index + 1),
        ]
    }

    /// Number of traversable cells.
    pub fn free_count(&self) -> usize {
        self.cells.iter().filter(|c| c.is_free()).count()
    }

    /// One string per row of [`Cell::symbol`] characters.
    pub fn to_rows(&self) -> Vec<String> {
        self.cells
            .chunks(self.cols)
            .map(|row| row.iter().map(|c| c.symbol()).collect())
            .collect()
    }
}
