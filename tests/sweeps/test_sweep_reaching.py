"""The reaching metrics in sweeps: ``settled_step``, ``tail_band``, ``hf_energy`` and their channels, each point
bit for bit :func:`reaching_metrics` of the point run through ``simulate`` (and the NumPy transcription of their
definitions), for ``m, p`` in 1 .. 3, every law and delays, on every vector path, thread count, chunking and
executor; ``inf`` for a diverged point; the summaries over the inputs (the largest, the sum); their parameters
checked by name; and properties the definitions imply."""

from __future__ import annotations

import concurrent.futures as cf
import functools
import itertools

import numpy as np
import pytest

import obdsmc
from obdsmc import ParameterError

from numerics import numpy_reaching, random_loop, user_shapes

TS = 0.05
LAWS = ["boundary_layer", {"law": "gao", "q": 4.0, "epsilon": 0.4}, "su",
        {"law": "bartoszewicz", "d_lower": -0.01, "d_upper": 0.02, "reaching_steps": 6}, "implicit"]
REACHING = list(obdsmc.REACHING_METRICS)
CASES = list(itertools.product([1, 2, 3], [1, 2, 3]))


def same(a, b):
    """Equal bit for bit."""
    return np.float64(a).view(np.int64) == np.float64(b).view(np.int64)


def case(m, p, seed=0, n=4, steps=90):
    """A random loop of ``m`` inputs and ``p`` outputs (inputs named), a reference of its model and ``x0``."""
    rng = np.random.default_rng(700 + 10 * m + p + seed)
    A, B, C, _, H = random_loop(rng, n, m, p)
    model = obdsmc.Model(A, *user_shapes(B, C), TS, input_names=[f"u{i}" for i in range(m)] if m > 1 else None)
    G = obdsmc.place_g(model.A, model.B, np.linspace(0.2, 0.5, n - m))  # a stable sliding motion
    xd = np.zeros((steps + 1, n))
    xd[0] = 0.5 * rng.standard_normal(n)
    for k in range(steps):
        xd[k + 1] = A @ xd[k] + B @ (0.2 * rng.standard_normal(m))
    ctl = obdsmc.Controller(model, G, H if p > 1 else H[:, 0], 0.2, 0.5)
    return rng, ctl, xd, rng.standard_normal(n)


def summary(name, per):
    """The value over every input, as the sweep documents it: the largest (``settled_step``, ``tail_band``) or
    the sum, input 0 first (``hf_energy``)."""
    if name == "hf_energy":
        return functools.reduce(lambda a, b: a + b, per[1:], per[0])
    return functools.reduce(max, per[1:], per[0])


def columns(model, name):
    """A metric's channel columns, as ``sweep`` names them: ``hf_energy`` after the inputs' names, the others
    numbered (the sliding variables)."""
    if name == "hf_energy" and model.input_names is not None:
        return [f"{name}[{lab}]" for lab in model.input_names]
    return [f"{name}[{i}]" for i in range(model.m)]


def check_point(res, idx, model, kw):
    """Point ``idx`` of ``res`` against ``reaching_metrics`` of its run and the NumPy transcription; returns
    whether it diverged."""
    tr = res.simulate(idx)
    got = obdsmc.reaching_metrics(tr, **kw)
    if tr.diverged:
        for name in REACHING:
            assert res[name][idx] == np.inf
            assert all(res[c][idx] == np.inf for c in columns(model, name))
        return True
    width = np.broadcast_to(np.asarray(kw.get("width", tr.controller.phi), dtype=float), (model.m,))
    Ts = model.Ts
    fc = kw.get("cutoff", 0.25 / Ts)
    want = numpy_reaching(tr.s, tr.u, width, kw.get("tail", 0.5), fc, Ts, len(tr.xd_full) - 1)
    for name in REACHING:
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)
        assert same(res[name][idx], summary(name, list(got[name]))), (idx, name)
        for i, col in enumerate(columns(model, name)):
            assert same(res[col][idx], got[name][i]), (idx, col)
    return False


@pytest.mark.parametrize("m,p", CASES, ids=[f"m{m}p{p}" for m, p in CASES])
def test_every_point_is_reaching_metrics_of_simulate_bit_for_bit(m, p):
    rng, ctl, xd, x0 = case(m, p)
    stated = (m + p) % 2 == 0
    kw = {"width": np.linspace(0.05, 0.2, m), "tail": 0.3, "cutoff": 3.0} if stated else {}
    # A phi axis: the default widths are each point's own boundary layer; 60 B diverges beside points that do not.
    # (These random loops do not bear delays: the delays are the next test's.)
    grid = {"law": LAWS, "K": [0.05, 0.2], "phi": [0.3, 0.8], "input_gain": [1.0, 60.0]}
    res = obdsmc.sweep(ctl, xd, grid=grid, x0=x0, disturbance=0.02, noise=0.005,
                       metrics=["ise", *REACHING, "chattering"], per_channel=True, **kw)
    model = ctl.model
    shown = [c for c in res.metrics if c.split("[")[0] in REACHING]
    assert shown == [c for name in REACHING for c in [name] + columns(model, name)]
    diverged = {check_point(res, idx, model, kw) for idx in np.ndindex(*res.shape)}
    assert diverged == {False, True}, "both diverged and bounded points are checked"
    # the other metrics are those of metrics(simulate)
    for idx in [(0, 0, 0, 0), (1, 1, 1, 0)]:
        whole = obdsmc.metrics(res.simulate(idx), ["ise", "chattering"])
        assert same(res["ise"][idx], whole["ise"]) and same(res["chattering"][idx], whole["chattering"])


@pytest.fixture(scope="module")
def delay_cases(reduced_sweep_case):
    """``(controller, xd, x0)`` of loops that bear delays: the Section 4.3 reduced beam (one input and output)
    and the quadruple tank of the MIMO example (two of each)."""
    from obdsmc.reproduce import mimo
    ctl, xd = reduced_sweep_case
    tank, designs = mimo.quadruple_tank_designs()
    return {1: (ctl, xd, [0.3, 0.0]), 2: (list(designs.values())[1], mimo.step_xd(tank, 0, steps=80), [0, 0, 1, 1])}


@pytest.mark.parametrize("m", [1, 2])
@pytest.mark.parametrize("delays", [{"observer_delay": [0, 1, 2], "input_delay": [0, 1]},
                                    {"computation_delay": [1, 2], "observer_delay": [1]}, "predictor"])
def test_every_law_under_delays_is_reaching_metrics_of_simulate(delay_cases, m, delays):
    ctl, xd, x0 = delay_cases[m]
    Ts = ctl.model.Ts
    laws = [law if not (isinstance(law, dict) and law["law"] == "gao") else
            {"law": "gao", "q": 0.25 / Ts, "epsilon": 0.01 / Ts} for law in LAWS]
    predictor = delays == "predictor"
    grid = {"law": laws, **({"observer_delay": [1, 2]} if predictor else delays)}
    kw = {"tail": 0.25, "cutoff": 0.1 / Ts}
    res = obdsmc.sweep(ctl, xd, grid=grid, x0=x0, xh0=x0, predictor=predictor, disturbance=0.01,
                       metrics=REACHING, per_channel=True, **kw)
    diverged = [check_point(res, idx, ctl.model, kw) for idx in np.ndindex(*res.shape)]
    assert diverged.count(False) > len(diverged) // 2


@pytest.fixture(scope="module")
def wide_case():
    """A grid of 2 x 3 x 23 points (several batches, lanes that diverge inside a block beside lanes that do
    not) and its result on the default path, 1 thread."""
    rng, ctl, xd, x0 = case(2, 1, seed=2, steps=150)
    grid = {"law": ["boundary_layer", {"law": "gao", "q": 4.0, "epsilon": 0.4}], "observer_delay": [0, 1, 2],
            "input_gain": np.linspace(1.0, 45.0, 23)}
    kw = dict(grid=grid, x0=x0, noise=0.01, metrics=["tail_band[1]", "hf_energy", "settled_step"],
              per_channel=True, cutoff=2.0)
    return ctl, xd, kw, obdsmc.sweep(ctl, xd, threads=1, **kw)


@pytest.mark.parametrize("path", ["baseline", "avx2"])
def test_every_vector_path_gives_the_same_bits(wide_case, monkeypatch, path):
    ctl, xd, kw, want = wide_case
    monkeypatch.setenv("OBDSMC_SIMD", path)
    got = obdsmc.sweep(ctl, xd, **kw)
    assert np.any(got.diverged) and not np.all(got.diverged)
    for name in want.metrics:
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)
    np.testing.assert_array_equal(got.diverged_at, want.diverged_at)


def test_threads_chunks_and_an_executor_give_the_same_bits(wide_case):
    ctl, xd, kw, want = wide_case
    runs = [obdsmc.sweep(ctl, xd, threads=2, chunk_size=c, **kw) for c in (1, 7, None)]
    with cf.ProcessPoolExecutor(2) as ex:
        runs.append(obdsmc.sweep(ctl, xd, executor=ex, chunk_size=11, **kw))
    for got in runs:
        for name in want.metrics:
            np.testing.assert_array_equal(got[name], want[name], err_msg=name)
    # and the bits are reaching_metrics' (a few points, among them diverged ones)
    flat = list(np.ndindex(*want.shape))
    for idx in flat[::17] + [flat[int(np.flatnonzero(want.diverged.reshape(-1))[0])]]:
        tr = want.simulate(idx)
        r = obdsmc.reaching_metrics(tr, cutoff=2.0)
        assert same(want["tail_band[1]"][idx], r["tail_band"][1])
        assert same(want["hf_energy"][idx], r["hf_energy"][0] + r["hf_energy"][1])
        assert same(want["settled_step"][idx], max(r["settled_step"]))


def test_a_diverged_point_gives_inf_and_its_neighbours_their_own_values():
    """The three points share a vector: the block in which the middle one diverges is rewound and run again
    checked, and its neighbours' accumulators see each of its samples once."""
    rng, ctl, xd, x0 = case(1, 1, seed=3)
    res = obdsmc.sweep(ctl, xd, grid={"input_gain": [1.0, 80.0, 1.0]}, x0=x0, metrics=REACHING)
    assert res.diverged.tolist() == [False, True, False] and res.diverged_at[1] > 0
    for name in REACHING:
        assert res[name][1] == np.inf and np.isfinite(res[name][0]) and same(res[name][0], res[name][2])
        assert same(res[name][0], obdsmc.reaching_metrics(res.simulate(0))[name][0])


def test_one_input_summaries_are_the_channel_and_the_defaults_are_reaching_metrics():
    rng, ctl, xd, x0 = case(1, 2, seed=4)
    res = obdsmc.sweep(ctl, xd, grid={"K": [0.1, 0.3]}, x0=x0, metrics=REACHING, per_channel=True)
    for name in REACHING:
        np.testing.assert_array_equal(res[name], res[f"{name}[0]"])
        for i in range(2):
            assert same(res[name][i], obdsmc.reaching_metrics(res.simulate(i))[name][0])
    # the default metrics stay those of metrics(): the reaching ones are asked for by name
    assert not set(REACHING) & set(obdsmc.sweep(ctl, xd, grid={"K": [0.1]}).metrics)
    assert obdsmc.SWEEP_METRICS == obdsmc.METRICS + obdsmc.REACHING_METRICS


def test_properties_of_the_definitions_on_random_loops():
    """A wider band is reached no later; a shorter tail has a band no wider; the whole run's band is the largest
    ``|s|`` of the run; the summaries are the largest and the sum of the channels."""
    for seed in range(4):
        m = 1 + seed % 3
        rng, ctl, xd, x0 = case(m, 2, seed=10 + seed)
        grid = {"K": [0.05, 0.2, 0.4], "phi": [0.3, 0.8]}
        run = functools.partial(obdsmc.sweep, ctl, xd, grid=grid, x0=x0, disturbance=0.02)
        narrow, wide = (run(metrics=["settled_step"], per_channel=True, width=w) for w in (0.02, 0.2))
        assert np.all(wide["settled_step"] <= narrow["settled_step"])
        short, whole = (run(metrics=["tail_band"], per_channel=True, tail=t) for t in (0.2, 1.0))
        assert np.all(short["tail_band"] <= whole["tail_band"])
        assert not np.any(whole.diverged)
        for idx in np.ndindex(*whole.shape):
            assert same(whole["tail_band"][idx], np.max(np.abs(whole.simulate(idx).s)))
        energy = run(metrics=["hf_energy"], per_channel=True)
        chans = np.stack([energy[c] for c in columns(ctl.model, "hf_energy")])
        assert np.all(chans >= 0) and np.allclose(chans.sum(axis=0), energy["hf_energy"], rtol=1e-15, atol=0)
        bands = np.stack([whole[f"tail_band[{i}]"] for i in range(m)])
        np.testing.assert_array_equal(bands.max(axis=0), whole["tail_band"])


def test_gao_chatters_at_the_nyquist_frequency_which_the_boundary_layer_does_not():
    """The documented example of :func:`reaching_metrics`, over a law axis: Gao's law crosses the surface every
    sample once it has reached it, its control switching at the Nyquist frequency, which the high-pass keeps."""
    m = obdsmc.models.reduced_beam()
    G = obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100]))
    H = obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j])
    ctl = obdsmc.Controller(m, G, H, 0.25, 1.0)
    laws = ["boundary_layer", {"law": "gao", "q": 0.25 / m.Ts, "epsilon": 0.01 / m.Ts}]
    res = obdsmc.sweep(ctl, np.zeros((201, 2)), grid={"law": laws}, x0=[0.5, 0.0], xh0=[0.5, 0.0],
                       metrics=["tail_band", "hf_energy"])
    assert res["tail_band"][1] <= 0.01 and res["hf_energy"][1] > 100 * res["hf_energy"][0]


@pytest.mark.parametrize("kw,error,match", [
    ({"metrics": ["tail_band[2]"]}, ParameterError,
     r"^metrics: unknown channel in 'tail_band\[2\]'; the sliding variables of 'tail_band' are 'tail_band\[0\]', "
     r"'tail_band\[1\]'$"),
    ({"metrics": ["settled_step[u0]"]}, ParameterError, r"^metrics: unknown channel in 'settled_step\[u0\]'"),
    ({"metrics": ["hf_energy[0]"]}, ParameterError,
     r"^metrics: unknown channel in 'hf_energy\[0\]'; the inputs of 'hf_energy' are 'hf_energy\[u0\]'"),
    ({"metrics": ["settled_steps"]}, ParameterError, r"^metrics: unknown metric 'settled_steps'; known: ise, .*, "
                                                     r"settled_step, tail_band, hf_energy, diverged, diverged_at$"),
    ({"metrics": ["settled_step"], "width": [0.1, 0.2, 0.3]}, ParameterError,
     r"^width: must be a number or one per input \(m = 2\), got shape \(3,\)$"),
    ({"metrics": ["settled_step"], "width": [0.1, -0.2]}, ParameterError,
     r"^width: entry 1 must be finite and > 0, got -0.2$"),
    ({"metrics": ["settled_step"], "width": np.nan}, ParameterError, r"^width: entry 0 must be finite and > 0"),
    ({"metrics": ["settled_step"], "width": "wide"}, ParameterError, r"^width: must be a number or one per input"),
    ({"metrics": ["tail_band"], "tail": 0.0}, ParameterError, r"^tail: the fraction of the run the band covers"),
    ({"metrics": ["tail_band"], "tail": True}, ParameterError, r"^tail: must be a number, got bool$"),
    ({"metrics": ["hf_energy"], "cutoff": 10.0}, ParameterError,
     r"^cutoff: the high-pass corner must lie in \(0, 1/\(2 Ts\)\) = \(0, 10\) Hz, got 10$"),
    ({"metrics": ["hf_energy"], "cutoff": "1"}, ParameterError, r"^cutoff: must be a number, got str$"),
    ({"metrics": ["ise", "hf_energy"], "tail": 0.3}, ParameterError,
     r"^tail: is the parameter of tail_band, which is not among the metrics$"),
    ({"metrics": ["tail_band[0]"], "width": 0.1}, ParameterError,
     r"^width: is the parameter of settled_step, which is not among the metrics$"),
    ({"cutoff": 1.0}, ParameterError, r"^cutoff: is the parameter of hf_energy, which is not among the metrics$"),
])
def test_bad_requests_are_refused_by_name(kw, error, match):
    rng, ctl, xd, x0 = case(2, 1, seed=5)
    with pytest.raises(error, match=match):
        obdsmc.sweep(ctl, xd, grid={"K": [0.1]}, **kw)


def test_the_metrics_of_a_run_point_to_reaching_metrics():
    rng, ctl, xd, x0 = case(1, 1, seed=6)
    tr = obdsmc.simulate(ctl, xd)
    for f in (obdsmc.metrics, obdsmc.channel_metrics):
        with pytest.raises(ParameterError, match=r"^metrics: 'hf_energy' is a metric of the reaching phase, with "
                                                 r"parameters of its own: reaching_metrics\(\) computes it"):
            f(tr, ["ise", "hf_energy"])
