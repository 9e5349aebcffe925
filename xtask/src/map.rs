//! `cargo xtask map`: one generated map as text or JSON.

use crate::util;
use anyhow::Result;

/// Arguments of `map`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    moment: util::MapMoment,
    /// Print one JSON object instead of a drawing.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let env = args.moment.env()?;
    if args.json {
        println!("{}", env.moment_json().expect("reset succeeded"));
        return Ok(());
    }
    println!(
        "{}",
        gridnav_render::moment_line(&env, args.moment.seed).expect("reset succeeded")
    );
    println!("{}", gridnav_render::LEGEND);
    print!("{}", gridnav_render::text_scene(&env).unwrap_or_default());
    Ok(())
}
