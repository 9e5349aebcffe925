//! # gridnav-policies
//!
//! The agent side of gridnav, with no neural network: the persistent mental map of the
//! paper's Section III-A ([`MentalMap`]), the BFS distance maps of Section III-B
//! ([`DistanceMap`]), the greedy and weighted policies of Section III-C ([`Greedy`],
//! [`Weighted`], Eqs. 3-6) with the destination map of Eq. 7, oracle lower bounds
//! ([`oracle`]), the episode [`Runner`], evaluation [`Suite`]s, policies by name
//! ([`PolicySpec`]) and the parallel evaluator ([`run_jobs`]; [`lockstep`] for the NN policy).
//!
//! ```
//! use gridnav_env::Scenario;
//! use gridnav_policies::{Runner, Weighted};
//! let mut runner = Runner::new(Scenario::sweep()).unwrap();
//! let record = runner.run(&mut Weighted::new(1.0), 7).unwrap();
//! assert!(record.terminated && record.steps >= record.oracle_steps);
//! ```

pub mod belief;
pub mod controller;
pub mod distance;
pub mod evaluation;
pub mod evidence;
pub mod input;
pub mod jobs;
pub mod lockstep;
pub mod map_distances;
pub mod mental_map;
pub mod nn;
pub mod oracle;
pub mod policy;
pub mod predictor;
pub mod rollout;
pub mod runner;
pub mod spec;
pub mod stats;
pub mod suite;
pub mod sweep;
pub mod symmetry;
pub mod teacher;
pub mod teacher_fed;
pub mod teacher_predictor;
pub mod timed;
pub mod value_map;

pub use controller::{Reduction, Sampling, Steering, Ties, ValueMapConfig};
pub use distance::{DistanceMap, UNREACHABLE};
pub use evaluation::{EvalError, EvalPlan, EvalSummary, PolicyRow};
pub use input::{InputLayers, InputWriter};
pub use jobs::{Driver, JobsError, run_jobs};
pub use mental_map::{
    INPUT_CHANNELS, INPUT_LAYERS, InputScaling, MentalMap, OBSERVED_FREE, OBSERVED_WALL, UNOBSERVED,
};
pub use nn::NnPolicy;
pub use oracle::{OracleError, held_karp, oracle_path, oracle_steps};
pub use policy::{
    Greedy, Policy, PredictError, Teacher, Weighted, Weights, best_neighbour, destination_value,
};
pub use predictor::Predictor;
pub use runner::{EpisodeRecord, RunError, Runner};
pub use spec::PolicySpec;
pub use stats::Summary;
pub use suite::{Suite, SuiteError};
pub use symmetry::{Symmetries, Symmetry, UnfitSymmetries};
pub use teacher::TeacherSpec;
pub use teacher_fed::TeacherFed;
pub use teacher_predictor::TeacherPredictor;
pub use value_map::ValueMap;

/// A hand-written policy by its command-line name: `greedy` or `weighted:THETA` (e.g.
/// `weighted:-0.5`); [`PolicySpec`] parses the name.
pub fn policy_by_name(name: &str) -> Option<Box<dyn Policy + Send>> {
    match name.parse::<PolicySpec>().ok()? {
        PolicySpec::Greedy => Some(Box::new(Greedy::new())),
        PolicySpec::Weighted(theta) => Some(Box::new(Weighted::new(theta))),
        _ => None,
    }
}
