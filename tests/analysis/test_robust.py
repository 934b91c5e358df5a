"""The robust surface search (``robust_lqsmc``, ``robust_place_g``): deterministic, its result its best
candidate and reproducible, stabilising delays where the thesis designs fail, against a mismatched plant, for
several inputs, and its bad arguments named."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import obdsmc
from obdsmc import models
from obdsmc.reproduce import mimo as rm

from constructions import broken_plant, raises_naming
from thesis_designs import BEAM_OBSERVER_POLES, section_4_2_designs, section_4_3_design


SAMPLES, ROUNDS = 200, 3


@pytest.fixture(scope="module")
def beam_model_and_H():
    m = models.flexible_beam()
    return m, obdsmc.observer_gain(m.A, m.C, BEAM_OBSERVER_POLES)


@pytest.fixture(scope="module")
def robust_d1(beam_model_and_H):
    m, H = beam_model_and_H
    return obdsmc.robust_lqsmc(m, H, observer_delay=1, samples=SAMPLES, rounds=ROUNDS, seed=3)


def robust(fn, m, H, **kw):
    kw.setdefault("samples", 10)
    kw.setdefault("rounds", 1)
    return fn(m, H, **kw)


ROBUST_BUDGET_CHILD = """
import numpy as np, obdsmc
m = obdsmc.models.reduced_beam()
H = obdsmc.observer_gain(m.A, m.C, [0.5, 0.6])
try:
    obdsmc.robust_lqsmc(m, H, samples=100000, rounds=100000)
except obdsmc.ObdsmcError as e:
    print("error", e)
except BaseException as e:
    print("raised", type(e).__name__, e)
else:
    print("ran")
"""


@pytest.fixture(scope="module")
def tank_model_and_observer():
    m, ctls = rm.quadruple_tank_designs()
    return m, np.asarray(list(ctls.values())[1].H)


def test_robust_search_is_deterministic(beam_model_and_H, robust_d1):
    m, H = beam_model_and_H
    again = obdsmc.robust_lqsmc(m, H, observer_delay=1, samples=SAMPLES, rounds=ROUNDS, seed=3)
    for field in ("params", "candidates_params", "candidates_rho", "candidates_cost"):
        np.testing.assert_array_equal(getattr(again, field), getattr(robust_d1, field))
    assert (again.rho, again.stable, again.cost) == (robust_d1.rho, robust_d1.stable, robust_d1.cost)
    np.testing.assert_array_equal(again.controller.G, robust_d1.controller.G)
    other = obdsmc.robust_lqsmc(m, H, observer_delay=1, samples=SAMPLES, rounds=ROUNDS, seed=4)
    assert not np.array_equal(other.candidates_params, robust_d1.candidates_params)


def test_robust_result_is_its_best_candidate_and_reproducible(beam_model_and_H, robust_d1):
    m, H = beam_model_and_H
    r = robust_d1
    assert isinstance(r, obdsmc.RobustDesign)
    assert r.candidates_params.shape == (SAMPLES * ROUNDS, m.n + 1)
    assert r.candidates_rho.shape == r.candidates_cost.shape == (SAMPLES * ROUNDS,)
    # Without xd there is no tie-break cost: the result is the smallest rho among all candidates.
    assert np.all(np.isinf(r.candidates_cost)) and np.isinf(r.cost)
    assert r.rho == np.min(r.candidates_rho)
    i = int(np.argmin(r.candidates_rho))
    np.testing.assert_array_equal(r.params, r.candidates_params[i])
    # The candidates stay in the default box: log10 Q_ii in [-2, 5], gamma in [0, 0.95].
    assert np.all(r.candidates_params[:, :-1] >= -2 - 1e-12) and np.all(r.candidates_params[:, :-1] <= 5 + 1e-12)
    assert np.all(r.candidates_params[:, -1] >= 0) and np.all(r.candidates_params[:, -1] <= 0.95)
    # The controller is the design its parameters describe.
    gamma = r.params[-1]
    ctl = r.controller
    assert ctl.model is m and ctl.phi == 1.0
    assert ctl.K == pytest.approx(1.0 - gamma, rel=1e-14, abs=1e-15)
    np.testing.assert_allclose(ctl.G, obdsmc.lqsmc(m.A, m.B, np.diag(10.0 ** r.params[:-1])), rtol=1e-9)
    np.testing.assert_array_equal(ctl.H, H)
    # The reported rho is the analysis's rho for the same delays.
    s = obdsmc.stability(ctl, observer_delay=1)
    assert r.rho == pytest.approx(s.rho, rel=1e-12)
    assert r.stable is s.stable is True
    # At least as good as the thesis's LQ design at one sample of delay (both are held at the observer's
    # 0.744 ± 0.667i, which no surface moves).
    thesis = obdsmc.stability(section_4_2_designs()["lq_diag"], observer_delay=1).rho
    assert r.rho <= thesis + 1e-10


def test_robust_search_stabilises_two_samples_where_the_thesis_designs_fail(beam_model_and_H, beam_designs):
    m, H = beam_model_and_H
    r = obdsmc.robust_lqsmc(m, H, observer_delay=2, samples=SAMPLES, rounds=ROUNDS, seed=0)
    assert r.stable
    assert r.rho == pytest.approx(obdsmc.stability(r.controller, observer_delay=2).rho, rel=1e-12)
    for ctl in beam_designs.values():
        assert r.rho < obdsmc.stability(ctl, observer_delay=2).rho


def test_robust_place_g(beam_model_and_H):
    m, H = beam_model_and_H
    r = obdsmc.robust_place_g(m, H, observer_delay=1, samples=SAMPLES, rounds=ROUNDS, seed=2,
                              pole_range=(-0.9, 0.9), gamma_range=(0.1, 0.9))
    again = obdsmc.robust_place_g(m, H, observer_delay=1, samples=SAMPLES, rounds=ROUNDS, seed=2,
                                  pole_range=(-0.9, 0.9), gamma_range=(0.1, 0.9))
    np.testing.assert_array_equal(r.candidates_params, again.candidates_params)
    assert r.candidates_params.shape == (SAMPLES * ROUNDS, m.n)
    assert np.all(np.abs(r.candidates_params[:, :-1]) <= 0.9)
    assert np.all((r.candidates_params[:, -1] >= 0.1) & (r.candidates_params[:, -1] <= 0.9))
    assert r.rho == np.min(r.candidates_rho)
    np.testing.assert_allclose(r.controller.G, obdsmc.place_g(m.A, m.B, r.params[:-1]), rtol=1e-9)
    assert r.controller.K == pytest.approx(1.0 - r.params[-1], rel=1e-14, abs=1e-15)
    assert r.rho == pytest.approx(obdsmc.stability(r.controller, observer_delay=1).rho, rel=1e-12)
    # Better than the thesis's manual place_g design, which one sample destabilises.
    assert r.stable and r.rho < obdsmc.stability(section_4_2_designs()["manual"], observer_delay=1).rho


def test_robust_search_with_xd_breaks_ties_by_tracking_cost(beam_model_and_H):
    m, H = beam_model_and_H
    xd = obdsmc.xd_lqr(m, 80)
    r = obdsmc.robust_lqsmc(m, H, observer_delay=1, xd=xd, samples=100, rounds=2, seed=5)
    rho_min = np.min(r.candidates_rho)
    tied = r.candidates_rho <= rho_min + 1e-4
    assert r.rho <= rho_min + 1e-4
    assert r.cost == np.min(r.candidates_cost[tied])
    # The cost is the ISE of y - C xd of the delayed run of the returned controller.
    tr = obdsmc.simulate(r.controller, xd, observer_delay=1)
    assert not tr.diverged
    assert r.cost == pytest.approx(np.sum((tr.y - tr.y_desired) ** 2), rel=1e-9)


def test_robust_search_against_a_mismatched_plant(beam_model_and_H):
    """The reduced (double-integrator) design model against the full beam, one sample of delay."""
    m = models.reduced_beam()
    H = obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j])
    plant = models.flexible_beam(damping="physical")
    r = obdsmc.robust_lqsmc(m, H, plant=plant, observer_delay=1, samples=SAMPLES, rounds=ROUNDS, seed=1)
    s = obdsmc.stability(r.controller, plant=plant, observer_delay=1)
    assert r.rho == pytest.approx(s.rho, rel=1e-12)
    assert r.rho == np.min(r.candidates_rho)
    assert r.rho <= obdsmc.stability(section_4_3_design(), plant=plant, observer_delay=1).rho + 1e-12


# --- several inputs -------------------------------------------------------------------------------------------------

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


# --- bad inputs -----------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("q_range", [(0, 1), (-1, 1), (10, 1), (1, np.nan), (np.nan, 1)])
def test_robust_bad_q_range_values(beam_model_and_H, q_range):
    m, H = beam_model_and_H
    raises_naming(obdsmc.ParameterError, "q_range", robust, obdsmc.robust_lqsmc, m, H, q_range=q_range)


@pytest.mark.parametrize("q_range", [(1, np.inf), (1, 2, 3), (5,), 5, ("a", "b"), None])
def test_robust_malformed_q_range_is_an_obdsmc_error_naming_q_range(beam_model_and_H, q_range):
    """Regression (fixed): (1, inf) is reported as ``bounds`` (an internal name); a range of the wrong length, a scalar or strings
    escape as bare ValueError / TypeError from tuple unpacking or float()."""
    m, H = beam_model_and_H
    raises_naming(obdsmc.ObdsmcError, "q_range", robust, obdsmc.robust_lqsmc, m, H, q_range=q_range)


@pytest.mark.parametrize("fn", [obdsmc.robust_lqsmc, obdsmc.robust_place_g], ids=lambda f: f.__name__)
@pytest.mark.parametrize("gamma_range", [(0.9, 0.1), (np.nan, 0.5), (0.0, np.inf), (0.1, 0.2, 0.3), ("a", 1),
                                         0.5, (1.5, 2.0)])
def test_robust_bad_gamma_range_is_an_obdsmc_error_naming_gamma_range(beam_model_and_H, fn, gamma_range):
    """Regression (fixed): reversed / non-finite ranges are reported as ``bounds``; a wrong length or strings escape as bare
    ValueError; a range with gamma > 1 everywhere (K < 0 for every candidate) ends as NumericalError "no
    candidate design in the searched box could be computed" instead of naming gamma_range."""
    m, H = beam_model_and_H
    raises_naming(obdsmc.ParameterError, "gamma_range", robust, fn, m, H, gamma_range=gamma_range)


@pytest.mark.parametrize("pole_range", [(0.9, 0.1), (np.nan, 0.5), (0.1, 0.2, 0.3)])
def test_robust_place_g_bad_pole_range_names_pole_range(beam_model_and_H, pole_range):
    """Regression (fixed): as gamma_range — ``bounds`` in the message, or a bare ValueError."""
    m, H = beam_model_and_H
    raises_naming(obdsmc.ParameterError, "pole_range", robust, obdsmc.robust_place_g, m, H, pole_range=pole_range)


@pytest.mark.parametrize("arg", ["samples", "rounds"])
@pytest.mark.parametrize("bad", [0, -1, 1.5, "10", True, None, 10**6])
def test_robust_bad_counts(beam_model_and_H, arg, bad):
    m, H = beam_model_and_H
    raises_naming(obdsmc.ParameterError, arg, robust, obdsmc.robust_lqsmc, m, H, **{arg: bad})


@pytest.mark.parametrize("bad", [-1, 1.5, "0", None])
def test_robust_bad_seed(beam_model_and_H, bad):
    m, H = beam_model_and_H
    raises_naming(obdsmc.ParameterError, "seed", robust, obdsmc.robust_lqsmc, m, H, seed=bad)


@pytest.mark.parametrize("seed", [123_456, 2**32, 2**64 - 1])
def test_robust_accepts_any_64_bit_seed(beam_model_and_H, seed):
    """Regression (fixed): the seed is checked with the delay validator, so any seed above 100000 is refused with "seed: must
    be at most 100000 samples" (simulate accepts every seed in [0, 2**64))."""
    m, H = beam_model_and_H
    r = robust(obdsmc.robust_lqsmc, m, H, seed=seed)
    assert np.isfinite(r.rho)


def test_robust_absurd_budget_is_refused_not_an_abort():
    """Regression (fixed): samples and rounds are each allowed up to 100000, and the Rust search reserves samples * rounds
    candidates up front: 1e10 candidates is a 640 GB allocation, and the interpreter aborts ("memory allocation
    of 640000000000 bytes failed", SIGABRT). The budget should be refused with a ParameterError."""
    try:
        out = subprocess.run([sys.executable, "-c", ROBUST_BUDGET_CHILD], capture_output=True, text=True,
                             timeout=6)
    except subprocess.TimeoutExpired:
        pytest.fail("robust_lqsmc(samples=100000, rounds=100000) neither returned nor raised within 6 s")
    assert out.returncode == 0, f"child died with {out.returncode}: {out.stderr[:300]}"
    assert out.stdout.startswith("error"), out.stdout


@pytest.mark.parametrize("fn", [obdsmc.robust_lqsmc, obdsmc.robust_place_g], ids=lambda f: f.__name__)
def test_robust_bad_model_plant_H_phi_xd_delays(beam_model_and_H, fn):
    m, H = beam_model_and_H
    raises_naming(obdsmc.ParameterError, "plant", robust, fn, m, H, plant=np.eye(4))
    raises_naming(obdsmc.ShapeError, "H", robust, fn, m, H[:3])
    raises_naming(obdsmc.ParameterError, "phi", robust, fn, m, H, phi=0.0)
    raises_naming(obdsmc.ParameterError, "phi", robust, fn, m, H, phi=-1.0)
    raises_naming(obdsmc.ObdsmcError, "phi", robust, fn, m, H, phi=np.nan)
    raises_naming(obdsmc.ShapeError, "xd", robust, fn, m, H, xd=np.zeros((5, 3)))
    raises_naming(obdsmc.ShapeError, "xd", robust, fn, m, H, xd=np.zeros((1, 4)))
    for arg in ("observer_delay", "input_delay"):
        for bad in (-1, 1.5, True):
            raises_naming(obdsmc.ParameterError, arg, robust, fn, m, H, **{arg: bad})


@pytest.mark.parametrize("fn", [obdsmc.robust_lqsmc, obdsmc.robust_place_g], ids=lambda f: f.__name__)
def test_robust_model_not_a_model(beam_model_and_H, fn):
    """Regression (fixed): ``model.n`` is read (to build the bounds) before the type check, so a non-Model escapes as
    AttributeError instead of ParameterError naming ``model``."""
    _, H = beam_model_and_H
    raises_naming(obdsmc.ParameterError, "model", robust, fn, "not a model", H)


@pytest.mark.parametrize("arg", ["observer_delay", "input_delay"])
def test_robust_delay_beyond_the_loop_limit_names_the_delay(beam_model_and_H, arg):
    """Regression (fixed): every candidate's loop matrix fails on the 2000-sample limit, each failure is swallowed as rho = inf,
    and the search ends with NumericalError "no candidate design in the searched box could be computed" instead
    of a ParameterError naming the delay."""
    m, H = beam_model_and_H
    raises_naming(obdsmc.ParameterError, arg, robust, obdsmc.robust_lqsmc, m, H, samples=1, **{arg: 2001})


@pytest.mark.parametrize("attr, value, name", [("B", np.ones(3), "plant B"), ("C", np.ones(5), "plant C"),
                                                ("A", np.ones((4, 3)), "plant A")])
def test_robust_incompatible_plant_is_a_shape_error(beam_model_and_H, attr, value, name):
    """Regression (fixed): as the delays — a plant whose matrices do not fit together makes every candidate fail and is reported
    as NumericalError "no candidate design ..." instead of ShapeError naming the plant matrix."""
    m, H = beam_model_and_H
    raises_naming(obdsmc.ShapeError, name, robust, obdsmc.robust_lqsmc, m, H, plant=broken_plant(m, attr, value))
