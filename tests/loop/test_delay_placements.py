"""The three delay placements and the predicting observer, in every layer: ``simulate``, sweeps, the loop matrix,
stability, the delay margin and the robust search.

- ``observer_delay = d``: ``u`` and ``y`` reach the observer ``d`` samples late (late observer data);
- ``input_delay = d_in``: the plant applies ``u(k - d_in)``, the observer is fed the computed ``u`` (unseen);
- ``computation_delay = d_c``: the plant applies ``u(k - d_c)``, the observer is fed that applied input (seen);
- ``predictor=True``: the law sees ``xp(k) = A^d xh(k) + sum_j A^(d-1-j) B u_c(k-d+j)``.

Everything is checked against constructions written here from those equations (full histories, no rings):
a NumPy loop, the loop matrix rebuilt column by column from the linear recursion, the growth of small-signal
runs; and on the beam of Chapter 4 against the thesis's pattern.
"""

from __future__ import annotations

import numpy as np
import pytest

import obdsmc

from thesis_designs import section_4_2_designs


def sat(z):
    return np.clip(z, -1.0, 1.0)


def numpy_loop(ctl, xd, plant, d, din, dc, predictor, x0, xh0, w=None, u_max=None):
    """The loop of the placements' equations with full histories: returns ``(x, xh, u)``."""
    m = ctl.model
    p = m if plant is None else plant
    steps = xd.shape[0] - 1
    F = m.A - np.outer(ctl.H, m.C)
    x, xh = np.array(x0, float), np.array(xh0, float)
    us, ys, X, XH = [], [], [], []

    def u_at(i):
        return us[i] if i >= 0 else 0.0

    def uc(i):  # the applied input u_c(i) = u(i - d_c)
        return u_at(i - dc)

    for k in range(steps):
        X.append(x.copy())
        y = p.C @ x
        if k >= 1:
            j = k - 1 - d
            xh = F @ xh + m.B * uc(j) + ctl.H * (ys[j] if j >= 0 else 0.0)
        XH.append(xh.copy())
        est = xh.copy()
        if predictor:
            for j in range(k - d, k):
                est = m.A @ est + m.B * uc(j)
        s = ctl.G @ (xd[k] - est)
        u = (ctl.G @ ((np.eye(m.n) - m.A) @ est + xd[k + 1] - xd[k]) + ctl.K * sat(s / ctl.phi)) / (ctl.G @ m.B)
        if u_max is not None:
            u = float(np.clip(u, -u_max, u_max))
        us.append(u)
        ys.append(y)
        x = p.A @ x + p.B * (u_at(k - dc - din) + (0.0 if w is None else w[k]))
    return np.array(X), np.array(XH), np.array(us)


def model_xd(m, rng, steps, size=0.3):
    """A desired trajectory of the model: ``xd(k+1) = A xd(k) + B r(k)`` from random inputs."""
    xd = np.zeros((steps + 1, m.n))
    xd[0] = size * rng.standard_normal(m.n)
    for k in range(steps):
        xd[k + 1] = m.A @ xd[k] + m.B * size * rng.standard_normal()
    return xd


def random_controller(rng, n, gamma=0.6):
    m = obdsmc.Model(0.8 * rng.standard_normal((n, n)) / np.sqrt(n), rng.standard_normal(n),
                     rng.standard_normal(n), 0.1)
    G = obdsmc.place_g(m.A, m.B, np.linspace(-0.4, 0.4, n - 1)) if n > 1 else np.ones(1)
    H = obdsmc.observer_gain(m.A, m.C, np.linspace(-0.3, 0.5, n))
    return obdsmc.Controller(m, G, H, 1.0 - gamma, 1.0)


CASES = [  # n, n_p, d, d_in, d_c, predictor
    (3, 3, 0, 0, 2, False), (3, 3, 2, 0, 0, True), (2, 4, 1, 2, 3, False), (3, 5, 3, 1, 2, True),
    (4, 4, 0, 0, 1, True), (2, 2, 4, 0, 0, True), (1, 2, 2, 1, 1, True), (3, 3, 1, 3, 0, False),
]


@pytest.mark.parametrize("n, n_p, d, din, dc, pred", CASES)
def test_simulate_is_the_numpy_loop(n, n_p, d, din, dc, pred):
    rng = np.random.default_rng([n, n_p, d, din, dc, pred])
    ctl = random_controller(rng, n)
    plant = None if n == n_p else obdsmc.Model(0.5 * rng.standard_normal((n_p, n_p)) / np.sqrt(n_p),
                                               rng.standard_normal(n_p), rng.standard_normal(n_p), 0.1)
    steps = 80
    xd = model_xd(ctl.model, rng, steps)
    x0, xh0 = rng.standard_normal(n_p), rng.standard_normal(n)
    w = 0.05 * rng.standard_normal(steps)
    tr = obdsmc.simulate(ctl, xd, plant=plant, observer_delay=d, input_delay=din, computation_delay=dc,
                         predictor=pred, x0=x0, xh0=xh0, disturbance=w, u_max=3.0, divergence_bound=1e300)
    X, XH, U = numpy_loop(ctl, xd, plant, d, din, dc, pred, x0, xh0, w, u_max=3.0)
    scale = max(1.0, np.abs(U).max())
    np.testing.assert_allclose(tr.u, U, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(tr.x, X, rtol=0, atol=1e-9 * max(1.0, np.abs(X).max()))
    np.testing.assert_allclose(tr.xh, XH, rtol=0, atol=1e-9 * max(1.0, np.abs(XH).max()))


def test_the_placements_differ_and_old_runs_are_unchanged():
    rng = np.random.default_rng(5)
    ctl = random_controller(rng, 3)
    xd = model_xd(ctl.model, rng, 60)
    x0 = rng.standard_normal(3)
    base = obdsmc.simulate(ctl, xd, x0=x0, input_delay=2)
    same = obdsmc.simulate(ctl, xd, x0=x0, input_delay=2, computation_delay=0, predictor=True)  # no observer delay
    np.testing.assert_array_equal(base.u, same.u)
    seen = obdsmc.simulate(ctl, xd, x0=x0, computation_delay=2)
    assert not np.array_equal(base.u, seen.u)
    late = obdsmc.simulate(ctl, xd, x0=x0, observer_delay=2)
    assert not np.array_equal(late.u, seen.u)


def test_under_a_computational_delay_the_estimation_error_follows_the_observer_alone():
    """The thesis's sentence "correctly estimating": on an exact model with only a seen input delay,
    ``e(k) = x(k) - xh(k)`` obeys ``e(k) = (A - HC) e(k - 1)`` exactly (here to rounding); with the same delay
    unseen it does not."""
    ctl = section_4_2_designs()["lq_diag"]
    m = ctl.model
    F = m.A - np.outer(ctl.H, m.C)
    xd = obdsmc.xd_lqr(m, 400)
    x0 = np.array([0.05, 0, 0, 0])  # 5 cm the observer does not know
    for dc in (1, 3):
        tr = obdsmc.simulate(ctl, xd, x0=x0, computation_delay=dc)
        e = tr.x - tr.xh
        pred = e[:-1] @ F.T
        scale = max(1.0, np.abs(tr.x).max(), np.abs(tr.xh).max())  # e is a difference of these
        assert np.abs(e[1:] - pred).max() < 1e-13 * scale * len(e)
        unseen = obdsmc.simulate(ctl, xd, x0=x0, input_delay=dc)
        e2 = unseen.x - unseen.xh
        assert np.abs(e2[1:] - e2[:-1] @ F.T).max() > 1e-6


def test_the_predictor_recovers_the_state_on_an_exact_model():
    """With late observer data only, the prediction equals ``x(k)`` once the observer has converged: computed
    here from the recorded ``xh`` and ``u`` with the equations."""
    rng = np.random.default_rng(8)
    ctl = random_controller(rng, 3)
    m = ctl.model
    d, steps = 3, 120
    xd = np.zeros((steps + 1, 3))  # regulation (the random model is unstable: a reference would grow)
    tr = obdsmc.simulate(ctl, xd, observer_delay=d, predictor=True, x0=0.1 * rng.standard_normal(3))
    assert not tr.diverged
    u = np.concatenate([np.zeros(d), tr.u])
    for k in range(steps - 20, steps):
        z = tr.xh[k]
        for j in range(k - d, k):
            z = m.A @ z + m.B * u[d + j]
        np.testing.assert_allclose(z, tr.x[k], atol=1e-9)
    # and the observer state itself estimates x(k - d)
    np.testing.assert_allclose(tr.xh[-1], tr.x[-1 - d], atol=1e-9)


# ------------------------------------------------------------------------------------------------------------
# The loop matrix, rebuilt from the recursion
# ------------------------------------------------------------------------------------------------------------


def layer_gain(ctl):
    m = ctl.model
    return ctl.G @ (ctl.gamma * np.eye(m.n) - m.A) / (ctl.G @ m.B)


def loop_step(ctl, p, d, din, dc, pred, zeta):
    """One sample of the linear loop from ``zeta(k) = [x; xh; u(k-1..k-Du); y(k-1..k-d)]``, histories explicit."""
    m = ctl.model
    n, n_p, du = m.n, p.n, dc + max(d, din)
    x, xh = zeta[:n_p], zeta[n_p:n_p + n]
    u_past, y_past = zeta[n_p + n:n_p + n + du], zeta[n_p + n + du:]

    def u_hist(j):  # u(k - j), j >= 1
        return u_past[j - 1]

    est = xh.copy()
    if pred:
        for j in range(d):  # u_c(k-d+j) = u(k - d - dc + j)
            est = m.A @ est + m.B * u_hist(d + dc - j)
    u_now = layer_gain(ctl) @ est
    uh = np.concatenate([[u_now], u_past])
    yh = np.concatenate([[p.C @ x], y_past])
    x_next = p.A @ x + p.B * uh[dc + din]
    xh_next = (m.A - np.outer(ctl.H, m.C)) @ xh + m.B * uh[d + dc] + ctl.H * yh[d]
    return np.concatenate([x_next, xh_next, uh[:du], yh[:d]])


@pytest.mark.parametrize("n, n_p, d, din, dc, pred", CASES)
def test_loop_matrix_is_the_recursion(n, n_p, d, din, dc, pred):
    rng = np.random.default_rng([7, n, n_p, d, din, dc, pred])
    ctl = random_controller(rng, n)
    p = ctl.model if n == n_p else obdsmc.Model(rng.standard_normal((n_p, n_p)) / n_p, rng.standard_normal(n_p),
                                                rng.standard_normal(n_p), 0.1)
    lm = obdsmc.loop_matrix(ctl, plant=None if n == n_p else p, observer_delay=d, input_delay=din,
                            computation_delay=dc, predictor=pred)
    dim = n_p + n + dc + max(d, din) + d
    eye = np.eye(dim)
    M = np.column_stack([loop_step(ctl, p, d, din, dc, pred, eye[:, j]) for j in range(dim)])
    assert lm.matrix.shape == (dim, dim)
    np.testing.assert_allclose(lm.matrix, M, rtol=0, atol=1e-12 * max(1.0, np.abs(M).max()))
    assert (lm.computation_delay, lm.predictor) == (dc, pred)


BEAM = section_4_2_designs()
GROWTH = [(name, dc, False) for name in BEAM for dc in (1, 2)] + [(name, 0, True) for name in BEAM]


@pytest.mark.parametrize("name, dc, pred", GROWTH)
def test_rho_is_the_growth_of_a_long_small_signal_run(name, dc, pred):
    ctl = BEAM[name]
    d = 2 if pred else 0
    s = obdsmc.stability(ctl, observer_delay=d, computation_delay=dc, predictor=pred)
    rho = s.rho
    assert abs(np.log(rho)) > 5e-4
    steps = int(min(4000, max(600, 450 / abs(np.log(rho)))))
    scale, phi = (1e-140 if rho > 1 else 1e140), 1e150
    rng = np.random.default_rng(len(name) + dc)
    m = ctl.model
    wide = obdsmc.Controller(m, ctl.G, ctl.H, phi * (1.0 - ctl.gamma), phi)
    tr = obdsmc.simulate(wide, np.zeros((steps + 1, m.n)), observer_delay=d, computation_delay=dc, predictor=pred,
                         x0=scale * rng.standard_normal(m.n), xh0=scale * rng.standard_normal(m.n),
                         divergence_bound=1e300)
    assert not tr.diverged and np.all(np.abs(tr.s) < 1e-3 * phi)
    r = np.log(np.linalg.norm(np.hstack([tr.x, tr.xh]), axis=1))
    k = np.arange(r.size)
    est = float(np.exp(np.polyfit(k[r.size // 2:], r[r.size // 2:], 1)[0]))
    assert est == pytest.approx(rho, abs=1e-3)


def test_delay_margin_of_each_kind_is_its_stability_scan():
    for ctl in BEAM.values():
        for kind, key in (("computation", "computation_delay"), ("observer", "observer_delay")):
            for pred in (False, True):
                dm = obdsmc.delay_margin(ctl, kind=kind, max_delay=5, predictor=pred)
                want = [obdsmc.stability(ctl, predictor=pred, **{key: j}).rho for j in range(6)]
                np.testing.assert_allclose(dm.rho, want, rtol=1e-12)
                assert dm.kind == kind


def test_thesis_pattern_under_a_computational_delay():
    """One sample of seen plant-input delay: the manual design is unstable, both LQ designs stable, and
    ``diag(7000, 250, 1, 1)`` has the smaller rho (the thesis's Section 4.2.3-4.2.4 pattern)."""
    rho = {k: obdsmc.stability(c, computation_delay=1).rho for k, c in BEAM.items()}
    assert rho["manual"] > 1 > rho["lq_identity"] > rho["lq_diag"]
    xd = obdsmc.xd_lqr(BEAM["manual"].model, 500)
    runs = {k: obdsmc.simulate(c, xd, computation_delay=1) for k, c in BEAM.items()}
    assert runs["manual"].diverged and not runs["lq_identity"].diverged and not runs["lq_diag"].diverged


def test_the_predictor_restores_the_observer_delay_margin():
    """Late observer data destabilises every thesis design at two samples; with the predicting observer the loop
    on an exact model has the nominal spectrum for every delay (rho equal to the undelayed one)."""
    for ctl in BEAM.values():
        rho0 = obdsmc.stability(ctl).rho
        assert not obdsmc.stability(ctl, observer_delay=2).stable
        dm = obdsmc.delay_margin(ctl, max_delay=10, predictor=True)
        assert dm.margin == 10
        np.testing.assert_allclose(dm.rho, rho0, rtol=1e-6)


# ------------------------------------------------------------------------------------------------------------
# Sweeps and the robust search
# ------------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("pred", [False, True])
def test_sweep_points_are_their_simulate_runs_bit_for_bit(pred):
    ctl = BEAM["lq_diag"]
    xd = obdsmc.xd_lqr(ctl.model, 300)
    res = obdsmc.sweep(ctl, xd, grid={"computation_delay": [0, 1, 3], "observer_delay": [0, 2],
                                      "K": [0.1, 0.25]}, predictor=pred, x0=[0.05, 0, 0, 0])
    assert res.dims == ("computation_delay", "observer_delay", "K")
    for idx in np.ndindex(*res.shape):
        tr = res.simulate(idx)
        got = obdsmc.metrics(tr, list(res.metrics))
        for name in res.metrics:
            a, b = float(res.metrics[name][idx]), float(got[name])
            assert a == b or (np.isnan(a) and np.isnan(b)), (idx, name, a, b)
        cd, od, K = (res.coords[k][i] for k, i in zip(res.dims, idx))
        direct = obdsmc.simulate(obdsmc.Controller(ctl.model, ctl.G, ctl.H, float(K), ctl.phi),
                                 xd, observer_delay=int(od), computation_delay=int(cd), predictor=pred,
                                 x0=[0.05, 0, 0, 0])
        np.testing.assert_array_equal(tr.u, direct.u)


def test_robust_search_sees_the_computational_delay():
    m = BEAM["manual"].model
    H = BEAM["manual"].H
    r = obdsmc.robust_lqsmc(m, H, computation_delay=2, samples=200, rounds=2, seed=3)
    assert r.rho == pytest.approx(obdsmc.stability(r.controller, computation_delay=2).rho, rel=1e-12)
    r2 = obdsmc.robust_place_g(m, H, observer_delay=3, predictor=True, samples=200, rounds=2, seed=3)
    assert r2.rho == pytest.approx(obdsmc.stability(r2.controller, observer_delay=3, predictor=True).rho, rel=1e-12)
    assert r2.stable  # with the predictor the observer delay costs nothing on an exact model


@pytest.mark.parametrize("bad, exc", [(-1, obdsmc.ParameterError), (1.5, obdsmc.ParameterError)])
def test_bad_computation_delay_is_named(bad, exc):
    ctl = BEAM["manual"]
    xd = obdsmc.xd_lqr(ctl.model, 20)
    with pytest.raises(exc, match="computation_delay"):
        obdsmc.simulate(ctl, xd, computation_delay=bad)
    with pytest.raises(exc, match="computation_delay"):
        obdsmc.stability(ctl, computation_delay=bad)


def test_bad_predictor_is_named():
    ctl = BEAM["manual"]
    with pytest.raises(obdsmc.ParameterError, match="predictor"):
        obdsmc.simulate(ctl, obdsmc.xd_lqr(ctl.model, 20), predictor=1)  # type: ignore[arg-type]


def test_delay_margin_bad_kind_lists_the_three():
    with pytest.raises(obdsmc.ParameterError, match="'computation'"):
        obdsmc.delay_margin(BEAM["manual"], kind="plant")  # type: ignore[arg-type]


CONFIG = """
[model]
builtin = "flexible_beam"
[design]
poles = [0.5, 0.6, 0.7]
K = 0.3
phi = 1.0
[observer]
poles = ["0.744+0.667j", "0.744-0.667j", "0.985+0.015j", "0.985-0.015j"]
[simulation]
steps = 60
observer_delay = 2
computation_delay = 1
predictor = PRED
[grid]
computation_delay = [0, 1, 2]
"""


def test_the_command_line_passes_the_placements_and_the_predictor(tmp_path):
    import csv

    from obdsmc.cli import ConfigError, load_config, main

    cfg = tmp_path / "c.toml"
    cfg.write_text(CONFIG.replace("PRED", "true"), encoding="utf-8")
    built = load_config(cfg)
    assert built["sim"]["computation_delay"] == 1 and built["sim"]["predictor"] is True
    assert main(["sweep", str(cfg), "--out", str(tmp_path)]) == 0
    with (tmp_path / "c-sweep.csv").open(encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["computation_delay"] for r in rows] == ["0", "1", "2"]
    sim = {k: v for k, v in built["sim"].items() if k != "computation_delay"}
    for r in rows:
        tr = obdsmc.simulate(built["controller"], built["xd"], computation_delay=int(r["computation_delay"]), **sim)
        assert float(r["ise"]) == obdsmc.metrics(tr, "ise")["ise"]
    cfg.write_text(CONFIG.replace("PRED", "1"), encoding="utf-8")
    with pytest.raises(ConfigError, match="predictor"):
        load_config(cfg)


# ------------------------------------------------------------------------------------------------------------
# Review additions: the limits of the third placement, and the predictor where it has nothing to do
# ------------------------------------------------------------------------------------------------------------


def test_computation_delay_limits_are_named():
    """The same limits as the two older delays, each naming ``computation_delay``: MAX_DELAY for a run and a sweep
    axis, 2000 samples for a loop matrix and the robust search, the eigenvalue order (300) for ``stability``
    with the largest delay that fits; and the loop matrix at its limit is built."""
    from obdsmc import _core

    ctl = BEAM["manual"]
    m = ctl.model
    xd = obdsmc.xd_lqr(m, 20)
    top = _core.MAX_DELAY
    with pytest.raises(obdsmc.ParameterError, match=f"^computation_delay: .*{top}"):
        obdsmc.simulate(ctl, xd, computation_delay=top + 1)
    with pytest.raises(obdsmc.ParameterError, match=r"computation_delay'\]\[1\]"):
        obdsmc.sweep(ctl, xd, grid={"computation_delay": [0, top + 1]})
    for fn in (obdsmc.loop_matrix, obdsmc.stability):
        with pytest.raises(obdsmc.ParameterError, match="^computation_delay: .*2000"):
            fn(ctl, computation_delay=2001)
    with pytest.raises(obdsmc.ParameterError, match="^computation_delay"):
        obdsmc.robust_lqsmc(m, ctl.H, computation_delay=2001, samples=1, rounds=1)
    # 4 + 4 + d_c + max(1, 0) + 1 <= 300: at most 290 samples with one sample of late observer data
    with pytest.raises(obdsmc.ParameterError, match="^computation_delay: .*at most 290 samples"):
        obdsmc.stability(ctl, computation_delay=291, observer_delay=1)
    assert obdsmc.stability(ctl, computation_delay=290, observer_delay=1).eigenvalues.size == 300
    assert obdsmc.loop_matrix(ctl, computation_delay=2000).matrix.shape == (2008, 2008)
    with pytest.raises(obdsmc.ParameterError, match="^max_delay"):
        obdsmc.delay_margin(ctl, kind="computation", max_delay=2001, rho=True)


def test_a_run_at_max_delay_never_applies_an_input():
    """d = MAX_DELAY (longer than the run): the plant never receives a control, so it evolves freely from x0 while
    the law computes u; seen or unseen, the plant's states are the free response."""
    from obdsmc import _core

    ctl = BEAM["lq_diag"]
    m = ctl.model
    xd = obdsmc.xd_lqr(m, 40)
    x0 = np.array([0.05, 0, 0, 0])
    free = np.array([np.linalg.matrix_power(m.A, k) @ x0 for k in range(40)])
    for kw in (dict(computation_delay=_core.MAX_DELAY), dict(computation_delay=_core.MAX_DELAY // 2,
                                                              input_delay=_core.MAX_DELAY // 2)):
        tr = obdsmc.simulate(ctl, xd, x0=x0, **kw)
        np.testing.assert_allclose(tr.x, free, atol=1e-15)
        assert np.abs(tr.u).max() > 0
        if "input_delay" not in kw:  # seen: the observer is fed the applied input, zero
            _, XH, _ = numpy_loop(ctl, xd, None, 0, 0, _core.MAX_DELAY, False, x0, np.zeros(4))
            np.testing.assert_allclose(tr.xh, XH, atol=1e-12)


@pytest.mark.parametrize("dc, din", [(2, 0), (0, 2), (1, 1)])
def test_the_predictor_without_late_observer_data_changes_nothing(dc, din):
    """``predictor=True`` propagates over ``observer_delay`` only: with a plant-input delay alone it is the plain
    loop, in the run and in the loop matrix (it does not compensate a plant-input delay)."""
    ctl = BEAM["lq_identity"]
    xd = obdsmc.xd_lqr(ctl.model, 100)
    kw = dict(computation_delay=dc, input_delay=din)
    a = obdsmc.simulate(ctl, xd, x0=[0.05, 0, 0, 0], **kw)
    b = obdsmc.simulate(ctl, xd, x0=[0.05, 0, 0, 0], predictor=True, **kw)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(obdsmc.loop_matrix(ctl, **kw).matrix,
                                  obdsmc.loop_matrix(ctl, predictor=True, **kw).matrix)


def _open_loop_gain(ctl, p, d, din, dc, pred, z):
    """T(z): from u to L xp around the loop, from transfer functions (no state layout): the plant sees
    z^-(d_c + d_in) u, the observer z^-(d + d_c) u and z^-d y, the predictor adds sum_i A^(i-1) B z^-(i + d_c) u."""
    m = ctl.model
    n = m.n
    F = m.A - np.outer(ctl.H, m.C)
    X = np.linalg.solve(z * np.eye(p.n) - p.A, p.B) * z ** -(dc + din)
    Xh = np.linalg.solve(z * np.eye(n) - F, m.B * z ** -(d + dc) + ctl.H * z ** -d * (p.C @ X))
    if pred:
        Xh = np.linalg.matrix_power(m.A, d) @ Xh + sum(
            (np.linalg.matrix_power(m.A, i - 1) @ m.B * z ** -(i + dc) for i in range(1, d + 1)), np.zeros(n))
    return layer_gain(ctl) @ Xh


@pytest.mark.parametrize("n, n_p, d, din, dc, pred", CASES)
def test_loop_matrix_has_the_return_difference_of_the_loop(n, n_p, d, din, dc, pred):
    """Independently of the state layout: the loop is a single-input loop around u, so
    det(zI - M) = det(zI - Ap) det(zI - A + HC) z^(Du + d) (1 - T(z)) for every z."""
    rng = np.random.default_rng([11, n, n_p, d, din, dc, pred])
    ctl = random_controller(rng, n)
    p = ctl.model if n == n_p else obdsmc.Model(rng.standard_normal((n_p, n_p)) / n_p, rng.standard_normal(n_p),
                                                rng.standard_normal(n_p), 0.1)
    M = obdsmc.loop_matrix(ctl, plant=None if n == n_p else p, observer_delay=d, input_delay=din,
                           computation_delay=dc, predictor=pred).matrix
    F = ctl.model.A - np.outer(ctl.H, ctl.model.C)
    lines = dc + max(d, din) + d
    for z in (1.3 + 0.4j, -1.1 + 0.9j, 0.2 - 1.4j):
        lhs = np.linalg.det(z * np.eye(M.shape[0]) - M)
        rhs = (np.linalg.det(z * np.eye(p.n) - p.A) * np.linalg.det(z * np.eye(n) - F) * z ** lines
               * (1 - _open_loop_gain(ctl, p, d, din, dc, pred, z)))
        assert abs(lhs - rhs) <= 1e-9 * abs(rhs)
