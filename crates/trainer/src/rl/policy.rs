//! The stochastic NN policy that reinforcement learning trains (SPEC 11): at a decision the
//! network is asked for (an unsettled input), the move to each traversable neighbour `n` of
//! the agent has the logit `-D(n) / tau`, where `D(n) = 1 / P(n) - 1` is the distance that
//! Eq. 7's `P = 1 / (D + 1)` encodes and `tau` the temperature: a softmax over the moves of
//! the distance the prediction puts on them. Its most likely move is the controller's own
//! first step of the walk on the prediction (the neighbour with the largest `P`), so the
//! deterministic NN policy is this one at `tau -> 0`; at a temperature of one step the
//! downhill neighbour of an exact distance field (`D - 1`, the others `D + 1`) is
//! `e^2 = 7.4` times as likely as each other, and near ties, the forks between two goals,
//! are sampled both ways. Settled inputs (the level gate) are decided as the controller
//! decides them, without the network: only the decisions the network makes are learned.

use gridnav_env::Action;
use gridnav_policies::MentalMap;
use gridnav_unet::burn::prelude::*;
use gridnav_unet::burn::tensor::activation::log_softmax;
use rand::Rng;

/// The moves of a decision: one per [`Action`], in [`Action::ALL`]'s order.
pub const MOVES: usize = 4;

/// The smallest prediction a logit reads: `D` is at most `1 / MIN_PREDICTION - 1` = 999
/// steps (a prediction at or below 0, which the residual model's clamp can give, would be
/// infinitely far).
pub const MIN_PREDICTION: f32 = 1e-3;

/// The log-probability that stands for an impossible move (into a known wall or off the
/// grid): its probability underflows to 0 and its gradient with it.
pub const CLOSED_LOGIT: f32 = -1e9;

/// Where each move of a decision leads: the cell (row-major; the agent's own for a closed
/// move) and whether the move is open (a traversable neighbour).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MoveChoice {
    /// The cell each move enters, in [`Action::ALL`]'s order.
    pub cells: [u32; MOVES],
    /// Whether that move is open.
    pub open: [bool; MOVES],
}

impl MoveChoice {
    /// The moves open to the agent of `map`.
    pub fn of(map: &MentalMap) -> Self {
        let agent = map.agent_index() as u32;
        let mut choice = Self {
            cells: [agent; MOVES],
            open: [false; MOVES],
        };
        for (action, cell) in map.neighbours(map.agent_index()) {
            let k = action_index(action);
            choice.cells[k] = cell as u32;
            choice.open[k] = true;
        }
        choice
    }

    /// The action of move `k`.
    pub fn action(k: usize) -> Action {
        Action::ALL[k]
    }
}

/// The position of `action` in [`Action::ALL`].
pub fn action_index(action: Action) -> usize {
    Action::ALL.iter().position(|&a| a == action).unwrap_or_default()
}

/// The distance `D = 1 / P - 1` that a predicted destination value `P` encodes (Eq. 7
/// inverted), `P` read within `[MIN_PREDICTION, 1]`.
pub fn encoded_distance(p: f32) -> f32 {
    1.0 / p.clamp(MIN_PREDICTION, 1.0) - 1.0
}

/// The moves' logits `-D(n) / tau` for a prediction `[rows * cols]` (row-major), closed
/// moves at [`CLOSED_LOGIT`].
pub fn move_logits(prediction: &[f32], choice: &MoveChoice, temperature: f32) -> [f32; MOVES] {
    let mut logits = [CLOSED_LOGIT; MOVES];
    for k in 0..MOVES {
        if choice.open[k] {
            logits[k] = -encoded_distance(prediction[choice.cells[k] as usize]) / temperature;
        }
    }
    logits
}

/// The moves' probabilities, a softmax of `logits` (in `f64`, stable).
pub fn move_probabilities(logits: &[f32; MOVES]) -> [f64; MOVES] {
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max) as f64;
    let mut p = logits.map(|z| (z as f64 - max).exp());
    let total: f64 = p.iter().sum();
    for v in &mut p {
        *v /= total;
    }
    p
}

/// A move drawn from the softmax of `logits` with `rng`: its index in [`Action::ALL`].
pub fn sample_move(logits: &[f32; MOVES], rng: &mut impl Rng) -> usize {
    let p = move_probabilities(logits);
    let mut u = rng.random::<f64>();
    let mut last_open = 0;
    for (k, &pk) in p.iter().enumerate() {
        if pk > 0.0 {
            if u < pk {
                return k;
            }
            u -= pk;
            last_open = k;
        }
    }
    last_open
}

/// `x` clamped to `[lo, hi]` in value with the gradient of `x` itself (a straight-through
/// clamp): the residual model's output is clamped to `[0, 1]` as the controller reads it,
/// and a move whose cell stands at the bound still learns.
fn straight_through_clamp(x: Tensor<2>, lo: f32, hi: f32) -> Tensor<2> {
    let clamped = x.clone().clamp(lo, hi);
    x.clone() + (clamped - x).detach()
}

/// The moves' log-probabilities, differentiable in the prediction: `prediction` is the
/// model's output before its clamp, `[B, rows * cols]`; `cells` `[B, 4]` the cells the moves
/// enter ([`MoveChoice::cells`]); `closed` `[B, 4]` 1 where a move is closed, else 0.
/// Returns `[B, 4]`, `log softmax(-D / tau)` with `D = 1 / clamp(P) - 1`.
pub fn move_log_probs(
    prediction: Tensor<2>,
    cells: Tensor<2, Int>,
    closed: Tensor<2>,
    temperature: f32,
) -> Tensor<2> {
    let p = straight_through_clamp(prediction.gather(1, cells), MIN_PREDICTION, 1.0);
    let distance = p.recip().sub_scalar(1.0);
    let logits = distance.div_scalar(-temperature) + closed.mul_scalar(CLOSED_LOGIT);
    log_softmax(logits, 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use gridnav_unet::burn::tensor::TensorData;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn logits_are_minus_the_encoded_distance_over_the_temperature() {
        // P = 1/3 encodes D = 2, P = 1/5 D = 4; closed moves stay closed.
        let mut prediction = vec![0.0f32; 4];
        prediction[1] = 1.0 / 3.0;
        prediction[2] = 0.2;
        let choice = MoveChoice {
            cells: [1, 2, 0, 0],
            open: [true, true, false, false],
        };
        let z = move_logits(&prediction, &choice, 0.5);
        assert!((z[0] + 4.0).abs() < 1e-5 && (z[1] + 8.0).abs() < 1e-5, "{z:?}");
        assert_eq!(z[2], CLOSED_LOGIT);
        let p = move_probabilities(&z);
        // e^-4 / (e^-4 + e^-8) = 1 / (1 + e^-4)
        assert!((p[0] - 1.0 / (1.0 + (-4f64).exp())).abs() < 1e-6, "{p:?}");
        assert_eq!(p[2], 0.0);
    }

    #[test]
    fn sampling_follows_the_probabilities_and_never_takes_a_closed_move() {
        let z = [0.0f32, 2f32.ln(), CLOSED_LOGIT, CLOSED_LOGIT];
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut counts = [0usize; MOVES];
        for _ in 0..30_000 {
            counts[sample_move(&z, &mut rng)] += 1;
        }
        assert_eq!(counts[2] + counts[3], 0);
        let share = counts[1] as f64 / 30_000.0;
        assert!((share - 2.0 / 3.0).abs() < 0.01, "{counts:?}");
    }

    /// The log-probability of a move and its gradient in the prediction, against the hand
    /// computation: `d log pi(a) / d z_j = [j = a] - pi_j` and `dz_j / dP_j = 1 / (tau P_j^2)`.
    #[test]
    fn the_log_probability_and_its_gradient_worked_by_hand() {
        let device = Device::flex().autodiff();
        let tau = 0.5f32;
        // A 2 x 3 "model": the prediction itself is the parameter.
        let values = [0.25f32, 0.5, 0.2, 0.9, 1.3, 0.1];
        let prediction =
            Tensor::<2>::from_data(TensorData::new(values.to_vec(), [1, 6]), &device).require_grad();
        // Moves into cells 0, 1, 2 (open) and a closed one (cell 4, the agent's).
        let cells = Tensor::<2, Int>::from_data(TensorData::new(vec![0i64, 1, 2, 4], [1, 4]), &device);
        let closed = Tensor::<2>::from_data(TensorData::new(vec![0f32, 0.0, 0.0, 1.0], [1, 4]), &device);
        let log_probs = move_log_probs(prediction.clone(), cells, closed, tau);
        let lp: Vec<f32> = log_probs.clone().into_data().try_to_vec().unwrap();
        // D = 3, 1, 4: logits -6, -2, -8.
        let z = [-6f64, -2.0, -8.0];
        let norm = z.iter().map(|v| v.exp()).sum::<f64>().ln();
        for k in 0..3 {
            assert!((f64::from(lp[k]) - (z[k] - norm)).abs() < 1e-5, "{lp:?}");
        }
        assert!(lp[3] < -1e8);
        // The gradient of log pi(move 0).
        let chosen = log_probs.narrow(1, 0, 1).sum();
        let grads = chosen.backward();
        let g: Vec<f32> = prediction.grad(&grads).unwrap().into_data().try_to_vec().unwrap();
        let pi: Vec<f64> = z.iter().map(|v| (v - norm).exp()).collect();
        for (j, &p_j) in [0.25f64, 0.5, 0.2].iter().enumerate() {
            let expected = (f64::from(u8::from(j == 0)) - pi[j]) / (f64::from(tau) * p_j * p_j);
            assert!(
                (f64::from(g[j]) - expected).abs() < 1e-3 * expected.abs().max(1.0),
                "cell {j}: {} vs {expected}",
                g[j]
            );
        }
        // Cells no move enters (3, 5) and the closed move's (4) get no gradient.
        assert_eq!((g[3], g[4], g[5]), (0.0, 0.0, 0.0));
    }

    #[test]
    fn the_straight_through_clamp_reads_the_bound_and_passes_the_gradient() {
        let device = Device::flex().autodiff();
        let x = Tensor::<2>::from_data(TensorData::new(vec![1.5f32, 0.5], [1, 2]), &device).require_grad();
        let y = straight_through_clamp(x.clone(), 0.0, 1.0);
        let v: Vec<f32> = y.clone().into_data().try_to_vec().unwrap();
        assert_eq!(v, vec![1.0, 0.5]);
        let g: Vec<f32> = x
            .grad(&y.sum().backward())
            .unwrap()
            .into_data()
            .try_to_vec()
            .unwrap();
        assert_eq!(g, vec![1.0, 1.0]);
    }
}
