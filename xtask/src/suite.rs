//! `cargo xtask suite`: write an evaluation suite (scenario + seeds) to a JSON file.

use crate::util;
use anyhow::{Result, bail};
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
    if args.count == 0 {
        bail!("--count must be at least 1");
    }
    let Some(last) = args.first_seed.checked_add(args.count - 1) else {
        bail!("--first-seed + --count overflows the seed range");
    };
    let scenario = util::scenario(&args.scenario)?;
    let suite = Suite {
        name: args.name,
        description: args.description,
        scenario,
        seeds: (args.first_seed..=last).collect(),
    };
    util::ensure_parent(&args.out)?;
    util::write_atomic(&args.out, suite.to_json().as_bytes())?;
    println!("wrote {} ({} episodes)", args.out.display(), suite.seeds.len());
    Ok(())
}
