//! `cargo xtask eval`: every policy on the same maps of a suite (paper Section IV-C, Fig. 13),
//! beside the oracle's lower bound.

use crate::draw::{self, FONT};
use crate::episodes::{self, Driver};
use crate::util;
use anyhow::{Context, Result, bail};
use gridnav_policies::lockstep::run_lockstep_controllers;
use gridnav_policies::stats::Paired;
use gridnav_policies::{EpisodeRecord, PolicySpec, Predictor, Summary, ValueMapConfig};
use gridnav_trainer::UnetPredictor;
use gridnav_unet::burn::prelude::Device;
use indicatif::{ProgressBar, ProgressStyle};
use plotters::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The policies evaluated when `--policies` is not given: the learned policy, the same
/// controller with a flawless predictor, the paper's weighted policies, greedy and the
/// oracle. (The paper's own controller, `nn@paper` and `nn-perfect@paper`, is an ablation:
/// it doubles the network's work, so it is asked for by name.)
pub const DEFAULT_POLICIES: &str = "nn,nn-perfect,weighted:-1,weighted:0,weighted:1,greedy,oracle";

/// Arguments of `eval`.
#[derive(clap::Args)]
pub struct Args {
    /// Episodes: the first N seeds of the suite.
    #[arg(long, default_value_t = 100)]
    episodes: usize,
    /// A trained U-Net checkpoint folder for the `nn` policy (default: the shipped model,
    /// checkpoints/unet).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Comma-separated policies: nn, nn-perfect (the value-map controller fed the teacher's
    /// own destination map: a flawless model), weighted:THETA, greedy, oracle. `nn` and
    /// `nn-perfect` take a controller after `@` (e.g. `nn-perfect@paper/gamma=0.5`); without
    /// one they use --controller.
    #[arg(long, default_value = DEFAULT_POLICIES)]
    policies: String,
    /// The suite file.
    #[arg(long, default_value = "datasets/detection-100.json")]
    suite: PathBuf,
    /// Output directory for episodes.csv, summary.json and eval.png.
    #[arg(long, default_value = "results/eval")]
    out_dir: PathBuf,
    /// Print the JSON summary on stdout instead of the table.
    #[arg(long)]
    json: bool,
    /// The policy every other is compared with map for map (the geometric mean of per-map
    /// step ratios, the paired difference of steps with its standard error, maps better and
    /// worse): one of --policies, as written there. Default: the teacher, weighted:1, when
    /// evaluated.
    #[arg(long)]
    reference: Option<String>,
    /// The value-map controller of `nn` and `nn-perfect` (Algorithm 1): `paper` (SPEC 9)
    /// followed by `/key=value` overrides of gamma, mu, tolerance, reduction
    /// (recency|off), sampling (proportional|nearest), waypoint (THRESHOLD|off), reset
    /// (on|off: forget V when the destination changes), steering
    /// (value|prediction), revisits (K|off), walk (STEPS|off: head for the first unobserved
    /// cell or known target on the teacher's walk over the prediction), hold (on|off: keep
    /// the walk's destination until it is reached or observed).
    #[arg(long, default_value_t = ValueMapConfig::default())]
    controller: ValueMapConfig,
    /// Where the U-Net of `nn` runs.
    #[command(flatten)]
    backend: crate::backend::BackendArgs,
}

#[derive(Serialize)]
struct PolicyRow {
    name: String,
    #[serde(flatten)]
    summary: Summary,
    /// Map for map against the reference policy (none without one).
    paired: Option<Paired>,
    steps: Vec<usize>,
}

#[derive(Serialize)]
struct EvalSummary {
    suite: String,
    episodes: usize,
    reference: Option<String>,
    policies: Vec<PolicyRow>,
}

/// The folder of the shipped model, relative to the project root.
pub const SHIPPED_CHECKPOINT: &str = "checkpoints/unet";

/// The model `nn` evaluates without `--checkpoint`, under the project root `root`:
/// `checkpoints/unet` if it holds a model (else `None`), and every other model folder in
/// `checkpoints/` (relative paths, sorted), which is never chosen.
fn default_checkpoint(root: &Path) -> (Option<PathBuf>, Vec<String>) {
    let shipped = root.join(SHIPPED_CHECKPOINT);
    let mut others: Vec<String> = std::fs::read_dir(root.join("checkpoints"))
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| *p != shipped && p.join("manifest.json").exists())
        .filter_map(|p| p.strip_prefix(root).ok().map(|p| p.display().to_string()))
        .collect();
    others.sort();
    (shipped.join("manifest.json").exists().then_some(shipped), others)
}

/// [`default_checkpoint`] of this project, naming the other model folders on stderr so
/// nobody takes one of them for the model evaluated.
fn shipped_checkpoint() -> Option<PathBuf> {
    let (shipped, others) = default_checkpoint(&util::project_root());
    if !others.is_empty() {
        eprintln!(
            "note: {} also holds a model; `nn` evaluates {} unless --checkpoint names another",
            others.join(", "),
            if shipped.is_some() {
                SHIPPED_CHECKPOINT
            } else {
                "none"
            }
        );
    }
    shipped
}

pub fn run(args: Args) -> Result<()> {
    // Each name as the user wrote it (the tables keep it), with what it stands for.
    let mut entries: Vec<(String, PolicySpec)> = args
        .policies
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|n| Ok((n.to_owned(), n.parse::<PolicySpec>().map_err(anyhow::Error::msg)?)))
        .collect::<Result<_>>()?;
    if entries.is_empty() {
        bail!("--policies is empty");
    }
    let is_nn = |spec: &PolicySpec| matches!(spec, PolicySpec::Nn(_));
    let mut checkpoint = None;
    if entries.iter().any(|(_, s)| is_nn(s)) {
        match args.checkpoint.clone().or_else(shipped_checkpoint) {
            Some(dir) => checkpoint = Some(dir),
            None => {
                eprintln!(
                    "note: no shipped model in {SHIPPED_CHECKPOINT}; train one with `cargo xtask train` \
                     (then pass --checkpoint RUN/checkpoint/average): evaluating the other policies"
                );
                entries.retain(|(_, s)| !is_nn(s));
            }
        }
    }
    let (names, specs): (Vec<String>, Vec<PolicySpec>) = entries.into_iter().unzip();
    if names.is_empty() {
        bail!("nothing left to evaluate");
    }
    let reference = reference_index(&names, &specs, args.reference.as_deref())?;
    let (suite, seeds) = episodes::load_suite(&args.suite, args.episodes)?;
    let start = std::time::Instant::now();
    let (others, other_specs): (Vec<String>, Vec<PolicySpec>) = names
        .iter()
        .zip(&specs)
        .filter(|(_, s)| !is_nn(s))
        .map(|(n, s)| (n.clone(), *s))
        .unzip();
    let mut other_records =
        episodes::run_grid("eval", &suite.scenario, &others, &seeds, |c| {
            match other_specs[c] {
                PolicySpec::Oracle => Driver::Oracle,
                spec => Driver::Policy(spec.build(args.controller).expect("neither nn nor the oracle")),
            }
        })?
        .into_iter();
    // Every `nn` entry in one lockstep run: one U-Net batch per step for all of them.
    let nn_controllers: Vec<ValueMapConfig> = specs
        .iter()
        .filter(|s| is_nn(s))
        .filter_map(|s| s.controller(args.controller))
        .collect();
    let mut nn_records = match &checkpoint {
        Some(dir) if !nn_controllers.is_empty() => {
            let device = args.backend.device("eval")?;
            eval_nn_controllers(dir, &nn_controllers, &suite.scenario, &seeds, &device)?
        }
        _ => Vec::new(),
    }
    .into_iter();
    let mut records = Vec::with_capacity(names.len());
    for spec in &specs {
        records.push(if is_nn(spec) {
            nn_records.next().expect("one run per nn entry")
        } else {
            other_records.next().expect("one column per policy")
        });
    }
    let wall = start.elapsed().as_secs_f64();
    let rows: Vec<PolicyRow> = names
        .iter()
        .zip(&records)
        .map(|(name, recs)| PolicyRow {
            name: name.clone(),
            summary: Summary::of(recs),
            paired: reference.and_then(|r| Paired::of(recs, &records[r])),
            steps: recs.iter().map(|r| r.steps).collect(),
        })
        .collect();
    let summary = EvalSummary {
        suite: suite.name.clone(),
        episodes: seeds.len(),
        reference: reference.map(|r| names[r].clone()),
        policies: rows,
    };
    std::fs::create_dir_all(&args.out_dir)
        .with_context(|| format!("cannot create {}", args.out_dir.display()))?;
    episodes::write_episodes_csv(&args.out_dir.join("episodes.csv"), "policy", &names, &records)?;
    let json = serde_json::to_string_pretty(&summary)?;
    util::write_atomic(&args.out_dir.join("summary.json"), json.as_bytes())?;
    plot(&args.out_dir.join("eval.png"), &summary, &records)?;
    if args.json {
        println!("{json}");
        return Ok(());
    }
    println!(
        "eval: {} episodes of suite {}, {} policies, {:.1} s on {} threads",
        seeds.len(),
        suite.name,
        names.len(),
        wall,
        rayon::current_num_threads()
    );
    let refname = summary.reference.clone().unwrap_or_else(|| "-".into());
    // The name column as wide as the longest name (`nn-perfect@paper/walk=128` and longer).
    let w = summary
        .policies
        .iter()
        .map(|r| r.name.len())
        .max()
        .unwrap_or(0)
        .max(14);
    println!(
        "map for map against {refname}: the geometric mean of per-map step ratios, the paired \
         difference of steps (mean +- standard error), maps with fewer/more steps"
    );
    println!(
        "{:<w$} {:>8} {:>8} {:>8} {:>9} {:>8} {:>10} {:>16} {:>12}",
        "policy",
        "mean",
        "median",
        "std",
        "truncated",
        "x oracle",
        "geo ratio",
        "paired diff",
        "better/worse"
    );
    for row in &summary.policies {
        let s = &row.summary;
        let (ratio, diff, count) = row.paired.as_ref().map_or_else(
            || ("-".into(), "-".into(), "-".into()),
            |p| {
                (
                    format!("{:.3}", p.geometric_mean_ratio),
                    format!("{:+.1} +- {:.1}", p.mean_difference, p.difference_se),
                    format!("{}/{}", p.better, p.worse),
                )
            },
        );
        println!(
            "{:<w$} {:>8.1} {:>8.1} {:>8.1} {:>9} {:>8.2} {ratio:>10} {diff:>16} {count:>12}",
            row.name, s.mean, s.median, s.std, s.truncated, s.oracle_ratio,
        );
    }
    println!(
        "wrote {}/episodes.csv, summary.json, eval.png",
        args.out_dir.display()
    );
    Ok(())
}

/// The position of the reference policy among `names`: the one `--reference` names (an
/// error if it is not evaluated), else the teacher `weighted:1` where it is evaluated.
fn reference_index(names: &[String], specs: &[PolicySpec], asked: Option<&str>) -> Result<Option<usize>> {
    match asked {
        Some(name) => {
            let spec: PolicySpec = name.parse().map_err(anyhow::Error::msg)?;
            names
                .iter()
                .zip(specs)
                .position(|(n, s)| n == name || *s == spec)
                .map(Some)
                .with_context(|| format!("--reference {name} is not among --policies ({})", names.join(",")))
        }
        None => Ok(specs.iter().position(|s| *s == PolicySpec::Weighted(1.0))),
    }
}

/// The NN policy with a trained checkpoint on `device`, all episodes in lockstep (one batch
/// per step).
pub fn eval_nn(
    dir: &Path,
    controller: ValueMapConfig,
    scenario: &gridnav_env::Scenario,
    seeds: &[u64],
    device: &Device,
) -> Result<Vec<EpisodeRecord>> {
    let mut runs = eval_nn_controllers(dir, &[controller], scenario, seeds, device)?;
    Ok(runs.pop().expect("one controller"))
}

/// The NN policy with a trained checkpoint under each of `controllers`, every episode of
/// every controller in one lockstep run; one list of records per controller.
fn eval_nn_controllers(
    dir: &Path,
    controllers: &[ValueMapConfig],
    scenario: &gridnav_env::Scenario,
    seeds: &[u64],
    device: &Device,
) -> Result<Vec<Vec<EpisodeRecord>>> {
    let (mut predictor, manifest) = UnetPredictor::load(dir, device)?;
    let names: Vec<String> = controllers.iter().map(|c| format!("nn@{c}")).collect();
    eprintln!(
        "{}: {} ({}, {} training steps)",
        names.join(", "),
        dir.display(),
        manifest.provenance.source,
        manifest.provenance.steps
    );
    let episodes = seeds.len() * controllers.len();
    // Episodes finish at very different steps, so the bar counts finished episodes (its ETA
    // extrapolates their rate) and the message gives the lockstep step and the episodes left.
    let bar = ProgressBar::new(episodes as u64).with_style(
        ProgressStyle::with_template(
            "nn [{bar:40}] {pos}/{len} episodes done, {msg}, {elapsed} elapsed, ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let mut step = 0usize;
    let mut timed = TimedPredictor::new(&mut predictor);
    let records = run_lockstep_controllers(scenario, seeds, &mut timed, controllers, |live| {
        step += 1;
        bar.set_position((episodes - live) as u64);
        bar.set_message(format!("step {step}, {live} running"));
    })?;
    bar.finish_and_clear();
    let decisions: usize = records.iter().flatten().map(|r| r.steps).sum();
    eprintln!("{}", timed.report(decisions));
    Ok(records)
}

/// A predictor that counts its batches by size and times them: where an evaluation's time
/// goes (`eval` prints it on stderr).
struct TimedPredictor<'a> {
    inner: &'a mut dyn Predictor,
    /// By batch-size bucket (upper bounds 1, 3, 7, 15, 31, 63, any): batches, samples, seconds.
    buckets: [(usize, usize, f64); 7],
}

impl<'a> TimedPredictor<'a> {
    fn new(inner: &'a mut dyn Predictor) -> Self {
        Self {
            inner,
            buckets: [(0, 0, 0.0); 7],
        }
    }

    /// One paragraph: the decisions (one forward-pass sample each), the time in the U-Net,
    /// and per batch-size range the batches, samples and milliseconds per sample.
    fn report(&self, decisions: usize) -> String {
        const RANGES: [&str; 7] = ["1", "2-3", "4-7", "8-15", "16-31", "32-63", "64+"];
        let samples: usize = self.buckets.iter().map(|b| b.1).sum();
        let seconds: f64 = self.buckets.iter().map(|b| b.2).sum();
        debug_assert_eq!(samples, decisions, "one forward-pass sample per decision");
        let mut text = format!(
            "nn: {decisions} decisions, {seconds:.1} s in the U-Net ({:.1} ms per decision); by batch size:",
            1e3 * seconds / samples.max(1) as f64
        );
        for (range, &(batches, n, secs)) in RANGES.iter().zip(&self.buckets) {
            if batches > 0 {
                text += &format!(
                    " {range}: {batches} batches, {n} samples, {:.1} ms/sample, {secs:.1} s;",
                    1e3 * secs / n as f64
                );
            }
        }
        text
    }
}

impl Predictor for TimedPredictor<'_> {
    fn name(&self) -> String {
        self.inner.name()
    }

    fn predict(
        &mut self,
        inputs: &[f32],
        batch: usize,
        rows: usize,
        cols: usize,
        out: &mut [f32],
    ) -> Result<(), gridnav_policies::PredictError> {
        let start = std::time::Instant::now();
        let result = self.inner.predict(inputs, batch, rows, cols, out);
        let bucket = (usize::BITS - batch.max(1).leading_zeros()) as usize - 1;
        let b = &mut self.buckets[bucket.min(6)];
        b.0 += 1;
        b.1 += batch;
        b.2 += start.elapsed().as_secs_f64();
        result
    }

    fn input_scaling(&self) -> gridnav_policies::InputScaling {
        self.inner.input_scaling()
    }
}

/// Fig. 13, map for map: on top, each policy's per-map steps divided by the reference's,
/// sorted (an empirical distribution: the fraction of maps at or below each ratio), one
/// colour per policy; below, each policy's steps per map, sorted, on a log scale.
fn plot(path: &Path, summary: &EvalSummary, records: &[Vec<EpisodeRecord>]) -> Result<()> {
    draw::init_fonts();
    let n = summary.episodes.max(1);
    let colour = |k: usize| draw::SERIES[k % draw::SERIES.len()];
    let fraction = |i: usize| (i as f64 + 0.5) / n as f64;
    let sorted_steps: Vec<Vec<f64>> = records
        .iter()
        .map(|recs| {
            let mut v: Vec<f64> = recs.iter().map(|r| r.steps.max(1) as f64).collect();
            v.sort_by(f64::total_cmp);
            v
        })
        .collect();
    let reference = summary
        .reference
        .as_ref()
        .and_then(|r| summary.policies.iter().position(|p| &p.name == r));
    util::with_atomic_path(path, |tmp| {
        let area = BitMapBackend::new(tmp, (1000, 900)).into_drawing_area();
        area.fill(&WHITE).map_err(draw::de)?;
        let (top, bottom) = area.split_vertically(450);
        if let Some(r) = reference {
            let ratios: Vec<(usize, Vec<f64>)> = records
                .iter()
                .enumerate()
                .filter(|&(k, _)| k != r)
                .map(|(k, recs)| {
                    let mut v: Vec<f64> = recs
                        .iter()
                        .zip(&records[r])
                        .map(|(a, b)| a.steps.max(1) as f64 / b.steps.max(1) as f64)
                        .collect();
                    v.sort_by(f64::total_cmp);
                    (k, v)
                })
                .collect();
            let all = ratios.iter().flat_map(|(_, v)| v.iter().copied());
            let (lo, hi) = all.fold((1.0f64, 1.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
            let mut chart = ChartBuilder::on(&top)
                .caption(
                    format!(
                        "{n} maps of {}: steps / {}'s steps, map for map (sorted)",
                        summary.suite, summary.policies[r].name
                    ),
                    (FONT, 18),
                )
                .margin(12)
                .x_label_area_size(35)
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..1.0, ((lo / 1.2)..(hi * 1.2)).log_scale())
                .map_err(draw::de)?;
            chart
                .configure_mesh()
                .y_desc("step ratio (log scale)")
                .x_desc("fraction of maps")
                .y_label_formatter(&|v| format!("{v:.2}"))
                .x_label_formatter(&|v| format!("{v:.1}"))
                .label_style((FONT, 13))
                .draw()
                .map_err(draw::de)?;
            chart
                .draw_series(LineSeries::new([(0.0, 1.0), (1.0, 1.0)], BLACK.stroke_width(1)))
                .map_err(draw::de)?;
            for (k, v) in &ratios {
                let c = colour(*k);
                let row = &summary.policies[*k];
                let geo = row.paired.as_ref().map_or(f64::NAN, |p| p.geometric_mean_ratio);
                chart
                    .draw_series(LineSeries::new(
                        v.iter().enumerate().map(|(i, &y)| (fraction(i), y)),
                        c.stroke_width(2),
                    ))
                    .map_err(draw::de)?
                    .label(format!("{} (geometric mean {geo:.2})", row.name))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.9))
                .border_style(BLACK)
                .label_font((FONT, 13))
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .map_err(draw::de)?;
        }
        let ymax = sorted_steps.iter().flatten().copied().fold(1.0, f64::max) * 1.2;
        let ymin = sorted_steps.iter().flatten().copied().fold(ymax, f64::min) / 1.2;
        let mut chart = ChartBuilder::on(&bottom)
            .caption("steps per map (sorted)", (FONT, 18))
            .margin(12)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, (ymin.max(0.5)..ymax).log_scale())
            .map_err(draw::de)?;
        chart
            .configure_mesh()
            .y_desc("steps (log scale)")
            .x_desc("fraction of maps")
            .y_label_formatter(&|v| format!("{v:.0}"))
            .x_label_formatter(&|v| format!("{v:.1}"))
            .label_style((FONT, 13))
            .draw()
            .map_err(draw::de)?;
        for (k, (row, v)) in summary.policies.iter().zip(&sorted_steps).enumerate() {
            let c = colour(k);
            chart
                .draw_series(LineSeries::new(
                    v.iter().enumerate().map(|(i, &y)| (fraction(i), y)),
                    c.stroke_width(2),
                ))
                .map_err(draw::de)?
                .label(format!(
                    "{} (mean {:.0}, median {:.0})",
                    row.name, row.summary.mean, row.summary.median
                ))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(draw::de)?;
        area.present().map_err(draw::de)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A second model folder beside the shipped one, whatever the directory order, is never
    /// the one `nn` evaluates; without the shipped one, none is.
    #[test]
    fn the_default_model_is_checkpoints_unet_and_nothing_else() {
        let root = std::env::temp_dir().join(format!("gridnav-default-ck-{}", std::process::id()));
        for name in ["aaa-imported", "unet", "zzz-imported"] {
            let dir = root.join("checkpoints").join(name);
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(dir.join("manifest.json"), "{}").unwrap();
        }
        std::fs::create_dir_all(root.join("checkpoints/not-a-model")).unwrap();
        let (chosen, others) = default_checkpoint(&root);
        assert_eq!(chosen, Some(root.join("checkpoints/unet")));
        assert_eq!(others, ["checkpoints/aaa-imported", "checkpoints/zzz-imported"]);
        std::fs::remove_dir_all(root.join("checkpoints/unet")).unwrap();
        let (chosen, others) = default_checkpoint(&root);
        assert_eq!(chosen, None);
        assert_eq!(others.len(), 2);
        std::fs::remove_dir_all(&root).unwrap();
    }
}
