#!/usr/bin/env python3
"""Solver time of the certificates against the order of the lifted loop.

This is a benchmark, not a test: run it as a script (``python benches/bench_certify.py``), pytest does not collect
it. It needs the extra ``obdsmc[certify]`` (cvxpy, clarabel).

Cases: the Section 4.1 flexible beam (n = 4) with the full-model ``lqsmc`` design (Q = diag(7000, 250, 1, 1),
K = 0.25, phi = 1) and the Section 4.2 observer, with ``d`` samples of observer delay and the predicting observer
(which keeps this loop stable for every ``d``; without it the loop is unstable from ``d = 2``): the lifted loop has
order ``N = n_p + n + (m + p) d = 8 + 2 d``; ``d = 0, 2, 8, 14`` give ``N = 8, 12, 24, 36``. For each, the time of
:func:`obdsmc.band` (disturbance 1e-3), of :func:`obdsmc.region_of_attraction` (``u_max = 5``, the position and
its estimate as directions) and whether the certificate was verified, with its LMI order ``2 N + 2 m``.

Timing: the wall time of one call (the solver dominates; ``--repeat`` calls, the minimum reported). The first
call includes importing cvxpy (a few seconds).

Measured (2026-12-25, AMD EPYC, 2 cores shared with other jobs), two formulations measured one after the other, solver seconds
at N = 8 / 12 / 24 / 36:

- a single solve (in the Lyapunov ball's coordinates, one cone per sector region and per direction, a cone
  for ``W > 0``; load average 11.7 falling to 8.9): 1.10 / 2.17 / 65.5 / 414 s, radii at N = 36 4.32, 4.19;
- this module's (two solves, the second in the first solution's coordinates; directions at one common scale; the
  sector regions and the directions in one cone; load average 7.9 rising to 9.8): 0.48 / 1.11 / 28.1 / 115 s,
  radii at N = 36 9.61, 8.19.

cvxpy's canonicalisation takes 0.1-0.2 s of these; the rest is Clarabel's iterations (about 20 for the loose
first solve and 30 for the second, against 60-90 for the single solve, whose objective crept on with the
residuals inflated by the unscaled directions), each dominated by the factorisation of the dense block of the
decrease LMI (order ``2 N + 2 m``): about 0.55 s at N = 24 on this machine, growing like ``N^6``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

import obdsmc

BEAM_OBSERVER_POLES = [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j]


def beam_controller() -> obdsmc.Controller:
    beam = obdsmc.models.flexible_beam()
    H = obdsmc.observer_gain(beam.A, beam.C, BEAM_OBSERVER_POLES)
    return obdsmc.Controller(beam, obdsmc.lqsmc(beam.A, beam.B, np.diag([7000.0, 250, 1, 1])), H, 0.25, 1.0)


def best(f, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--delays", type=int, nargs="+", default=[0, 2, 8, 14])
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    ctl = beam_controller()
    print(f"# {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"obdsmc {obdsmc.__version__}, load average {os.getloadavg()[0]:.1f}")
    print(f"{'d':>3} {'N':>4} {'LMI':>4} {'band [s]':>9} {'roa [s]':>9} {'solver [s]':>10} certified  radii")
    dirs = np.zeros((2, 8))
    dirs[0, 3] = 1.0  # tip position, estimate zero
    dirs[1, 7] = 1.0  # its estimate alone
    for d in args.delays:
        tb, b = best(lambda: obdsmc.band(ctl, 1e-3, observer_delay=d, predictor=True), args.repeat)
        tr, c = best(lambda: obdsmc.region_of_attraction(ctl, u_max=5.0, observer_delay=d, predictor=True,
                                                             directions=dirs),
                     args.repeat)
        n = 8 + 2 * d
        rad = ", ".join(f"{r:.3g}" for r in c.radii) if c.certified else c.reason
        print(f"{d:>3} {n:>4} {2 * n + 2:>4} {tb:>9.3f} {tr:>9.2f} {c.solve_time:>10.2f} {str(c.certified):>9}  {rad}",
              flush=True)
    print(f"# load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
