//! Chapter 5: the boundary-layer loop matrix of a [`Scenario`], its stability, ρ over a delay range, and the
//! seeded search for the surface of smallest ρ. The delay scans and the search release the GIL.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;

use super::convert::{out_cvec, out_mat, C128s1, F64s1, F64s2, Scenario};
use super::errors::{run, ParameterError};

/// The loop matrix and its layout `(plant, estimate, u_line, y_line, law)` as `(start, stop)` pairs.
#[pyfunction]
pub(super) fn loop_matrix<'py>(py: Python<'py>, scenario: Scenario) -> PyResult<(F64s2<'py>, Vec<(usize, usize)>)> {
    let (d, p, o) = (&scenario.design, &scenario.plant, &scenario.options);
    let lm = run(|| crate::analysis::loop_matrix::loop_matrix_law(d, p, &o.delays(), &o.law))?;
    let l = &lm.layout;
    let layout = vec![
        (l.plant.start, l.plant.end),
        (l.estimate.start, l.estimate.end),
        (l.u_line.start, l.u_line.end),
        (l.y_line.start, l.y_line.end),
        (l.law.start, l.law.end),
    ];
    Ok((out_mat(py, &lm.m), layout))
}

/// `(eigenvalues, ρ, (re, im) of the dominant one, its part's name, nominal distance)`.
type StabilityOut<'py> = (C128s1<'py>, f64, (f64, f64), &'static str, f64);

/// Eigenvalues (by decreasing modulus), ρ, the dominant eigenvalue, its part's name and nominal distance.
#[pyfunction]
pub(super) fn loop_stability<'py>(py: Python<'py>, scenario: Scenario) -> PyResult<StabilityOut<'py>> {
    let (d, p, o) = (&scenario.design, &scenario.plant, &scenario.options);
    let s = run(|| crate::analysis::stability::stability_law(d, p, &o.delays(), &o.law))?;
    Ok((
        out_cvec(py, &s.eigenvalues),
        s.rho,
        (s.dominant.re, s.dominant.im),
        s.dominant_part.name(),
        s.nominal_distance,
    ))
}

/// The delay `kind` names: "observer", "input" or "computation".
fn delay_kind(kind: &str) -> PyResult<crate::DelayKind> {
    Ok(match kind {
        "observer" => crate::DelayKind::Observer,
        "input" => crate::DelayKind::Input,
        "computation" => crate::DelayKind::Computation,
        other => {
            return Err(ParameterError::new_err(format!(
                "kind: must be 'observer', 'input' or 'computation', got {other:?}"
            )))
        }
    })
}

/// `(margin, first unstable delay, unbounded, crossings (k x 3: ω, θ, rising), J, checks (delay, unstable
/// roots, ρ or None))`.
type MarginOut<'py> = (
    Option<usize>,
    Option<usize>,
    bool,
    F64s2<'py>,
    usize,
    Vec<(usize, usize, Option<f64>)>,
);

/// The delay margin of the varied delay `kind` over 0..=max_delay from the frequency response of the delay-free
/// loop, confirmed by exact root counts (`analysis::margin`); the other delays are the scenario's. Releases the
/// GIL.
#[pyfunction]
pub(super) fn delay_margin_frequency<'py>(
    py: Python<'py>,
    scenario: Scenario,
    kind: &str,
    max_delay: usize,
) -> PyResult<MarginOut<'py>> {
    let kind = delay_kind(kind)?;
    if scenario.options.law != crate::Law::BoundaryLayer {
        return Err(ParameterError::new_err(format!(
            "law: the frequency-response margin models the boundary-layer law's static gain inside the layer; \
             law='{}' has a memory (its loop transfer has a pole at z = 1): use the exact scan (rho=True)",
            scenario.options.law.name()
        )));
    }
    let base = scenario.options.delays();
    let (d, p) = (&scenario.design, &scenario.plant);
    let r = py.detach(|| run(|| crate::analysis::margin::frequency_margin(d, p, kind, max_delay, &base)))?;
    let list = &r.crossings.list;
    let cross = Array2::from_shape_fn((list.len(), 3), |(i, j)| match j {
        0 => list[i].omega,
        1 => list[i].theta,
        _ => f64::from(u8::from(list[i].rising)),
    })
    .into_pyarray(py);
    let checks = r.checks.iter().map(|c| (c.delay, c.unstable_roots, c.rho)).collect();
    Ok((r.margin, r.first_unstable, r.unbounded, cross, r.crossings.cut, checks))
}

/// ρ of the loop for the varied delay 0..=max_delay (`kind` "observer", "input" or "computation"), the other
/// delays and the predictor held at the scenario's; with `start`, `stop`, only the delays `start..stop` of that scan (the whole scan is checked
/// against the limits first), so that Python can scan in pieces and see Ctrl-C between them.
#[pyfunction]
#[pyo3(signature = (scenario, kind, max_delay, start = None, stop = None))]
pub(super) fn delay_rhos<'py>(
    py: Python<'py>,
    scenario: Scenario,
    kind: &str,
    max_delay: usize,
    start: Option<usize>,
    stop: Option<usize>,
) -> PyResult<F64s1<'py>> {
    let o = &scenario.options;
    let kind = delay_kind(kind)?;
    let base = o.delays();
    let (d, p) = (&scenario.design, &scenario.plant);
    let range = start.unwrap_or(0)..stop.unwrap_or(max_delay.saturating_add(1));
    let law = &o.law;
    let r =
        py.detach(|| run(|| crate::analysis::stability::delay_rhos_law(d, p, kind, max_delay, &base, range, law)))?;
    Ok(PyArray1::from_vec(py, r))
}

/// The robust search of `analysis::robust` over the surfaces of `family` for the scenario's model, `H`, `φ`,
/// plant, delays and (optional) `xd` (its `G` and `K` are placeholders: each candidate sets them). Returns
/// `(params (M x p), rho (M), cost (M), best index, G of best)`.
#[pyfunction]
pub(super) fn robust_search<'py>(
    py: Python<'py>,
    scenario: Scenario,
    family: &str,
    bounds: Vec<(f64, f64)>,
    samples: usize,
    rounds: usize,
    search_seed: u64,
) -> PyResult<(F64s2<'py>, F64s1<'py>, F64s1<'py>, usize, F64s1<'py>)> {
    use crate::analysis::robust::{search, Family, Problem};
    let family = match family {
        "lqsmc" => Family::Lqsmc,
        "place_g" => Family::PlaceG,
        other => {
            return Err(ParameterError::new_err(format!(
                "family: must be 'lqsmc' or 'place_g', got {other:?}"
            )))
        }
    };
    let sc = &scenario;
    let xd = sc.xd.as_deref();
    let (all, best) = py.detach(|| {
        run(|| {
            // The one check of φ every entry point uses (positive, finite, with a finite reciprocal).
            for (i, &phi) in sc.design.phi.iter().enumerate() {
                crate::validate::boundary_layer(&crate::validate::channel("phi", i, sc.design.phi.len()), phi)?;
            }
            let prob = Problem {
                design: sc.design.clone(),
                plant: sc.plant.clone(),
                observer_delay: sc.options.observer_delay,
                input_delay: sc.options.input_delay,
                computation_delay: sc.options.computation_delay,
                predictor: sc.options.predictor,
                xd,
                bounds,
                family,
            };
            search(&prob, samples, rounds, search_seed)
        })
    })?;
    let dim = all.first().map(|c| c.params.len()).unwrap_or(0);
    let params = Array2::from_shape_fn((all.len(), dim), |(i, j)| all[i].params[j]).into_pyarray(py);
    let rho = PyArray1::from_vec(py, all.iter().map(|c| c.rho).collect());
    let cost = PyArray1::from_vec(py, all.iter().map(|c| c.cost).collect());
    let g = PyArray1::from_slice(py, &all[best].g);
    Ok((params, rho, cost, best, g))
}
