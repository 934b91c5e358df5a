"""Benchmark: one 250-step closed-loop simulation from Python, obdsmc against a NumPy implementation.

The workload is the thesis's Section 4.2 beam (printed damping sign, c2d), the observer of Section 4.2.1, the
LQ surface ``lqsmc(Phi, Gamma, I)`` with K = 0.25, phi = 1, a one-sample observer-input delay and the
``xd_lqr`` step reference, 250 samples. The peer is the same loop written with NumPy, one sample at a time
(the way a NumPy user would write it: vector operations inside a Python loop over samples). Both are checked
to agree before anything is timed.

    python3 benches/bench_simulate.py [--quick]

This is a benchmark, not a test: the numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import timeit

import numpy as np

import obdsmc


def workload():
    m = obdsmc.models.flexible_beam()
    H = obdsmc.observer_gain(m.A, m.C, [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j])
    G = obdsmc.lqsmc(m.A, m.B, np.eye(4))
    ctl = obdsmc.Controller(m, G, H, 0.25, 1.0)
    xd = obdsmc.xd_lqr(m, 250)
    return ctl, xd


def numpy_loop(ctl, xd, observer_delay=1):
    """The loop of rust/sim/step.rs in NumPy: returns u."""
    m = ctl.model
    A, B, C, H, G = m.A, m.B, m.C, ctl.H, ctl.G
    F = A - np.outer(H, C)
    GB = G @ B
    IA = np.eye(m.n) - A
    steps = xd.shape[0] - 1
    x = np.zeros(m.n)
    xh = np.zeros(m.n)
    u = np.zeros(steps)
    y = np.zeros(steps)
    for k in range(steps):
        y[k] = C @ x
        if k >= 1:
            j = k - 1 - observer_delay
            uo, yo = (u[j], y[j]) if j >= 0 else (0.0, 0.0)
            xh = F @ xh + B * uo + H * yo
        s = G @ (xd[k] - xh)
        u[k] = (G @ (IA @ xh + xd[k + 1] - xd[k]) + ctl.K * min(1.0, max(-1.0, s / ctl.phi))) / GB
        x = A @ x + B * u[k]
    return u


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter timing loops")
    args = ap.parse_args(argv)
    ctl, xd = workload()
    tr = obdsmc.simulate(ctl, xd, observer_delay=1)
    u_ref = numpy_loop(ctl, xd)
    err = np.max(np.abs(tr.u - u_ref)) / np.max(np.abs(u_ref))
    print(f"machine: {platform.platform()}, {cpu_model()}, {os.cpu_count()} CPUs; Python {sys.version.split()[0]}, "
          f"NumPy {np.__version__}, obdsmc {obdsmc.__version__}; loadavg {os.getloadavg()[0]:.2f}")
    print(f"agreement: max |u_obdsmc - u_numpy| / max |u| = {err:.2e}")
    if not err < 1e-12:
        print("obdsmc and the NumPy loop disagree; not timing", file=sys.stderr)
        return 1
    repeat = 3 if args.quick else 7
    t_ob = min(timeit.repeat(lambda: obdsmc.simulate(ctl, xd, observer_delay=1), number=200 if args.quick else 2000,
                             repeat=repeat)) / (200 if args.quick else 2000)
    t_np = min(timeit.repeat(lambda: numpy_loop(ctl, xd), number=5 if args.quick else 30, repeat=repeat)) / (
        5 if args.quick else 30)
    print("one 250-step simulation (timeit, minimum of the repeats):")
    print(f"  obdsmc.simulate  {t_ob * 1e6:9.1f} µs   ({250 / t_ob / 1e6:.2f} M sample-steps/s)")
    print(f"  NumPy loop       {t_np * 1e6:9.1f} µs   ({250 / t_np / 1e6:.4f} M sample-steps/s)")
    print(f"  ratio NumPy / obdsmc = {t_np / t_ob:.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
