"""The discrete algebraic Riccati equation: ``dare`` and ``dlqr`` against SciPy and python-control, by their
residual on random systems, against 40-digit mpmath and the SLICOT DAREX collection, and on badly scaled data."""

from __future__ import annotations

import control
import mpmath
import numpy as np
import pytest
import scipy.linalg
import scipy.linalg as sla
from hypothesis import assume, given, strategies as st

import obdsmc

from independent import (ADVERSARIAL_SETTINGS, assert_rel_close, draw_dare_condition, draw_psd, draw_system,
                         DRAWN_ORDERS, DRAWN_SEEDS, EPS, ORDERS, PROPERTY_SETTINGS, random_psd, random_system,
                         rel_err, SEEDS, spectrum_tolerance, THESIS_A, THESIS_B)
from numerics import dare_condition, eig_condition, match_distance, rtol_for


def _dare_case(n, seed, m, rank=None):
    """A random DARE with its condition estimate at most 1e6 (redrawn deterministically otherwise)."""
    for salt in range(50):
        A, B, rng = random_system(n, seed, m=m, salt=salt)
        Q = random_psd(rng, n, rank)
        if m == 1:
            R = float(rng.uniform(0.1, 10.0))
        else:
            W = rng.standard_normal((m, m))
            R = W @ W.T + 0.5 * np.eye(m)
        P = sla.solve_discrete_are(A, np.reshape(B, (n, m)), Q, np.atleast_2d(R))
        kappa = dare_condition(A, B, Q, R, P)
        if kappa <= 1e6:
            return A, B, Q, R, P, kappa
    raise AssertionError("no well-conditioned DARE")  # pragma: no cover


def riccati_residual(A, B, Q, R, P):
    n = A.shape[0]
    B = np.reshape(B, (n, -1))
    R = np.atleast_2d(R)
    return A.T @ P @ A - P - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A) + Q


def residual_tolerance(A, Q, P, kappa) -> float:
    """Allowance for ``||Riccati residual||``: round-off in the terms of the equation (``~ ||Q|| + ||A||^2 ||P||``),
    more for ill-conditioned problems. Measured on 6000 random draws: at most 0.22 of this (SciPy: 0.32)."""
    scale = np.linalg.norm(Q) + np.linalg.norm(A, 2) ** 2 * np.linalg.norm(P)
    return 1e-12 * scale * max(1.0, kappa / 1e4)




def greedy_match_distance(a, b):
    """Largest distance under a greedy nearest pairing of two spectra."""
    a, b = list(np.asarray(a, complex)), list(np.asarray(b, complex))
    worst = 0.0
    for z in sorted(a, key=lambda z: min(abs(z - w) for w in b)):
        j = int(np.argmin([abs(z - w) for w in b]))
        worst = max(worst, abs(z - b.pop(j)))
    return worst


def residual(A, B, Q, R, P):
    """scipy's residual matrix ``A'PA - P + Q - A'PB (R + B'PB)^-1 B'PA``."""
    return A.T @ P @ A - P + Q - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)


# Eigenvalues: repeated, defective, zero and companion spectra, orders 1..12, against numpy (LAPACK dgeev)
def eigenvalues(M):
    """The core's eigenvalues of a matrix with spectral radius < 1: with Q = 0 the stabilising Riccati solution
    is P = 0 exactly, so ``dlqr``'s poles are ``eig(M)``."""
    n = M.shape[0]
    K, P, poles = obdsmc.dlqr(M, np.ones(n), np.zeros((n, n)), 1.0)
    assert not P.any() and not K.any()
    return poles


@st.composite
def structured(draw):
    """``S J S^-1``: Jordan blocks of repeated eigenvalues and repeated complex pairs, hidden by a random
    well-conditioned similarity. Returns the matrix and its largest Jordan block."""
    n = draw(st.integers(1, 12))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    values = rng.uniform(-0.9, 0.9, size=draw(st.integers(1, 3)))
    J, largest, i = np.zeros((n, n)), 1, 0
    while i < n:
        k = min(n - i, draw(st.integers(1, 4)))
        if k >= 2 and draw(st.booleans()):  # a complex pair, repeated along the block diagonal
            r, t = rng.uniform(0.1, 0.9), rng.uniform(0.2, 3.0)
            J[i:i + 2, i:i + 2] = r * np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
            i += 2
            continue
        lam = values[draw(st.integers(0, len(values) - 1))]
        J[i:i + k, i:i + k] = lam * np.eye(k) + np.eye(k, k=1)
        largest, i = max(largest, k), i + k
    S = np.linalg.qr(rng.standard_normal((n, n)))[0] @ np.diag(rng.uniform(0.5, 2.0, n))
    return S @ J @ np.linalg.inv(S) * 0.95 / max(1.0, 1.01 * max(abs(np.linalg.eigvals(J)))), largest


# The Riccati solver against mpmath: Newton's method in 40 digits from the returned P, vectorised Stein solves.
def mp_dare(A, B, Q, R, P0, digits=40, steps=8):
    """The stabilising solution to ``digits`` digits, refined by Newton's method from ``P0`` (which must be in
    its basin: the closed loop of every iterate is checked stable)."""
    n = A.shape[0]
    with mpmath.workdps(digits):
        A, B, Q, R, P = (mpmath.matrix(np.atleast_2d(x).tolist()) for x in (A, B, Q, R, P0))
        for _ in range(steps):
            K = mpmath.inverse(R + B.T * P * B) * (B.T * P * A)
            F = A - B * K
            assert max(abs(np.linalg.eigvals(np.array(F.tolist(), dtype=float)))) < 1
            M = Q + K.T * R * K
            # X = F' X F + M as (I - F' kron F') vec(X) = vec(M), column-major vec.
            L = mpmath.eye(n * n)
            for i in range(n):
                for j in range(n):
                    for k in range(n):
                        for l in range(n):
                            L[j * n + i, l * n + k] -= F[k, i] * F[l, j]
            x = mpmath.lu_solve(L, mpmath.matrix([M[i, j] for j in range(n) for i in range(n)]))
            P = mpmath.matrix(n, n)
            for j in range(n):
                for i in range(n):
                    P[i, j] = x[j * n + i]
            P = (P + P.T) / 2
        return np.array([[float(P[i, j]) for j in range(n)] for i in range(n)])


MP_CASES = {
    # python-control's mateqn_test.py::test_dare, both with indefinite Q
    "python-control indefinite Q, 2 inputs": (
        [[-0.6, 0], [-0.1, -0.4]], [[2, 1], [0, 1]], [[2, 1], [1, 0]], np.eye(2), 1e-14),
    "python-control indefinite Q, 1 input": (
        [[1, 0], [-1, 1]], [[1], [0]], [[0, 1], [1, 1]], [[2.0]], 1e-14),
    "R with condition number 1.1e17": (
        [[0.3, 1, -0.2], [0, 0.9, 0.5], [0.4, -0.6, 1.1]], [[1, 0], [0.5, 1], [-0.3, 0.2]], np.eye(3),
        [[1, 1e-9], [1e-9, 1.1e-17]], 1e-8),
    "multi-input cheap control R = 1e-16 Q": (
        [[0.3, 1, -0.2], [0, 0.9, 0.5], [0.4, -0.6, 1.1]], [[1, 0], [0.5, 1], [-0.3, 0.2]], np.eye(3),
        1e-16 * np.eye(2), 1e-10),
    "barely unstable scalar, Q = 0": ([[1 + 1e-8]], [[1]], [[0]], [[1]], 1e-7),
    "thesis lqsmc-sized, Q = I": (THESIS_A / 10, THESIS_B.reshape(3, 1), np.eye(3), [[1.0]], 1e-13),
}


# The Riccati solver on problems with a known stabilising solution: Q built from a chosen P (indefinite Q
# included), R across 1e-12..1e4, multi-input.
@st.composite
def known_solution(draw):
    n = draw(st.integers(1, 6))
    m = draw(st.integers(1, min(n, 3)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    A = rng.standard_normal((n, n)) * draw(st.sampled_from([0.3, 1.0, 1.5]))
    B = rng.standard_normal((n, m))
    L = rng.standard_normal((m, m))
    R = (L @ L.T + 0.1 * np.eye(m)) * 10.0 ** draw(st.integers(-12, 4))
    X = rng.standard_normal((n, n))
    P = X @ X.T + 0.1 * np.eye(n)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    Q = P - A.T @ P @ A + A.T @ P @ B @ K  # P solves the DARE with this (often indefinite) Q
    return A, B, (Q + Q.T) / 2, R, P, K


# SLICOT DAREX (Benner, Laub & Mehrmann 1995), the real cases of scipy's TestSolveDiscreteAre with its
# per-case tolerances on the residual. Cases 0-2 are complex (the core is real) and not ported.
DAREX = {
    3: ([[0.63399379, 0.54906824, 0.76253406], [0.5404729, 0.53745766, 0.08731853],
         [0.27524045, 0.84922129, 0.4681622]], [[0.96861695], [0.05532739], [0.78934047]], np.eye(3), np.eye(1),
        1.5e-14),
    4: ([[4, 3], [-4.5, -3.5]], [[1], [-1]], [[9, 6], [6, 4]], [[1]], 1.5e-13),
    5: ([[0.9512, 0], [0, 0.9048]], [[4.877, 4.877], [-1.1895, 3.569]], [[0.005, 0], [0, 0.02]],
        [[1 / 3, 0], [0, 3]], 1.5e-16),
    8: ([[0, 1], [0, 0]], [[0], [1]], [[1, 2], [2, 4]], [[1]], 1.5e-14),
    9: ([[0.998, 0.067, 0, 0], [-.067, 0.998, 0, 0], [0, 0, 0.998, 0.153], [0, 0, -.153, 0.998]],
        [[0.0033, 0.0200], [0.1000, -.0007], [0.0400, 0.0073], [-.0028, 0.1000]],
        [[1.87, 0, 0, -0.244], [0, 0.744, 0.205, 0], [0, 0.205, 0.589, 0], [-0.244, 0, 0, 1.048]], np.eye(2),
        1.5e-13),
    10: ([[0.984750, -.079903, 0.0009054, -.0010765], [0.041588, 0.998990, -.0358550, 0.0126840],
          [-.546620, 0.044916, -.3299100, 0.1931800], [2.662400, -.100450, -.9245500, -.2632500]],
         [[0.0037112, 0.0007361], [-.0870510, 9.3411e-6], [-1.198440, -4.1378e-4], [-3.192700, 9.2535e-4]],
         np.eye(4) * 1e-2, np.eye(2), 1.5e-14),
    11: ([[-0.6, -2.2, -3.6, -5.400018], [1.0, 0.6, 0.8, 3.399982], [0.0, 1.0, 1.8, 3.799982],
          [0.0, 0.0, 0.0, -0.999982]],
         [[1.0, -1.0, -1.0, -1.0], [0.0, 1.0, -1.0, -1.0], [0.0, 0.0, 1.0, -1.0], [0.0, 0.0, 0.0, 1.0]],
         [[2, 1, 3, 6], [1, 2, 2, 5], [3, 2, 6, 11], [6, 5, 11, 22]], np.eye(4), 2.5e-13),
    12: (np.array([[95.4070, 1.9643, 0.3597, 0.0673, 0.0190], [40.8490, 41.3170, 16.0840, 4.4679, 1.1971],
                   [12.2170, 26.3260, 36.1490, 15.9300, 12.3830], [4.1118, 12.8580, 27.2090, 21.4420, 40.9760],
                   [0.1305, 0.5808, 1.8750, 3.6162, 94.2800]]) * 0.01,
         np.array([[0.0434, -0.0122], [2.6606, -1.0453], [3.7530, -5.5100], [3.6076, -6.6000],
                   [0.4617, -0.9148]]) * 0.01, np.eye(5), np.eye(2), 1.5e-13),
    13: (np.kron(np.eye(2), np.diag([1, 1], k=1)), np.kron(np.eye(2), np.array([[0], [0], [1]])),
         np.array([[1, 1, 0, 0, 0, 0], [1, 1, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0], [0, 0, 0, 1, -1, 0],
                   [0, 0, 0, -1, 1, 0], [0, 0, 0, 0, 0, 0]]), np.array([[3, 0], [0, 1]]), 1.5e-14),
    14: (0.001 * np.array([[870.1, 135.0, 11.59, .5014, -37.22, .3484, 0, 4.242, 7.249],
                           [76.55, 897.4, 12.72, 0.5504, -40.16, .3743, 0, 4.53, 7.499],
                           [-127.2, 357.5, 817, 1.455, -102.8, .987, 0, 11.85, 18.72],
                           [-363.5, 633.9, 74.91, 796.6, -273.5, 2.653, 0, 31.72, 48.82],
                           [-960, 1645.9, -128.9, -5.597, 71.42, 7.108, 0, 84.52, 125.9],
                           [-664.4, 112.96, -88.89, -3.854, 84.47, 13.6, 0, 144.3, 101.6],
                           [-410.2, 693, -54.71, -2.371, 66.49, 12.49, .1063, 99.97, 69.67],
                           [-179.9, 301.7, -23.93, -1.035, 60.59, 22.16, 0, 213.9, 35.54],
                           [-345.1, 580.4, -45.96, -1.989, 105.6, 19.86, 0, 219.1, 215.2]]),
         np.array([[4.7600, -0.5701, -83.6800], [0.8790, -4.7730, -2.7300], [1.4820, -13.1200, 8.8760],
                   [3.8920, -35.1300, 24.8000], [10.3400, -92.7500, 66.8000], [7.2030, -61.5900, 38.3400],
                   [4.4540, -36.8300, 20.2900], [1.9710, -15.5400, 6.9370], [3.7730, -30.2800, 14.6900]]) * 0.001,
         np.diag([50, 0, 0, 0, 50, 0, 0, 0, 0]), np.eye(3), 1.5e-12),
    15: ([[0, 1e6], [0, 0]], [[0], [1]], np.eye(2), [[1]], 2.0e-2),  # "numerically least accurate example"
    16: (np.array([[16, 10, -2], [10, 13, -8], [-2, -8, 7]]) * (1 / 9), np.eye(3), 1e6 * np.eye(3),
         1e6 * np.eye(3), 2.0e-4),
    17: ([[1 - 1 / 1e8, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]], [[1e-08], [0], [0], [0]],
         np.diag([0, 0, 0, 1]), [[0.25]], 1.5e-6),
    18: (np.eye(100, k=1), np.flipud(np.eye(100, 1)), np.eye(100), [[1]], 1.5e-10),
}


# --- against independent implementations (NumPy, SciPy, python-control, the appendix transcribed) -------------------

@pytest.mark.parametrize("m", [1, 2])
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", ORDERS)
def test_dare_matches_scipy_solve_discrete_are(n, seed, m):
    A, B, Q, R, P_ref, kappa = _dare_case(n, seed, m)
    P = obdsmc.dare(A, B, Q, R)
    assert_rel_close(P, P_ref, kappa, f"dare (m={m}) vs scipy")


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", [3, 5, 8])
def test_dare_with_rank_deficient_q_matches_scipy(n, seed):
    # Q = L L' of rank 1: detectability of (Q, A) holds generically, so the stabilising solution exists.
    A, B, Q, R, P_ref, kappa = _dare_case(n, seed, 1, rank=1)
    assert_rel_close(obdsmc.dare(A, B, Q, R), P_ref, kappa, "dare, rank-1 Q")


@pytest.mark.parametrize("m", [1, 2])
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", ORDERS)
def test_dlqr_matches_python_control(n, seed, m):
    A, B, Q, R, _, kappa = _dare_case(n, seed, m)
    K, P, poles = obdsmc.dlqr(A, B, Q, R)
    K_ref, P_ref, E_ref = control.dlqr(A, np.reshape(B, (n, m)), Q, np.atleast_2d(R))
    assert K.shape == (m, n)
    assert_rel_close(K, K_ref, kappa, "dlqr K")
    assert_rel_close(P, P_ref, kappa, "dlqr P")
    # poles: sorted by real, then imaginary part, and equal (as a set) to python-control's.
    assert poles.shape == (n,)
    np.testing.assert_array_equal(poles, np.sort_complex(poles))
    Acl = A - np.reshape(B, (n, m)) @ K_ref
    tol = rtol_for(kappa * eig_condition(Acl)) * max(1.0, np.linalg.norm(Acl, 2))
    assert match_distance(poles, E_ref) <= tol
    assert np.max(np.abs(poles)) < 1


# regression guards for the discrepancies this suite found
@pytest.mark.parametrize("R", [1.0, 1e-2, 1e-4, 1e-6, 1e-8, 1e-10])
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n", [2, 4, 6, 8])
def test_dare_cheap_control_matches_scipy(n, seed, R):
    """Small ``R`` (cheap control; the same as a large ``B``) leaves the DARE well conditioned.

    Builds before the Newton refinement step lost accuracy like ``eps ||Q|| / R`` (about 1e-9 relative at
    ``R = 1e-6``, a RiccatiError by ``R = 1e-10``).
    """
    A, B, _ = random_system(n, seed)
    Q = np.eye(n)
    P_ref = sla.solve_discrete_are(A, B.reshape(-1, 1), Q, np.array([[R]]))
    kappa = dare_condition(A, B, Q, R, P_ref)
    assert kappa < 1e5  # a well-conditioned problem whatever R is
    assert_rel_close(obdsmc.dare(A, B, Q, R), P_ref, kappa, f"dare with R = {R:g}")


@pytest.mark.parametrize("n, seed, R", [(8, 1, 1e-12), (7, 0, 1e-14), (8, 8, 1e-14), (7, 0, 1e-16)])
def test_dare_extreme_cheap_control_matches_scipy(n, seed, R):
    """Extreme cheap control: the doubling result can be too far off for Newton refinement to start from
    (builds before the deadbeat-started Newton fallback raised RiccatiError with residual ~0.2 here, where
    SciPy reaches ~1e-13)."""
    A, B, _ = random_system(n, seed)
    Q = np.eye(n)
    P_ref = sla.solve_discrete_are(A, B.reshape(-1, 1), Q, np.array([[R]]))
    kappa = dare_condition(A, B, Q, R, P_ref)
    assert kappa < 1e5
    assert_rel_close(obdsmc.dare(A, B, Q, R), P_ref, kappa, f"dare with R = {R:g}")


def test_dare_with_large_input_matrix_matches_scipy():
    # dare(A, s B, Q, R) == dare(A, B, Q, R / s^2): a plant whose input enters in large units.
    A, B, _ = random_system(4, 0)
    Q = np.eye(4)
    P_ref = sla.solve_discrete_are(A, 1e5 * B.reshape(-1, 1), Q, np.array([[1.0]]))
    assert_rel_close(obdsmc.dare(A, 1e5 * B, Q, 1.0), P_ref, dare_condition(A, 1e5 * B, Q, 1.0, P_ref))


# --- properties on random systems -----------------------------------------------------------------------------------

@pytest.mark.property
@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS, m=st.integers(1, 2), definite=st.booleans())
def test_dare_solution_has_zero_residual_and_stabilises(n, seed, m, definite):
    A, B, rng = draw_system(n, seed, m=m)
    Q = draw_psd(rng, n, definite)
    if m == 1:
        R = float(rng.uniform(0.1, 10))
    else:
        W = rng.standard_normal((m, m))
        R = W @ W.T + 0.5 * np.eye(m)
    kappa = draw_dare_condition(A, B, Q, R)
    P = obdsmc.dare(A, B, Q, R)
    assert np.linalg.norm(riccati_residual(A, B, Q, R, P)) <= residual_tolerance(A, Q, P, kappa)
    assert np.linalg.norm(P - P.T) <= 1e-13 * np.linalg.norm(P)
    assert np.min(np.linalg.eigvalsh((P + P.T) / 2)) >= -1e-12 * np.linalg.norm(P)
    Bm = np.reshape(B, (n, m))
    K = np.linalg.solve(np.atleast_2d(R) + Bm.T @ P @ Bm, Bm.T @ P @ A)
    assert np.max(np.abs(np.linalg.eigvals(A - Bm @ K))) < 1


@pytest.mark.property
@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS, m=st.integers(1, 2))
def test_dlqr_gain_poles_and_riccati_solution_are_consistent(n, seed, m):
    A, B, rng = draw_system(n, seed, m=m)
    Q = draw_psd(rng, n)
    R = float(rng.uniform(0.1, 10)) if m == 1 else np.diag(rng.uniform(0.1, 10, m))
    kappa = draw_dare_condition(A, B, Q, R)
    K, P, poles = obdsmc.dlqr(A, B, Q, R)
    Bm = np.reshape(B, (n, m))
    Rm = np.atleast_2d(R)
    assert K.shape == (m, n) and P.shape == (n, n) and poles.shape == (n,)
    np.testing.assert_array_equal(P, obdsmc.dare(A, B, Q, R))
    K_formula = np.linalg.solve(Rm + Bm.T @ P @ Bm, Bm.T @ P @ A)
    assert rel_err(K, K_formula) <= 1e-12 * np.linalg.cond(Rm + Bm.T @ P @ Bm)
    Acl = A - Bm @ K
    assert match_distance(poles, np.linalg.eigvals(Acl)) <= spectrum_tolerance(Acl, EPS)
    np.testing.assert_array_equal(poles, np.sort_complex(poles))
    assert np.max(np.abs(poles)) < 1
    assert np.linalg.norm(riccati_residual(A, B, Q, R, P)) <= residual_tolerance(A, Q, P, kappa)


# --- adversarial numerics -------------------------------------------------------------------------------------------

@pytest.mark.adversarial
@ADVERSARIAL_SETTINGS
@given(structured())
def test_eigenvalues_of_repeated_and_defective_spectra_match_numpy(case):
    M, k = case
    got = eigenvalues(M)
    ref = np.linalg.eigvals(M)
    # A Jordan block of order k scatters computed eigenvalues by about (eps ||M||)^(1/k), in numpy too.
    tol = 50 * (EPS * max(1.0, np.linalg.norm(M))) ** (1.0 / k) * max(1.0, np.linalg.norm(M))
    assert greedy_match_distance(got, ref) < tol
    assert abs(np.sum(got) - np.trace(M)) < 1e-12 * max(1.0, np.linalg.norm(M))


@pytest.mark.adversarial
@pytest.mark.parametrize("n", range(1, 13))
def test_eigenvalues_of_zero_scaled_identity_nilpotent_and_companion_matrices(n):
    np.testing.assert_array_equal(eigenvalues(np.zeros((n, n))), np.zeros(n))
    np.testing.assert_array_equal(eigenvalues(0.5 * np.eye(n)), np.full(n, 0.5))
    shift = np.eye(n, k=-1)
    assert np.all(np.abs(eigenvalues(shift)) < 1e-12)
    companion = shift.copy()
    companion[0, -1] = 0.9 ** n  # lambda^n = 0.9^n: n roots on the circle of radius 0.9
    got = eigenvalues(companion)
    assert greedy_match_distance(got, np.linalg.eigvals(companion)) < 1e-12
    np.testing.assert_allclose(np.abs(got), 0.9, rtol=1e-13)


@pytest.mark.adversarial
def test_regression_dlqr_with_seven_fixed_modes():
    """``dlqr(0.5 I8, ones(8), I8, 1)`` failed: "Schur iteration ... did not converge"."""
    K, P, poles = obdsmc.dlqr(0.5 * np.eye(8), np.ones(8), np.eye(8), 1.0)
    ref = np.linalg.eigvals(0.5 * np.eye(8) - np.ones((8, 1)) @ K)
    assert greedy_match_distance(poles, ref) < 1e-12
    assert np.sum(np.abs(poles - 0.5) < 1e-12) == 7


@pytest.mark.adversarial
@pytest.mark.parametrize("name", list(MP_CASES))
def test_dare_against_mpmath(name):
    A, B, Q, R, tol = (np.asarray(x, float) if not isinstance(x, float) else x for x in MP_CASES[name])
    P = obdsmc.dare(A, B, Q, R)
    ref = mp_dare(A, B, Q, R, P)
    err = np.linalg.norm(P - ref) / np.linalg.norm(ref)
    assert err < tol, f"{name}: relative error {err:.2e}"
    K, _, poles = obdsmc.dlqr(A, B, Q, R)
    assert np.all(np.abs(poles) < 1)


@pytest.mark.adversarial
def test_barely_unstable_scalar_is_the_closed_form():
    """``A = 1 + 1e-8``, ``Q = 0`` was refused as "an unobservable mode on the unit circle"; P = a^2 - 1."""
    for delta in [1e-4, 1e-8, 1e-11]:
        a = 1 + delta
        P = obdsmc.dare([[a]], [[1.0]], [[0.0]], 1.0)
        exact = mpmath.mpf(a) ** 2 - 1
        assert abs(P[0, 0] - float(exact)) < 1e-14 * float(exact) / delta


@pytest.mark.adversarial
@ADVERSARIAL_SETTINGS
@given(known_solution())
def test_dare_recovers_a_known_stabilising_solution(case):
    A, B, Q, R, P, K = case
    rho = max(abs(np.linalg.eigvals(A - B @ K)))
    assume(rho < 0.999)  # P is the stabilising solution only if its loop is stable
    got = obdsmc.dare(A, B, Q, R)
    # Forward error bound: the conditioning of the Stein operator, 1 / (1 - rho^2), times the residual.
    err = np.linalg.norm(got - P) / np.linalg.norm(P)
    assert err < 1e-9 / (1 - rho ** 2) * np.linalg.cond(R + B.T @ P @ B) ** 0.5


@pytest.mark.adversarial
@ADVERSARIAL_SETTINGS
@given(st.integers(0, 2**32 - 1), st.integers(2, 6), st.integers(2, 3), st.sampled_from([1e-14, 1e-15, 1e-16, 1e-17]))
def test_multi_input_cheap_control_matches_scipy(seed, n, m, r):
    rng = np.random.default_rng(seed)
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    Q, R = np.eye(n), r * np.eye(m)
    P = obdsmc.dare(A, B, Q, R)
    K, _, poles = obdsmc.dlqr(A, B, Q, R)
    assert np.all(np.abs(poles) < 1)
    assert np.linalg.norm(residual(A, B, Q, R, P)) < 1e-8 * np.linalg.norm(P)


@pytest.mark.adversarial
@pytest.mark.parametrize("case", list(DAREX))
def test_darex_collection(case):
    A, B, Q, R, atol = DAREX[case]
    A, B, Q, R = (np.asarray(x, float) for x in (A, B, Q, R))
    P = obdsmc.dare(A, B, Q, R)
    np.testing.assert_allclose(residual(A, B, Q, R, P), 0, atol=atol)
    K, _, poles = obdsmc.dlqr(A, B, Q, R)
    assert np.all(np.abs(poles) < 1)
    ref = scipy.linalg.solve_discrete_are(A, B, Q, R)
    # Where both are accurate they are the same solution (case 15 is accurate to 2 digits in scipy's own test).
    assert np.linalg.norm(P - ref) <= max(1e-6, 1e3 * atol) * max(1.0, np.linalg.norm(ref))


@pytest.mark.adversarial
@pytest.mark.parametrize("case, A, B, Q, R", [
    # DAREX #3 and #4 have a singular R (R = 0, and R = [[9, 3], [3, 1]]): outside the solver's domain, which
    # needs R positive definite (the doubling works with R^-1; scipy's extended pencil does not).
    (6, [[2, -1], [1, 0]], [[1], [0]], [[0, 0], [0, 1]], [[0]]),
    (7, [[0, 1], [0, -1]], [[1, 0], [2, 1]], np.array([[-4, -4], [-4, 7]]) / 11, [[9, 3], [3, 1]]),
])
def test_darex_cases_with_singular_r_are_refused_naming_r(case, A, B, Q, R):
    with pytest.raises(obdsmc.WeightError, match=r"^R: must be positive definite"):
        obdsmc.dare(A, B, Q, R)


@pytest.mark.adversarial
@pytest.mark.parametrize("A, B, Q, what", [
    ([[0.5, 0], [0, 2]], [[1], [0]], np.eye(2), r"not stabilisable, the mode λ = 2\.0+e0"),
    ([[0, -1], [1, 0]], [[0], [1]], np.zeros((2, 2)), r"unit circle is not seen by Q"),
    ([[1, 1], [0, 1]], [[0], [1]], np.zeros((2, 2)), r"unit circle"),
])
def test_problems_without_a_stabilising_solution_are_refused_clearly(A, B, Q, what):
    with pytest.raises(obdsmc.RiccatiError, match=what):
        obdsmc.dare(A, B, Q, 1.0)


@pytest.mark.adversarial
@pytest.mark.parametrize("c", [1e-300, 1e300])
def test_huge_and_tiny_weights_are_not_misread(c):
    """``1e300 Q`` was "Q must be positive semidefinite, but its smallest eigenvalue is 1e300"."""
    np.testing.assert_allclose(obdsmc.lqsmc(THESIS_A, THESIS_B, c * np.eye(3)),
                               obdsmc.lqsmc(THESIS_A, THESIS_B, np.eye(3)), rtol=1e-12)
    A, B = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.005], [0.1]])
    np.testing.assert_allclose(obdsmc.dare(A, B, c * np.eye(2), c) / c, obdsmc.dare(A, B, np.eye(2), 1.0),
                               rtol=1e-12)
    with pytest.raises(obdsmc.WeightError, match=r"smallest eigenvalue is -%.6e" % c):
        obdsmc.lqsmc(THESIS_A, THESIS_B, c * np.diag([1.0, -1.0, 1.0]))


@pytest.mark.adversarial
def test_overflowing_solution_is_reported_as_scaling():
    """A controllable pair whose Riccati solution does not fit in a double is an overflow, not "(A, B) is not
    stabilisable"."""
    with pytest.raises(obdsmc.NumericalError, match="badly scaled") as e:
        obdsmc.dare([[0.5e200, 1e200], [0, 2e200]], [[0], [1]], np.eye(2), 1.0)
    assert "stabilisable" not in str(e.value).replace("no unreachable", "")
