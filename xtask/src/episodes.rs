//! Running many episodes on both cores: the engine behind `sweep` and `eval`.

use crate::util;
use anyhow::{Context, Result};
use gridnav_env::Scenario;
use gridnav_policies::{EpisodeRecord, Policy, Runner, Suite};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::path::Path;

/// What drives the agent in one column of a grid of runs.
pub enum Driver {
    /// A policy that sees only the mental map.
    Policy(Box<dyn Policy + Send>),
    /// The oracle, which walks the shortest route on the true map.
    Oracle,
}

/// Loads a suite (a relative path is also looked up from the project root) and its first
/// `episodes` seeds, saying so if the suite is shorter.
pub fn load_suite(path: &Path, episodes: usize) -> Result<(Suite, Vec<u64>)> {
    if episodes == 0 {
        anyhow::bail!("--episodes must be at least 1");
    }
    let path = if path.is_relative() && !path.exists() {
        util::project_root().join(path)
    } else {
        path.to_path_buf()
    };
    let suite = Suite::load(&path)?;
    let seeds = suite.first(episodes).to_vec();
    if episodes > seeds.len() {
        eprintln!(
            "note: the suite {} has {} episodes; running those",
            suite.name,
            seeds.len()
        );
    }
    Ok((suite, seeds))
}

/// Runs every `(column, seed)` pair, spread over all cores with a progress bar; returns, per
/// column, the records in seed order. `driver(column)` makes a fresh driver per episode.
pub fn run_grid(
    label: &str,
    scenario: &Scenario,
    columns: usize,
    names: &[String],
    seeds: &[u64],
    driver: impl Fn(usize) -> Driver + Sync,
) -> Result<Vec<Vec<EpisodeRecord>>> {
    let jobs: Vec<(usize, u64)> = (0..columns)
        .flat_map(|c| seeds.iter().map(move |&s| (c, s)))
        .collect();
    let bar = ProgressBar::new(jobs.len() as u64).with_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} episodes, {elapsed} elapsed, ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix(label.to_owned());
    let results: Vec<(usize, EpisodeRecord)> = jobs
        .par_iter()
        .map_init(
            || Runner::new(scenario.clone()),
            |runner, &(c, seed)| {
                let runner = runner.as_mut().map_err(|e| anyhow::anyhow!("{e}"))?;
                let rec = match driver(c) {
                    Driver::Policy(mut p) => runner.run(p.as_mut(), seed),
                    Driver::Oracle => runner.run_oracle(seed),
                }
                .with_context(|| format!("{} on seed {seed}", names[c]))?;
                bar.inc(1);
                Ok((c, rec))
            },
        )
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let mut per_column: Vec<Vec<EpisodeRecord>> = vec![Vec::new(); columns];
    for (c, rec) in results {
        per_column[c].push(rec);
    }
    Ok(per_column)
}

/// Writes one CSV line per episode: `{column},seed,steps,terminated,truncated,oracle_steps,
/// oracle_ratio`, where the first field is the column's label (a policy, a theta).
pub fn write_episodes_csv(
    path: &Path,
    column: &str,
    labels: &[String],
    records: &[Vec<EpisodeRecord>],
) -> Result<()> {
    use std::fmt::Write as _;
    let mut csv = format!("{column},seed,steps,terminated,truncated,oracle_steps,oracle_ratio\n");
    for (label, recs) in labels.iter().zip(records) {
        for r in recs {
            writeln!(
                csv,
                "{label},{},{},{},{},{},{:.4}",
                r.seed,
                r.steps,
                r.terminated,
                r.truncated,
                r.oracle_steps,
                r.oracle_ratio()
            )?;
        }
    }
    util::write_atomic(path, csv.as_bytes())
}
