//! Ackermann's pole-placement formula for single-input systems.
//!
//! For a controllable pair `(A, b)` and a desired characteristic polynomial `p(λ) = ∏(λ - pᵢ)`, the unique
//! gain `k` (a row vector) with `eig(A - b k) = {pᵢ}` is (Ackermann 1972; Kailath, *Linear Systems*, §3.2)
//!
//! ```text
//! k = e_nᵀ 𝒞⁻¹ p(A),    𝒞 = [b, A b, …, Aⁿ⁻¹ b].
//! ```
//!
//! `e_nᵀ 𝒞⁻¹` is found by one LU solve `𝒞ᵀ v = e_n`, and `vᵀ p(A)` by Horner's rule on row vectors, so neither
//! the inverse nor the matrix `p(A)` is formed. Sign convention: `u = -k x`, closed loop `A - b k`.

use nalgebra::{Complex, DMatrix, DVector, LU};

use crate::design::canonical;
use crate::error::{Error, Result};
use crate::poly;
use crate::validate;

/// Ackermann's formula. `poles` must hold `n` values, complex ones with their conjugates.
///
/// # Errors
/// Shapes and finiteness of `A` and `B`; [`Error::Poles`] for a wrong count or a lonely complex pole;
/// [`Error::NotControllable`] when `(A, b)` fails the staircase test.
pub fn acker(a: &DMatrix<f64>, b: &DVector<f64>, poles: &[Complex<f64>]) -> Result<DVector<f64>> {
    let n = validate::square("A", a)?;
    validate::vec_len("B", b, n, "the order of A")?;
    if poles.len() != n {
        return Err(Error::poles(
            "poles",
            format!("acker needs n = {n} poles (one per state), got {}", poles.len()),
        ));
    }
    let c = poly::from_roots("poles", poles)?;
    canonical::require_controllable(a, b, false)?;
    let k = acker_unchecked(a, b, &c)?;
    validate::finite_output("the gain k", k.iter())?;
    Ok(k)
}

/// Ackermann's formula for the monic polynomial with coefficients `c` (lowest first, leading 1 omitted), on a
/// pair already known to be controllable.
pub(crate) fn acker_unchecked(a: &DMatrix<f64>, b: &DVector<f64>, c: &[f64]) -> Result<DVector<f64>> {
    let n = a.nrows();
    let mut cx = DMatrix::zeros(n, n);
    let mut col = b.clone();
    for k in 0..n {
        cx.set_column(k, &col);
        if k + 1 < n {
            col = a * &col;
        }
    }
    let mut en = DVector::zeros(n);
    en[n - 1] = 1.0;
    let v = LU::new(cx.transpose())
        .solve(&en)
        .ok_or_else(|| Error::NotControllable {
            detail: "the controllability matrix is exactly singular (its LU factorisation has a zero pivot)"
                .to_string(),
        })?;
    // k = Σ_{i=0}^{n} c_i vᵀ Aⁱ with c_n = 1, by Horner on row vectors: k = ((vᵀ A + c_{n-1} vᵀ) A + …) + c₀ vᵀ.
    let vt = v.transpose();
    let mut k = vt.clone();
    for ci in c.iter().rev() {
        k = &k * a + &vt * *ci;
    }
    Ok(k.transpose())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eig;

    #[test]
    fn double_integrator_matches_controlsystems_jl() {
        // ControlSystems.jl pins place([0 1; 0 0], [0; 1], [-1, -1]) ≈ [1 2].
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DVector::from_column_slice(&[0.0, 1.0]);
        let p = [Complex::new(-1.0, 0.0), Complex::new(-1.0, 0.0)];
        let k = acker(&a, &b, &p).unwrap();
        assert!((k - DVector::from_column_slice(&[1.0, 2.0])).norm() < 1e-14);
    }

    #[test]
    fn places_seeded_random_systems() {
        let mut seed = 7u64;
        let mut rnd = || crate::testutil::rnd(&mut seed);
        for n in 1..=6 {
            let a = DMatrix::from_fn(n, n, |_, _| rnd());
            let b = DVector::from_fn(n, |_, _| rnd());
            let mut poles: Vec<Complex<f64>> = (0..n).map(|i| Complex::new(0.1 * i as f64 - 0.2, 0.0)).collect();
            if n >= 2 {
                poles[0] = Complex::new(0.3, 0.4);
                poles[1] = Complex::new(0.3, -0.4);
            }
            let k = acker(&a, &b, &poles).unwrap();
            let cl = &a - &b * k.transpose();
            let got = eig::eigenvalues(&cl).unwrap();
            assert!(eig::match_distance(&got, &poles) < 1e-8, "n={n}: {got:?}");
        }
    }

    #[test]
    fn wrong_pole_count_is_named() {
        let a = DMatrix::identity(3, 3);
        let b = DVector::from_column_slice(&[1.0, 0.0, 0.0]);
        let e = acker(&a, &b, &[Complex::new(0.1, 0.0)]).unwrap_err();
        assert!(e.to_string().contains("needs n = 3 poles"), "{e}");
    }
}
