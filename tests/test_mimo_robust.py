"""The robust search for a model of several inputs (the quadruple tank): its best candidate is the public
regular-form design of its parameters, its ρ is what stability() computes for it, and it is the best of what
it evaluated."""

import numpy as np
import pytest

import obdsmc
from obdsmc import reproduce_mimo as rm


@pytest.fixture(scope="module")
def tank_model_and_observer():
    m, ctls = rm.quadruple_tank_designs()
    return m, np.asarray(list(ctls.values())[1].H)


def test_robust_lqsmc_best_is_the_public_design_of_its_parameters(tank_model_and_observer):
    m, H = tank_model_and_observer
    r = obdsmc.robust_lqsmc(m, H, input_delay=3, samples=60, rounds=2, seed=3, phi=2.0)
    assert r.params.shape == (m.n + 1,) and r.candidates_params.shape == (120, m.n + 1)
    G = obdsmc.lqsmc(m.A, m.B, np.diag(10.0 ** r.params[: m.n]), method="regular")
    np.testing.assert_allclose(r.controller.G, G, rtol=1e-13, atol=1e-13 * np.max(np.abs(G)))
    gamma = r.params[-1]
    np.testing.assert_allclose(r.controller.K, np.array([2.0, 2.0]) * (1 - gamma), rtol=1e-15)
    rho = obdsmc.stability(r.controller, input_delay=3).rho
    assert rho == pytest.approx(r.rho, rel=1e-12)
    assert r.rho == pytest.approx(np.min(r.candidates_rho), abs=1e-4)  # best within the tie band of the smallest


def test_robust_place_g_searches_n_minus_m_poles(tank_model_and_observer):
    m, H = tank_model_and_observer
    r = obdsmc.robust_place_g(m, H, observer_delay=2, samples=40, rounds=2, seed=0, pole_range=(0.5, 0.99))
    assert r.params.shape == (m.n - m.m + 1,)
    G = np.asarray(r.controller.G)
    As = m.A - m.B2 @ np.linalg.solve(G @ m.B2, G @ m.A)
    ev = np.sort(np.abs(np.linalg.eigvals(As)))[m.m:]  # the m zeros first
    np.testing.assert_allclose(ev, np.sort(r.params[:-1]), atol=1e-9)
    assert obdsmc.stability(r.controller, observer_delay=2).rho == pytest.approx(r.rho, rel=1e-12)


def test_one_input_keeps_its_bits():
    # The single-input search still designs on the canonical form: its surface is lqsmc(method="canonical")'s.
    m = obdsmc.models.flexible_beam()
    H = obdsmc.observer_gain(m.A, m.C, [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j])
    r = obdsmc.robust_lqsmc(m, H, observer_delay=1, samples=20, rounds=1, seed=0)
    np.testing.assert_array_equal(r.controller.G,
                                  obdsmc.lqsmc(m.A, m.B, np.diag(10.0 ** r.params[:-1]), method="canonical"))
