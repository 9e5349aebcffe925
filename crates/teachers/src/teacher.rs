//! Which hand-written teacher labels the states, named once: [`TeacherSpec`], parsed from and
//! printed as `weighted:THETA`, `belief:THRESHOLD` or `bayes:COST`, and so written in
//! training configs and manifests. The label stream, on-policy labels, `nn-perfect:TEACHER`,
//! `eval`'s policies of the same names and `predict` all build their teacher from it.

use crate::belief::Belief;
use crate::policy::{Teacher, Weighted};
use gridnav_agent::BAYES_THRESHOLD;
use gridnav_env::DetectionConfig;

/// A hand-written teacher whose destination map `D'` (Eq. 7) labels states.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum TeacherSpec {
    /// `weighted:THETA` (the paper's teacher at theta = 1; Eqs. 3-7).
    Weighted(f32),
    /// `belief:THRESHOLD`: theta = 1 without the detected cells whose posterior of being the
    /// true target, by Bayes' rule over Eqs. 1-2, is below THRESHOLD ([`Belief`]).
    Belief(f32),
    /// `bayes:COST`: `belief:0.01` with its candidates weighed by their posterior, each
    /// `COST * ln(p_best / p)` steps farther ([`Belief::weighed`]).
    Bayes(f32),
}

impl Default for TeacherSpec {
    /// The paper's teacher, `weighted:1`.
    fn default() -> Self {
        TeacherSpec::Weighted(1.0)
    }
}

impl TeacherSpec {
    /// The teacher, weighing evidence (`belief`, `bayes`) by a scenario's detection curves.
    pub fn build(&self, detection: &DetectionConfig) -> Box<dyn Teacher + Send + Sync> {
        match *self {
            TeacherSpec::Weighted(theta) => Box::new(Weighted::new(theta)),
            TeacherSpec::Belief(threshold) => Box::new(Belief::with_detection(threshold, detection.clone())),
            TeacherSpec::Bayes(cost) => {
                Box::new(Belief::with_detection(BAYES_THRESHOLD, detection.clone()).weighed(cost))
            }
        }
    }

    /// The teacher if its number is in range, else the range it must be in: what the parser
    /// checks, for a teacher built in code too.
    pub fn check(self) -> Result<Self, &'static str> {
        let (ok, range) = match self {
            TeacherSpec::Weighted(theta) => (theta.is_finite(), "theta must be a finite number"),
            TeacherSpec::Belief(t) => (
                (0.0..=1.0).contains(&t),
                "the threshold must be a number in [0, 1]",
            ),
            TeacherSpec::Bayes(cost) => (
                cost.is_finite() && cost > 0.0,
                "the cost must be a positive number",
            ),
        };
        if ok { Ok(self) } else { Err(range) }
    }
}

impl std::fmt::Display for TeacherSpec {
    /// The teacher's policy name (`weighted:1`, `belief:0.1`, `bayes:3`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TeacherSpec::Weighted(theta) => write!(f, "weighted:{theta}"),
            TeacherSpec::Belief(threshold) => write!(f, "belief:{threshold}"),
            TeacherSpec::Bayes(cost) => write!(f, "bayes:{cost}"),
        }
    }
}

impl std::str::FromStr for TeacherSpec {
    type Err = String;

    /// `weighted:THETA` (a finite number), `belief:THRESHOLD` (in [0, 1]) or `bayes:COST`
    /// (positive).
    fn from_str(name: &str) -> Result<Self, String> {
        let (kind, value) = name.split_once(':').unwrap_or((name, ""));
        let teacher: fn(f32) -> TeacherSpec = match kind {
            "weighted" => TeacherSpec::Weighted,
            "belief" => TeacherSpec::Belief,
            "bayes" => TeacherSpec::Bayes,
            _ => {
                return Err(format!(
                    "`{name}` is none of weighted:THETA, belief:THRESHOLD, bayes:COST"
                ));
            }
        };
        // An unreadable number is out of every range (NaN is), so it gets the range's words.
        teacher(value.parse().unwrap_or(f32::NAN))
            .check()
            .map_err(|range| format!("`{name}`: {range}"))
    }
}

impl TryFrom<String> for TeacherSpec {
    type Error = String;

    fn try_from(name: String) -> Result<Self, String> {
        name.parse()
    }
}

impl From<TeacherSpec> for String {
    fn from(teacher: TeacherSpec) -> String {
        teacher.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_read_back_and_bad_ones_say_why() {
        for name in ["weighted:1", "weighted:-0.5", "belief:0.1", "bayes:3"] {
            let t: TeacherSpec = name.parse().unwrap();
            assert_eq!(t.to_string(), name);
        }
        for (bad, says) in [
            ("weighted:x", "finite"),
            ("belief:2", "[0, 1]"),
            ("bayes:0", "positive"),
            ("oracle", "none of"),
        ] {
            let e = bad.parse::<TeacherSpec>().unwrap_err();
            assert!(e.contains(says), "{bad}: {e}");
        }
        let json = serde_json::to_string(&TeacherSpec::Bayes(3.0)).unwrap();
        assert_eq!(json, "\"bayes:3\"");
        assert_eq!(
            serde_json::from_str::<TeacherSpec>(&json).unwrap(),
            TeacherSpec::Bayes(3.0)
        );
    }
}
