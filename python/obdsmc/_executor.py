"""Executors, chunking and progress for sweeps: how the points of a plan reach the core.

A plan (``_core.SweepPlan``) is asked for ranges of points: locally in calls of about :data:`BLOCK_SECONDS`
(Ctrl-C is handled between calls, and the progress bar moves), or on an executor in tasks that each build the
plan again from a picklable ``make_plan``. Each point is computed from its index alone, so the chunking never
changes a bit of the result.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import os
import sys
import time
from typing import Any, Callable

import numpy as np

from obdsmc import _core
from obdsmc._core import ParameterError

#: Wall time aimed at by one call into the core, so that Ctrl-C and the progress bar react within it.
BLOCK_SECONDS = 0.2


def check_executor(executor: Any) -> Any:
    """``executor`` if it is ``None`` or an executor instance (something with a ``submit`` method)."""
    if executor is not None and (isinstance(executor, type) or not callable(getattr(executor, "submit", None))):
        what = f"the class {executor.__name__}" if isinstance(executor, type) else type(executor).__name__
        raise ParameterError(f"executor: must be a concurrent.futures.Executor instance, got {what}")
    return executor


class Progress:
    """A one-line progress bar on stderr: fraction, rate and time left."""

    def __init__(self, total: int, enabled: bool, steps: int) -> None:
        self.total, self.enabled, self.steps = total, enabled, steps
        self.t0 = time.perf_counter()
        self.last = 0.0

    def update(self, done: int, final: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not final and now - self.last < 0.2:
            return
        self.last = now
        dt = max(now - self.t0, 1e-9)
        rate = done / dt
        left = (self.total - done) / rate if rate > 0 else math.inf
        width = 30
        fill = int(width * done / self.total) if self.total else width
        eta = "--" if not math.isfinite(left) else f"{left:.0f} s"
        sys.stderr.write(f"\rsweep [{'#' * fill}{'.' * (width - fill)}] {100 * done / self.total:5.1f}% "
                         f"{done}/{self.total} sims, {rate:.3g} sims/s ({rate * self.steps:.3g} steps/s), "
                         f"{'done in ' + f'{dt:.1f} s' if final else 'ETA ' + eta}   ")
        if final:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _run_range(make_plan: Callable[[], _core.SweepPlan], start: int, stop: int,
               baseline: bool = False) -> tuple[int, np.ndarray, np.ndarray]:
    """Simulates points ``start .. stop`` of the plan ``make_plan()`` builds (in a worker of an executor)."""
    plan = make_plan()
    out = np.empty((stop - start, len(plan.metrics)), dtype=np.float64)
    div = np.empty(stop - start, dtype=np.int64)
    plan.run(start, out, div, baseline)
    return start, out, div


def run_local(plan: _core.SweepPlan, total: int, out: np.ndarray, div: np.ndarray, chunk_size: int | None,
              progress: Progress) -> None:
    """Runs the whole ``plan`` into ``out`` and ``div`` in calls of ``chunk_size`` points, or by default of about
    :data:`BLOCK_SECONDS` each, so that Ctrl-C (handled between calls) and the progress bar act within that."""
    start = 0
    size = chunk_size or 16384
    while start < total:
        stop = min(total, start + size)
        t0 = time.perf_counter()
        plan.run(start, out[start:stop], div[start:stop])
        dt = time.perf_counter() - t0
        start = stop
        progress.update(start)
        if chunk_size is None:
            # Aim at BLOCK_SECONDS per call: Ctrl-C (handled between calls) then acts within about that.
            size = int(size * min(8.0, max(0.5, BLOCK_SECONDS / max(dt, 1e-6))))
            size = max(size, 256)


def workers(executor: Any) -> int:
    """The number of workers of an executor (a pool, a Dask executor), or of CPU cores when it does not say."""
    for attr in ("_max_workers",):
        w = getattr(executor, attr, None)
        if isinstance(w, int) and w > 0:
            return w
    client = getattr(executor, "_client", None)
    if client is not None:
        try:
            return max(1, int(sum(client.nthreads().values())))
        except Exception:  # pragma: no cover - a client without workers yet
            pass
    return os.cpu_count() or 1


def run_executor(executor: Any, make_plan: Callable[[], _core.SweepPlan], total: int, out: np.ndarray,
                 div: np.ndarray, chunk_size: int | None, progress: Progress) -> None:
    """Runs the plan in chunks on ``executor``; each task builds its plan with ``make_plan`` (a picklable
    callable, so that process pools can ship it) and returns its rows, which land in ``out`` and ``div``."""
    if chunk_size is None:
        # A few chunks per worker so that the work balances, none so large that one worker holds up the end.
        chunk_size = max(1, min(5_000_000, math.ceil(total / (4 * workers(executor)))))
    futures = [executor.submit(_run_range, make_plan, s, min(total, s + chunk_size))
               for s in range(0, total, chunk_size)]
    if not all(isinstance(f, cf.Future) for f in futures):
        raise ParameterError(f"executor: submit() must return concurrent.futures.Future objects, got "
                             f"{type(next(f for f in futures if not isinstance(f, cf.Future))).__name__}")
    done = 0
    try:
        for fut in cf.as_completed(futures):
            s, o, dv = fut.result()
            out[s:s + len(dv)] = o
            div[s:s + len(dv)] = dv
            done += len(dv)
            progress.update(done)
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise
