//! The world as text: what `cargo xtask map` prints and the Python environment's
//! `render_mode="ansi"` returns. Two panels side by side: the true map with the agent and the
//! targets, and the same cells where the agent sees them now (blank elsewhere).

use gridnav_env::{Env, Pos};

/// What the symbols of [`text_scene`] mean.
pub const LEGEND: &str = "legend: # wall  . free  m meadow  f forest  A agent  T true target  x target; right: what the agent sees";

/// One line on the episode of seed `seed` (`cargo xtask map`): scenario, size, free cells, the
/// agent, the targets and the true one. `None` before the first reset.
pub fn moment_line(env: &Env, seed: u64) -> Option<String> {
    let world = env.world()?;
    let grid = &world.grid;
    Some(format!(
        "scenario {} seed {seed}: {}x{}, {} free cells, agent {}, {} targets{}",
        env.scenario().name,
        grid.rows(),
        grid.cols(),
        grid.free_count(),
        env.agent(),
        world.targets.len(),
        world
            .true_target()
            .map(|t| format!(", true target {t}"))
            .unwrap_or_default()
    ))
}

/// One line per row: the true map (`A` the agent, `T` the true target, `x` the other targets,
/// the terrain's symbol elsewhere), two spaces, then the same row with the cells out of
/// sight blank. `None` before the first reset.
pub fn text_scene(env: &Env) -> Option<String> {
    let world = env.world()?;
    let grid = &world.grid;
    let fov = env.field_of_view();
    let mut out = String::with_capacity(grid.rows() * (2 * grid.cols() + 3));
    for r in 0..grid.rows() {
        let mut right = String::with_capacity(grid.cols());
        for c in 0..grid.cols() {
            let p = Pos::new(r, c);
            let ch = if p == env.agent() {
                'A'
            } else if let Some(t) = world.targets.iter().find(|t| t.pos == p) {
                if t.is_true { 'T' } else { 'x' }
            } else {
                grid.at(p).symbol()
            };
            out.push(ch);
            right.push(if fov.is_visible(grid.index(p)) { ch } else { ' ' });
        }
        out.push_str("  ");
        out.push_str(&right);
        out.push('\n');
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use gridnav_env::Scenario;

    /// Every row holds both panels; the agent is drawn once on each side (it sees its own
    /// cell), and nothing is drawn before an episode.
    #[test]
    fn the_scene_has_both_panels_and_one_agent() {
        let mut env = Env::new(Scenario::detection()).unwrap();
        assert!(text_scene(&env).is_none());
        env.reset(7).unwrap();
        let text = text_scene(&env).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), env.scenario().rows);
        assert!(
            lines
                .iter()
                .all(|l| l.chars().count() == 2 * env.scenario().cols + 2)
        );
        assert_eq!(text.matches('A').count(), 2);
    }
}
