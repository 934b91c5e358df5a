"""The closed-loop simulator of Chapter 4 against a plain-NumPy implementation of the loop, and the thesis's claims.

The reference below is written from the loop equations (3.2)-(3.6) as the simulator documents them, with full
histories instead of delay rings; at sample ``k = 0, ..., N-1``, in order:

    y(k)  = Cp x(k) + v(k)
    xh(k) = (A - H C) xh(k-1) + B u(k-1-d) + H y(k-1-d)      for k >= 1 (values before k = 0 are zero), xh(0) = xh0
    s(k)  = G (xd(k) - xh(k))
    u(k)  = (G B)^-1 [G ((I - A) xh(k) + xd(k+1) - xd(k)) + K sat(s(k) / phi)], clipped to +-u_max
    x(k+1) = Ap x(k) + Bp (u(k - d_in) + w(k))

and a run stops at the first ``k`` whose ``x(k+1)`` or ``xh(k)`` leaves the divergence bound (or ``u(k)`` is not
finite); the arrays then hold the samples before ``k``.
"""

from __future__ import annotations

import numpy as np
import pytest

import obdsmc
from obdsmc import models

from numerics import numpy_loop, random_loop, user_shapes
from thesis_designs import BEAM_OBSERVER_POLES, REDUCED_OBSERVER_POLES


RTOL = 1e-12


def reference(ctl, xd, *, plant=None, observer_delay=0, input_delay=0, x0=None, xh0=None, w=None, v=None,
              u_max=None, divergence_bound=1e6):
    """The loop written directly from the equations above (NumPy only, no obdsmc code)."""
    m = ctl.model
    A, B, C = np.asarray(m.A), np.asarray(m.B), np.asarray(m.C)
    G, H, K, phi = np.asarray(ctl.G), np.asarray(ctl.H), float(ctl.K), float(ctl.phi)
    p = m if plant is None else plant
    Ap, Bp, Cp = np.asarray(p.A), np.asarray(p.B), np.asarray(p.C)
    n, n_p = A.shape[0], Ap.shape[0]
    xd = np.asarray(xd, dtype=float)
    N = xd.shape[0] - 1
    w = np.zeros(N) if w is None else np.asarray(w, dtype=float)
    v = np.zeros(N) if v is None else np.asarray(v, dtype=float)
    x = np.zeros(n_p) if x0 is None else np.asarray(x0, dtype=float).copy()
    xh = np.zeros(n) if xh0 is None else np.asarray(xh0, dtype=float).copy()
    F = A - np.outer(H, C)
    gb = G @ B
    us, ys, ss, xs, xhs = [], [], [], [], []
    diverged_at = None
    for k in range(N):
        y = Cp @ x + v[k]
        if k >= 1:
            j = k - 1 - observer_delay
            u_o, y_o = (us[j], ys[j]) if j >= 0 else (0.0, 0.0)
            xh = F @ xh + B * u_o + H * y_o
        s = G @ (xd[k] - xh)
        u = (G @ ((np.eye(n) - A) @ xh + xd[k + 1] - xd[k]) + K * np.clip(s / phi, -1.0, 1.0)) / gb
        if u_max is not None:
            u = float(np.clip(u, -u_max, u_max))
        j = k - input_delay
        u_a = (u if j == k else us[j]) if j >= 0 else 0.0
        x_next = Ap @ x + Bp * (u_a + w[k])
        ok = (np.isfinite(u) and np.all(np.isfinite(x_next)) and np.all(np.abs(x_next) <= divergence_bound)
              and np.all(np.isfinite(xh)) and np.all(np.abs(xh) <= divergence_bound))
        if not ok:
            diverged_at = k
            break
        xs.append(x.copy())
        xhs.append(xh.copy())
        us.append(u)
        ys.append(y)
        ss.append(s)
        x = x_next
    L = len(us)
    return dict(x=np.reshape(xs, (L, n_p)), xh=np.reshape(xhs, (L, n)), u=np.array(us), y=np.array(ys),
                s=np.array(ss), diverged_at=diverged_at)


def assert_close(got, want, what, rtol=RTOL, scale=None):
    """Norm-relative agreement: ``max |got - want| <= rtol * scale``, the scale defaulting to ``max(1, max |want|)``."""
    got, want = np.asarray(got), np.asarray(want)
    assert got.shape == want.shape, f"{what}: shape {got.shape} != {want.shape}"
    if want.size == 0:
        return
    if scale is None:
        scale = max(1.0, float(np.max(np.abs(want))))
    err = float(np.max(np.abs(got - want)))
    assert err <= rtol * scale, f"{what}: max error {err:.3e} exceeds {rtol:.0e} x {scale:.3e}"


SIGNALS = ("x", "xh", "u", "y", "s")


def check_against_reference(ctl, xd, **kw):
    """Runs the simulator and the reference with the same arguments and compares every recorded signal.

    The scale is the trajectory's magnitude (the largest recorded value of any signal): rounding differences of
    the two implementations enter the state, and every signal inherits them from there (``y = Cp x``,
    ``s = G (xd - xh)``), so a signal that stays small while the state is large is held to the state's scale.
    """
    kw_ref = dict(kw)
    if "disturbance" in kw_ref:
        kw_ref["w"] = kw_ref.pop("disturbance")
    if "noise" in kw_ref:
        kw_ref["v"] = kw_ref.pop("noise")
    tr = obdsmc.simulate(ctl, xd, **kw)
    ref = reference(ctl, xd, **kw_ref)
    assert tr.diverged_at == ref["diverged_at"]
    assert tr.diverged == (ref["diverged_at"] is not None)
    L = len(ref["u"])
    scale = max([1.0] + [float(np.max(np.abs(ref[key]))) for key in SIGNALS if L])
    for key in SIGNALS:
        assert_close(getattr(tr, key), ref[key], key, scale=scale)
    np.testing.assert_array_equal(tr.xd, np.asarray(xd, dtype=float)[:L])
    return tr, ref


@pytest.fixture(scope="module")
def beam_h(beam_model):
    return obdsmc.observer_gain(beam_model.A, beam_model.C, BEAM_OBSERVER_POLES)


@pytest.fixture(scope="module")
def beam_xd(beam_model):
    return obdsmc.xd_lqr(beam_model, 250)


def random_design(rng, n, rho=0.95):
    """A random controllable/observable model with a place_g surface and an observer, both stable."""
    A = rng.standard_normal((n, n))
    A *= rho / max(abs(np.linalg.eigvals(A)))
    B = rng.standard_normal(n)
    C = rng.standard_normal(n)
    m = obdsmc.Model(A, B, C, 0.01)
    G = obdsmc.place_g(A, B, rng.uniform(-0.5, 0.8, n - 1))
    H = obdsmc.observer_gain(A, C, rng.uniform(0.0, 0.6, n))
    return m, G, H


def random_plant(rng, n, rho=0.9):
    A = rng.standard_normal((n, n))
    A *= rho / max(abs(np.linalg.eigvals(A)))
    return obdsmc.Model(A, rng.standard_normal(n), rng.standard_normal(n), 0.01)


def scalar_runaway(plant_a=3.0):
    """Model x+ = x + u with K = 0, H = 0, G = 1 and xd = 0: u = 0, so the plant x+ = a x runs away from x0."""
    m = obdsmc.Model([[1.0]], [1.0], [1.0], 0.1)
    ctl = obdsmc.Controller(m, [1.0], [0.0], 0.0, 1.0)
    plant = obdsmc.Model([[plant_a]], [1.0], [1.0], 0.1)
    return ctl, plant


def noise_probe():
    """A stable 2-state loop with B_p[0] = 1, from which w(k) and v(k) can be read back off the trajectory."""
    A = np.array([[0.5, 0.1], [0.0, 0.3]])
    m = obdsmc.Model(A, [1.0, 0.5], [1.0, 0.2], 0.01)
    ctl = obdsmc.Controller(m, [1.0, 1.0], obdsmc.observer_gain(A, m.C, [0.2, 0.1]), 0.1, 1.0)
    return ctl


def recovered_signals(tr):
    p = tr.plant
    v = tr.y - tr.x @ p.C
    w = (tr.x[1:, 0] - tr.x[:-1] @ p.A[0]) / p.B[0] - tr.u[:-1]
    return w, v


def settling(y, ts, final):
    outside = np.flatnonzero(np.abs(y - final) > 0.02 * abs(final))
    return 0.0 if outside.size == 0 else (outside[-1] + 1) * ts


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


@pytest.mark.parametrize("name", ["manual", "lq_identity", "lq_diag"])
@pytest.mark.parametrize("od,idl", [(0, 0), (1, 0), (2, 0), (0, 1), (0, 3), (1, 2), (2, 3)])
def test_beam_matches_reference_with_delays(beam_designs, beam_xd, name, od, idl):
    tr, _ = check_against_reference(beam_designs[name], beam_xd, observer_delay=od, input_delay=idl)
    if od == idl == 0:
        assert not tr.diverged


def test_reduced_design_against_the_beam_matches_reference(reduced_tracking_case):
    ctl, xd = reduced_tracking_case
    for plant in (models.flexible_beam(), models.flexible_beam(printed=True),
                  models.flexible_beam(damping="physical")):
        for od, idl in [(0, 0), (1, 0), (0, 2), (2, 1)]:
            tr, _ = check_against_reference(ctl, xd, plant=plant, observer_delay=od, input_delay=idl)
            assert tr.x.shape == (250, 4) and tr.xh.shape == (250, 2)


# The loop's arithmetic is checked on arbitrary desired-state signals (random walks, ramps in every state), on
# purpose not trajectories of the model: the reference check's warning is expected and not the subject here.
@pytest.mark.filterwarnings("ignore::obdsmc.ReferenceWarning")
@pytest.mark.parametrize("seed", range(6))
def test_random_systems_match_reference(seed):
    rng = np.random.default_rng(1000 + seed)
    n = (1, 2, 3, 4, 5, 3)[seed]
    if n == 1:
        m, G, H = obdsmc.Model([[0.9]], [1.0], [0.7], 0.01), [1.3], [0.4]
    else:
        m, G, H = random_design(rng, n)
    ctl = obdsmc.Controller(m, G, H, float(rng.uniform(0, 0.5)), float(rng.uniform(0.1, 2.0)))
    N = 120
    xd = np.cumsum(rng.standard_normal((N + 1, n)) * 0.1, axis=0)
    plant = None if seed % 3 == 0 else random_plant(rng, (0, 4, 1, 0, 2, 6)[seed])
    n_p = m.n if plant is None else plant.n
    tr, _ = check_against_reference(
        ctl, xd, plant=plant, observer_delay=int(rng.integers(0, 3)), input_delay=int(rng.integers(0, 4)),
        x0=rng.standard_normal(n_p), xh0=rng.standard_normal(n), disturbance=0.1 * rng.standard_normal(N),
        noise=0.05 * rng.standard_normal(N), u_max=(None, 0.5)[seed % 2], divergence_bound=1e200)
    assert not tr.diverged and tr.u.shape == (N,)


# The loop's arithmetic is checked on arbitrary desired-state signals (random walks, ramps in every state), on
# purpose not trajectories of the model: the reference check's warning is expected and not the subject here.
@pytest.mark.filterwarnings("ignore::obdsmc.ReferenceWarning")
def test_random_three_state_design_against_five_state_plant():
    rng = np.random.default_rng(7)
    m, G, H = random_design(rng, 3)
    plant = random_plant(rng, 5)
    ctl = obdsmc.Controller(m, G, H, 0.2, 0.5)
    xd = np.cumsum(rng.standard_normal((201, 3)) * 0.05, axis=0)
    for od, idl in [(0, 0), (1, 0), (2, 0), (0, 1), (0, 3), (1, 1)]:
        tr, _ = check_against_reference(ctl, xd, plant=plant, observer_delay=od, input_delay=idl,
                                        x0=rng.standard_normal(5), divergence_bound=1e200)
        assert tr.x.shape[1] == 5 and tr.xh.shape[1] == 3


def test_disturbance_noise_and_initial_states_match_reference(beam_designs, beam_xd):
    rng = np.random.default_rng(3)
    N = beam_xd.shape[0] - 1
    w = 0.05 * rng.standard_normal(N)
    v = 1e-3 * rng.standard_normal(N)
    # Small initial states: a large initial estimation error excites the slow (0.985 +- 0.015i), non-normal observer
    # transient, which drives s far out of the boundary layer; the rigid body then integrates rounding twice and
    # two float64 implementations part at the 1e-11 level, a conditioning effect and no defect.
    x0 = 1e-3 * np.array([1.0, -2.0, 0.5, 3.0])
    xh0 = 1e-3 * np.array([-0.5, 1.0, 0.0, 2.0])
    for name in beam_designs:
        for od in (0, 1):
            tr, _ = check_against_reference(beam_designs[name], beam_xd, observer_delay=od, x0=x0, xh0=xh0,
                                            disturbance=w, noise=v)
            np.testing.assert_array_equal(tr.x[0], x0)
            np.testing.assert_array_equal(tr.xh[0], xh0)
    # Lists and strided views are read the same as contiguous arrays.
    w2 = np.repeat(w, 2)[::2]
    assert not w2.flags.c_contiguous
    a = obdsmc.simulate(beam_designs["lq_diag"], beam_xd, disturbance=w2, noise=list(v))
    b = obdsmc.simulate(beam_designs["lq_diag"], beam_xd, disturbance=w, noise=v)
    np.testing.assert_array_equal(a.x, b.x)
    # A Fortran-ordered xd is read by rows like any other.
    c = obdsmc.simulate(beam_designs["lq_diag"], np.asfortranarray(beam_xd), disturbance=w, noise=v)
    np.testing.assert_array_equal(c.x, b.x)


def test_actuator_limit_is_active_and_matches_reference(beam_designs, beam_xd):
    free = obdsmc.simulate(beam_designs["lq_diag"], beam_xd)
    u_max = 10.0
    assert np.max(np.abs(free.u)) > 2 * u_max  # the unconstrained law asks for more than the limit
    for od, idl in [(0, 0), (1, 0), (0, 1), (2, 2)]:
        tr, _ = check_against_reference(beam_designs["lq_diag"], beam_xd, observer_delay=od, input_delay=idl,
                                        u_max=u_max, divergence_bound=1e200)
        assert np.max(np.abs(tr.u)) <= u_max
        assert np.sum(np.abs(tr.u) == u_max) >= 3, "the limit should be active"
    # The clipped input is what the plant receives: with no delays and no disturbance, x(k+1) - A x(k) = B u(k).
    tr = obdsmc.simulate(beam_designs["lq_diag"], beam_xd, u_max=u_max)
    m = beam_designs["lq_diag"].model
    resid = tr.x[1:] - tr.x[:-1] @ m.A.T - np.outer(tr.u[:-1], m.B)
    assert np.max(np.abs(resid)) <= 1e-12 * max(1.0, np.max(np.abs(tr.x)))


def test_zero_gain_is_allowed_and_matches_reference(beam_designs, beam_xd, beam_model, beam_h):
    ctl = obdsmc.Controller(beam_model, beam_designs["lq_diag"].G, beam_h, 0.0, 1.0)
    assert ctl.gamma == 1.0
    check_against_reference(ctl, beam_xd, x0=[0.01, 0, 0, 0], observer_delay=1)


def test_designed_eigenvalues_are_inside_the_unit_circle(beam_designs):
    for ctl in beam_designs.values():
        np.testing.assert_allclose(np.sort_complex(ctl.observer_eigenvalues()),
                                   np.sort_complex(np.array(BEAM_OBSERVER_POLES)), atol=1e-9)
        assert np.max(np.abs(np.linalg.eigvals(ctl.equivalent_matrix()))) < 1
    ev = np.sort(np.linalg.eigvals(beam_designs["manual"].equivalent_matrix()).real)
    np.testing.assert_allclose(ev, [0.5, 0.6, 0.7, 0.7], atol=1e-6)


@pytest.mark.parametrize("name", ["manual", "lq_identity", "lq_diag"])
def test_section_4_2_5a_without_delay_every_design_tracks_exactly(beam_designs, beam_xd, name):
    tr = obdsmc.simulate(beam_designs[name], beam_xd)
    assert not tr.diverged and tr.x.shape == (250, 4)
    assert np.max(np.abs(tr.y - tr.y_desired)) < 1e-10
    assert np.max(np.abs(tr.x - tr.xd)) < 1e-10 * np.max(np.abs(tr.xd))
    assert np.max(np.abs(tr.xh - tr.xd)) < 1e-10 * np.max(np.abs(tr.xd))
    assert np.max(np.abs(tr.s)) < 1e-10
    # The desired output settles at the step.
    assert tr.y_desired[-1] == pytest.approx(1.0, abs=1e-3)


def test_section_4_2_5b_with_observer_delay_manual_diverges_lq_stays_bounded(beam_designs, beam_xd):
    runs = {name: obdsmc.simulate(ctl, beam_xd, observer_delay=1) for name, ctl in beam_designs.items()}
    xd_scale = np.max(np.abs(beam_xd))
    manual = runs["manual"]
    assert manual.diverged or np.max(np.abs(manual.x)) > 100 * xd_scale
    ise = {}
    for name in ("lq_identity", "lq_diag"):
        tr = runs[name]
        assert not tr.diverged
        assert np.max(np.abs(tr.x)) < 3 * xd_scale
        e = tr.y - tr.y_desired
        assert np.max(np.abs(e[-50:])) < 0.5 * np.max(np.abs(e))  # the error is not growing
        assert np.max(np.abs(e[-50:])) < 0.2
        ise[name] = float(np.sum(e**2) * tr.plant.Ts)
    assert ise["lq_diag"] * 20 < ise["lq_identity"]


@pytest.mark.parametrize("beam_kind", ["c2d", "printed", "c2d-physical"])
@pytest.mark.parametrize("delay", [0, 1])
def test_section_4_3_reduced_design_tracks_at_low_frequency(reduced_tracking_case, beam_kind, delay):
    ctl, xd = reduced_tracking_case
    plant = {"c2d": lambda: models.flexible_beam(), "printed": lambda: models.flexible_beam(printed=True),
             "c2d-physical": lambda: models.flexible_beam(damping="physical")}[beam_kind]()
    tr = obdsmc.simulate(ctl, xd, plant=plant, observer_delay=delay)
    assert not tr.diverged and tr.x.shape == (250, 4)
    np.testing.assert_allclose(tr.y_desired[-50:], 1.0, atol=1e-3)
    e = tr.y - tr.y_desired
    assert abs(np.mean(e[-50:])) < 0.01  # low-frequency tracking of the unit step over the last second
    assert np.max(np.abs(e)) < 0.3  # no large excursion on the way


def test_section_4_3_reduced_design_has_the_printed_eigenvalues(reduced_tracking_case):
    ctl, _ = reduced_tracking_case
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(ctl.equivalent_matrix()).real), [0.75, 0.9144],
                               atol=5e-5)
    np.testing.assert_allclose(np.sort_complex(ctl.observer_eigenvalues()),
                               np.sort_complex(np.array(REDUCED_OBSERVER_POLES)), atol=1e-9)


def test_reduced_design_on_its_own_model_tracks_exactly(reduced_tracking_case):
    ctl, xd = reduced_tracking_case
    tr = obdsmc.simulate(ctl, xd)
    assert np.max(np.abs(tr.y - tr.y_desired)) < 1e-10


@pytest.mark.parametrize("name", ["manual", "lq_identity", "lq_diag"])
def test_sliding_variable_obeys_3_9_with_zero_estimation_error(beam_designs, beam_xd, name):
    ctl = beam_designs[name]
    G = ctl.G
    # Start off the surface: x0 = xh0 with G (xd(0) - xh0) = -3 phi, outside the boundary layer.
    x0 = -3.0 * ctl.phi * G / (G @ G)
    tr = obdsmc.simulate(ctl, beam_xd, x0=x0, xh0=x0)
    s = tr.s
    assert s[0] == pytest.approx(3.0 * ctl.phi, rel=1e-12)
    np.testing.assert_allclose(tr.xh, tr.x, atol=1e-12 * np.max(np.abs(tr.x)))  # z(k) = 0
    predicted = s[:-1] - ctl.K * np.clip(s[:-1] / ctl.phi, -1, 1)
    assert np.max(np.abs(s[1:] - predicted)) < 1e-12 * np.max(np.abs(s))
    inside = np.abs(s[:-1]) <= ctl.phi
    assert np.any(~inside) and np.any(inside)
    # Inside the boundary layer s decays geometrically with ratio gamma = 1 - K/phi.
    k = np.flatnonzero(inside & (np.abs(s[:-1]) > 1e-3))
    np.testing.assert_allclose(s[k + 1] / s[k], ctl.gamma, rtol=1e-8)


@pytest.mark.parametrize("u_max", [None, 5.0])
def test_estimation_error_obeys_3_7_whatever_the_control(beam_designs, beam_xd, u_max):
    """With a perfect model, no delay and no noise, z(k+1) = (A - H C) z(k) independently of the control, also when
    the actuator limit clips it (the observer receives the clipped u, as the plant does)."""
    ctl = beam_designs["lq_diag"]
    m = ctl.model
    x0 = np.array([0.01, -0.02, 0.005, 0.03])
    tr = obdsmc.simulate(ctl, beam_xd, x0=x0, u_max=u_max)
    if u_max is not None:
        assert np.any(np.abs(tr.u) == u_max)
    z = tr.x - tr.xh
    F = m.A - np.outer(ctl.H, m.C)
    assert np.max(np.abs(z[1:] - z[:-1] @ F.T)) < 1e-12 * max(1.0, np.max(np.abs(tr.x)))
    np.testing.assert_array_equal(z[0], x0)


def test_explicit_plant_equal_to_the_model_is_the_default(beam_designs, beam_xd, beam_model):
    a = obdsmc.simulate(beam_designs["lq_identity"], beam_xd, observer_delay=1, input_delay=1)
    b = obdsmc.simulate(beam_designs["lq_identity"], beam_xd, observer_delay=1, input_delay=1, plant=beam_model)
    for key in SIGNALS:
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))


def test_divergence_is_flagged_with_truncated_finite_arrays():
    ctl, plant = scalar_runaway(3.0)
    tr = obdsmc.simulate(ctl, np.zeros((101, 1)), plant=plant, x0=[1.0], divergence_bound=1e3)
    # x(k) = 3^k: x(7) = 2187 leaves the bound, produced by the step of sample 6.
    assert tr.diverged and tr.diverged_at == 6
    for arr in (tr.t, tr.x, tr.xh, tr.xd, tr.u, tr.s, tr.y):
        assert arr.shape[0] == 6
        assert np.all(np.isfinite(arr))
    np.testing.assert_allclose(tr.x[:, 0], 3.0 ** np.arange(6))
    assert np.all(np.abs(tr.x) <= 1e3)


def test_overflow_to_inf_is_flagged_not_raised():
    ctl, plant = scalar_runaway(1e200)
    tr = obdsmc.simulate(ctl, np.zeros((11, 1)), plant=plant, x0=[1.0], divergence_bound=1e308)
    assert tr.diverged_at == 1  # x(2) = 1e400 = inf
    assert tr.x.shape == (1, 1) and np.all(np.isfinite(tr.x))


def test_observer_state_beyond_the_bound_is_flagged():
    ctl, _ = scalar_runaway()
    tr = obdsmc.simulate(ctl, np.zeros((11, 1)), xh0=[2e6])
    assert tr.diverged_at == 0
    assert tr.x.shape == (0, 1) and tr.xh.shape == (0, 1) and tr.u.shape == (0,) and tr.t.shape == (0,)


def test_manual_design_with_delay_divergence_matches_reference(beam_designs, beam_xd):
    tr, ref = check_against_reference(beam_designs["manual"], beam_xd, observer_delay=1)
    assert tr.diverged and ref["diverged_at"] == tr.diverged_at
    assert np.all(np.isfinite(tr.x)) and np.all(np.abs(tr.x) <= 1e6) and np.all(np.abs(tr.xh) <= 1e6)
    # A looser bound lets it run further, a tighter one stops it earlier.
    loose = obdsmc.simulate(beam_designs["manual"], beam_xd, observer_delay=1, divergence_bound=1e9)
    tight = obdsmc.simulate(beam_designs["manual"], beam_xd, observer_delay=1, divergence_bound=1e3)
    assert tight.diverged_at < tr.diverged_at
    assert loose.diverged_at is None or loose.diverged_at > tr.diverged_at
    np.testing.assert_array_equal(tight.x, tr.x[: tight.diverged_at])


def test_generated_noise_is_reproducible_and_seeded():
    ctl = noise_probe()
    xd = np.zeros((2001, 2))
    a = obdsmc.simulate(ctl, xd, disturbance=0.1, noise=0.01, seed=5)
    b = obdsmc.simulate(ctl, xd, disturbance=0.1, noise=0.01, seed=5)
    c = obdsmc.simulate(ctl, xd, disturbance=0.1, noise=0.01, seed=6)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.y, b.y)
    assert not np.allclose(a.x, c.x)
    assert not np.allclose(a.y - a.x @ a.plant.C, c.y - c.x @ c.plant.C)
    # Integer-like seeds: numpy integers and the top of the range are accepted.
    d = obdsmc.simulate(ctl, xd, disturbance=0.1, noise=0.01, seed=np.uint64(5))
    np.testing.assert_array_equal(a.x, d.x)
    e = obdsmc.simulate(ctl, xd, disturbance=0.1, seed=2**64 - 1)
    assert np.all(np.isfinite(e.x)) and not e.diverged
    # The seed does not matter without generated noise.
    np.testing.assert_array_equal(obdsmc.simulate(ctl, xd, seed=1).x, obdsmc.simulate(ctl, xd, seed=2).x)


# The loop's arithmetic is checked on arbitrary desired-state signals (random walks, ramps in every state), on
# purpose not trajectories of the model: the reference check's warning is expected and not the subject here.
@pytest.mark.filterwarnings("ignore::obdsmc.ReferenceWarning")
def test_generated_noise_replays_as_an_array():
    """The generated w and v, read back off the trajectory and fed in as arrays, give the same run."""
    ctl = noise_probe()
    xd = np.cumsum(np.full((501, 2), 0.01), axis=0)
    tr = obdsmc.simulate(ctl, xd, disturbance=0.2, noise=0.05, seed=11)
    w, v = recovered_signals(tr)
    # The last disturbance sample does not show in the recorded states; any value does for the replay up to it.
    again = obdsmc.simulate(ctl, xd, disturbance=np.append(w, 0.0), noise=v)
    assert_close(again.x, tr.x, "x", rtol=1e-10)
    assert_close(again.u, tr.u, "u", rtol=1e-10)


def test_white_noise_statistics_and_stream_independence():
    ctl = noise_probe()
    N = 20000
    xd = np.zeros((N + 1, 2))
    sw, sv = 0.3, 0.02
    both = obdsmc.simulate(ctl, xd, disturbance=sw, noise=sv, seed=123)
    w, v = recovered_signals(both)
    for sig, std in ((w, sw), (v, sv)):
        z = sig / std
        assert abs(np.mean(z)) < 5 / np.sqrt(z.size)
        assert np.std(z) == pytest.approx(1.0, abs=0.03)
        assert abs(np.corrcoef(z[1:], z[:-1])[0, 1]) < 0.04  # white
        # roughly Gaussian: about 4.55 % outside two standard deviations
        assert np.mean(np.abs(z) > 2) == pytest.approx(0.0455, abs=0.008)
    assert abs(np.corrcoef(w, v[:-1])[0, 1]) < 0.04
    # Each stream is the same whether the other is on or off, and the two are not the same sequence.
    w_only, _ = recovered_signals(obdsmc.simulate(ctl, xd, disturbance=sw, seed=123))
    _, v_only = recovered_signals(obdsmc.simulate(ctl, xd, noise=sv, seed=123))
    np.testing.assert_allclose(w_only, w, atol=1e-12)
    np.testing.assert_allclose(v_only, v, atol=1e-15)
    assert not np.allclose(w / sw, v[:-1] / sv)
    # A zero level is no noise at all.
    quiet = obdsmc.simulate(ctl, xd[:101], disturbance=0.0, noise=0, seed=3)
    none = obdsmc.simulate(ctl, xd[:101])
    np.testing.assert_array_equal(quiet.x, none.x)
    np.testing.assert_array_equal(quiet.y, none.y)


def test_generated_noise_scales_with_its_level():
    ctl = noise_probe()
    xd = np.zeros((301, 2))
    one = obdsmc.simulate(ctl, xd, noise=1.0, seed=9)
    three = obdsmc.simulate(ctl, xd, noise=3.0, seed=9)
    _, v1 = recovered_signals(one)
    _, v3 = recovered_signals(three)
    np.testing.assert_allclose(v3, 3.0 * v1, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("bound,ts,eps", [(0.2, 0.02, 2.5), (0.0, 0.1, 1.0), (3.0, 0.001, 100.0)])
def test_sliding_gains_formula(bound, ts, eps):
    K, phi = obdsmc.sliding_gains(bound, ts, eps)
    assert K == pytest.approx(bound + 2 * ts * eps, rel=1e-15)
    assert phi == pytest.approx(bound + ts * eps, rel=1e-15)
    assert isinstance(K, float) and isinstance(phi, float)
    assert K > phi > 0  # hence gamma = 1 - K/phi = -Ts eps / phi lies in [-1, 0)
    ctl = obdsmc.Controller(models.reduced_beam(), [1.0, 1.0], [0.1, 0.1], K, phi)
    assert ctl.gamma == pytest.approx(1 - K / phi)


@pytest.mark.parametrize("model_name", ["beam", "reduced", "physical"])
@pytest.mark.parametrize("ts_req", [1.0, 1.5])
def test_xd_lqr_shape_steady_state_and_settling_time(model_name, ts_req):
    m = {"beam": models.flexible_beam, "reduced": models.reduced_beam,
         "physical": lambda: models.flexible_beam(damping="physical")}[model_name]()
    xd = obdsmc.xd_lqr(m, 250, settling_time=ts_req)
    assert xd.shape == (251, m.n)
    np.testing.assert_array_equal(xd[0], 0.0)
    y = xd @ m.C
    assert y[-1] == pytest.approx(1.0, abs=0.02)  # settled
    assert ts_req - 3 * m.Ts <= settling(y, m.Ts, 1.0) <= ts_req + 1e-9
    # Model following: xd(k+1) - A xd(k) lies along B (the second summand of (3.10) vanishes).
    d = xd[1:] - xd[:-1] @ m.A.T
    ud = d @ m.B / (m.B @ m.B)
    assert np.max(np.abs(d - np.outer(ud, m.B))) < 1e-12 * max(1.0, np.max(np.abs(d)))
    # The steady state is the reference (the beam's lightly damped flexible mode makes the tail slow).
    long = obdsmc.xd_lqr(m, 3000, settling_time=ts_req) @ m.C
    assert long[-1] == pytest.approx(1.0, abs=1e-4)
    np.testing.assert_array_equal(long[:251], y)


def test_xd_lqr_reference_and_rho():
    m = models.flexible_beam()
    base = obdsmc.xd_lqr(m, 100, rho=10.0)
    np.testing.assert_allclose(obdsmc.xd_lqr(m, 100, rho=10.0, r=-2.5), -2.5 * base, rtol=1e-12,
                               atol=1e-14)
    assert (obdsmc.xd_lqr(m, 400, rho=10.0) @ m.C)[-1] == pytest.approx(1.0, abs=1e-3)
    # A heavier output weight settles faster.
    slow = settling(obdsmc.xd_lqr(m, 400, rho=1.0) @ m.C, m.Ts, 1.0)
    fast = settling(obdsmc.xd_lqr(m, 400, rho=1e4) @ m.C, m.Ts, 1.0)
    assert fast < slow
    # The reference scales the searched trajectory too, and steps = 1 gives two rows.
    np.testing.assert_allclose(obdsmc.xd_lqr(m, 50, r=3.0), 3 * obdsmc.xd_lqr(m, 50), rtol=1e-12,
                               atol=1e-14)
    assert obdsmc.xd_lqr(m, 1).shape == (2, 4)
    assert obdsmc.xd_lqr(m, np.int64(3)).shape == (4, 4)


def test_trajectory_time_and_properties(beam_designs, beam_xd):
    rng = np.random.default_rng(0)
    N = beam_xd.shape[0] - 1
    tr = obdsmc.simulate(beam_designs["lq_identity"], beam_xd, observer_delay=1, xh0=[0.1, 0, 0, 0],
                         noise=1e-3 * rng.standard_normal(N))
    m = beam_designs["lq_identity"].model
    np.testing.assert_allclose(tr.t, np.arange(N) * m.Ts, rtol=1e-15, atol=0)
    assert tr.t.shape == tr.u.shape == tr.s.shape == tr.y.shape == (N,)
    np.testing.assert_allclose(tr.y_desired, beam_xd[:N] @ m.C, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(tr.y_estimate, tr.xh @ m.C, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(tr.s, (tr.xd - tr.xh) @ beam_designs["lq_identity"].G, rtol=1e-12, atol=1e-12)
    assert tr.controller is beam_designs["lq_identity"] and tr.plant is m
    assert tr.diverged is False and tr.diverged_at is None


def test_trajectory_properties_use_the_design_model_with_a_mismatched_plant(reduced_tracking_case):
    ctl, xd = reduced_tracking_case
    plant = models.flexible_beam()
    tr = obdsmc.simulate(ctl, xd, plant=plant)
    assert tr.plant is plant
    np.testing.assert_allclose(tr.y_desired, xd[:-1] @ ctl.model.C, rtol=1e-15)
    np.testing.assert_allclose(tr.y_estimate, tr.xh @ ctl.model.C, rtol=1e-15)
    np.testing.assert_allclose(tr.y, tr.x @ plant.C, rtol=1e-15)
    np.testing.assert_allclose(tr.t, 0.02 * np.arange(250), rtol=1e-15)


@pytest.mark.parametrize("K,phi", [(0.25, 1.0), (0.3, 1.0), (0.0, 2.0), (1.5, 0.5)])
def test_controller_gamma(K, phi):
    ctl = obdsmc.Controller(models.reduced_beam(), [1.0, 2.0], [0.3, 0.4], K, phi)
    assert ctl.gamma == pytest.approx(1 - K / phi, rel=1e-15, abs=1e-15)
    assert isinstance(ctl.K, float) and isinstance(ctl.phi, float)
    # Theorem 1: gamma is an eigenvalue of A_eq.
    assert np.min(np.abs(np.linalg.eigvals(ctl.equivalent_matrix()) - ctl.gamma)) < 1e-9


# --- several inputs and outputs -------------------------------------------------------------------------------------

@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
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


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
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
