"""Batched designs: every row equals the single design, bit for bit, for one input and several (the route of
each row as the single call takes it); failed rows are reported, not hidden."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, strategies as st

import obdsmc

from independent import ADVERSARIAL_SETTINGS, graded_pair, random_pair, THESIS_A, THESIS_B




def test_lqsmc_batch_rows_equal_single_calls(beam_model):
    rng = np.random.default_rng(1)
    diag = 10 ** rng.uniform(-2, 4, size=(50, 4))
    G = obdsmc.lqsmc_batch(beam_model.A, beam_model.B, diagonals=diag)
    full = obdsmc.lqsmc_batch(beam_model.A, beam_model.B, diag[:, :, None] * np.eye(4))
    np.testing.assert_array_equal(G, full)
    for i in (0, 17, 49):
        np.testing.assert_array_equal(G[i], obdsmc.lqsmc(beam_model.A, beam_model.B, np.diag(diag[i])))


def test_place_g_batch_rows_equal_single_calls(beam_model):
    rng = np.random.default_rng(2)
    P = rng.uniform(-0.9, 0.9, size=(40, 3)).astype(complex)
    P[::4, 0] = 0.3 + 0.2j
    P[::4, 1] = 0.3 - 0.2j
    G = obdsmc.place_g_batch(beam_model.A, beam_model.B, P)
    for i in (0, 4, 39):
        np.testing.assert_array_equal(G[i], obdsmc.place_g(beam_model.A, beam_model.B, P[i]))


def test_failed_rows_are_named_and_spoil_nothing_else():
    Qs = [np.eye(3), np.diag([1.0, -1.0, 1.0]), np.diag([1.0, 10, 100])]
    with pytest.raises(obdsmc.BatchDesignError, match=r"^row 1 of 3 failed \(1 in all\): Q: must be positive semi"):
        obdsmc.lqsmc_batch(THESIS_A, THESIS_B, Qs)
    try:
        obdsmc.lqsmc_batch(THESIS_A, THESIS_B, Qs)
    except obdsmc.BatchDesignError as e:
        assert isinstance(e, ValueError)
        assert list(e.failed) == [1] and e.reasons[0] == "" and "positive semidefinite" in e.reasons[1]
        assert np.all(np.isnan(e.G[1])) and np.all(np.isfinite(e.G[[0, 2]]))
        np.testing.assert_array_equal(e.G[2], obdsmc.lqsmc(THESIS_A, THESIS_B, Qs[2]))
    G = obdsmc.lqsmc_batch(THESIS_A, THESIS_B, Qs, on_error="nan")
    assert np.all(np.isnan(G[1])) and G[2].round(4).tolist() == [2.3035, 0.6859, -0.8917]


def test_place_g_batch_lonely_complex_pole_row():
    P = np.array([[0.1, 0.8], [0.2 + 0.3j, 0.5]])
    with pytest.raises(obdsmc.BatchDesignError, match=r"^row 1 of 2 failed .*no conjugate"):
        obdsmc.place_g_batch(THESIS_A, THESIS_B, P)


def test_shared_errors_are_raised_once():
    with pytest.raises(obdsmc.NotControllableError):
        obdsmc.lqsmc_batch(np.diag([0.5, 0.9, 0.3]), [1.0, 0.0, 1.0], [np.eye(3)])
    with pytest.raises(obdsmc.ShapeError, match=r"^Qs: must be a stack of shape \(M, 3, 3\)"):
        obdsmc.lqsmc_batch(THESIS_A, THESIS_B, np.ones((2, 4)))
    with pytest.raises(obdsmc.ShapeError, match=r"^diagonals: must have shape \(M, 3\)"):
        obdsmc.lqsmc_batch(THESIS_A, THESIS_B, diagonals=np.ones((2, 4)))
    with pytest.raises(obdsmc.ShapeError, match=r"^poles: must be a 2-D array"):
        obdsmc.place_g_batch(THESIS_A, THESIS_B, [0.1, 0.8])
    with pytest.raises(obdsmc.ParameterError, match=r"^on_error: must be 'raise' or 'nan'"):
        obdsmc.lqsmc_batch(THESIS_A, THESIS_B, [np.eye(3)], on_error="ignore")


def test_thread_count_does_not_change_the_result(tmp_path):
    import subprocess
    import sys

    code = ("import numpy as np, obdsmc; m = obdsmc.models.flexible_beam(); "
            "d = 10 ** np.random.default_rng(3).uniform(-2, 4, size=(3000, 4)); "
            "np.save(r'%s', obdsmc.lqsmc_batch(m.A, m.B, diagonals=d))")
    out = {}
    for threads in ("1", "2"):
        path = tmp_path / f"g{threads}.npy"
        subprocess.run([sys.executable, "-c", code % path], check=True,
                       env={**__import__("os").environ, "RAYON_NUM_THREADS": threads})
        out[threads] = np.load(path)
    np.testing.assert_array_equal(out["1"], out["2"])


def test_batches_work_in_a_fork_started_worker():
    """Regression: a forked worker inherited rayon's global pool without its threads and waited forever; each
    batched call now runs on a pool of its own."""
    import concurrent.futures as cf
    import multiprocessing as mp

    A = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]])
    B = np.array([1.0, 2, 3])
    Qs = np.abs(np.random.default_rng(0).standard_normal((3000, 3))) + 0.1
    local = obdsmc.lqsmc_batch(A, B, diagonals=Qs)  # the parent's threads are running
    with cf.ProcessPoolExecutor(1, mp_context=mp.get_context("fork")) as ex:
        remote = ex.submit(obdsmc.lqsmc_batch, A, B, diagonals=Qs).result(timeout=120)
        poles = ex.submit(obdsmc.place_g_batch, A, B, [[0.1, 0.8]] * 3000).result(timeout=120)
    assert np.array_equal(remote, local) and poles.shape == (3000, 3)


def test_one_weight_matrix_is_not_read_as_diagonals():
    """Regression: an (n, n) weight passed as Qs used to come back as n surfaces, its rows read as diagonals. A
    shape that means two things is refused, and the message says how to pass either meaning."""
    Q = np.diag([1.0, 10, 100])
    with pytest.raises(obdsmc.ShapeError, match=r"^Qs: must be a stack .* got one 3x3 matrix; pass Qs=\[Q\]"):
        obdsmc.lqsmc_batch(THESIS_A, THESIS_B, Q)
    np.testing.assert_array_equal(obdsmc.lqsmc_batch(THESIS_A, THESIS_B, [Q])[0], obdsmc.lqsmc(THESIS_A, THESIS_B, Q))
    with warnings.catch_warnings():
        # Row 1, diag(0, 10, 0), leaves the sliding mode at -1 unseen by the cost (no stabilising solution in
        # exact arithmetic): the routes disagree, and the regular route warns (AccuracyWarning), rightly.
        warnings.simplefilter("ignore", obdsmc.AccuracyWarning)
        rows = obdsmc.lqsmc_batch(THESIS_A, THESIS_B, diagonals=Q, on_error="nan")  # three diagonal weights
    np.testing.assert_array_equal(rows[2], obdsmc.lqsmc(THESIS_A, THESIS_B, np.diag(Q[2])))
    with pytest.raises(obdsmc.ShapeError, match=r"^Qs, diagonals: give exactly one of them.*not both"):
        obdsmc.lqsmc_batch(THESIS_A, THESIS_B, [Q], diagonals=[[1.0, 1, 1]])
    with pytest.raises(obdsmc.ShapeError, match=r"^Qs, diagonals: give exactly one of them"):
        obdsmc.lqsmc_batch(THESIS_A, THESIS_B)
    with pytest.raises(obdsmc.ShapeError, match=r"^diagonals: .*full weight matrices go in Qs"):
        obdsmc.lqsmc_batch(THESIS_A, THESIS_B, diagonals=[Q])


# --- adversarial numerics -------------------------------------------------------------------------------------------

@pytest.mark.adversarial
@ADVERSARIAL_SETTINGS
@given(st.integers(1, 30), st.integers(0, 2**32 - 1))
def test_lqsmc_batch_full_matrices_and_diagonals_agree(M, seed):
    d = 10 ** np.random.default_rng(seed).uniform(-2, 4, size=(M, 3))
    full = obdsmc.lqsmc_batch(THESIS_A, THESIS_B, d[:, :, None] * np.eye(3))
    np.testing.assert_array_equal(full, obdsmc.lqsmc_batch(THESIS_A, THESIS_B, diagonals=d))
    if M == 3:
        with pytest.raises(obdsmc.ShapeError, match="pass Qs=\\[Q\\]"):
            obdsmc.lqsmc_batch(THESIS_A, THESIS_B, d)


# --- several inputs -------------------------------------------------------------------------------------------------

def test_multi_input_batches_equal_single_designs():
    rng = np.random.default_rng(5)
    A, B = random_pair(rng, 5, 2)
    diags = 10.0 ** rng.uniform(-1, 1, (4, 5))
    G = obdsmc.lqsmc_batch(A, B, diagonals=diags)
    assert G.shape == (4, 2, 5)
    for i in range(4):
        np.testing.assert_array_equal(G[i], obdsmc.lqsmc(A, B, np.diag(diags[i])))
    P = np.array([[0.1, 0.2, 0.3], [0.1 + 0.2j, 0.1 - 0.2j, 0.5]])
    Gp = obdsmc.place_g_batch(A, B, P)
    assert Gp.shape == (2, 2, 5)
    for i in range(2):
        np.testing.assert_array_equal(Gp[i], obdsmc.place_g(A, B, P[i]))
    with pytest.raises(obdsmc.BatchDesignError, match="row 1"):
        obdsmc.place_g_batch(A, B, [[0.1, 0.2, 0.3], [0.1, 0.2, 0.3 + 1j]])


@pytest.mark.parametrize("seed", range(4))
def test_auto_rows_of_a_batch_equal_the_single_auto_design_bit_for_bit(seed):
    # Weights over six decades on graded single-input plants: rows take different routes (the canonical one
    # where its estimate is small, the regular one where it is smaller), each as the single call does.
    rng = np.random.default_rng(300 + seed)
    A, B = graded_pair(rng, int(rng.integers(3, 8)))
    n = A.shape[0]
    diags = 10.0 ** rng.uniform(-2, 4, (24, n))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", obdsmc.AccuracyWarning)
        G = obdsmc.lqsmc_batch(A, B, diagonals=diags, on_error="nan")
        for i in range(len(diags)):
            if np.all(np.isfinite(G[i])):
                np.testing.assert_array_equal(G[i], obdsmc.lqsmc(A, B, np.diag(diags[i])))
        P = np.sort(rng.uniform(-0.9, 0.9, (24, n - 1)), axis=1).astype(complex)
        Gp = obdsmc.place_g_batch(A, B, P, on_error="nan")
        for i in range(len(P)):
            if np.all(np.isfinite(Gp[i])):
                np.testing.assert_array_equal(Gp[i], obdsmc.place_g(A, B, P[i]))
        # and the auto surface is one of the two routes' surfaces, bit for bit
        for i in range(0, len(diags), 6):
            ga = obdsmc.lqsmc(A, B, np.diag(diags[i]))
            routes = []
            for method in ("canonical", "regular"):
                try:
                    routes.append(obdsmc.lqsmc(A, B, np.diag(diags[i]), method=method))
                except obdsmc.ObdsmcError:
                    pass
            assert any(np.array_equal(ga, g) for g in routes)
