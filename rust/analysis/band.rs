//! The quasi-sliding band under a bounded disturbance: peak-to-peak (ℓ∞ → ℓ∞) gains of the boundary-layer loop.
//!
//! Inside the boundary layer and in regulation the loop of [`crate::sim::step`] is the linear system of
//! [`crate::analysis::loop_matrix`] driven by its two exogenous inputs, the input disturbance `w(k)` (`m` values,
//! added to the plant input: `x(k+1) = A_p x(k) + B_p (u(k - d_c - d_in) + w(k))`) and the measurement noise
//! `v(k)` (`p` values, `y(k) = C_p x(k) + v(k)`, what the observer and its delay line receive):
//!
//! ```text
//! ζ(k+1) = M ζ(k) + E_w w(k) + E_v v(k),      ζ(0) = 0,
//! s(k) = -G x̂_p(k) = C_s ζ(k),   x(k) = C_x ζ(k),   u(k) = L x̂_p(k) = C_u ζ(k),
//! ```
//!
//! with `E_w = [B_p; 0; 0; 0]`, `E_v = [0; H; 0; 0]` without observer delay (the observer reads `y(k)` at once)
//! and `E_v = [0; 0; 0; I_p 0 …]` with it (`y(k)` enters the measurement line), and `x̂_p = X_p ζ` the estimate the
//! law sees (`x̂` or, with the predictor, `A^d x̂ + Σ A^{d-1-j} B u(k-d-d_c+j)`). No output has a direct
//! feedthrough: `s(k)`, `x(k)`, `u(k)` depend on the inputs up to `k - 1` only.
//!
//! For `|w_i(k)| ≤ w̄_i`, `|v_l(k)| ≤ v̄_l` the largest `|o(k)|` of an output `o` over all `k` and all such
//! signals is the ℓ₁ norm of its impulse responses,
//!
//! ```text
//! sup_k |o(k)| = Σ_i w̄_i ‖h_{w_i→o}‖₁ + Σ_l v̄_l ‖h_{v_l→o}‖₁,    ‖h_{i→o}‖₁ = Σ_{t≥1} |c_o M^{t-1} e_i|,
//! ```
//!
//! approached by `w_i(k) = w̄_i sign h_{w_i→o}(N - k)` at `k = N` (and attained in the limit). [`band_gains`]
//! returns these norms for every output and input, the partial sums to `T` terms plus a certified bound of the
//! tail beyond. The tail is bounded geometrically in a weighted norm: with `X > 0` from the Stein equation
//! `X - (M/r)ᵀ X (M/r) = I` (`r = (1 + ρ(M))/2`, solved by Smith's doubling) and its Cholesky factor
//! `X = Rᵀ R`, the contraction factor in `‖ζ‖_X = ‖R ζ‖` is computed, not assumed:
//! `ρ̂ = ‖R M R⁻¹‖₂ < 1` (largest singular value). Then for `z_T = M^T e_i`
//!
//! ```text
//! Σ_{t>T} |c_o M^{t-1} e_i| ≤ ‖c_o R⁻¹‖₂ ‖R z_T‖₂ / (1 - ρ̂),
//! ```
//!
//! and the sum runs until that tail is within the requested relative tolerance of the partial sum (or a step
//! limit is reached: the returned bounds stay valid, only wider). The bounds hold up to floating-point rounding
//! of the sums and of the computed `ρ̂` (relative errors of order `T·ε` and `ε·cond(X)`).

use nalgebra::{DMatrix, DVector};

use crate::analysis::loop_matrix::{layer_gain, loop_matrix_for, Layout};
use crate::analysis::stability::{check_loop_order, Dims};
use crate::eig;
use crate::error::{Error, Result};
use crate::system::{Delays, Design, Plant};

/// The boundary-layer loop with its exogenous inputs and outputs (module docs).
#[derive(Clone, Debug)]
pub struct Lifted {
    /// `M`, the transition matrix of [`loop_matrix_for`].
    pub m: DMatrix<f64>,
    /// Its state layout.
    pub layout: Layout,
    /// `E_w` (`N x m`): the input disturbance.
    pub e_w: DMatrix<f64>,
    /// `E_v` (`N x p`): the measurement noise.
    pub e_v: DMatrix<f64>,
    /// `X_p` (`n x N`): the estimate the law sees, `x̂_p = X_p ζ`.
    pub x_p: DMatrix<f64>,
    /// `C_s = -G X_p` (`m x N`): the sliding variables in regulation.
    pub c_s: DMatrix<f64>,
    /// `C_u = L X_p` (`m x N`): the control inside the layer.
    pub c_u: DMatrix<f64>,
}

impl Lifted {
    /// The order `N` of the lifted state.
    pub fn order(&self) -> usize {
        self.m.nrows()
    }

    /// `C_x` (`n_p x N`): the plant state.
    pub fn c_x(&self) -> DMatrix<f64> {
        let np = self.layout.plant.len();
        let mut c = DMatrix::zeros(np, self.order());
        for i in 0..np {
            c[(i, self.layout.plant.start + i)] = 1.0;
        }
        c
    }

    /// The outputs `[C_s; C_x; C_u]` (`(2 m + n_p) x N`) and the inputs `[E_w, E_v]` (`N x (m + p)`) of
    /// [`band_gains`], in that order.
    pub fn outputs_inputs(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let (mi, po, np, dim) = (
            self.e_w.ncols(),
            self.e_v.ncols(),
            self.layout.plant.len(),
            self.order(),
        );
        let mut c = DMatrix::zeros(2 * mi + np, dim);
        c.rows_mut(0, mi).copy_from(&self.c_s);
        c.rows_mut(mi, np).copy_from(&self.c_x());
        c.rows_mut(mi + np, mi).copy_from(&self.c_u);
        let mut e = DMatrix::zeros(dim, mi + po);
        e.columns_mut(0, mi).copy_from(&self.e_w);
        e.columns_mut(mi, po).copy_from(&self.e_v);
        (c, e)
    }
}

/// Builds the lifted loop of the design, the true plant and the delays (module docs).
///
/// # Errors
/// Those of [`loop_matrix_for`].
pub fn lifted(d: &Design, p: &Plant, delays: &Delays) -> Result<Lifted> {
    let lm = loop_matrix_for(d, p, delays)?;
    let (n, mi, po) = (d.a.nrows(), d.inputs(), d.outputs());
    let lay = lm.layout.clone();
    let dim = lm.m.nrows();
    let (dd, dc) = (delays.observer, delays.computation);
    let mut x_p = DMatrix::zeros(n, dim);
    if delays.predictor && dd > 0 {
        // A^{d-1-j} B on u(k - d - d_c + j), j = d-1 down to 0, and A^d on x̂ (as the loop matrix's law row)
        let mut pw = DMatrix::identity(n, n);
        for j in (0..dd).rev() {
            let slot = dd + dc - j - 1;
            x_p.view_mut((0, lay.u_line.start + slot * mi), (n, mi))
                .copy_from(&(&pw * &d.b));
            pw = &pw * &d.a;
        }
        x_p.view_mut((0, lay.estimate.start), (n, n)).copy_from(&pw);
    } else {
        x_p.view_mut((0, lay.estimate.start), (n, n))
            .copy_from(&DMatrix::identity(n, n));
    }
    let l = layer_gain(d)?;
    let c_s = -(&d.g * &x_p);
    let c_u = &l * &x_p;
    let mut e_w = DMatrix::zeros(dim, mi);
    e_w.rows_mut(lay.plant.start, lay.plant.len()).copy_from(&p.b);
    let mut e_v = DMatrix::zeros(dim, po);
    if dd == 0 {
        e_v.rows_mut(lay.estimate.start, n).copy_from(&d.h);
    } else {
        e_v.rows_mut(lay.y_line.start, po).copy_from(&DMatrix::identity(po, po));
    }
    Ok(Lifted {
        m: lm.m,
        layout: lay,
        e_w,
        e_v,
        x_p,
        c_s,
        c_u,
    })
}

/// How far [`band_gains`] sums.
#[derive(Clone, Copy, Debug)]
pub struct BandOptions {
    /// Relative tolerance: the sum stops once every tail bound is at most `rtol` times its partial sum (for an
    /// output whose gain from an input is zero, `rtol` times that output's largest gain).
    pub rtol: f64,
    /// The most terms summed.
    pub max_steps: usize,
}

impl Default for BandOptions {
    fn default() -> Self {
        BandOptions {
            rtol: 1e-9,
            max_steps: 1_000_000,
        }
    }
}

/// The ℓ₁ norms of the impulse responses of the lifted loop (module docs).
#[derive(Clone, Debug)]
pub struct BandGains {
    /// Partial sums `Σ_{t=1}^{T} |c_o M^{t-1} e_i|` (`(2 m + n_p) x (m + p)`: rows `s`, `x`, `u`; columns `w`,
    /// `v`): lower bounds of the norms. Infinite (with `tail`) when the loop is not stable.
    pub lower: DMatrix<f64>,
    /// The certified bounds of the tails beyond `T`: `lower + tail` bounds the norms from above.
    pub tail: DMatrix<f64>,
    /// `T`, the terms summed.
    pub steps: usize,
    /// `ρ(M)`.
    pub rho: f64,
    /// The contraction factor `ρ̂ = ‖R M R⁻¹‖₂` of the weighted norm (`ρ ≤ ρ̂ < 1`); `NaN` when unstable.
    pub rho_hat: f64,
    /// The condition number of the weight `X = Rᵀ R`; `NaN` when unstable.
    pub weight_cond: f64,
    /// Whether every tail met the tolerance within `max_steps` terms.
    pub converged: bool,
}

impl BandGains {
    /// Whether the loop is stable inside the layer (`ρ(M) < 1`, and a weight with `ρ̂ < 1` was found).
    pub fn stable(&self) -> bool {
        self.rho_hat < 1.0
    }
}

/// A weight `R` (upper triangular, `X = Rᵀ R`) with `‖R M R⁻¹‖₂ < 1`, the factor and `cond(X)`, or `None` when
/// no candidate contracts (module docs).
fn contracting_weight(mm: &DMatrix<f64>, rho: f64) -> Option<(DMatrix<f64>, f64, f64)> {
    let dim = mm.nrows();
    for frac in [0.5, 0.25, 0.125, 0.0625] {
        let r = 1.0 - frac * (1.0 - rho);
        if r <= 0.0 {
            continue;
        }
        // Smith's doubling: X = Σ_k (Âᵀ)^k Â^k, Â = M / r, in 2^j terms after j rounds.
        let mut ak = mm / r;
        let mut x = DMatrix::<f64>::identity(dim, dim);
        let mut ok = false;
        for _ in 0..64 {
            let inc = ak.transpose() * &x * &ak;
            x += &inc;
            ak = &ak * &ak;
            if !x.iter().all(|v| v.is_finite()) {
                break;
            }
            if ak.norm() <= 1e-18 {
                ok = true;
                break;
            }
        }
        if !ok {
            continue;
        }
        let x = (&x + x.transpose()) * 0.5;
        let Some(ch) = x.clone().cholesky() else {
            continue;
        };
        let rt = ch.l().transpose(); // X = L Lᵀ = Rᵀ R with R = Lᵀ
        let Some(rinv) = rt.clone().try_inverse() else {
            continue;
        };
        let w = &rt * mm * &rinv;
        let sv = w.singular_values();
        let rho_hat = sv.max();
        if rho_hat.is_finite() && rho_hat < 1.0 {
            let ev = x.symmetric_eigenvalues();
            let cond = ev.max() / ev.min();
            return Some((rt, rho_hat, cond));
        }
    }
    None
}

/// The peak-to-peak gains of the lifted loop, the partial sums and certified tails (module docs).
///
/// # Errors
/// Those of [`lifted`]; [`Error::Parameter`] for a loop beyond the eigenvalue order limit, `rtol` not in
/// `(0, 1)` or `max_steps = 0`; [`Error::Numerical`] from the eigenvalue solve.
pub fn band_gains(lf: &Lifted, opts: &BandOptions) -> Result<BandGains> {
    if !(opts.rtol > 0.0 && opts.rtol < 1.0) {
        return Err(Error::parameter(
            "rtol",
            format!("must be in (0, 1), got {}", opts.rtol),
        ));
    }
    if opts.max_steps == 0 {
        return Err(Error::parameter("max_steps", "must be at least 1"));
    }
    let (c, e) = lf.outputs_inputs();
    let (no, ni) = (c.nrows(), e.ncols());
    let rho = eig::spectral_radius(&lf.m)?;
    let unstable = |rho: f64| BandGains {
        lower: DMatrix::from_element(no, ni, f64::INFINITY),
        tail: DMatrix::from_element(no, ni, f64::INFINITY),
        steps: 0,
        rho,
        rho_hat: f64::NAN,
        weight_cond: f64::NAN,
        converged: false,
    };
    if !(rho < 1.0) {
        return Ok(unstable(rho));
    }
    let Some((rt, rho_hat, weight_cond)) = contracting_weight(&lf.m, rho) else {
        return Ok(unstable(rho));
    };
    // ‖c_o R⁻¹‖₂ for every output: rows of C R⁻¹, from Rᵀ Y = Cᵀ.
    let cr = rt
        .transpose()
        .solve_lower_triangular(&c.transpose())
        .ok_or_else(|| Error::Numerical {
            detail: "the weight of the band's tail bound is singular".into(),
        })?;
    let c_norm: Vec<f64> = (0..no).map(|o| cr.column(o).norm()).collect();
    let mut lower = DMatrix::<f64>::zeros(no, ni);
    let mut tail = DMatrix::<f64>::zeros(no, ni);
    let mut z = e.clone();
    let mut steps = 0;
    let mut converged = false;
    let check_every = 16;
    while steps < opts.max_steps {
        let y = &c * &z;
        lower += y.abs();
        z = &lf.m * &z;
        steps += 1;
        if steps % check_every == 0 || steps == opts.max_steps {
            let rz = &rt * &z;
            let mut all = true;
            for i in 0..ni {
                let zn = rz.column(i).norm() / (1.0 - rho_hat);
                for o in 0..no {
                    tail[(o, i)] = c_norm[o] * zn;
                }
            }
            for o in 0..no {
                let row_max = lower.row(o).max();
                for i in 0..ni {
                    let scale = if lower[(o, i)] > 0.0 { lower[(o, i)] } else { row_max };
                    if !(tail[(o, i)] <= opts.rtol * scale) {
                        all = false;
                    }
                }
            }
            if all {
                converged = true;
                break;
            }
        }
    }
    Ok(BandGains {
        lower,
        tail,
        steps,
        rho,
        rho_hat,
        weight_cond,
        converged,
    })
}

/// [`lifted`] then [`band_gains`], with the eigenvalue order limit of [`crate::analysis::stability`].
///
/// # Errors
/// Those of [`lifted`] and [`band_gains`].
pub fn band_for(d: &Design, p: &Plant, delays: &Delays, opts: &BandOptions) -> Result<(Lifted, BandGains)> {
    check_loop_order(Dims::of(d, p), delays)?;
    let lf = lifted(d, p, delays)?;
    let g = band_gains(&lf, opts)?;
    Ok((lf, g))
}

/// `Σ_i bound_i · gains[(o, i)]` for every output `o`: the peaks of the outputs for the per-input bounds.
pub fn peaks(gains: &DMatrix<f64>, bounds: &DVector<f64>) -> DVector<f64> {
    gains * bounds
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::rnd;

    fn random_mimo(n: usize, m: usize, q: usize, seed: &mut u64) -> Design {
        // A small random loop: A scaled to be stable, G = Bᵀ, K/φ = 0.5 (γ = 0.5), a small observer gain.
        let a = DMatrix::from_fn(n, n, |_, _| 0.4 * rnd(seed) / n as f64);
        let b = DMatrix::from_fn(n, m, |_, _| rnd(seed));
        Design {
            c: DMatrix::from_fn(q, n, |_, _| rnd(seed)),
            h: DMatrix::from_fn(n, q, |_, _| 0.1 * rnd(seed)),
            g: b.transpose() + DMatrix::from_fn(m, n, |_, _| 0.1 * rnd(seed)),
            a,
            b,
            k: vec![0.5; m],
            phi: vec![1.0; m],
        }
    }

    /// A random loop of `(n, m, p, observer, input, computation delays, predictor)`, its plant the design model.
    fn random_case(
        (n, m, q, od, id, cd, pred): (usize, usize, usize, usize, usize, usize, bool),
        seed: &mut u64,
    ) -> (Design, Plant, Delays) {
        let d = random_mimo(n, m, q, seed);
        let p = Plant::from(&d);
        let dl = Delays {
            observer: od,
            input: id,
            computation: cd,
            predictor: pred,
        };
        (d, p, dl)
    }

    /// A direct transcription: sum `|c M^{t-1} e|` for many terms.
    fn brute(lf: &Lifted, terms: usize) -> DMatrix<f64> {
        let (c, e) = lf.outputs_inputs();
        let mut acc = DMatrix::zeros(c.nrows(), e.ncols());
        let mut z = e;
        for _ in 0..terms {
            acc += (&c * &z).abs();
            z = &lf.m * z;
        }
        acc
    }

    #[test]
    fn the_law_row_is_the_layer_gain_on_the_predicted_estimate() {
        let mut seed = 7u64;
        for &(n, m, q, od, id, cd, pred) in &[
            (3, 1, 1, 0, 0, 0, false),
            (3, 2, 2, 2, 1, 1, true),
            (4, 2, 3, 3, 0, 2, true),
            (4, 3, 1, 1, 2, 0, false),
        ] {
            let (d, p, dl) = random_case((n, m, q, od, id, cd, pred), &mut seed);
            let lf = lifted(&d, &p, &dl).unwrap();
            // u(k) enters the first slot of the control line (or, without a line, M's plant rows hold B_p C_u).
            if lf.layout.u_line.len() > 0 {
                let row = lf.m.rows(lf.layout.u_line.start, m).into_owned();
                assert!((row - &lf.c_u).amax() < 1e-12);
            }
            assert_eq!(lf.e_v.ncols(), q);
        }
    }

    #[test]
    fn the_bounds_enclose_a_long_direct_sum() {
        let mut seed = 5u64;
        for &(n, m, q, od, id, cd, pred) in &[
            (2, 1, 1, 0, 0, 0, false),
            (3, 1, 1, 1, 0, 0, false),
            (3, 2, 2, 0, 1, 0, false),
            (3, 2, 3, 2, 0, 1, true),
            (4, 3, 2, 1, 1, 1, false),
        ] {
            let (d, p, dl) = random_case((n, m, q, od, id, cd, pred), &mut seed);
            let (lf, g) = band_for(&d, &p, &dl, &BandOptions::default()).unwrap();
            assert!(g.converged && g.stable() && g.rho <= g.rho_hat + 1e-12, "{g:?}");
            let want = brute(&lf, 20 * g.steps + 2000);
            for o in 0..want.nrows() {
                for i in 0..want.ncols() {
                    let (lo, hi) = (g.lower[(o, i)], g.lower[(o, i)] + g.tail[(o, i)]);
                    let w = want[(o, i)];
                    assert!(
                        lo <= w * (1.0 + 1e-12) && w <= hi * (1.0 + 1e-12),
                        "{o},{i}: {lo} {w} {hi}"
                    );
                    assert!(hi - lo <= 1e-9 * w.max(want.row(o).max()) * 1.0001);
                }
            }
        }
    }

    #[test]
    fn an_unstable_loop_has_no_finite_band() {
        let mut seed = 9u64;
        let mut d = random_mimo(3, 1, 1, &mut seed);
        d.a *= 20.0; // the estimate's loop inside the layer is no longer stable
        let p = Plant::from(&d);
        let (_, g) = band_for(&d, &p, &Delays::default(), &BandOptions::default()).unwrap();
        assert!(g.rho >= 1.0 && !g.stable() && g.lower[(0, 0)].is_infinite());
    }

    #[test]
    fn bad_options_are_refused() {
        let mut seed = 1u64;
        let d = random_mimo(2, 1, 1, &mut seed);
        let lf = lifted(&d, &Plant::from(&d), &Delays::default()).unwrap();
        for rtol in [0.0, 1.0, f64::NAN, -1.0] {
            let e = band_gains(&lf, &BandOptions { rtol, max_steps: 10 }).unwrap_err();
            assert!(e.to_string().contains("rtol"), "{e}");
        }
        let e = band_gains(
            &lf,
            &BandOptions {
                rtol: 1e-6,
                max_steps: 0,
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("max_steps"));
    }
}
