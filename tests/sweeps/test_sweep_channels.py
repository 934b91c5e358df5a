"""Metrics of single channels in sweeps: each column ``ise[name]`` equals ``channel_metrics`` of the point run
through ``simulate`` bit for bit, for ``m, p`` in 1 .. 3; named after the design model's channels; in the
result's table, CSV (names quoted) and ``argmin``; bad requests refused naming the metric or channel."""

import csv
import io
import itertools

import numpy as np
import pytest

import obdsmc
from obdsmc.trajectory_metrics import OUTPUT_METRICS

from numerics import random_loop


def same(a, b):
    """Equal bit for bit (NaN equal to NaN)."""
    a, b = np.float64(a), np.float64(b)
    return a.view(np.int64) == b.view(np.int64) or (np.isnan(a) and np.isnan(b))


def labels(model, metric):
    """The channel names of a metric's columns, as the docs of ``sweep`` give them."""
    if metric in OUTPUT_METRICS:
        names, count = model.output_names, model.p
    elif metric in ("reaching_step", "in_layer"):
        names, count = None, model.m
    else:
        names, count = model.input_names, model.m
    return [str(i) if names is None else names[i] for i in range(count)]


def loop(m, p, *, seed, named):
    """A random (4, m, p) loop and a desired trajectory of its model, stepping in every output."""
    rng = np.random.default_rng(seed)
    A, B, C, G, H = random_loop(rng, 4, m, p)
    names = {}
    if named:
        names = dict(output_names=[f'out,{i}' if i % 2 == 0 else f'o"{i}' for i in range(p)],
                     input_names=[f"in {i}" for i in range(m)])
    model = obdsmc.Model(A, B, C, 0.05, **names)
    ctl = obdsmc.Controller(model, G, H, 0.1, 0.5)
    # A trajectory of the design model (a constant input from rest), so its outputs step.
    xd = np.zeros((61, 4))
    v = B @ rng.standard_normal(m)
    for k in range(60):
        xd[k + 1] = A @ xd[k] + v
    return ctl, xd


CASES = list(itertools.product([1, 2, 3], [1, 2, 3]))


@pytest.mark.parametrize("m,p", CASES)
def test_every_channel_equals_channel_metrics_of_simulate_bit_for_bit(m, p):
    ctl, xd = loop(m, p, seed=10 * m + p, named=(m + p) % 2 == 0)
    res = obdsmc.sweep(ctl, xd, grid={"K": [0.0, 0.3], "observer_delay": [0, 2], "input_gain": [1.0, 60.0]},
                       per_channel=True)
    model = ctl.model
    names = [name for name in obdsmc.METRICS]
    want_columns = [c for name in names for c in [name] + [f"{name}[{lab}]" for lab in labels(model, name)]]
    assert list(res.metrics) == want_columns
    checked = {False: 0, True: 0}
    for idx in np.ndindex(*res.shape):
        tr = res.simulate(idx)
        whole, per = obdsmc.metrics(tr), obdsmc.channel_metrics(tr)
        for name in names:
            assert same(res[name][idx], whole[name]), (idx, name)
            labs = labels(model, name)
            assert len(per[name]) == len(labs)
            for j, lab in enumerate(labs):
                got = res[f"{name}[{lab}]"][idx]
                assert same(got, per[name][j]), (idx, name, lab, got, per[name][j])
                if len(labs) == 1:  # one channel: its column is the metric itself
                    assert same(got, res[name][idx]), (idx, name)
        checked[bool(tr.diverged)] += 1
    assert checked[False] > 0, "every point diverged: the finite values were not checked"


def test_a_held_output_has_no_settling_time_or_overshoot():
    model = obdsmc.Model(np.diag([0.9, 0.8]), np.eye(2), np.eye(2), 0.1, output_names=["moving", "held"])
    ctl = obdsmc.Controller(model, np.eye(2), np.diag([0.5, 0.4]), [0.1, 0.2], 1.0)
    xd = np.outer(np.minimum(np.arange(51) / 10, 1), [1.0, 1e-5])
    res = obdsmc.sweep(ctl, xd, grid={"K": [0.05, 0.2]}, metrics=["settling_time", "overshoot"], per_channel=True)
    for i in range(2):
        per = obdsmc.channel_metrics(res.simulate(i), ["settling_time", "overshoot"])
        for name in ("settling_time", "overshoot"):
            assert np.isfinite(res[f"{name}[moving]"][i]) and np.isnan(res[f"{name}[held]"][i])
            assert same(res[f"{name}[moving]"][i], per[name][0]) and np.isnan(per[name][1])
            assert same(res[name][i], res[f"{name}[moving]"][i])  # the held output is left out of both


def test_one_channel_asked_for_by_name():
    ctl, xd = loop(2, 3, seed=4, named=True)
    res = obdsmc.sweep(ctl, xd, grid={"K": [0.1, 0.2, 0.4]}, metrics=["effort[in 1]", "ise", "ise[o\"1]"])
    assert list(res.metrics) == ["effort[in 1]", "ise", 'ise[o"1]']
    full = obdsmc.sweep(ctl, xd, grid={"K": [0.1, 0.2, 0.4]}, metrics=["ise", "effort"], per_channel=True)
    for name in res.metrics:
        assert all(same(a, b) for a, b in zip(res[name], full[name])), name


def test_the_table_csv_and_argmin_show_the_channel_columns():
    ctl, xd = loop(2, 2, seed=3, named=True)
    res = obdsmc.sweep(ctl, xd, grid={"K": [0.0, 0.1, 0.3], "phi": [0.2, 1.0]}, metrics=["ise", "effort"],
                       per_channel=True)
    cols = ["ise", "ise[out,0]", 'ise[o"1]', "effort", "effort[in 0]", "effort[in 1]"]
    pd = pytest.importorskip("pandas")
    df = res.to_pandas()
    assert list(df.columns) == ["K", "phi", *cols, "diverged", "diverged_at", "failed"]
    for c in cols:
        assert all(same(a, b) for a, b in zip(df[c], res[c].reshape(-1))), c
    text = res.to_csv()
    header = text.splitlines()[0]
    assert header == 'K,phi,ise,"ise[out,0]","ise[o""1]",effort,effort[in 0],effort[in 1],diverged,diverged_at,failed'
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == list(df.columns)
    for j, c in enumerate(rows[0][2:8], start=2):
        assert [float(r[j]) for r in rows[1:]] == res[c].reshape(-1).tolist()
    back = pd.read_csv(io.StringIO(text))
    assert list(back.columns) == list(df.columns)
    for c in cols:
        vals = np.where(res.diverged | res.failed, np.inf, res[c])
        want = np.unravel_index(int(np.argmin(vals)), res.shape)
        assert res.argmin(c) == tuple(int(i) for i in want)


def test_bad_requests_are_refused_by_name():
    ctl, xd = loop(2, 2, seed=5, named=True)
    grid = {"K": [0.1]}
    with pytest.raises(obdsmc.ParameterError, match=r"metrics: unknown metric 'foo' in 'foo\[in 0\]'"):
        obdsmc.sweep(ctl, xd, grid=grid, metrics=["foo[in 0]"])
    with pytest.raises(obdsmc.ParameterError,
                       match=r"metrics: unknown channel in 'ise\[nope\]'; the outputs of 'ise' are "
                             r"'ise\[out,0\]', 'ise\[o\"1\]'"):
        obdsmc.sweep(ctl, xd, grid=grid, metrics=["ise[nope]"])
    # A named input is asked for by its name, not its number; a sliding variable by its number.
    with pytest.raises(obdsmc.ParameterError, match=r"unknown channel in 'effort\[0\]'; the inputs of 'effort'"):
        obdsmc.sweep(ctl, xd, grid=grid, metrics=["effort[0]"])
    with pytest.raises(obdsmc.ParameterError, match=r"the sliding variables of 'in_layer' are 'in_layer\[0\]'"):
        obdsmc.sweep(ctl, xd, grid=grid, metrics=["in_layer[in 0]"])
    with pytest.raises(obdsmc.ParameterError, match=r"unknown channel in 'ise\[out,0'"):
        obdsmc.sweep(ctl, xd, grid=grid, metrics=["ise[out,0"])
    with pytest.raises(obdsmc.ParameterError, match=r"metrics: 'ise\[out,0\]' is listed twice"):
        obdsmc.sweep(ctl, xd, grid=grid, metrics=["ise", "ise[out,0]"], per_channel=True)
    with pytest.raises(obdsmc.ParameterError, match=r"per_channel: must be True or False, got 'yes'"):
        obdsmc.sweep(ctl, xd, grid=grid, per_channel="yes")
    with pytest.raises(obdsmc.ParameterError, match=r"metrics: unknown metric 'ise2'"):
        obdsmc.sweep(ctl, xd, grid=grid, metrics=["ise2"], per_channel=True)
    # Unnamed channels are numbered; a number beyond them is refused.
    ctl1, xd1 = loop(1, 2, seed=6, named=False)
    assert list(obdsmc.sweep(ctl1, xd1, grid=grid, metrics=["ise[1]", "in_layer[0]"]).metrics) == ["ise[1]",
                                                                                                    "in_layer[0]"]
    with pytest.raises(obdsmc.ParameterError, match=r"unknown channel in 'ise\[2\]'; the outputs of 'ise' are "
                                                    r"'ise\[0\]', 'ise\[1\]'$"):
        obdsmc.sweep(ctl1, xd1, grid=grid, metrics=["ise[2]"])
