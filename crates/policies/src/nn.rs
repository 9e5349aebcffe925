//! The neural-network policy `pi_NN` (SPEC 9, paper Algorithm 1): a [`Predictor`] and the
//! persistent [`ValueMap`] that turns its predictions into steps.

use crate::controller::ValueMapConfig;
use crate::evidence::BeliefFilter;
use crate::input::InputWriter;
use crate::mental_map::MentalMap;
use crate::policy::Policy;
use crate::policy::PredictError;
use crate::predictor::Predictor;
use crate::symmetry::Symmetries;
use crate::value_map::ValueMap;
use gridnav_env::{Action, DetectionConfig, EpisodeRng, Stream, episode_rng};

/// The neural-network policy `pi_NN`: a predictor plus the value map (Algorithm 1). Its
/// destination sampling draws from the episode's policy stream, so runs are reproducible.
pub struct NnPolicy<P: Predictor> {
    predictor: P,
    value_map: ValueMap,
    rng: EpisodeRng,
    input: Vec<f32>,
    prediction: Vec<f32>,
    /// The transformed inputs and their predictions, where the controller averages over
    /// symmetries ([`ValueMapConfig::symmetries`]).
    batch_inputs: Vec<f32>,
    batch_predictions: Vec<f32>,
    /// The predictor's error on the last decision, until [`Policy::take_error`] takes it.
    error: Option<PredictError>,
    /// The belief filter of [`ValueMapConfig::belief`], if on.
    filter: Option<BeliefFilter>,
    /// The writer of the predictor's input layers.
    writer: InputWriter,
}

impl<P: Predictor> NnPolicy<P> {
    /// The policy for a predictor, with the default controller, on the built-in scenarios'
    /// detection curves.
    pub fn new(predictor: P) -> Self {
        Self::with_config(predictor, ValueMapConfig::default(), &DetectionConfig::default())
    }

    /// The policy for a predictor and a controller on a scenario whose detection curves are
    /// `detection` (the belief filter's and the evidence layer's).
    pub fn with_config(predictor: P, config: ValueMapConfig, detection: &DetectionConfig) -> Self {
        Self {
            value_map: ValueMap::new(config),
            rng: episode_rng(0, Stream::Policy),
            input: Vec::new(),
            prediction: Vec::new(),
            batch_inputs: Vec::new(),
            batch_predictions: Vec::new(),
            error: None,
            filter: belief_filter(&config, detection),
            writer: InputWriter::with_detection(predictor.input_layers(), detection.clone()),
            predictor,
        }
    }

    /// The value map (for pictures).
    pub fn value_map(&self) -> &ValueMap {
        &self.value_map
    }

    /// The last prediction, row-major.
    pub fn prediction(&self) -> &[f32] {
        &self.prediction
    }
}

impl<P: Predictor> Policy for NnPolicy<P> {
    fn name(&self) -> String {
        self.predictor.name()
    }

    fn reset(&mut self, episode_seed: u64) {
        self.rng = episode_rng(episode_seed, Stream::Policy);
        self.value_map.reset(0);
        if let Some(f) = &mut self.filter {
            f.reset();
        }
        self.writer.reset();
    }

    fn inspect(&self) -> Vec<(&'static str, &[f32])> {
        vec![
            ("P prediction", &self.prediction),
            ("V value map", self.value_map.values()),
        ]
    }

    fn act(&mut self, map: &MentalMap) -> Action {
        // The evidence layer weighs every detection, filtered or not.
        self.writer.observe(map);
        let map = match &mut self.filter {
            Some(f) => f.filter(map),
            None => map,
        };
        let n = map.len();
        self.input.resize(self.writer.layers().channels() * n, 0.0);
        self.prediction.resize(n, 0.0);
        self.writer
            .write(map, &mut self.input, self.predictor.input_scaling());
        let (rows, cols) = (map.rows(), map.cols());
        let symmetries = self.value_map.config().symmetries;
        let predicted = if symmetries == Symmetries::NONE {
            self.predictor
                .predict(&self.input, 1, rows, cols, &mut self.prediction)
        } else if !symmetries.fit(rows, cols) {
            // The same error as the lockstep run's, as this policy's predictor error.
            Err(Box::new(crate::symmetry::UnfitSymmetries {
                count: symmetries.count(),
                rows,
                cols,
            }) as PredictError)
        } else {
            let k = symmetries.count();
            self.batch_inputs.resize(k * self.input.len(), 0.0);
            self.batch_predictions.resize(k * n, 0.0);
            symmetries.write_inputs(&self.input, rows, cols, &mut self.batch_inputs);
            let predicted =
                self.predictor
                    .predict(&self.batch_inputs, k, rows, cols, &mut self.batch_predictions);
            if predicted.is_ok() {
                symmetries.average(&self.batch_predictions, rows, cols, &mut self.prediction);
            }
            predicted
        };
        if let Err(e) = predicted {
            // No decision without a prediction: the runner ends the episode with the error.
            self.error = Some(e);
            return Action::ALL[0];
        }
        self.value_map.update(map, &self.prediction, &mut self.rng)
    }

    fn take_error(&mut self) -> Option<PredictError> {
        self.error.take()
    }
}

/// The belief filter a controller asks for ([`ValueMapConfig::belief`]), with the detection
/// scenario's curves.
pub fn belief_filter(config: &ValueMapConfig, detection: &DetectionConfig) -> Option<BeliefFilter> {
    config.belief.map(|t| BeliefFilter::new(t, detection.clone()))
}
