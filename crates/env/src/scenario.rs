//! Scenario configuration (SPEC 2-5): every parameter of generation, observation, dynamics
//! and rewards, with the SPEC's values as defaults, loadable from TOML or JSON.

use crate::error::ConfigError;
use crate::fov::LineOfSight;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A TOML error on one line: its message and, where known, its line and column.
fn toml_message(text: &str, e: &toml::de::Error) -> String {
    let message = e.message().trim().replace('\n', "; ");
    match e.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            format!("{message} at line {line}, column {column}")
        }
        None => message,
    }
}

/// Smallest grid side accepted (SPEC 1).
pub const MIN_SIDE: usize = 16;

/// The most cells a map may have (2048 x 2048): a larger one would take gigabytes for the
/// grid and the mental map's layers before the first step.
pub const MAX_CELLS: usize = 1 << 22;

/// Everything that defines a family of episodes. Same scenario + same seed = same episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// A short name, shown in tables and file names.
    pub name: String,
    /// Grid height in cells (at least 16).
    pub rows: usize,
    /// Grid width in cells (at least 16).
    pub cols: usize,
    /// Cave generation (SPEC 2, "Caves").
    pub caves: CaveConfig,
    /// Terrain generation (SPEC 2, "Terrain"); `enabled = false` leaves FREE cells plain.
    pub terrain: TerrainConfig,
    /// Agent and target placement (SPEC 2, "Placement").
    pub placement: PlacementConfig,
    /// Line-of-sight arithmetic (SPEC 3): libtcod's (default) or exactly symmetric.
    pub line_of_sight: LineOfSight,
    /// Probabilistic detection of targets (SPEC 3, Eqs. 1-2).
    pub detection: DetectionConfig,
    /// What ends an episode (SPEC 4).
    pub goal: Goal,
    /// Reward per step and per event (SPEC 4).
    pub rewards: Rewards,
    /// Steps after which an episode is truncated (SPEC 4).
    pub max_steps: usize,
}

/// Parameters of the cellular-automaton cave generator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CaveConfig {
    /// Probability that an interior cell starts as WALL.
    pub fill_probability: f64,
    /// Passes of the 4-5 smoothing rule after the random fill.
    pub smoothing_passes: usize,
    /// Rounds of region dilation + smoothing before all but the largest region is filled.
    pub connect_rounds: usize,
    /// Smallest accepted fraction of FREE cells; a map outside the range is redrawn.
    pub min_free_fraction: f64,
    /// Largest accepted fraction of FREE cells.
    pub max_free_fraction: f64,
    /// How many times a map may be redrawn before generation fails.
    pub max_redraws: usize,
}

impl Default for CaveConfig {
    fn default() -> Self {
        Self {
            fill_probability: 0.45,
            smoothing_passes: 5,
            connect_rounds: 10,
            min_free_fraction: 0.35,
            max_free_fraction: 0.70,
            max_redraws: 100,
        }
    }
}

/// Parameters of the second automaton that paints MEADOW and FOREST.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TerrainConfig {
    /// Whether FREE cells get a terrain at all.
    pub enabled: bool,
    /// Probability that a FREE cell starts as FOREST.
    pub forest_probability: f64,
    /// Majority-rule passes that grow patches (walls do not vote).
    pub smoothing_passes: usize,
}

impl Default for TerrainConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            forest_probability: 0.5,
            smoothing_passes: 4,
        }
    }
}

/// How targets are scattered.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlacementMethod {
    /// Uniform FREE cells with a minimum separation from the agent and each other.
    TabuDisk,
    /// Targets dropped along a random walk: clustered.
    RandomWalk,
}

/// Agent and target placement.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlacementConfig {
    /// Tabu-disk or random-walk sampling.
    pub method: PlacementMethod,
    /// Number of targets (true target included).
    pub targets: usize,
    /// Minimum Euclidean distance from the agent (and, for tabu-disk, between targets).
    pub min_separation: f64,
    /// Tabu-disk only: the largest Euclidean distance of a target from the agent (the
    /// ladder's `near-16` keeps its target in view of the start); none: anywhere.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_separation: Option<f64>,
    /// Random walk: a target is dropped every this many steps.
    pub walk_drop_every: usize,
    /// Whether one of the targets, drawn uniformly, is the true target.
    pub true_target: bool,
}

impl Default for PlacementConfig {
    fn default() -> Self {
        Self {
            method: PlacementMethod::TabuDisk,
            targets: 10,
            min_separation: 8.0,
            max_separation: None,
            walk_drop_every: 5,
            true_target: true,
        }
    }
}

impl PlacementConfig {
    /// Checks `min_separation` and `max_separation`; the error names the field.
    fn validate_separations(&self) -> Result<(), ConfigError> {
        let bad = |field: &str, reason: String| ConfigError::Invalid {
            field: field.to_owned(),
            reason,
        };
        if !self.min_separation.is_finite() || self.min_separation < 0.0 {
            return Err(bad(
                "placement.min_separation",
                format!("{} is not a finite number >= 0", self.min_separation),
            ));
        }
        if let Some(max) = self.max_separation {
            if !(max.is_finite() && max >= 1.0 && max >= self.min_separation) {
                return Err(bad(
                    "placement.max_separation",
                    format!(
                        "{max} is not a finite number >= 1 and >= placement.min_separation = {}",
                        self.min_separation
                    ),
                ));
            }
            if self.method != PlacementMethod::TabuDisk {
                return Err(bad(
                    "placement.max_separation",
                    "applies to tabu-disk placement only".into(),
                ));
            }
        }
        Ok(())
    }
}

/// Detection curve parameters for one terrain: Eq. 1 (`true_a`, `true_b`) and Eq. 2 (`false_b`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectionCurve {
    /// Eq. 1: distance under which a true target is always detected.
    pub true_a: f64,
    /// Eq. 1: decay rate past `true_a`.
    pub true_b: f64,
    /// Eq. 2: decay rate of the false-alarm probability.
    pub false_b: f64,
}

/// The detection model of SPEC 3.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectionConfig {
    /// Off: every visible target is detected every step.
    pub enabled: bool,
    /// Eq. 2's numerator: the largest false-alarm detection probability.
    pub false_alarm_peak: f64,
    /// Curve in MEADOW (paper: a = 5, b = 0.2; false alarms b = 0.1).
    pub meadow: DetectionCurve,
    /// Curve in FOREST (paper: a = 3, b = 0.5; false alarms b = 0.2).
    pub forest: DetectionCurve,
}

impl Default for DetectionConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            false_alarm_peak: 0.8,
            meadow: DetectionCurve {
                true_a: 5.0,
                true_b: 0.2,
                false_b: 0.1,
            },
            forest: DetectionCurve {
                true_a: 3.0,
                true_b: 0.5,
                false_b: 0.2,
            },
        }
    }
}

/// What ends an episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Goal {
    /// Entering the true target ends the episode; false alarms are cleared on entry.
    FindTrueTarget,
    /// Every target is cleared on entry; the episode ends when all are.
    ClearAll,
}

/// Rewards of SPEC 4. The paper counts steps with `step = -1`; its richer example is
/// `meadow_step = -1`, `forest_step = -10`, `clear_target = 100`, `find_true_target = 1000`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Rewards {
    /// Reward of every step that ends on a cell without a per-terrain reward.
    pub step: f64,
    /// Replaces `step` for a step that ends in MEADOW.
    pub meadow_step: Option<f64>,
    /// Replaces `step` for a step that ends in FOREST.
    pub forest_step: Option<f64>,
    /// Added when a false alarm (or, in `clear-all`, any target) is cleared.
    pub clear_target: f64,
    /// Added when the true target is found.
    pub find_true_target: f64,
}

impl Default for Rewards {
    fn default() -> Self {
        Self {
            step: -1.0,
            meadow_step: None,
            forest_step: None,
            clear_target: 0.0,
            find_true_target: 0.0,
        }
    }
}

impl Default for Scenario {
    fn default() -> Self {
        Self::detection()
    }
}

impl Scenario {
    /// The `detection` scenario (SPEC 5; paper Sections II and IV): terrain, probabilistic
    /// detection, one true target among 10, found when entered.
    pub fn detection() -> Self {
        Self {
            name: "detection".into(),
            rows: 64,
            cols: 64,
            caves: CaveConfig::default(),
            terrain: TerrainConfig::default(),
            placement: PlacementConfig::default(),
            line_of_sight: LineOfSight::Libtcod,
            detection: DetectionConfig::default(),
            goal: Goal::FindTrueTarget,
            rewards: Rewards::default(),
            max_steps: 4000,
        }
    }

    /// The `sweep` scenario (SPEC 5; paper Section III-D): no terrain, every visible target
    /// detected, 10 targets by tabu-disk, all of which must be cleared.
    pub fn sweep() -> Self {
        Self {
            name: "sweep".into(),
            terrain: TerrainConfig {
                enabled: false,
                ..TerrainConfig::default()
            },
            placement: PlacementConfig {
                true_target: false,
                ..PlacementConfig::default()
            },
            detection: DetectionConfig {
                enabled: false,
                ..DetectionConfig::default()
            },
            goal: Goal::ClearAll,
            ..Self::detection()
        }
    }

    /// A rung of the ladder (SPEC 5, "The ladder"): a `side x side` cave map whose
    /// `targets` targets are placed at least `separation` cells from the agent and each
    /// other, an episode cut at `max_steps`. With `detection` off every visible target is
    /// detected; on, the paper's detection curves (Eqs. 1-2, the same sensor on every rung)
    /// with false alarms from the decoys. Either way the episode ends when the true target
    /// (one of the targets, drawn uniformly) is entered; the reward is -1 a step, so the
    /// return is minus the steps.
    fn rung(
        name: &str,
        side: usize,
        targets: usize,
        separation: f64,
        detection: bool,
        max_steps: usize,
    ) -> Self {
        Self {
            name: name.into(),
            rows: side,
            cols: side,
            placement: PlacementConfig {
                targets,
                min_separation: separation,
                ..PlacementConfig::default()
            },
            detection: DetectionConfig {
                enabled: detection,
                ..DetectionConfig::default()
            },
            max_steps,
            ..Self::detection()
        }
    }

    /// The ladder's first rung (SPEC 5): `find-16` with its one target 2 to 3 cells from the
    /// agent's start (so within the 7 x 7 cells around it), 64 steps, -0.01 a step: the rung
    /// that stock PPO with step actions climbs (docs/ladder.md).
    fn near_16() -> Self {
        let mut s = Self::rung("near-16", 16, 1, 2.0, false, 64);
        s.placement.max_separation = Some(3.0);
        s.rewards.step = -0.01;
        s
    }

    /// The ladder of scenarios from the smallest to the paper's, in order (SPEC 5): map size
    /// 16, 32 and 64; one target without detection (`find-SIDE`), then several with
    /// probabilistic detection and false alarms (`search-SIDE`), up to the paper's
    /// `detection` (10 targets on 64 x 64). Each a built-in name.
    pub const LADDER: [&'static str; 7] = [
        "near-16",
        "find-16",
        "search-16",
        "find-32",
        "search-32",
        "find-64",
        "detection",
    ];

    /// Names of the built-in scenarios, for `--help` and error messages.
    pub const BUILTIN: [&'static str; 8] = [
        "detection",
        "sweep",
        "near-16",
        "find-16",
        "search-16",
        "find-32",
        "search-32",
        "find-64",
    ];

    /// A built-in scenario by name.
    pub fn builtin(name: &str) -> Option<Self> {
        // Separations and step limits scale with the side (the paper's 8 cells and 4,000
        // steps at 64); the cave automaton and the sensor stay as they are.
        match name {
            "detection" => Some(Self::detection()),
            "sweep" => Some(Self::sweep()),
            "near-16" => Some(Self::near_16()),
            "find-16" => Some(Self::rung(name, 16, 1, 4.0, false, 256)),
            "search-16" => Some(Self::rung(name, 16, 3, 4.0, true, 256)),
            "find-32" => Some(Self::rung(name, 32, 1, 6.0, false, 1024)),
            "search-32" => Some(Self::rung(name, 32, 5, 6.0, true, 1024)),
            "find-64" => Some(Self::rung(name, 64, 1, 8.0, false, 4000)),
            _ => None,
        }
    }

    /// A built-in name, or else the path of a `.toml` or `.json` scenario file.
    pub fn resolve(name_or_path: &str) -> Result<Self, ConfigError> {
        match Self::builtin(name_or_path) {
            Some(s) => Ok(s),
            None => {
                let path = Path::new(name_or_path);
                if path.extension().is_none() && !path.exists() {
                    return Err(ConfigError::UnknownScenario(name_or_path.to_owned()));
                }
                Self::load(path)
            }
        }
    }

    /// Loads and validates a scenario from a `.toml` or `.json` file. Missing fields take
    /// their defaults (those of `detection`); unknown fields are errors.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        match ext {
            "toml" => Self::from_toml(&text),
            "json" => Self::from_json(&text),
            _ => Err(ConfigError::Format(format!(
                "{}: expected a .toml or .json file",
                path.display()
            ))),
        }
        .map_err(|e| e.in_file(path))
    }

    /// Parses and validates a scenario written in TOML.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let describe = |e: &toml::de::Error| toml_message(text, e);
        let de = toml::Deserializer::parse(text).map_err(|e| ConfigError::Parse(describe(&e)))?;
        let s: Self =
            serde_path_to_error::deserialize(de).map_err(|e| ConfigError::from_path(e, describe))?;
        s.validate()?;
        Ok(s)
    }

    /// Parses and validates a scenario written in JSON.
    pub fn from_json(text: &str) -> Result<Self, ConfigError> {
        let mut de = serde_json::Deserializer::from_str(text);
        let s: Self = serde_path_to_error::deserialize(&mut de)
            .map_err(|e| ConfigError::from_path(e, ToString::to_string))?;
        s.validate()?;
        Ok(s)
    }

    /// Checks every field; the error names the first invalid one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |field: &str, reason: String| ConfigError::Invalid {
            field: field.to_owned(),
            reason,
        };
        for (field, side) in [("rows", self.rows), ("cols", self.cols)] {
            if side < MIN_SIDE {
                return Err(bad(field, format!("{side} is below the minimum {MIN_SIDE}")));
            }
            if side > u16::MAX as usize {
                return Err(bad(field, format!("{side} is above the maximum {}", u16::MAX)));
            }
        }
        if self.rows * self.cols > MAX_CELLS {
            return Err(bad(
                "rows",
                format!(
                    "a {}x{} map has {} cells, more than the {MAX_CELLS} allowed (2048 x 2048)",
                    self.rows,
                    self.cols,
                    self.rows * self.cols
                ),
            ));
        }
        let probability = |field: &str, p: f64| {
            if p.is_finite() && (0.0..=1.0).contains(&p) {
                Ok(())
            } else {
                Err(bad(field, format!("{p} is not a probability in [0, 1]")))
            }
        };
        probability("caves.fill_probability", self.caves.fill_probability)?;
        probability("caves.min_free_fraction", self.caves.min_free_fraction)?;
        probability("caves.max_free_fraction", self.caves.max_free_fraction)?;
        probability("terrain.forest_probability", self.terrain.forest_probability)?;
        probability("detection.false_alarm_peak", self.detection.false_alarm_peak)?;
        if self.caves.min_free_fraction > self.caves.max_free_fraction {
            return Err(bad(
                "caves.min_free_fraction",
                format!(
                    "{} is above caves.max_free_fraction = {}",
                    self.caves.min_free_fraction, self.caves.max_free_fraction
                ),
            ));
        }
        if self.caves.max_redraws == 0 {
            return Err(bad("caves.max_redraws", "must be at least 1".into()));
        }
        for (name, curve) in [
            ("detection.meadow", &self.detection.meadow),
            ("detection.forest", &self.detection.forest),
        ] {
            for (leaf, v) in [
                ("true_a", curve.true_a),
                ("true_b", curve.true_b),
                ("false_b", curve.false_b),
            ] {
                if !v.is_finite() || v < 0.0 {
                    return Err(bad(
                        &format!("{name}.{leaf}"),
                        format!("{v} is not a finite number >= 0"),
                    ));
                }
            }
        }
        let p = &self.placement;
        p.validate_separations()?;
        if p.targets == 0 {
            return Err(bad("placement.targets", "must be at least 1".into()));
        }
        if p.walk_drop_every == 0 {
            return Err(bad("placement.walk_drop_every", "must be at least 1".into()));
        }
        // The smallest map generation accepts must hold the agent and every target.
        let min_free = (self.caves.min_free_fraction * (self.rows * self.cols) as f64).floor();
        let room = (min_free as usize).max(1) - 1;
        if p.targets > room {
            return Err(bad(
                "placement.targets",
                format!(
                    "{} targets cannot fit: a {}x{} map may have as few as {} free cells besides the agent",
                    p.targets, self.rows, self.cols, room
                ),
            ));
        }
        if self.goal == Goal::FindTrueTarget && !p.true_target {
            return Err(bad(
                "placement.true_target",
                "goal find-true-target needs a true target".into(),
            ));
        }
        let r = &self.rewards;
        for (field, v) in [
            ("rewards.step", Some(r.step)),
            ("rewards.meadow_step", r.meadow_step),
            ("rewards.forest_step", r.forest_step),
            ("rewards.clear_target", Some(r.clear_target)),
            ("rewards.find_true_target", Some(r.find_true_target)),
        ] {
            if let Some(v) = v
                && !v.is_finite()
            {
                return Err(bad(field, format!("{v} is not a finite number")));
            }
        }
        if self.max_steps == 0 {
            return Err(bad("max_steps", "must be at least 1".into()));
        }
        Ok(())
    }
}
