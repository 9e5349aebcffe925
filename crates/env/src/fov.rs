//! Line of sight (SPEC 3): symmetric shadowcasting (Albert Ford, 2020) from the agent's
//! cell, unlimited radius, walls lit, cell for cell the same as libtcod's
//! `FOV_SYMMETRIC_SHADOWCAST` with `light_walls = true`.
//!
//! To agree with libtcod exactly, the default arithmetic is libtcod's: slopes are `f32`,
//! column bounds are rounded with its `roundf(n * (1 +/- FLT_EPSILON))`, out-of-grid tiles
//! are skipped without changing the wall/floor state of the scan, and a row whose first tile
//! leaves the grid ends its branch. libtcod's rounding takes half-integer bounds away from
//! zero, which lets a few floor pairs per map see each other one way only; the
//! [`LineOfSight::ExactSymmetric`] variant uses Ford's exact fractions instead and is exactly
//! symmetric. Rows are scanned from an explicit stack instead of by
//! recursion (the visible set does not depend on the order), so nothing is allocated once
//! the buffers have grown.

use crate::geom::Pos;
use crate::grid::Grid;
use serde::{Deserialize, Serialize};

/// Which arithmetic the shadowcasting scan uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LineOfSight {
    /// libtcod's `f32` slopes and rounding: the SPEC's reference, cell for cell. Its
    /// rounding of half-integer column bounds away from zero makes a few floor pairs per
    /// map see each other one way only.
    #[default]
    Libtcod,
    /// Ford's exact rational slopes with ties rounded inwards: floor-to-floor visibility is
    /// exactly symmetric. Differs from libtcod on a few cells per map.
    ExactSymmetric,
}

/// Slope arithmetic of one variant of the scan.
trait SlopeMath {
    type Slope: Copy;
    const LOW: Self::Slope;
    const HIGH: Self::Slope;
    /// The slope through the left edge of tile `(depth, column)`: `(2 column - 1) / (2 depth)`.
    fn slope(depth: i32, column: i32) -> Self::Slope;
    /// First column of a row: `depth * low`, halves rounded up.
    fn min_column(depth: i32, low: Self::Slope) -> i32;
    /// Last column of a row: `depth * high`, halves rounded down.
    fn max_column(depth: i32, high: Self::Slope) -> i32;
    /// What [`SlopeMath::is_symmetric`] needs of a row, computed once per change of slope.
    type Bounds: Copy;
    /// The bounds of a row at `depth` between `low` and `high`.
    fn bounds(depth: i32, low: Self::Slope, high: Self::Slope) -> Self::Bounds;
    /// Whether a floor tile's centre lies within the slopes.
    fn is_symmetric(column: i32, bounds: Self::Bounds) -> bool;
}

/// libtcod's arithmetic.
struct F32Math;

impl SlopeMath for F32Math {
    type Slope = f32;
    const LOW: f32 = -1.0;
    const HIGH: f32 = 1.0;

    #[inline]
    fn slope(depth: i32, column: i32) -> f32 {
        (2.0 * column as f32 - 1.0) / (2.0 * depth as f32)
    }

    /// libtcod's `round_half_up`: `roundf(n * (1 + FLT_EPSILON))`, halves away from zero.
    #[inline]
    fn min_column(depth: i32, low: f32) -> i32 {
        (depth as f32 * low * (1.0 + f32::EPSILON)).round() as i32
    }

    /// libtcod's `round_half_down`: `roundf(n * (1 - FLT_EPSILON))`, halves towards zero.
    #[inline]
    fn max_column(depth: i32, high: f32) -> i32 {
        (depth as f32 * high * (1.0 - f32::EPSILON)).round() as i32
    }

    type Bounds = (f32, f32);

    /// `depth * low` and `depth * high`, the products libtcod's `is_symmetric` compares with.
    #[inline]
    fn bounds(depth: i32, low: f32, high: f32) -> (f32, f32) {
        (depth as f32 * low, depth as f32 * high)
    }

    #[inline]
    fn is_symmetric(column: i32, (lo, hi): (f32, f32)) -> bool {
        let c = column as f32;
        c >= lo && c <= hi
    }
}

/// Ford's exact arithmetic: a slope is `(num, den)` with `den > 0`.
struct ExactMath;

impl SlopeMath for ExactMath {
    type Slope = (i32, i32);
    const LOW: (i32, i32) = (-1, 1);
    const HIGH: (i32, i32) = (1, 1);

    #[inline]
    fn slope(depth: i32, column: i32) -> (i32, i32) {
        (2 * column - 1, 2 * depth)
    }

    /// `floor(depth * low + 1/2)`.
    #[inline]
    fn min_column(depth: i32, (n, d): (i32, i32)) -> i32 {
        (2 * depth * n + d).div_euclid(2 * d)
    }

    /// `ceil(depth * high - 1/2)`.
    #[inline]
    fn max_column(depth: i32, (n, d): (i32, i32)) -> i32 {
        -(d - 2 * depth * n).div_euclid(2 * d)
    }

    type Bounds = (i32, (i32, i32), (i32, i32));

    #[inline]
    fn bounds(depth: i32, low: (i32, i32), high: (i32, i32)) -> Self::Bounds {
        (depth, low, high)
    }

    #[inline]
    fn is_symmetric(column: i32, (depth, (ln, ld), (hn, hd)): Self::Bounds) -> bool {
        column * ld >= depth * ln && column * hd <= depth * hn
    }
}

/// One row of a quadrant scan: its depth and the slopes that bound it.
#[derive(Clone, Copy, Debug)]
struct Row<S> {
    depth: i32,
    low: S,
    high: S,
}

/// The columns `lo..=hi` of `[column_min, column_max]` whose tiles
/// `(rx + column xy, ry + column yy)` lie inside a `width x height` grid (one of `xy`, `yy`
/// is 0, the other +-1). Empty (`lo > hi`) when none does.
#[allow(clippy::too_many_arguments)]
#[inline]
fn in_grid_columns(
    column_min: i32,
    column_max: i32,
    rx: i32,
    ry: i32,
    xy: i32,
    yy: i32,
    width: i32,
    height: i32,
) -> (i32, i32) {
    // Along the row, the moving coordinate is `base + column * dir` within `[0, size)`.
    let (base, dir, size) = if xy != 0 {
        (rx, xy, width)
    } else {
        (ry, yy, height)
    };
    let (a, b) = if dir > 0 {
        (-base, size - 1 - base)
    } else {
        (base - (size - 1), base)
    };
    (column_min.max(a), column_max.min(b))
}

/// libtcod's quadrant matrices `{xx, xy, yx, yy}`, with `x` the column and `y` the row:
/// the tile at `(depth, column)` of a quadrant is at
/// `(col, row) = (x0 + depth xx + column xy, y0 + depth yx + column yy)`.
const QUADRANTS: [[i32; 4]; 4] = [[1, 0, 0, 1], [0, 1, 1, 0], [0, -1, -1, 0], [-1, 0, 0, -1]];

/// The set of cells visible from an origin, with reusable buffers.
#[derive(Clone, Debug, Default)]
pub struct FieldOfView {
    visible: Vec<bool>,
    cells: Vec<u32>,
    stack_f32: Vec<Row<f32>>,
    stack_exact: Vec<Row<(i32, i32)>>,
}

impl FieldOfView {
    /// An empty field of view; buffers grow on the first [`FieldOfView::compute`].
    pub fn new() -> Self {
        Self::default()
    }

    /// Computes the cells visible from `origin` on `grid` with libtcod's arithmetic. A WALL
    /// reached by the scan is visible (walls lit); cells outside the grid are never visible.
    pub fn compute(&mut self, grid: &Grid, origin: Pos) {
        self.compute_with(grid, origin, LineOfSight::Libtcod);
    }

    /// Computes the cells visible from `origin` with the chosen arithmetic.
    pub fn compute_with(&mut self, grid: &Grid, origin: Pos, variant: LineOfSight) {
        if self.visible.len() != grid.len() {
            self.visible = vec![false; grid.len()];
        } else {
            for &i in &self.cells {
                self.visible[i as usize] = false;
            }
        }
        self.cells.clear();
        self.mark(grid.index(origin));
        match variant {
            LineOfSight::Libtcod => {
                let mut stack = std::mem::take(&mut self.stack_f32);
                self.scan::<F32Math>(grid, origin, &mut stack);
                self.stack_f32 = stack;
            }
            LineOfSight::ExactSymmetric => {
                let mut stack = std::mem::take(&mut self.stack_exact);
                self.scan::<ExactMath>(grid, origin, &mut stack);
                self.stack_exact = stack;
            }
        }
    }

    /// The four quadrant scans of libtcod's `scan`, rows taken from `stack`.
    fn scan<M: SlopeMath>(&mut self, grid: &Grid, origin: Pos, stack: &mut Vec<Row<M::Slope>>) {
        let (x0, y0) = (origin.col as i32, origin.row as i32);
        let (width, height) = (grid.cols() as i32, grid.rows() as i32);
        let inside = |x: i32, y: i32| x >= 0 && y >= 0 && x < width && y < height;
        let cells = grid.cells();
        for [xx, xy, yx, yy] in QUADRANTS {
            stack.clear();
            stack.push(Row {
                depth: 1,
                low: M::LOW,
                high: M::HIGH,
            });
            while let Some(mut row) = stack.pop() {
                let (rx, ry) = (x0 + row.depth * xx, y0 + row.depth * yx);
                if !inside(rx, ry) {
                    continue;
                }
                let column_min = M::min_column(row.depth, row.low);
                let column_max = M::max_column(row.depth, row.high);
                // Out-of-grid tiles are skipped without touching the scan state, so the loop
                // runs over the in-grid part of the row only (`column != column_min` still
                // compares with the unclamped bound, as libtcod does).
                let (lo, hi) = in_grid_columns(column_min, column_max, rx, ry, xy, yy, width, height);
                let step = xy + yy * width;
                let mut index = (ry + lo * yy) * width + (rx + lo * xy);
                let mut prev_is_wall = false;
                let mut bounds = M::bounds(row.depth, row.low, row.high);
                for column in lo..=hi {
                    let i = index as usize;
                    index += step;
                    let is_wall = !cells[i].is_free();
                    if is_wall || M::is_symmetric(column, bounds) {
                        self.mark(i);
                    }
                    if prev_is_wall && !is_wall {
                        row.low = M::slope(row.depth, column);
                        bounds = M::bounds(row.depth, row.low, row.high);
                    }
                    if column != column_min && !prev_is_wall && is_wall {
                        stack.push(Row {
                            depth: row.depth + 1,
                            low: row.low,
                            high: M::slope(row.depth, column),
                        });
                    }
                    prev_is_wall = is_wall;
                }
                if !prev_is_wall {
                    stack.push(Row {
                        depth: row.depth + 1,
                        ..row
                    });
                }
            }
        }
    }

    /// Makes `cells` the field of view, in that order: row-major indices on a grid of `len`
    /// cells, as [`FieldOfView::cells`] returned them for some origin (how a field of view
    /// computed once is reused).
    pub fn set_cells(&mut self, len: usize, cells: &[u32]) {
        if self.visible.len() != len {
            self.visible = vec![false; len];
        } else {
            for &i in &self.cells {
                self.visible[i as usize] = false;
            }
        }
        self.cells.clear();
        self.cells.extend_from_slice(cells);
        for &i in cells {
            self.visible[i as usize] = true;
        }
    }

    #[inline]
    fn mark(&mut self, index: usize) {
        if !self.visible[index] {
            self.visible[index] = true;
            self.cells.push(index as u32);
        }
    }

    /// Whether the cell at this row-major index is visible.
    #[inline]
    pub fn is_visible(&self, index: usize) -> bool {
        self.visible.get(index).copied().unwrap_or(false)
    }

    /// Row-major indices of the visible cells, in discovery order.
    #[inline]
    pub fn cells(&self) -> &[u32] {
        &self.cells
    }

    /// The visibility mask, row-major (`true` = visible).
    #[inline]
    pub fn mask(&self) -> &[bool] {
        &self.visible
    }
}
