"""The scenario dict every loop entry point runs from: one builder (``obdsmc._scenario``) makes exactly the
contract's keys and types, and the core's conversion of it (its contract in ``_core.pyi``) takes the defaults and
refuses what is wrong, naming the key."""

from __future__ import annotations

import numpy as np
import pytest

import obdsmc
from obdsmc import _core, _scenario


KEYS = {"A", "B", "C", "H", "G", "K", "phi", "plant_A", "plant_B", "plant_C", "xd", "ts", "x0", "xh0",
        "observer_delay", "input_delay", "computation_delay", "predictor", "u_max", "divergence_bound", "disturbance", "disturbance_std", "noise",
        "noise_std", "seed", "law", "q_ts", "epsilon_ts", "d_lower", "d_upper", "reaching_steps",
        "k1_ts", "k2_ts2"}


def _controller():
    m = obdsmc.models.reduced_beam()
    return obdsmc.Controller(m, [1.0, 2.0], [[0.3], [0.4]], 0.25, 1.0)


A = np.array([[1.0, 0.1], [0.0, 1.0]])
B = np.array([0.005, 0.1])
C = np.array([1.0, 0.0])
BASE = {"A": A, "B": B, "C": C, "H": np.array([0.5, 1.0]), "G": np.array([1.0, 0.5]), "K": 0.1, "phi": 1.0,
        "xd": np.outer(np.ones(21), [1.0, 0.0])}


# --- the builder ----------------------------------------------------------------------------------------------------

def test_the_builder_makes_the_contracts_keys_and_types():
    ctl = _controller()
    xd = [[0.0, 0.0], [0.1, 0.2], [0.2, 0.4]]
    s = _scenario.from_controller(ctl, xd=xd, plant=obdsmc.models.flexible_beam(), x0=[[1.0], [0], [0], [0]],
                                  xh0=[0.0, 0.1], observer_delay=np.int64(1), input_delay=2, disturbance=[0.1, 0.2],
                                  noise=0.01, u_max=3, seed=np.uint64(2**64 - 1), divergence_bound=10)
    assert set(s) == KEYS
    for key, shape in [("A", (2, 2)), ("B", (2,)), ("C", (2,)), ("H", (2,)), ("G", (2,)), ("plant_A", (4, 4)),
                       ("plant_B", (4,)), ("plant_C", (4,)), ("xd", (3, 2)), ("x0", (4,)), ("xh0", (2,)),
                       ("disturbance", (2,))]:
        arr = s[key]
        assert type(arr) is np.ndarray and arr.dtype == np.float64 and arr.flags.c_contiguous, key
        assert arr.shape == shape, key
    for key in ("K", "phi", "ts", "u_max", "divergence_bound", "noise_std"):
        assert type(s[key]) is float, key
    for key in ("observer_delay", "input_delay", "computation_delay", "seed"):
        assert type(s[key]) is int, key
    assert s["predictor"] is False
    assert s["noise"] is None and s["disturbance_std"] is None and s["seed"] == 2**64 - 1
    assert s["law"] == "boundary_layer" and s["q_ts"] is None and s["epsilon_ts"] is None


def test_defaults_are_none_or_the_contracts():
    s = _scenario.from_controller(_controller(), require_xd=False)
    assert s["xd"] is None and s["x0"] is None and s["xh0"] is None and s["u_max"] is None
    assert (s["observer_delay"], s["input_delay"], s["seed"], s["divergence_bound"]) == (0, 0, 0, 1e6)
    np.testing.assert_array_equal(s["plant_A"], s["A"])


# --- the core's conversion ------------------------------------------------------------------------------------------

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
