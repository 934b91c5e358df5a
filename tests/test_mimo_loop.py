"""The loop with m inputs and p outputs: simulate against an independent NumPy loop, sweeps
bit for bit against simulate, the loop matrix against one built in NumPy and ρ against long runs, and the errors.

The designs are hand-made: a surface ``G = Bᵀ + 0.3 R`` (so that ``G B`` is well conditioned) and an observer gain
placed on the dual with ``scipy.signal.place_poles`` — not obdsmc's own design routines.
"""

import numpy as np
import pytest
from scipy import signal

import obdsmc
from numerics import numpy_loop, numpy_loop_matrix, random_loop, user_shapes

# The desired states below are arbitrary test signals, not trajectories of the model.
pytestmark = pytest.mark.filterwarnings("ignore::obdsmc.ReferenceWarning")






def close(a, b, rel=1e-12):
    scale = max(1.0, float(np.max(np.abs(b))))
    assert np.max(np.abs(a - b)) <= rel * scale, np.max(np.abs(a - b)) / scale


CASES = [  # n, n_p, m, p, d, d_in, d_c, predictor, limited
    (4, 4, 2, 2, 0, 0, 0, False, False),
    (4, 4, 2, 1, 1, 0, 0, False, True),
    (3, 3, 2, 3, 0, 1, 0, False, False),
    (5, 6, 3, 2, 2, 1, 0, False, True),
    (4, 4, 2, 2, 0, 0, 2, False, False),
    (4, 5, 2, 2, 2, 1, 1, True, True),
    (6, 6, 3, 3, 3, 0, 0, True, False),
    (4, 4, 1, 2, 1, 1, 0, False, False),
]


@pytest.mark.parametrize("n, n_p, m, p, d, din, dc, predictor, limited", CASES)
def test_simulate_matches_an_independent_numpy_loop(n, n_p, m, p, d, din, dc, predictor, limited):
    rng = np.random.default_rng(1000 * n + 100 * m + 10 * p + d + din + dc)
    A, B, C, G, H = random_loop(rng, n, m, p)
    mdl = obdsmc.Model(A, *user_shapes(B, C), 0.05)
    # A true plant of another order (n_p > n) or a perturbed one (n_p = n).
    if n_p == n:
        Ap, Bp, Cp = A * 1.02, B * 0.97, C.copy()
    else:
        Ap = rng.standard_normal((n_p, n_p))
        Ap *= 0.8 / max(abs(np.linalg.eigvals(Ap)))
        Bp, Cp = rng.standard_normal((n_p, m)), rng.standard_normal((p, n_p))
    plant = obdsmc.Model(Ap, *user_shapes(Bp, Cp), 0.05)
    K = 0.05 + 0.1 * rng.random(m)
    phi = 0.5 + rng.random(m)
    N = 120
    xd = np.outer(np.minimum(np.arange(N + 1) / 20, 1), rng.standard_normal(n))
    w = 0.05 * rng.standard_normal((N, m))
    v = 0.01 * rng.standard_normal((N, p))
    x0, xh0 = 0.1 * rng.standard_normal(n_p), 0.05 * rng.standard_normal(n)
    u_max = 0.5 + rng.random(m) if limited else None
    ctl = obdsmc.Controller(mdl, G if m > 1 else G[0], H if p > 1 else H[:, 0], K if m > 1 else K[0],
                            phi if m > 1 else phi[0])
    tr = obdsmc.simulate(ctl, xd, plant=plant, observer_delay=d, input_delay=din, computation_delay=dc,
                         predictor=predictor, x0=x0, xh0=xh0, disturbance=w if m > 1 else w[:, 0],
                         noise=v if p > 1 else v[:, 0], u_max=u_max, divergence_bound=1e4)
    # Some random loops (with unseen input delays) diverge: the recorded samples before it are compared.
    L = len(tr.t)
    assert L >= 25, f"diverged at {tr.diverged_at}: too few samples to compare"
    us, ys, ss, xs, xhs = (a[:L] for a in numpy_loop(A, B, C, G, H, K, phi, xd, Ap, Bp, Cp, d=d, din=din, dc=dc,
                                                      predictor=predictor, x0=x0, xh0=xh0, w=w, v=v,
                                                      u_max=u_max))
    assert tr.u.shape == ((L, m) if m > 1 else (L,)) and tr.s.shape == tr.u.shape
    assert tr.y.shape == ((L, p) if p > 1 else (L,))
    close(tr.u.reshape(L, m), us)
    close(tr.y.reshape(L, p), ys)
    close(tr.s.reshape(L, m), ss)
    close(tr.x, xs)
    close(tr.xh, xhs)
    if limited:
        assert np.all(np.abs(tr.u.reshape(L, m)) <= u_max)
        assert np.any(np.abs(tr.u.reshape(L, m)) == u_max), "the limit should act somewhere"


def test_one_input_and_output_keep_their_shapes_and_numbers():
    """m = p = 1 given as (n, 1) / (1, n) matrices is the single-input model: 1-D arrays, the same bits."""
    rng = np.random.default_rng(5)
    A, B, C, G, H = random_loop(rng, 3, 1, 1)
    xd = np.outer(np.minimum(np.arange(61) / 10, 1), [1.0, 0.5, -0.2])
    one = obdsmc.Controller(obdsmc.Model(A, B[:, 0], C[0], 0.1), G[0], H[:, 0], 0.2, 0.7)
    two = obdsmc.Controller(obdsmc.Model(A, B, C, 0.1), G, H, [0.2], np.array([0.7]))
    a, b = obdsmc.simulate(one, xd, observer_delay=1), obdsmc.simulate(two, xd, observer_delay=1)
    assert a.u.shape == b.u.shape == (60,) and a.y.shape == (60,)
    assert a.u.tobytes() == b.u.tobytes() and a.y.tobytes() == b.y.tobytes()
    assert obdsmc.Model(A, B, C, 0.1).B.shape == (3,)


def test_sweep_points_equal_simulate_bit_for_bit():
    rng = np.random.default_rng(11)
    n, m, p = 4, 2, 2
    A, B, C, G, H = random_loop(rng, n, m, p)
    mdl = obdsmc.Model(A, *user_shapes(B, C), 0.05)
    ctl = obdsmc.Controller(mdl, G, H, [0.1, 0.2], [0.6, 0.9])
    xd = np.outer(np.minimum(np.arange(81) / 15, 1), rng.standard_normal(n))
    Gs = G[None] * (1 + 0.2 * rng.standard_normal((5, 1, 1)))
    Gs[2, 1] = 2 * Gs[2, 0]  # a singular G B: its points fail alone
    other = obdsmc.Model(A * 1.03, B, C, mdl.Ts)
    grid = {"G": Gs, "K": np.array([[0.1, 0.3], [0.0, 0.2], [0.2, 0.2]]), "phi": [0.5, 1.5],
            "observer_delay": [0, 1], "computation_delay": [0, 2], "plant": [mdl, other],
            "noise": [0.0, 0.02], "input_gain": [1.0, 0.9]}
    res = obdsmc.sweep(ctl, xd, grid=grid, zip=[("observer_delay", "computation_delay"), ("noise", "input_gain")],
                       disturbance=0.01 * rng.standard_normal((80, m)), u_max=[1.5, 2.5], seed=3, on_error="nan")
    assert res.failed.any() and not res.failed.all()
    names = list(res.metrics)
    checked = 0
    for idx in np.ndindex(*res.shape):
        if res.failed[idx]:
            continue
        tr = res.simulate(idx)
        want = obdsmc.metrics(tr, names)
        for name in names:
            got = res.metrics[name][idx]
            assert np.float64(got).tobytes() == np.float64(want[name]).tobytes(), (idx, name, got, want[name])
        checked += 1
    assert checked > 100
    assert "singular" in next(iter(res.reasons.values()))




@pytest.mark.parametrize("n, m, p, d, din", [(4, 2, 2, 0, 0), (4, 2, 2, 2, 1), (3, 2, 3, 1, 3), (5, 3, 1, 2, 0)])
def test_loop_matrix_matches_numpy_and_rho_matches_a_long_run(n, m, p, d, din):
    rng = np.random.default_rng(7 + n + 10 * d + din)
    A, B, C, G, H = random_loop(rng, n, m, p)
    mdl = obdsmc.Model(A, *user_shapes(B, C), 0.05)
    K, phi = 0.3 + 0.2 * rng.random(m), 1e12 * np.ones(m)  # a wide layer: the run stays linear
    K = K * phi
    ctl = obdsmc.Controller(mdl, G, H if p > 1 else H[:, 0], K, phi)
    lm = obdsmc.loop_matrix(ctl, observer_delay=d, input_delay=din)
    want = numpy_loop_matrix(A, B, C, G, H, K, phi, A, B, C, d, din)
    assert lm.matrix.shape == want.shape
    np.testing.assert_allclose(lm.matrix, want, rtol=1e-12, atol=1e-12)
    st = obdsmc.stability(ctl, observer_delay=d, input_delay=din)
    rho = max(abs(np.linalg.eigvals(want)))
    assert st.rho == pytest.approx(rho, rel=1e-9)
    # A long small-signal run grows (or decays) like rho^k: the slope of log |ζ(k)| over its second half, with
    # N samples short enough that the run stays within 1e-6 .. 1e10 (inside the layer, no underflow).
    N = int(min(1500, 16 / max(abs(np.log10(rho)), 1e-3)))
    tr = obdsmc.simulate(ctl, np.zeros((N + 1, n)), observer_delay=d, input_delay=din,
                         x0=1e-6 * rng.standard_normal(n), xh0=1e-6 * rng.standard_normal(n), divergence_bound=1e300)
    assert not tr.diverged and np.all(np.abs(tr.s) < phi[0])  # inside the layer: the linear regime
    logs = np.log(np.linalg.norm(np.hstack([tr.x, tr.xh]), axis=1))
    k = np.arange(N)[N // 2:]
    rate = np.exp(np.polyfit(k, logs[N // 2:], 1)[0])
    assert rate == pytest.approx(rho, rel=1e-2)


def test_delay_margin_of_a_two_input_loop():
    """Two decoupled channels: the margin is the smaller of the two scalar loops' margins."""
    mdl = obdsmc.Model(np.diag([0.95, 0.9]), np.eye(2), np.eye(2), 0.1)
    both = obdsmc.Controller(mdl, np.eye(2), np.diag([0.5, 0.4]), [0.9, 0.6], 1.0)
    margin = obdsmc.delay_margin(both, max_delay=30)
    singles = []
    for i in range(2):
        one = obdsmc.Model([[mdl.A[i, i]]], [1.0], [1.0], 0.1)
        ctl = obdsmc.Controller(one, [1.0], [[0.5, 0.4][i]], [0.9, 0.6][i], 1.0)
        singles.append(obdsmc.delay_margin(ctl, max_delay=30))
    np.testing.assert_allclose(margin.rho, np.maximum(singles[0].rho, singles[1].rho), rtol=1e-9)
    assert margin.margin == min(s.margin for s in singles)


def test_bad_multi_input_arguments_are_named():
    rng = np.random.default_rng(2)
    A, B, C, G, H = random_loop(rng, 4, 2, 2)
    mdl = obdsmc.Model(A, *user_shapes(B, C), 0.05)
    with pytest.raises(obdsmc.ShapeError, match=r"^G: must have shape \(m, n\) = \(2, 4\)"):
        obdsmc.Controller(mdl, G[:1], H, 0.1, 1.0)
    with pytest.raises(obdsmc.ShapeError, match=r"^H: must have shape \(n, p\) = \(4, 2\)"):
        obdsmc.Controller(mdl, G, H[:, :1], 0.1, 1.0)
    with pytest.raises(obdsmc.ShapeError, match=r"^K: must be a number or have one value per input \(m = 2\)"):
        obdsmc.Controller(mdl, G, H, [0.1, 0.2, 0.3], 1.0)
    with pytest.raises(obdsmc.ParameterError, match=r"^phi\[1\]: the boundary-layer thickness must be positive"):
        obdsmc.Controller(mdl, G, H, 0.1, [1.0, 0.0])
    singular = np.vstack([G[0], 2 * G[0]])
    with pytest.raises(obdsmc.SurfaceError, match=r"G B \(2x2\) is singular to working precision: its smallest "
                                                  r"singular value is .*cond\(G B\)"):
        obdsmc.Controller(mdl, singular, H, 0.1, 1.0)
    ctl = obdsmc.Controller(mdl, G, H, 0.1, 1.0)
    xd = np.zeros((11, 4))
    with pytest.raises(obdsmc.ShapeError, match=r"^disturbance: must have one row of 2 values .*\(10, 2\)"):
        obdsmc.simulate(ctl, xd, disturbance=np.zeros(10))
    with pytest.raises(obdsmc.ShapeError, match=r"^u_max: must be a number or have one value per input"):
        obdsmc.simulate(ctl, xd, u_max=[1.0, 2.0, 3.0])
    with pytest.raises(obdsmc.ParameterError, match=r"^u_max\[1\]: the actuator limit must be positive"):
        obdsmc.simulate(ctl, xd, u_max=[1.0, -2.0])
    one_input = obdsmc.Model(A, B[:, 0], C, mdl.Ts)
    with pytest.raises(obdsmc.ShapeError, match=r"plant B: has 1 inputs \(columns\); the design model's B has 2"):
        obdsmc.simulate(ctl, xd, plant=one_input)
    # Q axes design (m, n) surfaces now (tests/test_mimo_sweep_axes.py); a weight of the wrong order is named.
    with pytest.raises(obdsmc.ObdsmcError, match=r"grid\['Q'\]"):
        obdsmc.sweep(ctl, xd, grid={"Q": [np.eye(3)]})
    with pytest.raises(obdsmc.ShapeError, match=r"^grid\['G'\]: must have shape \(M, 2, 4\)"):
        obdsmc.sweep(ctl, xd, grid={"G": G})
    with pytest.raises(obdsmc.ShapeError, match=r"^C: must have shape \(p, n\) with n = 4 .*strictly proper"):
        obdsmc.Model(A, B, np.ones((2, 3)), 0.1)


def test_channel_metrics_add_up_to_the_totals():
    rng = np.random.default_rng(4)
    A, B, C, G, H = random_loop(rng, 4, 2, 3)
    ctl = obdsmc.Controller(obdsmc.Model(A, *user_shapes(B, C), 0.05), G, H, [0.1, 0.2], [0.5, 0.8])
    xd = np.outer(np.minimum(np.arange(101) / 20, 1), rng.standard_normal(4))
    tr = obdsmc.simulate(ctl, xd, noise=0.01, seed=1)
    total = obdsmc.metrics(tr, ["ise", "iae", "effort", "max_abs_u", "max_abs_e", "in_layer"])
    per = obdsmc.channel_metrics(tr, ["ise", "iae", "effort", "max_abs_u", "max_abs_e"])
    assert per["ise"].shape == (3,) and per["effort"].shape == (2,)
    for name in ("ise", "iae", "effort"):
        assert per[name].sum() == pytest.approx(total[name], rel=1e-12)
    for name in ("max_abs_u", "max_abs_e"):
        assert per[name].max() == total[name]
    e = tr.y - tr.y_desired
    np.testing.assert_allclose(per["ise"], (e ** 2).sum(axis=0), rtol=1e-12)
    s_in = np.all(np.abs(tr.s) <= np.array([0.5, 0.8]), axis=1)
    assert total["in_layer"] == pytest.approx(s_in.mean())


TWO_INPUT_TOML = """
[model]
A = [[0.9, 0.1, 0.0], [0.0, 0.8, 0.1], [0.0, 0.0, 0.7]]
B = [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]
C = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
Ts = 0.1
[design]
G = [[1.0, 0.5, 0.0], [0.0, 0.2, 1.0]]
K = [0.1, 0.2]
phi = 1.0
[observer]
H = [[0.5, 0.0], [0.1, 0.1], [0.0, 0.4]]
[simulation]
steps = 60
x0 = [1.0, -1.0, 0.5]
u_max = [2.0, 3.0]
observer_delay = 1
[grid]
K = [[0.1, 0.2], [0.3, 0.0]]
observer_delay = [0, 1, 2]
"""


def test_cli_takes_matrix_b_c_g_k_phi(tmp_path):
    import csv

    from obdsmc import cli

    cfg = tmp_path / "two.toml"
    cfg.write_text(TWO_INPUT_TOML, encoding="utf-8")
    lines: list[str] = []
    paths = cli.run_config(cfg, tmp_path / "out", echo=lines.append)
    assert [p.name for p in paths] == ["two.csv", "two.png"]
    built = cli.load_config(cfg)
    ctl = built["controller"]
    assert (ctl.model.m, ctl.model.p) == (2, 2) and ctl.G.shape == (2, 3) and ctl.H.shape == (3, 2)
    tr = obdsmc.simulate(ctl, built["xd"], **built["sim"])
    with paths[0].open(encoding="utf-8") as f:
        rows = list(csv.reader(f))
    assert rows[0][:6] == ["k", "t", "y[0]", "y[1]", "y_desired[0]", "y_desired[1]"] and "u[1]" in rows[0]
    assert "s[1]" in rows[0]
    u2 = [float(r[rows[0].index("u[1]")]) for r in rows[1:]]
    np.testing.assert_allclose(u2, tr.u[:, 1], rtol=1e-11, atol=1e-300)
    assert any(line.startswith("G              [1, 0.5, 0]; [0, 0.2, 1]") for line in lines)
    sweep_paths = cli.run_sweep_config(cfg, tmp_path / "out", echo=lines.append)
    with sweep_paths[0].open(encoding="utf-8") as f:
        rows = list(csv.reader(f))
    assert len(rows) == 1 + 6 and rows[1][0] == "0.1 0.2"
    bad = tmp_path / "bad.toml"
    bad.write_text(TWO_INPUT_TOML.replace("K = [0.1, 0.2]\n", "K = [0.1, 0.2, 0.3]\n", 1), encoding="utf-8")
    with pytest.raises(cli.ConfigError, match=r"K.*must have 2 entries \(one per input, m = 2\)"):
        cli.load_config(bad)
