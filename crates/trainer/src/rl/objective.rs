//! The terms of the reinforcement-learning objective (SPEC 11), one function each, in the
//! manner of CleanRL's single files: the episode's return, its leave-one-out baseline, the
//! policy-gradient loss, the KL to the starting policy and the entropy.
//!
//! The objective is per map and relative: the `K` rollouts of one map are compared with each
//! other only, so every map weighs the same whatever its length, as in the geometric mean
//! by which policies are judged.

use gridnav_unet::burn::prelude::*;

/// The return of an episode of `steps` steps: `-ln(steps)`. Against the rollouts of the same
/// map (its leave-one-out baseline) an advantage is `-ln(steps / geometric mean of the
/// others' steps)`, the per-map log ratio whose mean over maps is the log of the geometric
/// mean ratio by which policies are compared.
pub fn episode_return(steps: usize) -> f64 {
    -(steps.max(1) as f64).ln()
}

/// REINFORCE with the leave-one-out baseline (RLOO: Kool, van Hoof and Welling, "Buy 4
/// REINFORCE samples, get a baseline for free!", ICLR 2019 workshop; Ahmadian et al.,
/// "Back to Basics", ACL 2024): the advantage of each of the `K` returns of one map is its
/// return minus the mean of the other `K - 1`, `A_i = R_i - (sum_j R_j - R_i) / (K - 1)`.
/// Unbiased, because no rollout's baseline depends on its own actions. Fewer than two
/// returns have no baseline: all advantages 0.
pub fn leave_one_out_advantages(returns: &[f64]) -> Vec<f64> {
    let k = returns.len();
    if k < 2 {
        return vec![0.0; k];
    }
    let total: f64 = returns.iter().sum();
    returns
        .iter()
        .map(|&r| r - (total - r) / (k - 1) as f64)
        .collect()
}

/// The policy-gradient loss of a minibatch of decisions (Williams 1992, REINFORCE):
/// `-sum_b w_b A_b log pi(a_b | s_b) / total_weight`. `chosen_log_probs` is `[B]`, the
/// log-probability of the move each decision made (differentiable); `weighted_advantages`
/// `[B]` is `w_b A_b`, its episode's advantage times the decisions it stands for (an episode
/// keeps a uniform subsample of its decisions, so each kept one stands for `decisions /
/// kept`); `total_weight` is the sum of the weights over the whole update, so the
/// minibatches' losses add up to the update's mean per decision.
pub fn policy_gradient_loss(
    chosen_log_probs: Tensor<1>,
    weighted_advantages: Tensor<1>,
    total_weight: f64,
) -> Tensor<1> {
    (chosen_log_probs * weighted_advantages)
        .sum()
        .neg()
        .div_scalar(total_weight.max(f64::MIN_POSITIVE))
}

/// The KL divergence from the starting policy, `KL(pi || pi_0) = sum_a pi(a) (log pi(a) -
/// log pi_0(a))`, exact over each decision's (at most four) moves, summed over the `[B, 4]`
/// minibatch and divided by `count`, the decisions of the whole update: kickstarting's
/// distillation term (Schmitt et al., "Kickstarting Deep Reinforcement Learning", 2018) in
/// the direction PPO's and PIRLNav's KL penalties take, which keeps the fine-tuned policy
/// near the student it starts from. Impossible moves carry log-probability `-1e9` in both
/// and probability 0, so they add nothing.
pub fn kl_to_start(log_probs: Tensor<2>, start_log_probs: Tensor<2>, count: usize) -> Tensor<1> {
    let p = log_probs.clone().exp();
    (p * (log_probs - start_log_probs))
        .sum()
        .div_scalar(count.max(1) as f64)
}

/// The policy's entropy `-sum_a pi(a) log pi(a)`, summed over the `[B, 4]` minibatch and
/// divided by `count` (how spread its choices are; logged, and the optional bonus).
pub fn entropy(log_probs: Tensor<2>, count: usize) -> Tensor<1> {
    let p = log_probs.clone().exp();
    (p * log_probs).sum().neg().div_scalar(count.max(1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use gridnav_unet::burn::tensor::TensorData;

    fn values(t: Tensor<1>) -> Vec<f32> {
        t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
    }

    #[test]
    fn the_return_is_minus_the_log_of_the_steps() {
        assert_eq!(episode_return(1), 0.0);
        assert!((episode_return(100) + 100f64.ln()).abs() < 1e-12);
        // Advantages are log ratios: 50 steps against 100 is worth ln 2.
        assert!((episode_return(50) - episode_return(100) - 2f64.ln()).abs() < 1e-12);
    }

    #[test]
    fn leave_one_out_advantages_worked_by_hand() {
        // Returns 1, 2, 6: the others' means are 4, 3.5 and 1.5.
        let a = leave_one_out_advantages(&[1.0, 2.0, 6.0]);
        assert_eq!(a, vec![-3.0, -1.5, 4.5]);
        // They sum to 0 (K / (K - 1) times the centred returns).
        assert!(a.iter().sum::<f64>().abs() < 1e-12);
        // A map whose rollouts all take the same steps teaches nothing.
        assert_eq!(leave_one_out_advantages(&[2.5; 4]), vec![0.0; 4]);
        assert_eq!(leave_one_out_advantages(&[3.0]), vec![0.0]);
    }

    #[test]
    fn the_policy_gradient_loss_worked_by_hand() {
        let device = Device::flex();
        let logp = Tensor::<1>::from_data(TensorData::new(vec![-0.5f32, -2.0], [2]), &device);
        let wa = Tensor::<1>::from_data(TensorData::new(vec![2.0f32, -1.0], [2]), &device);
        // -(2 * -0.5 + -1 * -2) / 4 = -(−1 + 2) / 4 = -0.25
        let loss = values(policy_gradient_loss(logp, wa, 4.0));
        assert!((loss[0] + 0.25).abs() < 1e-6, "{loss:?}");
    }

    #[test]
    fn the_kl_and_the_entropy_worked_by_hand() {
        let device = Device::flex();
        // pi = (1/2, 1/2, 0, 0), pi_0 = (1/4, 3/4, 0, 0).
        let lp = |v: [f32; 4]| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [1, 4]), &device);
        let pi = lp([0.5f32.ln(), 0.5f32.ln(), -1e9, -1e9]);
        let pi0 = lp([0.25f32.ln(), 0.75f32.ln(), -1e9, -1e9]);
        let expected = 0.5 * (2f64.ln()) + 0.5 * ((0.5f64 / 0.75).ln());
        let kl = values(kl_to_start(pi.clone(), pi0, 1));
        assert!((f64::from(kl[0]) - expected).abs() < 1e-6, "{kl:?} vs {expected}");
        let kl_self = values(kl_to_start(pi.clone(), pi.clone(), 1));
        assert!(kl_self[0].abs() < 1e-7);
        let h = values(entropy(pi, 2));
        assert!((f64::from(h[0]) - 2f64.ln() / 2.0).abs() < 1e-6, "{h:?}");
    }
}
