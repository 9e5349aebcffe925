//! The charts of the command line's results, built from plain numbers.

use super::{Band, Legend, Line, LineChart, palette};
use gridnav_policies::EvalSummary;
use gridnav_policies::SweepSummary;
use plotters::style::BLACK;

/// The evaluation's chart of `summary` ([`eval_panels`] with its policies and reference).
pub fn eval_chart(summary: &EvalSummary) -> Vec<LineChart> {
    let series: Vec<EvalSeries> = summary
        .policies
        .iter()
        .map(|row| EvalSeries {
            name: row.name.clone(),
            steps: row.steps.clone(),
            mean: row.summary.mean,
            median: row.summary.median,
            geometric_mean_ratio: row.paired.as_ref().map(|p| p.geometric_mean_ratio),
            ratio_interval: row.paired.as_ref().map(|p| p.ratio_interval),
        })
        .collect();
    let reference = summary
        .reference
        .as_ref()
        .and_then(|r| summary.policies.iter().position(|p| &p.name == r));
    eval_panels(&summary.suite, &series, reference)
}

/// One policy of an evaluation, as [`eval_panels`] draws it.
#[derive(Clone, Debug)]
pub struct EvalSeries {
    /// The policy's name.
    pub name: String,
    /// Its steps, map by map in suite order.
    pub steps: Vec<usize>,
    /// Its mean steps.
    pub mean: f64,
    /// Its median steps.
    pub median: f64,
    /// Its geometric mean of per-map step ratios against the reference.
    pub geometric_mean_ratio: Option<f64>,
    /// Its 95% interval, `[low, high]`.
    pub ratio_interval: Option<[f64; 2]>,
}

/// The evaluation's chart (Fig. 13, map for map): on top, with a reference, each other
/// policy's per-map steps divided by the reference's, sorted (an empirical distribution: the
/// fraction of maps at or below each ratio) with its geometric mean and 95% interval as an
/// error bar in the panel's middle; below, each policy's steps per map, sorted, on a
/// log scale. One colour per policy in both.
pub fn eval_panels(suite: &str, series: &[EvalSeries], reference: Option<usize>) -> Vec<LineChart> {
    let n = series.first().map_or(0, |s| s.steps.len()).max(1);
    let fraction = |i: usize| (i as f64 + 0.5) / n as f64;
    let sorted = |v: Vec<f64>| {
        let mut v = v;
        v.sort_by(f64::total_cmp);
        v.into_iter()
            .enumerate()
            .map(|(i, y)| (fraction(i), y))
            .collect::<Vec<_>>()
    };
    let steps = |s: &EvalSeries| s.steps.iter().map(|&x| x.max(1) as f64).collect::<Vec<f64>>();
    let mut panels = Vec::new();
    if let Some(r) = reference {
        let others = || series.iter().enumerate().filter(move |&(k, _)| k != r);
        let lines: Vec<Line> = others()
            .map(|(k, s)| {
                let ratios = steps(s)
                    .iter()
                    .zip(steps(&series[r]))
                    .map(|(a, b)| a / b)
                    .collect();
                let geo = s.geometric_mean_ratio.unwrap_or(f64::NAN);
                let label = match s.ratio_interval {
                    Some([lo, hi]) => format!("{} (geometric mean {geo:.3}, 95% {lo:.3}-{hi:.3})", s.name),
                    None => format!("{} (geometric mean {geo:.3})", s.name),
                };
                Line::new(label, sorted(ratios), palette::series(k), 2)
            })
            .collect();
        // Each interval as an error bar (a dot at the geometric mean), side by side in the
        // middle of the panel, where the sorted ratios cross 1.
        let count = others().count().max(1) as f64;
        let bars: Vec<Line> = others()
            .enumerate()
            .filter_map(|(j, (k, s))| {
                let ([lo, hi], geo) = (s.ratio_interval?, s.geometric_mean_ratio?);
                let x = 0.4 + 0.2 * (j as f64 + 0.5) / count;
                let colour = palette::series(k);
                let mut dot = Line::new("", vec![(x, geo)], colour, 1);
                dot.markers = true;
                Some([Line::new("", vec![(x, lo), (x, hi)], colour, 4), dot])
            })
            .flatten()
            .collect();
        let all = lines.iter().flat_map(|l| l.points.iter().map(|p| p.1));
        let (lo, hi) = all.fold((1.0f64, 1.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
        let mut chart = LineChart::new(
            format!(
                "{n} maps of {suite}: steps / {}'s steps, map for map (sorted); bars: geometric mean, 95% interval",
                series[r].name
            ),
            "fraction of maps",
            "step ratio (log scale)",
            (0.0, 1.0),
            (lo / 1.2, hi * 1.2),
        );
        chart.log_y = true;
        chart.decimals = (1, 2);
        chart.legend = Legend::UpperLeft;
        chart
            .lines
            .push(Line::new("", vec![(0.0, 1.0), (1.0, 1.0)], BLACK, 1));
        chart.lines.extend(lines);
        chart.lines.extend(bars);
        panels.push(chart);
    }
    let lines: Vec<Line> = series
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let label = format!("{} (mean {:.0}, median {:.0})", s.name, s.mean, s.median);
            Line::new(label, sorted(steps(s)), palette::series(k), 2)
        })
        .collect();
    let all = || lines.iter().flat_map(|l| l.points.iter().map(|p| p.1));
    let ymax = all().fold(1.0, f64::max) * 1.2;
    let ymin = all().fold(ymax, f64::min) / 1.2;
    let mut chart = LineChart::new(
        "steps per map (sorted)",
        "fraction of maps",
        "steps (log scale)",
        (0.0, 1.0),
        (ymin.max(0.5), ymax),
    );
    chart.log_y = true;
    chart.legend = Legend::UpperLeft;
    chart.lines = lines;
    panels.push(chart);
    panels
}

/// Fig. 9: mean steps against theta with a band of one standard deviation, the median, and
/// the oracle's mean (drawn where finite).
pub fn sweep_chart(sweep: &SweepSummary) -> LineChart {
    let (episodes, oracle_mean) = (sweep.episodes, sweep.oracle_mean);
    let rows: Vec<SweepRow> = sweep
        .thetas
        .iter()
        .map(|r| SweepRow {
            theta: f64::from(r.theta),
            mean: r.summary.mean,
            std: r.summary.std,
            median: r.summary.median,
        })
        .collect();
    let x0 = rows.first().map_or(-2.0, |r| r.theta) - 0.1;
    let x1 = rows.last().map_or(2.0, |r| r.theta) + 0.1;
    let y1 = rows.iter().map(|r| r.mean + r.std).fold(0.0, f64::max) * 1.08;
    let mut chart = LineChart::new(
        format!("Weighted policy: steps to clear all targets ({episodes} episodes per theta)"),
        "theta (exploration < 0 < exploitation)",
        "steps",
        (x0, x1),
        (0.0, y1.max(1.0)),
    );
    chart.caption_size = 20;
    chart.bands.push(Band {
        label: "mean +- 1 std".into(),
        points: rows
            .iter()
            .map(|r| (r.theta, (r.mean - r.std).max(0.0), r.mean + r.std))
            .collect(),
        colour: palette::PRIMARY,
    });
    let xy = |f: fn(&SweepRow) -> f64| rows.iter().map(|r| (r.theta, f(r))).collect();
    chart
        .lines
        .push(Line::new("mean", xy(|r| r.mean), palette::PRIMARY, 3).with_markers());
    chart
        .lines
        .push(Line::new("median", xy(|r| r.median), palette::SECONDARY, 2));
    if oracle_mean.is_finite() {
        let level = vec![(x0, oracle_mean), (x1, oracle_mean)];
        chart
            .lines
            .push(Line::new("oracle (true map, exact route)", level, BLACK, 1));
    }
    chart
}

/// One theta's numbers in the sweep chart.
struct SweepRow {
    theta: f64,
    mean: f64,
    std: f64,
    median: f64,
}

/// One checkpoint of a learning curve.
#[derive(Clone, Copy, Debug)]
pub struct CurvePoint {
    /// Training samples behind it.
    pub samples: u64,
    /// Its mean steps.
    pub mean: f64,
    /// Its median steps.
    pub median: f64,
}

/// The learning curve: the NN policy's mean and median steps against training samples, with
/// the teacher's and the perfect predictor's means as levels.
pub fn curve_chart(
    suite: &str,
    controller: &str,
    points: &[CurvePoint],
    teacher_mean: f64,
    perfect_mean: f64,
) -> LineChart {
    let xmax = points.iter().map(|p| p.samples).max().unwrap_or(1) as f64 * 1.05;
    let ymax = points
        .iter()
        .map(|p| p.mean.max(p.median))
        .fold(teacher_mean.max(perfect_mean), f64::max)
        * 1.15;
    let mut chart = LineChart::new(
        format!("NN policy on {suite} against training samples (controller {controller})"),
        "training samples seen",
        "steps per episode",
        (0.0, xmax),
        (0.0, ymax),
    );
    chart.x_thousands = true;
    let xy = |f: fn(&CurvePoint) -> f64| points.iter().map(|p| (p.samples as f64, f(p))).collect();
    chart
        .lines
        .push(Line::new("NN, mean", xy(|p| p.mean), palette::PRIMARY, 3).with_markers());
    chart
        .lines
        .push(Line::new("NN, median", xy(|p| p.median), palette::SECONDARY, 2));
    for (value, colour, label) in [
        (teacher_mean, palette::REFERENCE, "teacher (theta = 1), mean"),
        (perfect_mean, palette::TERTIARY, "perfect predictor, mean"),
    ] {
        chart
            .lines
            .push(Line::new(label, vec![(0.0, value), (xmax, value)], colour, 2));
    }
    chart
}

/// What the loss chart draws of a metrics row.
#[derive(Clone, Copy, Debug)]
pub struct LossRow {
    /// The optimiser step.
    pub step: f64,
    /// The batch's training loss.
    pub train: f64,
    /// The validation loss, where validated.
    pub validation: Option<f64>,
    /// The weight average's validation loss, where validated.
    pub average: Option<f64>,
}

/// A training run's masked RMSE against the step: per logged batch, on validation, and of the
/// weight average on validation (where the run logged it). `run` names the run in the caption.
pub fn loss_chart(run: &str, rows: &[LossRow]) -> LineChart {
    let xmax = rows.iter().map(|r| r.step).fold(1.0, f64::max);
    let ymax = rows
        .iter()
        .map(|r| {
            r.train
                .max(r.validation.unwrap_or(0.0))
                .max(r.average.unwrap_or(0.0))
        })
        .fold(0.0, f64::max)
        * 1.1;
    let mut chart = LineChart::new(
        format!("U-Net training: masked RMSE ({run})"),
        "optimiser step",
        "masked RMSE",
        (0.0, xmax),
        (0.0, ymax.max(1e-3)),
    );
    chart.decimals = (0, 3);
    let train = rows.iter().map(|r| (r.step, r.train)).collect();
    chart
        .lines
        .push(Line::new("train (per logged batch)", train, palette::PRIMARY, 1));
    let validation = rows
        .iter()
        .filter_map(|r| r.validation.map(|v| (r.step, v)))
        .collect();
    chart.lines.push(Line::new(
        "validation (detection-val)",
        validation,
        palette::SECONDARY,
        3,
    ));
    if rows.iter().any(|r| r.average.is_some()) {
        let average = rows
            .iter()
            .filter_map(|r| r.average.map(|v| (r.step, v)))
            .collect();
        chart.lines.push(Line::new(
            "validation, weight average",
            average,
            palette::TERTIARY,
            3,
        ));
    }
    chart
}
