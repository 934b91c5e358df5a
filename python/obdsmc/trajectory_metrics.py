"""The metrics of a run: the output error, the control and the sliding variable, summed or maximised.

:func:`metrics` gives a run's numbers exactly as :func:`obdsmc.sweep` computes them for the same point (the core
computes both, ``rust/sim/metrics.rs``); :func:`channel_metrics` gives them one output or one input at a time;
:func:`stepping_outputs` says which outputs' references step, the ones ``settling_time`` and ``overshoot``
measure; :func:`reaching_metrics` measures the reaching phase and the chattering of each input, for comparing
switching laws, and :func:`largest_disturbance` finds the largest matched disturbance that keeps a run's band
within a width (``rust/sim/reaching.rs``). Shapes, for ``m >= 1`` inputs and ``p >= 1`` outputs: a metric of :func:`metrics` is a float; of
:func:`channel_metrics` an array of ``p`` (:data:`OUTPUT_METRICS`) or ``m`` values.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import numpy.typing as npt

from obdsmc import _core, _scenario
from obdsmc._core import ParameterError, ShapeError
from obdsmc._typing import F64
from obdsmc.control import Trajectory, require_controller
from obdsmc.system import ModelLike, true_plant

if TYPE_CHECKING:
    from obdsmc._core import Scenario

__all__ = ["METRICS", "OUTPUT_METRICS", "REACHING_METRICS", "STEP_THRESHOLD", "SWEEP_METRICS", "LargestDisturbance",
           "channel_metrics", "largest_disturbance", "metrics", "reaching_metrics", "stepping_outputs"]


#: The metrics of a run's signals (see :func:`metrics` for the definitions), as the core names them.
METRICS = tuple(_core.METRICS)

#: The metrics of :func:`reaching_metrics`, in the core's order (a sweep computes them too, with their parameters).
REACHING_METRICS = tuple(_core.REACHING_METRICS)

#: Every metric a sweep can compute: :data:`METRICS`, then :data:`REACHING_METRICS`.
SWEEP_METRICS = METRICS + REACHING_METRICS


_FLAGS = ("diverged", "diverged_at")


def metric_names(names: Any, known: tuple[str, ...] = METRICS) -> list[str]:
    """The computed metrics among ``names`` (one name or a list or tuple), in their order; a name not in
    ``known``, or a repeated one, is refused, naming it (the flags ``diverged`` and ``diverged_at`` are known and
    not computed)."""
    if isinstance(names, str):
        names = [names]
    if not isinstance(names, (list, tuple, np.ndarray)):
        # A set or a dict would make the column order depend on hashing.
        raise ParameterError(f"metrics: must be a metric name or a list or tuple of names, got "
                             f"{type(names).__name__}")
    names = list(names)
    out = []
    for m in names:
        if isinstance(m, str) and m in REACHING_METRICS and m not in known:
            raise ParameterError(f"metrics: {m!r} is a metric of the reaching phase, with parameters of its own: "
                                 f"reaching_metrics() computes it for a run, sweep() for a grid")
        if not isinstance(m, str) or m not in known + _FLAGS:
            raise ParameterError(f"metrics: unknown metric {m!r}; known: {', '.join(known + _FLAGS)}")
        if m in out:
            raise ParameterError(f"metrics: {m!r} is listed twice")
        out.append(m)
    computed = [m for m in out if m in known]
    return computed


def metrics(trajectory: Trajectory, names: str | Sequence[str] | None = None) -> dict[str, float]:
    """The metrics of a simulated run, exactly as a sweep computes them for the same point.

    With ``e(k) = y(k) - C xd(k)`` (``y`` the measurement, noise included; ``C`` the design model's), over the
    samples ``k = 0 .. N-1``:

    - ``ise`` = sum of ``e(k)**2``; ``iae`` = sum of ``|e(k)|``; ``max_abs_e``; ``final_abs_e`` = ``|e(N-1)|``;
    - ``settling_time``: ``(k_s + 1) Ts`` with ``k_s`` the last sample where ``|y(k) - r_f| > 0.02 |r_f - r(0)|``,
      ``r(k) = C xd(k)``, ``r_f = C xd(N)``; 0 if always inside, ``inf`` if still outside at the last sample;
    - ``overshoot`` = ``max(0, max sign(r_f - r(0)) (y(k) - r_f)) / |r_f - r(0)|`` (a fraction of the step);
    - ``max_abs_u``; ``effort`` = sum of ``u(k)**2``; ``chattering`` = sum over ``k >= 1`` of ``|u(k) - u(k-1)|``;
    - ``reaching_step``: the first ``k`` with ``|s(k)| <= phi`` (``inf`` if none); ``in_layer``: the fraction of
      samples with ``|s(k)| <= phi``.

    ``settling_time`` and ``overshoot`` need a reference with a step (``r_f != r(0)``). A diverged run reports
    every metric as ``inf``.

    With ``m > 1`` inputs or ``p > 1`` outputs the sums (``ise``, ``iae``, ``effort``, ``chattering``) add over
    the channels too; the maxima (``max_abs_e``, ``final_abs_e``, ``max_abs_u``) take the largest channel; a
    sample is in the layer when every ``|s_i| <= phi_i``. Each output ``l`` has its own step
    ``Delta_l = |r_l(N) - r_l(0)|``, final value and 2 % band; ``settling_time`` (the last sample any stepping
    output is outside its band) and ``overshoot`` (the largest fraction over the stepping outputs) consider the
    outputs whose reference steps, ``Delta_l > STEP_THRESHOLD * max_j Delta_j`` (:data:`STEP_THRESHOLD` = 0.02,
    the settling band: a change smaller than the band the largest step settles into is no step of its own), and
    need at least one output with a step. An output held at zero while another steps keeps a small drift of its
    desired trajectory (``1e-5`` of the step for a settled LQ reference); read as a step it would turn any
    deviation into an overshoot of hundreds and keep the run unsettled to its end. The rule leaves one output's
    definitions (any ``Delta > 0`` steps) and their bits unchanged. One channel at a time:
    :func:`channel_metrics`.

    Parameters
    ----------
    trajectory : Trajectory
        From :func:`obdsmc.simulate`.
    names : str or sequence of str, optional
        The metrics wanted. Default: all of :data:`METRICS`, less ``settling_time`` and ``overshoot`` when the
        reference has no step (as :func:`sweep` does).

    Returns
    -------
    dict of str to float

    Raises
    ------
    ParameterError
        An unknown metric, or ``settling_time`` / ``overshoot`` of a reference without a step.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100])),
    ...                         obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j]), 0.25, 1.0)
    >>> tr = obdsmc.simulate(ctl, obdsmc.xd_lqr(m, 100))
    >>> r = obdsmc.metrics(tr, ["ise", "settling_time"])
    >>> bool(r["ise"] < 1e-18), round(r["settling_time"], 2)   # the 2 % band around r_f = C xd(N) = 0.99994
    (True, 1.02)
    """
    if not isinstance(trajectory, Trajectory):
        raise ParameterError(f"trajectory: must be an obdsmc.Trajectory, got {type(trajectory).__name__}")
    tr = trajectory
    ctl = tr.controller
    scenario = _scenario.from_controller(ctl, xd=tr.xd_full)
    wanted = default_metrics(scenario) if names is None else metric_names(names)
    vals = _core.trajectory_metrics(wanted, scenario, tr.y, tr.u, tr.s, tr.diverged)
    return dict(zip(wanted, vals))


#: The metrics of the output error (one value per output in :func:`channel_metrics`); the others are of the
#: control and the sliding variable (one value per input).
OUTPUT_METRICS = ("ise", "iae", "max_abs_e", "final_abs_e", "settling_time", "overshoot")


#: An output's reference steps when ``|C_l xd(N) - C_l xd(0)|`` exceeds this fraction of the largest output step
#: (the core's, ``rust/sim/metrics.rs``); ``settling_time`` and ``overshoot`` consider those outputs only.
STEP_THRESHOLD = float(_core.STEP_THRESHOLD)


def stepping_outputs(trajectory: Trajectory) -> npt.NDArray[np.bool_]:
    """Which outputs of a run have a reference step that ``settling_time`` and ``overshoot`` measure.

    Output ``l`` steps when ``|r_l(N) - r_l(0)| > STEP_THRESHOLD * max_j |r_j(N) - r_j(0)|``, ``r = C xd`` the
    design model's desired output (``r(N)`` from ``xd_full``), as the core decides it for :func:`metrics`,
    :func:`channel_metrics` and :func:`sweep`; a single output steps when ``r(N) != r(0)``.

    Parameters
    ----------
    trajectory : Trajectory

    Returns
    -------
    ndarray of bool, shape (p,)

    Raises
    ------
    ParameterError
        ``trajectory`` is not a :class:`Trajectory`.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.Model(np.diag([0.9, 0.8]), np.eye(2), np.eye(2), 0.1)
    >>> ctl = obdsmc.Controller(m, np.eye(2), np.diag([0.5, 0.4]), [0.1, 0.2], 1.0)
    >>> ramp = np.minimum(np.arange(51) / 10, 1)
    >>> obdsmc.stepping_outputs(obdsmc.simulate(ctl, np.outer(ramp, [1.0, 1e-5]))).tolist()
    [True, False]
    """
    if not isinstance(trajectory, Trajectory):
        raise ParameterError(f"trajectory: must be an obdsmc.Trajectory, got {type(trajectory).__name__}")
    return np.array(_core.reference_steps(_scenario.from_controller(trajectory.controller, xd=trajectory.xd_full)),
                    dtype=bool)


def channel_metrics(trajectory: Trajectory, names: str | Sequence[str] | None = None) -> dict[str, F64]:
    """The metrics of a simulated run channel by channel: each output's error metrics and each input's control
    and sliding-variable metrics, with the definitions of :func:`metrics` for one channel.

    For a single-input, single-output run every array has one entry, equal to :func:`metrics`'s value. Each
    stepping output's ``settling_time`` and ``overshoot`` are those of that output alone (against its own step
    and band); :func:`metrics` reports the last settling time and the largest overshoot of these.

    Parameters
    ----------
    trajectory : Trajectory
        From :func:`obdsmc.simulate`.
    names : str or sequence of str, optional
        The metrics wanted (default: all of :data:`METRICS`).

    Returns
    -------
    dict of str to ndarray
        ``ise``, ``iae``, ``max_abs_e``, ``final_abs_e``, ``settling_time``, ``overshoot``: shape ``(p,)``, entry
        ``l`` for output ``l`` (``settling_time`` and ``overshoot`` are NaN for an output whose reference does
        not step, see :func:`stepping_outputs`: there is no step to settle to or to overshoot, and
        :func:`metrics` leaves the output out of both);
        ``max_abs_u``, ``effort``, ``chattering``, ``reaching_step``, ``in_layer``: shape ``(m,)``, entry ``i`` for
        input ``i`` (``|s_i| <= phi_i``).

    Raises
    ------
    ParameterError
        An unknown metric.

    Examples
    --------
    Two decoupled first-order plants, ``G = B = C = I``:

    >>> import numpy as np, obdsmc
    >>> m = obdsmc.Model(np.diag([0.9, 0.8]), np.eye(2), np.eye(2), 0.1)
    >>> ctl = obdsmc.Controller(m, np.eye(2), np.diag([0.5, 0.4]), [0.1, 0.2], 1.0)
    >>> tr = obdsmc.simulate(ctl, np.outer(np.minimum(np.arange(51) / 10, 1), [1.0, -2.0]))
    >>> tr.u.shape, tr.y.shape
    ((50, 2), (50, 2))
    >>> e = obdsmc.channel_metrics(tr, ["effort"])["effort"]
    >>> e.round(4).tolist(), bool(np.isclose(e.sum(), obdsmc.metrics(tr, ["effort"])["effort"]))
    ([0.6185, 7.976], True)
    """
    if not isinstance(trajectory, Trajectory):
        raise ParameterError(f"trajectory: must be an obdsmc.Trajectory, got {type(trajectory).__name__}")
    tr = trajectory
    ctl = tr.controller
    mdl = ctl.model
    wanted = list(METRICS) if names is None else metric_names(names)
    scenario = _scenario.from_controller(ctl, xd=tr.xd_full)
    steps = _core.reference_steps(scenario)  # the outputs metrics() measures settling and overshoot on
    y, u, s = (np.asarray(a).reshape(len(tr.t), -1) for a in (tr.y, tr.u, tr.s))
    k, phi = (np.broadcast_to(np.asarray(x, dtype=float), (mdl.m,)) for x in (scenario["K"], scenario["phi"]))
    out: dict[str, F64] = {}
    for name in wanted:
        count = mdl.p if name in OUTPUT_METRICS else mdl.m
        vals = np.empty(count)
        for j in range(count):
            lo, li = (j, 0) if name in OUTPUT_METRICS else (0, j)
            # One output and one input: the core's single-channel metrics of y_lo, u_li, s_li.
            one = cast("Scenario", dict(scenario, C=np.ascontiguousarray(mdl.C2[lo]), B=np.ascontiguousarray(mdl.B2[:, li]),
                                        K=float(k[li]), phi=float(phi[li])))
            yj, uj, sj = (np.ascontiguousarray(a[:, c]) for a, c in ((y, lo), (u, li), (s, li)))
            if name in ("settling_time", "overshoot") and not steps[lo]:
                vals[j] = np.nan
                continue
            vals[j] = _core.trajectory_metrics([name], one, yj, uj, sj, tr.diverged)[0]
        out[name] = vals
    return out


def reaching_metrics(trajectory: Trajectory, *, width: float | npt.ArrayLike | None = None, tail: float = 0.5,
                     cutoff: float | None = None) -> dict[str, F64]:
    """The reaching phase and the chattering of a simulated run, input by input.

    Over the ``N`` samples of the run, for each input ``i`` (sliding variable ``s_i``, control ``u_i``):

    - ``settled_step``: the first sample ``k_σ`` from which ``|s_i(k)| <= width_i`` for every later sample
      (``0`` if no sample is outside; ``inf`` if the last one is): when the run has reached the band and stays;
    - ``tail_band``: ``max |s_i(k)|`` over the last fraction ``tail`` of the run, ``k >= floor((1 - tail) N)``:
      the band the run has settled into;
    - ``hf_energy``: ``Ts * sum_k h_i(k)^2``, ``h_i`` the control passed through a second-order Butterworth
      high-pass with its corner at ``cutoff`` (bilinear transform pre-warped to the corner, started in the steady
      state of ``u_i(0)``, so a constant control has none): the energy of the chattering above ``cutoff``.

    The total variation of the control, ``sum |u(k) - u(k-1)|``, is :func:`channel_metrics`'s ``chattering``
    (per second: divide by ``(N - 1) Ts``). A diverged run reports ``inf`` for every metric. The core computes
    them (``rust/sim/reaching.rs``, whose docstring gives the filter's coefficients).

    Parameters
    ----------
    trajectory : Trajectory
        From :func:`obdsmc.simulate`.
    width : float or array_like, shape (m,), optional
        The band ``settled_step`` measures against, one number or one per input; default the controller's
        boundary layer ``phi``.
    tail : float, optional
        The fraction of the run ``tail_band`` covers, in ``(0, 1]`` (default the second half).
    cutoff : float, optional
        The high-pass corner in Hz, in ``(0, 1/(2 Ts))``; default ``1/(4 Ts)``, half the Nyquist frequency.

    Returns
    -------
    dict of str to ndarray
        ``settled_step`` (samples), ``tail_band`` (units of ``s``), ``hf_energy`` (units of ``u² s``): shape
        ``(m,)`` each.

    Raises
    ------
    ParameterError
        ``width`` not positive and finite or of another length than ``m``, ``tail`` outside ``(0, 1]``,
        ``cutoff`` outside ``(0, 1/(2 Ts))``.

    Examples
    --------
    Gao's reaching law on the reduced beam crosses the surface at every sample once it has reached it; its
    control chatters at the Nyquist frequency, which the high-pass keeps:

    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> G = obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100]))
    >>> H = obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j])
    >>> bl = obdsmc.Controller(m, G, H, 0.25, 1.0)
    >>> gao = obdsmc.Controller(m, G, H, 0.25, 1.0, law="gao", q=0.25 / m.Ts, epsilon=0.01 / m.Ts)
    >>> x0 = [0.5, 0.0]
    >>> r_bl, r_gao = (obdsmc.reaching_metrics(obdsmc.simulate(c, np.zeros((201, 2)), x0=x0, xh0=x0))
    ...                for c in (bl, gao))
    >>> bool(r_gao["tail_band"][0] <= 0.01), bool(r_gao["hf_energy"][0] > 100 * r_bl["hf_energy"][0])
    (True, True)
    """
    if not isinstance(trajectory, Trajectory):
        raise ParameterError(f"trajectory: must be an obdsmc.Trajectory, got {type(trajectory).__name__}")
    tr = trajectory
    mdl = tr.controller.model
    given, t, fc = reaching_options(tr.controller, width, tail, cutoff)
    w = _widths(tr.controller, None) if given is None else given
    steps = len(tr.xd_full) - 1
    u, s = (np.ascontiguousarray(np.asarray(a, dtype=float).reshape(len(tr.t), -1)) for a in (tr.u, tr.s))
    if len(tr.t) == 0:  # diverged before the first sample was recorded
        return {name: np.full(mdl.m, np.inf) for name in REACHING_METRICS}
    vals = _core.reaching_metrics(s, u, [float(x) for x in w], t, fc, float(mdl.Ts), steps, bool(tr.diverged))
    return {name: np.array(vals[j * mdl.m:(j + 1) * mdl.m]) for j, name in enumerate(REACHING_METRICS)}


@dataclass(frozen=True)
class LargestDisturbance:
    """What :func:`largest_disturbance` found.

    Attributes
    ----------
    amplitude : float
        The largest amplitude ``a`` found with the run bounded and ``tail_band <= width`` on every input (0 when
        ``search`` is ``"none feasible"``).
    infeasible : float
        The smallest amplitude found with the band outside the width or the run diverged (``inf`` when
        ``search`` is ``"unbounded"``); the edge lies between the two.
    band : ndarray, shape (m,)
        :func:`reaching_metrics`'s ``tail_band`` at ``amplitude``.
    width : ndarray, shape (m,)
        The widths searched against.
    runs : int
        Simulations run.
    search : str
        ``"found"`` (``infeasible - amplitude <= rtol * infeasible``, or ``amplitude`` 0 when every positive
        amplitude down to the smallest float is outside), ``"unbounded"`` (every amplitude up to
        ``max_amplitude`` kept the band inside) or ``"none feasible"`` (even without the disturbance the band
        leaves the width, or the run diverges).
    """

    amplitude: float
    infeasible: float
    band: F64
    width: F64
    runs: int
    search: str

    def __repr__(self) -> str:
        return (f"LargestDisturbance(amplitude={self.amplitude:.6g}, infeasible={self.infeasible:.6g}, "
                f"{self.search}; band "
                f"{np.array2string(self.band, precision=4)} within {np.array2string(self.width, precision=4)}; "
                f"{self.runs} runs)")


def largest_disturbance(controller: Any, xd: npt.ArrayLike, *, shape: npt.ArrayLike | None = None,
                        width: float | npt.ArrayLike | None = None, tail: float = 0.5, rtol: float = 1e-6,
                        max_amplitude: float = 1e6, plant: ModelLike | None = None, observer_delay: int = 0,
                        input_delay: int = 0, computation_delay: int = 0, predictor: bool = False,
                        x0: npt.ArrayLike | None = None, xh0: npt.ArrayLike | None = None,
                        noise: npt.ArrayLike | float | None = None, u_max: float | npt.ArrayLike | None = None,
                        seed: int = 0, divergence_bound: float = 1e6) -> LargestDisturbance:
    """The largest matched disturbance ``w(k) = a * shape(k)`` that keeps the run's band within a width.

    The run is :func:`obdsmc.simulate`'s with these keywords (any switching law, delays, a true plant, limits,
    noise) and the input disturbance ``a * shape``; it is *inside* at amplitude ``a`` when it stays bounded and
    :func:`reaching_metrics`'s ``tail_band`` (``max |s_i|`` over the last fraction ``tail`` of the run) is at
    most ``width_i`` on every input. The core doubles ``a`` from 1 (or halves it) to bracket the edge, then
    bisects until the amplitude found inside and the one found outside are within ``rtol`` of each other; each
    trial is one simulation, with the GIL released. Python's signal handlers run between the simulations: Ctrl-C
    stops a long search with ``KeyboardInterrupt``.

    A band that grows with the amplitude has one edge, and this finds it; for a loop whose band is not monotone in
    the amplitude (a nonlinear law can lock into another cycle) it finds an edge between an amplitude inside and
    one outside, both reported. For the boundary-layer law inside its layer the loop is linear: from rest the
    band is proportional to ``a``, and :func:`obdsmc.band` gives the worst case over every disturbance of a bound
    (``Band.w_largest``), of which this is the case of one shape.

    Parameters
    ----------
    controller : Controller
    xd : array_like, shape (N + 1, n)
        Desired states, as for :func:`obdsmc.simulate`.
    shape : array_like, shape (N,) or (N, m), optional
        The disturbance's shape, one row per sample (default: ones, a constant matched disturbance on every
        input).
    width : float or array_like, shape (m,), optional
        The band allowed, one number or one per input; default the controller's ``phi``.
    tail : float, optional
        The fraction of the run the band is measured over, in ``(0, 1]`` (default the second half).
    rtol : float, optional
        Relative width of the final bracket, in ``(0, 1)``.
    max_amplitude : float, optional
        The largest amplitude tried.
    plant, observer_delay, input_delay, computation_delay, predictor : optional
        As for :func:`obdsmc.simulate`.
    x0, xh0, noise, u_max, seed, divergence_bound : optional
        As for :func:`obdsmc.simulate`.

    Returns
    -------
    LargestDisturbance

    Raises
    ------
    ShapeError
        ``shape`` not of shape ``(N,)`` or ``(N, m)``.
    ParameterError
        ``shape`` zero or not finite, ``width``, ``tail``, ``rtol`` or ``max_amplitude`` out of range; and what
        :func:`obdsmc.simulate` refuses.

    Examples
    --------
    The reduced beam's thesis design against a constant disturbance, the band held within half the layer:

    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100])),
    ...                         obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j]), 0.25, 1.0)
    >>> r = obdsmc.largest_disturbance(ctl, np.zeros((401, 2)), width=0.5)
    >>> r.search, bool(r.band[0] <= 0.5), bool(r.infeasible - r.amplitude <= 1e-6 * r.infeasible)
    ('found', True, True)
    """
    ctl = require_controller(controller)
    mdl = ctl.model
    p = true_plant(mdl, plant)
    scenario = _scenario.from_controller(
        ctl, xd=xd, plant=p, observer_delay=observer_delay, input_delay=input_delay,
        computation_delay=computation_delay, predictor=predictor, x0=x0, xh0=xh0, disturbance=None, noise=noise,
        u_max=u_max, seed=seed, divergence_bound=divergence_bound)
    steps = cast(F64, scenario["xd"]).shape[0] - 1
    if shape is None:
        sh = np.ones((steps, mdl.m))
    else:
        try:
            sh = np.asarray(shape, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"shape: must be an array of numbers, got {type(shape).__name__}") from None
        want = (steps,) if mdl.m == 1 else (steps, mdl.m)
        if sh.shape not in (want, (steps, mdl.m)):
            raise ShapeError(f"shape: must have shape {want} (one row per sample of the run, N = {steps}), got "
                             f"{sh.shape}")
    w = _widths(ctl, width)
    for name, val in (("tail", tail), ("rtol", rtol), ("max_amplitude", max_amplitude)):
        if isinstance(val, bool) or not isinstance(val, (int, float, np.integer, np.floating)):
            raise ParameterError(f"{name}: must be a number, got {type(val).__name__}")
    a, hi, band, runs, search = _core.largest_disturbance(
        scenario, np.ascontiguousarray(sh.reshape(steps, mdl.m)), [float(x) for x in w], float(tail), float(rtol),
        float(max_amplitude))
    return LargestDisturbance(amplitude=a, infeasible=hi, band=np.array(band), width=np.array(w), runs=runs,
                              search=search)


def reaching_options(controller: Any, width: Any, tail: Any, cutoff: Any) -> tuple[list[float] | None, float | None,
                                                                                  float | None]:
    """The parameters of the reaching metrics as the core takes them, each ``None`` for its default (the core's,
    ``ReachingOptions``: the boundary layer ``phi``, one half, ``1/(4 Ts)``): ``width`` as ``m`` floats (a
    number for every input), ``tail`` and ``cutoff`` as floats. Only the types and the number of widths are
    checked here; the values, by the core."""
    for name, val in (("tail", tail), ("cutoff", cutoff)):
        if val is not None and (isinstance(val, bool) or not isinstance(val, (int, float, np.integer, np.floating))):
            raise ParameterError(f"{name}: must be a number, got {type(val).__name__}")
    w = None if width is None else [float(x) for x in _widths(controller, width)]
    return w, None if tail is None else float(tail), None if cutoff is None else float(cutoff)


def _widths(controller: Any, width: Any) -> F64:
    """``width`` as ``m`` values (a number for every input; default the controller's ``phi``)."""
    m = controller.model.m
    try:
        given = np.asarray(controller.phi if width is None else width, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"width: must be a number or one per input, got {type(width).__name__}") from None
    w = np.atleast_1d(given)
    if w.ndim != 1 or w.shape[0] not in (1, m):
        raise ParameterError(f"width: must be a number or one per input (m = {m}), got shape {given.shape}")
    return np.array(np.broadcast_to(w, (m,)))


def _has_step(scenario: Scenario) -> bool:
    """``C xd(N) != C xd(0)`` in some output, as the core decides it (the largest step is a step)."""
    return any(_core.reference_steps(scenario))


def default_metrics(scenario: Scenario) -> list[str]:
    """Every metric, less the two that need a step when the reference has none."""
    step = _has_step(scenario)
    return [m for m in METRICS if step or m not in ("settling_time", "overshoot")]
