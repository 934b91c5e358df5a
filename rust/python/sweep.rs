//! Sweeps: a validated [`crate::Plan`] built once from a scenario and the grid, then asked for ranges of points
//! (which lets the Python side chunk the work for Ctrl-C, progress and executors without changing a bit).

use nalgebra::DMatrix;
use numpy::{
    PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3, PyReadonlyArrayDyn, PyReadwriteArray1, PyReadwriteArray2,
};
use pyo3::prelude::*;

use super::convert::Scenario;
use super::errors::{run, ParameterError, ShapeError};
use super::pool::fresh_pool;

/// The environment variable that caps the sweep kernel's vector path (for benchmarks and for checking one path on
/// a CPU that has a wider one): `auto` (the default: the widest the CPU has), `avx2` (AVX2 even where AVX-512
/// exists) or `baseline` (one lane at a time). Every path gives the same bits; only the speed changes.
const SIMD_VAR: &str = "OBDSMC_SIMD";

/// The kernel path [`SIMD_VAR`] asks for.
fn simd_cap() -> PyResult<crate::Isa> {
    match std::env::var(SIMD_VAR) {
        Err(std::env::VarError::NotPresent) => Ok(crate::Isa::Auto),
        Ok(v) => match v.trim().to_ascii_lowercase().as_str() {
            "" | "auto" => Ok(crate::Isa::Auto),
            "avx2" => Ok(crate::Isa::Avx2),
            "baseline" => Ok(crate::Isa::Baseline),
            _ => Err(ParameterError::new_err(format!(
                "{SIMD_VAR}: must be auto, avx2 or baseline, got {v:?}"
            ))),
        },
        Err(e) => Err(ParameterError::new_err(format!("{SIMD_VAR}: {e}"))),
    }
}

/// One grid axis from Python: `(key, values)`.
fn axis_values(key: &str, v: &Bound<'_, PyAny>) -> PyResult<crate::Values> {
    let f1 = |v: &Bound<'_, PyAny>| -> PyResult<Vec<f64>> {
        Ok(v.extract::<PyReadonlyArray1<'_, f64>>()?
            .as_array()
            .iter()
            .cloned()
            .collect())
    };
    let u1 = |v: &Bound<'_, PyAny>| -> PyResult<Vec<usize>> {
        Ok(v.extract::<PyReadonlyArray1<'_, u64>>()?
            .as_array()
            .iter()
            .map(|&d| d as usize)
            .collect())
    };
    Ok(match key {
        "G" => match v.extract::<PyReadonlyArray3<'_, f64>>() {
            // (M, m, n): surfaces of several inputs
            Ok(g) => {
                let view = g.as_array();
                let (_, m, n) = view.dim();
                crate::Values::G {
                    m,
                    n,
                    rows: view.iter().cloned().collect(),
                }
            }
            Err(_) => {
                let g = v.extract::<PyReadonlyArray2<'_, f64>>()?;
                let view = g.as_array();
                crate::Values::G {
                    m: 1,
                    n: view.ncols(),
                    rows: view.iter().cloned().collect(),
                }
            }
        },
        "K" | "phi" => match v.extract::<PyReadonlyArray2<'_, f64>>() {
            // (M, m): one value per input and point
            Ok(a) => {
                let view = a.as_array();
                let (m, rows) = (view.ncols(), view.iter().cloned().collect());
                if key == "K" {
                    crate::Values::KPerInput { m, rows }
                } else {
                    crate::Values::PhiPerInput { m, rows }
                }
            }
            Err(_) if key == "K" => crate::Values::K(f1(v)?),
            Err(_) => crate::Values::Phi(f1(v)?),
        },
        "observer_delay" => crate::Values::ObserverDelay(u1(v)?),
        "input_delay" => crate::Values::InputDelay(u1(v)?),
        "computation_delay" => crate::Values::ComputationDelay(u1(v)?),
        "input_gain" => crate::Values::InputGain(f1(v)?),
        "disturbance" => crate::Values::Disturbance(f1(v)?),
        "noise" => crate::Values::Noise(f1(v)?),
        "seed" => crate::Values::Seed(v.extract::<PyReadonlyArray1<'_, u64>>()?.as_array().to_vec()),
        "plant" => {
            // (A (M, np, np), B (M, np) or (M, np, m), C (M, np) or (M, p, np))
            let (a, b, c) = v.extract::<(
                PyReadonlyArray3<'_, f64>,
                PyReadonlyArrayDyn<'_, f64>,
                PyReadonlyArrayDyn<'_, f64>,
            )>()?;
            let (a, b, c) = (a.as_array(), b.as_array(), c.as_array());
            let (count, np, _) = a.dim();
            let (bs, cs) = (b.shape().to_vec(), c.shape().to_vec());
            if bs.first() != Some(&count) || cs.first() != Some(&count) || bs.len() > 3 || cs.len() > 3 {
                return Err(ShapeError::new_err(format!(
                    "grid['plant']: A, B and C must hold one matrix per plant (A {:?}, B {bs:?}, C {cs:?})",
                    a.shape()
                )));
            }
            let (bw, bm) = (bs.get(1).copied().unwrap_or(0), bs.get(2).copied().unwrap_or(1));
            let (cp, cw) = if cs.len() == 3 {
                (cs[1], cs[2])
            } else {
                (1, cs.get(1).copied().unwrap_or(0))
            };
            let (bf, cf): (Vec<f64>, Vec<f64>) = (b.iter().cloned().collect(), c.iter().cloned().collect());
            crate::Values::Plant(
                (0..count)
                    .map(|i| crate::Plant {
                        a: DMatrix::from_fn(np, np, |j, k| a[[i, j, k]]),
                        b: DMatrix::from_row_slice(bw, bm, &bf[i * bw * bm..(i + 1) * bw * bm]),
                        c: DMatrix::from_row_slice(cp, cw, &cf[i * cp * cw..(i + 1) * cp * cw]),
                    })
                    .collect(),
            )
        }
        "law" => crate::Values::Law(
            v.try_iter()?
                .map(|d| super::convert::law_of(&d?))
                .collect::<PyResult<Vec<_>>>()?,
        ),
        other => return Err(ParameterError::new_err(format!("grid: unknown key {other:?}"))),
    })
}

/// A validated sweep (see `rust/sim/sweep.rs`); `run` simulates a range of its points with the GIL released.
#[pyclass(module = "obdsmc._core", frozen)]
pub(super) struct SweepPlan {
    plan: crate::Plan,
    pool: rayon::ThreadPool,
}

#[pymethods]
impl SweepPlan {
    /// The plan of `scenario` (`xd` required) over `groups` (lists of zipped `(key, values)` axes), computing
    /// `metrics`, on `threads` threads (one per CPU for `None`); `width` (one per input), `tail` and `cutoff` are
    /// the parameters of the reaching metrics (`None`: their defaults, see `crate::ReachingOptions`). Prepares the
    /// plan with the GIL released.
    #[new]
    #[pyo3(signature = (scenario, metrics, groups, threads, *, width=None, tail=None, cutoff=None))]
    #[allow(clippy::too_many_arguments)]
    fn new<'py>(
        py: Python<'py>,
        scenario: Scenario,
        metrics: Vec<String>,
        groups: Vec<Vec<(String, Bound<'py, PyAny>)>>,
        threads: Option<usize>,
        width: Option<Vec<f64>>,
        tail: Option<f64>,
        cutoff: Option<f64>,
    ) -> PyResult<Self> {
        let groups = groups
            .iter()
            .map(|g| g.iter().map(|(k, v)| axis_values(k, v)).collect::<PyResult<Vec<_>>>())
            .collect::<PyResult<Vec<_>>>()?;
        let reaching = crate::ReachingOptions { width, tail, cutoff };
        let set = run(|| crate::MetricSet::from_names(&metrics))?.with_reaching(reaching);
        let pool = fresh_pool(threads)?;
        let plan = py.detach(|| pool.install(|| run(|| crate::Plan::new(&scenario.0, groups, set))))?;
        Ok(SweepPlan { plan, pool })
    }

    /// Number of points.
    fn __len__(&self) -> usize {
        self.plan.len()
    }

    /// The group lengths.
    #[getter]
    fn shape(&self) -> Vec<usize> {
        self.plan.shape().to_vec()
    }

    /// The metric names (`ise`, or `ise[1]` for one channel), in the column order of `run`'s output.
    #[getter]
    fn metrics(&self) -> Vec<String> {
        self.plan.metrics().list().iter().map(|c| c.name()).collect()
    }

    /// The unusable surfaces as `(row of the G axis, reason)`.
    #[getter]
    fn failures(&self) -> Vec<(usize, String)> {
        self.plan.failures()
    }

    /// Simulates points `start .. start + len(div)` into `out` (`len(div) x len(metrics)`) and `div`
    /// (`diverged_at`, -1 if not diverged, -2 if the surface is unusable). Releases the GIL.
    #[pyo3(signature = (start, out, div, baseline=false))]
    fn run<'py>(
        &self,
        py: Python<'py>,
        start: usize,
        mut out: PyReadwriteArray2<'py, f64>,
        mut div: PyReadwriteArray1<'py, i64>,
        baseline: bool,
    ) -> PyResult<()> {
        let out = out
            .as_slice_mut()
            .map_err(|_| ShapeError::new_err("out: must be a C-contiguous float64 array"))?;
        let div = div
            .as_slice_mut()
            .map_err(|_| ShapeError::new_err("div: must be a C-contiguous int64 array"))?;
        let isa = if baseline { crate::Isa::Baseline } else { simd_cap()? };
        let (plan, pool) = (&self.plan, &self.pool);
        py.detach(|| pool.install(|| run(|| plan.run(start, out, div, isa))))
    }
}
