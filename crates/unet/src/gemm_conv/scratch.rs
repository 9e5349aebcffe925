//! Per-thread scratch buffers that the convolutions reuse from call to call: a fresh buffer
//! of several MiB each call would be a fresh mapping from the allocator, paid for in page
//! faults and the kernel's zeroing at its first write.

use std::cell::Cell;

thread_local! {
    /// The im2col matrix (in the backward pass also the column gradient), or Winograd's
    /// transformed input.
    pub(crate) static COLUMNS: Cell<Vec<f32>> = const { Cell::new(Vec::new()) };
    /// The product `Y'` (or `dY'`) before it is scattered into NCHW, or Winograd's 16 products.
    pub(crate) static PRODUCT: Cell<Vec<f32>> = const { Cell::new(Vec::new()) };
}

/// A scratch buffer taken from this thread's slot for the duration of one call and put back
/// afterwards; a nested call on the same thread (rayon work stealing) finds the slot empty
/// and allocates its own.
pub(crate) struct Scratch {
    slot: &'static std::thread::LocalKey<Cell<Vec<f32>>>,
    buf: Vec<f32>,
}

impl Scratch {
    pub(crate) fn take(slot: &'static std::thread::LocalKey<Cell<Vec<f32>>>) -> Self {
        Self {
            slot,
            buf: slot.with(Cell::take),
        }
    }

    /// The first `len` elements, grown if needed (their values are whatever was there).
    pub(crate) fn get(&mut self, len: usize) -> &mut [f32] {
        if self.buf.len() < len {
            self.buf.resize(len, 0.0);
        }
        &mut self.buf[..len]
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let buf = std::mem::take(&mut self.buf);
        self.slot.with(|slot| slot.set(buf));
    }
}
