"""Chapter 4 of the thesis: the designed controller and the closed loop it runs.

``Model`` is a discrete single-input/single-output plant; ``Controller`` bundles what the thesis designs — the
surface ``G`` (Section 3.5), the observer gain ``H`` (3.2), the sliding gain ``K`` and boundary layer ``phi`` (3.3);
``simulate`` runs the loop of Section 4.2.5 sample by sample in the Rust core (see ``rust/sim/step.rs`` for the
exact order of operations) against a true plant that may differ from the design model.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, cast

import numpy as np
import numpy.typing as npt

from obdsmc import _core, _scenario
from obdsmc import reference as _reference
from obdsmc import _validate as v
from obdsmc import design as d
from obdsmc._core import ParameterError, ShapeError
from obdsmc._validate import MAX_DELAY  # noqa: F401  (obdsmc.control.MAX_DELAY, as before)
from obdsmc.reference import MAX_SETTLING_HORIZON  # noqa: F401  (obdsmc.control.MAX_SETTLING_HORIZON)
from obdsmc.plots import plot_trajectory
from obdsmc._typing import C128, F64
from obdsmc.system import Model, ModelLike, io_matrix, require_model, true_plant

if TYPE_CHECKING:
    import os

    from matplotlib.figure import Figure

__all__ = ["Controller", "Model", "Trajectory", "simulate", "sliding_gains", "xd_lqr"]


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

    Attributes
    ----------
    gamma : float or ndarray, shape (m,)
        ``1 - K/phi``, the eigenvalue Theorem 1 adds to ``A_eq`` (one per input for ``m > 1``).

    Raises
    ------
    ShapeError, NonFiniteError
        ``G`` or ``H`` of the wrong length or with non-finite entries.
    ParameterError
        ``phi <= 0`` or ``K < 0``.
    SurfaceError
        ``G B = 0`` (singular or ill-conditioned for ``m > 1``, with its smallest singular value).
    """

    model: Model  # a discrete python-control / scipy.signal system is converted to its Model
    G: F64
    H: F64
    K: float
    phi: float
    gamma: float = field(init=False)

    def __post_init__(self) -> None:
        m = require_model(self.model)
        object.__setattr__(self, "model", m)  # a python-control / scipy.signal system becomes its Model
        if m.m > 1 or m.p > 1:
            self._init_mimo(m)
            return
        for name in ("K", "phi"):  # one input: a length-1 sequence is its number
            val = getattr(self, name)
            if (not np.isscalar(val) and not isinstance(val, np.ma.MaskedArray) and np.size(val) == 1
                    and np.ndim(val) == 1):
                object.__setattr__(self, name, np.asarray(val).reshape(()).item())
        object.__setattr__(self, "G", v.vector(v.row(self.G, "G"), "G", m.n))
        object.__setattr__(self, "H", v.vector(v.column(self.H, "H"), "H", m.n))
        # K >= 0, phi > 0 with a finite reciprocal, gamma finite: the one check of every entry point (the core's).
        k, phi, gamma = v.gains(self.K, self.phi)
        v.surface_scale(self.G, m.B)
        # G B != 0 is the core's check (SurfaceError "sliding surface G: G B = ... is zero to working precision").
        _core.sliding_matrix(m.A, m.B.reshape(-1, 1), self.G.reshape(1, -1))
        object.__setattr__(self, "K", k)
        object.__setattr__(self, "phi", phi)
        object.__setattr__(self, "gamma", gamma)

    def _init_mimo(self, m: Model) -> None:
        """The checks of a design with ``m`` inputs and ``p`` outputs: shapes, per-input gains, ``G B``."""
        G = io_matrix(self.G, "G", m.n, column=False)
        if G.reshape(-1, m.n).shape[0] != m.m:
            raise ShapeError(f"G: must have shape (m, n) = ({m.m}, {m.n}) (one row per input), got {np.shape(self.G)}")
        H = io_matrix(self.H, "H", m.n, column=True)
        if H.reshape(m.n, -1).shape[1] != m.p:
            raise ShapeError(f"H: must have shape (n, p) = ({m.n}, {m.p}) (one column per output), got "
                             f"{np.shape(self.H)}")
        k = np.broadcast_to(np.asarray(v.per_input(self.K, "K", m.m), dtype=float), (m.m,)).copy()
        phi = np.broadcast_to(np.asarray(v.per_input(self.phi, "phi", m.m), dtype=float), (m.m,)).copy()
        gamma = np.empty(m.m)
        for i in range(m.m):
            k[i], phi[i], gamma[i] = v.gains(k[i], phi[i], f"K[{i}]", f"phi[{i}]")
        # G B nonsingular and well conditioned: the core's check (SurfaceError naming sigma_min and cond).
        _core.loop_surface(m.B2, G.reshape(m.m, m.n))
        for name, val in (("G", G), ("H", H), ("K", k if m.m > 1 else float(k[0])),
                          ("phi", phi if m.m > 1 else float(phi[0])), ("gamma", gamma if m.m > 1 else float(gamma[0]))):
            object.__setattr__(self, name, val)

    def equivalent_matrix(self) -> F64:
        """``A_eq`` (3.12) of this design; for ``m > 1`` inputs ``A - B (G B)^-1 (G A - Gamma G)``,
        ``Gamma = diag(gamma_i)``."""
        m = self.model
        if m.m == 1:
            return d.equivalent_matrix(m.A, m.B, self.G, self.gamma)
        _, inv = _core.loop_surface(m.B2, self.G)
        return m.A - m.B2 @ (inv @ (self.G @ m.A - np.diag(self.gamma) @ self.G))

    def report(self) -> d.DesignReport:
        """Theorem 1 and Conditions 1-2 for this design (see :func:`obdsmc.design_report`)."""
        return d.design_report(self.model.A, self.model.B, self.G, self.gamma)

    def observer_eigenvalues(self) -> C128:
        """``eig(A - H C)``, sorted."""
        m = self.model
        return cast(C128, np.sort_complex(np.linalg.eigvals(m.A - self.H.reshape(m.n, -1) @ m.C2)))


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


def xd_lqr(model: ModelLike, steps: int, *, settling_time: float = 1.0, rho: float | None = None,
           reference: float = 1.0) -> F64:
    """Desired states from the Xd-generator of Sections 4.2.2 and 4.3.2.

    The design model under discrete LQ state feedback ``u = -K x + N r`` driven by a step ``r``: the thesis says
    only that the desired output settles "in about 1 s". The weight is ``Q = rho C'C`` (plus ``1e-9 rho I`` so
    that every state is weighted), ``R = 1``, and ``N`` makes the steady-state output equal ``r``. By default
    ``rho`` is found (bisection on ``log rho``) so that the 2 % settling time of the desired output is
    ``settling_time``.

    Parameters
    ----------
    model : Model
        The design model.
    steps : int
        Number of samples ``N``; the result has ``N + 1`` rows (``xd(N)`` is needed for ``Delta xd(N-1)``).
    settling_time : float, optional
        Requested 2 % settling time in seconds (default 1.0); ignored when ``rho`` is given.
    rho : float, optional
        The LQ output weight, to bypass the search.
    reference : float, optional
        Step amplitude (default 1).

    Returns
    -------
    ndarray, shape (steps + 1, n)

    Raises
    ------
    ParameterError
        ``steps < 1``, a non-positive ``settling_time`` or ``rho``, or a settling time no weight reaches.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.flexible_beam()
    >>> xd = obdsmc.xd_lqr(m, 250)
    >>> y = xd @ m.C
    >>> settled = int(np.flatnonzero(np.abs(y - 1) > 0.02)[-1] + 1)   # first sample after which |y - 1| <= 2 %
    >>> xd.shape, settled * m.Ts
    ((251, 4), 1.0)
    """
    model = require_model(model)
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ParameterError(f"steps: must be a positive integer, got {steps!r}")
    v.allocation(8 * (int(steps) + 1) * model.n, "steps", f"{int(steps) + 1:,} x {model.n} desired states")
    r = v.scalar(reference, "reference")
    if rho is not None:
        rho = v.scalar(rho, "rho")
        if rho <= 0:
            raise ParameterError(f"rho: must be positive, got {rho}")
        return _reference.lq_step(model, int(steps), rho, r)
    return _reference.lq_step(model, int(steps), _reference.settling_weight(model, settling_time, int(steps)), r)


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

    def _columns(self) -> tuple[dict[str, F64], dict[str, str]]:
        """The columns of :meth:`to_pandas` and :meth:`to_csv`, and the unit of each (``""`` when unknown)."""
        m, p = self.controller.model, self.plant
        cols = {"t": self.t, "y": self.y, "y_desired": self.y_desired, "y_estimate": self.y_estimate,
                "e": self.y - self.y_desired, "u": self.u, "s": self.s}
        units = {"t": "s", "y": m.output_unit, "y_desired": m.output_unit, "y_estimate": m.output_unit,
                 "e": m.output_unit, "u": m.input_unit, "s": None}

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
        """The run as a ``pandas.DataFrame``, one row per sample ``k = 0 .. N-1`` (the index, named ``k``).

        Columns: ``t`` (s), ``y``, ``y_desired`` (``C xd``), ``y_estimate`` (``C xh``), ``e`` (``y - C xd``),
        ``u``, ``s``, then the plant state ``x1 .. x_np``, the estimate ``xh1 ..`` and the desired state
        ``xd1 ..`` — named ``x[name]``, ``xh[name]``, ``xd[name]`` when the model has ``state_names``. The units
        the models carry are in ``df.attrs["units"]``.

        The rows are the samples at which the loop measured and acted: ``x(k), y(k), u(k)`` for ``k < N``.
        The state ``x(N)`` the last control leads to is not held (python-control's ``forced_response`` returns
        ``N + 1`` samples, with ``x(N)``); ``xd_full`` holds ``xd(N)``. A diverged run ends at the sample before
        ``diverged_at``.

        Returns
        -------
        pandas.DataFrame

        Raises
        ------
        ImportError
            pandas is not installed.
        """
        pd = v.optional("pandas", "to_pandas")
        cols, units = self._columns()
        df = pd.DataFrame(cols, index=pd.RangeIndex(len(self.t), name="k"))
        df.attrs["units"] = units
        return df

    def to_xarray(self) -> Any:  # an xarray.Dataset (xarray is optional)
        """The run as an ``xarray.Dataset`` on the dimension ``t`` (seconds, with ``k`` beside it): ``y``,
        ``y_desired``, ``y_estimate``, ``e``, ``u``, ``s`` on ``t``; ``x`` on ``(t, plant_state)``, ``xh`` and
        ``xd`` on ``(t, state)``, the states named by the models' ``state_names`` (or ``x1 ..``); units in each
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
        data: dict[str, tuple[Any, ...]] = {key: ("t", getattr(self, key), out_units)
                                            for key in ("y", "y_desired", "y_estimate")}
        data["e"] = ("t", self.y - self.y_desired, out_units)
        data["u"] = ("t", self.u, {"units": m.input_unit} if m.input_unit else {})
        data["s"] = ("t", self.s)
        data["x"] = (("t", "plant_state"), self.x, {"units": list(p.state_units)} if p.state_units else {})
        for key in ("xh", "xd"):
            data[key] = (("t", "state"), getattr(self, key), {"units": list(m.state_units)} if m.state_units else {})
        coords = {"t": ("t", self.t, {"units": "s"}), "k": ("t", np.arange(len(self.t))),
                  "state": names(m), "plant_state": names(p)}
        return xr.Dataset(data, coords=coords, attrs={"model": m.name, "plant": p.name, "Ts": m.Ts,
                                                       "diverged_at": -1 if self.diverged_at is None
                                                       else self.diverged_at})

    def to_csv(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`to_pandas`'s table to ``path`` as CSV without pandas: a header ``k, t, y, ...`` and one
        line per sample, floats to 17 significant digits (they read back to the same doubles).

        Parameters
        ----------
        path : str or os.PathLike
            The file to write.
        """
        cols, _units = self._columns()
        data = np.column_stack(list(cols.values())) if len(self.t) else np.zeros((0, len(cols)))
        with open(path, "w", encoding="utf-8", newline="") as f:
            f.write(",".join(["k", *cols]) + "\n")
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
    _reference.check_reference(m, cast(F64, scenario["xd"]))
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
