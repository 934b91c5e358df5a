"""Certificates beyond local stability: the quasi-sliding band, the region of attraction, the invariant set.

:func:`obdsmc.stability` decides whether the delayed, mismatched loop is stable *inside* the boundary layer. This
module bounds what happens beyond: how wide the band around the surface is under a bounded disturbance
(:func:`band`), from which initial states the saturated loop returns (:func:`region_of_attraction`) and which set
the state never leaves under a bounded disturbance (:func:`invariant_set`). Every number is proven for the loop
of :func:`obdsmc.simulate` in regulation (``xd = 0``), not sampled.

The lifted loop
---------------
With the delays of :func:`obdsmc.simulate` the loop's state is (``rust/analysis/loop_matrix.rs``)

    zeta(k) = [x(k); xh(k); u(k-1) ... u(k-Du); y(k-1) ... y(k-d)],   Du = d_c + max(d, d_in),

of order ``N = n_p + n + m Du + p d``. Its exogenous inputs are the two signals the loop has: the input
disturbance ``w`` (``m`` values, added to the plant input, ``x(k+1) = Ap x + Bp (u(k - d_c - d_in) + w(k))``)
and the measurement noise ``v`` (``p`` values, ``y = Cp x + v``); a state disturbance that does not enter through
``Bp`` is not an input of the loop. With ``xp = X_p zeta`` the estimate the law sees (the predicting observer's
when ``predictor`` is set), ``s = -G xp = C_s zeta`` and the unclipped law

    u_c(k) = (G B)^-1 [G (I - A) xp + K sat(s/phi)] = C_u zeta - N psi1(z),   z = s/phi,  N = (G B)^-1 diag(K),

where ``psi1(z) = z - sat(z)`` is the dead zone of the boundary layer and ``C_u = L X_p``,
``L = (G B)^-1 (Gamma G - G A)``; the actuator limit adds a second, nested dead zone,
``u = u_c - psi2(u_c)``, ``psi2(u) = u - sat_umax(u)``. The loop is

    zeta(k+1) = M zeta(k) - B_u N psi1(z(k)) - B_u psi2(u_c(k)) + E_w w(k) + E_v v(k),

where ``M`` is :func:`obdsmc.loop_matrix`'s and ``B_u`` places ``u(k)`` where the loop feeds it (the control line,
or the plant and the observer directly when their delays are zero).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from obdsmc import _core, _scenario, models
from obdsmc import design as _design
from obdsmc import _validate as v
from obdsmc._core import ParameterError, ShapeError
from obdsmc._typing import F64
from obdsmc.control import Controller, Trajectory, require_controller
from obdsmc.system import Model, ModelLike

if TYPE_CHECKING:
    from obdsmc._core import Scenario

__all__ = ["Band", "Certificate", "band", "invariant_set", "region_of_attraction"]

#: The largest lifted order the LMI certificates accept (the LMI has order ``2 N + 2 m``; its cost grows like
#: ``N^6`` for a generic interior-point method: ``benches/bench_certify.py`` measures it).
MAX_LMI_ORDER = 120

_EXTRA = "pip install 'obdsmc[certify]'"

#: The strictness the LMI solve asks for, relative to the variables (``L + eps blkdiag(W, S, W) <= 0``), and the
#: slack it keeps inside every sector region (``1 - a W^-1 a^T >= delta``; the verification asks for half).
_STRICT = 1e-5
_SECTOR = 1e-6
#: The floor of the decrease, relative to the diagonal of an earlier solution's ``W`` (see :func:`_solve`).
_FLOOR = 3e-10

#: Clarabel's tolerances for the first solve of a region of attraction (it gives the coordinates of the second,
#: whose tolerances follow; the verification, not the solver's status, decides either).
_COARSE: dict[str, Any] = {"tol_gap_rel": 1e-4, "tol_gap_abs": 1e-6, "tol_feas": 1e-6}
_FINE: dict[str, Any] = {"tol_gap_rel": 1e-6, "tol_gap_abs": 1e-8, "tol_feas": 1e-7}


def _loop(controller: Controller, plant: ModelLike | None, observer_delay: int, input_delay: int,
          computation_delay: int, predictor: bool) -> Scenario:
    return _scenario.regulation_loop(require_controller(controller), plant, observer_delay, input_delay,
                                     computation_delay, predictor)


def _bounds(x: Any, name: str, k: int, what: str) -> F64:
    """A non-negative finite bound per channel: a number (every channel) or ``k`` values."""
    if np.ndim(x) == 0 or (k == 1 and np.size(x) == 1):
        val = v.scalar(x, name)
        if val < 0:
            raise ParameterError(f"{name}: must be non-negative, got {val}")
        return np.full(k, val)
    arr = v.array(x, name)
    if arr.ndim != 1 or arr.shape[0] != k:
        raise ShapeError(f"{name}: must be a number or have one value per {what} ({k}), got shape {np.shape(x)}")
    for i, a in enumerate(arr):
        if not np.isfinite(a) or a < 0:
            raise ParameterError(f"{name}[{i}]: must be finite and non-negative, got {a}")
    return np.ascontiguousarray(arr, dtype=np.float64)


@dataclass(frozen=True)
class _Lifted:
    """The lifted loop (module docstring): ``M``, the layout, ``E_w``, ``E_v``, ``X_p``, ``C_s``, ``C_u``."""

    M: F64
    layout: dict[str, slice]
    E_w: F64
    E_v: F64
    X_p: F64
    C_s: F64
    C_u: F64

    @property
    def order(self) -> int:
        return int(self.M.shape[0])

    def C_x(self) -> F64:
        sl = self.layout["plant"]
        c = np.zeros((sl.stop - sl.start, self.order))
        c[:, sl] = np.eye(sl.stop - sl.start)
        return c

    def zeta0(self, x0: F64, xh0: F64) -> F64:
        z = np.zeros(self.order)
        z[self.layout["plant"]] = x0
        z[self.layout["estimate"]] = xh0
        return z


def _lifted(scenario: Scenario) -> _Lifted:
    M, layout, E_w, E_v, X_p, C_s, C_u = _core.lifted_loop(scenario)
    names = ("plant", "estimate", "u_line", "y_line")
    return _Lifted(M, {k: slice(a, b) for k, (a, b) in zip(names, layout)}, E_w, E_v, X_p, C_s, C_u)


# ---------------------------------------------------------------------------------------------------------------
# 1. The quasi-sliding band


@dataclass(frozen=True, repr=False)
class Band:
    """The worst case of the loop inside the boundary layer under a bounded disturbance (see :func:`band`).

    Attributes
    ----------
    band : ndarray, shape (m,)
        Certified upper bound of ``sup_k |s_j(k)|`` over every disturbance within the bounds (``inf`` when the
        loop is not stable inside the layer).
    band_lower : ndarray, shape (m,)
        A lower bound (partial sums of the impulse responses, attained by :meth:`worst_case`); the exact worst
        case lies in ``[band_lower, band]``.
    phi : ndarray, shape (m,)
        The boundary layers.
    inside : bool
        ``band <= phi`` on every channel: the loop started at rest never leaves the layer, so the linear
        analysis holds for all time (and ``band`` is the exact worst case to ``tolerance``).
    scale : float
        The largest factor ``a`` with ``a * (w_max, v_max)`` certified inside the layer (``min_j phi_j/band_j``;
        ``inf`` for a zero bound, ``0`` for an unstable loop).
    w_largest, v_largest : ndarray, shape (m,) and (p,)
        ``scale * w_max`` and ``scale * v_max``.
    x_peak : ndarray, shape (n_p,)
        Certified bound of ``sup |x_i(k)|`` (while the loop stays in the layer).
    u_peak : ndarray, shape (m,)
        Certified bound of ``sup |u_j(k)|``: with ``u_max >= u_peak`` the actuator limit is never reached.
    gains : ndarray, shape (2 m + n_p, m + p)
        Upper bounds of the ell-1 norms ``||h_{i -> o}||_1``: rows ``s_1..s_m, x_1..x_{n_p}, u_1..u_m``, columns
        ``w_1..w_m, v_1..v_p``; ``band = gains[:m] @ [w_max; v_max]``.
    tolerance : float
        The largest relative gap ``(upper - lower) / upper`` of the peaks.
    steps : int
        Terms of the impulse responses summed.
    rho, rho_hat : float
        ``rho(M)`` and the contraction factor of the weighted norm that bounds the tail.
    converged : bool
        Every tail met ``rtol`` within ``max_steps`` terms (if not, the bounds are valid but wider).
    w_max, v_max : ndarray, shape (m,) and (p,)
        The bounds analysed.
    """

    band: F64
    band_lower: F64
    phi: F64
    inside: bool
    scale: float
    w_largest: F64
    v_largest: F64
    x_peak: F64
    u_peak: F64
    gains: F64
    tolerance: float
    steps: int
    rho: float
    rho_hat: float
    converged: bool
    w_max: F64
    v_max: F64
    _lifted: _Lifted = field(compare=False)

    @property
    def stable(self) -> bool:
        """Whether the loop is stable inside the layer (the band is finite)."""
        return bool(np.isfinite(self.rho_hat) and self.rho_hat < 1)

    def __repr__(self) -> str:
        if not self.stable:
            return f"Band(unstable inside the layer: rho={self.rho:.6g}; no finite band)"
        b = ", ".join(f"{x:.4g}" for x in self.band)
        p = ", ".join(f"{x:.4g}" for x in self.phi)
        return (f"Band(|s| <= [{b}] vs phi [{p}]: {'inside' if self.inside else 'OUTSIDE'}; scale {self.scale:.4g}; "
                f"u_peak {np.max(self.u_peak):.4g}; rtol {self.tolerance:.1e}, {self.steps} terms)")

    def worst_case(self, steps: int, output: str = "s", index: int = 0) -> tuple[F64, F64]:
        """The disturbance and noise that drive one output at sample ``steps`` to its partial sum.

        For the output ``o`` (``s_j``, ``x_i`` or ``u_j``) with impulse responses ``h_{w_i -> o}``,
        ``h_{v_l -> o}``: ``w_i(k) = w_max_i sign h_{w_i -> o}(steps - k)`` and likewise for ``v``,
        ``k = 0 ... steps - 1``, so that
        ``o(steps) = sum_{t=1}^{steps} (sum_i w_max_i |h_{w_i -> o}(t)| + sum_l v_max_l |h_{v_l -> o}(t)|)``,
        which tends to the peak as ``steps`` grows.

        Parameters
        ----------
        steps : int
            ``N >= 1``. The arrays have ``N + 1`` rows (the last zero), for :func:`obdsmc.simulate` with
            ``N + 2`` desired states, whose ``s``, ``x`` and ``u`` then hold sample ``N``.
        output : {"s", "x", "u"}, optional
        index : int, optional
            The channel of ``s`` or ``u`` (``0 <= index < m``) or the plant state (``< n_p``).

        Returns
        -------
        disturbance : ndarray, shape (N + 1,) for one input, else (N + 1, m)
        noise : ndarray, shape (N + 1,) for one output, else (N + 1, p)
        """
        lf = self._lifted
        rows = {"s": lf.C_s, "x": lf.C_x(), "u": lf.C_u}
        if output not in rows:
            raise ParameterError(f"output: must be 's', 'x' or 'u', got {output!r}")
        if not v.whole(steps) or steps < 1:
            raise ParameterError(f"steps: must be a whole number >= 1, got {steps!r}")
        count = rows[output].shape[0]
        if not v.whole(index) or not 0 <= index < count:
            raise ParameterError(f"index: must be a whole number in [0, {count}), got {index!r}")
        E = np.hstack([lf.E_w, lf.E_v])
        c = rows[output][index]
        h = np.empty((steps, E.shape[1]))  # h[t - 1] = c M^{t-1} E
        z = E.copy()
        for t in range(steps):
            h[t] = c @ z
            z = lf.M @ z
        bounds = np.concatenate([self.w_max, self.v_max])
        # the input at sample k acts on the output at sample `steps` with lag t = steps - k
        sig = np.vstack([np.sign(h[::-1]) * bounds, np.zeros((1, E.shape[1]))])
        m = self.w_max.shape[0]
        w, nz = sig[:, :m], sig[:, m:]
        return (np.ascontiguousarray(w[:, 0] if w.shape[1] == 1 else w),
                np.ascontiguousarray(nz[:, 0] if nz.shape[1] == 1 else nz))


def _scaled(scale: float, x: F64) -> F64:
    """``scale * x`` with ``0`` where ``x`` is (an infinite scale leaves a zero bound at zero)."""
    out = np.zeros_like(x)
    out[x > 0] = scale * x[x > 0]
    return out


def band(controller: Controller, w_max: float | npt.ArrayLike = 0.0, *, v_max: float | npt.ArrayLike = 0.0,
         plant: ModelLike | None = None, observer_delay: int = 0, input_delay: int = 0,
         computation_delay: int = 0, predictor: bool = False, rtol: float = 1e-9,
         max_steps: int = 1_000_000) -> Band:
    r"""The quasi-sliding band: the worst ``|s|`` inside the boundary layer under a bounded disturbance.

    Inside the layer and in regulation the loop is linear (module docstring),
    ``zeta(k+1) = M zeta(k) + E_w w(k) + E_v v(k)``, and for ``|w_i(k)| <= w_max_i``, ``|v_l(k)| <= v_max_l``
    the largest value of an output ``o = c_o zeta`` from rest is the peak-to-peak gain

    .. math:: \sup_k |o(k)| = \sum_i \bar w_i \|h_{w_i\to o}\|_1 + \sum_l \bar v_l \|h_{v_l\to o}\|_1,
              \qquad \|h_{i\to o}\|_1 = \sum_{t\ge1} |c_o M^{t-1} e_i|,

    attained in the limit by the sign of the time-reversed impulse response (:meth:`Band.worst_case`). The Rust
    core sums ``T`` terms and bounds the tail: with ``X > 0`` solving the Stein equation
    ``X - (M/r)^T X (M/r) = I``, ``r = (1 + rho(M))/2``, and ``X = R^T R``, it computes
    ``rho_hat = ||R M R^-1||_2 < 1`` and bounds ``sum_{t > T} |c_o M^{t-1} e_i| <= ||c_o R^-1|| ||R M^T e_i|| /
    (1 - rho_hat)``; it stops when every tail is within ``rtol`` of its partial sum. ``band`` is the certified
    upper bound. If ``band <= phi`` the loop started at rest never leaves the layer, so the linear model holds for
    all time and the bound is exact (to ``rtol``); otherwise it is the linear loop's and the saturated loop may
    differ. Delays are in the lifted state: a delay adds terms such as ``G A B`` that the scalar bound
    ``|G B| w_max / (1 - |gamma|)`` of the undelayed reaching law misses.

    Parameters
    ----------
    controller : Controller
    w_max : float or array_like, shape (m,), optional
        Bound of the input disturbance (:func:`obdsmc.simulate`'s ``disturbance``), per input.
    v_max : float or array_like, shape (p,), optional
        Bound of the measurement noise (``noise``), per output.
    plant : Model, optional
        The true plant (default: the design model).
    observer_delay, input_delay, computation_delay : int, optional
    predictor : bool, optional
        As for :func:`obdsmc.simulate`.
    rtol : float, optional
        Relative tolerance of the sums, in ``(0, 1)``.
    max_steps : int, optional
        The most terms summed.

    Returns
    -------
    Band

    Raises
    ------
    ParameterError
        A negative or non-finite bound (``w_max[i]``), ``rtol`` outside ``(0, 1)``, ``max_steps < 1``, bad delays,
        a loop beyond the eigenvalue order limit.
    ShapeError
        Bounds of the wrong length; a plant that does not fit.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100])),
    ...                         obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j]), 0.25, 1.0)
    >>> b = obdsmc.band(ctl, 0.01, observer_delay=1)
    >>> bool(b.inside), bool(b.band_lower[0] <= b.band[0] <= b.band_lower[0] * (1 + 1e-9))
    (True, True)
    """
    ctl = require_controller(controller)
    sc = _loop(ctl, plant, observer_delay, input_delay, computation_delay, predictor)
    mdl = ctl.model
    w = _bounds(w_max, "w_max", mdl.m, "input")
    nz = _bounds(v_max, "v_max", mdl.p, "output")
    r = v.scalar(rtol, "rtol")
    if not 0 < r < 1:
        raise ParameterError(f"rtol: must be in (0, 1), got {r}")
    if not v.whole(max_steps) or max_steps < 1:
        raise ParameterError(f"max_steps: must be a whole number >= 1, got {max_steps!r}")
    lower, tail, steps, rho, rho_hat, _cond, converged = _core.band_gains(sc, r, int(max_steps))
    lf = _lifted(sc)
    m, np_ = mdl.m, lf.layout["plant"].stop - lf.layout["plant"].start
    upper = lower + tail
    bounds = np.concatenate([w, nz])
    phi = np.atleast_1d(np.asarray(ctl.phi, dtype=np.float64)).copy()
    stable = bool(np.isfinite(rho_hat) and rho_hat < 1)
    if stable:
        peak_hi, peak_lo = upper @ bounds, lower @ bounds
    else:  # no finite bound, whatever the bounds (even zero ones: the loop leaves the layer from any error)
        peak_hi = peak_lo = np.full(upper.shape[0], np.inf)
    band_hi, band_lo = peak_hi[:m], peak_lo[:m]
    hit = band_hi > 0
    if not stable:
        scale = 0.0
    elif not np.any(hit):
        scale = math.inf
    else:
        scale = float(np.min(phi[hit] / band_hi[hit]))
    pos = (peak_hi > 0) & np.isfinite(peak_hi)
    gap = np.zeros_like(peak_hi)
    gap[pos] = (peak_hi[pos] - peak_lo[pos]) / peak_hi[pos]
    tol = float(np.max(gap)) if stable else math.inf
    return Band(band=band_hi, band_lower=band_lo, phi=phi, inside=bool(stable and np.all(band_hi <= phi)),
                scale=scale, w_largest=_scaled(scale, w), v_largest=_scaled(scale, nz),
                x_peak=peak_hi[m:m + np_], u_peak=peak_hi[m + np_:], gains=upper, tolerance=tol,
                steps=int(steps), rho=float(rho), rho_hat=float(rho_hat), converged=bool(converged),
                w_max=w, v_max=nz, _lifted=lf)


# ---------------------------------------------------------------------------------------------------------------
# 2. The region of attraction and the invariant set: the generalised sector condition


def _cvxpy() -> Any:
    """cvxpy with Clarabel, imported on first use (the optional extra ``obdsmc[certify]``)."""
    try:
        import clarabel  # noqa: F401  (the default solver must be there, not only cvxpy)
        import cvxpy
    except ImportError as exc:
        raise ImportError(f"the LMI certificates need cvxpy and clarabel, the optional extra obdsmc[certify]: "
                          f"{_EXTRA} ({exc})") from exc
    return cvxpy


@dataclass(frozen=True)
class _Sat:
    """The saturated loop ``zeta+ = M zeta - Bu N psi1(Cz zeta) - Bu psi2(Cu zeta - N psi1) + E w`` with both
    dead zones of unit level: ``Cz = C_s / phi``, ``Cu = C_u / u_max``, ``N = diag(1/u_max) (G B)^-1 diag(K)``,
    ``Bu`` the input placement times ``diag(u_max)`` (without a limit ``Cu = None`` and ``u_max = 1``)."""

    M: F64
    Bu: F64
    N: F64
    Cz: F64
    Cu: F64 | None
    lifted: _Lifted


def _saturated(ctl: Controller, sc: Scenario, lf: _Lifted, u_max: F64 | None) -> _Sat:
    mdl = ctl.model
    m, n = mdl.m, mdl.n
    G = np.asarray(ctl.G, dtype=np.float64).reshape(m, n)
    K = np.atleast_1d(np.asarray(ctl.K, dtype=np.float64))
    phi = np.atleast_1d(np.asarray(ctl.phi, dtype=np.float64))
    dd, di, dc = (int(sc[k] or 0) for k in ("observer_delay", "input_delay", "computation_delay"))
    Bu = np.zeros((lf.order, m))
    if dc + di == 0:
        Bu[lf.layout["plant"]] = lf.E_w[lf.layout["plant"]]
    if dd + dc == 0:
        Bu[lf.layout["estimate"]] = mdl.B2
    if dc + max(dd, di) > 0:
        st = lf.layout["u_line"].start
        Bu[st:st + m] = np.eye(m)
    N: F64 = np.linalg.solve(G @ mdl.B2, np.diag(K)).astype(np.float64)
    Cz = lf.C_s / phi[:, None]
    if u_max is None:
        return _Sat(lf.M, Bu, N, Cz, None, lf)
    return _Sat(lf.M, Bu * u_max[None, :], N / u_max[:, None], Cz, lf.C_u / u_max[:, None], lf)


def _lmi_blocks(sat: _Sat, W: Any, Z1: Any, Z2: Any, S1: Any, S2: Any, lam: float, Ew: Any, Dw: Any,
                hstack: Any, vstack: Any, zeros: Any) -> Any:
    """The congruence-transformed decrease condition (see :func:`region_of_attraction`), for NumPy or cvxpy
    operands: rows ``zeta, psi1, [psi2], [w], zeta+``."""
    M, Bu, N = sat.M, sat.Bu, sat.N
    dim, m = M.shape[0], N.shape[0]
    q = 0 if Ew is None else Ew.shape[1]
    MW = M @ W
    blocks: list[list[Any]] = []
    row0 = [-lam * W, Z1.T] + ([Z2.T] if Z2 is not None else []) + ([zeros((dim, q))] if q else []) + [MW.T]
    row1 = [Z1, -2 * S1] + ([-S1 @ N.T] if Z2 is not None else []) + ([zeros((m, q))] if q else []) + \
        [-S1 @ N.T @ Bu.T]
    blocks = [row0, row1]
    if Z2 is not None:
        blocks.append([Z2, -N @ S1, -2 * S2] + ([zeros((m, q))] if q else []) + [-S2 @ Bu.T])
    if q:
        blocks.append([zeros((q, dim)), zeros((q, m))] + ([zeros((q, m))] if Z2 is not None else [])
                      + [-(1 - lam) * Dw, Ew.T])
    last = [MW, -Bu @ N @ S1] + ([-Bu @ S2] if Z2 is not None else []) + ([Ew] if q else []) + [-W]
    blocks.append(last)
    return vstack([hstack(r) for r in blocks])


def _blkdiag(blocks: list[Any], cp: Any) -> Any:
    """A block-diagonal cvxpy expression."""
    sizes = [b.shape[0] for b in blocks]
    rows = []
    for i, b in enumerate(blocks):
        rows.append([b if j == i else np.zeros((sizes[i], sizes[j])) for j in range(len(blocks))])
    return cp.bmat(rows)


def _jacobi_max(A: F64) -> float:
    """The largest eigenvalue of ``D^-1/2 A D^-1/2``, ``D = |diag(A)|`` (a congruence: the same inertia as ``A``,
    with the scale of every row removed)."""
    d = np.sqrt(np.abs(np.diag(A)))
    d[d == 0] = 1.0
    return float(np.linalg.eigvalsh(A / d[:, None] / d[None, :]).max())


@dataclass(frozen=True, repr=False)
class Certificate:
    """An ellipsoid ``{zeta : zeta^T P zeta <= 1}`` of the lifted state, verified (see
    :func:`region_of_attraction`, :func:`invariant_set`).

    Attributes
    ----------
    kind : str
        ``"region of attraction"`` (every trajectory from the ellipsoid converges to the origin) or
        ``"invariant set"`` (under the disturbance bounds no trajectory from it leaves it).
    certified : bool
        Whether the matrices passed the independent verification; ``False`` when no certificate was found
        (``reason`` says why: the loop is unstable inside the layer, the LMI is infeasible, or the solver's
        matrices failed the check) — the other attributes are then empty.
    reason : str
    P, W : ndarray, shape (N, N)
        The ellipsoid's matrix and its inverse, ``N = n_p + n + m Du + p d`` (the layout of
        :func:`obdsmc.loop_matrix`).
    layout : dict of str to slice
    directions : ndarray, shape (q, n_p + n)
        Initial states ``[x0, xh0]`` (delay lines at zero, as :func:`obdsmc.simulate` starts).
    radii : ndarray, shape (q,)
        ``zeta0(r d)`` lies in the ellipsoid for ``|r| <= radii``: ``1 / sqrt(zeta0(d)^T P zeta0(d))``.
    s_peak, x_peak : ndarray, shape (m,) and (n_p,)
        ``max |s_j|``, ``max |x_i|`` over the ellipsoid, ``sqrt(c W c^T)``.
    margins : dict of str to float
        Verified margins, each positive when the condition holds: ``"lmi"`` (minus the largest eigenvalue of the
        row-scaled decrease LMI), ``"W"`` (the smallest of the row-scaled ``W``), ``"sector"`` (the smallest
        slack ``1 - a_i W^-1 a_i^T`` of the sector regions), ``"tolerance"`` (what each had to exceed).
    lam : float
        The decrease rate (``V(zeta+) <= lam V(zeta) + (1 - lam) w^T D w``): 1 for a region of attraction.
    solver, status : str
        The solver and the status it reported (not trusted: ``certified`` is the verification's verdict).
    solve_time : float
        Seconds in the solver (all its calls).
    """

    kind: str
    certified: bool
    reason: str
    P: F64
    W: F64
    layout: dict[str, slice]
    directions: F64
    radii: F64
    s_peak: F64
    x_peak: F64
    margins: dict[str, float]
    lam: float
    solver: str
    status: str
    solve_time: float

    def __repr__(self) -> str:
        if not self.certified:
            return f"Certificate({self.kind}: NOT certified: {self.reason})"
        rad = ", ".join(f"{r:.4g}" for r in self.radii)
        return (f"Certificate({self.kind}, order {self.P.shape[0]}: radii [{rad}]; |s| <= "
                f"{np.max(self.s_peak):.4g}; margins lmi {self.margins['lmi']:.1e}, sector "
                f"{self.margins['sector']:.1e}; {self.solver} {self.solve_time:.2f} s)")

    def contains(self, x0: npt.ArrayLike, xh0: npt.ArrayLike | None = None) -> bool:
        """Whether the initial state ``zeta(0) = [x0; xh0; 0; 0]`` lies in the ellipsoid (``xh0`` zero if not
        given)."""
        if not self.certified:
            raise ParameterError("contains: the certificate was not found; there is no ellipsoid")
        lay = self.layout
        np_, n = lay["plant"].stop - lay["plant"].start, lay["estimate"].stop - lay["estimate"].start
        z = np.zeros(self.P.shape[0])
        z[lay["plant"]] = v.vector(x0, "x0", np_)
        z[lay["estimate"]] = np.zeros(n) if xh0 is None else v.vector(xh0, "xh0", n)
        return bool(z @ self.P @ z <= 1.0)

    def values(self, trajectory: Trajectory) -> F64:
        """``V(zeta(k)) = zeta(k)^T P zeta(k)`` along a simulated run of the certified loop, one value per sample.

        ``zeta(k)`` is read off the record: the plant state and the estimate as recorded, the delay lines from
        the recorded ``u`` and ``y`` (zero before ``k = 0``, as :func:`obdsmc.simulate` starts). A value
        ``<= 1`` means the run is inside the ellipsoid at that sample; for a region of attraction the
        certificate then proves that it converges. The run must be of the loop the certificate was computed for
        (its plant, delays and limits); only the shapes are checked.

        Raises
        ------
        ParameterError
            A certificate that was not found.
        ShapeError
            A run whose state, estimate or signals do not fit the certificate's layout.
        """
        if not self.certified:
            raise ParameterError("values: the certificate was not found; there is no ellipsoid")
        lay = self.layout
        m = self.s_peak.shape[0]
        k = len(trajectory.t)
        x, xh = np.reshape(trajectory.x, (k, -1)), np.reshape(trajectory.xh, (k, -1))
        u, y = np.reshape(trajectory.u, (k, -1)), np.reshape(trajectory.y, (k, -1))
        sizes = {"plant": x.shape[1], "estimate": xh.shape[1]}
        for name, got in sizes.items():
            want = lay[name].stop - lay[name].start
            if got != want:
                raise ShapeError(f"trajectory: its {name} state has {got} entries, the certificate's {want}")
        p = y.shape[1]
        du, dy = lay["u_line"].stop - lay["u_line"].start, lay["y_line"].stop - lay["y_line"].start
        if u.shape[1] != m or du % m or dy % p:
            raise ShapeError(f"trajectory: {u.shape[1]} inputs and {p} outputs do not fit the certificate's "
                             f"delay lines ({du} and {dy} entries for m = {m})")
        z = np.zeros((k, self.P.shape[0]))
        z[:, lay["plant"]], z[:, lay["estimate"]] = x, xh
        for j in range(1, min(du // m, k - 1) + 1):
            st = lay["u_line"].start + (j - 1) * m
            z[j:, st:st + m] = u[:-j]
        for j in range(1, min(dy // p, k - 1) + 1):
            st = lay["y_line"].start + (j - 1) * p
            z[j:, st:st + p] = y[:-j]
        return np.asarray(np.einsum("ij,jk,ik->i", z, self.P, z), dtype=np.float64)


def _refused(kind: str, reason: str, directions: F64, lam: float, solver: str, status: str, t: float,
             lay: dict[str, slice]) -> Certificate:
    e = np.zeros((0, 0))
    return Certificate(kind, False, reason, e, e, lay, directions, np.zeros(0), np.zeros(0), np.zeros(0), {},
                       lam, solver, status, t)


def _directions(directions: Any, np_: int, n: int) -> F64:
    if directions is None:
        return np.hstack([np.eye(np_), np.zeros((np_, n))])
    arr = v.array(directions, "directions")
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != np_ + n or arr.shape[0] < 1:
        raise ShapeError(f"directions: must have shape (q, n_p + n) = (q, {np_ + n}), one initial state [x0, xh0] "
                         f"a row, got shape {np.shape(directions)}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError("directions: every entry must be finite")
    if np.any(np.all(arr == 0, axis=1)):
        raise ParameterError("directions: a direction is zero")
    return np.ascontiguousarray(arr, dtype=np.float64)


def _precondition(sat: _Sat, size: float = 1.0) -> F64:
    """A coordinate change ``zeta = T zeta~`` in which the linear loop's Lyapunov ellipsoid, sized to fit the
    boundary layer and the actuator limit, is the unit ball (``W~ ~ I`` at the solution)."""
    import scipy.linalg

    M = sat.M
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", scipy.linalg.LinAlgWarning)
            X = scipy.linalg.solve_discrete_lyapunov(M.T, np.eye(M.shape[0]))  # M^T X M - X + I = 0
        X = 0.5 * (X + X.T)
        W0 = np.linalg.inv(X)
        np.linalg.cholesky(W0)
    except (scipy.linalg.LinAlgWarning, np.linalg.LinAlgError):  # nearly unstable: no better scale than I
        W0 = np.eye(M.shape[0])
    W0 = 0.5 * (W0 + W0.T)
    rows = sat.Cz if sat.Cu is None else np.vstack([sat.Cz, sat.Cu])
    W0 *= size / max(float(np.max(np.einsum("ij,jk,ik->i", rows, W0, rows))), 1e-300)
    return np.asarray(np.linalg.cholesky(W0), dtype=np.float64)


def _factor(W: F64) -> F64 | None:
    """The Cholesky factor of the symmetric part of ``W`` (``None`` when it is not positive definite)."""
    try:
        return np.asarray(np.linalg.cholesky(0.5 * (W + W.T)), dtype=np.float64)
    except np.linalg.LinAlgError:
        return None


def _verify(sat: _Sat, W: F64, Z1: F64, Z2: F64 | None, s1: F64, s2: F64 | None, lam: float, Ew: F64 | None,
            Dw: F64 | None, delta: float) -> tuple[bool, str, dict[str, float]]:
    """Independent float64 check of the returned matrices: the decrease LMI negative definite, ``W`` positive
    definite, the diagonal multipliers positive, every sector region's slack at least ``delta / 2``."""
    W = 0.5 * (W + W.T)
    S1, S2 = np.diag(s1), None if s2 is None else np.diag(s2)
    L = _lmi_blocks(sat, W, Z1, Z2, S1, S2, lam, Ew, Dw, np.hstack, np.vstack, np.zeros)
    L = 0.5 * (L + L.T)
    tol = 64 * L.shape[0] * np.finfo(float).eps
    lmi = -_jacobi_max(L)
    wmin = -_jacobi_max(-W)
    margins = {"lmi": lmi, "W": wmin, "tolerance": tol}
    if np.min(s1) <= 0 or (s2 is not None and np.min(s2) <= 0):
        margins["sector"] = -math.inf
        return False, "a multiplier of the sector condition is not positive", margins
    if not wmin > tol:
        margins["sector"] = -math.inf
        return False, f"W is not positive definite (margin {wmin:.3e} <= {tol:.1e})", margins
    ch = np.linalg.cholesky(W)
    rows = [sat.Cz @ W - Z1] + ([] if Z2 is None else [sat.Cu @ W - Z2])  # type: ignore[operator]
    a = np.vstack(rows)
    y = np.linalg.solve(ch, a.T)
    slack = float(np.min(1.0 - np.sum(y * y, axis=0)))
    margins["sector"] = slack
    if not lmi > tol:
        return False, f"the decrease LMI is not negative definite (margin {lmi:.3e} <= {tol:.1e})", margins
    if not slack >= delta / 2:
        return False, f"the ellipsoid leaves a sector region (slack {slack:.3e} < {delta / 2:.1e})", margins
    return True, "verified", margins


_Out = tuple[F64, F64, "F64 | None", F64, "F64 | None"]


def _solve(sat: _Sat, dirs_z: F64 | None, lam: float, Ew: F64 | None, Dw: F64 | None, solver: str,
           eps: float, delta: float, size: float = 1.0, *, T: F64 | None = None,
           floor: _Out | None = None, options: dict[str, Any] | None = None
           ) -> tuple[str, float, _Out | None]:
    """One LMI solve in the preconditioned coordinates ``zeta = T zeta~`` (by default the linear loop's Lyapunov
    ellipsoid, reaching ``size`` times the layer's squared extent, made the unit ball; a refining solve passes the
    Cholesky factor of an earlier ``W``); returns the status, the time and the matrices mapped back to the lifted
    state's coordinates (``None`` when the solver returned none).

    The strictness has two terms: ``eps blkdiag(W, S1, [S2], [.], W)``, relative to the variables, and
    ``_FLOOR blkdiag(diag(W0), diag(s1_0), [diag(s2_0)], [.], diag(W0))`` of an earlier solution ``floor`` (of
    ``T T^T`` and ones without one), a margin the row-scaled verification sees however thin the ellipsoid."""
    import scipy.linalg

    cp = _cvxpy()
    if T is None:
        T = _precondition(sat, size)
    Ti = np.linalg.inv(T)
    st = _Sat(Ti @ sat.M @ T, Ti @ sat.Bu, sat.N, sat.Cz @ T, None if sat.Cu is None else sat.Cu @ T, sat.lifted)
    dim, m = st.M.shape[0], st.N.shape[0]
    W = cp.Variable((dim, dim), symmetric=True)
    Z1 = cp.Variable((m, dim))
    s1 = cp.Variable(m)
    Z2 = None if st.Cu is None else cp.Variable((m, dim))
    s2 = None if st.Cu is None else cp.Variable(m)
    Ewt = None if Ew is None else Ti @ Ew
    L = _lmi_blocks(st, W, Z1, Z2, cp.diag(s1), None if s2 is None else cp.diag(s2), lam, Ewt, Dw,
                    cp.hstack, cp.vstack, np.zeros)
    # strictness relative to the variables (scale-free): L + eps blkdiag(W, S1, [S2], [(1 - lam) D], W) <= 0
    scale = [W, cp.diag(s1)] + ([] if s2 is None else [cp.diag(s2)]) + ([] if Dw is None else [(1 - lam) * Dw]) \
        + [W]
    L = 0.5 * (L + L.T) + eps * _blkdiag(scale, cp)
    # a floor on the decrease, relative to an earlier solution's diagonal (to the unit ball when there is none):
    # a margin the row-scaled verification sees whatever the conditioning of W, and W > 0 from the first block
    W0, t1, t2 = (T @ T.T, np.ones(m), np.ones(m)) if floor is None else (floor[0], floor[3], floor[4])
    dw = Ti @ np.diag(np.diag(W0)) @ Ti.T
    dw = 0.5 * (dw + dw.T)
    fl = [dw, np.diag(t1)] + ([] if s2 is None else [np.diag(np.ones(m) if t2 is None else t2)]) \
        + ([] if Dw is None else [(1 - lam) * Dw]) + [dw]
    L = L + _FLOOR * scipy.linalg.block_diag(*fl)
    cons = [L << 0, s1 >= 1e-9]
    if s2 is not None:
        cons.append(s2 >= 1e-9)
    # The sector regions (a_i W^-1 a_i^T <= 1 - delta, a_i = c_i W - z_i) and the directions (d_l^T W^-1 d_l
    # <= mu) in one cone: [[R, [A; D^T]], [., W]] >= 0 with R free symmetric and diag(R) <= (1 - delta, mu) is
    # R >= [A; D^T] W^-1 [A^T, D], whose diagonal is each condition: the same set as one small cone a condition,
    # with one block of the solver's matrices instead of 2 m + q (they all share W).
    pairs: list[tuple[F64, Any]] = [(st.Cz, Z1)] + ([] if Z2 is None or st.Cu is None else [(st.Cu, Z2)])
    rows = [C @ W - Z for C, Z in pairs]
    bounds: list[Any] = [np.full(sum(r.shape[0] for r in rows), 1.0 - delta)]
    objective: Any
    if dirs_z is not None:
        mu = cp.Variable()
        dt = (Ti @ dirs_z.T).T
        # one common scale for the directions (the objective's weighting between them is kept): mu ~ 1 when the
        # ellipsoid reaches about the unit ball along them, not ~ |d~|^2, which inflates the solver's residuals
        dt = dt / float(np.max(np.linalg.norm(dt, axis=1)))
        rows.append(dt)
        bounds.append(mu * np.ones(dt.shape[0]))
        objective = cp.Minimize(mu)
    else:
        t = cp.Variable()
        cons += [st.Cz[j] @ W @ st.Cz[j] <= t for j in range(m)]
        objective = cp.Minimize(t)
    A = cp.vstack(rows)
    k = A.shape[0]
    R = cp.Variable((k, k), symmetric=True)
    cons.append(cp.bmat([[R, A], [A.T, W]]) >> 0)
    cons.append(cp.diag(R) <= cp.hstack(bounds))
    prob = cp.Problem(objective, cons)
    t0 = time.perf_counter()
    try:
        # cvxpy warns of an inaccurate solution; the status says the same, and the verification decides
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=solver, **((options or {}) if solver.upper() == "CLARABEL" else {}))
    except cp.error.SolverError as exc:
        return f"solver error: {exc}", time.perf_counter() - t0, None
    elapsed = time.perf_counter() - t0
    if W.value is None or s1.value is None or Z1.value is None:
        return str(prob.status), elapsed, None
    Wt = np.asarray(W.value, dtype=np.float64)
    out = (T @ Wt @ T.T, np.asarray(Z1.value) @ T.T, None if Z2 is None else np.asarray(Z2.value) @ T.T,
           np.asarray(s1.value, dtype=np.float64), None if s2 is None else np.asarray(s2.value, dtype=np.float64))
    return str(prob.status), elapsed, out


def _limit(u_max: Any, m: int) -> F64 | None:
    if u_max is None:
        return None
    u = np.atleast_1d(np.asarray(v.per_input(u_max, "u_max", m), dtype=np.float64))
    for i, x in enumerate(u):
        if not x > 0:
            raise ParameterError(f"u_max{'' if m == 1 else f'[{i}]'}: must be positive, got {x}")
    return u


def _setup(controller: Controller, plant: ModelLike | None, delays: tuple[int, int, int, bool], u_max: Any,
           solver: Any) -> tuple[Controller, _Sat, float]:
    ctl = require_controller(controller)
    sc = _loop(ctl, plant, *delays)
    if not isinstance(solver, str):
        raise ParameterError(f"solver: must be a cvxpy solver name, got {solver!r}")
    lf = _lifted(sc)
    if lf.order > MAX_LMI_ORDER:
        raise ParameterError(f"observer_delay, input_delay, computation_delay: the lifted loop has order {lf.order}; "
                             f"the LMI certificates are computed up to order {MAX_LMI_ORDER}")
    sat = _saturated(ctl, sc, lf, _limit(u_max, ctl.model.m))
    rho = float(np.max(np.abs(np.linalg.eigvals(lf.M))))
    return ctl, sat, rho


def _certificate(kind: str, sat: _Sat, dirs: F64, out: tuple[F64, F64, F64 | None, F64, F64 | None], lam: float,
                 Ew: F64 | None, Dw: F64 | None, delta: float, solver: str, status: str, t: float) -> Certificate:
    lay = sat.lifted.layout
    W, Z1, Z2, s1, s2 = out
    W = 0.5 * (W + W.T)
    ok, reason, margins = _verify(sat, W, Z1, Z2, s1, s2, lam, Ew, Dw, delta)
    if not ok:
        return _refused(kind, f"the solver's matrices fail the verification: {reason} (solver status {status})",
                        dirs, lam, solver, status, t, lay)
    P = np.linalg.inv(W)
    P = 0.5 * (P + P.T)
    lf = sat.lifted
    z0 = np.array([lf.zeta0(d[:lay["plant"].stop], d[lay["plant"].stop:]) for d in dirs])
    radii = 1.0 / np.sqrt(np.einsum("ij,jk,ik->i", z0, P, z0))
    s_peak = np.sqrt(np.einsum("ij,jk,ik->i", lf.C_s, W, lf.C_s))
    cx = lf.C_x()
    x_peak = np.sqrt(np.einsum("ij,jk,ik->i", cx, W, cx))
    return Certificate(kind, True, reason, P, W, lay, dirs, radii, s_peak, x_peak, margins, lam, solver, status, t)


def region_of_attraction(controller: Controller, *, directions: npt.ArrayLike | None = None,
                         u_max: float | npt.ArrayLike | None = None, plant: ModelLike | None = None,
                         observer_delay: int = 0, input_delay: int = 0, computation_delay: int = 0,
                         predictor: bool = False, solver: str = "CLARABEL") -> Certificate:
    r"""An ellipsoid of initial states from which the saturated loop converges, largest in the given directions.

    Outside the boundary layer the law is ``K sat(s/phi)`` and the actuator clips at ``u_max``: two nested dead
    zones (module docstring). The generalised sector condition (Gomes da Silva & Tarbouriech 2005; Tarbouriech,
    Garcia, Gomes da Silva & Queinnec 2011, Lemma 1.6) says that for a dead zone ``psi(y) = y - sat(y)`` of unit
    level, ``psi(y)^T T (psi(y) - G zeta) <= 0`` for every diagonal ``T > 0`` wherever ``|(y - G zeta)_i| <= 1``.
    Applied to ``psi1(Cz zeta)`` and to ``psi2(Cu zeta - N psi1)`` with the second's ``G zeta - N psi1`` (so
    that its region ``|(Cu - G2) zeta|_i <= 1`` does not involve ``psi1``), ``V = zeta^T P zeta`` decreases on the
    ellipsoid if, with ``W = P^-1``, ``Z_k = G_k W``, ``S_k = T_k^-1`` (a congruence by ``diag(W, S1, S2, I)``),

    .. math::
        \begin{bmatrix} -W & Z_1^T & Z_2^T & W M^T \\ Z_1 & -2 S_1 & -S_1 N^T & -S_1 N^T B_u^T \\
        Z_2 & -N S_1 & -2 S_2 & -S_2 B_u^T \\ M W & -B_u N S_1 & -B_u S_2 & -W \end{bmatrix} \prec 0,
        \qquad \begin{bmatrix} 1 & c_i W - z_i \\ \star & W \end{bmatrix} \succeq 0

    for every row ``c_i`` of ``Cz`` (with the rows ``z_i`` of ``Z_1``) and of ``Cu`` (with ``Z_2``): then every
    trajectory from the ellipsoid stays in it and converges to the origin. The radius along the directions
    ``d_l`` is maximised: minimise ``mu`` with ``[[mu, d_l^T], [d_l, W]] >= 0``.

    The problem is solved with cvxpy and Clarabel twice: first, to a loose tolerance, in coordinates where the
    linear loop's Lyapunov ellipsoid (sized to the layer and the limit) is the unit ball, then in coordinates where
    the first solution's ellipsoid is (the optimum is thin in the directions that do not count and large along the
    ones that do: in its own coordinates it is about the unit ball, which the solver's tolerances fit). The
    directions enter with one common scale (the objective is about 1), the decrease is asked strictly relative to
    the variables (``L + 1e-5 blkdiag(W, S_1, S_2, W)``) and with a floor ``3e-10`` relative to the first
    solution's diagonal, and every sector region keeps a slack of ``1e-6``. The ``2 m`` sector conditions and the
    ``q`` directions, which all share ``W``, enter as one cone, ``[[R, [A; D^T]], [., W]] >= 0`` with ``R`` free
    and ``diag(R) <= (1 - 1e-6, mu)`` (rows ``a_i = c_i W - z_i`` of ``A``): the same set, with one dense block
    in the solver's linear systems instead of ``2 m + q``. The solver's status is not trusted: the matrices mapped
    back to the lifted state are checked in float64 (the row-scaled LMI's largest eigenvalue below
    ``-64 dim eps``, ``W`` positive definite, each region's Schur complement at least ``5e-7``), and a certificate
    that fails is refused; of the two solves, the verified one with the larger smallest radius is returned (if
    neither is, both are repeated with the first unit ball 100 times larger, then 100 times smaller).

    Parameters
    ----------
    controller : Controller
    directions : array_like, shape (q, n_p + n) or (n_p + n,), optional
        Initial states ``[x0, xh0]`` to maximise the radius along (default: each plant state alone,
        ``xh0 = 0``).
    u_max : float or array_like, shape (m,), optional
        The actuator limits (none by default: the boundary layer's saturation alone).
    plant : Model, optional
    observer_delay, input_delay, computation_delay : int, optional
    predictor : bool, optional
        As for :func:`obdsmc.simulate`.
    solver : str, optional
        The cvxpy solver (Clarabel by default; SCS is known to return "optimal" matrices that violate these
        LMIs — the verification refuses them).

    Returns
    -------
    Certificate
        ``certified=False`` with the reason when none is found (an unstable loop inside the layer, an infeasible
        LMI, a solver failure or a failed verification): a missing certificate is an answer, not an error.

    Raises
    ------
    ImportError
        cvxpy or clarabel missing (the extra ``obdsmc[certify]``).
    ParameterError, ShapeError
        Bad directions, limits or delays; a lifted order over ``MAX_LMI_ORDER``.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100])),
    ...                         obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j]), 0.25, 1.0)
    >>> cert = obdsmc.region_of_attraction(ctl, u_max=5.0, directions=[[0, 1, 0, 0]])  # the tip position
    >>> bool(cert.certified and cert.margins["lmi"] > cert.margins["tolerance"])
    True
    >>> r = cert.radii[0]
    >>> cert.contains([0, 0.99 * r]), cert.contains([0, 1.01 * r])
    (True, False)
    """
    ctl, sat, rho = _setup(controller, plant, (observer_delay, input_delay, computation_delay, predictor), u_max,
                           solver)
    lay = sat.lifted.layout
    dirs = _directions(directions, lay["plant"].stop - lay["plant"].start,
                       lay["estimate"].stop - lay["estimate"].start)
    kind = "region of attraction"
    if not rho < 1:
        return _refused(kind, f"the loop is not stable inside the boundary layer (rho = {rho:.6g}): no ellipsoid "
                        "around the origin is contractive", dirs, 1.0, solver, "not solved", 0.0, lay)
    z0 = np.array([sat.lifted.zeta0(d[:lay["plant"].stop], d[lay["plant"].stop:]) for d in dirs])
    delta = _SECTOR
    # The preconditioner sizes the unit ball to the layer; the optimum may be far larger (without an actuator
    # limit the ellipsoid reaches far beyond the layer) and far thinner in the directions that do not count. A
    # second solve in the coordinates of the first solution's ellipsoid (its unit ball there) refines it, with a
    # floor on the decrease relative to the first solution's diagonal. If neither is verified, both are repeated
    # with the first ball 100 times larger, then 100 times smaller.
    total, reason, status = 0.0, "", "not solved"
    for size in (1.0, 1e2, 1e-2):
        status, t, out = _solve(sat, z0, 1.0, None, None, solver, _STRICT, delta, size, options=_COARSE)
        total += t
        if out is None:
            reason = f"the LMI has no solution the solver could find (status {status})"
            continue
        cands = [_certificate(kind, sat, dirs, out, 1.0, None, None, delta, solver, status, total)]
        T2 = _factor(out[0])
        if T2 is not None:
            status2, t2, out2 = _solve(sat, z0, 1.0, None, None, solver, _STRICT, delta, T=T2,
                                       floor=out, options=_FINE)
            total += t2
            if out2 is not None:
                cands.append(_certificate(kind, sat, dirs, out2, 1.0, None, None, delta, solver, status2, total))
        good = [c for c in cands if c.certified]
        if good:
            c = max(good, key=lambda c: float(np.min(c.radii)))
            return Certificate(c.kind, True, c.reason, c.P, c.W, c.layout, c.directions, c.radii, c.s_peak,
                               c.x_peak, c.margins, c.lam, c.solver, c.status, total)
        reason = cands[-1].reason
    return _refused(kind, reason, dirs, 1.0, solver, status, total, lay)


def invariant_set(controller: Controller, w_max: float | npt.ArrayLike = 0.0, *,
                  v_max: float | npt.ArrayLike = 0.0, u_max: float | npt.ArrayLike | None = None,
                  plant: ModelLike | None = None, observer_delay: int = 0, input_delay: int = 0,
                  computation_delay: int = 0, predictor: bool = False, lams: npt.ArrayLike | None = None,
                  solver: str = "CLARABEL") -> Certificate:
    r"""An ellipsoid the saturated loop never leaves under bounded disturbances, smallest in ``|s|/phi``.

    With the dead zones of :func:`region_of_attraction` and the disturbances ``w = [w; v]`` of the module
    docstring, ``|w_i| <= wbar_i`` implies ``w^T D w <= 1`` for ``D = diag(1 / (q wbar_i^2))`` (``q`` channels
    with a nonzero bound; the LMI takes ``w`` in units of its bounds, ``D = I/q``). If for a ``lam`` in ``(0, 1)``

    .. math::
        V(\zeta^+) - \lambda V(\zeta) - (1 - \lambda) w^T D w - 2 \psi_1^T T_1 (\psi_1 - G_1\zeta)
        - 2 \psi_2^T T_2 (\psi_2 - G_2 \zeta + N \psi_1) \le 0,

    an LMI in ``W, Z_1, Z_2, S_1, S_2`` as in :func:`region_of_attraction` with a row and column for ``w`` and
    ``-lam W`` in the first block, then ``V(zeta) <= 1`` implies ``V(zeta+) <= 1``: the ellipsoid is invariant,
    and since it contains the origin, the loop started at rest stays in it. ``max_j c_j W c_j^T / phi_j^2`` is
    minimised for each ``lam`` of ``lams`` and the smallest verified ellipsoid is returned. Its ``s_peak`` bounds
    the band; :func:`band` is the exact value inside the layer, so ``s_peak >= band`` (the ellipsoid's
    conservatism).

    Parameters
    ----------
    controller : Controller
    w_max : float or array_like, shape (m,), optional
        Bound of the input disturbance.
    v_max : float or array_like, shape (p,), optional
        Bound of the measurement noise.
    u_max : float or array_like, shape (m,), optional
        Actuator limits.
    plant : Model, optional
    observer_delay, input_delay, computation_delay : int, optional
    predictor : bool, optional
        As for :func:`region_of_attraction`.
    lams : array_like, optional
        The decrease rates tried, in ``(rho(M)^2, 1)`` (default: four between ``rho^2`` and 1).
    solver : str, optional

    Returns
    -------
    Certificate
        ``directions`` are the plant's unit states; ``certified=False`` with the reason when no invariant
        ellipsoid is found (for example a disturbance too large for the sector regions).

    Raises
    ------
    ImportError, ParameterError, ShapeError
        As :func:`region_of_attraction`; all bounds zero (the origin itself is the invariant set).

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100])),
    ...                         obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j]), 0.25, 1.0)
    >>> inv = obdsmc.invariant_set(ctl, 0.01, u_max=5.0)
    >>> b = obdsmc.band(ctl, 0.01)
    >>> bool(inv.certified and inv.s_peak[0] >= b.band_lower[0])   # the ellipsoid holds the worst case
    True
    """
    ctl, sat, rho = _setup(controller, plant, (observer_delay, input_delay, computation_delay, predictor), u_max,
                           solver)
    mdl = ctl.model
    w = _bounds(w_max, "w_max", mdl.m, "input")
    nz = _bounds(v_max, "v_max", mdl.p, "output")
    lf = sat.lifted
    E = np.hstack([lf.E_w, lf.E_v])
    bounds = np.concatenate([w, nz])
    keep = bounds > 0
    if not np.any(keep):
        raise ParameterError("w_max, v_max: at least one bound must be positive (without a disturbance the origin "
                             "is invariant)")
    # the disturbances in units of their bounds: |w~_i| <= 1, w~^T (I/q) w~ <= 1
    Ew = np.ascontiguousarray(E[:, keep] * bounds[keep][None, :])
    q = int(np.sum(keep))
    Dw = np.eye(q) / q
    # the linear loop's worst |s|/phi sizes the preconditioner (the invariant ellipsoid is about that small)
    lin = band(ctl, w, v_max=nz, plant=plant, observer_delay=observer_delay, input_delay=input_delay,
               computation_delay=computation_delay, predictor=predictor)
    size = float(np.clip(np.max(lin.band / lin.phi) ** 2, 1e-12, 1.0)) if lin.stable else 1.0
    lay = lf.layout
    dirs = _directions(None, lay["plant"].stop - lay["plant"].start, lay["estimate"].stop - lay["estimate"].start)
    kind = "invariant set"
    if not rho < 1:
        return _refused(kind, f"the loop is not stable inside the boundary layer (rho = {rho:.6g})", dirs, math.nan,
                        solver, "not solved", 0.0, lay)
    if lams is None:
        lam_list = [rho ** 2 + (1 - rho ** 2) * f for f in (0.2, 0.5, 0.8, 0.95)]
    else:
        lam_arr = np.atleast_1d(v.array(lams, "lams")).astype(float)
        if lam_arr.ndim != 1 or lam_arr.size == 0 or not np.all((lam_arr > 0) & (lam_arr < 1)):
            raise ParameterError(f"lams: must be decrease rates in (0, 1), got {lams!r}")
        lam_list = [float(x) for x in lam_arr]
    best: Certificate | None = None
    total, last = 0.0, "not solved"
    delta = _SECTOR
    for lam in lam_list:
        status, t, out = _solve(sat, None, lam, Ew, Dw, solver, _STRICT, delta, size)
        total += t
        last = f"status {status}"
        if out is None:
            continue
        c = _certificate(kind, sat, dirs, out, lam, Ew, Dw, delta, solver, status, t)
        if not c.certified:
            last = c.reason
        if c.certified and (best is None or np.max(c.s_peak / np.atleast_1d(ctl.phi)) <
                            np.max(best.s_peak / np.atleast_1d(ctl.phi))):
            best = c
    if best is None:
        return _refused(kind, f"no invariant ellipsoid found for any decrease rate tried (the last: {last})",
                        dirs, math.nan, solver, last, total, lay)
    return Certificate(best.kind, True, best.reason, best.P, best.W, best.layout, best.directions, best.radii,
                       best.s_peak, best.x_peak, best.margins, best.lam, best.solver, best.status, total)
