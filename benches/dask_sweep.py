"""A 10^8-simulation sweep on a Dask cluster, checked against the local kernel on a sample of points.

    python3 benches/dask_sweep.py                       # a LocalCluster of 2 worker processes, 10^8 simulations
    python3 benches/dask_sweep.py --points 1e6          # a smaller grid
    python3 benches/dask_sweep.py --scheduler tcp://host:8786   # an existing cluster (obdsmc on every worker)

The grid is the standard workload's beam controller with three Cartesian axes, so that nothing large is sent
to the workers: 10^4 surfaces ``G0 (1 + 0.01 xi)`` (seed 20261212) x 100 sliding gains ``K`` in [0.05, 0.5] x
100 boundary layers ``phi`` in [0.5, 2], one sample of observer delay, 250 samples, metrics ``ise`` and
``max_abs_u``. ``obdsmc.sweep(..., executor=client.get_executor())`` splits it into chunks (``--chunk``, default
2·10^6 points), each worker runs the Rust kernel on its chunks, and the gathered arrays are the result. Then
2000 random points are recomputed locally with ``obdsmc.sweep`` and must agree bit for bit; the script exits 1
if they do not. Needs the ``test`` extra (``distributed``).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numpy as np

import obdsmc
from obdsmc.reproduce import BEAM_OBSERVER_POLES


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=float, default=1e8, help="simulations (rounded to 10^4 x K x phi; 1e8)")
    ap.add_argument("--chunk", type=float, default=2e6, help="points per task (2e6)")
    ap.add_argument("--scheduler", default=None, help="address of a running Dask scheduler (default: LocalCluster)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes of the LocalCluster (2)")
    args = ap.parse_args(argv)
    import distributed

    m = obdsmc.models.flexible_beam()
    H = obdsmc.observer_gain(m.A, m.C, BEAM_OBSERVER_POLES)
    G0 = obdsmc.lqsmc(m.A, m.B, np.eye(4))
    ctl = obdsmc.Controller(m, G0, H, 0.25, 1.0)
    xd = obdsmc.xd_lqr(m, 250)
    per = max(1, int(round((args.points / 1e4) ** 0.5)))
    Gs = G0 * (1 + 0.01 * np.random.default_rng(20261212).standard_normal((10_000, 4)))
    grid = {"G": Gs, "K": np.linspace(0.05, 0.5, per), "phi": np.linspace(0.5, 2.0, per)}
    total = 10_000 * per * per
    kw = dict(grid=grid, observer_delay=1, metrics=["ise", "max_abs_u"])
    print(f"machine: {platform.platform()}, {os.cpu_count()} logical CPUs; obdsmc {obdsmc.__version__}, "
          f"dask.distributed {distributed.__version__}; kernel {obdsmc._core.simd_level()}")
    if args.scheduler:
        client = distributed.Client(args.scheduler)
        cluster = None
    else:
        cluster = distributed.LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                                           dashboard_address=None, silence_logs=40)
        client = distributed.Client(cluster)
    try:
        workers = client.nthreads()
        print(f"cluster: {len(workers)} workers, {sum(workers.values())} threads; grid {total:,} simulations "
              f"(10,000 G x {per} K x {per} phi) x 250 samples, chunks of {int(args.chunk):,}")
        t0 = time.perf_counter()
        res = obdsmc.sweep(ctl, xd, executor=client.get_executor(), chunk_size=int(args.chunk), progress=True, **kw)
        dt = time.perf_counter() - t0
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    print(f"sweep: {total:,} simulations in {dt:.1f} s: {total / dt:.3g} simulations/s, "
          f"{total * 250 / dt:.3g} sample-steps/s; {int(res.diverged.sum()):,} diverged")
    best = res.argmin("ise")
    print(f"best ise {res['ise'][best]:.6g} at G row {best[0]}, K = {grid['K'][best[1]]:.4g}, "
          f"phi = {grid['phi'][best[2]]:.4g}")
    # Check: random points recomputed locally (each a one-point sweep) must agree bit for bit.
    rng = np.random.default_rng(1)
    idx = [tuple(int(rng.integers(n)) for n in res.shape) for _ in range(2000)]
    sub = obdsmc.sweep(ctl, xd, grid={"G": Gs[[i[0] for i in idx]], "K": grid["K"][[i[1] for i in idx]],
                                      "phi": grid["phi"][[i[2] for i in idx]]}, zip=True, observer_delay=1,
                       metrics=["ise", "max_abs_u"])
    bad = 0
    for j, i in enumerate(idx):
        for k in ("ise", "max_abs_u"):
            if res[k][i].tobytes() != sub[k][j].tobytes():
                bad += 1
    print(f"check: {len(idx)} random points recomputed locally: {'all bit-identical' if not bad else f'{bad} differ'}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
