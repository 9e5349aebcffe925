//! `cargo xtask train | generate | plot-loss`: training the U-Net on the teacher's labels.

use crate::util;
use anyhow::{Context, Result, bail};
use gridnav_render::charts::{self, LossRow};
use gridnav_trainer::Overrides;
use gridnav_trainer::files;
use gridnav_trainer::{RunRequest, metrics, prepare_run, train_on};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Arguments of `train`.
#[derive(clap::Args)]
pub struct TrainArgs {
    /// A TOML training config (fields left out take their defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Optimiser steps in the run.
    #[arg(long)]
    steps: Option<u64>,
    /// Samples per step.
    #[arg(long)]
    batch: Option<usize>,
    /// Peak learning rate (Adam).
    #[arg(long)]
    lr: Option<f64>,
    /// Label worker threads.
    #[arg(long)]
    workers: Option<usize>,
    /// Draw this fraction of every batch from the NN policy's own states (DAgger-style
    /// on-policy labels: every `on_policy.every` steps, default 200, the weight average drives
    /// `on_policy.episodes` fresh episodes, default 16, and the teacher labels what it visited;
    /// rollouts logged to rollouts.csv). E.g. 0.25; 0 or absent: the teacher's stream alone.
    #[arg(long, value_name = "FRACTION")]
    on_policy: Option<f64>,
    /// Seed of the label stream and of the initial weights.
    #[arg(long)]
    seed: Option<u64>,
    /// The run folder (metrics.csv, train.json, checkpoint/).
    #[arg(long, default_value = "results/train/run")]
    out: PathBuf,
    /// Continue the run saved in this folder (same config; `--steps` may extend it, and
    /// `--stop-at` and `--keep-averages` apply to what is left).
    #[arg(long)]
    resume: Option<PathBuf>,
    /// Stop at this step with a checkpoint, keeping the learning-rate schedule of the whole
    /// run (`--steps`): `--resume` later goes on exactly as if it had not stopped.
    #[arg(long, value_name = "STEP")]
    stop_at: Option<u64>,
    /// Keep the weight average at these steps for good, each as a checkpoint folder
    /// `RUN/averages/STEP/` (e.g. `--keep-averages 500,1000`), to select among later.
    #[arg(long, value_name = "STEPS", value_delimiter = ',')]
    keep_averages: Option<Vec<u64>>,
    /// Start a new run from this U-Net checkpoint's weights (e.g. `checkpoints/unet`) with a
    /// fresh optimizer and this run's own schedule; give it another --seed than the run that
    /// made it, so it meets new episodes.
    #[arg(long, conflicts_with = "resume")]
    init: Option<PathBuf>,
    #[command(flatten)]
    backend: crate::backend::BackendArgs,
}

pub fn run_train(args: TrainArgs) -> Result<()> {
    let request = RunRequest {
        config_file: args.config.clone(),
        out: args.out.clone(),
        resume: args.resume.clone(),
        overrides: Overrides {
            steps: args.steps,
            stop_at: args.stop_at,
            keep_averages: args.keep_averages.clone(),
            batch: args.batch,
            lr: args.lr,
            workers: args.workers,
            on_policy: args.on_policy,
            seed: args.seed,
            init: args.init.clone(),
        },
        made_by: gridnav_trainer::MadeBy::here(&util::project_root()),
    };
    let (config, dir, opening) = prepare_run(&request)?;
    let devices = args.backend.devices()?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("cannot install the Ctrl-C handler")?;
    }
    let bar = ProgressBar::new(config.steps).with_style(
        ProgressStyle::with_template(
            "train [{bar:30}] {pos}/{len} steps {msg} · {elapsed} elapsed, ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    eprintln!("{}", config.describe(&dir, &args.backend.describe(), opening));
    let mut last_val = None;
    let mut last_average = None;
    let outcome = train_on(&config, &dir, opening, &devices, &stop, |p| {
        if p.val_loss.is_some() {
            last_val = p.val_loss;
            last_average = p.val_loss_average;
        }
        if let Some(r) = &p.rollout {
            bar.println(r.to_string());
        }
        bar.set_position(p.step);
        bar.set_message(format!(
            "loss {:.4} val {} (average {}) · {:.1} samples/s · data wait {:.0}%",
            p.train_loss,
            last_val.map_or("-".into(), |v| format!("{v:.4}")),
            last_average.map_or("-".into(), |v| format!("{v:.4}")),
            p.samples_per_second,
            100.0 * p.data_wait_fraction
        ));
    })?;
    bar.finish_and_clear();
    println!("{}", outcome.report(&dir, &config.keep_averages));
    Ok(())
}

/// Arguments of `generate`.
#[derive(clap::Args)]
pub struct GenerateArgs {
    /// Number of samples.
    #[arg(long, default_value_t = 256)]
    samples: usize,
    /// Seed of the stream.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// A training config whose `[generator]` stream to dump (its teacher, labels, input
    /// layers and symmetries; `--seed` replaces its seed). Default: the paper's stream.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output: `input [N,6,64,64]` (`[N,7,64,64]` with the standing layer `C_T`), `target
    /// [N,1,64,64]`, `mask [N,1,64,64]`.
    #[arg(long, default_value = "results/samples.safetensors")]
    out: PathBuf,
}

pub fn run_generate(args: GenerateArgs) -> Result<()> {
    util::require_extension(&args.out, &["safetensors"])?;
    if args.samples == 0 {
        bail!("--samples must be at least 1");
    }
    let generator = match &args.config {
        Some(path) => {
            gridnav_trainer::TrainConfig::from_file(path)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?
                .generator
        }
        None => gridnav_generator::GeneratorConfig::default(),
    };
    let config = gridnav_generator::GeneratorConfig {
        seed: args.seed,
        ..generator
    };
    let rate = gridnav_trainer::write_samples(&config, args.samples, &args.out)?;
    println!(
        "wrote {} ({} samples, {rate:.0} samples/s)",
        args.out.display(),
        args.samples
    );
    Ok(())
}

/// Arguments of `plot-loss`.
#[derive(clap::Args)]
pub struct PlotLossArgs {
    /// A run folder: of `train` (metrics.csv: the losses) or of `rl` (rl_metrics.csv: mean
    /// steps against updates and wall time, the KL and the entropy).
    run: PathBuf,
    /// Output PNG.
    #[arg(long, default_value = "results/train/loss.png")]
    out: PathBuf,
}

/// A run folder's name for a caption: its last component (`RUN/` -> `RUN`).
fn run_name(run: &std::path::Path) -> String {
    run.file_name()
        .map_or_else(|| run.display().to_string(), |n| n.to_string_lossy().into_owned())
}

pub fn run_plot_loss(args: PlotLossArgs) -> Result<()> {
    util::require_extension(&args.out, &["png"])?;
    let rl = args.run.join(files::RL_METRICS);
    if rl.exists() {
        let rows: Vec<charts::RlCurveRow> = gridnav_trainer::read_rl_metrics(&rl)?
            .into_iter()
            .map(|r| charts::RlCurveRow {
                update: r.update as f64,
                hours: r.wall_seconds / 3600.0,
                rollout_mean_steps: r.rollout_mean_steps,
                validation_mean_steps: r.val_mean_steps,
                kl: r.kl,
                entropy: r.entropy,
            })
            .collect();
        util::ensure_parent(&args.out)?;
        charts::save_png(
            &args.out,
            900,
            420,
            &charts::rl_charts(&run_name(&args.run), &rows),
        )?;
        println!("wrote {}", args.out.display());
        return Ok(());
    }
    let rows: Vec<LossRow> = metrics::read(&args.run.join(files::METRICS))?
        .into_iter()
        .map(|r| LossRow {
            step: r.step as f64,
            train: r.train_loss,
            validation: r.val_loss,
            average: r.val_loss_average,
        })
        .collect();
    util::ensure_parent(&args.out)?;
    // The run's own name, not where this machine keeps it.
    let chart = charts::loss_chart(&run_name(&args.run), &rows);
    charts::save_png(&args.out, 900, 520, &[chart])?;
    println!("wrote {}", args.out.display());
    Ok(())
}
