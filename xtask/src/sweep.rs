//! `cargo xtask sweep`: the paper's parameter sweep (Section III-D, Fig. 9) — the weighted
//! policy for theta from -2 to 2 on the sweep suite.

use crate::draw::{self, FONT};
use crate::episodes::{self, Driver};
use crate::util;
use anyhow::{Context, Result, bail};
use gridnav_policies::{EpisodeRecord, Summary, Weighted};
use plotters::prelude::*;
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
    plot(&args.out_dir.join("sweep.png"), &summary, &per_theta)?;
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

/// Fig. 9: mean steps against theta, a band of one standard deviation, the median, and the
/// oracle's mean for reference.
fn plot(path: &std::path::Path, summary: &SweepSummary, per_theta: &[Vec<EpisodeRecord>]) -> Result<()> {
    draw::init_fonts();
    let rows = &summary.thetas;
    let x0 = rows.first().map_or(-2.0, |r| r.theta) as f64;
    let x1 = rows.last().map_or(2.0, |r| r.theta) as f64;
    let y1 = rows
        .iter()
        .map(|r| r.summary.mean + r.summary.std)
        .fold(0.0, f64::max)
        * 1.08;
    let oracle_mean = per_theta
        .first()
        .map(|recs| {
            gridnav_policies::stats::mean(&recs.iter().map(|r| r.oracle_steps as f64).collect::<Vec<_>>())
        })
        .unwrap_or(f64::NAN);
    util::with_atomic_path(path, |tmp| {
        let area = BitMapBackend::new(tmp, (900, 560)).into_drawing_area();
        area.fill(&WHITE).map_err(draw::de)?;
        let mut chart = ChartBuilder::on(&area)
            .caption(
                format!(
                    "Weighted policy: steps to clear all targets ({} episodes per theta)",
                    summary.episodes
                ),
                (FONT, 20),
            )
            .margin(16)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d((x0 - 0.1)..(x1 + 0.1), 0.0..y1.max(1.0))
            .map_err(draw::de)?;
        chart
            .configure_mesh()
            .x_desc("theta (exploration < 0 < exploitation)")
            .y_desc("steps")
            .y_label_formatter(&|v| format!("{v:.0}"))
            .x_label_formatter(&|v| format!("{v:.1}"))
            .label_style((FONT, 14))
            .draw()
            .map_err(draw::de)?;
        let band: Vec<(f64, f64)> = rows
            .iter()
            .map(|r| (r.theta as f64, r.summary.mean + r.summary.std))
            .chain(
                rows.iter()
                    .rev()
                    .map(|r| (r.theta as f64, (r.summary.mean - r.summary.std).max(0.0))),
            )
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(
                band,
                RGBColor(30, 80, 230).mix(0.15),
            )))
            .map_err(draw::de)?
            .label("mean +- 1 std")
            .legend(|(x, y)| {
                Rectangle::new(
                    [(x, y - 5), (x + 18, y + 5)],
                    RGBColor(30, 80, 230).mix(0.15).filled(),
                )
            });
        let blue = RGBColor(30, 80, 230);
        chart
            .draw_series(LineSeries::new(
                rows.iter().map(|r| (r.theta as f64, r.summary.mean)),
                blue.stroke_width(3),
            ))
            .map_err(draw::de)?
            .label("mean")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], blue.stroke_width(3)));
        chart
            .draw_series(
                rows.iter()
                    .map(|r| Circle::new((r.theta as f64, r.summary.mean), 4, blue.filled())),
            )
            .map_err(draw::de)?;
        let orange = RGBColor(230, 120, 0);
        chart
            .draw_series(LineSeries::new(
                rows.iter().map(|r| (r.theta as f64, r.summary.median)),
                orange.stroke_width(2),
            ))
            .map_err(draw::de)?
            .label("median")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], orange.stroke_width(2)));
        if oracle_mean.is_finite() {
            chart
                .draw_series(LineSeries::new(
                    [(x0 - 0.1, oracle_mean), (x1 + 0.1, oracle_mean)],
                    BLACK.stroke_width(1),
                ))
                .map_err(draw::de)?
                .label("oracle (true map, exact route)")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(1)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FONT, 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(draw::de)?;
        area.present().map_err(draw::de)?;
        Ok(())
    })
}
