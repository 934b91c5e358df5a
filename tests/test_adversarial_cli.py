"""The command line never shows a traceback: every bad input is one line on stderr and exit code 2,
and output paths are checked before the run starts.

A corpus of bad inputs — unreadable, binary and invalid TOML files, every key of a small config with values of
every wrong type, huge integers, missing files, folders given as files, output folders under a regular file —
each run through ``main``; a few end to end through ``python -m obdsmc``.
"""

import os
import subprocess
import sys

import pytest

from obdsmc.cli import main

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


@pytest.mark.parametrize("table, key, value", CASES, ids=[f"{t}.{k}={v}" for t, k, v in CASES])
def test_every_key_with_every_wrong_value(tmp_path, capsys, table, key, value):
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml(with_value(table, key, value)), encoding="utf-8")
    command = "sweep" if table == "grid" else "simulate"
    code, err = run(capsys, [command, str(cfg), "--out", str(tmp_path / "out")])
    if code == 0:  # some wrong-looking values are valid somewhere (-1 as a reference, [1, 2] as a grid axis)
        return
    assert_one_line_error(code, err)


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


def test_the_two_channel_config_runs(tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text(toml(GOOD_TWO), encoding="utf-8")
    for command in ("simulate", "sweep"):
        code, err = run(capsys, [command, str(path), "--out", str(tmp_path / "out")])
        assert code == 0, err


BAD_FILES = {
    "binary": b"\x00\x01\x02\xff\xfe\x89PNG\r\n\x1a\n",
    "latin-1": "[model]\nname = \"caf\xe9\"\n".encode("latin-1"),
    "bad toml": b"[model\nA = ",
    "duplicate table": b"[model]\n[model]\n",
    "empty": b"",
    "unknown table": b"[modle]\n",
    "not tables": b"model = 3\ndesign = 1\nobserver = 2\nsimulation = 4\n",
}


@pytest.mark.parametrize("name", list(BAD_FILES))
@pytest.mark.parametrize("command", ["simulate", "sweep"])
def test_bad_files(tmp_path, capsys, name, command):
    cfg = tmp_path / "c.toml"
    cfg.write_bytes(BAD_FILES[name])
    assert_one_line_error(*run(capsys, [command, str(cfg), "--out", str(tmp_path / "o")]))


@pytest.mark.parametrize("command", ["simulate", "sweep"])
def test_missing_file_and_folder_as_config(tmp_path, capsys, command):
    assert_one_line_error(*run(capsys, [command, str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")]))
    assert_one_line_error(*run(capsys, [command, str(tmp_path), "--out", str(tmp_path / "o")]))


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


def test_a_run_that_diverges_at_sample_0_is_a_result(tmp_path, capsys):
    """x0 beyond the divergence bound: the run records no sample, the CLI reports it and writes its files."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml(with_value("simulation", "x0", "[1e300, 1e300]")), encoding="utf-8")
    code = main(["simulate", str(cfg), "--out", str(tmp_path / "o")])
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "DIVERGED at step 0" in out.out and "none (no sample recorded)" in out.out
    assert (tmp_path / "o" / "c.csv").exists() and (tmp_path / "o" / "c.png").exists()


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
