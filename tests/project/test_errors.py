"""Every bad input gets an obdsmc exception (a ValueError) whose message names the argument and the defect.

The adversarial sections hold every promise under attack, for the classes of failure outside the design
numerics: masked arrays refused naming the argument (or taken when nothing is masked), never read as data; one
domain check of ``K`` and ``phi`` for every entry point, in the core's words; arrays of the wrong shape refused
naming the argument and the shapes, never reinterpreted; every keyword named in its error. (The command line's
are in ``io/test_cli.py``, the bounds on work and memory in ``loop/test_limits.py``.)
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.linalg

import obdsmc
from obdsmc import _core, _scenario, _validate as v, models

import mp_reference as R


THESIS_A = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]])
THESIS_B = np.array([1.0, 2, 3])
C3 = np.array([1.0, 0, 0])
G3 = obdsmc.place_g(THESIS_A, THESIS_B, [0.1, 0.8])


def raises_naming(exc, name, fn, *a, **kw):
    with pytest.raises(exc) as info:
        fn(*a, **kw)
    assert isinstance(info.value, obdsmc.ObdsmcError), repr(info.value)
    assert name in str(info.value), str(info.value)
    return str(info.value)


def design_calls():
    """``(label, function, keyword arguments)`` of every public design function that takes arrays."""
    P = obdsmc.dare(THESIS_A / 10, THESIS_B.reshape(3, 1), np.eye(3), 1.0)
    assert P.shape == (3, 3)
    return [
        ("ctrb", obdsmc.ctrb, dict(A=THESIS_A, B=THESIS_B)),
        ("canonical_form", obdsmc.canonical_form, dict(A=THESIS_A, B=THESIS_B)),
        ("acker", obdsmc.acker, dict(A=THESIS_A, B=THESIS_B, poles=[0.1, 0.2, 0.3])),
        ("dare", obdsmc.dare, dict(A=THESIS_A / 10, B=THESIS_B.reshape(3, 1), Q=np.eye(3), R=np.array([[1.0]]))),
        ("dlqr", obdsmc.dlqr, dict(A=THESIS_A / 10, B=THESIS_B.reshape(3, 1), Q=np.eye(3), R=np.array([[1.0]]))),
        ("place_g", obdsmc.place_g, dict(A=THESIS_A, B=THESIS_B, poles=[0.1, 0.8])),
        ("lqsmc", obdsmc.lqsmc, dict(A=THESIS_A, B=THESIS_B, Q=np.diag([1.0, 10, 100]))),
        ("sliding_matrix", obdsmc.sliding_matrix, dict(A=THESIS_A, B=THESIS_B, G=G3)),
        ("equivalent_matrix", obdsmc.equivalent_matrix, dict(A=THESIS_A, B=THESIS_B, G=G3, gamma=0.5)),
        ("design_report", obdsmc.design_report, dict(A=THESIS_A, B=THESIS_B, G=G3, gamma=0.5)),
        ("observer_gain", obdsmc.observer_gain, dict(A=THESIS_A, C=C3, poles=[0.1, 0.2, 0.3])),
        ("kalman_gain", obdsmc.kalman_gain, dict(A=THESIS_A / 20, C=C3, Qn=np.eye(3), Rn=np.array([[1.0]]))),
        ("c2d", obdsmc.c2d, dict(Ac=-np.eye(3), Bc=THESIS_B, Ts=0.1)),
        ("lqsmc_batch", obdsmc.lqsmc_batch,
         dict(A=THESIS_A, B=THESIS_B, Qs=np.array([np.diag([1.0, 10, 100]), np.eye(3)]))),
        ("place_g_batch", obdsmc.place_g_batch, dict(A=THESIS_A, B=THESIS_B, poles=np.array([[0.1, 0.8], [0.2, 0.3]]))),
    ]


def masked_first(x, keep=False):
    arr = np.asarray(x)
    mask = np.zeros(arr.shape, dtype=bool)
    if not keep:
        mask.flat[0] = True
    return np.ma.array(arr, mask=mask)


DESIGN_CASES = [pytest.param(label, fn, kw, arg, id=f"{label}-{arg}") for label, fn, kw in design_calls()
                for arg in kw if not np.isscalar(kw[arg]) or arg in ("gamma", "Ts")]
REFUSE_CASES = DESIGN_CASES


def loop_calls(m, H, ctl, xd):
    mk = masked_first
    return [
        ("Model A", lambda: obdsmc.Model(mk(m.A), m.B, m.C, m.Ts), "A"),
        ("Model B", lambda: obdsmc.Model(m.A, mk(m.B), m.C, m.Ts), "B"),
        ("Model C", lambda: obdsmc.Model(m.A, m.B, mk(m.C), m.Ts), "C"),
        ("Model Ts", lambda: obdsmc.Model(m.A, m.B, m.C, np.ma.masked), "Ts"),
        ("Model Ac", lambda: obdsmc.Model(m.A, m.B, m.C, m.Ts, Ac=mk(m.A)), "Ac"),
        ("Model Bc", lambda: obdsmc.Model(m.A, m.B, m.C, m.Ts, Bc=mk(m.B)), "Bc"),
        ("Controller G", lambda: obdsmc.Controller(m, mk(ctl.G), H, 0.25, 1.0), "G"),
        ("Controller H", lambda: obdsmc.Controller(m, ctl.G, mk(H), 0.25, 1.0), "H"),
        ("Controller K", lambda: obdsmc.Controller(m, ctl.G, H, np.ma.masked, 1.0), "K"),
        ("Controller phi", lambda: obdsmc.Controller(m, ctl.G, H, 0.25, mk([1.0])), "phi"),
        ("simulate xd", lambda: obdsmc.simulate(ctl, mk(xd)), "xd"),
        ("simulate x0", lambda: obdsmc.simulate(ctl, xd, x0=mk([1.0, 2.0])), "x0"),
        ("simulate xh0", lambda: obdsmc.simulate(ctl, xd, xh0=mk([1.0, 2.0])), "xh0"),
        ("simulate disturbance", lambda: obdsmc.simulate(ctl, xd, disturbance=mk(np.ones(40))), "disturbance"),
        ("simulate noise", lambda: obdsmc.simulate(ctl, xd, noise=mk(np.ones(40))), "noise"),
        ("simulate noise level", lambda: obdsmc.simulate(ctl, xd, noise=np.ma.masked), "noise"),
        ("simulate u_max", lambda: obdsmc.simulate(ctl, xd, u_max=np.ma.masked), "u_max"),
        ("sweep xd", lambda: obdsmc.sweep(ctl, mk(xd), grid={"K": [0.1]}), "xd"),
        ("sweep grid G", lambda: obdsmc.sweep(ctl, xd, grid={"G": mk([ctl.G])}), "grid['G']"),
        ("sweep grid Q", lambda: obdsmc.sweep(ctl, xd, grid={"Q": mk([[5.0, 100]])}), "grid['Q']"),
        ("sweep grid poles", lambda: obdsmc.sweep(ctl, xd, grid={"poles": mk([[0.5]])}), "grid['poles']"),
        ("sweep grid K", lambda: obdsmc.sweep(ctl, xd, grid={"K": mk([0.1, 0.2])}), "grid['K']"),
        ("sweep grid phi", lambda: obdsmc.sweep(ctl, xd, grid={"phi": mk([1.0, 2.0])}), "grid['phi']"),
        ("sweep grid delay", lambda: obdsmc.sweep(ctl, xd, grid={"observer_delay": mk([0, 1])}),
         "grid['observer_delay']"),
        ("sweep grid seed", lambda: obdsmc.sweep(ctl, xd, grid={"seed": mk([0, 1])}), "grid['seed']"),
        ("sweep grid input_gain", lambda: obdsmc.sweep(ctl, xd, grid={"input_gain": mk([1.0])}),
         "grid['input_gain']"),
        ("sweep grid noise", lambda: obdsmc.sweep(ctl, xd, grid={"noise": mk([0.1])}), "grid['noise']"),
        ("sweep x0", lambda: obdsmc.sweep(ctl, xd, grid={"K": [0.1]}, x0=mk([1.0, 0])), "x0"),
        ("robust H", lambda: obdsmc.robust_lqsmc(m, mk(H), samples=5, rounds=1), "H"),
        ("robust xd", lambda: obdsmc.robust_lqsmc(m, H, xd=mk(xd), samples=5, rounds=1), "xd"),
        ("robust phi", lambda: obdsmc.robust_lqsmc(m, H, phi=np.ma.masked, samples=5, rounds=1), "phi"),
        ("sliding_gains", lambda: obdsmc.sliding_gains(np.ma.masked, 0.02, 1.0), "disturbance_bound"),
        ("xd_lqr r", lambda: obdsmc.xd_lqr(m, 10, r=np.ma.masked), "r"),
    ]


BAD_K = [-1.0, -1e-300, -0.5, np.nan, np.inf, -np.inf]
BAD_PHI = [0.0, -0.0, -1.0, np.nan, np.inf, -np.inf, 1e-310, 5e-324, 2.2e-309]


def core_message(ctl, **values):
    """What the core's own check says for these values of the scenario."""
    sc = _scenario.from_controller(ctl, require_xd=False)
    sc.update(values)
    with pytest.raises(obdsmc.ParameterError) as info:
        _core.loop_matrix(sc)
    return str(info.value)


BAD = ["abc", None, float("nan"), float("inf"), [1.0, 2.0, 3.0], {"a": 1}, True, -1.0]


def keyword_calls(m, H, ctl):
    A, B, C, Ts, G = m.A, m.B, m.C, m.Ts, ctl.G
    return {
        "Model": (lambda **kw: obdsmc.Model(**{**dict(A=A, B=B, C=C, Ts=Ts), **kw}),
                  ["A", "B", "C", "Ts", "Ac", "Bc", "name"]),
        "Controller": (lambda **kw: obdsmc.Controller(**{**dict(model=m, G=G, H=H, K=0.25, phi=1.0), **kw}),
                       ["model", "G", "H", "K", "phi"]),
        "flexible_beam": (models.flexible_beam, ["Ts", "damping", "printed", "f_rp", "f_rz", "zeta", "a"]),
        "flexible_beam_continuous": (models.flexible_beam_continuous, ["f_rp", "f_rz", "zeta", "a", "damping"]),
        "reduced_beam": (models.reduced_beam, ["Ts"]),
        "sliding_gains": (lambda **kw: obdsmc.sliding_gains(**{**dict(disturbance_bound=0.2, Ts=0.02,
                                                                      epsilon=2.5), **kw}),
                          ["disturbance_bound", "Ts", "epsilon"]),
        "xd_lqr": (lambda **kw: obdsmc.xd_lqr(**{**dict(model=m, steps=20), **kw}),
                   ["model", "steps", "settling_time", "rho", "r"]),
    }


#: The bad-looking values that are valid for their keyword (a negative gain, a name, a step of -1, ...).
ACCEPTED = {("Model", "name", "'abc'"), ("Model", "Ac", "None"), ("Model", "Bc", "None"),
            ("flexible_beam", "printed", "True"), ("flexible_beam", "a", "-1.0"),
            ("flexible_beam_continuous", "a", "-1.0"), ("xd_lqr", "rho", "None"),
            ("xd_lqr", "r", "None"), ("xd_lqr", "r", "-1.0")}


def raises(exc, match):
    return pytest.raises(exc, match=match)


def test_hierarchy_subclasses_value_error():
    for cls in (obdsmc.ShapeError, obdsmc.NonFiniteError, obdsmc.ParameterError, obdsmc.PoleError,
                obdsmc.NotControllableError, obdsmc.NotObservableError, obdsmc.WeightError, obdsmc.RiccatiError,
                obdsmc.SurfaceError, obdsmc.NumericalError):
        assert issubclass(cls, obdsmc.ObdsmcError)
    assert issubclass(obdsmc.ObdsmcError, ValueError)


def test_non_square_a():
    with raises(obdsmc.ShapeError, r"^A: must be square, got 2x3"):
        obdsmc.place_g(np.ones((2, 3)), [1.0, 2.0], [0.5])


def test_b_length_mismatch():
    with raises(obdsmc.ShapeError, r"^B: must have length 3 to match the order of A, got 2"):
        obdsmc.lqsmc(THESIS_A, [1.0, 2.0], np.eye(3))


def test_b_with_two_dependent_columns_names_its_rank():
    # Two columns are two inputs; dependent ones are refused with the rank of B.
    with raises(obdsmc.ParameterError, r"^B: has rank 1 < 2"):
        obdsmc.place_g(THESIS_A, np.ones((3, 2)), [0.1])
    with raises(obdsmc.ParameterError, r"^method: 'canonical' .* single-input route"):
        obdsmc.place_g(THESIS_A, np.eye(3)[:, :2], [0.1], method="canonical")


def test_g_bad_shape():
    with raises(obdsmc.ShapeError, r"^G: must be a vector of shape \(n,\) or \(1, n\)"):
        obdsmc.sliding_matrix(THESIS_A, THESIS_B, np.ones((2, 3)))


def test_empty_matrices():
    with raises(obdsmc.ShapeError, r"^A: is empty \(0x0\)"):
        obdsmc.dare(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((0, 0)), 1.0)
    with raises(obdsmc.ShapeError, r"^A: is empty"):
        obdsmc.ctrb(np.zeros((0, 0)), np.zeros((0, 1)))


def test_q_wrong_size():
    with raises(obdsmc.ShapeError, r"^Q: must be 3x3 \(the order of A\), got 2x2"):
        obdsmc.lqsmc(THESIS_A, THESIS_B, np.eye(2))


def test_r_wrong_size_for_two_inputs():
    with raises(obdsmc.ShapeError, r"^R: must be 2x2 \(the number of columns of B\), got 1x1"):
        obdsmc.dare(THESIS_A, np.ones((3, 2)), np.eye(3), 1.0)


def test_a_one_dimensional():
    with raises(obdsmc.ShapeError, r"^A: must be a 2-D array, got 1-D"):
        obdsmc.acker([1.0, 2.0], [1.0, 0.0], [0.1, 0.2])


def test_ragged_and_non_numeric_input():
    with raises(obdsmc.ShapeError, r"^A: cannot be read as an array"):
        obdsmc.place_g([[1.0, 2.0], [3.0]], [1.0, 0.0], [0.5])
    with raises(obdsmc.ShapeError, r"^A: must hold real numbers"):
        obdsmc.place_g([["a", "b"], ["c", "d"]], [1.0, 0.0], [0.5])


def test_complex_matrix_is_rejected():
    with raises(obdsmc.ObdsmcError, r"^A: must be real"):
        obdsmc.lqsmc(THESIS_A + 1j, THESIS_B, np.eye(3))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_entries_are_named(bad):
    A = THESIS_A.copy()
    A[1, 2] = bad
    with raises(obdsmc.NonFiniteError, r"^A: entry \(1, 2\) is .*; all entries must be finite"):
        obdsmc.place_g(A, THESIS_B, [0.1, 0.8])
    B = THESIS_B.copy()
    B[0] = bad
    with raises(obdsmc.NonFiniteError, r"^B: entry \(0, 0\)"):
        obdsmc.lqsmc(THESIS_A, B, np.eye(3))
    Q = np.eye(3)
    Q[2, 2] = bad
    with raises(obdsmc.NonFiniteError, r"^Q: entry \(2, 2\)"):
        obdsmc.lqsmc(THESIS_A, THESIS_B, Q)


def test_non_finite_pole():
    with raises(obdsmc.PoleError, r"^poles: pole 1 is .*; poles must be finite"):
        obdsmc.place_g(THESIS_A, THESIS_B, [0.1, np.nan])


def test_non_finite_gamma_and_ts():
    with raises(obdsmc.ParameterError, r"^gamma: must be finite"):
        obdsmc.equivalent_matrix(THESIS_A, THESIS_B, [1.0, 1.0, 1.0], np.inf)
    with raises(obdsmc.ParameterError, r"^Ts: must be finite"):
        obdsmc.c2d(THESIS_A, THESIS_B, np.nan)


def test_place_g_needs_n_minus_one_poles():
    with raises(obdsmc.PoleError, r"^poles: place_g needs n - 1 = 2 poles .* got 3"):
        obdsmc.place_g(THESIS_A, THESIS_B, [0.1, 0.2, 0.3])


def test_acker_needs_n_poles():
    with raises(obdsmc.PoleError, r"^poles: acker needs n = 3 poles .* got 2"):
        obdsmc.acker(THESIS_A, THESIS_B, [0.1, 0.2])


def test_observer_needs_n_poles():
    with raises(obdsmc.PoleError, r"^poles: observer_gain needs n = 3 poles"):
        obdsmc.observer_gain(THESIS_A, [1.0, 0, 0], [0.1])


def test_complex_pole_without_conjugate():
    with raises(obdsmc.PoleError, r"^poles: complex pole 0 = 0.2 \+ 0.3i has no conjugate"):
        obdsmc.place_g(THESIS_A, THESIS_B, [0.2 + 0.3j, 0.2 + 0.3j])
    with raises(obdsmc.PoleError, r"no conjugate"):
        obdsmc.acker(THESIS_A, THESIS_B, [0.1, 0.2 + 0.3j, 0.5])


def test_conjugate_pair_in_any_order_is_accepted(thesis_pair):
    A, B = thesis_pair
    g1 = obdsmc.place_g(A, B, [0.2 + 0.3j, 0.2 - 0.3j])
    g2 = obdsmc.place_g(A, B, [0.2 - 0.3j, 0.2 + 0.3j])
    np.testing.assert_allclose(g1, g2, rtol=1e-14)


def test_uncontrollable_pair_names_the_test_and_measure():
    A = np.diag([0.5, 0.9, 0.3])
    B = np.array([1.0, 0.0, 1.0])
    with raises(obdsmc.NotControllableError,
                r"^\(A, B\) is not controllable: the staircase measure min\|h_\{i\+1,i\}\|/‖A‖_F = .* fails the tolerance"):
        obdsmc.place_g(A, B, [0.1, 0.2])
    with raises(obdsmc.NotControllableError, r"staircase"):
        obdsmc.lqsmc(A, B, np.eye(3))
    with raises(obdsmc.NotControllableError, r"staircase"):
        obdsmc.acker(A, B, [0.1, 0.2, 0.3])


def test_near_uncontrollable_pair_names_the_condition_number():
    # Three distinct but nearly equal modes, all reachable: exactly controllable, numerically hopeless.
    A = np.diag([0.5, 0.5 + 1e-6, 0.5 + 2e-6])
    B = np.array([1.0, 1.0, 1.0])
    with raises(obdsmc.NotControllableError, r"κ₁\(T\) of the canonical transform = 5\.2\d\de12 fails the tolerance 1\.000e12"):
        obdsmc.place_g(A, B, [0.1, 0.2])


def test_zero_b():
    with raises(obdsmc.NotControllableError, r"B is zero"):
        obdsmc.lqsmc(THESIS_A, np.zeros(3), np.eye(3))


def test_unobservable_pair():
    with raises(obdsmc.NotObservableError, r"^\(A, C\) is not observable: the staircase measure .* of \(Aᵀ, Cᵀ\)"):
        obdsmc.observer_gain(np.diag([0.5, 0.9]), [1.0, 0.0], [0.1, 0.2])


def test_q_not_symmetric():
    Q = np.eye(3)
    Q[0, 1] = 0.5
    with raises(obdsmc.WeightError, r"^Q: must be symmetric: ‖Q - Qᵀ‖_F / ‖Q‖_F = .* exceeds 1e-10"):
        obdsmc.lqsmc(THESIS_A, THESIS_B, Q)


def test_q_round_off_asymmetry_is_symmetrised(thesis_pair):
    A, B = thesis_pair
    Q = np.diag([1.0, 10, 100])
    Q2 = Q.copy()
    Q2[0, 1] = 1e-13
    np.testing.assert_allclose(obdsmc.lqsmc(A, B, Q2), obdsmc.lqsmc(A, B, Q + np.array(
        [[0, 5e-14, 0], [5e-14, 0, 0], [0, 0, 0]])), rtol=1e-14)


def test_q_not_positive_semidefinite():
    with raises(obdsmc.WeightError, r"^Q: must be positive semidefinite, but its smallest eigenvalue is -1"):
        obdsmc.lqsmc(THESIS_A, THESIS_B, np.diag([1.0, -1.0, 1.0]))
    # dare's domain is symmetric Q, indefinite included (python-control's indefinite cases were
    # refused); this one has a stabilising solution, scipy's to 1e-12, and an asymmetric Q is still refused.
    P = obdsmc.dare(THESIS_A, THESIS_B, np.diag([1.0, -1.0, 1.0]), 1.0)
    K, _, poles = obdsmc.dlqr(THESIS_A, THESIS_B, np.diag([1.0, -1.0, 1.0]), 1.0)
    assert np.all(np.abs(poles) < 1)
    np.testing.assert_allclose(P, scipy.linalg.solve_discrete_are(THESIS_A, THESIS_B[:, None],
                                                                  np.diag([1.0, -1.0, 1.0]), np.eye(1)), rtol=1e-12)
    with raises(obdsmc.WeightError, r"^Q: must be symmetric"):
        obdsmc.dare(THESIS_A, THESIS_B, np.triu(np.ones((3, 3))), 1.0)


def test_q22_not_positive():
    # Q weighting only directions orthogonal to T's last column leaves Q22 = 0.
    cf = obdsmc.canonical_form(THESIS_A, THESIS_B)
    t = cf.T[:, -1]
    P = np.eye(3) - np.outer(t, t) / (t @ t)
    with raises(obdsmc.WeightError, r"^Q: the transformed weight T'QT must have a positive last diagonal entry Q22"):
        obdsmc.lqsmc(THESIS_A, THESIS_B, P)


@pytest.mark.parametrize("R", [0.0, -1.0, np.array([[1.0, 0], [0, -1]])])
def test_r_not_positive_definite(R):
    B = np.ones((3, 2)) if np.ndim(R) == 2 else THESIS_B
    with raises(obdsmc.WeightError, r"^R: must be positive definite"):
        obdsmc.dlqr(THESIS_A, B, np.eye(3), R)


def test_kalman_weights_are_named():
    with raises(obdsmc.WeightError, r"^Rn: must be positive definite"):
        obdsmc.kalman_gain(THESIS_A, [1.0, 0, 0], np.eye(3), 0.0)
    with raises(obdsmc.WeightError, r"^Qn: must be positive semidefinite"):
        obdsmc.kalman_gain(THESIS_A, [1.0, 0, 0], -np.eye(3), 1.0)
    with raises(obdsmc.ShapeError, r"^Qn: must be 3x3"):
        obdsmc.kalman_gain(THESIS_A, [1.0, 0, 0], np.eye(2), 1.0)


def test_riccati_without_stabilising_solution():
    A = np.diag([0.5, 2.0])
    with raises(obdsmc.RiccatiError, r"^Riccati equation: no stabilising solution"):
        obdsmc.dare(A, [1.0, 0.0], np.eye(2), 1.0)


def test_kalman_undetectable():
    A = np.diag([0.5, 2.0])
    with raises(obdsmc.RiccatiError, r"detectable"):
        obdsmc.kalman_gain(A, [1.0, 0.0], np.eye(2), 1.0)


def test_g_b_zero_is_rejected_where_the_law_divides_by_it():
    G = np.array([2.0, -1.0, 0.0])  # G B = 0
    for f in (lambda: obdsmc.sliding_matrix(THESIS_A, THESIS_B, G),
              lambda: obdsmc.equivalent_matrix(THESIS_A, THESIS_B, G, 0.5),
              lambda: obdsmc.design_report(THESIS_A, THESIS_B, G, 0.5)):
        with raises(obdsmc.SurfaceError, r"^sliding surface G: G B = 0.000000e0 is zero to working precision"):
            f()


def test_design_report_parameters():
    G = obdsmc.place_g(THESIS_A, THESIS_B, [0.1, 0.8])
    with raises(obdsmc.ParameterError, r"^gamma: give either gamma or both K and phi"):
        obdsmc.design_report(THESIS_A, THESIS_B, G)
    with raises(obdsmc.ParameterError, r"not both"):
        obdsmc.design_report(THESIS_A, THESIS_B, G, 0.5, K=0.25, phi=1.0)
    with raises(obdsmc.ParameterError, r"^phi: the boundary-layer thickness must be positive, got 0$"):
        obdsmc.design_report(THESIS_A, THESIS_B, G, K=0.25, phi=0.0)


@pytest.mark.parametrize("ts", [0.0, -0.02])
def test_c2d_sampling_period(ts):
    with raises(obdsmc.ParameterError, r"^Ts: the sampling period must be a positive finite number"):
        obdsmc.c2d(THESIS_A, THESIS_B, ts)


def test_c2d_overflow_is_an_error_not_inf():
    with raises(obdsmc.NumericalError, r"overflows"):
        obdsmc.c2d(np.array([[1000.0]]), [1.0], 10.0)


def test_scalar_parameter_type():
    with raises(obdsmc.ParameterError, r"^gamma: must be a real number, got 'a'"):
        obdsmc.equivalent_matrix(THESIS_A, THESIS_B, [1.0, 1.0, 1.0], "a")


def test_core_rejects_mismatched_shapes_without_panicking():
    with raises(obdsmc.ShapeError, r"^B: must have 3 rows to match A"):
        _core.ctrb(THESIS_A, np.ones((2, 1)))
    with raises(obdsmc.ShapeError, r"^G: must have length 3"):
        _core.sliding_matrix(THESIS_A, THESIS_B[:, None], np.ones((1, 2)))
    with raises(obdsmc.ShapeError, r"^C: must have 3 columns"):
        _core.kalman_gain(THESIS_A, np.ones((1, 2)), np.eye(3), np.eye(1))


@pytest.mark.parametrize("seed", range(300))
def test_random_garbage_only_raises_obdsmc_errors(seed):
    rng = np.random.default_rng(seed)

    def arr(*shape):
        x = rng.normal(size=shape) * 10.0 ** rng.integers(-300, 300)
        if rng.random() < 0.2 and x.size:
            x.flat[rng.integers(x.size)] = rng.choice([np.nan, np.inf, 0.0])
        return x

    n = int(rng.integers(0, 5))
    m = int(rng.integers(0, 5))
    calls = [
        lambda: obdsmc.place_g(arr(n, n), arr(m), arr(max(m - 1, 0))),
        lambda: obdsmc.lqsmc(arr(n, n), arr(m), arr(m, m)),
        lambda: obdsmc.acker(arr(n, n), arr(m), arr(m)),
        lambda: obdsmc.dare(arr(n, n), arr(n, m), arr(n, n), arr(m, m)),
        lambda: obdsmc.dlqr(arr(n, n), arr(m, 1), arr(n, n), arr(1, 1)),
        lambda: obdsmc.kalman_gain(arr(n, n), arr(m), arr(n, n), arr(1, 1)),
        lambda: obdsmc.observer_gain(arr(n, n), arr(m), arr(n)),
        lambda: obdsmc.c2d(arr(n, n), arr(m), float(rng.normal())),
        lambda: obdsmc.design_report(arr(n, n), arr(m), arr(m), float(rng.normal())),
        lambda: obdsmc.canonical_form(arr(n, n), arr(m)),
    ]
    for call in calls:
        try:
            # A design that comes back but keeps fewer than 6 digits says so with an AccuracyWarning (garbage
            # scales such as poles 1e45 over a 1e-120 plant do): a warning, not an exception of another kind.
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", obdsmc.AccuracyWarning)
                out = call()
        except obdsmc.ObdsmcError:
            continue
        # A result that comes back must be finite: never a silent NaN.
        leaves = out if isinstance(out, tuple) else (out,)
        for leaf in leaves:
            if isinstance(leaf, np.ndarray):
                assert np.all(np.isfinite(leaf)), call


def test_errors_for_bad_multi_input_data():
    A = np.diag([0.5, 0.9, 0.7, 0.2])
    B = np.array([[1.0, 0], [0, 1], [0, 0], [1, 1]])  # the mode 0.7 (third state) is unreachable
    with pytest.raises(obdsmc.NotControllableError, match=r"λ = 0\.700000.*left eigenvector v = \[0\.0000, 0\.0000, 1\.0000, 0\.0000\]"):
        obdsmc.place_g(A, B, [0.1, 0.2])
    with pytest.raises(obdsmc.NotControllableError, match=r"PBH measure"):
        obdsmc.lqsmc(A, B, np.eye(4))
    A = np.arange(16.0).reshape(4, 4) / 10 + np.eye(4)
    B = np.array([[1.0, 0], [0, 1], [0, 0], [1, 0]])
    with pytest.raises(obdsmc.PoleError, match=r"needs n - m = 2 poles for n = 4 states and m = 2 inputs.*got 3"):
        obdsmc.place_g(A, B, [0.1, 0.2, 0.3])
    with pytest.raises(obdsmc.ParameterError, match=r"^B: has rank 1 < 2"):
        obdsmc.lqsmc(A, np.c_[B[:, 0], 2 * B[:, 0]], np.eye(4))
    with pytest.raises(obdsmc.ShapeError, match=r"^G: must be 2x4"):
        obdsmc.sliding_matrix(A, B, np.ones((3, 4)))
    with pytest.raises(obdsmc.SurfaceError, match=r"G B \(2x2\) is singular"):
        obdsmc.equivalent_matrix(A, B, np.array([[1.0, 0, 0, 0], [2.0, 0, 0, 0]]), 0.5)
    with pytest.raises(obdsmc.ShapeError, match=r"^gamma: must be a scalar or have one entry per input \(m = 2\)"):
        obdsmc.equivalent_matrix(A, B, obdsmc.place_g(A, B, [0.1, 0.2]), [0.1, 0.2, 0.3])
    with pytest.raises(obdsmc.ShapeError, match=r"more than the n = 2 states"):
        obdsmc.place_g(np.eye(2), np.eye(2, 3), [])
    with pytest.raises(obdsmc.ParameterError, match=r"^method: must be one of"):
        obdsmc.lqsmc(A, B, np.eye(4), method="qr")
    # A pole repeated more than rank(A12) times cannot be placed with independent eigenvectors.
    A6 = np.diag(np.arange(1.0, 7.0)) / 10 + np.diag(np.ones(5), 1)
    B6 = np.zeros((6, 2))
    B6[5, 0] = B6[2, 1] = 1.0
    with pytest.raises(obdsmc.PoleError, match=r"repeated 3 times, more than rank\(A₁₂\)"):
        obdsmc.place_g(A6, B6, [0.3, 0.3, 0.3, 0.1])


# --- masked arrays --------------------------------------------------------------------------------------------------

@pytest.mark.adversarial
@pytest.mark.parametrize("label, fn, kw, arg", REFUSE_CASES)
def test_masked_entries_are_refused_naming_the_argument(label, fn, kw, arg):
    args = list(kw.values())
    i = list(kw).index(arg)
    args[i] = masked_first(args[i])
    msg = raises_naming(obdsmc.NonFiniteError, arg, fn, *args)
    assert "masked" in msg


@pytest.mark.adversarial
@pytest.mark.parametrize("label, fn, kw, arg", DESIGN_CASES)
def test_masked_arrays_with_nothing_masked_are_their_data(label, fn, kw, arg):
    args = list(kw.values())
    plain = fn(*args)
    args[list(kw).index(arg)] = masked_first(args[list(kw).index(arg)], keep=True)
    got = fn(*args)
    parts = (lambda r: list(r) if isinstance(r, tuple) else [r])
    for a, b in zip(parts(plain), parts(got)):
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)


@pytest.mark.adversarial
def test_masked_values_inside_lists_are_refused():
    raises_naming(obdsmc.NonFiniteError, "poles", obdsmc.place_g, THESIS_A, THESIS_B, [0.1, np.ma.masked])
    raises_naming(obdsmc.NonFiniteError, "A", obdsmc.ctrb, [list(THESIS_A[0]), masked_first(THESIS_A[1])], THESIS_B)
    raises_naming(obdsmc.NonFiniteError, "gamma", obdsmc.equivalent_matrix, THESIS_A, THESIS_B, G3, np.ma.masked)


@pytest.mark.adversarial
def test_masked_inputs_of_the_loop_are_refused_naming_the_argument(reduced_parts):
    for label, call, name in loop_calls(*reduced_parts):
        with pytest.raises(obdsmc.ObdsmcError) as info:
            call()
        assert name in str(info.value) and "masked" in str(info.value), (label, str(info.value))


# --- one check of K and phi, in the core's words --------------------------------------------------------------------

@pytest.mark.adversarial
@pytest.mark.parametrize("K", BAD_K)
def test_every_entry_point_refuses_a_bad_K_with_the_core_words(reduced_parts, K):
    m, H, ctl, xd = reduced_parts
    want = core_message(ctl, K=float(K))
    assert want.startswith("K: ")
    assert raises_naming(obdsmc.ParameterError, "K", obdsmc.Controller, m, ctl.G, H, K, 1.0) == want
    assert raises_naming(obdsmc.ParameterError, "K", v.sliding_gain, K) == want
    got = raises_naming(obdsmc.ParameterError, "grid['K'][1]", obdsmc.sweep, ctl, xd, grid={"K": [0.1, K]})
    assert got == "grid['K'][1]" + want[1:]


@pytest.mark.adversarial
@pytest.mark.parametrize("phi", BAD_PHI)
def test_every_entry_point_refuses_a_bad_phi_with_the_core_words(reduced_parts, phi):
    m, H, ctl, xd = reduced_parts
    want = core_message(ctl, phi=float(phi))
    assert want.startswith("phi: ")
    assert raises_naming(obdsmc.ParameterError, "phi", obdsmc.Controller, m, ctl.G, H, 0.25, phi) == want
    assert raises_naming(obdsmc.ParameterError, "phi", v.boundary_layer, phi) == want
    got = raises_naming(obdsmc.ParameterError, "grid['phi'][0]", obdsmc.sweep, ctl, xd, grid={"phi": [phi]})
    assert got == "grid['phi'][0]" + want[3:]
    assert raises_naming(obdsmc.ParameterError, "phi", obdsmc.robust_lqsmc, m, H, phi=phi, samples=5,
                         rounds=1) == want
    # The core's robust search, reached directly, says the same.
    sc = _scenario.build(m, H=H, G=np.ones(2), K=0.0, phi=1.0, require_xd=False)
    sc["phi"] = float(phi)
    with pytest.raises(obdsmc.ParameterError) as info:
        _core.robust_search(sc, "lqsmc", [(0.0, 1.0)] * 3, 5, 1, 0)
    assert str(info.value) == want


@pytest.mark.adversarial
def test_design_report_refuses_a_negative_K():
    with pytest.raises(obdsmc.ParameterError, match="^K: the sliding gain must be non-negative"):
        obdsmc.design_report(THESIS_A, THESIS_B, G3, K=-1.0, phi=1.0)


@pytest.mark.adversarial
def test_gamma_must_be_finite(reduced_parts):
    m, H, ctl, _ = reduced_parts
    raises_naming(obdsmc.ParameterError, "K", obdsmc.Controller, m, ctl.G, H, 1e308, 1e-300)
    raises_naming(obdsmc.ParameterError, "epsilon", obdsmc.sliding_gains, 1e308, 1.0, 1e308)
    raises_naming(obdsmc.ParameterError, "epsilon", obdsmc.sliding_gains, 0.0, 1e-200, 1e-200)
    K, phi = obdsmc.sliding_gains(0.2, 0.02, 2.5)
    assert obdsmc.Controller(m, ctl.G, H, K, phi).gamma == pytest.approx(1 - 0.3 / 0.25)


@pytest.mark.adversarial
def test_overflowing_surface_is_bad_scaling_not_zero(reduced_parts):
    m, H, ctl, _ = reduced_parts
    msg = raises_naming(obdsmc.NumericalError, "G", obdsmc.Controller, m, ctl.G * 1e300, H, 0.25, 1.0)
    assert "overflow" in msg and "zero" not in msg


# --- shapes refused, never reinterpreted ----------------------------------------------------------------------------

@pytest.mark.adversarial
@pytest.mark.parametrize("shape", [(40, 4), (80, 1), (20, 3), (41, 2, 1), (2,), (1, 2)])
def test_xd_of_another_shape_is_refused_everywhere(reduced_parts, shape):
    m, H, ctl, _ = reduced_parts
    xd = np.ones(shape)
    for call in (lambda: obdsmc.simulate(ctl, xd), lambda: obdsmc.sweep(ctl, xd, grid={"K": [0.1]}),
                 lambda: obdsmc.robust_lqsmc(m, H, xd=xd, samples=5, rounds=1)):
        msg = raises_naming(obdsmc.ShapeError, "xd", call)
        assert str(shape[0]) in msg or "2-D" in msg, msg


@pytest.mark.adversarial
@pytest.mark.parametrize("shape", [(40, 4), (80, 1), (20, 3)])
def test_the_core_refuses_an_xd_of_another_width_for_the_robust_search(reduced_parts, shape):
    m, H, _, _ = reduced_parts
    sc = _scenario.build(m, H=H, G=np.ones(2), K=0.0, phi=1.0, require_xd=False)
    sc["xd"] = np.ones(shape)
    with pytest.raises(obdsmc.ShapeError, match=rf"^xd: .*\(2\), got shape \({shape[0]}, {shape[1]}\)"):
        _core.robust_search(sc, "lqsmc", [(0.0, 1.0)] * 3, 5, 1, 0)


@pytest.mark.adversarial
def test_vectors_of_other_lengths_are_refused(reduced_parts):
    m, H, ctl, xd = reduced_parts
    for kw, name in [(dict(x0=np.ones(4)), "x0"), (dict(xh0=np.ones((2, 2))), "xh0"),
                     (dict(disturbance=np.ones(80)), "disturbance"), (dict(noise=np.ones((40, 1))), "noise")]:
        raises_naming(obdsmc.ShapeError, name, obdsmc.simulate, ctl, xd, **kw)
    raises_naming(obdsmc.ShapeError, "G", obdsmc.Controller, m, np.ones(4), H, 0.25, 1.0)
    raises_naming(obdsmc.ShapeError, "H", obdsmc.Controller, m, ctl.G, np.ones((2, 2)), 0.25, 1.0)
    raises_naming(obdsmc.ShapeError, "grid['G']", obdsmc.sweep, ctl, xd, grid={"G": np.ones((3, 4))})
    raises_naming(obdsmc.ShapeError, "grid['G']", obdsmc.sweep, ctl, xd, grid={"G": np.ones(4)})
    raises_naming(obdsmc.ShapeError, "Ac", obdsmc.Model, m.A, m.B, m.C, m.Ts, Ac=np.eye(3))
    raises_naming(obdsmc.ShapeError, "Bc", obdsmc.Model, m.A, m.B, m.C, m.Ts, Bc=np.ones(4))


# --- every keyword named --------------------------------------------------------------------------------------------

@pytest.mark.adversarial
def test_every_keyword_is_named_in_its_error(reduced_parts):
    m, H, ctl, _ = reduced_parts
    accepted = set()
    for fname, (fn, keywords) in keyword_calls(m, H, ctl).items():
        for key in keywords:
            for bad in BAD:
                try:
                    fn(**{key: bad})
                except obdsmc.ObdsmcError as exc:
                    assert str(exc).startswith(key + ":"), (fname, key, bad, str(exc))
                else:
                    accepted.add((fname, key, repr(bad)))
    assert accepted == ACCEPTED


@pytest.mark.adversarial
def test_named_examples_of_the_issue():
    m = models.reduced_beam()
    raises_naming(obdsmc.ShapeError, "Ac", obdsmc.Model, m.A, m.B, m.C, m.Ts, Ac="abc")
    raises_naming(obdsmc.ParameterError, "zeta", models.flexible_beam, zeta=float("nan"))
    raises_naming(obdsmc.ParameterError, "zta", models.flexible_beam, zta=0.1)
