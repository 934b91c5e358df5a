"""The beyond-the-thesis part of ``obdsmc reproduce``: exact stability of the delayed loops of Chapter 4.

Writes ``analysis.md`` and ``analysis.csv`` (``rho`` of the boundary-layer loop matrix for each Chapter 4 design
with 0-3 samples of observer-input and of plant-input delay, the delay margins, the robust designs at two and
three samples), ``fig_rho_heatmap.png`` (``rho`` over two LQ weights, log axes, the thesis's designs marked) and
``fig_robust_delay2.png`` (a simulation of the robust design at the delay where the thesis's designs fail).
Every number in the text is computed here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import numpy as np

from obdsmc import analysis as an
from obdsmc import control as ctl
from obdsmc import design as d
from obdsmc import models
from obdsmc._output import write_csv, write_lines
from obdsmc.references import xd_lqr
from obdsmc.reproduce.beam import beam_with_observer, section_4_2_designs, section_4_3_controller
from obdsmc.system import Model

DELAYS = (0, 1, 2, 3)


def chapter4_designs() -> tuple[list[tuple[str, ctl.Controller, Model]], Model, np.ndarray]:
    """``(name, controller, plant)`` for each Chapter 4 design (beam plants as in Sections 4.2 and 4.3)."""
    beam, H = beam_with_observer()
    names = {"manual": "manual place_g(0.5, 0.6, 0.7), K = 0.3", "lq_identity": "lqsmc Q = I, K = 0.25",
             "lq_diag": "lqsmc Q = diag(7000, 250, 1, 1), K = 0.25"}
    out = [(names[ds.key], ctl.Controller(beam, ds.G, H, ds.K, 1.0), beam) for ds in section_4_2_designs(beam)]
    red_ctl = section_4_3_controller()
    for plant in (beam, models.flexible_beam(printed=True), models.flexible_beam(damping="physical")):
        out.append((f"reduced lqsmc diag(5, 100) on {plant.name}", red_ctl, plant))
    return out, beam, H


def _rho_rows(designs: list[tuple[str, ctl.Controller, Model]]) -> list[Any]:  # a dict per row
    rows = []
    for name, c, plant in designs:
        for kind in ("observer", "input"):
            dm = an.delay_margin(c, plant=plant, kind=kind, max_delay=max(DELAYS) + 7, rho=True)
            assert dm.rho is not None  # the exact scan's rho for every delay
            dom = an.stability(c, plant=plant, observer_delay=int(kind == "observer"), input_delay=int(kind == "input"))
            rows.append(dict(design=name, kind=kind, rho=[float(dm.rho[j]) for j in DELAYS], margin=dm.margin,
                             dominant_at_1=dom.dominant_part))
    return rows


def _heatmaps(path: Path, beam: Model, H: np.ndarray, delays: tuple[int, ...] = (1, 2),
              n_grid: int = 41) -> tuple[np.ndarray, dict[int, Any]]:  # rho arrays
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap, TwoSlopeNorm

    q = np.logspace(-2, 5, n_grid)
    # Stable (rho < 1) in blues, darker the more stable; unstable in yellow to red: no stable point looks like
    # danger, and the two halves of the colour bar meet at rho = 1.
    cmap = ListedColormap(np.vstack([plt.get_cmap("Blues")(np.linspace(0.95, 0.35, 128)),
                                     plt.get_cmap("YlOrRd")(np.linspace(0.15, 0.95, 128))]), name="rho")
    fig, axes = plt.subplots(1, len(delays), figsize=(6.2 * len(delays), 5), constrained_layout=True)
    grids = {}
    for ax, delay in zip(np.atleast_1d(axes), delays):
        rho = np.empty((n_grid, n_grid))
        for i, q2 in enumerate(q):
            for j, q1 in enumerate(q):
                G = d.lqsmc(beam.A, beam.B, np.diag([q1, q2, 1.0, 1.0]))
                rho[i, j] = an.stability(ctl.Controller(beam, G, H, 0.25, 1.0), observer_delay=delay).rho
        grids[delay] = rho
        lo, hi = float(rho.min()), float(rho.max())
        vmin, vmax = min(lo, 0.999), max(hi, 1.001)
        norm = TwoSlopeNorm(vmin=vmin, vcenter=1.0, vmax=vmax)
        mesh = ax.pcolormesh(q, q, rho, cmap=cmap, norm=norm, shading="nearest")
        ax.contour(q, q, rho, levels=[1.0], colors="k", linewidths=1.5)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("Q[0,0] (weight on position error)")
        ax.set_ylabel("Q[1,1] (weight on velocity error)")
        ax.set_title(f"ρ of the boundary-layer loop, {delay}-sample observer delay\n(Q = diag(q₀, q₁, 1, 1), K = 0.25, φ = 1; black: ρ = 1)")
        ax.plot([1], [1], "o", mfc="white", mec="k", ms=9, label="thesis Q = I")
        ax.plot([7000], [250], "s", mfc="white", mec="k", ms=9, label="thesis Q = diag(7000, 250, 1, 1)")
        ax.legend(loc="lower left", fontsize=8)
        cb = fig.colorbar(mesh, ax=ax, label="spectral radius ρ")
        # Ticks on both halves (the stable one spans only ~1e-3 of ρ, so it gets its own).
        cb.set_ticks(np.concatenate([np.linspace(vmin, 1.0, 3)[:-1], np.linspace(1.0, vmax, 4)]).tolist())
        cb.ax.set_yticklabels([f"{x:.4f}" for x in cb.get_ticks()])
        cb.ax.text(-0.6, 0.25, "stable", rotation=90, va="center", ha="center", transform=cb.ax.transAxes,
                   fontsize=8)
        cb.ax.text(-0.6, 0.75, "unstable", rotation=90, va="center", ha="center", transform=cb.ax.transAxes,
                   fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return q, grids


def reproduce_analysis(out: Path, *, echo: Callable[[str], object] = print) -> list[Path]:
    """Write the analysis tables and figures to ``out``; return the files written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    designs, beam, H = chapter4_designs()
    rows = _rho_rows(designs)
    xd = xd_lqr(beam, 250)
    robust = {}
    for delay in (2, 3):
        robust[("lqsmc", delay)] = an.robust_lqsmc(beam, H, observer_delay=delay, xd=xd, samples=600, rounds=4, seed=1)
        robust[("place_g", delay)] = an.robust_place_g(beam, H, observer_delay=delay, xd=xd, samples=600, rounds=4,
                                                       seed=1)
    written = []
    md = ["# Exact local stability of the Chapter 4 loops (beyond the thesis)", "",
          "ρ is the spectral radius of the boundary-layer loop matrix (plant, observer, delay lines, linear sliding "
          "law; see `obdsmc.loop_matrix`). The loop is locally stable exactly when ρ < 1. The margin is the largest "
          "delay with every smaller one stable.", "",
          "| design | delay at | ρ, 0 | ρ, 1 | ρ, 2 | ρ, 3 | margin | dominant mode at 1 sample |",
          "|---|---|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        rho = " | ".join(f"{x:.4f}" for x in r["rho"])
        margin = "unstable without delay" if r["margin"] is None else str(r["margin"])
        where = "observer input" if r["kind"] == "observer" else "plant input"
        md.append(f"| {r['design']} | {where} | {rho} | {margin} | {r['dominant_at_1']} |")
    obs_mod = float(np.max(np.abs(np.linalg.eigvals(beam.A - np.outer(H, beam.C)))))
    md += ["", f"The beam observer's slowest eigenvalues have modulus {obs_mod:.4f}; no surface moves them, so it is "
           "the floor of ρ for every full-model design.", "",
           "## Robust designs (seeded search minimising ρ of the delayed loop; ties broken by the ISE of a step)", "",
           "| family | observer delay | ρ | stable | ISE of the step | parameters (log10 Q_ii or poles, then γ) |",
           "|---|---:|---:|---|---:|---|"]
    for (fam, delay), r in robust.items():
        md.append(f"| {fam} | {delay} | {r.rho:.4f} | {'yes' if r.stable else 'no stable design found in the searched box'} | "
                  f"{r.cost:.3g} | {', '.join(f'{p:.2f}' for p in r.params)} |")
    table = [[r["design"], r["kind"], *[f"{x:.10g}" for x in r["rho"]], "" if r["margin"] is None else r["margin"],
              r["dominant_at_1"]] for r in rows]
    table += [[f"robust {fam} at observer delay {delay}", "observer", "", "", "", "", "", ""] for fam, delay in robust]
    written.append(write_csv(out / "analysis.csv",
                             ["design", "delay_kind", *[f"rho_{j}" for j in DELAYS], "margin", "dominant_at_1"], table))
    # The robust design at two samples, where the thesis's designs fail.
    r2 = robust[("lqsmc", 2)]
    tr = ctl.simulate(r2.controller, xd, observer_delay=2)
    e = tr.y - tr.y_desired
    md += ["", f"Simulated at 2 samples of observer delay, the robust lqsmc design "
           f"{'diverges at sample ' + str(tr.diverged_at) if tr.diverged else 'stays bounded'}: ISE {np.sum(e**2):.3g}, "
           f"max |e| {np.max(np.abs(e)):.3g}, max |u| {np.max(np.abs(tr.u)):.3g} (fig_robust_delay2.png)."]
    for name, c, plant in designs[1:3]:
        t2 = ctl.simulate(c, xd, observer_delay=2)
        e2 = t2.y - t2.y_desired
        state = (f"diverges at sample {t2.diverged_at}" if t2.diverged else
                 "is locally unstable (ρ > 1) but stays below the divergence bound over the 250 samples")
        md.append(f"The thesis's {name} at 2 samples {state}: ISE {np.sum(e2**2):.3g}, max |e| "
                  f"{np.max(np.abs(e2)):.3g}, max |u| {np.max(np.abs(t2.u)):.3g}.")
    fig = tr.plot(title="Robust lqsmc design, 2-sample observer delay")
    path = out / "fig_robust_delay2.png"
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    written.append(path)
    path = out / "fig_rho_heatmap.png"
    q, grids = _heatmaps(path, beam, H)
    written.append(path)
    for delay, rho in grids.items():
        frac = float(np.mean(rho < 1.0))
        md.append(f"Heat map, {delay}-sample delay: ρ from {rho.min():.4f} to {rho.max():.4f}; "
                  f"{100 * frac:.0f} % of the (q₀, q₁) grid is stable.")
    written.append(write_lines(out / "analysis.md", md))
    echo("\n".join(md))
    return written
