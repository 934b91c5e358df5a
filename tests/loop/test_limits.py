"""Work and memory bounded before they start: sizes and delays beyond the core's limits are refused naming the
argument over the limit (and its size), before anything is allocated."""

import tracemalloc

import numpy as np
import pytest

import obdsmc
from obdsmc import _core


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


@pytest.mark.adversarial
def test_huge_sweeps_and_references_are_refused_with_their_size(reduced_parts):
    m, H, ctl, xd = reduced_parts
    msg = quick(obdsmc.sweep, ctl, xd, grid={"K": np.linspace(0, 1, 10**6), "phi": np.linspace(1, 2, 10**6)})
    assert msg.startswith("grid: 1,000,000,000,000 points") and "GiB" in msg
    msg = quick(obdsmc.xd_lqr, m, 10**12)
    assert msg.startswith("steps:") and "GiB" in msg
    huge = np.broadcast_to(xd[:1], (10**10, 2))
    msg = quick(obdsmc.simulate, ctl, huge)
    assert msg.startswith("xd:") and "GiB" in msg


@pytest.mark.adversarial
def test_limits_name_the_argument_over_them(reduced_parts):
    m, H, ctl, _ = reduced_parts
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


def test_the_core_limits_are_exported():
    assert _core.MAX_DELAY == 100_000 and _core.SURFACE_TOL == 1e-12
    assert _core.METRICS[:2] == ("ise", "iae") and len(set(_core.METRICS)) == len(_core.METRICS) == 11
