"""Chapter 5 of the thesis, its research programme: three directions, each a design routine of the Rust core.

1. :func:`lqr_surface` — an LQR sliding surface that also penalises the equivalent control
   (``J = E sum (x' Q x + u_eq' R u_eq)`` over the sliding motion), with :func:`sliding_cost` its cost and
   gradient;
2. :func:`ltr_observer` — an LQG/LTR observer (Doyle–Stein fictitious noise ``Q0 + q^2 B B'``), with
   :func:`loop_transfer` measuring the recovery at the plant input;
3. :func:`frequency_shaped_lqsmc` — a frequency-shaped surface: ``lqsmc`` on the design model augmented with
   weighting filters, one per weighted signal (:class:`WeightingFilter`, :func:`resonant_filter`), run through
   the ordinary loop by
   :meth:`FrequencyShapedDesign.controller` and :meth:`FrequencyShapedDesign.desired_states`.

All three take ``m >= 1`` inputs and ``p >= 1`` outputs: ``B`` of shape ``(n,)`` or ``(n, m)``, ``C`` of shape
``(n,)`` or ``(p, n)``, surfaces ``G`` of shape ``(n,)`` or ``(m, n)``, observer gains ``H`` of shape ``(n,)`` or
``(n, p)``; one channel gives and gets 1-D arrays, several give and get 2-D ones. Surfaces for ``m > 1`` start
from the regular-form design of :func:`obdsmc.lqsmc`. What does not generalise is refused with an
:class:`~obdsmc.ObdsmcError` that says why: ``m = n`` inputs in :func:`sliding_cost` (no free surface parameter),
``B`` with dependent columns, and more than ``m`` weighted signals whose filters share a pole in
:func:`frequency_shaped_lqsmc` (the augmented model is then not controllable). ``obdsmc reproduce`` compares the
three on the thesis's single-input beam (``chapter5.md``, :mod:`obdsmc.reproduce.chapter5`).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt

from obdsmc import _core, _scenario
from obdsmc import _validate as v
from obdsmc._core import ParameterError, ShapeError
from obdsmc._typing import C128, F64
from obdsmc.control import Controller
from obdsmc.design import AccuracyWarning
from obdsmc.system import Model, ModelLike, io_matrix, require_model

__all__ = [
    "FrequencyShapedDesign",
    "LoopTransfer",
    "LqrSurface",
    "SlidingCost",
    "WeightingFilter",
    "frequency_shaped_lqsmc",
    "loop_transfer",
    "lqr_surface",
    "ltr_observer",
    "resonant_filter",
    "sliding_cost",
]


def _x0(X0: npt.ArrayLike | None) -> F64 | None:
    return None if X0 is None else v.matrix(X0, "X0")


def _order(A: npt.ArrayLike) -> tuple[F64, int]:
    """``A`` as a float64 matrix and its order (the core checks it is square and finite)."""
    a = v.matrix(A, "A")
    return a, int(a.shape[0])


def _inputs(B: npt.ArrayLike, n: int) -> tuple[F64, int]:
    """``B`` as an ``(n, m)`` matrix and ``m``."""
    b = io_matrix(B, "B", n, column=True).reshape(n, -1)
    return np.ascontiguousarray(b), int(b.shape[1])


def _outputs(C: npt.ArrayLike, n: int) -> tuple[F64, int]:
    """``C`` as a ``(p, n)`` matrix and ``p``."""
    c = io_matrix(C, "C", n, column=False).reshape(-1, n)
    return np.ascontiguousarray(c), int(c.shape[0])


def _surface(G: npt.ArrayLike, n: int, m: int) -> F64:
    """``G`` as an ``(m, n)`` matrix: ``(n,)`` or ``(1, n)`` for one input."""
    g = io_matrix(G, "G", n, column=False).reshape(-1, n)
    if g.shape[0] != m:
        raise ShapeError(f"G: must have shape (m, n) = ({m}, {n}) (one row per input), got {np.shape(G)}")
    return np.ascontiguousarray(g)


def _square_weight(x: object, name: str, size: int, what: str) -> F64:
    """A number (as a 1 x 1 array, meaning ``x I``) or a ``size x size`` matrix."""
    if np.ndim(x) == 0 or (np.ndim(x) == 1 and np.size(x) == 1):  # type: ignore[arg-type]
        return np.array([[v.scalar(x, name)]])
    w = v.matrix(x, name)
    if w.shape != (size, size):
        raise ShapeError(f"{name}: must be a number or of shape ({size}, {size}) ({what}), got {w.shape}")
    return w


def _rows(x: F64, m: int) -> F64:
    """An ``(m, n)`` result: 1-D for one row."""
    return cast(F64, x[0] if m == 1 else x)


def _starts(x: object) -> int:
    if not v.whole(x) or not 1 <= int(x) <= 64:  # type: ignore[call-overload]
        raise ParameterError(f"starts: must be a whole number between 1 and 64, got {x!r}")
    n: int = int(x)  # type: ignore[call-overload]
    return n


@dataclass(frozen=True)
class SlidingCost:
    """The cost of a surface over its sliding motion (see :func:`sliding_cost`).

    Attributes
    ----------
    cost : float
        ``J``; ``inf`` when the sliding motion is not stable.
    gradient : ndarray, shape (n,) or (m, n)
        ``dJ/dG`` at the normalised ``G`` (``G B = I``), its rows projected onto the complement of ``range B``
        (the directions that change the surface); zeros when unstable.
    G : ndarray, shape (n,) or (m, n)
        The surface normalised to ``G B = I`` (``G B = 1`` for one input).
    radius : float
        Spectral radius of ``A_s`` (3.11), the sliding motion.
    """

    cost: float
    gradient: F64
    G: F64
    radius: float


def sliding_cost(A: npt.ArrayLike, B: npt.ArrayLike, Q: npt.ArrayLike, R: float | npt.ArrayLike,
                 G: npt.ArrayLike, *, X0: npt.ArrayLike | None = None) -> SlidingCost:
    """The cost of the surface ``G`` over its sliding motion, with a penalty on the equivalent control.

    With ``G`` normalised to ``G B = I_m``, the equivalent control (Section 3.5) is ``u_eq = -G A x`` and the
    sliding motion ``x(k+1) = A_s x(k)``, ``A_s = (I - B G) A`` (3.11). Then

        ``J = E sum_(k >= k_s) (x' Q x + u_eq' R u_eq) = tr(P Pi X0 Pi')``,
        ``P = A_s' P A_s + Q + A' G' R G A``,  ``Pi = I - B G``,

    where the sliding motion starts at ``x(k_s) = Pi x0``: an initial state of covariance ``X0`` moved along
    ``range B`` onto the surface. ``J`` depends on the surface (the kernel of ``G``) only, not on the scale or
    mixing of the rows of ``G``. The gradient, as in output-feedback LQR, with ``S = A_s S A_s' + Pi X0 Pi'``:
    ``dJ/dG = -2 B' P A_s S A' + 2 R G A S A' - 2 B' P Pi X0``, its rows projected onto the complement of
    ``range B``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,), (n, 1) or (n, m)
        Full column rank, ``m < n``.
    Q : array_like, shape (n, n)
        Symmetric positive semidefinite state weight.
    R : float or array_like, shape (m, m)
        Weight on the equivalent control: a number ``r >= 0`` (meaning ``r I_m``) or a symmetric positive
        semidefinite ``(m, m)`` matrix.
    G : array_like, shape (n,) or (m, n)
        The surface (any scale; ``J`` does not depend on it).
    X0 : array_like, shape (n, n), optional
        Covariance of the initial state before it is moved onto the surface (default ``I``); it must excite every
        direction of the sliding motion.

    Returns
    -------
    SlidingCost
        ``G`` and ``gradient`` 1-D for one input, ``(m, n)`` for several.

    Raises
    ------
    WeightError
        ``Q``, a matrix ``R`` or ``X0`` not symmetric positive semidefinite, or ``X0`` missing a direction of the
        sliding motion.
    ParameterError
        A number ``R`` negative or not finite; ``B`` with dependent columns; as many inputs as states (``m = n``:
        the sliding motion is ``x = 0`` and the surface has no free parameter).
    SurfaceError
        ``G B`` singular.
    ShapeError, NonFiniteError
        Bad shapes or entries.

    Examples
    --------
    The ``lqsmc`` surface is stationary for ``R = 0``, with one input and with two:

    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> Q = np.diag([5.0, 100])
    >>> c = obdsmc.sliding_cost(m.A, m.B, Q, 0.0, obdsmc.lqsmc(m.A, m.B, Q))
    >>> bool(np.linalg.norm(c.gradient) * np.linalg.norm(c.G) < 1e-6 * c.cost), c.radius < 1
    (True, True)
    >>> A = np.diag([1.1, 0.9, 0.5]) + np.diag([0.1, 0.1], 1)
    >>> B = np.array([[1.0, 0], [0, 1], [1, 1]])
    >>> c2 = obdsmc.sliding_cost(A, B, np.eye(3), 0.0, obdsmc.lqsmc(A, B, np.eye(3)))
    >>> c2.G.shape, bool(np.linalg.norm(c2.gradient) < 1e-9 * c2.cost)
    ((2, 3), True)
    """
    a, n = _order(A)
    b, m = _inputs(B, n)
    q = v.matrix(Q, "Q")
    r = _square_weight(R, "R", m, "one row and column per input")
    cost, grad, g, radius = _core.sliding_cost(a, b, q, r, _surface(G, n, m), _x0(X0))
    return SlidingCost(float(cost), _rows(grad, m), _rows(g, m), float(radius))


@dataclass(frozen=True)
class LqrSurface:
    """The result of :func:`lqr_surface`.

    Attributes
    ----------
    G : ndarray, shape (n,) or (m, n)
        The surface, normalised to ``G B = I`` (for one input like ``lqsmc``'s, ``G T = [F | 1]``).
    cost : float
        ``J`` at ``G``.
    gradient : ndarray, shape (n,) or (m, n)
        ``dJ/dG`` at ``G`` (its rows projected onto the complement of ``range B``).
    stationarity : float
        ``|dJ/dG| |G| / J`` (Frobenius norms): zero at an exact stationary point.
    lqsmc_G : ndarray, shape (n,) or (m, n)
        ``lqsmc(A, B, Q)``, the start of the search.
    lqsmc_cost : float
        ``J`` of ``lqsmc_G`` (with the ``u_eq' R u_eq`` term).
    start_costs : ndarray
        The final cost of each start (``inf`` for a start that found no stabilising surface).
    iterations : int
        Newton iterations of the best start.
    """

    G: F64
    cost: float
    gradient: F64
    stationarity: float
    lqsmc_G: F64
    lqsmc_cost: float
    start_costs: F64
    iterations: int


#: Stationarity above which :func:`lqr_surface` warns (:class:`~obdsmc.AccuracyWarning`).
STATIONARITY_LIMIT = 1e-6


def lqr_surface(A: npt.ArrayLike, B: npt.ArrayLike, Q: npt.ArrayLike, R: float | npt.ArrayLike, *,
                X0: npt.ArrayLike | None = None, starts: int = 6, seed: int = 0) -> LqrSurface:
    """The sliding surface that minimises ``J = E sum (x' Q x + u_eq' R u_eq)`` over the sliding motion.

    ``J`` is the cost of :func:`sliding_cost`; the equivalent control ``u_eq = -(G B)^-1 G A x`` keeps the system
    sliding, and ``R`` penalises it (the "LQR approach" the thesis's Chapter 5 proposes). The search runs over the
    ``m (n - m)`` free parameters of a surface normalised to ``G B = I_m`` (``G' = G0' + N Theta``, ``N`` an
    orthonormal basis of the complement of ``range B``): damped Newton steps (Hessian by central differences of
    the exact gradient) with a line search that rejects any step whose sliding motion is not stable, from
    ``starts`` starts — ``lqsmc(A, B, Q)`` (the regular-form design for ``m > 1``), a continuation in ``R`` from
    ``1e-6 R``, and seeded random stabilising perturbations — keeping the lowest cost. ``R = 0`` returns
    ``lqsmc``'s surface (the least cost of the reduced LQ problem); the cost is not convex in ``G``, so a larger
    ``starts`` searches more local minima. For ``m = n`` the sliding motion is ``x = 0``: the result is
    ``lqsmc``'s surface with ``J = 0``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,), (n, 1) or (n, m)
        Full column rank.
    Q : array_like, shape (n, n)
        Symmetric positive semidefinite, with ``lqsmc``'s condition (a positive definite weight on
        ``range B``: ``(T'QT)[n-1, n-1] > 0`` for one input, ``Q22`` of the regular form for several).
    R : float or array_like, shape (m, m)
        A number ``r >= 0`` (meaning ``r I_m``) or a symmetric positive semidefinite ``(m, m)`` matrix.
    X0 : array_like, shape (n, n), optional
        See :func:`sliding_cost` (default ``I``).
    starts : int, optional
        Number of starts, 1 to 64 (default 6).
    seed : int, optional
        Seed of the random starts.

    Returns
    -------
    LqrSurface
        ``G``, ``gradient`` and ``lqsmc_G`` 1-D for one input, ``(m, n)`` for several.

    Warns
    -----
    AccuracyWarning
        When the best start stops with ``stationarity`` above :data:`STATIONARITY_LIMIT` (``1e-6``): the result
        may not be a local minimum (seen for very large ``R``, where the optimum nears the stability boundary).

    Raises
    ------
    WeightError, ParameterError, ShapeError, NonFiniteError, SurfaceError
        As :func:`sliding_cost`; ``starts`` out of range.
    NotControllableError, RiccatiError
        From the ``lqsmc`` start.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> Q = np.diag([5.0, 100])
    >>> s = obdsmc.lqr_surface(m.A, m.B, Q, 1e-3)
    >>> bool(s.cost < s.lqsmc_cost), bool(s.stationarity < 1e-6)
    (True, True)
    >>> bool(np.allclose(obdsmc.lqr_surface(m.A, m.B, Q, 0.0).G, obdsmc.lqsmc(m.A, m.B, Q)))
    True

    Two inputs, a matrix ``R``:

    >>> A = np.diag([1.1, 0.9, 0.5]) + np.diag([0.1, 0.1], 1)
    >>> B = np.array([[1.0, 0], [0, 1], [1, 1]])
    >>> s2 = obdsmc.lqr_surface(A, B, np.eye(3), np.diag([1.0, 0.1]))
    >>> s2.G.shape, bool(np.allclose(s2.G @ B, np.eye(2))), bool(s2.cost < s2.lqsmc_cost)
    ((2, 3), True, True)
    """
    a, n = _order(A)
    b, m = _inputs(B, n)
    q = v.matrix(Q, "Q")
    r = _square_weight(R, "R", m, "one row and column per input")
    out = _core.lqr_surface(a, b, q, r, _x0(X0), _starts(starts), v.seed(seed))
    g, cost, grad, stat, g_lq, cost_lq, costs, its = out
    if not float(stat) <= STATIONARITY_LIMIT:
        warnings.warn(f"lqr_surface: the best start stopped at stationarity |dJ/dG| |G| / J = {float(stat):.2e} > "
                      f"{STATIONARITY_LIMIT:g} after {int(its)} Newton iterations: G may not be a local minimum "
                      "(this happens for very large R, where the optimum nears the stability boundary)",
                      AccuracyWarning, stacklevel=2)
    return LqrSurface(_rows(g, m), float(cost), _rows(grad, m), float(stat), _rows(g_lq, m), float(cost_lq), costs,
                      int(its))


def ltr_observer(A: npt.ArrayLike, B: npt.ArrayLike, C: npt.ArrayLike, q: float, *,
                 Q0: npt.ArrayLike | None = None, Rn: float | npt.ArrayLike = 1.0) -> F64:
    """An LQG/LTR observer gain: the Kalman gain with fictitious process noise ``Q0 + q^2 B B'``.

    Doyle and Stein's recovery at the plant input: ``H(q) = kalman_gain(A, C, Q0 + q^2 B B', Rn)``, in the
    prediction form of the observer (3.2), for ``m`` inputs (``B B'`` of the ``(n, m)`` matrix ``B``) and ``p``
    outputs. As ``q`` grows the observer-based loop approaches the state-feedback loop; with a prediction
    estimator in discrete time only approximately, not at all where the plant has zeros outside the unit circle,
    and not with fewer outputs than inputs (``p < m``: the recovery needs a left inverse of the plant; the gain is
    computed all the same). :func:`loop_transfer` measures it.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,), (n, 1) or (n, m)
    C : array_like, shape (n,), (1, n) or (p, n)
    q : float
        Recovery parameter, ``q >= 0`` with ``q^2 ||B||_2^2 / lambda_min(Rn) <= 1e16`` (beyond, the steady-state
        Kalman equation is too close to its noise-free limit to be solved reliably: a ``ParameterError`` says so).
    Q0 : array_like, shape (n, n), optional
        The nominal process-noise covariance (default ``I``), symmetric positive semidefinite.
    Rn : float or array_like, shape (p, p), optional
        Measurement-noise covariance: a positive variance (meaning ``Rn I_p``; default 1) or a symmetric positive
        definite ``(p, p)`` matrix.

    Returns
    -------
    H : ndarray, shape (n,) for one output, (n, p) for several

    Raises
    ------
    ParameterError
        ``q`` or a number ``Rn`` out of range.
    WeightError
        ``Q0`` not symmetric positive semidefinite, a matrix ``Rn`` not symmetric positive definite.
    RiccatiError
        ``(A, C)`` not detectable.
    ShapeError, NonFiniteError
        Bad shapes or entries.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> H = obdsmc.ltr_observer(m.A, m.B, m.C, 1000.0, Q0=1e-6 * np.eye(2))
    >>> bool(np.max(np.abs(np.linalg.eigvals(m.A - np.outer(H, m.C)))) < 1)
    True

    Two inputs and two outputs, a matrix ``Rn``:

    >>> A = np.diag([1.0, 0.9, 0.5]) + np.diag([0.1, 0.1], 1)
    >>> B = np.array([[1.0, 0], [0, 1], [1, 1]])
    >>> C = np.array([[1.0, 0, 0], [0, 0, 1]])
    >>> H2 = obdsmc.ltr_observer(A, B, C, 10.0, Rn=np.diag([1.0, 2.0]))
    >>> H2.shape, bool(np.max(np.abs(np.linalg.eigvals(A - H2 @ C))) < 1)
    ((3, 2), True)
    """
    a, n = _order(A)
    b, _ = _inputs(B, n)
    c, p = _outputs(C, n)
    qq = v.scalar(q, "q")
    q0 = None if Q0 is None else v.matrix(Q0, "Q0")
    rn = _square_weight(Rn, "Rn", p, "one row and column per output")
    h = _core.ltr_observer(a, b, c, qq, q0, rn)
    return h[:, 0] if p == 1 else h


@dataclass(frozen=True)
class LoopTransfer:
    """The loop transfers at the plant input (see :func:`loop_transfer`).

    Attributes
    ----------
    omega : ndarray, shape (N,)
        Frequencies, rad/sample.
    observer : ndarray of complex, shape (N,) or (N, m, m)
        ``L_obs(e^{j omega})`` of the observer-based boundary-layer loop (1-D for one input).
    state_feedback : ndarray of complex, shape (N,) or (N, m, m)
        ``L_sf(e^{j omega})`` of the state-feedback loop with the same surface.
    gap : float
        ``max sigma_max((L_obs - L_sf) (I + L_sf)^-1)`` over ``omega``, the largest relative change of the return
        difference (``max |L_obs - L_sf| / |1 + L_sf|`` for one input).
    gap_omega : float
        Where it occurs.
    gaps : ndarray, shape (N,)
        The relative change at each frequency (its maximum is ``gap``).
    """

    omega: F64
    observer: C128
    state_feedback: C128
    gap: float
    gap_omega: float
    gaps: F64


def loop_transfer(controller: Controller, omega: npt.ArrayLike | None = None) -> LoopTransfer:
    """The loop transfer at the plant input of the observer-based boundary-layer loop and of its state-feedback
    counterpart, over frequency, for ``m`` inputs and ``p`` outputs.

    Inside the boundary layer, in regulation, the law (3.3) is linear, ``u = L xh``,
    ``L = (G B)^-1 (Gamma G - G A)``, ``Gamma = diag(gamma_i)`` (for one input ``L = G (gamma I - A) / (G B)``).
    Broken at the plant input, with ``z = e^{j omega}``, the ``(m, m)`` loop transfers are:

    - state feedback: ``L_sf(z) = -L (zI - A)^-1 B``;
    - observer: ``L_obs(z) = -K(z) P(z)``, ``P(z) = C (zI - A)^-1 B`` (``p x m``),
      ``K(z) = (I - L Phi B)^-1 L Phi H`` (``m x p``), ``Phi = (zI - A + H C)^-1`` (the observer (3.2) and the
      law, from ``y`` to ``u``).

    Both on the controller's design model. The gap is the largest over frequency of ``sigma_max(Delta)``,
    ``Delta = (L_obs - L_sf) (I + L_sf)^-1``, so that ``I + L_obs = (I + Delta) (I + L_sf)``: it bounds the
    relative change the observer makes to the return difference ``I + L`` (to the sensitivity and the margins at
    the plant input); for one input ``|L_obs - L_sf| / |1 + L_sf|``.

    Parameters
    ----------
    controller : Controller
        Of ``m >= 1`` inputs and ``p >= 1`` outputs.
    omega : array_like, optional
        Frequencies in rad/sample, in ``(0, pi]``. Default: 400 log-spaced from ``1e-3`` to ``pi`` and 2000
        evenly spaced, refined (three rounds) around the five largest local maxima of the gap, so that a narrow
        resonant peak of the gap is not missed.

    Returns
    -------
    LoopTransfer
        ``observer`` and ``state_feedback`` 1-D for one input, ``(N, m, m)`` for several.

    Raises
    ------
    ParameterError
        Frequencies outside ``(0, pi]``, or a controller of the wrong type.
    NumericalError
        A frequency on a pole on the unit circle, or where ``I + L_sf`` is singular.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> G = obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100]))
    >>> H = obdsmc.ltr_observer(m.A, m.B, m.C, 1e4, Q0=1e-6 * np.eye(2))
    >>> lt = obdsmc.loop_transfer(obdsmc.Controller(m, G, H, 0.25, 1.0))
    >>> round(lt.gap, 2)
    0.45

    Two inputs and two outputs:

    >>> A = np.diag([1.0, 0.9, 0.5]) + np.diag([0.1, 0.1], 1)
    >>> B = np.array([[1.0, 0], [0, 1], [1, 1]])
    >>> C = np.array([[1.0, 0, 0], [0, 0, 1]])
    >>> mm = obdsmc.Model(A, B, C, 0.02)
    >>> ctl = obdsmc.Controller(mm, obdsmc.lqsmc(A, B, np.eye(3)), obdsmc.ltr_observer(A, B, C, 10.0), 0.25, 1.0)
    >>> lt2 = obdsmc.loop_transfer(ctl, [0.1, 1.0])
    >>> lt2.observer.shape, bool(lt2.gap == lt2.gaps.max())
    ((2, 2, 2), True)
    """
    if not isinstance(controller, Controller):
        raise ParameterError(f"controller: must be an obdsmc.Controller, got {type(controller).__name__}")
    _scenario.require_boundary_layer(controller, "loop_transfer")
    md = controller.model
    nm = md.m
    b, c = np.ascontiguousarray(md.B2), np.ascontiguousarray(md.C2)
    g = np.ascontiguousarray(np.reshape(controller.G, (nm, md.n)))
    h = np.ascontiguousarray(np.reshape(controller.H, (md.n, md.p)))
    gammas = np.ascontiguousarray(np.atleast_1d(np.asarray(controller.gamma, dtype=float)))

    def run(w: F64) -> tuple[C128, C128, float, float, F64]:
        lo, ls, gaps, gap, gw = _core.loop_transfer(md.A, b, c, g, h, gammas, np.ascontiguousarray(w))
        if nm > 1:
            lo, ls = lo.reshape(-1, nm, nm), ls.reshape(-1, nm, nm)
        return lo, ls, float(gap), float(gw), gaps

    if omega is not None:
        w = v.array(omega, "omega").reshape(-1)
        return LoopTransfer(w, *run(w))
    # The gap of a lightly damped loop peaks in a band narrower than a coarse grid's spacing (on the beam, near
    # its 5.8 Hz mode, a 400-point grid misses 15 % of the peak): a log grid, an even one, and a refinement
    # around the largest local maxima of the gap.
    w = np.union1d(np.geomspace(1e-3, np.pi, _GRID_LOG), np.linspace(np.pi / _GRID_LIN, np.pi, _GRID_LIN))
    for _ in range(_REFINE_ROUNDS):
        rel = run(w)[4]
        peaks = [i for i in range(len(w))
                 if rel[i] >= rel[max(i - 1, 0)] and rel[i] >= rel[min(i + 1, len(w) - 1)]]
        peaks = sorted(peaks, key=lambda i: -rel[i])[:_REFINE_PEAKS]
        extra = [np.linspace(w[max(i - 1, 0)], w[min(i + 1, len(w) - 1)], _REFINE_POINTS) for i in peaks]
        w = np.union1d(w, np.concatenate(extra))
    return LoopTransfer(w, *run(w))


#: The default frequency grid of :func:`loop_transfer`: log-spaced points from 1e-3 to pi, evenly spaced points
#: in (0, pi], then rounds of refinement (points, around how many of the largest local maxima of the gap).
_GRID_LOG, _GRID_LIN, _REFINE_ROUNDS, _REFINE_POINTS, _REFINE_PEAKS = 400, 2000, 3, 41, 5


@dataclass(frozen=True)
class WeightingFilter:
    """A discrete SISO weighting filter ``xf(k+1) = Af xf(k) + Bf z(k)``, ``zf(k) = Cf xf(k) + Df z(k)``.

    Several weighted signals take one filter each (or share one): see :func:`frequency_shaped_lqsmc`.

    Parameters
    ----------
    A : array_like, shape (nf, nf)
        Stable (its states run open loop in the controller).
    B, C : array_like, shape (nf,)
    D : float

    Raises
    ------
    ShapeError, NonFiniteError
        Bad shapes or entries (the core checks stability when the filter is used).
    """

    A: F64
    B: F64
    C: F64
    D: float = 0.0

    def __post_init__(self) -> None:
        a = v.matrix(self.A, "filter A")
        if a.shape[0] != a.shape[1] or a.shape[0] == 0:
            raise ShapeError(f"filter A: must be square and non-empty, got shape {a.shape}")
        v.finite(a, "filter A")
        nf = a.shape[0]
        object.__setattr__(self, "A", a)
        object.__setattr__(self, "B", v.vector(v.column(self.B, "filter B"), "filter B", nf))
        object.__setattr__(self, "C", v.vector(v.row(self.C, "filter C"), "filter C", nf))
        object.__setattr__(self, "D", v.scalar(self.D, "filter D"))

    @property
    def n(self) -> int:
        """The filter's order ``nf``."""
        return int(self.A.shape[0])

    def response(self, omega: npt.ArrayLike) -> C128:
        """``W(e^{j omega}) = Cf (zI - Af)^-1 Bf + Df`` at frequencies ``omega`` (rad/sample)."""
        w = v.finite(v.array(omega, "omega").reshape(-1), "omega")
        eye = np.eye(self.n)
        return np.array([self.C @ np.linalg.solve(np.exp(1j * x) * eye - self.A, self.B) + self.D for x in w])


def resonant_filter(f_hz: float, zeta: float, Ts: float) -> WeightingFilter:
    """A resonant (band-pass) weighting: the zero-order-hold discretisation of
    ``2 zeta w s / (s^2 + 2 zeta w s + w^2)``, ``w = 2 pi f_hz`` (unit gain at ``f_hz``).

    Parameters
    ----------
    f_hz : float
        Centre frequency, between 0 and the Nyquist frequency ``1 / (2 Ts)``.
    zeta : float
        Damping, in ``(0, 1]`` (smaller is narrower).
    Ts : float
        Sampling period, positive.

    Returns
    -------
    WeightingFilter
        Of order 2.

    Raises
    ------
    ParameterError
        An argument out of range.

    Examples
    --------
    The 5.8 Hz flexible mode of the beam:

    >>> import numpy as np, obdsmc
    >>> W = obdsmc.resonant_filter(5.8, 0.1, 0.02)
    >>> gain = np.abs(W.response(2 * np.pi * np.array([1.0, 5.8, 20.0]) * 0.02))
    >>> bool(gain[1] > 0.9 and gain[0] < 0.1 * gain[1])
    True
    """
    a, b, c, d = _core.resonant_filter(v.scalar(f_hz, "f_hz"), v.scalar(zeta, "zeta"), v.scalar(Ts, "Ts"))
    return WeightingFilter(a, b, c, float(d))


@dataclass(frozen=True)
class FrequencyShapedDesign:
    """A frequency-shaped surface on the augmented design model (see :func:`frequency_shaped_lqsmc`).

    Attributes
    ----------
    G : ndarray, shape (n + nf,) or (m, n + nf)
        ``[Gx, Gf]``: ``s = Gx (xd - xh) + Gf (xd_f - xh_f)``.
    A, B : ndarray
        The augmented pair ``A_a = [[A, 0], [Bf Cz, Af]]``, ``B_a = [B; 0]`` (``B_a`` of shape ``(n + nf,)`` for
        one input, ``(n + nf, m)`` for several).
    Q : ndarray
        The augmented weight ``blkdiag(Q, 0) + sum_i w_i r_i r_i'``, ``r_i = [Df_i Cz_i'; Cf_i']``.
    model : Model
        The unaugmented design model.
    Cz : ndarray, shape (n,) or (k, n)
        The weighted signals ``z = Cz x``.
    weighting : WeightingFilter or tuple of WeightingFilter
        As given: one filter for every signal, or one per signal.
    """

    G: F64
    A: F64
    B: F64
    Q: F64
    model: Model
    Cz: F64
    weighting: WeightingFilter | tuple[WeightingFilter, ...]

    @property
    def filters(self) -> tuple[WeightingFilter, ...]:
        """The filter of each weighted signal (``k`` of them, in the order of the rows of ``Cz``)."""
        k = 1 if self.Cz.ndim == 1 else int(self.Cz.shape[0])
        if isinstance(self.weighting, WeightingFilter):
            return (self.weighting,) * k
        return self.weighting

    @property
    def nf(self) -> int:
        """The order of the weighting, the sum of the filters' orders."""
        return sum(f.n for f in self.filters)

    def augmented_model(self) -> Model:
        """The augmented design model, output ``C_a = [C, 0]``."""
        m = self.model
        ca = np.hstack([m.C2, np.zeros((m.p, self.nf))])
        return Model(self.A, self.B, ca[0] if m.p == 1 else ca, m.Ts, name=f"{m.name} + weighting filter")

    def controller(self, H: npt.ArrayLike, K: float | npt.ArrayLike, phi: float | npt.ArrayLike) -> Controller:
        """The frequency-shaped controller, for :func:`obdsmc.simulate` against the unaugmented plant.

        The observer (3.2) on the augmented model with gain ``H_a = [H; 0]`` is the unaugmented observer plus the
        weighting filters driven by the estimate, ``xh_f(k) = Af xh_f(k-1) + Bf Cz xh(k-1)``, exactly; the law
        (3.3) on the augmented model is then the frequency-shaped law. Pass ``plant=`` the unaugmented plant (or
        any other plant) to :func:`obdsmc.simulate`, and :meth:`desired_states` as ``xd``.

        Parameters
        ----------
        H : array_like, shape (n,) or (n, p)
            Observer gain of the unaugmented model.
        K, phi : float or array_like, shape (m,)
            Sliding gain and boundary layer (one per input, or one for all).
        """
        m = self.model
        h = io_matrix(H, "H", m.n, column=True).reshape(m.n, -1)
        if h.shape[1] != m.p:
            raise ShapeError(f"H: must have shape (n, p) = ({m.n}, {m.p}) (one column per output), got {np.shape(H)}")
        ha = np.vstack([h, np.zeros((self.nf, m.p))])
        ha = ha[:, 0] if m.p == 1 else ha
        return Controller(self.augmented_model(), self.G, ha, K, phi)  # type: ignore[arg-type]

    def desired_states(self, xd: npt.ArrayLike) -> F64:
        """``[xd, xd_f]``: the desired states with each weighting filter driven by its signal ``Cz_i xd`` (from
        zero), a trajectory of the augmented model whenever ``xd`` is one of the design model.

        Parameters
        ----------
        xd : array_like, shape (N + 1, n)

        Returns
        -------
        ndarray, shape (N + 1, n + nf)
        """
        x = v.finite(v.matrix(xd, "xd"), "xd")
        if x.shape[1] != self.model.n:
            raise ShapeError(f"xd: must have {self.model.n} columns (the design model's order), got {x.shape}")
        cz = self.Cz.reshape(-1, self.model.n)
        parts = []
        for i, f in enumerate(self.filters):
            z = x @ cz[i]
            xf = np.zeros((x.shape[0], f.n))
            for k in range(x.shape[0] - 1):
                xf[k + 1] = f.A @ xf[k] + f.B * z[k]
            parts.append(xf)
        return np.hstack([x, *parts])


def _weighting(weighting: object, k: int) -> tuple[WeightingFilter, ...]:
    """The filters of :func:`frequency_shaped_lqsmc`: one for every signal, or one per signal."""
    if isinstance(weighting, WeightingFilter):
        return (weighting,)
    if isinstance(weighting, Sequence) and not isinstance(weighting, str):
        fs = tuple(weighting)
        if not fs or not all(isinstance(f, WeightingFilter) for f in fs):
            raise ParameterError("weighting: must be an obdsmc.WeightingFilter or a non-empty sequence of them, got "
                                 f"{[type(f).__name__ for f in fs]}")
        if len(fs) not in (1, k):
            raise ShapeError(f"weighting: must be one filter, or one per weighted signal (k = {k} rows of Cz), got "
                             f"{len(fs)}")
        return fs
    raise ParameterError(f"weighting: must be an obdsmc.WeightingFilter (or a sequence of them, one per weighted "
                         f"signal), got {type(weighting).__name__}")


def frequency_shaped_lqsmc(model: ModelLike, Cz: npt.ArrayLike,
                           weighting: WeightingFilter | Sequence[WeightingFilter], Q: npt.ArrayLike,
                           weight: float | npt.ArrayLike) -> FrequencyShapedDesign:
    """A frequency-shaped LQ sliding surface: ``lqsmc`` on the design model augmented with weighting filters.

    The ``k`` weighted signals ``z = Cz x`` (one row of ``Cz`` each; ``Cz = model.C`` weights the outputs) each
    drive a SISO filter :class:`WeightingFilter` of their own (``weighting`` a sequence of ``k`` filters) or the
    same one (``weighting`` one filter, applied to each signal with states of its own). With the block-diagonal
    filter ``(Af, Bf, Cf, Df)`` of order ``nf``, the augmented model ``x_a = [x; xf]``,
    ``A_a = [[A, 0], [Bf Cz, Af]]``, ``B_a = [B; 0]``, and the cost ``sum x' Q x + sum_i w_i zf_i^2``,
    ``zf_i = Cf_i xf_i + Df_i z_i`` (so ``Q_a = blkdiag(Q, 0) + sum_i w_i r_i r_i'``, ``r_i = [Df_i Cz_i'; Cf_i']``)
    give ``G_a = lqsmc(A_a, B_a, Q_a)`` (the regular-form design for ``m > 1`` inputs): the surface weights the
    part of the tracking error that the filters pass. The controller needs the filter states;
    :meth:`FrequencyShapedDesign.controller` runs them exactly through the ordinary loop. (A weighting that
    couples the signals, a general ``k``-input filter, is not offered: each signal has its own SISO filter.)

    Parameters
    ----------
    model : Model
        The (unaugmented) design model, ``m >= 1`` inputs.
    Cz : array_like, shape (n,) or (k, n)
        The weighted signals.
    weighting : WeightingFilter or sequence of WeightingFilter
        Stable: one for every signal (``k <= m``), or ``k``, one per signal (no pole shared by more than ``m``).
    Q : array_like, shape (n, n)
        Weight on the state, symmetric positive semidefinite.
    weight : float or array_like, shape (k,)
        Weight on the filtered signals, ``>= 0``: one for all, or one per signal.

    Returns
    -------
    FrequencyShapedDesign
        ``G`` of shape ``(n + nf,)`` for one input, ``(m, n + nf)`` for several.

    Raises
    ------
    ParameterError
        An unstable filter, a negative weight, a ``weighting`` that is not filters; filters of more than ``m``
        signals that share a pole (one filter for ``k > m`` signals, say): a pole shared by ``r`` filter blocks is
        an eigenvalue of ``A_a`` with ``r`` independent eigenvectors, which fewer than ``r`` inputs cannot
        control, so give those signals filters with different poles.
    ShapeError
        ``Cz`` not ``(k, n)``; a number of filters or weights other than 1 or ``k``.
    WeightError, NotControllableError, RiccatiError, NonFiniteError
        As :func:`obdsmc.lqsmc` on the augmented model; bad entries.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> fs = obdsmc.frequency_shaped_lqsmc(m, m.C, obdsmc.resonant_filter(5.8, 0.1, m.Ts), np.diag([5.0, 100]),
    ...                                    10.0)
    >>> fs.G.shape, fs.augmented_model().n
    ((4,), 4)

    Two inputs, both outputs weighted, each through a filter of its own:

    >>> A = np.diag([1.0, 0.9, 0.5]) + np.diag([0.1, 0.1], 1)
    >>> mm = obdsmc.Model(A, np.array([[1.0, 0], [0, 1], [1, 1]]), np.array([[1.0, 0, 0], [0, 0, 1]]), 0.02)
    >>> W = [obdsmc.resonant_filter(2.0, 0.2, 0.02), obdsmc.resonant_filter(8.0, 0.2, 0.02)]
    >>> fs2 = obdsmc.frequency_shaped_lqsmc(mm, mm.C, W, np.eye(3), [5.0, 1.0])
    >>> fs2.G.shape, fs2.nf, bool(np.allclose(fs2.G @ fs2.B, np.eye(2)))
    ((2, 7), 4, True)
    """
    m = require_model(model)
    cz2 = io_matrix(Cz, "Cz", m.n, column=False).reshape(-1, m.n)
    k = int(cz2.shape[0])
    fs = _weighting(weighting, k)
    if np.ndim(weight) == 0:
        ws = np.array([v.scalar(weight, "weight")])
    else:
        ws = np.ascontiguousarray(v.array(weight, "weight"))
        if ws.ndim != 1:
            raise ShapeError(f"weight: must be a number or of shape (k,) (one per weighted signal), got {ws.shape}")
    filters = [(f.A, f.B, f.C, float(f.D)) for f in fs]
    g, a, b, q = _core.frequency_shaped_lqsmc(m.A, m.B2, np.ascontiguousarray(cz2), filters, v.matrix(Q, "Q"), ws)
    kept = weighting if isinstance(weighting, WeightingFilter) else fs
    return FrequencyShapedDesign(_rows(g, m.m), a, b[:, 0] if m.m == 1 else b, q, m, cz2[0] if k == 1 else cz2, kept)
