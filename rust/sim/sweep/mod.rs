//! Parameter-grid sweeps: millions of simulations of one controller with parameters varied over a grid.
//!
//! A grid is a list of *groups*; each group holds one or more *axes* (parameter name and values) of one length
//! that vary together (zipped), and the groups combine as a Cartesian product, the last group fastest (C order).
//! Point `p` of a grid of group lengths `L_0, …, L_{g-1}` takes value `i_j` of every axis of group `j`, where
//! `p = ((i_0 L_1 + i_1) L_2 + i_2) …`. A parameter on no axis keeps its base value.
//!
//! [`Plan::run`] simulates any range of points, in parallel over [`SUB_CHUNK`]-point pieces on the current rayon
//! pool, and writes only the metrics: memory is the result arrays plus a few kilobytes per thread. Every point is
//! computed on its own from its index, so the results do not depend on the thread count, on how the range is
//! split or on which machine runs which range. Within a piece, points with the same delays go through the
//! batched kernel ([`crate::sim::kernel`]) together, [`LANES`] at a time.

//!
//! The module is in three parts: `grid` (axes, zipped groups, a point's parameters), `plan` (the base scenario
//! validated once, surfaces and plants prepared: [`Plan::new`]) and `run` (any range of points, in parallel).

mod grid;
mod plan;
mod run;

pub use grid::Values;
pub use plan::Plan;

use crate::sim::kernel::LANES;

/// Points per parallel task.
pub const SUB_CHUNK: usize = 8 * LANES;

/// `diverged_at` of a point whose surface is unusable (no simulation ran; its metrics are NaN).
pub const FAILED: i64 = -2;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::kernel::Isa;
    use crate::sim::metrics::MetricSet;
    use crate::sim::metrics::{trajectory_metrics, Metric};
    use crate::sim::scenario::{Exogenous, Scenario};
    use crate::sim::trajectory::simulate;
    use crate::system::Options;
    use crate::system::{Design, Plant};
    use crate::testutil::rnd;
    use nalgebra::{DMatrix, DVector};

    fn all() -> MetricSet {
        MetricSet::new(&Metric::ALL).unwrap()
    }

    fn surfaces(gs: &[DVector<f64>]) -> Values {
        Values::G {
            m: 1,
            n: gs[0].len(),
            rows: gs.iter().flat_map(|g| g.iter().cloned()).collect(),
        }
    }

    fn surfaces_mimo(gs: &[DMatrix<f64>]) -> Values {
        Values::G {
            m: gs[0].nrows(),
            n: gs[0].ncols(),
            rows: gs.iter().flat_map(crate::sim::step::row_major).collect(),
        }
    }

    fn random_base(seed: &mut u64, n: usize, np: usize, steps: usize) -> Scenario {
        let a = DMatrix::from_fn(n, n, |_, _| 0.6 * rnd(seed) / n as f64);
        let b = DVector::from_fn(n, |_, _| rnd(seed));
        let c = DVector::from_fn(n, |_, _| rnd(seed));
        let g = DVector::from_fn(n, |_, _| rnd(seed));
        let g = if g.dot(&b) < 0.0 { -g } else { g };
        let h = DVector::from_fn(n, |_, _| 0.2 * rnd(seed));
        let pa = DMatrix::from_fn(np, np, |_, _| 0.6 * rnd(seed) / np as f64);
        let pb = DVector::from_fn(np, |_, _| rnd(seed));
        let pc = DVector::from_fn(np, |_, _| rnd(seed));
        let xd: Vec<f64> = (0..=steps)
            .flat_map(|k| {
                let ramp = (k as f64 / 10.0).min(1.0);
                (0..n).map(move |i| ramp * (1.0 + 0.1 * i as f64)).collect::<Vec<_>>()
            })
            .collect();
        Scenario {
            design: Design::siso(a, &b, &c, &h, &g, 0.25, 0.5),
            plant: Plant::siso(pa, &pb, &pc),
            ts: 0.02,
            xd: Some(xd),
            x0: Some((0..np).map(|_| 0.1 * rnd(seed)).collect()),
            xh0: Some(vec![0.0; n]),
            options: Options {
                observer_delay: 1,
                ..Options::default()
            },
            disturbance: Exogenous::None,
            noise: Exogenous::None,
            seed: 7,
        }
    }

    /// Point `p` of the plan run through `simulate` and `trajectory_metrics`.
    fn reference_point(plan: &Plan, base: &Scenario, p: usize) -> (Vec<f64>, i64) {
        let Some((sc, phi)) = point_scenario(plan, base, p) else {
            return (vec![f64::NAN; plan.metrics.len()], FAILED);
        };
        let (m, steps) = (plan.m, plan.reference.steps());
        let tr = simulate(&sc).unwrap();
        assert_eq!(tr.u.len(), m * tr.diverged_at.unwrap_or(steps));
        let m = trajectory_metrics(
            &plan.metrics,
            &plan.reference,
            &tr.y,
            &tr.u,
            &tr.s,
            &phi,
            tr.diverged_at.is_some(),
        )
        .unwrap();
        (m, tr.diverged_at.map_or(-1, |k| k as i64))
    }

    /// The scenario of point `p` of the plan and its `φ`, or `None` if its surface failed.
    fn point_scenario(plan: &Plan, base: &Scenario, p: usize) -> Option<(Scenario, Vec<f64>)> {
        let pt = plan.point(p);
        if plan.surfaces.failed(pt.g) {
            return None;
        }
        let pl = &plan.plants[pt.plant];
        let (n, m, q) = (plan.n, plan.m, plan.p);
        let np = plan.np;
        let (mut k, mut phi) = (vec![0.0; m], vec![0.0; m]);
        plan.k_of(&pt, &mut k);
        plan.phi_of(&pt, &mut phi);
        let signal = |a: &Option<Vec<f64>>, white: bool, level: f64| match a {
            Some(a) => Exogenous::Samples(a.iter().map(|v| level * v).collect()),
            None if white => Exogenous::White(level),
            None => Exogenous::None,
        };
        let sc = Scenario {
            design: Design {
                g: DMatrix::from_row_slice(m, n, plan.surfaces.g(pt.g)),
                k,
                phi: phi.clone(),
                ..base.design.clone()
            },
            plant: Plant {
                a: DMatrix::from_row_slice(np, np, &pl.a),
                b: DMatrix::from_row_slice(np, m, &pl.b.iter().map(|b| pt.gain * b).collect::<Vec<_>>()),
                c: DMatrix::from_row_slice(q, np, &pl.c),
            },
            options: Options {
                observer_delay: pt.od,
                input_delay: pt.id,
                computation_delay: pt.cd,
                law: plan.laws[pt.law].clone(),
                ..base.options.clone()
            },
            disturbance: signal(&plan.w, plan.w_white, pt.w),
            noise: signal(&plan.v, plan.v_white, pt.v),
            seed: pt.seed,
            ..base.clone()
        };
        Some((sc, phi))
    }

    fn run_all(plan: &Plan, isa: Isa) -> (Vec<f64>, Vec<i64>) {
        let mut out = vec![0.0; plan.len() * plan.metrics.len()];
        let mut div = vec![0; plan.len()];
        plan.run(0, &mut out, &mut div, isa).unwrap();
        (out, div)
    }

    fn assert_bits(a: &[f64], b: &[f64], what: &str) {
        assert_eq!(a.len(), b.len());
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!(
                x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()),
                "{what}[{i}]: {x:e} vs {y:e}"
            );
        }
    }

    fn check_against_simulate(plan: &Plan, base: &Scenario) -> usize {
        let m = plan.metrics.len();
        let (out, div) = run_all(plan, Isa::Auto);
        // Every vector path this CPU has, against the one-lane baseline.
        for isa in [Isa::Avx2, Isa::Baseline] {
            let (out_b, div_b) = run_all(plan, isa);
            assert_bits(&out, &out_b, &format!("auto vs {isa:?}"));
            assert_eq!(div, div_b);
        }
        let mut settled = 0;
        for p in 0..plan.len() {
            let (want, want_div) = reference_point(plan, base, p);
            assert_eq!(div[p], want_div, "diverged_at of point {p}");
            assert_bits(&out[p * m..(p + 1) * m], &want, &format!("point {p}"));
            settled += usize::from(want_div == -1);
        }
        settled
    }

    #[test]
    fn every_point_equals_simulate_bit_for_bit() {
        let mut seed = 11u64;
        // Fixed orders (2, 4) and run-time ones, plant order equal to or different from the model's.
        for &(n, np) in &[(2, 2), (4, 4), (3, 3), (2, 4), (5, 3), (1, 1)] {
            let base = random_base(&mut seed, n, np, 60);
            let g0 = DVector::from_iterator(n, base.design.g.row(0).iter().cloned());
            let gs: Vec<DVector<f64>> = (0..37)
                .map(|i| &g0 * (1.0 + 0.3 * rnd(&mut seed)) + DVector::from_fn(n, |_, _| 0.02 * i as f64))
                .collect();
            let plants: Vec<Plant> = (0..2)
                .map(|_| Plant {
                    a: DMatrix::from_fn(np, np, |_, _| 0.6 * rnd(&mut seed) / np as f64),
                    ..base.plant.clone()
                })
                .collect();
            let groups = vec![
                vec![surfaces(&gs)],
                vec![Values::ObserverDelay(vec![0, 2, 1]), Values::K(vec![0.0, 0.25, 0.5])],
                vec![Values::Plant(plants)],
                vec![Values::InputGain(vec![1.0, 1.3])],
                vec![Values::InputDelay(vec![0, 1])],
            ];
            let plan = Plan::new(&base, groups, all()).unwrap();
            assert_eq!(plan.shape(), &[37, 3, 2, 2, 2]);
            let settled = check_against_simulate(&plan, &base);
            assert!(
                settled > 0,
                "n={n}: every point diverged; the test would not check the metrics"
            );
        }
    }

    #[test]
    fn computation_delays_and_the_predictor_equal_simulate_bit_for_bit() {
        let mut seed = 23u64;
        for &(n, np, predictor) in &[(4, 4, false), (4, 4, true), (2, 4, true), (3, 5, true)] {
            let mut base = random_base(&mut seed, n, np, 70);
            base.options.predictor = predictor;
            base.options.u_max = Some(vec![2.0]);
            let g0 = DVector::from_iterator(n, base.design.g.row(0).iter().cloned());
            let gs: Vec<DVector<f64>> = (0..5).map(|_| &g0 * (1.0 + 0.3 * rnd(&mut seed))).collect();
            let groups = vec![
                vec![surfaces(&gs)],
                vec![Values::ComputationDelay(vec![0, 3, 1])],
                vec![Values::ObserverDelay(vec![0, 2, 4])],
                vec![Values::InputDelay(vec![0, 1])],
            ];
            let plan = Plan::new(&base, groups, all()).unwrap();
            assert_eq!(plan.shape(), &[5, 3, 3, 2]);
            let settled = check_against_simulate(&plan, &base);
            assert!(settled > 0, "n={n} predictor={predictor}: every point diverged");
        }
    }

    #[test]
    fn the_running_predictor_equals_simulate_bit_for_bit() {
        let mut seed = 29u64;
        for &(n, np) in &[(4, 4), (3, 5)] {
            let mut base = random_base(&mut seed, n, np, 150);
            base.options.predictor = true;
            base.options.u_max = Some(vec![2.0]);
            let g0 = DVector::from_iterator(n, base.design.g.row(0).iter().cloned());
            let gs: Vec<DVector<f64>> = (0..3).map(|_| &g0 * (1.0 + 0.3 * rnd(&mut seed))).collect();
            let groups = vec![
                vec![surfaces(&gs)],
                vec![Values::ObserverDelay(vec![4, 5, 17, 40])],
                vec![Values::InputDelay(vec![0, 2])],
            ];
            let plan = Plan::new(&base, groups, all()).unwrap();
            let settled = check_against_simulate(&plan, &base);
            assert!(settled > 0, "n={n}: every point diverged");
        }
    }

    /// A random base with `m` inputs and `q` outputs: a hand-made surface `G = Bᵀ + 0.3 R`, a small observer gain.
    fn random_mimo_base(seed: &mut u64, n: usize, np: usize, m: usize, q: usize, steps: usize) -> Scenario {
        let a = DMatrix::from_fn(n, n, |_, _| 0.6 * rnd(seed) / n as f64);
        let b = DMatrix::from_fn(n, m, |_, _| rnd(seed));
        let g = b.transpose() + DMatrix::from_fn(m, n, |_, _| 0.3 * rnd(seed));
        let xd: Vec<f64> = (0..=steps)
            .flat_map(|k| {
                let ramp = (k as f64 / 10.0).min(1.0);
                (0..n).map(move |i| ramp * (1.0 + 0.1 * i as f64)).collect::<Vec<_>>()
            })
            .collect();
        let design = Design {
            c: DMatrix::from_fn(q, n, |_, _| rnd(seed)),
            h: DMatrix::from_fn(n, q, |_, _| 0.2 * rnd(seed)),
            a,
            b,
            g,
            k: (0..m).map(|i| 0.2 + 0.05 * i as f64).collect(),
            phi: (0..m).map(|i| 0.5 + 0.25 * i as f64).collect(),
        };
        let plant = Plant {
            a: DMatrix::from_fn(np, np, |_, _| 0.6 * rnd(seed) / np as f64),
            b: DMatrix::from_fn(np, m, |_, _| rnd(seed)),
            c: DMatrix::from_fn(q, np, |_, _| rnd(seed)),
        };
        Scenario {
            plant,
            ts: 0.02,
            xd: Some(xd),
            x0: Some((0..np).map(|_| 0.1 * rnd(seed)).collect()),
            xh0: Some(vec![0.0; n]),
            options: Options {
                observer_delay: 1,
                ..Options::default()
            },
            seed: 3,
            ..Scenario::new(design)
        }
    }

    #[test]
    fn several_inputs_and_outputs_equal_simulate_bit_for_bit() {
        let mut seed = 23u64;
        // The specialised (4, 4, 2, 1), (4, 4, 2, 2) and run-time orders.
        for &(n, np, m, q) in &[(4, 4, 2, 2), (4, 4, 2, 1), (3, 3, 2, 2), (5, 4, 3, 2), (4, 4, 1, 2)] {
            let mut base = random_mimo_base(&mut seed, n, np, m, q, 70);
            base.options.predictor = m == 2;
            base.disturbance = Exogenous::Samples((0..70 * m).map(|i| 0.2 * (i as f64 * 0.37).sin()).collect());
            base.options.u_max = Some((0..m).map(|i| 2.0 + i as f64).collect());
            let gs: Vec<DMatrix<f64>> = (0..13)
                .map(|i| &base.design.g * (1.0 + 0.2 * rnd(&mut seed)) + DMatrix::from_element(m, n, 0.01 * i as f64))
                .collect();
            let krows: Vec<f64> = (0..3 * m).map(|i| 0.1 * (i % 4) as f64).collect();
            let plants: Vec<Plant> = (0..2)
                .map(|_| Plant {
                    a: DMatrix::from_fn(np, np, |_, _| 0.6 * rnd(&mut seed) / np as f64),
                    ..base.plant.clone()
                })
                .collect();
            let groups = vec![
                vec![surfaces_mimo(&gs)],
                vec![
                    Values::ObserverDelay(vec![0, 2, 1]),
                    Values::KPerInput { m, rows: krows },
                ],
                vec![Values::Phi(vec![0.3, 1.0])],
                vec![Values::Plant(plants)],
                vec![Values::InputDelay(vec![0, 1])],
                vec![Values::Noise(vec![0.0, 0.05])],
                vec![Values::ComputationDelay(vec![0, 2])],
            ];
            let plan = Plan::new(&base, groups, all()).unwrap();
            assert_eq!(plan.shape(), &[13, 3, 2, 2, 2, 2, 2]);
            let settled = check_against_simulate(&plan, &base);
            assert!(settled > 0, "n={n} m={m} p={q}: every point diverged");
        }
    }

    #[test]
    fn every_law_equals_simulate_bit_for_bit_on_every_vector_path() {
        let mut seed = 41u64;
        // Fixed orders (4, 4, 1, 1), (4, 4, 2, 2) and run-time ones.
        for &(n, np, m, q) in &[(4, 4, 1, 1), (4, 4, 2, 2), (3, 3, 3, 1), (5, 4, 2, 3)] {
            let laws = [
                crate::Law::Reaching {
                    qt: vec![0.3; m],
                    et: (0..m).map(|i| 0.01 + 0.01 * i as f64).collect(),
                },
                crate::Law::DisturbanceEstimate,
                crate::Law::Bartoszewicz {
                    lower: (0..m).map(|i| -0.01 - 0.01 * i as f64).collect(),
                    upper: vec![0.02; m],
                    steps: 9,
                },
                crate::Law::Implicit,
                crate::Law::SuperTwisting {
                    k1t: (0..m).map(|i| 0.2 + 0.1 * i as f64).collect(),
                    k2t2: vec![0.01; m],
                },
            ];
            for law in laws {
                let mut base = random_mimo_base(&mut seed, n, np, m, q, 70);
                base.disturbance = Exogenous::Samples((0..70 * m).map(|i| 0.2 * (i as f64 * 0.37).sin()).collect());
                base.options.u_max = Some((0..m).map(|i| 2.0 + i as f64).collect());
                let uses_k = law.uses("K");
                base.options.law = law;
                let gs: Vec<DMatrix<f64>> = (0..11)
                    .map(|i| {
                        &base.design.g * (1.0 + 0.2 * rnd(&mut seed)) + DMatrix::from_element(m, n, 0.01 * i as f64)
                    })
                    .collect();
                let plants: Vec<Plant> = (0..2)
                    .map(|_| Plant {
                        a: DMatrix::from_fn(np, np, |_, _| 0.6 * rnd(&mut seed) / np as f64),
                        ..base.plant.clone()
                    })
                    .collect();
                let mut groups = vec![
                    vec![surfaces_mimo(&gs)],
                    vec![Values::ObserverDelay(vec![0, 2, 1])],
                    vec![Values::Plant(plants)],
                    vec![Values::ComputationDelay(vec![0, 1])],
                    vec![Values::Noise(vec![0.0, 0.05])],
                ];
                if uses_k {
                    groups.push(vec![Values::K(vec![0.05, 0.3])]);
                }
                let plan = Plan::new(&base, groups, all()).unwrap();
                let settled = check_against_simulate(&plan, &base);
                assert!(
                    settled > 0,
                    "n={n} m={m} p={q} {}: every point diverged",
                    base.options.law.name()
                );
            }
        }
    }

    #[test]
    fn a_law_axis_equals_simulate_bit_for_bit_point_by_point() {
        let mut seed = 43u64;
        for &(n, np, m, q) in &[(4, 4, 1, 1), (4, 4, 2, 2), (3, 3, 3, 2)] {
            let mut base = random_mimo_base(&mut seed, n, np, m, q, 60);
            base.disturbance = Exogenous::Samples((0..60 * m).map(|i| 0.2 * (i as f64 * 0.37).sin()).collect());
            base.options.u_max = Some((0..m).map(|i| 2.0 + i as f64).collect());
            let laws = vec![
                crate::Law::BoundaryLayer,
                crate::Law::Reaching {
                    qt: vec![0.3; m],
                    et: vec![0.02; m],
                },
                crate::Law::DisturbanceEstimate,
                crate::Law::Bartoszewicz {
                    lower: vec![-0.01; m],
                    upper: vec![0.03; m],
                    steps: 5,
                },
                crate::Law::Implicit,
                crate::Law::Reaching {
                    qt: vec![0.6; m],
                    et: vec![0.05; m],
                },
                // a grid over the super-twisting law's gains
                crate::Law::SuperTwisting {
                    k1t: vec![0.3; m],
                    k2t2: vec![0.02; m],
                },
                crate::Law::SuperTwisting {
                    k1t: vec![0.8; m],
                    k2t2: vec![0.005; m],
                },
            ];
            let gs: Vec<DMatrix<f64>> = (0..7)
                .map(|i| &base.design.g * (1.0 + 0.2 * rnd(&mut seed)) + DMatrix::from_element(m, n, 0.01 * i as f64))
                .collect();
            // the law axis between others, so that the points of one law are not contiguous
            let groups = vec![
                vec![Values::ObserverDelay(vec![0, 1])],
                vec![Values::Law(laws)],
                vec![surfaces_mimo(&gs)],
                vec![Values::K(vec![0.05, 0.3])],
            ];
            let plan = Plan::new(&base, groups, all()).unwrap();
            assert_eq!(plan.shape(), &[2, 8, 7, 2]);
            let settled = check_against_simulate(&plan, &base);
            assert!(settled > 0, "n={n} m={m} p={q}: every point diverged");
            // the laws differ: the first metric of a point under each law
            let (out, _) = run_all(&plan, Isa::Auto);
            let per_law: Vec<u64> = (0..8).map(|l| out[l * 14 * plan.metrics.len()].to_bits()).collect();
            let mut distinct = per_law.clone();
            distinct.sort_unstable();
            distinct.dedup();
            assert_eq!(distinct.len(), 8, "{per_law:?}");
        }
    }

    #[test]
    fn a_law_axis_is_checked_by_value_and_against_the_gain_axes() {
        let mut seed = 47u64;
        let base = random_mimo_base(&mut seed, 3, 3, 2, 1, 20);
        let bad = vec![vec![Values::Law(vec![
            crate::Law::DisturbanceEstimate,
            crate::Law::Reaching {
                qt: vec![0.3, 1.5],
                et: vec![0.02; 2],
            },
        ])]];
        let e = Plan::new(&base, bad, all()).unwrap_err().to_string();
        assert!(e.contains("grid[\"law\"][1]") && e.contains("q[1]"), "{e}");
        let groups = vec![
            vec![Values::Law(vec![crate::Law::DisturbanceEstimate, crate::Law::Implicit])],
            vec![Values::Phi(vec![0.5, 1.0])],
        ];
        let e = Plan::new(&base, groups, all()).unwrap_err().to_string();
        assert!(
            e.starts_with(
                "grid[\"phi\"]: is a parameter of the boundary-layer law, and no law of grid[\"law\"] uses it"
            ),
            "{e}"
        );
        let groups = vec![
            vec![Values::Law(vec![crate::Law::DisturbanceEstimate, crate::Law::Implicit])],
            vec![Values::K(vec![0.1, 0.2])],
        ];
        assert!(Plan::new(&base, groups, all()).is_ok());
    }

    #[test]
    fn metrics_of_single_channels_equal_simulate_bit_for_bit_on_every_vector_path() {
        use crate::sim::metrics::Column;
        let mut seed = 31u64;
        for &(n, np, m, q) in &[(4, 4, 2, 2), (3, 3, 1, 3), (5, 4, 3, 2), (4, 4, 3, 3)] {
            let base = random_mimo_base(&mut seed, n, np, m, q, 60);
            // Every metric over every channel and of each channel, interleaved.
            let cols: Vec<Column> = Metric::ALL
                .iter()
                .flat_map(|&metric| {
                    let count = if metric.of_outputs() { q } else { m };
                    std::iter::once(Column { metric, channel: None }).chain((0..count).map(move |c| Column {
                        metric,
                        channel: Some(c),
                    }))
                })
                .collect();
            let gs: Vec<DMatrix<f64>> = (0..11).map(|_| &base.design.g * (1.0 + 0.2 * rnd(&mut seed))).collect();
            let groups = vec![
                vec![surfaces_mimo(&gs)],
                vec![Values::ObserverDelay(vec![0, 2])],
                vec![Values::InputGain(vec![1.0, 40.0])],
            ];
            let plan = Plan::new(&base, groups, MetricSet::of_columns(&cols).unwrap()).unwrap();
            let settled = check_against_simulate(&plan, &base);
            assert!(settled > 0, "n={n} m={m} p={q}: every point diverged");
        }
        // A channel the model does not have is refused by name.
        let base = random_mimo_base(&mut seed, 4, 4, 2, 2, 20);
        let e = Plan::new(&base, vec![], MetricSet::from_names(&["effort[2]"]).unwrap()).unwrap_err();
        assert!(e.to_string().contains("\"effort[2]\": there is no input 2"), "{e}");
    }

    #[test]
    fn reaching_metrics_equal_those_of_the_recorded_run_bit_for_bit_on_every_vector_path() {
        use crate::sim::metrics::Column;
        use crate::sim::reaching::{reaching_metrics, ReachingOptions};
        let mut seed = 53u64;
        let mut diverged_and_not = 0;
        for &(n, np, m, q) in &[(4, 4, 1, 1), (4, 4, 2, 2), (3, 3, 3, 2), (5, 4, 2, 3), (3, 3, 1, 3)] {
            let laws = [
                crate::Law::BoundaryLayer,
                crate::Law::Reaching {
                    qt: vec![0.3; m],
                    et: vec![0.02; m],
                },
                crate::Law::Implicit,
            ];
            let stated = ReachingOptions {
                width: Some((0..m).map(|i| 0.05 + 0.1 * i as f64).collect()),
                tail: Some(0.3),
                cutoff: Some(3.0),
            };
            for (law, options) in laws
                .into_iter()
                .zip([ReachingOptions::default(), stated.clone(), stated])
            {
                let mut base = random_mimo_base(&mut seed, n, np, m, q, 90);
                base.disturbance = Exogenous::Samples((0..90 * m).map(|i| 0.2 * (i as f64 * 0.37).sin()).collect());
                base.options.law = law;
                // Each reaching metric over every input and of each input, between two others.
                let cols: Vec<Column> = std::iter::once(Column {
                    metric: Metric::Ise,
                    channel: None,
                })
                .chain(Metric::REACHING.iter().flat_map(|&metric| {
                    std::iter::once(Column { metric, channel: None }).chain((0..m).map(move |c| Column {
                        metric,
                        channel: Some(c),
                    }))
                }))
                .chain(std::iter::once(Column {
                    metric: Metric::Chattering,
                    channel: None,
                }))
                .collect();
                let set = MetricSet::of_columns(&cols).unwrap().with_reaching(options.clone());
                let gs: Vec<DMatrix<f64>> = (0..9).map(|_| &base.design.g * (1.0 + 0.2 * rnd(&mut seed))).collect();
                let mut groups = vec![
                    vec![surfaces_mimo(&gs)],
                    vec![Values::ObserverDelay(vec![0, 1])],
                    vec![Values::InputDelay(vec![0, 2])],
                    // 40 B: some points diverge inside a block, beside lanes that do not
                    vec![Values::InputGain(vec![1.0, 40.0])],
                ];
                if base.options.law.uses("phi") {
                    // the default widths are each point's φ
                    groups.push(vec![Values::Phi(vec![0.3, 1.0])]);
                }
                let plan = Plan::new(&base, groups, set).unwrap();
                let settled = check_against_simulate(&plan, &base);
                let (out, div) = run_all(&plan, Isa::Auto);
                let k = plan.metrics.len();
                diverged_and_not += usize::from(settled > 0 && div.iter().any(|&d| d > 0));
                for p in 0..plan.len() {
                    let (sc, phi) = point_scenario(&plan, &base, p).unwrap();
                    let tr = simulate(&sc).unwrap();
                    let row = &out[p * k..(p + 1) * k];
                    if tr.diverged_at.is_some() {
                        assert!(row[1..k - 1].iter().all(|v| *v == f64::INFINITY), "point {p}: {row:?}");
                        continue;
                    }
                    // reaching_metrics of the recorded run, with the point's φ as the default widths
                    let params = options.params(&phi, sc.ts, plan.reference.steps()).unwrap();
                    let want = reaching_metrics(&params, &tr.s, &tr.u, false).unwrap();
                    for j in 0..3 {
                        let per = &want[j * m..(j + 1) * m];
                        let total = if j == 2 {
                            per[1..].iter().fold(per[0], |a, b| a + b)
                        } else {
                            per[1..].iter().fold(per[0], |a, &b| a.max(b))
                        };
                        let at = 1 + j * (m + 1);
                        assert_eq!(row[at].to_bits(), total.to_bits(), "point {p} metric {j}");
                        for c in 0..m {
                            assert_eq!(row[at + 1 + c].to_bits(), per[c].to_bits(), "point {p} metric {j}[{c}]");
                        }
                    }
                }
            }
        }
        assert!(
            diverged_and_not > 5,
            "{diverged_and_not} plans had diverged and settled points"
        );
    }

    #[test]
    fn reaching_parameters_are_checked_once_and_must_be_used() {
        use crate::sim::reaching::ReachingOptions;
        let mut seed = 59u64;
        let base = random_mimo_base(&mut seed, 4, 4, 2, 2, 20);
        let plan = |names: &[&str], o: ReachingOptions| {
            Plan::new(&base, vec![], MetricSet::from_names(names).unwrap().with_reaching(o))
                .map(|_| ())
                .unwrap_err()
                .to_string()
        };
        let o =
            |width: Option<Vec<f64>>, tail: Option<f64>, cutoff: Option<f64>| ReachingOptions { width, tail, cutoff };
        let e = plan(&["settled_step"], o(Some(vec![1.0]), None, None));
        assert_eq!(e, "width: needs 2 entries (one per input), got 1");
        let e = plan(&["settled_step[1]"], o(Some(vec![1.0, 0.0]), None, None));
        assert!(e.starts_with("width: entry 1 must be finite and > 0"), "{e}");
        let e = plan(&["tail_band"], o(None, Some(1.5), None));
        assert!(e.starts_with("tail: the fraction of the run"), "{e}");
        // the corner must lie below the Nyquist frequency 1/(2 Ts) = 25 Hz
        let e = plan(&["hf_energy"], o(None, None, Some(25.0)));
        assert!(
            e.starts_with("cutoff: the high-pass corner must lie in (0, 1/(2 Ts))"),
            "{e}"
        );
        // a parameter of a metric not asked for
        let e = plan(&["ise", "hf_energy"], o(None, Some(0.3), None));
        assert_eq!(e, "tail: is the parameter of tail_band, which is not among the metrics");
        let e = plan(&["tail_band"], o(Some(vec![1.0, 1.0]), None, None));
        assert_eq!(
            e,
            "width: is the parameter of settled_step, which is not among the metrics"
        );
        let e = plan(&["ise"], o(None, None, Some(1.0)));
        assert_eq!(
            e,
            "cutoff: is the parameter of hf_energy, which is not among the metrics"
        );
        // a channel out of range
        let e = plan(&["tail_band[2]"], ReachingOptions::default());
        assert_eq!(
            e,
            "metrics: \"tail_band[2]\": there is no input 2; the inputs are 0 .. 1 (2 of them)"
        );
        // without a reaching metric the plan holds no parameters
        let p = Plan::new(&base, vec![], all()).unwrap();
        assert!(p.reaching.is_none());
    }

    #[test]
    fn several_inputs_bad_grids_are_named() {
        let mut seed = 2u64;
        let base = random_mimo_base(&mut seed, 4, 4, 2, 2, 10);
        let err = |groups: Vec<Vec<Values>>| Plan::new(&base, groups, all()).unwrap_err().to_string();
        let e = err(vec![vec![Values::G {
            m: 1,
            n: 4,
            rows: vec![1.0; 8],
        }]]);
        assert!(e.starts_with("grid[\"G\"]: surfaces must be 2 x 4"), "{e}");
        let e = err(vec![vec![Values::KPerInput {
            m: 2,
            rows: vec![0.1, -0.2],
        }]]);
        assert!(
            e.starts_with("grid[\"K\"][0][1]: the sliding gain must be non-negative"),
            "{e}"
        );
        let e = err(vec![vec![Values::PhiPerInput {
            m: 3,
            rows: vec![1.0; 3],
        }]]);
        assert!(
            e.starts_with("grid[\"phi\"]: must have one value per input (m = 2)"),
            "{e}"
        );
        // A singular G B fails its points alone, with the measured value.
        let mut g = base.design.g.clone();
        let r0 = g.row(0).clone_owned();
        g.set_row(1, &(r0 * 2.0));
        let plan = Plan::new(&base, vec![vec![surfaces_mimo(&[base.design.g.clone(), g])]], all()).unwrap();
        let f = plan.failures();
        assert_eq!(f.len(), 1);
        assert!(f[0].1.contains("singular to working precision"), "{}", f[0].1);
        let plant1 = Plant {
            b: DMatrix::zeros(4, 1),
            ..base.plant.clone()
        };
        let e = err(vec![vec![Values::Plant(vec![plant1])]]);
        assert!(e.starts_with("grid[\"plant\"][0] plant B: has 1 inputs"), "{e}");
    }

    #[test]
    fn noise_disturbance_limits_and_divergence_match_simulate() {
        let mut seed = 3u64;
        let mut base = random_base(&mut seed, 4, 4, 80);
        // The plant is the design model and the surface an LQ one, so that the nominal points settle.
        let b0 = DVector::from_column_slice(base.design.b.as_slice());
        base.design.g = crate::system::row(
            &crate::design::surface::lqsmc(
                &base.design.a,
                &crate::design::surface::column(&b0),
                &DMatrix::identity(4, 4),
                crate::design::surface::Route::Canonical,
            )
            .unwrap()
            .row(),
        );
        base.plant = Plant::from(&base.design);
        base.options.divergence_bound = 50.0;
        base.disturbance = Exogenous::Samples((0..80).map(|k| (k as f64 * 0.3).sin()).collect());
        let phis = vec![0.1, 1.0, 1e-3];
        let groups = vec![
            vec![Values::Disturbance(vec![0.0, 0.5]), Values::Seed(vec![1, 2])],
            vec![Values::Noise(vec![0.0, 0.01, 0.3])],
            vec![Values::Phi(phis)],
            vec![Values::InputGain(vec![1.0, -3.0, 40.0])],
            vec![Values::Plant(vec![
                base.plant.clone(),
                Plant {
                    a: DMatrix::identity(4, 4) * 1.5,
                    ..base.plant.clone()
                },
            ])],
        ];
        let plan = Plan::new(&base, groups, all()).unwrap();
        let (_, div) = run_all(&plan, Isa::Auto);
        assert!(div.iter().any(|&d| d >= 0), "some points should diverge");
        assert!(check_against_simulate(&plan, &base) > 0);
        // White disturbance from the keyword, with a noise axis, and an actuator limit.
        base.disturbance = Exogenous::White(0.05);
        base.options.u_max = Some(vec![0.8]);
        let plan = Plan::new(
            &base,
            vec![vec![Values::Noise(vec![0.0, 0.2])], vec![Values::Seed(vec![5, 6, 7])]],
            all(),
        )
        .unwrap();
        check_against_simulate(&plan, &base);
    }

    #[test]
    fn results_do_not_depend_on_threads_or_ranges() {
        let mut seed = 5u64;
        let base = random_base(&mut seed, 4, 4, 50);
        let g0 = DVector::from_iterator(4, base.design.g.row(0).iter().cloned());
        let gs: Vec<DVector<f64>> = (0..701).map(|_| &g0 * (1.0 + 0.05 * rnd(&mut seed))).collect();
        let groups = vec![vec![surfaces(&gs)], vec![Values::ObserverDelay(vec![1, 0, 1])]];
        let plan = Plan::new(&base, groups, MetricSet::new(&[Metric::Ise, Metric::MaxAbsU]).unwrap()).unwrap();
        let pool = |t| rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap();
        let (one, d1) = pool(1).install(|| run_all(&plan, Isa::Auto));
        let (two, d2) = pool(2).install(|| run_all(&plan, Isa::Auto));
        assert_bits(&one, &two, "1 vs 2 threads");
        assert_eq!(d1, d2);
        // Odd ranges.
        let m = 2;
        let mut start = 0;
        for len in [1usize, 7, 300, 13, 999, 2000].iter().cycle() {
            if start == plan.len() {
                break;
            }
            let len = (*len).min(plan.len() - start);
            let mut out = vec![0.0; len * m];
            let mut div = vec![0; len];
            plan.run(start, &mut out, &mut div, Isa::Auto).unwrap();
            assert_bits(&out, &one[start * m..(start + len) * m], "ranges");
            assert_eq!(div, d1[start..start + len]);
            start += len;
        }
        let mut out = vec![0.0; 4];
        let e = plan.run(plan.len() - 1, &mut out, &mut [0, 0], Isa::Auto).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("start: points 2102..2104 leave the grid of 2103 points"),
            "{e}"
        );
    }

    #[test]
    fn unusable_surfaces_fail_alone() {
        let mut seed = 9u64;
        let base = random_base(&mut seed, 3, 3, 30);
        let b = base.design.b.clone();
        let g0 = DVector::from_iterator(3, base.design.g.row(0).iter().cloned());
        // A row orthogonal to B and a NaN row among good ones.
        let orth = DVector::from_column_slice(&[b[1], -b[0], 0.0]);
        let gs = vec![g0.clone(), orth, DVector::from_element(3, f64::NAN), g0 * 2.0];
        let plan = Plan::new(&base, vec![vec![surfaces(&gs)], vec![Values::K(vec![0.1, 0.2])]], all()).unwrap();
        let fails = plan.failures();
        assert_eq!(fails.iter().map(|f| f.0).collect::<Vec<_>>(), vec![1, 2]);
        assert!(fails[0].1.starts_with("G B = "), "{}", fails[0].1);
        let (out, div) = run_all(&plan, Isa::Auto);
        assert_eq!(&div[2..6], &[FAILED; 4]);
        assert!(out[2 * 11..6 * 11].iter().all(|v| v.is_nan()));
        assert!(out[..2 * 11].iter().chain(&out[6 * 11..]).all(|v| !v.is_nan()));
        check_against_simulate(&plan, &base);
    }

    #[test]
    fn bad_grids_are_named() {
        let mut seed = 1u64;
        let base = random_base(&mut seed, 2, 2, 10);
        let err = |groups: Vec<Vec<Values>>| Plan::new(&base, groups, all()).unwrap_err().to_string();
        let e = err(vec![vec![Values::K(vec![0.1, -1.0])]]);
        assert!(
            e.starts_with("grid[\"K\"][1]: the sliding gain must be non-negative"),
            "{e}"
        );
        let e = err(vec![vec![Values::K(vec![0.1, 0.2]), Values::Phi(vec![1.0])]]);
        assert!(
            e.starts_with("grid: zipped keys differ in length: \"K\" has 2 values, \"phi\" has 1"),
            "{e}"
        );
        let e = err(vec![vec![Values::K(vec![0.1])], vec![Values::K(vec![0.2])]]);
        assert!(e.starts_with("grid: \"K\" is given twice"), "{e}");
        let e = err(vec![vec![Values::Phi(vec![0.0])]]);
        assert!(
            e.starts_with("grid[\"phi\"][0]: the boundary-layer thickness must be positive"),
            "{e}"
        );
        let e = err(vec![vec![Values::ObserverDelay(vec![crate::validate::MAX_DELAY + 1])]]);
        assert!(e.starts_with("grid[\"observer_delay\"][0]: must be at most"), "{e}");
        let e = err(vec![vec![surfaces(&[DVector::zeros(3)])]]);
        assert!(e.starts_with("grid[\"G\"]: surfaces must have 2 entries"), "{e}");
        let e = err(vec![vec![Values::Noise(vec![-1.0])]]);
        assert!(
            e.starts_with("grid[\"noise\"][0]: the noise level must be non-negative"),
            "{e}"
        );
        let e = err(vec![vec![Values::K(vec![])]]);
        assert!(e.starts_with("grid[\"K\"]: has no values"), "{e}");
        let p3 = Plant::siso(DMatrix::zeros(3, 3), &DVector::zeros(3), &DVector::zeros(3));
        let e = err(vec![vec![Values::Plant(vec![base.plant.clone(), p3])]]);
        assert!(e.starts_with("grid[\"plant\"][1]: has order 3"), "{e}");
        // 2^21 values on each of three axes: 2^63 points, more than the 2^62 allowed.
        let big = vec![
            vec![Values::Seed(vec![0; 1 << 21])],
            vec![Values::K(vec![0.1; 1 << 21])],
            vec![Values::Phi(vec![1.0; 1 << 21])],
        ];
        let e = Plan::new(&base, big, all()).unwrap_err().to_string();
        assert_eq!(e, "grid: has more than 2^62 points");
    }
}
