"""``reaching_metrics``: the reaching phase and the chattering of a run, input by input — against a NumPy
transcription of their definitions (bit for bit), scipy's Butterworth design and filter, properties on random
loops, and the refusals."""

import itertools
import os

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings, strategies as st

import obdsmc
from obdsmc import ParameterError

from numerics import coefficients, numpy_loop, numpy_reaching, random_loop, user_shapes

CHANNELS = list(itertools.product([1, 2, 3], [1, 2, 3]))


def _loop(m, p, seed, law="boundary_layer"):
    rng = np.random.default_rng(seed)
    A, B, C, _, H = random_loop(rng, 4, m, p)
    model = obdsmc.Model(A, *user_shapes(B, C), 0.05)
    G = obdsmc.place_g(model.A, model.B, np.linspace(0.2, 0.5, 4 - m))  # a stable sliding motion
    kw = {} if law == "boundary_layer" else {"law": "gao", "q": 4.0, "epsilon": 0.2}
    return obdsmc.Controller(model, G, H if p > 1 else H[:, 0], 0.2, 0.5, **kw), rng


@pytest.mark.parametrize("m, p", CHANNELS, ids=[f"m{m}p{p}" for m, p in CHANNELS])
@pytest.mark.parametrize("law", ["boundary_layer", "gao"])
def test_matches_the_numpy_transcription_bit_for_bit(m, p, law):
    ctl, rng = _loop(m, p, 10 * m + p, law)
    N = 300
    w = 0.05 * rng.standard_normal((N, m) if m > 1 else N)
    tr = obdsmc.simulate(ctl, np.zeros((N + 1, 4)), x0=rng.standard_normal(4), disturbance=w)
    assert not tr.diverged
    width = np.linspace(0.3, 0.6, m)
    got = obdsmc.reaching_metrics(tr, width=width, tail=0.3, cutoff=3.0)
    want = numpy_reaching(tr.s, tr.u, width, 0.3, 3.0, 0.05, N)
    for name in obdsmc.REACHING_METRICS:
        assert got[name].shape == (m,)
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)


def test_defaults_are_the_layer_the_second_half_and_half_the_nyquist_frequency():
    ctl, rng = _loop(2, 2, 5)
    tr = obdsmc.simulate(ctl, np.zeros((201, 4)), x0=rng.standard_normal(4))
    got = obdsmc.reaching_metrics(tr)
    want = numpy_reaching(tr.s, tr.u, np.full(2, 0.5), 0.5, 0.25 / 0.05, 0.05, 200)
    for name in obdsmc.REACHING_METRICS:
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)


@pytest.mark.parametrize("fc, Ts", [(0.1, 1.0), (5.0, 0.02), (240.0, 0.001), (0.499, 1.0)])
def test_the_filter_is_scipys_butterworth_high_pass(fc, Ts):
    """scipy designs the same filter by another route (zeros and poles through the bilinear transform); with its
    ``lfilter`` started in the steady state of ``u(0)`` the energy agrees to rounding."""
    b, a = scipy.signal.butter(2, fc, btype="highpass", fs=1.0 / Ts)
    b0, b1, b2, a1, a2 = coefficients(fc, Ts)
    np.testing.assert_allclose(b / a[0], [b0, b1, b2], rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(a / a[0], [1.0, a1, a2], rtol=1e-10, atol=1e-13)
    rng = np.random.default_rng(1)
    u = 1.0 + np.cumsum(rng.standard_normal(500)) * 0.1 + np.where(np.arange(500) % 2, 0.2, -0.2)
    h, _ = scipy.signal.lfilter(b, a, u, zi=scipy.signal.lfilter_zi(b, a) * u[0])
    want = Ts * np.sum(h**2)
    got = numpy_reaching(np.zeros(500), u, [1.0], 0.5, fc, Ts, 500)["hf_energy"][0]
    assert got == pytest.approx(want, rel=1e-8)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.integers(1, 3), scale=st.floats(0.1, 10.0),
       tail=st.floats(0.05, 1.0), width=st.floats(0.01, 2.0))
def test_properties_on_random_loops(seed, m, scale, tail, width):
    ctl, rng = _loop(m, 2, seed)
    N = 120
    tr = obdsmc.simulate(ctl, np.zeros((N + 1, 4)), x0=rng.standard_normal(4),
                         disturbance=0.1 * rng.standard_normal((N, m) if m > 1 else N))
    if tr.diverged:
        return
    r = obdsmc.reaching_metrics(tr, width=width, tail=tail)
    s = np.abs(np.asarray(tr.s).reshape(N, -1))
    k_t = min(int(np.floor((1 - tail) * N)), N - 1)
    for i in range(m):
        k = r["settled_step"][i]
        assert k == np.inf or (0 <= k <= N - 1 and k == int(k))
        if np.isfinite(k):
            assert np.all(s[int(k):, i] <= width) and (k == 0 or s[int(k) - 1, i] > width)
            if k <= k_t:
                assert r["tail_band"][i] <= width
        else:
            assert s[-1, i] > width
        assert r["tail_band"][i] == np.max(s[k_t:, i])
        assert r["hf_energy"][i] >= 0
    # The energy is quadratic in the control: a scaled run (the loop is linear inside a wide layer) scales it by
    # the square.
    wide = obdsmc.Controller(ctl.model, ctl.G, ctl.H, ctl.K, 1e9)
    x0 = rng.standard_normal(4)
    base = obdsmc.reaching_metrics(obdsmc.simulate(wide, np.zeros((N + 1, 4)), x0=x0))["hf_energy"]
    scaled = obdsmc.reaching_metrics(obdsmc.simulate(wide, np.zeros((N + 1, 4)), x0=scale * x0))["hf_energy"]
    np.testing.assert_allclose(scaled, scale**2 * base, rtol=1e-9, atol=1e-300)


def test_a_constant_control_has_no_energy_and_a_diverged_run_is_infinite():
    m = obdsmc.Model(np.array([[1.0]]), np.array([1.0]), np.array([1.0]), 0.1)
    ctl = obdsmc.Controller(m, [1.0], [0.5], 0.0, 1.0)
    tr = obdsmc.simulate(ctl, np.ones((51, 1)))  # s = 1 throughout: u holds the equivalent control
    r = obdsmc.reaching_metrics(tr, width=2.0)
    assert r["hf_energy"][0] == 0.0 and r["settled_step"][0] == 0.0
    unstable = obdsmc.Model(np.array([[3.0]]), np.array([1.0]), np.array([1.0]), 0.1)
    bad = obdsmc.Controller(unstable, [1.0], [0.0], 0.0, 1.0)
    tr = obdsmc.simulate(bad, np.zeros((200, 1)), x0=[1.0], xh0=[0.0], divergence_bound=1e3)
    assert tr.diverged
    r = obdsmc.reaching_metrics(tr)
    assert all(np.all(np.isinf(v)) for v in r.values())


@pytest.mark.parametrize("kw, problem", [
    ({"width": [1.0, 2.0, 3.0]}, "width: must be a number or one per input (m = 2)"),
    ({"width": -1.0}, "width: entry 0 must be finite and > 0"),
    ({"width": np.nan}, "width: entry 0 must be finite and > 0"),
    ({"width": "wide"}, "width: must be a number or one per input"),
    ({"tail": 0.0}, "tail: the fraction of the run the band covers must lie in (0, 1]"),
    ({"tail": 1.5}, "tail:"),
    ({"tail": "half"}, "tail: must be a number"),
    ({"cutoff": 10.0}, "cutoff: the high-pass corner must lie in (0, 1/(2 Ts)) = (0, 10) Hz, got 10"),
    ({"cutoff": -1.0}, "cutoff:"),
    ({"cutoff": True}, "cutoff: must be a number"),
])
def test_bad_arguments_name_themselves(kw, problem):
    ctl, rng = _loop(2, 1, 3)
    tr = obdsmc.simulate(ctl, np.zeros((21, 4)))
    with pytest.raises(ParameterError) as err:
        obdsmc.reaching_metrics(tr, **kw)
    assert str(err.value).startswith(problem), str(err.value)
    with pytest.raises(ParameterError, match="trajectory: must be an obdsmc.Trajectory"):
        obdsmc.reaching_metrics(tr.s)


# --- largest_disturbance ----------------------------------------------------------------------------------------

def _inside(ctl, xd, shape, a, width, tail, **kw):
    """The NumPy loop at amplitude ``a``: bounded and the tail band within the width on every input."""
    mdl = ctl.model
    G, H = np.atleast_2d(ctl.G), np.asarray(ctl.H).reshape(mdl.n, -1)
    K, phi = np.broadcast_to(ctl.K, (mdl.m,)), np.broadcast_to(ctl.phi, (mdl.m,))
    w = a * np.asarray(shape).reshape(len(xd) - 1, mdl.m)
    _, _, s, xs, _ = numpy_loop(mdl.A, mdl.B2, mdl.C2, G, H, K, phi, xd, mdl.A, mdl.B2, mdl.C2, w=w, **kw)
    if not np.all(np.isfinite(s)) or np.max(np.abs(xs)) > 1e6:
        return False
    N = len(s)
    k_t = min(int(np.floor((1 - tail) * N)), N - 1)
    return bool(np.all(np.max(np.abs(s[k_t:]), axis=0) <= width))


@pytest.mark.parametrize("m, p", [(1, 1), (2, 2), (3, 1), (1, 3)], ids=["m1p1", "m2p2", "m3p1", "m1p3"])
@pytest.mark.parametrize("d", [0, 1])
def test_largest_disturbance_brackets_the_numpy_loops_edge(m, p, d):
    """The amplitude found is inside and the one reported outside is outside, by an independent loop; and they
    lie within rtol of each other."""
    # the first seeded loop that is stable with the delay
    ctl, rng = next((c, r) for c, r in (_loop(m, p, 7 * m + p + 100 * i) for i in range(50))
                    if obdsmc.stability(c, observer_delay=d).stable)
    N = 200
    xd = np.zeros((N + 1, 4))
    shape = np.sin(0.2 * np.arange(N))[:, None] * rng.uniform(0.5, 1.5, m)
    shape = shape[:, 0] if m == 1 else shape
    x0 = 0.05 * rng.standard_normal(4)
    r = obdsmc.largest_disturbance(ctl, xd, shape=shape, width=0.3, tail=0.5, rtol=1e-7, observer_delay=d, x0=x0)
    assert r.search == "found", r
    assert r.band.shape == r.width.shape == (m,) and np.all(r.band <= 0.3)
    assert r.infeasible - r.amplitude <= 1e-7 * r.infeasible
    assert _inside(ctl, xd, shape, r.amplitude, 0.3, 0.5, d=d, x0=x0)
    assert not _inside(ctl, xd, shape, r.infeasible, 0.3, 0.5, d=d, x0=x0)


def test_largest_disturbance_of_a_linear_loop_is_proportional_to_the_width():
    """Inside the layer, from rest, the band is linear in the amplitude: halving the width halves the edge."""
    ctl, _ = _loop(2, 2, 11)
    xd = np.zeros((301, 4))
    a1 = obdsmc.largest_disturbance(ctl, xd, width=0.2, rtol=1e-10).amplitude
    a2 = obdsmc.largest_disturbance(ctl, xd, width=0.1, rtol=1e-10).amplitude
    assert a2 == pytest.approx(a1 / 2, rel=1e-8)


def test_largest_disturbance_runs_every_law():
    ctl, _ = _loop(1, 1, 2, law="gao")
    r = obdsmc.largest_disturbance(ctl, np.zeros((201, 4)), width=0.4)
    assert r.search == "found" and 0 < r.amplitude < r.infeasible
    assert "LargestDisturbance(amplitude=" in repr(r) and "found" in repr(r)
    assert f"infeasible={r.infeasible:.6g}" in repr(r)  # both ends of the edge


def test_largest_disturbance_unbounded_and_none_feasible():
    ctl, rng = _loop(1, 1, 4)
    r = obdsmc.largest_disturbance(ctl, np.zeros((101, 4)), width=1e12, max_amplitude=64.0)
    assert (r.search, r.amplitude, r.infeasible) == ("unbounded", 64.0, np.inf)
    r = obdsmc.largest_disturbance(ctl, np.zeros((101, 4)), width=1e-9, x0=10 * rng.standard_normal(4), tail=1.0)
    assert (r.search, r.amplitude) == ("none feasible", 0.0)


@pytest.mark.parametrize("kw, exc, problem", [
    ({"shape": np.ones(7)}, obdsmc.ShapeError, "shape: must have shape (20,)"),
    ({"shape": np.zeros(20)}, ParameterError, "shape: is zero"),
    ({"shape": np.full(20, np.nan)}, ParameterError, "shape: entry 0 is not finite"),
    ({"shape": "wind"}, ParameterError, "shape: must be an array of numbers"),
    ({"width": [1.0, 2.0]}, ParameterError, "width: must be a number or one per input (m = 1)"),
    ({"rtol": 1.0}, ParameterError, "rtol: must lie in (0, 1)"),
    ({"rtol": None}, ParameterError, "rtol: must be a number"),
    ({"max_amplitude": -1.0}, ParameterError, "max_amplitude: must be finite and > 0"),
    ({"tail": 2.0}, ParameterError, "tail:"),
    ({"observer_delay": -1}, ParameterError, "observer_delay"),
])
def test_largest_disturbance_refusals_name_the_argument(kw, exc, problem):
    ctl, _ = _loop(1, 1, 5)
    with pytest.raises(exc) as err:
        obdsmc.largest_disturbance(ctl, np.zeros((21, 4)), **kw)
    assert str(err.value).startswith(problem), str(err.value)


@pytest.mark.parametrize("scale", [1e300, 1e-300])
def test_largest_disturbance_finds_the_edge_of_a_shape_of_any_scale(scale):
    """The edge of ``scale * shape`` is the edge of ``shape`` over ``scale``, far below 1 or far above it: the
    halving brackets it wherever it lies (the doubling is capped by ``max_amplitude``)."""
    ctl, _ = _loop(1, 1, 5)
    xd = np.zeros((201, 4))
    one = obdsmc.largest_disturbance(ctl, xd, width=0.3, rtol=1e-9)
    r = obdsmc.largest_disturbance(ctl, xd, shape=np.full(200, scale), width=0.3, rtol=1e-9,
                                   max_amplitude=1e308)
    assert r.search == "found" and 0 < r.amplitude <= r.infeasible, r
    assert r.infeasible - r.amplitude <= 1e-9 * r.infeasible
    assert r.amplitude * scale == pytest.approx(one.amplitude, rel=1e-8)
    assert _inside(ctl, xd, np.full(200, scale), r.amplitude, 0.3, 0.5)
    assert not _inside(ctl, xd, np.full(200, scale), r.infeasible, 0.3, 0.5)


def test_largest_disturbance_is_interrupted_by_a_signal_handler():
    """A raising SIGINT handler (Ctrl-C's) ends a long search at the next simulation, with its exception: the
    search runs the handlers between simulations although it has released the GIL."""
    import signal
    import threading
    import time

    class Stop(Exception):
        pass

    def handler(signum, frame):
        raise Stop

    ctl, _ = _loop(2, 2, 11)
    xd = np.zeros((200_001, 4))  # a long run per trial and a fine bracket: many seconds uninterrupted
    previous = signal.signal(signal.SIGINT, handler)
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    sent = None
    try:
        timer.start()
        t0 = time.perf_counter()
        with pytest.raises(Stop):
            try:
                obdsmc.largest_disturbance(ctl, xd, width=0.2, rtol=1e-15)
            finally:
                sent = time.perf_counter() - t0
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    # Stopped within a simulation or two of the signal, not at the end of the search (some sixty runs); a run
    # through simulate (the same loop, and a Trajectory built) takes longer than one of the search's.
    one = time.perf_counter()
    obdsmc.simulate(ctl, xd)
    per_run = time.perf_counter() - one
    assert sent < 0.3 + 5 * per_run + 0.5, (sent, per_run)
