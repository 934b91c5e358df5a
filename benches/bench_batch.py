"""Benchmark: batched surface designs on the Section 4.1 beam (n = 4).

    python3 benches/bench_batch.py [--rows 200000]

Times ``obdsmc.lqsmc_batch`` on random diagonal weights (log-uniform in [1e-2, 1e4]) and
``obdsmc.place_g_batch`` on random real pole sets (uniform in [-0.9, 0.9]), and checks a few rows against the
single-design calls (bit for bit). Prints designs per second; uses every core rayon finds (``RAYON_NUM_THREADS``
to change it). A benchmark, not a test: the numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

import obdsmc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=200_000)
    args = ap.parse_args(argv)
    m = obdsmc.models.flexible_beam()
    rng = np.random.default_rng(0)
    Q = 10 ** rng.uniform(-2, 4, size=(args.rows, 4))
    P = rng.uniform(-0.9, 0.9, size=(args.rows, 3))
    print(f"{os.cpu_count()} CPUs, RAYON_NUM_THREADS={os.environ.get('RAYON_NUM_THREADS', '(unset)')}, "
          f"loadavg {os.getloadavg()[0]:.2f}, {args.rows} rows")
    for name, f, single, data in [
        ("lqsmc_batch", lambda A, B, d: obdsmc.lqsmc_batch(A, B, diagonals=d),
         lambda r: obdsmc.lqsmc(m.A, m.B, np.diag(r)), Q),
        ("place_g_batch", obdsmc.place_g_batch, lambda r: obdsmc.place_g(m.A, m.B, r), P),
    ]:
        f(m.A, m.B, data[:1000])  # warm up the thread pool
        best = np.inf
        for _ in range(3):
            t = time.perf_counter()
            G = f(m.A, m.B, data)
            best = min(best, time.perf_counter() - t)
        for i in (0, len(data) // 2, len(data) - 1):
            if not np.array_equal(G[i], single(data[i])):
                print(f"{name}: row {i} differs from the single design", file=sys.stderr)
                return 1
        print(f"  {name:14s} {len(data) / best:12,.0f} designs/s   (best of 3: {best * 1e3:.1f} ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
