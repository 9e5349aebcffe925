//! # gridnav-controller
//!
//! gridnav's NN policy: Algorithm 1's controller and value map, the model's input, the seam to a network, its flawless stand-ins and the lockstep batch run. Its modules are private: every public item has one path, the crate's root.

mod controller;
mod input;
mod lockstep;
mod nn;
mod predictor;
mod session;
mod teacher_fed;
mod teacher_predictor;
mod timed;
mod value_map;

pub use controller::{MAX_WALK, Reduction, Ties, ValueMapConfig};
pub use input::{InputLayers, InputSpec, InputWriter, STANDING_LAYER, standing_span};
pub use lockstep::{run_lockstep, run_lockstep_controllers, run_lockstep_visiting};
pub use nn::NnPolicy;
pub use predictor::Predictor;
pub use session::ControllerSession;
pub use teacher_fed::TeacherFed;
pub use teacher_predictor::TeacherPredictor;
pub use timed::TimedPredictor;
pub use value_map::{ValueMap, propagate, teacher_walk, temporary_values};
