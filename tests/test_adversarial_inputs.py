"""Every promise held under attack, for the classes of failure outside the design numerics:

1. masked arrays: refused naming the argument (or taken when nothing is masked), never read as data;
2. one domain check of ``K`` and ``phi`` for every entry point, in the core's words;
3. arrays of the wrong shape refused naming the argument and the shapes, never reinterpreted;
4. work and memory bounded before they start, naming the argument that is over the limit;
6. clear messages naming every keyword of ``Model``, ``Controller``, ``models.*``, ``sliding_gains``, ``xd_lqr``.

(The command line is in ``test_adversarial_cli.py``.)
"""

import _thread
import threading
import tracemalloc

import numpy as np
import pytest

import obdsmc
from obdsmc import _core, _scenario, models
from obdsmc import _validate as v

A3 = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]])
B3 = np.array([1.0, 2, 3])
C3 = np.array([1.0, 0, 0])
G3 = obdsmc.place_g(A3, B3, [0.1, 0.8])


@pytest.fixture(scope="module")
def red():
    m = models.reduced_beam()
    H = obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j])
    ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100])), H, 0.25, 1.0)
    return m, H, ctl, obdsmc.xd_lqr(m, 40)


def raises_naming(exc, name, fn, *a, **kw):
    with pytest.raises(exc) as info:
        fn(*a, **kw)
    assert isinstance(info.value, obdsmc.ObdsmcError), repr(info.value)
    assert name in str(info.value), str(info.value)
    return str(info.value)


# ----------------------------------------------------------------------------------------------------------------
# 1. Masked arrays
# ----------------------------------------------------------------------------------------------------------------


def design_calls():
    """``(label, function, keyword arguments)`` of every public design function that takes arrays."""
    P = obdsmc.dare(A3 / 10, B3.reshape(3, 1), np.eye(3), 1.0)
    assert P.shape == (3, 3)
    return [
        ("ctrb", obdsmc.ctrb, dict(A=A3, B=B3)),
        ("canonical_form", obdsmc.canonical_form, dict(A=A3, B=B3)),
        ("acker", obdsmc.acker, dict(A=A3, B=B3, poles=[0.1, 0.2, 0.3])),
        ("dare", obdsmc.dare, dict(A=A3 / 10, B=B3.reshape(3, 1), Q=np.eye(3), R=np.array([[1.0]]))),
        ("dlqr", obdsmc.dlqr, dict(A=A3 / 10, B=B3.reshape(3, 1), Q=np.eye(3), R=np.array([[1.0]]))),
        ("place_g", obdsmc.place_g, dict(A=A3, B=B3, poles=[0.1, 0.8])),
        ("lqsmc", obdsmc.lqsmc, dict(A=A3, B=B3, Q=np.diag([1.0, 10, 100]))),
        ("sliding_matrix", obdsmc.sliding_matrix, dict(A=A3, B=B3, G=G3)),
        ("equivalent_matrix", obdsmc.equivalent_matrix, dict(A=A3, B=B3, G=G3, gamma=0.5)),
        ("design_report", obdsmc.design_report, dict(A=A3, B=B3, G=G3, gamma=0.5)),
        ("observer_gain", obdsmc.observer_gain, dict(A=A3, C=C3, poles=[0.1, 0.2, 0.3])),
        ("kalman_gain", obdsmc.kalman_gain, dict(A=A3 / 20, C=C3, Qn=np.eye(3), Rn=np.array([[1.0]]))),
        ("c2d", obdsmc.c2d, dict(Ac=-np.eye(3), Bc=B3, Ts=0.1)),
        ("lqsmc_batch", obdsmc.lqsmc_batch, dict(A=A3, B=B3, Qs=np.array([np.diag([1.0, 10, 100]), np.eye(3)]))),
        ("place_g_batch", obdsmc.place_g_batch, dict(A=A3, B=B3, poles=np.array([[0.1, 0.8], [0.2, 0.3]]))),
    ]


def masked_first(x, keep=False):
    arr = np.asarray(x)
    mask = np.zeros(arr.shape, dtype=bool)
    if not keep:
        mask.flat[0] = True
    return np.ma.array(arr, mask=mask)


DESIGN_CASES = [pytest.param(label, fn, kw, arg, id=f"{label}-{arg}") for label, fn, kw in design_calls()
                for arg in kw if not np.isscalar(kw[arg]) or arg in ("gamma", "Ts")]
REFUSE_CASES = DESIGN_CASES


@pytest.mark.parametrize("label, fn, kw, arg", REFUSE_CASES)
def test_masked_entries_are_refused_naming_the_argument(label, fn, kw, arg):
    args = list(kw.values())
    i = list(kw).index(arg)
    args[i] = masked_first(args[i])
    msg = raises_naming(obdsmc.NonFiniteError, arg, fn, *args)
    assert "masked" in msg


@pytest.mark.parametrize("label, fn, kw, arg", DESIGN_CASES)
def test_masked_arrays_with_nothing_masked_are_their_data(label, fn, kw, arg):
    args = list(kw.values())
    plain = fn(*args)
    args[list(kw).index(arg)] = masked_first(args[list(kw).index(arg)], keep=True)
    got = fn(*args)
    parts = (lambda r: list(r) if isinstance(r, tuple) else [r])
    for a, b in zip(parts(plain), parts(got)):
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)


def test_masked_values_inside_lists_are_refused():
    raises_naming(obdsmc.NonFiniteError, "poles", obdsmc.place_g, A3, B3, [0.1, np.ma.masked])
    raises_naming(obdsmc.NonFiniteError, "A", obdsmc.ctrb, [list(A3[0]), masked_first(A3[1])], B3)
    raises_naming(obdsmc.NonFiniteError, "gamma", obdsmc.equivalent_matrix, A3, B3, G3, np.ma.masked)


def loop_calls(m, H, ctl, xd):
    mk = masked_first
    return [
        ("Model A", lambda: obdsmc.Model(mk(m.A), m.B, m.C, m.Ts), "A"),
        ("Model B", lambda: obdsmc.Model(m.A, mk(m.B), m.C, m.Ts), "B"),
        ("Model C", lambda: obdsmc.Model(m.A, m.B, mk(m.C), m.Ts), "C"),
        ("Model Ts", lambda: obdsmc.Model(m.A, m.B, m.C, np.ma.masked), "Ts"),
        ("Model Ac", lambda: obdsmc.Model(m.A, m.B, m.C, m.Ts, Ac=mk(m.A)), "Ac"),
        ("Model Bc", lambda: obdsmc.Model(m.A, m.B, m.C, m.Ts, Bc=mk(m.B)), "Bc"),
        ("Controller G", lambda: obdsmc.Controller(m, mk(ctl.G), H, 0.25, 1.0), "G"),
        ("Controller H", lambda: obdsmc.Controller(m, ctl.G, mk(H), 0.25, 1.0), "H"),
        ("Controller K", lambda: obdsmc.Controller(m, ctl.G, H, np.ma.masked, 1.0), "K"),
        ("Controller phi", lambda: obdsmc.Controller(m, ctl.G, H, 0.25, mk([1.0])), "phi"),
        ("simulate xd", lambda: obdsmc.simulate(ctl, mk(xd)), "xd"),
        ("simulate x0", lambda: obdsmc.simulate(ctl, xd, x0=mk([1.0, 2.0])), "x0"),
        ("simulate xh0", lambda: obdsmc.simulate(ctl, xd, xh0=mk([1.0, 2.0])), "xh0"),
        ("simulate disturbance", lambda: obdsmc.simulate(ctl, xd, disturbance=mk(np.ones(40))), "disturbance"),
        ("simulate noise", lambda: obdsmc.simulate(ctl, xd, noise=mk(np.ones(40))), "noise"),
        ("simulate noise level", lambda: obdsmc.simulate(ctl, xd, noise=np.ma.masked), "noise"),
        ("simulate u_max", lambda: obdsmc.simulate(ctl, xd, u_max=np.ma.masked), "u_max"),
        ("sweep xd", lambda: obdsmc.sweep(ctl, mk(xd), grid={"K": [0.1]}), "xd"),
        ("sweep grid G", lambda: obdsmc.sweep(ctl, xd, grid={"G": mk([ctl.G])}), "grid['G']"),
        ("sweep grid Q", lambda: obdsmc.sweep(ctl, xd, grid={"Q": mk([[5.0, 100]])}), "grid['Q']"),
        ("sweep grid poles", lambda: obdsmc.sweep(ctl, xd, grid={"poles": mk([[0.5]])}), "grid['poles']"),
        ("sweep grid K", lambda: obdsmc.sweep(ctl, xd, grid={"K": mk([0.1, 0.2])}), "grid['K']"),
        ("sweep grid phi", lambda: obdsmc.sweep(ctl, xd, grid={"phi": mk([1.0, 2.0])}), "grid['phi']"),
        ("sweep grid delay", lambda: obdsmc.sweep(ctl, xd, grid={"observer_delay": mk([0, 1])}),
         "grid['observer_delay']"),
        ("sweep grid seed", lambda: obdsmc.sweep(ctl, xd, grid={"seed": mk([0, 1])}), "grid['seed']"),
        ("sweep grid input_gain", lambda: obdsmc.sweep(ctl, xd, grid={"input_gain": mk([1.0])}),
         "grid['input_gain']"),
        ("sweep grid noise", lambda: obdsmc.sweep(ctl, xd, grid={"noise": mk([0.1])}), "grid['noise']"),
        ("sweep x0", lambda: obdsmc.sweep(ctl, xd, grid={"K": [0.1]}, x0=mk([1.0, 0])), "x0"),
        ("robust H", lambda: obdsmc.robust_lqsmc(m, mk(H), samples=5, rounds=1), "H"),
        ("robust xd", lambda: obdsmc.robust_lqsmc(m, H, xd=mk(xd), samples=5, rounds=1), "xd"),
        ("robust phi", lambda: obdsmc.robust_lqsmc(m, H, phi=np.ma.masked, samples=5, rounds=1), "phi"),
        ("sliding_gains", lambda: obdsmc.sliding_gains(np.ma.masked, 0.02, 1.0), "disturbance_bound"),
        ("xd_lqr r", lambda: obdsmc.xd_lqr(m, 10, r=np.ma.masked), "r"),
    ]


def test_masked_inputs_of_the_loop_are_refused_naming_the_argument(red):
    for label, call, name in loop_calls(*red):
        with pytest.raises(obdsmc.ObdsmcError) as info:
            call()
        assert name in str(info.value) and "masked" in str(info.value), (label, str(info.value))


# ----------------------------------------------------------------------------------------------------------------
# 2. One check of K and phi, in the core's words
# ----------------------------------------------------------------------------------------------------------------

BAD_K = [-1.0, -1e-300, -0.5, np.nan, np.inf, -np.inf]
BAD_PHI = [0.0, -0.0, -1.0, np.nan, np.inf, -np.inf, 1e-310, 5e-324, 2.2e-309]


def core_message(ctl, **values):
    """What the core's own check says for these values of the scenario."""
    sc = _scenario.from_controller(ctl, require_xd=False)
    sc.update(values)
    with pytest.raises(obdsmc.ParameterError) as info:
        _core.loop_matrix(sc)
    return str(info.value)


@pytest.mark.parametrize("K", BAD_K)
def test_every_entry_point_refuses_a_bad_K_with_the_core_words(red, K):
    m, H, ctl, xd = red
    want = core_message(ctl, K=float(K))
    assert want.startswith("K: ")
    assert raises_naming(obdsmc.ParameterError, "K", obdsmc.Controller, m, ctl.G, H, K, 1.0) == want
    assert raises_naming(obdsmc.ParameterError, "K", v.sliding_gain, K) == want
    got = raises_naming(obdsmc.ParameterError, "grid['K'][1]", obdsmc.sweep, ctl, xd, grid={"K": [0.1, K]})
    assert got == "grid['K'][1]" + want[1:]


@pytest.mark.parametrize("phi", BAD_PHI)
def test_every_entry_point_refuses_a_bad_phi_with_the_core_words(red, phi):
    m, H, ctl, xd = red
    want = core_message(ctl, phi=float(phi))
    assert want.startswith("phi: ")
    assert raises_naming(obdsmc.ParameterError, "phi", obdsmc.Controller, m, ctl.G, H, 0.25, phi) == want
    assert raises_naming(obdsmc.ParameterError, "phi", v.boundary_layer, phi) == want
    got = raises_naming(obdsmc.ParameterError, "grid['phi'][0]", obdsmc.sweep, ctl, xd, grid={"phi": [phi]})
    assert got == "grid['phi'][0]" + want[3:]
    assert raises_naming(obdsmc.ParameterError, "phi", obdsmc.robust_lqsmc, m, H, phi=phi, samples=5,
                         rounds=1) == want
    # The core's robust search, reached directly, says the same.
    sc = _scenario.build(m, H=H, G=np.ones(2), K=0.0, phi=1.0, require_xd=False)
    sc["phi"] = float(phi)
    with pytest.raises(obdsmc.ParameterError) as info:
        _core.robust_search(sc, "lqsmc", [(0.0, 1.0)] * 3, 5, 1, 0)
    assert str(info.value) == want


def test_design_report_refuses_a_negative_K():
    with pytest.raises(obdsmc.ParameterError, match="^K: the sliding gain must be non-negative"):
        obdsmc.design_report(A3, B3, G3, K=-1.0, phi=1.0)


def test_gamma_must_be_finite(red):
    m, H, ctl, _ = red
    raises_naming(obdsmc.ParameterError, "K", obdsmc.Controller, m, ctl.G, H, 1e308, 1e-300)
    raises_naming(obdsmc.ParameterError, "epsilon", obdsmc.sliding_gains, 1e308, 1.0, 1e308)
    raises_naming(obdsmc.ParameterError, "epsilon", obdsmc.sliding_gains, 0.0, 1e-200, 1e-200)
    K, phi = obdsmc.sliding_gains(0.2, 0.02, 2.5)
    assert obdsmc.Controller(m, ctl.G, H, K, phi).gamma == pytest.approx(1 - 0.3 / 0.25)


def test_overflowing_surface_is_bad_scaling_not_zero(red):
    m, H, ctl, _ = red
    msg = raises_naming(obdsmc.NumericalError, "G", obdsmc.Controller, m, ctl.G * 1e300, H, 0.25, 1.0)
    assert "overflow" in msg and "zero" not in msg


# ----------------------------------------------------------------------------------------------------------------
# 3. Shapes refused, never reinterpreted
# ----------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(40, 4), (80, 1), (20, 3), (41, 2, 1), (2,), (1, 2)])
def test_xd_of_another_shape_is_refused_everywhere(red, shape):
    m, H, ctl, _ = red
    xd = np.ones(shape)
    for call in (lambda: obdsmc.simulate(ctl, xd), lambda: obdsmc.sweep(ctl, xd, grid={"K": [0.1]}),
                 lambda: obdsmc.robust_lqsmc(m, H, xd=xd, samples=5, rounds=1)):
        msg = raises_naming(obdsmc.ShapeError, "xd", call)
        assert str(shape[0]) in msg or "2-D" in msg, msg


@pytest.mark.parametrize("shape", [(40, 4), (80, 1), (20, 3)])
def test_the_core_refuses_an_xd_of_another_width_for_the_robust_search(red, shape):
    m, H, _, _ = red
    sc = _scenario.build(m, H=H, G=np.ones(2), K=0.0, phi=1.0, require_xd=False)
    sc["xd"] = np.ones(shape)
    with pytest.raises(obdsmc.ShapeError, match=rf"^xd: .*\(2\), got shape \({shape[0]}, {shape[1]}\)"):
        _core.robust_search(sc, "lqsmc", [(0.0, 1.0)] * 3, 5, 1, 0)


def test_vectors_of_other_lengths_are_refused(red):
    m, H, ctl, xd = red
    for kw, name in [(dict(x0=np.ones(4)), "x0"), (dict(xh0=np.ones((2, 2))), "xh0"),
                     (dict(disturbance=np.ones(80)), "disturbance"), (dict(noise=np.ones((40, 1))), "noise")]:
        raises_naming(obdsmc.ShapeError, name, obdsmc.simulate, ctl, xd, **kw)
    raises_naming(obdsmc.ShapeError, "G", obdsmc.Controller, m, np.ones(4), H, 0.25, 1.0)
    raises_naming(obdsmc.ShapeError, "H", obdsmc.Controller, m, ctl.G, np.ones((2, 2)), 0.25, 1.0)
    raises_naming(obdsmc.ShapeError, "grid['G']", obdsmc.sweep, ctl, xd, grid={"G": np.ones((3, 4))})
    raises_naming(obdsmc.ShapeError, "grid['G']", obdsmc.sweep, ctl, xd, grid={"G": np.ones(4)})
    raises_naming(obdsmc.ShapeError, "Ac", obdsmc.Model, m.A, m.B, m.C, m.Ts, Ac=np.eye(3))
    raises_naming(obdsmc.ShapeError, "Bc", obdsmc.Model, m.A, m.B, m.C, m.Ts, Bc=np.ones(4))


# ----------------------------------------------------------------------------------------------------------------
# 4. Bounded work and memory
# ----------------------------------------------------------------------------------------------------------------


def quick(fn, *a, **kw):
    """The refusal of ``fn(*a, **kw)``, which must come before the work: the peak of the memory allocated meanwhile
    (NumPy arrays included; tracemalloc) stays far below what the refused work would need."""
    tracemalloc.start()
    try:
        fn(*a, **kw)
    except obdsmc.ObdsmcError as exc:
        peak = tracemalloc.get_traced_memory()[1]
        assert peak < 64 * 2**20, f"refused, but only after allocating {peak / 2**20:.0f} MiB"
        return str(exc)
    finally:
        tracemalloc.stop()
    pytest.fail("accepted")


def test_huge_sweeps_and_references_are_refused_with_their_size(red):
    m, H, ctl, xd = red
    msg = quick(obdsmc.sweep, ctl, xd, grid={"K": np.linspace(0, 1, 10**6), "phi": np.linspace(1, 2, 10**6)})
    assert msg.startswith("grid: 1,000,000,000,000 points") and "GiB" in msg
    msg = quick(obdsmc.xd_lqr, m, 10**12)
    assert msg.startswith("steps:") and "GiB" in msg
    huge = np.broadcast_to(xd[:1], (10**10, 2))
    msg = quick(obdsmc.simulate, ctl, huge)
    assert msg.startswith("xd:") and "GiB" in msg


def test_limits_name_the_argument_over_them(red):
    m, H, ctl, _ = red
    xd = obdsmc.xd_lqr(m, 25_000)  # steps beyond the settling search's horizon: fine
    assert xd.shape == (25_001, 2)
    np.testing.assert_array_equal(obdsmc.xd_lqr(m, 300), xd[:301])  # the same weight: the same trajectory
    assert quick(obdsmc.xd_lqr, m, 100, settling_time=1000.0).startswith("settling_time:")
    assert quick(obdsmc.stability, ctl, observer_delay=1000).startswith("observer_delay:")
    assert quick(obdsmc.stability, ctl, input_delay=1000).startswith("input_delay:")
    assert quick(obdsmc.stability, ctl, observer_delay=2, input_delay=500).startswith("input_delay:")
    assert quick(obdsmc.delay_margin, ctl, max_delay=2000, rho=True).startswith("max_delay:")
    assert quick(obdsmc.delay_margin, ctl, max_delay=300, kind="input", other_delay=10, rho=True).startswith("max_delay:")
    assert quick(obdsmc.delay_margin, ctl, max_delay=0, other_delay=300, rho=True).startswith("other_delay:")
    assert quick(obdsmc.robust_lqsmc, m, ctl.H, observer_delay=300, samples=5, rounds=1).startswith(
        "observer_delay:")
    # Just within the limit: order 2 + 2 + 2 * 148 = 300.
    assert obdsmc.stability(ctl, observer_delay=148).eigenvalues.shape == (300,)


def test_delay_margin_is_interruptible(red, monkeypatch):
    """Ctrl-C stops a delay-margin scan between two of its pieces, long before its end (counted in pieces of the
    scan, not timed): the interrupt is sent once the first piece has returned, so it arrives while the scan is
    under way, and at most the piece in flight then finishes."""
    m, H, ctl, _ = red
    scenario = _scenario.from_controller(ctl, require_xd=False)
    total = len(obdsmc.analysis._scan_pieces(scenario, "observer", 148, 0))
    assert total > 4
    pieces, senders = [], []
    real = _core.delay_rhos

    def counted(scenario, kind, max_delay, start=None, stop=None):
        out = real(scenario, kind, max_delay, start, stop)
        if start is not None and stop is not None and stop > start:
            pieces.append((start, stop))
            if len(pieces) == 1:
                senders.append(threading.Thread(target=_thread.interrupt_main))
                senders[0].start()
        return out

    monkeypatch.setattr(_core, "delay_rhos", counted)
    with pytest.raises(KeyboardInterrupt):
        obdsmc.delay_margin(ctl, max_delay=148)
    senders[0].join()
    assert len(pieces) <= 2 < total, (pieces, total)


# ----------------------------------------------------------------------------------------------------------------
# 6. Every keyword named
# ----------------------------------------------------------------------------------------------------------------

BAD = ["abc", None, float("nan"), float("inf"), [1.0, 2.0, 3.0], {"a": 1}, True, -1.0]


def keyword_calls(m, H, ctl):
    A, B, C, Ts, G = m.A, m.B, m.C, m.Ts, ctl.G
    return {
        "Model": (lambda **kw: obdsmc.Model(**{**dict(A=A, B=B, C=C, Ts=Ts), **kw}),
                  ["A", "B", "C", "Ts", "Ac", "Bc", "name"]),
        "Controller": (lambda **kw: obdsmc.Controller(**{**dict(model=m, G=G, H=H, K=0.25, phi=1.0), **kw}),
                       ["model", "G", "H", "K", "phi"]),
        "flexible_beam": (models.flexible_beam, ["Ts", "damping", "printed", "f_rp", "f_rz", "zeta", "a"]),
        "flexible_beam_continuous": (models.flexible_beam_continuous, ["f_rp", "f_rz", "zeta", "a", "damping"]),
        "reduced_beam": (models.reduced_beam, ["Ts"]),
        "sliding_gains": (lambda **kw: obdsmc.sliding_gains(**{**dict(disturbance_bound=0.2, Ts=0.02,
                                                                      epsilon=2.5), **kw}),
                          ["disturbance_bound", "Ts", "epsilon"]),
        "xd_lqr": (lambda **kw: obdsmc.xd_lqr(**{**dict(model=m, steps=20), **kw}),
                   ["model", "steps", "settling_time", "rho", "r"]),
    }


#: The bad-looking values that are valid for their keyword (a negative gain, a name, a step of -1, ...).
ACCEPTED = {("Model", "name", "'abc'"), ("Model", "Ac", "None"), ("Model", "Bc", "None"),
            ("flexible_beam", "printed", "True"), ("flexible_beam", "a", "-1.0"),
            ("flexible_beam_continuous", "a", "-1.0"), ("xd_lqr", "rho", "None"),
            ("xd_lqr", "r", "None"), ("xd_lqr", "r", "-1.0")}


def test_every_keyword_is_named_in_its_error(red):
    m, H, ctl, _ = red
    accepted = set()
    for fname, (fn, keywords) in keyword_calls(m, H, ctl).items():
        for key in keywords:
            for bad in BAD:
                try:
                    fn(**{key: bad})
                except obdsmc.ObdsmcError as exc:
                    assert str(exc).startswith(key + ":"), (fname, key, bad, str(exc))
                else:
                    accepted.add((fname, key, repr(bad)))
    assert accepted == ACCEPTED


def test_named_examples_of_the_issue():
    m = models.reduced_beam()
    raises_naming(obdsmc.ShapeError, "Ac", obdsmc.Model, m.A, m.B, m.C, m.Ts, Ac="abc")
    raises_naming(obdsmc.ParameterError, "zeta", models.flexible_beam, zeta=float("nan"))
    raises_naming(obdsmc.ParameterError, "zta", models.flexible_beam, zta=0.1)
