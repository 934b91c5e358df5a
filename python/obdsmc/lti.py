"""Linear time-invariant utilities with MATLAB's names: ``ctrb``, ``obsv``, ``acker``, ``dare``, ``dlqr``, ``c2d``.

The tools Chapter 3 builds on and Section 4.1 discretises with. Sign conventions follow MATLAB: state feedback
is ``u = -K x`` with closed loop ``A - B K``. Every function validates its input (see :mod:`obdsmc._validate`),
makes one call into the Rust core (:mod:`obdsmc._core`; ``c2d``'s ``"foh"``, ``"tustin"`` and ``"impulse"``
are computed with scipy) and returns float64 NumPy arrays; ``f(A, B, ...)`` also takes ``f(sys, ...)``.
"""

from __future__ import annotations

from typing import Any, Literal, overload

import numpy as np
import numpy.typing as npt

from obdsmc import _core
from obdsmc import _validate as v
from obdsmc._core import ParameterError, ShapeError
from obdsmc._typing import C128, F64
from obdsmc.system import Model, StateSpaceLike, is_system, system_arrays, system_names, takes_system

#: The discretisation methods :func:`c2d` takes.
C2DMethod = Literal["zoh", "foh", "tustin", "bilinear", "impulse"]

__all__ = ["acker", "c2d", "ctrb", "dare", "dlqr", "obsv"]


@takes_system("B", discrete=False)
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
    return _core.ctrb(v.matrix(A, "A"), v.columns(B, "B"))


@takes_system("C", discrete=False)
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
    c = v.rows(C, "C")
    if a.ndim == 2 and c.shape[1] != a.shape[0]:
        raise ShapeError(f"C: must have {a.shape[0]} columns (one per state), got shape {c.shape}")
    # (A^T)^i C^T = (C A^i)^T: the transposed controllability matrix of the dual pair (A^T, C^T).
    return np.ascontiguousarray(_core.ctrb(np.ascontiguousarray(a.T), np.ascontiguousarray(c.T)).T)


@takes_system("B")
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


@takes_system("B")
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
    return v.matrix(A, "A"), v.columns(B, "B"), v.matrix(Q, "Q"), v.weight(R, "R")


@takes_system("B")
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
    one_d = v.array(Bc, "Bc").ndim == 1
    b2 = v.columns(Bc, "Bc")
    ts = v.scalar(Ts, "Ts")
    with_output = Cc is not None
    if with_output:
        c_one_d = v.array(Cc, "Cc").ndim == 1
        c2 = v.rows(Cc, "Cc")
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
        v.finite(ac, "Ac")
        v.finite(b2, "Bc")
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
