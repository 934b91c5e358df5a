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
