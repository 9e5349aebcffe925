//! The paper's parameter sweep (Section III-D, Fig. 9): the weighted policy for each theta
//! of a grid on the same maps, and its summary (the JSON and the table of `cargo xtask
//! sweep`). The chart is `gridnav_render::charts::sweep_chart`.

use crate::jobs::{Driver, JobsError, run_jobs};
use crate::stats::Summary;
use gridnav_env::Scenario;
use gridnav_teachers::EpisodeRecord;
use gridnav_teachers::Weighted;
use serde::Serialize;

/// Why a theta grid cannot be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ThetaGridError {
    /// A bound or the step is not finite, `max < min`, or `step <= 0`.
    #[error("need finite --theta-min <= --theta-max and --theta-step > 0")]
    Invalid,
    /// More than [`MAX_THETAS`] thetas.
    #[error("{0} thetas is too many; use a larger --theta-step")]
    TooMany(usize),
}

/// The most thetas a sweep runs.
pub const MAX_THETAS: usize = 10_000;

/// The thetas `min, min + step, ..., max` (each `min + k * step`, so no drift accumulates;
/// `max` included within 1e-4 of a step).
pub fn theta_grid(min: f32, max: f32, step: f32) -> Result<Vec<f32>, ThetaGridError> {
    if !(min.is_finite() && max.is_finite() && step.is_finite()) || step <= 0.0 || max < min {
        return Err(ThetaGridError::Invalid);
    }
    let n = ((max - min) / step + 1e-4).floor() as usize + 1;
    if n > MAX_THETAS {
        return Err(ThetaGridError::TooMany(n));
    }
    Ok((0..n).map(|k| min + k as f32 * step).collect())
}

/// Weighted theta for each of `thetas` on every seed, on all cores (`on_episode` after each
/// episode); per theta, the records in seed order.
pub fn run_sweep(
    scenario: &Scenario,
    thetas: &[f32],
    seeds: &[u64],
    on_episode: impl Fn() + Sync,
) -> Result<Vec<Vec<EpisodeRecord>>, JobsError> {
    let names: Vec<String> = thetas.iter().map(|t| format!("weighted:{t}")).collect();
    run_jobs(
        scenario,
        &names,
        seeds,
        |t| Ok(Driver::Policy(Box::new(Weighted::new(thetas[t])))),
        on_episode,
    )
}

/// One theta's statistics.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ThetaRow {
    /// The theta.
    pub theta: f32,
    /// Its episodes' statistics.
    #[serde(flatten)]
    pub summary: Summary,
}

/// The sweep's summary: `summary.json` of `cargo xtask sweep`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepSummary {
    /// The suite's name.
    pub suite: String,
    /// Episodes per theta.
    pub episodes: usize,
    /// One row per theta, in increasing order.
    pub thetas: Vec<ThetaRow>,
    /// The oracle's mean steps on the same maps (NaN without episodes).
    #[serde(skip)]
    pub oracle_mean: f64,
}

impl SweepSummary {
    /// The summary of `per_theta` (one list of records per theta of `thetas`).
    pub fn new(suite: &str, thetas: &[f32], per_theta: &[Vec<EpisodeRecord>]) -> Self {
        let oracle: Vec<f64> = per_theta
            .first()
            .map(|recs| recs.iter().map(|r| r.oracle_steps as f64).collect())
            .unwrap_or_default();
        Self {
            suite: suite.to_owned(),
            episodes: per_theta.first().map_or(0, Vec::len),
            thetas: thetas
                .iter()
                .zip(per_theta)
                .map(|(&theta, recs)| ThetaRow {
                    theta,
                    summary: Summary::of(recs),
                })
                .collect(),
            oracle_mean: if oracle.is_empty() {
                f64::NAN
            } else {
                crate::stats::mean(&oracle)
            },
        }
    }

    /// The summary as pretty-printed JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("plain numbers and strings")
    }

    /// The table `cargo xtask sweep` prints: a header and one line per theta.
    pub fn table(&self) -> String {
        let mut out = format!(
            "{:>6} {:>8} {:>8} {:>8} {:>6} {:>6} {:>10}\n",
            "theta", "mean", "median", "std", "min", "max", "truncated"
        );
        for row in &self.thetas {
            let s = &row.summary;
            out += &format!(
                "{:>6.2} {:>8.1} {:>8.1} {:>8.1} {:>6} {:>6} {:>10}  oracle x{:.2}\n",
                row.theta, s.mean, s.median, s.std, s.min, s.max, s.truncated, s.oracle_ratio
            );
        }
        out
    }
}
