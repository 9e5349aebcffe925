//! `cargo xtask suite`: write an evaluation suite (scenario + seeds) to a JSON file.

use crate::util;
use anyhow::Result;
use gridnav_policies::Suite;
use std::path::PathBuf;

/// Arguments of `suite`.
#[derive(clap::Args)]
pub struct Args {
    /// Built-in scenario (`detection`, `sweep`) or a .toml/.json scenario file.
    #[arg(long)]
    scenario: String,
    /// Name of the suite.
    #[arg(long)]
    name: String,
    /// First seed; the suite holds `first_seed .. first_seed + count`.
    #[arg(long)]
    first_seed: u64,
    /// Number of episodes.
    #[arg(long, default_value_t = 100)]
    count: u64,
    /// One line saying what the suite is for.
    #[arg(long, default_value = "")]
    description: String,
    /// Output file (JSON).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    util::require_extension(&args.out, &["json"])?;
    let scenario = util::scenario(&args.scenario)?;
    let suite = Suite::consecutive(
        &args.name,
        &args.description,
        scenario,
        args.first_seed,
        args.count,
    )
    .map_err(|e| anyhow::anyhow!("--first-seed {} --count {}: {e}", args.first_seed, args.count))?;
    util::ensure_parent(&args.out)?;
    gridnav_files::write_atomic(&args.out, suite.to_json().as_bytes())?;
    println!("wrote {} ({} episodes)", args.out.display(), suite.seeds.len());
    Ok(())
}
