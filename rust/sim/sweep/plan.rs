//! A validated sweep: the base scenario checked once, the grid's surfaces and plants prepared.

use rayon::prelude::*;

use super::grid::{Grid, Point, Values};
use crate::error::{Error, Result};
use crate::sim::metrics::{MetricSet, Reference};
use crate::sim::scenario::{Exogenous, Scenario};
use crate::sim::step::{law_row_into, observer_matrix, row_major, Design, Plant};
use crate::validate;

/// The surfaces with what the law needs of them (`G`, `G (I - A)`, `G B`), or why one cannot be used. Flat
/// arrays, `n` values per surface (a million surfaces cost no allocation each); an unusable surface has a NaN
/// `G B` and its reason in the sparse list `failures`.
#[derive(Clone, Debug, Default)]
pub(super) struct Surfaces {
    pub n: usize,
    pub g: Vec<f64>,
    pub gm: Vec<f64>,
    pub gb: Vec<f64>,
    pub failures: Vec<(usize, String)>,
}

impl Surfaces {
    /// The surfaces `rows` (taken over: the grid's copy is the plan's).
    fn new(d: &Design, rows: Vec<f64>) -> Self {
        let n = d.a.nrows();
        let m = rows.len() / n;
        let mut gm = vec![f64::NAN; rows.len()];
        // In parallel: a million surfaces are a noticeable part of a short sweep otherwise.
        let checked: Vec<std::result::Result<f64, String>> = rows
            .par_chunks(n)
            .zip(gm.par_chunks_mut(n))
            .map(|(g, gm)| {
                if !g.iter().all(|v| v.is_finite()) {
                    return Err("the surface has non-finite entries (its design failed)".to_string());
                }
                let gb = match validate::surface_gb(g, d.b.as_slice()) {
                    Ok(gb) => gb,
                    Err(Error::Surface { detail }) => return Err(detail),
                    Err(e) => return Err(e.to_string()),
                };
                law_row_into(&d.a, g, gm);
                Ok(gb)
            })
            .collect();
        debug_assert_eq!(checked.len(), m);
        let mut failures = Vec::new();
        let gb = checked
            .into_iter()
            .enumerate()
            .map(|(i, r)| {
                r.unwrap_or_else(|why| {
                    failures.push((i, why));
                    f64::NAN
                })
            })
            .collect();
        Surfaces {
            n,
            g: rows,
            gm,
            gb,
            failures,
        }
    }

    pub(super) fn len(&self) -> usize {
        self.gb.len()
    }

    pub(super) fn g(&self, i: usize) -> &[f64] {
        &self.g[i * self.n..(i + 1) * self.n]
    }

    pub(super) fn gm(&self, i: usize) -> &[f64] {
        &self.gm[i * self.n..(i + 1) * self.n]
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
    pub(super) u_max: Option<f64>,
    pub(super) bound: f64,
    pub(super) w: Option<Vec<f64>>,
    pub(super) w_white: bool,
    pub(super) v: Option<Vec<f64>>,
    pub(super) v_white: bool,
    pub(super) metrics: MetricSet,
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
    /// grid of more than `2⁶²` points; [`Reference::check`].
    pub fn new(sc: &Scenario, groups: Vec<Vec<Values>>, metrics: MetricSet) -> Result<Self> {
        let d = &sc.design;
        let n = d.validate()?;
        sc.plant.validate()?;
        let (xd, steps) = sc.desired_states()?;
        sc.options.validate()?;
        let reference = Reference::new(d.c.as_slice(), xd, sc.ts);
        reference.check(&metrics)?;
        let mut grid = Grid::new(groups, n, sc)?;
        let surfaces = match grid.take_surfaces() {
            Some(rows) => Surfaces::new(d, rows),
            None => Surfaces::new(d, d.g.as_slice().to_vec()),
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
        let np = plants[0].b.len();
        // x0 takes its order from the plant axis, if there is one.
        let (x0, xh0) = sc.initial_states(np)?;
        let (w, w_white, w_level) = Self::signal("disturbance", &sc.disturbance, steps)?;
        let (v, v_white, v_level) = Self::signal("noise", &sc.noise, steps)?;
        let has = |k: &str| grid.has(k);
        // With a level axis and no base signal, the level is the standard deviation of white noise.
        let w_white = w_white || (has("disturbance") && w.is_none());
        let v_white = v_white || (has("noise") && v.is_none());
        Ok(Plan {
            n,
            np,
            base: Point {
                g: 0,
                k: d.k,
                phi: d.phi,
                od: sc.options.observer_delay,
                id: sc.options.input_delay,
                cd: sc.options.computation_delay,
                plant: 0,
                gain: 1.0,
                w: w_level,
                v: v_level,
                seed: sc.seed,
            },
            surfaces,
            plants,
            f: observer_matrix(&d.a, &d.h, &d.c),
            a: crate::sim::step::row_major(&d.a),
            predictor: sc.options.predictor,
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
            grid,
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

    /// Point `p`'s parameters.
    pub(super) fn point(&self, p: usize) -> Point {
        self.grid.point(self.base, p)
    }
}
