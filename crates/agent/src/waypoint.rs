//! Waypoint actions (SPEC 4, "Waypoint actions"; the alternative to step actions that the
//! paper's Section I names after Li et al.): an action chooses a destination on the mental
//! map, and the agent walks the shortest known path there, one environment step at a time,
//! observing on the way, until it gets there or sees it.
//!
//! A destination is the nearest cell (by BFS through traversable cells, `M_O > 0`) of one
//! kind in one of eight compass sectors around the agent: an unobserved cell (`M_O = 0.5`,
//! to explore that way) or a detected cell (`M_T > 0`, to check it). Sixteen actions,
//! [`Waypoint::ALL`]; one whose sector holds no such cell goes to the nearest cell of its
//! kind anywhere, else to the nearest of the other kind, so that every action moves the
//! agent. Only where the map holds neither (everything observed, no detection standing)
//! does a waypoint take one step, to the least-visited neighbour.

use crate::distance::{DistanceMap, UNREACHABLE};
use crate::mental_map::{MentalMap, UNOBSERVED};
use gridnav_env::{Action, Env, EnvError, Pos};

/// Compass sectors of 45 degrees around the agent, clockwise from north.
pub const SECTORS: usize = 8;

/// Waypoint actions: a sector for each of the two kinds of destination.
pub const WAYPOINT_ACTIONS: usize = 2 * SECTORS;

/// What a waypoint heads for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WaypointKind {
    /// An unobserved cell (`M_O = 0.5`): the walk ends when the cell is seen.
    Unobserved,
    /// A detected cell (`M_T > 0`): the walk ends when the agent enters it.
    Detected,
}

/// One waypoint action: the nearest cell of `kind` in compass sector `sector` (0 north, 1
/// north-east, ..., 7 north-west).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Waypoint {
    /// The kind of cell it heads for.
    pub kind: WaypointKind,
    /// Its compass sector, `0..SECTORS`.
    pub sector: usize,
}

impl Waypoint {
    /// Every waypoint action, by index: the unobserved kind in sectors 0-7, then the detected
    /// kind in sectors 0-7.
    pub const ALL: [Waypoint; WAYPOINT_ACTIONS] = {
        let mut all = [Waypoint {
            kind: WaypointKind::Unobserved,
            sector: 0,
        }; WAYPOINT_ACTIONS];
        let mut i = 0;
        while i < WAYPOINT_ACTIONS {
            all[i] = Waypoint {
                kind: if i < SECTORS {
                    WaypointKind::Unobserved
                } else {
                    WaypointKind::Detected
                },
                sector: i % SECTORS,
            };
            i += 1;
        }
        all
    };

    /// The action of index `i` (`0..WAYPOINT_ACTIONS`), `None` past the end.
    pub fn from_index(i: usize) -> Option<Self> {
        Self::ALL.get(i).copied()
    }

    /// This action's index in [`Waypoint::ALL`].
    pub fn index(self) -> usize {
        self.sector
            + match self.kind {
                WaypointKind::Unobserved => 0,
                WaypointKind::Detected => SECTORS,
            }
    }
}

/// The compass sector of `cell` seen from `agent`: the nearest of the eight directions,
/// clockwise from north (0) to north-west (7).
pub fn sector(agent: Pos, cell: Pos) -> usize {
    let dr = cell.row as f64 - agent.row as f64;
    let dc = cell.col as f64 - agent.col as f64;
    let angle = dc.atan2(-dr); // 0 north, pi/2 east
    let k = (angle / std::f64::consts::FRAC_PI_4).round() as i64;
    k.rem_euclid(SECTORS as i64) as usize
}

/// What one waypoint action did: the summed outcome of the steps it took.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Walk {
    /// Environment steps taken (at least 1 while the episode runs).
    pub steps: usize,
    /// The sum of their rewards.
    pub reward: f64,
    /// The episode reached its goal on the last of them.
    pub terminated: bool,
    /// The episode hit `max_steps` on the last of them.
    pub truncated: bool,
    /// One of them entered the true target.
    pub found_true_target: bool,
    /// The last target they cleared (a false alarm entered on the way or at the end).
    pub cleared: Option<Pos>,
    /// Whether any of them changed the agent's cell.
    pub moved: bool,
    /// The destination walked to, if the map held one.
    pub destination: Option<Pos>,
}

/// The destinations of the current mental map and the buffers of the walk; reusable across
/// steps and episodes (a walk allocates nothing once the buffers have grown).
#[derive(Clone, Debug, Default)]
pub struct Waypoints {
    /// BFS from the agent.
    from_agent: DistanceMap,
    /// BFS from the destination, recomputed at every step of a walk.
    to_destination: DistanceMap,
    /// Per action: the nearest cell of its kind in its sector, `(distance, cell)`.
    nearest: [Option<(u32, usize)>; WAYPOINT_ACTIONS],
    /// The nearest cell of each kind anywhere.
    nearest_of_kind: [Option<(u32, usize)>; 2],
}

impl Waypoints {
    /// Empty buffers; they grow on first use.
    pub fn new() -> Self {
        Self::default()
    }

    /// Finds every action's destination on `map` (one BFS from the agent).
    pub fn update(&mut self, map: &MentalMap) {
        self.nearest = [None; WAYPOINT_ACTIONS];
        self.nearest_of_kind = [None; 2];
        self.from_agent.from_cell(map, map.agent_index());
        let (cols, agent) = (map.cols(), map.agent());
        let (occupancy, detections) = (map.occupancy(), map.detections());
        for (i, d) in self.from_agent.iter().enumerate() {
            if d == UNREACHABLE || d == 0 {
                continue;
            }
            let kind = if detections[i] > 0.0 {
                WaypointKind::Detected
            } else if occupancy[i] == UNOBSERVED {
                WaypointKind::Unobserved
            } else {
                continue;
            };
            let s = sector(agent, Pos::new(i / cols, i % cols));
            let action = Waypoint { kind, sector: s }.index();
            let k = kind as usize;
            for slot in [&mut self.nearest[action], &mut self.nearest_of_kind[k]] {
                if slot.is_none_or(|(best, _)| d < best) {
                    *slot = Some((d, i));
                }
            }
        }
    }

    /// The cell action `w` heads for on the map of the last [`Waypoints::update`]: the
    /// nearest of its kind in its sector, else of its kind anywhere, else of the other kind;
    /// `None` where the map holds neither kind.
    pub fn destination(&self, w: Waypoint) -> Option<(WaypointKind, usize)> {
        let other = match w.kind {
            WaypointKind::Unobserved => WaypointKind::Detected,
            WaypointKind::Detected => WaypointKind::Unobserved,
        };
        self.nearest[w.index()]
            .map(|(_, i)| (w.kind, i))
            .or(self.nearest_of_kind[w.kind as usize].map(|(_, i)| (w.kind, i)))
            .or(self.nearest_of_kind[other as usize].map(|(_, i)| (other, i)))
    }

    /// Takes waypoint action `w` in `env`, whose observations `map` holds: walks the
    /// shortest known path to its destination, re-planned after every step (a cell seen to
    /// be a wall changes it), until the agent enters the destination, a destination of the
    /// unobserved kind is seen, a detected one is no longer detected, or the episode ends.
    /// `map` is updated with every observation on the way.
    pub fn walk(&mut self, env: &mut Env, map: &mut MentalMap, w: Waypoint) -> Result<Walk, EnvError> {
        self.update(map);
        let mut walk = Walk::default();
        let Some((kind, dest)) = self.destination(w) else {
            // Nothing left to head for: one step to the least-visited neighbour.
            let path = map.path();
            let action = map
                .neighbours(map.agent_index())
                .min_by(|a, b| path[a.1].total_cmp(&path[b.1]))
                .map_or(Action::ALL[0], |(a, _)| a);
            self.take(env, map, action, &mut walk)?;
            return Ok(walk);
        };
        let cols = map.cols();
        walk.destination = Some(Pos::new(dest / cols, dest % cols));
        // Every step re-plans on what the map now shows; the cap (one step per cell of the
        // map) only guards against a walk that never arrives. The episode's step limit ends
        // a walk too.
        while !env.is_done() && walk.steps < map.len() {
            let arrived = map.agent_index() == dest
                || match kind {
                    WaypointKind::Unobserved => map.occupancy()[dest] != UNOBSERVED,
                    WaypointKind::Detected => map.detections()[dest] == 0.0,
                };
            if arrived {
                break;
            }
            self.to_destination.from_cell(map, dest);
            let to = &self.to_destination;
            let Some((action, _)) = map
                .neighbours(map.agent_index())
                .filter(|&(_, n)| to.get(n) != UNREACHABLE)
                .min_by_key(|&(_, n)| to.get(n))
            else {
                break;
            };
            if self.take(env, map, action, &mut walk)? {
                break;
            }
        }
        Ok(walk)
    }

    /// One environment step into `walk`; whether the episode ended.
    fn take(
        &mut self,
        env: &mut Env,
        map: &mut MentalMap,
        action: Action,
        walk: &mut Walk,
    ) -> Result<bool, EnvError> {
        let step = env.step(action)?;
        walk.steps += 1;
        walk.reward += step.reward;
        walk.terminated = step.terminated;
        walk.truncated = step.truncated;
        walk.found_true_target |= step.info.found_true_target;
        walk.cleared = step.info.cleared.or(walk.cleared);
        walk.moved |= step.info.moved;
        map.update(step.observation);
        Ok(step.terminated || step.truncated)
    }
}
