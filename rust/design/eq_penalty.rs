//! Chapter 5, first direction: an LQR sliding surface that also penalises the equivalent control, for `m ≥ 1`
//! inputs.
//!
//! The thesis (Chapter 5) notes that continuous-time LQR surface design penalising the equivalent control
//! "is limited, because the cost function includes the G matrix". In discrete time the cost is an explicit
//! smooth function of the surface and can be minimised numerically, for any number of inputs.
//!
//! **The cost.** Normalise the surface `G` (`m x n`) to `G B = I_m`. During sliding (`s = 0`, Section 3.5) the
//! equivalent control `u_eq = −(GB)⁻¹ G A x = −aᵀ x`, `a = Aᵀ Gᵀ` (`n x m`), keeps `s(k+1) = 0`, and the state
//! moves by `A_s = (I − B G) A` (3.11). The cost over the sliding motion,
//! `J = E Σ_{k ≥ k_s} (xᵀ Q x + u_eqᵀ R u_eq)` (`R` an `m x m` weight; a number `r` means `r I_m`), is
//!
//! ```text
//! J(G) = tr(P X_s),   P = A_sᵀ P A_s + Q + a R aᵀ,   X_s = Π X₀ Πᵀ,   Π = I − B G,
//! ```
//!
//! for `ρ(A_s) < 1` (`+∞` otherwise). `J` depends on the surface only (its kernel): every `G` with the same
//! kernel normalises to the same `G` with `G B = I_m`. **Choice of the initial states:** the sliding motion
//! starts where an initial state of covariance `X₀` (default `I_n`) lands when moved along `range B` onto the
//! surface, `x(k_s) = Π x₀` (a reaching step moves the state along `range B`). For one input, in the
//! controller-canonical coordinates `x = T w` of Section 3.5.1 (`G T = [F | 1]`) that move changes only `w_n`,
//! so `E[w₁ w₁ᵀ] = E₁T⁻¹X₀T⁻ᵀE₁ᵀ` whatever the surface: `J` is the thesis's reduced problem
//! `w₁(k+1) = (A₁₁ − A₁₂F) w₁` with the state weight `(T₁ − BF)ᵀ Q (T₁ − BF)` plus `R K_eqᵀK_eq`,
//! `K_eq = F A₁₁ + A₂₁ − (F A₁₂ + A₂₂) F` — the tests compute it that way too. The free parameters are the
//! `m (n − m)` entries of `Θ` in `Gᵀ = G₀ᵀ + N Θ`, `N` (`n x (n − m)`) an orthonormal basis of `(range B)^⊥`
//! (every `G` with `G B = I_m` is of this form, and `Θ ↦ G` is one to one); the original coordinates are used
//! for the computation because the canonical ones are ill-conditioned where the sliding eigenvalues cluster
//! (on the beam `κ(T) ≈ 5·10⁴`).
//!
//! **The gradient** (as in output-feedback LQR, Levine & Athans 1970): with `S = A_s S A_sᵀ + X_s`,
//!
//! ```text
//! ∇_{Gᵀ} J = −2 A S A_sᵀ P B + 2 A S a R − 2 X₀ Πᵀ P B   (n x m),    ∇_Θ J = Nᵀ ∇_{Gᵀ} J.
//! ```
//!
//! **The minimisation**: damped Newton steps in `vec Θ` with a Hessian from central differences of the exact
//! gradient (its eigenvalues floored, so every step descends), an Armijo backtracking line search that rejects
//! every step leaving `ρ(A_s) < 1` (the barrier: `J = +∞` there), from several starts — the `lqsmc` surface
//! (the regular-form design for `m > 1`), a continuation in `R` from `10⁻⁶ R` up to `R` started there, and
//! seeded random stabilising perturbations of it — keeping the lowest cost. With `R = 0` the `lqsmc` surface
//! minimises `J` for every `X₀` (its Riccati solution is the least cost matrix of the reduced problem), so
//! `R → 0` recovers `lqsmc`.
//!
//! **What does not generalise.** With `m = n` inputs the sliding motion is `x = 0` and the surface has no free
//! parameter: [`sliding_cost`] refuses it (naming `A`), [`lqr_surface`] returns the `lqsmc` surface with
//! `J = 0`. `B` must have full column rank (dependent inputs leave `G B = I_m` unsatisfiable).

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use crate::design::riccati;
use crate::eig;
use crate::error::{Error, Result};
use crate::numeric::stein;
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
    /// `∇_G J` (`m x n`) at the normalised `G`, its rows projected onto `(range B)^⊥` (the directions that
    /// change the surface); zeros when the sliding motion is not stable.
    pub gradient: DMatrix<f64>,
    /// The surface (`m x n`) normalised to `G B = I_m`.
    pub g: DMatrix<f64>,
    /// `ρ(A_s)`, the spectral radius of the sliding motion.
    pub radius: f64,
}

/// The result of [`lqr_surface`].
#[derive(Clone, Debug)]
pub struct LqrSurface {
    /// The surface (`m x n`), normalised to `G B = I_m` (for one input `G T = [F | 1]`, like `lqsmc`'s).
    pub g: DMatrix<f64>,
    /// `J` at `G`.
    pub cost: f64,
    /// `∇_G J` (`m x n`, projected onto `(range B)^⊥`) at `G`.
    pub gradient: DMatrix<f64>,
    /// The stationarity measure `‖∇_G J‖ ‖G‖ / J` (Frobenius norms; `J` does not depend on the scale of `G`).
    pub stationarity: f64,
    /// The `lqsmc(A, B, Q)` surface the search starts from (`m x n`).
    pub lqsmc_g: DMatrix<f64>,
    /// `J` of the `lqsmc` surface (including its `u_eqᵀ R u_eq`).
    pub lqsmc_cost: f64,
    /// The final cost of every start, in the order lqsmc, continuation, random ones (`+∞` for a start that
    /// found no stabilising point).
    pub start_costs: Vec<f64>,
    /// Newton iterations of the winning start.
    pub iterations: usize,
}

/// Relative size of a column of `B`, after the earlier columns are reflected out, below which `B` is called
/// rank deficient.
const RANK_TOL: f64 = 1e-12;

/// An orthonormal basis of `(range B)^⊥` (`n x (n−m)`): the last `n − m` columns of the product of the `m`
/// Householder reflectors of the QR factorisation of `B` (for one input, the reflector that maps `b` to a
/// multiple of `e₁`).
///
/// # Errors
/// [`Error::Parameter`] naming `B` when it is zero or its columns are dependent to working precision.
fn complement_basis(b: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let (n, m) = b.shape();
    let scale = b.norm();
    let mut w = b.clone();
    let mut q: Option<DMatrix<f64>> = None;
    for j in 0..m {
        let xn = w.column(j).rows(j, n - j).norm();
        if !(xn > RANK_TOL * scale) {
            return Err(Error::parameter(
                "B",
                if m == 1 {
                    "is zero: the surface cannot be normalised to G B = 1".to_string()
                } else {
                    format!(
                        "its {m} columns are linearly dependent to working precision (column {j} lies in the span \
                         of the earlier ones): G B is singular for every surface G"
                    )
                },
            ));
        }
        let mut v = DVector::zeros(n);
        v.rows_mut(j, n - j).copy_from(&(w.column(j).rows(j, n - j) / xn));
        v[j] += if v[j] >= 0.0 { 1.0 } else { -1.0 };
        let vv = v.dot(&v);
        let p = DMatrix::identity(n, n) - &v * v.transpose() * (2.0 / vv);
        if j + 1 < m {
            w = &p * w;
        }
        q = Some(match q {
            None => p,
            Some(q) => q * p,
        });
    }
    let q = q.expect("B has at least one column");
    Ok(q.columns(m, n - m).into_owned())
}

/// The weight on the equivalent control: `r I_m` (a number) or an `m x m` matrix.
#[derive(Clone, Debug)]
enum Weight {
    Scalar(f64),
    Matrix(DMatrix<f64>),
}

impl Weight {
    /// `a R aᵀ` (`a` is `n x m`).
    fn quad(&self, a: &DMatrix<f64>) -> DMatrix<f64> {
        match self {
            Weight::Scalar(r) => a * a.transpose() * *r,
            Weight::Matrix(r) => a * (r * a.transpose()),
        }
    }

    /// `x R` scaled by `c` (`x` is `n x m`).
    fn right(&self, x: &DMatrix<f64>, c: f64) -> DMatrix<f64> {
        match self {
            Weight::Scalar(r) => x * (c * r),
            Weight::Matrix(r) => x * (r * c),
        }
    }

    fn scaled(&self, c: f64) -> Self {
        match self {
            Weight::Scalar(r) => Weight::Scalar(r * c),
            Weight::Matrix(r) => Weight::Matrix(r * c),
        }
    }
}

/// The problem in the original coordinates, with the surface held as `Gᵀ` (`n x m`).
#[derive(Clone)]
struct Problem {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: Weight,
    x0: DMatrix<f64>,
    /// Orthonormal basis of `(range B)^⊥`.
    basis: DMatrix<f64>,
}

impl Problem {
    fn new(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &Weight, x0: &DMatrix<f64>) -> Result<Self> {
        Self::with_basis(a, b, q, r, x0, complement_basis(b)?)
    }

    /// [`Problem::new`] with the basis of `(range B)^⊥` computed by the caller.
    fn with_basis(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        q: &DMatrix<f64>,
        r: &Weight,
        x0: &DMatrix<f64>,
        basis: DMatrix<f64>,
    ) -> Result<Self> {
        // Π x₀ = 0 only for x₀ in range B: X_s excites every direction of the sliding motion iff Nᵀ X₀ N > 0.
        let xn = basis.tr_mul(&(x0 * &basis));
        let ev = SymmetricEigen::new((&xn + xn.transpose()) * 0.5).eigenvalues;
        if !(ev.min() > 1e-12 * ev.amax()) {
            return Err(Error::weight(
                "X0",
                "the initial-state covariance must excite every direction of the sliding motion: its \
                 restriction to the complement of range B must be positive definite",
            ));
        }
        Ok(Problem {
            a: a.clone(),
            b: b.clone(),
            q: q.clone(),
            r: r.clone(),
            x0: x0.clone(),
            basis,
        })
    }

    /// The number of free parameters `m (n − m)`.
    fn dim(&self) -> usize {
        self.basis.ncols() * self.b.ncols()
    }

    /// `Gᵀ = G₀ᵀ + N Θ`, `θ = vec Θ` (column by column).
    fn at(&self, g0: &DMatrix<f64>, th: &DVector<f64>) -> DMatrix<f64> {
        let th = DMatrix::from_column_slice(self.basis.ncols(), self.b.ncols(), th.as_slice());
        g0 + &self.basis * th
    }

    /// `(J, ∇_{Gᵀ} J, ρ(A_s))` at a surface `Gᵀ` with `G B = I_m`, or `None` when the sliding motion is not
    /// stable (or its Lyapunov sums overflow).
    fn eval(&self, g: &DMatrix<f64>) -> Option<(f64, DMatrix<f64>, f64)> {
        let n = self.a.nrows();
        let a_row = self.a.tr_mul(g); // a = Aᵀ Gᵀ
        let a_s = &self.a - &self.b * a_row.transpose();
        let radius = eig::spectral_radius(&a_s).ok()?;
        if !(radius < 1.0) {
            return None;
        }
        let pi = DMatrix::identity(n, n) - &self.b * g.transpose();
        let xs = &pi * &self.x0 * pi.transpose();
        let qg = &self.q + self.r.quad(&a_row);
        let p = stein(&a_s, &qg)?;
        let s = stein(&a_s.transpose(), &xs)?;
        let cost = (&p * &xs).trace();
        let pb = &p * &self.b;
        let grad = (&self.a * (&s * a_s.tr_mul(&pb))) * -2.0 + self.r.right(&(&self.a * (&s * &a_row)), 2.0)
            - (&self.x0 * pi.tr_mul(&pb)) * 2.0;
        let grad = &self.basis * self.basis.tr_mul(&grad);
        if !(cost.is_finite() && grad.iter().all(|v| v.is_finite())) {
            return None;
        }
        Some((cost, grad, radius))
    }

    fn eval_theta(&self, g0: &DMatrix<f64>, th: &DVector<f64>) -> Option<(f64, DVector<f64>)> {
        let (j, grad, _) = self.eval(&self.at(g0, th))?;
        let gt = self.basis.tr_mul(&grad);
        Some((j, DVector::from_column_slice(gt.as_slice())))
    }

    /// The Hessian in `θ` by central differences of the exact gradient (one-sided where a side leaves stability).
    fn hessian(&self, g0: &DMatrix<f64>, th: &DVector<f64>, gr: &DVector<f64>) -> Option<DMatrix<f64>> {
        let m = th.len();
        let step = 1e-6 * self.at(g0, th).norm();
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

    /// Newton descent in `θ` from the surface `Gᵀ = g0` (`G B = I_m`); returns `(Gᵀ, J, iterations)`.
    fn minimise(&self, g0: &DMatrix<f64>) -> Option<(DMatrix<f64>, f64, usize)> {
        let m = self.dim();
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
                return Some((self.at(g0, &th), j, it));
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
                return Some((self.at(g0, &th), j, it));
            };
            th = tt;
            j = jt;
            gr = gt;
        }
        Some((self.at(g0, &th), j, MAX_ITERATIONS))
    }
}

/// `R`: `1 x 1` (a number `r ≥ 0`, meaning `r I_m`) or `m x m` symmetric positive semidefinite.
fn check_r(r: &DMatrix<f64>, m: usize) -> Result<Weight> {
    if r.shape() == (1, 1) {
        let r = r[(0, 0)];
        if !(r.is_finite() && r >= 0.0) {
            return Err(Error::parameter(
                "R",
                format!("the weight on the equivalent control must be a finite number >= 0, got {r}"),
            ));
        }
        return Ok(Weight::Scalar(r));
    }
    riccati::weight(
        "R",
        r,
        m,
        "a number, or m x m for the m inputs, columns of B",
        riccati::Definiteness::Semidefinite,
    )
    .map(Weight::Matrix)
}

fn check_x0(x0: Option<&DMatrix<f64>>, n: usize) -> Result<DMatrix<f64>> {
    match x0 {
        None => Ok(DMatrix::identity(n, n)),
        Some(x) => riccati::weight("X0", x, n, "the order of A", riccati::Definiteness::Semidefinite),
    }
}

/// `(n, m, Q, R, X₀)`, checked.
type Checked = (usize, usize, DMatrix<f64>, Weight, DMatrix<f64>);

/// Shared checks: `(n, m, Q, R, X₀)`.
fn check(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    x0: Option<&DMatrix<f64>>,
) -> Result<Checked> {
    let (n, m) = crate::design::regular::validate_inputs(a, b)?;
    let q = riccati::weight("Q", q, n, "the order of A", riccati::Definiteness::Semidefinite)?;
    let r = check_r(r, m)?;
    let x0 = check_x0(x0, n)?;
    Ok((n, m, q, r, x0))
}

/// `G B` (`m x m`) of a surface held as `Gᵀ`: for one input the dot product.
fn gb_of(gt: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    if b.ncols() == 1 {
        DMatrix::from_element(1, 1, gt.column(0).dot(&b.column(0)))
    } else {
        gt.tr_mul(b)
    }
}

/// `Gᵀ (G B)⁻ᵀ` (that is `(G B)⁻¹ G`, transposed), the surface normalised to `G B = I_m` (for one input a
/// division), or `None` if `G B` is singular.
fn normalised(gt: &DMatrix<f64>, gb: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    if gb.shape() == (1, 1) {
        return Some(gt / gb[(0, 0)]);
    }
    gb.clone().lu().solve(&gt.transpose()).map(|x| x.transpose())
}

/// The one call of this file into the surface designs: the surface of the public `lqsmc` (`m x n`) — its
/// default route (`Route::Auto`) for every `m`.
fn lqsmc_surface(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    Ok(crate::design::surface::lqsmc(a, b, q, crate::design::surface::Route::Auto)?.g)
}

/// The cost `J` of the surface `G` (`m x n`) and its gradient (module docs).
///
/// `R` is `1 x 1` (a number `r`, meaning `r I_m`) or `m x m`; `X0` is the covariance of the initial state
/// before it is moved along `range B` onto the surface (default `I`).
///
/// # Errors
/// Shapes and finiteness; [`Error::Weight`] for `Q`, an `m x m` `R` or `X0` not symmetric positive
/// semidefinite, or an `X0` that leaves a direction of the sliding motion unexcited; [`Error::Parameter`] for a
/// number `R < 0` or not finite, naming `B` for dependent columns, or naming `A` for `n = m` (no free
/// parameter); [`Error::Surface`] for `G B` singular.
pub fn sliding_cost(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    g: &DMatrix<f64>,
    x0: Option<&DMatrix<f64>>,
) -> Result<SlidingCost> {
    let (n, m, q, r, x0) = check(a, b, q, r, x0)?;
    validate::exact("G", g, m, n, "one row per input, one column per state")?;
    if n == m {
        return Err(Error::parameter(
            "A",
            format!(
                "with as many inputs as states (n = m = {n}) the sliding motion is x = 0: the surface has no free \
                 parameter"
            ),
        ));
    }
    // Dependent inputs make every G B singular: say so (naming B) before testing this G B.
    let basis = complement_basis(b)?;
    let (gb, _) = validate::surface_gb_matrix(g, b)?;
    let gb = DMatrix::from_row_slice(m, m, &gb);
    let g = normalised(&g.transpose(), &gb).ok_or_else(|| Error::Surface {
        detail: format!("G B ({m}x{m}) cannot be inverted"),
    })?;
    let pb = Problem::with_basis(a, b, &q, &r, &x0, basis)?;
    Ok(match pb.eval(&g) {
        Some((cost, gradient, radius)) => SlidingCost {
            cost,
            gradient: gradient.transpose(),
            g: g.transpose(),
            radius,
        },
        None => {
            let a_s = a - b * a.tr_mul(&g).transpose();
            SlidingCost {
                cost: f64::INFINITY,
                gradient: DMatrix::zeros(m, n),
                radius: eig::spectral_radius(&a_s).unwrap_or(f64::INFINITY),
                g: g.transpose(),
            }
        }
    })
}

/// Relative difference of two starts' costs below which [`lqr_surface`] counts them as equal (rounding).
const COST_TIE: f64 = 1e-12;

/// The surface (`m x n`) minimising `J = E Σ (xᵀ Q x + u_eqᵀ R u_eq)` over the sliding motion (module docs).
///
/// `starts` (1 to [`MAX_STARTS`]): the lqsmc surface, then the continuation in `R`, then `starts − 2` random
/// stabilising perturbations drawn from `seed`. For `n = m` the sliding motion is `x = 0`: the result is the
/// lqsmc surface with `J = 0`.
///
/// # Errors
/// Those of [`sliding_cost`] and of the `lqsmc` start ([`crate::design::surface::lqsmc`] on its default route);
/// [`Error::Parameter`] naming `starts`.
pub fn lqr_surface(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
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
    let (n, m, q, r, x0) = check(a, b, q, r, x0)?;
    let lq = lqsmc_surface(a, b, &q)?;
    if n == m {
        return Ok(LqrSurface {
            g: lq.clone(),
            cost: 0.0,
            gradient: DMatrix::zeros(m, n),
            stationarity: 0.0,
            lqsmc_g: lq,
            lqsmc_cost: 0.0,
            start_costs: vec![0.0],
            iterations: 0,
        });
    }
    let pb = Problem::new(a, b, &q, &r, &x0)?;
    let lqt = lq.transpose();
    let g_lq = normalised(&lqt, &gb_of(&lqt, b)).ok_or_else(|| Error::Numerical {
        detail: "the lqsmc surface has a singular G B".to_string(),
    })?;
    let (lq_cost, _, _) = pb.eval(&g_lq).ok_or_else(|| Error::Numerical {
        detail: "the lqsmc surface's sliding motion is not stable to working precision".to_string(),
    })?;
    let mut results: Vec<Option<(DMatrix<f64>, f64, usize)>> = Vec::with_capacity(starts);
    results.push(pb.minimise(&g_lq));
    if starts >= 2 {
        // Continuation: minimise for R·10⁻⁶, R·10⁻⁵, …, R, each from the previous minimiser.
        let mut g = g_lq.clone();
        let mut last = None;
        for e in (0..=6).rev() {
            let sub = Problem {
                r: pb.r.scaled(10f64.powi(-e)),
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
            let th = DVector::from_fn(pb.dim(), |_, _| 0.3 * scale * rnd());
            let gr = pb.at(&g_lq, &th);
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
    // The lowest cost wins; costs within COST_TIE of each other are equal to rounding (the cost comes from a
    // Stein solution), and of those the first start in order wins (lqsmc, the continuation, the random starts),
    // so that a rounding-level "improvement" found by a stalled search does not displace a converged one.
    let (g, _, iterations) = results
        .into_iter()
        .flatten()
        .fold(None, |best: Option<(DMatrix<f64>, f64, usize)>, x| match best {
            Some(b) if !(x.1 < b.1 - COST_TIE * b.1.abs()) => Some(b),
            _ => Some(x),
        })
        .ok_or_else(|| Error::Numerical {
            detail: "no start of the surface search stayed stable".to_string(),
        })?;
    // lqsmc's normalisation is G B = I_m (for one input G T = [F | 1], T e_n = B): g already has it.
    let (cost, gradient, _) = pb.eval(&g).ok_or_else(|| Error::Numerical {
        detail: "the optimal surface's sliding motion is not stable to working precision".to_string(),
    })?;
    validate::finite_output("the surface G", g.iter())?;
    let stationarity = gradient.norm() * g.norm() / cost.max(f64::MIN_POSITIVE);
    Ok(LqrSurface {
        g: g.transpose(),
        cost,
        gradient: gradient.transpose(),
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
    use crate::testutil::{rnd, thesis};

    fn col(b: &DVector<f64>) -> DMatrix<f64> {
        DMatrix::from_column_slice(b.len(), 1, b.as_slice())
    }

    fn row(g: &DVector<f64>) -> DMatrix<f64> {
        DMatrix::from_row_slice(1, g.len(), g.as_slice())
    }

    fn scalar(r: f64) -> DMatrix<f64> {
        DMatrix::from_element(1, 1, r)
    }

    fn thesis_m() -> (DMatrix<f64>, DMatrix<f64>) {
        let (a, b) = thesis();
        (a, col(&b))
    }

    fn reduced_beam() -> (DMatrix<f64>, DMatrix<f64>) {
        (
            DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.02, 1.0]),
            DMatrix::from_column_slice(2, 1, &[0.02, 0.0002]),
        )
    }

    /// A seeded random `(A, B)` of order `n` with `m` inputs, scaled to be mildly unstable.
    fn random_pair(n: usize, m: usize, seed: &mut u64) -> (DMatrix<f64>, DMatrix<f64>) {
        let a = DMatrix::from_fn(n, n, |_, _| rnd(seed) / (n as f64).sqrt() * 1.2);
        let b = DMatrix::from_fn(n, m, |_, _| rnd(seed));
        (a, b)
    }

    /// `J` in the canonical coordinates of the module docs (the thesis's reduced problem, one input): an
    /// independent formula for the same cost, `X₀ = I`.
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
    /// `x_s = (I − B (GB)⁻¹ G) x₀` for `x₀ = e_i` (X₀ = I), summed; `G` is `m x n`, `R` `m x m`.
    fn simulated_cost(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>, g: &DMatrix<f64>) -> f64 {
        let n = a.nrows();
        let gb_inv = (g * b).try_inverse().unwrap();
        let mut total = 0.0;
        for i in 0..n {
            let mut x = DVector::zeros(n);
            x[i] = 1.0;
            x -= b * (&gb_inv * (g * &x));
            for _ in 0..200_000 {
                let u = -(&gb_inv * (g * (a * &x)));
                total += x.dot(&(q * &x)) + u.dot(&(r * &u));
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
        let (a, b) = thesis_m();
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, 10.0, 100.0]));
        let pb = Problem::new(&a, &b, &q, &Weight::Scalar(3.0), &DMatrix::identity(3, 3)).unwrap();
        let g_lq = lqsmc_surface(&a, &b, &q).unwrap().transpose();
        let th = DVector::from_column_slice(&[0.01, -0.02]);
        let (j, gr) = pb.eval_theta(&g_lq, &th).unwrap();
        let canon = canonical_cost(
            &a,
            &b.column(0).into_owned(),
            &q,
            3.0,
            &pb.at(&g_lq, &th).column(0).into_owned(),
        );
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
    fn gradient_matches_central_differences_for_several_inputs() {
        // m = 2 and 3, a matrix R and an X₀ other than I: every entry of ∇_Θ J against central differences.
        let mut seed = 11u64;
        let mut tested = 0;
        for case in 0..12 {
            let m = 2 + case % 2;
            let n = m + 2 + case % 3;
            let (a, b) = random_pair(n, m, &mut seed);
            let q = DMatrix::from_diagonal(&DVector::from_fn(n, |_, _| 0.5 + rnd(&mut seed).abs()));
            let l = DMatrix::from_fn(m, m, |_, _| rnd(&mut seed));
            let r = &l * l.transpose() + DMatrix::identity(m, m) * 0.1;
            let lx = DMatrix::from_fn(n, n, |_, _| rnd(&mut seed));
            let x0 = &lx * lx.transpose() + DMatrix::identity(n, n);
            let Ok(g_lq) = lqsmc_surface(&a, &b, &q) else { continue };
            let pb = Problem::new(&a, &b, &q, &Weight::Matrix(r.clone()), &x0).unwrap();
            let g0 = g_lq.transpose();
            let th = DVector::from_fn(pb.dim(), |_, _| 1e-3 * rnd(&mut seed));
            let Some((j, gr)) = pb.eval_theta(&g0, &th) else {
                continue;
            };
            for i in 0..pb.dim() {
                let h = 1e-6 * g0.norm();
                let (mut tp, mut tm) = (th.clone(), th.clone());
                tp[i] += h;
                tm[i] -= h;
                let fd = (pb.eval_theta(&g0, &tp).unwrap().0 - pb.eval_theta(&g0, &tm).unwrap().0) / (2.0 * h);
                assert!(
                    (fd - gr[i]).abs() <= 1e-5 * gr.norm() + 1e-9 * j,
                    "case {case} ({n}, {m}) entry {i}: fd {fd} analytic {}",
                    gr[i]
                );
            }
            tested += 1;
        }
        assert!(tested >= 8, "only {tested} cases");
    }

    #[test]
    fn complement_basis_is_orthonormal_and_orthogonal_to_range_b() {
        let mut seed = 3u64;
        for (n, m) in [(2, 1), (4, 1), (3, 2), (5, 2), (6, 3), (7, 3)] {
            let (_, b) = random_pair(n, m, &mut seed);
            let nb = complement_basis(&b).unwrap();
            assert_eq!(nb.shape(), (n, n - m));
            assert!((nb.tr_mul(&nb) - DMatrix::identity(n - m, n - m)).amax() < 1e-14);
            assert!(nb.tr_mul(&b).amax() < 1e-14 * b.amax());
        }
        let b = DMatrix::from_column_slice(3, 2, &[1.0, 2.0, 3.0, 2.0, 4.0, 6.0]);
        let e = complement_basis(&b).unwrap_err().to_string();
        assert!(e.starts_with("B:") && e.contains("linearly dependent"), "{e}");
    }

    #[test]
    fn r_zero_recovers_lqsmc() {
        let (a, b) = thesis_m();
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, 10.0, 100.0]));
        let res = lqr_surface(&a, &b, &q, &scalar(0.0), None, 4, 1).unwrap();
        let rel = (&res.g - &res.lqsmc_g).norm() / res.lqsmc_g.norm();
        assert!(rel < 1e-7, "{rel:e}");
        assert!((res.cost - res.lqsmc_cost).abs() <= 1e-12 * res.cost);
    }

    #[test]
    fn r_zero_recovers_the_regular_form_lqsmc_for_several_inputs() {
        let mut seed = 21u64;
        let mut tested = 0;
        for case in 0..10 {
            let m = 2 + case % 2;
            let n = m + 1 + case % 3;
            let (a, b) = random_pair(n, m, &mut seed);
            let q = DMatrix::from_diagonal(&DVector::from_fn(n, |_, _| 0.5 + rnd(&mut seed).abs()));
            let Ok(res) = lqr_surface(&a, &b, &q, &DMatrix::zeros(m, m), None, 3, case as u64) else {
                continue;
            };
            let gb = &res.g * &b;
            assert!((gb - DMatrix::identity(m, m)).amax() < 1e-10, "case {case}");
            let rel = (&res.g - &res.lqsmc_g).norm() / res.lqsmc_g.norm();
            assert!(rel < 1e-6, "case {case}: {rel:e}");
            assert!(res.cost <= res.lqsmc_cost * (1.0 + 1e-12));
            assert!(res.lqsmc_cost <= res.cost * (1.0 + 1e-9));
            tested += 1;
        }
        assert!(tested >= 7, "only {tested} cases");
    }

    #[test]
    fn cost_equals_a_long_simulation_of_the_sliding_motion() {
        let (a, b) = reduced_beam();
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&[5.0, 100.0]));
        let r = scalar(1e-4);
        let res = lqr_surface(&a, &b, &q, &r, None, 3, 2).unwrap();
        let sim = simulated_cost(&a, &b, &q, &r, &res.g);
        assert!((sim - res.cost).abs() <= 1e-8 * res.cost, "sim {sim} J {}", res.cost);
        let sim_lq = simulated_cost(&a, &b, &q, &r, &res.lqsmc_g);
        assert!((sim_lq - res.lqsmc_cost).abs() <= 1e-8 * sim_lq);
        assert!(res.cost < res.lqsmc_cost);
    }

    #[test]
    fn cost_equals_a_long_simulation_for_several_inputs() {
        // A stable A (so the sliding motion decays fast), m = 2 and 3, a matrix R; and a number R = r·I.
        let mut seed = 8u64;
        for (n, m) in [(4, 2), (5, 3), (3, 2)] {
            let (a, b) = random_pair(n, m, &mut seed);
            let a = a * 0.6;
            let q = DMatrix::from_diagonal(&DVector::from_fn(n, |_, _| 0.5 + rnd(&mut seed).abs()));
            let l = DMatrix::from_fn(m, m, |_, _| rnd(&mut seed));
            let r = &l * l.transpose() + DMatrix::identity(m, m) * 0.2;
            let res = lqr_surface(&a, &b, &q, &r, None, 3, 5).unwrap();
            let sim = simulated_cost(&a, &b, &q, &r, &res.g);
            assert!(
                (sim - res.cost).abs() <= 1e-8 * res.cost,
                "({n}, {m}): sim {sim} J {}",
                res.cost
            );
            let c = sliding_cost(&a, &b, &q, &scalar(0.7), &res.lqsmc_g, None).unwrap();
            let sim = simulated_cost(&a, &b, &q, &(DMatrix::identity(m, m) * 0.7), &res.lqsmc_g);
            assert!(
                (sim - c.cost).abs() <= 1e-8 * c.cost,
                "({n}, {m}): sim {sim} J {}",
                c.cost
            );
        }
    }

    #[test]
    fn sliding_cost_does_not_depend_on_the_scale_or_mixing_of_g() {
        // J depends on ker G only: M G (M invertible) has the same normalised surface and cost.
        let mut seed = 4u64;
        let (a, b) = random_pair(5, 2, &mut seed);
        let a = a * 0.7;
        let q = DMatrix::identity(5, 5);
        let g = lqsmc_surface(&a, &b, &q).unwrap();
        let mix = DMatrix::from_row_slice(2, 2, &[2.0, -1.0, 0.5, 3.0]);
        let c1 = sliding_cost(&a, &b, &q, &scalar(0.5), &g, None).unwrap();
        let c2 = sliding_cost(&a, &b, &q, &scalar(0.5), &(&mix * &g), None).unwrap();
        assert!(
            (c1.cost - c2.cost).abs() <= 1e-12 * c1.cost,
            "{} vs {} radius {}",
            c1.cost,
            c2.cost,
            c1.radius
        );
        assert!((&c1.g - &c2.g).amax() <= 1e-12 * c1.g.amax());
        assert!((&c1.g * &b - DMatrix::identity(2, 2)).amax() < 1e-12);
        // the gradient's rows are orthogonal to range B
        assert!((&c1.gradient * &b).amax() <= 1e-12 * c1.gradient.amax());
    }

    #[test]
    fn optimum_is_stationary_and_beats_nearby_surfaces_and_is_above_the_lqr_bound() {
        let mut seed = 5u64;
        let mut tested = [0usize; 3];
        for case in 0..60 {
            let m = 1 + case % 3;
            let n = m + 1 + (case / 3) % 3;
            let (a, b) = random_pair(n, m, &mut seed);
            let mut cond = 1.0;
            if m == 1 {
                let Ok(cf) = CanonicalForm::new(&a, &b.column(0).into_owned()) else {
                    continue;
                };
                if cf.cond > 1e4 {
                    continue;
                }
                cond = cf.cond;
            }
            let q = DMatrix::from_diagonal(&DVector::from_fn(n, |_, _| 0.5 + rnd(&mut seed).abs()));
            let r = 0.1 + rnd(&mut seed).abs();
            let res = lqr_surface(&a, &b, &q, &scalar(r), None, 4, case as u64).unwrap();
            assert!(
                res.stationarity < 1e-7,
                "case {case} ({n}, {m}): stationarity {:e}",
                res.stationarity
            );
            assert!(res.cost <= res.lqsmc_cost * (1.0 + 1e-12));
            if m == 1 {
                let canon = canonical_cost(&a, &b.column(0).into_owned(), &q, r, &res.g.row(0).transpose());
                assert!(
                    (canon - res.cost).abs() <= 1e-9 * cond * res.cost,
                    "case {case}: {canon} vs {}",
                    res.cost
                );
            }
            let pb = Problem::new(&a, &b, &q, &Weight::Scalar(r), &DMatrix::identity(n, n)).unwrap();
            let gt = res.g.transpose();
            for _ in 0..20 {
                let d = DVector::from_fn(pb.dim(), |_, _| rnd(&mut seed) * 1e-3 * res.g.norm());
                if let Some((j, _)) = pb.eval_theta(&gt, &d) {
                    assert!(
                        j >= res.cost * (1.0 - 1e-12),
                        "case {case}: a nearby surface costs {j} < {}",
                        res.cost
                    );
                }
            }
            // Lower bound: no input sequence, u_eq included, costs less than the full-state LQR from x(k_s).
            let lqr = riccati::dlqr(&a, &b, &q, &(DMatrix::identity(m, m) * r)).unwrap();
            let pi = DMatrix::identity(n, n) - &b * &res.g;
            let bound = (&lqr.p * &pi * pi.transpose()).trace();
            assert!(
                res.cost >= bound * (1.0 - 1e-9),
                "case {case}: {} < bound {bound}",
                res.cost
            );
            tested[m - 1] += 1;
        }
        assert!(tested.iter().all(|t| *t >= 8), "cases per m: {tested:?}");
    }

    #[test]
    fn bad_inputs_are_named() {
        let (a, b) = thesis_m();
        let q = DMatrix::identity(3, 3);
        assert!(lqr_surface(&a, &b, &q, &scalar(-1.0), None, 4, 0)
            .unwrap_err()
            .to_string()
            .starts_with("R:"));
        assert!(lqr_surface(&a, &b, &q, &scalar(f64::NAN), None, 4, 0)
            .unwrap_err()
            .to_string()
            .starts_with("R:"));
        assert!(lqr_surface(&a, &b, &q, &scalar(1.0), None, 0, 0)
            .unwrap_err()
            .to_string()
            .starts_with("starts:"));
        let x0 = &b * b.transpose();
        let e = lqr_surface(&a, &b, &q, &scalar(1.0), Some(&x0), 2, 0).unwrap_err();
        assert!(e.to_string().starts_with("X0:"), "{e}");
        let e = sliding_cost(&a, &b, &q, &scalar(1.0), &DMatrix::zeros(1, 2), None).unwrap_err();
        assert!(e.to_string().starts_with("G:"), "{e}");
        let e = sliding_cost(
            &a,
            &b,
            &q,
            &scalar(1.0),
            &row(&DVector::from_column_slice(&[2.0, -1.0, 0.0])),
            None,
        )
        .unwrap_err();
        assert!(e.to_string().starts_with("sliding surface G"), "{e}");
        // several inputs: R of the wrong order, a non-PSD R, dependent columns of B, n = m, a singular G B
        let b2 = DMatrix::from_column_slice(3, 2, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        let e = lqr_surface(&a, &b2, &q, &DMatrix::identity(3, 3), None, 2, 0).unwrap_err();
        assert!(e.to_string().starts_with("R:"), "{e}");
        let e = lqr_surface(&a, &b2, &q, &(-DMatrix::identity(2, 2)), None, 2, 0).unwrap_err();
        assert!(
            e.to_string().starts_with("R:") && e.to_string().contains("semidefinite"),
            "{e}"
        );
        let dep = DMatrix::from_column_slice(3, 2, &[1.0, 2.0, 3.0, 2.0, 4.0, 6.0]);
        let g = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        let e = sliding_cost(&a, &dep, &q, &scalar(1.0), &g, None)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("B:") && e.contains("linearly dependent"), "{e}");
        let e = sliding_cost(
            &a,
            &b2,
            &q,
            &scalar(1.0),
            &DMatrix::from_row_slice(2, 3, &[1.0, 1.0, 0.0, 1.0, 1.0, 0.0]),
            None,
        )
        .unwrap_err();
        assert!(e.to_string().starts_with("sliding surface G"), "{e}");
        let e = sliding_cost(
            &a,
            &DMatrix::identity(3, 3),
            &q,
            &scalar(1.0),
            &DMatrix::identity(3, 3),
            None,
        )
        .unwrap_err();
        assert!(
            e.to_string().starts_with("A:") && e.to_string().contains("n = m = 3"),
            "{e}"
        );
        let sq = lqr_surface(
            &(a.clone() * 0.5),
            &DMatrix::identity(3, 3),
            &q,
            &scalar(1.0),
            None,
            2,
            0,
        )
        .unwrap();
        assert!(
            sq.cost == 0.0 && (&sq.g - DMatrix::identity(3, 3)).amax() < 1e-12,
            "{sq:?}"
        );
    }

    #[test]
    fn unstable_surface_costs_infinity() {
        let (a, b) = reduced_beam();
        let q = DMatrix::identity(2, 2);
        let cf = CanonicalForm::new(&a, &b.column(0).into_owned()).unwrap();
        let g = cf.surface_from_f(&[-3.0]).unwrap();
        let c = sliding_cost(&a, &b, &q, &scalar(1.0), &row(&g), None).unwrap();
        assert!(c.cost.is_infinite() && c.radius >= 1.0, "{c:?}");
    }
}
