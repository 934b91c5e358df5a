//! The closed loop inside the boundary layer as one linear map.
//!
//! In regulation (`x_d = 0`) and inside the boundary layer (`|s_i| ≤ φ_i` on every channel, so
//! `sat(s_i/φ_i) = s_i/φ_i`), the law (3.3) is linear in the estimate: with `γ_i = 1 - K_i/φ_i` and
//! `Γ = diag(γ_i)`,
//!
//! ```text
//! u(k) = L x̂(k),    L = (G B)⁻¹ (Γ G − G A)     (one input: L = G (γ I − A) / (G B)).
//! ```
//!
//! With the delays of [`crate::sim::step`] — late observer data `d`, an unseen plant-input delay `d_in`, a seen
//! (computational) plant-input delay `d_c` — the loop of [`crate::sim::step`] is then `ζ(k+1) = M ζ(k)` for the
//! augmented state
//!
//! ```text
//! ζ(k) = [x(k); x̂(k); u(k−1), …, u(k−D_u); y(k−1), …, y(k−d)],    D_u = d_c + max(d, d_in),
//! ```
//!
//! (plant state, estimate after the observer update, then the delay lines, newest first; each `u` slot holds
//! the `m` inputs, each `y` slot the `p` outputs), where
//!
//! - `u(k) = L x̂_p(k)`, with `x̂_p = x̂` or, with the predictor,
//!   `x̂_p(k) = A^d x̂(k) + Σ_{j=0}^{d-1} A^{d-1-j} B u(k-d-d_c+j)`;
//! - `x(k+1) = A_p x(k) + B_p u(k - d_c - d_in)`;
//! - `x̂(k+1) = (A - HC) x̂(k) + B u(k - d - d_c) + H y(k - d)`, `y(k) = C_p x(k)`, so for `d = d_c = 0` this
//!   is `(A - HC + B L) x̂(k) + H C_p x(k)`;
//! - the delay lines shift, taking in `u(k)` and `y(k) = C_p x(k)`.
//!
//! With Su, Drakunov & Özgüner's law ([`Law::DisturbanceEstimate`]) the law has a memory and no saturation: in
//! regulation `s = −G x̂_p`, `eq = G (I − A) x̂_p`, so the law of [`crate::sim::step`] is
//!
//! ```text
//! u(k) = L₋ x̂_p(k) + r(k−1),   r(k) = R x̂_p(k) + r(k−1),   L₋ = −(G B)⁻¹ (G + G A),   R = −(G B)⁻¹ G
//! ```
//!
//! (`L₋` is `L` with `Γ = −I`; the memory `r` is the estimate `d̂` of the disturbance, an integrator of the
//! sliding variables), linear at every `|s|` without actuator limits: the augmented state gains the block
//! `r(k−1)` (`m` entries) after the delay lines. The estimate's start `d̂(0) = 0` is a transient of one sample
//! and leaves `M` unchanged. The super-twisting law ([`Law::SuperTwisting`]) is this law inside its band
//! `|ζ| ≤ k₂ T²` (`ν = s + d̂`; its integrator `V(k+1) = −(s + d̂)` there follows the loop and adds no mode), a
//! band that holds a neighbourhood of the origin: its loop matrix is Su et al.'s.
//!
//! The order is `n_p + n + m D_u + p d` (`+ m` with the law's memory). Its spectral radius decides local stability exactly: a small-signal run
//! inside the layer grows like `ρ(M)^k`. Without delay and with the plant equal to the model, the coordinates
//! `(x - x̂, x̂)` make `M` block triangular, and `eig(M) = eig(A_eq) ∪ eig(A - HC)` (Theorem 1's `A_eq`
//! and the observer (3.7)), which [`crate::design::equivalent`] and the thesis's Conditions describe; with delay
//! or mismatch they no longer do (the thesis's Chapter 5 remark).

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};
use crate::system::Delays;
use crate::system::{Design, Law, Plant};

/// The largest delay [`loop_matrix`] accepts (the matrix grows with it).
pub const MAX_LOOP_DELAY: usize = 2_000;

/// Where each part of the augmented state sits: half-open index ranges.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Plant state `x(k)`.
    pub plant: std::ops::Range<usize>,
    /// Estimate `x̂(k)`.
    pub estimate: std::ops::Range<usize>,
    /// Control delay line `u(k-1), …, u(k-D_u)` (`m` entries a slot).
    pub u_line: std::ops::Range<usize>,
    /// Measurement delay line `y(k-1), …, y(k-d)` (`p` entries a slot).
    pub y_line: std::ops::Range<usize>,
    /// The law's memory `r(k-1)` (`m` entries; empty for a law without memory).
    pub law: std::ops::Range<usize>,
}

/// The augmented boundary-layer transition matrix and its layout.
#[derive(Clone, Debug)]
pub struct LoopMatrix {
    /// `M`.
    pub m: DMatrix<f64>,
    /// The state layout.
    pub layout: Layout,
}

/// The linear law inside the layer: `L = (G B)⁻¹ (Γ G - G A)` (`m x n`); for one input `G (γ I - A) / (G B)`,
/// computed in that form.
pub fn layer_gain(d: &Design) -> Result<DMatrix<f64>> {
    let m = d.inputs();
    if m == 1 {
        let g = DVector::from_iterator(d.g.ncols(), d.g.row(0).iter().cloned());
        let gb = crate::validate::surface_gb(g.as_slice(), d.b.as_slice())?;
        let gamma = crate::validate::gamma(d.k[0], d.phi[0])?;
        let l = (&g * gamma - d.a.tr_mul(&g)) / gb;
        return Ok(DMatrix::from_row_slice(1, l.len(), l.as_slice()));
    }
    let (_, inv) = crate::validate::surface_gb_matrix(&d.g, &d.b)?;
    let inv = DMatrix::from_row_slice(m, m, &inv);
    let mut gam = DMatrix::zeros(m, m);
    for i in 0..m {
        gam[(i, i)] = crate::validate::gamma(d.k[i], d.phi[i])?;
    }
    Ok(inv * (gam * &d.g - &d.g * &d.a))
}

/// Builds `M` for the design, the true plant, an observer delay and an unseen input delay (module docs):
/// [`loop_matrix_for`] with only those two.
///
/// # Errors
/// Those of [`loop_matrix_for`].
pub fn loop_matrix(d: &Design, p: &Plant, observer_delay: usize, input_delay: usize) -> Result<LoopMatrix> {
    loop_matrix_for(d, p, &Delays::new(observer_delay, input_delay))
}

/// Builds `M` for the design, the true plant and the delays (module docs), with the boundary-layer law (3.3).
///
/// # Errors
/// Shapes and finiteness naming the matrix; [`Error::Parameter`] for `φ ≤ 0`, `K < 0` or a delay over
/// [`MAX_LOOP_DELAY`]; [`Error::Surface`].
pub fn loop_matrix_for(d: &Design, p: &Plant, delays: &Delays) -> Result<LoopMatrix> {
    loop_matrix_law(d, p, delays, &Law::BoundaryLayer)
}

/// The law's memory in the loop: its order (`m` for [`Law::DisturbanceEstimate`] and [`Law::SuperTwisting`], else
/// 0), after checking that
/// the loop matrix models `law`.
///
/// # Errors
/// [`Error::Parameter`] naming `law` for a law that is not linear in any band: Gao's reaching law (its
/// `ε T sgn(s)` switches at every sample), Bartoszewicz's law (its reference `s_d(k)` makes the loop
/// time-varying; after `k*` it is the boundary-layer loop with `K_i = φ_i`, which the bindings analyse) and the
/// implicit law (the boundary-layer loop with `φ_i = K_i`, likewise).
pub fn law_memory(law: &Law, inputs: usize) -> Result<usize> {
    match law {
        Law::BoundaryLayer => Ok(0),
        // the super-twisting law is Su et al.'s inside its band `|ζ| ≤ k2 T²`, which holds a neighbourhood of the
        // origin (module docs)
        Law::DisturbanceEstimate | Law::SuperTwisting { .. } => Ok(inputs),
        Law::Reaching { .. } => Err(Error::parameter(
            "law",
            "Gao's reaching law switches eps T sgn(s) at every sample: the loop is linear in no band around the \
             surface, so it has no loop matrix",
        )),
        Law::Bartoszewicz { .. } | Law::Implicit => Err(Error::parameter(
            "law",
            format!(
                "the loop matrix models the boundary-layer law and Su et al.'s law; the {} law is that \
                 boundary-layer loop with another K or phi, to be mapped before",
                law.name()
            ),
        )),
    }
}

/// Builds `M` for the design, the true plant, the delays and the switching law (module docs): the
/// boundary-layer law (3.3) or Su et al.'s law (with its memory).
///
/// # Errors
/// Those of [`loop_matrix_for`]; [`law_memory`]'s for another law.
pub fn loop_matrix_law(d: &Design, p: &Plant, delays: &Delays, law: &Law) -> Result<LoopMatrix> {
    let n = d.validate()?;
    let np = p.validate_for(d)?;
    let (mi, po) = (d.inputs(), d.outputs());
    for (arg, dl) in [
        ("observer_delay", delays.observer),
        ("input_delay", delays.input),
        ("computation_delay", delays.computation),
    ] {
        if dl > MAX_LOOP_DELAY {
            return Err(Error::parameter(
                arg,
                format!("the loop matrix is built for at most {MAX_LOOP_DELAY} samples of delay, got {dl}"),
            ));
        }
    }
    let memory = law_memory(law, mi)?;
    let (dd, di, dc) = (delays.observer, delays.input, delays.computation);
    let du = dc + dd.max(di);
    let (ix, ie, iu, iy) = (0, np, np + n, np + n + du * mi);
    let il = iy + dd * po;
    let dim = il + memory;
    let mut m = DMatrix::zeros(dim, dim);
    // the rows of `gain · x̂_p(k)` over ζ(k)
    let over_state = |gain: &DMatrix<f64>| {
        let mut r = DMatrix::zeros(mi, dim);
        if delays.predictor && dd > 0 {
            // gain A^{d-1-j} B on u(k - d - d_c + j), j = d-1 down to 0, and gain A^d on x̂
            let mut la = gain.clone();
            for j in (0..dd).rev() {
                let slot = dd + dc - j - 1;
                r.view_mut((0, iu + slot * mi), (mi, mi)).copy_from(&(&la * &d.b));
                la = &la * &d.a;
            }
            r.view_mut((0, ie), (mi, n)).copy_from(&la);
        } else {
            r.view_mut((0, ie), (mi, n)).copy_from(gain);
        }
        r
    };
    // the rows of u(k) over ζ(k): L x̂_p(k), or L₋ x̂_p(k) + r(k-1) with the memory
    let mut r = if memory == 0 {
        over_state(&layer_gain(d)?)
    } else {
        over_state(&layer_gain(&Design {
            k: vec![2.0; mi],
            phi: vec![1.0; mi],
            ..d.clone()
        })?)
    };
    if memory > 0 {
        // r(k) = R x̂_p(k) + r(k-1), R = -(G B)⁻¹ G
        let (_, inv) = crate::validate::surface_gb_matrix(&d.g, &d.b)?;
        let gain = -(DMatrix::from_row_slice(mi, mi, &inv) * &d.g);
        let mut rows = over_state(&gain);
        for i in 0..mi {
            r[(i, il + i)] = 1.0;
            rows[(i, il + i)] = 1.0;
        }
        m.rows_mut(il, mi).copy_from(&rows);
    }
    // plant: x' = Ap x + Bp u(k - d_c - d_in)
    m.view_mut((ix, ix), (np, np)).copy_from(&p.a);
    if dc + di == 0 {
        let mut blk = m.rows_mut(ix, np);
        blk += &p.b * &r;
    } else {
        m.view_mut((ix, iu + (dc + di - 1) * mi), (np, mi)).copy_from(&p.b);
    }
    // estimate: x̂' = (A - HC) x̂ + B u(k - d - d_c) + H y(k - d)
    let f = &d.a - &d.h * &d.c;
    m.view_mut((ie, ie), (n, n)).copy_from(&f);
    if dd + dc == 0 {
        let mut blk = m.rows_mut(ie, n);
        blk += &d.b * &r;
    } else {
        m.view_mut((ie, iu + (dd + dc - 1) * mi), (n, mi)).copy_from(&d.b);
    }
    if dd == 0 {
        m.view_mut((ie, ix), (n, np)).copy_from(&(&d.h * &p.c));
    } else {
        m.view_mut((ie, iy + (dd - 1) * po), (n, po)).copy_from(&d.h);
    }
    // control line: u(k) enters, the rest shifts
    if du > 0 {
        m.rows_mut(iu, mi).copy_from(&r);
        for i in mi..du * mi {
            m[(iu + i, iu + i - mi)] = 1.0;
        }
    }
    // measurement line: y(k) = Cp x(k) enters, the rest shifts
    if dd > 0 {
        m.view_mut((iy, ix), (po, np)).copy_from(&p.c);
        for i in po..dd * po {
            m[(iy + i, iy + i - po)] = 1.0;
        }
    }
    Ok(LoopMatrix {
        m,
        layout: Layout {
            plant: ix..ie,
            estimate: ie..iu,
            u_line: iu..iy,
            y_line: iy..il,
            law: il..dim,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::equivalent::equivalent_matrix;
    use crate::eig;
    use crate::sim::scenario::Scenario;
    use crate::sim::trajectory::simulate;
    use crate::system::Options;

    use crate::testutil::rnd;

    fn random_design(n: usize, seed: &mut u64) -> Design {
        let a = DMatrix::from_fn(n, n, |_, _| rnd(seed) / n as f64);
        let b = DVector::from_fn(n, |_, _| rnd(seed));
        let c = DVector::from_fn(n, |_, _| rnd(seed));
        let poles: Vec<_> = (0..n - 1)
            .map(|i| nalgebra::Complex::new(0.1 * i as f64, 0.0))
            .collect();
        let g = crate::place_g(
            &a,
            &crate::design::surface::column(&b),
            &poles,
            crate::design::surface::Route::Canonical,
        )
        .unwrap()
        .row();
        let opoles: Vec<_> = (0..n)
            .map(|i| nalgebra::Complex::new(0.2 - 0.1 * i as f64, 0.0))
            .collect();
        let h = crate::observer_gain(&a, &crate::system::row(&c), &opoles)
            .unwrap()
            .0
            .column(0)
            .into_owned();
        Design::siso(a, &b, &c, &h, &g, 0.25, 1.0)
    }

    /// A random design with `m` inputs and `p` outputs: a hand-made surface `G = Bᵀ + 0.3 R` and a small
    /// random observer gain (the small-signal test needs linearity, not stability).
    fn random_mimo(n: usize, m: usize, q: usize, seed: &mut u64) -> Design {
        let a = DMatrix::from_fn(n, n, |_, _| rnd(seed) / n as f64);
        let b = DMatrix::from_fn(n, m, |_, _| rnd(seed));
        let g = b.transpose() + DMatrix::from_fn(m, n, |_, _| 0.3 * rnd(seed));
        Design {
            c: DMatrix::from_fn(q, n, |_, _| rnd(seed)),
            h: DMatrix::from_fn(n, q, |_, _| 0.2 * rnd(seed)),
            a,
            b,
            g,
            k: (0..m).map(|i| 0.25e9 * (1.0 + 0.2 * i as f64)).collect(),
            phi: vec![1e9; m],
        }
    }

    /// The true plant of a small-signal test: the design model with `A` 5 % larger, or a random plant of order
    /// `np` when that differs from the model's.
    fn true_plant(d: &Design, np: usize, seed: &mut u64) -> Plant {
        let (n, m, q) = (d.a.nrows(), d.inputs(), d.outputs());
        if np == n {
            return Plant {
                a: &d.a * 1.05,
                b: d.b.clone(),
                c: d.c.clone(),
            };
        }
        Plant {
            a: DMatrix::from_fn(np, np, |_, _| rnd(seed) / np as f64),
            b: DMatrix::from_fn(np, m, |_, _| rnd(seed)),
            c: DMatrix::from_fn(q, np, |_, _| rnd(seed)),
        }
    }

    /// `steps` samples of regulation from `x0`, `xh0` with the delays and the law (no divergence test).
    fn small_signal(
        d: &Design,
        p: &Plant,
        dl: &Delays,
        law: Law,
        x0: &DVector<f64>,
        xh0: &DVector<f64>,
        steps: usize,
    ) -> crate::sim::trajectory::Trajectory {
        let sc = Scenario {
            plant: p.clone(),
            options: Options {
                observer_delay: dl.observer,
                input_delay: dl.input,
                computation_delay: dl.computation,
                predictor: dl.predictor,
                u_max: None,
                divergence_bound: 1e300,
                law,
                ..Options::default()
            },
            xd: Some(vec![0.0; (steps + 1) * d.a.nrows()]),
            x0: Some(x0.as_slice().to_vec()),
            xh0: Some(xh0.as_slice().to_vec()),
            ..Scenario::new(d.clone())
        };
        simulate(&sc).unwrap()
    }

    /// The largest gap between `M^j z` and the run's plant state and estimate at the samples `range` (`z` the
    /// augmented state at the first of them), relative to the largest entry of the augmented state.
    fn largest_gap(
        m: &DMatrix<f64>,
        mut z: DVector<f64>,
        tr: &crate::sim::trajectory::Trajectory,
        range: std::ops::Range<usize>,
    ) -> f64 {
        let (np, n) = (tr.x.len() / tr.len, tr.xh.len() / tr.len);
        let mut worst: f64 = 0.0;
        for k in range {
            let scale = z.amax().max(1e-300);
            for i in 0..np {
                worst = worst.max((z[i] - tr.x[k * np + i]).abs() / scale);
            }
            for i in 0..n {
                worst = worst.max((z[np + i] - tr.xh[k * n + i]).abs() / scale);
            }
            z = m * z;
        }
        worst
    }

    #[test]
    fn without_delay_or_mismatch_the_spectrum_separates() {
        let mut seed = 11u64;
        for n in 2..=5 {
            let d = random_design(n, &mut seed);
            let p = Plant::from(&d);
            let lm = loop_matrix(&d, &p, 0, 0).unwrap();
            assert_eq!(lm.m.nrows(), 2 * n);
            let got = eig::eigenvalues(&lm.m).unwrap();
            let (b, g) = (
                DVector::from_column_slice(d.b.as_slice()),
                DVector::from_iterator(n, d.g.row(0).iter().cloned()),
            );
            let mut want = eig::eigenvalues(
                &equivalent_matrix(
                    &d.a,
                    &crate::design::surface::column(&b),
                    &crate::system::row(&g),
                    &[0.75],
                )
                .unwrap(),
            )
            .unwrap();
            want.extend(eig::eigenvalues(&(&d.a - &d.h * &d.c)).unwrap());
            assert!(eig::match_distance(&got, &want) < 1e-6, "n={n}: {got:?} vs {want:?}");
        }
    }

    #[test]
    fn small_signal_simulation_follows_the_matrix_exactly() {
        let mut seed = 3u64;
        for &(n, np, m, q, od, id, cd, pred) in &[
            (2, 2, 1, 1, 0, 0, 0, false),
            (3, 3, 1, 1, 1, 0, 0, false),
            (3, 3, 1, 1, 0, 2, 0, false),
            (2, 4, 1, 1, 2, 1, 0, false),
            (3, 5, 1, 1, 3, 3, 0, false),
            (3, 3, 1, 1, 0, 0, 2, false),
            (3, 3, 1, 1, 2, 0, 0, true),
            (2, 4, 1, 1, 2, 1, 3, true),
            (3, 3, 1, 1, 1, 2, 2, true),
            (4, 4, 1, 1, 0, 0, 1, true),
            (3, 5, 1, 1, 4, 0, 1, true),
            (4, 4, 2, 2, 0, 0, 0, false),
            (4, 4, 2, 2, 1, 2, 0, false),
            (3, 5, 2, 3, 2, 1, 0, false),
            (5, 5, 3, 1, 0, 3, 0, false),
            (4, 4, 2, 2, 2, 1, 1, true),
            (3, 4, 2, 3, 3, 0, 2, true),
        ] {
            // A wide layer (γ = 0.75 on the first channel): the linear regime holds however the loop grows.
            let d = if m == 1 && q == 1 {
                Design {
                    k: vec![0.25e9],
                    phi: vec![1e9],
                    ..random_design(n, &mut seed)
                }
            } else {
                random_mimo(n, m, q, &mut seed)
            };
            let p = true_plant(&d, np, &mut seed);
            let dl = Delays {
                observer: od,
                input: id,
                computation: cd,
                predictor: pred,
            };
            let lm = loop_matrix_for(&d, &p, &dl).unwrap();
            assert_eq!(lm.m.nrows(), np + n + m * (cd + od.max(id)) + q * od);
            // Tiny initial state: |s| stays far inside the layer φ = 1.
            let x0 = DVector::from_fn(np, |_, _| 1e-6 * rnd(&mut seed));
            let xh0 = DVector::from_fn(n, |_, _| 1e-6 * rnd(&mut seed));
            let steps = 40;
            let tr = small_signal(&d, &p, &dl, Law::BoundaryLayer, &x0, &xh0, steps);
            assert!(tr.s.iter().all(|s| s.abs() < d.phi[0]));
            let mut z = DVector::zeros(lm.m.nrows());
            z.rows_mut(0, np).copy_from(&x0);
            z.rows_mut(np, n).copy_from(&xh0);
            let worst = largest_gap(&lm.m, z, &tr, 0..steps);
            assert!(worst < 1e-12, "n={n} np={np} m={m} p={q} {dl:?}: {worst:e}");
        }
    }

    /// Su et al.'s law: from `k = 1` (after the estimate's start `d̂(0) = 0`) a small-signal run follows `M` with
    /// the law's memory exactly, every delay and the predictor; and the memory's part of the layout is `m` wide.
    #[test]
    fn su_law_follows_the_matrix_with_its_memory() {
        let mut seed = 29u64;
        for &(n, np, m, q, od, id, cd, pred) in &[
            (3, 3, 1, 1, 0, 0, 0, false),
            (3, 3, 1, 1, 1, 0, 0, false),
            (2, 4, 1, 1, 2, 1, 1, false),
            (3, 3, 1, 1, 2, 0, 1, true),
            (4, 4, 2, 2, 0, 0, 0, false),
            (4, 4, 2, 2, 1, 2, 0, false),
            (3, 5, 2, 3, 2, 1, 1, true),
            (5, 5, 3, 1, 0, 3, 2, false),
        ] {
            let d = if m == 1 && q == 1 {
                random_design(n, &mut seed)
            } else {
                random_mimo(n, m, q, &mut seed)
            };
            let p = true_plant(&d, np, &mut seed);
            let dl = Delays {
                observer: od,
                input: id,
                computation: cd,
                predictor: pred,
            };
            let law = Law::DisturbanceEstimate;
            let lm = loop_matrix_law(&d, &p, &dl, &law).unwrap();
            let du = cd + od.max(id);
            assert_eq!(lm.m.nrows(), np + n + m * du + q * od + m);
            assert_eq!(lm.layout.law.len(), m);
            let x0 = DVector::from_fn(np, |_, _| 1e-6 * rnd(&mut seed));
            let xh0 = DVector::from_fn(n, |_, _| 1e-6 * rnd(&mut seed));
            let steps = 30;
            let tr = small_signal(&d, &p, &dl, law.clone(), &x0, &xh0, steps);
            // ζ(1): x(1), x̂(1), u(0) newest in the control line, y(0) in the measurement line, r(0) = 0
            let mut z = DVector::zeros(lm.m.nrows());
            for i in 0..np {
                z[i] = tr.x[np + i];
            }
            for i in 0..n {
                z[np + i] = tr.xh[n + i];
            }
            if du > 0 {
                for i in 0..m {
                    z[lm.layout.u_line.start + i] = tr.u[i];
                }
            }
            if od > 0 {
                let y0 = &p.c * &x0;
                for i in 0..q {
                    z[lm.layout.y_line.start + i] = y0[i];
                }
            }
            let worst = largest_gap(&lm.m, z, &tr, 1..steps);
            assert!(worst < 1e-12, "n={n} np={np} m={m} p={q} {dl:?}: {worst:e}");
        }
    }

    #[test]
    fn laws_without_a_loop_matrix_are_refused_by_name() {
        let mut seed = 5u64;
        let d = random_design(3, &mut seed);
        let p = Plant::from(&d);
        for law in [
            Law::Reaching {
                qt: vec![0.5],
                et: vec![0.1],
            },
            Law::Implicit,
            Law::Bartoszewicz {
                lower: vec![0.0],
                upper: vec![0.0],
                steps: 3,
            },
        ] {
            let e = loop_matrix_law(&d, &p, &Delays::default(), &law)
                .unwrap_err()
                .to_string();
            assert!(e.contains("law"), "{e}");
        }
        assert_eq!(
            loop_matrix_law(&d, &p, &Delays::default(), &Law::BoundaryLayer)
                .unwrap()
                .m,
            loop_matrix_for(&d, &p, &Delays::default()).unwrap().m
        );
    }
}
