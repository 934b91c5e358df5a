//! The grid of a sweep: its axes, their zipped groups, and the decoding of a point index into parameters.

use crate::error::{Error, Result};
use crate::sim::scenario::{Exogenous, Scenario};
use crate::system::Plant;
use crate::validate;

/// The values of one axis.
#[derive(Clone, Debug)]
pub enum Values {
    /// Surfaces `G`: `rows` holds them one after the other, `m x n` values each (row-major `M x m x n`; for one
    /// input `M x n`).
    G { m: usize, n: usize, rows: Vec<f64> },
    /// Sliding gains `K ≥ 0`, one value per point (every input's `K_i`).
    K(Vec<f64>),
    /// Sliding gains per input: `m` values per point (row-major `M x m`).
    KPerInput { m: usize, rows: Vec<f64> },
    /// Boundary layers `φ > 0`, one value per point (every input's `φ_i`).
    Phi(Vec<f64>),
    /// Boundary layers per input: `m` values per point (row-major `M x m`).
    PhiPerInput { m: usize, rows: Vec<f64> },
    /// Observer-input delays in samples.
    ObserverDelay(Vec<usize>),
    /// Unseen plant-input delays in samples.
    InputDelay(Vec<usize>),
    /// Seen plant-input (computational) delays in samples.
    ComputationDelay(Vec<usize>),
    /// True plants, all of one order.
    Plant(Vec<Plant>),
    /// Factors multiplying the plant's input vector `B_p`.
    InputGain(Vec<f64>),
    /// Disturbance levels: the factor of the base disturbance signal, or the standard deviation of white noise.
    Disturbance(Vec<f64>),
    /// Measurement-noise levels, likewise.
    Noise(Vec<f64>),
    /// Seeds of the generated noise.
    Seed(Vec<u64>),
    /// Switching laws with their parameters: the points of a batch share one (the plan groups them by law).
    Law(Vec<crate::Law>),
}

impl Values {
    pub(super) fn len(&self) -> usize {
        match self {
            Values::G { m, n, rows } => rows.len() / (m * n).max(1),
            Values::KPerInput { m, rows } | Values::PhiPerInput { m, rows } => rows.len() / (*m).max(1),
            Values::K(v) | Values::Phi(v) | Values::InputGain(v) | Values::Disturbance(v) | Values::Noise(v) => v.len(),
            Values::ObserverDelay(v) | Values::InputDelay(v) | Values::ComputationDelay(v) => v.len(),
            Values::Plant(v) => v.len(),
            Values::Seed(v) => v.len(),
            Values::Law(v) => v.len(),
        }
    }

    pub(super) fn key(&self) -> &'static str {
        match self {
            Values::G { .. } => "G",
            Values::K(_) | Values::KPerInput { .. } => "K",
            Values::Phi(_) | Values::PhiPerInput { .. } => "phi",
            Values::ObserverDelay(_) => "observer_delay",
            Values::InputDelay(_) => "input_delay",
            Values::ComputationDelay(_) => "computation_delay",
            Values::Plant(_) => "plant",
            Values::InputGain(_) => "input_gain",
            Values::Disturbance(_) => "disturbance",
            Values::Noise(_) => "noise",
            Values::Seed(_) => "seed",
            Values::Law(_) => "law",
        }
    }
}

/// `grid["key"][i]`, the name of one value in errors.
pub(super) fn axis_name(key: &str, i: usize) -> String {
    format!("grid[{key:?}][{i}]")
}

/// One point's parameters (indices into the plan's tables).
#[derive(Clone, Copy, Debug)]
pub(super) struct Point {
    pub g: usize,
    pub k: Sel,
    pub phi: Sel,
    pub od: usize,
    pub id: usize,
    pub cd: usize,
    pub plant: usize,
    pub gain: f64,
    pub w: f64,
    pub v: f64,
    pub seed: u64,
    /// The law: `0` the base scenario's, `i + 1` value `i` of the law axis.
    pub law: usize,
}

/// Where a point's per-input parameter comes from: the base scenario, one value for every input, or row `i` of
/// a per-input axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Sel {
    Base,
    Value(f64),
    Row(usize),
}

/// Validated axes in groups: their lengths, the number of points and the keys present.
#[derive(Clone, Debug)]
pub(super) struct Grid {
    pub groups: Vec<Vec<Values>>,
    pub shape: Vec<usize>,
    pub len: usize,
    keys: Vec<&'static str>,
}

impl Grid {
    /// Checks the groups (none empty, zipped axes of one length, no key twice, at most `2⁶²` points) and every
    /// axis's values ([`Values::check`]) for a design model of order `n` and the base scenario `sc`.
    pub(super) fn new(groups: Vec<Vec<Values>>, n: usize, sc: &Scenario) -> Result<Self> {
        let m = sc.design.inputs();
        let mut keys: Vec<&'static str> = Vec::new();
        let mut shape = Vec::with_capacity(groups.len());
        let mut len: usize = 1;
        for grp in &groups {
            let Some(first) = grp.first() else {
                return Err(Error::parameter("grid", "a zipped group has no keys"));
            };
            let l = first.len();
            for ax in grp {
                let key = ax.key();
                if keys.contains(&key) {
                    return Err(Error::parameter("grid", format!("{key:?} is given twice")));
                }
                keys.push(key);
                if ax.len() != l {
                    return Err(Error::shape(
                        "grid",
                        format!(
                            "zipped keys differ in length: {:?} has {l} values, {key:?} has {}",
                            first.key(),
                            ax.len()
                        ),
                    ));
                }
                if l == 0 {
                    return Err(Error::shape(&format!("grid[{key:?}]"), "has no values"));
                }
                ax.check(n, m, sc)?;
            }
            shape.push(l);
            len = len
                .checked_mul(l)
                .filter(|&m| m <= 1 << 62)
                .ok_or_else(|| Error::parameter("grid", "has more than 2^62 points"))?;
        }
        Ok(Grid {
            groups,
            shape,
            len,
            keys,
        })
    }

    /// The surfaces of the `G` axis, moved out of it (the axis keeps its place and length in the grid; only the
    /// plan reads its rows, so they are not copied).
    pub(super) fn take_surfaces(&mut self) -> Option<Vec<f64>> {
        self.groups.iter_mut().flatten().find_map(|ax| match ax {
            Values::G { rows, .. } => Some(std::mem::take(rows)),
            _ => None,
        })
    }

    /// Whether an axis varies `key`.
    pub(super) fn has(&self, key: &str) -> bool {
        self.keys.contains(&key)
    }

    /// The axis of `key`, if any.
    pub(super) fn axis(&self, key: &str) -> Option<&Values> {
        self.groups.iter().flatten().find(|ax| ax.key() == key)
    }

    /// Point `p`: `base` with the values of its index on every axis.
    pub(super) fn point(&self, base: Point, p: usize) -> Point {
        let mut pt = base;
        let mut rem = p;
        for (grp, &l) in self.groups.iter().zip(&self.shape).rev() {
            let i = rem % l;
            rem /= l;
            for ax in grp {
                match ax {
                    Values::G { .. } => pt.g = i,
                    Values::K(v) => pt.k = Sel::Value(v[i]),
                    Values::KPerInput { .. } => pt.k = Sel::Row(i),
                    Values::Phi(v) => pt.phi = Sel::Value(v[i]),
                    Values::PhiPerInput { .. } => pt.phi = Sel::Row(i),
                    Values::ObserverDelay(v) => pt.od = v[i],
                    Values::InputDelay(v) => pt.id = v[i],
                    Values::ComputationDelay(v) => pt.cd = v[i],
                    Values::Plant(_) => pt.plant = i,
                    Values::InputGain(v) => pt.gain = v[i],
                    Values::Disturbance(v) => pt.w = v[i],
                    Values::Noise(v) => pt.v = v[i],
                    Values::Seed(v) => pt.seed = v[i],
                    Values::Law(_) => pt.law = i + 1,
                }
            }
        }
        pt
    }
}

impl Values {
    /// The values' domains: surfaces of `m x n` entries, `K ≥ 0`, `φ > 0` (one or `m` per point), delays within
    /// the limit, plants of one order with the design's inputs and outputs, finite input gains, noise levels (and a
    /// level axis not beside a white-noise keyword of `sc`).
    fn check(&self, n: usize, m: usize, sc: &Scenario) -> Result<()> {
        let key = self.key();
        let ax = self;
        match ax {
            Values::G { m: gm, n: gn, rows } => {
                if *gn != n || rows.len() % n != 0 {
                    return Err(Error::shape(
                        "grid[\"G\"]",
                        format!("surfaces must have {n} entries (the model order), got rows of {gn}"),
                    ));
                }
                if *gm != m || rows.len() % (m * n) != 0 {
                    return Err(Error::shape(
                        "grid[\"G\"]",
                        format!("surfaces must be {m} x {n} (the inputs of B by the model order), got {gm} x {gn}"),
                    ));
                }
            }
            Values::KPerInput { m: km, rows } | Values::PhiPerInput { m: km, rows } => {
                if *km != m || rows.len() % m != 0 {
                    return Err(Error::shape(
                        &format!("grid[{key:?}]"),
                        format!("must have one value per input (m = {m}) for each point, got rows of {km}"),
                    ));
                }
                for (i, &x) in rows.iter().enumerate() {
                    let name = format!("grid[{key:?}][{}][{}]", i / m, i % m);
                    if key == "K" {
                        validate::sliding_gain(&name, x)?;
                    } else {
                        validate::boundary_layer(&name, x)?;
                    }
                }
            }
            Values::K(ks) => {
                for (i, &k) in ks.iter().enumerate() {
                    validate::sliding_gain(&axis_name("K", i), k)?;
                }
            }
            Values::Phi(ps) => {
                for (i, &p) in ps.iter().enumerate() {
                    validate::boundary_layer(&axis_name("phi", i), p)?;
                }
            }
            Values::ObserverDelay(ds) | Values::InputDelay(ds) | Values::ComputationDelay(ds) => {
                for (i, &dl) in ds.iter().enumerate() {
                    validate::delay(&axis_name(key, i), dl)?;
                }
            }
            Values::Plant(ps) => {
                let np0 = ps[0].a.nrows();
                for (i, p) in ps.iter().enumerate() {
                    let np = p
                        .validate_for(&sc.design)
                        .map_err(|e| e.within(&axis_name("plant", i)))?;
                    if np != np0 {
                        return Err(Error::shape(
                            &axis_name("plant", i),
                            format!("has order {np}; every plant of the grid must have the order of the first, {np0}"),
                        ));
                    }
                }
            }
            Values::InputGain(gs) => {
                for (i, &gn) in gs.iter().enumerate() {
                    if !gn.is_finite() {
                        return Err(Error::parameter(
                            &axis_name(key, i),
                            format!("must be finite, got {gn}"),
                        ));
                    }
                }
            }
            Values::Disturbance(ls) | Values::Noise(ls) => {
                let white_base = matches!(
                    (ax, &sc.disturbance, &sc.noise),
                    (Values::Disturbance(_), Exogenous::White(_), _) | (Values::Noise(_), _, Exogenous::White(_))
                );
                if white_base {
                    return Err(Error::parameter(
                        key,
                        "give the noise level either as the keyword or as a grid key, not both",
                    ));
                }
                for (i, &x) in ls.iter().enumerate() {
                    validate::level(&axis_name(key, i), x)?;
                }
            }
            Values::Seed(_) => {}
            Values::Law(laws) => {
                for (i, law) in laws.iter().enumerate() {
                    law.validate_for(m).map_err(|e| e.within(&axis_name(key, i)))?;
                }
            }
        }
        Ok(())
    }
}
