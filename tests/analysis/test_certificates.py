"""Certificates beyond local stability: the band against worst-case simulations, the ellipsoids against
trajectories, independent verification of the LMI matrices (float64 and mpmath), and the refusals."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import obdsmc
from obdsmc import certify
from obdsmc.reproduce import certify as reproduce_certify
from obdsmc.reproduce.beam import beam_with_observer

def _needs_lmi():
    pytest.importorskip("cvxpy", reason="the LMI certificates need the extra obdsmc[certify] (cvxpy, clarabel)")
    pytest.importorskip("clarabel", reason="the LMI certificates need the extra obdsmc[certify] (cvxpy, clarabel)")


def beam_controller():
    m = obdsmc.models.reduced_beam()
    G = obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100]))
    H = obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j])
    return obdsmc.Controller(m, G, H, 0.25, 1.0)


def random_controller(n, m, p, seed):
    """A random design with m inputs and p outputs: A of spectral radius 0.6, G = B^T (G B > 0), gamma = 0.5,
    a small observer gain."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= 0.6 / max(abs(np.linalg.eigvals(A)))
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    H = 0.05 * rng.standard_normal((n, p))
    model = obdsmc.Model(A, B if m > 1 else B[:, 0], C if p > 1 else C[0], 0.1)
    G = B.T if m > 1 else B[:, 0]
    return obdsmc.Controller(model, G, H if p > 1 else H[:, 0], 0.5, 1.0)


def stable_controller(n, m, p, seed, **delays):
    for s in range(seed, seed + 200):
        ctl = random_controller(n, m, p, s)
        if obdsmc.stability(ctl, **delays).rho < 0.97:
            return ctl
    raise AssertionError("no stable random loop")


def simulate_worst(ctl, b, steps, output, index, **delays):
    w, nz = b.worst_case(steps, output, index)
    xd = np.zeros((steps + 2, ctl.model.n))
    tr = obdsmc.simulate(ctl, xd, disturbance=w, noise=nz, divergence_bound=1e300, **delays)
    col = {"s": tr.s, "x": tr.x, "u": tr.u}[output]
    col = col.reshape(len(tr.t), -1)
    return tr, col[steps, index]


# ---------------------------------------------------------------------------------------------------------------
# 1. The band

CASES = [
    # (m, p, observer_delay, input_delay, computation_delay, predictor)
    (1, 1, 0, 0, 0, False),
    (1, 1, 1, 0, 0, False),
    (1, 1, 0, 1, 0, False),
    (1, 1, 0, 0, 1, False),
    (1, 1, 2, 0, 0, True),
    (1, 2, 1, 1, 0, False),
    (1, 3, 0, 0, 2, False),
    (2, 1, 2, 0, 1, True),
    (2, 2, 1, 1, 0, False),
    (2, 3, 0, 2, 0, False),
    (3, 1, 0, 0, 1, False),
    (3, 2, 1, 0, 0, True),
    (3, 3, 1, 2, 1, False),
]


@pytest.mark.parametrize("m, p, od, di, dc, pred", CASES)
def test_band_is_attained_by_the_worst_case_disturbance(m, p, od, di, dc, pred):
    delays = dict(observer_delay=od, input_delay=di, computation_delay=dc, predictor=pred)
    ctl = stable_controller(4, m, p, 10 * m + p + 100 * od + 1000 * di, **delays)
    rng = np.random.default_rng(m + 7 * p)
    w_unit, v_unit = rng.uniform(0.5, 1.5, m), rng.uniform(0.1, 0.5, p)
    unit = obdsmc.band(ctl, w_unit, v_max=v_unit, **delays)
    assert unit.stable and unit.converged and unit.tolerance <= 1e-9
    # scale the bounds so that the band is inside the layer: the linear analysis then holds for all time
    a = 0.5 * unit.scale
    b = obdsmc.band(ctl, a * w_unit, v_max=a * v_unit, **delays)
    assert b.inside and np.allclose(b.band, a * unit.band, rtol=1e-12)
    assert b.scale == pytest.approx(2.0, rel=1e-12)
    steps = b.steps + 50
    for output, peaks in (("s", b.band), ("x", b.x_peak), ("u", b.u_peak)):
        for j in range(len(peaks)):
            tr, got = simulate_worst(ctl, b, steps, output, j, **delays)
            assert not tr.diverged
            assert np.all(np.abs(tr.s) <= b.band * (1 + 1e-12) + 1e-300)  # never beyond the certified band
            assert abs(got) <= peaks[j] * (1 + 1e-10)
            assert abs(got) >= peaks[j] * (1 - 1e-8), (output, j, got, peaks[j])


@pytest.mark.parametrize("m, p, od", [(1, 1, 1), (2, 2, 0), (3, 2, 2)])
def test_band_holds_for_a_mismatched_plant_of_another_order(m, p, od):
    ctl = stable_controller(3, m, p, 40 + m + p, observer_delay=od)
    # unmodelled dynamics: the model, 2 % off, and two weakly coupled extra states
    n, n_p = 3, 5
    mdl = ctl.model
    rng = np.random.default_rng(3)
    Ap = np.zeros((n_p, n_p))
    Ap[:n, :n] = 1.02 * mdl.A
    Ap[n:, n:] = np.array([[0.3, 0.2], [-0.2, 0.3]])
    Ap[:n, n:] = 0.05 * rng.standard_normal((n, 2))
    Bp = np.vstack([mdl.B2, 0.1 * rng.standard_normal((2, m))])
    Cp = np.hstack([mdl.C2, 0.1 * rng.standard_normal((p, 2))])
    plant = obdsmc.Model(Ap, Bp if m > 1 else Bp[:, 0], Cp if p > 1 else Cp[0], 0.1)
    assert obdsmc.stability(ctl, plant=plant, observer_delay=od).rho < 0.99
    unit = obdsmc.band(ctl, 1.0, v_max=0.3, plant=plant, observer_delay=od)
    b = obdsmc.band(ctl, 0.5 * unit.scale, v_max=0.15 * unit.scale, plant=plant, observer_delay=od)
    assert b.inside and b.x_peak.shape == (n_p,)
    w, nz = b.worst_case(b.steps + 20, "s", m - 1)
    tr = obdsmc.simulate(ctl, np.zeros((b.steps + 22, 3)), plant=plant, observer_delay=od, disturbance=w,
                         noise=nz)
    got = tr.s.reshape(len(tr.t), -1)[b.steps + 20, m - 1]
    assert b.band[m - 1] * (1 - 1e-8) <= abs(got) <= b.band[m - 1] * (1 + 1e-10)


def test_a_delay_adds_the_GAB_term_that_the_scalar_bound_misses():
    ctl = beam_controller()
    w = 0.01
    m = ctl.model
    naive = abs(float(ctl.G @ m.B)) * w / (1 - abs(ctl.gamma))  # s(k+1) = gamma s(k) - G B w(k)
    for delays in (dict(input_delay=1), dict(computation_delay=1)):
        b = obdsmc.band(ctl, w, **delays)
        assert b.band[0] > 1.2 * naive, (delays, b.band, naive)
        tr, got = simulate_worst(ctl, b, b.steps + 10, "s", 0, **delays)
        assert abs(got) > 1.2 * naive and abs(got) >= b.band[0] * (1 - 1e-8)


def test_the_band_is_linear_in_the_bounds_and_sums_the_channels():
    ctl = stable_controller(3, 2, 2, 3)
    bw = obdsmc.band(ctl, [0.1, 0.0])
    bv = obdsmc.band(ctl, 0.0, v_max=[0.0, 0.2])
    both = obdsmc.band(ctl, [0.1, 0.0], v_max=[0.0, 0.2])
    assert np.allclose(both.band, bw.band + bv.band, rtol=1e-12)
    assert obdsmc.band(ctl, 0.0).scale == np.inf
    assert "inside" in repr(both) and repr(both).count("\n") == 0


def test_an_unstable_loop_has_no_band():
    m = obdsmc.models.reduced_beam()
    ctl = beam_controller()
    fast = obdsmc.Controller(m, ctl.G, ctl.H, 1.9, 1.0)  # gamma = -0.9 and a delay: unstable inside the layer
    assert obdsmc.stability(fast, observer_delay=3).rho > 1
    b = obdsmc.band(fast, 0.01, observer_delay=3)
    assert not b.stable and not b.inside and b.scale == 0 and np.all(np.isinf(b.band))
    assert "unstable" in repr(b)


@pytest.mark.parametrize("kwargs, match", [
    (dict(w_max=-1.0), "w_max"),
    (dict(w_max=[0.1, 0.2]), "w_max"),
    (dict(v_max=float("nan")), "v_max"),
    (dict(rtol=0.0), "rtol"),
    (dict(rtol=1.5), "rtol"),
    (dict(max_steps=0), "max_steps"),
    (dict(observer_delay=-1), "observer_delay"),
])
def test_band_refuses_bad_arguments(kwargs, match):
    with pytest.raises(obdsmc.ObdsmcError, match=match):
        obdsmc.band(beam_controller(), **kwargs)


def test_band_refuses_a_non_controller():
    with pytest.raises(obdsmc.ObdsmcError, match="controller"):
        obdsmc.band("beam", 0.1)


def test_worst_case_refuses_bad_arguments():
    b = obdsmc.band(beam_controller(), 0.01)
    for args, match in (((0,), "steps"), ((5, "y"), "output"), ((5, "s", 1), "index"), ((5, "x", 2), "index")):
        with pytest.raises(obdsmc.ParameterError, match=match):
            b.worst_case(*args)


# ---------------------------------------------------------------------------------------------------------------
# 2. Region of attraction and invariant set


def lifted_state(tr, cert, ctl, od, di, dc):
    """zeta(k) of the lifted loop from a simulated trajectory, one row per sample (the delay lines from the
    recorded u and y, zero before k = 0)."""
    m, p = ctl.model.m, ctl.model.p
    k = len(tr.t)
    u = tr.u.reshape(k, m)
    y = tr.y.reshape(k, p)
    lay = cert.layout
    z = np.zeros((k, cert.P.shape[0]))
    z[:, lay["plant"]] = tr.x
    z[:, lay["estimate"]] = tr.xh
    for j in range(1, dc + max(od, di) + 1):
        st = lay["u_line"].start + (j - 1) * m
        z[j:, st:st + m] = u[:-j]
    for j in range(1, od + 1):
        st = lay["y_line"].start + (j - 1) * p
        z[j:, st:st + p] = y[:-j]
    return z


def mp_negative_definite(L, digits=40):
    """Cholesky of -L in mpmath (the float64 entries exactly): True when it succeeds."""
    import mpmath

    with mpmath.workdps(digits):
        A = mpmath.matrix([[-mpmath.mpf(float(x)) for x in row] for row in L])
        try:
            mpmath.cholesky(A)
        except ValueError:
            return False
    return True


ROA_CASES = [
    # (name, delays, u_max)
    ("beam", dict(), 5.0),
    ("beam", dict(observer_delay=1), 5.0),
    ("beam", dict(input_delay=1), None),
    ("mimo", dict(computation_delay=1), 2.0),
]


def roa_controller(name, delays):
    return beam_controller() if name == "beam" else stable_controller(3, 2, 2, 5, **delays)


@pytest.mark.parametrize("name, delays, u_max", ROA_CASES)
def test_region_of_attraction_holds_on_its_boundary(name, delays, u_max):
    _needs_lmi()
    ctl = roa_controller(name, delays)
    cert = obdsmc.region_of_attraction(ctl, u_max=u_max, **delays)
    assert cert.certified, cert.reason
    assert cert.margins["lmi"] > cert.margins["tolerance"] and cert.margins["sector"] > 0
    assert repr(cert).count("\n") == 0 and "radii" in repr(cert)
    od, di, dc = (delays.get(k, 0) for k in ("observer_delay", "input_delay", "computation_delay"))
    n_p, n = ctl.model.n, ctl.model.n
    rng = np.random.default_rng(1)
    for trial in range(12):
        d = rng.standard_normal(n_p + n) if trial else cert.directions[0]
        z0 = np.zeros(cert.P.shape[0])
        z0[cert.layout["plant"]], z0[cert.layout["estimate"]] = d[:n_p], d[n_p:]
        r = 1.0 / np.sqrt(z0 @ cert.P @ z0) * (1 - 1e-9)  # on the boundary
        # without an actuator limit the ellipsoid reaches far beyond the layer: the reaching phase is long
        xd = np.zeros((1500 if u_max is not None else 30000, n))
        tr = obdsmc.simulate(ctl, xd, x0=r * d[:n_p], xh0=r * d[n_p:], u_max=u_max, divergence_bound=1e300,
                             **delays)
        assert not tr.diverged
        zeta = lifted_state(tr, cert, ctl, od, di, dc)
        V = np.einsum("ij,jk,ik->i", zeta, cert.P, zeta)
        assert V[0] == pytest.approx(1.0, rel=1e-6)
        live = V > 1e-20 * V[0]
        assert np.all(np.diff(V)[live[:-1]] < 0), "V must decrease strictly along the trajectory"
        assert V[-1] < 1e-3 * V[0]


@pytest.mark.parametrize("label", ["Q = I", "Q = diag"])
def test_the_full_beam_with_one_sample_of_observer_delay_is_certified(label):
    """The Section 4.2.4 LQ surfaces on the full beam with one sample of observer delay: a lightly damped loop
    (rho = 0.9992) whose largest ellipsoid is thin in most directions and far beyond the layer along the tip; the
    certificate passes the verification and trajectories from its boundary converge with V decreasing."""
    _needs_lmi()
    name, ctl, plant = next(r for r in reproduce_certify.certified_designs() if label in r[0])
    x_dir = np.linalg.pinv(np.atleast_2d(plant.C))[:, 0]
    cert = obdsmc.region_of_attraction(ctl, directions=np.concatenate([x_dir, np.zeros(4)]), u_max=5.0,
                                       plant=plant, observer_delay=1)
    assert cert.certified, cert.reason
    assert cert.margins["lmi"] > cert.margins["tolerance"] and cert.margins["sector"] >= 5e-7
    rng = np.random.default_rng(3)
    for trial in range(4):
        d = np.concatenate([x_dir, np.zeros(4)]) if trial == 0 else rng.standard_normal(8)
        z0 = np.zeros(cert.P.shape[0])
        z0[cert.layout["plant"]], z0[cert.layout["estimate"]] = d[:4], d[4:]
        r = 1.0 / np.sqrt(z0 @ cert.P @ z0) * (1 - 1e-9)
        tr = obdsmc.simulate(ctl, np.zeros((6000, 4)), plant=plant, x0=r * d[:4], xh0=r * d[4:], u_max=5.0,
                             observer_delay=1, divergence_bound=1e300)
        V = cert.values(tr)
        assert V[0] == pytest.approx(1.0, rel=1e-6)
        live = V > 1e-20
        assert np.all(np.diff(V)[live[:-1]] < 0), "V must decrease strictly along the trajectory"
        assert V[-1] < 1e-3


def test_the_directions_scale_does_not_change_the_ellipsoid():
    """The directions enter the solve with one common scale: scaling them scales the radii inversely and leaves
    the ellipsoid as it is."""
    _needs_lmi()
    ctl = beam_controller()
    dirs = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    a = obdsmc.region_of_attraction(ctl, u_max=5.0, observer_delay=1, directions=dirs)
    b = obdsmc.region_of_attraction(ctl, u_max=5.0, observer_delay=1, directions=1e3 * dirs)
    assert a.certified and b.certified
    # the two solves see the same data up to rounding, which the interior-point iterations amplify
    np.testing.assert_allclose(b.radii * 1e3, a.radii, rtol=1e-4)
    np.testing.assert_allclose(b.P, a.P, rtol=1e-4, atol=1e-6 * np.max(np.abs(a.P)))


def test_region_of_attraction_is_conservative_never_wrong():
    """An open-loop unstable plant with a tight actuator limit: beyond some initial error the loop diverges; the
    certified radius lies below the simulated one on every direction."""
    _needs_lmi()
    model = obdsmc.Model(np.array([[1.05, 0.1], [0.0, 0.95]]), np.array([0.0, 0.1]), np.array([1.0, 0.0]), 0.1)
    G = obdsmc.place_g(model.A, model.B, [0.6])
    H = obdsmc.observer_gain(model.A, model.C, [0.3, 0.4])
    ctl = obdsmc.Controller(model, G, H, 0.5, 1.0)
    u_max = 0.5
    cert = obdsmc.region_of_attraction(ctl, u_max=u_max)
    assert cert.certified, cert.reason

    def converges(x0):
        tr = obdsmc.simulate(ctl, np.zeros((3000, 2)), x0=x0, u_max=u_max, divergence_bound=1e6)
        return not tr.diverged and np.max(np.abs(tr.x[-1])) < 1e-6

    for i, d in enumerate(cert.directions):
        assert converges(cert.radii[i] * d[:2])
        lo, hi = cert.radii[i], 1e4 * cert.radii[i]
        assert not converges(hi * d[:2])
        for _ in range(40):
            mid = np.sqrt(lo * hi)
            lo, hi = (mid, hi) if converges(mid * d[:2]) else (lo, mid)
        assert cert.radii[i] <= lo  # conservative, never claims a diverging initial state
        assert cert.contains(0.999 * cert.radii[i] * d[:2]) and not cert.contains(hi * 1.001 * d[:2])


def test_the_certificate_passes_an_mpmath_check():
    _needs_lmi()
    ctl = beam_controller()
    sc = certify._loop(ctl, None, 1, 0, 0, False)
    lf = certify._lifted(sc)
    sat = certify._saturated(ctl, sc, lf, np.array([5.0]))
    status, _, out = certify._solve(sat, np.eye(lf.order)[:2], 1.0, None, None, "CLARABEL", certify._STRICT,
                                    certify._SECTOR)
    W, Z1, Z2, s1, s2 = out
    W = 0.5 * (W + W.T)
    ok, reason, margins = certify._verify(sat, W, Z1, Z2, s1, s2, 1.0, None, None, 1e-6)
    assert ok, reason
    L = certify._lmi_blocks(sat, W, Z1, Z2, np.diag(s1), np.diag(s2), 1.0, None, None, np.hstack, np.vstack,
                            np.zeros)
    assert mp_negative_definite(0.5 * (L + L.T))
    assert mp_negative_definite(-W)
    # a perturbed matrix that breaks the decrease condition is refused by the same check
    ok, reason, _ = certify._verify(sat, 3.0 * W, Z1, Z2, s1, s2, 1.0, None, None, 1e-6)
    assert not ok and ("LMI" in reason or "sector" in reason)
    assert not mp_negative_definite(-L)  # and the check can fail: -L is not negative definite


def test_no_certificate_for_an_unstable_loop_is_an_answer():
    _needs_lmi()
    m = obdsmc.models.reduced_beam()
    ctl = beam_controller()
    fast = obdsmc.Controller(m, ctl.G, ctl.H, 1.9, 1.0)
    cert = obdsmc.region_of_attraction(fast, u_max=5.0, observer_delay=3)
    assert not cert.certified and "not stable" in cert.reason and "NOT certified" in repr(cert)
    with pytest.raises(obdsmc.ParameterError, match="contains"):
        cert.contains([0.0, 0.0])


@pytest.mark.parametrize("delays", [dict(), dict(observer_delay=1)])
def test_invariant_set_contains_the_worst_case_and_the_band(delays):
    _needs_lmi()
    ctl = beam_controller()
    w = 0.05
    cert = obdsmc.invariant_set(ctl, w, u_max=5.0, **delays)
    assert cert.certified, cert.reason
    b = obdsmc.band(ctl, w, **delays)
    assert b.inside
    assert cert.s_peak[0] >= b.band_lower[0] * (1 - 1e-9)  # the ellipsoid holds the exact worst case
    od = delays.get("observer_delay", 0)
    for output in ("s", "u"):
        wd, _ = b.worst_case(400, output, 0)
        tr = obdsmc.simulate(ctl, np.zeros((402, 2)), disturbance=wd, u_max=5.0, **delays)
        zeta = lifted_state(tr, cert, ctl, od, 0, 0)
        assert np.max(np.einsum("ij,jk,ik->i", zeta, cert.P, zeta)) <= 1.0


def test_no_invariant_set_for_a_disturbance_too_large():
    _needs_lmi()
    ctl = beam_controller()
    cert = obdsmc.invariant_set(ctl, 1e3, u_max=1.0)
    assert not cert.certified and cert.reason


@pytest.mark.parametrize("kwargs, match", [
    (dict(directions=np.zeros((1, 4))), "directions"),
    (dict(directions=np.ones((2, 3))), "directions"),
    (dict(u_max=0.0), "u_max"),
    (dict(u_max=[1.0, 2.0]), "u_max"),
    (dict(solver=3), "solver"),
])
def test_region_of_attraction_refuses_bad_arguments(kwargs, match):
    with pytest.raises(obdsmc.ObdsmcError, match=match):
        obdsmc.region_of_attraction(beam_controller(), **kwargs)


def test_invariant_set_refuses_bad_arguments():
    for kwargs, match in ((dict(w_max=0.0), "w_max"), (dict(w_max=0.1, lams=[1.5]), "lams"),
                          (dict(w_max=-0.1), "w_max")):
        with pytest.raises(obdsmc.ObdsmcError, match=match):
            obdsmc.invariant_set(beam_controller(), **kwargs)


def test_docstring_examples_run():
    _needs_lmi()
    import doctest

    assert doctest.testmod(certify, optionflags=doctest.NORMALIZE_WHITESPACE).failed == 0


def test_a_missing_extra_names_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "cvxpy", None)
    with pytest.raises(ImportError, match=r"obdsmc\[certify\]"):
        obdsmc.region_of_attraction(beam_controller(), u_max=5.0)


# ---------------------------------------------------------------------------------------------------------------
# 3. The table of the designs


def test_report_tabulates_band_certificate_and_simulated_radius():
    _needs_lmi()
    ctl = beam_controller()
    md = reproduce_certify.report(designs=[("reduced", ctl, ctl.model)], delays=(0, 1), steps=800)
    rows = [r for r in md.splitlines() if r.startswith("| reduced")]
    assert len(rows) == 2
    for od, row in enumerate(rows):
        cells = [c.strip() for c in row.strip("|").split("|")]
        b = obdsmc.band(ctl, 0.01, observer_delay=od)
        assert float(cells[3]) == pytest.approx(b.band[0] / b.phi[0], rel=1e-3)
        certified, simulated = float(cells[6]), float(cells[7])
        assert 0 < certified <= simulated  # the certificate is conservative, never beyond what converges
        cert = obdsmc.region_of_attraction(ctl, u_max=5.0, observer_delay=od,
                                           directions=[[0.0, 1 / 1.12133, 0.0, 0.0]])
        assert certified == pytest.approx(cert.radii[0], rel=1e-3)


def test_report_refuses_bad_arguments():
    for kwargs, match in ((dict(w_max=0.0), "w_max"), (dict(u_max=-1.0), "u_max"), (dict(steps=2), "steps")):
        with pytest.raises(obdsmc.ParameterError, match=match):
            reproduce_certify.report(designs=[], **kwargs)


def test_values_read_the_lifted_state_off_a_run_and_decrease_inside_the_region():
    _needs_lmi()
    ctl = beam_controller()
    for od in (0, 1):
        cert = obdsmc.region_of_attraction(ctl, u_max=5.0, observer_delay=od, directions=[[0.0, 1.0, 0.0, 0.0]])
        assert cert.certified, cert.reason
        x0 = 0.5 * cert.radii[0] * np.array([0.0, 1.0])
        tr = obdsmc.simulate(ctl, np.zeros((300, 2)), x0=x0, u_max=5.0, observer_delay=od)
        V = cert.values(tr)
        assert V.shape == (len(tr.t),)
        assert V[0] == pytest.approx(0.25, rel=1e-12)  # zeta(0) = [x0; 0; 0]: a quarter of the radius squared
        assert np.all(np.diff(V[V > 1e-12]) < 0)  # V decreases strictly along the certified loop
    beam, H = beam_with_observer()
    other = obdsmc.Controller(beam, obdsmc.place_g(beam.A, beam.B, [0.5, 0.6, 0.7]), H, 0.3, 1.0)
    with pytest.raises(obdsmc.ShapeError, match="trajectory: its plant state has 4 entries"):
        cert.values(obdsmc.simulate(other, np.zeros((5, 4))))
