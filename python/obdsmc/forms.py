"""The coordinates the surface designs work in: the orthogonal regular form and the controller-canonical form.

The regular form ``T B = [0; B2]`` (``T`` orthogonal) serves ``m >= 1`` inputs and is the default route of
:func:`obdsmc.place_g` and :func:`obdsmc.lqsmc`; the controller-canonical form of Section 3.5.1 (single input)
is the route of the thesis's appendix routines.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from obdsmc import _core
from obdsmc import _validate as v
from obdsmc._typing import F64
from obdsmc.system import takes_system

__all__ = ["CanonicalForm", "RegularForm", "canonical_form", "regular_form"]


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


@takes_system("B")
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
    b = v.columns(B, "B")
    m = b.shape[1]
    t, az, b2, cond_b, pbh = _core.regular_form(a, b)
    k = a.shape[0] - m
    return RegularForm(T=t, A=az, B2=b2, A11=az[:k, :k], A12=az[:k, k:], cond_B=cond_b, pbh=pbh)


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


@takes_system("B")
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
