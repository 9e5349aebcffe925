//! Evaluation as a library (paper Section IV-C, Fig. 13): a list of policies on the same maps
//! of a suite, each compared map for map with a reference policy, and the files that record
//! it. The hand-written policies run here on all cores ([`run_hand_written`]); the NN policy
//! needs a trained model, which its caller runs (in lockstep, `gridnav-trainer`) and hands
//! back to [`merge`]. Nothing here knows burn, so the Python package evaluates the
//! hand-written policies with this same code.

use crate::jobs::{Driver, JobsError, run_jobs};
use crate::spec::PolicySpec;
use crate::stats::{Paired, Summary};
use gridnav_controller::ValueMapConfig;
use gridnav_env::Scenario;
use gridnav_teachers::EpisodeRecord;
use serde::Serialize;
use std::fmt::Write as _;

/// The policies `eval` runs when no list is given: the learned policy, the same controller
/// with a flawless predictor, the paper's weighted policies, greedy and the oracle. (The
/// paper's own controller, `nn@paper` and `nn-perfect@paper`, is an ablation: it doubles the
/// network's work, so it is asked for by name.)
pub const DEFAULT_POLICIES: &str = "nn,nn-perfect,weighted:-1,weighted:0,weighted:1,greedy,oracle";

/// The reference policy when none is named: the teacher, `weighted:1`, where it is evaluated.
pub const DEFAULT_REFERENCE: PolicySpec = PolicySpec::Weighted(1.0);

/// Why a list of policies cannot be evaluated.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A name is not a policy.
    #[error("{0}")]
    Policy(String),
    /// The list is empty.
    #[error("the list of policies is empty")]
    Empty,
    /// The reference is not one of the policies.
    #[error("the reference {reference} is not among the policies ({policies})")]
    Reference {
        /// The reference as named.
        reference: String,
        /// The policies, comma-separated.
        policies: String,
    },
    /// Running the episodes failed.
    #[error(transparent)]
    Jobs(#[from] JobsError),
}

/// The policies of one evaluation: each name as written (tables keep it), what it stands for,
/// and which one the others are compared with.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalPlan {
    /// The names, as written.
    pub names: Vec<String>,
    /// What each name stands for.
    pub specs: Vec<PolicySpec>,
    /// The index of the reference policy, if one is evaluated.
    pub reference: Option<usize>,
    /// The reference as asked for (kept so that [`EvalPlan::without_nn`] can look again).
    asked_reference: Option<String>,
}

impl EvalPlan {
    /// The plan of a comma-separated list (`nn,weighted:1,oracle`; blanks around names
    /// ignored) with `reference` (a name of the list, or a spec equal to one of its entries)
    /// or, without one, [`DEFAULT_REFERENCE`] where it is in the list.
    pub fn parse(list: &str, reference: Option<&str>) -> Result<Self, EvalError> {
        let mut names = Vec::new();
        let mut specs = Vec::new();
        for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            specs.push(name.parse::<PolicySpec>().map_err(EvalError::Policy)?);
            names.push(name.to_owned());
        }
        if names.is_empty() {
            return Err(EvalError::Empty);
        }
        Self::of(names, specs, reference.map(str::to_owned))
    }

    fn of(names: Vec<String>, specs: Vec<PolicySpec>, asked: Option<String>) -> Result<Self, EvalError> {
        let reference = match &asked {
            Some(name) => {
                let spec: PolicySpec = name.parse().map_err(EvalError::Policy)?;
                let found = names
                    .iter()
                    .zip(&specs)
                    .position(|(n, s)| n == name || *s == spec);
                Some(found.ok_or_else(|| EvalError::Reference {
                    reference: name.clone(),
                    policies: names.join(","),
                })?)
            }
            None => specs.iter().position(|s| *s == DEFAULT_REFERENCE),
        };
        Ok(Self {
            names,
            specs,
            reference,
            asked_reference: asked,
        })
    }

    /// Whether a policy of the plan needs a trained model (`nn`).
    pub fn has_nn(&self) -> bool {
        self.specs.iter().any(is_nn)
    }

    /// The plan without its `nn` entries (when there is no model to run them); an error if
    /// nothing is left or the reference was one of them.
    pub fn without_nn(self) -> Result<Self, EvalError> {
        let (names, specs): (Vec<String>, Vec<PolicySpec>) = self
            .names
            .into_iter()
            .zip(self.specs)
            .filter(|(_, s)| !is_nn(s))
            .unzip();
        if names.is_empty() {
            return Err(EvalError::Empty);
        }
        Self::of(names, specs, self.asked_reference)
    }

    /// The controllers of the `nn` entries, in order (`default` where a name gave none):
    /// what the caller's lockstep run of the model takes.
    pub fn nn_controllers(&self, default: ValueMapConfig) -> Vec<ValueMapConfig> {
        self.specs
            .iter()
            .filter(|s| is_nn(s))
            .filter_map(|s| s.controller(default))
            .collect()
    }
}

fn is_nn(spec: &PolicySpec) -> bool {
    matches!(spec, PolicySpec::Nn(_))
}

/// Runs every policy of `plan` but `nn` on `seeds` of `scenario` over rayon's pool (`nn-perfect`
/// and the default of every controller: `controller`); per policy, the records in seed order.
/// `on_episode` is called once per finished episode (a progress bar).
pub fn run_hand_written(
    plan: &EvalPlan,
    scenario: &Scenario,
    seeds: &[u64],
    controller: ValueMapConfig,
    on_episode: impl Fn() + Sync,
) -> Result<Vec<Vec<EpisodeRecord>>, EvalError> {
    let (names, specs): (Vec<String>, Vec<PolicySpec>) = plan
        .names
        .iter()
        .zip(&plan.specs)
        .filter(|(_, s)| !is_nn(s))
        .map(|(n, s)| (n.clone(), *s))
        .unzip();
    // The `nn` entries run after these: their controllers are checked here too, so that a
    // plan that cannot run is refused before any episode.
    for (name, spec) in plan.names.iter().zip(&plan.specs).filter(|(_, s)| is_nn(s)) {
        let nn_controller = spec.controller(controller).unwrap_or(controller);
        let input = gridnav_controller::InputSpec::default();
        if let Err(unfit) =
            gridnav_controller::ControllerSession::for_scenario(nn_controller, &input, scenario)
        {
            return Err(JobsError::Policy {
                column: name.clone(),
                source: unfit.into(),
            }
            .into());
        }
    }
    let driver = |c: usize| Driver::of(specs[c], controller, scenario);
    Ok(run_jobs(scenario, &names, seeds, driver, on_episode)?)
}

/// The records of every policy of `plan`, in its order, from those of [`run_hand_written`]
/// and the `nn` runs (one per `nn` entry, in order).
pub fn merge_records(
    plan: &EvalPlan,
    hand_written: Vec<Vec<EpisodeRecord>>,
    nn: Vec<Vec<EpisodeRecord>>,
) -> Vec<Vec<EpisodeRecord>> {
    let (mut hand_written, mut nn) = (hand_written.into_iter(), nn.into_iter());
    plan.specs
        .iter()
        .map(|s| {
            if is_nn(s) {
                nn.next().expect("one run per nn entry")
            } else {
                hand_written.next().expect("one column per hand-written policy")
            }
        })
        .collect()
}

/// One policy's line of an evaluation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PolicyRow {
    /// The policy, as named.
    pub name: String,
    /// Mean, median, spread, truncations and the oracle ratio of its steps.
    #[serde(flatten)]
    pub summary: Summary,
    /// Map for map against the reference policy (none without one).
    pub paired: Option<Paired>,
    /// Its steps, episode by episode in suite order.
    pub steps: Vec<usize>,
}

/// An evaluation's result: what `eval --json` prints and `summary.json` holds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalSummary {
    /// The suite's name.
    pub suite: String,
    /// Episodes per policy.
    pub episodes: usize,
    /// The reference policy's name.
    pub reference: Option<String>,
    /// One row per policy, in the plan's order.
    pub policies: Vec<PolicyRow>,
}

impl EvalSummary {
    /// The summary of `records` (one list per policy of `plan`, in its order) on the suite
    /// `suite`.
    pub fn new(suite: &str, plan: &EvalPlan, records: &[Vec<EpisodeRecord>]) -> Self {
        let reference = plan.reference;
        let policies = plan
            .names
            .iter()
            .zip(records)
            .map(|(name, recs)| PolicyRow {
                name: name.clone(),
                summary: Summary::of(recs),
                paired: reference.and_then(|r| Paired::of(recs, &records[r])),
                steps: recs.iter().map(|r| r.steps).collect(),
            })
            .collect();
        Self {
            suite: suite.to_owned(),
            episodes: records.first().map_or(0, Vec::len),
            reference: reference.map(|r| plan.names[r].clone()),
            policies,
        }
    }

    /// The summary as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a summary serialises")
    }

    /// The table `eval` prints: a line on the paired columns, a header, a row per policy.
    pub fn table(&self) -> String {
        let refname = self.reference.as_deref().unwrap_or("-");
        // The name column as wide as the longest name (`nn-perfect@paper/walk=128` and longer).
        let w = self
            .policies
            .iter()
            .map(|r| r.name.len())
            .max()
            .unwrap_or(0)
            .max(14);
        let mut out = format!(
            "map for map against {refname}: the geometric mean of per-map step ratios with its 95% \
             interval (a bootstrap over maps), the shares of maps over 1.5x and 2x its steps, the \
             paired difference of steps (mean +- standard error), maps with fewer/more steps\n"
        );
        let _ = writeln!(
            out,
            "{:<w$} {:>8} {:>8} {:>8} {:>9} {:>8} {:>10} {:>14} {:>6} {:>6} {:>16} {:>12}",
            "policy",
            "mean",
            "median",
            "std",
            "truncated",
            "x oracle",
            "geo ratio",
            "95% interval",
            ">1.5x",
            ">2x",
            "paired diff",
            "better/worse"
        );
        for row in &self.policies {
            let s = &row.summary;
            let dash = || "-".to_owned();
            let (ratio, interval, tail15, tail2, diff, count) = row.paired.as_ref().map_or_else(
                || (dash(), dash(), dash(), dash(), dash(), dash()),
                |p| {
                    let [lo, hi] = p.ratio_interval;
                    let percent = |share: f64| format!("{:.0}%", 100.0 * share);
                    (
                        format!("{:.3}", p.geometric_mean_ratio),
                        format!("{lo:.3}-{hi:.3}"),
                        percent(p.tail[0]),
                        percent(p.tail[1]),
                        format!("{:+.1} +- {:.1}", p.mean_difference, p.difference_se),
                        format!("{}/{}", p.better, p.worse),
                    )
                },
            );
            let _ = writeln!(
                out,
                "{:<w$} {:>8.1} {:>8.1} {:>8.1} {:>9} {:>8.2} {ratio:>10} {interval:>14} {tail15:>6} \
                 {tail2:>6} {diff:>16} {count:>12}",
                row.name, s.mean, s.median, s.std, s.truncated, s.oracle_ratio,
            );
        }
        out
    }
}

/// The fields of an `episodes.csv` line after its first (the column's label).
pub(crate) const EPISODE_FIELDS: &str = "seed,steps,terminated,truncated,oracle_steps,oracle_ratio";

/// The text of `episodes.csv`: one line per episode, `{column},seed,steps,terminated,
/// truncated,oracle_steps,oracle_ratio`, the first field the column's label (a policy, a
/// theta), columns in order and each in seed order.
pub fn episodes_csv(column: &str, labels: &[String], records: &[Vec<EpisodeRecord>]) -> String {
    let mut csv = format!("{column},{EPISODE_FIELDS}\n");
    for (label, recs) in labels.iter().zip(records) {
        for r in recs {
            let _ = writeln!(
                csv,
                "{label},{},{},{},{},{},{:.4}",
                r.seed,
                r.steps,
                r.terminated,
                r.truncated,
                r.oracle_steps,
                r.oracle_ratio()
            );
        }
    }
    csv
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An `nn` entry whose controller cannot run on the suite's grid is refused before the
    /// hand-written policies' episodes, not after them.
    #[test]
    fn an_nn_controller_unfit_for_the_grid_is_refused_before_any_episode() {
        let scenario = Scenario {
            cols: 96,
            ..Scenario::detection()
        };
        let plan = EvalPlan::parse("weighted:1,nn@paper/symmetries=8", None).unwrap();
        let ran = std::sync::atomic::AtomicUsize::new(0);
        let e = run_hand_written(&plan, &scenario, &[1], ValueMapConfig::default(), || {
            ran.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("nn@paper/symmetries=8: ") && e.contains("64 x 96"),
            "{e}"
        );
        assert_eq!(ran.into_inner(), 0);
    }

    #[test]
    fn the_reference_is_the_teacher_unless_named_and_must_be_evaluated() {
        let plan = EvalPlan::parse(" greedy, weighted:1 ,oracle", None).unwrap();
        assert_eq!(plan.names, ["greedy", "weighted:1", "oracle"]);
        assert_eq!(plan.reference, Some(1));
        let plan = EvalPlan::parse("greedy,weighted:1", Some("greedy")).unwrap();
        assert_eq!(plan.reference, Some(0));
        // A spec equal to an entry names it too.
        let plan = EvalPlan::parse("greedy,weighted:1.0", Some("weighted:1")).unwrap();
        assert_eq!(plan.reference, Some(1));
        assert!(matches!(
            EvalPlan::parse("greedy", Some("oracle")),
            Err(EvalError::Reference { .. })
        ));
        assert!(matches!(EvalPlan::parse(" , ", None), Err(EvalError::Empty)));
        assert!(matches!(
            EvalPlan::parse("gredy", None),
            Err(EvalError::Policy(_))
        ));
        assert_eq!(EvalPlan::parse("greedy", None).unwrap().reference, None);
    }

    #[test]
    fn without_nn_keeps_the_rest_and_finds_the_reference_again() {
        let plan = EvalPlan::parse("nn,weighted:1,nn@paper,oracle", None).unwrap();
        assert!(plan.has_nn());
        assert_eq!(plan.nn_controllers(ValueMapConfig::default()).len(), 2);
        let rest = plan.without_nn().unwrap();
        assert_eq!(rest.names, ["weighted:1", "oracle"]);
        assert_eq!(rest.reference, Some(0));
        assert!(!rest.has_nn());
        assert!(matches!(
            EvalPlan::parse("nn", None).unwrap().without_nn(),
            Err(EvalError::Empty)
        ));
    }

    #[test]
    fn merge_puts_the_nn_runs_back_in_the_plans_order() {
        let record = |steps| EpisodeRecord {
            seed: 0,
            steps,
            total_reward: 0.0,
            terminated: true,
            truncated: false,
            path: Vec::new(),
            cleared: Vec::new(),
            oracle_steps: 1,
        };
        let plan = EvalPlan::parse("greedy,nn,oracle,nn@paper", None).unwrap();
        let merged = merge_records(
            &plan,
            vec![vec![record(1)], vec![record(3)]],
            vec![vec![record(2)], vec![record(4)]],
        );
        let steps: Vec<usize> = merged.iter().map(|r| r[0].steps).collect();
        assert_eq!(steps, [1, 2, 3, 4]);
    }
}
