//! Conversions across the boundary: NumPy arrays to nalgebra and back, and [`Scenario`], one run described by
//! one Python `dict` (its keys and types: `Scenario` in `python/obdsmc/_core.pyi`).
//!
//! The scenario's conversion checks only what Python types can get wrong: unknown keys (`ParameterError`, so that
//! a typo is not ignored), missing required keys (`ParameterError`), the rank (`ShapeError`) and the type or dtype
//! (`TypeError`) of each value, naming the key. The values themselves (shapes against each other, finiteness,
//! domains, delay limits) are checked by the core, which names the argument.

use nalgebra::{DMatrix, DVector};
use numpy::ndarray::{Array2, Dimension};
use numpy::{
    Complex64, IntoPyArray, PyArray1, PyArray2, PyArrayDescrMethods, PyReadonlyArray, PyReadonlyArray1,
    PyReadonlyArray2, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyOverflowError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};

use super::errors::{ParameterError, ShapeError};

/// A float64 array returned to Python.
pub(super) type F64s1<'py> = Bound<'py, PyArray1<f64>>;
/// A float64 matrix returned to Python.
pub(super) type F64s2<'py> = Bound<'py, PyArray2<f64>>;
/// A complex128 array returned to Python.
pub(super) type C128s1<'py> = Bound<'py, PyArray1<Complex64>>;

pub(super) fn mat(a: &PyReadonlyArray2<'_, f64>) -> DMatrix<f64> {
    let v = a.as_array();
    DMatrix::from_fn(v.nrows(), v.ncols(), |i, j| v[[i, j]])
}

pub(super) fn vec1(a: &PyReadonlyArray1<'_, f64>) -> DVector<f64> {
    let v = a.as_array();
    DVector::from_iterator(v.len(), v.iter().cloned())
}

pub(super) fn cvec(a: &PyReadonlyArray1<'_, Complex64>) -> Vec<Complex64> {
    a.as_array().iter().cloned().collect()
}

pub(super) fn out_mat<'py>(py: Python<'py>, m: &DMatrix<f64>) -> F64s2<'py> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

pub(super) fn out_vec<'py>(py: Python<'py>, v: &DVector<f64>) -> F64s1<'py> {
    PyArray1::from_slice(py, v.as_slice())
}

pub(super) fn out_cvec<'py>(py: Python<'py>, v: &[Complex64]) -> C128s1<'py> {
    PyArray1::from_slice(py, v)
}

/// The keys a scenario may hold, in the contract's order.
const KEYS: [&str; 33] = [
    "A",
    "B",
    "C",
    "H",
    "G",
    "K",
    "phi",
    "plant_A",
    "plant_B",
    "plant_C",
    "xd",
    "ts",
    "x0",
    "xh0",
    "observer_delay",
    "input_delay",
    "computation_delay",
    "predictor",
    "u_max",
    "divergence_bound",
    "disturbance",
    "disturbance_std",
    "noise",
    "noise_std",
    "seed",
    "law",
    "q_ts",
    "epsilon_ts",
    "d_lower",
    "d_upper",
    "reaching_steps",
    "k1_ts",
    "k2_ts2",
];

/// One run, converted from its Python dict into the core's [`crate::Scenario`]. A missing key, or a value of
/// `None`, takes the default: the true plant is the design model, the initial states are zero, the loop options
/// are [`crate::Options::default`], no exogenous signal, seed 0, `ts = 1`. Values are checked by the core when it
/// prepares the run; only a desired-state array of the wrong width is refused here (its buffer is never read as
/// rows of another length).
pub(super) struct Scenario(pub crate::Scenario);

impl std::ops::Deref for Scenario {
    type Target = crate::Scenario;
    fn deref(&self) -> &crate::Scenario {
        &self.0
    }
}

fn name(key: &str) -> String {
    format!("scenario['{key}']")
}

fn missing(key: &str) -> PyErr {
    ParameterError::new_err(format!("scenario: missing key '{key}'"))
}

/// The value of a required key.
fn req<T>(v: Option<T>, key: &str) -> PyResult<T> {
    v.ok_or_else(|| missing(key))
}

fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".to_string())
}

/// A law from a dict of the scenario's law keys (`law`, `q_ts`, `epsilon_ts`, `d_lower`, `d_upper`,
/// `reaching_steps`, `k1_ts`, `k2_ts2`), its per-input values as arrays: a value of a sweep's `"law"` axis.
pub(super) fn law_of(v: &Bound<'_, PyAny>) -> PyResult<crate::Law> {
    let dict = v
        .cast::<PyDict>()
        .map_err(|_| PyTypeError::new_err(format!("grid['law']: each law must be a dict, got {}", type_name(v))))?;
    Keys(dict).law(1)
}

/// The scenario dict, read key by key.
struct Keys<'a, 'py>(&'a Bound<'py, PyDict>);

impl<'py> Keys<'_, 'py> {
    /// The value of `key`, or `None` if it is missing or `None`.
    fn get(&self, key: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
        Ok(self.0.get_item(key)?.filter(|v| !v.is_none()))
    }

    /// A float64 array of rank `D`.
    fn array<D: Dimension>(&self, key: &str) -> PyResult<Option<PyReadonlyArray<'py, f64, D>>> {
        let Some(v) = self.get(key)? else {
            return Ok(None);
        };
        let err = match v.extract::<PyReadonlyArray<'py, f64, D>>() {
            Ok(a) => return Ok(Some(a)),
            Err(e) => e,
        };
        let rank = D::NDIM.unwrap_or(0);
        Err(match v.cast::<PyUntypedArray>() {
            Ok(a) if a.ndim() != rank => {
                let dims: Vec<String> = a.shape().iter().map(|d| d.to_string()).collect();
                let shape = if dims.len() == 1 {
                    format!("({},)", dims[0])
                } else {
                    format!("({})", dims.join(", "))
                };
                ShapeError::new_err(format!("{}: must be a {rank}-D array, got shape {shape}", name(key)))
            }
            Ok(a) if !a.dtype().is_equiv_to(&numpy::dtype::<f64>(v.py())) => PyTypeError::new_err(format!(
                "{}: must be a float64 array, got dtype {}",
                name(key),
                a.dtype()
            )),
            Ok(_) => err, // the right array, but borrowed mutably elsewhere
            Err(_) => PyTypeError::new_err(format!(
                "{}: must be a float64 NumPy array, got {}",
                name(key),
                type_name(&v)
            )),
        })
    }

    fn vector(&self, key: &str) -> PyResult<Option<DVector<f64>>> {
        Ok(self.array(key)?.map(|a| vec1(&a)))
    }

    fn matrix(&self, key: &str) -> PyResult<Option<DMatrix<f64>>> {
        Ok(self.array(key)?.map(|a| mat(&a)))
    }

    fn float(&self, key: &str) -> PyResult<Option<f64>> {
        let Some(v) = self.get(key)? else {
            return Ok(None);
        };
        match v.extract::<f64>() {
            Ok(x) if !v.is_instance_of::<PyBool>() => Ok(Some(x)),
            _ => Err(PyTypeError::new_err(format!(
                "{}: must be a float, got {}",
                name(key),
                type_name(&v)
            ))),
        }
    }

    fn uint(&self, key: &str) -> PyResult<Option<u64>> {
        let Some(v) = self.get(key)? else {
            return Ok(None);
        };
        if v.is_instance_of::<PyBool>() {
            return Err(PyTypeError::new_err(format!(
                "{}: must be an integer, got bool",
                name(key)
            )));
        }
        match v.extract::<u64>() {
            Ok(x) => Ok(Some(x)),
            Err(e) if e.is_instance_of::<PyOverflowError>(v.py()) => Err(ParameterError::new_err(format!(
                "{}: must be a non-negative integer below 2**64, got {}",
                name(key),
                v.repr()?
            ))),
            Err(_) => Err(PyTypeError::new_err(format!(
                "{}: must be an integer, got {}",
                name(key),
                type_name(&v)
            ))),
        }
    }

    fn flag(&self, key: &str) -> PyResult<Option<bool>> {
        let Some(v) = self.get(key)? else {
            return Ok(None);
        };
        if !v.is_instance_of::<PyBool>() {
            return Err(PyTypeError::new_err(format!(
                "{}: must be a bool, got {}",
                name(key),
                type_name(&v)
            )));
        }
        Ok(Some(v.extract::<bool>()?))
    }

    /// The rank of the array at `key` (0 when it is not an array).
    fn ndim(&self, key: &str) -> PyResult<usize> {
        Ok(match self.get(key)? {
            Some(v) => v.cast::<PyUntypedArray>().map(|a| a.ndim()).unwrap_or(0),
            None => 0,
        })
    }

    /// A matrix given as a 2-D array, or a 1-D array meaning one input or output: a column (`n x 1`, for `B`,
    /// `H`) with `column`, else a row (`1 x n`, for `C`, `G`).
    fn io_matrix(&self, key: &str, column: bool) -> PyResult<Option<DMatrix<f64>>> {
        if self.ndim(key)? == 1 {
            return Ok(self.vector(key)?.map(|v| {
                if column {
                    DMatrix::from_column_slice(v.len(), 1, v.as_slice())
                } else {
                    DMatrix::from_row_slice(1, v.len(), v.as_slice())
                }
            }));
        }
        self.matrix(key)
    }

    /// A per-input parameter: a float (the same for every one of the `m` inputs) or a 1-D array.
    fn per_input(&self, key: &str, m: usize) -> PyResult<Option<Vec<f64>>> {
        if self.ndim(key)? >= 1 {
            return Ok(self.array::<numpy::Ix1>(key)?.map(|a| a.as_array().to_vec()));
        }
        Ok(self.float(key)?.map(|x| vec![x; m]))
    }

    fn delay(&self, key: &str, default: usize) -> PyResult<usize> {
        // usize is 64 bits wide on every platform the wheels are built for; the core bounds delays far lower.
        Ok(self
            .uint(key)?
            .map_or(default, |d| usize::try_from(d).unwrap_or(usize::MAX)))
    }

    /// The switching law: `"boundary_layer"` (or `None`, the default), `"gao"` with its per-input `q_ts`
    /// (`q_i T`) and `epsilon_ts` (`ε_i T`), `"su"`, `"bartoszewicz"` with its per-input `d_lower`, `d_upper`
    /// and `reaching_steps` (`k*`), `"implicit"`, or `"super_twisting"` with its per-input `k1_ts` (`k_{1,i} T`)
    /// and `k2_ts2` (`k_{2,i} T²`); a law's parameters are refused with another law.
    fn law(&self, m: usize) -> PyResult<crate::Law> {
        let law =
            match self.get("law")? {
                None => None,
                Some(v) => Some(v.extract::<String>().map_err(|_| {
                    PyTypeError::new_err(format!("{}: must be a str, got {}", name("law"), type_name(&v)))
                })?),
            };
        let (q, e) = (self.per_input("q_ts", m)?, self.per_input("epsilon_ts", m)?);
        let (dl, du) = (self.per_input("d_lower", m)?, self.per_input("d_upper", m)?);
        let steps = self.uint("reaching_steps")?;
        let (k1, k2) = (self.per_input("k1_ts", m)?, self.per_input("k2_ts2", m)?);
        let law_name = law.as_deref().unwrap_or("boundary_layer");
        if ![
            "boundary_layer",
            "gao",
            "su",
            "bartoszewicz",
            "implicit",
            "super_twisting",
        ]
        .contains(&law_name)
        {
            return Err(ParameterError::new_err(format!(
                "law: must be 'boundary_layer', 'gao', 'su', 'bartoszewicz', 'implicit' or 'super_twisting', got \
                 {law_name:?}"
            )));
        }
        let owners = [
            ("q_ts", q.is_some(), "gao"),
            ("epsilon_ts", e.is_some(), "gao"),
            ("d_lower", dl.is_some(), "bartoszewicz"),
            ("d_upper", du.is_some(), "bartoszewicz"),
            ("reaching_steps", steps.is_some(), "bartoszewicz"),
            ("k1_ts", k1.is_some(), "super_twisting"),
            ("k2_ts2", k2.is_some(), "super_twisting"),
        ];
        if let Some((key, _, owner)) = owners.iter().find(|(_, given, owner)| *given && *owner != law_name) {
            return Err(ParameterError::new_err(format!(
                "scenario: '{key}' belongs to the law '{owner}', not to the law '{law_name}'"
            )));
        }
        match law_name {
            "boundary_layer" => Ok(crate::Law::BoundaryLayer),
            "gao" => Ok(crate::Law::Reaching {
                qt: req(q, "q_ts")?,
                et: req(e, "epsilon_ts")?,
            }),
            "su" => Ok(crate::Law::DisturbanceEstimate),
            "bartoszewicz" => Ok(crate::Law::Bartoszewicz {
                lower: req(dl, "d_lower")?,
                upper: req(du, "d_upper")?,
                steps: usize::try_from(req(steps, "reaching_steps")?).unwrap_or(usize::MAX),
            }),
            "super_twisting" => Ok(crate::Law::SuperTwisting {
                k1t: req(k1, "k1_ts")?,
                k2t2: req(k2, "k2_ts2")?,
            }),
            _ => Ok(crate::Law::Implicit),
        }
    }

    /// Given samples (`key`) or a white-noise level (`std_key`), which exclude each other.
    fn exogenous(&self, key: &str, std_key: &str) -> PyResult<crate::Exogenous> {
        // One channel: a 1-D array; several: (N, channels), row-major.
        let samples: Option<Vec<f64>> = if self.ndim(key)? == 2 {
            self.array::<numpy::Ix2>(key)?
                .map(|a| a.as_array().iter().cloned().collect())
        } else {
            self.array::<numpy::Ix1>(key)?.map(|a| a.as_array().to_vec())
        };
        Ok(match (samples, self.float(std_key)?) {
            (Some(_), Some(_)) => {
                return Err(ParameterError::new_err(format!(
                    "scenario: '{key}' (samples) and '{std_key}' (white noise) exclude each other"
                )))
            }
            (Some(a), None) => crate::Exogenous::Samples(a),
            (None, Some(std)) => crate::Exogenous::White(std),
            (None, None) => crate::Exogenous::None,
        })
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for Scenario {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let dict = obj
            .cast::<PyDict>()
            .map_err(|_| PyTypeError::new_err(format!("scenario: must be a dict, got {}", type_name(&obj))))?;
        for key in dict.keys() {
            // `String`, not `&str`: borrowing a str's UTF-8 needs PyUnicode_AsUTF8AndSize, outside the limited
            // API (abi3) before Python 3.10.
            let known = key.extract::<String>().is_ok_and(|k| KEYS.contains(&k.as_str()));
            if !known {
                return Err(ParameterError::new_err(format!(
                    "scenario: unknown key {}",
                    key.repr()?
                )));
            }
        }
        let d = Keys(&dict);
        let b = req(d.io_matrix("B", true)?, "B")?;
        let m = b.ncols();
        let design = crate::Design {
            a: req(d.matrix("A")?, "A")?,
            b,
            c: req(d.io_matrix("C", false)?, "C")?,
            h: req(d.io_matrix("H", true)?, "H")?,
            g: req(d.io_matrix("G", false)?, "G")?,
            k: req(d.per_input("K", m)?, "K")?,
            phi: req(d.per_input("phi", m)?, "phi")?,
        };
        let plant = crate::Plant {
            a: d.matrix("plant_A")?.unwrap_or_else(|| design.a.clone()),
            b: d.io_matrix("plant_B", true)?.unwrap_or_else(|| design.b.clone()),
            c: d.io_matrix("plant_C", false)?.unwrap_or_else(|| design.c.clone()),
        };
        let n = design.a.nrows();
        let xd = match d.array::<numpy::Ix2>("xd")? {
            None => None,
            Some(x) => {
                let v = x.as_array();
                if v.ncols() != n {
                    return Err(ShapeError::new_err(format!(
                        "xd: must have one column per state of the design model ({n}), got shape ({}, {})",
                        v.nrows(),
                        v.ncols()
                    )));
                }
                Some(v.iter().cloned().collect()) // row-major (C order iteration)
            }
        };
        let default = crate::Options::default();
        let options = crate::Options {
            observer_delay: d.delay("observer_delay", default.observer_delay)?,
            input_delay: d.delay("input_delay", default.input_delay)?,
            computation_delay: d.delay("computation_delay", default.computation_delay)?,
            predictor: d.flag("predictor")?.unwrap_or(default.predictor),
            u_max: d.per_input("u_max", m)?,
            divergence_bound: d.float("divergence_bound")?.unwrap_or(default.divergence_bound),
            law: d.law(m)?,
        };
        Ok(Scenario(crate::Scenario {
            design,
            plant,
            options,
            ts: d.float("ts")?.unwrap_or(1.0),
            xd,
            x0: d.vector("x0")?.map(|v| v.as_slice().to_vec()),
            xh0: d.vector("xh0")?.map(|v| v.as_slice().to_vec()),
            disturbance: d.exogenous("disturbance", "disturbance_std")?,
            noise: d.exogenous("noise", "noise_std")?,
            seed: d.uint("seed")?.unwrap_or(0),
        }))
    }
}
