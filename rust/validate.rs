//! Input checks shared by every routine: shapes, finiteness, symmetry and definiteness.
//!
//! Each check names the argument it rejects, so the message that reaches the user (in Rust or, through the
//! bindings, in Python) says which matrix is wrong and how. Symmetry is tested within a tolerance scaled by the
//! matrix norm (as scipy's `_are_validate_args` does); round-off asymmetry is removed, not rejected.

use nalgebra::{Cholesky, DMatrix, DVector, SymmetricEigen};

use crate::error::{Error, Result};

/// Relative asymmetry `‖M - Mᵀ‖_F / ‖M‖_F` above which a weight is rejected rather than symmetrised.
pub const SYMMETRY_TOL: f64 = 1e-10;
/// Relative negative eigenvalue `λ_min / ‖M‖_F` tolerated as round-off in a positive semidefinite weight.
pub const PSD_TOL: f64 = 1e-12;

/// Rejects NaN and ±inf entries.
pub fn finite(arg: &str, m: &DMatrix<f64>) -> Result<()> {
    for c in 0..m.ncols() {
        for r in 0..m.nrows() {
            let v = m[(r, c)];
            if !v.is_finite() {
                return Err(Error::NonFinite {
                    arg: arg.to_string(),
                    row: r,
                    col: c,
                    value: v,
                });
            }
        }
    }
    Ok(())
}

/// Rejects NaN and ±inf entries of a vector.
pub fn finite_vec(arg: &str, v: &DVector<f64>) -> Result<()> {
    for (i, x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(Error::NonFinite {
                arg: arg.to_string(),
                row: i,
                col: 0,
                value: *x,
            });
        }
    }
    Ok(())
}

/// Rejects a non-finite *result*: the computation overflowed (the data are badly scaled), which must be an
/// error rather than a silent inf or NaN.
pub fn finite_output<'a>(what: &str, values: impl IntoIterator<Item = &'a f64>) -> Result<()> {
    if values.into_iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::Numerical {
            detail: format!("{what} overflowed to a non-finite value; rescale the data (states, inputs or time)"),
        })
    }
}

/// A finite, non-empty square matrix; returns its order.
pub fn square(arg: &str, m: &DMatrix<f64>) -> Result<usize> {
    if m.nrows() == 0 || m.ncols() == 0 {
        return Err(Error::shape(arg, format!("is empty ({}x{})", m.nrows(), m.ncols())));
    }
    if m.nrows() != m.ncols() {
        return Err(Error::shape(
            arg,
            format!("must be square, got {}x{}", m.nrows(), m.ncols()),
        ));
    }
    finite(arg, m)?;
    Ok(m.nrows())
}

/// A finite matrix with `rows` rows and at least one column; returns its number of columns.
pub fn with_rows(arg: &str, m: &DMatrix<f64>, rows: usize, other: &str) -> Result<usize> {
    if m.ncols() == 0 {
        return Err(Error::shape(arg, format!("is empty ({}x{})", m.nrows(), m.ncols())));
    }
    if m.nrows() != rows {
        return Err(Error::shape(
            arg,
            format!(
                "must have {rows} rows to match {other}, got {}x{}",
                m.nrows(),
                m.ncols()
            ),
        ));
    }
    finite(arg, m)?;
    Ok(m.ncols())
}

/// A finite matrix of exactly `rows x cols`.
pub fn exact(arg: &str, m: &DMatrix<f64>, rows: usize, cols: usize, why: &str) -> Result<()> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(Error::shape(
            arg,
            format!("must be {rows}x{cols} ({why}), got {}x{}", m.nrows(), m.ncols()),
        ));
    }
    finite(arg, m)
}

/// A finite vector of length `n`.
pub fn vec_len(arg: &str, v: &DVector<f64>, n: usize, other: &str) -> Result<()> {
    slice_len(arg, v.as_slice(), n, other)
}

/// [`vec_len`] of a slice.
pub fn slice_len(arg: &str, v: &[f64], n: usize, other: &str) -> Result<()> {
    if v.len() != n {
        return Err(Error::shape(
            arg,
            format!("must have length {n} to match {other}, got {}", v.len()),
        ));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(Error::NonFinite {
            arg: arg.to_string(),
            row: i,
            col: 0,
            value: v[i],
        });
    }
    Ok(())
}

/// Checks symmetry within [`SYMMETRY_TOL`] (relative to the Frobenius norm) and returns `(M + Mᵀ)/2`.
pub fn symmetrised(arg: &str, m: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let norm = m.norm();
    let asym = (m - m.transpose()).norm();
    if asym > SYMMETRY_TOL * norm {
        return Err(Error::weight(
            arg,
            format!(
                "must be symmetric: ‖{arg} - {arg}ᵀ‖_F / ‖{arg}‖_F = {:.3e} exceeds {SYMMETRY_TOL:.0e}",
                asym / norm
            ),
        ));
    }
    Ok((m + m.transpose()) * 0.5)
}

fn min_eigenvalue(m: &DMatrix<f64>) -> f64 {
    match SymmetricEigen::try_new(m.clone(), f64::EPSILON, 10_000) {
        Some(e) => e.eigenvalues.iter().cloned().fold(f64::INFINITY, f64::min),
        None => f64::NAN,
    }
}

/// A symmetric positive semidefinite `n x n` weight; returns it symmetrised.
///
/// The test is a Cholesky factorisation of `M + τ‖M‖_F I` with `τ =` [`PSD_TOL`], so eigenvalues that are
/// negative only by round-off pass; the minimum eigenvalue is computed only for the error message.
pub fn psd(arg: &str, m: &DMatrix<f64>, n: usize, why: &str) -> Result<DMatrix<f64>> {
    exact(arg, m, n, n, why)?;
    let s = symmetrised(arg, m)?;
    let norm = s.norm();
    let shifted = &s + DMatrix::identity(n, n) * (PSD_TOL * norm).max(f64::MIN_POSITIVE);
    if Cholesky::new(shifted).is_none() {
        return Err(Error::weight(
            arg,
            format!(
                "must be positive semidefinite, but its smallest eigenvalue is {:.6e}",
                min_eigenvalue(&s)
            ),
        ));
    }
    Ok(s)
}

/// A symmetric positive definite `m x m` weight; returns it symmetrised.
pub fn pd(arg: &str, m: &DMatrix<f64>, size: usize, why: &str) -> Result<DMatrix<f64>> {
    exact(arg, m, size, size, why)?;
    let s = symmetrised(arg, m)?;
    let lmin = if size == 1 { s[(0, 0)] } else { min_eigenvalue(&s) };
    // Definiteness relative to the norm: a smallest eigenvalue below n·eps·‖M‖ is numerically singular.
    if !(lmin > (size as f64) * f64::EPSILON * s.norm()) || Cholesky::new(s.clone()).is_none() {
        return Err(Error::weight(
            arg,
            format!("must be positive definite, but its smallest eigenvalue is {lmin:.6e}"),
        ));
    }
    Ok(s)
}

// ---------------------------------------------------------------------------------------------------------------
// The loop's checks: every entry point (simulate, sweeps, the loop matrix, the robust search) calls these, so a
// value is refused with the same words whichever layer sees it first.

/// `|G B| / (‖G‖ ‖B‖)` at or below which a surface is rejected (the law (3.3) divides by `G B`).
pub const SURFACE_TOL: f64 = 1e-12;

/// The longest delay line accepted, in samples (a delay of `N` or more samples already acts like `N` in a run of
/// `N` samples; this bound keeps a typo from allocating gigabytes).
pub const MAX_DELAY: usize = 100_000;

/// `G B` of a surface, refused when it is zero to working precision or not finite.
///
/// The test `|G B| > tol ‖G‖ ‖B‖` is made on `G` and `B` scaled by their largest entries, so that a surface
/// whose norms overflow is not called "zero"; a `G B` that overflows is refused as bad scaling.
pub fn surface_gb(g: &[f64], b: &[f64]) -> Result<f64> {
    if let Some(i) = g.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite {
            arg: "G".to_string(),
            row: 0,
            col: i,
            value: g[i],
        });
    }
    let gb = crate::numeric::dot(g, b);
    if !gb.is_finite() {
        return Err(Error::Numerical {
            detail: format!(
                "G B overflows ({gb}): the surface and the model's B are badly scaled; rescale the states or the input"
            ),
        });
    }
    // The norms directly when their squares are comfortably inside the range of f64 (the usual case: no
    // division), else on the vectors scaled by their largest entries (entries at most 1 in magnitude, even for
    // subnormal scales), without allocating either way: a sweep checks a million surfaces this way.
    let sq = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>();
    let (mut gg, mut bb) = (sq(g), sq(b));
    let mut gbs = gb;
    let comfortable = |q: f64| q > 1e-290 && q < 1e290;
    if !(comfortable(gg) && comfortable(bb)) {
        let top = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let (sg, sb) = (top(g), top(b));
        (gbs, gg, bb) = (0.0, 0.0, 0.0);
        for (x, y) in g.iter().zip(b) {
            let xs = if sg > 0.0 { x / sg } else { 0.0 };
            let ys = if sb > 0.0 { y / sb } else { 0.0 };
            gbs += xs * ys;
            gg += xs * xs;
            bb += ys * ys;
        }
    }
    if !(gbs.abs() > SURFACE_TOL * gg.sqrt() * bb.sqrt()) {
        return Err(Error::Surface {
            detail: format!(
                "G B = {gb:.6e} is zero to working precision (|G B| / (‖G‖ ‖B‖) <= {SURFACE_TOL:.0e}); the \
                 control law (3.3) divides by G B"
            ),
        });
    }
    Ok(gb)
}

/// `G B` (`m x m`) of a surface `G` (`m x n`) and an input matrix `B` (`n x m`), and its inverse, refused when
/// `G B` is singular or ill-conditioned to working precision or not finite.
///
/// One input: [`surface_gb`] of the row and the column, and `1/(G B)`. Several: entry `(i, j)` is
/// `dot(G_i, B_j)` summed left to right; the test is `σ_min(G B) > tol ‖G‖_F ‖B‖_F` (for one input the scalar
/// test), which also bounds the condition number of `G B`; the message gives `σ_min`, the ratio and
/// `cond(G B)`. Returns `(G B, (G B)⁻¹)`, row-major.
pub fn surface_gb_matrix(g: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<(Vec<f64>, Vec<f64>)> {
    let m = b.ncols();
    let n = b.nrows();
    if m == 1 {
        let gr: Vec<f64> = g.row(0).iter().cloned().collect();
        let gb = surface_gb(&gr, b.as_slice())?;
        return Ok((vec![gb], vec![1.0 / gb]));
    }
    finite("G", g)?;
    let mut gb = vec![0.0; m * m];
    let (mut gr, mut bc) = (vec![0.0; n], vec![0.0; n]);
    for i in 0..m {
        for (j, gj) in gr.iter_mut().enumerate() {
            *gj = g[(i, j)];
        }
        for k in 0..m {
            bc.copy_from_slice(b.column(k).as_slice());
            gb[i * m + k] = crate::numeric::dot(&gr, &bc);
        }
    }
    if let Some(v) = gb.iter().find(|v| !v.is_finite()) {
        return Err(Error::Numerical {
            detail: format!(
                "G B overflows ({v}): the surface and the model's B are badly scaled; rescale the states or the input"
            ),
        });
    }
    let gbm = DMatrix::from_row_slice(m, m, &gb);
    // Scaled by the norms of G and B so that the test neither overflows nor calls a small surface "zero".
    let (ng, nb) = (g.norm(), b.norm());
    let sv = (&gbm / ng.max(f64::MIN_POSITIVE) / nb.max(f64::MIN_POSITIVE)).singular_values();
    let (smin, smax) = (sv.min(), sv.max());
    if !(smin > SURFACE_TOL) {
        return Err(Error::Surface {
            detail: format!(
                "G B ({m}x{m}) is singular to working precision: its smallest singular value is {:.6e} \
                 (σ_min(G B) / (‖G‖ ‖B‖) = {smin:.3e} <= {SURFACE_TOL:.0e}, cond(G B) = {:.3e}); the control law \
                 (3.3) multiplies by (G B)⁻¹",
                smin * ng * nb,
                smax / smin
            ),
        });
    }
    let inv = gbm.clone().try_inverse().ok_or_else(|| Error::Surface {
        detail: format!("G B ({m}x{m}) cannot be inverted (cond(G B) = {:.3e})", smax / smin),
    })?;
    let inv_rm: Vec<f64> = (0..m * m).map(|ij| inv[(ij / m, ij % m)]).collect();
    finite_output("(G B)⁻¹", inv_rm.iter())?;
    Ok((gb, inv_rm))
}

/// The inputs `m` of `B` (`n x m`) and outputs `p` of `C` (`p x n`) of a model of order `n`, checked (shapes,
/// finiteness); `prefix` is `""` for the design model or `"plant "`. A model is strictly proper: it has no `D`.
pub fn model_io(b: &DMatrix<f64>, c: &DMatrix<f64>, n: usize, prefix: &str) -> Result<(usize, usize)> {
    let (bn, cn) = (format!("{prefix}B"), format!("{prefix}C"));
    if b.nrows() != n || b.ncols() == 0 {
        return Err(Error::shape(
            &bn,
            format!(
                "must be n x m with n = {n} (the order of {prefix}A) and m >= 1 inputs, got {}x{}",
                b.nrows(),
                b.ncols()
            ),
        ));
    }
    if c.ncols() != n || c.nrows() == 0 {
        return Err(Error::shape(
            &cn,
            format!(
                "must be p x n with n = {n} (the order of {prefix}A) and p >= 1 outputs, got {}x{} (a model is \
                 strictly proper: there is no D)",
                c.nrows(),
                c.ncols()
            ),
        ));
    }
    finite(&bn, b)?;
    finite(&cn, c)?;
    Ok((b.ncols(), c.nrows()))
}

/// A plant's input and output matrices `(b, c)` have the design model's `m` inputs and `p` outputs (`(db, dc)`).
pub fn same_io(b: &DMatrix<f64>, c: &DMatrix<f64>, db: &DMatrix<f64>, dc: &DMatrix<f64>) -> Result<()> {
    if b.ncols() != db.ncols() {
        return Err(Error::shape(
            "plant B",
            format!(
                "has {} inputs (columns); the design model's B has {}",
                b.ncols(),
                db.ncols()
            ),
        ));
    }
    if c.nrows() != dc.nrows() {
        return Err(Error::shape(
            "plant C",
            format!(
                "has {} outputs (rows); the design model's C has {}",
                c.nrows(),
                dc.nrows()
            ),
        ));
    }
    Ok(())
}

/// The name of channel `i` of a per-input parameter: `arg` itself for one input, `arg[i]` for several.
pub fn channel(arg: &str, i: usize, m: usize) -> String {
    if m == 1 {
        arg.to_string()
    } else {
        format!("{arg}[{i}]")
    }
}

/// A per-input parameter (`K`, `phi`, `u_max`): one value per input.
pub fn per_input(arg: &str, v: &[f64], m: usize) -> Result<()> {
    if v.len() != m {
        return Err(Error::shape(
            arg,
            format!(
                "must have one value per input (m = {m}, the columns of B), or be a scalar, got {}",
                v.len()
            ),
        ));
    }
    Ok(())
}

/// The parameters of Gao's reaching law, `q_i T ∈ (0, 1)` and `ε_i T > 0` (finite), one per input, named `q`
/// and `epsilon` (`q[i]`, `epsilon[i]` for several inputs).
pub fn reaching_law(qt: &[f64], et: &[f64], m: usize) -> Result<()> {
    per_input("q", qt, m)?;
    per_input("epsilon", et, m)?;
    for (i, (&q, &e)) in qt.iter().zip(et).enumerate() {
        if !(q > 0.0 && q < 1.0) {
            return Err(Error::parameter(
                &channel("q", i, m),
                format!("the reaching law needs 0 < q Ts < 1, got q Ts = {q}"),
            ));
        }
        if !(e.is_finite() && e > 0.0) {
            return Err(Error::parameter(
                &channel("epsilon", i, m),
                format!("the reaching law needs a finite epsilon Ts > 0, got epsilon Ts = {e}"),
            ));
        }
    }
    Ok(())
}

/// The super-twisting law's `k_{1,i} T` and `k_{2,i} T²`: `m` values each, finite and positive (named `k1`,
/// `k2`, `k1[i]`, ... as the controller's gains).
pub fn super_twisting_law(k1t: &[f64], k2t2: &[f64], m: usize) -> Result<()> {
    per_input("k1", k1t, m)?;
    per_input("k2", k2t2, m)?;
    for (i, (&a, &b)) in k1t.iter().zip(k2t2).enumerate() {
        if !(a.is_finite() && a > 0.0) {
            return Err(Error::parameter(
                &channel("k1", i, m),
                format!("the super-twisting law needs a finite k1 Ts > 0, got k1 Ts = {a}"),
            ));
        }
        if !(b.is_finite() && b > 0.0) {
            return Err(Error::parameter(
                &channel("k2", i, m),
                format!("the super-twisting law needs a finite k2 Ts² > 0, got k2 Ts² = {b}"),
            ));
        }
    }
    Ok(())
}

/// Actuator limits `u_max,i > 0` (∞ means none on that channel).
pub fn actuator_limits(u_max: Option<&[f64]>) -> Result<()> {
    if let Some(u) = u_max {
        for (i, &m) in u.iter().enumerate() {
            if !(m > 0.0) {
                return Err(Error::parameter(
                    &channel("u_max", i, u.len()),
                    format!("the actuator limit must be positive, got {m}"),
                ));
            }
        }
    }
    Ok(())
}

/// `γ = 1 - K/φ` (Theorem 1's eigenvalue), refused when `K/φ` overflows (bad scaling, named `K`).
pub fn gamma(k: f64, phi: f64) -> Result<f64> {
    let gamma = 1.0 - k / phi;
    if !gamma.is_finite() {
        return Err(Error::parameter(
            "K",
            format!(
                "K / phi = {k:e} / {phi:e} overflows, so gamma = 1 - K/phi is not finite; the gains are badly scaled"
            ),
        ));
    }
    Ok(gamma)
}

/// A sliding gain `K ≥ 0`, finite.
pub fn sliding_gain(arg: &str, k: f64) -> Result<f64> {
    if !(k.is_finite() && k >= 0.0) {
        return Err(Error::parameter(
            arg,
            format!("the sliding gain must be non-negative and finite, got {k}"),
        ));
    }
    Ok(k)
}

/// A boundary-layer thickness `φ > 0`, finite, whose reciprocal is finite too (the law multiplies by `1/φ`).
pub fn boundary_layer(arg: &str, phi: f64) -> Result<f64> {
    if !(phi.is_finite() && phi > 0.0) {
        return Err(Error::parameter(
            arg,
            format!("the boundary-layer thickness must be positive, got {phi}"),
        ));
    }
    if !(1.0 / phi).is_finite() {
        return Err(Error::parameter(
            arg,
            format!("the boundary-layer thickness {phi:e} is too small: its reciprocal overflows"),
        ));
    }
    Ok(phi)
}

/// A delay of at most [`MAX_DELAY`] samples.
pub fn delay(arg: &str, d: usize) -> Result<usize> {
    if d > MAX_DELAY {
        return Err(Error::parameter(
            arg,
            format!("must be at most {MAX_DELAY} samples, got {d}"),
        ));
    }
    Ok(d)
}

/// An actuator limit `u_max > 0` (∞ means none).
pub fn actuator_limit(u_max: Option<f64>) -> Result<Option<f64>> {
    if let Some(m) = u_max {
        if !(m > 0.0) {
            return Err(Error::parameter(
                "u_max",
                format!("the actuator limit must be positive, got {m}"),
            ));
        }
    }
    Ok(u_max)
}

/// A divergence bound `> 0` (∞ allowed).
pub fn divergence_bound(bound: f64) -> Result<f64> {
    if !(bound > 0.0) {
        return Err(Error::parameter(
            "divergence_bound",
            format!("must be positive, got {bound}"),
        ));
    }
    Ok(bound)
}

/// A signal given sample by sample: one finite value per sample.
pub fn samples(arg: &str, a: &[f64], steps: usize) -> Result<()> {
    if a.len() != steps {
        return Err(Error::shape(
            arg,
            format!("must have one value per sample ({steps}), got {}", a.len()),
        ));
    }
    if let Some(i) = a.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite {
            arg: arg.to_string(),
            row: i,
            col: 0,
            value: a[i],
        });
    }
    Ok(())
}

/// A signal of `channels` values a sample, given sample by sample (row-major): `steps x channels` finite
/// values. One channel: [`samples`].
pub fn channel_samples(arg: &str, a: &[f64], steps: usize, channels: usize) -> Result<()> {
    if channels == 1 {
        return samples(arg, a, steps);
    }
    if a.len() != steps * channels {
        return Err(Error::shape(
            arg,
            format!(
                "must have one row of {channels} values (one per channel) per sample ({steps}), got {} values",
                a.len()
            ),
        ));
    }
    if let Some(i) = a.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite {
            arg: arg.to_string(),
            row: i / channels,
            col: i % channels,
            value: a[i],
        });
    }
    Ok(())
}

/// A noise level: non-negative and finite.
pub fn level(arg: &str, level: f64) -> Result<f64> {
    if !(level.is_finite() && level >= 0.0) {
        return Err(Error::parameter(
            arg,
            format!("the noise level must be non-negative and finite, got {level}"),
        ));
    }
    Ok(level)
}

/// A desired trajectory of `N + 1` rows of `n` values (row-major), finite; returns `N`.
pub fn desired_states(xd: &[f64], n: usize) -> Result<usize> {
    if n == 0 || !xd.len().is_multiple_of(n) || xd.len() / n < 2 {
        return Err(Error::shape(
            "xd",
            format!(
                "must have at least 2 rows of {n} values (N + 1 rows for N samples), got {} values",
                xd.len()
            ),
        ));
    }
    if let Some(i) = xd.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite {
            arg: "xd".to_string(),
            row: i / n,
            col: i % n,
            value: xd[i],
        });
    }
    Ok(xd.len() / n - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_off_asymmetry_is_symmetrised() {
        let m = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0 + 1e-14, 3.0]);
        let s = psd("Q", &m, 2, "test").unwrap();
        assert_eq!(s[(0, 1)], s[(1, 0)]);
    }

    #[test]
    fn real_asymmetry_is_rejected() {
        let m = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 0.0, 3.0]);
        let e = psd("Q", &m, 2, "test").unwrap_err();
        assert!(e.to_string().contains("must be symmetric"), "{e}");
    }

    #[test]
    fn indefinite_is_rejected_with_its_eigenvalue() {
        let m = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let e = psd("Q", &m, 2, "test").unwrap_err();
        assert!(e.to_string().contains("-1.000000e0"), "{e}");
        let z = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]);
        assert!(psd("Q", &z, 2, "test").is_ok());
        assert!(pd("R", &z, 2, "test").is_err());
    }

    #[test]
    fn non_finite_names_the_entry() {
        let m = DMatrix::from_row_slice(2, 2, &[1.0, f64::NAN, 0.0, 1.0]);
        match square("A", &m).unwrap_err() {
            Error::NonFinite { arg, row, col, value } => {
                assert_eq!((arg.as_str(), row, col), ("A", 0, 1));
                assert!(value.is_nan());
            }
            e => panic!("wrong error {e:?}"),
        }
    }

    #[test]
    fn empty_and_non_square_are_rejected() {
        assert!(square("A", &DMatrix::zeros(0, 0))
            .unwrap_err()
            .to_string()
            .contains("empty"));
        assert!(square("A", &DMatrix::zeros(2, 3))
            .unwrap_err()
            .to_string()
            .contains("square"));
    }

    #[test]
    fn surface_check_scales_before_it_tests() {
        // ‖G‖² ‖B‖² overflows (the unscaled test squares them), G B does not: a good surface, not "zero".
        let (g, b) = ([1e200, 1e200], [1e100, -0.5e100]);
        assert_eq!(surface_gb(&g, &b).unwrap(), 5e299);
        let (g, b) = ([1e200, 0.0], [1e-250, 1e-250]);
        assert_eq!(surface_gb(&g, &b).unwrap(), 1e-50);
        let (g, b) = ([1e300, 1e300], [1e300, 0.0]);
        let e = surface_gb(&g, &b).unwrap_err().to_string();
        assert!(e.contains("badly scaled"), "{e}");
        let e = surface_gb(&[1.0, -1.0], &[1.0, 1.0]).unwrap_err().to_string();
        assert!(e.contains("zero to working precision"), "{e}");
        assert!(surface_gb(&[1e-300, 0.0], &[1e-300, 0.0]).is_ok());
    }

    #[test]
    fn gamma_must_be_finite() {
        assert_eq!(gamma(0.25, 1.0).unwrap(), 0.75);
        let e = gamma(1e308, 1e-300).unwrap_err().to_string();
        assert!(e.starts_with("K: K / phi"), "{e}");
    }

    #[test]
    fn super_twisting_parameters_are_checked_by_channel() {
        assert!(super_twisting_law(&[0.5], &[0.1], 1).is_ok());
        assert!(super_twisting_law(&[1e-300, 1e300], &[1e-300, 1e300], 2).is_ok());
        for (a, b, want) in [
            (
                0.0,
                0.1,
                "k1: the super-twisting law needs a finite k1 Ts > 0, got k1 Ts = 0",
            ),
            (f64::NAN, 0.1, "k1: "),
            (f64::INFINITY, 0.1, "k1: "),
            (
                0.5,
                -1.0,
                "k2: the super-twisting law needs a finite k2 Ts² > 0, got k2 Ts² = -1",
            ),
            (0.5, f64::NAN, "k2: "),
        ] {
            let msg = super_twisting_law(&[a], &[b], 1).unwrap_err().to_string();
            assert!(msg.starts_with(want), "{msg}");
        }
        let msg = super_twisting_law(&[0.5, 0.5], &[0.1, 0.0], 2).unwrap_err().to_string();
        assert!(msg.starts_with("k2[1]: "), "{msg}");
        let msg = super_twisting_law(&[0.5], &[0.1, 0.1], 2).unwrap_err().to_string();
        assert!(msg.starts_with("k1: "), "{msg}");
    }

    #[test]
    fn reaching_law_parameters_are_checked_by_channel() {
        assert!(reaching_law(&[0.5], &[0.1], 1).is_ok());
        assert!(reaching_law(&[1e-300, 0.999], &[1e-300, 1e300], 2).is_ok());
        for (q, e, want) in [
            (1.0, 0.1, "q: the reaching law needs 0 < q Ts < 1, got q Ts = 1"),
            (0.0, 0.1, "q: "),
            (f64::NAN, 0.1, "q: "),
            (
                0.5,
                0.0,
                "epsilon: the reaching law needs a finite epsilon Ts > 0, got epsilon Ts = 0",
            ),
            (0.5, f64::INFINITY, "epsilon: "),
            (0.5, f64::NAN, "epsilon: "),
        ] {
            let msg = reaching_law(&[q], &[e], 1).unwrap_err().to_string();
            assert!(msg.starts_with(want), "{msg}");
        }
        let msg = reaching_law(&[0.5, 2.0], &[0.1, 0.1], 2).unwrap_err().to_string();
        assert!(msg.starts_with("q[1]: "), "{msg}");
        let msg = reaching_law(&[0.5], &[0.1, 0.1], 2).unwrap_err().to_string();
        assert!(msg.starts_with("q: must have one value per input"), "{msg}");
    }
}
