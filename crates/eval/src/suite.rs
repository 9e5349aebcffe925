//! Evaluation suites (SPEC 10): a scenario and a list of episode seeds, stored as JSON under
//! `datasets/`, so every policy and every version of gridnav meets the same maps.

use gridnav_env::{ConfigError, Scenario};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A fixed set of episodes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Suite {
    /// Name, for tables and file names.
    pub name: String,
    /// What the suite is for.
    #[serde(default)]
    pub description: String,
    /// The scenario, written out in full so that later changes of the built-in defaults do
    /// not change the suite.
    pub scenario: Scenario,
    /// Episode seeds, in evaluation order.
    pub seeds: Vec<u64>,
}

/// Errors reading a suite.
#[derive(Debug, thiserror::Error)]
pub enum SuiteError {
    /// The file cannot be read.
    #[error("cannot read suite {path}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not a valid suite.
    #[error("suite {path}: {reason}")]
    Invalid {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// Its scenario is invalid.
    #[error("suite {path} has an invalid scenario")]
    Scenario {
        /// The file.
        path: String,
        /// The error.
        source: ConfigError,
    },
}

/// The first seed (in the suite's order) that appears more than once, with its count.
fn repeated_seed(seeds: &[u64]) -> Option<(u64, usize)> {
    let mut counts = std::collections::HashMap::with_capacity(seeds.len());
    for &s in seeds {
        *counts.entry(s).or_insert(0usize) += 1;
    }
    seeds.iter().find(|s| counts[*s] > 1).map(|s| (*s, counts[s]))
}

impl Suite {
    /// Reads and validates a suite file.
    pub fn load(path: &Path) -> Result<Self, SuiteError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| SuiteError::Io {
            path: p.clone(),
            source,
        })?;
        Self::from_json(&text, &p)
    }

    /// Parses and validates a suite's JSON text; `origin` names it in errors (its path).
    pub fn from_json(text: &str, origin: &str) -> Result<Self, SuiteError> {
        let p = origin.to_owned();
        let suite: Suite = serde_json::from_str(text).map_err(|e| SuiteError::Invalid {
            path: p.clone(),
            reason: e.to_string(),
        })?;
        suite.scenario.validate().map_err(|source| SuiteError::Scenario {
            path: p.clone(),
            source,
        })?;
        if suite.seeds.is_empty() {
            return Err(SuiteError::Invalid {
                path: p,
                reason: "no seeds".into(),
            });
        }
        if let Some((seed, times)) = repeated_seed(&suite.seeds) {
            // Its statistics would count one map several times.
            return Err(SuiteError::Invalid {
                path: p,
                reason: format!("seed {seed} appears {times} times: each map must count once"),
            });
        }
        Ok(suite)
    }

    /// The suite as pretty JSON, seeds on one line each block of ten.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a suite always serialises")
    }

    /// The suite `name` of `count` episodes of `scenario` with the consecutive seeds from
    /// `first_seed` (`cargo xtask suite`); the message says why not (no episodes, a seed range
    /// that overflows).
    pub fn consecutive(
        name: &str,
        description: &str,
        scenario: Scenario,
        first_seed: u64,
        count: u64,
    ) -> Result<Self, String> {
        if count == 0 {
            return Err("a suite needs at least 1 episode".into());
        }
        let last = first_seed
            .checked_add(count - 1)
            .ok_or("the first seed + the count overflows the seed range")?;
        Ok(Self {
            name: name.to_owned(),
            description: description.to_owned(),
            scenario,
            seeds: (first_seed..=last).collect(),
        })
    }

    /// The first `n` seeds (all of them if `n` is larger).
    pub fn first(&self, n: usize) -> &[u64] {
        &self.seeds[..n.min(self.seeds.len())]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn suite_json(seeds: &[u64]) -> String {
        let mut suite = Suite::consecutive("s", "", Scenario::detection(), 0, 1).unwrap();
        suite.seeds = seeds.to_vec();
        suite.to_json()
    }

    #[test]
    fn a_suite_whose_seeds_repeat_is_refused_with_one_line() {
        let e = Suite::from_json(&suite_json(&[4, 7, 4, 4]), "x.json")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "suite x.json: seed 4 appears 3 times: each map must count once"
        );
        assert!(Suite::from_json(&suite_json(&[4, 7, 5]), "x.json").is_ok());
    }
}
