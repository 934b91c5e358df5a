"""Parameter-grid sweeps: every point equals simulate + metrics bit for bit, whatever the threads, chunks or
executor; grids, zips, failures, errors, interruption and the progress bar; for several inputs and outputs, the
axes that design their surfaces (``Q``, ``poles``: each point the simulate run of the public ``lqsmc`` /
``place_g`` design for it, a failed row failing alone, one column per surface entry)."""

import _thread
import concurrent.futures as cf
import threading

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import obdsmc
from obdsmc.reproduce import mimo as rm

from numerics import random_loop, user_shapes


def same(a, b):
    """Equal bit for bit (NaN equal to NaN)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and np.array_equal(a.view(np.int64) if a.dtype == float else a,
                                                 b.view(np.int64) if b.dtype == float else b)


def check_points(res, indices):
    """Each point's metrics equal obdsmc.metrics of the same point run through obdsmc.simulate."""
    names = list(res.metrics)
    for idx in indices:
        tr = res.simulate(idx)
        want = obdsmc.metrics(tr, names)
        got = {k: res[k][idx] for k in names}
        for k in names:
            assert same(got[k], want[k]), (idx, k, got[k], want[k])
        assert bool(res.diverged[idx]) == tr.diverged
        assert int(res.diverged_at[idx]) == (-1 if tr.diverged_at is None else tr.diverged_at)


def all_indices(res):
    return [tuple(int(i) for i in ix) for ix in np.ndindex(*res.shape)]


def _local_cluster(distributed):
    """A local Dask cluster of two worker processes. Starting one on a loaded two-core machine can outlast the
    default timeouts ("Cluster closed without starting up"): the connect and worker-startup timeouts are raised to
    two minutes, and a start that fails all the same is tried once more before the test fails."""
    import dask

    options = dict(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=50,
                   death_timeout=120)
    with dask.config.set({"distributed.comm.timeouts.connect": "120s", "distributed.comm.timeouts.tcp": "120s"}):
        try:
            return distributed.LocalCluster(**options)
        except (RuntimeError, TimeoutError, OSError):
            return distributed.LocalCluster(**options)  # the one retry


@pytest.fixture(scope="module")
def tank_case():
    m, ctls = rm.quadruple_tank_designs()
    return m, list(ctls.values())[1], rm.step_xd(m, 0, steps=80)


X0 = [0.0, 0.0, 1.0, 1.0]


def test_every_point_equals_simulate_bit_for_bit(beam_sweep_case):
    ctl, xd = beam_sweep_case
    rng = np.random.default_rng(1)
    Gs = ctl.G * (1 + 0.02 * rng.standard_normal((5, 4)))
    other = obdsmc.models.flexible_beam(damping="physical")
    res = obdsmc.sweep(ctl, xd, grid={"G": Gs, "observer_delay": [0, 1, 3], "K": [0.0, 0.25], "phi": [0.5, 1.0],
                                      "plant": [ctl.model, other]})
    assert res.shape == (5, 3, 2, 2, 2)
    assert res.diverged.any() and not res.diverged.all()
    assert np.all(np.isinf(res["ise"][res.diverged]))
    check_points(res, all_indices(res))


def test_noise_disturbance_gain_seed_and_input_delay(reduced_sweep_case):
    ctl, xd = reduced_sweep_case
    steps = xd.shape[0] - 1
    shape = np.sin(0.1 * np.arange(steps))
    res = obdsmc.sweep(ctl, xd, grid={"disturbance": [0.0, 0.3], "noise": [0.0, 0.01], "seed": [0, 5],
                                      "input_gain": [1.0, 0.7], "input_delay": [0, 1]},
                       disturbance=shape, u_max=3.0)
    check_points(res, all_indices(res))
    # White disturbance from the keyword, noise levels on the grid.
    res = obdsmc.sweep(ctl, xd, grid={"noise": [0.0, 0.05], "seed": [1, 2, 3]}, disturbance=0.1)
    check_points(res, all_indices(res))
    assert not same(res["ise"][1, 0], res["ise"][1, 1]), "different seeds give different noise"


def test_q_and_poles_are_designed_in_rust(beam_sweep_case, reduced_sweep_case):
    ctl, xd = beam_sweep_case
    Qs = np.array([[1.0, 1, 1, 1], [7000, 250, 1, 1]])
    res = obdsmc.sweep(ctl, xd, grid={"Q": Qs, "observer_delay": [0, 1]}, metrics=["ise", "max_abs_u"])
    assert same(res.surfaces, obdsmc.lqsmc_batch(ctl.model.A, ctl.model.B, diagonals=Qs))
    assert same(res.surfaces[1], obdsmc.lqsmc(ctl.model.A, ctl.model.B, np.diag(Qs[1])))
    check_points(res, all_indices(res))
    ctl2, xd2 = reduced_sweep_case
    res = obdsmc.sweep(ctl2, xd2, grid={"poles": [[0.5], [0.9], [0.99]]}, metrics="ise")
    assert same(res.surfaces[1], obdsmc.place_g(ctl2.model.A, ctl2.model.B, [0.9]))
    assert res.point(2)["G"].shape == (2,)
    check_points(res, all_indices(res))


def test_threads_and_chunks_do_not_change_a_bit(beam_sweep_case):
    ctl, xd = beam_sweep_case
    Gs = ctl.G * (1 + 0.01 * np.random.default_rng(2).standard_normal((301, 4)))
    grid = {"G": Gs, "observer_delay": [1, 0]}
    ref = obdsmc.sweep(ctl, xd, grid=grid, threads=1)
    for kw in ({"threads": 2}, {"chunk_size": 1, "threads": 2}, {"chunk_size": 7}, {"chunk_size": 1000}):
        got = obdsmc.sweep(ctl, xd, grid=grid, **kw)
        for k in ref.metrics:
            assert same(got[k], ref[k]), (kw, k)
        assert same(got.diverged_at, ref.diverged_at)


def test_zip_and_dims(reduced_sweep_case):
    ctl, xd = reduced_sweep_case
    res = obdsmc.sweep(ctl, xd, grid={"K": [0.1, 0.2, 0.3], "observer_delay": [0, 1], "phi": [1.0, 2.0, 3.0]},
                       zip=[("K", "phi")], metrics="ise")
    assert res.shape == (3, 2) and res.dims == ("K+phi", "observer_delay")
    assert res.point((2, 1)) == {"K": 0.3, "phi": 3.0, "observer_delay": 1}
    check_points(res, all_indices(res))
    res = obdsmc.sweep(ctl, xd, grid={"K": [0.1, 0.2], "phi": [1.0, 2.0]}, zip=True, metrics="ise")
    assert res.shape == (2,) and res.dims == ("K+phi",)
    single = obdsmc.sweep(ctl, xd, grid={}, metrics="ise")
    assert single.shape == () and same(single["ise"], obdsmc.metrics(obdsmc.simulate(ctl, xd), "ise")["ise"])
    with pytest.raises(obdsmc.ShapeError, match=r"^grid: zipped keys differ in length: 'K' has 3 values, 'phi' has 2"):
        obdsmc.sweep(ctl, xd, grid={"K": [0.1, 0.2, 0.3], "phi": [1.0, 2.0]}, zip=True)


def test_metric_definitions_against_numpy(beam_sweep_case):
    ctl, xd = beam_sweep_case
    res = obdsmc.sweep(ctl, xd, grid={"observer_delay": [0, 1]})
    for i in range(2):
        tr = res.simulate(i)
        r = xd @ ctl.model.C
        e = tr.y - r[:-1]
        rf, step = r[-1], r[-1] - r[0]
        outside = np.flatnonzero(np.abs(tr.y - rf) > 0.02 * abs(step))
        settling = 0.0 if outside.size == 0 else (np.inf if outside[-1] == len(e) - 1 else (outside[-1] + 1) * 0.02)
        inside = np.abs(tr.s) <= ctl.phi
        want = {
            "ise": np.sum(e**2), "iae": np.sum(np.abs(e)), "max_abs_e": np.max(np.abs(e)),
            "final_abs_e": abs(e[-1]), "settling_time": settling,
            "overshoot": max(0.0, np.max(np.sign(step) * (tr.y - rf))) / abs(step),
            "max_abs_u": np.max(np.abs(tr.u)), "effort": np.sum(tr.u**2),
            "chattering": np.sum(np.abs(np.diff(tr.u))),
            "reaching_step": float(np.argmax(inside)) if inside.any() else np.inf,
            "in_layer": inside.mean(),
        }
        for k, w in want.items():
            np.testing.assert_allclose(res[k][i], w, rtol=1e-12, atol=1e-300, err_msg=k)
    assert 0.9 < res["settling_time"][0] < 1.5


def test_divergence_is_a_result(reduced_sweep_case):
    ctl, xd = reduced_sweep_case
    res = obdsmc.sweep(ctl, xd, grid={"input_gain": [1.0, -1.0]}, divergence_bound=100.0)
    assert res.diverged.tolist() == [False, True] and res.diverged_at[0] == -1 and res.diverged_at[1] > 0
    assert all(np.isinf(res[k][1]) for k in res.metrics)
    assert res.argmin("ise") == (0,)
    check_points(res, [(0,), (1,)])


def test_points_diverging_late_beside_settling_ones_equal_simulate(beam_sweep_case):
    """Lanes of one batch that diverge after several blocks of 32 samples, beside lanes that do not: with an
    observer delay line shorter and one longer than a block, input and computational delays, the predictor and
    white noise, every point's metrics (all of them) and diverged_at are those of simulate."""
    ctl, xd = beam_sweep_case
    res = obdsmc.sweep(ctl, xd, grid={"input_gain": [1.0, 0.9, -0.01, -0.03, -0.1, 1.1, -0.5, 0.95],
                                      "observer_delay": [1, 40], "input_delay": [0, 3]},
                       computation_delay=1, predictor=True, noise=1e-4, divergence_bound=1e3)
    late = res.diverged_at[res.diverged]
    assert res.diverged.any() and not res.diverged.all() and (late > 64).any() and (late < 64).any(), late
    check_points(res, all_indices(res))


def test_failed_designs_are_flagged_or_raised(reduced_sweep_case):
    ctl, xd = reduced_sweep_case
    Qs = [[5.0, 100.0], [-1.0, 1.0], [1.0, 1.0]]  # row 1 is not a weight
    with pytest.raises(obdsmc.BatchDesignError, match=r"^row 1 of 3 failed"):
        obdsmc.sweep(ctl, xd, grid={"Q": Qs})
    res = obdsmc.sweep(ctl, xd, grid={"Q": Qs, "K": [0.1, 0.2]}, on_error="nan", metrics=["ise"])
    assert res.failed.tolist() == [[False, False], [True, True], [False, False]]
    assert np.isnan(res["ise"][1]).all() and np.isfinite(res["ise"][[0, 2]]).all()
    assert list(res.reasons) == [1] and "Q" in res.reasons[1]
    assert not res.diverged[1].any()
    B = ctl.model.B
    Gs = [ctl.G, [B[1], -B[0]]]  # the second has G B = 0
    with pytest.raises(obdsmc.SurfaceError, match=r"^grid\['G'\]\[1\]: G B = "):
        obdsmc.sweep(ctl, xd, grid={"G": Gs})
    res = obdsmc.sweep(ctl, xd, grid={"G": Gs}, on_error="nan", metrics="ise")
    assert res.failed.tolist() == [False, True] and res.reasons[1].startswith("G B = ")


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        ({"grid": {"Kp": [1.0]}}, obdsmc.ParameterError, r"^grid: unknown key 'Kp'; known: G, Q, poles"),
        ({"grid": {"G": [[1.0, 1.0]], "Q": [[1.0, 1.0]]}}, obdsmc.ParameterError, r"^grid: give one of 'G', 'Q'"),
        ({"grid": {"K": [0.1, -1.0]}}, obdsmc.ParameterError, r"^grid\['K'\]\[1\]: the sliding gain must be non-negative"),
        ({"grid": {"phi": [0.0]}}, obdsmc.ParameterError, r"^grid\['phi'\]\[0\]: the boundary-layer thickness must be positive"),
        ({"grid": {"observer_delay": [0, -1]}}, obdsmc.ParameterError, r"^grid\['observer_delay'\]\[1\]: must be"),
        ({"grid": {"observer_delay": [0.5]}}, obdsmc.ParameterError, r"^grid\['observer_delay'\]\[0\]: must be"),
        ({"grid": {"seed": [-1]}}, obdsmc.ParameterError, r"^grid\['seed'\]\[0\]: must be an integer"),
        ({"grid": {"G": [[1.0, 2.0, 3.0]]}}, obdsmc.ShapeError, r"^grid\['G'\]: must have shape \(M, 2\)"),
        ({"grid": {"G": [[np.nan, 1.0]]}}, obdsmc.NonFiniteError, r"^grid\['G'\]: entry \(0, 0\) is nan"),
        ({"grid": {"K": []}}, obdsmc.ShapeError, r"^grid\['K'\]: has no values"),
        ({"grid": {"K": [[0.1]]}}, obdsmc.ShapeError, r"^grid\['K'\]: must be a 1-D sequence"),
        ({"grid": {"plant": [1.0]}}, obdsmc.ParameterError, r"^grid\['plant'\]\[0\]: must be an obdsmc.Model"),
        ({"grid": {"noise": [0.1]}, "noise": 0.1}, obdsmc.ParameterError, r"^grid\['noise'\]: the keyword noise="),
        ({"grid": {}, "metrics": ["ise", "ISE"]}, obdsmc.ParameterError, r"^metrics: unknown metric 'ISE'"),
        ({"grid": {}, "metrics": ["diverged"]}, obdsmc.ParameterError, r"^metrics: at least one metric"),
        ({"grid": {}, "threads": 0}, obdsmc.ParameterError, r"^threads: must be a positive integer"),
        ({"grid": {}, "chunk_size": 0}, obdsmc.ParameterError, r"^chunk_size: must be a positive integer"),
        ({"grid": {}, "on_error": "skip"}, obdsmc.ParameterError, r"^on_error: must be 'raise' or 'nan'"),
        ({"grid": {"K": [1.0]}, "zip": [("K",)]}, obdsmc.ParameterError, r"^zip: each zipped group needs"),
        ({"grid": {"K": [1.0]}, "zip": [("K", "phi")]}, obdsmc.ParameterError, r"^zip: 'phi' is not a key"),
        ({"grid": [1.0]}, obdsmc.ParameterError, r"^grid: must be a dict"),
        ({"grid": {}, "executor": 3}, obdsmc.ParameterError, r"^executor: must be a concurrent.futures.Executor"),
    ],
)
def test_bad_arguments_are_named(reduced_sweep_case, kwargs, exc, match):
    ctl, xd = reduced_sweep_case
    with pytest.raises(exc, match=match):
        obdsmc.sweep(ctl, xd, **kwargs)


@pytest.mark.parametrize("metric", ["overshoot", "settling_time"])
def test_step_metrics_need_a_step(reduced_sweep_case, metric):
    ctl, _ = reduced_sweep_case
    with pytest.raises(obdsmc.ParameterError, match=rf"^metrics: {metric} needs a reference with a step"):
        obdsmc.sweep(ctl, np.zeros((20, 2)), grid={}, x0=[0.0, 0.1], metrics=metric)
    res = obdsmc.sweep(ctl, np.zeros((200, 2)), grid={}, x0=[0.0, 0.1], metrics=["ise", "max_abs_e"])
    assert 0 < float(res["ise"]) < 1


def test_result_views(reduced_sweep_case):
    ctl, xd = reduced_sweep_case
    res = obdsmc.sweep(ctl, xd, grid={"Q": [[5.0, 100], [1, 1]], "K": [0.1, 0.2, 0.3]}, metrics=["ise", "iae"])
    assert "6 points" in repr(res) and len(res) == 6
    with pytest.raises(KeyError, match="'effort' is not a metric of this sweep"):
        res["effort"]
    with pytest.raises(obdsmc.ParameterError, match=r"^index: needs 2 entries"):
        res.point((1,))
    pd = pytest.importorskip("pandas")
    df = res.to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) == 6
    assert df["K"].tolist() == [0.1, 0.2, 0.3] * 2 and df["Q"].tolist() == [0, 0, 0, 1, 1, 1]
    assert same(df["ise"].to_numpy(), res["ise"].reshape(-1))
    xr = pytest.importorskip("xarray")
    ds = res.to_xarray()
    assert isinstance(ds, xr.Dataset) and ds["ise"].dims == ("Q", "K")
    assert same(ds["ise"].values, res["ise"]) and ds["Q_value"].shape == (2, 2)


def test_process_pool_matches_local(reduced_sweep_case):
    ctl, xd = reduced_sweep_case
    grid = {"K": np.linspace(0.0, 0.5, 7), "observer_delay": [0, 1, 2], "seed": [0, 1]}
    local = obdsmc.sweep(ctl, xd, grid=grid, noise=None, disturbance=None)
    with cf.ProcessPoolExecutor(2) as ex:
        remote = obdsmc.sweep(ctl, xd, grid=grid, executor=ex, chunk_size=5)
    for k in local.metrics:
        assert same(remote[k], local[k]), k


def test_dask_local_cluster_matches_local(reduced_sweep_case):
    distributed = pytest.importorskip("distributed")
    ctl, xd = reduced_sweep_case
    grid = {"K": np.linspace(0.0, 0.5, 5), "observer_delay": [0, 1], "noise": [0.0, 0.01]}
    local = obdsmc.sweep(ctl, xd, grid=grid, metrics=["ise", "max_abs_u"])
    with _local_cluster(distributed) as cluster, distributed.Client(cluster) as client:
        remote = obdsmc.sweep(ctl, xd, grid=grid, metrics=["ise", "max_abs_u"], executor=client.get_executor(),
                              chunk_size=3)
    for k in local.metrics:
        assert same(remote[k], local[k]), k


def test_ctrl_c_stops_a_long_sweep(beam_sweep_case, monkeypatch):
    """An interrupt stops the sweep between two calls into the core, long before the end (measured by the work
    done, not by the clock)."""
    ctl, xd = beam_sweep_case
    # 10^7 simulations, tens of seconds of work; the interrupt is sent once the first call into the core has
    # returned, so it arrives while the sweep is under way, whatever the speed of the machine.
    Gs = ctl.G * (1 + 0.01 * np.random.default_rng(3).standard_normal((10_000, 4)))
    done, senders = [], []
    update = obdsmc._executor.Progress.update

    def counted(self, n, final=False):
        done.append(n)
        if len(done) == 1:
            senders.append(threading.Thread(target=_thread.interrupt_main))
            senders[0].start()
        return update(self, n, final)

    monkeypatch.setattr(obdsmc._executor.Progress, "update", counted)
    with pytest.raises(KeyboardInterrupt):
        obdsmc.sweep(ctl, xd, grid={"G": Gs, "K": np.linspace(0.1, 0.5, 1000)}, metrics="ise")
    senders[0].join()
    # At most the call in flight when the interrupt arrived finished after it; the sweep stopped long before
    # its end.
    assert len(done) <= 2 and max(done) < 10**7, f"{len(done)} calls after the interrupt, {max(done)} points"


def test_progress_bar(reduced_sweep_case, capsys):
    ctl, xd = reduced_sweep_case
    obdsmc.sweep(ctl, xd, grid={"K": [0.1, 0.2]}, progress=True, metrics="ise")
    err = capsys.readouterr().err
    assert "sweep [" in err and "sims/s" in err and "100.0%" in err and "done in" in err


@settings(max_examples=30, deadline=None)
@given(k=st.floats(0.0, 2.0), phi=st.floats(0.05, 5.0), od=st.integers(0, 4), gain=st.floats(0.5, 1.5),
       seed=st.integers(0, 2**64 - 1), level=st.floats(0.0, 0.2))
def test_random_points_equal_simulate(reduced_sweep_case, k, phi, od, gain, seed, level):
    ctl, xd = reduced_sweep_case
    res = obdsmc.sweep(ctl, xd, grid={"K": [k], "phi": [phi], "observer_delay": [od], "input_gain": [gain],
                                      "seed": [seed], "noise": [level]})
    check_points(res, [(0, 0, 0, 0, 0, 0)])


def test_fork_started_process_pool_with_parallel_work(beam_sweep_case):
    """Regression: a forked worker inherited rayon's global pool without its threads and waited forever once a
    task had more than one piece or the grid several surfaces; each plan now has a pool of its own."""
    import multiprocessing as mp

    ctl, xd = beam_sweep_case
    obdsmc.lqsmc_batch(ctl.model.A, ctl.model.B, diagonals=[[1.0, 1, 1, 1]] * 64)  # start the global pool in the parent
    grid = {"G": ctl.G * (1 + 0.01 * np.random.default_rng(4).standard_normal((700, 4))), "K": [0.1, 0.25]}
    local = obdsmc.sweep(ctl, xd, grid=grid, metrics="ise")
    with cf.ProcessPoolExecutor(2, mp_context=mp.get_context("fork")) as ex:
        fut = ex.submit(obdsmc.sweep, ctl, xd, grid=grid, metrics="ise")  # a whole sweep inside a worker
        remote = obdsmc.sweep(ctl, xd, grid=grid, metrics="ise", executor=ex)  # and one split over the workers
        inside = fut.result(timeout=120)
    assert same(remote["ise"], local["ise"]) and same(inside["ise"], local["ise"])


def test_seeds_up_to_2_64_in_a_list(reduced_sweep_case):
    ctl, xd = reduced_sweep_case
    res = obdsmc.sweep(ctl, xd, grid={"seed": [1, 2**64 - 1], "noise": [0.01]}, metrics="ise")
    assert res.coords["seed"].tolist() == [1, 2**64 - 1]
    check_points(res, [(0, 0), (1, 0)])


def test_a_non_finite_measurement_is_divergence(reduced_sweep_case):
    ctl, xd = reduced_sweep_case
    p = obdsmc.Model(2 * np.eye(2), ctl.model.B, [1e300, -1e300], ctl.model.Ts)
    res = obdsmc.sweep(ctl, xd[:61], grid={"K": [0.25]}, plant=p, x0=[1.0, 1.0], observer_delay=3,
                       divergence_bound=1.7e308, metrics=["ise", "settling_time"])
    assert res.diverged.all() and np.isinf(res["ise"]).all() and np.isinf(res["settling_time"]).all()
    check_points(res, [(0,)])


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        ({"grid": {"K": [0.1]}, "threads": 10**6}, obdsmc.ParameterError, r"^threads: at most \d+ \(4 per CPU core"),
        ({"grid": {"K": [0.1], "phi": [1.0]}, "zip": "yes"}, obdsmc.ParameterError, r"^zip: must be True, a group"),
        ({"grid": {"K": [0.1], "phi": [1.0]}, "zip": [(["K"], "phi")]}, obdsmc.ParameterError, r"^zip: must be True"),
        ({"grid": {"K": [0.1], "phi": [1.0]}, "zip": [("K", "K")]}, obdsmc.ParameterError, r"^zip: 'K' is listed twice"),
        ({"grid": {}, "executor": cf.ThreadPoolExecutor}, obdsmc.ParameterError,
         r"^executor: must be a concurrent.futures.Executor instance, got the class ThreadPoolExecutor"),
        ({"grid": {}, "metrics": {"ise", "iae"}}, obdsmc.ParameterError, r"^metrics: must be a metric name or a list"),
        ({"grid": {"K": [True, False]}}, obdsmc.ParameterError, r"^grid\['K'\]: must hold numbers, got booleans"),
        ({"grid": {}, "progress": "yes"}, obdsmc.ParameterError, r"^progress: must be True or False"),
        ({"grid": {"seed": [[1, 2]]}}, obdsmc.ShapeError, r"^grid\['seed'\]: must be a 1-D sequence"),
    ],
)
def test_more_bad_arguments_are_named(reduced_sweep_case, kwargs, exc, match):
    ctl, xd = reduced_sweep_case
    with pytest.raises(exc, match=match):
        obdsmc.sweep(ctl, xd, **kwargs)


def test_zip_given_as_one_group(reduced_sweep_case):
    ctl, xd = reduced_sweep_case
    res = obdsmc.sweep(ctl, xd, grid={"K": [0.1, 0.2], "phi": [1.0, 2.0]}, zip=("K", "phi"), metrics="ise")
    assert res.shape == (2,) and res.dims == ("K+phi",)


def test_indices_and_failed_points(reduced_sweep_case):
    ctl, xd = reduced_sweep_case
    res = obdsmc.sweep(ctl, xd, grid={"Q": [[5.0, 100.0], [-1.0, 1.0]], "K": [0.1, 0.2, 0.3]}, on_error="nan",
                       metrics="ise")
    with pytest.raises(obdsmc.ParameterError, match=r"^index: a flat index must be in \[0, 6\), got 6"):
        res.point(6)
    assert res.point(4)["K"] == res.point((1, 1))["K"] == 0.2 and same(res.point(4)["Q"], res.point((1, 1))["Q"])
    with pytest.raises(obdsmc.ParameterError, match=r"^index: point \(1, 0\) has no simulation: its surface failed"):
        res.simulate((1, 0))


def test_module_and_function_names():
    import obdsmc.sweeps

    assert obdsmc.sweep is obdsmc.sweeps.sweep and obdsmc.SweepResult is obdsmc.sweeps.SweepResult


# --- several inputs and outputs -------------------------------------------------------------------------------------

@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_sweep_points_equal_simulate_bit_for_bit():
    rng = np.random.default_rng(11)
    n, m, p = 4, 2, 2
    A, B, C, G, H = random_loop(rng, n, m, p)
    mdl = obdsmc.Model(A, *user_shapes(B, C), 0.05)
    ctl = obdsmc.Controller(mdl, G, H, [0.1, 0.2], [0.6, 0.9])
    xd = np.outer(np.minimum(np.arange(81) / 15, 1), rng.standard_normal(n))
    Gs = G[None] * (1 + 0.2 * rng.standard_normal((5, 1, 1)))
    Gs[2, 1] = 2 * Gs[2, 0]  # a singular G B: its points fail alone
    other = obdsmc.Model(A * 1.03, B, C, mdl.Ts)
    grid = {"G": Gs, "K": np.array([[0.1, 0.3], [0.0, 0.2], [0.2, 0.2]]), "phi": [0.5, 1.5],
            "observer_delay": [0, 1], "computation_delay": [0, 2], "plant": [mdl, other],
            "noise": [0.0, 0.02], "input_gain": [1.0, 0.9]}
    res = obdsmc.sweep(ctl, xd, grid=grid, zip=[("observer_delay", "computation_delay"), ("noise", "input_gain")],
                       disturbance=0.01 * rng.standard_normal((80, m)), u_max=[1.5, 2.5], seed=3, on_error="nan")
    assert res.failed.any() and not res.failed.all()
    names = list(res.metrics)
    checked = 0
    for idx in np.ndindex(*res.shape):
        if res.failed[idx]:
            continue
        tr = res.simulate(idx)
        want = obdsmc.metrics(tr, names)
        for name in names:
            got = res.metrics[name][idx]
            assert np.float64(got).tobytes() == np.float64(want[name]).tobytes(), (idx, name, got, want[name])
        checked += 1
    assert checked > 100
    assert "singular" in next(iter(res.reasons.values()))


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
