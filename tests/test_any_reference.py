"""Any output reference: xd_from_reference, and the loop's check that x_d is a trajectory of the design model."""

import warnings

import numpy as np
import pytest

import obdsmc
from thesis_designs import BEAM_OBSERVER_POLES


T = np.arange(501) * 0.02
SINE = np.sin(2 * np.pi * 0.5 * T)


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
