//! Robust multi-input pole placement: the gain `K` with `eig(A - B K) = poles`, the freedom that several inputs
//! leave used to make the closed-loop eigenvectors well conditioned (Kautsky, Nichols & Van Dooren, *Robust
//! pole assignment in linear state feedback*, Int. J. Control 41, 1985, method 0; the algorithm behind
//! `scipy.signal.place_poles(method="KNV0")`).
//!
//! With `B = U [Σ; 0] Vᵀ` of rank `r` and `U = [U₀ U₁]`, a vector `x` can be an eigenvector of `A - B K` for
//! the eigenvalue `λ` iff `U₁ᵀ (A - λI) x = 0`: `x` lies in the `r`-dimensional subspace `S_λ`. Given
//! eigenvectors `X = [x₁ … x_n]`, `xⱼ ∈ S_λⱼ`, nonsingular and closed under conjugation,
//!
//! ```text
//! A - B K = X Λ X⁻¹,     K = V₀ Σ⁻¹ U₀ᵀ (A - X Λ X⁻¹).
//! ```
//!
//! Method 0 sweeps over the columns: `xⱼ` is replaced by the unit vector of `S_λⱼ` closest to the normal `yⱼ`
//! of the span of the others (`yⱼ = X⁻ᴴ eⱼ`), which increases `|det X|` for unit columns, i.e. makes `X` better
//! conditioned. A real pole keeps a real eigenvector (the unit `x ∈ S_λ` maximising `|yⱼᴴ x|`, from the top
//! singular vector of `Kⱼᵀ [Re yⱼ, Im yⱼ]`); a complex pair keeps conjugate eigenvectors (the partner of
//! `xⱼ` is `x̄ⱼ`). The start is a fixed pseudo-random combination in each `S_λ`, so the result is reproducible.
//! A pole can be repeated at most `r` times (its eigenvectors must be independent vectors of `S_λ`).

use nalgebra::{Complex, DMatrix, DVector, SVD};

use crate::error::{Error, Result};
use crate::poly;

/// Sweeps of method 0 at most.
const MAX_SWEEPS: usize = 60;
/// Relative growth of `|det X|` over a sweep below which the sweeps stop.
const DET_RTOL: f64 = 1e-6;

/// A placement and its conditioning.
#[derive(Clone, Debug)]
pub struct Placement {
    /// `K` (`m x n`), `eig(A - B K) = poles`.
    pub k: DMatrix<f64>,
    /// `κ₂(X)` of the unit-column eigenvector matrix of `A - B K`: the amplification of perturbations of the
    /// closed loop into its eigenvalues (Bauer–Fike).
    pub cond_x: f64,
    /// Relative error bound estimate of the placed eigenvalues, `eps κ₂(X) (‖A‖_F + ‖B‖_F ‖K‖_F) / ν`,
    /// `ν = max(‖A‖_F, max |λ|, tiny)`.
    pub error_estimate: f64,
    /// Sweeps used.
    pub sweeps: usize,
}

type C = Complex<f64>;

fn c(re: f64) -> C {
    Complex::new(re, 0.0)
}

/// The poles ordered as the reals, then each complex pair as `(λ, λ̄)` with `Im λ > 0`; `true` marks the first
/// member of a pair. The poles must already have passed [`poly::from_roots`].
fn ordered(poles: &[C]) -> Vec<(C, bool)> {
    let tol = |z: C| poly::CONJUGATE_TOL * z.norm().max(1.0);
    let mut out: Vec<(C, bool)> = poles
        .iter()
        .filter(|z| z.im.abs() <= tol(**z))
        .map(|z| (c(z.re), false))
        .collect();
    for z in poles.iter().filter(|z| z.im > tol(**z)) {
        out.push((*z, true));
        out.push((z.conj(), false));
    }
    out
}

/// An orthonormal basis (`n x r`) of `{x : U₁ᵀ (A - λI) x = 0}`.
fn subspace(a: &DMatrix<f64>, u1: &DMatrix<f64>, lam: C, r: usize) -> DMatrix<C> {
    let n = a.nrows();
    let k = u1.ncols();
    if k == 0 {
        return DMatrix::from_fn(n, n, |i, j| if i == j { c(1.0) } else { c(0.0) });
    }
    if lam.im == 0.0 {
        let mut shifted = a.clone();
        for i in 0..n {
            shifted[(i, i)] -= lam.re;
        }
        let nmat = u1.tr_mul(&shifted); // k x n
        let mut sq = DMatrix::<f64>::zeros(n, n);
        sq.view_mut((0, 0), (k, n)).copy_from(&nmat);
        let svd = SVD::new(sq, false, true);
        let vt = svd.v_t.expect("v_t requested");
        return DMatrix::from_fn(n, r, |i, j| c(vt[(n - r + j, i)]));
    }
    let nmat = DMatrix::<C>::from_fn(n, n, |i, j| {
        if i < k {
            let mut s = c(0.0);
            for l in 0..n {
                let alj = if l == j { c(a[(l, j)]) - lam } else { c(a[(l, j)]) };
                s += c(u1[(l, i)]) * alj;
            }
            s
        } else {
            c(0.0)
        }
    });
    let svd = SVD::new(nmat, false, true);
    let vt = svd.v_t.expect("v_t requested");
    // Rows of Vᴴ are the conjugated right singular vectors.
    DMatrix::from_fn(n, r, |i, j| vt[(n - r + j, i)].conj())
}

/// A fixed pseudo-random generator in [-1, 1) for the start.
fn lcg(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

fn normalise(x: &mut DVector<C>) {
    let nrm = x.norm();
    if nrm > 0.0 {
        *x /= c(nrm);
    }
}

/// `κ₂` of a complex matrix with unit columns.
fn cond2(x: &DMatrix<C>) -> f64 {
    let sv = x.clone().singular_values();
    let (lo, hi) = (sv.min(), sv.max());
    if lo > 0.0 {
        hi / lo
    } else {
        f64::INFINITY
    }
}

/// Robust placement for `A` (`n x n`), `B` (`n x m`), `n` poles already validated by the caller (count and
/// conjugate pairs). `bname` names `B` in the repeated-pole error.
///
/// # Errors
/// [`Error::Poles`] when a pole is repeated more than `rank B` times; [`Error::Numerical`] when no
/// nonsingular eigenvector matrix is found (a pair too close to uncontrollable for the poles asked).
pub fn robust_place(a: &DMatrix<f64>, b: &DMatrix<f64>, poles: &[C], bname: &str) -> Result<Placement> {
    let n = a.nrows();
    let m = b.ncols();
    crate::validate::finite_output("the matrix A of the placement", a.iter())?;
    crate::validate::finite_output("the matrix B of the placement", b.iter())?;
    if n == 0 {
        return Ok(Placement {
            k: DMatrix::zeros(m, 0),
            cond_x: 1.0,
            error_estimate: 0.0,
            sweeps: 0,
        });
    }
    // Full U of B (pad B with zero columns to a square matrix when m < n).
    let bp = if m < n {
        let mut bp = DMatrix::<f64>::zeros(n, n);
        bp.view_mut((0, 0), (n, m)).copy_from(b);
        bp
    } else {
        b.clone()
    };
    let svd = SVD::new(bp, true, true);
    let (u, vt, sv) = (svd.u.expect("u"), svd.v_t.expect("v_t"), svd.singular_values);
    let smax = sv.max();
    let r = sv
        .iter()
        .filter(|s| **s > f64::EPSILON * n.max(m) as f64 * smax)
        .count();
    if r == 0 {
        return Err(Error::Numerical {
            detail: format!("pole placement: {bname} is zero"),
        });
    }
    let u1 = u.columns(r, n - r).into_owned();
    let poles_o = ordered(poles);
    // Multiplicity: at most r eigenvectors per eigenvalue.
    for (i, (z, _)) in poles_o.iter().enumerate() {
        let same = poles_o
            .iter()
            .filter(|(w, _)| (w - z).norm() <= 4.0 * f64::EPSILON * z.norm().max(1.0))
            .count();
        if same > r
            && poles_o[..i]
                .iter()
                .all(|(w, _)| (w - z).norm() > 4.0 * f64::EPSILON * z.norm().max(1.0))
        {
            return Err(Error::poles(
                "poles",
                format!(
                    "the pole {} is repeated {same} times, more than rank({bname}) = {r}: with {r} independent \
                     input directions a pole can have at most {r} independent eigenvectors (a Jordan block is not \
                     placed robustly); move the repeated poles apart",
                    if z.im == 0.0 {
                        format!("{}", z.re)
                    } else {
                        format!("{z}")
                    }
                ),
            ));
        }
    }
    let bases: Vec<DMatrix<C>> = poles_o.iter().map(|(z, _)| subspace(a, &u1, *z, r)).collect();
    // Start: a fixed pseudo-random combination in each subspace.
    let mut seed = 0x5eed_0b05_c0de_u64;
    let mut x = DMatrix::<C>::zeros(n, n);
    let mut j = 0;
    while j < n {
        let (z, first) = poles_o[j];
        let w = DVector::<C>::from_fn(r, |_, _| {
            if z.im == 0.0 {
                c(lcg(&mut seed))
            } else {
                Complex::new(lcg(&mut seed), lcg(&mut seed))
            }
        });
        let mut col = &bases[j] * w;
        normalise(&mut col);
        x.set_column(j, &col);
        if first {
            x.set_column(j + 1, &col.map(|v| v.conj()));
            j += 2;
        } else {
            j += 1;
        }
    }
    let absdet = |x: &DMatrix<C>| x.clone().lu().determinant().norm();
    // With one input direction (r = 1) every S_λ is a line: X is fixed up to the phases of its columns, which
    // leave κ₂(X) unchanged, so there is nothing to sweep.
    let max_sweeps = if r == 1 { 0 } else { MAX_SWEEPS };
    let mut det = if r == 1 { 0.0 } else { absdet(&x) };
    let mut sweeps = 0;
    for _ in 0..max_sweeps {
        sweeps += 1;
        let mut j = 0;
        while j < n {
            let (z, first) = poles_o[j];
            let step = if first { 2 } else { 1 };
            {
                let xh = x.adjoint();
                let mut e = DVector::<C>::zeros(n);
                e[j] = c(1.0);
                let y = xh
                    .lu()
                    .solve(&e)
                    .filter(|y| y.iter().all(|z| z.re.is_finite() && z.im.is_finite()));
                if let Some(y) = y {
                    let kj = &bases[j];
                    let new = if z.im == 0.0 {
                        // Real eigenvector: maximise |yᴴ x| over real unit x in S_λ.
                        let yr = DMatrix::<f64>::from_fn(n, 2, |i, l| if l == 0 { y[i].re } else { y[i].im });
                        let kr = kj.map(|v| v.re);
                        let w = kr.tr_mul(&yr); // r x 2
                        let s = SVD::new(w, true, false);
                        let uu = s.u.expect("u");
                        let imax = s.singular_values.imax();
                        let top = uu.column(imax).into_owned();
                        let mut col = (&kr * top).map(c);
                        normalise(&mut col);
                        Some(col)
                    } else {
                        let mut col = kj * (kj.adjoint() * &y);
                        normalise(&mut col);
                        // A complex eigenvector must not be a multiple of a real one (its conjugate partner
                        // would then be dependent).
                        let tt = col.iter().fold(c(0.0), |s, v| s + v * v).norm();
                        (col.norm() > 0.0 && tt < 1.0 - 1e-8).then_some(col)
                    };
                    if let Some(col) = new {
                        if col.norm() > 0.0 {
                            let mut trial = x.clone();
                            trial.set_column(j, &col);
                            if first {
                                trial.set_column(j + 1, &col.map(|v| v.conj()));
                            }
                            if absdet(&trial) >= absdet(&x) {
                                x = trial;
                            }
                        }
                    }
                }
            }
            j += step;
        }
        let d = absdet(&x);
        let grew = (d - det) / det.max(f64::MIN_POSITIVE);
        det = d;
        if !(grew > DET_RTOL) {
            break;
        }
    }
    crate::validate::finite_output("the eigenvector matrix X", x.iter().flat_map(|z| [&z.re, &z.im]))?;
    let cond_x = cond2(&x);
    if !(cond_x < 1.0 / f64::EPSILON) {
        return Err(Error::Numerical {
            detail: format!(
                "pole placement found no well-conditioned eigenvector basis (κ₂(X) = {cond_x:.3e}): the pair is too \
                 close to uncontrollable for these poles, or repeated poles need more independent directions"
            ),
        });
    }
    // A - B K = X Λ X⁻¹: solve Xᵀ A_clᵀ = (X Λ)ᵀ.
    let xl = DMatrix::<C>::from_fn(n, n, |i, j| x[(i, j)] * poles_o[j].0);
    let acl_t = x
        .transpose()
        .lu()
        .solve(&xl.transpose())
        .ok_or_else(|| Error::Numerical {
            detail: "pole placement: the eigenvector matrix is singular".to_string(),
        })?;
    let acl = acl_t.transpose().map(|v| v.re);
    // K = V₀ Σ⁻¹ U₀ᵀ (A - A_cl).
    let d = a - &acl;
    let u0 = u.columns(0, r);
    let mut t = u0.tr_mul(&d); // r x n
    for i in 0..r {
        let s = sv[i];
        t.row_mut(i).iter_mut().for_each(|v| *v /= s);
    }
    let v0t = vt.view((0, 0), (r, m)); // r x m (rows of Vᵀ)
    let k = v0t.tr_mul(&t); // m x n
    let nu = a
        .norm()
        .max(poles.iter().map(|z| z.norm()).fold(0.0, f64::max))
        .max(f64::MIN_POSITIVE);
    let error_estimate = f64::EPSILON * cond_x * (a.norm() + b.norm() * k.norm()) / nu;
    Ok(Placement {
        k,
        cond_x,
        error_estimate,
        sweeps,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eig;

    fn check(a: &DMatrix<f64>, b: &DMatrix<f64>, poles: &[C]) -> Placement {
        let p = robust_place(a, b, poles, "B").unwrap();
        let got = eig::eigenvalues(&(a - b * &p.k)).unwrap();
        let mut want = poles.to_vec();
        eig::sort(&mut want);
        let d = eig::match_distance(&got, &want);
        assert!(d < 1e-9 * (1.0 + a.norm()) * p.cond_x, "{got:?} vs {want:?}: {d:e}");
        p
    }

    #[test]
    fn seeded_random_multi_input_with_complex_pairs() {
        let mut seed = 3u64;
        for n in 2..=9 {
            for m in 1..=n.min(4) {
                let a = DMatrix::from_fn(n, n, |_, _| crate::testutil::rnd(&mut seed));
                let b = DMatrix::from_fn(n, m, |_, _| crate::testutil::rnd(&mut seed));
                let mut poles: Vec<C> = (0..n).map(|i| c(-0.8 + 1.5 * i as f64 / n as f64)).collect();
                poles[0] = Complex::new(0.3, 0.4);
                poles[1] = Complex::new(0.3, -0.4);
                let p = check(&a, &b, &poles);
                assert!(p.cond_x < 1e8, "n={n} m={m}: {}", p.cond_x);
            }
        }
    }

    #[test]
    fn full_rank_b_gets_a_perfectly_conditioned_basis() {
        // m = n: every direction is free, so real eigenvectors can be orthonormal (κ = 1); a complex pair's
        // conjugate eigenvectors stay within a small factor of it.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 3.0, 4.0]);
        let b = DMatrix::identity(2, 2);
        let p = check(&a, &b, &[Complex::new(0.2, 0.5), Complex::new(0.2, -0.5)]);
        assert!(p.cond_x < 5.0, "{}", p.cond_x);
        let p = check(&a, &b, &[c(0.5), c(0.5)]);
        assert!(p.cond_x < 1.0 + 1e-8, "{}", p.cond_x);
    }

    #[test]
    fn repeated_beyond_the_rank_is_refused() {
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.5, 0.2, 0.1]);
        let b = DMatrix::from_row_slice(3, 2, &[0.0, 0.0, 1.0, 0.0, 0.0, 1.0]);
        let e = robust_place(&a, &b, &[c(0.3), c(0.3), c(0.3)], "A₁₂").unwrap_err();
        assert!(
            e.to_string().contains("repeated 3 times, more than rank(A₁₂) = 2"),
            "{e}"
        );
        check(&a, &b, &[c(0.3), c(0.3), c(0.1)]);
    }
}
