//! The mental map (SPEC 6, paper Section III-A, Figs. 5-6): persistent feature layers built
//! from the observations of one episode.

use crate::distance::{BLOCKED, DistanceMap, Padded, UNREACHABLE};
use gridnav_env::{Action, Cell, Observation, Pos};
use std::sync::atomic::{AtomicU64, Ordering};

/// `M_O` of a cell never observed.
pub const UNOBSERVED: f32 = 0.5;
/// `M_O` of a cell observed FREE.
pub const OBSERVED_FREE: f32 = 1.0;
/// `M_O` of a cell observed WALL, or filled as WALL because it cannot be reached.
pub const OBSERVED_WALL: f32 = 0.0;
/// `M_P` of an observed WALL (for legibility, as in the paper).
pub const PATH_WALL: f32 = -1.0;
/// The decay of `M_R` per step (`gamma_r`).
pub const RECENCY_DECAY: f32 = 0.99;

/// The seven persistent layers, each `rows x cols`, row-major.
#[derive(Debug)]
pub struct MentalMap {
    rows: usize,
    cols: usize,
    /// `M_O`: 0.5 unobserved, 1 observed FREE, 0 observed (or filled) WALL.
    occupancy: Vec<f32>,
    /// `M_P`: visits per cell; -1 on observed walls.
    path: Vec<f32>,
    /// `M_t1`: observed MEADOW.
    meadow: Vec<f32>,
    /// `M_t2`: observed FOREST.
    forest: Vec<f32>,
    /// `M_T`: how often a target was detected in each cell since the agent last entered it.
    targets: Vec<f32>,
    /// `M_A`: the agent's cell (the layer is one-hot).
    agent: Pos,
    /// `M_R`: 1 where FREE was seen this step, decaying by 0.99 per step elsewhere.
    recency: Vec<f32>,
    /// Number of cells with `M_T > 0`.
    known_targets: usize,
    /// Number of cells with `M_O = 0.5`.
    unobserved: usize,
    /// Unique to this map and episode (from a process-wide counter), so that caches keyed on
    /// the versions below never match another map or episode.
    epoch: u64,
    /// Bumped whenever any `M_O` value changes.
    occupancy_version: u64,
    /// Bumped whenever the set of cells with `M_T > 0` changes.
    target_set_version: u64,
    /// Padded BFS template of `M_O > 0` (see [`crate::Padded`]).
    template: Vec<u32>,
    padded: Padded,
    /// Whether a newly observed WALL may have cut a region off since the last fill.
    may_disconnect: bool,
    reach: DistanceMap,
}

impl Clone for MentalMap {
    fn clone(&self) -> Self {
        let mut copy = Self::new(self.rows, self.cols);
        copy.clone_from(self);
        copy
    }

    /// Copies every layer and key into this map's buffers (no allocation when the sizes
    /// match: the belief filter copies a map every step). The reachability scratch space is
    /// not copied; it holds nothing between updates.
    fn clone_from(&mut self, source: &Self) {
        self.rows = source.rows;
        self.cols = source.cols;
        self.occupancy.clone_from(&source.occupancy);
        self.path.clone_from(&source.path);
        self.meadow.clone_from(&source.meadow);
        self.forest.clone_from(&source.forest);
        self.targets.clone_from(&source.targets);
        self.agent = source.agent;
        self.recency.clone_from(&source.recency);
        self.known_targets = source.known_targets;
        self.unobserved = source.unobserved;
        self.epoch = source.epoch;
        self.occupancy_version = source.occupancy_version;
        self.target_set_version = source.target_set_version;
        self.template.clone_from(&source.template);
        self.padded = source.padded;
        self.may_disconnect = source.may_disconnect;
    }
}

static EPOCHS: AtomicU64 = AtomicU64::new(1);

/// A process-wide unique number for a map's episode.
fn next_epoch() -> u64 {
    EPOCHS.fetch_add(1, Ordering::Relaxed)
}

/// Names of the six network-input layers, in SPEC order.
pub const INPUT_LAYERS: [&str; INPUT_CHANNELS] = ["M_O", "M_P", "M_t1", "M_t2", "M_T", "M_A"];

/// The number of network-input layers (the U-Net's input channels): `[M_O, M_P, M_t1,
/// M_t2, M_T, M_A]`.
pub const INPUT_CHANNELS: usize = 6;

/// The fixed scaling of `M_P` and `M_T` in the network input (SPEC 6 allows one for
/// conditioning; the other layers are 0/1): chosen when a model is trained, recorded in its
/// checkpoint, and applied by whoever feeds it ([`MentalMap::write_input`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputScaling {
    /// Multiplies `M_P`.
    pub path: f32,
    /// Multiplies `M_T`.
    pub targets: f32,
}

impl InputScaling {
    /// No scaling: `M_P` and `M_T` as the map holds them.
    pub const RAW: Self = Self {
        path: 1.0,
        targets: 1.0,
    };
}

impl Default for InputScaling {
    /// [`InputScaling::RAW`].
    fn default() -> Self {
        Self::RAW
    }
}

impl MentalMap {
    /// An empty map for a `rows x cols` grid: everything unobserved.
    pub fn new(rows: usize, cols: usize) -> Self {
        let n = rows * cols;
        Self {
            rows,
            cols,
            occupancy: vec![UNOBSERVED; n],
            path: vec![0.0; n],
            meadow: vec![0.0; n],
            forest: vec![0.0; n],
            targets: vec![0.0; n],
            agent: Pos::new(0, 0),
            recency: vec![0.0; n],
            known_targets: 0,
            unobserved: n,
            epoch: next_epoch(),
            occupancy_version: 0,
            target_set_version: 0,
            template: Self::fresh_template(Padded { rows, cols }),
            padded: Padded { rows, cols },
            may_disconnect: false,
            reach: DistanceMap::new(),
        }
    }

    /// The BFS template of a fully unobserved map: every cell passable.
    fn fresh_template(padded: Padded) -> Vec<u32> {
        let mut t = padded.blocked_template();
        for i in 0..padded.rows * padded.cols {
            t[padded.pad(i)] = UNREACHABLE;
        }
        t
    }

    /// Sets `M_O` of a cell, keeping the template and version in step.
    #[inline]
    fn set_occupancy(&mut self, i: usize, v: f32) {
        if self.occupancy[i] != v {
            if self.occupancy[i] == UNOBSERVED {
                self.unobserved -= 1;
            }
            self.occupancy[i] = v;
            self.template[self.padded.pad(i)] = if v > 0.0 { UNREACHABLE } else { BLOCKED };
            self.occupancy_version += 1;
            if v == OBSERVED_WALL && !self.may_disconnect && !self.ring_connected(i) {
                self.may_disconnect = true;
            }
        }
    }

    /// Starts a new episode from its first observation (all layers reset, then updated).
    pub fn reset(&mut self, first: &Observation) {
        if self.rows != first.rows() || self.cols != first.cols() {
            *self = Self::new(first.rows(), first.cols());
        } else {
            self.occupancy.fill(UNOBSERVED);
            self.path.fill(0.0);
            self.meadow.fill(0.0);
            self.forest.fill(0.0);
            self.targets.fill(0.0);
            self.recency.fill(0.0);
            self.known_targets = 0;
            self.unobserved = self.rows * self.cols;
            self.template = Self::fresh_template(self.padded);
            self.epoch = next_epoch();
            self.occupancy_version = 0;
            self.target_set_version = 0;
        }
        self.update(first);
    }

    /// Updates every layer from one observation (SPEC 6). Allocates nothing.
    pub fn update(&mut self, obs: &Observation) {
        let agent = obs.agent();
        let a = agent.row * self.cols + agent.col;
        self.agent = agent;
        // M_P: one more visit to the agent's cell.
        self.path[a] += 1.0;
        // M_R: decay everywhere, then 1 on the FREE cells seen now.
        for v in &mut self.recency {
            *v *= RECENCY_DECAY;
        }
        for &i in obs.visible() {
            let i = i as usize;
            let Some(cell) = obs.cell(i) else { continue };
            match cell {
                Cell::Wall => {
                    self.set_occupancy(i, OBSERVED_WALL);
                    self.path[i] = PATH_WALL;
                }
                free => {
                    self.set_occupancy(i, OBSERVED_FREE);
                    self.recency[i] = 1.0;
                    match free {
                        Cell::Meadow => self.meadow[i] = 1.0,
                        Cell::Forest => self.forest[i] = 1.0,
                        _ => {}
                    }
                }
            }
        }
        // M_T: the agent's cell is reset on entry, then each detection counts.
        if self.targets[a] > 0.0 {
            self.targets[a] = 0.0;
            self.known_targets -= 1;
            self.target_set_version += 1;
        }
        for p in obs.detections() {
            let i = p.row * self.cols + p.col;
            if self.targets[i] == 0.0 {
                self.known_targets += 1;
                self.target_set_version += 1;
            }
            self.targets[i] += 1.0;
        }
        self.fill_unreachable(a);
    }

    /// Whether the traversable 4-neighbours of cell `i` all lie on one arc of traversable
    /// cells of its 8-neighbour ring. If so, closing `i` cannot disconnect anything: any path
    /// through `i` can go around it along the ring.
    fn ring_connected(&self, i: usize) -> bool {
        let (r, c) = ((i / self.cols) as isize, (i % self.cols) as isize);
        // The ring in circular order, starting north; even positions are 4-neighbours.
        const RING: [(isize, isize); 8] = [
            (-1, 0),
            (-1, 1),
            (0, 1),
            (1, 1),
            (1, 0),
            (1, -1),
            (0, -1),
            (-1, -1),
        ];
        let mut open = [false; 8];
        for (k, (dr, dc)) in RING.into_iter().enumerate() {
            let (rr, cc) = (r + dr, c + dc);
            open[k] = rr >= 0
                && cc >= 0
                && (rr as usize) < self.rows
                && (cc as usize) < self.cols
                && self.occupancy[rr as usize * self.cols + cc as usize] > 0.0;
        }
        // Count arcs (maximal circular runs of open cells) that hold a 4-neighbour.
        let Some(start) = (0..8).find(|&k| !open[k]) else {
            return true;
        };
        let mut arcs = 0;
        let mut in_arc_with_neighbour = false;
        let mut in_arc = false;
        for step in 1..=8 {
            let k = (start + step) % 8;
            if open[k] {
                if !in_arc {
                    in_arc = true;
                    in_arc_with_neighbour = false;
                }
                if k % 2 == 0 && !in_arc_with_neighbour {
                    in_arc_with_neighbour = true;
                    arcs += 1;
                }
            } else {
                in_arc = false;
            }
        }
        arcs <= 1
    }

    /// Every unobserved cell that cannot be reached from the agent through cells with
    /// `M_O > 0` becomes WALL (`M_O = 0`). Only a newly observed wall that is not
    /// [`MentalMap::ring_connected`] can cut a region off, so the search runs only after one.
    fn fill_unreachable(&mut self, start: usize) {
        if self.unobserved == 0 || !self.may_disconnect {
            self.may_disconnect = false;
            return;
        }
        let mut reach = std::mem::take(&mut self.reach);
        reach.compute_from(self.padded, &self.template, start);
        for (i, d) in reach.iter().enumerate() {
            if d == UNREACHABLE && self.occupancy[i] == UNOBSERVED {
                self.set_occupancy(i, OBSERVED_WALL);
            }
        }
        // The fill leaves every remaining cell reachable.
        self.may_disconnect = false;
        self.reach = reach;
    }

    /// Clears `M_T` on every detected cell where `keep` is false (the belief filter's view of
    /// the map, [`crate::evidence::BeliefFilter`]). A map changed this way gets a new episode
    /// number, so that no cache keyed on [`MentalMap::target_key`] takes it for the map it
    /// was copied from, or for an earlier filtered copy.
    pub fn retain_targets(&mut self, keep: impl Fn(usize) -> bool) {
        let mut changed = false;
        for (i, t) in self.targets.iter_mut().enumerate() {
            if *t > 0.0 && !keep(i) {
                *t = 0.0;
                self.known_targets -= 1;
                changed = true;
            }
        }
        if changed {
            self.target_set_version += 1;
            self.epoch = next_epoch();
        }
    }

    /// A key that changes whenever `M_O` changes (or the map or episode changes).
    pub fn occupancy_key(&self) -> (u64, u64) {
        (self.epoch, self.occupancy_version)
    }

    /// A key that changes whenever `M_O` or the set of cells with `M_T > 0` changes.
    pub fn target_key(&self) -> (u64, u64, u64) {
        (self.epoch, self.occupancy_version, self.target_set_version)
    }

    /// The padded BFS template of `M_O > 0` (see [`crate::Padded`]).
    pub fn bfs_template(&self) -> &[u32] {
        &self.template
    }

    /// The padded shape of the grid.
    pub fn padded(&self) -> Padded {
        self.padded
    }

    /// Grid height.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Grid width.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.rows * self.cols
    }

    /// Whether the map has no cells.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `M_O`, row-major.
    pub fn occupancy(&self) -> &[f32] {
        &self.occupancy
    }

    /// `M_P`, row-major.
    pub fn path(&self) -> &[f32] {
        &self.path
    }

    /// `M_t1` (MEADOW), row-major.
    pub fn meadow(&self) -> &[f32] {
        &self.meadow
    }

    /// `M_t2` (FOREST), row-major.
    pub fn forest(&self) -> &[f32] {
        &self.forest
    }

    /// `M_T`, row-major: how often each cell was detected as a target, false alarms included
    /// (a detection, not necessarily a target).
    pub fn detections(&self) -> &[f32] {
        &self.targets
    }

    /// `M_R`, row-major.
    pub fn recency(&self) -> &[f32] {
        &self.recency
    }

    /// The agent's cell (`M_A` is one-hot there).
    pub fn agent(&self) -> Pos {
        self.agent
    }

    /// Row-major index of the agent's cell.
    pub fn agent_index(&self) -> usize {
        self.agent.row * self.cols + self.agent.col
    }

    /// Whether a cell may be walked through: `M_O > 0` (observed FREE or unobserved).
    #[inline]
    pub fn traversable(&self, index: usize) -> bool {
        self.occupancy[index] > 0.0
    }

    /// The traversable (`M_O > 0`) 4-neighbours of `cell`, in action order, with the move
    /// that reaches each.
    pub fn neighbours(&self, cell: usize) -> impl Iterator<Item = (Action, usize)> + '_ {
        let (r, c) = (cell / self.cols, cell % self.cols);
        Action::ALL.into_iter().filter_map(move |action| {
            let (dr, dc) = action.delta();
            let (nr, nc) = (r.checked_add_signed(dr)?, c.checked_add_signed(dc)?);
            let n = nr * self.cols + nc;
            (nr < self.rows && nc < self.cols && self.traversable(n)).then_some((action, n))
        })
    }

    /// Whether any cell has `M_T > 0`.
    pub fn has_known_targets(&self) -> bool {
        self.known_targets > 0
    }

    /// Whether any cell is still unobserved (`M_O = 0.5`).
    pub fn has_unobserved(&self) -> bool {
        self.unobserved > 0
    }

    /// Writes the network input `[M_O, M_P, M_t1, M_t2, M_T, M_A]`, shape `[6, rows, cols]`,
    /// with `M_P` and `M_T` multiplied as `scaling` says. `out` holds `6 * rows * cols`.
    pub fn write_input(&self, out: &mut [f32], scaling: InputScaling) {
        let n = self.len();
        assert_eq!(
            out.len(),
            INPUT_CHANNELS * n,
            "input buffer must hold 6 x rows x cols values"
        );
        out[..n].copy_from_slice(&self.occupancy);
        for (o, &p) in out[n..2 * n].iter_mut().zip(&self.path) {
            *o = p * scaling.path;
        }
        out[2 * n..3 * n].copy_from_slice(&self.meadow);
        out[3 * n..4 * n].copy_from_slice(&self.forest);
        for (o, &t) in out[4 * n..5 * n].iter_mut().zip(&self.targets) {
            *o = t * scaling.targets;
        }
        out[5 * n..].fill(0.0);
        out[5 * n + self.agent_index()] = 1.0;
    }

    /// The network input of [`MentalMap::write_input`] in a new vector, written once
    /// without zeroing it first (for callers that hand each observation away, such as the
    /// Python environment).
    pub fn input(&self, scaling: InputScaling) -> Vec<f32> {
        let n = self.len();
        let mut out = Vec::with_capacity(INPUT_CHANNELS * n);
        out.extend_from_slice(&self.occupancy);
        out.extend(self.path.iter().map(|&p| p * scaling.path));
        out.extend_from_slice(&self.meadow);
        out.extend_from_slice(&self.forest);
        out.extend(self.targets.iter().map(|&t| t * scaling.targets));
        out.resize(INPUT_CHANNELS * n, 0.0);
        out[5 * n + self.agent_index()] = 1.0;
        out
    }
}
