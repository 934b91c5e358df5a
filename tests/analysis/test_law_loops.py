"""The loop analysis under the other switching laws: Su et al.'s law with its memory (and the super-twisting law,
which is Su et al.'s inside its band), Bartoszewicz's and the implicit law as boundary-layer loops, Gao's law
refused.

Checked against a loop matrix built here column by column from a one-step recursion of the law's own equations
(with the memory ``r``), against the theory (on an exact model without delay Su et al.'s law leaves the sliding
modes, ``2 m`` zeros and the observer), and against small-signal simulations that follow the matrix."""

from __future__ import annotations

import numpy as np
import pytest

import obdsmc

from numerics import match_distance, random_loop, user_shapes

CHANNELS = [(m, p) for m in (1, 2, 3) for p in (1, 2, 3)]
TS = 0.05


def su_step(A, B, C, G, H, Ap, Bp, Cp, d, din, zeta):
    """One sample of the loop in regulation under Su et al.'s law, from ``zeta(k) = [x; xh; u(k-1) ... u(k-Du);
    y(k-1) ... y(k-d); r(k-1)]``, written from the law's equations: ``eq = G (I - A) xh``, ``s = -G xh``,
    ``a = (G B)^-1 (eq + s)``, ``u = a + (G B)^-1 s + r(k-1)``, ``r(k) = u - a``."""
    n, m = B.shape
    p, n_p, du = C.shape[0], Ap.shape[0], max(d, din)
    x, xh = zeta[:n_p], zeta[n_p:n_p + n]
    u_past = zeta[n_p + n:n_p + n + m * du].reshape(du, m)
    y_past = zeta[n_p + n + m * du:n_p + n + m * du + p * d].reshape(d, p)
    r = zeta[n_p + n + m * du + p * d:]
    s = -G @ xh
    a = np.linalg.solve(G @ B, G @ (xh - A @ xh) + s)
    u = a + np.linalg.solve(G @ B, s) + r
    u_hist = np.vstack([u, u_past])  # u_hist[j] = u(k - j)
    y_hist = np.vstack([Cp @ x, y_past])
    x_next = Ap @ x + Bp @ u_hist[din]
    xh_next = (A - H @ C) @ xh + B @ u_hist[d] + H @ y_hist[d]
    return np.concatenate([x_next, xh_next, u_hist[:du].ravel(), y_hist[:d].ravel(), u - a])


def su_loop_matrix(A, B, C, G, H, Ap, Bp, Cp, d, din):
    n, m = B.shape
    dim = Ap.shape[0] + n + m * max(d, din) + C.shape[0] * d + m
    eye = np.eye(dim)
    return np.column_stack([su_step(A, B, C, G, H, Ap, Bp, Cp, d, din, eye[:, j]) for j in range(dim)])


def case(m, p, seed=0, n=4):
    rng = np.random.default_rng(500 + 10 * m + p + seed)
    A, B, C, G, H = random_loop(rng, n, m, p)
    b, c = user_shapes(B, C)
    model = obdsmc.Model(A, b, c, TS)
    G = G[0] if m == 1 else G
    H = H[:, 0] if p == 1 else H
    return rng, (A, B, C, np.atleast_2d(G), H.reshape(n, p)), obdsmc.Controller(model, G, H, 0.25, 1.0, law="su")


@pytest.mark.parametrize("m,p", CHANNELS)
@pytest.mark.parametrize("d,din", [(0, 0), (1, 0), (0, 2), (2, 1)])
def test_su_loop_matrix_is_the_recursion_of_the_law(m, p, d, din):
    rng, (A, B, C, G, H), ctl = case(m, p)
    Ap = A * (1 + 0.05 * rng.standard_normal(A.shape))
    plant = obdsmc.Model(Ap, ctl.model.B, ctl.model.C, TS)
    lm = obdsmc.loop_matrix(ctl, plant=plant, observer_delay=d, input_delay=din)
    want = su_loop_matrix(A, B, C, G, H, Ap, B, C, d, din)
    np.testing.assert_allclose(lm.matrix, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    n = A.shape[0]
    assert lm.layout["law"] == slice(want.shape[0] - m, want.shape[0])
    assert lm.layout["estimate"] == slice(n, 2 * n)
    rho = obdsmc.stability(ctl, plant=plant, observer_delay=d, input_delay=din).rho
    assert rho == pytest.approx(max(abs(np.linalg.eigvals(want))), rel=1e-9)


@pytest.mark.parametrize("m", [1, 2, 3])
def test_su_on_an_exact_model_keeps_the_sliding_modes_and_adds_2m_zeros(m):
    """``s(k+1) = delta(k) - delta(k-1)``: without a disturbance ``s`` and the estimate settle in two samples, so the
    nominal spectrum is the surface's ``n - m`` poles, ``2 m`` zeros and the observer's poles."""
    rng = np.random.default_rng(70 + m)
    n = 5
    A, B, C, _, _ = random_loop(rng, n, m, 2)
    poles = np.linspace(0.55, 0.55 + 0.1 * (n - m - 1), n - m)
    G = obdsmc.place_g(A, B[:, 0] if m == 1 else B, poles)
    observer = np.linspace(0.1, 0.3, n)
    H = obdsmc.observer_gain(A, C, observer)
    ctl = obdsmc.Controller(obdsmc.Model(A, B[:, 0] if m == 1 else B, C, TS), G, H, 0.25, 1.0, law="su")
    st = obdsmc.stability(ctl)
    want = np.concatenate([poles, np.zeros(2 * m), observer])
    # a defective zero of multiplicity 2 moves by about sqrt(eps)
    assert match_distance(st.eigenvalues, want) < 1e-6
    assert st.dominant_part in ("A_eq", "observer")


@pytest.mark.parametrize("m,p", [(1, 1), (2, 2), (3, 1)])
@pytest.mark.parametrize("law", ["su", "super_twisting"])
def test_a_small_signal_run_follows_the_matrix_from_the_second_sample(m, p, law):
    """The estimate starts at ``dh(0) = 0`` (a one-sample transient): from ``k = 1`` the simulation is ``M^k``;
    the super-twisting law inside its band (``|zeta| <= k2 Ts^2 = 0.125`` here, the signals about 1e-6) is
    Su et al.'s law, and its loop matrix theirs."""
    rng, (A, B, C, G, H), ctl = case(m, p, seed=3)
    if law == "super_twisting":
        st = obdsmc.Controller(ctl.model, ctl.G, ctl.H, 0.25, 1.0, law=law, k1=2.0, k2=50.0)
        np.testing.assert_array_equal(obdsmc.loop_matrix(st, observer_delay=1).matrix,
                                      obdsmc.loop_matrix(ctl, observer_delay=1).matrix)
        assert obdsmc.stability(st, input_delay=2).rho == obdsmc.stability(ctl, input_delay=2).rho
        ctl = st
    d = 1
    lm = obdsmc.loop_matrix(ctl, observer_delay=d)
    n, steps = A.shape[0], 25
    x0, xh0 = 1e-6 * rng.standard_normal(n), 1e-6 * rng.standard_normal(n)
    tr = obdsmc.simulate(ctl, np.zeros((steps + 1, n)), x0=x0, xh0=xh0, observer_delay=d)
    u0 = np.atleast_1d(np.asarray(tr.u)[0])
    z = np.concatenate([tr.x[1], tr.xh[1], u0, C @ x0, np.zeros(m)])
    for k in range(1, steps):
        scale = np.abs(z).max()
        np.testing.assert_allclose(z[:n], tr.x[k], atol=1e-12 * scale)
        np.testing.assert_allclose(z[n:2 * n], tr.xh[k], atol=1e-12 * scale)
        z = lm.matrix @ z


def test_su_delay_margin_is_the_scan_and_the_frequency_method_refuses_it():
    m = obdsmc.models.flexible_beam()
    H = obdsmc.observer_gain(m.A, m.C, [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j])
    G = obdsmc.lqsmc(m.A, m.B, np.diag([1.0, 1.0, 1.0, 1.0]))
    su = obdsmc.Controller(m, G, H, 0.25, 1.0, law="su")
    dm = obdsmc.delay_margin(su, kind="input", max_delay=6)
    assert dm.method == "scan"
    rhos = [obdsmc.stability(su, input_delay=j).rho for j in range(7)]
    np.testing.assert_array_equal(dm.rho, rhos)
    with pytest.raises(obdsmc.ParameterError, match=r"^law: the frequency-response margin .*law='su' has a "
                                                    r"memory .*rho=True"):
        obdsmc.delay_margin(su, kind="input", max_delay=6, rho=False)


@pytest.mark.parametrize("m,p", [(1, 1), (2, 3), (3, 2)])
def test_bartoszewicz_is_analysed_as_the_boundary_layer_loop_with_k_equal_to_phi(m, p):
    rng, (A, B, C, G, H), su = case(m, p, seed=5)
    one = (lambda v: float(v[0])) if m == 1 else (lambda v: v)
    kw = {"d_lower": one(-0.01 * np.ones(m)), "d_upper": one(0.02 * np.ones(m)), "reaching_steps": 4}
    ctl = obdsmc.Controller(su.model, su.G, su.H, 0.25, 0.5, law="bartoszewicz", **kw)
    bl = obdsmc.Controller(su.model, su.G, su.H, 0.5, 0.5)
    for d in (0, 2):
        np.testing.assert_array_equal(obdsmc.loop_matrix(ctl, observer_delay=d).matrix,
                                      obdsmc.loop_matrix(bl, observer_delay=d).matrix)
    st = obdsmc.stability(ctl)
    assert st.rho == obdsmc.stability(bl).rho


def test_gao_and_the_analyses_that_model_only_the_boundary_layer_refuse_su():
    rng, _, su = case(1, 1)
    gao = obdsmc.Controller(su.model, su.G, su.H, 0.25, 1.0, law="gao", q=2.0, epsilon=0.2)
    for fn in (obdsmc.loop_matrix, obdsmc.stability, obdsmc.delay_margin):
        with pytest.raises(obdsmc.ParameterError, match=r"^controller: the loop analysis .*law='gao'.* switches "
                                                        r"eps T sgn\(s\)"):
            fn(gao)
    pytest.importorskip("cvxpy")
    with pytest.raises(obdsmc.ParameterError, match=r"^controller: .*boundary-layer law \(3\.3\) only; .*law='su'"):
        obdsmc.band(su, 0.01)
