//! Oracle lower bounds (SPEC 10): what an agent that knew the true map would need.
//! `detection`: the shortest path from the start to the true target. `sweep` (`clear-all`):
//! the shortest route from the start through every target, exact by Held-Karp over true
//! BFS distances.

use gridnav_env::{Action, Goal, Grid, Pos, World};

/// Largest number of targets Held-Karp is run for (`2^n n^2` work).
pub const MAX_HELD_KARP_TARGETS: usize = 16;

/// Why no oracle exists for a world.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum OracleError {
    /// A target cannot be reached from the start.
    #[error("target {0} cannot be reached from the start")]
    Unreachable(Pos),
    /// The goal is to find the true target but the world has none.
    #[error("the world has no true target")]
    NoTrueTarget,
    /// Too many targets for the exact route.
    #[error("{0} targets: the exact route is computed for at most {MAX_HELD_KARP_TARGETS}")]
    TooManyTargets(usize),
}

/// BFS distances over the true map from `start` (`u32::MAX` where unreachable).
pub fn true_distances(grid: &Grid, start: Pos) -> Vec<u32> {
    true_distances_from(grid, &[start])
}

/// BFS distances over the true map from the nearest of `sources` (`u32::MAX` where
/// unreachable; sources on walls are ignored).
pub fn true_distances_from(grid: &Grid, sources: &[Pos]) -> Vec<u32> {
    let mut dist = vec![u32::MAX; grid.len()];
    let mut queue = std::collections::VecDeque::new();
    for &p in sources {
        let i = grid.index(p);
        if dist[i] == u32::MAX && grid.cells()[i].is_free() {
            dist[i] = 0;
            queue.push_back(i);
        }
    }
    while let Some(i) = queue.pop_front() {
        for n in grid.neighbour_indices(i).into_iter().flatten() {
            if dist[n] == u32::MAX && grid.cells()[n].is_free() {
                dist[n] = dist[i] + 1;
                queue.push_back(n);
            }
        }
    }
    dist
}

/// A shortest path on the true map from `from` to `to`, both ends included; ties between
/// equally short paths go to the first move in action order.
pub fn shortest_path(grid: &Grid, from: Pos, to: Pos) -> Option<Vec<Pos>> {
    let dist = true_distances(grid, to);
    if dist[grid.index(from)] == u32::MAX {
        return None;
    }
    let mut path = vec![from];
    let mut p = from;
    while p != to {
        let d = dist[grid.index(p)];
        let next = Action::ALL
            .into_iter()
            .filter_map(|a| grid.neighbour(p, a))
            .find(|&n| dist[grid.index(n)] + 1 == d)?;
        path.push(next);
        p = next;
    }
    Some(path)
}

/// The order in which to visit the targets, and its length, for the shortest route from
/// `start` through all `targets` (an open path: no return), by Held-Karp dynamic programming.
pub fn held_karp(grid: &Grid, start: Pos, targets: &[Pos]) -> Result<(Vec<usize>, usize), OracleError> {
    let n = targets.len();
    if n > MAX_HELD_KARP_TARGETS {
        return Err(OracleError::TooManyTargets(n));
    }
    if n == 0 {
        return Ok((Vec::new(), 0));
    }
    // d[i][j]: node 0 is the start, node k + 1 is target k.
    let nodes: Vec<Pos> = std::iter::once(start).chain(targets.iter().copied()).collect();
    let mut d = vec![vec![0u32; n + 1]; n + 1];
    for (i, &p) in nodes.iter().enumerate() {
        let dist = true_distances(grid, p);
        for (j, &q) in nodes.iter().enumerate() {
            let v = dist[grid.index(q)];
            if v == u32::MAX {
                return Err(OracleError::Unreachable(if i == 0 { q } else { p }));
            }
            d[i][j] = v;
        }
    }
    let full = 1usize << n;
    const INF: u32 = u32::MAX;
    // best[mask][k]: shortest route from the start visiting `mask`, ending at target k.
    let mut best = vec![INF; full * n];
    let mut parent = vec![u8::MAX; full * n];
    for k in 0..n {
        best[(1 << k) * n + k] = d[0][k + 1];
    }
    for mask in 1..full {
        for k in 0..n {
            let cur = best[mask * n + k];
            if cur == INF || mask & (1 << k) == 0 {
                continue;
            }
            for j in 0..n {
                if mask & (1 << j) != 0 {
                    continue;
                }
                let next = mask | (1 << j);
                let v = cur + d[k + 1][j + 1];
                if v < best[next * n + j] {
                    best[next * n + j] = v;
                    parent[next * n + j] = k as u8;
                }
            }
        }
    }
    let last_mask = full - 1;
    let (mut k, length) = (0..n)
        .map(|k| (k, best[last_mask * n + k]))
        .min_by_key(|&(_, v)| v)
        .expect("n > 0");
    let mut order = Vec::with_capacity(n);
    let mut mask = last_mask;
    loop {
        order.push(k);
        let p = parent[mask * n + k];
        mask &= !(1 << k);
        if p == u8::MAX {
            break;
        }
        k = p as usize;
    }
    order.reverse();
    Ok((order, length as usize))
}

/// The oracle's route for a world and goal: the waypoints in order (targets to visit).
fn waypoints(world: &World, goal: Goal) -> Result<Vec<Pos>, OracleError> {
    match goal {
        Goal::FindTrueTarget => Ok(vec![world.true_target().ok_or(OracleError::NoTrueTarget)?]),
        Goal::ClearAll => {
            let targets: Vec<Pos> = world.targets.iter().map(|t| t.pos).collect();
            let (order, _) = held_karp(&world.grid, world.agent, &targets)?;
            Ok(order.into_iter().map(|k| targets[k]).collect())
        }
    }
}

/// The oracle's lower bound on the number of steps of an episode.
pub fn oracle_steps(world: &World, goal: Goal) -> Result<usize, OracleError> {
    match goal {
        Goal::FindTrueTarget => {
            let t = world.true_target().ok_or(OracleError::NoTrueTarget)?;
            let d = true_distances(&world.grid, world.agent)[world.grid.index(t)];
            if d == u32::MAX {
                Err(OracleError::Unreachable(t))
            } else {
                Ok(d as usize)
            }
        }
        Goal::ClearAll => {
            let targets: Vec<Pos> = world.targets.iter().map(|t| t.pos).collect();
            held_karp(&world.grid, world.agent, &targets).map(|(_, len)| len)
        }
    }
}

/// The oracle's full cell path, start included: shortest paths between consecutive
/// waypoints of its route. Its length minus one equals [`oracle_steps`].
pub fn oracle_path(world: &World, goal: Goal) -> Result<Vec<Pos>, OracleError> {
    let mut path = vec![world.agent];
    for w in waypoints(world, goal)? {
        let from = *path.last().expect("non-empty");
        let leg = shortest_path(&world.grid, from, w).ok_or(OracleError::Unreachable(w))?;
        path.extend_from_slice(&leg[1..]);
    }
    Ok(path)
}

/// Converts a cell path into the actions that walk it.
pub fn path_actions(path: &[Pos]) -> Vec<Action> {
    path.windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            match (b.row as isize - a.row as isize, b.col as isize - a.col as isize) {
                (-1, 0) => Action::Up,
                (1, 0) => Action::Down,
                (0, -1) => Action::Left,
                _ => Action::Right,
            }
        })
        .collect()
}
