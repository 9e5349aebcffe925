//! Pictures of one episode: its path over the true map (paper Fig. 8) and an animation of
//! the agent's mental map as the episode runs (Figs. 4-7, and the NN policy's prediction and
//! value map of Figs. 12 and 15 where the policy shows them).

use crate::draw::{self, Panel, Result};
use gridnav_env::{Env, Pos};
use plotters::prelude::*;
use std::path::Path;

/// What [`path_picture`] says of the episode besides the map.
#[derive(Clone, Copy, Debug)]
pub struct PathView<'a> {
    /// The policy's name.
    pub policy: &'a str,
    /// The episode's seed.
    pub seed: u64,
    /// Steps taken.
    pub steps: usize,
    /// Whether the episode ran out of steps.
    pub truncated: bool,
    /// The oracle's steps on the same map.
    pub oracle_steps: usize,
    /// Every position, the start first.
    pub path: &'a [Pos],
    /// The targets cleared, in order.
    pub cleared: &'a [Pos],
}

/// Draws Fig. 8 into the PNG `file`: the path over the true map of `env`'s episode, the start,
/// the targets (the true one in its own colour) numbered in the order they were cleared.
pub fn path_picture(file: &Path, env: &Env, view: &PathView<'_>) -> Result<()> {
    draw::init_fonts();
    let world = env.world().ok_or(crate::RenderError::NoEpisode)?;
    let g = &world.grid;
    let cell = (640 / g.cols().max(g.rows())).max(3) as i32;
    let panel = Panel {
        x: 20,
        y: 50,
        cell,
        rows: g.rows(),
        cols: g.cols(),
    };
    let (w, h) = (panel.width() + 60, panel.height() + 80);
    let area = BitMapBackend::new(file, (w as u32, h as u32)).into_drawing_area();
    area.fill(&WHITE).map_err(draw::de)?;
    let title = format!(
        "{} · {} seed {} · {} steps{} · oracle {}",
        view.policy,
        env.scenario().name,
        view.seed,
        view.steps,
        if view.truncated { " (truncated)" } else { "" },
        view.oracle_steps
    );
    draw::label(&area, &title, (20, 14), 18, Pos::new(0, 0))?;
    panel.cells(&area, |i| draw::cell_colour(g.cells()[i]))?;
    panel.path(&area, view.path, draw::PATH)?;
    for t in &world.targets {
        let colour = if t.is_true {
            draw::TRUE_TARGET
        } else {
            draw::TARGET
        };
        panel.target(&area, t.pos, colour)?;
    }
    for (k, p) in view.cleared.iter().enumerate() {
        let (x, y) = panel.centre(*p);
        draw::label(
            &area,
            &format!("{}", k + 1),
            (x + cell, y - cell),
            13,
            Pos::new(2, 0),
        )?;
    }
    if let Some(&start) = view.path.first() {
        panel.agent(&area, start)?;
    }
    area.present().map_err(draw::de)?;
    Ok(())
}

/// How a layer's values become colours.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shading {
    /// Grey from black (0) to white (1); cells holding `unobserved` in the unseen grey.
    Occupancy {
        /// The value of a cell not observed yet.
        unobserved: f32,
    },
    /// Grey from black (0) to white (1).
    Grey,
    /// Viridis over the values divided by the layer's largest (at least `floor`), with a
    /// square root first where `sqrt` (for counts, whose few large values would hide the rest).
    Viridis {
        /// The smallest divisor (for an all-zero layer).
        floor: f32,
        /// Whether to take the square root of the scaled values.
        sqrt: bool,
    },
}

/// One small panel of an animation frame: a title and one value per cell, row-major.
#[derive(Clone, Copy, Debug)]
pub struct Layer<'a> {
    /// The panel's title (e.g. `M_P path history`).
    pub title: &'a str,
    /// `rows x cols` values.
    pub values: &'a [f32],
    /// Their colours.
    pub shading: Shading,
}

impl Layer<'_> {
    /// The colour of cell `i`.
    fn colour(&self, top: f32, i: usize) -> RGBColor {
        let v = self.values[i];
        match self.shading {
            Shading::Occupancy { unobserved } if v == unobserved => draw::UNSEEN,
            Shading::Occupancy { .. } | Shading::Grey => draw::grey(v),
            Shading::Viridis { sqrt: true, .. } => draw::viridis((v.max(0.0) / top).sqrt()),
            Shading::Viridis { sqrt: false, .. } => draw::viridis(v / top),
        }
    }

    /// The divisor of a viridis layer: its largest value, at least the floor.
    fn top(&self) -> f32 {
        match self.shading {
            Shading::Viridis { floor, .. } => self.values.iter().copied().fold(floor, f32::max),
            _ => 1.0,
        }
    }
}

/// An animated GIF of an episode, frame by frame: the true map with the path so far (cells
/// out of sight dimmed) beside four layer panels.
pub struct Animation<'a> {
    area: DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>,
    big: Panel,
    small: [Panel; 4],
    path: Vec<Pos>,
}

impl<'a> Animation<'a> {
    /// An animation of a `rows x cols` world encoding into `file` (GIF, 80 ms a frame).
    pub fn new(file: &'a Path, rows: usize, cols: usize) -> Result<Self> {
        draw::init_fonts();
        let big_cell = (320 / cols.max(rows)).max(2) as i32;
        let small_cell = (big_cell / 2).max(1);
        let big = Panel {
            x: 16,
            y: 44,
            cell: big_cell,
            rows,
            cols,
        };
        let (sw, sh) = (small_cell * cols as i32, small_cell * rows as i32);
        let x0 = big.x + big.width() + 24;
        let small = [0, 1, 2, 3].map(|k| Panel {
            x: x0 + (k % 2) * (sw + 14),
            y: big.y + (k / 2) * (sh + 26),
            cell: small_cell,
            rows,
            cols,
        });
        let width = (x0 + 2 * (sw + 14) + 8) as u32;
        let height = (big.y + big.height().max(2 * sh + 26) + 16) as u32;
        let area = BitMapBackend::gif(file, (width, height), 80)
            .map_err(draw::de)?
            .into_drawing_area();
        Ok(Self {
            area,
            big,
            small,
            path: Vec::new(),
        })
    }

    /// Records the agent's position of this step in the path drawn (call every step, framed
    /// or not).
    pub fn visit(&mut self, p: Pos) {
        self.path.push(p);
    }

    /// Draws one frame: `title` on top, `env`'s true map with the path so far, the targets
    /// not cleared yet and the agent, and the four `layers`.
    pub fn frame(&mut self, env: &Env, title: &str, layers: &[Layer<'_>; 4]) -> Result<()> {
        let area = &self.area;
        area.fill(&WHITE).map_err(draw::de)?;
        let world = env.world().ok_or(crate::RenderError::NoEpisode)?;
        let g = &world.grid;
        draw::label(area, title, (16, 10), 16, Pos::new(0, 0))?;
        let fov = env.field_of_view();
        let big = self.big;
        big.cells(area, |i| {
            let c = draw::cell_colour(g.cells()[i]);
            if fov.is_visible(i) { c } else { draw::dim(c) }
        })?;
        big.title(area, "True map (dim: out of sight now)", 12)?;
        big.path(area, &self.path, draw::PATH)?;
        for t in env.targets().iter().filter(|t| !t.cleared) {
            let colour = if t.is_true {
                draw::TRUE_TARGET
            } else {
                draw::TARGET
            };
            big.target(area, t.pos, colour)?;
        }
        big.agent(area, env.agent())?;
        for (panel, layer) in self.small.iter().zip(layers) {
            let top = layer.top();
            panel.cells(area, |i| layer.colour(top, i))?;
            panel.title(area, layer.title, 12)?;
        }
        area.present().map_err(draw::de)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gridnav_env::{Action, Scenario};

    /// Both pictures are written as the files they claim to be, and a frame of a world with no
    /// episode is an error, not a panic.
    #[test]
    fn an_episode_is_drawn_as_png_and_gif() {
        let dir = std::env::temp_dir().join(format!("gridnav-episode-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut env = Env::new(Scenario::sweep()).unwrap();
        let (rows, cols) = (env.scenario().rows, env.scenario().cols);
        let gif = dir.join("a.gif");
        let zeros = vec![0.0f32; rows * cols];
        let layers = [0, 1, 2, 3].map(|_| Layer {
            title: "layer",
            values: &zeros,
            shading: Shading::Viridis {
                floor: 1.0,
                sqrt: true,
            },
        });
        {
            let mut animation = Animation::new(&gif, rows, cols).unwrap();
            assert!(matches!(
                animation.frame(&env, "none", &layers),
                Err(crate::RenderError::NoEpisode)
            ));
            env.reset(1).unwrap();
            let mut path = vec![env.agent()];
            for _ in 0..3 {
                env.step(Action::ALL[0]).unwrap();
                path.push(env.agent());
                animation.visit(env.agent());
                animation.frame(&env, "step", &layers).unwrap();
            }
            let png = dir.join("a.png");
            let view = PathView {
                policy: "test",
                seed: 1,
                steps: 3,
                truncated: false,
                oracle_steps: 10,
                path: &path,
                cleared: &[],
            };
            path_picture(&png, &env, &view).unwrap();
            assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
        }
        assert_eq!(&std::fs::read(&gif).unwrap()[..3], b"GIF");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
