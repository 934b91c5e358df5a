//! Chapter 5, second direction: LQG/LTR observers for the boundary-layer loop, for `m ≥ 1` inputs and `p ≥ 1`
//! outputs.
//!
//! **The observer.** Doyle & Stein's loop transfer recovery at the plant input (IEEE TAC 24, 1979): a Kalman
//! gain designed with fictitious process noise entering with the inputs,
//!
//! ```text
//! Q_n(q) = Q₀ + q² B Bᵀ   (B: n x m),   R_n (p x p; a number r means r I_p),   H(q) = kalman_gain(A, C, Q_n(q), R_n),
//! ```
//!
//! ([`kalman_gain`], `H` of shape `n x p`),
//! in the one-step *prediction* form of the observer (3.2) the loop uses. As `q → ∞` the observer-based loop
//! transfer approaches the state-feedback one in continuous time for minimum-phase plants with at least as many
//! outputs as inputs (`p ≥ m`: the recovery needs a left inverse of the plant); in discrete time with a
//! prediction estimator the recovery is only approximate (Maciejowski, IEE Proc. D 132, 1985): the limit is
//! not the state-feedback loop. [`loop_transfer`] measures how far it gets. With `m > p` the observer and the
//! loops are computed just the same, but no `q` recovers the state-feedback loop.
//!
//! **The loops.** Inside the boundary layer, in regulation, the law (3.3) is linear, `u = L x̂`,
//! `L = (G B)⁻¹ (Γ G − G A)` (`m x n`), `Γ = diag(γᵢ)`, `γᵢ = 1 − Kᵢ/φᵢ` (for one input
//! `L = G (γ I − A) / (G B)`). Broken at the plant input (the plant receives `u_p`, the controller returns `u`),
//! with `z = e^{jω}`, the `m x m` loop transfers are
//!
//! ```text
//! state feedback:   L_sf(z)  = −L (zI − A)⁻¹ B,
//! observer:         L_obs(z) = −K(z) P(z),   P(z) = C (zI − A)⁻¹ B   (p x m),
//!                   K(z) = (I − L Φ(z) B)⁻¹ L Φ(z) H   (m x p),   Φ(z) = (zI − A + HC)⁻¹,
//! ```
//!
//! `K(z)` the controller from `y` to `u` (observer and law; the observer is fed the controller's own `u`).
//! The gap reported is the largest, over frequency, of
//!
//! ```text
//! σ_max(Δ(z)),   Δ = (L_obs − L_sf) (I + L_sf)⁻¹,   so that   I + L_obs = (I + Δ) (I + L_sf):
//! ```
//!
//! the relative change of the return difference `I + L` (so of the sensitivity and of the stability margins at
//! the plant input) that the observer causes; for one input `|L_obs − L_sf| / |1 + L_sf|`. While
//! `σ_max(Δ) < 1` at every frequency, `I + L_obs` stays nonsingular wherever `I + L_sf` is.

use nalgebra::{Complex, DMatrix};

use crate::design::observer::kalman_gain;
use crate::error::{Error, Result};
use crate::validate;

/// Largest noise ratio `q² ‖B‖₂² / λ_min(Rn)` accepted: beyond it the steady-state Kalman equation is too close
/// to its singular (noise-free measurement) limit for the Riccati solver to resolve reliably (measured: the
/// double integrator with `Q₀ = 10⁻⁶ I` failed between ratios of about 10²⁴ and 10¹⁰⁰, and sometimes succeeded).
pub const MAX_NOISE_RATIO: f64 = 1e16;

/// The loop transfers at the plant input over frequency, and their largest relative gap.
#[derive(Clone, Debug)]
pub struct LoopTransfer {
    /// Frequencies `ω`, rad/sample (`0 < ω ≤ π`).
    pub omega: Vec<f64>,
    /// `L_obs(e^{jω})`, `m x m` at each frequency.
    pub observer: Vec<DMatrix<Complex<f64>>>,
    /// `L_sf(e^{jω})`, `m x m` at each frequency.
    pub state_feedback: Vec<DMatrix<Complex<f64>>>,
    /// `σ_max(Δ(e^{jω}))` at each frequency (module docs).
    pub gaps: Vec<f64>,
    /// `max_ω σ_max(Δ)`.
    pub gap: f64,
    /// The frequency of the largest gap.
    pub gap_omega: f64,
}

/// `C` (`p x n`, `p ≥ 1`, finite); returns `p`.
fn output_matrix(c: &DMatrix<f64>, n: usize) -> Result<usize> {
    if c.ncols() != n || c.nrows() == 0 {
        return Err(Error::shape(
            "C",
            format!(
                "must be p x n with n = {n} (the order of A; one row per output), got {}x{}",
                c.nrows(),
                c.ncols()
            ),
        ));
    }
    validate::finite("C", c)?;
    Ok(c.nrows())
}

/// `Rn` as a `p x p` matrix and its smallest eigenvalue: `1 x 1` is a number `r > 0` meaning `r I_p`, otherwise
/// a symmetric positive definite `p x p` matrix.
fn measurement_noise(rn: &DMatrix<f64>, p: usize) -> Result<(DMatrix<f64>, f64)> {
    if rn.shape() == (1, 1) {
        let r = rn[(0, 0)];
        if !(r.is_finite() && r > 0.0) {
            return Err(Error::parameter(
                "Rn",
                format!("the measurement noise variance must be a positive finite number, got {r}"),
            ));
        }
        return Ok((DMatrix::identity(p, p) * r, r));
    }
    let rn = crate::design::riccati::weight(
        "Rn",
        rn,
        p,
        "a number, or p x p for the p outputs, rows of C",
        crate::design::riccati::Definiteness::Positive,
    )?;
    let lmin = nalgebra::SymmetricEigen::new(rn.clone()).eigenvalues.min();
    if !(lmin > 0.0) {
        return Err(Error::weight(
            "Rn",
            format!("must be positive definite, but its smallest eigenvalue is {lmin:.6e}"),
        ));
    }
    Ok((rn, lmin))
}

/// The LTR observer gain `H(q)` (`n x p`, module docs); `q0` defaults to `I`, `rn` is `1 x 1` (a variance
/// `r > 0`, meaning `r I_p`) or a `p x p` covariance.
///
/// # Errors
/// Shapes and finiteness; [`Error::Parameter`] for `q` not finite and `≥ 0`, for `q² ‖B‖₂² / λ_min(Rn)` above
/// [`MAX_NOISE_RATIO`], or a number `rn ≤ 0`; [`Error::Weight`] for `Q0` not symmetric PSD or a matrix `Rn` not
/// symmetric positive definite; [`Error::Riccati`] when `(A, C)` is not detectable.
pub fn ltr_observer(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    q: f64,
    q0: Option<&DMatrix<f64>>,
    rn: &DMatrix<f64>,
) -> Result<DMatrix<f64>> {
    let n = validate::square("A", a)?;
    validate::with_rows("B", b, n, "the order of A")?;
    let p = output_matrix(c, n)?;
    if !(q.is_finite() && q >= 0.0) {
        return Err(Error::parameter(
            "q",
            format!("the recovery parameter must be a finite number >= 0, got {q}"),
        ));
    }
    let (rn, rn_min) = measurement_noise(rn, p)?;
    // ‖B‖₂ (for one input the Euclidean norm of the column).
    let bnorm = if b.ncols() == 1 {
        b.norm()
    } else {
        b.singular_values().max()
    };
    // q² ‖B‖₂² / λ_min(Rn), computed as a product of ratios so that it cannot overflow for any finite q.
    let ratio = (q / rn_min.sqrt() * bnorm).powi(2);
    if !(ratio <= MAX_NOISE_RATIO) {
        return Err(Error::parameter(
            "q",
            format!(
                "q = {q:e} makes the fictitious noise ratio q² ‖B‖² / Rn = {ratio:.3e}, above {MAX_NOISE_RATIO:e}: the \
                 steady-state Kalman equation is then too close to its noise-free limit to be solved reliably; use \
                 q <= {:.3e}",
                MAX_NOISE_RATIO.sqrt() * rn_min.sqrt() / bnorm
            ),
        ));
    }
    let q0 = match q0 {
        Some(m) => crate::design::riccati::weight(
            "Q0",
            m,
            n,
            "the order of A",
            crate::design::riccati::Definiteness::Semidefinite,
        )?,
        None => DMatrix::identity(n, n),
    };
    let qn = q0 + b * b.transpose() * (q * q);
    let h = kalman_gain(a, c, &qn, &rn)?;
    validate::finite_output("the observer gain H", h.iter())?;
    Ok(h)
}

/// `ω` for a message: plain where that is short, in exponent form otherwise (`1e-300`, not 300 digits).
fn fmt_omega(w: f64) -> String {
    if w == 0.0 || (1e-3..1e4).contains(&w.abs()) || !w.is_finite() {
        format!("{w}")
    } else {
        format!("{w:e}")
    }
}

fn solve(m: DMatrix<Complex<f64>>, rhs: DMatrix<Complex<f64>>, what: &str, w: f64) -> Result<DMatrix<Complex<f64>>> {
    m.lu().solve(&rhs).ok_or_else(|| Error::Numerical {
        detail: format!(
            "{what} is singular at ω = {} rad/sample (a pole on the unit circle); omit that frequency",
            fmt_omega(w)
        ),
    })
}

/// `vᵀ x` for a real `v` (`n x k`) and a complex `x` (`n x j`): entry `(r, s)` is `Σᵢ x[i, s] v[i, r]`, summed in
/// order.
fn tmul(v: &DMatrix<f64>, x: &DMatrix<Complex<f64>>) -> DMatrix<Complex<f64>> {
    DMatrix::from_fn(v.ncols(), x.ncols(), |r, s| {
        (0..v.nrows()).map(|i| x[(i, s)] * v[(i, r)]).sum()
    })
}

/// `x y` for complex matrices, each entry summed in order.
fn cmul(x: &DMatrix<Complex<f64>>, y: &DMatrix<Complex<f64>>) -> DMatrix<Complex<f64>> {
    DMatrix::from_fn(x.nrows(), y.ncols(), |r, s| {
        (0..x.ncols()).map(|t| x[(r, t)] * y[(t, s)]).sum()
    })
}

/// `σ_max(d m⁻¹)` (`m x m`); for `1 x 1` it is `|d| / |m|`. `None` when `m` is singular.
fn relative_gap(d: &DMatrix<Complex<f64>>, m: &DMatrix<Complex<f64>>) -> Option<f64> {
    if m.shape() == (1, 1) {
        return Some(d[(0, 0)].norm() / m[(0, 0)].norm());
    }
    // Δ m = d  ⇔  mᵀ Δᵀ = dᵀ; σ_max(Δ) = σ_max(Δᵀ).
    let dt = m.transpose().lu().solve(&d.transpose())?;
    Some(dt.singular_values().max())
}

/// The loop transfers of the boundary-layer loop at the plant input (module docs) at frequencies `omega`
/// (rad/sample, in `(0, π]`), for the design `(A, B, C, G, H)` (`B`: `n x m`, `C`: `p x n`, `G`: `m x n`, `H`:
/// `n x p`) and `γᵢ = 1 − Kᵢ/φᵢ` (`gammas`: one number for every input, or one per input).
///
/// # Errors
/// Shapes and finiteness; [`Error::Surface`] for `G B` singular; [`Error::Parameter`] for `gamma` not finite or
/// frequencies outside `(0, π]` or none; [`Error::Numerical`] when a frequency hits a pole on the unit circle
/// or `I + L_sf` is singular there.
pub fn loop_transfer(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    g: &DMatrix<f64>,
    h: &DMatrix<f64>,
    gammas: &[f64],
    omega: &[f64],
) -> Result<LoopTransfer> {
    let n = validate::square("A", a)?;
    let m = validate::with_rows("B", b, n, "the order of A")?;
    let p = output_matrix(c, n)?;
    validate::exact("G", g, m, n, "one row per input, one column per state")?;
    validate::exact("H", h, n, p, "one row per state, one column per output")?;
    let gammas: Vec<f64> = match gammas.len() {
        1 => vec![gammas[0]; m],
        l if l == m => gammas.to_vec(),
        l => {
            return Err(Error::shape(
                "gamma",
                format!("must be one number or one per input (m = {m}), got {l}"),
            ))
        }
    };
    if let Some(gm) = gammas.iter().find(|v| !v.is_finite()) {
        return Err(Error::parameter("gamma", format!("must be finite, got {gm}")));
    }
    if omega.is_empty() {
        return Err(Error::parameter("omega", "at least one frequency is needed"));
    }
    if let Some(w) = omega.iter().find(|w| !(**w > 0.0 && **w <= std::f64::consts::PI)) {
        return Err(Error::parameter(
            "omega",
            format!("frequencies must lie in (0, π] rad/sample, got {}", fmt_omega(*w)),
        ));
    }
    let (gb, gb_inv) = validate::surface_gb_matrix(g, b)?;
    // Lᵀ = (Gᵀ Γ − Aᵀ Gᵀ) (G B)⁻ᵀ (n x m); for one input (G γ − Aᵀ G) / (G B).
    let gt = g.transpose();
    let mut gg = gt.clone();
    for (j, gm) in gammas.iter().enumerate() {
        gg.column_mut(j).scale_mut(*gm);
    }
    let x = gg - a.tr_mul(&gt);
    let l = if m == 1 {
        x / gb[0]
    } else {
        x * DMatrix::from_row_slice(m, m, &gb_inv).transpose()
    };
    let cplx = |m: &DMatrix<f64>| m.map(|v| Complex::new(v, 0.0));
    let ac = cplx(a);
    let aoc = cplx(&(a - h * c));
    let bc = cplx(b);
    let mut rhs = DMatrix::zeros(n, m + p);
    rhs.columns_mut(0, m).copy_from(&bc);
    rhs.columns_mut(m, p).copy_from(&cplx(h));
    let ct = c.transpose();
    let eye_m = DMatrix::<Complex<f64>>::identity(m, m);
    let mut lo = Vec::with_capacity(omega.len());
    let mut ls = Vec::with_capacity(omega.len());
    let mut gaps = Vec::with_capacity(omega.len());
    let (mut gap, mut gap_omega) = (0.0f64, omega[0]);
    for &w in omega {
        let z = Complex::new(w.cos(), w.sin());
        let eye = DMatrix::<Complex<f64>>::identity(n, n) * z;
        let xb = solve(&eye - &ac, bc.clone(), "zI − A", w)?;
        let xo = solve(&eye - &aoc, rhs.clone(), "zI − A + HC", w)?;
        let l_sf = -tmul(&l, &xb);
        let plant = tmul(&ct, &xb);
        let lpb = tmul(&l, &xo.columns(0, m).into_owned());
        let lph = tmul(&l, &xo.columns(m, p).into_owned());
        let k = solve(&eye_m - lpb, lph, "I − L Φ B", w)?;
        let l_obs = -cmul(&k, &plant);
        let rel = relative_gap(&(&l_obs - &l_sf), &(&eye_m + &l_sf)).unwrap_or(f64::INFINITY);
        if !rel.is_finite() {
            return Err(Error::Numerical {
                detail: format!("the loop transfer is not finite at ω = {} rad/sample", fmt_omega(w)),
            });
        }
        if rel > gap {
            gap = rel;
            gap_omega = w;
        }
        lo.push(l_obs);
        ls.push(l_sf);
        gaps.push(rel);
    }
    Ok(LoopTransfer {
        omega: omega.to_vec(),
        observer: lo,
        state_feedback: ls,
        gaps,
        gap,
        gap_omega,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::testutil::rnd;
    use nalgebra::DVector;

    /// The thesis' reduced two-state model `(A, B, C)`, shared with the frequency-shaped tests.
    pub(crate) fn reduced() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        (
            DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.02, 1.0]),
            DMatrix::from_column_slice(2, 1, &[0.02, 0.0002]),
            DMatrix::from_row_slice(1, 2, &[0.0, 1.12133]),
        )
    }

    fn one(r: f64) -> DMatrix<f64> {
        DMatrix::from_element(1, 1, r)
    }

    /// The regular-form `lqsmc` surface (`m x n`): the tests' one call into the surface designs.
    pub(crate) fn lqsmc_g(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
        crate::design::surface::lqsmc(a, b, q, crate::design::surface::Route::Regular).map(|s| s.g)
    }

    /// The `lqsmc` surface of [`reduced`] with `Q = diag(5, 100)` (`1 x 2`).
    fn reduced_lqsmc(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
        lqsmc_g(
            a,
            b,
            &DMatrix::from_diagonal(&DVector::from_column_slice(&[5.0, 100.0])),
        )
        .unwrap()
    }

    fn grid() -> Vec<f64> {
        (0..200)
            .map(|i| 1e-3 * (std::f64::consts::PI / 1e-3).powf(i as f64 / 199.0))
            .collect()
    }

    fn cm(m: &DMatrix<f64>) -> DMatrix<Complex<f64>> {
        m.map(|v| Complex::new(v, 0.0))
    }

    /// `L_obs = −K(z) P(z)` with the controller written as one system, `x̂' = (A − HC + BL) x̂ + H y`, `u = L x̂`,
    /// and `L_sf = −L (zI − A)⁻¹ B`, by plain inverses (the routine uses the two resolvents instead).
    fn direct(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        c: &DMatrix<f64>,
        l: &DMatrix<f64>,
        h: &DMatrix<f64>,
        w: f64,
    ) -> (DMatrix<Complex<f64>>, DMatrix<Complex<f64>>) {
        let n = a.nrows();
        let z = Complex::new(w.cos(), w.sin());
        let ak = a - h * c + b * l;
        let rk = (DMatrix::identity(n, n) * z - cm(&ak)).try_inverse().unwrap();
        let rp = (DMatrix::identity(n, n) * z - cm(a)).try_inverse().unwrap();
        let kz = cm(l) * rk * cm(h);
        let pz = cm(c) * &rp * cm(b);
        (-(kz * pz), -(cm(l) * rp * cm(b)))
    }

    /// A seeded random `(A, B, C)` with `m` inputs and `p` outputs.
    fn random_system(n: usize, m: usize, p: usize, seed: &mut u64) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        (
            DMatrix::from_fn(n, n, |_, _| rnd(seed) * 1.1 / (n as f64).sqrt()),
            DMatrix::from_fn(n, m, |_, _| rnd(seed)),
            DMatrix::from_fn(p, n, |_, _| rnd(seed)),
        )
    }

    #[test]
    fn observer_loop_equals_the_series_connection_of_controller_and_plant() {
        let (a, b, c) = reduced();
        let g = reduced_lqsmc(&a, &b);
        let h = ltr_observer(&a, &b, &c, 10.0, None, &one(1.0)).unwrap();
        let w = 0.3;
        let lt = loop_transfer(&a, &b, &c, &g, &h, &[0.75], &[w]).unwrap();
        let gb = (&g * &b)[(0, 0)];
        let l = (&g * 0.75 - &g * &a) / gb;
        let (lo, ls) = direct(&a, &b, &c, &l, &h, w);
        assert!((&lt.observer[0] - &lo).norm() < 1e-10 * lo.norm());
        assert!((&lt.state_feedback[0] - &ls).norm() < 1e-10 * ls.norm());
    }

    #[test]
    fn several_channels_equal_the_series_connection_and_the_singular_value_gap() {
        // m, p in {1, 2, 3}: the m x m loop transfers against plain inverses, the gap against the largest
        // eigenvalue of Δᴴ Δ, Δ = (L_obs − L_sf)(I + L_sf)⁻¹ by an explicit inverse.
        let mut seed = 17u64;
        let mut tested = 0;
        for m in 1..=3 {
            for p in 1..=3 {
                let n = m.max(p) + 2;
                let (a, b, c) = random_system(n, m, p, &mut seed);
                let Ok(g) = lqsmc_g(&a, &b, &DMatrix::identity(n, n)) else {
                    continue;
                };
                let Ok(h) = ltr_observer(&a, &b, &c, 3.0, None, &one(0.5)) else {
                    continue;
                };
                let gammas: Vec<f64> = (0..m).map(|i| 0.5 + 0.1 * i as f64).collect();
                let ws = [0.05, 0.4, 1.3, 2.9];
                let lt = loop_transfer(&a, &b, &c, &g, &h, &gammas, &ws).unwrap();
                let gam = DMatrix::from_diagonal(&DVector::from_column_slice(&gammas));
                let l = (&g * &b).try_inverse().unwrap() * (&gam * &g - &g * &a);
                let mut top: f64 = 0.0;
                for (k, &w) in ws.iter().enumerate() {
                    let (lo, ls) = direct(&a, &b, &c, &l, &h, w);
                    assert_eq!(lt.observer[k].shape(), (m, m));
                    assert!(
                        (&lt.observer[k] - &lo).norm() <= 1e-9 * lo.norm().max(1.0),
                        "({m}, {p}) ω = {w}"
                    );
                    assert!((&lt.state_feedback[k] - &ls).norm() <= 1e-9 * ls.norm().max(1.0));
                    let delta = (&lo - &ls) * (DMatrix::identity(m, m) + &ls).try_inverse().unwrap();
                    let herm = delta.adjoint() * &delta;
                    let lmax = nalgebra::SymmetricEigen::new(herm).eigenvalues.max();
                    assert!(
                        (lt.gaps[k] - lmax.sqrt()).abs() <= 1e-8 * lmax.sqrt().max(1e-12),
                        "({m}, {p})"
                    );
                    top = top.max(lt.gaps[k]);
                }
                assert_eq!(lt.gap, top);
                tested += 1;
            }
        }
        assert!(tested >= 7, "only {tested} of 9 (m, p) cases");
    }

    #[test]
    fn ltr_gain_solves_the_filter_riccati_equation_by_iteration() {
        // An independent steady state: the Riccati difference equation iterated to convergence, for a number
        // Rn and a matrix Rn, m, p = 2, 3.
        let mut seed = 2u64;
        for (m, p) in [(2, 2), (3, 2), (2, 3), (1, 3)] {
            let n = 4;
            let (a, b, c) = random_system(n, m, p, &mut seed);
            let a = a * 0.8;
            let lr = DMatrix::from_fn(p, p, |_, _| rnd(&mut seed));
            let rn = &lr * lr.transpose() + DMatrix::identity(p, p) * 0.3;
            for (rarg, rmat) in [(one(0.7), DMatrix::identity(p, p) * 0.7), (rn.clone(), rn.clone())] {
                let q0 = DMatrix::identity(n, n) * 0.01;
                let h = ltr_observer(&a, &b, &c, 2.0, Some(&q0), &rarg).unwrap();
                let qn = &q0 + &b * b.transpose() * 4.0;
                let mut pm = DMatrix::identity(n, n);
                for _ in 0..5000 {
                    let s = &c * &pm * c.transpose() + &rmat;
                    let k = &a * &pm * c.transpose() * s.try_inverse().unwrap();
                    pm = &a * &pm * a.transpose() + &qn - &k * &c * &pm * a.transpose();
                    pm = (&pm + pm.transpose()) * 0.5;
                }
                let hi = &a * &pm * c.transpose() * (&c * &pm * c.transpose() + &rmat).try_inverse().unwrap();
                assert_eq!(h.shape(), (n, p));
                assert!((&h - &hi).amax() <= 1e-8 * hi.amax(), "({m}, {p}): {h} vs {hi}");
            }
        }
    }

    #[test]
    fn gap_shrinks_as_q_grows_but_not_to_zero_with_a_prediction_estimator() {
        // With a prediction estimator the recovery stops short (Maciejowski 1985), wherever the zero is (one
        // observer pole goes to the zero-order-hold zero at z = −1 here; a plant with its zero at ±1/3 has the same
        // limit, tests/analysis/test_chapter5.py). The gap falls from 1.14 (q = 0) to 0.45 (q = 1e4) and then rises to its
        // limit 0.50.
        let (a, b, c) = reduced();
        let g = reduced_lqsmc(&a, &b);
        let gaps: Vec<f64> = [0.0, 1e2, 1e4, 1e8]
            .iter()
            .map(|&q| {
                let h = ltr_observer(&a, &b, &c, q, Some(&(DMatrix::identity(2, 2) * 1e-6)), &one(1.0)).unwrap();
                loop_transfer(&a, &b, &c, &g, &h, &[0.75], &grid()).unwrap().gap
            })
            .collect();
        assert!(gaps[0] > gaps[1] && gaps[1] > gaps[2], "{gaps:?}");
        assert!(gaps[2] < 0.5 * gaps[0], "{gaps:?}");
        assert!(gaps[3] > gaps[2] && gaps[3] > 0.3, "{gaps:?}");
    }

    #[test]
    fn two_decoupled_channels_have_the_gap_of_the_worse_one() {
        // Two copies of the reduced model side by side (block-diagonal A, B, C, G, H): the loop transfers are
        // block diagonal and the gap is the larger of the two single-channel gaps.
        let (a, b, c) = reduced();
        let g = reduced_lqsmc(&a, &b);
        let q0 = DMatrix::identity(2, 2) * 1e-6;
        let h1 = ltr_observer(&a, &b, &c, 1e2, Some(&q0), &one(1.0)).unwrap();
        let h2 = ltr_observer(&a, &b, &c, 1e4, Some(&q0), &one(1.0)).unwrap();
        let blk = |x: &DMatrix<f64>, y: &DMatrix<f64>| {
            let mut z = DMatrix::zeros(x.nrows() + y.nrows(), x.ncols() + y.ncols());
            z.view_mut((0, 0), x.shape()).copy_from(x);
            z.view_mut(x.shape(), y.shape()).copy_from(y);
            z
        };
        let w = grid();
        let g1 = loop_transfer(&a, &b, &c, &g, &h1, &[0.75], &w).unwrap();
        let g2 = loop_transfer(&a, &b, &c, &g, &h2, &[0.5], &w).unwrap();
        let both = loop_transfer(
            &blk(&a, &a),
            &blk(&b, &b),
            &blk(&c, &c),
            &blk(&g, &g),
            &blk(&h1, &h2),
            &[0.75, 0.5],
            &w,
        )
        .unwrap();
        for k in 0..w.len() {
            let want = g1.gaps[k].max(g2.gaps[k]);
            assert!((both.gaps[k] - want).abs() <= 1e-9 * want, "{k}");
            assert!(
                (both.observer[k][(0, 0)] - g1.observer[k][(0, 0)]).norm() <= 1e-12 * g1.observer[k][(0, 0)].norm()
            );
            assert!(both.observer[k][(0, 1)].norm() == 0.0 && both.observer[k][(1, 0)].norm() == 0.0);
        }
    }

    #[test]
    fn noise_ratio_limit_solves_at_the_bound_and_refuses_beyond() {
        // At q² ‖B‖² / Rn = MAX_NOISE_RATIO the Kalman equation is still solved (a stable A − HC); beyond it the
        // request is refused naming q, where the solver used to fail or succeed by chance.
        let (a, b, c) = reduced();
        let q0 = DMatrix::identity(2, 2) * 1e-6;
        let at_bound = MAX_NOISE_RATIO.sqrt() / b.norm() * (1.0 - 1e-12);
        let h = ltr_observer(&a, &b, &c, at_bound, Some(&q0), &one(1.0)).unwrap();
        let f = &a - &h * &c;
        let rho = f.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max);
        assert!(rho < 1.0, "{rho}");
        let e = ltr_observer(&a, &b, &c, at_bound * 1.01, Some(&q0), &one(1.0))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("q:") && e.contains("noise ratio"), "{e}");
        for q in [1e12, 1e50, 1e300, f64::MAX] {
            assert!(ltr_observer(&a, &b, &c, q, Some(&q0), &one(1.0))
                .unwrap_err()
                .to_string()
                .starts_with("q:"));
        }
    }

    #[test]
    fn noise_ratio_uses_the_largest_singular_value_of_b_and_the_smallest_eigenvalue_of_rn() {
        // Two inputs, two outputs: the bound sits at q = 1e8 sqrt(λ_min(Rn)) / σ_max(B).
        let a = DMatrix::from_row_slice(3, 3, &[0.9, 0.1, 0.0, 0.0, 0.8, 0.2, 0.1, 0.0, 0.7]);
        let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 3.0, 0.0, 0.0]);
        let c = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 0.0, 1.0, 1.0]);
        let rn = DMatrix::from_diagonal(&DVector::from_column_slice(&[4.0, 0.25]));
        let q_max = 1e8 * 0.5 / 3.0;
        assert!(ltr_observer(&a, &b, &c, q_max * (1.0 - 1e-9), None, &rn).is_ok());
        let e = ltr_observer(&a, &b, &c, q_max * (1.0 + 1e-9), None, &rn)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("q:"), "{e}");
    }

    #[test]
    fn bad_inputs_are_named() {
        let (a, b, c) = reduced();
        assert!(ltr_observer(&a, &b, &c, -1.0, None, &one(1.0))
            .unwrap_err()
            .to_string()
            .starts_with("q:"));
        assert!(ltr_observer(&a, &b, &c, 1.0, None, &one(0.0))
            .unwrap_err()
            .to_string()
            .starts_with("Rn:"));
        let c2 = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]);
        let e = ltr_observer(&a, &b, &c2, 1.0, None, &DMatrix::identity(3, 3)).unwrap_err();
        assert!(e.to_string().starts_with("Rn:"), "{e}");
        let e = ltr_observer(
            &a,
            &b,
            &c2,
            1.0,
            None,
            &DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]),
        )
        .unwrap_err();
        assert!(
            e.to_string().starts_with("Rn:") && e.to_string().contains("positive definite"),
            "{e}"
        );
        let e = ltr_observer(&a, &b, &DMatrix::zeros(1, 3), 1.0, None, &one(1.0)).unwrap_err();
        assert!(e.to_string().starts_with("C:"), "{e}");
        let g = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
        let h = DMatrix::from_column_slice(2, 1, &[1.0, 1.0]);
        assert!(loop_transfer(&a, &b, &c, &g, &h, &[0.75], &[4.0])
            .unwrap_err()
            .to_string()
            .starts_with("omega:"));
        assert!(loop_transfer(&a, &b, &c, &g, &h, &[0.75], &[])
            .unwrap_err()
            .to_string()
            .starts_with("omega:"));
        assert!(loop_transfer(&a, &b, &c, &g, &h, &[0.75, 0.5], &[1.0])
            .unwrap_err()
            .to_string()
            .starts_with("gamma:"));
        assert!(loop_transfer(&a, &b, &c, &g, &h, &[f64::NAN], &[1.0])
            .unwrap_err()
            .to_string()
            .starts_with("gamma:"));
        assert!(loop_transfer(&a, &b, &c, &g, &DMatrix::zeros(2, 2), &[0.75], &[1.0])
            .unwrap_err()
            .to_string()
            .starts_with("H:"));
        assert!(loop_transfer(&a, &b, &c, &DMatrix::zeros(2, 2), &h, &[0.75], &[1.0])
            .unwrap_err()
            .to_string()
            .starts_with("G:"));
        // ω so small that z = 1 exactly hits the double integrator's pole: a short message, not 300 digits.
        let e = loop_transfer(&a, &b, &c, &g, &h, &[0.75], &[1e-300])
            .unwrap_err()
            .to_string();
        assert!(e.contains("ω = 1e-300 rad/sample"), "{e}");
    }
}
