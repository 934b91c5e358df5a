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
//! **One channel at a time.** A metric may also be asked for one channel: `ise[l]` (output `l`, for `ise`, `iae`,
//! `max_abs_e`, `final_abs_e`, `settling_time`, `overshoot`) or `effort[i]` (input `i`, for `max_abs_u`,
//! `effort`, `chattering`; sliding variable `i` against `φ_i` for `reaching_step` and `in_layer`), counted from 0
//! (a [`Column`] with a channel). Its value is the metric of the single-output (single-input) run of that
//! channel, with the same operations in the same order: the same bits as the metric of that channel alone. An
//! output whose reference does not step has no `settling_time[l]` or `overshoot[l]`: NaN (for `p > 1`; see
//! [`Reference::stepping`]). The channels' accumulators exist only when a channel is asked for, and their work
//! is one branch per block of samples otherwise.
//!
//! **The reaching phase.** The metrics of [`crate::sim::reaching`] are columns too ([`Metric::REACHING`]:
//! `settled_step`, `tail_band`, `hf_energy`), with the parameters the set states ([`MetricSet::with_reaching`]:
//! the widths `w_i`, by default each run's `φ_i`, the tail and the high-pass corner). They are per input: the
//! column of one channel, `tail_band[i]`, is [`crate::sim::reaching::reaching_metrics`]'s value for input `i`
//! (`s_i` against `w_i`; `u_i` for `hf_energy`), bit for bit; over every input, `settled_step` and `tail_band`
//! take the largest of the inputs' values (the sample from which every `s_i` stays within its width; the widest
//! band) and `hf_energy` their sum, input 0 first (as `effort` adds the channels). Their accumulator exists only
//! when one of them is asked for, and their work is one branch per block of samples otherwise.
//!
//! The accumulator works on several simulations side by side, lane by lane with the same operations, so one lane
//! of the batched kernel and [`trajectory_metrics`] of a recorded run give the same bits.

// The block loops index several arrays by sample (`for j in 0..len`), as the step loop writes them.
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};
use crate::sim::lanes::Lanes;
use crate::sim::reaching::{Parts, ReachingAcc, ReachingOptions, ReachingParams};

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
    /// The sample from which the sliding variable stays within a width ([`crate::sim::reaching`]).
    SettledStep,
    /// `max |s|` over the tail of the run ([`crate::sim::reaching`]).
    TailBand,
    /// The control's energy above a corner frequency ([`crate::sim::reaching`]).
    HfEnergy,
}

impl Metric {
    /// The metrics of the table above, in its order: those of [`trajectory_metrics`] by default.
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

    /// The metrics of the reaching phase of [`crate::sim::reaching`], in the order of
    /// [`crate::REACHING_METRICS`]: one value per input, with the parameters of a [`ReachingParams`] (see
    /// [`MetricSet::with_reaching`]). Over every input, `settled_step` and `tail_band` are the largest of the
    /// inputs' values (the sample from which every `s_i` stays within its width; the widest band) and
    /// `hf_energy` is their sum, input 0 first.
    pub const REACHING: [Metric; 3] = [Metric::SettledStep, Metric::TailBand, Metric::HfEnergy];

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
            Metric::SettledStep => "settled_step",
            Metric::TailBand => "tail_band",
            Metric::HfEnergy => "hf_energy",
        }
    }

    /// The metric called `name`.
    ///
    /// # Errors
    /// [`Error::Parameter`] naming `metrics` and listing the known names.
    pub fn from_name(name: &str) -> Result<Metric> {
        let every = || Metric::ALL.iter().chain(&Metric::REACHING).copied();
        every().find(|m| m.name() == name).ok_or_else(|| {
            let known: Vec<&str> = every().map(|m| m.name()).collect();
            Error::parameter(
                "metrics",
                format!("unknown metric {name:?}; known: {}", known.join(", ")),
            )
        })
    }

    fn bit(self) -> u32 {
        1 << (self as u32)
    }

    /// Whether the metric is one of [`Metric::REACHING`].
    pub fn of_reaching(self) -> bool {
        matches!(self, Metric::SettledStep | Metric::TailBand | Metric::HfEnergy)
    }

    /// Whether the metric is of the output error (one channel per output) rather than of the control and the
    /// sliding variable (one channel per input).
    pub fn of_outputs(self) -> bool {
        matches!(
            self,
            Metric::Ise | Metric::Iae | Metric::MaxAbsE | Metric::FinalAbsE | Metric::SettlingTime | Metric::Overshoot
        )
    }
}

/// One column of a sweep's or a run's metrics: a metric over every channel (`channel: None`, named `ise`) or of
/// one output or input (`Some(l)`, named `ise[l]`, counted from 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Column {
    /// The metric.
    pub metric: Metric,
    /// The output (for [`Metric::of_outputs`]) or input, or `None` for every channel.
    pub channel: Option<usize>,
}

impl Column {
    /// The name: `ise`, or `ise[1]` for one channel.
    pub fn name(&self) -> String {
        match self.channel {
            None => self.metric.name().to_string(),
            Some(c) => format!("{}[{c}]", self.metric.name()),
        }
    }

    /// The column called `name`: a metric name, optionally followed by `[l]`, a channel counted from 0.
    ///
    /// # Errors
    /// [`Error::Parameter`] naming `metrics`: an unknown metric, or a channel that is not a number.
    pub fn from_name(name: &str) -> Result<Column> {
        let Some(open) = name.find('[') else {
            return Ok(Column {
                metric: Metric::from_name(name)?,
                channel: None,
            });
        };
        let metric = Metric::from_name(&name[..open])?;
        let channel = name[open + 1..]
            .strip_suffix(']')
            .and_then(|c| c.parse::<usize>().ok())
            .ok_or_else(|| {
                Error::parameter(
                    "metrics",
                    format!(
                        "{name:?}: a channel is a number counted from 0, as in \"{}[0]\"",
                        metric.name()
                    ),
                )
            })?;
        Ok(Column {
            metric,
            channel: Some(channel),
        })
    }
}

/// The metrics asked for, in the caller's order: metrics over every channel and of single channels.
#[derive(Clone, Debug)]
pub struct MetricSet {
    list: Vec<Column>,
    /// The metrics over every channel.
    mask: u32,
    /// The metrics asked for one channel or more.
    channel_mask: u32,
    /// The parameters of the metrics of [`Metric::REACHING`], as stated.
    reaching: ReachingOptions,
}

impl MetricSet {
    /// The set of `list`, kept in order.
    ///
    /// # Errors
    /// [`Error::Parameter`] for an empty list or a repeated metric.
    pub fn new(list: &[Metric]) -> Result<Self> {
        let columns: Vec<Column> = list.iter().map(|&metric| Column { metric, channel: None }).collect();
        Self::of_columns(&columns)
    }

    /// The set of the columns `list` (metrics over every channel and of single channels), kept in order.
    ///
    /// # Errors
    /// [`Error::Parameter`] for an empty list or a repeated column.
    pub fn of_columns(list: &[Column]) -> Result<Self> {
        if list.is_empty() {
            return Err(Error::parameter("metrics", "at least one metric is needed"));
        }
        let (mut mask, mut channel_mask) = (0, 0);
        for (i, c) in list.iter().enumerate() {
            if list[..i].contains(c) {
                return Err(Error::parameter("metrics", format!("{:?} is listed twice", c.name())));
            }
            match c.channel {
                None => mask |= c.metric.bit(),
                Some(_) => channel_mask |= c.metric.bit(),
            }
        }
        Ok(MetricSet {
            list: list.to_vec(),
            mask,
            channel_mask,
            reaching: ReachingOptions::default(),
        })
    }

    /// The set with the parameters `options` for the metrics of [`Metric::REACHING`] (checked by
    /// [`MetricSet::reaching_params`]).
    pub fn with_reaching(mut self, options: ReachingOptions) -> Self {
        self.reaching = options;
        self
    }

    /// The parameters of the metrics of [`Metric::REACHING`] as stated ([`MetricSet::with_reaching`]).
    pub fn reaching_options(&self) -> &ReachingOptions {
        &self.reaching
    }

    /// The parameters of the metrics of [`Metric::REACHING`] for runs of `steps` samples at `ts` whose boundary
    /// layers are `phi` (the default widths), or `None` when no such metric is asked for.
    ///
    /// # Errors
    /// [`Error::Parameter`] naming a parameter stated for a metric that is not asked for (`width` is
    /// `settled_step`'s, `tail` `tail_band`'s, `cutoff` `hf_energy`'s), and those of [`ReachingOptions::params`].
    pub fn reaching_params(&self, phi: &[f64], ts: f64, steps: usize) -> Result<Option<ReachingParams>> {
        let o = &self.reaching;
        for (given, name, metric) in [
            (o.width.is_some(), "width", Metric::SettledStep),
            (o.tail.is_some(), "tail", Metric::TailBand),
            (o.cutoff.is_some(), "cutoff", Metric::HfEnergy),
        ] {
            if given && !self.has_any(metric) {
                return Err(Error::parameter(
                    name,
                    format!("is the parameter of {}, which is not among the metrics", metric.name()),
                ));
            }
        }
        if !Metric::REACHING.iter().any(|&m| self.has_any(m)) {
            return Ok(None);
        }
        o.params(phi, ts, steps).map(Some)
    }

    /// Which parts of the metrics of [`Metric::REACHING`] are asked for.
    fn reaching_parts(&self) -> Parts {
        Parts {
            band: self.has_any(Metric::SettledStep) || self.has_any(Metric::TailBand),
            energy: self.has_any(Metric::HfEnergy),
        }
    }

    /// The set of the columns named `names` (see [`Column::from_name`]).
    ///
    /// # Errors
    /// Those of [`Column::from_name`] and [`MetricSet::of_columns`].
    pub fn from_names<S: AsRef<str>>(names: &[S]) -> Result<Self> {
        let list = names
            .iter()
            .map(|n| Column::from_name(n.as_ref()))
            .collect::<Result<Vec<_>>>()?;
        Self::of_columns(&list)
    }

    /// Checks that every channel asked for exists among `outputs` outputs and `inputs` inputs.
    ///
    /// # Errors
    /// [`Error::Parameter`] naming `metrics` and the column.
    pub fn check_channels(&self, outputs: usize, inputs: usize) -> Result<()> {
        for col in &self.list {
            let Some(c) = col.channel else { continue };
            let (count, what) = if col.metric.of_outputs() {
                (outputs, "output")
            } else {
                (inputs, "input")
            };
            if c >= count {
                return Err(Error::parameter(
                    "metrics",
                    format!(
                        "{:?}: there is no {what} {c}; the {what}s are 0 .. {} ({count} of them)",
                        col.name(),
                        count - 1
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The columns, in order.
    pub fn list(&self) -> &[Column] {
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

    #[inline(always)]
    fn has_channel(&self, m: Metric) -> bool {
        self.channel_mask & m.bit() != 0
    }

    /// Whether `m` is asked for, over every channel or for one.
    fn has_any(&self, m: Metric) -> bool {
        (self.mask | self.channel_mask) & m.bit() != 0
    }

    /// Whether a metric other than those of [`Metric::REACHING`] (which have their own accumulator) is asked for
    /// one channel: the work of [`Channels`].
    #[inline(always)]
    fn has_channels(&self) -> bool {
        const REACHING: u32 =
            (1 << Metric::SettledStep as u32) | (1 << Metric::TailBand as u32) | (1 << Metric::HfEnergy as u32);
        self.channel_mask & !REACHING != 0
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
            if set.has_any(m) && !self.any_step() {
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
        if set.has_any(Metric::SettlingTime) && !(self.ts.is_finite() && self.ts > 0.0) {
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
    /// The accumulators of single channels, made at the first block that needs them.
    channels: Option<Box<Channels<V>>>,
    /// The metrics of [`Metric::REACHING`], when asked for.
    reaching: Option<Box<Reaching<V>>>,
}

/// The metrics of [`Metric::REACHING`] of every lane: their accumulator and parameters, and the widths as lane
/// vectors (`None`: each lane's own `φ_i`, the default).
#[derive(Clone)]
struct Reaching<V> {
    acc: ReachingAcc<V>,
    params: ReachingParams,
    parts: Parts,
    width: Option<Vec<V>>,
}

/// The running metrics of each output (`ise` … `last_out`: `p` entries) and each input (`max_u` … `in_layer`: `m`
/// entries), each with the operations of [`Acc`] on one channel.
#[derive(Clone)]
struct Channels<V> {
    ise: Vec<V>,
    iae: Vec<V>,
    max_e: Vec<V>,
    final_e: Vec<V>,
    last_out: Vec<V>,
    max_u: Vec<V>,
    effort: Vec<V>,
    chatter: Vec<V>,
    u_prev: Vec<V>,
    reach: Vec<V>,
    in_layer: Vec<V>,
}

impl<V: Lanes> Channels<V> {
    fn new(p: usize, m: usize) -> Self {
        let z = V::splat(0.0);
        Channels {
            ise: vec![z; p],
            iae: vec![z; p],
            max_e: vec![z; p],
            final_e: vec![z; p],
            last_out: vec![V::splat(-1.0); p],
            max_u: vec![z; m],
            effort: vec![z; m],
            chatter: vec![z; m],
            u_prev: vec![z; m],
            reach: vec![V::splat(f64::INFINITY); m],
            in_layer: vec![z; m],
        }
    }
}

impl<V: Lanes> Acc<V> {
    /// The accumulator of runs against `rf` with `m` inputs, for the metrics of `set`; `reaching` (from
    /// [`MetricSet::reaching_params`]) is needed when the set asks for a metric of [`Metric::REACHING`].
    #[inline(always)]
    pub(crate) fn new(rf: &Reference, m: usize, set: &MetricSet, reaching: Option<&ReachingParams>) -> Self {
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
            channels: None,
            reaching: reaching.map(|params| {
                Box::new(Reaching {
                    acc: ReachingAcc::new(m),
                    params: params.clone(),
                    parts: set.reaching_parts(),
                    width: set
                        .reaching_options()
                        .width
                        .as_ref()
                        .map(|_| params.width.iter().map(|&w| V::splat(w)).collect()),
                })
            }),
        }
    }

    /// Adds the samples `k0, k0 + 1, …` (as many as `u` holds rows; `r[j p + l] = r_l(k0 + j)`) of every lane:
    /// the step loop only stores `y`, `u`, `s` (`p`, `m`, `m` values a sample), and the block is read in four
    /// passes, one per signal the metrics share (`e = y - r`; `y - r_f`; `u`; `s`), each computing its metrics
    /// in one loop with the accumulators in registers, so that their chains of additions run side by side. The
    /// branches on the metric set are taken once per block, not once per sample (each pass is compiled for the
    /// metrics asked for). Every accumulator sees the same operations in the same order as one metric at a
    /// time would. `phi` holds `φ_i` per input.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn push(&mut self, set: &MetricSet, k0: usize, r: &[f64], y: &[V], u: &[V], s: &[V], phi: &[V]) {
        self.push_sized(self.p, self.m, set, k0, r, y, u, s, phi);
    }

    /// [`Acc::push`] with `p` and `m` given (constants where the caller's are), which must be the accumulator's.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn push_sized(
        &mut self,
        p: usize,
        m: usize,
        set: &MetricSet,
        k0: usize,
        r: &[f64],
        y: &[V],
        u: &[V],
        s: &[V],
        phi: &[V],
    ) {
        debug_assert!(p == self.p && m == self.m);
        let len = u.len() / m;
        let (r, y, u, s) = (&r[..len * p], &y[..len * p], &u[..len * m], &s[..len * m]);
        macro_rules! pass {
            ($f:ident, $($flag:expr),+; $($arg:expr),*) => {
                pass!(@ $f, [], [$($flag),+]; $($arg),*)
            };
            (@ $f:ident, [$($done:tt),*], [$head:expr $(, $rest:expr)*]; $($arg:expr),*) => {
                if $head {
                    pass!(@ $f, [$($done,)* true], [$($rest),*]; $($arg),*)
                } else {
                    pass!(@ $f, [$($done,)* false], [$($rest),*]; $($arg),*)
                }
            };
            (@ $f:ident, [$($done:tt),*], []; $($arg:expr),*) => {
                self.$f::<$($done),*>($($arg),*)
            };
        }
        let (ise, iae, max_e) = (set.has(Metric::Ise), set.has(Metric::Iae), set.has(Metric::MaxAbsE));
        if ise || iae || max_e {
            pass!(pass_e, ise, iae, max_e; r, y);
        }
        if set.has(Metric::FinalAbsE) && k0 + len == self.steps {
            let e = |i: usize| y[i].sub(V::splat(r[i]));
            let last = (len - 1) * p;
            self.final_e = e(last).abs();
            for l in 1..p {
                self.final_e = e(last + l).abs().max(self.final_e);
            }
        }
        let (settling, over) = (set.has(Metric::SettlingTime), set.has(Metric::Overshoot));
        if settling || over {
            pass!(pass_final, settling, over; p, k0, y);
        }
        let (max_u, effort, chatter) = (
            set.has(Metric::MaxAbsU),
            set.has(Metric::Effort),
            set.has(Metric::Chattering),
        );
        if max_u || effort || chatter {
            pass!(pass_u, max_u, effort, chatter; m, k0, u);
        }
        // Once every lane has reached the layer, `reaching_step` changes no more: its pass is skipped.
        let reach = set.has(Metric::ReachingStep) && V::bits(self.reach.gt(V::splat(f64::MAX))) != 0;
        let layer = set.has(Metric::InLayer);
        if reach || layer {
            pass!(pass_s, reach, layer; m, k0, s, phi);
        }
        if set.has_channels() {
            self.push_channels(set, k0, r, y, u, s, phi);
        }
        if self.reaching.is_some() {
            self.push_reaching(s, u, phi);
        }
    }

    /// The block's samples for the metrics of [`Metric::REACHING`]. Inlined, as `push` is, so that the lane
    /// operations are compiled for the vector instructions of the kernel that calls it; cold, so that a sweep
    /// without them keeps its layout.
    #[inline(always)]
    #[cold]
    fn push_reaching(&mut self, s: &[V], u: &[V], phi: &[V]) {
        if let Some(re) = self.reaching.as_deref_mut() {
            let width = re.width.as_deref().unwrap_or(phi);
            re.acc.push_block(&re.params, re.parts, width, s, u);
        }
    }

    /// `ise`, `iae`, `max_abs_e` of a block: `e = y - r` once per value, `|e|` once.
    #[inline(always)]
    fn pass_e<const ISE: bool, const IAE: bool, const MAX: bool>(&mut self, r: &[f64], y: &[V]) {
        let (mut ise, mut iae, mut max_e) = (self.ise, self.iae, self.max_e);
        for (yi, &ri) in y.iter().zip(r) {
            let e = yi.sub(V::splat(ri));
            if ISE {
                ise = e.fma(e, ise);
            }
            let a = e.abs();
            if IAE {
                iae = iae.add(a);
            }
            if MAX {
                max_e = a.max(max_e);
            }
        }
        (self.ise, self.iae, self.max_e) = (ise, iae, max_e);
    }

    /// `settling_time` and `overshoot` of a block: `y - r_f` once per value. With `σ = 1` the product
    /// `σ (y - r_f)` is `y - r_f` itself (a multiplication by one is exact, NaN included), and is not formed.
    #[inline(always)]
    fn pass_final<const SETTLING: bool, const OVER: bool>(&mut self, p: usize, k0: usize, y: &[V]) {
        let len = y.len() / p;
        if p == 1 {
            let (rf, band, sigma) = (V::splat(self.rf[0]), V::splat(self.step_band[0]), self.sigma[0]);
            let (mut last, mut over) = (self.last_out, self.over[0]);
            let sg = V::splat(sigma);
            for j in 0..len {
                let d = y[j].sub(rf);
                if SETTLING {
                    let out = d.abs().gt(band);
                    last = V::select(out, V::splat((k0 + j) as f64), last);
                }
                if OVER {
                    over = if sigma == 1.0 { d } else { sg.mul(d) }.max(over);
                }
            }
            self.last_out = last;
            self.over[0] = over;
            return;
        }
        if SETTLING {
            let mut last = self.last_out;
            for j in 0..len {
                for l in 0..p {
                    if !self.stepping[l] {
                        continue;
                    }
                    let out = y[j * p + l]
                        .sub(V::splat(self.rf[l]))
                        .abs()
                        .gt(V::splat(self.step_band[l]));
                    last = V::select(out, V::splat((k0 + j) as f64), last);
                }
            }
            self.last_out = last;
        }
        if OVER {
            for l in 0..p {
                let (sigma, rfl) = (V::splat(self.sigma[l]), V::splat(self.rf[l]));
                let mut over = self.over[l];
                for j in 0..len {
                    over = sigma.mul(y[j * p + l].sub(rfl)).max(over);
                }
                self.over[l] = over;
            }
        }
    }

    /// `max_abs_u`, `effort`, `chattering` of a block.
    #[inline(always)]
    fn pass_u<const MAX: bool, const EFFORT: bool, const CHATTER: bool>(&mut self, m: usize, k0: usize, u: &[V]) {
        let len = u.len() / m;
        let (mut max_u, mut effort, mut chatter) = (self.max_u, self.effort, self.chatter);
        // The first sample has no predecessor: it only sets `u_prev`.
        let from = if CHATTER && k0 == 0 && len > 0 {
            for c in 0..m {
                let ui = u[c];
                if MAX {
                    max_u = ui.abs().max(max_u);
                }
                if EFFORT {
                    effort = ui.fma(ui, effort);
                }
            }
            1
        } else {
            0
        };
        if CHATTER && m == 1 {
            let mut prev = if from == 1 { u[0] } else { self.u_prev[0] };
            for &ui in &u[from..len] {
                if MAX {
                    max_u = ui.abs().max(max_u);
                }
                if EFFORT {
                    effort = ui.fma(ui, effort);
                }
                chatter = chatter.add(ui.sub(prev).abs());
                prev = ui;
            }
            self.u_prev[0] = prev;
        } else {
            if CHATTER && from == 1 {
                self.u_prev[..m].copy_from_slice(&u[..m]);
            }
            for j in from..len {
                for c in 0..m {
                    let ui = u[j * m + c];
                    if MAX {
                        max_u = ui.abs().max(max_u);
                    }
                    if EFFORT {
                        effort = ui.fma(ui, effort);
                    }
                    if CHATTER {
                        chatter = chatter.add(ui.sub(self.u_prev[c]).abs());
                        self.u_prev[c] = ui;
                    }
                }
            }
        }
        (self.max_u, self.effort, self.chatter) = (max_u, effort, chatter);
    }

    /// `reaching_step` and `in_layer` of a block.
    #[inline(always)]
    fn pass_s<const REACH: bool, const LAYER: bool>(&mut self, m: usize, k0: usize, s: &[V], phi: &[V]) {
        let len = s.len() / m;
        let (mut reach, mut in_layer) = (self.reach, self.in_layer);
        let (inf, one, zero) = (V::splat(f64::MAX), V::splat(1.0), V::splat(0.0));
        for j in 0..len {
            let mut inside = s[j * m].abs().le(phi[0]);
            for c in 1..m {
                inside = V::and(inside, s[j * m + c].abs().le(phi[c]));
            }
            if REACH {
                let first = V::and(inside, reach.gt(inf));
                reach = V::select(first, V::splat((k0 + j) as f64), reach);
            }
            if LAYER {
                in_layer = in_layer.add(V::select(inside, one, zero));
            }
        }
        (self.reach, self.in_layer) = (reach, in_layer);
    }

    /// The block's samples for the metrics of single channels: for each channel the operations `push` performs
    /// for a run of that channel alone, in the same order. Inlined, as `push` is, so that the lane operations
    /// are compiled for the vector instructions of the kernel that calls it.
    #[inline(always)]
    #[cold]
    #[allow(clippy::too_many_arguments)]
    fn push_channels(&mut self, set: &MetricSet, k0: usize, r: &[f64], y: &[V], u: &[V], s: &[V], phi: &[V]) {
        let (p, m) = (self.p, self.m);
        let len = u.len() / m;
        let steps = self.steps;
        if set.has_channel(Metric::Overshoot) && !set.has(Metric::Overshoot) {
            for l in 0..p {
                let (sigma, rfl) = (V::splat(self.sigma[l]), V::splat(self.rf[l]));
                let mut over = self.over[l];
                for j in 0..len {
                    over = sigma.mul(y[j * p + l].sub(rfl)).max(over);
                }
                self.over[l] = over;
            }
        }
        let ch = self.channels.get_or_insert_with(|| Box::new(Channels::new(p, m)));
        let e = |i: usize| y[i].sub(V::splat(r[i]));
        for l in 0..p {
            if set.has_channel(Metric::Ise) {
                let mut acc = ch.ise[l];
                for j in 0..len {
                    let ei = e(j * p + l);
                    acc = ei.fma(ei, acc);
                }
                ch.ise[l] = acc;
            }
            if set.has_channel(Metric::Iae) {
                let mut acc = ch.iae[l];
                for j in 0..len {
                    acc = acc.add(e(j * p + l).abs());
                }
                ch.iae[l] = acc;
            }
            if set.has_channel(Metric::MaxAbsE) {
                let mut acc = ch.max_e[l];
                for j in 0..len {
                    acc = e(j * p + l).abs().max(acc);
                }
                ch.max_e[l] = acc;
            }
            if set.has_channel(Metric::FinalAbsE) && k0 + len == steps {
                ch.final_e[l] = e((len - 1) * p + l).abs();
            }
            if set.has_channel(Metric::SettlingTime) && self.stepping[l] {
                let (rfl, band) = (V::splat(self.rf[l]), V::splat(self.step_band[l]));
                let mut last = ch.last_out[l];
                for j in 0..len {
                    let out = y[j * p + l].sub(rfl).abs().gt(band);
                    last = V::select(out, V::splat((k0 + j) as f64), last);
                }
                ch.last_out[l] = last;
            }
        }
        for c in 0..m {
            if set.has_channel(Metric::MaxAbsU) {
                let mut acc = ch.max_u[c];
                for j in 0..len {
                    acc = u[j * m + c].abs().max(acc);
                }
                ch.max_u[c] = acc;
            }
            if set.has_channel(Metric::Effort) {
                let mut acc = ch.effort[c];
                for j in 0..len {
                    let ui = u[j * m + c];
                    acc = ui.fma(ui, acc);
                }
                ch.effort[c] = acc;
            }
            if set.has_channel(Metric::Chattering) {
                let (mut acc, mut prev) = (ch.chatter[c], ch.u_prev[c]);
                for j in 0..len {
                    let ui = u[j * m + c];
                    if k0 + j >= 1 {
                        acc = acc.add(ui.sub(prev).abs());
                    }
                    prev = ui;
                }
                (ch.chatter[c], ch.u_prev[c]) = (acc, prev);
            }
            if set.has_channel(Metric::ReachingStep) || set.has_channel(Metric::InLayer) {
                let (mut reach, mut layer) = (ch.reach[c], ch.in_layer[c]);
                for j in 0..len {
                    let inside = s[j * m + c].abs().le(phi[c]);
                    let first = V::and(inside, reach.gt(V::splat(f64::MAX)));
                    reach = V::select(first, V::splat((k0 + j) as f64), reach);
                    layer = layer.add(V::select(inside, V::splat(1.0), V::splat(0.0)));
                }
                (ch.reach[c], ch.in_layer[c]) = (reach, layer);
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
        // The channels' accumulators, or fresh ones if no block ran; none when no channel is asked for.
        let fresh;
        let ch = match (&self.channels, set.has_channels()) {
            (_, false) => None,
            (Some(ch), true) => Some(ch.as_ref()),
            (None, true) => {
                fresh = Channels::new(self.p, self.m);
                Some(&fresh)
            }
        };
        let settling = |last: f64| {
            if last == (steps - 1) as f64 {
                f64::INFINITY
            } else {
                (last + 1.0) * rf.ts
            }
        };
        // The metrics of the reaching phase, `3 m` values per lane (`reach_out[j * m + i]`: metric `j` of input `i`).
        let m = self.m;
        let reach_out: Option<Vec<_>> = self.reaching.as_deref().map(|re| {
            let mut v = vec![V::splat(0.0); 3 * m];
            re.acc.finish(&re.params, &mut v);
            v.into_iter().map(lanes).collect()
        });
        for l in 0..w {
            let lane_out = &mut out[l * nm..(l + 1) * nm];
            for (o, col) in lane_out.iter_mut().zip(set.list()) {
                let metric = col.metric;
                *o = if metric.of_reaching() {
                    let j = Metric::REACHING.iter().position(|&r| r == metric).unwrap_or(0);
                    match (&reach_out, col.channel) {
                        _ if diverged >> l & 1 == 1 => f64::INFINITY,
                        (None, _) => {
                            debug_assert!(false, "{} asked for without its parameters", metric.name());
                            f64::NAN
                        }
                        (Some(r), Some(c)) => r[j * m + c][l],
                        // the sum over the inputs of hf_energy, input 0 first
                        (Some(r), None) if metric == Metric::HfEnergy => {
                            (1..m).fold(r[j * m][l], |total, c| total + r[j * m + c][l])
                        }
                        // the largest over the inputs of settled_step and tail_band
                        (Some(r), None) => (1..m).fold(r[j * m][l], |worst, c| r[j * m + c][l].max(worst)),
                    }
                } else if let (Some(c), Some(ch)) = (col.channel, ch) {
                    let lane = |v: &[V]| lanes(v[c])[l];
                    if matches!(metric, Metric::SettlingTime | Metric::Overshoot) && !self.stepping[c] {
                        f64::NAN
                    } else if diverged >> l & 1 == 1 {
                        f64::INFINITY
                    } else {
                        match metric {
                            Metric::Ise => lane(&ch.ise),
                            Metric::Iae => lane(&ch.iae),
                            Metric::MaxAbsE => lane(&ch.max_e),
                            Metric::FinalAbsE => lane(&ch.final_e),
                            Metric::SettlingTime => settling(lane(&ch.last_out)),
                            Metric::Overshoot => lane(&self.over) / rf.step_size(c).abs(),
                            Metric::MaxAbsU => lane(&ch.max_u),
                            Metric::Effort => lane(&ch.effort),
                            Metric::Chattering => lane(&ch.chatter),
                            Metric::ReachingStep => lane(&ch.reach),
                            Metric::InLayer => lane(&ch.in_layer) / steps as f64,
                            Metric::SettledStep | Metric::TailBand | Metric::HfEnergy => unreachable!("above"),
                        }
                    }
                } else if diverged >> l & 1 == 1 {
                    f64::INFINITY
                } else {
                    match metric {
                        Metric::Ise => ise[l],
                        Metric::Iae => iae[l],
                        Metric::MaxAbsE => max_e[l],
                        Metric::FinalAbsE => final_e[l],
                        Metric::SettlingTime => settling(last_out[l]),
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
                        Metric::SettledStep | Metric::TailBand | Metric::HfEnergy => unreachable!("above"),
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
    set.check_channels(p, m)?;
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
    let reaching = set.reaching_params(phi, rf.ts, steps)?;
    let mut acc = Acc::<f64>::new(rf, m, set, reaching.as_ref());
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

    /// A random run of `p` outputs and `m` inputs (`N = 40`): a reference whose output 0 steps and output 1 is
    /// held, the others stepping, and signals around it.
    fn random_run(p: usize, m: usize, seed: &mut u64) -> (Reference, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let n = 40;
        let r: Vec<f64> = (0..=n)
            .flat_map(|k| {
                (0..p).map(move |l| {
                    if l == 1 {
                        0.3
                    } else {
                        (k as f64 / 8.0).min(1.0) * (1.0 + l as f64)
                    }
                })
            })
            .collect();
        let rf = Reference {
            r,
            ts: 0.05,
            outputs: p,
        };
        let mut noise =
            |scale: f64, len: usize| -> Vec<f64> { (0..len).map(|_| scale * crate::testutil::rnd(seed)).collect() };
        let mut y = noise(0.05, n * p);
        for (i, v) in y.iter_mut().enumerate() {
            *v += rf.r[i];
        }
        let u = noise(2.0, n * m);
        let s = noise(1.5, n * m);
        let phi = (0..m).map(|i| 0.5 + 0.25 * i as f64).collect();
        (rf, y, u, s, phi)
    }

    #[test]
    fn a_channel_equals_the_run_of_that_channel_alone_bit_for_bit() {
        let mut seed = 5u64;
        for (p, m) in [(1, 1), (2, 1), (1, 2), (2, 3), (3, 2), (3, 3)] {
            for diverged in [false, true] {
                let (rf, y, u, s, phi) = random_run(p, m, &mut seed);
                let len = if diverged { 17 } else { rf.steps() };
                let (y, u, s) = (&y[..len * p], &u[..len * m], &s[..len * m]);
                let cols: Vec<Column> = Metric::ALL
                    .iter()
                    .flat_map(|&metric| {
                        let count = if metric.of_outputs() { p } else { m };
                        (0..count).map(move |c| Column {
                            metric,
                            channel: Some(c),
                        })
                    })
                    .chain(Metric::ALL.iter().map(|&metric| Column { metric, channel: None }))
                    .collect();
                let set = MetricSet::of_columns(&cols).unwrap();
                let got = trajectory_metrics(&set, &rf, y, u, s, &phi, diverged).unwrap();
                // The aggregate columns are those of the set without channels.
                let plain = trajectory_metrics(&all(), &rf, y, u, s, &phi, diverged).unwrap();
                assert_eq!(got[got.len() - 11..].len(), plain.len());
                for (g, w) in got[got.len() - 11..].iter().zip(&plain) {
                    assert_eq!(g.to_bits(), w.to_bits());
                }
                let stepping = rf.stepping();
                for (col, g) in cols.iter().zip(&got) {
                    let c = col.channel.unwrap_or(0);
                    if col.channel.is_none() {
                        continue;
                    }
                    let one = MetricSet::new(&[col.metric]).unwrap();
                    let want = if col.metric.of_outputs() {
                        if matches!(col.metric, Metric::SettlingTime | Metric::Overshoot) && !stepping[c] {
                            assert!(g.is_nan(), "{} of a held output: {g}", col.name());
                            continue;
                        }
                        let r1 = Reference::single(rf.r.iter().skip(c).step_by(p).copied().collect(), rf.ts);
                        let y1: Vec<f64> = y.iter().skip(c).step_by(p).copied().collect();
                        trajectory_metrics(&one, &r1, &y1, &u[..len], &s[..len], &phi[..1], diverged).unwrap()[0]
                    } else {
                        let r1 = Reference::single(rf.r.iter().step_by(p).copied().collect(), rf.ts);
                        let pick = |a: &[f64]| a.iter().skip(c).step_by(m).copied().collect::<Vec<f64>>();
                        trajectory_metrics(&one, &r1, &y[..len], &pick(u), &pick(s), &phi[c..=c], diverged).unwrap()[0]
                    };
                    assert_eq!(g.to_bits(), want.to_bits(), "p={p} m={m} {}: {g} vs {want}", col.name());
                }
            }
        }
    }

    #[test]
    fn reaching_columns_are_those_of_reaching_metrics_with_max_and_sum_over_the_inputs() {
        use crate::sim::reaching::{reaching_metrics, ReachingOptions};
        let names: Vec<&str> = Metric::REACHING.iter().map(|m| m.name()).collect();
        assert_eq!(names, crate::REACHING_METRICS);
        assert!(Metric::REACHING.iter().all(|m| m.of_reaching() && !m.of_outputs()));
        let mut seed = 17u64;
        for (p, m) in [(1, 1), (2, 1), (1, 2), (2, 3), (3, 3)] {
            let (rf, y, u, s, phi) = random_run(p, m, &mut seed);
            for options in [
                ReachingOptions::default(),
                ReachingOptions {
                    width: Some((0..m).map(|i| 1.0 + 0.3 * i as f64).collect()),
                    tail: Some(0.2),
                    cutoff: Some(4.0),
                },
            ] {
                let cols: Vec<Column> = Metric::REACHING
                    .iter()
                    .flat_map(|&metric| {
                        std::iter::once(Column { metric, channel: None }).chain((0..m).map(move |c| Column {
                            metric,
                            channel: Some(c),
                        }))
                    })
                    .collect();
                let set = MetricSet::of_columns(&cols).unwrap().with_reaching(options.clone());
                let got = trajectory_metrics(&set, &rf, &y, &u, &s, &phi, false).unwrap();
                let params = options.params(&phi, rf.ts, rf.steps()).unwrap();
                let want = reaching_metrics(&params, &s, &u, false).unwrap();
                for j in 0..3 {
                    let per = &want[j * m..(j + 1) * m];
                    let total = if j == 2 {
                        per.iter().skip(1).fold(per[0], |a, b| a + b)
                    } else {
                        per.iter().copied().fold(per[0], f64::max)
                    };
                    let at = j * (m + 1);
                    assert_eq!(got[at].to_bits(), total.to_bits(), "p={p} m={m} {}", names[j]);
                    for c in 0..m {
                        assert_eq!(got[at + 1 + c].to_bits(), per[c].to_bits(), "{}[{c}]", names[j]);
                    }
                }
                let diverged =
                    trajectory_metrics(&set, &rf, &y[..3 * p], &u[..3 * m], &s[..3 * m], &phi, true).unwrap();
                assert!(diverged.iter().all(|v| *v == f64::INFINITY));
            }
        }
        // The metrics' parameters without the metrics, and the names.
        let set = MetricSet::from_names(&["ise"]).unwrap().with_reaching(ReachingOptions {
            cutoff: Some(1.0),
            ..ReachingOptions::default()
        });
        let rf = Reference::single(vec![0.0, 1.0, 1.0], 0.1);
        let e = trajectory_metrics(&set, &rf, &[0.0; 2], &[0.0; 2], &[0.0; 2], &[1.0], false).unwrap_err();
        assert_eq!(
            e.to_string(),
            "cutoff: is the parameter of hf_energy, which is not among the metrics"
        );
        assert_eq!(Column::from_name("hf_energy[1]").unwrap().metric, Metric::HfEnergy);
        let e = Metric::from_name("settled").unwrap_err().to_string();
        assert!(e.ends_with("in_layer, settled_step, tail_band, hf_energy"), "{e}");
    }

    #[test]
    fn channel_names_and_bad_channels_are_refused_by_name() {
        let c = Column::from_name("effort[2]").unwrap();
        assert_eq!(
            (c.metric, c.channel, c.name()),
            (Metric::Effort, Some(2), "effort[2]".to_string())
        );
        assert_eq!(Column::from_name("ise").unwrap().channel, None);
        let e = Column::from_name("ise[a]").unwrap_err().to_string();
        assert!(
            e.starts_with("metrics: \"ise[a]\": a channel is a number counted from 0"),
            "{e}"
        );
        let e = Column::from_name("ISE[0]").unwrap_err().to_string();
        assert!(e.starts_with("metrics: unknown metric \"ISE\""), "{e}");
        let set = MetricSet::from_names(&["ise", "ise[1]", "effort[2]"]).unwrap();
        assert!(set.check_channels(2, 3).is_ok());
        let e = set.check_channels(2, 2).unwrap_err().to_string();
        assert_eq!(
            e,
            "metrics: \"effort[2]\": there is no input 2; the inputs are 0 .. 1 (2 of them)"
        );
        let e = set.check_channels(1, 3).unwrap_err().to_string();
        assert!(e.contains("there is no output 1"), "{e}");
        assert!(MetricSet::from_names(&["ise[0]", "ise[0]"]).is_err());
        // A channel's settling time needs a step too.
        let rf = Reference::single(vec![0.0; 5], 1.0);
        assert!(rf
            .check(&MetricSet::from_names(&["settling_time[0]"]).unwrap())
            .is_err());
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
