"""The one design path of ``place_g`` and ``lqsmc``: the canonical route (one input) and the regular route
(any number of inputs), ``route="auto"`` choosing between them by their error estimates, and the accuracy
warning; checked against 50-digit references (tests/mp_reference.py)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import obdsmc

import mp_reference as R
from independent import chain, graded_pair, random_pair, THESIS_A, THESIS_B


def test_single_input_routes_agree_and_auto_keeps_the_regular_bits_it_trusts():
    for design, arg in ((obdsmc.place_g, [0.1, 0.8]), (obdsmc.lqsmc, np.diag([1.0, 10, 100]))):
        gc = design(THESIS_A, THESIS_B, arg, method="canonical")
        gr = design(THESIS_A, THESIS_B, arg, method="regular")
        assert gr.shape == (3,)
        np.testing.assert_allclose(gr, gc, rtol=1e-12)
        # auto: the regular route first, kept where its own estimate is at most 1e-9 (as on this pair).
        np.testing.assert_array_equal(design(THESIS_A, THESIS_B, arg), gr)
    # The regular bits are the closer to the thesis's exact surface of Section 3.5.1, G = [3.42, 0.995, -1.47].
    exact = np.array([3.42, 0.995, -1.47])
    gc, gr = (obdsmc.place_g(THESIS_A, THESIS_B, [0.1, 0.8], method=m) for m in ("canonical", "regular"))
    assert np.max(np.abs(gr - exact)) <= np.max(np.abs(gc - exact))


@pytest.mark.parametrize("kind", ["scaled", "near-uncontrollable"])
@pytest.mark.parametrize("m", [1, 2])
def test_regular_route_error_follows_its_estimate(kind, m):
    rng = np.random.default_rng(7 if kind == "scaled" else 8)
    worst = 0.0
    for n in range(max(2, m + 1), 11, 2):
        A, B = random_pair(rng, n, m)
        if kind == "scaled":
            d = 10.0 ** rng.uniform(-3, 3, n)
            A, B = A * d[None, :] / d[:, None], B / d[:, None]
        else:
            ev, W = np.linalg.eig(A.T)
            real = np.flatnonzero(np.abs(ev.imag) < 1e-12)
            if real.size:
                w = W[:, real[0]].real / np.linalg.norm(W[:, real[0]].real)
                B = B - np.outer(w, w @ B) + 10.0 ** -rng.uniform(2, 6) * np.outer(w, rng.normal(size=m))
        Q = np.eye(n)
        try:
            ref = R.lqsmc(A, B, Q, R.reduced_start(A, B, Q))
        except Exception:
            continue
        try:
            g, est = obdsmc._core.lqsmc(A, B, Q, "regular")
        except obdsmc.RiccatiError:
            # A known limit: on some nearly uncontrollable pairs the reduced Riccati equation in the regular
            # coordinates defeats the solver (it refuses, never returns a wrong P). method="auto" then keeps the
            # canonical route's surface, which must be right to its own (fewer) digits.
            assert m == 1 and kind == "near-uncontrollable"
            ga = obdsmc.lqsmc(A, B, Q)
            assert np.linalg.norm(ga - ref) <= 1e-6 * np.linalg.norm(ref)
            continue
        err = np.linalg.norm(g - ref) / np.linalg.norm(ref)
        worst = max(worst, err / max(est, 1e-15))
        assert err <= 100 * est + 1e-14, (n, err, est)
    assert worst <= 100


def test_accuracy_warning_or_error_when_fewer_than_six_digits():
    # Three modes 1e-6 apart: placing poles far from them takes a surface of size 1e11, whose own rounding moves
    # the poles by about 1e-6 (measured against 50 digits: 2.9e-6).
    A = np.diag([0.5, 0.5 + 1e-6, 0.5 + 2e-6])
    B = np.ones(3)
    with pytest.warns(obdsmc.AccuracyWarning, match="fewer than about 6 digits"):
        G = obdsmc.place_g(A, B, [0.1, 0.2], method="regular")
    assert R.pole_error(R.sliding_poles(A, B[:, None], G[None, :]), np.array([0.1, 0.2])) > 1e-7
    # Poles far from a slow chain's modes: no well-conditioned eigenvector basis exists, an error.
    A, B = chain()
    with pytest.raises(obdsmc.NumericalError, match="no well-conditioned eigenvector basis"):
        obdsmc.place_g(A, B, np.linspace(0.5, 0.9, 15), method="regular")


def test_canonical_route_is_refused_for_several_inputs():
    rng = np.random.default_rng(21)
    A, B = random_pair(rng, 4, 2)
    for call in (lambda: obdsmc.place_g(A, B, [0.1, 0.2], method="canonical"),
                 lambda: obdsmc.lqsmc(A, B, np.eye(4), method="canonical"),
                 lambda: obdsmc.lqsmc_batch(A, B, diagonals=np.ones((2, 4)), method="canonical"),
                 lambda: obdsmc.place_g_batch(A, B, [[0.1, 0.2]], method="canonical")):
        with pytest.raises(obdsmc.ParameterError, match=r"^method: 'canonical' .* single-input route and B has "
                                                        r"m = 2 inputs; use 'regular'"):
            call()
    with pytest.raises(obdsmc.ParameterError, match=r"^method: must be one of 'auto', 'regular', 'canonical'"):
        obdsmc.place_g(A, B, [0.1, 0.2], method=3)


def test_auto_is_never_much_worse_than_the_better_route_on_graded_plants():
    # Against 50-digit references: where the better route keeps 8 digits, the default keeps them to within 10x.
    rng = np.random.default_rng(11)
    for _ in range(8):
        A, B = graded_pair(rng, int(rng.integers(3, 8)))
        Q = np.diag(10.0 ** rng.uniform(-1, 3, A.shape[0]))
        ref = R.lqsmc(A, B, Q, R.reduced_start(A, B, Q))[0]
        err = {}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", obdsmc.AccuracyWarning)
            for method in ("auto", "canonical", "regular"):
                try:
                    err[method] = np.linalg.norm(obdsmc.lqsmc(A, B, Q, method=method) - ref) / np.linalg.norm(ref)
                except obdsmc.ObdsmcError:
                    err[method] = np.inf
        best = min(err["canonical"], err["regular"])
        if best < 1e-8:
            assert err["auto"] <= max(10 * best, 1e-8), err
