//! The NN policy's decision step, written once (SPEC 9, paper Algorithm 1): a per-episode
//! [`ControllerSession`] owns what one episode's decisions need (the model's input writer,
//! the belief filter, the value map, the policy stream and the symmetry scratch) and splits a
//! decision into the two halves around a forward pass, so that one episode at a time
//! ([`crate::NnPolicy`]), every episode of a suite in one batch ([`crate::lockstep`]), a model
//! outside Rust (the Python `Controller`) and the teacher's own map
//! ([`crate::TeacherFed`]) all decide the same way.
//!
//! Per step: [`ControllerSession::observe`] once (the evidence and the belief filter take
//! in the step's observation), [`ControllerSession::write_input`] (the network's input for
//! the map the controller acts on, turned by the controller's symmetries), the prediction,
//! then [`ControllerSession::decide`]. Where the model's input is settled
//! ([`InputSpec::settled`]: a residual student's label known to be its teacher layer), the
//! decision acts on that layer and needs no prediction
//! ([`ControllerSession::needs_prediction`]).

use crate::controller::{Ties, ValueMapConfig};
use crate::input::{InputSpec, InputWriter};
use crate::value_map::ValueMap;
use gridnav_agent::BeliefFilter;
use gridnav_agent::MentalMap;
use gridnav_agent::{Symmetries, UnfitSymmetries};
use gridnav_env::{Action, EpisodeRng, Scenario, Stream, episode_rng};

/// One episode's decisions of Algorithm 1 on a model's predictions (the module's
/// documentation). Reuses its buffers: after the first step it allocates nothing.
#[derive(Debug)]
pub struct ControllerSession {
    writer: InputWriter,
    filter: Option<BeliefFilter>,
    values: ValueMap,
    rng: EpisodeRng,
    symmetries: Symmetries,
    /// The untransformed input, where the controller averages over symmetries.
    single: Vec<f32>,
    /// The prediction the last decision acted on (averaged over the symmetries), `[rows,
    /// cols]`.
    prediction: Vec<f32>,
    /// Whether this step's input is settled: its teacher layer, copied into `prediction` by
    /// [`ControllerSession::write_input`], is the decision's prediction.
    settled: bool,
    /// With [`Ties::Teacher`] and a teacher layer: this step's teacher layer, `[rows, cols]`,
    /// from [`ControllerSession::write_input`] (empty otherwise: the ties go in action order).
    teacher_layer: Vec<f32>,
}

impl ControllerSession {
    /// A session of `controller` feeding a model whose input is `input`, on `scenario`'s grid
    /// and detection curves (the belief filter's): refused where the controller averages
    /// over symmetries that do not map the grid onto itself. Call
    /// [`ControllerSession::reset`] before the first step.
    pub fn for_scenario(
        controller: ValueMapConfig,
        input: &InputSpec,
        scenario: &Scenario,
    ) -> Result<Self, UnfitSymmetries> {
        let (symmetries, rows, cols) = (controller.symmetries, scenario.rows, scenario.cols);
        if !symmetries.fit(rows, cols) {
            return Err(UnfitSymmetries {
                count: symmetries.count(),
                rows,
                cols,
            });
        }
        Ok(Self::unchecked(controller, input, scenario))
    }

    /// [`Self::for_scenario`] for a controller that averages over no symmetries, which fits
    /// every grid: nothing to refuse.
    pub(crate) fn without_symmetries(
        controller: ValueMapConfig,
        input: &InputSpec,
        scenario: &Scenario,
    ) -> Self {
        let controller = ValueMapConfig {
            symmetries: Symmetries::NONE,
            ..controller
        };
        Self::unchecked(controller, input, scenario)
    }

    /// The session, its symmetries already checked against the grid.
    fn unchecked(controller: ValueMapConfig, input: &InputSpec, scenario: &Scenario) -> Self {
        let symmetries = controller.symmetries;
        Self {
            writer: InputWriter::of(input),
            filter: controller
                .belief
                .map(|t| BeliefFilter::new(t, scenario.detection.clone())),
            values: ValueMap::new(controller),
            rng: episode_rng(0, Stream::Policy),
            symmetries,
            single: Vec::new(),
            prediction: Vec::new(),
            settled: false,
            teacher_layer: Vec::new(),
        }
    }

    /// Starts the episode of `seed`: the policy stream is the episode's (so every driver
    /// draws the same destinations), the value map, evidence and filter empty.
    pub fn reset(&mut self, seed: u64) {
        self.rng = episode_rng(seed, Stream::Policy);
        self.values.reset(0);
        self.writer.reset(seed);
        if let Some(f) = &mut self.filter {
            f.reset();
        }
    }

    /// The model's input.
    pub fn input_spec(&self) -> &InputSpec {
        self.writer.spec()
    }

    /// Forward-pass samples per decision: the controller's symmetries (1 without).
    pub fn samples(&self) -> usize {
        self.symmetries.count()
    }

    /// Takes in the step's observation, once per step: the evidence of the input's `C_T`
    /// (every detection, filtered or not) and the belief filter.
    pub fn observe(&mut self, map: &MentalMap) {
        // What `write_input` notes of this step's input (a step without it has none).
        self.settled = false;
        self.teacher_layer.clear();
        self.writer.observe(map);
        if let Some(f) = &mut self.filter {
            f.filter(map);
        }
    }

    /// The map the network sees and the controller acts on this step: `map`, or with the
    /// belief filter its filtered copy (as of the last [`ControllerSession::observe`]).
    pub fn seen<'a>(&'a self, map: &'a MentalMap) -> &'a MentalMap {
        seen(&self.filter, map)
    }

    /// Writes this step's network input into `block`: [`ControllerSession::samples`] inputs
    /// `[channels, rows, cols]` one after another (the identity first, then the turned ones),
    /// and notes whether it is settled ([`ControllerSession::needs_prediction`]).
    pub fn write_input(&mut self, map: &MentalMap, block: &mut [f32]) {
        let seen = seen(&self.filter, map);
        let single = if self.symmetries == Symmetries::NONE {
            self.writer.write(seen, block);
            &block[..self.writer.channels() * seen.len()]
        } else {
            self.single.resize(self.writer.channels() * seen.len(), 0.0);
            self.writer.write(seen, &mut self.single);
            self.symmetries
                .write_inputs(&self.single, seen.rows(), seen.cols(), block);
            &self.single
        };
        let spec = self.writer.spec();
        if let Some(c) = spec
            .teacher_channel()
            .filter(|_| self.values.config().ties == Ties::Teacher)
        {
            let n = seen.len();
            self.teacher_layer.resize(n, 0.0);
            self.teacher_layer.copy_from_slice(&single[c * n..(c + 1) * n]);
        }
        let settled = spec.settled(single);
        self.settled = settled.is_some();
        if let Some(layer) = settled {
            self.prediction.resize(layer.len(), 0.0);
            self.prediction.copy_from_slice(layer);
        }
    }

    /// Whether this step's decision needs the network's prediction: false where the input
    /// written last is settled ([`InputSpec::settled`]), for which
    /// [`ControllerSession::decide`] acts on the teacher layer and ignores its `predictions`.
    pub fn needs_prediction(&self) -> bool {
        !self.settled
    }

    /// The move for this step, given the predictions of [`ControllerSession::write_input`]'s
    /// inputs (`[samples, rows, cols]`): averaged over the symmetries (turned back), then
    /// Algorithm 1's value map on the map the controller acts on. Where the input is settled,
    /// the teacher layer instead (`predictions` unread: it may be empty).
    pub fn decide(&mut self, map: &MentalMap, predictions: &[f32]) -> Action {
        let seen = seen(&self.filter, map);
        self.prediction.resize(seen.len(), 0.0);
        // A settled step's prediction is the teacher layer, copied by `write_input`.
        if !self.settled {
            if self.symmetries == Symmetries::NONE {
                self.prediction.copy_from_slice(predictions);
            } else {
                self.symmetries
                    .average(predictions, seen.rows(), seen.cols(), &mut self.prediction);
            }
        }
        let teacher_layer = (!self.teacher_layer.is_empty()).then_some(&self.teacher_layer[..]);
        self.values
            .update_with_teacher_layer(seen, &self.prediction, teacher_layer, &mut self.rng)
    }

    /// The prediction the last decision acted on, row-major.
    pub fn prediction(&self) -> &[f32] {
        &self.prediction
    }

    /// The value map.
    pub fn value_map(&self) -> &ValueMap {
        &self.values
    }
}

/// The map the controller acts on: the belief filter's last copy of `map`, or `map` itself
/// (a free function, so that the session's other fields stay borrowable beside it).
fn seen<'a>(filter: &'a Option<BeliefFilter>, map: &'a MentalMap) -> &'a MentalMap {
    filter.as_ref().and_then(BeliefFilter::last).unwrap_or(map)
}
