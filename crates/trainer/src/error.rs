//! The errors of a training run.

use gridnav_generator::GeneratorError;
use gridnav_unet::UnetError;
use std::path::Path;

impl From<gridnav_files::FileError> for TrainError {
    fn from(e: gridnav_files::FileError) -> Self {
        TrainError::Io {
            path: e.path.display().to_string(),
            reason: e.source.to_string(),
        }
    }
}

/// Errors of a training run.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The configuration is invalid.
    #[error("invalid training config: {0}")]
    Config(String),
    /// A training command asks for something it cannot have (a folder that already holds a
    /// run, an `init` that is no checkpoint).
    #[error("{0}")]
    Request(String),
    /// The label stream failed.
    #[error(transparent)]
    Generator(#[from] GeneratorError),
    /// Reading or writing the model failed.
    #[error(transparent)]
    Model(#[from] UnetError),
    /// A file of the run could not be read or written.
    #[error("{path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// What happened.
        reason: String,
    },
    /// An on-policy rollout of the NN policy failed.
    #[error("on-policy rollout: {0}")]
    Rollout(#[from] gridnav_policies::RunError),
    /// The loss became NaN or infinite.
    #[error("the training loss is {loss} at step {step}; stopped, keeping the last checkpoint (step {kept})")]
    NonFinite {
        /// The step.
        step: u64,
        /// The value.
        loss: f64,
        /// The step of the checkpoint kept.
        kept: u64,
    },
}

/// A [`TrainError::Io`] for `path`.
pub(crate) fn io_err(path: &Path, e: impl std::fmt::Display) -> TrainError {
    TrainError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}
