"""Chapter 3 of the thesis: sliding-hyperplane and observer design.

Every function validates its input (see :mod:`obdsmc._validate`), makes one call into the Rust core
(:mod:`obdsmc._core`) and returns float64 NumPy arrays. Sign conventions follow MATLAB: state feedback is
``u = -K x`` with closed loop ``A - B K``; the observer (3.2) is ``xh(k) = (A - H C) xh(k-1) + B u(k-1) + H y(k-1)``;
the sliding variable is ``s = G (xd - xh)``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Literal, TypeVar, cast, overload

import numpy as np
import numpy.typing as npt

from obdsmc import _core
from obdsmc import _validate as v
from obdsmc._core import ObdsmcError, ParameterError, ShapeError
from obdsmc._typing import C128, F64
from obdsmc.system import Model, StateSpaceLike, design_pair, is_system, system_arrays, system_names

if TYPE_CHECKING:
    from typing import Concatenate, ParamSpec, Protocol

    _P = ParamSpec("_P")
    _R = TypeVar("_R", covariant=True)

    class _TakesSystem(Protocol[_P, _R]):
        """A design function ``f(A, B, ...)`` that also takes ``f(sys, ...)`` (see :func:`_takes_system`)."""

        @overload
        def __call__(self, A: npt.ArrayLike, B: npt.ArrayLike, /, *args: _P.args, **kwargs: _P.kwargs) -> _R: ...

        @overload
        def __call__(self, sys: Model | StateSpaceLike, /, *args: _P.args, **kwargs: _P.kwargs) -> _R: ...

#: The discretisation methods :func:`c2d` takes.
C2DMethod = Literal["zoh", "foh", "tustin", "bilinear", "impulse"]
#: What a batched design does with a row that fails.
OnError = Literal["raise", "nan"]

__all__ = [
    "AccuracyWarning",
    "BatchDesignError",
    "RegularForm",
    "regular_form",
    "CanonicalForm",
    "DesignReport",
    "acker",
    "c2d",
    "canonical_form",
    "ctrb",
    "dare",
    "design_report",
    "dlqr",
    "equivalent_matrix",
    "kalman_gain",
    "lqsmc",
    "obsv",
    "lqsmc_batch",
    "observer_gain",
    "place_g",
    "place_g_batch",
    "sliding_matrix",
]


def _takes_system(
    which: str, *, discrete: bool = True
) -> Callable[[Callable[Concatenate[Any, Any, _P], _R]], _TakesSystem[_P, _R]]:
    """Lets a function of ``(A, B, ...)`` (``which="B"``) or ``(A, C, ...)`` (``which="C"``) take a system in
    place of its first two arguments: an :class:`~obdsmc.Model`, a python-control ``StateSpace`` or a
    :mod:`scipy.signal` system, ``f(sys, ...)`` being ``f(sys.A, sys.B, ...)``. A continuous-time system is refused
    with a pointer to :func:`c2d` when the design is a discrete one (``discrete``)."""

    def decorate(fn: Callable[Concatenate[Any, Any, _P], _R]) -> _TakesSystem[_P, _R]:
        @functools.wraps(fn)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            if args and (isinstance(args[0], Model) or is_system(args[0])):
                args = design_pair(args[0], which, "sys", discrete=discrete) + args[1:]
            return fn(*args, **kwargs)

        return cast("_TakesSystem[_P, _R]", wrapper)

    return decorate


# --- the orthogonal regular form and the routes of the surface designs ------------------------------------------

#: The routes of :func:`place_g`, :func:`lqsmc` and their batches (the core's ``Route``).
DesignMethod = Literal["auto", "regular", "canonical"]
#: Estimated relative error above which a design warns (:class:`AccuracyWarning`): fewer than about 6 digits.
ACCURACY_LIMIT: float = _core.ACCURACY_LIMIT


class AccuracyWarning(UserWarning):
    """A design keeps fewer than about 6 correct digits: its estimated relative error (in the message) exceeds
    ``1e-6``. The estimate comes from the conditioning of the problem itself (see :func:`place_g`,
    :func:`lqsmc`), not of the coordinates it was computed in."""


def _warn_accuracy(est: float, what: str, stacklevel: int = 3) -> None:
    if not est <= ACCURACY_LIMIT:
        import warnings

        warnings.warn(f"{what}: the design keeps fewer than about 6 digits (estimated relative error {est:.1e}, from "
                      "the conditioning of the problem); check the result, or rescale the states and inputs",
                      AccuracyWarning, stacklevel=stacklevel)


def _warn_rows(rows: list[int], est: Any) -> None:
    """One :class:`AccuracyWarning` for the rows of a batch whose estimate exceeds the limit (not one per row)."""
    if rows:
        worst = max(rows, key=lambda r: float(est[r]))
        import warnings

        warnings.warn(f"{len(rows)} row(s) of the batch keep fewer than about 6 digits (the worst, row {worst}: "
                      f"estimated relative error {float(est[worst]):.1e}, from the conditioning of the problem); "
                      f"rows {rows[:10]}{' …' if len(rows) > 10 else ''}", AccuracyWarning, stacklevel=4)


def _input_matrix(B: Any, name: str = "B") -> tuple[np.ndarray, int]:
    """``B`` as a 2-D ``(n, m)`` array and its number of columns (a 1-D array is one input)."""
    b = v.array(B, name)
    if b.ndim == 1:
        b = b.reshape(-1, 1)
    b = v.matrix(b, name)
    return b, int(b.shape[1])


def _method(method: Any) -> str:
    """``method`` as the string the core reads (which names the routes and refuses the others)."""
    if not isinstance(method, str):
        raise ParameterError(f"method: must be one of 'auto', 'regular', 'canonical', got {method!r}")
    return method


def _surface(what: str, A: Any, B: Any, method: Any, spec: Callable[[], Any], design: Any) -> F64:
    """One surface design ``design(a, B, spec, method) -> (G (m, n), estimate)`` by the core's one path: ``G`` for
    ``m = 1`` as a 1-D array, an :class:`AccuracyWarning` when the estimate exceeds :data:`ACCURACY_LIMIT`.
    ``spec`` converts the design's own argument (poles or ``Q``) after ``A``, ``B`` and ``method``, so errors come
    in that order."""
    a = v.matrix(A, "A")
    b, m = _input_matrix(B)
    how = _method(method)
    g, est = design(a, b, spec(), how)
    _warn_accuracy(est, what, 4)  # past _surface and the design function
    return cast(F64, g[0] if m == 1 else g)


@dataclass(frozen=True)
class RegularForm:
    """The orthogonal regular form ``z = T_r x`` (Utkin & Young 1978; Edwards & Spurgeon 1998, ch. 4).

    Attributes
    ----------
    T : ndarray, shape (n, n)
        Orthogonal, with ``T B = [0; B2]``: the rows of ``Q'`` of the Householder QR ``B = Q [R; 0]``, its first
        ``m`` rows moved to the end.
    A : ndarray, shape (n, n)
        ``T A T'``, partitioned ``[[A11, A12], [A21, A22]]`` after ``n - m`` rows and columns.
    B2 : ndarray, shape (m, m)
        Upper triangular and nonsingular.
    A11, A12 : ndarray
        The blocks that govern the sliding motion ``z1(k+1) = (A11 - A12 M) z1(k)``.
    cond_B : float
        ``sigma_max(B) / sigma_min(B)``.
    pbh : float
        The controllability measure ``min over eig(A11) of sigma_min([A11 - lambda I, A12]) / ||A||_F``.
    """

    T: F64
    A: F64
    B2: F64
    A11: F64
    A12: F64
    cond_B: float
    pbh: float


@_takes_system("B")
def regular_form(A: npt.ArrayLike, B: npt.ArrayLike) -> RegularForm:
    """The orthogonal regular form of ``(A, B)`` with ``m >= 1`` inputs.

    ``T B = [0; B2]`` with ``T`` orthogonal (Householder QR of ``B``); a surface ``G = S T``, ``S = [S1 S2]``
    slides with ``z2 = -M z1``, ``M = S2^-1 S1``, and ``z1(k+1) = (A11 - A12 M) z1(k)``; ``G B = S2 B2 = I``
    gives ``G = B2^-1 [M I] T``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, m), 1 <= m <= n

    Returns
    -------
    RegularForm

    Raises
    ------
    ParameterError
        ``B`` has dependent columns (the message gives its rank).
    NotControllableError
        ``(A, B)`` is uncontrollable: the message names the unreachable eigenvalue and its left eigenvector.
    ShapeError, NonFiniteError
        Bad shapes or entries.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> A = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]]); B = np.array([[1.0, 0], [2, 1], [3, 0]])
    >>> f = obdsmc.regular_form(A, B)
    >>> bool(np.allclose(f.T @ B, np.vstack([np.zeros((1, 2)), f.B2])) and np.allclose(f.T @ f.T.T, np.eye(3)))
    True
    """
    a = v.matrix(A, "A")
    b, m = _input_matrix(B)
    t, az, b2, cond_b, pbh = _core.regular_form(a, b)
    k = a.shape[0] - m
    return RegularForm(T=t, A=az, B2=b2, A11=az[:k, :k], A12=az[:k, k:], cond_B=cond_b, pbh=pbh)


@_takes_system("B", discrete=False)
def ctrb(A: npt.ArrayLike, B: npt.ArrayLike) -> F64:
    """Controllability matrix ``[B, AB, ..., A^(n-1) B]``.

    ``ctrb(sys)`` takes the ``A`` and ``B`` of a :class:`Model`, python-control or scipy.signal system (continuous
    or discrete).

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n,) or (n, m)
        Input matrix; a 1-D array is one input.

    Returns
    -------
    ndarray, shape (n, n*m)

    Raises
    ------
    ShapeError
        ``A`` not square or empty, ``B`` with a number of rows other than ``n``.
    NonFiniteError
        NaN or infinity in ``A`` or ``B``.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> obdsmc.ctrb([[1.0, 1.0], [0.0, 1.0]], [0.0, 1.0])
    array([[0., 1.],
           [1., 1.]])
    """
    a = v.matrix(A, "A")
    b = v.array(B, "B")
    if b.ndim == 1:
        b = b.reshape(-1, 1)
    return _core.ctrb(a, v.matrix(b, "B"))


@_takes_system("C", discrete=False)
def obsv(A: npt.ArrayLike, C: npt.ArrayLike) -> F64:
    """Observability matrix ``[C; C A; ...; C A^(n-1)]``, the dual of :func:`ctrb`.

    ``obsv(sys)`` takes the ``A`` and ``C`` of a :class:`Model`, python-control or scipy.signal system.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    C : array_like, shape (n,) or (p, n)
        Output matrix; a 1-D array is one output.

    Returns
    -------
    ndarray, shape (n*p, n)
        Block row ``i`` is ``C A^i``.

    Raises
    ------
    ShapeError
        ``A`` not square or empty, ``C`` with a number of columns other than ``n``.
    NonFiniteError
        NaN or infinity in ``A`` or ``C``.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> obdsmc.obsv([[1.0, 1.0], [0.0, 1.0]], [1.0, 0.0])
    array([[1., 0.],
           [1., 1.]])
    """
    a = v.matrix(A, "A")
    c = v.array(C, "C")
    if c.ndim == 1:
        c = c.reshape(1, -1)
    c = v.matrix(c, "C")
    if a.ndim == 2 and c.shape[1] != a.shape[0]:
        raise ShapeError(f"C: must have {a.shape[0]} columns (one per state), got shape {c.shape}")
    # (A^T)^i C^T = (C A^i)^T: the transposed controllability matrix of the dual pair (A^T, C^T).
    return np.ascontiguousarray(_core.ctrb(np.ascontiguousarray(a.T), np.ascontiguousarray(c.T)).T)


@dataclass(frozen=True)
class CanonicalForm:
    """The controller-canonical form of Section 3.5.1: ``x = T w``.

    Attributes
    ----------
    T : ndarray, shape (n, n)
        The transform, with ``T^-1 B = e_n`` and ``T^-1 A T = A`` (the companion form below).
    A : ndarray, shape (n, n)
        ``T^-1 A T``: ones on the superdiagonal, last row ``-[a_0, ..., a_(n-1)]``.
    B : ndarray, shape (n,)
        ``T^-1 B = e_n``.
    A11, A12, A21, A22 : ndarray
        The partition of ``A`` after its first ``n-1`` rows and columns (``A12`` and ``A21`` as 1-D arrays,
        ``A22`` a float).
    coefficients : ndarray, shape (n+1,)
        The characteristic polynomial of the original ``A`` in MATLAB's ``poly`` order ``[1, a_(n-1), ..., a_0]``.
    cond : float
        1-norm condition number of ``T``: about how many digits computations in these coordinates lose.
    staircase : float
        ``min |h_(i+1,i)| / ||A||_F`` of the controller-Hessenberg form, the distance-to-uncontrollability
        measure the controllability test uses.
    """

    T: F64
    A: F64
    B: F64
    A11: F64
    A12: F64
    A21: F64
    A22: float
    coefficients: F64
    cond: float
    staircase: float

    def __repr__(self) -> str:
        return (f"CanonicalForm(n={self.T.shape[0]}, cond(T)={self.cond:.3g}, staircase={self.staircase:.3g}, "
                f"coefficients={np.array2string(self.coefficients, precision=4, threshold=12)})")


@_takes_system("B")
def canonical_form(A: npt.ArrayLike, B: npt.ArrayLike) -> CanonicalForm:
    """Controller-canonical transform of a single-input pair (Section 3.5.1).

    ``T`` equals ``ctrb(A, B) @ inv(ctrb(Aw, Bw))`` of the appendix routines; it is built column by column from
    ``A T = T Aw``, ``T e_n = B`` (``t_n = B``, ``t_(j-1) = A t_j + a_(j-1) B``), so no inverse is formed.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, 1)

    Returns
    -------
    CanonicalForm

    Raises
    ------
    ShapeError, NonFiniteError
        Bad shapes or entries.
    NotControllableError
        The staircase test fails (the pair is uncontrollable to working precision), or ``cond(T) > 1e12``
        (numerically near-uncontrollable); the message names the test and the measured value.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> A = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]]); B = np.array([1.0, 2, 3])
    >>> cf = obdsmc.canonical_form(A, B)
    >>> bool(np.allclose(np.linalg.solve(cf.T, A @ cf.T), cf.A) and np.allclose(np.linalg.solve(cf.T, B), [0, 0, 1]))
    True
    """
    a = v.matrix(A, "A")
    b = v.column(B, "B")
    t, aw, c, cond, stair = _core.canonical_form(a, b)
    n = a.shape[0]
    return CanonicalForm(
        T=t,
        A=aw,
        B=np.eye(n)[:, n - 1],
        A11=aw[: n - 1, : n - 1],
        A12=aw[: n - 1, n - 1],
        A21=aw[n - 1, : n - 1],
        A22=float(aw[n - 1, n - 1]),
        coefficients=np.concatenate(([1.0], c[::-1])),
        cond=cond,
        staircase=stair,
    )


@_takes_system("B")
def acker(A: npt.ArrayLike, B: npt.ArrayLike, poles: npt.ArrayLike) -> F64:
    """Pole placement by Ackermann's formula (single input).

    Returns the gain ``k`` with ``eig(A - B k) = poles``: ``k = e_n^T ctrb(A, B)^-1 p(A)``, ``p`` the desired
    characteristic polynomial.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, 1)
    poles : array_like, shape (n,)
        Desired closed-loop eigenvalues; complex ones in conjugate pairs.

    Returns
    -------
    ndarray, shape (n,)
        The gain ``k`` (a row vector), ``u = -k x``.

    Raises
    ------
    PoleError
        Not ``n`` poles, or a complex pole without its conjugate.
    NotControllableError
        ``(A, B)`` fails the controllability test.
    ShapeError, NonFiniteError
        Bad shapes or entries.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> k = obdsmc.acker([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], [-1, -1])
    >>> k
    array([1., 2.])
    """
    return _core.acker(v.matrix(A, "A"), v.column(B, "B"), v.poles(poles))


@_takes_system("B")
def dare(A: npt.ArrayLike, B: npt.ArrayLike, Q: npt.ArrayLike, R: npt.ArrayLike) -> F64:
    """Stabilising solution of the discrete algebraic Riccati equation.

    ``P = A' P A - A' P B (R + B' P B)^-1 B' P A + Q``, with every eigenvalue of ``A - B K`` inside the unit
    circle for ``K = (R + B' P B)^-1 B' P A``. Solved by the structure-preserving doubling algorithm (Chu et al.
    2004) after an exact power-of-two scaling of ``B``, ``Q`` and ``R``; where doubling does not certify its
    result, by Newton-Hewer iteration from the gain of the auxiliary problem ``(A, B, I, I)``.

    **Domain.** Every problem with ``R`` symmetric positive definite (its Cholesky factorisation exists in
    floating point: condition numbers up to about 1e17 pass), ``Q`` symmetric (indefinite allowed), and a
    stabilising solution ``P`` for which ``R + B' P B`` is invertible. The result is accepted only if its
    relative residual ``||res||_F / max(||P||_F, ||Q||_F)`` is below 1e-8 and the closed loop is stable with a
    margin, ``rho(A - B K) < 1 - 100 * residual``; otherwise, and when no stabilising solution exists, it
    raises, naming the unreachable unstable mode of ``(A, B)``, the unit-circle mode that ``Q`` does not see,
    or the overflow of badly scaled data.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, m)
    Q : array_like, shape (n, n)
        Symmetric, possibly indefinite (asymmetry up to 1e-10 relative is symmetrised).
    R : float or array_like, shape (m, m)
        Symmetric positive definite.

    Returns
    -------
    P : ndarray, shape (n, n)

    Raises
    ------
    WeightError
        ``Q`` not symmetric, ``R`` not symmetric positive definite.
    RiccatiError
        No stabilising solution (``(A, B)`` not stabilisable, or a mode on the unit circle that the cost does not
        see, as an unobservable mode of ``(Q, A)`` for ``Q >= 0``).
    NumericalError
        The data are too badly scaled for the solution or its iteration to fit in floating point.
    ShapeError, NonFiniteError
        Bad shapes or entries.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> A = np.array([[1.0, 0.1], [0.0, 1.0]]); B = np.array([[0.005], [0.1]]); Q = np.eye(2); R = 1.0
    >>> P = obdsmc.dare(A, B, Q, R)
    >>> res = A.T @ P @ A - P - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A) + Q
    >>> bool(np.linalg.norm(res) < 1e-10 * np.linalg.norm(P))
    True
    """
    a, b, q, r = _lq_args(A, B, Q, R)
    p, _residual, _iterations = _core.dare(a, b, q, r)
    return p


def _lq_args(A: Any, B: Any, Q: Any, R: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    a = v.matrix(A, "A")
    b = v.array(B, "B")
    if b.ndim == 1:
        b = b.reshape(-1, 1)
    return a, v.matrix(b, "B"), v.matrix(Q, "Q"), v.weight(R, "R")


@_takes_system("B")
def dlqr(A: npt.ArrayLike, B: npt.ArrayLike, Q: npt.ArrayLike, R: npt.ArrayLike) -> tuple[F64, F64, C128]:
    """Discrete linear-quadratic regulator (MATLAB's ``dlqr``).

    Minimises ``sum x' Q x + u' R u`` subject to ``x(k+1) = A x(k) + B u(k)`` with ``u = -K x``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, m)
    Q : array_like, shape (n, n)
        Symmetric (positive semidefinite for the usual LQ cost; indefinite is allowed, see :func:`dare`).
    R : float or array_like, shape (m, m)
        Symmetric positive definite.

    Returns
    -------
    K : ndarray, shape (m, n)
        ``K = (R + B' P B)^-1 B' P A``.
    P : ndarray, shape (n, n)
        The stabilising Riccati solution (see :func:`dare`).
    poles : ndarray of complex, shape (n,)
        ``eig(A - B K)``, sorted by real then imaginary part.

    Raises
    ------
    WeightError, RiccatiError, NumericalError, ShapeError, NonFiniteError
        As :func:`dare`.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> K, P, poles = obdsmc.dlqr([[1.0, 0.1], [0.0, 1.0]], [0.005, 0.1], np.eye(2), 1.0)
    >>> bool(np.all(np.abs(poles) < 1))
    True
    """
    a, b, q, r = _lq_args(A, B, Q, R)
    return _core.dlqr(a, b, q, r)


@_takes_system("B")
def place_g(A: npt.ArrayLike, B: npt.ArrayLike, poles: npt.ArrayLike, *, method: DesignMethod = "auto") -> F64:
    """Sliding surface by eigenvalue assignment (Section 3.5.1, appendix ``place_g.m``), for ``m >= 1`` inputs.

    **Regular route** (``method="regular"``, see :func:`regular_form`): with ``T B = [0; B2]``, ``T``
    orthogonal, the sliding motion is ``z1(k+1) = (A11 - A12 M) z1(k)``; ``M`` places its ``n - m``
    eigenvalues and ``G = B2^-1 [M I] T`` (so ``G B = I_m``). One input: ``M = acker(A11, A12, poles)`` (the
    gain is unique); several: a robust placement (Kautsky-Nichols-Van Dooren method 0, as
    :func:`scipy.signal.place_poles`) that uses the freedom left to make the eigenvectors of ``A11 - A12 M``
    well conditioned, conjugate pairs keeping conjugate eigenvectors.

    **Canonical route** (``method="canonical"``, one input only, the appendix routines' bits): in controller-canonical
    coordinates ``x = T w``, ``F = acker(A11, A12, poles)`` and ``G = [F | 1] T^-1``; ``G B = 1`` too, so for one
    input both routes give the same surface up to rounding. ``T`` has condition numbers up to ``1e12`` on
    ordinary plants, and the digits it loses are the canonical route's alone.

    **method="auto"** (default): several inputs, the regular route; one input, the route with the smaller
    estimated error. Each route estimates the relative error of the poles it places: the regular route
    ``eps kappa2(X) (||A11|| + ||A12|| ||M|| + ||B2|| ||G|| ||A||) / nu`` (``X`` the unit eigenvectors of the
    sliding motion), the canonical route the perturbation ``eps kappa1(T) ||[F 1]||_1 (1 + |F_j|)`` of the
    coefficients of the companion polynomial carried through the sensitivity of its roots, ``(sum_j |dF_j|
    |lambda|^j / prod |lambda - mu|)^(1/k)`` for a root of multiplicity ``k``. The regular route is tried first and kept
    when its estimate is at most ``1e-9`` (on a seeded collection of 2016 pairs against 50-digit references it was
    10x more accurate than the canonical route on 578 and 10x less on 114); otherwise the canonical route is
    computed too and the smaller estimate wins. The
    chosen surface's ``G B`` is checked against ``I``; above ``1e-6`` estimated relative error it warns with
    :class:`AccuracyWarning`.

    By Theorem 1 (for ``m >= 1`` see :func:`design_report`), ``eig(A_eq) = poles + [gamma_1 ... gamma_m]``
    with ``gamma_i = 1 - K_i/phi_i``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, m)
        A 1-D array (or one column) is one input.
    poles : array_like, shape (n-m,)
        Desired eigenvalues of the sliding motion (``A_s`` on ``ker G``); complex ones in conjugate pairs, a
        pole repeated at most ``rank(A12)`` times when ``m > 1``.
    method : {"auto", "regular", "canonical"}, optional
        The route (above).

    Returns
    -------
    G : ndarray, shape (n,) for one input, (m, n) for m > 1
        The hyperplane, ``s = G (xd - xh)``, ``G B = I_m``.

    Raises
    ------
    PoleError
        Not ``n-m`` poles, a complex pole without its conjugate, or a pole repeated more than ``rank(A12)``
        times.
    NotControllableError
        ``(A, B)`` uncontrollable (the message names the unreachable eigenvalue and its left eigenvector) or, on
        the canonical route, numerically near it.
    ParameterError
        ``B`` with dependent columns (its rank is named), or a bad ``method``.
    ShapeError, NonFiniteError
        Bad shapes or entries.

    Warns
    -----
    AccuracyWarning
        The design's estimated relative error exceeds ``1e-6``.

    Examples
    --------
    The Section 3.5.1 example:

    >>> import numpy as np, obdsmc
    >>> A = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]]); B = np.array([1.0, 2, 3])
    >>> G = obdsmc.place_g(A, B, [0.1, 0.8])
    >>> G.round(4)
    array([ 3.42 ,  0.995, -1.47 ])
    >>> np.sort(np.linalg.eigvals(obdsmc.equivalent_matrix(A, B, G, 1 - 0.25 / 1))).round(4)
    array([0.1 , 0.75, 0.8 ])
    """
    return _surface("place_g", A, B, method, lambda: v.poles(poles), _core.place_g)


@_takes_system("B")
def lqsmc(A: npt.ArrayLike, B: npt.ArrayLike, Q: npt.ArrayLike, *, method: DesignMethod = "auto") -> F64:
    """LQ-optimal sliding surface (Section 3.5.2, appendix ``lqsmc.m``), for ``m >= 1`` inputs.

    Minimises ``J = sum_(k >= k_s) xt' Q xt`` over the sliding motion, ``Q`` in the original coordinates.

    **Regular route** (``method="regular"``): with ``T`` of :func:`regular_form`, ``T Q T'`` partitioned after
    ``n - m`` rows, ``Q22`` (``m x m``) positive definite, ``Qhat = Q11 - Q12 Q22^-1 Q21``,
    ``Ahat = A11 - A12 Q22^-1 Q21`` (the cross term removed), ``K = dlqr(Ahat, A12, Qhat, Q22)``,
    ``M = K + Q22^-1 Q21`` and ``G = B2^-1 [M I] T``. The estimated relative error is
    ``eps (kappa2(B) + ||W|| (1 + ||P|| ||A12||^2 / ||Q22||))``, ``W = Acl' W Acl + I`` for the optimal sliding
    motion ``Acl = A11 - A12 M`` and ``P`` the reduced Riccati solution; above ``1e-6`` it warns
    (:class:`AccuracyWarning`).

    **Canonical route** (``method="canonical"``, one input, the appendix routines' bits): the same formulas on ``T'QT`` of the
    controller-canonical form, ``F = Klq + Q22^-1 Q21``, ``G = [F | 1] T^-1``. The optimal sliding motion is
    unique and both routes normalise ``G B = 1``, so they give the same surface up to rounding.

    **method="auto"** (default): several inputs, the regular route; one input, the route with the smaller
    estimated error, the regular route kept without computing the other when its estimate is at most ``1e-9``
    (as :func:`place_g`; on the collection it was 10x more accurate on 1143 pairs and 10x less on 190). The canonical route's estimate is ``eps (kappa1(T) sqrt(1 + ||W||) + 1/mu)`` with ``W`` as
    above for its reduced problem and ``mu`` the staircase measure.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, m)
    Q : array_like, shape (n, n)
        Symmetric positive semidefinite weight on the tracking error, whose corner ``Q22`` in the route's
        coordinates is positive definite.
    method : {"auto", "regular", "canonical"}, optional

    Returns
    -------
    G : ndarray, shape (n,) for one input, (m, n) for m > 1

    Raises
    ------
    WeightError
        ``Q`` not symmetric positive semidefinite, or its transformed corner ``Q22`` not positive (definite).
    NotControllableError
        ``(A, B)`` uncontrollable (the unreachable mode named) or, on the canonical route, numerically near it.
    RiccatiError
        The reduced LQ problem has no stabilising solution.
    ParameterError
        ``B`` with dependent columns, or a bad ``method``.
    ShapeError, NonFiniteError
        Bad shapes or entries.

    Warns
    -----
    AccuracyWarning
        The design's estimated relative error exceeds ``1e-6``.

    Examples
    --------
    The Section 3.5.2 example:

    >>> import numpy as np, obdsmc
    >>> A = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]]); B = np.array([1.0, 2, 3])
    >>> G = obdsmc.lqsmc(A, B, np.diag([1.0, 10, 100]))
    >>> G.round(4)
    array([ 2.3035,  0.6859, -0.8917])
    >>> np.sort(np.linalg.eigvals(obdsmc.equivalent_matrix(A, B, G, 0.75)).real).round(4)
    array([-0.3846,  0.2081,  0.75  ])
    """
    return _surface("lqsmc", A, B, method, lambda: v.matrix(Q, "Q"), _core.lqsmc)


@_takes_system("B")
def sliding_matrix(A: npt.ArrayLike, B: npt.ArrayLike, G: npt.ArrayLike) -> F64:
    """``A_s = (I - B G / (G B)) A``, equation (3.11): the tracking-error matrix during sliding (``s = 0``).

    For ``m > 1`` inputs, ``A_s = A - B (G B)^-1 G A`` (``m`` eigenvalues at zero; the other ``n - m`` are the
    sliding motion on ``ker G``).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, m)
    G : array_like, shape (n,) or (m, n)

    Returns
    -------
    ndarray, shape (n, n)

    Raises
    ------
    SurfaceError
        ``G B = 0`` to working precision.
    ShapeError, NonFiniteError
        Bad shapes or entries.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> As = obdsmc.sliding_matrix([[1.0, 2], [3, 4]], [0.0, 1], [1.0, 1])
    >>> bool(abs(np.linalg.det(As)) < 1e-12)   # Theorem 1, part 1
    True
    """
    b, _m = _input_matrix(B)
    return _core.sliding_matrix(v.matrix(A, "A"), b, _surface_matrix(G))


@_takes_system("B")
def equivalent_matrix(A: npt.ArrayLike, B: npt.ArrayLike, G: npt.ArrayLike, gamma: float) -> F64:
    """``A_eq = A - B G / (G B) (A - gamma I)``, equation (3.12): the tracking-error matrix in the boundary layer.

    For ``m > 1`` inputs, ``A_eq = A - B (G B)^-1 (G A - Gamma G)`` with ``Gamma = diag(gamma_i)``,
    ``gamma_i = 1 - K_i/phi_i``: the law channel by channel inside the boundary layer.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, m)
    G : array_like, shape (n,) or (m, n)
    gamma : float or array_like, shape (m,)
        ``1 - K/phi`` (the eigenvalue of Theorem 1; not the disturbance bound of (3.4)); for ``m > 1`` a scalar
        is broadcast to every channel.

    Returns
    -------
    ndarray, shape (n, n)

    Raises
    ------
    SurfaceError
        ``G B = 0`` to working precision.
    ParameterError
        ``gamma`` not finite.
    ShapeError, NonFiniteError
        Bad shapes or entries.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> Aeq = obdsmc.equivalent_matrix([[1.0, 2], [3, 4]], [0.0, 1], [1.0, 1], 0.5)
    >>> bool(np.any(np.isclose(np.linalg.eigvals(Aeq), 0.5)))   # Theorem 1, part 2
    True
    """
    b, m = _input_matrix(B)
    return _core.equivalent_matrix(v.matrix(A, "A"), b, _surface_matrix(G), _gammas(gamma, m))


def _surface_matrix(G: Any) -> np.ndarray:
    """``G`` as a 2-D ``(m, n)`` array (a 1-D array is the one row of a single-input surface)."""
    g = v.array(G, "G")
    return v.matrix(g.reshape(1, -1) if g.ndim == 1 else g, "G")


def _gammas(gamma: Any, m: int, name: str = "gamma") -> np.ndarray:
    """``gamma`` as ``m`` floats: a scalar is broadcast, else it must have length ``m`` (one input: a scalar)."""
    if m == 1:
        return np.array([v.scalar(gamma, name)])
    g = np.atleast_1d(v.array(gamma, name)).astype(float)
    if g.ndim != 1 or g.size not in (1, m):
        raise ShapeError(f"{name}: must be a scalar or have one entry per input (m = {m}), got shape {np.shape(gamma)}")
    return np.ascontiguousarray(np.broadcast_to(g, (m,)))


@_takes_system("C")
def observer_gain(A: npt.ArrayLike, C: npt.ArrayLike, poles: npt.ArrayLike) -> F64:
    """Observer gain by pole placement on the dual system: ``eig(A - H C) = poles``.

    ``H' = acker(A', C', poles)`` for one output; for ``p > 1`` outputs the robust placement of
    :func:`place_g` on the dual pair ``(A', C')`` (``H' = K`` with ``eig(A' - C' K) = poles``, well-conditioned
    eigenvectors). The gain of the prediction observer (3.2).

    Parameters
    ----------
    A : array_like, shape (n, n)
    C : array_like, shape (n,) or (p, n)
    poles : array_like, shape (n,)
        Desired observer eigenvalues; complex ones in conjugate pairs.

    Returns
    -------
    H : ndarray, shape (n,) for one output, (n, p) for p > 1

    Raises
    ------
    PoleError
        Not ``n`` poles, a complex pole without its conjugate, or (``p > 1``) a pole repeated more than
        ``rank(C)`` times.
    ParameterError
        ``C`` with dependent rows.
    NotObservableError
        ``(A, C)`` unobservable or numerically near it.
    ShapeError, NonFiniteError
        Bad shapes or entries.

    Examples
    --------
    The reduced beam model of Section 4.3.1:

    >>> import numpy as np, obdsmc
    >>> A = np.array([[1.0, 0], [0.02, 1]]); C = np.array([0.0, 1.12133])
    >>> H = obdsmc.observer_gain(A, C, [0.506 + 0.739j, 0.506 - 0.739j])
    >>> np.sort_complex(np.linalg.eigvals(A - np.outer(H, C))).round(3)
    array([0.506-0.739j, 0.506+0.739j])
    """
    c = v.array(C, "C")
    c = v.matrix(c.reshape(1, -1) if c.ndim == 1 else c, "C")
    h, est = _core.observer_gain(v.matrix(A, "A"), c, v.poles(poles))
    _warn_accuracy(est, "observer_gain")
    return h[:, 0] if c.shape[0] == 1 else h


@_takes_system("C")
def kalman_gain(A: npt.ArrayLike, C: npt.ArrayLike, Qn: npt.ArrayLike, Rn: npt.ArrayLike) -> F64:
    """Steady-state Kalman gain in the prediction form of the observer (3.2).

    For ``x(k+1) = A x(k) + B u(k) + w(k)``, ``y(k) = C x(k) + v(k)``, ``cov w = Qn``, ``cov v = Rn``:
    ``H = A P C' (C P C' + Rn)^-1`` with ``P`` the stabilising solution of
    ``P = A P A' - A P C' (C P C' + Rn)^-1 C P A' + Qn``. MATLAB's ``dlqe`` returns the filter
    (measurement-update) gain ``M = P C' (C P C' + Rn)^-1``, so ``H = A M``; python-control's ``dlqe`` returns
    this prediction gain itself.

    Parameters
    ----------
    A : array_like, shape (n, n)
    C : array_like, shape (n,) or (p, n)
    Qn : array_like, shape (n, n)
        Process-noise covariance, symmetric positive semidefinite.
    Rn : float or array_like, shape (p, p)
        Measurement-noise covariance, symmetric positive definite; a scalar (or a ``(1, 1)`` array) ``r`` means
        ``r * I`` for any number ``p`` of outputs (the same variance on every output).

    Returns
    -------
    H : ndarray, shape (n,) for one output, (n, p) for p > 1

    Raises
    ------
    WeightError
        ``Qn`` not symmetric positive semidefinite, or ``Rn`` not symmetric positive definite (or not a scalar or
        ``(p, p)``).
    RiccatiError
        No stabilising solution (``(A, C)`` not detectable, or a unit-circle mode that ``Qn`` does not excite).
    ShapeError, NonFiniteError
        Bad shapes or entries.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> A = np.array([[1.0, 0.1], [0.0, 1.0]]); C = np.array([1.0, 0.0])
    >>> H = obdsmc.kalman_gain(A, C, np.eye(2), 0.5)
    >>> bool(np.max(np.abs(np.linalg.eigvals(A - np.outer(H, C)))) < 1)
    True
    """
    c = v.array(C, "C")
    c = v.matrix(c.reshape(1, -1) if c.ndim == 1 else c, "C")
    h = _core.kalman_gain(v.matrix(A, "A"), c, v.matrix(Qn, "Qn"), v.weight(Rn, "Rn"))
    return h[:, 0] if c.shape[0] == 1 else h


#: The discretisation methods of :func:`c2d` (``"bilinear"`` is ``"tustin"``).
C2D_METHODS = ("zoh", "foh", "tustin", "bilinear", "impulse")


@overload
def c2d(Ac: npt.ArrayLike, Bc: npt.ArrayLike, Ts: float, *, method: C2DMethod = ...) -> tuple[F64, F64]: ...
@overload
def c2d(Ac: tuple[npt.ArrayLike, npt.ArrayLike], Bc: float, Ts: None = ..., *,
        method: C2DMethod = ...) -> tuple[F64, F64]: ...
@overload
def c2d(Ac: tuple[npt.ArrayLike, npt.ArrayLike, npt.ArrayLike, npt.ArrayLike], Bc: float, Ts: None = ..., *,
        method: C2DMethod = ...) -> tuple[F64, F64, F64, F64]: ...
@overload
def c2d(Ac: StateSpaceLike, Bc: float, Ts: None = ..., *, method: C2DMethod = ...) -> Model: ...
def c2d(Ac: Any, Bc: Any = None, Ts: Any = None, *, method: C2DMethod = "zoh") -> Any:
    """Discretise ``dx/dt = Ac x + Bc u`` (``y = Cc x + Dc u``) at sampling period ``Ts``.

    Called as ``c2d(Ac, Bc, Ts)`` (returns ``(A, B)``), ``c2d((Ac, Bc), Ts)`` (the same), ``c2d((Ac, Bc, Cc, Dc),
    Ts)`` (returns ``(A, B, C, D)``) or ``c2d(sys, Ts)`` with a continuous python-control ``StateSpace`` or
    scipy.signal ``lti`` system (returns a :class:`Model`, which keeps ``Ac``, ``Bc`` and the system's names).
    Each method agrees with :func:`scipy.signal.cont2discrete` (the tests compare):

    - ``"zoh"`` (zero-order hold, the thesis's Section 4.1): ``expm([[Ac, Bc], [0, 0]] Ts) = [[A, B], [0, I]]``
      (Van Loan 1978), computed by the Rust core (scaling and squaring); ``C = Cc``, ``D = Dc``.
    - ``"foh"`` (first-order hold, triangle): from ``expm([[Ac Ts, Bc Ts, 0], [0, 0, I], [0, 0, 0]])``
      ``= [[Φ, Γ1, Γ2], ...]``: ``A = Φ``, ``B = Γ1 - Γ2 + Φ Γ2``, ``C = Cc``, ``D = Dc + Cc Γ2``.
    - ``"tustin"`` / ``"bilinear"``: ``A = (I - Ac Ts/2)^-1 (I + Ac Ts/2)``, ``B = (I - Ac Ts/2)^-1 Bc Ts``,
      ``C = Cc (I - Ac Ts/2)^-1``, ``D = Dc + C B / 2``.
    - ``"impulse"`` (impulse invariance, strictly proper systems only): ``A = expm(Ac Ts)``, ``B = A Bc Ts``,
      ``C = Cc``, ``D = Cc Bc Ts``.

    ``"foh"``, ``"tustin"`` and ``"impulse"`` are computed in Python with :func:`scipy.linalg.expm` and
    :func:`scipy.linalg.solve`, by the formulas of :func:`scipy.signal.cont2discrete`. They change the output
    equation and give a feedthrough ``D != 0`` even for a strictly proper plant, so the form ``c2d(Ac, Bc, Ts)``
    returns only their ``(A, B)``, and ``c2d(sys, Ts)`` (a :class:`Model`, strictly proper) accepts them only
    when the discrete ``D`` is zero; ``c2d((Ac, Bc, Cc, Dc), Ts, method=...)`` gives every matrix.

    Parameters
    ----------
    Ac : array_like, shape (n, n), or tuple, or system
        The continuous state matrix; or the tuple ``(Ac, Bc)`` / ``(Ac, Bc, Cc, Dc)``; or a continuous
        python-control / scipy.signal system.
    Bc : array_like, shape (n,) or (n, m), optional
        The input matrix, when ``Ac`` is a matrix.
    Ts : float
        Sampling period in seconds, positive. (``c2d(sys, Ts)``: the second positional argument.)
    method : {"zoh", "foh", "tustin", "bilinear", "impulse"}, optional
        The discretisation (default ``"zoh"``).

    Returns
    -------
    (A, B) or (A, B, C, D) or Model
        ``B`` (and ``C``, ``D``) with the layout they were given in (a 1-D ``Bc`` gives a 1-D ``B``).

    Raises
    ------
    ParameterError
        ``Ts`` not positive and finite, an unknown method, a discrete system, ``"impulse"`` with ``Dc != 0``, or a
        system whose discretisation has a feedthrough.
    NumericalError
        The exponential overflows.
    ShapeError, NonFiniteError
        Bad shapes or entries.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> A, B = obdsmc.c2d([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], 0.1)
    >>> bool(np.allclose(A, [[1, 0.1], [0, 1]]) and np.allclose(B, [0.005, 0.1]))
    True
    >>> A, B, C, D = obdsmc.c2d(([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]]), 0.1,
    ...                         method="tustin")
    >>> round(float(D[0, 0]), 12)         # the bilinear transform has a feedthrough: C B / 2
    0.0025
    """
    if method not in C2D_METHODS:
        raise ParameterError(f"method: must be one of {', '.join(map(repr, C2D_METHODS))}, got {method!r}")
    if is_system(Ac) or isinstance(Ac, Model):
        return _c2d_system(Ac, Bc if Ts is None else Ts, method, extra=None if Ts is None else Bc)
    if isinstance(Ac, tuple):
        if Ts is not None or len(Ac) not in (2, 4):
            raise ParameterError("Ac: give c2d(Ac, Bc, Ts), c2d((Ac, Bc), Ts) or c2d((Ac, Bc, Cc, Dc), Ts)")
        if len(Ac) == 2:
            return c2d(Ac[0], Ac[1], Bc, method=method)
        return _c2d_matrices(*Ac, Bc, method)  # type: ignore[call-arg]  # len(Ac) == 4 here
    if Bc is None or Ts is None:
        raise ParameterError(f"{'Bc' if Bc is None else 'Ts'}: missing; call c2d(Ac, Bc, Ts), "
                             "c2d((Ac, Bc, Cc, Dc), Ts) or c2d(sys, Ts)")
    A, B, _C, _D = _c2d_matrices(Ac, Bc, None, None, Ts, method)
    return A, B


def _c2d_matrices(Ac: Any, Bc: Any, Cc: Any, Dc: Any, Ts: Any, method: str) -> tuple[Any, Any, Any, Any]:
    """``(A, B, C, D)`` of :func:`c2d` (``C``, ``D`` are ``None`` when ``Cc`` is)."""
    ac = v.matrix(Ac, "Ac")
    bc = v.array(Bc, "Bc")
    one_d = bc.ndim == 1
    b2 = v.matrix(bc.reshape(-1, 1) if one_d else bc, "Bc")
    ts = v.scalar(Ts, "Ts")
    with_output = Cc is not None
    if with_output:
        cc = v.array(Cc, "Cc")
        c_one_d = cc.ndim == 1
        c2 = v.matrix(cc.reshape(1, -1) if c_one_d else cc, "Cc")
        dc = v.array(0.0 if Dc is None else Dc, "Dc")
        d2 = np.full((c2.shape[0], b2.shape[1]), float(dc)) if dc.ndim == 0 else v.matrix(dc, "Dc")
        if c2.shape[1] != ac.shape[0] or d2.shape != (c2.shape[0], b2.shape[1]):
            raise ShapeError(f"Cc, Dc: must have shapes (p, {ac.shape[0]}) and (p, {b2.shape[1]}), got {c2.shape} "
                             f"and {d2.shape}")
    if method == "zoh":
        a, b = _core.c2d(ac, b2, ts)
        c, d = (c2, d2) if with_output else (None, None)
    else:
        if ts <= 0:
            raise ParameterError(f"Ts: the sampling period must be positive, got {ts}")
        if ac.shape[0] != ac.shape[1] or b2.shape[0] != ac.shape[0]:
            raise ShapeError(f"Ac, Bc: must have shapes (n, n) and (n, m), got {ac.shape} and {b2.shape}")
        for name, x in (("Ac", ac), ("Bc", b2)):
            if not np.all(np.isfinite(x)):
                raise _core.NonFiniteError(f"{name}: has a non-finite entry; all entries must be finite")
        cz = c2 if with_output else np.zeros((1, ac.shape[0]))
        dz = d2 if with_output else np.zeros((1, b2.shape[1]))
        a, b, c, d = _c2d_scipy_formulas(ac, b2, cz, dz, ts, method)
        if not all(np.all(np.isfinite(x)) for x in (a, b, c, d)):
            raise _core.NumericalError(f"c2d: the {method} discretisation at Ts = {ts} overflows")
        if not with_output:
            c, d = None, None
    b = b[:, 0] if one_d else b
    if with_output and c_one_d:
        c = c[0]  # type: ignore[index]  # with_output: c is an array
    return a, b, c, d


def _c2d_scipy_formulas(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, dt: float,
                        method: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The ``"foh"``, ``"tustin"`` and ``"impulse"`` formulas of :func:`scipy.signal.cont2discrete`."""
    from scipy import linalg

    n, m = b.shape
    if method in ("tustin", "bilinear"):
        ima = np.eye(n) - 0.5 * dt * a
        ad = linalg.solve(ima, np.eye(n) + 0.5 * dt * a)
        bd = linalg.solve(ima, dt * b)
        cd = linalg.solve(ima.transpose(), c.transpose()).transpose()
        return ad, bd, cd, d + 0.5 * (c @ bd)
    if method == "foh":
        em_upper = linalg.block_diag(np.block([a, b]) * dt, np.eye(m))
        em = np.block([[em_upper], [np.zeros((m, n + 2 * m))]])
        ms = linalg.expm(em)
        ms11, ms12, ms13 = ms[:n, :n], ms[:n, n:n + m], ms[:n, n + m:]
        return ms11, ms12 - ms13 + ms11 @ ms13, c, d + c @ ms13
    # impulse
    if np.any(d != 0):
        raise ParameterError("Dc: the impulse-invariant discretisation needs a strictly proper system (Dc = 0)")
    ad = linalg.expm(a * dt)
    return ad, ad @ b * dt, c, c @ b * dt


def _c2d_system(sys: Any, Ts: Any, method: str, extra: Any) -> Model:
    """:func:`c2d` of a continuous python-control / scipy.signal system: its discrete :class:`Model`."""
    if extra is not None:
        raise ParameterError("Ts: give c2d(sys, Ts), without Bc")
    if isinstance(sys, Model):
        raise ParameterError("sys: is an obdsmc.Model, already discrete (sampled at Ts = "
                             f"{sys.Ts}); c2d discretises continuous systems")
    Ac, Bc, Cc, Dc, dt = system_arrays(sys)
    if dt != 0:
        raise ParameterError(f"sys: is already discrete (dt = {dt}); c2d discretises continuous systems")
    if Ts is None:
        raise ParameterError("Ts: missing; call c2d(sys, Ts)")
    A, B, C, D = _c2d_matrices(Ac, Bc, Cc, Dc, Ts, method)
    if np.any(D != 0):
        raise ParameterError(f"method: {method!r} gives this system a feedthrough D = {np.asarray(D).tolist()}; an "
                             "obdsmc.Model is strictly proper (y = C x): use method='zoh' for a strictly proper "
                             "plant, or c2d((Ac, Bc, Cc, Dc), Ts, method=...) for the matrices")
    # The model keeps the continuous matrices and the system's names, as Model(sys) does for a discrete one.
    return Model(A, B, C, v.scalar(Ts, "Ts"), Ac=Ac, Bc=Bc[:, 0] if Bc.shape[1] == 1 else Bc,
                 **system_names(sys))


def _fmt_gamma(gamma: Any, spec: str) -> str:
    if np.ndim(gamma) == 0:
        return format(float(gamma), spec)
    return "[" + ", ".join(format(float(x), spec) for x in np.asarray(gamma)) + "]"


@dataclass(frozen=True)
class DesignReport:
    """Theorem 1 and Conditions 1-2 for a surface ``G`` and ``gamma = 1 - K/phi``.

    Attributes
    ----------
    gamma : float
    eig_As, eig_Aeq : ndarray of complex
        Eigenvalues of ``A_s`` (3.11) and ``A_eq`` (3.12), sorted.
    predicted_eig_Aeq : ndarray of complex
        Theorem 1's prediction: ``gamma`` and the eigenvalues of ``A_s`` without its zero.
    As_zero_eigenvalue : complex
        The eigenvalue of ``A_s`` that Theorem 1 says is zero (its smallest in modulus).
    theorem1_error : float
        Theorem 1 checked where it is well conditioned, on characteristic polynomials: the largest difference
        between the coefficients of ``det(lambda I - A_eq)`` and of ``(lambda - gamma) det(lambda I - A_s) / lambda``,
        coefficient ``j`` in its own units ``binom(n, j) * nu**(n - j)`` with
        ``nu = max(1, ||A_eq||_F, ||A_s||_F, |gamma|)`` (so the measure does not grow with the scale of ``A``).
    theorem1_holds : bool
        ``theorem1_error <= 1e-9 * n * kappa`` with ``kappa = max(1, ||B|| ||G|| / |G B|)``, the amplification of
        rounding by the projector ``B G / (G B)`` in ``A_s`` and ``A_eq``.
    eigenvalue_error : float
        Largest distance between ``eig(A_eq)`` and ``predicted_eig_Aeq`` (a diagnostic: a multiple eigenvalue is
        computed only to about ``eps**(1/k)``).
    As_det : float
        ``|det(A_s)| / max(1, ||A_s||_F)**n`` (Theorem 1, part 1: zero).
    hypotheses_hold : bool
        Theorem 1's hypotheses: ``A_eq`` nonsingular (``sigma_min > 1e-10 sigma_max``) with at least ``n-1``
        distinct eigenvalues (told apart to ``max(1e-6, eps**(1/n)) * max(1, ||A_eq||_F)``). The theorem's
        conclusion holds without them (the polynomial identity is exact); they are what its proof uses.
    condition1, condition1_radius : bool, float
        Condition 1, read as: the ``n-1`` eigenvalues of ``A - BG/(GB)(A - I)`` other than its eigenvalue 1
        (present for every ``G``, by Theorem 1) lie inside the unit circle; the radius is their largest modulus.
    condition2, condition2_radius : bool, float
        Condition 2: ``rho(A_eq) < 1``.
    """

    gamma: Any  # float; for m > 1 inputs an ndarray of m
    eig_As: C128
    eig_Aeq: C128
    predicted_eig_Aeq: C128
    As_zero_eigenvalue: Any  # complex; for m > 1 an ndarray of the m eigenvalues
    theorem1_error: float
    theorem1_holds: bool
    eigenvalue_error: float
    As_det: float
    hypotheses_hold: bool
    condition1: bool
    condition1_radius: float
    condition2: bool
    condition2_radius: float

    def __repr__(self) -> str:
        return (f"DesignReport(gamma={_fmt_gamma(self.gamma, '.4g')}; Theorem 1 {'holds' if self.theorem1_holds else 'FAILS'}; "
                f"Condition 1 {'met' if self.condition1 else 'not met'} ({self.condition1_radius:.4f}); "
                f"Condition 2 {'met' if self.condition2 else 'not met'} ({self.condition2_radius:.4f}))")

    def __str__(self) -> str:
        def fmt(z: C128) -> str:
            return ", ".join(f"{c.real:.4f}" if abs(c.imag) < 5e-5 else f"{c.real:.4f}{c.imag:+.4f}i" for c in z)

        return "\n".join(
            [
                f"gamma = 1 - K/phi       {_fmt_gamma(self.gamma, '.4f')}",
                f"eig(A_s)                {fmt(self.eig_As)}",
                f"eig(A_eq)               {fmt(self.eig_Aeq)}",
                f"Theorem 1               {'holds' if self.theorem1_holds else 'FAILS'} "
                f"(error {self.theorem1_error:.1e}; hypotheses {'met' if self.hypotheses_hold else 'not met'})",
                f"Condition 1             {'met' if self.condition1 else 'not met'} (radius {self.condition1_radius:.4f})",
                f"Condition 2             {'met' if self.condition2 else 'not met'} (radius {self.condition2_radius:.4f})",
            ]
        )


@_takes_system("B")
def design_report(A: npt.ArrayLike, B: npt.ArrayLike, G: npt.ArrayLike, gamma: Any = None, *,
                  K: Any = None, phi: Any = None) -> DesignReport:
    """Check Theorem 1 and Conditions 1-2 for a sliding surface.

    **m > 1 inputs** (``B`` of shape ``(n, m)``, ``G`` of shape ``(m, n)``; ``gamma``, ``K``, ``phi`` scalars,
    broadcast, or length ``m``): with ``Gamma = diag(gamma_i)``, ``A_eq = A - B (G B)^-1 (G A - Gamma G)`` and
    ``A_s = A - B (G B)^-1 G A``. Since ``G A_eq = Gamma G`` and ``ker G`` is invariant under both,
    ``det(lambda I - A_eq) = prod(lambda - gamma_i) det(lambda I - A_s) / lambda^m`` (Theorem 1 generalised,
    checked on the coefficients as for one input). Condition 1: the ``n - m`` eigenvalues of
    ``A - B (G B)^-1 G (A - I)`` other than its ``m`` eigenvalues at 1 lie inside the unit circle; Condition 2:
    ``rho(A_eq) < 1`` (which adds ``0 < K_i < 2 phi_i`` for every channel). ``gamma`` and ``As_zero_eigenvalue``
    are then arrays of length ``m``.

    Give either ``gamma`` or both ``K`` and ``phi`` (then ``gamma = 1 - K/phi``).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, 1)
    G : array_like, shape (n,) or (1, n)
    gamma : float, optional
        The eigenvalue ``1 - K/phi`` of ``A_eq``.
    K : float, optional
        Sliding gain of (3.3).
    phi : float, optional
        Boundary-layer thickness of (3.6), positive.

    Returns
    -------
    DesignReport

    Raises
    ------
    ParameterError
        Neither or both of ``gamma`` and ``(K, phi)`` given, or ``phi <= 0``.
    SurfaceError
        ``G B = 0``.
    ShapeError, NonFiniteError
        Bad shapes or entries.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> A = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]]); B = np.array([1.0, 2, 3])
    >>> r = obdsmc.design_report(A, B, obdsmc.place_g(A, B, [0.1, 0.8]), K=0.25, phi=1.0)
    >>> r.theorem1_holds, r.condition2
    (True, True)
    """
    b, m = _input_matrix(B)
    if gamma is None:
        if K is None or phi is None:
            raise ParameterError("gamma: give either gamma or both K and phi")
        if m == 1:
            gam = np.array([v.gains(K, phi)[2]])
        else:
            ks, ps = _gammas(K, m, "K"), _gammas(phi, m, "phi")
            gam = np.array([v.gains(k, p)[2] for k, p in zip(ks, ps)])
    else:
        if K is not None or phi is not None:
            raise ParameterError("gamma: give either gamma or K and phi, not both")
        gam = _gammas(gamma, m)
    a = v.matrix(A, "A")
    d = _core.design_report(a, b, _surface_matrix(G), gam)
    if m == 1:
        d["gamma"] = float(d["gamma"][0])
        return _report(d, complex(d["As_zero_eigenvalues"][0]), a.shape[0] - 1)
    return _report(d, d["As_zero_eigenvalues"], a.shape[0] - m)


def _report(d: dict[str, Any], zero: Any, distinct_needed: int) -> DesignReport:
    """The :class:`DesignReport` of a core report dict (one input or many), given its zero eigenvalue(s) of
    ``A_s`` and the number of distinct eigenvalues of ``A_eq`` the hypotheses ask for."""
    return DesignReport(
        gamma=d["gamma"],
        eig_As=d["eig_As"],
        eig_Aeq=d["eig_Aeq"],
        predicted_eig_Aeq=d["predicted_eig_Aeq"],
        As_zero_eigenvalue=zero,
        theorem1_error=d["theorem1_error"],
        theorem1_holds=d["theorem1_holds"],
        eigenvalue_error=d["eigenvalue_error"],
        As_det=d["As_det"],
        hypotheses_hold=bool(d["Aeq_nonsingular"] and d["Aeq_distinct"] >= distinct_needed),
        condition1=d["condition1"],
        condition1_radius=d["condition1_radius"],
        condition2=d["condition2"],
        condition2_radius=d["condition2_radius"],
    )


class BatchDesignError(ObdsmcError):
    """Some rows of a batched design failed.

    Attributes
    ----------
    G : ndarray, shape (M, n)
        Every row's surface, NaN where the row failed.
    reasons : list of str
        Why each row failed (``""`` where it did not).
    failed : ndarray of int
        The failed rows.
    """

    def __init__(self, G: F64, reasons: list[str]) -> None:
        self.G = G
        self.reasons = reasons
        self.failed = np.array([i for i, r in enumerate(reasons) if r], dtype=int)
        i = int(self.failed[0])
        super().__init__(f"row {i} of {len(reasons)} failed ({len(self.failed)} in all): {reasons[i]}")


def batch_result(G: F64, reasons: list[str], on_error: str) -> F64:
    """``G`` of a batched design, or :class:`BatchDesignError` when a row failed and ``on_error="raise"``."""
    if on_error not in ("raise", "nan"):
        raise ParameterError(f"on_error: must be 'raise' or 'nan', got {on_error!r}")
    if on_error == "raise" and any(reasons):
        raise BatchDesignError(G, reasons)
    return G


@_takes_system("B")
def lqsmc_batch(A: npt.ArrayLike, B: npt.ArrayLike, Qs: npt.ArrayLike | None = None, *,
                diagonals: npt.ArrayLike | None = None, on_error: OnError = "raise",
                method: DesignMethod = "auto") -> F64:
    """:func:`lqsmc` for many weights on one plant, in parallel in Rust (the GIL is released).

    The forms of ``(A, B)`` are computed once; each row then solves only its reduced LQ problem, by the rule of
    :func:`lqsmc` (``method="auto"`` chooses row by row, each row bit for bit the single design). The rows are
    independent, and the result does not depend on the number of threads.

    The weights are given in exactly one of two forms, by argument and never guessed from the shape (an
    ``(n, n)`` array could be one weight matrix or ``n`` diagonals): ``Qs``, a stack of full matrices, or
    ``diagonals``, one diagonal per row.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, 1)
    Qs : array_like, shape (M, n, n), optional
        Full weight matrices, one per design. One matrix ``Q`` is passed as ``[Q]``.
    diagonals : array_like, shape (M, n), keyword-only, optional
        The diagonals of diagonal weights, one per design (row ``i`` means ``Q = np.diag(diagonals[i])``).
    method : {"auto", "regular", "canonical"}, optional
        The route, as :func:`lqsmc` (``"auto"`` chooses row by row; for ``m > 1`` the regular form is computed
        once and shared).
    on_error : {"raise", "nan"}, optional
        What a failed row does. ``"raise"`` (default): raise :class:`BatchDesignError` naming the first failed
        row, with every row's result (NaN where failed) and every reason attached. ``"nan"``: return the
        result with NaN rows; call again with ``"raise"`` (or catch it) for the reasons.

    Returns
    -------
    G : ndarray, shape (M, n) for one input, (M, m, n) for m > 1

    Raises
    ------
    BatchDesignError
        A row failed and ``on_error="raise"``.
    NotControllableError, ShapeError, NonFiniteError
        Problems with ``A`` and ``B`` (shared by every row); ``Qs`` not of shape ``(M, n, n)`` (a single
        ``(n, n)`` matrix included: the message says how to pass it) or ``diagonals`` not of shape ``(M, n)``;
        both or neither of them given.
    ParameterError
        A bad ``on_error``.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> A = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]]); B = np.array([1.0, 2, 3])
    >>> G = obdsmc.lqsmc_batch(A, B, diagonals=[[1.0, 10, 100], [1.0, 1, 1]])
    >>> bool(np.array_equal(G[0], obdsmc.lqsmc(A, B, np.diag([1.0, 10, 100]))))
    True
    >>> bool(np.array_equal(obdsmc.lqsmc_batch(A, B, [np.diag([1.0, 10, 100])])[0], G[0]))
    True
    """
    if (Qs is None) == (diagonals is None):
        raise ShapeError("Qs, diagonals: give exactly one of them: Qs=(M, n, n) full weight matrices or "
                         "diagonals=(M, n) diagonals of diagonal weights"
                         + (", not both" if Qs is not None else ""))
    if Qs is not None:
        return batch_result(*_lqsmc_full_rows(A, B, Qs, method=method), on_error)
    return batch_result(*_lqsmc_diagonal_rows(A, B, diagonals, method=method), on_error)


def _lqsmc_full_rows(A: Any, B: Any, Qs: Any, name: str = "Qs", method: str = "auto") -> tuple[F64, list[str]]:
    """``(G, reasons)`` of :func:`lqsmc_batch` for a stack ``(M, n, n)`` of full weights."""
    a = v.matrix(A, "A")
    q = v.array(Qs, name)
    n = a.shape[0] if a.ndim == 2 else 0
    if q.ndim == 2 and q.shape == (n, n):
        raise ShapeError(f"{name}: must be a stack of shape (M, {n}, {n}) of full weight matrices, got one "
                         f"{n}x{n} matrix; pass {name}=[Q] for a single weight matrix, or diagonals=... for rows "
                         f"that are diagonals")
    if q.ndim != 3 or q.shape[1:] != (n, n):
        raise ShapeError(f"{name}: must be a stack of shape (M, {n}, {n}) of full weight matrices, got shape "
                         f"{np.shape(Qs)}" + ("; for rows that are diagonals pass diagonals=..." if q.ndim == 2
                                              else ""))
    return _batch_rows(a, B, np.ascontiguousarray(q), method, _core.lqsmc_batch)


def _lqsmc_diagonal_rows(A: Any, B: Any, diagonals: Any, name: str = "diagonals",
                         method: str = "auto") -> tuple[F64, list[str]]:
    """``(G, reasons)`` of :func:`lqsmc_batch` for rows ``(M, n)`` of diagonals."""
    a = v.matrix(A, "A")
    d = v.array(diagonals, name)
    n = a.shape[0] if a.ndim == 2 else 0
    if d.ndim != 2 or d.shape[1] != n:
        raise ShapeError(f"{name}: must have shape (M, {n}), one diagonal per design, got shape "
                         f"{np.shape(diagonals)}" + ("; full weight matrices go in Qs" if d.ndim == 3 else ""))
    q = d[:, :, None] * np.eye(n)[None, :, :]
    return _batch_rows(a, B, np.ascontiguousarray(q), method, _core.lqsmc_batch)


def _batch_rows(a: np.ndarray, B: Any, data: np.ndarray, method: Any, design: Any) -> tuple[F64, list[str]]:
    """``(G, reasons)`` of a batch ``design(a, B, data, method) -> (G (M, m, n), estimates, reasons)``, each row
    by the rule of the single design (in the core): ``G`` is ``(M, n)`` for one input, ``(M, m, n)`` for several;
    one :class:`AccuracyWarning` for the rows whose estimate exceeds :data:`ACCURACY_LIMIT`."""
    b, m = _input_matrix(B)
    g3, est, reasons = design(a, b, data, _method(method))
    _warn_rows([i for i, r in enumerate(reasons) if not r and not est[i] <= ACCURACY_LIMIT], est)
    return (g3[:, 0, :] if m == 1 else g3), reasons


def lqsmc_rows(A: Any, B: Any, Qs: Any, name: str = "Qs") -> tuple[F64, list[str]]:
    """``(G, reasons)`` for the sweep grid key ``"Q"`` (:mod:`obdsmc.sweeps`): a grid axis always holds ``M``
    values, so its rank says what they are — ``(M, n, n)`` full weights or ``(M, n)`` diagonals; nothing is guessed
    from the shape of one matrix."""
    q = v.array(Qs, name)
    if q.ndim == 2:
        return _lqsmc_diagonal_rows(A, B, q, name)
    return _lqsmc_full_rows(A, B, q, name)


@_takes_system("B")
def place_g_batch(A: npt.ArrayLike, B: npt.ArrayLike, poles: npt.ArrayLike, *, on_error: OnError = "raise",
                  method: DesignMethod = "auto") -> F64:
    """:func:`place_g` for many pole sets on one plant, in parallel in Rust (the GIL is released).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, 1)
    poles : array_like, shape (M, n-m)
        One set of desired eigenvalues of the sliding motion per row; complex ones in conjugate pairs.
    on_error : {"raise", "nan"}, optional
        As :func:`lqsmc_batch`.
    method : {"auto", "regular", "canonical"}, optional
        The route, as :func:`place_g`.

    Returns
    -------
    G : ndarray, shape (M, n) for one input, (M, m, n) for m > 1

    Raises
    ------
    BatchDesignError
        A row failed and ``on_error="raise"``.
    NotControllableError, ShapeError, NonFiniteError
        Problems with ``A`` and ``B``, or ``poles`` not 2-D.
    ParameterError
        A bad ``on_error``.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> A = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]]); B = np.array([1.0, 2, 3])
    >>> obdsmc.place_g_batch(A, B, [[0.1, 0.8], [0.2 + 0.3j, 0.2 - 0.3j]]).shape
    (2, 3)
    """
    return batch_result(*place_g_rows(A, B, poles, method=method), on_error)


def place_g_rows(A: Any, B: Any, poles: Any, name: str = "poles", method: str = "auto") -> tuple[F64, list[str]]:
    """``(G, reasons)`` of :func:`place_g_batch`, the poles named ``name`` in errors (sweeps use it too)."""
    p = np.asarray(v.unmasked(poles, name))
    if p.ndim != 2 or p.dtype.kind not in "biufc":
        raise ShapeError(f"{name}: must be a 2-D array of numbers (one row of n-1 poles per design), got shape "
                         f"{p.shape}")
    return _batch_rows(v.matrix(A, "A"), B, np.ascontiguousarray(p, dtype=complex), method, _core.place_g_batch)
