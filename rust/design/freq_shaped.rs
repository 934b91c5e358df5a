//! Chapter 5, third direction: frequency-shaped sliding surfaces, for `m ≥ 1` inputs and `k ≥ 1` weighted
//! signals.
//!
//! Frequency-shaped LQ (Gupta, IEEE TAC 25, 1980; for sliding surfaces Young & Özgüner, 1993) weights signals
//! of the state through filters, so that the cost emphasises the frequencies of interest. Here, in discrete
//! time, the `k` signals `z = C_z x` (`C_z`: `k x n`, one row per signal — `C_z = C` weights the `p` outputs)
//! each drive a single-input, single-output weighting filter of their own (or all the same one),
//!
//! ```text
//! x_{f,i}(k+1) = A_{f,i} x_{f,i}(k) + B_{f,i} z_i(k),     z_{f,i}(k) = C_{f,i} x_{f,i}(k) + D_{f,i} z_i(k),
//! ```
//!
//! that is one block-diagonal filter `(A_f, B_f, C_f, D_f) = blkdiag(…)` of order `n_f = Σ n_{f,i}` driven by
//! `z`. It augments the design model,
//!
//! ```text
//! x_a = [x; x_f],   A_a = ⎡A        0  ⎤,   B_a = ⎡B⎤   (B: n x m),
//!                         ⎣B_f C_z  A_f⎦          ⎣0⎦
//! ```
//!
//! and `lqsmc` (Section 3.5.2; the regular-form design for `m > 1`) on `(A_a, B_a)` with the cost
//! `Σ xᵀ Q x + Σᵢ wᵢ z_{f,i}²`, i.e. `Q_a = blkdiag(Q, 0) + Σᵢ wᵢ rᵢ rᵢᵀ`, `rᵢ = [D_{f,i} C_{z,i}ᵀ; C_{f,i}ᵀ]`
//! (`C_{f,i}ᵀ` in the rows of filter `i`), gives the surface `G_a = [G_x, G_f]` (`m x (n + n_f)`):
//! `s = G_x x̃ + G_f x̃_f`, `x̃_f` the filtered tracking error.
//!
//! **Choice.** A filter per signal (SISO filters) rather than a general `k`-input, `k`-output weighting: it is
//! what frequency-shaping of each output needs, keeps each weight's meaning, and the block-diagonal filter is
//! the general case's structure for independent signals. Cross-coupled weightings are not offered.
//!
//! **What does not generalise.** A pole shared by the filters of `r` signals is an eigenvalue of `A_a` with `r`
//! independent eigenvectors, which fewer than `r` inputs cannot control: one filter applied to each of `k`
//! signals needs `k ≤ m`, and more signals than inputs need filters with different poles.
//! [`frequency_shaped_lqsmc`] refuses such a weighting, naming it.
//!
//! **Running it.** The controller needs the filter states. They are the augmented model's last `n_f` states, and
//! the observer (3.2) on the augmented model with gain `H_a = [H; 0]` and output `C_a = [C, 0]` propagates them
//! exactly as the filter driven by the estimate: `x̂_f(k) = A_f x̂_f(k−1) + B_f C_z x̂(k−1)`, while `x̂` is the
//! unaugmented observer's. With desired states `x_{d,a} = [x_d; x_{d,f}]`, `x_{d,f}` the same filter driven by
//! `C_z x_d` (a trajectory of the augmented model), `x_{d,f} − x̂_f` is the filtered estimated tracking error and
//! the law (3.3) on the augmented model is the frequency-shaped law. So the existing loop runs the
//! frequency-shaped controller unchanged, against the unaugmented plant (a plant of another order).
//!
//! [`resonant_filter`] is the weighting used on the beam: the zero-order-hold discretisation of the band-pass
//! `2ζω s / (s² + 2ζω s + ω²)` (unit gain at `ω = 2πf`).

use nalgebra::{DMatrix, DVector};

use crate::design::c2d::c2d;
use crate::design::riccati;
use crate::error::{Error, Result};
use crate::validate;

/// A discrete single-input, single-output weighting filter `(A_f, B_f, C_f, D_f)` (one per weighted signal).
#[derive(Clone, Debug)]
pub struct WeightingFilter {
    /// `A_f` (`n_f x n_f`).
    pub a: DMatrix<f64>,
    /// `B_f` (`n_f`).
    pub b: DVector<f64>,
    /// `C_f` (`n_f`).
    pub c: DVector<f64>,
    /// `D_f`.
    pub d: f64,
}

impl WeightingFilter {
    /// Checks shapes and finiteness (naming `filter A`, …) and that `A_f` is stable (the filter states are
    /// controller states that run open loop); returns `n_f`.
    pub fn validate(&self) -> Result<usize> {
        let nf = validate::square("filter A", &self.a)?;
        validate::vec_len("filter B", &self.b, nf, "the order of the filter's A")?;
        validate::vec_len("filter C", &self.c, nf, "the order of the filter's A")?;
        validate::finite_vec("filter B", &self.b)?;
        validate::finite_vec("filter C", &self.c)?;
        if !self.d.is_finite() {
            return Err(Error::parameter("filter D", format!("must be finite, got {}", self.d)));
        }
        let rho = crate::eig::spectral_radius(&self.a)?;
        if !(rho < 1.0) {
            return Err(Error::parameter(
                "filter A",
                format!("the weighting filter must be stable (its states run open loop in the controller), ρ = {rho}"),
            ));
        }
        Ok(nf)
    }
}

/// The discrete resonant (band-pass) weighting of the module docs at `f_hz`, damping `zeta`, period `ts`.
///
/// # Errors
/// [`Error::Parameter`] naming `f_hz` (not in `(0, 1/(2 Ts))`), `zeta` (not in `(0, 1]`) or `Ts`.
pub fn resonant_filter(f_hz: f64, zeta: f64, ts: f64) -> Result<WeightingFilter> {
    if !(ts.is_finite() && ts > 0.0) {
        return Err(Error::parameter(
            "Ts",
            format!("must be a positive finite number, got {ts}"),
        ));
    }
    if !(f_hz > 0.0 && f_hz < 0.5 / ts) {
        return Err(Error::parameter(
            "f_hz",
            format!(
                "must lie between 0 and the Nyquist frequency {} Hz, got {f_hz}",
                0.5 / ts
            ),
        ));
    }
    if !(zeta > 0.0 && zeta <= 1.0) {
        return Err(Error::parameter("zeta", format!("must lie in (0, 1], got {zeta}")));
    }
    let w = 2.0 * std::f64::consts::PI * f_hz;
    let ac = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w * w, -2.0 * zeta * w]);
    let bc = DMatrix::from_column_slice(2, 1, &[0.0, 1.0]);
    let (a, b) = c2d(&ac, &bc, ts)?;
    Ok(WeightingFilter {
        a,
        b: b.column(0).into_owned(),
        c: DVector::from_column_slice(&[0.0, 2.0 * zeta * w]),
        d: 0.0,
    })
}

/// The filters for `k` signals: one for each, or a single one for all.
fn filters_for(filters: &[WeightingFilter], k: usize) -> Result<Vec<&WeightingFilter>> {
    match filters.len() {
        1 => Ok(vec![&filters[0]; k]),
        l if l == k => Ok(filters.iter().collect()),
        l => Err(Error::shape(
            "weighting",
            format!("must be one filter, or one per weighted signal (k = {k} rows of Cz), got {l}"),
        )),
    }
}

/// `C_z` (`k x n`, `k ≥ 1`, finite); returns `k`.
fn signal_matrix(cz: &DMatrix<f64>, n: usize) -> Result<usize> {
    if cz.ncols() != n || cz.nrows() == 0 {
        return Err(Error::shape(
            "Cz",
            format!(
                "must be k x n with n = {n} (the order of A; one row per weighted signal), got {}x{}",
                cz.nrows(),
                cz.ncols()
            ),
        ));
    }
    validate::finite("Cz", cz)?;
    Ok(cz.nrows())
}

/// `(A_a, B_a)` of the module docs: `B` is `n x m`, `C_z` is `k x n`, `filters` one per row of `C_z` or a
/// single one for every row.
///
/// # Errors
/// Shapes and finiteness of `A`, `B`, `Cz` and the filters; a filter count other than 1 or `k` (naming
/// `weighting`); an unstable filter.
pub fn augment(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    cz: &DMatrix<f64>,
    filters: &[WeightingFilter],
) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    let (n, m) = crate::design::regular::validate_inputs(a, b)?;
    let k = signal_matrix(cz, n)?;
    let fs = filters_for(filters, k)?;
    let orders = fs.iter().map(|f| f.validate()).collect::<Result<Vec<usize>>>()?;
    let nf: usize = orders.iter().sum();
    let mut aa = DMatrix::zeros(n + nf, n + nf);
    aa.view_mut((0, 0), (n, n)).copy_from(a);
    let mut at = n;
    for (i, (f, o)) in fs.iter().zip(&orders).enumerate() {
        aa.view_mut((at, 0), (*o, n)).copy_from(&(&f.b * cz.row(i)));
        aa.view_mut((at, at), (*o, *o)).copy_from(&f.a);
        at += o;
    }
    let mut ba = DMatrix::zeros(n + nf, m);
    ba.rows_mut(0, n).copy_from(b);
    Ok((aa, ba))
}

/// A frequency-shaped surface and the augmented design it lives on.
#[derive(Clone, Debug)]
pub struct FrequencyShaped {
    /// `G_a = [G_x, G_f]` (`m x (n + n_f)`).
    pub g: DMatrix<f64>,
    /// `A_a`.
    pub a: DMatrix<f64>,
    /// `B_a` (`(n + n_f) x m`).
    pub b: DMatrix<f64>,
    /// `Q_a = blkdiag(Q, 0) + Σᵢ wᵢ rᵢ rᵢᵀ`.
    pub q: DMatrix<f64>,
}

/// Refuses filters of which more than `m` share a pole: a pole `λ` of `r` filter blocks is an eigenvalue of `A_a`
/// of geometric multiplicity at least `r`, which `m < r` inputs cannot control (the left eigenvectors
/// `[v₁; v₂]` of `λ` form an `r`-dimensional family and `vᵀ B_a = v₂ᵀ B_f C_z (λI − A)⁻¹ B` is `m` conditions).
fn shared_poles(filters: &[&WeightingFilter], m: usize) -> Result<()> {
    let poles = filters
        .iter()
        .map(|f| crate::eig::eigenvalues(&f.a))
        .collect::<Result<Vec<_>>>()?;
    for (i, pi) in poles.iter().enumerate() {
        for z in pi {
            let sharing: Vec<usize> = poles
                .iter()
                .enumerate()
                .filter(|(_, pj)| pj.iter().any(|w| (w - z).norm() <= 1e-9 * z.norm().max(1e-3)))
                .map(|(j, _)| j)
                .collect();
            if sharing.len() > m && sharing[0] == i {
                return Err(Error::parameter(
                    "weighting",
                    format!(
                        "the filters of signals {sharing:?} share the pole {z:.6}: with m = {m} input(s) at most m \
                         weighted signals can share a filter pole (the augmented model is otherwise not \
                         controllable); give those signals filters with different poles"
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The one call of this file into the surface designs: the surface of the public `lqsmc` (`m x n`) — its
/// default route (`Route::Auto`) for every `m`.
fn lqsmc_surface(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    Ok(crate::design::surface::lqsmc(a, b, q, crate::design::surface::Route::Auto)?.g)
}

/// `lqsmc` on the augmented model with the frequency-shaped weight (module docs); `weights` is one number for
/// every signal or one per row of `C_z`.
///
/// # Errors
/// Those of [`augment`] and of `lqsmc` on the augmented model ([`crate::design::surface::lqsmc`] on its
/// default route); [`Error::Parameter`] naming `weighting` when more than
/// `m` signals have filters sharing a pole (the augmented model is then not controllable); [`Error::Weight`] for
/// `Q` not PSD;
/// [`Error::Parameter`] for a weight that is negative or not finite; [`Error::Shape`] naming `weight` for a
/// count other than 1 or `k`.
pub fn frequency_shaped_lqsmc(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    cz: &DMatrix<f64>,
    filters: &[WeightingFilter],
    q: &DMatrix<f64>,
    weights: &[f64],
) -> Result<FrequencyShaped> {
    let (aa, ba) = augment(a, b, cz, filters)?;
    let n = a.nrows();
    let k = cz.nrows();
    let fs = filters_for(filters, k)?;
    let q = riccati::weight("Q", q, n, "the order of A", riccati::Definiteness::Semidefinite)?;
    let weights: Vec<f64> = match weights.len() {
        1 => vec![weights[0]; k],
        l if l == k => weights.to_vec(),
        l => {
            return Err(Error::shape(
                "weight",
                format!("must be one number, or one per weighted signal (k = {k} rows of Cz), got {l}"),
            ))
        }
    };
    if let Some(w) = weights.iter().find(|w| !(w.is_finite() && **w >= 0.0)) {
        return Err(Error::parameter(
            "weight",
            format!("the weight on the filtered signal must be a finite number >= 0, got {w}"),
        ));
    }
    let na = aa.nrows();
    let mut qa: Option<DMatrix<f64>> = None;
    let mut at = n;
    for (i, f) in fs.iter().enumerate() {
        let nfi = f.a.nrows();
        let mut r = DVector::zeros(na);
        r.rows_mut(0, n).copy_from(&(cz.row(i).transpose() * f.d));
        r.rows_mut(at, nfi).copy_from(&f.c);
        at += nfi;
        let term = &r * r.transpose() * weights[i];
        qa = Some(match qa {
            None => term,
            Some(s) => s + term,
        });
    }
    let mut qa = qa.expect("Cz has at least one row");
    let mut blk = qa.view_mut((0, 0), (n, n));
    blk += &q;
    let qa = (&qa + qa.transpose()) * 0.5;
    shared_poles(&fs, b.ncols())?;
    let g = lqsmc_surface(&aa, &ba, &qa)?;
    Ok(FrequencyShaped { g, a: aa, b: ba, q: qa })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::ltr::tests::{lqsmc_g, reduced};
    use crate::testutil::rnd;
    use nalgebra::Complex;

    #[test]
    fn resonant_filter_peaks_near_its_frequency_with_unit_gain() {
        let f = resonant_filter(5.8, 0.1, 0.02).unwrap();
        let gain = |hz: f64| {
            let w = 2.0 * std::f64::consts::PI * hz * 0.02;
            let z = Complex::new(w.cos(), w.sin());
            let m = (DMatrix::<Complex<f64>>::identity(2, 2) * z - f.a.map(|v| Complex::new(v, 0.0))).lu();
            let x = m.solve(&f.b.map(|v| Complex::new(v, 0.0))).unwrap();
            (x[0] * f.c[0] + x[1] * f.c[1]).norm()
        };
        let g0 = gain(5.8);
        assert!((g0 - 1.0).abs() < 0.1, "{g0}");
        assert!(gain(1.0) < 0.1 * g0 && gain(20.0) < 0.3 * g0);
    }

    fn sliding_eigs(a: &DMatrix<f64>, b: &DMatrix<f64>, g: &DMatrix<f64>) -> Vec<Complex<f64>> {
        let gb_inv = (g * b).try_inverse().unwrap();
        crate::eig::eigenvalues(&(a - b * (gb_inv * g * a))).unwrap()
    }

    fn assert_contains(got: &[Complex<f64>], want: &[Complex<f64>]) {
        for z in want {
            let d = got.iter().map(|y| (y - z).norm()).fold(f64::INFINITY, f64::min);
            assert!(d < 1e-6, "{z} missing from {got:?}");
        }
    }

    #[test]
    fn zero_weight_keeps_the_unshaped_sliding_motion() {
        // With w = 0 the filter states do not enter the cost: the sliding motion's eigenvalues contain lqsmc's
        // on the unaugmented model (the filter's own modes are the rest).
        let (a, b, c) = reduced();
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&[5.0, 100.0]));
        let f = resonant_filter(5.8, 0.1, 0.02).unwrap();
        let fs = frequency_shaped_lqsmc(&a, &b, &c, &[f.clone()], &q, &[0.0]).unwrap();
        let g = lqsmc_g(&a, &b, &q).unwrap();
        let got = sliding_eigs(&fs.a, &fs.b, &fs.g);
        let mut want = sliding_eigs(&a, &b, &g);
        want.extend(crate::eig::eigenvalues(&f.a).unwrap());
        assert_contains(&got, &want);
    }

    #[test]
    fn zero_weight_keeps_the_unshaped_sliding_motion_for_several_inputs_and_signals() {
        // m = 2, 3 inputs, k = 2, 3 weighted signals each with a filter of its own.
        let mut seed = 9u64;
        for (n, m, k) in [(4, 2, 2), (5, 3, 3), (5, 2, 3)] {
            let a = DMatrix::from_fn(n, n, |_, _| rnd(&mut seed) * 1.1 / (n as f64).sqrt());
            let b = DMatrix::from_fn(n, m, |_, _| rnd(&mut seed));
            let cz = DMatrix::from_fn(k, n, |_, _| rnd(&mut seed));
            let filters: Vec<WeightingFilter> = (0..k)
                .map(|i| resonant_filter(2.0 + 3.0 * i as f64, 0.2, 0.02).unwrap())
                .collect();
            let q = DMatrix::identity(n, n);
            let fs = frequency_shaped_lqsmc(&a, &b, &cz, &filters, &q, &[0.0]).unwrap();
            assert_eq!(fs.g.shape(), (m, n + 2 * k));
            assert!((&fs.g * &fs.b - DMatrix::identity(m, m)).amax() < 1e-10);
            let g = lqsmc_g(&a, &b, &q).unwrap();
            let got = sliding_eigs(&fs.a, &fs.b, &fs.g);
            let mut want: Vec<Complex<f64>> = sliding_eigs(&a, &b, &g)
                .into_iter()
                .filter(|z| z.norm() > 1e-9) // the m zeros of A_s on range B
                .collect();
            for f in &filters {
                want.extend(crate::eig::eigenvalues(&f.a).unwrap());
            }
            assert_contains(&got, &want);
        }
    }

    #[test]
    fn augmented_pair_has_the_filters_below() {
        let (a, b, c) = reduced();
        let f = resonant_filter(5.8, 0.1, 0.02).unwrap();
        let (aa, ba) = augment(&a, &b, &c, &[f.clone()]).unwrap();
        assert_eq!(aa.view((0, 2), (2, 2)).amax(), 0.0);
        assert_eq!(ba.rows(2, 2).amax(), 0.0);
        assert!((aa.view((2, 0), (2, 2)) - &f.b * &c).amax() == 0.0);
        // two signals, two filters of different orders: block diagonal below, each driven by its own row
        let cz = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]);
        let f1 = WeightingFilter {
            a: DMatrix::from_element(1, 1, 0.5),
            b: DVector::from_element(1, 0.5),
            c: DVector::from_element(1, 1.0),
            d: 0.0,
        };
        let b2 = DMatrix::from_row_slice(2, 2, &[0.02, 0.0, 0.0002, 0.01]);
        let (aa, ba) = augment(&a, &b2, &cz, &[f1.clone(), f.clone()]).unwrap();
        assert_eq!(aa.shape(), (5, 5));
        assert_eq!(ba.shape(), (5, 2));
        assert_eq!(aa[(2, 2)], 0.5);
        assert_eq!(aa.view((2, 3), (1, 2)).amax(), 0.0);
        assert_eq!(aa.view((3, 2), (2, 1)).amax(), 0.0);
        assert!((aa.view((2, 0), (1, 2)) - &f1.b * cz.row(0)).amax() == 0.0);
        assert!((aa.view((3, 0), (2, 2)) - &f.b * cz.row(1)).amax() == 0.0);
        assert!((aa.view((3, 3), (2, 2)) - &f.a).amax() == 0.0);
        // one filter for every signal is the list of copies
        let one = frequency_shaped_lqsmc(&a, &b2, &cz, &[f.clone()], &DMatrix::identity(2, 2), &[3.0]).unwrap();
        let two = frequency_shaped_lqsmc(
            &a,
            &b2,
            &cz,
            &[f.clone(), f.clone()],
            &DMatrix::identity(2, 2),
            &[3.0, 3.0],
        )
        .unwrap();
        assert_eq!(one.g, two.g);
        assert_eq!(one.q, two.q);
    }

    #[test]
    fn bad_inputs_are_named() {
        assert!(resonant_filter(30.0, 0.1, 0.02)
            .unwrap_err()
            .to_string()
            .starts_with("f_hz:"));
        assert!(resonant_filter(5.8, 0.0, 0.02)
            .unwrap_err()
            .to_string()
            .starts_with("zeta:"));
        let (a, b, c) = reduced();
        let f = resonant_filter(5.8, 0.1, 0.02).unwrap();
        let q = DMatrix::identity(2, 2);
        let e = frequency_shaped_lqsmc(&a, &b, &c, &[f.clone()], &q, &[-1.0]).unwrap_err();
        assert!(e.to_string().starts_with("weight:"), "{e}");
        let e = frequency_shaped_lqsmc(&a, &b, &c, &[f.clone()], &q, &[1.0, 2.0]).unwrap_err();
        assert!(e.to_string().starts_with("weight:"), "{e}");
        let mut bad = f.clone();
        bad.a *= 2.0;
        let e = augment(&a, &b, &c, &[bad]).unwrap_err();
        assert!(e.to_string().starts_with("filter A:"), "{e}");
        assert!(augment(&a, &b, &DMatrix::zeros(1, 3), &[f.clone()])
            .unwrap_err()
            .to_string()
            .starts_with("Cz:"));
        let e = augment(&a, &b, &c, &[f.clone(), f.clone()]).unwrap_err();
        assert!(e.to_string().starts_with("weighting:"), "{e}");
        // one input, two signals through the same filter: the shared pole is refused (not controllable)
        let cz = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]);
        let e = frequency_shaped_lqsmc(&a, &b, &cz, &[f.clone()], &q, &[1.0])
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("weighting:") && e.contains("share the pole"), "{e}");
        let other = resonant_filter(2.0, 0.3, 0.02).unwrap();
        assert!(frequency_shaped_lqsmc(&a, &b, &cz, &[f.clone(), other], &q, &[1.0]).is_ok());
    }
}
