//! The hand-written baselines, acting on a [`Core`] exactly as `cargo xtask run` runs them.

use crate::env::Core;
use gridnav_env::Action;
use gridnav_policies::{Greedy, Policy, Weighted, oracle_path};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

enum Kind {
    Greedy(Greedy),
    Weighted(Weighted),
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
            "greedy" => Kind::Greedy(Greedy::new()),
            "oracle" => Kind::Oracle(Vec::new()),
            other => match other.strip_prefix("weighted:").map(str::parse::<f32>) {
                Some(Ok(theta)) if theta.is_finite() => Kind::Weighted(Weighted::new(theta)),
                _ => {
                    return Err(PyValueError::new_err(format!(
                        "unknown policy `{name}`: expected `greedy`, `weighted:THETA` with a finite THETA, or `oracle`"
                    )));
                }
            },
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
            Kind::Greedy(p) => p.name(),
            Kind::Weighted(p) => p.name(),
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
            Kind::Greedy(p) => p.act(&core.map),
            Kind::Weighted(p) => p.act(&core.map),
            Kind::Oracle(route) => {
                if self.planned_for != Some(key) || core.env.steps() == 0 {
                    let world = core
                        .env
                        .world()
                        .ok_or_else(|| PyRuntimeError::new_err("no episode"))?;
                    let path = oracle_path(world, core.env.scenario().goal)
                        .map_err(|e| PyValueError::new_err(e.to_string()))?;
                    *route = gridnav_policies::oracle::path_actions(&path);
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
