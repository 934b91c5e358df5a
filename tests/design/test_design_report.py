"""What a surface gives: the sliding and equivalent matrices ((3.11), (3.12)), ``design_report`` and Theorem 1
(the eigenvalues of ``A_eq`` are the surface's poles and ``gamma``), for one input and several."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

import obdsmc

from independent import (ADVERSARIAL_SETTINGS, assert_rel_close, draw_system, DRAWN_ORDERS, DRAWN_SEEDS, EPS,
                         ORDERS, PROPERTY_SETTINGS, random_pair, random_system, SEEDS, spectrum_tolerance)
from numerics import eig_condition, match_distance


# --- against independent implementations (NumPy, SciPy, python-control, the appendix transcribed) -------------------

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


# --- properties on random systems -----------------------------------------------------------------------------------

@pytest.mark.property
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


@pytest.mark.property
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


# --- adversarial numerics -------------------------------------------------------------------------------------------

@pytest.mark.adversarial
@ADVERSARIAL_SETTINGS
@given(st.integers(2, 7), st.integers(0, 2**32 - 1), st.floats(-8, 8).map(lambda e: 10.0 ** e))
def test_theorem1_check_holds_at_every_scale_of_a(n, seed, c):
    """Theorem 1 "FAILS" was reported for a well-posed system with ||A|| about 7e4."""
    rng = np.random.default_rng(seed)
    A, B = c * rng.standard_normal((n, n)), rng.standard_normal(n)
    G = rng.standard_normal(n)
    assume(abs(G @ B) > 1e-3 * np.linalg.norm(G) * np.linalg.norm(B))
    assert obdsmc.design_report(A, B, G, 0.5).theorem1_holds


# --- several inputs -------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(6))
def test_theorem1_generalised_on_characteristic_polynomials(seed):
    rng = np.random.default_rng(300 + seed)
    n, m = int(rng.integers(3, 8)), 2
    A, B = random_pair(rng, n, m)
    poles = np.linspace(-0.5, 0.6, n - m)
    G = obdsmc.place_g(A, B, poles)
    gam = np.array([0.3, -0.4])
    Aeq = obdsmc.equivalent_matrix(A, B, G, gam)
    As = obdsmc.sliding_matrix(A, B, G)
    # Independently: A_eq = A - B (G B)^-1 (G A - Gamma G), A_s = A - B (G B)^-1 G A.
    GB = G @ B
    np.testing.assert_allclose(Aeq, A - B @ np.linalg.solve(GB, G @ A - np.diag(gam) @ G), atol=1e-12)
    np.testing.assert_allclose(As, A - B @ np.linalg.solve(GB, G @ A), atol=1e-12)
    np.testing.assert_allclose(np.poly(Aeq), np.poly(np.r_[poles, gam]), atol=1e-9)
    r = obdsmc.design_report(A, B, G, K=[0.7, 1.4], phi=1.0)
    np.testing.assert_allclose(r.gamma, [0.3, -0.4])
    assert r.theorem1_holds and r.condition1 and r.condition2
    assert np.max(np.abs(r.As_zero_eigenvalue)) < 1e-8
    assert abs(r.condition1_radius - np.max(np.abs(poles))) < 1e-8
    r = obdsmc.design_report(A, B, G, gamma=[0.3, 1.5])  # |gamma_2| > 1: Condition 2 fails, 1 holds
    assert r.condition1 and not r.condition2


@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 7), m=st.integers(1, 3), seed=st.integers(0, 2**32 - 1))
def test_properties_on_random_systems(n, m, seed):
    assume(m < n)
    rng = np.random.default_rng(seed)
    A, B = random_pair(rng, n, m)
    poles = np.sort(rng.uniform(-0.9, 0.9, n - m))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        G = obdsmc.place_g(A, B, poles)
        Gq = obdsmc.lqsmc(A, B, np.eye(n))
    assume(not caught)  # a design that warns keeps fewer digits than the tolerances below
    G2, Gq2 = np.atleast_2d(G), np.atleast_2d(Gq)
    np.testing.assert_allclose(G2 @ B, np.eye(m), atol=1e-9)
    np.testing.assert_allclose(Gq2 @ B, np.eye(m), atol=1e-9)
    r = obdsmc.design_report(A, B, G, gamma=0.5)
    assert r.theorem1_holds
    ev = np.sort(np.abs(np.linalg.eigvals(obdsmc.sliding_matrix(A, B, G))))
    assert np.max(ev[:m]) < 1e-6 * (1 + np.linalg.norm(A))
    assert obdsmc.design_report(A, B, Gq, gamma=0.5).condition1_radius < 1
