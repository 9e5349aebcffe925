//! `cargo xtask curve`: the learning curve, the NN policy's steps on a suite against the
//! training samples its checkpoints had seen (how much training buys what quality).

use crate::draw::{self, FONT};
use crate::episodes::{self, Driver};
use crate::eval::eval_nn;
use crate::util;
use anyhow::{Context, Result, bail};
use gridnav_policies::{PolicySpec, Summary, ValueMapConfig};
use gridnav_unet::burn::prelude::Device;
use gridnav_unet::checkpoint;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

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

/// One point of the curve: a checkpoint's NN policy on the suite.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Point {
    checkpoint: String,
    weights_sha256: String,
    samples: u64,
    suite: String,
    controller: String,
    #[serde(flatten)]
    summary: Summary,
    steps: Vec<usize>,
}

pub fn run(args: Args) -> Result<()> {
    let (suite, seeds) = episodes::load_suite(&args.suite, args.episodes)?;
    std::fs::create_dir_all(&args.out_dir)
        .with_context(|| format!("cannot create {}", args.out_dir.display()))?;
    let controller = args.controller.to_string();
    let mut points = Vec::with_capacity(args.checkpoints.len());
    for dir in &args.checkpoints {
        let manifest = checkpoint::read_manifest(dir)?;
        let samples = gridnav_trainer::checkpoint_samples(&manifest);
        if samples == 0 {
            bail!(
                "{}: the manifest records no training samples (samples_total), so the point has no place on the curve",
                dir.display()
            );
        }
        let key = format!(
            "{}-{}-{}-{}",
            &manifest.weights_sha256[..16],
            suite.name,
            seeds.len(),
            controller.replace(['/', '='], "_")
        );
        let cache = args.out_dir.join(format!("{key}.json"));
        let cached = std::fs::read_to_string(&cache)
            .ok()
            .and_then(|t| serde_json::from_str::<Point>(&t).ok());
        let point = match cached {
            Some(p) => {
                eprintln!("{}: cached ({samples} samples)", dir.display());
                // The same weights, wherever they are now.
                Point {
                    checkpoint: dir.display().to_string(),
                    ..p
                }
            }
            None => {
                let records = eval_nn(dir, args.controller, &suite.scenario, &seeds, &Device::flex())?;
                let point = Point {
                    checkpoint: dir.display().to_string(),
                    weights_sha256: manifest.weights_sha256.clone(),
                    samples,
                    suite: suite.name.clone(),
                    controller: controller.clone(),
                    summary: Summary::of(&records),
                    steps: records.iter().map(|r| r.steps).collect(),
                };
                util::write_atomic(&cache, serde_json::to_string_pretty(&point)?.as_bytes())?;
                point
            }
        };
        eprintln!(
            "{}: {} samples, mean {:.1}, median {:.1}",
            dir.display(),
            point.samples,
            point.summary.mean,
            point.summary.median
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

    let mut csv = String::from("samples,mean,median,std,truncated,checkpoint\n");
    for p in &points {
        let s = &p.summary;
        csv += &format!(
            "{},{:.2},{:.1},{:.2},{},{}\n",
            p.samples, s.mean, s.median, s.std, s.truncated, p.checkpoint
        );
    }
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
    plot(
        &args.out_dir.join("curve.png"),
        &points,
        &teacher,
        &perfect,
        &suite.name,
        &controller,
    )?;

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

/// Mean and median steps against samples, with the teacher's and the perfect predictor's
/// means as horizontal lines.
fn plot(
    path: &Path,
    points: &[Point],
    teacher: &Summary,
    perfect: &Summary,
    suite: &str,
    controller: &str,
) -> Result<()> {
    draw::init_fonts();
    let xmax = points.iter().map(|p| p.samples).max().unwrap_or(1) as f64 * 1.05;
    let ymax = points
        .iter()
        .map(|p| p.summary.mean.max(p.summary.median))
        .fold(teacher.mean.max(perfect.mean), f64::max)
        * 1.15;
    util::with_atomic_path(path, |tmp| {
        let area = BitMapBackend::new(tmp, (900, 520)).into_drawing_area();
        area.fill(&WHITE).map_err(draw::de)?;
        let mut chart = ChartBuilder::on(&area)
            .caption(
                format!("NN policy on {suite} against training samples (controller {controller})"),
                (FONT, 18),
            )
            .margin(14)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..xmax, 0.0..ymax)
            .map_err(draw::de)?;
        chart
            .configure_mesh()
            .x_desc("training samples seen")
            .y_desc("steps per episode")
            .x_label_formatter(&|v| format!("{:.0}k", v / 1000.0))
            .label_style((FONT, 13))
            .draw()
            .map_err(draw::de)?;
        let blue = RGBColor(30, 80, 230);
        let orange = RGBColor(230, 120, 0);
        let grey = RGBColor(110, 110, 110);
        let green = RGBColor(0, 150, 70);
        let xy = |f: fn(&Summary) -> f64| points.iter().map(move |p| (p.samples as f64, f(&p.summary)));
        chart
            .draw_series(LineSeries::new(xy(|s| s.mean), blue.stroke_width(3)))
            .map_err(draw::de)?
            .label("NN, mean")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], blue.stroke_width(3)));
        chart
            .draw_series(xy(|s| s.mean).map(|c| Circle::new(c, 4, blue.filled())))
            .map_err(draw::de)?;
        chart
            .draw_series(LineSeries::new(xy(|s| s.median), orange.stroke_width(2)))
            .map_err(draw::de)?
            .label("NN, median")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], orange.stroke_width(2)));
        for (value, colour, label) in [
            (teacher.mean, grey, "teacher (theta = 1), mean"),
            (perfect.mean, green, "perfect predictor, mean"),
        ] {
            chart
                .draw_series(LineSeries::new(
                    [(0.0, value), (xmax, value)],
                    colour.stroke_width(2),
                ))
                .map_err(draw::de)?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .draw()
            .map_err(draw::de)?;
        area.present().map_err(draw::de)?;
        Ok(())
    })
}
