//! Chapter 5, first direction: an LQR sliding surface that also penalises the equivalent control.
//!
//! The thesis (Chapter 5) notes that continuous-time LQR surface design penalising the equivalent control
//! "is limited, because the cost function includes the G matrix". In discrete time, single input (`m = 1`), the
//! cost is an explicit smooth function of the free surface parameters and can be minimised numerically.
//!
//! **The cost.** In the controller-canonical coordinates `x = T w` of Section 3.5.1 (`T⁻¹B = e_n`), with
//! `G T = [F | 1]` and `w = [w₁; w₂]`, the sliding motion (`s = 0`) is
//!
//! ```text
//! w₂ = −F w₁,   w₁(k+1) = A_c w₁(k),   A_c = A₁₁ − A₁₂ F,        x = M w₁,   M = T₁ − b F,
//! ```
//!
//! (`T₁` the first `n−1` columns of `T`, `b` its last), and the equivalent control, the input that keeps
//! `s(k+1) = 0` (Section 3.5: `u_eq = −(GB)⁻¹ G A x`), is
//!
//! ```text
//! u_eq = −K_eq w₁,   K_eq = F A₁₁ + A₂₁ − c F,   c = F A₁₂ + A₂₂.
//! ```
//!
//! The cost over the sliding motion, `J = E Σ_{k ≥ k_s} (xᵀ Q x + R u_eq²)`, is
//!
//! ```text
//! J(F) = tr(P X_w),   P = A_cᵀ P A_c + Q_F,   Q_F = Mᵀ Q M + R K_eqᵀ K_eq,
//! ```
//!
//! for `ρ(A_c) < 1` (`+∞` otherwise). `X_w = E[w₁ w₁ᵀ]` at the instant sliding begins. **Choice:** the sliding
//! motion starts where an initial state of covariance `X₀` (default `I_n`), moved along `B` onto the surface,
//! lands; moving along `B` changes only `w₂`, so `X_w = E₁ T⁻¹ X₀ T⁻ᵀ E₁ᵀ` (`E₁ = [I_{n−1} 0]`) does not depend
//! on `F`, and the cost is that of the original coordinates, not of the canonical ones.
//!
//! **The gradient** (as in output-feedback LQR, Levine & Athans 1970): with `S = A_c S A_cᵀ + X_w`,
//!
//! ```text
//! ∇_F J = −2 A₁₂ᵀ P A_c S − 2 bᵀ Q M S + 2 R K_eq S (A_c − c I)ᵀ        (a row of n−1 entries).
//! ```
//!
//! **The minimisation**: damped Newton steps with a Hessian from central differences of the exact gradient
//! (its eigenvalues floored, so every step descends), an Armijo backtracking line search that rejects every
//! step leaving `ρ(A_c) < 1` (the barrier: `J = +∞` there), from several starts — the `lqsmc` surface, a
//! continuation in `R` from `10⁻⁶ R` up to `R` started there, and seeded random stabilising perturbations of it —
//! keeping the lowest cost. With `R = 0` the `lqsmc` surface minimises `J` for every `X₀` (its Riccati solution
//! is the least cost matrix), so `R → 0` recovers `lqsmc`.

use nalgebra::{DMatrix, DVector, SymmetricEigen, LU};

use crate::design::canonical::{validate_pair, CanonicalForm};
use crate::design::riccati;
use crate::design::surface;
use crate::eig;
use crate::error::{Error, Result};
use crate::validate;

/// Newton iterations at most per start.
pub const MAX_ITERATIONS: usize = 200;
/// Starts at most.
pub const MAX_STARTS: usize = 64;
/// A start stops when the Newton decrement `−∇Jᵀ Δ` falls below this times `J`.
pub const DECREMENT_TOL: f64 = 1e-15;

/// The cost of a surface and its gradient.
#[derive(Clone, Debug)]
pub struct SlidingCost {
    /// `J(F)`; `+∞` when the sliding motion is not stable.
    pub cost: f64,
    /// `∇_F J` (length `n−1`; empty when the sliding motion is not stable).
    pub gradient: DVector<f64>,
    /// `F` of the surface, `G T = [F | 1]` (the surface normalised).
    pub f: DVector<f64>,
    /// `ρ(A_c)`, the spectral radius of the sliding motion.
    pub radius: f64,
}

/// The result of [`lqr_surface`].
#[derive(Clone, Debug)]
pub struct LqrSurface {
    /// The surface `G = [F | 1] T⁻¹`.
    pub g: DVector<f64>,
    /// `F`.
    pub f: DVector<f64>,
    /// `J` at `G`.
    pub cost: f64,
    /// `∇_F J` at `G`.
    pub gradient: DVector<f64>,
    /// The stationarity measure `‖∇_G J‖ ‖G‖ / J`, `∇_G J = M ∇_F J` the gradient with respect to the surface
    /// itself (normalised to `G B = 1`; `J` does not depend on the scale of `G`).
    pub stationarity: f64,
    /// The `lqsmc(A, B, Q)` surface the search starts from, and its cost `J` (which includes `R u_eq²`).
    pub lqsmc_g: DVector<f64>,
    /// `J` of the `lqsmc` surface.
    pub lqsmc_cost: f64,
    /// The final cost of every start, in the order lqsmc, continuation, random ones.
    pub start_costs: Vec<f64>,
    /// Newton iterations of the winning start.
    pub iterations: usize,
}

/// The problem in canonical coordinates.
struct Problem {
    a11: DMatrix<f64>,
    a12: DVector<f64>,
    a21: DVector<f64>,
    a22: f64,
    t1: DMatrix<f64>,
    b: DVector<f64>,
    q: DMatrix<f64>,
    r: f64,
    xw: DMatrix<f64>,
}

/// Smith's doubling for `X = Fᵀ X F + M`, `ρ(F) < 1`; `None` if it does not converge or overflows.
pub(crate) fn stein(f: &DMatrix<f64>, m: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let (mut fk, mut x) = (f.clone(), m.clone());
    for _ in 0..100 {
        let x_next = &x + fk.tr_mul(&x) * &fk;
        let diff = (&x_next - &x).norm();
        x = x_next;
        fk = &fk * &fk;
        if !x.iter().all(|v| v.is_finite()) || !fk.iter().all(|v| v.is_finite()) {
            return None;
        }
        if diff <= 1e-16 * x.norm() || fk.norm() < 1e-300 {
            return Some((&x + x.transpose()) * 0.5);
        }
    }
    None
}

impl Problem {
    fn new(cf: &CanonicalForm, q: &DMatrix<f64>, r: f64, x0: &DMatrix<f64>) -> Result<Self> {
        let n = cf.n();
        let m = n - 1;
        let lu = LU::new(cf.t.clone());
        let tinv_x0 = lu.solve(x0).ok_or_else(|| Error::Numerical {
            detail: "the canonical transform T is singular".to_string(),
        })?;
        let w = lu.solve(&tinv_x0.transpose()).ok_or_else(|| Error::Numerical {
            detail: "the canonical transform T is singular".to_string(),
        })?; // T⁻¹ X₀ T⁻ᵀ (X₀ symmetric)
        let xw = w.view((0, 0), (m, m)).into_owned();
        let xw = (&xw + xw.transpose()) * 0.5;
        let ev = SymmetricEigen::new(xw.clone()).eigenvalues;
        if !(ev.min() > 1e-12 * ev.amax()) {
            return Err(Error::weight(
                "X0",
                "the initial-state covariance moved along B onto the surface, E₁T⁻¹X₀T⁻ᵀE₁ᵀ, must be positive \
                 definite (X₀ must excite every direction of the sliding motion)",
            ));
        }
        Ok(Problem {
            a11: cf.a11(),
            a12: cf.a12(),
            a21: DVector::from_fn(m, |j, _| cf.aw[(m, j)]),
            a22: cf.aw[(m, m)],
            t1: cf.t.view((0, 0), (n, m)).into_owned(),
            b: cf.t.column(m).into_owned(),
            q: q.clone(),
            r,
            xw,
        })
    }

    fn m(&self) -> usize {
        self.a12.len()
    }

    /// `(J, ∇J, ρ(A_c))`, or `None` when the sliding motion is not stable (or its Lyapunov sums overflow).
    fn eval(&self, f: &DVector<f64>) -> Option<(f64, DVector<f64>, f64)> {
        let m = self.m();
        let ac = &self.a11 - &self.a12 * f.transpose();
        let radius = if eig::certify_stable(&ac) {
            eig::spectral_radius(&ac).ok()?
        } else {
            let rho = eig::spectral_radius(&ac).ok()?;
            if !(rho < 1.0) {
                return None;
            }
            rho
        };
        let mm = &self.t1 - &self.b * f.transpose();
        let c = f.dot(&self.a12) + self.a22;
        let keq = self.a11.tr_mul(f) + &self.a21 - f * c; // K_eqᵀ
        let qf = mm.tr_mul(&(&self.q * &mm)) + &keq * keq.transpose() * self.r;
        let p = stein(&ac, &qf)?;
        let s = stein(&ac.transpose(), &self.xw)?;
        let cost = (&p * &self.xw).trace();
        let g1 = (&s * ac.tr_mul(&(&p * &self.a12))) * -2.0;
        let g2 = (&s * mm.tr_mul(&(&self.q * &self.b))) * -2.0;
        let g3 = ((&ac - DMatrix::identity(m, m) * c) * (&s * &keq)) * (2.0 * self.r);
        let grad = g1 + g2 + g3;
        if !(cost.is_finite() && grad.iter().all(|v| v.is_finite())) {
            return None;
        }
        Some((cost, grad, radius))
    }

    /// The Hessian by central differences of the exact gradient (one-sided where a side leaves stability).
    fn hessian(&self, f: &DVector<f64>, g: &DVector<f64>) -> Option<DMatrix<f64>> {
        let m = self.m();
        let scale = f.norm().max(1e-8);
        let mut h = DMatrix::zeros(m, m);
        for i in 0..m {
            let step = 1e-5 * f[i].abs().max(scale / (m as f64).sqrt());
            let mut fp = f.clone();
            fp[i] += step;
            let mut fm = f.clone();
            fm[i] -= step;
            let col = match (self.eval(&fp), self.eval(&fm)) {
                (Some(p), Some(q)) => (p.1 - q.1) / (2.0 * step),
                (Some(p), None) => (p.1 - g) / step,
                (None, Some(q)) => (g - q.1) / step,
                (None, None) => return None,
            };
            h.set_column(i, &col);
        }
        Some((&h + h.transpose()) * 0.5)
    }

    /// Newton descent from `f0`; returns `(F, J, ∇J, iterations)`.
    fn minimise(&self, f0: &DVector<f64>) -> Option<(DVector<f64>, f64, DVector<f64>, usize)> {
        let (mut f, (mut j, mut g, _)) = (f0.clone(), self.eval(f0)?);
        for it in 0..MAX_ITERATIONS {
            let dir = match self.hessian(&f, &g) {
                Some(h) if h.iter().all(|v| v.is_finite()) => {
                    let e = SymmetricEigen::new(h);
                    let top = e.eigenvalues.amax().max(f64::MIN_POSITIVE);
                    let inv = e.eigenvalues.map(|l| 1.0 / l.abs().max(1e-10 * top));
                    -(&e.eigenvectors * DMatrix::from_diagonal(&inv) * e.eigenvectors.transpose() * &g)
                }
                _ => -&g * (f.norm().max(1.0) / g.norm().max(f64::MIN_POSITIVE)) * 1e-3,
            };
            let slope = g.dot(&dir);
            if !(slope < 0.0) || -slope <= DECREMENT_TOL * j {
                return Some((f, j, g, it));
            }
            let mut t = 1.0;
            let mut accepted = None;
            for _ in 0..60 {
                let ft = &f + &dir * t;
                if let Some((jt, gt, _)) = self.eval(&ft) {
                    if jt <= j + 1e-4 * t * slope {
                        accepted = Some((ft, jt, gt));
                        break;
                    }
                }
                t *= 0.5;
            }
            match accepted {
                Some((ft, jt, gt)) => {
                    let done = (j - jt) <= 1e-16 * j && (&ft - &f).norm() <= 1e-14 * f.norm().max(1e-300);
                    f = ft;
                    j = jt;
                    g = gt;
                    if done {
                        return Some((f, j, g, it + 1));
                    }
                }
                None => return Some((f, j, g, it)),
            }
        }
        Some((f, j, g, MAX_ITERATIONS))
    }
}

fn check_r(r: f64) -> Result<f64> {
    if !(r.is_finite() && r >= 0.0) {
        return Err(Error::parameter(
            "R",
            format!("the weight on the equivalent control must be a finite number >= 0, got {r}"),
        ));
    }
    Ok(r)
}

fn check_x0(x0: Option<&DMatrix<f64>>, n: usize) -> Result<DMatrix<f64>> {
    match x0 {
        None => Ok(DMatrix::identity(n, n)),
        Some(x) => riccati::weight("X0", x, n, "the order of A", riccati::Definiteness::Semidefinite),
    }
}

/// `F` of a surface: `(G T)[..n−1] / (G T)[n−1]` (the normalisation `G T = [F | 1]`).
fn f_of(cf: &CanonicalForm, g: &DVector<f64>) -> Result<DVector<f64>> {
    let n = cf.n();
    let gt = cf.t.tr_mul(g);
    let last = gt[n - 1];
    // G T e_n = G B: the check of the control law (3.3), which divides by it.
    validate::surface_gb(g.as_slice(), cf.t.column(n - 1).as_slice())?;
    Ok(gt.rows(0, n - 1) / last)
}

/// The cost `J` of the surface `G` and its gradient with respect to `F` (module docs).
///
/// `X0` is the covariance of the initial state before it is moved along `B` onto the surface (default `I`).
///
/// # Errors
/// Shapes and finiteness; [`Error::Weight`] for `Q` or `X0` not symmetric positive semidefinite, or an `X0`
/// that leaves a direction of the sliding motion unexcited; [`Error::Parameter`] for `R < 0`;
/// [`Error::NotControllable`]; [`Error::Surface`] for `G B = 0`; [`Error::Parameter`] naming `A` for `n = 1`
/// (no free parameter).
pub fn sliding_cost(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    q: &DMatrix<f64>,
    r: f64,
    g: &DVector<f64>,
    x0: Option<&DMatrix<f64>>,
) -> Result<SlidingCost> {
    let n = validate_pair(a, b)?;
    validate::vec_len("G", g, n, "the order of A")?;
    if n < 2 {
        return Err(Error::parameter(
            "A",
            "the sliding motion of a first-order system is x = 0: the surface has no free parameter",
        ));
    }
    let q = riccati::weight("Q", q, n, "the order of A", riccati::Definiteness::Semidefinite)?;
    let r = check_r(r)?;
    let x0 = check_x0(x0, n)?;
    let cf = CanonicalForm::new(a, b)?;
    let pb = Problem::new(&cf, &q, r, &x0)?;
    let f = f_of(&cf, g)?;
    Ok(match pb.eval(&f) {
        Some((cost, gradient, radius)) => SlidingCost {
            cost,
            gradient,
            f,
            radius,
        },
        None => {
            let ac = &pb.a11 - &pb.a12 * f.transpose();
            let radius = eig::spectral_radius(&ac).unwrap_or(f64::INFINITY);
            SlidingCost {
                cost: f64::INFINITY,
                gradient: DVector::zeros(0),
                f,
                radius,
            }
        }
    })
}

/// The surface minimising `J = E Σ (xᵀ Q x + R u_eq²)` over the sliding motion (module docs), single input.
///
/// `starts` (1 to [`MAX_STARTS`]): the lqsmc surface, then the continuation in `R`, then `starts − 2` random
/// stabilising perturbations drawn from `seed`.
///
/// # Errors
/// Those of [`sliding_cost`] and of [`surface::lqsmc`] (the start); [`Error::Parameter`] naming `starts`.
pub fn lqr_surface(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    q: &DMatrix<f64>,
    r: f64,
    x0: Option<&DMatrix<f64>>,
    starts: usize,
    seed: u64,
) -> Result<LqrSurface> {
    let n = validate_pair(a, b)?;
    if !(1..=MAX_STARTS).contains(&starts) {
        return Err(Error::parameter(
            "starts",
            format!("must be between 1 and {MAX_STARTS}, got {starts}"),
        ));
    }
    let q = riccati::weight("Q", q, n, "the order of A", riccati::Definiteness::Semidefinite)?;
    let r = check_r(r)?;
    let x0 = check_x0(x0, n)?;
    let lq = surface::lqsmc(a, b, &q)?;
    if n < 2 {
        return Ok(LqrSurface {
            g: lq.clone(),
            f: DVector::zeros(0),
            cost: 0.0,
            gradient: DVector::zeros(0),
            stationarity: 0.0,
            lqsmc_g: lq,
            lqsmc_cost: 0.0,
            start_costs: vec![0.0],
            iterations: 0,
        });
    }
    let cf = CanonicalForm::new(a, b)?;
    let pb = Problem::new(&cf, &q, r, &x0)?;
    let f_lq = f_of(&cf, &lq)?;
    let (lq_cost, _, _) = pb.eval(&f_lq).ok_or_else(|| Error::Numerical {
        detail: "the lqsmc surface's sliding motion is not stable to working precision".to_string(),
    })?;
    let mut results: Vec<Option<(DVector<f64>, f64, DVector<f64>, usize)>> = Vec::with_capacity(starts);
    results.push(pb.minimise(&f_lq));
    if starts >= 2 {
        // Continuation: minimise for R·10⁻⁶, R·10⁻⁵, …, R, each from the previous minimiser.
        let mut f = f_lq.clone();
        let mut last = None;
        for e in (0..=6).rev() {
            let sub = Problem {
                r: r * 10f64.powi(-e),
                ..pb.clone_data()
            };
            if let Some(res) = sub.minimise(&f) {
                f = res.0.clone();
                last = Some(res);
            }
        }
        results.push(last.and_then(|res| pb.minimise(&res.0)));
    }
    let mut state = seed ^ 0x9e37_79b9_7f4a_7c15;
    let mut rnd = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let m = n - 1;
    for _ in 2..starts {
        let mut found = None;
        for _ in 0..100 {
            let fr = DVector::from_fn(m, |i, _| f_lq[i] * (1.0 + 0.5 * rnd()) + 0.1 * f_lq.norm() * rnd());
            if pb.eval(&fr).is_some() {
                found = Some(fr);
                break;
            }
        }
        results.push(found.and_then(|fr| pb.minimise(&fr)));
    }
    let start_costs: Vec<f64> = results
        .iter()
        .map(|r| r.as_ref().map_or(f64::INFINITY, |x| x.1))
        .collect();
    let best = results
        .into_iter()
        .flatten()
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .ok_or_else(|| Error::Numerical {
            detail: "no start of the surface search stayed stable".to_string(),
        })?;
    let (f, cost, gradient, iterations) = best;
    let g = cf.surface_from_f(f.as_slice())?;
    validate::finite_output("the surface G", g.iter())?;
    // ∇_G J = M ∇_F J for the normalised G (G B = 1): the gradient in the original coordinates, scaled.
    let grad_g = (&pb.t1 - &pb.b * f.transpose()) * &gradient;
    let stationarity = grad_g.norm() * g.norm() / cost.max(f64::MIN_POSITIVE);
    Ok(LqrSurface {
        g,
        f,
        cost,
        gradient,
        stationarity,
        lqsmc_g: lq,
        lqsmc_cost: lq_cost,
        start_costs,
        iterations,
    })
}

impl Problem {
    fn clone_data(&self) -> Problem {
        Problem {
            a11: self.a11.clone(),
            a12: self.a12.clone(),
            a21: self.a21.clone(),
            a22: self.a22,
            t1: self.t1.clone(),
            b: self.b.clone(),
            q: self.q.clone(),
            r: self.r,
            xw: self.xw.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{rnd, thesis};

    fn reduced_beam() -> (DMatrix<f64>, DVector<f64>) {
        (
            DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.02, 1.0]),
            DVector::from_column_slice(&[0.02, 0.0002]),
        )
    }

    /// `J` by simulating the sliding motion in the original coordinates: `x(k+1) = A x + B u_eq`,
    /// `u_eq = −(GB)⁻¹ G A x`, from `x_s = (I − B G/(GB)) x₀` for `x₀ = e_i` (X₀ = I), summed.
    fn simulated_cost(a: &DMatrix<f64>, b: &DVector<f64>, q: &DMatrix<f64>, r: f64, g: &DVector<f64>) -> f64 {
        let n = a.nrows();
        let gb = g.dot(b);
        let mut total = 0.0;
        for i in 0..n {
            let mut x = DVector::zeros(n);
            x[i] = 1.0;
            x -= b * (g.dot(&x) / gb);
            for _ in 0..200_000 {
                let u = -g.dot(&(a * &x)) / gb;
                total += x.dot(&(q * &x)) + r * u * u;
                x = a * &x + b * u;
                if x.norm() < 1e-13 {
                    break;
                }
            }
        }
        total
    }

    #[test]
    fn gradient_matches_central_differences() {
        let (a, b) = thesis();
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, 10.0, 100.0]));
        let cf = CanonicalForm::new(&a, &b).unwrap();
        let pb = Problem::new(&cf, &q, 3.0, &DMatrix::identity(3, 3)).unwrap();
        let f_lq = f_of(&cf, &surface::lqsmc(&a, &b, &q).unwrap()).unwrap();
        let f = &f_lq + DVector::from_column_slice(&[0.01, -0.02]);
        let (_, g, _) = pb.eval(&f).unwrap();
        for i in 0..2 {
            let h = 1e-6;
            let (mut fp, mut fm) = (f.clone(), f.clone());
            fp[i] += h;
            fm[i] -= h;
            let fd = (pb.eval(&fp).unwrap().0 - pb.eval(&fm).unwrap().0) / (2.0 * h);
            assert!((fd - g[i]).abs() <= 1e-6 * g.norm(), "{i}: fd {fd} analytic {}", g[i]);
        }
    }

    #[test]
    fn r_zero_recovers_lqsmc() {
        let (a, b) = thesis();
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, 10.0, 100.0]));
        let res = lqr_surface(&a, &b, &q, 0.0, None, 4, 1).unwrap();
        let rel = (&res.g - &res.lqsmc_g).norm() / res.lqsmc_g.norm();
        assert!(rel < 1e-7, "{rel:e}");
        assert!((res.cost - res.lqsmc_cost).abs() <= 1e-12 * res.cost);
    }

    #[test]
    fn cost_equals_a_long_simulation_of_the_sliding_motion() {
        let (a, b) = reduced_beam();
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&[5.0, 100.0]));
        let res = lqr_surface(&a, &b, &q, 1e-4, None, 3, 2).unwrap();
        let sim = simulated_cost(&a, &b, &q, 1e-4, &res.g);
        assert!((sim - res.cost).abs() <= 1e-8 * res.cost, "sim {sim} J {}", res.cost);
        let sim_lq = simulated_cost(&a, &b, &q, 1e-4, &res.lqsmc_g);
        assert!((sim_lq - res.lqsmc_cost).abs() <= 1e-8 * sim_lq);
        assert!(res.cost <= res.lqsmc_cost);
    }

    #[test]
    fn optimum_is_stationary_and_beats_nearby_surfaces_and_is_above_the_lqr_bound() {
        let mut seed = 5u64;
        let mut tested = 0;
        for case in 0..40 {
            let n = 2 + case % 4;
            let a = DMatrix::from_fn(n, n, |_, _| rnd(&mut seed) / (n as f64).sqrt() * 1.2);
            let b = DVector::from_fn(n, |_, _| rnd(&mut seed));
            let Ok(cf) = CanonicalForm::new(&a, &b) else { continue };
            if cf.cond > 1e4 {
                continue;
            }
            let q = DMatrix::from_diagonal(&DVector::from_fn(n, |_, _| 0.5 + rnd(&mut seed).abs()));
            let r = 0.1 + rnd(&mut seed).abs();
            let res = lqr_surface(&a, &b, &q, r, None, 4, case as u64).unwrap();
            assert!(res.stationarity < 1e-6, "case {case}: stationarity {:e}", res.stationarity);
            assert!(res.cost <= res.lqsmc_cost * (1.0 + 1e-12));
            let pb = Problem::new(&cf, &q, r, &DMatrix::identity(n, n)).unwrap();
            for _ in 0..20 {
                let d = DVector::from_fn(n - 1, |_, _| rnd(&mut seed) * 1e-3 * res.f.norm().max(1.0));
                if let Some((j, _, _)) = pb.eval(&(&res.f + d)) {
                    assert!(j >= res.cost * (1.0 - 1e-12), "case {case}: a nearby surface costs {j} < {}", res.cost);
                }
            }
            // Lower bound: no input sequence, u_eq included, costs less than the full-state LQR from x(k_s).
            let lqr = riccati::dlqr(
                &a,
                &DMatrix::from_column_slice(n, 1, b.as_slice()),
                &q,
                &DMatrix::from_element(1, 1, r),
            )
            .unwrap();
            let mm = &pb.t1 - &pb.b * res.f.transpose();
            let bound = (mm.tr_mul(&(&lqr.p * &mm)) * &pb.xw).trace();
            assert!(res.cost >= bound * (1.0 - 1e-9), "case {case}: {} < bound {bound}", res.cost);
            tested += 1;
        }
        assert!(tested >= 20, "only {tested} cases");
    }

    #[test]
    fn bad_inputs_are_named() {
        let (a, b) = thesis();
        let q = DMatrix::identity(3, 3);
        assert!(lqr_surface(&a, &b, &q, -1.0, None, 4, 0).unwrap_err().to_string().starts_with("R:"));
        assert!(lqr_surface(&a, &b, &q, 1.0, None, 0, 0).unwrap_err().to_string().starts_with("starts:"));
        let x0 = DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, 0.0, 0.0]));
        let e = lqr_surface(&a, &b, &q, 1.0, Some(&x0), 2, 0).unwrap_err();
        assert!(e.to_string().starts_with("X0:"), "{e}");
        let e = sliding_cost(&a, &b, &q, 1.0, &DVector::zeros(2), None).unwrap_err();
        assert!(e.to_string().starts_with("G:"), "{e}");
    }

    #[test]
    fn unstable_surface_costs_infinity() {
        let (a, b) = reduced_beam();
        let q = DMatrix::identity(2, 2);
        let cf = CanonicalForm::new(&a, &b).unwrap();
        let g = cf.surface_from_f(&[-3.0]).unwrap();
        let c = sliding_cost(&a, &b, &q, 1.0, &g, None).unwrap();
        assert!(c.cost.is_infinite() && c.radius >= 1.0, "{c:?}");
    }
}
