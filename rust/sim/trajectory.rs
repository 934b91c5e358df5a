//! One simulation with every signal recorded, for plots and inspection.

use crate::error::Result;
use crate::sim::noise::{key, Normal, DISTURBANCE_STREAM, NOISE_STREAM};
use crate::sim::scenario::{Exogenous, Prepared, Scenario};

/// Draws an [`Exogenous`] signal sample by sample (its own stream of the scenario's seed), `ch` channels a
/// sample (white noise: channel 0 first, one draw per channel).
struct Draw<'a> {
    signal: &'a Exogenous,
    gen: Normal<f64>,
    ch: usize,
}

impl Draw<'_> {
    #[inline]
    fn values(&mut self, k: usize, out: &mut [f64]) {
        match self.signal {
            Exogenous::None => {}
            Exogenous::Samples(a) => out.copy_from_slice(&a[k * self.ch..(k + 1) * self.ch]),
            Exogenous::White(std) => {
                for o in out.iter_mut() {
                    *o = *std * self.gen.next();
                }
            }
        }
    }
}

/// A recorded simulation; matrices are row-major, one row per sample.
#[derive(Clone, Debug)]
pub struct Trajectory {
    /// Samples recorded: `N`, or `diverged_at` when the run diverged.
    pub len: usize,
    /// Number of inputs `m` (the width of `u` and `s`).
    pub inputs: usize,
    /// Number of outputs `p` (the width of `y`).
    pub outputs: usize,
    /// Plant states `x(k)` (`len x n_p`).
    pub x: Vec<f64>,
    /// Observer states `x̂(k)` (`len x n`).
    pub xh: Vec<f64>,
    /// Controls `u(k)` (`len x m`).
    pub u: Vec<f64>,
    /// Sliding variables `s(k)` (`len x m`).
    pub s: Vec<f64>,
    /// Measurements `y(k)` (`len x p`).
    pub y: Vec<f64>,
    /// The first sample whose step took the plant or observer state beyond the divergence bound (or to a
    /// non-finite value); the recorded samples are those before it.
    pub diverged_at: Option<usize>,
}

/// Simulates the scenario's `N = rows(xd) - 1` samples.
///
/// # Errors
/// Everything [`Scenario::prepare`] refuses. Divergence is not an error: see [`Trajectory::diverged_at`].
pub fn simulate(scenario: &Scenario) -> Result<Trajectory> {
    Ok(scenario.prepare()?.simulate())
}

impl Prepared<'_> {
    /// Runs the prepared scenario, recording every signal.
    pub fn simulate(&self) -> Trajectory {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has FMA, the only feature the function enables.
            return unsafe { self.simulate_fma() };
        }
        self.simulate_any()
    }

    /// [`Prepared::simulate_any`] compiled with FMA instructions: the same operations (a fused multiply-add is
    /// correctly rounded either way), without a call per `mul_add`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "fma")]
    unsafe fn simulate_fma(&self) -> Trajectory {
        self.simulate_any()
    }

    #[inline(always)]
    fn simulate_any(&self) -> Trajectory {
        let (lp, sc, xd) = (&self.lp, self.scenario, self.xd);
        let (n, np, steps) = (lp.n(), lp.plant_order(), self.steps);
        let (m, p) = (lp.inputs(), lp.outputs());
        let mut w = Draw {
            signal: &sc.disturbance,
            gen: Normal::new(&[key(sc.seed, DISTURBANCE_STREAM)]),
            ch: m,
        };
        let mut v = Draw {
            signal: &sc.noise,
            gen: Normal::new(&[key(sc.seed, NOISE_STREAM)]),
            ch: p,
        };
        let (disturbed, noisy) = (sc.disturbance != Exogenous::None, sc.noise != Exogenous::None);
        let mut st = lp.fresh_state(&self.x0, &self.xh0);
        let mut tr = Trajectory {
            len: 0,
            inputs: m,
            outputs: p,
            x: Vec::with_capacity(steps * np),
            xh: Vec::with_capacity(steps * n),
            u: vec![0.0; steps * m],
            s: vec![0.0; steps * m],
            y: vec![0.0; steps * p],
            diverged_at: None,
        };
        let bound = lp.options().divergence_bound;
        if st.x.iter().chain(st.xh.iter()).any(|v| !(v.abs() <= bound)) {
            tr.diverged_at = Some(0);
            tr.u.clear();
            tr.s.clear();
            tr.y.clear();
            return tr;
        }
        let (mut wk, mut vk) = (vec![0.0; m], vec![0.0; p]);
        for k in 0..steps {
            tr.x.extend(st.x.iter().cloned()); // x(k), before the step moves it to x(k+1)
            w.values(k, &mut wk);
            v.values(k, &mut vk);
            let (xd_k, xd_k1) = (&xd[k * n..(k + 1) * n], &xd[(k + 1) * n..(k + 2) * n]);
            let ok = lp.step_into(
                &mut st,
                xd_k,
                xd_k1,
                &wk,
                &vk,
                disturbed,
                noisy,
                &mut tr.y[k * p..(k + 1) * p],
                &mut tr.u[k * m..(k + 1) * m],
                &mut tr.s[k * m..(k + 1) * m],
            );
            if !ok {
                tr.x.truncate(k * np);
                tr.diverged_at = Some(k);
                break;
            }
            tr.xh.extend(st.xh.iter().cloned());
            tr.len += 1;
        }
        tr.u.truncate(tr.len * m);
        tr.s.truncate(tr.len * m);
        tr.y.truncate(tr.len * p);
        tr
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::step::sat;
    use crate::system::{Design, Options, Plant};
    use nalgebra::{DMatrix, DVector};

    use crate::testutil::rnd;

    /// The loop written from the equations with full histories instead of rings (m inputs, p outputs, a solve
    /// with G B per step): the controls, row-major.
    #[allow(clippy::too_many_arguments)]
    fn direct(
        d: &Design,
        p: &Plant,
        o: &Options,
        xd: &[f64],
        w: &[f64],
        v: &[f64],
        x0: &[f64],
        xh0: &[f64],
    ) -> Vec<f64> {
        let n = d.a.nrows();
        let (m, q) = (d.b.ncols(), d.c.nrows());
        let steps = xd.len() / n - 1;
        let f = &d.a - &d.h * &d.c;
        let mut x = DVector::from_column_slice(x0);
        let mut xh = DVector::from_column_slice(xh0);
        let (mut us, mut ys): (Vec<DVector<f64>>, Vec<DVector<f64>>) = (vec![], vec![]);
        let gb = (&d.g * &d.b).lu();
        // u(i), 0 before the start
        let past = |us: &Vec<DVector<f64>>, i: isize| {
            if i >= 0 {
                us[i as usize].clone()
            } else {
                DVector::zeros(m)
            }
        };
        let (od, dc) = (o.observer_delay as isize, o.computation_delay as isize);
        for k in 0..steps {
            let y = &p.c * &x + DVector::from_column_slice(&v[k * q..(k + 1) * q]);
            if k >= 1 {
                let j = k as isize - 1 - od;
                let yo = if j >= 0 {
                    ys[j as usize].clone()
                } else {
                    DVector::zeros(q)
                };
                xh = &f * &xh + &d.b * past(&us, j - dc) + &d.h * yo;
            }
            // the predictor: x̂ propagated over the observer delay with u_c(k-d) … u_c(k-1)
            let mut est = xh.clone();
            if o.predictor {
                for j in (k as isize - od)..(k as isize) {
                    est = &d.a * &est + &d.b * past(&us, j - dc);
                }
            }
            let xdk = DVector::from_column_slice(&xd[k * n..(k + 1) * n]);
            let xdk1 = DVector::from_column_slice(&xd[(k + 1) * n..(k + 2) * n]);
            let s = &d.g * (&xdk - &est);
            let inner = (DMatrix::identity(n, n) - &d.a) * &est + (&xdk1 - &xdk);
            let rhs = &d.g * inner + DVector::from_fn(m, |i, _| d.k[i] * sat(s[i] / d.phi[i]));
            let mut u = gb.solve(&rhs).unwrap();
            if let Some(lim) = &o.u_max {
                for i in 0..m {
                    u[i] = u[i].clamp(-lim[i], lim[i]);
                }
            }
            us.push(u);
            ys.push(y);
            let ua = past(&us, k as isize - o.input_delay as isize - dc);
            x = &p.a * &x + &p.b * (ua + DVector::from_column_slice(&w[k * m..(k + 1) * m]));
        }
        us.iter().flat_map(|u| u.iter().cloned().collect::<Vec<_>>()).collect()
    }

    #[test]
    fn rings_match_the_equations_with_histories() {
        let mut seed = 5u64;
        for &(n, np, m, q, od, id, cd, pred, umax) in &[
            (2, 2, 1, 1, 0, 0, 0, false, None),
            (3, 3, 1, 1, 1, 0, 0, false, None),
            (3, 5, 1, 1, 2, 3, 0, false, None),
            (4, 4, 1, 1, 0, 2, 0, false, Some(0.3)),
            (1, 3, 1, 1, 3, 1, 0, false, None),
            (3, 3, 1, 1, 0, 0, 2, false, None),
            (3, 5, 1, 1, 2, 1, 3, false, Some(0.3)),
            (3, 3, 1, 1, 2, 0, 0, true, None),
            (2, 4, 1, 1, 3, 2, 1, true, Some(0.3)),
            (4, 4, 1, 1, 1, 0, 4, true, None),
            (4, 4, 2, 2, 1, 1, 0, false, None),
            (3, 4, 2, 3, 2, 0, 0, false, Some(0.4)),
            (5, 5, 3, 2, 0, 2, 0, false, None),
            (4, 4, 2, 2, 2, 1, 1, true, Some(0.5)),
            (3, 5, 2, 1, 0, 1, 2, false, None),
        ] {
            let a = DMatrix::from_fn(n, n, |_, _| 0.5 * rnd(&mut seed) / n as f64);
            let b = DMatrix::from_fn(n, m, |_, _| rnd(&mut seed));
            let g = DMatrix::from_fn(m, n, |_, _| rnd(&mut seed)) + b.transpose() * 2.0;
            let d = Design {
                a: a.clone(),
                b,
                c: DMatrix::from_fn(q, n, |_, _| rnd(&mut seed)),
                h: DMatrix::from_fn(n, q, |_, _| 0.3 * rnd(&mut seed)),
                g,
                k: (0..m).map(|i| 0.25 + 0.1 * i as f64).collect(),
                phi: (0..m).map(|i| 0.5 + 0.2 * i as f64).collect(),
            };
            let p = Plant {
                a: DMatrix::from_fn(np, np, |_, _| 0.4 * rnd(&mut seed)),
                b: DMatrix::from_fn(np, m, |_, _| rnd(&mut seed)),
                c: DMatrix::from_fn(q, np, |_, _| rnd(&mut seed)),
            };
            let o = Options {
                observer_delay: od,
                input_delay: id,
                computation_delay: cd,
                predictor: pred,
                u_max: umax.map(|u| vec![u; m]),
                divergence_bound: 1e300,
                ..Options::default()
            };
            let steps = 60;
            let xd: Vec<f64> = (0..(steps + 1) * n).map(|_| rnd(&mut seed)).collect();
            let w: Vec<f64> = (0..steps * m).map(|_| 0.1 * rnd(&mut seed)).collect();
            let v: Vec<f64> = (0..steps * q).map(|_| 0.1 * rnd(&mut seed)).collect();
            let x0: Vec<f64> = (0..np).map(|_| rnd(&mut seed)).collect();
            let xh0: Vec<f64> = (0..n).map(|_| rnd(&mut seed)).collect();
            let sc = Scenario {
                options: o.clone(),
                xd: Some(xd.clone()),
                x0: Some(x0.clone()),
                xh0: Some(xh0.clone()),
                disturbance: Exogenous::Samples(w.clone()),
                noise: Exogenous::Samples(v.clone()),
                plant: p.clone(),
                ..Scenario::new(d.clone())
            };
            let tr = simulate(&sc).unwrap();
            assert_eq!(tr.diverged_at, None, "n={n} np={np}");
            assert_eq!((tr.u.len(), tr.y.len(), tr.s.len()), (steps * m, steps * q, steps * m));
            let want = direct(&d, &p, &o, &xd, &w, &v, &x0, &xh0);
            let err = tr.u.iter().zip(&want).fold(0.0f64, |e, (a, b)| e.max((a - b).abs()));
            let scale = want.iter().fold(1.0f64, |e, b| e.max(b.abs()));
            assert!(
                err <= 1e-12 * scale,
                "n={n} np={np} m={m} p={q} d={od} din={id} dc={cd} pred={pred}: {err:e}"
            );
        }
    }

    #[test]
    fn divergence_is_flagged_with_the_step() {
        // An unstable plant with no feedback worth the name: the state runs away.
        let one = DVector::from_element(1, 1.0);
        let d = Design::siso(
            DMatrix::from_element(1, 1, 1.0),
            &one,
            &one,
            &DVector::from_element(1, 0.0),
            &one,
            0.0,
            1.0,
        );
        let p = Plant::siso(DMatrix::from_element(1, 1, 3.0), &one, &one);
        let sc = Scenario {
            plant: p,
            options: Options {
                divergence_bound: 1e3,
                ..Options::default()
            },
            xd: Some(vec![0.0; 101]),
            x0: Some(vec![1.0]),
            ..Scenario::new(d)
        };
        let tr = simulate(&sc).unwrap();
        // x(k) = 3^k exceeds 1e3 at k = 7, produced by the step of sample 6.
        assert_eq!(tr.diverged_at, Some(6));
        assert_eq!(tr.len, 6);
        assert!(tr.x.iter().all(|v| v.abs() <= 1e3));
    }

    #[test]
    fn bad_signals_are_named() {
        let one = DVector::from_element(1, 1.0);
        let d = Design::siso(
            DMatrix::from_element(1, 1, 0.5),
            &one,
            &one,
            &DVector::from_element(1, 0.1),
            &one,
            0.1,
            1.0,
        );
        let p = Plant {
            a: d.a.clone(),
            b: d.b.clone(),
            c: d.c.clone(),
        };
        let base = Scenario {
            plant: p.clone(),
            xd: Some(vec![0.0; 11]),
            ..Scenario::new(d.clone())
        };
        let short = Scenario {
            disturbance: Exogenous::Samples(vec![0.0; 3]),
            ..base.clone()
        };
        let e = simulate(&short).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("disturbance: must have one value per sample (10)"),
            "{e}"
        );
        let negative = Scenario {
            noise: Exogenous::White(-1.0),
            ..base.clone()
        };
        let e = simulate(&negative).unwrap_err();
        assert!(e.to_string().starts_with("noise:"), "{e}");
        let e = simulate(&Scenario {
            xd: Some(vec![0.0]),
            ..base.clone()
        })
        .unwrap_err();
        assert!(e.to_string().starts_with("xd:"), "{e}");
        let e = simulate(&Scenario { xd: None, ..base }).unwrap_err();
        assert!(e.to_string().starts_with("xd:"), "{e}");
        let bad = Design {
            phi: vec![0.0],
            ..d.clone()
        };
        assert!(crate::Loop::new(&bad, &p, Options::default())
            .unwrap_err()
            .to_string()
            .starts_with("phi:"));
    }
}
