"""Sweep axes that design their surfaces (``Q``, ``poles``) for a model of several inputs: each point is the
simulate run of the surface the public ``lqsmc`` / ``place_g`` design for it, bit for bit; a failed row fails
alone; the table has one column per surface entry."""

import numpy as np
import pytest

import obdsmc
from obdsmc import reproduce_mimo as rm


@pytest.fixture(scope="module")
def tank_case():
    m, ctls = rm.quadruple_tank_designs()
    return m, list(ctls.values())[1], rm.step_xd(m, 0, steps=80)


X0 = [0.0, 0.0, 1.0, 1.0]


def test_q_axis_points_equal_simulate_of_lqsmc(tank_case):
    m, c, xd = tank_case
    Qs = np.array([[1, 1, 0.01, 0.01], [10, 1, 0.1, 0.1], [1, 10, 1, 1.0]])
    res = obdsmc.sweep(c, xd, grid={"Q": Qs, "computation_delay": [0, 1]}, x0=X0, metrics=["ise", "max_abs_u"])
    assert res.shape == (3, 2) and res.surfaces.shape == (3, 2, 4)
    for i, q in enumerate(Qs):
        G = obdsmc.lqsmc(m.A, m.B, np.diag(q))
        np.testing.assert_array_equal(res.surfaces[i], G)
        for j, dl in enumerate([0, 1]):
            t = obdsmc.simulate(obdsmc.Controller(m, G, c.H, c.K, c.phi), xd, x0=X0, computation_delay=dl)
            mt = obdsmc.metrics(t, ["ise", "max_abs_u"])
            assert mt["ise"] == res["ise"][i, j] and mt["max_abs_u"] == res["max_abs_u"][i, j]


def test_poles_axis_points_equal_simulate_of_place_g(tank_case):
    m, c, xd = tank_case
    P = np.array([[0.9, 0.95], [0.8, 0.85], [0.5 + 0.1j, 0.5 - 0.1j]])
    res = obdsmc.sweep(c, xd, grid={"poles": P}, x0=X0, metrics=["ise"])
    for i, p in enumerate(P):
        G = obdsmc.place_g(m.A, m.B, p)
        t = obdsmc.simulate(obdsmc.Controller(m, G, c.H, c.K, c.phi), xd, x0=X0)
        assert obdsmc.metrics(t, ["ise"])["ise"] == res["ise"][i]
    df = res.to_pandas()
    assert [f"G[{i},{j}]" for i in range(2) for j in range(4)] == [k for k in df.columns if k.startswith("G[")]
    np.testing.assert_array_equal(df["G[1,2]"].to_numpy(), res.surfaces[:, 1, 2])


def test_per_input_gain_axis_has_one_column_per_input(tank_case):
    m, c, xd = tank_case
    K = np.array([[0.25, 0.25], [0.1, 0.4]])
    res = obdsmc.sweep(c, xd, grid={"K": K}, x0=X0, metrics=["ise"])
    df = res.to_pandas()
    np.testing.assert_array_equal(df["K[1]"].to_numpy(), K[:, 1])


def test_a_failed_row_fails_alone(tank_case):
    m, c, xd = tank_case
    bad = np.array([[1, 1, 0.01, 0.01], [1, 1, -1, 0.01]])
    with pytest.raises(obdsmc.BatchDesignError, match="row 1"):
        obdsmc.sweep(c, xd, grid={"Q": bad}, metrics=["ise"])
    r = obdsmc.sweep(c, xd, grid={"Q": bad}, metrics=["ise"], on_error="nan")
    assert list(r.failed) == [False, True] and np.isnan(r["ise"][1]) and np.isfinite(r["ise"][0])
    assert "positive semidefinite" in r.reasons[1]


def test_wrong_pole_count_names_the_axis(tank_case):
    m, c, xd = tank_case
    with pytest.raises(obdsmc.ObdsmcError, match="poles"):
        obdsmc.sweep(c, xd, grid={"poles": [[0.9, 0.95, 0.97]]}, metrics=["ise"])
