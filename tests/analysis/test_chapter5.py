"""Chapter 5's three directions, each checked against a computation that does not use the routine: scipy's
Lyapunov and Riccati solvers, a long simulation, python-control's frequency responses, NumPy singular values,
finite and central differences, a plain loop with explicit weighting filters; properties on random systems
(hypothesis); for one channel and for m inputs and p outputs (m, p in {1, 2, 3})."""

import control
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as ss
from hypothesis import given, HealthCheck, settings, strategies as st

import obdsmc
from obdsmc import models


# 1. The LQR surface with a penalty on the equivalent control
def cost_scipy(A, B, Q, R, G, X0=None):
    """``J`` from scipy's discrete Lyapunov solver in the original coordinates (``inf`` if not sliding-stable)."""
    n = len(B)
    G = np.asarray(G) / (G @ B)
    As = A - np.outer(B, G @ A)
    if np.max(np.abs(np.linalg.eigvals(As))) >= 1:
        return np.inf
    a = A.T @ G
    P = sla.solve_discrete_lyapunov(As.T, Q + R * np.outer(a, a))
    Pi = np.eye(n) - np.outer(B, G)
    X0 = np.eye(n) if X0 is None else X0
    return float(np.trace(P @ Pi @ X0 @ Pi.T))


def cost_simulated(A, B, Q, R, G, steps=20000):
    """``J`` by simulating the sliding motion ``x(k+1) = A x + B u_eq`` from ``(I - B G/(GB)) e_i``, summed."""
    n = len(B)
    gb = G @ B
    total = 0.0
    for i in range(n):
        x = np.eye(n)[i] - B * G[i] / gb
        for _ in range(steps):
            u = -(G @ (A @ x)) / gb
            total += x @ Q @ x + R * u * u
            x = A @ x + B * u
    return total


def basis_orthogonal_to(B):
    """An orthonormal basis of the complement of ``B`` (the directions that change a normalised surface)."""
    return np.linalg.svd(B[None, :])[2][1:].T


@st.composite
def systems(draw):
    n = draw(st.integers(2, 4))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    A = rng.uniform(-1, 1, (n, n)) * 1.2 / np.sqrt(n)
    B = rng.uniform(-1, 1, n)
    Q = np.diag(rng.uniform(0.5, 2.0, n))
    R = float(rng.uniform(0.05, 5.0))
    return A, B, Q, R, rng


def kalman_scipy(A, C, Qn, Rn):
    P = sla.solve_discrete_are(A.T, C[:, None], Qn, np.array([[Rn]]))
    return A @ P @ C / (C @ P @ C + Rn)


def reference_loop(m, G, H, K, phi, W, Cz, xd, plant, steps):
    """The frequency-shaped controller written out: observer (3.2) on the unaugmented model, the weighting filter
    driven by the estimate and by the desired states, the law (3.3) on the augmented model."""
    n, nf = m.n, W.n
    Aa = np.block([[m.A, np.zeros((n, nf))], [np.outer(W.B, Cz), W.A]])
    Ba = np.concatenate([m.B, np.zeros(nf)])
    x = np.zeros(plant.n)
    xh, xf, xdf = np.zeros(n), np.zeros(nf), np.zeros(nf)
    xdf_next = np.zeros(nf)
    us, ys = [], []
    u_prev = y_prev = 0.0
    for k in range(steps):
        y = plant.C @ x
        if k > 0:
            xf = W.A @ xf + W.B * (Cz @ xh)  # uses xh(k-1)
            xh = (m.A - np.outer(H, m.C)) @ xh + m.B * u_prev + H * y_prev
            xdf = xdf_next
        xdf_next = W.A @ xdf + W.B * (Cz @ xd[k])
        xa_h = np.concatenate([xh, xf])
        xa_d, xa_d_next = np.concatenate([xd[k], xdf]), np.concatenate([xd[k + 1], xdf_next])
        s = G @ (xa_d - xa_h)
        u = (G @ ((np.eye(n + nf) - Aa) @ xa_h + xa_d_next - xa_d) + K * np.clip(s / phi, -1, 1)) / (G @ Ba)
        x = plant.A @ x + plant.B * u
        us.append(u)
        ys.append(y)
        u_prev, y_prev = u, y
    return np.array(us), np.array(ys)


# The comparison on the beam (obdsmc reproduce's chapter5.md)
@pytest.fixture(scope="module")
def chapter5(tmp_path_factory):
    from obdsmc.reproduce.chapter5 import reproduce_chapter5

    out = tmp_path_factory.mktemp("ch5")
    lines: list[str] = []
    written = reproduce_chapter5(out, echo=lines.append)
    import csv

    with (out / "chapter5.csv").open(encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    return out, written, rows, "\n".join(lines)


def _value(rows, direction, design, metric, plant=None, delay=None):
    hits = [r for r in rows if r["direction"] == direction and r["design"] == design and r["metric"] == metric
            and (plant is None or r["plant"] == plant) and (delay is None or r["observer_delay"] == str(delay))]
    assert len(hits) == 1, (direction, design, metric, hits)
    return float(hits[0]["value"])


SEEDS = range(6)


def random_system(rng, n, m, p, scale=1.1):
    A = rng.uniform(-1, 1, (n, n)) * scale / np.sqrt(n)
    B = rng.uniform(-1, 1, (n, m))
    C = rng.uniform(-1, 1, (p, n))
    return A, B, C


def squeeze(x, rows):
    """The public shape of a (rows, n) result: 1-D for one row."""
    return x[0] if rows == 1 else x


def cost_scipy_for_m_inputs(A, B, Q, R, G, X0=None):
    """``J`` from scipy's discrete Lyapunov solver (``inf`` if the sliding motion is not stable); ``G`` (m, n)."""
    n, m = B.shape
    G = np.atleast_2d(G)
    G = np.linalg.solve(G @ B, G)
    As = A - B @ G @ A
    if np.max(np.abs(np.linalg.eigvals(As))) >= 1:
        return np.inf
    R = np.eye(m) * R if np.ndim(R) == 0 else R
    P = sla.solve_discrete_lyapunov(As.T, Q + A.T @ G.T @ R @ G @ A)
    Pi = np.eye(n) - B @ G
    X0 = np.eye(n) if X0 is None else X0
    return float(np.trace(P @ Pi @ X0 @ Pi.T))


def complement(B):
    """An orthonormal basis of the complement of range B, by NumPy's SVD."""
    return np.linalg.svd(B)[0][:, B.shape[1]:]


def random_weight(rng, k, shift=0.2):
    L = rng.uniform(-1, 1, (k, k))
    return L @ L.T + shift * np.eye(k)


def kalman_scipy_for_p_outputs(A, C, Qn, Rn):
    P = sla.solve_discrete_are(A.T, C.T, Qn, Rn)
    return A @ P @ C.T @ np.linalg.inv(C @ P @ C.T + Rn)


def loops_control(A, B, C, L, H, w, Ts=1.0):
    """``L_obs`` and ``L_sf`` (N, m, m) from python-control's frequency responses."""
    m = B.shape[1]
    plant = control.ss(A, B, C, 0, Ts)
    ctrl = control.ss(A - H @ C + B @ L, H, L, 0, Ts)
    sf = control.ss(A, B, L, 0, Ts)
    z = np.exp(1j * w)
    lo = np.array([-(np.atleast_2d(ctrl(zz)) @ np.atleast_2d(plant(zz))) for zz in z]).reshape(-1, m, m)
    ls = np.array([-np.atleast_2d(sf(zz)) for zz in z]).reshape(-1, m, m)
    return lo, ls


def augmented_numpy(A, B, Cz, filters, Q, weights):
    """``(A_a, B_a, Q_a)`` written out block by block."""
    n, m = B.shape
    k = Cz.shape[0]
    nf = sum(f.n for f in filters)
    Aa = np.zeros((n + nf, n + nf))
    Aa[:n, :n] = A
    Qa = np.zeros((n + nf, n + nf))
    Qa[:n, :n] = Q
    at = n
    for i in range(k):
        f = filters[i]
        Aa[at:at + f.n, :n] = np.outer(f.B, Cz[i])
        Aa[at:at + f.n, at:at + f.n] = f.A
        r = np.zeros(n + nf)
        r[:n] = f.D * Cz[i]
        r[at:at + f.n] = f.C
        Qa += weights[i] * np.outer(r, r)
        at += f.n
    return Aa, np.vstack([B, np.zeros((nf, m))]), Qa


def some_filters(k, Ts):
    first_order = obdsmc.WeightingFilter(np.array([[0.6]]), [0.4], [1.0], 0.1)
    pool = [obdsmc.resonant_filter(5.8, 0.2, Ts), first_order, obdsmc.resonant_filter(2.0, 0.5, Ts)]
    return [pool[i % 3] for i in range(k)]


def reference_loop_mimo(m, G, H, K, phi, filters, Cz, xd, plant, steps):
    """The frequency-shaped controller for m inputs and p outputs written out: observer (3.2) on the unaugmented
    model, each weighting filter driven by its signal of the estimate and of the desired states, the law (3.3)
    channel by channel on the augmented model."""
    n, nf = m.n, sum(f.n for f in filters)
    A, B, C = m.A, m.B2, m.C2
    Aa, Ba, _ = augmented_numpy(A, B, Cz, filters, np.zeros((n, n)), np.zeros(len(filters)))
    Af, Bf = Aa[n:, n:], Aa[n:, :n]
    x = np.zeros(plant.n)
    xh, xf, xdf = np.zeros(n), np.zeros(nf), np.zeros(nf)
    xdf_next = np.zeros(nf)
    us, ys = [], []
    u_prev, y_prev = np.zeros(m.m), np.zeros(m.p)
    GB = G @ Ba
    for k in range(steps):
        y = plant.C2 @ x
        if k > 0:
            xf = Af @ xf + Bf @ xh
            xh = (A - H @ C) @ xh + B @ u_prev + H @ y_prev
            xdf = xdf_next
        xdf_next = Af @ xdf + Bf @ xd[k]
        xa_h = np.concatenate([xh, xf])
        xa_d, xa_d_next = np.concatenate([xd[k], xdf]), np.concatenate([xd[k + 1], xdf_next])
        s = G @ (xa_d - xa_h)
        u = np.linalg.solve(GB, G @ ((np.eye(n + nf) - Aa) @ xa_h + xa_d_next - xa_d) + K * np.clip(s / phi, -1, 1))
        x = plant.A @ x + plant.B2 @ u
        us.append(u)
        ys.append(y)
        u_prev, y_prev = u, y
    return np.array(us), np.array(ys)


def test_lqr_surface_at_r_zero_is_lqsmc(thesis_pair):
    A, B = thesis_pair
    Q = np.diag([1.0, 10, 100])
    s = obdsmc.lqr_surface(A, B, Q, 0.0)
    np.testing.assert_allclose(s.G, obdsmc.lqsmc(A, B, Q), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(s.G.round(4), [2.3035, 0.6859, -0.8917])  # the thesis's Section 3.5.2 numbers
    # and the limit R -> 0 is continuous:
    np.testing.assert_allclose(obdsmc.lqr_surface(A, B, Q, 1e-9).G, s.G, rtol=1e-6)


@pytest.mark.parametrize("R", [1e-4, 1e-2, 1.0])
def test_lqr_surface_cost_matches_scipy_and_a_long_simulation(R):
    m = models.reduced_beam()
    Q = np.diag([5.0, 100])
    s = obdsmc.lqr_surface(m.A, m.B, Q, R)
    assert s.cost == pytest.approx(cost_scipy(m.A, m.B, Q, R, s.G), rel=1e-9)
    assert s.lqsmc_cost == pytest.approx(cost_scipy(m.A, m.B, Q, R, s.lqsmc_G), rel=1e-9)
    assert s.cost == pytest.approx(cost_simulated(m.A, m.B, Q, R, s.G), rel=1e-6)
    assert s.cost < s.lqsmc_cost


def test_lqr_surface_is_stationary_by_finite_differences_on_the_beam():
    """The stated tolerance: the central-difference gradient of scipy's ``J`` along the directions that change the
    surface, scaled by ``|G| / J``, is below 1e-5 at the result (the core reports below 1e-6)."""
    beam = models.flexible_beam()
    A, B = beam.A, beam.B
    Q = np.diag([7000.0, 250, 1, 1])
    for R in (1.0, 100.0):
        s = obdsmc.lqr_surface(A, B, Q, R)
        assert s.stationarity < 1e-6
        N = basis_orthogonal_to(B)
        h = 1e-5 * np.linalg.norm(s.G)
        fd = np.array([(cost_scipy(A, B, Q, R, s.G + h * d) - cost_scipy(A, B, Q, R, s.G - h * d)) / (2 * h)
                       for d in N.T])
        assert np.linalg.norm(fd) * np.linalg.norm(s.G) / s.cost < 1e-5, fd
        # the core's own gradient agrees with the finite differences where the cost is not flat:
        g = obdsmc.sliding_cost(A, B, Q, R, s.G + 0.01 * N[:, 0] * np.linalg.norm(s.G))
        fd0 = np.array([(cost_scipy(A, B, Q, R, g.G + h * d) - cost_scipy(A, B, Q, R, g.G - h * d)) / (2 * h)
                        for d in N.T])
        np.testing.assert_allclose(N.T @ g.gradient, fd0, rtol=1e-4, atol=1e-6 * np.abs(fd0).max())


def test_sliding_cost_gradient_matches_finite_differences(thesis_pair):
    A, B = thesis_pair
    Q = np.diag([1.0, 10, 100])
    X0 = np.diag([1.0, 2.0, 0.5])
    G = obdsmc.lqsmc(A, B, Q) + np.array([0.01, -0.02, 0.005])
    c = obdsmc.sliding_cost(A, B, Q, 3.0, G, X0=X0)
    assert c.cost == pytest.approx(cost_scipy(A, B, Q, 3.0, G, X0), rel=1e-10)
    N = basis_orthogonal_to(B)
    h = 1e-6
    fd = np.array([(cost_scipy(A, B, Q, 3.0, c.G + h * d, X0) - cost_scipy(A, B, Q, 3.0, c.G - h * d, X0)) / (2 * h)
                   for d in N.T])
    np.testing.assert_allclose(N.T @ c.gradient, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
    assert abs(c.gradient @ B) < 1e-12 * np.linalg.norm(c.gradient)  # projected onto the complement of B


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(systems())
def test_no_nearby_stabilising_surface_costs_less(case):
    A, B, Q, R, rng = case
    try:
        if obdsmc.canonical_form(A, B).cond > 1e4:
            return
    except obdsmc.ObdsmcError:
        return
    s = obdsmc.lqr_surface(A, B, Q, R, starts=4)
    assert s.stationarity < 1e-6
    J = cost_scipy(A, B, Q, R, s.G)
    assert s.cost == pytest.approx(J, rel=1e-8)
    assert J <= cost_scipy(A, B, Q, R, s.lqsmc_G) * (1 + 1e-12)
    N = basis_orthogonal_to(B)
    for scale in (1e-4, 1e-3, 1e-2, 1e-1):
        for _ in range(5):
            d = N @ rng.standard_normal(len(B) - 1)
            J2 = cost_scipy(A, B, Q, R, s.G + scale * np.linalg.norm(s.G) * d / np.linalg.norm(d))
            if np.isfinite(J2) and scale <= 1e-2:
                assert J2 >= J * (1 - 1e-10)
    # The full-state LQR is a lower bound for every input sequence, u_eq included, from x(k_s) = Pi x0.
    P = sla.solve_discrete_are(A, B[:, None], Q, np.array([[R]]))
    Pi = np.eye(len(B)) - np.outer(B, s.G / (s.G @ B))
    assert J >= np.trace(P @ Pi @ Pi.T) * (1 - 1e-9)


def test_lqr_surface_bad_input_is_named(thesis_pair):
    A, B = thesis_pair
    Q = np.eye(3)
    with pytest.raises(obdsmc.ParameterError, match="^R:"):
        obdsmc.lqr_surface(A, B, Q, -1.0)
    with pytest.raises(obdsmc.ParameterError, match="^R:"):
        obdsmc.lqr_surface(A, B, Q, np.nan)
    with pytest.raises(obdsmc.ParameterError, match="^starts:"):
        obdsmc.lqr_surface(A, B, Q, 1.0, starts=0)
    with pytest.raises(obdsmc.WeightError, match="^X0:"):
        obdsmc.lqr_surface(A, B, Q, 1.0, X0=np.outer(B, B))
    with pytest.raises(obdsmc.WeightError, match="^X0:"):
        obdsmc.lqr_surface(A, B, Q, 1.0, X0=-np.eye(3))
    with pytest.raises(obdsmc.WeightError, match="^Q:"):
        obdsmc.lqr_surface(A, B, -np.eye(3), 1.0)
    with pytest.raises(obdsmc.ShapeError, match="^G:"):
        obdsmc.sliding_cost(A, B, Q, 1.0, [1.0, 2.0])
    with pytest.raises(obdsmc.SurfaceError):
        obdsmc.sliding_cost(A, B, Q, 1.0, [2.0, -1.0, 0.0])
    with pytest.raises(obdsmc.ParameterError, match="^A:"):
        obdsmc.sliding_cost(np.eye(1), [1.0], np.eye(1), 1.0, [1.0])
    first_order = obdsmc.lqr_surface(np.array([[0.5]]), [2.0], np.eye(1), 1.0)
    assert first_order.cost == 0.0 and first_order.G @ [2.0] == pytest.approx(1.0)
    unstable = obdsmc.sliding_cost(A, B, Q, 1.0, obdsmc.place_g(A, B, [1.5, 0.2]))
    assert unstable.cost == np.inf and unstable.radius > 1


def test_ltr_observer_is_the_kalman_gain_with_fictitious_input_noise():
    m = models.flexible_beam()
    for q in (0.0, 10.0, 1e3):
        H = obdsmc.ltr_observer(m.A, m.B, m.C, q, Q0=1e-4 * np.eye(4), Rn=2.0)
        np.testing.assert_allclose(H, kalman_scipy(m.A, m.C, 1e-4 * np.eye(4) + q * q * np.outer(m.B, m.B), 2.0),
                                   rtol=1e-7)
    np.testing.assert_allclose(obdsmc.ltr_observer(m.A, m.B, m.C, 1.0),
                               kalman_scipy(m.A, m.C, np.eye(4) + np.outer(m.B, m.B), 1.0), rtol=1e-7)


def test_loop_transfer_matches_python_control():
    m = models.reduced_beam()
    G = obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100]))
    H = obdsmc.ltr_observer(m.A, m.B, m.C, 100.0, Q0=1e-6 * np.eye(2))
    ctl = obdsmc.Controller(m, G, H, 0.25, 1.0)
    w = np.geomspace(1e-2, np.pi, 50)
    lt = obdsmc.loop_transfer(ctl, w)
    L = G @ (ctl.gamma * np.eye(2) - m.A) / (G @ m.B)  # u = L xh inside the layer
    plant = control.ss(m.A, m.B[:, None], m.C[None, :], 0, m.Ts)
    ctrl = control.ss(m.A - np.outer(H, m.C) + np.outer(m.B, L), H[:, None], L[None, :], 0, m.Ts)
    sf = control.ss(m.A, m.B[:, None], L[None, :], 0, m.Ts)
    z = np.exp(1j * w)
    lo = -np.array([ctrl(zz) * plant(zz) for zz in z]).reshape(-1)
    ls = -np.array([sf(zz) for zz in z]).reshape(-1)
    np.testing.assert_allclose(lt.observer, lo, rtol=1e-8)
    np.testing.assert_allclose(lt.state_feedback, ls, rtol=1e-8)
    gap = np.abs(lo - ls) / np.abs(1 + ls)
    assert lt.gap == pytest.approx(gap.max(), rel=1e-9)
    assert lt.gap_omega == w[np.argmax(gap)]


def test_recovery_improves_then_stops_short_with_a_prediction_estimator():
    m = models.reduced_beam()
    ctl = lambda H: obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100])), H, 0.25, 1.0)  # noqa: E731
    gaps = [obdsmc.loop_transfer(ctl(obdsmc.ltr_observer(m.A, m.B, m.C, q, Q0=1e-6 * np.eye(2)))).gap
            for q in (0.0, 1e2, 1e4, 1e8)]
    assert gaps[0] > gaps[1] > gaps[2] and gaps[2] < 0.5 * gaps[0]
    assert gaps[3] > gaps[2] > 0.3  # the prediction estimator stops the recovery short
    # ... and not the zero-order-hold zero at z = -1: with the zero at +1/3 or -1/3 (C = [1, 50], [1, 200]) the
    # limit is the same.
    G = obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100]))
    limits = []
    for C in ([1.0, 50.0], [1.0, 200.0], m.C):
        mc = obdsmc.Model(m.A, m.B, np.asarray(C), m.Ts)
        H = obdsmc.ltr_observer(mc.A, mc.B, mc.C, 1e8, Q0=1e-6 * np.eye(2))
        limits.append(obdsmc.loop_transfer(obdsmc.Controller(mc, G, H, 0.25, 1.0)).gap)
    np.testing.assert_allclose(limits, limits[0], rtol=1e-2)
    assert limits[0] > 0.3


def test_default_grid_finds_the_narrow_peak_of_the_gap():
    """On the 4-state beam the gap peaks near the 5.8 Hz mode in a band narrower than a 400-point grid's spacing:
    the default grid must find the supremum a 400 000-point grid finds (a coarse grid missed 15 % of it)."""
    beam = models.flexible_beam()
    G = obdsmc.lqsmc(beam.A, beam.B, np.diag([7000.0, 250, 1, 1]))
    for q in (1e4, 1e5):
        c = obdsmc.Controller(beam, G, obdsmc.ltr_observer(beam.A, beam.B, beam.C, q), 0.25, 1.0)
        fine = obdsmc.loop_transfer(c, np.linspace(1e-3, np.pi, 400_001))
        coarse = obdsmc.loop_transfer(c, np.geomspace(1e-3, np.pi, 400))
        lt = obdsmc.loop_transfer(c)
        assert lt.gap >= fine.gap * (1 - 1e-6) and lt.gap > 1.02 * coarse.gap
        assert np.all(np.diff(lt.omega) > 0) and lt.omega[0] > 0 and lt.omega[-1] == np.pi
        # the arrays are the transfers at the grid returned
        again = obdsmc.loop_transfer(c, lt.omega)
        np.testing.assert_array_equal(again.observer, lt.observer)
        assert again.gap == lt.gap


def test_ltr_bad_input_is_named():
    m = models.reduced_beam()
    with pytest.raises(obdsmc.ParameterError, match="^q:"):
        obdsmc.ltr_observer(m.A, m.B, m.C, -1.0)
    with pytest.raises(obdsmc.ParameterError, match="^Rn:"):
        obdsmc.ltr_observer(m.A, m.B, m.C, 1.0, Rn=0.0)
    with pytest.raises(obdsmc.WeightError, match="^Q0:"):
        obdsmc.ltr_observer(m.A, m.B, m.C, 1.0, Q0=-np.eye(2))
    ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.eye(2)), [1.0, 1.0], 0.25, 1.0)
    with pytest.raises(obdsmc.ParameterError, match="^omega:"):
        obdsmc.loop_transfer(ctl, [0.0, 1.0])
    with pytest.raises(obdsmc.ParameterError, match="^controller:"):
        obdsmc.loop_transfer("not a controller")  # type: ignore[arg-type]


def test_resonant_filter_is_the_zoh_band_pass():
    W = obdsmc.resonant_filter(5.8, 0.1, 0.02)
    w0 = 2 * np.pi * 5.8
    num, den = [2 * 0.1 * w0, 0.0], [1.0, 2 * 0.1 * w0, w0**2]
    bd, ad, _ = ss.cont2discrete((num, den), 0.02, method="zoh")
    omega = np.linspace(0.05, 3.0, 40)
    _, h = ss.freqz(bd.ravel(), ad, worN=omega)
    np.testing.assert_allclose(W.response(omega), h, rtol=1e-8)


def test_augmented_design_is_lqsmc_on_the_block_model():
    m = models.reduced_beam()
    W = obdsmc.resonant_filter(5.8, 0.2, m.Ts)
    Q = np.diag([5.0, 100])
    fs = obdsmc.frequency_shaped_lqsmc(m, m.C, W, Q, 50.0)
    Aa = np.block([[m.A, np.zeros((2, 2))], [np.outer(W.B, m.C), W.A]])
    Ba = np.concatenate([m.B, np.zeros(2)])
    r = np.concatenate([W.D * m.C, W.C])
    Qa = np.block([[Q, np.zeros((2, 2))], [np.zeros((2, 4))]]) + 50.0 * np.outer(r, r)
    np.testing.assert_array_equal(fs.A, Aa)
    np.testing.assert_array_equal(fs.B, Ba)
    np.testing.assert_allclose(fs.Q, Qa, rtol=1e-14)
    np.testing.assert_allclose(fs.G, obdsmc.lqsmc(Aa, Ba, Qa), rtol=1e-12)
    # The LQ-optimal sliding motion of the augmented model: Theorem 1's spectrum, inside the unit circle.
    r = obdsmc.design_report(fs.A, fs.B, fs.G, 0.75)
    assert r.theorem1_holds and r.condition2


def test_frequency_shaped_controller_runs_exactly_through_simulate():
    m = models.reduced_beam()
    H = obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j])
    W = obdsmc.resonant_filter(5.8, 0.2, m.Ts)
    fs = obdsmc.frequency_shaped_lqsmc(m, m.C, W, np.diag([5.0, 100]), 30.0)
    steps = 400
    xd = obdsmc.xd_lqr(m, steps)
    plant = models.flexible_beam(printed=True)
    tr = obdsmc.simulate(fs.controller(H, 0.25, 1.0), fs.desired_states(xd), plant=plant)
    u, y = reference_loop(m, fs.G, H, 0.25, 1.0, W, m.C, xd, plant, len(tr.u))
    np.testing.assert_allclose(tr.u, u, rtol=1e-9, atol=1e-9 * np.abs(u).max())
    np.testing.assert_allclose(tr.y, y, rtol=1e-9, atol=1e-9 * np.abs(y).max())
    # The augmented estimate's filter part is the filter driven by the estimate.
    xf = np.zeros(2)
    for k in range(1, 50):
        xf = W.A @ xf + W.B * (m.C @ tr.xh[k - 1, :2])
        np.testing.assert_allclose(tr.xh[k, 2:], xf, rtol=1e-9, atol=1e-12)


def test_frequency_shaped_bad_input_is_named():
    m = models.reduced_beam()
    W = obdsmc.resonant_filter(5.8, 0.2, m.Ts)
    Q = np.eye(2)
    with pytest.raises(obdsmc.ParameterError, match="^weight:"):
        obdsmc.frequency_shaped_lqsmc(m, m.C, W, Q, -1.0)
    with pytest.raises(obdsmc.ParameterError, match="^filter A:"):
        obdsmc.frequency_shaped_lqsmc(m, m.C, obdsmc.WeightingFilter(2 * W.A, W.B, W.C), Q, 1.0)
    with pytest.raises(obdsmc.ShapeError, match="^Cz:"):
        obdsmc.frequency_shaped_lqsmc(m, [1.0, 0.0, 0.0], W, Q, 1.0)
    with pytest.raises(obdsmc.ParameterError, match="^weighting:"):
        obdsmc.frequency_shaped_lqsmc(m, m.C, "band-pass", Q, 1.0)  # type: ignore[arg-type]
    with pytest.raises(obdsmc.ParameterError, match="^f_hz:"):
        obdsmc.resonant_filter(30.0, 0.1, 0.02)
    with pytest.raises(obdsmc.ParameterError, match="^zeta:"):
        obdsmc.resonant_filter(5.8, 0.0, 0.02)
    with pytest.raises(obdsmc.ShapeError, match="^filter B:"):
        obdsmc.WeightingFilter(W.A, [1.0, 2.0, 3.0], W.C)
    fs = obdsmc.frequency_shaped_lqsmc(m, m.C, W, Q, 1.0)
    with pytest.raises(obdsmc.ShapeError, match="^xd:"):
        fs.desired_states(np.zeros((5, 4)))
    with pytest.raises(obdsmc.NonFiniteError, match="^xd:"):
        fs.desired_states(np.full((5, 2), np.nan))
    with pytest.raises(obdsmc.NonFiniteError, match="^filter A:"):
        obdsmc.WeightingFilter(np.array([[np.nan]]), [1.0], [1.0])
    with pytest.raises(obdsmc.NonFiniteError, match="^omega:"):
        W.response([np.nan])


def test_chapter5_files_are_written(chapter5):
    out, written, rows, printed = chapter5
    names = {p.name for p in written}
    assert names == {"chapter5.md", "chapter5.csv", "fig_ch5_lqr_surface.png", "fig_ch5_ltr.png",
                     "fig_ch5_frequency_shaped.png"}
    for p in written:
        assert p.stat().st_size > 0
        if p.suffix == ".png":
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (out / "chapter5.md").read_text(encoding="utf-8")
    assert md.count("**Does it help?**") == 2 and md.count("**Recovery.**") == 2
    assert md.strip() == printed.strip()


def test_chapter5_numbers_are_what_the_public_api_gives(chapter5):
    """Sampled rows of chapter5.csv recomputed from the public functions."""
    _, _, rows, _ = chapter5
    from obdsmc.reproduce.beam import BEAM_OBSERVER_POLES, REDUCED_OBSERVER_POLES

    beam = models.flexible_beam()
    H = obdsmc.observer_gain(beam.A, beam.C, BEAM_OBSERVER_POLES)
    s = obdsmc.lqr_surface(beam.A, beam.B, np.diag([7000.0, 250, 1, 1]), 10.0)
    assert _value(rows, "lqr_surface", "R=10", "cost") == pytest.approx(s.cost, rel=1e-9)
    x0 = np.array([0.1, 0, 0, 0])
    reg = obdsmc.simulate(obdsmc.Controller(beam, s.G, H, 0.25, 1.0), np.zeros((251, 4)), x0=x0, xh0=x0)
    assert _value(rows, "lqr_surface", "R=10", "reg_max_u") == pytest.approx(np.abs(reg.u).max(), rel=1e-9)
    red = models.reduced_beam()
    c = obdsmc.Controller(red, obdsmc.lqsmc(red.A, red.B, np.diag([5.0, 100])),
                          obdsmc.observer_gain(red.A, red.C, REDUCED_OBSERVER_POLES), 0.25, 1.0)
    printed = models.flexible_beam(printed=True)
    setting = "double-integrator design (Section 4.3) on the printed beam"
    rho = _value(rows, "ltr", "thesis (pole placement)", "rho0", plant=setting)
    assert rho == pytest.approx(obdsmc.stability(c, plant=printed).rho, rel=1e-9)
    assert rho > 1  # the thesis's 4.3 loop is locally unstable on the printed beam (results.md)
    H3 = obdsmc.ltr_observer(red.A, red.B, red.C, 1e3, Q0=1e-6 * np.eye(2))
    c3 = obdsmc.Controller(red, c.G, H3, 0.25, 1.0)
    assert _value(rows, "ltr", "LTR q = 1000", "rho0", plant=setting) == pytest.approx(
        obdsmc.stability(c3, plant=printed).rho, rel=1e-9)
    assert _value(rows, "ltr", "LTR q = 1000", "gap", plant=setting) == pytest.approx(obdsmc.loop_transfer(c3).gap)
    base = _value(rows, "frequency_shaped", "thesis lqsmc(diag(5, 100))", "rho", plant="printed Φ, Γ", delay=1)
    assert base == pytest.approx(obdsmc.stability(c, plant=printed, observer_delay=1).rho, rel=1e-9)


def test_chapter5_verdicts_follow_the_numbers(chapter5):
    """The LQR paragraph says for which R each metric is below or above lqsmc's: the CSV's numbers, not a fixed
    sentence; the LTR noise sensitivity is the noisy-minus-clean deviation, recomputed here for one row."""
    out, _, rows, _ = chapter5
    from obdsmc.reproduce.chapter5 import LQR_R, NOISE, NOISE_SEEDS, REDUCED_OBSERVER_POLES

    md = (out / "chapter5.md").read_text(encoding="utf-8")
    for metric in ("reg_max_u", "reg_chattering", "step_max_u", "step_chattering", "reg_ise", "step_ise"):
        base = _value(rows, "lqr_surface", "R=0", metric)
        vals = {R: _value(rows, "lqr_surface", f"R={R:g}", metric) for R in LQR_R[1:]}
        higher = [f"{R:g}" for R, x in vals.items() if x > base]
        if higher:
            assert f"higher for R = {', '.join(higher)}" in md, metric
    red = models.reduced_beam()
    printed = models.flexible_beam(printed=True)
    c = obdsmc.Controller(red, obdsmc.lqsmc(red.A, red.B, np.diag([5.0, 100])),
                          obdsmc.observer_gain(red.A, red.C, REDUCED_OBSERVER_POLES), 0.25, 1.0)
    xd = obdsmc.xd_lqr(red, 250)
    clean = obdsmc.simulate(c, xd, plant=printed)
    dev = np.mean([np.sum((obdsmc.simulate(c, xd, plant=printed, noise=NOISE, seed=s).x @ printed.C
                           - clean.x @ printed.C) ** 2) for s in NOISE_SEEDS])
    setting = "double-integrator design (Section 4.3) on the printed beam"
    assert _value(rows, "ltr", "thesis (pole placement)", "noise_part", plant=setting) == pytest.approx(dev, rel=1e-9)
    assert dev > 0


def test_lqr_surface_warns_when_it_stops_short_of_a_stationary_point():
    # The reduced beam at very large R: the optimum nears the stability boundary and Newton stops short
    # (stationarity ~1e-3 at R = 1e10, measured); the result says so instead of passing for a minimum.
    m = models.reduced_beam()
    with pytest.warns(obdsmc.AccuracyWarning, match="stationarity"):
        s = obdsmc.lqr_surface(m.A, m.B, np.diag([5.0, 100]), 1e10)
    assert s.stationarity > obdsmc.chapter5.STATIONARITY_LIMIT


def test_ltr_observer_refuses_noise_ratios_beyond_its_limit():
    m = models.reduced_beam()
    q_max = 1e8 / np.linalg.norm(m.B)
    H = obdsmc.ltr_observer(m.A, m.B, m.C, 0.5 * q_max, Q0=1e-6 * np.eye(2))
    assert max(abs(np.linalg.eigvals(m.A - np.outer(H, m.C)))) < 1
    for q in (2 * q_max, 1e12, 1e50):
        with pytest.raises(obdsmc.ParameterError, match="^q: .*noise ratio"):
            obdsmc.ltr_observer(m.A, m.B, m.C, q, Q0=1e-6 * np.eye(2))


# --- several inputs and outputs -------------------------------------------------------------------------------------

@pytest.mark.parametrize("m", [1, 2, 3])
@pytest.mark.parametrize("seed", SEEDS)
def test_sliding_cost_and_gradient_match_scipy_and_central_differences(m, seed):
    rng = np.random.default_rng(100 + seed)
    n = m + 2 + seed % 2
    A, B, _ = random_system(rng, n, m, 1, scale=0.8)
    Q = np.diag(rng.uniform(0.5, 2.0, n))
    R = random_weight(rng, m)
    X0 = random_weight(rng, n, 1.0)
    G = obdsmc.lqsmc(A, B[:, 0] if m == 1 else B, Q).reshape(m, n) + 0.01 * rng.standard_normal((m, n))
    c = obdsmc.sliding_cost(A, B, Q, R, squeeze(G, m), X0=X0)
    assert np.shape(c.G) == np.shape(squeeze(G, m)) == np.shape(c.gradient)
    J = cost_scipy_for_m_inputs(A, B, Q, R, G, X0)
    assert np.isfinite(J)
    assert c.cost == pytest.approx(J, rel=1e-9)
    Gn = np.reshape(c.G, (m, n))
    np.testing.assert_allclose(Gn @ B, np.eye(m), atol=1e-12)
    grad = np.reshape(c.gradient, (m, n))
    assert np.abs(grad @ B).max() <= 1e-10 * np.abs(grad).max()
    N = complement(B)
    h = 1e-6 * np.linalg.norm(Gn)
    for i in range(m):
        for j in range(n - m):
            D = np.zeros((m, n))
            D[i] = N[:, j]
            fd = (cost_scipy_for_m_inputs(A, B, Q, R, Gn + h * D, X0)
                  - cost_scipy_for_m_inputs(A, B, Q, R, Gn - h * D, X0)) / (2 * h)
            assert np.sum(grad * D) == pytest.approx(fd, rel=1e-5, abs=1e-7 * np.abs(grad).max())


def test_sliding_cost_depends_on_the_surface_only():
    rng = np.random.default_rng(7)
    A, B, _ = random_system(rng, 5, 2, 1, scale=0.7)
    G = obdsmc.lqsmc(A, B, np.eye(5))
    M = np.array([[2.0, -1.0], [0.5, 3.0]])
    c1 = obdsmc.sliding_cost(A, B, np.eye(5), 0.4, G)
    c2 = obdsmc.sliding_cost(A, B, np.eye(5), 0.4, M @ G)
    assert c2.cost == pytest.approx(c1.cost, rel=1e-12)
    np.testing.assert_allclose(c2.G, c1.G, atol=1e-12 * np.abs(c1.G).max())
    # a number R is R I
    c3 = obdsmc.sliding_cost(A, B, np.eye(5), 0.4 * np.eye(2), G)
    assert c3.cost == pytest.approx(c1.cost, rel=1e-13)


@pytest.mark.parametrize("m", [2, 3])
@pytest.mark.parametrize("seed", SEEDS)
def test_lqr_surface_is_a_local_minimum_above_the_lqr_bound(m, seed):
    rng = np.random.default_rng(200 + seed)
    n = m + 1 + seed % 3
    A, B, _ = random_system(rng, n, m, 1)
    Q = np.diag(rng.uniform(0.5, 2.0, n))
    R = random_weight(rng, m) if seed % 2 else float(rng.uniform(0.05, 3.0))
    s = obdsmc.lqr_surface(A, B, Q, R, starts=4, seed=seed)
    assert s.G.shape == s.gradient.shape == s.lqsmc_G.shape == (m, n)
    assert s.stationarity < 1e-6
    np.testing.assert_allclose(s.G @ B, np.eye(m), atol=1e-10)
    J = cost_scipy_for_m_inputs(A, B, Q, R, s.G)
    assert s.cost == pytest.approx(J, rel=1e-8)
    assert s.lqsmc_cost == pytest.approx(cost_scipy_for_m_inputs(A, B, Q, R, s.lqsmc_G), rel=1e-8)
    assert J <= s.lqsmc_cost * (1 + 1e-12)
    np.testing.assert_allclose(s.lqsmc_G, obdsmc.lqsmc(A, B, Q), rtol=1e-12, atol=1e-12)
    N = complement(B)
    for scale in (1e-4, 1e-3, 1e-2):
        for _ in range(5):
            D = rng.standard_normal((m, n - m)) @ N.T
            J2 = cost_scipy_for_m_inputs(A, B, Q, R, s.G + scale * np.linalg.norm(s.G) * D / np.linalg.norm(D))
            assert J2 >= J * (1 - 1e-10)
    # The full-state LQR (scipy) bounds every input sequence from x(k_s) = Pi x0, u_eq included.
    Rm = np.eye(m) * R if np.ndim(R) == 0 else R
    P = sla.solve_discrete_are(A, B, Q, Rm)
    Pi = np.eye(n) - B @ s.G
    assert J >= np.trace(P @ Pi @ Pi.T) * (1 - 1e-9)


@pytest.mark.parametrize("m", [2, 3])
def test_lqr_surface_at_r_zero_is_the_regular_form_lqsmc(m):
    rng = np.random.default_rng(40 + m)
    n = m + 2
    A, B, _ = random_system(rng, n, m, 1)
    Q = np.diag(rng.uniform(0.5, 2.0, n))
    s = obdsmc.lqr_surface(A, B, Q, np.zeros((m, m)), starts=3)
    np.testing.assert_allclose(s.G, obdsmc.lqsmc(A, B, Q), rtol=1e-6, atol=1e-8)
    assert s.cost == pytest.approx(s.lqsmc_cost, rel=1e-9)


def test_as_many_inputs_as_states():
    A = np.array([[0.5, 0.1], [0.0, 0.8]])
    s = obdsmc.lqr_surface(A, np.eye(2), np.eye(2), 1.0)
    assert s.cost == 0.0
    np.testing.assert_allclose(s.G, np.eye(2), atol=1e-12)
    with pytest.raises(obdsmc.ParameterError, match="^A: .*n = m = 2"):
        obdsmc.sliding_cost(A, np.eye(2), np.eye(2), 1.0, np.eye(2))


def test_equivalent_control_penalty_bad_input_is_named():
    rng = np.random.default_rng(1)
    A, B, _ = random_system(rng, 4, 2, 1)
    Q = np.eye(4)
    G = obdsmc.lqsmc(A, B, Q)
    with pytest.raises(obdsmc.ShapeError, match="^R:"):
        obdsmc.lqr_surface(A, B, Q, np.eye(3))
    with pytest.raises(obdsmc.WeightError, match="^R:"):
        obdsmc.lqr_surface(A, B, Q, -np.eye(2))
    with pytest.raises(obdsmc.ParameterError, match="^R:"):
        obdsmc.lqr_surface(A, B, Q, -1.0)
    with pytest.raises(obdsmc.ShapeError, match="^G:"):
        obdsmc.sliding_cost(A, B, Q, 1.0, G[0])
    with pytest.raises(obdsmc.ShapeError, match="^B:"):
        obdsmc.sliding_cost(A, B[:3], Q, 1.0, G)
    with pytest.raises(obdsmc.SurfaceError):
        obdsmc.sliding_cost(A, B, Q, 1.0, np.vstack([G[0], 2 * G[0]]))
    dependent = np.column_stack([B[:, 0], 2 * B[:, 0]])
    with pytest.raises(obdsmc.ParameterError, match="^B: .*linearly dependent"):
        obdsmc.sliding_cost(A, dependent, Q, 1.0, np.eye(2, 4))
    with pytest.raises(obdsmc.ParameterError, match="^B:"):
        obdsmc.lqr_surface(A, dependent, Q, 1.0)


@pytest.mark.parametrize("m", [1, 2, 3])
@pytest.mark.parametrize("p", [1, 2, 3])
def test_ltr_observer_is_the_kalman_gain_with_fictitious_noise_on_m_inputs_p_outputs(m, p):
    rng = np.random.default_rng(10 * m + p)
    n = max(m, p) + 2
    A, B, C = random_system(rng, n, m, p)
    Q0 = 1e-2 * np.eye(n)
    for q in (0.0, 3.0, 100.0):
        for Rn in (0.5, random_weight(rng, p)):
            H = obdsmc.ltr_observer(A, squeeze(B.T, m).T, squeeze(C, p), q, Q0=Q0, Rn=Rn)
            Rm = np.eye(p) * Rn if np.ndim(Rn) == 0 else Rn
            want = kalman_scipy_for_p_outputs(A, C, Q0 + q * q * B @ B.T, Rm)
            assert H.shape == ((n,) if p == 1 else (n, p))
            np.testing.assert_allclose(H.reshape(n, p), want, rtol=1e-7, atol=1e-9 * np.abs(want).max())


def test_ltr_noise_ratio_bound_uses_sigma_max_of_b_and_lambda_min_of_rn():
    A = np.diag([0.9, 0.8, 0.7]) + np.diag([0.1, 0.1], 1)
    B = np.array([[1.0, 0], [0, 3], [0, 0]])
    C = np.array([[1.0, 0, 0], [0, 1, 1]])
    Rn = np.diag([4.0, 0.25])
    q_max = 1e8 * np.sqrt(0.25) / 3.0
    H = obdsmc.ltr_observer(A, B, C, 0.5 * q_max, Q0=1e-6 * np.eye(3), Rn=Rn)
    assert np.max(np.abs(np.linalg.eigvals(A - H @ C))) < 1
    with pytest.raises(obdsmc.ParameterError, match="^q: .*noise ratio"):
        obdsmc.ltr_observer(A, B, C, 1.01 * q_max, Rn=Rn)


@pytest.mark.parametrize("m", [1, 2, 3])
@pytest.mark.parametrize("p", [1, 2, 3])
def test_loop_transfer_matches_python_control_and_numpy_singular_values(m, p):
    rng = np.random.default_rng(30 + 10 * m + p)
    n = max(m, p) + 2
    A, B, C = random_system(rng, n, m, p)
    Bp, Cp = squeeze(B.T, m).T, squeeze(C, p)
    model = obdsmc.Model(A, Bp, Cp, 0.02)
    G = obdsmc.lqsmc(A, Bp, np.eye(n))
    H = obdsmc.ltr_observer(A, Bp, Cp, 5.0, Rn=0.3)
    K = 0.25 if m == 1 else np.linspace(0.2, 0.4, m)
    ctl = obdsmc.Controller(model, G, H, K, 1.0)
    w = np.geomspace(1e-2, np.pi, 40)
    lt = obdsmc.loop_transfer(ctl, w)
    gam = np.diag(np.atleast_1d(ctl.gamma))
    G2 = G.reshape(m, n)
    L = np.linalg.solve(G2 @ B, gam @ G2 - G2 @ A)
    lo, ls = loops_control(A, B, C, L, H.reshape(n, p), w, 0.02)
    want_shape = (len(w),) if m == 1 else (len(w), m, m)
    assert lt.observer.shape == lt.state_feedback.shape == want_shape
    np.testing.assert_allclose(lt.observer.reshape(-1, m, m), lo, rtol=1e-8, atol=1e-10 * np.abs(lo).max())
    np.testing.assert_allclose(lt.state_feedback.reshape(-1, m, m), ls, rtol=1e-8, atol=1e-10 * np.abs(ls).max())
    gaps = np.array([np.linalg.norm((a - b) @ np.linalg.inv(np.eye(m) + b), 2) for a, b in zip(lo, ls)])
    np.testing.assert_allclose(lt.gaps, gaps, rtol=1e-8)
    assert lt.gap == pytest.approx(gaps.max(), rel=1e-9)
    assert lt.gap_omega == w[np.argmax(lt.gaps)]


def test_decoupled_channels_have_the_gap_of_the_worse_channel():
    """Two copies of the reduced beam side by side, with different recovery: the 2 x 2 loop is block diagonal,
    and its gap (default grid included) is the larger single-channel gap."""
    r = obdsmc.models.reduced_beam()
    G = obdsmc.lqsmc(r.A, r.B, np.diag([5.0, 100]))
    H1 = obdsmc.ltr_observer(r.A, r.B, r.C, 1e2, Q0=1e-6 * np.eye(2))
    H2 = obdsmc.ltr_observer(r.A, r.B, r.C, 1e4, Q0=1e-6 * np.eye(2))
    blk = sla.block_diag
    two = obdsmc.Model(blk(r.A, r.A), blk(r.B[:, None], r.B[:, None]), blk(r.C[None], r.C[None]), r.Ts)
    both = obdsmc.Controller(two, blk(G[None], G[None]), blk(H1[:, None], H2[:, None]), 0.25, 1.0)
    w = np.geomspace(1e-3, np.pi, 300)
    g1 = obdsmc.loop_transfer(obdsmc.Controller(r, G, H1, 0.25, 1.0), w)
    g2 = obdsmc.loop_transfer(obdsmc.Controller(r, G, H2, 0.25, 1.0), w)
    lt = obdsmc.loop_transfer(both, w)
    np.testing.assert_allclose(lt.gaps, np.maximum(g1.gaps, g2.gaps), rtol=1e-9)
    np.testing.assert_allclose(lt.observer[:, 0, 0], g1.observer, rtol=1e-12)
    assert np.all(lt.observer[:, 0, 1] == 0) and np.all(lt.observer[:, 1, 0] == 0)
    assert obdsmc.loop_transfer(both).gap == pytest.approx(
        max(obdsmc.loop_transfer(obdsmc.Controller(r, G, H, 0.25, 1.0)).gap for H in (H1, H2)), rel=1e-3)


def test_ltr_bad_input_is_named_for_several_channels():
    rng = np.random.default_rng(3)
    A, B, C = random_system(rng, 4, 2, 2)
    with pytest.raises(obdsmc.ShapeError, match="^Rn:"):
        obdsmc.ltr_observer(A, B, C, 1.0, Rn=np.eye(3))
    with pytest.raises(obdsmc.WeightError, match="^Rn:"):
        obdsmc.ltr_observer(A, B, C, 1.0, Rn=np.diag([1.0, -1.0]))
    with pytest.raises(obdsmc.ParameterError, match="^Rn:"):
        obdsmc.ltr_observer(A, B, C, 1.0, Rn=0.0)
    with pytest.raises(obdsmc.ShapeError, match="^C:"):
        obdsmc.ltr_observer(A, B, C[:, :3], 1.0)
    with pytest.raises(obdsmc.ShapeError, match="^B:"):
        obdsmc.ltr_observer(A, B[:3], C, 1.0)


@pytest.mark.parametrize("m", [1, 2, 3])
@pytest.mark.parametrize("k", [1, 2, 3])
def test_frequency_shaped_design_is_lqsmc_on_the_block_model(m, k):
    rng = np.random.default_rng(50 + 10 * m + k)
    n = m + 2
    A, B, Cz = random_system(rng, n, m, k)
    Bp = squeeze(B.T, m).T
    model = obdsmc.Model(A, Bp, Cz[0], 0.02)
    filters = some_filters(k, 0.02)
    weights = rng.uniform(0.5, 20.0, k)
    Q = np.eye(n)
    fs = obdsmc.frequency_shaped_lqsmc(model, squeeze(Cz, k), filters if k > 1 else filters[0], Q,
                                       weights if k > 1 else float(weights[0]))
    Aa, Ba, Qa = augmented_numpy(A, B, Cz, filters, Q, weights)
    nf = Aa.shape[0] - n
    assert fs.nf == nf and len(fs.filters) == k
    np.testing.assert_array_equal(fs.A, Aa)
    np.testing.assert_array_equal(fs.B, squeeze(Ba.T, m).T)
    np.testing.assert_allclose(fs.Q, Qa, rtol=1e-14, atol=1e-14 * np.abs(Qa).max())
    assert fs.G.shape == ((n + nf,) if m == 1 else (m, n + nf))
    np.testing.assert_allclose(fs.G, obdsmc.lqsmc(Aa, squeeze(Ba.T, m).T, Qa), rtol=1e-10,
                               atol=1e-12 * np.abs(fs.G).max())
    # one filter for every signal is the list of copies, one weight for every signal likewise; with more
    # signals than inputs a shared filter pole is not controllable, and refused
    if 1 < k <= m:
        same = obdsmc.frequency_shaped_lqsmc(model, Cz, filters[0], Q, 3.0)
        copies = obdsmc.frequency_shaped_lqsmc(model, Cz, [filters[0]] * k, Q, [3.0] * k)
        np.testing.assert_array_equal(same.G, copies.G)
        assert same.nf == k * filters[0].n
    elif k > m:
        with pytest.raises(obdsmc.ParameterError, match="^weighting: .*share the pole"):
            obdsmc.frequency_shaped_lqsmc(model, Cz, filters[0], Q, 3.0)
        Aa1, Ba1, _ = augmented_numpy(A, B, Cz, [filters[0]] * k, Q, weights)
        ctrb = np.hstack([np.linalg.matrix_power(Aa1, i) @ Ba1 for i in range(Aa1.shape[0])])
        assert np.linalg.matrix_rank(ctrb) < Aa1.shape[0]  # the reason: not controllable


def test_frequency_shaped_controller_runs_exactly_through_simulate_with_two_inputs_and_outputs():
    rng = np.random.default_rng(5)
    n, m, p = 4, 2, 2
    A, B, C = random_system(rng, n, m, p, scale=0.9)
    model = obdsmc.Model(A, B, C, 0.02)
    filters = some_filters(2, 0.02)
    fs = obdsmc.frequency_shaped_lqsmc(model, C, filters, np.eye(n), [10.0, 2.0])
    H = obdsmc.ltr_observer(A, B, C, 1.0)
    K, phi = np.array([0.2, 0.3]), np.array([1.0, 0.5])
    steps = 120
    xd = np.zeros((steps + 2, n))  # a trajectory of the design model, driven by two sinusoids
    for k in range(steps + 1):
        xd[k + 1] = A @ xd[k] + B @ np.array([0.3 * np.sin(0.05 * k), 0.2 * np.cos(0.03 * k)])
    tr = obdsmc.simulate(fs.controller(H, K, phi), fs.desired_states(xd), plant=model)
    u, y = reference_loop_mimo(model, fs.G, H, K, phi, filters, C, xd, model, len(tr.u))
    np.testing.assert_allclose(tr.u, u, rtol=1e-9, atol=1e-9 * np.abs(u).max())
    np.testing.assert_allclose(tr.y, y, rtol=1e-9, atol=1e-9 * np.abs(y).max())


def test_frequency_shaped_bad_input_is_named_for_several_signals():
    rng = np.random.default_rng(9)
    A, B, C = random_system(rng, 4, 2, 2)
    model = obdsmc.Model(A, B, C, 0.02)
    W = obdsmc.resonant_filter(5.8, 0.2, 0.02)
    Q = np.eye(4)
    with pytest.raises(obdsmc.ShapeError, match="^weighting:"):
        obdsmc.frequency_shaped_lqsmc(model, C, [W, W, W], Q, 1.0)
    with pytest.raises(obdsmc.ParameterError, match="^weighting:"):
        obdsmc.frequency_shaped_lqsmc(model, C, [W, "band-pass"], Q, 1.0)  # type: ignore[list-item]
    with pytest.raises(obdsmc.ParameterError, match="^weighting:"):
        obdsmc.frequency_shaped_lqsmc(model, C, [], Q, 1.0)
    with pytest.raises(obdsmc.ShapeError, match="^weight:"):
        obdsmc.frequency_shaped_lqsmc(model, C, W, Q, [1.0, 2.0, 3.0])
    with pytest.raises(obdsmc.ShapeError, match="^weight:"):
        obdsmc.frequency_shaped_lqsmc(model, C, W, Q, np.ones((2, 2)))
    with pytest.raises(obdsmc.ParameterError, match="^weight:"):
        obdsmc.frequency_shaped_lqsmc(model, C, W, Q, [1.0, -2.0])
    with pytest.raises(obdsmc.ShapeError, match="^Cz:"):
        obdsmc.frequency_shaped_lqsmc(model, C[:, :3], W, Q, 1.0)
    fs = obdsmc.frequency_shaped_lqsmc(model, C, W, Q, 1.0)
    with pytest.raises(obdsmc.ShapeError, match="^H:"):
        fs.controller(np.zeros(4), 0.2, 1.0)
