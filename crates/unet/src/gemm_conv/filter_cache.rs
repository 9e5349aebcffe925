//! The Winograd-transformed filters of an inference model, computed at its first forward
//! pass and kept for the next ones: its weights do not change between calls, and the
//! transform of F(4 x 4, 3 x 3) writes four times the weights' size on every call otherwise.
//!
//! A [`FilterCache`] is installed for the duration of one forward pass
//! ([`FilterCache::scope`]); the convolutions of that pass look their weight tensor up in it
//! by identity (its storage's address and layout). Each entry holds a clone of the weight
//! tensor, so the storage stays alive (no other tensor can come to live at that address) and
//! shared (burn-flex writes in place only into storage that it alone holds, so the values
//! cannot change under the entry). A cache is thus never stale; it only grows with the
//! number of distinct weight tensors seen, which is why only a folded, inference-only
//! [`crate::Unet`] holds one.

use burn::backend::flex::FlexTensor;
use std::cell::RefCell;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, PoisonError};

/// Which Winograd transform of a filter an entry holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum Transform {
    /// F(2 x 2, 3 x 3)'s `G g Gᵀ`, `[C_out][16][C_in]`.
    F2,
    /// F(4 x 4, 3 x 3)'s `G g Gᵀ`, `[C_out][36][C_in]`.
    F4,
}

/// One weight tensor's transformed filters.
#[derive(Debug)]
struct Entry {
    /// The weight itself: keeps its storage alive and shared.
    weight: FlexTensor,
    /// Its transform.
    filters: Arc<Vec<f32>>,
}

/// Transformed filters by weight tensor, shared by the clones of the model that holds it.
#[derive(Clone, Debug, Default)]
pub struct FilterCache {
    entries: Arc<Mutex<HashMap<(usize, Transform), Entry>>>,
}

thread_local! {
    /// The cache of the forward pass running on this thread, if any.
    static CURRENT: RefCell<Option<FilterCache>> = const { RefCell::new(None) };
}

/// Puts back the cache that was installed before a [`FilterCache::scope`], also on a panic.
struct Restore(Option<FilterCache>);

impl Drop for Restore {
    fn drop(&mut self) {
        let previous = self.0.take();
        CURRENT.with(|c| *c.borrow_mut() = previous);
    }
}

impl FilterCache {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// Runs `f` (a forward pass on this thread) with this cache installed: the Winograd
    /// convolutions it runs take their transformed filters from here, transforming and
    /// storing those of weights not seen before.
    pub fn scope<R>(&self, f: impl FnOnce() -> R) -> R {
        let previous = CURRENT.with(|c| c.borrow_mut().replace(self.clone()));
        let _restore = Restore(previous);
        f()
    }

    /// Weight tensors (and transforms) held.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// Whether nothing is held yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The `f32`s of transformed filters held (the cache's memory, four bytes each).
    pub fn floats(&self) -> usize {
        self.lock().values().map(|e| e.filters.len()).sum()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<(usize, Transform), Entry>> {
        // An entry is inserted whole or not at all, so a panic elsewhere leaves the map valid.
        self.entries.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The filters of `weight` under `transform`, made by `make` where not held yet. The lock
    /// is not held while `make` runs (it runs rayon tasks, and a thread waiting for them may
    /// be handed another forward pass's convolution).
    fn get_or_make(
        &self,
        weight: &FlexTensor,
        transform: Transform,
        make: impl FnOnce() -> Vec<f32>,
    ) -> Arc<Vec<f32>> {
        let key = (weight.bytes().as_ptr() as usize, transform);
        if let Some(e) = self.lock().get(&key).filter(|e| same_tensor(&e.weight, weight)) {
            return Arc::clone(&e.filters);
        }
        let filters = Arc::new(make());
        let mut entries = self.lock();
        let entry = entries.entry(key).or_insert_with(|| Entry {
            weight: weight.clone(),
            filters: Arc::clone(&filters),
        });
        if !same_tensor(&entry.weight, weight) {
            // Same storage, another view of it (a different layout): keep the newer one.
            *entry = Entry {
                weight: weight.clone(),
                filters: Arc::clone(&filters),
            };
        }
        filters
    }
}

/// Whether two tensors view the same storage the same way.
fn same_tensor(a: &FlexTensor, b: &FlexTensor) -> bool {
    a.bytes().as_ptr() == b.bytes().as_ptr() && a.layout() == b.layout() && a.dtype() == b.dtype()
}

/// The filters of `weight` under `transform`: from the cache installed on this thread where
/// there is one, else `make()`.
pub(crate) fn transformed(
    weight: &FlexTensor,
    transform: Transform,
    make: impl FnOnce() -> Vec<f32>,
) -> Arc<Vec<f32>> {
    let cache = CURRENT.with(|c| c.borrow().clone());
    match cache {
        Some(cache) => cache.get_or_make(weight, transform, make),
        None => Arc::new(make()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    fn tensor(values: Vec<f32>) -> FlexTensor {
        let n = values.len();
        FlexTensor::from_data(TensorData::new(values, vec![n]))
    }

    /// Inside a scope the transform runs once per weight tensor; outside, every time.
    #[test]
    fn a_weight_is_transformed_once_per_cache() {
        let (w1, w2) = (tensor(vec![1.0, 2.0]), tensor(vec![3.0, 4.0]));
        let calls = std::cell::Cell::new(0);
        let make = |w: &FlexTensor| {
            calls.set(calls.get() + 1);
            w.as_slice::<f32>()
                .unwrap()
                .iter()
                .map(|v| 2.0 * v)
                .collect::<Vec<f32>>()
        };
        let cache = FilterCache::new();
        for _ in 0..3 {
            cache.scope(|| {
                assert_eq!(*transformed(&w1, Transform::F4, || make(&w1)), vec![2.0, 4.0]);
                assert_eq!(*transformed(&w2, Transform::F4, || make(&w2)), vec![6.0, 8.0]);
                assert_eq!(transformed(&w1, Transform::F2, || make(&w1)).len(), 2);
            });
        }
        assert_eq!(calls.get(), 3);
        assert_eq!((cache.len(), cache.floats()), (3, 6));
        transformed(&w1, Transform::F4, || make(&w1));
        assert_eq!(calls.get(), 4, "no cache outside a scope");
    }

    /// An entry keeps its weight shared: a write to the model's tensor copies it first, so
    /// the entry's values (and filters) stay those of the weight they were made from, and the
    /// new values are looked up, and transformed, as a new tensor.
    #[test]
    fn a_weight_written_after_caching_is_a_new_tensor() {
        let w = tensor(vec![1.0, 2.0]);
        let cache = FilterCache::new();
        let first = cache.scope(|| transformed(&w, Transform::F4, || vec![1.0]));
        assert!(!w.is_unique(), "the cache holds a reference");
        drop(w);
        let w = tensor(vec![5.0, 6.0]);
        let second = cache.scope(|| transformed(&w, Transform::F4, || vec![5.0]));
        assert_eq!((first.to_vec(), second.to_vec()), (vec![1.0], vec![5.0]));
    }

    /// The scope is undone on the way out, also by a panic, and nests.
    #[test]
    fn scopes_nest_and_are_undone() {
        let (outer, inner) = (FilterCache::new(), FilterCache::new());
        let w = tensor(vec![1.0]);
        outer.scope(|| {
            inner.scope(|| transformed(&w, Transform::F2, || vec![0.0]));
            transformed(&w, Transform::F4, || vec![0.0]);
        });
        assert_eq!((outer.len(), inner.len()), (1, 1));
        let result =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| inner.scope(|| panic!("inside"))));
        assert!(result.is_err());
        transformed(&w, Transform::F4, || vec![0.0]);
        assert_eq!(inner.len(), 1, "no cache left installed after the panic");
    }
}
