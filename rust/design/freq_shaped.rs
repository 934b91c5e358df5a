//! Chapter 5, third direction: frequency-shaped sliding surfaces (single input).
//!
//! Frequency-shaped LQ (Gupta, IEEE TAC 25, 1980; for sliding surfaces Young & Özgüner, 1993) weights a signal
//! of the state through a filter, so that the cost emphasises the frequencies of interest. Here, in discrete
//! time, a weighting filter driven by `z = C_z x`,
//!
//! ```text
//! x_f(k+1) = A_f x_f(k) + B_f z(k),     z_f(k) = C_f x_f(k) + D_f z(k),
//! ```
//!
//! augments the design model,
//!
//! ```text
//! x_a = [x; x_f],   A_a = ⎡A        0  ⎤,   B_a = ⎡B⎤,
//!                         ⎣B_f C_z  A_f⎦          ⎣0⎦
//! ```
//!
//! and `lqsmc` (Section 3.5.2) on `(A_a, B_a)` with the cost `Σ xᵀ Q x + w z_f²`, i.e.
//! `Q_a = blkdiag(Q, 0) + w r rᵀ`, `r = [D_f C_zᵀ; C_fᵀ]`, gives the surface `G_a = [G_x, G_f]` of order `n + n_f`:
//! `s = G_x x̃ + G_f x̃_f`, `x̃_f` the filtered tracking error.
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

/// A discrete single-input, single-output weighting filter `(A_f, B_f, C_f, D_f)`.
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

/// `(A_a, B_a)` of the module docs.
///
/// # Errors
/// Shapes and finiteness of `A`, `B`, `Cz` and the filter; an unstable filter.
pub fn augment(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    cz: &DVector<f64>,
    filter: &WeightingFilter,
) -> Result<(DMatrix<f64>, DVector<f64>)> {
    let n = crate::design::regular::validate_inputs(a, &crate::design::surface::column(b))?.0;
    validate::vec_len("Cz", cz, n, "the order of A")?;
    validate::finite_vec("Cz", cz)?;
    let nf = filter.validate()?;
    let mut aa = DMatrix::zeros(n + nf, n + nf);
    aa.view_mut((0, 0), (n, n)).copy_from(a);
    aa.view_mut((n, 0), (nf, n)).copy_from(&(&filter.b * cz.transpose()));
    aa.view_mut((n, n), (nf, nf)).copy_from(&filter.a);
    let mut ba = DVector::zeros(n + nf);
    ba.rows_mut(0, n).copy_from(b);
    Ok((aa, ba))
}

/// A frequency-shaped surface and the augmented design it lives on.
#[derive(Clone, Debug)]
pub struct FrequencyShaped {
    /// `G_a = [G_x, G_f]` (`n + n_f`).
    pub g: DVector<f64>,
    /// `A_a`.
    pub a: DMatrix<f64>,
    /// `B_a`.
    pub b: DVector<f64>,
    /// `Q_a = blkdiag(Q, 0) + w r rᵀ`.
    pub q: DMatrix<f64>,
}

/// `lqsmc` on the augmented model with the frequency-shaped weight (module docs).
///
/// # Errors
/// Those of [`augment`] and [`crate::design::surface::lqsmc`]; [`Error::Weight`] for `Q` not PSD; [`Error::Parameter`] for a
/// weight `w` that is negative or not finite.
pub fn frequency_shaped_lqsmc(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    cz: &DVector<f64>,
    filter: &WeightingFilter,
    q: &DMatrix<f64>,
    weight: f64,
) -> Result<FrequencyShaped> {
    let (aa, ba) = augment(a, b, cz, filter)?;
    let n = a.nrows();
    let nf = filter.a.nrows();
    let q = riccati::weight("Q", q, n, "the order of A", riccati::Definiteness::Semidefinite)?;
    if !(weight.is_finite() && weight >= 0.0) {
        return Err(Error::parameter(
            "weight",
            format!("the weight on the filtered signal must be a finite number >= 0, got {weight}"),
        ));
    }
    let mut r = DVector::zeros(n + nf);
    r.rows_mut(0, n).copy_from(&(cz * filter.d));
    r.rows_mut(n, nf).copy_from(&filter.c);
    let mut qa = &r * r.transpose() * weight;
    let mut blk = qa.view_mut((0, 0), (n, n));
    blk += &q;
    let qa = (&qa + qa.transpose()) * 0.5;
    // The lqsmc surface of the regular route, the canonical route's where it fails (the rule this design was built on).
    let g = crate::design::surface::lqsmc(
        &aa,
        &crate::design::surface::column(&ba),
        &qa,
        crate::design::surface::Route::Regular,
    )
    .or_else(|_| {
        crate::design::surface::lqsmc(
            &aa,
            &crate::design::surface::column(&ba),
            &qa,
            crate::design::surface::Route::Canonical,
        )
    })?
    .row();
    Ok(FrequencyShaped { g, a: aa, b: ba, q: qa })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::ltr::tests::reduced;
    use crate::design::surface;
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

    #[test]
    fn zero_weight_keeps_the_unshaped_sliding_motion() {
        // With w = 0 the filter states do not enter the cost: the sliding motion's eigenvalues contain lqsmc's
        // on the unaugmented model (the filter's own modes are the rest).
        let (a, b, c) = reduced();
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&[5.0, 100.0]));
        let f = resonant_filter(5.8, 0.1, 0.02).unwrap();
        let fs = frequency_shaped_lqsmc(&a, &b, &c, &f, &q, 0.0).unwrap();
        let g = surface::lqsmc(&a, &surface::column(&b), &q, surface::Route::Canonical)
            .unwrap()
            .row();
        let eig_as = |a: &DMatrix<f64>, b: &DVector<f64>, g: &DVector<f64>| {
            crate::eig::eigenvalues(&(a - b * (a.tr_mul(g).transpose() / g.dot(b)))).unwrap()
        };
        let want = eig_as(&a, &b, &g);
        let got = eig_as(&fs.a, &fs.b, &fs.g);
        for z in want.iter().chain(crate::eig::eigenvalues(&f.a).unwrap().iter()) {
            let d = got.iter().map(|y| (y - z).norm()).fold(f64::INFINITY, f64::min);
            assert!(d < 1e-6, "{z} missing from {got:?}");
        }
    }

    #[test]
    fn augmented_pair_has_the_filter_below() {
        let (a, b, c) = reduced();
        let f = resonant_filter(5.8, 0.1, 0.02).unwrap();
        let (aa, ba) = augment(&a, &b, &c, &f).unwrap();
        assert_eq!(aa.view((0, 2), (2, 2)).amax(), 0.0);
        assert_eq!(ba.rows(2, 2).amax(), 0.0);
        assert!((aa.view((2, 0), (2, 2)) - &f.b * c.transpose()).amax() == 0.0);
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
        let e = frequency_shaped_lqsmc(&a, &b, &c, &f, &q, -1.0).unwrap_err();
        assert!(e.to_string().starts_with("weight:"), "{e}");
        let mut bad = f.clone();
        bad.a *= 2.0;
        let e = augment(&a, &b, &c, &bad).unwrap_err();
        assert!(e.to_string().starts_with("filter A:"), "{e}");
        assert!(augment(&a, &b, &DVector::zeros(3), &f)
            .unwrap_err()
            .to_string()
            .starts_with("Cz:"));
    }
}
