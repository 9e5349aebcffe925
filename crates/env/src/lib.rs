//! # gridnav-env
//!
//! The partially observable cave grid-world of the paper (Sections II-A to II-C), as
//! specified in SPEC sections 1-5: cellular-automaton caves with optional MEADOW/FOREST
//! terrain, tabu-disk or random-walk target placement, symmetric-shadowcasting line of sight,
//! probabilistic target detection (Eqs. 1-2), deterministic moves and configurable rewards.
//!
//! ```
//! use gridnav_env::{Action, Env, Scenario};
//! let mut env = Env::new(Scenario::sweep()).unwrap();
//! let first = env.reset(7).unwrap();
//! assert_eq!(first.rows(), 64);
//! let step = env.step(Action::Up).unwrap();
//! assert_eq!(step.reward, -1.0);
//! ```
//!
//! Everything is deterministic given `(scenario, seed)`: all randomness comes from
//! [`episode_rng`].

mod caves;
mod detection;
mod env;
mod error;
mod fov;
mod geom;
mod grid;
mod observation;
mod rng;
mod scenario;

pub use caves::{Target, World, caves, paint_terrain};
pub use detection::{false_alarm_probability, true_target_probability};
pub use env::{Env, Step, StepInfo, TargetState};
pub use error::{ConfigError, EnvError};
pub use fov::{FieldOfView, LineOfSight};
pub use geom::{Action, ParsePosError, Pos};
pub use grid::{Cell, Grid, Terrain};
pub use observation::{Layer, Observation};
pub use rng::{EpisodeRng, Stream, episode_rng};
pub use scenario::{
    CaveConfig, DetectionConfig, DetectionCurve, Goal, MAX_CELLS, MIN_SIDE, PlacementConfig, PlacementMethod,
    Rewards, Scenario, TerrainConfig,
};
