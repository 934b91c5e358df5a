//! One simulation with every signal recorded, for plots and inspection.

use nalgebra::DVector;

use crate::error::{Error, Result};
use crate::sim::noise::{Gaussian, DISTURBANCE_STREAM, NOISE_STREAM};
use crate::sim::step::Loop;

/// An exogenous signal: none, given samples, or white Gaussian noise from a seed.
#[derive(Clone, Copy, Debug)]
pub enum Signal<'a> {
    /// Identically zero.
    Zero,
    /// One value per sample.
    Array(&'a [f64]),
    /// `std · N(0, 1)` from [`Gaussian`] stream `(seed, stream)`.
    White { std: f64, seed: u64 },
}

/// Draws a [`Signal`] sample by sample.
pub(crate) enum Source<'a> {
    Zero,
    Array(&'a [f64]),
    White(f64, Gaussian),
}

impl<'a> Source<'a> {
    pub(crate) fn new(sig: Signal<'a>, arg: &str, steps: usize, stream: u64) -> Result<Self> {
        Ok(match sig {
            Signal::Zero => Source::Zero,
            Signal::Array(a) => {
                if a.len() != steps {
                    return Err(Error::shape(
                        arg,
                        format!("must have one value per sample ({steps}), got {}", a.len()),
                    ));
                }
                if let Some(i) = a.iter().position(|v| !v.is_finite()) {
                    return Err(Error::NonFinite {
                        arg: arg.to_string(),
                        row: i,
                        col: 0,
                        value: a[i],
                    });
                }
                Source::Array(a)
            }
            Signal::White { std, seed } => {
                if !(std.is_finite() && std >= 0.0) {
                    return Err(Error::parameter(
                        arg,
                        format!("the noise level must be non-negative and finite, got {std}"),
                    ));
                }
                Source::White(std, Gaussian::new(seed, stream))
            }
        })
    }

    #[inline]
    pub(crate) fn value(&mut self, k: usize) -> f64 {
        match self {
            Source::Zero => 0.0,
            Source::Array(a) => a[k],
            Source::White(std, g) => *std * g.next(),
        }
    }
}

/// A recorded simulation; matrices are row-major, one row per sample.
#[derive(Clone, Debug)]
pub struct Trajectory {
    /// Samples recorded: `N`, or `diverged_at` when the run diverged.
    pub len: usize,
    /// Plant states `x(k)` (`len x n_p`).
    pub x: Vec<f64>,
    /// Observer states `x̂(k)` (`len x n`).
    pub xh: Vec<f64>,
    /// Controls `u(k)`.
    pub u: Vec<f64>,
    /// Sliding variable `s(k)`.
    pub s: Vec<f64>,
    /// Measurements `y(k)`.
    pub y: Vec<f64>,
    /// The first sample whose step took the plant or observer state beyond the divergence bound (or to a
    /// non-finite value); the recorded samples are those before it.
    pub diverged_at: Option<usize>,
}

/// Checks a desired trajectory of `N + 1` rows of `n` values (row-major); returns `N`.
pub(crate) fn validate_xd(xd: &[f64], n: usize) -> Result<usize> {
    if n == 0 || xd.len() % n != 0 || xd.len() / n < 2 {
        return Err(Error::shape(
            "xd",
            format!(
                "must have at least 2 rows of {n} values (N + 1 rows for N samples), got {} values",
                xd.len()
            ),
        ));
    }
    if let Some(i) = xd.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite {
            arg: "xd".to_string(),
            row: i / n,
            col: i % n,
            value: xd[i],
        });
    }
    Ok(xd.len() / n - 1)
}

/// Simulates `N = rows(xd) - 1` samples. `w` is the input disturbance, `v` the measurement noise.
///
/// # Errors
/// Bad `xd`, `x0`, `xh0`, or signal lengths / levels. Divergence is not an error: see
/// [`Trajectory::diverged_at`].
pub fn simulate(
    lp: &Loop,
    xd: &[f64],
    x0: &DVector<f64>,
    xh0: &DVector<f64>,
    w: Signal<'_>,
    v: Signal<'_>,
) -> Result<Trajectory> {
    let n = lp.n();
    let np = lp.plant_order();
    let steps = validate_xd(xd, n)?;
    let mut w = Source::new(w, "disturbance", steps, DISTURBANCE_STREAM)?;
    let mut v = Source::new(v, "noise", steps, NOISE_STREAM)?;
    let mut st = lp.state(x0, xh0)?;
    let mut tr = Trajectory {
        len: 0,
        x: Vec::with_capacity(steps * np),
        xh: Vec::with_capacity(steps * n),
        u: Vec::with_capacity(steps),
        s: Vec::with_capacity(steps),
        y: Vec::with_capacity(steps),
        diverged_at: None,
    };
    for k in 0..steps {
        tr.x.extend(st.x.iter().cloned()); // x(k), before the step moves it to x(k+1)
        let (wk, vk) = (w.value(k), v.value(k));
        let smp = lp.step(
            &mut st,
            &xd[k * n..(k + 1) * n],
            &xd[(k + 1) * n..(k + 2) * n],
            wk,
            vk,
        );
        if !smp.ok {
            tr.x.truncate(k * np);
            tr.diverged_at = Some(k);
            break;
        }
        tr.xh.extend(st.xh.iter().cloned());
        tr.u.push(smp.u);
        tr.s.push(smp.s);
        tr.y.push(smp.y);
        tr.len += 1;
    }
    Ok(tr)
}
