"""Chapter 5 of the thesis, its research programme: three directions, each a design routine of the Rust core.

1. :func:`lqr_surface` — an LQR sliding surface that also penalises the equivalent control
   (``J = E sum (x' Q x + R u_eq^2)`` over the sliding motion), with :func:`sliding_cost` its cost and gradient;
2. :func:`ltr_observer` — an LQG/LTR observer (Doyle–Stein fictitious noise ``Q0 + q^2 B B'``), with
   :func:`loop_transfer` measuring the recovery at the plant input;
3. :func:`frequency_shaped_lqsmc` — a frequency-shaped surface: ``lqsmc`` on the design model augmented with a
   weighting filter (:class:`WeightingFilter`, :func:`resonant_filter`), run through the ordinary loop by
   :meth:`FrequencyShapedDesign.controller` and :meth:`FrequencyShapedDesign.desired_states`.

All three are single input and single output (``m = p = 1``), which is what the thesis's beam needs.
``obdsmc reproduce`` compares them on the beam (``chapter5.md``, :mod:`obdsmc.reproduce_chapter5`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from obdsmc import _core
from obdsmc import _validate as v
from obdsmc._core import NonFiniteError, ParameterError, ShapeError
from obdsmc._typing import C128, F64
from obdsmc.control import Controller
from obdsmc.design import AccuracyWarning
from obdsmc.system import Model, ModelLike, require_model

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


def _finite(x: F64, name: str) -> F64:
    """``x`` if every entry is finite, else the package's NonFiniteError naming the first bad entry."""
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        idx = np.unravel_index(int(bad[0]), x.shape)
        raise NonFiniteError(f"{name}: entry {tuple(int(i) for i in idx)} is {x[idx]}; all entries must be finite")
    return x


def _x0(X0: npt.ArrayLike | None) -> F64 | None:
    return None if X0 is None else v.matrix(X0, "X0")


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
    gradient : ndarray, shape (n,)
        ``dJ/dG`` at the normalised ``G`` (``G B = 1``), projected onto the directions orthogonal to ``B`` (the
        ones that change the surface); zeros when unstable.
    G : ndarray, shape (n,)
        The surface normalised to ``G B = 1``.
    radius : float
        Spectral radius of ``A_s`` (3.11), the sliding motion.
    """

    cost: float
    gradient: F64
    G: F64
    radius: float


def sliding_cost(A: npt.ArrayLike, B: npt.ArrayLike, Q: npt.ArrayLike, R: float, G: npt.ArrayLike, *,
                 X0: npt.ArrayLike | None = None) -> SlidingCost:
    """The cost of the surface ``G`` over its sliding motion, with a penalty on the equivalent control.

    With ``G`` normalised to ``G B = 1``, the equivalent control (Section 3.5) is ``u_eq = -G A x`` and the
    sliding motion ``x(k+1) = A_s x(k)``, ``A_s = (I - B G) A`` (3.11). Then

        ``J = E sum_(k >= k_s) (x' Q x + R u_eq^2) = tr(P Pi X0 Pi')``,
        ``P = A_s' P A_s + Q + R A' G' G A``,  ``Pi = I - B G``,

    where the sliding motion starts at ``x(k_s) = Pi x0``: an initial state of covariance ``X0`` moved along ``B``
    onto the surface. The gradient, as in output-feedback LQR, with ``S = A_s S A_s' + Pi X0 Pi'``:
    ``dJ/dG = -2 A S A_s' P B + 2 R A S A' G' - 2 X0 Pi' P B``, projected onto ``B``'s complement.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, 1)
    Q : array_like, shape (n, n)
        Symmetric positive semidefinite state weight.
    R : float
        Weight on the equivalent control, ``R >= 0``.
    G : array_like, shape (n,)
        The surface (any scale; ``J`` does not depend on it).
    X0 : array_like, shape (n, n), optional
        Covariance of the initial state before it is moved onto the surface (default ``I``); it must excite every
        direction of the sliding motion.

    Returns
    -------
    SlidingCost

    Raises
    ------
    WeightError
        ``Q`` or ``X0`` not symmetric positive semidefinite, or ``X0`` missing a direction of the sliding motion.
    ParameterError
        ``R`` negative or not finite; a first-order system (no free parameter).
    SurfaceError
        ``G B = 0``.
    ShapeError, NonFiniteError
        Bad shapes or entries.

    Examples
    --------
    The ``lqsmc`` surface is stationary for ``R = 0``:

    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> Q = np.diag([5.0, 100])
    >>> c = obdsmc.sliding_cost(m.A, m.B, Q, 0.0, obdsmc.lqsmc(m.A, m.B, Q))
    >>> bool(np.linalg.norm(c.gradient) * np.linalg.norm(c.G) < 1e-6 * c.cost), c.radius < 1
    (True, True)
    """
    cost, grad, g, radius = _core.sliding_cost(v.matrix(A, "A"), v.column(B, "B"), v.matrix(Q, "Q"),
                                               v.scalar(R, "R"), v.row(G, "G"), _x0(X0))
    return SlidingCost(float(cost), grad, g, float(radius))


@dataclass(frozen=True)
class LqrSurface:
    """The result of :func:`lqr_surface`.

    Attributes
    ----------
    G : ndarray, shape (n,)
        The surface, normalised like ``lqsmc``'s (``G T = [F | 1]``, so ``G B = 1``).
    cost : float
        ``J`` at ``G``.
    gradient : ndarray, shape (n,)
        ``dJ/dG`` at ``G`` (projected onto ``B``'s complement).
    stationarity : float
        ``|dJ/dG| |G| / J``: zero at an exact stationary point.
    lqsmc_G : ndarray, shape (n,)
        ``lqsmc(A, B, Q)``, the start of the search.
    lqsmc_cost : float
        ``J`` of ``lqsmc_G`` (with the ``R u_eq^2`` term).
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


def lqr_surface(A: npt.ArrayLike, B: npt.ArrayLike, Q: npt.ArrayLike, R: float, *, X0: npt.ArrayLike | None = None,
                starts: int = 6, seed: int = 0) -> LqrSurface:
    """The sliding surface that minimises ``J = E sum (x' Q x + R u_eq^2)`` over the sliding motion.

    ``J`` is the cost of :func:`sliding_cost`; the equivalent control ``u_eq = -(G B)^-1 G A x`` keeps the system
    sliding, and ``R`` penalises it (the "LQR approach" the thesis's Chapter 5 proposes). The search runs in the
    ``n - 1`` directions of ``G`` orthogonal to ``B``: damped Newton steps (Hessian by central differences of the
    exact gradient) with a line search that rejects any step whose sliding motion is not stable, from
    ``starts`` starts — ``lqsmc(A, B, Q)``, a continuation in ``R`` from ``1e-6 R``, and seeded random stabilising
    perturbations — keeping the lowest cost. ``R = 0`` returns ``lqsmc``'s surface (the least cost of the reduced
    LQ problem); the cost is not convex in ``G``, so a larger ``starts`` searches more local minima. For ``n = 1``
    the sliding motion is ``x = 0``: the result is ``lqsmc``'s surface with ``J = 0``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, 1)
    Q : array_like, shape (n, n)
        Symmetric positive semidefinite, with ``lqsmc``'s condition ``(T'QT)[n-1, n-1] > 0``.
    R : float
        ``R >= 0``.
    X0 : array_like, shape (n, n), optional
        See :func:`sliding_cost` (default ``I``).
    starts : int, optional
        Number of starts, 1 to 64 (default 6).
    seed : int, optional
        Seed of the random starts.

    Returns
    -------
    LqrSurface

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
    """
    out = _core.lqr_surface(v.matrix(A, "A"), v.column(B, "B"), v.matrix(Q, "Q"), v.scalar(R, "R"), _x0(X0),
                            _starts(starts), v.seed(seed))
    g, cost, grad, stat, g_lq, cost_lq, costs, its = out
    if not float(stat) <= STATIONARITY_LIMIT:
        warnings.warn(f"lqr_surface: the best start stopped at stationarity |dJ/dG| |G| / J = {float(stat):.2e} > "
                      f"{STATIONARITY_LIMIT:g} after {int(its)} Newton iterations: G may not be a local minimum "
                      "(this happens for very large R, where the optimum nears the stability boundary)",
                      AccuracyWarning, stacklevel=2)
    return LqrSurface(g, float(cost), grad, float(stat), g_lq, float(cost_lq), costs, int(its))


def ltr_observer(A: npt.ArrayLike, B: npt.ArrayLike, C: npt.ArrayLike, q: float, *,
                 Q0: npt.ArrayLike | None = None, Rn: float = 1.0) -> F64:
    """An LQG/LTR observer gain: the Kalman gain with fictitious process noise ``Q0 + q^2 B B'``.

    Doyle and Stein's recovery at the plant input: ``H(q) = kalman_gain(A, C, Q0 + q^2 B B', Rn)``, in the
    prediction form of the observer (3.2). As ``q`` grows the observer-based loop approaches the state-feedback
    loop; with a prediction estimator in discrete time only approximately, and not at all where the plant has
    zeros outside the unit circle. :func:`loop_transfer` measures it.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, 1)
    C : array_like, shape (n,) or (1, n)
    q : float
        Recovery parameter, ``q >= 0`` with ``q^2 ||B||^2 / Rn <= 1e16`` (beyond, the steady-state Kalman equation
        is too close to its noise-free limit to be solved reliably: a ``ParameterError`` says so).
    Q0 : array_like, shape (n, n), optional
        The nominal process-noise covariance (default ``I``), symmetric positive semidefinite.
    Rn : float, optional
        Measurement-noise variance, positive (default 1).

    Returns
    -------
    H : ndarray, shape (n,)

    Raises
    ------
    ParameterError
        ``q`` or ``Rn`` out of range.
    WeightError
        ``Q0`` not symmetric positive semidefinite.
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
    """
    return _core.ltr_observer(v.matrix(A, "A"), v.column(B, "B"), v.row(C, "C"), v.scalar(q, "q"),
                              None if Q0 is None else v.matrix(Q0, "Q0"), v.scalar(Rn, "Rn"))


@dataclass(frozen=True)
class LoopTransfer:
    """The loop transfers at the plant input (see :func:`loop_transfer`).

    Attributes
    ----------
    omega : ndarray
        Frequencies, rad/sample.
    observer : ndarray of complex
        ``L_obs(e^{j omega})`` of the observer-based boundary-layer loop.
    state_feedback : ndarray of complex
        ``L_sf(e^{j omega})`` of the state-feedback loop with the same surface.
    gap : float
        ``max |L_obs - L_sf| / |1 + L_sf|``, the largest relative change of the return difference.
    gap_omega : float
        Where it occurs.
    """

    omega: F64
    observer: C128
    state_feedback: C128
    gap: float
    gap_omega: float


def loop_transfer(controller: Controller, omega: npt.ArrayLike | None = None) -> LoopTransfer:
    """The loop transfer at the plant input of the observer-based boundary-layer loop and of its state-feedback
    counterpart, over frequency.

    Inside the boundary layer, in regulation, the law (3.3) is linear, ``u = L xh``,
    ``L = G (gamma I - A) / (G B)``. Broken at the plant input, with ``z = e^{j omega}``:

    - state feedback: ``L_sf(z) = -L (zI - A)^-1 B``;
    - observer: ``L_obs(z) = -K(z) P(z)``, ``P(z) = C (zI - A)^-1 B``,
      ``K(z) = L Phi H / (1 - L Phi B)``, ``Phi = (zI - A + H C)^-1`` (the observer (3.2) and the law, from ``y``
      to ``u``).

    Both on the controller's design model. The gap ``max |L_obs - L_sf| / |1 + L_sf|`` bounds the relative change
    the observer makes to the return difference ``1 + L`` (to the sensitivity and the margins at the plant input).

    Parameters
    ----------
    controller : Controller
    omega : array_like, optional
        Frequencies in rad/sample, in ``(0, pi]``. Default: 400 log-spaced from ``1e-3`` to ``pi`` and 2000
        evenly spaced, refined (three rounds) around the five largest local maxima of the gap, so that a narrow
        resonant peak of the gap is not missed.

    Returns
    -------
    LoopTransfer

    Raises
    ------
    ParameterError
        Frequencies outside ``(0, pi]``, or a controller of the wrong type.
    NumericalError
        A frequency on a pole on the unit circle.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> G = obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100]))
    >>> H = obdsmc.ltr_observer(m.A, m.B, m.C, 1e4, Q0=1e-6 * np.eye(2))
    >>> lt = obdsmc.loop_transfer(obdsmc.Controller(m, G, H, 0.25, 1.0))
    >>> round(lt.gap, 2)
    0.45
    """
    if not isinstance(controller, Controller):
        raise ParameterError(f"controller: must be an obdsmc.Controller, got {type(controller).__name__}")
    m = controller.model

    def run(w: F64) -> tuple[C128, C128, float, float]:
        lo, ls, gap, gw = _core.loop_transfer(m.A, m.B, m.C, controller.G, controller.H, controller.gamma,
                                              np.ascontiguousarray(w))
        return lo, ls, float(gap), float(gw)

    if omega is not None:
        w = v.array(omega, "omega").reshape(-1)
        return LoopTransfer(w, *run(w))
    # The gap of a lightly damped loop peaks in a band narrower than a coarse grid's spacing (on the beam, near
    # its 5.8 Hz mode, a 400-point grid misses 15 % of the peak): a log grid, an even one, and a refinement
    # around the largest local maxima of the gap.
    w = np.union1d(np.geomspace(1e-3, np.pi, _GRID_LOG), np.linspace(np.pi / _GRID_LIN, np.pi, _GRID_LIN))
    for _ in range(_REFINE_ROUNDS):
        lo, ls, _, _ = run(w)
        rel = np.abs(lo - ls) / np.abs(1 + ls)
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
        _finite(a, "filter A")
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
        w = _finite(v.array(omega, "omega").reshape(-1), "omega")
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
    G : ndarray, shape (n + nf,)
        ``[Gx, Gf]``: ``s = Gx (xd - xh) + Gf (xd_f - xh_f)``.
    A, B : ndarray
        The augmented pair ``A_a = [[A, 0], [Bf Cz, Af]]``, ``B_a = [B; 0]``.
    Q : ndarray
        The augmented weight ``blkdiag(Q, 0) + w r r'``, ``r = [Df Cz'; Cf']``.
    model : Model
        The unaugmented design model.
    Cz : ndarray, shape (n,)
        The weighted signal ``z = Cz x``.
    weighting : WeightingFilter
    """

    G: F64
    A: F64
    B: F64
    Q: F64
    model: Model
    Cz: F64
    weighting: WeightingFilter

    def augmented_model(self) -> Model:
        """The augmented design model, output ``C_a = [C, 0]``."""
        m = self.model
        return Model(self.A, self.B, np.concatenate([m.C, np.zeros(self.weighting.n)]), m.Ts,
                     name=f"{m.name} + weighting filter")

    def controller(self, H: npt.ArrayLike, K: float, phi: float) -> Controller:
        """The frequency-shaped controller, for :func:`obdsmc.simulate` against the unaugmented plant.

        The observer (3.2) on the augmented model with gain ``H_a = [H; 0]`` is the unaugmented observer plus the
        weighting filter driven by the estimate, ``xh_f(k) = Af xh_f(k-1) + Bf Cz xh(k-1)``, exactly; the law (3.3)
        on the augmented model is then the frequency-shaped law. Pass ``plant=`` the unaugmented plant (or any
        other plant) to :func:`obdsmc.simulate`, and :meth:`desired_states` as ``xd``.

        Parameters
        ----------
        H : array_like, shape (n,)
            Observer gain of the unaugmented model.
        K, phi : float
            Sliding gain and boundary layer.
        """
        h = v.vector(v.column(H, "H"), "H", self.model.n)
        return Controller(self.augmented_model(), self.G, np.concatenate([h, np.zeros(self.weighting.n)]), K, phi)

    def desired_states(self, xd: npt.ArrayLike) -> F64:
        """``[xd, xd_f]``: the desired states with the weighting filter driven by ``Cz xd`` (from zero), a
        trajectory of the augmented model whenever ``xd`` is one of the design model.

        Parameters
        ----------
        xd : array_like, shape (N + 1, n)

        Returns
        -------
        ndarray, shape (N + 1, n + nf)
        """
        x = _finite(v.matrix(xd, "xd"), "xd")
        if x.shape[1] != self.model.n:
            raise ShapeError(f"xd: must have {self.model.n} columns (the design model's order), got {x.shape}")
        f = self.weighting
        z = x @ self.Cz
        xf = np.zeros((x.shape[0], f.n))
        for k in range(x.shape[0] - 1):
            xf[k + 1] = f.A @ xf[k] + f.B * z[k]
        return np.hstack([x, xf])


def frequency_shaped_lqsmc(model: ModelLike, Cz: npt.ArrayLike, weighting: WeightingFilter, Q: npt.ArrayLike,
                           weight: float) -> FrequencyShapedDesign:
    """A frequency-shaped LQ sliding surface: ``lqsmc`` on the design model augmented with a weighting filter.

    The filter ``W`` (:class:`WeightingFilter`) is driven by ``z = Cz x``; the augmented model
    ``x_a = [x; xf]``, ``A_a = [[A, 0], [Bf Cz, Af]]``, ``B_a = [B; 0]``, and the cost
    ``sum x' Q x + weight zf^2``, ``zf = Cf xf + Df z`` (so ``Q_a = blkdiag(Q, 0) + weight r r'``,
    ``r = [Df Cz'; Cf']``) give ``G_a = lqsmc(A_a, B_a, Q_a)``: the surface weights the part of the tracking error
    that the filter passes. The controller needs the filter states; :meth:`FrequencyShapedDesign.controller` runs
    them exactly through the ordinary loop.

    Parameters
    ----------
    model : Model
        The (unaugmented) design model.
    Cz : array_like, shape (n,)
        The weighted signal.
    weighting : WeightingFilter
        Stable.
    Q : array_like, shape (n, n)
        Weight on the state, symmetric positive semidefinite.
    weight : float
        Weight on the filtered signal, ``>= 0``.

    Returns
    -------
    FrequencyShapedDesign

    Raises
    ------
    ParameterError
        An unstable filter, a negative weight.
    WeightError, NotControllableError, RiccatiError, ShapeError, NonFiniteError
        As :func:`obdsmc.lqsmc` on the augmented model; bad shapes.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> fs = obdsmc.frequency_shaped_lqsmc(m, m.C, obdsmc.resonant_filter(5.8, 0.1, m.Ts), np.diag([5.0, 100]),
    ...                                    10.0)
    >>> fs.G.shape, fs.augmented_model().n
    ((4,), 4)
    """
    m = require_model(model)
    if not isinstance(weighting, WeightingFilter):
        raise ParameterError(f"weighting: must be an obdsmc.WeightingFilter, got {type(weighting).__name__}")
    cz = v.vector(v.row(Cz, "Cz"), "Cz", m.n)
    g, a, b, q = _core.frequency_shaped_lqsmc(m.A, m.B, cz, weighting.A, weighting.B, weighting.C, weighting.D,
                                              v.matrix(Q, "Q"), v.scalar(weight, "weight"))
    return FrequencyShapedDesign(g, a, b, q, m, cz, weighting)
