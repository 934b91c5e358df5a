"""Designs that compensate a known delay, and the observer as a design variable.

A plant-input delay of ``d`` samples (``input_delay`` or ``computation_delay`` of :func:`obdsmc.simulate`) is a
part of the plant the thesis's designs do not see. Put it into the design model instead: the delay line is ``d``
more states,

.. code-block:: text

    x_a(k) = [x(k); u(k-d); u(k-d+1); ...; u(k-1)]
    x_a(k+1) = A_a x_a(k) + B_a u(k),     y(k) = C_a x_a(k),

    A_a = [[A, B, 0, ..., 0],     B_a = [0; 0; ...; 0; I],     C_a = [C, 0, ..., 0],
           [0, 0, I, ..., 0],
           ...
           [0, 0, 0, ..., I],
           [0, 0, 0, ..., 0]]

(:func:`with_input_delay`). With ``m`` inputs each delayed input ``u(k-j)`` is a block of ``m`` states and ``I``
is ``I_m``: the augmented model has order ``n + m d``, ``B_a`` is ``(n + m d, m)``, ``C_a`` is ``(p, n + m d)``
(1-D for one input or output, as the model's own ``B`` and ``C``); desired states are ``(N + 1, n + m d)``. The augmented model *is* the delayed plant: a surface and an observer designed on it
(:func:`place_g`, :func:`lqsmc`, :func:`observer_gain` on ``(A_a, B_a, C_a)``; :func:`input_delay_design`) run
against the true plant of order ``n`` with ``input_delay = d`` (the loop allows a plant of another order; the
observer is then fed the computed input, which is the augmented model's input), and the loop analysis
(:func:`obdsmc.stability` with ``plant=`` the unaugmented model and ``input_delay=d``) is exact for it. The
desired states of the augmented model are those of the undelayed model ``d`` samples late, with the desired
inputs in the delay line (:func:`obdsmc.delayed_xd`): no causal loop can make the output follow the desired output
earlier than ``d`` samples after the input that moves it.

A late observer input (``observer_delay``) is compensated by the predicting observer, ``predictor=True`` of
:func:`obdsmc.simulate` and the loop analysis.

:func:`observer_sweep` runs :func:`obdsmc.sweep` once per observer (an outer axis of observers, each with its own
``A - HC``) and stacks the metrics. :func:`robust_with_observers` makes the observer a design variable of the robust search: the surface search of
:func:`obdsmc.robust_lqsmc` / :func:`obdsmc.robust_place_g` for each of several observers, the best kept.

The desired states for the augmented model, :func:`obdsmc.delayed_xd`, and the generator with any state weight,
:func:`obdsmc.xd_lq`, are in :mod:`obdsmc.references` with every other builder of ``x_d``.
"""

from __future__ import annotations

import dataclasses
import inspect
from dataclasses import dataclass
from typing import Any, Callable, cast

import numpy as np
import numpy.typing as npt

from obdsmc import _validate as v
from obdsmc import analysis as an
from obdsmc import design as d
from obdsmc import sweeps as sw
from obdsmc._core import ParameterError, PoleError, ShapeError
from obdsmc.control import Controller
from obdsmc.observers import observer_gain
from obdsmc.system import Model, require_model

__all__ = ["ObserverSweep", "input_delay_design", "observer_sweep", "robust_with_observers", "with_input_delay"]

def with_input_delay(model: Any, delay: int) -> Model:
    """The model with a plant-input delay of ``delay`` samples as ``delay`` more states (module docstring).

    Parameters
    ----------
    model : Model
        The undelayed model, order ``n``, ``m >= 1`` inputs, ``p >= 1`` outputs.
    delay : int
        Samples of delay ``0 <= d <= 2000`` (``0`` returns the model itself).

    Returns
    -------
    Model
        Order ``n + m d``, the same ``m`` inputs and ``p`` outputs: ``x_a = [x; u(k-d); ...; u(k-1)]`` (each
        ``u(k-j)`` a block of ``m`` states), the input is the computed ``u(k)``; ``B_a`` is ``(n + m d, m)``
        (1-D for ``m = 1``), ``C_a = [C, 0]`` is ``(p, n + m d)`` (1-D for ``p = 1``).

    Raises
    ------
    ParameterError
        A negative or non-integer delay, or one over 2000 samples.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.Model([[1.0, 0.1], [0.0, 1.0]], [0.0, 0.1], [1.0, 0.0], 0.1)
    >>> ma = obdsmc.with_input_delay(m, 2)
    >>> ma.n, ma.B.tolist(), ma.A[:2, 2].tolist()
    (4, [0.0, 0.0, 0.0, 1.0], [0.0, 0.1])
    >>> m2 = obdsmc.Model([[1.0, 0.1], [0.0, 1.0]], [[0.0, 1.0], [0.1, 0.0]], [1.0, 0.0], 0.1)
    >>> ma2 = obdsmc.with_input_delay(m2, 2)
    >>> ma2.n, ma2.m, ma2.B[-2:].tolist(), ma2.A[:2, 2:4].tolist()
    (6, 2, [[1.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [0.1, 0.0]])
    """
    m = require_model(model)
    dl = v.augmented_delay(delay)
    if dl == 0:
        return m
    n, mi = m.n, m.m
    na = n + mi * dl
    A = np.zeros((na, na))
    A[:n, :n] = m.A
    A[:n, n:n + mi] = m.B2
    for i in range(dl - 1):  # the shift register: block i takes block i + 1
        A[n + i * mi:n + (i + 1) * mi, n + (i + 1) * mi:n + (i + 2) * mi] = np.eye(mi)
    B = np.zeros((na, mi))
    B[na - mi:] = np.eye(mi)
    C = np.zeros((m.p, na))
    C[:, :n] = m.C2
    name = f"{m.name} with a {dl}-sample input delay" if m.name else f"{dl}-sample input delay"
    # One input or output: the 1-D B or C of the model's own convention.
    return Model(A, B if mi > 1 else B[:, 0], C if m.p > 1 else C[0], m.Ts, name=name)


def input_delay_design(model: Any, delay: int, *, observer_poles: npt.ArrayLike, K: float | npt.ArrayLike,
                       phi: float | npt.ArrayLike = 1.0,
                       Q: npt.ArrayLike | None = None, poles: npt.ArrayLike | None = None,
                       delay_weight: float = 1.0, delay_poles: float | npt.ArrayLike = 0.0) -> Controller:
    """A controller for ``model`` behind a known plant-input delay: surface and observer designed on
    :func:`with_input_delay` ``(model, delay)``.

    Give exactly one of ``Q`` (an :func:`lqsmc` weight for ``model``'s states, extended by ``delay_weight`` on
    each delay-line state: ``Q_a = blkdiag(Q, delay_weight I_(m d))``; ``lqsmc`` needs the last ``m`` states
    weighted, which the delay line's are) or ``poles`` (the ``n - m`` eigenvalues of the sliding motion for
    :func:`place_g` on ``model``, extended by ``m d`` eigenvalues at ``delay_poles``: ``n + m d - m`` on the
    augmented model). The observer has ``observer_poles`` (``n`` of them, for ``model``'s states) and ``m d`` more
    at ``delay_poles``.

    Parameters
    ----------
    model : Model
        Order ``n``, ``m >= 1`` inputs, ``p >= 1`` outputs.
    delay : int
    observer_poles : array_like, shape (n,)
    K, phi : float or array_like, shape (m,)
        The sliding law's gain and boundary layer (one number for every input, or one per input).
    Q : array_like, shape (n, n) or (n,), optional
        A weight matrix or its diagonal.
    poles : array_like, shape (n - m,), optional
    delay_weight : float, optional
        The weight of each delay-line state in ``Q_a`` (default 1).
    delay_poles : float or array_like, shape (m d,), optional
        Where the ``m d`` added surface and observer eigenvalues go (default 0, deadbeat): one number for all, or
        ``m d`` values. With ``m > 1`` inputs :func:`place_g` places an eigenvalue at most ``m`` times, and with
        ``p > 1`` outputs :func:`observer_gain` at most ``p`` times (a robust placement has no Jordan block), so
        one number for ``m d`` eigenvalues is refused there when it repeats too often: give ``m d`` values.

    Returns
    -------
    Controller
        On the augmented model (order ``n + m d``; ``G`` is ``(m, n + m d)``, ``H`` is ``(n + m d, p)``, 1-D for
        one input or output); simulate it with ``plant=model, input_delay=delay`` and :func:`obdsmc.delayed_xd`
        desired states. Not with ``computation_delay=delay``: that placement feeds the observer the applied
        ``u(k - d)``, while the augmented model's input is the computed ``u(k)`` (its observer then
        sees the delay twice, and the loop is a different one).

    Raises
    ------
    ParameterError
        Both or neither of ``Q`` and ``poles``; a bad delay (over 2000 samples included) or weight; more inputs
        than outputs (``m > p``: the delay line is then not observable); one number ``delay_poles`` repeated more
        often than the placement allows; the errors of the design functions.
    ShapeError
        ``Q`` of the wrong shape.
    PoleError
        ``poles`` or ``observer_poles`` of the wrong length (for ``model``, not for the augmented model).

    Examples
    --------
    The thesis's weights on the beam hold a 5-sample input delay once the design sees it:

    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.flexible_beam()
    >>> obs = [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j]
    >>> ctl = obdsmc.input_delay_design(m, 5, Q=[7000.0, 250, 1, 1], observer_poles=obs, K=0.25)
    >>> ctl.model.n, obdsmc.stability(ctl, plant=m, input_delay=5).stable
    (9, True)
    """
    m = require_model(model)
    dl = v.augmented_delay(delay)
    op = v.poles(observer_poles, "observer_poles")
    extra = m.m * dl  # the delay-line states
    if dl > 0 and m.m > m.p:
        raise ParameterError(
            f"model: with m = {m.m} inputs and p = {m.p} output{'s' if m.p > 1 else ''} the delay line of the augmented "
            f"model is not observable (some [x; u] != 0 has A x + B u = 0 and C x = 0, an input that no output "
            f"shows: an eigenvalue 0 of the augmented model no observer gain moves), so no observer of it places "
            f"its n + m d = {m.n + extra} eigenvalues")
    line = f"the m d = {extra}" if m.m > 1 else f"the d = {dl}"
    if op.shape != (m.n,):
        raise PoleError(f"observer_poles: must be the model's n = {m.n} observer eigenvalues ({line} "
                         f"delay-line ones go to delay_poles), got {op.shape[0]}")
    ma = with_input_delay(m, dl)
    w = v.scalar(delay_weight, "delay_weight")
    if not w > 0:
        raise ParameterError(f"delay_weight: must be positive, got {w}")
    if (Q is None) == (poles is None):
        raise ParameterError("Q, poles: give exactly one of them (an lqsmc weight or place_g eigenvalues)")
    one = np.ndim(delay_poles) == 0

    def repeats(what: str, k: int) -> None:
        """A robust placement (``k > 1`` inputs or outputs) places an eigenvalue at most ``k`` times."""
        if one and k > 1 and extra > k:
            raise ParameterError(
                f"delay_poles: one number for the m d = {extra} delay-line eigenvalues repeats it {extra} times, "
                f"but with {k} {'inputs' if what == 'place_g' else 'outputs'} {what} places an eigenvalue at most "
                f"{k} times (no Jordan block); give {extra} values, for instance distinct ones near {at[0].real:g}")

    if one:
        at = np.full(extra, v.scalar(delay_poles, "delay_poles"))
    else:
        at = v.poles(delay_poles, "delay_poles")
        if at.shape != (extra,):
            raise PoleError(f"delay_poles: must be one number or the m d = {extra} delay-line eigenvalues, got "
                            f"shape {at.shape}")
    if Q is not None:
        q = v.array(Q, "Q")
        q = np.diag(q) if q.ndim == 1 else q
        if q.shape != (m.n, m.n):
            raise ShapeError(f"Q: must be ({m.n}, {m.n}) or its diagonal ({m.n},), got shape {np.shape(Q)}")
        qa = np.zeros((ma.n, ma.n))
        qa[:m.n, :m.n] = q
        qa[m.n:, m.n:] = w * np.eye(extra)
        G = d.lqsmc(ma.A, ma.B, qa)
    else:
        p = v.poles(poles, "poles")
        if p.shape != (m.n - m.m,):
            raise PoleError(f"poles: must be the model's n - {m.m} = {m.n - m.m} eigenvalues of the sliding motion "
                             f"({line} delay-line ones go to delay_poles), got {p.shape[0]}")
        repeats("place_g", m.m)
        G = d.place_g(ma.A, ma.B, np.concatenate([p, at]))
    repeats("observer_gain", m.p)
    H = observer_gain(ma.A, ma.C, np.concatenate([op, at]))
    return Controller(ma, G, H, cast(float, K), cast(float, phi))  # or one per input: Controller reads both


def _pole_sets(x: Any) -> list[Any]:
    """The candidate observers: a non-empty sequence of eigenvalue sets."""
    if isinstance(x, (str, bytes)) or not hasattr(x, "__iter__"):
        raise ParameterError(f"observer_poles: must be a sequence of sets of observer eigenvalues, got "
                             f"{type(x).__name__}")
    sets = list(x)
    if not sets:
        raise ParameterError("observer_poles: give at least one set of observer eigenvalues")
    return sets


def robust_with_observers(model: Any, observer_poles: Any, *, family: str = "lqsmc",
                          search: dict[str, Any] | None = None) -> tuple[an.RobustDesign, int, list[an.RobustDesign]]:
    """The joint search over observers and surfaces: :func:`obdsmc.robust_lqsmc` (or ``robust_place_g``) with
    each observer of ``observer_poles`` (gains by :func:`observer_gain`), the smallest ``rho`` kept (ties: the
    first).

    Parameters
    ----------
    model : Model
    observer_poles : sequence of array_like, each shape (n,)
        The candidate observers' eigenvalues.
    family : {"lqsmc", "place_g"}, optional
    search : dict, optional
        The keywords of the surface search (delays, ``plant``, ``phi``, ``xd``, ranges, ``samples``,
        ``rounds``, ``seed``); every observer is searched with the same ones.

    Returns
    -------
    best : RobustDesign
    index : int
        Which observer it has.
    all : list of RobustDesign
        One per observer, in order.

    Raises
    ------
    ParameterError
        An unknown family, no observer, ``search`` holding ``model`` or ``H``; the errors of the searches and of
        :func:`observer_gain`.

    Examples
    --------
    >>> import obdsmc
    >>> m = obdsmc.models.flexible_beam()
    >>> sets = [[0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j], [0.9, 0.92, 0.94, 0.96]]
    >>> kw = dict(observer_delay=2, samples=200, rounds=2, seed=1)
    >>> best, i, every = obdsmc.robust_with_observers(m, sets, search=kw)
    >>> i, best.stable, best.rho <= min(r.rho for r in every)
    (1, True, True)
    """
    m = require_model(model)
    fns: dict[str, Callable[..., an.RobustDesign]] = {"lqsmc": an.robust_lqsmc, "place_g": an.robust_place_g}
    fn = fns.get(family) if isinstance(family, str) else None
    if fn is None:
        raise ParameterError(f"family: must be 'lqsmc' or 'place_g', got {family!r}")
    sets = _pole_sets(observer_poles)
    if search is not None and not isinstance(search, dict):
        raise ParameterError(f"search: must be a dict of keyword arguments, got {type(search).__name__}")
    clash = sorted({"model", "H"} & set(search or {}))
    if clash:
        raise ParameterError(f"search: {', '.join(clash)} cannot be given (each search has the model and the "
                             "gain of one observer of observer_poles)")
    results = [fn(m, observer_gain(m.A, m.C, p), **(search or {})) for p in sets]
    best = min(range(len(results)), key=lambda i: (results[i].rho, i))
    return results[best], best, results


@dataclass(frozen=True)
class ObserverSweep:
    """The result of :func:`observer_sweep`.

    Attributes
    ----------
    observer_poles : list of ndarray
        The observers, in order (the outer axis).
    gains : ndarray, shape (M, n) or (M, n, p)
        Their gains ``H`` (``(M, n, p)`` for a model of ``p > 1`` outputs).
    results : list of SweepResult
        One sweep per observer.
    metrics : dict of str to ndarray
        Each metric stacked, of shape ``(M,) + shape`` (``shape`` that of each sweep).
    diverged : ndarray of bool
        Of shape ``(M,) + shape``.
    dims : tuple of str
        ``("observer",)`` followed by the sweeps' dims.
    """

    observer_poles: list[np.ndarray]
    gains: np.ndarray
    results: list[sw.SweepResult]
    metrics: dict[str, np.ndarray]
    diverged: np.ndarray
    dims: tuple[str, ...]


def _sweep_options(options: dict[str, Any]) -> None:
    """Refuse the keys of ``options`` that :func:`observer_sweep` sets itself or :func:`obdsmc.sweep` does not take."""
    own = {"grid": "the grid is observer_sweep's own grid= argument",
           "controller": "the controller is observer_sweep's first argument",
           "xd": "the desired states are observer_sweep's xd argument"}
    for key in options:
        if key in own:
            raise ParameterError(f"options: {key!r} cannot be given here ({own[key]}; options holds the other "
                                 "keywords of obdsmc.sweep)")
    params = inspect.signature(sw.sweep).parameters
    unknown = sorted(str(k) for k in options if k not in params)
    if unknown:
        known = ", ".join(k for k in params if k not in own)
        raise ParameterError(f"options: {', '.join(map(repr, unknown))} {'is' if len(unknown) == 1 else 'are'} not "
                             f"a keyword of obdsmc.sweep (its keywords: {known})")


def observer_sweep(controller: Controller, xd: npt.ArrayLike, observer_poles: Any, *, grid: dict[str, Any],
                   options: dict[str, Any] | None = None) -> ObserverSweep:
    """:func:`obdsmc.sweep` with the observer as an outer grid axis: the same grid and options for each observer
    of ``observer_poles`` (the controller's gain replaced by :func:`observer_gain` at those eigenvalues).

    Parameters
    ----------
    controller : Controller
        The design (its ``H`` is replaced by each observer's).
    xd : array_like, shape (N + 1, n)
    observer_poles : sequence of array_like, each shape (n,)
        The eigenvalues of ``A - H C`` of each observer (``H`` of shape ``(n, p)``, 1-D for ``p = 1``).
    grid : dict
        The grid of :func:`obdsmc.sweep`.
    options : dict, optional
        Its other keywords (delays, ``predictor``, ``x0``, ``metrics``, ...): not ``grid`` (the argument above).

    Returns
    -------
    ObserverSweep

    Raises
    ------
    ParameterError
        No observer, ``options`` not a dict, ``options`` holding ``grid``, ``controller`` or ``xd`` (given as
        arguments) or a key that is not a keyword of :func:`obdsmc.sweep`; the errors of :func:`observer_gain`
        and :func:`obdsmc.sweep`.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.flexible_beam()
    >>> thesis = [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j]
    >>> ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.eye(4)), obdsmc.observer_gain(m.A, m.C, thesis), 0.25, 1.0)
    >>> res = obdsmc.observer_sweep(ctl, obdsmc.xd_lqr(m, 200), [thesis, [0.9, 0.92, 0.94, 0.96]],
    ...                             grid={"K": [0.1, 0.25]}, options={"x0": [0.05, 0, 0, 0], "metrics": ["ise"]})
    >>> res.dims, res.metrics["ise"].shape
    (('observer', 'K'), (2, 2))
    """
    if not isinstance(controller, Controller):
        raise ParameterError(f"controller: must be an obdsmc.Controller, got {type(controller).__name__}")
    if options is not None and not isinstance(options, dict):
        raise ParameterError(f"options: must be a dict of keyword arguments, got {type(options).__name__}")
    _sweep_options(options or {})
    sets = [v.poles(p, f"observer_poles[{i}]") for i, p in enumerate(_pole_sets(observer_poles))]
    m = controller.model
    gains = np.array([observer_gain(m.A, m.C, p) for p in sets])
    results = [sw.sweep(dataclasses.replace(controller, H=h), xd, grid=grid,
                        **(options or {})) for h in gains]
    metrics = {k: np.stack([r.metrics[k] for r in results]) for k in results[0].metrics}
    return ObserverSweep(sets, gains, results, metrics, np.stack([r.diverged for r in results]),
                         ("observer", *results[0].dims))
