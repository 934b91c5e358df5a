"""Every number the thesis prints for the design routines, to the precision it prints."""

import numpy as np
import pytest

import obdsmc
from obdsmc import models


def eig_aeq(A, B, G, K, phi):
    return np.sort_complex(np.linalg.eigvals(obdsmc.equivalent_matrix(A, B, G, 1 - K / phi)))


def test_section_3_5_1_place_g_example(thesis_pair):
    A, B = thesis_pair
    G = obdsmc.place_g(A, B, [0.1, 0.8])
    np.testing.assert_array_equal(G.round(4), [3.4200, 0.9950, -1.4700])
    np.testing.assert_array_equal(eig_aeq(A, B, G, 0.25, 1.0).real.round(4), [0.1, 0.75, 0.8])


def test_section_3_5_2_lqsmc_example(thesis_pair):
    A, B = thesis_pair
    G = obdsmc.lqsmc(A, B, np.diag([1.0, 10.0, 100.0]))
    np.testing.assert_array_equal(G.round(4), [2.3035, 0.6859, -0.8917])
    ev = eig_aeq(A, B, G, 0.25, 1.0)
    assert np.all(ev.imag == 0)
    np.testing.assert_array_equal(ev.real.round(4), [-0.3846, 0.2081, 0.75])


def test_section_4_1_c2d_reproduces_printed_phi_and_gamma(beam_matrices):
    Phi, Gam, _ = beam_matrices
    diff = Phi - models.PRINTED_PHI
    # The transcription slip: printed 0.00005, exact 0.00046.
    assert Phi[1, 3] == pytest.approx(0.00046, abs=5e-6)
    diff[1, 3] = 0.0
    assert np.max(np.abs(diff)) < 1e-4
    assert np.max(np.abs(Gam - models.PRINTED_GAMMA)) < 1e-4


def test_section_4_1_printed_damping_sign_is_slightly_unstable():
    Ac, Bc, _ = models.flexible_beam_continuous()
    Phi, _ = obdsmc.c2d(Ac, Bc, 0.02)
    assert np.max(np.abs(np.linalg.eigvals(Phi))) == pytest.approx(1.0015, abs=1e-4)
    Ac, Bc, _ = models.flexible_beam_continuous(damping="physical")
    Phi, _ = obdsmc.c2d(Ac, Bc, 0.02)
    lam = np.linalg.eigvals(Phi)
    assert np.sort(np.abs(lam))[-1] == pytest.approx(1.0)  # the rigid-body pair at 1
    assert np.sort(np.abs(lam))[0] < 1.0


@pytest.mark.parametrize("which", ["c2d", "printed"])
def test_section_4_2_4_beam_q_identity_eigenvalues(beam_matrices, which):
    Phi, Gam = (beam_matrices[0], beam_matrices[1]) if which == "c2d" else (models.PRINTED_PHI, models.PRINTED_GAMMA)
    G = obdsmc.lqsmc(Phi, Gam, np.eye(4))
    ev = eig_aeq(Phi, Gam, G, 0.25, 1.0)
    # Printed: 0.448, 0.983 ± 0.0098i, 0.75
    real = ev[np.abs(ev.imag) < 1e-12].real
    cplx = ev[ev.imag > 1e-12]
    np.testing.assert_array_equal(np.sort(real).round(3), [0.448, 0.75])
    assert len(cplx) == 1
    assert round(cplx[0].real, 3) == 0.983
    assert round(cplx[0].imag, 4) == 0.0098


def test_section_4_2_3_manual_design(beam_matrices):
    Phi, Gam, _ = beam_matrices
    G = obdsmc.place_g(Phi, Gam, [0.5, 0.6, 0.7])
    ev = eig_aeq(Phi, Gam, G, 0.3, 1.0)
    # gamma = 0.7 coincides with a designed pole: a double eigenvalue, computed to ~sqrt(eps).
    np.testing.assert_allclose(np.sort(ev.real), [0.5, 0.6, 0.7, 0.7], atol=1e-6)
    r = obdsmc.design_report(Phi, Gam, G, K=0.3, phi=1.0)
    assert r.theorem1_holds and r.hypotheses_hold and r.condition1 and r.condition2


def test_section_4_3_3_reduced_model_eigenvalue():
    P2, G2, _ = models.reduced_beam_matrices()
    G = obdsmc.lqsmc(P2, G2, np.diag([5.0, 100.0]))
    ev = eig_aeq(P2, G2, G, 0.25, 1.0)
    np.testing.assert_array_equal(np.sort(ev.real).round(4), [0.75, 0.9144])


def test_section_4_2_1_and_4_3_1_observer_eigenvalues(beam_matrices):
    Phi, _, C = beam_matrices
    poles = [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j]
    H = obdsmc.observer_gain(Phi, C, poles)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Phi - np.outer(H, C))), np.sort_complex(poles),
                               atol=1e-9)
    P2, _, C2 = models.reduced_beam_matrices()
    H2 = obdsmc.observer_gain(P2, C2, [0.506 + 0.739j, 0.506 - 0.739j])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(P2 - np.outer(H2, C2))),
                               [0.506 - 0.739j, 0.506 + 0.739j], atol=1e-12)


def test_appendix_normalisation_g_t_equals_f_one(thesis_pair):
    A, B = thesis_pair
    cf = obdsmc.canonical_form(A, B)
    for G in (obdsmc.place_g(A, B, [0.1, 0.8]), obdsmc.lqsmc(A, B, np.diag([1.0, 10, 100]))):
        assert (G @ cf.T)[-1] == pytest.approx(1.0, abs=1e-12)
