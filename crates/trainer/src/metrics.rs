//! A run's progress ([`Progress`], what the loop reports at a logged step) and its
//! `metrics.csv`: the one writer (the training loop) and the one reader (plots, tools), so the
//! columns are defined in one place.

use crate::on_policy::OnPolicyRollout;
use std::path::Path;

/// A metrics line.
#[derive(Clone, Debug, PartialEq)]
pub struct Progress {
    /// Steps done.
    pub step: u64,
    /// Steps in the run.
    pub total: u64,
    /// Masked RMSE of the last batch.
    pub train_loss: f64,
    /// Validation loss, when computed at this step.
    pub val_loss: Option<f64>,
    /// Validation loss of the weight average, when computed at this step.
    pub val_loss_average: Option<f64>,
    /// Training samples per second since the last line.
    pub samples_per_second: f64,
    /// Fraction of the time since the last line spent waiting for data.
    pub data_wait_fraction: f64,
    /// Learning rate of the step.
    pub lr: f64,
    /// Global L2 norm of the step's gradient, before clipping.
    pub grad_norm: f64,
    /// The on-policy rollout made since the last line, if any.
    pub rollout: Option<OnPolicyRollout>,
}

/// The header line of `metrics.csv`.
pub const HEADER: &str =
    "step,train_loss,val_loss,samples_per_second,data_wait_fraction,lr,val_loss_average,grad_norm";

/// One line of `metrics.csv`, as read back.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricsRow {
    /// The optimiser step.
    pub step: u64,
    /// Masked RMSE of the step's batch.
    pub train_loss: f64,
    /// Validation loss of the raw weights, where validated.
    pub val_loss: Option<f64>,
    /// Training samples per second since the previous line.
    pub samples_per_second: f64,
    /// Fraction of that time spent waiting for labels.
    pub data_wait_fraction: f64,
    /// The step's learning rate.
    pub lr: f64,
    /// Validation loss of the weight average, where validated.
    pub val_loss_average: Option<f64>,
    /// Global L2 norm of the step's gradient before clipping (absent in files written
    /// before it was logged).
    pub grad_norm: Option<f64>,
}

/// The `metrics.csv` line of `p` (no newline).
pub fn line(p: &Progress) -> String {
    format!(
        "{},{:.6},{},{:.3},{:.4},{:.3e},{},{:.4}",
        p.step,
        p.train_loss,
        p.val_loss.map_or(String::new(), |v| format!("{v:.6}")),
        p.samples_per_second,
        p.data_wait_fraction,
        p.lr,
        p.val_loss_average.map_or(String::new(), |v| format!("{v:.6}")),
        p.grad_norm,
    )
}

/// Why a metrics file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum MetricsError {
    /// The file cannot be read.
    #[error("cannot read {path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// What happened.
        reason: String,
    },
    /// A line is not a metrics row.
    #[error("{path}: line {line} is not `{HEADER}`")]
    Malformed {
        /// The file.
        path: String,
        /// The 1-based line number.
        line: usize,
    },
    /// The file holds no rows yet.
    #[error("{path}: no metrics yet")]
    Empty {
        /// The file.
        path: String,
    },
}

/// Parses the text of a metrics file (`origin` names it in errors).
pub fn parse(text: &str, origin: &str) -> Result<Vec<MetricsRow>, MetricsError> {
    let mut rows = Vec::new();
    for (k, line) in text.lines().enumerate().skip(1) {
        let malformed = || MetricsError::Malformed {
            path: origin.to_owned(),
            line: k + 1,
        };
        let f: Vec<&str> = line.split(',').collect();
        let number = |i: usize| f.get(i).and_then(|s| s.parse::<f64>().ok());
        let optional = |i: usize| -> Result<Option<f64>, MetricsError> {
            match f.get(i).copied() {
                None | Some("") => Ok(None),
                Some(s) => s.parse::<f64>().map(Some).map_err(|_| malformed()),
            }
        };
        let step = f
            .first()
            .and_then(|s| s.parse::<u64>().ok())
            .ok_or_else(malformed)?;
        rows.push(MetricsRow {
            step,
            train_loss: number(1).ok_or_else(malformed)?,
            val_loss: optional(2)?,
            samples_per_second: number(3).ok_or_else(malformed)?,
            data_wait_fraction: number(4).ok_or_else(malformed)?,
            lr: number(5).ok_or_else(malformed)?,
            val_loss_average: optional(6)?,
            grad_norm: optional(7)?,
        });
    }
    if rows.is_empty() {
        return Err(MetricsError::Empty {
            path: origin.to_owned(),
        });
    }
    Ok(rows)
}

/// Reads a run's metrics file.
pub fn read(path: &Path) -> Result<Vec<MetricsRow>, MetricsError> {
    let text = std::fs::read_to_string(path).map_err(|e| MetricsError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    })?;
    parse(&text, &path.display().to_string())
}
