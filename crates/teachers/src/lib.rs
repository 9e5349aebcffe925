//! # gridnav-teachers
//!
//! gridnav's hand-written policies and teachers (greedy, weighted, belief, bayes), the oracle and the episode runner. Its modules are private: every public item has one path, the crate's root.

mod belief;
mod oracle;
mod policy;
mod runner;
mod teacher;

pub use belief::Belief;
pub use oracle::{
    MAX_HELD_KARP_TARGETS, OracleError, held_karp, oracle_path, oracle_steps, path_actions, shortest_path,
    true_distances, true_distances_from,
};
pub use policy::{
    Greedy, Policy, PredictError, RandomPolicy, Teacher, Weighted, Weights, best_neighbour, combine_terms,
    destination_value,
};
pub use runner::{EpisodeRecord, RunError, Runner, start_episode};
pub use teacher::TeacherSpec;
