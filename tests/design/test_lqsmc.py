"""The LQ surface ``lqsmc`` (Section 3.5.2, Appendix ``lqsmc.m``): against the appendix routine transcribed and
SciPy's Riccati solver on the reduced problem, optimality and normalisation on random systems, invariance to the
scale of ``Q``, weights that are not symmetric, several inputs, and the numbers the thesis prints."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import assume, given, strategies as st
from scipy import linalg

import obdsmc
from obdsmc import models

import mp_reference as R
from independent import (ADVERSARIAL_SETTINGS, assert_rel_close, assumed_lqsmc_condition, beam_arrays, ctrb_cond,
                         draw_dare_condition, draw_psd, draw_system, DRAWN_ORDERS, DRAWN_SEEDS, eig_aeq, EPS,
                         numpy_regular, ORDERS, PROPERTY_SETTINGS, random_pair, random_psd, random_system,
                         ref_lqsmc, ref_lqsmc_parts, rel_err, SCALES, SEEDS, sliding_gain, spectrum_tolerance,
                         THESIS_A, THESIS_B, THESIS_Q)
from numerics import dare_condition, match_distance, rtol_for


def lqsmc_condition(A, B, Q) -> float:
    """``cond(ctrb)`` plus the DARE condition of the reduced LQ problem ``dlqr(Ahat, A12, Qhat, Q22)``."""
    _, Ahat, A12, Qhat, Q22, _ = ref_lqsmc_parts(A, B, Q)
    P = sla.solve_discrete_are(Ahat, A12, Qhat, np.array([[Q22]]))
    return ctrb_cond(A, B) + dare_condition(Ahat, A12, Qhat, Q22, P)


def antisymmetric(rng, n):
    S = rng.standard_normal((n, n))
    S = S - S.T
    return S / np.linalg.norm(S)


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


def sliding_cost(A, B, Q, M):
    """trace of P with P = Acl' P Acl + [I; -M]' Qz [I; -M]: the cost summed over unit initial conditions."""
    n, m = B.shape
    k = n - m
    T, _ = numpy_regular(B)
    Az, Qz = T @ A @ T.T, T @ Q @ T.T
    acl = Az[:k, :k] - Az[:k, k:] @ M
    E = np.vstack([np.eye(k), -M])
    return float(np.trace(linalg.solve_discrete_lyapunov(acl.T, E.T @ Qz @ E)))


# --- against independent implementations (NumPy, SciPy, python-control, the appendix transcribed) -------------------

@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", ORDERS)
def test_lqsmc_matches_appendix_routine(n, seed):
    A, B, rng = random_system(n, seed)
    Q = random_psd(rng, n)
    G = obdsmc.lqsmc(A, B, Q)
    assert G.shape == (n,)
    assert_rel_close(G, ref_lqsmc(A, B, Q), lqsmc_condition(A, B, Q), "lqsmc vs lqsmc.m")


def test_lqsmc_thesis_example_matches_reference():
    A, B, Q = THESIS_A, THESIS_B, np.diag([1.0, 10, 100])
    G = obdsmc.lqsmc(A, B, Q)
    assert_rel_close(G, ref_lqsmc(A, B, Q), lqsmc_condition(A, B, Q), "Section 3.5.2 G")
    Aeq = A - np.outer(B, G) / (G @ B) @ (A - 0.75 * np.eye(3))
    ev = np.sort(np.linalg.eigvals(Aeq).real)
    np.testing.assert_array_equal(ev.round(4), [-0.3846, 0.2081, 0.75])


@pytest.mark.parametrize(
    "Q",
    [np.eye(4), np.diag([7000.0, 250, 1, 1])],
    ids=["Q=I", "Q=diag(7000,250,1,1)"],
)
def test_lqsmc_on_the_flexible_beam_matches_reference(Q):
    # The Q = I case is ill conditioned (reduced DARE condition ~3e7: the LQ sliding pole 0.983 sits near the
    # unit circle); a 60-digit mpmath computation put both implementations ~3e-9 and ~1e-9 from the exact G,
    # within the condition-scaled tolerance used here.
    A, B, _ = beam_arrays()
    G = obdsmc.lqsmc(A, B, Q)
    assert_rel_close(G, ref_lqsmc(A, B, Q), lqsmc_condition(A, B, Q), "beam lqsmc")


def test_beam_lq_design_q_identity_reproduces_section_4_2_4():
    A, B, _ = beam_arrays()
    G = ref_lqsmc(A, B, np.eye(4))
    Aeq = A - np.outer(B, G) / (G @ B) @ (A - 0.75 * np.eye(4))
    want = [0.448, 0.983 + 0.0098j, 0.983 - 0.0098j, 0.75]
    assert match_distance(np.linalg.eigvals(Aeq), want) < 6e-4  # printed to 3-4 digits
    G_ob = obdsmc.lqsmc(A, B, np.eye(4))
    r = obdsmc.design_report(A, B, G_ob, K=0.25, phi=1.0)
    assert match_distance(r.eig_Aeq, np.linalg.eigvals(Aeq)) < 1e-8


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


# --- properties on random systems -----------------------------------------------------------------------------------

@pytest.mark.property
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


@pytest.mark.property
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


@pytest.mark.property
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


@pytest.mark.property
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


@pytest.mark.property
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


# --- adversarial numerics -------------------------------------------------------------------------------------------

@pytest.mark.adversarial
@ADVERSARIAL_SETTINGS
@given(SCALES)
def test_lqsmc_surface_does_not_depend_on_the_scale_of_q(c):
    """``c = 1e-170`` moved the surface by 3e-3."""
    assume(np.isfinite(100 * c))
    np.testing.assert_allclose(obdsmc.lqsmc(THESIS_A, THESIS_B, c * THESIS_Q),
                               obdsmc.lqsmc(THESIS_A, THESIS_B, THESIS_Q), rtol=1e-12)


# --- several inputs -------------------------------------------------------------------------------------------------

def test_beam_with_spread_weights_is_accurate_on_the_regular_route():
    """On the beam, weights over 1e-1 ... 1e3 cost the canonical route digits, not the regular one."""
    beam = obdsmc.models.flexible_beam()
    B = np.asarray(beam.B, float).reshape(-1, 1)
    rng = np.random.default_rng(4)
    worst_c = worst_r = 0.0
    for _ in range(4):
        Q = np.diag(10.0 ** rng.uniform(-1, 3, 4))
        ref = R.lqsmc(beam.A, B, Q, R.reduced_start(beam.A, B, Q))[0]
        gr = obdsmc.lqsmc(beam.A, B, Q, method="regular")
        gc = obdsmc.lqsmc(beam.A, B, Q, method="canonical")
        worst_r = max(worst_r, np.linalg.norm(gr - ref) / np.linalg.norm(ref))
        worst_c = max(worst_c, np.linalg.norm(gc - ref) / np.linalg.norm(ref))
        ga = obdsmc.lqsmc(beam.A, B, Q)  # auto
        assert np.linalg.norm(ga - ref) <= 1e-12 * np.linalg.norm(ref)
    assert worst_r < 1e-12
    assert worst_r < worst_c  # the canonical route's loss is real (measured, about 1e-8 here)


@pytest.mark.parametrize("seed", range(10))
def test_multi_input_lqsmc_against_scipy_on_the_reduced_problem(seed):
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(3, 9))
    m = int(rng.integers(2, n))
    A, B = random_pair(rng, n, m)
    Q = np.diag(10.0 ** rng.uniform(-1, 2, n))
    G = obdsmc.lqsmc(A, B, Q)
    # Independent: NumPy's QR, SciPy's DARE with the cross term removed.
    T, B2 = numpy_regular(B)
    k = n - m
    Az, Qz = T @ A @ T.T, T @ Q @ T.T
    A11, A12 = Az[:k, :k], Az[:k, k:]
    L = np.linalg.solve(Qz[k:, k:], Qz[:k, k:].T)
    Ah, Qh = A11 - A12 @ L, Qz[:k, :k] - Qz[:k, k:] @ L
    P = linalg.solve_discrete_are(Ah, A12, (Qh + Qh.T) / 2, Qz[k:, k:])
    M = np.linalg.solve(Qz[k:, k:] + A12.T @ P @ A12, A12.T @ P @ Ah) + L
    ref = np.linalg.solve(B2, np.hstack([M, np.eye(m)]) @ T)
    np.testing.assert_allclose(G, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


@pytest.mark.parametrize("seed", range(6))
def test_lqsmc_no_nearby_surface_costs_less(seed):
    rng = np.random.default_rng(200 + seed)
    n, m = int(rng.integers(3, 8)), 2
    A, B = random_pair(rng, n, m)
    Q = np.diag(10.0 ** rng.uniform(-1, 1, n))
    G = obdsmc.lqsmc(A, B, Q)
    _, M = sliding_gain(B, G)
    J = sliding_cost(A, B, Q, M)
    for _ in range(20):
        D = rng.normal(size=M.shape)
        Mp = M + 1e-3 * D / np.linalg.norm(D) * (1 + np.linalg.norm(M))
        # A perturbed M is the surface B2^-1 [M' I] T, still with G B = I.
        assert sliding_cost(A, B, Q, Mp) >= J * (1 - 1e-12)


# --- the numbers the thesis prints ----------------------------------------------------------------------------------

def test_section_3_5_2_lqsmc_example(thesis_pair):
    A, B = thesis_pair
    G = obdsmc.lqsmc(A, B, np.diag([1.0, 10.0, 100.0]))
    np.testing.assert_array_equal(G.round(4), [2.3035, 0.6859, -0.8917])
    ev = eig_aeq(A, B, G, 0.25, 1.0)
    assert np.all(ev.imag == 0)
    np.testing.assert_array_equal(ev.real.round(4), [-0.3846, 0.2081, 0.75])


@pytest.mark.parametrize("which", ["c2d", "printed"])
def test_section_4_2_4_beam_q_identity_eigenvalues(beam_matrices, which):
    Phi, Gam = (beam_matrices[0], beam_matrices[1]) if which == "c2d" else (models.PRINTED_PHI, models.PRINTED_GAMMA)
    G = obdsmc.lqsmc(Phi, Gam, np.eye(4))
    ev = eig_aeq(Phi, Gam, G, 0.25, 1.0)
    # Printed: 0.448, 0.983 ± 0.0098i, 0.75
    real = ev[np.abs(ev.imag) < 1e-12].real
    cplx = ev[ev.imag > 1e-12]
    np.testing.assert_array_equal(np.sort(real).round(3), [0.448, 0.75])
    assert len(cplx) == 1
    assert round(cplx[0].real, 3) == 0.983
    assert round(cplx[0].imag, 4) == 0.0098
