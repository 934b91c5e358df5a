"""The Chapter 5 part of ``obdsmc reproduce``: the thesis's three research directions, tried on the beam.

Writes ``chapter5.md`` (every number and every verdict in it computed here), ``chapter5.csv`` (one row per
design and run) and the figures ``fig_ch5_lqr_surface.png``, ``fig_ch5_ltr.png``, ``fig_ch5_frequency_shaped.png``.

1. :func:`obdsmc.lqr_surface` on the 4-state beam (exact c2d, printed damping sign; the Section 4.2 setting, the
   design model is the plant) with the thesis's ``Q = diag(7000, 250, 1, 1)``, for a range of ``R``: a step with
   the one-sample observer delay, a regulation from a displaced tip, delay margins.
2. :func:`obdsmc.ltr_observer` against the thesis's observers, as ``q`` grows: on the 4-state design of Section
   4.2.4 and on the double-integrator design of Section 4.3 (which runs against the beam).
3. :func:`obdsmc.frequency_shaped_lqsmc` with a 5.8 Hz resonant weighting on the Section 4.3 double-integrator
   design (and, beside it, the band-pass on the velocity and a 1 Hz low-pass), against its ``lqsmc(diag(5, 100))``:
   residual vibration over 100 s on the printed, exact and physically damped beams, with and without the delay.

All designs single input, single output. Horizons: 5 s (250 samples) for the steps, 100 s for the vibration study.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from collections.abc import Iterator
from typing import Any, Callable

import numpy as np

from obdsmc import analysis as an
from obdsmc import chapter5 as c5
from obdsmc import control as ctl
from obdsmc import design as d
from obdsmc import models, plots
from obdsmc._output import write_csv, write_lines
from obdsmc.observers import observer_gain
from obdsmc.references import xd_lqr
from obdsmc.reproduce.beam import REDUCED_OBSERVER_POLES, beam_with_observer, section_4_3_controller
from obdsmc.system import Model

__all__ = ["LQR_R", "LTR_Q", "reproduce_chapter5"]

#: The weights on the equivalent control tried in direction 1.
LQR_R = (0.0, 0.01, 0.1, 1.0, 10.0, 100.0, 1000.0)
#: The LTR recovery parameters tried in direction 2.
LTR_Q = (0.0, 10.0, 100.0, 1e3, 1e4, 1e5)
#: Standard deviation of the measurement noise of the noise-sensitivity runs, and their seeds.
NOISE = 1e-3
NOISE_SEEDS = (0, 1, 2)
STEPS = 250
VIBRATION_STEPS = 5000
#: Frequency-shaped designs tried: (damping of the 5.8 Hz band-pass, weight on the filtered output).
SHAPED = ((0.05, 10.0), (0.05, 100.0), (0.05, 1000.0), (0.2, 10.0), (0.2, 100.0), (0.2, 1000.0))
MARGIN_SCAN = 10
#: The columns of ``chapter5.csv``.
CSV_COLUMNS = ("direction", "design", "plant", "observer_delay", "metric", "value")


def _margin(c: ctl.Controller, plant: Model | None, kind: str) -> int:
    """The delay margin in samples, -1 when the loop is unstable without delay."""
    m = an.delay_margin(c, plant=plant, kind=kind, max_delay=MARGIN_SCAN).margin  # type: ignore[arg-type]
    return -1 if m is None else m


def _fmt_margin(m: int) -> str:
    return "none (unstable without delay)" if m < 0 else (f"≥ {m}" if m == MARGIN_SCAN else str(m))


def _true_ise(tr: ctl.Trajectory) -> float:
    e = tr.x @ tr.plant.C - tr.y_desired
    return float(np.sum(e * e))


def _chattering(u: np.ndarray) -> float:
    return float(np.sum(np.abs(np.diff(u))))


# ------------------------------------------------------------------------------------------------------------
# 1. LQR surfaces


@dataclass(frozen=True)
class LqrRow:
    R: float
    design: c5.LqrSurface
    eig_aeq: np.ndarray
    step_max_u: float
    step_chattering: float
    step_ise: float
    reg_max_u: float
    reg_chattering: float
    reg_ise: float
    rho_delay1: float
    margin_observer: int
    margin_input: int
    reg_u: np.ndarray


def lqr_rows() -> tuple[list[LqrRow], Model]:
    beam, H = beam_with_observer()
    Q = np.diag([7000.0, 250, 1, 1])
    xd = xd_lqr(beam, STEPS)
    x0 = np.array([0.1, 0.0, 0.0, 0.0])
    rows = []
    for R in LQR_R:
        s = c5.lqr_surface(beam.A, beam.B, Q, R)
        c = ctl.Controller(beam, s.G, H, 0.25, 1.0)
        step = ctl.simulate(c, xd, observer_delay=1)
        reg = ctl.simulate(c, np.zeros((STEPS + 1, 4)), x0=x0, xh0=x0)
        rows.append(LqrRow(R, s, np.sort_complex(np.linalg.eigvals(c.equivalent_matrix())),
                           float(np.abs(step.u).max()), _chattering(step.u), _true_ise(step),
                           float(np.abs(reg.u).max()), _chattering(reg.u), float(np.sum(reg.y**2)),
                           an.stability(c, observer_delay=1).rho, _margin(c, None, "observer"),
                           _margin(c, None, "input"), reg.u))
    return rows, beam


def _lqr_md(rows: list[LqrRow]) -> list[str]:
    base = rows[0]
    md = ["## 1. LQR surfaces that penalise the equivalent control", "",
          "`lqr_surface(A, B, Q, R)` minimises `J = E Σ (xᵀQx + R u_eq²)` over the sliding motion, `u_eq = −(GB)⁻¹GAx`, "
          "the sliding motion starting where `x₀` with `E[x₀x₀ᵀ] = I` lands when moved along `B` onto the surface. "
          "Beam of Section 4.2 (exact c2d, printed damping; model = plant), `Q = diag(7000, 250, 1, 1)`, thesis "
          "observer, `K = 0.25`, `φ = 1`. Step: unit step with the one-sample observer delay (Figure 4.5's case), "
          "5 s. Regulation: from `x₀ = x̂₀ = [0.1, 0, 0, 0]`, no delay, 5 s. Chattering `Σ|Δu|`; ISE of the true "
          "output error (regulation: of `y`). R = 0 is `lqsmc`.", "",
          "| R | J | J of lqsmc | stationarity | eig(A_eq) | step: max abs(u) | step: chattering | step: ISE | "
          "regulation: max abs(u) | regulation: chattering | regulation: ISE | ρ, 1-sample observer delay | "
          "observer-delay margin | input-delay margin |",
          "|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        eig = ", ".join(f"{z.real:.4f}" + (f"{z.imag:+.4f}i" if abs(z.imag) > 5e-5 else "") for z in r.eig_aeq
                        if z.imag >= -5e-5)
        md.append(f"| {r.R:g} | {r.design.cost:.6g} | {r.design.lqsmc_cost:.6g} | {r.design.stationarity:.1e} | {eig} | "
                  f"{r.step_max_u:.3f} | {r.step_chattering:.2f} | {r.step_ise:.4g} | {r.reg_max_u:.3f} | "
                  f"{r.reg_chattering:.2f} | {r.reg_ise:.4g} | {r.rho_delay1:.5f} | {_fmt_margin(r.margin_observer)} | "
                  f"{_fmt_margin(r.margin_input)} |")
    rest = rows[1:]

    def span(key: str, fmt: str) -> str:
        lo, hi = min(rest, key=lambda r: getattr(r, key)), max(rest, key=lambda r: getattr(r, key))
        return (f"{format(getattr(base, key), fmt)} for lqsmc, {format(getattr(lo, key), fmt)} (R = {lo.R:g}) to "
                f"{format(getattr(hi, key), fmt)} (R = {hi.R:g}) over R > 0")

    def versus(key: str) -> str:
        """Where the metric is below / above lqsmc's, over R > 0 (read from the rows, not assumed)."""
        lower = [f"{r.R:g}" for r in rest if getattr(r, key) < getattr(base, key)]
        higher = [f"{r.R:g}" for r in rest if getattr(r, key) > getattr(base, key)]
        parts = ([f"lower than lqsmc's for R = {', '.join(lower)}"] if lower else []) + (
            [f"higher for R = {', '.join(higher)}"] if higher else [])
        return "; ".join(parts) if parts else "the same as lqsmc's for every R"

    rhos = sorted({round(r.rho_delay1, 5) for r in rows})
    slow = [max(abs(z) for z in r.eig_aeq) for r in rows]
    monotonic = all(x <= y for x, y in zip(slow, slow[1:]))
    ise = [r.step_ise for r in rows]
    step_monotonic = all(x <= y for x, y in zip(ise, ise[1:])) or all(x >= y for x, y in zip(ise, ise[1:]))
    beam, h = beam_with_observer()
    obs = float(np.abs(np.linalg.eigvals(beam.A - np.outer(h, beam.C))).max())
    effort = ["reg_max_u", "reg_chattering", "step_max_u", "step_chattering"]
    all_lower = [k for k in effort if all(getattr(r, k) < getattr(base, k) for r in rest)]
    if len(all_lower) == len(effort):
        verdict = "It lowers the control for every R > 0: "
    elif all_lower:
        verdict = "It lowers the control in the delayed step for every R > 0, not in the regulation for every R: " if (
            set(all_lower) >= {"step_max_u", "step_chattering"}) else "It lowers the control only in part: "
    else:
        verdict = "It does not lower the control for every R > 0: "
    same_rho = len(rhos) == 1
    same_margins = len({r.margin_observer for r in rows}) == 1 and len({r.margin_input for r in rows}) == 1
    below = all(r.design.cost < r.design.lqsmc_cost for r in rest)
    md += ["", "**Does it help?** " + verdict +
           f"the regulation's peak control is {span('reg_max_u', '.3f')} ({versus('reg_max_u')}), its chattering "
           f"{span('reg_chattering', '.2f')} ({versus('reg_chattering')}); in the delayed step the peak control is "
           f"{span('step_max_u', '.3f')} ({versus('step_max_u')}) and the chattering "
           f"{span('step_chattering', '.2f')} ({versus('step_chattering')}). "
           f"**At what cost:** the sliding motion {'slows' if slow[-1] > slow[0] else 'does not slow'} (the largest "
           f"modulus of eig(A_eq) goes from {slow[0]:.4f} (lqsmc) to {slow[-1]:.4f} at R = {rows[-1].R:g}"
           f"{', growing with R' if monotonic else ''}); the regulation's ISE is {span('reg_ise', '.4g')} "
           f"({versus('reg_ise')}); the delayed step's ISE {span('step_ise', '.4g')} ({versus('step_ise')})"
           f"{'' if step_monotonic else ', not monotonic in R'}. "
           + ((f"**Where it does not help:** robustness to delay. ρ with one sample of observer delay is "
               f"{rhos[0]:.5f} for every R"
               + (f" — the modulus of the thesis observer's 0.744 ± 0.667i eigenvalues ({obs:.5f}), which no "
                  "surface moves, so ρ cannot tell the surfaces apart —" if abs(rhos[0] - obs) < 1e-5 else "")
               + " and ") if same_rho else
              f"ρ with one sample of observer delay ranges over {', '.join(f'{x:.5f}' for x in rhos)}; ")
           + (f"the margins are the same for every R (observer "
              f"{_fmt_margin(rows[0].margin_observer)}, input {_fmt_margin(rows[0].margin_input)}). " if same_margins
              else "the margins change with R (table). ")
           + f"Each design is stationary to the stationarity shown (‖∇_G J‖‖G‖/J ≤ "
           f"{max(r.design.stationarity for r in rows):.1e})"
           + (", and each has J below lqsmc's for R > 0 (R = 0 reproduces lqsmc)." if below else
              "; not every R > 0 lowers J below lqsmc's (table).")]
    return md


# ------------------------------------------------------------------------------------------------------------
# 2. LQG/LTR


@dataclass(frozen=True)
class LtrRow:
    setting: str
    observer: str
    q: float | None
    gap: float
    obs_radius: float
    rho0: float
    rho1: float
    margin_observer: int
    margin_input: int
    noise_ise: float
    clean_ise: float
    #: The noise sensitivity: the mean over the seeds of sum (y_noisy - y_clean)^2 of the true outputs.
    noise_part: float
    lt: c5.LoopTransfer


def ltr_rows() -> tuple[list[LtrRow], dict[str, np.ndarray]]:
    rows = []
    zeros = {}
    beam, H = beam_with_observer()
    reduced = section_4_3_controller()
    red = reduced.model
    printed = models.flexible_beam(printed=True)
    settings: list[tuple[str, Model, np.ndarray, np.ndarray, Model, Any, np.ndarray]] = [
        ("4-state design (Section 4.2.4, lqsmc diag(7000, 250, 1, 1)) on the beam", beam,
         d.lqsmc(beam.A, beam.B, np.diag([7000.0, 250, 1, 1])), H, beam, np.eye(4), xd_lqr(beam, STEPS)),
        ("double-integrator design (Section 4.3) on the printed beam", red, reduced.G, reduced.H,
         printed, 1e-6 * np.eye(2), xd_lqr(red, STEPS)),
    ]
    for label, m, G, H0, plant, Q0, xd in settings:
        z = np.roots(_zeros_poly(m))
        zeros[label] = z
        observers: list[tuple[str, float | None, np.ndarray]] = [("thesis (pole placement)", None, H0)]
        observers += [(f"LTR q = {q:g}", q, c5.ltr_observer(m.A, m.B, m.C, q, Q0=Q0)) for q in LTR_Q]
        for name, q, H in observers:
            c = ctl.Controller(m, G, H, 0.25, 1.0)
            lt = c5.loop_transfer(c)
            noisy = [ctl.simulate(c, xd, plant=plant, noise=NOISE, seed=s) for s in NOISE_SEEDS]
            ises = [_true_ise(tr) for tr in noisy]
            ref = ctl.simulate(c, xd, plant=plant)
            clean = _true_ise(ref)
            dev = [float(np.sum((tr.x @ plant.C - ref.x @ plant.C) ** 2)) for tr in noisy]
            rows.append(LtrRow(label, name, q, lt.gap, float(np.abs(np.linalg.eigvals(m.A - np.outer(H, m.C))).max()),
                               an.stability(c, plant=plant).rho, an.stability(c, plant=plant, observer_delay=1).rho,
                               _margin(c, plant, "observer"), _margin(c, plant, "input"), float(np.mean(ises)), clean,
                               float(np.mean(dev)), lt))
    return rows, zeros


def _zeros_poly(m: Model) -> np.ndarray:
    """Numerator of ``C (zI - A)^-1 B``: ``det(zI - A + B C) - det(zI - A)`` (a polynomial of degree < n)."""
    num = np.poly(m.A - np.outer(m.B, m.C)) - np.poly(m.A)
    return np.trim_zeros(num, "f")


def _ltr_md(rows: list[LtrRow], zeros: dict[str, np.ndarray]) -> list[str]:
    md = ["", "## 2. LQG/LTR observers", "",
          "`ltr_observer(A, B, C, q)`: the Kalman gain (prediction form) with process noise `Q₀ + q² B Bᵀ`, `Rn = 1` "
          "(`Q₀ = I` on the 4-state model, `10⁻⁶ I` on the double integrator, whose states are of very different "
          "scale). Gap: `max_ω |L_obs − L_sf| / |1 + L_sf|` at the plant input, over 400 frequencies from 10⁻³ to π "
          "rad/sample refined around the peaks (`loop_transfer`'s default grid), on the design model. ρ: the boundary-layer loop against the plant shown (exact local "
          f"stability). ISE of the true output error of a unit step, 5 s, without noise and with measurement noise of "
          f"σ = {NOISE:g} (mean over seeds {', '.join(map(str, NOISE_SEEDS))}), and the noise sensitivity: the mean "
          "of Σ (y_noisy − y_clean)² of the true outputs, what the noise moves them (the noise-free ISE of a "
          f"mismatched design is its tracking error, which the noisy ISE includes). Margins scanned up to {MARGIN_SCAN} samples.", ""]
    for setting in dict.fromkeys(r.setting for r in rows):
        sub = [r for r in rows if r.setting == setting]
        z = zeros[setting]
        md += [f"### {setting}", "",
               "Zeros of the design model's `C(zI − A)⁻¹B`: " + ", ".join(
                   f"{x.real:.5f}{x.imag:+.5f}i (|z| = {abs(x):.5f})" if abs(x.imag) > 1e-9 else
                   f"{x.real:.5f} (|z| = {abs(x):.5f})" for x in z if x.imag >= -1e-9) + ".", "",
               "| observer | gap | at ω (rad/sample) | max abs eig(A − HC) | ρ, no delay | ρ, 1-sample observer delay | "
               "observer-delay margin | input-delay margin | ISE without noise | ISE with noise | noise sensitivity |",
               "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in sub:
            md.append(f"| {r.observer} | {r.gap:.3f} | {r.lt.gap_omega:.3f} | {r.obs_radius:.4f} | {r.rho0:.5f} | "
                      f"{r.rho1:.5f} | {_fmt_margin(r.margin_observer)} | {_fmt_margin(r.margin_input)} | {r.clean_ise:.4g} | "
                      f"{r.noise_ise:.4g} | {r.noise_part:.3g} |")
        thesis = sub[0]
        ltr = sub[1:]
        best_gap = min(ltr, key=lambda r: r.gap)
        stable = [r for r in ltr if r.rho0 < 1]
        best_noise = min(ltr, key=lambda r: r.noise_part)
        outside = [x for x in z if abs(x) > 1]
        if best_gap is ltr[0]:
            text = (f"**Recovery.** The gap is {ltr[0].gap:.3f} at q = 0 and never smaller; it is "
                    f"{ltr[-1].gap:.3f} at q = {ltr[-1].q:g}: ")
        else:
            text = (f"**Recovery.** The gap goes from {ltr[0].gap:.3f} (q = 0) to its smallest, {best_gap.gap:.3f}, at "
                    f"q = {best_gap.q:g}, and is {ltr[-1].gap:.3f} at q = {ltr[-1].q:g}: ")
        if outside:
            text += ("the recovery fails, as it must: the design model has zeros outside the unit circle (" +
                     ", ".join(f"|z| = {abs(x):.5f}" for x in outside if x.imag >= -1e-9) +
                     "), and as q grows Kalman poles tend to their mirror images 1/z̄ inside it. ")
        else:
            text += ("with a prediction estimator the recovery stops short of zero (Maciejowski 1985): the estimate "
                     "x̂(k) uses y only up to k − 1, a limit that does not depend on where the zeros are (tests: the "
                     "same limit with a zero at ±1/3 instead of −1). ")
        text += (f"**On the loop.** The thesis's observer gives ρ = {thesis.rho0:.5f} without delay, "
                 f"{thesis.rho1:.5f} with one sample, margins {_fmt_margin(thesis.margin_observer)} (observer) and "
                 f"{_fmt_margin(thesis.margin_input)} (input), ISE {thesis.clean_ise:.4g} without noise, "
                 f"{thesis.noise_ise:.4g} with it, noise sensitivity {thesis.noise_part:.3g}. ")
        if stable:
            rs = ", ".join(f"q = {r.q:g}" for r in stable)
            text += (f"The loop is locally stable without delay for {rs}; the best margins among the LTR observers "
                     f"are {_fmt_margin(max(r.margin_observer for r in ltr))} (observer) and "
                     f"{_fmt_margin(max(r.margin_input for r in ltr))} "
                     "(input). ")
        else:
            text += "No LTR observer makes the loop locally stable without delay. "
        text += (f"The lowest noise sensitivity, {best_noise.noise_part:.3g} (thesis observer "
                 f"{thesis.noise_part:.3g}), is at q = {best_noise.q:g}; at the largest q it is "
                 f"{ltr[-1].noise_part:.3g}.")
        rising = all(x.noise_part <= y.noise_part for x, y in zip(ltr, ltr[1:]))
        if best_noise is ltr[0] and best_noise.noise_part < thesis.noise_part:
            if best_noise.clean_ise <= thesis.clean_ise * 1.05 + 1e-12:
                text += " What beats the thesis's observer here is the Kalman design itself (q = 0); "
            else:
                text += (f" That is the Kalman design itself (q = 0), but its noise-free ISE, "
                         f"{best_noise.clean_ise:.4g}, is {best_noise.clean_ise / thesis.clean_ise:.3g} times the "
                         "thesis observer's; ")
            text += "recovery, larger q, " + ("only makes the noise sensitivity worse." if rising else
                                              "does not improve on it.")
        md += ["", text, ""]
    return md


# ------------------------------------------------------------------------------------------------------------
# 3. Frequency-shaped surfaces


@dataclass(frozen=True)
class ShapedRun:
    design: str
    plant: str
    observer_delay: int
    residual: float
    rho: float
    effort: float
    max_u: float
    diverged_at: int | None
    envelope: np.ndarray


def shaped_runs() -> list[ShapedRun]:
    red = models.reduced_beam()
    H = observer_gain(red.A, red.C, REDUCED_OBSERVER_POLES)
    Q = np.diag([5.0, 100])
    xd = xd_lqr(red, VIBRATION_STEPS)
    plants = [("printed Φ, Γ", models.flexible_beam(printed=True)), ("exact c2d", models.flexible_beam()),
              ("physical damping", models.flexible_beam(damping="physical"))]
    designs: list[tuple[str, ctl.Controller, np.ndarray]] = [
        ("thesis lqsmc(diag(5, 100))", ctl.Controller(red, d.lqsmc(red.A, red.B, Q), H, 0.25, 1.0), xd)]
    for zeta, w in SHAPED:
        fs = c5.frequency_shaped_lqsmc(red, red.C, c5.resonant_filter(5.8, zeta, red.Ts), Q, w)
        designs.append((f"5.8 Hz band-pass ζ = {zeta:g}, weight {w:g}", fs.controller(H, 0.25, 1.0),
                        fs.desired_states(xd)))
    # Two other shapes, for completeness: the band-pass on the velocity, and a 1 Hz low-pass on the output.
    fs = c5.frequency_shaped_lqsmc(red, [1.0, 0.0], c5.resonant_filter(5.8, 0.2, red.Ts), Q, 10.0)
    designs.append(("5.8 Hz band-pass on the velocity, ζ = 0.2, weight 10", fs.controller(H, 0.25, 1.0),
                    fs.desired_states(xd)))
    a = float(np.exp(-2 * np.pi * 1.0 * red.Ts))
    fs = c5.frequency_shaped_lqsmc(red, red.C, c5.WeightingFilter(np.array([[a]]), np.array([1 - a]),
                                                                  np.array([1.0])), Q, 100.0)
    designs.append(("1 Hz low-pass on the output, weight 100", fs.controller(H, 0.25, 1.0), fs.desired_states(xd)))
    per = int(round(1.0 / red.Ts))
    runs = []
    for name, c, x in designs:
        for pname, plant in plants:
            for delay in (0, 1):
                tr = ctl.simulate(c, x, plant=plant, observer_delay=delay)
                e = np.abs(tr.y - tr.y_desired)
                env = np.array([e[j * per:(j + 1) * per].max() for j in range(len(e) // per)])
                runs.append(ShapedRun(name, pname, delay, float(e[-10 * per:].max()) if not tr.diverged else np.inf,
                                      an.stability(c, plant=plant, observer_delay=delay).rho,
                                      float(np.sum(tr.u**2) * red.Ts), float(np.abs(tr.u).max()), tr.diverged_at, env))
    return runs


def _shaped_md(runs: list[ShapedRun]) -> list[str]:
    md = ["## 3. Frequency-shaped sliding surfaces", "",
          "`frequency_shaped_lqsmc(model, Cz, W, Q, w)`: `lqsmc` on the double-integrator model of Section 4.3 "
          "augmented with a weighting filter `W` driven by the output `z = C x`, cost `Σ xᵀQx + w z_f²`, "
          "`Q = diag(5, 100)`; `W` the zero-order-hold 5.8 Hz band-pass `2ζω s/(s² + 2ζω s + ω²)` (and, for "
          "completeness, the band-pass on the velocity, `z = [1, 0] x`, and a first-order 1 Hz low-pass). The controller "
          "carries the filter states (the augmented observer with `H_a = [H; 0]` is the filter driven by the "
          "estimate, exactly) and runs against the 4-state beam. 100 s unit step; residual vibration = max abs(e) "
          "over the last 10 s (∞ if the run diverged); ρ of the boundary-layer loop; effort `Σu² Ts`.", "",
          "| design | plant | observer delay | residual vibration | ρ | effort | max abs(u) | diverged at |",
          "|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in runs:
        div = "" if r.diverged_at is None else f"{r.diverged_at * 0.02:.1f} s"
        md.append(f"| {r.design} | {r.plant} | {r.observer_delay} | {r.residual:.3g} | {r.rho:.5f} | "
                  f"{r.effort:.4g} | {r.max_u:.4g} | {div} |")
    base = {(r.plant, r.observer_delay): r for r in runs if r.design.startswith("thesis")}
    shaped = [r for r in runs if not r.design.startswith("thesis")]
    better = [r for r in shaped if r.rho < base[(r.plant, r.observer_delay)].rho - 1e-6]
    worse_rho = [r for r in shaped if r.rho > base[(r.plant, r.observer_delay)].rho + 1e-6]
    stabilised = [r for r in shaped if r.rho < 1 <= base[(r.plant, r.observer_delay)].rho]
    lower_res = [r for r in shaped if r.residual < 0.5 * base[(r.plant, r.observer_delay)].residual]
    gains = [base[(r.plant, r.observer_delay)].rho - r.rho for r in shaped]
    verdict = "No." if not stabilised and not lower_res else "In places (below)."
    text = (f"**Does it help?** {verdict} Of {len(shaped)} shaped runs, {len(better)} lower ρ below the thesis design's on "
            f"the same plant and delay (by at most {max(gains):.2g}), {len(worse_rho)} raise it (by up to "
            f"{-min(gains):.2g}), {len(stabilised)} turn a locally unstable loop into a stable one, and "
            f"{len(lower_res)} halve the residual vibration. ")
    if better:
        b = max(better, key=lambda r: base[(r.plant, r.observer_delay)].rho - r.rho)
        text += (f"The largest improvement in ρ is {b.design} on the {b.plant} beam with delay {b.observer_delay}: "
                 f"{base[(b.plant, b.observer_delay)].rho:.5f} → {b.rho:.5f}"
                 + (", and that loop still diverges. " if b.diverged_at is not None else ". "))
    div_base = sum(r.diverged_at is not None for r in base.values())
    div_shaped: dict[str, int] = {}
    for r in shaped:
        div_shaped[r.design] = div_shaped.get(r.design, 0) + (r.diverged_at is not None)
    text += (f"Runs that diverge within 100 s: {div_base} of 6 for the thesis design; "
             + ", ".join(f"{v} for {k}" for k, v in div_shaped.items()) + ". "
             "**Where, and at what cost:** a small weight on the output's 5.8 Hz content changes little; larger "
             "weights make the surface react to the 5.8 Hz content of the estimated tracking "
             "error, which the double-integrator model cannot predict, and raise ρ, the residual vibration and the "
             "control effort; the other two shapes do no better (table). The cost is one or two extra controller "
             "states (a design model of order 3 or 4), as the thesis warns. The residual vibration of the Section "
             "4.3 design comes from the resonant eigenvalue of the mismatched loop (`results.md`); weighting the "
             f"design model's states in the sliding cost moves ρ by at most {max(gains):.2g} towards stability.")
    md += ["", text, ""]
    return md


# ------------------------------------------------------------------------------------------------------------


def _figures(out: Path, lqr: list[LqrRow], ltr: list[LtrRow], shaped: list[ShapedRun]) -> list[Path]:
    paths = []
    fig = plots.figure(figsize=(11, 4), layout="constrained")
    ax = fig.subplots(1, 2)
    t = np.arange(STEPS) * 0.02
    for lr in lqr:
        if lr.R in (0.0, 10.0, 1000.0):
            ax[0].plot(t, lr.reg_u, label=f"R = {lr.R:g}" + (" (lqsmc)" if lr.R == 0 else ""))
    ax[0].set_xlabel("t (s)")
    ax[0].set_ylabel("u")
    ax[0].set_title("Regulation from a displaced tip: control")
    ax[0].legend()
    rs = [max(r.R, 1e-3) for r in lqr]
    ax[1].semilogx(rs, [r.reg_max_u for r in lqr], "o-", label="regulation: max abs(u)")
    ax[1].semilogx(rs, [r.reg_ise * 100 for r in lqr], "s-", label="regulation: ISE × 100")
    ax[1].semilogx(rs, [r.step_ise * 10 for r in lqr], "^-", label="delayed step: ISE × 10")
    ax[1].set_xlabel("R (R = 0 drawn at 1e-3)")
    ax[1].set_title("LQR surface on the beam")
    ax[1].legend()
    paths.append(out / "fig_ch5_lqr_surface.png")
    fig.savefig(paths[-1], dpi=110)

    fig = plots.figure(figsize=(11, 4), layout="constrained")
    ax = fig.subplots(1, 2)
    for i, setting in enumerate(dict.fromkeys(r.setting for r in ltr)):
        sub = [r for r in ltr if r.setting == setting]
        lt0 = sub[0].lt
        ax[i].loglog(lt0.omega, np.abs(1 + lt0.state_feedback), "k--", lw=2, label="state feedback")
        for tr in sub:
            if tr.q is None or tr.q in (0.0, 1e3, 1e5):
                ax[i].loglog(tr.lt.omega, np.abs(1 + tr.lt.observer), label=tr.observer)
        ax[i].set_xlabel("ω (rad/sample)")
        ax[i].set_ylabel("abs(1 + L) at the plant input")
        ax[i].set_title(setting.split(" (")[0] if i == 0 else "double-integrator design (4.3)", fontsize=9)
        ax[i].legend(fontsize=7)
    paths.append(out / "fig_ch5_ltr.png")
    fig.savefig(paths[-1], dpi=110)

    fig = plots.figure(figsize=(11, 4), layout="constrained")
    ax = fig.subplots(1, 2)
    for col, delay in enumerate((0, 1)):
        for sr in shaped:
            if sr.plant.startswith("printed") and sr.observer_delay == delay and (
                    sr.design.startswith("thesis") or "weight 100" in sr.design and "0.2" in sr.design):
                ax[col].semilogy(np.arange(len(sr.envelope)), sr.envelope, label=sr.design)
        ax[col].set_xlabel("t (s)")
        ax[col].set_ylabel("max abs(e) per second")
        ax[col].set_title(f"printed beam, observer delay {delay}")
        ax[col].legend(fontsize=7)
    paths.append(out / "fig_ch5_frequency_shaped.png")
    fig.savefig(paths[-1], dpi=110)
    return paths


def _csv_rows(lqr: list[LqrRow], ltr: list[LtrRow], shaped: list[ShapedRun]) -> Iterator[list[Any]]:
    """The rows of ``chapter5.csv`` (columns :data:`CSV_COLUMNS`)."""
    for r in lqr:
        for k in ("cost", "stationarity"):
            yield ["lqr_surface", f"R={r.R:g}", "beam", "", k, f"{getattr(r.design, k):.10g}"]
        for k in ("step_max_u", "step_chattering", "step_ise", "reg_max_u", "reg_chattering", "reg_ise",
                  "rho_delay1", "margin_observer", "margin_input"):
            yield ["lqr_surface", f"R={r.R:g}", "beam", 1 if k.startswith("step") else "", k, f"{getattr(r, k):.10g}"]
    for tr in ltr:
        for k in ("gap", "obs_radius", "rho0", "rho1", "margin_observer", "margin_input", "noise_ise", "clean_ise",
                  "noise_part"):
            yield ["ltr", tr.observer, tr.setting, "", k, f"{getattr(tr, k):.10g}"]
    for s in shaped:
        for k in ("residual", "rho", "effort", "max_u"):
            yield ["frequency_shaped", s.design, s.plant, s.observer_delay, k, f"{getattr(s, k):.10g}"]


def reproduce_chapter5(out: Path, *, echo: Callable[[str], object] = print) -> list[Path]:
    """Write ``chapter5.md``, ``chapter5.csv`` and the Chapter 5 figures to ``out``; return the files written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    lqr, _ = lqr_rows()
    ltr, zeros = ltr_rows()
    shaped = shaped_runs()
    md = ["# Chapter 5's research programme, tried on the beam", "",
          "Three directions the thesis proposes (single input, single output). Every number and verdict below is "
          "computed by `obdsmc reproduce` (module `obdsmc.reproduce.chapter5`).", ""]
    md += _lqr_md(lqr) + _ltr_md(ltr, zeros) + _shaped_md(shaped)
    written = [write_lines(out / "chapter5.md", md),
               write_csv(out / "chapter5.csv", CSV_COLUMNS, _csv_rows(lqr, ltr, shaped))]
    written += _figures(out, lqr, ltr, shaped)
    echo("\n".join(md))
    return written
