//! `cargo xtask sweep`: the paper's parameter sweep (Section III-D, Fig. 9) — the weighted
//! policy for theta from -2 to 2 on the sweep suite.

use crate::episodes;
use anyhow::{Context, Result};
use gridnav_policies::{SweepSummary, run_sweep, theta_grid};
use gridnav_render::charts;
use std::path::PathBuf;

/// Arguments of `sweep`.
#[derive(clap::Args)]
pub struct Args {
    /// Episodes: the first N seeds of the suite [default: all of them].
    #[arg(long)]
    episodes: Option<usize>,
    /// The suite file.
    #[arg(long, default_value = "datasets/sweep-100.json")]
    suite: PathBuf,
    /// Smallest theta.
    #[arg(long, default_value_t = -2.0, allow_negative_numbers = true)]
    theta_min: f32,
    /// Largest theta.
    #[arg(long, default_value_t = 2.0, allow_negative_numbers = true)]
    theta_max: f32,
    /// Theta step.
    #[arg(long, default_value_t = 0.25)]
    theta_step: f32,
    /// Output directory for episodes.csv, summary.json and sweep.png.
    #[arg(long, default_value = "results/sweep")]
    out_dir: PathBuf,
    /// Print the JSON summary on stdout instead of the table.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let (suite, seeds) = episodes::load_suite(&args.suite, args.episodes)?;
    let thetas = theta_grid(args.theta_min, args.theta_max, args.theta_step)?;
    let start = std::time::Instant::now();
    let bar = episodes::bar("sweep", thetas.len() * seeds.len());
    let per_theta = run_sweep(&suite.scenario, &thetas, &seeds, || bar.inc(1))?;
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    let summary = SweepSummary::new(&suite.name, &thetas, &per_theta);
    std::fs::create_dir_all(&args.out_dir)
        .with_context(|| format!("cannot create {}", args.out_dir.display()))?;
    let labels: Vec<String> = thetas.iter().map(ToString::to_string).collect();
    episodes::write_episodes_csv(&args.out_dir.join("episodes.csv"), "theta", &labels, &per_theta)?;
    let json = summary.to_json();
    gridnav_files::write_atomic(&args.out_dir.join("summary.json"), json.as_bytes())?;
    let chart = charts::sweep_chart(&summary);
    charts::save_png(&args.out_dir.join("sweep.png"), 900, 560, &[chart])?;
    if args.json {
        println!("{json}");
        return Ok(());
    }
    println!(
        "sweep: {} episodes of suite {} per theta, {} thetas, {:.1} s on {} threads",
        seeds.len(),
        suite.name,
        thetas.len(),
        wall,
        rayon::current_num_threads()
    );
    print!("{}", summary.table());
    println!(
        "wrote {}/episodes.csv, summary.json, sweep.png",
        args.out_dir.display()
    );
    Ok(())
}
