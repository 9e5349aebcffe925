//! Typed errors of the U-Net crate.

/// What can go wrong building, running, loading or saving the model.
#[derive(Debug, thiserror::Error)]
pub enum UnetError {
    /// The input is not `[B, in_channels, H, W]` with `H`, `W` multiples of 32.
    #[error(
        "input of shape {dims:?}: expected [B, {expected}, H, W] with B >= 1 and H, W positive multiples of 32"
    )]
    InputShape {
        /// The shape given.
        dims: [usize; 4],
        /// The channels the model takes.
        expected: usize,
    },
    /// A file could not be read or written.
    #[error("{path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// What happened.
        reason: String,
    },
    /// The weights do not fit the model.
    #[error("{path}: tensor `{tensor}`: {reason}")]
    Weights {
        /// The file.
        path: String,
        /// The first offending tensor.
        tensor: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A file is not what it should be (truncated, not safetensors, bad manifest).
    #[error("{path}: {reason}")]
    Format {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// A model whose BatchNorms are folded into its convolutions (inference only) was given
    /// to a writer: its tensors no longer have smp's keys.
    #[error("this model has its BatchNorms folded for inference; save or export the unfolded model")]
    Folded,
}

impl From<gridnav_files::FileError> for UnetError {
    fn from(e: gridnav_files::FileError) -> Self {
        UnetError::Io {
            path: e.path.display().to_string(),
            reason: e.source.to_string(),
        }
    }
}
