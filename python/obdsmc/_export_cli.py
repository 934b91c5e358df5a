"""The function behind ``obdsmc export CONFIG --out DIR``: a ``simulate`` config's controller as checked C code.

Kept apart from :mod:`obdsmc._export` because it reads configs with :mod:`obdsmc.cli`, which imports the package.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path
from typing import Any

from obdsmc import _fixed
from obdsmc._core import ParameterError
from obdsmc._export import PathLike, export_c, fixed_point_check, verify_export
from obdsmc.cli import load_config
from obdsmc.control import simulate

__all__ = ["export_from_config"]


def export_from_config(config: PathLike, out: PathLike, *, scalar: str = "double", verify: bool = True,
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
    >>> from obdsmc._export_cli import export_from_config
    >>> paths = export_from_config(str(files("obdsmc") / "examples" / "beam.toml"), tempfile.mkdtemp(),
    ...                            verify=False, echo=lambda line: None)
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
