//! Distance maps (SPEC 7, paper Section III-B, Fig. 7): multi-source breadth-first search,
//! 4-neighbour, uniform cost, through traversable cells.
//!
//! The search runs on a copy of the mental map's *BFS template*: the grid with a one-cell
//! ring of blocked cells around it, where every cell holds [`UNREACHABLE`] if it may be
//! walked through and [`BLOCKED`] otherwise. With the ring, a cell's four neighbours are
//! `i - w`, `i + w`, `i - 1`, `i + 1` without bounds checks, and "not yet reached and
//! passable" is one comparison. Recomputing allocates nothing. This module knows grids, not
//! mental maps: [`crate::map_distances`] computes `D_T`, `D_U` and distances from a cell of
//! a [`crate::MentalMap`] with it.

/// Distance of a cell no source can reach.
pub const UNREACHABLE: u32 = u32::MAX;
/// Template value of a cell that cannot be walked through.
pub const BLOCKED: u32 = u32::MAX - 1;

/// Index arithmetic of a `rows x cols` grid padded by one cell on every side.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Padded {
    /// Rows of the unpadded grid.
    pub rows: usize,
    /// Columns of the unpadded grid.
    pub cols: usize,
}

impl Padded {
    /// Width of the padded grid.
    #[inline]
    pub fn width(&self) -> usize {
        self.cols + 2
    }

    /// Number of padded cells.
    #[inline]
    pub fn len(&self) -> usize {
        (self.rows + 2) * (self.cols + 2)
    }

    /// Whether the grid is empty.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.rows == 0 || self.cols == 0
    }

    /// The padded index of unpadded row-major index `i`.
    #[inline]
    pub fn pad(&self, i: usize) -> usize {
        let (r, c) = (i / self.cols, i % self.cols);
        (r + 1) * self.width() + c + 1
    }

    /// A template with every cell blocked.
    pub fn blocked_template(&self) -> Vec<u32> {
        vec![BLOCKED; self.len()]
    }
}

/// A BFS distance map with reusable buffers.
#[derive(Clone, Debug, Default)]
pub struct DistanceMap {
    shape: Padded,
    /// Padded distances: a distance, `UNREACHABLE`, or `BLOCKED`.
    dist: Vec<u32>,
    queue: Vec<u32>,
    sources: usize,
    /// The mental-map versions this map was computed for, to skip identical recomputation
    /// (set by the mental map's distance computations, cleared by every other computation).
    pub(crate) key: Option<(u64, u64, u64)>,
}

impl DistanceMap {
    /// An empty map; buffers grow on first use.
    pub fn new() -> Self {
        Self::default()
    }

    /// BFS over a padded `template` (see the module docs) from every unpadded cell `i`
    /// where `source(i)` holds; sources that are blocked are ignored.
    pub fn compute(&mut self, shape: Padded, template: &[u32], source: impl Fn(usize) -> bool) {
        self.start(shape, template);
        let w = shape.width();
        for r in 0..shape.rows {
            for c in 0..shape.cols {
                if source(r * shape.cols + c) {
                    self.seed((r + 1) * w + c + 1);
                }
            }
        }
        self.search();
    }

    /// Distances from sources that each start with a head start against them: every cell
    /// gets `min over sources (offset + BFS distance)`, for `sources` of (offset, unpadded
    /// cell) pairs (sorted here by offset; blocked ones ignored). With every offset 0 this is
    /// [`DistanceMap::compute`] over the same cells. A level-by-level BFS in which a source
    /// joins the queue when the search reaches its offset.
    pub fn compute_with_offsets(&mut self, shape: Padded, template: &[u32], sources: &mut [(u32, usize)]) {
        self.start(shape, template);
        sources.sort_unstable();
        self.sources = sources.len();
        self.queue.resize(self.dist.len(), 0);
        let w = shape.width();
        let (mut head, mut tail, mut next) = (0usize, 0usize, 0usize);
        loop {
            // Sources whose offset the search has reached join before it expands that level.
            let level = if head < tail {
                self.dist[self.queue[head] as usize]
            } else if next < sources.len() {
                sources[next].0
            } else {
                break;
            };
            while next < sources.len() && sources[next].0 <= level {
                let (offset, i) = sources[next];
                let p = shape.pad(i);
                if self.dist[p] == UNREACHABLE {
                    self.dist[p] = offset;
                    self.queue[tail] = p as u32;
                    tail += 1;
                }
                next += 1;
            }
            if head == tail {
                continue;
            }
            let i = self.queue[head] as usize;
            head += 1;
            let d = self.dist[i] + 1;
            for j in [i - w, i + w, i - 1, i + 1] {
                if self.dist[j] == UNREACHABLE {
                    self.dist[j] = d;
                    self.queue[tail] = j as u32;
                    tail += 1;
                }
            }
        }
        self.queue.truncate(tail);
    }

    /// BFS from the single unpadded cell `start`.
    pub fn compute_from(&mut self, shape: Padded, template: &[u32], start: usize) {
        self.start(shape, template);
        self.seed(shape.pad(start));
        self.search();
    }

    fn start(&mut self, shape: Padded, template: &[u32]) {
        assert_eq!(template.len(), shape.len(), "template must be the padded grid");
        self.shape = shape;
        self.key = None;
        self.dist.clear();
        self.dist.extend_from_slice(template);
        self.queue.clear();
    }

    #[inline]
    fn seed(&mut self, p: usize) {
        if self.dist[p] == UNREACHABLE {
            self.dist[p] = 0;
            self.queue.push(p as u32);
        }
    }

    /// The breadth-first expansion, over a queue sized once to the grid (every cell enters
    /// it at most once) and written by index, so the loop keeps its slices in registers.
    fn search(&mut self) {
        let w = self.shape.width();
        let mut tail = self.queue.len();
        self.sources = tail;
        self.queue.resize(self.dist.len(), 0);
        let dist = &mut self.dist[..];
        let queue = &mut self.queue[..];
        let mut head = 0;
        while head < tail {
            let i = queue[head] as usize;
            head += 1;
            let d = dist[i] + 1;
            for j in [i - w, i + w, i - 1, i + 1] {
                if dist[j] == UNREACHABLE {
                    dist[j] = d;
                    queue[tail] = j as u32;
                    tail += 1;
                }
            }
        }
        self.queue.truncate(tail);
    }

    /// Distance of an unpadded cell, [`UNREACHABLE`] if no source reaches it (blocked cells
    /// included).
    #[inline]
    pub fn get(&self, index: usize) -> u32 {
        match self.dist[self.shape.pad(index)] {
            BLOCKED => UNREACHABLE,
            d => d,
        }
    }

    /// Whether the last computation had any source. A map without sources contributes 0
    /// everywhere to the weighted sum (SPEC 7).
    pub fn has_source(&self) -> bool {
        self.sources > 0
    }

    /// The term this map adds to Eq. 3 at a cell, before weighting: 0 everywhere when there is
    /// no source, the distance otherwise, infinite where unreachable.
    #[inline]
    pub fn term(&self, index: usize) -> f32 {
        if self.sources == 0 {
            0.0
        } else {
            match self.get(index) {
                UNREACHABLE => f32::INFINITY,
                d => d as f32,
            }
        }
    }

    /// Unpadded distances in row-major order ([`UNREACHABLE`] where not reached), without
    /// per-cell index arithmetic.
    pub fn iter(&self) -> impl Iterator<Item = u32> + '_ {
        let w = self.shape.width();
        (0..self.shape.rows).flat_map(move |r| {
            self.dist[(r + 1) * w + 1..(r + 1) * w + 1 + self.shape.cols]
                .iter()
                .map(|&d| if d == BLOCKED { UNREACHABLE } else { d })
        })
    }

    /// [`DistanceMap::term`] for every cell in row-major order.
    pub fn terms(&self) -> impl Iterator<Item = f32> + '_ {
        let none = self.sources == 0;
        self.iter().map(move |d| match (none, d) {
            (true, _) => 0.0,
            (false, UNREACHABLE) => f32::INFINITY,
            (false, d) => d as f32,
        })
    }

    /// Unpadded distances, row-major ([`UNREACHABLE`] where not reached).
    pub fn to_vec(&self) -> Vec<u32> {
        self.iter().collect()
    }
}
