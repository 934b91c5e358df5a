"""Chapter 5's three directions for m inputs and p outputs (m, p in {1, 2, 3}), each result checked against a
computation that does not use the routine: scipy's Lyapunov and Riccati solvers, python-control's frequency
responses, NumPy singular values, central differences, a plain NumPy loop with explicit weighting filters; on
seeded random systems."""

import control
import numpy as np
import pytest
import scipy.linalg as sla

import obdsmc

SEEDS = range(6)


def random_system(rng, n, m, p, scale=1.1):
    A = rng.uniform(-1, 1, (n, n)) * scale / np.sqrt(n)
    B = rng.uniform(-1, 1, (n, m))
    C = rng.uniform(-1, 1, (p, n))
    return A, B, C


def squeeze(x, rows):
    """The public shape of a (rows, n) result: 1-D for one row."""
    return x[0] if rows == 1 else x


# --------------------------------------------------------------------------------------------------------------
# 1. The equivalent-control penalty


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
            fd = (cost_scipy_for_m_inputs(A, B, Q, R, Gn + h * D, X0) - cost_scipy_for_m_inputs(A, B, Q, R, Gn - h * D, X0)) / (2 * h)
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


# --------------------------------------------------------------------------------------------------------------
# 2. LTR


def kalman_scipy_for_p_outputs(A, C, Qn, Rn):
    P = sla.solve_discrete_are(A.T, C.T, Qn, Rn)
    return A @ P @ C.T @ np.linalg.inv(C @ P @ C.T + Rn)


@pytest.mark.parametrize("m", [1, 2, 3])
@pytest.mark.parametrize("p", [1, 2, 3])
def test_ltr_observer_is_the_kalman_gain_with_fictitious_input_noise_for_m_inputs_and_p_outputs(m, p):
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


# --------------------------------------------------------------------------------------------------------------
# 3. Frequency-shaped surfaces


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
