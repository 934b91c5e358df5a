"""``obdsmc simulate`` / ``obdsmc sweep`` for models of m inputs and p outputs: configs written here for
``m, p`` in {1, 2, 3}, each run checked against the same run made through the Python API; the Kalman observer
keys; the per-output step reference; and values of the wrong nesting named by their key, never an unexpected
error."""

import csv
import itertools
import os
import subprocess
import sys
from importlib.resources import files

import numpy as np
import pytest

import obdsmc
from obdsmc.cli import CONFIG_FORMAT, ConfigError, load_config, main
from numerics import scaled_system, user_shapes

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


# ---------------------------------------------------------------------------------------------------------------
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


# ---------------------------------------------------------------------------------------------------------------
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


# ---------------------------------------------------------------------------------------------------------------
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


# ---------------------------------------------------------------------------------------------------------------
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


NESTED = [("model", "A"), ("model", "B"), ("model", "C"), ("design", "poles"), ("design", "K"), ("design", "phi"),
          ("design", "G"), ("design", "Q"), ("design", "Q_diag"), ("observer", "H"), ("observer", "poles"),
          ("observer", "Qn"), ("observer", "Rn"), ("simulation", "x0"), ("simulation", "xh0"),
          ("simulation", "u_max"), ("simulation", "reference"), ("simulation", "disturbance"),
          ("simulation", "noise"), ("plant", "A"), ("plant", "B"), ("plant", "C")]
SHAPES = ['[[0.1, 0.2], [0.3]]', '[[[0.1]], [0.2]]', '[0.1, [0.2]]', '[[0.1, [0.2]]]', '[[], []]', '[[]]',
          '[{ a = 1 }]', '[[1.0, 0.0], [0.0, 1.0]]', '[[[1.0, 0.0], [0.0, 1.0]]]', '[1.0, 2.0]']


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


# ---------------------------------------------------------------------------------------------------------------
# The shipped example of two inputs and two outputs

TWO = files("obdsmc") / "examples" / "two_channels.toml"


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
