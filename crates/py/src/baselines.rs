//! The hand-written baselines, acting on a [`Core`] exactly as `cargo xtask run` runs them.

use crate::env::Core;
use gridnav_env::Action;
use gridnav_policies::{Policy, oracle_path, policy_by_name};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::sync::Mutex;

enum Kind {
    /// A policy of `gridnav_policies::policy_by_name` (greedy, weighted:THETA); the mutex
    /// only makes the class shareable (acting takes `&mut self`, so it is never contended).
    Hand(Mutex<Box<dyn Policy + Send>>),
    /// The route on the true map, planned at the episode's first step.
    Oracle(Vec<Action>),
}

/// A baseline policy: `greedy`, `weighted:THETA` or `oracle`. It keeps no state between
/// steps but the oracle's planned route, which it replans at each new episode.
#[pyclass(module = "gridnav._gridnav")]
pub struct Baseline {
    kind: Kind,
    /// `(core address, episode)` the oracle's route was planned for.
    planned_for: Option<(usize, u64)>,
}

#[pymethods]
impl Baseline {
    /// A baseline by name: `greedy`, `weighted:THETA` (e.g. `weighted:-0.5`) or `oracle`.
    #[new]
    fn new(name: &str) -> PyResult<Self> {
        let kind = match name {
            "oracle" => Kind::Oracle(Vec::new()),
            other => Kind::Hand(Mutex::new(policy_by_name(other).ok_or_else(|| {
                PyValueError::new_err(format!(
                    "unknown policy `{name}`: expected `greedy`, `weighted:THETA` with a finite THETA, or `oracle`"
                ))
            })?)),
        };
        Ok(Self {
            kind,
            planned_for: None,
        })
    }

    /// The policy's name.
    #[getter]
    fn name(&self) -> String {
        match &self.kind {
            Kind::Hand(p) => p.lock().map(|p| p.name()).unwrap_or_default(),
            Kind::Oracle(_) => "oracle".into(),
        }
    }

    /// The action (0 up, 1 down, 2 left, 3 right) for the environment's current step.
    fn act(&mut self, core: &Bound<'_, Core>) -> PyResult<usize> {
        let key = (core.as_ptr() as usize, core.borrow().episode);
        let core = core.borrow();
        if core.seed.is_none() {
            return Err(PyRuntimeError::new_err("no episode yet: call reset() first"));
        }
        let action = match &mut self.kind {
            Kind::Hand(p) => p.get_mut().unwrap_or_else(|e| e.into_inner()).act(&core.map),
            Kind::Oracle(route) => {
                if self.planned_for != Some(key) || core.env.steps() == 0 {
                    let world = core
                        .env
                        .world()
                        .ok_or_else(|| PyRuntimeError::new_err("no episode"))?;
                    let path = oracle_path(world, core.env.scenario().goal)
                        .map_err(|e| PyValueError::new_err(e.to_string()))?;
                    *route = gridnav_policies::path_actions(&path);
                    self.planned_for = Some(key);
                }
                // Past the route's end (only after stepping off it by hand) it waits upwards,
                // as the CLI's replay does.
                route.get(core.env.steps()).copied().unwrap_or(Action::Up)
            }
        };
        Ok(action.index())
    }
}
