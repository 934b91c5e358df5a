"""Hypothesis properties of the obdsmc design routines on random systems.

Each example is an order ``n`` in 2..8 and a seed; the seed drives ``numpy.random.default_rng``, which draws the
system (``A`` with N(0, 1) entries scaled by ``1/sqrt(n)``, ``B`` N(0, 1)) and whatever else the property needs.
Draws with ``cond(ctrb(A, B)) > 1e6`` are skipped with ``assume``. Settings are derandomised, so CI runs the
same examples every time.

Tolerances follow first-order perturbation theory and are stated where used: an eigenvalue of a matrix ``M``
computed from data with relative error ``delta`` moves by about ``kappa_eig * ||M|| * delta`` (``kappa_eig`` the
eigenvalue condition number), and Ackermann-type formulas produce gains with relative error about
``eps * cond(ctrb)``. The allowances are 100 times those estimates (exploration showed ratios below 1).
"""

from __future__ import annotations


import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import obdsmc
from numerics import (conjugate_poles, dare_condition, eig_condition, match_distance, min_separation,
                      rtol_for)

EPS = np.finfo(float).eps
CTRB_COND_MAX = 1e6

PROPERTY_SETTINGS = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
DRAWN_ORDERS = st.integers(min_value=2, max_value=8)
DRAWN_SEEDS = st.integers(min_value=0, max_value=2**63 - 1)


# ----------------------------------------------------------------------------------------------------------
# helpers (deliberately plain NumPy)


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


def riccati_residual(A, B, Q, R, P):
    n = A.shape[0]
    B = np.reshape(B, (n, -1))
    R = np.atleast_2d(R)
    return A.T @ P @ A - P - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A) + Q


def draw_dare_condition(A, B, Q, R) -> float:
    """The DARE condition estimate (from SciPy's solution); assumes it is at most 1e8."""
    P = sla.solve_discrete_are(A, np.reshape(B, (A.shape[0], -1)), Q, np.atleast_2d(R))
    kappa = dare_condition(A, B, Q, R, P)
    assume(kappa <= 1e8)
    return kappa


def residual_tolerance(A, Q, P, kappa) -> float:
    """Allowance for ``||Riccati residual||``: round-off in the terms of the equation (``~ ||Q|| + ||A||^2 ||P||``),
    more for ill-conditioned problems. Measured on 6000 random draws: at most 0.22 of this (SciPy: 0.32)."""
    scale = np.linalg.norm(Q) + np.linalg.norm(A, 2) ** 2 * np.linalg.norm(P)
    return 1e-12 * scale * max(1.0, kappa / 1e4)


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


def antisymmetric(rng, n):
    S = rng.standard_normal((n, n))
    S = S - S.T
    return S / np.linalg.norm(S)


# ----------------------------------------------------------------------------------------------------------
# eigenvalue assignment


@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS)
def test_acker_places_the_closed_loop_eigenvalues_where_asked(n, seed):
    A, B, rng = draw_system(n, seed)
    poles = draw_poles(rng, n)
    k = obdsmc.acker(A, B, poles)
    M = A - np.outer(B, k)
    tol = spectrum_tolerance(M, EPS * np.linalg.cond(ctrb_np(A, B)))
    assume(tol < 1e-6)  # otherwise the eigenvalues are too ill conditioned for the check to mean anything
    assert match_distance(np.linalg.eigvals(M), poles) <= tol


@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS)
def test_observer_gain_places_the_observer_eigenvalues_where_asked(n, seed):
    At, C, rng = draw_system(n, seed)  # (A', C') controllable <=> (A, C) observable
    A = At.T
    poles = draw_poles(rng, n)
    H = obdsmc.observer_gain(A, C, poles)
    M = A - np.outer(H, C)
    tol = spectrum_tolerance(M, EPS * np.linalg.cond(ctrb_np(A.T, C)))
    assume(tol < 1e-6)
    assert match_distance(np.linalg.eigvals(M), poles) <= tol


@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS, gamma=st.floats(-0.99, 0.99))
def test_place_g_assigns_eig_Aeq_to_the_poles_and_gamma(n, seed, gamma):
    A, B, rng = draw_system(n, seed)
    poles = draw_poles(rng, n - 1)
    assume(np.min(np.abs(poles - gamma)) >= 0.05)
    G = obdsmc.place_g(A, B, poles)
    kc = np.linalg.cond(ctrb_np(A, B))
    Aeq = obdsmc.equivalent_matrix(A, B, G, gamma)
    As = obdsmc.sliding_matrix(A, B, G)
    tol_eq = spectrum_tolerance(Aeq, EPS * kc)
    tol_s = spectrum_tolerance(As, EPS * kc)
    assume(max(tol_eq, tol_s) < 1e-6)
    assert match_distance(np.linalg.eigvals(Aeq), np.append(poles, gamma)) <= tol_eq
    assert match_distance(np.linalg.eigvals(As), np.append(poles, 0.0)) <= tol_s
    r = obdsmc.design_report(A, B, G, gamma)
    assert r.theorem1_holds
    assert r.condition2  # every assigned eigenvalue and gamma are inside the unit circle


# ----------------------------------------------------------------------------------------------------------
# Riccati equations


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


@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS)
def test_kalman_gain_solves_the_filter_riccati_equation_and_stabilises(n, seed):
    At, C, rng = draw_system(n, seed)
    A = At.T
    Qn = draw_psd(rng, n)
    Rn = float(rng.uniform(0.1, 5))
    kappa = draw_dare_condition(A.T, C, Qn, Rn)
    H = obdsmc.kalman_gain(A, C, Qn, Rn)
    # The dual DARE: P = A P A' - A P C'(C P C' + Rn)^-1 C P A' + Qn, and H = A P C' / (C P C' + Rn).
    P = obdsmc.dare(A.T, C, Qn, Rn)
    assert rel_err(H, A @ P @ C / (C @ P @ C + Rn)) <= rtol_for(kappa)
    assert np.max(np.abs(np.linalg.eigvals(A - np.outer(H, C)))) < 1


# ----------------------------------------------------------------------------------------------------------
# Theorem 1


@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS, gamma=st.floats(-1.5, 1.5))
def test_theorem1_holds_for_random_surfaces(n, seed, gamma):
    A, B, rng = draw_system(n, seed)
    G = rng.standard_normal(n)
    assume(abs(G @ B) >= 0.1 * np.linalg.norm(G) * np.linalg.norm(B))  # G B well away from 0
    As = (np.eye(n) - np.outer(B, G) / (G @ B)) @ A
    Aeq = A - np.outer(B, G) / (G @ B) @ (A - gamma * np.eye(n))
    ev_s = np.linalg.eigvals(As)
    ev_eq = np.linalg.eigvals(Aeq)
    zero = np.argmin(np.abs(ev_s))
    rest = np.delete(ev_s, zero)
    # Theorem 1's hypotheses, with margin: gamma not on another eigenvalue, both problems well conditioned.
    assume(np.min(np.abs(rest - gamma)) >= 1e-3)
    assume(eig_condition(As) <= 1e6 and eig_condition(Aeq) <= 1e6)
    tol = spectrum_tolerance(Aeq, EPS) + spectrum_tolerance(As, EPS)
    # Part 1: A_s has a zero eigenvalue (G A_s = 0). Part 2: eig(A_eq) = {gamma} + eig(A_s) without it.
    assert abs(ev_s[zero]) <= spectrum_tolerance(As, EPS)
    predicted = np.append(rest, gamma)
    assert match_distance(ev_eq, predicted) <= tol

    # ... and, equivalently, det(lambda I - A_eq) = (lambda - gamma) det(lambda I - A_s) / lambda.
    c_eq = np.poly(ev_eq).real
    c_pred = np.convolve([1.0, -gamma], np.poly(rest).real)
    assert np.max(np.abs(c_eq - c_pred)) <= n * tol * (1 + np.max(np.abs(c_pred))) ** 2

    r = obdsmc.design_report(A, B, G, gamma)
    assert r.gamma == gamma
    assert r.theorem1_holds
    assert r.theorem1_error <= n * 1e-9  # the report's characteristic-polynomial check
    assert r.eigenvalue_error <= tol
    assert match_distance(r.eig_As, ev_s) <= spectrum_tolerance(As, EPS)
    assert match_distance(r.eig_Aeq, ev_eq) <= spectrum_tolerance(Aeq, EPS)
    assert match_distance(r.predicted_eig_Aeq, predicted) <= tol
    assert abs(r.As_zero_eigenvalue) <= spectrum_tolerance(As, EPS)
    np.testing.assert_array_equal(r.eig_Aeq, np.sort_complex(r.eig_Aeq))
    # Condition 2 is rho(A_eq) < 1; Condition 1 is the same for gamma = 1, whose other eigenvalues are
    # the nonzero eig(A_s) by Theorem 1.
    # (The report computes Condition 1 from A_c1 = A - BG/(GB)(A - I) itself, whose eigenvalue 1 can sit close
    # to an eigenvalue of A_s: allow for the conditioning of that eigenproblem too.)
    A_c1 = A - np.outer(B, G) / (G @ B) @ (A - np.eye(n))
    tol1 = spectrum_tolerance(A_c1, EPS) + spectrum_tolerance(As, EPS)
    rho_eq = np.max(np.abs(ev_eq))
    rho_1 = np.max(np.abs(rest))
    assert r.condition2_radius == pytest.approx(rho_eq, abs=tol)
    assert r.condition1_radius == pytest.approx(rho_1, abs=tol1)
    if abs(rho_eq - 1) > tol:
        assert r.condition2 == (rho_eq < 1)
    if abs(rho_1 - 1) > tol1:
        assert r.condition1 == (rho_1 < 1)


@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS, K=st.floats(0.01, 2.0), phi=st.floats(0.1, 10.0))
def test_design_report_with_k_and_phi_equals_report_with_gamma(n, seed, K, phi):
    A, B, rng = draw_system(n, seed)
    G = rng.standard_normal(n)
    assume(abs(G @ B) >= 0.1 * np.linalg.norm(G) * np.linalg.norm(B))
    a = obdsmc.design_report(A, B, G, K=K, phi=phi)
    b = obdsmc.design_report(A, B, G, 1.0 - K / phi)
    assert a.gamma == 1.0 - K / phi
    np.testing.assert_array_equal(a.eig_Aeq, b.eig_Aeq)
    np.testing.assert_array_equal(a.eig_As, b.eig_As)
    assert (a.theorem1_holds, a.condition1, a.condition2) == (b.theorem1_holds, b.condition1, b.condition2)


# ----------------------------------------------------------------------------------------------------------
# the canonical transform


@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS)
def test_canonical_transform_defining_identities(n, seed):
    A, B, _ = draw_system(n, seed)
    cf = obdsmc.canonical_form(A, B)
    T = cf.T
    e_n = np.eye(n)[:, -1]
    kT = np.linalg.cond(T, 1)
    assert cf.cond == pytest.approx(kT, rel=1e-6)
    # T^-1 B = e_n
    assert np.linalg.norm(np.linalg.solve(T, B) - e_n) <= 100 * EPS * kT
    # A T = T Aw (residual of round-off size), hence T^-1 A T = Aw
    assert np.linalg.norm(A @ T - T @ cf.A) <= 100 * EPS * np.linalg.norm(A) * np.linalg.norm(T)
    Aw = np.linalg.solve(T, A @ T)
    assert np.linalg.norm(Aw - cf.A) <= 100 * EPS * kT * np.linalg.norm(cf.A)
    # companion structure, last row -[a_0 ... a_(n-1)] from numpy.poly (MATLAB order [1, a_(n-1), ..., a_0])
    np.testing.assert_array_equal(cf.A[: n - 1], np.eye(n, k=1)[: n - 1])
    coeffs = np.poly(A)
    tol_c = 100 * EPS * eig_condition(A) * max(1.0, np.linalg.norm(A, 2)) * n * np.linalg.norm(coeffs)
    assert np.linalg.norm(cf.coefficients - coeffs) <= tol_c
    assert np.linalg.norm(cf.A[n - 1] + coeffs[1:][::-1]) <= tol_c
    np.testing.assert_array_equal(cf.A[n - 1], -cf.coefficients[1:][::-1])
    np.testing.assert_array_equal(cf.B, e_n)
    assert 0 < cf.staircase <= 1


@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS)
def test_canonical_form_is_invariant_under_state_similarity(n, seed):
    A, B, rng = draw_system(n, seed)
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    S = U @ np.diag(rng.uniform(0.5, 2.0, n))
    A2 = np.linalg.solve(S, A @ S)
    B2 = np.linalg.solve(S, B)
    assume(np.linalg.cond(ctrb_np(A2, B2)) <= CTRB_COND_MAX)
    a, b = obdsmc.canonical_form(A, B), obdsmc.canonical_form(A2, B2)
    kappa = a.cond * np.linalg.cond(S)
    assert rel_err(b.coefficients, a.coefficients) <= rtol_for(kappa * eig_condition(A))
    assert rel_err(b.T, np.linalg.solve(S, a.T)) <= rtol_for(kappa)


# ----------------------------------------------------------------------------------------------------------
# the sliding surfaces


@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS)
def test_lqsmc_surface_is_normalised_and_its_sliding_motion_is_stable(n, seed):
    A, B, rng = draw_system(n, seed)
    Q = draw_psd(rng, n)
    assumed_lqsmc_condition(A, B, Q)
    G = obdsmc.lqsmc(A, B, Q)
    cf = obdsmc.canonical_form(A, B)
    GT = G @ cf.T
    assert abs(GT[-1] - 1.0) <= 100 * EPS * cf.cond  # G T = [F | 1]
    As = obdsmc.sliding_matrix(A, B, G)
    ev = np.linalg.eigvals(As)
    tol = spectrum_tolerance(As, EPS * cf.cond)
    zero = np.argmin(np.abs(ev))
    assert abs(ev[zero]) <= tol
    assert np.max(np.abs(np.delete(ev, zero))) < 1  # the LQ-optimal sliding motion is stable


def _sliding_cost(cf, Q, F):
    """Cost matrix ``S`` of the sliding motion ``w1(k+1) = (A11 - A12 F) w1``, ``w2 = -F w1``:
    ``sum_k x' Q x = w1(0)' S w1(0)``, ``S = M' S M + N``, ``N = [I; -F]' T'QT [I; -F]``."""
    n1 = cf.A11.shape[0]
    M = cf.A11 - np.outer(cf.A12, F)
    if np.max(np.abs(np.linalg.eigvals(M))) >= 1:
        return None
    E = np.vstack([np.eye(n1), -F[None, :]])
    N = E.T @ (cf.T.T @ Q @ cf.T) @ E
    return sla.solve_discrete_lyapunov(M.T, N)


@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS)
def test_lqsmc_minimises_the_sliding_cost(n, seed):
    """Among surfaces ``G T = [F | 1]``, lqsmc's ``F`` gives the smallest sliding cost.

    For the LQ optimum ``F*`` and any stabilising ``F = F* + dF`` the cost matrices obey the completion-of-squares
    identity ``S(F) - S(F*) = sum_k (M^k)' dF' w dF M^k`` (``M = A11 - A12 F``, ``w = Q22 + A12' S(F*) A12 > 0``):
    no first-order term (``F*`` is stationary) and a PSD second-order term (it is the minimum). Checked at
    perturbations of relative size 1e-3 .. 1; the allowance is round-off in the Lyapunov solves (measured
    errors below 2% of it).
    """
    A, B, rng = draw_system(n, seed)
    Q = draw_psd(rng, n)
    kappa = assumed_lqsmc_condition(A, B, Q)
    G = obdsmc.lqsmc(A, B, Q)
    cf = obdsmc.canonical_form(A, B)
    F = (G @ cf.T)[: n - 1]
    S_opt = _sliding_cost(cf, Q, F)
    assert S_opt is not None
    w = (cf.T.T @ Q @ cf.T)[-1, -1] + cf.A12 @ S_opt @ cf.A12
    tried = 0
    for size in (1e-3, 1e-2, 1e-1, 1.0):
        dF = rng.standard_normal(n - 1)
        dF *= size * np.linalg.norm(F) / np.linalg.norm(dF)
        S = _sliding_cost(cf, Q, F + dF)
        if S is None:  # F + dF does not stabilise the sliding motion: infinite cost
            continue
        tried += 1
        M = cf.A11 - np.outer(cf.A12, F + dF)
        gap = sla.solve_discrete_lyapunov(M.T, w * np.outer(dF, dF))
        tol = 1e-11 * np.linalg.norm(S) * max(1.0, kappa / 1e4)
        assert np.linalg.norm((S - S_opt) - gap) <= tol
        assert np.min(np.linalg.eigvalsh((S - S_opt + (S - S_opt).T) / 2)) >= -tol
    assert tried >= 1


@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS, log_c=st.floats(-3, 3), negative=st.booleans())
def test_place_g_scales_inversely_with_b(n, seed, log_c, negative):
    A, B, rng = draw_system(n, seed)
    poles = draw_poles(rng, n - 1)
    c = (-1.0 if negative else 1.0) * 10.0**log_c
    kc = np.linalg.cond(ctrb_np(A, B))
    G = obdsmc.place_g(A, B, poles)
    assert rel_err(obdsmc.place_g(A, c * B, poles), G / c) <= rtol_for(kc)


@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS, log_c=st.floats(-3, 3))
def test_lqsmc_is_invariant_to_scaling_q_and_scales_inversely_with_b(n, seed, log_c):
    A, B, rng = draw_system(n, seed)
    Q = draw_psd(rng, n)
    c = 10.0**log_c
    kappa = assumed_lqsmc_condition(A, B, Q)
    G = obdsmc.lqsmc(A, B, Q)
    assert rel_err(obdsmc.lqsmc(A, B, c * Q), G) <= rtol_for(kappa)
    assert rel_err(obdsmc.lqsmc(A, c * B, Q), G / c) <= rtol_for(kappa)


@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS)
def test_surfaces_transform_covariantly_under_state_similarity(n, seed):
    """With ``x = S z``: the same sliding motion, so ``G_z = G_x S`` (and ``Q_z = S' Q S``)."""
    A, B, rng = draw_system(n, seed)
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    S = U @ np.diag(rng.uniform(0.5, 2.0, n))
    A2 = np.linalg.solve(S, A @ S)
    B2 = np.linalg.solve(S, B)
    assume(np.linalg.cond(ctrb_np(A2, B2)) <= CTRB_COND_MAX)
    poles = draw_poles(rng, n - 1)
    Q = draw_psd(rng, n)
    kS = np.linalg.cond(S)
    kc = np.linalg.cond(ctrb_np(A, B))
    assert rel_err(obdsmc.place_g(A2, B2, poles), obdsmc.place_g(A, B, poles) @ S) <= rtol_for(kc * kS)
    kappa = assumed_lqsmc_condition(A, B, Q)
    assert rel_err(obdsmc.lqsmc(A2, B2, S.T @ Q @ S), obdsmc.lqsmc(A, B, Q) @ S) <= rtol_for(kappa * kS)


# ----------------------------------------------------------------------------------------------------------
# symmetric round-off in weights


@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS)
def test_round_off_asymmetry_in_weights_is_accepted_and_harmless(n, seed):
    A, B, rng = draw_system(n, seed)
    Q = draw_psd(rng, n)
    Qa = Q + 1e-14 * np.linalg.norm(Q) * antisymmetric(rng, n)
    assert not np.array_equal(Qa, Qa.T)
    R = 0.7
    kappa = draw_dare_condition(A, B, Q, R)
    kappa_lq = assumed_lqsmc_condition(A, B, Q)
    P = obdsmc.dare(A, B, Q, R)
    assert rel_err(obdsmc.dare(A, B, Qa, R), P) <= rtol_for(kappa)
    K, _, _ = obdsmc.dlqr(A, B, Q, R)
    assert rel_err(obdsmc.dlqr(A, B, Qa, R)[0], K) <= rtol_for(kappa)
    G = obdsmc.lqsmc(A, B, Q)
    assert rel_err(obdsmc.lqsmc(A, B, Qa), G) <= rtol_for(kappa_lq)
    H = obdsmc.kalman_gain(A.T, B, Q, R)
    assert rel_err(obdsmc.kalman_gain(A.T, B, Qa, R), H) <= rtol_for(kappa)
    # a two-input R with round-off asymmetry
    B2 = np.column_stack([B, rng.standard_normal(n)])
    R2 = np.array([[2.0, 0.3], [0.3, 1.0]])
    R2a = R2 + 1e-14 * np.array([[0.0, 1.0], [-1.0, 0.0]])
    kappa2 = draw_dare_condition(A, B2, Q, R2)
    P2 = obdsmc.dare(A, B2, Q, R2)
    assert rel_err(obdsmc.dare(A, B2, Qa, R2a), P2) <= rtol_for(kappa2)


@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS)
def test_genuinely_asymmetric_weights_are_rejected(n, seed):
    A, B, rng = draw_system(n, seed)
    Q = draw_psd(rng, n)
    Qa = Q + 1e-6 * np.linalg.norm(Q) * antisymmetric(rng, n)  # far above the 1e-10 relative allowance
    for call in (
        lambda: obdsmc.dare(A, B, Qa, 1.0),
        lambda: obdsmc.dlqr(A, B, Qa, 1.0),
        lambda: obdsmc.lqsmc(A, B, Qa),
        lambda: obdsmc.kalman_gain(A.T, B, Qa, 1.0),
    ):
        with pytest.raises(obdsmc.WeightError):
            call()
