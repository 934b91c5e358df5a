"""What the design tests compare against, written from numpy, scipy, python-control and mpmath only: the
appendix routines ``place_g.m`` and ``lqsmc.m`` transcribed, the regular form by NumPy's QR, condition estimates
and tolerances, and the seeded random draws of the reference, property and adversarial sections (only
``beam_arrays``, ``eig_aeq`` and ``assumed_lqsmc_condition`` call obdsmc, to build data or a condition estimate).

Random systems: ``A`` has N(0, 1) entries scaled by ``1/sqrt(n)`` (spectral radius about 1: a mix of stable and
unstable plants), ``B`` has N(0, 1) entries; a draw is redrawn (deterministically, or skipped with hypothesis's
``assume``) until ``cond(ctrb(A, B)) <= 1e6``, so every problem is well conditioned.
"""

from __future__ import annotations

import control
import numpy as np
import scipy.linalg as sla
from hypothesis import assume, HealthCheck, settings, strategies as st

import obdsmc
from obdsmc import models

import mp_reference as R
from numerics import conjugate_poles, dare_condition, eig_condition, min_separation, rtol_for

# The Section 3.5 example: A, B and the weight of Section 3.5.2.
THESIS_A = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]])
THESIS_B = np.array([1.0, 2, 3])
THESIS_Q = np.diag([1.0, 10, 100])


# --- the reference sections: orders, seeds, tolerances, draws -------------------------------------------------------

ORDERS = list(range(2, 9))
SEEDS = list(range(5))
CTRB_COND_MAX = 1e6


def assert_rel_close(actual, expected, kappa=1.0, what=""):
    actual = np.asarray(actual, dtype=complex if np.iscomplexobj(actual) else float)
    expected = np.asarray(expected)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    err = np.linalg.norm(actual - expected)
    scale = np.linalg.norm(expected)
    tol = rtol_for(kappa)
    assert err <= tol * scale, (
        f"{what}: ||x - y|| / ||y|| = {err / scale:.3e} exceeds {tol:.1e} (condition estimate {kappa:.2e})"
    )


def random_system(n: int, seed: int, m: int = 1, salt: int = 0):
    """A controllable ``(A, B)`` with ``cond(ctrb) <= 1e6``, ``B`` of shape ``(n,)`` for ``m == 1``; and the rng."""
    rng = np.random.default_rng([2024, salt, n, m, seed])
    for _ in range(1000):
        A = rng.standard_normal((n, n)) / np.sqrt(n)
        B = rng.standard_normal((n, m))
        if np.linalg.cond(control.ctrb(A, B)) <= CTRB_COND_MAX:
            return A, (B[:, 0] if m == 1 else B), rng
    raise AssertionError("no well-conditioned draw")  # pragma: no cover


def random_psd(rng, n: int, rank: int | None = None):
    L = rng.standard_normal((n, rank if rank is not None else n))
    return L @ L.T + (0.1 * np.eye(n) if rank is None else 0.0)


def random_poles(rng, k: int, radius: float = 0.95):
    """``k`` desired eigenvalues inside the unit circle, complex ones in conjugate pairs, pairwise >= 0.05 apart."""
    for _ in range(1000):
        p = conjugate_poles(rng, k, radius)
        if min_separation(p) >= 0.05:
            return p
    raise AssertionError("no separated poles")  # pragma: no cover


def ctrb_cond(A, B) -> float:
    return float(np.linalg.cond(control.ctrb(A, np.reshape(B, (A.shape[0], -1)))))


# --- the appendix routines, transcribed (MATLAB -> NumPy / python-control), and other references --------------------


def ref_canonical(A, B):
    """``place_g.m`` lines 1-7: ``Cx = ctrb(A,B)``, ``pol = real(poly(eig(A)))``, companion ``Aw``,
    ``T = Cx inv(Cw)``."""
    n = A.shape[0]
    Cx = control.ctrb(A, np.reshape(B, (n, 1)))
    pol = np.real(np.poly(np.linalg.eigvals(A)))
    Aw = np.vstack([np.hstack([np.zeros((n - 1, 1)), np.eye(n - 1)]), np.flip(-pol[1 : n + 1])[None, :]])
    Bw = np.vstack([np.zeros((n - 1, 1)), [[1.0]]])
    Cw = control.ctrb(Aw, Bw)
    T = Cx @ np.linalg.inv(Cw)
    return T, Aw, pol


def ref_lqsmc_parts(A, B, Q):
    """Appendix ``lqsmc.m`` up to the reduced LQ problem: ``(T, Ahat, A12, Qhat, Q22, Q21)``.

    MATLAB's ``dlqr`` accepts ``Qhat`` with round-off asymmetry, python-control does not, so ``Qw`` and ``Qhat``
    are symmetrised (a change below round-off).
    """
    n = A.shape[0]
    T, Aw, _ = ref_canonical(A, B)
    A11 = Aw[: n - 1, : n - 1]
    A12 = Aw[: n - 1, n - 1 :]
    Qw = T.T @ Q @ T
    Qw = (Qw + Qw.T) / 2
    Q11 = Qw[: n - 1, : n - 1]
    Q12 = Qw[: n - 1, n - 1 :]
    Q21 = Q12.T
    Q22 = Qw[n - 1, n - 1]
    Qhat = Q11 - Q12 @ Q21 / Q22
    Qhat = (Qhat + Qhat.T) / 2
    Ahat = A11 - A12 @ Q21 / Q22
    return T, Ahat, A12, Qhat, Q22, Q21


def ref_lqsmc(A, B, Q):
    """Appendix ``lqsmc.m``."""
    T, Ahat, A12, Qhat, Q22, Q21 = ref_lqsmc_parts(A, B, Q)
    gain, _, _ = control.dlqr(Ahat, A12, Qhat, np.array([[Q22]]))
    F = np.ravel(gain) + np.ravel(Q21) / Q22
    return np.concatenate([F, [1.0]]) @ np.linalg.inv(T)


def beam_arrays():
    """The Section 4.1 beam discretised by c2d: the arrays ``(A, B, C)``."""
    Ac, Bc, C = models.flexible_beam_continuous()
    A, B = obdsmc.c2d(Ac, Bc, 0.02)
    return A, B, C


def eig_aeq(A, B, G, K, phi):
    """The eigenvalues of obdsmc's ``A_eq`` for ``gamma = 1 - K / phi``, sorted."""
    return np.sort_complex(np.linalg.eigvals(obdsmc.equivalent_matrix(A, B, G, 1 - K / phi)))


# --- the property sections ------------------------------------------------------------------------------------------

EPS = np.finfo(float).eps
PROPERTY_SETTINGS = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


DRAWN_ORDERS = st.integers(min_value=2, max_value=8)
DRAWN_SEEDS = st.integers(min_value=0, max_value=2**63 - 1)


def ctrb_np(A, B):
    n = A.shape[0]
    B = np.reshape(B, (n, -1))
    blocks = [B]
    for _ in range(n - 1):
        blocks.append(A @ blocks[-1])
    return np.hstack(blocks)


def draw_system(n, seed, m=1):
    """``(A, B, rng)``; ``B`` has shape ``(n,)`` when ``m == 1``. Assumes a well-conditioned controllability matrix."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) / np.sqrt(n)
    B = rng.standard_normal((n, m))
    kc = np.linalg.cond(ctrb_np(A, B))
    assume(kc <= CTRB_COND_MAX)
    return A, (B[:, 0] if m == 1 else B), rng


def draw_poles(rng, k, radius=0.95):
    """``k`` eigenvalues inside the unit circle, complex ones in conjugate pairs, pairwise >= 0.05 apart."""
    p = conjugate_poles(rng, k, radius)
    assume(min_separation(p) >= 0.05)
    return p


def draw_psd(rng, n, definite=True):
    L = rng.standard_normal((n, n))
    return L @ L.T + (0.1 * np.eye(n) if definite else 0.0)


def spectrum_tolerance(M, data_rel_error) -> float:
    """Allowance for ``eig(M)`` when ``M`` is known to relative accuracy ``data_rel_error`` (100x first order)."""
    return 100 * eig_condition(M) * max(1.0, np.linalg.norm(M, 2)) * max(EPS, data_rel_error)


def rel_err(x, y) -> float:
    return float(np.linalg.norm(np.asarray(x) - np.asarray(y)) / np.linalg.norm(y))


def draw_dare_condition(A, B, Q, R) -> float:
    """The DARE condition estimate (from SciPy's solution); assumes it is at most 1e8."""
    P = sla.solve_discrete_are(A, np.reshape(B, (A.shape[0], -1)), Q, np.atleast_2d(R))
    kappa = dare_condition(A, B, Q, R, P)
    assume(kappa <= 1e8)
    return kappa


def assumed_lqsmc_condition(A, B, Q) -> float:
    """``cond(T)`` plus the DARE condition of the reduced LQ problem of lqsmc (computed with SciPy); assumes it
    is at most 1e8."""
    n = A.shape[0]
    cf = obdsmc.canonical_form(A, B)
    Qw = cf.T.T @ Q @ cf.T
    Qw = (Qw + Qw.T) / 2
    q22 = Qw[-1, -1]
    q21 = Qw[-1, : n - 1][None, :]
    a12 = cf.A12[:, None]
    ahat = cf.A11 - a12 @ q21 / q22
    qhat = Qw[: n - 1, : n - 1] - q21.T @ q21 / q22
    qhat = (qhat + qhat.T) / 2
    P = sla.solve_discrete_are(ahat, a12, qhat, np.array([[q22]]))
    kappa = cf.cond + dare_condition(ahat, a12, qhat, q22, P)
    assume(kappa <= 1e8)
    return kappa


# --- the regular form by NumPy, and the systems of the sections for several inputs ----------------------------------


def random_pair(rng, n, m):
    return rng.normal(size=(n, n)) / np.sqrt(n), rng.normal(size=(n, m))


def numpy_regular(B):
    """An orthogonal T with T B = [0; B2], by NumPy's complete QR (independent of the core's Householder)."""
    n, m = B.shape
    Q, _ = np.linalg.qr(B, mode="complete")
    T = np.roll(Q.T, -m, axis=0)
    return T, (T @ B)[n - m:]


def sliding_gain(B, G):
    """M = S2^-1 S1 of a surface G (m x n) on NumPy's regular form (any orthogonal T with T B = [0; B2] gives
    the same sliding motion up to an orthogonal change of z1)."""
    n, m = B.shape
    T, _ = numpy_regular(B)
    S = G @ T.T
    return T, np.linalg.solve(S[:, n - m:], S[:, :n - m])


def chain(N=8, Ts=0.01):
    n = 2 * N
    K = np.diag(np.r_[2.0 * np.ones(N - 1), 1.0]) - np.diag(np.ones(N - 1), 1) - np.diag(np.ones(N - 1), -1)
    Ac = np.zeros((n, n))
    Ac[:N, N:] = np.eye(N)
    Ac[N:, :N] = -K
    Bc = np.zeros((n, 1))
    Bc[N, 0] = 1.0
    return obdsmc.c2d(Ac, Bc, Ts)


def graded_pair(rng, n, decades=4.0):
    """A random single-input pair with graded state scales ``D^-1 A D``, ``D`` over ``decades`` decades."""
    A, B = random_pair(rng, n, 1)
    d = 10.0 ** np.linspace(-decades / 2, decades / 2, n)
    return A * d[None, :] / d[:, None], B / d[:, None]


# --- the adversarial sections ---------------------------------------------------------------------------------------

ADVERSARIAL_SETTINGS = settings(max_examples=40, deadline=None, derandomize=True, database=None,
                                suppress_health_check=[HealthCheck.too_slow])
# Scales over 600 decades, for the scale-invariance checks.
SCALES = st.floats(-300, 300).map(lambda e: 10.0 ** e)
