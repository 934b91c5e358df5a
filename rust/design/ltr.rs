//! Chapter 5, second direction: LQG/LTR observers for the boundary-layer loop (single input, single output).
//!
//! **The observer.** Doyle & Stein's loop transfer recovery at the plant input (IEEE TAC 24, 1979): a Kalman
//! gain designed with fictitious process noise entering with the input,
//!
//! ```text
//! Q_n(q) = Q₀ + q² B Bᵀ,   R_n,     H(q) = kalman_gain(A, C, Q_n(q), R_n),
//! ```
//!
//! ([`kalman_gain`]),
//! in the one-step *prediction* form of the observer (3.2) the loop uses. As `q → ∞` the observer-based loop
//! transfer approaches the state-feedback one in continuous time for minimum-phase plants; in discrete time with
//! a prediction estimator the recovery is only approximate (Maciejowski, IEE Proc. D 132, 1985): the limit is
//! not the state-feedback loop. [`loop_transfer`] measures how far it gets.
//!
//! **The loops.** Inside the boundary layer, in regulation, the law (3.3) is linear, `u = L x̂`,
//! `L = G (γ I − A) / (G B)`, `γ = 1 − K/φ`. Broken at the plant input (the plant receives `u_p`, the controller
//! returns `u`), with `z = e^{jω}`:
//!
//! ```text
//! state feedback:   L_sf(z)  = −L (zI − A)⁻¹ B,
//! observer:         L_obs(z) = −K(z) P(z),   P(z) = C (zI − A)⁻¹ B,
//!                   K(z) = L Φ(z) H / (1 − L Φ(z) B),   Φ(z) = (zI − A + H C)⁻¹,
//! ```
//!
//! `K(z)` the controller from `y` to `u` (observer and law; the observer is fed the controller's own `u`).
//! The gap reported is `max_ω |L_obs − L_sf| / |1 + L_sf|`: the relative change of the return difference
//! `1 + L` (so of the sensitivity and of the stability margins at the plant input) that the observer causes.

use nalgebra::{Complex, DMatrix, DVector};

use crate::design::observer::kalman_gain;
use crate::error::{Error, Result};
use crate::validate;

/// Largest noise ratio `q² ‖B‖² / Rn` accepted: beyond it the steady-state Kalman equation is too close to its
/// singular (noise-free measurement) limit for the Riccati solver to resolve reliably (measured: the double
/// integrator with `Q₀ = 10⁻⁶ I` failed between ratios of about 10²⁴ and 10¹⁰⁰, and sometimes succeeded).
pub const MAX_NOISE_RATIO: f64 = 1e16;

/// The loop transfers at the plant input over frequency, and their largest relative gap.
#[derive(Clone, Debug)]
pub struct LoopTransfer {
    /// Frequencies `ω`, rad/sample (`0 < ω ≤ π`).
    pub omega: Vec<f64>,
    /// `L_obs(e^{jω})`.
    pub observer: Vec<Complex<f64>>,
    /// `L_sf(e^{jω})`.
    pub state_feedback: Vec<Complex<f64>>,
    /// `max_ω |L_obs − L_sf| / |1 + L_sf|`.
    pub gap: f64,
    /// The frequency of the largest gap.
    pub gap_omega: f64,
}

/// The LTR observer gain `H(q)` (module docs); `q0` defaults to `I`, `rn > 0` is the measurement variance.
///
/// # Errors
/// Shapes and finiteness; [`Error::Parameter`] for `q` not finite and `≥ 0`, for `q² ‖B‖² / Rn` above
/// [`MAX_NOISE_RATIO`], or `rn ≤ 0`;
/// [`Error::Weight`] for `Q0` not symmetric PSD; [`Error::Riccati`] when `(A, C)` is not detectable.
pub fn ltr_observer(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    c: &DVector<f64>,
    q: f64,
    q0: Option<&DMatrix<f64>>,
    rn: f64,
) -> Result<DVector<f64>> {
    let n = validate::square("A", a)?;
    validate::vec_len("B", b, n, "the order of A")?;
    validate::vec_len("C", c, n, "the order of A")?;
    if !(q.is_finite() && q >= 0.0) {
        return Err(Error::parameter(
            "q",
            format!("the recovery parameter must be a finite number >= 0, got {q}"),
        ));
    }
    if !(rn.is_finite() && rn > 0.0) {
        return Err(Error::parameter(
            "Rn",
            format!("the measurement noise variance must be a positive finite number, got {rn}"),
        ));
    }
    // q² ‖B‖² / Rn, computed as a product of ratios so that it cannot overflow for any finite q.
    let ratio = (q / rn.sqrt() * b.norm()).powi(2);
    if !(ratio <= MAX_NOISE_RATIO) {
        return Err(Error::parameter(
            "q",
            format!(
                "q = {q:e} makes the fictitious noise ratio q² ‖B‖² / Rn = {ratio:.3e}, above {MAX_NOISE_RATIO:e}: the \
                 steady-state Kalman equation is then too close to its noise-free limit to be solved reliably; use \
                 q <= {:.3e}",
                MAX_NOISE_RATIO.sqrt() * rn.sqrt() / b.norm()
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
    let h = kalman_gain(
        a,
        &DMatrix::from_row_slice(1, n, c.as_slice()),
        &qn,
        &DMatrix::from_element(1, 1, rn),
    )?;
    let h = h.column(0).into_owned();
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

/// The loop transfers of the boundary-layer loop at the plant input (module docs) at frequencies `omega`
/// (rad/sample, in `(0, π]`), for the design `(A, B, C, G, H)` and `γ = 1 − K/φ`.
///
/// # Errors
/// Shapes and finiteness; [`Error::Surface`] for `G B = 0`; [`Error::Parameter`] for `gamma` not finite or
/// frequencies outside `(0, π]` or none; [`Error::Numerical`] when a frequency hits a pole on the unit circle.
pub fn loop_transfer(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    c: &DVector<f64>,
    g: &DVector<f64>,
    h: &DVector<f64>,
    gamma: f64,
    omega: &[f64],
) -> Result<LoopTransfer> {
    let n = validate::square("A", a)?;
    for (arg, v) in [("B", b), ("C", c), ("G", g), ("H", h)] {
        validate::vec_len(arg, v, n, "the order of A")?;
    }
    if !gamma.is_finite() {
        return Err(Error::parameter("gamma", format!("must be finite, got {gamma}")));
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
    let gb = validate::surface_gb(g.as_slice(), b.as_slice())?;
    let l = (g * gamma - a.tr_mul(g)) / gb; // L = G (γI − A) / (G B), as a column
    let cplx = |m: &DMatrix<f64>| m.map(|v| Complex::new(v, 0.0));
    let ac = cplx(a);
    let aoc = cplx(&(a - h * c.transpose()));
    let bc = DMatrix::from_column_slice(n, 1, b.as_slice()).map(|v| Complex::new(v, 0.0));
    let mut rhs = DMatrix::zeros(n, 2);
    for i in 0..n {
        rhs[(i, 0)] = Complex::new(b[i], 0.0);
        rhs[(i, 1)] = Complex::new(h[i], 0.0);
    }
    let dotc = |v: &DVector<f64>, x: &DMatrix<Complex<f64>>, col: usize| -> Complex<f64> {
        (0..n).map(|i| x[(i, col)] * v[i]).sum()
    };
    let (mut lo, mut ls) = (Vec::with_capacity(omega.len()), Vec::with_capacity(omega.len()));
    let (mut gap, mut gap_omega) = (0.0f64, omega[0]);
    for &w in omega {
        let z = Complex::new(w.cos(), w.sin());
        let eye = DMatrix::<Complex<f64>>::identity(n, n) * z;
        let xb = solve(&eye - &ac, bc.clone(), "zI − A", w)?;
        let xo = solve(&eye - &aoc, rhs.clone(), "zI − A + HC", w)?;
        let l_sf = -dotc(&l, &xb, 0);
        let plant = dotc(c, &xb, 0);
        let k = dotc(&l, &xo, 1) / (Complex::new(1.0, 0.0) - dotc(&l, &xo, 0));
        let l_obs = -k * plant;
        let rel = (l_obs - l_sf).norm() / (Complex::new(1.0, 0.0) + l_sf).norm();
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
    }
    Ok(LoopTransfer {
        omega: omega.to_vec(),
        observer: lo,
        state_feedback: ls,
        gap,
        gap_omega,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::design::surface::lqsmc;

    /// The thesis' reduced two-state model `(A, B, C)`, shared with the frequency-shaped tests.
    pub(crate) fn reduced() -> (DMatrix<f64>, DVector<f64>, DVector<f64>) {
        (
            DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.02, 1.0]),
            DVector::from_column_slice(&[0.02, 0.0002]),
            DVector::from_column_slice(&[0.0, 1.12133]),
        )
    }

    /// The `lqsmc` surface of [`reduced`] with `Q = diag(5, 100)`.
    fn reduced_lqsmc(a: &DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
        lqsmc(
            a,
            &crate::design::surface::column(b),
            &DMatrix::from_diagonal(&DVector::from_column_slice(&[5.0, 100.0])),
            crate::design::surface::Route::Canonical,
        )
        .unwrap()
        .row()
    }

    fn grid() -> Vec<f64> {
        (0..200)
            .map(|i| 1e-3 * (std::f64::consts::PI / 1e-3).powf(i as f64 / 199.0))
            .collect()
    }

    #[test]
    fn observer_loop_equals_the_series_connection_of_controller_and_plant() {
        // L_obs = −K(z) P(z) with K the controller written as one system, x̂' = (A − HC + BL) x̂ + H y, u = L x̂,
        // evaluated directly (the routine uses the two resolvents instead).
        let (a, b, c) = reduced();
        let g = reduced_lqsmc(&a, &b);
        let h = ltr_observer(&a, &b, &c, 10.0, None, 1.0).unwrap();
        let w = 0.3;
        let lt = loop_transfer(&a, &b, &c, &g, &h, 0.75, &[w]).unwrap();
        // Direct: controller state x̂, input y: x̂' = (A − HC + B L) x̂ + H y, u = L x̂.
        let gb = g.dot(&b);
        let l = (&g * 0.75 - a.tr_mul(&g)) / gb;
        let ak = &a - &h * c.transpose() + &b * l.transpose();
        let z = Complex::new(w.cos(), w.sin());
        let cm = |m: &DMatrix<f64>| m.map(|v| Complex::new(v, 0.0));
        let xk = (DMatrix::identity(2, 2) * z - cm(&ak))
            .lu()
            .solve(&cm(&DMatrix::from_column_slice(2, 1, h.as_slice())))
            .unwrap();
        let kz: Complex<f64> = (0..2).map(|i| xk[(i, 0)] * l[i]).sum();
        let xp = (DMatrix::identity(2, 2) * z - cm(&a))
            .lu()
            .solve(&cm(&DMatrix::from_column_slice(2, 1, b.as_slice())))
            .unwrap();
        let pz: Complex<f64> = (0..2).map(|i| xp[(i, 0)] * c[i]).sum();
        assert!((lt.observer[0] + kz * pz).norm() < 1e-10 * (kz * pz).norm());
    }

    #[test]
    fn gap_shrinks_as_q_grows_but_not_to_zero_with_a_prediction_estimator() {
        // With a prediction estimator the recovery stops short (Maciejowski 1985), wherever the zero is (one
        // observer pole goes to the zero-order-hold zero at z = −1 here; a plant with its zero at ±1/3 has the same
        // limit, tests/test_chapter5.py). The gap falls from 1.14 (q = 0) to 0.45 (q = 1e4) and then rises to its
        // limit 0.50.
        let (a, b, c) = reduced();
        let g = reduced_lqsmc(&a, &b);
        let gaps: Vec<f64> = [0.0, 1e2, 1e4, 1e8]
            .iter()
            .map(|&q| {
                let h = ltr_observer(&a, &b, &c, q, Some(&(DMatrix::identity(2, 2) * 1e-6)), 1.0).unwrap();
                loop_transfer(&a, &b, &c, &g, &h, 0.75, &grid()).unwrap().gap
            })
            .collect();
        assert!(gaps[0] > gaps[1] && gaps[1] > gaps[2], "{gaps:?}");
        assert!(gaps[2] < 0.5 * gaps[0], "{gaps:?}");
        assert!(gaps[3] > gaps[2] && gaps[3] > 0.3, "{gaps:?}");
    }

    #[test]
    fn noise_ratio_limit_solves_at_the_bound_and_refuses_beyond() {
        // At q² ‖B‖² / Rn = MAX_NOISE_RATIO the Kalman equation is still solved (a stable A − HC); beyond it the
        // request is refused naming q, where the solver used to fail or succeed by chance.
        let (a, b, c) = reduced();
        let q0 = DMatrix::identity(2, 2) * 1e-6;
        let at_bound = MAX_NOISE_RATIO.sqrt() / b.norm() * (1.0 - 1e-12);
        let h = ltr_observer(&a, &b, &c, at_bound, Some(&q0), 1.0).unwrap();
        let f = &a - &h * c.transpose();
        let rho = f.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max);
        assert!(rho < 1.0, "{rho}");
        let e = ltr_observer(&a, &b, &c, at_bound * 1.01, Some(&q0), 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("q:") && e.contains("noise ratio"), "{e}");
        for q in [1e12, 1e50, 1e300, f64::MAX] {
            assert!(ltr_observer(&a, &b, &c, q, Some(&q0), 1.0)
                .unwrap_err()
                .to_string()
                .starts_with("q:"));
        }
    }

    #[test]
    fn bad_inputs_are_named() {
        let (a, b, c) = reduced();
        assert!(ltr_observer(&a, &b, &c, -1.0, None, 1.0)
            .unwrap_err()
            .to_string()
            .starts_with("q:"));
        assert!(ltr_observer(&a, &b, &c, 1.0, None, 0.0)
            .unwrap_err()
            .to_string()
            .starts_with("Rn:"));
        let g = DVector::from_column_slice(&[1.0, 1.0]);
        let h = DVector::from_column_slice(&[1.0, 1.0]);
        assert!(loop_transfer(&a, &b, &c, &g, &h, 0.75, &[4.0])
            .unwrap_err()
            .to_string()
            .starts_with("omega:"));
        assert!(loop_transfer(&a, &b, &c, &g, &h, 0.75, &[])
            .unwrap_err()
            .to_string()
            .starts_with("omega:"));
        // ω so small that z = 1 exactly hits the double integrator's pole: a short message, not 300 digits.
        let e = loop_transfer(&a, &b, &c, &g, &h, 0.75, &[1e-300])
            .unwrap_err()
            .to_string();
        assert!(e.contains("ω = 1e-300 rad/sample"), "{e}");
    }
}
