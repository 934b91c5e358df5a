"""``obdsmc reproduce``: every promised file, the Chapter 4 results as computed, the figures; and the
quadruple-tank study for several inputs and outputs, its files recomputed from the public API."""

import contextlib
import csv
import io

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

import obdsmc
from obdsmc import models, plots
from obdsmc.reproduce import mimo as rm, thesis as rep
from obdsmc.cli import main


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """One run of the command line, shared by the tests below (it is the slow part: about 10 s)."""
    out = tmp_path_factory.mktemp("reproduce")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["reproduce", "--out", str(out)])
    return out, code, buf.getvalue()


@pytest.fixture(scope="module")
def results(reproduced):
    out, _, _ = reproduced
    with (out / "results.csv").open(encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def _reduced_controller():
    m = models.reduced_beam()
    return obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100])),
                             obdsmc.observer_gain(m.A, m.C, rep.REDUCED_OBSERVER_POLES), 0.25, 1.0)


@pytest.fixture(scope="module")
def tank_designs():
    return rm.quadruple_tank_designs()


def numpy_loop(A, B, C, G, H, K, phi, xd, x0, d=0, d_in=0, d_c=0):
    N = xd.shape[0] - 1
    x, xh = np.array(x0, float), np.zeros(A.shape[0])
    us, ys = [], []

    def u_at(i):
        return us[i] if i >= 0 else np.zeros(B.shape[1])

    for k in range(N):
        y = C @ x
        if k >= 1:
            j = k - 1 - d
            xh = (A - H @ C) @ xh + B @ u_at(j - d_c) + H @ (ys[j] if j >= 0 else np.zeros(C.shape[0]))
        s = G @ (xd[k] - xh)
        u = np.linalg.solve(G @ B, G @ ((np.eye(4) - A) @ xh + xd[k + 1] - xd[k]) + K * np.clip(s / phi, -1, 1))
        us.append(u)
        ys.append(y)
        x = A @ x + B @ u_at(k - d_in - d_c)
    return np.array(ys)


def test_reproduce_writes_the_tables(reproduced):
    out, code, printed = reproduced
    assert code == 0
    wrote = [line.removeprefix("wrote ") for line in printed.splitlines() if line.startswith("wrote ")]
    assert wrote
    for f in wrote:
        p = out / f.rsplit("/", 1)[-1]
        assert p.exists() and p.stat().st_size > 0
    text = (out / "designs.md").read_text(encoding="utf-8")
    assert "[3.4200, 0.9950, -1.4700]" in text and "0.9144" in text
    assert (out / "designs.csv").stat().st_size > 0


def test_every_promised_file_is_written_and_non_empty(reproduced):
    out, _, printed = reproduced
    for name in rep.FILES:
        p = out / name
        assert p.exists() and p.stat().st_size > 0, name
        assert f"wrote {p}" in printed
        if name.endswith(".png"):
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    # The beyond-the-thesis analysis and sweep sections are part of the run too.
    for name in ("analysis.md", "analysis.csv", "sweep.md", "sweep.csv", "fig_sweep_ise.png", "chapter5.md", "chapter5.csv",
                 "fig_ch5_lqr_surface.png", "fig_ch5_ltr.png", "fig_ch5_frequency_shaped.png",
                 "delay.md", "delay.csv", "fig_delay_design.png", "fig_observer_cost.png",
                 "mimo.md", "mimo.csv", "fig_mimo_steps.png", "reaching.md", "reaching.csv", "fig_reaching.png"):
        assert (out / name).stat().st_size > 0
        assert f"wrote {out / name}" in printed


def test_sweep_csv_points_equal_simulate(reproduced):
    """Every one of the 61 x 61 x 3 rows is there, and sampled rows are exactly what simulate + metrics give."""
    from obdsmc.reproduce.beam import BEAM_OBSERVER_POLES
    from obdsmc.reproduce.sweep import METRICS

    out, _, _ = reproduced
    with (out / "sweep.csv").open(encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 61 * 61 * 3
    beam = models.flexible_beam()
    H = obdsmc.observer_gain(beam.A, beam.C, BEAM_OBSERVER_POLES)
    xd = obdsmc.xd_lqr(beam, 250)
    for r in rows[::997]:
        q = np.diag([float(r["q0"]), float(r["q1"]), 1.0, 1.0])
        c = obdsmc.Controller(beam, obdsmc.lqsmc(beam.A, beam.B, q), H, 0.25, 1.0)
        tr = obdsmc.simulate(c, xd, observer_delay=int(r["observer_delay"]))
        want = obdsmc.metrics(tr, METRICS)
        for m in METRICS:
            assert float(r[m]) == want[m], (r, m)  # full precision in the file, bit for bit
    text = (out / "sweep.md").read_text(encoding="utf-8")
    assert "| 1 |" in text and "rank of diag(7000, 250)" in text


def test_results_csv_has_one_row_per_design_plant_and_delay(results):
    assert list(results[0]) == list(rep.RESULT_COLUMNS)
    keys = [(r["section"], r["plant"], r["observer_delay"]) for r in results]
    assert len(keys) == len(set((r["design"], r["plant"], r["observer_delay"]) for r in results))
    s42 = [r for r in results if r["section"].startswith("4.2")]
    s43 = [r for r in results if r["section"].startswith("4.3")]
    assert len(s42) == 3 * 2 and len(s43) == 3 * 2
    assert {r["plant"] for r in s43} == {label for label, _ in rep.section_4_3_plants()}
    assert {r["observer_delay"] for r in results} == {"0", "1"}
    for r in results:
        assert float(r["ISE"]) >= 0 and float(r["max_abs_u"]) > 0
        assert r["status"] in ("bounded", "diverged")
        assert (r["diverged_at"] != "") == (r["status"] == "diverged")


def test_section_4_2_claims_as_computed(results):
    """The thesis: every design tracks without delay; with the delay the manual design goes unstable although its
    eigenvalues are inside the unit circle, and both LQ designs stay bounded."""
    s42 = [r for r in results if r["section"].startswith("4.2")]
    for r in s42:
        if r["observer_delay"] == "0":
            assert r["status"] == "bounded" and float(r["max_abs_e"]) < 1e-9, r["design"]
    (manual,) = [r for r in s42 if r["design"].startswith("manual") and r["observer_delay"] == "1"]
    assert manual["status"] == "diverged" or float(manual["loop_radius"]) > 1
    eig = [complex(z) for z in manual["eig_Aeq"].split() + manual["observer_eig"].split()]
    assert np.all(np.abs(eig) < 1)
    lq = [r for r in s42 if r["design"].startswith("LQ") and r["observer_delay"] == "1"]
    assert len(lq) == 2
    for r in lq:
        assert r["status"] == "bounded" and float(r["loop_radius"]) < 1


def test_results_csv_agrees_with_a_direct_simulation(results):
    """The table is the simulator's output, not a copy of the thesis."""
    m = models.flexible_beam()
    H = obdsmc.observer_gain(m.A, m.C, rep.BEAM_OBSERVER_POLES)
    ctl = obdsmc.Controller(m, obdsmc.place_g(m.A, m.B, [0.5, 0.6, 0.7]), H, 0.3, 1.0)
    tr = obdsmc.simulate(ctl, obdsmc.xd_lqr(m, rep.HORIZON), observer_delay=1)
    row = next(r for r in results if r["design"].startswith("manual") and r["observer_delay"] == "1")
    assert row["diverged_at"] == ("" if tr.diverged_at is None else str(tr.diverged_at))
    e = tr.y - tr.y_desired
    assert float(row["ISE"]) == pytest.approx(np.sum(e**2), rel=1e-8)


def test_residual_vibration_text_is_generated_from_the_numbers(reproduced):
    out, _, _ = reproduced
    text = (out / "results.md").read_text(encoding="utf-8")
    vib = rep.residual_vibration()
    assert len(vib) == 6
    for v in vib:
        assert f"| {v.plant_label} | {v.observer_delay} | {v.envelope[0]:.3g} | {v.envelope[4]:.3g} | " in text
        assert f"{v.growth_per_s:.4f}" in text
        assert v.prediction() in text
    # The analysis explains the runs: where the resonant modulus is above 1 at every amplitude the vibration grows,
    # where it is below 1 at every amplitude it dies out, and a stable crossing is a limit cycle of about that size.
    for v in vib:
        if not v.crossings and v.moduli.min() > 1:
            assert v.growth_per_s > 1
        elif not v.crossings and v.moduli.max() < 1:
            assert v.roundoff_at is not None or v.growth_per_s < 1
        else:
            stable = [x.amplitude for x in v.crossings if x.stable]
            assert stable and min(abs(v.s_amplitude / a - 1) for a in stable) < 0.15


def test_effective_gamma_loop_matrix_is_the_controllers_at_its_own_gamma():
    case = rep.section_4_3_case(2)
    plant = models.flexible_beam()
    for delay in (0, 1):
        np.testing.assert_allclose(rep._loop(case.controller, plant, delay, case.controller.gamma),
                                   rep._loop(case.controller, plant, delay), atol=1e-12)


@pytest.mark.parametrize("amplitude", [1.0, 1.3, 2.0, 5.0, 25.0])
def test_sat_describing_function_is_the_first_harmonic(amplitude):
    phi = 1.0
    th = np.linspace(0, 2 * np.pi, 20001)[:-1]
    first = 2 * np.mean(np.clip(amplitude * np.sin(th) / phi, -1, 1) * np.sin(th))
    assert rep._sat_describing_function(amplitude, phi) == pytest.approx(first / (amplitude / phi), abs=1e-6)
    if amplitude > phi:
        n = rep._sat_describing_function(amplitude, phi)
        assert rep._amplitude_for_gain(n, phi) == pytest.approx(amplitude, rel=1e-9)


def test_no_pyplot_figure_is_left_open(reproduced):
    import sys

    if "matplotlib.pyplot" in sys.modules:
        assert sys.modules["matplotlib.pyplot"].get_fignums() == []


def test_plot_trajectory_same_order_shows_plant_states():
    case = rep.section_4_2_cases(60)[2]
    fig = obdsmc.simulate(case.controller, case.xd).plot(title="LQ")
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[:4] == plots.state_names(case.controller.model)
    assert any("output error" in t for t in titles) and any("control" in t for t in titles)
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert any("plant" in lab for lab in labels) and any("desired" in lab for lab in labels)
    assert "LQ" in fig._suptitle.get_text() and "bounded" in fig._suptitle.get_text()
    assert all(ax.get_xlabel() == "t (s)" for ax in fig.axes)


def test_plot_trajectory_other_order_compares_with_the_estimate():
    ctl = _reduced_controller()
    tr = obdsmc.simulate(ctl, obdsmc.xd_lqr(ctl.model, 60), plant=models.flexible_beam(printed=True))
    fig = plots.plot_trajectory(tr)
    assert len(fig.axes) == ctl.model.n + 4
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert not any("plant" in lab for lab in labels) and any("estimate" in lab for lab in labels)
    assert "order 4" in fig._suptitle.get_text()


def test_plot_trajectory_marks_divergence():
    case = rep.section_4_2_cases()[0]
    tr = obdsmc.simulate(case.controller, case.xd, observer_delay=1)
    assert tr.diverged
    fig = plots.plot_trajectory(tr)
    assert "DIVERGED" in fig._suptitle.get_text()
    t_div = tr.diverged_at * tr.controller.model.Ts
    assert any(np.allclose(line.get_xdata(), t_div) for line in fig.axes[0].get_lines())


def test_beam_frequency_response_has_the_pole_and_zero_of_section_4_1():
    f = np.linspace(5.5, 6.3, 16001)
    mag = plots.beam_frequency_response(f)
    assert f[np.argmax(mag)] == pytest.approx(5.8, abs=0.01)
    assert f[np.argmin(mag)] == pytest.approx(6.0, abs=0.01)
    # Rigid body: -40 dB per decade well below the resonance.
    lo = plots.beam_frequency_response([0.1, 1.0])
    assert lo[0] - lo[1] == pytest.approx(40, abs=0.5)
    fig = plots.plot_beam_frequency_response()
    assert fig.axes[0].get_xscale() == "log" and "Hz" in fig.axes[0].get_xlabel()


def test_plot_of_a_diverged_run_is_symlog_and_keeps_the_boundary_layer_visible():
    """Figure 4.4 grows to 1e5-1e6: on linear axes its first seconds were flat. A diverged run's panels are
    symmetric-log, linear within the run's own scale: the sliding variable within the boundary layer ±phi."""
    case = rep.section_4_2_cases()[0]
    tr = obdsmc.simulate(case.controller, case.xd, observer_delay=1)
    fig = plots.plot_trajectory(tr)
    assert all(ax.get_yscale() == "symlog" for ax in fig.axes)
    s_ax = fig.axes[-1]
    assert s_ax.yaxis.get_transform().linthresh == case.controller.phi
    bounded = plots.plot_trajectory(obdsmc.simulate(case.controller, case.xd))
    assert all(ax.get_yscale() == "linear" for ax in bounded.axes)


def test_round_off_error_panel_says_so_without_an_offset_label():
    """Figure 4.3's error is round-off (1e-15): the panel says so, and its ticks carry their exponents instead of
    an offset label "1e-15" above the axis, which collided with the panel's title."""
    case = rep.section_4_2_cases()[0]
    fig = plots.plot_trajectory(obdsmc.simulate(case.controller, case.xd))
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig).draw()  # the offset label is made when the figure is drawn
    e_ax = next(ax for ax in fig.axes if ax.get_title().startswith("output error"))
    assert e_ax.get_title().endswith(": round-off")
    assert e_ax.yaxis.get_offset_text().get_text() == ""


# --- the quadruple tank (several inputs and outputs) ----------------------------------------------------------------

def test_model_is_the_zero_order_hold_of_the_paper_plant(tank_designs):
    m, _ = tank_designs
    Ac, Bc, C = models.quadruple_tank_continuous()
    A, B, *_ = scipy.signal.cont2discrete((Ac, Bc, C, np.zeros((2, 2))), rm.TS, method="zoh")
    np.testing.assert_allclose(m.A, A, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(m.B2, B, rtol=1e-12, atol=1e-15)
    assert (m.n, m.m, m.p) == (4, 2, 2)


def test_designs_place_what_they_promise(tank_designs):
    m, ctls = tank_designs
    for c in ctls.values():
        G = np.asarray(c.G)
        assert G.shape == (2, 4)
        np.testing.assert_allclose(G @ m.B2, np.eye(2), atol=1e-12)
        # The observer: eig(A - H C) at the chosen poles (and H is (4, 2)).
        H = np.asarray(c.H)
        assert H.shape == (4, 2)
        np.testing.assert_allclose(np.sort(np.linalg.eigvals(m.A - H @ m.C2).real), np.sort(rm.OBSERVER_POLES),
                                   atol=1e-9)
    G = np.asarray(ctls[next(iter(ctls))].G)
    # place_g: the sliding motion A_s = A - B (G B)^-1 G A has m = 2 zeros and the two chosen poles.
    As = m.A - m.B2 @ np.linalg.solve(G @ m.B2, G @ m.A)
    ev = sorted(np.linalg.eigvals(As), key=abs)
    np.testing.assert_allclose(np.abs(ev[:2]), 0, atol=1e-9)
    np.testing.assert_allclose(np.sort(np.real(ev[2:])), np.sort(rm.SLIDING_POLES), atol=1e-9)


def test_lqsmc_surface_is_optimal_against_nearby_surfaces(tank_designs):
    """No nearby surface with G B = I has a lower sliding-mode cost tr(P) (P from a Lyapunov equation on ker G)."""
    m, ctls = tank_designs
    G = np.asarray(ctls[list(ctls)[1]].G)
    B = m.B2
    N = scipy.linalg.null_space(B.T)  # basis of the sliding states: x = N z (orthogonal to range B)

    def cost(Gs):
        As = m.A - B @ np.linalg.solve(Gs @ B, Gs @ m.A)
        # The sliding motion on ker Gs: x(k+1) = As x(k), starting from x0 = (I - B (Gs B)^-1 Gs) N z0.
        P0 = np.eye(4) - B @ np.linalg.solve(Gs @ B, Gs)
        if max(abs(np.linalg.eigvals(As))) >= 1:
            return np.inf
        X = scipy.linalg.solve_discrete_lyapunov(As.T, rm.LQ_WEIGHT)
        return float(np.trace((P0 @ N).T @ X @ (P0 @ N)))

    j0 = cost(G)
    rng = np.random.default_rng(0)
    for _ in range(40):
        D = rng.standard_normal((2, 4)) * 1e-3 * np.max(np.abs(G))
        D -= (D @ B) @ np.linalg.solve(B.T @ B, B.T)  # keep G B = I
        assert cost(G + D) >= j0 * (1 - 1e-12)


@pytest.mark.parametrize("kw", [{}, {"d": 1}, {"d_in": 1}, {"d_c": 1}])
def test_runs_match_a_numpy_loop(tank_designs, kw):
    m, ctls = tank_designs
    xd = rm.step_xd(m, 0, steps=150)
    x0 = [0.0, 0.0, rm.X0_UPPER, rm.X0_UPPER]
    names = {"d": "observer_delay", "d_in": "input_delay", "d_c": "computation_delay"}
    for c in ctls.values():
        t = obdsmc.simulate(c, xd, x0=x0, **{names[k]: v for k, v in kw.items()})
        y = numpy_loop(m.A, m.B2, m.C2, np.asarray(c.G), np.asarray(c.H), rm.K, rm.PHI, xd, x0, **kw)
        np.testing.assert_allclose(t.y, y, rtol=1e-9, atol=1e-10)


def test_step_xd_is_a_model_trajectory_to_the_step(tank_designs):
    m, _ = tank_designs
    for j in range(2):
        xd = rm.step_xd(m, j)
        # x_d(k+1) - A x_d(k) in range(B): its component orthogonal to range(B) is round-off.
        r = xd[1:] - xd[:-1] @ m.A.T
        Qb, _ = np.linalg.qr(m.B2)
        assert np.max(np.abs(r - (r @ Qb) @ Qb.T)) < 1e-12
        target = np.zeros(2)
        target[j] = rm.STEP
        # After 400 s of the LQ approach (slowest closed-loop eigenvalue 0.985, a time constant of 65 s) within
        # 1e-3 V of the step, and still approaching it.
        np.testing.assert_allclose(m.C2 @ xd[-1], target, atol=1e-3)
        assert np.max(np.abs(m.C2 @ xd[-1] - target)) < 1e-2 * np.max(np.abs(m.C2 @ xd[len(xd) // 4] - target))


def test_mimo_files_recompute_from_the_public_api(tank_designs, tmp_path):
    m, ctls = tank_designs
    paths = rm.reproduce_mimo(tmp_path, echo=lambda s: None)
    assert [p.name for p in paths] == ["mimo.md", "mimo.csv", "fig_mimo_steps.png"]
    with (tmp_path / "mimo.csv").open(encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    for name, c in ctls.items():
        # ρ without delay: the spectrum of the loop is eig(A_eq) ∪ eig(A - H C) on the exact model.
        G = np.asarray(c.G)
        gam = 1 - rm.K / rm.PHI
        Aeq = m.A - m.B2 @ np.linalg.solve(G @ m.B2, G @ m.A - gam * G)
        rho = max(max(abs(np.linalg.eigvals(Aeq))), max(abs(np.linalg.eigvals(m.A - np.asarray(c.H) @ m.C2))))
        row = [r for r in rows if r["table"] == "rho" and r["design"] == name and r["case"] == "observer"
               and r["delay"] == "0"]
        assert len(row) == 1
        assert float(row[0]["value"]) == pytest.approx(rho, rel=1e-9)
    text = (tmp_path / "mimo.md").read_text(encoding="utf-8")
    assert "Theorem 1" in text and "16 of 16 runs stay bounded" in text
