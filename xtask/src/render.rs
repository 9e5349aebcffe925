//! `cargo xtask render`: a picture like the paper's Figs. 1-2 — the true map, the agent's
//! observation, and the six binary observation layers (drawn by `gridnav_render::scene`).

use crate::util;
use anyhow::Result;
use gridnav_env::{Env, Pos};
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
    let (rows, cols) = (env.scenario().rows, env.scenario().cols);
    let size = gridnav_render::scene_size(rows, cols);
    util::with_atomic_path(&args.out, |tmp| {
        let area = BitMapBackend::new(tmp, size).into_drawing_area();
        gridnav_render::draw_scene(&area, &env, args.seed)?;
        Ok(())
    })?;
    println!("wrote {}", args.out.display());
    Ok(())
}
