"""The multi-input example of the main job (the quadruple tank, obdsmc.reproduce_mimo), checked against
computations that do not use its code: SciPy's zero-order hold and pole placement, a NumPy loop, and the loop
matrix's spectrum without delay (eig(A_eq) ∪ eig(A - H C))."""

import csv

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

import obdsmc
from obdsmc import models
from obdsmc import reproduce_mimo as rm


@pytest.fixture(scope="module")
def tank_designs():
    return rm.quadruple_tank_designs()


def test_model_is_the_zero_order_hold_of_the_paper_plant(tank_designs):
    m, _ = tank_designs
    Ac, Bc, C = models.quadruple_tank_continuous()
    A, B, *_ = scipy.signal.cont2discrete((Ac, Bc, C, np.zeros((2, 2))), rm.TS, method="zoh")
    np.testing.assert_allclose(m.A, A, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(m.B2, B, rtol=1e-12, atol=1e-15)
    assert (m.n, m.m, m.p) == (4, 2, 2)


def test_designs_place_what_they_promise(tank_designs):
    m, ctls = tank_designs
    for c in ctls.values():
        G = np.asarray(c.G)
        assert G.shape == (2, 4)
        np.testing.assert_allclose(G @ m.B2, np.eye(2), atol=1e-12)
        # The observer: eig(A - H C) at the chosen poles (and H is (4, 2)).
        H = np.asarray(c.H)
        assert H.shape == (4, 2)
        np.testing.assert_allclose(np.sort(np.linalg.eigvals(m.A - H @ m.C2).real), np.sort(rm.OBSERVER_POLES),
                                   atol=1e-9)
    G = np.asarray(ctls[next(iter(ctls))].G)
    # place_g: the sliding motion A_s = A - B (G B)^-1 G A has m = 2 zeros and the two chosen poles.
    As = m.A - m.B2 @ np.linalg.solve(G @ m.B2, G @ m.A)
    ev = sorted(np.linalg.eigvals(As), key=abs)
    np.testing.assert_allclose(np.abs(ev[:2]), 0, atol=1e-9)
    np.testing.assert_allclose(np.sort(np.real(ev[2:])), np.sort(rm.SLIDING_POLES), atol=1e-9)


def test_lqsmc_surface_is_optimal_against_nearby_surfaces(tank_designs):
    """No nearby surface with G B = I has a lower sliding-mode cost tr(P) (P from a Lyapunov equation on ker G)."""
    m, ctls = tank_designs
    G = np.asarray(ctls[list(ctls)[1]].G)
    B = m.B2
    N = scipy.linalg.null_space(B.T)  # basis of the sliding states: x = N z (orthogonal to range B)

    def cost(Gs):
        As = m.A - B @ np.linalg.solve(Gs @ B, Gs @ m.A)
        # The sliding motion on ker Gs: x(k+1) = As x(k), starting from x0 = (I - B (Gs B)^-1 Gs) N z0.
        P0 = np.eye(4) - B @ np.linalg.solve(Gs @ B, Gs)
        if max(abs(np.linalg.eigvals(As))) >= 1:
            return np.inf
        X = scipy.linalg.solve_discrete_lyapunov(As.T, rm.LQ_WEIGHT)
        return float(np.trace((P0 @ N).T @ X @ (P0 @ N)))

    j0 = cost(G)
    rng = np.random.default_rng(0)
    for _ in range(40):
        D = rng.standard_normal((2, 4)) * 1e-3 * np.max(np.abs(G))
        D -= (D @ B) @ np.linalg.solve(B.T @ B, B.T)  # keep G B = I
        assert cost(G + D) >= j0 * (1 - 1e-12)


def numpy_loop(A, B, C, G, H, K, phi, xd, x0, d=0, d_in=0, d_c=0):
    N = xd.shape[0] - 1
    x, xh = np.array(x0, float), np.zeros(A.shape[0])
    us, ys = [], []

    def u_at(i):
        return us[i] if i >= 0 else np.zeros(B.shape[1])

    for k in range(N):
        y = C @ x
        if k >= 1:
            j = k - 1 - d
            xh = (A - H @ C) @ xh + B @ u_at(j - d_c) + H @ (ys[j] if j >= 0 else np.zeros(C.shape[0]))
        s = G @ (xd[k] - xh)
        u = np.linalg.solve(G @ B, G @ ((np.eye(4) - A) @ xh + xd[k + 1] - xd[k]) + K * np.clip(s / phi, -1, 1))
        us.append(u)
        ys.append(y)
        x = A @ x + B @ u_at(k - d_in - d_c)
    return np.array(ys)


@pytest.mark.parametrize("kw", [{}, {"d": 1}, {"d_in": 1}, {"d_c": 1}])
def test_runs_match_a_numpy_loop(tank_designs, kw):
    m, ctls = tank_designs
    xd = rm.step_xd(m, 0, steps=150)
    x0 = [0.0, 0.0, rm.X0_UPPER, rm.X0_UPPER]
    names = {"d": "observer_delay", "d_in": "input_delay", "d_c": "computation_delay"}
    for c in ctls.values():
        t = obdsmc.simulate(c, xd, x0=x0, **{names[k]: v for k, v in kw.items()})
        y = numpy_loop(m.A, m.B2, m.C2, np.asarray(c.G), np.asarray(c.H), rm.K, rm.PHI, xd, x0, **kw)
        np.testing.assert_allclose(t.y, y, rtol=1e-9, atol=1e-10)


def test_step_xd_is_a_model_trajectory_to_the_step(tank_designs):
    m, _ = tank_designs
    for j in range(2):
        xd = rm.step_xd(m, j)
        # x_d(k+1) - A x_d(k) in range(B): its component orthogonal to range(B) is round-off.
        r = xd[1:] - xd[:-1] @ m.A.T
        Qb, _ = np.linalg.qr(m.B2)
        assert np.max(np.abs(r - (r @ Qb) @ Qb.T)) < 1e-12
        target = np.zeros(2)
        target[j] = rm.STEP
        # After 400 s of the LQ approach (slowest closed-loop eigenvalue 0.985, a time constant of 65 s) within
        # 1e-3 V of the step, and still approaching it.
        np.testing.assert_allclose(m.C2 @ xd[-1], target, atol=1e-3)
        assert np.max(np.abs(m.C2 @ xd[-1] - target)) < 1e-2 * np.max(np.abs(m.C2 @ xd[len(xd) // 4] - target))


def test_mimo_files_recompute_from_the_public_api(tank_designs, tmp_path):
    m, ctls = tank_designs
    paths = rm.reproduce_mimo(tmp_path, echo=lambda s: None)
    assert [p.name for p in paths] == ["mimo.md", "mimo.csv", "fig_mimo_steps.png"]
    with (tmp_path / "mimo.csv").open(encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    for name, c in ctls.items():
        # ρ without delay: the spectrum of the loop is eig(A_eq) ∪ eig(A - H C) on the exact model.
        G = np.asarray(c.G)
        gam = 1 - rm.K / rm.PHI
        Aeq = m.A - m.B2 @ np.linalg.solve(G @ m.B2, G @ m.A - gam * G)
        rho = max(max(abs(np.linalg.eigvals(Aeq))), max(abs(np.linalg.eigvals(m.A - np.asarray(c.H) @ m.C2))))
        row = [r for r in rows if r["table"] == "rho" and r["design"] == name and r["case"] == "observer"
               and r["delay"] == "0"]
        assert len(row) == 1
        assert float(row[0]["value"]) == pytest.approx(rho, rel=1e-9)
    text = (tmp_path / "mimo.md").read_text(encoding="utf-8")
    assert "Theorem 1" in text and "16 of 16 runs stay bounded" in text
