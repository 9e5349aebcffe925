//! The training loop.
//!
//! A custom loop rather than burn-train's `SupervisedTraining`/`Learner`: the data is an
//! endless, deterministic stream whose position must be saved and restored exactly for
//! bit-identical resumes, and the Learner's epoch/dataloader model (a dataset of known
//! length, its own checkpointing of model and optimizer but not of an external stream's
//! position) would have to be worked around at every one of those points. A
//! [`TrainingRun`] is opened (fresh or resumed) and stepped: batch, forward, masked RMSE,
//! backward, Adam, and every so often metrics, validation and an atomic checkpoint.

use crate::average::WeightAverage;
use crate::config::TrainConfig;
use crate::error::{TrainError, io_err};
use crate::init::seeded_init_of;
use crate::metrics::{self, Progress};
use crate::on_policy::{OnPolicyBuffer, OnPolicyRollout, ROLLOUTS_HEADER};
use crate::parallel::{TrainOptimizer, forward_backward};
use crate::run_folder::{
    Opening, checkpoint_samples, files, keep_average, open_csv, recover_checkpoint, save_checkpoint,
    truncate_csv, write_json,
};
use crate::state::{Outcome, TrainState};
use crate::validation::{validation_loss, validation_set};
use gridnav_generator::{Generator, Sample};
use gridnav_unet::burn::prelude::*;
use gridnav_unet::burn::tensor::Bytes;
use gridnav_unet::{BackendKind, Unet, checkpoint};
use std::fs::File;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Trains into the run folder `dir` on `backend`'s default device. With [`Opening::Resume`], continues
/// the run saved there (same configuration, step, stream position, weights and optimizer
/// state). `stop` ends the run early with a checkpoint.
pub fn train(
    config: &TrainConfig,
    dir: &Path,
    opening: Opening,
    backend: BackendKind,
    stop: &AtomicBool,
    on_progress: impl FnMut(&Progress),
) -> Result<Outcome, TrainError> {
    let devices = backend.devices(None).map_err(TrainError::Config)?;
    train_on(config, dir, opening, &devices, stop, on_progress)
}

/// [`train`] on the given plain devices of one backend: the model, validation and rollouts
/// on the first; every batch split over all of them where there are several
/// ([`crate::forward_backward`]: data parallel, burn's multi-device gradients). A run may resume on
/// other devices than it started on.
pub fn train_on(
    config: &TrainConfig,
    dir: &Path,
    opening: Opening,
    devices: &[Device],
    stop: &AtomicBool,
    mut on_progress: impl FnMut(&Progress),
) -> Result<Outcome, TrainError> {
    let mut run = TrainingRun::open(config, dir, opening, devices)?;
    while !run.finished() {
        if run.step(stop, &mut on_progress)? == StepEnd::Stopped {
            return Ok(run.outcome(true));
        }
    }
    Ok(run.outcome(false))
}

/// What a [`TrainingRun::step`] ended with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepEnd {
    /// The run goes on (or has just reached its last step).
    Continue,
    /// It stopped here with a checkpoint: on request or at `stop_at`.
    Stopped,
}

/// One training run in its folder: the model, Adam, the weight average, the label stream,
/// the validation set, the on-policy rollouts and the open log files. Opened fresh or
/// resumed ([`TrainingRun::open`]), advanced one optimiser step at a time
/// ([`TrainingRun::step`]).
pub struct TrainingRun<'a> {
    config: &'a TrainConfig,
    dir: PathBuf,
    /// The plain device: validation, the average, rollouts.
    plain: Device,
    /// The autodiff devices a batch is split over (the first is the model's).
    replicas: Vec<Device>,
    /// The model in training; taken out only inside [`TrainingRun::learn`], by Adam, which
    /// updates it in place when nothing else holds its tensors.
    model: Option<Unet>,
    optim: TrainOptimizer,
    average: WeightAverage,
    state: TrainState,
    validation: Vec<Sample>,
    generator: Generator,
    metrics: CsvLog,
    on_policy: Option<OnPolicyRun>,
    window: Window,
    /// The step of the last checkpoint written.
    kept: u64,
}

/// An open CSV log and its path (for error messages).
struct CsvLog {
    file: File,
    path: PathBuf,
}

impl CsvLog {
    /// Opens `path` for appending, with `header` first in a new file.
    fn open(path: PathBuf, header: &str) -> Result<Self, TrainError> {
        Ok(Self {
            file: open_csv(&path, header)?,
            path,
        })
    }

    /// Appends one line and flushes it.
    fn write_line(&mut self, line: &str) -> Result<(), TrainError> {
        writeln!(self.file, "{line}").map_err(|e| io_err(&self.path, e))?;
        self.file.flush().map_err(|e| io_err(&self.path, e))
    }
}

/// The on-policy part of a run: the states of the latest rollout, the weights that made
/// them, the rollout not logged yet, and `rollouts.csv`.
struct OnPolicyRun {
    buffer: OnPolicyBuffer,
    policy: Option<Unet>,
    pending: Option<OnPolicyRollout>,
    log: CsvLog,
}

/// The time, label wait and samples since the last metrics line.
struct Window {
    start: Instant,
    wait: Duration,
    samples: usize,
}

impl Window {
    fn new(generator: &Generator) -> Self {
        Self {
            start: Instant::now(),
            wait: generator.waited(),
            samples: 0,
        }
    }
}

/// The model, optimiser, state and weight average a run starts its loop with.
type Start = (Unet, TrainOptimizer, TrainState, WeightAverage);

impl<'a> TrainingRun<'a> {
    /// Opens the run in `dir` on `devices` (plain devices of one backend): a fresh one from
    /// `config` (fresh weights or `config.init`), or with [`Opening::Resume`] the one saved there, at
    /// its checkpoint's step and stream position. Writes the configuration and opens the
    /// logs (cut back to the checkpoint on resume).
    pub fn open(
        config: &'a TrainConfig,
        dir: &Path,
        opening: Opening,
        devices: &[Device],
    ) -> Result<Self, TrainError> {
        let resume = opening.resumes();
        config.validate().map_err(TrainError::Config)?;
        let Some(plain) = devices.first().cloned() else {
            return Err(TrainError::Config("no device to train on".into()));
        };
        if devices.len() > config.batch {
            return Err(TrainError::Config(format!(
                "{} devices for a batch of {}: each device needs at least one sample",
                devices.len(),
                config.batch
            )));
        }
        std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
        let replicas: Vec<Device> = devices.iter().map(|d| d.clone().autodiff()).collect();
        let (model, optim, state, average) = if resume {
            Self::load_checkpoint(config, dir, &plain)?
        } else {
            Self::fresh(config, &plain)?
        };
        if let Some(at) = config.stop_at
            && at <= state.step
        {
            return Err(TrainError::Config(format!(
                "the run is at step {} already: nothing to do before stopping at step {at}",
                state.step
            )));
        }
        write_json(&dir.join(files::CONFIG), config)?;
        let metrics_path = dir.join(files::METRICS);
        if resume {
            truncate_csv(&metrics_path, |s| s <= state.step)?;
        }
        let metrics = CsvLog::open(metrics_path, metrics::HEADER)?;
        let validation = validation_set(config)?;
        let mut generator = Generator::start(&config.generator)?;
        generator.skip(state.samples)?;
        let mut run = Self {
            config,
            dir: dir.to_path_buf(),
            plain,
            replicas,
            model: Some(model),
            optim,
            average,
            validation,
            window: Window::new(&generator),
            generator,
            metrics,
            on_policy: None,
            kept: state.step,
            state,
        };
        run.open_on_policy(opening)?;
        Ok(run)
    }

    /// The start of a new run: fresh weights from `init_seed`, or those of `config.init`
    /// (whose samples and BatchNorm counts it carries on).
    fn fresh(config: &TrainConfig, plain: &Device) -> Result<Start, TrainError> {
        let device = plain.clone().autodiff();
        let (model, init_samples, init_batches_tracked, init_weights_sha256) = match &config.init {
            Some(path) => {
                // Widened to the run's input layers (new ones through zero weights); a
                // residual student's starts as its teacher layer (its head set to 0).
                let (model, manifest) = checkpoint::load(path, &device)?;
                let input = config.generator.input_spec();
                let (have, channels) = (model.in_channels(), input.channels());
                let model = model.widen_input(channels).ok_or_else(|| {
                    TrainError::Request(format!(
                        "--init {} reads {have} input layers; this run's input ({}) has {channels}",
                        path.display(),
                        input.describe()
                    ))
                })?;
                let model = residual_of(model, input.teacher_channel())?;
                let names = gridnav_unet::weights::batch_count_names(&model);
                let counts = manifest
                    .provenance
                    .batches_tracked_after(names.iter().map(String::as_str));
                let samples = checkpoint_samples(&manifest);
                (model, samples, counts, Some(manifest.weights_sha256))
            }
            None => (
                residual_of(
                    seeded_init_of(
                        &crate::run_folder::architecture(config),
                        &device,
                        config.init_seed,
                    ),
                    config.generator.input_spec().teacher_channel(),
                )?,
                0,
                Default::default(),
                None,
            ),
        };
        let average = WeightAverage::new(&model, config.ema_decay);
        let state = TrainState {
            init_samples,
            init_batches_tracked,
            init_weights_sha256,
            ..TrainState::default()
        };
        Ok((model, TrainOptimizer::new(plain), state, average))
    }

    /// The start of a resumed run: the checkpoint's weights, Adam state, step and stream
    /// position, and weight average (after [`recover_checkpoint`]).
    fn load_checkpoint(config: &TrainConfig, dir: &Path, plain: &Device) -> Result<Start, TrainError> {
        recover_checkpoint(dir)?;
        let ck = dir.join(files::CHECKPOINT);
        let (model, _) = checkpoint::load(&ck, &plain.clone().autodiff())?;
        let opt_path = ck.join(files::OPTIMIZER);
        let bytes = std::fs::read(&opt_path).map_err(|e| io_err(&opt_path, e))?;
        let optim = TrainOptimizer::new(plain)
            .with_state(Bytes::from_bytes_vec(bytes))
            .map_err(|e| io_err(&opt_path, format!("cannot read the optimizer state: {e}")))?;
        let state_path = ck.join(files::STATE);
        let text = std::fs::read_to_string(&state_path).map_err(|e| io_err(&state_path, e))?;
        let state: TrainState = serde_json::from_str(&text).map_err(|e| io_err(&state_path, e))?;
        let average_dir = ck.join(files::AVERAGE);
        let average = if average_dir.exists() {
            let (average, _) = checkpoint::load(&average_dir, plain)?;
            WeightAverage::resume(&average, config.ema_decay, state.average_updates)
        } else {
            WeightAverage::resume(&model, config.ema_decay, state.average_updates)
        };
        Ok((model, optim, state, average))
    }

    /// Opens `rollouts.csv` where the run mixes on-policy samples in; a run resumed between
    /// two rollouts collects the last one's states again from its saved weights.
    fn open_on_policy(&mut self, opening: Opening) -> Result<(), TrainError> {
        let resume = opening.resumes();
        let on_policy = &self.config.on_policy;
        if on_policy.per_batch(self.config.batch) == 0 {
            return Ok(());
        }
        let path = self.dir.join(files::ROLLOUTS);
        let last = on_policy.rollout_step(self.state.step);
        if resume {
            // The rollout at `last` is made again (below or at the loop's first step).
            truncate_csv(&path, |s| s < last)?;
        }
        let mut run = OnPolicyRun {
            buffer: OnPolicyBuffer::default(),
            policy: None,
            pending: None,
            log: CsvLog::open(path, ROLLOUTS_HEADER)?,
        };
        if resume && last < self.state.step {
            let saved = self.dir.join(files::CHECKPOINT).join(files::ROLLOUT);
            let (policy, _) = checkpoint::load(&saved, &self.plain)?;
            run.roll_out(self.config, policy, last, &self.plain)?;
        }
        self.on_policy = Some(run);
        Ok(())
    }

    /// The model in training.
    pub fn model(&self) -> &Unet {
        self.model.as_ref().expect("a run holds its model between steps")
    }

    /// Whether the run has made all its steps.
    pub fn finished(&self) -> bool {
        self.state.step >= self.config.steps
    }

    /// Where the run stands.
    pub fn state(&self) -> &TrainState {
        &self.state
    }

    /// The run's end: its state, and whether it stopped before its last step.
    pub fn outcome(self, interrupted: bool) -> Outcome {
        Outcome {
            state: self.state,
            interrupted,
        }
    }

    /// One optimiser step, then whatever is due at the step it reaches: validation, a
    /// metrics line (also handed to `on_progress`), a kept weight average, a checkpoint.
    /// A stop request (`stop`) or `stop_at` ends the run here with a checkpoint.
    pub fn step(
        &mut self,
        stop: &AtomicBool,
        on_progress: &mut impl FnMut(&Progress),
    ) -> Result<StepEnd, TrainError> {
        let config = self.config;
        let lr = config.schedule.rate(config.lr, self.state.step, config.steps);
        self.roll_out_if_due()?;
        let samples = self.next_batch()?;
        let (loss, grad_norm) = self.learn(&samples, lr)?;
        let step = self.state.step;
        let keep = config.keep_averages.contains(&step);
        let validate = step.is_multiple_of(config.validate_every) || step == config.steps || keep;
        let stop_now = stop.load(Ordering::Relaxed) || config.stop_at == Some(step);
        let save = step.is_multiple_of(config.checkpoint_every) || step == config.steps || stop_now;
        let averaged = (validate || save).then(|| self.average.model(&self.plain));
        if validate {
            let averaged = averaged.as_ref().expect("built for validation");
            self.validate(averaged);
        }
        if step.is_multiple_of(config.log_every) || validate || step == config.steps || stop_now {
            let progress = self.progress(loss, grad_norm, lr, validate);
            self.metrics.write_line(&metrics::line(&progress))?;
            on_progress(&progress);
            self.window = Window::new(&self.generator);
        }
        if keep {
            let averaged = averaged.as_ref().expect("built for validation");
            keep_average(&self.dir, config, averaged, &self.state)?;
        }
        if save {
            self.save(averaged.as_ref().expect("built for the checkpoint"))?;
        }
        Ok(if stop_now {
            StepEnd::Stopped
        } else {
            StepEnd::Continue
        })
    }

    /// The on-policy rollout due at this step, if any: the weight average's episodes.
    fn roll_out_if_due(&mut self) -> Result<(), TrainError> {
        let (config, step) = (self.config, self.state.step);
        if let Some(run) = self.on_policy.as_mut()
            && step.is_multiple_of(config.on_policy.every)
        {
            let policy = self.average.model(&self.plain);
            run.roll_out(config, policy, step, &self.plain)?;
        }
        Ok(())
    }

    /// The step's batch: samples from the label stream, then those drawn from the latest
    /// rollout.
    fn next_batch(&mut self) -> Result<Vec<Sample>, TrainError> {
        let config = self.config;
        let per_batch = config.on_policy.per_batch(config.batch);
        let mut samples: Vec<Sample> = (0..config.batch - per_batch)
            .map(|_| self.generator.next_sample())
            .collect::<Result<_, _>>()?;
        self.state.samples += samples.len() as u64;
        if let Some(run) = &self.on_policy {
            let generator = &config.generator;
            let grid = (generator.scenario.rows, generator.scenario.cols);
            let drawn = run.buffer.draw(
                generator.seed,
                self.state.step,
                per_batch,
                generator.symmetries,
                grid,
            );
            self.state.on_policy_samples += drawn.len() as u64;
            samples.extend(drawn);
        }
        self.window.samples += samples.len();
        Ok(samples)
    }

    /// Forward, masked RMSE, backward and Adam on `samples` at learning rate `lr`; then the
    /// weight average's update. Returns the batch's loss and the gradient's norm.
    fn learn(&mut self, samples: &[Sample], lr: f64) -> Result<(f64, f64), TrainError> {
        let generator = &self.config.generator;
        let (rows, cols) = (generator.scenario.rows, generator.scenario.cols);
        let model = self.model.take().expect("a run holds its model between steps");
        let step = forward_backward(&model, samples, rows, cols, &self.replicas, self.config.loss);
        let loss = step.loss;
        if !loss.is_finite() {
            self.model = Some(model);
            return Err(TrainError::NonFinite {
                step: self.state.step,
                loss,
                kept: self.kept,
            });
        }
        let (model, grad_norm) = self.optim.step(lr, model, step, self.config.grad_clip);
        // burn's BatchNorm keeps its newest running statistics in a per-thread slot and
        // publishes them only at its next training forward pass (or on a sync); whatever
        // reads them in between (the checkpoint, the weight average, eval-mode validation)
        // would get the step before's. `valid()` syncs every running state in place.
        let _ = model.valid();
        self.average.update(&model);
        self.model = Some(model);
        self.state.step += 1;
        self.state.average_updates = self.average.updates();
        Ok((loss, grad_norm))
    }

    /// The validation losses of the model and of its weight average (`averaged`).
    fn validate(&mut self, averaged: &Unet) {
        let generator = &self.config.generator;
        let (rows, cols) = (generator.scenario.rows, generator.scenario.cols);
        let batch = self.config.batch;
        let loss = |model: &Unet| {
            validation_loss(
                model,
                &self.validation,
                batch,
                rows,
                cols,
                &self.plain,
                self.config.loss,
            )
        };
        self.state.val_loss = Some(loss(self.model()));
        self.state.val_loss_average = Some(loss(averaged));
    }

    /// The metrics line of the step just made.
    fn progress(&mut self, train_loss: f64, grad_norm: f64, lr: f64, validated: bool) -> Progress {
        let elapsed = self.window.start.elapsed().as_secs_f64().max(1e-9);
        let waited: Duration = self.generator.waited() - self.window.wait;
        Progress {
            step: self.state.step,
            total: self.config.steps,
            train_loss,
            val_loss: if validated { self.state.val_loss } else { None },
            val_loss_average: if validated {
                self.state.val_loss_average
            } else {
                None
            },
            samples_per_second: self.window.samples as f64 / elapsed,
            data_wait_fraction: (waited.as_secs_f64() / elapsed).min(1.0),
            lr,
            grad_norm,
            rollout: self.on_policy.as_mut().and_then(|r| r.pending.take()),
        }
    }

    /// The checkpoint of the step just made, with the weight average `averaged`.
    fn save(&mut self, averaged: &Unet) -> Result<(), TrainError> {
        let bytes = self
            .optim
            .state_bytes()
            .map_err(|e| io_err(&self.dir, format!("cannot encode the optimizer state: {e}")))?;
        let rollout = self.on_policy.as_ref().and_then(|r| r.policy.as_ref());
        save_checkpoint(
            &self.dir,
            self.config,
            self.model(),
            averaged,
            rollout,
            &bytes,
            &self.state,
        )?;
        self.kept = self.state.step;
        Ok(())
    }
}

impl OnPolicyRun {
    /// The rollout of `policy` at `step`: its states become the buffer, its line goes to
    /// `rollouts.csv`, and it is reported with the next metrics line.
    fn roll_out(
        &mut self,
        config: &TrainConfig,
        policy: Unet,
        step: u64,
        plain: &Device,
    ) -> Result<(), TrainError> {
        let (buffer, rollout) =
            OnPolicyBuffer::collect(&config.on_policy, &config.generator, &policy, step, plain)?;
        self.log.write_line(&rollout.csv_line())?;
        (self.buffer, self.policy, self.pending) = (buffer, Some(policy), Some(rollout));
        Ok(())
    }
}

/// `model` as the residual model of input channel `channel` (a residual student's), starting
/// as that layer ([`Unet::into_residual`]) unless it already is one; unchanged for `None`.
/// A model that corrects another channel is refused.
fn residual_of(model: Unet, channel: Option<usize>) -> Result<Unet, TrainError> {
    match (channel, model.residual()) {
        (None, None) => Ok(model),
        (Some(c), Some(have)) if c == have => Ok(model),
        (Some(c), None) => model
            .into_residual(c)
            .ok_or_else(|| TrainError::Request(format!("the model has no input channel {c}"))),
        (want, have) => Err(TrainError::Request(format!(
            "the starting model corrects input channel {have:?}; this run's corrects {want:?}"
        ))),
    }
}
