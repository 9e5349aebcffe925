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

/// A policy against a reference policy on the same episodes, map for map: what a mean that
/// one stuck episode carries cannot hide.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Paired {
    /// Episodes compared.
    pub episodes: usize,
    /// Geometric mean of the per-episode step ratios, policy / reference
    /// (`exp(mean(ln(a_i / b_i)))`, steps counted as at least 1): below 1 means fewer steps
    /// on the typical map.
    pub geometric_mean_ratio: f64,
    /// Mean per-episode difference of steps, policy - reference.
    pub mean_difference: f64,
    /// Standard error of that mean (the differences' sample standard deviation / sqrt(n)).
    pub difference_se: f64,
    /// Episodes where the policy needed fewer steps than the reference.
    pub better: usize,
    /// Episodes where it needed more.
    pub worse: usize,
}

impl Paired {
    /// Compares `policy` with `reference`, episode `i` with episode `i` (the same map);
    /// `None` unless both hold the same number of episodes, at least one.
    pub fn of(policy: &[EpisodeRecord], reference: &[EpisodeRecord]) -> Option<Self> {
        if policy.len() != reference.len() || policy.is_empty() {
            return None;
        }
        let steps = |r: &EpisodeRecord| r.steps.max(1) as f64;
        let logs: Vec<f64> = policy
            .iter()
            .zip(reference)
            .map(|(a, b)| (steps(a) / steps(b)).ln())
            .collect();
        let diffs: Vec<f64> = policy
            .iter()
            .zip(reference)
            .map(|(a, b)| a.steps as f64 - b.steps as f64)
            .collect();
        Some(Self {
            episodes: policy.len(),
            geometric_mean_ratio: mean(&logs).exp(),
            mean_difference: mean(&diffs),
            difference_se: std_dev(&diffs) / (diffs.len() as f64).sqrt(),
            better: diffs.iter().filter(|d| **d < 0.0).count(),
            worse: diffs.iter().filter(|d| **d > 0.0).count(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn records(steps: &[usize]) -> Vec<EpisodeRecord> {
        steps
            .iter()
            .enumerate()
            .map(|(i, &s)| EpisodeRecord {
                seed: i as u64,
                steps: s,
                total_reward: -(s as f64),
                terminated: true,
                truncated: false,
                path: Vec::new(),
                cleared: Vec::new(),
                oracle_steps: 1,
            })
            .collect()
    }

    /// One stuck reference episode makes the policy's mean the lower one, while it is worse
    /// on every other map: the paired statistics say so.
    #[test]
    fn one_stuck_episode_does_not_make_a_win() {
        let reference = records(&[100, 100, 100, 4000]);
        let policy = records(&[120, 120, 120, 800]);
        let p = Paired::of(&policy, &reference).unwrap();
        assert!(Summary::of(&policy).mean < Summary::of(&reference).mean);
        let want = ((1.2f64.ln() * 3.0 + 0.2f64.ln()) / 4.0).exp();
        assert!((p.geometric_mean_ratio - want).abs() < 1e-12);
        assert_eq!((p.better, p.worse), (1, 3));
        assert!((p.mean_difference - (60.0 - 3200.0) / 4.0).abs() < 1e-9);
        let diffs = [20.0, 20.0, 20.0, -3200.0];
        let se = std_dev(&diffs) / 2.0;
        assert!((p.difference_se - se).abs() < 1e-9);
        // Against itself: ratio 1, no difference.
        let same = Paired::of(&policy, &policy).unwrap();
        assert_eq!(same.geometric_mean_ratio, 1.0);
        assert_eq!((same.better, same.worse, same.mean_difference), (0, 0, 0.0));
        assert!(Paired::of(&policy, &reference[..2]).is_none());
    }
}
