"""The LTI utilities: ``ctrb`` and ``c2d`` against python-control and SciPy, and the beam's printed matrices."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as ssig

import obdsmc
from obdsmc import models

from independent import assert_rel_close, beam_arrays, ORDERS, random_system, SEEDS


# --- against independent implementations (NumPy, SciPy, python-control, the appendix transcribed) -------------------

@pytest.mark.parametrize("m", [1, 2, 3])
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", ORDERS)
def test_ctrb_matches_python_control(n, seed, m):
    A, B, _ = random_system(n, seed, m=m)
    got = obdsmc.ctrb(A, B)
    want = control.ctrb(A, np.reshape(B, (n, m)))
    assert got.shape == (n, n * m)
    # Column blocks are A^k B: compare each column relative to its own size (the blocks grow like ||A||^k).
    for j in range(n * m):
        assert np.linalg.norm(got[:, j] - want[:, j]) <= 1e-13 * np.linalg.norm(want[:, j]) * (1 + j // m)


def test_ctrb_of_1d_and_column_b_agree():
    A, B, _ = random_system(4, 0)
    np.testing.assert_array_equal(obdsmc.ctrb(A, B), obdsmc.ctrb(A, B.reshape(-1, 1)))


@pytest.mark.parametrize("Ts", [0.01, 0.1, 1.0])
@pytest.mark.parametrize("m", [1, 2])
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", ORDERS)
def test_c2d_matches_scipy_cont2discrete_and_expm(n, seed, m, Ts):
    rng = np.random.default_rng([7, n, seed, m])
    Ac = rng.standard_normal((n, n))
    Bc = rng.standard_normal((n, m))
    Bin = Bc[:, 0] if m == 1 else Bc
    A, B = obdsmc.c2d(Ac, Bin, Ts)
    assert A.shape == (n, n) and B.shape == Bin.shape  # 1-D in, 1-D out
    Ad, Bd, *_ = ssig.cont2discrete((Ac, Bc, np.zeros((1, n)), np.zeros((1, m))), Ts, method="zoh")
    # expm is well conditioned here (||Ac Ts|| <= ~3); allow for its normwise condition ~ ||Ac Ts||.
    kappa = max(1.0, np.linalg.norm(Ac, 2) * Ts)
    assert_rel_close(A, Ad, kappa, "c2d A vs cont2discrete")
    assert_rel_close(np.reshape(B, (n, m)), Bd, kappa, "c2d B vs cont2discrete")
    blk = np.zeros((n + m, n + m))
    blk[:n, :n] = Ac
    blk[:n, n:] = Bc
    E = sla.expm(blk * Ts)
    assert_rel_close(A, E[:n, :n], kappa, "c2d A vs expm")
    assert_rel_close(np.reshape(B, (n, m)), E[:n, n:], kappa, "c2d B vs expm")


@pytest.mark.parametrize("damping", ["printed", "physical"])
def test_c2d_of_flexible_beam_matches_scipy(damping):
    Ac, Bc, _ = models.flexible_beam_continuous(damping=damping)
    A, B = obdsmc.c2d(Ac, Bc, 0.02)
    Ad, Bd, *_ = ssig.cont2discrete((Ac, Bc.reshape(-1, 1), np.zeros((1, 4)), np.zeros((1, 1))), 0.02)
    assert_rel_close(A, Ad, 1.0, "beam Phi")
    assert_rel_close(B, Bd[:, 0], 1.0, "beam Gamma")


def test_c2d_of_flexible_beam_reproduces_printed_phi_and_gamma():
    A, B, _ = beam_arrays()
    # The printed digits (Section 4.1) within 1e-4, except the transcription slip at Phi[1, 3].
    mask = np.ones((4, 4), bool)
    mask[1, 3] = False
    assert np.max(np.abs(A - models.PRINTED_PHI)[mask]) < 1e-4
    assert np.max(np.abs(B - models.PRINTED_GAMMA)) < 1e-4
    assert A[1, 3] == pytest.approx(0.00046, abs=1e-5)


# --- the numbers the thesis prints ----------------------------------------------------------------------------------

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
