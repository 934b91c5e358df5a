"""Three more switching laws side by side with the boundary-layer law (3.3): Su, Drakunov & Özgüner's O(T²) law
(``law="su"``), Bartoszewicz's switching-free reaching law (``law="bartoszewicz"``) and the implicit
(Euler-backward) sign law (``law="implicit"``).

Each law against a NumPy transcription of its equations as docs/guide/laws.rst writes them (in the sliding
variables, ``G B`` solved at every sample) for ``m, p`` in {1, 2, 3}, with a mismatched plant, a disturbance and
an active ``u_max``, with the three delay placements on the beam; against its own prediction of ``s`` (the band);
sweeps against ``simulate`` bit for bit; its parameters and the analyses that do not model it refused by name.
"""

from __future__ import annotations

import numpy as np
import pytest

import obdsmc
from obdsmc import _core, _scenario
import law_cases
from law_cases import double_integrator, effect_on_s, law_case, one
from numerics import assert_matches, flat, user_shapes

CHANNELS = [(m, p) for m in (1, 2, 3) for p in (1, 2, 3)]
LAWS = ("su", "bartoszewicz", "implicit")
TS = 0.05


def transcribed_loop(A, B, C, G, H, xd, *, law, K=None, dl=None, du=None, kstar=None, Ap=None, Bp=None, Cp=None,
                     d=0, din=0, dc=0, x0=None, xh0=None, w=None, u_max=None):
    """The loop written from its equations, ``s = G (xd - xh)``, ``eq = G ((I - A) xh + xd(k+1) - xd(k))``:

    * ``su``: ``sigma(k) = s(k) + eq(k) - G B u(k)`` predicts ``s(k+1)``; the estimate is
      ``dh(k) = s(k) - sigma(k-1)`` (``dh(0) = 0``) and ``G B u = eq + s + dh``;
    * ``bartoszewicz``: ``s_d(k+1) = s(0) max(k* - k - 1, 0) / k*`` and ``G B u = eq + s - s_d(k+1) + (dl + du)/2``;
    * ``implicit``: ``G B u = eq + clip(s, -K, K)``;

    then ``u`` clipped to ``u_max``. Returns ``u, y, s``."""
    Ap, Bp, Cp = (A if Ap is None else Ap), (B if Bp is None else Bp), (C if Cp is None else Cp)
    n, m = B.shape
    p = C.shape[0]
    N = xd.shape[0] - 1
    x = np.zeros(Ap.shape[0]) if x0 is None else np.array(x0, float)
    xh = np.zeros(n) if xh0 is None else np.array(xh0, float)
    GB = G @ B
    us, ys, ss = [], [], []
    sigma = s0 = None

    def u_at(i):
        return us[i] if i >= 0 else np.zeros(m)

    for k in range(N):
        y = Cp @ x
        if k >= 1:
            j = k - 1 - d
            xh = (A - H @ C) @ xh + B @ u_at(j - dc) + H @ (ys[j] if j >= 0 else np.zeros(p))
        s = G @ (xd[k] - xh)
        eq = G @ ((np.eye(n) - A) @ xh + xd[k + 1] - xd[k])
        if law == "su":
            dh = np.zeros(m) if k == 0 else s - sigma
            target = eq + s + dh
        elif law == "bartoszewicz":
            s0 = s.copy() if k == 0 else s0
            target = eq + s - s0 * max(kstar - k - 1, 0) / kstar + 0.5 * (dl + du)
        else:
            target = eq + np.clip(s, -K, K)
        u = np.linalg.solve(GB, target)
        if u_max is not None:
            u = np.clip(u, -u_max, u_max)
        sigma = s + eq - GB @ u
        us.append(u)
        ys.append(y)
        ss.append(s)
        x = Ap @ x + Bp @ (u_at(k - din - dc) + (0 if w is None else w[k]))
    return np.array(us), np.array(ys), np.array(ss)


def case(m, p, seed=0, n=3, steps=60):
    rng = np.random.default_rng(1000 + 100 * m + 10 * p + seed)
    return (rng, *law_case(rng, m, p, TS, n, steps))


def law_kw(law, m, rng):
    """The controller keywords and the transcription's keywords of ``law`` on ``m`` inputs."""
    if law == "bartoszewicz":
        dl = -rng.uniform(0.0, 0.05, m)
        du = rng.uniform(0.0, 0.05, m)
        return ({"law": law, "d_lower": one(dl, m), "d_upper": one(du, m), "reaching_steps": 7},
                {"dl": dl, "du": du, "kstar": 7})
    return {"law": law}, {}


@pytest.mark.parametrize("m,p", CHANNELS)
@pytest.mark.parametrize("law", LAWS)
def test_every_law_matches_its_transcription(m, p, law):
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(m, p)
    K, phi = rng.uniform(0.1, 0.5, m), rng.uniform(0.5, 1.5, m)
    kw, tkw = law_kw(law, m, rng)
    ctl = obdsmc.Controller(model, G if m > 1 else G[0], H if p > 1 else H[:, 0], one(K, m), one(phi, m), **kw)
    tr = obdsmc.simulate(ctl, xd, x0=x0, xh0=xh0)
    assert not tr.diverged and ctl.law == law
    want = transcribed_loop(A, B, C, G, H, xd, law=law, K=K, x0=x0, xh0=xh0, **tkw)
    assert_matches(tr, want, m, p)
    assert np.shape(tr.u) == ((len(xd) - 1,) if m == 1 else (len(xd) - 1, m))


@pytest.mark.parametrize("m,p", CHANNELS)
@pytest.mark.parametrize("law", LAWS)
def test_every_law_with_a_limit_a_disturbance_and_a_plant_of_another_order_matches_its_transcription(m, p, law):
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(m, p, seed=1)
    n = A.shape[0]
    Ap = np.zeros((n + 1, n + 1))
    Ap[:n, :n], Ap[n, n] = A + 0.002 * rng.standard_normal((n, n)), 0.3
    Bp, Cp = np.vstack([B, 0.02 * np.ones((1, m))]), np.hstack([C, 0.01 * np.ones((p, 1))])
    plant = obdsmc.Model(Ap, *user_shapes(Bp, Cp), TS)
    w = 0.02 * rng.standard_normal((len(xd) - 1, m))
    K = rng.uniform(0.1, 0.5, m)
    kw, tkw = law_kw(law, m, rng)
    ctl = obdsmc.Controller(model, G, H, one(K, m), 1.0, **kw)
    run = dict(plant=plant, x0=np.append(x0, 0.2), xh0=xh0, disturbance=w if m > 1 else w[:, 0])
    free = obdsmc.simulate(ctl, xd, **run)
    u_max = 0.7 * np.max(np.abs(flat(free.u, m)), axis=0)  # a limit that is active
    tr = obdsmc.simulate(ctl, xd, u_max=u_max, **run)
    want = transcribed_loop(A, B, C, G, H, xd, law=law, K=K, Ap=Ap, Bp=Bp, Cp=Cp, x0=np.append(x0, 0.2), xh0=xh0,
                            w=w, u_max=u_max, **tkw)
    assert not tr.diverged and np.any(np.abs(flat(tr.u, m)) == u_max)
    assert_matches(tr, want, m, p)


@pytest.mark.parametrize("d,din,dc", [(1, 0, 0), (0, 1, 0), (0, 0, 1)])
@pytest.mark.parametrize("law", LAWS)
def test_every_law_with_delays_on_the_beam_matches_its_transcription(beam_designs, law, d, din, dc):
    """The beam's Section 4.2 LQ design with each law and the three delay placements. Su et al.'s deadbeat law
    with its estimate and Bartoszewicz's law (deadbeat onto its reference) diverge on the beam under a sample of
    observer or computational delay without a limit: they run with ``u_max = 2``."""
    ctl0 = beam_designs["lq_diag"]
    m = ctl0.model
    kw = {"law": law}
    tkw = {"K": np.array([ctl0.K])}
    if law == "bartoszewicz":
        kw.update(d_lower=-0.001, d_upper=0.002, reaching_steps=20)
        tkw.update(dl=np.array([-0.001]), du=np.array([0.002]), kstar=20)
    u_max = None if law == "implicit" else 2.0
    ctl = obdsmc.Controller(m, ctl0.G, ctl0.H, ctl0.K, ctl0.phi, **kw)
    xd = obdsmc.xd_lqr(m, 150)
    tr = obdsmc.simulate(ctl, xd, observer_delay=d, input_delay=din, computation_delay=dc, x0=0.01 * np.ones(m.n),
                         u_max=u_max)
    assert not tr.diverged
    want = transcribed_loop(m.A, m.B2, m.C2, np.atleast_2d(ctl.G), ctl.H.reshape(m.n, -1), xd, law=law, d=d,
                            din=din, dc=dc, x0=0.01 * np.ones(m.n), u_max=u_max, **tkw)
    assert_matches(tr, want, 1, 1)


@pytest.mark.parametrize("m,p", CHANNELS)
def test_su_leaves_the_change_of_the_disturbance_s_effect_in_s(m, p):
    """Exact model, a smooth disturbance: ``s(k+1) = delta(k) - delta(k-1)`` for ``k >= 1`` and
    ``s(1) = delta(0)``, with ``delta`` computed from the estimation error alone (no limit active)."""
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(m, p, seed=2, steps=200)
    t = np.arange(200) * TS
    w = 0.05 * np.sin(np.outer(t, 1.0 + np.arange(m)) + rng.uniform(0, 3, m))
    ctl = obdsmc.Controller(model, G, H, 0.25, 1.0, law="su")
    tr = obdsmc.simulate(ctl, xd, x0=x0, xh0=xh0, disturbance=w if m > 1 else w[:, 0])
    s = flat(tr.s, m)
    delta = effect_on_s(A, B, C, G, H, x0, xh0, w, 200)
    predicted = np.vstack([delta[:1], np.diff(delta, axis=0)])  # s(1) = delta(0), s(k+1) = delta(k) - delta(k-1)
    scale = max(1.0, float(np.max(np.abs(s))))
    np.testing.assert_allclose(s[1:], predicted[:-1], rtol=0, atol=1e-11 * scale)


@pytest.mark.parametrize("law,order", [("su", 2), ("gao", 1)])
def test_su_band_is_order_t_squared_where_gao_is_order_t(law, order):
    """The same smooth disturbance ``w(t) = sin(t)`` and surface at ``T`` and ``T/2``: Su et al.'s band falls by
    4 (``delta(k) - delta(k-1) = O(T²)``), Gao's by 2; each band equals its prediction."""
    bands = []
    for ts in (0.02, 0.01):
        model, A = double_integrator(ts)
        G = np.array([2.0, 1.0])
        steps = int(round(6.0 / ts))
        w = np.sin(np.arange(steps) * ts)
        kw = {"law": "su"} if law == "su" else {"law": "gao", "q": 10.0, "epsilon": 2.0}
        ctl = obdsmc.Controller(model, G, A, 0.25, 1.0, **kw)
        tr = obdsmc.simulate(ctl, np.zeros((steps + 1, 2)), x0=[0.2, 0.0], xh0=[0.2, 0.0], disturbance=w)
        tail = np.abs(tr.s[steps // 2:])
        bands.append(np.max(tail))
        if law == "su":
            gab = float(G @ A @ model.B2[:, 0])
            dw = np.abs(np.diff(w))  # s(k+1) = -G A B (w(k-1) - w(k-2))
            np.testing.assert_allclose(bands[-1], gab * np.max(dw[steps // 2 - 3:]), rtol=1e-6)
    ratio = bands[0] / bands[1]
    assert 2**order * 0.9 < ratio < 2**order * 1.1, ratio


@pytest.mark.parametrize("m,p", CHANNELS)
def test_bartoszewicz_follows_its_reference_within_half_the_disturbance_spread(m, p):
    """Exact model, a bounded disturbance: ``s(k) = s_d(k) + delta(k-1) - (d_l + d_u)/2`` for ``k >= 1``, so
    ``|s(k) - s_d(k)| <= (d_u - d_l)/2`` with the bounds of ``delta`` (here its extremes over the run, from
    the estimation error alone), and ``|s(k)|`` within that band from ``k*`` on; no switching term."""
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(m, p, seed=3, steps=150)
    w = 0.05 * rng.uniform(-1, 1, (150, m))
    delta = effect_on_s(A, B, C, G, H, x0, xh0, w, 150)
    dl, du, kstar = delta.min(axis=0), delta.max(axis=0), 12
    ctl = obdsmc.Controller(model, G, H, 0.25, 1.0, law="bartoszewicz", d_lower=one(dl, m), d_upper=one(du, m),
                            reaching_steps=kstar)
    tr = obdsmc.simulate(ctl, xd, x0=x0, xh0=xh0, disturbance=w if m > 1 else w[:, 0])
    s = flat(tr.s, m)
    k = np.arange(150)
    sd = s[0] * (np.maximum(kstar - k, 0) / kstar)[:, None]
    scale = max(1.0, float(np.max(np.abs(s))))
    np.testing.assert_allclose(s[1:], sd[1:] + delta[:-1] - 0.5 * (dl + du), rtol=0, atol=1e-11 * scale)
    half = 0.5 * (du - dl)
    assert np.all(np.abs(s[1:] - sd[1:]) <= half * (1 + 1e-9) + 1e-12 * scale)
    assert np.all(np.abs(s[kstar:]) <= half * (1 + 1e-9) + 1e-12 * scale)


@pytest.mark.parametrize("m,p", CHANNELS)
def test_implicit_reaches_the_surface_in_finite_time_and_stays_on_it(m, p):
    """Exact model, converged observer, no disturbance: ``s_i(k) = sgn(s_i(0)) max(|s_i(0)| - k K_i, 0)``:
    it falls by ``K_i`` a sample and is exactly 0 from the sample it enters ``[-K_i, K_i]`` on (no chattering)."""
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(m, p, seed=4, steps=80)
    x0 = 2.0 * x0
    K = np.abs(G @ (xd[0] - x0)) / rng.uniform(5.0, 40.0, m)  # 5 to 40 samples of reaching
    ctl = obdsmc.Controller(model, G, H, one(K, m), 1.0, law="implicit")
    tr = obdsmc.simulate(ctl, xd, x0=x0, xh0=x0)
    s = flat(tr.s, m)
    k = np.arange(80)[:, None]
    want = np.sign(s[0]) * np.maximum(np.abs(s[0]) - k * K, 0.0)
    np.testing.assert_allclose(s, want, rtol=0, atol=1e-12 * max(1.0, float(np.max(np.abs(s)))))
    reached = np.ceil(np.abs(s[0]) / K).astype(int)
    assert np.all((reached >= 5) & (reached <= 40))
    for i in range(m):
        assert np.max(np.abs(s[reached[i] + 1:, i])) <= 1e-12


@pytest.mark.parametrize("m,p", [(1, 1), (2, 2), (3, 1)])
def test_implicit_is_the_boundary_layer_law_with_phi_equal_to_k(m, p):
    """``K sat(s/K) = proj_[-K, K](s)``: the two laws are one map of ``s``. The step computes the projection
    directly and (3.3) as ``K sat(s (1/K))``, a rounding apart, so the runs agree to the last bits, not bit for
    bit; the loop analysis takes the implicit law as (3.3) with ``phi = K``."""
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(m, p, seed=5, steps=150)
    K = rng.uniform(0.1, 0.4, m)
    w = 0.02 * rng.standard_normal((150, m))
    imp = obdsmc.Controller(model, G, H, one(K, m), 1.0, law="implicit")
    bl = obdsmc.Controller(model, G, H, one(K, m), one(K, m))
    a, b = (obdsmc.simulate(c, xd, x0=x0, xh0=xh0, disturbance=w if m > 1 else w[:, 0]) for c in (imp, bl))
    for name in ("u", "s", "y"):
        ref = np.asarray(getattr(b, name))
        np.testing.assert_allclose(getattr(a, name), ref, rtol=0, atol=1e-13 * max(1.0, float(np.max(np.abs(ref)))))
    assert not np.array_equal(a.u, obdsmc.simulate(obdsmc.Controller(model, G, H, one(K, m), 1.0), xd, x0=x0,
                                                   xh0=xh0, disturbance=w if m > 1 else w[:, 0]).u)
    np.testing.assert_array_equal(obdsmc.loop_matrix(imp).matrix, obdsmc.loop_matrix(bl).matrix)
    si, sb = obdsmc.stability(imp), obdsmc.stability(bl)
    assert si.rho == sb.rho and si.stable == sb.stable
    np.testing.assert_array_equal(si.eigenvalues, sb.eigenvalues)


def test_implicit_with_a_zero_gain_is_analysed_as_the_equivalent_control():
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(2, 1, seed=6)
    imp = obdsmc.Controller(model, G, H[:, 0], [0.0, 0.3], 1.0, law="implicit")
    bl = obdsmc.Controller(model, G, H[:, 0], [0.0, 0.3], [1.0, 0.3])
    np.testing.assert_array_equal(obdsmc.loop_matrix(imp).matrix, obdsmc.loop_matrix(bl).matrix)


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("m,p", [(1, 1), (2, 2), (3, 1)])
def test_sweep_points_are_simulate_bit_for_bit(m, p, law):
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(m, p, seed=7, steps=120)
    kw, _ = law_kw(law, m, rng)
    ctl = obdsmc.Controller(model, G if m > 1 else G[0], H if p > 1 else H[:, 0], 0.25, 1.0, **kw)
    grid = {"observer_delay": [0, 1, 2], "seed": [1, 2]}
    if law == "implicit":
        grid["K"] = [0.1, 0.3]
    res = obdsmc.sweep(ctl, xd, grid=grid, x0=x0, xh0=xh0, noise=0.01, disturbance=0.02)
    for idx in np.ndindex(*res.shape):
        pt = res.point(idx)
        c = ctl if "K" not in pt else obdsmc.Controller(model, ctl.G, ctl.H, pt["K"], 1.0, law="implicit")
        tr = obdsmc.simulate(c, xd, observer_delay=pt["observer_delay"], seed=pt["seed"], x0=x0, xh0=xh0,
                             noise=0.01, disturbance=0.02)
        np.testing.assert_array_equal(res.simulate(idx).u, tr.u)
        got = obdsmc.metrics(tr, list(res.metrics))
        for name, val in got.items():
            np.testing.assert_array_equal(res[name][idx], val, err_msg=name)
    bl = obdsmc.sweep(obdsmc.Controller(model, ctl.G, ctl.H, 0.25, 1.0), xd, grid={"observer_delay": [0, 1, 2],
                      "seed": [1, 2]}, x0=x0, xh0=xh0, noise=0.01, disturbance=0.02)
    name = next(iter(res.metrics))
    assert not np.array_equal(bl[name], res[name] if law != "implicit" else res[name][..., 1])


@pytest.mark.parametrize("law,axes", [("su", ("K", "phi")), ("bartoszewicz", ("K", "phi")), ("implicit", ("phi",))])
def test_a_sweep_over_gains_a_law_does_not_use_is_refused(law, axes):
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(1, 1)
    kw, _ = law_kw(law, 1, rng)
    ctl = obdsmc.Controller(model, G[0], H[:, 0], 0.25, 1.0, **kw)
    for axis in axes:
        with pytest.raises(obdsmc.ParameterError, match=rf"grid\[\"{axis}\"\]: is a parameter of the "
                                                         rf"boundary-layer law, and the scenario's law is '{law}'"):
            obdsmc.sweep(ctl, xd, grid={axis: [0.5, 0.8]})


@pytest.mark.parametrize("law", LAWS)
def test_the_analyses_that_model_another_law_refuse_it_and_the_c_exporter_runs_it(law, tmp_path):
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(1, 1)
    kw, _ = law_kw(law, 1, rng)
    ctl = obdsmc.Controller(model, G[0], H[:, 0], 0.25, 1.0, **kw)
    for fn in (obdsmc.loop_matrix, obdsmc.stability):  # every one of these laws has a linear loop in its band
        assert fn(ctl) is not None
    h, _ = obdsmc.export_c(ctl, tmp_path / "ctl")  # tests/export/test_export_laws.py checks its bits
    assert f'#define OBDSMC_CTL_LAW "{law}"' in h.read_text()
    for call, what in ((ctl.equivalent_matrix, "equivalent_matrix"), (ctl.report, "report"),
                       (lambda: obdsmc.loop_transfer(ctl, [0.1, 1.0]), "loop_transfer")):
        with pytest.raises(obdsmc.ParameterError, match=f"controller: {what} models the boundary-layer law"):
            call()


def bad(**kw):
    return law_cases.bad(TS, **kw)


@pytest.mark.parametrize("kw,match", [
    ({"law": "bartoszewicz", "d_upper": 0.1, "reaching_steps": 3}, r"^d_lower: law='bartoszewicz' needs it"),
    ({"law": "bartoszewicz", "d_lower": 0.1, "reaching_steps": 3}, r"^d_upper: law='bartoszewicz' needs it"),
    ({"law": "bartoszewicz", "d_lower": -0.1, "d_upper": 0.1}, r"^reaching_steps: law='bartoszewicz' needs it"),
    ({"law": "bartoszewicz", "d_lower": -0.1, "d_upper": 0.1, "reaching_steps": 0},
     r"^reaching_steps: must be an integer >= 1, got 0"),
    ({"law": "bartoszewicz", "d_lower": -0.1, "d_upper": 0.1, "reaching_steps": 2.5},
     r"^reaching_steps: must be an integer >= 1, got 2\.5"),
    ({"law": "bartoszewicz", "d_lower": -0.1, "d_upper": 0.1, "reaching_steps": True}, r"^reaching_steps: "),
    ({"law": "bartoszewicz", "d_lower": [-0.1, 0.2], "d_upper": 0.1, "reaching_steps": 3},
     r"^d_upper: must be finite and at least d_lower = 0\.2, got 0\.1"),
    ({"law": "bartoszewicz", "d_lower": [-0.1, 0.2], "d_upper": [0.1, 0.1], "reaching_steps": 3},
     r"^d_upper\[1\]: must be finite and at least d_lower = 0\.2, got 0\.1"),
    ({"law": "bartoszewicz", "d_lower": [-0.1, np.nan], "d_upper": 0.1, "reaching_steps": 3},
     r"^d_lower\[1\]: must be finite, got nan"),
    ({"law": "bartoszewicz", "d_lower": -0.1, "d_upper": [0.1, np.inf], "reaching_steps": 3}, r"^d_upper\[1\]: "),
    ({"law": "su", "d_lower": -0.1}, r"^d_lower: is a parameter of Bartoszewicz's law \(law='bartoszewicz'\), "
                                      r"not of law='su'"),
    ({"reaching_steps": 3}, r"^reaching_steps: is a parameter of Bartoszewicz's law"),
    ({"law": "implicit", "q": 1.0}, r"^q: is a parameter of the reaching law \(law='gao'\), not of law='implicit'"),
    ({"law": "gao", "q": 1.0, "epsilon": 1.0, "d_upper": 0.1}, r"^d_upper: is a parameter of Bartoszewicz's"),
    ({"law": "euler"}, r"^law: must be one of 'boundary_layer', 'gao', 'su', 'bartoszewicz', 'implicit', "
                       r"'super_twisting', got 'euler'"),
])
def test_invalid_law_parameters_are_refused_by_name(kw, match):
    with pytest.raises(obdsmc.ParameterError, match=match):
        bad(**kw)


def test_bartoszewicz_parameters_are_shape_checked_and_held_per_input():
    with pytest.raises(obdsmc.ShapeError, match=r"^d_lower: must be a number or have one value per input \(m = 2\)"):
        bad(law="bartoszewicz", d_lower=[0.0, 0.0, 0.0], d_upper=0.1, reaching_steps=3)
    ctl = bad(law="bartoszewicz", d_lower=-0.1, d_upper=[0.1, 0.2], reaching_steps=np.int64(4))
    assert ctl.d_lower.tolist() == [-0.1, -0.1] and ctl.d_upper.tolist() == [0.1, 0.2]
    assert ctl.reaching_steps == 4 and type(ctl.reaching_steps) is int
    plain = bad()
    assert plain.d_lower is None and plain.d_upper is None and plain.reaching_steps is None


def test_the_core_checks_a_scenario_of_its_own_by_name():
    """The scenario contract checks the laws' values where the core reads them (``Law::validate_for``)."""
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(2, 1)
    ctl = obdsmc.Controller(model, G, H[:, 0], 0.25, 1.0, law="bartoszewicz", d_lower=-0.1, d_upper=0.1,
                            reaching_steps=5)
    good = _scenario.from_controller(ctl, xd=xd)
    assert good["law"] == "bartoszewicz" and good["reaching_steps"] == 5
    _core.simulate(good)
    for key, val, match in (("d_upper", np.array([0.1, -0.2]), r"^d_upper\[1\]: must be finite and at least"),
                            ("d_lower", np.array([np.nan, 0.0]), r"^d_lower\[0\]: must be finite"),
                            ("reaching_steps", 0, r"^reaching_steps: must be at least 1"),
                            ("law", "sliding", r"^law: must be 'boundary_layer', 'gao', 'su', 'bartoszewicz', "
                                               r"'implicit' or 'super_twisting', got \"sliding\"")):
        with pytest.raises(obdsmc.ParameterError, match=match):
            _core.simulate({**good, key: val})
    with pytest.raises(obdsmc.ParameterError, match=r"^scenario: 'd_lower' belongs to the law 'bartoszewicz', not "
                                                    r"to the law 'su'"):
        _core.simulate({**good, "law": "su"})
    with pytest.raises(obdsmc.ParameterError, match=r"reaching_steps"):
        _core.simulate({**good, "reaching_steps": None})
    for law in ("su", "implicit"):
        sc = _scenario.from_controller(obdsmc.Controller(model, G, H[:, 0], 0.25, 1.0, law=law), xd=xd)
        assert sc["law"] == law and sc["d_lower"] is None
        _core.simulate(sc)


@pytest.mark.parametrize("law", LAWS)
def test_runtime_reproduces_simulate_under_every_law(law):
    """The controller run sample by sample from measured outputs carries the law's memory as simulate does."""
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(2, 2, seed=8, steps=50)
    kw, _ = law_kw(law, 2, rng)
    ctl = obdsmc.Controller(model, G, H, 0.25, 1.0, **kw)
    rt = obdsmc.Runtime(ctl, xh0=xh0, u_max=0.8)
    tr = obdsmc.simulate(ctl, xd, x0=x0, xh0=xh0, disturbance=0.02 * rng.standard_normal((50, 2)), u_max=0.8)
    u = np.array([rt.step(tr.y[k], xd[k], xd[k + 1]) for k in range(50)])
    np.testing.assert_array_equal(u, tr.u)
    rt.reset()
    np.testing.assert_array_equal(rt.step(tr.y[0], xd[0], xd[1]), tr.u[0])
