"""The ``obdsmc`` command line.

``obdsmc reproduce [--out DIR] [--quiet]``
    Recompute the thesis's designs, simulations and figures (see :mod:`obdsmc.reproduce`). ``--quiet`` prints
    nothing but errors (on stderr).

``obdsmc simulate CONFIG [--out DIR]``
    Design an OBDSMC loop for a plant of your own (``m >= 1`` inputs, ``p >= 1`` outputs), described in a TOML
    file, simulate it and write ``DIR/<config name>.csv`` (one row per sample, a column per channel) and
    ``DIR/<config name>.png`` (the figure of :func:`obdsmc.plots.plot_trajectory`). A bad config is reported with the key at fault and exit code 2.

``obdsmc sweep CONFIG [--out DIR] [--threads N] [--progress]``
    The same config with a ``[grid]`` table: every combination of the grid's values around the config's design
    is simulated by :func:`obdsmc.sweep`, and ``DIR/<config name>-sweep.csv`` gets one row per point (the grid
    values, the metrics, ``diverged_at``, ``failed``). Prints the best point by the first metric.

The config's format and its checks: :mod:`obdsmc.config`.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

from obdsmc._core import ObdsmcError
from obdsmc.config import CONFIG_FORMAT, SIM_ARGUMENTS, ConfigError, config_key, grid_values, load_config, reported_at
from obdsmc.control import simulate
from obdsmc.reproduce import reproduce
from obdsmc.sweeps import sweep

__all__ = ["ConfigError", "load_config", "main", "run_config", "run_sweep_config"]

EXIT_CONFIG = 2


def _cell(v: Any) -> str:
    arr = np.asarray(v)
    if arr.ndim == 0:
        return repr(arr.item())
    return " ".join(repr(complex(x)) if np.iscomplexobj(arr) else repr(float(x)) for x in arr.ravel())


def run_sweep_config(config: str | os.PathLike[str], out: str | os.PathLike[str], *, threads: int | None = None,
                     progress: bool = False, echo: Callable[[str], object] = print) -> list[Path]:
    """``obdsmc sweep``: load ``config``, sweep its ``[grid]``, write ``<stem>-sweep.csv`` into ``out``."""
    config = Path(config)
    built = load_config(config)
    if not built["grid"]:
        raise ConfigError(config_key("grid"), "missing table: obdsmc sweep needs a [grid] of values to sweep")
    ctl = built["controller"]
    grid, opts = grid_values(built["grid"], ctl.model)
    sim = dict(built["sim"])
    for key in ("disturbance", "noise"):
        if key in grid and sim.get(key) is not None:
            raise ConfigError(config_key("grid", key), f"[simulation] {key} already sets a white-noise level; give the "
                                                   "level in one place")
    path, = _output_paths(out, [f"{config.stem}-sweep.csv"])
    with reported_at("[grid]", **SIM_ARGUMENTS):
        res = sweep(ctl, built["xd"], grid=grid, zip=opts.get("zip"), metrics=opts.get("metrics"), threads=threads,
                    progress=progress, **sim)
    # This writer, not SweepResult.to_csv: its format (one column per grid key, a vector value as its entries
    # joined by spaces, no "diverged" column) is the CLI's, pinned by tests/io/test_cli.py; to_csv writes the row of a
    # vector axis and one column per component (Q[i,i], G[j]) instead.
    # Column by column: a key's cell depends only on the point's index along its axis, so each axis value is
    # formatted once and the column is gathered by index (the same text as formatting every point).
    keys = [k for dim in res.dims for k in dim.split("+")]  # each axis is a key or zipped keys joined by "+"
    along = np.unravel_index(np.arange(len(res)), res.shape)
    columns: list[Any] = []
    for a, (dim, length) in enumerate(zip(res.dims, res.shape)):
        for k in dim.split("+"):
            cells = np.array([_cell(res.point(tuple(i if b == a else 0 for b in range(len(res.shape))))[k])
                              for i in range(length)], dtype=object)
            columns.append(cells[along[a]])
    columns += [[repr(x) for x in np.asarray(res[m], dtype=float).ravel().tolist()] for m in res.metrics]
    columns += [np.asarray(res.diverged_at).ravel().tolist(), np.asarray(res.failed).astype(int).ravel().tolist()]
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(keys + list(res.metrics) + ["diverged_at", "failed"])
        w.writerows(zip(*columns))
    first = next(iter(res.metrics))
    echo(f"swept          {len(res):,} points ({', '.join(f'{d} x{s}' for d, s in zip(res.dims, res.shape))}) "
         f"in {res.elapsed:.2f} s; {int(res.diverged.sum()):,} diverged, {int(res.failed.sum()):,} failed")
    try:
        best = res.argmin(first)
    except ValueError:
        echo(f"best           none: no point has a finite {first}")
    else:
        desc = ", ".join(f"{k} = {_cell(v)}" for k, v in res.point(best).items() if k != "G" or "G" in grid)
        echo(f"best {first:<10}{float(res[first][best]):.6g} at {desc}")
    echo(f"wrote {path}")
    return [path]


def _output_paths(out: str | os.PathLike[str], names: list[str]) -> list[Path]:
    """The files ``out/name``, checked before any work: ``out`` is (or can be made) a writable folder and no file
    to write is a folder. Problems are ConfigErrors on ``--out``."""
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise ConfigError("--out", f"{out} exists and is not a folder") from None
    except (OSError, ValueError) as exc:  # ValueError: a NUL byte in the path
        raise ConfigError("--out", f"cannot create the folder {out} ({getattr(exc, 'strerror', None) or exc})") from None
    try:  # a file made and removed at once: the folder takes new files (os.access says yes to root everywhere)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise ConfigError("--out", f"cannot write into the folder {out} ({exc.strerror or exc})") from None
    paths = [out / name for name in names]
    for path in paths:
        if path.is_dir():
            raise ConfigError("--out", f"{path} is a folder; it cannot be written as a file")
        if path.exists() and not os.access(path, os.W_OK):
            raise ConfigError("--out", f"{path} exists and is not writable")
    return paths


def run_config(config: str | os.PathLike[str], out: str | os.PathLike[str], *,
               echo: Callable[[str], object] = print) -> list[Path]:
    """``obdsmc simulate``: load ``config``, simulate, write ``<stem>.csv`` and ``<stem>.png`` into ``out``."""
    config = Path(config)
    built = load_config(config)
    ctl, model = built["controller"], built["model"]
    paths = _output_paths(out, [f"{config.stem}.csv", f"{config.stem}.png"])
    with reported_at("[simulation]", **SIM_ARGUMENTS):
        tr = simulate(ctl, built["xd"], **built["sim"])
    tr.to_csv(paths[0])
    title = f"{config.name}: {model.name}" + ("" if tr.plant is model else f" → plant: {tr.plant.name}")
    tr.plot(title=title).savefig(paths[1], dpi=110)

    def fmt(z: Any) -> str:
        return ", ".join(f"{c.real:.4f}" if abs(c.imag) < 5e-9 else f"{c.real:.4f}{c.imag:+.4f}i"
                         for c in np.sort_complex(np.asarray(z)))

    e = tr.y - tr.y_desired
    status = (f"DIVERGED at step {tr.diverged_at} (t = {tr.diverged_at * model.Ts:.2f} s)" if tr.diverged
              else "bounded")
    echo(f"design model   {model.name} (n = {model.n}, Ts = {model.Ts} s)")
    if tr.plant is not model:
        echo(f"plant          {tr.plant.name} (n = {tr.plant.n})")
    rows = np.atleast_2d(ctl.G)
    echo("G              " + "; ".join(f"[{', '.join(f'{g:.6g}' for g in r)}]" for r in rows))
    echo(f"eig(A_eq)      {fmt(np.linalg.eigvals(ctl.equivalent_matrix()))}")
    echo(f"eig(A - HC)    {fmt(ctl.observer_eigenvalues())}")
    echo(f"run            {status}; {len(tr.t)} samples")
    echo(f"ISE            {np.sum(e**2):.6g}   (e = y - C xd, ISE = sum over the samples of e^2)")
    # A run that diverges at sample 0 records no sample: its maxima are undefined, not an error.
    echo(f"max |e|        {np.max(np.abs(e)):.6g}" if e.size else "max |e|        none (no sample recorded)")
    echo(f"max |u|        {np.max(np.abs(tr.u)):.6g}" if tr.u.size else "max |u|        none (no sample recorded)")
    for path in paths:
        echo(f"wrote {path}")
    return paths


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def _example_path() -> str:
    try:
        from importlib.resources import files

        return str(files("obdsmc") / "examples" / "beam.toml")
    except Exception:  # pragma: no cover - importlib.resources without files() (Python < 3.9)
        return "obdsmc/examples/beam.toml"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="obdsmc", description="Observer-based discrete sliding mode control.")
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="recompute the thesis's designs, simulations and figures into a folder")
    rep.add_argument("--out", default="obdsmc-results", metavar="DIR", help="output folder (default: ./obdsmc-results)")
    rep.add_argument("--quiet", action="store_true", help="print nothing but errors (on stderr)")
    simp = sub.add_parser(
        "simulate", help="design and simulate a loop described by a TOML config",
        description="Design an OBDSMC loop from a TOML config, simulate it, and write DIR/<config name>.csv "
                    "and DIR/<config name>.png. A bad config exits with code 2 and a message naming the key.",
        epilog=CONFIG_FORMAT.replace("``", "").replace("::", ":")
        + f"\nThe example installed with this package: {_example_path()}\n",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    simp.add_argument("config", help="the TOML config (format below)")
    simp.add_argument("--out", default="obdsmc-simulate", metavar="DIR",
                      help="output folder (default: ./obdsmc-simulate)")
    swp = sub.add_parser(
        "sweep", help="simulate every combination of a config's [grid] values and tabulate the metrics",
        description="Sweep the [grid] table of a TOML config (the config's design is the base point) with "
                    "obdsmc.sweep and write DIR/<config name>-sweep.csv, one row per point. A bad config exits "
                    "with code 2 and a message naming the key.",
        epilog=CONFIG_FORMAT.replace("``", "").replace("::", ":"),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    swp.add_argument("config", help="the TOML config with a [grid] table")
    swp.add_argument("--out", default="obdsmc-sweep", metavar="DIR", help="output folder (default: ./obdsmc-sweep)")
    swp.add_argument("--threads", type=_positive_int, default=None, metavar="N", help="threads (default: all cores)")
    swp.add_argument("--progress", action="store_true", help="show a progress bar on stderr")
    args = parser.parse_args(argv)
    if args.command == "reproduce":
        where = f"obdsmc reproduce: --out {args.out}"
        echo = _silent if args.quiet else print
        work: Callable[[], object] = lambda: (_output_paths(args.out, []), reproduce(args.out, echo=echo))  # noqa: E731
    elif args.command == "simulate":
        where = f"obdsmc simulate: {args.config}"
        work = lambda: run_config(args.config, args.out)  # noqa: E731
    else:
        where = f"obdsmc sweep: {args.config}"
        work = lambda: run_sweep_config(args.config, args.out, threads=args.threads, progress=args.progress)  # noqa: E731
    # Never a traceback: every failure is one line on stderr and exit code 2.
    try:
        work()
    except KeyboardInterrupt:
        print(f"{where}: interrupted", file=sys.stderr)
        return 130
    except (ConfigError, ObdsmcError) as exc:
        print(f"{where}: {_one_line(exc)}", file=sys.stderr)
        return EXIT_CONFIG
    except OSError as exc:  # writing the results
        print(f"{where}: cannot write the results: {_one_line(exc)}", file=sys.stderr)
        return EXIT_CONFIG
    except MemoryError:
        print(f"{where}: out of memory", file=sys.stderr)
        return EXIT_CONFIG
    except Exception as exc:  # a bug: still one line, with what to report
        print(f"{where}: unexpected error (please report it): {type(exc).__name__}: {_one_line(exc)}",
              file=sys.stderr)
        return EXIT_CONFIG
    return 0


def _silent(text: str) -> None:
    """The ``echo`` of ``reproduce --quiet``: the tables and the list of files are not printed."""


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


if __name__ == "__main__":
    sys.exit(main())
