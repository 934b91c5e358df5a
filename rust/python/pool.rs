//! Thread pools: one for each call that runs in parallel, never rayon's global one.
//!
//! A process forked after the global pool started (a `ProcessPoolExecutor` worker on Linux) inherits it without
//! its threads, and parallel work there would wait forever. Built fresh, in the forked worker too, a pool has
//! its threads. Starting them costs some tens of microseconds, against milliseconds of work.

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

use super::errors::ParameterError;

/// A pool of `threads` threads, or of rayon's default number (one per CPU) for `None`.
pub(super) fn fresh_pool(threads: Option<usize>) -> PyResult<rayon::ThreadPool> {
    match threads {
        Some(0) => Err(ParameterError::new_err("threads: must be at least 1, got 0")),
        None => rayon::ThreadPoolBuilder::new()
            .build()
            .map_err(|e| PyRuntimeError::new_err(format!("cannot start the thread pool: {e}"))),
        Some(t) => rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .map_err(|e| PyRuntimeError::new_err(format!("threads: cannot start {t} threads: {e}"))),
    }
}
