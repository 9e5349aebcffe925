//! Hand-drawn worlds for the agent-side tests: a drawing of rows of symbols becomes a
//! [`World`] on a 16 x 16 map, and an environment started on it.

use gridnav_env::{Cell, Env, Grid, Pos, Scenario, Target, World};

/// A 16x16 world from a drawing of up to 16 rows (padded with walls): `#` wall, `.` free,
/// `m` meadow, `f` forest, `A` the agent, `x` a target, `T` the true target.
pub fn world(drawing: &[&str]) -> World {
    let mut grid = Grid::filled(16, 16, Cell::Wall);
    let mut agent = None;
    let mut targets = Vec::new();
    for (r, row) in drawing.iter().enumerate() {
        for (c, ch) in row.chars().enumerate() {
            let p = Pos::new(r, c);
            let cell = match ch {
                'A' => {
                    agent = Some(p);
                    Cell::Free
                }
                'x' | 'T' => {
                    targets.push(Target {
                        pos: p,
                        is_true: ch == 'T',
                    });
                    Cell::Free
                }
                other => Cell::from_symbol(other).expect("known symbol"),
            };
            grid.set(p, cell);
        }
    }
    World {
        grid,
        agent: agent.expect("the drawing has an agent"),
        targets,
        separation: None,
    }
}

/// A 16x16 sweep scenario (no terrain, every visible target detected, clear all).
pub fn sweep16() -> Scenario {
    let mut s = Scenario::sweep();
    s.rows = 16;
    s.cols = 16;
    s
}

/// An environment started on a hand-drawn world.
pub fn env_on(drawing: &[&str]) -> Env {
    let mut env = Env::new(sweep16()).unwrap();
    env.reset_world(world(drawing), 0).unwrap();
    env
}
