//! # gridnav-policies
//!
//! The agent side of gridnav, with no neural network: the persistent mental map of the
//! paper's Section III-A ([`MentalMap`]), the BFS distance maps of Section III-B
//! ([`DistanceMap`]), the greedy and weighted policies of Section III-C ([`Greedy`],
//! [`Weighted`], Eqs. 3-6) with the destination map of Eq. 7, oracle lower bounds
//! ([`oracle_steps`]), the episode [`Runner`], evaluation [`Suite`]s, policies by name
//! ([`PolicySpec`]) and the parallel evaluator ([`run_jobs`]; [`run_lockstep`] for the NN
//! policy). It is the front of four crates, one per layer, each depending only on those below
//! it: [`gridnav_agent`] (the agent's state: mental map, distance maps, evidence, symmetries),
//! [`gridnav_teachers`] (the hand-written policies and teachers, the oracle, the runner),
//! [`gridnav_controller`] (Algorithm 1's controller, the model's input and the NN policy) and
//! [`gridnav_eval`] (suites, policies by name, jobs, statistics, the sweep); every item of
//! theirs is here under the same name.
//!
//! ```
//! use gridnav_env::Scenario;
//! use gridnav_policies::{Runner, Weighted};
//! let mut runner = Runner::new(Scenario::sweep()).unwrap();
//! let record = runner.run(&mut Weighted::new(1.0), 7).unwrap();
//! assert!(record.terminated && record.steps >= record.oracle_steps);
//! ```

pub use gridnav_agent::*;
pub use gridnav_controller::*;
pub use gridnav_eval::*;
pub use gridnav_teachers::*;

/// A hand-written policy by its command-line name: `greedy` or `weighted:THETA` (e.g.
/// `weighted:-0.5`); [`PolicySpec`] parses the name.
pub fn policy_by_name(name: &str) -> Option<Box<dyn Policy + Send>> {
    match name.parse::<PolicySpec>().ok()? {
        PolicySpec::Greedy => Some(Box::new(Greedy::new())),
        PolicySpec::Weighted(theta) => Some(Box::new(Weighted::new(theta))),
        _ => None,
    }
}
