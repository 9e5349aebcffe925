//! `cargo xtask bench`: speed measurements, as medians of repeated runs on one core.

use anyhow::{Context, Result, bail};
use gridnav_env::{Action, Env, Scenario, Stream, episode_rng};
use gridnav_policies::stats::median;
use rand::Rng;
use serde::Serialize;
use std::time::Instant;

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

#[derive(Serialize)]
struct EnvRow {
    scenario: String,
    generation_ms_per_map: f64,
    steps_per_second: f64,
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
    let mut rows = Vec::new();
    for scenario in [Scenario::detection(), Scenario::sweep()] {
        let name = scenario.name.clone();
        let mut env = Env::new(scenario)?;
        let mut gen_ms = Vec::with_capacity(runs);
        let mut sps = Vec::with_capacity(runs);
        for run in 0..runs {
            let t = Instant::now();
            for i in 0..args.maps {
                env.reset((run * args.maps + i) as u64)?;
            }
            gen_ms.push(t.elapsed().as_secs_f64() * 1e3 / args.maps as f64);
            // Random actions; a finished episode is replaced, and resets are timed apart.
            let mut rng = episode_rng(run as u64, Stream::Policy);
            let mut seed = 1_000_000 + run as u64 * 10_000;
            env.reset(seed)?;
            let mut stepping = 0.0;
            let mut done = 0;
            while done < args.steps {
                let t = Instant::now();
                let chunk = (args.steps - done).min(10_000);
                let mut k = 0;
                while k < chunk {
                    let a = Action::ALL[rng.random_range(0..4)];
                    let s = env.step(a)?;
                    k += 1;
                    if s.terminated || s.truncated {
                        break;
                    }
                }
                stepping += t.elapsed().as_secs_f64();
                done += k;
                if env.is_done() {
                    seed += 1;
                    env.reset(seed)?;
                }
            }
            sps.push(done as f64 / stepping);
        }
        rows.push(EnvRow {
            scenario: name,
            generation_ms_per_map: median(&gen_ms),
            steps_per_second: median(&sps),
        });
    }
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

#[derive(Serialize)]
struct PolicyRow {
    scenario: String,
    decisions_per_second: f64,
    us_per_decision: f64,
    map_update_us: f64,
    act_us: f64,
}

fn bench_policy(args: &Args) -> Result<()> {
    use gridnav_policies::{MentalMap, Policy, Weighted};
    let runs = args.runs;
    let mut rows = Vec::new();
    for scenario in [Scenario::detection(), Scenario::sweep()] {
        let name = scenario.name.clone();
        let mut map = MentalMap::new(scenario.rows, scenario.cols);
        let mut env = Env::new(scenario)?;
        let mut policy = Weighted::new(1.0);
        let (mut dps, mut upd, mut act) = (Vec::new(), Vec::new(), Vec::new());
        for run in 0..runs {
            let (mut t_update, mut t_act, mut decisions) = (0.0, 0.0, 0usize);
            let mut seed = 5_000_000 + run as u64 * 10_000;
            while decisions < args.steps / 4 {
                let first = env.reset(seed)?;
                seed += 1;
                let t = Instant::now();
                map.reset(first);
                t_update += t.elapsed().as_secs_f64();
                loop {
                    let t = Instant::now();
                    let a = policy.act(&map);
                    t_act += t.elapsed().as_secs_f64();
                    decisions += 1;
                    let step = env.step(a)?;
                    let done = step.terminated || step.truncated;
                    let t = Instant::now();
                    map.update(step.observation);
                    t_update += t.elapsed().as_secs_f64();
                    if done {
                        break;
                    }
                }
            }
            let total = t_update + t_act;
            dps.push(decisions as f64 / total);
            upd.push(t_update * 1e6 / decisions as f64);
            act.push(t_act * 1e6 / decisions as f64);
        }
        let d = median(&dps);
        rows.push(PolicyRow {
            scenario: name,
            decisions_per_second: d,
            us_per_decision: 1e6 / d,
            map_update_us: median(&upd),
            act_us: median(&act),
        });
    }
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

/// One `bench unet` measurement, in milliseconds per sample by batch size.
#[derive(Serialize, serde::Deserialize)]
struct UnetBench {
    backend: String,
    threads: usize,
    /// The CPU's model name (absent in PyTorch's line: the same machine).
    #[serde(default)]
    cpu: String,
    /// The instruction set gridnav's GEMMs dispatch to (absent in PyTorch's line).
    #[serde(default)]
    simd: String,
    train: std::collections::BTreeMap<usize, f64>,
    infer: std::collections::BTreeMap<usize, f64>,
    /// With `--compare-inference`: inference on the training forward pass, timed in turn with
    /// `infer`.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    infer_training_path: std::collections::BTreeMap<usize, f64>,
}

/// `bench unet --json` with `--compare-torch`: ours, PyTorch's (absent without torch) and
/// gridnav's time over PyTorch's per configuration.
#[derive(Serialize)]
struct UnetComparison<'a> {
    #[serde(flatten)]
    ours: &'a UnetBench,
    torch: Option<&'a UnetBench>,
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
fn time_torch(args: &Args) -> Option<UnetBench> {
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
        Ok(out) if out.status.success() => match serde_json::from_slice::<UnetBench>(&out.stdout) {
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

/// Times our model: training steps and eval-mode inference, ms per sample by batch size.
fn time_unet(args: &Args) -> Result<UnetBench> {
    use gridnav_unet::burn::optim::{AdamConfig, GradientsParams};
    use gridnav_unet::burn::prelude::*;
    use gridnav_unet::gemm_conv::InferencePath;
    use gridnav_unet::{UnetConfig, masked_rmse};
    let steps = args.unet_steps.max(1);
    let base = args.backend.device("bench unet")?;
    let on_cpu = gridnav_unet::is_cpu_device(&base);
    let threads = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    let inputs = |b: usize, device: &Device| {
        // Deterministic inputs shaped like mental-map layers (scripts/bench_torch.py makes
        // the same ones).
        let n = b * gridnav_policies::INPUT_CHANNELS * 64 * 64;
        let x: Vec<f32> = (0..n).map(|i| ((i * 2654435761) % 5) as f32 * 0.25).collect();
        let t: Vec<f32> = (0..b * 4096)
            .map(|i| ((i * 40503) % 101) as f32 / 100.0)
            .collect();
        let m: Vec<f32> = (0..b * 4096)
            .map(|i| ((i * 7919) % 10 < 7) as u8 as f32)
            .collect();
        let t4 = |v: Vec<f32>, c: usize| Tensor::<4>::from_data(TensorData::new(v, [b, c, 64, 64]), device);
        (t4(x, gridnav_policies::INPUT_CHANNELS), t4(t, 1), t4(m, 1))
    };
    let mut train = std::collections::BTreeMap::new();
    for &b in &args.batches {
        let device = base.clone().autodiff();
        let mut model = UnetConfig::new().init(&device);
        // The optimizer `train` uses (the fused Adam on a CPU, burn's on a GPU); `--burn-adam`
        // times burn's own Adam on a CPU too.
        let mut optim = if args.burn_adam || !on_cpu {
            AdamConfig::new().init()
        } else {
            gridnav_trainer::FusedAdam::default().init()
        };
        let (x, t, m) = inputs(b, &device);
        let mut times = Vec::new();
        for k in 0..=steps {
            let start = Instant::now();
            let loss = masked_rmse(model.forward(x.clone()), t.clone(), m.clone());
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(1e-3, model, grads);
            // Wait for the step's results before stopping the clock.
            let _ = model.encoder.conv1.weight.val().into_data();
            if k > 0 {
                times.push(start.elapsed().as_secs_f64() * 1e3 / b as f64);
            }
        }
        train.insert(b, median(&times));
    }
    let mut infer = std::collections::BTreeMap::new();
    let mut infer_training_path = std::collections::BTreeMap::new();
    let real_inputs = match &args.inputs {
        Some(path) => {
            let mut t = gridnav_unet::weights::read_f32_tensors(path)?;
            let (shape, values) = t
                .remove("input")
                .with_context(|| format!("{} has no f32 tensor `input`", path.display()))?;
            Some((shape, values))
        }
        None => None,
    };
    for &b in &args.infer_batches {
        let model = match &args.checkpoint {
            Some(dir) => gridnav_unet::checkpoint::load(dir, &base)?.0,
            None => UnetConfig::new().init(&base),
        };
        let model = if args.unfolded {
            model
        } else {
            model.fold_batch_norm()
        };
        let x = match &real_inputs {
            Some((shape, values)) => {
                if shape.len() != 4 || shape[0] < b {
                    bail!("--inputs holds {shape:?}: fewer than {b} samples of [6, H, W]");
                }
                let per = shape[1..].iter().product::<usize>();
                Tensor::<4>::from_data(
                    TensorData::new(values[..b * per].to_vec(), [b, shape[1], shape[2], shape[3]]),
                    &base,
                )
            }
            None => inputs(b, &base).0,
        };
        let paths: &[InferencePath] = if args.compare_inference {
            &[InferencePath::Fast, InferencePath::Training]
        } else {
            &[InferencePath::Fast]
        };
        let mut times = vec![Vec::new(); paths.len()];
        for k in 0..=steps {
            for (path, times) in paths.iter().zip(&mut times) {
                gridnav_unet::gemm_conv::set_inference_path(*path);
                let start = Instant::now();
                let _ = model.forward(x.clone()).into_data();
                if k > 0 {
                    times.push(start.elapsed().as_secs_f64() * 1e3 / b as f64);
                }
            }
        }
        gridnav_unet::gemm_conv::set_inference_path(InferencePath::Fast);
        infer.insert(b, median(&times[0]));
        if let Some(training) = times.get(1) {
            infer_training_path.insert(b, median(training));
        }
    }
    Ok(UnetBench {
        backend: args.backend.describe(),
        threads,
        cpu: crate::util::cpu_model(),
        simd: gridnav_unet::gemm_conv::simd_level().into(),
        train,
        infer,
        infer_training_path,
    })
}

/// Samples per second of the threaded stream (`Generator`, as `train` starts it) with each
/// worker count of `--workers`: the median of `--runs` runs of `--steps / 20` samples, after
/// the shuffle buffer's fill (not timed).
fn bench_stream(args: &Args) -> Result<()> {
    let mut rows = Vec::new();
    for &workers in &args.workers {
        let config = gridnav_generator::GeneratorConfig {
            workers,
            ..gridnav_generator::GeneratorConfig::default()
        };
        let n = (args.steps / 20).max(100);
        let mut rates = Vec::new();
        for run in 0..args.runs {
            let mut generator = gridnav_generator::Generator::start(&gridnav_generator::GeneratorConfig {
                seed: run as u64,
                ..config.clone()
            })?;
            for _ in 0..config.shuffle_buffer {
                generator.next_sample()?;
            }
            let t = Instant::now();
            for _ in 0..n {
                generator.next_sample()?;
            }
            rates.push(n as f64 / t.elapsed().as_secs_f64());
        }
        rows.push(serde_json::json!({"workers": workers, "samples_per_second": median(&rates)}));
    }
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
                r["workers"],
                r["samples_per_second"].as_f64().unwrap_or(0.0)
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
    let config = gridnav_generator::GeneratorConfig::default();
    let mut rates = Vec::new();
    for run in 0..runs {
        let mut source = gridnav_generator::LabelSource::new(&config, run)?;
        let n = (args.steps / 20).max(100);
        let t = Instant::now();
        for _ in 0..n {
            source.next_sample()?;
        }
        rates.push(n as f64 / t.elapsed().as_secs_f64());
    }
    let rate = median(&rates);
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
