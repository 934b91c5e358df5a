//! A validated sweep: the base scenario checked once, the grid's surfaces and plants prepared.

use rayon::prelude::*;

use super::grid::{Grid, Point, Sel, Values};
use crate::error::{Error, Result};
use crate::sim::metrics::{MetricSet, Reference};
use crate::sim::scenario::{Exogenous, Scenario};
use nalgebra::DMatrix;

use crate::sim::step::{law_rows_into, observer_matrix, row_major};
use crate::system::{Design, Plant};
use crate::validate;

/// The surfaces with what the law needs of them (`G`, `G (I - A)`, `(G B)⁻¹`), or why one cannot be used. Flat
/// arrays, `m n` values per surface (`m x n` row-major; a million surfaces cost no allocation each) and `m m` for
/// `(G B)⁻¹`; an unusable surface has a NaN `(G B)⁻¹` and its reason in the sparse list `failures`.
#[derive(Clone, Debug, Default)]
pub(super) struct Surfaces {
    pub n: usize,
    pub m: usize,
    pub g: Vec<f64>,
    pub gm: Vec<f64>,
    pub inv_gb: Vec<f64>,
    pub failures: Vec<(usize, String)>,
}

impl Surfaces {
    /// The surfaces `rows` (taken over: the grid's copy is the plan's).
    fn new(d: &Design, rows: Vec<f64>) -> Self {
        let n = d.a.nrows();
        let m = d.b.ncols();
        let count = rows.len() / (m * n);
        let mut gm = vec![f64::NAN; rows.len()];
        let mut inv_gb = vec![f64::NAN; count * m * m];
        // In parallel: a million surfaces are a noticeable part of a short sweep otherwise.
        let checked: Vec<std::result::Result<(), String>> = rows
            .par_chunks(m * n)
            .zip(gm.par_chunks_mut(m * n))
            .zip(inv_gb.par_chunks_mut(m * m))
            .map(|((g, gm), inv)| {
                if !g.iter().all(|v| v.is_finite()) {
                    return Err("the surface has non-finite entries (its design failed)".to_string());
                }
                let got = if m == 1 {
                    validate::surface_gb(g, d.b.as_slice()).map(|gb| inv[0] = 1.0 / gb)
                } else {
                    validate::surface_gb_matrix(&DMatrix::from_row_slice(m, n, g), &d.b)
                        .map(|(_, i)| inv.copy_from_slice(&i))
                };
                match got {
                    Ok(()) => {}
                    Err(Error::Surface { detail }) => return Err(detail),
                    Err(e) => return Err(e.to_string()),
                }
                law_rows_into(&d.a, g, gm);
                Ok(())
            })
            .collect();
        debug_assert_eq!(checked.len(), count);
        let mut failures = Vec::new();
        for (i, r) in checked.into_iter().enumerate() {
            if let Err(why) = r {
                inv_gb[i * m * m..(i + 1) * m * m].fill(f64::NAN);
                failures.push((i, why));
            }
        }
        Surfaces {
            n,
            m,
            g: rows,
            gm,
            inv_gb,
            failures,
        }
    }

    pub(super) fn len(&self) -> usize {
        self.inv_gb.len() / (self.m * self.m)
    }

    /// Whether surface `i` cannot be used.
    pub(super) fn failed(&self, i: usize) -> bool {
        self.inv_gb[i * self.m * self.m].is_nan()
    }

    pub(super) fn g(&self, i: usize) -> &[f64] {
        let w = self.m * self.n;
        &self.g[i * w..(i + 1) * w]
    }

    pub(super) fn gm(&self, i: usize) -> &[f64] {
        let w = self.m * self.n;
        &self.gm[i * w..(i + 1) * w]
    }

    pub(super) fn inv_gb(&self, i: usize) -> &[f64] {
        let w = self.m * self.m;
        &self.inv_gb[i * w..(i + 1) * w]
    }
}

/// A plant, row-major.
#[derive(Clone, Debug)]
pub(super) struct PlantRows {
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    pub c: Vec<f64>,
}

/// A validated sweep, ready to run any range of its points.
#[derive(Clone, Debug)]
pub struct Plan {
    pub(super) n: usize,
    pub(super) np: usize,
    pub(super) m: usize,
    pub(super) p: usize,
    /// The base scenario's `K`, `φ` (one per input).
    pub(super) k: Vec<f64>,
    pub(super) phi: Vec<f64>,
    pub(super) grid: Grid,
    pub(super) base: Point,
    pub(super) surfaces: Surfaces,
    pub(super) plants: Vec<PlantRows>,
    pub(super) f: Vec<f64>,
    /// `A` row-major (the predictor's), and whether the law sees the prediction.
    pub(super) a: Vec<f64>,
    pub(super) predictor: bool,
    pub(super) b: Vec<f64>,
    pub(super) h: Vec<f64>,
    pub(super) xd: Vec<f64>,
    pub(super) reference: Reference,
    pub(super) x0: Vec<f64>,
    pub(super) xh0: Vec<f64>,
    pub(super) u_max: Option<Vec<f64>>,
    /// The base scenario's law, then the values of the law axis ([`Point::law`] indexes them).
    pub(super) laws: Vec<crate::Law>,
    pub(super) bound: f64,
    pub(super) w: Option<Vec<f64>>,
    pub(super) w_white: bool,
    pub(super) v: Option<Vec<f64>>,
    pub(super) v_white: bool,
    pub(super) metrics: MetricSet,
    /// The parameters of the metrics of the reaching phase, when asked for.
    pub(super) reaching: Option<crate::ReachingParams>,
    pub(super) has_gain: bool,
}

impl Plan {
    /// Validates the base and the grid; computes `A - H C`, `r(k) = C x_d(k)` and, for every surface,
    /// `G (I - A)` and `G B`.
    ///
    /// A surface that is not finite or has `G B = 0` is not an error: the points that use it are reported
    /// [`super::FAILED`] (see [`Plan::failures`]).
    ///
    /// # Errors
    /// Bad shapes and values of the base (as [`crate::Loop::new`] and [`crate::simulate`] report them); a group
    /// whose axes differ in length or are empty, a parameter on two axes, values outside their domain (named
    /// `grid["K"][3]` and so on), plants of different orders, a level axis together with a white-noise base, a
    /// grid of more than `2⁶²` points; [`Reference::check`], [`MetricSet::check_channels`],
    /// [`MetricSet::reaching_params`].
    pub fn new(sc: &Scenario, groups: Vec<Vec<Values>>, metrics: MetricSet) -> Result<Self> {
        let d = &sc.design;
        let n = d.validate()?;
        sc.plant.validate_for(d)?;
        let (m, p) = (d.inputs(), d.outputs());
        let (xd, steps) = sc.desired_states()?;
        sc.options.validate_for(m)?;
        let reference = Reference::new(&row_major(&d.c), p, xd, sc.ts);
        reference.check(&metrics)?;
        metrics.check_channels(p, m)?;
        // the default widths are each point's φ; the base's stand in for the check
        let reaching = metrics.reaching_params(&d.phi, sc.ts, steps)?;
        let mut grid = Grid::new(groups, n, sc)?;
        let surfaces = match grid.take_surfaces() {
            Some(rows) => Surfaces::new(d, rows),
            None => Surfaces::new(d, row_major(&d.g)),
        };
        let plants: Vec<PlantRows> = match grid.axis("plant") {
            Some(Values::Plant(ps)) => ps.iter().map(Self::plant_rows).collect(),
            _ => vec![Self::plant_rows(&sc.plant)],
        };
        if surfaces.len() == 1 && !grid.has("G") {
            if let Some((_, why)) = surfaces.failures.first() {
                return Err(Error::Surface { detail: why.clone() });
            }
        }
        let np = plants[0].a.len().isqrt();
        // x0 takes its order from the plant axis, if there is one.
        let (x0, xh0) = sc.initial_states(np)?;
        let (w, w_white, w_level) = Self::signal("disturbance", &sc.disturbance, steps, m)?;
        let (v, v_white, v_level) = Self::signal("noise", &sc.noise, steps, p)?;
        let has = |k: &str| grid.has(k);
        let mut laws = vec![sc.options.law.clone()];
        if let Some(Values::Law(axis)) = grid.axis("law") {
            laws.extend(axis.iter().cloned());
        }
        // the laws the points run: the axis's, or the scenario's
        let run = if laws.len() > 1 { &laws[1..] } else { &laws[..] };
        if let Some(axis) = ["K", "phi"]
            .into_iter()
            .find(|k| has(k) && !run.iter().any(|l| l.uses(k)))
        {
            let why = if has("law") {
                "is a parameter of the boundary-layer law, and no law of grid[\"law\"] uses it".to_string()
            } else {
                format!(
                    "is a parameter of the boundary-layer law, and the scenario's law is '{}'",
                    sc.options.law.name()
                )
            };
            return Err(Error::parameter(&format!("grid[\"{axis}\"]"), why));
        }
        // With a level axis and no base signal, the level is the standard deviation of white noise.
        let w_white = w_white || (has("disturbance") && w.is_none());
        let v_white = v_white || (has("noise") && v.is_none());
        Ok(Plan {
            n,
            np,
            m,
            p,
            k: d.k.clone(),
            phi: d.phi.clone(),
            base: Point {
                g: 0,
                k: Sel::Base,
                phi: Sel::Base,
                od: sc.options.observer_delay,
                id: sc.options.input_delay,
                cd: sc.options.computation_delay,
                plant: 0,
                gain: 1.0,
                w: w_level,
                v: v_level,
                seed: sc.seed,
                law: 0,
            },
            surfaces,
            plants,
            f: observer_matrix(&d.a, &d.h, &d.c),
            a: row_major(&d.a),
            predictor: sc.options.predictor,
            b: row_major(&d.b),
            h: row_major(&d.h),
            xd: xd.to_vec(),
            reference,
            x0,
            xh0,
            u_max: sc.options.u_max.clone(),
            laws,
            bound: sc.options.divergence_bound,
            w,
            w_white,
            v,
            v_white,
            metrics,
            reaching,
            has_gain: has("input_gain"),
            grid,
        })
    }

    fn plant_rows(p: &Plant) -> PlantRows {
        PlantRows {
            a: row_major(&p.a),
            b: row_major(&p.b),
            c: row_major(&p.c),
        }
    }

    /// `(samples, white, level)` of a base signal.
    fn signal(arg: &str, s: &Exogenous, steps: usize, ch: usize) -> Result<(Option<Vec<f64>>, bool, f64)> {
        Ok(match s {
            Exogenous::None => (None, false, 0.0),
            Exogenous::Samples(a) => {
                validate::channel_samples(arg, a, steps, ch)?;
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
        self.grid.len
    }

    /// `false`: a grid has at least one point.
    pub fn is_empty(&self) -> bool {
        self.grid.len == 0
    }

    /// The group lengths.
    pub fn shape(&self) -> &[usize] {
        &self.grid.shape
    }

    /// The metrics computed, in output order.
    pub fn metrics(&self) -> &MetricSet {
        &self.metrics
    }

    /// The surfaces that cannot be used, as `(row of the G axis, reason)`.
    pub fn failures(&self) -> Vec<(usize, String)> {
        self.surfaces.failures.clone()
    }

    /// The sliding gains `K_i` of point `pt` into `out` (`m` values).
    pub(super) fn k_of(&self, pt: &Point, out: &mut [f64]) {
        self.sel(pt.k, &self.k, "K", out)
    }

    /// The boundary layers `φ_i` of point `pt` into `out` (`m` values).
    pub(super) fn phi_of(&self, pt: &Point, out: &mut [f64]) {
        self.sel(pt.phi, &self.phi, "phi", out)
    }

    fn sel(&self, s: Sel, base: &[f64], key: &str, out: &mut [f64]) {
        match s {
            Sel::Base => out.copy_from_slice(base),
            Sel::Value(x) => out.fill(x),
            Sel::Row(i) => match self.grid.axis(key) {
                Some(Values::KPerInput { rows, .. } | Values::PhiPerInput { rows, .. }) => {
                    let m = self.m;
                    out.copy_from_slice(&rows[i * m..(i + 1) * m])
                }
                _ => unreachable!("a row of an axis that is not there"),
            },
        }
    }

    /// Number of inputs `m` and outputs `p`.
    pub fn io(&self) -> (usize, usize) {
        (self.m, self.p)
    }

    /// Point `p`'s parameters.
    pub(super) fn point(&self, p: usize) -> Point {
        self.grid.point(self.base, p)
    }
}
