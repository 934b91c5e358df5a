"""Peer implementations of a parameter sweep of the OBDSMC loop, for ``bench_sweep.py``.

A sweep runs ``M`` closed-loop simulations that differ only in the sliding surface ``G_i`` and reduces each to
two metrics: ``ise = sum_{k<N} (y(k) - C xd(k))^2`` and ``max_abs_u = max_k |u(k)|``. Every peer here is a
function

    peer(A, B, C, H, Gs, K, phi, Ap, Bp, Cp, xd, observer_delay) -> (ise, max_abs_u)

with ``Gs`` of shape (M, n), ``xd`` of shape (N + 1, n), and the two results of shape (M,). The loop is the one
of ``rust/sim/step.rs`` (no noise, no disturbance, no actuator limit, no input delay, x0 = xh0 = 0): at sample k

1. ``y(k) = Cp x(k)``;
2. for ``k >= 1``: ``xh(k) = (A - H C) xh(k-1) + B u(k-1-d) + H y(k-1-d)`` (zero before k = 0), ``d`` the
   observer-input delay;
3. ``s(k) = G (xd(k) - xh(k))`` and ``u(k) = (G xh - G A xh + G (xd(k+1) - xd(k)) + K sat(s/phi)) / (G B)``;
4. ``x(k+1) = Ap x(k) + Bp u(k)``.

Peers:

- :func:`numpy_vectorised` — NumPy, vectorised across the simulations: one Python loop over the N samples,
  every step a handful of BLAS products and in-place ufuncs on preallocated arrays (see its docstring for the
  layout choices, which were measured).
- :func:`numba_prange` — a numba ``@njit(parallel=True, fastmath=False)`` kernel, ``prange`` over groups of 4
  simulations, every per-simulation quantity a scalar local (the kernel is generated for the n at hand, and
  LLVM's SLP vectoriser packs the 4 simulations into SIMD registers); no allocation inside the loop.
  :func:`numba_simple` is the plain version (small per-thread arrays, loops over ``range(n)``), several times
  slower.
- :func:`python_loop` — one ``obdsmc.simulate`` call per simulation, metrics from the trajectory (what a user
  writes without a sweep API).

:func:`standard_workload` builds the inputs of the standard workload (the Section 4.2 beam, ``lqsmc(Q = I)``
surface perturbed by 1 % per entry, K = 0.25, phi = 1, one-sample observer delay, ``xd_lqr`` over 250 samples).
:func:`check_peer` compares a peer with ``obdsmc.simulate``.

This is benchmark code, not part of the package; numba is needed only for :func:`numba_prange`.
"""

from __future__ import annotations

import numpy as np

import obdsmc
from obdsmc.reproduce import BEAM_OBSERVER_POLES

__all__ = [
    "PEERS",
    "check_peer",
    "modal_beam",
    "numba_prange",
    "numba_simple",
    "numpy_vectorised",
    "python_loop",
    "reference_metrics",
    "scaling_workload",
    "standard_workload",
    "surfaces",
]

SEED = 20261212
N_STEPS = 250
K_GAIN = 0.25
PHI = 1.0
OBSERVER_DELAY = 1


# ---------------------------------------------------------------------------------------------------------------
# The workload


def surfaces(G0, M, seed=SEED):
    """``G_i = G0 * (1 + 0.01 xi_i)``, ``xi_i`` of shape (n,) standard normal from ``default_rng(seed)``; (M, n).

    The draws are made in one call ``rng.standard_normal((M, n))``, so the first rows do not depend on ``M``.
    """
    G0 = np.asarray(G0, dtype=float)
    xi = np.random.default_rng(seed).standard_normal((M, G0.shape[0]))
    xi *= 0.01
    xi += 1.0
    xi *= G0
    return xi


def modal_beam(n, Ts=0.02):
    """A SISO multi-mode beam of even order ``n >= 4`` for the ``--scaling`` runs: a rigid-body double
    integrator (position = state 0, force into state 1) plus ``(n - 2) / 2`` flexible modes at 2, 4, 6, ... Hz,
    damping ratio 0.05, unit modal input, the output the sum of the modal displacements; zero-order hold at
    ``Ts`` by ``obdsmc.c2d``. (Modes at 1.5 + 1.3 i Hz, or damping 0.1, make ``lqsmc(Q = I)`` fail at n = 12:
    the canonical transform is too ill-conditioned.)"""
    m = (n - 2) // 2
    Ac = np.zeros((n, n))
    Bc = np.zeros(n)
    C = np.zeros(n)
    Ac[0, 1] = 1.0
    Bc[1] = 1.0
    C[0] = 1.0
    for i in range(m):
        w = 2 * np.pi * 2.0 * (i + 1)
        j = 2 + 2 * i
        Ac[j, j + 1] = 1.0
        Ac[j + 1, j] = -w * w
        Ac[j + 1, j + 1] = -2 * 0.05 * w
        Bc[j + 1] = 1.0
        C[j] = 1.0
    A, B = obdsmc.c2d(Ac, Bc, Ts)
    return obdsmc.Model(A, B, C, Ts, name=f"modal beam n={n}")


def scaling_observer_poles(n):
    """``n`` observer poles: conjugate pairs ``r e^{+-i theta}``, ``r`` evenly from 0.5 to 0.8, ``theta`` from
    0.1 to 0.4 rad."""
    r = np.linspace(0.5, 0.8, n // 2)
    th = np.linspace(0.1, 0.4, n // 2)
    p = r * np.exp(1j * th)
    return list(np.concatenate([p, p.conj()]))


def scaling_workload(n, M, seed=SEED):
    """The workload of order ``n`` for ``--scaling``: n = 4 is :func:`standard_workload`; n = 2 the Section 4.3
    double integrator (``models.reduced_beam()``), n = 8, 12 :func:`modal_beam`; for those three the surface is
    ``lqsmc(A, B, I)`` and the observer poles :func:`scaling_observer_poles`. K, phi, delay, N as the standard."""
    if n == 4:
        return standard_workload(M, seed)
    m = obdsmc.models.reduced_beam() if n == 2 else modal_beam(n)
    G0 = obdsmc.lqsmc(m.A, m.B, np.eye(n))
    H = obdsmc.observer_gain(m.A, m.C, scaling_observer_poles(n))
    return workload_for(m, H, G0, M, seed=seed)


def workload_for(model, H, G0, M, *, N=N_STEPS, K=K_GAIN, phi=PHI, observer_delay=OBSERVER_DELAY, seed=SEED):
    """The sweep inputs for any design: a dict with every peer argument plus ``ctl``, ``model``, ``G0``, ``M``."""
    ctl = obdsmc.Controller(model, G0, H, K, phi)
    xd = obdsmc.xd_lqr(model, N)
    return {
        "A": model.A, "B": model.B, "C": model.C, "H": ctl.H, "Gs": surfaces(ctl.G, M, seed), "K": ctl.K,
        "phi": ctl.phi, "Ap": model.A, "Bp": model.B, "Cp": model.C, "xd": xd, "observer_delay": observer_delay,
        "ctl": ctl, "model": model, "G0": ctl.G, "M": M, "N": N, "seed": seed,
    }


def standard_workload(M=1_000_000, seed=SEED):
    """The standard workload: the Section 4.2 beam (printed damping sign, n = 4, Ts = 0.02), the observer at
    ``BEAM_OBSERVER_POLES``, ``G0 = lqsmc(A, B, I)``, M surfaces ``G0 * (1 + 0.01 xi_i)``, K = 0.25, phi = 1,
    one-sample observer-input delay, no input delay, the true plant equal to the design model,
    ``xd = xd_lqr(model, 250)``, zero initial states.

    Returns a dict with the peer arguments ``A, B, C, H, Gs, K, phi, Ap, Bp, Cp, xd, observer_delay`` and also
    ``ctl`` (the ``obdsmc.Controller`` with ``G0``), ``model``, ``G0``, ``M``, ``N``, ``seed``.
    """
    m = obdsmc.models.flexible_beam()
    H = obdsmc.observer_gain(m.A, m.C, BEAM_OBSERVER_POLES)
    G0 = obdsmc.lqsmc(m.A, m.B, np.eye(m.n))
    return workload_for(m, H, G0, M, seed=seed)


def peer_args(w, rows=None):
    """The positional arguments of a peer from a workload dict, optionally for a subset of the surfaces."""
    Gs = w["Gs"] if rows is None else w["Gs"][rows]
    return (w["A"], w["B"], w["C"], w["H"], Gs, w["K"], w["phi"], w["Ap"], w["Bp"], w["Cp"], w["xd"],
            w["observer_delay"])


def _common(A, B, C, H, Gs, K, phi, Ap, Bp, Cp, xd, observer_delay):
    A = np.ascontiguousarray(A, dtype=float)
    n = A.shape[0]
    B = np.ascontiguousarray(B, dtype=float).reshape(n)
    C = np.ascontiguousarray(C, dtype=float).reshape(n)
    H = np.ascontiguousarray(H, dtype=float).reshape(n)
    Gs = np.ascontiguousarray(Gs, dtype=float)
    if Gs.ndim != 2 or Gs.shape[1] != n:
        raise ValueError(f"Gs: must have shape (M, {n}), got {Gs.shape}")
    Ap = np.ascontiguousarray(Ap, dtype=float)
    npl = Ap.shape[0]
    Bp = np.ascontiguousarray(Bp, dtype=float).reshape(npl)
    Cp = np.ascontiguousarray(Cp, dtype=float).reshape(npl)
    xd = np.ascontiguousarray(xd, dtype=float)
    d = int(observer_delay)
    if d < 0:
        raise ValueError("observer_delay must be >= 0")
    F = A - np.outer(H, C)
    return A, B, C, H, Gs, float(K), float(phi), Ap, Bp, Cp, xd, d, F


# ---------------------------------------------------------------------------------------------------------------
# Peer 3: the per-simulation Python loop


def python_loop(A, B, C, H, Gs, K, phi, Ap, Bp, Cp, xd, observer_delay):
    """One ``obdsmc.simulate`` per surface; the metrics from the returned trajectory.

    The models are given ``Ts = 1`` (the loop does not depend on the sampling period). A run that ``simulate``
    flags as diverged gets ``nan`` metrics.
    """
    model = obdsmc.Model(A, B, C, 1.0)
    plant = obdsmc.Model(Ap, Bp, Cp, 1.0)
    Gs = np.asarray(Gs, dtype=float)
    ise = np.empty(Gs.shape[0])
    umax = np.empty(Gs.shape[0])
    yd = np.asarray(xd, dtype=float)[:-1] @ model.C
    for i, G in enumerate(Gs):
        ctl = obdsmc.Controller(model, G, H, K, phi)
        tr = obdsmc.simulate(ctl, xd, plant=plant, observer_delay=observer_delay)
        if tr.diverged:
            ise[i] = umax[i] = np.nan
            continue
        e = tr.y - yd
        ise[i] = e @ e
        umax[i] = np.max(np.abs(tr.u))
    return ise, umax


def reference_metrics(w, rows):
    """``python_loop`` on the given rows of a workload: the reference the peers are checked against."""
    return python_loop(*peer_args(w, rows))


# ---------------------------------------------------------------------------------------------------------------
# Peer 1: NumPy, vectorised across simulations


def numpy_vectorised(A, B, C, H, Gs, K, phi, Ap, Bp, Cp, xd, observer_delay, *, chunk=4096):
    """NumPy, vectorised across the M simulations; one Python loop over the N samples.

    Layout (chosen by measurement, see ``bench_sweep.py --numpy-variants``): the states are kept as (M, n)
    arrays in Fortran order, that is (n, M) C-contiguous blocks, so that every state component is a contiguous
    vector of M values. The shared linear maps are then one BLAS product each, written in place:

    - observer: ``[xh(k); u(k-1-d); y(k-1-d)] <- [A - HC | B | H] @ [xh(k-1); u(k-1-d); y(k-1-d)]``, one
      (n, n+2) x (n+2, M) product into a ping-pong buffer whose two last rows are the delay-line entries;
    - plant: ``x(k+1) = [Ap | Bp] @ [x(k); u(k)]``, one (n_p, n_p+1) x (n_p+1, M) product, ``u(k)`` written
      straight into the last row of the stacked plant buffer;
    - ``G_i xd(k)`` and ``G_i dxd(k)`` for all i: one (2, n) x (n, M) product;
    - ``y = Cp x``: one (1, n_p) x (n_p, M) product.

    The per-simulation dot products ``G_i xh`` and ``(A' G_i) xh`` are one ``einsum("kij,ij->kj")`` over the
    stacked (2, n, M) array ``[G; A'G]``; the rest are in-place ufuncs (``out=``) on preallocated (M,) vectors.
    Measured per call at M = 4096: that einsum 13.7 µs against 24.7 µs for ``multiply`` + ``sum(axis=1)`` and
    29.6 µs for n multiply-adds; the observer product 6.3 µs with ``matmul`` against 25.5 µs with ``einsum``.

    ``chunk`` (default 4096; ``None`` = all M at once, the literal one-loop form) splits the simulations into
    independent blocks of that many and runs them one after the other, each with its own Python loop over the
    samples. Measured on the 2-CPU bench VM at M = 1e5, sample-steps/s (two runs, both with other load on the
    machine): ``None`` 4.5e6 / 8.0e6 (1.6e7 with ``OPENBLAS_NUM_THREADS=1``: OpenBLAS threads the
    (4, 5) x (5, 1e5) product and loses), 16384 3.2e7 / 4.3e7, 4096 3.4e7 / 5.8e7, 1024 2.8e7 / 3.6e7. With 4096
    the ~20 working vectors of 32 KB stay in L2 while the ~25 NumPy calls per sample still amortise their
    Python overhead. The environment (OpenBLAS threads) is left alone.
    """
    A, B, C, H, Gs, K, phi, Ap, Bp, Cp, xd, d, F = _common(A, B, C, H, Gs, K, phi, Ap, Bp, Cp, xd, observer_delay)
    M = Gs.shape[0]
    if chunk is None or chunk >= M:
        return _numpy_block(A, B, C, H, Gs, K, phi, Ap, Bp, Cp, xd, d, F)
    ise = np.empty(M)
    umax = np.empty(M)
    for s in range(0, M, chunk):
        ise[s:s + chunk], umax[s:s + chunk] = _numpy_block(A, B, C, H, Gs[s:s + chunk], K, phi, Ap, Bp, Cp, xd, d,
                                                           F)
    return ise, umax


def _numpy_block(A, B, C, H, Gs, K, phi, Ap, Bp, Cp, xd, d, F):
    M, n = Gs.shape
    npl = Ap.shape[0]
    N = xd.shape[0] - 1
    # per-simulation constants, (n, M) layout
    GG = np.empty((2, n, M))
    GG[0] = Gs.T
    np.matmul(A.T, Gs.T, out=GG[1])             # A' G_i
    GT = GG[0]
    gb = Gs @ B                                   # G_i B
    # shared constants
    Fo = np.ascontiguousarray(np.hstack([F, B[:, None], H[:, None]]))    # (n, n+2)
    Pp = np.ascontiguousarray(np.hstack([Ap, Bp[:, None]]))              # (np, np+1)
    Cp2 = np.ascontiguousarray(Cp[None, :])                               # (1, np)
    XD2 = np.empty((N, 2, n))
    XD2[:, 0] = xd[:-1]
    XD2[:, 1] = xd[1:] - xd[:-1]
    yd = xd[:-1] @ C
    # state
    Z = [np.zeros((n + 2, M)), np.zeros((n + 2, M))]   # observer input: xh(k-1), u(k-1-d), y(k-1-d)
    S = [np.zeros((npl + 1, M)), np.zeros((npl + 1, M))]  # plant input: x(k), u(k)
    R = d + 1
    uring = np.zeros((R, M))
    yring = np.zeros((R, M))
    gd = np.empty((2, M))          # G xd(k), G dxd(k)
    gx = np.empty((2, M))          # G xh, G A xh
    y = np.empty((1, M))
    s = np.empty(M)
    t = np.empty(M)
    ise = np.zeros(M)
    umax = np.zeros(M)
    zc = 0
    sc = 0
    for k in range(N):
        Sc = S[sc]
        Sn = S[1 - sc]
        np.matmul(Cp2, Sc[:npl], out=y)                          # 1. y(k)
        if k >= 1:                                               # 2. observer
            slot = k % R                                         # u(k-1-d), y(k-1-d)
            Zc = Z[zc]
            Zc[n] = uring[slot]
            Zc[n + 1] = yring[slot]
            zc = 1 - zc
            np.matmul(Fo, Zc, out=Z[zc][:n])
        xh = Z[zc][:n]
        np.einsum("kij,ij->kj", GG, xh, out=gx)                  # G xh, G A xh
        np.matmul(XD2[k], GT, out=gd)                            # G xd(k), G dxd(k)
        np.subtract(gd[0], gx[0], out=s)                         # 3. s(k)
        np.divide(s, phi, out=s)
        np.clip(s, -1.0, 1.0, out=s)
        np.multiply(s, K, out=s)
        u = Sc[npl]
        np.subtract(gx[0], gx[1], out=u)
        np.add(u, gd[1], out=u)
        np.add(u, s, out=u)
        np.divide(u, gb, out=u)
        slot = k % R                                             # delay lines
        uring[slot] = u
        yring[slot] = y[0]
        np.matmul(Pp, Sc, out=Sn[:npl])                          # 4. plant
        sc = 1 - sc
        np.subtract(y[0], yd[k], out=t)                          # metrics
        np.multiply(t, t, out=t)
        np.add(ise, t, out=ise)
        np.abs(u, out=t)
        np.maximum(umax, t, out=umax)
    return ise, umax


# ---------------------------------------------------------------------------------------------------------------
# Peer 2: numba

_KERNELS = {}


def _kernel_source(n, npl, d, P):
    """Python source of the numba kernel for model order ``n``, plant order ``npl``, observer delay ``d`` and ``P``
    simulations interleaved per ``prange`` iteration.

    The loops over the small ranges (rows and columns of ``A - HC``, ``Ap``, the entries of ``G``, the delay
    line, the P simulations) are written out, so that every quantity of a simulation — state, estimate, delay
    line, the matrices' entries, the running metrics — is a scalar local (an SSA value, in registers). Each
    sum keeps the order of the loop ``acc = a_0 b_0; acc += a_1 b_1; ...``, so a simulation's arithmetic is the
    same whatever ``P``; LLVM's SLP vectoriser then packs the P simulations into SIMD registers.
    """
    out = []
    a = out.append
    a("def kernel(F, B, H, Ap, Bp, Cp, Gs, GAs, gbs, xd, dxd, yd, K, phi, ise, umax):")
    for i in range(n):
        for j in range(n):
            a(f"    f_{i}_{j} = F[{i}, {j}]")
        a(f"    b_{i} = B[{i}]")
        a(f"    h_{i} = H[{i}]")
    for i in range(npl):
        for j in range(npl):
            a(f"    ap_{i}_{j} = Ap[{i}, {j}]")
        a(f"    bp_{i} = Bp[{i}]")
        a(f"    cp_{i} = Cp[{i}]")
    a("    N = yd.shape[0]")
    a(f"    for grp in prange(Gs.shape[0] // {P}):")
    a(f"        i0 = grp * {P}")
    for p in range(P):
        for j in range(n):
            a(f"        g{p}_{j} = Gs[i0 + {p}, {j}]")
            a(f"        ga{p}_{j} = GAs[i0 + {p}, {j}]")
            a(f"        xh{p}_{j} = 0.0")
        for j in range(npl):
            a(f"        x{p}_{j} = 0.0")
        a(f"        gb{p} = gbs[i0 + {p}]")
        for r in range(d + 1):          # u{p}_r = u(k-1-r), y{p}_r = y(k-1-r) at the start of sample k
            a(f"        u{p}_{r} = 0.0")
            a(f"        y{p}_{r} = 0.0")
        a(f"        ise{p} = 0.0")
        a(f"        um{p} = 0.0")
    a("        for k in range(N):")
    for j in range(n):
        a(f"            xd_{j} = xd[k, {j}]")
        a(f"            dxd_{j} = dxd[k, {j}]")
    a("            ydk = yd[k]")
    for p in range(P):                 # 1. y(k)
        a(f"            yk{p} = " + " + ".join(f"cp_{j} * x{p}_{j}" for j in range(npl)))
    a("            if k >= 1:")        # 2. observer, from u(k-1-d), y(k-1-d)
    for p in range(P):
        for i in range(n):
            a(f"                t{p}_{i} = " + " + ".join(f"f_{i}_{j} * xh{p}_{j}" for j in range(n))
              + f" + u{p}_{d} * b_{i} + y{p}_{d} * h_{i}")
        for i in range(n):
            a(f"                xh{p}_{i} = t{p}_{i}")
    for p in range(P):                 # 3. sliding variable and law
        a(f"            gxd{p} = " + " + ".join(f"g{p}_{j} * xd_{j}" for j in range(n)))
        a(f"            gdxd{p} = " + " + ".join(f"g{p}_{j} * dxd_{j}" for j in range(n)))
        a(f"            gxh{p} = " + " + ".join(f"g{p}_{j} * xh{p}_{j}" for j in range(n)))
        a(f"            gaxh{p} = " + " + ".join(f"ga{p}_{j} * xh{p}_{j}" for j in range(n)))
        a(f"            z{p} = min(max((gxd{p} - gxh{p}) / phi, -1.0), 1.0)")
        a(f"            uk{p} = (gxh{p} - gaxh{p} + gdxd{p} + K * z{p}) / gb{p}")
        for r in range(d, 0, -1):      # delay line
            a(f"            u{p}_{r} = u{p}_{r - 1}")
            a(f"            y{p}_{r} = y{p}_{r - 1}")
        a(f"            u{p}_0 = uk{p}")
        a(f"            y{p}_0 = yk{p}")
        for i in range(npl):           # 4. plant
            a(f"            s{p}_{i} = " + " + ".join(f"ap_{i}_{j} * x{p}_{j}" for j in range(npl))
              + f" + uk{p} * bp_{i}")
        for i in range(npl):
            a(f"            x{p}_{i} = s{p}_{i}")
        a(f"            e{p} = yk{p} - ydk")  # metrics
        a(f"            ise{p} += e{p} * e{p}")
        a(f"            um{p} = max(um{p}, abs(uk{p}))")
    for p in range(P):
        a(f"        ise[i0 + {p}] = ise{p}")
        a(f"        umax[i0 + {p}] = um{p}")
    return "\n".join(out) + "\n"


def numba_kernel(n, npl, d, P=4, *, fastmath=False, slp=True):
    """The jitted kernel (lazily compiled: the first call compiles). Cached per argument tuple in this process."""
    key = (n, npl, d, P, fastmath, slp)
    if key not in _KERNELS:
        import numba

        ns = {"prange": numba.prange}
        src = _kernel_source(n, npl, d, P)
        exec(compile(src, f"<sweep_peers numba kernel n={n} npl={npl} d={d} P={P}>", "exec"), ns)
        _KERNELS[key] = numba.njit(parallel=True, fastmath=fastmath, cache=False, boundscheck=False,
                                   error_model="numpy")(ns["kernel"])
    return _KERNELS[key]


def numba_prange(A, B, C, H, Gs, K, phi, Ap, Bp, Cp, xd, observer_delay, *, P=4, fastmath=False, slp=True):
    """numba: ``@njit(parallel=True, fastmath=False, cache=False)``, ``prange`` over groups of ``P``
    simulations; no allocation inside the kernel (everything per simulation is a scalar local).

    The kernel source is generated for the (n, n_p, d, P) at hand (see :func:`_kernel_source`), that is
    numba/LLVM know every small loop bound and the small loops are written out. This measurably helps (M = 4e4,
    one thread, CPU-ns per sample-step on the bench VM): the plain loop with the state in small per-thread
    arrays and ``for j in range(n)`` loops, 18-20 ns; the same with (n, 8) or (n, 16) lane-interleaved arrays,
    16-17 ns; the written-out kernel with P = 1, 14 ns; P = 4 without SLP, 13-14 ns; P = 4 with SLP, 5.2 ns
    (P = 2: 8.2, P = 8: 5.3, P = 16: 6.2).

    ``slp`` turns on LLVM's SLP vectoriser (``numba.config.SLP_VECTORIZE``, off by default in numba) while
    the kernel compiles; that is what packs the P simulations into AVX registers. It does not reorder any
    floating-point operation of a simulation (``fastmath`` stays off: no contraction into FMA, no
    reassociation), so the results are those of the scalar loop. ``error_model="numpy"`` drops the
    ZeroDivisionError branch of ``/`` (``G B`` and ``phi`` are non-zero here). ``fastmath=True`` is offered for
    comparison only (about 20 % faster, FMA contraction; results differ in the last bits).

    The first call for a given (n, n_p, d, P, fastmath, slp) compiles: time it separately. The surfaces are
    padded to a multiple of P with copies of the last one (their results are dropped).
    """
    import numba

    A, B, C, H, Gs, K, phi, Ap, Bp, Cp, xd, d, F = _common(A, B, C, H, Gs, K, phi, Ap, Bp, Cp, xd, observer_delay)
    M, n = Gs.shape
    npl = Ap.shape[0]
    P = int(P)
    Mp = -(-M // P) * P
    if Mp != M:
        Gs = np.concatenate([Gs, np.repeat(Gs[-1:], Mp - M, axis=0)])
    GAs = np.ascontiguousarray(Gs @ A)          # (A' G_i)' = G_i A
    gbs = np.ascontiguousarray(Gs @ B)
    dxd = np.ascontiguousarray(xd[1:] - xd[:-1])
    yd = np.ascontiguousarray(xd[:-1] @ C)
    ise = np.empty(Mp)
    umax = np.empty(Mp)
    kernel = numba_kernel(n, npl, d, P, fastmath=fastmath, slp=slp)
    args = (F, B, H, Ap, Bp, Cp, Gs, GAs, gbs, xd, dxd, yd, K, phi, ise, umax)
    if kernel.signatures:
        kernel(*args)
    else:                                       # first call: compile with the SLP setting asked for
        saved = numba.config.SLP_VECTORIZE
        numba.config.SLP_VECTORIZE = int(slp)
        try:
            kernel(*args)
        finally:
            numba.config.SLP_VECTORIZE = saved
    return ise[:M], umax[:M]


def numba_simple(A, B, C, H, Gs, K, phi, Ap, Bp, Cp, xd, observer_delay):
    """The plain numba loop, for comparison: ``prange`` over blocks of simulations, one simulation at a time,
    the state in small per-block arrays allocated outside the kernel, ``for j in range(n)`` loops (n not
    known at compile time), numba's default settings apart from ``error_model="numpy"``. Several times slower
    than :func:`numba_prange` (``bench_sweep.py --numba-variants`` measures it)."""
    import numba

    A, B, C, H, Gs, K, phi, Ap, Bp, Cp, xd, d, F = _common(A, B, C, H, Gs, K, phi, Ap, Bp, Cp, xd, observer_delay)
    M, n = Gs.shape
    npl = Ap.shape[0]
    R = d + 1
    nblocks = max(1, min(M, 64 * numba.get_num_threads()))
    per_block = -(-M // nblocks)
    nblocks = -(-M // per_block)
    scratch = np.zeros((nblocks, 6, max(n, npl, R)))
    ise = np.empty(M)
    umax = np.empty(M)
    _simple_kernel()(F, B, H, Ap, Bp, Cp, Gs, np.ascontiguousarray(Gs @ A), Gs @ B, xd,
                     np.ascontiguousarray(xd[1:] - xd[:-1]), np.ascontiguousarray(xd[:-1] @ C), K, phi, R,
                     per_block, scratch, ise, umax)
    return ise, umax


def _simple_kernel():
    if "simple" in _KERNELS:
        return _KERNELS["simple"]
    import numba
    from numba import prange

    @numba.njit(parallel=True, cache=False, error_model="numpy")
    def kernel(F, B, H, Ap, Bp, Cp, Gs, GAs, gbs, xd, dxd, yd, K, phi, R, per_block, scratch, ise, umax):
        n = F.shape[0]
        npl = Ap.shape[0]
        N = yd.shape[0]
        M = Gs.shape[0]
        for blk in prange(scratch.shape[0]):
            sc = scratch[blk]
            x, xt, xh, xht, ur, yr = sc[0], sc[1], sc[2], sc[3], sc[4], sc[5]
            for m in range(blk * per_block, min(M, (blk + 1) * per_block)):
                G = Gs[m]
                GA = GAs[m]
                gb = gbs[m]
                sc[:, :] = 0.0
                acc_ise = 0.0
                acc_umax = 0.0
                head = 0
                for k in range(N):
                    y = 0.0
                    for j in range(npl):
                        y += Cp[j] * x[j]
                    if k >= 1:
                        for i in range(n):
                            acc = 0.0
                            for j in range(n):
                                acc += F[i, j] * xh[j]
                            xht[i] = acc + ur[head] * B[i] + yr[head] * H[i]
                        for i in range(n):
                            xh[i] = xht[i]
                    gxd = 0.0
                    gdxd = 0.0
                    gxh = 0.0
                    gaxh = 0.0
                    for j in range(n):
                        gxd += G[j] * xd[k, j]
                        gdxd += G[j] * dxd[k, j]
                        gxh += G[j] * xh[j]
                        gaxh += GA[j] * xh[j]
                    z = min(max((gxd - gxh) / phi, -1.0), 1.0)
                    u = (gxh - gaxh + gdxd + K * z) / gb
                    ur[head] = u
                    yr[head] = y
                    head += 1
                    if head == R:
                        head = 0
                    for i in range(npl):
                        acc = 0.0
                        for j in range(npl):
                            acc += Ap[i, j] * x[j]
                        xt[i] = acc + u * Bp[i]
                    for i in range(npl):
                        x[i] = xt[i]
                    e = y - yd[k]
                    acc_ise += e * e
                    acc_umax = max(acc_umax, abs(u))
                ise[m] = acc_ise
                umax[m] = acc_umax

    _KERNELS["simple"] = kernel
    return kernel


PEERS = {"numpy_vectorised": numpy_vectorised, "numba_prange": numba_prange, "python_loop": python_loop}


def check_peer(peer, w, rows=slice(0, 20), rtol=1e-9):
    """Max relative difference of ``peer`` against ``obdsmc.simulate`` (via :func:`python_loop`) on ``rows`` of
    workload ``w``: returns ``(ok, (d_ise, d_max_abs_u))``."""
    ref = reference_metrics(w, rows)
    got = peer(*peer_args(w, rows))
    d = tuple(float(np.max(np.abs(g - r) / np.maximum(np.abs(r), 1e-300))) for g, r in zip(got, ref))
    return all(np.isfinite(x) and x <= rtol for x in d), d
