//! One environment and the agent's mental map, as seen from Python.

use crate::{Actions, Move, env_error, scenario};
use gridnav_env::{Env, EnvError, Pos, Scenario};
use gridnav_policies::{InputScaling, MentalMap, Waypoints};
use numpy::{PyArray1, PyArray3, PyArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The number of network-input layers in an observation.
pub const LAYERS: usize = gridnav_policies::INPUT_CHANNELS;

/// The number of the next [`Core`] made.
static NEXT_CORE: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// An environment and the mental map built from its observations (SPEC 4 and 6). The
/// observation handed to Python is the six network-input layers `[M_O, M_P, M_t1, M_t2,
/// M_T, M_A]` of the mental map, `float32 (6, rows, cols)`, unscaled.
#[pyclass(module = "gridnav._gridnav")]
pub struct Core {
    /// This core's own number, never given to another core of the process (a controller
    /// keys its episode by it: an address can be reused once a core is freed).
    pub(crate) id: u64,
    pub(crate) env: Env,
    pub(crate) map: MentalMap,
    /// The seed of the current episode (`None` before the first reset).
    pub(crate) seed: Option<u64>,
    /// Episodes started, so that a baseline can tell a new episode from the next step.
    pub(crate) episode: u64,
    /// What an action index means: a step or a waypoint.
    pub(crate) actions: Actions,
    /// The waypoint actions' destinations and walk buffers.
    waypoints: Waypoints,
}

/// What one action did: one step's outcome, or a waypoint walk's summed over its steps.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Outcome {
    /// The reward (summed over a walk).
    pub reward: f64,
    /// The goal was met.
    pub terminated: bool,
    /// `max_steps` was hit.
    pub truncated: bool,
    /// The true target was entered.
    pub found_true_target: bool,
    /// The agent changed cell.
    pub moved: bool,
    /// The (last) target cleared.
    pub cleared: Option<Pos>,
    /// Environment steps taken: 1 for a step action.
    pub walked: usize,
}

impl Core {
    /// An environment for a scenario.
    pub fn with_scenario(scenario: Scenario, actions: Actions) -> PyResult<Self> {
        let (rows, cols) = (scenario.rows, scenario.cols);
        Ok(Self {
            id: NEXT_CORE.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            env: Env::new(scenario).map_err(env_error)?,
            map: MentalMap::new(rows, cols),
            seed: None,
            episode: 0,
            actions,
            waypoints: Waypoints::new(),
        })
    }

    /// Takes one action (a step, or a walk to a waypoint) and updates the mental map.
    pub(crate) fn act(&mut self, action: Move) -> Result<Outcome, EnvError> {
        match action {
            Move::Step(a) => {
                let step = self.env.step(a)?;
                let outcome = Outcome {
                    reward: step.reward,
                    terminated: step.terminated,
                    truncated: step.truncated,
                    found_true_target: step.info.found_true_target,
                    moved: step.info.moved,
                    cleared: step.info.cleared,
                    walked: 1,
                };
                self.map.update(step.observation);
                Ok(outcome)
            }
            Move::Waypoint(w) => {
                if self.env.is_done() {
                    return Err(EnvError::EpisodeOver);
                }
                let walk = self.waypoints.walk(&mut self.env, &mut self.map, w)?;
                Ok(Outcome {
                    reward: walk.reward,
                    terminated: walk.terminated,
                    truncated: walk.truncated,
                    found_true_target: walk.found_true_target,
                    moved: walk.moved,
                    cleared: walk.cleared,
                    walked: walk.steps,
                })
            }
        }
    }

    /// Starts the episode of `seed`.
    pub fn start(&mut self, seed: u64) -> Result<(), EnvError> {
        let first = self.env.reset(seed)?;
        self.map.reset(first);
        self.seed = Some(seed);
        self.episode += 1;
        Ok(())
    }

    /// The current episode's seed, or the error of a call before the first reset.
    pub(crate) fn started(&self) -> PyResult<u64> {
        self.seed
            .ok_or_else(|| PyRuntimeError::new_err("no episode yet: call reset() first"))
    }

    fn observation_array<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let (rows, cols) = (self.map.rows(), self.map.cols());
        PyArray1::from_vec(py, self.map.input(InputScaling::RAW)).reshape([LAYERS, rows, cols])
    }
}

/// A cell as Python sees it, `(row, col)`.
pub(crate) fn cell(p: Pos) -> (usize, usize) {
    (p.row, p.col)
}

#[pymethods]
impl Core {
    /// An environment for a built-in scenario (`detection`, `sweep`, the ladder's
    /// `find-16` ... `find-64`) or a scenario file, whose actions are `"steps"` (0-3) or
    /// `"waypoints"` (0-15).
    #[new]
    #[pyo3(signature = (scenario_name, actions = "steps"))]
    fn new(scenario_name: &str, actions: &str) -> PyResult<Self> {
        Self::with_scenario(scenario(scenario_name)?, Actions::parse(actions)?)
    }

    /// Actions in this environment's set: 4 steps or 16 waypoints.
    #[getter]
    fn action_count(&self) -> usize {
        self.actions.count()
    }

    /// Grid height.
    #[getter]
    fn rows(&self) -> usize {
        self.env.scenario().rows
    }

    /// Grid width.
    #[getter]
    fn cols(&self) -> usize {
        self.env.scenario().cols
    }

    /// The step at which an episode is truncated.
    #[getter]
    fn max_steps(&self) -> usize {
        self.env.scenario().max_steps
    }

    /// The scenario's name.
    #[getter]
    fn scenario_name(&self) -> String {
        self.env.scenario().name.clone()
    }

    /// The scenario as JSON (what `cargo xtask` reads from a `.json` scenario file).
    fn scenario_json(&self) -> PyResult<String> {
        serde_json_string(self.env.scenario())
    }

    /// Starts the episode of `seed` and returns its first observation.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray3<f32>>> {
        self.start(seed).map_err(env_error)?;
        self.observation_array(py)
    }

    /// Takes action `action` (steps: 0 up, 1 down, 2 left, 3 right; waypoints: 0-15, each
    /// walked to its end): returns `(observation, reward, terminated, truncated, info)`, the
    /// reward summed over a walk, `info["walked"]` its steps.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action_index: i64,
    ) -> PyResult<(Bound<'py, PyArray3<f32>>, f64, bool, bool, Bound<'py, PyDict>)> {
        let seed = self.started()?;
        let a = self.actions.action(action_index)?;
        let done = self.act(a).map_err(env_error)?;
        let info = self.info(py)?;
        info.set_item(intern!(py, "seed"), seed)?;
        info.set_item(intern!(py, "moved"), done.moved)?;
        info.set_item(intern!(py, "cleared"), done.cleared.map(cell))?;
        info.set_item(intern!(py, "found_true_target"), done.found_true_target)?;
        info.set_item(intern!(py, "walked"), done.walked)?;
        Ok((
            self.observation_array(py)?,
            done.reward,
            done.terminated,
            done.truncated,
            info,
        ))
    }

    /// The current observation.
    fn observation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        self.started()?;
        self.observation_array(py)
    }

    /// `{"agent": (row, col), "steps": n, "detections": [(row, col), ...]}` of this step.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.started()?;
        let info = PyDict::new(py);
        info.set_item(intern!(py, "agent"), cell(self.env.agent()))?;
        info.set_item(intern!(py, "steps"), self.env.steps())?;
        info.set_item(intern!(py, "detections"), self.detections())?;
        Ok(info)
    }

    /// The agent's cell `(row, col)`.
    fn agent(&self) -> PyResult<(usize, usize)> {
        self.started()?;
        Ok(cell(self.env.agent()))
    }

    /// Actions taken this episode.
    fn steps(&self) -> usize {
        self.env.steps()
    }

    /// The ground truth of the episode, as `cargo xtask map --json` prints it: `{"rows",
    /// "cols", "cells": [str per row], "agent", "targets", "true_target"}` (the start cell).
    fn world<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.started()?;
        let world = self
            .env
            .world()
            .ok_or_else(|| PyRuntimeError::new_err("no episode"))?;
        let out = PyDict::new(py);
        out.set_item("rows", world.grid.rows())?;
        out.set_item("cols", world.grid.cols())?;
        out.set_item("cells", world.grid.to_rows())?;
        out.set_item("agent", cell(world.agent))?;
        let targets: Vec<(usize, usize)> = world.targets.iter().map(|t| cell(t.pos)).collect();
        out.set_item("targets", targets)?;
        out.set_item("true_target", world.true_target().map(cell))?;
        Ok(out)
    }

    /// The scene of this step as an RGB picture, `uint8 (height, width, 3)`: the true map, the
    /// observation and its six layers, as `cargo xtask render` draws them.
    fn render<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        self.rgb_array(py)
    }

    /// The scene of this step as text: the step, the legend and the two panels of `cargo
    /// xtask map` (the true map, and what the agent sees now).
    fn render_text(&self) -> PyResult<String> {
        self.text()
    }
}

impl Core {
    /// This step's detected cells, `[(row, col), ...]`.
    pub(crate) fn detections(&self) -> Vec<(usize, usize)> {
        self.env
            .observation()
            .detections()
            .iter()
            .map(|&p| cell(p))
            .collect()
    }

    /// [`Core::render_text`], for the vector environment too.
    pub(crate) fn text(&self) -> PyResult<String> {
        let seed = self.started()?;
        let scene =
            gridnav_render::text_scene(&self.env).ok_or_else(|| PyRuntimeError::new_err("no episode"))?;
        Ok(format!(
            "seed {seed} step {}, agent {}\n{}\n{scene}",
            self.env.steps(),
            self.env.agent(),
            gridnav_render::LEGEND
        ))
    }
}

impl Core {
    /// The scene of this step as `uint8 (height, width, 3)` (for `render` here and in the
    /// vector environment).
    pub(crate) fn rgb_array<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let seed = self.started()?;
        let picture =
            gridnav_render::scene_rgb(&self.env, seed).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let (h, w) = (picture.height as usize, picture.width as usize);
        PyArray1::from_vec(py, picture.pixels).reshape([h, w, 3])
    }
}

/// A serde value as a JSON string, for Python.
pub(crate) fn serde_json_string<T: serde::Serialize>(value: &T) -> PyResult<String> {
    serde_json::to_string(value).map_err(|e| PyValueError::new_err(e.to_string()))
}
