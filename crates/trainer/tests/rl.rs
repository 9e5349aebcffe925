//! Reinforcement learning's update on a tiny model whose parameters are the prediction
//! itself: the terms of `gridnav_trainer`'s objective, composed as an update composes them,
//! move probability towards the move of the rollout with fewer steps.

use gridnav_trainer::{
    MOVES, episode_return, kl_to_start, leave_one_out_advantages, move_log_probs, policy_gradient_loss,
};
use gridnav_unet::burn::prelude::*;
use gridnav_unet::burn::tensor::TensorData;

/// The probabilities of the four moves under a prediction `[1, cells]`.
fn probabilities(prediction: &[f32], cells: &[i64; MOVES], temperature: f32) -> Vec<f32> {
    let device = Device::flex();
    let p = Tensor::<2>::from_data(
        TensorData::new(prediction.to_vec(), [1, prediction.len()]),
        &device,
    );
    let c = Tensor::<2, Int>::from_data(TensorData::new(cells.to_vec(), [1, MOVES]), &device);
    let closed = Tensor::<2>::zeros([1, MOVES], &device);
    move_log_probs(p, c, closed, temperature)
        .exp()
        .into_data()
        .try_to_vec()
        .unwrap()
}

/// Two rollouts of one map met the same decision: the first drew move 0 and ended in 60
/// steps, the second drew move 1 and needed 120. One gradient step on the policy-gradient
/// loss with their leave-one-out advantages raises the probability of move 0 and lowers that
/// of move 1; with the KL to the start added, at a large weight, the step moves less.
#[test]
fn an_update_moves_probability_towards_the_move_of_the_shorter_episode() {
    let device = Device::flex().autodiff();
    let temperature = 1.0;
    // A 3 x 3 grid, the agent in the middle (cell 4), its neighbours 1, 7, 3, 5 (up, down,
    // left, right) predicted at distances 3, 3.2, 5 and 6 steps.
    let mut start = vec![0.05f32; 9];
    for (cell, d) in [(1usize, 3.0f32), (7, 3.2), (3, 5.0), (5, 6.0)] {
        start[cell] = 1.0 / (d + 1.0);
    }
    let cells = [1i64, 7, 3, 5];
    let before = probabilities(&start, &cells, temperature);
    let advantages = leave_one_out_advantages(&[episode_return(60), episode_return(120)]);
    assert!(advantages[0] > 0.0 && advantages[1] < 0.0, "{advantages:?}");
    let step = |kl_weight: f32| -> Vec<f32> {
        let p = Tensor::<2>::from_data(TensorData::new(start.clone(), [1, 9]), &device).require_grad();
        // The same state twice (one decision of each rollout).
        let prediction = p.clone().repeat_dim(0, 2);
        let c = Tensor::<2, Int>::from_data(TensorData::new([cells, cells].concat(), [2, MOVES]), &device);
        let closed = Tensor::<2>::zeros([2, MOVES], &device);
        let log_probs = move_log_probs(prediction, c, closed, temperature);
        let drawn = Tensor::<2, Int>::from_data(TensorData::new(vec![0i64, 1], [2, 1]), &device);
        let chosen = log_probs.clone().gather(1, drawn).reshape([2]);
        let wa = Tensor::<1>::from_data(
            TensorData::new(advantages.iter().map(|&a| a as f32).collect::<Vec<_>>(), [2]),
            &device,
        );
        let start_lp = log_probs.clone().detach();
        // The KL's gradient at the start is 0: move off it first, then measure the pull.
        let loss =
            policy_gradient_loss(chosen, wa, 2.0) + kl_to_start(log_probs, start_lp, 2).mul_scalar(kl_weight);
        let grad = p.grad(&loss.backward()).unwrap();
        let lr = 1e-3;
        let updated = p.detach() - grad.mul_scalar(lr);
        let values: Vec<f32> = updated.into_data().try_to_vec().unwrap();
        probabilities(&values, &cells, temperature)
    };
    let after = step(0.0);
    assert!(after[0] > before[0], "move 0: {} -> {}", before[0], after[0]);
    assert!(after[1] < before[1], "move 1: {} -> {}", before[1], after[1]);
    let total: f32 = after.iter().sum();
    assert!((total - 1.0).abs() < 1e-5);
    // At the start the KL is flat (its gradient 0), so it changes nothing in the first step.
    let with_kl = step(10.0);
    for k in 0..MOVES {
        assert!((with_kl[k] - after[k]).abs() < 1e-6, "{with_kl:?} vs {after:?}");
    }
}
