"""The proper implicit discretisation of the super-twisting controller (Seeber & Andritsch, Automatica 2025) as a
switching law (``law="super_twisting"``, gains ``k1`` and ``k2``), and its conditioned variant under ``u_max``.

Against a NumPy transcription of the equations of docs/guide/laws.rst (in the sliding variables, ``G B`` solved at
every sample) for ``m, p`` in {1, 2, 3}, with a mismatched plant, a disturbance and an active limit, and with the
three delay placements on the beam; its band against the prediction ``s(k+1) = delta(k) - delta(k-1)`` once
``|zeta| <= k2 Ts²`` (invariant when ``k2 Ts² >= 3 max |delta(k) - delta(k-1)|``), the band's slope 2 in ``Ts``
over a ``c2d`` per sampling period; sweeps and the sample-by-sample runtime against ``simulate`` bit for bit; its
gains, and the analyses and exporter that do not model it, refused by name.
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
TS = 0.05


def st_step(s, eq, V, P, k, a, b):
    """One sample of the law per input: ``zeta = s + V + dh`` with ``dh = s - P`` (none at ``k = 0``),
    ``V(k+1) = V - clip(zeta, -b, b)``, ``rho = 2 c / (a + sqrt(a² + 4 c))`` with ``c = max(|zeta| - b, 0)`` (the
    root of ``rho² + a rho = c``), ``nu = a sgn(zeta) rho - V(k+1)``. Returns ``nu, V(k+1), s + dh, zeta``."""
    if k == 0:
        zeta, sd = s + V, s
    else:
        dh = s - P
        zeta, sd = (s + V) + dh, s + dh
    V1 = V - np.minimum(np.maximum(zeta, -b), b)
    c = np.maximum(np.abs(zeta) - b, 0.0)
    rho = 2.0 * c / (a + np.sqrt(a * a + 4.0 * c))
    nu = a * np.where(zeta > 0, rho, -rho) - V1
    return nu, V1, sd, zeta


def transcribed_loop(A, B, C, G, H, xd, *, a, b, Ap=None, Bp=None, Cp=None, d=0, din=0, dc=0, x0=None, xh0=None,
                     w=None, u_max=None):
    """The loop with the super-twisting law written from its equations: ``G B u = eq + nu``, then ``u`` clipped
    to ``u_max``; the prediction of ``s(k+1)`` is ``P = s - nu``. Where a limit clips a channel, the applied
    ``nu_a = G B u - eq`` conditions the integrator, ``V(k+1) = V(k) - clip(nu_a + V(k), -b, b)``, and
    ``P = s - nu_a``. Returns ``u, y, s, zeta``."""
    Ap, Bp, Cp = (A if Ap is None else Ap), (B if Bp is None else Bp), (C if Cp is None else Cp)
    n, m = B.shape
    p = C.shape[0]
    N = xd.shape[0] - 1
    x = np.zeros(Ap.shape[0]) if x0 is None else np.array(x0, float)
    xh = np.zeros(n) if xh0 is None else np.array(xh0, float)
    GB = G @ B
    V, P = np.zeros(m), np.zeros(m)
    us, ys, ss, zs = [], [], [], []

    def u_at(i):
        return us[i] if i >= 0 else np.zeros(m)

    for k in range(N):
        y = Cp @ x
        if k >= 1:
            j = k - 1 - d
            xh = (A - H @ C) @ xh + B @ u_at(j - dc) + H @ (ys[j] if j >= 0 else np.zeros(p))
        s = G @ (xd[k] - xh)
        eq = G @ ((np.eye(n) - A) @ xh + xd[k + 1] - xd[k])
        V0 = V
        nu, V, sd, zeta = st_step(s, eq, V, P, k, a, b)
        P = s - nu
        u = np.linalg.solve(GB, eq + nu)
        if u_max is not None:
            uc = np.clip(u, -u_max, u_max)
            if np.any(uc != u):
                nu_a = GB @ uc - eq
                V = V0 - np.clip(nu_a + V0, -b, b)
                P = s - nu_a
            u = uc
        us.append(u)
        ys.append(y)
        ss.append(s)
        zs.append(zeta)
        x = Ap @ x + Bp @ (u_at(k - din - dc) + (0 if w is None else w[k]))
    return np.array(us), np.array(ys), np.array(ss), np.array(zs)


def case(m, p, seed=0, n=3, steps=60):
    rng = np.random.default_rng(5000 + 100 * m + 10 * p + seed)
    return (rng, *law_case(rng, m, p, TS, n, steps))


def gains(rng, m):
    """Per-input gains ``k1`` (1/s · s^½) and ``k2`` (1/s² · s) and their products ``k1 Ts``, ``k2 Ts²``."""
    k1, k2 = rng.uniform(2.0, 8.0, m), rng.uniform(20.0, 80.0, m)
    return k1, k2, k1 * TS, k2 * TS**2


@pytest.mark.parametrize("m,p", CHANNELS)
def test_the_law_matches_its_transcription(m, p):
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(m, p)
    k1, k2, a, b = gains(rng, m)
    ctl = obdsmc.Controller(model, G if m > 1 else G[0], H if p > 1 else H[:, 0], 0.25, 1.0, law="super_twisting",
                            k1=one(k1, m), k2=one(k2, m))
    assert ctl.law == "super_twisting" and np.shape(ctl.k1) == (() if m == 1 else (m,))
    tr = obdsmc.simulate(ctl, xd, x0=x0, xh0=xh0)
    assert not tr.diverged
    want = transcribed_loop(A, B, C, G, H, xd, a=a, b=b, x0=x0, xh0=xh0)
    assert_matches(tr, want[:3], m, p)
    # both branches of the law ran: outside the band (the square root) and inside it
    assert np.any(np.abs(want[3]) > b) and np.any(np.abs(want[3]) <= b)


@pytest.mark.parametrize("m,p", CHANNELS)
def test_the_conditioned_law_with_a_limit_a_disturbance_and_another_plant_matches_its_transcription(m, p):
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(m, p, seed=1)
    n = A.shape[0]
    Ap = np.zeros((n + 1, n + 1))
    Ap[:n, :n], Ap[n, n] = A + 0.002 * rng.standard_normal((n, n)), 0.3
    Bp, Cp = np.vstack([B, 0.02 * np.ones((1, m))]), np.hstack([C, 0.01 * np.ones((p, 1))])
    plant = obdsmc.Model(Ap, *user_shapes(Bp, Cp), TS)
    w = 0.02 * rng.standard_normal((len(xd) - 1, m))
    k1, k2, a, b = gains(rng, m)
    ctl = obdsmc.Controller(model, G, H, 0.25, 1.0, law="super_twisting", k1=one(k1, m), k2=one(k2, m))
    run = dict(plant=plant, x0=np.append(x0, 0.2), xh0=xh0, disturbance=w if m > 1 else w[:, 0])
    free = obdsmc.simulate(ctl, xd, **run)
    u_max = 0.7 * np.max(np.abs(flat(free.u, m)), axis=0)  # a limit that is active
    tr = obdsmc.simulate(ctl, xd, u_max=u_max, **run)
    want = transcribed_loop(A, B, C, G, H, xd, a=a, b=b, Ap=Ap, Bp=Bp, Cp=Cp, x0=np.append(x0, 0.2), xh0=xh0,
                            w=w, u_max=u_max)
    assert not tr.diverged and np.any(np.abs(flat(tr.u, m)) == u_max)
    assert_matches(tr, want[:3], m, p)


@pytest.mark.parametrize("d,din,dc", [(1, 0, 0), (0, 1, 0), (0, 0, 1)])
def test_the_law_with_delays_on_the_beam_matches_its_transcription(beam_designs, d, din, dc):
    ctl0 = beam_designs["lq_diag"]
    m = ctl0.model
    ctl = obdsmc.Controller(m, ctl0.G, ctl0.H, ctl0.K, ctl0.phi, law="super_twisting", k1=2.0, k2=5.0)
    xd = obdsmc.xd_lqr(m, 150)
    tr = obdsmc.simulate(ctl, xd, observer_delay=d, input_delay=din, computation_delay=dc, x0=0.01 * np.ones(m.n),
                         u_max=2.0)
    assert not tr.diverged
    want = transcribed_loop(m.A, m.B2, m.C2, np.atleast_2d(ctl.G), ctl.H.reshape(m.n, -1), xd,
                            a=np.array([2.0 * m.Ts]), b=np.array([5.0 * m.Ts**2]), d=d, din=din, dc=dc,
                            x0=0.01 * np.ones(m.n), u_max=2.0)
    assert_matches(tr, want[:3], 1, 1)


@pytest.mark.parametrize("m,p", CHANNELS)
def test_inside_its_band_the_law_leaves_the_change_of_the_disturbance_s_effect_in_s(m, p):
    """Exact model, a smooth disturbance, ``k2 Ts² = 3.5 max |delta(k) - delta(k-1)|`` per input: from the second
    ``k_r`` of two consecutive samples with ``|zeta| <= k2 Ts²`` on (reached in finite time) every sample stays
    inside and ``s(k+1) = delta(k) - delta(k-1)``, so ``|s(k)| <= max |delta(k) - delta(k-1)|`` after ``k_r``
    (the paper's ``L T²``)."""
    steps = 300
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(m, p, seed=2, steps=steps)
    t = np.arange(steps) * TS
    w = 0.05 * np.sin(np.outer(t, 1.0 + np.arange(m)) + rng.uniform(0, 3, m))
    delta = effect_on_s(A, B, C, G, H, x0, xh0, w, steps)
    dd = np.diff(delta, axis=0)  # dd[k-1] = delta(k) - delta(k-1)
    b = 3.5 * np.max(np.abs(dd[20:]), axis=0)  # the observer's transient excluded from the bound
    a = 4.0 * np.sqrt(b)
    ctl = obdsmc.Controller(model, G, H, 0.25, 1.0, law="super_twisting", k1=one(a / TS, m),
                            k2=one(b / TS**2, m))
    tr = obdsmc.simulate(ctl, xd, x0=x0, xh0=xh0, disturbance=w if m > 1 else w[:, 0])
    s = flat(tr.s, m)
    zeta = transcribed_loop(A, B, C, G, H, xd, a=ctl_value(ctl.k1, m) * TS, b=ctl_value(ctl.k2, m) * TS**2,
                            x0=x0, xh0=xh0, w=w)[3]
    inside = np.all(np.abs(zeta) <= ctl_value(ctl.k2, m) * TS**2, axis=1)
    inside[:20] = False  # the bound holds from the end of the observer's transient on
    both = inside[1:] & inside[:-1]
    kr = int(np.argmax(both)) + 1
    assert both[kr - 1] and kr < steps // 2, kr
    assert np.all(inside[kr:])
    scale = max(1.0, float(np.max(np.abs(s))))
    np.testing.assert_allclose(s[kr + 1:], dd[kr - 1:-1], rtol=0, atol=1e-11 * scale)
    assert np.all(np.abs(s[kr + 1:]) <= np.max(np.abs(dd[kr - 1:]), axis=0) * (1 + 1e-9) + 1e-15)


def ctl_value(x, m):
    return np.broadcast_to(np.asarray(x, float), (m,))


def test_the_band_falls_with_the_square_of_the_sampling_period():
    """The continuous double integrator ``c2d``'d at four ``Ts`` (gains per second fixed, ``k1 = 6``, ``k2 = 20``,
    both states measured, a deadbeat observer ``H = A`` so that ``delta(k) = -G A B w(k-1)``), the disturbance
    ``w(t) = sin(t)`` (``L = 1``): the tail band equals its prediction ``|G A B| max |w(k-1) - w(k-2)|``, at most
    ``|G A B| L Ts`` with ``|G A B| = 3 Ts²/2·2 + Ts``, so it falls as ``Ts²``: the fitted slope is 2."""
    Ac, Bc = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    G = np.array([2.0, 1.0])
    tss = np.array([0.04, 0.02, 0.01, 0.005])
    bands = []
    for ts in tss:
        A, B = obdsmc.c2d(Ac, Bc, float(ts))
        model = obdsmc.Model(A, B[:, 0], np.eye(2), float(ts))
        steps = int(round(8.0 / ts))
        w = np.sin(np.arange(steps) * ts)
        ctl = obdsmc.Controller(model, G, A, 0.25, 1.0, law="super_twisting", k1=6.0, k2=20.0)
        tr = obdsmc.simulate(ctl, np.zeros((steps + 1, 2)), x0=[0.2, 0.0], xh0=[0.2, 0.0], disturbance=w)
        tail = np.abs(tr.s[steps // 2:])
        gab = abs(float(G @ A @ B[:, 0]))
        dw = np.abs(np.diff(w))
        np.testing.assert_allclose(np.max(tail), gab * np.max(dw[steps // 2 - 3:]), rtol=1e-6)
        assert np.max(tail) <= gab * 1.0 * ts
        bands.append(np.max(tail))
    slope = np.polyfit(np.log(tss), np.log(bands), 1)[0]
    assert abs(slope - 2.0) < 0.05, slope


def test_the_conditioned_integrator_does_not_wind_up():
    """A step onto a limit that holds for many samples: the conditioned integrator moves towards ``-nu_a`` instead
    of by ``k2 Ts²`` a sample, so once the limit releases ``s`` comes to the surface without an overshoot of the
    size of the wound-up integrator, and settles into the same band as without a limit."""
    ctl0 = obdsmc.Controller(*_double(0.01), law="super_twisting", k1=6.0, k2=20.0)
    steps = 1500
    w = 0.5 * np.sin(np.arange(steps) * 0.01)
    xd = np.zeros((steps + 1, 2))
    free = obdsmc.simulate(ctl0, xd, x0=[3.0, 0.0], xh0=[3.0, 0.0], disturbance=w)
    lim = obdsmc.simulate(ctl0, xd, x0=[3.0, 0.0], xh0=[3.0, 0.0], disturbance=w, u_max=1.5)
    assert np.sum(np.abs(lim.u) == 1.5) > 100  # long on the limit
    assert not lim.diverged
    band_free = np.max(np.abs(free.s[steps // 2:]))
    np.testing.assert_allclose(np.max(np.abs(lim.s[steps // 2:])), band_free, rtol=1e-6)
    # no overshoot past the surface after the limit released: s keeps its sign until it enters the band
    s = lim.s
    first = int(np.argmax(np.abs(s) <= 10 * band_free))
    assert np.all(np.abs(s[first:]) <= 10 * band_free)


def _double(ts):
    model, A = double_integrator(ts)
    return model, np.array([2.0, 1.0]), A, 0.25, 1.0


@pytest.mark.parametrize("m,p", [(1, 1), (2, 2), (3, 1)])
def test_sweep_points_are_simulate_bit_for_bit(m, p):
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(m, p, seed=7, steps=120)
    k1, k2, _, _ = gains(rng, m)
    ctl = obdsmc.Controller(model, G if m > 1 else G[0], H if p > 1 else H[:, 0], 0.25, 1.0, law="super_twisting",
                            k1=one(k1, m), k2=one(k2, m))
    # a law given by name alone runs with no keywords of its own: the gains go with it
    grid = {"observer_delay": [0, 1, 2], "seed": [1, 2], "law": [{"law": "super_twisting", "k1": one(k1, m),
                                                                 "k2": one(k2, m)}]}
    res = obdsmc.sweep(ctl, xd, grid=grid, x0=x0, xh0=xh0, noise=0.01, disturbance=0.02, u_max=0.5)
    clipped = False
    for idx in np.ndindex(*res.shape):
        pt = res.point(idx)
        tr = obdsmc.simulate(ctl, xd, observer_delay=pt["observer_delay"], seed=pt["seed"], x0=x0, xh0=xh0,
                             noise=0.01, disturbance=0.02, u_max=0.5)
        np.testing.assert_array_equal(res.simulate(idx).u, tr.u)
        clipped |= bool(np.any(np.abs(tr.u) == 0.5))
        got = obdsmc.metrics(tr, list(res.metrics))
        for name, val in got.items():
            np.testing.assert_array_equal(res[name][idx], val, err_msg=name)
    assert clipped  # the conditioned branch ran


@pytest.mark.parametrize("axis", ["K", "phi"])
def test_a_sweep_over_gains_the_law_does_not_use_is_refused(axis):
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(1, 1)
    ctl = obdsmc.Controller(model, G[0], H[:, 0], 0.25, 1.0, law="super_twisting", k1=4.0, k2=40.0)
    with pytest.raises(obdsmc.ParameterError, match=rf"grid\[\"{axis}\"\]: is a parameter of the boundary-layer "
                                                     r"law, and the scenario's law is 'super_twisting'"):
        obdsmc.sweep(ctl, xd, grid={axis: [0.5, 0.8]})


def test_the_loop_analysis_takes_it_as_su_and_the_boundary_layer_analyses_refuse_it(tmp_path):
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(1, 1)
    ctl = obdsmc.Controller(model, G[0], H[:, 0], 0.25, 1.0, law="super_twisting", k1=4.0, k2=40.0)
    su = obdsmc.Controller(model, G[0], H[:, 0], 0.25, 1.0, law="su")
    for d in (0, 1):  # inside its band the law is Su et al.'s (tests/analysis/test_law_loops.py runs both)
        np.testing.assert_array_equal(obdsmc.loop_matrix(ctl, observer_delay=d).matrix,
                                      obdsmc.loop_matrix(su, observer_delay=d).matrix)
    h, _ = obdsmc.export_c(ctl, tmp_path / "ctl")  # tests/export/test_export_laws.py checks its bits
    assert '#define OBDSMC_CTL_LAW "super_twisting"' in h.read_text()
    for call, what in ((ctl.equivalent_matrix, "equivalent_matrix"), (ctl.report, "report"),
                       (lambda: obdsmc.loop_transfer(ctl, [0.1, 1.0]), "loop_transfer")):
        with pytest.raises(obdsmc.ParameterError, match=f"controller: {what} models the boundary-layer law"):
            call()
    pytest.importorskip("cvxpy")
    with pytest.raises(obdsmc.ParameterError, match=r"^controller: .*boundary-layer law \(3\.3\) only; "
                                                    r".*law='super_twisting'"):
        obdsmc.band(ctl, 0.01)


def bad(**kw):
    return law_cases.bad(TS, **kw)


@pytest.mark.parametrize("kw,err,match", [
    ({"law": "super_twisting", "k2": 1.0}, obdsmc.ParameterError, r"^k1: law='super_twisting' needs it"),
    ({"law": "super_twisting", "k1": 1.0}, obdsmc.ParameterError, r"^k2: law='super_twisting' needs it"),
    ({"law": "super_twisting", "k1": 0.0, "k2": 1.0}, obdsmc.ParameterError,
     r"^k1: the super-twisting law needs a finite k1 Ts > 0, got k1 Ts = 0\.0"),
    ({"law": "super_twisting", "k1": [1.0, -1.0], "k2": 1.0}, obdsmc.ParameterError,
     r"^k1\[1\]: the super-twisting law needs a finite k1 Ts > 0, got k1 Ts = -0\.05"),
    ({"law": "super_twisting", "k1": 1.0, "k2": [1.0, np.nan]}, obdsmc.ParameterError, r"^k2\[1\]: must be finite"),
    ({"law": "super_twisting", "k1": 1.0, "k2": np.inf}, obdsmc.ParameterError, r"^k2: "),
    ({"law": "super_twisting", "k1": 1.0, "k2": -1.0}, obdsmc.ParameterError,
     r"^k2: the super-twisting law needs a finite k2 Ts² > 0, got k2 Ts² = -0\.0025"),
    ({"law": "super_twisting", "k1": 1.0, "k2": [1.0, 2.0, 3.0]}, obdsmc.ShapeError,
     r"^k2: must be a number or have one value per input \(m = 2\)"),
    ({"law": "super_twisting", "k1": "a", "k2": 1.0}, obdsmc.ParameterError, r"^k1"),
    ({"law": "su", "k1": 1.0}, obdsmc.ParameterError,
     r"^k1: is a parameter of the super-twisting law \(law='super_twisting'\), not of law='su'"),
    ({"k2": 1.0}, obdsmc.ParameterError, r"^k2: is a parameter of the super-twisting law"),
    ({"law": "super_twisting", "k1": 1.0, "k2": 1.0, "q": 1.0}, obdsmc.ParameterError,
     r"^q: is a parameter of the reaching law \(law='gao'\), not of law='super_twisting'"),
    ({"law": "twisting"}, obdsmc.ParameterError, r"^law: must be one of .*'super_twisting', got 'twisting'"),
])
def test_invalid_gains_are_refused_by_name(kw, err, match):
    with pytest.raises(err, match=match):
        bad(**kw)


def test_the_gains_are_held_per_input():
    ctl = bad(law="super_twisting", k1=2.0, k2=[3.0, 4.0])
    assert ctl.k1.tolist() == [2.0, 2.0] and ctl.k2.tolist() == [3.0, 4.0]
    plain = bad()
    assert plain.k1 is None and plain.k2 is None


def test_the_core_checks_a_scenario_of_its_own_by_name():
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(2, 1)
    ctl = obdsmc.Controller(model, G, H[:, 0], 0.25, 1.0, law="super_twisting", k1=4.0, k2=[40.0, 50.0])
    good = _scenario.from_controller(ctl, xd=xd)
    assert good["law"] == "super_twisting"
    np.testing.assert_array_equal(good["k1_ts"], [4.0 * TS] * 2)
    np.testing.assert_array_equal(good["k2_ts2"], [40.0 * TS**2, 50.0 * TS**2])
    _core.simulate(good)
    for key, val, match in (("k1_ts", np.array([0.1, 0.0]), r"^k1\[1\]: the super-twisting law needs a finite "
                                                            r"k1 Ts > 0, got k1 Ts = 0"),
                            ("k2_ts2", np.array([np.nan, 0.1]), r"^k2\[0\]: the super-twisting law needs"),
                            ("law", "twisting", r"^law: must be 'boundary_layer', .*'super_twisting', got")):
        with pytest.raises(obdsmc.ParameterError, match=match):
            _core.simulate({**good, key: val})
    with pytest.raises(obdsmc.ShapeError, match=r"^k1: must have one value per input"):
        _core.simulate({**good, "k1_ts": np.array([0.1, 0.2, 0.3])})
    with pytest.raises(obdsmc.ParameterError, match=r"^scenario: 'k1_ts' belongs to the law 'super_twisting', not "
                                                    r"to the law 'su'"):
        _core.simulate({**good, "law": "su"})
    with pytest.raises(obdsmc.ParameterError, match=r"k2_ts2"):
        _core.simulate({**good, "k2_ts2": None})


def test_runtime_reproduces_simulate():
    """The controller run sample by sample from measured outputs carries the integrator and the prediction as
    simulate does, with the conditioning under the limit."""
    rng, (A, B, C, G, H), model, xd, x0, xh0 = case(2, 2, seed=8, steps=50)
    ctl = obdsmc.Controller(model, G, H, 0.25, 1.0, law="super_twisting", k1=4.0, k2=40.0)
    rt = obdsmc.Runtime(ctl, xh0=xh0, u_max=0.8)
    tr = obdsmc.simulate(ctl, xd, x0=x0, xh0=xh0, disturbance=0.02 * rng.standard_normal((50, 2)), u_max=0.8)
    assert np.any(np.abs(tr.u) == 0.8)
    u = np.array([rt.step(tr.y[k], xd[k], xd[k + 1]) for k in range(50)])
    np.testing.assert_array_equal(u, tr.u)
    rt.reset()
    np.testing.assert_array_equal(rt.step(tr.y[0], xd[0], xd[1]), tr.u[0])


def test_the_config_file_carries_the_gains(tmp_path):
    """``[design] law = "super_twisting"`` with ``k1`` (a number) and ``k2`` (one per input) builds the controller
    the API builds."""
    from obdsmc.config import load_config

    cfg = tmp_path / "st.toml"
    cfg.write_text("[model]\nA = [[0.9, 0.1, 0.0], [0.0, 0.8, 0.1], [0.0, 0.0, 0.7]]\n"
                   "B = [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]\nC = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]\nTs = 0.05\n\n"
                   "[design]\npoles = [0.5]\nK = 0.2\nphi = 1.0\nlaw = \"super_twisting\"\nk1 = 2.0\n"
                   "k2 = [5.0, 7.0]\n\n[observer]\nQn = 0.01\nRn = 0.1\n\n[simulation]\nsteps = 40\n",
                   encoding="utf-8")
    ctl = load_config(cfg)["controller"]
    assert ctl.law == "super_twisting"
    np.testing.assert_array_equal(ctl.k1, [2.0, 2.0])
    np.testing.assert_array_equal(ctl.k2, [5.0, 7.0])


@pytest.mark.parametrize("k1,k2,by", [(20.0, 400.0, 40), (100.0, 10000.0, 10)])
def test_inside_its_band_the_law_is_su_et_al_s(k1, k2, by):
    """Inside ``|zeta| <= k2 Ts²`` the law's output is ``zeta - V(k) = s + (s - sigma(k-1))``, Su et al.'s law: on
    the beam with a smooth disturbance the two runs' sliding variables agree to rounding once the super-twisting
    run has reached its band (sooner for larger gains), and its band is theirs."""
    m = obdsmc.models.reduced_beam()
    G = obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100]))
    H = obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j])
    run = dict(x0=[0.5, 0.0], xh0=[0.5, 0.0], disturbance=0.05 * np.sin(np.arange(400) * m.Ts))
    xd = np.zeros((401, 2))
    st = obdsmc.simulate(obdsmc.Controller(m, G, H, 0.25, 1.0, law="super_twisting", k1=k1, k2=k2), xd, **run)
    su = obdsmc.simulate(obdsmc.Controller(m, G, H, 0.25, 1.0, law="su"), xd, **run)
    assert np.max(np.abs(st.s[:5] - su.s[:5])) > 1.0  # the reaching differs
    # s(k+1) = delta(k) - delta(k-1) under both (delta from the estimation error alone; the state on the surface,
    # and so u, still carries the different reaching)
    np.testing.assert_allclose(st.s[by:], su.s[by:], rtol=0, atol=1e-12)
