"""Beyond the thesis: exact local stability of the delayed, mismatched loop inside the boundary layer.

The thesis's Chapter 5 observes that with delays "the stability conditions for OBDSMC systems are not limited to
the location of observer and equivalent matrix eigenvalues inside the unit circle". Inside the boundary layer
(``|s| <= phi``) and in regulation, the whole loop — true plant, observer, delay lines, sliding law — is linear:
``zeta(k+1) = M zeta(k)`` with

    zeta(k) = [x(k); xh(k); u(k-1) ... u(k-Du); y(k-1) ... y(k-d)],   Du = d_c + max(d, d_in),

and ``u(k) = L xh(k)``, ``L = (G B)^-1 (Gamma G - G A)`` (for one input ``G (gamma I - A) / (G B)``). The spectral radius ``rho(M)`` decides local stability
exactly (``rust/analysis/loop_matrix.rs`` has the blocks). Without delay or mismatch,
``eig(M) = eig(A_eq) ∪ eig(A - HC)``: Conditions 1-2 plus a stable observer are then exact; with delay they are not.
"""

from __future__ import annotations

import sys

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

from obdsmc import _core, _scenario
from obdsmc import _validate as v
from obdsmc._core import ParameterError, ShapeError
from obdsmc.control import Controller, require_controller
from obdsmc._typing import C128, F64
from obdsmc.system import Model, ModelLike, io_matrix, require_model

if TYPE_CHECKING:
    from obdsmc._core import Scenario

__all__ = [
    "DelayMargin",
    "LoopMatrix",
    "RobustDesign",
    "Stability",
    "delay_margin",
    "loop_matrix",
    "robust_lqsmc",
    "robust_place_g",
    "stability",
]


#: The most candidates one robust search evaluates (samples x rounds; about a minute), and per round / rounds.
MAX_CANDIDATES = 1_000_000
MAX_SAMPLES = 100_000
MAX_ROUNDS = 100


def _loop(controller: Controller, plant: ModelLike | None, observer_delay: int = 0,
          input_delay: int = 0, computation_delay: int = 0, predictor: bool = False) -> Scenario:
    """The scenario of the loop of ``controller`` inside its band (no reference: the loop is in regulation), as
    ``_scenario.as_loop_law`` maps its law: the boundary-layer law and Su et al.'s law as they are, the implicit
    law with ``phi = K``, Bartoszewicz's law with ``K = phi``; Gao's law refused.

    The delays' limit for a loop matrix (2000 samples) is the core's check, which names the delay.
    """
    ctl = _scenario.as_loop_law(require_controller(controller), "the loop analysis")
    return _scenario.regulation_loop(ctl, plant, observer_delay, input_delay, computation_delay, predictor,
                                     laws=("boundary_layer", "su", "super_twisting"))


@dataclass(frozen=True)
class LoopMatrix:
    """The augmented transition matrix of the loop inside its band.

    Attributes
    ----------
    matrix : ndarray, shape (n_p + n + m Du + p d, n_p + n + m Du + p d)
        ``Du = d_c + max(d, d_in)``; ``m`` inputs, ``p`` outputs (1 and 1 for a single-input plant); ``m`` more
        rows and columns for the memory of Su et al.'s law.
    layout : dict of str to slice
        ``"plant"`` (``x(k)``), ``"estimate"`` (``xh(k)``), ``"u_line"`` (``u(k-1) ... u(k-Du)``, ``m`` entries
        each), ``"y_line"`` (``y(k-1) ... y(k-d)``, ``p`` entries each), and with ``law="su"`` (or
        ``"super_twisting"``, Su et al.'s law inside its band) ``"law"`` (the memory ``r(k-1)``, ``m`` entries:
        the disturbance estimate, an integrator of ``s``).
    observer_delay, input_delay, computation_delay : int
    predictor : bool
    """

    matrix: F64
    layout: dict[str, slice]
    observer_delay: int
    input_delay: int
    computation_delay: int = 0
    predictor: bool = False

    def __repr__(self) -> str:
        size = self.matrix.shape[0]
        extra = (f", computation_delay={self.computation_delay}" if self.computation_delay else "") + (
            ", predictor" if self.predictor else "")
        return (f"LoopMatrix({size}x{size}, observer_delay={self.observer_delay}, input_delay={self.input_delay}"
                f"{extra}; " + ", ".join(f"{k} {s.start}:{s.stop}" for k, s in self.layout.items()) + ")")


def loop_matrix(controller: Controller, *, plant: ModelLike | None = None, observer_delay: int = 0,
                input_delay: int = 0, computation_delay: int = 0, predictor: bool = False) -> LoopMatrix:
    """The closed loop inside the boundary layer, in regulation, as one matrix (see the module docstring).

    The switching law: the boundary-layer law (3.3) inside its layer; the implicit law as that law with
    ``phi = K`` (the same map of ``s``); Bartoszewicz's law as that law with ``K = phi`` (its law from ``k*`` on:
    the equivalent control with ``s``, plus a constant that offsets the loop without moving its spectrum); Su et
    al.'s law with its memory (``u = L_ xp + r(k-1)``, ``r(k) = -(G B)^-1 G xp + r(k-1)``, linear at every ``s``
    without actuator limits; its start ``dh(0) = 0`` is a one-sample transient). Gao's law, whose
    ``eps T sgn(s)`` switches at every sample, is linear in no band and refused.

    The delays and the predictor are those of :func:`obdsmc.simulate`; ``u(k) = L xp(k)`` with ``xp`` the
    predicting observer's estimate when ``predictor`` is set (``rust/analysis/loop_matrix.rs`` has the blocks).

    Parameters
    ----------
    controller : Controller
    plant : Model, optional
        The true plant (default: the design model); may have another order.
    observer_delay : int, optional
        Samples of delay at the observer input (``d``).
    input_delay : int, optional
        Samples of unseen delay at the plant input (``d_in``).
    computation_delay : int, optional
        Samples of seen (computational) delay at the plant input (``d_c``).
    predictor : bool, optional
        The predicting observer.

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
    scenario = _loop(controller, plant, observer_delay, input_delay, computation_delay, predictor)
    mat, layout = _core.loop_matrix(scenario)
    names = ("plant", "estimate", "u_line", "y_line", "law")
    # build() has set the delays to validated integers; the law's part only where the law has a memory.
    return LoopMatrix(mat, {k: slice(a, b) for k, (a, b) in zip(names, layout) if k != "law" or b > a},
                      scenario["observer_delay"], scenario["input_delay"],  # type: ignore[arg-type]
                      scenario["computation_delay"], scenario["predictor"])  # type: ignore[arg-type]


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
        ``eig(A - HC)`` (with ``law="su"``, ``A_eq`` stands for the nominal loop of the estimate and the law's
        memory, ``[A + B L_, B; -(G B)^-1 G, I]``); ``"delay/mismatch"`` when the delay lines or the plant/model mismatch created or moved it.
    nominal_distance : float
        Distance from the dominant eigenvalue to the nearest of ``eig(A_eq) ∪ eig(A - HC)``.
    """

    eigenvalues: C128
    rho: float
    stable: bool
    dominant: complex
    dominant_part: str
    nominal_distance: float

    def __repr__(self) -> str:
        return (f"Stability(rho={self.rho:.6g}, {'stable' if self.stable else 'UNSTABLE'}; dominant "
                f"{self.dominant:.4g} ({self.dominant_part}); {len(self.eigenvalues)} eigenvalues)")


def stability(controller: Controller, *, plant: ModelLike | None = None, observer_delay: int = 0,
              input_delay: int = 0, computation_delay: int = 0, predictor: bool = False) -> Stability:
    """Eigenvalues and spectral radius of :func:`loop_matrix`, and which part of the loop dominates.

    Parameters
    ----------
    controller : Controller
    plant : Model, optional
    observer_delay, input_delay, computation_delay : int, optional
        As for :func:`loop_matrix`.
    predictor : bool, optional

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
    scenario = _loop(controller, plant, observer_delay, input_delay, computation_delay, predictor)
    ev, rho, dom, part, dist = _core.loop_stability(scenario)
    return Stability(ev, rho, rho < 1.0, complex(*dom), part, dist)


#: The largest order of a loop matrix whose eigenvalues the analysis computes (the core's limit): their cost grows
#: like the cube of the order, about 0.1 s at 300 (observer delays up to about 145 samples on the 4-state beam).
MAX_EIGEN_ORDER = 300

#: The work of one piece of a delay-margin scan, in seconds at about 1e9 flop/s: Ctrl-C is seen between pieces.
SCAN_PIECE_SECONDS = 0.2


def _scan_pieces(scenario: Scenario, kind: str, max_delay: int, other: int) -> list[tuple[int, int]]:
    """``(start, stop)`` pieces of the delays ``0 ... max_delay``, each about :data:`SCAN_PIECE_SECONDS` of
    eigenvalue work (``~10 N³`` flops for a loop of order ``N``)."""
    n, n_p = scenario["A"].shape[0], _scenario.plant_order(scenario)
    pieces, start, work = [], 0, 0.0
    for j in range(max_delay + 1):
        od, idl, dc = {"observer": (j, other, 0), "input": (other, j, 0), "computation": (other, 0, j)}[kind]
        work += 10.0 * (n_p + n + dc + max(od, idl) + od) ** 3 / 1e9
        if work >= SCAN_PIECE_SECONDS or j == max_delay:
            pieces.append((start, j + 1))
            start, work = j + 1, 0.0
    return pieces


@dataclass(frozen=True)
class DelayMargin:
    """How much delay the loop tolerates.

    Attributes
    ----------
    kind : str
        ``"observer"``, ``"input"`` or ``"computation"``.
    margin : int or None
        The largest ``j <= max_delay`` with the loop stable for every delay ``0 ... j``; ``None`` if unstable
        without delay. ``max_delay`` itself when no delay examined is unstable (see ``unbounded``).
    rho : ndarray, shape (max_delay + 1,), or None
        ``rho(M)`` for each delay ``0 ... max_delay`` (``method="scan"``); ``None`` when the margin came from the
        frequency response (``method="frequency"``), which computes ``rho`` only at the delays it confirms.
    method : str
        ``"scan"`` (the eigenvalues of the loop matrix at every delay) or ``"frequency"`` (the gain crossings of
        the delay-free loop, confirmed by exact root counts; see :func:`delay_margin`).
    first_unstable : int or None
        The first unstable delay within ``0 ... max_delay`` (``margin + 1``, or ``0``); ``None`` if none is.
    unbounded : bool or None
        ``method="frequency"``: whether the loop is stable for every delay however large (stable without it, and
        no eigenvalue of the loop transfer reaches the unit circle at any frequency: the margin is infinite).
        ``None`` for the scan, which examines ``0 ... max_delay`` only.
    crossings : ndarray, shape (k, 2), or None
        ``method="frequency"``: the gain crossings ``(omega_c, theta_c)`` on ``0 < omega_c < pi`` (rad/sample) —
        an eigenvalue ``exp(j theta_c)`` of the loop transfer on the unit circle; a root of the loop lies on the
        unit circle at the real delays ``(theta_c + 2 pi k) / omega_c``.
    checks : tuple of (int, int, float or None)
        ``method="frequency"``: the exact confirmations ``(delay, roots on or outside the unit circle, rho(M))``,
        ``rho`` where the loop matrix's order is within :data:`MAX_EIGEN_ORDER` (its eigenvalues give the count),
        else ``None`` (the count is the argument principle's).
    """

    kind: str
    margin: int | None
    rho: F64 | None
    method: str = "scan"
    first_unstable: int | None = None
    unbounded: bool | None = None
    crossings: F64 | None = None
    checks: tuple[tuple[int, int, float | None], ...] = ()

    def __repr__(self) -> str:
        if self.margin is None:
            margin = "unstable without delay"
        elif self.unbounded:
            margin = "stable for every delay"
        else:
            margin = f"margin {self.margin}"
        if self.rho is not None:
            return (f"DelayMargin({self.kind} delay: {margin}; rho for 0 .. {len(self.rho) - 1} = "
                    f"{np.array2string(self.rho, precision=4, threshold=8)})")
        crossings = 0 if self.crossings is None else len(self.crossings)
        confirmed = ", ".join(str(c[0]) for c in self.checks[:4])
        return (f"DelayMargin({self.kind} delay: {margin}; frequency response, {crossings} gain crossings; "
                f"confirmed exactly at {confirmed})")


def delay_margin(controller: Controller, *, plant: ModelLike | None = None,
                 kind: Literal["observer", "input", "computation"] = "observer", max_delay: int = 20,
                 other_delay: int = 0, predictor: bool = False, rho: bool | None = None) -> DelayMargin:
    """The largest delay, in samples, for which the boundary-layer loop stays stable.

    Two methods give the same margin; ``rho`` chooses.

    **The exact scan** (``method="scan"``) computes ``rho(M)`` of :func:`loop_matrix` for every delay
    ``0 ... max_delay``: one eigenvalue problem per delay, ``O(max_delay^4)`` in all, bounded by the loop order
    :data:`MAX_EIGEN_ORDER`.

    **The frequency response** (``method="frequency"``) reads the critical delays off the delay-free loop.
    Eliminating the delay lines, the loop's characteristic function is ``det(I - z^-δ L0(z))`` times a factor
    free of the varied delay ``δ``, with the ``m x m`` loop transfer (``F = A - HC``, ``P(z) = C_p (zI - A_p)^-1
    B_p``, ``u = L xh``, the other delays ``d``, ``d_in``, ``d_c`` held)

    - observer delay (both observer inputs late): ``L0 = z^-d_c L (zI - F)^-1 (B + H P z^-d_in)``;
    - computational delay (the control output late): ``L0 = L (zI - F)^-1 (B z^-d + H P z^-(d + d_in))``;
    - unseen input delay (the plant input late): ``L0 = z^-d_c (I - L (zI - F)^-1 B z^-(d + d_c))^-1 L (zI - F)^-1
      H z^-d P``.

    A root crosses the unit circle only where an eigenvalue of ``L0(e^{jω})`` lies on it: at the gain crossings
    ``(ω_c, θ_c)``, which do not depend on ``δ`` (for one channel, ``|L0(e^{jω_c})| = 1``). By the argument
    principle the number of unstable roots at every integer delay is
    ``Z(δ) = Z(0) - Σ_c σ_c floor((θ_c - ω_c δ) / 2π) + J δ`` (``σ_c = ±1`` as ``|λ|`` falls or rises through 1,
    ``J`` the eigenvalues outside the unit circle at the first frequency, the crossings' mirror images on
    ``(π, 2π)`` included), so the first ``δ`` with ``Z(δ) > 0`` is the first unstable delay, whatever its size.
    It is then **confirmed exactly** at that delay and both neighbours (or at ``max_delay`` when none is
    unstable), and at ``0``: by the loop matrix's eigenvalues where its order is within :data:`MAX_EIGEN_ORDER`,
    else by the argument principle on ``det T(e^{jω})``, the ``(n_p + n)``-square characteristic matrix with the
    delays as powers of ``z`` (no lifted matrix). A disagreement raises :class:`~obdsmc.NumericalError`. A loop
    whose loop transfer keeps every eigenvalue inside the unit circle at every frequency (a gain below 1) is
    stable for every delay if it is stable without (``unbounded``). Cost: a frequency grid of ``2^14`` points
    and three root counts of ``O(δ)`` each (a few tenths of a second at ``10^4`` samples on the beam).
    Assumptions: crossings closer together than the grid (finer near the poles of ``L0`` near the unit circle)
    are not resolved, and no root lies exactly on the unit circle at a confirmed delay. The predicting observer
    makes ``L0`` depend on the delay through ``A^δ``: it is covered by the scan only.
    So is Su et al.'s law (``law="su"``), whose memory puts a pole of ``L0`` at ``z = 1``.

    Parameters
    ----------
    controller : Controller
    plant : Model, optional
    kind : {"observer", "input", "computation"}, optional
        Which delay to vary: late observer data, an unseen plant-input delay, or a seen (computational)
        plant-input delay (see :func:`obdsmc.simulate`).
    max_delay : int, optional
        The largest delay examined (default 20), at most ``100000``. The scan needs every loop of it within the
        order ``n_p + n + m (d_c + max(d, d_in)) + p d <= MAX_EIGEN_ORDER`` (300; about ``N^4/8`` flops in all,
        run in pieces that Ctrl-C interrupts).
    other_delay : int, optional
        The other delay, held fixed (default 0): the input delay when ``kind="observer"``, else the observer
        delay.
    predictor : bool, optional
        The predicting observer (the law sees the estimate propagated over the observer delay); scan only.
    rho : bool or None, optional
        ``True``: the exact scan, ``rho`` for every delay (refused beyond its order limit). ``False``: the
        frequency response. ``None`` (default): the scan where its order limit allows it (always with the
        predictor or ``law="su"``), else the frequency response.

    Returns
    -------
    DelayMargin
        ``rho`` is the array of the scan, or ``None`` for the frequency response.

    Raises
    ------
    ParameterError
        A bad ``kind``, ``rho`` or delay, ``max_delay`` over 100000; with the scan (``rho=True``, or the
        predictor) a scan whose largest loop is over the order limit (naming ``max_delay``, or ``other_delay``
        when that alone is); ``predictor`` with ``rho=False``.
    NumericalError
        An exact confirmation that disagrees with the frequency response, or a root on the unit circle there.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.flexible_beam()
    >>> H = obdsmc.observer_gain(m.A, m.C, [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j])
    >>> manual = obdsmc.Controller(m, obdsmc.place_g(m.A, m.B, [0.5, 0.6, 0.7]), H, 0.3, 1.0)
    >>> obdsmc.delay_margin(manual, max_delay=3).margin     # unstable with one sample of observer delay
    0
    >>> fast = obdsmc.delay_margin(manual, max_delay=3, rho=False)    # the same from the frequency response
    >>> fast.margin, fast.method, fast.rho is None
    (0, 'frequency', True)
    >>> dm = obdsmc.delay_margin(manual, kind="input", max_delay=10_000)    # beyond the scan's reach
    >>> dm.method, dm.margin == obdsmc.delay_margin(manual, kind="input", max_delay=30, rho=True).margin
    ('frequency', True)
    """
    if kind not in ("observer", "input", "computation"):
        raise ParameterError(f"kind: must be 'observer', 'input' or 'computation', got {kind!r}")
    if not v.whole(max_delay) or max_delay < 0:
        raise ParameterError(f"max_delay: must be a non-negative whole number of samples, got {max_delay!r}")
    if rho is not None and not isinstance(rho, (bool, np.bool_)):
        raise ParameterError(f"rho: must be True, False or None, got {rho!r}")
    other = v.delay(other_delay, "other_delay")
    scenario = _loop(controller, plant, *((0, other) if kind == "observer" else (other, 0)), predictor=predictor)
    top = min(int(max_delay), sys.maxsize)
    if rho is None:
        rho = bool(predictor) or scenario.get("law") in ("su", "super_twisting") or _scan_fits(scenario, kind, top,
                                                                                               other)
    if rho:
        return _exact_scan(scenario, kind, top, other)
    if bool(predictor):
        raise ParameterError("predictor: the frequency-response margin (rho=False) covers the loop without the "
                             "predicting observer, whose loop transfer depends on the delay through A^d; use the "
                             "exact scan (rho=True)")
    if top > MAX_MARGIN_DELAY:
        raise ParameterError(f"max_delay: must be at most {MAX_MARGIN_DELAY} samples, got {max_delay}")
    margin, first, unbounded, crossings, _cut, checks = _core.delay_margin_frequency(scenario, kind, top)
    return DelayMargin(kind, margin, None, "frequency", first, unbounded, crossings[:, :2].copy(), tuple(checks))


#: The largest ``max_delay`` of :func:`delay_margin` (the delays' limit everywhere).
MAX_MARGIN_DELAY = 100_000


def _scan_fits(scenario: Scenario, kind: str, max_delay: int, other: int) -> bool:
    """Whether every loop of the exact scan ``0 ... max_delay`` is within :data:`MAX_EIGEN_ORDER`."""
    n, n_p = scenario["A"].shape[0], _scenario.plant_order(scenario)
    m = 1 if np.ndim(scenario["B"]) == 1 else int(np.shape(scenario["B"])[1])
    p = 1 if np.ndim(scenario["C"]) == 1 else int(np.shape(scenario["C"])[0])
    od, idl, dc = {"observer": (max_delay, other, 0), "input": (other, max_delay, 0),
                   "computation": (other, 0, max_delay)}[kind]
    memory = m if scenario.get("law") in ("su", "super_twisting") else 0
    return bool(n_p + n + m * (dc + max(od, idl)) + p * od + memory <= MAX_EIGEN_ORDER)


def _exact_scan(scenario: Scenario, kind: str, max_delay: int, other: int) -> DelayMargin:
    """The margin from ``rho(M)`` at every delay ``0 ... max_delay``."""
    # The core refuses a max_delay or other_delay beyond the scan's limit up front, naming it and the largest
    # value it accepts for this loop (an empty range checks without computing; a value beyond the core's integers
    # is checked as the largest of them). The scan then runs in pieces of about SCAN_PIECE_SECONDS, with the GIL
    # released, so Ctrl-C stops it between two pieces.
    _core.delay_rhos(scenario, kind, max_delay, 0, 0)
    rhos = np.concatenate([_core.delay_rhos(scenario, kind, max_delay, start, stop)
                           for start, stop in _scan_pieces(scenario, kind, max_delay, other)])
    unstable = np.flatnonzero(~(rhos < 1.0))
    first = int(unstable[0]) if unstable.size else len(rhos)
    return DelayMargin(kind, first - 1 if first > 0 else None, rhos, "scan",
                       first if unstable.size else None)


@dataclass(frozen=True)
class RobustDesign:
    """The result of :func:`robust_lqsmc` or :func:`robust_place_g`.

    Attributes
    ----------
    controller : Controller
        The best design found (``K = phi (1 - gamma)``).
    rho : float
        Its spectral radius on the delayed loop.
    stable : bool
        ``rho < 1``: whether any stable design was found in the searched family.
    cost : float
        Its tracking cost (ISE of the output error on ``xd``; ``inf`` without ``xd``).
    params : ndarray
        Its parameters: ``log10`` of the diagonal of ``Q`` (or the ``n-m`` poles) and then ``gamma``.
    candidates_params, candidates_rho, candidates_cost : ndarray
        Every candidate evaluated (``rho = inf`` where the design failed): the evidence.
    """

    controller: Controller
    rho: float
    stable: bool
    cost: float
    params: F64
    candidates_params: F64
    candidates_rho: F64
    candidates_cost: F64

    def __repr__(self) -> str:
        c = self.controller
        return (f"RobustDesign(rho={self.rho:.6g}, {'stable' if self.stable else 'not stable'}, cost={self.cost:.4g}; "
                f"G={_one_line(c.G)}, K={_one_line(c.K)}, phi={_one_line(c.phi)}; "
                f"{len(self.candidates_rho)} candidates)")


def _one_line(x: Any) -> str:
    """A number (``.4g``) or an array of any shape (4 significant digits, summarised beyond 12 entries) on one
    line, for the reprs: ``G`` is ``(m, n)`` and ``K``, ``phi`` are ``(m,)`` for ``m > 1`` inputs."""
    if np.ndim(x) == 0:
        return f"{float(x):.4g}"
    text = np.array2string(np.asarray(x), precision=4, threshold=12, edgeitems=2, max_line_width=10**6)
    return " ".join(text.split())


def _range(x: Any, name: str, lo: float = -np.inf, hi: float = np.inf) -> tuple[float, float]:
    """A ``(lo, hi)`` pair of finite numbers with ``lo <= hi`` inside ``[lo, hi]``."""
    try:
        a, b = (float(t) for t in x)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: must be a pair (lo, hi) of numbers, got {x!r}") from None
    if not (np.isfinite(a) and np.isfinite(b) and a <= b):
        raise ParameterError(f"{name}: must be a finite interval lo <= hi, got ({a}, {b})")
    if a < lo or b > hi:
        raise ParameterError(f"{name}: must lie within [{lo}, {hi}], got ({a}, {b})")
    return a, b


def _robust(family: str, model: Model, H: npt.ArrayLike, plant: ModelLike | None, observer_delay: int,
            input_delay: int, phi: float, xd: npt.ArrayLike | None, bounds: list[tuple[float, float]], samples: int,
            rounds: int, seed: int, computation_delay: int = 0, predictor: bool = False) -> RobustDesign:
    H = io_matrix(H, "H", model.n, column=True)
    if H.reshape(model.n, -1).shape[1] != model.p:
        raise ShapeError(f"H: must have shape (n, p) = ({model.n}, {model.p}), got {np.shape(H)}")
    for name, val, top in (("samples", samples, MAX_SAMPLES), ("rounds", rounds, MAX_ROUNDS)):
        if not (v.whole(val) and 1 <= val <= top):
            raise ParameterError(f"{name}: must be an integer from 1 to {top}, got {val!r}")
    if int(samples) * int(rounds) > MAX_CANDIDATES:
        raise ParameterError(f"samples: samples x rounds = {int(samples) * int(rounds)} exceeds {MAX_CANDIDATES} "
                             "candidates")
    search_seed = v.seed(seed)
    phi = v.boundary_layer(phi)  # the check every entry point of phi uses (the core's, word for word)
    # The search replaces the surface and K = phi (1 - gamma) of every candidate: G and K are placeholders. The
    # core checks phi > 0 and the delays' limit, naming them.
    G0 = np.ones(model.n) if model.m == 1 else np.linalg.pinv(model.B2)  # a placeholder with G B = I
    scenario = _scenario.build(model, H=H, G=G0, K=0.0, phi=phi, xd=xd, require_xd=False,
                               plant=plant, observer_delay=observer_delay, input_delay=input_delay,
                               computation_delay=computation_delay, predictor=predictor)
    params, rho, cost, best, G = _core.robust_search(scenario, family, bounds, int(samples),
                                                        int(rounds), search_seed)
    gamma = float(params[best, -1])
    if not np.isfinite(rho[best]):
        raise _core.NumericalError("no candidate design in the searched box could be computed")
    G = G if model.m == 1 else G.reshape(model.m, model.n)
    ctl = Controller(model, G, H, phi * (1.0 - gamma), phi)  # one phi (and K) for every channel
    return RobustDesign(ctl, float(rho[best]), bool(rho[best] < 1.0), float(cost[best]), params[best].copy(),
                        params, rho, cost)


def robust_lqsmc(model: ModelLike, H: npt.ArrayLike, *, plant: ModelLike | None = None, observer_delay: int = 0,
                 input_delay: int = 0, phi: float = 1.0, xd: npt.ArrayLike | None = None,
                 q_range: tuple[float, float] = (1e-2, 1e5), gamma_range: tuple[float, float] = (0.0, 0.95),
                 samples: int = 1000, rounds: int = 4, seed: int = 0, computation_delay: int = 0,
                 predictor: bool = False) -> RobustDesign:
    """Search the LQ weights and ``gamma`` for the ``lqsmc`` surface that minimises ``rho`` of the delayed loop.

    The parameters are ``log10 Q_ii`` (every diagonal entry, in ``q_range``) and ``gamma = 1 - K/phi`` (in
    ``gamma_range``; for a model of ``m > 1`` inputs one ``gamma`` for every channel, ``K_i = phi_i (1 - gamma)``,
    and the surfaces ``(m, n)`` designed on the orthogonal regular form). The objective is the exact spectral radius of :func:`loop_matrix`; candidates within
    1e-4 of the smallest are ranked by the tracking cost (ISE of ``y - C xd`` in a simulation of the delayed loop)
    when ``xd`` is given. A seeded cross-entropy search: ``samples`` uniform draws, then ``rounds - 1`` rounds
    drawn around the best tenth so far. Runs in Rust with the GIL released (tens of thousands of candidates a
    second for the beam).

    Parameters
    ----------
    model : Model
        The design model.
    H : array_like, shape (n,) or (n, p)
        The observer gain (kept fixed).
    plant : Model, optional
        The true plant (default: the model).
    observer_delay, input_delay : int, optional
        The delays the design must tolerate.
    phi : float, optional
        Boundary-layer thickness (``K = phi (1 - gamma)``; every channel's, for ``m > 1`` inputs).
    xd : array_like, shape (N + 1, n), optional
        Desired states for the tracking-cost tie-break.
    q_range : (float, float), optional
        Range of every ``Q_ii`` (searched on a log scale).
    gamma_range : (float, float), optional
        Range of ``gamma``.
    samples : int, optional
        Candidates per round.
    rounds : int, optional
        Rounds.
    seed : int, optional
        Seed of the search (the result is a deterministic function of it).
    computation_delay : int, optional
        The seen (computational) plant-input delay the design must tolerate.
    predictor : bool, optional
        Whether the loop has the predicting observer.

    Returns
    -------
    RobustDesign
        ``.stable`` says whether a stable design exists in the searched family (as far as the search found).

    Raises
    ------
    ParameterError
        Bad delays, ranges, counts or ``phi``.
    ShapeError
        ``H`` or ``xd`` of the wrong shape.

    Examples
    --------
    The thesis's LQ designs fail at two samples of observer-input delay; the search finds a surface that holds:

    >>> import obdsmc
    >>> m = obdsmc.models.flexible_beam()
    >>> H = obdsmc.observer_gain(m.A, m.C, [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j])
    >>> r = obdsmc.robust_lqsmc(m, H, observer_delay=2, samples=300, rounds=3, seed=1)
    >>> r.stable, round(r.rho, 4) == round(obdsmc.stability(r.controller, observer_delay=2).rho, 4)
    (True, True)
    """
    model = require_model(model)
    lo, hi = _range(q_range, "q_range")
    if not lo > 0:
        raise ParameterError(f"q_range: the weights must be positive, got ({lo}, {hi})")
    # gamma <= 1 keeps K = phi (1 - gamma) >= 0.
    bounds = [(np.log10(lo), np.log10(hi))] * model.n + [_range(gamma_range, "gamma_range", -1.0, 1.0)]
    return _robust("lqsmc", model, H, plant, observer_delay, input_delay, phi, xd, bounds, samples, rounds, seed,
                   computation_delay, predictor)


def robust_place_g(model: ModelLike, H: npt.ArrayLike, *, plant: ModelLike | None = None, observer_delay: int = 0,
                   input_delay: int = 0, phi: float = 1.0, xd: npt.ArrayLike | None = None,
                   pole_range: tuple[float, float] = (-0.95, 0.95), gamma_range: tuple[float, float] = (0.0, 0.95),
                   samples: int = 1000, rounds: int = 4, seed: int = 0, computation_delay: int = 0,
                   predictor: bool = False) -> RobustDesign:
    """Search real ``place_g`` poles and ``gamma`` for the surface that minimises ``rho`` of the delayed loop.

    As :func:`robust_lqsmc`, with the ``n-m`` eigenvalues of the sliding motion (real, in ``pole_range``) as
    parameters.

    Parameters
    ----------
    model : Model
    H : array_like, shape (n,)
    plant : Model, optional
    observer_delay, input_delay : int, optional
    phi : float, optional
    xd : array_like, shape (N + 1, n), optional
    pole_range : (float, float), optional
        Range of every pole.
    gamma_range : (float, float), optional
    samples, rounds, seed : int, optional
    computation_delay : int, optional
    predictor : bool, optional

    Returns
    -------
    RobustDesign

    Raises
    ------
    ParameterError, ShapeError
        As :func:`robust_lqsmc`.

    Examples
    --------
    >>> import obdsmc
    >>> m = obdsmc.models.flexible_beam()
    >>> H = obdsmc.observer_gain(m.A, m.C, [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j])
    >>> r = obdsmc.robust_place_g(m, H, observer_delay=3, samples=300, rounds=3, seed=1)
    >>> r.stable                       # no real-pole place_g surface holds three samples
    False
    """
    model = require_model(model)
    bounds = ([_range(pole_range, "pole_range")] * (model.n - model.m)
              + [_range(gamma_range, "gamma_range", -1.0, 1.0)])
    return _robust("place_g", model, H, plant, observer_delay, input_delay, phi, xd, bounds, samples, rounds, seed,
                   computation_delay, predictor)
