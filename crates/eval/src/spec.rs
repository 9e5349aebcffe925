//! Policies by name: the one parser of `random`, `greedy`, `weighted:THETA`, `oracle`,
//! `nn[@CONTROLLER]` and `nn-perfect[@CONTROLLER]`, for the command line, tables and the
//! Python package.

use gridnav_controller::NnPolicy;
use gridnav_controller::TeacherFed;
use gridnav_controller::TeacherPredictor;
use gridnav_controller::ValueMapConfig;
use gridnav_env::Scenario;
use gridnav_teachers::RunError;
use gridnav_teachers::TeacherSpec;
use gridnav_teachers::{Greedy, Policy, RandomPolicy};

/// A policy as it is named on the command line and in tables.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PolicySpec {
    /// `random`: a uniformly drawn step action every step, seeded by the episode.
    Random,
    /// `greedy`: towards the nearest known target, else the nearest unobserved cell.
    Greedy,
    /// `weighted:THETA`: Eq. 3 with the weights of `theta` (Eqs. 4-6).
    Weighted(f32),
    /// `oracle`: the shortest route on the true map (it sees everything).
    Oracle,
    /// `belief:THRESHOLD`: weighted theta = 1 without the detected cells whose posterior of
    /// being the true target (Eqs. 1-2, Bayes' rule) is below the threshold
    /// ([`gridnav_teachers::Belief`]).
    Belief(f32),
    /// `bayes:COST`: `belief:0.01` whose candidates are also weighed by their posterior, each
    /// `COST * ln(p_best / p)` steps farther than it is ([`gridnav_teachers::Belief::with_cost`]).
    Bayes(f32),
    /// `nn[@CONTROLLER]`: Algorithm 1 with a trained model, which the caller loads; `None`:
    /// the caller's default controller.
    Nn(Option<ValueMapConfig>),
    /// `nn-perfect[:TEACHER][@CONTROLLER]`: Algorithm 1 fed the destination map of
    /// `TEACHER` (`weighted:THETA`, `belief:THRESHOLD` or `bayes:COST`; the paper's teacher
    /// `weighted:1` when absent, and then named plain `nn-perfect`) computed on the mental
    /// map: what a flawless student of that teacher does.
    NnPerfect(TeacherSpec, Option<ValueMapConfig>),
}

impl PolicySpec {
    /// The controller of `nn` and `nn-perfect` (`default` where the name gave none); `None`
    /// for the other policies.
    pub fn controller(&self, default: ValueMapConfig) -> Option<ValueMapConfig> {
        match self {
            PolicySpec::Nn(c) | PolicySpec::NnPerfect(_, c) => Some(c.unwrap_or(default)),
            _ => None,
        }
    }

    /// The hand-written teacher this spec names (`weighted:THETA`, `belief:THRESHOLD`,
    /// `bayes:COST`), if it names one.
    pub fn teacher(&self) -> Option<TeacherSpec> {
        match *self {
            PolicySpec::Weighted(theta) => Some(TeacherSpec::Weighted(theta)),
            PolicySpec::Belief(threshold) => Some(TeacherSpec::Belief(threshold)),
            PolicySpec::Bayes(cost) => Some(TeacherSpec::Bayes(cost)),
            _ => None,
        }
    }

    /// The policy, ready to run on `scenario` (whose detection curves the policies that
    /// weigh evidence use), for every spec that needs no
    /// trained model and no true map (with `default` as its controller where the name gave
    /// none); `Ok(None)` for the oracle and `nn`. An error only for a scenario that cannot
    /// make an environment, or a controller whose symmetries do not fit its grid.
    pub fn build(
        &self,
        default: ValueMapConfig,
        scenario: &Scenario,
    ) -> Result<Option<Box<dyn Policy + Send>>, RunError> {
        let detection = &scenario.detection;
        let policy: Box<dyn Policy + Send> = match *self {
            PolicySpec::Random => Box::new(RandomPolicy::new()),
            PolicySpec::Greedy => Box::new(Greedy::new()),
            PolicySpec::Weighted(_) | PolicySpec::Belief(_) | PolicySpec::Bayes(_) => {
                self.teacher().expect("a teacher's name").build(detection)
            }
            // The weighted teachers' maps are a function of the paper's input layers: the NN
            // policy itself on the flawless predictor (the others need the misses).
            PolicySpec::NnPerfect(TeacherSpec::Weighted(theta), c) => Box::new(NnPolicy::for_scenario(
                TeacherPredictor::new(theta),
                c.unwrap_or(default),
                scenario,
            )?),
            PolicySpec::NnPerfect(teacher, c) => {
                Box::new(TeacherFed::new(teacher, c.unwrap_or(default), scenario))
            }
            PolicySpec::Oracle | PolicySpec::Nn(_) => return Ok(None),
        };
        Ok(Some(policy))
    }
}

impl From<TeacherSpec> for PolicySpec {
    /// The teacher as a policy of its own ([`PolicySpec::teacher`] reads it back).
    fn from(teacher: TeacherSpec) -> Self {
        match teacher {
            TeacherSpec::Weighted(theta) => PolicySpec::Weighted(theta),
            TeacherSpec::Belief(threshold) => PolicySpec::Belief(threshold),
            TeacherSpec::Bayes(cost) => PolicySpec::Bayes(cost),
        }
    }
}

impl std::fmt::Display for PolicySpec {
    /// The name [`std::str::FromStr`] reads back.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PolicySpec::Random => write!(f, "random"),
            PolicySpec::Greedy => write!(f, "greedy"),
            PolicySpec::Weighted(theta) => write!(f, "weighted:{theta}"),
            PolicySpec::Belief(threshold) => write!(f, "belief:{threshold}"),
            PolicySpec::Bayes(cost) => write!(f, "bayes:{cost}"),
            PolicySpec::Oracle => write!(f, "oracle"),
            PolicySpec::Nn(None) => write!(f, "nn"),
            PolicySpec::Nn(Some(c)) => write!(f, "nn@{c}"),
            PolicySpec::NnPerfect(t, c) => {
                write!(f, "nn-perfect")?;
                if *t != TeacherSpec::default() {
                    write!(f, ":{t}")?;
                }
                match c {
                    Some(c) => write!(f, "@{c}"),
                    None => Ok(()),
                }
            }
        }
    }
}

impl PolicySpec {
    /// `name` as [`std::str::FromStr`] reads it, or the older command-line spelling
    /// `weighted` with `theta` apart (`--policy weighted --theta 0.5`, theta 1 if absent);
    /// a `theta` beside any other name is an error, not ignored.
    pub fn with_theta(name: &str, theta: Option<f32>) -> Result<Self, String> {
        match (name, theta) {
            ("weighted", Some(t)) if !t.is_finite() => Err("--theta must be a finite number".into()),
            ("weighted", t) => Ok(PolicySpec::Weighted(t.unwrap_or(1.0))),
            (_, Some(_)) => Err(
                "--theta goes with `--policy weighted`; write the policy as `--policy weighted:THETA`".into(),
            ),
            (name, None) => name.parse(),
        }
    }
}

impl std::str::FromStr for PolicySpec {
    type Err = String;

    fn from_str(name: &str) -> Result<Self, String> {
        let (base, controller) = match name.split_once('@') {
            Some((base, spec)) => (
                base,
                Some(
                    spec.parse::<ValueMapConfig>()
                        .map_err(|e| format!("policy `{name}`: {e}"))?,
                ),
            ),
            None => (name, None),
        };
        match base {
            "nn" => return Ok(PolicySpec::Nn(controller)),
            "nn-perfect" => return Ok(PolicySpec::NnPerfect(TeacherSpec::default(), controller)),
            _ => {}
        }
        if let Some(teacher) = base.strip_prefix("nn-perfect:") {
            let teacher = teacher
                .parse::<TeacherSpec>()
                .map_err(|e| format!("policy `{name}`: nn-perfect's teacher {e}"))?;
            return Ok(PolicySpec::NnPerfect(teacher, controller));
        }
        match base {
            _ if controller.is_some() => {
                return Err(format!(
                    "policy `{name}`: only nn and nn-perfect take a controller"
                ));
            }
            "random" => return Ok(PolicySpec::Random),
            "greedy" => return Ok(PolicySpec::Greedy),
            "oracle" => return Ok(PolicySpec::Oracle),
            _ => {}
        }
        if ["weighted:", "belief:", "bayes:"]
            .iter()
            .any(|p| base.starts_with(p))
        {
            return base
                .parse::<TeacherSpec>()
                .map(PolicySpec::from)
                .map_err(|e| format!("policy {e}"));
        }
        Err(format!(
            "unknown policy `{name}`: expected nn, nn-perfect, weighted:THETA, belief:THRESHOLD, bayes:COST, greedy, random or oracle"
        ))
    }
}
