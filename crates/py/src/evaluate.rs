//! `gridnav.evaluate`: the evaluation of `cargo xtask eval` for the policies that need no
//! trained model, from the same library code ([`gridnav_policies::EvalPlan`], [`gridnav_policies::EvalSummary`]).

use gridnav_policies::{EvalPlan, EvalSummary};
use gridnav_policies::{Suite, ValueMapConfig};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

/// Evaluates `policies` (comma-separated, as `eval --policies`) on the first `episodes` seeds
/// of the suite file `suite`, each compared map for map with `reference` (default
/// `weighted:1` where evaluated), `nn-perfect` under `controller` (default `paper/walk=128`).
/// Returns `eval --json`'s summary as a JSON string. `nn` needs a trained model and the
/// burn backend, which this package does not build: `cargo xtask eval` runs it.
#[pyfunction]
#[pyo3(signature = (suite, policies, episodes=None, reference=None, controller=None))]
pub fn evaluate(
    py: Python<'_>,
    suite: &str,
    policies: &str,
    episodes: Option<usize>,
    reference: Option<&str>,
    controller: Option<&str>,
) -> PyResult<String> {
    let plan = EvalPlan::parse(policies, reference).map_err(|e| PyValueError::new_err(e.to_string()))?;
    if plan.has_nn() {
        return Err(PyValueError::new_err(
            "`nn` needs a trained model and burn, which the Python package does not build: \
             run `cargo xtask eval`, or drive an exported model with your own predictor",
        ));
    }
    let controller: ValueMapConfig = match controller {
        Some(text) => text.parse().map_err(|e: String| PyValueError::new_err(e))?,
        None => ValueMapConfig::default(),
    };
    let suite = Suite::load(std::path::Path::new(suite)).map_err(|e| PyOSError::new_err(crate::chain(&e)))?;
    let seeds = match episodes {
        Some(0) => return Err(PyValueError::new_err("episodes must be at least 1")),
        Some(n) => suite.first(n).to_vec(),
        None => suite.seeds.clone(),
    };
    let records = py
        .detach(|| gridnav_policies::run_hand_written(&plan, &suite.scenario, &seeds, controller, || {}))
        .map_err(|e| PyValueError::new_err(crate::chain(&e)))?;
    let records = gridnav_policies::merge_records(&plan, records, Vec::new());
    Ok(EvalSummary::new(&suite.name, &plan, &records).to_json())
}

/// Merges the `episodes.csv` texts of shards of an evaluation (each `cargo xtask eval` on a
/// suite of some of `suite`'s seeds; `shards` a list of `(origin, text)`) into the
/// `episodes.csv` and `summary.json` texts of `eval` on the whole suite with `policies` and
/// `reference`, on its first `episodes` seeds (all by default). A missing or repeated episode, or a file that is no `episodes.csv`, raises
/// `ValueError` naming it.
#[pyfunction]
#[pyo3(signature = (suite, policies, shards, reference=None, episodes=None))]
pub fn merge_evaluations(
    suite: &str,
    policies: &str,
    shards: Vec<(String, String)>,
    reference: Option<&str>,
    episodes: Option<usize>,
) -> PyResult<(String, String)> {
    let plan = EvalPlan::parse(policies, reference).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let suite = Suite::load(std::path::Path::new(suite)).map_err(|e| PyOSError::new_err(crate::chain(&e)))?;
    let seeds = suite.first(episodes.unwrap_or(usize::MAX));
    gridnav_policies::merge_shards(&suite.name, &plan, seeds, &shards).map_err(PyValueError::new_err)
}

/// The seeds of shard `k` of `count` of a suite's `seeds`: every `count`-th from the `k`-th.
#[pyfunction]
pub fn shard_seeds(seeds: Vec<u64>, k: usize, count: usize) -> PyResult<Vec<u64>> {
    gridnav_policies::shard_seeds(&seeds, k, count).map_err(PyValueError::new_err)
}
