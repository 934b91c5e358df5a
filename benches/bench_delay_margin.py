"""Benchmark: ``delay_margin`` of the thesis's beam designs up to 10 000 samples of delay.

The workload is the Section 4.2 beam (printed damping sign, c2d at 20 ms), the observer of Section 4.2.1 and the
three surfaces of Sections 4.2.3-4.2.4 (the manual ``place_g`` poles, ``lqsmc`` with ``Q = I`` and with
``Q = diag(7000, 250, 1, 1)``), and the beam sampled at 1 ms with the LQ surface (a margin of hundreds of samples,
beyond the exact scan), each for the three delay placements. ``delay_margin(..., max_delay=10_000)`` uses the
frequency response of the delay-free loop and confirms its answer by exact root counts at the first unstable
delay and its neighbours (or at 10 000 when no delay is unstable). Two first-order loops at 1 kHz that are not the
beam show the cost of confirmations at thousands of samples: a margin of 4707 samples, and a loop gain below one
(stable for every delay, confirmed at 10 000). The exact scan (``rho=True``) is timed at its largest ``max_delay`` on the beam (146
samples, loop order 300) as the reference, and every margin below that is checked to agree with it first.

    python3 benches/bench_delay_margin.py [--quick]

Target: every call at ``max_delay=10_000`` under one second. This is a benchmark, not a test: the numbers depend
on the machine and its load.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

import obdsmc

OBSERVER = [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j]


def designs():
    m = obdsmc.models.flexible_beam()
    H = obdsmc.observer_gain(m.A, m.C, OBSERVER)
    out = {
        "manual": obdsmc.Controller(m, obdsmc.place_g(m.A, m.B, [0.5, 0.6, 0.7]), H, 0.3, 1.0),
        "lq_identity": obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.eye(4)), H, 0.25, 1.0),
        "lq_diag": obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([7000.0, 250, 1, 1])), H, 0.25, 1.0),
    }
    fast = obdsmc.models.flexible_beam(Ts=0.001)
    Hf = obdsmc.observer_gain(fast.A, fast.C, np.exp(np.log(np.array(OBSERVER)) / 20))
    out["lq_diag at 1 ms"] = obdsmc.Controller(fast, obdsmc.lqsmc(fast.A, fast.B, np.diag([7000.0, 250, 1, 1])),
                                                Hf, 0.01, 1.0)
    # Not the beam: a first-order loop at 1 kHz whose margin is in the thousands (4707 samples), and one whose loop
    # gain stays below one (stable for every delay): the exact confirmations at thousands of samples.
    slow = obdsmc.Model([[0.9999]], [0.001], [1.0], 0.001)
    out["first order, slow"] = obdsmc.Controller(slow, [1.0], [0.9999 - 0.999], 1 - 0.9995, 1.0)
    out["first order, gain below 1"] = obdsmc.Controller(slow, [1.0], [0.9999 - 0.9995], 1 - 0.9998, 1.0)
    return out


def best_of(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one repeat, no exact scan at 146 samples")
    args = ap.parse_args()
    repeats = 1 if args.quick else 3
    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, obdsmc {obdsmc.__version__}")
    print("| design | delay | margin (samples) | first unstable | confirmed at | seconds, max_delay = 10 000 |")
    print("|---|---|---:|---:|---|---:|")
    worst = 0.0
    for name, ctl in designs().items():
        for kind in ("observer", "input", "computation"):
            secs, dm = best_of(lambda: obdsmc.delay_margin(ctl, kind=kind, max_delay=10_000), repeats)
            assert dm.method == "frequency"
            if dm.first_unstable is not None and dm.first_unstable <= 20:
                ref = obdsmc.delay_margin(ctl, kind=kind, max_delay=20, rho=True)
                assert ref.margin == dm.margin, (name, kind, ref.margin, dm.margin)
            worst = max(worst, secs)
            at = ", ".join(str(c[0]) for c in dm.checks)
            print(f"| {name} | {kind} | {dm.margin} | {dm.first_unstable} | {at} | {secs:.3f} |")
    print(f"\nslowest call at max_delay = 10 000: {worst:.3f} s (target < 1 s: {'met' if worst < 1 else 'MISSED'})")
    if not args.quick:
        ctl = designs()["lq_diag"]
        secs, scan = best_of(lambda: obdsmc.delay_margin(ctl, max_delay=146, rho=True), 1)
        fast = obdsmc.delay_margin(ctl, max_delay=146, rho=False)
        assert scan.margin == fast.margin
        print(f"exact scan, lq_diag, observer delay, max_delay = 146 (order 300): {secs:.2f} s; "
              f"the frequency response at the same max_delay: {best_of(lambda: obdsmc.delay_margin(ctl, max_delay=146, rho=False), 3)[0]:.3f} s")


if __name__ == "__main__":
    main()
