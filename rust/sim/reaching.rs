//! Metrics of the reaching phase and of chattering, for comparing switching laws, accumulated sample by sample
//! in constant memory.
//!
//! Over the samples `k = 0, …, N-1` of a run, per input channel `i` (the sliding variable `s_i` and the control
//! `u_i`):
//!
//! | metric | definition |
//! |---|---|
//! | `settled_step` | the first sample `k_σ` from which `|s_i(k)| <= w_i` for every later sample (`k_σ = 0` if every sample is inside; `∞` if `|s_i(N-1)| > w_i`) |
//! | `tail_band` | `max |s_i(k)|` over the tail `k >= k_t` of the run: the band the run has settled into |
//! | `hf_energy` | `T Σ_k h_i(k)²`, `h_i` the control `u_i` passed through a second-order Butterworth high-pass with corner `f_c` |
//!
//! `w_i` is a stated width (the boundary layer `φ_i` by default in the bindings), `k_t = ⌊(1 - τ) N⌋` the first
//! sample of the tail, a fraction `τ` of the run (one half by default). A diverged run reports every metric as
//! `∞`.
//!
//! **The high-pass filter.** The bilinear transform of the analogue Butterworth prototype, pre-warped so that the
//! corner lands at `f_c` (`0 < f_c < 1/(2T)`): with `c = tan(π f_c T)` and `ν = 1/(1 + √2 c + c²)`,
//!
//! ```text
//! H(z) = ν (1 - 2 z⁻¹ + z⁻²) / (1 + a₁ z⁻¹ + a₂ z⁻²),   a₁ = 2 (c² - 1) ν,   a₂ = (1 - √2 c + c²) ν,
//! ```
//!
//! run in the transposed direct form II, `h = b₀ u + z₁`, `z₁ ← b₁ u - a₁ h + z₂`, `z₂ ← b₂ u - a₂ h`
//! (`b₀ = b₂ = ν`, `b₁ = -2ν`), with plain multiplications and additions (no fused multiply-add, so that a NumPy
//! transcription gives the same bits). It starts in the steady state of the constant input `u_i(0)`
//! (`z₁ = -(b₀ u(0))`, `z₂ = b₂ u(0)`, so `h(0) = 0` exactly): a control that starts away from zero is not
//! counted as a step, and a constant control has no high-frequency energy. Its gain is `1/√2` at `f_c`, falls as
//! `(f/f_c)²` below and tends to 1 above; a control that switches sign every sample (the Nyquist frequency
//! `1/(2T)`) passes unattenuated.
//!
//! The accumulator works on several simulations side by side, lane by lane with the same operations, so that one
//! lane of a vector and the scalar type give the same bits; it takes the samples block by block (the sweep
//! kernel's blocks, after any rewind of the block, [`crate::sim::metrics`]) or a recorded run at once, with the
//! same bits. [`ReachingOptions`] holds the parameters as a caller states them, each with its default.

use crate::error::{Error, Result};
use crate::sim::lanes::Lanes;
use crate::sim::scenario::{Exogenous, Scenario};

/// The names of the metrics of this module, in the order of [`reaching_metrics`]'s values.
pub const REACHING_METRICS: [&str; 3] = ["settled_step", "tail_band", "hf_energy"];

/// The second-order Butterworth high-pass of [`crate::sim::reaching`] (coefficients of the transposed direct
/// form II).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HighPass {
    /// `b₀ = b₂ = ν`.
    pub b0: f64,
    /// `b₁ = -2ν`.
    pub b1: f64,
    /// `a₁ = 2 (c² - 1) ν`.
    pub a1: f64,
    /// `a₂ = (1 - √2 c + c²) ν`.
    pub a2: f64,
}

impl HighPass {
    /// The high-pass with corner `cutoff` (Hz) at the sampling period `ts` (s).
    ///
    /// # Errors
    /// [`Error::Parameter`] naming `cutoff` unless `0 < cutoff < 1/(2 ts)` (finite), or `ts` unless it is finite
    /// and positive.
    pub fn butterworth(cutoff: f64, ts: f64) -> Result<Self> {
        if !(ts.is_finite() && ts > 0.0) {
            return Err(Error::parameter("ts", format!("must be finite and > 0, got {ts}")));
        }
        let nyquist = 0.5 / ts;
        if !(cutoff.is_finite() && cutoff > 0.0 && cutoff < nyquist) {
            return Err(Error::parameter(
                "cutoff",
                format!("the high-pass corner must lie in (0, 1/(2 Ts)) = (0, {nyquist}) Hz, got {cutoff}"),
            ));
        }
        let c = (std::f64::consts::PI * cutoff * ts).tan();
        let r2 = std::f64::consts::SQRT_2;
        let nu = 1.0 / (1.0 + r2 * c + c * c);
        Ok(HighPass {
            b0: nu,
            b1: -2.0 * nu,
            a1: 2.0 * (c * c - 1.0) * nu,
            a2: (1.0 - r2 * c + c * c) * nu,
        })
    }
}

/// What the metrics of this module need besides the signals.
#[derive(Clone, Debug)]
pub struct ReachingParams {
    /// `w_i`, one per input: the width `settled_step` measures against.
    pub width: Vec<f64>,
    /// `k_t`, the first sample of the tail that `tail_band` covers.
    pub tail_start: usize,
    /// The high-pass of `hf_energy`.
    pub high_pass: HighPass,
    /// The sampling period `T` (s).
    pub ts: f64,
}

impl ReachingParams {
    /// The parameters for runs of `steps` samples: widths `width` (one per input), the tail a fraction `tail`
    /// of the run, the high-pass corner `cutoff` (Hz) at the sampling period `ts`.
    ///
    /// # Errors
    /// [`Error::Parameter`] naming `width` (an entry not finite or not `> 0`), `tail` (outside `(0, 1]`), `cutoff`
    /// or `ts` (see [`HighPass::butterworth`]), or `steps` (zero).
    pub fn new(width: &[f64], tail: f64, cutoff: f64, ts: f64, steps: usize) -> Result<Self> {
        if width.is_empty() {
            return Err(Error::parameter("width", "needs one entry per input, got none"));
        }
        if let Some((i, w)) = width.iter().enumerate().find(|(_, w)| !(w.is_finite() && **w > 0.0)) {
            return Err(Error::parameter(
                "width",
                format!("entry {i} must be finite and > 0, got {w}"),
            ));
        }
        if !(tail > 0.0 && tail <= 1.0) {
            return Err(Error::parameter(
                "tail",
                format!("the fraction of the run the band covers must lie in (0, 1], got {tail}"),
            ));
        }
        if steps == 0 {
            return Err(Error::parameter("steps", "a run needs at least one sample"));
        }
        let high_pass = HighPass::butterworth(cutoff, ts)?;
        // ⌊(1 - τ) N⌋, at most N - 1: the tail holds at least the last sample.
        let tail_start = (((1.0 - tail) * steps as f64).floor() as usize).min(steps - 1);
        Ok(ReachingParams {
            width: width.to_vec(),
            tail_start,
            high_pass,
            ts,
        })
    }

    /// Number of inputs `m`.
    pub fn inputs(&self) -> usize {
        self.width.len()
    }
}

/// The defaults of the parameters of the metrics: the tail is one half of the run.
pub const DEFAULT_TAIL: f64 = 0.5;

/// The parameters of the metrics as a caller states them, each `None` for its default: the widths `w_i` (one per
/// input; default each run's boundary layer `φ_i`), the tail's fraction `τ` (default [`DEFAULT_TAIL`]) and the
/// high-pass corner `f_c` in Hz (default `1/(4 T)`, half the Nyquist frequency).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReachingOptions {
    /// `w_i`, one per input, or `None` for `φ_i`.
    pub width: Option<Vec<f64>>,
    /// `τ`, or `None` for [`DEFAULT_TAIL`].
    pub tail: Option<f64>,
    /// `f_c` (Hz), or `None` for `1/(4 T)`.
    pub cutoff: Option<f64>,
}

impl ReachingOptions {
    /// The parameters for runs of `steps` samples at the sampling period `ts` whose boundary layers are `phi`
    /// (one per input: the default widths).
    ///
    /// # Errors
    /// [`Error::Parameter`] naming `width` (not one entry per input), and those of [`ReachingParams::new`].
    pub fn params(&self, phi: &[f64], ts: f64, steps: usize) -> Result<ReachingParams> {
        let width = self.width.as_deref().unwrap_or(phi);
        if width.len() != phi.len() {
            return Err(Error::parameter(
                "width",
                format!("needs {} entries (one per input), got {}", phi.len(), width.len()),
            ));
        }
        let cutoff = self.cutoff.unwrap_or(0.25 / ts);
        ReachingParams::new(width, self.tail.unwrap_or(DEFAULT_TAIL), cutoff, ts, steps)
    }
}

/// Which of the metrics an accumulator computes: those of the sliding variable, of the control, or both.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Parts {
    /// `settled_step` and `tail_band` (of `s`).
    pub band: bool,
    /// `hf_energy` (of `u`).
    pub energy: bool,
}

impl Parts {
    /// All three.
    pub(crate) const ALL: Parts = Parts {
        band: true,
        energy: true,
    };
}

/// The running state of the metrics of one run per lane, `m` channels.
#[derive(Clone)]
pub(crate) struct ReachingAcc<V> {
    /// `k + 1` of the last sample with `|s_i(k)| > w_i` (0 while none), per channel.
    last_out: Vec<V>,
    /// `max |s_i(k)|` over the tail so far.
    tail_max: Vec<V>,
    /// The filter's state `z₁`, `z₂` and `Σ h²`.
    z1: Vec<V>,
    z2: Vec<V>,
    energy: Vec<V>,
    /// Samples pushed.
    len: usize,
}

impl<V: Lanes> ReachingAcc<V> {
    pub(crate) fn new(m: usize) -> Self {
        let zeros = || vec![V::splat(0.0); m];
        ReachingAcc {
            last_out: zeros(),
            tail_max: zeros(),
            z1: zeros(),
            z2: zeros(),
            energy: zeros(),
            len: 0,
        }
    }

    /// The samples `k0 = self.len, k0 + 1, …` of every lane (as many as `s` holds rows of `m`; `s` and `u`
    /// row-major, one value per channel and sample), `width` holding `w_i` per channel (a lane vector: each
    /// lane may have its own). `parts` says which metrics to accumulate: [`Parts::band`] those of `s`
    /// (`settled_step`, `tail_band`), [`Parts::energy`] that of `u` (`hf_energy`); the others stay as they were.
    ///
    /// Channel by channel, each accumulator sees the operations of one sample after another in sample order:
    /// the bits do not depend on how a run is cut into blocks.
    #[inline(always)]
    pub(crate) fn push_block(&mut self, p: &ReachingParams, parts: Parts, width: &[V], s: &[V], u: &[V]) {
        let m = p.inputs();
        let len = s.len() / m;
        debug_assert_eq!(u.len(), s.len());
        let k0 = self.len;
        if parts.band {
            // k >= k_t from sample `from` of the block on
            let from = p.tail_start.saturating_sub(k0).min(len);
            for i in 0..m {
                let w = width[i];
                let (mut last, mut tail) = (self.last_out[i], self.tail_max[i]);
                for j in 0..from {
                    let a = s[j * m + i].abs();
                    last = V::select(a.gt(w), V::splat((k0 + j + 1) as f64), last);
                }
                for j in from..len {
                    let a = s[j * m + i].abs();
                    last = V::select(a.gt(w), V::splat((k0 + j + 1) as f64), last);
                    tail = tail.max(a);
                }
                (self.last_out[i], self.tail_max[i]) = (last, tail);
            }
        }
        if parts.energy && len > 0 {
            let hp = p.high_pass;
            let (b0, b1, b2, a1, a2) = (
                V::splat(hp.b0),
                V::splat(hp.b1),
                V::splat(hp.b0),
                V::splat(hp.a1),
                V::splat(hp.a2),
            );
            for i in 0..m {
                let (mut z1, mut z2, mut energy) = (self.z1[i], self.z2[i], self.energy[i]);
                if k0 == 0 {
                    // the steady state of the constant input u(0): h(0) = 0 exactly
                    let x = u[i];
                    z1 = V::splat(0.0).sub(b0.mul(x));
                    z2 = b2.mul(x);
                }
                for j in 0..len {
                    let x = u[j * m + i];
                    let h = b0.mul(x).add(z1);
                    z1 = b1.mul(x).sub(a1.mul(h)).add(z2);
                    z2 = b2.mul(x).sub(a2.mul(h));
                    energy = energy.add(h.mul(h));
                }
                (self.z1[i], self.z2[i], self.energy[i]) = (z1, z2, energy);
            }
        }
        self.len += len;
    }

    /// The metrics, in the order of [`REACHING_METRICS`], each `m` values per lane: `out[j * m + i]` is metric
    /// `j` of channel `i`. A run that never left a width (`last_out = 0`) settled at 0; one still outside at
    /// its last sample reports `∞`.
    pub(crate) fn finish(&self, p: &ReachingParams, out: &mut [V]) {
        let m = p.inputs();
        let last = V::splat(self.len as f64);
        let inf = V::splat(f64::INFINITY);
        for i in 0..m {
            let l = self.last_out[i];
            // l == len: the last sample is outside (l <= len always)
            out[i] = V::select(last.le(l), inf, l);
            out[m + i] = self.tail_max[i];
            out[2 * m + i] = self.energy[i].mul(V::splat(p.ts));
        }
    }
}

/// The metrics of [`REACHING_METRICS`] of a recorded run: `s` and `u` (`len x m` row-major each, `len` the
/// samples recorded) under `p` (made for the run's full length), `m` values per metric (`out[j * m + i]`);
/// every value `∞` for a diverged run.
///
/// # Errors
/// [`Error::Shape`] naming `trajectory` if `s` and `u` differ in length or do not hold whole rows of `m`, or
/// hold no sample.
pub fn reaching_metrics(p: &ReachingParams, s: &[f64], u: &[f64], diverged: bool) -> Result<Vec<f64>> {
    let m = p.inputs();
    if s.len() != u.len() || !s.len().is_multiple_of(m) || s.is_empty() {
        return Err(Error::shape(
            "trajectory",
            format!(
                "s and u must hold the same whole rows of {m} values and at least one; got {} and {} values",
                s.len(),
                u.len()
            ),
        ));
    }
    let mut out = vec![0.0; 3 * m];
    if diverged {
        out.fill(f64::INFINITY);
        return Ok(out);
    }
    let mut acc = ReachingAcc::<f64>::new(m);
    acc.push_block(p, Parts::ALL, &p.width, s, u);
    acc.finish(p, &mut out);
    Ok(out)
}

/// How [`largest_disturbance`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Search {
    /// A feasible and an infeasible amplitude within the tolerance of each other (or the feasible one 0, when
    /// every positive amplitude down to the smallest `f64` is infeasible).
    Found,
    /// Every amplitude up to the cap kept the band inside the width.
    Unbounded,
    /// Even without the disturbance the band leaves the width (or the run diverges).
    NoneFeasible,
}

/// The result of [`largest_disturbance`].
#[derive(Clone, Debug)]
pub struct LargestDisturbance {
    /// The largest amplitude `a` found with the band inside the width (0 for [`Search::NoneFeasible`]).
    pub amplitude: f64,
    /// The smallest amplitude found with the band outside (or diverged); `∞` for [`Search::Unbounded`].
    pub infeasible: f64,
    /// `tail_band` of every input at `amplitude`.
    pub band: Vec<f64>,
    /// Simulations run.
    pub runs: usize,
    /// How the search ended.
    pub search: Search,
}

/// The largest amplitude `a` of the matched disturbance `w(k) = a · shape(k)` (`m` values a sample, row-major,
/// one row per sample of the scenario's run) for which the run stays bounded and its `tail_band` (see
/// [`crate::sim::reaching`]) stays within `width_i` on every input: doubling from `a = 1` (halving if 1 is
/// already outside, down to the smallest positive `f64`) to bracket the edge, then bisecting until the feasible and the infeasible amplitude are
/// within `rtol` of each other. The scenario's own disturbance is replaced; its other signals (noise, initial
/// states) are kept.
///
/// A band that grows with the amplitude has one edge, and it is found; for a loop whose band is not monotone in
/// the amplitude (a nonlinear law can lock into another cycle), the result is an edge between a feasible and an
/// infeasible amplitude, both reported.
///
/// # Errors
/// [`Error::Parameter`] naming `shape` (of another length than the run's, not finite, or zero), `rtol` (outside
/// `(0, 1)`), `max_amplitude` (not finite and positive), or those of [`ReachingParams::new`] and
/// [`Scenario::prepare`].
pub fn largest_disturbance(
    scenario: &Scenario,
    shape: &[f64],
    width: &[f64],
    tail: f64,
    rtol: f64,
    max_amplitude: f64,
) -> Result<LargestDisturbance> {
    let never = &mut || false;
    Ok(
        largest_disturbance_until(scenario, shape, width, tail, rtol, max_amplitude, never)?
            .expect("a search that is never stopped ends"),
    )
}

/// [`largest_disturbance`], asking `stop` before each simulation whether to give up (a caller's interruption):
/// `None` once `stop` has answered `true`.
///
/// # Errors
/// Those of [`largest_disturbance`].
pub fn largest_disturbance_until(
    scenario: &Scenario,
    shape: &[f64],
    width: &[f64],
    tail: f64,
    rtol: f64,
    max_amplitude: f64,
    stop: &mut dyn FnMut() -> bool,
) -> Result<Option<LargestDisturbance>> {
    let m = scenario.design.b.ncols();
    let rows = scenario
        .xd
        .as_ref()
        .map_or(0, |x| x.len() / scenario.design.a.nrows().max(1));
    let steps = rows.saturating_sub(1);
    if shape.len() != steps * m {
        return Err(Error::parameter(
            "shape",
            format!(
                "needs one row of {m} values per sample of the run ({steps} samples), got {} values",
                shape.len()
            ),
        ));
    }
    if let Some(i) = shape.iter().position(|x| !x.is_finite()) {
        return Err(Error::parameter("shape", format!("entry {i} is not finite")));
    }
    if shape.iter().all(|&x| x == 0.0) {
        return Err(Error::parameter("shape", "is zero: no amplitude changes the run"));
    }
    if !(rtol > 0.0 && rtol < 1.0) {
        return Err(Error::parameter("rtol", format!("must lie in (0, 1), got {rtol}")));
    }
    if !(max_amplitude.is_finite() && max_amplitude > 0.0) {
        return Err(Error::parameter(
            "max_amplitude",
            format!("must be finite and > 0, got {max_amplitude}"),
        ));
    }
    if width.len() != m {
        return Err(Error::parameter(
            "width",
            format!("needs {m} entries (one per input), got {}", width.len()),
        ));
    }
    let params = ReachingParams::new(width, tail, 0.25 / scenario.ts, scenario.ts, steps)?;
    let mut sc = scenario.clone();
    let mut runs = 0usize;
    // The band of every input at amplitude `a`, `None` if the run diverged; `Err(None)` if stopped.
    let mut band_at = |a: f64| -> std::result::Result<Option<Vec<f64>>, Option<Error>> {
        if stop() {
            return Err(None);
        }
        sc.disturbance = if a == 0.0 {
            Exogenous::None
        } else {
            Exogenous::Samples(shape.iter().map(|x| a * x).collect())
        };
        runs += 1;
        let tr = crate::sim::trajectory::simulate(&sc).map_err(Some)?;
        if tr.diverged_at.is_some() {
            return Ok(None);
        }
        let v = reaching_metrics(&params, &tr.s, &tr.u, false).map_err(Some)?;
        Ok(Some(v[m..2 * m].to_vec()))
    };
    // `?` on a trial: an error is returned, a stop ends the search with `None`.
    macro_rules! trial {
        ($a:expr) => {
            match band_at($a) {
                Ok(b) => b,
                Err(Some(e)) => return Err(e),
                Err(None) => return Ok(None),
            }
        };
    }
    let inside = |b: &Option<Vec<f64>>| b.as_ref().is_some_and(|b| b.iter().zip(width).all(|(x, w)| x <= w));
    let zero = trial!(0.0);
    if !inside(&zero) {
        return Ok(Some(LargestDisturbance {
            amplitude: 0.0,
            infeasible: 0.0,
            band: zero.unwrap_or_else(|| vec![f64::INFINITY; m]),
            runs,
            search: Search::NoneFeasible,
        }));
    }
    // Bracket: lo feasible, hi infeasible. Doubling from 1 while feasible (to the cap), else halving until
    // feasible (an edge below the smallest positive amplitude is reported as found at 0).
    let (mut lo, mut lo_band) = (0.0, zero.unwrap_or_default());
    let mut hi = f64::INFINITY;
    let mut a = 1.0f64.min(max_amplitude);
    let first = trial!(a);
    if inside(&first) {
        (lo, lo_band) = (a, first.unwrap_or_default());
        while a < max_amplitude {
            a = (2.0 * a).min(max_amplitude);
            let b = trial!(a);
            if inside(&b) {
                (lo, lo_band) = (a, b.unwrap_or_default());
            } else {
                hi = a;
                break;
            }
        }
    } else {
        hi = a;
        // down to the smallest positive amplitude (about 1075 halvings from 1): a shape of any scale has its edge
        // bracketed
        loop {
            a *= 0.5;
            if a == 0.0 {
                break;
            }
            let b = trial!(a);
            if inside(&b) {
                (lo, lo_band) = (a, b.unwrap_or_default());
                break;
            }
            hi = a;
        }
    }
    if lo == 0.0 {
        // infeasible down to the smallest positive amplitude: the edge is at zero
        return Ok(Some(LargestDisturbance {
            amplitude: 0.0,
            infeasible: hi,
            band: lo_band,
            runs,
            search: Search::Found,
        }));
    }
    if !hi.is_finite() {
        return Ok(Some(LargestDisturbance {
            amplitude: lo,
            infeasible: f64::INFINITY,
            band: lo_band,
            runs,
            search: Search::Unbounded,
        }));
    }
    // At most 200 halvings of the bracket (from a factor of 2, 2⁻²⁰⁰ is far below any rtol).
    for _ in 0..200 {
        if hi - lo <= rtol * hi {
            break;
        }
        let mid = 0.5 * (lo + hi);
        let b = trial!(mid);
        if inside(&b) {
            (lo, lo_band) = (mid, b.unwrap_or_default());
        } else {
            hi = mid;
        }
    }
    Ok(Some(LargestDisturbance {
        amplitude: lo,
        infeasible: hi,
        band: lo_band,
        runs,
        search: Search::Found,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(width: f64, steps: usize) -> ReachingParams {
        ReachingParams::new(&[width], 0.5, 5.0, 0.02, steps).unwrap()
    }

    #[test]
    fn settled_step_and_tail_band_on_a_hand_made_run() {
        // |s| = 3, 0.5, 2, 0.2, 0.1, 0.3 against w = 1: last outside at k = 2, settled from 3; tail k >= 3.
        let s = [3.0, -0.5, 2.0, 0.2, -0.1, 0.3];
        let v = reaching_metrics(&params(1.0, 6), &s, &[0.0; 6], false).unwrap();
        assert_eq!(v[0], 3.0);
        assert_eq!(v[1], 0.3);
        assert_eq!(v[2], 0.0); // a constant control has no high-frequency energy
                               // Never outside: settled at 0; outside at the end: infinite.
        assert_eq!(reaching_metrics(&params(5.0, 6), &s, &[0.0; 6], false).unwrap()[0], 0.0);
        let mut t = s;
        t[5] = 1.5;
        assert_eq!(
            reaching_metrics(&params(1.0, 6), &t, &[0.0; 6], false).unwrap()[0],
            f64::INFINITY
        );
    }

    #[test]
    fn a_constant_control_has_no_energy_and_a_sign_switching_one_passes() {
        let n = 400;
        let p = params(1.0, n);
        let v = reaching_metrics(&p, &vec![0.0; n], &vec![2.5; n], false).unwrap();
        assert_eq!(v[2], 0.0);
        // ±1 every sample (the Nyquist frequency): the gain there is exactly 1, so the energy tends to T per sample.
        let u: Vec<f64> = (0..n).map(|k| if k % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let e = reaching_metrics(&p, &vec![0.0; n], &u, false).unwrap()[2];
        let want = 0.02 * n as f64;
        assert!((e - want).abs() < 0.05 * want, "{e} vs {want}");
        // A slow sine, a tenth of the corner: attenuated by about (f/f_c)^2 = 1e-2 in amplitude.
        let slow: Vec<f64> = (0..4000)
            .map(|k| (2.0 * std::f64::consts::PI * 0.5 * 0.02 * k as f64).sin())
            .collect();
        let p = params(1.0, 4000);
        let e = reaching_metrics(&p, &vec![0.0; 4000], &slow, false).unwrap()[2];
        let full = 0.02 * 4000.0 / 2.0;
        assert!(e < 1e-3 * full && e > 1e-5 * full, "{e} vs {full}");
    }

    #[test]
    fn channels_are_independent_and_diverged_is_infinite() {
        let p2 = ReachingParams::new(&[1.0, 0.1], 0.5, 5.0, 0.02, 4).unwrap();
        let s = [2.0, 0.05, 0.5, 0.2, 0.4, 0.05, 0.3, 0.01];
        let u = [1.0, 0.0, -1.0, 0.0, 1.0, 3.0, -1.0, 0.0];
        let v = reaching_metrics(&p2, &s, &u, false).unwrap();
        for i in 0..2 {
            let si: Vec<f64> = s.iter().skip(i).step_by(2).copied().collect();
            let ui: Vec<f64> = u.iter().skip(i).step_by(2).copied().collect();
            let p1 = ReachingParams::new(&[p2.width[i]], 0.5, 5.0, 0.02, 4).unwrap();
            let one = reaching_metrics(&p1, &si, &ui, false).unwrap();
            for j in 0..3 {
                assert_eq!(v[j * 2 + i].to_bits(), one[j].to_bits(), "metric {j} channel {i}");
            }
        }
        assert!(reaching_metrics(&p2, &s, &u, true)
            .unwrap()
            .iter()
            .all(|x| x.is_infinite()));
    }

    /// A first-order loop `x(k+1) = 0.9 x + u + w`, `y = x`, `G = 1`, `H = 0.5`, `K = 0.2`, `φ = 1`, regulation,
    /// `steps` samples, `m = 1`.
    fn first_order(steps: usize) -> Scenario {
        use nalgebra::DMatrix;
        let d = crate::Design {
            a: DMatrix::from_element(1, 1, 0.9),
            b: DMatrix::from_element(1, 1, 1.0),
            c: DMatrix::from_element(1, 1, 1.0),
            h: DMatrix::from_element(1, 1, 0.5),
            g: DMatrix::from_element(1, 1, 1.0),
            k: vec![0.2],
            phi: vec![1.0],
        };
        let mut sc = Scenario::new(d);
        sc.xd = Some(vec![0.0; steps + 1]);
        sc.ts = 0.1;
        sc
    }

    #[test]
    fn the_edge_of_a_linear_loop_is_the_width_over_the_unit_band() {
        // Inside the layer, from rest, the band is linear in the amplitude: the edge is width / band(1).
        let sc = first_order(400);
        let shape: Vec<f64> = (0..400).map(|k| (0.3 * k as f64).sin()).collect();
        let mut one = sc.clone();
        // (at a small amplitude, inside the layer, where the loop is linear; the width 0.5 lies inside phi = 1, so
        // the edge is in the linear range too)
        one.disturbance = Exogenous::Samples(shape.iter().map(|x| 0.01 * x).collect());
        let tr = crate::sim::trajectory::simulate(&one).unwrap();
        let p = ReachingParams::new(&[0.5], 0.5, 2.5, 0.1, 400).unwrap();
        let unit = reaching_metrics(&p, &tr.s, &tr.u, false).unwrap()[1] / 0.01;
        let r = largest_disturbance(&sc, &shape, &[0.5], 0.5, 1e-9, 1e6).unwrap();
        assert_eq!(r.search, Search::Found);
        let want = 0.5 / unit;
        assert!((r.amplitude - want).abs() <= 2e-9 * want, "{} vs {want}", r.amplitude);
        assert!(r.amplitude <= r.infeasible && r.infeasible - r.amplitude <= 1e-9 * r.infeasible);
        assert!(r.band[0] <= 0.5 && r.runs < 80, "{r:?}");
    }

    #[test]
    fn a_huge_shape_has_its_edge_bracketed_far_below_one() {
        // The edge of 1e300 * shape is that of shape over 1e300: some 1000 halvings below a = 1.
        let sc = first_order(100);
        let unit = largest_disturbance(&sc, &vec![1.0; 100], &[0.5], 0.5, 1e-9, 1e6).unwrap();
        let r = largest_disturbance(&sc, &vec![1e300; 100], &[0.5], 0.5, 1e-9, 1e6).unwrap();
        assert_eq!(r.search, Search::Found);
        assert!(
            r.amplitude > 0.0 && r.infeasible - r.amplitude <= 1e-9 * r.infeasible,
            "{r:?}"
        );
        let want = unit.amplitude / 1e300;
        assert!((r.amplitude - want).abs() <= 1e-8 * want, "{} vs {want}", r.amplitude);
    }

    #[test]
    fn a_stopped_search_ends_before_its_next_simulation() {
        let sc = first_order(100);
        let mut asked = 0;
        let mut stop = || {
            asked += 1;
            asked > 3
        };
        let r = largest_disturbance_until(&sc, &vec![1.0; 100], &[0.5], 0.5, 1e-9, 1e6, &mut stop).unwrap();
        assert!(r.is_none());
        assert_eq!(asked, 4);
    }

    #[test]
    fn unbounded_and_infeasible_searches_say_so() {
        let sc = first_order(100);
        let shape = vec![1.0; 100];
        // A width no amplitude up to the cap reaches.
        let r = largest_disturbance(&sc, &shape, &[1e9], 0.5, 1e-6, 8.0).unwrap();
        assert_eq!(
            (r.search, r.amplitude, r.infeasible),
            (Search::Unbounded, 8.0, f64::INFINITY)
        );
        // An initial error that leaves the band wider than the width without any disturbance.
        let mut off = sc.clone();
        off.x0 = Some(vec![1e3]);
        let r = largest_disturbance(&off, &shape, &[1e-3], 1.0, 1e-6, 8.0).unwrap();
        assert_eq!((r.search, r.amplitude), (Search::NoneFeasible, 0.0));
        // Bad arguments.
        let e = |r: Result<LargestDisturbance>| r.unwrap_err().to_string();
        assert!(e(largest_disturbance(&sc, &shape[1..], &[1.0], 0.5, 1e-6, 8.0)).starts_with("shape: needs one row"));
        assert!(e(largest_disturbance(&sc, &vec![0.0; 100], &[1.0], 0.5, 1e-6, 8.0)).starts_with("shape: is zero"));
        assert!(e(largest_disturbance(&sc, &shape, &[1.0], 0.5, 0.0, 8.0)).starts_with("rtol:"));
        assert!(e(largest_disturbance(&sc, &shape, &[1.0], 0.5, 1e-6, f64::INFINITY)).starts_with("max_amplitude:"));
        assert!(e(largest_disturbance(&sc, &shape, &[1.0, 2.0], 0.5, 1e-6, 8.0)).starts_with("width: needs 1"));
    }

    #[test]
    fn bad_parameters_name_the_argument() {
        let e = |r: Result<ReachingParams>| r.unwrap_err().to_string();
        assert!(e(ReachingParams::new(&[1.0], 0.5, 25.0, 0.02, 10)).starts_with("cutoff: the high-pass corner"));
        assert!(e(ReachingParams::new(&[1.0], 0.5, 0.0, 0.02, 10)).starts_with("cutoff:"));
        assert!(e(ReachingParams::new(&[1.0, -1.0], 0.5, 5.0, 0.02, 10)).starts_with("width: entry 1"));
        assert!(e(ReachingParams::new(&[1.0], 0.0, 5.0, 0.02, 10)).starts_with("tail:"));
        assert!(e(ReachingParams::new(&[1.0], 0.5, 5.0, f64::NAN, 10)).starts_with("ts:"));
        assert!(e(ReachingParams::new(&[1.0], 0.5, 5.0, 0.02, 0)).starts_with("steps:"));
        let p = params(1.0, 4);
        assert!(reaching_metrics(&p, &[1.0, 2.0], &[1.0], false)
            .unwrap_err()
            .to_string()
            .starts_with("trajectory:"));
    }
}
