//! The delay margin from the delay-free loop's frequency response, confirmed by exact root counts.
//!
//! # The loop transfer the delay multiplies
//!
//! Eliminating the delay lines of the loop matrix `M` ([`crate::analysis::loop_matrix`]; `u(k) = L x̂(k)`, no
//! predictor) leaves, for `z ≠ 0`, the `(n_p + n)`-square matrix
//!
//! ```text
//! T(z) = [ zI − A_p            −B_p L z^{−(d_c + d_in)}   ]
//!        [ −H C_p z^{−d}        zI − F − B L z^{−(d + d_c)} ],      F = A − HC,
//! ```
//!
//! with `det(zI − M) = z^{m D_u + p d} det T(z)`. Breaking the loop where the varied delay acts gives
//! `det T(z) = a(z) det(I − z^{−δ} L₀(z))`, with `a` free of the varied delay `δ` and the `m × m` loop transfer
//!
//! - observer delay `δ = d` (both observer inputs are late): `L₀ = z^{−d_c} L (zI − F)⁻¹ (B + H P(z) z^{−d_in})`;
//! - computational delay `δ = d_c` (at the control output): `L₀ = L (zI − F)⁻¹ (B z^{−d} + H P(z) z^{−d − d_in})`;
//! - unseen input delay `δ = d_in` (at the plant input):
//!   `L₀ = z^{−d_c} (I − L (zI − F)⁻¹ B z^{−d − d_c})⁻¹ L (zI − F)⁻¹ H z^{−d} P(z)`,
//!
//! where `P(z) = C_p (zI − A_p)⁻¹ B_p` and the other two delays keep their values.
//!
//! # Critical delays from the gain crossings
//!
//! `Z(δ)`, the number of roots of `det(zI − M)` on or outside the unit circle, is `P − wind f_δ` by the
//! argument principle, where `f_δ(ω) = det(I − e^{−jωδ} L₀(e^{jω}))` and `P` (the roots of `a` outside,
//! with the same indentation around poles of `L₀` on the circle for every `δ`) does not depend on `δ`.
//! `f_δ = Π_i (1 − e^{−jωδ} λ_i(ω))` over the eigenvalues `λ_i(ω)` of `L₀(e^{jω})`; its winding number counts
//! the crossings of the ray `(1, ∞)` by `e^{−jωδ} λ_i(ω)`, which happen only where `|λ_i(ω)| > 1`. On each arc
//! of frequencies where one eigenvalue has `|λ_i| > 1` the count is a difference of `⌊ψ_δ/2π⌋` at the arc's
//! ends, `ψ_δ(ω) = arg λ_i(ω) − ωδ`. The ends are the **gain crossings** `(ω_c, θ_c)`, where an eigenvalue
//! `λ_i(ω_c) = e^{jθ_c}` meets the unit circle; they do not depend on `δ`. Subtracting the count at `δ = 0`
//! leaves, for every integer `δ`,
//!
//! ```text
//! Z(δ) = Z(0) − Σ_c σ_c ⌊(θ_c − ω_c δ) / 2π⌋ + J δ,
//! ```
//!
//! `θ_c ∈ [0, 2π)`, `ω_c ∈ [ω₀, ω₀ + 2π)`, `σ_c = +1` where `|λ|` falls through 1 as `ω` grows and `−1` where it
//! rises, and `J` the number of eigenvalues of `L₀(e^{jω₀})` outside the unit circle at the cut `ω₀`. The
//! unwrapped phases along the arcs cancel from the difference, so neither eigenvalues nor phases are followed
//! from one frequency to the next: only the crossings count, found on a frequency grid of `(0, π)` (their
//! mirror images `2π − ω_c`,
//! `−θ_c`, `−σ_c` follow from the real coefficients). A root lies on the circle at the real delay
//! `τ = (θ_c + 2πk)/ω_c`; the integer delays in between change `Z` only through the floors. `Z(0)` is counted
//! exactly; the first `δ` with `Z(δ) > 0` is the first unstable delay. A loop whose `|λ_i(ω)| < 1` at every
//! frequency (no crossing and `J = 0`) keeps `Z(δ) = Z(0)` for every delay: stable for every delay if stable
//! without it.
//!
//! # Exact confirmation
//!
//! The prediction is confirmed at the first unstable delay and its neighbours (or at `max_delay` when none is
//! unstable) by exact counts: the eigenvalues of `M` (as [`crate::analysis::stability`]) where its order is
//! within [`MAX_EIGEN_ORDER`], and otherwise the argument principle on `det T(e^{jω})` — no lifted matrix, no
//! poles (a Laurent polynomial in `z`), `Z = n_p + n − wind det T`, on a grid of `8 (d + d_in + d_c + n_p + n)`
//! frequencies refined wherever the phase turns by more than `π/4` or the modulus by a factor `e` between two
//! points. A disagreement is an error, never a silent answer.
//!
//! Assumptions: no root exactly on the unit circle at the delays confirmed; gain crossings closer together than
//! the grid (`π/2¹⁴`, finer near the poles of `L₀` within 0.1 of the unit circle) or within `10⁻¹⁰` of
//! `ω = 0, π` are not resolved (the confirmation catches the effect at the reported delays, not before them).
//! The predicting observer makes `L₀` depend on `δ` through `A^δ` and is not covered: use the exact scan.

use nalgebra::{Complex, DMatrix};

use crate::analysis::loop_matrix::{layer_gain, loop_matrix_for};
use crate::analysis::stability::{loop_order_for, DelayKind, MAX_EIGEN_ORDER};
use crate::eig;
use crate::error::{Error, Result};
use crate::system::{Delays, Design, Plant};

type C = Complex<f64>;

/// The largest delay [`frequency_margin`] examines (the delays' limit everywhere, [`crate::validate::MAX_DELAY`]).
pub const MAX_MARGIN_DELAY: usize = crate::validate::MAX_DELAY;

/// Frequencies of the crossing search on `(0, π)` before refinement.
const CROSSING_GRID: usize = 1 << 14;

/// Distance from `ω = 0` and `ω = π` of the first and last frequencies examined (poles at `z = ±1` are common).
const EDGE: f64 = 1e-10;

/// A gain crossing of the delay-free loop transfer `L₀`: an eigenvalue `e^{jθ}` on the unit circle at `ω`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crossing {
    /// Frequency in radians per sample, in `(0, π)`.
    pub omega: f64,
    /// Phase of the eigenvalue on the unit circle, in `[0, 2π)`.
    pub theta: f64,
    /// Whether `|λ|` rises through 1 as `ω` grows (the start of an arc where `|λ| > 1`).
    pub rising: bool,
}

impl Crossing {
    /// The smallest real delay `τ ≥ 0` with `θ − ω τ ∈ 2πℤ`: a root on the unit circle at `e^{jω}` (the
    /// others follow every `2π/ω` samples).
    pub fn critical_delay(&self) -> f64 {
        self.theta / self.omega
    }
}

/// The gain crossings of `L₀` on `(0, π)` and the count `J` at the cut `ω₀` (module docs).
#[derive(Clone, Debug)]
pub struct Crossings {
    /// Crossings by increasing frequency.
    pub list: Vec<Crossing>,
    /// Eigenvalues of `L₀(e^{jω₀})` outside the unit circle.
    pub cut: usize,
    /// The cut `ω₀` (the first frequency examined).
    pub omega0: f64,
}

impl Crossings {
    /// `Z(δ) − Z(0)` (module docs), from the crossings and their mirror images.
    pub fn change(&self, delay: usize) -> i64 {
        let two_pi = std::f64::consts::TAU;
        let dl = delay as f64;
        let mut w: i64 = 0;
        for c in &self.list {
            let sigma: i64 = if c.rising { -1 } else { 1 };
            // the crossing (ω, θ, σ) and its mirror (2π − ω, −θ, −σ), both within [ω₀, ω₀ + 2π)
            let direct = ((c.theta - c.omega * dl) / two_pi).floor() as i64;
            let theta_m = if c.theta == 0.0 { 0.0 } else { two_pi - c.theta };
            let mirror = ((theta_m - (two_pi - c.omega) * dl) / two_pi).floor() as i64;
            w += sigma * direct - sigma * mirror;
        }
        self.cut as i64 * delay as i64 - w
    }

    /// Whether the loop transfer keeps every eigenvalue inside the unit circle at every frequency examined (no
    /// crossing, none outside at the cut): the count of unstable roots is then the same for every delay.
    pub fn small_gain(&self) -> bool {
        self.list.is_empty() && self.cut == 0
    }
}

/// One exact check of the loop at one delay.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Check {
    /// The varied delay.
    pub delay: usize,
    /// Roots of `det(zI − M)` on or outside the unit circle.
    pub unstable_roots: usize,
    /// `ρ(M)` where the loop's order is within [`MAX_EIGEN_ORDER`] (the count then comes from its
    /// eigenvalues), else `None` (the count comes from the argument principle on `det T`).
    pub rho: Option<f64>,
}

/// The delay margin found from the frequency response (module docs).
#[derive(Clone, Debug)]
pub struct FrequencyMargin {
    /// The largest `j ≤ max_delay` with the loop stable for every delay `0..=j`; `None` when unstable without
    /// the delay.
    pub margin: Option<usize>,
    /// The first unstable delay within `0..=max_delay`, if any.
    pub first_unstable: Option<usize>,
    /// Stable for every delay, however large: stable without it and [`Crossings::small_gain`].
    pub unbounded: bool,
    /// The gain crossings of `L₀`.
    pub crossings: Crossings,
    /// The exact checks that confirmed the answer, by delay.
    pub checks: Vec<Check>,
}

/// The loop's matrices in complex form, and the law's gain.
struct Parts {
    ap: DMatrix<C>,
    bp: DMatrix<C>,
    cp: DMatrix<C>,
    f: DMatrix<C>,
    b: DMatrix<C>,
    h: DMatrix<C>,
    l: DMatrix<C>,
    /// `B_p L`, `H C_p`, `B L`: the blocks of `T(z)`.
    bpl: DMatrix<C>,
    hcp: DMatrix<C>,
    bl: DMatrix<C>,
}

fn cx(m: &DMatrix<f64>) -> DMatrix<C> {
    m.map(|v| C::new(v, 0.0))
}

/// `e^{−jωk}`.
fn delay_factor(omega: f64, k: usize) -> C {
    C::from_polar(1.0, -(omega * k as f64))
}

/// `(zI − a)⁻¹ rhs`, `None` where `zI − a` is singular.
fn resolvent(a: &DMatrix<C>, z: C, rhs: &DMatrix<C>) -> Option<DMatrix<C>> {
    let mut s = -a.clone();
    for i in 0..s.nrows() {
        s[(i, i)] += z;
    }
    s.lu().solve(rhs)
}

impl Parts {
    fn new(d: &Design, p: &Plant) -> Result<Self> {
        d.validate()?;
        p.validate_for(d)?;
        let l = layer_gain(d)?;
        Ok(Parts {
            bpl: cx(&(&p.b * &l)),
            hcp: cx(&(&d.h * &p.c)),
            bl: cx(&(&d.b * &l)),
            ap: cx(&p.a),
            bp: cx(&p.b),
            cp: cx(&p.c),
            f: cx(&(&d.a - &d.h * &d.c)),
            b: cx(&d.b),
            h: cx(&d.h),
            l: cx(&l),
        })
    }

    /// `L₀(e^{jω})` of the delay `kind` with the other delays of `base` (module docs); `None` at a pole.
    fn transfer(&self, kind: DelayKind, base: &Delays, omega: f64) -> Option<DMatrix<C>> {
        let z = C::from_polar(1.0, omega);
        let (dd, di, dc) = (base.observer, base.input, base.computation);
        let plant = &self.cp * resolvent(&self.ap, z, &self.bp)?;
        let hp = &self.h * plant;
        let out = match kind {
            DelayKind::Observer => {
                let rhs = &self.b + hp * delay_factor(omega, di);
                (&self.l * resolvent(&self.f, z, &rhs)?) * delay_factor(omega, dc)
            }
            DelayKind::Computation => {
                let rhs = &self.b * delay_factor(omega, dd) + hp * delay_factor(omega, dd + di);
                &self.l * resolvent(&self.f, z, &rhs)?
            }
            DelayKind::Input => {
                let m = self.l.nrows();
                let lb = &self.l * resolvent(&self.f, z, &self.b)? * delay_factor(omega, dd + dc);
                let lhp = &self.l * resolvent(&self.f, z, &hp)? * delay_factor(omega, dd + dc);
                let inner = DMatrix::<C>::identity(m, m) - lb;
                inner.lu().solve(&lhp)?
            }
        };
        out.iter().all(|v| v.re.is_finite() && v.im.is_finite()).then_some(out)
    }

    /// `det T(e^{jω})` for the delays (module docs), into the scratch matrix `t`.
    fn char_det(&self, dl: &Delays, omega: f64, t: &mut DMatrix<C>) -> C {
        let (np, n) = (self.ap.nrows(), self.f.nrows());
        let z = C::from_polar(1.0, omega);
        let (dd, di, dc) = (dl.observer, dl.input, dl.computation);
        let (e_u, e_y, e_x) = (
            -delay_factor(omega, dc + di),
            -delay_factor(omega, dd),
            -delay_factor(omega, dd + dc),
        );
        for i in 0..np {
            for j in 0..np {
                t[(i, j)] = -self.ap[(i, j)];
            }
            for j in 0..n {
                t[(i, np + j)] = self.bpl[(i, j)] * e_u;
            }
        }
        for i in 0..n {
            for j in 0..np {
                t[(np + i, j)] = self.hcp[(i, j)] * e_y;
            }
            for j in 0..n {
                t[(np + i, np + j)] = self.bl[(i, j)] * e_x - self.f[(i, j)];
            }
        }
        for i in 0..np + n {
            t[(i, i)] += z;
        }
        lu_det(t)
    }
}

/// The determinant of `t` by Gaussian elimination with partial pivoting, in place.
fn lu_det(t: &mut DMatrix<C>) -> C {
    let k = t.nrows();
    let mut det = C::new(1.0, 0.0);
    for j in 0..k {
        let piv = (j..k)
            .max_by(|&a, &b| t[(a, j)].norm().total_cmp(&t[(b, j)].norm()))
            .unwrap_or(j);
        if t[(piv, j)].norm() == 0.0 {
            return C::new(0.0, 0.0);
        }
        if piv != j {
            t.swap_rows(piv, j);
            det = -det;
        }
        let p = t[(j, j)];
        det *= p;
        for i in j + 1..k {
            let f = t[(i, j)] / p;
            if f.norm() != 0.0 {
                for c in j + 1..k {
                    let v = t[(j, c)];
                    t[(i, c)] -= f * v;
                }
            }
        }
    }
    det
}

/// Eigenvalues of a small complex matrix.
fn complex_eigenvalues(m: DMatrix<C>) -> Option<Vec<C>> {
    match m.nrows() {
        1 => Some(vec![m[(0, 0)]]),
        2 => {
            let (a, b, c, d) = (m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)]);
            let half = (a + d) * 0.5;
            let disc = ((a - d) * 0.5 * ((a - d) * 0.5) + b * c).sqrt();
            let (l1, l2) = (half + disc, half - disc);
            // the larger root directly, the smaller from the determinant (no cancellation)
            let det = a * d - b * c;
            let (big, small) = if l1.norm() >= l2.norm() { (l1, l2) } else { (l2, l1) };
            let small = if big.norm() > 0.0 { det / big } else { small };
            Some(vec![big, small])
        }
        _ => nalgebra::linalg::Schur::try_new(m, 1e-15, 10_000)?
            .eigenvalues()
            .map(|v| v.iter().copied().collect()),
    }
}

/// Eigenvalues of `L₀(e^{jω})`, `None` at a pole.
fn transfer_eigenvalues(parts: &Parts, kind: DelayKind, base: &Delays, omega: f64) -> Option<Vec<C>> {
    complex_eigenvalues(parts.transfer(kind, base, omega)?)
}

/// Eigenvalues outside the unit circle (`None` at a pole).
fn outside(ev: &[C]) -> usize {
    ev.iter().filter(|z| z.norm() > 1.0).count()
}

/// The poles of `L₀` near the unit circle whose neighbourhoods the crossing search resolves more finely.
fn near_poles(d: &Design, p: &Plant, kind: DelayKind, base: &Delays) -> Result<Vec<C>> {
    let mut poles = eig::eigenvalues(&p.a)?;
    poles.extend(eig::eigenvalues(&(&d.a - &d.h * &d.c))?);
    if kind == DelayKind::Input {
        // The controller's own loop: x̂' = F x̂ + B u(k − d − d_c), u = L x̂, of order n + m (d + d_c).
        let (n, m) = (d.a.nrows(), d.b.ncols());
        let lag = base.observer + base.computation;
        let order = n + m * lag;
        if order <= MAX_EIGEN_ORDER {
            let l = layer_gain(d)?;
            let f = &d.a - &d.h * &d.c;
            let mut k = DMatrix::zeros(order, order);
            k.view_mut((0, 0), (n, n)).copy_from(&f);
            if lag == 0 {
                let mut blk = k.view_mut((0, 0), (n, n));
                blk += &d.b * &l;
            } else {
                k.view_mut((0, n + (lag - 1) * m), (n, m)).copy_from(&d.b);
                k.view_mut((n, 0), (m, n)).copy_from(&l);
                for i in m..lag * m {
                    k[(n + i, n + i - m)] = 1.0;
                }
            }
            poles.extend(eig::eigenvalues(&k)?);
        }
    }
    Ok(poles
        .into_iter()
        .filter(|z| (z.norm() - 1.0).abs() < 0.1 && z.norm() > 0.0)
        .collect())
}

/// The gain crossings of `L₀` for the delay `kind`, the other delays as in `base` (module docs).
///
/// # Errors
/// Those of the loop's validation; [`Error::Numerical`] when `L₀` cannot be evaluated on a whole
/// neighbourhood of a frequency.
pub fn crossings(d: &Design, p: &Plant, kind: DelayKind, base: &Delays) -> Result<Crossings> {
    let parts = Parts::new(d, p)?;
    let pi = std::f64::consts::PI;
    let span = pi - 2.0 * EDGE;
    let other = base.observer + base.input + base.computation;
    let k = CROSSING_GRID.max(16 * (other + p.a.nrows() + d.a.nrows()));
    let mut grid: Vec<f64> = (0..=k).map(|i| EDGE + span * i as f64 / k as f64).collect();
    for z in near_poles(d, p, kind, base)? {
        let w = z.arg().abs();
        let width = (z.norm() - 1.0).abs().max(1e-9);
        let step = width / 16.0;
        for i in -800i32..=800 {
            let x = w + step * i as f64;
            if x > EDGE && x < pi - EDGE {
                grid.push(x);
            }
        }
    }
    grid.sort_by(f64::total_cmp);
    grid.dedup();
    let eval = |w: f64| -> Option<usize> { transfer_eigenvalues(&parts, kind, base, w).map(|e| outside(&e)) };
    // a pole exactly on a grid point: step off it
    let eval_near = |w: f64| -> Result<(f64, usize)> {
        for t in 0..8 {
            let x = w + 1e-12 * (t as f64) * (1.0 + w);
            if let Some(c) = eval(x) {
                return Ok((x, c));
            }
        }
        Err(Error::Numerical {
            detail: format!("the loop transfer of the delay-free loop cannot be evaluated near ω = {w}"),
        })
    };
    let (omega0, cut) = eval_near(grid[0])?;
    let mut list = Vec::new();
    let (mut wl, mut cl) = (omega0, cut);
    for &w in &grid[1..] {
        let (wr, cr) = eval_near(w)?;
        if cr != cl {
            bisect(&parts, kind, base, (wl, cl), (wr, cr), &mut list, 0);
        }
        (wl, cl) = (wr, cr);
    }
    list.sort_by(|a, b| a.omega.total_cmp(&b.omega));
    Ok(Crossings { list, cut, omega0 })
}

/// Finds the crossings between `(wl, cl)` and `(wr, cr)` (counts outside the circle at either end) by
/// bisection, and records each with its phase.
fn bisect(
    parts: &Parts,
    kind: DelayKind,
    base: &Delays,
    (wl, cl): (f64, usize),
    (wr, cr): (f64, usize),
    out: &mut Vec<Crossing>,
    depth: usize,
) {
    if cl == cr {
        return;
    }
    let mid = 0.5 * (wl + wr);
    let cm = if depth < 60 && mid > wl && mid < wr {
        transfer_eigenvalues(parts, kind, base, mid).map(|e| outside(&e))
    } else {
        None
    };
    match cm {
        Some(cm) => {
            bisect(parts, kind, base, (wl, cl), (mid, cm), out, depth + 1);
            bisect(parts, kind, base, (mid, cm), (wr, cr), out, depth + 1);
        }
        None => {
            // converged: the eigenvalues nearest the unit circle at the midpoint are the ones crossing
            let Some(mut ev) = transfer_eigenvalues(parts, kind, base, mid) else {
                return;
            };
            ev.sort_by(|a, b| (a.norm() - 1.0).abs().total_cmp(&(b.norm() - 1.0).abs()));
            let rising = cr > cl;
            for z in ev.iter().take(cl.abs_diff(cr)) {
                let theta = z.arg().rem_euclid(std::f64::consts::TAU);
                out.push(Crossing {
                    omega: mid,
                    theta,
                    rising,
                });
            }
        }
    }
}

/// Roots of `det(zI − M)` on or outside the unit circle for the delays: the eigenvalues of `M` where its order
/// is within [`MAX_EIGEN_ORDER`] (with `ρ(M)`), else the argument principle on `det T` (module docs).
///
/// # Errors
/// Those of the loop's validation; [`Error::Parameter`] for the predictor or a delay over
/// [`MAX_MARGIN_DELAY`]; [`Error::Numerical`] when a root lies on the unit circle within the resolution of the
/// count.
pub fn exact_check(d: &Design, p: &Plant, dl: &Delays, varied: usize) -> Result<Check> {
    let dm = crate::analysis::stability::Dims::of(d, p);
    if loop_order_for(dm, dl) <= MAX_EIGEN_ORDER {
        let ev = eig::eigenvalues(&loop_matrix_for(d, p, dl)?.m)?;
        let rho = ev.iter().map(|z| z.norm()).fold(0.0, f64::max);
        return Ok(Check {
            delay: varied,
            unstable_roots: ev.iter().filter(|z| !(z.norm() < 1.0)).count(),
            rho: Some(rho),
        });
    }
    Ok(Check {
        delay: varied,
        unstable_roots: unstable_count(d, p, dl)?,
        rho: None,
    })
}

/// Roots of `det(zI − M)` outside the unit circle by the argument principle on `det T(e^{jω})` (module docs),
/// whatever the order of `M`.
///
/// # Errors
/// As [`exact_check`].
pub fn unstable_count(d: &Design, p: &Plant, dl: &Delays) -> Result<usize> {
    if dl.predictor {
        return Err(Error::parameter(
            "predictor",
            "the structured root count covers the loop without the predicting observer",
        ));
    }
    for (arg, v) in [
        ("observer_delay", dl.observer),
        ("input_delay", dl.input),
        ("computation_delay", dl.computation),
    ] {
        if v > MAX_MARGIN_DELAY {
            return Err(Error::parameter(
                arg,
                format!("must be at most {MAX_MARGIN_DELAY} samples, got {v}"),
            ));
        }
    }
    let parts = Parts::new(d, p)?;
    let size = parts.ap.nrows() + parts.f.nrows();
    let mut t = DMatrix::zeros(size, size);
    let k = 8 * (dl.observer + dl.input + dl.computation + size) + 64;
    let pi = std::f64::consts::PI;
    let mut eval = |w: f64| parts.char_det(dl, w, &mut t);
    let mut g0 = eval(0.0);
    let mut w0 = 0.0;
    let mut total = 0.0;
    for i in 1..=k {
        let w1 = pi * i as f64 / k as f64;
        let g1 = eval(w1);
        total += turn(&mut eval, (w0, g0), (w1, g1), 0)?;
        (w0, g0) = (w1, g1);
    }
    let wind = total / pi;
    let rounded = wind.round();
    if !((wind - rounded).abs() < 1e-6) {
        return Err(Error::Numerical {
            detail: format!("the winding number of det T on the unit circle is {wind}, not an integer"),
        });
    }
    let z = size as i64 - rounded as i64;
    if z < 0 {
        return Err(Error::Numerical {
            detail: format!("the argument principle counted {z} roots outside the unit circle"),
        });
    }
    Ok(z as usize)
}

/// The change of `arg g` from `a` to `b`, refined where it turns by more than `π/4` or its modulus changes by
/// more than a factor `e`.
fn turn(eval: &mut impl FnMut(f64) -> C, (wa, ga): (f64, C), (wb, gb): (f64, C), depth: usize) -> Result<f64> {
    let bad = |g: C| !(g.norm() > 0.0) || !g.re.is_finite() || !g.im.is_finite();
    if bad(ga) || bad(gb) {
        return Err(Error::Numerical {
            detail: format!("det(zI − M) vanishes or overflows on the unit circle near ω = {wa}: a root on the circle"),
        });
    }
    let step = (gb / ga).arg();
    let smooth = step.abs() <= std::f64::consts::FRAC_PI_4 && (gb.norm() / ga.norm()).ln().abs() <= 1.0;
    if smooth {
        return Ok(step);
    }
    if depth >= 40 {
        if step.abs() < 0.5 * std::f64::consts::PI {
            return Ok(step);
        }
        return Err(Error::Numerical {
            detail: format!("the phase of det(zI − M) turns by {step} within 2^-40 of ω = {wa}: a root on the circle"),
        });
    }
    let wm = 0.5 * (wa + wb);
    let gm = eval(wm);
    Ok(turn(eval, (wa, ga), (wm, gm), depth + 1)? + turn(eval, (wm, gm), (wb, gb), depth + 1)?)
}

/// The delay margin of the delay `kind` (the other delays as in `base`) over `0..=max_delay`, from the gain
/// crossings of the delay-free loop, confirmed by [`exact_check`] at the first unstable delay, its two
/// neighbours and at `0` (or at `0` and `max_delay` when none is unstable).
///
/// # Errors
/// [`Error::Parameter`] naming `max_delay` over [`MAX_MARGIN_DELAY`] or `predictor` with the predicting
/// observer; those of [`crossings`] and [`exact_check`]; [`Error::Numerical`] when an exact check disagrees
/// with the prediction.
pub fn frequency_margin(
    d: &Design,
    p: &Plant,
    kind: DelayKind,
    max_delay: usize,
    base: &Delays,
) -> Result<FrequencyMargin> {
    if max_delay > MAX_MARGIN_DELAY {
        return Err(Error::parameter(
            "max_delay",
            format!("must be at most {MAX_MARGIN_DELAY} samples, got {max_delay}"),
        ));
    }
    if base.predictor {
        return Err(Error::parameter(
            "predictor",
            "the frequency-response margin covers the loop without the predicting observer (its loop transfer \
             depends on the delay through A^d); the exact scan covers it",
        ));
    }
    let at = |j: usize| exact_check(d, p, &kind.set(base, j), j);
    let zero = at(0)?;
    let crossings = crossings(d, p, kind, base)?;
    let mut checks = vec![zero];
    if zero.unstable_roots > 0 {
        return Ok(FrequencyMargin {
            margin: None,
            first_unstable: Some(0),
            unbounded: false,
            crossings,
            checks,
        });
    }
    let predict = |j: usize| zero.unstable_roots as i64 + crossings.change(j);
    let first = (1..=max_delay).find(|&j| predict(j) != 0);
    let confirm = |j: usize, checks: &mut Vec<Check>| -> Result<()> {
        let c = at(j)?;
        let want = predict(j);
        checks.push(c);
        if c.unstable_roots as i64 != want {
            return Err(Error::Numerical {
                detail: format!(
                    "at a delay of {j} samples the frequency response predicts {want} unstable roots and the exact \
                     count finds {}; the exact scan (rho=True) is the reference",
                    c.unstable_roots
                ),
            });
        }
        Ok(())
    };
    match first {
        Some(j) => {
            if j > 1 {
                confirm(j - 1, &mut checks)?;
            }
            confirm(j, &mut checks)?;
            if j < MAX_MARGIN_DELAY {
                confirm(j + 1, &mut checks)?;
            }
            Ok(FrequencyMargin {
                margin: Some(j - 1),
                first_unstable: Some(j),
                unbounded: false,
                crossings,
                checks,
            })
        }
        None => {
            if max_delay > 0 {
                confirm(max_delay, &mut checks)?;
            }
            Ok(FrequencyMargin {
                margin: Some(max_delay),
                first_unstable: None,
                unbounded: crossings.small_gain(),
                crossings,
                checks,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::stability::delay_rhos_for;
    use crate::testutil::rnd;

    /// A random design with `m` inputs and `p` outputs (`G = Bᵀ + 0.3 R`, a small observer gain, `γ_i` spread
    /// over `(-0.5, 0.9)`) and a plant perturbed from it.
    fn random_loop(n: usize, m: usize, q: usize, seed: &mut u64) -> (Design, Plant) {
        let a = DMatrix::from_fn(n, n, |_, _| rnd(seed) / n as f64);
        let b = DMatrix::from_fn(n, m, |_, _| rnd(seed));
        let g = b.transpose() + DMatrix::from_fn(m, n, |_, _| 0.3 * rnd(seed));
        let d = Design {
            c: DMatrix::from_fn(q, n, |_, _| rnd(seed)),
            h: DMatrix::from_fn(n, q, |_, _| 0.2 * rnd(seed)),
            a,
            b,
            g,
            k: (0..m).map(|_| 0.8 - 0.7 * rnd(seed)).collect(),
            phi: vec![1.0; m],
        };
        let p = Plant {
            a: d.a.map(|v| v * (1.0 + 0.05 * rnd(seed))),
            b: d.b.clone(),
            c: d.c.clone(),
        };
        (d, p)
    }

    fn scan_counts(d: &Design, p: &Plant, kind: DelayKind, base: &Delays, top: usize) -> Vec<usize> {
        (0..=top)
            .map(|j| {
                let ev = eig::eigenvalues(&loop_matrix_for(d, p, &kind.set(base, j)).unwrap().m).unwrap();
                ev.iter().filter(|z| !(z.norm() < 1.0)).count()
            })
            .collect()
    }

    #[test]
    fn predicted_counts_are_the_eigenvalue_counts_at_every_delay() {
        let mut seed = 7u64;
        let mut seen_change = false;
        for &(n, m, q) in &[(2, 1, 1), (3, 1, 1), (3, 2, 1), (3, 1, 2), (4, 2, 2), (4, 3, 2)] {
            for kind in [DelayKind::Observer, DelayKind::Input, DelayKind::Computation] {
                let (d, p) = random_loop(n, m, q, &mut seed);
                let base = kind.set(&Delays::new(1, 1), 0);
                let counts = scan_counts(&d, &p, kind, &base, 12);
                let cr = crossings(&d, &p, kind, &base).unwrap();
                for (j, &want) in counts.iter().enumerate() {
                    let got = counts[0] as i64 + cr.change(j);
                    assert_eq!(got, want as i64, "n={n} m={m} p={q} {kind:?} delay {j}: {cr:?}");
                    // the structured count, whatever the order
                    assert_eq!(unstable_count(&d, &p, &kind.set(&base, j)).unwrap(), want);
                }
                seen_change |= counts.iter().any(|&c| c != counts[0]);
            }
        }
        assert!(
            seen_change,
            "no loop changed its count over the delays: the test is vacuous"
        );
    }

    #[test]
    fn the_margin_is_the_stable_prefix_of_the_scan() {
        let mut seed = 19u64;
        for &(n, m, q) in &[(2, 1, 1), (3, 2, 2), (4, 1, 3)] {
            for kind in [DelayKind::Observer, DelayKind::Input, DelayKind::Computation] {
                let (d, p) = random_loop(n, m, q, &mut seed);
                let rhos = delay_rhos_for(&d, &p, kind, 20, &Delays::default(), 0..21).unwrap();
                let fm = frequency_margin(&d, &p, kind, 20, &Delays::default()).unwrap();
                assert_eq!(fm.margin, crate::analysis::stability::delay_margin(&rhos), "{kind:?}");
            }
        }
    }

    #[test]
    fn a_constant_gain_above_one_adds_an_unstable_root_per_sample() {
        // Scalar loop with L₀ of modulus above 1 everywhere: Z(δ) = δ (z^δ = λ has δ roots outside).
        let one = nalgebra::DVector::from_element(1, 1.0);
        // a = 0, observer pole 0 (h = 0, c = 1): L₀ = L (z)⁻¹ (B + H P) = L/z; γ = -3, G = 1, B = 1 → L = γ - a = -3
        let d = Design::siso(
            DMatrix::from_element(1, 1, 0.0),
            &one,
            &one,
            &nalgebra::DVector::from_element(1, 0.0),
            &one,
            4.0,
            1.0,
        );
        let p = Plant::from(&d);
        let cr = crossings(&d, &p, DelayKind::Observer, &Delays::default()).unwrap();
        assert!(cr.list.is_empty() && cr.cut == 1, "{cr:?}");
        for j in 0..6 {
            assert_eq!(cr.change(j), j as i64);
        }
        let fm = frequency_margin(&d, &p, DelayKind::Observer, 10, &Delays::default()).unwrap();
        assert_eq!(fm.margin, None); // |γ| = 3: unstable without delay already
    }

    #[test]
    fn the_predictor_and_delays_over_the_limit_are_refused_by_name() {
        let mut seed = 3u64;
        let (d, p) = random_loop(2, 1, 1, &mut seed);
        let pred = Delays {
            predictor: true,
            ..Delays::default()
        };
        let e = frequency_margin(&d, &p, DelayKind::Observer, 5, &pred)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("predictor: "), "{e}");
        let e = frequency_margin(&d, &p, DelayKind::Observer, MAX_MARGIN_DELAY + 1, &Delays::default())
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("max_delay: "), "{e}");
    }
}
