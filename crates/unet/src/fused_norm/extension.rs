//! The kernels of [`super::kernel`] as burn backend extensions: the statistics on burn-flex,
//! the normalisation (with its ReLU) on burn-flex and on burn's autodiff over flex, with a
//! hand-written backward step.

use crate::flex_data::{f32s, flex_tensor};
use burn::backend::autodiff::checkpoint::{base::Checkpointer, strategy::CheckpointStrategy};
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::{Autodiff, Backend, Flex, backend_extension, tensor::FloatTensor};

use super::kernel::{self, Layout};

/// This extension's name in its panics.
const OP: &str = "batch norm";

/// A backend that computes train-mode BatchNorm statistics in one pass per channel.
#[backend_extension(Flex)]
pub trait NormStatsBackend: Backend {
    /// Per-channel mean and biased variance of `x` `[B, C, H, W]`: a `[2, C]` tensor, means
    /// first.
    fn batch_norm_stats(x: FloatTensor<Self>) -> FloatTensor<Self>;
}

/// A backend that runs train-mode BatchNorm, optionally followed by a ReLU, in one pass.
#[backend_extension(Flex, Autodiff)]
pub trait FusedNormBackend: Backend {
    /// `y = gamma (x - mean) / sqrt(var + epsilon) + beta` per channel, then `max(y, 0)`
    /// where `relu`. Shapes: `x` `[B, C, H, W]`, `gamma` and `beta` `[C]`, `stats` `[2, C]`
    /// (from [`NormStatsBackend::batch_norm_stats`] of the same `x`; a constant: no gradient
    /// flows into it, as the caller passes the statistics of this very batch); the result
    /// `[B, C, H, W]`.
    fn fused_batch_norm(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        stats: FloatTensor<Self>,
        epsilon: f64,
        relu: bool,
    ) -> FloatTensor<Self>;
}

impl NormStatsBackend for Flex {
    fn batch_norm_stats(x: FlexTensor) -> FlexTensor {
        let x = x.to_contiguous();
        let layout = layout(&x);
        let stats = kernel::channel_stats(f32s(&x, OP), layout);
        flex_tensor(stats, vec![2, layout.channels])
    }
}

impl FusedNormBackend for Flex {
    fn fused_batch_norm(
        x: FlexTensor,
        gamma: FlexTensor,
        beta: FlexTensor,
        stats: FlexTensor,
        epsilon: f64,
        relu: bool,
    ) -> FlexTensor {
        let (x, gamma, beta, stats) = (
            x.to_contiguous(),
            gamma.to_contiguous(),
            beta.to_contiguous(),
            stats.to_contiguous(),
        );
        let layout = layout(&x);
        let y = kernel::forward(
            f32s(&x, OP),
            layout,
            f32s(&stats, OP),
            f32s(&gamma, OP),
            f32s(&beta, OP),
            epsilon,
            relu,
        );
        let shape: &[usize] = x.layout().shape();
        flex_tensor(y, shape.to_vec())
    }
}

impl<C: CheckpointStrategy> FusedNormBackend for Autodiff<Flex, C> {
    fn fused_batch_norm(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        stats: FloatTensor<Self>,
        epsilon: f64,
        relu: bool,
    ) -> FloatTensor<Self> {
        let stats = stats.into_primitive().to_contiguous();
        match NormBackward
            .prepare::<C>([x.node(), gamma.node(), beta.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let xs = x.primitive().to_contiguous();
                let gs = gamma.primitive().to_contiguous();
                let bs = beta.primitive().to_contiguous();
                let y =
                    Flex::fused_batch_norm(xs.clone(), gs.clone(), bs.clone(), stats.clone(), epsilon, relu);
                prep.finish(
                    NormState {
                        x: xs,
                        gamma: gs,
                        beta: bs,
                        stats,
                        epsilon,
                        relu,
                    },
                    y,
                )
            }
            OpsKind::UnTracked(prep) => prep.finish(Flex::fused_batch_norm(
                x.into_primitive(),
                gamma.into_primitive(),
                beta.into_primitive(),
                stats,
                epsilon,
                relu,
            )),
        }
    }
}

/// What the backward step needs: the forward's input, parameters and statistics
/// (contiguous).
#[derive(Debug, Clone)]
struct NormState {
    x: FlexTensor,
    gamma: FlexTensor,
    beta: FlexTensor,
    stats: FlexTensor,
    epsilon: f64,
    relu: bool,
}

/// The backward step of [`FusedNormBackend::fused_batch_norm`]: parents input, gamma, beta.
#[derive(Debug)]
struct NormBackward;

impl Backward<Flex, 3> for NormBackward {
    type State = NormState;

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [node_x, node_gamma, node_beta] = ops.parents;
        let dy = grads.consume::<Flex>(&ops.node).to_contiguous();
        let s = ops.state;
        let layout = layout(&s.x);
        let (dx, dgamma, dbeta) = kernel::backward(
            f32s(&s.x, OP),
            f32s(&dy, OP),
            layout,
            f32s(&s.stats, OP),
            f32s(&s.gamma, OP),
            f32s(&s.beta, OP),
            s.epsilon,
            s.relu,
        );
        if let Some(node) = node_x {
            let shape: &[usize] = s.x.layout().shape();
            grads.register::<Flex>(node.id, flex_tensor(dx, shape.to_vec()));
        }
        if let Some(node) = node_gamma {
            grads.register::<Flex>(node.id, flex_tensor(dgamma, vec![layout.channels]));
        }
        if let Some(node) = node_beta {
            grads.register::<Flex>(node.id, flex_tensor(dbeta, vec![layout.channels]));
        }
    }
}

fn layout(x: &FlexTensor) -> Layout {
    let shape: &[usize] = x.layout().shape();
    let dims: [usize; 4] = shape
        .try_into()
        .unwrap_or_else(|_| panic!("batch norm: a [B, C, H, W] tensor expected, got {shape:?}"));
    Layout::of(dims)
}
