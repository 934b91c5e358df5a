"""Every public function for ``m`` inputs and ``p`` outputs, ``m, p`` in {1, 2, 3}.

One case per public function of ``obdsmc`` (a test below fails when a public function has none): each runs the
function on a seeded random plant of order 5 with ``m`` inputs and ``p`` outputs and checks its result against an
independent computation (NumPy transcriptions of the equations, SciPy, python-control), or checks that it refuses
with an :class:`obdsmc.ObdsmcError` that says why. One channel is given as 1-D arrays, as users write it, and must
come back 1-D; several channels as matrices.
"""

from __future__ import annotations

import inspect
import io

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from scipy import linalg, signal  # noqa: E402

import obdsmc  # noqa: E402
from numerics import numpy_loop, scaled_system  # noqa: E402

N = 5
CHANNELS = [(m, p) for m in (1, 2, 3) for p in (1, 2, 3)]
K, PHI = 0.25, 1.0


class Plant:
    """A seeded random (n, m, p) plant, its model, designs made with obdsmc, and a controller."""

    def __init__(self, m: int, p: int):
        rng = np.random.default_rng(1000 + 10 * m + p)
        self.m, self.p, self.n = m, p, N
        self.A, self.B2, self.C2 = scaled_system(rng, N, m, p, 1.02)  # slightly unstable: the loop must act
        self.B = self.B2[:, 0] if m == 1 else self.B2
        self.C = self.C2[0] if p == 1 else self.C2
        self.model = obdsmc.Model(self.A, self.B, self.C, 0.05)
        self.surface_poles = np.linspace(0.2, 0.6, N - m)
        self.observer_poles = np.linspace(0.1, 0.5, N)
        self.G = obdsmc.lqsmc(self.A, self.B, np.eye(N))
        self.H = obdsmc.observer_gain(self.A, self.C, self.observer_poles)
        self.ctl = obdsmc.Controller(self.model, self.G, self.H, K, PHI)
        self.x0 = 0.1 * rng.standard_normal(N)
        self.xd = np.zeros((201, N))
        self.rng = rng


def mat(X, rows):
    """``X`` as a 2-D array with ``rows`` rows (a single channel's 1-D vector is one row)."""
    X = np.asarray(X)
    return X.reshape(rows, -1) if X.ndim == 1 else X


def channel_shape(X, k, other):
    """A single channel comes back 1-D, several as a matrix."""
    assert np.shape(X) == ((other,) if k == 1 else (k, other)) or np.shape(X) == ((other,) if k == 1 else (other, k))


def close(a, b, rel=1e-10):
    a, b = np.asarray(a), np.asarray(b)
    scale = max(1.0, float(np.max(np.abs(b))))
    assert a.shape == b.shape, (a.shape, b.shape)
    assert float(np.max(np.abs(a - b))) <= rel * scale, float(np.max(np.abs(a - b))) / scale


def same_spectrum(a, b, tol=1e-8):
    a, b = np.sort_complex(np.asarray(a, complex)), np.sort_complex(np.asarray(b, complex))
    assert len(a) == len(b)
    # Sorting by real part can pair conjugates differently: match each eigenvalue to its nearest.
    left = list(b)
    for z in a:
        j = int(np.argmin([abs(z - w) for w in left]))
        assert abs(z - left[j]) <= tol * max(1.0, abs(z)), (z, left[j])
        left.pop(j)


def refuses(fn, *words):
    with pytest.raises(obdsmc.ObdsmcError) as info:
        fn()
    msg = str(info.value).lower()
    assert any(w in msg for w in words), msg


def a_eq(s, G, gammas):
    G = mat(G, s.m)
    GB = G @ s.B2
    return s.A - s.B2 @ np.linalg.solve(GB, G @ s.A - np.diag(np.broadcast_to(gammas, (s.m,))) @ G)


def numpy_lqsmc(A, B, Q):
    """The LQ surface of Section 3.5.2 for m inputs, written independently: an orthogonal T with T B = [0; B_2]
    (a full QR of B), the reduced LQ problem solved by SciPy, ``G = B_2^-1 [M I] T`` so that ``G B = I``."""
    n, m = B.shape
    Qf, _ = np.linalg.qr(B, mode="complete")
    T = np.vstack([Qf[:, m:].T, Qf[:, :m].T])
    Az, Qz = T @ A @ T.T, T @ Q @ T.T
    k = n - m
    A11, A12 = Az[:k, :k], Az[:k, k:]
    Q11, Q12, Q22 = Qz[:k, :k], Qz[:k, k:], Qz[k:, k:]
    Ah = A11 - A12 @ np.linalg.solve(Q22, Q12.T)
    Qh = Q11 - Q12 @ np.linalg.solve(Q22, Q12.T)
    P = linalg.solve_discrete_are(Ah, A12, Qh, Q22)
    Kz = np.linalg.solve(Q22 + A12.T @ P @ A12, A12.T @ P @ Ah)
    M = Kz + np.linalg.solve(Q22, Q12.T)
    B2r = (T @ B)[k:]
    return np.linalg.solve(B2r, np.hstack([M, np.eye(m)]) @ T)


# --- the cases: one per public function -----------------------------------------------------------------------------


def case_ctrb(s):
    close(obdsmc.ctrb(s.A, s.B), np.hstack([np.linalg.matrix_power(s.A, k) @ s.B2 for k in range(N)]))


def case_obsv(s):
    close(obdsmc.obsv(s.A, s.C), np.vstack([s.C2 @ np.linalg.matrix_power(s.A, k) for k in range(N)]))


def case_canonical_form(s):
    if s.m > 1:
        return refuses(lambda: obdsmc.canonical_form(s.A, s.B), "input", "regular_form")
    cf = obdsmc.canonical_form(s.A, s.B)
    close(np.linalg.solve(cf.T, s.A @ cf.T), cf.A, 1e-8)
    close(np.linalg.solve(cf.T, s.B), np.eye(N)[:, -1], 1e-8)


def case_acker(s):
    poles = np.linspace(0.1, 0.5, N)
    if s.m > 1:
        return refuses(lambda: obdsmc.acker(s.A, s.B, poles), "input")
    k = obdsmc.acker(s.A, s.B, poles)
    same_spectrum(np.linalg.eigvals(s.A - np.outer(s.B, k)), poles, 1e-7)


def case_dare(s):
    P = obdsmc.dare(s.A, s.B, np.eye(N), np.eye(s.m))
    close(P, linalg.solve_discrete_are(s.A, s.B2, np.eye(N), np.eye(s.m)), 1e-9)


def case_dlqr(s):
    Kl, P, poles = obdsmc.dlqr(s.A, s.B, np.eye(N), np.eye(s.m))
    Pr = linalg.solve_discrete_are(s.A, s.B2, np.eye(N), np.eye(s.m))
    close(mat(Kl, s.m), np.linalg.solve(np.eye(s.m) + s.B2.T @ Pr @ s.B2, s.B2.T @ Pr @ s.A), 1e-9)
    same_spectrum(poles, np.linalg.eigvals(s.A - s.B2 @ mat(Kl, s.m)))


def case_regular_form(s):
    rf = obdsmc.regular_form(s.A, s.B)
    T = np.asarray(rf.T)
    TB = T @ s.B2
    assert np.max(np.abs(TB[: N - s.m])) <= 1e-12 * np.max(np.abs(s.B2))
    close(TB[N - s.m:], mat(rf.B2, s.m), 1e-12)
    close(T @ s.A @ np.linalg.inv(T), rf.A, 1e-10)


def _check_surface(s, G):
    channel_shape(G, s.m, N)
    G = mat(G, s.m)
    close(G @ s.B2, np.eye(s.m), 1e-10)
    return G


def case_place_g(s):
    G = _check_surface(s, obdsmc.place_g(s.A, s.B, s.surface_poles))
    As = s.A - s.B2 @ np.linalg.solve(G @ s.B2, G @ s.A)
    same_spectrum(np.linalg.eigvals(As), np.concatenate([s.surface_poles, np.zeros(s.m)]), 1e-6)
    refuses(lambda: obdsmc.place_g(s.A, s.B, np.linspace(0.2, 0.6, N - s.m + 1)), "pole")


def case_lqsmc(s):
    Q = np.diag(np.linspace(1.0, 3.0, N))
    G = _check_surface(s, obdsmc.lqsmc(s.A, s.B, Q))
    close(G, numpy_lqsmc(s.A, s.B2, Q), 1e-8)
    if s.m > 1:
        refuses(lambda: obdsmc.lqsmc(s.A, s.B, Q, method="canonical"), "input")


def case_place_g_batch(s):
    poles = np.array([s.surface_poles, 0.5 * s.surface_poles])
    rows = obdsmc.place_g_batch(s.A, s.B, poles)
    for i in range(2):
        assert np.array_equal(rows[i], obdsmc.place_g(s.A, s.B, poles[i]))


def case_lqsmc_batch(s):
    D = np.array([np.ones(N), np.linspace(1.0, 5.0, N)])
    rows = obdsmc.lqsmc_batch(s.A, s.B, diagonals=D)
    full = obdsmc.lqsmc_batch(s.A, s.B, np.array([np.diag(d) for d in D]))
    for i in range(2):
        assert np.array_equal(rows[i], obdsmc.lqsmc(s.A, s.B, np.diag(D[i])))
        assert np.array_equal(full[i], rows[i])


def case_sliding_matrix(s):
    G = mat(s.G, s.m)
    close(obdsmc.sliding_matrix(s.A, s.B, s.G), s.A - s.B2 @ np.linalg.solve(G @ s.B2, G @ s.A))


def case_equivalent_matrix(s):
    close(obdsmc.equivalent_matrix(s.A, s.B, s.G, 0.75), a_eq(s, s.G, 0.75))


def case_design_report(s):
    gammas = 0.75 if s.m == 1 else np.linspace(0.5, 0.8, s.m)
    r = obdsmc.design_report(s.A, s.B, s.G, gammas)
    same_spectrum(r.eig_Aeq, np.linalg.eigvals(a_eq(s, s.G, gammas)))
    assert r.theorem1_holds
    assert "Theorem 1" in str(r) or "theorem" in str(r).lower()
    same_spectrum(obdsmc.design_report(s.A, s.B, s.G, K=K, phi=PHI).eig_Aeq,
                  np.linalg.eigvals(a_eq(s, s.G, 1 - K / PHI)))


def case_observer_gain(s):
    H = obdsmc.observer_gain(s.A, s.C, s.observer_poles)
    channel_shape(H, s.p, N)
    same_spectrum(np.linalg.eigvals(s.A - mat(H, N) @ s.C2 if s.p > 1 else s.A - np.outer(H, s.C)),
                  s.observer_poles, 1e-7)


def case_kalman_gain(s):
    Qn, rn = np.eye(N), 0.5
    H = obdsmc.kalman_gain(s.A, s.C, Qn, rn)  # a number is Rn * I for every p
    Rn = rn * np.eye(s.p)
    P = linalg.solve_discrete_are(s.A.T, s.C2.T, Qn, Rn)
    ref = s.A @ P @ s.C2.T @ np.linalg.inv(s.C2 @ P @ s.C2.T + Rn)
    close(mat(H, N) if s.p > 1 else H, ref if s.p > 1 else ref[:, 0], 1e-9)


def case_c2d(s):
    rng = np.random.default_rng(7 + s.m)
    Ac, Bc = rng.standard_normal((N, N)), rng.standard_normal((N, s.m))
    A, B = obdsmc.c2d(Ac, Bc if s.m > 1 else Bc[:, 0], 0.05)
    Ar, Br, *_ = signal.cont2discrete((Ac, Bc, np.eye(N), np.zeros((N, s.m))), 0.05)
    close(A, Ar, 1e-12)
    close(mat(B, N) if s.m > 1 else B, Br if s.m > 1 else Br[:, 0], 1e-12)


def case_Model(s):
    md = obdsmc.Model(s.A, s.B, s.C, 0.05)
    assert (md.n, md.m, md.p) == (N, s.m, s.p)
    close(md.B2, s.B2, 0)
    close(md.C2, s.C2, 0)


def case_Controller(s):
    ctl = obdsmc.Controller(s.model, s.G, s.H, K, PHI)
    close(np.atleast_1d(ctl.gamma), np.full(s.m, 1 - K / PHI) if s.m > 1 else np.atleast_1d(1 - K / PHI))
    if s.p > 1 and s.p != N:
        with pytest.raises(obdsmc.ShapeError) as info:
            obdsmc.Controller(s.model, s.G, np.asarray(s.H).T, K, PHI)
        msg = str(info.value)
        assert f"({N}, {s.p})" in msg or "(n, p)" in msg, msg


def _loop(s, **kw):
    G, H = mat(s.G, s.m), mat(s.H, N) if s.p > 1 else np.asarray(s.H).reshape(N, 1)
    return numpy_loop(s.A, s.B2, s.C2, G, H, K, PHI, s.xd, s.A, s.B2, s.C2, x0=s.x0, **kw)


@pytest.mark.filterwarnings("ignore::obdsmc.ReferenceWarning")
def case_simulate(s):
    for kw, core in (({}, {}), ({"d": 1}, {"observer_delay": 1}), ({"dc": 1}, {"computation_delay": 1})):
        tr = obdsmc.simulate(s.ctl, s.xd, x0=s.x0, **core)
        u, y, sv, x, _ = _loop(s, **kw)
        L = len(tr.t)  # a diverged run holds the samples before its divergence
        assert L == len(u) or tr.diverged
        close(np.asarray(tr.u).reshape(L, s.m), u[:L], 1e-11)
        close(np.asarray(tr.y).reshape(L, s.p), y[:L], 1e-11)
        close(np.asarray(tr.s).reshape(L, s.m), sv[:L], 1e-11)
        close(tr.x, x[:L], 1e-11)


def case_sliding_gains(s):
    Kg, phi = obdsmc.sliding_gains(0.1, 0.05, 2.0)
    assert (Kg, phi) == (0.1 + 2 * 0.05 * 2.0, 0.1 + 0.05 * 2.0)


def _holdable(s):
    """The plant can hold any output level (p <= m and the equilibrium matrix has full row rank)."""
    M = np.block([[s.A - np.eye(N), s.B2], [s.C2, np.zeros((s.p, s.m))]])
    return s.p <= s.m and np.linalg.matrix_rank(M) == N + s.p


def _levels(s):
    return np.linspace(1.0, -0.5, s.p) if s.p > 1 else 1.0


def _check_xd(s, xd, levels, rel=1e-6, at=-1):
    assert xd.shape == (401, N)
    assert obdsmc.reference_residual(s.model, xd).max() < 1e-9
    close(s.C2 @ xd[at], np.atleast_1d(levels), rel)


def case_xd_lqr(s):
    if not _holdable(s):
        return refuses(lambda: obdsmc.xd_lqr(s.model, 400, r=_levels(s)), "output", "hold")
    _check_xd(s, obdsmc.xd_lqr(s.model, 400, r=_levels(s)), _levels(s))


def case_xd_lq(s):
    if not _holdable(s):
        return refuses(lambda: obdsmc.xd_lq(s.model, 400, np.eye(N), r=_levels(s)), "output", "hold")
    xd = obdsmc.xd_lq(s.model, 400, 0.1 * np.eye(N), settling_time=0.3, r=_levels(s))
    _check_xd(s, xd, _levels(s))


def case_xd_from_reference(s):
    t = np.minimum(np.arange(401) / 50.0, 1.0)
    r = np.outer(t, np.atleast_1d(_levels(s)))
    r = r[:, 0] if s.p == 1 else r
    if not _holdable(s):
        return refuses(lambda: obdsmc.xd_from_reference(s.model, r), "output", "hold")
    # The preview tracker follows the held level in mid-run (its horizon ends at N, where it lets go).
    _check_xd(s, obdsmc.xd_from_reference(s.model, r), _levels(s), 1e-3, at=300)


def case_settling_weight(s):
    if not _holdable(s):  # the step timed (ones(p) by default) must be one the plant can hold
        return refuses(lambda: obdsmc.settling_weight(s.model, 1.0, 400), "hold")
    ref = _levels(s)
    rho = obdsmc.settling_weight(s.model, 1.0, 400, r=ref)
    assert np.isfinite(rho) and rho > 0
    assert np.array_equal(obdsmc.xd_lqr(s.model, 400, rho=rho, r=ref), obdsmc.xd_lqr(s.model, 400, r=ref))


def case_reference_residual(s):
    u = s.rng.standard_normal((50, s.m))
    xd = np.zeros((51, N))
    for k in range(50):
        xd[k + 1] = s.A @ xd[k] + s.B2 @ u[k]
    assert obdsmc.reference_residual(s.model, xd).max() < 1e-12
    if s.m < N:
        assert obdsmc.reference_residual(s.model, np.ones((51, N))).max() > 1e-6


def _augmented(s, d):
    n, m = N, s.m
    A = np.zeros((n + m * d, n + m * d))
    A[:n, :n] = s.A
    A[:n, n:n + m] = s.B2
    for j in range(d - 1):
        A[n + m * j:n + m * (j + 1), n + m * (j + 1):n + m * (j + 2)] = np.eye(m)
    B = np.zeros((n + m * d, m))
    B[-m:] = np.eye(m)
    C = np.hstack([s.C2, np.zeros((s.p, m * d))])
    return A, B, C


def case_with_input_delay(s):
    ma = obdsmc.with_input_delay(s.model, 2)
    A, B, C = _augmented(s, 2)
    assert (ma.n, ma.m, ma.p) == (N + 2 * s.m, s.m, s.p)
    close(ma.A, A, 0)
    close(ma.B2, B, 0)
    close(ma.C2, C, 0)


def case_delayed_xd(s):
    u = s.rng.standard_normal((60, s.m))
    xd = np.zeros((61, N))
    for k in range(60):
        xd[k + 1] = s.A @ xd[k] + s.B2 @ u[k]
    xa = obdsmc.delayed_xd(s.model, xd, 2)
    assert xa.shape == (61, N + 2 * s.m)
    close(xa[2:, :N], xd[:-2], 1e-12)
    assert obdsmc.reference_residual(obdsmc.with_input_delay(s.model, 2), xa).max() < 1e-9


def case_input_delay_design(s):
    if s.m > s.p:  # [[A, B], [C, 0]] has a null vector: the delay line is not observable
        return refuses(lambda: obdsmc.input_delay_design(s.model, 1, observer_poles=s.observer_poles, K=K,
                                                         Q=np.eye(N)), "observable")
    ctl = obdsmc.input_delay_design(s.model, 1, observer_poles=s.observer_poles, K=K, Q=np.eye(N))
    A, B, _ = _augmented(s, 1)
    close(mat(ctl.G, s.m) @ B, np.eye(s.m), 1e-10)
    assert obdsmc.stability(ctl, plant=s.model, input_delay=1).stable


@pytest.mark.filterwarnings("ignore::obdsmc.ReferenceWarning")
def case_metrics(s):
    tr = obdsmc.simulate(s.ctl, s.xd, x0=s.x0)
    e = np.asarray(tr.y).reshape(-1, s.p) - s.xd[: len(tr.y)] @ s.C2.T
    got = obdsmc.metrics(tr, ["ise", "max_abs_u", "effort"])
    u = np.asarray(tr.u).reshape(-1, s.m)
    close(got["ise"], np.sum(e**2), 1e-12)
    close(got["max_abs_u"], np.max(np.abs(u)), 0)
    close(got["effort"], np.sum(u**2), 1e-12)


@pytest.mark.filterwarnings("ignore::obdsmc.ReferenceWarning")
def case_channel_metrics(s):
    tr = obdsmc.simulate(s.ctl, s.xd, x0=s.x0)
    e = np.asarray(tr.y).reshape(-1, s.p) - s.xd[: len(tr.y)] @ s.C2.T
    got = obdsmc.channel_metrics(tr, ["ise", "max_abs_u", "settling_time"])
    close(got["ise"], np.sum(e**2, axis=0), 1e-12)
    close(got["max_abs_u"], np.max(np.abs(np.asarray(tr.u).reshape(-1, s.m)), axis=0), 0)
    assert np.all(np.isnan(got["settling_time"]))  # regulation: no output steps, nothing settles


@pytest.mark.filterwarnings("ignore::obdsmc.ReferenceWarning")
def case_reaching_metrics(s):
    tr = obdsmc.simulate(s.ctl, s.xd, x0=s.x0)
    sv = np.abs(np.asarray(tr.s).reshape(-1, s.m))
    got = obdsmc.reaching_metrics(tr, width=0.01, tail=0.25)
    for i in range(s.m):
        out = np.nonzero(sv[:, i] > 0.01)[0]
        close(got["settled_step"][i], out[-1] + 1 if len(out) else 0, 0)
        close(got["tail_band"][i], np.max(sv[150:, i]), 0)
    assert got["hf_energy"].shape == (s.m,) and np.all(got["hf_energy"] >= 0)


def case_largest_disturbance(s):
    r = obdsmc.largest_disturbance(s.ctl, np.zeros((151, N)), width=0.05, rtol=1e-6)
    assert r.search == "found" and r.band.shape == (s.m,)
    # The loop is linear inside the layer from rest: the band at the edge is the width on some input.
    assert np.max(r.band / 0.05) == pytest.approx(1.0, rel=1e-5)


def _step_xd(s):
    if not _holdable(s):
        return None
    lv = np.zeros(s.p)
    lv[0] = 1.0
    return obdsmc.xd_lqr(s.model, 400, r=lv if s.p > 1 else 1.0)


def case_stepping_outputs(s):
    xd = _step_xd(s)
    if xd is None:
        xd = np.zeros((101, N))
        expect = np.zeros(s.p, bool)
    else:  # the first output steps, the others are held: by C xd, the 2 % rule written out
        step = np.abs(s.C2 @ xd[-1] - s.C2 @ xd[0])
        expect = step > obdsmc.STEP_THRESHOLD * step.max() if s.p > 1 else step > 0
        assert expect[0] and not expect[1:].any()
    tr = obdsmc.simulate(s.ctl, xd, x0=np.zeros(N))
    assert np.array_equal(obdsmc.stepping_outputs(tr), expect)


def case_held_outputs(s):
    """A step in one output with the others held: overshoot and settling time are those of the stepping output."""
    xd = _step_xd(s)
    if xd is None:
        return
    tr = obdsmc.simulate(s.ctl, xd, x0=np.zeros(N))
    ch = obdsmc.channel_metrics(tr, ["overshoot", "settling_time"])
    whole = obdsmc.metrics(tr, ["overshoot", "settling_time"])
    assert np.isfinite(ch["overshoot"][0])
    assert np.all(np.isnan(ch["overshoot"][1:])) and np.all(np.isnan(ch["settling_time"][1:]))
    assert whole["overshoot"] == ch["overshoot"][0] and whole["settling_time"] == ch["settling_time"][0]


@pytest.mark.filterwarnings("ignore::obdsmc.ReferenceWarning")
def case_sweep(s):
    res = obdsmc.sweep(s.ctl, s.xd, grid={"K": [0.1, 0.3]}, x0=s.x0, metrics=["ise", "max_abs_u"])
    for i, k in enumerate((0.1, 0.3)):
        tr = obdsmc.simulate(obdsmc.Controller(s.model, s.G, s.H, k, PHI), s.xd, x0=s.x0)
        assert res["ise"][i] == obdsmc.metrics(tr, "ise")["ise"]
    # Channel by channel: one column per output (per input), each channel_metrics of the point.
    res = obdsmc.sweep(s.ctl, s.xd, grid={"K": [0.1, 0.3]}, x0=s.x0, metrics=["ise", "max_abs_u"], per_channel=True)
    per = obdsmc.channel_metrics(res.simulate(1), ["ise", "max_abs_u"])
    for name, count in (("ise", s.model.p), ("max_abs_u", s.model.m)):
        cols = [c for c in res.metrics if c.startswith(name + "[")]
        assert len(cols) == count and [res[c][1] for c in cols] == per[name].tolist()
    # A Q axis of full matrices: surface columns G[i,j] and weight columns Q[i,j] hold commas, quoted in the file.
    res = obdsmc.sweep(s.ctl, s.xd, grid={"K": [0.1, 0.3], "Q": np.array([np.eye(N), 2 * np.eye(N)])}, x0=s.x0,
                       metrics=["ise"])
    buf = io.StringIO()
    res.to_csv(buf)
    back = pd.read_csv(io.StringIO(buf.getvalue()))
    df = res.to_pandas()
    assert list(back.columns) == [str(c) for c in df.columns]
    names = [f"G[{j}]" for j in range(N)] if s.m == 1 else [f"G[{i},{j}]" for i in range(s.m) for j in range(N)]
    assert [c for c in back.columns if c.startswith("G[")] == names
    close(back["ise"].to_numpy(), res["ise"].ravel(), 0)
    close(back[names[1]].to_numpy(), df[names[1]].to_numpy(), 0)
    close(back["Q[1,1]"].to_numpy(), df["Q[1,1]"].to_numpy(), 0)


def _numpy_rho(s):
    """Exact model, no delay: the loop's eigenvalues are those of A_eq and of A - H C (separation)."""
    H = mat(s.H, N) if s.p > 1 else np.asarray(s.H).reshape(N, 1)
    ev = np.concatenate([np.linalg.eigvals(a_eq(s, s.G, 1 - K / PHI)), np.linalg.eigvals(s.A - H @ s.C2)])
    return ev


def case_loop_matrix(s):
    lm = obdsmc.loop_matrix(s.ctl)
    ev = np.linalg.eigvals(lm.matrix)
    ref = _numpy_rho(s)
    for z in ref:  # every eigenvalue of the separated loop is one of the lifted loop's
        assert np.min(np.abs(ev - z)) <= 1e-6 * max(1.0, abs(z)), z


def case_stability(s):
    st = obdsmc.stability(s.ctl)
    close(st.rho, np.max(np.abs(_numpy_rho(s))), 1e-9)
    assert repr(st)


def case_delay_margin(s):
    dm = obdsmc.delay_margin(s.ctl, max_delay=4)
    assert repr(dm)
    margin = dm.margin
    for d in range(0, min(margin, 4) + 1):
        assert obdsmc.stability(s.ctl, observer_delay=d).stable
    if margin < 4:
        assert not obdsmc.stability(s.ctl, observer_delay=margin + 1).stable


def _check_robust(s, r):
    assert repr(r) and str(r)
    G = mat(r.controller.G, s.m)
    close(G @ s.B2, np.eye(s.m), 1e-9)
    close(r.rho, obdsmc.stability(r.controller).rho, 1e-9)


def case_robust_lqsmc(s):
    _check_robust(s, obdsmc.robust_lqsmc(s.model, s.H, samples=40, rounds=1))


def case_robust_place_g(s):
    _check_robust(s, obdsmc.robust_place_g(s.model, s.H, samples=40, rounds=1))


def case_robust_with_observers(s):
    best, i, every = obdsmc.robust_with_observers(s.model, [s.observer_poles, 0.5 * s.observer_poles],
                                                  search={"samples": 30, "rounds": 1})
    assert best.rho == min(r.rho for r in every) and every[i] is best
    _check_robust(s, best)


@pytest.mark.filterwarnings("ignore::obdsmc.ReferenceWarning")
def case_observer_sweep(s):
    res = obdsmc.observer_sweep(s.ctl, s.xd, [s.observer_poles, 0.5 * s.observer_poles], grid={"K": [0.1, 0.3]},
                                options={"x0": s.x0, "metrics": ["ise"]})
    assert res.metrics["ise"].shape == (2, 2)
    H2 = obdsmc.observer_gain(s.A, s.C, 0.5 * s.observer_poles)
    tr = obdsmc.simulate(obdsmc.Controller(s.model, s.G, H2, 0.3, PHI), s.xd, x0=s.x0)
    assert res.metrics["ise"][1, 1] == obdsmc.metrics(tr, "ise")["ise"]


def case_sliding_cost(s):
    Q = np.eye(N)
    R = 0.5 if s.m == 1 else 0.5 * np.eye(s.m)
    c = obdsmc.sliding_cost(s.A, s.B, Q, R, s.G)
    G = mat(s.G, s.m)
    # J = tr(P Pi Pi'), P = As' P As + Q + (G A)' R (G A), Pi = I - B G (G B = I), X0 = I
    As = s.A - s.B2 @ G @ s.A
    Rm = np.atleast_2d(R)
    P = linalg.solve_discrete_lyapunov(As.T, Q + (G @ s.A).T @ Rm @ (G @ s.A))
    Pi = np.eye(N) - s.B2 @ G
    close(c.cost, np.trace(P @ Pi @ Pi.T), 1e-8)


def case_lqr_surface(s):
    Q = np.eye(N)
    R = 0.5 if s.m == 1 else 0.5 * np.eye(s.m)
    ls = obdsmc.lqr_surface(s.A, s.B, Q, R, starts=2)
    G = _check_surface(s, ls.G)
    assert ls.cost <= obdsmc.sliding_cost(s.A, s.B, Q, R, obdsmc.lqsmc(s.A, s.B, Q)).cost * (1 + 1e-12)
    assert obdsmc.sliding_cost(s.A, s.B, Q, R, G).cost == pytest.approx(ls.cost, rel=1e-10)


def case_ltr_observer(s):
    q = 10.0
    H = obdsmc.ltr_observer(s.A, s.B, s.C, q, Rn=0.5)
    close(H, obdsmc.kalman_gain(s.A, s.C, np.eye(N) + q**2 * s.B2 @ s.B2.T, 0.5), 1e-9)


def case_loop_transfer(s):
    w = np.array([0.1, 1.0])
    lt = obdsmc.loop_transfer(s.ctl, w)
    assert np.isfinite(lt.gap) and lt.gap >= 0
    assert repr(lt)


def case_resonant_filter(s):
    f = obdsmc.resonant_filter(5.0, 0.1, 0.01)
    assert max(abs(np.linalg.eigvals(np.atleast_2d(f.A)))) < 1


def case_frequency_shaped_lqsmc(s):
    wf = obdsmc.resonant_filter(2.0, 0.2, 0.05)
    fs = obdsmc.frequency_shaped_lqsmc(s.model, s.C2[:1], wf, np.eye(N), 1.0)
    ma = fs.augmented_model()
    close(mat(fs.G, s.m) @ ma.B2, np.eye(s.m), 1e-9)


@pytest.mark.filterwarnings("ignore::obdsmc.ReferenceWarning")
def case_Trajectory(s):
    tr = obdsmc.simulate(s.ctl, s.xd, x0=s.x0)
    df = tr.to_pandas()
    buf = io.StringIO()
    tr.to_csv(buf)
    text = buf.getvalue()
    back = pd.read_csv(io.StringIO(text))
    assert len(back.columns) == len(df.reset_index().columns) or len(back.columns) == len(df.columns)
    for row in text.splitlines()[1:3]:
        assert len(row.split(",")) == len(text.splitlines()[0].split(","))
    u = np.asarray(tr.u).reshape(-1, s.m)
    ucols = [c for c in back.columns if str(c).startswith("u")]
    assert len(ucols) == s.m
    close(back[ucols].to_numpy(), u, 1e-15)
    ycols = [c for c in back.columns if str(c).startswith("y") and "desired" not in str(c)
             and "estimate" not in str(c) and "_d" not in str(c)]
    assert len(ycols) >= s.p
    ds = tr.to_xarray()
    assert ds is not None
    fig = tr.plot()
    assert len(fig.axes) >= 2
    import matplotlib.pyplot as plt

    plt.close(fig)


# The controller for a target: checked against the independent loop above (through Runtime) and, with a C
# compiler, compiled and compared bit for bit with simulate.
@pytest.mark.filterwarnings("ignore::obdsmc.ReferenceWarning")
def case_export_c(s):
    import shutil
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        h, _ = obdsmc.export_c(s.ctl, d, observer_delay=1)
        assert f"#define OBDSMC_CTL_M {s.m}" in h.read_text() and f"#define OBDSMC_CTL_P {s.p}" in h.read_text()
        tr = obdsmc.simulate(s.ctl, s.xd, x0=s.x0, observer_delay=1)
        rt = obdsmc.Runtime(s.ctl, observer_delay=1)
        L = len(tr.t)
        u = np.array([rt.step(tr.y[k], s.xd[k], s.xd[k + 1]) for k in range(L)]).reshape(L, s.m)
        close(u, _loop(s, d=1)[0][:L], 1e-11)
        if shutil.which("cc"):
            assert obdsmc.verify_export(s.ctl, d, s.xd, x0=s.x0, observer_delay=1).identical


@pytest.mark.filterwarnings("ignore::obdsmc.ReferenceWarning")
def case_verify_export(s):
    import shutil
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        obdsmc.export_c(s.ctl, d, computation_delay=1)
        if shutil.which("cc"):
            check = obdsmc.verify_export(s.ctl, d, s.xd, x0=s.x0, computation_delay=1, closed_loop=True)
            assert check.identical and check.samples == len(obdsmc.simulate(s.ctl, s.xd, x0=s.x0,
                                                                             computation_delay=1).t)
        refuses(lambda: obdsmc.verify_export(s.ctl, d, s.xd, compiler="no-such-cc"), "compiler")


@pytest.mark.filterwarnings("ignore::obdsmc.ReferenceWarning")
def case_fixed_point_check(s):
    check = obdsmc.fixed_point_check(s.ctl, s.xd, scalar="q31", x0=s.x0)
    assert check.overflows == 0 and check.min_headroom >= 4 and check.max_rel_error < 1e-4, check


def case_band(s):
    unit = obdsmc.band(s.ctl, 1.0, v_max=0.1)
    assert unit.stable and unit.band.shape == (s.m,) and unit.x_peak.shape == (N,) and unit.u_peak.shape == (s.m,)
    assert unit.gains.shape == (2 * s.m + N, s.m + s.p)
    b = obdsmc.band(s.ctl, 0.5 * unit.scale, v_max=0.05 * unit.scale)  # inside the layer: the linear loop holds
    assert b.inside
    steps = b.steps + 5
    w, v = b.worst_case(steps, "s", s.m - 1)
    tr = obdsmc.simulate(s.ctl, np.zeros((steps + 2, N)), disturbance=w, noise=v, divergence_bound=1e300)
    got = abs(mat(tr.s.T, s.m)[s.m - 1, steps])
    assert b.band_lower[-1] * (1 - 1e-9) <= got <= b.band[-1] * (1 + 1e-10)


def case_region_of_attraction(s):
    pytest.importorskip("cvxpy", reason="the LMI certificates need the extra obdsmc[certify]")
    cert = obdsmc.region_of_attraction(s.ctl, u_max=10.0)
    assert cert.certified, cert.reason
    assert cert.radii.shape == (N,) and cert.s_peak.shape == (s.m,)
    x0 = 0.999 * cert.radii[0] * np.eye(N)[0]
    assert cert.contains(x0)
    tr = obdsmc.simulate(s.ctl, np.zeros((600, N)), x0=x0, u_max=10.0)
    assert not tr.diverged and np.max(np.abs(tr.x[-1])) < 1e-3 * np.max(np.abs(x0))


def case_invariant_set(s):
    pytest.importorskip("cvxpy", reason="the LMI certificates need the extra obdsmc[certify]")
    rho = obdsmc.stability(s.ctl).rho
    cert = obdsmc.invariant_set(s.ctl, 1e-3, v_max=1e-4, u_max=10.0, lams=[(1 + rho ** 2) / 2])
    assert cert.certified, cert.reason
    b = obdsmc.band(s.ctl, 1e-3, v_max=1e-4)
    assert np.all(cert.s_peak >= b.band_lower * (1 - 1e-9))


CASES = {name[len("case_"):]: fn for name, fn in globals().items() if name.startswith("case_")}

# Public callables with no channels to vary (their arguments are scalars), or not functions of a plant.
CHANNEL_FREE = {"sliding_gains", "resonant_filter"}


def test_every_public_function_has_a_case():
    public = {name for name in obdsmc.__all__
              if inspect.isfunction(getattr(obdsmc, name)) or name in ("Model", "Controller", "Trajectory")}
    missing = sorted(public - set(CASES))
    assert not missing, f"public functions without a case for m, p in {{1, 2, 3}}: {missing}"


_PLANTS: dict[tuple[int, int], Plant] = {}


def _plant(m, p):
    if (m, p) not in _PLANTS:
        _PLANTS[(m, p)] = Plant(m, p)
    return _PLANTS[(m, p)]


@pytest.mark.parametrize("m, p", CHANNELS)
@pytest.mark.parametrize("name", sorted(CASES))
def test_channels(name, m, p):
    CASES[name](_plant(m, p))
