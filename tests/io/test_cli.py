"""``obdsmc simulate CONFIG``: the shipped example, user matrices, and bad configs named by key (exit code 2)."""

import csv
import subprocess
import sys
from importlib.resources import files

import numpy as np
import pytest

import obdsmc
from obdsmc import models
from obdsmc.cli import CONFIG_FORMAT, ConfigError, load_config, main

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


def test_sweep_threads_must_be_positive(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["sweep", str(EXAMPLE), "--threads", "0"])
    assert "--threads: must be a positive integer, got '0'" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------------------------
# reproduce --quiet


def test_reproduce_quiet_prints_nothing(tmp_path, capsys, monkeypatch):
    """``--quiet`` hands reproduce an echo that prints nothing; without it the tables are printed. (reproduce
    itself prints only through ``echo``; test_reproduce.py runs the real one.)"""
    import obdsmc.cli as cli

    def fake_reproduce(out, *, echo=print):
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


# ---------------------------------------------------------------------------------------------------------------
# A continuous model in the config: Ac, Bc, Cc and Ts, discretised by obdsmc.c2d (zero-order hold)

CONTINUOUS = _replace(_replace(_replace(OWN, "A = [[1.0, 0.02], [0.0, 1.0]]", "Ac = [[0.0, 1.0], [0.0, 0.0]]"),
                               "B = [0.0002, 0.02]", "Bc = [0.0, 1.0]"), "C = [1.0, 0.0]", "Cc = [1.0, 0.0]")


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
