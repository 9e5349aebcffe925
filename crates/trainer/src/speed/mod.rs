//! Speed measurements of the pipeline's parts, each the median of repeated runs: the
//! environment, the teacher's decisions, the label stream and the U-Net. `cargo xtask bench`
//! prints them; BENCHMARKS.md quotes them with the CPU that made them.

pub mod report;

/// The CPU's model name as the OS reports it (`model name` in /proc/cpuinfo), for naming the
/// machine beside a speed figure; "unknown CPU" where it cannot be read.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, name)| name.trim().to_owned())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

use gridnav_env::{Action, Env, EnvError, Scenario, Stream, episode_rng};
use gridnav_generator::{Generator, GeneratorConfig, GeneratorError, LabelSource};
use gridnav_policies::median;
use gridnav_policies::{INPUT_CHANNELS, MentalMap, Policy, WAYPOINT_ACTIONS, Waypoint, Waypoints, Weighted};
use gridnav_unet::UnetError;
use gridnav_unet::burn::prelude::*;
use gridnav_unet::burn::tensor::TensorData;
use gridnav_unet::{InferencePath, WinogradTiles, set_inference_path, set_winograd_tiles, simd_level};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

/// Why a measurement could not run.
#[derive(Debug, thiserror::Error)]
pub enum SpeedError {
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The label stream failed.
    #[error(transparent)]
    Generator(#[from] GeneratorError),
    /// The model could not be loaded.
    #[error(transparent)]
    Model(#[from] UnetError),
    /// An input file does not hold what the measurement needs.
    #[error("{0}")]
    Input(String),
}

/// One scenario's environment speed.
#[derive(Clone, Debug, Serialize)]
pub struct EnvSpeed {
    /// The scenario's name.
    pub scenario: String,
    /// Milliseconds per generated map.
    pub generation_ms_per_map: f64,
    /// Random-action steps per second (line of sight and detection included, resets not).
    pub steps_per_second: f64,
    /// The same with the mental map updated after every step: what the Python adapters'
    /// observation costs in Rust.
    pub observed_steps_per_second: f64,
    /// Random waypoint actions per second (each walked to its end, the mental map updated).
    pub waypoints_per_second: f64,
    /// Environment steps per waypoint action, on average.
    pub steps_per_waypoint: f64,
}

/// The timed loop of [`env_speed`]: `steps` environment steps (or more, for the waypoint
/// actions' last walk) by `act`, which takes one action and returns the environment steps it
/// took; a finished episode is replaced by the next seed, its reset not timed. Returns the
/// seconds spent acting and the actions and steps taken.
fn time_actions(
    env: &mut Env,
    map: &mut MentalMap,
    mut seed: u64,
    steps: usize,
    mut act: impl FnMut(&mut Env, &mut MentalMap) -> Result<usize, EnvError>,
) -> Result<(f64, usize, usize), EnvError> {
    map.reset(env.reset(seed)?);
    let (mut seconds, mut actions, mut done) = (0.0, 0, 0);
    while done < steps {
        let t = Instant::now();
        let chunk_end = (done + 10_000).min(steps);
        while done < chunk_end && !env.is_done() {
            done += act(env, map)?;
            actions += 1;
        }
        seconds += t.elapsed().as_secs_f64();
        if env.is_done() {
            seed += 1;
            map.reset(env.reset(seed)?);
        }
    }
    Ok((seconds, actions, done))
}

/// Map generation and random actions on every rung of the ladder and `sweep`, one thread:
/// per run, `maps` maps generated, then `steps` random step actions on the environment
/// alone, the same with the mental map updated, and random waypoint actions up to `steps`
/// environment steps (a finished episode is replaced; resets are timed apart). Medians of
/// `runs` runs.
pub fn env_speed(runs: usize, maps: usize, steps: usize) -> Result<Vec<EnvSpeed>, SpeedError> {
    let mut rows = Vec::new();
    let names = Scenario::LADDER.into_iter().chain(["sweep"]);
    for scenario in names.map(|n| Scenario::builtin(n).expect("a built-in name")) {
        let name = scenario.name.clone();
        let mut map = MentalMap::new(scenario.rows, scenario.cols);
        let mut env = Env::new(scenario)?;
        let mut waypoints = Waypoints::new();
        let (mut gen_ms, mut sps, mut observed, mut wps, mut per) = (vec![], vec![], vec![], vec![], vec![]);
        for run in 0..runs {
            let t = Instant::now();
            for i in 0..maps {
                env.reset((run * maps + i) as u64)?;
            }
            gen_ms.push(t.elapsed().as_secs_f64() * 1e3 / maps.max(1) as f64);
            let seed = 1_000_000 + run as u64 * 10_000;
            let mut rng = episode_rng(run as u64, Stream::Policy);
            let (s, _, n) = time_actions(&mut env, &mut map, seed, steps, |env, _| {
                env.step(Action::ALL[rng.random_range(0..4)])?;
                Ok(1)
            })?;
            sps.push(n as f64 / s);
            let (s, _, n) = time_actions(&mut env, &mut map, seed, steps, |env, map| {
                let step = env.step(Action::ALL[rng.random_range(0..4)])?;
                map.update(step.observation);
                Ok(1)
            })?;
            observed.push(n as f64 / s);
            let (s, k, n) = time_actions(&mut env, &mut map, seed, steps, |env, map| {
                let w = Waypoint::ALL[rng.random_range(0..WAYPOINT_ACTIONS)];
                Ok(waypoints.walk(env, map, w)?.steps)
            })?;
            wps.push(k as f64 / s);
            per.push(n as f64 / k as f64);
        }
        rows.push(EnvSpeed {
            scenario: name,
            generation_ms_per_map: median(&gen_ms),
            steps_per_second: median(&sps),
            observed_steps_per_second: median(&observed),
            waypoints_per_second: median(&wps),
            steps_per_waypoint: median(&per),
        });
    }
    Ok(rows)
}

/// One scenario's speed of the teacher's decisions.
#[derive(Clone, Debug, Serialize)]
pub struct PolicySpeed {
    /// The scenario's name.
    pub scenario: String,
    /// Decisions per second (mental-map update and action choice).
    pub decisions_per_second: f64,
    /// Microseconds per decision.
    pub us_per_decision: f64,
    /// Of it, the mental-map update.
    pub map_update_us: f64,
    /// Of it, the action choice (both BFS distance maps and the argmax).
    pub act_us: f64,
}

/// Decisions of the weighted policy (theta = 1) on the detection and sweep scenarios, one
/// thread, the environment's step excluded: medians of `runs` runs of at least `decisions`
/// decisions each.
pub fn policy_speed(runs: usize, decisions: usize) -> Result<Vec<PolicySpeed>, SpeedError> {
    let mut rows = Vec::new();
    for scenario in [Scenario::detection(), Scenario::sweep()] {
        let name = scenario.name.clone();
        let mut map = MentalMap::new(scenario.rows, scenario.cols);
        let mut env = Env::new(scenario)?;
        let mut policy = Weighted::new(1.0);
        let (mut dps, mut upd, mut act) = (Vec::new(), Vec::new(), Vec::new());
        for run in 0..runs {
            let (mut t_update, mut t_act, mut made) = (0.0, 0.0, 0usize);
            let mut seed = 5_000_000 + run as u64 * 10_000;
            while made < decisions {
                let first = env.reset(seed)?;
                seed += 1;
                let t = Instant::now();
                map.reset(first);
                t_update += t.elapsed().as_secs_f64();
                loop {
                    let t = Instant::now();
                    let a = policy.act(&map);
                    t_act += t.elapsed().as_secs_f64();
                    made += 1;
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
            dps.push(made as f64 / (t_update + t_act));
            upd.push(t_update * 1e6 / made as f64);
            act.push(t_act * 1e6 / made as f64);
        }
        let d = median(&dps);
        rows.push(PolicySpeed {
            scenario: name,
            decisions_per_second: d,
            us_per_decision: 1e6 / d,
            map_update_us: median(&upd),
            act_us: median(&act),
        });
    }
    Ok(rows)
}

/// Label samples per second of one bare teacher (the default generator's, no threads, no
/// shuffle): the median of `runs` runs of `samples` samples.
pub fn generator_speed(runs: usize, samples: usize) -> Result<f64, SpeedError> {
    let config = GeneratorConfig::default();
    let mut rates = Vec::new();
    for run in 0..runs {
        let mut source = LabelSource::new(&config, run)?;
        let t = Instant::now();
        for _ in 0..samples {
            source.next_sample()?;
        }
        rates.push(samples as f64 / t.elapsed().as_secs_f64());
    }
    Ok(median(&rates))
}

/// The threaded label stream's speed with one worker count.
#[derive(Clone, Debug, Serialize)]
pub struct StreamSpeed {
    /// Label workers.
    pub workers: usize,
    /// Samples per second out of the shuffle buffer.
    pub samples_per_second: f64,
}

/// Samples per second of the threaded stream (`Generator`, as `train` starts it) with each
/// of `workers`: the median of `runs` runs of `samples` samples after the shuffle buffer's
/// fill (not timed).
pub fn stream_speed(workers: &[usize], runs: usize, samples: usize) -> Result<Vec<StreamSpeed>, SpeedError> {
    let mut rows = Vec::new();
    for &workers in workers {
        let config = GeneratorConfig {
            workers,
            ..GeneratorConfig::default()
        };
        let mut rates = Vec::new();
        for run in 0..runs {
            let mut generator = Generator::start(&GeneratorConfig {
                seed: run as u64,
                ..config.clone()
            })?;
            for _ in 0..config.shuffle_buffer {
                generator.next_sample()?;
            }
            let t = Instant::now();
            for _ in 0..samples {
                generator.next_sample()?;
            }
            rates.push(samples as f64 / t.elapsed().as_secs_f64());
        }
        rows.push(StreamSpeed {
            workers,
            samples_per_second: median(&rates),
        });
    }
    Ok(rows)
}

/// What [`unet_speed`] times.
#[derive(Clone, Debug)]
pub struct UnetSpeedConfig {
    /// Training batch sizes.
    pub train_batches: Vec<usize>,
    /// Inference batch sizes.
    pub infer_batches: Vec<usize>,
    /// Timed steps per configuration, after one warm-up step.
    pub steps: usize,
    /// Train with burn's Adam instead of the fused one `train` uses on a CPU.
    pub burn_adam: bool,
    /// Infer with the plain model instead of the folded one that `eval` runs.
    pub unfolded: bool,
    /// Also time inference on the training forward pass ([`InferencePath::Training`]), step
    /// by step in turn with the default path.
    pub compare_inference: bool,
    /// Also time training steps and inference with F(2x2, 3x3) wherever Winograd runs
    /// ([`WinogradTiles::Small`]: the convolutions before F(4x4, 3x3) trained), step by step
    /// in turn with the default tiles.
    pub compare_tiles: bool,
    /// Infer with this checkpoint's weights instead of fresh ones.
    pub checkpoint: Option<PathBuf>,
    /// Infer on the `input` tensor of this safetensors file instead of synthetic inputs.
    pub inputs: Option<PathBuf>,
}

impl Default for UnetSpeedConfig {
    fn default() -> Self {
        Self {
            train_batches: vec![1, 8, 32],
            infer_batches: vec![1, 32],
            steps: 5,
            burn_adam: false,
            unfolded: false,
            compare_inference: false,
            compare_tiles: false,
            checkpoint: None,
            inputs: None,
        }
    }
}

/// The U-Net's milliseconds per sample by batch size.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct UnetSpeed {
    /// The backend, as a report names it.
    pub backend: String,
    /// Threads available.
    pub threads: usize,
    /// The CPU's model name (absent in PyTorch's line: the same machine).
    #[serde(default)]
    pub cpu: String,
    /// The instruction set gridnav's GEMMs dispatch to (absent in PyTorch's line).
    #[serde(default)]
    pub simd: String,
    /// Training steps (forward, masked RMSE, backward, Adam).
    pub train: BTreeMap<usize, f64>,
    /// Eval-mode forward passes.
    pub infer: BTreeMap<usize, f64>,
    /// With [`UnetSpeedConfig::compare_inference`]: the training forward pass, timed in turn
    /// with `infer`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub infer_training_path: BTreeMap<usize, f64>,
    /// With [`UnetSpeedConfig::compare_tiles`]: training steps with F(2x2, 3x3) wherever
    /// Winograd runs, timed in turn with `train`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub train_small_tiles: BTreeMap<usize, f64>,
    /// With [`UnetSpeedConfig::compare_tiles`]: inference with F(2x2, 3x3) wherever Winograd
    /// runs, timed in turn with `infer`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub infer_small_tiles: BTreeMap<usize, f64>,
    /// The megabytes of transformed filters the folded model held after its inference runs
    /// at each batch size ([`gridnav_unet::FilterCache`]).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub filter_cache_mb: BTreeMap<usize, f64>,
}

/// Deterministic inputs shaped like mental-map layers, a target and a mask, of batch `b` at
/// 64 x 64 (`scripts/bench_torch.py` makes the same ones): `[b, 6, 64, 64]`, `[b, 1, 64, 64]`
/// twice.
fn synthetic_batch(b: usize, device: &Device) -> (Tensor<4>, Tensor<4>, Tensor<4>) {
    let n = b * INPUT_CHANNELS * 64 * 64;
    let x: Vec<f32> = (0..n).map(|i| ((i * 2654435761) % 5) as f32 * 0.25).collect();
    let t: Vec<f32> = (0..b * 4096)
        .map(|i| ((i * 40503) % 101) as f32 / 100.0)
        .collect();
    let m: Vec<f32> = (0..b * 4096)
        .map(|i| ((i * 7919) % 10 < 7) as u8 as f32)
        .collect();
    let t4 = |v: Vec<f32>, c: usize| Tensor::<4>::from_data(TensorData::new(v, [b, c, 64, 64]), device);
    (t4(x, INPUT_CHANNELS), t4(t, 1), t4(m, 1))
}

/// Times the U-Net on `device` (plain; training runs on its autodiff twin): training steps
/// and eval-mode inference, the median milliseconds per sample of `config.steps` steps per
/// batch size. `backend` and `cpu` are copied into the result for its report.
pub fn unet_speed(
    config: &UnetSpeedConfig,
    device: &Device,
    backend: String,
    cpu: String,
) -> Result<UnetSpeed, SpeedError> {
    let steps = config.steps.max(1);
    let on_cpu = gridnav_unet::is_cpu_device(device);
    let mut speed = UnetSpeed {
        backend,
        threads: std::thread::available_parallelism().map_or(1, std::num::NonZero::get),
        cpu,
        simd: simd_level().into(),
        ..UnetSpeed::default()
    };
    let tiles: &[WinogradTiles] = if config.compare_tiles {
        &[WinogradTiles::Large, WinogradTiles::Small]
    } else {
        &[WinogradTiles::Large]
    };
    for &b in &config.train_batches {
        let times = time_training(b, steps, config.burn_adam || !on_cpu, device, tiles);
        speed.train.insert(b, times[0]);
        if let Some(&small) = times.get(1) {
            speed.train_small_tiles.insert(b, small);
        }
    }
    let real_inputs = match &config.inputs {
        Some(path) => {
            let mut t = gridnav_unet::weights::read_f32_tensors(path)?;
            let input = t
                .remove("input")
                .ok_or_else(|| SpeedError::Input(format!("{} has no f32 tensor `input`", path.display())))?;
            Some(input)
        }
        None => None,
    };
    for &b in &config.infer_batches {
        let model = match &config.checkpoint {
            Some(dir) => gridnav_unet::checkpoint::load(dir, device)?.0,
            None => gridnav_unet::UnetConfig::new().init(device),
        };
        let model = if config.unfolded {
            model
        } else {
            model.fold_batch_norm()
        };
        let x = match &real_inputs {
            Some((shape, values)) => {
                if shape.len() != 4 || shape[0] < b {
                    return Err(SpeedError::Input(format!(
                        "the inputs hold {shape:?}: fewer than {b} samples of [6, H, W]"
                    )));
                }
                let per = shape[1..].iter().product::<usize>();
                let data = TensorData::new(values[..b * per].to_vec(), [b, shape[1], shape[2], shape[3]]);
                Tensor::<4>::from_data(data, device)
            }
            None => synthetic_batch(b, device).0,
        };
        // The default first, then each comparison asked for, step by step in turn.
        let mut paths = vec![(InferencePath::Fast, WinogradTiles::Large)];
        if config.compare_inference {
            paths.push((InferencePath::Training, WinogradTiles::Large));
        }
        if config.compare_tiles {
            paths.push((InferencePath::Fast, WinogradTiles::Small));
        }
        let mut times = vec![Vec::new(); paths.len()];
        for k in 0..=steps {
            for (&(path, tiles), times) in paths.iter().zip(&mut times) {
                set_inference_path(path);
                set_winograd_tiles(tiles);
                let start = Instant::now();
                let _ = model.forward(x.clone()).into_data();
                if k > 0 {
                    times.push(start.elapsed().as_secs_f64() * 1e3 / b as f64);
                }
            }
        }
        set_inference_path(InferencePath::Fast);
        set_winograd_tiles(WinogradTiles::Large);
        if let Some(cache) = model.filter_cache() {
            speed.filter_cache_mb.insert(b, cache.floats() as f64 * 4.0 / 1e6);
        }
        speed.infer.insert(b, median(&times[0]));
        for (&(path, tiles), times) in paths.iter().zip(&times).skip(1) {
            if path == InferencePath::Training {
                speed.infer_training_path.insert(b, median(times));
            } else if tiles == WinogradTiles::Small {
                speed.infer_small_tiles.insert(b, median(times));
            }
        }
    }
    Ok(speed)
}

/// Median milliseconds per sample of `steps` training steps at batch `b` (after one warm-up
/// step) of a fresh model, with burn's Adam or the fused one, for each of `tiles` in turn
/// (one step each, then the next step each, on the same model).
fn time_training(
    b: usize,
    steps: usize,
    burn_adam: bool,
    device: &Device,
    tiles: &[WinogradTiles],
) -> Vec<f64> {
    use gridnav_unet::burn::optim::{AdamConfig, GradientsParams};
    let device = device.clone().autodiff();
    let mut model = gridnav_unet::UnetConfig::new().init(&device);
    let mut optim = if burn_adam {
        AdamConfig::new().init()
    } else {
        crate::FusedAdam::default().init()
    };
    let (x, t, m) = synthetic_batch(b, &device);
    let mut times = vec![Vec::new(); tiles.len()];
    for k in 0..=steps {
        for (&tile, times) in tiles.iter().zip(&mut times) {
            set_winograd_tiles(tile);
            let start = Instant::now();
            let loss = gridnav_unet::masked_rmse(model.forward(x.clone()), t.clone(), m.clone());
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(1e-3, model, grads);
            // Wait for the step's results before stopping the clock.
            let _ = model.encoder.conv1.weight.val().into_data();
            if k > 0 {
                times.push(start.elapsed().as_secs_f64() * 1e3 / b as f64);
            }
        }
    }
    set_winograd_tiles(WinogradTiles::Large);
    times.iter().map(|t| median(t)).collect()
}
