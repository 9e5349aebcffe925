//! # gridnav-agent
//!
//! The agent's state in gridnav: the mental map, its BFS distance maps, the evidence about detections (Bayes over Eqs. 1-2), the grid's symmetries and the waypoint actions that walk the mental map. Its modules are private: every public item has one path, the crate's root.

mod distance;
mod evidence;
mod map_distances;
mod mental_map;
mod symmetry;
mod waypoint;

pub use distance::{BLOCKED, DistanceMap, Padded, UNREACHABLE};
pub use evidence::{BAYES_THRESHOLD, BeliefFilter, Evidence};
pub use mental_map::{
    INPUT_CHANNELS, INPUT_LAYERS, InputScaling, MentalMap, OBSERVED_FREE, OBSERVED_WALL, PATH_WALL,
    RECENCY_DECAY, UNOBSERVED,
};
pub use symmetry::{Symmetries, Symmetry, UnfitSymmetries};
pub use waypoint::{SECTORS, WAYPOINT_ACTIONS, Walk, Waypoint, WaypointKind, Waypoints, sector};
