"""Switching laws side by side (beyond the thesis): the same plant, surface, observer, delay and disturbance, one
law at a time.

Writes ``reaching.md``, ``reaching.csv`` and ``fig_reaching.png``. The plant is the Section 4.1 beam with the
Section 4.2.4 surface (``lqsmc`` with ``Q = diag(7000, 250, 1, 1)``, ``K = 0.25``, ``φ = 1``; of the thesis's three
beam designs the one whose loop stays stable with one sample of observer delay) and the Section 4.2.1 observer,
and, for several inputs,
the quadruple-tank process of :mod:`obdsmc.reproduce.mimo` with its ``lqsmc`` surface. Each law is tuned by
one stated rule from the same two numbers of the boundary-layer design — the gain ``K`` and the layer ``φ``,
that is the contraction ``γ = 1 − K/φ`` near the surface — and from the bound ``δ`` the disturbance puts on a
sliding variable in one sample (:data:`TUNING`). Every run starts with an initial state the observer does not
know (:data:`X0_BEAM`, :data:`X0_TANK`), so that each law has a surface to reach; the runs are listed in
:data:`SCENARIOS`: no delay and one sample of observer delay, each without and with a bounded matched
disturbance ``w(k) = w̄ sin(2π f_w k T)`` (:data:`W_BAR`, :data:`F_W`). Every sentence of ``reaching.md`` is
generated from its table.

The measurements are the core's (:func:`obdsmc.reaching_metrics`, :func:`obdsmc.metrics`), the largest over the
inputs: the reaching step ``k_σ`` is the first sample from which every ``|s_i(k)| <= φ_i`` to the end of the run
(the same threshold for every law; ``∞`` if the last sample is outside), the measured band ``max |s_i(k)|`` over
the second half of the run (the band the run has settled into, with what remains there of the observer's
transient), chattering
``Σ |u(k) − u(k−1)|`` per second, the energy of the control above half the Nyquist frequency (a second-order
Butterworth high-pass), and the effort ``Σ u²``.
The predicted band is each law's own bound on the exact model with the state known and no delay, for
``|δ_i(k)| <= δ_i``; for the boundary-layer law the table also gives the certified band of the whole loop
(observer and delay included, :func:`obdsmc.band`), and its delay margin (:func:`obdsmc.delay_margin`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from obdsmc import analysis as an
from obdsmc import certify as cf
from obdsmc import control as ctl
from obdsmc import trajectory_metrics as tm
from obdsmc._output import write_csv, write_lines
from obdsmc.reproduce import mimo
from obdsmc.reproduce.beam import beam_with_observer, section_4_2_designs
from obdsmc.references import xd_lqr
from obdsmc.system import Model

__all__ = ["LAW_SPECS", "SCENARIOS", "LawSpec", "law_controllers", "reproduce_reaching"]

#: Samples of each beam run (12 s at the beam's 0.02 s: the observer's slow pair, 0.985 ± 0.015j, has decayed to
#: about 1 % by the second half, where the band is measured).
STEPS_BEAM = 600
#: Samples of each quadruple-tank run (300 s at 1 s).
STEPS_TANK = 300
#: The beam's surface: the Section 4.2.4 design of this key in :func:`~obdsmc.reproduce.beam.section_4_2_designs`.
BEAM_DESIGN = "lq_diag"
#: The initial plant state of the beam runs (the estimate starts at zero): a tip displacement the observer does not
#: know, large enough that ``|s|`` leaves the layer (to about 15 φ) while the estimate converges.
X0_BEAM = (0.01, 0.0, 0.0, 0.0)
#: The initial plant state of the quadruple-tank runs (cm above the operating point, the estimate at zero).
X0_TANK = (0.0, 0.0, 1.0, 1.0)
#: Amplitude of the matched input disturbance (units of ``u``) and its frequency (Hz), for the beam; the tank's
#: is ``W_BAR_TANK`` at ``F_W_TANK``.
W_BAR, F_W = 0.05, 1.0
W_BAR_TANK, F_W_TANK = 0.01, 0.01
#: The runs: (label, keywords of :func:`obdsmc.simulate`, with the disturbance).
SCENARIOS: tuple[tuple[str, dict[str, int], bool], ...] = (
    ("nominal", {}, False),
    ("1 sample of delay", {"observer_delay": 1}, False),
    ("disturbance", {}, True),
    ("delay and disturbance", {"observer_delay": 1}, True),
)
#: The fraction of each run, at its end, over which the band is measured.
TAIL = 0.5
#: The tuning rule, in words (``reaching.md`` quotes it).
TUNING = ("every law keeps the surface G, the observer H and, where it has them, the boundary-layer design's "
          "K and φ (the implicit law takes K as its gain of one sample); a law with a contraction rate near the "
          "surface takes the layer's, q T = K/φ (so 1 − q T = γ); a law with a switching gain takes twice the "
          "disturbance's bound per sample, ε T = 2 δ (Gao's reaching condition needs ε T > δ); a law that uses "
          "the disturbance's bounds takes d_l = −δ, d_u = δ and reaches in k* = ⌈φ/K⌉ samples (the layer's time "
          "constant); Su et al.'s law has no parameter; the super-twisting law takes k2 T² = 6 δ (three times the "
          "largest change 2 δ of the disturbance's effect in one sample, which keeps its band |ζ| <= k2 T² "
          "invariant) and k1 T = 1.5 √(k2 T²) (Levant's ratio k1 = 1.5 √k2); δ_i = Σ_j |(G B)_ij| w̄_j.")


@dataclass(frozen=True)
class LawSpec:
    """A law of the comparison: its :class:`~obdsmc.Controller` keywords by the tuning rule, and its predicted band.

    ``keywords(K, phi, delta, Ts)`` gives the keywords beyond ``(model, G, H, K, phi)`` from the boundary-layer
    design's ``K``, ``phi`` and the per-sample disturbance bound ``delta`` (arrays of ``m``); ``predicted(kw,
    K, phi, delta, Ts)`` the band half-width per channel on the exact model with the state known and no delay.
    ``linear``: the loop is linear inside its band, so that :func:`obdsmc.delay_margin` applies (Su et al.'s law
    with its memory, the super-twisting law as Su et al.'s, Bartoszewicz's as the boundary-layer loop with
    ``K = phi``; :func:`obdsmc.band` models the boundary-layer law itself). ``order`` is the band as its source states it, ``slope`` the power of ``T`` it predicts under the
    tuning rule for a smooth disturbance with the gains per second fixed (``K = κ T``)."""

    key: str
    label: str
    source: str
    order: str
    slope: int
    keywords: Callable[[np.ndarray, np.ndarray, np.ndarray, float], dict[str, Any]]
    predicted: Callable[[dict[str, Any], np.ndarray, np.ndarray, np.ndarray, float], np.ndarray]
    linear: bool


def _bl_band(kw: dict[str, Any], K: np.ndarray, phi: np.ndarray, delta: np.ndarray, Ts: float) -> np.ndarray:
    # Inside the layer s(k+1) = γ s(k) + δ(k): |s| <= δ / (1 - γ) = δ φ / K once inside.
    return np.asarray(delta * phi / K, dtype=float)


def _gao_band(kw: dict[str, Any], K: np.ndarray, phi: np.ndarray, delta: np.ndarray, Ts: float) -> np.ndarray:
    # s(k+1) = (1 - qT) s(k) - εT sgn(s(k)) + δ(k), |δ| <= δ̄ < εT: after the first crossing |s| <= εT + δ̄ (the
    # interval is kept: from 0 < s <= εT + δ̄ the next value lies in [-(εT + δ̄), (1 - qT)(εT + δ̄) - εT + δ̄]).
    return np.asarray(np.asarray(kw["epsilon"]) * Ts + delta, dtype=float)


def _su_band(kw: dict[str, Any], K: np.ndarray, phi: np.ndarray, delta: np.ndarray, Ts: float) -> np.ndarray:
    # s(k+1) = δ(k) - δ(k-1): at most 2 δ̄ for any bounded δ (and O(T²) for a smooth disturbance, through B = O(T)).
    return np.asarray(2.0 * delta, dtype=float)


def _bartoszewicz_band(kw: dict[str, Any], K: np.ndarray, phi: np.ndarray, delta: np.ndarray,
                       Ts: float) -> np.ndarray:
    # s(k+1) = s_d(k+1) + δ(k) - (d_l + d_u)/2 with d_l = -δ̄, d_u = δ̄: within δ̄ of the reference, which is zero
    # from k* on.
    return np.asarray(delta, dtype=float)


def _implicit_band(kw: dict[str, Any], K: np.ndarray, phi: np.ndarray, delta: np.ndarray, Ts: float) -> np.ndarray:
    # s(k+1) = s - proj_[-K, K](s) + δ(k): once |s| <= K, s(k+1) = δ(k).
    return np.asarray(delta, dtype=float)


def _super_twisting_band(kw: dict[str, Any], K: np.ndarray, phi: np.ndarray, delta: np.ndarray,
                         Ts: float) -> np.ndarray:
    # Inside its band (|ζ| <= k2 T², invariant for k2 T² >= 3 max |δ(k) - δ(k-1)|) s(k+1) = δ(k) - δ(k-1): at most
    # 2 δ̄ for any bounded δ, O(T²) for a smooth disturbance (Seeber & Andritsch's |x| <= L T²).
    return np.asarray(2.0 * delta, dtype=float)


def _super_twisting_gains(K: np.ndarray, phi: np.ndarray, delta: np.ndarray, Ts: float) -> dict[str, Any]:
    b = 6.0 * delta
    return {"law": "super_twisting", "k1": 1.5 * np.sqrt(b) / Ts, "k2": b / Ts**2}


#: The laws compared, in the order of the tables.
LAW_SPECS: tuple[LawSpec, ...] = (
    LawSpec("boundary_layer", "boundary layer (3.3)", "the thesis, (3.3)-(3.6)", "δ φ/K", 0,
            lambda K, phi, delta, Ts: {}, _bl_band, True),
    LawSpec("gao", "Gao's reaching law", "Gao, Wang & Homaifa 1995", "ε T + δ, O(T)", 1,
            lambda K, phi, delta, Ts: {"law": "gao", "q": K / phi / Ts, "epsilon": 2 * delta / Ts},
            _gao_band, False),
    LawSpec("su", "Su et al.'s O(T²) law", "Su, Drakunov & Özgüner 2000", "δ(k) − δ(k−1), O(T²)", 2,
            lambda K, phi, delta, Ts: {"law": "su"}, _su_band, True),
    LawSpec("bartoszewicz", "Bartoszewicz's law", "Bartoszewicz 1998", "(d_u − d_l)/2 = δ", 1,
            lambda K, phi, delta, Ts: {"law": "bartoszewicz", "d_lower": -delta, "d_upper": delta,
                                       "reaching_steps": int(np.ceil(np.max(phi / K)))},
            _bartoszewicz_band, True),
    LawSpec("implicit", "implicit sign law", "Acary & Brogliato 2010", "δ, once within ±K", 1,
            lambda K, phi, delta, Ts: {"law": "implicit"}, _implicit_band, True),
    LawSpec("super_twisting", "implicit super-twisting", "Seeber & Andritsch 2025",
            "δ(k) − δ(k−1) inside |ζ| <= k2 T², O(T²)", 2, _super_twisting_gains, _super_twisting_band, True),
)


def _delta(model: Model, G: np.ndarray, w_bar: float) -> np.ndarray:
    """``δ_i = Σ_j |(G B)_ij| w̄``: the bound a matched disturbance ``|w_j| <= w̄`` puts on ``s_i`` in one sample."""
    GB = np.atleast_2d(G) @ model.B2
    return np.asarray(np.abs(GB) @ np.full(model.m, w_bar), dtype=float)


def law_controllers(model: Model, G: np.ndarray, H: np.ndarray, K: float, phi: float, w_bar: float, *,
                    delta: np.ndarray | None = None) -> dict[str, tuple[LawSpec, ctl.Controller, dict[str, Any]]]:
    """Every law of :data:`LAW_SPECS` on the same surface and observer, tuned by :data:`TUNING`:
    ``{key: (spec, controller, keywords)}``; ``delta`` (default ``Σ_j |(G B)_ij| w̄``) is the disturbance's bound
    on ``s`` in one sample."""
    Kv, phiv = np.full(model.m, K), np.full(model.m, phi)
    delta = _delta(model, G, w_bar) if delta is None else delta
    out = {}
    for spec in LAW_SPECS:
        kw = spec.keywords(Kv, phiv, delta, model.Ts)
        out[spec.key] = (spec, ctl.Controller(model, G, H, K, phi, **kw), kw)
    return out


def _disturbance(steps: int, m: int, Ts: float, w_bar: float, f_w: float) -> np.ndarray:
    w = w_bar * np.sin(2 * np.pi * f_w * Ts * np.arange(steps))
    return w if m == 1 else np.repeat(w[:, None], m, axis=1)


def _measure(t: Any, Ts: float) -> dict[str, float]:
    """The run's numbers, the largest over the inputs (sums for chattering and energy): the core's
    :func:`~obdsmc.reaching_metrics` (width ``φ``, the second half, the corner at half the Nyquist frequency) and
    :func:`~obdsmc.metrics`."""
    if t.diverged:
        inf = float("inf")
        return {"band": inf, "reaching_step": inf, "chattering": inf, "hf_energy": inf, "effort": inf,
                "max_abs_u": inf}
    r = tm.reaching_metrics(t, tail=TAIL)
    core = tm.metrics(t, ["chattering", "effort", "max_abs_u"])
    return {"band": float(np.max(r["tail_band"])), "reaching_step": float(np.max(r["settled_step"])),
            "chattering": core["chattering"] / ((len(t.t) - 1) * Ts), "hf_energy": float(np.sum(r["hf_energy"])),
            "effort": core["effort"], "max_abs_u": core["max_abs_u"]}


def _plant_runs(name: str, model: Model, laws: dict[str, Any], xd: np.ndarray, x0: np.ndarray, w_bar: float,
                f_w: float, rows: list[list[Any]]) -> tuple[list[str], dict[tuple[str, str], Any], dict[tuple[str, str], dict[str, float]]]:
    steps = len(xd) - 1
    delta = _delta(model, laws["boundary_layer"][1].G, w_bar)
    md = [f"### {name}", "",
          f"δ = {', '.join(f'{v:.3g}' for v in delta)} (w̄ = {w_bar:g} at {f_w:g} Hz); {steps} samples of "
          f"T = {model.Ts:g} s.", "",
          "| law | run | band max \\|s\\| (2nd half) | predicted | reaching step | chattering (1/s) | "
          "energy above 1/(4T) | effort | max \\|u\\| | bounded |", "|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    traj: dict[tuple[str, str], Any] = {}
    meas: dict[tuple[str, str], dict[str, float]] = {}
    for key, (spec, c, kw) in laws.items():
        Kv, phiv = np.atleast_1d(c.K).astype(float), np.atleast_1d(c.phi).astype(float)
        for label, delays, disturbed in SCENARIOS:
            w = _disturbance(steps, model.m, model.Ts, w_bar, f_w) if disturbed else None
            t = ctl.simulate(c, xd, x0=x0, disturbance=w, **delays)  # type: ignore[arg-type]
            mm = _measure(t, model.Ts)
            pred = float(np.max(spec.predicted(kw, Kv, phiv, delta if disturbed else 0 * delta, model.Ts)))
            traj[(key, label)], meas[(key, label)] = t, mm
            md.append(f"| {spec.label} | {label} | {mm['band']:.3g} | {pred:.3g}"
                      f"{'' if not delays else ' (no delay)'} | {mm['reaching_step']:.4g} | {mm['chattering']:.3g} | "
                      f"{mm['hf_energy']:.3g} | "
                      f"{mm['effort']:.4g} | {mm['max_abs_u']:.3g} | "
                      f"{'diverged at ' + str(t.diverged_at) if t.diverged else 'yes'} |")
            rows.append([name, spec.key, label, mm["band"], pred, mm["reaching_step"], mm["chattering"],
                         mm["hf_energy"], mm["effort"], mm["max_abs_u"], bool(t.diverged)])
    return md, traj, meas


def _linear_table(name: str, laws: dict[str, Any], w_bar: float) -> list[str]:
    """Certified band and delay margin for the laws that are linear inside their band."""
    md = [f"Laws linear inside their band, on the {name}: the certified band of the whole loop (observer and "
          "delay included, `obdsmc.band`, for the disturbance bound above) and the delay margin (observer delay).",
          "", "| law | certified band, no delay | certified band, 1 sample | inside the layer | delay margin |",
          "|---|---:|---:|---|---:|"]
    for key, (spec, c, _) in laws.items():
        if not spec.linear:
            continue
        dm = an.delay_margin(c, max_delay=50)
        if key == "boundary_layer":  # the certificates model the boundary-layer law itself
            b0, b1 = cf.band(c, w_bar), cf.band(c, w_bar, observer_delay=1)
            cells = f"{np.max(b0.band):.3g} | {np.max(b1.band):.3g} | {'yes' if b0.inside and b1.inside else 'no'}"
        else:
            cells = "— | — | —"
        md.append(f"| {spec.label} | {cells} | {dm.margin} |")
    return md


def _over_prediction(name: str, plant: str, rows: list[list[Any]], laws: dict[str, Any]) -> list[str]:
    """The runs of ``plant`` whose measured band exceeds the predicted one (the state-known model's), named."""
    here = [r for r in rows if r[0] == plant]
    over = [r for r in here if r[3] > r[4]]
    return [f"- {name}: measured band above the predicted one in {len(over)} of {len(here)} runs"
            + (": " + "; ".join(f"{laws[r[1]][0].label}, {r[2]} ({r[3]:.3g} against {r[4]:.3g})" for r in over)
               if over else "")
            + " (the prediction knows the state and has no delay; the runs estimate the state with the observer)."]


def _verdict(name: str, meas: dict[tuple[str, str], dict[str, float]], laws: dict[str, Any]) -> list[str]:
    out = []
    for label, _, _ in SCENARIOS:
        runs = {k: meas[(k, label)] for k in laws}
        lbl = {k: laws[k][0].label for k in runs}
        settled = {k: v for k, v in runs.items() if np.isfinite(v["reaching_step"])}
        bounded = {k: v for k, v in runs.items() if np.isfinite(v["effort"])}
        parts = []
        if settled:
            band = min(settled, key=lambda k: settled[k]["band"])
            reach = min(settled, key=lambda k: settled[k]["reaching_step"])
            parts += [f"narrowest band: {lbl[band]} ({settled[band]['band']:.3g})",
                      f"first to settle in the layer: {lbl[reach]} (sample {settled[reach]['reaching_step']:.0f})"]
        if bounded:
            chat = min(bounded, key=lambda k: bounded[k]["chattering"])
            parts.append(f"least chattering: {lbl[chat]} ({bounded[chat]['chattering']:.3g}/s)")
        left = [lbl[k] for k in runs if k in bounded and k not in settled]
        if left:
            parts.append("still outside the layer at the end: " + ", ".join(left))
        gone = [lbl[k] for k in runs if k not in bounded]
        if gone:
            parts.append("diverged: " + ", ".join(gone))
        out.append(f"- {name}, {label}: " + "; ".join(parts) + ".")
    return out


#: The sampling periods of the band-against-T study (s), the continuous gain ``κ`` of the layer (``K = κ T``), the
#: surface and the run of that study.
TS_GRID = (0.04, 0.02, 0.01, 0.005)
KAPPA, TS_PHI, TS_G, TS_SECONDS, TS_X0 = 12.5, 1.0, (2.0, 1.0), 6.0, (0.2, 0.0)


def _double_integrator(ts: float) -> tuple[Model, np.ndarray]:
    """``x = (position, velocity)`` sampled at ``ts``, both measured, and the deadbeat observer gain ``H = A``
    (``xh(k) = x(k) - B w(k-1)``: the disturbance reaches ``s`` one sample late, ``δ(k) = -G A B w(k-1)``)."""
    A = np.array([[1.0, ts], [0.0, 1.0]])
    return Model(A, np.array([0.5 * ts**2, ts]), np.eye(2), ts, name=f"double integrator, T = {ts:g} s"), A


def _ts_study(rows: list[list[Any]]) -> tuple[list[str], dict[str, float]]:
    """Each law's band against the sampling period: the double integrator with the state measured, the same
    surface ``G`` and the smooth matched disturbance ``w(t) = sin(t)`` at every ``T``, each law tuned by the
    rule above from ``K = κ T`` (a gain per second) and ``δ = |G A B| max |w|``; the slope of ``log band``
    against ``log T`` by least squares."""
    G = np.array(TS_G)
    bands: dict[str, list[float]] = {spec.key: [] for spec in LAW_SPECS}
    for ts in TS_GRID:
        model, A = _double_integrator(ts)
        laws = law_controllers(model, G, A, KAPPA * ts, TS_PHI, 1.0, delta=np.array([abs(float(G @ A @ model.B2[:, 0]))]))
        steps = int(round(TS_SECONDS / ts))
        w = np.sin(np.arange(steps) * ts)
        for key, (spec, c, _) in laws.items():
            t = ctl.simulate(c, np.zeros((steps + 1, 2)), x0=TS_X0, xh0=TS_X0, disturbance=w)
            b = float(tm.reaching_metrics(t, tail=TAIL)["tail_band"][0]) if not t.diverged else float("inf")
            bands[key].append(b)
            rows.append(["double integrator", key, f"T = {ts:g}", b, "", "", "", "", "", "", bool(t.diverged)])
    md = ["## The band against the sampling period", "",
          f"The double integrator sampled at T = {', '.join(f'{t:g}' for t in TS_GRID)} s, both states measured and "
          f"a deadbeat observer (H = A), the surface G = {list(TS_G)}, K = κ T with κ = {KAPPA:g}/s, φ = {TS_PHI:g}, "
          f"the matched disturbance w(t) = sin(t), {TS_SECONDS:g} s from x(0) = x̂(0) = {list(TS_X0)}; the band is "
          "the largest |s| over the second half of each run, the slope that of log band against log T (a band "
          "O(T^k) has slope k).", "",
          "| law | band | " + " | ".join(f"band, T = {t:g}" for t in TS_GRID) + " | slope | predicted slope |",
          "|---|---|" + "---:|" * (len(TS_GRID) + 2)]
    slopes: dict[str, float] = {}
    for spec in LAW_SPECS:
        per_t = np.array(bands[spec.key])
        ok = np.isfinite(per_t) & (per_t > 0)
        slope = (float(np.polyfit(np.log(np.array(TS_GRID)[ok]), np.log(per_t[ok]), 1)[0]) if ok.sum() >= 2
                 else float("nan"))
        slopes[spec.key] = slope
        md.append(f"| {spec.label} | {spec.order} | " + " | ".join(f"{x:.3g}" for x in per_t)
                  + f" | {slope:.2f} | {spec.slope} |")
    return md, slopes


def _figure(path: Path, traj: dict[tuple[str, str], Any], laws: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(SCENARIOS), 2, figsize=(11, 2.4 * len(SCENARIOS)), sharex=True)
    for r, (label, _, _) in enumerate(SCENARIOS):
        for i, key in enumerate(laws):
            t = traj[(key, label)]
            s = np.asarray(t.s, dtype=float).reshape(len(t.s), -1)[:, 0]
            u = np.asarray(t.u, dtype=float).reshape(len(t.u), -1)[:, 0]
            axes[r, 0].plot(t.t, s, color=f"C{i}", lw=1.0, label=laws[key][0].label)
            axes[r, 1].plot(t.t, u, color=f"C{i}", lw=1.0, label=laws[key][0].label)
        axes[r, 0].set_ylabel(f"s ({label})", fontsize=8)
        axes[r, 1].set_ylabel("u", fontsize=8)
        for ax in axes[r]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle("Switching laws on the flexible beam: sliding variable and control")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def reproduce_reaching(out: Path, *, echo: Callable[[str], object] = print) -> list[Path]:
    """Write ``reaching.md``, ``reaching.csv`` and ``fig_reaching.png`` to ``out``; return the files written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[list[Any]] = []
    md = ["# Switching laws side by side (beyond the thesis)", "",
          " ".join((__doc__ or "").split("\n\n")[1].split()), "",
          " ".join((__doc__ or "").split("\n\n")[2].split()), "", f"The tuning rule: {TUNING}", "",
          "| law | source | band |", "|---|---|---|"]
    md += [f"| {s.label} | {s.source} | {s.order} |" for s in LAW_SPECS] + ["", "## Runs", ""]
    beam, H = beam_with_observer()
    bd = next(b for b in section_4_2_designs(beam) if b.key == BEAM_DESIGN)
    beam_laws = law_controllers(beam, bd.G, H, bd.K, 1.0, W_BAR)
    xd = xd_lqr(beam, STEPS_BEAM)
    b_md, b_traj, b_meas = _plant_runs("flexible beam", beam, beam_laws, xd, np.array(X0_BEAM), W_BAR, F_W, rows)
    md += b_md + [""] + _linear_table("beam", beam_laws, W_BAR) + [""]
    tank, tank_ctls = mimo.quadruple_tank_designs()
    c0 = next(c for name, c in tank_ctls.items() if name.startswith("lqsmc"))
    tank_laws = law_controllers(tank, c0.G, c0.H, mimo.K, mimo.PHI, W_BAR_TANK)
    t_md, _, t_meas = _plant_runs("quadruple tank (two inputs)", tank, tank_laws, mimo.step_xd(tank, 0, STEPS_TANK),
                                  np.array(X0_TANK), W_BAR_TANK, F_W_TANK, rows)
    md += t_md + [""] + _linear_table("quadruple tank", tank_laws, W_BAR_TANK) + [""]
    ts_md, slopes = _ts_study(rows)
    md += ts_md + [""]
    md += ["## What it shows", ""] + _verdict("beam", b_meas, beam_laws) + _verdict("tank", t_meas, tank_laws)
    md += (_over_prediction("beam", "flexible beam", rows, beam_laws)
           + _over_prediction("tank", "quadruple tank (two inputs)", rows, tank_laws))
    near = [s.label for s in LAW_SPECS if abs(slopes[s.key] - s.slope) <= 0.15]
    far = [f"{s.label} ({slopes[s.key]:.2f} against {s.slope})" for s in LAW_SPECS
           if not abs(slopes[s.key] - s.slope) <= 0.15]
    md += ["- Band against T: the measured slope is within 0.15 of the predicted power of T for "
           + (", ".join(near) if near else "no law") + ("; not for " + ", ".join(far) if far else "") + ". With "
           "the gains per second fixed, the boundary layer's band δ φ / K does not shrink with T (δ and K = κ T both "
           "scale with T)."]
    paths = [write_lines(out / "reaching.md", md),
             write_csv(out / "reaching.csv", ["plant", "law", "run", "band", "predicted_band", "reaching_step",
                                              "chattering_per_s", "hf_energy", "effort", "max_abs_u", "diverged"], rows)]
    p = out / "fig_reaching.png"
    _figure(p, b_traj, beam_laws)
    paths.append(p)
    for line in md:
        echo(line)
    for p in paths:
        echo(f"wrote {p}")
    return paths
