"""The plants of ``obdsmc.models``: the reduced beam of Section 4.3.3 and the quadruple-tank process (Johansson
2000), checked against the numbers they print."""

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

import obdsmc
from obdsmc import models, ParameterError

from independent import eig_aeq


def _zeros(Ac, Bc, C):
    """Invariant zeros of (Ac, Bc, C, 0): the finite generalised eigenvalues of the Rosenbrock pencil."""
    n, m = Bc.shape
    p = C.shape[0]
    M = np.block([[Ac, Bc], [C, np.zeros((p, m))]])
    N = np.block([[np.eye(n), np.zeros((n, m))], [np.zeros((p, n)), np.zeros((p, m))]])
    z = scipy.linalg.eigvals(M, N)
    return np.sort(z[np.isfinite(z)].real)


@pytest.mark.parametrize(("point", "printed_T"), [("minimum-phase", (62, 90, 23, 30)),
                                                    ("non-minimum-phase", (63, 91, 39, 56))])
def test_time_constants_are_the_papers(point, printed_T):
    Ac, Bc, C = models.quadruple_tank_continuous(point)
    assert Ac.shape == (4, 4) and Bc.shape == (4, 2) and C.shape == (2, 4)
    # The paper prints the time constants in whole seconds, not always rounded to nearest (62.7 s and 23.9 s
    # print as 62 and 23, 29.99 s as 30): each within a second of the printed value.
    T = -1.0 / np.diag(Ac)
    assert np.all(np.abs(T - printed_T) < 1.0), T


def test_zero_moves_into_the_right_half_plane_at_p_plus():
    # Johansson: sum of gammas in (1, 2) -> minimum phase; in (0, 1) -> a zero in the right half plane.
    zm = _zeros(*models.quadruple_tank_continuous("minimum-phase"))
    zp = _zeros(*models.quadruple_tank_continuous("non-minimum-phase"))
    assert len(zm) == len(zp) == 2
    assert np.all(zm < 0)
    assert zp.max() > 0


def test_steady_state_gain_matches_the_formula():
    # G(0) = -C A^-1 B against the paper's closed form: diagonal g_i k_i T_i kc / A_i,
    # off-diagonal (1-g2) k2 T1 kc / A1 and (1-g1) k1 T2 kc / A2.
    p = models.QUADRUPLE_TANK
    op = p["minimum-phase"]
    Ac, Bc, C = models.quadruple_tank_continuous()
    T = -1.0 / np.diag(Ac)
    g1, g2 = op["gamma"]
    k1, k2 = op["k"]
    A1, A2 = p["A"][0], p["A"][1]
    kc = p["kc"]
    expected = np.array([[g1 * k1 * T[0] * kc / A1, (1 - g2) * k2 * T[0] * kc / A1],
                         [(1 - g1) * k1 * T[1] * kc / A2, g2 * k2 * T[1] * kc / A2]])
    np.testing.assert_allclose(-C @ np.linalg.solve(Ac, Bc), expected, rtol=1e-12)
    # and the same through scipy's state-space -> transfer-function route
    num, den = scipy.signal.ss2tf(Ac, Bc, C, np.zeros((2, 2)), input=0)
    np.testing.assert_allclose(num[:, -1] / den[-1], expected[:, 0], rtol=1e-9)


def test_bad_operating_point():
    with pytest.raises(ParameterError, match="operating_point"):
        models.quadruple_tank_continuous("P-")  # type: ignore[arg-type]


# --- the numbers the thesis prints ----------------------------------------------------------------------------------

def test_section_4_3_3_reduced_model_eigenvalue():
    P2, G2, _ = models.reduced_beam_matrices()
    G = obdsmc.lqsmc(P2, G2, np.diag([5.0, 100.0]))
    ev = eig_aeq(P2, G2, G, 0.25, 1.0)
    np.testing.assert_array_equal(np.sort(ev.real).round(4), [0.75, 0.9144])
