"""Observer gains for the prediction observer (3.2), ``xh(k) = (A - H C) xh(k-1) + B u(k-1) + H y(k-1)``.

``observer_gain`` places the eigenvalues of ``A - H C``; ``kalman_gain`` is the steady-state Kalman gain in
that same prediction form. Both take ``p >= 1`` outputs (``C`` of shape ``(n,)`` or ``(p, n)``) and return
``H`` of shape ``(n,)`` for one output, ``(n, p)`` for several; ``f(A, C, ...)`` also takes ``f(sys, ...)``.
"""

from __future__ import annotations

import numpy.typing as npt

from obdsmc import _core
from obdsmc import _validate as v
from obdsmc._typing import F64
from obdsmc.design import warn_accuracy
from obdsmc.system import takes_system

__all__ = ["kalman_gain", "observer_gain"]


@takes_system("C")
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
    c = v.rows(C, "C")
    h, est = _core.observer_gain(v.matrix(A, "A"), c, v.poles(poles))
    warn_accuracy(est, "observer_gain")
    return h[:, 0] if c.shape[0] == 1 else h


@takes_system("C")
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
    c = v.rows(C, "C")
    h = _core.kalman_gain(v.matrix(A, "A"), c, v.matrix(Qn, "Qn"), v.weight(Rn, "Rn"))
    return h[:, 0] if c.shape[0] == 1 else h
