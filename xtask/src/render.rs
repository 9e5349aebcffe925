//! `cargo xtask render`: a picture like the paper's Figs. 1-2 — the true map, the agent's
//! observation, and the six binary observation layers (drawn by `gridnav_render::scene`).

use crate::util;
use anyhow::Result;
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
    gridnav_render::save_scene(&args.out, &env, args.moment.seed)?;
    println!("wrote {}", args.out.display());
    Ok(())
}
