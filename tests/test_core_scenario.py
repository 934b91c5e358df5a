"""The scenario dict of ``_core`` (its contract in ``_core.pyi``): defaults, and what its conversion refuses, naming the key."""

import numpy as np
import pytest

import obdsmc
from obdsmc import _core

A = np.array([[1.0, 0.1], [0.0, 1.0]])
B = np.array([0.005, 0.1])
C = np.array([1.0, 0.0])
BASE = {"A": A, "B": B, "C": C, "H": np.array([0.5, 1.0]), "G": np.array([1.0, 0.5]), "K": 0.1, "phi": 1.0,
        "xd": np.outer(np.ones(21), [1.0, 0.0])}


def test_missing_keys_and_none_take_the_defaults():
    full = {**BASE, "plant_A": A, "plant_B": B, "plant_C": C, "x0": np.zeros(2), "xh0": np.zeros(2),
            "observer_delay": 0, "input_delay": 0, "u_max": None, "divergence_bound": 1e6, "disturbance": None,
            "disturbance_std": None, "noise": None, "noise_std": None, "seed": 0, "ts": 1.0}
    nones = {**BASE, **{k: None for k in full if k not in BASE}}
    ref = _core.simulate(full)
    for sc in (BASE, nones):
        out = _core.simulate(sc)
        for k in ("x", "xh", "u", "s", "y"):
            np.testing.assert_array_equal(out[k], ref[k])
        assert out["diverged_at"] == ref["diverged_at"]


@pytest.mark.parametrize("change, error, message", [
    ({"foo": 1}, obdsmc.ParameterError, "scenario: unknown key 'foo'"),
    ({"A": None}, obdsmc.ParameterError, "scenario: missing key 'A'"),
    ({"xd": None}, obdsmc.ParameterError, "xd: the desired states are needed"),
    # B may be 1-D (one input) or 2-D (n x m); a 3-D B is refused with its rank
    ({"B": B[:, None, None]}, obdsmc.ShapeError, r"scenario\['B'\]: must be a 2-D array, got shape \(2, 1, 1\)"),
    ({"xd": np.zeros(3)}, obdsmc.ShapeError, r"scenario\['xd'\]: must be a 2-D array"),
    ({"B": np.array([1, 2])}, TypeError, r"scenario\['B'\]: must be a float64 array, got dtype int64"),
    ({"H": [0.5, 1.0]}, TypeError, r"scenario\['H'\]: must be a float64 NumPy array, got list"),
    ({"K": "0.1"}, TypeError, r"scenario\['K'\]: must be a float"),
    ({"seed": 1.0}, TypeError, r"scenario\['seed'\]: must be an integer"),
    ({"observer_delay": True}, TypeError, r"scenario\['observer_delay'\]: must be an integer, got bool"),
    ({"seed": 2**64}, obdsmc.ParameterError, r"scenario\['seed'\]: must be a non-negative integer below 2\*\*64"),
    ({"noise": np.zeros(20), "noise_std": 0.1}, obdsmc.ParameterError, "'noise' .* and 'noise_std' .* exclude"),
    ({"xd": np.zeros((21, 3))}, obdsmc.ShapeError, r"xd: must have one column per state of the design model \(2\)"),
])
def test_conversion_errors_name_the_key(change, error, message):
    with pytest.raises(error, match=message):
        _core.simulate({k: v for k, v in {**BASE, **change}.items() if not (k in ("A", "xd") and v is None)})


def test_not_a_dict():
    with pytest.raises(TypeError, match="scenario: must be a dict, got list"):
        _core.loop_matrix([A, B])


def test_delay_rhos_holds_the_other_delay_of_the_scenario():
    """``delay_rhos(scenario, "observer", d)`` varies the observer delay with the scenario's input delay."""
    rhos = _core.delay_rhos({**BASE, "input_delay": 2, "observer_delay": 5}, "observer", 3)
    for j, rho in enumerate(rhos):
        ev = _core.loop_stability({**BASE, "observer_delay": j, "input_delay": 2})[1]
        assert rho == ev


def test_the_core_limits_are_exported():
    assert _core.MAX_DELAY == 100_000 and _core.SURFACE_TOL == 1e-12
    assert _core.METRICS[:2] == ("ise", "iae") and len(set(_core.METRICS)) == len(_core.METRICS) == 11
