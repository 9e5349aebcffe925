//! `cargo xtask`: the gridnav command line, as a library so that its tests can parse the
//! commands the documentation shows (`tests/docs.rs`); `main.rs` runs it.
//!
//! Every subcommand prints one clear line and exits non-zero on bad input; outputs are
//! written atomically (temporary file, then rename).

mod backend;
mod bench;
mod curve;
mod episodes;
mod eval;
mod map;
mod model;
mod predict;
mod render;
mod rl;
mod run;
mod suite;
mod sweep;
mod train;
mod util;

use clap::{Parser, Subcommand};

/// gridnav: agents that explore unknown, partially observable cave grid-worlds and search
/// for targets (a reproduction of "Designing Reliable Navigation Behaviors for Autonomous
/// Agents in Partially Observable Grid-world Environments", IJCNN 2024).
#[derive(Parser)]
#[command(
    name = "cargo xtask",
    version,
    about = "gridnav: agents that explore unknown, partially observable cave grid-worlds and search for targets",
    long_about = None
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print one generated map: a text drawing, or JSON with `--json`.
    Map(map::Args),
    /// Draw a map, its observation and the six observation layers to a PNG (paper Figs. 1-2).
    Render(render::Args),
    /// Evaluate policies on the same maps (paper Section IV-C, Fig. 13): the main job.
    Eval(eval::Args),
    /// Run one episode of one policy; draw its path (Fig. 8) and animate it (Figs. 4-7).
    Run(run::Args),
    /// Write an evaluation suite: a scenario and a list of episode seeds.
    Suite(suite::Args),
    /// The paper's parameter sweep (Fig. 9): the weighted policy for theta in [-2, 2].
    Sweep(sweep::Args),
    /// Train the U-Net on the weighted policy's labels (SPEC 8), with resumable checkpoints;
    /// `--stop-at` and `--keep-averages` for rebuilding a model chosen at a step.
    Train(train::TrainArgs),
    /// Reinforcement learning: fine-tune a student on episode length (leave-one-out policy
    /// gradient with a KL to the start), with resumable checkpoints.
    Rl(rl::Args),
    /// The learning curve: the NN policy's steps on a suite against the training samples of
    /// its checkpoints (a plot, a table, cached evaluations)
    Curve(curve::Args),
    /// Dump shuffled label samples (input, target, mask) to a safetensors file.
    Generate(train::GenerateArgs),
    /// Plot the loss curves of a training run.
    PlotLoss(train::PlotLossArgs),
    /// Show the input layers, the teacher's D' and the U-Net's prediction at one step (Figs. 10-11).
    Predict(predict::Args),
    /// Import an smp (PyTorch) U-Net state_dict into a native checkpoint folder.
    Import(model::ImportArgs),
    /// Export a checkpoint as an smp state_dict safetensors file that PyTorch loads strictly.
    Export(model::ExportArgs),
    /// Rewrite a checkpoint with its weights stored in f16 (half the file) or f32.
    Convert(model::ConvertArgs),
    /// Run a checkpoint on a batch of inputs stored in a safetensors file.
    Infer(model::InferArgs),
    /// Measure speed: `env` (generation, steps per second), `policy` (decisions per second),
    /// `generator` (label samples per second) or `unet` (training and inference, optionally
    /// against PyTorch).
    Bench(bench::Args),
}

/// Runs the subcommand `cli` names.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Map(a) => map::run(a),
        Command::Render(a) => render::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Run(a) => run::run(a),
        Command::Suite(a) => suite::run(a),
        Command::Train(a) => train::run_train(a),
        Command::Rl(a) => rl::run(a),
        Command::Curve(a) => curve::run(a),
        Command::Generate(a) => train::run_generate(a),
        Command::PlotLoss(a) => train::run_plot_loss(a),
        Command::Predict(a) => predict::run(a),
        Command::Import(a) => model::import(a),
        Command::Export(a) => model::export(a),
        Command::Convert(a) => model::convert(a),
        Command::Infer(a) => model::infer(a),
        Command::Sweep(a) => sweep::run(a),
    }
}
