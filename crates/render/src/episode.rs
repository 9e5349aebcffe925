//! Pictures of one episode: its path over the true map (paper Fig. 8) and an animation of
//! the agent's mental map as the episode runs (Figs. 4-7, and the NN policy's prediction and
//! value map of Figs. 12 and 15 where the policy shows them).

use crate::draw::{self, Panel, Result};
use gridnav_env::{Env, Pos};
use gridnav_files as files;
use gridnav_policies::{EpisodeRecord, MentalMap, Policy, Runner, UNOBSERVED};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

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

/// Draws Fig. 8 into the PNG `file` (written whole or not at all): the path over the true map
/// of `env`'s episode, the start, the targets (the true one in its own colour) numbered in the
/// order they were cleared.
pub fn path_picture(file: &Path, env: &Env, view: &PathView<'_>) -> Result<()> {
    files::write_via_temp(file, |tmp| draw_path_picture(tmp, env, view))
}

fn draw_path_picture(file: &Path, env: &Env, view: &PathView<'_>) -> Result<()> {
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
/// out of sight dimmed) beside four layer panels. The GIF is encoded into a temporary file
/// beside its destination and moved there by [`Animation::finish`]; dropped unfinished, it
/// leaves nothing behind.
pub struct Animation {
    area: Option<DrawingArea<BitMapBackend<'static>, plotters::coord::Shift>>,
    big: Panel,
    small: [Panel; 4],
    path: Vec<Pos>,
    tmp: PathBuf,
    file: PathBuf,
}

impl Animation {
    /// An animation of a `rows x cols` world for the GIF `file` (80 ms a frame).
    pub fn new(file: &Path, rows: usize, cols: usize) -> Result<Self> {
        draw::init_fonts();
        files::ensure_parent(file)?;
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
        let tmp = files::temp_path(file);
        let area = BitMapBackend::gif(&tmp, (width, height), 80)
            .map_err(draw::de)?
            .into_drawing_area();
        Ok(Self {
            area: Some(area),
            big,
            small,
            path: Vec::new(),
            tmp,
            file: file.to_path_buf(),
        })
    }

    /// Ends the GIF and moves it into place.
    pub fn finish(mut self) -> Result<()> {
        // Dropping the backend writes the GIF's trailer.
        drop(self.area.take());
        Ok(files::commit(&self.tmp, &self.file)?)
    }

    /// Records the agent's position of this step in the path drawn (call every step, framed
    /// or not).
    pub fn visit(&mut self, p: Pos) {
        self.path.push(p);
    }

    /// Draws one frame: `title` on top, `env`'s true map with the path so far, the targets
    /// not cleared yet and the agent, and the four `layers`.
    pub fn frame(&mut self, env: &Env, title: &str, layers: &[Layer<'_>; 4]) -> Result<()> {
        let area = self.area.as_ref().expect("the area lives until finish");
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

impl Drop for Animation {
    /// An unfinished animation removes its temporary file.
    fn drop(&mut self) {
        if self.area.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// The four panels of a frame of the mental map: `M_O`, `M_P`, `M_T`, `M_R`, where a policy
/// shows layers of its own ([`Policy::inspect`]: the NN policy's prediction and value map,
/// Figs. 12 and 15) the first two of them in place of `M_T` and `M_R`.
pub fn mental_map_layers<'a>(map: &'a MentalMap, policy: &'a dyn Policy) -> [Layer<'a>; 4] {
    let viridis = |sqrt| Shading::Viridis { floor: 1.0, sqrt };
    let mut layers = [
        Layer {
            title: "M_O occupancy",
            values: map.occupancy(),
            shading: Shading::Occupancy {
                unobserved: UNOBSERVED,
            },
        },
        Layer {
            title: "M_P path history",
            values: map.path(),
            shading: viridis(true),
        },
        Layer {
            title: "M_T target history",
            values: map.detections(),
            shading: viridis(false),
        },
        Layer {
            title: "M_R time since seen",
            values: map.recency(),
            shading: Shading::Grey,
        },
    ];
    let own = policy.inspect().into_iter().filter(|(_, v)| v.len() == map.len());
    for (slot, (title, values)) in layers[2..].iter_mut().zip(own) {
        *slot = Layer {
            title,
            values,
            shading: Shading::Viridis {
                floor: 1e-12,
                sqrt: false,
            },
        };
    }
    layers
}

/// Which steps of an episode [`animate_episode`] draws, and how it titles them.
#[derive(Clone, Copy, Debug)]
pub struct FrameSchedule<'a> {
    /// The policy's name, in each frame's title.
    pub policy: &'a str,
    /// The episode's length (known from an earlier run of it), in each title.
    pub steps: usize,
    /// One frame every this many steps, and the last; 0: as many as keep the GIF to 200
    /// frames.
    pub every: usize,
}

/// Runs `policy`'s episode `seed` on `runner`, drawing its mental map (Figs. 4-7,
/// `mental_map_layers`) into the GIF `file` as it goes; the GIF is written whole or not at
/// all. Returns the episode's record.
pub fn animate_episode(
    runner: &mut Runner,
    policy: &mut dyn Policy,
    seed: u64,
    schedule: FrameSchedule<'_>,
    file: &Path,
) -> Result<EpisodeRecord> {
    let every = match schedule.every {
        0 => schedule.steps.div_ceil(200).max(1),
        n => n,
    };
    let (rows, cols) = (runner.scenario().rows, runner.scenario().cols);
    let mut animation = Animation::new(file, rows, cols)?;
    let mut step = 0usize;
    let mut failure = None;
    let mut observe = |env: &Env, map: &MentalMap, policy: &dyn Policy| {
        animation.visit(env.agent());
        let title = format!("{} · step {step} of {}", schedule.policy, schedule.steps);
        if failure.is_none()
            && (step.is_multiple_of(every) || env.is_done())
            && let Err(e) = animation.frame(env, &title, &mental_map_layers(map, policy))
        {
            failure = Some(e);
        }
        step += 1;
    };
    let record = runner.run_observed(policy, seed, &mut observe)?;
    if let Some(e) = failure {
        return Err(e);
    }
    animation.finish()?;
    Ok(record)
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
            animation.finish().unwrap();
        }
        assert_eq!(&std::fs::read(&gif).unwrap()[..3], b"GIF");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// An animation dropped unfinished leaves no file; an animated episode is the same
    /// episode as a plain run, written as one GIF and nothing else.
    #[test]
    fn animations_are_written_whole_or_not_at_all() {
        let dir = std::env::temp_dir().join(format!("gridnav-animate-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        drop(Animation::new(&dir.join("dropped.gif"), 8, 8).unwrap());
        assert_eq!(
            std::fs::read_dir(&dir).unwrap().count(),
            0,
            "a dropped animation left a file"
        );
        let mut runner = Runner::new(Scenario::detection()).unwrap();
        let mut policy = gridnav_policies::Weighted::new(1.0);
        let plain = runner.run(&mut policy, 2).unwrap();
        let gif = dir.join("episode.gif");
        let schedule = FrameSchedule {
            policy: "weighted:1",
            steps: plain.steps,
            every: 60,
        };
        let animated = animate_episode(&mut runner, &mut policy, 2, schedule, &gif).unwrap();
        assert_eq!(animated.path, plain.path);
        assert_eq!(&std::fs::read(&gif).unwrap()[..3], b"GIF");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
