//! # gridnav-trainer
//!
//! Where the grid-world and the model meet: training the U-Net on the teacher's label stream
//! (SPEC 8: masked RMSE, Adam, a step budget) with metrics, validation and resumable
//! checkpoints ([`TrainingRun`], [`train()`]), and the trained model as the NN policy's predictor
//! ([`UnetPredictor`]). Its modules are private but for four namespaces of functions that
//! `cargo xtask` calls by their module's name (`curve`, `metrics`, `model_files`, `speed`);
//! everything else has one path, the crate's root.

mod adam;
mod average;
mod batch;
mod config;
pub mod curve;
mod error;
mod init;
mod loss;
pub mod metrics;
pub mod model_files;
mod moment;
mod nn_eval;
mod on_policy;
mod parallel;
mod predictor;
mod rl;
mod run_folder;
mod samples_file;
pub mod speed;
mod state;
mod train;
mod validation;

// Training: the run, its configuration and folder, its parts.
pub use adam::FusedAdam;
pub use average::WeightAverage;
pub use batch::Batch;
pub use config::{LrSchedule, MadeBy, Overrides, TrainConfig};
pub use error::TrainError;
pub use init::{seeded_init, seeded_init_of};
pub use loss::{TrainLoss, sample_rmse};
pub use on_policy::{OnPolicyBuffer, OnPolicyConfig, OnPolicyRollout};
pub use parallel::{StepGradients, TrainOptimizer, forward_backward, shard_bounds};
pub use run_folder::{
    Opening, RunRequest, checkpoint_samples, files, prepare_run, read_config, recover_checkpoint,
};
pub use samples_file::write_samples;
pub use state::{Outcome, TrainState};
pub use train::{StepEnd, TrainingRun, train, train_on};
pub use validation::{validation_loss, validation_set};

// Reinforcement learning of the NN policy on episode length.
pub use rl::config::{
    ObjectiveConfig, RlConfig, RlOptimizerConfig, RlRequest, RlValidationConfig, RolloutConfig,
};
pub use rl::objective::{
    entropy, episode_return, kl_to_start, leave_one_out_advantages, policy_gradient_loss,
};
pub use rl::policy::{
    CLOSED_LOGIT, MIN_PREDICTION, MOVES, MoveChoice, encoded_distance, move_log_probs, move_logits,
    move_probabilities, sample_move,
};
pub use rl::rollout::{KeptDecision, Rollout, RolloutEpisode, RolloutOutcome, RolloutSettings, roll_out};
pub use rl::run::{RL_HEADER, RlMetricsRow, RlProgress, RlRun, RlState, read_rl_metrics, update_episodes};

// The trained model as the NN policy's predictor, its evaluation and one moment of it.
pub use moment::{Moment, MomentError, moment};
pub use nn_eval::{NnEvalError, NnRuns, SHIPPED_CHECKPOINT, default_checkpoint, other_models_note, run_nn};
pub use predictor::{UnetPredictor, input_spec};
