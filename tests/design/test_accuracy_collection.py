"""The accuracy of the surface designs on a seeded collection, against 50-digit references.

A subset of the collection of benches/accuracy.py (tests/mp_reference.py ``collection``): plain, graded
(``D^-1 A D`` with ``D`` over four decades) and nearly uncontrollable systems of orders 2-8 with one input, and
some with two and three, each designed by ``place_g`` (at its poles) and ``lqsmc`` (at its weight) by every route.
Errors: ``place_g`` the largest relative distance of the sliding motion's eigenvalues (at 50 digits) from the
poles asked; ``lqsmc`` ``||G - G_ref|| / ||G_ref||``. Also the requests that cannot be met in double precision,
which must be refused or warned about, never returned as if they were fine.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import obdsmc

import mp_reference as R

#: The subset: seed 11, every order 2-8 and kind with one input; orders 4 and 7 with two and three.
CASES = R.collection([11], 1, inputs=(1,)) + R.collection([11], 1, orders=range(4, 8, 3), inputs=(2, 3))


@pytest.fixture(scope="module")
def rows() -> list[dict]:
    return [r for c in CASES for r in R.measure(c)]


def _describe(r: dict) -> str:
    errs = ", ".join(f"{k}={v:.1e}" if v is not None else f"{k} raised {r['raised'][k]}" for k, v in r["err"].items())
    return f"{r['design']} seed={r['seed']} n={r['n']} m={r['m']} {r['kind']} j={r['j']}: {errs}"


def test_the_collection_covers_every_kind_order_and_number_of_inputs(rows: list[dict]) -> None:
    assert {(c["kind"], c["n"]) for c in CASES if c["m"] == 1} == {(k, n) for k in R.KINDS for n in range(2, 9)}
    assert {c["m"] for c in CASES} == {1, 2, 3}
    # Every system has its references, and every route a result or a refusal on each.
    assert all(r["ref"] is not None for r in rows), [_describe(r) for r in rows if r["ref"] is None]
    # The graded systems are graded: their states span about four decades.
    graded = [c for c in CASES if c["kind"] == "graded"]
    spread = [np.ptp(np.log10(np.abs(c["B"]).sum(axis=1))) for c in graded]
    assert np.median(spread) > 1.5


def test_accuracy_warning_fires_wherever_the_regular_route_keeps_fewer_than_6_digits(rows: list[dict]) -> None:
    route = "regular"
    silent = [_describe(r) for r in rows if R.silent(r, route)]
    assert not silent, silent
    # The warning is not a blanket one: most designs keep their digits and stay quiet.
    quiet = sum(1 for r in rows if not r["warned"].get(route))
    assert quiet >= 0.8 * len(rows)


def test_regular_route_keeps_g_b_equal_to_identity_on_the_collection() -> None:
    for c in CASES[::3]:
        b = c["B"][:, 0] if c["m"] == 1 else c["B"]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", obdsmc.AccuracyWarning)
            g = np.atleast_2d(obdsmc.place_g(c["A"], b, c["poles"], method="regular"))
        np.testing.assert_allclose(g @ c["B"], np.eye(c["m"]), atol=1e-9)


# --- requests that cannot be met in double precision ----------------------------------------------------------------


@pytest.mark.parametrize("n, m", [(2, 1), (3, 2), (4, 3), (3, 1), (5, 2)])
@pytest.mark.parametrize("size", [1e-20, 1e-30])
@pytest.mark.parametrize("method", ["regular", "auto"])
def test_poles_a_tiny_a_cannot_reach_are_refused_not_returned_with_g_b_off(n: int, m: int, size: float,
                                                                           method: str) -> None:
    # A of size 1e-20 and poles of size 0.5: the surface would need an oblique projector B (G B)^-1 G of norm
    # ~1e20, and G B = I cannot hold in double precision (it came back as G B = -2048 with the poles off).
    rng = np.random.default_rng([n, m, int(-np.log10(size))])
    A = size * rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    poles = np.linspace(-0.5, 0.5, n - m)
    b = B[:, 0] if m == 1 else B
    if method == "auto" and m > 1:
        method = "regular"
    with warnings.catch_warnings():
        warnings.simplefilter("error", obdsmc.AccuracyWarning)
        with pytest.raises(obdsmc.ObdsmcError) as info:
            obdsmc.place_g(A, b, poles, method=method)
    text = str(info.value)
    if n - m == 1 and method == "regular":
        # One pole per input: the placement succeeds and the surface's own check refuses, naming the poles.
        assert isinstance(info.value, obdsmc.PoleError), text
        assert text.startswith("poles: ") and "oblique projector" in text, text


def test_poles_within_reach_of_a_small_a_warn_when_digits_are_lost() -> None:
    # A of size 1e-7 with poles of size 0.5: reachable, but G B = I keeps only some digits; the design warns
    # or keeps 6 digits (its pole error measured at 50 digits).
    for seed in range(6):
        rng = np.random.default_rng([seed, 7])
        A = 1e-7 * rng.normal(size=(3, 3))
        B = rng.normal(size=(3, 1))
        poles = np.array([0.5, -0.4])
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always", obdsmc.AccuracyWarning)
            try:
                g = obdsmc.place_g(A, B[:, 0], poles, method="regular")
            except obdsmc.ObdsmcError:
                continue
        err = R.pole_error(R.sliding_poles(A, B, g[None, :]), poles)
        warned = any(issubclass(x.category, obdsmc.AccuracyWarning) for x in w)
        assert err <= R.SIX_DIGITS or warned, (seed, err)


@pytest.mark.parametrize("n, m", [(2, 1), (3, 1), (4, 2), (5, 3)])
def test_a_near_1e_minus_150_with_b_near_1e150_is_designed_in_scaled_coordinates_or_refused(n: int, m: int) -> None:
    rng = np.random.default_rng([n, m, 150])
    A = 1e-150 * rng.normal(size=(n, n))
    B = 1e150 * rng.normal(size=(n, m))
    b = B[:, 0] if m == 1 else B
    with warnings.catch_warnings():
        warnings.simplefilter("error", obdsmc.AccuracyWarning)
        G = np.atleast_2d(obdsmc.lqsmc(A, b, np.eye(n), method="regular"))
    assert np.all(np.isfinite(G))
    # G B = I, computed without overflow: G ~ 1e-150.
    np.testing.assert_allclose((G * 1e150) @ (B * 1e-150), np.eye(m), atol=1e-10)
    # The sliding motion of the LQ surface (at 50 digits) is stable and of the size of A.
    poles = np.array(R.sliding_poles(A, B, G))
    assert np.all(np.abs(poles) < 10 * np.linalg.norm(A, 2))
    # Poles of size 0.5 are out of reach of an A of size 1e-150: refused, not an escaping NumPy error.
    with pytest.raises(obdsmc.ObdsmcError):
        obdsmc.place_g(A, b, np.linspace(0.1, 0.5, n - m), method="regular")
    if m == 1:
        with pytest.raises(obdsmc.ObdsmcError):
            obdsmc.place_g(A, b, np.linspace(0.1, 0.5, n - m))
