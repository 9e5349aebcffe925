//! The settings of Algorithm 1 (SPEC 9): the paper's, and the knobs it left fixed, each with
//! a text form (`paper/walk=128/belief=0.1`) for the command line and for tables.
//! [`crate::value_map::ValueMap`] carries them out.

use gridnav_agent::Symmetries;

/// What Eq. 10's `lambda` does to the values of the cells the agent saw recently: the
/// paper's step uses [`Reduction::Recency`], walk mode's shortest path [`Reduction::Off`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reduction {
    /// The paper's: `lambda = 1` where `M_T > 0`, else `1 - M_R`.
    Recency,
    /// `lambda = 1` everywhere (Eq. 10 switched off).
    Off,
}

/// Which of the traversable neighbours with the same value the move goes to (Algorithm 1,
/// line 11).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ties {
    /// The first in action order (up, down, left, right).
    Order,
    /// The one with the largest prediction `P`, then the first in action order: where the
    /// value map is a shortest path alone (walk mode) and two neighbours are as near the
    /// destination, the one the prediction favours. Without it an agent whose destination
    /// alternates between two goals can step back and forth between two cells for good.
    Prediction,
    /// The one with the largest value of a residual student's teacher layer (the input
    /// teacher's own `D'`), then the first in action order; for a model without one, as
    /// [`Ties::Order`]. Where the student's prediction is its teacher layer plus a
    /// correction, the ties are broken by the part that carries no network error.
    Teacher,
}

/// Parameters of Algorithm 1: the paper's (SPEC 9) with [`ValueMapConfig::paper`], walk mode
/// (the default's one change), and the settings the documented policies use (the belief
/// filter, test-time symmetries, ties). The ablations measured in docs/experiments.md
/// ("The controller": waypoints, resets, nearest sampling, steering by the prediction,
/// revisits, holding the walk's destination, Eq. 10 off) left the library; commit 4e2fa64 has
/// them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValueMapConfig {
    /// `gamma` of Eq. 11: the per-step discount of the persistent values (0: no memory of
    /// earlier destinations).
    pub gamma: f32,
    /// `mu` of Eq. 12: the discount per cell of propagation.
    pub mu: f32,
    /// Cells within this of the prediction's maximum are candidate destinations.
    pub tolerance: f32,
    /// Walk mode: the destination is the first goal (an unobserved cell or a known target)
    /// that the teacher's own walk on the prediction enters within this many steps
    /// ([`crate::value_map::teacher_walk`]), and that step's value map is the destination's
    /// alone (Eq. 11 without persistence, Eq. 10 off: the shortest path to it); where the
    /// walk enters no goal, the paper's step. With a flawless prediction the walk is the
    /// teacher's own path on the current map, so the tie among the unobserved cells (all
    /// `D' = 1`) is broken the teacher's way instead of by Eqs. 8-9. `None`: off (the paper).
    pub walk: Option<u32>,
    /// The belief filter ([`gridnav_agent::BeliefFilter`]): the network sees, and the
    /// controller acts on, a mental map whose `M_T` keeps only the detected cells whose
    /// posterior of being the true target (Bayes over Eqs. 1-2, the detection scenario's
    /// curves) is at least this. `None`: off (the paper).
    pub belief: Option<f32>,
    /// The prediction averaged over this many of the grid's symmetries
    /// ([`gridnav_agent::Symmetries`]: the network sees the turned and mirrored inputs in
    /// one batch, each prediction is turned back). [`Symmetries::NONE`]: the network's own
    /// prediction (the paper).
    pub symmetries: Symmetries,
    /// Which of equally valued neighbours the move goes to.
    pub ties: Ties,
}

impl ValueMapConfig {
    /// SPEC 9 exactly: `gamma` 0.99, `mu` 0.95, tolerance 1e-6, Eq. 10 on recency,
    /// Eqs. 8-9 sampling, a new destination every step, steering by `V`.
    pub fn paper() -> Self {
        Self {
            gamma: 0.99,
            mu: 0.95,
            tolerance: 1e-6,
            walk: None,
            belief: None,
            symmetries: Symmetries::NONE,
            ties: Ties::Order,
        }
    }
}

impl ValueMapConfig {
    /// The default: the paper's controller with [`ValueMapConfig::walk`] mode over 128
    /// steps, chosen on `detection-val` (docs/experiments.md, "The controller": with the
    /// teacher's own `D'` it is on a par with the teacher, with the trained U-Net it needs
    /// fewer steps than the paper's controller), and [`Ties::Teacher`], chosen with the level
    /// gate on `detection-val-300` (docs/experiments.md, "The level gate"; the same as
    /// [`Ties::Order`] for a model without a teacher layer).
    pub fn tuned() -> Self {
        Self {
            walk: Some(128),
            ties: Ties::Teacher,
            ..Self::paper()
        }
    }
}

impl Default for ValueMapConfig {
    /// [`ValueMapConfig::tuned`].
    fn default() -> Self {
        Self::tuned()
    }
}

impl std::fmt::Display for ValueMapConfig {
    /// `paper`, or `paper/` followed by the settings that differ from it, `key=value`
    /// separated by `/` (what [`std::str::FromStr`] reads back).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let p = Self::paper();
        write!(f, "paper")?;
        if self.gamma != p.gamma {
            write!(f, "/gamma={}", self.gamma)?;
        }
        if self.mu != p.mu {
            write!(f, "/mu={}", self.mu)?;
        }
        if self.tolerance != p.tolerance {
            write!(f, "/tolerance={}", self.tolerance)?;
        }
        if let Some(k) = self.walk {
            write!(f, "/walk={k}")?;
        }
        if let Some(t) = self.belief {
            write!(f, "/belief={t}")?;
        }
        if self.symmetries != p.symmetries {
            write!(f, "/symmetries={}", self.symmetries.count())?;
        }
        match self.ties {
            Ties::Order => {}
            Ties::Prediction => write!(f, "/ties=prediction")?,
            Ties::Teacher => write!(f, "/ties=teacher")?,
        }
        Ok(())
    }
}

impl std::str::FromStr for ValueMapConfig {
    type Err = String;

    /// `paper`, optionally followed by `/key=value` overrides: `gamma`, `mu`, `tolerance`
    /// (numbers), `walk=STEPS|off`, `belief=THRESHOLD|off` (a posterior in `[0, 1]`),
    /// `symmetries=1|2|4|8`, `ties=order|prediction|teacher`.
    fn from_str(text: &str) -> Result<Self, String> {
        let mut parts = text.split('/');
        let mut c = match parts.next().map(str::trim) {
            Some("paper") => Self::paper(),
            other => {
                return Err(format!(
                    "controller `{}`: expected `paper` followed by `/key=value` settings",
                    other.unwrap_or("")
                ));
            }
        };
        for part in parts {
            let (key, value) = part
                .split_once('=')
                .ok_or_else(|| format!("controller setting `{part}`: expected key=value"))?;
            let number = |what: &str| -> Result<f32, String> {
                value
                    .parse::<f32>()
                    .ok()
                    .filter(|v| v.is_finite() && *v >= 0.0)
                    .ok_or_else(|| format!("controller `{what}` = `{value}`: expected a number >= 0"))
            };
            match key.trim() {
                "gamma" => c.gamma = number("gamma")?,
                "mu" => c.mu = number("mu")?,
                "tolerance" => c.tolerance = number("tolerance")?,
                "walk" => {
                    c.walk = count_or_off("walk", value)?;
                    if c.walk.is_some_and(|k| k > MAX_WALK) {
                        return Err(format!(
                            "controller `walk` = `{value}`: at most {MAX_WALK} steps (each decision walks that far)"
                        ));
                    }
                }
                "belief" => {
                    c.belief =
                        if value == "off" {
                            None
                        } else {
                            Some(number("belief")?).filter(|t| *t <= 1.0).map(Some).ok_or_else(|| {
                            format!("controller `belief` = `{value}`: expected a posterior in [0, 1] or off")
                        })?
                        }
                }
                "symmetries" => {
                    c.symmetries =
                        value
                            .parse::<usize>()
                            .ok()
                            .and_then(Symmetries::new)
                            .ok_or_else(|| {
                                format!("controller `symmetries` = `{value}`: expected 1, 2, 4 or 8")
                            })?;
                }
                "ties" => {
                    c.ties = choice(
                        "ties",
                        value,
                        &[
                            ("order", Ties::Order),
                            ("prediction", Ties::Prediction),
                            ("teacher", Ties::Teacher),
                        ],
                    )?;
                }
                other => {
                    return Err(format!(
                        "unknown controller setting `{other}`: expected gamma, mu, tolerance, walk, belief, \
                         symmetries or ties (the ablations waypoint, reset, sampling, steering, revisits, \
                         hold and reduction left the library: commit 4e2fa64 has them)"
                    ));
                }
            }
        }
        if c.gamma > 1.0 || c.mu > 1.0 {
            return Err(format!(
                "controller gamma {} and mu {} must be at most 1",
                c.gamma, c.mu
            ));
        }
        Ok(c)
    }
}

/// The longest walk of [`ValueMapConfig::walk`] the text form accepts: every decision may
/// walk that far, so a mistyped huge number would stall each step.
pub const MAX_WALK: u32 = 65_536;

/// A whole number `>= 1`, or `off` (`None`).
fn count_or_off(key: &str, value: &str) -> Result<Option<u32>, String> {
    if value == "off" {
        return Ok(None);
    }
    value
        .parse::<u32>()
        .ok()
        .filter(|&k| k >= 1)
        .map(Some)
        .ok_or_else(|| format!("controller `{key}` = `{value}`: expected a whole number >= 1 or off"))
}

/// The option named `value` of a setting with a fixed list of `options`, or an error that
/// lists them.
fn choice<T: Copy>(key: &str, value: &str, options: &[(&str, T)]) -> Result<T, String> {
    options
        .iter()
        .find(|(name, _)| *name == value)
        .map(|&(_, v)| v)
        .ok_or_else(|| {
            let names: Vec<&str> = options.iter().map(|(name, _)| *name).collect();
            format!("controller `{key}` = `{value}`: expected {}", names.join(" or "))
        })
}
