//! # gridnav-policies
//!
//! The agent side of gridnav, with no neural network: the persistent mental map of the
//! paper's Section III-A ([`MentalMap`]), the BFS distance maps of Section III-B
//! ([`DistanceMap`]), the greedy and weighted policies of Section III-C ([`Greedy`],
//! [`Weighted`], Eqs. 3-6) with the destination map of Eq. 7, oracle lower bounds
//! ([`oracle_steps`]), the episode [`Runner`], evaluation [`Suite`]s, policies by name
//! ([`PolicySpec`]) and the parallel evaluator ([`run_jobs`]; [`run_lockstep`] for the NN
//! policy). Its modules are private: every public item has one path, the crate's root, listed
//! below by layer.
//!
//! ```
//! use gridnav_env::Scenario;
//! use gridnav_policies::{Runner, Weighted};
//! let mut runner = Runner::new(Scenario::sweep()).unwrap();
//! let record = runner.run(&mut Weighted::new(1.0), 7).unwrap();
//! assert!(record.terminated && record.steps >= record.oracle_steps);
//! ```

mod belief;
mod controller;
mod distance;
mod evaluation;
mod evidence;
mod input;
mod jobs;
mod lockstep;
mod map_distances;
mod mental_map;
mod nn;
mod oracle;
mod policy;
mod predictor;
mod runner;
mod session;
mod spec;
mod stats;
mod suite;
mod sweep;
mod symmetry;
mod teacher;
mod teacher_fed;
mod teacher_predictor;
mod timed;
mod value_map;

// The agent's state: the mental map, its distance maps, the evidence about detections, the
// network's input, the grid's symmetries.
pub use distance::{BLOCKED, DistanceMap, Padded, UNREACHABLE};
pub use evidence::{BAYES_THRESHOLD, BeliefFilter, Evidence};
pub use input::{EVIDENCE_LAYER, InputLayers, InputSpec, InputWriter, standing_span};
pub use mental_map::{
    INPUT_CHANNELS, INPUT_LAYERS, InputScaling, MentalMap, OBSERVED_FREE, OBSERVED_WALL, PATH_WALL,
    RECENCY_DECAY, UNOBSERVED,
};
pub use symmetry::{Symmetries, Symmetry, UnfitSymmetries};

// The hand-written policies, the teachers, the oracle and the episode runner.
pub use belief::Belief;
pub use oracle::{
    MAX_HELD_KARP_TARGETS, OracleError, held_karp, oracle_path, oracle_steps, path_actions, shortest_path,
    true_distances, true_distances_from,
};
pub use policy::{
    Greedy, Policy, PredictError, Teacher, Weighted, Weights, best_neighbour, combine_terms,
    destination_value,
};
pub use runner::{EpisodeRecord, RunError, Runner, start_episode};
pub use teacher::TeacherSpec;

// The NN policy: Algorithm 1's controller, the seam to a network, its flawless stand-ins and
// the lockstep batch run.
pub use controller::{MAX_WALK, Reduction, Ties, ValueMapConfig};
pub use lockstep::{run_lockstep, run_lockstep_controllers, run_lockstep_visiting};
pub use nn::NnPolicy;
pub use predictor::Predictor;
pub use session::ControllerSession;
pub use teacher_fed::TeacherFed;
pub use teacher_predictor::TeacherPredictor;
pub use timed::TimedPredictor;
pub use value_map::{ValueMap, propagate, teacher_walk, temporary_values};

// Evaluation: suites, policies by name, the jobs table, statistics, the sweep.
pub use evaluation::{
    DEFAULT_POLICIES, DEFAULT_REFERENCE, EvalError, EvalPlan, EvalSummary, PolicyRow, episodes_csv,
    merge_records, run_hand_written,
};
pub use jobs::{Driver, JobsError, run_jobs};
pub use spec::PolicySpec;
pub use stats::{Bootstrap, Paired, Summary, TAIL_RATIOS, mean, median, quantile, std_dev};
pub use suite::{Suite, SuiteError};
pub use sweep::{MAX_THETAS, SweepSummary, ThetaGridError, ThetaRow, run_sweep, theta_grid};

/// A hand-written policy by its command-line name: `greedy` or `weighted:THETA` (e.g.
/// `weighted:-0.5`); [`PolicySpec`] parses the name.
pub fn policy_by_name(name: &str) -> Option<Box<dyn Policy + Send>> {
    match name.parse::<PolicySpec>().ok()? {
        PolicySpec::Greedy => Some(Box::new(Greedy::new())),
        PolicySpec::Weighted(theta) => Some(Box::new(Weighted::new(theta))),
        _ => None,
    }
}
