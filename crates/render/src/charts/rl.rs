//! The charts of a reinforcement-learning run (`plot-loss` on an `rl` run folder): steps
//! against updates and against wall time, and the KL to the start and the entropy.

use super::{Line, LineChart, palette};

/// One update of a reinforcement-learning run, as `rl_metrics.csv` records it.
#[derive(Clone, Debug, PartialEq)]
pub struct RlCurveRow {
    /// Updates done.
    pub update: f64,
    /// The run's wall time so far, in hours.
    pub hours: f64,
    /// The rollouts' mean steps (the stochastic policy on the update's fresh maps).
    pub rollout_mean_steps: f64,
    /// The deterministic policy's mean steps on the fixed validation maps, where measured.
    pub validation_mean_steps: Option<f64>,
    /// The KL to the starting student per decision.
    pub kl: f64,
    /// The policy's entropy per decision.
    pub entropy: f64,
}

/// Three panels: mean steps against updates (the rollouts and the validation maps), the
/// validation maps' mean steps against wall time, and the KL and the entropy against
/// updates. `run` names the run in the captions.
pub fn rl_charts(run: &str, rows: &[RlCurveRow]) -> Vec<LineChart> {
    let xmax = rows.iter().map(|r| r.update).fold(1.0, f64::max);
    let hours = rows.iter().map(|r| r.hours).fold(1e-3, f64::max);
    let validation: Vec<&RlCurveRow> = rows
        .iter()
        .filter(|r| r.validation_mean_steps.is_some())
        .collect();
    let steps_max = rows
        .iter()
        .map(|r| r.rollout_mean_steps.max(r.validation_mean_steps.unwrap_or(0.0)))
        .fold(1.0, f64::max)
        * 1.1;
    let mut steps = LineChart::new(
        format!("reinforcement learning: mean steps ({run})"),
        "update",
        "mean steps",
        (0.0, xmax),
        (0.0, steps_max),
    );
    steps.decimals = (0, 0);
    let rollout = rows.iter().map(|r| (r.update, r.rollout_mean_steps)).collect();
    steps.lines.push(Line::new(
        "rollouts (stochastic, fresh maps)",
        rollout,
        palette::PRIMARY,
        1,
    ));
    let val: Vec<(f64, f64)> = validation
        .iter()
        .map(|r| (r.update, r.validation_mean_steps.unwrap_or(0.0)))
        .collect();
    steps
        .lines
        .push(Line::new("validation maps (deterministic)", val, palette::SECONDARY, 3).with_markers());
    let mut wall = LineChart::new(
        format!("validation maps' mean steps against wall time ({run})"),
        "hours",
        "mean steps",
        (0.0, hours),
        (0.0, steps_max),
    );
    wall.decimals = (2, 0);
    let by_time = validation
        .iter()
        .map(|r| (r.hours, r.validation_mean_steps.unwrap_or(0.0)))
        .collect();
    wall.lines
        .push(Line::new("validation maps (deterministic)", by_time, palette::SECONDARY, 3).with_markers());
    let terms_max = rows.iter().map(|r| r.kl.max(r.entropy)).fold(1e-3, f64::max) * 1.1;
    let mut terms = LineChart::new(
        format!("KL to the start and entropy per decision ({run})"),
        "update",
        "nats",
        (0.0, xmax),
        (0.0, terms_max),
    );
    terms.decimals = (0, 3);
    terms.lines.push(Line::new(
        "KL(pi || pi_0)",
        rows.iter().map(|r| (r.update, r.kl)).collect(),
        palette::PRIMARY,
        2,
    ));
    terms.lines.push(Line::new(
        "entropy",
        rows.iter().map(|r| (r.update, r.entropy)).collect(),
        palette::TERTIARY,
        2,
    ));
    vec![steps, wall, terms]
}
