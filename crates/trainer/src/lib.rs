//! # gridnav-trainer
//!
//! Where the grid-world and the model meet: training the U-Net on the teacher's label stream
//! (SPEC 8: masked RMSE, Adam, a step budget) with metrics, validation and resumable
//! checkpoints ([`TrainingRun`], [`mod@train`]), and the trained model as the NN policy's predictor
//! ([`UnetPredictor`]).

pub mod adam;
pub mod average;
pub mod batch;
pub mod config;
pub mod curve;
pub mod error;
pub mod init;
pub mod loss;
pub mod metrics;
pub mod model_files;
pub mod moment;
pub mod nn_eval;
pub mod on_policy;
pub mod parallel;
pub mod predictor;
pub mod run_folder;
pub mod samples_file;
pub mod speed;
pub mod state;
pub mod train;
pub mod validation;

pub use adam::FusedAdam;
pub use average::WeightAverage;
pub use config::{LrSchedule, TrainConfig};
pub use error::TrainError;
pub use init::{seeded_init, seeded_init_of};
pub use loss::TrainLoss;
pub use metrics::Progress;
pub use nn_eval::{NnEvalError, NnRuns, run_nn};
pub use on_policy::{OnPolicyBuffer, OnPolicyConfig, OnPolicyRollout};
pub use predictor::UnetPredictor;
pub use run_folder::{RunRequest, checkpoint_samples, files, prepare_run, read_config, recover_checkpoint};
pub use state::{Outcome, TrainState};
pub use train::{StepEnd, TrainingRun, train, train_on};
pub use validation::{validation_loss, validation_set};
