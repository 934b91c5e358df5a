"""Benchmark: the cost of per-channel metrics in a sweep, and that a sweep without them costs what it did.

The standard workload (``sweep_peers.standard_workload``, the beam) on M = 200,000 surfaces, one thread,
``metrics=("ise", "max_abs_u")``: process CPU time of ``obdsmc.sweep``, best of 7, plain and with
``per_channel=True`` (the columns ``ise[0]`` and ``max_abs_u[0]`` as well).

    python3 benches/bench_sweep_channels.py

This is a benchmark, not a test: the numbers depend on the machine and its load.
"""

import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import obdsmc  # noqa: E402
import sweep_peers  # noqa: E402

M = 200_000


def best_cpu(w, **kw):
    best = float("inf")
    for _ in range(7):
        t = time.process_time()
        obdsmc.sweep(w["ctl"], w["xd"], grid={"G": w["Gs"]}, observer_delay=1, metrics=("ise", "max_abs_u"),
                     threads=1, **kw)
        best = min(best, time.process_time() - t)
    return best


def main():
    w = sweep_peers.standard_workload(M=M)
    steps = M * (w["xd"].shape[0] - 1)
    plain = best_cpu(w)
    per = best_cpu(w, per_channel=True)
    print(f"plain        {steps / plain:.4g} sample-steps per CPU-second ({plain:.3f} s)")
    print(f"per_channel  {steps / per:.4g} sample-steps per CPU-second ({per:.3f} s): {plain / per:.2f}x of plain")
    print(f"load average at end: {list(os.getloadavg())}")


if __name__ == "__main__":
    main()
