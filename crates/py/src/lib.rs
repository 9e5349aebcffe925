//! # gridnav-py
//!
//! The Rust half of the Python package `gridnav` (built by maturin from `python/`): the
//! environment with its mental map (`env::Core`), a vectorised environment stepped on all
//! cores (`vector::VectorCore`), the hand-written baselines (`baselines::Baseline`) and
//! the teacher's label stream (`labels::LabelStream`), each a Python class of the extension
//! module `gridnav._gridnav` (nothing links against this crate, so its modules are private). The Gymnasium classes are written in
//! Python on top of these (`python/gridnav/`); no logic of the environment is repeated there.
//!
//! Errors reach Python as `ValueError` (bad arguments), `TypeError` (wrong types, raised by
//! PyO3's conversions) or `RuntimeError` (stepping a finished episode, a stopped label
//! worker); nothing here panics on bad input.

mod baselines;
mod controller;
mod env;
mod evaluate;
mod labels;
mod vector;

use gridnav_env::{Action, EnvError, Scenario};
use gridnav_policies::{WAYPOINT_ACTIONS, Waypoint};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// An error and its causes on one line, `outer: cause: cause of the cause`, as the command
/// line prints them.
pub(crate) fn chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}

/// A Python `ValueError` for a configuration or argument error, `RuntimeError` otherwise.
pub(crate) fn env_error(e: EnvError) -> PyErr {
    match e {
        EnvError::EpisodeOver => PyRuntimeError::new_err(
            "the episode is over (terminated or truncated): call reset() before step()",
        ),
        other => PyValueError::new_err(chain(&other)),
    }
}

/// A scenario by name (`detection`, `sweep`) or from a `.toml`/`.json` file.
pub(crate) fn scenario(name_or_path: &str) -> PyResult<Scenario> {
    // A whole scenario written as JSON (the Python side's keyword overrides of a scenario
    // arrive this way), else a built-in name or a file.
    let resolved = if name_or_path.trim_start().starts_with('{') {
        Scenario::from_json(name_or_path)
    } else {
        Scenario::resolve(name_or_path)
    };
    resolved.map_err(|e| PyValueError::new_err(chain(&e)))
}

/// An action from its index in the SPEC's order (0 up, 1 down, 2 left, 3 right).
pub(crate) fn action(index: i64) -> PyResult<Action> {
    usize::try_from(index)
        .ok()
        .and_then(|i| Action::ALL.get(i).copied())
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "action {index} is not one of 0 (up), 1 (down), 2 (left), 3 (right)"
            ))
        })
}

/// The action set of an environment: the four step actions of SPEC 4, or the sixteen
/// waypoint actions (`gridnav_policies::Waypoint`), each of which walks the mental map to a
/// destination.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Actions {
    /// `"steps"`: 0 up, 1 down, 2 left, 3 right.
    Steps,
    /// `"waypoints"`: `Waypoint::ALL`'s order.
    Waypoints,
}

/// One action of either set.
#[derive(Clone, Copy, Debug)]
pub enum Move {
    /// One step.
    Step(Action),
    /// A walk to a waypoint.
    Waypoint(Waypoint),
}

impl Actions {
    /// The set named `name` (`"steps"` or `"waypoints"`).
    pub(crate) fn parse(name: &str) -> PyResult<Self> {
        match name {
            "steps" => Ok(Self::Steps),
            "waypoints" => Ok(Self::Waypoints),
            other => Err(PyValueError::new_err(format!(
                "actions must be 'steps' or 'waypoints', not {other:?}"
            ))),
        }
    }

    /// Actions in the set.
    pub(crate) fn count(self) -> usize {
        match self {
            Self::Steps => Action::ALL.len(),
            Self::Waypoints => WAYPOINT_ACTIONS,
        }
    }

    /// The action of index `index` in this set.
    pub(crate) fn action(self, index: i64) -> PyResult<Move> {
        match self {
            Self::Steps => action(index).map(Move::Step),
            Self::Waypoints => usize::try_from(index)
                .ok()
                .and_then(Waypoint::from_index)
                .map(Move::Waypoint)
                .ok_or_else(|| {
                    PyValueError::new_err(format!("waypoint action {index} is not in 0..{WAYPOINT_ACTIONS}"))
                }),
        }
    }
}

/// The extension module `gridnav._gridnav`.
#[pymodule]
fn _gridnav(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<env::Core>()?;
    m.add_class::<vector::VectorCore>()?;
    m.add_class::<baselines::Baseline>()?;
    m.add_class::<controller::Controller>()?;
    m.add_class::<labels::LabelStream>()?;
    m.add_function(wrap_pyfunction!(evaluate::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::merge_evaluations, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::shard_seeds, m)?)?;
    m.add("INPUT_LAYERS", gridnav_policies::INPUT_LAYERS.to_vec())?;
    m.add("WAYPOINT_ACTIONS", WAYPOINT_ACTIONS)?;
    m.add(
        "ACTIONS",
        Action::ALL
            .iter()
            .map(|a| format!("{a:?}").to_lowercase())
            .collect::<Vec<_>>(),
    )?;
    Ok(())
}
