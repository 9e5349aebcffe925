//! Algorithm 1's value-map controller, driven by predictions from any model (a PyTorch U-Net,
//! say), acting on a [`Core`] exactly as the NN policy of `cargo xtask eval` acts.

use crate::env::{Core, LAYERS};
use gridnav_policies::{
    ControllerSession, InputScaling, InputSpec, Predictor, TeacherPredictor, ValueMapConfig,
};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// What the controller keeps of one episode: the NN policy's own controller session.
struct Episode {
    /// `(core id, episode)` it belongs to: the core's own number, never reused.
    key: (u64, u64),
    /// The environment's step the session last took in (it observes each step once).
    observed_at: Option<usize>,
    session: ControllerSession,
}

/// The controller of `--controller SPEC` (`paper/walk=128` is `eval`'s default): the value
/// map `V` over the predicted destination map and its action choice (SPEC 9), with its own
/// random stream seeded by the episode's seed as the Rust evaluation seeds it.
#[pyclass(module = "gridnav._gridnav")]
pub struct Controller {
    config: ValueMapConfig,
    /// The model's input (a checkpoint manifest's `input` block); `None`: the paper's six
    /// layers, their scaling given at each `network_input`.
    input: Option<InputSpec>,
    episode: Option<Episode>,
    /// The flawless predictor of `teacher_prediction`.
    teacher: TeacherPredictor,
}

impl Controller {
    /// This episode's session, new at the first call of an episode, brought up to the
    /// environment's current step.
    fn episode(&mut self, core: &Bound<'_, Core>) -> PyResult<&mut Episode> {
        let core = core.borrow();
        let key = (core.id, core.episode);
        let seed = core.started()?;
        if self.episode.as_ref().is_none_or(|e| e.key != key) {
            // The model's layers (the paper's six unless given); the scenario's curves for the
            // belief filter.
            let mut session =
                ControllerSession::for_scenario(self.config, &self.spec_of_input(), core.env.scenario())
                    .map_err(|e| PyValueError::new_err(e.to_string()))?;
            session.reset(seed);
            self.episode = Some(Episode {
                key,
                observed_at: None,
                session,
            });
        }
        let episode = self.episode.as_mut().expect("set above");
        let step = core.env.steps();
        if episode.observed_at != Some(step) {
            episode.session.observe(&core.map);
            episode.observed_at = Some(step);
        }
        Ok(episode)
    }

    /// The model's input: the one given, or the paper's six layers unscaled.
    fn spec_of_input(&self) -> InputSpec {
        self.input.clone().unwrap_or_default()
    }

    /// The input layers of the map the controller acts on (with `belief=...`, only the
    /// detections the filter keeps), `[6, rows, cols]` flattened, scaled by `scaling`.
    fn input(&mut self, core: &Bound<'_, Core>, scaling: InputScaling) -> PyResult<Vec<f32>> {
        let episode = self.episode(core)?;
        let core = core.borrow();
        Ok(episode.session.seen(&core.map).input(scaling))
    }
}

#[pymethods]
impl Controller {
    /// The controller of a spec as `--controller` takes it: `paper` or `tuned`, then
    /// `/key=value` overrides (`paper/walk=128/belief=0.1`), feeding a model whose input is
    /// `input` (a checkpoint manifest's `input` block as JSON; none: the paper's six layers).
    #[new]
    #[pyo3(signature = (spec, input=None))]
    fn new(spec: &str, input: Option<&str>) -> PyResult<Self> {
        let input = input
            .map(|text| {
                serde_json::from_str::<InputSpec>(text)
                    .map_err(|e| PyValueError::new_err(format!("input `{text}`: {e}")))
            })
            .transpose()?;
        let config: ValueMapConfig = spec
            .parse()
            .map_err(|e| PyValueError::new_err(format!("controller `{spec}`: {e}")))?;
        if config.symmetries.count() > 1 {
            // `act` takes one prediction; averaging K turned ones would need K of them.
            return Err(PyValueError::new_err(format!(
                "controller `{spec}`: symmetries={} averages that many forward passes inside `cargo xtask \
                 eval`; this controller takes one prediction per step (average turned predictions \
                 yourself, or leave symmetries out)",
                config.symmetries.count()
            )));
        }
        Ok(Self {
            config,
            input,
            episode: None,
            teacher: TeacherPredictor::new(1.0),
        })
    }

    /// The spec, every setting written out.
    #[getter]
    fn spec(&self) -> String {
        self.config.to_string()
    }

    /// The number of input layers `network_input` writes.
    #[getter]
    fn channels(&self) -> usize {
        self.input.as_ref().map_or(LAYERS, InputSpec::channels)
    }

    /// The input layers' names, in channel order.
    #[getter]
    fn layer_names(&self) -> Vec<String> {
        self.spec_of_input().layer_names()
    }

    /// The network's input for the environment's current step, `float32 (channels, rows,
    /// cols)`, of the map the controller acts on (with `belief=...`, only the detections the
    /// belief filter keeps): the model's layers as its input spec writes them, or without
    /// one the paper's six with `M_P` and `M_T` multiplied by `scaling` (`(path, targets)`).
    #[pyo3(signature = (core, scaling=None))]
    fn network_input<'py>(
        &mut self,
        py: Python<'py>,
        core: &Bound<'py, Core>,
        scaling: Option<(f32, f32)>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let (rows, cols) = shape_of(core);
        let values = match (scaling, &self.input) {
            (Some((path, targets)), None) => self.input(core, InputScaling { path, targets })?,
            (Some(_), Some(spec)) => {
                return Err(PyValueError::new_err(format!(
                    "this controller's input ({}) scales as its model was trained: call \
                     network_input(env) without input_scaling",
                    spec.describe()
                )));
            }
            (None, _) => {
                let channels = self.channels();
                let episode = self.episode(core)?;
                let core = core.borrow();
                let mut block = vec![0.0; channels * rows * cols];
                episode.session.write_input(&core.map, &mut block);
                block
            }
        };
        PyArray1::from_vec(py, values).reshape([self.channels(), rows, cols])
    }

    /// The teacher's destination map `D'` (weighted theta = 1, Eqs. 3 and 7) for the
    /// environment's current step, `float32 (rows, cols)`, of the map the controller acts on:
    /// the prediction of a flawless model. Fed to `act`, the controller is the
    /// `nn-perfect` policy of `cargo xtask eval`.
    fn teacher_prediction<'py>(
        &mut self,
        py: Python<'py>,
        core: &Bound<'py, Core>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (rows, cols) = shape_of(core);
        let input = self.input(core, InputScaling::RAW)?;
        let mut out = vec![0.0; rows * cols];
        self.teacher
            .predict(&input, 1, rows, cols, &mut out)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        PyArray1::from_vec(py, out).reshape([rows, cols])
    }

    /// Whether `act` needs the model's prediction for the input `network_input` wrote this
    /// step: false where that input is settled (a model whose manifest's input has
    /// `level_gate`, where no candidate stands below the likeliest: its label is its teacher
    /// layer, the last input layer, on which `act` then decides, reading no prediction).
    /// True before `network_input` is called in a step.
    fn needs_prediction(&mut self, core: &Bound<'_, Core>) -> PyResult<bool> {
        Ok(self.episode(core)?.session.needs_prediction())
    }

    /// The action (0 up, 1 down, 2 left, 3 right) for the environment's current step, given
    /// the model's prediction of the destination map `D'` (`float32 (rows, cols)`, the
    /// sigmoid output) for the input of `network_input` (read only where
    /// `needs_prediction` is true).
    fn act(&mut self, core: &Bound<'_, Core>, prediction: PyReadonlyArray2<'_, f32>) -> PyResult<usize> {
        let (rows, cols) = shape_of(core);
        let shape = prediction.as_array().shape().to_vec();
        if shape != [rows, cols] {
            return Err(PyValueError::new_err(format!(
                "the prediction must have shape [{rows}, {cols}], not {shape:?}"
            )));
        }
        let prediction = prediction.as_slice()?;
        let episode = self.episode(core)?;
        let core = core.borrow();
        Ok(episode.session.decide(&core.map, prediction).index())
    }
}

/// The environment's grid size.
fn shape_of(core: &Bound<'_, Core>) -> (usize, usize) {
    let core = core.borrow();
    (core.map.rows(), core.map.cols())
}
