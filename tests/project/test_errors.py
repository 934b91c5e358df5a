"""Every bad input gets an obdsmc exception (a ValueError) whose message names the argument and the defect."""

import warnings

import numpy as np
import pytest
import scipy.linalg

import obdsmc
from obdsmc import _core

A3 = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]])
B3 = np.array([1.0, 2, 3])


def raises(exc, match):
    return pytest.raises(exc, match=match)


def test_hierarchy_subclasses_value_error():
    for cls in (obdsmc.ShapeError, obdsmc.NonFiniteError, obdsmc.ParameterError, obdsmc.PoleError,
                obdsmc.NotControllableError, obdsmc.NotObservableError, obdsmc.WeightError, obdsmc.RiccatiError,
                obdsmc.SurfaceError, obdsmc.NumericalError):
        assert issubclass(cls, obdsmc.ObdsmcError)
    assert issubclass(obdsmc.ObdsmcError, ValueError)


# --- shapes -------------------------------------------------------------------------------------------------

def test_non_square_a():
    with raises(obdsmc.ShapeError, r"^A: must be square, got 2x3"):
        obdsmc.place_g(np.ones((2, 3)), [1.0, 2.0], [0.5])


def test_b_length_mismatch():
    with raises(obdsmc.ShapeError, r"^B: must have length 3 to match the order of A, got 2"):
        obdsmc.lqsmc(A3, [1.0, 2.0], np.eye(3))


def test_b_with_two_dependent_columns_names_its_rank():
    # Two columns are two inputs; dependent ones are refused with the rank of B.
    with raises(obdsmc.ParameterError, r"^B: has rank 1 < 2"):
        obdsmc.place_g(A3, np.ones((3, 2)), [0.1])
    with raises(obdsmc.ParameterError, r"^method: 'canonical' .* single-input route"):
        obdsmc.place_g(A3, np.eye(3)[:, :2], [0.1], method="canonical")


def test_g_bad_shape():
    with raises(obdsmc.ShapeError, r"^G: must be a vector of shape \(n,\) or \(1, n\)"):
        obdsmc.sliding_matrix(A3, B3, np.ones((2, 3)))


def test_empty_matrices():
    with raises(obdsmc.ShapeError, r"^A: is empty \(0x0\)"):
        obdsmc.dare(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((0, 0)), 1.0)
    with raises(obdsmc.ShapeError, r"^A: is empty"):
        obdsmc.ctrb(np.zeros((0, 0)), np.zeros((0, 1)))


def test_q_wrong_size():
    with raises(obdsmc.ShapeError, r"^Q: must be 3x3 \(the order of A\), got 2x2"):
        obdsmc.lqsmc(A3, B3, np.eye(2))


def test_r_wrong_size_for_two_inputs():
    with raises(obdsmc.ShapeError, r"^R: must be 2x2 \(the number of columns of B\), got 1x1"):
        obdsmc.dare(A3, np.ones((3, 2)), np.eye(3), 1.0)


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
        obdsmc.lqsmc(A3 + 1j, B3, np.eye(3))


# --- non-finite -----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_entries_are_named(bad):
    A = A3.copy()
    A[1, 2] = bad
    with raises(obdsmc.NonFiniteError, r"^A: entry \(1, 2\) is .*; all entries must be finite"):
        obdsmc.place_g(A, B3, [0.1, 0.8])
    B = B3.copy()
    B[0] = bad
    with raises(obdsmc.NonFiniteError, r"^B: entry \(0, 0\)"):
        obdsmc.lqsmc(A3, B, np.eye(3))
    Q = np.eye(3)
    Q[2, 2] = bad
    with raises(obdsmc.NonFiniteError, r"^Q: entry \(2, 2\)"):
        obdsmc.lqsmc(A3, B3, Q)


def test_non_finite_pole():
    with raises(obdsmc.PoleError, r"^poles: pole 1 is .*; poles must be finite"):
        obdsmc.place_g(A3, B3, [0.1, np.nan])


def test_non_finite_gamma_and_ts():
    with raises(obdsmc.ParameterError, r"^gamma: must be finite"):
        obdsmc.equivalent_matrix(A3, B3, [1.0, 1.0, 1.0], np.inf)
    with raises(obdsmc.ParameterError, r"^Ts: must be finite"):
        obdsmc.c2d(A3, B3, np.nan)


# --- poles ----------------------------------------------------------------------------------------------------

def test_place_g_needs_n_minus_one_poles():
    with raises(obdsmc.PoleError, r"^poles: place_g needs n - 1 = 2 poles .* got 3"):
        obdsmc.place_g(A3, B3, [0.1, 0.2, 0.3])


def test_acker_needs_n_poles():
    with raises(obdsmc.PoleError, r"^poles: acker needs n = 3 poles .* got 2"):
        obdsmc.acker(A3, B3, [0.1, 0.2])


def test_observer_needs_n_poles():
    with raises(obdsmc.PoleError, r"^poles: observer_gain needs n = 3 poles"):
        obdsmc.observer_gain(A3, [1.0, 0, 0], [0.1])


def test_complex_pole_without_conjugate():
    with raises(obdsmc.PoleError, r"^poles: complex pole 0 = 0.2 \+ 0.3i has no conjugate"):
        obdsmc.place_g(A3, B3, [0.2 + 0.3j, 0.2 + 0.3j])
    with raises(obdsmc.PoleError, r"no conjugate"):
        obdsmc.acker(A3, B3, [0.1, 0.2 + 0.3j, 0.5])


def test_conjugate_pair_in_any_order_is_accepted(thesis_pair):
    A, B = thesis_pair
    g1 = obdsmc.place_g(A, B, [0.2 + 0.3j, 0.2 - 0.3j])
    g2 = obdsmc.place_g(A, B, [0.2 - 0.3j, 0.2 + 0.3j])
    np.testing.assert_allclose(g1, g2, rtol=1e-14)


# --- controllability / observability --------------------------------------------------------------------------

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
        obdsmc.lqsmc(A3, np.zeros(3), np.eye(3))


def test_unobservable_pair():
    with raises(obdsmc.NotObservableError, r"^\(A, C\) is not observable: the staircase measure .* of \(Aᵀ, Cᵀ\)"):
        obdsmc.observer_gain(np.diag([0.5, 0.9]), [1.0, 0.0], [0.1, 0.2])


# --- weights --------------------------------------------------------------------------------------------------

def test_q_not_symmetric():
    Q = np.eye(3)
    Q[0, 1] = 0.5
    with raises(obdsmc.WeightError, r"^Q: must be symmetric: ‖Q - Qᵀ‖_F / ‖Q‖_F = .* exceeds 1e-10"):
        obdsmc.lqsmc(A3, B3, Q)


def test_q_round_off_asymmetry_is_symmetrised(thesis_pair):
    A, B = thesis_pair
    Q = np.diag([1.0, 10, 100])
    Q2 = Q.copy()
    Q2[0, 1] = 1e-13
    np.testing.assert_allclose(obdsmc.lqsmc(A, B, Q2), obdsmc.lqsmc(A, B, Q + np.array(
        [[0, 5e-14, 0], [5e-14, 0, 0], [0, 0, 0]])), rtol=1e-14)


def test_q_not_positive_semidefinite():
    with raises(obdsmc.WeightError, r"^Q: must be positive semidefinite, but its smallest eigenvalue is -1"):
        obdsmc.lqsmc(A3, B3, np.diag([1.0, -1.0, 1.0]))
    # dare's domain is symmetric Q, indefinite included (python-control's indefinite cases were
    # refused); this one has a stabilising solution, scipy's to 1e-12, and an asymmetric Q is still refused.
    P = obdsmc.dare(A3, B3, np.diag([1.0, -1.0, 1.0]), 1.0)
    K, _, poles = obdsmc.dlqr(A3, B3, np.diag([1.0, -1.0, 1.0]), 1.0)
    assert np.all(np.abs(poles) < 1)
    np.testing.assert_allclose(P, scipy.linalg.solve_discrete_are(A3, B3[:, None], np.diag([1.0, -1.0, 1.0]),
                                                                  np.eye(1)), rtol=1e-12)
    with raises(obdsmc.WeightError, r"^Q: must be symmetric"):
        obdsmc.dare(A3, B3, np.triu(np.ones((3, 3))), 1.0)


def test_q22_not_positive():
    # Q weighting only directions orthogonal to T's last column leaves Q22 = 0.
    cf = obdsmc.canonical_form(A3, B3)
    t = cf.T[:, -1]
    P = np.eye(3) - np.outer(t, t) / (t @ t)
    with raises(obdsmc.WeightError, r"^Q: the transformed weight T'QT must have a positive last diagonal entry Q22"):
        obdsmc.lqsmc(A3, B3, P)


@pytest.mark.parametrize("R", [0.0, -1.0, np.array([[1.0, 0], [0, -1]])])
def test_r_not_positive_definite(R):
    B = np.ones((3, 2)) if np.ndim(R) == 2 else B3
    with raises(obdsmc.WeightError, r"^R: must be positive definite"):
        obdsmc.dlqr(A3, B, np.eye(3), R)


def test_kalman_weights_are_named():
    with raises(obdsmc.WeightError, r"^Rn: must be positive definite"):
        obdsmc.kalman_gain(A3, [1.0, 0, 0], np.eye(3), 0.0)
    with raises(obdsmc.WeightError, r"^Qn: must be positive semidefinite"):
        obdsmc.kalman_gain(A3, [1.0, 0, 0], -np.eye(3), 1.0)
    with raises(obdsmc.ShapeError, r"^Qn: must be 3x3"):
        obdsmc.kalman_gain(A3, [1.0, 0, 0], np.eye(2), 1.0)


def test_riccati_without_stabilising_solution():
    A = np.diag([0.5, 2.0])
    with raises(obdsmc.RiccatiError, r"^Riccati equation: no stabilising solution"):
        obdsmc.dare(A, [1.0, 0.0], np.eye(2), 1.0)


def test_kalman_undetectable():
    A = np.diag([0.5, 2.0])
    with raises(obdsmc.RiccatiError, r"detectable"):
        obdsmc.kalman_gain(A, [1.0, 0.0], np.eye(2), 1.0)


# --- surfaces and parameters ----------------------------------------------------------------------------------

def test_g_b_zero_is_rejected_where_the_law_divides_by_it():
    G = np.array([2.0, -1.0, 0.0])  # G B = 0
    for f in (lambda: obdsmc.sliding_matrix(A3, B3, G), lambda: obdsmc.equivalent_matrix(A3, B3, G, 0.5),
              lambda: obdsmc.design_report(A3, B3, G, 0.5)):
        with raises(obdsmc.SurfaceError, r"^sliding surface G: G B = 0.000000e0 is zero to working precision"):
            f()


def test_design_report_parameters():
    G = obdsmc.place_g(A3, B3, [0.1, 0.8])
    with raises(obdsmc.ParameterError, r"^gamma: give either gamma or both K and phi"):
        obdsmc.design_report(A3, B3, G)
    with raises(obdsmc.ParameterError, r"not both"):
        obdsmc.design_report(A3, B3, G, 0.5, K=0.25, phi=1.0)
    with raises(obdsmc.ParameterError, r"^phi: the boundary-layer thickness must be positive, got 0$"):
        obdsmc.design_report(A3, B3, G, K=0.25, phi=0.0)


@pytest.mark.parametrize("ts", [0.0, -0.02])
def test_c2d_sampling_period(ts):
    with raises(obdsmc.ParameterError, r"^Ts: the sampling period must be a positive finite number"):
        obdsmc.c2d(A3, B3, ts)


def test_c2d_overflow_is_an_error_not_inf():
    with raises(obdsmc.NumericalError, r"overflows"):
        obdsmc.c2d(np.array([[1000.0]]), [1.0], 10.0)


def test_scalar_parameter_type():
    with raises(obdsmc.ParameterError, r"^gamma: must be a real number, got 'a'"):
        obdsmc.equivalent_matrix(A3, B3, [1.0, 1.0, 1.0], "a")


# --- the binding layer itself never crashes -------------------------------------------------------------------

def test_core_rejects_mismatched_shapes_without_panicking():
    with raises(obdsmc.ShapeError, r"^B: must have 3 rows to match A"):
        _core.ctrb(A3, np.ones((2, 1)))
    with raises(obdsmc.ShapeError, r"^G: must have length 3"):
        _core.sliding_matrix(A3, B3[:, None], np.ones((1, 2)))
    with raises(obdsmc.ShapeError, r"^C: must have 3 columns"):
        _core.kalman_gain(A3, np.ones((1, 2)), np.eye(3), np.eye(1))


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
