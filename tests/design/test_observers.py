"""Observers: ``observer_gain`` (pole placement on the dual) and ``kalman_gain`` (the filter Riccati equation)
against python-control and SciPy, by the eigenvalues they place, for one output and several."""

from __future__ import annotations

import warnings

import control
import numpy as np
import pytest
from hypothesis import assume, given
from scipy import linalg, signal

import obdsmc
from obdsmc import models

from independent import (assert_rel_close, beam_arrays, ctrb_np, draw_dare_condition, draw_poles, draw_psd,
                         draw_system, DRAWN_ORDERS, DRAWN_SEEDS, EPS, ORDERS, PROPERTY_SETTINGS, random_poles,
                         random_psd, random_system, rel_err, SEEDS, spectrum_tolerance)
from numerics import dare_condition, eig_condition, match_distance, rtol_for


# --- against independent implementations (NumPy, SciPy, python-control, the appendix transcribed) -------------------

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


def test_beam_observer_gain_matches_dual_acker():
    A, _, C = beam_arrays()
    poles = [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j]
    H = obdsmc.observer_gain(A, C, poles)
    H_ref = np.ravel(control.acker(A.T, C.reshape(-1, 1), poles))
    assert_rel_close(H, H_ref, float(np.linalg.cond(control.obsv(A, C.reshape(1, -1)))), "beam H")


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


# --- properties on random systems -----------------------------------------------------------------------------------

@pytest.mark.property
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


@pytest.mark.property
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


# --- several outputs ------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(6))
def test_multi_output_observer_against_scipy(seed):
    rng = np.random.default_rng(400 + seed)
    n, p = int(rng.integers(3, 8)), 2
    A = rng.normal(size=(n, n)) / np.sqrt(n)
    C = rng.normal(size=(p, n))
    poles = np.linspace(-0.4, 0.5, n).astype(complex)
    poles[0], poles[1] = 0.1 + 0.3j, 0.1 - 0.3j
    H = obdsmc.observer_gain(A, C, poles)
    assert H.shape == (n, p)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A - H @ C)), np.sort_complex(poles), atol=1e-9)
    Hs = signal.place_poles(A.T, C.T, poles).gain_matrix.T
    assert np.all(np.isfinite(Hs))
    Qn, Rn = np.eye(n), np.diag([0.5, 2.0])
    Hk = obdsmc.kalman_gain(A, C, Qn, Rn)
    P = linalg.solve_discrete_are(A.T, C.T, Qn, Rn)
    np.testing.assert_allclose(Hk, A @ P @ C.T @ np.linalg.inv(C @ P @ C.T + Rn), rtol=1e-8, atol=1e-10)
    assert obdsmc.kalman_gain(A, C[0], Qn, 0.5).shape == (n,)
    assert obdsmc.observer_gain(A, C[0], poles).shape == (n,)


def test_unobservable_mode_is_named_for_several_outputs():
    A = np.diag([0.5, 0.9, 0.7])
    C = np.array([[1.0, 0, 0], [0, 1, 0]])
    with pytest.raises(obdsmc.NotObservableError, match=r"λ = 0\.700000 of A is unseen"):
        obdsmc.observer_gain(A, C, [0.1, 0.2, 0.3])


def test_observer_messages_name_c_and_its_outputs():
    A = np.diag([0.5, 0.6, 0.7]) + np.diag([1.0, 1.0], 1)
    C = np.array([[1.0, 0, 0], [0, 0, 1]])
    with pytest.raises(obdsmc.PoleError, match=r"repeated 3 times, more than the p = 2 outputs \(rows of C\)") as e:
        obdsmc.observer_gain(A, C, [0.3, 0.3, 0.3])
    assert "input" not in str(e.value)
    with pytest.raises(obdsmc.ShapeError, match=r"^C: has p = 4 rows \(outputs\), more than the n = 3 states"):
        obdsmc.observer_gain(A, np.eye(4, 3), [0.1, 0.2, 0.3])
    # A tiny but valid C: no warning (the gain is exact up to its power-of-two scale), no "nan".
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for scale in (1e-200, 1.0, 1e200):
            H = obdsmc.observer_gain(A, C * scale, [0.1, 0.2, 0.3])
            ev = np.sort(np.linalg.eigvals(A - H @ (C * scale)).real)
            np.testing.assert_allclose(ev, [0.1, 0.2, 0.3], atol=1e-9)


def test_kalman_gain_takes_a_scalar_rn_for_several_outputs():
    A = np.array([[1.0, 0.1, 0], [0, 1, 0.1], [0, 0, 0.9]])
    C = np.array([[1.0, 0, 0], [0, 0, 1]])
    H = obdsmc.kalman_gain(A, C, np.eye(3), 0.5)
    np.testing.assert_array_equal(H, obdsmc.kalman_gain(A, C, np.eye(3), 0.5 * np.eye(2)))
    assert H.shape == (3, 2)
    with pytest.raises(obdsmc.ShapeError, match=r"^Rn: must be 2x2 \(the number of outputs, rows of C\)"):
        obdsmc.kalman_gain(A, C, np.eye(3), np.eye(3))


# --- the numbers the thesis prints ----------------------------------------------------------------------------------

def test_section_4_2_1_and_4_3_1_observer_eigenvalues(beam_matrices):
    Phi, _, C = beam_matrices
    poles = [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j]
    H = obdsmc.observer_gain(Phi, C, poles)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Phi - np.outer(H, C))), np.sort_complex(poles),
                               atol=1e-9)
    P2, _, C2 = models.reduced_beam_matrices()
    H2 = obdsmc.observer_gain(P2, C2, [0.506 + 0.739j, 0.506 - 0.739j])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(P2 - np.outer(H2, C2))),
                               [0.506 - 0.739j, 0.506 + 0.739j], atol=1e-12)
