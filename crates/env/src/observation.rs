//! What the agent receives each step (SPEC 3, paper Section II-C and Fig. 2): the cells it
//! can see, the targets it detected, its own position. Nothing else of the ground truth.

use crate::geom::Pos;
use crate::grid::Cell;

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
    /// Per cell: what is seen there this step, `None` where not visible.
    view: Vec<Option<Cell>>,
    /// Row-major indices of the visible cells.
    visible: Vec<u32>,
    /// Cells where a target was detected this step.
    detections: Vec<Pos>,
}

impl Observation {
    pub(crate) fn begin(&mut self, rows: usize, cols: usize, agent: Pos) {
        if self.view.len() != rows * cols {
            self.view = vec![None; rows * cols];
        } else {
            for &i in &self.visible {
                self.view[i as usize] = None;
            }
        }
        self.rows = rows;
        self.cols = cols;
        self.agent = agent;
        self.visible.clear();
        self.detections.clear();
    }

    pub(crate) fn see(&mut self, index: u32, cell: Cell) {
        self.view[index as usize] = Some(cell);
        self.visible.push(index);
    }

    pub(crate) fn detect(&mut self, pos: Pos) {
        self.detections.push(pos);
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
        self.view[index]
    }

    /// Row-major indices of every visible cell.
    #[inline]
    pub fn visible(&self) -> &[u32] {
        &self.visible
    }

    /// Cells where a target was detected this step (true target and false alarms alike).
    #[inline]
    pub fn detections(&self) -> &[Pos] {
        &self.detections
    }

    /// Whether `layer` is set at this row-major index.
    pub fn layer_value(&self, layer: Layer, index: usize) -> bool {
        let cell = self.view[index];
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
        assert_eq!(out.len(), 6 * n, "layer buffer must hold 6 x rows x cols values");
        out.fill(0.0);
        for &i in &self.visible {
            let i = i as usize;
            let cell = self.view[i];
            let slot = match cell {
                Some(Cell::Wall) => 0,
                _ => 1,
            };
            out[slot * n + i] = 1.0;
            match cell {
                Some(Cell::Meadow) => out[4 * n + i] = 1.0,
                Some(Cell::Forest) => out[5 * n + i] = 1.0,
                _ => {}
            }
        }
        for p in &self.detections {
            out[2 * n + p.row * self.cols + p.col] = 1.0;
        }
        out[3 * n + self.agent.row * self.cols + self.agent.col] = 1.0;
    }
}
