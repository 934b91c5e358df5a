"""The transforms the surfaces are designed on: the controllable canonical form of Appendix ``place_g.m`` (one
input) and the orthogonal regular form (``m`` inputs)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given

import obdsmc

from independent import (assert_rel_close, ctrb_cond, CTRB_COND_MAX, ctrb_np, draw_system, DRAWN_ORDERS,
                         DRAWN_SEEDS, EPS, ORDERS, PROPERTY_SETTINGS, random_pair, random_system, ref_canonical,
                         rel_err, SEEDS, THESIS_A, THESIS_B)
from numerics import eig_condition, rtol_for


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


# --- against independent implementations (NumPy, SciPy, python-control, the appendix transcribed) -------------------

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


# --- properties on random systems -----------------------------------------------------------------------------------

@pytest.mark.property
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


@pytest.mark.property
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


# --- several inputs -------------------------------------------------------------------------------------------------

def test_regular_form_identities():
    rng = np.random.default_rng(9)
    A, B = random_pair(rng, 5, 2)
    f = obdsmc.regular_form(A, B)
    np.testing.assert_allclose(f.T @ f.T.T, np.eye(5), atol=1e-14)
    np.testing.assert_allclose(f.T @ B, np.vstack([np.zeros((3, 2)), f.B2]), atol=1e-14)
    np.testing.assert_allclose(f.A, f.T @ A @ f.T.T, atol=1e-14)
    assert f.A11.shape == (3, 3) and f.A12.shape == (3, 2) and f.pbh > 0
