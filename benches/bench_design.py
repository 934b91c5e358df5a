#!/usr/bin/env python3
"""Single-call latency of ``obdsmc.place_g`` and ``obdsmc.lqsmc`` from Python, against a NumPy/python-control peer.

This is a benchmark, not a test: run it as a script (``python benches/bench_design.py``), pytest does not collect it.

Cases (Section 3.5 and Section 4.2 of the thesis):

- the flexible beam of Section 4.1 (n = 4), discretised at Ts = 0.02 s with ``obdsmc.c2d``:
  ``place_g`` with poles [0.5, 0.6, 0.7] (4.2.3), ``lqsmc`` with Q = I and Q = diag(7000, 250, 1, 1) (4.2.4);
- the 3x3 worked examples of Section 3.5: ``place_g`` with poles [0.1, 0.8], ``lqsmc`` with Q = diag(1, 10, 100).

The peer is a line-by-line NumPy/python-control transcription of the appendix routines ``place_g.m`` and
``lqsmc.m``: ``Cx = ctrb(A, B)``, ``n = rank(Cx)``, ``pol = real(poly(eig(A)))``, the companion ``Aw``,
``T = Cx inv(Cw)``, ``F = acker(A11, A12, DP)`` or ``dlqr(Ahat, A12, Qhat, Q22)``, ``G = [F 1] inv(T)``.

Before timing, every case is checked: obdsmc and the peer must agree to ``RTOL`` (relative 2-norm) or the script
exits with status 1. If mpmath is installed, both are also compared with a 60-digit evaluation of the same
formulas (on the same float64 inputs), which shows which side any disagreement comes from.

Timing: ``timeit`` with an auto-ranged ``number`` (the smallest 1, 2, 5, 10, ... whose loop takes >= 0.2 s, 0.02 s
with ``--quick``), ``repeat`` 7 (3 with ``--quick``), the repeats of obdsmc, _core and the peer interleaved. The table reports the MINIMUM over the repeats of the time per
call (the usual timeit convention: the least-disturbed run); the median is written to ``--json`` as well.
Besides the public functions, the extension entry points ``obdsmc._core.place_g`` / ``obdsmc._core.lqsmc`` are
timed on pre-converted arrays, so the Python-side cost (argument validation in ``obdsmc._validate``) can be told
apart from the PyO3 call plus the Rust work (whose pure-Rust share ``cargo bench --bench design`` measures).

The environment is left as it is (``OPENBLAS_CORETYPE`` and thread variables are printed, not set).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import timeit

import numpy as np

import obdsmc
from obdsmc import _core
from obdsmc.models import flexible_beam_continuous

try:
    import control
except ImportError:  # the peer needs python-control (the package's "bench" extra)
    sys.exit("bench_design.py: python-control is required for the peer (pip install 'control>=0.10')")

try:
    import mpmath
except ImportError:
    mpmath = None

#: Agreement required between obdsmc and the peer, ‖G_obdsmc - G_peer‖₂ / ‖G_peer‖₂. The beam with Q = I is the
#: hardest case: cond₁(T) ≈ 4.5e4 and the reduced LQ loop has poles at 0.983 ± 0.0098i; there the two disagree by
#: several 1e-9 (the peer is about 5e-9 from the 60-digit value), so the bound is a little above 1e-8.
RTOL = 5e-8
#: The latency target for one obdsmc call (µs).
TARGET_US = 5.0
TS = 0.02


# --------------------------------------------------------------------------------------------------------------
# Peer: the appendix routines in NumPy / python-control.
# --------------------------------------------------------------------------------------------------------------


def _peer_canonical(A, B):
    """The first seven lines shared by place_g.m and lqsmc.m."""
    B = np.reshape(B, (-1, 1))
    Cx = control.ctrb(A, B)
    n = np.linalg.matrix_rank(Cx)  # n = rank(Cx) (controllability assumed)
    pol = np.real(np.poly(np.linalg.eigvals(A)))
    Aw = np.vstack([np.hstack([np.zeros((n - 1, 1)), np.eye(n - 1)]), np.fliplr(-pol[1 : n + 1].reshape(1, -1))])
    Bw = np.vstack([np.zeros((n - 1, 1)), [[1.0]]])
    Cw = control.ctrb(Aw, Bw)
    T = Cx @ np.linalg.inv(Cw)
    return n, Aw, T


def peer_place_g(A, B, DP):
    n, Aw, T = _peer_canonical(A, B)
    A11 = Aw[: n - 1, : n - 1]
    A12 = Aw[: n - 1, n - 1 :]
    F = control.acker(A11, A12, DP)
    return (np.hstack([np.reshape(F, (1, -1)), [[1.0]]]) @ np.linalg.inv(T)).ravel()


def peer_lqsmc(A, B, Q):
    n, Aw, T = _peer_canonical(A, B)
    A11 = Aw[: n - 1, : n - 1]
    A12 = Aw[: n - 1, n - 1 :]
    Qw = T.T @ Q @ T
    Qw = (Qw + Qw.T) / 2  # symmetric to the last bit: python-control's dlqr refuses an asymmetric Q
    Q11 = Qw[: n - 1, : n - 1]
    Q12 = Qw[: n - 1, n - 1 :]
    Q21 = Q12.T
    Q22 = Qw[n - 1 :, n - 1 :]
    iQ22 = np.linalg.inv(Q22)
    Qhat = Q11 - Q12 @ iQ22 @ Q21
    Qhat = (Qhat + Qhat.T) / 2  # and so must the reduced weight be
    Ahat = A11 - A12 @ iQ22 @ Q21
    gain, _, _ = control.dlqr(Ahat, A12, Qhat, Q22)
    F = gain + iQ22 @ Q21
    return (np.hstack([F, [[1.0]]]) @ np.linalg.inv(T)).ravel()


# --------------------------------------------------------------------------------------------------------------
# 60-digit reference (accuracy only, never timed): the same formulas in mpmath, T built from A T = T Aw.
# --------------------------------------------------------------------------------------------------------------


def _mp_canonical(A, B):
    mp = mpmath.mp
    n = A.shape[0]
    a = mp.matrix(A.tolist())
    b = mp.matrix(np.reshape(B, (-1, 1)).tolist())
    # Faddeev–LeVerrier: det(sI - A) = s^n + c[1] s^(n-1) + ... + c[n]
    c, Mk = [mp.mpf(1)], mp.zeros(n, n)
    for k in range(1, n + 1):
        Mk = a * Mk + c[-1] * mp.eye(n)
        AM = a * Mk
        c.append(-sum(AM[i, i] for i in range(n)) / k)
    Aw = mp.zeros(n, n)
    for i in range(n - 1):
        Aw[i, i + 1] = 1
    for j in range(n):
        Aw[n - 1, j] = -c[n - j]
    T, t = mp.zeros(n, n), b  # t_n = B, t_(j-1) = A t_j + a_(j-1) B
    for j in range(n, 0, -1):
        for i in range(n):
            T[i, j - 1] = t[i]
        t = a * t + c[n - j + 1] * b
    return n, Aw, T


def _mp_surface(row, T):
    G = row * T**-1
    return np.array([float(G[0, j]) for j in range(T.rows)])


def ref_place_g(A, B, DP):
    mp = mpmath.mp
    with mp.workdps(60):
        n, Aw, T = _mp_canonical(A, B)
        m = n - 1
        A11, A12 = Aw[0:m, 0:m], Aw[0:m, m:n]
        p = mp.eye(m)  # p(A11) for the desired polynomial (real poles or conjugate pairs)
        for z in DP:
            p = p * (A11 - mp.mpc(z) * mp.eye(m))
        p = p.apply(mp.re)
        C = mp.zeros(m, m)
        v = A12
        for j in range(m):
            for i in range(m):
                C[i, j] = v[i]
            v = A11 * v
        e = mp.zeros(1, m)
        e[0, m - 1] = 1
        F = e * C**-1 * p  # Ackermann
        row = mp.zeros(1, n)
        for j in range(m):
            row[0, j] = F[0, j]
        row[0, m] = 1
        return _mp_surface(row, T)


def ref_lqsmc(A, B, Q):
    mp = mpmath.mp
    with mp.workdps(60):
        n, Aw, T = _mp_canonical(A, B)
        m = n - 1
        Qw = T.T * mp.matrix(Q.tolist()) * T
        Q11, Q12, Q22 = Qw[0:m, 0:m], Qw[0:m, m:n], Qw[m, m]
        A11, A12 = Aw[0:m, 0:m], Aw[0:m, m:n]
        Qh, Ah = Q11 - Q12 * Q12.T / Q22, A11 - A12 * Q12.T / Q22
        # Structure-preserving doubling to 50 digits.
        Ak, Gk, Hk = Ah, A12 * A12.T / Q22, Qh
        for _ in range(200):
            W = (mp.eye(m) + Gk * Hk) ** -1
            Ak, Gk, Hn = Ak * W * Ak, Gk + Ak * W * Gk * Ak.T, Hk + Ak.T * Hk * W * Ak
            done = mp.mnorm(Hn - Hk, 1) <= mp.mpf(10) ** -50 * mp.mnorm(Hn, 1)
            Hk = Hn
            if done:
                break
        P = Hk
        K = (A12.T * P * Ah) / (Q22 + (A12.T * P * A12)[0, 0])
        F = K + Q12.T / Q22
        row = mp.zeros(1, n)
        for j in range(m):
            row[0, j] = F[0, j]
        row[0, m] = 1
        return _mp_surface(row, T)


# --------------------------------------------------------------------------------------------------------------
# Cases, machine, timing.
# --------------------------------------------------------------------------------------------------------------


def cases():
    Ab, Bb = obdsmc.c2d(*flexible_beam_continuous()[:2], TS)
    A3 = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]])
    B3 = np.array([1.0, 2, 3])
    # (routine, case label, A, B, third argument as a user passes it, the same pre-converted for _core)
    out = [
        ("place_g", "beam n=4, poles [0.5,0.6,0.7]", Ab, Bb, [0.5, 0.6, 0.7]),
        ("place_g", "3x3, poles [0.1,0.8]", A3, B3, [0.1, 0.8]),
        ("lqsmc", "beam n=4, Q=I", Ab, Bb, np.eye(4)),
        ("lqsmc", "beam n=4, Q=diag(7000,250,1,1)", Ab, Bb, np.diag([7000.0, 250, 1, 1])),
        ("lqsmc", "3x3, Q=diag(1,10,100)", A3, B3, np.diag([1.0, 10, 100])),
    ]
    result = []
    for routine, label, A, B, arg in out:
        core_arg = np.asarray(arg, dtype=np.complex128) if routine == "place_g" else arg
        result.append((routine, label, A, B, arg, core_arg))
    return result


def machine():
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    env = {k: os.environ.get(k) for k in ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    import scipy

    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "nproc": usable,
        "python": platform.python_version() + " (" + platform.python_implementation() + ")",
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "control": control.__version__,
        "mpmath": mpmath.__version__ if mpmath else None,
        "obdsmc": obdsmc.__version__,
        "env": env,
        "blas": _blas_info(),
        "loadavg_start": os.getloadavg(),
    }


def _blas_info():
    """BLAS libraries and their thread counts, if threadpoolctl is installed (read only, nothing is changed)."""
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return None
    return [
        f"{d.get('internal_api')} {d.get('version')} ({d.get('prefix')}) num_threads={d.get('num_threads')}"
        for d in threadpool_info()
        if d.get("user_api") == "blas"
    ]


def autorange(timer, min_time):
    """The smallest ``number`` in 1, 2, 5, 10, 20, ... whose loop takes at least ``min_time`` (Timer.autorange's rule)."""
    number = 1
    while True:
        for mult in (1, 2, 5):
            if timer.timeit(number * mult) >= min_time:
                return number * mult
        number *= 10


def measure(fns, repeat, min_time):
    """timeit each callable of ``fns`` (a dict) with its own auto-ranged ``number``, ``repeat`` times, the repeats
    interleaved (a, b, c, a, b, c, ...) so that a burst of other load hits all of them alike.
    Returns ``{key: (number, [seconds per call of each repeat])}``."""
    timers = {k: timeit.Timer(f) for k, f in fns.items()}
    numbers = {k: autorange(t, min_time) for k, t in timers.items()}
    per = {k: [] for k in fns}
    for _ in range(repeat):
        for k, t in timers.items():
            per[k].append(t.timeit(numbers[k]) / numbers[k])
    return {k: (numbers[k], per[k]) for k in fns}


def relerr(x, ref):
    return float(np.linalg.norm(np.asarray(x) - ref) / np.linalg.norm(ref))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="short run: 0.02 s per timing loop, repeat 3")
    ap.add_argument("--json", metavar="PATH", help="write machine, checks and timings to PATH")
    args = ap.parse_args(argv)
    repeat, min_time = (3, 0.02) if args.quick else (7, 0.2)

    info = machine()
    print("machine")
    for k in ("platform", "cpu", "nproc", "python", "numpy", "scipy", "control", "mpmath", "obdsmc"):
        print(f"  {k:9s} {info[k]}")
    print("  env       " + ", ".join(f"{k}={v if v is not None else '(unset)'}" for k, v in info["env"].items()))
    if info["blas"]:
        print("  blas      " + "; ".join(info["blas"]))
    print("  loadavg   %.2f %.2f %.2f (other work on the machine inflates the times, the peer's most)" % info["loadavg_start"])
    print()

    # ---- agreement -------------------------------------------------------------------------------------------
    rows = []
    failed = []
    print(f"agreement (relative 2-norm; obdsmc vs peer must be <= {RTOL:.0e})")
    head = f"  {'routine':8s} {'case':32s} {'obdsmc vs peer':>15s}"
    if mpmath:
        head += f" {'obdsmc vs mp60':>15s} {'peer vs mp60':>13s}"
    print(head)
    for routine, label, A, B, arg, core_arg in cases():
        ours = getattr(obdsmc, routine)(A, B, arg)
        B2 = np.asarray(B, float).reshape(-1, 1)
        core = getattr(_core, routine)(A, B2, core_arg, "canonical")[0][0]
        peer = (peer_place_g if routine == "place_g" else peer_lqsmc)(A, B, arg)
        # The entry point is timed on the default route (method="auto", which may take the regular route); its
        # canonical route must give the public canonical route's bits.
        canonical = getattr(obdsmc, routine)(A, B, arg, method="canonical")
        if not np.array_equal(canonical, core):
            failed.append(f"{routine} {label}: obdsmc.{routine}(method='canonical') and obdsmc._core.{routine} differ")
        d = relerr(ours, peer)
        row = {"routine": routine, "case": label, "G_obdsmc": ours.tolist(), "G_peer": peer.tolist(), "rel_diff": d}
        line = f"  {routine:8s} {label:32s} {d:15.2e}"
        if mpmath:
            ref = (ref_place_g if routine == "place_g" else ref_lqsmc)(A, B, arg)
            row["rel_err_obdsmc_mp60"], row["rel_err_peer_mp60"] = relerr(ours, ref), relerr(peer, ref)
            line += f" {row['rel_err_obdsmc_mp60']:15.2e} {row['rel_err_peer_mp60']:13.2e}"
        print(line)
        if not (d <= RTOL):
            failed.append(f"{routine} {label}: obdsmc {ours} vs peer {peer}, relative difference {d:.3e} > {RTOL:.0e}")
        rows.append((row, routine, A, B, arg, core_arg))
    if failed:
        print("\nERROR: obdsmc and the peer disagree; not timing.", file=sys.stderr)
        for f in failed:
            print("  " + f, file=sys.stderr)
        return 1
    print()

    # ---- timing ------------------------------------------------------------------------------------------------
    print(
        f"timing: timeit, auto-ranged number (loop >= {min_time} s), repeat {repeat}; "
        f"repeats interleaved; µs per call, MINIMUM over the repeats"
    )
    hdr = (
        f"  {'routine':8s} {'case':32s} {'obdsmc':>8s} {'peer':>9s} {'peer/obdsmc':>11s} "
        f"{'<=' + format(TARGET_US, 'g') + ' µs':>8s} {'_core':>7s} {'py-side':>7s}"
    )
    print(hdr)
    print("  " + "-" * (len(hdr) - 2))
    results = []
    for row, routine, A, B, arg, core_arg in rows:
        pub, core_fn = getattr(obdsmc, routine), getattr(_core, routine)
        B2 = np.asarray(B, float).reshape(-1, 1)
        peer_fn = peer_place_g if routine == "place_g" else peer_lqsmc
        fns = {
            "obdsmc": lambda: pub(A, B, arg),
            "core": lambda: core_fn(A, B2, core_arg, "auto"),
            "peer": lambda: peer_fn(A, B, arg),
        }
        t = {
            k: {"number": number, "repeat": repeat, "min_us": min(per) * 1e6, "median_us": float(np.median(per)) * 1e6}
            for k, (number, per) in measure(fns, repeat, min_time).items()
        }
        ob, pe, co = t["obdsmc"]["min_us"], t["peer"]["min_us"], t["core"]["min_us"]
        row.update(
            timings=t,
            ratio_peer_over_obdsmc=pe / ob,
            meets_target=ob <= TARGET_US,
            python_side_us=ob - co,
        )
        results.append(row)
        print(
            f"  {routine:8s} {row['case']:32s} {ob:8.2f} {pe:9.1f} {pe / ob:10.0f}x "
            f"{'yes' if ob <= TARGET_US else 'NO':>8s} {co:7.2f} {ob - co:7.2f}"
        )
    print(
        "\n  obdsmc  = obdsmc.<routine>(A, B, poles-list / Q): public API with its default method='auto' (for one"
        "\n            input the regular route, and the canonical one too where the regular estimate exceeds 1e-9),"
        "\n            validation in Python"
        "\n  peer    = NumPy/python-control transcription of the appendix routine"
        "\n  _core   = obdsmc._core.<routine>(A, B (n, 1), ..., 'auto') on float64 / complex128 arrays: PyO3 + Rust"
        "\n  py-side = obdsmc - _core: the Python wrapper's share"
    )
    info["loadavg_end"] = os.getloadavg()
    print("  loadavg at the end: %.2f %.2f %.2f" % info["loadavg_end"])
    met = all(r["meets_target"] for r in results)
    print(f"\ntarget <= {TARGET_US:g} µs per obdsmc call: {'met in every case' if met else 'NOT met in every case'}")

    if args.json:
        with open(args.json, "w") as fh:
            json.dump(
                {
                    "machine": info,
                    "settings": {"repeat": repeat, "min_time_s": min_time, "statistic": "min", "rtol": RTOL, "target_us": TARGET_US},
                    "results": results,
                },
                fh,
                indent=2,
            )
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
