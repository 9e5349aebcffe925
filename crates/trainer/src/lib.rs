//! # gridnav-trainer
//!
//! Where the grid-world and the model meet: training the U-Net on the teacher's label stream
//! (SPEC 8: masked RMSE, Adam, a step budget) with metrics, validation and resumable
//! checkpoints ([`mod@train`]), and the trained model as the NN policy's predictor
//! ([`UnetPredictor`]).

pub mod adam;
pub mod average;
pub mod batch;
pub mod config;
pub mod metrics;
pub mod on_policy;
pub mod parallel;
pub mod predictor;
pub mod train;

pub use adam::FusedAdam;
pub use average::WeightAverage;
pub use config::{LrSchedule, TrainConfig};
pub use on_policy::{OnPolicyBuffer, OnPolicyConfig, Rollout};
pub use predictor::UnetPredictor;
pub use train::{
    Outcome, Progress, TrainError, TrainState, checkpoint_samples, read_config, train, train_on,
    validation_loss, validation_set,
};
