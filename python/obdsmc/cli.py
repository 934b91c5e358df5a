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
import re
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

from obdsmc import _fixed
from obdsmc._core import ObdsmcError, ParameterError
from obdsmc.config import CONFIG_FORMAT, SIM_ARGUMENTS, ConfigError, config_key, grid_values, load_config, reported_at
from obdsmc.control import simulate
from obdsmc.export import PathLike, export_c, fixed_point_check, verify_export
from obdsmc.reproduce import reproduce
from obdsmc.sweeps import sweep

__all__ = ["ConfigError", "load_config", "main", "run_config", "run_export_config", "run_sweep_config"]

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
                    progress=progress, width=opts.get("width"), tail=opts.get("tail"), cutoff=opts.get("cutoff"),
                    **sim)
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
    if ctl.law == "boundary_layer":
        echo(f"eig(A_eq)      {fmt(np.linalg.eigvals(ctl.equivalent_matrix()))}")
    else:  # A_eq is the boundary-layer law's (3.3) closed loop inside the layer
        echo(f"law            {ctl.law}")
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


def run_export_config(config: PathLike, out: PathLike, *, scalar: str = "double", verify: bool = True,
                       echo: Any = print) -> list[Path]:
    """``obdsmc export CONFIG --out DIR``: the controller of a ``simulate`` config as C code, checked.

    Loads ``config`` as ``obdsmc simulate`` does (the design model, surface, observer, sliding law and the
    ``[simulation]`` options), writes ``<stem>.h`` and ``<stem>.c`` into ``out`` with the controller's options
    (``observer_delay``, ``computation_delay``, ``predictor``, ``u_max``, ``xh0``; the C name is the file's stem
    made an identifier), and, with ``verify`` and a C compiler on ``PATH``, compiles them and compares them with
    the config's simulation sample by sample (:func:`verify_export`), printing the result through ``echo``.

    Parameters
    ----------
    config : str or os.PathLike
        A ``simulate`` config (TOML; see ``obdsmc simulate --help``).
    out : str or os.PathLike
        The directory to write to (created if missing).
    scalar : {"double", "float", "q31", "q15"}, optional
        The arithmetic of the generated code (fixed point scaled on the config's run and checked with
        :func:`fixed_point_check`).
    verify : bool, optional
        Compile and compare (skipped, and said so, without a C compiler).
    echo : callable, optional
        Receives each line of the report (default ``print``).

    Returns
    -------
    list of pathlib.Path
        The header and the source.

    Raises
    ------
    ConfigError
        A bad config (the message names the key); nothing is written.
    ParameterError
        Code in double precision that differs from ``simulate`` (the sample and the compiler named).

    Examples
    --------
    >>> import tempfile
    >>> from importlib.resources import files
    >>> from obdsmc.cli import run_export_config
    >>> paths = run_export_config(str(files("obdsmc") / "examples" / "beam.toml"), tempfile.mkdtemp(),
    ...                           verify=False, echo=lambda line: None)
    >>> [p.name for p in paths]
    ['beam.h', 'beam.c']
    """
    built = load_config(config)
    ctl, sim = built["controller"], dict(built["sim"])
    name = re.sub(r"\W", "_", Path(config).stem) or "obdsmc_ctl"
    if name[0].isdigit():
        name = "_" + name
    opts = {k: sim[k] for k in ("observer_delay", "computation_delay", "predictor", "u_max", "xh0") if k in sim}
    fixed = scalar in _fixed.WORDS
    ranges = None
    if fixed:
        ranges = simulate(ctl, built["xd"], **sim)  # the config's run sets the scaling
    paths = list(export_c(ctl, out, name=name, scalar=scalar, ranges=ranges, **opts))
    for p in paths:
        echo(f"wrote {p}")
    if verify:
        if fixed:
            sim.pop("divergence_bound", None)
            cc = shutil.which("cc")
            fx = fixed_point_check(ctl, built["xd"], scalar=scalar, path=out if cc else None, name=name, **sim)
            echo(f"fixed point    {scalar}: worst relative error of u {fx.max_rel_error:.3g} in closed loop, "
                 f"{fx.overflows} overflow(s), smallest headroom {fx.min_headroom:.3g}; C = model: "
                 + ("not compiled (no cc on PATH)" if fx.c_identical is None else str(fx.c_identical)))
            if fx.c_identical is False:
                raise ParameterError("out: the exported fixed-point code differs from its model")
        elif shutil.which("cc") is None:
            echo("no C compiler (cc) on PATH: not verified")
        else:
            check = verify_export(ctl, out, built["xd"], name=name, **sim)
            echo(f"verified       {check.samples} samples against simulate: "
                 + ("bit-identical" if check.identical else
                    f"worst |du| = {check.max_abs_error:.3g} (relative {check.max_rel_error:.3g})"))
            if scalar == "double" and not check.identical:
                raise ParameterError(f"out: the exported code differs from simulate at sample "
                                     f"{check.first_mismatch} (compiler {check.command[0]})")
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="obdsmc", description="Observer-based discrete sliding mode control.")
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="recompute the thesis's designs, simulations and figures into a folder")
    rep.add_argument("--out", default="obdsmc-results", metavar="DIR", help="output folder (default: ./obdsmc-results)")
    rep.add_argument("--quiet", action="store_true", help="print nothing but errors (on stderr)")
    rep.add_argument("--certify", action="store_true",
                     help="also certify the designs (certify.md: bands, regions of attraction; needs the extra "
                          "obdsmc[certify], minutes of LMI solves)")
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
    exp = sub.add_parser(
        "export", help="write a config's controller as C99 code and check it against simulate",
        description="Write the controller of a simulate config as DIR/<config name>.h and .c (obdsmc.export_c) "
                    "and, with a C compiler on PATH, compile them and compare them with the config's simulation "
                    "sample by sample (obdsmc.verify_export). A bad config exits with code 2 and a message naming "
                    "the key.",
        epilog=CONFIG_FORMAT.replace("``", "").replace("::", ":"),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    exp.add_argument("config", help="the TOML config (the format of obdsmc simulate)")
    exp.add_argument("--out", default="obdsmc-export", metavar="DIR", help="output folder (default: ./obdsmc-export)")
    exp.add_argument("--scalar", choices=("double", "float", "q31", "q15"), default="double",
                     help="the arithmetic of the generated code (default: double, bit-identical to simulate)")
    exp.add_argument("--no-verify", action="store_true", help="write the code without compiling and comparing it")
    args = parser.parse_args(argv)
    if args.command == "reproduce":
        where = f"obdsmc reproduce: --out {args.out}"
        echo = _silent if args.quiet else print
        work: Callable[[], object] = lambda: (  # noqa: E731
            _output_paths(args.out, []), reproduce(args.out, echo=echo, certify=args.certify))
    elif args.command == "simulate":
        where = f"obdsmc simulate: {args.config}"
        work = lambda: run_config(args.config, args.out)  # noqa: E731
    elif args.command == "export":
        where = f"obdsmc export: {args.config}"
        work = lambda: run_export_config(args.config, args.out, scalar=args.scalar,  # noqa: E731
                                         verify=not args.no_verify, echo=print)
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
