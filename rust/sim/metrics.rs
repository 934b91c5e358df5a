//! Performance metrics of one simulation, accumulated sample by sample in constant memory.
//!
//! With `e(k) = y(k) - r(k)`, `r(k) = C x_d(k)` the desired output of the design model and `y(k)` the
//! measurement (noise included), over the samples `k = 0, …, N-1`:
//!
//! | metric | definition |
//! |---|---|
//! | `ise` | `Σ e(k)²` |
//! | `iae` | `Σ |e(k)|` |
//! | `max_abs_e` | `max |e(k)|` |
//! | `final_abs_e` | `|e(N-1)|` |
//! | `settling_time` | `(k_s + 1) Ts`, `k_s` the last sample with `|y(k) - r_f| > 0.02 Δ`; 0 if none, ∞ if `k_s = N-1` |
//! | `overshoot` | `max(0, max σ (y(k) - r_f)) / |r_f - r(0)|` (a fraction of the step) |
//! | `max_abs_u` | `max |u(k)|` |
//! | `effort` | `Σ u(k)²` |
//! | `chattering` | `Σ_{k ≥ 1} |u(k) - u(k-1)|` |
//! | `reaching_step` | the first `k` with `|s(k)| ≤ φ`, ∞ if none |
//! | `in_layer` | the fraction of samples with `|s(k)| ≤ φ` |
//!
//! `r_f = r(N) = C x_d(N)` is the final desired output and `σ` the sign of the step `r_f - r(0)`; the settling
//! band is 2 % of the step `Δ = |r_f - r(0)|`. `settling_time` and `overshoot` need a step (`Δ > 0`): for a
//! regulation problem there is no scale to measure them against, and asking for them is an error. A diverged
//! simulation reports every metric as ∞.
//!
//! **Several inputs and outputs.** With `p` outputs and `m` inputs, `e(k)`, `y(k)`, `r(k)` have `p` entries and
//! `u(k)`, `s(k)` `m`: the sums (`ise`, `iae`, `effort`, `chattering`) add over the channels as well as over the
//! samples; the maxima (`max_abs_e`, `final_abs_e`, `max_abs_u`) take the largest over the channels; each output
//! has its own step `Δ_l = |r_l(N) - r_l(0)|`, final value and 2 % band, and `settling_time` and `overshoot`
//! (the largest fraction over the outputs) consider the outputs whose reference steps: `Δ_l >`
//! [`STEP_THRESHOLD`]` · max_j Δ_j` (at least one output must have `Δ_l > 0`). An output held at its value while
//! another steps keeps a residual drift of its desired trajectory (coupling through the plant: `Δ_l` of 10⁻⁵ to
//! 10⁻³ of the largest step for an LQ-generated `x_d` that has not quite settled); read as a step, that drift
//! would make the overshoot a large multiple of a near-zero step and keep the run "unsettled" to its end. Such an
//! output has no step to settle to or overshoot: it is left out (see [`Reference::stepping`]). `reaching_step`
//! and `in_layer` count a sample as inside the layer when every channel is (`|s_i| ≤ φ_i` for all `i`). For
//! `m = p = 1` these are the definitions above, with the same operations (a single output with `Δ > 0` always
//! steps).
//!
//! The accumulator works on several simulations side by side, lane by lane with the same operations, so one lane
//! of the batched kernel and [`trajectory_metrics`] of a recorded run give the same bits.

// The block loops index several arrays by sample (`for j in 0..len`), as the step loop writes them.
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};
use crate::sim::lanes::Lanes;

/// The fraction of the largest output step below which an output's reference is held rather than stepped:
/// output `l` steps when `|r_l(N) - r_l(0)| > STEP_THRESHOLD · max_j |r_j(N) - r_j(0)|`. It is the 2 % of the
/// settling band: a change smaller than the band the largest step settles into is not a step of its own.
pub const STEP_THRESHOLD: f64 = 0.02;

/// A metric of [`trajectory_metrics`] and of sweeps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Metric {
    /// `Σ e²`.
    Ise,
    /// `Σ |e|`.
    Iae,
    /// `max |e|`.
    MaxAbsE,
    /// `|e(N-1)|`.
    FinalAbsE,
    /// 2 % settling time in seconds.
    SettlingTime,
    /// Overshoot beyond the final desired output, a fraction of the step.
    Overshoot,
    /// `max |u|`.
    MaxAbsU,
    /// `Σ u²`.
    Effort,
    /// `Σ |Δu|`.
    Chattering,
    /// First sample inside the boundary layer.
    ReachingStep,
    /// Fraction of samples inside the boundary layer.
    InLayer,
}

impl Metric {
    /// Every metric, in the order of the table above.
    pub const ALL: [Metric; 11] = [
        Metric::Ise,
        Metric::Iae,
        Metric::MaxAbsE,
        Metric::FinalAbsE,
        Metric::SettlingTime,
        Metric::Overshoot,
        Metric::MaxAbsU,
        Metric::Effort,
        Metric::Chattering,
        Metric::ReachingStep,
        Metric::InLayer,
    ];

    /// The name used by the Python API.
    pub fn name(self) -> &'static str {
        match self {
            Metric::Ise => "ise",
            Metric::Iae => "iae",
            Metric::MaxAbsE => "max_abs_e",
            Metric::FinalAbsE => "final_abs_e",
            Metric::SettlingTime => "settling_time",
            Metric::Overshoot => "overshoot",
            Metric::MaxAbsU => "max_abs_u",
            Metric::Effort => "effort",
            Metric::Chattering => "chattering",
            Metric::ReachingStep => "reaching_step",
            Metric::InLayer => "in_layer",
        }
    }

    /// The metric called `name`.
    ///
    /// # Errors
    /// [`Error::Parameter`] naming `metrics` and listing the known names.
    pub fn from_name(name: &str) -> Result<Metric> {
        Metric::ALL.iter().copied().find(|m| m.name() == name).ok_or_else(|| {
            let known: Vec<&str> = Metric::ALL.iter().map(|m| m.name()).collect();
            Error::parameter(
                "metrics",
                format!("unknown metric {name:?}; known: {}", known.join(", ")),
            )
        })
    }

    fn bit(self) -> u32 {
        1 << (self as u32)
    }
}

/// The metrics asked for, in the caller's order.
#[derive(Clone, Debug)]
pub struct MetricSet {
    list: Vec<Metric>,
    mask: u32,
}

impl MetricSet {
    /// The set of `list`, kept in order.
    ///
    /// # Errors
    /// [`Error::Parameter`] for an empty list or a repeated metric.
    pub fn new(list: &[Metric]) -> Result<Self> {
        if list.is_empty() {
            return Err(Error::parameter("metrics", "at least one metric is needed"));
        }
        let mut mask = 0;
        for m in list {
            if mask & m.bit() != 0 {
                return Err(Error::parameter("metrics", format!("{:?} is listed twice", m.name())));
            }
            mask |= m.bit();
        }
        Ok(MetricSet {
            list: list.to_vec(),
            mask,
        })
    }

    /// The metrics, in order.
    pub fn list(&self) -> &[Metric] {
        &self.list
    }

    /// Number of metrics.
    pub fn len(&self) -> usize {
        self.list.len()
    }

    /// Always `false`: a set holds at least one metric.
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    #[inline(always)]
    fn has(&self, m: Metric) -> bool {
        self.mask & m.bit() != 0
    }
}

/// What the metrics need to know of the reference: `r(k) = C x_d(k)` for `k = 0, …, N` (`p` values each,
/// row-major), and `Ts`.
#[derive(Clone, Debug)]
pub struct Reference {
    /// `r(k)`, `N + 1` rows of `outputs` values.
    pub r: Vec<f64>,
    /// Sampling period (for `settling_time`).
    pub ts: f64,
    /// Number of outputs `p`.
    pub outputs: usize,
}

impl Reference {
    /// `r(k) = C x_d(k)` from the row-major `x_d` (`N + 1` rows of `n`) and `C` (`p x n`, row-major `c`), each
    /// entry summed left to right.
    pub fn new(c: &[f64], outputs: usize, xd: &[f64], ts: f64) -> Self {
        let n = c.len() / outputs;
        let r = xd
            .chunks_exact(n)
            .flat_map(|row| c.chunks_exact(n).map(move |cl| crate::numeric::dot(cl, row)))
            .collect();
        Reference { r, ts, outputs }
    }

    /// The single-output reference of the values `r(k)`.
    pub fn single(r: Vec<f64>, ts: f64) -> Self {
        Reference { r, ts, outputs: 1 }
    }

    /// Number of samples `N`.
    pub fn steps(&self) -> usize {
        self.r.len() / self.outputs - 1
    }

    fn final_value(&self, l: usize) -> f64 {
        self.r[self.r.len() - self.outputs + l]
    }

    fn step_size(&self, l: usize) -> f64 {
        self.final_value(l) - self.r[l]
    }

    fn any_step(&self) -> bool {
        (0..self.outputs).any(|l| self.step_size(l) != 0.0)
    }

    /// Per output, whether its reference steps: `|Δ_l| > STEP_THRESHOLD · max_j |Δ_j|`, `Δ_l = r_l(N) - r_l(0)`
    /// (see [`STEP_THRESHOLD`]). `settling_time` and `overshoot` consider these outputs only. One output steps
    /// when `Δ ≠ 0`; no output steps when every `Δ_l = 0`.
    pub fn stepping(&self) -> Vec<bool> {
        let delta: Vec<f64> = (0..self.outputs).map(|l| self.step_size(l).abs()).collect();
        let largest = delta.iter().copied().fold(0.0, f64::max);
        delta
            .iter()
            .map(|d| *d > 0.0 && *d > STEP_THRESHOLD * largest)
            .collect()
    }

    /// Checks that the metrics can be computed for this reference.
    ///
    /// # Errors
    /// [`Error::Parameter`] for `settling_time` or `overshoot` of a reference without a step (in any output), or
    /// a non-positive `Ts` with `settling_time`.
    pub fn check(&self, set: &MetricSet) -> Result<()> {
        for m in [Metric::SettlingTime, Metric::Overshoot] {
            if set.has(m) && !self.any_step() {
                let what = if self.outputs == 1 {
                    "C xd(N) equals C xd(0)".to_string()
                } else {
                    format!("C xd(N) equals C xd(0) in each of the {} outputs", self.outputs)
                };
                return Err(Error::parameter(
                    "metrics",
                    format!("{} needs a reference with a step: {what}", m.name()),
                ));
            }
        }
        if set.has(Metric::SettlingTime) && !(self.ts.is_finite() && self.ts > 0.0) {
            return Err(Error::parameter(
                "Ts",
                format!("settling_time needs a positive sampling period, got {}", self.ts),
            ));
        }
        Ok(())
    }
}

/// Running metrics of [`Lanes::W`] simulations side by side (one with `f64`), with the same operations on
/// every lane type, so one lane of a sweep's vector and [`trajectory_metrics`] of a recorded run give the same
/// bits. Sums of squares are fused (`fma(e, e, Σ)`); maxima use [`Lanes::max`].
#[derive(Clone)]
pub(crate) struct Acc<V> {
    ise: V,
    iae: V,
    max_e: V,
    final_e: V,
    last_out: V,
    /// Per output.
    over: Vec<V>,
    max_u: V,
    effort: V,
    chatter: V,
    /// Per input.
    u_prev: Vec<V>,
    reach: V,
    in_layer: V,
    /// Per output: `r_f`, `σ`, the band, and whether it has a step.
    rf: Vec<f64>,
    sigma: Vec<f64>,
    step_band: Vec<f64>,
    stepping: Vec<bool>,
    p: usize,
    m: usize,
    steps: usize,
}

impl<V: Lanes> Acc<V> {
    #[inline(always)]
    pub(crate) fn new(rf: &Reference, m: usize) -> Self {
        let z = V::splat(0.0);
        let p = rf.outputs;
        let delta: Vec<f64> = (0..p).map(|l| rf.step_size(l)).collect();
        Acc {
            ise: z,
            iae: z,
            max_e: z,
            final_e: z,
            last_out: V::splat(-1.0),
            over: vec![z; p],
            max_u: z,
            effort: z,
            chatter: z,
            u_prev: vec![z; m],
            reach: V::splat(f64::INFINITY),
            in_layer: z,
            rf: (0..p).map(|l| rf.final_value(l)).collect(),
            sigma: delta.iter().map(|d| if *d < 0.0 { -1.0 } else { 1.0 }).collect(),
            step_band: delta.iter().map(|d| 0.02 * d.abs()).collect(),
            // One output: whatever its step (the reference check refuses a missing one); several: those whose
            // step is above STEP_THRESHOLD of the largest.
            stepping: if p == 1 { vec![true] } else { rf.stepping() },
            p,
            m,
            steps: rf.steps(),
        }
    }

    /// Adds the samples `k0, k0 + 1, …` (as many as `u` holds rows; `r[j p + l] = r_l(k0 + j)`) of every lane,
    /// one metric at a time: the step loop only stores `y`, `u`, `s` (`p`, `m`, `m` values a sample), and the
    /// branches on the metric set are taken once per block, not once per sample. `phi` holds `φ_i` per input.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn push(&mut self, set: &MetricSet, k0: usize, r: &[f64], y: &[V], u: &[V], s: &[V], phi: &[V]) {
        let (p, m) = (self.p, self.m);
        let len = u.len() / m;
        let (r, y, u, s) = (&r[..len * p], &y[..len * p], &u[..len * m], &s[..len * m]);
        let e = |i: usize| y[i].sub(V::splat(r[i]));
        if set.has(Metric::Ise) {
            for i in 0..len * p {
                let ei = e(i);
                self.ise = ei.fma(ei, self.ise);
            }
        }
        if set.has(Metric::Iae) {
            for i in 0..len * p {
                self.iae = self.iae.add(e(i).abs());
            }
        }
        if set.has(Metric::MaxAbsE) {
            for i in 0..len * p {
                self.max_e = e(i).abs().max(self.max_e);
            }
        }
        if set.has(Metric::FinalAbsE) && k0 + len == self.steps {
            let last = (len - 1) * p;
            self.final_e = e(last).abs();
            for l in 1..p {
                self.final_e = e(last + l).abs().max(self.final_e);
            }
        }
        if set.has(Metric::SettlingTime) {
            for j in 0..len {
                for l in 0..p {
                    if !self.stepping[l] {
                        continue;
                    }
                    let out = y[j * p + l]
                        .sub(V::splat(self.rf[l]))
                        .abs()
                        .gt(V::splat(self.step_band[l]));
                    self.last_out = V::select(out, V::splat((k0 + j) as f64), self.last_out);
                }
            }
        }
        if set.has(Metric::Overshoot) {
            for l in 0..p {
                let (sigma, rfl) = (V::splat(self.sigma[l]), V::splat(self.rf[l]));
                let mut over = self.over[l];
                for j in 0..len {
                    over = sigma.mul(y[j * p + l].sub(rfl)).max(over);
                }
                self.over[l] = over;
            }
        }
        if set.has(Metric::MaxAbsU) {
            for i in 0..len * m {
                self.max_u = u[i].abs().max(self.max_u);
            }
        }
        if set.has(Metric::Effort) {
            for i in 0..len * m {
                self.effort = u[i].fma(u[i], self.effort);
            }
        }
        if set.has(Metric::Chattering) {
            for j in 0..len {
                for c in 0..m {
                    let ui = u[j * m + c];
                    if k0 + j >= 1 {
                        self.chatter = self.chatter.add(ui.sub(self.u_prev[c]).abs());
                    }
                    self.u_prev[c] = ui;
                }
            }
        }
        if set.has(Metric::ReachingStep) || set.has(Metric::InLayer) {
            let reaching = set.has(Metric::ReachingStep);
            let layer = set.has(Metric::InLayer);
            for j in 0..len {
                let mut inside = s[j * m].abs().le(phi[0]);
                for c in 1..m {
                    inside = V::and(inside, s[j * m + c].abs().le(phi[c]));
                }
                if reaching {
                    let first = V::and(inside, self.reach.gt(V::splat(f64::MAX)));
                    self.reach = V::select(first, V::splat((k0 + j) as f64), self.reach);
                }
                if layer {
                    self.in_layer = self.in_layer.add(V::select(inside, V::splat(1.0), V::splat(0.0)));
                }
            }
        }
    }

    /// The metrics of every lane after `steps` samples: lane `l` into `out[l * m .. (l + 1) * m]` (`m` metrics,
    /// in the set's order), ∞ where `diverged` has bit `l` set.
    pub(crate) fn finish(&self, set: &MetricSet, rf: &Reference, diverged: u32, out: &mut [f64]) {
        let w = V::W;
        let lanes = |v: V| {
            let mut a = [0.0; crate::sim::lanes::WIDEST];
            v.store(&mut a[..w]);
            a
        };
        let fields = [
            lanes(self.ise),
            lanes(self.iae),
            lanes(self.max_e),
            lanes(self.final_e),
            lanes(self.last_out),
            lanes(self.max_u),
            lanes(self.effort),
            lanes(self.chatter),
            lanes(self.reach),
            lanes(self.in_layer),
        ];
        let over: Vec<_> = self.over.iter().map(|v| lanes(*v)).collect();
        let [ise, iae, max_e, final_e, last_out, max_u, effort, chatter, reach, in_layer] = fields;
        let steps = rf.steps();
        let nm = set.len();
        for l in 0..w {
            let lane_out = &mut out[l * nm..(l + 1) * nm];
            for (o, metric) in lane_out.iter_mut().zip(set.list()) {
                *o = if diverged >> l & 1 == 1 {
                    f64::INFINITY
                } else {
                    match metric {
                        Metric::Ise => ise[l],
                        Metric::Iae => iae[l],
                        Metric::MaxAbsE => max_e[l],
                        Metric::FinalAbsE => final_e[l],
                        Metric::SettlingTime => {
                            if last_out[l] == (steps - 1) as f64 {
                                f64::INFINITY
                            } else {
                                (last_out[l] + 1.0) * rf.ts
                            }
                        }
                        Metric::Overshoot if self.p == 1 => over[0][l] / rf.step_size(0).abs(),
                        Metric::Overshoot => {
                            let mut worst = f64::NEG_INFINITY;
                            for (c, ov) in over.iter().enumerate() {
                                if self.stepping[c] {
                                    worst = worst.max(ov[l] / rf.step_size(c).abs());
                                }
                            }
                            worst
                        }
                        Metric::MaxAbsU => max_u[l],
                        Metric::Effort => effort[l],
                        Metric::Chattering => chatter[l],
                        Metric::ReachingStep => reach[l],
                        Metric::InLayer => in_layer[l] / steps as f64,
                    }
                };
            }
        }
    }
}

/// The metrics of a recorded run (`y`, `u`, `s` of its `len` samples: `len x p`, `len x m`, `len x m`
/// row-major, `m = phi.len()`) against `rf`, in the set's order: the same numbers, bit for bit, as a sweep
/// computes for the same simulation.
///
/// # Errors
/// [`Error::Shape`] if the signals differ in length or are longer than the reference; those of
/// [`Reference::check`].
pub fn trajectory_metrics(
    set: &MetricSet,
    rf: &Reference,
    y: &[f64],
    u: &[f64],
    s: &[f64],
    phi: &[f64],
    diverged: bool,
) -> Result<Vec<f64>> {
    rf.check(set)?;
    let steps = rf.steps();
    let (m, p) = (phi.len().max(1), rf.outputs);
    if y.len() / p != u.len() / m || s.len() != u.len() || !y.len().is_multiple_of(p) || !u.len().is_multiple_of(m) {
        return Err(Error::shape(
            "trajectory",
            format!(
                "y, u and s differ in length ({}, {}, {} values for {p} outputs and {m} inputs)",
                y.len(),
                u.len(),
                s.len()
            ),
        ));
    }
    let len = u.len() / m;
    if (!diverged && len != steps) || len > steps {
        return Err(Error::shape(
            "trajectory",
            format!("has {len} samples; the reference has {steps}"),
        ));
    }
    let mut acc = Acc::<f64>::new(rf, m);
    acc.push(set, 0, &rf.r, y, u, s, phi);
    let mut out = vec![0.0; set.len()];
    acc.finish(set, rf, diverged as u32, &mut out);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all() -> MetricSet {
        MetricSet::new(&Metric::ALL).unwrap()
    }

    #[test]
    fn definitions_on_a_hand_made_run() {
        // r = 0, 0.5, 1, 1 (N = 3); y = 0, 0.8, 1.1; u = 1, -1, 0.5; s = 3, 0.5, -0.2; phi = 1.
        let rf = Reference::single(vec![0.0, 0.5, 1.0, 1.0], 0.1);
        let m = trajectory_metrics(
            &all(),
            &rf,
            &[0.0, 0.8, 1.1],
            &[1.0, -1.0, 0.5],
            &[3.0, 0.5, -0.2],
            &[1.0],
            false,
        )
        .unwrap();
        let e: [f64; 3] = [0.0, 0.3, 0.1];
        let want = [
            e.iter().map(|v| v * v).sum::<f64>(),
            0.4,
            0.3,
            0.1,
            f64::INFINITY, // |y(2) - 1| = 0.1 > 0.02: still outside the band at the last sample
            0.1,
            1.0,
            2.25,
            3.5,
            1.0,
            2.0 / 3.0,
        ];
        for (i, (got, w)) in m.iter().zip(want).enumerate() {
            assert!(
                *got == w || (got - w).abs() < 1e-15,
                "{}: {got} vs {w}",
                Metric::ALL[i].name()
            );
        }
        // Settled from sample 2 on when y(2) is inside the band.
        let m = trajectory_metrics(&all(), &rf, &[0.0, 0.8, 1.01], &[0.0; 3], &[0.0; 3], &[1.0], false).unwrap();
        assert!((m[4] - 0.2).abs() < 1e-15, "{}", m[4]);
    }

    #[test]
    fn settling_and_overshoot_need_a_step() {
        let rf = Reference::single(vec![0.0; 5], 1.0);
        for m in [Metric::SettlingTime, Metric::Overshoot] {
            let set = MetricSet::new(&[m]).unwrap();
            let e = trajectory_metrics(&set, &rf, &[0.0; 4], &[0.0; 4], &[0.0; 4], &[1.0], false).unwrap_err();
            assert!(
                e.to_string()
                    .starts_with(&format!("metrics: {} needs a reference with a step", m.name())),
                "{e}"
            );
        }
    }

    #[test]
    fn a_held_output_with_a_small_drift_has_no_step() {
        // Two outputs, N = 3: r_0 steps 0 -> 1; r_1 is held at 0 but drifts to 1e-5 (0.001 % of the largest
        // step), r(k) row-major.
        let r = vec![0.0, 0.0, 0.5, 0.0, 1.0, 0.0, 1.0, 1e-5];
        let rf = Reference { r, ts: 0.1, outputs: 2 };
        assert_eq!(rf.stepping(), vec![true, false]);
        // y_0 = 0, 0.9, 1.01 (overshoot 0.01, settled from sample 2 on), y_1 = 0, 0.3, 0: the held output is
        // outside a 2 % band of its drift at every sample and 0.3 above it, which a step of 1e-5 would read
        // as a 30 000-fold overshoot and a run that never settles.
        let y = [0.0, 0.0, 0.9, 0.3, 1.01, 0.0];
        let set = MetricSet::new(&[Metric::SettlingTime, Metric::Overshoot]).unwrap();
        let got = trajectory_metrics(&set, &rf, &y, &[0.0; 6], &[0.0; 6], &[1.0, 1.0], false).unwrap();
        assert!((got[0] - 0.2).abs() < 1e-15 && (got[1] - 0.01).abs() < 1e-15, "{got:?}");
        // Above the threshold (3 % of the largest step) the second output steps and counts.
        let rf = Reference {
            r: vec![0.0, 0.0, 0.5, 0.0, 1.0, 0.0, 1.0, 0.03],
            ts: 0.1,
            outputs: 2,
        };
        assert_eq!(rf.stepping(), vec![true, true]);
        let got = trajectory_metrics(&set, &rf, &y, &[0.0; 6], &[0.0; 6], &[1.0, 1.0], false).unwrap();
        assert!(
            got[0] == f64::INFINITY && (got[1] - 0.27 / 0.03).abs() < 1e-12,
            "{got:?}"
        );
        // The threshold is relative: the same drift beside a step of 1e-6 is a step.
        let rf = Reference {
            r: vec![0.0, 0.0, 1e-6, 1e-5],
            ts: 0.1,
            outputs: 2,
        };
        assert_eq!(rf.stepping(), vec![true, true]);
        // No step at all: nothing steps, and the check refuses settling_time.
        let rf = Reference {
            r: vec![1.0, 2.0, 1.0, 2.0],
            ts: 0.1,
            outputs: 2,
        };
        assert_eq!(rf.stepping(), vec![false, false]);
        assert!(rf.check(&set).is_err());
        // One output: any nonzero step.
        assert_eq!(Reference::single(vec![0.0, 1e-300], 0.1).stepping(), vec![true]);
        assert_eq!(Reference::single(vec![2.0, 2.0], 0.1).stepping(), vec![false]);
    }

    #[test]
    fn diverged_runs_report_infinity_and_names_are_checked() {
        let rf = Reference::single(vec![0.0, 1.0, 1.0], 1.0);
        let m = trajectory_metrics(&all(), &rf, &[0.0], &[1.0], &[0.0], &[1.0], true).unwrap();
        assert!(m.iter().all(|v| *v == f64::INFINITY));
        assert!(Metric::from_name("ise").is_ok());
        let e = Metric::from_name("ISE").unwrap_err().to_string();
        assert!(e.starts_with("metrics: unknown metric \"ISE\"; known: ise, iae"), "{e}");
        assert!(MetricSet::new(&[Metric::Ise, Metric::Ise]).is_err());
        assert!(MetricSet::new(&[]).is_err());
    }
}
