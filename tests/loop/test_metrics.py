"""Settling time and overshoot of a run with several outputs when some outputs' references step and others are
held: the rule of rust/sim/metrics.rs (an output steps when ``|r_l(N) - r_l(0)|`` exceeds ``STEP_THRESHOLD`` of the
largest output step) against a NumPy transcription, the held channels NaN in ``channel_metrics`` (whose channels
add up to the totals), and sweeps bit for bit against simulate + metrics."""

import numpy as np
import pytest

import obdsmc
from obdsmc.reproduce import mimo as rm

from numerics import random_loop, user_shapes


CHANNELS = [(m, p) for m in (1, 2, 3) for p in (1, 2, 3)]


def numpy_settle_and_overshoot(y, r, Ts, threshold=0.02):
    """settling_time and overshoot from their definitions: ``y`` (N, p) measured, ``r`` (N + 1, p) desired."""
    N = y.shape[0]
    delta = r[-1] - r[0]
    stepping = (np.abs(delta) > 0) & (np.abs(delta) > threshold * np.abs(delta).max())
    last = -1
    worst = -np.inf
    for l in np.flatnonzero(stepping):
        outside = np.flatnonzero(np.abs(y[:, l] - r[-1, l]) > 0.02 * abs(delta[l]))
        if outside.size:
            last = max(last, int(outside[-1]))
        worst = max(worst, max(0.0, float(np.max(np.sign(delta[l]) * (y[:, l] - r[-1, l])))) / abs(delta[l]))
    settling = 0.0 if last < 0 else (np.inf if last == N - 1 else (last + 1) * Ts)
    return settling, worst, stepping


def case(m, p, steps_to, *, seed=0, N=60):
    """A random (4, m, p) loop (the first draw from ``seed`` on whose hand-made surface keeps the loop stable)
    and desired states whose outputs ramp to ``steps_to`` (one value per output)."""
    for attempt in range(50):
        rng = np.random.default_rng(1000 * attempt + seed + 10 * m + p)
        n = 4
        A, B, C, G, H = random_loop(rng, n, m, p)
        model = obdsmc.Model(A, *user_shapes(B, C), 0.05)
        ctl = obdsmc.Controller(model, G if m > 1 else G[0], H if p > 1 else H[:, 0], 0.3, 1.0)
        if obdsmc.stability(ctl).rho < 0.97:
            break
    target = np.linalg.pinv(C) @ np.asarray(steps_to, dtype=float)  # C target = steps_to
    ramp = np.minimum(np.arange(N + 1) / 15, 1.0)
    return ctl, np.outer(ramp, target), rng.standard_normal(n)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("m, p", CHANNELS)
def test_held_outputs_are_left_out_of_settling_and_overshoot(m, p):
    steps_to = [1.0, 7.6e-6, -2.0][:p] if p != 2 else [7.6e-6, -1.5]
    ctl, xd, x0 = case(m, p, steps_to)
    tr = obdsmc.simulate(ctl, xd, x0=x0, noise=0.002, seed=4)
    assert not tr.diverged
    got = obdsmc.metrics(tr, ["settling_time", "overshoot"])
    r = xd @ ctl.model.C2.T
    settling, over, stepping = numpy_settle_and_overshoot(np.asarray(tr.y).reshape(len(tr.t), -1), r, ctl.model.Ts)
    assert obdsmc.stepping_outputs(tr).tolist() == stepping.tolist()
    assert stepping.tolist() == [abs(s) > 1e-3 for s in steps_to]
    assert got["settling_time"] == settling
    assert got["overshoot"] == pytest.approx(over, rel=1e-12, abs=0)
    per = obdsmc.channel_metrics(tr, ["settling_time", "overshoot"])
    for l in range(p):
        if stepping[l]:
            assert np.isfinite(per["overshoot"][l]) and not np.isnan(per["settling_time"][l])
        else:
            assert np.isnan(per["overshoot"][l]) and np.isnan(per["settling_time"][l])
    # The run's numbers are the last settling and the largest overshoot of the stepping channels.
    assert got["settling_time"] == np.max(per["settling_time"][stepping])
    assert got["overshoot"] == pytest.approx(np.max(per["overshoot"][stepping]), rel=1e-12)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("second, steps", [(0.019, False), (0.021, True), (-0.03, True), (0.0, False)])
def test_the_threshold_is_two_percent_of_the_largest_step(second, steps):
    ctl, xd, x0 = case(2, 2, [1.0, second])
    tr = obdsmc.simulate(ctl, xd, x0=x0)
    assert obdsmc.STEP_THRESHOLD == 0.02
    assert obdsmc.stepping_outputs(tr).tolist() == [True, steps]
    settling, over, _ = numpy_settle_and_overshoot(tr.y, xd @ ctl.model.C2.T, ctl.model.Ts)
    got = obdsmc.metrics(tr, ["settling_time", "overshoot"])
    assert got["settling_time"] == settling and got["overshoot"] == pytest.approx(over, rel=1e-12, abs=0)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_quadruple_tank_step_in_one_sensor():
    """A step in sensor 1 with sensor 2 held: sensor 2's desired output ends 4e-5 V from where it started. Read
    as a step, that drift gave an overshoot of 625 and a run that never settled; it is no step."""
    model, ctls = rm.quadruple_tank_designs()
    ctl = list(ctls.values())[0]
    xd = rm.step_xd(model, 0)
    tr = obdsmc.simulate(ctl, xd, x0=[0.0, 0.0, 1.0, 1.0])
    r = xd @ model.C2.T
    assert abs(r[-1, 1] - r[0, 1]) < 1e-4 and obdsmc.stepping_outputs(tr).tolist() == [True, False]
    got = obdsmc.metrics(tr)
    per = obdsmc.channel_metrics(tr, ["settling_time", "overshoot"])
    assert got["settling_time"] == per["settling_time"][0] < 0.5 * len(tr.t) * model.Ts
    assert got["overshoot"] == per["overshoot"][0] < 2
    assert np.isnan(per["settling_time"][1]) and np.isnan(per["overshoot"][1])
    settling, over, _ = numpy_settle_and_overshoot(tr.y, r, model.Ts)
    assert got["settling_time"] == settling and got["overshoot"] == pytest.approx(over, rel=1e-12)
    # The sweep computes the same on the fly, and argmin reads it.
    res = obdsmc.sweep(ctl, xd, grid={"K": [0.1, 0.25, 0.5]}, x0=[0.0, 0.0, 1.0, 1.0],
                       metrics=["settling_time", "overshoot"])
    for i in range(3):
        again = obdsmc.metrics(res.simulate(i), ["settling_time", "overshoot"])
        assert again == {k: res[k][i] for k in again}
    assert res["overshoot"].max() < 2 and np.isfinite(res["settling_time"]).all()
    assert res.argmin("overshoot") == (int(np.argmin(res["overshoot"])),)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("m, p", [(2, 2), (3, 2), (1, 3), (2, 3)])
def test_sweeps_with_held_outputs_equal_simulate_and_metrics(m, p):
    steps_to = [1.0, 3e-5, -0.5][:p]
    ctl, xd, x0 = case(m, p, steps_to, seed=7)
    res = obdsmc.sweep(ctl, xd, grid={"K": [0.1, 0.3], "seed": [1, 2]}, x0=x0, noise=0.003,
                       metrics=["settling_time", "overshoot", "ise"])
    for idx in np.ndindex(*res.shape):
        got = obdsmc.metrics(res.simulate(idx), ["settling_time", "overshoot", "ise"])
        assert got == {k: res[k][idx] for k in got}, idx


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_one_output_keeps_any_nonzero_step():
    """One output: a step of any size is a step (the threshold is relative to the largest step, itself)."""
    ctl, xd, x0 = case(1, 1, [1e-7])
    tr = obdsmc.simulate(ctl, xd, x0=x0)
    assert obdsmc.stepping_outputs(tr).tolist() == [True]
    settling, over, _ = numpy_settle_and_overshoot(tr.y[:, None], (xd @ ctl.model.C2.T), ctl.model.Ts)
    got = obdsmc.metrics(tr, ["settling_time", "overshoot"])
    assert got["settling_time"] == settling and got["overshoot"] == pytest.approx(over, rel=1e-12)
    with pytest.raises(obdsmc.ParameterError, match="needs a reference with a step"):
        obdsmc.metrics(obdsmc.simulate(ctl, np.zeros_like(xd)), ["overshoot"])


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("m, p", [(1, 2), (2, 2), (3, 2), (1, 3), (2, 3), (3, 3)])
def test_settling_of_recorded_outputs_that_settle(m, p):
    """Measured outputs made by hand (``dataclasses.replace`` of a run): each stepping output rings down into
    its band at its own sample, the held output wanders ±0.01 to the end (outside the band of its 1e-5 drift,
    which read as a step would make the run unsettled and its overshoot a thousand)."""
    import dataclasses

    steps_to = [1.0, 1e-5, -2.0][:p]
    ctl, xd, x0 = case(m, p, steps_to, N=120)
    tr = obdsmc.simulate(ctl, xd, x0=x0)
    r = xd @ ctl.model.C2.T
    k = np.arange(len(tr.t))[:, None]
    decay = np.array([8.0, 1.0, 15.0][:p])
    y = r[:-1] + 0.3 * np.abs(r[-1] - r[0]) * np.exp(-k / decay) * np.cos(0.4 * k)
    y[:, 1] = r[:-1, 1] + 0.01 * np.sin(0.7 * k[:, 0])
    hand = dataclasses.replace(tr, y=y)
    got = obdsmc.metrics(hand, ["settling_time", "overshoot"])
    settling, over, stepping = numpy_settle_and_overshoot(y, r, ctl.model.Ts)
    assert stepping.tolist() == [True, False, True][:p]
    assert np.isfinite(got["settling_time"]) and 0 < got["settling_time"] == settling
    assert 0 < got["overshoot"] < 1 and got["overshoot"] == pytest.approx(over, rel=1e-12)
    per = obdsmc.channel_metrics(hand, ["settling_time", "overshoot"])
    assert np.isnan(per["settling_time"][1]) and np.isnan(per["overshoot"][1])
    assert got["settling_time"] == np.nanmax(per["settling_time"])


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_channel_metrics_add_up_to_the_totals():
    rng = np.random.default_rng(4)
    A, B, C, G, H = random_loop(rng, 4, 2, 3)
    ctl = obdsmc.Controller(obdsmc.Model(A, *user_shapes(B, C), 0.05), G, H, [0.1, 0.2], [0.5, 0.8])
    xd = np.outer(np.minimum(np.arange(101) / 20, 1), rng.standard_normal(4))
    tr = obdsmc.simulate(ctl, xd, noise=0.01, seed=1)
    total = obdsmc.metrics(tr, ["ise", "iae", "effort", "max_abs_u", "max_abs_e", "in_layer"])
    per = obdsmc.channel_metrics(tr, ["ise", "iae", "effort", "max_abs_u", "max_abs_e"])
    assert per["ise"].shape == (3,) and per["effort"].shape == (2,)
    for name in ("ise", "iae", "effort"):
        assert per[name].sum() == pytest.approx(total[name], rel=1e-12)
    for name in ("max_abs_u", "max_abs_e"):
        assert per[name].max() == total[name]
    e = tr.y - tr.y_desired
    np.testing.assert_allclose(per["ise"], (e ** 2).sum(axis=0), rtol=1e-12)
    s_in = np.all(np.abs(tr.s) <= np.array([0.5, 0.8]), axis=1)
    assert total["in_layer"] == pytest.approx(s_in.mean())
