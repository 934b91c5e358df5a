"""What each loop option costs a sweep: the standard workload (see ``sweep_peers.standard_workload``) with one
option changed at a time, throughput relative to the plain run.

    python3 benches/bench_sweep_options.py [--M 200000] [--threads N] [--repeat 5]

Variants: white measurement noise and a white input disturbance (each simulation draws its own Gaussian
streams), a two-sample plant-input delay, every metric instead of two, a per-point plant (a ``"plant"`` axis of
two plants, so the kernel loads the plant per lane instead of broadcasting one), an actuator limit, and the
model orders 2, 8 (specialised at compile time) and 12 (sized at run time) from ``sweep_peers.scaling_workload``.
Each variant is timed alternately with the plain run (minimum of the repeats, and per CPU-second).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import obdsmc  # noqa: E402
import sweep_peers as sp  # noqa: E402

N_STEPS = 250


def timed(fn, repeat):
    best = best_cpu = float("inf")
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        fn()
        best, best_cpu = min(best, time.perf_counter() - t), min(best_cpu, time.process_time() - c)
    return best, best_cpu


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--M", type=int, default=200_000)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    w = sp.standard_workload(M=args.M)
    ctl, xd, Gs, model = w["ctl"], w["xd"], w["Gs"], w["model"]
    plain = dict(grid={"G": Gs}, observer_delay=1, metrics=("ise", "max_abs_u"), threads=args.threads)
    other = obdsmc.Model(model.A * 0.999, model.B, model.C, model.Ts)
    half = len(Gs) // 2
    variants = {
        "white noise, 1e-3": dict(plain, noise=1e-3),
        "white disturbance, 1e-2": dict(plain, disturbance=1e-2),
        "input delay 2": dict(plain, input_delay=2),
        "every metric": dict(plain, metrics=None),
        "actuator limit 10": dict(plain, u_max=10.0),
        "plant axis (per-lane plant)": dict(plain, grid={"G": Gs[:half], "plant": [model, other]}),
    }
    print(f"obdsmc.sweep, standard workload, M = {args.M:,}, {N_STEPS} samples, threads = {args.threads or 'all'}, "
          f"vector unit {obdsmc._core.simd_level()[0]}; {args.repeat} alternating repeats, minimum")
    print(f"{'variant':32s} {'sample-steps/s':>15s} {'per CPU-s':>12s} {'vs plain':>9s}")
    steps = args.M * N_STEPS
    base_t, base_c = timed(lambda: obdsmc.sweep(ctl, xd, **plain), args.repeat)
    print(f"{'plain (ise, max_abs_u)':32s} {steps / base_t:15.3e} {steps / base_c:12.3e} {1.0:9.2f}")
    for name, kw in variants.items():
        t, c = timed(lambda: obdsmc.sweep(ctl, xd, **kw), args.repeat)
        b, _ = timed(lambda: obdsmc.sweep(ctl, xd, **plain), 1)
        base_t = min(base_t, b)
        print(f"{name:32s} {steps / t:15.3e} {steps / c:12.3e} {base_t / t:9.2f}")
    for n in (2, 8, 12):
        s = sp.scaling_workload(n, args.M)
        kw = dict(grid={"G": s["Gs"]}, observer_delay=1, metrics=("ise", "max_abs_u"), threads=args.threads)
        t, c = timed(lambda: obdsmc.sweep(s["ctl"], s["xd"], **kw), args.repeat)
        print(f"{'order n = ' + str(n):32s} {steps / t:15.3e} {steps / c:12.3e} {base_t / t:9.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
