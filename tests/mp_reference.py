"""High-precision references for the surface designs (tests and benches/accuracy.py only), in mpmath.

Independent of obdsmc's arithmetic: the orthogonal transform is mpmath's QR of ``B``, the reduced Riccati
equation is solved by Newton-Hewer iteration (each Stein equation by Smith's doubling) at ``DPS`` digits, started
from any stabilising gain (Newton's fixed point is the exact solution whatever the start).
"""

from __future__ import annotations

import mpmath as mp
import numpy as np

DPS = 50


def _m(x: np.ndarray) -> mp.matrix:
    x = np.atleast_2d(np.asarray(x, dtype=float))
    return mp.matrix([[mp.mpf(float(v)) for v in row] for row in x])


def _np(x: mp.matrix) -> np.ndarray:
    return np.array([[float(x[i, j]) for j in range(x.cols)] for i in range(x.rows)])


def _stein(F: mp.matrix, M: mp.matrix) -> mp.matrix:
    """``X = F' X F + M`` by Smith's doubling (``rho(F) < 1``)."""
    X, Fk = M.copy(), F.copy()
    for _ in range(200):
        step = Fk.T * X * Fk
        X = X + step
        Fk = Fk * Fk
        if mp.mnorm(step, 1) <= mp.mpf(10) ** (-DPS + 5) * mp.mnorm(X, 1) or mp.mnorm(Fk, 1) < mp.mpf(10) ** (-3 * DPS):
            return X
    raise RuntimeError("Smith's doubling did not converge (closed loop not stable?)")


def regular_transform(B: np.ndarray) -> mp.matrix:
    """An orthogonal ``T`` with ``T B = [0; B2]`` at ``DPS`` digits (mpmath QR, the first ``m`` rows moved last)."""
    n, m = B.shape
    Q, _ = mp.qr(_m(B), mode="full")
    Qt = Q.T
    T = mp.matrix(n, n)
    for i in range(n):
        for j in range(n):
            T[i, j] = Qt[(i + m) % n, j]
    return T


def lqsmc(A: np.ndarray, B: np.ndarray, Q: np.ndarray, K0: np.ndarray) -> np.ndarray:
    """The LQ-optimal surface ``G`` (``m x n``, ``G B = I``) at ``DPS`` digits; ``K0`` a stabilising gain of the
    reduced problem (any, e.g. from a double-precision design: only the start of Newton's iteration)."""
    with mp.workdps(DPS):
        n, m = B.shape
        k = n - m
        T = regular_transform(B)
        Az = T * _m(A) * T.T
        Qz = T * _m(Q) * T.T
        Bz = T * _m(B)
        A11, A12 = Az[0:k, 0:k], Az[0:k, k:n]
        Q11, Q12, Q22 = Qz[0:k, 0:k], Qz[0:k, k:n], Qz[k:n, k:n]
        L = mp.inverse(Q22) * Q12.T
        Ah, Qh = A11 - A12 * L, Q11 - Q12 * L
        Kg = _m(K0)
        for _ in range(60):
            F = Ah - A12 * Kg
            P = _stein(F, Qh + Kg.T * Q22 * Kg)
            Kn = mp.inverse(Q22 + A12.T * P * A12) * (A12.T * P * Ah)
            d = mp.mnorm(Kn - Kg, 1)
            Kg = Kn
            if d <= mp.mpf(10) ** (-DPS + 8) * (1 + mp.mnorm(Kg, 1)):
                break
        M = Kg + L
        S = mp.matrix(m, n)
        for i in range(m):
            for j in range(k):
                S[i, j] = M[i, j]
            S[i, k + i] = 1
        B2 = Bz[k:n, 0:m]
        G = mp.inverse(B2) * S * T
        return _np(G)


def reduced_start(A: np.ndarray, B: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """A stabilising start for :func:`lqsmc`: the gain of the reduced problem by SciPy in double precision."""
    from scipy import linalg

    n, m = B.shape
    k = n - m
    T = _np(regular_transform(B))
    Az, Qz = T @ A @ T.T, T @ Q @ T.T
    A11, A12 = Az[:k, :k], Az[:k, k:]
    Q11, Q12, Q22 = Qz[:k, :k], Qz[:k, k:], Qz[k:, k:]
    L = np.linalg.solve(Q22, Q12.T)
    Ah, Qh = A11 - A12 @ L, Q11 - Q12 @ L
    P = linalg.solve_discrete_are(Ah, A12, (Qh + Qh.T) / 2, Q22)
    return np.linalg.solve(Q22 + A12.T @ P @ A12, A12.T @ P @ Ah)


def sliding_poles(A: np.ndarray, B: np.ndarray, G: np.ndarray) -> list[complex]:
    """The ``n - m`` eigenvalues of the sliding motion of a double-precision ``G`` (``m x n``), computed at ``DPS``
    digits: ``eig(A11 - A12 M)`` with ``M = S2^-1 S1`` for ``S = G T'`` on the regular form."""
    with mp.workdps(DPS):
        n, m = B.shape
        k = n - m
        T = regular_transform(B)
        Az = T * _m(A) * T.T
        S = _m(G) * T.T
        M = mp.inverse(S[0:m, k:n]) * S[0:m, 0:k]
        if k == 0:
            return []
        E = mp.eig(Az[0:k, 0:k] - Az[0:k, k:n] * M, left=False, right=False)
        while isinstance(E, (tuple, list)) and len(E) and isinstance(E[0], (tuple, list)):
            E = E[0]
        return [complex(z) for z in E]


def pole_error(placed: list[complex], poles: np.ndarray) -> float:
    """Largest relative distance ``|z - p| / max(1, |p|)`` under a greedy pairing."""
    rest = list(placed)
    worst = 0.0
    for p in sorted(np.asarray(poles, dtype=complex), key=lambda z: (z.real, z.imag)):
        i = int(np.argmin([abs(z - p) for z in rest]))
        worst = max(worst, abs(rest.pop(i) - p) / max(1.0, abs(p)))
    return worst
