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
//! batched kernel ([`crate::sim::batch`]) together, [`LANES`] at a time.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::sim::kernel::{run_batch, Batch, Common, Exo, Isa, LANES};
use crate::sim::metrics::{MetricSet, Reference};
use crate::sim::scenario::{Exogenous, Scenario};
use crate::sim::step::{law_row_into, observer_matrix, row_major, Design, Plant};
use crate::validate;

/// Points per parallel task.
pub const SUB_CHUNK: usize = 8 * LANES;

/// `diverged_at` of a point whose surface is unusable (no simulation ran; its metrics are NaN).
pub const FAILED: i64 = -2;

/// The values of one axis.
#[derive(Clone, Debug)]
pub enum Values {
    /// Surfaces `G`: `rows` holds them one after the other, `n` values each (row-major `M x n`).
    G { n: usize, rows: Vec<f64> },
    /// Sliding gains `K ≥ 0`.
    K(Vec<f64>),
    /// Boundary layers `φ > 0`.
    Phi(Vec<f64>),
    /// Observer-input delays in samples.
    ObserverDelay(Vec<usize>),
    /// Plant-input delays in samples.
    InputDelay(Vec<usize>),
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
}

impl Values {
    fn len(&self) -> usize {
        match self {
            Values::G { n, rows } => rows.len() / (*n).max(1),
            Values::K(v) | Values::Phi(v) | Values::InputGain(v) | Values::Disturbance(v) | Values::Noise(v) => v.len(),
            Values::ObserverDelay(v) | Values::InputDelay(v) => v.len(),
            Values::Plant(v) => v.len(),
            Values::Seed(v) => v.len(),
        }
    }

    fn key(&self) -> &'static str {
        match self {
            Values::G { .. } => "G",
            Values::K(_) => "K",
            Values::Phi(_) => "phi",
            Values::ObserverDelay(_) => "observer_delay",
            Values::InputDelay(_) => "input_delay",
            Values::Plant(_) => "plant",
            Values::InputGain(_) => "input_gain",
            Values::Disturbance(_) => "disturbance",
            Values::Noise(_) => "noise",
            Values::Seed(_) => "seed",
        }
    }
}

/// One point's parameters (indices into the plan's tables).
#[derive(Clone, Copy, Debug)]
struct Point {
    g: usize,
    k: f64,
    phi: f64,
    od: usize,
    id: usize,
    plant: usize,
    gain: f64,
    w: f64,
    v: f64,
    seed: u64,
}

/// The surfaces with what the law needs of them (`G`, `G (I - A)`, `G B`), or why one cannot be used. Flat
/// arrays, `n` values per surface: a million surfaces cost no allocation each.
#[derive(Clone, Debug, Default)]
struct Surfaces {
    n: usize,
    g: Vec<f64>,
    gm: Vec<f64>,
    gb: Vec<f64>,
    failure: Vec<Option<String>>,
}

impl Surfaces {
    fn new(d: &Design, rows: &[f64]) -> Self {
        let n = d.a.nrows();
        let m = rows.len() / n;
        let mut gm = vec![f64::NAN; rows.len()];
        // In parallel: a million surfaces are a noticeable part of a short sweep otherwise.
        let (gb, failure): (Vec<f64>, Vec<Option<String>>) = rows
            .par_chunks(n)
            .zip(gm.par_chunks_mut(n))
            .map(|(g, gm)| {
                if !g.iter().all(|v| v.is_finite()) {
                    return (
                        f64::NAN,
                        Some("the surface has non-finite entries (its design failed)".to_string()),
                    );
                }
                let gb = match validate::surface_gb(g, d.b.as_slice()) {
                    Ok(gb) => gb,
                    Err(Error::Surface { detail }) => return (f64::NAN, Some(detail)),
                    Err(e) => return (f64::NAN, Some(e.to_string())),
                };
                law_row_into(&d.a, g, gm);
                (gb, None)
            })
            .unzip();
        debug_assert_eq!(gb.len(), m);
        Surfaces {
            n,
            g: rows.to_vec(),
            gm,
            gb,
            failure,
        }
    }

    fn len(&self) -> usize {
        self.gb.len()
    }

    fn g(&self, i: usize) -> &[f64] {
        &self.g[i * self.n..(i + 1) * self.n]
    }

    fn gm(&self, i: usize) -> &[f64] {
        &self.gm[i * self.n..(i + 1) * self.n]
    }
}

/// A plant, row-major.
#[derive(Clone, Debug)]
struct PlantRows {
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
}

/// A validated sweep, ready to run any range of its points.
#[derive(Clone, Debug)]
pub struct Plan {
    n: usize,
    np: usize,
    groups: Vec<Vec<Values>>,
    shape: Vec<usize>,
    len: usize,
    base: Point,
    surfaces: Surfaces,
    plants: Vec<PlantRows>,
    f: Vec<f64>,
    b: Vec<f64>,
    h: Vec<f64>,
    xd: Vec<f64>,
    reference: Reference,
    x0: Vec<f64>,
    xh0: Vec<f64>,
    u_max: Option<f64>,
    bound: f64,
    w: Option<Vec<f64>>,
    w_white: bool,
    v: Option<Vec<f64>>,
    v_white: bool,
    metrics: MetricSet,
    has_gain: bool,
}

fn axis_name(key: &str, i: usize) -> String {
    format!("grid[{key:?}][{i}]")
}

impl Plan {
    /// Validates the base and the grid; computes `A - H C`, `r(k) = C x_d(k)` and, for every surface,
    /// `G (I - A)` and `G B`.
    ///
    /// A surface that is not finite or has `G B = 0` is not an error: the points that use it are reported
    /// [`FAILED`] (see [`Plan::failures`]).
    ///
    /// # Errors
    /// Bad shapes and values of the base (as [`crate::Loop::new`] and [`crate::simulate`] report them); a group
    /// whose axes differ in length or are empty, a parameter on two axes, values outside their domain (named
    /// `grid["K"][3]` and so on), plants of different orders, a level axis together with a white-noise base, a
    /// grid of more than `2⁶²` points; [`Reference::check`].
    pub fn new(sc: &Scenario, groups: Vec<Vec<Values>>, metrics: MetricSet) -> Result<Self> {
        let d = &sc.design;
        let n = d.validate()?;
        sc.plant.validate()?;
        let (xd, steps) = sc.desired_states()?;
        sc.options.validate()?;
        let reference = Reference::new(d.c.as_slice(), xd, sc.ts);
        reference.check(&metrics)?;
        let mut seen: Vec<&'static str> = Vec::new();
        let mut shape = Vec::with_capacity(groups.len());
        let mut len: usize = 1;
        let mut surfaces = None;
        let mut plants = None;
        for grp in &groups {
            let Some(first) = grp.first() else {
                return Err(Error::parameter("grid", "a zipped group has no keys"));
            };
            let l = first.len();
            for ax in grp {
                let key = ax.key();
                if seen.contains(&key) {
                    return Err(Error::parameter("grid", format!("{key:?} is given twice")));
                }
                seen.push(key);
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
                match ax {
                    Values::G { n: gn, rows } => {
                        if *gn != n || rows.len() % n != 0 {
                            return Err(Error::shape(
                                "grid[\"G\"]",
                                format!("surfaces must have {n} entries (the model order), got rows of {gn}"),
                            ));
                        }
                        surfaces = Some(Surfaces::new(d, rows));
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
                    Values::ObserverDelay(ds) | Values::InputDelay(ds) => {
                        for (i, &dl) in ds.iter().enumerate() {
                            validate::delay(&axis_name(key, i), dl)?;
                        }
                    }
                    Values::Plant(ps) => {
                        let np0 = ps[0].a.nrows();
                        let mut rows = Vec::with_capacity(ps.len());
                        for (i, p) in ps.iter().enumerate() {
                            let np = p.validate().map_err(|e| e.within(&axis_name("plant", i)))?;
                            if np != np0 {
                                return Err(Error::shape(
                                    &axis_name("plant", i),
                                    format!("has order {np}; every plant of the grid must have the order of the first, {np0}"),
                                ));
                            }
                            rows.push(Self::plant_rows(p));
                        }
                        plants = Some(rows);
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
                            (Values::Disturbance(_), Exogenous::White(_), _)
                                | (Values::Noise(_), _, Exogenous::White(_))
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
                }
            }
            shape.push(l);
            len = len
                .checked_mul(l)
                .filter(|&m| m <= 1 << 62)
                .ok_or_else(|| Error::parameter("grid", "has more than 2^62 points"))?;
        }
        let surfaces = surfaces.unwrap_or_else(|| Surfaces::new(d, d.g.as_slice()));
        if surfaces.len() == 1 && !seen.contains(&"G") {
            if let Some(why) = &surfaces.failure[0] {
                return Err(Error::Surface { detail: why.clone() });
            }
        }
        let plants = plants.unwrap_or_else(|| vec![Self::plant_rows(&sc.plant)]);
        let np = plants[0].b.len();
        // x0 takes its order from the plant axis, if there is one.
        let (x0, xh0) = sc.initial_states(np)?;
        let (w, w_white, w_level) = Self::signal("disturbance", &sc.disturbance, steps)?;
        let (v, v_white, v_level) = Self::signal("noise", &sc.noise, steps)?;
        let has = |k: &str| seen.contains(&k);
        // With a level axis and no base signal, the level is the standard deviation of white noise.
        let w_white = w_white || (has("disturbance") && w.is_none());
        let v_white = v_white || (has("noise") && v.is_none());
        Ok(Plan {
            n,
            np,
            shape,
            len,
            base: Point {
                g: 0,
                k: d.k,
                phi: d.phi,
                od: sc.options.observer_delay,
                id: sc.options.input_delay,
                plant: 0,
                gain: 1.0,
                w: w_level,
                v: v_level,
                seed: sc.seed,
            },
            groups,
            surfaces,
            plants,
            f: observer_matrix(&d.a, &d.h, &d.c),
            b: d.b.as_slice().to_vec(),
            h: d.h.as_slice().to_vec(),
            xd: xd.to_vec(),
            reference,
            x0,
            xh0,
            u_max: sc.options.u_max,
            bound: sc.options.divergence_bound,
            w,
            w_white,
            v,
            v_white,
            metrics,
            has_gain: has("input_gain"),
        })
    }

    fn plant_rows(p: &Plant) -> PlantRows {
        PlantRows {
            a: row_major(&p.a),
            b: p.b.as_slice().to_vec(),
            c: p.c.as_slice().to_vec(),
        }
    }

    /// `(samples, white, level)` of a base signal.
    fn signal(arg: &str, s: &Exogenous, steps: usize) -> Result<(Option<Vec<f64>>, bool, f64)> {
        Ok(match s {
            Exogenous::None => (None, false, 0.0),
            Exogenous::Samples(a) => {
                validate::samples(arg, a, steps)?;
                (Some(a.clone()), false, 1.0)
            }
            Exogenous::White(std) => {
                validate::level(arg, *std)?;
                (None, true, *std)
            }
        })
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.len
    }

    /// `false`: a grid has at least one point.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The group lengths.
    pub fn shape(&self) -> &[usize] {
        &self.shape
    }

    /// The metrics computed, in output order.
    pub fn metrics(&self) -> &MetricSet {
        &self.metrics
    }

    /// The surfaces that cannot be used, as `(row of the G axis, reason)`.
    pub fn failures(&self) -> Vec<(usize, String)> {
        self.surfaces
            .failure
            .iter()
            .enumerate()
            .filter_map(|(i, f)| f.clone().map(|f| (i, f)))
            .collect()
    }

    fn point(&self, p: usize) -> Point {
        let mut pt = self.base;
        let mut rem = p;
        for (grp, &l) in self.groups.iter().zip(&self.shape).rev() {
            let i = rem % l;
            rem /= l;
            for ax in grp {
                match ax {
                    Values::G { .. } => pt.g = i,
                    Values::K(v) => pt.k = v[i],
                    Values::Phi(v) => pt.phi = v[i],
                    Values::ObserverDelay(v) => pt.od = v[i],
                    Values::InputDelay(v) => pt.id = v[i],
                    Values::Plant(_) => pt.plant = i,
                    Values::InputGain(v) => pt.gain = v[i],
                    Values::Disturbance(v) => pt.w = v[i],
                    Values::Noise(v) => pt.v = v[i],
                    Values::Seed(v) => pt.seed = v[i],
                }
            }
        }
        pt
    }

    /// Simulates points `start .. start + div.len()`: point `start + i` writes its metrics (in the order of
    /// [`Plan::metrics`]) to `out[i * m .. (i + 1) * m]` and to `div[i]` the sample at which it diverged, -1 if it
    /// did not, or [`FAILED`] (metrics NaN) if its surface is unusable. Runs on the current rayon pool.
    ///
    /// # Errors
    /// [`Error::Shape`] if the range leaves the grid or `out` does not hold `m` values per point.
    pub fn run(&self, start: usize, out: &mut [f64], div: &mut [i64], isa: Isa) -> Result<()> {
        let m = self.metrics.len();
        let count = div.len();
        if out.len() != count * m {
            return Err(Error::shape(
                "out",
                format!("must hold {m} values for each of the {count} points, got {}", out.len()),
            ));
        }
        if start.checked_add(count).is_none_or(|e| e > self.len) {
            return Err(Error::shape(
                "start",
                format!(
                    "points {start}..{} leave the grid of {} points",
                    start.saturating_add(count),
                    self.len
                ),
            ));
        }
        out.par_chunks_mut(SUB_CHUNK * m)
            .zip(div.par_chunks_mut(SUB_CHUNK))
            .enumerate()
            .for_each(|(ci, (o, d))| self.run_piece(start + ci * SUB_CHUNK, o, d, isa));
        Ok(())
    }

    fn common(&self) -> Common<'_> {
        Common {
            n: self.n,
            np: self.np,
            f: &self.f,
            b: &self.b,
            h: &self.h,
            xd: &self.xd,
            reference: &self.reference,
            x0: &self.x0,
            xh0: &self.xh0,
            u_max: self.u_max,
            bound: self.bound,
            w: match (&self.w, self.w_white) {
                (Some(a), _) => Exo::Array(a),
                (None, true) => Exo::White,
                (None, false) => Exo::Zero,
            },
            v: match (&self.v, self.v_white) {
                (Some(a), _) => Exo::Array(a),
                (None, true) => Exo::White,
                (None, false) => Exo::Zero,
            },
            metrics: &self.metrics,
            plant: if self.plants.len() == 1 && !self.has_gain {
                let p = &self.plants[0];
                Some((&p.a, &p.b, &p.c))
            } else {
                None
            },
        }
    }

    /// One piece, serially: points sorted (stably) by their delays, then batches of [`LANES`].
    fn run_piece(&self, first: usize, out: &mut [f64], div: &mut [i64], isa: Isa) {
        let m = self.metrics.len();
        let pts: Vec<Point> = (0..div.len()).map(|i| self.point(first + i)).collect();
        let mut order: Vec<usize> = Vec::with_capacity(pts.len());
        for (i, p) in pts.iter().enumerate() {
            if self.surfaces.failure[p.g].is_some() {
                div[i] = FAILED;
                out[i * m..(i + 1) * m].fill(f64::NAN);
            } else {
                order.push(i);
            }
        }
        order.sort_by_key(|&i| (pts[i].od, pts[i].id));
        let common = self.common();
        let mut bt = Batch::new(self.n, self.np);
        let mut bout = vec![0.0; LANES * m];
        let mut bdiv = [0i64; LANES];
        let mut rest = &order[..];
        while !rest.is_empty() {
            let (od, id) = (pts[rest[0]].od, pts[rest[0]].id);
            let same = rest
                .iter()
                .take(LANES)
                .take_while(|&&i| (pts[i].od, pts[i].id) == (od, id))
                .count();
            let (lanes, tail) = rest.split_at(same);
            rest = tail;
            bt.observer_delay = od;
            bt.input_delay = id;
            for l in 0..LANES {
                // Unused lanes repeat the first point; their results are dropped.
                self.fill_lane(&mut bt, l, &pts[lanes[if l < lanes.len() { l } else { 0 }]]);
            }
            run_batch(isa, &common, &bt, &mut bout, &mut bdiv);
            for (l, &i) in lanes.iter().enumerate() {
                out[i * m..(i + 1) * m].copy_from_slice(&bout[l * m..(l + 1) * m]);
                div[i] = bdiv[l];
            }
        }
    }

    fn fill_lane(&self, bt: &mut Batch, l: usize, p: &Point) {
        let (g, gm) = (self.surfaces.g(p.g), self.surfaces.gm(p.g));
        for i in 0..self.n {
            bt.g[i][l] = g[i];
            bt.gm[i][l] = gm[i];
        }
        bt.inv_gb[l] = 1.0 / self.surfaces.gb[p.g];
        bt.k[l] = p.k;
        bt.phi[l] = p.phi;
        bt.inv_phi[l] = 1.0 / p.phi;
        let pl = &self.plants[p.plant];
        for (dst, &src) in bt.ap.iter_mut().zip(&pl.a) {
            dst[l] = src;
        }
        for i in 0..self.np {
            bt.bp[i][l] = p.gain * pl.b[i];
            bt.cp[i][l] = pl.c[i];
        }
        bt.w_level[l] = p.w;
        bt.v_level[l] = p.v;
        bt.seed[l] = p.seed;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::metrics::{trajectory_metrics, Metric};
    use crate::sim::trajectory::simulate;
    use crate::system::Options;
    use crate::testutil::rnd;
    use nalgebra::{DMatrix, DVector};

    fn all() -> MetricSet {
        MetricSet::new(&Metric::ALL).unwrap()
    }

    fn surfaces(gs: &[DVector<f64>]) -> Values {
        Values::G {
            n: gs[0].len(),
            rows: gs.iter().flat_map(|g| g.iter().cloned()).collect(),
        }
    }

    fn random_base(seed: &mut u64, n: usize, np: usize, steps: usize) -> Scenario {
        let a = DMatrix::from_fn(n, n, |_, _| 0.6 * rnd(seed) / n as f64);
        let b = DVector::from_fn(n, |_, _| rnd(seed));
        let c = DVector::from_fn(n, |_, _| rnd(seed));
        let g = DVector::from_fn(n, |_, _| rnd(seed));
        let g = if g.dot(&b) < 0.0 { -g } else { g };
        let xd: Vec<f64> = (0..=steps)
            .flat_map(|k| {
                let ramp = (k as f64 / 10.0).min(1.0);
                (0..n).map(move |i| ramp * (1.0 + 0.1 * i as f64)).collect::<Vec<_>>()
            })
            .collect();
        Scenario {
            design: Design {
                a,
                b,
                c,
                h: DVector::from_fn(n, |_, _| 0.2 * rnd(seed)),
                g,
                k: 0.25,
                phi: 0.5,
            },
            plant: Plant {
                a: DMatrix::from_fn(np, np, |_, _| 0.6 * rnd(seed) / np as f64),
                b: DVector::from_fn(np, |_, _| rnd(seed)),
                c: DVector::from_fn(np, |_, _| rnd(seed)),
            },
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
        let pt = plan.point(p);
        if plan.surfaces.failure[pt.g].is_some() {
            return (vec![f64::NAN; plan.metrics.len()], FAILED);
        }
        let pl = &plan.plants[pt.plant];
        let np = pl.b.len();
        let steps = plan.reference.steps();
        let signal = |a: &Option<Vec<f64>>, white: bool, level: f64| match a {
            Some(a) => Exogenous::Samples(a.iter().map(|v| level * v).collect()),
            None if white => Exogenous::White(level),
            None => Exogenous::None,
        };
        let sc = Scenario {
            design: Design {
                g: DVector::from_column_slice(plan.surfaces.g(pt.g)),
                k: pt.k,
                phi: pt.phi,
                ..base.design.clone()
            },
            plant: Plant {
                a: DMatrix::from_row_slice(np, np, &pl.a),
                b: DVector::from_iterator(np, pl.b.iter().map(|b| pt.gain * b)),
                c: DVector::from_column_slice(&pl.c),
            },
            options: Options {
                observer_delay: pt.od,
                input_delay: pt.id,
                ..base.options
            },
            disturbance: signal(&plan.w, plan.w_white, pt.w),
            noise: signal(&plan.v, plan.v_white, pt.v),
            seed: pt.seed,
            ..base.clone()
        };
        let tr = simulate(&sc).unwrap();
        assert_eq!(tr.u.len(), tr.diverged_at.unwrap_or(steps));
        let m = trajectory_metrics(
            &plan.metrics,
            &plan.reference,
            &tr.y,
            &tr.u,
            &tr.s,
            pt.phi,
            tr.diverged_at.is_some(),
        )
        .unwrap();
        (m, tr.diverged_at.map_or(-1, |k| k as i64))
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
            let gs: Vec<DVector<f64>> = (0..37)
                .map(|i| &base.design.g * (1.0 + 0.3 * rnd(&mut seed)) + DVector::from_fn(n, |_, _| 0.02 * i as f64))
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
    fn noise_disturbance_limits_and_divergence_match_simulate() {
        let mut seed = 3u64;
        let mut base = random_base(&mut seed, 4, 4, 80);
        // The plant is the design model and the surface an LQ one, so that the nominal points settle.
        base.design.g =
            crate::design::surface::lqsmc(&base.design.a, &base.design.b, &DMatrix::identity(4, 4)).unwrap();
        base.plant = Plant {
            a: base.design.a.clone(),
            b: base.design.b.clone(),
            c: base.design.c.clone(),
        };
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
        base.options.u_max = Some(0.8);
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
        let gs: Vec<DVector<f64>> = (0..701)
            .map(|_| &base.design.g * (1.0 + 0.05 * rnd(&mut seed)))
            .collect();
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
        // A row orthogonal to B and a NaN row among good ones.
        let orth = DVector::from_column_slice(&[b[1], -b[0], 0.0]);
        let gs = vec![
            base.design.g.clone(),
            orth,
            DVector::from_element(3, f64::NAN),
            base.design.g.clone() * 2.0,
        ];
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
        let p3 = Plant {
            a: DMatrix::zeros(3, 3),
            b: DVector::zeros(3),
            c: DVector::zeros(3),
        };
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
