//! `cargo xtask sweep`: the paper's parameter sweep (Section III-D, Fig. 9) — the weighted
//! policy for theta from -2 to 2 on the sweep suite.

use crate::episodes::{self, Driver};
use crate::util;
use anyhow::{Context, Result, bail};
use gridnav_policies::{Summary, Weighted};
use gridnav_render::charts::{self, SweepRow};
use serde::Serialize;
use std::path::PathBuf;

/// Arguments of `sweep`.
#[derive(clap::Args)]
pub struct Args {
    /// Episodes: the first N seeds of the suite.
    #[arg(long, default_value_t = 100)]
    episodes: usize,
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

#[derive(Serialize)]
struct ThetaRow {
    theta: f32,
    #[serde(flatten)]
    summary: Summary,
}

#[derive(Serialize)]
struct SweepSummary {
    suite: String,
    episodes: usize,
    thetas: Vec<ThetaRow>,
}

/// The thetas `min, min + step, ..., max` (rounded to the step's grid to avoid drift).
pub fn theta_grid(min: f32, max: f32, step: f32) -> Result<Vec<f32>> {
    if !(min.is_finite() && max.is_finite() && step.is_finite()) || step <= 0.0 || max < min {
        bail!("need finite --theta-min <= --theta-max and --theta-step > 0");
    }
    let n = ((max - min) / step + 1e-4).floor() as usize + 1;
    if n > 10_000 {
        bail!("{n} thetas is too many; use a larger --theta-step");
    }
    Ok((0..n).map(|k| min + k as f32 * step).collect())
}

pub fn run(args: Args) -> Result<()> {
    let (suite, seeds) = episodes::load_suite(&args.suite, args.episodes)?;
    let thetas = theta_grid(args.theta_min, args.theta_max, args.theta_step)?;
    let names: Vec<String> = thetas.iter().map(|t| format!("weighted:{t}")).collect();
    let start = std::time::Instant::now();
    let per_theta = episodes::run_grid("sweep", &suite.scenario, &names, &seeds, |t| {
        Driver::Policy(Box::new(Weighted::new(thetas[t])))
    })?;
    let wall = start.elapsed().as_secs_f64();
    let summary = SweepSummary {
        suite: suite.name.clone(),
        episodes: seeds.len(),
        thetas: thetas
            .iter()
            .zip(&per_theta)
            .map(|(&theta, recs)| ThetaRow {
                theta,
                summary: Summary::of(recs),
            })
            .collect(),
    };
    std::fs::create_dir_all(&args.out_dir)
        .with_context(|| format!("cannot create {}", args.out_dir.display()))?;
    let labels: Vec<String> = thetas.iter().map(ToString::to_string).collect();
    episodes::write_episodes_csv(&args.out_dir.join("episodes.csv"), "theta", &labels, &per_theta)?;
    let json = serde_json::to_string_pretty(&summary)?;
    util::write_atomic(&args.out_dir.join("summary.json"), json.as_bytes())?;
    let rows: Vec<SweepRow> = summary
        .thetas
        .iter()
        .map(|r| SweepRow {
            theta: f64::from(r.theta),
            mean: r.summary.mean,
            std: r.summary.std,
            median: r.summary.median,
        })
        .collect();
    let oracle_steps: Vec<f64> = per_theta
        .first()
        .map(|recs| recs.iter().map(|r| r.oracle_steps as f64).collect())
        .unwrap_or_default();
    let oracle_mean = if oracle_steps.is_empty() {
        f64::NAN
    } else {
        gridnav_policies::stats::mean(&oracle_steps)
    };
    let chart = charts::sweep_chart(summary.episodes, &rows, oracle_mean);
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
    println!(
        "{:>6} {:>8} {:>8} {:>8} {:>6} {:>6} {:>10}",
        "theta", "mean", "median", "std", "min", "max", "truncated"
    );
    for row in &summary.thetas {
        let s = &row.summary;
        println!(
            "{:>6.2} {:>8.1} {:>8.1} {:>8.1} {:>6} {:>6} {:>10}  oracle x{:.2}",
            row.theta, s.mean, s.median, s.std, s.min, s.max, s.truncated, s.oracle_ratio
        );
    }
    println!(
        "wrote {}/episodes.csv, summary.json, sweep.png",
        args.out_dir.display()
    );
    Ok(())
}
