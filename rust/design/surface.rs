//! The two sliding-hyperplane designs of Section 3.5, `place_g` (3.5.1) and `lqsmc` (3.5.2), for `m ≥ 1` inputs:
//! one path, with the coordinates the reduced problem is solved in as a strategy ([`Route`]).
//!
//! A surface `s = G x` (`G` of shape `m x n`, normalised to `G B = I_m`) slides on `ker G`; its sliding motion
//! is a state-feedback problem of order `n - m`, solved in one of two coordinate systems:
//!
//! - [`Route::Regular`], the orthogonal regular form of [`crate::design::regular`] (any `m`): with `z = T_r x`,
//!   `T_r B = [0; B₂]` and `G = B₂⁻¹ [M  I] T_r`, the sliding motion is `z₁(k+1) = (A₁₁ - A₁₂ M) z₁(k)`.
//!   `place_g`: `M` places its `n - m` eigenvalues (Ackermann's formula for one input and a repeated pole, the
//!   robust placement of [`crate::design::place`] otherwise). `lqsmc`: with `Q_z = T_r Q T_rᵀ` partitioned
//!   after `n - m` rows, `Q₂₂ ≻ 0`, `Â = A₁₁ - A₁₂ Q₂₂⁻¹ Q₂₁`, `Q̂ = Q₁₁ - Q₁₂ Q₂₂⁻¹ Q₂₁`,
//!   `K = dlqr(Â, A₁₂, Q̂, Q₂₂)` and `M = K + Q₂₂⁻¹ Q₂₁`.
//! - [`Route::Canonical`], the controller-canonical form of the thesis's appendix routines `place_g.m` and
//!   `lqsmc.m` (one input only; see [`crate::design::canonical`]): `G = [F | 1] T⁻¹` with `F` from Ackermann's
//!   formula on `(A₁₁, A₁₂)` of the companion matrix, or from the same LQ formulas on `TᵀQT`.
//!
//! For one input both routes design the same surface (the sliding poles fix it, and so does the LQ optimum;
//! both normalise `G B = 1`); they differ in the digits they keep. [`Route::Auto`] (the default) chooses from the
//! routes' own error estimates, row by row in a batch:
//!
//! 1. `m > 1`: the regular route (the only one).
//! 2. `m = 1`: the regular route first (the more accurate one on most pairs of a seeded collection of 2016
//!    against 50-digit references, `benches/accuracy.py --collection`: 10x worse than the canonical route on
//!    114 `place_g` and 190 `lqsmc` designs, 10x better on 578 and 1143); its surface stands when its estimate
//!    is at most [`REGULAR_ACCEPT`]. Otherwise the canonical route too, and of the two surfaces: for
//!    `place_g` the one whose sliding motion, computed a posteriori from `G` itself (on `ker G`), is nearer the
//!    poles asked (the estimates are bounds, and on that collection they pointed to the worse route more often
//!    than the residual), unless only one route's estimate is within [`ACCURACY_LIMIT`]; for `lqsmc` the one with the smaller estimate (the regular one on a tie). A route
//!    that fails leaves the other's result (the regular one only within [`ACCURACY_LIMIT`]); otherwise the
//!    canonical route's error.
//!
//! **Error estimates** (relative, of the quantity the design fixes: the sliding poles for `place_g`, the
//! surface for `lqsmc`), from the conditioning of the problem and of the coordinates it is solved in:
//!
//! - regular `place_g`: `eps κ₂(X) (‖A₁₁‖ + ‖A₁₂‖‖M‖ + ρ) / ν + eps κ₂(B)`, `X` the unit eigenvectors of the
//!   sliding motion, `ρ` the rounding of `G` itself ([`RegularForm::surface_rounding`]; poles whose `eps ρ`
//!   exceeds the size of the sliding matrix are refused);
//! - regular `lqsmc`: `eps (κ₂(B) + ‖W‖ (‖Q̂‖ + ‖Â‖²‖P‖) / ‖P‖ + 1/μ)`, `W = A_clᵀ W A_cl + I` for the optimal
//!   sliding motion `A_cl`, `P` the reduced Riccati solution, `μ` the PBH measure of the regular form;
//! - canonical `place_g`: the canonical sliding motion is the companion matrix of `p(λ) = ∏(λ - λᵢ)`, whose
//!   coefficients are `F`. Solving `G T = [F | 1]` perturbs them (in exact coordinates) by
//!   `|δFⱼ| <= δ (1 + |Fⱼ|)`, `δ = eps κ₁(T) ‖[F 1]‖₁`, which moves a root of multiplicity `k` by
//!   `(Σⱼ |δFⱼ| |λ|ʲ / ∏_{μ ≠ λ} |λ - μ|)^(1/k)` (no eigenvector is formed: `O(n²)`). (The componentwise
//!   backward error `n eps |G| |T|` in place of `δ` is tighter, but fell short of the error measured against
//!   50 digits by more than 10x on 34 of 250 seeded pairs; this bound on none.)
//! - canonical `lqsmc`: `eps (κ₁(T) (1 + ‖W‖)^(1/2) + 1/μ_s)`, `W` as above for the canonical sliding motion and
//!   `μ_s` the staircase measure. (`‖W‖` in the companion coordinates overstates the amplification by the
//!   coordinates' own conditioning; on a seeded collection of 150 random, graded and nearly uncontrollable
//!   pairs the square root kept the estimate above the error measured against 50 digits on every case, by a
//!   factor 40 at the median.)
//!
//! For a repeated pole (a Jordan block of the sliding motion with one input) the `place_g` estimates measure the
//! coefficients of its factor `(λ - λ₀)ᵏ`, which the design fixes: the eigenvalues of a Jordan block move by the
//! `k`-th root of any rounding of `G`, however it is computed.
//!
//! Every surface is checked in the original coordinates before it is returned: `‖G B - I‖_max` enters the
//! estimate (a surface whose `G B` is not `I` to about 6 digits warns). [`ACCURACY_LIMIT`] is where a design
//! warns (`AccuracyWarning` in Python).

use std::sync::OnceLock;

use nalgebra::allocator::Allocator;
use nalgebra::{Complex, Const, DMatrix, DVector, DefaultAllocator, Dim, DimMin, Dyn, OMatrix, SMatrix, U1};
use rayon::prelude::*;

use crate::design::acker::acker_unchecked;
use crate::design::canonical::CanonicalForm;
use crate::design::place::robust_place;
use crate::design::regular::{validate_inputs, RegularForm};
use crate::design::riccati::{self, Definiteness};
use crate::error::{Error, Result};
use crate::numeric;
use crate::poly;
use crate::validate;

/// The coordinates a surface design solves its reduced problem in (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Route {
    /// The route with the smaller error estimate (the regular one for `m > 1`).
    #[default]
    Auto,
    /// The orthogonal regular form, any `m`.
    Regular,
    /// The controller-canonical form of the appendix routines, `m = 1` only.
    Canonical,
}

impl Route {
    /// The route named `"auto"`, `"regular"` or `"canonical"`; `arg` names the argument in the error.
    ///
    /// # Errors
    /// [`Error::Parameter`] for any other name.
    pub fn parse(arg: &str, name: &str) -> Result<Route> {
        match name {
            "auto" => Ok(Route::Auto),
            "regular" => Ok(Route::Regular),
            "canonical" => Ok(Route::Canonical),
            other => Err(Error::parameter(
                arg,
                format!("must be one of 'auto', 'regular', 'canonical', got {other:?}"),
            )),
        }
    }

    /// The name [`Route::parse`] reads.
    pub fn name(self) -> &'static str {
        match self {
            Route::Auto => "auto",
            Route::Regular => "regular",
            Route::Canonical => "canonical",
        }
    }
}

/// Estimated relative error above which a design warns (Python's `AccuracyWarning`): fewer than about 6 digits.
pub const ACCURACY_LIMIT: f64 = 1e-6;
/// Estimated relative error at or below which [`Route::Auto`] keeps the regular route's surface without
/// computing the canonical route (one input).
pub const REGULAR_ACCEPT: f64 = 1e-9;
/// Relative size `Q₂₂ / ‖Q‖` (the smallest eigenvalue of the corner `Q₂₂` in the route's coordinates, `Q`
/// scaled to unit size) at or below which `lqsmc` refuses the weight.
pub const Q22_TOL: f64 = 1e-12;

/// A designed surface.
#[derive(Clone, Debug)]
pub struct Surface {
    /// `G` (`m x n`), `G B = I_m`.
    pub g: DMatrix<f64>,
    /// Estimated relative error of the design (module docs).
    pub error_estimate: f64,
    /// The route that designed it ([`Route::Regular`] or [`Route::Canonical`]).
    pub route: Route,
}

impl Surface {
    /// The first row of `G` as a vector: the surface of a single-input design.
    pub fn row(&self) -> DVector<f64> {
        DVector::from_iterator(self.g.ncols(), self.g.row(0).iter().copied())
    }
}

/// One result per row of a batch.
pub type Rows = Vec<Result<Surface>>;

/// The single-input matrix `B` (`n x 1`) of a column vector.
pub fn column(b: &DVector<f64>) -> DMatrix<f64> {
    DMatrix::from_column_slice(b.len(), 1, b.as_slice())
}

/// Validates `A` (`n x n`) and `B` (`n x m`, `1 ≤ m ≤ n`), both finite; returns `(n, m)`. A single column is
/// measured as a vector (its length against the order of `A`).
///
/// # Errors
/// [`Error::Shape`] naming `A` or `B`; [`Error::NonFinite`].
pub fn inputs(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<(usize, usize)> {
    if b.ncols() == 1 {
        let n = validate::square("A", a)?;
        validate::slice_len("B", b.as_slice(), n, "the order of A")?;
    }
    validate_inputs(a, b)
}

/// What the routes of one plant share: the forms they need, computed once (per call or per batch).
///
/// The form of the route at once ([`Route::Auto`]: the regular form, which every row tries first); the canonical
/// form on [`Route::Auto`] only when a row first needs it (or the regular form is refused). Both are
/// deterministic, so a row's arithmetic is the same whether it is designed alone or in a batch, on any thread.
pub struct Plan<'a> {
    a: &'a DMatrix<f64>,
    b: &'a DMatrix<f64>,
    n: usize,
    m: usize,
    route: Route,
    canonical: OnceLock<Result<CanonicalForm>>,
    regular: OnceLock<Result<RegularForm>>,
}

impl<'a> Plan<'a> {
    /// Validates `(A, B)` and computes the forms `route` needs.
    ///
    /// # Errors
    /// Shapes and finiteness of `A` and `B`; [`Error::Parameter`] naming `method` for [`Route::Canonical`] with
    /// `m > 1`, or naming `B` for dependent columns; [`Error::NotControllable`] (on [`Route::Auto`] when both
    /// routes refuse the pair: the canonical route's error).
    pub fn new(a: &'a DMatrix<f64>, b: &'a DMatrix<f64>, route: Route) -> Result<Plan<'a>> {
        let (n, m) = inputs(a, b)?;
        let route = match (route, m) {
            (Route::Canonical, m) if m > 1 => {
                return Err(Error::parameter(
                    "method",
                    format!(
                        "'canonical' (the controller-canonical form of Section 3.5.1) is a single-input route and B \
                         has m = {m} inputs; use 'regular' (or 'auto')"
                    ),
                ))
            }
            (Route::Auto, m) if m > 1 => Route::Regular,
            (r, _) => r,
        };
        let plan = Plan {
            a,
            b,
            n,
            m,
            route,
            canonical: OnceLock::new(),
            regular: OnceLock::new(),
        };
        match route {
            Route::Regular => {
                plan.regular.set(Ok(RegularForm::new(a, b)?)).ok();
            }
            Route::Canonical => {
                plan.canonical
                    .set(Ok(CanonicalForm::new(a, &b.column(0).into_owned())?))
                    .ok();
            }
            Route::Auto => {
                if plan.regular().is_err() {
                    // The regular form is refused: the canonical route must carry every row (its error when
                    // both refuse the pair).
                    if let Err(e) = plan.canonical_form() {
                        return Err(e.clone());
                    }
                }
            }
        }
        Ok(plan)
    }

    /// The route rows are designed by (`Auto` resolved to `Regular` for `m > 1`).
    pub fn route(&self) -> Route {
        self.route
    }

    fn regular(&self) -> &Result<RegularForm> {
        self.regular.get_or_init(|| RegularForm::new(self.a, self.b))
    }

    fn canonical_form(&self) -> &Result<CanonicalForm> {
        self.canonical
            .get_or_init(|| CanonicalForm::new(self.a, &self.b.column(0).into_owned()))
    }

    fn canonical(&self) -> Result<&CanonicalForm> {
        if self.m > 1 {
            return Err(Error::Numerical {
                detail: "the canonical form is a single-input form".to_string(),
            });
        }
        self.canonical_form().as_ref().map_err(Clone::clone)
    }

    /// The `route`'s rule of the module docs, given the two routes' row designs.
    ///
    /// `residual`, when given, measures a surface a posteriori (`place_g`: the pole error of its sliding motion on
    /// `ker G`, from `G` itself); where both routes designed one, the smaller residual wins instead of the
    /// smaller estimate, unless only one of the two estimates is within [`ACCURACY_LIMIT`] (that one wins).
    fn choose(
        &self,
        canonical: impl FnOnce(&CanonicalForm) -> Result<Surface>,
        regular: impl FnOnce(&RegularForm) -> Result<Surface>,
        residual: Option<&dyn Fn(&Surface) -> f64>,
    ) -> Result<Surface> {
        let s = match self.route {
            Route::Regular => regular(self.regular().as_ref().map_err(Clone::clone)?)?,
            Route::Canonical => canonical(self.canonical()?)?,
            Route::Auto => {
                let r = self.regular().as_ref().map_err(Clone::clone).and_then(regular);
                if let Ok(s) = &r {
                    if s.error_estimate <= REGULAR_ACCEPT {
                        return r;
                    }
                }
                let c = self.canonical().and_then(canonical);
                match (c, r) {
                    (Ok(c), Ok(r)) => {
                        // A surface whose estimate promises about 6 digits is not traded for one whose estimate
                        // does not (that would turn a quiet design into a warning).
                        let (quiet_c, quiet_r) =
                            (c.error_estimate <= ACCURACY_LIMIT, r.error_estimate <= ACCURACY_LIMIT);
                        // The residuals (two eigenproblems) only where the estimates leave the choice open.
                        let canonical_wins = match residual.filter(|_| quiet_c == quiet_r).map(|f| (f(&c), f(&r))) {
                            _ if quiet_c != quiet_r => quiet_c,
                            Some((rc, rr)) if rc.is_finite() && rr.is_finite() => rc < rr,
                            _ => c.error_estimate < r.error_estimate,
                        };
                        if canonical_wins {
                            c
                        } else {
                            r
                        }
                    }
                    (Ok(c), Err(_)) => c,
                    // The canonical route failed: the regular surface only where it keeps about 6 digits (an
                    // error beats a surface that would only warn).
                    (Err(e), Ok(r)) => {
                        if r.error_estimate <= ACCURACY_LIMIT {
                            r
                        } else {
                            return Err(e);
                        }
                    }
                    (Err(e), Err(_)) => return Err(e),
                }
            }
        };
        Ok(s)
    }

    /// `place_g` for one pole set (`n - m` poles).
    ///
    /// # Errors
    /// [`Error::Poles`] for a wrong count, a lonely complex pole, or (regular route) a pole repeated more than
    /// `rank A₁₂` times; [`Error::Numerical`] when no well-conditioned placement exists.
    pub fn place_g(&self, poles: &[Complex<f64>]) -> Result<Surface> {
        check_pole_count(self.n, self.m, poles.len())?;
        let coeffs = poly::from_roots("poles", poles)?;
        let residual = |s: &Surface| sliding_pole_residual(self.a, self.b, &s.g, poles);
        let s = self.choose(
            |cf| place_g_canonical_estimated(cf, &coeffs, poles),
            |rf| place_g_with(rf, poles, &coeffs),
            Some(&residual),
        )?;
        self.checked(s)
    }

    /// `lqsmc` for one weight `Q` (`n x n`).
    ///
    /// # Errors
    /// [`Error::Weight`] for `Q` not symmetric positive semidefinite or a corner `Q₂₂` that is not positive
    /// (definite) in the route's coordinates; [`Error::Riccati`] when the reduced problem has no stabilising
    /// solution.
    pub fn lqsmc(&self, q: &DMatrix<f64>) -> Result<Surface> {
        let q = riccati::weight("Q", q, self.n, "the order of A", Definiteness::Semidefinite)?;
        let s = self.choose(|cf| lqsmc_canonical_estimated(cf, &q), |rf| lqsmc_on(rf, &q), None)?;
        self.checked(s)
    }

    /// The common post-check in the original coordinates: a finite `G` whose `G B` is `I` (its deviation
    /// `‖G B - I‖_max` joins the estimate).
    fn checked(&self, mut s: Surface) -> Result<Surface> {
        validate::finite_output("the surface G", s.g.iter())?;
        let gb = &s.g * self.b;
        let dev = (0..self.m)
            .flat_map(|i| (0..self.m).map(move |j| (i, j)))
            .fold(0.0f64, |d, (i, j)| {
                d.max((gb[(i, j)] - if i == j { 1.0 } else { 0.0 }).abs())
            });
        if !(dev < 0.5) {
            return Err(Error::Surface {
                detail: format!(
                    "the designed G has ‖G B - I‖_max = {dev:.3e}: the design lost every digit (the pair is too \
                     badly scaled or too close to uncontrollable for this route)"
                ),
            });
        }
        s.error_estimate = s.error_estimate.max(dev);
        Ok(s)
    }
}

fn check_pole_count(n: usize, m: usize, p: usize) -> Result<()> {
    if p + m != n {
        let (lhs, inputs) = if m == 1 {
            ("n - 1", "input")
        } else {
            ("n - m", "inputs")
        };
        return Err(Error::poles(
            "poles",
            format!(
                "place_g needs {lhs} = {} poles for n = {n} states and m = {m} {inputs} (the eigenvalues of the \
                 sliding motion, A_s on ker G; the other m eigenvalues of A_eq are γᵢ = 1 - Kᵢ/φᵢ), got {p}",
                n - m
            ),
        ));
    }
    Ok(())
}

/// Eigenvalue-assignment surface (Section 3.5.1, appendix `place_g.m`): `n - m` poles of the sliding motion.
///
/// # Errors
/// Those of [`Plan::new`] and [`Plan::place_g`].
pub fn place_g(a: &DMatrix<f64>, b: &DMatrix<f64>, poles: &[Complex<f64>], route: Route) -> Result<Surface> {
    Plan::new(a, b, route)?.place_g(poles)
}

/// LQ-optimal surface (Section 3.5.2, appendix `lqsmc.m`).
///
/// # Errors
/// Those of [`Plan::new`] and [`Plan::lqsmc`].
pub fn lqsmc(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, route: Route) -> Result<Surface> {
    Plan::new(a, b, route)?.lqsmc(q)
}

/// [`lqsmc`] for every weight on one plant: the forms computed once, rows in parallel (each row's arithmetic,
/// and so its bits, the same as the single call's, on any number of threads).
///
/// # Errors
/// Only for the shared data (those of [`Plan::new`]); per-row failures are in the rows.
pub fn lqsmc_batch(a: &DMatrix<f64>, b: &DMatrix<f64>, qs: &[DMatrix<f64>], route: Route) -> Result<Rows> {
    let plan = Plan::new(a, b, route)?;
    Ok(qs.par_iter().map(|q| plan.lqsmc(q)).collect())
}

/// [`place_g`] for every pole set on one plant (as [`lqsmc_batch`]).
///
/// # Errors
/// Only for the shared data; per-row failures are in the rows.
pub fn place_g_batch(a: &DMatrix<f64>, b: &DMatrix<f64>, poles: &[Vec<Complex<f64>>], route: Route) -> Result<Rows> {
    let plan = Plan::new(a, b, route)?;
    Ok(poles.par_iter().map(|p| plan.place_g(p)).collect())
}

// --- the regular route ------------------------------------------------------------------------------------------

/// The regular route's `place_g` on a computed regular form (`poles` already checked for count and conjugacy).
///
/// # Errors
/// [`Error::Poles`] for a pole repeated more than `rank A₁₂` times; [`Error::Numerical`].
pub fn place_g_on(form: &RegularForm, poles: &[Complex<f64>]) -> Result<Surface> {
    check_pole_count(form.n(), form.m, poles.len())?;
    let coeffs = poly::from_roots("poles", poles)?;
    place_g_with(form, poles, &coeffs)
}

/// [`place_g_on`] given the coefficients of `∏(λ - λᵢ)` ([`poly::from_roots`], which checked the poles).
fn place_g_with(form: &RegularForm, poles: &[Complex<f64>], coeffs: &[f64]) -> Result<Surface> {
    let (n, m) = (form.n(), form.m);
    if n == m {
        return Ok(Surface {
            g: form.surface_from_m(&DMatrix::zeros(m, 0))?,
            error_estimate: f64::EPSILON * form.cond_b,
            route: Route::Regular,
        });
    }
    let (a11, a12) = (form.a11(), form.a12());
    let (mg, sens) = if m == 1 && multiplicity(poles) > 1 {
        let k = acker_unchecked(&a11, &a12.column(0).into_owned(), coeffs)?;
        let mg = DMatrix::from_row_slice(1, n - 1, k.as_slice());
        validate::finite_output("the sliding gain M", mg.iter())?;
        let sens = eigen_sensitivity(&a11, &a12, &mg, poles);
        (mg, sens)
    } else {
        let p = robust_place(&a11, &a12, poles, "A₁₂")?;
        (p.k, p.error_estimate)
    };
    validate::finite_output("the sliding gain M", mg.iter())?;
    let g = form.surface_from_m(&mg)?;
    // The surface itself, rounded to double, moves the sliding matrix by eps times `surface_rounding`: that
    // amplified by the same eigenvector condition, relative to the size of the sliding motion's data.
    let size = a11.norm() + a12.norm() * mg.norm();
    let rep = form.surface_rounding(&mg);
    let rounding = rep / size.max(f64::MIN_POSITIVE);
    form.require_reachable(poles, &mg, f64::EPSILON * rounding)?;
    let est = (sens * (1.0 + rounding)).min(1.0);
    Ok(Surface {
        g,
        error_estimate: est + f64::EPSILON * form.cond_b,
        route: Route::Regular,
    })
}

/// The a-posteriori pole error of a surface: the largest relative distance `|z - λ| / max(1, |λ|)` from each
/// requested pole `λ` to its nearest unused eigenvalue `z` of the sliding motion, computed in double precision
/// from `G` itself (infinite when `G B` is singular or the eigenvalues fail). `A_s = A - B (G B)⁻¹ G A` maps
/// into `ker G`, so its spectrum is that of `Nᵀ A_s N` (order `n - m`) and `m` zeros, `N` an orthonormal basis
/// of `ker G` (the last `n - m` columns of the Householder `Q` of `Gᵀ`, computed from the rounded `G` of either
/// route alike); the smaller eigenproblem leaves out the zeros, which are not poles of the design. It carries
/// the rounding of the eigenvalue computation too, so it decides between two surfaces of one problem, not the
/// accuracy of either alone.
fn sliding_pole_residual(a: &DMatrix<f64>, b: &DMatrix<f64>, g: &DMatrix<f64>, poles: &[Complex<f64>]) -> f64 {
    let (n, m) = (a.nrows(), b.ncols());
    let Some(x) = (g * b).lu().solve(&(g * a)) else {
        return f64::INFINITY;
    };
    let a_s = a - b * x;
    if !g.iter().all(|v| v.is_finite()) {
        return f64::INFINITY;
    }
    let mut qt = DMatrix::<f64>::identity(n, n);
    nalgebra::QR::new(g.transpose()).q_tr_mul(&mut qt);
    let nt = qt.rows(m, n - m); // Nᵀ
    let y = &nt * a_s * nt.transpose();
    let Ok(mut ev) = crate::eig::eigenvalues(&y) else {
        return f64::INFINITY;
    };
    let mut want = poles.to_vec();
    crate::eig::sort(&mut want);
    want.iter().fold(0.0f64, |worst, &p| {
        let Some((i, d)) = ev
            .iter()
            .map(|z| (z - p).norm())
            .enumerate()
            .min_by(|x, y| x.1.total_cmp(&y.1))
        else {
            return f64::INFINITY;
        };
        ev.swap_remove(i);
        worst.max(d / p.norm().max(1.0))
    })
}

/// Whether two poles count as the same (relative `1e-9`).
fn same_pole(z: Complex<f64>, w: Complex<f64>) -> bool {
    (w - z).norm() <= 1e-9 * z.norm().max(1.0)
}

/// The largest multiplicity among `poles` (within [`same_pole`]).
fn multiplicity(poles: &[Complex<f64>]) -> usize {
    poles
        .iter()
        .map(|z| poles.iter().filter(|w| same_pole(*z, **w)).count())
        .max()
        .unwrap_or(1)
}

/// `eps κ₂(X) (‖A₁₁‖ + ‖A₁₂‖‖M‖) / ν` for the unit eigenvectors `X` of `A₁₁ - A₁₂ M` at the requested poles
/// (for a repeated pole, whose eigenvectors are dependent, `eps (‖A₁₁‖ + ‖A₁₂‖‖M‖) / ν`: see the module docs).
fn eigen_sensitivity(a11: &DMatrix<f64>, a12: &DMatrix<f64>, mg: &DMatrix<f64>, poles: &[Complex<f64>]) -> f64 {
    let acl = a11 - a12 * mg;
    if !acl.iter().all(|v| v.is_finite()) {
        return 1.0;
    }
    let k = acl.nrows();
    let nu = acl
        .norm()
        .max(poles.iter().map(|z| z.norm()).fold(0.0, f64::max))
        .max(f64::MIN_POSITIVE);
    let size = (a11.norm() + a12.norm() * mg.norm()) / nu;
    if multiplicity(poles) > 1 {
        // The eigenvalues of a Jordan block move by eps^(1/k) under any rounding of G; the coefficients of the
        // characteristic polynomial, which the design fixes, by eps times the size of the data.
        return (f64::EPSILON * size).min(1.0);
    }
    let mut x = DMatrix::<Complex<f64>>::from_element(k, k, Complex::new(0.0, 0.0));
    for (j, lam) in poles.iter().enumerate() {
        let mat = DMatrix::<Complex<f64>>::from_fn(k, k, |r, s| {
            Complex::new(acl[(r, s)], 0.0) - if r == s { *lam } else { Complex::new(0.0, 0.0) }
        });
        let svd = nalgebra::SVD::new(mat, false, true);
        let Some(vt) = svd.v_t else { return 1.0 };
        x.set_column(j, &vt.row(k - 1).adjoint());
    }
    let sv = x.singular_values();
    let cond = if sv.min() > 0.0 {
        sv.max() / sv.min()
    } else {
        f64::INFINITY
    };
    (f64::EPSILON * cond * size).min(1.0)
}

/// The regular route's `lqsmc` on a computed regular form and a validated, symmetric `Q`.
///
/// # Errors
/// [`Error::Weight`] for a corner `Q₂₂` that is not positive definite; [`Error::Riccati`].
pub fn lqsmc_on(form: &RegularForm, q: &DMatrix<f64>) -> Result<Surface> {
    let (n, m) = (form.n(), form.m);
    let k = n - m;
    // The surface does not depend on the scale of Q: work with Q / 2^e of unit size (exact).
    let q = numeric::ldexp(q, -numeric::exponent(q.amax()).unwrap_or(0));
    let qz = form.to_z(&q);
    validate::finite_output("the transformed weight T_r Q T_rᵀ", qz.iter())?;
    let q22 = qz.view((k, k), (m, m)).into_owned();
    let q22_min = if m == 1 {
        q22[(0, 0)]
    } else {
        nalgebra::SymmetricEigen::new(q22.clone()).eigenvalues.min()
    };
    if !(q22_min > Q22_TOL * qz.norm()) {
        return Err(Error::weight(
            "Q",
            format!(
                "the transformed weight T_r Q T_rᵀ must have a positive definite corner Q22 (m x m, the weight on \
                 the input directions range(B) that the surface normalises to G B = I), but its smallest eigenvalue \
                 is {q22_min:.6e} (relative to ‖Q‖ = 1)"
            ),
        ));
    }
    if k == 0 {
        return Ok(Surface {
            g: form.surface_from_m(&DMatrix::zeros(m, 0))?,
            error_estimate: f64::EPSILON * form.cond_b,
            route: Route::Regular,
        });
    }
    let q11 = qz.view((0, 0), (k, k)).into_owned();
    let q12 = qz.view((0, k), (k, m)).into_owned();
    let chol = nalgebra::Cholesky::new(q22.clone()).ok_or_else(|| {
        Error::weight(
            "Q",
            "the corner Q22 of T_r Q T_rᵀ is not positive definite in floating point",
        )
    })?;
    let q22_inv_q21 = chol.solve(&q12.transpose()); // m x k
    let qhat = &q11 - &q12 * &q22_inv_q21;
    let qhat = (&qhat + qhat.transpose()) * 0.5;
    let (a11, a12) = (form.a11(), form.a12());
    let ahat = &a11 - &a12 * &q22_inv_q21;
    let sol = riccati::dare_unchecked(&ahat, &a12, &qhat, &q22)?;
    let mg = &sol.k + &q22_inv_q21;
    validate::finite_output("the sliding gain M", mg.iter())?;
    let g = form.surface_from_m(&mg)?;
    let amp = riccati_amplification(&(&a11 - &a12 * &mg), &qhat, &ahat, &sol.p);
    // A perturbation of A of size eps ‖A‖ moves A₁₂ by as much; relative to the distance to uncontrollability
    // (the PBH measure) that is the sensitivity of a nearly uncontrollable problem.
    let error_estimate = (f64::EPSILON * (form.cond_b + amp + 1.0 / form.pbh)).min(1.0);
    Ok(Surface {
        g,
        error_estimate,
        route: Route::Regular,
    })
}

/// `‖W‖ (‖Q̂‖ + ‖Â‖² ‖P‖) / ‖P‖` with `W = A_clᵀ W A_cl + I` (Smith's doubling): how much a relative perturbation
/// of the reduced Riccati equation's data is amplified in its solution (infinite when `W` does not converge).
fn riccati_amplification(acl: &DMatrix<f64>, qhat: &DMatrix<f64>, ahat: &DMatrix<f64>, p: &DMatrix<f64>) -> f64 {
    lyapunov_norm(acl) * (qhat.norm() + ahat.norm_squared() * p.norm()) / p.norm().max(f64::MIN_POSITIVE)
}

/// `‖W‖_F` for `W = Fᵀ W F + I` ([`numeric::stein`]; infinite when it does not converge). Only a norm for an
/// estimate, so orders 1 to 8 are solved on fixed-size copies (no allocation per doubling; the rounding of a
/// different summation order does not matter here).
fn lyapunov_norm(f: &DMatrix<f64>) -> f64 {
    macro_rules! fixed {
        ($($n:literal),*) => {
            match f.nrows() {
                $($n => {
                    let fs = SMatrix::<f64, $n, $n>::from_iterator(f.iter().cloned());
                    return numeric::stein(&fs, &SMatrix::<f64, $n, $n>::identity())
                        .map_or(f64::INFINITY, |w| w.norm());
                })*
                _ => {}
            }
        };
    }
    fixed!(1, 2, 3, 4, 5, 6, 7, 8);
    let n = f.nrows();
    numeric::stein(f, &DMatrix::identity(n, n)).map_or(f64::INFINITY, |w| w.norm())
}

// --- the canonical route ----------------------------------------------------------------------------------------

/// The canonical route's `place_g` on a computed canonical form and desired polynomial coefficients (`n-1` of
/// them, lowest first, the leading 1 omitted): `G` with `G T = [F | 1]` (the bits of the appendix route).
///
/// # Errors
/// [`Error::Numerical`] when `T` is singular.
pub fn place_g_canonical(cf: &CanonicalForm, c: &[f64]) -> Result<DVector<f64>> {
    Ok(place_g_canonical_f(cf, c)?.0)
}

/// [`place_g_canonical`] and its `F`.
fn place_g_canonical_f(cf: &CanonicalForm, c: &[f64]) -> Result<(DVector<f64>, DVector<f64>)> {
    let f = if cf.n() == 1 {
        DVector::zeros(0)
    } else {
        acker_unchecked(&cf.a11(), &cf.a12(), c)?
    };
    Ok((cf.surface_from_f(f.as_slice())?, f))
}

fn place_g_canonical_estimated(cf: &CanonicalForm, c: &[f64], poles: &[Complex<f64>]) -> Result<Surface> {
    let (g, f) = place_g_canonical_f(cf, c)?;
    // Solving G T = [F 1] perturbs the coefficients of the sliding motion (in exact coordinates) by up to
    // δ (1 + |Fⱼ|), δ = eps κ₁(T) ‖[F 1]‖₁ (normwise: the error of the solve and of T itself).
    let delta = f64::EPSILON * cf.cond * (1.0 + f.iter().map(|v| v.abs()).sum::<f64>());
    let df: Vec<f64> = f.iter().map(|v| delta * (1.0 + v.abs())).collect();
    Ok(Surface {
        g: crate::system::row(&g),
        error_estimate: root_sensitivity(poles, &df).min(1.0),
        route: Route::Canonical,
    })
}

/// The largest relative move `|δλ| / max(1, |λ|)` of a root of `λᵏ + Σ Fⱼ λʲ` (roots `poles`) when each `Fⱼ`
/// moves by `df[j]`: `(Σⱼ df[j] |λ|ʲ / ∏_{μ ≠ λ} |λ - μ|)^(1/k)` for a root of multiplicity `k`.
fn root_sensitivity(poles: &[Complex<f64>], df: &[f64]) -> f64 {
    poles.iter().fold(0.0f64, |worst, &lam| {
        let r = lam.norm();
        let (mut dp, mut pw) = (0.0, 1.0);
        for dfj in df {
            dp += dfj * pw;
            pw *= r;
        }
        let (k, den) = poles.iter().fold((0usize, 1.0f64), |(k, den), &mu| {
            if same_pole(lam, mu) {
                (k + 1, den)
            } else {
                (k, den * (lam - mu).norm())
            }
        });
        // A root of multiplicity k > 1 (a Jordan block) moves by the k-th root of this, whatever G is: the
        // design fixes the coefficients, so the error of the cluster's factor (λ - λ₀)ᵏ is what it answers for.
        let _ = k;
        let mv = dp / den.max(f64::MIN_POSITIVE);
        worst.max(mv / r.max(1.0))
    })
}

/// The canonical route's `lqsmc` on a computed canonical form and a validated, symmetric `Q` (the bits of the
/// appendix route).
///
/// Orders 2 to 9 (reduced problems of order 1 to 8) run on stack-allocated fixed-size matrices, the rest on
/// heap matrices; both are the same arithmetic.
///
/// # Errors
/// [`Error::Weight`] for `Q₂₂ = (TᵀQT)_{nn}` not positive; [`Error::Riccati`].
pub fn lqsmc_canonical(cf: &CanonicalForm, q: &DMatrix<f64>) -> Result<DVector<f64>> {
    Ok(lqsmc_canonical_amp(cf, q)?.0)
}

fn lqsmc_canonical_estimated(cf: &CanonicalForm, q: &DMatrix<f64>) -> Result<Surface> {
    let (g, w) = lqsmc_canonical_amp(cf, q)?;
    let est = f64::EPSILON * (cf.cond * (1.0 + w).sqrt() + 1.0 / cf.staircase);
    Ok(Surface {
        g: crate::system::row(&g),
        error_estimate: est.min(1.0),
        route: Route::Canonical,
    })
}

/// [`lqsmc_canonical`] and `‖W‖`, `W = A_clᵀ W A_cl + I` for its optimal sliding motion `A_cl` (infinite when
/// the doubling does not converge).
fn lqsmc_canonical_amp(cf: &CanonicalForm, q: &DMatrix<f64>) -> Result<(DVector<f64>, f64)> {
    macro_rules! fixed {
        ($(($n:literal, $m:literal)),*) => {
            match cf.n() {
                $($n => {
                    let fix = |x: &DMatrix<f64>| SMatrix::<f64, $n, $n>::from_iterator(x.iter().cloned());
                    return lqsmc_generic(cf, &fix(&cf.t), &fix(&cf.aw), &fix(q), Const::<$m>);
                })*
                _ => {}
            }
        };
    }
    fixed!((2, 1), (3, 2), (4, 3), (5, 4), (6, 5), (7, 6), (8, 7), (9, 8));
    let m = Dyn(cf.n().saturating_sub(1));
    lqsmc_generic(cf, &cf.t, &cf.aw, q, m)
}

/// The steps of [`lqsmc_canonical`] for `T`, `A_w` and `Q` of order `D`, with `m = n - 1` of dimension `M`.
fn lqsmc_generic<D, M>(
    cf: &CanonicalForm,
    t: &OMatrix<f64, D, D>,
    aw: &OMatrix<f64, D, D>,
    q: &OMatrix<f64, D, D>,
    m: M,
) -> Result<(DVector<f64>, f64)>
where
    D: Dim,
    M: DimMin<M, Output = M>,
    DefaultAllocator: Allocator<D, D>
        + Allocator<M, M>
        + Allocator<M, U1>
        + Allocator<U1, M>
        + Allocator<M>
        + Allocator<U1, U1>
        + Allocator<U1>,
{
    let n = t.nrows();
    // The surface does not depend on the scale of Q: work with Q / 2^e of unit size (exact), so that neither
    // 1e-170·Q nor 1e170·Q under- or overflows in T'QT and its norms.
    let q = numeric::ldexp(q, -numeric::exponent(q.amax()).unwrap_or(0));
    let qw = t.tr_mul(&(&q * t));
    let qw = (&qw + qw.transpose()) * 0.5;
    let q22 = qw[(n - 1, n - 1)];
    if !(q22 > Q22_TOL * qw.norm()) {
        return Err(Error::weight(
            "Q",
            format!(
                "the transformed weight T'QT must have a positive last diagonal entry Q22 (it weights the state \
                 the surface normalises to 1), got Q22 = {q22:.6e}"
            ),
        ));
    }
    if n == 1 {
        return Ok((cf.surface_from_f(&[])?, 0.0));
    }
    let mm = m.value();
    let q11: OMatrix<f64, M, M> = qw.generic_view((0, 0), (m, m)).into_owned();
    let q12: OMatrix<f64, M, U1> = qw.generic_view((0, mm), (m, U1)).into_owned(); // (n-1) x 1
    let q21_over = q12.transpose() / q22; // Q₂₂⁻¹ Q₂₁, 1 x (n-1)
    let qhat = &q11 - &q12 * &q21_over;
    let qhat = (&qhat + qhat.transpose()) * 0.5;
    let a11: OMatrix<f64, M, M> = aw.generic_view((0, 0), (m, m)).into_owned();
    let a12: OMatrix<f64, M, U1> = aw.generic_view((0, mm), (m, U1)).into_owned();
    let ahat = &a11 - &a12 * &q21_over;
    let r = OMatrix::<f64, U1, U1>::new(q22);
    let sol = riccati::dare_generic(&ahat, &a12, &qhat, &r)?;
    let f = sol.k + q21_over;
    let acl = &a11 - &a12 * &f;
    let (r, c) = acl.shape_generic();
    let w = numeric::stein(&acl, &OMatrix::<f64, M, M>::identity_generic(r, c)).map_or(f64::INFINITY, |w| w.norm());
    Ok((cf.surface_from_f(f.as_slice())?, w))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::equivalent;
    use crate::eig;
    use crate::error::Error;
    use crate::testutil::{rnd, thesis};

    fn round4(v: &DVector<f64>) -> Vec<f64> {
        v.iter().map(|x| (x * 1e4).round() / 1e4).collect()
    }

    fn g1(a: &DMatrix<f64>, b: &DVector<f64>, poles: &[Complex<f64>], route: Route) -> DVector<f64> {
        place_g(a, &column(b), poles, route).unwrap().row()
    }

    #[test]
    fn section_3_5_1_example() {
        let (a, b) = thesis();
        let poles = [Complex::new(0.1, 0.0), Complex::new(0.8, 0.0)];
        for route in [Route::Auto, Route::Canonical, Route::Regular] {
            let g = g1(&a, &b, &poles, route);
            assert_eq!(round4(&g), vec![3.42, 0.995, -1.47], "{route:?}");
            let aeq = equivalent::equivalent_matrix(&a, &column(&b), &crate::system::row(&g), &[0.75]).unwrap();
            let ev = eig::eigenvalues(&aeq).unwrap();
            let want = [Complex::new(0.1, 0.0), Complex::new(0.75, 0.0), Complex::new(0.8, 0.0)];
            assert!(eig::match_distance(&ev, &want) < 1e-10, "{ev:?}");
        }
    }

    #[test]
    fn section_3_5_2_example() {
        let (a, b) = thesis();
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, 10.0, 100.0]));
        for route in [Route::Auto, Route::Canonical, Route::Regular] {
            let g = lqsmc(&a, &column(&b), &q, route).unwrap().row();
            assert_eq!(round4(&g), vec![2.3035, 0.6859, -0.8917]);
            let aeq = equivalent::equivalent_matrix(&a, &column(&b), &crate::system::row(&g), &[0.75]).unwrap();
            let ev = eig::eigenvalues(&aeq).unwrap();
            let printed: Vec<f64> = ev.iter().map(|z| (z.re * 1e4).round() / 1e4).collect();
            assert_eq!(printed, vec![-0.3846, 0.2081, 0.75]);
        }
    }

    #[test]
    fn canonical_route_keeps_the_bits_of_the_appendix_kernels() {
        let (a, b) = thesis();
        let cf = CanonicalForm::new(&a, &b).unwrap();
        let poles = [Complex::new(0.2, 0.3), Complex::new(0.2, -0.3)];
        let c = poly::from_roots("poles", &poles).unwrap();
        assert_eq!(
            g1(&a, &b, &poles, Route::Canonical),
            place_g_canonical(&cf, &c).unwrap()
        );
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, 10.0, 100.0]));
        let s = lqsmc(&a, &column(&b), &q, Route::Canonical).unwrap();
        assert_eq!(s.row(), lqsmc_canonical(&cf, &q).unwrap());
        assert_eq!(s.route, Route::Canonical);
    }

    #[test]
    fn normalisation_g_t_is_f_one() {
        let (a, b) = thesis();
        let g = g1(
            &a,
            &b,
            &[Complex::new(0.2, 0.3), Complex::new(0.2, -0.3)],
            Route::Canonical,
        );
        let cf = CanonicalForm::new(&a, &b).unwrap();
        let gt = cf.t.tr_mul(&g);
        assert!((gt[2] - 1.0).abs() < 1e-12, "{gt}");
    }

    #[test]
    fn q22_not_positive_is_rejected() {
        let (a, b) = thesis();
        for route in [Route::Auto, Route::Canonical] {
            let e = lqsmc(&a, &column(&b), &DMatrix::zeros(3, 3), route).unwrap_err();
            assert!(
                e.to_string()
                    .contains("T'QT must have a positive last diagonal entry Q22"),
                "{e}"
            );
        }
        let e = lqsmc(&a, &column(&b), &DMatrix::zeros(3, 3), Route::Regular).unwrap_err();
        assert!(e.to_string().contains("positive definite corner Q22"), "{e}");
    }

    #[test]
    fn wrong_count_for_place_g() {
        let (a, b) = thesis();
        let e = place_g(&a, &column(&b), &[Complex::new(0.1, 0.0); 3], Route::Auto).unwrap_err();
        assert!(e.to_string().contains("n - 1 = 2 poles"), "{e}");
    }

    #[test]
    fn canonical_is_refused_for_several_inputs() {
        let a = DMatrix::<f64>::identity(3, 3) * 0.5;
        let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
        let e = place_g(&a, &b, &[Complex::new(0.1, 0.0)], Route::Canonical).unwrap_err();
        assert!(matches!(e, Error::Parameter { .. }), "{e}");
        assert!(e.to_string().starts_with("method: 'canonical'"), "{e}");
        assert!(e.to_string().contains("m = 2 inputs"), "{e}");
        let e = lqsmc_batch(&a, &b, &[DMatrix::identity(3, 3)], Route::Canonical).unwrap_err();
        assert!(matches!(e, Error::Parameter { .. }), "{e}");
        assert_eq!(
            Route::parse("method", "x").unwrap_err().to_string(),
            "method: must be one of 'auto', \
            'regular', 'canonical', got \"x\""
        );
        for r in [Route::Auto, Route::Regular, Route::Canonical] {
            assert_eq!(Route::parse("method", r.name()).unwrap(), r);
        }
    }

    #[test]
    fn auto_takes_the_route_with_the_smaller_estimate() {
        // On seeded random single-input pairs, graded ones included, Auto's surface is one of the two routes',
        // bit for bit, and its estimate is the smaller one unless the canonical estimate was already accepted.
        let mut seed = 41u64;
        for n in 2..=7 {
            for graded in [false, true] {
                let mut a = DMatrix::from_fn(n, n, |_, _| rnd(&mut seed) / (n as f64).sqrt());
                let mut b = DVector::from_fn(n, |_, _| rnd(&mut seed));
                if graded {
                    let d: Vec<f64> = (0..n).map(|i| 10f64.powf(4.0 * i as f64 / (n - 1) as f64)).collect();
                    a = DMatrix::from_fn(n, n, |i, j| a[(i, j)] * d[j] / d[i]);
                    b = DVector::from_fn(n, |i, _| b[i] / d[i]);
                }
                let q = DMatrix::from_diagonal(&DVector::from_fn(n, |i, _| 1.0 + i as f64));
                let bm = column(&b);
                let (Ok(c), Ok(r)) = (lqsmc(&a, &bm, &q, Route::Canonical), lqsmc(&a, &bm, &q, Route::Regular)) else {
                    continue;
                };
                let auto = lqsmc(&a, &bm, &q, Route::Auto).unwrap();
                if r.error_estimate <= REGULAR_ACCEPT {
                    assert_eq!(auto.g, r.g);
                } else {
                    let best = if c.error_estimate < r.error_estimate { &c } else { &r };
                    assert_eq!(auto.g, best.g, "n = {n} graded = {graded}");
                    assert_eq!(auto.route, best.route);
                }
            }
        }
    }

    #[test]
    fn auto_place_g_takes_the_surface_whose_sliding_poles_are_nearer() {
        // Where the regular estimate exceeds REGULAR_ACCEPT, Auto's place_g surface is one of the two routes',
        // bit for bit: the one with the smaller a-posteriori pole error (the regular one on a tie).
        let mut seed = 43u64;
        let mut both = 0;
        for n in 2..=7 {
            for graded in [false, true] {
                let mut a = DMatrix::from_fn(n, n, |_, _| rnd(&mut seed) / (n as f64).sqrt());
                let mut b = DVector::from_fn(n, |_, _| rnd(&mut seed));
                if graded {
                    let d: Vec<f64> = (0..n).map(|i| 10f64.powf(4.0 * i as f64 / (n - 1) as f64)).collect();
                    a = DMatrix::from_fn(n, n, |i, j| a[(i, j)] * d[j] / d[i]);
                    b = DVector::from_fn(n, |i, _| b[i] / d[i]);
                }
                let poles: Vec<Complex<f64>> = (0..n - 1)
                    .map(|i| Complex::new(-0.6 + 1.3 * i as f64 / n as f64, 0.0))
                    .collect();
                let bm = column(&b);
                let (Ok(c), Ok(r)) = (
                    place_g(&a, &bm, &poles, Route::Canonical),
                    place_g(&a, &bm, &poles, Route::Regular),
                ) else {
                    continue;
                };
                let auto = place_g(&a, &bm, &poles, Route::Auto).unwrap();
                if r.error_estimate <= REGULAR_ACCEPT {
                    assert_eq!(auto.g, r.g);
                    continue;
                }
                both += 1;
                let (rc, rr) = (
                    sliding_pole_residual(&a, &bm, &c.g, &poles),
                    sliding_pole_residual(&a, &bm, &r.g, &poles),
                );
                let (qc, qr) = (c.error_estimate <= ACCURACY_LIMIT, r.error_estimate <= ACCURACY_LIMIT);
                let best = if (qc != qr && qc) || (qc == qr && rc < rr) {
                    &c
                } else {
                    &r
                };
                assert_eq!(auto.g, best.g, "n = {n} graded = {graded}: residuals {rc:e} {rr:e}");
                assert_eq!(auto.route, best.route);
            }
        }
        assert!(both > 0, "no pair exercised the choice");
    }

    #[test]
    fn sliding_pole_residual_is_the_pole_error_of_the_surface() {
        let (a, b) = thesis();
        let poles = [Complex::new(0.1, 0.0), Complex::new(0.8, 0.0)];
        let s = place_g(&a, &column(&b), &poles, Route::Canonical).unwrap();
        let r0 = sliding_pole_residual(&a, &column(&b), &s.g, &poles);
        assert!(r0 < 1e-11, "{r0:e}"); // the rounding of the eigenvalues of A_s (‖A_s‖ ≈ 17, non-normal)
        let moved = [Complex::new(0.1, 0.0), Complex::new(0.9, 0.0)];
        let r = sliding_pole_residual(&a, &column(&b), &s.g, &moved);
        assert!((r - 0.1).abs() < 1e-12, "{r}");
    }

    #[test]
    fn multi_input_designs_place_and_normalise_on_seeded_random_pairs() {
        let mut seed = 17u64;
        for n in 2..=8 {
            for m in 1..n {
                let a = DMatrix::from_fn(n, n, |_, _| rnd(&mut seed));
                let b = DMatrix::from_fn(n, m, |_, _| rnd(&mut seed));
                let mut poles: Vec<Complex<f64>> = (0..n - m)
                    .map(|i| Complex::new(-0.7 + 1.4 * i as f64 / n as f64, 0.0))
                    .collect();
                if n - m >= 2 {
                    poles[0] = Complex::new(0.2, 0.3);
                    poles[1] = Complex::new(0.2, -0.3);
                }
                let s = place_g(&a, &b, &poles, Route::Regular).unwrap();
                assert!((&s.g * &b - DMatrix::identity(m, m)).norm() < 1e-12, "n={n} m={m}");
                let gam: Vec<f64> = (0..m).map(|i| 0.55 + 0.1 * i as f64).collect();
                let r = equivalent::design_report(&a, &b, &s.g, &gam).unwrap();
                assert!(r.theorem1_holds, "n={n} m={m}: {:e}", r.theorem1_error);
                let mut want = poles.clone();
                want.extend(gam.iter().map(|v| Complex::new(*v, 0.0)));
                eig::sort(&mut want);
                assert!(
                    eig::match_distance(&r.eig_aeq, &want) < 1e-7,
                    "n={n} m={m}: {:?}",
                    r.eig_aeq
                );
                let q = DMatrix::from_diagonal(&DVector::from_fn(n, |i, _| 1.0 + i as f64));
                let s = lqsmc(&a, &b, &q, Route::Auto).unwrap();
                assert!((&s.g * &b - DMatrix::identity(m, m)).norm() < 1e-12);
                let r = equivalent::design_report(&a, &b, &s.g, &[0.5]).unwrap();
                assert!(r.condition1_radius < 1.0 && r.condition2, "n={n} m={m}");
            }
        }
    }

    #[test]
    fn single_input_routes_design_the_same_surface() {
        let (a, b) = thesis();
        let poles = [Complex::new(0.1, 0.0), Complex::new(0.8, 0.0)];
        let gr = g1(&a, &b, &poles, Route::Regular);
        let gc = g1(&a, &b, &poles, Route::Canonical);
        assert!((&gr - &gc).norm() < 1e-13 * gc.norm(), "{gr} {gc}");
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, 10.0, 100.0]));
        let gr = lqsmc(&a, &column(&b), &q, Route::Regular).unwrap().row();
        let gc = lqsmc(&a, &column(&b), &q, Route::Canonical).unwrap().row();
        assert!((&gr - &gc).norm() < 1e-13 * gc.norm(), "{gr} {gc}");
    }

    #[test]
    fn fixed_size_and_heap_paths_agree_on_either_side_of_the_boundary() {
        // `lqsmc_canonical` runs orders 2 to 9 on fixed-size matrices and larger ones on the heap. On the fixed
        // orders the heap path gives the same surface up to round-off; on orders 9 and 10 (either side of the
        // boundary) both paths design a stable sliding motion normalised to `G T = [F | 1]`.
        let mut seed = 11u64;
        let mut rnd = || crate::testutil::rnd(&mut seed);
        for n in [2usize, 3, 4, 8, 9, 10] {
            let (a, b, cf) = loop {
                let a = DMatrix::from_fn(n, n, |_, _| rnd() / (n as f64).sqrt());
                let b = DVector::from_fn(n, |_, _| rnd());
                if let Ok(cf) = CanonicalForm::new(&a, &b) {
                    if cf.cond < 1e5 {
                        break (a, b, cf);
                    }
                }
            };
            let q = DMatrix::from_diagonal(&DVector::from_fn(n, |i, _| 1.0 + i as f64));
            let g = lqsmc_canonical(&cf, &q).unwrap();
            let heap = lqsmc_generic(&cf, &cf.t, &cf.aw, &q, Dyn(n - 1)).unwrap().0;
            let diff = (&g - &heap).norm() / g.norm();
            assert!(diff < 1e-13 * cf.cond, "n = {n}: the paths differ by {diff:e}");
            assert!((cf.t.tr_mul(&g)[n - 1] - 1.0).abs() < 1e-9, "n = {n}");
            let report = equivalent::design_report(&a, &column(&b), &crate::system::row(&g), &[0.5]).unwrap();
            assert!(
                report.condition1_radius < 1.0,
                "n = {n}: radius {}",
                report.condition1_radius
            );
        }
    }

    #[test]
    fn batches_equal_single_designs_row_by_row_on_every_route() {
        let mut seed = 29u64;
        let a4 = DMatrix::from_fn(4, 4, |_, _| rnd(&mut seed));
        let b2 = DMatrix::from_fn(4, 2, |_, _| rnd(&mut seed));
        let b1 = DMatrix::from_fn(4, 1, |_, _| rnd(&mut seed));
        let d = [1e-3, 1.0, 1e3, 1e6];
        let mut qs: Vec<DMatrix<f64>> = (0..24)
            .map(|i| DMatrix::from_diagonal(&DVector::from_fn(4, |j, _| d[(i + j * (i % 3 + 1)) % 4])))
            .collect();
        qs.push(DMatrix::from_diagonal(&DVector::from_column_slice(&[
            1.0, -1.0, 1.0, 1.0,
        ])));
        for (b, routes) in [
            (&b1, &[Route::Auto, Route::Regular, Route::Canonical][..]),
            (&b2, &[Route::Auto, Route::Regular][..]),
        ] {
            let m = b.ncols();
            for &route in routes {
                let rows = lqsmc_batch(&a4, b, &qs, route).unwrap();
                for (q, row) in qs.iter().zip(&rows) {
                    match (row, lqsmc(&a4, b, q, route)) {
                        (Ok(x), Ok(y)) => {
                            assert_eq!(x.g, y.g, "{route:?}");
                            assert_eq!(x.error_estimate.to_bits(), y.error_estimate.to_bits());
                            assert_eq!(x.route, y.route);
                        }
                        (Err(x), Err(y)) => assert_eq!(x, &y),
                        (x, y) => panic!("{route:?}: batch {x:?}, single {y:?}"),
                    }
                }
                assert!(matches!(rows[24], Err(Error::Weight { .. })));
                let p: Vec<Vec<Complex<f64>>> = (0..12)
                    .map(|i| {
                        (0..4 - m)
                            .map(|j| Complex::new(-0.8 + 0.13 * (i + 3 * j) as f64, 0.0))
                            .collect()
                    })
                    .chain([vec![Complex::new(0.1, 0.0); 5 - m]])
                    .collect();
                let rows = place_g_batch(&a4, b, &p, route).unwrap();
                for (pi, row) in p.iter().zip(&rows) {
                    match (row, place_g(&a4, b, pi, route)) {
                        (Ok(x), Ok(y)) => {
                            assert_eq!(x.g, y.g, "{route:?}");
                            assert_eq!(x.error_estimate.to_bits(), y.error_estimate.to_bits());
                        }
                        (Err(x), Err(y)) => assert_eq!(x, &y),
                        (x, y) => panic!("{route:?}: batch {x:?}, single {y:?}"),
                    }
                }
                assert!(matches!(rows[12], Err(Error::Poles { .. })));
            }
        }
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let (a, b) = thesis();
        let qs: Vec<DMatrix<f64>> = (0..200)
            .map(|i| {
                DMatrix::from_diagonal(&DVector::from_column_slice(&[
                    1.0 + i as f64,
                    10.0,
                    100.0 / (1.0 + i as f64),
                ]))
            })
            .collect();
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let b = column(&b);
        let r1 = one.install(|| lqsmc_batch(&a, &b, &qs, Route::Auto).unwrap());
        let r2 = two.install(|| lqsmc_batch(&a, &b, &qs, Route::Auto).unwrap());
        for (x, y) in r1.iter().zip(&r2) {
            assert_eq!(x.as_ref().unwrap().g, y.as_ref().unwrap().g);
        }
    }

    #[test]
    fn root_sensitivity_matches_a_perturbed_polynomial() {
        // Roots 0.5, 0.6, 0.7 of λ³ + F₂λ² + F₁λ + F₀: perturb F₀ by 1e-10 and compare the move of the roots.
        let poles = [0.5, 0.6, 0.7].map(|r| Complex::new(r, 0.0));
        let f = poly::from_roots("poles", &poles).unwrap();
        let df: Vec<f64> = f.iter().map(|v| 1e-10 * (1.0 + v.abs())).collect();
        let est = root_sensitivity(&poles, &df);
        let mut fp = f.clone();
        fp[0] += df[0];
        let mut comp = DMatrix::zeros(3, 3);
        comp[(0, 1)] = 1.0;
        comp[(1, 2)] = 1.0;
        for j in 0..3 {
            comp[(2, j)] = -fp[j];
        }
        let moved = eig::match_distance(&eig::eigenvalues(&comp).unwrap(), &poles);
        assert!(moved <= est && est < 100.0 * moved, "moved {moved:e}, estimate {est:e}");
    }
}

#[cfg(test)]
mod properties {
    //! Property tests on random systems: the designed spectra are where Theorem 1 says, for both designs.
    use super::*;
    use crate::design::equivalent;
    use proptest::prelude::*;

    /// A random pair `(A, b)` of order 2 to 6 with entries in [-1, 1].
    fn system() -> impl Strategy<Value = (DMatrix<f64>, DVector<f64>)> {
        (2usize..=6).prop_flat_map(|n| {
            (
                prop::collection::vec(-1.0f64..1.0, n * n),
                prop::collection::vec(-1.0f64..1.0, n),
            )
                .prop_map(move |(a, b)| (DMatrix::from_row_slice(n, n, &a), DVector::from_column_slice(&b)))
        })
    }

    fn well_conditioned(a: &DMatrix<f64>, b: &DVector<f64>) -> bool {
        CanonicalForm::new(a, b).map(|cf| cf.cond < 1e6).unwrap_or(false)
    }

    proptest! {
        // A fixed seed: CI runs the same 300 cases every time (and `failure_persistence` stays off).
        #![proptest_config(ProptestConfig {
            cases: 300,
            rng_seed: proptest::test_runner::RngSeed::Fixed(20261212),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        #[test]
        fn place_g_gives_a_eq_the_characteristic_polynomial_of_poles_and_gamma(
            (a, b) in system(),
            gamma in -0.9f64..0.9,
        ) {
            prop_assume!(well_conditioned(&a, &b));
            let n = a.nrows();
            let mut want: Vec<Complex<f64>> =
                (0..n - 1).map(|i| Complex::new(-0.8 + 1.5 * i as f64 / n as f64, 0.0)).collect();
            let g = place_g(&a, &column(&b), &want, Route::Canonical).unwrap().g;
            want.push(Complex::new(gamma, 0.0));
            // Compared on coefficients: eigenvalues of the non-normal A_eq amplify round-off by their own
            // condition numbers, the coefficients only by κ(T).
            let got = poly::charpoly(&equivalent::equivalent_matrix(&a, &column(&b), &g, &[gamma]).unwrap());
            let expect = poly::from_roots("poles", &want).unwrap();
            let cond = CanonicalForm::new(&a, &b).unwrap().cond;
            let err = got.iter().zip(&expect).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            prop_assert!(err < 1e-13 * cond * (1.0 + a.norm()).powi(n as i32), "err {err:e} cond {cond:e}");
        }

        #[test]
        fn lqsmc_sliding_motion_is_stable_and_normalised((a, b) in system(), d in prop::collection::vec(0.1f64..10.0, 6)) {
            prop_assume!(well_conditioned(&a, &b));
            let n = a.nrows();
            let q = DMatrix::from_diagonal(&DVector::from_column_slice(&d[..n]));
            let g = lqsmc(&a, &column(&b), &q, Route::Auto).unwrap();
            let cf = CanonicalForm::new(&a, &b).unwrap();
            prop_assert!((cf.t.tr_mul(&g.row())[n - 1] - 1.0).abs() < 1e-9);
            let report = equivalent::design_report(&a, &column(&b), &g.g, &[0.5]).unwrap();
            prop_assert!(report.theorem1_holds);
            // The n-1 eigenvalues of A_s besides its zero are the LQ-optimal closed loop: inside the unit circle.
            prop_assert!(report.condition1_radius < 1.0, "radius {}", report.condition1_radius);
        }
    }
}
