//! The target detection model (SPEC 3, paper Eqs. 1-2 and Fig. 3).

use crate::grid::Terrain;
use crate::scenario::{DetectionConfig, DetectionCurve};

/// Eq. 1: probability of detecting a true target at distance `d`:
/// `1` for `d < a`, else `1 / (b (d - a) + 1)`.
pub fn true_target_probability(curve: &DetectionCurve, d: f64) -> f64 {
    if d < curve.true_a {
        1.0
    } else {
        1.0 / (curve.true_b * (d - curve.true_a) + 1.0)
    }
}

/// Eq. 2: probability of detecting a false alarm (as a target) at distance `d`:
/// `0` for `d < 1`, else `peak / (b (d - 1) + 1)`, the paper's `peak = 0.8`.
pub fn false_alarm_probability(peak: f64, curve: &DetectionCurve, d: f64) -> f64 {
    if d < 1.0 {
        0.0
    } else {
        peak / (curve.false_b * (d - 1.0) + 1.0)
    }
}

impl DetectionConfig {
    /// The curve of a terrain.
    pub fn curve(&self, terrain: Terrain) -> &DetectionCurve {
        match terrain {
            Terrain::Meadow => &self.meadow,
            Terrain::Forest => &self.forest,
        }
    }

    /// Probability that a visible target is reported this step. `terrain` is that of the
    /// target's cell; without terrain, or with detection off, every visible target is seen.
    pub fn probability(&self, is_true: bool, terrain: Option<Terrain>, d: f64) -> f64 {
        match (self.enabled, terrain) {
            (true, Some(t)) if is_true => true_target_probability(self.curve(t), d),
            (true, Some(t)) => false_alarm_probability(self.false_alarm_peak, self.curve(t), d),
            _ => 1.0,
        }
    }
}
