//! `cargo xtask curve`: the learning curve, the NN policy's steps on a suite against the
//! training samples its checkpoints had seen (how much training buys what quality).

use crate::episodes;
use crate::eval::eval_nn_controllers;
use anyhow::{Context, Result};
use gridnav_policies::ValueMapConfig;
use gridnav_render::charts::{self, CurvePoint};
use gridnav_trainer::curve::{self, Curve, CurveSuite};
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
    /// Episodes: the first N seeds of the suite [default: all of them].
    #[arg(long)]
    episodes: Option<usize>,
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
            let runs = eval_nn_controllers(dir, &[args.controller], &suite.scenario, &seeds, &Device::flex());
            runs.map(|mut r| r.pop().expect("one controller"))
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
    let bar = episodes::bar("references", 2 * seeds.len());
    let (teacher, perfect) = curve::references(&suite.scenario, &seeds, args.controller, || bar.inc(1))?;
    bar.finish_and_clear();
    let on = CurveSuite {
        name: &suite.name,
        episodes: seeds.len(),
        controller: &controller,
    };
    let curve = Curve::new(on, teacher, perfect, points);
    gridnav_files::write_atomic(
        &args.out_dir.join("curve.csv"),
        curve::curve_csv(&curve.points).as_bytes(),
    )?;
    gridnav_files::write_atomic(&args.out_dir.join("curve.json"), curve.to_json().as_bytes())?;
    let points: Vec<CurvePoint> = curve
        .points
        .iter()
        .map(|p| CurvePoint {
            samples: p.samples,
            mean: p.summary.mean,
            median: p.summary.median,
        })
        .collect();
    let (teacher, perfect) = (curve.teacher.mean, curve.perfect_predictor.mean);
    let chart = charts::curve_chart(&suite.name, &controller, &points, teacher, perfect);
    charts::save_png(&args.out_dir.join("curve.png"), 900, 520, &[chart])?;
    print!("{}", curve.table());
    println!(
        "wrote {}/curve.csv, curve.json, curve.png",
        args.out_dir.display()
    );
    Ok(())
}
