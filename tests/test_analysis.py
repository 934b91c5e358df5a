"""The boundary-layer stability analysis (``obdsmc.analysis``): loop matrix, spectral radius, delay margin and the
robust surface search.

Everything is checked against constructions written here from the equations, not from the package's code:

- the loop matrix is rebuilt column by column by running the linear recursion of the loop (explicit histories of
  ``u`` and ``y``) on the unit vectors of ``zeta``;
- Theorem 1 of the thesis (Chapter 3, ``A_eq`` (3.12)) is the no-delay, no-mismatch special case:
  ``eig(M) = eig(A_eq) ∪ eig(A - HC)``;
- ``rho(M)`` is compared with the growth of small-signal runs of :func:`obdsmc.simulate` (a very wide boundary
  layer keeps the law linear), and the simulated state with ``M^k zeta(0)``;
- the thesis's Section 4.2 designs (manual ``place_g``, the two LQ surfaces) are read through the analysis.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg as sla

import obdsmc
from numerics import match_distance
from obdsmc import models

BEAM_OBSERVER_POLES = [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j]


# ----------------------------------------------------------------------------------------------------------------
# Independent constructions
# ----------------------------------------------------------------------------------------------------------------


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


def distinct_real(rng, k, radius):
    """``k`` real poles in ``(-radius, radius)``, at least ``radius / (2k)`` apart."""
    if k == 0:
        return np.zeros(0)
    base = np.linspace(-radius, radius, k + 2)[1:-1]
    return base + rng.uniform(-0.2, 0.2, k) * (2 * radius / (k + 2))


def random_model(rng, n, Ts=0.1):
    return obdsmc.Model(rng.standard_normal((n, n)) / np.sqrt(n), rng.standard_normal(n), rng.standard_normal(n),
                        Ts)


def random_controller(rng, n, *, surface_radius=0.6, observer_poles=None, gamma=0.75, model=None):
    m = random_model(rng, n) if model is None else model
    G = [1.0] if n == 1 else obdsmc.place_g(m.A, m.B, distinct_real(rng, n - 1, surface_radius))
    if observer_poles is None:
        observer_poles = distinct_real(rng, n, 0.6)
    H = obdsmc.observer_gain(m.A, m.C, observer_poles)
    return obdsmc.Controller(m, G, H, 1.0 - gamma, 1.0)


def perturbed(model, rng, size=0.05):
    """The same order, every matrix moved by a relative ``size``."""
    return obdsmc.Model(model.A * (1 + size * rng.standard_normal(model.A.shape)),
                        model.B * (1 + size * rng.standard_normal(model.n)),
                        model.C * (1 + size * rng.standard_normal(model.n)), model.Ts)


def beam_designs():
    """Section 4.2: the c2d beam (printed damping), the observer of 4.2.1 and the three surfaces."""
    m = models.flexible_beam()
    H = obdsmc.observer_gain(m.A, m.C, BEAM_OBSERVER_POLES)
    return {
        "manual": obdsmc.Controller(m, obdsmc.place_g(m.A, m.B, [0.5, 0.6, 0.7]), H, 0.3, 1.0),
        "lq_identity": obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.eye(4)), H, 0.25, 1.0),
        "lq_diag": obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([7000.0, 250, 1, 1])), H, 0.25, 1.0),
    }


def reduced_design():
    """Section 4.3: the double-integrator design model with lqsmc(diag(5, 100))."""
    m = models.reduced_beam()
    H = obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j])
    return obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100])), H, 0.25, 1.0)


@pytest.fixture(scope="module")
def beam():
    return beam_designs()


# ----------------------------------------------------------------------------------------------------------------
# 1. The loop matrix, rebuilt independently
# ----------------------------------------------------------------------------------------------------------------


def _loop_cases():
    cases = []
    for n, n_p in [(1, 1), (2, 2), (3, 3), (2, 4), (4, 2), (3, 1)]:
        for plant_kind in ("model", "perturbed", "other order") if n == n_p else ("other order",):
            for d in range(4):
                for din in range(4):
                    cases.append((n, n_p, plant_kind, d, din))
    return cases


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


def test_loop_matrix_of_the_beam_designs(beam):
    """The thesis's designs, with their real conditioning (L has entries of order 1e2)."""
    for ctl in beam.values():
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


# ----------------------------------------------------------------------------------------------------------------
# 2. Theorem 1 as the no-delay special case
# ----------------------------------------------------------------------------------------------------------------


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


def test_theorem1_for_the_thesis_designs(beam):
    cases = [*beam.values(), reduced_design()]
    for ctl in cases:
        s = obdsmc.stability(ctl)
        # The manual design has the double eigenvalue gamma = 0.7 = a placed pole, computed only to about
        # sqrt(eps) * ||M|| (it splits into 0.7 ± 2e-6 i here and 0.7 ± 3e-8 in A_eq).
        assert match_distance(s.eigenvalues, nominal_spectrum(ctl)) < 1e-5
        assert s.nominal_distance < 1e-6
    for ctl in beam.values():
        s = obdsmc.stability(ctl)
        # The observer pair 0.744 ± 0.667i (|.| = 0.99921) is slower than every A_eq eigenvalue.
        assert s.dominant_part == "observer"
        assert s.rho == pytest.approx(abs(0.744 + 0.667j), rel=1e-12)
        assert s.stable
    s = obdsmc.stability(cases[-1])
    assert s.dominant_part == "A_eq" and s.rho == pytest.approx(max(abs(np.linalg.eigvals(
        cases[-1].equivalent_matrix()))), rel=1e-9)


def test_delay_or_mismatch_moves_the_dominant_mode(beam):
    s = obdsmc.stability(beam["manual"], observer_delay=1)
    assert s.dominant_part == "delay/mismatch"
    assert s.nominal_distance > 1e-2
    check_stability_fields(s, obdsmc.loop_matrix(beam["manual"], observer_delay=1).matrix)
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


# ----------------------------------------------------------------------------------------------------------------
# 3. rho against small-signal simulations
# ----------------------------------------------------------------------------------------------------------------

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
    beam = beam_designs()
    cases = [(f"beam {name} d={d}", ctl, None, d, 0) for name, ctl in beam.items() for d in range(4)]
    cases.append(("beam lq_diag d_in=1", beam["lq_diag"], None, 0, 1))
    cases.append(("beam manual, physical plant d=1", beam["manual"], models.flexible_beam(damping="physical"), 1, 0))
    cases.append(("reduced on the beam d=1", reduced_design(), models.flexible_beam(), 1, 0))
    rng = np.random.default_rng(2024)
    for i, (n, d, din, gamma) in enumerate([(2, 0, 0, 0.6), (3, 1, 0, 0.75), (3, 2, 1, 0.5), (4, 0, 2, 0.8),
                                            (2, 0, 0, -1.2), (3, 3, 3, 0.9), (4, 1, 1, 0.2)]):
        ctl = random_controller(rng, n, gamma=gamma)
        plant = None if i % 2 == 0 else random_model(rng, n + 1)
        cases.append((f"random n={n} d={d} din={din} gamma={gamma}", ctl, plant, d, din))
    return cases


GROWTH_CASES = _growth_cases()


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


# ----------------------------------------------------------------------------------------------------------------
# 4. The thesis's claims through the analysis, and the delay margin
# ----------------------------------------------------------------------------------------------------------------


def test_manual_design_meets_the_conditions_but_one_sample_destabilises_it(beam):
    """Section 4.2.3 / Chapter 5: Conditions 1-2 and a stable observer hold, yet one sample of observer delay
    makes the loop unstable — the conditions are not sufficient with delay."""
    ctl = beam["manual"]
    rep = ctl.report()
    assert rep.condition1 and rep.condition2
    assert np.max(np.abs(ctl.observer_eigenvalues())) < 1
    assert obdsmc.stability(ctl).stable
    s1 = obdsmc.stability(ctl, observer_delay=1)
    assert s1.rho > 1.1 and not s1.stable
    assert s1.dominant_part == "delay/mismatch"
    assert obdsmc.delay_margin(ctl, max_delay=3).margin == 0


@pytest.mark.parametrize("name", ["lq_identity", "lq_diag"])
def test_lq_designs_tolerate_one_sample_but_not_two(beam, name):
    """Section 4.2.4: the LQ surfaces survive the one-sample delay the manual design does not; two samples are
    too many for either (the analysis's sharper statement)."""
    ctl = beam[name]
    assert ctl.report().condition2
    assert obdsmc.stability(ctl, observer_delay=1).stable
    assert not obdsmc.stability(ctl, observer_delay=2).stable
    dm = obdsmc.delay_margin(ctl, max_delay=3)
    assert dm.margin == 1
    assert dm.margin > obdsmc.delay_margin(beam["manual"], max_delay=3).margin


def margin_of(rhos):
    """The largest j with rho[0..j] all < 1, or None."""
    j = -1
    for r in rhos:
        if not r < 1:
            break
        j += 1
    return None if j < 0 else j


@pytest.mark.parametrize("kind", ["observer", "input"])
@pytest.mark.parametrize("other", [0, 2])
def test_delay_margin_is_consistent_with_its_rho_array(beam, kind, other):
    rng = np.random.default_rng([31, other, len(kind)])
    ctls = [*beam.values(), reduced_design(), random_controller(rng, 3, gamma=0.8),
            random_controller(rng, 2, gamma=-1.2)]
    margins = set()
    for ctl in ctls:
        dm = obdsmc.delay_margin(ctl, kind=kind, max_delay=6, other_delay=other)
        assert isinstance(dm, obdsmc.DelayMargin) and dm.kind == kind
        assert dm.rho.shape == (7,)
        want = [obdsmc.stability(ctl, **({"observer_delay": j, "input_delay": other} if kind == "observer" else
                                         {"observer_delay": other, "input_delay": j})).rho for j in range(7)]
        np.testing.assert_allclose(dm.rho, want, rtol=1e-12)
        assert dm.margin == margin_of(dm.rho)
        margins.add(dm.margin)
    assert None in margins and len(margins) >= 2  # the cases exercise both outcomes


def test_delay_margin_edges(beam):
    ctl = beam["lq_diag"]
    dm = obdsmc.delay_margin(ctl, max_delay=0)
    assert dm.rho.shape == (1,) and dm.margin == 0
    # Stable for every delay examined: the margin is max_delay itself. A scalar loop with small gains
    # (a = 0.5, observer pole 0.3, L = gamma - a = -0.1): rho(d = 0..6) = 0.4, 0.316, 0.539, ... < 1.
    m = obdsmc.Model([[0.5]], [1.0], [1.0], 0.1)
    quiet = obdsmc.Controller(m, [1.0], [0.2], 0.6, 1.0)
    for kind in ("observer", "input"):
        dm = obdsmc.delay_margin(quiet, kind=kind, max_delay=6, other_delay=3)
        assert np.all(dm.rho < 1) and dm.margin == 6
    # The scalar loop without delay: eig = {gamma, a - h c} = {0.4, 0.3}.
    assert obdsmc.delay_margin(quiet, max_delay=1).rho[0] == pytest.approx(0.4, rel=1e-14)


# ----------------------------------------------------------------------------------------------------------------
# 5. The robust search
# ----------------------------------------------------------------------------------------------------------------

SAMPLES, ROUNDS = 200, 3


@pytest.fixture(scope="module")
def beam_model_and_H():
    m = models.flexible_beam()
    return m, obdsmc.observer_gain(m.A, m.C, BEAM_OBSERVER_POLES)


@pytest.fixture(scope="module")
def robust_d1(beam_model_and_H):
    m, H = beam_model_and_H
    return obdsmc.robust_lqsmc(m, H, observer_delay=1, samples=SAMPLES, rounds=ROUNDS, seed=3)


def test_robust_search_is_deterministic(beam_model_and_H, robust_d1):
    m, H = beam_model_and_H
    again = obdsmc.robust_lqsmc(m, H, observer_delay=1, samples=SAMPLES, rounds=ROUNDS, seed=3)
    for field in ("params", "candidates_params", "candidates_rho", "candidates_cost"):
        np.testing.assert_array_equal(getattr(again, field), getattr(robust_d1, field))
    assert (again.rho, again.stable, again.cost) == (robust_d1.rho, robust_d1.stable, robust_d1.cost)
    np.testing.assert_array_equal(again.controller.G, robust_d1.controller.G)
    other = obdsmc.robust_lqsmc(m, H, observer_delay=1, samples=SAMPLES, rounds=ROUNDS, seed=4)
    assert not np.array_equal(other.candidates_params, robust_d1.candidates_params)


def test_robust_result_is_its_best_candidate_and_reproducible(beam_model_and_H, robust_d1):
    m, H = beam_model_and_H
    r = robust_d1
    assert isinstance(r, obdsmc.RobustDesign)
    assert r.candidates_params.shape == (SAMPLES * ROUNDS, m.n + 1)
    assert r.candidates_rho.shape == r.candidates_cost.shape == (SAMPLES * ROUNDS,)
    # Without xd there is no tie-break cost: the result is the smallest rho among all candidates.
    assert np.all(np.isinf(r.candidates_cost)) and np.isinf(r.cost)
    assert r.rho == np.min(r.candidates_rho)
    i = int(np.argmin(r.candidates_rho))
    np.testing.assert_array_equal(r.params, r.candidates_params[i])
    # The candidates stay in the default box: log10 Q_ii in [-2, 5], gamma in [0, 0.95].
    assert np.all(r.candidates_params[:, :-1] >= -2 - 1e-12) and np.all(r.candidates_params[:, :-1] <= 5 + 1e-12)
    assert np.all(r.candidates_params[:, -1] >= 0) and np.all(r.candidates_params[:, -1] <= 0.95)
    # The controller is the design its parameters describe.
    gamma = r.params[-1]
    ctl = r.controller
    assert ctl.model is m and ctl.phi == 1.0
    assert ctl.K == pytest.approx(1.0 - gamma, rel=1e-14, abs=1e-15)
    np.testing.assert_allclose(ctl.G, obdsmc.lqsmc(m.A, m.B, np.diag(10.0 ** r.params[:-1])), rtol=1e-9)
    np.testing.assert_array_equal(ctl.H, H)
    # The reported rho is the analysis's rho for the same delays.
    s = obdsmc.stability(ctl, observer_delay=1)
    assert r.rho == pytest.approx(s.rho, rel=1e-12)
    assert r.stable is s.stable is True
    # At least as good as the thesis's LQ design at one sample of delay (both are held at the observer's
    # 0.744 ± 0.667i, which no surface moves).
    thesis = obdsmc.stability(beam_designs()["lq_diag"], observer_delay=1).rho
    assert r.rho <= thesis + 1e-10


def test_robust_search_stabilises_two_samples_where_the_thesis_designs_fail(beam_model_and_H, beam):
    m, H = beam_model_and_H
    r = obdsmc.robust_lqsmc(m, H, observer_delay=2, samples=SAMPLES, rounds=ROUNDS, seed=0)
    assert r.stable
    assert r.rho == pytest.approx(obdsmc.stability(r.controller, observer_delay=2).rho, rel=1e-12)
    for ctl in beam.values():
        assert r.rho < obdsmc.stability(ctl, observer_delay=2).rho


def test_robust_place_g(beam_model_and_H):
    m, H = beam_model_and_H
    r = obdsmc.robust_place_g(m, H, observer_delay=1, samples=SAMPLES, rounds=ROUNDS, seed=2,
                              pole_range=(-0.9, 0.9), gamma_range=(0.1, 0.9))
    again = obdsmc.robust_place_g(m, H, observer_delay=1, samples=SAMPLES, rounds=ROUNDS, seed=2,
                                  pole_range=(-0.9, 0.9), gamma_range=(0.1, 0.9))
    np.testing.assert_array_equal(r.candidates_params, again.candidates_params)
    assert r.candidates_params.shape == (SAMPLES * ROUNDS, m.n)
    assert np.all(np.abs(r.candidates_params[:, :-1]) <= 0.9)
    assert np.all((r.candidates_params[:, -1] >= 0.1) & (r.candidates_params[:, -1] <= 0.9))
    assert r.rho == np.min(r.candidates_rho)
    np.testing.assert_allclose(r.controller.G, obdsmc.place_g(m.A, m.B, r.params[:-1]), rtol=1e-9)
    assert r.controller.K == pytest.approx(1.0 - r.params[-1], rel=1e-14, abs=1e-15)
    assert r.rho == pytest.approx(obdsmc.stability(r.controller, observer_delay=1).rho, rel=1e-12)
    # Better than the thesis's manual place_g design, which one sample destabilises.
    assert r.stable and r.rho < obdsmc.stability(beam_designs()["manual"], observer_delay=1).rho


def test_robust_search_with_xd_breaks_ties_by_tracking_cost(beam_model_and_H):
    m, H = beam_model_and_H
    xd = obdsmc.xd_lqr(m, 80)
    r = obdsmc.robust_lqsmc(m, H, observer_delay=1, xd=xd, samples=100, rounds=2, seed=5)
    rho_min = np.min(r.candidates_rho)
    tied = r.candidates_rho <= rho_min + 1e-4
    assert r.rho <= rho_min + 1e-4
    assert r.cost == np.min(r.candidates_cost[tied])
    # The cost is the ISE of y - C xd of the delayed run of the returned controller.
    tr = obdsmc.simulate(r.controller, xd, observer_delay=1)
    assert not tr.diverged
    assert r.cost == pytest.approx(np.sum((tr.y - tr.y_desired) ** 2), rel=1e-9)


def test_robust_search_against_a_mismatched_plant(beam_model_and_H):
    """The reduced (double-integrator) design model against the full beam, one sample of delay."""
    m = models.reduced_beam()
    H = obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j])
    plant = models.flexible_beam(damping="physical")
    r = obdsmc.robust_lqsmc(m, H, plant=plant, observer_delay=1, samples=SAMPLES, rounds=ROUNDS, seed=1)
    s = obdsmc.stability(r.controller, plant=plant, observer_delay=1)
    assert r.rho == pytest.approx(s.rho, rel=1e-12)
    assert r.rho == np.min(r.candidates_rho)
    assert r.rho <= obdsmc.stability(reduced_design(), plant=plant, observer_delay=1).rho + 1e-12


# ----------------------------------------------------------------------------------------------------------------
# 6. Bad inputs
# ----------------------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ctl():
    return beam_designs()["lq_identity"]


def raises_naming(exc, arg, fn, *a, **kw):
    with pytest.raises(exc) as info:
        fn(*a, **kw)
    assert isinstance(info.value, obdsmc.ObdsmcError)
    assert arg in str(info.value), str(info.value)
    return info.value


ANALYSES = [obdsmc.loop_matrix, obdsmc.stability]


@pytest.mark.parametrize("fn", ANALYSES, ids=lambda f: f.__name__)
@pytest.mark.parametrize("arg", ["observer_delay", "input_delay"])
@pytest.mark.parametrize("bad", [-1, 1.0, 1.5, "1", True, None, np.float64(2.0), 2001, 10**6, 2**70])
def test_bad_delays_are_refused_naming_the_argument(ctl, fn, arg, bad):
    raises_naming(obdsmc.ParameterError, arg, fn, ctl, **{arg: bad})


@pytest.mark.parametrize("fn", ANALYSES + [obdsmc.delay_margin], ids=lambda f: f.__name__)
def test_controller_and_plant_types(ctl, fn):
    raises_naming(obdsmc.ParameterError, "controller", fn, "not a controller")
    raises_naming(obdsmc.ParameterError, "controller", fn, ctl.model)
    raises_naming(obdsmc.ParameterError, "plant", fn, ctl, plant=np.eye(4))
    raises_naming(obdsmc.ParameterError, "plant", fn, ctl, plant=(ctl.model.A, ctl.model.B, ctl.model.C))


def _broken_plant(model, attr, value):
    """A Model validates its own shapes on construction; break one afterwards to reach the loop code's checks."""
    p = obdsmc.Model(model.A, model.B, model.C, model.Ts)
    setattr(p, attr, value)
    return p


@pytest.mark.parametrize("fn", ANALYSES + [obdsmc.delay_margin], ids=lambda f: f.__name__)
@pytest.mark.parametrize("attr, value, exc, name", [
    ("B", np.ones(3), obdsmc.ShapeError, "plant B"),
    ("C", np.ones(5), obdsmc.ShapeError, "plant C"),
    ("A", np.ones((4, 3)), obdsmc.ShapeError, "plant A"),
    ("A", np.full((4, 4), np.nan), obdsmc.NonFiniteError, "plant A"),
])
def test_incompatible_plant_matrices(ctl, fn, attr, value, exc, name):
    raises_naming(exc, name, fn, ctl, plant=_broken_plant(ctl.model, attr, value))


def test_delay_margin_bad_kind_and_delays(ctl):
    for kind in ("plant", "Observer", "", None, ["observer"]):
        raises_naming(obdsmc.ParameterError, "kind", obdsmc.delay_margin, ctl, kind=kind)
    for bad in (-1, 1.5, "3", True):
        raises_naming(obdsmc.ParameterError, "max_delay", obdsmc.delay_margin, ctl, max_delay=bad)
        raises_naming(obdsmc.ParameterError, "other_delay", obdsmc.delay_margin, ctl, other_delay=bad)
    raises_naming(obdsmc.ParameterError, "max_delay", obdsmc.delay_margin, ctl, max_delay=10**6)


@pytest.mark.parametrize("kind", ["observer", "input"])
def test_delay_margin_other_delay_beyond_the_loop_limit_is_named_as_other_delay(ctl, kind):
    """Regression (fixed): the loop matrix's 2000-sample limit is reported as ``input_delay`` / ``observer_delay``, which the
    caller of delay_margin never passed; the argument is ``other_delay``."""
    raises_naming(obdsmc.ParameterError, "other_delay", obdsmc.delay_margin, ctl, kind=kind, max_delay=0,
                  other_delay=2001, rho=True)


@pytest.mark.parametrize("max_delay", [147, 500, 3000, 200_000, 10**30])
def test_delay_margin_quotes_the_limit_it_enforces(max_delay):
    """Regression (fixed): a max_delay over the loop-order limit was refused quoting the loop matrix's 2000 samples
    or the 100000 samples of a delay argument, far from the 146 samples the scan accepts on the beam."""
    m = obdsmc.models.flexible_beam()
    H = obdsmc.observer_gain(m.A, m.C, [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j])
    ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.eye(4)), H, 0.25, 1.0)
    with pytest.raises(obdsmc.ParameterError, match=r"^max_delay: .*at most 146 samples here$"):
        obdsmc.delay_margin(ctl, max_delay=max_delay, rho=True)
    assert obdsmc.delay_margin(ctl, max_delay=146).rho.shape == (147,)
    with pytest.raises(obdsmc.ParameterError, match=r"^other_delay: with observer_delay = 3000, .*order 6008 .*up to order 300"):
        obdsmc.delay_margin(ctl, max_delay=1, other_delay=3000, kind="input", rho=True)


DELAY_MARGIN_CHILD = """
import numpy as np, obdsmc
m = obdsmc.models.reduced_beam()
ctl = obdsmc.Controller(m, [1.0, 2.0], [0.3, 0.4], 0.25, 1.0)
try:
    obdsmc.delay_margin(ctl, max_delay=2001)
except obdsmc.ObdsmcError as e:
    print("error", str(e).startswith("max_delay"), e)
except BaseException as e:
    print("raised", type(e).__name__, e)
else:
    print("ran")
"""


def test_delay_margin_beyond_the_loop_limit_is_refused_up_front():
    """Regression (fixed): max_delay is bounded at 10000 but every loop matrix at 2000, so max_delay = 2001 first computes the
    eigenvalues of 2000 matrices of order up to ~4000 (hours) before failing on the 2001st, with an error that
    names ``observer_delay``. It should be refused at once, naming ``max_delay`` (or it should run)."""
    try:
        out = subprocess.run([sys.executable, "-c", DELAY_MARGIN_CHILD], capture_output=True, text=True,
                             timeout=6)
    except subprocess.TimeoutExpired:
        pytest.fail("delay_margin(max_delay=2001) neither returned nor raised within 6 s")
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("error True") or out.stdout.startswith("ran"), out.stdout


# --- robust search -----------------------------------------------------------------------------------------------


def robust(fn, m, H, **kw):
    kw.setdefault("samples", 10)
    kw.setdefault("rounds", 1)
    return fn(m, H, **kw)


@pytest.mark.parametrize("q_range", [(0, 1), (-1, 1), (10, 1), (1, np.nan), (np.nan, 1)])
def test_robust_bad_q_range_values(beam_model_and_H, q_range):
    m, H = beam_model_and_H
    raises_naming(obdsmc.ParameterError, "q_range", robust, obdsmc.robust_lqsmc, m, H, q_range=q_range)


@pytest.mark.parametrize("q_range", [(1, np.inf), (1, 2, 3), (5,), 5, ("a", "b"), None])
def test_robust_malformed_q_range_is_an_obdsmc_error_naming_q_range(beam_model_and_H, q_range):
    """Regression (fixed): (1, inf) is reported as ``bounds`` (an internal name); a range of the wrong length, a scalar or strings
    escape as bare ValueError / TypeError from tuple unpacking or float()."""
    m, H = beam_model_and_H
    raises_naming(obdsmc.ObdsmcError, "q_range", robust, obdsmc.robust_lqsmc, m, H, q_range=q_range)


@pytest.mark.parametrize("fn", [obdsmc.robust_lqsmc, obdsmc.robust_place_g], ids=lambda f: f.__name__)
@pytest.mark.parametrize("gamma_range", [(0.9, 0.1), (np.nan, 0.5), (0.0, np.inf), (0.1, 0.2, 0.3), ("a", 1),
                                         0.5, (1.5, 2.0)])
def test_robust_bad_gamma_range_is_an_obdsmc_error_naming_gamma_range(beam_model_and_H, fn, gamma_range):
    """Regression (fixed): reversed / non-finite ranges are reported as ``bounds``; a wrong length or strings escape as bare
    ValueError; a range with gamma > 1 everywhere (K < 0 for every candidate) ends as NumericalError "no
    candidate design in the searched box could be computed" instead of naming gamma_range."""
    m, H = beam_model_and_H
    raises_naming(obdsmc.ParameterError, "gamma_range", robust, fn, m, H, gamma_range=gamma_range)


@pytest.mark.parametrize("pole_range", [(0.9, 0.1), (np.nan, 0.5), (0.1, 0.2, 0.3)])
def test_robust_place_g_bad_pole_range_names_pole_range(beam_model_and_H, pole_range):
    """Regression (fixed): as gamma_range — ``bounds`` in the message, or a bare ValueError."""
    m, H = beam_model_and_H
    raises_naming(obdsmc.ParameterError, "pole_range", robust, obdsmc.robust_place_g, m, H, pole_range=pole_range)


@pytest.mark.parametrize("arg", ["samples", "rounds"])
@pytest.mark.parametrize("bad", [0, -1, 1.5, "10", True, None, 10**6])
def test_robust_bad_counts(beam_model_and_H, arg, bad):
    m, H = beam_model_and_H
    raises_naming(obdsmc.ParameterError, arg, robust, obdsmc.robust_lqsmc, m, H, **{arg: bad})


@pytest.mark.parametrize("bad", [-1, 1.5, "0", None])
def test_robust_bad_seed(beam_model_and_H, bad):
    m, H = beam_model_and_H
    raises_naming(obdsmc.ParameterError, "seed", robust, obdsmc.robust_lqsmc, m, H, seed=bad)


@pytest.mark.parametrize("seed", [123_456, 2**32, 2**64 - 1])
def test_robust_accepts_any_64_bit_seed(beam_model_and_H, seed):
    """Regression (fixed): the seed is checked with the delay validator, so any seed above 100000 is refused with "seed: must
    be at most 100000 samples" (simulate accepts every seed in [0, 2**64))."""
    m, H = beam_model_and_H
    r = robust(obdsmc.robust_lqsmc, m, H, seed=seed)
    assert np.isfinite(r.rho)


ROBUST_BUDGET_CHILD = """
import numpy as np, obdsmc
m = obdsmc.models.reduced_beam()
H = obdsmc.observer_gain(m.A, m.C, [0.5, 0.6])
try:
    obdsmc.robust_lqsmc(m, H, samples=100000, rounds=100000)
except obdsmc.ObdsmcError as e:
    print("error", e)
except BaseException as e:
    print("raised", type(e).__name__, e)
else:
    print("ran")
"""


def test_robust_absurd_budget_is_refused_not_an_abort():
    """Regression (fixed): samples and rounds are each allowed up to 100000, and the Rust search reserves samples * rounds
    candidates up front: 1e10 candidates is a 640 GB allocation, and the interpreter aborts ("memory allocation
    of 640000000000 bytes failed", SIGABRT). The budget should be refused with a ParameterError."""
    try:
        out = subprocess.run([sys.executable, "-c", ROBUST_BUDGET_CHILD], capture_output=True, text=True,
                             timeout=6)
    except subprocess.TimeoutExpired:
        pytest.fail("robust_lqsmc(samples=100000, rounds=100000) neither returned nor raised within 6 s")
    assert out.returncode == 0, f"child died with {out.returncode}: {out.stderr[:300]}"
    assert out.stdout.startswith("error"), out.stdout


@pytest.mark.parametrize("fn", [obdsmc.robust_lqsmc, obdsmc.robust_place_g], ids=lambda f: f.__name__)
def test_robust_bad_model_plant_H_phi_xd_delays(beam_model_and_H, fn):
    m, H = beam_model_and_H
    raises_naming(obdsmc.ParameterError, "plant", robust, fn, m, H, plant=np.eye(4))
    raises_naming(obdsmc.ShapeError, "H", robust, fn, m, H[:3])
    raises_naming(obdsmc.ParameterError, "phi", robust, fn, m, H, phi=0.0)
    raises_naming(obdsmc.ParameterError, "phi", robust, fn, m, H, phi=-1.0)
    raises_naming(obdsmc.ObdsmcError, "phi", robust, fn, m, H, phi=np.nan)
    raises_naming(obdsmc.ShapeError, "xd", robust, fn, m, H, xd=np.zeros((5, 3)))
    raises_naming(obdsmc.ShapeError, "xd", robust, fn, m, H, xd=np.zeros((1, 4)))
    for arg in ("observer_delay", "input_delay"):
        for bad in (-1, 1.5, True):
            raises_naming(obdsmc.ParameterError, arg, robust, fn, m, H, **{arg: bad})


@pytest.mark.parametrize("fn", [obdsmc.robust_lqsmc, obdsmc.robust_place_g], ids=lambda f: f.__name__)
def test_robust_model_not_a_model(beam_model_and_H, fn):
    """Regression (fixed): ``model.n`` is read (to build the bounds) before the type check, so a non-Model escapes as
    AttributeError instead of ParameterError naming ``model``."""
    _, H = beam_model_and_H
    raises_naming(obdsmc.ParameterError, "model", robust, fn, "not a model", H)


@pytest.mark.parametrize("arg", ["observer_delay", "input_delay"])
def test_robust_delay_beyond_the_loop_limit_names_the_delay(beam_model_and_H, arg):
    """Regression (fixed): every candidate's loop matrix fails on the 2000-sample limit, each failure is swallowed as rho = inf,
    and the search ends with NumericalError "no candidate design in the searched box could be computed" instead
    of a ParameterError naming the delay."""
    m, H = beam_model_and_H
    raises_naming(obdsmc.ParameterError, arg, robust, obdsmc.robust_lqsmc, m, H, samples=1, **{arg: 2001})


@pytest.mark.parametrize("attr, value, name", [("B", np.ones(3), "plant B"), ("C", np.ones(5), "plant C"),
                                                ("A", np.ones((4, 3)), "plant A")])
def test_robust_incompatible_plant_is_a_shape_error(beam_model_and_H, attr, value, name):
    """Regression (fixed): as the delays — a plant whose matrices do not fit together makes every candidate fail and is reported
    as NumericalError "no candidate design ..." instead of ShapeError naming the plant matrix."""
    m, H = beam_model_and_H
    raises_naming(obdsmc.ShapeError, name, robust, obdsmc.robust_lqsmc, m, H, plant=_broken_plant(m, attr, value))


@pytest.mark.parametrize("fn", ANALYSES + [obdsmc.delay_margin], ids=lambda f: f.__name__)
def test_plant_sampled_at_another_rate_is_refused_as_in_simulate(ctl, fn):
    """Regression (consistency): simulate refuses a plant whose sampling period differs from the design model's
    ("plant: its sampling period ... differs"); the analysis silently builds a loop of two discrete systems at
    different rates, which describes no sampled loop."""
    m = ctl.model
    other = obdsmc.Model(m.A, m.B, m.C, 2 * m.Ts)
    xd = np.zeros((3, m.n))
    raises_naming(obdsmc.ParameterError, "plant", obdsmc.simulate, ctl, xd, plant=other)
    raises_naming(obdsmc.ParameterError, "plant", fn, ctl, plant=other)
