//! The convolution of [`super::dispatch`] as a burn backend extension: a forward for burn-flex
//! and a forward with a hand-written backward step for burn's autodiff over flex.

use crate::flex_data::{f32s, flex_tensor};
use burn::backend::autodiff::checkpoint::{base::Checkpointer, strategy::CheckpointStrategy};
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::ops::{ActivationOps, FloatTensorOps};
use burn::backend::{Autodiff, Backend, Flex, backend_extension, tensor::FloatTensor};

use super::dispatch;
use super::epilogue::Epilogue;
use super::filter_cache;
use super::geometry::{ConvGeometry, Wanted};

/// This extension's name in its panics.
const OP: &str = "gemm_conv2d";

/// A backend that runs this crate's im2col + GEMM convolution.
#[backend_extension(Flex, Autodiff)]
pub trait GemmConvBackend: Backend {
    /// `y = conv(x, weight) + bias` with the same stride and zero padding on both axes.
    /// Shapes: `x` `[B, C_in, H, W]`, `weight` `[C_out, C_in, k, k]`, `bias` `[C_out]`, the
    /// result `[B, C_out, H', W']`. The caller checks the shapes with
    /// [`ConvGeometry::from_shapes`] and the dtype (`f32`).
    fn gemm_conv2d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self>;

    /// `relu(conv(x, weight) + bias)`: a folded model's convolution with the ReLU that
    /// follows it. Shapes and checks as [`GemmConvBackend::gemm_conv2d`].
    fn gemm_conv2d_relu(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self>;

    /// `relu(conv(x, weight) + bias + residual)`, `residual` of the result's shape: a folded
    /// ResNet block's second convolution, its residual addition and the ReLU after it.
    /// Shapes and checks as [`GemmConvBackend::gemm_conv2d`].
    fn gemm_conv2d_add_relu(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        residual: FloatTensor<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self>;
}

impl GemmConvBackend for Flex {
    fn gemm_conv2d(
        x: FlexTensor,
        weight: FlexTensor,
        bias: FlexTensor,
        stride: usize,
        padding: usize,
    ) -> FlexTensor {
        inference(x, weight, bias, None, false, stride, padding)
    }

    fn gemm_conv2d_relu(
        x: FlexTensor,
        weight: FlexTensor,
        bias: FlexTensor,
        stride: usize,
        padding: usize,
    ) -> FlexTensor {
        inference(x, weight, bias, None, true, stride, padding)
    }

    fn gemm_conv2d_add_relu(
        x: FlexTensor,
        weight: FlexTensor,
        bias: FlexTensor,
        residual: FlexTensor,
        stride: usize,
        padding: usize,
    ) -> FlexTensor {
        inference(x, weight, bias, Some(residual), true, stride, padding)
    }
}

/// A convolution without gradients, `conv(x, weight) + bias`, then the residual's addition
/// and the ReLU where asked. No gradient follows it (the autodiff backend's tracked pass
/// below calls `dispatch::forward` itself): it runs the inference convolution, with the
/// transformed filters of the `FilterCache` installed on this thread, if any, and the
/// epilogue fused into it.
fn inference(
    x: FlexTensor,
    weight: FlexTensor,
    bias: FlexTensor,
    residual: Option<FlexTensor>,
    relu: bool,
    stride: usize,
    padding: usize,
) -> FlexTensor {
    let (x, weight) = (x.to_contiguous(), weight.to_contiguous());
    let g = geometry(&x, &weight, stride, padding);
    let residual = residual.map(|r| {
        let shape: &[usize] = r.layout().shape();
        assert_eq!(shape, &g.out_shape()[..], "{OP}: the residual's shape");
        r.to_contiguous()
    });
    let epilogue = Epilogue {
        residual: residual.as_ref().map(|r| f32s(r, OP)),
        relu,
    };
    let bias = bias.to_contiguous();
    let y = if super::inference_path() == super::InferencePath::Training {
        let mut y = dispatch::forward(f32s(&x, OP), f32s(&weight, OP), Some(f32s(&bias, OP)), &g);
        epilogue.apply(&mut y, 0, true);
        y
    } else {
        dispatch::inference(
            f32s(&x, OP),
            f32s(&weight, OP),
            Some(f32s(&bias, OP)),
            &g,
            |transform, make| filter_cache::transformed(&weight, transform, make),
            epilogue,
        )
    };
    flex_tensor(y, g.out_shape().to_vec())
}

/// The training forward pass: F(2 x 2, 3 x 3) where Winograd applies, the convolution whose
/// gradients the backward step computes.
fn training_forward(x: &FlexTensor, weight: &FlexTensor, bias: FlexTensor, g: &ConvGeometry) -> FlexTensor {
    let bias = bias.to_contiguous();
    let y = dispatch::forward(f32s(x, OP), f32s(weight, OP), Some(f32s(&bias, OP)), g);
    flex_tensor(y, g.out_shape().to_vec())
}

impl<C: CheckpointStrategy> GemmConvBackend for Autodiff<Flex, C> {
    fn gemm_conv2d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self> {
        match ConvBackward
            .prepare::<C>([x.node(), weight.node(), bias.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let xs = x.primitive().to_contiguous();
                let ws = weight.primitive().to_contiguous();
                let g = geometry(&xs, &ws, stride, padding);
                let y = training_forward(&xs, &ws, bias.into_primitive(), &g);
                prep.finish((xs, ws, g), y)
            }
            OpsKind::UnTracked(prep) => prep.finish(Flex::gemm_conv2d(
                x.into_primitive(),
                weight.into_primitive(),
                bias.into_primitive(),
                stride,
                padding,
            )),
        }
    }

    /// burn's own ReLU after [`GemmConvBackend::gemm_conv2d`], so that the gradients flow
    /// through both.
    fn gemm_conv2d_relu(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self> {
        Self::relu(Self::gemm_conv2d(x, weight, bias, stride, padding))
    }

    /// burn's own addition and ReLU after [`GemmConvBackend::gemm_conv2d`], so that the
    /// gradients flow through all three.
    fn gemm_conv2d_add_relu(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        residual: FloatTensor<Self>,
        stride: usize,
        padding: usize,
    ) -> FloatTensor<Self> {
        Self::relu(Self::float_add(
            Self::gemm_conv2d(x, weight, bias, stride, padding),
            residual,
        ))
    }
}

/// The backward step of [`GemmConvBackend::gemm_conv2d`]: parents input, weight, bias.
#[derive(Debug)]
struct ConvBackward;

impl Backward<Flex, 3> for ConvBackward {
    /// The input and weight of the forward pass (contiguous), and the geometry.
    type State = (FlexTensor, FlexTensor, ConvGeometry);

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _checkpointer: &mut Checkpointer) {
        let [node_x, node_w, node_b] = ops.parents;
        let dy = grads.consume::<Flex>(&ops.node).to_contiguous();
        let (x, w, g) = ops.state;
        let wanted = Wanted {
            input: node_x.is_some(),
            weight: node_w.is_some(),
            bias: node_b.is_some(),
        };
        let d = dispatch::backward(f32s(&x, OP), f32s(&w, OP), f32s(&dy, OP), &g, wanted);
        if let (Some(node), Some(dx)) = (node_x, d.input) {
            let shape = vec![g.batch, g.channels_in, g.height, g.width];
            grads.register::<Flex>(node.id, flex_tensor(dx, shape));
        }
        if let (Some(node), Some(dw)) = (node_w, d.weight) {
            let shape = vec![g.channels_out, g.channels_in, g.kernel, g.kernel];
            grads.register::<Flex>(node.id, flex_tensor(dw, shape));
        }
        if let (Some(node), Some(db)) = (node_b, d.bias) {
            grads.register::<Flex>(node.id, flex_tensor(db, vec![g.channels_out]));
        }
    }
}

fn geometry(x: &FlexTensor, weight: &FlexTensor, stride: usize, padding: usize) -> ConvGeometry {
    let (xs, ws): (&[usize], &[usize]) = (x.layout().shape(), weight.layout().shape());
    ConvGeometry::from_shapes(xs, ws, stride, padding)
        .unwrap_or_else(|| panic!("gemm_conv2d: no convolution of {xs:?} by {ws:?}"))
}
