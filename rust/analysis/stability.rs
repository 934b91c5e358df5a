//! Spectral radius of the boundary-layer loop, the part of the loop its dominant mode belongs to, and the
//! delay margin.

use nalgebra::Complex;

use crate::analysis::loop_matrix::{law_memory, loop_matrix_law, MAX_LOOP_DELAY};
use crate::design::equivalent::equivalent_matrix;
use crate::eig;
use crate::error::{Error, Result};
use crate::system::Delays;
use crate::system::{Design, Law, Plant};

/// Which part of the loop a mode belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// An eigenvalue of `A_eq` (3.12): the tracking error inside the layer.
    Aeq,
    /// An eigenvalue of `A - HC`: the estimation error (3.7).
    Observer,
    /// Neither: created or moved by the delay lines or the model/plant mismatch.
    Delay,
}

impl Part {
    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Part::Aeq => "A_eq",
            Part::Observer => "observer",
            Part::Delay => "delay/mismatch",
        }
    }
}

/// The spectrum of the loop matrix and what dominates it.
#[derive(Clone, Debug)]
pub struct Stability {
    /// Eigenvalues of `M`, sorted by decreasing modulus.
    pub eigenvalues: Vec<Complex<f64>>,
    /// `ρ(M)`.
    pub rho: f64,
    /// The eigenvalue of largest modulus.
    pub dominant: Complex<f64>,
    /// The part it belongs to: the nominal spectrum part (`A_eq` or observer) whose eigenvalue it coincides
    /// with to `1e-6` relative, else [`Part::Delay`]. With neither delay nor mismatch every mode is nominal.
    pub dominant_part: Part,
    /// Distance from the dominant eigenvalue to the nearest nominal eigenvalue.
    pub nominal_distance: f64,
}

/// Tolerance (relative to `max(1, |λ|)`) for a mode to count as a nominal `A_eq` or observer mode.
pub const NOMINAL_TOL: f64 = 1e-6;

/// The largest loop order whose eigenvalues [`stability`], [`delay_rhos`] and the robust search compute.
///
/// The loop matrix is dense and its eigenvalues (a Schur form) cost `O(N³)` for order
/// `N = n_p + n + m (d_c + max(d, d_in)) + p d`: about 0.1 s at `N = 300` and 40 s at `N = 2000` on one core, and
/// [`delay_rhos`] computes one per delay, about `N⁴/8` in all. One call of [`stability`] is not interruptible, so
/// the order is bounded where a call still returns in a fraction of a second (observer delays up to about 145
/// samples on the 4-state beam). [`crate::loop_matrix`] alone builds matrices up to [`MAX_LOOP_DELAY`] samples.
pub const MAX_EIGEN_ORDER: usize = 300;

/// The sizes the loop matrix's order depends on: model and plant orders, inputs `m` and outputs `p`, and the
/// order of the law's memory ([`law_memory`]).
#[derive(Clone, Copy, Debug)]
pub struct Dims {
    pub n: usize,
    pub np: usize,
    pub m: usize,
    pub p: usize,
    pub memory: usize,
}

impl Dims {
    /// The sizes of a design and a plant.
    pub fn of(d: &Design, p: &Plant) -> Self {
        Dims {
            n: d.a.nrows(),
            np: p.a.nrows(),
            m: d.b.ncols(),
            p: d.c.nrows(),
            memory: 0,
        }
    }

    /// The sizes of a design and a plant under a switching law.
    ///
    /// # Errors
    /// [`law_memory`]'s, for a law the loop matrix does not model.
    pub fn of_law(d: &Design, p: &Plant, law: &Law) -> Result<Self> {
        Ok(Dims {
            memory: law_memory(law, d.b.ncols())?,
            ..Dims::of(d, p)
        })
    }
}

/// The order `n_p + n + m max(d, d_in) + p d` of the loop matrix without a computational delay.
pub fn loop_order(dm: Dims, observer_delay: usize, input_delay: usize) -> usize {
    loop_order_for(dm, &Delays::new(observer_delay, input_delay))
}

/// The order `n_p + n + m (d_c + max(d, d_in)) + p d` of the loop matrix (and the law's memory).
pub fn loop_order_for(dm: Dims, dl: &Delays) -> usize {
    dm.np
        .saturating_add(dm.n)
        .saturating_add(dm.memory)
        .saturating_add(
            dl.computation
                .saturating_add(dl.observer.max(dl.input))
                .saturating_mul(dm.m),
        )
        .saturating_add(dl.observer.saturating_mul(dm.p))
}

/// Refuses, naming `arg`, a loop whose order exceeds [`MAX_EIGEN_ORDER`]; `largest` is the largest value of
/// `arg` that would be accepted, for the message.
fn eigen_order(arg: &str, dm: Dims, dl: &Delays, largest: Option<usize>) -> Result<()> {
    let (od, id) = (dl.observer, dl.input);
    let order = loop_order_for(dm, dl);
    if order <= MAX_EIGEN_ORDER {
        return Ok(());
    }
    let most = match largest {
        Some(v) => format!("; at most {v} samples here"),
        None => String::new(),
    };
    Err(Error::parameter(
        arg,
        format!(
            "with observer_delay = {od}, input_delay = {id} and computation_delay = {} the loop matrix has order \
             {order} (n_p + n + m (d_c + max(d, d_in)) + p d{}); its eigenvalues are computed up to order {MAX_EIGEN_ORDER} (their cost \
             grows like the cube of the order){most}",
            dl.computation,
            if dm.memory > 0 { " + m for the law's memory" } else { "" }
        ),
    ))
}

/// The largest delay `j` of the kind `vary` (the others as in `base`) whose loop order is within
/// [`MAX_EIGEN_ORDER`], if any.
fn largest_delay(dm: Dims, vary: DelayKind, base: &Delays) -> Option<usize> {
    (0..=MAX_EIGEN_ORDER)
        .take_while(|&j| loop_order_for(dm, &vary.set(base, j)) <= MAX_EIGEN_ORDER)
        .last()
}

/// Refuses delays whose loop (orders and channels `dm`) exceeds [`MAX_EIGEN_ORDER`], naming the largest
/// delay and its largest accepted value. Delays beyond [`MAX_LOOP_DELAY`] are left to the loop matrix's message.
pub(crate) fn check_loop_order(dm: Dims, dl: &Delays) -> Result<()> {
    if dl.observer.max(dl.input).max(dl.computation) > MAX_LOOP_DELAY {
        return Ok(());
    }
    let (arg, vary) = if dl.observer >= dl.input && dl.observer >= dl.computation {
        ("observer_delay", DelayKind::Observer)
    } else if dl.input >= dl.computation {
        ("input_delay", DelayKind::Input)
    } else {
        ("computation_delay", DelayKind::Computation)
    };
    eigen_order(arg, dm, dl, largest_delay(dm, vary, dl))
}

/// `A_eq` of the design: (3.12) for one input (computed as `equivalent_matrix` does), and
/// `A - B (G B)⁻¹ (G A - Γ G)` for several, `Γ = diag(1 - K_i/φ_i)`; with Su et al.'s law the nominal loop of the
/// estimate and the law's memory, `[A + B L₋, B; R, I]` ([`crate::analysis::loop_matrix`]).
pub(crate) fn layer_matrix_law(d: &Design, law: &Law) -> Result<nalgebra::DMatrix<f64>> {
    if law_memory(law, d.inputs())? == 0 {
        return layer_matrix(d);
    }
    let (n, m) = (d.a.nrows(), d.inputs());
    let minus = Design {
        k: vec![2.0; m],
        phi: vec![1.0; m],
        ..d.clone()
    };
    let (_, inv) = crate::validate::surface_gb_matrix(&d.g, &d.b)?;
    let r = -(nalgebra::DMatrix::from_row_slice(m, m, &inv) * &d.g);
    let mut out = nalgebra::DMatrix::zeros(n + m, n + m);
    out.view_mut((0, 0), (n, n)).copy_from(&layer_matrix(&minus)?);
    out.view_mut((0, n), (n, m)).copy_from(&d.b);
    out.view_mut((n, 0), (m, n)).copy_from(&r);
    out.view_mut((n, n), (m, m)).fill_with_identity();
    Ok(out)
}

/// `A_eq` of the design with the boundary-layer law ([`layer_matrix_law`]).
pub(crate) fn layer_matrix(d: &Design) -> Result<nalgebra::DMatrix<f64>> {
    if d.inputs() == 1 {
        let gamma = 1.0 - d.k[0] / d.phi[0];
        return equivalent_matrix(&d.a, &d.b, &d.g, &[gamma]);
    }
    // A + B L with the layer's gain L = (G B)⁻¹ (Γ G - G A).
    Ok(&d.a + &d.b * crate::analysis::loop_matrix::layer_gain(d)?)
}

/// Eigenvalues, ρ and the dominant part of the loop with the given delays.
///
/// # Errors
/// Those of [`crate::loop_matrix`], and [`Error::Parameter`] for a loop of order above [`MAX_EIGEN_ORDER`], naming the
/// larger delay.
pub fn stability(d: &Design, p: &Plant, observer_delay: usize, input_delay: usize) -> Result<Stability> {
    stability_for(d, p, &Delays::new(observer_delay, input_delay))
}

/// [`stability`] with every delay and the predictor.
///
/// # Errors
/// As [`stability`].
pub fn stability_for(d: &Design, p: &Plant, delays: &Delays) -> Result<Stability> {
    stability_law(d, p, delays, &Law::BoundaryLayer)
}

/// [`stability_for`] under a switching law the loop matrix models ([`loop_matrix_law`]); with Su et al.'s law
/// the nominal part [`Part::Aeq`] is the spectrum of the nominal loop of the estimate and the law's memory,
/// `[A + B L₋, B; R, I]` ([`crate::analysis::loop_matrix`]).
///
/// # Errors
/// As [`stability`], and [`law_memory`]'s.
pub fn stability_law(d: &Design, p: &Plant, delays: &Delays, law: &Law) -> Result<Stability> {
    check_loop_order(Dims::of_law(d, p, law)?, delays)?;
    let lm = loop_matrix_law(d, p, delays, law)?;
    let mut ev = eig::eigenvalues(&lm.m)?;
    ev.sort_by(|a, b| {
        b.norm()
            .total_cmp(&a.norm())
            .then(a.re.total_cmp(&b.re))
            .then(a.im.total_cmp(&b.im))
    });
    let dominant = ev[0];
    let aeq = eig::eigenvalues(&layer_matrix_law(d, law)?)?;
    let obs = eig::eigenvalues(&(&d.a - &d.h * &d.c))?;
    let nearest = |set: &[Complex<f64>]| set.iter().map(|z| (z - dominant).norm()).fold(f64::INFINITY, f64::min);
    let (da, dobs) = (nearest(&aeq), nearest(&obs));
    let tol = NOMINAL_TOL * dominant.norm().max(1.0);
    let dominant_part = if da <= tol && da <= dobs {
        Part::Aeq
    } else if dobs <= tol {
        Part::Observer
    } else {
        Part::Delay
    };
    Ok(Stability {
        rho: dominant.norm(),
        eigenvalues: ev,
        dominant,
        dominant_part,
        nominal_distance: da.min(dobs),
    })
}

/// Which delay [`delay_rhos`] varies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DelayKind {
    /// Observer-input delay `d`.
    Observer,
    /// Unseen plant-input delay `d_in`.
    Input,
    /// Seen plant-input (computational) delay `d_c`.
    Computation,
}

impl DelayKind {
    /// `base` with this delay set to `j`.
    pub fn set(self, base: &Delays, j: usize) -> Delays {
        let mut dl = *base;
        match self {
            DelayKind::Observer => dl.observer = j,
            DelayKind::Input => dl.input = j,
            DelayKind::Computation => dl.computation = j,
        }
        dl
    }

    /// `Delays` with this delay `j` and `other` as the other delay of a two-delay scan: the input delay for
    /// [`DelayKind::Observer`], the observer delay for the two others.
    fn pair(self, j: usize, other: usize) -> Delays {
        match self {
            DelayKind::Observer => Delays::new(j, other),
            DelayKind::Input => Delays::new(other, j),
            DelayKind::Computation => Delays {
                observer: other,
                computation: j,
                ..Delays::default()
            },
        }
    }
}

/// `ρ(M)` for the varied delay `0, 1, …, max_delay` (the other held at `other`: the input delay when the
/// observer delay varies, else the observer delay).
pub fn delay_rhos(d: &Design, p: &Plant, kind: DelayKind, max_delay: usize, other: usize) -> Result<Vec<f64>> {
    delay_rhos_in(d, p, kind, max_delay, other, 0..max_delay.saturating_add(1))
}

/// `ρ(M)` for the varied delays of `range` (within `0..=max_delay`), the other held at `other`: one piece of
/// [`delay_rhos`], so that a caller can scan a long range in pieces (and stop between them).
///
/// # Errors
/// As [`delay_rhos_for`].
pub fn delay_rhos_in(
    d: &Design,
    p: &Plant,
    kind: DelayKind,
    max_delay: usize,
    other: usize,
    range: std::ops::Range<usize>,
) -> Result<Vec<f64>> {
    delay_rhos_for(d, p, kind, max_delay, &kind.pair(0, other), range)
}

/// `ρ(M)` for the delay of the kind `kind` set to each of `range` (within `0..=max_delay`), the other delays and
/// the predictor as in `base`. `max_delay` and `base` are checked whole, whatever the piece, so a scan that
/// cannot finish is refused before it starts.
///
/// # Errors
/// [`Error::Parameter`] naming `max_delay` or `other_delay` when a loop of the scan exceeds [`MAX_EIGEN_ORDER`]
/// (the message gives the largest `max_delay` accepted), or `range` when it leaves `0..=max_delay`; those of
/// [`crate::analysis::loop_matrix::loop_matrix_for`].
pub fn delay_rhos_for(
    d: &Design,
    p: &Plant,
    kind: DelayKind,
    max_delay: usize,
    base: &Delays,
    range: std::ops::Range<usize>,
) -> Result<Vec<f64>> {
    delay_rhos_law(d, p, kind, max_delay, base, range, &Law::BoundaryLayer)
}

/// [`delay_rhos_for`] under a switching law the loop matrix models ([`loop_matrix_law`]).
///
/// # Errors
/// As [`delay_rhos_for`], and [`law_memory`]'s.
pub fn delay_rhos_law(
    d: &Design,
    p: &Plant,
    kind: DelayKind,
    max_delay: usize,
    base: &Delays,
    range: std::ops::Range<usize>,
    law: &Law,
) -> Result<Vec<f64>> {
    // The order limit is the one that binds (an order of at most MAX_EIGEN_ORDER holds every delay below
    // MAX_LOOP_DELAY), so it is checked first and its message quotes the largest delay accepted here.
    const _: () = assert!(MAX_EIGEN_ORDER <= MAX_LOOP_DELAY);
    let base0 = kind.set(base, 0);
    let dm = Dims::of_law(d, p, law)?;
    eigen_order("other_delay", dm, &base0, None)?;
    eigen_order(
        "max_delay",
        dm,
        &kind.set(base, max_delay),
        largest_delay(dm, kind, base),
    )?;
    if range.start > range.end || range.end > max_delay.saturating_add(1) {
        return Err(Error::parameter(
            "range",
            format!("{}..{} is not within 0..={max_delay}", range.start, range.end),
        ));
    }
    range
        .map(|j| eig::spectral_radius(&loop_matrix_law(d, p, &kind.set(base, j), law)?.m))
        .collect()
}

/// The delay margin: the largest `j` such that the loop is stable for every delay `0..=j`, or `None` when it
/// is unstable already without it.
pub fn delay_margin(rhos: &[f64]) -> Option<usize> {
    let first_unstable = rhos.iter().position(|r| !(*r < 1.0)).unwrap_or(rhos.len());
    first_unstable.checked_sub(1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    #[test]
    fn margin_counts_the_stable_prefix() {
        assert_eq!(delay_margin(&[0.9, 0.95, 1.01, 0.9]), Some(1));
        assert_eq!(delay_margin(&[1.2]), None);
        assert_eq!(delay_margin(&[0.5, 0.6]), Some(1));
    }

    fn scalar_loop() -> (Design, Plant) {
        let one = DVector::from_element(1, 1.0);
        let d = Design::siso(
            DMatrix::from_element(1, 1, 0.5),
            &one,
            &one,
            &DVector::from_element(1, 0.2),
            &one,
            0.6,
            1.0,
        );
        let p = Plant::from(&d);
        (d, p)
    }

    #[test]
    fn loops_over_the_eigen_order_are_refused_naming_the_delay() {
        let (d, p) = scalar_loop();
        // order 1 + 1 + 2 d: d = 149 is the largest within 300.
        assert_eq!(stability(&d, &p, 149, 0).unwrap().eigenvalues.len(), 300);
        let e = stability(&d, &p, 150, 0).unwrap_err().to_string();
        assert!(
            e.starts_with("observer_delay: ") && e.contains("at most 149 samples"),
            "{e}"
        );
        let e = stability(&d, &p, 3, 299).unwrap_err().to_string();
        assert!(e.starts_with("input_delay: "), "{e}");
        let e = delay_rhos(&d, &p, DelayKind::Observer, 150, 0).unwrap_err().to_string();
        assert!(e.starts_with("max_delay: "), "{e}");
        let e = delay_rhos(&d, &p, DelayKind::Input, 0, 150).unwrap_err().to_string();
        assert!(e.starts_with("other_delay: "), "{e}");
    }

    #[test]
    fn a_scan_in_pieces_is_the_whole_scan() {
        let (d, p) = scalar_loop();
        let whole = delay_rhos(&d, &p, DelayKind::Input, 12, 2).unwrap();
        let mut pieces = delay_rhos_in(&d, &p, DelayKind::Input, 12, 2, 0..5).unwrap();
        pieces.extend(delay_rhos_in(&d, &p, DelayKind::Input, 12, 2, 5..13).unwrap());
        assert_eq!(whole, pieces);
        assert!(delay_rhos_in(&d, &p, DelayKind::Input, 12, 2, 5..14).is_err());
    }

    #[test]
    fn nominal_loop_is_labelled_by_its_parts() {
        // Scalar plant: A_eq = γ, observer eigenvalue a - h c.
        let one = DVector::from_element(1, 1.0);
        // observer pole 0.8, γ = 0.5
        let d = Design::siso(
            DMatrix::from_element(1, 1, 0.9),
            &one,
            &one,
            &DVector::from_element(1, 0.1),
            &one,
            0.5,
            1.0,
        );
        let p = Plant::from(&d);
        let s = stability(&d, &p, 0, 0).unwrap();
        assert!((s.rho - 0.8).abs() < 1e-12);
        assert_eq!(s.dominant_part, Part::Observer);
        let slow_obs = Design {
            h: DMatrix::from_element(1, 1, 0.6),
            ..d.clone()
        }; // observer pole 0.3
        assert_eq!(stability(&slow_obs, &p, 0, 0).unwrap().dominant_part, Part::Aeq);
        let delayed = stability(&d, &p, 3, 0).unwrap();
        assert_eq!(delayed.eigenvalues.len(), 2 + 3 + 3);
    }

    #[test]
    fn several_inputs_label_the_layer_modes_and_count_the_lines() {
        // Two decoupled scalar channels: A = diag(0.9, 0.7), B = C = I, G = I, H = diag(0.1, 0.5).
        // A_eq = Γ = diag(1 - K_i/φ_i) = diag(0.5, 0.25); observer poles 0.8, 0.2.
        let i2 = DMatrix::identity(2, 2);
        let d = Design {
            a: DMatrix::from_diagonal(&DVector::from_column_slice(&[0.9, 0.7])),
            b: i2.clone(),
            c: i2.clone(),
            h: DMatrix::from_diagonal(&DVector::from_column_slice(&[0.1, 0.5])),
            g: i2.clone(),
            k: vec![0.5, 1.5],
            phi: vec![1.0, 2.0],
        };
        let p = Plant::from(&d);
        let s = stability(&d, &p, 0, 0).unwrap();
        assert!((s.rho - 0.8).abs() < 1e-12, "{}", s.rho);
        assert_eq!(s.dominant_part, Part::Observer);
        let mut ev: Vec<f64> = s.eigenvalues.iter().map(|z| z.re).collect();
        ev.sort_by(f64::total_cmp);
        for (got, want) in ev.iter().zip([0.2, 0.25, 0.5, 0.8]) {
            assert!((got - want).abs() < 1e-12, "{ev:?}");
        }
        // Delay lines of m = 2 and p = 2 values a slot.
        let delayed = stability(&d, &p, 3, 1).unwrap();
        assert_eq!(delayed.eigenvalues.len(), 4 + 2 * 3 + 2 * 3);
        let e = stability(&d, &p, 80, 0).unwrap_err().to_string();
        assert!(
            e.starts_with("observer_delay: ") && e.contains("at most 74 samples"),
            "{e}"
        );
    }
}
