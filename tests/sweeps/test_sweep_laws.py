"""A sweep over switching laws: ``grid={"law": [...]}``, each value a law's name or a dict of ``"law"`` and its
keywords, every point bit for bit the ``simulate`` run of the controller with that law; its values checked by
name."""

from __future__ import annotations

import numpy as np
import pytest

import obdsmc
from numerics import random_loop, user_shapes

TS = 0.05
LAWS = ["boundary_layer", {"law": "gao", "q": 4.0, "epsilon": 0.4}, "su",
        {"law": "bartoszewicz", "d_lower": -0.01, "d_upper": 0.02, "reaching_steps": 6}, "implicit",
        {"law": "gao", "q": 10.0, "epsilon": 1.0}]


def case(m, p, seed=0, n=3, steps=80):
    rng = np.random.default_rng(500 + 10 * m + p + seed)
    A, B, C, _, H = random_loop(rng, n, m, p)
    G = np.atleast_2d(obdsmc.lqsmc(A, B, np.eye(n)))
    model = obdsmc.Model(A, *user_shapes(B, C), TS)
    xd = np.zeros((steps + 1, n))
    xd[0] = 0.5 * rng.standard_normal(n)
    for k in range(steps):
        xd[k + 1] = A @ xd[k] + B @ (0.2 * rng.standard_normal(m))
    ctl = obdsmc.Controller(model, G if m > 1 else G[0], H if p > 1 else H[:, 0], 0.25, 1.0)
    return rng, ctl, xd, rng.standard_normal(n)


def with_law(ctl, spec, **kw):
    spec = {"law": spec} if isinstance(spec, str) else spec
    return obdsmc.Controller(ctl.model, ctl.G, ctl.H, kw.get("K", ctl.K), ctl.phi, **spec)


@pytest.mark.parametrize("m,p", [(1, 1), (2, 2), (3, 1), (2, 3)])
def test_every_point_of_a_law_axis_is_simulate_bit_for_bit(m, p):
    rng, ctl, xd, x0 = case(m, p)
    grid = {"observer_delay": [0, 1], "law": LAWS, "K": [0.1, 0.3], "seed": [1, 2]}
    res = obdsmc.sweep(ctl, xd, grid=grid, x0=x0, noise=0.01, disturbance=0.02, u_max=3.0)
    assert res.shape == (2, 6, 2, 2) and res.dims == ("observer_delay", "law", "K", "seed")
    for idx in np.ndindex(*res.shape):
        pt = res.point(idx)
        c = with_law(ctl, pt["law"], K=pt["K"])
        tr = obdsmc.simulate(c, xd, observer_delay=pt["observer_delay"], seed=pt["seed"], x0=x0, noise=0.01,
                             disturbance=0.02, u_max=3.0)
        again = res.simulate(idx)
        np.testing.assert_array_equal(again.u, tr.u)
        assert again.diverged == tr.diverged
        for name, val in obdsmc.metrics(tr, list(res.metrics)).items():
            np.testing.assert_array_equal(res[name][idx], val, err_msg=f"{name} at {idx}")
    # the laws run differently: one metric of the six laws at the same other parameters
    name = next(iter(res.metrics))
    assert len({float(res[name][0, law, 1, 0]) for law in range(6)}) == 6


def test_a_law_axis_zipped_with_a_gain_and_its_table():
    rng, ctl, xd, x0 = case(1, 1, seed=1)
    res = obdsmc.sweep(ctl, xd, grid={"law": ["boundary_layer", "implicit"], "K": [0.2, 0.4]}, zip=True, x0=x0)
    np.testing.assert_array_equal(res.simulate(1).u, obdsmc.simulate(with_law(ctl, "implicit", K=0.4), xd, x0=x0).u)
    assert res.point(1) == {"law": {"law": "implicit"}, "K": 0.4}
    table = res.to_csv()
    assert table.splitlines()[0].startswith("law,K,") and table.splitlines()[2].startswith("implicit,0.4,")
    gao = obdsmc.sweep(ctl, xd, grid={"law": [{"law": "gao", "q": 4.0, "epsilon": 0.4}]}, x0=x0)
    assert gao.to_csv().splitlines()[1].startswith('"gao(q=4.0, epsilon=0.4)",')


@pytest.mark.parametrize("law,match", [
    ("sliding", r"^grid\['law'\]\[0\]: law: must be one of 'boundary_layer'"),
    ({"law": "gao", "q": 40.0, "epsilon": 1.0}, r"^grid\['law'\]\[0\]: q: the reaching law needs 0 < q Ts < 1"),
    ({"law": "bartoszewicz", "d_lower": 0.1, "d_upper": 0.0, "reaching_steps": 2},
     r"^grid\['law'\]\[0\]: d_upper: must be finite and at least d_lower"),
    ({"law": "su", "q": 1.0}, r"^grid\['law'\]\[0\]: q: is a parameter of the reaching law"),
    ({"law": "gao", "rate": 1.0}, r"^grid\['law'\]\[0\]: unknown keyword 'rate'"),
    ({"q": 1.0}, r"^grid\['law'\]\[0\]: must be a law's name or a dict with the key 'law'"),
    (3, r"^grid\['law'\]\[0\]: must be a law's name"),
])
def test_bad_laws_of_the_axis_are_named(law, match):
    rng, ctl, xd, x0 = case(1, 1)
    with pytest.raises(obdsmc.ParameterError, match=match):
        obdsmc.sweep(ctl, xd, grid={"law": [law]})


def test_the_axis_must_be_a_list_and_a_gain_axis_must_serve_one_of_its_laws():
    rng, ctl, xd, x0 = case(2, 1)
    with pytest.raises(obdsmc.ParameterError, match=r"^grid\['law'\]: must be a list of laws"):
        obdsmc.sweep(ctl, xd, grid={"law": "gao"})
    with pytest.raises(obdsmc.ShapeError, match=r"^grid\['law'\]\[0\]: q: must be a number or have one value per "
                                                r"input \(m = 2\)"):
        obdsmc.sweep(ctl, xd, grid={"law": [{"law": "gao", "q": [1.0, 2.0, 3.0], "epsilon": 1.0}]})
    with pytest.raises(obdsmc.ParameterError, match=r"grid\[\"phi\"\]: is a parameter of the boundary-layer law, "
                                                    r"and no law of grid\[\"law\"\] uses it"):
        obdsmc.sweep(ctl, xd, grid={"law": ["su", "implicit"], "phi": [0.5, 1.0]})
    res = obdsmc.sweep(ctl, xd, grid={"law": ["su", "implicit"], "K": [0.1, 0.2]})
    assert res.shape == (2, 2)


@pytest.mark.parametrize("law,top", [("su", 2.0), ({"law": "bartoszewicz", "d_lower": -0.01, "d_upper": 0.02,
                                                   "reaching_steps": 6}, 2.0),
                                     ({"law": "super_twisting", "k1": 2.0, "k2": 5.0}, 10.0)])
def test_a_law_with_memory_is_rewound_with_its_block(law, top):
    """Lanes of one vector diverge at different, late samples (a plant input gain beyond what the deadbeat law
    tolerates, the excess graded): the kernel rewinds a block in which a lane may have diverged and runs it again
    with the exact test, and the law's memory must go back with the state. Every point is simulate's."""
    m = obdsmc.models.reduced_beam()
    G = obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100]))
    H = obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j])
    c = with_law(obdsmc.Controller(m, G, H, 0.25, 1.0), law)
    xd = obdsmc.xd_lqr(m, 400)
    gains = np.linspace(0.8, top, 32)  # the super-twisting law tolerates gains up to about 4
    res = obdsmc.sweep(c, xd, grid={"input_gain": gains}, metrics=["ise", "effort", "max_abs_u"])
    at = res.diverged_at
    late = [int(k) for k in at if k >= 0]
    # several lanes, past the first block, at different samples, beside lanes that do not diverge
    assert len(set(late)) >= 3 and min(late) > 32 and len(late) < len(gains), at
    for i, g in enumerate(gains):
        pl = obdsmc.Model(m.A, g * m.B, m.C, m.Ts)
        tr = obdsmc.simulate(c, xd, plant=pl)
        assert (tr.diverged_at if tr.diverged else -1) == at[i], i
        for name, val in obdsmc.metrics(tr, list(res.metrics)).items():
            np.testing.assert_array_equal(res[name][i], val, err_msg=f"{name} at {i}")


def test_a_law_axis_over_the_gains_is_simulate_bit_for_bit():
    """A law axis over the super-twisting gains beside other laws, every point simulate's (the core's plan takes
    such an axis: rust/sim/sweep/mod.rs tests it)."""
    rng, ctl, xd, x0 = case(2, 2, seed=9)
    laws = [{"law": "super_twisting", "k1": k1, "k2": k2} for k1 in (2.0, 6.0) for k2 in (20.0, 60.0)] + ["su"]
    res = obdsmc.sweep(ctl, xd, grid={"law": laws}, x0=x0, disturbance=0.02, u_max=3.0)
    for i, spec in enumerate(laws):
        tr = obdsmc.simulate(with_law(ctl, spec), xd, x0=x0, disturbance=0.02, u_max=3.0)
        np.testing.assert_array_equal(res.simulate((i,)).u, tr.u)
