//! `cargo xtask bench`: speed measurements, as medians of repeated runs on one core.

use anyhow::Result;
use gridnav_trainer::speed::report::{self, UnetComparison};
use gridnav_trainer::speed::{self, UnetSpeedConfig};

/// What to measure.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Target {
    /// Map generation time and random-action steps per second (line of sight and detection
    /// included), alone and with the mental map updated, and random waypoint actions per
    /// second, on every rung of the ladder and `sweep`.
    Env,
    /// Decisions per second of the weighted policy (theta = 1): mental-map update, both
    /// BFS distance maps and the action choice, environment step excluded.
    Policy,
    /// Label samples per second: one teacher on one core (no threads, no shuffle), or with
    /// `--workers` the whole threaded stream that `train` consumes (workers, queues, shuffle
    /// buffer), for sizing the workers against a fast device's training step.
    Generator,
    /// U-Net milliseconds per sample: training steps (forward, masked RMSE, backward, Adam)
    /// and eval-mode inference.
    Unet,
}

/// Arguments of `bench`.
#[derive(clap::Args)]
pub struct Args {
    /// What to measure.
    target: Target,
    /// Repetitions; the median is reported.
    #[arg(long, default_value_t = 7, value_parser = at_least_one())]
    runs: usize,
    /// Maps generated per run.
    #[arg(long, default_value_t = 200, value_parser = at_least_one())]
    maps: usize,
    /// Environment steps per run.
    #[arg(long, default_value_t = 200_000, value_parser = at_least_one())]
    steps: usize,
    /// Print a JSON summary instead of a table.
    #[arg(long)]
    json: bool,
    /// unet: training batch sizes to time.
    #[arg(long, value_delimiter = ',', default_value = "1,8,32", value_parser = at_least_one())]
    batches: Vec<usize>,
    /// unet: inference batch sizes to time.
    #[arg(long, value_delimiter = ',', default_value = "1,32", value_parser = at_least_one())]
    infer_batches: Vec<usize>,
    /// unet: timed steps per configuration (after one warm-up step); the median is reported.
    #[arg(long, default_value_t = 5, value_parser = at_least_one())]
    unet_steps: usize,
    /// unet: where the U-Net runs.
    #[command(flatten)]
    backend: crate::backend::BackendArgs,
    /// unet: also time PyTorch's smp U-Net (scripts/bench_torch.py) right before ours, with
    /// the same inputs, batch sizes, steps and thread count, and print the ratios. Without an
    /// importable torch and segmentation_models_pytorch it says so and times ours alone.
    #[arg(long)]
    compare_torch: bool,
    /// unet: time inference of the plain model instead of the one with its BatchNorms folded
    /// into the convolutions (`Unet::fold_batch_norm`), which `eval`, `predict` and `infer`
    /// run.
    #[arg(long)]
    unfolded: bool,
    /// unet: time inference on two paths, step by step in turn: the default (transformed
    /// filters cached, the ReLU and residual fused into the convolutions) and the training
    /// forward pass (filters transformed on every call, nothing fused), and print both with
    /// their ratio.
    #[arg(long)]
    compare_inference: bool,
    /// unet: time training steps and inference with two Winograd tiles, step by step in
    /// turn: the default (F(4x4, 3x3) where it applies) and F(2x2, 3x3) wherever Winograd
    /// runs (what training ran before F(4x4, 3x3)), and print both with their ratio.
    #[arg(long)]
    compare_tiles: bool,
    /// unet: time training steps with burn's Adam instead of gridnav's fused Adam (which is
    /// what `train` uses).
    #[arg(long)]
    burn_adam: bool,
    /// unet: time inference of this checkpoint's weights (e.g. checkpoints/unet) instead of
    /// freshly initialised ones.
    #[arg(long)]
    checkpoint: Option<std::path::PathBuf>,
    /// unet: time inference on the `input` tensor of this safetensors file (e.g. label samples
    /// from `generate`, which are real mental-map layers; its first B samples for batch B)
    /// instead of synthetic inputs.
    #[arg(long)]
    inputs: Option<std::path::PathBuf>,
    /// generator: time the threaded label stream with each of these worker counts (e.g.
    /// 1,2,4,16) instead of one bare teacher.
    #[arg(long, value_delimiter = ',')]
    workers: Vec<usize>,
    /// unet: the Python interpreter for --compare-torch.
    #[arg(long, env = "GRIDNAV_PYTHON", default_value = "python3")]
    python: std::path::PathBuf,
}

/// Counts and batch sizes of at least 1 (a batch of 0 has nothing to time).
fn at_least_one() -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::new().range(1..)
}

pub fn run(args: Args) -> Result<()> {
    match args.target {
        Target::Env => bench_env(&args),
        Target::Policy => bench_policy(&args),
        Target::Unet => bench_unet(&args),
        Target::Generator => bench_generator(&args),
    }
}

fn bench_env(args: &Args) -> Result<()> {
    let rows = speed::env_speed(args.runs, args.maps, args.steps)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        print!("{}", report::env_table(&rows, args.runs, args.maps, args.steps));
    }
    Ok(())
}

fn bench_policy(args: &Args) -> Result<()> {
    let rows = speed::policy_speed(args.runs, args.steps / 4)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        print!("{}", report::policy_table(&rows, args.runs, args.steps / 4));
    }
    Ok(())
}

fn bench_unet(args: &Args) -> Result<()> {
    let config = UnetSpeedConfig {
        train_batches: args.batches.clone(),
        infer_batches: args.infer_batches.clone(),
        steps: args.unet_steps,
        burn_adam: args.burn_adam,
        unfolded: args.unfolded,
        compare_inference: args.compare_inference,
        compare_tiles: args.compare_tiles,
        checkpoint: args.checkpoint.clone(),
        inputs: args.inputs.clone(),
    };
    let torch = if args.compare_torch {
        let script = crate::util::project_root().join("scripts/bench_torch.py");
        let threads = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
        report::torch_speed(&args.python, &script, &config, threads)
            .inspect_err(|reason| eprintln!("no PyTorch comparison ({reason}); timing gridnav alone"))
            .ok()
    } else {
        None
    };
    let device = args.backend.device("bench unet")?;
    let ours = speed::unet_speed(&config, &device, args.backend.describe(), speed::cpu_model())?;
    let comparison = UnetComparison::new(&ours, torch.as_ref());
    if args.json && args.compare_torch {
        println!("{}", serde_json::to_string(&comparison)?);
    } else if args.json {
        println!("{}", serde_json::to_string(&ours)?);
    } else {
        print!("{}", comparison.table(args.unet_steps.max(1)));
    }
    Ok(())
}

/// Samples per second of the threaded stream (`Generator`, as `train` starts it) with each
/// worker count of `--workers`: the median of `--runs` runs of `--steps / 20` samples, after
/// the shuffle buffer's fill (not timed).
fn bench_stream(args: &Args) -> Result<()> {
    let rows = speed::stream_speed(&args.workers, args.runs, (args.steps / 20).max(100))?;
    let cpu = speed::cpu_model();
    if args.json {
        println!(
            "{}",
            serde_json::json!({"stream": rows, "runs": args.runs, "cpu": cpu})
        );
    } else {
        print!("{}", report::stream_table(&rows, args.runs, &cpu));
    }
    Ok(())
}

fn bench_generator(args: &Args) -> Result<()> {
    if args.workers.contains(&0) {
        anyhow::bail!("--workers must list worker counts of at least 1, e.g. 1,2,4");
    }
    if !args.workers.is_empty() {
        return bench_stream(args);
    }
    let rate = speed::generator_speed(args.runs, (args.steps / 20).max(100))?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({"samples_per_second": rate, "runs": args.runs})
        );
    } else {
        print!("{}", report::generator_line(rate, args.runs));
    }
    Ok(())
}
