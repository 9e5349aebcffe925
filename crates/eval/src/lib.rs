//! # gridnav-eval
//!
//! gridnav's evaluation: suites, policies by name, the jobs table, paired statistics and the parameter sweep. Its modules are private: every public item has one path, the crate's root.

mod evaluation;
mod jobs;
mod shards;
mod spec;
mod stats;
mod suite;
mod sweep;

pub use evaluation::{
    DEFAULT_POLICIES, DEFAULT_REFERENCE, EvalError, EvalPlan, EvalSummary, PolicyRow, episodes_csv,
    merge_records, run_hand_written,
};
pub use jobs::{Driver, JobsError, run_jobs};
pub use shards::{merge_shards, shard_seeds};
pub use spec::PolicySpec;
pub use stats::{Bootstrap, Paired, Summary, TAIL_RATIOS, mean, median, quantile, std_dev};
pub use suite::{Suite, SuiteError};
pub use sweep::{MAX_THETAS, SweepSummary, ThetaGridError, ThetaRow, run_sweep, theta_grid};
