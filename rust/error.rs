//! The core's one error type.
//!
//! Every fallible routine returns [`Result<T>`]. Each variant carries what a user needs to read: the argument
//! at fault, the defect, and the measured quantity where a numerical test failed. The Python bindings map each
//! variant to one exception class (all subclasses of `obdsmc.ObdsmcError`, itself a `ValueError`).

use std::fmt;

/// What went wrong, with the detail a user needs.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// An argument has the wrong shape, is empty, or does not match another argument.
    Shape { arg: String, detail: String },
    /// An argument holds NaN or ±inf.
    NonFinite {
        arg: String,
        row: usize,
        col: usize,
        value: f64,
    },
    /// A scalar parameter is out of its domain (for example a sampling period that is not positive).
    Parameter { arg: String, detail: String },
    /// A list of desired poles is wrong: its length, or a complex pole without its conjugate.
    Poles { arg: String, detail: String },
    /// The pair (A, B) is not controllable, or numerically too close to it for the computation to be trusted:
    /// the test, its measure and tolerance, and where the test names one, the unreachable mode with its left
    /// eigenvector.
    NotControllable { detail: String },
    /// The pair (A, C) is not observable, or numerically too close to it: the test, its measure and tolerance, and
    /// where the test names one, the unseen mode with its eigenvector.
    NotObservable { detail: String },
    /// A weighting matrix is unusable: not symmetric, not positive (semi)definite, or a partition is not positive.
    Weight { arg: String, detail: String },
    /// The discrete algebraic Riccati equation has no stabilising solution, or the solver could not find it.
    Riccati { detail: String },
    /// The sliding surface cannot be used: `G B = 0`, where the control law (3.3) divides by it.
    Surface { detail: String },
    /// A numerical routine failed to converge (for example the Schur iteration behind an eigenvalue solve).
    Numerical { detail: String },
}

impl Error {
    pub(crate) fn shape(arg: &str, detail: impl Into<String>) -> Self {
        Error::Shape {
            arg: arg.to_string(),
            detail: detail.into(),
        }
    }
    pub(crate) fn parameter(arg: &str, detail: impl Into<String>) -> Self {
        Error::Parameter {
            arg: arg.to_string(),
            detail: detail.into(),
        }
    }
    pub(crate) fn poles(arg: &str, detail: impl Into<String>) -> Self {
        Error::Poles {
            arg: arg.to_string(),
            detail: detail.into(),
        }
    }
    /// The same error with `ctx` in front of the argument's name (`grid["plant"][2] plant A: …`).
    pub(crate) fn within(self, ctx: &str) -> Self {
        let re = |arg: String| format!("{ctx} {arg}");
        match self {
            Error::Shape { arg, detail } => Error::Shape { arg: re(arg), detail },
            Error::NonFinite { arg, row, col, value } => Error::NonFinite {
                arg: re(arg),
                row,
                col,
                value,
            },
            Error::Parameter { arg, detail } => Error::Parameter { arg: re(arg), detail },
            other => other,
        }
    }
    /// [`Error::NotControllable`] (or, for the dual pair of an observer, [`Error::NotObservable`]) for a test
    /// whose measure failed its tolerance: `"{test} = {measure} fails the tolerance {tolerance}"`.
    pub(crate) fn failed_test(observer: bool, test: &str, measure: f64, tolerance: f64) -> Self {
        let detail = format!("{test} = {measure:.3e} fails the tolerance {tolerance:.3e}");
        if observer {
            Error::NotObservable { detail }
        } else {
            Error::NotControllable { detail }
        }
    }
    pub(crate) fn weight(arg: &str, detail: impl Into<String>) -> Self {
        Error::Weight {
            arg: arg.to_string(),
            detail: detail.into(),
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Shape { arg, detail } => write!(f, "{arg}: {detail}"),
            Error::NonFinite { arg, row, col, value } => {
                write!(f, "{arg}: entry ({row}, {col}) is {value}; all entries must be finite")
            }
            Error::Parameter { arg, detail } => write!(f, "{arg}: {detail}"),
            Error::Poles { arg, detail } => write!(f, "{arg}: {detail}"),
            Error::NotControllable { detail } => write!(f, "(A, B) is not controllable: {detail}"),
            Error::NotObservable { detail } => write!(f, "(A, C) is not observable: {detail}"),
            Error::Weight { arg, detail } => write!(f, "{arg}: {detail}"),
            Error::Riccati { detail } => write!(f, "Riccati equation: {detail}"),
            Error::Surface { detail } => write!(f, "sliding surface G: {detail}"),
            Error::Numerical { detail } => write!(f, "numerical failure: {detail}"),
        }
    }
}

impl std::error::Error for Error {}

/// The core's result type.
pub type Result<T> = std::result::Result<T, Error>;
