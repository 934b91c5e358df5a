"""The boundary-layer stability analysis (``obdsmc.analysis``): the loop matrix and its spectral radius.

Checked against constructions written here from the equations, not from the package's code: the loop matrix
rebuilt column by column by running the linear recursion of the loop, Theorem 1 as the no-delay special case,
and rho against the growth rate of small-signal simulations."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

import obdsmc
from obdsmc import models

from constructions import broken_plant, distinct_real, raises_naming, random_controller, random_model
from numerics import match_distance, numpy_loop_matrix, random_loop, user_shapes
from thesis_designs import section_4_2_designs, section_4_3_design


def layer_gain(ctl):
    """``L = G (gamma I - A) / (G B)``: the law (3.3) inside the layer with ``xd = 0``."""
    m = ctl.model
    gamma = 1.0 - ctl.K / ctl.phi
    return ctl.G @ (gamma * np.eye(m.n) - m.A) / (ctl.G @ m.B)


def loop_step(ctl, plant, d, din, zeta):
    """One sample of the loop from ``zeta(k)`` written with explicit histories (no matrix blocks)."""
    m, p = ctl.model, plant
    n, n_p, du = m.n, p.n, max(d, din)
    x, xh = zeta[:n_p], zeta[n_p:n_p + n]
    u_past = zeta[n_p + n:n_p + n + du]  # u(k-1) ... u(k-Du)
    y_past = zeta[n_p + n + du:]  # y(k-1) ... y(k-d)
    u_now = layer_gain(ctl) @ xh
    y_now = p.C @ x
    u_hist = np.concatenate([[u_now], u_past])  # u_hist[j] = u(k - j)
    y_hist = np.concatenate([[y_now], y_past])  # y_hist[j] = y(k - j)
    x_next = p.A @ x + p.B * u_hist[din]
    xh_next = (m.A - np.outer(ctl.H, m.C)) @ xh + m.B * u_hist[d] + ctl.H * y_hist[d]
    return np.concatenate([x_next, xh_next, u_hist[:du], y_hist[:d]])


def reference_loop_matrix(ctl, plant, d, din):
    """``M`` column by column: the image of each unit vector of ``zeta`` under one step of the recursion."""
    p = ctl.model if plant is None else plant
    dim = p.n + ctl.model.n + max(d, din) + d
    eye = np.eye(dim)
    M = np.column_stack([loop_step(ctl, p, d, din, eye[:, j]) for j in range(dim)])
    a, b, c = p.n, p.n + ctl.model.n, p.n + ctl.model.n + max(d, din)
    layout = {"plant": slice(0, a), "estimate": slice(a, b), "u_line": slice(b, c), "y_line": slice(c, dim)}
    return M, layout


def perturbed(model, rng, size=0.05):
    """The same order, every matrix moved by a relative ``size``."""
    return obdsmc.Model(model.A * (1 + size * rng.standard_normal(model.A.shape)),
                        model.B * (1 + size * rng.standard_normal(model.n)),
                        model.C * (1 + size * rng.standard_normal(model.n)), model.Ts)


def _loop_cases():
    cases = []
    for n, n_p in [(1, 1), (2, 2), (3, 3), (2, 4), (4, 2), (3, 1)]:
        for plant_kind in ("model", "perturbed", "other order") if n == n_p else ("other order",):
            for d in range(4):
                for din in range(4):
                    cases.append((n, n_p, plant_kind, d, din))
    return cases


def nominal_spectrum(ctl):
    m = ctl.model
    return np.concatenate([np.linalg.eigvals(ctl.equivalent_matrix()),
                           np.linalg.eigvals(m.A - np.outer(ctl.H, m.C))])


def check_stability_fields(s, matrix):
    """The documented invariants of a Stability result, against eig of the matrix."""
    ev = np.asarray(s.eigenvalues)
    assert ev.shape == (matrix.shape[0],)
    mods = np.abs(ev)
    assert np.all(np.diff(mods) <= 1e-12 * max(1.0, mods[0])), "not by decreasing modulus"
    assert match_distance(ev, np.linalg.eigvals(matrix)) < 1e-7 * max(1.0, mods[0])
    assert s.rho == pytest.approx(mods[0], rel=1e-14)
    assert s.rho == pytest.approx(max(abs(np.linalg.eigvals(matrix))), rel=1e-9)
    assert s.dominant == ev[0]
    assert s.stable is (s.rho < 1.0)
    assert s.dominant_part in {"A_eq", "observer", "delay/mismatch"}


def small_signal_run(ctl, plant, d, din, steps, scale, rng, phi):
    """A regulation run (xd = 0) of the loop with a boundary layer ``phi`` so wide that ``|s|`` never reaches it
    (``sat(s/phi) = s/phi`` throughout) and ``K = phi (1 - gamma)`` keeps ``gamma``. ``phi`` must not be so wide
    that ``s/phi`` leaves the normal floating-point range (it would underflow to 0 and act as ``gamma = 1``)."""
    m = ctl.model
    p = m if plant is None else plant
    wide = obdsmc.Controller(m, ctl.G, ctl.H, phi * (1.0 - ctl.gamma), phi)
    x0 = scale * rng.standard_normal(p.n)
    xh0 = scale * rng.standard_normal(m.n)
    tr = obdsmc.simulate(wide, np.zeros((steps + 1, m.n)), plant=plant, observer_delay=d, input_delay=din,
                         x0=x0, xh0=xh0, divergence_bound=1e300)
    assert not tr.diverged
    assert np.all(np.abs(tr.s) < 1e-3 * phi)
    assert np.all(np.abs(tr.s[1:]) > 1e-295 * phi)  # s/phi stays a normal number
    return wide, tr


def zeta_from_run(tr, d, din):
    """``zeta(k) = [x(k); xh(k); u(k-1..k-Du); y(k-1..k-d)]`` from the recorded signals (zero before k = 0)."""
    du = max(d, din)
    steps = tr.u.shape[0]
    u = np.concatenate([np.zeros(du), tr.u])
    y = np.concatenate([np.zeros(d), tr.y])
    rows = []
    for k in range(steps):
        rows.append(np.concatenate([tr.x[k], tr.xh[k], u[du + k - 1::-1][:du] if du else [],
                                    y[d + k - 1::-1][:d] if d else []]))
    return np.array(rows)


def growth_rate(tr):
    """``exp`` of the least-squares slope of ``log |[x; xh]|`` over the second half of the run."""
    r = np.log(np.linalg.norm(np.hstack([tr.x, tr.xh]), axis=1))
    k = np.arange(r.size)
    half = r.size // 2
    return float(np.exp(np.polyfit(k[half:], r[half:], 1)[0]))


def _growth_cases():
    beam = section_4_2_designs()
    cases = [(f"beam {name} d={d}", ctl, None, d, 0) for name, ctl in beam.items() for d in range(4)]
    cases.append(("beam lq_diag d_in=1", beam["lq_diag"], None, 0, 1))
    cases.append(("beam manual, physical plant d=1", beam["manual"], models.flexible_beam(damping="physical"), 1, 0))
    cases.append(("reduced on the beam d=1", section_4_3_design(), models.flexible_beam(), 1, 0))
    rng = np.random.default_rng(2024)
    for i, (n, d, din, gamma) in enumerate([(2, 0, 0, 0.6), (3, 1, 0, 0.75), (3, 2, 1, 0.5), (4, 0, 2, 0.8),
                                            (2, 0, 0, -1.2), (3, 3, 3, 0.9), (4, 1, 1, 0.2)]):
        ctl = random_controller(rng, n, gamma=gamma)
        plant = None if i % 2 == 0 else random_model(rng, n + 1)
        cases.append((f"random n={n} d={d} din={din} gamma={gamma}", ctl, plant, d, din))
    return cases


GROWTH_CASES = _growth_cases()
ANALYSES = [obdsmc.loop_matrix, obdsmc.stability]


@pytest.mark.parametrize("n, n_p, plant_kind, d, din", _loop_cases())
def test_loop_matrix_matches_the_recursion_on_unit_vectors(n, n_p, plant_kind, d, din):
    rng = np.random.default_rng([n, n_p, d, din, len(plant_kind)])
    ctl = random_controller(rng, n)
    if plant_kind == "model":
        plant = None
    elif plant_kind == "perturbed":
        plant = perturbed(ctl.model, rng, 0.1)
    else:
        plant = random_model(rng, n_p)
    lm = obdsmc.loop_matrix(ctl, plant=plant, observer_delay=d, input_delay=din)
    M, layout = reference_loop_matrix(ctl, plant, d, din)
    assert isinstance(lm, obdsmc.LoopMatrix)
    assert lm.matrix.shape == M.shape == (n_p + n + max(d, din) + d,) * 2
    scale = max(1.0, np.abs(M).max())
    np.testing.assert_allclose(lm.matrix, M, rtol=0, atol=1e-14 * scale)
    # Structural zeros and the shift ones are exact, not just small.
    np.testing.assert_array_equal(lm.matrix == 0, M == 0)
    assert set(lm.layout) >= {"plant", "estimate", "u_line", "y_line"}
    for key, sl in layout.items():
        assert lm.layout[key] == sl, key
    assert (lm.observer_delay, lm.input_delay) == (d, din)


def test_loop_matrix_of_the_beam_designs(beam_designs):
    """The thesis's designs, with their real conditioning (L has entries of order 1e2)."""
    for ctl in beam_designs.values():
        for d in range(4):
            for din in range(3):
                lm = obdsmc.loop_matrix(ctl, observer_delay=d, input_delay=din)
                M, _ = reference_loop_matrix(ctl, None, d, din)
                np.testing.assert_allclose(lm.matrix, M, rtol=0, atol=1e-14 * max(1.0, np.abs(M).max()))


def test_default_plant_is_the_model_and_integer_types_are_accepted():
    rng = np.random.default_rng(5)
    ctl = random_controller(rng, 3)
    same = obdsmc.Model(ctl.model.A.copy(), ctl.model.B.copy(), ctl.model.C.copy(), ctl.model.Ts)
    a = obdsmc.loop_matrix(ctl, observer_delay=2, input_delay=1)
    b = obdsmc.loop_matrix(ctl, plant=same, observer_delay=np.int64(2), input_delay=np.uint8(1))
    np.testing.assert_array_equal(a.matrix, b.matrix)
    assert a.layout == b.layout
    assert type(b.observer_delay) is int and type(b.input_delay) is int


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_theorem1_without_delay_the_spectrum_separates(n, seed):
    rng = np.random.default_rng([17, n, seed])
    ctl = random_controller(rng, n, gamma=rng.uniform(-0.9, 0.9))
    lm = obdsmc.loop_matrix(ctl)
    assert lm.matrix.shape == (2 * n, 2 * n)
    assert match_distance(np.linalg.eigvals(lm.matrix), nominal_spectrum(ctl)) < 1e-7
    s = obdsmc.stability(ctl)
    check_stability_fields(s, lm.matrix)
    assert s.nominal_distance < 1e-7
    # Labelled by the part whose eigenvalue it is (the random poles keep the two parts well apart).
    m = ctl.model
    d_aeq = np.min(np.abs(np.linalg.eigvals(ctl.equivalent_matrix()) - s.dominant))
    d_obs = np.min(np.abs(np.linalg.eigvals(m.A - np.outer(ctl.H, m.C)) - s.dominant))
    assert abs(d_aeq - d_obs) > 1e-6
    assert s.dominant_part == ("A_eq" if d_aeq < d_obs else "observer")
    # Passing the model explicitly as the plant changes nothing.
    s2 = obdsmc.stability(ctl, plant=obdsmc.Model(ctl.model.A, ctl.model.B, ctl.model.C, ctl.model.Ts))
    np.testing.assert_allclose(s2.eigenvalues, s.eigenvalues, atol=1e-12)


@pytest.mark.parametrize("n", [2, 3, 4, 5])
@pytest.mark.parametrize("which", ["A_eq", "observer"])
@pytest.mark.parametrize("gamma_sign", [1, -1])
def test_theorem1_labels_the_dominant_part(n, which, gamma_sign):
    """A slow ``gamma`` (A_eq) or a slow observer pole decides which part dominates; ``|gamma| > 1`` makes the
    A_eq part unstable and the analysis says so."""
    rng = np.random.default_rng([23, n, gamma_sign + 1])
    if which == "A_eq":
        gamma = gamma_sign * (0.9 if gamma_sign > 0 else 1.3)
        obs = distinct_real(rng, n, 0.5)
    else:
        gamma = gamma_sign * 0.3
        obs = np.r_[distinct_real(rng, n - 1, 0.5), 0.95 * gamma_sign]
    ctl = random_controller(rng, n, surface_radius=0.4, observer_poles=obs, gamma=gamma)
    s = obdsmc.stability(ctl)
    check_stability_fields(s, obdsmc.loop_matrix(ctl).matrix)
    assert s.dominant_part == which
    want = gamma if which == "A_eq" else 0.95 * gamma_sign
    assert s.dominant == pytest.approx(want, abs=1e-8)
    assert s.rho == pytest.approx(abs(want), abs=1e-8)
    assert s.stable is (abs(want) < 1)
    assert s.nominal_distance < 1e-8


def test_theorem1_for_the_thesis_designs(beam_designs):
    cases = [*beam_designs.values(), section_4_3_design()]
    for ctl in cases:
        s = obdsmc.stability(ctl)
        # The manual design has the double eigenvalue gamma = 0.7 = a placed pole, computed only to about
        # sqrt(eps) * ||M|| (it splits into 0.7 ± 2e-6 i here and 0.7 ± 3e-8 in A_eq).
        assert match_distance(s.eigenvalues, nominal_spectrum(ctl)) < 1e-5
        assert s.nominal_distance < 1e-6
    for ctl in beam_designs.values():
        s = obdsmc.stability(ctl)
        # The observer pair 0.744 ± 0.667i (|.| = 0.99921) is slower than every A_eq eigenvalue.
        assert s.dominant_part == "observer"
        assert s.rho == pytest.approx(abs(0.744 + 0.667j), rel=1e-12)
        assert s.stable
    s = obdsmc.stability(cases[-1])
    assert s.dominant_part == "A_eq" and s.rho == pytest.approx(max(abs(np.linalg.eigvals(
        cases[-1].equivalent_matrix()))), rel=1e-9)


def test_delay_or_mismatch_moves_the_dominant_mode(beam_designs):
    s = obdsmc.stability(beam_designs["manual"], observer_delay=1)
    assert s.dominant_part == "delay/mismatch"
    assert s.nominal_distance > 1e-2
    check_stability_fields(s, obdsmc.loop_matrix(beam_designs["manual"], observer_delay=1).matrix)
    # A plant unlike the model, no delay: still classified by distance to the nominal spectrum.
    rng = np.random.default_rng(3)
    ctl = random_controller(rng, 3, gamma=0.5)
    plant = obdsmc.Model(ctl.model.A * 1.6, ctl.model.B, ctl.model.C, ctl.model.Ts)
    s = obdsmc.stability(ctl, plant=plant)
    lm = obdsmc.loop_matrix(ctl, plant=plant)
    check_stability_fields(s, lm.matrix)
    dist = np.min(np.abs(nominal_spectrum(ctl) - s.dominant))
    assert s.nominal_distance == pytest.approx(dist, rel=1e-6, abs=1e-12)
    assert dist > 0.1 and s.dominant_part == "delay/mismatch" and not s.stable
    # A mismatch too small to move the dominant mode past the 1e-6 tolerance keeps the nominal label.
    tiny = obdsmc.Model(ctl.model.A * (1 + 1e-9), ctl.model.B, ctl.model.C, ctl.model.Ts)
    s0, s1 = obdsmc.stability(ctl), obdsmc.stability(ctl, plant=tiny)
    assert s1.dominant_part == s0.dominant_part != "delay/mismatch"
    assert s1.nominal_distance < 1e-7


def test_growth_cases_cover_stable_and_unstable_loops():
    rhos = [obdsmc.stability(c, plant=p, observer_delay=d, input_delay=di).rho for _, c, p, d, di in GROWTH_CASES]
    assert sum(r < 1 for r in rhos) >= 5 and sum(r > 1 for r in rhos) >= 5


@pytest.mark.parametrize("name, ctl, plant, d, din", GROWTH_CASES, ids=[c[0] for c in GROWTH_CASES])
def test_rho_is_the_growth_rate_of_small_signal_runs(name, ctl, plant, d, din):
    s = obdsmc.stability(ctl, plant=plant, observer_delay=d, input_delay=din)
    rho = s.rho
    assert abs(np.log(rho)) > 5e-4, "too close to 1 to tell growth from decay"
    # Long enough to see the dominant mode, short enough to stay in floating-point range.
    steps = int(min(4000, max(600, 450 / abs(np.log(rho)))))
    # Growth or decay by about e^450 ~ 1e195 from 1e-140 or 1e140: s/phi stays within (1e-295, 1e-3).
    scale, phi = (1e-140 if rho > 1 else 1e140), 1e150
    rng = np.random.default_rng(len(name))
    _, tr = small_signal_run(ctl, plant, d, din, steps, scale, rng, phi)
    assert tr.u.shape[0] == steps
    est = growth_rate(tr)
    assert est == pytest.approx(rho, abs=1e-3)
    r = np.linalg.norm(np.hstack([tr.x, tr.xh]), axis=1)
    grows = bool(r[-50:].max() > r[steps // 2 - 50:steps // 2].max())
    assert grows == (rho > 1) == (not s.stable)


@pytest.mark.parametrize("name, ctl, plant, d, din", GROWTH_CASES, ids=[c[0] for c in GROWTH_CASES])
def test_simulated_state_is_M_power_k_times_zeta0(name, ctl, plant, d, din):
    rng = np.random.default_rng(len(name) + 1)
    steps = 300
    wide, tr = small_signal_run(ctl, plant, d, din, steps, 1e-3, rng, 1e150)
    M = obdsmc.loop_matrix(wide, plant=plant, observer_delay=d, input_delay=din).matrix
    Z = zeta_from_run(tr, d, din)
    assert np.all(Z[0, tr.x.shape[1] + ctl.model.n:] == 0)
    # Each sample is one application of M, to rounding.
    step_err = np.linalg.norm(Z[1:] - Z[:-1] @ M.T, axis=1) / (np.linalg.norm(M, 2) * np.linalg.norm(Z[:-1], axis=1))
    assert step_err.max() < 1e-14
    # And the whole run is M^k zeta(0): the rounding errors of each step that fall on the dominant mode are
    # carried along with it, so the relative error grows about like k eps cond(lambda_max) (the eigenvalue
    # condition number 1/|y^H x|: ~2e2 for the beam designs, 1.2e3 for one of the random ones).
    w, vl, vr = sla.eig(M, left=True, right=True)
    i = int(np.argmax(np.abs(w)))
    cond = 1.0 / abs(vl[:, i].conj() @ vr[:, i])
    err = []
    z = Z[0].copy()
    for k in range(steps):
        err.append(np.linalg.norm(Z[k] - z) / np.linalg.norm(z))
        z = M @ z
    assert max(err) < max(1e-10, 10 * steps * np.finfo(float).eps * cond)


# --- several inputs and outputs -------------------------------------------------------------------------------------

@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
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


# --- bad inputs -----------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("fn", ANALYSES, ids=lambda f: f.__name__)
@pytest.mark.parametrize("arg", ["observer_delay", "input_delay"])
@pytest.mark.parametrize("bad", [-1, 1.0, 1.5, "1", True, None, np.float64(2.0), 2001, 10**6, 2**70])
def test_bad_delays_are_refused_naming_the_argument(beam_lq_identity, fn, arg, bad):
    raises_naming(obdsmc.ParameterError, arg, fn, beam_lq_identity, **{arg: bad})


@pytest.mark.parametrize("fn", ANALYSES + [obdsmc.delay_margin], ids=lambda f: f.__name__)
def test_controller_and_plant_types(beam_lq_identity, fn):
    raises_naming(obdsmc.ParameterError, "controller", fn, "not a controller")
    raises_naming(obdsmc.ParameterError, "controller", fn, beam_lq_identity.model)
    raises_naming(obdsmc.ParameterError, "plant", fn, beam_lq_identity, plant=np.eye(4))
    m = beam_lq_identity.model
    raises_naming(obdsmc.ParameterError, "plant", fn, beam_lq_identity, plant=(m.A, m.B, m.C))


@pytest.mark.parametrize("fn", ANALYSES + [obdsmc.delay_margin], ids=lambda f: f.__name__)
@pytest.mark.parametrize("attr, value, exc, name", [
    ("B", np.ones(3), obdsmc.ShapeError, "plant B"),
    ("C", np.ones(5), obdsmc.ShapeError, "plant C"),
    ("A", np.ones((4, 3)), obdsmc.ShapeError, "plant A"),
    ("A", np.full((4, 4), np.nan), obdsmc.NonFiniteError, "plant A"),
])
def test_incompatible_plant_matrices(beam_lq_identity, fn, attr, value, exc, name):
    raises_naming(exc, name, fn, beam_lq_identity, plant=broken_plant(beam_lq_identity.model, attr, value))


@pytest.mark.parametrize("fn", ANALYSES + [obdsmc.delay_margin], ids=lambda f: f.__name__)
def test_plant_sampled_at_another_rate_is_refused_as_in_simulate(beam_lq_identity, fn):
    """Regression (consistency): simulate refuses a plant whose sampling period differs from the design model's
    ("plant: its sampling period ... differs"); the analysis silently builds a loop of two discrete systems at
    different rates, which describes no sampled loop."""
    m = beam_lq_identity.model
    other = obdsmc.Model(m.A, m.B, m.C, 2 * m.Ts)
    xd = np.zeros((3, m.n))
    raises_naming(obdsmc.ParameterError, "plant", obdsmc.simulate, beam_lq_identity, xd, plant=other)
    raises_naming(obdsmc.ParameterError, "plant", fn, beam_lq_identity, plant=other)
