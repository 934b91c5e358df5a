"""Plain-NumPy helpers shared by the test suites (deliberately independent of obdsmc): tolerances and condition
estimates, eigenvalue matching, seeded random systems with hand-made designs, and the loop written from its
equations."""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy import signal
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


# --- seeded random systems ------------------------------------------------------------------------------------------


def scaled_system(rng, n, m, p, radius):
    """A random ``(A, B, C)`` of ``n`` states, ``m`` inputs and ``p`` outputs (``B`` is ``(n, m)``, ``C`` is
    ``(p, n)``), ``A`` scaled to the spectral radius ``radius``; drawn in the order ``A, B, C``."""
    A = rng.standard_normal((n, n))
    A *= radius / max(abs(np.linalg.eigvals(A)))
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    return A, B, C


def user_shapes(B, C):
    """``B`` and ``C`` as users write them: a single input's ``B`` and a single output's ``C`` are 1-D."""
    return (B[:, 0] if B.shape[1] == 1 else B), (C[0] if C.shape[0] == 1 else C)


def random_loop(rng, n, m, p, *, radius=0.9):
    """A random stable-ish ``(n, m, p)`` system (:func:`scaled_system`), a hand-made surface ``G = B' + 0.3 R``
    (so that ``G B`` is well conditioned) and an observer gain placed on the dual with
    ``scipy.signal.place_poles`` (``A - H C`` has the eigenvalues ``linspace(0.1, 0.5, n)``): ``A, B, C, G, H``."""
    A, B, C = scaled_system(rng, n, m, p, radius)
    G = B.T + 0.3 * rng.standard_normal((m, n))
    poles = np.linspace(0.1, 0.5, n)
    H = signal.place_poles(A.T, C.T, poles).gain_matrix.T
    return A, B, C, G, H


def flat(a, k):
    """A trajectory's signal as ``(N, k)``: a single channel's 1-D array becomes one column."""
    return np.asarray(a).reshape(len(a), k)


def assert_matches(tr, want, m, p):
    """A trajectory's ``u``, ``y``, ``s`` against a transcription's ``want = (u, y, s)`` to 1e-12 of their
    scale."""
    for name, got, ref, k in (("u", tr.u, want[0], m), ("y", tr.y, want[1], p), ("s", tr.s, want[2], m)):
        got = flat(got, k)
        scale = max(1.0, float(np.max(np.abs(ref))))
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * scale, err_msg=name)


# --- the loop from its equations ------------------------------------------------------------------------------------


def numpy_loop(A, B, C, G, H, K, phi, xd, Ap, Bp, Cp, *, d=0, din=0, dc=0, predictor=False, x0=None, xh0=None,
               w=None, v=None, u_max=None):
    """The loop of rust/sim/step.rs written from its equations with whole histories, and (G B) solved each step:
    controls (N, m), measurements (N, p), sliding variables (N, m), plant and observer states."""
    n, m = B.shape
    p = C.shape[0]
    N = xd.shape[0] - 1
    x = np.zeros(Ap.shape[0]) if x0 is None else np.array(x0, float)
    xh = np.zeros(n) if xh0 is None else np.array(xh0, float)
    F = A - H @ C
    GB = G @ B
    us, ys, ss, xs, xhs = [], [], [], [], []

    def u_at(i):
        return us[i] if i >= 0 else np.zeros(m)

    for k in range(N):
        xs.append(x.copy())
        y = Cp @ x + (0 if v is None else v[k])
        if k >= 1:
            j = k - 1 - d
            yo = ys[j] if j >= 0 else np.zeros(p)
            xh = F @ xh + B @ u_at(j - dc) + H @ yo
        est = xh.copy()
        if predictor:
            for j in range(k - d, k):
                est = A @ est + B @ u_at(j - dc)
        s = G @ (xd[k] - est)
        rhs = G @ ((np.eye(n) - A) @ est + xd[k + 1] - xd[k]) + K * np.clip(s / phi, -1, 1)
        u = np.linalg.solve(GB, rhs)
        if u_max is not None:
            u = np.clip(u, -u_max, u_max)
        us.append(u)
        ys.append(y)
        ss.append(s)
        xhs.append(xh.copy())
        x = Ap @ x + Bp @ (u_at(k - din - dc) + (0 if w is None else w[k]))
    return np.array(us), np.array(ys), np.array(ss), np.array(xs), np.array(xhs)


def numpy_loop_matrix(A, B, C, G, H, K, phi, Ap, Bp, Cp, d, din):
    """The boundary-layer loop matrix from the equations (no computational delay, no predictor):
    ζ = [x; xh; u(k-1) … u(k-Du); y(k-1) … y(k-d)]."""
    n, m = B.shape
    p, n_p = C.shape[0], Ap.shape[0]
    L = np.linalg.solve(G @ B, np.diag(1 - K / phi) @ G - G @ A)
    du = max(d, din)
    dim = n_p + n + m * du + p * d
    M = np.zeros((dim, dim))
    ix, ie, iu, iy = 0, n_p, n_p + n, n_p + n + m * du
    M[ix:ie, ix:ie] = Ap
    if din == 0:
        M[ix:ie, ie:iu] = Bp @ L
    else:
        M[ix:ie, iu + (din - 1) * m:iu + din * m] = Bp
    M[ie:iu, ie:iu] = A - H @ C
    if d == 0:
        M[ie:iu, ie:iu] += B @ L
        M[ie:iu, ix:ie] = H @ Cp
    else:
        M[ie:iu, iu + (d - 1) * m:iu + d * m] = B
        M[ie:iu, iy + (d - 1) * p:iy + d * p] = H
    if du:
        M[iu:iu + m, ie:iu] = L
        M[iu + m:iy, iu:iy - m] = np.eye(m * (du - 1))
    if d:
        M[iy:iy + p, ix:ie] = Cp
        M[iy + p:, iy:dim - p] = np.eye(p * (d - 1))
    return M


def coefficients(fc, Ts):
    """The high-pass of ``reaching_metrics`` (``rust/sim/reaching.rs``), written out: ``b0, b1, b2, a1, a2``."""
    c = np.tan(np.pi * fc * Ts)
    nu = 1.0 / (1.0 + np.sqrt(2.0) * c + c * c)
    return nu, -2.0 * nu, nu, 2.0 * (c * c - 1.0) * nu, (1.0 - np.sqrt(2.0) * c + c * c) * nu


def numpy_reaching(s, u, width, tail, fc, Ts, steps):
    """The three metrics from their definitions, with the core's operations in its order."""
    s, u = np.asarray(s).reshape(len(s), -1), np.asarray(u).reshape(len(u), -1)
    b0, b1, b2, a1, a2 = coefficients(fc, Ts)
    k_t = min(int(np.floor((1.0 - tail) * steps)), steps - 1)
    out = {"settled_step": [], "tail_band": [], "hf_energy": []}
    for i in range(s.shape[1]):
        outside = [k for k in range(len(s)) if abs(s[k, i]) > width[i]]
        last = outside[-1] + 1 if outside else 0
        out["settled_step"].append(np.inf if last == len(s) else float(last))
        out["tail_band"].append(max([0.0] + [abs(s[k, i]) for k in range(len(s)) if k >= k_t]))
        z1, z2, e = -(b0 * u[0, i]), b2 * u[0, i], 0.0
        for x in u[:, i]:
            h = b0 * x + z1
            z1 = b1 * x - a1 * h + z2
            z2 = b2 * x - a2 * h
            e = e + h * h
        out["hf_energy"].append(e * Ts)
    return {k: np.array(v) for k, v in out.items()}
