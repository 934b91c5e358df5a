"""White noise of the loop: standard normal draws (Kolmogorov-Smirnov against scipy, moments), one stream per
signal and seed, and the same bits in sweeps as in simulate."""

import numpy as np
import pytest
from scipy import stats

import obdsmc
from obdsmc.reproduce import REDUCED_OBSERVER_POLES


@pytest.fixture(scope="module")
def reduced():
    m = obdsmc.models.reduced_beam()
    H = obdsmc.observer_gain(m.A, m.C, REDUCED_OBSERVER_POLES)
    ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100])), H, 0.25, 1.0)
    return m, ctl


def measured_noise(m, ctl, steps, seed, level=1.0):
    """v(k) = y(k) - C x(k) of a run held at zero (up to the rounding of C x, far below the noise)."""
    xd = np.zeros((steps + 1, m.A.shape[0]))
    tr = obdsmc.simulate(ctl, xd, noise=level, seed=seed, divergence_bound=1e300)
    assert not tr.diverged
    return (np.asarray(tr.y).reshape(steps, -1) - np.asarray(tr.x) @ np.asarray(m.C).reshape(-1, m.A.shape[0]).T).ravel()


@pytest.mark.parametrize("seed", [0, 1, 12345, 2**64 - 1])
def test_noise_is_standard_normal(reduced, seed):
    m, ctl = reduced
    v = measured_noise(m, ctl, 50_000, seed)
    ks = stats.kstest(v, "norm")
    assert ks.pvalue > 1e-3, ks
    n = v.size
    assert abs(v.mean()) < 5 / np.sqrt(n)
    assert abs(v.var() - 1.0) < 5 * np.sqrt(2 / n)
    assert abs(stats.skew(v)) < 5 * np.sqrt(6 / n)
    assert abs(stats.kurtosis(v)) < 5 * np.sqrt(24 / n)
    # consecutive draws are uncorrelated (pairs of one Box-Muller transform included)
    assert abs(np.corrcoef(v[:-1], v[1:])[0, 1]) < 5 / np.sqrt(n)
    assert abs(np.corrcoef(v[0::2], v[1::2])[0, 1]) < 5 / np.sqrt(n / 2)


def test_level_scales_and_seeds_differ(reduced):
    m, ctl = reduced
    a = measured_noise(m, ctl, 2000, 7)
    b = measured_noise(m, ctl, 2000, 7, level=0.25)
    np.testing.assert_allclose(b, 0.25 * a, rtol=0, atol=1e-12)
    c = measured_noise(m, ctl, 2000, 8)
    assert abs(np.corrcoef(a, c)[0, 1]) < 0.1
    assert stats.ks_2samp(a, c).pvalue > 1e-3


def test_white_noise_sweeps_equal_simulate_bit_for_bit(reduced):
    m, ctl = reduced
    xd = obdsmc.xd_lqr(m, 200)
    seeds = [0, 1, 2, 3, 5, 8, 13, 21, 34, 2**64 - 1]
    res = obdsmc.sweep(ctl, xd, grid={"seed": seeds, "noise": [0.0, 0.02]}, disturbance=0.1, metrics="ise")
    for i in range(len(seeds)):
        for j in range(2):
            tr = res.simulate((i, j))
            want = obdsmc.metrics(tr, ["ise"])["ise"]
            assert np.float64(res["ise"][i, j]).tobytes() == np.float64(want).tobytes(), (i, j)
