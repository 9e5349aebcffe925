//! # gridnav-generator
//!
//! The training data of the paper's Section IV-A, produced live: the weighted policy with
//! `theta = 1` runs continuously on fresh `detection` episodes, and every step yields a
//! [`Sample`] — the six network-input layers, the destination map `D'` of Eq. 7 and the loss
//! mask (`M_O != 0`). A finished episode is replaced by a new one.
//!
//! [`Generator`] runs [`LabelSource`]s in worker threads, each feeding its own bounded queue
//! (back-pressure); the consumer takes samples from the workers in a fixed round-robin order
//! and passes them through a seeded shuffle buffer, so the stream is the same for a given
//! seed and worker count however fast it is consumed. Dropping the generator stops the
//! workers.

use gridnav_env::{Env, EnvError, Scenario, Stream, episode_rng};
use gridnav_policies::BeliefFilter;
use gridnav_policies::{
    InputLayers, InputScaling, InputSpec, InputWriter, MentalMap, Symmetries, Teacher, TeacherSpec,
};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// One training example, all row-major over a `rows x cols` grid.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sample {
    /// `[channels, rows, cols]`: `M_O`, `M_P`, `M_t1`, `M_t2`, `M_T`, `M_A` (scaled as
    /// configured), and `C_T` with `input_layers = "standing"`.
    pub input: Vec<f32>,
    /// `[rows, cols]`: the destination map `D'` (Eq. 7).
    pub target: Vec<f32>,
    /// `[rows, cols]`: 1 where the loss counts (`M_O != 0`), else 0.
    pub mask: Vec<f32>,
}

impl Sample {
    /// Turns the sample (input, label and mask) by `s` on a `(rows, cols)` grid, writing
    /// through `scratch` (whose buffers it swaps with its own, so a caller that keeps one
    /// scratch sample allocates nothing after the first call).
    pub fn turn(
        &mut self,
        s: gridnav_policies::Symmetry,
        (rows, cols): (usize, usize),
        scratch: &mut Sample,
    ) {
        for (from, to) in [
            (&mut self.input, &mut scratch.input),
            (&mut self.target, &mut scratch.target),
            (&mut self.mask, &mut scratch.mask),
        ] {
            to.resize(from.len(), 0.0);
            s.transform(from, rows, cols, to);
            std::mem::swap(from, to);
        }
    }
}

/// Configuration of the label stream. Read from a config or manifest through
/// [`GeneratorConfigFile`], which also takes the teacher's older spelling.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "GeneratorConfigFile")]
pub struct GeneratorConfig {
    /// The scenario episodes are drawn from.
    pub scenario: Scenario,
    /// The teacher whose episodes give the states and whose `D'` labels them: `weighted:1`
    /// (the paper's), `belief:THRESHOLD` or `bayes:COST` (whose labels depend on misses that
    /// the paper's six layers do not hold: train on them with `input_layers = "standing"`, or
    /// `belief_filter`).
    pub teacher: TeacherSpec,
    /// The layers of the samples' input: `paper` (the six, the default, omitted from
    /// manifests) or `standing` (the six and `C_T`, each detected cell's standing among the
    /// candidates for the true target, `gridnav_policies::InputWriter`).
    #[serde(skip_serializing_if = "is_paper")]
    pub input_layers: InputLayers,
    /// A residual student's extra input layer, the last: the destination map `D'` this
    /// teacher computes on the mental map (`input_teacher = "weighted:1"` with `teacher =
    /// "bayes:3"`: the student starts from the paper teacher's map and learns the Bayesian
    /// teacher's correction). Absent (the default): no such layer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_teacher: Option<TeacherSpec>,
    /// With the teacher `belief:THRESHOLD`: the samples' input is the belief-filtered mental
    /// map (its `M_T` keeps only the detected cells the teacher keeps,
    /// `gridnav_policies::BeliefFilter`), the map the NN policy sees with the controller setting `belief=THRESHOLD`. The label is
    /// then the paper teacher's `D'` of the input itself, which the network can learn from the
    /// six layers; without it the input holds every detection and the label depends on
    /// evidence the input lacks.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub belief_filter: bool,
    /// Seed of the stream: episode seeds and the shuffle derive from it.
    pub seed: u64,
    /// Worker threads.
    pub workers: usize,
    /// Samples held by the shuffle buffer (consecutive steps of an episode are alike).
    pub shuffle_buffer: usize,
    /// Capacity of each worker's queue.
    pub queue: usize,
    /// The scaling of `M_P` and `M_T` in the samples' input (recorded with the model trained
    /// on them): `[generator.input_scaling]` with `path` and `targets`, 1 and 1 by default.
    pub input_scaling: InputScaling,
    /// Teacher steps labelled per episode before a new one starts. The teacher's episodes
    /// take about 150 steps (median); the rare one that never finds the true target runs to
    /// the scenario's `max_steps` (4,000) in a regime seen nowhere else (everything
    /// observed, no known target), and with few `workers` it fills a large share of every
    /// batch for hundreds of training steps (stage-2 runs blew up there). A cap at or above
    /// `max_steps` labels whole episodes.
    pub max_episode_steps: usize,
    /// Augmentation: each sample handed out is turned or mirrored by one of the first
    /// `symmetries` of the grid's symmetries (`gridnav_policies::Symmetry::ALL`), drawn
    /// uniformly from the stream's own seeded RNG; input, label and mask alike, since the
    /// teacher's label turns with the map. 1 (the default, omitted from manifests): the
    /// samples as the teacher saw them.
    #[serde(skip_serializing_if = "Symmetries::is_none")]
    pub symmetries: Symmetries,
    /// A gated student's stream ([`InputSpec::level_gate`]): the states whose input is
    /// settled (no candidate stands below the likeliest; the label is the teacher layer,
    /// which the controller acts on there without the network) are left out of the training
    /// stream, so that every sample is one where the network's correction is used (the
    /// validation set keeps them). Needs a stream whose input records the gate. False (the
    /// default, omitted from manifests): every state.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub skip_settled: bool,
}

impl GeneratorConfig {
    /// The teacher this config names, on its scenario's detection curves.
    pub fn teacher(&self) -> Box<dyn Teacher + Send> {
        self.teacher.build(&self.scenario.detection)
    }

    /// Checks every value, in the one place that does: [`Generator::start`] and a training
    /// config's validation both call it. The error names the field.
    pub fn validate(&self) -> Result<(), GeneratorError> {
        if self.workers == 0 {
            return Err(GeneratorError::Invalid {
                field: "workers",
                reason: "must be at least 1".into(),
            });
        }
        if self.queue == 0 {
            return Err(GeneratorError::Invalid {
                field: "queue",
                reason: "must be at least 1".into(),
            });
        }
        if self.shuffle_buffer == 0 {
            return Err(GeneratorError::Invalid {
                field: "shuffle_buffer",
                reason: "must be at least 1 (1: no shuffling)".into(),
            });
        }
        if self.max_episode_steps == 0 {
            return Err(GeneratorError::Invalid {
                field: "max_episode_steps",
                reason: "must be at least 1".into(),
            });
        }
        // Teachers built in code, not parsed: the parser's ranges.
        let teachers = std::iter::once(("teacher", self.teacher))
            .chain(self.input_teacher.map(|t| ("input_teacher", t)));
        for (field, teacher) in teachers {
            if let Err(range) = teacher.check() {
                return Err(GeneratorError::Invalid {
                    field,
                    reason: format!("`{teacher}`: {range}"),
                });
            }
        }
        if !self.symmetries.fit(self.scenario.rows, self.scenario.cols) {
            return Err(GeneratorError::Invalid {
                field: "symmetries",
                reason: format!(
                    "{} symmetries need a square grid, not {} x {}",
                    self.symmetries.count(),
                    self.scenario.rows,
                    self.scenario.cols
                ),
            });
        }
        if self.skip_settled && !self.input_spec().level_gate {
            return Err(GeneratorError::Invalid {
                field: "skip_settled",
                reason: "leaves out the states a gated student decides without its network: needs \
                         `input_layers = \"standing\"`, `input_teacher = \"belief:0.01\"` and \
                         `teacher = \"bayes:COST\"`"
                    .into(),
            });
        }
        if self.belief_filter && !matches!(self.teacher, TeacherSpec::Belief(_)) {
            return Err(GeneratorError::Invalid {
                field: "belief_filter",
                reason: "filters by the belief teacher's evidence: set `teacher = \"belief:THRESHOLD\"` too"
                    .into(),
            });
        }
        for (field, v) in [
            ("input_scaling.path", self.input_scaling.path),
            ("input_scaling.targets", self.input_scaling.targets),
        ] {
            if !v.is_finite() {
                return Err(GeneratorError::Invalid {
                    field,
                    reason: format!("{v} is not finite"),
                });
            }
        }
        Ok(())
    }

    /// The input of the samples, as the model trained on them records it: the layers, the
    /// scaling, the scenario's detection curves, `bayes:COST`'s `p_min` for `C_T`, and the
    /// level gate where this stream's labels are known on level candidates
    /// ([`InputSpec::level_gate_holds`]).
    pub fn input_spec(&self) -> InputSpec {
        let spec = InputSpec {
            teacher: self.input_teacher,
            detection: self.scenario.detection.clone(),
            ..InputSpec::new(self.input_layers, self.input_scaling)
        };
        InputSpec {
            level_gate: spec.level_gate_holds(self.teacher),
            ..spec
        }
    }
}

/// A [`GeneratorConfig`] as written in a config or manifest: every field, each with its
/// default, and the teacher's older spelling (`theta = THETA`, `belief = THRESHOLD`,
/// `bayes = COST`, from before the teacher had one name) read into `teacher`, so that older
/// configs and manifests still load.
#[derive(Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeneratorConfigFile {
    scenario: Scenario,
    teacher: Option<TeacherSpec>,
    theta: Option<f32>,
    belief: Option<f32>,
    bayes: Option<f32>,
    input_layers: InputLayers,
    input_teacher: Option<TeacherSpec>,
    belief_filter: bool,
    /// Removed: `"teacher"` (the only labels) is accepted, `"oracle"` refused with the
    /// commit that revives it.
    labels: Option<String>,
    seed: u64,
    workers: usize,
    shuffle_buffer: usize,
    queue: usize,
    input_scaling: InputScaling,
    max_episode_steps: usize,
    symmetries: Symmetries,
    skip_settled: bool,
}

impl Default for GeneratorConfigFile {
    fn default() -> Self {
        let c = GeneratorConfig::default();
        Self {
            scenario: c.scenario,
            teacher: None,
            theta: None,
            belief: None,
            bayes: None,
            input_layers: c.input_layers,
            input_teacher: c.input_teacher,
            belief_filter: c.belief_filter,
            labels: None,
            seed: c.seed,
            workers: c.workers,
            shuffle_buffer: c.shuffle_buffer,
            queue: c.queue,
            input_scaling: c.input_scaling,
            max_episode_steps: c.max_episode_steps,
            symmetries: c.symmetries,
            skip_settled: c.skip_settled,
        }
    }
}

impl TryFrom<GeneratorConfigFile> for GeneratorConfig {
    type Error = String;

    fn try_from(f: GeneratorConfigFile) -> Result<Self, String> {
        match f.labels.as_deref() {
            None | Some("teacher") => {}
            Some("oracle") => {
                return Err(
                    "`labels = \"oracle\"` (privileged labels) measured no gain and was removed; \
                     commit 4e2fa64 has it (docs/experiments.md, \"Privileged labels\")"
                        .into(),
                );
            }
            Some(other) => return Err(format!("`labels = \"{other}\"`: the labels are the teacher's")),
        }
        let older = match (f.theta, f.belief, f.bayes) {
            (None, None, None) => None,
            (None | Some(1.0), Some(t), None) => Some(format!("belief:{t}")),
            (None | Some(1.0), None, Some(c)) => Some(format!("bayes:{c}")),
            (Some(theta), None, None) => Some(format!("weighted:{theta}")),
            _ => {
                return Err(
                    "`theta`, `belief` and `bayes` (the older spelling of `teacher`) name one teacher: \
                 `belief` and `bayes` go with theta 1 and not with each other"
                        .into(),
                );
            }
        };
        let teacher = match (f.teacher, older) {
            (Some(_), Some(_)) => {
                return Err("`teacher` replaces `theta`, `belief` and `bayes`: give only `teacher`".into());
            }
            (Some(t), None) => t,
            (None, Some(name)) => name.parse()?,
            (None, None) => TeacherSpec::default(),
        };
        Ok(Self {
            scenario: f.scenario,
            teacher,
            input_layers: f.input_layers,
            input_teacher: f.input_teacher,
            belief_filter: f.belief_filter,
            seed: f.seed,
            workers: f.workers,
            shuffle_buffer: f.shuffle_buffer,
            queue: f.queue,
            input_scaling: f.input_scaling,
            max_episode_steps: f.max_episode_steps,
            symmetries: f.symmetries,
            skip_settled: f.skip_settled,
        })
    }
}

impl Default for GeneratorConfig {
    fn default() -> Self {
        Self {
            scenario: Scenario::detection(),
            teacher: TeacherSpec::default(),
            input_layers: InputLayers::Paper,
            input_teacher: None,
            belief_filter: false,
            seed: 0,
            workers: 2,
            shuffle_buffer: 2048,
            queue: 64,
            input_scaling: InputScaling::RAW,
            max_episode_steps: 1000,
            symmetries: Symmetries::NONE,
            skip_settled: false,
        }
    }
}

fn is_paper(layers: &InputLayers) -> bool {
    *layers == InputLayers::Paper
}

/// Errors of the generator.
#[derive(Debug, thiserror::Error)]
pub enum GeneratorError {
    /// The scenario cannot make episodes.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// A configuration value is out of range.
    #[error("invalid generator config `{field}`: {reason}")]
    Invalid {
        /// The field.
        field: &'static str,
        /// Why.
        reason: String,
    },
    /// A worker stopped without saying why (it panicked).
    #[error("label worker {0} stopped unexpectedly")]
    WorkerStopped(usize),
    /// A worker's source failed; the cause is its own error.
    #[error("label worker {worker} failed")]
    Worker {
        /// The worker.
        worker: usize,
        /// What went wrong in it.
        source: Box<GeneratorError>,
    },
}

/// The episode seed of worker `worker`'s `episode`-th episode of a stream: high-bit seeds, so
/// they never meet the evaluation suites' small ones.
pub fn episode_seed(stream_seed: u64, worker: usize, episode: u64) -> u64 {
    let mut z = stream_seed
        ^ (worker as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ episode.wrapping_mul(0xD1B5_4A32_D192_ED03);
    // splitmix64 finaliser
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    (z ^ (z >> 31)) | (1 << 63)
}

/// One teacher on its own sequence of episodes, producing samples step by step.
pub struct LabelSource {
    env: Env,
    map: MentalMap,
    teacher: Box<dyn Teacher + Send>,
    /// The belief filter of the samples' input (`belief_filter`), if on.
    filter: Option<BeliefFilter>,
    /// The writer of the input's standing layer (`input_layers`).
    writer: InputWriter,
    config: GeneratorConfig,
    worker: usize,
    episode: u64,
    /// A fixed list of episode seeds to cycle through (validation), instead of derived ones.
    fixed: Option<Vec<u64>>,
}

impl LabelSource {
    /// The source of worker `worker`.
    pub fn new(config: &GeneratorConfig, worker: usize) -> Result<Self, GeneratorError> {
        Self::build(config, worker, None)
    }

    /// A source on a fixed list of episode seeds (a validation set), cycling through them.
    pub fn on_seeds(config: &GeneratorConfig, seeds: Vec<u64>) -> Result<Self, GeneratorError> {
        if seeds.is_empty() {
            return Err(GeneratorError::Invalid {
                field: "seeds",
                reason: "a fixed source needs at least one seed".into(),
            });
        }
        Self::build(config, 0, Some(seeds))
    }

    fn build(
        config: &GeneratorConfig,
        worker: usize,
        fixed: Option<Vec<u64>>,
    ) -> Result<Self, GeneratorError> {
        let s = &config.scenario;
        let mut source = Self {
            env: Env::new(s.clone())?,
            map: MentalMap::new(s.rows, s.cols),
            teacher: config.teacher(),
            filter: match config.teacher {
                TeacherSpec::Belief(t) if config.belief_filter => {
                    Some(BeliefFilter::new(t, s.detection.clone()))
                }
                _ => None,
            },
            writer: InputWriter::of(&config.input_spec()),
            config: config.clone(),
            worker,
            episode: 0,
            fixed,
        };
        source.start_episode()?;
        Ok(source)
    }

    fn start_episode(&mut self) -> Result<(), GeneratorError> {
        let seed = match &self.fixed {
            Some(list) => list[self.episode as usize % list.len()],
            None => episode_seed(self.config.seed, self.worker, self.episode),
        };
        let first = self.env.reset(seed)?;
        self.map.reset(first);
        self.teacher.reset(seed);
        if let Some(f) = &mut self.filter {
            f.reset();
        }
        self.writer.reset(seed);
        self.episode += 1;
        Ok(())
    }

    /// Episodes started so far.
    pub fn episodes(&self) -> u64 {
        self.episode
    }

    /// The sample of the current step (label from the current mental map), then the teacher's
    /// move; a finished episode is replaced. With `skip_settled`, the next step whose input
    /// is not settled, on a stream of derived seeds (each episode a new map); a source on
    /// fixed seeds (the validation set) keeps every step, so that validation losses compare
    /// with the plain stream's and an episode without an unsettled state cannot hold it up.
    pub fn next_sample(&mut self) -> Result<Sample, GeneratorError> {
        let skip = self.config.skip_settled && self.fixed.is_none();
        loop {
            let sample = self.step_sample()?;
            if !skip || self.writer.spec().settled(&sample.input).is_none() {
                return Ok(sample);
            }
        }
    }

    /// The current step's sample, then the teacher's move.
    fn step_sample(&mut self) -> Result<Sample, GeneratorError> {
        let scaling = self.config.input_scaling;
        self.writer.observe(&self.map);
        let input = match &mut self.filter {
            Some(filter) => filter.filter(&self.map),
            None => &self.map,
        };
        let mut sample = label_input(input, &self.map, self.teacher.as_mut(), scaling);
        write_layers(&mut self.writer, input, &mut sample);
        let action = self.teacher.act(&self.map);
        // This step is the episode's `steps() + 1`-th: the last one labelled under the cap.
        let at_cap = self.env.steps() + 1 >= self.config.max_episode_steps;
        let step = self.env.step(action)?;
        let done = step.terminated || step.truncated || at_cap;
        self.map.update(step.observation);
        if done {
            self.start_episode()?;
        }
        Ok(sample)
    }
}

/// Widens `sample`'s input from the paper's six layers to `writer`'s and writes them from
/// `input` (`C_T` from the evidence the writer has observed this episode, a teacher layer
/// computed on `input`); for the paper's six layers it leaves the sample as it is.
pub fn write_layers(writer: &mut InputWriter, input: &MentalMap, sample: &mut Sample) {
    if writer.channels() != gridnav_policies::INPUT_CHANNELS {
        sample.input.resize(writer.channels() * input.len(), 0.0);
        writer.write(input, &mut sample.input);
    }
}

/// The sample of a mental map: its input layers (scaled), the teacher's `D'` (Eq. 7) and the
/// mask `M_O != 0`.
pub fn label(map: &MentalMap, teacher: &mut dyn Teacher, scaling: InputScaling) -> Sample {
    label_input(map, map, teacher, scaling)
}

/// [`label`] with the input layers of `input` (the belief-filtered copy of `map`), the
/// teacher's `D'` and the mask of `map`.
pub fn label_input(
    input: &MentalMap,
    map: &MentalMap,
    teacher: &mut dyn Teacher,
    scaling: InputScaling,
) -> Sample {
    sample_of(input, map, scaling, |target| {
        teacher.compute(map);
        teacher.destination_map(map, target);
    })
}

/// The sample of a state whose network input is already written: `input` (`[channels, rows,
/// cols]`, as the policy that reached the state was given it), the teacher's `D'` (Eq. 7) on
/// `map` and the mask of `map`. A teacher that weighs evidence must have computed every step
/// of the episode so far (its evidence is its own), as [`Teacher::compute`] says.
pub fn label_written(input: &[f32], map: &MentalMap, teacher: &mut dyn Teacher) -> Sample {
    labelled(input.to_vec(), map, |target| {
        teacher.compute(map);
        teacher.destination_map(map, target);
    })
}

/// The input layers of `input`, the label `fill` writes and the mask of `map`.
fn sample_of(
    input: &MentalMap,
    map: &MentalMap,
    scaling: InputScaling,
    fill: impl FnOnce(&mut [f32]),
) -> Sample {
    let mut layers = vec![0.0; gridnav_policies::INPUT_CHANNELS * map.len()];
    input.write_input(&mut layers, scaling);
    labelled(layers, map, fill)
}

/// The sample of written input layers `input`: the label `fill` writes and the mask of `map`
/// (`M_O != 0`).
fn labelled(input: Vec<f32>, map: &MentalMap, fill: impl FnOnce(&mut [f32])) -> Sample {
    let n = map.len();
    let mut sample = Sample {
        input,
        target: vec![0.0; n],
        mask: vec![0.0; n],
    };
    fill(&mut sample.target);
    for (m, &o) in sample.mask.iter_mut().zip(map.occupancy()) {
        *m = if o != 0.0 { 1.0 } else { 0.0 };
    }
    sample
}

/// The shuffled, multi-threaded label stream.
pub struct Generator {
    receivers: Vec<Receiver<Result<Sample, GeneratorError>>>,
    handles: Vec<JoinHandle<()>>,
    buffer: Vec<Sample>,
    capacity: usize,
    rng: ChaCha8Rng,
    /// The augmentation: which symmetries, the draws of one, and buffers to turn into.
    symmetries: Symmetries,
    augment_rng: ChaCha8Rng,
    turned: Sample,
    grid: (usize, usize),
    next_worker: usize,
    produced: u64,
    waited: Duration,
    started: Instant,
}

impl Generator {
    /// Starts the workers.
    pub fn start(config: &GeneratorConfig) -> Result<Self, GeneratorError> {
        config.validate()?;
        let mut receivers = Vec::new();
        let mut handles = Vec::new();
        for worker in 0..config.workers {
            let mut source = LabelSource::new(config, worker)?;
            let (tx, rx): (SyncSender<Result<Sample, GeneratorError>>, _) = sync_channel(config.queue);
            handles.push(std::thread::spawn(move || {
                loop {
                    let item = source.next_sample();
                    let failed = item.is_err();
                    if tx.send(item).is_err() || failed {
                        return; // the consumer is gone, or this source cannot go on
                    }
                }
            }));
            receivers.push(rx);
        }
        Ok(Self {
            receivers,
            handles,
            buffer: Vec::with_capacity(config.shuffle_buffer),
            capacity: config.shuffle_buffer,
            rng: episode_rng(config.seed, Stream::Policy),
            symmetries: config.symmetries,
            augment_rng: episode_rng(config.seed, Stream::Augmentation),
            turned: Sample {
                input: Vec::new(),
                target: Vec::new(),
                mask: Vec::new(),
            },
            grid: (config.scenario.rows, config.scenario.cols),
            next_worker: 0,
            produced: 0,
            waited: Duration::ZERO,
            started: Instant::now(),
        })
    }

    /// The next raw sample, from the workers in round-robin order.
    fn pull(&mut self) -> Result<Sample, GeneratorError> {
        let k = self.next_worker;
        self.next_worker = (k + 1) % self.receivers.len();
        let t = Instant::now();
        let item = self.receivers[k]
            .recv()
            .map_err(|_| GeneratorError::WorkerStopped(k))?;
        self.waited += t.elapsed();
        item.map_err(|e| GeneratorError::Worker {
            worker: k,
            source: Box::new(e),
        })
    }

    /// The next sample of the shuffled stream.
    pub fn next_sample(&mut self) -> Result<Sample, GeneratorError> {
        while self.buffer.len() < self.capacity {
            let s = self.pull()?;
            self.buffer.push(s);
        }
        let j = self.rng.random_range(0..self.buffer.len());
        let fresh = self.pull()?;
        let mut out = std::mem::replace(&mut self.buffer[j], fresh);
        if self.symmetries != Symmetries::NONE {
            let k = self.augment_rng.random_range(0..self.symmetries.count());
            self.turn(&mut out, self.symmetries.members()[k]);
        }
        self.produced += 1;
        Ok(out)
    }

    /// Turns `sample` (input, label and mask) by `s`, through the generator's buffers.
    fn turn(&mut self, sample: &mut Sample, s: gridnav_policies::Symmetry) {
        sample.turn(s, self.grid, &mut self.turned);
    }

    /// Skips `n` samples (to resume a stream where a run stopped).
    pub fn skip(&mut self, n: u64) -> Result<(), GeneratorError> {
        for _ in 0..n {
            self.next_sample()?;
        }
        Ok(())
    }

    /// Samples handed out so far: the stream position.
    pub fn position(&self) -> u64 {
        self.produced
    }

    /// Samples per second handed out since the start.
    pub fn throughput(&self) -> f64 {
        self.produced as f64 / self.started.elapsed().as_secs_f64().max(1e-9)
    }

    /// Total time spent waiting for workers.
    pub fn waited(&self) -> Duration {
        self.waited
    }
}

impl Drop for Generator {
    fn drop(&mut self) {
        // Dropping the receivers makes every blocked `send` fail, so the workers return.
        self.receivers.clear();
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}
