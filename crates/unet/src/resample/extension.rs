//! The kernels of [`super::kernel`] as a burn-flex backend extension (inference: the plain
//! device; an autodiff device runs burn's own operations, see [`super`]).

use crate::flex_data::{f32s, flex_tensor};
use burn::backend::flex::FlexTensor;
use burn::backend::{Backend, Flex, backend_extension, tensor::FloatTensor};

use super::kernel::{self, Planes};

/// This extension's name in its panics.
const OP: &str = "resample";

/// A backend that pools and upsamples the U-Net's feature maps in one pass each.
#[backend_extension(Flex)]
pub trait ResampleBackend: Backend {
    /// [`kernel::max_pool_3x3_s2`]: `[B, C, H, W]` to `[B, C, (H - 1) / 2 + 1, (W - 1) / 2 + 1]`.
    fn max_pool_3x3_s2(x: FloatTensor<Self>) -> FloatTensor<Self>;

    /// [`kernel::upsample2x_cat`] without a skip: `[B, C, h, w]` to `[B, C, 2h, 2w]`.
    fn upsample2x(x: FloatTensor<Self>) -> FloatTensor<Self>;

    /// [`kernel::upsample2x_cat`]: `x` `[B, C_x, h, w]` and `skip` `[B, C_s, 2h, 2w]` to
    /// `[B, C_x + C_s, 2h, 2w]`.
    fn upsample2x_cat(x: FloatTensor<Self>, skip: FloatTensor<Self>) -> FloatTensor<Self>;
}

impl ResampleBackend for Flex {
    fn max_pool_3x3_s2(x: FlexTensor) -> FlexTensor {
        let x = x.to_contiguous();
        let s = planes(&x);
        let y = kernel::max_pool_3x3_s2(f32s(&x, OP), s);
        let shape = vec![
            s.batch,
            s.channels,
            kernel::pooled_side(s.height),
            kernel::pooled_side(s.width),
        ];
        flex_tensor(y, shape)
    }

    fn upsample2x(x: FlexTensor) -> FlexTensor {
        let x = x.to_contiguous();
        let s = planes(&x);
        let y = kernel::upsample2x_cat(f32s(&x, OP), s, &[], 0);
        flex_tensor(y, vec![s.batch, s.channels, 2 * s.height, 2 * s.width])
    }

    fn upsample2x_cat(x: FlexTensor, skip: FlexTensor) -> FlexTensor {
        let (x, skip) = (x.to_contiguous(), skip.to_contiguous());
        let (s, k) = (planes(&x), planes(&skip));
        assert!(
            k.batch == s.batch && k.height == 2 * s.height && k.width == 2 * s.width,
            "{OP}: a skip {k:?} for an input {s:?}"
        );
        let y = kernel::upsample2x_cat(f32s(&x, OP), s, f32s(&skip, OP), k.channels);
        flex_tensor(y, vec![s.batch, s.channels + k.channels, k.height, k.width])
    }
}

fn planes(x: &FlexTensor) -> Planes {
    let shape: &[usize] = x.layout().shape();
    match *shape {
        [batch, channels, height, width] => Planes {
            batch,
            channels,
            height,
            width,
        },
        ref other => panic!("{OP}: a [B, C, H, W] tensor expected, not {other:?}"),
    }
}
