"""Beyond the thesis: exact local stability of the delayed, mismatched loop inside the boundary layer.

The thesis's Chapter 5 observes that with delays "the stability conditions for OBDSMC systems are not limited to
the location of observer and equivalent matrix eigenvalues inside the unit circle". Inside the boundary layer
(``|s| <= phi``) and in regulation, the whole loop — true plant, observer, delay lines, sliding law — is linear:
``zeta(k+1) = M zeta(k)`` with

    zeta(k) = [x(k); xh(k); u(k-1) ... u(k-Du); y(k-1) ... y(k-d)],   Du = max(d, d_in),

and ``u(k) = L xh(k)``, ``L = G (gamma I - A) / (G B)``. The spectral radius ``rho(M)`` decides local stability
exactly (``rust/analysis/loop_matrix.rs`` has the blocks). Without delay or mismatch,
``eig(M) = eig(A_eq) ∪ eig(A - HC)``: Conditions 1-2 plus a stable observer are then exact; with delay they are not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from obdsmc import _core
from obdsmc._core import ParameterError
from obdsmc.control import Controller, Model, _delay

__all__ = ["DelayMargin", "LoopMatrix", "Stability", "delay_margin", "loop_matrix", "stability"]


def _args(controller, plant):
    if not isinstance(controller, Controller):
        raise ParameterError(f"controller: must be an obdsmc.Controller, got {type(controller).__name__}")
    m = controller.model
    p = m if plant is None else plant
    if not isinstance(p, Model):
        raise ParameterError(f"plant: must be an obdsmc.Model, got {type(p).__name__}")
    return (m.A, m.B, m.C, controller.H, controller.G, controller.K, controller.phi, p.A, p.B, p.C)


@dataclass(frozen=True)
class LoopMatrix:
    """The augmented boundary-layer transition matrix.

    Attributes
    ----------
    matrix : ndarray, shape (n_p + n + Du + d, n_p + n + Du + d)
    layout : dict of str to slice
        ``"plant"`` (``x(k)``), ``"estimate"`` (``xh(k)``), ``"u_line"`` (``u(k-1) ... u(k-Du)``),
        ``"y_line"`` (``y(k-1) ... y(k-d)``).
    observer_delay, input_delay : int
    """

    matrix: np.ndarray
    layout: dict
    observer_delay: int
    input_delay: int


def loop_matrix(controller, *, plant=None, observer_delay=0, input_delay=0) -> LoopMatrix:
    """The closed loop inside the boundary layer, in regulation, as one matrix (see the module docstring).

    Parameters
    ----------
    controller : Controller
    plant : Model, optional
        The true plant (default: the design model); may have another order.
    observer_delay : int, optional
        Samples of delay at the observer input (``d``).
    input_delay : int, optional
        Samples of delay at the plant input (``d_in``).

    Returns
    -------
    LoopMatrix

    Raises
    ------
    ParameterError
        Negative or non-integer delays, a controller or plant of the wrong type.
    ShapeError
        A plant whose matrices do not fit together.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100])),
    ...                         obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j]), 0.25, 1.0)
    >>> lm = obdsmc.loop_matrix(ctl, observer_delay=1)
    >>> lm.matrix.shape, lm.layout["u_line"]
    ((6, 6), slice(4, 5, None))
    """
    od, idl = _delay(observer_delay, "observer_delay"), _delay(input_delay, "input_delay")
    mat, layout = _core.loop_matrix(*_args(controller, plant), od, idl)
    names = ("plant", "estimate", "u_line", "y_line")
    return LoopMatrix(mat, {k: slice(a, b) for k, (a, b) in zip(names, layout)}, od, idl)


@dataclass(frozen=True)
class Stability:
    """Local stability of the loop inside the boundary layer.

    Attributes
    ----------
    eigenvalues : ndarray of complex
        ``eig(M)``, by decreasing modulus.
    rho : float
        Spectral radius.
    stable : bool
        ``rho < 1``.
    dominant : complex
        The eigenvalue of largest modulus.
    dominant_part : str
        ``"A_eq"`` or ``"observer"`` when the dominant eigenvalue is (to 1e-6) one of ``eig(A_eq)`` or
        ``eig(A - HC)``; ``"delay/mismatch"`` when the delay lines or the plant/model mismatch created or moved it.
    nominal_distance : float
        Distance from the dominant eigenvalue to the nearest of ``eig(A_eq) ∪ eig(A - HC)``.
    """

    eigenvalues: np.ndarray
    rho: float
    stable: bool
    dominant: complex
    dominant_part: str
    nominal_distance: float


def stability(controller, *, plant=None, observer_delay=0, input_delay=0) -> Stability:
    """Eigenvalues and spectral radius of :func:`loop_matrix`, and which part of the loop dominates.

    Parameters
    ----------
    controller : Controller
    plant : Model, optional
    observer_delay : int, optional
    input_delay : int, optional

    Returns
    -------
    Stability

    Raises
    ------
    ParameterError, ShapeError
        As :func:`loop_matrix`.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100])),
    ...                         obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j]), 0.25, 1.0)
    >>> s = obdsmc.stability(ctl)
    >>> round(s.rho, 4), s.dominant_part          # eig(A_eq) = 0.9144, 0.75; |observer| = 0.896
    (0.9144, 'A_eq')
    """
    od, idl = _delay(observer_delay, "observer_delay"), _delay(input_delay, "input_delay")
    ev, rho, dom, part, dist = _core.loop_stability(*_args(controller, plant), od, idl)
    return Stability(ev, rho, rho < 1.0, complex(*dom), part, dist)


@dataclass(frozen=True)
class DelayMargin:
    """How much delay the loop tolerates.

    Attributes
    ----------
    kind : str
        ``"observer"`` or ``"input"``.
    margin : int or None
        The largest ``j`` with the loop stable for every delay ``0 ... j``; ``None`` if unstable without delay.
    rho : ndarray, shape (max_delay + 1,)
        ``rho(M)`` for each delay ``0 ... max_delay``.
    """

    kind: str
    margin: int | None
    rho: np.ndarray


def delay_margin(controller, *, plant=None, kind="observer", max_delay=20, other_delay=0) -> DelayMargin:
    """The largest delay, in samples, for which the boundary-layer loop stays stable.

    Parameters
    ----------
    controller : Controller
    plant : Model, optional
    kind : {"observer", "input"}, optional
        Which delay to vary.
    max_delay : int, optional
        The largest delay examined (default 20).
    other_delay : int, optional
        The other delay, held fixed (default 0).

    Returns
    -------
    DelayMargin

    Raises
    ------
    ParameterError
        A bad ``kind`` or delay.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.flexible_beam()
    >>> H = obdsmc.observer_gain(m.A, m.C, [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j])
    >>> manual = obdsmc.Controller(m, obdsmc.place_g(m.A, m.B, [0.5, 0.6, 0.7]), H, 0.3, 1.0)
    >>> obdsmc.delay_margin(manual, max_delay=3).margin     # unstable with one sample of observer delay
    0
    """
    if kind not in ("observer", "input"):
        raise ParameterError(f"kind: must be 'observer' or 'input', got {kind!r}")
    md = _delay(max_delay, "max_delay")
    other = _delay(other_delay, "other_delay")
    rhos = _core.delay_rhos(*_args(controller, plant), kind, md, other)
    unstable = np.flatnonzero(~(rhos < 1.0))
    first = int(unstable[0]) if unstable.size else len(rhos)
    return DelayMargin(kind, first - 1 if first > 0 else None, rhos)
