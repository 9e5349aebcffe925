//! The shapes of a convolution, which gradients a backward pass computes and what it
//! returns: what the im2col and Winograd paths and the dispatch between them share.

/// The shapes of one convolution: input `[batch, channels_in, height, width]`, weight
/// `[channels_out, channels_in, kernel, kernel]`, the same stride and zero padding on both
/// axes, no dilation, no groups.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvGeometry {
    /// Samples.
    pub batch: usize,
    /// Input channels.
    pub channels_in: usize,
    /// Input rows.
    pub height: usize,
    /// Input columns.
    pub width: usize,
    /// Output channels.
    pub channels_out: usize,
    /// Kernel side.
    pub kernel: usize,
    /// Stride on both axes.
    pub stride: usize,
    /// Zero padding on each of the four sides.
    pub padding: usize,
}

impl ConvGeometry {
    /// The geometry of a convolution of an input of shape `x` by a weight of shape `w`, or
    /// `None` where this module does not compute it (non-square kernel, channel mismatch,
    /// zero stride, a kernel larger than the padded input).
    pub fn from_shapes(x: &[usize], w: &[usize], stride: usize, padding: usize) -> Option<Self> {
        let (&[batch, channels_in, height, width], &[channels_out, w_in, kh, kw]) = (x, w) else {
            return None;
        };
        let fits = kh == kw
            && w_in == channels_in
            && stride > 0
            && kh > 0
            && kh <= height + 2 * padding
            && kh <= width + 2 * padding;
        fits.then_some(Self {
            batch,
            channels_in,
            height,
            width,
            channels_out,
            kernel: kh,
            stride,
            padding,
        })
    }

    /// Output rows `H' = (H + 2 pad - k) / stride + 1`.
    pub fn out_height(&self) -> usize {
        (self.height + 2 * self.padding - self.kernel) / self.stride + 1
    }

    /// Output columns `W'`.
    pub fn out_width(&self) -> usize {
        (self.width + 2 * self.padding - self.kernel) / self.stride + 1
    }

    /// The output shape `[batch, channels_out, H', W']`.
    pub fn out_shape(&self) -> [usize; 4] {
        [self.batch, self.channels_out, self.out_height(), self.out_width()]
    }

    pub(crate) fn out_plane(&self) -> usize {
        self.out_height() * self.out_width()
    }

    pub(crate) fn in_plane(&self) -> usize {
        self.height * self.width
    }

    /// Rows of the im2col matrix: `C_in k k`.
    pub(crate) fn patch_len(&self) -> usize {
        self.channels_in * self.kernel * self.kernel
    }
}

/// Which gradients a backward pass computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Wanted {
    /// The input's.
    pub input: bool,
    /// The weight's.
    pub weight: bool,
    /// The bias's.
    pub bias: bool,
}

/// What a backward pass returns: each gradient that was [`Wanted`], in the shape of its
/// tensor, flattened.
#[derive(Debug, Default)]
pub struct ConvGradients {
    /// `[batch, channels_in, height, width]`.
    pub input: Option<Vec<f32>>,
    /// `[channels_out, channels_in, kernel, kernel]`.
    pub weight: Option<Vec<f32>>,
    /// `[channels_out]`.
    pub bias: Option<Vec<f32>>,
}

/// Panics unless the input, weight and bias slices have the lengths `g` gives them.
pub(crate) fn check_lengths(g: &ConvGeometry, x: &[f32], weight: &[f32], bias: Option<&[f32]>) {
    assert_eq!(x.len(), g.batch * g.channels_in * g.in_plane(), "input length");
    assert_eq!(weight.len(), g.channels_out * g.patch_len(), "weight length");
    if let Some(b) = bias {
        assert_eq!(b.len(), g.channels_out, "bias length");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_this_module_does_not_compute_are_refused() {
        assert!(ConvGeometry::from_shapes(&[1, 3, 8, 8], &[4, 3, 3, 3], 1, 1).is_some());
        assert!(ConvGeometry::from_shapes(&[1, 3, 8, 8], &[4, 2, 3, 3], 1, 1).is_none());
        assert!(ConvGeometry::from_shapes(&[1, 3, 8, 8], &[4, 3, 3, 1], 1, 1).is_none());
        assert!(ConvGeometry::from_shapes(&[1, 3, 8, 8], &[4, 3, 3, 3], 0, 1).is_none());
        assert!(ConvGeometry::from_shapes(&[1, 3, 2, 2], &[4, 3, 5, 5], 1, 1).is_none());
        assert!(ConvGeometry::from_shapes(&[3, 8, 8], &[4, 3, 3, 3], 1, 1).is_none());
    }
}
