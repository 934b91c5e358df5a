"""The switching laws of the loop: the thesis's boundary-layer law (3.3) and Gao, Wang & Homaifa's reaching law.

Each law against a NumPy transcription of its equations (docs/guide/laws.rst) for ``m, p`` in {1, 2, 3}, Gao's
predicted band against simulation, its parameters refused by name, and sweeps against ``simulate`` bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

import obdsmc
from obdsmc import _core, _scenario
from law_cases import law_case
from numerics import assert_matches, flat, user_shapes

CHANNELS = [(m, p) for m in (1, 2, 3) for p in (1, 2, 3)]
TS = 0.05


def transcribed_loop(A, B, C, G, H, xd, *, law, K=None, phi=None, qt=None, et=None, Ap=None, Bp=None, Cp=None,
                     d=0, din=0, dc=0, x0=None, xh0=None, w=None, u_max=None):
    """The loop written from its equations with whole histories and ``G B`` solved at every sample:
    ``s = G (xd - xh)``, then for ``law="boundary_layer"`` ``G B u = eq + K sat(s / phi)`` and for ``law="gao"``
    ``G B u = eq + (qT) s + (eT) sgn(s)`` with ``eq = G ((I - A) xh + xd(k+1) - xd(k))``. Returns ``u, y, s``."""
    Ap, Bp, Cp = (A if Ap is None else Ap), (B if Bp is None else Bp), (C if Cp is None else Cp)
    n, m = B.shape
    p = C.shape[0]
    N = xd.shape[0] - 1
    x = np.zeros(Ap.shape[0]) if x0 is None else np.array(x0, float)
    xh = np.zeros(n) if xh0 is None else np.array(xh0, float)
    us, ys, ss = [], [], []

    def u_at(i):
        return us[i] if i >= 0 else np.zeros(m)

    for k in range(N):
        y = Cp @ x
        if k >= 1:
            j = k - 1 - d
            xh = (A - H @ C) @ xh + B @ u_at(j - dc) + H @ (ys[j] if j >= 0 else np.zeros(p))
        s = G @ (xd[k] - xh)
        eq = G @ ((np.eye(n) - A) @ xh + xd[k + 1] - xd[k])
        if law == "boundary_layer":
            switching = K * np.clip(s / phi, -1.0, 1.0)
        else:
            switching = qt * s + et * np.sign(s)
        u = np.linalg.solve(G @ B, eq + switching)
        if u_max is not None:
            u = np.clip(u, -u_max, u_max)
        us.append(u)
        ys.append(y)
        ss.append(s)
        x = Ap @ x + Bp @ (u_at(k - din - dc) + (0 if w is None else w[k]))
    return np.array(us), np.array(ys), np.array(ss)


def case(m, p, seed=0, n=3, steps=60):
    rng = np.random.default_rng(100 * m + 10 * p + seed)
    (A, B, C, G, H), model, xd, x0, xh0 = law_case(rng, m, p, TS, n, steps)
    q = rng.uniform(0.2, 0.8, m) / TS
    eps = rng.uniform(0.01, 0.1, m) / TS
    return rng, (A, B, C, G, H), model, xd, x0, xh0, q, eps


@pytest.mark.parametrize("m,p", CHANNELS)
@pytest.mark.parametrize("law", ["boundary_layer", "gao"])
def test_every_law_matches_its_transcription(m, p, law):
    rng, (A, B, C, G, H), model, xd, x0, xh0, q, eps = case(m, p)
    K, phi = rng.uniform(0.1, 0.5, m), rng.uniform(0.5, 1.5, m)
    params = {} if law == "boundary_layer" else {"law": "gao", "q": q if m > 1 else q[0],
                                                  "epsilon": eps if m > 1 else eps[0]}
    ctl = obdsmc.Controller(model, G if m > 1 else G[0], H if p > 1 else H[:, 0], K, phi, **params)
    tr = obdsmc.simulate(ctl, xd, x0=x0, xh0=xh0)
    assert not tr.diverged
    want = transcribed_loop(A, B, C, G, H, xd, law=law, K=K, phi=phi, qt=q * TS, et=eps * TS, x0=x0, xh0=xh0)
    assert_matches(tr, want, m, p)
    assert np.shape(tr.u) == ((len(xd) - 1,) if m == 1 else (len(xd) - 1, m))


@pytest.mark.parametrize("m,p", CHANNELS)
def test_gao_with_a_limit_a_disturbance_and_a_plant_of_another_order_matches_its_transcription(m, p):
    rng, (A, B, C, G, H), model, xd, x0, xh0, q, eps = case(m, p, seed=1)
    n = A.shape[0]
    Ap = np.zeros((n + 1, n + 1))
    Ap[:n, :n], Ap[n, n] = A + 0.002 * rng.standard_normal((n, n)), 0.3
    Bp, Cp = np.vstack([B, 0.02 * np.ones((1, m))]), np.hstack([C, 0.01 * np.ones((p, 1))])
    plant = obdsmc.Model(Ap, *user_shapes(Bp, Cp), TS)
    w = 0.02 * rng.standard_normal((len(xd) - 1, m))
    ctl = obdsmc.Controller(model, G, H, 0.25, 1.0, law="gao", q=q, epsilon=eps)
    free = obdsmc.simulate(ctl, xd, plant=plant, x0=np.append(x0, 0.2), xh0=xh0, disturbance=w if m > 1 else w[:, 0])
    u_max = 0.7 * np.max(np.abs(flat(free.u, m)), axis=0)  # a limit that is active
    tr = obdsmc.simulate(ctl, xd, plant=plant, x0=np.append(x0, 0.2), xh0=xh0, disturbance=w if m > 1 else w[:, 0],
                         u_max=u_max)
    want = transcribed_loop(A, B, C, G, H, xd, law="gao", qt=q * TS, et=eps * TS, Ap=Ap, Bp=Bp, Cp=Cp,
                            x0=np.append(x0, 0.2), xh0=xh0, w=w, u_max=u_max)
    assert not tr.diverged and np.any(np.abs(flat(tr.u, m)) == u_max)
    assert_matches(tr, want, m, p)


@pytest.mark.parametrize("d,din,dc", [(1, 0, 0), (0, 1, 0), (0, 0, 1)])
def test_gao_with_delays_on_the_beam_matches_its_transcription(beam_designs, d, din, dc):
    """The beam's Section 4.2 LQ design (bounded under a sample of delay) with the reaching law, the three
    delay placements and white disturbance and noise drawn by the core and read back."""
    ctl0 = beam_designs["lq_diag"]
    m = ctl0.model
    ctl = obdsmc.Controller(m, ctl0.G, ctl0.H, ctl0.K, ctl0.phi, law="gao", q=0.2 / m.Ts, epsilon=0.01 / m.Ts)
    xd = obdsmc.xd_lqr(m, 150)
    tr = obdsmc.simulate(ctl, xd, observer_delay=d, input_delay=din, computation_delay=dc, x0=0.01 * np.ones(m.n))
    assert not tr.diverged
    A, B, C = m.A, m.B2, m.C2
    want = transcribed_loop(A, B, C, np.atleast_2d(ctl.G), ctl.H.reshape(m.n, -1), xd, law="gao",
                            qt=np.array([0.2]), et=np.array([0.01]), d=d, din=din, dc=dc, x0=0.01 * np.ones(m.n))
    assert_matches(tr, want, 1, 1)


@pytest.mark.parametrize("m,p", CHANNELS)
def test_gao_band_after_reaching_is_at_most_eps_t_over_one_minus_q_t(m, p):
    """On the exact model with a converged observer and no disturbance, every channel that has crossed its
    surface stays in ``|s_i| <= eps_i T / (1 - q_i T)``, and the tail is the 2-cycle ``+-eps_i T / (2 - q_i T)``
    of the map ``s -> (1 - qT) s - eT sgn(s)``."""
    rng, (A, B, C, G, H), model, xd, x0, xh0, q, eps = case(m, p, seed=2, steps=400)
    ctl = obdsmc.Controller(model, G, H, 0.25, 1.0, law="gao", q=q, epsilon=eps)
    x0 = 3.0 * x0
    tr = obdsmc.simulate(ctl, xd, x0=x0, xh0=x0)
    s = flat(tr.s, m)
    qt, et = q * TS, eps * TS
    band = et / (1 - qt)
    for i in range(m):
        crossed = np.flatnonzero(np.sign(s[1:, i]) != np.sign(s[:-1, i]))
        assert crossed.size, f"channel {i} never reached its surface"
        after = s[crossed[0] + 1:, i]
        assert np.max(np.abs(after)) <= band[i] * (1 + 1e-9)
        # the band is reached, not only respected: the first value after crossing can lie anywhere in it, the
        # tail sits on the 2-cycle
        np.testing.assert_allclose(np.abs(s[-20:, i]), et[i] / (2 - qt[i]), rtol=1e-6)
        # before reaching, |s| falls by at least eps T every sample (the reaching phase of the law)
        before = np.abs(s[: crossed[0] + 1, i])
        assert np.all(np.diff(before) <= -et[i] * (1 - 1e-9))


def test_the_band_grows_with_the_sampling_period_as_order_t():
    """Same continuous-time q and eps, periods T and T/2: the tail's band halves (it is eps T / (2 - q T))."""
    widths = []
    for ts in (0.02, 0.01):
        A = np.array([[1.0, ts], [0.0, 1.0]])
        B = np.array([0.5 * ts**2, ts])
        model = obdsmc.Model(A, B, np.array([1.0, 0.0]), ts)
        G = np.array([5.0, 1.0])
        H = obdsmc.observer_gain(A, np.array([1.0, 0.0]), [0.5, 0.6])
        ctl = obdsmc.Controller(model, G, H, 0.25, 1.0, law="gao", q=10.0, epsilon=2.0)
        steps = int(round(4.0 / ts))
        tr = obdsmc.simulate(ctl, np.zeros((steps + 1, 2)), x0=[1.0, 0.0], xh0=[1.0, 0.0])
        widths.append(np.max(np.abs(tr.s[-50:])))
        np.testing.assert_allclose(widths[-1], 2.0 * ts / (2 - 10.0 * ts), rtol=1e-6)
    # O(T): halving T halves the band, up to the factor (2 - q T) of the 2-cycle
    np.testing.assert_allclose(widths[0] / widths[1], 2 * (2 - 10.0 * 0.01) / (2 - 10.0 * 0.02), rtol=1e-6)


def bad_gao(model, G, H, **kw):
    return obdsmc.Controller(model, G, H, 0.25, 1.0, **kw)


@pytest.mark.parametrize("kw,match", [
    ({"law": "gao", "q": 20.0, "epsilon": 1.0}, r"^q: the reaching law needs 0 < q Ts < 1, got q Ts = 1\.0"),
    ({"law": "gao", "q": 0.0, "epsilon": 1.0}, r"^q: the reaching law needs 0 < q Ts < 1"),
    ({"law": "gao", "q": -1.0, "epsilon": 1.0}, r"^q: "),
    ({"law": "gao", "q": 1.0, "epsilon": 0.0}, r"^epsilon: the reaching law needs a finite epsilon Ts > 0"),
    ({"law": "gao", "q": 1.0, "epsilon": -2.0}, r"^epsilon: "),
    ({"law": "gao", "q": 1.0}, r"^epsilon: law='gao' needs it"),
    ({"law": "gao", "epsilon": 1.0}, r"^q: law='gao' needs it"),
    ({"law": "sliding", "q": 1.0, "epsilon": 1.0},
     r"^law: must be one of 'boundary_layer', 'gao', 'su', 'bartoszewicz', 'implicit', 'super_twisting', "
     r"got 'sliding'"),
    ({"law": 3}, r"^law: must be one of"),
    ({"q": 1.0}, r"^q: is a parameter of the reaching law"),
    ({"epsilon": 1.0}, r"^epsilon: is a parameter of the reaching law"),
])
def test_invalid_law_parameters_are_refused_by_name(kw, match):
    model = obdsmc.Model(np.diag([0.9, 0.8]), np.array([1.0, 0.5]), np.array([1.0, 0.0]), TS)
    with pytest.raises(obdsmc.ParameterError, match=match):
        bad_gao(model, np.array([1.0, 1.0]), np.array([0.5, 0.1]), **kw)


def test_per_input_parameters_are_named_by_channel_and_shape_checked():
    model = obdsmc.Model(np.diag([0.9, 0.8, 0.7]), np.eye(3)[:, :2], np.eye(3), TS)
    G, H = np.eye(3)[:2], 0.5 * np.eye(3)
    with pytest.raises(obdsmc.ParameterError, match=r"^q\[1\]: the reaching law needs 0 < q Ts < 1"):
        bad_gao(model, G, H, law="gao", q=[1.0, 40.0], epsilon=1.0)
    with pytest.raises(obdsmc.ParameterError, match=r"^epsilon\[0\]: "):
        bad_gao(model, G, H, law="gao", q=1.0, epsilon=[-1.0, 1.0])
    with pytest.raises(obdsmc.ParameterError, match=r"^epsilon\[1\]: .*nan"):
        bad_gao(model, G, H, law="gao", q=1.0, epsilon=[1.0, np.nan])
    with pytest.raises(obdsmc.ShapeError, match=r"^q: must be a number or have one value per input \(m = 2\)"):
        bad_gao(model, G, H, law="gao", q=[1.0, 2.0, 3.0], epsilon=1.0)


def test_the_core_checks_a_scenario_of_its_own_by_name():
    """The scenario contract checks the law's values where the core reads them (validate::reaching_law)."""
    rng, (A, B, C, G, H), model, xd, x0, xh0, q, eps = case(2, 1)
    ctl = obdsmc.Controller(model, G, H[:, 0], 0.25, 1.0, law="gao", q=q, epsilon=eps)
    good = _scenario.from_controller(ctl, xd=xd)
    assert good["law"] == "gao"
    for key, val, match in (("q_ts", np.array([0.5, 1.5]), r"^q\[1\]: the reaching law needs 0 < q Ts < 1"),
                            ("epsilon_ts", np.array([0.0, 0.1]), r"^epsilon\[0\]: "),
                            ("law", "sliding",
                             r"^law: must be 'boundary_layer', 'gao', 'su', 'bartoszewicz', 'implicit' or "
                             r"'super_twisting'")):
        with pytest.raises(obdsmc.ParameterError, match=match):
            _core.simulate({**good, key: val})
    with pytest.raises(obdsmc.ParameterError, match="q_ts"):
        _core.simulate({**good, "law": "boundary_layer"})
    with pytest.raises(obdsmc.ShapeError, match=r"^epsilon: must have one value per input"):
        _core.simulate({**good, "epsilon_ts": np.array([0.1, 0.1, 0.1])})


@pytest.mark.parametrize("m,p", [(1, 1), (2, 2), (3, 1)])
def test_sweep_points_are_simulate_bit_for_bit_under_gao(m, p):
    rng, (A, B, C, G, H), model, xd, x0, xh0, q, eps = case(m, p, seed=3, steps=120)
    ctl = obdsmc.Controller(model, G if m > 1 else G[0], H if p > 1 else H[:, 0], 0.25, 1.0, law="gao",
                            q=q if m > 1 else q[0], epsilon=eps if m > 1 else eps[0])
    res = obdsmc.sweep(ctl, xd, grid={"observer_delay": [0, 1, 2], "seed": [1, 2]}, x0=x0, xh0=xh0,
                       noise=0.01, disturbance=0.02)
    for idx in np.ndindex(*res.shape):
        pt = res.point(idx)
        tr = obdsmc.simulate(ctl, xd, observer_delay=pt["observer_delay"], seed=pt["seed"], x0=x0, xh0=xh0,
                             noise=0.01, disturbance=0.02)
        again = res.simulate(idx)
        np.testing.assert_array_equal(again.u, tr.u)
        got = obdsmc.metrics(tr, list(res.metrics))
        for name, val in got.items():
            np.testing.assert_array_equal(res[name][idx], val, err_msg=name)
    # the law changes the run: the boundary-layer sweep of the same grid differs
    bl = obdsmc.sweep(obdsmc.Controller(model, ctl.G, ctl.H, 0.25, 1.0), xd, grid={"observer_delay": [0, 1, 2],
                      "seed": [1, 2]}, x0=x0, xh0=xh0, noise=0.01, disturbance=0.02)
    name = next(iter(res.metrics))
    assert not np.array_equal(bl[name], res[name])


def test_a_sweep_over_boundary_layer_parameters_of_a_gao_controller_is_refused():
    rng, (A, B, C, G, H), model, xd, x0, xh0, q, eps = case(1, 1)
    ctl = obdsmc.Controller(model, G[0], H[:, 0], 0.25, 1.0, law="gao", q=q[0], epsilon=eps[0])
    for axis in ("K", "phi"):
        with pytest.raises(obdsmc.ParameterError, match=rf"grid\[\"{axis}\"\]: is a parameter of the "
                                                         "boundary-layer law, and the scenario's law is 'gao'"):
            obdsmc.sweep(ctl, xd, grid={axis: [0.5, 0.8]})


def test_the_loop_analysis_refuses_another_law_and_the_c_exporter_runs_it(tmp_path):
    rng, (A, B, C, G, H), model, xd, x0, xh0, q, eps = case(1, 1)
    ctl = obdsmc.Controller(model, G[0], H[:, 0], 0.25, 1.0, law="gao", q=q[0], epsilon=eps[0])
    for fn in (obdsmc.loop_matrix, obdsmc.stability):
        with pytest.raises(obdsmc.ParameterError, match=r"^controller: the loop analysis models a loop that is "
                                                        r"linear inside a band .*law='gao'"):
            fn(ctl)
    h, _ = obdsmc.export_c(ctl, tmp_path / "ctl")  # tests/export/test_export_laws.py checks its bits
    assert '#define OBDSMC_CTL_LAW "gao"' in h.read_text()


def test_the_default_law_is_the_boundary_layer_and_holds_no_reaching_parameters():
    rng, (A, B, C, G, H), model, xd, x0, xh0, q, eps = case(2, 2)
    ctl = obdsmc.Controller(model, G, H, 0.25, 1.0)
    assert ctl.law == "boundary_layer" and ctl.q is None and ctl.epsilon is None
    explicit = obdsmc.Controller(model, G, H, 0.25, 1.0, law="boundary_layer")
    np.testing.assert_array_equal(obdsmc.simulate(ctl, xd, x0=x0).u, obdsmc.simulate(explicit, xd, x0=x0).u)
    assert "q_ts" not in {k for k, val in _scenario.from_controller(ctl, xd=xd).items() if val is not None}


def test_the_boundary_layer_analyses_of_a_controller_refuse_the_reaching_law():
    """``A_eq``, Theorem 1's report and the loop transfer describe the boundary-layer law (3.3): a controller
    running ``law="gao"`` is refused by name instead of being analysed as if it ran (3.3)."""
    m = obdsmc.models.reduced_beam()
    G = obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100]))
    H = obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j])
    gao = obdsmc.Controller(m, G, H, 0.25, 1.0, law="gao", q=0.2 / m.Ts, epsilon=0.01 / m.Ts)
    for call, what in ((gao.equivalent_matrix, "equivalent_matrix"), (gao.report, "report"),
                       (lambda: obdsmc.loop_transfer(gao, [0.1, 1.0]), "loop_transfer")):
        with pytest.raises(obdsmc.ParameterError, match=f"controller: {what} models the boundary-layer law"):
            call()
    plain = obdsmc.Controller(m, G, H, 0.25, 1.0)
    assert plain.report().theorem1_holds and plain.equivalent_matrix().shape == (2, 2)
