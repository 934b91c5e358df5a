//! The controller alone — the observer (3.2), the predictor, the sliding variables and the law (3.3) with its
//! boundary layer (3.6) and actuator limits — fed measured outputs instead of a simulated plant: what runs on a
//! target.
//!
//! [`Coefficients`] are the fixed quantities of the loop exactly as [`Loop`] prepares them (`A - H C`,
//! `G (I - A)`, `(G B)⁻¹`, `1/φ_i`, …, row-major), for code generators that transcribe the step of
//! [`crate::sim::step`] into another language and must reproduce it bit for bit.
//!
//! [`Runtime`] runs that step one sample at a time from live measurements `y(k)`. It is the one step of
//! [`crate::sim::step`] on one lane, not a second transcription: its plant is a *measurement plant* of order one,
//! `A_p = 0`, `B_p = 0`, `C_p = 0`, whose state is held at `-0` before every sample, and the measured `y(k)`
//! enters as the measurement noise `v(k)`. The step computes `y_l = C_{p,l} x + v_l = (0 · (-0)) + v_l =
//! -0 + v_l`, which is `v_l` for every `v_l` (`-0` is the additive identity of IEEE arithmetic: `-0 + 0 = +0`,
//! `-0 + (-0) = -0`), so the controller sees exactly the measurement and everything after is the loop's own
//! arithmetic.
//!
//! Of the three delay placements ([`crate::sim::step`]) two live in the controller: late observer data
//! (`observer_delay`) and the seen, computational delay (`computation_delay`: the observer is fed the applied
//! `u_c(k) = u(k - d_c)`). The unseen plant-input delay (`input_delay`) is the plant's alone — the observer is
//! fed the computed input whatever it is — so the controller neither needs nor takes it.

use crate::error::{Error, Result};
use crate::sim::step::{Loop, State};
use crate::system::{Design, Law, Options, Plant};
use nalgebra::{DMatrix, DVector};

/// The controller's options: the loop's, without what belongs to the plant (`input_delay`) or to a simulation
/// (`divergence_bound`).
fn controller_options(options: &Options) -> Options {
    Options {
        input_delay: 0,
        divergence_bound: f64::INFINITY,
        ..options.clone()
    }
}

/// The prepared quantities of one controller, as the loop's step uses them. Matrices are row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Coefficients {
    /// Model order `n`, inputs `m`, outputs `p`.
    pub n: usize,
    pub m: usize,
    pub p: usize,
    /// Late observer data `d`: the observer is fed `u_c(k-1-d)`, `y(k-1-d)`.
    pub observer_delay: usize,
    /// The computational delay `d_c`: the observer is fed the applied `u_c(k) = u(k - d_c)`.
    pub computation_delay: usize,
    /// Samples the predictor propagates (`d` with the predictor, else 0).
    pub predict: usize,
    /// `A - H C` (`n x n`), entry `(i, j)` = `a_ij - Σ_l h_il c_lj` summed left to right.
    pub f: Vec<f64>,
    /// `A` (`n x n`), for the predictor.
    pub a: Vec<f64>,
    /// `B` (`n x m`).
    pub b: Vec<f64>,
    /// `H` (`n x p`).
    pub h: Vec<f64>,
    /// `G` (`m x n`).
    pub g: Vec<f64>,
    /// `G (I - A)` (`m x n`).
    pub gm: Vec<f64>,
    /// `(G B)⁻¹` (`m x m`; `1 / (G B)` for one input).
    pub inv_gb: Vec<f64>,
    /// `K_i` (`m`).
    pub k: Vec<f64>,
    /// `1 / φ_i` (`m`).
    pub inv_phi: Vec<f64>,
    /// `u_max,i` (`m`), if limited.
    pub u_max: Option<Vec<f64>>,
}

impl Coefficients {
    /// The coefficients of `design` under `options` (their `input_delay` and `divergence_bound` are ignored).
    ///
    /// # Errors
    /// Everything [`Loop::new`] refuses: shapes, finiteness, `φ_i ≤ 0`, `K_i < 0`, `u_max,i ≤ 0`, delays over
    /// [`crate::validate::MAX_DELAY`], a singular or ill-conditioned `G B`.
    pub fn new(design: &Design, options: &Options) -> Result<Self> {
        if options.law != Law::BoundaryLayer {
            return Err(Error::parameter(
                "law",
                format!(
                    "the exported controller implements the boundary-layer law (3.3) only, got '{}'",
                    options.law.name()
                ),
            ));
        }
        let lp = Loop::new(design, &Plant::from(design), controller_options(options))?;
        let c = lp.coefs(false, false);
        let o = lp.options();
        Ok(Coefficients {
            n: lp.n(),
            m: lp.inputs(),
            p: lp.outputs(),
            observer_delay: o.observer_delay,
            computation_delay: o.computation_delay,
            predict: c.predict,
            f: c.f.to_vec(),
            a: c.a.to_vec(),
            b: c.b.to_vec(),
            h: c.h.to_vec(),
            g: c.g.to_vec(),
            gm: c.gm.to_vec(),
            inv_gb: c.inv_gb.to_vec(),
            k: c.k.to_vec(),
            inv_phi: c.inv_phi.to_vec(),
            u_max: c.u_max.map(|u| u.to_vec()),
        })
    }
}

/// The controller run one sample at a time from measured outputs (module docs): the loop's step on one lane.
#[derive(Clone, Debug)]
pub struct Runtime {
    lp: Loop,
    st: State,
    xh0: Vec<f64>,
    // x_d(k+1) of the last sample: the next sample's x_d(k).
    last_xd: Vec<f64>,
    w: Vec<f64>,
    y_scratch: Vec<f64>,
}

impl Runtime {
    /// The controller of `design` under `options` (their `input_delay` and `divergence_bound` are ignored),
    /// starting from the estimate `xh0` (`n` values) at `k = 0`.
    ///
    /// # Errors
    /// Those of [`Coefficients::new`]; `xh0` of the wrong length or not finite.
    pub fn new(design: &Design, options: &Options, xh0: &[f64]) -> Result<Self> {
        let m = design.b.ncols();
        let p = design.c.nrows();
        // The measurement plant: order one, A_p = 0, B_p = 0, C_p = 0.
        let plant = Plant {
            a: DMatrix::zeros(1, 1),
            b: DMatrix::zeros(1, m),
            c: DMatrix::zeros(p, 1),
        };
        let lp = Loop::new(design, &plant, controller_options(options))?;
        let st = lp.state(&DVector::from_element(1, -0.0), &DVector::from_column_slice(xh0))?;
        Ok(Runtime {
            st,
            xh0: xh0.to_vec(),
            last_xd: vec![0.0; lp.n()],
            w: vec![0.0; m],
            y_scratch: vec![0.0; p],
            lp,
        })
    }

    /// Back to `k = 0` with the initial estimate.
    pub fn reset(&mut self) {
        self.st = self.lp.fresh_state(&[-0.0], &self.xh0);
    }

    /// The index `k` of the next sample.
    pub fn k(&self) -> usize {
        self.st.k
    }

    /// The observer's state: `x̂(k)` after sample `k` (the initial estimate before the first).
    pub fn estimate(&self) -> &[f64] {
        self.st.xh.as_slice()
    }

    /// Model order `n`, inputs `m`, outputs `p`.
    pub fn dims(&self) -> (usize, usize, usize) {
        (self.lp.n(), self.lp.inputs(), self.lp.outputs())
    }

    /// Sample `k`: from the measurement `y(k)` (`p` values) and the desired states `x_d(k)`, `x_d(k+1)` (`n`
    /// values each), the control `u(k)` (`m` values, after the limit) and the sliding variables `s(k)` (`m`) —
    /// the bits [`crate::simulate`] computes at sample `k` of a run whose measurements are these.
    ///
    /// # Errors
    /// [`Error::Shape`] for a wrong length (naming `y`, `xd_k`, `xd_k1`), [`Error::NonFinite`] for a
    /// non-finite entry, and [`Error::Parameter`] naming `xd_k` when, after the first sample, it is not the
    /// previous sample's `xd_k1`: the loop carries `G x_d(k)` from the sample before, as `simulate` does.
    /// Nothing is changed on error.
    pub fn step(&mut self, y: &[f64], xd_k: &[f64], xd_k1: &[f64], u: &mut [f64], s: &mut [f64]) -> Result<()> {
        let (n, m, p) = self.dims();
        crate::validate::slice_len("y", y, p, "the outputs of the design model")?;
        crate::validate::slice_len("xd_k", xd_k, n, "the order of the design model")?;
        crate::validate::slice_len("xd_k1", xd_k1, n, "the order of the design model")?;
        if u.len() != m || s.len() != m {
            return Err(Error::shape("u", format!("needs room for the m = {m} inputs")));
        }
        let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        if self.st.k > 0 && !same(xd_k, &self.last_xd) {
            return Err(Error::parameter(
                "xd_k",
                "must be the previous sample's xd_k1 (the loop carries G x_d(k) from the sample before)",
            ));
        }
        self.st.x[0] = -0.0;
        self.lp.step_into(
            &mut self.st,
            xd_k,
            xd_k1,
            &self.w,
            y,
            false,
            true,
            &mut self.y_scratch,
            u,
            s,
        );
        self.last_xd.copy_from_slice(xd_k1);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scenario::{Exogenous, Scenario};
    use crate::testutil::rnd;

    /// A random design of `n` states, `m` inputs, `p` outputs.
    fn design(n: usize, m: usize, p: usize, seed: &mut u64) -> Design {
        let a = DMatrix::from_fn(n, n, |_, _| 0.5 * rnd(seed) / n as f64);
        let b = DMatrix::from_fn(n, m, |_, _| rnd(seed));
        let g = DMatrix::from_fn(m, n, |_, _| rnd(seed)) + b.transpose() * 2.0;
        Design {
            a,
            b,
            c: DMatrix::from_fn(p, n, |_, _| rnd(seed)),
            h: DMatrix::from_fn(n, p, |_, _| 0.3 * rnd(seed)),
            g,
            k: (0..m).map(|i| 0.25 + 0.1 * i as f64).collect(),
            phi: (0..m).map(|i| 0.5 + 0.2 * i as f64).collect(),
        }
    }

    #[test]
    fn coefficients_refuse_a_law_the_generated_code_does_not_implement() {
        let d = design(3, 2, 1, &mut 5u64);
        let o = Options {
            law: Law::Reaching {
                qt: vec![0.5, 0.5],
                et: vec![0.1, 0.1],
            },
            ..Options::default()
        };
        let e = Coefficients::new(&d, &o).unwrap_err().to_string();
        assert!(
            e.starts_with("law: the exported controller implements the boundary-layer law"),
            "{e}"
        );
        assert!(Coefficients::new(&d, &Options::default()).is_ok());
    }

    #[test]
    fn runtime_fed_the_measurements_of_a_run_reproduces_its_controls_bit_for_bit() {
        let mut seed = 11u64;
        for &(n, np, m, p, od, id, cd, pred, umax) in &[
            (2, 2, 1, 1, 0, 0, 0, false, None),
            (3, 4, 1, 1, 2, 1, 0, true, Some(0.3)),
            (4, 4, 2, 2, 1, 2, 1, true, Some(0.5)),
            (5, 3, 3, 2, 0, 0, 3, false, Some(0.4)),
            (3, 3, 2, 3, 3, 0, 2, false, None),
        ] {
            let d = design(n, m, p, &mut seed);
            let plant = Plant {
                a: DMatrix::from_fn(np, np, |_, _| 0.4 * rnd(&mut seed)),
                b: DMatrix::from_fn(np, m, |_, _| rnd(&mut seed)),
                c: DMatrix::from_fn(p, np, |_, _| rnd(&mut seed)),
            };
            let options = Options {
                observer_delay: od,
                input_delay: id,
                computation_delay: cd,
                predictor: pred,
                u_max: umax.map(|u| vec![u; m]),
                divergence_bound: 1e300,
                ..Options::default()
            };
            let steps = 80;
            let xd: Vec<f64> = (0..(steps + 1) * n).map(|_| rnd(&mut seed)).collect();
            let xh0: Vec<f64> = (0..n).map(|_| rnd(&mut seed)).collect();
            let sc = Scenario {
                plant,
                options: options.clone(),
                xd: Some(xd.clone()),
                x0: Some((0..np).map(|_| rnd(&mut seed)).collect()),
                xh0: Some(xh0.clone()),
                disturbance: Exogenous::White(0.1),
                noise: Exogenous::White(0.05),
                seed: 3,
                ..Scenario::new(d.clone())
            };
            let tr = crate::simulate(&sc).unwrap();
            assert_eq!(tr.len, steps);
            let mut rt = Runtime::new(&d, &options, &xh0).unwrap();
            let (mut u, mut s) = (vec![0.0; m], vec![0.0; m]);
            for k in 0..steps {
                rt.step(
                    &tr.y[k * p..(k + 1) * p],
                    &xd[k * n..(k + 1) * n],
                    &xd[(k + 1) * n..(k + 2) * n],
                    &mut u,
                    &mut s,
                )
                .unwrap();
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(&u),
                    bits(&tr.u[k * m..(k + 1) * m]),
                    "u at k={k}, case n={n} m={m} p={p}"
                );
                assert_eq!(bits(&s), bits(&tr.s[k * m..(k + 1) * m]), "s at k={k}");
                assert_eq!(bits(rt.estimate()), bits(&tr.xh[k * n..(k + 1) * n]), "xh at k={k}");
            }
            rt.reset();
            assert_eq!(rt.k(), 0);
            assert_eq!(rt.estimate(), &xh0[..]);
        }
    }

    #[test]
    fn a_negative_zero_measurement_reaches_the_observer_as_negative_zero() {
        let mut seed = 2u64;
        let d = design(2, 1, 1, &mut seed);
        let mut rt = Runtime::new(&d, &Options::default(), &[0.0, 0.0]).unwrap();
        let (mut u, mut s) = ([0.0], [0.0]);
        rt.step(&[-0.0], &[0.0, 0.0], &[0.0, 0.0], &mut u, &mut s).unwrap();
        assert_eq!(rt.y_scratch[0].to_bits(), (-0.0f64).to_bits());
        rt.step(&[0.0], &[0.0, 0.0], &[0.0, 0.0], &mut u, &mut s).unwrap();
        assert_eq!(rt.y_scratch[0].to_bits(), 0.0f64.to_bits());
    }

    #[test]
    fn runtime_refuses_bad_samples_by_name_and_keeps_its_state() {
        let mut seed = 4u64;
        let d = design(3, 2, 2, &mut seed);
        let mut rt = Runtime::new(&d, &Options::default(), &[0.0; 3]).unwrap();
        let (mut u, mut s) = ([0.0; 2], [0.0; 2]);
        let e = rt.step(&[0.0], &[0.0; 3], &[0.0; 3], &mut u, &mut s).unwrap_err();
        assert!(e.to_string().starts_with("y:"), "{e}");
        let e = rt
            .step(&[0.0, f64::NAN], &[0.0; 3], &[0.0; 3], &mut u, &mut s)
            .unwrap_err();
        assert!(e.to_string().starts_with("y:"), "{e}");
        rt.step(&[0.0, 0.0], &[0.0; 3], &[1.0; 3], &mut u, &mut s).unwrap();
        let e = rt.step(&[0.0, 0.0], &[0.0; 3], &[1.0; 3], &mut u, &mut s).unwrap_err();
        assert!(e.to_string().starts_with("xd_k:"), "{e}");
        assert_eq!(rt.k(), 1);
        rt.step(&[0.0, 0.0], &[1.0; 3], &[1.0; 3], &mut u, &mut s).unwrap();
        assert_eq!(rt.k(), 2);
    }

    #[test]
    fn coefficients_are_the_loops() {
        let mut seed = 9u64;
        let d = design(4, 2, 3, &mut seed);
        let o = Options {
            observer_delay: 2,
            input_delay: 5,
            predictor: true,
            ..Options::default()
        };
        let c = Coefficients::new(&d, &o).unwrap();
        assert_eq!((c.n, c.m, c.p, c.predict, c.observer_delay), (4, 2, 3, 2, 2));
        let f = &d.a - &d.h * &d.c;
        for i in 0..4 {
            for j in 0..4 {
                assert!((c.f[i * 4 + j] - f[(i, j)]).abs() <= 1e-15);
            }
        }
        let gb = &d.g * &d.b;
        let inv = DMatrix::from_row_slice(2, 2, &c.inv_gb);
        assert!((inv * gb - DMatrix::<f64>::identity(2, 2)).norm() <= 1e-12);
        assert_eq!(c.inv_phi, vec![1.0 / d.phi[0], 1.0 / d.phi[1]]);
        let bad = Design {
            phi: vec![0.5, -1.0],
            ..d
        };
        assert!(Coefficients::new(&bad, &o)
            .unwrap_err()
            .to_string()
            .starts_with("phi[1]:"));
    }
}
