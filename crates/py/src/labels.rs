//! The teacher's label stream in batches, equal to what `cargo xtask generate` writes.

use crate::env::LAYERS;
use gridnav_generator::{Generator, GeneratorConfig};
use numpy::{PyArray1, PyArray4, PyArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::sync::Mutex;

/// Batches `(input, target, mask)` of the label stream (SPEC 8): `input float32 (batch, 6,
/// rows, cols)`, the destination map `target float32 (batch, 1, rows, cols)` and the loss
/// mask `mask float32 (batch, 1, rows, cols)`, from the same seeded, shuffled, multi-threaded
/// stream as `cargo xtask generate --seed SEED` (its default configuration).
#[pyclass(module = "gridnav._gridnav")]
pub struct LabelStream {
    // The generator's receivers are not `Sync`; a mutex makes the class shareable.
    generator: Mutex<Generator>,
    batch: usize,
    rows: usize,
    cols: usize,
}

#[pymethods]
impl LabelStream {
    /// A stream of `batch`-sample batches from stream seed `seed` with `workers` threads
    /// (the stream depends on the worker count; `generate` uses 2).
    #[new]
    #[pyo3(signature = (seed = 0, batch = 32, workers = 2))]
    fn new(seed: u64, batch: usize, workers: usize) -> PyResult<Self> {
        if batch == 0 {
            return Err(PyValueError::new_err("batch must be at least 1"));
        }
        if workers == 0 {
            return Err(PyValueError::new_err("workers must be at least 1"));
        }
        let config = GeneratorConfig {
            seed,
            workers,
            ..Default::default()
        };
        let (rows, cols) = (config.scenario.rows, config.scenario.cols);
        let generator = Generator::start(&config).map_err(|e| PyValueError::new_err(crate::chain(&e)))?;
        Ok(Self {
            generator: Mutex::new(generator),
            batch,
            rows,
            cols,
        })
    }

    /// Samples per batch.
    #[getter]
    fn batch(&self) -> usize {
        self.batch
    }

    /// Samples handed out so far.
    #[getter]
    fn position(&self) -> PyResult<u64> {
        Ok(self.lock()?.position())
    }

    /// The next batch `(input, target, mask)`.
    #[allow(clippy::type_complexity)]
    fn next_batch<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(
        Bound<'py, PyArray4<f32>>,
        Bound<'py, PyArray4<f32>>,
        Bound<'py, PyArray4<f32>>,
    )> {
        let n = self.rows * self.cols;
        let (b, rows, cols) = (self.batch, self.rows, self.cols);
        let mut guard = self.lock()?;
        let generator: &mut Generator = &mut guard;
        // The workers make the samples; this thread only collects them, without the GIL.
        let (input, target, mask) = py
            .detach(|| {
                let mut input = Vec::with_capacity(b * LAYERS * n);
                let mut target = Vec::with_capacity(b * n);
                let mut mask = Vec::with_capacity(b * n);
                for _ in 0..b {
                    let s = generator.next_sample()?;
                    input.extend_from_slice(&s.input);
                    target.extend_from_slice(&s.target);
                    mask.extend_from_slice(&s.mask);
                }
                Ok::<_, gridnav_generator::GeneratorError>((input, target, mask))
            })
            .map_err(|e| PyRuntimeError::new_err(crate::chain(&e)))?;
        Ok((
            PyArray1::from_vec(py, input).reshape([b, LAYERS, rows, cols])?,
            PyArray1::from_vec(py, target).reshape([b, 1, rows, cols])?,
            PyArray1::from_vec(py, mask).reshape([b, 1, rows, cols])?,
        ))
    }
}

impl LabelStream {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, Generator>> {
        self.generator
            .lock()
            .map_err(|_| PyRuntimeError::new_err("the label stream failed earlier"))
    }
}
