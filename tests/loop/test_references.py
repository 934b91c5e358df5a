"""Desired states: ``xd_lqr``, ``xd_from_reference`` (any output reference, causal or preview), ``xd_lq`` and the
delay-augmented model, against NumPy / SciPy transcriptions written from the equations (a DARE from scipy, the
preview tracker as one stacked least-squares problem, the equilibrium from the null space of
``[[A - I, B], [C, 0]]``); the levels a plant cannot hold refused by name; and the loop's check that ``x_d`` is a
trajectory of the design model."""

import warnings

import numpy as np
import pytest
from scipy import linalg, signal

import obdsmc

from numerics import scaled_system, user_shapes


T = np.arange(501) * 0.02
SINE = np.sin(2 * np.pi * 0.5 * T)
MP = [(m, p) for m in (1, 2, 3) for p in (1, 2, 3)]
HELD = [(m, p) for m, p in MP if p <= m]
UNHELD = [(m, p) for m, p in MP if p > m]


def system(seed, m, p, n=None, *, radius=0.97, Ts=0.05):
    """A seeded random (n, m, p) model, controllable and observable, as obdsmc's 1-D / 2-D convention."""
    rng = np.random.default_rng(seed)
    n = n or max(m, p) + 2
    while True:
        A, B, C = scaled_system(rng, n, m, p, radius)
        ctrb = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(n)])
        obsv = np.vstack([C @ np.linalg.matrix_power(A, k) for k in range(n)])
        if np.linalg.matrix_rank(ctrb) == n and np.linalg.matrix_rank(obsv) == n:
            break
    return obdsmc.Model(A, *user_shapes(B, C), Ts), A, B, C


def lq_gain(A, B, C, rho, q=None):
    """``K = (I + B' P B)^-1 B' P A`` with scipy's DARE for ``Q = rho C'C + 1e-9 rho I (+ q)``, ``R = I``."""
    n, m = B.shape
    Q = rho * C.T @ C + 1e-9 * rho * np.eye(n) + (0 if q is None else q)
    P = linalg.solve_discrete_are(A, B, Q, np.eye(m))
    return np.linalg.solve(np.eye(m) + B.T @ P @ B, B.T @ P @ A)


def generator(A, B, C, K, r_rows):
    """``x(k+1) = (A - B K) x(k) + B N r(k)`` from zero, ``N`` the minimum-norm right inverse of the DC gain."""
    n = A.shape[0]
    Acl = A - B @ K
    N = np.linalg.pinv(C @ np.linalg.solve(np.eye(n) - Acl, B))
    x = np.zeros((len(r_rows), n))
    for k in range(len(r_rows) - 1):
        x[k + 1] = Acl @ x[k] + B @ (N @ r_rows[k])
    return x


def off_range(A, B, xd):
    """``max_k ||P (x(k+1) - A x(k))|| / ||x(k+1)||`` with ``P`` the projection on the complement of range(B),
    from scipy's orthonormal basis of the null space of ``B'``."""
    W = linalg.null_space(B.T)
    step = xd[1:] - xd[:-1] @ A.T
    if W.size == 0:
        return 0.0
    return float(np.max(np.linalg.norm(step @ W, axis=1)) / np.max(np.linalg.norm(xd, axis=1)))


def equilibrium(A, B, C, r):
    """An ``(x*, u*)`` with ``x* = A x* + B u*``, ``C x* = r`` by least squares, and the residual."""
    n, m = B.shape
    M = np.block([[A - np.eye(n), B], [C, np.zeros((C.shape[0], m))]])
    sol, *_ = np.linalg.lstsq(M, np.concatenate([np.zeros(n), r]), rcond=None)
    return sol[:n], sol[n:], float(np.linalg.norm(M @ sol - np.concatenate([np.zeros(n), r])))


def settling(y, r, Ts):
    """Time after which every output stays within 2 % of max|r| of its level."""
    out = np.flatnonzero(np.max(np.abs(y - r), axis=1) > 0.02 * np.max(np.abs(r)))
    return 0.0 if out.size == 0 else (out[-1] + 1) * Ts


def bracket_target(A, B, C, r, Ts, rows=801, q=None):
    """A settling time inside the bracket of the search: halfway between the NumPy generator's settling times at
    the weights 1e14 and 1e-8 (the ends of obdsmc's bisection), on a whole sample."""
    ends = [settling(generator(A, B, C, lq_gain(A, B, C, rho, q), np.tile(r, (rows, 1))) @ C.T, r, Ts)
            for rho in (1e14, 1e-8)]
    assert ends[0] < ends[1] - 2 * Ts, ends  # a settling time that the weight changes
    return Ts * round(0.5 * (ends[0] + ends[1]) / Ts)


def holdable_levels(A, B, C, rng):
    """Output levels of a random equilibrium: ``C (I - A)^-1 B u*``."""
    u = rng.standard_normal(B.shape[1])
    return C @ np.linalg.solve(np.eye(A.shape[0]) - A, B @ u)


def left_constraints(A, B, C):
    """The output parts of the left null space of ``[[A - I, B], [C, 0]]`` (scipy), as an orthonormal basis."""
    n, m = B.shape
    M = np.block([[A - np.eye(n), B], [C, np.zeros((C.shape[0], m))]])
    W = linalg.null_space(M.T)[n:]
    return linalg.orth(W) if W.size else W


def preview_lstsq(A, B, C, rho, R, x0):
    """The preview tracker as one least-squares problem over the inputs: minimise
    ``sum_k rho ||C x(k) - r(k)||^2 + sum_(k<N) ||u(k) - u*(k)||^2`` with ``x = Phi x0 + Gamma u`` stacked, ``u*(k)``
    the least-norm equilibrium input of the level ``r(k)`` (from SciPy's minimum-norm least squares)."""
    n, m = B.shape
    p = C.shape[0]
    N = len(R) - 1
    M = np.block([[A - np.eye(n), B], [C, np.zeros((p, m))]])
    ubar = np.array([linalg.lstsq(M, np.concatenate([np.zeros(n), R[k]]))[0][n:] for k in range(N)])
    Phi = np.vstack([np.linalg.matrix_power(A, k) for k in range(N + 1)])
    Gam = np.zeros(((N + 1) * n, N * m))
    for k in range(1, N + 1):
        for j in range(k):
            Gam[k * n:(k + 1) * n, j * m:(j + 1) * m] = np.linalg.matrix_power(A, k - 1 - j) @ B
    Cb = np.kron(np.eye(N + 1), C)
    lhs = np.vstack([np.sqrt(rho) * Cb @ Gam, np.eye(N * m)])
    rhs = np.concatenate([np.sqrt(rho) * (R.reshape(-1) - Cb @ Phi @ x0), ubar.reshape(-1)])
    u = np.linalg.lstsq(lhs, rhs, rcond=None)[0]
    return (Phi @ x0 + Gam @ u).reshape(N + 1, n)


# --- any output reference on the beam -------------------------------------------------------------------------------

def test_causal_generator_of_a_step_is_xd_lqr(beam_model):
    for steps in (50, 250, 500):
        assert np.array_equal(obdsmc.xd_from_reference(beam_model, np.ones(steps + 1), method="causal"),
                              obdsmc.xd_lqr(beam_model, steps))
    assert np.array_equal(obdsmc.xd_from_reference(beam_model, 2.5 * np.ones(101), method="causal", rho=40.0),
                          obdsmc.xd_lqr(beam_model, 100, rho=40.0, r=2.5))


@pytest.mark.parametrize("method", ["preview", "causal"])
@pytest.mark.parametrize("r", [SINE, T, np.ones(501), np.random.default_rng(0).standard_normal(501).cumsum() * 0.01],
                         ids=["sine", "ramp", "step", "recorded"])
def test_generated_trajectories_are_trajectories_of_the_model(beam_model, method, r):
    xd = obdsmc.xd_from_reference(beam_model, r, method=method)
    assert xd.shape == (501, 4) and np.array_equal(xd[0], np.zeros(4))
    assert obdsmc.reference_residual(beam_model, xd).max() < 1e-14


@pytest.mark.parametrize("model, rho_factor, bounds", [
    # The errors the docstring states (max |C x_d - r| away from the first and last second).
    ("beam", 1, {"sine": 0.08, "ramp": 0.004}),
    ("beam", 100, {"sine": 0.005, "ramp": 0.0015}),
    ("reduced", 100, {"sine": 0.001, "ramp": 6e-5}),
])
def test_preview_tracking_error(model, rho_factor, bounds):
    m = obdsmc.models.flexible_beam() if model == "beam" else obdsmc.models.reduced_beam()
    rho = rho_factor * obdsmc.settling_weight(m, 1.0, 500)
    for name, r in (("sine", SINE), ("ramp", T)):
        e = obdsmc.xd_from_reference(m, r, rho=rho) @ m.C - r
        assert np.max(np.abs(e[50:-50])) < bounds[name], name


def test_causal_lags_more_than_preview(beam_model):
    for r in (SINE, T):
        ep = obdsmc.xd_from_reference(beam_model, r) @ beam_model.C - r
        ec = obdsmc.xd_from_reference(beam_model, r, method="causal") @ beam_model.C - r
        assert np.max(np.abs(ec[50:-50])) > 5 * np.max(np.abs(ep[50:-50]))


def test_a_generated_sinusoid_is_tracked_by_the_loop(beam_model, beam_lq_diag):
    xd = obdsmc.xd_from_reference(beam_model, SINE)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tr = obdsmc.simulate(beam_lq_diag, xd)
    assert not tr.diverged and np.max(np.abs(tr.y - tr.y_desired)) < 1e-9


def test_an_inconsistent_reference_warns_in_simulate_and_sweep(beam_model, beam_lq_diag):
    xd = np.outer(SINE, [1.0, 0, 0, 0])  # the position alone: not a trajectory of the beam
    with pytest.warns(obdsmc.ReferenceWarning, match=r"^xd: is not a trajectory of the design model: x_d\(1\) - A "
                                                      r"x_d\(0\) leaves the range of B by 1 of its scale \(tolerance 1e-09") as rec:
        obdsmc.simulate(beam_lq_diag, xd)
    assert rec[0].filename == __file__  # points at the caller
    assert issubclass(obdsmc.ReferenceWarning, obdsmc.ObdsmcWarning) and issubclass(obdsmc.ObdsmcWarning, UserWarning)
    with pytest.warns(obdsmc.ReferenceWarning) as rec:
        obdsmc.sweep(beam_lq_diag, xd, grid={"K": [0.2, 0.3]}, metrics=["ise"])
    assert rec[0].filename == __file__
    with pytest.warns(obdsmc.ReferenceWarning):  # a repeated call warns again
        obdsmc.simulate(beam_lq_diag, xd)


def test_the_tolerance_is_beyond_round_off_and_below_a_printout(beam_model, beam_lq_diag):
    xd = obdsmc.xd_lqr(beam_model, 250)
    assert obdsmc.reference_residual(beam_model, xd).max() < 1e-15
    printed = np.array([[float(f"{x:.12g}") for x in row] for row in xd])  # a CSV of 12 digits
    assert obdsmc.reference_residual(beam_model, printed).max() < obdsmc.REFERENCE_TOL
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        obdsmc.simulate(beam_lq_diag, printed)
        obdsmc.simulate(beam_lq_diag, np.zeros((20, 4)))  # regulation
    off = xd.copy()
    off[100, 2] += 1e-6
    assert obdsmc.reference_residual(beam_model, off)[[99, 100]].min() > obdsmc.REFERENCE_TOL
    with pytest.warns(obdsmc.ReferenceWarning, match=r"x_d\(100\) - A x_d\(99\).*2 of 250 steps"):
        obdsmc.simulate(beam_lq_diag, off)


def test_a_reference_of_another_model_warns(beam_model):
    printed = obdsmc.models.flexible_beam(printed=True)
    assert obdsmc.reference_residual(printed, obdsmc.xd_lqr(beam_model, 100)).max() > 1e-6


def test_bad_arguments(beam_model):
    with pytest.raises(obdsmc.ShapeError, match=r"^r: must be a 1-D reference"):
        obdsmc.xd_from_reference(beam_model, np.ones((3, 2)))
    with pytest.raises(obdsmc.ShapeError, match=r"^r: must be a 1-D reference"):
        obdsmc.xd_from_reference(beam_model, [1.0])
    with pytest.raises(obdsmc.NonFiniteError, match=r"^r: entry 2 is nan"):
        obdsmc.xd_from_reference(beam_model, [0, 1, np.nan])
    with pytest.raises(obdsmc.ParameterError, match=r"^method: must be 'preview' or 'causal'"):
        obdsmc.xd_from_reference(beam_model, SINE, method="inverse")
    with pytest.raises(obdsmc.ParameterError, match=r"^rho: must be positive"):
        obdsmc.xd_from_reference(beam_model, SINE, rho=0)
    with pytest.raises(obdsmc.ParameterError, match=r"^settling_time: must be positive"):
        obdsmc.xd_from_reference(beam_model, SINE, settling_time=-1)
    with pytest.raises(obdsmc.ShapeError, match=r"^x0: must be a vector of length 4"):
        obdsmc.xd_from_reference(beam_model, SINE, x0=[1.0])
    with pytest.raises(obdsmc.ShapeError, match=r"^xd: must have shape \(N \+ 1, 4\)"):
        obdsmc.reference_residual(beam_model, np.ones((1, 4)))
    x = obdsmc.xd_from_reference(beam_model, SINE, x0=[0.1, 0, 0, 0])
    assert np.array_equal(x[0], [0.1, 0, 0, 0]) and obdsmc.reference_residual(beam_model, x).max() < 1e-14


# --- several inputs and outputs -------------------------------------------------------------------------------------

@pytest.mark.parametrize("m,p", HELD)
@pytest.mark.parametrize("seed", [0, 1])
def test_xd_lqr_is_the_lq_generator_to_the_equilibrium(m, p, seed):
    mdl, A, B, C = system(seed, m, p)
    rng = np.random.default_rng(100 + seed)
    r = rng.uniform(-2, 2, p)
    N, rho = 600, 5.0
    xd = obdsmc.xd_lqr(mdl, N, r=r, rho=rho)
    assert xd.shape == (N + 1, mdl.n)
    ref = generator(A, B, C, lq_gain(A, B, C, rho), np.tile(r, (N + 1, 1)))
    np.testing.assert_allclose(xd, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    assert off_range(A, B, xd) < 1e-9
    assert obdsmc.reference_residual(mdl, xd).max() < 1e-12
    xs, us, res = equilibrium(A, B, C, r)
    assert res < 1e-9 * np.linalg.norm(r)
    np.testing.assert_allclose(xd[-1] @ C.T, r, atol=1e-7 * np.abs(r).max())
    # The final state is an equilibrium: the step B u_d that holds it has no component outside range(B).
    u_end = np.linalg.lstsq(B, xd[-1] - A @ xd[-1], rcond=None)[0]
    np.testing.assert_allclose(A @ xd[-1] + B @ u_end, xd[-1], atol=1e-7 * np.abs(xd).max())
    if m == p:  # a unique equilibrium
        np.testing.assert_allclose(xd[-1], xs, atol=1e-7 * np.abs(xs).max())


@pytest.mark.parametrize("m,p", HELD)
def test_xd_lqr_settling_time_search_holds_every_output_in_the_band(m, p):
    mdl, A, B, C = system(7, m, p)
    r = np.zeros(p)
    r[0] = 1.0  # a step in one output, the others held
    target = bracket_target(A, B, C, r, mdl.Ts)
    xd = obdsmc.xd_lqr(mdl, 800, target, r=r)
    got = settling(xd @ C.T, r, mdl.Ts)
    assert got <= target + 1e-12
    assert off_range(A, B, xd) < 1e-9
    # The weight the search found gives the generator above exactly.
    rho = obdsmc.settling_weight(mdl, target, 800, r=r)
    np.testing.assert_allclose(xd, generator(A, B, C, lq_gain(A, B, C, rho), np.tile(r, (801, 1))),
                               rtol=0, atol=1e-8 * np.abs(xd).max())


def test_xd_lqr_default_is_ones_and_a_number_is_the_one_output_step():
    mdl, A, B, C = system(3, 2, 2)
    np.testing.assert_array_equal(obdsmc.xd_lqr(mdl, 50, rho=2.0), obdsmc.xd_lqr(mdl, 50, rho=2.0, r=[1.0, 1.0]))
    np.testing.assert_array_equal(obdsmc.xd_lqr(mdl, 50, rho=2.0, r=[1.0, 0.0]),
                                  obdsmc.xd_lqr(mdl, 50, rho=2.0, r=np.array([1.0, 0.0])))
    beam = obdsmc.models.flexible_beam()
    one = obdsmc.xd_lqr(beam, 100, r=-2.5, rho=7.0)
    assert np.array_equal(one, obdsmc.xd_lqr(beam, 100, r=[-2.5], rho=7.0))
    assert np.array_equal(one, obdsmc.xd_lqr(beam, 100, r=np.float64(-2.5), rho=7.0))
    assert np.array_equal(obdsmc.xd_lqr(beam, 100), obdsmc.xd_lqr(beam, 100, 1.0, r=1.0))


def test_xd_lqr_shapes_are_refused_and_the_levels_have_one_name():
    mdl, *_ = system(3, 2, 2)
    with pytest.raises(obdsmc.ShapeError, match=r"^r: must be the 2 output levels of the step, shape \(2,\)"):
        obdsmc.xd_lqr(mdl, 10, rho=1.0, r=1.0)
    with pytest.raises(obdsmc.ShapeError, match=r"^r: .*shape \(2,\), got shape \(3,\)"):
        obdsmc.xd_lqr(mdl, 10, rho=1.0, r=[1.0, 0.0, 0.0])
    with pytest.raises(obdsmc.NonFiniteError, match=r"^r: entry 1 is nan"):
        obdsmc.xd_lqr(mdl, 10, rho=1.0, r=[1.0, np.nan])
    with pytest.raises(TypeError, match="reference"):
        obdsmc.xd_lqr(mdl, 10, reference=[1.0, 0.0])


@pytest.mark.parametrize("m,p", UNHELD)
def test_more_outputs_than_inputs_hold_only_the_equilibrium_levels(m, p):
    mdl, A, B, C = system(11, m, p)
    basis = left_constraints(A, B, C)
    assert basis.shape == (p, p - m)
    rng = np.random.default_rng(4)
    with pytest.raises(obdsmc.ParameterError, match=rf"^r: the plant cannot hold outputs? .*every equilibrium "
                       rf"x\* = A x\* \+ B u\* has .*p = {p} outputs but only m = {m} inputs?.*defaults to ones"):
        obdsmc.xd_lqr(mdl, 50, rho=1.0)
    bad = rng.standard_normal(p)
    assert np.linalg.norm(bad @ basis) > 1e-3
    with pytest.raises(obdsmc.ParameterError, match=r"^r: the plant cannot hold"):
        obdsmc.xd_lqr(mdl, 50, rho=1.0, r=bad)
    with pytest.raises(obdsmc.ParameterError, match=r"^r: the plant cannot hold .* at sample 3 \(1 of 6 samples\)"):
        rows = np.zeros((6, p))
        rows[3] = bad
        obdsmc.xd_from_reference(mdl, rows, rho=1.0)
    # Levels an equilibrium holds are accepted, and reached.
    r = holdable_levels(A, B, C, rng)
    assert np.linalg.norm(r @ basis) < 1e-9 * np.linalg.norm(r)
    xd = obdsmc.xd_lqr(mdl, 600, r=r, rho=5.0)
    np.testing.assert_allclose(xd[-1] @ C.T, r, atol=1e-7 * np.abs(r).max())
    ref = generator(A, B, C, lq_gain(A, B, C, 5.0), np.tile(r, (601, 1)))
    np.testing.assert_allclose(xd, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    sine = np.outer(np.sin(np.arange(200) * 0.05), r)
    x = obdsmc.xd_from_reference(mdl, sine, rho=100.0)
    assert obdsmc.reference_residual(mdl, x).max() < 1e-12


def test_a_zero_at_one_refuses_the_levels_it_ties_together():
    """Two inputs, two outputs, the second output the first again: every equilibrium has y0 = y1."""
    _, A, B, C = system(5, 2, 2)
    C = np.vstack([C[0], C[0]])
    mdl = obdsmc.Model(A, B, C, 0.05)
    with pytest.raises(obdsmc.ParameterError, match=r"^r: the plant cannot hold outputs 0, 1 .*has (y0 - y1|-y0 \+ y1) "
                       r"= 0.*rank 5 < n \+ p = 6"):
        obdsmc.xd_lqr(mdl, 20, rho=1.0, r=[1.0, 0.0])
    xd = obdsmc.xd_lqr(mdl, 600, rho=5.0, r=[0.7, 0.7])
    np.testing.assert_allclose(xd[-1] @ C.T, [0.7, 0.7], atol=1e-7)


def test_a_plant_with_zero_dc_gain_cannot_hold_a_level():
    """y = x1 - x1 delayed: a zero at z = 1, so no constant output but zero."""
    A = np.array([[0.5, 0.0], [1.0, 0.0]])
    mdl = obdsmc.Model(A, [1.0, 0.0], [1.0, -1.0], 0.1)
    with pytest.raises(obdsmc.ParameterError, match=r"^r: the plant cannot hold output 0 .*transmission zero"):
        obdsmc.xd_lqr(mdl, 20, rho=1.0)
    with pytest.raises(obdsmc.ParameterError, match=r"^r: the plant cannot hold output 0 .*at sample 1 \(2 of 3 samples\)"):
        obdsmc.xd_from_reference(mdl, [0.0, 1.0, 1.0], rho=1.0)


@pytest.mark.parametrize("m,p", HELD)
def test_preview_tracker_is_the_stacked_least_squares_optimum(m, p):
    mdl, A, B, C = system(21, m, p, radius=0.9)
    rng = np.random.default_rng(8)
    R = np.cumsum(rng.standard_normal((41, p)), axis=0) * 0.3
    x0 = rng.standard_normal(mdl.n) * 0.1
    rho = 30.0
    xd = obdsmc.xd_from_reference(mdl, R if p > 1 else R[:, 0], rho=rho, x0=x0)
    ref = preview_lstsq(A, B, C, rho, R, x0)
    np.testing.assert_allclose(xd, ref, rtol=0, atol=1e-8 * np.abs(ref).max())
    assert off_range(A, B, xd) < 1e-9


@pytest.mark.parametrize("m,p", HELD)
def test_causal_generator_is_the_lq_loop_fed_with_r(m, p):
    mdl, A, B, C = system(31, m, p)
    t = np.arange(301) * mdl.Ts
    R = np.column_stack([np.sin((1 + j) * t) for j in range(p)])
    xd = obdsmc.xd_from_reference(mdl, R, rho=20.0, method="causal")
    ref = generator(A, B, C, lq_gain(A, B, C, 20.0), R)
    np.testing.assert_allclose(xd, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    # A step through the causal generator is xd_lqr exactly, for every m and p.
    r = np.linspace(1.0, -0.5, p)
    step = obdsmc.xd_from_reference(mdl, np.tile(r, (101, 1)), rho=20.0, method="causal")
    assert np.array_equal(step, obdsmc.xd_lqr(mdl, 100, r=r, rho=20.0))


@pytest.mark.parametrize("m,p", HELD)
def test_default_weight_is_xd_lqrs_for_the_unit_steps(m, p):
    mdl, A, B, C = system(7, m, p)
    target = bracket_target(A, B, C, np.ones(p), mdl.Ts)
    R = np.ones((801, p))
    assert np.array_equal(obdsmc.xd_from_reference(mdl, R, settling_time=target, method="causal"),
                          obdsmc.xd_lqr(mdl, 800, target))


def test_one_output_as_a_column_is_the_1d_reference_bit_for_bit():
    beam = obdsmc.models.flexible_beam()
    r = np.sin(np.arange(301) * 0.05)
    for method in ("preview", "causal"):
        a = obdsmc.xd_from_reference(beam, r, rho=50.0, method=method)
        assert np.array_equal(a, obdsmc.xd_from_reference(beam, r[:, None], rho=50.0, method=method))


def test_reference_shapes_are_named_for_p_outputs():
    mdl, *_ = system(3, 2, 2)
    with pytest.raises(obdsmc.ShapeError, match=r"^r: must be the reference of the model's 2 outputs, shape "
                       r"\(N \+ 1, 2\) .*got shape \(10,\)"):
        obdsmc.xd_from_reference(mdl, np.ones(10), rho=1.0)
    with pytest.raises(obdsmc.ShapeError, match=r"^r: .*got shape \(10, 3\)"):
        obdsmc.xd_from_reference(mdl, np.ones((10, 3)), rho=1.0)
    with pytest.raises(obdsmc.ShapeError, match=r"^r: .*got shape \(1, 2\)"):
        obdsmc.xd_from_reference(mdl, np.ones((1, 2)), rho=1.0)
    with pytest.raises(obdsmc.NonFiniteError, match=r"^r: entry \(4, 1\) is inf"):
        R = np.ones((10, 2))
        R[4, 1] = np.inf
        obdsmc.xd_from_reference(mdl, R, rho=1.0)


def test_the_reference_warning_points_at_builders_for_p_outputs():
    mdl, A, B, C = system(3, 2, 2)
    G = B.T.copy()
    H = signal.place_poles(A.T, C.T, [0.1, 0.2, 0.3, 0.4]).gain_matrix.T
    ctl = obdsmc.Controller(mdl, G, H, 0.2, 1.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        obdsmc.simulate(ctl, np.ones((20, 4)))
    msg = str(caught[0].message)
    assert caught[0].category is obdsmc.ReferenceWarning
    assert "xd_from_reference(model, r) for an output reference r of shape (N + 1, 2)" in msg
    assert "xd_lqr(model, N, r=levels) for a step to output levels of shape (2,)" in msg
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        obdsmc.simulate(ctl, obdsmc.xd_lqr(mdl, 100, rho=1.0, r=[1.0, 0.0]))


@pytest.mark.parametrize("m,p", HELD)
def test_xd_lq_is_the_generator_with_the_added_weight(m, p):
    mdl, A, B, C = system(7, m, p)
    r = np.linspace(1.0, 0.5, p)
    target = bracket_target(A, B, C, r, mdl.Ts)
    np.testing.assert_allclose(obdsmc.xd_lq(mdl, 800, np.zeros((mdl.n, mdl.n)), settling_time=target, r=r),
                               obdsmc.xd_lqr(mdl, 800, target, r=r), rtol=0, atol=1e-12)
    q = np.diag(np.linspace(0.0, 0.05, mdl.n))
    target = bracket_target(A, B, C, r, mdl.Ts, q=q)
    xd = obdsmc.xd_lq(mdl, 800, q, settling_time=target, r=r)
    assert settling(xd @ C.T, r, mdl.Ts) <= target + 1e-12
    assert off_range(A, B, xd) < 1e-9
    np.testing.assert_allclose(xd[-1] @ C.T, r, atol=1e-6)


def test_xd_lq_names_a_weight_that_is_not_positive_semidefinite():
    beam = obdsmc.models.flexible_beam()
    with pytest.raises(obdsmc.WeightError, match=r"^Q: must be positive semidefinite .*smallest eigenvalue is -1 "):
        obdsmc.xd_lq(beam, 10, -np.eye(4))
    with pytest.raises(obdsmc.WeightError, match=r"^Q: must be symmetric .*Q\[0, 1\] = 1 and Q\[1, 0\] = 0"):
        obdsmc.xd_lq(beam, 10, np.triu(np.ones((4, 4))))
    with pytest.raises(obdsmc.NonFiniteError, match=r"^Q: entry \(2, 2\) is nan"):
        obdsmc.xd_lq(beam, 10, np.diag([0.0, 0, np.nan, 0]))
    mdl, *_ = system(3, 2, 3)
    with pytest.raises(obdsmc.ParameterError, match=r"^r: the plant cannot hold"):
        obdsmc.xd_lq(mdl, 10, np.eye(mdl.n))


@pytest.mark.parametrize("m,p", MP)
@pytest.mark.parametrize("dl", [1, 3])
def test_the_augmented_model_is_the_delayed_plant(m, p, dl):
    mdl, A, B, C = system(41, m, p)
    ma = obdsmc.with_input_delay(mdl, dl)
    n = mdl.n
    assert (ma.n, ma.m, ma.p) == (n + m * dl, m, p)
    assert ma.B.ndim == (1 if m == 1 else 2) and ma.C.ndim == (1 if p == 1 else 2)
    rng = np.random.default_rng(1)
    U = rng.standard_normal((40, m))
    x = np.zeros(n)
    xa = np.zeros(ma.n)
    for k in range(40):
        y, ya = C @ x, ma.C2 @ xa
        np.testing.assert_allclose(ya, y, atol=1e-12)
        x = A @ x + (B @ U[k - dl] if k >= dl else 0)
        xa = ma.A @ xa + ma.B2 @ U[k]


@pytest.mark.parametrize("m,p", HELD)
@pytest.mark.parametrize("dl", [1, 4])
def test_delayed_xd_is_a_trajectory_with_the_inputs_in_the_line(m, p, dl):
    mdl, A, B, C = system(43, m, p)
    xd = obdsmc.xd_lqr(mdl, 80, r=np.ones(p), rho=3.0)
    xa = obdsmc.delayed_xd(mdl, xd, dl)
    n = mdl.n
    assert xa.shape == (81, n + m * dl)
    np.testing.assert_array_equal(xa[dl:, :n], xd[:-dl])
    ud = (np.linalg.pinv(B) @ (xd[1:] - xd[:-1] @ A.T).T).T  # (80, m)
    for i in range(dl):
        np.testing.assert_allclose(xa[dl - i:, n + i * m:n + (i + 1) * m], ud[:81 - dl + i], atol=1e-10)
    ma = obdsmc.with_input_delay(mdl, dl)
    assert obdsmc.reference_residual(ma, xa).max() < 1e-12
    np.testing.assert_allclose(xa @ ma.C2.T, np.vstack([np.zeros((dl, p)), xd[:-dl] @ C.T]), atol=1e-12)


@pytest.mark.parametrize("m,p", [(1, 2), (2, 2), (2, 3)])
def test_input_delay_design_places_the_surface_and_observer_on_the_augmented_model(m, p):
    mdl, A, B, C = system(47, m, p, n=m + 3)
    dl = 2
    obs = np.linspace(0.3, 0.6, mdl.n)
    poles = np.linspace(0.5, 0.7, mdl.n - m)
    line = np.linspace(0.0, 0.2, m * dl)  # distinct: a robust placement repeats an eigenvalue at most m times
    if m > 1:
        with pytest.raises(obdsmc.ParameterError, match=rf"^delay_poles: one number for the m d = {m * dl} "
                           rf"delay-line eigenvalues repeats it {m * dl} times, but with {m} inputs place_g"):
            obdsmc.input_delay_design(mdl, dl, poles=poles, observer_poles=obs, K=0.25)
    if m * dl > p:
        with pytest.raises(obdsmc.ParameterError, match=rf"^delay_poles: .* but with {p} outputs observer_gain"):
            obdsmc.input_delay_design(mdl, dl, Q=np.ones(mdl.n), observer_poles=obs, K=0.25)
    with pytest.raises(obdsmc.PoleError, match=rf"^delay_poles: must be one number or the m d = {m * dl}"):
        obdsmc.input_delay_design(mdl, dl, poles=poles, observer_poles=obs, K=0.25, delay_poles=line[:-1])
    ctl = obdsmc.input_delay_design(mdl, dl, poles=poles, observer_poles=obs, K=0.25, phi=[1.0] * m,
                                    delay_poles=line)
    ma = ctl.model
    assert ma.n == mdl.n + m * dl and ctl.G.reshape(m, -1).shape == (m, ma.n) and ctl.H.reshape(ma.n, -1).shape == (ma.n, p)
    eig_obs = np.sort_complex(np.linalg.eigvals(ma.A - ctl.H.reshape(ma.n, -1) @ ma.C2))
    np.testing.assert_allclose(eig_obs, np.sort_complex(np.concatenate([obs, line])), atol=1e-5)
    eig_eq = np.sort_complex(np.linalg.eigvals(ctl.equivalent_matrix()))
    want = np.sort_complex(np.concatenate([poles, line, np.full(m, 0.75)]))
    np.testing.assert_allclose(eig_eq, want, atol=1e-5)
    lq = obdsmc.input_delay_design(mdl, dl, Q=np.ones(mdl.n), observer_poles=obs, K=[0.2, 0.3, 0.1][:m],
                                   delay_poles=line)
    assert lq.G.reshape(m, -1).shape == (m, ma.n) and np.allclose(lq.gamma, 1 - np.array([0.2, 0.3, 0.1][:m]))
    with pytest.raises(obdsmc.PoleError, match=rf"^poles: must be the model's n - {m} = {mdl.n - m} eigenvalues .*"
                       rf"the (m )?d = {m * dl} delay-line ones"):
        obdsmc.input_delay_design(mdl, dl, poles=poles[:-1], observer_poles=obs, K=0.25)
    # The compensated loop against the true plant behind the delay.
    r = holdable_levels(A, B, C, np.random.default_rng(3))
    xd = obdsmc.delayed_xd(mdl, obdsmc.xd_lqr(mdl, 200, r=r, rho=2.0), dl)
    tr = obdsmc.simulate(ctl, xd, plant=mdl, input_delay=dl)
    assert not tr.diverged and np.max(np.abs(tr.y - tr.y_desired)) < 1e-9


@pytest.mark.parametrize("m,p", [(2, 1), (3, 2), (3, 1)])
def test_input_delay_design_refuses_more_inputs_than_outputs(m, p):
    """The augmented model then has an unobservable eigenvalue 0 (an input no output shows), found by scipy."""
    mdl, A, B, C = system(47, m, p)
    ma = obdsmc.with_input_delay(mdl, 1)
    M = np.block([[A, B], [C, np.zeros((p, m))]])
    assert linalg.null_space(M).shape[1] >= m - p
    obsv = np.vstack([ma.C2 @ np.linalg.matrix_power(ma.A, k) for k in range(ma.n)])
    assert np.linalg.matrix_rank(obsv) < ma.n
    with pytest.raises(obdsmc.ParameterError, match=rf"^model: with m = {m} inputs and p = {p} outputs? the delay "
                       r"line of the augmented model is not observable"):
        obdsmc.input_delay_design(mdl, 1, Q=np.ones(mdl.n), observer_poles=np.linspace(0.2, 0.5, mdl.n), K=0.25)


def test_observer_sweep_names_options_it_does_not_take():
    beam = obdsmc.models.flexible_beam()
    thesis = [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j]
    ctl = obdsmc.Controller(beam, obdsmc.lqsmc(beam.A, beam.B, np.eye(4)), obdsmc.observer_gain(beam.A, beam.C, thesis),
                            0.25, 1.0)
    xd = obdsmc.xd_lqr(beam, 20)
    with pytest.raises(obdsmc.ParameterError, match=r"^options: 'grid' cannot be given here \(the grid is "
                       r"observer_sweep's own grid= argument"):
        obdsmc.observer_sweep(ctl, xd, [thesis], grid={"K": [0.1]}, options={"grid": {"K": [0.2]}})
    with pytest.raises(obdsmc.ParameterError, match=r"^options: 'xd' cannot be given here"):
        obdsmc.observer_sweep(ctl, xd, [thesis], grid={"K": [0.1]}, options={"xd": xd})
    with pytest.raises(obdsmc.ParameterError, match=r"^options: 'observer_dealy' is not a keyword of obdsmc.sweep "
                       r"\(its keywords: .*observer_delay"):
        obdsmc.observer_sweep(ctl, xd, [thesis], grid={"K": [0.1]}, options={"observer_dealy": 1})


def test_observer_sweep_with_two_inputs_and_outputs():
    mdl, A, B, C = system(3, 2, 2)
    H = signal.place_poles(A.T, C.T, [0.1, 0.2, 0.3, 0.4]).gain_matrix.T
    ctl = obdsmc.Controller(mdl, B.T.copy(), H, 0.2, 1.0)
    xd = obdsmc.xd_lqr(mdl, 60, rho=1.0, r=[1.0, 0.0])
    res = obdsmc.observer_sweep(ctl, xd, [[0.1, 0.2, 0.3, 0.4], [0.5, 0.5, 0.6, 0.6]], grid={"K": [0.1, 0.2]},
                                options={"x0": [0.1, 0, 0, 0], "metrics": ["ise"]})
    assert res.gains.shape == (2, 4, 2) and res.metrics["ise"].shape == (2, 2)
    for h, poles in zip(res.gains, res.observer_poles):
        np.testing.assert_allclose(np.sort(np.linalg.eigvals(A - h @ C).real), np.sort(poles.real), atol=1e-8)


def test_the_quadruple_tank_step_is_xd_lqr_with_the_output_weight_alone():
    """reproduce_mimo's step (Q = C'C, R = I) and xd_lqr at rho = 1 (Q = C'C + 1e-9 I) differ by the 1e-9 weight."""
    from obdsmc.reproduce import mimo as rm
    m, _ = rm.quadruple_tank_designs()
    for j in range(2):
        r = np.zeros(2)
        r[j] = rm.STEP
        a, b = rm.step_xd(m, j), obdsmc.xd_lqr(m, rm.STEPS, r=r, rho=1.0)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-8 * np.abs(a).max())


@pytest.mark.parametrize("rho", [0.16, 1.0, 100.0])
def test_preview_reaches_a_held_level_whatever_the_weight(rho):
    """Regression (fixed): the preview tracker penalised the input itself, so on a plant that needs an input to
    hold its output (DC gain 0.34 here) a small weight such as settling_weight's left the output at 2 % of a held
    unit level; it penalises the departure from the holding input now."""
    rng = np.random.default_rng(1011)
    A = rng.standard_normal((5, 5))
    A *= 1.02 / max(abs(np.linalg.eigvals(A)))
    B, C = rng.standard_normal(5), rng.standard_normal(5)
    mdl = obdsmc.Model(A, B, C, 0.05)
    r = np.minimum(np.arange(401) / 50.0, 1.0)
    y = obdsmc.xd_from_reference(mdl, r, rho=rho) @ C
    assert abs(y[300] - 1.0) < 1e-3 and abs(y[200] - 1.0) < 1e-3
