"""The design for several inputs: surfaces on the orthogonal regular form for m >= 1 inputs, observers for p >= 1.

Checked three ways: against independent NumPy/SciPy implementations (scipy.signal.place_poles and
scipy.linalg.solve_discrete_are on the reduced problem), against 50-digit mpmath references
(tests/mp_reference.py), and by properties (optimality, Theorem 1, normalisation) on random systems.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy import linalg, signal

import mp_reference as R
import obdsmc

A3 = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]])
B3 = np.array([1.0, 2, 3])


def random_pair(rng, n, m):
    return rng.normal(size=(n, n)) / np.sqrt(n), rng.normal(size=(n, m))


def numpy_regular(B):
    """An orthogonal T with T B = [0; B2], by NumPy's complete QR (independent of the core's Householder)."""
    n, m = B.shape
    Q, _ = np.linalg.qr(B, mode="complete")
    T = np.roll(Q.T, -m, axis=0)
    return T, (T @ B)[n - m:]


def sliding_gain(B, G):
    """M = S2^-1 S1 of a surface G (m x n) on NumPy's regular form (any orthogonal T with T B = [0; B2] gives
    the same sliding motion up to an orthogonal change of z1)."""
    n, m = B.shape
    T, _ = numpy_regular(B)
    S = G @ T.T
    return T, np.linalg.solve(S[:, n - m:], S[:, :n - m])


def chain(N=8, Ts=0.01):
    n = 2 * N
    K = np.diag(np.r_[2.0 * np.ones(N - 1), 1.0]) - np.diag(np.ones(N - 1), 1) - np.diag(np.ones(N - 1), -1)
    Ac = np.zeros((n, n))
    Ac[:N, N:] = np.eye(N)
    Ac[N:, :N] = -K
    Bc = np.zeros((n, 1))
    Bc[N, 0] = 1.0
    return obdsmc.c2d(Ac, Bc, Ts)


# --- one input: the regular route's surface ---------------------------------------------------------------

def test_single_input_routes_agree_and_auto_keeps_the_regular_bits_it_trusts():
    for design, arg in ((obdsmc.place_g, [0.1, 0.8]), (obdsmc.lqsmc, np.diag([1.0, 10, 100]))):
        gc = design(A3, B3, arg, method="canonical")
        gr = design(A3, B3, arg, method="regular")
        assert gr.shape == (3,)
        np.testing.assert_allclose(gr, gc, rtol=1e-12)
        # auto: the regular route first, kept where its own estimate is at most 1e-9 (as on this pair).
        np.testing.assert_array_equal(design(A3, B3, arg), gr)
    # The regular bits are the closer to the thesis's exact surface of Section 3.5.1, G = [3.42, 0.995, -1.47].
    exact = np.array([3.42, 0.995, -1.47])
    gc, gr = (obdsmc.place_g(A3, B3, [0.1, 0.8], method=m) for m in ("canonical", "regular"))
    assert np.max(np.abs(gr - exact)) <= np.max(np.abs(gc - exact))


def test_beam_with_spread_weights_is_accurate_on_the_regular_route():
    """The issue's beam example: weights over 1e-1 ... 1e3 cost the canonical route digits, not the regular one."""
    beam = obdsmc.models.flexible_beam()
    B = np.asarray(beam.B, float).reshape(-1, 1)
    rng = np.random.default_rng(4)
    worst_c = worst_r = 0.0
    for _ in range(4):
        Q = np.diag(10.0 ** rng.uniform(-1, 3, 4))
        ref = R.lqsmc(beam.A, B, Q, R.reduced_start(beam.A, B, Q))[0]
        gr = obdsmc.lqsmc(beam.A, B, Q, method="regular")
        gc = obdsmc.lqsmc(beam.A, B, Q, method="canonical")
        worst_r = max(worst_r, np.linalg.norm(gr - ref) / np.linalg.norm(ref))
        worst_c = max(worst_c, np.linalg.norm(gc - ref) / np.linalg.norm(ref))
        ga = obdsmc.lqsmc(beam.A, B, Q)  # auto
        assert np.linalg.norm(ga - ref) <= 1e-12 * np.linalg.norm(ref)
    assert worst_r < 1e-12
    assert worst_r < worst_c  # the canonical route's loss is real (measured, about 1e-8 here)


def test_eight_mass_chain_succeeds_and_places_accurately():
    A, B = chain()
    with pytest.raises(obdsmc.NotControllableError, match="κ₁\\(T\\)"):
        obdsmc.lqsmc(A, B, np.eye(16), method="canonical")
    G = obdsmc.lqsmc(A, B, np.eye(16))  # auto falls to the regular route
    ref = R.lqsmc(A, B, np.eye(16), R.reduced_start(A, B, np.eye(16)))[0]
    assert np.linalg.norm(G - ref) <= 1e-12 * np.linalg.norm(ref)
    poles = np.array(R.sliding_poles(A, B, ref[None, :]))
    Gp = obdsmc.place_g(A, B, poles)
    assert R.pole_error(R.sliding_poles(A, B, Gp[None, :]), poles) < 1e-12


# --- several inputs: against SciPy, and optimality ----------------------------------------------------------

@pytest.mark.parametrize("seed", range(12))
def test_multi_input_place_g_against_scipy_place_poles(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 9))
    m = int(rng.integers(2, min(n, 4)))
    A, B = random_pair(rng, n, m)
    k = n - m
    poles = np.sort(rng.uniform(-0.8, 0.9, k)).astype(complex)
    if k >= 3:
        poles[0], poles[1] = 0.2 + 0.5j, 0.2 - 0.5j
    G = obdsmc.place_g(A, B, poles)
    assert G.shape == (m, n)
    np.testing.assert_allclose(G @ B, np.eye(m), atol=1e-12)
    T, M = sliding_gain(B, G)
    Az = T @ A @ T.T
    A11, A12 = Az[:k, :k], Az[:k, k:]
    acl = A11 - A12 @ M
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(acl)), np.sort_complex(poles), atol=1e-9)
    # Eigenvector conditioning: no worse than scipy's (YT, the default) by a factor of 10.
    def cond(acl_):
        _, X = np.linalg.eig(acl_)
        return np.linalg.cond(X / np.linalg.norm(X, axis=0))
    rank = np.linalg.matrix_rank(A12)
    if rank == k or np.all(np.bincount(np.unique(poles, return_inverse=True)[1]) <= rank):
        K = signal.place_poles(A11, A12, poles).gain_matrix
        assert cond(acl) <= 10 * cond(A11 - A12 @ K) + 1e-9


@pytest.mark.parametrize("seed", range(10))
def test_multi_input_lqsmc_against_scipy_on_the_reduced_problem(seed):
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(3, 9))
    m = int(rng.integers(2, n))
    A, B = random_pair(rng, n, m)
    Q = np.diag(10.0 ** rng.uniform(-1, 2, n))
    G = obdsmc.lqsmc(A, B, Q)
    # Independent: NumPy's QR, SciPy's DARE with the cross term removed.
    T, B2 = numpy_regular(B)
    k = n - m
    Az, Qz = T @ A @ T.T, T @ Q @ T.T
    A11, A12 = Az[:k, :k], Az[:k, k:]
    L = np.linalg.solve(Qz[k:, k:], Qz[:k, k:].T)
    Ah, Qh = A11 - A12 @ L, Qz[:k, :k] - Qz[:k, k:] @ L
    P = linalg.solve_discrete_are(Ah, A12, (Qh + Qh.T) / 2, Qz[k:, k:])
    M = np.linalg.solve(Qz[k:, k:] + A12.T @ P @ A12, A12.T @ P @ Ah) + L
    ref = np.linalg.solve(B2, np.hstack([M, np.eye(m)]) @ T)
    np.testing.assert_allclose(G, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def sliding_cost(A, B, Q, M):
    """trace of P with P = Acl' P Acl + [I; -M]' Qz [I; -M]: the cost summed over unit initial conditions."""
    n, m = B.shape
    k = n - m
    T, _ = numpy_regular(B)
    Az, Qz = T @ A @ T.T, T @ Q @ T.T
    acl = Az[:k, :k] - Az[:k, k:] @ M
    E = np.vstack([np.eye(k), -M])
    return float(np.trace(linalg.solve_discrete_lyapunov(acl.T, E.T @ Qz @ E)))


@pytest.mark.parametrize("seed", range(6))
def test_lqsmc_no_nearby_surface_costs_less(seed):
    rng = np.random.default_rng(200 + seed)
    n, m = int(rng.integers(3, 8)), 2
    A, B = random_pair(rng, n, m)
    Q = np.diag(10.0 ** rng.uniform(-1, 1, n))
    G = obdsmc.lqsmc(A, B, Q)
    _, M = sliding_gain(B, G)
    J = sliding_cost(A, B, Q, M)
    for _ in range(20):
        D = rng.normal(size=M.shape)
        Mp = M + 1e-3 * D / np.linalg.norm(D) * (1 + np.linalg.norm(M))
        # A perturbed M is the surface B2^-1 [M' I] T, still with G B = I.
        assert sliding_cost(A, B, Q, Mp) >= J * (1 - 1e-12)


# --- Theorem 1, Conditions 1-2 for m > 1 --------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(6))
def test_theorem1_generalised_on_characteristic_polynomials(seed):
    rng = np.random.default_rng(300 + seed)
    n, m = int(rng.integers(3, 8)), 2
    A, B = random_pair(rng, n, m)
    poles = np.linspace(-0.5, 0.6, n - m)
    G = obdsmc.place_g(A, B, poles)
    gam = np.array([0.3, -0.4])
    Aeq = obdsmc.equivalent_matrix(A, B, G, gam)
    As = obdsmc.sliding_matrix(A, B, G)
    # Independently: A_eq = A - B (G B)^-1 (G A - Gamma G), A_s = A - B (G B)^-1 G A.
    GB = G @ B
    np.testing.assert_allclose(Aeq, A - B @ np.linalg.solve(GB, G @ A - np.diag(gam) @ G), atol=1e-12)
    np.testing.assert_allclose(As, A - B @ np.linalg.solve(GB, G @ A), atol=1e-12)
    np.testing.assert_allclose(np.poly(Aeq), np.poly(np.r_[poles, gam]), atol=1e-9)
    r = obdsmc.design_report(A, B, G, K=[0.7, 1.4], phi=1.0)
    np.testing.assert_allclose(r.gamma, [0.3, -0.4])
    assert r.theorem1_holds and r.condition1 and r.condition2
    assert np.max(np.abs(r.As_zero_eigenvalue)) < 1e-8
    assert abs(r.condition1_radius - np.max(np.abs(poles))) < 1e-8
    r = obdsmc.design_report(A, B, G, gamma=[0.3, 1.5])  # |gamma_2| > 1: Condition 2 fails, 1 holds
    assert r.condition1 and not r.condition2


@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 7), m=st.integers(1, 3), seed=st.integers(0, 2**32 - 1))
def test_properties_on_random_systems(n, m, seed):
    assume(m < n)
    rng = np.random.default_rng(seed)
    A, B = random_pair(rng, n, m)
    poles = np.sort(rng.uniform(-0.9, 0.9, n - m))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        G = obdsmc.place_g(A, B, poles)
        Gq = obdsmc.lqsmc(A, B, np.eye(n))
    assume(not caught)  # a design that warns keeps fewer digits than the tolerances below
    G2, Gq2 = np.atleast_2d(G), np.atleast_2d(Gq)
    np.testing.assert_allclose(G2 @ B, np.eye(m), atol=1e-9)
    np.testing.assert_allclose(Gq2 @ B, np.eye(m), atol=1e-9)
    r = obdsmc.design_report(A, B, G, gamma=0.5)
    assert r.theorem1_holds
    ev = np.sort(np.abs(np.linalg.eigvals(obdsmc.sliding_matrix(A, B, G))))
    assert np.max(ev[:m]) < 1e-6 * (1 + np.linalg.norm(A))
    assert obdsmc.design_report(A, B, Gq, gamma=0.5).condition1_radius < 1


# --- accuracy against 50 digits on hard random systems ------------------------------------------------------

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


# --- observers ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(6))
def test_multi_output_observer_against_scipy(seed):
    rng = np.random.default_rng(400 + seed)
    n, p = int(rng.integers(3, 8)), 2
    A = rng.normal(size=(n, n)) / np.sqrt(n)
    C = rng.normal(size=(p, n))
    poles = np.linspace(-0.4, 0.5, n).astype(complex)
    poles[0], poles[1] = 0.1 + 0.3j, 0.1 - 0.3j
    H = obdsmc.observer_gain(A, C, poles)
    assert H.shape == (n, p)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A - H @ C)), np.sort_complex(poles), atol=1e-9)
    Hs = signal.place_poles(A.T, C.T, poles).gain_matrix.T
    assert np.all(np.isfinite(Hs))
    Qn, Rn = np.eye(n), np.diag([0.5, 2.0])
    Hk = obdsmc.kalman_gain(A, C, Qn, Rn)
    P = linalg.solve_discrete_are(A.T, C.T, Qn, Rn)
    np.testing.assert_allclose(Hk, A @ P @ C.T @ np.linalg.inv(C @ P @ C.T + Rn), rtol=1e-8, atol=1e-10)
    assert obdsmc.kalman_gain(A, C[0], Qn, 0.5).shape == (n,)
    assert obdsmc.observer_gain(A, C[0], poles).shape == (n,)


# --- batches ------------------------------------------------------------------------------------------------

def test_multi_input_batches_equal_single_designs():
    rng = np.random.default_rng(5)
    A, B = random_pair(rng, 5, 2)
    diags = 10.0 ** rng.uniform(-1, 1, (4, 5))
    G = obdsmc.lqsmc_batch(A, B, diagonals=diags)
    assert G.shape == (4, 2, 5)
    for i in range(4):
        np.testing.assert_array_equal(G[i], obdsmc.lqsmc(A, B, np.diag(diags[i])))
    P = np.array([[0.1, 0.2, 0.3], [0.1 + 0.2j, 0.1 - 0.2j, 0.5]])
    Gp = obdsmc.place_g_batch(A, B, P)
    assert Gp.shape == (2, 2, 5)
    for i in range(2):
        np.testing.assert_array_equal(Gp[i], obdsmc.place_g(A, B, P[i]))
    with pytest.raises(obdsmc.BatchDesignError, match="row 1"):
        obdsmc.place_g_batch(A, B, [[0.1, 0.2, 0.3], [0.1, 0.2, 0.3 + 1j]])


# --- errors -------------------------------------------------------------------------------------------------

def test_errors_for_bad_multi_input_data():
    A = np.diag([0.5, 0.9, 0.7, 0.2])
    B = np.array([[1.0, 0], [0, 1], [0, 0], [1, 1]])  # the mode 0.7 (third state) is unreachable
    with pytest.raises(obdsmc.NotControllableError, match=r"λ = 0\.700000.*left eigenvector v = \[0\.0000, 0\.0000, 1\.0000, 0\.0000\]"):
        obdsmc.place_g(A, B, [0.1, 0.2])
    with pytest.raises(obdsmc.NotControllableError, match=r"PBH measure"):
        obdsmc.lqsmc(A, B, np.eye(4))
    A = np.arange(16.0).reshape(4, 4) / 10 + np.eye(4)
    B = np.array([[1.0, 0], [0, 1], [0, 0], [1, 0]])
    with pytest.raises(obdsmc.PoleError, match=r"needs n - m = 2 poles for n = 4 states and m = 2 inputs.*got 3"):
        obdsmc.place_g(A, B, [0.1, 0.2, 0.3])
    with pytest.raises(obdsmc.ParameterError, match=r"^B: has rank 1 < 2"):
        obdsmc.lqsmc(A, np.c_[B[:, 0], 2 * B[:, 0]], np.eye(4))
    with pytest.raises(obdsmc.ShapeError, match=r"^G: must be 2x4"):
        obdsmc.sliding_matrix(A, B, np.ones((3, 4)))
    with pytest.raises(obdsmc.SurfaceError, match=r"G B \(2x2\) is singular"):
        obdsmc.equivalent_matrix(A, B, np.array([[1.0, 0, 0, 0], [2.0, 0, 0, 0]]), 0.5)
    with pytest.raises(obdsmc.ShapeError, match=r"^gamma: must be a scalar or have one entry per input \(m = 2\)"):
        obdsmc.equivalent_matrix(A, B, obdsmc.place_g(A, B, [0.1, 0.2]), [0.1, 0.2, 0.3])
    with pytest.raises(obdsmc.ShapeError, match=r"more than the n = 2 states"):
        obdsmc.place_g(np.eye(2), np.eye(2, 3), [])
    with pytest.raises(obdsmc.ParameterError, match=r"^method: must be one of"):
        obdsmc.lqsmc(A, B, np.eye(4), method="qr")
    # A pole repeated more than rank(A12) times cannot be placed with independent eigenvectors.
    A6 = np.diag(np.arange(1.0, 7.0)) / 10 + np.diag(np.ones(5), 1)
    B6 = np.zeros((6, 2))
    B6[5, 0] = B6[2, 1] = 1.0
    with pytest.raises(obdsmc.PoleError, match=r"repeated 3 times, more than rank\(A₁₂\)"):
        obdsmc.place_g(A6, B6, [0.3, 0.3, 0.3, 0.1])


def test_unobservable_mode_is_named_for_several_outputs():
    A = np.diag([0.5, 0.9, 0.7])
    C = np.array([[1.0, 0, 0], [0, 1, 0]])
    with pytest.raises(obdsmc.NotObservableError, match=r"λ = 0\.700000 of A is unseen"):
        obdsmc.observer_gain(A, C, [0.1, 0.2, 0.3])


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


def test_regular_form_identities():
    rng = np.random.default_rng(9)
    A, B = random_pair(rng, 5, 2)
    f = obdsmc.regular_form(A, B)
    np.testing.assert_allclose(f.T @ f.T.T, np.eye(5), atol=1e-14)
    np.testing.assert_allclose(f.T @ B, np.vstack([np.zeros((3, 2)), f.B2]), atol=1e-14)
    np.testing.assert_allclose(f.A, f.T @ A @ f.T.T, atol=1e-14)
    assert f.A11.shape == (3, 3) and f.A12.shape == (3, 2) and f.pbh > 0


def test_single_input_repeated_poles_use_ackermann_on_the_regular_form():
    # A repeated pole has one eigenvector with one input (a Jordan block): the regular route uses Ackermann's
    # formula on (A11, a12) there, the same surface as the canonical route's.
    gr = obdsmc.place_g(A3, B3, [0.3, 0.3], method="regular")
    np.testing.assert_allclose(gr, obdsmc.place_g(A3, B3, [0.3, 0.3], method="canonical"), rtol=1e-10)
    np.testing.assert_allclose(np.poly(obdsmc.equivalent_matrix(A3, B3, gr, 0.5)), np.poly([0.3, 0.3, 0.5]),
                               atol=1e-10)


# --- one design path: the route as a strategy ----------------------------------------------------------------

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


def graded_pair(rng, n, decades=4.0):
    """A random single-input pair with graded state scales ``D^-1 A D``, ``D`` over ``decades`` decades."""
    A, B = random_pair(rng, n, 1)
    d = 10.0 ** np.linspace(-decades / 2, decades / 2, n)
    return A * d[None, :] / d[:, None], B / d[:, None]


@pytest.mark.parametrize("seed", range(4))
def test_auto_rows_of_a_batch_equal_the_single_auto_design_bit_for_bit(seed):
    # Weights over six decades on graded single-input plants: rows take different routes (the canonical one
    # where its estimate is small, the regular one where it is smaller), each as the single call does.
    rng = np.random.default_rng(300 + seed)
    A, B = graded_pair(rng, int(rng.integers(3, 8)))
    n = A.shape[0]
    diags = 10.0 ** rng.uniform(-2, 4, (24, n))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", obdsmc.AccuracyWarning)
        G = obdsmc.lqsmc_batch(A, B, diagonals=diags, on_error="nan")
        for i in range(len(diags)):
            if np.all(np.isfinite(G[i])):
                np.testing.assert_array_equal(G[i], obdsmc.lqsmc(A, B, np.diag(diags[i])))
        P = np.sort(rng.uniform(-0.9, 0.9, (24, n - 1)), axis=1).astype(complex)
        Gp = obdsmc.place_g_batch(A, B, P, on_error="nan")
        for i in range(len(P)):
            if np.all(np.isfinite(Gp[i])):
                np.testing.assert_array_equal(Gp[i], obdsmc.place_g(A, B, P[i]))
        # and the auto surface is one of the two routes' surfaces, bit for bit
        for i in range(0, len(diags), 6):
            ga = obdsmc.lqsmc(A, B, np.diag(diags[i]))
            routes = []
            for method in ("canonical", "regular"):
                try:
                    routes.append(obdsmc.lqsmc(A, B, np.diag(diags[i]), method=method))
                except obdsmc.ObdsmcError:
                    pass
            assert any(np.array_equal(ga, g) for g in routes)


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


def test_observer_messages_name_c_and_its_outputs():
    A = np.diag([0.5, 0.6, 0.7]) + np.diag([1.0, 1.0], 1)
    C = np.array([[1.0, 0, 0], [0, 0, 1]])
    with pytest.raises(obdsmc.PoleError, match=r"repeated 3 times, more than the p = 2 outputs \(rows of C\)") as e:
        obdsmc.observer_gain(A, C, [0.3, 0.3, 0.3])
    assert "input" not in str(e.value)
    with pytest.raises(obdsmc.ShapeError, match=r"^C: has p = 4 rows \(outputs\), more than the n = 3 states"):
        obdsmc.observer_gain(A, np.eye(4, 3), [0.1, 0.2, 0.3])
    # A tiny but valid C: no warning (the gain is exact up to its power-of-two scale), no "nan".
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for scale in (1e-200, 1.0, 1e200):
            H = obdsmc.observer_gain(A, C * scale, [0.1, 0.2, 0.3])
            ev = np.sort(np.linalg.eigvals(A - H @ (C * scale)).real)
            np.testing.assert_allclose(ev, [0.1, 0.2, 0.3], atol=1e-9)


def test_kalman_gain_takes_a_scalar_rn_for_several_outputs():
    A = np.array([[1.0, 0.1, 0], [0, 1, 0.1], [0, 0, 0.9]])
    C = np.array([[1.0, 0, 0], [0, 0, 1]])
    H = obdsmc.kalman_gain(A, C, np.eye(3), 0.5)
    np.testing.assert_array_equal(H, obdsmc.kalman_gain(A, C, np.eye(3), 0.5 * np.eye(2)))
    assert H.shape == (3, 2)
    with pytest.raises(obdsmc.ShapeError, match=r"^Rn: must be 2x2 \(the number of outputs, rows of C\)"):
        obdsmc.kalman_gain(A, C, np.eye(3), np.eye(3))
