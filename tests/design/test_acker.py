"""State feedback by Ackermann's formula: ``acker`` against python-control and by the eigenvalues it places."""

from __future__ import annotations

import control
import numpy as np
import pytest
from hypothesis import assume, given

import obdsmc

from independent import (assert_rel_close, ctrb_cond, ctrb_np, draw_poles, draw_system, DRAWN_ORDERS, DRAWN_SEEDS,
                         EPS, ORDERS, PROPERTY_SETTINGS, random_poles, random_system, SEEDS, spectrum_tolerance)
from numerics import match_distance


# --- against independent implementations (NumPy, SciPy, python-control, the appendix transcribed) -------------------

@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", ORDERS)
def test_acker_matches_python_control(n, seed):
    A, B, rng = random_system(n, seed)
    poles = random_poles(rng, n)
    k = obdsmc.acker(A, B, poles)
    k_ref = np.ravel(control.acker(A, B.reshape(-1, 1), poles))
    assert k.shape == (n,)
    assert_rel_close(k, k_ref, ctrb_cond(A, B), "acker")


# --- properties on random systems -----------------------------------------------------------------------------------

@pytest.mark.property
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
