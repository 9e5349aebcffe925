//! `cargo xtask bench`: speed measurements, as medians of repeated runs on one core.

use anyhow::Result;
use gridnav_trainer::speed::{self, UnetSpeed, UnetSpeedConfig};
use serde::Serialize;

/// What to measure.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Target {
    /// Map generation time and random-action steps per second (line of sight and detection
    /// included).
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
    #[arg(long, default_value_t = 7)]
    runs: usize,
    /// Maps generated per run.
    #[arg(long, default_value_t = 200)]
    maps: usize,
    /// Environment steps per run.
    #[arg(long, default_value_t = 200_000)]
    steps: usize,
    /// Print a JSON summary instead of a table.
    #[arg(long)]
    json: bool,
    /// unet: training batch sizes to time.
    #[arg(long, value_delimiter = ',', default_value = "1,8,32")]
    batches: Vec<usize>,
    /// unet: inference batch sizes to time.
    #[arg(long, value_delimiter = ',', default_value = "1,32")]
    infer_batches: Vec<usize>,
    /// unet: timed steps per configuration (after one warm-up step); the median is reported.
    #[arg(long, default_value_t = 5)]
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
    /// unet: time inference on two paths, step by step in turn: the default (F(4x4, 3x3)
    /// where it applies, transformed filters cached) and the training forward pass (F(2x2,
    /// 3x3), filters transformed on every call, the inference path before F(4x4, 3x3)), and
    /// print both with their ratio.
    #[arg(long)]
    compare_inference: bool,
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

impl Args {
    /// Every count must be at least 1 (a batch of 0 has nothing to time).
    fn validate(&self) -> Result<()> {
        for (flag, value) in [
            ("--runs", self.runs),
            ("--maps", self.maps),
            ("--steps", self.steps),
            ("--unet-steps", self.unet_steps),
        ] {
            if value == 0 {
                anyhow::bail!("{flag} must be at least 1");
            }
        }
        for (flag, sizes) in [
            ("--batches", &self.batches),
            ("--infer-batches", &self.infer_batches),
        ] {
            if sizes.is_empty() || sizes.contains(&0) {
                anyhow::bail!("{flag} must list batch sizes of at least 1, e.g. 1,8,32");
            }
        }
        Ok(())
    }
}

pub fn run(args: Args) -> Result<()> {
    args.validate()?;
    match args.target {
        Target::Env => bench_env(&args),
        Target::Policy => bench_policy(&args),
        Target::Unet => bench_unet(&args),
        Target::Generator => bench_generator(&args),
    }
}

fn bench_env(args: &Args) -> Result<()> {
    let runs = args.runs;
    let rows = speed::env_speed(runs, args.maps, args.steps)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        println!(
            "bench env: median of {runs} runs, {} maps and {} random-action steps per run, one thread",
            args.maps, args.steps
        );
        println!(
            "{:<10} {:>18} {:>18}",
            "scenario", "generation ms/map", "steps per second"
        );
        for r in &rows {
            println!(
                "{:<10} {:>18.3} {:>18.0}",
                r.scenario, r.generation_ms_per_map, r.steps_per_second
            );
        }
    }
    Ok(())
}

fn bench_policy(args: &Args) -> Result<()> {
    let runs = args.runs;
    let rows = speed::policy_speed(runs, args.steps / 4)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        println!(
            "bench policy: weighted theta = 1, median of {runs} runs of {} decisions, one thread",
            args.steps / 4
        );
        println!(
            "{:<10} {:>18} {:>14} {:>16} {:>10}",
            "scenario", "decisions/second", "us/decision", "map update us", "act us"
        );
        for r in &rows {
            println!(
                "{:<10} {:>18.0} {:>14.1} {:>16.1} {:>10.1}",
                r.scenario, r.decisions_per_second, r.us_per_decision, r.map_update_us, r.act_us
            );
        }
    }
    Ok(())
}

/// `bench unet --json` with `--compare-torch`: ours, PyTorch's (absent without torch) and
/// gridnav's time over PyTorch's per configuration.
#[derive(Serialize)]
struct UnetComparison<'a> {
    #[serde(flatten)]
    ours: &'a UnetSpeed,
    torch: Option<&'a UnetSpeed>,
    ratio: Option<UnetRatios>,
}

/// Our milliseconds per sample over PyTorch's, by batch size.
#[derive(Serialize)]
struct UnetRatios {
    train: std::collections::BTreeMap<usize, f64>,
    infer: std::collections::BTreeMap<usize, f64>,
}

fn bench_unet(args: &Args) -> Result<()> {
    let torch = if args.compare_torch {
        time_torch(args)
    } else {
        None
    };
    let ours = time_unet(args)?;
    let ratio = torch.as_ref().map(|t| {
        let over = |a: &std::collections::BTreeMap<usize, f64>,
                    b: &std::collections::BTreeMap<usize, f64>| {
            a.iter()
                .filter_map(|(k, v)| b.get(k).map(|w| (*k, v / w)))
                .collect()
        };
        UnetRatios {
            train: over(&ours.train, &t.train),
            infer: over(&ours.infer, &t.infer),
        }
    });
    if args.json {
        if args.compare_torch {
            let all = UnetComparison {
                ours: &ours,
                torch: torch.as_ref(),
                ratio,
            };
            println!("{}", serde_json::to_string(&all)?);
        } else {
            println!("{}", serde_json::to_string(&ours)?);
        }
        return Ok(());
    }
    let steps = args.unet_steps.max(1);
    println!(
        "bench unet: {} backend, {} threads, median of {steps} steps after a warm-up, ms per sample",
        ours.backend, ours.threads
    );
    println!("CPU: {}, GEMM kernels: {}", ours.cpu, ours.simd);
    let row = |what: &str, b: usize, ms: f64, theirs: Option<f64>| match theirs {
        Some(t) => println!(
            "{what} batch {b:>3}: {ms:>8.1} ms/sample   PyTorch {t:>7.1}   ratio {:>5.2}",
            ms / t
        ),
        None => println!("{what} batch {b:>3}: {ms:>8.1} ms/sample"),
    };
    if let Some(t) = &torch {
        println!("PyTorch: {}, {} threads, timed just before", t.backend, t.threads);
    }
    for (b, ms) in &ours.train {
        row(
            "train",
            *b,
            *ms,
            torch.as_ref().and_then(|t| t.train.get(b).copied()),
        );
    }
    for (b, ms) in &ours.infer {
        row(
            "infer",
            *b,
            *ms,
            torch.as_ref().and_then(|t| t.infer.get(b).copied()),
        );
        if let Some(mb) = ours.filter_cache_mb.get(b) {
            println!("      transformed filters kept: {mb:.0} MB");
        }
        if let Some(before) = ours.infer_training_path.get(b) {
            println!(
                "      training path: {before:>8.1} ms/sample   default / training path {:>5.2}",
                ms / before
            );
        }
    }
    println!("train = forward, masked RMSE, backward, Adam; infer = eval-mode forward");
    Ok(())
}

/// PyTorch's timings from `scripts/bench_torch.py`, or `None` (said on stderr) where the
/// interpreter, torch or segmentation_models_pytorch is missing or the script fails.
fn time_torch(args: &Args) -> Option<UnetSpeed> {
    let script = crate::util::project_root().join("scripts/bench_torch.py");
    let list = |v: &[usize]| v.iter().map(usize::to_string).collect::<Vec<_>>().join(",");
    let threads = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    let output = std::process::Command::new(&args.python)
        .arg(&script)
        .args(["--batches", &list(&args.batches)])
        .args(["--infer-batches", &list(&args.infer_batches)])
        .args(["--steps", &args.unet_steps.max(1).to_string()])
        .args(["--threads", &threads.to_string()])
        .output();
    let reason = match output {
        Err(e) => format!("cannot run {}: {e}", args.python.display()),
        Ok(out) if out.status.success() => match serde_json::from_slice::<UnetSpeed>(&out.stdout) {
            Ok(b) => return Some(b),
            Err(e) => format!("{} printed no timings: {e}", script.display()),
        },
        Ok(out) => String::from_utf8_lossy(&out.stderr)
            .lines()
            .last()
            .unwrap_or("the script failed")
            .to_owned(),
    };
    eprintln!("no PyTorch comparison ({reason}); timing gridnav alone");
    None
}

/// Times our model through [`speed::unet_speed`].
fn time_unet(args: &Args) -> Result<UnetSpeed> {
    let device = args.backend.device("bench unet")?;
    let config = UnetSpeedConfig {
        train_batches: args.batches.clone(),
        infer_batches: args.infer_batches.clone(),
        steps: args.unet_steps,
        burn_adam: args.burn_adam,
        unfolded: args.unfolded,
        compare_inference: args.compare_inference,
        checkpoint: args.checkpoint.clone(),
        inputs: args.inputs.clone(),
    };
    let cpu = crate::util::cpu_model();
    Ok(speed::unet_speed(&config, &device, args.backend.describe(), cpu)?)
}

/// Samples per second of the threaded stream (`Generator`, as `train` starts it) with each
/// worker count of `--workers`: the median of `--runs` runs of `--steps / 20` samples, after
/// the shuffle buffer's fill (not timed).
fn bench_stream(args: &Args) -> Result<()> {
    let rows = speed::stream_speed(&args.workers, args.runs, (args.steps / 20).max(100))?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({"stream": rows, "runs": args.runs, "cpu": crate::util::cpu_model()})
        );
    } else {
        println!(
            "bench generator: the threaded label stream (teachers, queues, shuffle buffer), {}, median of {} runs",
            crate::util::cpu_model(),
            args.runs
        );
        for r in &rows {
            println!(
                "{:>3} workers: {:>8.0} samples per second",
                r.workers, r.samples_per_second
            );
        }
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
    let runs = args.runs;
    let rate = speed::generator_speed(runs, (args.steps / 20).max(100))?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({"samples_per_second": rate, "runs": runs})
        );
    } else {
        println!(
            "bench generator: one teacher (weighted theta = 1) on detection episodes, one thread, median of {runs} runs"
        );
        println!("{rate:.0} samples per second (input layers, D' and mask, then the teacher's step)");
    }
    Ok(())
}
