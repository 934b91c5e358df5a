//! Many surfaces for one plant: `lqsmc` over a batch of weights, `place_g` over a batch of pole sets.
//!
//! The canonical form of `(A, B)` is computed once and shared; each row then costs only its own reduced
//! problem (a small Riccati equation for `lqsmc`, Ackermann on the `(n-1)`-state chain for `place_g`). Rows are
//! independent and run in parallel with rayon; each row's arithmetic does not depend on the thread that runs
//! it, so the results are the same for any thread count. A row that fails (a weight that is not positive
//! semidefinite, a lonely complex pole, a Riccati equation without a stabilising solution…) gives its error,
//! without spoiling the others.

use nalgebra::{Complex, DMatrix, DVector};
use rayon::prelude::*;

use crate::design::canonical::CanonicalForm;
use crate::design::surface::{lqsmc_canonical, place_g_canonical};
use crate::error::{Error, Result};
use crate::poly;
use crate::validate;

/// One result per row: the surface, or why it could not be designed.
pub type Rows = Vec<Result<DVector<f64>>>;

/// `lqsmc(A, B, Qs[i])` for every `i`.
///
/// # Errors
/// Only for the shared data (`A`, `B` shapes, controllability); per-row failures are in the rows.
pub fn lqsmc_batch(a: &DMatrix<f64>, b: &DVector<f64>, qs: &[DMatrix<f64>]) -> Result<Rows> {
    crate::design::canonical::validate_pair(a, b)?;
    let cf = CanonicalForm::new(a, b)?;
    let n = a.nrows();
    Ok(qs
        .par_iter()
        .map(|q| {
            let q = crate::design::riccati::weight(
                "Q",
                q,
                n,
                "the order of A",
                crate::design::riccati::Definiteness::Semidefinite,
            )?;
            let g = lqsmc_canonical(&cf, &q)?;
            validate::finite_output("the surface G", g.iter())?;
            Ok(g)
        })
        .collect())
}

/// `place_g(A, B, poles[i])` for every `i` (each row `n-1` poles).
///
/// # Errors
/// Only for the shared data; per-row failures are in the rows.
pub fn place_g_batch(a: &DMatrix<f64>, b: &DVector<f64>, poles: &[Vec<Complex<f64>>]) -> Result<Rows> {
    let n = crate::design::canonical::validate_pair(a, b)?;
    let cf = CanonicalForm::new(a, b)?;
    Ok(poles
        .par_iter()
        .map(|p| {
            if p.len() + 1 != n {
                return Err(Error::poles(
                    "poles",
                    format!("place_g needs n - 1 = {} poles, got {}", n - 1, p.len()),
                ));
            }
            let c = poly::from_roots("poles", p)?;
            let g = place_g_canonical(&cf, &c)?;
            validate::finite_output("the surface G", g.iter())?;
            Ok(g)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::testutil::thesis;

    #[test]
    fn rows_equal_single_designs_and_failures_stay_in_their_row() {
        let (a, b) = thesis();
        let good = DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, 10.0, 100.0]));
        let bad = DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, -1.0, 1.0]));
        let rows = lqsmc_batch(&a, &b, &[good.clone(), bad, DMatrix::identity(3, 3)]).unwrap();
        assert_eq!(rows[0].as_ref().unwrap(), &crate::lqsmc(&a, &b, &good).unwrap());
        assert!(matches!(rows[1], Err(Error::Weight { .. })));
        assert_eq!(
            rows[2].as_ref().unwrap(),
            &crate::lqsmc(&a, &b, &DMatrix::identity(3, 3)).unwrap()
        );
        let p = vec![
            vec![Complex::new(0.1, 0.0), Complex::new(0.8, 0.0)],
            vec![Complex::new(0.1, 0.2); 2],
        ];
        let rows = place_g_batch(&a, &b, &p).unwrap();
        assert_eq!(rows[0].as_ref().unwrap(), &crate::place_g(&a, &b, &p[0]).unwrap());
        assert!(matches!(rows[1], Err(Error::Poles { .. })));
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
        let r1 = one.install(|| lqsmc_batch(&a, &b, &qs).unwrap());
        let r2 = two.install(|| lqsmc_batch(&a, &b, &qs).unwrap());
        for (x, y) in r1.iter().zip(&r2) {
            assert_eq!(x.as_ref().unwrap().as_slice(), y.as_ref().unwrap().as_slice());
        }
    }
}
