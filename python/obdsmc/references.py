"""Every builder of desired states ``x_d``, and the check that a trajectory is one of the model.

The loop (3.3) drives ``s = G (x_d - xh)`` to zero. That makes the output follow ``C x_d`` only when ``x_d`` is a
trajectory of the design model, ``x_d(k+1) = A x_d(k) + B u_d(k)`` for some input ``u_d``: otherwise the part of
``x_d(k+1) - A x_d(k)`` outside the range of ``B`` is a tracking error no input can remove, and the sliding
variable may stay small while the output error does not. :func:`xd_lqr` (Sections 4.2.2 and 4.3.2) makes such
trajectories for steps; :func:`xd_from_reference` makes them for any output reference ``r(k)`` — ramps, sinusoids,
recorded signals; :func:`xd_lq` is the generator of :func:`xd_lqr` with any state weight (one that also damps a
flexible mode, say); :func:`delayed_xd` gives the desired states of the input-delay model of
:func:`obdsmc.with_input_delay`; :func:`reference_residual` measures how far a given ``x_d`` is from being one, and
:func:`obdsmc.simulate` and :func:`obdsmc.sweep` warn (:class:`ReferenceWarning`) when it is beyond round-off.

Shapes, for a model of order ``n`` with ``m >= 1`` inputs and ``p >= 1`` outputs: ``x_d`` is ``(N + 1, n)``;
``B`` is ``(n, m)`` and ``C`` is ``(p, n)`` (1-D for one input or output); an output reference ``r`` is
``(N + 1, p)`` (1-D ``(N + 1,)`` for ``p = 1``); the levels of a step are ``(p,)`` (a number for ``p = 1``).

An output level can be reached only where an equilibrium holds it, ``x* = A x* + B u*`` with ``C x* = r``, that is
where ``[[A - I, B], [C, 0]] [x*; u*] = [0; r]`` has a solution: for every ``r`` when that matrix has full row rank
``n + p`` (which needs ``p <= m``), otherwise only for the ``r`` on which the output parts ``w_y`` of its left null
vectors ``[w_x; w_y]`` vanish, ``w_y' r = 0``. The generators refuse other levels with a ``ParameterError`` that
names the outputs involved and the constraint an equilibrium imposes on them (``p > m``, a transmission zero at
``z = 1``, an uncontrollable mode at 1).
"""

from __future__ import annotations

import warnings
from typing import Any, Callable, Literal, cast

import numpy as np
import numpy.typing as npt

from obdsmc import _validate as v
from obdsmc._core import ParameterError, ShapeError, WeightError
from obdsmc._typing import F64
from obdsmc.lti import dlqr
from obdsmc.system import Model, ModelLike, require_model

__all__ = ["REFERENCE_TOL", "ObdsmcWarning", "ReferenceWarning", "delayed_xd", "reference_residual",
           "settling_weight", "xd_from_reference", "xd_lq", "xd_lqr"]

#: Relative tolerance of the reference check: ``x_d`` is a trajectory of the model when, at every step,
#: ``||P (x_d(k+1) - A x_d(k))|| <= REFERENCE_TOL (||x_d(k+1)|| + ||A||_F ||x_d(k)||)``, ``P`` the orthogonal
#: projection onto the complement of the range of ``B``. Round-off in computing a trajectory is about
#: ``n eps`` of that scale (1e-15); a trajectory written with 12 significant digits is within 1e-12.
REFERENCE_TOL = 1e-9


class ObdsmcWarning(UserWarning):
    """Base class of obdsmc's warnings."""


class ReferenceWarning(ObdsmcWarning):
    """The desired states ``x_d`` (``(N + 1, n)``) are not a trajectory of the design model: some
    ``x_d(k+1) - A x_d(k)`` leaves the range of ``B`` (``(n, m)``) by more than :data:`REFERENCE_TOL` of its scale
    (see :func:`reference_residual`). Desired states that are trajectories, for any ``m, p >= 1``: from
    :func:`xd_from_reference` (an output reference of shape ``(N + 1, p)``, 1-D for ``p = 1``) or
    :func:`obdsmc.xd_lqr` (a step to ``p`` output levels)."""


def reference_residual(model: ModelLike, xd: npt.ArrayLike) -> F64:
    """How far each step of ``x_d`` is from the design model's dynamics: the relative residual

    ``rho_k = ||P (x_d(k+1) - A x_d(k))|| / (||x_d(k+1)|| + ||A||_F ||x_d(k)||)``  (0 where the scale is 0),

    ``P`` the orthogonal projection onto the complement of the range of ``B`` (``(n, m)``; ``I - B B' / (B' B)``
    for one input): ``rho_k = 0`` exactly when some input ``u_d(k)`` (``m`` values) takes ``x_d(k)`` to
    ``x_d(k+1)``.

    Parameters
    ----------
    model : Model
        The design model (a python-control or scipy.signal system is converted).
    xd : array_like, shape (N + 1, n)
        Desired states.

    Returns
    -------
    ndarray, shape (N,)
        ``rho_k`` for ``k = 0 .. N-1``; the loop's check warns when one exceeds :data:`REFERENCE_TOL`.

    Raises
    ------
    ShapeError
        ``xd`` not of shape ``(N + 1, n)`` with ``N >= 1``.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.flexible_beam()
    >>> bool(obdsmc.reference_residual(m, obdsmc.xd_lqr(m, 100)).max() < 1e-14)
    True
    >>> bool(obdsmc.reference_residual(m, np.ones((101, 4))).max() > 1e-3)   # a constant state is not one
    True
    """
    m = require_model(model)
    x = v.matrix(xd, "xd")
    if x.shape[1] != m.n or x.shape[0] < 2:
        raise ShapeError(f"xd: must have shape (N + 1, {m.n}) with N >= 1, got {x.shape}")
    return _residual(m, x)


def _residual(m: Model, x: np.ndarray) -> F64:
    step = x[1:] - x[:-1] @ m.A.T
    b = m.B
    if b.ndim == 2:  # m > 1 inputs: the part of each step outside the range of B (orthogonal projection)
        q, _ = np.linalg.qr(b)
        off = step - (step @ q) @ q.T
    else:
        off = step - np.outer(step @ b, b / (b @ b))
    err = np.sqrt(np.einsum("ij,ij->i", off, off))
    norms = np.sqrt(np.einsum("ij,ij->i", x, x))
    scale = norms[1:] + np.linalg.norm(m.A) * norms[:-1]
    return cast(F64, np.divide(err, scale, out=np.zeros_like(err), where=scale > 0))


#: The last reference checked: ``(A, B, xd)`` as bytes and the warning's message ("" when it passed), so that a
#: loop of simulate calls on one reference checks it once (about 3 us instead of 20 for 250 samples).
_last_check: list[Any] = [None, ""]


def check_reference(model: Model, xd: np.ndarray, *, stacklevel: int = 3) -> None:
    """Warn (:class:`ReferenceWarning`) when ``xd`` (validated, ``(N + 1, n)``) leaves the model's dynamics by
    more than :data:`REFERENCE_TOL`; used by :func:`obdsmc.simulate` and :func:`obdsmc.sweep`."""
    key = (model.A.tobytes(), model.B.tobytes(), xd.shape, xd.tobytes())
    if key != _last_check[0]:
        _last_check[:] = [key, _message(model, xd)]
    if _last_check[1]:
        warnings.warn(_last_check[1], ReferenceWarning, stacklevel=stacklevel)


def _message(model: Model, xd: np.ndarray) -> str:
    if not np.all(np.isfinite(xd)):
        return ""  # the core refuses it, naming the entry
    rho = _residual(model, xd)
    bad = np.flatnonzero(rho > REFERENCE_TOL)
    if not bad.size:
        return ""
    k = int(bad[0])
    rows = "(N + 1,)" if model.p == 1 else f"(N + 1, {model.p})"
    return (f"xd: is not a trajectory of the design model: x_d({k + 1}) - A x_d({k}) leaves the range of B by "
            f"{rho[k]:.3g} of its scale (tolerance {REFERENCE_TOL:g}; {bad.size} of {rho.size} steps); the output "
            f"cannot follow C x_d there. Build x_d with obdsmc.xd_from_reference(model, r) for an output reference r "
            f"of shape {rows}, or obdsmc.xd_lqr(model, N, r=levels) for a step to output levels of shape "
            f"({model.p},)")


def lq_gain(m: Model, rho: float, q: np.ndarray | None = None) -> F64:
    """The Xd-generator's state feedback of :func:`obdsmc.xd_lqr`, shape ``(m, n)``: ``Q = rho C'C + 1e-9 rho I``
    (plus ``q``, :func:`obdsmc.xd_lq`), ``R = I``."""
    C = m.C2
    Q = rho * (C.T @ C) + 1e-9 * rho * np.eye(m.n)
    if q is not None:
        Q = Q + q
    K, _, _ = dlqr(m.A, m.B2, Q, np.eye(m.m))
    return K


class LQGenerator:
    """The design model under the state feedback ``u = -K x + N r``: ``A_cl = A - B K`` and the DC gain
    ``D = C (I - A_cl)^-1 B`` (``p x m``) whose right inverse ``N`` makes the steady-state output ``r``."""

    def __init__(self, m: Model, K: F64) -> None:
        self.B = m.B2
        self.Acl = m.A - self.B @ K
        self.dc = m.C2 @ np.linalg.solve(np.eye(m.n) - self.Acl, self.B)
        # The least-squares right inverse: exact for every r that an equilibrium holds (check_levels).
        self._N = None if self.dc.shape == (1, 1) else np.linalg.pinv(self.dc)

    def feed(self, r: np.ndarray) -> F64:
        """``B N r`` for output levels ``r`` of shape ``(p,)``."""
        v = r / self.dc[0, 0] if self._N is None else self._N @ r
        return cast(F64, self.B @ v)

    def run(self, steps: int, r: np.ndarray, x: np.ndarray | None = None) -> F64:
        """``x(k+1) = A_cl x(k) + B N r`` from ``x(0) = 0`` (or the first row of ``x``), ``steps + 1`` rows."""
        out = np.zeros((steps + 1, self.Acl.shape[0])) if x is None else x
        bv = self.feed(r)
        for k in range(steps):
            out[k + 1] = self.Acl @ out[k] + bv
        return cast(F64, out)


#: The longest horizon, in samples, of the settling-time search of :func:`settling_weight` and
#: :func:`obdsmc.xd_lqr` (60 bisection steps, each a simulation of the Xd-generator in Python: about 2 s at the
#: limit).
MAX_SETTLING_HORIZON = 20_000


def lq_step(m: Model, steps: int, rho: float, reference: np.ndarray) -> F64:
    """The Xd-generator of Section 4.2.2 (the model under LQR with output weight ``rho``) for a step to the output
    levels ``reference`` (shape ``(p,)``, checked by ``check_levels``): ``steps + 1`` rows, from zero.
    :func:`obdsmc.xd_lqr` is this with the weight of :func:`settling_weight`."""
    return LQGenerator(m, lq_gain(m, rho)).run(steps, reference)


def step_settling_time(y: np.ndarray, Ts: float, final: np.ndarray, band: float = 0.02) -> float:
    """2 % settling time of a step response ``y`` (``(N,)`` or ``(N, p)``) towards ``final`` (``(p,)``): the time
    after which every output stays within ``band * max|final|`` of its final value."""
    err = np.abs(y.reshape(y.shape[0], -1) - final).max(axis=1)
    outside = np.flatnonzero(err > band * np.abs(final).max())
    return 0.0 if outside.size == 0 else (outside[-1] + 1) * Ts


def step_direction(r: np.ndarray) -> np.ndarray:
    """The step whose settling is timed: ``r / max|r|`` (``ones(p)`` for ``r = 0``)."""
    top = np.abs(r).max()
    return np.ones_like(r) if top == 0 else r / top


def check_levels(model: Model, r: np.ndarray, name: str = "r") -> bool:
    """Refuse output levels the plant cannot hold: each row of ``r`` (``(p,)`` or ``(N + 1, p)``) must be the
    output ``C x*`` of an equilibrium ``x* = A x* + B u*``.

    The equilibria are the null space of ``M = [[A - I, B], [C, 0]]`` acting on ``[x*; u*]`` with right-hand side
    ``[0; r]``; a solution exists exactly when ``w_y' r = 0`` for every left null vector ``[w_x; w_y]`` of ``M``.
    When ``M`` has full row rank ``n + p`` (which needs ``p <= m``) every level is held; otherwise the output
    parts ``w_y`` are the constraints, and a row of ``r`` violating one by more than ``1e-9`` of ``max ||r(k)||``
    is refused (a ``ParameterError`` naming the outputs involved and the constraint). Returns whether every
    level can be held (``M`` of full row rank).
    """
    n, p, mi = model.n, model.p, model.m
    M = np.block([[model.A - np.eye(n), model.B2], [model.C2, np.zeros((p, mi))]])
    U, sv, _ = np.linalg.svd(M)
    rank = int(np.sum(sv > max(M.shape) * np.finfo(float).eps * sv[0])) if sv[0] > 0 else 0
    if rank == n + p:
        return True
    Uy, sy, _ = np.linalg.svd(U[n:, rank:], full_matrices=False)
    basis = Uy[:, sy > 1e-8]  # (p, c): orthonormal constraint directions on the output levels
    if basis.shape[1] == 0:
        return True
    rows = r.reshape(-1, p)
    scale = float(np.sqrt(np.einsum("ij,ij->i", rows, rows)).max())
    viol = np.sqrt(np.einsum("ij,ij->i", rows @ basis, rows @ basis))
    bad = np.flatnonzero(viol > 1e-9 * scale)
    if not bad.size:
        return False
    c = basis[:, int(np.argmax(np.abs(rows[bad[0]] @ basis)))]
    c = c / c[np.argmax(np.abs(c))]
    involved = np.flatnonzero(np.abs(c) > 1e-8)
    law = " + ".join(("" if c[i] == 1 else "-" if c[i] == -1 else f"{c[i]:.3g} ") + f"y{i}"
                     for i in involved).replace("+ -", "- ")
    why = (f"p = {p} outputs but only m = {mi} input{'s' if mi > 1 else ''}: at most {mi} output "
           f"level{'s' if mi > 1 else ''} can be set independently"
           if p > mi else f"[[A - I, B], [C, 0]] has rank {rank} < n + p = {n + p}: the inputs cannot set these "
           "outputs independently at steady state (a transmission zero at z = 1 or an uncontrollable mode at 1)")
    where = "" if r.ndim == 1 else f" at sample {int(bad[0])} ({bad.size} of {rows.shape[0]} samples)"
    plural = "s" if involved.size > 1 else ""
    raise ParameterError(
        f"{name}: the plant cannot hold output{plural} {', '.join(str(i) for i in involved)} (zero-based) at these "
        f"levels{where}: every equilibrium x* = A x* + B u* has {law} = 0, where r has "
        f"{law} = {float(rows[bad[0]] @ c):.3g}; {why}")


def settling_weight(model: ModelLike, settling_time: float, steps: int, *, r: npt.ArrayLike | None = None) -> float:
    """The output weight ``rho`` of the Xd-generator whose step to the output levels ``r`` settles to 2 % in
    ``settling_time``: the bisection on ``log10 rho`` that :func:`obdsmc.xd_lqr` makes for ``steps`` samples, over
    the horizon ``max(min(steps, MAX_SETTLING_HORIZON), 4 settling_time / Ts + 10)`` (four settling times, to see
    the final value; the run's own length up to the limit).

    With ``p`` outputs the step settles when every output stays within 2 % of ``max_i |r_i|`` of its level
    ``r_i`` (for ``p = 1``, the usual band ``|y - r| <= 0.02 |r|``). Only the direction of ``r`` matters: the
    search runs the step to ``r / max_i |r_i|`` (to ``ones(p)`` when ``r = 0``).

    Parameters
    ----------
    model : Model
        The design model.
    settling_time : float
        Seconds, positive.
    steps : int
        The number of samples of the trajectory it is for.
    r : float or array_like, shape (p,), optional
        The output levels of the step (default ``ones(p)``, the unit step); a number for ``p = 1``.

    Returns
    -------
    float

    Raises
    ------
    ParameterError
        A settling time no weight in ``[1e-8, 1e14]`` reaches, or one whose four settling times exceed
        :data:`MAX_SETTLING_HORIZON` samples; levels ``r`` the plant cannot hold (see :func:`obdsmc.xd_lqr`).
    ShapeError, NonFiniteError
        ``r`` not of shape ``(p,)``, or not finite.

    Examples
    --------
    >>> import obdsmc
    >>> rho = obdsmc.settling_weight(obdsmc.models.flexible_beam(), 1.0, 250)
    >>> round(rho)
    900
    """
    m = require_model(model)
    levels = step_levels(m, r)
    return _settling_weight(m, settling_time, steps, step_direction(levels))


def step_levels(m: Model, r: Any, name: str = "r") -> np.ndarray:
    """Output levels of a step, shape ``(p,)``: ``ones(p)`` for ``None``, a number for ``p = 1``, finite, held by
    an equilibrium (``check_levels``)."""
    if r is None:
        try:
            check_levels(m, np.ones(m.p), name)
        except ParameterError as exc:
            raise ParameterError(f"{exc} ({name} defaults to ones({m.p}); give levels the plant can hold)") from None
        return np.ones(m.p)
    if np.ndim(r) == 0 and m.p == 1:  # one output: a number, checked as every scalar argument is
        lv = np.array([v.scalar(r, name)])
    else:
        lv = v.array(r, name)
    if lv.shape != (m.p,):
        one = " (or a number)" if m.p == 1 else ""
        raise ShapeError(f"{name}: must be the {m.p} output level{'s' if m.p > 1 else ''} of the step, shape "
                         f"({m.p},){one}, got shape {np.shape(r)}")
    v.finite(lv, name)
    check_levels(m, lv, name)
    return np.ascontiguousarray(lv)


def _settling_weight(m: Model, settling_time: float, steps: int, direction: np.ndarray) -> float:
    ts = v.scalar(settling_time, "settling_time")
    if ts <= 0:
        raise ParameterError(f"settling_time: must be positive, got {ts}")
    needed = int(np.ceil(4 * ts / m.Ts)) + 10
    if needed > MAX_SETTLING_HORIZON:
        raise ParameterError(f"settling_time: {ts} s is {ts / m.Ts:.0f} samples; the search for its "
                             f"weight simulates four settling times, at most {MAX_SETTLING_HORIZON} samples (a "
                             f"settling time up to {(MAX_SETTLING_HORIZON - 10) * m.Ts / 4:g} s here); give rho= "
                             "to set the weight directly")
    horizon = max(min(int(steps), MAX_SETTLING_HORIZON), needed)

    def settle(log_rho: float) -> float:
        return step_settling_time(lq_step(m, horizon, 10.0**log_rho, direction) @ m.C.T, m.Ts, direction)

    lo, hi = -8.0, 14.0
    t_lo, t_hi = settle(lo), settle(hi)
    if not (t_hi <= ts <= t_lo):
        raise ParameterError(f"settling_time: {ts} s is not reached by any output weight rho in [1e-8, 1e14] on "
                             f"this model (settling times from {t_hi:.3g} s to {t_lo:.3g} s over a "
                             f"{horizon * m.Ts:.3g} s horizon)")
    return cast(float, 10.0**bisect_settling(settle, ts, lo, hi))


def bisect_settling(settle: Callable[[float], float], ts: float, lo: float, hi: float) -> float:
    """The ``log10`` of the output weight at which ``settle`` reaches ``ts``, by bisection.

    Shared by :func:`settling_weight`'s search and :mod:`obdsmc.delay`'s; the callers check first that
    ``settle(hi) <= ts <= settle(lo)``.

    Parameters
    ----------
    settle : callable
        Settling time as a function of ``log10`` of the weight, falling in it.
    ts : float
        The settling time sought.
    lo, hi : float
        The bracket.

    Returns
    -------
    float
        The upper end of the final bracket (width ``1e-6``, at most 60 halvings): its settling time is at most
        ``ts``.
    """
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if settle(mid) > ts:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-6:
            break
    return hi


def xd_from_reference(model: ModelLike, r: npt.ArrayLike, *, method: Literal["preview", "causal"] = "preview",
                      settling_time: float = 1.0, rho: float | None = None, x0: npt.ArrayLike | None = None) -> F64:
    """Desired states for an output reference ``r(k)``: a trajectory of the design model whose output follows ``r``.

    The result is the design model driven by an input ``u_d``, ``x_d(k+1) = A x_d(k) + B u_d(k)`` from
    ``x_d(0) = x0``, so it passes the loop's reference check exactly (to round-off); its output ``C x_d(k)``
    follows ``r(k)`` with an error set by the method and the weight:

    - ``"preview"`` (default): the finite-horizon LQ tracker with the whole reference known in advance
      (noncausal, as a desired trajectory may be): ``u_d`` minimises
      ``sum_k rho (C x_d(k) - r(k))**2 + sum_k (u_d(k) - u*(k))**2`` over ``k = 0 .. N``, where ``u*(k)`` is the
      input that holds the level ``r(k)`` (the least-norm equilibrium ``x* = A x* + B u*``, ``C x* = r(k)``; zero
      for a plant that holds its output without input, as the beam), so that a held level is reached whatever
      the weight; solved by the backward Riccati recursion ``P_k = rho C'C + A' P_(k+1) (A - B K_k)`` with the
      feed-forward ``v_k = (A - B K_k)' (v_(k+1) - P_(k+1) B u*(k)) + rho C' r(k)``,
      ``u_d(k) = u*(k) - K_k x_d(k) + (1 + B' P_(k+1) B)^-1 B' (v_(k+1) - P_(k+1) B u*(k))``. It anticipates the
      reference and does not invert zeros (a non-minimum-phase model is tracked with a bounded error, not an unbounded
      input). Its error falls as ``rho`` grows: on the beam of Section 4.1 with the default weight (``rho`` = 900
      for 250-500 samples), away from the first and last second, a unit 0.5 Hz sinusoid is followed to 0.07 and
      a unit-slope ramp to 0.0033; with ``100 rho``, to 0.0044 and 0.0012 (the beam's lightly damped zeros keep a
      floor of about 0.003); on the reduced model of Section 4.3, ``100 rho`` gives 0.0009 and 5e-5.
    - ``"causal"``: the Xd-generator of :func:`xd_lqr` fed with ``r(k)``: ``u_d(k) = -K x_d(k) + N r(k)``, the
      stationary LQ gain and ``N`` the least-squares right inverse of the DC gain (``p x m``; ``1 / D`` for one
      input and one output). For a step it is :func:`xd_lqr` exactly; for other references the output lags
      ``r`` by the closed loop's dynamics (a ramp by a constant offset, a sinusoid by the closed loop's gain and phase at its frequency: on the beam, with the default weight, 0.25 for the unit ramp and
      0.79 for the 0.5 Hz sinusoid).

    Both use the weight ``rho`` on the outputs (``Q = rho C'C``, ``R = I_m``); by default the one :func:`xd_lqr`
    finds for ``settling_time`` (the step response to ``ones(p)`` of the causal generator settles to 2 % in that
    time; when not every output level can be held, the step to the largest row of ``r``), so the two generators
    have the bandwidth of the thesis's. A larger ``rho`` tracks more closely with a livelier ``u_d``.

    With ``m`` inputs the preview recursion reads ``S_k = I_m + B' P_(k+1) B``, ``K_k = S_k^-1 B' P_(k+1) A``,
    ``u_d(k) = u*(k) - K_k x_d(k) + S_k^-1 B' (v_(k+1) - P_(k+1) B u*(k))``; with ``p`` outputs the cost is
    ``sum_k rho ||C x_d(k) - r(k)||^2 + ||u_d(k) - u*(k)||^2``.

    Parameters
    ----------
    model : Model
        The design model (a python-control or scipy.signal system is converted).
    r : array_like, shape (N + 1, p) or (N + 1,)
        The output reference at samples ``k = 0 .. N`` (one row per row of the result, one column per output;
        1-D for ``p = 1``). Every row must be a level the plant can hold (see the module docstring).
    method : {"preview", "causal"}, optional
        The generator (see above).
    settling_time : float, optional
        Sets the default weight (default 1.0 s); ignored when ``rho`` is given.
    rho : float, optional
        The output weight, positive.
    x0 : array_like, shape (n,), optional
        ``x_d(0)`` (default zero; the loop starts with ``x = xh = 0``).

    Returns
    -------
    ndarray, shape (N + 1, n)

    Raises
    ------
    ParameterError
        A bad method, a non-positive ``rho`` or ``settling_time``, or a settling time no weight reaches; a
        reference no equilibrium holds (``p > m``, or ``[[A - I, B], [C, 0]]`` short of rank ``n + p``, and a row
        of ``r`` off the levels it can hold), the message naming the outputs and the constraint.
    ShapeError, NonFiniteError
        ``r`` not of shape ``(N + 1, p)`` (or 1-D for ``p = 1``) with ``N + 1 >= 2``, non-finite entries, ``x0``
        of the wrong length.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.flexible_beam()
    >>> t = np.arange(501) * m.Ts
    >>> xd = obdsmc.xd_from_reference(m, np.sin(2 * np.pi * 0.5 * t))
    >>> e = xd @ m.C - np.sin(2 * np.pi * 0.5 * t)
    >>> xd.shape, bool(np.max(np.abs(e[50:-50])) < 0.08), bool(obdsmc.reference_residual(m, xd).max() < 1e-14)
    ((501, 4), True, True)
    >>> step = obdsmc.xd_from_reference(m, np.ones(251), method="causal")
    >>> bool(np.array_equal(step, obdsmc.xd_lqr(m, 250)))
    True

    Two outputs, a sinusoid in the first and the second held at 0.5:

    >>> m2 = obdsmc.Model([[0.9, 0.1, 0.0], [0.0, 0.8, 0.1], [0.0, 0.0, 0.7]], [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]],
    ...                   [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], 0.01)
    >>> t = np.arange(301) * m2.Ts
    >>> r = np.column_stack([np.sin(2 * np.pi * t), np.full(301, 0.5)])
    >>> xd = obdsmc.xd_from_reference(m2, r, rho=1e4)
    >>> e = np.abs(xd @ m2.C.T - r)[20:-20].max()
    >>> xd.shape, bool(e < 0.05), bool(obdsmc.reference_residual(m2, xd).max() < 1e-14)
    ((301, 3), True, True)
    """
    m = require_model(model)
    ref = v.array(r, "r")
    if m.p == 1:
        wrong = "a 1-D reference of N + 1 >= 2 values (or of shape (N + 1, 1))"
    else:
        wrong = f"the reference of the model's {m.p} outputs, shape (N + 1, {m.p}) with N + 1 >= 2 (one column per output)"
    if ref.ndim == 1 and m.p == 1:
        rows = ref.reshape(-1, 1)
    elif ref.ndim == 2 and ref.shape[1] == m.p:
        rows = ref
    else:
        rows = np.zeros((0, m.p))
    if rows.shape[0] < 2:
        raise ShapeError(f"r: must be {wrong}, got shape {ref.shape}")
    v.finite(ref, "r")  # rows is ref (a 1-D ref as a column): its entries, named as given
    if method not in ("preview", "causal"):
        raise ParameterError(f"method: must be 'preview' or 'causal', got {method!r}")
    every = check_levels(m, rows, "r")
    if rho is None:
        # The step timed: ones(p) (xd_lqr's default), or the largest level of r when not every level is held.
        big = rows[int(np.argmax(np.einsum("ij,ij->i", rows, rows)))]
        weight = _settling_weight(m, settling_time, rows.shape[0] - 1, np.ones(m.p) if every else step_direction(big))
    else:
        weight = v.scalar(rho, "rho")
        if weight <= 0:
            raise ParameterError(f"rho: must be positive, got {weight}")
    x = np.zeros((rows.shape[0], m.n))
    if x0 is not None:
        x[0] = v.vector(x0, "x0", m.n)
    if method == "causal":
        gen = LQGenerator(m, lq_gain(m, weight))
        for k in range(rows.shape[0] - 1):
            x[k + 1] = gen.Acl @ x[k] + gen.feed(rows[k])
        return x
    return _preview(m, weight, rows, x)


def equilibrium_inputs(model: Model, r: np.ndarray) -> np.ndarray:
    """The inputs ``u*`` that hold each row of ``r`` (``(N + 1, p)``): the least-norm solutions ``[x*; u*]`` of
    ``[[A - I, B], [C, 0]] [x*; u*] = [0; r(k)]``, shape ``(N + 1, m)``. Zero where the plant holds its outputs
    without input (an integrator, as the beam's rigid-body mode); the rows are levels :func:`check_levels`
    accepted."""
    n, p, mi = model.n, model.p, model.m
    M = np.block([[model.A - np.eye(n), model.B2], [model.C2, np.zeros((p, mi))]])
    rhs = np.vstack([np.zeros((n, r.shape[0])), r.T])
    return cast(np.ndarray, np.linalg.lstsq(M, rhs, rcond=None)[0][n:].T)


def _preview(m: Model, weight: float, ref: np.ndarray, x: np.ndarray) -> F64:
    """The finite-horizon LQ tracker of :func:`xd_from_reference`: the backward recursion for the gains, then the
    model run forward from ``x[0]``; ``ref`` is ``(N + 1, p)``. The input is penalised as its departure
    ``w = u - u*(k)`` from the input that holds ``r(k)``: the model reads ``x(k+1) = A x + B w + B u*(k)``, an
    affine term the feed-forward recursion carries (``v_k = (A - B K_k)' (v_(k+1) - P_(k+1) B u*(k)) + rho C' r(k)``)."""
    A, B, C = m.A, m.B2, m.C2
    N = ref.shape[0] - 1
    ubar = equilibrium_inputs(m, ref)
    Q = weight * (C.T @ C)
    WC = weight * C.T  # rho C', (n, p)
    P = Q.copy()
    vv = WC @ ref[N]
    gains = np.empty((N, m.m, m.n))
    feed = np.empty((N, m.m))
    for k in range(N - 1, -1, -1):
        PB = P @ B
        S = np.eye(m.m) + B.T @ PB
        shifted = vv - PB @ ubar[k]
        if m.m == 1:
            gains[k] = (PB.T @ A) / S[0, 0]
            feed[k] = (B.T @ shifted) / S[0, 0]
        else:
            sol = np.linalg.solve(S, np.column_stack([PB.T @ A, B.T @ shifted]))
            gains[k], feed[k] = sol[:, :m.n], sol[:, m.n]
        Acl = A - B @ gains[k]
        P = Q + A.T @ P @ Acl
        P = 0.5 * (P + P.T)
        vv = Acl.T @ shifted + WC @ ref[k]
    for k in range(N):
        x[k + 1] = A @ x[k] + B @ (ubar[k] + feed[k] - gains[k] @ x[k])
    return cast(F64, x)


def xd_lqr(model: ModelLike, steps: int, settling_time: float = 1.0, *, r: npt.ArrayLike | None = None,
           rho: float | None = None) -> F64:
    """Desired states from the Xd-generator of Sections 4.2.2 and 4.3.2: a step to the output levels ``r``.

    The design model under discrete LQ state feedback ``u = -K x + N r`` driven by a step ``r`` (``p`` levels,
    one per output): the thesis says only that the desired output settles "in about 1 s". The weight is
    ``Q = rho C'C`` (plus ``1e-9 rho I`` so that every state is weighted), ``R = I_m``; ``N`` (``m x p``) is the
    least-squares right inverse of the DC gain ``D = C (I - A + B K)^-1 B`` (``p x m``; ``1 / D`` for one input
    and one output), so the steady-state output is ``r``: the trajectory runs from zero to the equilibrium
    ``x* = A x* + B u*``, ``C x* = r``. It is a trajectory of the model: ``x_d(k+1) - A x_d(k) = B u_d(k)``. By
    default ``rho`` is found (bisection on ``log rho``) so that the 2 % settling time of the desired output is
    ``settling_time``: every output within ``0.02 max_i |r_i|`` of its level from then on (see
    :func:`obdsmc.settling_weight`).

    Parameters
    ----------
    model : Model
        The design model, ``m >= 1`` inputs and ``p >= 1`` outputs.
    steps : int
        Number of samples ``N``; the result has ``N + 1`` rows (``xd(N)`` is needed for ``Delta xd(N-1)``).
    settling_time : float, optional
        Requested 2 % settling time in seconds (default 1.0); ignored when ``rho`` is given.
    r : float or array_like, shape (p,), optional
        The output levels of the step (default ``ones(p)``: for one output the thesis's unit step); a number for
        ``p = 1``. A step in one output with the others held at zero is, for ``p = 2``, ``r=[1, 0]``.
    rho : float, optional
        The LQ output weight, to bypass the search.

    Returns
    -------
    ndarray, shape (steps + 1, n)

    Raises
    ------
    ParameterError
        ``steps < 1``, a non-positive ``settling_time`` or ``rho``, or a settling time no weight reaches; levels
        the plant cannot hold: no equilibrium has ``C x* = r`` (``p > m``, or
        ``[[A - I, B], [C, 0]]`` short of rank ``n + p``), the message naming the outputs and the constraint.
    ShapeError, NonFiniteError
        ``r`` not of shape ``(p,)``, or not finite.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.flexible_beam()
    >>> xd = obdsmc.xd_lqr(m, 250)
    >>> y = xd @ m.C
    >>> settled = int(np.flatnonzero(np.abs(y - 1) > 0.02)[-1] + 1)   # first sample after which |y - 1| <= 2 %
    >>> xd.shape, settled * m.Ts
    ((251, 4), 1.0)

    Two inputs and two outputs, a step in the first output with the second held:

    >>> m2 = obdsmc.Model([[0.9, 0.1, 0.0], [0.0, 0.8, 0.1], [0.0, 0.0, 0.7]], [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]],
    ...                   [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], 0.01)
    >>> xd = obdsmc.xd_lqr(m2, 400, 0.2, r=[1.0, 0.0])
    >>> np.round(xd[-1] @ m2.C.T, 6).tolist(), bool(obdsmc.reference_residual(m2, xd).max() < 1e-14)
    ([1.0, 0.0], True)
    """
    model = require_model(model)
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ParameterError(f"steps: must be a positive integer, got {steps!r}")
    v.allocation(8 * (int(steps) + 1) * model.n, "steps", f"{int(steps) + 1:,} x {model.n} desired states")
    levels = step_levels(model, r, "r")
    if rho is not None:
        rho = v.scalar(rho, "rho")
        if rho <= 0:
            raise ParameterError(f"rho: must be positive, got {rho}")
        return lq_step(model, int(steps), rho, levels)
    weight = settling_weight(model, settling_time, int(steps), r=levels)
    return lq_step(model, int(steps), weight, levels)


def xd_lq(model: Any, steps: int, Q: npt.ArrayLike, *, settling_time: float = 1.0,
          r: npt.ArrayLike | None = None) -> F64:
    """Desired states from an LQ Xd-generator with the state weight ``rho C'C + Q``: :func:`obdsmc.xd_lqr`
    (whose weight is ``rho C'C + 1e-9 rho I``) with ``Q`` added, ``rho`` found again so that the desired output
    settles to 2 % in ``settling_time``.

    A ``Q`` on the states of a flexible mode damps it in the desired trajectory too (the output weight alone
    leaves the mode ringing: on the beam of Section 4.1, ``xd_lqr``'s modal states oscillate with an amplitude
    of about 20 for seconds; with ``Q = diag(0, 0, 1, 1)`` they decay within a fraction of a second). As in
    :func:`obdsmc.xd_lqr`, ``R = I_m``, the step goes to the output levels ``r`` (``p`` of them) through the
    least-squares right inverse of the closed loop's DC gain, and the step settles when every output stays within
    ``0.02 max_i |r_i|`` of its level.

    Parameters
    ----------
    model : Model
        Order ``n``, ``m >= 1`` inputs, ``p >= 1`` outputs.
    steps : int
        ``N``; the result has ``N + 1`` rows.
    Q : array_like, shape (n, n)
        Symmetric positive semidefinite.
    settling_time : float, optional
    r : float or array_like, shape (p,), optional
        The output levels of the step (default ``ones(p)``); a number for ``p = 1``.

    Returns
    -------
    ndarray, shape (steps + 1, n)

    Raises
    ------
    ParameterError
        A settling time no output weight in ``[1e-8, 1e14]`` reaches with this ``Q``; bad arguments; levels the
        plant cannot hold (as :func:`obdsmc.xd_lqr`).
    ShapeError
        ``Q`` of the wrong shape, ``r`` not of shape ``(p,)``.
    WeightError
        ``Q`` not symmetric, or not positive semidefinite (its most negative eigenvalue and eigenvector named).

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.flexible_beam()
    >>> xd = obdsmc.xd_lq(m, 500, np.diag([0.0, 0, 1, 1]))
    >>> y = xd @ m.C
    >>> round(float(y[-1]), 6), bool(np.abs(xd[250:, 2:]).max() < 0.01 * np.abs(obdsmc.xd_lqr(m, 500)[250:, 2:]).max())
    (1.0, True)
    """
    m = require_model(model)
    if not (v.whole(steps) and steps >= 1):
        raise ParameterError(f"steps: must be a positive integer, got {steps!r}")
    q = v.matrix(Q, "Q")
    if q.shape != (m.n, m.n):
        raise ShapeError(f"Q: must be ({m.n}, {m.n}), got shape {q.shape}")
    _semidefinite(q)
    ts = v.scalar(settling_time, "settling_time")
    if not ts > 0:
        raise ParameterError(f"settling_time: must be positive, got {ts}")
    levels = step_levels(m, r, "r")
    direction = step_direction(levels)
    horizon = max(int(steps), int(np.ceil(4 * ts / m.Ts)) + 10)

    def run(rho: float, n_steps: int, lv: np.ndarray) -> F64:
        return LQGenerator(m, lq_gain(m, rho, q)).run(n_steps, lv)

    def settle(log_rho: float) -> float:
        return float(step_settling_time(run(10.0**log_rho, horizon, direction) @ m.C.T, m.Ts, direction))

    lo, hi = -8.0, 14.0
    if not settle(hi) <= ts <= settle(lo):
        raise ParameterError(f"settling_time: {ts} s is not reached by any output weight in [1e-8, 1e14] with this Q "
                             f"(settling times from {settle(hi):.3g} s to {settle(lo):.3g} s)")
    return run(10.0**bisect_settling(settle, ts, lo, hi), int(steps), levels)


def _semidefinite(q: np.ndarray) -> None:
    """Refuse a state weight ``Q`` that is not symmetric positive semidefinite, naming the defect."""
    v.finite(q, "Q")
    scale = float(np.linalg.norm(q))
    asym = float(np.linalg.norm(q - q.T))
    if asym > 1e-10 * scale:
        i, j = (int(t) for t in np.unravel_index(np.argmax(np.abs(q - q.T)), q.shape))
        raise WeightError(f"Q: must be symmetric (a state weight), but Q[{i}, {j}] = {q[i, j]:.6g} and Q[{j}, {i}] = "
                          f"{q[j, i]:.6g} (||Q - Q'||_F / ||Q||_F = {asym / scale:.3g})")
    w, vecs = np.linalg.eigh(0.5 * (q + q.T))
    if w[0] < -1e-12 * max(scale, np.finfo(float).tiny):
        vec = np.array2string(vecs[:, 0], precision=3, suppress_small=True)
        raise WeightError(f"Q: must be positive semidefinite (it is added to the Xd-generator's weight "
                          f"rho C'C + 1e-9 rho I), but its smallest eigenvalue is {w[0]:.6g} (eigenvector {vec}): "
                          "an indefinite state weight gives no LQ regulator to find the settling time with")


def delayed_xd(model: Any, xd: npt.ArrayLike, delay: int) -> F64:
    """Desired states of :func:`with_input_delay` ``(model, delay)`` from desired states of ``model``.

    Row ``k`` is ``[xd(k - d); u_d(k - d); ...; u_d(k - 1)]`` (zero before ``k = 0``), with ``u_d`` the input
    (``m`` values) that drives ``model`` along ``xd``: ``xd(k+1) = A xd(k) + B u_d(k)``, ``u_d(k)`` the
    least-squares solution (``B' step / (B' B)`` for one input). So the augmented model's desired output is
    ``model``'s, ``d`` samples late, and the trajectory starts from zero as the loop does.

    Parameters
    ----------
    model : Model
        The undelayed model, order ``n``, ``m >= 1`` inputs.
    xd : array_like, shape (N + 1, n)
        A trajectory of ``model`` (as :func:`obdsmc.xd_lqr` makes).
    delay : int

    Returns
    -------
    ndarray, shape (N + 1, n + m d)

    Raises
    ------
    ShapeError
        ``xd`` not ``(N + 1, n)`` with ``N >= 1``.
    NonFiniteError
        A NaN or infinite entry of ``xd``.
    ParameterError
        A bad delay.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.flexible_beam()
    >>> xd = obdsmc.xd_lqr(m, 100)
    >>> xa = obdsmc.delayed_xd(m, xd, 3)
    >>> xa.shape, bool(np.array_equal(xa[3:, :4], xd[:-3]))
    ((101, 7), True)
    >>> bool(obdsmc.reference_residual(obdsmc.with_input_delay(m, 3), xa).max() < 1e-12)
    True
    """
    m = require_model(model)
    dl = v.augmented_delay(delay)
    x = v.matrix(xd, "xd")
    if x.shape[1] != m.n or x.shape[0] < 2:
        raise ShapeError(f"xd: must have N + 1 >= 2 rows of {m.n} (the model's order), got shape {x.shape}")
    v.finite(x, "xd")
    step = x[1:] - x[:-1] @ m.A.T
    # u_d(k), (N, m): the least-squares solution of B u_d(k) = step (exact for a trajectory of the model).
    if m.m == 1:
        ud = (step @ m.B / float(m.B @ m.B)).reshape(-1, 1)
    else:
        ud = np.linalg.lstsq(m.B2, step.T, rcond=None)[0].T
    steps, mi = x.shape[0] - 1, m.m
    out = np.zeros((steps + 1, m.n + mi * dl))
    if dl < steps + 1:
        out[dl:, :m.n] = x[:steps + 1 - dl]
    for i in range(dl):
        # columns n + i m .. n + (i + 1) m hold u_d(k - d + i) for k - d + i in 0 .. N - 1
        first = dl - i
        if first <= steps:
            out[first:, m.n + i * mi:m.n + (i + 1) * mi] = ud[:steps + 1 - first]
    return cast(F64, out)
