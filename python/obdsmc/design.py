"""Chapter 3 of the thesis: the sliding hyperplane ``G``, its equivalent matrices and Theorem 1.

``place_g`` (Section 3.5.1) and ``lqsmc`` (Section 3.5.2) design ``G`` for ``m >= 1`` inputs, each by the
regular or the canonical route (:mod:`obdsmc.forms`); ``sliding_matrix`` and ``equivalent_matrix`` are ``A_s``
(3.11) and ``A_eq`` (3.12); ``design_report`` checks Theorem 1 and Conditions 1-2; ``place_g_batch`` and
``lqsmc_batch`` run many designs on one plant. Every function validates its input (see
:mod:`obdsmc._validate`), makes one call into the Rust core (:mod:`obdsmc._core`) and returns float64 NumPy
arrays. The sliding variable is ``s = G (xd - xh)``; ``f(A, B, ...)`` also takes ``f(sys, ...)``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Callable, Literal, cast

import numpy as np
import numpy.typing as npt

from obdsmc import _core
from obdsmc import _validate as v
from obdsmc._core import ObdsmcError, ParameterError, ShapeError
from obdsmc._typing import C128, F64
from obdsmc.system import takes_system

#: The routes of :func:`place_g`, :func:`lqsmc` and their batches (the core's ``Route``).
DesignMethod = Literal["auto", "regular", "canonical"]
#: What a batched design does with a row that fails.
OnError = Literal["raise", "nan"]

__all__ = [
    "AccuracyWarning",
    "BatchDesignError",
    "DesignReport",
    "design_report",
    "equivalent_matrix",
    "lqsmc",
    "lqsmc_batch",
    "place_g",
    "place_g_batch",
    "sliding_matrix",
]


#: Estimated relative error above which a design warns (:class:`AccuracyWarning`): fewer than about 6 digits.
ACCURACY_LIMIT: float = _core.ACCURACY_LIMIT


class AccuracyWarning(UserWarning):
    """A design keeps fewer than about 6 correct digits: its estimated relative error (in the message) exceeds
    ``1e-6``. The estimate comes from the conditioning of the problem itself (see :func:`place_g`,
    :func:`lqsmc`), not of the coordinates it was computed in."""


def warn_accuracy(est: float, what: str, stacklevel: int = 3) -> None:
    """An :class:`AccuracyWarning` when the estimated relative error ``est`` of the design ``what`` exceeds
    :data:`ACCURACY_LIMIT` (``stacklevel`` counted from this function)."""
    if not est <= ACCURACY_LIMIT:
        warnings.warn(f"{what}: the design keeps fewer than about 6 digits (estimated relative error {est:.1e}, from "
                      "the conditioning of the problem); check the result, or rescale the states and inputs",
                      AccuracyWarning, stacklevel=stacklevel)


def _warn_rows(rows: list[int], est: Any) -> None:
    """One :class:`AccuracyWarning` for the rows of a batch whose estimate exceeds the limit (not one per row)."""
    if rows:
        worst = max(rows, key=lambda r: float(est[r]))
        warnings.warn(f"{len(rows)} row(s) of the batch keep fewer than about 6 digits (the worst, row {worst}: "
                      f"estimated relative error {float(est[worst]):.1e}, from the conditioning of the problem); "
                      f"rows {rows[:10]}{' …' if len(rows) > 10 else ''}", AccuracyWarning, stacklevel=4)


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
    b = v.columns(B, "B")
    m = b.shape[1]
    how = _method(method)
    g, est = design(a, b, spec(), how)
    warn_accuracy(est, what, 4)  # past _surface and the design function
    return cast(F64, g[0] if m == 1 else g)


@takes_system("B")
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


@takes_system("B")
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


@takes_system("B")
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
    return _core.sliding_matrix(v.matrix(A, "A"), v.columns(B, "B"), v.rows(G, "G"))


@takes_system("B")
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
    b = v.columns(B, "B")
    return _core.equivalent_matrix(v.matrix(A, "A"), b, v.rows(G, "G"), _gammas(gamma, b.shape[1]))


def _gammas(gamma: Any, m: int, name: str = "gamma") -> np.ndarray:
    """``gamma`` as ``m`` floats: a scalar is broadcast, else it must have length ``m`` (one input: a scalar)."""
    if m == 1:
        return np.array([v.scalar(gamma, name)])
    g = np.atleast_1d(v.array(gamma, name)).astype(float)
    if g.ndim != 1 or g.size not in (1, m):
        raise ShapeError(f"{name}: must be a scalar or have one entry per input (m = {m}), got shape {np.shape(gamma)}")
    return np.ascontiguousarray(np.broadcast_to(g, (m,)))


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


@takes_system("B")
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
    b = v.columns(B, "B")
    m = b.shape[1]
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
    d = _core.design_report(a, b, v.rows(G, "G"), gam)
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


@takes_system("B")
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
    b = v.columns(B, "B")
    m = b.shape[1]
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


@takes_system("B")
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
