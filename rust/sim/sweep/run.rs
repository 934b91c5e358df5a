//! Running a plan: any range of points, in parallel pieces, batched by delays into the kernel.

use rayon::prelude::*;

use super::grid::Point;
use super::plan::Plan;
use super::{FAILED, SUB_CHUNK};
use crate::error::{Error, Result};
use crate::sim::kernel::{run_batch, Batch, Common, Exo, Isa, LANES};
use crate::sim::step::LawCoefs;

impl Plan {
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
        if start.checked_add(count).is_none_or(|e| e > self.len()) {
            return Err(Error::shape(
                "start",
                format!(
                    "points {start}..{} leave the grid of {} points",
                    start.saturating_add(count),
                    self.len()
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
            m: self.m,
            p: self.p,
            f: &self.f,
            a: &self.a,
            predictor: self.predictor,
            b: &self.b,
            h: &self.h,
            xd: &self.xd,
            reference: &self.reference,
            x0: &self.x0,
            xh0: &self.xh0,
            u_max: self.u_max.as_deref(),
            law: LawCoefs::of(&self.laws[0]),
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
            reaching: self.reaching.as_ref(),
            plant: if self.plants.len() == 1 && !self.has_gain {
                let p = &self.plants[0];
                Some((&p.a, &p.b, &p.c))
            } else {
                None
            },
        }
    }

    /// One piece, serially: points sorted (stably) by their delays and law, then batches of [`LANES`] sharing
    /// them.
    fn run_piece(&self, first: usize, out: &mut [f64], div: &mut [i64], isa: Isa) {
        let m = self.metrics.len();
        let pts: Vec<Point> = (0..div.len()).map(|i| self.point(first + i)).collect();
        let mut order: Vec<usize> = Vec::with_capacity(pts.len());
        for (i, p) in pts.iter().enumerate() {
            if self.surfaces.failed(p.g) {
                div[i] = FAILED;
                out[i * m..(i + 1) * m].fill(f64::NAN);
            } else {
                order.push(i);
            }
        }
        let key = |p: &Point| (p.od, p.id, p.cd, p.law);
        order.sort_by_key(|&i| key(&pts[i]));
        let mut common = self.common();
        let mut bt = Batch::new(self.n, self.np, self.m, self.p);
        let mut ch = vec![0.0; self.m];
        let mut bout = vec![0.0; LANES * m];
        let mut bdiv = [0i64; LANES];
        let mut rest = &order[..];
        while !rest.is_empty() {
            let (od, id, cd, law) = key(&pts[rest[0]]);
            let same = rest
                .iter()
                .take(LANES)
                .take_while(|&&i| key(&pts[i]) == (od, id, cd, law))
                .count();
            common.law = LawCoefs::of(&self.laws[law]);
            let (lanes, tail) = rest.split_at(same);
            rest = tail;
            bt.observer_delay = od;
            bt.input_delay = id;
            bt.computation_delay = cd;
            for l in 0..LANES {
                // Unused lanes repeat the first point; their results are dropped.
                self.fill_lane(&mut bt, l, &pts[lanes[if l < lanes.len() { l } else { 0 }]], &mut ch);
            }
            run_batch(isa, &common, &bt, &mut bout, &mut bdiv);
            for (l, &i) in lanes.iter().enumerate() {
                out[i * m..(i + 1) * m].copy_from_slice(&bout[l * m..(l + 1) * m]);
                div[i] = bdiv[l];
            }
        }
    }

    fn fill_lane(&self, bt: &mut Batch, l: usize, p: &Point, ch: &mut [f64]) {
        let (g, gm, inv) = (self.surfaces.g(p.g), self.surfaces.gm(p.g), self.surfaces.inv_gb(p.g));
        for i in 0..self.m * self.n {
            bt.g[i][l] = g[i];
            bt.gm[i][l] = gm[i];
        }
        for (dst, &src) in bt.inv_gb.iter_mut().zip(inv) {
            dst[l] = src;
        }
        self.k_of(p, ch);
        for (dst, &src) in bt.k.iter_mut().zip(ch.iter()) {
            dst[l] = src;
        }
        self.phi_of(p, ch);
        for ((phi, inv), &c) in bt.phi.iter_mut().zip(bt.inv_phi.iter_mut()).zip(ch.iter()) {
            phi[l] = c;
            inv[l] = 1.0 / c;
        }
        let pl = &self.plants[p.plant];
        for (dst, &src) in bt.ap.iter_mut().zip(&pl.a) {
            dst[l] = src;
        }
        for (dst, &src) in bt.bp.iter_mut().zip(&pl.b) {
            dst[l] = p.gain * src;
        }
        for (dst, &src) in bt.cp.iter_mut().zip(&pl.c) {
            dst[l] = src;
        }
        bt.w_level[l] = p.w;
        bt.v_level[l] = p.v;
        bt.seed[l] = p.seed;
    }
}
