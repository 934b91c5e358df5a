//! Monic polynomials: from prescribed roots, and the characteristic polynomial of a matrix.
//!
//! Coefficients are stored lowest degree first and the leading 1 is omitted: `c = [c₀, …, c_{n-1}]` stands for
//! `λⁿ + c_{n-1} λ^{n-1} + … + c₀`. MATLAB's `poly` returns `[1, c_{n-1}, …, c₀]`.
//!
//! The characteristic polynomial is computed by reducing the matrix to upper Hessenberg form `H` with
//! Householder reflections (a similarity, so the polynomial is unchanged) and running the Hyman / La Budde
//! recurrence on `H` (Wilkinson, *The Algebraic Eigenvalue Problem*, §7.11): with `p₀ = 1`,
//!
//! ```text
//!                                  i−1               i
//! p_i(λ) = (λ − h_ii) p_{i−1}(λ) −  Σ   h_{i−m,i} (  ∏       h_{j,j−1} ) p_{i−m−1}(λ).
//!                                  m=1           j=i−m+1
//! ```
//!
//! This costs O(n³), needs no eigenvalue iteration, and is exact for companion and triangular matrices.

use nalgebra::{Complex, DMatrix, Hessenberg};

use crate::error::{Error, Result};

/// Relative tolerance within which two poles count as each other's complex conjugate.
pub const CONJUGATE_TOL: f64 = 1e-8;

/// Multiplies the monic polynomial `c` (lowest degree first, leading 1 omitted) by `λ² + p λ + q` or `λ + p`.
pub(crate) fn mul_monic(c: &mut Vec<f64>, factor: &[f64]) {
    // Full coefficient vector with the leading one.
    let mut full: Vec<f64> = c.clone();
    full.push(1.0);
    let mut f: Vec<f64> = factor.to_vec();
    f.push(1.0);
    let mut out = vec![0.0; full.len() + f.len() - 1];
    for (i, a) in full.iter().enumerate() {
        for (j, b) in f.iter().enumerate() {
            out[i + j] += a * b;
        }
    }
    out.pop();
    *c = out;
}

/// The real monic polynomial with the given roots.
///
/// Complex roots must come with their conjugates (within [`CONJUGATE_TOL`] relative to `max(1, |p|)`); each
/// pair contributes the exactly real factor `λ² - 2 Re(p) λ + |p|²`.
pub fn from_roots(arg: &str, roots: &[Complex<f64>]) -> Result<Vec<f64>> {
    for (i, z) in roots.iter().enumerate() {
        if !z.re.is_finite() || !z.im.is_finite() {
            return Err(Error::poles(arg, format!("pole {i} is {z}; poles must be finite")));
        }
    }
    let mut used = vec![false; roots.len()];
    let mut c: Vec<f64> = Vec::new();
    for i in 0..roots.len() {
        if used[i] {
            continue;
        }
        used[i] = true;
        let z = roots[i];
        let scale = z.norm().max(1.0);
        if z.im.abs() <= CONJUGATE_TOL * scale {
            mul_monic(&mut c, &[-z.re]);
            continue;
        }
        let partner = (0..roots.len())
            .filter(|&j| !used[j])
            .map(|j| (j, (roots[j] - z.conj()).norm()))
            .filter(|&(_, d)| d <= CONJUGATE_TOL * scale)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match partner {
            Some((j, _)) => {
                used[j] = true;
                // Average the pair so that the factor is exactly real.
                let re = 0.5 * (z.re + roots[j].re);
                let im = 0.5 * (z.im.abs() + roots[j].im.abs());
                mul_monic(&mut c, &[re * re + im * im, -2.0 * re]);
            }
            None => {
                return Err(Error::poles(
                    arg,
                    format!(
                        "complex pole {i} = {} {} {}i has no conjugate in the list; complex poles must \
                         come in conjugate pairs",
                        z.re,
                        if z.im < 0.0 { "-" } else { "+" },
                        z.im.abs()
                    ),
                ))
            }
        }
    }
    Ok(c)
}

/// Characteristic polynomial `det(λI - A)` of a square matrix (lowest degree first, leading 1 omitted).
pub fn charpoly(a: &DMatrix<f64>) -> Vec<f64> {
    let n = a.nrows();
    if n == 0 {
        return Vec::new();
    }
    let h = if n > 2 {
        Hessenberg::new(a.clone()).unpack_h()
    } else {
        a.clone()
    };
    charpoly_hessenberg(&h)
}

/// Hyman / La Budde recurrence on an upper Hessenberg matrix (entries below the subdiagonal are ignored).
pub fn charpoly_hessenberg(h: &DMatrix<f64>) -> Vec<f64> {
    let n = h.nrows();
    // p[i] holds the full coefficients (lowest first, with leading term) of p_i, degree i.
    let mut p: Vec<Vec<f64>> = Vec::with_capacity(n + 1);
    p.push(vec![1.0]);
    for i in 0..n {
        // (λ - h_ii) p_i
        let prev = &p[i];
        let mut next = vec![0.0; i + 2];
        for (k, c) in prev.iter().enumerate() {
            next[k + 1] += c;
            next[k] -= h[(i, i)] * c;
        }
        let mut prod = 1.0;
        for m in 1..=i {
            prod *= h[(i - m + 1, i - m)];
            let coef = h[(i - m, i)] * prod;
            for (k, c) in p[i - m].iter().enumerate() {
                next[k] -= coef * c;
            }
        }
        p.push(next);
    }
    let mut out = p.pop().unwrap_or_default();
    out.pop();
    out
}

/// Evaluates the monic polynomial `c` at the matrix `a`: `aⁿ + c_{n-1} a^{n-1} + … + c₀ I` (Horner).
pub fn eval_matrix(c: &[f64], a: &DMatrix<f64>) -> DMatrix<f64> {
    let n = a.nrows();
    let mut acc = DMatrix::identity(n, n);
    for ck in c.iter().rev() {
        acc = &acc * a + DMatrix::identity(n, n) * *ck;
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol * (1.0 + y.abs()))
    }

    #[test]
    fn roots_real_and_complex() {
        // (λ - 0.5)(λ² - 2·0.1λ + 0.1² + 0.2²)
        let r = [Complex::new(0.5, 0.0), Complex::new(0.1, 0.2), Complex::new(0.1, -0.2)];
        let c = from_roots("poles", &r).unwrap();
        let expect = [-0.5 * 0.05, 0.05 + 0.1, -0.2 - 0.5];
        assert!(close(&c, &expect, 1e-15), "{c:?}");
    }

    #[test]
    fn lonely_complex_pole_is_rejected() {
        let r = [Complex::new(0.1, 0.2), Complex::new(0.3, 0.0)];
        let e = from_roots("poles", &r).unwrap_err();
        assert!(e.to_string().contains("no conjugate"), "{e}");
    }

    #[test]
    fn charpoly_of_thesis_matrix() {
        // A of Section 3.5: trace 13, det 0, principal 2x2 minors sum to -36, so det(λI - A) = λ³ - 13λ² - 36λ.
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 9.0, 8.0, 7.0]);
        let c = charpoly(&a);
        assert!(c[0].abs() < 1e-12 && close(&c[1..], &[-36.0, -13.0], 1e-13), "{c:?}");
    }

    #[test]
    fn cayley_hamilton_on_seeded_matrices() {
        let mut seed = 12345u64;
        let mut rnd = || crate::testutil::rnd(&mut seed);
        for n in 1..=8 {
            let a = DMatrix::from_fn(n, n, |_, _| rnd());
            let c = charpoly(&a);
            let pa = eval_matrix(&c, &a);
            assert!(
                pa.norm() < 1e-11 * (1.0 + a.norm().powi(n as i32)),
                "n={n} ‖p(A)‖={}",
                pa.norm()
            );
        }
    }
}
