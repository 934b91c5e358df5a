"""obdsmc against independent NumPy / SciPy / python-control implementations.

Everything compared here is recomputed in this file from numpy, scipy and python-control only; nothing below
calls obdsmc except to obtain the value under test. ``place_g`` and ``lqsmc`` are checked against line-by-line
transcriptions of the thesis's appendix routines ``place_g.m`` and ``lqsmc.m``, which are themselves checked
against the numbers the thesis prints.

Random systems: ``A`` has N(0, 1) entries scaled by ``1/sqrt(n)`` (spectral radius about 1: a mix of stable
and unstable plants), ``B`` has N(0, 1) entries; a draw is redrawn (deterministically) until
``cond(ctrb(A, B)) <= 1e6``, so every problem is well conditioned.

Tolerances. Each comparison is norm-relative, ``||x - y|| <= tol * ||y||``, with
``tol = max(1e-9, 1e-13 * kappa)`` and ``kappa`` a condition estimate of the problem (``cond(ctrb)`` for the
canonical-form and pole-placement routines, a first-order Riccati condition number for the DARE). Neither
implementation can be more accurate than about ``eps * kappa``, so ``1e-13 * kappa`` (about ``450 eps kappa``)
is an honest allowance: in exploration the worst observed ratio ``error / (eps kappa)`` was below 20, and over
these draws the largest error is below 1% of its tolerance. For the well-conditioned random draws the
tolerance is the flat ``1e-9``.

The last section holds regression guards for the discrepancies this suite found (all since fixed).
"""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as ssig

import obdsmc
from numerics import (conjugate_poles, dare_condition, eig_condition, match_distance, min_separation,
                      rtol_for)
from obdsmc import models

EPS = np.finfo(float).eps
ORDERS = list(range(2, 9))
SEEDS = list(range(5))
CTRB_COND_MAX = 1e6

THESIS_A = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]])
THESIS_B = np.array([1.0, 2, 3])


# ----------------------------------------------------------------------------------------------------------
# helpers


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


# ----------------------------------------------------------------------------------------------------------
# the appendix routines, transcribed (MATLAB -> NumPy / python-control), and other references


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


def ref_place_g(A, B, DP):
    """Appendix ``place_g.m``."""
    n = A.shape[0]
    T, Aw, _ = ref_canonical(A, B)
    A11 = Aw[: n - 1, : n - 1]
    A12 = Aw[: n - 1, n - 1 :]
    F = np.ravel(control.acker(A11, A12, DP))
    return np.concatenate([F, [1.0]]) @ np.linalg.inv(T)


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


def lqsmc_condition(A, B, Q) -> float:
    """``cond(ctrb)`` plus the DARE condition of the reduced LQ problem ``dlqr(Ahat, A12, Qhat, Q22)``."""
    _, Ahat, A12, Qhat, Q22, _ = ref_lqsmc_parts(A, B, Q)
    P = sla.solve_discrete_are(Ahat, A12, Qhat, np.array([[Q22]]))
    return ctrb_cond(A, B) + dare_condition(Ahat, A12, Qhat, Q22, P)


def ref_staircase(A, b) -> float:
    """``min |h_(i+1,i)| / ||A||_F`` from Arnoldi (with reorthogonalisation) started at ``b``.

    The controller-Hessenberg form with first basis vector ``b / ||b||`` is unique up to column signs
    (implicit-Q theorem), so its subdiagonal moduli do not depend on the algorithm that computes them.
    """
    n = A.shape[0]
    V = np.zeros((n, n))
    sub = np.zeros(n - 1)
    V[:, 0] = b / np.linalg.norm(b)
    for j in range(n - 1):
        w = A @ V[:, j]
        for _ in range(2):
            w = w - V[:, : j + 1] @ (V[:, : j + 1].T @ w)
        sub[j] = np.linalg.norm(w)
        V[:, j + 1] = w / sub[j]
    return float(sub.min() / np.linalg.norm(A, "fro"))


# ----------------------------------------------------------------------------------------------------------
# ctrb and the canonical form


@pytest.mark.parametrize("m", [1, 2, 3])
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", ORDERS)
def test_ctrb_matches_python_control(n, seed, m):
    A, B, _ = random_system(n, seed, m=m)
    got = obdsmc.ctrb(A, B)
    want = control.ctrb(A, np.reshape(B, (n, m)))
    assert got.shape == (n, n * m)
    # Column blocks are A^k B: compare each column relative to its own size (the blocks grow like ||A||^k).
    for j in range(n * m):
        assert np.linalg.norm(got[:, j] - want[:, j]) <= 1e-13 * np.linalg.norm(want[:, j]) * (1 + j // m)


def test_ctrb_of_1d_and_column_b_agree():
    A, B, _ = random_system(4, 0)
    np.testing.assert_array_equal(obdsmc.ctrb(A, B), obdsmc.ctrb(A, B.reshape(-1, 1)))


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", ORDERS)
def test_canonical_form_matches_appendix_transform_and_numpy_poly(n, seed):
    A, B, _ = random_system(n, seed)
    cf = obdsmc.canonical_form(A, B)
    T, Aw, _ = ref_canonical(A, B)
    kappa = ctrb_cond(A, B)
    # Characteristic polynomial, MATLAB poly order, against numpy.poly (from eigenvalues): its sensitivity is
    # that of the eigenvalues of A.
    assert_rel_close(cf.coefficients, np.poly(A), max(kappa, eig_condition(A)), "coefficients vs numpy.poly")
    assert cf.coefficients[0] == 1.0
    assert_rel_close(cf.A, Aw, kappa, "companion T^-1 A T vs appendix Aw")
    assert_rel_close(cf.T, T, kappa, "T vs ctrb(A,B) inv(ctrb(Aw,Bw))")
    np.testing.assert_array_equal(cf.B, np.eye(n)[:, -1])
    # The partition of the appendix routines.
    np.testing.assert_array_equal(cf.A11, cf.A[: n - 1, : n - 1])
    np.testing.assert_array_equal(cf.A12, cf.A[: n - 1, n - 1])
    np.testing.assert_array_equal(cf.A21, cf.A[n - 1, : n - 1])
    assert cf.A22 == cf.A[n - 1, n - 1]
    np.testing.assert_array_equal(cf.A11, np.eye(n - 1, k=1))
    np.testing.assert_array_equal(cf.A12, np.eye(n - 1)[:, -1])
    # Reported diagnostics.
    assert cf.cond == pytest.approx(np.linalg.cond(T, 1), rel=rtol_for(kappa) * 10)
    assert cf.staircase == pytest.approx(ref_staircase(A, B), rel=1e-9, abs=1e-14)


def test_canonical_form_of_thesis_example():
    cf = obdsmc.canonical_form(THESIS_A, THESIS_B)
    T, Aw, pol = ref_canonical(THESIS_A, THESIS_B)
    # poly([1 2 3; 4 5 6; 9 8 7]) = [1, -13, -36, 0]: trace 13, principal 2x2 minors -3 - 20 - 13, and
    # det = 1(35-48) - 2(28-54) + 3(32-45) = 0 (A is singular).
    exact = [1.0, -13.0, -36.0, 0.0]
    np.testing.assert_allclose(pol, exact, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cf.coefficients, exact, rtol=0, atol=1e-12)
    assert_rel_close(cf.T, T, ctrb_cond(THESIS_A, THESIS_B), "thesis T")
    assert_rel_close(cf.A, Aw, 1.0, "thesis Aw")


# ----------------------------------------------------------------------------------------------------------
# Riccati equations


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


# ----------------------------------------------------------------------------------------------------------
# pole placement and observers


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", ORDERS)
def test_acker_matches_python_control(n, seed):
    A, B, rng = random_system(n, seed)
    poles = random_poles(rng, n)
    k = obdsmc.acker(A, B, poles)
    k_ref = np.ravel(control.acker(A, B.reshape(-1, 1), poles))
    assert k.shape == (n,)
    assert_rel_close(k, k_ref, ctrb_cond(A, B), "acker")


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", ORDERS)
def test_observer_gain_matches_dual_acker(n, seed):
    A, C, rng = random_system(n, seed, salt=1)  # (A', C') controllable <=> (A, C) observable
    A = A.T
    poles = random_poles(rng, n)
    H = obdsmc.observer_gain(A, C, poles)
    H_ref = np.ravel(control.acker(A.T, C.reshape(-1, 1), poles))
    assert H.shape == (n,)
    assert_rel_close(H, H_ref, float(np.linalg.cond(control.obsv(A, C.reshape(1, -1)))), "observer_gain")


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", ORDERS)
def test_kalman_gain_matches_python_control_dlqe(n, seed):
    """python-control's ``dlqe`` returns the *prediction* gain already.

    ``control.dlqe(A, G, C, QN, RN)`` solves ``dare(A', C', G QN G', RN)`` and returns ``L = A P C'(C P C' +
    RN)^-1`` (its docstring's estimator is ``x_e[n+1] = A x_e[n] + B u[n] + L (y[n] - C x_e[n])``), whereas
    MATLAB's ``dlqe`` returns the filter gain ``M = P C'(C P C' + RN)^-1``. obdsmc's ``H`` is the prediction
    gain, so ``H == L_control == A @ M`` with ``M`` built from python-control's ``P``.
    """
    for salt in range(50):
        A, C, rng = random_system(n, seed, salt=100 + salt)
        A = A.T
        Qn = random_psd(rng, n)
        Rn = float(rng.uniform(0.1, 5.0))
        L, P, E = control.dlqe(A, np.eye(n), C.reshape(1, -1), Qn, np.array([[Rn]]))
        kappa = dare_condition(A.T, C, Qn, Rn, P)
        if kappa <= 1e6:
            break
    H = obdsmc.kalman_gain(A, C, Qn, Rn)
    assert H.shape == (n,)
    assert_rel_close(H, np.ravel(L), kappa, "kalman_gain vs control.dlqe L")
    M = P @ C / (C @ P @ C + Rn)  # MATLAB's filter gain, from python-control's P
    assert_rel_close(H, A @ M, kappa, "kalman_gain vs A @ (MATLAB filter gain)")
    Acl = A - np.outer(H, C)
    tol = rtol_for(kappa * eig_condition(Acl)) * max(1.0, np.linalg.norm(Acl, 2))
    assert match_distance(np.linalg.eigvals(Acl), E) <= tol


# ----------------------------------------------------------------------------------------------------------
# the sliding surfaces


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", ORDERS)
def test_place_g_matches_appendix_routine(n, seed):
    A, B, rng = random_system(n, seed)
    DP = random_poles(rng, n - 1)
    G = obdsmc.place_g(A, B, DP)
    assert G.shape == (n,)
    assert_rel_close(G, ref_place_g(A, B, DP), ctrb_cond(A, B), "place_g vs place_g.m")


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", ORDERS)
def test_lqsmc_matches_appendix_routine(n, seed):
    A, B, rng = random_system(n, seed)
    Q = random_psd(rng, n)
    G = obdsmc.lqsmc(A, B, Q)
    assert G.shape == (n,)
    assert_rel_close(G, ref_lqsmc(A, B, Q), lqsmc_condition(A, B, Q), "lqsmc vs lqsmc.m")


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", ORDERS)
def test_sliding_and_equivalent_matrices_match_formulas(n, seed):
    A, B, rng = random_system(n, seed)
    G = rng.standard_normal(n)
    gamma = float(rng.uniform(-1, 1))
    gb = G @ B
    As_ref = (np.eye(n) - np.outer(B, G) / gb) @ A
    Aeq_ref = A - np.outer(B, G) / gb @ (A - gamma * np.eye(n))
    kappa = abs(np.linalg.norm(G) * np.linalg.norm(B) / gb)  # how badly G B = 0 is approached
    assert_rel_close(obdsmc.sliding_matrix(A, B, G), As_ref, kappa, "A_s (3.11)")
    assert_rel_close(obdsmc.equivalent_matrix(A, B, G, gamma), Aeq_ref, kappa, "A_eq (3.12)")


def test_appendix_transcriptions_reproduce_the_thesis_examples():
    """The references themselves reproduce Section 3.5's printed G, so the transcription is faithful."""
    np.testing.assert_array_equal(ref_place_g(THESIS_A, THESIS_B, [0.1, 0.8]).round(4), [3.42, 0.995, -1.47])
    np.testing.assert_array_equal(
        ref_lqsmc(THESIS_A, THESIS_B, np.diag([1.0, 10, 100])).round(4), [2.3035, 0.6859, -0.8917]
    )


def test_place_g_thesis_example_matches_reference():
    A, B = THESIS_A, THESIS_B
    G = obdsmc.place_g(A, B, [0.1, 0.8])
    assert_rel_close(G, ref_place_g(A, B, [0.1, 0.8]), ctrb_cond(A, B), "Section 3.5.1 G")
    Aeq = A - np.outer(B, G) / (G @ B) @ (A - 0.75 * np.eye(3))
    assert match_distance(np.linalg.eigvals(Aeq), [0.1, 0.8, 0.75]) < 1e-9
    report = obdsmc.design_report(A, B, G, K=0.25, phi=1.0)
    assert match_distance(report.eig_Aeq, np.linalg.eigvals(Aeq)) < 1e-9


def test_lqsmc_thesis_example_matches_reference():
    A, B, Q = THESIS_A, THESIS_B, np.diag([1.0, 10, 100])
    G = obdsmc.lqsmc(A, B, Q)
    assert_rel_close(G, ref_lqsmc(A, B, Q), lqsmc_condition(A, B, Q), "Section 3.5.2 G")
    Aeq = A - np.outer(B, G) / (G @ B) @ (A - 0.75 * np.eye(3))
    ev = np.sort(np.linalg.eigvals(Aeq).real)
    np.testing.assert_array_equal(ev.round(4), [-0.3846, 0.2081, 0.75])


def _beam():
    Ac, Bc, C = models.flexible_beam_continuous()
    A, B = obdsmc.c2d(Ac, Bc, 0.02)
    return A, B, C


@pytest.mark.parametrize(
    "Q",
    [np.eye(4), np.diag([7000.0, 250, 1, 1])],
    ids=["Q=I", "Q=diag(7000,250,1,1)"],
)
def test_lqsmc_on_the_flexible_beam_matches_reference(Q):
    # The Q = I case is ill conditioned (reduced DARE condition ~3e7: the LQ sliding pole 0.983 sits near the
    # unit circle); a 60-digit mpmath computation put both implementations ~3e-9 and ~1e-9 from the exact G,
    # within the condition-scaled tolerance used here.
    A, B, _ = _beam()
    G = obdsmc.lqsmc(A, B, Q)
    assert_rel_close(G, ref_lqsmc(A, B, Q), lqsmc_condition(A, B, Q), "beam lqsmc")


def test_beam_lq_design_q_identity_reproduces_section_4_2_4():
    A, B, _ = _beam()
    G = ref_lqsmc(A, B, np.eye(4))
    Aeq = A - np.outer(B, G) / (G @ B) @ (A - 0.75 * np.eye(4))
    want = [0.448, 0.983 + 0.0098j, 0.983 - 0.0098j, 0.75]
    assert match_distance(np.linalg.eigvals(Aeq), want) < 6e-4  # printed to 3-4 digits
    G_ob = obdsmc.lqsmc(A, B, np.eye(4))
    r = obdsmc.design_report(A, B, G_ob, K=0.25, phi=1.0)
    assert match_distance(r.eig_Aeq, np.linalg.eigvals(Aeq)) < 1e-8


def test_beam_manual_design_matches_reference():
    A, B, _ = _beam()
    G = obdsmc.place_g(A, B, [0.5, 0.6, 0.7])
    assert_rel_close(G, ref_place_g(A, B, [0.5, 0.6, 0.7]), ctrb_cond(A, B), "beam place_g")


def test_reduced_beam_designs_match_reference():
    Phi2, Gam2, C2 = models.reduced_beam_matrices()
    Q = np.diag([5.0, 100.0])
    G = obdsmc.lqsmc(Phi2, Gam2, Q)
    assert_rel_close(G, ref_lqsmc(Phi2, Gam2, Q), lqsmc_condition(Phi2, Gam2, Q), "reduced lqsmc")
    Aeq = Phi2 - np.outer(Gam2, G) / (G @ Gam2) @ (Phi2 - 0.75 * np.eye(2))
    np.testing.assert_array_equal(np.sort(np.linalg.eigvals(Aeq).real).round(4), [0.75, 0.9144])
    poles = [0.506 + 0.739j, 0.506 - 0.739j]
    H = obdsmc.observer_gain(Phi2, C2, poles)
    H_ref = np.ravel(control.acker(Phi2.T, C2.reshape(-1, 1), poles))
    assert_rel_close(H, H_ref, float(np.linalg.cond(control.obsv(Phi2, C2.reshape(1, -1)))), "reduced H")


def test_beam_observer_gain_matches_dual_acker():
    A, _, C = _beam()
    poles = [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j]
    H = obdsmc.observer_gain(A, C, poles)
    H_ref = np.ravel(control.acker(A.T, C.reshape(-1, 1), poles))
    assert_rel_close(H, H_ref, float(np.linalg.cond(control.obsv(A, C.reshape(1, -1)))), "beam H")


# ----------------------------------------------------------------------------------------------------------
# discretisation


@pytest.mark.parametrize("Ts", [0.01, 0.1, 1.0])
@pytest.mark.parametrize("m", [1, 2])
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", ORDERS)
def test_c2d_matches_scipy_cont2discrete_and_expm(n, seed, m, Ts):
    rng = np.random.default_rng([7, n, seed, m])
    Ac = rng.standard_normal((n, n))
    Bc = rng.standard_normal((n, m))
    Bin = Bc[:, 0] if m == 1 else Bc
    A, B = obdsmc.c2d(Ac, Bin, Ts)
    assert A.shape == (n, n) and B.shape == Bin.shape  # 1-D in, 1-D out
    Ad, Bd, *_ = ssig.cont2discrete((Ac, Bc, np.zeros((1, n)), np.zeros((1, m))), Ts, method="zoh")
    # expm is well conditioned here (||Ac Ts|| <= ~3); allow for its normwise condition ~ ||Ac Ts||.
    kappa = max(1.0, np.linalg.norm(Ac, 2) * Ts)
    assert_rel_close(A, Ad, kappa, "c2d A vs cont2discrete")
    assert_rel_close(np.reshape(B, (n, m)), Bd, kappa, "c2d B vs cont2discrete")
    blk = np.zeros((n + m, n + m))
    blk[:n, :n] = Ac
    blk[:n, n:] = Bc
    E = sla.expm(blk * Ts)
    assert_rel_close(A, E[:n, :n], kappa, "c2d A vs expm")
    assert_rel_close(np.reshape(B, (n, m)), E[:n, n:], kappa, "c2d B vs expm")


@pytest.mark.parametrize("damping", ["printed", "physical"])
def test_c2d_of_flexible_beam_matches_scipy(damping):
    Ac, Bc, _ = models.flexible_beam_continuous(damping=damping)
    A, B = obdsmc.c2d(Ac, Bc, 0.02)
    Ad, Bd, *_ = ssig.cont2discrete((Ac, Bc.reshape(-1, 1), np.zeros((1, 4)), np.zeros((1, 1))), 0.02)
    assert_rel_close(A, Ad, 1.0, "beam Phi")
    assert_rel_close(B, Bd[:, 0], 1.0, "beam Gamma")


def test_c2d_of_flexible_beam_reproduces_printed_phi_and_gamma():
    A, B, _ = _beam()
    # The printed digits (Section 4.1) within 1e-4, except the transcription slip at Phi[1, 3].
    mask = np.ones((4, 4), bool)
    mask[1, 3] = False
    assert np.max(np.abs(A - models.PRINTED_PHI)[mask]) < 1e-4
    assert np.max(np.abs(B - models.PRINTED_GAMMA)) < 1e-4
    assert A[1, 3] == pytest.approx(0.00046, abs=1e-5)


# ----------------------------------------------------------------------------------------------------------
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


@pytest.mark.parametrize("Rn", [1e-2, 1e-4, 1e-6, 1e-8, 1e-10])
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n", [2, 4, 6, 8])
def test_kalman_gain_with_accurate_sensor_matches_dlqe(n, seed, Rn):
    """A precise sensor (small measurement variance) is the Kalman form of cheap control."""
    At, C, _ = random_system(n, seed)
    A = At.T
    L, P, _ = control.dlqe(A, np.eye(n), C.reshape(1, -1), np.eye(n), np.array([[Rn]]))
    kappa = dare_condition(A.T, C, np.eye(n), Rn, P)
    assert kappa < 1e5
    assert_rel_close(obdsmc.kalman_gain(A, C, np.eye(n), Rn), np.ravel(L), kappa, f"kalman_gain, Rn = {Rn:g}")


@pytest.mark.parametrize(
    "n, poles",
    [(3, [0.0, 0.0]), (5, [0.0] * 4), (4, [0.5] * 3)],
    ids=["deadbeat-3", "deadbeat-5", "triple-0.5"],
)
def test_design_report_of_surface_with_repeated_poles(n, poles):
    """``place_g`` with repeated poles gives ``A_eq`` a defective eigenvalue (``A_s`` is non-derogatory).

    Theorem 1's conclusion is an algebraic identity and holds anyway, but its hypotheses (``A_eq``
    nonsingular with at least ``n-1`` distinct eigenvalues) do not: the deadbeat ``A_eq`` has ``eig = {0 (n-1
    times), gamma}`` and is singular; the triple pole leaves only two distinct eigenvalues. (Builds that checked
    all this on computed eigenvalues, which a defective eigenvalue scatters by ``eps^(1/k)``, reported
    "Theorem 1 FAILS, hypotheses met" here.)
    """
    A, B, _ = random_system(n, 0)
    G = obdsmc.place_g(A, B, poles)
    Aeq = A - np.outer(B, G) / (G @ B) @ (A - 0.25 * np.eye(n))
    sv = np.linalg.svd(Aeq, compute_uv=False)
    if poles[0] == 0.0:
        assert sv[-1] <= 1e-12 * sv[0]  # singular to working precision
    r = obdsmc.design_report(A, B, G, 0.25)
    assert r.theorem1_holds
    assert not r.hypotheses_hold
