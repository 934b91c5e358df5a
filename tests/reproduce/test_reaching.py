"""The switching-law comparison of ``obdsmc reproduce`` (``reaching.md``): its rows recomputed from the public API,
the tuning rule as stated, each law's predicted band against a run it applies to, the verdict from the table."""

import csv

import numpy as np
import pytest

import obdsmc
from obdsmc.reproduce import reaching as rr
from obdsmc.reproduce.beam import beam_with_observer, section_4_2_designs


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("reaching")
    lines: list[str] = []
    paths = rr.reproduce_reaching(out, echo=lines.append)
    with (out / "reaching.csv").open(encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    return out, paths, rows, lines


@pytest.fixture(scope="module")
def beam_laws():
    m, H = beam_with_observer()
    bd = next(b for b in section_4_2_designs(m) if b.key == rr.BEAM_DESIGN)
    return m, rr.law_controllers(m, bd.G, H, bd.K, 1.0, rr.W_BAR)


def test_files_and_one_row_per_plant_law_and_run(written):
    out, paths, rows, lines = written
    assert [p.name for p in paths] == ["reaching.md", "reaching.csv", "fig_reaching.png"]
    assert (out / "fig_reaching.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    keys = {(r["plant"], r["law"], r["run"]) for r in rows}
    assert len(keys) == len(rows) == (2 * len(rr.SCENARIOS) + len(rr.TS_GRID)) * len(rr.LAW_SPECS)
    assert {r["law"] for r in rows} == {s.key for s in rr.LAW_SPECS}


def test_band_against_the_sampling_period_recomputes(written):
    """Each band of the T study is a simulate + reaching_metrics of the stated loop, and the slope printed is the
    least-squares slope of their logarithms."""
    _, _, rows, lines = written
    text = "\n".join(lines)
    G = np.array(rr.TS_G)
    for spec in rr.LAW_SPECS:
        bands = []
        for ts in rr.TS_GRID:
            model, A = rr._double_integrator(ts)
            delta = np.array([abs(float(G @ A @ model.B2[:, 0]))])
            _, c, _ = rr.law_controllers(model, G, A, rr.KAPPA * ts, rr.TS_PHI, 1.0, delta=delta)[spec.key]
            steps = int(round(rr.TS_SECONDS / ts))
            t = obdsmc.simulate(c, np.zeros((steps + 1, 2)), x0=rr.TS_X0, xh0=rr.TS_X0,
                                disturbance=np.sin(np.arange(steps) * ts))
            s = np.abs(t.s)
            bands.append(np.max(s[steps // 2:]))
            row = next(r for r in rows if r["law"] == spec.key and r["run"] == f"T = {ts:g}")
            assert float(row["band"]) == bands[-1]
        slope = np.polyfit(np.log(rr.TS_GRID), np.log(bands), 1)[0]
        assert f"| {spec.slope} |" in next(line for line in text.splitlines() if line.startswith(f"| {spec.label} | {spec.order}"))
        assert f"| {slope:.2f} |" in text


def _numpy_measure(t, Ts):
    """The study's measurements written out: the sample after the last one outside the layer, the band of the
    second half, the total variation per second, the effort."""
    if t.diverged:  # the study reports a diverged run as infinite
        return dict.fromkeys(("band", "reaching_step", "chattering", "effort"), np.inf)
    s = np.abs(np.asarray(t.s, float).reshape(len(t.s), -1))
    u = np.asarray(t.u, float).reshape(len(t.u), -1)
    phi = np.atleast_1d(t.controller.phi)
    out = [k for k in range(len(s)) if np.any(s[k] > phi)]
    k_r = out[-1] + 1 if out else 0
    return {"band": s[len(s) // 2:].max(), "reaching_step": k_r if k_r < len(s) else np.inf,
            "chattering": np.abs(np.diff(u, axis=0)).sum() / ((len(s) - 1) * Ts), "effort": float((u**2).sum())}


@pytest.mark.parametrize("law", [s.key for s in rr.LAW_SPECS])
@pytest.mark.parametrize("run", [label for label, _, _ in rr.SCENARIOS])
def test_beam_rows_recompute_from_simulate(written, beam_laws, law, run):
    _, _, rows, _ = written
    m, laws = beam_laws
    row = next(r for r in rows if r["plant"] == "flexible beam" and r["law"] == law and r["run"] == run)
    _, delays, disturbed = next(s for s in rr.SCENARIOS if s[0] == run)
    N = rr.STEPS_BEAM
    w = rr.W_BAR * np.sin(2 * np.pi * rr.F_W * m.Ts * np.arange(N)) if disturbed else None
    t = obdsmc.simulate(laws[law][1], obdsmc.xd_lqr(m, N), x0=rr.X0_BEAM, disturbance=w, **delays)
    want = _numpy_measure(t, m.Ts)
    for key, col in (("band", "band"), ("reaching_step", "reaching_step"), ("chattering", "chattering_per_s"),
                     ("effort", "effort")):
        got = float(row[col])
        assert got == pytest.approx(want[key], rel=1e-12) or got == want[key] == np.inf, (key, got, want[key])


def test_the_tuning_rule_as_stated(beam_laws):
    m, laws = beam_laws
    bl = laws["boundary_layer"][1]
    delta = float(np.abs(bl.G @ m.B2).sum() * rr.W_BAR)
    for key, (spec, c, kw) in laws.items():
        assert np.array_equal(c.G, bl.G) and np.array_equal(c.H, bl.H)
        assert np.array_equal(c.K, bl.K) and np.array_equal(c.phi, bl.phi)
    kw = laws["gao"][2]
    assert np.allclose(np.asarray(kw["q"]) * m.Ts, bl.K / bl.phi, rtol=1e-15)
    assert np.allclose(np.asarray(kw["epsilon"]) * m.Ts, 2 * delta, rtol=1e-15)
    kw = laws["bartoszewicz"][2]
    assert np.allclose(kw["d_lower"], -delta) and np.allclose(kw["d_upper"], delta)
    assert kw["reaching_steps"] == int(np.ceil(bl.phi / bl.K))
    assert laws["su"][2] == {"law": "su"} and laws["implicit"][2] == {"law": "implicit"}
    kw = laws["super_twisting"][2]
    assert np.allclose(np.asarray(kw["k2"]) * m.Ts**2, 6 * delta, rtol=1e-15)
    assert np.allclose(np.asarray(kw["k1"]) * m.Ts, 1.5 * np.sqrt(6 * delta), rtol=1e-15)


def test_super_twisting_band_holds_for_its_recursion():
    """The super-twisting law's predicted band ``2 delta`` bounds its own recursion ``s(k+1) = s - nu + d(k)`` (the
    law of docs/guide/laws.rst written out, the gains by the tuning rule) for disturbances within the bound, from
    the second of two consecutive samples with ``|zeta| <= k2 T²`` on (the band is invariant from there), which
    comes in finite time."""
    spec = next(s for s in rr.LAW_SPECS if s.key == "super_twisting")
    Ts, delta = 0.02, np.array([0.05])
    kw = spec.keywords(np.array([0.25]), np.array([1.0]), delta, Ts)
    a, b = float(kw["k1"][0]) * Ts, float(kw["k2"][0]) * Ts**2
    pred = spec.predicted(kw, np.array([0.25]), np.array([1.0]), delta, Ts)[0]
    rng = np.random.default_rng(4)
    for dk in (rng.uniform(-delta, delta, 3000), delta[0] * np.sign(np.sin(0.7 * np.arange(3000)))):
        s, V, P, inside, peak, was = 5.0, 0.0, 0.0, None, 0.0, False
        for k, d in enumerate(dk):
            zeta = s + V + (s - P if k else 0.0)
            if inside is None and abs(zeta) <= b and was:
                inside = k
            was = abs(zeta) <= b
            V = V - min(max(zeta, -b), b)
            c = max(abs(zeta) - b, 0.0)
            rho = 2 * c / (a + np.sqrt(a * a + 4 * c))
            nu = a * (rho if zeta > 0 else -rho) - V
            P = s - nu
            s = s - nu + d
            if inside is not None:
                assert abs(zeta) <= b * (1 + 1e-12)
                peak = max(peak, abs(s))
        assert inside is not None and inside < 200
        assert peak <= pred * (1 + 1e-12)
    assert peak > 0.5 * pred  # the alternating disturbance comes close to the bound


def test_gao_band_holds_on_the_exact_model(beam_laws):
    """With the state known (``xh0 = x0``) and no disturbance, every sample after the first crossing of the surface
    lies within the predicted ``epsilon T``."""
    m, laws = beam_laws
    spec, c, kw = laws["gao"]
    x0 = np.array([0.01, 0.0, 0.0, 0.0])
    t = obdsmc.simulate(c, np.zeros((401, 4)), x0=x0, xh0=x0)
    s = np.asarray(t.s, float)
    first = int(np.nonzero(np.sign(s[1:]) != np.sign(s[:-1]))[0][0]) + 1
    pred = spec.predicted(kw, np.atleast_1d(c.K), np.atleast_1d(c.phi), np.zeros(1), m.Ts)
    assert np.max(np.abs(s[first:])) <= pred[0] * (1 + 1e-9)
    assert np.max(np.abs(s[first:])) > 0.3 * pred[0]  # a bound that is not loose by orders of magnitude


def test_boundary_layer_band_holds_for_the_scalar_recursion():
    """The predicted band of the boundary-layer law, ``delta phi / K``, bounds its own recursion
    ``s(k+1) = s - K sat(s/phi) + delta(k)`` for disturbances within the bound, and is attained by a constant one."""
    spec = rr.LAW_SPECS[0]
    K, phi, delta = np.array([0.25]), np.array([1.0]), np.array([0.05])
    pred = spec.predicted({}, K, phi, delta, 0.02)[0]
    rng = np.random.default_rng(3)
    for dk in (rng.uniform(-delta, delta, 3000), np.full(3000, delta[0])):
        s, peak = 0.0, 0.0
        for d in dk:
            s = s - K[0] * np.clip(s / phi[0], -1, 1) + d
            peak = max(peak, abs(s))
        assert peak <= pred * (1 + 1e-12)
    assert peak == pytest.approx(pred, rel=1e-9)


def test_verdict_names_the_measured_best(written):
    _, _, rows, lines = written
    text = "\n".join(lines)
    for label, _, _ in rr.SCENARIOS:
        here = [r for r in rows if r["plant"] == "flexible beam" and r["run"] == label]
        settled = [r for r in here if np.isfinite(float(r["reaching_step"]))]
        if not settled:
            continue
        best = min(settled, key=lambda r: float(r["band"]))
        spec = next(s for s in rr.LAW_SPECS if s.key == best["law"])
        assert f"- beam, {label}: narrowest band: {spec.label} ({float(best['band']):.3g})" in text


def test_runs_whose_band_exceeds_the_prediction_are_named(written):
    """The predicted band is the state-known model's; a run of the whole loop (observer, delay) can exceed it, and
    ``reaching.md`` names every run that does, and only those, with both numbers."""
    _, _, rows, lines = written
    text = "\n".join(lines)
    names = {"flexible beam": "beam", "quadruple tank (two inputs)": "tank"}
    over = [r for r in rows if r["plant"] in names and float(r["band"]) > float(r["predicted_band"])]
    assert over  # the beam's disturbed runs: the observer does not see the disturbance
    for plant, short in names.items():
        here = [r for r in over if r["plant"] == plant]
        line = next(x for x in lines if x.startswith(f"- {short}: measured band above the predicted one in "))
        assert line.startswith(f"- {short}: measured band above the predicted one in {len(here)} of "
                               f"{sum(r['plant'] == plant for r in rows)} runs")
        for r in here:
            spec = next(s for s in rr.LAW_SPECS if s.key == r["law"])
            assert f"{spec.label}, {r['run']} ({float(r['band']):.3g} against {float(r['predicted_band']):.3g})" \
                in line
        assert line.count(" against ") == len(here)
    assert "past the observer's transient" not in text
