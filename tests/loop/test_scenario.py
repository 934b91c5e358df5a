"""The scenario dict: one builder (``obdsmc._scenario``) makes exactly the contract's keys and types,
and every loop entry point runs from it."""

from __future__ import annotations

import numpy as np

import obdsmc
from obdsmc import _scenario

KEYS = {"A", "B", "C", "H", "G", "K", "phi", "plant_A", "plant_B", "plant_C", "xd", "ts", "x0", "xh0",
        "observer_delay", "input_delay", "computation_delay", "predictor", "u_max", "divergence_bound", "disturbance", "disturbance_std", "noise",
        "noise_std", "seed"}


def _controller():
    m = obdsmc.models.reduced_beam()
    return obdsmc.Controller(m, [1.0, 2.0], [[0.3], [0.4]], 0.25, 1.0)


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


def test_defaults_are_none_or_the_contracts():
    s = _scenario.from_controller(_controller(), require_xd=False)
    assert s["xd"] is None and s["x0"] is None and s["xh0"] is None and s["u_max"] is None
    assert (s["observer_delay"], s["input_delay"], s["seed"], s["divergence_bound"]) == (0, 0, 0, 1e6)
    np.testing.assert_array_equal(s["plant_A"], s["A"])
