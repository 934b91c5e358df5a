"""The pole-placement surface ``place_g`` (Section 3.5.1, Appendix ``place_g.m``): against the appendix routine
transcribed and SciPy's ``place_poles``, by the eigenvalues of ``A_eq`` on random systems, under scaling, for
several inputs, and the numbers the thesis prints."""

from __future__ import annotations

import control
import numpy as np
import pytest
from hypothesis import assume, given, strategies as st
from scipy import signal

import obdsmc

import mp_reference as R
from independent import (ADVERSARIAL_SETTINGS, assert_rel_close, assumed_lqsmc_condition, beam_arrays, chain,
                         ctrb_cond, CTRB_COND_MAX, ctrb_np, draw_poles, draw_psd, draw_system, DRAWN_ORDERS,
                         DRAWN_SEEDS, eig_aeq, EPS, ORDERS, PROPERTY_SETTINGS, random_pair, random_poles,
                         random_system, ref_canonical, ref_lqsmc, rel_err, SCALES, SEEDS, sliding_gain,
                         spectrum_tolerance, THESIS_A, THESIS_B, THESIS_Q)
from numerics import match_distance, rtol_for


def ref_place_g(A, B, DP):
    """Appendix ``place_g.m``."""
    n = A.shape[0]
    T, Aw, _ = ref_canonical(A, B)
    A11 = Aw[: n - 1, : n - 1]
    A12 = Aw[: n - 1, n - 1 :]
    F = np.ravel(control.acker(A11, A12, DP))
    return np.concatenate([F, [1.0]]) @ np.linalg.inv(T)


# --- against independent implementations (NumPy, SciPy, python-control, the appendix transcribed) -------------------

@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", ORDERS)
def test_place_g_matches_appendix_routine(n, seed):
    A, B, rng = random_system(n, seed)
    DP = random_poles(rng, n - 1)
    G = obdsmc.place_g(A, B, DP)
    assert G.shape == (n,)
    assert_rel_close(G, ref_place_g(A, B, DP), ctrb_cond(A, B), "place_g vs place_g.m")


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


def test_beam_manual_design_matches_reference():
    A, B, _ = beam_arrays()
    G = obdsmc.place_g(A, B, [0.5, 0.6, 0.7])
    assert_rel_close(G, ref_place_g(A, B, [0.5, 0.6, 0.7]), ctrb_cond(A, B), "beam place_g")


# --- properties on random systems -----------------------------------------------------------------------------------

@pytest.mark.property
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


@pytest.mark.property
@PROPERTY_SETTINGS
@given(n=DRAWN_ORDERS, seed=DRAWN_SEEDS, log_c=st.floats(-3, 3), negative=st.booleans())
def test_place_g_scales_inversely_with_b(n, seed, log_c, negative):
    A, B, rng = draw_system(n, seed)
    poles = draw_poles(rng, n - 1)
    c = (-1.0 if negative else 1.0) * 10.0**log_c
    kc = np.linalg.cond(ctrb_np(A, B))
    G = obdsmc.place_g(A, B, poles)
    assert rel_err(obdsmc.place_g(A, c * B, poles), G / c) <= rtol_for(kc)


@pytest.mark.property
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


# --- adversarial numerics -------------------------------------------------------------------------------------------

@pytest.mark.adversarial
@ADVERSARIAL_SETTINGS
@given(SCALES)
def test_place_g_scales_with_b(c):
    """``1e-300 B`` was refused as "B is zero": G(A, cB) = G(A, B) / c."""
    poles = [0.1, 0.8]
    np.testing.assert_allclose(obdsmc.place_g(THESIS_A, c * THESIS_B, poles) * c,
                               obdsmc.place_g(THESIS_A, THESIS_B, poles), rtol=1e-12)


@pytest.mark.adversarial
@pytest.mark.parametrize("c", [1e150, 1e200, 1e300])
def test_huge_a_is_bad_scaling_not_lost_controllability(c):
    """``1e300 A`` was "not controllable: staircase measure = NaN"."""
    for design in (lambda: obdsmc.place_g(c * THESIS_A, THESIS_B, [0.1, 0.8]),
                   lambda: obdsmc.lqsmc(c * THESIS_A, THESIS_B, THESIS_Q)):
        try:
            G = design()
        except obdsmc.NotControllableError as e:
            pytest.fail(f"a controllable pair reported as uncontrollable: {e}")
        except obdsmc.ObdsmcError as e:
            assert "nan" not in str(e).lower() and ("scal" in str(e) or "overflow" in str(e)), str(e)
        else:
            assert np.all(np.isfinite(G))
    with pytest.raises(obdsmc.NumericalError, match=r"controllable \(staircase measure 3\.6.*badly scaled"):
        obdsmc.canonical_form(1e150 * np.diag([0.5, 2.0]), [1.0, 1.0])


# --- several inputs -------------------------------------------------------------------------------------------------

def test_eight_mass_chain_succeeds_and_places_accurately():
    A, B = chain()
    with pytest.raises(obdsmc.NotControllableError, match="κ₁\\(T\\)"):
        obdsmc.lqsmc(A, B, np.eye(16), method="canonical")
    G = obdsmc.lqsmc(A, B, np.eye(16))  # auto falls to the regular route
    ref = R.lqsmc(A, B, np.eye(16), R.reduced_start(A, B, np.eye(16)))[0]
    assert np.linalg.norm(G - ref) <= 1e-12 * np.linalg.norm(ref)
    poles = np.array(R.sliding_poles(A, B, ref[None, :]))
    Gp = obdsmc.place_g(A, B, poles)
    assert R.pole_error(R.sliding_poles(A, B, Gp[None, :]), poles) < 1e-12


@pytest.mark.parametrize("seed", range(12))
def test_multi_input_place_g_against_scipy_place_poles(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 9))
    m = int(rng.integers(2, min(n, 4)))
    A, B = random_pair(rng, n, m)
    k = n - m
    poles = np.sort(rng.uniform(-0.8, 0.9, k)).astype(complex)
    if k >= 3:
        poles[0], poles[1] = 0.2 + 0.5j, 0.2 - 0.5j
    G = obdsmc.place_g(A, B, poles)
    assert G.shape == (m, n)
    np.testing.assert_allclose(G @ B, np.eye(m), atol=1e-12)
    T, M = sliding_gain(B, G)
    Az = T @ A @ T.T
    A11, A12 = Az[:k, :k], Az[:k, k:]
    acl = A11 - A12 @ M
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(acl)), np.sort_complex(poles), atol=1e-9)
    # Eigenvector conditioning: no worse than scipy's (YT, the default) by a factor of 10.
    def cond(acl_):
        _, X = np.linalg.eig(acl_)
        return np.linalg.cond(X / np.linalg.norm(X, axis=0))
    rank = np.linalg.matrix_rank(A12)
    if rank == k or np.all(np.bincount(np.unique(poles, return_inverse=True)[1]) <= rank):
        K = signal.place_poles(A11, A12, poles).gain_matrix
        assert cond(acl) <= 10 * cond(A11 - A12 @ K) + 1e-9


def test_single_input_repeated_poles_use_ackermann_on_the_regular_form():
    # A repeated pole has one eigenvector with one input (a Jordan block): the regular route uses Ackermann's
    # formula on (A11, a12) there, the same surface as the canonical route's.
    gr = obdsmc.place_g(THESIS_A, THESIS_B, [0.3, 0.3], method="regular")
    np.testing.assert_allclose(gr, obdsmc.place_g(THESIS_A, THESIS_B, [0.3, 0.3], method="canonical"), rtol=1e-10)
    np.testing.assert_allclose(np.poly(obdsmc.equivalent_matrix(THESIS_A, THESIS_B, gr, 0.5)), np.poly([0.3, 0.3, 0.5]),
                               atol=1e-10)


# --- the numbers the thesis prints ----------------------------------------------------------------------------------

def test_section_3_5_1_place_g_example(thesis_pair):
    A, B = thesis_pair
    G = obdsmc.place_g(A, B, [0.1, 0.8])
    np.testing.assert_array_equal(G.round(4), [3.4200, 0.9950, -1.4700])
    np.testing.assert_array_equal(eig_aeq(A, B, G, 0.25, 1.0).real.round(4), [0.1, 0.75, 0.8])


def test_section_4_2_3_manual_design(beam_matrices):
    Phi, Gam, _ = beam_matrices
    G = obdsmc.place_g(Phi, Gam, [0.5, 0.6, 0.7])
    ev = eig_aeq(Phi, Gam, G, 0.3, 1.0)
    # gamma = 0.7 coincides with a designed pole: a double eigenvalue, computed to ~sqrt(eps).
    np.testing.assert_allclose(np.sort(ev.real), [0.5, 0.6, 0.7, 0.7], atol=1e-6)
    r = obdsmc.design_report(Phi, Gam, G, K=0.3, phi=1.0)
    assert r.theorem1_holds and r.hypotheses_hold and r.condition1 and r.condition2


def test_appendix_normalisation_g_t_equals_f_one(thesis_pair):
    A, B = thesis_pair
    cf = obdsmc.canonical_form(A, B)
    for G in (obdsmc.place_g(A, B, [0.1, 0.8]), obdsmc.lqsmc(A, B, np.diag([1.0, 10, 100]))):
        assert (G @ cf.T)[-1] == pytest.approx(1.0, abs=1e-12)
