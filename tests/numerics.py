"""Plain-NumPy helpers shared by the reference and property suites (deliberately independent of obdsmc)."""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy.optimize import linear_sum_assignment


def rtol_for(kappa: float) -> float:
    """The relative tolerance for a problem with condition estimate ``kappa``: no float64 implementation is more
    accurate than about ``eps * kappa``, so ``1e-13 * kappa`` (about ``450 eps kappa``), and at least ``1e-9``."""
    return max(1e-9, 1e-13 * float(kappa))


def match_distance(a, b) -> float:
    """Largest distance under the optimal one-to-one pairing of two lists of eigenvalues."""
    a = np.asarray(a, dtype=complex).ravel()
    b = np.asarray(b, dtype=complex).ravel()
    assert a.shape == b.shape
    d = np.abs(a[:, None] - b[None, :])
    r, c = linear_sum_assignment(d)
    return float(d[r, c].max())


def eig_condition(M) -> float:
    """Largest eigenvalue condition number ``1 / |y_i^H x_i|`` (unit left and right eigenvectors; ``inf`` for a
    defective matrix)."""
    _, vl, vr = sla.eig(M, left=True, right=True)
    with np.errstate(divide="ignore"):
        return float(np.max(1.0 / np.abs(np.sum(vl.conj() * vr, axis=0))))


def dare_condition(A, B, Q, R, P) -> float:
    """First-order normwise condition estimate of the DARE at its solution ``P``.

    The Frechet derivative of the Riccati map in ``P`` is the Stein operator ``X -> X - Acl' X Acl``
    (``Acl = A - B K``); perturbations of ``Q`` and ``A`` of relative size ``eps`` move ``P`` by about
    ``||Stein^-1|| (||Q|| + 2 ||A|| ||P|| ||Acl||) eps``.
    """
    n = A.shape[0]
    B = np.reshape(B, (n, -1))
    R = np.atleast_2d(R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    Acl = A - B @ K
    sep_inv = 1.0 / np.linalg.svd(np.eye(n * n) - np.kron(Acl.T, Acl.T), compute_uv=False)[-1]
    nrm = np.linalg.norm
    return float(sep_inv * (nrm(Q) + 2 * nrm(A) * nrm(P) * nrm(Acl)) / nrm(P))


def conjugate_poles(rng, k: int, radius: float = 0.95) -> np.ndarray:
    """``k`` eigenvalues inside the unit circle, complex ones in conjugate pairs (not checked for separation)."""
    out: list[complex] = []
    while len(out) < k:
        if k - len(out) >= 2 and rng.random() < 0.5:
            z = rng.uniform(0.1, radius) * np.exp(1j * rng.uniform(0.1, np.pi - 0.1))
            out += [z, np.conj(z)]
        else:
            out.append(complex(rng.uniform(-radius, radius)))
    return np.array(out)


def min_separation(p) -> float:
    """The smallest distance between two of the eigenvalues ``p`` (infinite for fewer than two)."""
    k = len(p)
    return float(np.min(np.abs(p[:, None] - p[None, :]) + 9 * np.eye(k))) if k >= 2 else np.inf
