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
    /// gives none), for a job of [`run_jobs`]: refused for `nn`, which needs a trained model
    /// ([`JobsError::NeedsModel`]), and where the policy cannot run on the scenario (a
    /// controller averaging over symmetries that do not map its grid onto itself).
    pub fn of(
        spec: PolicySpec,
        controller: ValueMapConfig,
        scenario: &Scenario,
    ) -> Result<Driver, JobsError> {
        match spec {
            PolicySpec::Oracle => Ok(Driver::Oracle),
            spec => match spec.build(controller, scenario) {
                Ok(Some(policy)) => Ok(Driver::Policy(policy)),
                Ok(None) => Err(JobsError::NeedsModel(spec.to_string())),
                Err(source) => Err(JobsError::Policy {
                    column: spec.to_string(),
                    source,
                }),
            },
        }
    }
}

/// Why a grid of runs failed.
#[derive(Debug, thiserror::Error)]
pub enum JobsError {
    /// The scenario cannot make an environment.
    #[error(transparent)]
    Scenario(#[from] EnvError),
    /// A policy cannot run on the scenario (refused before any episode).
    #[error("{column}: {source}")]
    Policy {
        /// The policy as named.
        column: String,
        /// Why.
        #[source]
        source: RunError,
    },
    /// A policy that needs a trained model (`nn`) was given to the hand-written runs.
    #[error("{0} needs a trained model: it runs in lockstep batches, not as a job")]
    NeedsModel(String),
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
/// A scenario that cannot make an environment, and a column whose driver cannot be made,
/// are refused before any episode runs.
pub fn run_jobs(
    scenario: &Scenario,
    names: &[String],
    seeds: &[u64],
    driver: impl Fn(usize) -> Result<Driver, JobsError> + Sync,
    on_episode: impl Fn() + Sync,
) -> Result<Vec<Vec<EpisodeRecord>>, JobsError> {
    // A scenario that cannot make an environment fails here, once, not in every worker.
    Runner::new(scenario.clone())?;
    let columns = names.len();
    for c in 0..columns {
        driver(c)?;
    }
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
                let record = match driver(c)? {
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A controller that averages over the eight symmetries cannot run on a grid that is not
    /// square: refused with one line before any episode runs, not a panic in a worker.
    #[test]
    fn a_policy_that_cannot_run_on_the_scenario_is_refused_before_any_episode() {
        let scenario = Scenario {
            cols: 96,
            ..Scenario::detection()
        };
        let specs: Vec<PolicySpec> = ["weighted:1", "nn-perfect@paper/symmetries=8"]
            .iter()
            .map(|n| n.parse().unwrap())
            .collect();
        let names: Vec<String> = specs.iter().map(ToString::to_string).collect();
        let ran = AtomicUsize::new(0);
        let driver = |c: usize| Driver::of(specs[c], ValueMapConfig::default(), &scenario);
        let e = run_jobs(&scenario, &names, &[1, 2], driver, || {
            ran.fetch_add(1, Ordering::Relaxed);
        })
        .expect_err("refused");
        let line = e.to_string();
        assert!(line.contains("symmetries") || line.contains("square"), "{line}");
        assert!(line.contains("64 x 96"), "{line}");
        assert!(!line.contains('\n'));
        assert_eq!(
            ran.load(Ordering::Relaxed),
            0,
            "an episode ran before the refusal"
        );
    }

    #[test]
    fn the_nn_policy_is_no_job() {
        let e = Driver::of(
            PolicySpec::Nn(None),
            ValueMapConfig::default(),
            &Scenario::detection(),
        )
        .err()
        .expect("refused");
        assert!(e.to_string().contains("needs a trained model"), "{e}");
    }
}
