//! A reinforcement-learning run as a type (SPEC 11): open (fresh from a student, or resumed
//! from the run folder's checkpoint), update, validate, log, save. One update rolls out the
//! current weights' stochastic policy on `maps x rollouts` episodes in lockstep, weighs each
//! kept decision by its episode's leave-one-out advantage, and takes one Adam step on the
//! policy gradient plus `beta` times the KL to the starting student. The BatchNorms keep
//! their running statistics (frozen: eval mode with gradients), so the gradient is that of
//! the very function the rollouts acted on. Everything drawn comes from the run's seed and
//! the update's number, so a run resumed from a checkpoint makes the same updates, bit for
//! bit, as one never stopped.

use crate::error::{TrainError, io_err};
use crate::parallel::{StepGradients, TrainOptimizer};
use crate::predictor::{UnetPredictor, input_spec};
use crate::rl::config::RlConfig;
use crate::rl::objective::{
    entropy, episode_return, kl_to_start, leave_one_out_advantages, policy_gradient_loss,
};
use crate::rl::policy::{MOVES, move_log_probs, move_logits, move_probabilities};
use crate::rl::rollout::{KeptDecision, Rollout, RolloutEpisode, RolloutSettings, roll_out};
use crate::run_folder::{files, open_csv, recover_checkpoint, swap_in_checkpoint, truncate_csv, write_json};
use gridnav_env::Scenario;
use gridnav_policies::{InputSpec, Predictor, Suite, ValueMapConfig, run_lockstep};
use gridnav_unet::burn::module::Module;
use gridnav_unet::burn::optim::{GradientsAccumulator, GradientsParams};
use gridnav_unet::burn::prelude::*;
use gridnav_unet::burn::tensor::{Bytes, TensorData};
use gridnav_unet::checkpoint::{self, Provenance};
use gridnav_unet::{Unet, UnetConfig};
use serde::{Deserialize, Serialize};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The header of `rl_metrics.csv`: per update the episodes and decisions so far, the
/// rollouts' mean and geometric mean steps, truncated episodes, the share of modal
/// decisions, the loss terms, the gradient norm, the deterministic policy on the validation
/// maps (mean steps and the geometric mean ratio of its steps to the start's, map for map;
/// empty where not measured), and seconds: in forward passes, in the environment and
/// controller, in the gradient, and the run's wall time so far.
pub const RL_HEADER: &str = "update,episodes,decisions,kept,rollout_mean_steps,rollout_geo_steps,truncated,modal_share,pg_loss,kl,entropy,grad_norm,val_mean_steps,val_geo_ratio,forward_s,env_s,gradient_s,wall_s";

/// One line of `rl_metrics.csv` as read back: the columns a curve draws.
#[derive(Clone, Debug, PartialEq)]
pub struct RlMetricsRow {
    /// Updates done.
    pub update: u64,
    /// The rollouts' mean steps.
    pub rollout_mean_steps: f64,
    /// The KL to the start per decision.
    pub kl: f64,
    /// The entropy per decision.
    pub entropy: f64,
    /// The validation maps' mean steps, where measured.
    pub val_mean_steps: Option<f64>,
    /// Their geometric mean ratio to the start's steps, where measured.
    pub val_geo_ratio: Option<f64>,
    /// The run's seconds so far.
    pub wall_seconds: f64,
}

/// Reads a run's `rl_metrics.csv` (columns by the names of [`RL_HEADER`]).
pub fn read_rl_metrics(path: &Path) -> Result<Vec<RlMetricsRow>, TrainError> {
    let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| io_err(path, format!("no column `{name}`: not an rl_metrics.csv")))
    };
    let at = [
        "update",
        "rollout_mean_steps",
        "kl",
        "entropy",
        "val_mean_steps",
        "val_geo_ratio",
        "wall_s",
    ]
    .map(column);
    let mut idx = [0usize; 7];
    for (k, a) in at.into_iter().enumerate() {
        idx[k] = a?;
    }
    let mut rows = Vec::new();
    for (k, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        let bad = || io_err(path, format!("line {}: not a metrics line", k + 2));
        let get = |i: usize| fields.get(idx[i]).copied().ok_or_else(bad);
        let number = |i: usize| get(i)?.parse::<f64>().map_err(|_| bad());
        let optional = |i: usize| -> Result<Option<f64>, TrainError> {
            let f = get(i)?;
            if f.is_empty() {
                Ok(None)
            } else {
                f.parse::<f64>().map(Some).map_err(|_| bad())
            }
        };
        rows.push(RlMetricsRow {
            update: get(0)?.parse().map_err(|_| bad())?,
            rollout_mean_steps: number(1)?,
            kl: number(2)?,
            entropy: number(3)?,
            val_mean_steps: optional(4)?,
            val_geo_ratio: optional(5)?,
            wall_seconds: number(6)?,
        });
    }
    Ok(rows)
}

/// Where a run stands, saved in every checkpoint.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RlState {
    /// Updates done.
    pub update: u64,
    /// Episodes rolled out.
    pub episodes: u64,
    /// Decisions the network made in them.
    pub decisions: u64,
    /// Decisions that went into gradients (forward and backward passes).
    pub kept: u64,
    /// Seconds of the run so far (its updates and validations).
    pub seconds: f64,
    /// The starting student's steps on the validation maps, in order.
    pub start_validation: Vec<usize>,
    /// The SHA-256 of the starting student's weights.
    pub init_weights_sha256: String,
}

/// What one update reports.
#[derive(Clone, Debug, PartialEq)]
pub struct RlProgress {
    /// Updates done.
    pub update: u64,
    /// Updates in the run.
    pub total: u64,
    /// The rollouts' mean steps.
    pub rollout_mean_steps: f64,
    /// The KL to the start per decision.
    pub kl: f64,
    /// The policy's entropy per decision.
    pub entropy: f64,
    /// The deterministic policy on the validation maps, where measured: mean steps and the
    /// geometric mean ratio to the start.
    pub validation: Option<(f64, f64)>,
    /// Seconds of the update.
    pub seconds: f64,
}

impl RlProgress {
    /// The progress bar's message: the rollouts' mean steps, the KL, the entropy and the
    /// update's seconds.
    pub fn message(&self) -> String {
        format!(
            "rollout mean {:.1} steps · KL {:.4} · entropy {:.3} · {:.0} s/update",
            self.rollout_mean_steps, self.kl, self.entropy, self.seconds
        )
    }

    /// A line for the validation measured at this update, if any.
    pub fn validation_line(&self) -> Option<String> {
        self.validation.map(|(mean, ratio)| {
            format!(
                "update {}: validation mean {mean:.1} steps, {ratio:.3} of the start's steps (geometric mean, map for map)",
                self.update
            )
        })
    }
}

impl RlState {
    /// The run's last line: updates, episodes, decisions, seconds and the checkpoint.
    pub fn report(&self, dir: &Path) -> String {
        format!(
            "rl: {} updates, {} episodes, {} decisions ({} in gradients), {:.0} s; checkpoint in {}",
            self.update,
            self.episodes,
            self.decisions,
            self.kept,
            self.seconds,
            dir.join(files::CHECKPOINT).display()
        )
    }
}

impl RlConfig {
    /// The run's first line: its size, its settings and its folders.
    pub fn describe(&self, dir: &Path, opening: crate::Opening) -> String {
        let r = &self.rollout;
        format!(
            "rl: {} updates of {} maps x {} rollouts (temperature {}, KL {}, lr {}) from {} into {}{}",
            self.updates,
            r.maps,
            r.rollouts,
            r.temperature,
            self.objective.kl,
            self.optimizer.lr,
            self.init.as_ref().map_or("-".into(), |p| p.display().to_string()),
            dir.display(),
            if opening.resumes() { " (resumed)" } else { "" }
        )
    }
}

/// A reinforcement-learning run (the module's documentation).
pub struct RlRun {
    config: RlConfig,
    dir: PathBuf,
    plain: Device,
    model: Option<Unet>,
    start: UnetPredictor,
    architecture: UnetConfig,
    init_provenance: Provenance,
    input: InputSpec,
    scenario: Scenario,
    validation_seeds: Vec<u64>,
    optim: TrainOptimizer,
    state: RlState,
    metrics: std::fs::File,
}

/// The controller of the rollouts and validations: the default NN policy's.
fn controller() -> ValueMapConfig {
    ValueMapConfig::default()
}

/// SplitMix64's finaliser: a well-mixed 64-bit value of `x` (Steele, Lea and Flood 2014).
fn mix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// The episodes of update `update` of a run seeded `seed`: `maps` fresh maps, each rolled
/// out `rollouts` times. Map seeds have bit 62 set (and not bit 63, the label streams'), so
/// they meet no suite's maps and no label stream's.
pub fn update_episodes(seed: u64, update: u64, maps: usize, rollouts: usize) -> Vec<RolloutEpisode> {
    let mut episodes = Vec::with_capacity(maps * rollouts);
    for g in 0..maps as u64 {
        let map_seed = (1 << 62) | (mix(seed) & 0xFFFF_FFFF) << 24 ^ (update * maps as u64 + g);
        let map_seed = map_seed & !(1 << 63);
        for k in 0..rollouts as u64 {
            episodes.push(RolloutEpisode {
                map_seed,
                draw_seed: mix(mix(map_seed) ^ k),
            });
        }
    }
    episodes
}

/// Loads a student for fine-tuning onto the autodiff device of `plain`: its BatchNorms
/// frozen to their running statistics (eval mode, as the rollouts run them), every weight
/// trainable (the scales and shifts of the BatchNorms too).
fn trainable(dir: &Path, plain: &Device) -> Result<(Unet, checkpoint::Manifest), TrainError> {
    let (model, manifest) = checkpoint::load(dir, &plain.clone().autodiff())?;
    Ok((model.freeze().set_require_grad(true), manifest))
}

impl RlRun {
    /// Opens the run in `dir` on the plain device `plain`: a fresh one from `config` (its
    /// `init` student), or with `resume` the one saved there. Writes the configuration and
    /// opens the metrics (cut back to the checkpoint on resume).
    pub fn open(
        config: RlConfig,
        dir: &Path,
        opening: crate::Opening,
        plain: &Device,
    ) -> Result<Self, TrainError> {
        let resume = opening.resumes();
        config.validate().map_err(TrainError::Config)?;
        let init = config.init.clone().expect("validated: `init` is set");
        let scenario = Scenario::resolve(&config.rollout.scenario)
            .map_err(|e| TrainError::Config(format!("`rollout.scenario`: {e}")))?;
        let validation_seeds = if config.validation.every > 0 {
            let suite = Suite::load(&config.validation.suite)
                .map_err(|e| TrainError::Config(format!("`validation.suite`: {e}")))?;
            if suite.scenario != scenario {
                return Err(TrainError::Config(format!(
                    "`validation.suite` {} is of another scenario than `rollout.scenario` ({})",
                    config.validation.suite.display(),
                    config.rollout.scenario
                )));
            }
            suite.first(config.validation.maps).to_vec()
        } else {
            Vec::new()
        };
        let ck = dir.join(files::CHECKPOINT);
        if !resume && ck.exists() {
            return Err(TrainError::Request(format!(
                "{} already holds a run: continue it with --resume, or choose another --out",
                dir.display()
            )));
        }
        let (start_model, start_manifest) = checkpoint::load(&init, plain)?;
        let input = input_spec(&start_manifest)
            .map_err(|reason| TrainError::Request(format!("--init {}: {reason}", init.display())))?;
        let start =
            UnetPredictor::from_model(start_model, input.clone(), plain).map_err(TrainError::Request)?;
        std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
        let (model, optim, state) = if resume {
            recover_checkpoint(dir)?;
            let (model, _) = trainable(&ck, plain)?;
            let opt_path = ck.join(files::OPTIMIZER);
            let bytes = std::fs::read(&opt_path).map_err(|e| io_err(&opt_path, e))?;
            let optim = TrainOptimizer::new(plain)
                .with_state(Bytes::from_bytes_vec(bytes))
                .map_err(|e| io_err(&opt_path, format!("cannot read the optimizer state: {e}")))?;
            let state_path = ck.join(files::STATE);
            let text = std::fs::read_to_string(&state_path).map_err(|e| io_err(&state_path, e))?;
            let state: RlState = serde_json::from_str(&text).map_err(|e| io_err(&state_path, e))?;
            if state.init_weights_sha256 != start_manifest.weights_sha256 {
                return Err(TrainError::Request(format!(
                    "--init {} is not the student this run started from (its weights differ)",
                    init.display()
                )));
            }
            (model, optim, state)
        } else {
            let (model, _) = trainable(&init, plain)?;
            let state = RlState {
                init_weights_sha256: start_manifest.weights_sha256.clone(),
                ..RlState::default()
            };
            (model, TrainOptimizer::new(plain), state)
        };
        write_json(&dir.join(files::RL_CONFIG), &config)?;
        let metrics_path = dir.join(files::RL_METRICS);
        if resume {
            truncate_csv(&metrics_path, |u| u <= state.update)?;
        }
        let metrics = open_csv(&metrics_path, RL_HEADER)?;
        let mut run = Self {
            config,
            dir: dir.to_path_buf(),
            plain: plain.clone(),
            model: Some(model),
            start,
            architecture: start_manifest.architecture.clone(),
            init_provenance: start_manifest.provenance,
            input,
            scenario,
            validation_seeds,
            optim,
            state,
            metrics,
        };
        if !resume && !run.validation_seeds.is_empty() {
            let t = Instant::now();
            run.state.start_validation = run.validate()?;
            run.state.seconds += t.elapsed().as_secs_f64();
        }
        Ok(run)
    }

    /// Where the run stands.
    pub fn state(&self) -> &RlState {
        &self.state
    }

    /// Updates in the run.
    pub fn updates(&self) -> u64 {
        self.config.updates
    }

    /// Whether every update is done.
    pub fn finished(&self) -> bool {
        self.state.update >= self.config.updates
    }

    /// The weights in training.
    pub fn model(&self) -> &Unet {
        self.model
            .as_ref()
            .expect("a run holds its model between updates")
    }

    /// The deterministic NN policy of the current weights on the validation maps: steps per
    /// map.
    fn validate(&mut self) -> Result<Vec<usize>, TrainError> {
        let mut predictor = UnetPredictor::from_model(self.model().valid(), self.input.clone(), &self.plain)
            .map_err(TrainError::Request)?;
        let records = run_lockstep(
            &self.scenario,
            &self.validation_seeds,
            &mut predictor,
            controller(),
            |_| {},
        )?;
        Ok(records.iter().map(|r| r.steps).collect())
    }

    /// The starting student's log-probabilities of each kept decision's moves, `[B, 4]`
    /// row-major (values only: the start does not learn).
    fn start_log_probs(&mut self, kept: &[KeptDecision]) -> Result<Vec<f32>, TrainError> {
        let (rows, cols) = (self.scenario.rows, self.scenario.cols);
        let n = rows * cols;
        let temperature = self.config.rollout.temperature;
        let mut out = Vec::with_capacity(kept.len() * MOVES);
        let (mut inputs, mut predictions) = (Vec::new(), Vec::new());
        for chunk in kept.chunks(self.config.optimizer.batch) {
            inputs.clear();
            for d in chunk {
                inputs.extend_from_slice(&d.input);
            }
            predictions.resize(chunk.len() * n, 0.0);
            self.start
                .predict(&inputs, chunk.len(), rows, cols, &mut predictions)
                .map_err(|e| TrainError::Rollout(gridnav_policies::RunError::Predictor(e)))?;
            for (d, p) in chunk.iter().zip(predictions.chunks(n)) {
                let logits = move_logits(p, &d.choice, temperature);
                let probs = move_probabilities(&logits);
                out.extend(probs.iter().map(|&q| {
                    if q > 0.0 {
                        q.ln() as f32
                    } else {
                        crate::rl::policy::CLOSED_LOGIT
                    }
                }));
            }
        }
        Ok(out)
    }

    /// One update: roll out, weigh, one Adam step; validates, logs and checkpoints as the
    /// config says.
    pub fn update(&mut self) -> Result<RlProgress, TrainError> {
        let t0 = Instant::now();
        let r = &self.config.rollout;
        let episodes = update_episodes(self.config.seed, self.state.update, r.maps, r.rollouts);
        let settings = RolloutSettings {
            controller: controller(),
            temperature: r.temperature,
            kept_per_episode: r.kept_per_episode,
            kept_exploring_per_episode: r.kept_exploring_per_episode,
        };
        let mut predictor = UnetPredictor::from_model(self.model().valid(), self.input.clone(), &self.plain)
            .map_err(TrainError::Request)?;
        let rollout = roll_out(&self.scenario, &episodes, &mut predictor, settings)?;
        drop(predictor);
        let t_gradient = Instant::now();
        let terms = self.gradient_step(&rollout)?;
        let gradient_s = t_gradient.elapsed().as_secs_f64();
        self.state.update += 1;
        self.state.episodes += rollout.outcomes.len() as u64;
        self.state.decisions += rollout.outcomes.iter().map(|o| o.decisions as u64).sum::<u64>();
        self.state.kept += rollout.kept.len() as u64;
        let every = self.config.validation.every;
        let validation = if every > 0 && (self.state.update.is_multiple_of(every) || self.finished()) {
            let steps = self.validate()?;
            Some(validation_summary(&steps, &self.state.start_validation))
        } else {
            None
        };
        let seconds = t0.elapsed().as_secs_f64();
        self.state.seconds += seconds;
        let outcomes = &rollout.outcomes;
        let steps: Vec<f64> = outcomes.iter().map(|o| o.steps as f64).collect();
        let decisions: usize = outcomes.iter().map(|o| o.decisions).sum();
        let modal: usize = outcomes.iter().map(|o| o.modal).sum();
        let mean_steps = steps.iter().sum::<f64>() / steps.len() as f64;
        let geo_steps = (steps.iter().map(|s| s.ln()).sum::<f64>() / steps.len() as f64).exp();
        let line = format!(
            "{},{},{},{},{:.2},{:.2},{},{:.4},{:.6},{:.6},{:.6},{:.6},{},{},{:.2},{:.2},{:.2},{:.1}",
            self.state.update,
            self.state.episodes,
            self.state.decisions,
            self.state.kept,
            mean_steps,
            geo_steps,
            outcomes.iter().filter(|o| o.truncated).count(),
            modal as f64 / decisions.max(1) as f64,
            terms.pg,
            terms.kl,
            terms.entropy,
            terms.grad_norm,
            validation.map_or(String::new(), |v| format!("{:.2}", v.0)),
            validation.map_or(String::new(), |v| format!("{:.4}", v.1)),
            rollout.forward_seconds,
            rollout.seconds - rollout.forward_seconds,
            gradient_s,
            self.state.seconds,
        );
        writeln!(self.metrics, "{line}").map_err(|e| io_err(&self.dir.join(files::RL_METRICS), e))?;
        self.metrics
            .flush()
            .map_err(|e| io_err(&self.dir.join(files::RL_METRICS), e))?;
        let keep = self.config.keep_every;
        if keep > 0 && self.state.update.is_multiple_of(keep) {
            let at = self.dir.join(files::RL_KEPT).join(self.state.update.to_string());
            self.save_weights(&at)?;
        }
        if self.state.update.is_multiple_of(self.config.checkpoint_every) || self.finished() {
            self.save()?;
        }
        Ok(RlProgress {
            update: self.state.update,
            total: self.config.updates,
            rollout_mean_steps: mean_steps,
            kl: terms.kl,
            entropy: terms.entropy,
            validation,
            seconds,
        })
    }

    /// The update's gradient over the kept decisions (accumulated over minibatches) and its
    /// Adam step.
    fn gradient_step(&mut self, rollout: &Rollout) -> Result<LossTerms, TrainError> {
        let r = self.config.rollout.clone();
        // The leave-one-out advantage of each episode among its map's rollouts.
        let mut advantages = Vec::with_capacity(rollout.outcomes.len());
        for group in rollout.outcomes.chunks(r.rollouts) {
            let returns: Vec<f64> = group.iter().map(|o| episode_return(o.steps)).collect();
            advantages.extend(leave_one_out_advantages(&returns));
        }
        // Each kept decision stands for the decisions of its episode (or, stratified, of its
        // stratum) over those kept of them.
        let weight = |d: &KeptDecision| rollout.outcomes[d.episode].weight_of(d.modal);
        let total_weight: f64 = rollout.kept.iter().map(weight).sum();
        let count = rollout.kept.len();
        let start = self.start_log_probs(&rollout.kept)?;
        let (rows, cols) = (self.scenario.rows, self.scenario.cols);
        let (n, channels) = (rows * cols, self.input.channels());
        let device = self.plain.clone().autodiff();
        let model = self.model.take().expect("a run holds its model between updates");
        let mut accumulator = GradientsAccumulator::<Unet>::new();
        let mut terms = LossTerms::default();
        let (beta, bonus, temperature) = (
            self.config.objective.kl,
            self.config.objective.entropy,
            r.temperature,
        );
        for (c, chunk) in rollout.kept.chunks(self.config.optimizer.batch).enumerate() {
            let b = chunk.len();
            let first = c * self.config.optimizer.batch;
            let mut inputs = Vec::with_capacity(b * channels * n);
            let (mut cells, mut closed, mut drawn, mut wa) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for d in chunk {
                inputs.extend_from_slice(&d.input);
                cells.extend(d.choice.cells.iter().map(|&x| i64::from(x)));
                closed.extend(d.choice.open.iter().map(|&o| if o { 0f32 } else { 1.0 }));
                drawn.push(d.drawn as i64);
                wa.push((weight(d) * advantages[d.episode]) as f32);
            }
            let x = Tensor::<4>::from_data(TensorData::new(inputs, [b, channels, rows, cols]), &device);
            let prediction = model.forward_train(x).reshape([b, n]);
            let cells = Tensor::<2, Int>::from_data(TensorData::new(cells, [b, MOVES]), &device);
            let closed = Tensor::<2>::from_data(TensorData::new(closed, [b, MOVES]), &device);
            let log_probs = move_log_probs(prediction, cells, closed, temperature);
            let drawn = Tensor::<2, Int>::from_data(TensorData::new(drawn, [b, 1]), &device);
            let chosen = log_probs.clone().gather(1, drawn).reshape([b]);
            let wa = Tensor::<1>::from_data(TensorData::new(wa, [b]), &device);
            let start_lp = Tensor::<2>::from_data(
                TensorData::new(start[first * MOVES..(first + b) * MOVES].to_vec(), [b, MOVES]),
                &device,
            );
            let pg = policy_gradient_loss(chosen, wa, total_weight);
            let kl = kl_to_start(log_probs.clone(), start_lp, count);
            let h = entropy(log_probs, count);
            terms.pg += scalar(pg.clone());
            terms.kl += scalar(kl.clone());
            terms.entropy += scalar(h.clone());
            let loss = pg + kl.mul_scalar(beta) - h.mul_scalar(bonus);
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            accumulator.accumulate(&model, grads);
        }
        if !(terms.pg.is_finite() && terms.kl.is_finite()) {
            self.model = Some(model);
            return Err(TrainError::NonFinite {
                step: self.state.update + 1,
                loss: terms.pg + beta * terms.kl,
                kept: self.state.update - self.state.update % self.config.checkpoint_every,
            });
        }
        let step = StepGradients {
            grads: accumulator.grads(),
            loss: terms.pg,
            factor: 1.0,
        };
        let (model, grad_norm) = self.optim.step(
            self.config.optimizer.lr,
            model,
            step,
            self.config.optimizer.grad_clip,
        );
        terms.grad_norm = grad_norm;
        self.model = Some(model);
        Ok(terms)
    }

    /// The provenance of the weights after this many updates.
    fn provenance(&self) -> Provenance {
        Provenance {
            source: format!("rl {}", run_name(&self.dir)),
            steps: self.init_provenance.steps,
            details: serde_json::json!({
                "rl": self.config,
                "updates": self.state.update,
                "episodes": self.state.episodes,
                "decisions": self.state.decisions,
                "kept_decisions": self.state.kept,
                "seconds": self.state.seconds,
                "init_weights_sha256": self.state.init_weights_sha256,
                "init_provenance": self.init_provenance.details,
                "samples_total": self.init_provenance.details["samples_total"],
            }),
            // Frozen BatchNorms make no training-mode forward passes: the counts stay.
            batches_tracked: self.init_provenance.batches_tracked.clone(),
        }
    }

    /// The weights alone, as a U-Net checkpoint folder (`dir`), written whole or not at all.
    fn save_weights(&self, dir: &Path) -> Result<(), TrainError> {
        let fresh = dir.with_extension("new");
        let _ = std::fs::remove_dir_all(&fresh);
        checkpoint::save(
            self.model(),
            &self.architecture,
            &self.input,
            self.provenance(),
            &fresh,
        )?;
        if dir.exists() {
            std::fs::remove_dir_all(dir).map_err(|e| io_err(dir, e))?;
        }
        std::fs::rename(&fresh, dir).map_err(|e| io_err(&fresh, e))
    }

    /// The checkpoint: weights, Adam's state and [`RlState`], through a new folder that
    /// replaces the old one only once complete.
    pub fn save(&mut self) -> Result<(), TrainError> {
        let fresh = self.dir.join(format!("{}.new", files::CHECKPOINT));
        let _ = std::fs::remove_dir_all(&fresh);
        checkpoint::save(
            self.model(),
            &self.architecture,
            &self.input,
            self.provenance(),
            &fresh,
        )?;
        let bytes = self
            .optim
            .state_bytes()
            .map_err(|e| io_err(&self.dir, format!("cannot encode the optimizer state: {e}")))?;
        gridnav_files::write_atomic(&fresh.join(files::OPTIMIZER), &bytes)?;
        write_json(&fresh.join(files::STATE), &self.state)?;
        swap_in_checkpoint(&self.dir, &fresh)
    }
}

/// The loss terms of an update, summed over its minibatches (each already divided by the
/// update's decisions), and the gradient's norm.
#[derive(Clone, Copy, Debug, Default)]
struct LossTerms {
    pg: f64,
    kl: f64,
    entropy: f64,
    grad_norm: f64,
}

/// Mean steps and the geometric mean of the per-map ratios `steps / start`.
fn validation_summary(steps: &[usize], start: &[usize]) -> (f64, f64) {
    let mean = steps.iter().sum::<usize>() as f64 / steps.len().max(1) as f64;
    let log_ratio: f64 = steps
        .iter()
        .zip(start)
        .map(|(&s, &s0)| (s.max(1) as f64 / s0.max(1) as f64).ln())
        .sum::<f64>()
        / steps.len().max(1) as f64;
    (mean, log_ratio.exp())
}

/// The run folder's own name (no machine path in a manifest).
fn run_name(dir: &Path) -> String {
    dir.file_name()
        .map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into_owned())
}

/// The first value of a one-element tensor.
fn scalar(t: Tensor<1>) -> f64 {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .map_or(f64::NAN, |v| f64::from(v[0]))
}

impl RlRun {
    /// Makes every update left, or stops once `stop` is set (then it checkpoints and
    /// returns); `on_update` sees each update. Returns where the run stands.
    pub fn run_to_end(
        mut self,
        stop: &std::sync::atomic::AtomicBool,
        mut on_update: impl FnMut(&RlProgress),
    ) -> Result<RlState, TrainError> {
        while !self.finished() {
            if stop.load(std::sync::atomic::Ordering::Relaxed) {
                self.save()?;
                break;
            }
            let progress = self.update()?;
            on_update(&progress);
        }
        Ok(self.state)
    }
}
