//! The controller fed a teacher's own destination map (`nn-perfect:TEACHER`): Algorithm 1 on
//! `D'` that the teacher computes from the mental map itself, for the teachers whose map the
//! six input layers cannot reconstruct (`belief:THRESHOLD` and `bayes:COST` depend on the
//! misses, which no input layer holds). With `weighted:1` it is `nn-perfect` step for step.
//! It shows what a flawless student of that teacher would do with the NN policy's
//! controller: the mark that training on the teacher's labels aims at.

use crate::controller::ValueMapConfig;
use crate::input::InputSpec;
use crate::session::ControllerSession;
use gridnav_agent::MentalMap;
use gridnav_env::{Action, Scenario};
pub use gridnav_teachers::TeacherSpec;
use gridnav_teachers::{Policy, Teacher};

/// Algorithm 1 fed the destination map of a teacher computed on the mental map (or, with
/// the controller's belief filter, on the filtered map, as the NN policy sees it): the NN
/// policy's [`ControllerSession`] with the teacher in the network's place. The controller's
/// `symmetries` setting changes nothing here: every teacher's map turns with the grid
/// (`tests/symmetry.rs`), so the average of its turned maps is the map itself; the session
/// is built without it.
pub struct TeacherFed {
    spec: TeacherSpec,
    teacher: Box<dyn Teacher + Send>,
    session: ControllerSession,
    /// The teacher's `D'` of the last decision, `[rows, cols]`.
    prediction: Vec<f32>,
}

impl TeacherFed {
    /// The controller `config` fed `spec`'s destination maps on `scenario`, the teacher and
    /// the belief filter weighing evidence by the scenario's detection curves.
    pub fn new(spec: TeacherSpec, config: ValueMapConfig, scenario: &Scenario) -> Self {
        Self {
            spec,
            teacher: spec.build(&scenario.detection),
            session: ControllerSession::without_symmetries(config, &InputSpec::default(), scenario),
            prediction: Vec::new(),
        }
    }
}

impl Policy for TeacherFed {
    fn name(&self) -> String {
        format!("nn-perfect:{}", self.spec)
    }

    fn reset(&mut self, episode_seed: u64) {
        // The same session as `NnPolicy`'s, so `nn-perfect:weighted:1` draws what
        // `nn-perfect` draws.
        self.session.reset(episode_seed);
        self.teacher.reset(episode_seed);
    }

    fn inspect(&self) -> Vec<(&'static str, &[f32])> {
        vec![
            ("P teacher's D'", &self.prediction),
            ("V value map", self.session.value_map().values()),
        ]
    }

    fn act(&mut self, map: &MentalMap) -> Action {
        self.session.observe(map);
        let seen = self.session.seen(map);
        self.prediction.resize(seen.len(), 0.0);
        self.teacher.compute(seen);
        self.teacher.destination_map(seen, &mut self.prediction);
        self.session.decide(map, &self.prediction)
    }
}
