//! `cargo xtask rl`: reinforcement learning of the NN policy on episode length (SPEC 11).

use anyhow::{Context, Result};
use gridnav_trainer::{RlRequest, RlRun};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Arguments of `rl`.
#[derive(clap::Args)]
pub struct Args {
    /// A TOML config (`configs/rl.toml`; fields left out take their defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// The student to fine-tune (a U-Net checkpoint folder, e.g. `checkpoints/unet`).
    #[arg(long)]
    init: Option<PathBuf>,
    /// Updates in the run (with --resume: extends it).
    #[arg(long)]
    updates: Option<u64>,
    /// The seed of the run's maps and draws.
    #[arg(long)]
    seed: Option<u64>,
    /// The run folder (rl.json, rl_metrics.csv, checkpoint/, updates/).
    #[arg(long, default_value = "results/rl/run")]
    out: PathBuf,
    /// Continue the run saved in this folder, bit for bit as if never stopped.
    #[arg(long, conflicts_with_all = ["config", "init", "seed"])]
    resume: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    let (init, updates, seed) = (args.init, args.updates, args.seed);
    let request = RlRequest {
        config_file: args.config,
        out: args.out,
        resume: args.resume,
        init,
        updates,
        seed,
    };
    let (config, dir, opening) = request.prepare().map_err(anyhow::Error::msg)?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .context("cannot install the Ctrl-C handler")?;
    let device = gridnav_unet::burn::prelude::Device::flex();
    let description = config.describe(&dir, opening);
    // Opened before anything is printed: a refusal is the one line on stderr.
    let run = RlRun::open(config, &dir, opening, &device)?;
    eprintln!("{description}");
    let template = "rl [{bar:30}] {pos}/{len} updates {msg} · {elapsed} elapsed, ETA {eta}";
    let style = ProgressStyle::with_template(template).expect("valid template");
    let bar = ProgressBar::new(run.updates()).with_style(style.progress_chars("=> "));
    bar.set_position(run.state().update);
    let state = run.run_to_end(&stop, |p| {
        bar.set_position(p.update);
        if let Some(line) = p.validation_line() {
            bar.println(line);
        }
        bar.set_message(p.message());
    })?;
    bar.finish_and_clear();
    println!("{}", state.report(&dir));
    Ok(())
}
