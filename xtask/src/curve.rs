//! `cargo xtask curve`: the learning curve, the NN policy's steps on a suite against the
//! training samples its checkpoints had seen (how much training buys what quality).

use crate::episodes::{self, Driver};
use crate::eval::eval_nn;
use crate::util;
use anyhow::{Context, Result};
use gridnav_policies::{PolicySpec, Summary, ValueMapConfig};
use gridnav_render::charts::{self, CurvePoint};
use gridnav_trainer::curve::{self, CurveSuite};
use gridnav_unet::burn::prelude::Device;
use std::path::PathBuf;

/// Arguments of `curve`.
#[derive(clap::Args)]
pub struct Args {
    /// Comma-separated checkpoint folders (weight averages saved along a run, the shipped
    /// model, ...), in any order: each is placed by the samples its manifest records.
    #[arg(long, value_delimiter = ',', required = true)]
    checkpoints: Vec<PathBuf>,
    /// The suite (never the test suite when the curve selects a model).
    #[arg(long, default_value = "datasets/detection-val.json")]
    suite: PathBuf,
    /// Episodes: the first N seeds of the suite.
    #[arg(long, default_value_t = 100)]
    episodes: usize,
    /// The value-map controller of the NN policy (see `eval --help`).
    #[arg(long, default_value_t = ValueMapConfig::default())]
    controller: ValueMapConfig,
    /// Output directory: curve.csv, curve.json, curve.png, and one cached evaluation per
    /// checkpoint (by weights hash, suite and controller), so adding a point re-evaluates
    /// only the new checkpoint.
    #[arg(long, default_value = "results/curve")]
    out_dir: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let (suite, seeds) = episodes::load_suite(&args.suite, args.episodes)?;
    std::fs::create_dir_all(&args.out_dir)
        .with_context(|| format!("cannot create {}", args.out_dir.display()))?;
    let controller = args.controller.to_string();
    let mut points = Vec::with_capacity(args.checkpoints.len());
    for dir in &args.checkpoints {
        let on = CurveSuite {
            name: &suite.name,
            episodes: seeds.len(),
            controller: &controller,
        };
        let (point, cached) = curve::point(dir, on, &args.out_dir, || {
            eval_nn(dir, args.controller, &suite.scenario, &seeds, &Device::flex())
        })?;
        eprintln!(
            "{}: {} samples, mean {:.1}, median {:.1}{}",
            dir.display(),
            point.samples,
            point.summary.mean,
            point.summary.median,
            if cached { " (cached)" } else { "" }
        );
        points.push(point);
    }
    points.sort_by_key(|p| p.samples);
    // The references on the same maps: the teacher and the same controller with a flawless
    // predictor.
    let specs = [
        PolicySpec::Weighted(1.0),
        PolicySpec::NnPerfect(Some(args.controller)),
    ];
    let names: Vec<String> = specs.iter().map(ToString::to_string).collect();
    let references = episodes::run_grid("references", &suite.scenario, &names, &seeds, |c| {
        Driver::Policy(specs[c].build(args.controller).expect("no model needed"))
    })?;
    let teacher = Summary::of(&references[0]);
    let perfect = Summary::of(&references[1]);

    let csv = curve::curve_csv(&points);
    util::write_atomic(&args.out_dir.join("curve.csv"), csv.as_bytes())?;
    let json = serde_json::json!({
        "suite": suite.name,
        "episodes": seeds.len(),
        "controller": controller,
        "teacher": teacher,
        "perfect_predictor": perfect,
        "points": points,
    });
    util::write_atomic(
        &args.out_dir.join("curve.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    let curve: Vec<CurvePoint> = points
        .iter()
        .map(|p| CurvePoint {
            samples: p.samples,
            mean: p.summary.mean,
            median: p.summary.median,
        })
        .collect();
    let chart = charts::curve_chart(&suite.name, &controller, &curve, teacher.mean, perfect.mean);
    charts::save_png(&args.out_dir.join("curve.png"), 900, 520, &[chart])?;

    println!(
        "learning curve on {} ({} episodes), controller {controller}",
        suite.name,
        seeds.len()
    );
    println!("| samples | mean | median | truncated |");
    println!("|---|---|---|---|");
    for p in &points {
        let s = &p.summary;
        println!(
            "| {} | {:.1} | {:.1} | {} |",
            p.samples, s.mean, s.median, s.truncated
        );
    }
    println!(
        "teacher (weighted theta = 1): {:.1} / {:.1}; perfect predictor: {:.1} / {:.1}",
        teacher.mean, teacher.median, perfect.mean, perfect.median
    );
    println!(
        "wrote {}/curve.csv, curve.json, curve.png",
        args.out_dir.display()
    );
    Ok(())
}
