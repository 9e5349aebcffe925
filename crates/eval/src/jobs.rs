//! Many episodes on all cores: every `(column, seed)` job of a table of runs (policies or
//! thetas by seeds), the engine behind `eval` and `sweep`. [`gridnav_controller`] is its
//! counterpart for the NN policy, which batches its predictions instead.

use crate::spec::PolicySpec;
use gridnav_controller::ValueMapConfig;
use gridnav_env::{EnvError, Scenario};
use gridnav_teachers::Policy;
use gridnav_teachers::{EpisodeRecord, RunError, Runner};
use rayon::prelude::*;

/// What drives the agent in one column of a grid of runs.
pub enum Driver {
    /// A policy that sees only the mental map.
    Policy(Box<dyn Policy + Send>),
    /// The oracle, which walks the shortest route on the true map.
    Oracle,
}

impl Driver {
    /// The driver of the policy `spec` names on `scenario` (`controller` where the name
    /// gives none), for a job of [`run_jobs`]; `None` for `nn`, which needs a trained model.
    /// Only a scenario that cannot make an environment fails to build a policy, and
    /// [`run_jobs`] has refused such a scenario before it asks for a driver.
    pub fn of(spec: PolicySpec, controller: ValueMapConfig, scenario: &Scenario) -> Option<Driver> {
        match spec {
            PolicySpec::Oracle => Some(Driver::Oracle),
            spec => spec
                .build(controller, scenario)
                .expect("run_jobs checked the scenario")
                .map(Driver::Policy),
        }
    }
}

/// Why a grid of runs failed.
#[derive(Debug, thiserror::Error)]
pub enum JobsError {
    /// The scenario cannot make an environment.
    #[error(transparent)]
    Scenario(#[from] EnvError),
    /// One episode failed: which column and seed, and why.
    #[error("{column} on seed {seed}: {source}")]
    Episode {
        /// The column's name.
        column: String,
        /// The episode's seed.
        seed: u64,
        /// What went wrong.
        #[source]
        source: RunError,
    },
}

/// Runs every `(column, seed)` pair over rayon's pool; returns, per column, the records in
/// seed order. `driver(column)` makes a fresh driver for each episode; `names[column]`
/// names it in errors; `on_episode()` is called once per finished episode (a progress bar).
pub fn run_jobs(
    scenario: &Scenario,
    names: &[String],
    seeds: &[u64],
    driver: impl Fn(usize) -> Driver + Sync,
    on_episode: impl Fn() + Sync,
) -> Result<Vec<Vec<EpisodeRecord>>, JobsError> {
    // A scenario that cannot make an environment fails here, once, not in every worker.
    Runner::new(scenario.clone())?;
    let columns = names.len();
    let jobs: Vec<(usize, u64)> = (0..columns)
        .flat_map(|c| seeds.iter().map(move |&s| (c, s)))
        .collect();
    let results: Vec<(usize, EpisodeRecord)> = jobs
        .par_iter()
        .map_init(
            || Runner::new(scenario.clone()).expect("the same scenario made a runner above"),
            |runner, &(c, seed)| {
                let fail = |source: RunError| JobsError::Episode {
                    column: names[c].clone(),
                    seed,
                    source,
                };
                let record = match driver(c) {
                    Driver::Policy(mut p) => runner.run(p.as_mut(), seed),
                    Driver::Oracle => runner.run_oracle(seed),
                }
                .map_err(fail)?;
                on_episode();
                Ok((c, record))
            },
        )
        .collect::<Result<_, JobsError>>()?;
    let mut per_column: Vec<Vec<EpisodeRecord>> = vec![Vec::new(); columns];
    for (c, record) in results {
        per_column[c].push(record);
    }
    Ok(per_column)
}
