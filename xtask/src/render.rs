//! `cargo xtask render`: a picture like the paper's Figs. 1-2 — the true map, the agent's
//! observation, and the six binary observation layers.

use crate::draw::{self, Panel};
use crate::util;
use anyhow::Result;
use gridnav_env::{Env, Layer, Pos};
use plotters::prelude::*;
use std::path::PathBuf;

/// Arguments of `render`.
#[derive(clap::Args)]
pub struct Args {
    /// Built-in scenario (`detection`, `sweep`) or a .toml/.json scenario file.
    #[arg(long, default_value = "detection")]
    scenario: String,
    /// Episode seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Put the agent on this FREE cell, `ROW,COL`.
    #[arg(long, value_parser = util::parse_pos)]
    agent: Option<Pos>,
    /// Output PNG.
    #[arg(long, default_value = "results/render/map.png")]
    out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    util::require_extension(&args.out, &["png"])?;
    let scenario = util::scenario(&args.scenario)?;
    let mut env = Env::new(scenario)?;
    env.reset_with_agent(args.seed, args.agent)?;
    draw::init_fonts();
    let world = env.world().expect("reset succeeded");
    let grid = &world.grid;
    let obs = env.observation();
    let (rows, cols) = (grid.rows(), grid.cols());
    let big = (384 / cols.max(rows)).max(2) as i32;
    let small = (big / 2).max(1);
    let margin = 30;
    let top = 50;
    let big_w = big * cols as i32;
    let big_h = big * rows as i32;
    let small_w = small * cols as i32;
    let small_h = small * rows as i32;
    let width = margin + 2 * (big_w + margin) + 3 * (small_w + 12) + margin;
    let height = top + (big_h).max(2 * small_h + 30) + margin;
    util::with_atomic_path(&args.out, |tmp| {
        let area = BitMapBackend::new(tmp, (width as u32, height as u32)).into_drawing_area();
        area.fill(&WHITE).map_err(draw::de)?;
        draw::label(
            &area,
            &format!(
                "scenario {} · seed {} · agent {} · {} targets{}",
                env.scenario().name,
                args.seed,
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
        truth.cells(&area, |i| draw::cell_colour(grid.cells()[i]))?;
        truth.title(&area, "True map", 15)?;
        let seen = Panel {
            x: margin + big_w + margin,
            ..truth
        };
        seen.cells(&area, |i| {
            obs.cell(i).map(draw::cell_colour).unwrap_or(draw::UNSEEN)
        })?;
        seen.title(&area, "Observation", 15)?;
        for t in &world.targets {
            let colour = if t.is_true {
                draw::TRUE_TARGET
            } else {
                draw::TARGET
            };
            truth.target(&area, t.pos, colour)?;
        }
        for &p in obs.detections() {
            seen.target(&area, p, draw::TARGET)?;
        }
        truth.agent(&area, env.agent())?;
        seen.agent(&area, env.agent())?;
        let x0 = seen.x + big_w + margin;
        for (k, layer) in Layer::ALL.into_iter().enumerate() {
            let panel = Panel {
                x: x0 + (k % 3) as i32 * (small_w + 12),
                y: top + (k / 3) as i32 * (small_h + 30),
                cell: small,
                rows,
                cols,
            };
            panel.cells(&area, |i| if obs.layer_value(layer, i) { WHITE } else { BLACK })?;
            panel.title(&area, layer.name(), 13)?;
        }
        area.present().map_err(draw::de)?;
        Ok(())
    })?;
    println!("wrote {}", args.out.display());
    Ok(())
}
