//! The cave world of an episode (SPEC 2, paper Section II-B): caves by cellular automata,
//! terrain by a second automaton, agent and target placement.

use crate::error::EnvError;
use crate::geom::Pos;
use crate::grid::{Cell, Grid};
use crate::rng::EpisodeRng;
use crate::scenario::{CaveConfig, PlacementConfig, PlacementMethod, Scenario, TerrainConfig};
use rand::Rng;
use rand::seq::SliceRandom;

/// A target as placed in the world.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Target {
    /// Its cell.
    pub pos: Pos,
    /// Whether it is the true target (the others are false alarms).
    pub is_true: bool,
}

/// The ground truth of an episode: the full map, the agent's start, the targets.
#[derive(Clone, Debug, PartialEq)]
pub struct World {
    /// The full map.
    pub grid: Grid,
    /// The agent's starting cell.
    pub agent: Pos,
    /// The targets, in placement order.
    pub targets: Vec<Target>,
    /// The separation that tabu-disk sampling achieved (it shrinks only when the map cannot
    /// hold the targets at the configured separation); `None` for random-walk placement.
    pub separation: Option<f64>,
}

impl World {
    /// Generates the world of `scenario` from the episode RNG (deterministic).
    pub fn generate(scenario: &Scenario, rng: &mut EpisodeRng, seed: u64) -> Result<Self, EnvError> {
        let mut grid = caves(&scenario.caves, scenario.rows, scenario.cols, rng, seed)?;
        if scenario.terrain.enabled {
            paint_terrain(&mut grid, &scenario.terrain, rng);
        }
        let free: Vec<Pos> = (0..grid.len())
            .filter(|&i| grid.cells()[i].is_free())
            .map(|i| grid.pos(i))
            .collect();
        let agent = free[rng.random_range(0..free.len())];
        let (positions, separation) = match scenario.placement.method {
            PlacementMethod::TabuDisk => {
                let (p, r) = tabu_disk(&free, agent, &scenario.placement, rng);
                (p, Some(r))
            }
            PlacementMethod::RandomWalk => (random_walk(&grid, &free, agent, &scenario.placement, rng), None),
        };
        let true_index = scenario
            .placement
            .true_target
            .then(|| rng.random_range(0..positions.len()));
        let targets = positions
            .into_iter()
            .enumerate()
            .map(|(i, pos)| Target {
                pos,
                is_true: Some(i) == true_index,
            })
            .collect();
        Ok(Self {
            grid,
            agent,
            targets,
            separation,
        })
    }

    /// The true target's cell, if the scenario has one.
    pub fn true_target(&self) -> Option<Pos> {
        self.targets.iter().find(|t| t.is_true).map(|t| t.pos)
    }
}

/// Caves (SPEC 2): random fill, 4-5 smoothing, dilation + smoothing until one 4-connected
/// FREE region (else all but the largest filled), border walls, no diagonal gaps; redrawn
/// until the FREE fraction lies in the configured range.
pub fn caves(
    cfg: &CaveConfig,
    rows: usize,
    cols: usize,
    rng: &mut EpisodeRng,
    seed: u64,
) -> Result<Grid, EnvError> {
    let mut grid = Grid::filled(rows, cols, Cell::Wall);
    let mut scratch = Grid::filled(rows, cols, Cell::Wall);
    let mut regions = Regions::new(rows * cols);
    for _ in 0..cfg.max_redraws {
        random_fill(&mut grid, cfg.fill_probability, rng);
        for _ in 0..cfg.smoothing_passes {
            smooth(&grid, &mut scratch);
            std::mem::swap(&mut grid, &mut scratch);
        }
        for _ in 0..cfg.connect_rounds {
            if regions.label(&grid) <= 1 {
                break;
            }
            dilate_minor_regions(&mut grid, &regions);
            smooth(&grid, &mut scratch);
            std::mem::swap(&mut grid, &mut scratch);
        }
        if regions.label(&grid) > 1 {
            keep_largest_region(&mut grid, &regions);
        }
        open_diagonal_gaps(&mut grid, rng);
        let fraction = grid.free_count() as f64 / grid.len() as f64;
        if (cfg.min_free_fraction..=cfg.max_free_fraction).contains(&fraction) && fraction > 0.0 {
            return Ok(grid);
        }
    }
    Err(EnvError::Generation {
        min: cfg.min_free_fraction,
        max: cfg.max_free_fraction,
        tries: cfg.max_redraws,
        seed,
    })
}

/// Border cells WALL; interior cells WALL with probability `p`, else FREE.
fn random_fill(grid: &mut Grid, p: f64, rng: &mut EpisodeRng) {
    let (rows, cols) = (grid.rows(), grid.cols());
    for r in 0..rows {
        for c in 0..cols {
            let pos = Pos::new(r, c);
            let wall = grid.on_border(pos) || rng.random_bool(p);
            grid.set(pos, if wall { Cell::Wall } else { Cell::Free });
        }
    }
}

/// Number of WALL cells in the 3x3 neighbourhood of `(r, c)`, itself included; cells
/// outside the grid count as WALL.
fn walls_around(grid: &Grid, r: usize, c: usize) -> usize {
    let mut n = 0;
    for dr in -1isize..=1 {
        for dc in -1isize..=1 {
            let (rr, cc) = (r as isize + dr, c as isize + dc);
            let inside = rr >= 0 && cc >= 0 && (rr as usize) < grid.rows() && (cc as usize) < grid.cols();
            if !inside || !grid.at(Pos::new(rr as usize, cc as usize)).is_free() {
                n += 1;
            }
        }
    }
    n
}

/// One pass of the 4-5 rule: a cell becomes WALL iff at least 5 of its 3x3 neighbourhood are
/// WALL. Border cells stay WALL.
fn smooth(src: &Grid, dst: &mut Grid) {
    for r in 0..src.rows() {
        for c in 0..src.cols() {
            let pos = Pos::new(r, c);
            let wall = src.on_border(pos) || walls_around(src, r, c) >= 5;
            dst.set(pos, if wall { Cell::Wall } else { Cell::Free });
        }
    }
}

/// Labels of the 4-connected FREE regions of a grid, with reusable buffers.
struct Regions {
    label: Vec<u32>,
    sizes: Vec<usize>,
    queue: Vec<usize>,
}

const NO_REGION: u32 = u32::MAX;

impl Regions {
    fn new(len: usize) -> Self {
        Self {
            label: vec![NO_REGION; len],
            sizes: Vec::new(),
            queue: Vec::with_capacity(len),
        }
    }

    /// Labels every FREE cell; returns the number of regions.
    fn label(&mut self, grid: &Grid) -> usize {
        self.label.fill(NO_REGION);
        self.sizes.clear();
        for start in 0..grid.len() {
            if !grid.cells()[start].is_free() || self.label[start] != NO_REGION {
                continue;
            }
            let id = self.sizes.len() as u32;
            self.label[start] = id;
            self.queue.clear();
            self.queue.push(start);
            let mut head = 0;
            while head < self.queue.len() {
                let i = self.queue[head];
                head += 1;
                for n in grid.neighbour_indices(i).into_iter().flatten() {
                    if grid.cells()[n].is_free() && self.label[n] == NO_REGION {
                        self.label[n] = id;
                        self.queue.push(n);
                    }
                }
            }
            self.sizes.push(self.queue.len());
        }
        self.sizes.len()
    }

    /// The id of the largest region (the first one on ties).
    fn largest(&self) -> u32 {
        let mut best = 0;
        for (i, &s) in self.sizes.iter().enumerate() {
            if s > self.sizes[best] {
                best = i;
            }
        }
        best as u32
    }
}

/// Region dilation: every interior WALL cell 4-adjacent to a region other than the largest
/// becomes FREE, so that small regions grow towards the rest.
fn dilate_minor_regions(grid: &mut Grid, regions: &Regions) {
    let largest = regions.largest();
    let mut open = Vec::new();
    for i in 0..grid.len() {
        if grid.cells()[i].is_free() || grid.on_border(grid.pos(i)) {
            continue;
        }
        let touches_minor = grid.neighbour_indices(i).into_iter().flatten().any(|n| {
            let l = regions.label[n];
            l != NO_REGION && l != largest
        });
        if touches_minor {
            open.push(i);
        }
    }
    for i in open {
        grid.cells_mut()[i] = Cell::Free;
    }
}

/// Fills every FREE region but the largest with WALL.
fn keep_largest_region(grid: &mut Grid, regions: &Regions) {
    let largest = regions.largest();
    for (cell, &l) in grid.cells_mut().iter_mut().zip(&regions.label) {
        if l != NO_REGION && l != largest {
            *cell = Cell::Wall;
        }
    }
}

/// Whether the 2x2 window with top-left `(r, c)` is a diagonal gap: exactly its two cells on
/// one diagonal are FREE. Returns the two WALL cells if so.
pub(crate) fn diagonal_gap(grid: &Grid, r: usize, c: usize) -> Option<[Pos; 2]> {
    let tl = Pos::new(r, c);
    let tr = Pos::new(r, c + 1);
    let bl = Pos::new(r + 1, c);
    let br = Pos::new(r + 1, c + 1);
    let f = |p: Pos| grid.at(p).is_free();
    match (f(tl), f(tr), f(bl), f(br)) {
        (true, false, false, true) => Some([tr, bl]),
        (false, true, true, false) => Some([tl, br]),
        _ => None,
    }
}

/// Opens one of the two walls of every diagonal gap (repeating, since an opened wall can
/// create a new gap next to it). Only FREE cells are added, so connectivity is kept.
fn open_diagonal_gaps(grid: &mut Grid, rng: &mut EpisodeRng) {
    loop {
        let mut changed = false;
        for r in 0..grid.rows() - 1 {
            for c in 0..grid.cols() - 1 {
                if let Some(walls) = diagonal_gap(grid, r, c) {
                    let mut pick = walls[rng.random_range(0..2)];
                    if grid.on_border(pick) {
                        pick = if pick == walls[0] { walls[1] } else { walls[0] };
                    }
                    grid.set(pick, Cell::Free);
                    changed = true;
                }
            }
        }
        if !changed {
            return;
        }
    }
}

/// Terrain (SPEC 2): every FREE cell FOREST with probability `forest_probability`, else
/// MEADOW; then majority passes where only FREE cells vote (walls bound the patches).
pub fn paint_terrain(grid: &mut Grid, cfg: &TerrainConfig, rng: &mut EpisodeRng) {
    for cell in grid.cells_mut() {
        if cell.is_free() {
            *cell = if rng.random_bool(cfg.forest_probability) {
                Cell::Forest
            } else {
                Cell::Meadow
            };
        }
    }
    let mut next = grid.clone();
    for _ in 0..cfg.smoothing_passes {
        for r in 0..grid.rows() {
            for c in 0..grid.cols() {
                let pos = Pos::new(r, c);
                let here = grid.at(pos);
                if !here.is_free() {
                    continue;
                }
                let (mut forest, mut free) = (0, 0);
                for rr in r.saturating_sub(1)..=(r + 1).min(grid.rows() - 1) {
                    for cc in c.saturating_sub(1)..=(c + 1).min(grid.cols() - 1) {
                        match grid.at(Pos::new(rr, cc)) {
                            Cell::Forest => {
                                forest += 1;
                                free += 1;
                            }
                            Cell::Wall => {}
                            _ => free += 1,
                        }
                    }
                }
                let cell = match (2 * forest).cmp(&free) {
                    std::cmp::Ordering::Greater => Cell::Forest,
                    std::cmp::Ordering::Less => Cell::Meadow,
                    std::cmp::Ordering::Equal => here,
                };
                next.set(pos, cell);
            }
        }
        std::mem::swap(grid, &mut next);
    }
}

/// Tabu-disk sampling: uniform FREE cells at least `min_separation` from the agent and from
/// every accepted target, and at most `max_separation` (if set) from the agent. If the map
/// cannot hold them, the radius shrinks by 20% and the sampling restarts; below 1 it
/// degrades to distinct cells (within `max_separation`). Returns the targets and the radius
/// achieved.
fn tabu_disk(free: &[Pos], agent: Pos, cfg: &PlacementConfig, rng: &mut EpisodeRng) -> (Vec<Pos>, f64) {
    let n = cfg.targets;
    let near = |c: Pos| {
        cfg.max_separation
            .is_none_or(|max| c.distance_squared(agent) as f64 <= max * max)
    };
    let mut radius = cfg.min_separation;
    let mut targets = Vec::with_capacity(n);
    while radius >= 1.0 {
        let r2 = radius * radius;
        let far = |a: Pos, b: Pos| a.distance_squared(b) as f64 >= r2;
        targets.clear();
        for _ in 0..200 * n {
            let c = free[rng.random_range(0..free.len())];
            if far(c, agent) && near(c) && targets.iter().all(|&t| far(c, t)) {
                targets.push(c);
                if targets.len() == n {
                    return (targets, radius);
                }
            }
        }
        radius *= 0.8;
    }
    let mut pool: Vec<Pos> = free.iter().copied().filter(|&c| c != agent && near(c)).collect();
    pool.shuffle(rng);
    pool.truncate(n);
    (pool, 0.0)
}

/// Random-walk sampling: a 4-neighbour random walk over FREE cells from a start at least
/// `min_separation` from the agent, dropping a target every `walk_drop_every` steps on a cell
/// holding neither the agent nor a target. Targets come out clustered.
fn random_walk(
    grid: &Grid,
    free: &[Pos],
    agent: Pos,
    cfg: &PlacementConfig,
    rng: &mut EpisodeRng,
) -> Vec<Pos> {
    let r2 = cfg.min_separation * cfg.min_separation;
    let far: Vec<Pos> = free
        .iter()
        .copied()
        .filter(|&c| c.distance_squared(agent) as f64 >= r2)
        .collect();
    let mut pos = if far.is_empty() {
        // No cell is far enough: start from the farthest one.
        *free
            .iter()
            .max_by_key(|c| c.distance_squared(agent))
            .unwrap_or(&agent)
    } else {
        far[rng.random_range(0..far.len())]
    };
    let mut targets = Vec::with_capacity(cfg.targets);
    let mut steps = 0usize;
    let limit = 1000 * grid.len();
    while targets.len() < cfg.targets && steps < limit {
        if steps.is_multiple_of(cfg.walk_drop_every) && pos != agent && !targets.contains(&pos) {
            targets.push(pos);
        }
        let mut options = [pos; 4];
        let mut k = 0;
        for a in crate::Action::ALL {
            if let Some(n) = grid.neighbour(pos, a)
                && grid.at(n).is_free()
            {
                options[k] = n;
                k += 1;
            }
        }
        if k > 0 {
            pos = options[rng.random_range(0..k)];
        }
        steps += 1;
    }
    if targets.len() < cfg.targets {
        // The walk was trapped: complete with distinct uniform cells.
        let mut pool: Vec<Pos> = free
            .iter()
            .copied()
            .filter(|&c| c != agent && !targets.contains(&c))
            .collect();
        pool.shuffle(rng);
        targets.extend(pool.into_iter().take(cfg.targets - targets.len()));
    }
    targets
}
