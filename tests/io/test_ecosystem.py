"""obdsmc among python-control and scipy.signal: systems in and out, c2d's methods against cont2discrete."""

import sys

import numpy as np
import pytest

import obdsmc

from thesis_designs import BEAM_OBSERVER_POLES

control = pytest.importorskip("control")
signal = pytest.importorskip("scipy.signal")


@pytest.fixture
def beam_ss(beam_model):
    """The beam as a python-control user has it: continuous, named, discretised by control.c2d."""
    sysc = control.ss(beam_model.Ac, beam_model.Bc.reshape(-1, 1), beam_model.C.reshape(1, -1), 0, name="beam",
                      states=["position", "velocity", "mode1", "mode2"], inputs=["torque"], outputs=["tip"])
    return control.c2d(sysc, 0.02)


# ---------------------------------------------------------------------------------------------------------------
# Systems in


def test_model_of_a_python_control_statespace(beam_model, beam_ss):
    m = obdsmc.Model(beam_ss)
    assert m.Ts == 0.02 and m.n == 4
    np.testing.assert_allclose(m.A, beam_model.A, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.B, beam_model.B, rtol=0, atol=1e-14)
    assert m.state_names == ("position", "velocity", "mode1", "mode2")
    assert (m.input_name, m.output_name) == ("torque", "tip")
    assert m.name.startswith("beam")
    assert obdsmc.Model.from_statespace(beam_ss).state_names == m.state_names


def test_python_control_defaults_are_not_names():
    m = obdsmc.Model(control.ss([[0.5]], [[1.0]], [[1.0]], 0, 0.1))
    assert m.state_names is None and m.input_name is None and m.output_name is None and m.name == ""


def test_model_of_scipy_discrete_systems():
    ss = signal.StateSpace([[1.0, 0.1], [0, 1]], [[0.005], [0.1]], [[1.0, 0]], [[0.0]], dt=0.1)
    m = obdsmc.Model(ss)
    assert m.Ts == 0.1 and np.array_equal(m.B, [0.005, 0.1])
    tf = obdsmc.Model(signal.dlti([1.0], [1.0, -0.5], dt=0.05))
    assert tf.n == 1 and tf.Ts == 0.05 and np.allclose(np.linalg.eigvals(tf.A), 0.5)


def test_round_trips(beam_model):
    named = obdsmc.Model(beam_model.A, beam_model.B, beam_model.C, beam_model.Ts, name="beam",
                         state_names=["a", "b", "c", "d"], input_name="u_in", output_name="y_out")
    ss = named.to_statespace()
    assert isinstance(ss, control.StateSpace) and ss.dt == 0.02
    assert ss.state_labels == ["a", "b", "c", "d"] and ss.input_labels == ["u_in"] and ss.output_labels == ["y_out"]
    back = obdsmc.Model(ss)
    assert np.array_equal(back.A, beam_model.A) and np.array_equal(back.B, beam_model.B)
    assert np.array_equal(back.C, beam_model.C)
    assert back.state_names == named.state_names and back.name == "beam"
    sc = beam_model.to_scipy()
    assert sc.dt == 0.02 and np.array_equal(obdsmc.Model(sc).A, beam_model.A)


def test_to_statespace_without_python_control(beam_model, monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)
    with pytest.raises(ImportError, match="needs python-control"):
        beam_model.to_statespace()


def test_controller_and_simulate_take_a_system(beam_model, beam_ss):
    m = obdsmc.Model(beam_ss)
    G = obdsmc.lqsmc(beam_ss, np.eye(4))
    H = obdsmc.observer_gain(beam_ss, BEAM_OBSERVER_POLES)
    ctl = obdsmc.Controller(beam_ss, G, H, 0.25, 1.0)
    assert isinstance(ctl.model, obdsmc.Model) and ctl.model.state_names == m.state_names
    ref = obdsmc.Controller(m, G, H, 0.25, 1.0)
    xd = obdsmc.xd_lqr(beam_ss, 100)
    a = obdsmc.simulate(ctl, xd, plant=beam_ss, observer_delay=1)
    b = obdsmc.simulate(ref, xd, plant=m, observer_delay=1)
    assert np.array_equal(a.y, b.y) and np.array_equal(a.u, b.u)
    res = obdsmc.sweep(ctl, xd, grid={"plant": [beam_ss, m], "K": [0.2, 0.3]}, metrics=["ise"])
    assert np.array_equal(res["ise"][0], res["ise"][1])
    r = obdsmc.robust_lqsmc(beam_ss, H, observer_delay=1, samples=50, rounds=1, seed=1)
    assert isinstance(r.controller.model, obdsmc.Model)


@pytest.mark.parametrize("name, args", [
    ("ctrb", ()), ("canonical_form", ()), ("acker", ([0.1, 0.2, 0.3, 0.4],)), ("dare", (np.eye(4), 1.0)),
    ("dlqr", (np.eye(4), 1.0)), ("place_g", ([0.5, 0.6, 0.7],)), ("lqsmc", (np.eye(4),)),
    ("sliding_matrix", ([1.0, 2, 3, 4],)), ("equivalent_matrix", ([1.0, 2, 3, 4], 0.5)),
    ("design_report", ([1.0, 2, 3, 4], 0.5)), ("lqsmc_batch", ([np.eye(4), np.diag([5.0, 1, 1, 1])],)),
    ("place_g_batch", ([[0.5, 0.6, 0.7]],)),
])
def test_design_functions_take_a_system_for_A_B(beam_model, beam_ss, name, args):
    f = getattr(obdsmc, name)
    sysm = obdsmc.Model(beam_ss)
    expected = f(sysm.A, sysm.B, *args)
    for s in (beam_ss, sysm, sysm.to_scipy()):
        got = f(s, *args)
        if isinstance(expected, tuple):
            for g, e in zip(got, expected):
                assert np.array_equal(g, e)
        elif isinstance(expected, np.ndarray):
            assert np.array_equal(got, expected)
        else:
            assert repr(got) == repr(expected)


@pytest.mark.parametrize("name, args", [("observer_gain", (BEAM_OBSERVER_POLES,)), ("kalman_gain", (np.eye(4), 0.1)),
                                        ("obsv", ())])
def test_observer_functions_take_a_system_for_A_C(beam_ss, name, args):
    f = getattr(obdsmc, name)
    m = obdsmc.Model(beam_ss)
    assert np.array_equal(f(beam_ss, *args), f(m.A, m.C, *args))


def test_obsv_is_the_dual_of_ctrb():
    rng = np.random.default_rng(3)
    A, C = rng.normal(size=(4, 4)), rng.normal(size=(2, 4))
    O = obdsmc.obsv(A, C)
    assert O.shape == (8, 4)
    np.testing.assert_allclose(O, control.obsv(A, C), rtol=1e-13, atol=1e-13)
    assert np.array_equal(O, obdsmc.ctrb(A.T, C.T).T)
    with pytest.raises(obdsmc.ShapeError, match="^C: must have 4 columns"):
        obdsmc.obsv(A, np.ones(3))


def test_a_continuous_system_is_refused_by_discrete_designs(beam_model):
    sysc = control.ss(beam_model.Ac, beam_model.Bc.reshape(-1, 1), beam_model.C.reshape(1, -1), 0)
    for call in (lambda: obdsmc.lqsmc(sysc, np.eye(4)), lambda: obdsmc.place_g(sysc, [0.5, 0.6, 0.7]),
                 lambda: obdsmc.Model(sysc), lambda: obdsmc.Controller(sysc, np.ones(4), np.ones(4), 0.25, 1.0),
                 lambda: obdsmc.lqsmc(signal.lti(beam_model.Ac, beam_model.Bc.reshape(-1, 1),
                                                 beam_model.C.reshape(1, -1), 0), np.eye(4))):
        with pytest.raises(obdsmc.ParameterError, match=r"continuous-time system \(dt = 0\).*obdsmc\.c2d"):
            call()
    assert obdsmc.ctrb(sysc).shape == (4, 4)  # controllability does not depend on the time base


def test_a_model_without_a_sampling_period_points_to_c2d(beam_model):
    with pytest.raises(obdsmc.ParameterError, match=r"^Ts: missing.*obdsmc\.c2d"):
        obdsmc.Model(beam_model.Ac, beam_model.Bc, beam_model.C)
    with pytest.raises(obdsmc.ParameterError, match=r"^Ts: the sampling period must be positive.*c2d"):
        obdsmc.Model(beam_model.Ac, beam_model.Bc, beam_model.C, 0)


def test_feedthrough_is_refused_and_mimo_is_kept():
    with pytest.raises(obdsmc.ParameterError, match=r"feedthrough D = \[\[0\.5\]\].*strictly proper"):
        obdsmc.Model(control.ss([[0.5]], [[1.0]], [[1.0]], [[0.5]], 0.1))
    # several inputs and outputs: B (n, m) and C (p, n), as the system has them
    mimo = obdsmc.Model(control.ss(np.eye(2) * 0.5, np.eye(2), [[1.0, 0]], 0, 0.1))
    assert (mimo.m, mimo.p) == (2, 1) and mimo.B.shape == (2, 2) and mimo.C.shape == (2,)
    back = mimo.to_statespace()
    assert back.ninputs == 2 and back.noutputs == 1
    with pytest.raises(obdsmc.ParameterError, match="feedthrough"):
        obdsmc.Model(control.ss(np.eye(2) * 0.5, np.eye(2), [[1.0, 0]], [[0.0, 0.1]], 0.1))
    with pytest.raises(obdsmc.ParameterError, match="feedthrough"):
        obdsmc.lqsmc(control.ss([[0.5]], [[1.0]], [[1.0]], [[0.5]], 0.1), [[1.0]])


def test_sampling_period_of_a_system_without_one():
    sysd = control.ss([[0.5]], [[1.0]], [[1.0]], 0, True)
    with pytest.raises(obdsmc.ParameterError, match=r"without a sampling period \(dt=True\); give Ts="):
        obdsmc.Model(sysd)
    assert obdsmc.Model(sysd, Ts=0.1).Ts == 0.1
    with pytest.raises(obdsmc.ParameterError, match="differs from the system's sampling period"):
        obdsmc.Model(control.ss([[0.5]], [[1.0]], [[1.0]], 0, 0.2), Ts=0.1)


def test_names_and_units_are_checked():
    with pytest.raises(obdsmc.ShapeError, match="^state_names: must be 2 strings"):
        obdsmc.Model(np.eye(2), [0, 1.0], [1.0, 0], 0.1, state_names=["a"])
    with pytest.raises(obdsmc.ParameterError, match="^input_unit: must be a string"):
        obdsmc.Model(np.eye(2), [0, 1.0], [1.0, 0], 0.1, input_unit=3)


# ---------------------------------------------------------------------------------------------------------------
# c2d


@pytest.mark.parametrize("method", ["zoh", "foh", "tustin", "bilinear", "impulse"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_c2d_agrees_with_cont2discrete(method, seed):
    rng = np.random.default_rng(seed)
    n, m, p = 1 + seed, 1 + seed % 2, 1 + (seed + 1) % 2
    Ac, Bc, Cc = rng.normal(size=(n, n)), rng.normal(size=(n, m)), rng.normal(size=(p, n))
    Dc = np.zeros((p, m)) if method == "impulse" else rng.normal(size=(p, m))
    ref = signal.cont2discrete((Ac, Bc, Cc, Dc), 0.05, method=method)
    got = obdsmc.c2d((Ac, Bc, Cc, Dc), 0.05, method=method)
    for g, r in zip(got, ref[:4]):
        np.testing.assert_allclose(g, r, rtol=1e-13, atol=1e-14)
    A, B = obdsmc.c2d(Ac, Bc, 0.05, method=method)
    np.testing.assert_allclose(A, ref[0], rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(B, ref[1], rtol=1e-13, atol=1e-14)
    A1, B1 = obdsmc.c2d(Ac, Bc[:, 0], 0.05, method=method)
    assert B1.shape == (n,)
    np.testing.assert_allclose(B1, signal.cont2discrete((Ac, Bc[:, :1], Cc, Dc[:, :1]), 0.05, method=method)[1][:, 0],
                               rtol=1e-13, atol=1e-14)
    assert all(np.array_equal(x, y) for x, y in zip(obdsmc.c2d((Ac, Bc), 0.05, method=method), (A, B)))


def test_c2d_keeps_the_old_call(beam_model):
    A, B = obdsmc.c2d(beam_model.Ac, beam_model.Bc, 0.02)
    assert np.array_equal(A, beam_model.A) and np.array_equal(B, beam_model.B)


def test_c2d_of_a_continuous_system_is_a_model(beam_model):
    sysc = control.ss(beam_model.Ac, beam_model.Bc.reshape(-1, 1), beam_model.C.reshape(1, -1), 0, name="beam",
                      states=["p", "v", "m1", "m2"])
    m = obdsmc.c2d(sysc, 0.02)
    assert isinstance(m, obdsmc.Model) and m.Ts == 0.02 and m.name == "beam" and m.state_names == ("p", "v", "m1", "m2")
    assert np.array_equal(m.A, beam_model.A) and np.array_equal(m.B, beam_model.B)
    assert np.array_equal(m.Ac, beam_model.Ac)
    lti = signal.lti(beam_model.Ac, beam_model.Bc.reshape(-1, 1), beam_model.C.reshape(1, -1), 0)
    assert np.array_equal(obdsmc.c2d(lti, 0.02).A, beam_model.A)
    with pytest.raises(obdsmc.ParameterError, match="'tustin' gives this system a feedthrough"):
        obdsmc.c2d(sysc, 0.02, method="tustin")
    with pytest.raises(obdsmc.ParameterError, match="already discrete"):
        obdsmc.c2d(control.c2d(sysc, 0.02), 0.02)
    with pytest.raises(obdsmc.ParameterError, match="already discrete"):
        obdsmc.c2d(m, 0.02)


def test_c2d_bad_arguments(beam_model):
    with pytest.raises(obdsmc.ParameterError, match="^method: must be one of"):
        obdsmc.c2d(beam_model.Ac, beam_model.Bc, 0.02, method="euler")
    with pytest.raises(obdsmc.ParameterError, match="^Ts: the sampling period must be positive"):
        obdsmc.c2d(beam_model.Ac, beam_model.Bc, -0.02, method="foh")
    with pytest.raises(obdsmc.ParameterError, match="^Ts: missing"):
        obdsmc.c2d(beam_model.Ac, beam_model.Bc)
    with pytest.raises(obdsmc.ParameterError, match="^Dc: the impulse-invariant"):
        obdsmc.c2d((beam_model.Ac, beam_model.Bc, beam_model.C, 1.0), 0.02, method="impulse")


def test_a_python_control_users_script_runs_without_raw_arrays():
    """A python-control user's whole round trip: their StateSpace, c2d, a sinusoidal reference, results to pandas
    (the README's example)."""
    pytest.importorskip("pandas")
    servo = control.ss([[0, 1], [0, -2]], [[0], [5]], [[1, 0]], 0, states=["angle", "speed"], name="servo")
    for sysd in (control.c2d(servo, 0.01), obdsmc.c2d(servo, 0.01)):
        ctl = obdsmc.Controller(sysd, obdsmc.lqsmc(sysd, np.eye(2)), obdsmc.observer_gain(sysd, [0.6, 0.7]), 0.25,
                                1.0)
        r = np.sin(2 * np.pi * 0.5 * np.arange(1001) * 0.01)
        df = obdsmc.simulate(ctl, obdsmc.xd_from_reference(sysd, r)).to_pandas()
        assert "x[angle]" in df and df["e"].abs().max() < 1e-12
        # The preview generator's error with the default (1 s settling) weight, away from the ends: 0.10.
        assert np.max(np.abs(df["y_desired"] - r[:-1])[100:-100]) < 0.11
