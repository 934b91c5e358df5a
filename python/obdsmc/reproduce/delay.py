"""The delay part of ``obdsmc reproduce``: where the delay sits, designs that see it, the observer as a design
variable, and the assumptions the Chapter 4 conclusions rest on (beyond the thesis).

Writes ``delay.md``, ``delay.csv`` and ``fig_delay_design.png``, ``fig_observer_cost.png`` to the output folder,
and appends a section "What the Chapter 4 results assume" to ``results.md``. Every sentence is generated from the
numbers of its table. The setup is the thesis's Chapter 4 one (:mod:`obdsmc.reproduce.thesis`): the c2d beam with the
printed damping sign as design model and plant, the 4.2.1 observer (poles 0.744 ± 0.667i, 0.985 ± 0.015i), the
three Section 4.2 surfaces (K = 0.3 or 0.25, φ = 1) and the ``xd_lqr`` step (1 s settling), unless a table says
otherwise.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from obdsmc import analysis as an
from obdsmc import control as ctl
from obdsmc import design as d
from obdsmc import models
from obdsmc import plots
from obdsmc._output import write_csv, write_lines
from obdsmc.delay import input_delay_design, robust_with_observers
from obdsmc.observers import observer_gain
from obdsmc.references import delayed_xd, xd_lq, xd_lqr
from obdsmc.reproduce.beam import (BEAM_OBSERVER_POLES, BeamDesign, beam_with_observer, resonant, section_4_2_designs,
                                   section_4_3_controller)
from obdsmc.system import Model

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["reproduce_delay"]

#: Samples of the delay study's runs (10 s).
STEPS = 500
#: The initial position error the observer does not know (m): ``x0 = [X0_ERROR, 0, 0, 0]``, ``xh0 = 0``.
X0_ERROR = 0.05
#: Plant-input delays of the compensation study.
DELAYS = tuple(range(1, 11))
#: The three placements: option name, short label, description.
PLACEMENTS = (
    ("observer_delay", "late observer data", "u and y reach the observer d samples late"),
    ("input_delay", "unseen input delay", "the plant applies u(k−d), the observer is fed the computed u(k)"),
    ("computation_delay", "seen input delay", "the plant applies u(k−d), the observer is fed the applied input"),
)
KINDS = {"observer_delay": "observer", "input_delay": "input", "computation_delay": "computation"}
#: Designed delays of the ±1-sample mismatch table.
MISMATCH_DELAYS = (1, 2, 3, 5, 10)
#: Manual pole sets compared with the LQ designs.
MANUAL_POLES = ((0.5, 0.6, 0.7), (0.3, 0.4, 0.5), (0.7, 0.75, 0.8), (0.8, 0.85, 0.9), (0.9, 0.95, 0.98))
#: Observer pole radii: every thesis pole of larger modulus moved to this one (same angle); the first is the
#: thesis's observer.
OBSERVER_RADII = (None, 0.99, 0.97, 0.95, 0.9, 0.8)


def _at(option: str, delay: int) -> dict[str, Any]:
    """The keyword of one delay placement, for ``simulate`` / ``stability``."""
    return {option: delay}


def _ise(tr: ctl.Trajectory, r: np.ndarray | None = None) -> float:
    e = tr.y - (tr.y_desired if r is None else r[:len(tr.y)])
    return float(np.sum(e**2)) if not tr.diverged else float("inf")


def _status(tr: ctl.Trajectory) -> str:
    return f"diverged (step {tr.diverged_at})" if tr.diverged else "bounded"


def _g(x: float) -> str:
    return "∞" if not np.isfinite(x) else f"{x:.3g}"


def _margin(c: ctl.Controller, kind: str, max_delay: int = 10, predictor: bool = False) -> str:
    mg = an.delay_margin(c, kind=kind, max_delay=max_delay, predictor=predictor).margin  # type: ignore[arg-type]
    if mg is None:
        return "none"
    return f"≥ {mg}" if mg == max_delay else str(mg)


# --------------------------------------------------------------------------------------------------------------
# 1. The three placements
# --------------------------------------------------------------------------------------------------------------

def placements_table(m: Model, H: np.ndarray, xd: np.ndarray, csv_rows: list[list[Any]]) -> list[str]:
    md = ["## Where the delay sits: the three placements", "",
          "| option | name | what it models |", "|---|---|---|"]
    for opt, name, what in PLACEMENTS:
        md.append(f"| `{opt}` | {name} | {what} |")
    md += ["", f"The three Section 4.2 designs under each placement, d = 1 and 2 samples ({len(xd) - 1} samples, "
           "zero initial states, thesis xd): ρ of the loop (`obdsmc.stability`) and the simulated run.", "",
           "| design | placement | d | ρ | run | ISE |", "|---|---|---:|---:|---|---:|"]
    for ds in section_4_2_designs(m):
        c = ctl.Controller(m, ds.G, H, ds.K, 1.0)
        for opt, name, _ in PLACEMENTS:
            for dl in (1, 2):
                r = an.stability(c, **_at(opt, dl)).rho
                tr = ctl.simulate(c, xd, **_at(opt, dl))
                md.append(f"| {ds.label} | {name} | {dl} | {r:.4f} | {_status(tr)} | {_g(_ise(tr))} |")
                csv_rows.append(["placement", ds.key, opt, dl, "", f"{r:.10g}", _ise(tr), tr.diverged])

    rho = {(ds.key, opt): an.stability(ctl.Controller(m, ds.G, H, ds.K, 1.0), **_at(opt, 1)).rho
           for ds in section_4_2_designs(m) for opt, _, _ in PLACEMENTS}

    def spectrum(c: ctl.Controller, **kw: Any) -> np.ndarray:
        ev = an.stability(c, **kw).eigenvalues
        return ev[np.abs(ev) > 1e-6]  # the delay lines' zero eigenvalues differ in number

    def same_spectrum(a: np.ndarray, b: np.ndarray) -> bool:
        return len(a) == len(b) and all(np.min(np.abs(b - z)) < 1e-6 * max(1.0, abs(z)) for z in a)

    same = all(same_spectrum(spectrum(c, observer_delay=dl), spectrum(c, computation_delay=dl))
               for c in (ctl.Controller(m, ds.G, H, ds.K, 1.0) for ds in section_4_2_designs(m)) for dl in (1, 2))
    md += ["", "- On this exact model, late observer data and a seen input delay of the same d give the same loop "
           "spectrum for every design and d of the table" if same else
           "- Late observer data and a seen input delay of the same d give different loop spectra here"]
    if same:
        md[-1] += (" (in both, the estimation error obeys the observer alone and the estimate obeys "
                   "x̂(k+1) = A x̂(k) + B u(k − d)); the simulated runs still differ (the table).")
    for opt, name, _ in PLACEMENTS:
        pat = rho[("manual", opt)] > 1 > max(rho[("lq_identity", opt)], rho[("lq_diag", opt)])
        md.append("")
        md.append(f"- {name} (`{opt}`), one sample: manual ρ = {rho[('manual', opt)]:.4f}, Q = I ρ = "
                  f"{rho[('lq_identity', opt)]:.4f}, diag(7000, 250, 1, 1) ρ = {rho[('lq_diag', opt)]:.4f}: "
                  + ("the thesis's pattern (manual unstable, both LQ designs stable)." if pat else
                     "not the thesis's pattern."))
    return md


# --------------------------------------------------------------------------------------------------------------
# 2. Compensating a known plant-input delay
# --------------------------------------------------------------------------------------------------------------

def _compensated(m: Model, ds: BeamDesign, dl: int) -> ctl.Controller:
    if ds.Q is not None:
        return input_delay_design(m, dl, Q=list(ds.Q), observer_poles=BEAM_OBSERVER_POLES, K=ds.K)
    return input_delay_design(m, dl, poles=list(ds.poles or ()), observer_poles=BEAM_OBSERVER_POLES, K=ds.K)


def compensation_study(m: Model, H: np.ndarray, xd: np.ndarray, csv_rows: list[list[Any]]
                       ) -> tuple[list[str], dict[str, Any]]:
    x0 = np.array([X0_ERROR, 0, 0, 0])
    data: dict[str, Any] = {"delays": DELAYS, "rho": {}, "ise": {}}
    md = ["## Designs that see a plant-input delay", "",
          "Each thesis design redone on the model augmented with the delay line, `x_a = [x; u(k−d) … u(k−1)]` "
          "(`obdsmc.input_delay_design`): the same weights (Q, extended by 1 on each delay-line state) or the same "
          "poles (extended by d poles at 0), the 4.2.1 observer poles plus d poles at 0. It runs against the "
          "4-state beam with `input_delay = d`: the augmented model is exactly the delayed plant. Its desired "
          "states are the thesis's xd d samples late (`obdsmc.delayed_xd`): no causal loop can do better. "
          f"Runs of {STEPS} samples start with {X0_ERROR * 100:g} cm of position error the observer does not know "
          "(x0 = [0.05, 0, 0, 0], x̂0 = 0). ISE is Σ (y − r_d)² with r_d(k) = C xd(k − d) for every design (the "
          "delayed desired output); effort is Σ u². A run is bounded when its states stay below the divergence "
          "bound (1e6): bounded is not the same as small (see the ISE).", "",
          "| d | design | uncompensated ρ (unseen / seen) | runs (unseen / seen) | compensated ρ | compensated run | "
          "ISE unseen / seen / compensated | effort unseen / seen / compensated |",
          "|---:|---|---|---|---:|---|---|---|"]
    fails: dict[str, list[int]] = {}  # "<design> unseen" / "<design> seen": the unstable d
    for ds in section_4_2_designs(m):
        c = ctl.Controller(m, ds.G, H, ds.K, 1.0)
        rows_rho: list[tuple[float, float, float]] = []
        rows_ise: list[tuple[float, float, float]] = []
        for dl in DELAYS:
            r_d = np.concatenate([np.zeros(dl), xd[:len(xd) - dl] @ m.C])
            ru = an.stability(c, input_delay=dl).rho
            rs = an.stability(c, computation_delay=dl).rho
            tu = ctl.simulate(c, xd, input_delay=dl, x0=x0)
            ts = ctl.simulate(c, xd, computation_delay=dl, x0=x0)
            cc = _compensated(m, ds, dl)
            rc = an.stability(cc, plant=m, input_delay=dl).rho
            tc = ctl.simulate(cc, delayed_xd(m, xd, dl), plant=m, input_delay=dl, x0=x0)
            ise = (_ise(tu, r_d), _ise(ts, r_d), _ise(tc, r_d))
            eff = tuple(float(np.sum(t.u**2)) if not t.diverged else float("inf") for t in (tu, ts, tc))
            rows_rho.append((ru, rs, rc))
            rows_ise.append(ise)
            md.append(f"| {dl} | {ds.label} | {ru:.4f} / {rs:.4f} | {_status(tu)} / {_status(ts)} | {rc:.4f} | "
                      f"{_status(tc)} | {' / '.join(_g(x) for x in ise)} | {' / '.join(_g(x) for x in eff)} |")
            csv_rows.append(["compensation", ds.key, "input_delay", dl, "unseen", f"{ru:.10g}", ise[0], tu.diverged])
            csv_rows.append(["compensation", ds.key, "computation_delay", dl, "seen", f"{rs:.10g}", ise[1],
                             ts.diverged])
            csv_rows.append(["compensation", ds.key, "input_delay", dl, "compensated", f"{rc:.10g}", ise[2],
                             tc.diverged])
        data["rho"][ds.key] = np.array(rows_rho)
        data["ise"][ds.key] = np.array(rows_ise)
        for j, reading in ((0, "unseen"), (1, "seen")):
            fails[f"{ds.key} {reading}"] = [dl for dl, r in zip(DELAYS, rows_rho) if not r[j] < 1]
    md.append("")
    for ds in section_4_2_designs(m):
        rr, ii = data["rho"][ds.key], data["ise"][ds.key]
        comp_ok = bool(np.all(rr[:, 2] < 1) and np.all(np.isfinite(ii[:, 2])))
        def first(reading: str) -> str:
            bad = fails[f"{ds.key} {reading}"]
            if not bad:
                return "stable for every d here"
            again = [dl for dl in DELAYS if dl > bad[0] and dl not in bad]
            if again:
                return f"unstable (ρ ≥ 1) from d = {bad[0]}, but stable again at d = {', '.join(map(str, again))}"
            return f"unstable (ρ ≥ 1) for every d = {bad[0]} … {DELAYS[-1]}"

        unc = f"with the delay unseen {first('unseen')}, seen {first('seen')}"
        md.append(f"- {ds.label}: uncompensated, {unc}; compensated, "
                  + (f"ρ < 1 (largest {rr[:, 2].max():.4f}) and the run bounded for every d = 1 … {DELAYS[-1]}"
                     if comp_ok else "not stable for every d")
                  + f"; at d = 1 its ISE is {_g(ii[0, 2])} against {_g(ii[0, 0])} (unseen) / {_g(ii[0, 1])} (seen).")
    dom = np.array([data["rho"][k][:, 2] for k in data["rho"]])
    slow = abs(BEAM_OBSERVER_POLES[0])
    md.append(f"- The compensated loops' ρ is {dom.min():.4f} … {dom.max():.4f}"
              + (f": every one equals the modulus of the 4.2.1 observer's slow pair, abs(0.744 ± 0.667i) = "
                 f"{slow:.4f} (to 1e-6; see the observer section below)." if np.all(np.abs(dom - slow) < 1e-6)
                 else "."))
    # design delay ≠ true delay
    md += ["", "### When the delay assumed by the design is wrong by one sample", "",
           "ρ of the compensated design for d samples run against a plant whose true input delay is d − 1, d, d + 1 "
           "(`obdsmc.stability(ctl, plant=beam, input_delay=true)`):", "",
           "| design | d | true d − 1 | true d | true d + 1 |", "|---|---:|---:|---:|---:|"]
    worst: dict[str, float] = {}
    mism: dict[str, tuple[int, int]] = {}
    for ds in section_4_2_designs(m):
        lo_ok = hi_ok = 0
        for dl in MISMATCH_DELAYS:
            cc = _compensated(m, ds, dl)
            vals = [an.stability(cc, plant=m, input_delay=t).rho for t in (dl - 1, dl, dl + 1)]
            md.append(f"| {ds.label} | {dl} | {vals[0]:.4f} | {vals[1]:.4f} | {vals[2]:.4f} |")
            worst[ds.key] = max(worst.get(ds.key, 0.0), vals[0], vals[2])
            lo_ok += vals[0] < 1
            hi_ok += vals[2] < 1
            csv_rows.append(["mismatch", ds.key, "input_delay", dl, "true d-1, d, d+1",
                             " ".join(f"{x:.10g}" for x in vals), "", ""])
        mism[ds.key] = (lo_ok, hi_ok)
    md.append("")
    for ds in section_4_2_designs(m):
        lo_ok, hi_ok = mism[ds.key]
        md.append(f"- {ds.label}: a true delay one sample shorter than designed keeps ρ < 1 for {lo_ok} of the "
                  f"{len(MISMATCH_DELAYS)} designed delays, one sample longer for {hi_ok}; the largest ρ off by one "
                  f"sample is {worst[ds.key]:.4f}.")
    # observer-input delay: the predictor
    md += ["", "### Late observer data: the predicting observer", "",
           "Delay margin (largest d with ρ < 1 for every delay 0 … d, scanned to 10) under late observer data, "
           "without and with `predictor=True` (the late estimate propagated d samples with the inputs already "
           "computed):", "", "| design | margin | margin with the predictor | ρ at d = 5 with the predictor |",
           "|---|---:|---:|---:|"]
    for ds in section_4_2_designs(m):
        c = ctl.Controller(m, ds.G, H, ds.K, 1.0)
        md.append(f"| {ds.label} | {_margin(c, 'observer')} | {_margin(c, 'observer', predictor=True)} | "
                  f"{an.stability(c, observer_delay=5, predictor=True).rho:.4f} |")
    return md, data


# --------------------------------------------------------------------------------------------------------------
# 3. The observer as a design variable
# --------------------------------------------------------------------------------------------------------------

def _observer_poles(radius: float | None) -> list[complex]:
    if radius is None:
        return list(BEAM_OBSERVER_POLES)
    return [min(radius, abs(z)) * z / abs(z) for z in BEAM_OBSERVER_POLES]


def observer_study(m: Model, xd: np.ndarray, csv_rows: list[list[Any]]) -> tuple[list[str], dict[str, Any]]:
    x0 = np.array([X0_ERROR, 0, 0, 0])
    md = ["## The observer as a design variable", "",
          "Every observer pole of modulus above r moved to modulus r at its angle (the first row is the 4.2.1 "
          "observer, "
          "|λ| = 0.9992, 0.9851). For each design: ρ without delay, the delay margins of the three placements "
          f"(scanned to 10), and the ISE of a {STEPS}-sample run with {X0_ERROR * 100:g} cm of unknown initial "
          "position, without delay. Then the joint search `robust_with_observers`: for each observer of the table "
          "and two real sets, the `robust_lqsmc` surface search (300 samples × 3 rounds, seed 1) for the smallest "
          "ρ under each delay.", "",
          "| observer | design | ρ (no delay) | margin late / unseen / seen | ISE, 5 cm error |",
          "|---|---|---:|---|---:|"]
    data: dict[str, Any] = {"radii": [], "ise": {}, "rho": {}}
    for radius in OBSERVER_RADII:
        poles = _observer_poles(radius)
        H = observer_gain(m.A, m.C, poles)
        label = "thesis (0.9992, 0.9851)" if radius is None else f"r = {radius:g}"
        rr = 0.9992 if radius is None else radius
        data["radii"].append(rr)
        for ds in section_4_2_designs(m):
            c = ctl.Controller(m, ds.G, H, ds.K, 1.0)
            rho = an.stability(c).rho
            margins = " / ".join(_margin(c, k) for k in ("observer", "input", "computation"))
            ise = _ise(ctl.simulate(c, xd, x0=x0))
            data["ise"].setdefault(ds.key, []).append(ise)
            data["rho"].setdefault(ds.key, []).append(rho)
            md.append(f"| {label} | {ds.label} | {rho:.4f} | {margins} | {_g(ise)} |")
            csv_rows.append(["observer", ds.key, "", "", label, f"{rho:.10g}", ise, ""])
    joint_sets = [(("thesis" if r is None else f"r = {r:g}"), _observer_poles(r)) for r in OBSERVER_RADII]
    joint_sets += [("real [0.9, 0.92, 0.94, 0.96]", [0.9, 0.92, 0.94, 0.96]),
                   ("real [0.5, 0.6, 0.7, 0.8]", [0.5, 0.6, 0.7, 0.8])]
    cases = [("observer_delay", 2), ("observer_delay", 3), ("input_delay", 3), ("computation_delay", 3)]
    names = {opt: name for opt, name, _ in PLACEMENTS}
    md += ["", "| observer | " + " | ".join(f"best ρ, {dl} samples {names[opt]}" for opt, dl in cases) + " |",
           "|---|" + "---:|" * len(cases)]
    best_rho = np.zeros((len(joint_sets), len(cases)))
    for j, (opt, dl) in enumerate(cases):
        _, _, every = robust_with_observers(m, [p for _, p in joint_sets],
                                            search=dict(samples=300, rounds=3, seed=1, **_at(opt, dl)))
        best_rho[:, j] = [r.rho for r in every]
    for i, (label, _) in enumerate(joint_sets):
        md.append(f"| {label} | " + " | ".join(f"{x:.4f}" for x in best_rho[i]) + " |")
        for j, (opt, dl) in enumerate(cases):
            csv_rows.append(["joint_search", "robust_lqsmc", opt, dl, label, f"{best_rho[i, j]:.10g}", "", ""])
    joint = [(label, best_rho[i]) for i, (label, _) in enumerate(joint_sets)]
    md.append("")
    th = {ds.key: (data["rho"][ds.key][0], data["ise"][ds.key][0]) for ds in section_4_2_designs(m)}
    best_i = {ds.key: int(np.argmin(data["ise"][ds.key])) for ds in section_4_2_designs(m)}
    for ds in section_4_2_designs(m):
        i = best_i[ds.key]
        rho_best = float(np.min(data["rho"][ds.key]))
        if i == 0:
            ise_text = "no faster observer of the table lowers it"
        else:
            ise_text = (f"the smallest in the table is {_g(data['ise'][ds.key][i])} (r = {OBSERVER_RADII[i]:g}), "
                        f"{th[ds.key][1] / data['ise'][ds.key][i]:.3g} times less")
        slow_pair = " (the observer's slow pair)" if abs(th[ds.key][0] - abs(BEAM_OBSERVER_POLES[0])) < 1e-6 else ""
        md.append(f"- {ds.label}: with the thesis's observer ρ = {th[ds.key][0]:.4f}{slow_pair}, "
                  f"down to {rho_best:.4f} with a faster one; the 5 cm run's ISE is {_g(th[ds.key][1])} with the "
                  f"thesis's observer and {ise_text}.")
    for j, (opt, dl) in enumerate(cases):
        col = best_rho[:, j]
        stable = [lab for lab, row in joint if row[j] < 1]
        spread = float(col.max() - col.min())
        md.append(f"- {dl} samples of {names[opt]}: the joint search (observer × surface) finds a stable loop "
                  f"for {'; '.join(stable) if stable else 'no observer of the table'}; best ρ {col.min():.4f} "
                  f"(thesis's observer: {col[0]:.4f})"
                  + (f"; it does not depend on the observer (spread {spread:.1e}): on this exact model the loop's "
                     "spectrum is eig(A − HC) and that of the estimate's own delayed loop, which H does not enter; "
                     "a better observer cannot help there, the predictor or a design that sees the delay can (above)."
                     if spread < 1e-6 else "."))
    data["joint"] = joint
    return md, data


# --------------------------------------------------------------------------------------------------------------
# 4. The assumptions of the Chapter 4 results (appended to results.md)
# --------------------------------------------------------------------------------------------------------------

def _rank(values: dict[str, float]) -> str:
    """``a < b < c`` over the finite values, then the diverged ones named as such."""
    finite = sorted((k for k in values if np.isfinite(values[k])), key=lambda k: values[k])
    out = " < ".join(finite) if finite else "none bounded"
    diverged = [k for k in values if not np.isfinite(values[k])]
    return out + (f" (diverged: {', '.join(diverged)})" if diverged else "")


def initial_error_table(m: Model, H: np.ndarray, xd: np.ndarray, csv_rows: list[list[Any]]) -> list[str]:
    x0 = np.array([X0_ERROR, 0, 0, 0])
    md = ["### An initial estimation error", "",
          "Every Chapter 4 run starts with plant, estimate and desired state at zero on an exact model, so without "
          "delay s ≡ 0 and the surface plays no role: \"all designs track to round-off\" holds by construction. "
          f"Here the plant starts {X0_ERROR * 100:g} cm from the observer's estimate (x0 = [0.05, 0, 0, 0], "
          f"x̂0 = 0; {STEPS} samples, thesis xd).", "",
          "| design | ISE no delay | ISE one sample late observer data | ISE one sample unseen input delay | "
          "ISE one sample seen input delay |", "|---|---:|---:|---:|---:|"]
    ises: dict[str, dict[str, float]] = {}
    for ds in section_4_2_designs(m):
        c = ctl.Controller(m, ds.G, H, ds.K, 1.0)
        row = {"none": _ise(ctl.simulate(c, xd, x0=x0))}
        for opt, _, _ in PLACEMENTS:
            row[opt] = _ise(ctl.simulate(c, xd, x0=x0, **_at(opt, 1)))
        ises[ds.key] = row
        md.append(f"| {ds.label} | {_g(row['none'])} | {_g(row['observer_delay'])} | {_g(row['input_delay'])} | "
                  f"{_g(row['computation_delay'])} |")
        csv_rows.append(["initial_error", ds.key, "", "", "", "", row["none"], ""])
    zero = {ds.key: _ise(ctl.simulate(ctl.Controller(m, ds.G, H, ds.K, 1.0), xd)) for ds in section_4_2_designs(m)}
    md += ["", f"- Without the error the no-delay ISE of every design is at most {max(zero.values()):.2g} "
           "(round-off); with it the designs rank (smallest ISE first) "
           + _rank({k: v["none"] for k, v in ises.items()}) + " without delay, and "
           + "; ".join(f"{_rank({k: v[opt] for k, v in ises.items()})} with one sample of {name}"
                       for opt, name, _ in PLACEMENTS) + "."]
    return md


def manual_poles_table(m: Model, H: np.ndarray, csv_rows: list[list[Any]]) -> list[str]:
    md = ["### Which manual poles", "",
          "\"LQ designs are more robust to delay than the manual design\" compares against one pole set. ρ with one "
          "sample of each placement and the delay margins (scanned to 10) over several manual sets (K = 0.3) and "
          "the LQ designs (K = 0.25):", "",
          "| design | ρ (d = 1) late / unseen / seen | margin late / unseen / seen |", "|---|---|---|"]
    margins: dict[str, list[str]] = {}
    rows: list[tuple[str, ctl.Controller]] = []
    for p in MANUAL_POLES:
        rows.append((f"manual {list(p)}", ctl.Controller(m, d.place_g(m.A, m.B, list(p)), H, 0.3, 1.0)))
    for ds in section_4_2_designs(m)[1:]:
        rows.append((ds.label, ctl.Controller(m, ds.G, H, ds.K, 1.0)))
    for label, c in rows:
        rhos = [an.stability(c, **_at(opt, 1)).rho for opt, _, _ in PLACEMENTS]
        mg = [_margin(c, KINDS[opt]) for opt, _, _ in PLACEMENTS]
        margins[label] = mg
        md.append(f"| {label} | {' / '.join(f'{r:.4f}' for r in rhos)} | {' / '.join(mg)} |")
        csv_rows.append(["manual_poles", label, "", 1, " ".join(mg), " ".join(f"{r:.10g}" for r in rhos), "", ""])

    def num(s: str) -> int:
        return -1 if s == "none" else int(s.replace("≥ ", ""))

    lq_late = min(num(margins[ds.label][0]) for ds in section_4_2_designs(m)[1:])
    holding = [lab for lab in margins if lab.startswith("manual") and num(margins[lab][0]) >= max(lq_late, 1)]
    unseen_any = [lab for lab in margins if num(margins[lab][1]) >= 1]
    md += ["", f"- The thesis's manual set [0.5, 0.6, 0.7] has late-observer-data margin "
           f"{margins['manual [0.5, 0.6, 0.7]'][0]}; the LQ designs at least {lq_late}. Manual sets that hold as much "
           f"late observer data as the LQ designs: {', '.join(holding) if holding else 'none'}. So the thesis's "
           "conclusion holds for its manual poles"
           + (", not for manual design as such: slower real poles match or exceed the LQ designs' margin."
              if holding else " and for every manual set of the table.")
           + " Under an unseen input delay "
           + (f"only {', '.join(unseen_any)} hold(s) one sample." if unseen_any else
              "no design of the table holds one sample.")]
    return md


def _vibration_class(env: list[float], tr: ctl.Trajectory) -> tuple[str, str]:
    """What the residual vibration does over the run: ``(class, words)``, the class one of ``"grows"``,
    ``"decays"``, ``"settles"``. The trend is the per-second factor of a log-linear fit of the envelope over the
    last quarter of the run (as ``results.md``'s Section 4.3.4 table); an envelope at round-off has decayed."""
    if tr.diverged:
        return "grows", f"grows until the run diverges (step {tr.diverged_at})"
    if env[-1] < 1e-12 * max(env):
        return "decays", f"decays to round-off (envelope {env[-1]:.3g} in the last second)"
    q = np.array(env[3 * len(env) // 4:])
    q = q[q > 0]
    g = float(np.exp(np.polyfit(np.arange(q.size), np.log(q), 1)[0]))
    if g > 1.01:
        return "grows", f"grows (×{g:.4g} per second at the end; envelope {env[-1]:.3g} in the last second)"
    if g < 0.99:
        return "decays", f"decays (×{g:.4g} per second at the end; envelope {env[-1]:.3g} in the last second)"
    return "settles", f"settles at an envelope of {env[-1]:.3g} (×{g:.4g} per second at the end)"


def printed_phi_table(csv_rows: list[list[Any]], steps: int = 5000) -> list[str]:
    c = section_4_3_controller()
    xd = xd_lqr(c.model, steps)
    plants = [("printed, Φ[1,3] = 0.00005 (as OCR'd)", models.flexible_beam(printed=True)),
              ("printed, Φ[1,3] = 0.0005 (four decimals)",
               models.flexible_beam(printed=True, reading="four-decimals")),
              ("exact c2d (Φ[1,3] = 0.00046)", models.flexible_beam())]
    md = ["### The two readings of the printed Φ[1,3]", "",
          "Φ[1,3] is printed 0.00005, the only entry with five decimals; with four decimals like every other entry "
          "the exact 0.00046 prints as 0.0005, so the OCR probably inserted a zero (`flexible_beam(printed=True, "
          "reading=\"four-decimals\")`). The Section 4.3 "
          f"residual-vibration study on both readings and on the exact matrices ({steps} samples; envelope = max "
          "abs(e) over one second; modulus = abs(λ) of the loop eigenvalue nearest 5.8 Hz inside the boundary "
          "layer):", "",
          "| plant | delay | envelope 5th s | envelope last s | run | resonant modulus |",
          "|---|---:|---:|---:|---|---:|"]
    res: dict[tuple[str, int], tuple[str, str]] = {}
    per = int(round(1 / c.model.Ts))
    for label, p in plants:
        for dl in (0, 1):
            tr = ctl.simulate(c, xd, plant=p, observer_delay=dl)
            e = np.abs(tr.y - tr.y_desired)
            nwin = len(e) // per
            env = [float(e[j * per:(j + 1) * per].max()) for j in range(nwin)]
            mod = abs(resonant(an.loop_matrix(c, plant=p, observer_delay=dl).matrix, c.model.Ts,
                                models.BEAM_PARAMETERS["f_rp"]))
            res[(label, dl)] = _vibration_class(env, tr)
            md.append(f"| {label} | {dl} | {env[4]:.3g} | {env[-1]:.3g} | {_status(tr)} | {mod:.5f} |")
            csv_rows.append(["printed_phi", label, "observer_delay", dl, "", f"{mod:.10g}", env[-1], tr.diverged])
    md.append("")
    for dl in (0, 1):
        a, b, x = (res[(lab, dl)] for lab, _ in plants)
        if a[0] == b[0]:
            verdict = (f"the conclusion (the vibration {a[0]}) does not depend on the reading"
                       + (", and the exact matrices agree" if x[0] == a[0] else
                          f" (on the exact matrices it {x[0]} instead)")
                       + ("; only how soon the run leaves the divergence bound differs" if "diverges" in a[1] + b[1]
                          and a[1] != b[1] else ""))
        else:
            verdict = "the conclusion depends on the reading"
        md.append(f"- {'No delay' if dl == 0 else 'One sample of late observer data'}: with 0.00005 the vibration "
                  f"{a[1]}, with 0.0005 it {b[1]}, on the exact matrices it {x[1]}; {verdict}.")
    return md


def damped_xd_table(m: Model, H: np.ndarray, csv_rows: list[list[Any]]) -> list[str]:
    base = xd_lqr(m, STEPS)
    damped = xd_lq(m, STEPS, np.diag([0.0, 0, 1, 1]))
    md = ["### The Xd-generator and the flexible mode", "",
          "The thesis's Xd-generator (`xd_lqr`) weights only the output, so the desired trajectory keeps the "
          f"flexible mode ringing (modal states up to {np.abs(base[:, 2:]).max():.3g}, still "
          f"{np.abs(base[STEPS // 2:, 2:]).max():.3g} after {STEPS // 2 * m.Ts:g} s). `xd_lq(beam, N, "
          "diag(0, 0, 1, 1))` also weights the modal states (same 1 s settling): modal states up to "
          f"{np.abs(damped[:, 2:]).max():.3g}, {np.abs(damped[STEPS // 2:, 2:]).max():.2g} after "
          f"{STEPS // 2 * m.Ts:g} s. ISE of the three designs with 1 and 2 samples of each placement, from zero "
          f"initial states and with {X0_ERROR * 100:g} cm of unknown initial position, {STEPS} samples, with each "
          "generator:", "",
          "| placement | d | initial error | generator | manual | Q = I | diag(7000, 250, 1, 1) | ranking |",
          "|---|---:|---|---|---:|---:|---:|---|"]
    moved, cases = [], 0
    for opt, name, _ in PLACEMENTS:
        for dl in (1, 2):
            for x0, x0_text in ((None, "none"), ([X0_ERROR, 0.0, 0.0, 0.0], f"{X0_ERROR * 100:g} cm")):
                ranks = []
                for gname, xd in (("xd_lqr (thesis)", base), ("xd_lq, modal states weighted", damped)):
                    vals = {ds.key: _ise(ctl.simulate(ctl.Controller(m, ds.G, H, ds.K, 1.0), xd, x0=x0,
                                                      **_at(opt, dl))) for ds in section_4_2_designs(m)}
                    rk = _rank(vals)
                    ranks.append(rk)
                    md.append(f"| {name} | {dl} | {x0_text} | {gname} | {_g(vals['manual'])} | "
                              f"{_g(vals['lq_identity'])} | {_g(vals['lq_diag'])} | {rk} |")
                    csv_rows.append(["xd_generator", gname, opt, dl, f"{x0_text}: {rk}", "",
                                     " ".join(repr(v) for v in vals.values()), ""])
                cases += 1
                if ranks[0] != ranks[1]:
                    moved.append(f"{dl} sample(s) of {name}, initial error {x0_text}")
    md += ["", f"- The ranking moves in {len(moved)} of the {cases} cases"
           + (": " + "; ".join(moved) if moved else "")
           + ". Every other table of `results.md`, `analysis.md`, `sweep.md` and `delay.md` uses the thesis's "
           "`xd_lqr` (the compensated designs of `delay.md` it d samples late, `delayed_xd`)."]
    return md


# --------------------------------------------------------------------------------------------------------------
# Figures and the entry point
# --------------------------------------------------------------------------------------------------------------

def _figure_design(data: dict[str, Any]) -> Figure:
    fig = plots.figure(figsize=(12, 4.5), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    dl = np.array(data["delays"])
    colors = {"manual": "tab:red", "lq_identity": "tab:blue", "lq_diag": "tab:green"}
    for key, rr in data["rho"].items():
        ax1.plot(dl, rr[:, 0], "--x", color=colors[key], ms=4, label=f"{key}, unseen")
        ax1.plot(dl, rr[:, 1], ":+", color=colors[key], ms=5, label=f"{key}, seen")
        ax1.plot(dl, rr[:, 2], "-o", color=colors[key], ms=3, label=f"{key}, compensated")
        ii = data["ise"][key]
        for j, ls in ((0, "--x"), (1, ":+"), (2, "-o")):
            y = np.where(np.isfinite(ii[:, j]), ii[:, j], np.nan)
            ax2.semilogy(dl, y, ls, color=colors[key], ms=3)
    ax1.axhline(1.0, color="gray", lw=0.8)
    ax1.set_xlabel("plant-input delay d (samples)")
    ax1.set_ylabel("ρ of the loop")
    ax1.legend(fontsize=7, ncol=3)
    ax2.set_xlabel("plant-input delay d (samples)")
    ax2.set_ylabel("ISE vs C xd(k − d), 5 cm initial error (missing: diverged)")
    for ax in (ax1, ax2):
        ax.grid(which="both", alpha=0.3)
    fig.suptitle("Thesis designs with an unseen / seen plant-input delay, and the same designs on the augmented model")
    return fig


def _figure_observer(data: dict[str, Any]) -> Figure:
    fig = plots.figure(figsize=(7, 4.5), layout="constrained")
    ax = fig.subplots()
    for key, vals in data["ise"].items():
        ax.semilogy(data["radii"], vals, "-o", label=key)
    ax.invert_xaxis()
    ax.set_xlabel("observer pole modulus (first point: the thesis's observer)")
    ax.set_ylabel("ISE, 5 cm unknown initial position, no delay")
    ax.grid(which="both", alpha=0.3)
    ax.legend()
    return fig


CSV_COLUMNS = ("study", "design", "placement", "delay", "variant", "rho", "ise", "diverged")


def reproduce_delay(out: Path, *, echo: Callable[[str], object] = print) -> list[Path]:
    """Write ``delay.md``, ``delay.csv``, ``fig_delay_design.png``, ``fig_observer_cost.png`` to ``out`` and append
    the assumptions section to ``out/results.md`` (created if missing); return the files written (not
    ``results.md``, which :func:`obdsmc.reproduce.reproduce` lists)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    m, H = beam_with_observer()
    xd = xd_lqr(m, STEPS)
    csv_rows: list[list[Any]] = []
    md = ["# Delay: where it sits, designs that see it, and the observer (beyond the thesis)", "",
          __doc__.split("\n\n")[1].replace("\n", " ") if __doc__ else "", ""]
    md += placements_table(m, H, xd, csv_rows) + [""]
    comp_md, comp = compensation_study(m, H, xd, csv_rows)
    md += comp_md + [""]
    obs_md, obs = observer_study(m, xd, csv_rows)
    md += obs_md
    written = [write_lines(out / "delay.md", md)]
    assumptions = ["", "## What the Chapter 4 results assume", "",
                   "Generated by `obdsmc.reproduce.delay` from the numbers below; `delay.md` has the delay study."]
    assumptions += [""] + initial_error_table(m, H, xd, csv_rows)
    assumptions += [""] + manual_poles_table(m, H, csv_rows)
    assumptions += [""] + printed_phi_table(csv_rows)
    assumptions += [""] + damped_xd_table(m, H, csv_rows)
    p = out / "results.md"  # already listed by obdsmc.reproduce.thesis, which wrote it
    with p.open("a", encoding="utf-8") as f:
        f.write("\n".join(assumptions) + "\n")
    written.append(write_csv(out / "delay.csv", CSV_COLUMNS, csv_rows))
    for name, fig in (("fig_delay_design.png", _figure_design(comp)), ("fig_observer_cost.png",
                                                                       _figure_observer(obs))):
        fig.savefig(out / name, dpi=110)
        written.append(out / name)
    echo("\n".join(md + assumptions))
    return written
