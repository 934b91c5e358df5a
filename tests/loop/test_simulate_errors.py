"""Every bad input to the simulator and its helpers raises an obdsmc exception (a ValueError) naming the argument.

Messages start with the argument at fault (``"xd: ..."``, ``"noise: ..."``); the tests match that prefix and the
defect, for one channel and for several. A run that diverges is not an error: it comes back flagged (see
``test_simulate.py``).
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from scipy import signal

import obdsmc
from obdsmc import models

from numerics import random_loop, user_shapes


N = 10


@pytest.fixture(scope="module")
def ctl():
    m = models.reduced_beam()
    return obdsmc.Controller(m, [1.0, 2.0], [0.3, 0.4], 0.25, 1.0)


@pytest.fixture(scope="module")
def xd():
    return np.cumsum(np.full((N + 1, 2), 0.1), axis=0)


def raises(exc, match):
    """``pytest.raises`` that also checks the class is an obdsmc error and hence a ValueError."""
    assert issubclass(exc, obdsmc.ObdsmcError) and issubclass(exc, ValueError)
    return pytest.raises(exc, match=match)


HUGE_DELAY_CHILD = """
import sys
import numpy as np, obdsmc
arg, delay = sys.argv[1], int(sys.argv[2])
m = obdsmc.models.reduced_beam()
c = obdsmc.Controller(m, [1.0, 2.0], [0.3, 0.4], 0.25, 1.0)
xd = np.cumsum(np.full((11, 2), 0.1), axis=0)
ref = obdsmc.simulate(c, xd, x0=[1.0, 0.5], **{arg: 10})
try:
    tr = obdsmc.simulate(c, xd, x0=[1.0, 0.5], **{arg: delay})
except obdsmc.ObdsmcError as e:
    print("error", str(e).startswith(arg + ":"))
except BaseException as e:
    print("raised", type(e).__name__ + ":", e)
else:
    print("ran", np.array_equal(tr.x, ref.x) and np.array_equal(tr.u, ref.u))
"""


def _two_by_two(m=2, p=2):
    """A 4-state model with m inputs and p outputs, a surface with G B = I and an observer placed by scipy."""
    from scipy import signal
    rng = np.random.default_rng(9)
    A = 0.5 * np.eye(4) + 0.1 * rng.standard_normal((4, 4))
    B = rng.standard_normal((4, m))
    C = rng.standard_normal((p, 4))
    G = np.linalg.pinv(B)
    H = signal.place_poles(A.T, C.T, [0.1, 0.2, 0.3, 0.4]).gain_matrix.T
    mdl = obdsmc.Model(A, B if m > 1 else B[:, 0], C if p > 1 else C[0], 0.1)
    return mdl, G if m > 1 else G[0], H if p > 1 else H[:, 0]


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_error_classes_are_value_errors():
    for cls in (obdsmc.ShapeError, obdsmc.NonFiniteError, obdsmc.ParameterError, obdsmc.SurfaceError):
        assert issubclass(cls, obdsmc.ObdsmcError)
    assert issubclass(obdsmc.ObdsmcError, ValueError)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_xd_wrong_width(ctl):
    with raises(obdsmc.ShapeError,
                r"^xd: must have one column per state of the design model \(2\), got shape \(11, 3\)"):
        obdsmc.simulate(ctl, np.zeros((N + 1, 3)))


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("rows", [0, 1])
def test_xd_fewer_than_two_rows(ctl, rows):
    with raises(obdsmc.ShapeError, rf"^xd: needs at least 2 rows .*got {rows}$"):
        obdsmc.simulate(ctl, np.zeros((rows, 2)))


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("bad", [np.zeros(N + 1), np.zeros((N + 1, 2, 1))])
def test_xd_wrong_rank(ctl, bad):
    with raises(obdsmc.ShapeError, r"^xd: must be a 2-D array"):
        obdsmc.simulate(ctl, bad)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_xd_not_numbers(ctl):
    with raises(obdsmc.ShapeError, r"^xd: must hold real numbers"):
        obdsmc.simulate(ctl, [["a", "b"], ["c", "d"]])
    with raises(obdsmc.ObdsmcError, r"^xd: must be real"):
        obdsmc.simulate(ctl, np.zeros((N + 1, 2), dtype=complex))


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_xd_non_finite_names_the_entry(ctl, xd, value):
    bad = xd.copy()
    bad[3, 1] = value
    with raises(obdsmc.NonFiniteError, r"(?i)^xd: entry \(3, 1\) is -?(nan|inf)"):
        obdsmc.simulate(ctl, bad)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("arg", ["observer_delay", "input_delay"])
@pytest.mark.parametrize("bad", [-1, -3, 1.0, 0.5, True, None, "1", np.float64(2.0)])
def test_delays_must_be_non_negative_whole_numbers(ctl, xd, arg, bad):
    with raises(obdsmc.ParameterError, rf"^{arg}: must be a non-negative whole number of samples"):
        obdsmc.simulate(ctl, xd, **{arg: bad})


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("arg", ["observer_delay", "input_delay"])
def test_numpy_integer_delays_are_accepted(ctl, xd, arg):
    a = obdsmc.simulate(ctl, xd, x0=[1.0, 0.5], **{arg: np.int64(2)})
    b = obdsmc.simulate(ctl, xd, x0=[1.0, 0.5], **{arg: 2})
    np.testing.assert_array_equal(a.x, b.x)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("arg", ["observer_delay", "input_delay"])
def test_delay_longer_than_the_run_is_all_zeros(ctl, xd, arg):
    """A delay of N or more samples means the delayed signal is zero over the whole run."""
    runs = [obdsmc.simulate(ctl, xd, x0=[1.0, 0.5], **{arg: d}) for d in (N, N + 1, 1000)]
    for tr in runs[1:]:
        np.testing.assert_array_equal(tr.x, runs[0].x)
        np.testing.assert_array_equal(tr.u, runs[0].u)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("arg", ["observer_delay", "input_delay"])
def test_huge_delay_is_an_obdsmc_error_or_harmless_not_a_crash(arg):
    """A delay far beyond the run must neither abort the interpreter nor escape as a non-obdsmc exception: it
    should act as a delay of N samples (the delayed signal is zero throughout) or be refused with an ObdsmcError
    naming the argument. Each delay runs in a child process. Regression: before delays were bounded (100000
    samples), 10**12 aborted the interpreter (the delay line was allocated at the delay's length), 2**62
    overflowed the capacity (RuntimeError) and 2**64 escaped as an OverflowError."""
    outcomes = {}
    for delay in (10**12, 2**62, 2**64):
        proc = subprocess.run([sys.executable, "-c", HUGE_DELAY_CHILD, arg, str(delay)], capture_output=True,
                              text=True, timeout=60, env={**os.environ, "RUST_BACKTRACE": "0"})
        if proc.returncode != 0:
            last = proc.stderr.strip().splitlines()
            outcomes[delay] = f"process died (rc {proc.returncode}): {last[0] if last else ''}"
        else:
            outcomes[delay] = proc.stdout.strip()
    bad = {d: o for d, o in outcomes.items() if o not in ("error True", "ran True")}
    assert not bad, f"{arg}: " + "; ".join(f"{d}: {o}" for d, o in bad.items())


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("arg,length", [("x0", 3), ("x0", 1), ("xh0", 1), ("xh0", 4)])
def test_initial_state_wrong_length(ctl, xd, arg, length):
    with raises(obdsmc.ShapeError, rf"^{arg}: must be a vector of length 2, got shape \({length},\)"):
        obdsmc.simulate(ctl, xd, **{arg: np.zeros(length)})


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_x0_length_follows_the_plant_not_the_model(ctl, xd):
    with raises(obdsmc.ShapeError, r"^x0: must be a vector of length 4"):
        obdsmc.simulate(ctl, xd, plant=models.flexible_beam(), x0=[0.0, 0.0])
    with raises(obdsmc.ShapeError, r"^xh0: must be a vector of length 2"):
        obdsmc.simulate(ctl, xd, plant=models.flexible_beam(), xh0=np.zeros(4))
    tr = obdsmc.simulate(ctl, xd, plant=models.flexible_beam(), x0=np.zeros(4), xh0=[[0.0], [0.0]])
    assert tr.x.shape == (N, 4)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_initial_state_matrix_is_rejected(ctl, xd):
    with raises(obdsmc.ShapeError, r"^x0: must be a vector of length 2, got shape \(2, 2\)"):
        obdsmc.simulate(ctl, xd, x0=np.zeros((2, 2)))


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("arg", ["x0", "xh0"])
@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_initial_state_non_finite(ctl, xd, arg, value):
    with raises(obdsmc.NonFiniteError, rf"(?i)^{arg}: entry \(1, 0\) is (nan|inf)"):
        obdsmc.simulate(ctl, xd, **{arg: [0.0, value]})


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("arg", ["disturbance", "noise"])
@pytest.mark.parametrize("length", [N - 1, N + 1, 0])
def test_signal_wrong_length(ctl, xd, arg, length):
    with raises(obdsmc.ShapeError, rf"^{arg}: must have one value per sample \({N}\), got shape \({length},\)"):
        obdsmc.simulate(ctl, xd, **{arg: np.zeros(length)})


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("arg", ["disturbance", "noise"])
def test_signal_as_a_column_is_rejected(ctl, xd, arg):
    with raises(obdsmc.ShapeError, rf"^{arg}: must have one value per sample"):
        obdsmc.simulate(ctl, xd, **{arg: np.zeros((N, 1))})


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("arg", ["disturbance", "noise"])
@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_signal_non_finite_names_the_sample(ctl, xd, arg, value):
    sig = np.zeros(N)
    sig[5] = value
    with raises(obdsmc.NonFiniteError, rf"(?i)^{arg}: entry \(5, 0\) is -?(nan|inf)"):
        obdsmc.simulate(ctl, xd, **{arg: sig})


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("arg", ["disturbance", "noise"])
@pytest.mark.parametrize("level", [-0.1, -1, -1e-300])
def test_negative_noise_level(ctl, xd, arg, level):
    with raises(obdsmc.ParameterError, rf"^{arg}: a noise level must be non-negative"):
        obdsmc.simulate(ctl, xd, **{arg: level})


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("arg", ["disturbance", "noise"])
@pytest.mark.parametrize("level,match", [(np.nan, "must be finite"), (np.inf, "must be finite"),
                                         (True, "must be a real number"), ("0.1", "must be a real number")])
def test_bad_noise_level(ctl, xd, arg, level, match):
    with raises(obdsmc.ParameterError, rf"^{arg}: {match}"):
        obdsmc.simulate(ctl, xd, **{arg: level})


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_signal_not_numbers(ctl, xd):
    with raises(obdsmc.ShapeError, r"^disturbance: must hold real numbers"):
        obdsmc.simulate(ctl, xd, disturbance=["a"] * N)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("u_max", [0, 0.0, -1.0, -1e-300])
def test_u_max_must_be_positive(ctl, xd, u_max):
    with raises(obdsmc.ParameterError, r"^u_max: the actuator limit must be positive"):
        obdsmc.simulate(ctl, xd, u_max=u_max)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("u_max,match", [(np.nan, "must be finite"), ("1", "must be a real number")])
def test_u_max_must_be_a_finite_number(ctl, xd, u_max, match):
    with raises(obdsmc.ParameterError, rf"^u_max: {match}"):
        obdsmc.simulate(ctl, xd, u_max=u_max)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("bound", [0, -1.0])
def test_divergence_bound_must_be_positive(ctl, xd, bound):
    with raises(obdsmc.ParameterError, r"^divergence_bound: must be positive"):
        obdsmc.simulate(ctl, xd, divergence_bound=bound)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("plant", ["beam", (np.eye(2), np.ones(2), np.ones(2)), np.eye(2), 0])
def test_plant_must_be_a_model(ctl, xd, plant):
    with raises(obdsmc.ParameterError, r"^plant: must be an obdsmc.Model, got "):
        obdsmc.simulate(ctl, xd, plant=plant)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_controller_must_be_a_controller(xd):
    with raises(obdsmc.ParameterError, r"^controller: must be an obdsmc.Controller, got str"):
        obdsmc.simulate("controller", xd)
    with raises(obdsmc.ParameterError, r"^controller: must be an obdsmc.Controller, got Model"):
        obdsmc.simulate(models.reduced_beam(), xd)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("seed", [-1, 2**64, 2**70, 1.5, 2.0, True, False, None, "1", np.float64(3.0),
                                  np.int64(-5)])
def test_bad_seed(ctl, xd, seed):
    with raises(obdsmc.ParameterError, r"^seed: must be an integer in \[0, 2\*\*64\)"):
        obdsmc.simulate(ctl, xd, noise=0.1, seed=seed)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("seed", [0, 2**64 - 1, np.uint64(2**64 - 1), np.int32(7)])
def test_good_seeds(ctl, xd, seed):
    assert not obdsmc.simulate(ctl, xd, noise=0.1, seed=seed).diverged


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_diverging_run_is_flagged_not_raised(xd):
    m = obdsmc.Model([[1.0, 0.1], [0.0, 1.0]], [0.0, 0.1], [1.0, 0.0], 0.1)
    ctl = obdsmc.Controller(m, [1.0, 1.0], [0.0, 0.0], 0.0, 1.0)
    plant = obdsmc.Model([[5.0, 0.0], [0.0, 5.0]], [0.0, 0.1], [1.0, 0.0], 0.1)
    tr = obdsmc.simulate(ctl, xd, plant=plant, x0=[1.0, 1.0], divergence_bound=100.0)
    assert tr.diverged and tr.diverged_at == 2  # x(3) = 125 x(0)
    assert tr.x.shape == (2, 2) and np.all(np.isfinite(tr.x))


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("phi", [0, 0.0, -1.0, -1e-300])
def test_controller_phi_must_be_positive(phi):
    with raises(obdsmc.ParameterError, r"^phi: the boundary-layer thickness must be positive"):
        obdsmc.Controller(models.reduced_beam(), [1.0, 2.0], [0.3, 0.4], 0.25, phi)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("K", [-0.1, -1e-300, -5])
def test_controller_k_must_be_non_negative(K):
    with raises(obdsmc.ParameterError, r"^K: the sliding gain must be non-negative"):
        obdsmc.Controller(models.reduced_beam(), [1.0, 2.0], [0.3, 0.4], K, 1.0)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("arg,K,phi,match", [("K", np.inf, 1.0, "the sliding gain must be non-negative and finite, got inf"),
                                             ("K", np.nan, 1.0, "the sliding gain must be non-negative and finite, got NaN"),
                                             ("phi", 0.1, np.nan, "the boundary-layer thickness must be positive, got NaN"),
                                             ("K", "0.1", 1.0, "must be a real number"),
                                             ("phi", 0.1, None, "must be a real number")])
def test_controller_scalars_must_be_finite_numbers(arg, K, phi, match):
    with raises(obdsmc.ParameterError, rf"^{arg}: {match}"):
        obdsmc.Controller(models.reduced_beam(), [1.0, 2.0], [0.3, 0.4], K, phi)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("G", [[1.0, -100.0], [0.0, 0.0], [3.0, -300.0]])
def test_controller_g_b_zero(G):
    # reduced_beam: B = [0.02, 0.0002], so G = [1, -100] gives G B = 0.
    with raises(obdsmc.SurfaceError, r"^sliding surface G: G B = .* is zero to working precision"):
        obdsmc.Controller(models.reduced_beam(), G, [0.3, 0.4], 0.25, 1.0)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("arg,G,H", [("G", [1.0, 2.0, 3.0], [0.3, 0.4]), ("G", [1.0], [0.3, 0.4]),
                                     ("H", [1.0, 2.0], [0.3]), ("H", [1.0, 2.0], np.zeros(3))])
def test_controller_vector_lengths(arg, G, H):
    with raises(obdsmc.ShapeError, rf"^{arg}: must be a vector of length 2"):
        obdsmc.Controller(models.reduced_beam(), G, H, 0.25, 1.0)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("arg,G,H", [("G", [np.nan, 2.0], [0.3, 0.4]), ("H", [1.0, 2.0], [0.3, np.inf])])
def test_controller_vectors_non_finite(arg, G, H):
    with raises(obdsmc.NonFiniteError, rf"(?i)^{arg}: entry \(\d, 0\) is (nan|inf)"):
        obdsmc.Controller(models.reduced_beam(), G, H, 0.25, 1.0)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_controller_model_must_be_a_model():
    with raises(obdsmc.ParameterError, r"^model: must be an obdsmc.Model, got tuple"):
        obdsmc.Controller((np.eye(2), [1.0, 1.0], [1.0, 0.0]), [1.0, 2.0], [0.3, 0.4], 0.25, 1.0)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_controller_accepts_row_and_column_vectors():
    ctl = obdsmc.Controller(models.reduced_beam(), [[1.0, 2.0]], [[0.3], [0.4]], 0, 1)
    assert ctl.G.shape == (2,) and ctl.H.shape == (2,) and ctl.gamma == 1.0


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("m,p", [(1, 2), (2, 1), (2, 2), (3, 2)])
def test_controller_names_the_shapes_of_g_and_h_for_m_and_p(m, p):
    mdl, G, H = _two_by_two(m, p)
    ctl = obdsmc.Controller(mdl, G, H, 0.25, 1.0)
    assert np.shape(ctl.G) == ((m, 4) if m > 1 else (4,)) and np.shape(ctl.H) == ((4, p) if p > 1 else (4,))
    if p > 1:
        with raises(obdsmc.ShapeError, rf"^H: must have shape \(n, p\) = \(4, {p}\) \(one column per output\), got "
                    rf"\({p}, 4\); H.T has that shape"):
            obdsmc.Controller(mdl, G, H.T, 0.25, 1.0)
        with raises(obdsmc.ShapeError, rf"^H: must have shape \(n, p\) = \(4, {p}\) .*got \(4,\)"):
            obdsmc.Controller(mdl, G, H[:, 0], 0.25, 1.0)
    else:
        with raises(obdsmc.ShapeError, r"^H: must have shape \(n, p\) = \(4, 1\) \(one column per output; a vector "
                    r"of length 4 for one output\), got \(4, 2\)"):
            obdsmc.Controller(mdl, G, np.column_stack([H, H]), 0.25, 1.0)
    if m > 1:
        with raises(obdsmc.ShapeError, rf"^G: must have shape \(m, n\) = \({m}, 4\) \(one row per input\), got "
                    rf"\(4, {m}\); G.T has that shape"):
            obdsmc.Controller(mdl, G.T, H, 0.25, 1.0)
    else:
        with raises(obdsmc.ShapeError, r"^G: must have shape \(m, n\) = \(1, 4\) \(one row per input; a vector of "
                    r"length 4 for one input\), got \(2, 4\)"):
            obdsmc.Controller(mdl, np.vstack([G, G]), H, 0.25, 1.0)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_controller_per_input_gains_are_named_as_given():
    mdl, G, H = _two_by_two(2, 2)
    with raises(obdsmc.ParameterError, r"^K: the sliding gain must be non-negative"):  # one number: every input's
        obdsmc.Controller(mdl, G, H, -1.0, 1.0)
    with raises(obdsmc.ParameterError, r"^K\[1\]: the sliding gain must be non-negative and finite, got NaN"):
        obdsmc.Controller(mdl, G, H, [0.1, np.nan], 1.0)
    with raises(obdsmc.ParameterError, r"^phi: the boundary-layer thickness must be positive"):
        obdsmc.Controller(mdl, G, H, 0.1, 0.0)
    with raises(obdsmc.ShapeError, r"^phi: must be a number or have one value per input \(m = 2\), got shape \(2, 1\)"):
        obdsmc.Controller(mdl, G, H, 0.1, [[1.0], [1.0]])
    ctl = obdsmc.Controller(mdl, G, H, 0.25, [1.0, 0.5])
    np.testing.assert_array_equal(ctl.K, [0.25, 0.25])
    np.testing.assert_array_equal(ctl.gamma, [0.75, 0.5])
    one, g1, h1 = _two_by_two(1, 2)
    c1 = obdsmc.Controller(one, g1, h1, [0.25], np.array([1.0]))
    assert c1.K == 0.25 and c1.phi == 1.0 and isinstance(c1.gamma, float)
    with raises(obdsmc.ShapeError, r"^K: must be a number or have one value per input \(m = 1\), got shape \(2,\)"):
        obdsmc.Controller(one, g1, h1, [0.25, 0.5], 1.0)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("args,arg,match", [
    ((-0.1, 0.02, 1.0), "disturbance_bound", "must be non-negative"),
    ((0.1, 0.0, 1.0), "Ts", "the sampling period must be positive"),
    ((0.1, -0.02, 1.0), "Ts", "the sampling period must be positive"),
    ((0.1, 0.02, 0.0), "epsilon", "must be positive"),
    ((0.1, 0.02, -1.0), "epsilon", "must be positive"),
    ((np.nan, 0.02, 1.0), "disturbance_bound", "must be finite"),
    ((0.1, np.inf, 1.0), "Ts", "must be finite"),
    ((0.1, 0.02, "1"), "epsilon", "must be a real number"),
])
def test_sliding_gains_bad_arguments(args, arg, match):
    with raises(obdsmc.ParameterError, rf"^{arg}: {match}"):
        obdsmc.sliding_gains(*args)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_sliding_gains_underflow_to_zero_phi_is_an_error():
    """The docstring promises a ParameterError for ``phi = 0``; with a zero bound and a tiny ``Ts epsilon`` the
    product underflows and ``(0.0, 0.0)`` is returned instead (a boundary layer of zero, which Controller then
    refuses)."""
    with raises(obdsmc.ParameterError, r"^(phi|Ts|epsilon): "):
        obdsmc.sliding_gains(0.0, 1e-300, 1e-300)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("steps", [0, -1, 2.0, True, None, "10"])
def test_xd_lqr_steps(steps):
    with raises(obdsmc.ParameterError, r"^steps: must be a positive integer"):
        obdsmc.xd_lqr(models.reduced_beam(), steps)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_xd_lqr_model():
    with raises(obdsmc.ParameterError, r"^model: must be an obdsmc.Model, got ndarray"):
        obdsmc.xd_lqr(np.eye(2), 10)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("kw,arg,match", [
    (dict(settling_time=0.0), "settling_time", "must be positive"),
    (dict(settling_time=-1.0), "settling_time", "must be positive"),
    (dict(settling_time=np.nan), "settling_time", "must be finite"),
    (dict(settling_time=0.001), "settling_time", r"0.001 s is not reached by any output weight rho"),
    (dict(rho=0.0), "rho", "must be positive"),
    (dict(rho=-1.0), "rho", "must be positive"),
    (dict(rho=np.inf), "rho", "must be finite"),
    (dict(r=np.nan), "r", "must be finite"),
    (dict(r="1"), "r", "must be a real number"),
])
def test_xd_lqr_bad_options(kw, arg, match):
    with raises(obdsmc.ParameterError, rf"^{arg}: {match}"):
        obdsmc.xd_lqr(models.reduced_beam(), 10, **kw)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("A,B,C,exc,match", [
    (np.ones((2, 3)), [1, 1], [1, 1], obdsmc.ShapeError, r"^A: must be square and non-empty, got shape \(2, 3\)"),
    (np.ones((0, 0)), [], [], obdsmc.ShapeError, r"^A: must be square and non-empty, got shape \(0, 0\)"),
    (np.ones(2), [1, 1], [1, 1], obdsmc.ShapeError, r"^A: must be a 2-D array"),
    (np.eye(2), [1, 1, 1], [1, 1], obdsmc.ShapeError, r"^B: must be a vector of length 2, got shape \(3,\)"),
    (np.eye(2), [1, 1], [1], obdsmc.ShapeError, r"^C: must be a vector of length 2, got shape \(1,\)"),
    # (2, 2) B and C are two inputs and two outputs; shapes that fit no (n, m) / (p, n) are refused
    (np.eye(2), np.ones((3, 2)), [1, 1], obdsmc.ShapeError, r"^B: must have shape \(n, m\) with n = 2"),
    (np.eye(2), [1, 1], np.ones((2, 3)), obdsmc.ShapeError, r"^C: must have shape \(p, n\) with n = 2 .*no D"),
    (np.eye(2), np.ones((1, 2)), [1, 1], obdsmc.ShapeError, r"^B: must have shape \(n, m\) with n = 2"),
    ([[1, 2], [3]], [1, 1], [1, 1], obdsmc.ShapeError, r"^A: cannot be read as an array"),
    ([[1.0, np.nan], [0, 1]], [1, 1], [1, 1], obdsmc.NonFiniteError, r"(?i)^A: entry \(0, 1\) is nan"),
    (np.eye(2), [1, np.inf], [1, 1], obdsmc.NonFiniteError, r"(?i)^B: entry \(1, 0\) is inf"),
    (np.eye(2), [1, 1], [np.nan, 1], obdsmc.NonFiniteError, r"(?i)^C: entry \(0, 0\) is nan"),
    (1j * np.eye(2), [1, 1], [1, 1], obdsmc.ObdsmcError, r"^A: must be real"),
])
def test_model_bad_matrices(A, B, C, exc, match):
    with raises(exc, match):
        obdsmc.Model(A, B, C, 0.1)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
@pytest.mark.parametrize("Ts,match", [(0, "the sampling period must be positive"),
                                      (-0.1, "the sampling period must be positive"),
                                      (np.nan, "must be finite"), ("0.1", "must be a real number")])
def test_model_bad_sampling_period(Ts, match):
    with raises(obdsmc.ParameterError, rf"^Ts: {match}"):
        obdsmc.Model(np.eye(2), [1, 1], [1, 0], Ts)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_model_accepts_column_and_row_vectors():
    m = obdsmc.Model([[1, 0], [0, 1]], [[1], [2]], [[1, 0]], 0.5)
    assert m.n == 2 and m.B.shape == (2,) and m.C.shape == (2,) and m.A.dtype == np.float64


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_model_factories_bad_arguments():
    with raises(obdsmc.ParameterError, r"^printed: "):
        models.flexible_beam(0.01, printed=True)
    with raises(obdsmc.ParameterError, r"^printed: "):
        models.flexible_beam(printed=True, damping="physical")
    with raises(obdsmc.ParameterError, r"^damping: must be 'printed' or 'physical'"):
        models.flexible_beam(damping="none")
    with raises(obdsmc.ParameterError, r"^Ts: "):
        models.reduced_beam(0.01)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_initial_plant_state_beyond_the_bound_is_flagged_at_sample_0(ctl, xd):
    tr = obdsmc.simulate(ctl, xd, x0=np.full(2, 1e7))
    assert tr.diverged and tr.diverged_at == 0 and tr.u.shape == (0,)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_sliding_gains_that_underflow_are_refused():
    with raises(obdsmc.ParameterError, r"^epsilon: K = 0.0 and phi = 0.0 are not usable"):
        obdsmc.sliding_gains(0.0, 1e-300, 1e-300)
    with raises(obdsmc.ParameterError, r"^epsilon: .* not usable"):
        obdsmc.sliding_gains(1e308, 1e308, 1e308)


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_plant_with_another_sampling_period_is_refused(ctl, xd):
    m = ctl.model
    other = obdsmc.Model(m.A, m.B, m.C, 2 * m.Ts)
    with raises(obdsmc.ParameterError, r"^plant: its sampling period"):
        obdsmc.simulate(ctl, xd, plant=other)


# --- several inputs and outputs -------------------------------------------------------------------------------------

@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_bad_multi_input_arguments_are_named():
    rng = np.random.default_rng(2)
    A, B, C, G, H = random_loop(rng, 4, 2, 2)
    mdl = obdsmc.Model(A, *user_shapes(B, C), 0.05)
    with pytest.raises(obdsmc.ShapeError, match=r"^G: must have shape \(m, n\) = \(2, 4\)"):
        obdsmc.Controller(mdl, G[:1], H, 0.1, 1.0)
    with pytest.raises(obdsmc.ShapeError, match=r"^H: must have shape \(n, p\) = \(4, 2\)"):
        obdsmc.Controller(mdl, G, H[:, :1], 0.1, 1.0)
    with pytest.raises(obdsmc.ShapeError, match=r"^K: must be a number or have one value per input \(m = 2\)"):
        obdsmc.Controller(mdl, G, H, [0.1, 0.2, 0.3], 1.0)
    with pytest.raises(obdsmc.ParameterError, match=r"^phi\[1\]: the boundary-layer thickness must be positive"):
        obdsmc.Controller(mdl, G, H, 0.1, [1.0, 0.0])
    singular = np.vstack([G[0], 2 * G[0]])
    with pytest.raises(obdsmc.SurfaceError, match=r"G B \(2x2\) is singular to working precision: its smallest "
                                                  r"singular value is .*cond\(G B\)"):
        obdsmc.Controller(mdl, singular, H, 0.1, 1.0)
    ctl = obdsmc.Controller(mdl, G, H, 0.1, 1.0)
    xd = np.zeros((11, 4))
    with pytest.raises(obdsmc.ShapeError, match=r"^disturbance: must have one row of 2 values .*\(10, 2\)"):
        obdsmc.simulate(ctl, xd, disturbance=np.zeros(10))
    with pytest.raises(obdsmc.ShapeError, match=r"^u_max: must be a number or have one value per input"):
        obdsmc.simulate(ctl, xd, u_max=[1.0, 2.0, 3.0])
    with pytest.raises(obdsmc.ParameterError, match=r"^u_max\[1\]: the actuator limit must be positive"):
        obdsmc.simulate(ctl, xd, u_max=[1.0, -2.0])
    one_input = obdsmc.Model(A, B[:, 0], C, mdl.Ts)
    with pytest.raises(obdsmc.ShapeError, match=r"plant B: has 1 inputs \(columns\); the design model's B has 2"):
        obdsmc.simulate(ctl, xd, plant=one_input)
    # Q axes design (m, n) surfaces now (tests/sweeps/test_sweep.py); a weight of the wrong order is named.
    with pytest.raises(obdsmc.ObdsmcError, match=r"grid\['Q'\]"):
        obdsmc.sweep(ctl, xd, grid={"Q": [np.eye(3)]})
    with pytest.raises(obdsmc.ShapeError, match=r"^grid\['G'\]: must have shape \(M, 2, 4\)"):
        obdsmc.sweep(ctl, xd, grid={"G": G})
    with pytest.raises(obdsmc.ShapeError, match=r"^C: must have shape \(p, n\) with n = 4 .*strictly proper"):
        obdsmc.Model(A, B, np.ones((2, 3)), 0.1)
