//! What the agent receives each step (SPEC 3, paper Section II-C and Fig. 2): the cells it
//! can see, the targets it detected, its own position. Nothing else of the ground truth.

use crate::fov::{FieldOfView, LineOfSight};
use crate::geom::Pos;
use crate::grid::{Cell, Grid};

/// The six binary observation layers, in SPEC order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Layer {
    /// Visible WALL cells.
    Walls,
    /// Visible traversable cells (with or without terrain).
    Free,
    /// Cells where a target was detected this step.
    Targets,
    /// The agent's cell, one-hot.
    Agent,
    /// Visible MEADOW cells.
    Meadow,
    /// Visible FOREST cells.
    Forest,
}

impl Layer {
    /// The layers in the order of [`Observation::write_layers`].
    pub const ALL: [Layer; 6] = [
        Layer::Walls,
        Layer::Free,
        Layer::Targets,
        Layer::Agent,
        Layer::Meadow,
        Layer::Forest,
    ];

    /// Display name.
    pub const fn name(self) -> &'static str {
        match self {
            Layer::Walls => "Walls",
            Layer::Free => "Free",
            Layer::Targets => "Targets",
            Layer::Agent => "Agent",
            Layer::Meadow => "Meadow",
            Layer::Forest => "Forest",
        }
    }
}

/// One observation. Buffers are reused from step to step by the environment.
#[derive(Clone, Debug, Default)]
pub struct Observation {
    rows: usize,
    cols: usize,
    agent: Pos,
    /// The cells in line of sight this step.
    fov: FieldOfView,
    /// Per cell, what the agent saw there; read only where `fov` says the cell is visible
    /// now (elsewhere it holds what was seen on an earlier step, never unseen ground truth).
    seen: Vec<Cell>,
    /// Cells where a target was detected this step.
    detections: Vec<Pos>,
    /// Every field of view computed on this episode's grid, by agent cell.
    views: ViewMemo,
}

/// The fields of view already computed on one grid, by origin: the grid does not change
/// within an episode, so line of sight from a cell the agent returns to (or stays on) is
/// computed once. Cleared with [`Observation::forget_views`] when the grid changes; its
/// buffers are kept, so an episode allocates only while it meets new cells.
#[derive(Clone, Debug, Default)]
struct ViewMemo {
    /// Per origin cell, `(start, len)` of its visible cells in `arena`; `start = u32::MAX`
    /// for an origin not seen yet.
    span: Vec<(u32, u32)>,
    /// The visible cells of every origin seen, one run each, in discovery order.
    arena: Vec<u32>,
    /// The arithmetic they were computed with.
    line_of_sight: LineOfSight,
}

const NOT_SEEN: (u32, u32) = (u32::MAX, 0);

impl Observation {
    /// Computes line of sight from `agent` and records the visible cells of `grid`.
    pub(crate) fn look(&mut self, grid: &Grid, agent: Pos, line_of_sight: LineOfSight) {
        self.rows = grid.rows();
        self.cols = grid.cols();
        self.agent = agent;
        if self.seen.len() != grid.len() {
            self.seen = vec![Cell::Wall; grid.len()];
        }
        let views = &mut self.views;
        if views.span.len() != grid.len() || views.line_of_sight != line_of_sight {
            views.span.clear();
            views.span.resize(grid.len(), NOT_SEEN);
            views.arena.clear();
            views.line_of_sight = line_of_sight;
        }
        let origin = grid.index(agent);
        match views.span[origin] {
            NOT_SEEN => {
                self.fov.compute_with(grid, agent, line_of_sight);
                let start = views.arena.len() as u32;
                views.arena.extend_from_slice(self.fov.cells());
                views.span[origin] = (start, self.fov.cells().len() as u32);
            }
            (start, len) => {
                let cells = &views.arena[start as usize..(start + len) as usize];
                self.fov.set_cells(grid.len(), cells);
            }
        }
        let cells = grid.cells();
        for &i in self.fov.cells() {
            self.seen[i as usize] = cells[i as usize];
        }
        self.detections.clear();
    }

    /// Drops the remembered fields of view: the next [`Observation::look`] is on a new grid.
    pub(crate) fn forget_views(&mut self) {
        self.views.span.fill(NOT_SEEN);
        self.views.arena.clear();
    }

    pub(crate) fn detect(&mut self, pos: Pos) {
        self.detections.push(pos);
    }

    /// The field of view this observation was made with.
    pub fn field_of_view(&self) -> &FieldOfView {
        &self.fov
    }

    /// Grid height.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Grid width.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// The agent's cell.
    pub fn agent(&self) -> Pos {
        self.agent
    }

    /// What is seen at a row-major index: `None` if the cell is not visible.
    #[inline]
    pub fn cell(&self, index: usize) -> Option<Cell> {
        self.fov.is_visible(index).then(|| self.seen[index])
    }

    /// Row-major indices of every visible cell.
    #[inline]
    pub fn visible(&self) -> &[u32] {
        self.fov.cells()
    }

    /// Cells where a target was detected this step (true target and false alarms alike).
    #[inline]
    pub fn detections(&self) -> &[Pos] {
        &self.detections
    }

    /// Whether `layer` is set at this row-major index.
    pub fn layer_value(&self, layer: Layer, index: usize) -> bool {
        let cell = self.cell(index);
        match layer {
            Layer::Walls => cell == Some(Cell::Wall),
            Layer::Free => cell.is_some_and(Cell::is_free),
            Layer::Meadow => cell == Some(Cell::Meadow),
            Layer::Forest => cell == Some(Cell::Forest),
            Layer::Agent => index == self.agent.row * self.cols + self.agent.col,
            Layer::Targets => self.detections.iter().any(|p| p.row * self.cols + p.col == index),
        }
    }

    /// Writes the six layers as 0/1 values, shape `[6, rows, cols]` in [`Layer::ALL`] order.
    /// `out` must hold `6 * rows * cols` values.
    pub fn write_layers(&self, out: &mut [f32]) {
        let n = self.rows * self.cols;
        assert_eq!(
            out.len(),
            Layer::ALL.len() * n,
            "layer buffer must hold 6 x rows x cols values"
        );
        out.fill(0.0);
        for &i in self.fov.cells() {
            let i = i as usize;
            let cell = self.seen[i];
            let slot = if cell.is_free() { 1 } else { 0 };
            out[slot * n + i] = 1.0;
            match cell {
                Cell::Meadow => out[4 * n + i] = 1.0,
                Cell::Forest => out[5 * n + i] = 1.0,
                _ => {}
            }
        }
        for p in &self.detections {
            out[2 * n + p.row * self.cols + p.col] = 1.0;
        }
        out[3 * n + self.agent.row * self.cols + self.agent.col] = 1.0;
    }
}
