"""Chapter 4 of the thesis: the designed controller and the closed loop it runs.

``Model`` is a discrete single-input/single-output plant; ``Controller`` bundles what the thesis designs — the
surface ``G`` (Section 3.5), the observer gain ``H`` (3.2), the sliding gain ``K`` and boundary layer ``phi`` (3.3);
``simulate`` runs the loop of Section 4.2.5 sample by sample in the Rust core (see ``rust/sim/step.rs`` for the
exact order of operations) against a true plant that may differ from the design model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from obdsmc import _core
from obdsmc import _validate as v
from obdsmc import design as d
from obdsmc._core import ParameterError, ShapeError, SurfaceError

__all__ = ["Controller", "Model", "Trajectory", "simulate", "sliding_gains", "xd_lqr"]


def _vec(x, name, n):
    """A finite float64 vector of length ``n`` from a 1-D array or a row/column 2-D one."""
    arr = v._array(x, name)
    if arr.ndim == 2 and 1 in arr.shape:
        arr = arr.reshape(-1)
    if arr.ndim != 1 or arr.shape[0] != n:
        raise ShapeError(f"{name}: must be a vector of length {n}, got shape {np.shape(x)}")
    if not np.all(np.isfinite(arr)):
        i = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise _core.NonFiniteError(f"{name}: entry ({i}, 0) is {arr[i]}; all entries must be finite")
    return np.ascontiguousarray(arr)


class Model:
    """A discrete single-input/single-output plant ``x(k+1) = A x(k) + B u(k)``, ``y(k) = C x(k)``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, 1)
    C : array_like, shape (n,) or (1, n)
    Ts : float
        Sampling period in seconds, positive.
    name : str, optional
        A label for tables and plots.

    Attributes
    ----------
    A, B, C : ndarray
        ``B`` and ``C`` 1-D.
    Ts : float
    n : int
        The order.
    Ac, Bc : ndarray or None
        The continuous-time matrices the model was discretised from, when known.

    Raises
    ------
    ShapeError, NonFiniteError, ParameterError
        Bad shapes, entries or sampling period.
    """

    def __init__(self, A, B, C, Ts, *, name: str = "", Ac=None, Bc=None):
        a = np.ascontiguousarray(v.matrix(A, "A"))
        if a.shape[0] != a.shape[1] or a.size == 0:
            raise ShapeError(f"A: must be square and non-empty, got shape {a.shape}")
        n = a.shape[0]
        if not np.all(np.isfinite(a)):
            i, j = np.argwhere(~np.isfinite(a))[0]
            raise _core.NonFiniteError(f"A: entry ({i}, {j}) is {a[i, j]}; all entries must be finite")
        self.A = a
        self.B = _vec(v.column(B, "B"), "B", n)
        self.C = _vec(v.row(C, "C"), "C", n)
        if not np.any(self.B):
            raise ShapeError("B: is zero; the input reaches no state")
        ts = v.scalar(Ts, "Ts")
        if ts <= 0:
            raise ParameterError(f"Ts: the sampling period must be positive, got {ts}")
        self.Ts = ts
        self.n = n
        self.name = name
        self.Ac = None if Ac is None else np.asarray(Ac, dtype=float)
        self.Bc = None if Bc is None else np.asarray(Bc, dtype=float)

    def __repr__(self) -> str:
        return f"Model({self.name or 'unnamed'}, n={self.n}, Ts={self.Ts})"


@dataclass(frozen=True)
class Controller:
    """An OBDSMC design: the model it is designed on, surface, observer gain, sliding gain and boundary layer.

    Parameters
    ----------
    model : Model
        The design model (used by the observer and the law).
    G : array_like, shape (n,)
        Sliding surface, ``s = G (xd - xh)``.
    H : array_like, shape (n,)
        Observer gain of (3.2).
    K : float
        Sliding gain of (3.3), ``K >= 0``.
    phi : float
        Boundary-layer thickness of (3.6), ``phi > 0``.

    Attributes
    ----------
    gamma : float
        ``1 - K/phi``, the eigenvalue Theorem 1 adds to ``A_eq``.

    Raises
    ------
    ShapeError, NonFiniteError
        ``G`` or ``H`` of the wrong length or with non-finite entries.
    ParameterError
        ``phi <= 0`` or ``K < 0``.
    SurfaceError
        ``G B = 0``.
    """

    model: Model
    G: np.ndarray
    H: np.ndarray
    K: float
    phi: float
    gamma: float = field(init=False)

    def __post_init__(self):
        if not isinstance(self.model, Model):
            raise ParameterError(f"model: must be an obdsmc.Model, got {type(self.model).__name__}")
        n = self.model.n
        object.__setattr__(self, "G", _vec(v.row(self.G, "G"), "G", n))
        object.__setattr__(self, "H", _vec(v.column(self.H, "H"), "H", n))
        k = v.scalar(self.K, "K")
        phi = v.scalar(self.phi, "phi")
        if phi <= 0:
            raise ParameterError(f"phi: the boundary-layer thickness must be positive, got {phi}")
        if k < 0:
            raise ParameterError(f"K: the sliding gain must be non-negative, got {k}")
        gb = float(self.G @ self.model.B)
        if not abs(gb) > 1e-12 * np.linalg.norm(self.G) * np.linalg.norm(self.model.B):
            raise SurfaceError(f"sliding surface G: G B = {gb:.6e} is zero to working precision; the control law "
                               "(3.3) divides by G B")
        object.__setattr__(self, "K", k)
        object.__setattr__(self, "phi", phi)
        object.__setattr__(self, "gamma", 1.0 - k / phi)

    def _core_design(self):
        """The tuple ``(A, B, C, H, G, K, phi)`` the Rust loop functions take."""
        m = self.model
        return (m.A, m.B, m.C, self.H, self.G, self.K, self.phi)

    def equivalent_matrix(self) -> np.ndarray:
        """``A_eq`` (3.12) of this design."""
        return d.equivalent_matrix(self.model.A, self.model.B, self.G, self.gamma)

    def report(self) -> d.DesignReport:
        """Theorem 1 and Conditions 1-2 for this design (see :func:`obdsmc.design_report`)."""
        return d.design_report(self.model.A, self.model.B, self.G, self.gamma)

    def observer_eigenvalues(self) -> np.ndarray:
        """``eig(A - H C)``, sorted."""
        m = self.model
        return np.sort_complex(np.linalg.eigvals(m.A - np.outer(self.H, m.C)))


def sliding_gains(disturbance_bound, Ts, epsilon):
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
    if not (np.isfinite(K) and np.isfinite(phi) and phi > 0):
        raise ParameterError(f"epsilon: K = {K} and phi = {phi} are not usable (phi must be positive and finite; "
                             "the product Ts * epsilon underflowed or overflowed)")
    return K, phi


def _settling_time(y, Ts, final=1.0, band=0.02):
    """2 % settling time of a step response towards ``final`` (the time after which it stays in the band)."""
    outside = np.flatnonzero(np.abs(y - final) > band * abs(final))
    return 0.0 if outside.size == 0 else (outside[-1] + 1) * Ts


def _lqr_step(model, steps, rho, reference):
    Q = rho * np.outer(model.C, model.C) + 1e-9 * rho * np.eye(model.n)
    K, _, _ = d.dlqr(model.A, model.B, Q, 1.0)
    K = K[0]
    Acl = model.A - np.outer(model.B, K)
    dc = model.C @ np.linalg.solve(np.eye(model.n) - Acl, model.B)
    Nr = reference / dc
    x = np.zeros((steps + 1, model.n))
    for k in range(steps):
        x[k + 1] = Acl @ x[k] + model.B * Nr
    return x


def xd_lqr(model, steps, *, settling_time=1.0, rho=None, reference=1.0):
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
    if not isinstance(model, Model):
        raise ParameterError(f"model: must be an obdsmc.Model, got {type(model).__name__}")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ParameterError(f"steps: must be a positive integer, got {steps!r}")
    r = v.scalar(reference, "reference")
    if rho is not None:
        rho = v.scalar(rho, "rho")
        if rho <= 0:
            raise ParameterError(f"rho: must be positive, got {rho}")
        return _lqr_step(model, int(steps), rho, r)
    ts_req = v.scalar(settling_time, "settling_time")
    if ts_req <= 0:
        raise ParameterError(f"settling_time: must be positive, got {ts_req}")
    # Settle over a horizon long enough to see the final value, then bisect on log(rho).
    horizon = max(int(steps), int(np.ceil(4 * ts_req / model.Ts)) + 10)
    if horizon > 20_000:
        raise ParameterError(f"settling_time: {ts_req} s is {ts_req / model.Ts:.0f} samples; at most 5000 samples "
                             "are supported")

    def settle(log_rho):
        x = _lqr_step(model, horizon, 10.0**log_rho, 1.0)
        return _settling_time(x @ model.C, model.Ts)

    lo, hi = -8.0, 14.0
    t_lo, t_hi = settle(lo), settle(hi)
    if not (t_hi <= ts_req <= t_lo):
        raise ParameterError(
            f"settling_time: {ts_req} s is not reached by any output weight rho in [1e-8, 1e14] on this model "
            f"(settling times from {t_hi:.3g} s to {t_lo:.3g} s over a {horizon * model.Ts:.3g} s horizon)"
        )
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if settle(mid) > ts_req:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-6:
            break
    return _lqr_step(model, int(steps), 10.0**hi, r)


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
    u : ndarray, shape (len,)
        Control (after the actuator limit, if any).
    s : ndarray, shape (len,)
        Sliding variable.
    y : ndarray, shape (len,)
        Measurement (with noise).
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

    t: np.ndarray
    x: np.ndarray
    xh: np.ndarray
    xd: np.ndarray
    u: np.ndarray
    s: np.ndarray
    y: np.ndarray
    diverged: bool
    diverged_at: int | None
    controller: Controller
    plant: Model
    xd_full: np.ndarray

    @property
    def y_desired(self) -> np.ndarray:
        """The desired output ``C xd(k)`` of the design model."""
        return self.xd @ self.controller.model.C

    @property
    def y_estimate(self) -> np.ndarray:
        """The output estimate ``C xh(k)``."""
        return self.xh @ self.controller.model.C

    def plot(self, title=None):
        """Desired and actual states, output, control input and sliding variable (the counterpart of the
        thesis's Figures 4.3-4.7); returns the matplotlib ``Figure`` (see :func:`obdsmc.plots.plot_trajectory`)."""
        from obdsmc.plots import plot_trajectory

        return plot_trajectory(self, title=title)


def _signal(x, name, steps):
    """An exogenous signal: None, a number (white-noise standard deviation) or one value per sample."""
    if x is None:
        return None, None
    if np.ndim(x) == 0:
        std = v.scalar(x, name)
        if std < 0:
            raise ParameterError(f"{name}: a noise level must be non-negative, got {std}")
        return None, std
    arr = np.ascontiguousarray(v._array(x, name))
    if arr.ndim != 1 or arr.shape[0] != steps:
        raise ShapeError(f"{name}: must have one value per sample ({steps}), got shape {arr.shape}")
    return arr, None


def _seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64:
        raise ParameterError(f"seed: must be an integer in [0, 2**64), got {seed!r}")
    return int(seed)


#: The longest delay accepted, in samples (the Rust core's limit).
MAX_DELAY = 100_000


def _delay(x, name):
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < 0:
        raise ParameterError(f"{name}: must be a non-negative whole number of samples, got {x!r}")
    if x > MAX_DELAY:
        raise ParameterError(f"{name}: must be at most {MAX_DELAY} samples, got {x}")
    return int(x)


def _scenario(design, plant=None, **keys):
    """The scenario dict of ``_core`` (issue 9's contract) from the tuples ``(A, B, C, H, G, K, phi)`` and, if the
    true plant is not the design model, ``(A, B, C)``."""
    scenario = dict(zip(("A", "B", "C", "H", "G", "K", "phi"), design))
    if plant is not None:
        scenario.update(zip(("plant_A", "plant_B", "plant_C"), plant))
    return {**scenario, **keys}


def simulate(controller, xd, *, plant=None, observer_delay=0, input_delay=0, x0=None, xh0=None,
             disturbance=None, noise=None, u_max=None, seed=0, divergence_bound=1e6) -> Trajectory:
    """Run the OBDSMC loop for ``N = len(xd) - 1`` samples.

    At each sample: measurement ``y = Cp x + v``; the observer (3.2) fed with ``u`` and ``y`` delayed by
    ``observer_delay`` extra samples; the sliding variable and the law (3.3) with ``sat`` (3.6); the true plant
    ``x(k+1) = Ap x + Bp (u(k - input_delay) + w)``. Values before ``k = 0`` are zero. The Rust core runs the loop
    with the GIL released.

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
        Samples of delay at the plant input.
    x0 : array_like, shape (n_p,), optional
        Initial plant state (default zero).
    xh0 : array_like, shape (n,), optional
        Initial estimate (default zero).
    disturbance : float or array_like, shape (N,), optional
        Input disturbance ``w``: given samples, or a standard deviation for white Gaussian noise from ``seed``.
    noise : float or array_like, shape (N,), optional
        Measurement noise ``v``, likewise.
    u_max : float, optional
        Actuator limit ``|u| <= u_max``.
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
    if not isinstance(controller, Controller):
        raise ParameterError(f"controller: must be an obdsmc.Controller, got {type(controller).__name__}")
    m = controller.model
    p = m if plant is None else plant
    if not isinstance(p, Model):
        raise ParameterError(f"plant: must be an obdsmc.Model, got {type(p).__name__}")
    if not np.isclose(p.Ts, m.Ts, rtol=1e-12, atol=0):
        raise ParameterError(f"plant: its sampling period {p.Ts} differs from the design model's {m.Ts}")
    xd = np.ascontiguousarray(v.matrix(xd, "xd"))
    if xd.shape[1] != m.n:
        raise ShapeError(f"xd: must have one column per state of the design model ({m.n}), got shape {xd.shape}")
    if xd.shape[0] < 2:
        raise ShapeError(f"xd: needs at least 2 rows (N + 1 rows for N samples), got {xd.shape[0]}")
    steps = xd.shape[0] - 1
    od = _delay(observer_delay, "observer_delay")
    idl = _delay(input_delay, "input_delay")
    x0 = np.zeros(p.n) if x0 is None else _vec(x0, "x0", p.n)
    xh0 = np.zeros(m.n) if xh0 is None else _vec(xh0, "xh0", m.n)
    w, w_std = _signal(disturbance, "disturbance", steps)
    nz, nz_std = _signal(noise, "noise", steps)
    umax = None if u_max is None else v.scalar(u_max, "u_max")
    bound = v.scalar(divergence_bound, "divergence_bound")
    seed = _seed(seed)
    out = _core.simulate(_scenario(controller._core_design(), (p.A, p.B, p.C), xd=xd, x0=x0, xh0=xh0,
                                   observer_delay=od, input_delay=idl, u_max=umax, divergence_bound=bound,
                                   disturbance=w, disturbance_std=w_std, noise=nz, noise_std=nz_std, seed=seed))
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
