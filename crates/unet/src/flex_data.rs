//! Between burn-flex tensors and `f32` slices, for this crate's backend extensions
//! (`gemm_conv`, `fused_norm`).

use burn::backend::flex::FlexTensor;
use burn::tensor::TensorData;

/// The values of a contiguous `f32` flex tensor; `op` names the caller in the panic of a
/// tensor that is neither (the callers make them contiguous and check the dtype first).
pub(crate) fn f32s<'a>(t: &'a FlexTensor, op: &str) -> &'a [f32] {
    t.as_slice::<f32>()
        .unwrap_or_else(|| panic!("{op}: a contiguous f32 tensor expected"))
}

/// A flex tensor of `shape` holding `values`.
pub(crate) fn flex_tensor(values: Vec<f32>, shape: Vec<usize>) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(values, shape))
}
