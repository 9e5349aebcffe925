//! Many environments stepped together on all cores, writing straight into numpy arrays.

use crate::env::{Core, LAYERS, cell};
use crate::{Actions, Move, env_error, scenario};
use gridnav_env::EnvError;
use gridnav_policies::InputScaling;
use numpy::{PyReadonlyArray1, PyReadwriteArray1, PyReadwriteArray2, PyReadwriteArray4};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rayon::prelude::*;

/// One environment of the vector and where its episodes' seeds come from.
struct Slot {
    core: Core,
    /// The next episode's seed; each reset adds `num_envs`, so the slots' seeds never meet.
    next_seed: u64,
    /// The episode ended on the last step: the next step resets it instead (Gymnasium's
    /// next-step autoreset).
    ended: bool,
    /// The target cleared on the last step, if any.
    cleared: Option<gridnav_env::Pos>,
}

/// The outputs of one step, one row or entry per environment.
struct Outputs<'a> {
    observations: &'a mut [f32],
    rewards: &'a mut [f64],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
    /// `(row, col, steps, found_true_target, moved, walked)` per environment.
    agents: &'a mut [i64],
}

/// `num_envs` environments of one scenario, stepped in parallel (rayon) with Gymnasium 1.x
/// next-step autoreset. `reset(seed)` starts environment `i` on episode seed `seed + i`; its
/// `k`-th automatic reset after that uses `seed + i + k * num_envs`.
#[pyclass(module = "gridnav._gridnav")]
pub struct VectorCore {
    slots: Vec<Slot>,
    rows: usize,
    cols: usize,
    /// What an action index means, for every environment.
    actions: Actions,
}

/// What [`VectorCore::run`] does to each environment.
#[derive(Clone, Copy)]
enum Mode<'a> {
    /// Step it with its action (a step or a waypoint walk), or reset it where its episode
    /// ended on the last step.
    Step(&'a [Move]),
    /// Reset it.
    ResetAll,
    /// Reset it where its episode ended on the last step; leave the others' outputs alone.
    ResetEnded,
}

/// Columns of the `agents` output of [`VectorCore::step`]: row, col, steps this episode,
/// found the true target on this step, moved on this step, environment steps this action
/// took (1 for a step, a waypoint walk's length).
const AGENT_COLUMNS: usize = 6;

impl VectorCore {
    fn shape_error(what: &str, want: &[usize], got: &[usize]) -> PyErr {
        PyValueError::new_err(format!("{what} must have shape {want:?}, not {got:?}"))
    }

    fn run(&mut self, mode: Mode<'_>, out: Outputs<'_>) -> Result<(), EnvError> {
        let n = self.rows * self.cols;
        let stride = self.slots.len() as u64;
        let Outputs {
            observations,
            rewards,
            terminated,
            truncated,
            agents,
        } = out;
        self.slots
            .par_iter_mut()
            .zip(observations.par_chunks_mut(LAYERS * n))
            .zip(rewards.par_iter_mut())
            .zip(terminated.par_iter_mut())
            .zip(truncated.par_iter_mut())
            .zip(agents.par_chunks_mut(AGENT_COLUMNS))
            .enumerate()
            .try_for_each(|(i, (((((slot, obs), reward), term), trunc), agent))| {
                if matches!(mode, Mode::ResetEnded) && !slot.ended {
                    return Ok(());
                }
                let (mut found, mut moved, mut walked) = (false, false, 0);
                slot.cleared = None;
                match mode {
                    Mode::Step(actions) if !slot.ended => {
                        let done = slot.core.act(actions[i])?;
                        *reward = done.reward;
                        *term = done.terminated;
                        *trunc = done.truncated;
                        found = done.found_true_target;
                        moved = done.moved;
                        walked = done.walked;
                        slot.cleared = done.cleared;
                        slot.ended = done.terminated || done.truncated;
                    }
                    _ => {
                        slot.core.start(slot.next_seed)?;
                        slot.next_seed = slot.next_seed.wrapping_add(stride);
                        slot.ended = false;
                        *reward = 0.0;
                        *term = false;
                        *trunc = false;
                    }
                }
                slot.core.map.write_input(obs, InputScaling::RAW);
                let a = slot.core.env.agent();
                agent.copy_from_slice(&[
                    a.row as i64,
                    a.col as i64,
                    slot.core.env.steps() as i64,
                    found as i64,
                    moved as i64,
                    walked as i64,
                ]);
                Ok(())
            })
    }
}

#[pymethods]
impl VectorCore {
    /// `num_envs` environments of a built-in scenario or a scenario file, whose actions are
    /// `"steps"` (0-3) or `"waypoints"` (0-15).
    #[new]
    #[pyo3(signature = (num_envs, scenario_name, actions = "steps"))]
    fn new(num_envs: usize, scenario_name: &str, actions: &str) -> PyResult<Self> {
        let actions = Actions::parse(actions)?;
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        let s = scenario(scenario_name)?;
        let (rows, cols) = (s.rows, s.cols);
        let slots = (0..num_envs)
            .map(|_| {
                Ok(Slot {
                    core: Core::with_scenario(s.clone(), actions)?,
                    next_seed: 0,
                    ended: true,
                    cleared: None,
                })
            })
            .collect::<PyResult<Vec<_>>>()?;
        Ok(Self {
            slots,
            rows,
            cols,
            actions,
        })
    }

    /// Environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.slots.len()
    }

    /// Starts every environment: environment `i` on episode seed `seeds[i]` (one per
    /// environment). Writes the first observations into `observations` (`float32 (num_envs,
    /// 6, rows, cols)`) and `(row, col, steps, found, moved, walked)` into `agents`
    /// (`int64 (num_envs, 6)`).
    fn reset(
        &mut self,
        py: Python<'_>,
        seeds: Vec<u64>,
        mut observations: PyReadwriteArray4<'_, f32>,
        mut agents: PyReadwriteArray2<'_, i64>,
    ) -> PyResult<()> {
        let k = self.slots.len();
        if seeds.len() != k {
            return Err(Self::shape_error("seeds", &[k], &[seeds.len()]));
        }
        for (slot, seed) in self.slots.iter_mut().zip(seeds) {
            slot.next_seed = seed;
        }
        self.start(py, Mode::ResetAll, &mut observations, &mut agents)
    }

    /// Steps every environment with its action (`int64 (num_envs,)`: 0-3, or 0-15 with
    /// waypoints, each walked to its end, its rewards summed); an environment
    /// whose episode ended on the previous step is reset instead (its action is ignored, its
    /// reward is 0). Writes into the given arrays: `observations float32 (num_envs, 6, rows,
    /// cols)`, `rewards float64 (num_envs,)`, `terminated bool`, `truncated bool`, `agents
    /// int64 (num_envs, 6)` (row, col, steps this episode, found the true target, moved,
    /// environment steps this action took).
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray1<'_, i64>,
        mut observations: PyReadwriteArray4<'_, f32>,
        mut rewards: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut agents: PyReadwriteArray2<'_, i64>,
    ) -> PyResult<()> {
        let k = self.slots.len();
        let raw = actions.as_slice()?;
        if raw.len() != k {
            return Err(Self::shape_error("actions", &[k], &[raw.len()]));
        }
        let set = self.actions;
        let actions: Vec<Move> = raw.iter().map(|&a| set.action(a)).collect::<PyResult<_>>()?;
        let obs = self.check_observations(&mut observations)?;
        let agents = Self::check_agents(&mut agents, k)?;
        let mut vectors = [
            ("rewards", rewards.as_array().len()),
            ("terminated", terminated.as_array().len()),
            ("truncated", truncated.as_array().len()),
        ]
        .into_iter();
        if let Some((what, len)) = vectors.find(|&(_, len)| len != k) {
            return Err(Self::shape_error(what, &[k], &[len]));
        }
        let rewards = rewards.as_slice_mut()?;
        let terminated = terminated.as_slice_mut()?;
        let truncated = truncated.as_slice_mut()?;
        py.detach(|| {
            self.run(
                Mode::Step(&actions),
                Outputs {
                    observations: obs,
                    rewards,
                    terminated,
                    truncated,
                    agents,
                },
            )
        })
        .map_err(env_error)
    }

    /// Starts the next episode (its next seed) of every environment whose episode ended on
    /// the last step, at once instead of on the next step (stable-baselines3's autoreset):
    /// writes its first observation into its row of `observations` and its `(row, col, 0,
    /// 0, 0, 0)` into `agents`, and leaves the other environments' rows as they are. Returns
    /// how many it started.
    fn reset_ended(
        &mut self,
        py: Python<'_>,
        mut observations: PyReadwriteArray4<'_, f32>,
        mut agents: PyReadwriteArray2<'_, i64>,
    ) -> PyResult<usize> {
        let ended = self.slots.iter().filter(|s| s.ended).count();
        self.start(py, Mode::ResetEnded, &mut observations, &mut agents)?;
        Ok(ended)
    }

    /// Per environment, what the single environment's `info` holds beside the agent and the
    /// step count: `(seed, detections, cleared)`, the episode's seed, this step's detected
    /// cells `[(row, col), ...]` and the target cleared on this step (`None` if none).
    #[allow(clippy::type_complexity)]
    fn events(&self) -> PyResult<Vec<(u64, Vec<(usize, usize)>, Option<(usize, usize)>)>> {
        self.slots
            .iter()
            .map(|slot| {
                Ok((
                    slot.core.started()?,
                    slot.core.detections(),
                    slot.cleared.map(cell),
                ))
            })
            .collect()
    }

    /// The text scene of environment `index` (see `Core.render_text`).
    fn render_text(&self, index: usize) -> PyResult<String> {
        self.core(index)?.text()
    }

    /// The RGB scene of environment `index` (see `Core.render`).
    fn render<'py>(&self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
        self.core(index)?.rgb_array(py)
    }
}

impl VectorCore {
    /// Starts episodes as `mode` (a reset) says, writing their first observations and agent
    /// rows; a reset has no rewards or flags to report.
    fn start(
        &mut self,
        py: Python<'_>,
        mode: Mode<'_>,
        observations: &mut PyReadwriteArray4<'_, f32>,
        agents: &mut PyReadwriteArray2<'_, i64>,
    ) -> PyResult<()> {
        let k = self.slots.len();
        let obs = self.check_observations(observations)?;
        let agents = Self::check_agents(agents, k)?;
        let (mut rewards, mut terminated, mut truncated) = (vec![0.0; k], vec![false; k], vec![false; k]);
        py.detach(|| {
            self.run(
                mode,
                Outputs {
                    observations: obs,
                    rewards: &mut rewards,
                    terminated: &mut terminated,
                    truncated: &mut truncated,
                    agents,
                },
            )
        })
        .map_err(env_error)
    }

    /// Environment `index`, or the error naming it.
    fn core(&self, index: usize) -> PyResult<&Core> {
        self.slots
            .get(index)
            .map(|slot| &slot.core)
            .ok_or_else(|| PyValueError::new_err(format!("no environment {index}")))
    }

    fn check_observations<'a>(
        &self,
        observations: &'a mut PyReadwriteArray4<'_, f32>,
    ) -> PyResult<&'a mut [f32]> {
        let want = [self.slots.len(), LAYERS, self.rows, self.cols];
        let got = observations.as_array().shape().to_vec();
        if got != want {
            return Err(Self::shape_error("observations", &want, &got));
        }
        Ok(observations.as_slice_mut()?)
    }

    fn check_agents<'a>(agents: &'a mut PyReadwriteArray2<'_, i64>, k: usize) -> PyResult<&'a mut [i64]> {
        let got = agents.as_array().shape().to_vec();
        if got != [k, AGENT_COLUMNS] {
            return Err(Self::shape_error("agents", &[k, AGENT_COLUMNS], &got));
        }
        Ok(agents.as_slice_mut()?)
    }
}
