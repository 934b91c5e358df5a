"""Chapter 4 of the thesis: the designed controller and the closed loop it runs.

``Model`` is a discrete plant of order ``n`` with ``m >= 1`` inputs and ``p >= 1`` outputs; ``Controller`` bundles
what the thesis designs — the surface ``G`` (Section 3.5, ``(m, n)``), the observer gain ``H`` (3.2, ``(n, p)``),
the sliding gain ``K`` and boundary layer ``phi`` (3.3, one per input; 1-D and numbers for one input or output);
``simulate`` runs the loop of Section 4.2.5 sample by sample in the Rust core (see ``rust/sim/step.rs`` for the
exact order of operations) against a true plant that may differ from the design model.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from typing import IO, TYPE_CHECKING, Any, Callable, cast

import numpy as np
import numpy.typing as npt

from obdsmc import _core, _scenario
from obdsmc import _validate as v
from obdsmc import design as d
from obdsmc import references as _references
from obdsmc._core import ParameterError, ShapeError
from obdsmc._output import write_text
from obdsmc._typing import C128, F64
from obdsmc._validate import MAX_DELAY  # noqa: F401  (obdsmc.control.MAX_DELAY)
from obdsmc.plots import plot_trajectory
from obdsmc.system import Model, ModelLike, require_model, true_plant

if TYPE_CHECKING:
    import os

    from matplotlib.figure import Figure

__all__ = ["Controller", "Model", "Trajectory", "simulate", "sliding_gains"]


@dataclass(frozen=True)
class Controller:
    """An OBDSMC design: the model it is designed on, surface, observer gain, sliding gain and boundary layer.

    Parameters
    ----------
    model : Model
        The design model (used by the observer and the law); a discrete python-control ``StateSpace`` or
        scipy.signal system is converted (see :meth:`Model.from_statespace`).
    G : array_like, shape (n,) or (m, n)
        Sliding surface, ``s = G (xd - xh)``; ``(m, n)`` for a model of ``m > 1`` inputs (``G B`` must be
        nonsingular).
    H : array_like, shape (n,) or (n, p)
        Observer gain of (3.2); ``(n, p)`` for a model of ``p > 1`` outputs.
    K : float or array_like, shape (m,)
        Sliding gain of (3.3), ``K >= 0``: one number for every input, or one per input.
    phi : float or array_like, shape (m,)
        Boundary-layer thickness of (3.6), ``phi > 0``, likewise.
    law : {"boundary_layer", "gao", "su", "bartoszewicz", "implicit", "super_twisting"}, optional
        The switching law (equations and sources in :doc:`/guide/laws`), per input, on an exact model:
        ``"boundary_layer"`` (the default) is the thesis's (3.3) with ``K`` and ``phi``,
        ``s(k+1) = s(k) - K sat(s(k)/phi)``. ``"gao"`` is Gao, Wang & Homaifa's reaching law (1995),
        ``s(k+1) = (1 - q Ts) s(k) - epsilon Ts sgn(s(k))``, with ``q`` and ``epsilon``. ``"su"`` is Su, Drakunov
        & Özgüner's O(T²) law (2000): towards ``s(k+1) = 0`` with the previous sample's deviation of ``s`` from
        its prediction as the disturbance estimate, ``s(k+1) = delta(k) - delta(k-1)``. ``"bartoszewicz"`` is
        Bartoszewicz's switching-free law (1998) with ``d_lower``, ``d_upper`` and ``reaching_steps``:
        ``s(k+1) = s_d(k+1) + delta(k) - (d_lower + d_upper)/2`` after the reference
        ``s_d(k) = s(0) max(k* - k, 0)/k*``. ``"implicit"`` is the implicit (Euler-backward) sign law (Acary &
        Brogliato 2010), ``s(k+1) = s(k) - proj_[-K, K](s(k))``, with ``K``. ``"super_twisting"`` is Seeber &
        Andritsch's proper implicit discretisation of the super-twisting controller (2025) with ``k1`` and ``k2``,
        conditioned under ``u_max``: once inside its band, ``s(k+1) = delta(k) - delta(k-1)``. ``K`` and ``phi``
        are checked and held by every law; a law that does not use them ignores them.
    q : float or array_like, shape (m,), optional
        The reaching law's rate ``q`` (1/s), ``0 < q Ts < 1``: one number or one per input; only with
        ``law="gao"``.
    epsilon : float or array_like, shape (m,), optional
        The reaching law's switching gain ``epsilon`` (units of ``s`` per second), ``epsilon Ts > 0``, likewise.
    d_lower, d_upper : float or array_like, shape (m,), optional
        Bartoszewicz's bounds ``d_lower <= delta_i(k) <= d_upper`` of the disturbance's effect on ``s_i`` in one
        sample (units of ``s``, finite, ``d_lower <= d_upper``); only with ``law="bartoszewicz"``.
    reaching_steps : int, optional
        Bartoszewicz's ``k* >= 1``, the samples the reference ``s_d`` takes from ``s(0)`` to 0; only with
        ``law="bartoszewicz"``.
    k1, k2 : float or array_like, shape (m,), optional
        The super-twisting gains: ``k1`` (units of ``s``^½ per second) of the square-root term and ``k2`` (units of
        ``s`` per second²) of the integrator, finite and positive, one number or one per input; the law runs on
        ``k1 Ts`` and ``k2 Ts²``; only with ``law="super_twisting"``.

    Attributes
    ----------
    gamma : float or ndarray, shape (m,)
        ``1 - K/phi``, the eigenvalue Theorem 1 adds to ``A_eq`` (one per input for ``m > 1``); a property of
        the boundary-layer law (held, unused, with ``law="gao"``).

    Raises
    ------
    ShapeError, NonFiniteError
        ``G`` not ``(m, n)`` or ``H`` not ``(n, p)`` (vectors of length ``n`` for one input or output), ``K`` or
        ``phi`` neither a number nor ``m`` values, non-finite entries.
    ParameterError
        ``phi <= 0`` or ``K < 0`` (an entry of a per-input vector named ``K[i]``, ``phi[i]``); an unknown
        ``law``; with ``law="gao"`` a missing ``q`` or ``epsilon``, ``q Ts`` outside ``(0, 1)`` or
        ``epsilon Ts <= 0`` (named ``q``, ``epsilon``, ``q[i]``, ...); with ``law="bartoszewicz"`` a missing or
        non-finite ``d_lower``, ``d_upper`` below ``d_lower``, ``reaching_steps`` not an integer ``>= 1``; with
        ``law="super_twisting"`` a missing, non-finite or non-positive ``k1`` or ``k2`` (named ``k1``, ``k2[i]``,
        ...); a law's parameter given to another law.
    SurfaceError
        ``G B = 0`` (singular or ill-conditioned for ``m > 1``, with its smallest singular value).

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.Model(np.diag([0.9, 0.8, 0.7]), np.eye(3)[:, :2], np.eye(3)[[0, 2]], 0.1)
    >>> ctl = obdsmc.Controller(m, np.eye(3)[:2], 0.5 * np.eye(3)[:, [0, 2]], 0.25, [1.0, 0.5])
    >>> ctl.G.shape, ctl.H.shape, ctl.gamma.tolist()
    ((2, 3), (3, 2), [0.75, 0.5])
    >>> obdsmc.Controller(m, np.eye(3)[:2], 0.5 * np.eye(3)[[0, 2]], 0.25, 1.0)
    Traceback (most recent call last):
    ...
    obdsmc.ShapeError: H: must have shape (n, p) = (3, 2) (one column per output), got (2, 3); H.T has that shape
    >>> gao = obdsmc.Controller(m, np.eye(3)[:2], 0.5 * np.eye(3)[:, [0, 2]], 0.25, 1.0, law="gao", q=[2.0, 4.0],
    ...                         epsilon=0.5)
    >>> gao.q.tolist(), gao.epsilon.tolist()
    ([2.0, 4.0], [0.5, 0.5])
    >>> obdsmc.Controller(m, np.eye(3)[:2], 0.5 * np.eye(3)[:, [0, 2]], 0.25, 1.0, law="gao", q=20.0, epsilon=0.5)
    Traceback (most recent call last):
    ...
    obdsmc.ParameterError: q: the reaching law needs 0 < q Ts < 1, got q Ts = 2.0
    """

    model: Model  # a discrete python-control / scipy.signal system is converted to its Model
    G: F64
    H: F64
    K: float
    phi: float
    law: str = "boundary_layer"
    q: Any = None
    epsilon: Any = None
    d_lower: Any = None
    d_upper: Any = None
    reaching_steps: Any = None
    k1: Any = None
    k2: Any = None
    gamma: float = field(init=False)

    def __post_init__(self) -> None:
        m = require_model(self.model)
        object.__setattr__(self, "model", m)  # a python-control / scipy.signal system becomes its Model
        G = _gain_matrix(self.G, "G", m.n, m.m, rows=True)
        H = _gain_matrix(self.H, "H", m.n, m.p, rows=False)
        # K >= 0, phi > 0 with a finite reciprocal, gamma finite: the one check of every entry point (the core's),
        # input by input; a number stands for every input and is named as given.
        ks, k_names = _per_input(self.K, "K", m.m)
        phis, phi_names = _per_input(self.phi, "phi", m.m)
        k, phi, gamma = np.empty(m.m), np.empty(m.m), np.empty(m.m)
        for i in range(m.m):
            k[i], phi[i], gamma[i] = v.gains(ks[i], phis[i], k_names[i], phi_names[i])
        if m.m == 1:
            v.surface_scale(G, m.B)
            # G B != 0: the core's check (SurfaceError "sliding surface G: G B = ... is zero to working precision").
            _core.sliding_matrix(m.A, m.B.reshape(-1, 1), G.reshape(1, -1))
        else:
            # G B nonsingular and well conditioned: the core's check (SurfaceError naming sigma_min and cond).
            _core.loop_surface(m.B2, G)
        one = m.m == 1  # one input: K, phi and gamma are numbers
        for name, arr in zip(("q", "epsilon"), _law_parameters(self.law, self.q, self.epsilon, m)):
            object.__setattr__(self, name, None if arr is None else float(arr[0]) if one else arr)
        lower, upper, steps = _bartoszewicz_parameters(self.law, self.d_lower, self.d_upper, self.reaching_steps, m)
        for name, arr in (("d_lower", lower), ("d_upper", upper)):
            object.__setattr__(self, name, None if arr is None else float(arr[0]) if one else arr)
        object.__setattr__(self, "reaching_steps", steps)
        for name, arr in zip(("k1", "k2"), _super_twisting_parameters(self.law, self.k1, self.k2, m)):
            object.__setattr__(self, name, None if arr is None else float(arr[0]) if one else arr)
        for name, val in (("G", G), ("H", H), ("K", float(k[0]) if one else k), ("phi", float(phi[0]) if one else phi),
                          ("gamma", float(gamma[0]) if one else gamma)):
            object.__setattr__(self, name, val)

    def equivalent_matrix(self) -> F64:
        """``A_eq`` (3.12) of this design; for ``m > 1`` inputs ``A - B (G B)^-1 (G A - Gamma G)``,
        ``Gamma = diag(gamma_i)``. The boundary-layer law only (``law="gao"`` is refused: its switching term
        does not vanish inside its band)."""
        _scenario.require_boundary_layer(self, "equivalent_matrix")
        m = self.model
        if m.m == 1:
            return d.equivalent_matrix(m.A, m.B, self.G, self.gamma)
        _, inv = _core.loop_surface(m.B2, self.G)
        return m.A - m.B2 @ (inv @ (self.G @ m.A - np.diag(self.gamma) @ self.G))

    def report(self) -> d.DesignReport:
        """Theorem 1 and Conditions 1-2 for this design (see :func:`obdsmc.design_report`); the boundary-layer
        law only, as :meth:`equivalent_matrix`."""
        _scenario.require_boundary_layer(self, "report")
        return d.design_report(self.model.A, self.model.B, self.G, self.gamma)

    def observer_eigenvalues(self) -> C128:
        """``eig(A - H C)``, sorted."""
        m = self.model
        return cast(C128, np.sort_complex(np.linalg.eigvals(m.A - self.H.reshape(m.n, -1) @ m.C2)))


def _gain_matrix(x: Any, name: str, n: int, k: int, *, rows: bool) -> F64:
    """``G`` (``rows``: ``(m, n)``, one row per input) or ``H`` (``(n, p)``, one column per output), finite and
    C-contiguous; with one input (output) a vector of length ``n``, given as ``(n,)``, ``(1, n)`` or ``(n, 1)``."""
    arr = v.array(x, name)
    if k == 1 and (arr.ndim == 1 or (arr.ndim == 2 and arr.shape[0 if rows else 1] == 1)):
        return v.vector(arr.reshape(-1), name, n)
    want = (k, n) if rows else (n, k)
    if arr.shape != want:
        what, per = ("(m, n)", "one row per input") if rows else ("(n, p)", "one column per output")
        one = f"; a vector of length {n} for one {'input' if rows else 'output'}" if k == 1 else ""
        flip = f"; {name}.T has that shape" if arr.ndim == 2 and arr.shape[::-1] == want else ""
        raise ShapeError(f"{name}: must have shape {what} = {want} ({per}{one}), got {arr.shape}{flip}")
    return np.ascontiguousarray(v.finite(arr, name))


def _per_input(x: Any, name: str, m: int) -> tuple[list[Any], list[str]]:
    """A per-input gain (``K``, ``phi``) as ``m`` values, unchecked (``_validate.gains`` checks each), and the
    name of each in messages: a number (or, for one input, a single value in a sequence) is every input's and
    keeps its name; a vector of ``m`` values names entry ``i`` as ``name[i]``."""
    if np.ndim(x) == 0 and not isinstance(x, np.ma.MaskedArray):
        return [x] * m, [name] * m
    arr = v.array(x, name)
    if arr.ndim == 0 or (m == 1 and arr.shape == (1,)):
        return [arr.reshape(()).item()] * m, [name] * m
    if arr.shape != (m,):
        raise ShapeError(f"{name}: must be a number or have one value per input (m = {m}), got shape {np.shape(x)}")
    return list(arr), [f"{name}[{i}]" for i in range(m)]


#: The switching laws a :class:`Controller` runs.
LAWS = ("boundary_layer", "gao", "su", "bartoszewicz", "implicit", "super_twisting")


def _law_parameters(law: Any, q: Any, epsilon: Any, m: Model) -> tuple[F64 | None, F64 | None]:
    """The reaching law's ``q`` and ``epsilon`` as ``m`` values each, checked as the core checks ``q Ts`` and
    ``epsilon Ts`` (``validate::reaching_law``); ``(None, None)`` for the boundary-layer law."""
    if not isinstance(law, str) or law not in LAWS:
        raise ParameterError(f"law: must be one of {', '.join(map(repr, LAWS))}, got {law!r}")
    if law != "gao":
        for name, val in (("q", q), ("epsilon", epsilon)):
            if val is not None:
                what = "the boundary-layer law" if law == "boundary_layer" else f"law={law!r}"
                raise ParameterError(f"{name}: is a parameter of the reaching law (law='gao'), not of {what}")
        return None, None
    out = []
    for name, val in (("q", q), ("epsilon", epsilon)):
        if val is None:
            raise ParameterError(f"{name}: law='gao' needs it (one number, or one per input)")
        vals, names = _per_input(val, name, m.m)
        arr = np.array([v.scalar(x, nm) for x, nm in zip(vals, names)])
        out.append(arr)
        for x, nm in zip(arr * m.Ts, names):
            if name == "q" and not 0.0 < x < 1.0:
                raise ParameterError(f"{nm}: the reaching law needs 0 < q Ts < 1, got q Ts = {x}")
            if name == "epsilon" and not (np.isfinite(x) and x > 0.0):
                raise ParameterError(f"{nm}: the reaching law needs a finite epsilon Ts > 0, got epsilon Ts = {x}")
    return out[0], out[1]


def _bartoszewicz_parameters(law: str, lower: Any, upper: Any, steps: Any,
                             m: Model) -> tuple[F64 | None, F64 | None, int | None]:
    """Bartoszewicz's ``d_lower``, ``d_upper`` (``m`` values each) and ``reaching_steps``, checked as the core
    checks them (``Law::validate_for``); ``(None, None, None)`` for another law, which must not be given them."""
    given = (("d_lower", lower), ("d_upper", upper), ("reaching_steps", steps))
    if law != "bartoszewicz":
        for name, val in given:
            if val is not None:
                raise ParameterError(f"{name}: is a parameter of Bartoszewicz's law (law='bartoszewicz'), not of "
                                     f"law={law!r}")
        return None, None, None
    out = []
    for name, val in given[:2]:
        if val is None:
            raise ParameterError(f"{name}: law='bartoszewicz' needs it (one number, or one per input)")
        vals, names = _per_input(val, name, m.m)
        out.append((np.array([v.scalar(x, nm) for x, nm in zip(vals, names)]), names))
    (lo, lo_names), (hi, hi_names) = out
    for i in range(m.m):
        if not np.isfinite(lo[i]):
            raise ParameterError(f"{lo_names[i]}: must be finite, got {lo[i]}")
        if not (np.isfinite(hi[i]) and hi[i] >= lo[i]):
            raise ParameterError(f"{hi_names[i]}: must be finite and at least d_lower = {lo[i]}, got {hi[i]}")
    if steps is None:
        raise ParameterError("reaching_steps: law='bartoszewicz' needs it (an integer >= 1)")
    if isinstance(steps, (bool, np.bool_)) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ParameterError(f"reaching_steps: must be an integer >= 1, got {steps!r}")
    return lo, hi, int(steps)


def _super_twisting_parameters(law: str, k1: Any, k2: Any, m: Model) -> tuple[F64 | None, F64 | None]:
    """The super-twisting gains ``k1`` and ``k2`` as ``m`` values each, checked as the core checks ``k1 Ts`` and
    ``k2 Ts²`` (``validate::super_twisting_law``); ``(None, None)`` for another law, which must not be given
    them."""
    if law != "super_twisting":
        for name, val in (("k1", k1), ("k2", k2)):
            if val is not None:
                raise ParameterError(f"{name}: is a parameter of the super-twisting law (law='super_twisting'), not "
                                     f"of law={law!r}")
        return None, None
    out = []
    for name, val, power, unit in (("k1", k1, 1, "k1 Ts"), ("k2", k2, 2, "k2 Ts²")):
        if val is None:
            raise ParameterError(f"{name}: law='super_twisting' needs it (one number, or one per input)")
        vals, names = _per_input(val, name, m.m)
        arr = np.array([v.scalar(x, nm) for x, nm in zip(vals, names)])
        for x, nm in zip(arr, names):
            scaled = x * m.Ts**power
            if not (np.isfinite(scaled) and scaled > 0.0):
                raise ParameterError(f"{nm}: the super-twisting law needs a finite {unit} > 0, got {unit} = "
                                     f"{scaled}")
        out.append(arr)
    return out[0], out[1]


def sliding_gains(disturbance_bound: float, Ts: float, epsilon: float) -> tuple[float, float]:
    """Sliding gain and the thinnest boundary layer from a disturbance bound, (3.4)-(3.5).

    ``K = gamma_d + 2 Ts epsilon`` and ``phi = gamma_d + Ts epsilon`` (the smallest ``phi`` (3.5) allows), where
    ``gamma_d`` bounds the disturbance (not the eigenvalue ``gamma = 1 - K/phi`` of Theorem 1).

    Parameters
    ----------
    disturbance_bound : float
        ``gamma_d >= 0``.
    Ts : float
        Sampling period ``Delta t > 0``.
    epsilon : float
        The arbitrary positive margin of (3.4).

    Returns
    -------
    K, phi : float

    Raises
    ------
    ParameterError
        A negative bound, a non-positive ``Ts`` or ``epsilon``, or ``phi = 0``.

    Examples
    --------
    >>> import obdsmc
    >>> K, phi = obdsmc.sliding_gains(0.2, 0.02, 2.5)
    >>> round(K, 12), round(phi, 12)
    (0.3, 0.25)
    """
    g = v.scalar(disturbance_bound, "disturbance_bound")
    ts = v.scalar(Ts, "Ts")
    eps = v.scalar(epsilon, "epsilon")
    if g < 0:
        raise ParameterError(f"disturbance_bound: must be non-negative, got {g}")
    if ts <= 0:
        raise ParameterError(f"Ts: the sampling period must be positive, got {ts}")
    if eps <= 0:
        raise ParameterError(f"epsilon: must be positive, got {eps}")
    K, phi = g + 2 * ts * eps, g + ts * eps
    try:  # the check every entry point of (K, phi) uses
        v.gains(K, phi)
    except ParameterError as exc:
        raise ParameterError(f"epsilon: K = {K} and phi = {phi} are not usable (the product Ts * epsilon or the sum "
                             f"underflowed or overflowed): {exc}") from None
    return K, phi


@dataclass(frozen=True)
class Trajectory:
    """A simulated run: one row per sample ``k = 0, ..., len - 1``.

    Attributes
    ----------
    t : ndarray, shape (len,)
        ``k Ts``.
    x : ndarray, shape (len, n_p)
        True plant state.
    xh : ndarray, shape (len, n)
        Observer estimate ``xh(k)``.
    xd : ndarray, shape (len, n)
        Desired state.
    u : ndarray, shape (len,) or (len, m)
        Control (after the actuator limit, if any); ``(len, m)`` for ``m > 1`` inputs.
    s : ndarray, shape (len,) or (len, m)
        Sliding variable(s).
    y : ndarray, shape (len,) or (len, p)
        Measurement (with noise); ``(len, p)`` for ``p > 1`` outputs.
    diverged : bool
        The state left the divergence bound (or became non-finite).
    diverged_at : int or None
        The sample whose step did so; the arrays hold the samples before it.
    controller : Controller
    plant : Model
    xd_full : ndarray, shape (N + 1, n)
        The desired states as given (``xd`` holds the recorded samples only; ``xd_full[N]`` is the final desired
        state that :func:`obdsmc.metrics` measures settling and overshoot against).
    """

    t: F64
    x: F64
    xh: F64
    xd: F64
    u: F64
    s: F64
    y: F64
    diverged: bool
    diverged_at: int | None
    controller: Controller
    plant: Model
    xd_full: F64

    @property
    def y_desired(self) -> F64:
        """The desired output ``C xd(k)`` of the design model (``(len, p)`` for ``p > 1`` outputs)."""
        return self.xd @ self.controller.model.C.T

    @property
    def y_estimate(self) -> F64:
        """The output estimate ``C xh(k)``."""
        return self.xh @ self.controller.model.C.T

    def plot(self, title: str | None = None, *, fig: Figure | None = None) -> Figure:
        """Desired and actual states, output, control input and sliding variable (the counterpart of the
        thesis's Figures 4.3-4.7); returns the matplotlib ``Figure`` (see :func:`obdsmc.plots.plot_trajectory`;
        ``fig`` draws into a given figure or subfigure)."""
        return plot_trajectory(self, title=title, fig=fig)

    def __repr__(self) -> str:
        m = self.controller.model
        status = f"diverged at step {self.diverged_at}" if self.diverged else "bounded"
        plant = "" if self.plant is m else f", plant {self.plant.name or 'unnamed'} (n={self.plant.n})"
        return (f"Trajectory({len(self.t)} samples, t = 0 .. {self.t[-1] if len(self.t) else 0:g} s, "
                f"model {m.name or 'unnamed'} (n={m.n}){plant}; {status}; "
                f"max |e| {np.max(np.abs(self.y - self.y_desired), initial=0.0):.3g}, "
                f"max |u| {np.max(np.abs(self.u), initial=0.0):.3g})")

    def _channels(self) -> tuple[list[str], list[str], list[str]]:
        """The column suffixes of the outputs, the inputs and the sliding variables: ``[""]`` for one channel (the
        column is ``y``), else ``"[name]"`` from the model's ``output_names`` / ``input_names`` or ``"[i]"``."""
        m = self.controller.model

        def suffixes(count: int, names: tuple[str, ...] | None) -> list[str]:
            if count == 1:
                return [""]
            return [f"[{names[i] if names is not None else i}]" for i in range(count)]

        return suffixes(m.p, m.output_names), suffixes(m.m, m.input_names), suffixes(m.m, None)

    def _columns(self) -> tuple[dict[str, F64], dict[str, str]]:
        """The columns of :meth:`to_pandas` and :meth:`to_csv`, and the unit of each (``""`` when unknown)."""
        m, p = self.controller.model, self.plant
        outs, ins, slides = self._channels()
        rows = len(self.t)
        cols: dict[str, F64] = {"t": self.t}
        units: dict[str, str | None] = {"t": "s"}
        signals = (("y", self.y, outs, m.output_unit), ("y_desired", self.y_desired, outs, m.output_unit),
                   ("y_estimate", self.y_estimate, outs, m.output_unit),
                   ("e", self.y - self.y_desired, outs, m.output_unit), ("u", self.u, ins, m.input_unit),
                   ("s", self.s, slides, None))
        for key, arr, suffixes, unit in signals:
            arr = np.asarray(arr).reshape(rows, len(suffixes))
            for j, suffix in enumerate(suffixes):
                cols[key + suffix] = arr[:, j]
                units[key + suffix] = unit

        def labels(model: Model, prefix: str) -> list[str]:
            if model.state_names is None:
                return [f"{prefix}{i + 1}" for i in range(model.n)]
            return [f"{prefix}[{name}]" for name in model.state_names]

        for prefix, model, arr in (("x", p, self.x), ("xh", m, self.xh), ("xd", m, self.xd)):
            for i, name in enumerate(labels(model, prefix)):
                cols[name] = arr[:, i]
                units[name] = None if model.state_units is None else model.state_units[i]
        return cols, {k: u or "" for k, u in units.items()}

    def to_pandas(self) -> Any:  # a pandas.DataFrame (pandas is optional and ships no type information)
        """The run as a ``pandas.DataFrame``, one row per sample ``k = 0 .. N-1`` (the index, named ``k``), one
        column per channel.

        Columns: ``t`` (s); the outputs ``y``, the desired outputs ``y_desired`` (``C xd``), the output estimates
        ``y_estimate`` (``C xh``) and the output errors ``e`` (``y - C xd``); the controls ``u`` and the sliding
        variables ``s``; then the plant state ``x1 .. x_np``, the estimate ``xh1 ..`` and the desired state
        ``xd1 ..`` — named ``x[name]``, ``xh[name]``, ``xd[name]`` when the model has ``state_names``.

        One output (input) is one column named as above. With ``p > 1`` outputs each output signal has a column
        per output, ``y[name]``, ``y_desired[name]``, ``y_estimate[name]``, ``e[name]`` after the design model's
        ``output_names`` (``y[0] .. y[p-1]``, counted from 0 as the arrays' columns, without them); with ``m > 1``
        inputs, ``u[name]`` after its ``input_names`` (``u[0] ..``) and ``s[0] .. s[m-1]`` (a sliding variable
        is a row of ``G``, not an input, so it is numbered). The state columns keep the thesis's numbering from 1
        (``x1``). The units the models carry are in ``df.attrs["units"]`` (``output_unit`` for every output
        column, ``input_unit`` for every input).

        The rows are the samples at which the loop measured and acted: ``x(k), y(k), u(k)`` for ``k < N``.
        The state ``x(N)`` the last control leads to is not held (python-control's ``forced_response`` returns
        ``N + 1`` samples, with ``x(N)``); ``xd_full`` holds ``xd(N)``. A diverged run ends at the sample before
        ``diverged_at``.

        Returns
        -------
        pandas.DataFrame
            ``len`` rows and ``1 + 4 p + 2 m + n_p + 2 n`` columns.

        Raises
        ------
        ImportError
            pandas is not installed.

        Examples
        --------
        >>> import numpy as np, obdsmc
        >>> m = obdsmc.Model(np.diag([0.9, 0.8]), np.eye(2), np.eye(2), 0.1, input_names=["pump1", "pump2"])
        >>> ctl = obdsmc.Controller(m, np.eye(2), np.diag([0.5, 0.4]), [0.1, 0.2], 1.0)
        >>> df = obdsmc.simulate(ctl, np.outer(np.minimum(np.arange(51) / 10, 1), [1.0, -2.0])).to_pandas()
        >>> list(df.columns[:3]), list(df.columns[9:13])
        (['t', 'y[0]', 'y[1]'], ['u[pump1]', 'u[pump2]', 's[0]', 's[1]'])
        """
        pd = v.optional("pandas", "to_pandas")
        cols, units = self._columns()
        df = pd.DataFrame(cols, index=pd.RangeIndex(len(self.t), name="k"))
        df.attrs["units"] = units
        return df

    def to_xarray(self) -> Any:  # an xarray.Dataset (xarray is optional)
        """The run as an ``xarray.Dataset`` on the dimension ``t`` (seconds, with ``k`` beside it).

        ``y``, ``y_desired``, ``y_estimate``, ``e`` are on ``t`` for one output and on ``(t, output)`` for
        ``p > 1``; ``u`` on ``t`` or ``(t, input)``; ``s`` on ``t`` or ``(t, sliding)``. The coordinates
        ``output`` and ``input`` are the design model's ``output_names`` / ``input_names`` (else ``0 .. p-1``,
        ``0 .. m-1``), ``sliding`` is ``0 .. m-1``. ``x`` is on ``(t, plant_state)``, ``xh`` and ``xd`` on
        ``(t, state)``, the states named by the models' ``state_names`` (or ``x1 ..``). Units are in each
        variable's ``attrs["units"]`` when the model has them. The samples are those of :meth:`to_pandas`.

        Returns
        -------
        xarray.Dataset

        Raises
        ------
        ImportError
            xarray is not installed.
        """
        xr = v.optional("xarray", "to_xarray")
        m, p = self.controller.model, self.plant
        names: Callable[[Model], list[str]] = lambda model: list(model.state_names or [f"x{i + 1}" for i in range(model.n)])  # noqa: E731
        out_units = {"units": m.output_unit} if m.output_unit else {}
        out_dims = "t" if m.p == 1 else ("t", "output")
        in_dims = "t" if m.m == 1 else ("t", "input")
        data: dict[str, tuple[Any, ...]] = {key: (out_dims, getattr(self, key), out_units)
                                            for key in ("y", "y_desired", "y_estimate")}
        data["e"] = (out_dims, self.y - self.y_desired, out_units)
        data["u"] = (in_dims, self.u, {"units": m.input_unit} if m.input_unit else {})
        data["s"] = ("t" if m.m == 1 else ("t", "sliding"), self.s)
        data["x"] = (("t", "plant_state"), self.x, {"units": list(p.state_units)} if p.state_units else {})
        for key in ("xh", "xd"):
            data[key] = (("t", "state"), getattr(self, key), {"units": list(m.state_units)} if m.state_units else {})
        coords: dict[str, Any] = {"t": ("t", self.t, {"units": "s"}), "k": ("t", np.arange(len(self.t))),
                                  "state": names(m), "plant_state": names(p)}
        if m.p > 1:
            coords["output"] = list(m.output_names) if m.output_names is not None else np.arange(m.p)
        if m.m > 1:
            coords["input"] = list(m.input_names) if m.input_names is not None else np.arange(m.m)
            coords["sliding"] = np.arange(m.m)
        return xr.Dataset(data, coords=coords, attrs={"model": m.name, "plant": p.name, "Ts": m.Ts,
                                                       "diverged_at": -1 if self.diverged_at is None
                                                       else self.diverged_at})

    def to_csv(self, path: str | os.PathLike[str] | IO[str] | None = None) -> str | None:
        """Write :meth:`to_pandas`'s table as CSV, without pandas: a header ``k, t, y, ...`` (the columns of
        :meth:`to_pandas`, one per channel) and one line per sample, floats to 17 significant digits (they read
        back to the same doubles; ``nan``, ``inf``).

        The header is written by the :mod:`csv` module: a name with a comma, a quote or a line break (a model's
        channel or state name) is quoted, so that ``pandas.read_csv`` and ``csv.reader`` read one name per
        column.

        Parameters
        ----------
        path : str, os.PathLike or text file object, optional
            The file to write (created or truncated), or an open text stream (``io.StringIO``, a file opened
            with ``newline=""``) to write to. ``None`` returns the text instead, as pandas does.

        Returns
        -------
        str or None
            The CSV text when ``path`` is ``None``.

        Examples
        --------
        >>> import csv, io, numpy as np, obdsmc
        >>> m = obdsmc.Model(np.diag([0.9, 0.8]), np.eye(2), np.eye(2), 0.1, output_names=["a,1", "b"])
        >>> ctl = obdsmc.Controller(m, np.eye(2), np.diag([0.5, 0.4]), [0.1, 0.2], 1.0)
        >>> tr = obdsmc.simulate(ctl, np.outer(np.minimum(np.arange(51) / 10, 1), [1.0, -2.0]))
        >>> rows = list(csv.reader(io.StringIO(tr.to_csv())))
        >>> rows[0][:4], len(rows) - 1, {len(r) for r in rows}
        (['k', 't', 'y[a,1]', 'y[b]'], 50, {20})
        """
        return write_text(path, self._write_csv)

    def _write_csv(self, f: IO[str]) -> None:
        cols, _units = self._columns()
        data = np.column_stack(list(cols.values())) if len(self.t) else np.zeros((0, len(cols)))
        csv.writer(f, lineterminator="\n").writerow(["k", *cols])
        # Numbers never need quoting: the body is formatted whole.
        np.savetxt(f, np.column_stack([np.arange(len(self.t)), data]), delimiter=",",
                   fmt=["%d"] + ["%.17g"] * data.shape[1])


def require_controller(x: Any, name: str = "controller") -> Controller:
    """``x`` itself if it is a :class:`Controller`; otherwise a ``ParameterError`` naming ``name``."""
    if not isinstance(x, Controller):
        raise ParameterError(f"{name}: must be an obdsmc.Controller, got {type(x).__name__}")
    return x


def simulate(controller: Controller, xd: npt.ArrayLike, *, plant: ModelLike | None = None, observer_delay: int = 0,
             input_delay: int = 0, computation_delay: int = 0, predictor: bool = False,
             x0: npt.ArrayLike | None = None, xh0: npt.ArrayLike | None = None,
             disturbance: npt.ArrayLike | float | None = None, noise: npt.ArrayLike | float | None = None,
             u_max: float | npt.ArrayLike | None = None, seed: int = 0,
             divergence_bound: float = 1e6) -> Trajectory:
    """Run the OBDSMC loop for ``N = len(xd) - 1`` samples.

    At each sample: measurement ``y = Cp x + v``; the observer (3.2) fed with ``u`` and ``y`` delayed by
    ``observer_delay`` extra samples; the sliding variable and the law (3.3) with ``sat`` (3.6); the true plant
    ``x(k+1) = Ap x + Bp (u(k - computation_delay - input_delay) + w)``. Values before ``k = 0`` are zero. The Rust
    core runs the loop with the GIL released.

    The three delays, by where they sit (``d``, ``d_in``, ``d_c``; they combine):

    =============================  ==========================  ==================================================
    keyword                        the plant applies           the observer (3.2) is fed
    =============================  ==========================  ==================================================
    ``observer_delay=d``           ``u(k)``                    ``u(k-1-d)``, ``y(k-1-d)`` (late observer data)
    ``input_delay=d_in``           ``u(k - d_in)``             the computed ``u(k-1)`` (an unseen input delay)
    ``computation_delay=d_c``      ``u(k - d_c)``              the applied ``u(k-1-d_c)`` (a seen, computational
                                                               delay: the estimation error still obeys
                                                               ``e(k) = (A - HC) e(k-1)`` on an exact model)
    =============================  ==========================  ==================================================

    With ``predictor=True`` (the predicting observer) the law sees, instead of the observer's estimate
    ``xh(k)`` of ``x(k - d)``, ``xp(k) = A^d xh(k) + sum_{j<d} A^(d-1-j) B u_c(k-d+j)``: the late estimate
    propagated ``d = observer_delay`` samples with the inputs the observer has been fed since (a
    Smith-predictor-like correction; ``u_c(k) = u(k - d_c)``). ``Trajectory.xh`` is the observer's state.

    Parameters
    ----------
    controller : Controller
    xd : array_like, shape (N + 1, n)
        Desired states of the design model (for instance from :func:`xd_lqr`).
    plant : Model, optional
        The true plant (default: the design model). May have another order.
    observer_delay : int, optional
        Extra samples of delay at the observer input (the thesis's "one sample" is 1).
    input_delay : int, optional
        Samples of unseen delay at the plant input (the observer is fed the computed input).
    computation_delay : int, optional
        Samples of seen (computational) delay at the plant input (the observer is fed the applied input).
    predictor : bool, optional
        The predicting observer (see above); without ``observer_delay`` it changes nothing.
    x0 : array_like, shape (n_p,), optional
        Initial plant state (default zero).
    xh0 : array_like, shape (n,), optional
        Initial estimate (default zero).
    disturbance : float or array_like, shape (N,) or (N, m), optional
        Input disturbance ``w``: given samples (``(N, m)`` for ``m > 1`` inputs), or a standard deviation for
        white Gaussian noise from ``seed`` (every input, drawn input by input).
    noise : float or array_like, shape (N,) or (N, p), optional
        Measurement noise ``v``, likewise (``(N, p)`` for ``p > 1`` outputs).
    u_max : float or array_like, shape (m,), optional
        Actuator limits ``|u_i| <= u_max_i`` (one number for every input, or one per input).
    seed : int, optional
        Seed of the generated noise (the disturbance and the measurement noise use separate streams).
    divergence_bound : float, optional
        A run whose plant or observer state exceeds this in magnitude stops and is flagged ``diverged``.

    Returns
    -------
    Trajectory

    Raises
    ------
    ShapeError, NonFiniteError
        ``xd`` of the wrong width or fewer than 2 rows, signals of the wrong length, non-finite entries.
    ParameterError
        Negative delays, a negative noise level, ``u_max <= 0``, a bad seed.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100])),
    ...                         obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j]), 0.25, 1.0)
    >>> tr = obdsmc.simulate(ctl, obdsmc.xd_lqr(m, 100))
    >>> bool(np.max(np.abs(tr.y - tr.y_desired)) < 1e-9), tr.diverged
    (True, False)
    """
    m = require_controller(controller).model
    p = true_plant(m, plant)
    if isinstance(xd, np.ndarray) and xd.ndim == 2:
        # Before the scenario copies xd (a broadcast view takes no memory until it does): the copy and the
        # trajectory's arrays x, xh, u, s, y, one row per sample.
        v.allocation(8 * xd.shape[0] * (xd.shape[1] + p.n + m.n + 3), "xd",
                     f"the trajectory of {xd.shape[0] - 1:,} samples")
    scenario = _scenario.from_controller(
        controller, xd=xd, plant=p, observer_delay=observer_delay, input_delay=input_delay,
        computation_delay=computation_delay, predictor=predictor, x0=x0, xh0=xh0,
        disturbance=disturbance, noise=noise, u_max=u_max, seed=seed, divergence_bound=divergence_bound)
    rows = cast(F64, scenario["xd"]).shape[0]  # build() sets xd: require_xd
    # The trajectory's arrays: x, xh, u, s, y, one row per sample.
    v.allocation(8 * rows * (p.n + m.n + 3), "xd", f"the trajectory of {rows - 1:,} samples")
    _references.check_reference(m, cast(F64, scenario["xd"]))
    out = _core.simulate(scenario)
    xd = cast(F64, scenario["xd"])
    length = out["u"].shape[0]
    return Trajectory(
        t=np.arange(length) * m.Ts,
        x=out["x"],
        xh=out["xh"],
        xd=xd[:length],
        u=out["u"],
        s=out["s"],
        y=out["y"],
        diverged=out["diverged_at"] is not None,
        diverged_at=out["diverged_at"],
        controller=controller,
        plant=p,
        xd_full=xd,
    )
