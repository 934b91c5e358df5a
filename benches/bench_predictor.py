"""What the predicting observer costs per sample as the observer delay grows: ``simulate`` of the beam
(Section 4.1, the 4.2.1 observer, ``lqsmc(Q = I)``, K = 0.25, phi = 1) over N samples with ``predictor=True``
and ``observer_delay = d``, against the same run without the predictor.

    python3 benches/bench_predictor.py [--steps 20000] [--delays 1 4 16 100 1000 10000] [--repeat 3]

With the running sum (``rust/sim/predictor.rs``) the time per sample stays flat in ``d``; with the direct sum it
grew linearly (``d`` matrix-vector products a sample).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import obdsmc
from obdsmc.reproduce import BEAM_OBSERVER_POLES


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--delays", type=int, nargs="+", default=[1, 4, 16, 100, 1000, 10000])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    m = obdsmc.models.flexible_beam()
    H = obdsmc.observer_gain(m.A, m.C, BEAM_OBSERVER_POLES)
    ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.eye(4)), H, 0.25, 1.0)
    xd = obdsmc.xd_lqr(m, args.steps)  # a unit step in the output (a zero reference would decay into subnormals)
    print(f"simulate, beam, N = {args.steps:,} samples; best of {args.repeat}; ns per sample")
    print(f"{'d':>7s} {'no predictor':>13s} {'predictor':>11s}")
    for d in args.delays:
        row = []
        for pred in (False, True):
            best = float("inf")
            for _ in range(args.repeat):
                t = time.perf_counter()
                obdsmc.simulate(ctl, xd, observer_delay=d, predictor=pred,
                                divergence_bound=1e300)
                best = min(best, time.perf_counter() - t)
            row.append(best / args.steps * 1e9)
        print(f"{d:7d} {row[0]:13.1f} {row[1]:11.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
