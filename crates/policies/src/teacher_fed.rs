//! The controller fed a teacher's own destination map (`nn-perfect:TEACHER`): Algorithm 1 on
//! `D'` that the teacher computes from the mental map itself, for the teachers whose map the
//! six input layers cannot reconstruct (`belief:THRESHOLD` and `bayes:COST` depend on the
//! misses, which no input layer holds). With `weighted:1` it is `nn-perfect` step for step.
//! It shows what a flawless student of that teacher would do with the NN policy's
//! controller: the mark that training on the teacher's labels aims at.

use crate::controller::ValueMapConfig;
use crate::evidence::BeliefFilter;
use crate::mental_map::MentalMap;
use crate::nn::belief_filter;
use crate::policy::{Policy, Teacher};
pub use crate::teacher::TeacherSpec;
use crate::value_map::ValueMap;
use gridnav_env::{Action, DetectionConfig, EpisodeRng, Stream, episode_rng};

/// Algorithm 1 fed the destination map of a teacher computed on the mental map (or, with
/// the controller's belief filter, on the filtered map, as the NN policy sees it). The
/// controller's `symmetries` setting changes nothing here: every teacher's map turns with
/// the grid (`tests/symmetry.rs`), so the average of its turned maps is the map itself.
pub struct TeacherFed {
    spec: TeacherSpec,
    teacher: Box<dyn Teacher + Send>,
    value_map: ValueMap,
    rng: EpisodeRng,
    /// The teacher's `D'` of the last decision, `[rows, cols]`.
    prediction: Vec<f32>,
    filter: Option<BeliefFilter>,
}

impl TeacherFed {
    /// The controller `config` fed `spec`'s destination maps, the teacher and the belief
    /// filter weighing evidence by the scenario's `detection` curves.
    pub fn new(spec: TeacherSpec, config: ValueMapConfig, detection: &DetectionConfig) -> Self {
        Self {
            spec,
            teacher: spec.build(detection),
            value_map: ValueMap::new(config),
            rng: episode_rng(0, Stream::Policy),
            prediction: Vec::new(),
            filter: belief_filter(&config, detection),
        }
    }
}

impl Policy for TeacherFed {
    fn name(&self) -> String {
        format!("nn-perfect:{}", self.spec)
    }

    fn reset(&mut self, episode_seed: u64) {
        // The same policy stream as `NnPolicy`'s, so `nn-perfect:weighted:1` draws what
        // `nn-perfect` draws.
        self.rng = episode_rng(episode_seed, Stream::Policy);
        self.value_map.reset(0);
        self.teacher.reset(episode_seed);
        if let Some(f) = &mut self.filter {
            f.reset();
        }
    }

    fn inspect(&self) -> Vec<(&'static str, &[f32])> {
        vec![
            ("P teacher's D'", &self.prediction),
            ("V value map", self.value_map.values()),
        ]
    }

    fn act(&mut self, map: &MentalMap) -> Action {
        let map = match &mut self.filter {
            Some(f) => f.filter(map),
            None => map,
        };
        self.prediction.resize(map.len(), 0.0);
        self.teacher.compute(map);
        self.teacher.destination_map(map, &mut self.prediction);
        self.value_map.update(map, &self.prediction, &mut self.rng)
    }
}
