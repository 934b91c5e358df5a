"""The command line: ``obdsmc simulate``, ``sweep`` and ``reproduce`` from TOML configurations, for one channel and
several; every key with every wrong value refused in one line naming the key (exit code 2, no traceback)."""

import csv
import itertools
import os
import subprocess
import sys
from importlib.resources import files

import numpy as np
import pytest

import obdsmc
from obdsmc import models
from obdsmc.cli import CONFIG_FORMAT, ConfigError, load_config, main

from numerics import scaled_system, user_shapes


TWO_INPUT_TOML = """
[model]
A = [[0.9, 0.1, 0.0], [0.0, 0.8, 0.1], [0.0, 0.0, 0.7]]
B = [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]
C = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
Ts = 0.1
[design]
G = [[1.0, 0.5, 0.0], [0.0, 0.2, 1.0]]
K = [0.1, 0.2]
phi = 1.0
[observer]
H = [[0.5, 0.0], [0.1, 0.1], [0.0, 0.4]]
[simulation]
steps = 60
x0 = [1.0, -1.0, 0.5]
u_max = [2.0, 3.0]
observer_delay = 1
[grid]
K = [[0.1, 0.2], [0.3, 0.0]]
observer_delay = [0, 1, 2]
"""


EXAMPLE = files("obdsmc") / "examples" / "beam.toml"


OWN = """
[model]
A = [[1.0, 0.02], [0.0, 1.0]]
B = [0.0002, 0.02]
C = [1.0, 0.0]
Ts = 0.02
name = "cart"

[design]
poles = [0.8]
K = 0.25
phi = 1.0

[observer]
poles = ["0.5+0.2i", "0.5-0.2i"]

[simulation]
steps = 100
observer_delay = 0
settling_time = 1.0
"""


REDUCED_ON_BEAM = """
model = "reduced_beam"

[design]
Q_diag = [5, 100]
K = 0.25
phi = 1

[observer]
poles = ["0.506+0.739j", "0.506-0.739j"]

[simulation]
steps = 120
observer_delay = 1

[plant]
builtin = "flexible_beam"
printed = true
"""


def _write(tmp_path, text, name="cfg.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _read_csv(path):
    with path.open(encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def _replace(text, old, new):
    assert old in text, old
    return text.replace(old, new)


BASE = EXAMPLE.read_text(encoding="utf-8")


BAD = [
    # (what, config text, key named, problem named)
    ("unknown key", _replace(BASE, "Q_diag =", "Qdiag ="), "[design] Qdiag", "did you mean 'Q_diag'"),
    ("unknown table", _replace(BASE, "[simulation]", "[simulations]"), "simulations", "unknown key"),
    ("missing table", _replace(_replace(BASE, "[observer]", "#"), "poles = [", "#"), "[observer]", "missing table"),
    ("missing key", _replace(BASE, "steps = 250", ""), "[simulation] steps", "missing key"),
    ("missing K", _replace(BASE, "K = 0.25", ""), "[design] K", "missing key"),
    ("missing surface", _replace(BASE, "Q_diag = [7000, 250, 1, 1]", ""), "[design]", "one of poles"),
    ("two surfaces", _replace(BASE, "K = 0.25", "K = 0.25\npoles = [0.5, 0.6, 0.7]"), "[design]", "only one"),
    ("wrong type", _replace(BASE, "K = 0.25", 'K = "0.25"'), "[design] K", "must be a number, got a string"),
    ("bool as number", _replace(BASE, "phi = 1.0", "phi = true"), "[design] phi", "got a boolean"),
    ("negative K", _replace(BASE, "K = 0.25", "K = -1"), "[design] K", ">= 0"),
    ("non-integer steps", _replace(BASE, "steps = 250", "steps = 2.5"), "[simulation] steps", "integer"),
    ("negative delay", _replace(BASE, "observer_delay = 1", "observer_delay = -1"), "[simulation] observer_delay",
     ">= 0"),
    ("wrong shape", _replace(BASE, "[7000, 250, 1, 1]", "[7000, 250, 1]"), "[design] Q_diag", "must have 4 entries"),
    ("Q not square", _replace(BASE, "Q_diag = [7000, 250, 1, 1]", "Q = [[1, 0], [0, 1]]"), "[design] Q",
     "shape 4 x 4"),
    ("ragged Q", _replace(BASE, "Q_diag = [7000, 250, 1, 1]", "Q = [[1, 0], [0]]"), "[design] Q", "same length"),
    ("place_g pole count", _replace(BASE, "Q_diag = [7000, 250, 1, 1]", "poles = [0.5, 0.6]"), "[design] poles",
     "must have 3 entries"),
    ("observer pole count", _replace(BASE, ', "0.985+0.015j", "0.985-0.015j"]', "]"), "[observer] poles",
     "must have 4 entries"),
    ("bad complex", _replace(BASE, '"0.744+0.667j"', '"0.744+-0.667q"'), "[observer] poles", "not a complex number"),
    ("unpaired complex pole", _replace(BASE, '"0.744-0.667j"', '"0.744-0.6j"'), "[observer] poles", "conjugate"),
    ("unknown builtin", _replace(BASE, 'builtin = "flexible_beam"   ', 'builtin = "flexible_bean"'),
     "[model] builtin", "flexible_beam"),
    ("builtin option", _replace(BASE, 'damping = "printed"', 'damping = "none"'), "[model] damping", "physical"),
    ("builtin unknown option", _replace(BASE, 'damping = "printed"', "order = 4"), "[model] order", "unknown key"),
    ("x0 length", _replace(BASE, "steps = 250", "steps = 250\nx0 = [0, 0]"), "[simulation] x0", "4 entries"),
    ("not TOML", BASE + "\nthis is not toml\n", "cfg.toml", "not valid TOML"),
]


# A continuous model in the config: Ac, Bc, Cc and Ts, discretised by obdsmc.c2d (zero-order hold)
CONTINUOUS = _replace(_replace(_replace(OWN, "A = [[1.0, 0.02], [0.0, 1.0]]", "Ac = [[0.0, 1.0], [0.0, 0.0]]"),
                               "B = [0.0002, 0.02]", "Bc = [0.0, 1.0]"), "C = [1.0, 0.0]", "Cc = [1.0, 0.0]")


N = 4
PNG = b"\x89PNG\r\n\x1a\n"
CHANNELS = list(itertools.product([1, 2, 3], [1, 2, 3]))


def _toml_value(x):
    """A number or a (nested) array as TOML: floats written so that they read back exactly; a string is TOML
    text already (``'"a"'``, ``"true"``)."""
    if isinstance(x, str):
        return x
    if isinstance(x, np.ndarray):
        x = x.tolist()
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in x) + "]"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    return repr(float(x))


def _toml(cfg):
    return "\n".join(f"[{t}]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in kv.items())
                     for t, kv in cfg.items())


def _system(m, p):
    """A random 4-state model of m inputs and p outputs (seeded by m, p), written as the config writes it: B a
    flat array for one input, C a flat array for one output."""
    rng = np.random.default_rng(100 + 10 * m + p)
    A, B, C = scaled_system(rng, N, m, p, 0.95)
    return (A, *user_shapes(B, C))


def _levels(m, p):
    """A step the plant can hold (p <= m: any levels), or a regulation (p > m)."""
    return [1.0, -0.5, 0.25][:p] if p <= m else 0.0


def _config(m, p, changes=None):
    A, B, C = _system(m, p)
    cfg = {
        "model": {"A": A, "B": B, "C": C, "Ts": 0.05},
        "design": {"poles": [0.3, 0.4, 0.5][:N - m], "K": [0.1, 0.2, 0.3][:m] if m > 1 else 0.2, "phi": 1.0},
        "observer": {"Qn": 0.01, "Rn": 0.1},
        "simulation": {"steps": 60, "rho": 10.0, "reference": _levels(m, p) if p > 1 else 1.0,
                       "x0": [0.2, -0.1, 0.0, 0.1]},
    }
    for (table, key), value in (changes or {}).items():
        if value is None:
            cfg[table].pop(key, None)
        else:
            cfg.setdefault(table, {})[key] = value
    return cfg


def _write_config(tmp_path, cfg, name="c.toml"):
    path = tmp_path / name
    path.write_text(_toml(cfg) if isinstance(cfg, dict) else cfg, encoding="utf-8")
    return path


def _api_run(m, p):
    """The config's run through the Python API."""
    A, B, C = _system(m, p)
    model = obdsmc.Model(A, B, C, 0.05)
    G = obdsmc.place_g(model.A, model.B, [0.3, 0.4, 0.5][:N - m])
    H = obdsmc.kalman_gain(model.A, model.C, 0.01 * np.eye(N), 0.1 if p == 1 else 0.1 * np.eye(p))
    ctl = obdsmc.Controller(model, G, H, np.array([0.1, 0.2, 0.3][:m]) if m > 1 else 0.2, 1.0)
    levels = _levels(m, p) if p > 1 else 1.0
    xd = obdsmc.xd_lqr(model, 60, rho=10.0, r=np.full(p, levels) if np.ndim(levels) == 0 else levels)
    return ctl, xd, obdsmc.simulate(ctl, xd, x0=[0.2, -0.1, 0.0, 0.1])


def _read_columns(path):
    with path.open(encoding="utf-8", newline="") as f:
        rows = list(csv.reader(f))
    head, body = rows[0], rows[1:]
    assert all(len(r) == len(head) for r in body), "a row of another length than the header"
    assert len(set(head)) == len(head)
    return {name: np.array([float(r[i]) for r in body]) for i, name in enumerate(head)}


def _columns(name, k):
    """The CSV columns of a signal with k channels: ``name`` for one, ``name[0] .. name[k-1]`` for several."""
    return [name] if k == 1 else [f"{name}[{j}]" for j in range(k)]


def _check_csv_is_the_run(cols, tr, m, p):
    """The CSV read back is the trajectory ``tr`` to the last bit, a column per channel."""
    model = tr.controller.model
    signals = [("y", tr.y, p), ("y_desired", tr.y_desired, p), ("y_estimate", tr.y_estimate, p),
               ("e", tr.y - tr.y_desired, p), ("u", tr.u, m), ("s", tr.s, m)]
    states = [("x", tr.x, tr.plant.n), ("xh", tr.xh, model.n), ("xd", tr.xd, model.n)]
    names = ["k", "t"] + [c for name, _, k in signals for c in _columns(name, k)]
    names += [f"{name}{i + 1}" for name, _, k in states for i in range(k)]
    assert list(cols) == names
    np.testing.assert_array_equal(cols["k"], np.arange(len(tr.t)))
    np.testing.assert_array_equal(cols["t"], tr.t)
    for name, value, k in signals:
        got = np.column_stack([cols[c] for c in _columns(name, k)])
        np.testing.assert_array_equal(got, np.asarray(value).reshape(len(tr.t), k), err_msg=name)
    for name, value, k in states:
        np.testing.assert_array_equal(np.column_stack([cols[f"{name}{i + 1}"] for i in range(k)]), value,
                                      err_msg=name)


def _dare_predictor(A, C, Qn, Rn, iterations=20000):
    """The predictor Riccati solution by plain fixed-point iteration (independent of the library's solver)."""
    P = Qn.copy()
    for _ in range(iterations):
        S = C @ P @ C.T + Rn
        Pn = A @ P @ A.T - A @ P @ C.T @ np.linalg.solve(S, C @ P @ A.T) + Qn
        if np.max(np.abs(Pn - P)) < 1e-15 * max(1.0, np.max(np.abs(P))):
            return Pn
        P = Pn
    return P


# Values of the wrong nesting (ragged arrays, rows where numbers go): a ConfigError naming the key and the defect
RAGGED = [
    # (m, key, value, problem)
    (2, "K", [[0.1, 0.2], [0.3]], "value 1: must have 2 entries (one per input, m = 2), got 1"),
    (2, "K", [[0.1, 0.2], 0.3], "value 1 must be an array of m = 2 numbers (one per input), as value 0, got a number"),
    (2, "K", [0.3, [0.1, 0.2]], "value 1 must be a number (every input), as value 0, got an array"),
    (2, "K", [[0.1, [0.2]]], "value 0: entry 1 must be a number, got an array"),
    (2, "phi", [[[1.0, 2.0]]], "value 0: entry 0 must be a number, got an array"),
    (3, "K", [['"x"', 0.1, 0.2]], "value 0: entry 0 must be a number, got a string"),
    (1, "K", [[0.1, 0.2], [0.3]], "value 0 must be a number (the model has one input), got an array"),
    (1, "phi", [1.0, "true"], "value 1 must be a number (the model has one input), got a boolean"),
    (2, "input_gain", [[0.8, 1.2], [1.0]], "value 0 must be a number, got an array"),
    (2, "noise", [0.1, [0.2]], "value 1 must be a number, got an array"),
    (1, "disturbance", [[0.1]], "value 0 must be a number, got an array"),
    (2, "seed", [[1, 2]], "value 0 must be a number, got an array"),
    (3, "observer_delay", [0, [1]], "value 1 must be a number, got an array"),
    (1, "input_delay", ['"1"'], "value 0 must be a number, got a string"),
    (2, "computation_delay", [[0, 1], [2]], "value 0 must be a number, got an array"),
    (2, "G", [[[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0]]], "value 0: rows must all have the same length"),
    (2, "G", [[1.0, 0.0, 0.0, 0.0]], "value 0: must be an array of rows (arrays of numbers)"),
    (2, "G", [[[1.0, 0.0, 0.0, 0.0]]], "value 0: must have shape 2 x 4 (one row per input, one column per state)"),
    (1, "G", [[1.0, 0.0, 0.0, 0.0], [1.0, 0.0]], "value 1: must have 4 entries"),
    (1, "G", [[[1.0, 0.0, 0.0, 0.0]]], "value 0: entry 0 must be a number, got an array"),
    (3, "Q", [np.eye(N).tolist(), [[1.0, 0.0], [0.0]]], "value 1: rows must all have the same length"),
    (2, "Q", [[1.0, 1.0, 1.0, 1.0]], "value 0: must be an array of rows"),
    (2, "Q_diag", [[1.0, 1.0, 1.0, 1.0], [1.0, [1.0], 1.0, 1.0]], "value 1: entry 1 must be a number"),
    (2, "poles", [[0.5, 0.6], [0.5]], "value 1: must have 2 entries (n - m = 4 - 2"),
    (3, "poles", [[0.5, 0.6]], "value 0: must have 1 entry (n - m = 4 - 3"),
    (1, "poles", [[0.5, [0.6], 0.7]], "value 0: entry 1 must be a number or a string"),
    (2, "poles", [0.5, 0.6], "value 0: must be an array of poles"),
]


NESTED = [("model", "A"), ("model", "B"), ("model", "C"), ("design", "poles"), ("design", "K"), ("design", "phi"),
          ("design", "G"), ("design", "Q"), ("design", "Q_diag"), ("observer", "H"), ("observer", "poles"),
          ("observer", "Qn"), ("observer", "Rn"), ("simulation", "x0"), ("simulation", "xh0"),
          ("simulation", "u_max"), ("simulation", "reference"), ("simulation", "disturbance"),
          ("simulation", "noise"), ("plant", "A"), ("plant", "B"), ("plant", "C")]


SHAPES = ['[[0.1, 0.2], [0.3]]', '[[[0.1]], [0.2]]', '[0.1, [0.2]]', '[[0.1, [0.2]]]', '[[], []]', '[[]]',
          '[{ a = 1 }]', '[[1.0, 0.0], [0.0, 1.0]]', '[[[1.0, 0.0], [0.0, 1.0]]]', '[1.0, 2.0]']


# The shipped example of two inputs and two outputs
TWO = files("obdsmc") / "examples" / "two_channels.toml"


# A small, fast config (no PNG is written for a bad one): the Section 4.3 double integrator.
GOOD = {
    "model": {"A": "[[1.0, 0.0], [0.02, 1.0]]", "B": "[0.02, 0.0002]", "C": "[0.0, 1.12133]", "Ts": "0.02"},
    "design": {"Q_diag": "[5, 100]", "K": "0.25", "phi": "1.0"},
    "observer": {"poles": '["0.506+0.739j", "0.506-0.739j"]'},
    "simulation": {"steps": "60", "observer_delay": "1", "settling_time": "0.5"},
    "grid": {"K": "[0.1, 0.25]", "metrics": '["ise"]'},
}


WRONG_VALUES = ['"abc"', "true", "[1.0, 2.0]", "{ a = 1 }", "1e400", "-1", str(2**70), "[]", '[["x"]]', "nan"]


def toml(cfg) -> str:
    return "\n".join(f"[{t}]\n" + "".join(f"{k} = {v}\n" for k, v in kv.items()) for t, kv in cfg.items())


def with_value(table, key, value):
    cfg = {t: dict(kv) for t, kv in GOOD.items()}
    cfg[table][key] = value
    return cfg


def run(capsys, args):
    code = main(args)
    err = capsys.readouterr().err
    return code, err


def assert_one_line_error(code, err):
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err


CASES = [(t, k, val) for t, kv in GOOD.items() for k in kv for val in WRONG_VALUES]


# The same corpus on a config of two inputs and two outputs: per-input K and u_max, a per-output reference, the
# Kalman observer, per-input rows in the grid.
GOOD_TWO = {
    "model": {"A": "[[0.9, 0.1, 0.0], [0.0, 0.8, 0.1], [0.0, 0.0, 0.7]]", "B": "[[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]",
              "C": "[[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]", "Ts": "0.1"},
    "design": {"poles": "[0.5]", "K": "[0.05, 0.1]", "phi": "1.0"},
    "observer": {"Qn": "1e-3", "Rn": "[[1e-4, 0.0], [0.0, 4e-4]]"},
    "simulation": {"steps": "40", "reference": "[1.0, 0.0]", "rho": "10.0", "u_max": "[2.0, 2.0]",
                   "x0": "[0.1, 0.0, 0.0]"},
    "grid": {"K": "[[0.02, 0.05], [0.1, 0.2]]", "phi": "[1.0, 2.0]", "poles": "[[0.5], [0.8]]", "metrics": '["ise"]'},
}


WRONG_NESTING = ["[[0.1, 0.2], [0.3]]", "[0.1, [0.2]]", "[[[0.1]]]", "[[], []]", "[[1.0, 0.0], [0.0, 1.0]]"]
CASES_TWO = [(t, k, val) for t, kv in GOOD_TWO.items() for k in kv for val in WRONG_VALUES + WRONG_NESTING]


BAD_FILES = {
    "binary": b"\x00\x01\x02\xff\xfe\x89PNG\r\n\x1a\n",
    "latin-1": "[model]\nname = \"caf\xe9\"\n".encode("latin-1"),
    "bad toml": b"[model\nA = ",
    "duplicate table": b"[model]\n[model]\n",
    "empty": b"",
    "unknown table": b"[modle]\n",
    "not tables": b"model = 3\ndesign = 1\nobserver = 2\nsimulation = 4\n",
}


def test_example_config_ships_with_the_package():
    assert EXAMPLE.is_file()
    assert "[design]" in EXAMPLE.read_text(encoding="utf-8")


def test_simulate_the_example_writes_csv_and_figure(tmp_path, capsys):
    assert main(["simulate", str(EXAMPLE), "--out", str(tmp_path)]) == 0
    rows = _read_csv(tmp_path / "beam.csv")
    png = tmp_path / "beam.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert list(rows[0])[:8] == ["k", "t", "y", "y_desired", "y_estimate", "e", "u", "s"]
    assert {"x4", "xh4", "xd4"} <= set(rows[0])
    # The CSV is the simulator's run of the configured loop.
    m = models.flexible_beam()
    ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([7000.0, 250, 1, 1])),
                            obdsmc.observer_gain(m.A, m.C, [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j,
                                                            0.985 - 0.015j]), 0.25, 1.0)
    tr = obdsmc.simulate(ctl, obdsmc.xd_lqr(m, 250), plant=models.flexible_beam(damping="physical"), observer_delay=1)
    assert len(rows) == len(tr.t)
    np.testing.assert_allclose([float(r["e"]) for r in rows], tr.y - tr.y_desired, rtol=1e-9, atol=1e-12)
    out = capsys.readouterr().out
    assert "bounded" in out and "wrote" in out


def test_simulate_own_matrices(tmp_path):
    cfg = _write(tmp_path, OWN, "own.toml")
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "o")]) == 0
    rows = _read_csv(tmp_path / "o" / "own.csv")
    assert len(rows) == 100 and "x2" in rows[0] and "x3" not in rows[0]
    built = load_config(cfg)
    np.testing.assert_allclose(np.sort_complex(built["controller"].observer_eigenvalues()), [0.5 - 0.2j, 0.5 + 0.2j])
    assert built["model"].name == "cart"


def test_simulate_reduced_design_on_the_beam(tmp_path):
    cfg = _write(tmp_path, REDUCED_ON_BEAM, "reduced.toml")
    assert main(["simulate", str(cfg), "--out", str(tmp_path)]) == 0
    head = list(_read_csv(tmp_path / "reduced.csv")[0])
    assert "x4" in head and "xh2" in head and "xh3" not in head
    built = load_config(cfg)
    assert built["plant"].n == 4 and built["model"].n == 2 and built["sim"]["observer_delay"] == 1


@pytest.mark.parametrize("what, text, key, problem", BAD, ids=[b[0] for b in BAD])
def test_bad_config_names_the_key_and_exits_2(tmp_path, capsys, what, text, key, problem):
    cfg = _write(tmp_path, text)
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert key in err and problem in err, err
    assert "Traceback" not in err
    assert not (tmp_path / "out" / "cfg.csv").exists()


@pytest.mark.parametrize("text, key, problem", [
    (_replace(OWN, "A = [[1.0, 0.02], [0.0, 1.0]]", "A = [[1.0, 0.02]]"), "[model] A", "square"),
    (_replace(OWN, "B = [0.0002, 0.02]", "B = [0.0002]"), "[model] B", "2 entries"),
    (_replace(OWN, "C = [1.0, 0.0]\n", ""), "[model] C", "missing key"),
    (_replace(OWN, "Ts = 0.02", "Ts = 0"), "[model] Ts", "> 0"),
    (OWN + '\n[plant]\nA = [[1.0]]\nB = [1.0]\nC = [1.0]\nTs = 0.01\n', "[plant] Ts", "sampling period"),
    (_replace(OWN, "B = [0.0002, 0.02]", "B = [0.0, 0.0]"), "[model]", "B"),
])
def test_bad_own_matrices(tmp_path, capsys, text, key, problem):
    cfg = _write(tmp_path, text)
    assert main(["simulate", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert key in err and problem in err, err


def test_missing_file(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "nope.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_config_error_carries_the_key(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_config(_write(tmp_path, _replace(BASE, "K = 0.25", "K = [1]")))
    assert info.value.key == "[design] K" and isinstance(info.value, ValueError)


def test_console_entry_point_exit_code_and_help(tmp_path):
    cfg = _write(tmp_path, _replace(BASE, "steps = 250", "steps = true"))
    run = subprocess.run([sys.executable, "-m", "obdsmc", "simulate", str(cfg)], capture_output=True, text=True,
                         cwd=tmp_path)
    assert run.returncode == 2
    assert "[simulation] steps" in run.stderr and "Traceback" not in run.stderr
    run = subprocess.run([sys.executable, "-m", "obdsmc", "simulate", "--help"], capture_output=True, text=True)
    assert run.returncode == 0
    for word in ("Config format", "Q_diag", "observer_delay", "[plant]", "beam.toml"):
        assert word in run.stdout
    assert CONFIG_FORMAT.splitlines()[0] in run.stdout and "``" not in run.stdout


def test_sweep_the_example_writes_one_row_per_point(tmp_path, capsys):
    assert main(["sweep", str(EXAMPLE), "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "swept          27 points (Q x3, observer_delay x3, K x3)" in printed and "best ise" in printed
    with (tmp_path / "beam-sweep.csv").open(encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 27
    assert list(rows[0]) == ["Q", "observer_delay", "K", "ise", "max_abs_e", "max_abs_u", "settling_time",
                             "diverged_at", "failed"]
    # The rows are the library's sweep of the same config, to the last bit.
    built = load_config(EXAMPLE)
    res = obdsmc.sweep(built["controller"], built["xd"], **built["sim"], metrics=["ise", "max_abs_u"],
                       grid={"Q": [[1.0, 1, 1, 1], [7000, 250, 1, 1], [3000, 9000, 1, 1]],
                             "observer_delay": [0, 1, 2], "K": [0.1, 0.25, 0.5]})
    for row, idx in zip(rows, np.ndindex(*res.shape)):
        assert float(row["ise"]) == res["ise"][idx] and int(row["diverged_at"]) == res.diverged_at[idx]
        assert row["K"] == repr(float(res.point(idx)["K"]))


@pytest.mark.parametrize(
    "grid, simulation, key, problem",
    [
        ("", "", "[grid]", "missing table: obdsmc sweep needs a [grid]"),
        ("[grid]\nKp = [0.1]\n", "", "[grid] Kp", "unknown key (did you mean 'K'?)"),
        ("[grid]\nK = 0.1\n", "", "[grid] K", "must be a non-empty array of values, got a number"),
        ("[grid]\nK = []\n", "", "[grid] K", "must be a non-empty array of values, got an empty array"),
        ("[grid]\nK = [0.1, -1.0]\n", "", "[grid]", "grid['K'][1]: the sliding gain must be non-negative and finite, got -1"),
        ("[grid]\nQ_diag = [[1, 1]]\n", "", "[grid] Q_diag", "must have 4 entries"),
        ("[grid]\nK = [0.1]\nmetrics = ['ISE']\n", "", "[grid]", "metrics: unknown metric 'ISE'"),
        ("[grid]\nzip = true\n", "", "[grid]", "has no key to sweep"),
        ("[grid]\nnoise = [0.1]\n", "noise = 0.01\n", "[grid] noise",
         "[simulation] noise already sets a white-noise level"),
    ],
)
def test_bad_sweep_config_names_the_key(tmp_path, capsys, grid, simulation, key, problem):
    text = EXAMPLE.read_text(encoding="utf-8")
    text = text[:text.rindex("[grid]")].replace("[simulation]\n", "[simulation]\n" + simulation) + grid
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text, encoding="utf-8")
    assert main(["sweep", str(cfg), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"obdsmc sweep: {cfg}: {key}: " in err and problem in err, err


@pytest.mark.parametrize("m", [1, 2])
def test_sweep_reaching_metrics_and_their_options_are_the_api_sweep(tmp_path, capsys, m):
    K = [0.05, 0.2]
    width = "[0.02, 0.05]" if m > 1 else "0.02"
    cfg = _write_config(tmp_path, _config(m, 2, {("grid", "K"): K, ("grid", "metrics"):
                                            '["tail_band", "settled_step", "hf_energy"]', ("grid", "width"): width,
                                            ("grid", "tail"): 0.25, ("grid", "cutoff"): 5.0}))
    assert main(["sweep", str(cfg), "--out", str(tmp_path)]) == 0
    with (tmp_path / "c-sweep.csv").open(encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    built = load_config(cfg)
    res = obdsmc.sweep(built["controller"], built["xd"], grid={"K": K}, metrics=["tail_band", "settled_step",
                                                                                "hf_energy"],
                       width=[0.02, 0.05] if m > 1 else 0.02, tail=0.25, cutoff=5.0, **built["sim"])
    for row, i in zip(rows, range(len(res))):
        for name in ("tail_band", "settled_step", "hf_energy"):
            assert float(row[name]) == res[name][i], name
    # a reaching option's value is the sweep's to check, reported on [grid]
    bad = _write_config(tmp_path, _config(m, 2, {("grid", "K"): K, ("grid", "metrics"): '["tail_band"]',
                                            ("grid", "tail"): 1.5}), name="bad.toml")
    capsys.readouterr()
    assert main(["sweep", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"obdsmc sweep: {bad}: [grid]: " in err and "tail" in err, err


def test_sweep_threads_must_be_positive(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["sweep", str(EXAMPLE), "--threads", "0"])
    assert "--threads: must be a positive integer, got '0'" in capsys.readouterr().err


def test_reproduce_quiet_prints_nothing(tmp_path, capsys, monkeypatch):
    """``--quiet`` hands reproduce an echo that prints nothing; without it the tables are printed. (reproduce
    itself prints only through ``echo``; reproduce/test_reproduce.py runs the real one.)"""
    import obdsmc.cli as cli

    def fake_reproduce(out, *, echo=print, certify=False):
        assert certify is False  # the certificates only when asked for
        (tmp_path / "res").mkdir(exist_ok=True)
        echo("| design | G |")
        echo(f"wrote {out}/designs.md")
        return []

    monkeypatch.setattr(cli, "reproduce", fake_reproduce)
    assert main(["reproduce", "--out", str(tmp_path / "res"), "--quiet"]) == 0
    assert capsys.readouterr() == ("", "")
    assert main(["reproduce", "--out", str(tmp_path / "res")]) == 0
    assert "wrote" in capsys.readouterr().out


def test_reproduce_quiet_still_reports_errors(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("", encoding="utf-8")
    assert main(["reproduce", "--quiet", "--out", str(blocker)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and f"obdsmc reproduce: --out {blocker}: --out: {blocker} exists and is not a folder" in err
    assert "Traceback" not in err


def test_reproduce_help_documents_quiet():
    run = subprocess.run([sys.executable, "-m", "obdsmc", "reproduce", "--help"], capture_output=True, text=True)
    assert run.returncode == 0 and "--quiet" in run.stdout and "errors" in run.stdout


def test_continuous_model_is_discretised_with_c2d(tmp_path):
    cfg = _write(tmp_path, CONTINUOUS, "cont.toml")
    built = load_config(cfg)
    m = built["model"]
    A, B = obdsmc.c2d([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], 0.02)
    assert np.array_equal(m.A, A) and np.array_equal(m.B, B) and np.array_equal(m.C, [1.0, 0.0])
    assert np.array_equal(m.Ac, [[0.0, 1.0], [0.0, 0.0]]) and np.array_equal(m.Bc, [0.0, 1.0])
    assert m.Ts == 0.02 and m.name == "cart"
    # The double integrator's zero-order hold is the discrete model of the OWN config, to round-off.
    own = load_config(_write(tmp_path, OWN, "own.toml"))["model"]
    np.testing.assert_allclose(m.A, own.A, atol=1e-15)
    np.testing.assert_allclose(m.B, own.B, rtol=1e-12)
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "o")]) == 0
    assert len(_read_csv(tmp_path / "o" / "cont.csv")) == 100


def test_continuous_true_plant_and_C_for_Cc(tmp_path):
    text = OWN + "\n[plant]\nAc = [[0.0, 1.0], [0.0, -0.5]]\nBc = [0.0, 1.0]\nC = [1.0, 0.0]\nTs = 0.02\n"
    built = load_config(_write(tmp_path, text))
    A, B = obdsmc.c2d([[0.0, 1.0], [0.0, -0.5]], [0.0, 1.0], 0.02)
    assert np.array_equal(built["plant"].A, A) and np.array_equal(built["plant"].B, B)
    assert built["plant"].name == "plant from config" and built["model"].Ac is None


@pytest.mark.parametrize("text, key, problem", [
    (CONTINUOUS.replace("Ac = [[0.0, 1.0], [0.0, 0.0]]", "Ac = [[0.0, 1.0], [0.0, 0.0]]\nA = [[1.0, 0.0], [0.0, 1.0]]"),
     "[model] A", "not both"),
    (CONTINUOUS.replace("Cc = [1.0, 0.0]", "Cc = [1.0, 0.0]\nC = [1.0, 0.0]"), "[model] C", "not both"),
    (CONTINUOUS.replace("Bc = [0.0, 1.0]\n", ""), "[model] Bc", "missing key"),
    (CONTINUOUS.replace("Cc = [1.0, 0.0]\n", ""), "[model] Cc", "missing key"),
    (CONTINUOUS.replace("Ts = 0.02", "# no Ts"), "[model] Ts", "missing key"),
    (CONTINUOUS.replace("Ac = [[0.0, 1.0], [0.0, 0.0]]", "Ac = [[0.0, 1.0]]"), "[model] Ac", "square"),
    (CONTINUOUS.replace("Bc = [0.0, 1.0]", "Bc = [1.0]"), "[model] Bc", "2 entries"),
    (CONTINUOUS.replace("Ts = 0.02", "Ts = -0.02"), "[model] Ts", "> 0"),
    (CONTINUOUS.replace("Ac = [[0.0, 1.0], [0.0, 0.0]]", 'Ac = [[0.0, 1.0], [0.0, "x"]]'), "[model] Ac",
     "entry (1, 1) must be a number"),
    (CONTINUOUS.replace("Ac = [[0.0, 1.0], [0.0, 0.0]]", "Ac = [[0.0, 1.0], [0.0, 1e308]]"), "[model] Ts",
     "exceeds 1e15; rescale"),
    (CONTINUOUS.replace("Bc = [0.0, 1.0]", "Bc = [0.0, 0.0]"), "[model]", "B: is zero"),
])
def test_bad_continuous_model_names_the_key(tmp_path, capsys, text, key, problem):
    cfg = _write(tmp_path, text)
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{key}" in err and problem in err and "Traceback" not in err, err
    assert not (tmp_path / "out" / "cfg.csv").exists()


def test_help_documents_the_continuous_model():
    assert "Ac = [[" in CONFIG_FORMAT and "Cc = [" in CONFIG_FORMAT and "obdsmc.c2d" in CONFIG_FORMAT


@pytest.mark.filterwarnings('ignore::obdsmc.ReferenceWarning')
def test_cli_takes_matrix_b_c_g_k_phi(tmp_path):
    import csv

    from obdsmc import cli

    cfg = tmp_path / "two.toml"
    cfg.write_text(TWO_INPUT_TOML, encoding="utf-8")
    lines: list[str] = []
    paths = cli.run_config(cfg, tmp_path / "out", echo=lines.append)
    assert [p.name for p in paths] == ["two.csv", "two.png"]
    built = cli.load_config(cfg)
    ctl = built["controller"]
    assert (ctl.model.m, ctl.model.p) == (2, 2) and ctl.G.shape == (2, 3) and ctl.H.shape == (3, 2)
    tr = obdsmc.simulate(ctl, built["xd"], **built["sim"])
    with paths[0].open(encoding="utf-8") as f:
        rows = list(csv.reader(f))
    assert rows[0][:6] == ["k", "t", "y[0]", "y[1]", "y_desired[0]", "y_desired[1]"] and "u[1]" in rows[0]
    assert "s[1]" in rows[0]
    u2 = [float(r[rows[0].index("u[1]")]) for r in rows[1:]]
    np.testing.assert_allclose(u2, tr.u[:, 1], rtol=1e-11, atol=1e-300)
    assert any(line.startswith("G              [1, 0.5, 0]; [0, 0.2, 1]") for line in lines)
    sweep_paths = cli.run_sweep_config(cfg, tmp_path / "out", echo=lines.append)
    with sweep_paths[0].open(encoding="utf-8") as f:
        rows = list(csv.reader(f))
    assert len(rows) == 1 + 6 and rows[1][0] == "0.1 0.2"
    bad = tmp_path / "bad.toml"
    bad.write_text(TWO_INPUT_TOML.replace("K = [0.1, 0.2]\n", "K = [0.1, 0.2, 0.3]\n", 1), encoding="utf-8")
    with pytest.raises(cli.ConfigError, match=r"K.*must have 2 entries \(one per input, m = 2\)"):
        cli.load_config(bad)


# --- several inputs and outputs -------------------------------------------------------------------------------------

@pytest.mark.parametrize("m, p", CHANNELS, ids=[f"m{m}p{p}" for m, p in CHANNELS])
def test_simulate_m_inputs_p_outputs_is_the_api_run(tmp_path, capsys, m, p):
    cfg = _write_config(tmp_path, _config(m, p))
    ctl, xd, tr = _api_run(m, p)
    built = load_config(cfg)
    np.testing.assert_array_equal(built["controller"].G, ctl.G)
    np.testing.assert_array_equal(built["controller"].H, ctl.H)
    np.testing.assert_array_equal(built["xd"], xd)
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "o")]) == 0
    assert "bounded" in capsys.readouterr().out
    _check_csv_is_the_run(_read_columns(tmp_path / "o" / "c.csv"), tr, m, p)
    assert (tmp_path / "o" / "c.png").read_bytes()[:8] == PNG
    if p <= m:  # a step: the desired outputs reach the levels
        np.testing.assert_allclose(xd[-1] @ ctl.model.C.T, _levels(m, p) if p > 1 else 1.0, atol=1e-6)


def test_simulate_as_a_subprocess(tmp_path):
    m, p = 2, 3
    cfg = _write_config(tmp_path, _config(m, p))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(x for x in sys.path if x))
    run = subprocess.run([sys.executable, "-m", "obdsmc", "simulate", str(cfg), "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path, env=env)
    assert run.returncode == 0, run.stderr
    _check_csv_is_the_run(_read_columns(tmp_path / "o" / "c.csv"), _api_run(m, p)[2], m, p)
    assert (tmp_path / "o" / "c.png").read_bytes()[:8] == PNG
    assert f"wrote {tmp_path / 'o' / 'c.png'}" in run.stdout


# [design] poles and [grid] poles: n - m eigenvalues of the sliding motion
@pytest.mark.parametrize("m", [1, 2, 3])
def test_design_poles_count_is_n_minus_m(tmp_path, capsys, m):
    for count in (N - m - 1, N - m + 1):
        cfg = _write_config(tmp_path, _config(m, 1, {("design", "poles"): [0.3, 0.4, 0.5, 0.6][:count]}))
        with pytest.raises(ConfigError) as info:
            load_config(cfg)
        assert info.value.key == "[design] poles"
        want = "(n - 1 for the 4-state design model)" if m == 1 else \
            f"(n - m = 4 - {m} for the 4-state design model of {m} inputs)"
        assert info.value.problem == (f"must have {N - m} entr{'y' if N - m == 1 else 'ies'} {want}, got {count}")
        assert main(["simulate", str(cfg), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert err.count("must have") == 1 and "place_g" not in err
    built = load_config(_write_config(tmp_path, _config(m, 1)))
    eig = np.linalg.eigvals(built["controller"].equivalent_matrix())
    gammas = 1 - np.array([0.1, 0.2, 0.3][:m] if m > 1 else [0.2])
    np.testing.assert_allclose(np.sort(eig.real), np.sort(np.r_[[0.3, 0.4, 0.5][:N - m], gammas]), atol=1e-9)


@pytest.mark.parametrize("m", [1, 2, 3])
def test_sweep_poles_and_per_input_gains_is_the_api_sweep(tmp_path, capsys, m):
    poles = [[0.3, 0.4, 0.5][:N - m], [0.6, 0.5, 0.2][:N - m]]
    K = [[0.05, 0.1, 0.15][:m], [0.2, 0.1, 0.3][:m]] if m > 1 else [0.05, 0.2]
    cfg = _write_config(tmp_path, _config(m, 2, {("grid", "poles"): poles, ("grid", "K"): K, ("grid", "metrics"):
                                            '["ise", "max_abs_u"]'}))
    assert main(["sweep", str(cfg), "--out", str(tmp_path)]) == 0
    assert "swept          4 points (poles x2, K x2)" in capsys.readouterr().out
    with (tmp_path / "c-sweep.csv").open(encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    built = load_config(cfg)
    res = obdsmc.sweep(built["controller"], built["xd"], grid={"poles": poles, "K": K}, metrics=["ise", "max_abs_u"],
                       **built["sim"])
    assert len(rows) == len(res) == 4
    for row, idx in zip(rows, np.ndindex(*res.shape)):
        assert float(row["ise"]) == res["ise"][idx] and float(row["max_abs_u"]) == res["max_abs_u"][idx]
        assert row["K"] == " ".join(repr(float(k)) for k in np.atleast_1d(res.point(idx)["K"]))
    # ... and each point is the simulation of its design
    ctl = built["controller"]
    G = obdsmc.place_g(ctl.model.A, ctl.model.B, poles[1])
    tr = obdsmc.simulate(obdsmc.Controller(ctl.model, G, ctl.H, np.asarray(K[0]), 1.0), built["xd"], **built["sim"])
    assert obdsmc.metrics(tr, "ise")["ise"] == res["ise"][1, 0]


# The Kalman observer: [observer] Qn and Rn
@pytest.mark.parametrize("p", [1, 2, 3])
def test_kalman_observer_numbers_and_matrices(tmp_path, p):
    rng = np.random.default_rng(p)
    L = rng.standard_normal((N, N))
    Qn = L @ L.T / N
    R = rng.standard_normal((p, p))
    Rn = R @ R.T + np.eye(p)
    A, _, C = _system(2, p)
    for qn, rn, want_q, want_r in [(0.01, 0.1, 0.01 * np.eye(N), 0.1 * np.eye(p)),
                                   (Qn, 0.5, Qn, 0.5 * np.eye(p)),
                                   (0.2, Rn, 0.2 * np.eye(N), Rn),
                                   (Qn, Rn, Qn, Rn)]:
        cfg = _write_config(tmp_path, _config(2, p, {("observer", "Qn"): qn, ("observer", "Rn"): rn}))
        H = load_config(cfg)["controller"].H
        np.testing.assert_array_equal(H, obdsmc.kalman_gain(A, C, want_q, want_r))
        # the steady-state Kalman gain, checked against the Riccati equation it solves
        Cm = np.atleast_2d(C)
        P = _dare_predictor(A, Cm, want_q, want_r)
        np.testing.assert_allclose(np.reshape(H, (N, p)), A @ P @ Cm.T @ np.linalg.inv(Cm @ P @ Cm.T + want_r),
                                   rtol=1e-7, atol=1e-10)
    assert "Qn = " in CONFIG_FORMAT and "Rn = " in CONFIG_FORMAT and "kalman_gain" in CONFIG_FORMAT


@pytest.mark.parametrize("observer, key, problem", [
    ({"Qn": 0.01}, "[observer] Rn", "missing key: the Kalman observer needs Rn"),
    ({"Rn": 0.1}, "[observer] Rn", "the Kalman observer needs Qn"),
    ({"Qn": 0.01, "Rn": 0.1, "H": [[0.1, 0.0]] * 4}, "[observer] Qn", "give exactly one of poles, H, Qn with Rn"),
    ({"Qn": 0.01, "Rn": 0.1, "poles": [0.1, 0.2, 0.3, 0.4]}, "[observer] Qn", "give exactly one"),
    ({}, "[observer]", "give exactly one of poles, H, Qn with Rn (Kalman) (missing key)"),
    ({"Qn": -0.01, "Rn": 0.1}, "[observer] Qn", "must be >= 0"),
    ({"Qn": 0.01, "Rn": 0}, "[observer] Rn", "must be > 0"),
    ({"Qn": 0.01, "Rn": '"big"'}, "[observer] Rn", "must be a number, got a string"),
    ({"Qn": [[1.0, 0.0], [0.0, 1.0]], "Rn": 0.1}, "[observer] Qn", "must have shape 4 x 4 (n x n for the 4-state"),
    ({"Qn": 0.01, "Rn": [[1.0]]}, "[observer] Rn", "must have shape 2 x 2 (p x p for the design model's 2 outputs)"),
    ({"Qn": 0.01, "Rn": [[1.0, 0.0], [0.0]]}, "[observer] Rn", "rows must all have the same length"),
    ({"Qn": [0.1, 0.1, 0.1, 0.1], "Rn": 0.1}, "[observer] Qn", "must be an array of rows"),
    ({"Qn": -np.eye(N), "Rn": 0.1}, "[observer] Qn", "positive semidefinite"),
    ({"Qn": 0.01, "Rn": [[1.0, 2.0], [2.0, 1.0]]}, "[observer] Rn", "positive definite"),
])
def test_bad_kalman_observer_names_the_key(tmp_path, capsys, observer, key, problem):
    cfg = _config(2, 2)
    cfg["observer"] = observer
    path = _write_config(tmp_path, cfg)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.key == key and problem in info.value.problem, str(info.value)
    assert main(["simulate", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"{key}: " in err and "unexpected" not in err and len(err.strip().splitlines()) == 1


# The step reference: one level per output
def test_reference_levels_per_output(tmp_path):
    m, p = 2, 2
    A, B, C = _system(m, p)
    model = obdsmc.Model(A, B, C, 0.05)
    for ref, r in [([1.0, 0.0], [1.0, 0.0]), ([0.0, -2.0], [0.0, -2.0]), (0.5, [0.5, 0.5]), (None, [1.0, 1.0])]:
        built = load_config(_write_config(tmp_path, _config(m, p, {("simulation", "reference"): ref})))
        xd = obdsmc.xd_lqr(model, 60, rho=10.0, r=r)
        np.testing.assert_array_equal(built["xd"], xd)
        np.testing.assert_allclose(xd[-1] @ model.C.T, r, atol=1e-6)
    # settling_time searches the weight for the step in the direction of the levels, for every m
    built = load_config(_write_config(tmp_path, _config(m, p, {("simulation", "rho"): None,
                                                         ("simulation", "settling_time"): 1.5,
                                                         ("simulation", "steps"): 100})))
    np.testing.assert_array_equal(built["xd"], obdsmc.xd_lqr(model, 100, 1.5, r=[1.0, -0.5]))
    # a regulation: x_d = 0
    built = load_config(_write_config(tmp_path, _config(3, 2, {("simulation", "reference"): 0})))
    assert built["xd"].shape == (61, N) and not built["xd"].any()


def test_one_output_reference_is_the_thesis_step(tmp_path):
    built = load_config(_write_config(tmp_path, _config(2, 1, {("simulation", "reference"): 2.0})))
    model = built["model"]
    np.testing.assert_array_equal(built["xd"], obdsmc.xd_lqr(model, 60, rho=10.0, r=2.0))


@pytest.mark.parametrize("m, p, ref, problem", [
    (2, 2, [1.0, 0.0, 0.0], "must have 2 entries (one per output, p = 2), got 3"),
    (2, 2, [1.0, '"a"'], "entry 1 must be a number, got a string"),
    (2, 2, [[1.0, 0.0]], "entry 0 must be a number, got an array"),
    (2, 2, "true", "must be a number, got a boolean"),
    (2, 1, [1.0], "must be a number, got an array"),
    (1, 2, [1.0, 1.0], "the plant cannot hold"),
    (1, 2, None, "the default step, 1 for every output: "),
])
def test_bad_reference_names_the_key(tmp_path, capsys, m, p, ref, problem):
    cfg = _config(m, p, {("simulation", "reference"): ref})  # None: the key left out
    path = _write_config(tmp_path, cfg)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.key == "[simulation] reference" and problem in info.value.problem, str(info.value)
    assert not info.value.problem.startswith("r: ")
    assert main(["simulate", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "[simulation] reference: " in err and "unexpected" not in err


@pytest.mark.parametrize("m, key, value, problem", RAGGED, ids=[f"m{r[0]}-{r[1]}-{i}" for i, r in enumerate(RAGGED)])
def test_wrongly_nested_grid_values_name_the_key(tmp_path, capsys, m, key, value, problem):
    path = _write_config(tmp_path, _config(m, 1, {("grid", key): value}))
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"obdsmc sweep: {path}: [grid] {key}: {problem}" in err, err
    assert "unexpected" not in err and len(err.strip().splitlines()) == 1


def test_two_surface_keys_in_the_grid_are_refused(tmp_path, capsys):
    path = _write_config(tmp_path, _config(1, 1, {("grid", "Q_diag"): [[1.0] * N], ("grid", "Q"): [np.eye(N)]}))
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "[grid] Q: give only one of G, Q, Q_diag, poles" in capsys.readouterr().err


@pytest.mark.parametrize("m, p", [(1, 1), (2, 2), (3, 1), (1, 3)])
def test_every_array_key_with_every_wrong_nesting(tmp_path, capsys, m, p):
    """No nesting of any key reaches the 'unexpected error' path: each run exits 0 or with one line naming the
    table."""
    surfaces = {"G", "Q", "Q_diag", "poles"}
    for (table, key), value in itertools.product(NESTED, SHAPES):
        cfg = _config(m, p)
        if table == "design" and key in surfaces:
            for k in surfaces:
                cfg["design"].pop(k, None)
        if table == "observer":
            cfg["observer"] = {"Qn": 0.01, "Rn": 0.1} if key in ("Qn", "Rn") else {}
        if table == "plant":
            cfg["plant"] = dict(cfg["model"])
        cfg[table][key] = value
        path = _write_config(tmp_path, cfg)
        code = main(["simulate", str(path), "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err
        assert "unexpected" not in err and "Traceback" not in err, (table, key, value, err)
        assert code == 0 or (code == 2 and len(err.strip().splitlines()) == 1 and f"[{table}]" in err), \
            (table, key, value, err)


def test_two_channel_example_is_the_api_run(tmp_path, capsys):
    assert TWO.is_file()
    A = [[0.9, 0.1, 0.0], [0.0, 0.8, 0.1], [0.0, 0.0, 0.7]]
    B = [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]
    C = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    model = obdsmc.Model(A, B, C, 0.1)
    plant = obdsmc.Model([[0.9, 0.1, 0.0], [0.0, 0.8, 0.1], [0.0, 0.0, 0.75]], B, C, 0.1)
    ctl = obdsmc.Controller(model, obdsmc.place_g(model.A, model.B, [0.5]),
                            obdsmc.kalman_gain(model.A, model.C, 1e-3 * np.eye(3), np.diag([1e-4, 4e-4])),
                            np.array([0.05, 0.1]), 1.0)
    xd = obdsmc.xd_lqr(model, 150, 3.0, r=[1.0, 0.0])
    tr = obdsmc.simulate(ctl, xd, plant=plant, noise=0.002, seed=1, u_max=np.array([2.0, 2.0]))
    assert main(["simulate", str(TWO), "--out", str(tmp_path)]) == 0
    assert "bounded" in capsys.readouterr().out
    _check_csv_is_the_run(_read_columns(tmp_path / "two_channels.csv"), tr, 2, 2)
    assert (tmp_path / "two_channels.png").read_bytes()[:8] == PNG
    np.testing.assert_allclose(xd[-1] @ model.C.T, [1.0, 0.0], atol=1e-6)
    assert main(["sweep", str(TWO), "--out", str(tmp_path)]) == 0
    assert "swept          6 points (K x3, poles x2)" in capsys.readouterr().out
    res = obdsmc.sweep(ctl, xd, grid={"K": [[0.02, 0.05], [0.05, 0.1], [0.1, 0.2]], "poles": [[0.5], [0.8]]},
                       plant=plant, noise=0.002, seed=1, u_max=np.array([2.0, 2.0]),
                       metrics=["ise", "iae", "settling_time"])
    with (tmp_path / "two_channels-sweep.csv").open(encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["ise"]) for r in rows] == res["ise"].ravel().tolist()
    assert [float(r["iae"]) for r in rows] == res["iae"].ravel().tolist()
    assert [float(r["settling_time"]) for r in rows] == res["settling_time"].ravel().tolist()
    assert np.all(np.isfinite(res["settling_time"]))  # output 1 steps and settles; output 2, held, is not timed


# --- adversarial configurations -------------------------------------------------------------------------------------

@pytest.mark.adversarial
@pytest.mark.parametrize("table, key, value", CASES, ids=[f"{t}.{k}={v}" for t, k, v in CASES])
def test_every_key_with_every_wrong_value(tmp_path, capsys, table, key, value):
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml(with_value(table, key, value)), encoding="utf-8")
    command = "sweep" if table == "grid" else "simulate"
    code, err = run(capsys, [command, str(cfg), "--out", str(tmp_path / "out")])
    if code == 0:  # some wrong-looking values are valid somewhere (-1 as a reference, [1, 2] as a grid axis)
        return
    assert_one_line_error(code, err)


@pytest.mark.adversarial
@pytest.mark.parametrize("table, key, value", CASES_TWO, ids=[f"{t}.{k}={v}" for t, k, v in CASES_TWO])
def test_every_key_of_a_two_channel_config_with_every_wrong_value(tmp_path, capsys, table, key, value):
    cfg = {t: dict(kv) for t, kv in GOOD_TWO.items()}
    cfg[table][key] = value
    path = tmp_path / "c.toml"
    path.write_text(toml(cfg), encoding="utf-8")
    command = "sweep" if table == "grid" else "simulate"
    code, err = run(capsys, [command, str(path), "--out", str(tmp_path / "out")])
    if code == 0:  # valid somewhere: [1.0, 2.0] as a grid axis, -1 as a reference
        return
    assert_one_line_error(code, err)
    assert "unexpected error" not in err and f"[{table}]" in err, err


@pytest.mark.adversarial
def test_the_two_channel_config_runs(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text(toml(GOOD_TWO), encoding="utf-8")
    for command in ("simulate", "sweep"):
        code, err = run(capsys, [command, str(path), "--out", str(tmp_path / "out")])
        assert code == 0, err


@pytest.mark.adversarial
@pytest.mark.parametrize("name", list(BAD_FILES))
@pytest.mark.parametrize("command", ["simulate", "sweep"])
def test_bad_files(tmp_path, capsys, name, command):
    cfg = tmp_path / "c.toml"
    cfg.write_bytes(BAD_FILES[name])
    assert_one_line_error(*run(capsys, [command, str(cfg), "--out", str(tmp_path / "o")]))


@pytest.mark.adversarial
@pytest.mark.parametrize("command", ["simulate", "sweep"])
def test_missing_file_and_folder_as_config(tmp_path, capsys, command):
    assert_one_line_error(*run(capsys, [command, str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")]))
    assert_one_line_error(*run(capsys, [command, str(tmp_path), "--out", str(tmp_path / "o")]))


@pytest.mark.adversarial
@pytest.mark.parametrize("command", ["simulate", "sweep"])
def test_output_paths_are_checked_before_the_run(tmp_path, capsys, command, monkeypatch):
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml(GOOD), encoding="utf-8")
    regular = tmp_path / "file"
    regular.write_text("x", encoding="utf-8")
    import obdsmc.cli as cli

    def no_run(*a, **k):
        raise AssertionError("the run started before the output paths were checked")

    monkeypatch.setattr(cli, "simulate", no_run)
    monkeypatch.setattr(cli, "sweep", no_run)
    for out in (regular, regular / "sub", tmp_path / "dev-null-like" / "\0bad"):
        code, err = run(capsys, [command, str(cfg), "--out", str(out)])
        assert_one_line_error(code, err)
        assert "--out" in err, err
    # The file to write is a folder.
    out = tmp_path / "o"
    (out / ("c.csv" if command == "simulate" else "c-sweep.csv")).mkdir(parents=True)
    code, err = run(capsys, [command, str(cfg), "--out", str(out)])
    assert_one_line_error(code, err)
    assert "is a folder" in err


@pytest.mark.adversarial
@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="needs a non-root POSIX user")
def test_unwritable_output_folder(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml(GOOD), encoding="utf-8")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        assert_one_line_error(*run(capsys, ["simulate", str(cfg), "--out", str(locked)]))
    finally:
        locked.chmod(0o700)


@pytest.mark.adversarial
def test_seed_over_two_to_the_64_and_steps_over_the_limits(tmp_path, capsys):
    for table, key, value, named in [("simulation", "seed", str(2**64), "[simulation] seed"),
                                     ("simulation", "seed", str(2**70), "[simulation] seed"),
                                     ("simulation", "steps", str(10**12), "[simulation] steps"),
                                     ("simulation", "observer_delay", str(2**70), "[simulation] observer_delay")]:
        cfg = tmp_path / "c.toml"
        cfg.write_text(toml(with_value(table, key, value)), encoding="utf-8")
        code, err = run(capsys, ["simulate", str(cfg), "--out", str(tmp_path / "o")])
        assert_one_line_error(code, err)
        assert named in err, err


@pytest.mark.adversarial
def test_a_run_that_diverges_at_sample_0_is_a_result(tmp_path, capsys):
    """x0 beyond the divergence bound: the run records no sample, the CLI reports it and writes its files."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml(with_value("simulation", "x0", "[1e300, 1e300]")), encoding="utf-8")
    code = main(["simulate", str(cfg), "--out", str(tmp_path / "o")])
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "DIVERGED at step 0" in out.out and "none (no sample recorded)" in out.out
    assert (tmp_path / "o" / "c.csv").exists() and (tmp_path / "o" / "c.png").exists()


@pytest.mark.adversarial
def test_end_to_end_no_traceback(tmp_path):
    """Through the interpreter, as a user runs it: a binary config and an output folder under a file."""
    binary = tmp_path / "b.toml"
    binary.write_bytes(BAD_FILES["binary"])
    good = tmp_path / "c.toml"
    good.write_text(toml(GOOD), encoding="utf-8")
    (tmp_path / "f").write_text("x", encoding="utf-8")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    for args in (["simulate", str(binary)], ["sweep", str(good), "--out", str(tmp_path / "f" / "o")]):
        out = subprocess.run([sys.executable, "-m", "obdsmc", *args], capture_output=True, text=True, timeout=60,
                             cwd=tmp_path, env=env)
        assert out.returncode == 2, out.stderr
        assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr


def test_reproduce_certify_asks_for_the_certificates(tmp_path, monkeypatch):
    """``obdsmc reproduce --certify`` runs the studies with the certificates (``certify.md``)."""
    import obdsmc.cli as cli

    seen = {}

    def fake_reproduce(out, *, echo=print, certify=False):
        seen["certify"] = certify
        return []

    monkeypatch.setattr(cli, "reproduce", fake_reproduce)
    assert cli.main(["reproduce", "--out", str(tmp_path / "res"), "--certify", "--quiet"]) == 0
    assert seen == {"certify": True}


# --- the switching law ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("m, p", [(1, 1), (2, 2), (3, 1)], ids=["m1p1", "m2p2", "m3p1"])
def test_design_law_keys_are_the_controller_keywords(tmp_path, capsys, m, p):
    """``[design] law`` and its parameters (a number, or one per input) build the controller the API builds; the run
    is the API's run to the last bit."""
    q = 4.0 if m == 1 else [4.0, 6.0, 8.0][:m]
    cfg = _write_config(tmp_path, _config(m, p, {("design", "law"): '"gao"', ("design", "q"): q,
                                                ("design", "epsilon"): 0.5}))
    ctl, xd, _ = _api_run(m, p)
    want = obdsmc.Controller(ctl.model, ctl.G, ctl.H, ctl.K, ctl.phi, law="gao", q=q, epsilon=0.5)
    built = load_config(cfg)["controller"]
    assert built.law == "gao"
    np.testing.assert_array_equal(built.q, want.q)
    np.testing.assert_array_equal(built.epsilon, want.epsilon)
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "o")]) == 0
    tr = obdsmc.simulate(want, xd, x0=[0.2, -0.1, 0.0, 0.1])
    _check_csv_is_the_run(_read_columns(tmp_path / "o" / "c.csv"), tr, m, p)


@pytest.mark.parametrize("changes, key, problem", [
    ({("design", "law"): 3}, "[design] law", "must be a string, got an integer"),
    ({("design", "law"): '"sliding"'}, "[design] law", "must be one of"),
    ({("design", "law"): '"gao"', ("design", "q"): 4.0}, "[design] epsilon", "law='gao' needs it"),
    ({("design", "q"): 4.0}, "[design] q", "not of the boundary-layer law"),
    ({("design", "law"): '"gao"', ("design", "q"): 40.0, ("design", "epsilon"): 0.5}, "[design] q",
     "0 < q Ts < 1"),
    ({("design", "law"): '"gao"', ("design", "q"): [1.0, 2.0, 3.0], ("design", "epsilon"): 0.5}, "[design] q",
     "must have 2 entries"),
    ({("design", "law"): '"gao"', ("design", "q"): [4.0, 40.0], ("design", "epsilon"): 0.5}, "[design] q",
     "q[1]: the reaching law needs 0 < q Ts < 1, got q Ts = 2.0"),
    ({("design", "law"): '"gao"', ("design", "q"): '"fast"', ("design", "epsilon"): 0.5}, "[design] q",
     "must be a number"),
])
def test_bad_law_keys_name_the_key(tmp_path, capsys, changes, key, problem):
    cfg = _write_config(tmp_path, _config(2, 2, changes))
    with pytest.raises(ConfigError) as err:
        load_config(cfg)
    assert err.value.key == key and problem in err.value.problem, str(err.value)
    assert main(["simulate", str(cfg), "--out", str(tmp_path / "o")]) == 2
    assert key in capsys.readouterr().err


def test_design_law_with_an_integer_parameter_and_per_input_bounds(tmp_path):
    """Bartoszewicz's law from the config: ``reaching_steps`` stays an integer, the bounds one per input."""
    cfg = _write_config(tmp_path, _config(2, 2, {("design", "law"): '"bartoszewicz"', ("design", "d_lower"): [-0.01, -0.02],
                                                ("design", "d_upper"): 0.02, ("design", "reaching_steps"): 6}))
    built = load_config(cfg)["controller"]
    ctl, xd, _ = _api_run(2, 2)
    want = obdsmc.Controller(ctl.model, ctl.G, ctl.H, ctl.K, ctl.phi, law="bartoszewicz", d_lower=[-0.01, -0.02],
                             d_upper=0.02, reaching_steps=6)
    assert built.law == "bartoszewicz" and built.reaching_steps == 6
    np.testing.assert_array_equal(built.d_lower, want.d_lower)
    np.testing.assert_array_equal(built.d_upper, want.d_upper)
    bad = _write_config(tmp_path, _config(2, 2, {("design", "law"): '"bartoszewicz"', ("design", "d_lower"): -0.01,
                                                ("design", "d_upper"): 0.02, ("design", "reaching_steps"): 6.5}),
                        name="bad.toml")
    with pytest.raises(ConfigError) as err:
        load_config(bad)
    assert err.value.key == "[design] reaching_steps" and "must be an integer >= 1" in err.value.problem
