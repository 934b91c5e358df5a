"""Benchmark: a parameter sweep of the OBDSMC loop, obdsmc.sweep against numba, NumPy and a Python loop.

The standard workload (see ``sweep_peers.standard_workload``): the Section 4.2 beam (printed damping sign,
n = 4, Ts = 0.02), the observer at ``BEAM_OBSERVER_POLES``, ``G0 = lqsmc(A, B, I)``, M = 1,000,000 surfaces
``G_i = G0 (1 + 0.01 xi_i)`` (``xi_i`` standard normal, ``default_rng(20261212)``), K = 0.25, phi = 1, a
one-sample observer-input delay, the true plant equal to the model, ``xd = xd_lqr(model, 250)``, zero initial
states; per simulation ``ise = sum_k (y(k) - C xd(k))^2`` and ``max_abs_u = max_k |u(k)|``.

    python3 benches/bench_sweep.py [--quick] [--threads N] [--json out.json] [--scaling] [--simd avx2]
                                   [--numpy-variants] [--numba-variants] [--M M] [--numpy-M M] [--loop-M M]

Runs, in one process:
  (a) ``obdsmc.sweep(ctl, xd, grid={"G": Gs}, observer_delay=1, metrics=("ise", "max_abs_u"), threads=N)``
      on all M (skipped with a notice if this obdsmc has no ``sweep``);
  (b) ``sweep_peers.numba_prange`` on all M (the first call, which compiles, is timed separately);
  (c) ``sweep_peers.numpy_vectorised`` on a smaller M (default 1e5), throughput per simulation;
  (d) ``sweep_peers.python_loop`` (one ``obdsmc.simulate`` per surface) on a small M (default 200).
Every implementation is first checked against ``obdsmc.simulate`` on the first 20 surfaces (relative
difference <= 1e-9 on both metrics); on a disagreement nothing is timed and the exit status is 1. After the
timing, the full results of (a), (b) and (c) are compared with each other on their common rows.

Timing: each implementation is called once per repeat, the repeats alternate between the implementations,
and the minimum is reported (timeit convention); the median is in the JSON file. ``--threads N`` is passed to
``obdsmc.sweep`` and also sets numba's thread count (default: numba's default, the CPU count); NumPy and the
Python loop are single-threaded (apart from whatever OpenBLAS does; its thread variables are printed).

``--simd avx2`` measures an AVX2-only CPU on a CPU with AVX-512: obdsmc's kernel is capped at its AVX2 path
(``OBDSMC_SIMD=avx2``) and numba compiles for an AMD Zen 2 with its AVX2 feature set (``NUMBA_CPU_NAME``,
``NUMBA_CPU_FEATURES``, set before numba is imported); the printout says which path each ran.

This is a benchmark, not a test: the numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import obdsmc  # noqa: E402
import sweep_peers as sp  # noqa: E402

RTOL = 1e-9
CHECK_ROWS = 20
METRICS = ("ise", "max_abs_u")
TARGET_THROUGHPUT = 2e8
TARGET_VS_NUMBA = 5.0
TARGET_VS_NUMPY = 20.0
ENV_VARS = ("OPENBLAS_NUM_THREADS", "OPENBLAS_CORETYPE", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
            "NUMBA_NUM_THREADS", "NUMBA_THREADING_LAYER", "RAYON_NUM_THREADS", "OBDSMC_SIMD", "NUMBA_CPU_NAME",
            "NUMBA_CPU_FEATURES")
#: LLVM's target for numba under ``--simd avx2``: an AMD Zen 2 (AVX2 and FMA, no AVX-512), the features given
#: explicitly so that none of the host's AVX-512 ones are added.
AVX2_CPU = ("znver2", "+64bit,+adx,+aes,+avx,+avx2,+bmi,+bmi2,+cx16,+f16c,+fma,+fxsr,+lzcnt,+mmx,+movbe,+pclmul,"
                      "+popcnt,+prfchw,+rdrnd,+rdseed,+sahf,+sha,+sse,+sse2,+sse3,+sse4.1,+sse4.2,+sse4a,+ssse3,"
                      "+xsave,+xsavec,+xsaveopt,+xsaves")


# ---------------------------------------------------------------------------------------------------------------
# machine


from bench_simulate import cpu_model  # noqa: E402  (the same machine description as the other benches)


def loadavg():
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def machine_info(numba):
    info = {
        "platform": platform.platform(),
        "cpu": cpu_model(),
        "logical_cpus": os.cpu_count(),
        "affinity_cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "obdsmc": getattr(obdsmc, "__version__", "?"),
        "obdsmc_has_sweep": hasattr(obdsmc, "sweep"),
        "obdsmc_simd": f"{os.environ.get('OBDSMC_SIMD', 'auto')} (the CPU's widest: {obdsmc._core.simd_level()[0]})",
        "numba": None if numba is None else numba.__version__,
        "env": {k: os.environ.get(k) for k in ENV_VARS},
    }
    if numba is not None:
        import llvmlite

        info["llvmlite"] = llvmlite.__version__
        info["numba_threads"] = numba.get_num_threads()
        info["numba_default_threads"] = numba.config.NUMBA_NUM_THREADS
    return info


# ---------------------------------------------------------------------------------------------------------------
# implementations


def run_sweep(w, Gs, threads):
    res = obdsmc.sweep(w["ctl"], w["xd"], grid={"G": Gs}, observer_delay=w["observer_delay"], metrics=METRICS,
                       threads=threads)
    return np.asarray(res["ise"]), np.asarray(res["max_abs_u"])


def rel_diff(a, b):
    """Max over rows of |a - b| / max(|b|, 1e-300), for each metric; nan where either is not finite."""
    out = []
    for x, y in zip(a, b):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.shape != y.shape:
            return [float("inf")] * len(a)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            out.append(float("nan"))
            continue
        out.append(float(np.max(np.abs(x - y) / np.maximum(np.abs(y), 1e-300))))
    return out


def agrees(d):
    return all(np.isfinite(v) and v <= RTOL for v in d)


def fmt_rate(r):
    return "      -     " if r is None else f"{r:12.4g}"


def time_alternating(jobs, repeat):
    """``jobs``: name -> (callable, sample_steps). Calls each once per repeat, alternating; returns two dicts
    name -> list: wall-clock seconds and process CPU seconds (all threads)."""
    times = {name: [] for name in jobs}
    cpu = {name: [] for name in jobs}
    for _ in range(repeat):
        for name, (f, _) in jobs.items():
            c0 = time.process_time()
            t0 = time.perf_counter()
            f()
            times[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
    return times, cpu


def number_for(f, min_time):
    """The smallest 1, 2, 5, 10, ... calls of ``f`` taking at least ``min_time`` (timeit's autorange)."""
    number = 1
    while True:
        for m in (1, 2, 5):
            t0 = time.perf_counter()
            for _ in range(number * m):
                f()
            if time.perf_counter() - t0 >= min_time:
                return number * m
        number *= 10


# ---------------------------------------------------------------------------------------------------------------
# the main comparison


def main_comparison(args, numba, report):
    M, M_np, M_loop = args.M, args.numpy_M, args.loop_M
    Mmax = max(M, M_np, M_loop, CHECK_ROWS)
    t0 = time.perf_counter()
    w = sp.standard_workload(Mmax)
    N = w["N"]
    Gs = w["Gs"]
    print(f"workload: {w['model']!r}, N = {N} samples, observer_delay = {w['observer_delay']}, K = {w['K']}, "
          f"phi = {w['phi']}; surfaces G0 (1 + 0.01 xi), seed {w['seed']}; built in {time.perf_counter() - t0:.1f} s")
    print(f"sizes: obdsmc.sweep and numba M = {M:,}; NumPy M = {M_np:,}; Python loop M = {M_loop:,}")
    have_sweep = hasattr(obdsmc, "sweep")
    if not have_sweep:
        print("obdsmc.sweep not available")

    # --- agreement on the first CHECK_ROWS surfaces, before anything is timed
    rows = slice(0, CHECK_ROWS)
    ref = sp.reference_metrics(w, rows)
    checks = {}
    compile_time = None
    if have_sweep:
        checks["obdsmc.sweep"] = rel_diff(run_sweep(w, Gs[rows], args.threads), ref)
    if numba is not None:
        t0 = time.perf_counter()
        got = sp.numba_prange(*sp.peer_args(w, rows))
        compile_time = time.perf_counter() - t0
        checks["numba"] = rel_diff(got, ref)
    checks["NumPy"] = rel_diff(sp.numpy_vectorised(*sp.peer_args(w, rows)), ref)
    checks["python_loop"] = [0.0, 0.0]   # it is the reference
    print(f"agreement with obdsmc.simulate on the first {CHECK_ROWS} surfaces (max relative difference; "
          f"bound {RTOL:g}):")
    ok = True
    for name, d in checks.items():
        good = agrees(d)
        ok &= good
        print(f"  {name:14s} ise {d[0]:.2e}   max_abs_u {d[1]:.2e}   {'ok' if good else 'DISAGREE'}")
    if np.ptp(ref[1]) <= 1e-12 * np.max(np.abs(ref[1])):
        print(f"  (max_abs_u is the same for every surface of this workload, {ref[1][0]:.10g}: it is |u(0)|, and "
              "with x0 = xh0 = 0 and xd(1) - xd(0) along B, u(0) = G dxd(0) / (G B) does not depend on G; ise is "
              "the discriminating metric)")
    if compile_time is not None:
        print(f"numba: first call (compilation + {CHECK_ROWS} simulations) {compile_time:.2f} s, excluded from the "
              f"timings; {numba.get_num_threads()} threads, threading layer {numba.threading_layer()}")
    report["checks"] = checks
    report["numba_compile_s"] = compile_time
    if not ok:
        print("the implementations disagree; not timing", file=sys.stderr)
        return 1

    # --- timing
    jobs = {}
    res = {}
    if have_sweep:
        def job_sweep():
            res["obdsmc.sweep"] = run_sweep(w, Gs[:M], args.threads)
        jobs["obdsmc.sweep"] = (job_sweep, M * N)
    if numba is not None:
        def job_numba():
            res["numba"] = sp.numba_prange(*sp.peer_args(w, slice(0, M)))
        jobs["numba"] = (job_numba, M * N)

    def job_numpy():
        res["NumPy"] = sp.numpy_vectorised(*sp.peer_args(w, slice(0, M_np)))
    jobs["NumPy"] = (job_numpy, M_np * N)

    def job_loop():
        res["python_loop"] = sp.python_loop(*sp.peer_args(w, slice(0, M_loop)))
    jobs["python_loop"] = (job_loop, M_loop * N)

    print(f"timing: {args.repeat} alternating repeats, one call each, minimum reported ...", flush=True)
    times, cpu = time_alternating(jobs, args.repeat)
    rates = {}
    print(f"{'implementation':16s} {'M':>10s} {'best s':>9s} {'median s':>9s} {'sample-steps/s':>15s} "
          f"{'µs per sim':>11s} {'CPU s':>8s} {'per CPU-s':>10s}")
    for name, (_, steps) in jobs.items():
        best = min(times[name])
        rates[name] = steps / best
        m_here = steps // N
        print(f"{name:16s} {m_here:10,d} {best:9.3f} {statistics.median(times[name]):9.3f} {rates[name]:15.4g} "
              f"{best / m_here * 1e6:11.3f} {min(cpu[name]):8.3f} {steps / min(cpu[name]):10.4g}")
    print("  (CPU s: process CPU time of the fastest-CPU repeat, all threads; 'per CPU-s' = sample-steps per "
          "CPU-second, which other load on the machine disturbs less than the wall clock)")
    print(f"  (NumPy and the Python loop ran on M = {M_np:,} and {M_loop:,}: their sample-steps/s is a "
          f"per-simulation throughput, extrapolated to M = {M:,})")

    # --- cross-check of the full results
    cross = {}
    names = [k for k in ("obdsmc.sweep", "numba", "NumPy", "python_loop") if k in res]
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            m_common = min(len(res[a][0]), len(res[b][0]))
            d = rel_diff([x[:m_common] for x in res[a]], [x[:m_common] for x in res[b]])
            cross[f"{a} vs {b}"] = {"rows": m_common, "ise": d[0], "max_abs_u": d[1]}
    print("full results compared on their common rows (max relative difference):")
    for k, v in cross.items():
        print(f"  {k:28s} rows {v['rows']:>9,}  ise {v['ise']:.2e}  max_abs_u {v['max_abs_u']:.2e}")
    report["cross_checks"] = cross

    # --- ratios and targets
    targets = []
    if have_sweep:
        r_ob = rates["obdsmc.sweep"]
        print("ratios (obdsmc.sweep throughput / peer throughput):")
        for peer in ("numba", "NumPy", "python_loop"):
            if peer in rates:
                print(f"  obdsmc / {peer:12s} {r_ob / rates[peer]:10.1f}x")
        targets.append(("throughput >= 2e8 sample-steps/s", r_ob, TARGET_THROUGHPUT))
        if "numba" in rates:
            targets.append(("obdsmc >= 5x numba", r_ob / rates["numba"], TARGET_VS_NUMBA))
        targets.append(("obdsmc >= 20x NumPy", r_ob / rates["NumPy"], TARGET_VS_NUMPY))
        print("targets:")
        for label, value, target in targets:
            print(f"  {label:34s} {value:12.4g}   {'MET' if value >= target else 'MISSED'} "
                  f"(factor {value / target:.2f} of the target)")
    else:
        print("targets: not evaluated (obdsmc.sweep not available); peer throughputs above")
    report["timings"] = {name: {"M": jobs[name][1] // N, "sample_steps": jobs[name][1], "seconds": times[name],
                                "cpu_seconds": cpu[name],
                                "best_s": min(times[name]), "median_s": statistics.median(times[name]),
                                "sample_steps_per_s": rates[name]} for name in jobs}
    report["targets"] = [{"target": lbl, "value": v, "bound": t, "met": v >= t} for lbl, v, t in targets]
    bad = [k for k, v in cross.items() if not agrees([v["ise"], v["max_abs_u"]])]
    if bad:
        print(f"full results disagree: {', '.join(bad)}", file=sys.stderr)
        return 1
    return 0


# ---------------------------------------------------------------------------------------------------------------
# --numpy-variants: the chunk size of the NumPy peer


def numpy_variants(args, report):
    M = args.numpy_M
    w = sp.standard_workload(M)
    chunks = [None, 16384, 4096, 1024]
    jobs = {str(c): ((lambda c=c: sp.numpy_vectorised(*sp.peer_args(w), chunk=c)), M * w["N"]) for c in chunks}
    print(f"NumPy peer, chunk sizes, M = {M:,} ({args.repeat} alternating repeats):")
    times, _ = time_alternating(jobs, args.repeat)
    out = {}
    for name, (_, steps) in jobs.items():
        out[name] = steps / min(times[name])
        print(f"  chunk {name:>6s}: {out[name]:10.4g} sample-steps/s")
    report["numpy_variants"] = out


# ---------------------------------------------------------------------------------------------------------------
# --numba-variants: what the numba peer's choices are worth


def numba_variants(args, numba, report):
    if numba is None:
        return
    M = args.numpy_M
    w = sp.standard_workload(M)
    variants = {
        "numba_prange (P=4, SLP, no fastmath)": lambda a: sp.numba_prange(*a),
        "numba_prange fastmath=True": lambda a: sp.numba_prange(*a, fastmath=True),
        "numba_prange slp=False": lambda a: sp.numba_prange(*a, slp=False),
        "numba_prange P=1": lambda a: sp.numba_prange(*a, P=1),
        "numba_prange P=8": lambda a: sp.numba_prange(*a, P=8),
        "numba_simple (arrays, range(n) loops)": lambda a: sp.numba_simple(*a),
    }
    rows = slice(0, CHECK_ROWS)
    ref = sp.reference_metrics(w, rows)
    jobs = {}
    print(f"numba variants, M = {M:,}, {numba.get_num_threads()} threads ({args.repeat} alternating repeats; "
          f"first call compiles, excluded):")
    checks = {}
    for name, f in variants.items():
        t0 = time.perf_counter()
        checks[name] = rel_diff(f(sp.peer_args(w, rows)), ref)
        checks[name].append(time.perf_counter() - t0)
        jobs[name] = ((lambda f=f: f(sp.peer_args(w))), M * w["N"])
    times, _ = time_alternating(jobs, args.repeat)
    out = {}
    for name, (_, steps) in jobs.items():
        out[name] = {"sample_steps_per_s": steps / min(times[name]), "check": checks[name][:2],
                     "compile_s": checks[name][2]}
        print(f"  {name:40s} {out[name]['sample_steps_per_s']:10.4g} sample-steps/s   compile {checks[name][2]:5.1f} s"
              f"   vs simulate ise {checks[name][0]:.1e}")
    report["numba_variants"] = out


# ---------------------------------------------------------------------------------------------------------------
# --scaling: obdsmc.sweep throughput against n and M


def scaling(args, report):
    if not hasattr(obdsmc, "sweep"):
        print("scaling: obdsmc.sweep not available")
        return 0
    repeat = 2 if args.quick else 3
    min_time = 0.05 if args.quick else 0.2
    out = {"n": [], "M": []}
    status = 0

    def measure(w, Gs):
        f = lambda: run_sweep(w, Gs, args.threads)  # noqa: E731
        f()                                   # warm-up (allocations, thread pool)
        number = number_for(f, min_time)
        best = min(_timed(f, number) for _ in range(repeat)) / number
        return best, number

    # order n at fixed M
    M_n = 20_000 if args.quick else 100_000
    print(f"scaling with the order n (M = {M_n:,}, N = 250, observer_delay = 1; n = 2: models.reduced_beam(); "
          f"n = 8, 12: sweep_peers.modal_beam; lqsmc(Q = I), observer poles at radii 0.5-0.8):")
    for n in (2, 4, 8, 12):
        w = sp.scaling_workload(n, M_n)
        ref = sp.reference_metrics(w, slice(0, CHECK_ROWS))
        got = run_sweep(w, w["Gs"][:CHECK_ROWS], args.threads)
        d = rel_diff(got, ref)
        div = bool(np.any(~np.isfinite(ref[0])))
        best, number = measure(w, w["Gs"])
        rate = M_n * w["N"] / best
        flag = "ok" if agrees(d) and not div else ("DIVERGED" if div else "DISAGREE")
        if flag != "ok":
            status = 1
        print(f"  n = {n:2d}: {rate:12.4g} sample-steps/s  ({best * 1e3:8.2f} ms per sweep, number {number}; "
              f"check vs simulate {max(d):.1e} {flag})")
        out["n"].append({"n": n, "M": M_n, "sample_steps_per_s": rate, "best_s": best, "check": d, "flag": flag})

    # size M at n = 4, surfaces drawn once for the largest M
    Ms = [1_000, 10_000, 100_000, 1_000_000] + ([] if args.quick else [10_000_000])
    w = sp.standard_workload(max(Ms))
    print(f"scaling with M (n = 4 standard workload; the surfaces of the largest M drawn once, "
          f"{w['Gs'].nbytes / 1e6:.0f} MB; every M uses the first M rows):")
    for M in Ms:
        Gs = w["Gs"][:M]
        best, number = measure(w, Gs)
        rate = M * w["N"] / best
        print(f"  M = {M:>10,}: {rate:12.4g} sample-steps/s  ({best:9.4f} s per sweep, number {number})")
        out["M"].append({"M": M, "sample_steps_per_s": rate, "best_s": best, "number": number})
    report["scaling"] = out
    return status


def _timed(f, number):
    t0 = time.perf_counter()
    for _ in range(number):
        f()
    return time.perf_counter() - t0


# ---------------------------------------------------------------------------------------------------------------


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes and fewer repeats (M = 1e5, NumPy 2e4, "
                    "Python loop 50, 3 repeats)")
    ap.add_argument("--threads", type=int, default=None, help="threads for obdsmc.sweep and numba")
    ap.add_argument("--json", metavar="FILE", help="also write machine, checks and every timing to FILE")
    ap.add_argument("--scaling", action="store_true", help="also obdsmc.sweep throughput against n and M")
    ap.add_argument("--numpy-variants", action="store_true", help="also time the NumPy peer's chunk sizes")
    ap.add_argument("--numba-variants", action="store_true", help="also time the numba peer's variants (fastmath, "
                    "no SLP, P, the plain kernel) on the NumPy M")
    ap.add_argument("--M", type=int, default=None, help="simulations for obdsmc.sweep and numba (1e6)")
    ap.add_argument("--numpy-M", type=int, default=None, help="simulations for the NumPy peer (1e5)")
    ap.add_argument("--loop-M", type=int, default=None, help="simulations for the Python loop (200)")
    ap.add_argument("--repeat", type=int, default=None, help="repeats (5; 3 with --quick)")
    ap.add_argument("--no-numba", action="store_true", help="skip the numba peer")
    ap.add_argument("--simd", choices=("auto", "avx2"), default="auto", help="avx2: obdsmc's AVX2 path against "
                    "numba compiled for an AVX2-only CPU (Zen 2), on a CPU with AVX-512")
    args = ap.parse_args(argv)
    if args.simd == "avx2":  # before numba is imported: it reads its target once
        os.environ["OBDSMC_SIMD"] = "avx2"
        os.environ["NUMBA_CPU_NAME"], os.environ["NUMBA_CPU_FEATURES"] = AVX2_CPU
    args.M = args.M or (100_000 if args.quick else 1_000_000)
    args.numpy_M = args.numpy_M or (20_000 if args.quick else 100_000)
    args.loop_M = args.loop_M or (50 if args.quick else 200)
    args.repeat = args.repeat or (3 if args.quick else 5)

    numba = None
    if not args.no_numba:
        try:
            import numba
        except ImportError:
            print("numba not installed (pip install numba): the numba peer is skipped")
    if numba is not None and args.threads is not None:
        numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))

    info = machine_info(numba)
    load_start = loadavg()
    print(f"machine: {info['platform']}, {info['cpu']}, {info['logical_cpus']} logical CPUs "
          f"({info['affinity_cpus']} usable)")
    print(f"python {info['python']}, numpy {info['numpy']}, numba {info['numba']}"
          + (f" (llvmlite {info['llvmlite']}, {info['numba_threads']} threads)" if numba is not None else "")
          + f", obdsmc {info['obdsmc']} (sweep: {'yes' if info['obdsmc_has_sweep'] else 'no'}; "
            f"kernel path {info['obdsmc_simd']})")
    print("environment: " + ", ".join(f"{k}={v}" for k, v in info["env"].items() if v is not None)
          if any(info["env"].values()) else "environment: no thread variables set")
    print(f"threads: obdsmc.sweep threads={args.threads}; numba "
          f"{numba.get_num_threads() if numba is not None else '-'}; NumPy and the Python loop single-threaded")
    print(f"load average at start: {load_start}")
    report = {"machine": info, "args": vars(args), "load_start": load_start}

    status = main_comparison(args, numba, report)
    if status == 0 and args.numpy_variants:
        numpy_variants(args, report)
    if status == 0 and args.numba_variants:
        numba_variants(args, numba, report)
    if status == 0 and args.scaling:
        status = scaling(args, report)
    report["load_end"] = loadavg()
    print(f"load average at end: {report['load_end']}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(report, f, indent=1, default=float)
        print(f"wrote {args.json}")
    return status


if __name__ == "__main__":
    sys.exit(main())
