//! Robust surface design: search the design parameters for the smallest spectral radius of the delayed loop.
//!
//! The objective is `ρ(M)` of [`crate::analysis::loop_matrix`] — exact local stability of the loop with its
//! delays and true plant — which Theorem 1 and Conditions 1–2 do not see. Many designs can share the same
//! `ρ` (for instance when a slow observer pole dominates, which no surface moves), so candidates within
//! [`RHO_TIE`] of the best are ranked by a tracking cost: the ISE of the output error of a simulated step
//! response of the delayed loop.
//!
//! The search is a seeded cross-entropy method on a box: a first round of uniform samples, then rounds drawn
//! from a Gaussian (per coordinate, clipped to the box) fitted to the best tenth of everything seen so far.
//! The parameters are, for `lqsmc`, `log₁₀` of the diagonal of `Q` and `γ = 1 - K/φ`; for `place_g`, the
//! `n-m` real eigenvalues of the sliding motion and `γ`. With one input the surfaces come from the model's
//! controller-canonical form (the appendix routines' bits); with `m > 1` inputs from its orthogonal regular form
//! ([`crate::design::surface`]), one `γ` for every channel (`K_i = φ_i (1 - γ)`).

use nalgebra::{Complex, DMatrix, DVector};

use crate::analysis::loop_matrix::{loop_matrix_for, MAX_LOOP_DELAY};
use crate::design::canonical::CanonicalForm;
use crate::design::regular::RegularForm;
use crate::design::{riccati, surface};
use crate::eig;
use crate::error::{Error, Result};
use crate::rng::Gaussian;
use crate::sim::step::Loop;
use crate::system::Delays;
use crate::system::{Design, Options, Plant};

/// The most candidates one search evaluates (`samples × rounds`).
pub const MAX_CANDIDATES: usize = 1_000_000;

/// Candidates whose `ρ` is within this of the smallest are ranked by tracking cost.
pub const RHO_TIE: f64 = 1e-4;

/// Which surface family is searched.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Family {
    /// `lqsmc` with a diagonal `Q`: parameters `log₁₀ Q_ii` and `γ`.
    Lqsmc,
    /// `place_g` with real poles: parameters the `n-m` poles and `γ`.
    PlaceG,
}

/// The search problem.
#[derive(Clone, Debug)]
pub struct Problem<'a> {
    /// The design model, its observer gain and the boundary layer `φ` (`K = φ(1 - γ)`).
    pub design: Design,
    /// The true plant.
    pub plant: Plant,
    /// Late observer data (samples).
    pub observer_delay: usize,
    /// Unseen plant-input delay.
    pub input_delay: usize,
    /// Seen plant-input (computational) delay.
    pub computation_delay: usize,
    /// Whether the law sees the predicting observer's estimate.
    pub predictor: bool,
    /// Desired states for the tracking cost (`N + 1` rows of `n`, row-major), if any.
    pub xd: Option<&'a [f64]>,
    /// Box for each parameter: `(lo, hi)`; the last one is `γ`.
    pub bounds: Vec<(f64, f64)>,
    /// Family.
    pub family: Family,
}

/// One evaluated candidate.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// Its parameters.
    pub params: Vec<f64>,
    /// `ρ(M)`, infinite when the design failed.
    pub rho: f64,
    /// Tracking cost (ISE), infinite when unavailable or diverged.
    pub cost: f64,
    /// The surface `G`, empty when the design failed.
    pub g: Vec<f64>,
}

impl Problem<'_> {
    /// The loop's delays.
    pub fn delays(&self) -> Delays {
        Delays {
            observer: self.observer_delay,
            input: self.input_delay,
            computation: self.computation_delay,
            predictor: self.predictor,
        }
    }
}

/// The stream of the search's generator (the loop's signals use 1 and 2).
const SEARCH_STREAM: u64 = 7;

/// The coordinates the candidates are designed in, computed once per search: the controller-canonical form for
/// one input (the same arithmetic, and bits, as `lqsmc` / `place_g` on the model), the orthogonal regular form
/// for several.
pub enum Form {
    Canonical(CanonicalForm),
    Regular(RegularForm),
}

impl Form {
    /// The form of the problem's design model.
    ///
    /// # Errors
    /// Those of [`CanonicalForm::new`] or [`RegularForm::new`] (an uncontrollable pair).
    pub fn of(p: &Problem<'_>) -> Result<Form> {
        let (a, b) = (&p.design.a, &p.design.b);
        Ok(if b.ncols() == 1 {
            Form::Canonical(CanonicalForm::new(a, &DVector::from_column_slice(b.as_slice()))?)
        } else {
            Form::Regular(RegularForm::new(a, b)?)
        })
    }
}

/// The candidate's surface (`m x n`).
fn surface_of(p: &Problem<'_>, form: &Form, theta: &[f64]) -> Result<DMatrix<f64>> {
    let (n, m) = (p.design.a.nrows(), p.design.b.ncols());
    let g = match (p.family, form) {
        (Family::Lqsmc, _) => {
            let q = DMatrix::from_diagonal(&DVector::from_iterator(n, theta[..n].iter().map(|l| 10f64.powf(*l))));
            let q = riccati::weight("Q", &q, n, "the order of A", riccati::Definiteness::Semidefinite)?;
            match form {
                Form::Canonical(cf) => crate::system::row(&surface::lqsmc_canonical(cf, &q)?),
                Form::Regular(rf) => surface::lqsmc_on(rf, &q)?.g,
            }
        }
        (Family::PlaceG, _) => {
            let poles: Vec<Complex<f64>> = theta[..n - m].iter().map(|r| Complex::new(*r, 0.0)).collect();
            match form {
                Form::Canonical(cf) => crate::system::row(&surface::place_g_canonical(
                    cf,
                    &crate::poly::from_roots("poles", &poles)?,
                )?),
                Form::Regular(rf) => surface::place_g_on(rf, &poles)?.g,
            }
        }
    };
    crate::validate::finite_output("the surface G", g.iter())?;
    Ok(g)
}

/// ISE of `y - C x_d` over a simulated run, or infinity if it diverges.
fn tracking_cost(d: &Design, p: &Plant, dl: &Delays, xd: &[f64]) -> f64 {
    let n = d.a.nrows();
    let Ok(lp) = Loop::new(
        d,
        p,
        Options {
            observer_delay: dl.observer,
            input_delay: dl.input,
            computation_delay: dl.computation,
            predictor: dl.predictor,
            ..Options::default()
        },
    ) else {
        return f64::INFINITY;
    };
    let Ok(mut st) = lp.state(&DVector::zeros(p.a.nrows()), &DVector::zeros(n)) else {
        return f64::INFINITY;
    };
    let steps = xd.len() / n - 1;
    let (w, v) = (vec![0.0; d.inputs()], vec![0.0; d.outputs()]);
    let mut ise = 0.0;
    for k in 0..steps {
        let xk = &xd[k * n..(k + 1) * n];
        let smp = lp.step(&mut st, xk, &xd[(k + 1) * n..(k + 2) * n], &w, &v);
        if !smp.ok {
            return f64::INFINITY;
        }
        for (l, yl) in smp.y.iter().enumerate() {
            let yd: f64 = d.c.row(l).iter().zip(xk).map(|(c, x)| c * x).sum();
            ise += (yl - yd).powi(2);
        }
    }
    ise
}

/// Evaluates one parameter vector.
pub fn evaluate(p: &Problem<'_>, form: &Form, theta: &[f64]) -> Candidate {
    let gamma = theta[theta.len() - 1];
    let fail = Candidate {
        params: theta.to_vec(),
        rho: f64::INFINITY,
        cost: f64::INFINITY,
        g: Vec::new(),
    };
    let Ok(g) = surface_of(p, form, theta) else {
        return fail;
    };
    let d = Design {
        k: p.design.phi.iter().map(|phi| phi * (1.0 - gamma)).collect(),
        g,
        ..p.design.clone()
    };
    let dl = p.delays();
    let rho = match loop_matrix_for(&d, &p.plant, &dl).and_then(|lm| eig::spectral_radius(&lm.m)) {
        Ok(r) if r.is_finite() => r,
        _ => return fail,
    };
    let cost = match p.xd {
        Some(xd) => tracking_cost(&d, &p.plant, &dl, xd),
        None => f64::INFINITY,
    };
    // Row-major (`m x n`).
    let g = (0..d.g.nrows())
        .flat_map(|i| d.g.row(i).iter().copied().collect::<Vec<_>>())
        .collect();
    Candidate {
        params: theta.to_vec(),
        rho,
        cost,
        g,
    }
}

/// A total order for ranking: the candidates within [`RHO_TIE`] of the smallest `ρ` come first, by tracking
/// cost then `ρ`; the rest follow by `ρ` then cost.
fn rank_key(c: &Candidate, rho_min: f64) -> (u8, f64, f64) {
    if c.rho <= rho_min + RHO_TIE {
        (0, c.cost, c.rho)
    } else {
        (1, c.rho, c.cost)
    }
}

fn ranked(all: &[Candidate]) -> Vec<usize> {
    let rho_min = all.iter().map(|c| c.rho).fold(f64::INFINITY, f64::min);
    let mut idx: Vec<usize> = (0..all.len()).collect();
    idx.sort_by(|&i, &j| {
        let (a, b) = (rank_key(&all[i], rho_min), rank_key(&all[j], rho_min));
        a.0.cmp(&b.0)
            .then(a.1.total_cmp(&b.1))
            .then(a.2.total_cmp(&b.2))
            .then(i.cmp(&j))
    });
    idx
}

/// Runs the search: `samples` candidates per round, `rounds` rounds. Returns every candidate evaluated and
/// the index of the best.
///
/// # Errors
/// Bad bounds, sizes, or `xd`; the search itself never fails (failed designs count as `ρ = ∞`).
pub fn search(p: &Problem<'_>, samples: usize, rounds: usize, seed: u64) -> Result<(Vec<Candidate>, usize)> {
    let n = p.design.a.nrows();
    let m = p.design.b.ncols();
    if m == 0 || m >= n {
        return Err(Error::shape(
            "B",
            format!("the robust search needs 1 <= m < n inputs for n = {n} states, got m = {m}"),
        ));
    }
    let dim = match p.family {
        Family::Lqsmc => n + 1,
        Family::PlaceG => n - m + 1,
    };
    if p.bounds.len() != dim {
        return Err(Error::shape(
            "bounds",
            format!("must give {dim} (lo, hi) pairs, got {}", p.bounds.len()),
        ));
    }
    for (i, (lo, hi)) in p.bounds.iter().enumerate() {
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(Error::parameter(
                "bounds",
                format!("pair {i} = ({lo}, {hi}) is not a finite interval"),
            ));
        }
    }
    if samples == 0 || rounds == 0 {
        return Err(Error::parameter("samples", "samples and rounds must be positive"));
    }
    if samples.saturating_mul(rounds) > MAX_CANDIDATES {
        return Err(Error::parameter(
            "samples",
            format!(
                "samples x rounds = {} exceeds {MAX_CANDIDATES} candidates",
                samples.saturating_mul(rounds)
            ),
        ));
    }
    for (arg, dl) in [
        ("observer_delay", p.observer_delay),
        ("input_delay", p.input_delay),
        ("computation_delay", p.computation_delay),
    ] {
        if dl > MAX_LOOP_DELAY {
            return Err(Error::parameter(
                arg,
                format!("must be at most {MAX_LOOP_DELAY} samples, got {dl}"),
            ));
        }
    }
    // Every candidate's ρ is one eigenvalue problem of the loop's order: bounded as for `stability`.
    p.plant.validate()?;
    p.design.validate()?;
    p.plant.validate_for(&p.design)?;
    let dims = crate::analysis::stability::Dims::of(&p.design, &p.plant);
    crate::analysis::stability::check_loop_order(dims, &p.delays())?;
    if let Some(xd) = p.xd {
        crate::validate::desired_states(xd, n)?;
    }
    let form = Form::of(p)?;
    let mut rng = Gaussian::new(seed, SEARCH_STREAM);
    let mut all: Vec<Candidate> = Vec::with_capacity(samples * rounds);
    let mut mean: Vec<f64> = p.bounds.iter().map(|(lo, hi)| 0.5 * (lo + hi)).collect();
    let mut sd: Vec<f64> = p.bounds.iter().map(|(lo, hi)| (hi - lo) / 2.0).collect();
    for round in 0..rounds {
        for _ in 0..samples {
            let theta: Vec<f64> = (0..dim)
                .map(|i| {
                    let (lo, hi) = p.bounds[i];
                    if round == 0 {
                        lo + (hi - lo) * rng.uniform()
                    } else {
                        (mean[i] + sd[i] * rng.next()).clamp(lo, hi)
                    }
                })
                .collect();
            all.push(evaluate(p, &form, &theta));
        }
        // Refit to the elite of everything so far.
        let idx = ranked(&all);
        let elite = &idx[..(all.len() / 10).max(2).min(all.len())];
        for i in 0..dim {
            let vals: Vec<f64> = elite.iter().map(|&j| all[j].params[i]).collect();
            let m = vals.iter().sum::<f64>() / vals.len() as f64;
            let v = vals.iter().map(|x| (x - m).powi(2)).sum::<f64>() / vals.len() as f64;
            mean[i] = m;
            sd[i] = v.sqrt().max(1e-3 * (p.bounds[i].1 - p.bounds[i].0));
        }
    }
    let best = ranked(&all)[0];
    Ok((all, best))
}
