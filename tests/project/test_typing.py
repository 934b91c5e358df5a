"""Type checkers see the package's types: a user's script is checked by mypy against the annotations (with the
``_core.pyi`` stub and ``py.typed``), and the exception classes made at run time are spelled out for them."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import obdsmc
from obdsmc import _core

PACKAGE = Path(obdsmc.__file__).parent

USER_SCRIPT = textwrap.dedent('''
    import numpy as np
    import obdsmc

    A = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]]); B = np.array([1.0, 2, 3])
    reveal_type(obdsmc.place_g(A, B, [0.1, 0.8]))
    m = obdsmc.models.reduced_beam()
    reveal_type(obdsmc.lqsmc(m, np.diag([5.0, 100])))
    reveal_type(obdsmc.c2d([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], 0.1))
    ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100])),
                            obdsmc.observer_gain(m, [0.5, 0.6]), 0.25, 1.0)
    tr = obdsmc.simulate(ctl, obdsmc.xd_lqr(m, 100), observer_delay=1)
    reveal_type(tr)
    reveal_type(tr.y)
    reveal_type(obdsmc.sweep(ctl, obdsmc.xd_lqr(m, 100), grid={"K": [0.1, 0.2]}))
    reveal_type(obdsmc.delay_margin(ctl).margin)
    reveal_type(obdsmc.ShapeError)
    obdsmc.simulate(ctl, obdsmc.xd_lqr(m, 100), observer_delay="1")   # an error: not an int
    obdsmc.place_g(A)                                                  # an error: no poles
''')


def test_the_runtime_errors_are_spelled_out_for_type_checkers():
    """``__init__`` creates the exception classes from ``_core.ERRORS``; its ``if TYPE_CHECKING:`` block imports
    the same names, so that ``obdsmc.ShapeError`` is known to mypy and pyright."""
    tree = ast.parse((PACKAGE / "__init__.py").read_text(encoding="utf-8"))
    block = next(n for n in tree.body if isinstance(n, ast.If) and ast.unparse(n.test) == "_TYPE_CHECKING")
    names = [a.name for node in block.body if isinstance(node, ast.ImportFrom) for a in node.names]
    assert sorted(names) == sorted(name for name, _parent, _doc in _core.ERRORS)
    assert all(getattr(obdsmc, n) is getattr(_core, n) for n in names)


def test_mypy_sees_the_types_of_a_users_script(tmp_path):
    pytest.importorskip("mypy")
    script = tmp_path / "user.py"
    script.write_text(USER_SCRIPT, encoding="utf-8")
    env = dict(os.environ)
    # From the source tree (PYTHONPATH), mypy finds the package through MYPYPATH; installed, through site-packages
    # (which must not be in MYPYPATH).
    if "site-packages" not in PACKAGE.parts and "dist-packages" not in PACKAGE.parts:
        env["MYPYPATH"] = str(PACKAGE.parent)
    proc = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-error-summary", "--cache-dir",
                           str(tmp_path / "cache"), str(script)], capture_output=True, text=True, env=env,
                          timeout=300)
    lines = proc.stdout.splitlines()
    # Older mypy versions print builtins.tuple and builtins.int where newer ones print tuple and int.
    notes = [ln.split("Revealed type is ", 1)[1].strip('"').replace("builtins.", "") for ln in lines
             if "Revealed type is" in ln]
    errors = [ln for ln in lines if ": error:" in ln]
    f64 = "numpy.ndarray[tuple[Any, ...], numpy.dtype[numpy.float64]]"
    assert notes == [
        f64,
        f64,
        f"tuple[{f64}, {f64}]",
        "obdsmc.control.Trajectory",
        f64,
        "obdsmc.sweeps.SweepResult",
        "int | None",
        "def (*args: object) -> obdsmc._core.ShapeError",
    ], proc.stdout + proc.stderr
    assert len(errors) == 2, proc.stdout
    assert "observer_delay" in errors[0] and '"int"' in errors[0], errors[0]
    assert "place_g" in errors[1] or "__call__" in errors[1], errors[1]
