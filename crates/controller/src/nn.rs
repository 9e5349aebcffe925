//! The neural-network policy `pi_NN` (SPEC 9, paper Algorithm 1): a [`Predictor`] and the
//! [`ControllerSession`] that turns its predictions into steps, one episode at a time.

use crate::controller::ValueMapConfig;
use crate::predictor::Predictor;
use crate::session::ControllerSession;
use gridnav_agent::MentalMap;
use gridnav_agent::UnfitSymmetries;
use gridnav_env::{Action, Scenario};
use gridnav_teachers::Policy;
use gridnav_teachers::PredictError;

/// The neural-network policy `pi_NN`: a predictor plus the controller (Algorithm 1). Its
/// destination sampling draws from the episode's policy stream, so runs are reproducible.
pub struct NnPolicy<P: Predictor> {
    predictor: P,
    session: ControllerSession,
    input: Vec<f32>,
    predictions: Vec<f32>,
    /// The predictor's error on the last decision, until [`Policy::take_error`] takes it.
    error: Option<PredictError>,
}

impl<P: Predictor> NnPolicy<P> {
    /// The policy for a predictor with the default controller on the detection scenario.
    pub fn new(predictor: P) -> Self {
        Self::for_scenario(predictor, ValueMapConfig::default(), &Scenario::detection())
            .expect("the default controller averages over no symmetry")
    }

    /// The policy for a predictor and a controller on `scenario` (its grid and detection
    /// curves): refused where the controller averages over symmetries that do not map the
    /// grid onto itself.
    pub fn for_scenario(
        predictor: P,
        controller: ValueMapConfig,
        scenario: &Scenario,
    ) -> Result<Self, UnfitSymmetries> {
        Ok(Self {
            session: ControllerSession::for_scenario(controller, &predictor.input_spec(), scenario)?,
            input: Vec::new(),
            predictions: Vec::new(),
            error: None,
            predictor,
        })
    }
}

impl<P: Predictor> Policy for NnPolicy<P> {
    fn name(&self) -> String {
        self.predictor.name()
    }

    fn reset(&mut self, episode_seed: u64) {
        self.session.reset(episode_seed);
    }

    fn inspect(&self) -> Vec<(&'static str, &[f32])> {
        vec![
            ("P prediction", self.session.prediction()),
            ("V value map", self.session.value_map().values()),
        ]
    }

    fn act(&mut self, map: &MentalMap) -> Action {
        let (rows, cols, n) = (map.rows(), map.cols(), map.len());
        let k = self.session.samples();
        self.session.observe(map);
        self.input
            .resize(k * self.session.input_spec().channels() * n, 0.0);
        self.predictions.resize(k * n, 0.0);
        self.session.write_input(map, &mut self.input);
        if !self.session.needs_prediction() {
            // A settled input: the decision acts on its teacher layer.
            return self.session.decide(map, &[]);
        }
        if let Err(e) = self
            .predictor
            .predict(&self.input, k, rows, cols, &mut self.predictions)
        {
            // No decision without a prediction: the runner ends the episode with the error.
            self.error = Some(e);
            return Action::ALL[0];
        }
        self.session.decide(map, &self.predictions)
    }

    fn take_error(&mut self) -> Option<PredictError> {
        self.error.take()
    }
}
