//! Chapter 5, first direction: an LQR sliding surface that also penalises the equivalent control.
//!
//! The thesis (Chapter 5) notes that continuous-time LQR surface design penalising the equivalent control
//! "is limited, because the cost function includes the G matrix". In discrete time, single input (`m = 1`), the
//! cost is an explicit smooth function of the surface and can be minimised numerically.
//!
//! **The cost.** Normalise the surface to `G B = 1`. During sliding (`s = 0`, Section 3.5) the equivalent control
//! `u_eq = −(GB)⁻¹ G A x = −aᵀ x`, `a = Aᵀ Gᵀ`, keeps `s(k+1) = 0`, and the state moves by `A_s = (I − B G) A`
//! (3.11). The cost over the sliding motion, `J = E Σ_{k ≥ k_s} (xᵀ Q x + R u_eq²)`, is
//!
//! ```text
//! J(G) = tr(P X_s),   P = A_sᵀ P A_s + Q + R a aᵀ,   X_s = Π X₀ Πᵀ,   Π = I − B G,
//! ```
//!
//! for `ρ(A_s) < 1` (`+∞` otherwise). **Choice of the initial states:** the sliding motion starts where an
//! initial state of covariance `X₀` (default `I_n`) lands when moved along `B` onto the surface, `x(k_s) = Π x₀`
//! (a reaching step moves the state along `B`). In the controller-canonical coordinates `x = T w` of
//! Section 3.5.1 (`G T = [F | 1]`) that move changes only `w_n`, so `E[w₁ w₁ᵀ] = E₁T⁻¹X₀T⁻ᵀE₁ᵀ` whatever the
//! surface: `J` is the thesis's reduced problem `w₁(k+1) = (A₁₁ − A₁₂F) w₁` with the state weight
//! `(T₁ − BF)ᵀ Q (T₁ − BF)` plus `R K_eqᵀK_eq`, `K_eq = F A₁₁ + A₂₁ − (F A₁₂ + A₂₂) F` — the tests compute it that
//! way too. The free parameters are the `n − 1` directions of `G` orthogonal to `B` (`G = G₀ + θ Nᵀ`, `N` an
//! orthonormal basis of `B^⊥`); the original coordinates are used for the computation because the canonical ones
//! are ill-conditioned where the sliding eigenvalues cluster (on the beam `κ(T) ≈ 5·10⁴`).
//!
//! **The gradient** (as in output-feedback LQR, Levine & Athans 1970): with `S = A_s S A_sᵀ + X_s`,
//!
//! ```text
//! ∇_G J = −2 A S A_sᵀ P B + 2 R A S a − 2 X₀ Πᵀ P B,    ∇_θ J = Nᵀ ∇_G J.
//! ```
//!
//! **The minimisation**: damped Newton steps in `θ` with a Hessian from central differences of the exact
//! gradient (its eigenvalues floored, so every step descends), an Armijo backtracking line search that rejects
//! every step leaving `ρ(A_s) < 1` (the barrier: `J = +∞` there), from several starts — the `lqsmc` surface, a
//! continuation in `R` from `10⁻⁶ R` up to `R` started there, and seeded random stabilising perturbations of it —
//! keeping the lowest cost. With `R = 0` the `lqsmc` surface minimises `J` for every `X₀` (its Riccati solution
//! is the least cost matrix of the reduced problem), so `R → 0` recovers `lqsmc`.

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use crate::design::riccati;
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
    /// `J(G)`; `+∞` when the sliding motion is not stable.
    pub cost: f64,
    /// `∇_G J` projected onto `B^⊥` (the directions that change the surface), at the normalised `G`; zeros when
    /// the sliding motion is not stable.
    pub gradient: DVector<f64>,
    /// The surface normalised to `G B = 1`.
    pub g: DVector<f64>,
    /// `ρ(A_s)`, the spectral radius of the sliding motion.
    pub radius: f64,
}

/// The result of [`lqr_surface`].
#[derive(Clone, Debug)]
pub struct LqrSurface {
    /// The surface, normalised to `G T = [F | 1]` like `lqsmc`'s (so `G B = 1`).
    pub g: DVector<f64>,
    /// `J` at `G`.
    pub cost: f64,
    /// `∇_G J` (projected onto `B^⊥`) at `G`.
    pub gradient: DVector<f64>,
    /// The stationarity measure `‖∇_G J‖ ‖G‖ / J` (`J` does not depend on the scale of `G`).
    pub stationarity: f64,
    /// The `lqsmc(A, B, Q)` surface the search starts from.
    pub lqsmc_g: DVector<f64>,
    /// `J` of the `lqsmc` surface (including its `R u_eq²`).
    pub lqsmc_cost: f64,
    /// The final cost of every start, in the order lqsmc, continuation, random ones (`+∞` for a start that
    /// found no stabilising point).
    pub start_costs: Vec<f64>,
    /// Newton iterations of the winning start.
    pub iterations: usize,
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

/// An orthonormal basis of `b^⊥` (`n x (n−1)`): the last `n−1` columns of the Householder reflector that maps
/// `b` to a multiple of `e₁`.
fn complement_basis(b: &DVector<f64>) -> DMatrix<f64> {
    let n = b.len();
    let bn = b.norm();
    let mut v = b / bn;
    v[0] += if v[0] >= 0.0 { 1.0 } else { -1.0 };
    let vv = v.dot(&v);
    let p = DMatrix::identity(n, n) - &v * v.transpose() * (2.0 / vv);
    p.columns(1, n - 1).into_owned()
}

/// The problem in the original coordinates.
#[derive(Clone)]
struct Problem {
    a: DMatrix<f64>,
    b: DVector<f64>,
    q: DMatrix<f64>,
    r: f64,
    x0: DMatrix<f64>,
    /// Orthonormal basis of `b^⊥`.
    basis: DMatrix<f64>,
}

impl Problem {
    fn new(a: &DMatrix<f64>, b: &DVector<f64>, q: &DMatrix<f64>, r: f64, x0: &DMatrix<f64>) -> Result<Self> {
        let basis = complement_basis(b);
        // Π x₀ = 0 only for x₀ along B: X_s excites every direction of the sliding motion iff Nᵀ X₀ N > 0.
        let xn = basis.tr_mul(&(x0 * &basis));
        let ev = SymmetricEigen::new((&xn + xn.transpose()) * 0.5).eigenvalues;
        if !(ev.min() > 1e-12 * ev.amax()) {
            return Err(Error::weight(
                "X0",
                "the initial-state covariance must excite every direction of the sliding motion: its \
                 restriction to the complement of B must be positive definite",
            ));
        }
        Ok(Problem {
            a: a.clone(),
            b: b.clone(),
            q: q.clone(),
            r,
            x0: x0.clone(),
            basis,
        })
    }

    /// `(J, ∇_G J, ρ(A_s))` at a surface with `G B = 1`, or `None` when the sliding motion is not stable (or its
    /// Lyapunov sums overflow).
    fn eval(&self, g: &DVector<f64>) -> Option<(f64, DVector<f64>, f64)> {
        let n = self.a.nrows();
        let a_row = self.a.tr_mul(g); // a = Aᵀ Gᵀ
        let a_s = &self.a - &self.b * a_row.transpose();
        let radius = eig::spectral_radius(&a_s).ok()?;
        if !(radius < 1.0) {
            return None;
        }
        let pi = DMatrix::identity(n, n) - &self.b * g.transpose();
        let xs = &pi * &self.x0 * pi.transpose();
        let qg = &self.q + &a_row * a_row.transpose() * self.r;
        let p = stein(&a_s, &qg)?;
        let s = stein(&a_s.transpose(), &xs)?;
        let cost = (&p * &xs).trace();
        let pb = &p * &self.b;
        let grad = (&self.a * (&s * a_s.tr_mul(&pb))) * -2.0 + (&self.a * (&s * &a_row)) * (2.0 * self.r)
            - (&self.x0 * pi.tr_mul(&pb)) * 2.0;
        let grad = &self.basis * self.basis.tr_mul(&grad);
        if !(cost.is_finite() && grad.iter().all(|v| v.is_finite())) {
            return None;
        }
        Some((cost, grad, radius))
    }

    fn eval_theta(&self, g0: &DVector<f64>, th: &DVector<f64>) -> Option<(f64, DVector<f64>)> {
        let (j, grad, _) = self.eval(&(g0 + &self.basis * th))?;
        Some((j, self.basis.tr_mul(&grad)))
    }

    /// The Hessian in `θ` by central differences of the exact gradient (one-sided where a side leaves stability).
    fn hessian(&self, g0: &DVector<f64>, th: &DVector<f64>, gr: &DVector<f64>) -> Option<DMatrix<f64>> {
        let m = th.len();
        let step = 1e-6 * (g0 + &self.basis * th).norm();
        let mut h = DMatrix::zeros(m, m);
        for i in 0..m {
            let mut tp = th.clone();
            tp[i] += step;
            let mut tm = th.clone();
            tm[i] -= step;
            let col = match (self.eval_theta(g0, &tp), self.eval_theta(g0, &tm)) {
                (Some(p), Some(q)) => (p.1 - q.1) / (2.0 * step),
                (Some(p), None) => (p.1 - gr) / step,
                (None, Some(q)) => (gr - q.1) / step,
                (None, None) => return None,
            };
            h.set_column(i, &col);
        }
        Some((&h + h.transpose()) * 0.5)
    }

    /// Newton descent in `θ` from the surface `g0` (`G B = 1`); returns `(G, J, iterations)`.
    fn minimise(&self, g0: &DVector<f64>) -> Option<(DVector<f64>, f64, usize)> {
        let m = self.basis.ncols();
        let mut th = DVector::zeros(m);
        let (mut j, mut gr) = self.eval_theta(g0, &th)?;
        for it in 0..MAX_ITERATIONS {
            let dir = match self.hessian(g0, &th, &gr) {
                Some(h) if h.iter().all(|v| v.is_finite()) => {
                    let e = SymmetricEigen::new(h);
                    let top = e.eigenvalues.amax().max(f64::MIN_POSITIVE);
                    let inv = e.eigenvalues.map(|l| 1.0 / l.abs().max(1e-10 * top));
                    -(&e.eigenvectors * DMatrix::from_diagonal(&inv) * e.eigenvectors.transpose() * &gr)
                }
                _ => -&gr * (g0.norm() / gr.norm().max(f64::MIN_POSITIVE)) * 1e-3,
            };
            let slope = gr.dot(&dir);
            if !(slope < 0.0) || -slope <= DECREMENT_TOL * j {
                return Some((g0 + &self.basis * th, j, it));
            }
            let mut t = 1.0;
            let mut accepted = None;
            for _ in 0..60 {
                let tt = &th + &dir * t;
                if let Some((jt, gt)) = self.eval_theta(g0, &tt) {
                    if jt <= j + 1e-4 * t * slope {
                        accepted = Some((tt, jt, gt));
                        break;
                    }
                }
                t *= 0.5;
            }
            let Some((tt, jt, gt)) = accepted else {
                return Some((g0 + &self.basis * th, j, it));
            };
            th = tt;
            j = jt;
            gr = gt;
        }
        Some((g0 + &self.basis * th, j, MAX_ITERATIONS))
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

/// Shared checks: `(n, Q, R, X₀)`; `n ≥ 2` (a first-order sliding motion is `x = 0`).
fn check(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    q: &DMatrix<f64>,
    r: f64,
    x0: Option<&DMatrix<f64>>,
) -> Result<(usize, DMatrix<f64>, f64, DMatrix<f64>)> {
    let n = crate::design::regular::validate_inputs(a, &crate::design::surface::column(b))?.0;
    validate::finite("A", a)?;
    validate::finite_vec("B", b)?;
    let q = riccati::weight("Q", q, n, "the order of A", riccati::Definiteness::Semidefinite)?;
    let r = check_r(r)?;
    let x0 = check_x0(x0, n)?;
    Ok((n, q, r, x0))
}

/// The cost `J` of the surface `G` and its gradient (module docs).
///
/// `X0` is the covariance of the initial state before it is moved along `B` onto the surface (default `I`).
///
/// # Errors
/// Shapes and finiteness; [`Error::Weight`] for `Q` or `X0` not symmetric positive semidefinite, or an `X0`
/// that leaves a direction of the sliding motion unexcited; [`Error::Parameter`] for `R < 0` or not finite, or
/// naming `A` for `n = 1` (no free parameter); [`Error::Surface`] for `G B = 0`.
pub fn sliding_cost(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    q: &DMatrix<f64>,
    r: f64,
    g: &DVector<f64>,
    x0: Option<&DMatrix<f64>>,
) -> Result<SlidingCost> {
    let (n, q, r, x0) = check(a, b, q, r, x0)?;
    validate::vec_len("G", g, n, "the order of A")?;
    validate::finite_vec("G", g)?;
    if n < 2 {
        return Err(Error::parameter(
            "A",
            "the sliding motion of a first-order system is x = 0: the surface has no free parameter",
        ));
    }
    let gb = validate::surface_gb(g.as_slice(), b.as_slice())?;
    let g = g / gb;
    let pb = Problem::new(a, b, &q, r, &x0)?;
    Ok(match pb.eval(&g) {
        Some((cost, gradient, radius)) => SlidingCost {
            cost,
            gradient,
            g,
            radius,
        },
        None => {
            let a_s = a - b * a.tr_mul(&g).transpose();
            SlidingCost {
                cost: f64::INFINITY,
                gradient: DVector::zeros(n),
                radius: eig::spectral_radius(&a_s).unwrap_or(f64::INFINITY),
                g,
            }
        }
    })
}

/// The surface minimising `J = E Σ (xᵀ Q x + R u_eq²)` over the sliding motion (module docs), single input.
///
/// `starts` (1 to [`MAX_STARTS`]): the lqsmc surface, then the continuation in `R`, then `starts − 2` random
/// stabilising perturbations drawn from `seed`. For `n = 1` the sliding motion is `x = 0`: the result is the
/// lqsmc surface with `J = 0`.
///
/// # Errors
/// Those of [`sliding_cost`] and of [`crate::design::surface::lqsmc`] (the start); [`Error::Parameter`] naming `starts`.
pub fn lqr_surface(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    q: &DMatrix<f64>,
    r: f64,
    x0: Option<&DMatrix<f64>>,
    starts: usize,
    seed: u64,
) -> Result<LqrSurface> {
    if !(1..=MAX_STARTS).contains(&starts) {
        return Err(Error::parameter(
            "starts",
            format!("must be between 1 and {MAX_STARTS}, got {starts}"),
        ));
    }
    let (n, q, r, x0) = check(a, b, q, r, x0)?;
    // The start: the lqsmc surface of the regular route, the canonical route's where it fails (the rule the search was built on).
    let lq = crate::design::surface::lqsmc(
        a,
        &crate::design::surface::column(b),
        &q,
        crate::design::surface::Route::Regular,
    )
    .or_else(|_| {
        crate::design::surface::lqsmc(
            a,
            &crate::design::surface::column(b),
            &q,
            crate::design::surface::Route::Canonical,
        )
    })?
    .row();
    if n < 2 {
        return Ok(LqrSurface {
            g: lq.clone(),
            cost: 0.0,
            gradient: DVector::zeros(n),
            stationarity: 0.0,
            lqsmc_g: lq,
            lqsmc_cost: 0.0,
            start_costs: vec![0.0],
            iterations: 0,
        });
    }
    let pb = Problem::new(a, b, &q, r, &x0)?;
    let g_lq = &lq / lq.dot(b);
    let (lq_cost, _, _) = pb.eval(&g_lq).ok_or_else(|| Error::Numerical {
        detail: "the lqsmc surface's sliding motion is not stable to working precision".to_string(),
    })?;
    let mut results: Vec<Option<(DVector<f64>, f64, usize)>> = Vec::with_capacity(starts);
    results.push(pb.minimise(&g_lq));
    if starts >= 2 {
        // Continuation: minimise for R·10⁻⁶, R·10⁻⁵, …, R, each from the previous minimiser.
        let mut g = g_lq.clone();
        let mut last = None;
        for e in (0..=6).rev() {
            let sub = Problem {
                r: r * 10f64.powi(-e),
                ..pb.clone()
            };
            if let Some(res) = sub.minimise(&g) {
                g = res.0.clone();
                last = Some(res);
            }
        }
        results.push(last.and_then(|res| pb.minimise(&res.0)));
    }
    let mut state = seed ^ 0x9e37_79b9_7f4a_7c15;
    let mut rnd = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let scale = pb.basis.tr_mul(&g_lq).norm().max(1e-300);
    for _ in 2..starts {
        let mut found = None;
        for _ in 0..100 {
            let th = DVector::from_fn(n - 1, |_, _| 0.3 * scale * rnd());
            let gr = &g_lq + &pb.basis * th;
            if pb.eval(&gr).is_some() {
                found = Some(gr);
                break;
            }
        }
        results.push(found.and_then(|gr| pb.minimise(&gr)));
    }
    let start_costs: Vec<f64> = results
        .iter()
        .map(|r| r.as_ref().map_or(f64::INFINITY, |x| x.1))
        .collect();
    let (g, _, iterations) = results
        .into_iter()
        .flatten()
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .ok_or_else(|| Error::Numerical {
            detail: "no start of the surface search stayed stable".to_string(),
        })?;
    // lqsmc's normalisation G T = [F | 1] is G B = 1 (T e_n = B): g already has it.
    let (cost, gradient, _) = pb.eval(&g).ok_or_else(|| Error::Numerical {
        detail: "the optimal surface's sliding motion is not stable to working precision".to_string(),
    })?;
    validate::finite_output("the surface G", g.iter())?;
    let stationarity = gradient.norm() * g.norm() / cost.max(f64::MIN_POSITIVE);
    Ok(LqrSurface {
        g,
        cost,
        gradient,
        stationarity,
        lqsmc_g: lq,
        lqsmc_cost: lq_cost,
        start_costs,
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::canonical::CanonicalForm;
    use crate::design::surface;
    use crate::testutil::{rnd, thesis};

    fn reduced_beam() -> (DMatrix<f64>, DVector<f64>) {
        (
            DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.02, 1.0]),
            DVector::from_column_slice(&[0.02, 0.0002]),
        )
    }

    /// `J` in the canonical coordinates of the module docs (the thesis's reduced problem): an independent
    /// formula for the same cost, `X₀ = I`.
    fn canonical_cost(a: &DMatrix<f64>, b: &DVector<f64>, q: &DMatrix<f64>, r: f64, g: &DVector<f64>) -> f64 {
        let cf = CanonicalForm::new(a, b).unwrap();
        let n = a.nrows();
        let m = n - 1;
        let gt = cf.t.tr_mul(g);
        let f = gt.rows(0, m) / gt[m];
        let (a11, a12) = (cf.a11(), cf.a12());
        let a21 = DVector::from_fn(m, |j, _| cf.aw[(m, j)]);
        let a22 = cf.aw[(m, m)];
        let t1 = cf.t.columns(0, m).into_owned();
        let ac = &a11 - &a12 * f.transpose();
        let mm = &t1 - b * f.transpose();
        let c = f.dot(&a12) + a22;
        let keq = a11.tr_mul(&f) + a21 - &f * c;
        let qf = mm.tr_mul(&(q * &mm)) + &keq * keq.transpose() * r;
        let tinv = cf.t.clone().try_inverse().unwrap();
        let xw = (&tinv * tinv.transpose()).view((0, 0), (m, m)).into_owned();
        let p = stein(&ac, &qf).unwrap();
        (&p * xw).trace()
    }

    /// `J` by simulating the sliding motion: `x(k+1) = A x + B u_eq`, `u_eq = −(GB)⁻¹ G A x`, from
    /// `x_s = (I − B G/(GB)) x₀` for `x₀ = e_i` (X₀ = I), summed.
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
    fn gradient_matches_central_differences_and_the_canonical_cost() {
        let (a, b) = thesis();
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, 10.0, 100.0]));
        let pb = Problem::new(&a, &b, &q, 3.0, &DMatrix::identity(3, 3)).unwrap();
        let g_lq = surface::lqsmc(&a, &surface::column(&b), &q, surface::Route::Canonical)
            .unwrap()
            .row();
        let th = DVector::from_column_slice(&[0.01, -0.02]);
        let (j, gr) = pb.eval_theta(&g_lq, &th).unwrap();
        let canon = canonical_cost(&a, &b, &q, 3.0, &(&g_lq + &pb.basis * &th));
        assert!((canon - j).abs() <= 1e-10 * j, "canonical {canon} vs {j}");
        for i in 0..2 {
            let h = 1e-6;
            let (mut tp, mut tm) = (th.clone(), th.clone());
            tp[i] += h;
            tm[i] -= h;
            let fd = (pb.eval_theta(&g_lq, &tp).unwrap().0 - pb.eval_theta(&g_lq, &tm).unwrap().0) / (2.0 * h);
            assert!(
                (fd - gr[i]).abs() <= 1e-6 * gr.norm(),
                "{i}: fd {fd} analytic {}",
                gr[i]
            );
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
        assert!(res.cost < res.lqsmc_cost);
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
            assert!(
                res.stationarity < 1e-7,
                "case {case}: stationarity {:e}",
                res.stationarity
            );
            assert!(res.cost <= res.lqsmc_cost * (1.0 + 1e-12));
            let canon = canonical_cost(&a, &b, &q, r, &res.g);
            assert!(
                (canon - res.cost).abs() <= 1e-9 * cf.cond * res.cost,
                "case {case}: {canon} vs {}",
                res.cost
            );
            let pb = Problem::new(&a, &b, &q, r, &DMatrix::identity(n, n)).unwrap();
            for _ in 0..20 {
                let d = DVector::from_fn(n - 1, |_, _| rnd(&mut seed) * 1e-3 * res.g.norm());
                if let Some((j, _)) = pb.eval_theta(&res.g, &d) {
                    assert!(
                        j >= res.cost * (1.0 - 1e-12),
                        "case {case}: a nearby surface costs {j} < {}",
                        res.cost
                    );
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
            let pi = DMatrix::identity(n, n) - &b * res.g.transpose();
            let bound = (&lqr.p * &pi * pi.transpose()).trace();
            assert!(
                res.cost >= bound * (1.0 - 1e-9),
                "case {case}: {} < bound {bound}",
                res.cost
            );
            tested += 1;
        }
        assert!(tested >= 20, "only {tested} cases");
    }

    #[test]
    fn bad_inputs_are_named() {
        let (a, b) = thesis();
        let q = DMatrix::identity(3, 3);
        assert!(lqr_surface(&a, &b, &q, -1.0, None, 4, 0)
            .unwrap_err()
            .to_string()
            .starts_with("R:"));
        assert!(lqr_surface(&a, &b, &q, f64::NAN, None, 4, 0)
            .unwrap_err()
            .to_string()
            .starts_with("R:"));
        assert!(lqr_surface(&a, &b, &q, 1.0, None, 0, 0)
            .unwrap_err()
            .to_string()
            .starts_with("starts:"));
        let x0 = &b * b.transpose();
        let e = lqr_surface(&a, &b, &q, 1.0, Some(&x0), 2, 0).unwrap_err();
        assert!(e.to_string().starts_with("X0:"), "{e}");
        let e = sliding_cost(&a, &b, &q, 1.0, &DVector::zeros(2), None).unwrap_err();
        assert!(e.to_string().starts_with("G:"), "{e}");
        let e = sliding_cost(&a, &b, &q, 1.0, &DVector::from_column_slice(&[2.0, -1.0, 0.0]), None).unwrap_err();
        assert!(e.to_string().starts_with("sliding surface G"), "{e}");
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
