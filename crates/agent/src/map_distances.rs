//! The distance maps of a mental map (SPEC 7, paper Section III-B): `D_T`, `D_U` and the
//! distances from one cell, computed by [`DistanceMap`]'s BFS over the mental map's template,
//! each skipped when the mental map has not changed since.

use crate::distance::DistanceMap;
use crate::mental_map::{MentalMap, UNOBSERVED};

impl DistanceMap {
    /// `D_T`: distance to the nearest cell with `M_T > 0`. Skipped if neither `M_O` nor the
    /// set of target cells changed since this map last computed it.
    pub fn targets(&mut self, map: &MentalMap) {
        let key = map.target_key();
        if self.key == Some(key) {
            return;
        }
        let t = map.detections();
        self.compute(map.padded(), map.bfs_template(), |i| t[i] > 0.0);
        self.key = Some(key);
    }

    /// `D_U`: distance to the nearest unobserved cell (`M_O = 0.5`). Skipped if `M_O` did not
    /// change since this map last computed it.
    pub fn unobserved(&mut self, map: &MentalMap) {
        let (epoch, occupancy) = map.occupancy_key();
        let key = (epoch, occupancy, u64::MAX);
        if self.key == Some(key) {
            return;
        }
        let o = map.occupancy();
        self.compute(map.padded(), map.bfs_template(), |i| o[i] == UNOBSERVED);
        self.key = Some(key);
    }

    /// BFS from one cell through traversable cells of the mental map.
    pub fn from_cell(&mut self, map: &MentalMap, start: usize) {
        self.compute_from(map.padded(), map.bfs_template(), start);
    }
}
