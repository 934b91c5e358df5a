"""``OBDSMC_SIMD`` caps the sweep kernel's vector path: every path gives the bits of the widest, and a bad value is
refused by name."""

import numpy as np
import pytest

import obdsmc
from obdsmc import ParameterError


@pytest.fixture(scope="module")
def beam_case():
    m = obdsmc.models.flexible_beam()
    G = obdsmc.lqsmc(m.A, m.B, np.eye(4))
    H = obdsmc.observer_gain(m.A, m.C, [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j])
    ctl = obdsmc.Controller(m, G, H, 0.25, 1.0)
    rng = np.random.default_rng(4)
    grid = {"G": G * (1 + 0.01 * rng.standard_normal((37, 4))), "seed": [0, 1]}
    return ctl, obdsmc.xd_lqr(m, 120), grid


@pytest.mark.parametrize("path", ["avx2", "baseline", "AVX2", " auto ", ""])
def test_every_capped_path_gives_the_same_bits(beam_case, monkeypatch, path):
    ctl, xd, grid = beam_case
    kw = dict(grid=grid, observer_delay=1, noise=1e-4, disturbance=1e-3)
    monkeypatch.delenv("OBDSMC_SIMD", raising=False)
    want = obdsmc.sweep(ctl, xd, **kw)
    monkeypatch.setenv("OBDSMC_SIMD", path)
    got = obdsmc.sweep(ctl, xd, **kw)
    for name in want.metrics:
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)
    np.testing.assert_array_equal(got.diverged_at, want.diverged_at)


def test_a_bad_value_is_refused_by_name(beam_case, monkeypatch):
    ctl, xd, grid = beam_case
    monkeypatch.setenv("OBDSMC_SIMD", "avx1024")
    with pytest.raises(ParameterError, match=r'^OBDSMC_SIMD: must be auto, avx2 or baseline, got "avx1024"'):
        obdsmc.sweep(ctl, xd, grid=grid)
