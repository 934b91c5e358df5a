//! The exception classes, written once: one table generates the classes, the mapping from the core's
//! [`Error`] variants (`From<Error> for PyErr`, so `?` converts), the module registration and `_core.ERRORS`, the
//! `(name, parent, doc)` rows that the Python package imports its classes from and that the stub test compares
//! with `_core.pyi`. Every class subclasses `ObdsmcError`, itself a `ValueError`, so `except ValueError` works.
//!
//! [`run`] wraps every core call: it maps the error and turns a panic (a bug) into `RuntimeError`, never a crash.

use std::panic::{catch_unwind, AssertUnwindSafe};

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::error::Error;

/// `Base(Python parent) "doc";` then one `Class <- Error::Variant "doc";` row per variant of [`Error`].
macro_rules! exceptions {
    ($base:ident($root:ty) $base_doc:literal; $($name:ident <- $variant:ident $doc:literal;)*
     | also: $($also:ident <- $also_variant:ident;)*) => {
        pyo3::create_exception!(obdsmc, $base, $root, $base_doc);
        $(pyo3::create_exception!(obdsmc, $name, $base, $doc);)*

        /// Each variant raises its class with the variant's message (the match is exhaustive: a new variant
        /// needs a row in the table).
        impl From<Error> for PyErr {
            fn from(e: Error) -> PyErr {
                let msg = e.to_string();
                match e {
                    $(Error::$variant { .. } => $name::new_err(msg),)*
                    $(Error::$also_variant { .. } => $also::new_err(msg),)*
                }
            }
        }

        /// Adds every class to the module, and `ERRORS`: a tuple of `(name, parent name, doc)`, in table order.
        pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
            let py = m.py();
            let table = [
                (stringify!($base), py.get_type::<$base>(), py.get_type::<$root>(), $base_doc),
                $((stringify!($name), py.get_type::<$name>(), py.get_type::<$base>(), $doc),)*
            ];
            let mut rows = Vec::with_capacity(table.len());
            for (name, class, parent, doc) in table {
                m.add(name, class)?;
                rows.push((name, parent.name()?.to_string(), doc));
            }
            m.add("ERRORS", PyTuple::new(py, rows)?)
        }
    };
}

exceptions! {
    ObdsmcError(PyValueError) "Base class of every error obdsmc raises (a ValueError).";
    ShapeError <- Shape "An argument has the wrong shape, is empty, or does not match another.";
    NonFiniteError <- NonFinite "An argument holds NaN or infinity.";
    ParameterError <- Parameter "A scalar parameter is outside its domain.";
    PoleError <- Poles "Desired poles: wrong number, or a complex pole without its conjugate.";
    NotControllableError <- NotControllable "(A, B) is not controllable, or numerically too close to it.";
    NotObservableError <- NotObservable "(A, C) is not observable, or numerically too close to it.";
    WeightError <- Weight "A weight or covariance is not symmetric, not (semi)definite, or has a bad partition.";
    RiccatiError <- Riccati "The Riccati equation has no stabilising solution.";
    SurfaceError <- Surface "The sliding surface is unusable (G B = 0).";
    NumericalError <- Numerical "A numerical routine failed to converge or overflowed.";
    // Further variants raised as one of the classes above (no class of their own): none.
    | also:
}

/// Runs a core call, mapping its error and catching any panic.
pub(super) fn run<T>(f: impl FnOnce() -> crate::Result<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r.map_err(PyErr::from),
        Err(p) => {
            let what = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            Err(PyRuntimeError::new_err(format!(
                "obdsmc internal error (please report): {what}"
            )))
        }
    }
}
