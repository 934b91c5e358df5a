"""Results out: trajectories and sweeps to pandas, xarray and CSV; short reprs; plots into given axes."""

import re

import numpy as np
import pytest

import obdsmc

from numerics import random_loop, user_shapes
from thesis_designs import BEAM_OBSERVER_POLES, REDUCED_OBSERVER_POLES

pd = pytest.importorskip("pandas")


@pytest.fixture(scope="module")
def servo():
    """The reduced beam with names and units, as a user would give them."""
    m = obdsmc.models.reduced_beam()
    m = obdsmc.Model(m.A, m.B, m.C, m.Ts, name="servo", state_names=["speed", "angle"], state_units=["rad/s", "rad"],
                     input_name="voltage", input_unit="V", output_name="angle", output_unit="rad")
    return obdsmc.Controller(m, obdsmc.lqsmc(m, np.diag([5.0, 100])), obdsmc.observer_gain(m, REDUCED_OBSERVER_POLES),
                             0.25, 1.0)


@pytest.fixture(scope="module")
def servo_run(servo):
    return obdsmc.simulate(servo, obdsmc.xd_lqr(servo.model, 100), observer_delay=1, noise=0.01, seed=3)


def test_trajectory_to_pandas(servo_run):
    df = servo_run.to_pandas()
    assert len(df) == 100 and df.index.name == "k" and list(df.index) == list(range(100))
    assert list(df.columns) == ["t", "y", "y_desired", "y_estimate", "e", "u", "s", "x[speed]", "x[angle]",
                                "xh[speed]", "xh[angle]", "xd[speed]", "xd[angle]"]
    assert np.array_equal(df["u"], servo_run.u) and np.array_equal(df["x[angle]"], servo_run.x[:, 1])
    assert np.array_equal(df["e"], servo_run.y - servo_run.y_desired)
    assert np.array_equal(df["xd[speed]"], servo_run.xd[:, 0])
    assert df.attrs["units"]["u"] == "V" and df.attrs["units"]["x[speed]"] == "rad/s" and df.attrs["units"]["t"] == "s"


def test_trajectory_without_names_uses_numbered_columns():
    m = obdsmc.models.reduced_beam()
    ctl = obdsmc.Controller(m, obdsmc.lqsmc(m, np.diag([5.0, 100])), obdsmc.observer_gain(m, REDUCED_OBSERVER_POLES),
                            0.25, 1.0)
    df = obdsmc.simulate(ctl, obdsmc.xd_lqr(m, 20)).to_pandas()
    assert list(df.columns)[7:] == ["x1", "x2", "xh1", "xh2", "xd1", "xd2"]


def test_trajectory_to_csv_reads_back_exactly(servo_run, tmp_path):
    path = tmp_path / "run.csv"
    servo_run.to_csv(path)
    back = pd.read_csv(path, index_col="k")
    df = servo_run.to_pandas()
    assert list(back.columns) == list(df.columns)
    assert np.array_equal(back.to_numpy(), df.to_numpy())


def test_trajectory_to_xarray(servo_run):
    xr = pytest.importorskip("xarray")
    ds = servo_run.to_xarray()
    assert isinstance(ds, xr.Dataset) and ds["x"].dims == ("t", "plant_state") and ds["xh"].dims == ("t", "state")
    assert list(ds["state"].values) == ["speed", "angle"] and ds["u"].attrs["units"] == "V"
    assert np.array_equal(ds["t"].values, servo_run.t) and np.array_equal(ds["k"].values, np.arange(100))
    assert np.array_equal(ds["xd"].sel(state="angle").values, servo_run.xd[:, 1]) and ds.attrs["diverged_at"] == -1


def test_sweep_to_pandas_puts_the_values_in_columns(servo):
    xd = obdsmc.xd_lqr(servo.model, 60)
    res = obdsmc.sweep(servo, xd, grid={"Q": [[5.0, 100], [1, 2]], "K": [0.1, 0.3], "observer_delay": [0, 1]},
                       metrics=["ise"])
    df = res.to_pandas()
    assert list(df.columns) == ["Q", "Q[0,0]", "Q[1,1]", "G[0]", "G[1]", "K", "observer_delay", "ise", "diverged",
                                "diverged_at", "failed"]
    assert df["Q"].tolist() == [0] * 4 + [1] * 4 and df["Q[1,1]"].tolist() == [100.0] * 4 + [2.0] * 4
    assert np.array_equal(df[["G[0]", "G[1]"]].to_numpy()[::4], res.surfaces)
    for i, row in df.iterrows():
        pt = res.point(i)
        assert row["K"] == pt["K"] and row["observer_delay"] == pt["observer_delay"]
        assert [row["Q[0,0]"], row["Q[1,1]"]] == list(pt["Q"]) and [row["G[0]"], row["G[1]"]] == list(pt["G"])
    full = obdsmc.sweep(servo, xd, grid={"Q": [[[5.0, 1], [1, 100]]]}, metrics=["ise"]).to_pandas()
    assert [c for c in full.columns if c.startswith("Q[")] == ["Q[0,0]", "Q[0,1]", "Q[1,0]", "Q[1,1]"]
    poles = obdsmc.sweep(servo, xd, grid={"poles": [[0.5], [0.7]]}, metrics=["ise"]).to_pandas()
    assert poles["poles[0]"].tolist() == [0.5 + 0j, 0.7 + 0j] and "G[1]" in poles
    other = obdsmc.Model(servo.model.A, 1.1 * servo.model.B, servo.model.C, servo.model.Ts, name="heavier")
    plants = obdsmc.sweep(servo, xd, grid={"plant": [servo.model, other]}, metrics=["ise"]).to_pandas()
    assert plants["plant_name"].tolist() == ["servo", "heavier"] and plants["plant"].tolist() == [0, 1]


def test_sweep_to_csv_is_to_pandas(servo, tmp_path):
    xd = obdsmc.xd_lqr(servo.model, 60)
    other = obdsmc.Model(servo.model.A, 1.1 * servo.model.B, servo.model.C, servo.model.Ts, name="a, quoted \"one\"")
    res = obdsmc.sweep(servo, xd, grid={"G": [[47.9, 214.0], [1.0, 2.0]], "plant": [servo.model, other],
                                        "phi": [0.5, 1.0], "seed": [1, 2]},
                       metrics=["ise", "settling_time"], noise=0.01)
    path = tmp_path / "sweep.csv"
    res.to_csv(path)
    back = pd.read_csv(path)
    df = res.to_pandas()
    assert list(back.columns) == list(df.columns) and len(back) == len(res) == 16
    for c in df.columns:
        if df[c].dtype == bool:
            assert back[c].tolist() == df[c].astype(int).tolist(), c
        elif df[c].dtype.kind == "f":
            assert np.array_equal(back[c].to_numpy(), df[c].to_numpy(), equal_nan=True), c
        else:
            assert back[c].tolist() == df[c].tolist(), c


def test_reprs_are_short(servo, servo_run):
    m = obdsmc.models.flexible_beam()
    H = obdsmc.observer_gain(m, BEAM_OBSERVER_POLES)
    robust = obdsmc.robust_lqsmc(m, H, observer_delay=1, samples=200, rounds=2, seed=1)
    ctl = robust.controller
    objects = [robust, servo_run, obdsmc.stability(ctl, observer_delay=1), obdsmc.delay_margin(ctl),
               obdsmc.loop_matrix(ctl, observer_delay=3), obdsmc.canonical_form(m), ctl.report(),
               obdsmc.sweep(servo, obdsmc.xd_lqr(servo.model, 20), grid={"K": np.linspace(0, 1, 500)}, metrics="ise")]
    for obj in objects:
        text = repr(obj)
        assert len(text) < 300 and "\n" not in text, text
        assert text.startswith(type(obj).__name__ + "(")
    assert "400 candidates" in repr(robust) and "stable" in repr(robust)


def test_plots_draw_into_given_axes(servo_run):
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    fig = Figure()
    left, right = fig.subfigures(1, 2)
    assert servo_run.plot(fig=left) is left
    assert any("(rad/s)" in ax.get_title() for ax in left.axes)
    assert any(ax.get_title() == "control input voltage (V)" for ax in left.axes)
    ax = right.add_subplot()
    assert obdsmc.plots.plot_beam_frequency_response(ax=ax) is right
    assert ax.get_xlabel() == "frequency (Hz)"


# ---------------------------------------------------------------------------------------------------------------
# Several inputs and outputs: one column (and one panel) per channel

CHANNELS = [(m, p) for m in (1, 2, 3) for p in (1, 2, 3)]


def mimo_run(m, p, *, named=False, names=None, n=4, steps=40, seed=0):
    """A run of a random (n, m, p) model with a hand-made surface ``G = B' + 0.3 R`` and an observer placed with
    scipy; ``xd`` a trajectory of the model (``xd(k+1) = A xd(k) + B ud(k)``), from a start the plant does not
    share, so that every signal moves."""
    rng = np.random.default_rng(100 * m + 10 * p + seed)
    A, B, C, G, H = random_loop(rng, n, m, p)
    if names is None and named:
        names = dict(input_names=[f"pump{i + 1}" for i in range(m)], output_names=[f"level{j + 1}" for j in range(p)])
    model = obdsmc.Model(A, *user_shapes(B, C), 0.1, name=f"random {m}x{p}", **(names or {}))
    ctl = obdsmc.Controller(model, G if m > 1 else G[0], H if p > 1 else H[:, 0], 0.3, 1.0)
    xd = np.zeros((steps + 1, n))
    ud = np.sin(0.2 * np.arange(steps)[:, None] + np.arange(m)[None, :])
    for k in range(steps):
        xd[k + 1] = A @ xd[k] + B @ ud[k]
    return obdsmc.simulate(ctl, xd, x0=rng.standard_normal(n), noise=0.01, seed=seed)


def expected_columns(m, p, n=4, *, input_names=None, output_names=None):
    """The column names of the documented scheme, spelled out."""
    def channel(key, count, names):
        if count == 1:
            return [key]
        return [f"{key}[{names[i] if names else i}]" for i in range(count)]

    cols = ["t"]
    for key in ("y", "y_desired", "y_estimate", "e"):
        cols += channel(key, p, output_names)
    cols += channel("u", m, input_names) + channel("s", m, None)
    for prefix in ("x", "xh", "xd"):
        cols += [f"{prefix}{i + 1}" for i in range(n)]
    return cols


def signal_arrays(tr):
    """The arrays a table must hold, computed here: (len, p) outputs, (len, m) inputs."""
    mdl = tr.controller.model
    rows = len(tr.t)
    y = np.asarray(tr.y).reshape(rows, -1)
    yd = tr.xd @ mdl.C2.T
    yh = tr.xh @ mdl.C2.T
    return {"y": y, "y_desired": yd, "y_estimate": yh, "e": y - yd, "u": np.asarray(tr.u).reshape(rows, -1),
            "s": np.asarray(tr.s).reshape(rows, -1)}


def table_blocks(tr, table_columns):
    """Each signal's block of columns of a table (the documented order), keyed as signal_arrays."""
    mdl = tr.controller.model
    widths = {"y": mdl.p, "y_desired": mdl.p, "y_estimate": mdl.p, "e": mdl.p, "u": mdl.m, "s": mdl.m}
    out, at = {}, 1
    for key, w in widths.items():
        out[key] = list(table_columns[at:at + w])
        at += w
    return out


@pytest.mark.parametrize("m, p", CHANNELS)
@pytest.mark.parametrize("named", [False, True])
def test_to_pandas_has_a_column_per_channel(m, p, named):
    tr = mimo_run(m, p, named=named)
    df = tr.to_pandas()
    mdl = tr.controller.model
    assert list(df.columns) == expected_columns(m, p, input_names=mdl.input_names, output_names=mdl.output_names)
    assert len(df) == len(tr.t) and df.index.name == "k"
    if named and p > 1:
        assert "y[level2]" in df and "e[level1]" in df
    if named and m > 1:
        assert "u[pump2]" in df and "s[1]" in df  # a sliding variable is a row of G: numbered
    want = signal_arrays(tr)
    for key, cols in table_blocks(tr, df.columns).items():
        np.testing.assert_array_equal(df[cols].to_numpy(), want[key], err_msg=key)
    np.testing.assert_array_equal(df.filter(regex=r"^x\d").to_numpy(), tr.x)
    np.testing.assert_array_equal(df.filter(regex=r"^xd\d").to_numpy(), tr.xd)
    assert df.attrs["units"]["t"] == "s"


@pytest.mark.parametrize("m, p", CHANNELS)
def test_to_csv_round_trips_with_pandas_and_the_csv_module(m, p, tmp_path):
    import csv
    import io

    tr = mimo_run(m, p, named=(m + p) % 2 == 0)
    path = tmp_path / "run.csv"
    tr.to_csv(path)
    text = path.read_text(encoding="utf-8")
    # The csv module: as many names as values on every line, each value the double it was.
    rows = list(csv.reader(io.StringIO(text)))
    header, body = rows[0], rows[1:]
    assert header == ["k", *tr.to_pandas().columns] and len(body) == len(tr.t)
    assert all(len(r) == len(header) for r in body)
    values = np.array([[float(x) for x in r] for r in body])
    np.testing.assert_array_equal(values[:, 0], np.arange(len(tr.t)))
    want = signal_arrays(tr)
    for key, cols in table_blocks(tr, header[1:]).items():
        idx = [header.index(c) for c in cols]
        np.testing.assert_array_equal(values[:, idx], want[key], err_msg=key)
    # pandas reads the same table back, exactly.
    back = pd.read_csv(path, index_col="k")
    df = tr.to_pandas()
    assert list(back.columns) == list(df.columns)
    np.testing.assert_array_equal(back.to_numpy(), df.to_numpy())
    # A text buffer and the returned text are the file's content.
    buf = io.StringIO()
    assert tr.to_csv(buf) is None and buf.getvalue() == text
    assert tr.to_csv() == text


def test_to_csv_quotes_names_with_commas_and_quotes(tmp_path):
    import csv

    names = dict(input_names=["pump,1", 'pump "2"'], output_names=["a,b", "c\nd", "e"])
    tr = mimo_run(2, 3, names=names)
    path = tmp_path / "quoted.csv"
    tr.to_csv(path)
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    assert rows[0][2:5] == ["y[a,b]", "y[c\nd]", "y[e]"] and "u[pump,1]" in rows[0] and 'u[pump "2"]' in rows[0]
    assert {len(r) for r in rows} == {len(rows[0])}
    back = pd.read_csv(path, index_col="k")
    assert list(back.columns) == list(tr.to_pandas().columns)
    np.testing.assert_array_equal(back["u[pump,1]"].to_numpy(), tr.u[:, 0])


def test_one_channel_files_keep_their_header(servo_run, tmp_path):
    """A single-input, single-output run's file is what it was: the header names and the number format."""
    path = tmp_path / "siso.csv"
    servo_run.to_csv(path)
    lines = path.read_text(encoding="utf-8").split("\n")
    assert lines[0] == ("k,t,y,y_desired,y_estimate,e,u,s,x[speed],x[angle],xh[speed],xh[angle],xd[speed],"
                        "xd[angle]")
    assert lines[1].split(",")[0] == "0" and lines[2].split(",")[1] == "%.17g" % servo_run.t[1]
    assert lines[-1] == "" and len(lines) == len(servo_run.t) + 2


@pytest.mark.parametrize("m, p", [(1, 1), (2, 3), (3, 2)])
def test_to_xarray_has_channel_dimensions(m, p):
    xr = pytest.importorskip("xarray")
    tr = mimo_run(m, p, named=True)
    ds = tr.to_xarray()
    assert isinstance(ds, xr.Dataset)
    want = signal_arrays(tr)
    for key in ("y", "y_desired", "y_estimate", "e"):
        assert ds[key].dims == (("t",) if p == 1 else ("t", "output")), key
        np.testing.assert_array_equal(np.asarray(ds[key].values).reshape(len(tr.t), -1), want[key])
    assert ds["u"].dims == (("t",) if m == 1 else ("t", "input")) and ds["s"].dims == (("t",) if m == 1 else
                                                                                         ("t", "sliding"))
    if p > 1:
        assert list(ds["output"].values) == [f"level{j + 1}" for j in range(p)]
        np.testing.assert_array_equal(ds["y"].sel(output="level2").values, tr.y[:, 1])
    if m > 1:
        assert list(ds["input"].values) == [f"pump{i + 1}" for i in range(m)]
        np.testing.assert_array_equal(ds["u"].sel(input=f"pump{m}").values, tr.u[:, m - 1])
        np.testing.assert_array_equal(ds["s"].sel(sliding=m - 1).values, tr.s[:, m - 1])
    unnamed = mimo_run(m, p).to_xarray()
    if p > 1:
        assert list(unnamed["output"].values) == list(range(p))


@pytest.mark.parametrize("m, p", CHANNELS)
def test_plot_has_a_panel_per_channel_and_a_legend_off_the_data(m, p):
    pytest.importorskip("matplotlib")
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    tr = mimo_run(m, p, named=True)
    fig = tr.plot()
    n = tr.controller.model.n
    single = m == p == 1
    assert len(fig.axes) == n + (4 if single else 2 * p + 2 * m)
    titles = [ax.get_title() for ax in fig.axes]
    outputs, errors = titles[n:n + (1 if single else p)], titles[n + (1 if single else p):n + (2 if single else 2 * p)]
    if not single:
        assert outputs == [f"output y[level{j + 1}]" for j in range(p)]
        assert all(t.startswith(f"output error y[level{j + 1}]") for j, t in enumerate(errors))
        assert titles[n + 2 * p:n + 2 * p + m] == [f"control input u[pump{i + 1}]" for i in range(m)]
        assert all(t.startswith(f"sliding variable $s_{i}$") for i, t in enumerate(titles[n + 2 * p + m:]))
    # Each panel draws its own channel.
    want = signal_arrays(tr)
    out_axes = fig.axes[n:n + (1 if single else p)]
    for j, ax in enumerate(out_axes):
        plant_line = next(line for line in ax.get_lines() if line.get_label().startswith("plant"))
        np.testing.assert_array_equal(plant_line.get_ydata(), want["y"][:, j])
    u_axes = fig.axes[-2 * m:-m] if not single else [fig.axes[-2]]
    for i, ax in enumerate(u_axes):
        np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), want["u"][:, i])
    # No legend on a panel; one for the figure, which overlaps no panel once drawn.
    assert all(ax.get_legend() is None for ax in fig.axes) and len(fig.legends) == 1
    FigureCanvasAgg(fig).draw()
    renderer = fig.canvas.get_renderer()
    box = fig.legends[0].get_window_extent(renderer)
    for ax in fig.axes:
        assert not box.overlaps(ax.get_window_extent(renderer)), ax.get_title()
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any(lab.startswith("desired") for lab in labels) and any(lab.startswith("plant") for lab in labels)


# ---------------------------------------------------------------------------------------------------------------
# Names of a model's channels


@pytest.mark.parametrize("m, p", CHANNELS)
def test_python_control_names_survive_the_round_trip(m, p):
    control = pytest.importorskip("control")
    rng = np.random.default_rng(m * 10 + p)
    A = np.diag(rng.uniform(0.2, 0.9, 3))
    inputs, outputs = [f"in{i}" for i in range(m)], [f"out{j}" for j in range(p)]
    sys = control.ss(A, rng.standard_normal((3, m)), rng.standard_normal((p, 3)), np.zeros((p, m)), 0.1,
                     inputs=inputs, outputs=outputs, states=["a", "b", "c"], name="plant")
    mdl = obdsmc.Model.from_statespace(sys)
    assert (mdl.m, mdl.p) == (m, p)
    assert mdl.input_names == tuple(inputs) and mdl.output_names == tuple(outputs)
    assert mdl.state_names == ("a", "b", "c") and mdl.name == "plant"
    assert mdl.input_name == (inputs[0] if m == 1 else None) and mdl.output_name == (outputs[0] if p == 1 else None)
    back = mdl.to_statespace()
    assert list(back.input_labels) == inputs and list(back.output_labels) == outputs
    np.testing.assert_array_equal(back.B, sys.B)
    # python-control's default labels are no names.
    plain = obdsmc.Model(control.ss(A, np.ones((3, m)), np.ones((p, 3)), np.zeros((p, m)), 0.1))
    assert plain.input_names is None and plain.output_names is None and plain.state_names is None
    # A continuous system discretised by obdsmc.c2d keeps them too.
    cont = control.ss(-np.eye(3), np.ones((3, m)), np.ones((p, 3)), np.zeros((p, m)), inputs=inputs, outputs=outputs)
    d = obdsmc.c2d(cont, 0.1)
    assert d.input_names == tuple(inputs) and d.output_names == tuple(outputs)


def test_channel_names_are_checked():
    A, B, C = np.diag([0.5, 0.6]), np.eye(2), np.eye(2)
    with pytest.raises(obdsmc.ShapeError, match=r"^input_names: must be 2 strings, one per input"):
        obdsmc.Model(A, B, C, 0.1, input_names=["a"])
    with pytest.raises(obdsmc.ShapeError, match=r"^output_names: must be 2 strings, one per output"):
        obdsmc.Model(A, B, C, 0.1, output_names=["a", 3])
    with pytest.raises(obdsmc.ParameterError, match=r"^output_names: 'a' is given twice"):
        obdsmc.Model(A, B, C, 0.1, output_names=["a", "a"])
    with pytest.raises(obdsmc.ParameterError, match=r"^state_names: 'x' is given twice"):
        obdsmc.Model(A, B, C, 0.1, state_names=["x", "x"])
    with pytest.raises(obdsmc.ParameterError, match=r"^input_name: 'u' differs from input_names"):
        obdsmc.Model(A, [1.0, 0], C, 0.1, input_names=["v"], input_name="u")
    one = obdsmc.Model(A, [1.0, 0], [0, 1.0], 0.1, input_names=["v"], output_name="w")
    assert (one.input_name, one.input_names, one.output_name, one.output_names) == ("v", ("v",), "w", ("w",))
    vec = obdsmc.Model(A, B, C, 0.1, input_name="pumps")  # several inputs: a name of the whole vector
    assert vec.input_name == "pumps" and vec.input_names is None


def test_sweep_replay_keeps_the_plant_names():
    tr = mimo_run(2, 2, named=True)
    ctl = tr.controller
    res = obdsmc.sweep(ctl, tr.xd_full, grid={"input_gain": [1.0, 1.1]}, metrics=["ise"])
    again = res.simulate(1)
    assert again.plant.input_names == ("pump1", "pump2") and "u[pump1]" in again.to_pandas()


# ---------------------------------------------------------------------------------------------------------------
# Sweep tables with component columns


def _read_back_equal(res, text):
    """The CSV text read by the csv module and by pandas is ``res.to_pandas()``: same names, same values."""
    import csv
    import io

    df = res.to_pandas()
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == list(df.columns)
    assert all(len(r) == len(rows[0]) for r in rows[1:]) and len(rows) == len(df) + 1
    back = pd.read_csv(io.StringIO(text))
    assert list(back.columns) == list(df.columns)
    for c in df.columns:
        if df[c].dtype == bool:
            assert back[c].tolist() == df[c].astype(int).tolist(), c
        elif df[c].dtype.kind == "f":
            np.testing.assert_array_equal(back[c].to_numpy(), df[c].to_numpy(), err_msg=c)
            np.testing.assert_array_equal([float(r[rows[0].index(c)]) for r in rows[1:]], df[c].to_numpy())
        elif df[c].dtype.kind == "c":
            assert [complex(x) for x in back[c]] == df[c].tolist(), c
        else:
            assert back[c].tolist() == df[c].tolist(), c


def test_sweep_csv_quotes_component_columns_of_one_input(servo, tmp_path):
    xd = obdsmc.xd_lqr(servo.model, 40)
    res = obdsmc.sweep(servo, xd, grid={"Q": [[[5.0, 1], [1, 100]], [[2.0, 0.5], [0.5, 50]]], "K": [0.1, 0.3]},
                       metrics=["ise", "max_abs_u"])
    path = tmp_path / "full_q.csv"
    res.to_csv(path)
    text = path.read_text(encoding="utf-8")
    assert text.split("\n")[0].startswith('Q,"Q[0,0]","Q[0,1]","Q[1,0]","Q[1,1]",G[0],G[1],K,')
    _read_back_equal(res, text)
    assert res.to_csv() == text


@pytest.mark.parametrize("m", [2, 3])
def test_sweep_csv_of_several_inputs_round_trips(m):
    import io

    tr = mimo_run(m, 2)
    ctl = tr.controller
    Gs = np.stack([ctl.G, 1.1 * ctl.G])
    phis = np.ones((3, m)) * np.array([[1.0], [1.5], [2.0]])
    res = obdsmc.sweep(ctl, tr.xd_full, grid={"G": Gs, "phi": phis}, metrics=["ise", "effort"])
    df = res.to_pandas()
    assert f"G[{m - 1},3]" in df and f"phi[{m - 1}]" in df
    buf = io.StringIO()
    res.to_csv(buf)
    _read_back_equal(res, buf.getvalue())


@pytest.mark.parametrize("key", ["phi", "K"])
def test_per_input_axis_errors_name_row_and_input(key):
    tr = mimo_run(2, 2)
    bad = np.ones((3, 2))
    bad[2, 1] = -1.0
    with pytest.raises(obdsmc.ParameterError, match=rf"^grid\['{key}'\]\[2\]\[1\]: "):
        obdsmc.sweep(tr.controller, tr.xd_full, grid={key: bad}, metrics=["ise"])
    bad[2, 1] = np.nan
    with pytest.raises(obdsmc.ParameterError, match=rf"^grid\['{key}'\]\[2\]\[1\]: "):
        obdsmc.sweep(tr.controller, tr.xd_full, grid={key: bad}, metrics=["ise"])


@pytest.mark.parametrize("m, p", [(1, 1), (2, 2), (3, 2), (2, 3)])
def test_reprs_of_designs_with_several_inputs(m, p):
    tr = mimo_run(m, p, n=5)
    mdl, H = tr.controller.model, tr.controller.H
    lq = obdsmc.robust_lqsmc(mdl, H, samples=30, rounds=1, seed=1)
    pg = obdsmc.robust_place_g(mdl, H, samples=30, rounds=1, seed=1)
    for obj in (lq, pg, obdsmc.stability(lq.controller), obdsmc.loop_matrix(lq.controller, observer_delay=1), tr):
        text = repr(obj)
        assert text == str(obj) and len(text) < 300 and "\n" not in text, text
        assert text.startswith(type(obj).__name__ + "(")
    for r in (lq, pg):
        c = r.controller
        text = repr(r)
        assert f"rho={r.rho:.6g}" in text and "30 candidates" in text
        # The gains read back from the text: one number, or one per input.
        for key in ("K", "phi"):
            found = re.search(rf"\b{key}=(\[[^\]]*\]|[^,;]+)", text).group(1)
            values = [float(x) for x in found.strip("[]").split()]
            assert len(values) == m and np.allclose(values, np.ravel(getattr(c, key)), rtol=1e-3, atol=0), text
        g = re.search(r"\bG=(\[.*?\]+),", text).group(1)
        if c.G.size <= 12:  # larger surfaces are summarised ("...")
            numbers = [float(x) for x in re.findall(r"[-+]?\d+\.?\d*(?:e[-+]?\d+)?", g)]
            assert np.allclose(numbers, np.ravel(c.G), rtol=1e-3, atol=1e-4), text
        else:
            assert "..." in g


def test_keywords_override_a_systems_labels():
    control = pytest.importorskip("control")
    one = control.ss([[0.5]], [[1.0]], [[1.0]], 0, 0.1, inputs=["torque"], outputs=["tip"])
    m = obdsmc.Model(one, input_name="voltage")
    assert (m.input_name, m.input_names, m.output_names) == ("voltage", ("voltage",), ("tip",))
    two = control.ss(np.diag([0.5, 0.6]), np.eye(2), np.eye(2), 0, 0.1, inputs=["a", "b"], outputs=["c", "d"])
    m = obdsmc.Model(two, input_name="pumps", output_names=["e", "f"])
    assert (m.input_name, m.input_names, m.output_names) == ("pumps", ("a", "b"), ("e", "f"))


def test_a_system_without_outputs_or_inputs_is_refused():
    control = pytest.importorskip("control")
    with pytest.raises(obdsmc.ShapeError, match=r"^C: has shape \(0, 2\), no rows; a model has at least one output"):
        obdsmc.Model.from_statespace(control.ss(0.5 * np.eye(2), np.eye(2), np.zeros((0, 2)), np.zeros((0, 2)), 0.1))
    with pytest.raises(obdsmc.ShapeError, match=r"^B: has shape \(2, 0\), no columns; a model has at least one input"):
        obdsmc.Model(0.5 * np.eye(2), np.zeros((2, 0)), np.eye(2), 0.1)
    with pytest.raises(obdsmc.ShapeError, match=r"^C: has shape \(0, 2\), no rows"):
        obdsmc.Model(0.5 * np.eye(2), np.eye(2), np.zeros((0, 2)), 0.1)
    m = obdsmc.Model(0.5 * np.eye(2), np.eye(2), np.eye(2), 0.1)
    with pytest.raises(obdsmc.ShapeError, match=r"^G: must have shape \(m, n\) = \(2, 2\) \(one row per input\), got \(0, 2\)$"):
        obdsmc.Controller(m, np.zeros((0, 2)), np.eye(2), 0.1, 1.0)
    with pytest.raises(obdsmc.ShapeError, match=r"^H: must have shape \(n, p\) = \(2, 2\) \(one column per output\), got \(2, 0\)$"):
        obdsmc.Controller(m, np.eye(2), np.zeros((2, 0)), 0.1, 1.0)
