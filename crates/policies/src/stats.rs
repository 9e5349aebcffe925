//! Summary statistics of a set of episodes.

use crate::runner::EpisodeRecord;
use serde::{Deserialize, Serialize};

/// Mean, median and spread of the steps of a set of episodes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Number of episodes.
    pub episodes: usize,
    /// Mean steps.
    pub mean: f64,
    /// Median steps.
    pub median: f64,
    /// Sample standard deviation of the steps (`n - 1` in the denominator).
    pub std: f64,
    /// Fewest steps.
    pub min: usize,
    /// Most steps.
    pub max: usize,
    /// Episodes cut off by `max_steps`.
    pub truncated: usize,
    /// Mean over episodes of steps / oracle steps.
    pub oracle_ratio: f64,
}

impl Summary {
    /// Summarises records (an empty slice gives NaNs and zeros).
    pub fn of(records: &[EpisodeRecord]) -> Self {
        let steps: Vec<f64> = records.iter().map(|r| r.steps as f64).collect();
        let ratios: Vec<f64> = records.iter().map(EpisodeRecord::oracle_ratio).collect();
        Self {
            episodes: records.len(),
            mean: mean(&steps),
            median: median(&steps),
            std: std_dev(&steps),
            min: records.iter().map(|r| r.steps).min().unwrap_or(0),
            max: records.iter().map(|r| r.steps).max().unwrap_or(0),
            truncated: records.iter().filter(|r| r.truncated).count(),
            oracle_ratio: mean(&ratios),
        }
    }
}

/// Arithmetic mean (NaN when empty).
pub fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// Median (NaN when empty).
pub fn median(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Sample standard deviation (0 for fewer than two values).
pub fn std_dev(xs: &[f64]) -> f64 {
    if xs.len() < 2 {
        return 0.0;
    }
    let m = mean(xs);
    (xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (xs.len() - 1) as f64).sqrt()
}
