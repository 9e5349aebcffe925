//! `cargo xtask render`: a picture like the paper's Figs. 1-2 — the true map, the agent's
//! observation, and the six binary observation layers (drawn by `gridnav_render::scene`).

use crate::util;
use anyhow::Result;
use plotters::prelude::*;
use std::path::PathBuf;

/// Arguments of `render`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    moment: util::MapMoment,
    /// Output PNG.
    #[arg(long, default_value = "results/render/map.png")]
    out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    util::require_extension(&args.out, &["png"])?;
    let env = args.moment.env()?;
    let (rows, cols) = (env.scenario().rows, env.scenario().cols);
    let size = gridnav_render::scene_size(rows, cols);
    util::with_atomic_path(&args.out, |tmp| {
        let area = BitMapBackend::new(tmp, size).into_drawing_area();
        gridnav_render::draw_scene(&area, &env, args.moment.seed)?;
        Ok(())
    })?;
    println!("wrote {}", args.out.display());
    Ok(())
}
