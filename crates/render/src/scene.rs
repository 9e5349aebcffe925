//! The scene of one step (paper Figs. 1-2): the true map with every target, what the agent
//! sees now, and the six binary observation layers of [`Layer::ALL`].

use crate::RenderError;
use crate::draw::{self, Panel, Result};
use gridnav_env::{Env, Layer, Pos};
use plotters::coord::Shift;
use plotters::prelude::*;

/// An 8-bit RGB picture, row-major, `height x width x 3`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RgbImage {
    /// Pixels per row.
    pub width: u32,
    /// Rows of pixels.
    pub height: u32,
    /// `height * width * 3` bytes, red, green, blue.
    pub pixels: Vec<u8>,
}

/// The geometry of a scene: cell sizes of the large and small panels, and the margins.
struct Layout {
    big: i32,
    small: i32,
    margin: i32,
    top: i32,
    rows: usize,
    cols: usize,
}

impl Layout {
    fn new(rows: usize, cols: usize) -> Self {
        let big = (384 / cols.max(rows)).max(2) as i32;
        Self {
            big,
            small: (big / 2).max(1),
            margin: 30,
            top: 50,
            rows,
            cols,
        }
    }

    fn size(&self) -> (u32, u32) {
        let (big_w, big_h) = (self.big * self.cols as i32, self.big * self.rows as i32);
        let (small_w, small_h) = (self.small * self.cols as i32, self.small * self.rows as i32);
        let width = self.margin + 2 * (big_w + self.margin) + 3 * (small_w + 12) + self.margin;
        let height = self.top + big_h.max(2 * small_h + 30) + self.margin;
        (width as u32, height as u32)
    }
}

/// `(width, height)` in pixels of the scene of a `rows x cols` grid.
pub fn scene_size(rows: usize, cols: usize) -> (u32, u32) {
    Layout::new(rows, cols).size()
}

/// Draws the scene of `env`'s current step onto `area` (which should be
/// [`scene_size`] large); `seed` is the episode seed named in the title.
pub fn draw_scene<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, env: &Env, seed: u64) -> Result<()> {
    let world = env.world().ok_or(RenderError::NoEpisode)?;
    let grid = &world.grid;
    let obs = env.observation();
    let layout = Layout::new(grid.rows(), grid.cols());
    let Layout {
        big,
        small,
        margin,
        top,
        rows,
        cols,
    } = layout;
    draw::init_fonts();
    area.fill(&WHITE).map_err(draw::de)?;
    draw::label(
        area,
        &format!(
            "scenario {} · seed {} · step {} · agent {} · {} targets{}",
            env.scenario().name,
            seed,
            env.steps(),
            env.agent(),
            world.targets.len(),
            if world.true_target().is_some() {
                " (orange: true target)"
            } else {
                ""
            }
        ),
        (margin, 8),
        16,
        Pos::new(0, 0),
    )?;
    let truth = Panel {
        x: margin,
        y: top,
        cell: big,
        rows,
        cols,
    };
    truth.cells(area, |i| draw::cell_colour(grid.cells()[i]))?;
    truth.title(area, "True map", 15)?;
    let seen = Panel {
        x: margin + truth.width() + margin,
        ..truth
    };
    seen.cells(area, |i| {
        obs.cell(i).map(draw::cell_colour).unwrap_or(draw::UNSEEN)
    })?;
    seen.title(area, "Observation", 15)?;
    for (t, state) in world.targets.iter().zip(env.targets()) {
        if state.cleared {
            continue;
        }
        let colour = if t.is_true {
            draw::TRUE_TARGET
        } else {
            draw::TARGET
        };
        truth.target(area, t.pos, colour)?;
    }
    for &p in obs.detections() {
        seen.target(area, p, draw::TARGET)?;
    }
    truth.agent(area, env.agent())?;
    seen.agent(area, env.agent())?;
    let x0 = seen.x + seen.width() + margin;
    let small_w = small * cols as i32;
    let small_h = small * rows as i32;
    for (k, layer) in Layer::ALL.into_iter().enumerate() {
        let panel = Panel {
            x: x0 + (k % 3) as i32 * (small_w + 12),
            y: top + (k / 3) as i32 * (small_h + 30),
            cell: small,
            rows,
            cols,
        };
        panel.cells(area, |i| if obs.layer_value(layer, i) { WHITE } else { BLACK })?;
        panel.title(area, layer.name(), 13)?;
    }
    area.present().map_err(draw::de)
}

/// [`draw_scene`] into the PNG `file` (what `cargo xtask render` writes), written whole or
/// not at all.
pub fn save_scene(file: &std::path::Path, env: &Env, seed: u64) -> Result<()> {
    let size = scene_size(env.scenario().rows, env.scenario().cols);
    gridnav_files::write_via_temp(file, |tmp| {
        let area = BitMapBackend::new(tmp, size).into_drawing_area();
        draw_scene(&area, env, seed)?;
        area.present().map_err(draw::de)
    })
}

/// The scene of `env`'s current step as RGB pixels (the picture of [`save_scene`], and what
/// `GridNavEnv.render()` returns).
pub fn scene_rgb(env: &Env, seed: u64) -> Result<RgbImage> {
    let world = env.world().ok_or(RenderError::NoEpisode)?;
    let (width, height) = scene_size(world.grid.rows(), world.grid.cols());
    let mut pixels = vec![0u8; 3 * width as usize * height as usize];
    {
        let area = BitMapBackend::with_buffer(&mut pixels, (width, height)).into_drawing_area();
        draw_scene(&area, env, seed)?;
    }
    Ok(RgbImage {
        width,
        height,
        pixels,
    })
}
