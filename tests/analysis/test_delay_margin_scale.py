"""The delay margin from the frequency response of the delay-free loop (``delay_margin(..., rho=False)``),
against the exact scan of the loop matrix's spectral radius (``rho=True``) wherever both run, and against
NumPy's eigenvalues of the lifted loop matrix beyond the scan's order limit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

import obdsmc
from obdsmc import models

BEAM_OBSERVER_POLES = [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j]
KINDS = ("observer", "input", "computation")


def beam_designs():
    """Section 4.2: the c2d beam (printed damping), the observer of 4.2.1 and the three surfaces."""
    m = models.flexible_beam()
    H = obdsmc.observer_gain(m.A, m.C, BEAM_OBSERVER_POLES)
    return {
        "manual": obdsmc.Controller(m, obdsmc.place_g(m.A, m.B, [0.5, 0.6, 0.7]), H, 0.3, 1.0),
        "lq_identity": obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.eye(4)), H, 0.25, 1.0),
        "lq_diag": obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([7000.0, 250, 1, 1])), H, 0.25, 1.0),
    }


BEAM = beam_designs()


def numpy_unstable_roots(ctl, kind, delay, other=0, plant=None):
    """Roots of the lifted loop on or outside the unit circle, from NumPy's eigenvalues of its matrix."""
    delays = {"observer": dict(observer_delay=delay, input_delay=other),
              "input": dict(observer_delay=other, input_delay=delay),
              "computation": dict(observer_delay=other, computation_delay=delay)}[kind]
    M = obdsmc.loop_matrix(ctl, plant=plant, **delays).matrix
    ev = np.linalg.eigvals(M)
    return int(np.sum(~(np.abs(ev) < 1.0))), float(np.max(np.abs(ev)))


def random_loop(rng, n, m, p, *, gain=1.0):
    """A random ``(n, m, p)`` design: a stable-ish model, the surface ``G = B^T + 0.3 R``, an observer placed on the
    dual, and ``gamma`` spread over (-0.5, 0.9) per channel; ``gain`` scales the model's input matrix (and so the
    loop gain)."""
    A = rng.standard_normal((n, n))
    A *= rng.uniform(0.5, 1.02) / max(abs(np.linalg.eigvals(A)))
    B = gain * rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    G = B.T + 0.3 * rng.standard_normal((m, n))
    H = signal.place_poles(A.T, C.T, np.linspace(0.1, 0.6, n)).gain_matrix.T
    gamma = rng.uniform(-0.5, 0.9, m)
    mdl = obdsmc.Model(A, B if m > 1 else B[:, 0], C if p > 1 else C[0], 0.05)
    return obdsmc.Controller(mdl, G if m > 1 else G[0], H if p > 1 else H[:, 0], 1.0 - gamma, 1.0)


def agree(ctl, kind, max_delay, other=0, plant=None):
    """The frequency margin and the scan over the same delays; returns both."""
    scan = obdsmc.delay_margin(ctl, kind=kind, max_delay=max_delay, other_delay=other, plant=plant, rho=True)
    fast = obdsmc.delay_margin(ctl, kind=kind, max_delay=max_delay, other_delay=other, plant=plant, rho=False)
    assert fast.method == "frequency" and fast.rho is None and scan.method == "scan"
    assert fast.margin == scan.margin, (kind, other, scan.rho)
    assert fast.first_unstable == scan.first_unstable
    for delay, roots, rho in fast.checks:  # every exact confirmation, against NumPy
        want_roots, want_rho = numpy_unstable_roots(ctl, kind, delay, other, plant)
        assert roots == want_roots, (delay, roots, want_roots)
        if rho is not None:
            assert rho == pytest.approx(want_rho, rel=1e-9)
    return fast, scan


CASES = [(m, p, seed) for m in (1, 2, 3) for p in (1, 2, 3) for seed in range(3)]


@pytest.mark.parametrize("m, p, seed", CASES)
@pytest.mark.parametrize("kind", KINDS)
def test_random_loops_match_the_exact_scan(m, p, seed, kind):
    rng = np.random.default_rng([2026, m, p, seed, len(kind)])
    n = int(rng.integers(max(m, p), max(m, p) + 3))
    ctl = random_loop(rng, n, m, p, gain=rng.uniform(0.3, 1.5))
    for other in (0, 2):
        agree(ctl, kind, 24, other)


def test_random_loops_exercise_every_outcome():
    """Across the seeded loops of the test above: unstable without delay, a margin inside the scan, and stable
    over the whole scan all occur (the comparison is not vacuous)."""
    seen = set()
    for m, p, seed in CASES:
        for kind in KINDS:
            rng = np.random.default_rng([2026, m, p, seed, len(kind)])
            n = int(rng.integers(max(m, p), max(m, p) + 3))
            ctl = random_loop(rng, n, m, p, gain=rng.uniform(0.3, 1.5))
            dm = obdsmc.delay_margin(ctl, kind=kind, max_delay=24, rho=False)
            seen.add("unstable" if dm.margin is None else "inside" if dm.first_unstable else "beyond")
    assert seen == {"unstable", "inside", "beyond"}


@pytest.mark.parametrize("name", sorted(BEAM))
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("other", [0, 1, 3])
def test_thesis_beam_designs_match_the_exact_scan(name, kind, other):
    agree(BEAM[name], kind, 12, other)


@pytest.mark.parametrize("name", sorted(BEAM))
def test_thesis_beam_against_a_mismatched_plant(name):
    """Chapter 5's question, the design model against a perturbed true plant of the same order."""
    rng = np.random.default_rng(len(name))
    m = BEAM[name].model
    plant = obdsmc.Model(m.A * (1 + 0.02 * rng.standard_normal(m.A.shape)), m.B * 1.1, m.C, m.Ts)
    for kind in KINDS:
        agree(BEAM[name], kind, 10, 0, plant)


def quiet_loop():
    """A scalar loop with small gains (a = 0.5, observer pole 0.3, gamma = 0.4): |L0(e^{jω})| < 1 everywhere."""
    m = obdsmc.Model([[0.5]], [1.0], [1.0], 0.1)
    return obdsmc.Controller(m, [1.0], [0.2], 0.6, 1.0)


@pytest.mark.parametrize("kind", KINDS)
def test_a_loop_with_gain_below_one_is_stable_for_every_delay(kind):
    ctl = quiet_loop()
    dm = obdsmc.delay_margin(ctl, kind=kind, max_delay=10_000, rho=False)
    assert dm.unbounded and dm.margin == 10_000 and dm.first_unstable is None
    assert dm.crossings.shape == (0, 2)
    assert "stable for every delay" in repr(dm)
    scan = obdsmc.delay_margin(ctl, kind=kind, max_delay=60, rho=True)
    assert np.all(scan.rho < 1) and scan.margin == 60 and scan.unbounded is None
    # the confirmation at 10 000 samples: the structured count, no rho (order 20 003)
    assert dm.checks[-1][:2] == (10_000, 0) and dm.checks[-1][2] is None


def regaining_loop():
    """One channel, a lightly damped oscillator at 2.29 rad/sample and an aggressive layer (gamma = -0.82): unstable
    with one sample of observer delay, stable again with two, unstable from three on (found by a seeded search)."""
    r, w = 0.905, 2.289
    A = r * np.array([[np.cos(w), -np.sin(w)], [np.sin(w), np.cos(w)]])
    m = obdsmc.Model(A, [1.0, 0.0], [0.0, 1.0], 0.1)
    H = obdsmc.observer_gain(m.A, m.C, [-0.214, 0.331])
    return obdsmc.Controller(m, [1.0, 0.3075], H, 1.821, 1.0)  # gamma = 1 - K / phi = -0.821


def test_a_loop_that_regains_and_loses_stability_reports_the_first_loss():
    ctl = regaining_loop()
    scan = obdsmc.delay_margin(ctl, max_delay=40, rho=True)
    unstable = ~(scan.rho < 1)
    assert list(unstable[:4]) == [False, True, False, True] and unstable[3:].all()
    fast = obdsmc.delay_margin(ctl, max_delay=40, rho=False)
    assert fast.margin == scan.margin == 0 and fast.first_unstable == 1
    # the regained delay is predicted too: the margin over delays 2 .. 40 of the same loop, counted from 2
    assert obdsmc.stability(ctl, observer_delay=2).stable
    far = obdsmc.delay_margin(ctl, max_delay=10_000, rho=False)
    assert far.margin == 0 and far.first_unstable == 1


def slow_channel(a, gamma, pole):
    """A first-order channel at a fast rate (``b = 0.001``): a slow layer ``gamma`` and observer ``pole``."""
    return a, 0.001, gamma, pole


SLOW = [slow_channel(0.999, 0.995, 0.99), slow_channel(0.9995, 0.99, 0.995)]  # margins 470 and 170 samples


def slow_loop(channels):
    """Decoupled slow channels (one input and output each): a margin of hundreds of samples."""
    a, b, gamma, pole = (np.array(v) for v in zip(*channels))
    k = len(channels)
    if k == 1:
        m = obdsmc.Model([[a[0]]], [b[0]], [1.0], 0.001)
        return obdsmc.Controller(m, [1.0], [a[0] - pole[0]], 1 - gamma[0], 1.0)
    m = obdsmc.Model(np.diag(a), np.diag(b), np.eye(k), 0.001)
    return obdsmc.Controller(m, np.eye(k), np.diag(a - pole), 1 - gamma, 1.0)


@pytest.mark.parametrize("channels, margin", [([SLOW[0]], 470), ([SLOW[1]], 170), (SLOW, 170)])
def test_a_margin_beyond_the_scan_is_confirmed_against_numpy(channels, margin):
    """Beyond the scan's order limit the confirmations are root counts of the argument principle; NumPy's
    eigenvalues of the lifted matrix (orders 344 to 944) check them, and the critical delay of the crossing
    brackets the margin."""
    ctl = slow_loop(channels)
    dm = obdsmc.delay_margin(ctl, max_delay=10_000)
    assert dm.method == "frequency" and dm.rho is None
    assert dm.margin == margin and dm.first_unstable == margin + 1
    j = dm.first_unstable
    by_delay = {d: (roots, rho) for d, roots, rho in dm.checks}
    assert set(by_delay) == {0, j - 1, j, j + 1}
    for d in (j - 1, j, j + 1):
        assert by_delay[d][1] is None  # counted without the lifted matrix
        assert by_delay[d][0] == numpy_unstable_roots(ctl, "observer", d)[0]
    assert by_delay[j - 1][0] == 0 and by_delay[j][0] > 0
    tau = min(w_theta[1] / w_theta[0] for w_theta in dm.crossings)  # theta_c / omega_c: a root on the circle
    assert j - 1 < tau < j


@pytest.mark.parametrize("kind", KINDS)
def test_the_beam_to_ten_thousand_samples_is_not_refused(kind):
    for ctl in BEAM.values():
        dm = obdsmc.delay_margin(ctl, kind=kind, max_delay=10_000)
        assert dm.method == "frequency"
        assert dm.margin == obdsmc.delay_margin(ctl, kind=kind, max_delay=12, rho=True).margin


def test_the_default_keeps_the_scan_within_its_order_limit():
    ctl = BEAM["lq_diag"]
    dm = obdsmc.delay_margin(ctl, max_delay=8)
    assert dm.method == "scan" and dm.rho.shape == (9,)
    assert obdsmc.delay_margin(ctl, max_delay=147).method == "frequency"  # order 302 > 300


def test_bad_arguments_are_named():
    ctl = BEAM["lq_diag"]
    for bad in ("yes", 1, 0.5):
        with pytest.raises(obdsmc.ParameterError, match=r"^rho: "):
            obdsmc.delay_margin(ctl, rho=bad)  # type: ignore[arg-type]
    with pytest.raises(obdsmc.ParameterError, match=r"^predictor: "):
        obdsmc.delay_margin(ctl, predictor=True, rho=False)
    with pytest.raises(obdsmc.ParameterError, match=r"^max_delay: must be at most 100000"):
        obdsmc.delay_margin(ctl, max_delay=100_001)
    with pytest.raises(obdsmc.ParameterError, match=r"^max_delay: .*at most 146 samples here$"):
        obdsmc.delay_margin(ctl, max_delay=147, rho=True)
