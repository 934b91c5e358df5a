"""The one builder of a run's scenario: the dict every loop entry point of ``_core`` takes.

:func:`simulate <obdsmc.simulate>`, :func:`sweep <obdsmc.sweep>` and the loop analysis (``loop_matrix``,
``stability``, ``delay_margin``, the robust search) all describe their run with :func:`build`. The keys, their
types and defaults are those of the scenario contract (:class:`obdsmc._core.Scenario`): float64 C-contiguous arrays, Python floats and
ints, ``None`` for a default. Python checks only types and ranks here (and converts 1-D/2-D vectors, scalars and
``Model`` objects); the core validates the values (shapes against each other, finiteness, ``phi > 0``,
``K >= 0``, ``G B != 0``, delay limits, ``u_max > 0``, ...) and names the argument.

A new loop option is one keyword of :func:`build` and one key of the dict.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from obdsmc import _core
from obdsmc import _validate as v
from obdsmc._core import ParameterError, ShapeError
from obdsmc.system import Model, true_plant

if TYPE_CHECKING:
    from obdsmc._core import Scenario


def build(model: Model, *, H: Any, G: Any, K: Any, phi: Any, xd: Any = None, require_xd: bool = True,
          plant: Any = None, plant_order: int | None = None, observer_delay: Any = 0,
          input_delay: Any = 0, computation_delay: Any = 0, predictor: Any = False, x0: Any = None,
          xh0: Any = None, disturbance: Any = None, noise: Any = None,
          u_max: Any = None, seed: Any = 0, divergence_bound: Any = 1e6, law: str = "boundary_layer",
          q_ts: Any = None, epsilon_ts: Any = None, d_lower: Any = None, d_upper: Any = None,
          reaching_steps: Any = None, k1_ts: Any = None, k2_ts2: Any = None) -> Scenario:
    """The scenario of one run on the design ``(model, G, H, K, phi)``.

    ``model`` is a :class:`~obdsmc.Model` (the caller names a wrong type as its own argument); ``H``, ``G`` are
    length-``n`` vectors and ``K``, ``phi`` numbers for one input and output, as a ``Controller`` holds them; for
    ``m`` inputs and ``p`` outputs ``G`` is ``(m, n)``, ``H`` is ``(n, p)`` and ``K``, ``phi``, ``u_max`` are
    numbers or length-``m`` vectors. ``xd`` may be ``None`` only
    with ``require_xd=False``, where the entry point does not need a reference (the loop matrix, the robust
    search). ``disturbance`` and
    ``noise`` are samples (one per sample of ``xd``: ``(N, m)`` and ``(N, p)`` for several channels) or a standard
    deviation. ``plant_order`` is the order the
    initial plant state ``x0`` must have when it is not ``plant``'s (a sweep over plants of another order).

    The three delays (see :func:`obdsmc.simulate`): ``observer_delay`` (late observer data), ``input_delay`` (an
    unseen plant-input delay: the observer is fed the computed input), ``computation_delay`` (a seen plant-input
    delay: the observer is fed the applied input); ``predictor`` makes the law see the observer's estimate
    propagated over ``observer_delay``. ``law`` is the switching law (``"boundary_layer"``, ``"gao"``, whose
    ``q_ts`` and ``epsilon_ts`` are the products ``q Ts`` and ``epsilon Ts``, numbers or length-``m`` vectors,
    ``"su"``, ``"bartoszewicz"`` with ``d_lower``, ``d_upper`` (numbers or length-``m`` vectors) and
    ``reaching_steps``, ``"implicit"``, or ``"super_twisting"`` with ``k1_ts`` and ``k2_ts2``, the products
    ``k1 Ts`` and ``k2 Ts²``).
    """
    p = true_plant(model, plant)
    if xd is not None or require_xd:
        xd = v.matrix(xd, "xd")
        # A broadcast view takes no memory until it is copied: estimate the copy first.
        v.allocation(8 * int(np.size(xd)), "xd", f"{np.size(xd):,} desired-state values")
        xd = np.ascontiguousarray(xd)
        # Kept in Python: the core says "got 3" where this names the shape, and counts values, not rows.
        if xd.shape[1] != model.n:
            raise ShapeError(f"xd: must have one column per state of the design model ({model.n}), got shape "
                             f"{xd.shape}")
        if xd.shape[0] < 2:
            raise ShapeError(f"xd: needs at least 2 rows (N + 1 rows for N samples), got {xd.shape[0]}")
    steps = None if xd is None else xd.shape[0] - 1
    delays = (v.delay(observer_delay, "observer_delay"), v.delay(input_delay, "input_delay"),
              v.delay(computation_delay, "computation_delay"))
    if not isinstance(predictor, (bool, np.bool_)):
        raise ParameterError(f"predictor: must be True or False, got {predictor!r}")
    order = p.n if plant_order is None else plant_order
    x0 = None if x0 is None else v.vector(x0, "x0", order)
    xh0 = None if xh0 is None else v.vector(xh0, "xh0", model.n)
    w, w_std = v.signal(disturbance, "disturbance", steps, model.m)
    nz, nz_std = v.signal(noise, "noise", steps, model.p)
    return {
        "A": model.A, "B": model.B, "C": model.C,
        "H": np.ascontiguousarray(H, dtype=np.float64), "G": np.ascontiguousarray(G, dtype=np.float64),
        "K": v.per_input(K, "K", model.m), "phi": v.per_input(phi, "phi", model.m),
        "plant_A": p.A, "plant_B": p.B, "plant_C": p.C,
        "xd": xd,
        "ts": model.Ts,
        "x0": x0, "xh0": xh0,
        "observer_delay": delays[0], "input_delay": delays[1], "computation_delay": delays[2],
        "predictor": bool(predictor),
        "u_max": None if u_max is None else v.per_input(u_max, "u_max", model.m),
        "divergence_bound": v.scalar(divergence_bound, "divergence_bound"),
        "disturbance": w, "disturbance_std": w_std,
        "noise": nz, "noise_std": nz_std,
        "seed": v.seed(seed),
        "law": law,
        "q_ts": None if q_ts is None else v.per_input(q_ts, "q", model.m),
        "epsilon_ts": None if epsilon_ts is None else v.per_input(epsilon_ts, "epsilon", model.m),
        "d_lower": None if d_lower is None else v.per_input(d_lower, "d_lower", model.m),
        "d_upper": None if d_upper is None else v.per_input(d_upper, "d_upper", model.m),
        "reaching_steps": reaching_steps,
        "k1_ts": None if k1_ts is None else v.per_input(k1_ts, "k1", model.m),
        "k2_ts2": None if k2_ts2 is None else v.per_input(k2_ts2, "k2", model.m),
    }


def from_controller(controller: Any, **options: Any) -> Scenario:  # a Controller (control imports this module)
    """:func:`build` for the design a ``Controller`` holds (the caller has checked its type)."""
    c = controller
    law = law_options(c)
    return build(c.model, H=c.H, G=c.G, K=c.K, phi=c.phi, **law, **options)


def law_options(c: Any) -> dict[str, Any]:
    """The keywords of :func:`build` for a ``Controller``'s law (none for the boundary-layer law)."""
    if c.law == "boundary_layer":
        return {}
    if c.law == "gao":
        return {"law": c.law, "q_ts": c.q * c.model.Ts, "epsilon_ts": c.epsilon * c.model.Ts}
    if c.law == "bartoszewicz":
        return {"law": c.law, "d_lower": c.d_lower, "d_upper": c.d_upper, "reaching_steps": c.reaching_steps}
    if c.law == "super_twisting":
        # m values each: a sweep's law axis hands them to the core as they are
        ts, m = c.model.Ts, c.model.m
        return {"law": c.law, "k1_ts": np.broadcast_to(np.asarray(c.k1, float) * ts, (m,)).copy(),
                "k2_ts2": np.broadcast_to(np.asarray(c.k2, float) * ts**2, (m,)).copy()}
    return {"law": c.law}


def as_loop_law(controller: Any, what: str) -> Any:
    """The controller as the loop analysis models it, for ``what`` (the loop matrix and its spectrum): the
    boundary-layer law (3.3) and Su et al.'s law (``law="su"``, whose memory the core's loop matrix carries) as
    they are; ``law="implicit"`` as the same design with ``phi = K`` (``K sat(s/K) = proj_[-K, K](s)``: the two
    laws are one map of ``s``; ``phi = 1`` on a channel with ``K = 0``, where both give the equivalent control);
    ``law="bartoszewicz"`` as the same design with ``K = phi`` (from ``k*`` on, its law is the equivalent control
    with ``s`` and a constant, ``K sat(s/phi) = s`` inside the layer: the loop is that linear one, offset by the
    constant, which does not move its spectrum); ``law="super_twisting"`` as it is (the core's loop matrix takes
    it as Su et al.'s law, which it is inside its band ``|zeta| <= k2 Ts^2``). Gao's law, whose ``eps T sgn(s)``
    switches at every sample, is linear in no band: refused by name."""
    import dataclasses

    if controller.law == "implicit":
        phi = np.where(np.asarray(controller.K) > 0.0, controller.K, 1.0)
        return dataclasses.replace(controller, law="boundary_layer",
                                   phi=float(phi) if np.ndim(controller.K) == 0 else phi)
    if controller.law == "bartoszewicz":
        return dataclasses.replace(controller, law="boundary_layer", K=controller.phi, d_lower=None,
                                   d_upper=None, reaching_steps=None)

    if controller.law == "gao":
        raise ParameterError(f"controller: {what} models a loop that is linear inside a band around the surface; "
                             "Gao's reaching law (law='gao') switches eps T sgn(s) at every sample and is linear "
                             "in none")
    return controller


def require_boundary_layer(controller: Any, what: str) -> None:
    """Refuses a controller whose law is not the boundary-layer law (3.3), for ``what`` that only models it."""
    if controller.law != "boundary_layer":
        raise ParameterError(f"controller: {what} models the boundary-layer law (3.3) only; this controller runs "
                             f"law={controller.law!r}")


def regulation_loop(controller: Any, plant: Any, observer_delay: Any, input_delay: Any, computation_delay: Any,
                    predictor: Any, what: str = "the loop analysis",
                    laws: tuple[str, ...] = ("boundary_layer",)) -> Scenario:
    """The scenario of the loop of a ``Controller`` in regulation (no reference), with its true plant and delays:
    what the loop analysis and the certificates analyse (the caller has checked the type; the delays' limits are
    the core's checks, which name the delay). A law outside ``laws`` is refused, naming ``what``."""
    if controller.law not in laws:
        require_boundary_layer(controller, what)
    return from_controller(controller, require_xd=False, plant=plant, observer_delay=observer_delay,
                           input_delay=input_delay, computation_delay=computation_delay, predictor=predictor)


def plant_order(scenario: Scenario) -> int:
    """The order of the scenario's true plant."""
    return int(scenario["plant_A"].shape[0])  # type: ignore[union-attr]  # build always sets it
