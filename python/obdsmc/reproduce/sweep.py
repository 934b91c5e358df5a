"""The sweep part of ``obdsmc reproduce``: the Section 4.2.4 LQ weights tried exhaustively, by simulation.

The thesis tunes ``Q = diag(q0, q1, 1, 1)`` by hand and reports ``diag(7000, 250, 1, 1)``. Here every pair on a
61 x 61 logarithmic grid (10^-2 .. 10^5) is designed by ``lqsmc`` (in Rust) and simulated with 0, 1 and 2
samples of observer-input delay: 11 163 closed-loop runs of 250 samples, one ``obdsmc.sweep`` call. Writes
``sweep.md`` (the best weights per delay and where the thesis's designs rank), ``sweep.csv`` (every point) and
``fig_sweep_ise.png`` (log10 ISE over the grid, diverged points grey, the thesis's designs marked). It
complements ``fig_rho_heatmap.png``: ρ says whether the delayed loop is locally stable, the ISE how well a step is
tracked over the horizon.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from obdsmc import control as ctl
from obdsmc import design as d
from obdsmc._output import write_csv, write_lines
from obdsmc.references import xd_lqr
from obdsmc.reproduce.beam import beam_with_observer
from obdsmc.sweeps import SweepResult, sweep
from obdsmc.system import Model

DELAYS = (0, 1, 2)
N_GRID = 61
METRICS = ["ise", "max_abs_e", "max_abs_u", "settling_time", "chattering"]


def beam_sweep(n_grid: int = N_GRID, steps: int = 250) -> tuple[np.ndarray, SweepResult]:
    """``(q, result)``: the sweep over ``Q = diag(q0, q1, 1, 1)``, ``q`` the grid of each weight."""
    beam, H = beam_with_observer()
    base = ctl.Controller(beam, d.lqsmc(beam.A, beam.B, np.eye(4)), H, 0.25, 1.0)
    q = np.logspace(-2, 5, n_grid)
    q1, q0 = np.meshgrid(q, q, indexing="ij")  # row: q1, column: q0
    diagonals = np.column_stack([q0.ravel(), q1.ravel(), np.ones(q0.size), np.ones(q0.size)])
    res = sweep(base, xd_lqr(beam, steps), grid={"Q": diagonals, "observer_delay": list(DELAYS)},
                metrics=METRICS)
    return q, res


def _thesis_points(beam: Model, H: np.ndarray, xd: np.ndarray) -> dict[str, SweepResult]:
    out = {}
    for label, Q in (("Q = I", np.eye(4)), ("Q = diag(7000, 250, 1, 1)", np.diag([7000.0, 250, 1, 1]))):
        c = ctl.Controller(beam, d.lqsmc(beam.A, beam.B, Q), H, 0.25, 1.0)
        res = sweep(c, xd, grid={"observer_delay": list(DELAYS)}, metrics=METRICS)
        out[label] = res
    return out


def reproduce_sweep(out: Path, *, echo: Callable[[str], object] = print) -> list[Path]:
    """Write ``sweep.md``, ``sweep.csv`` and ``fig_sweep_ise.png`` to ``out``; return the files written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    q, res = beam_sweep()
    n = len(q)
    beam, H = beam_with_observer()
    thesis = _thesis_points(beam, H, xd_lqr(beam, 250))
    rows = ([repr(float(res.coords["Q"][i, 0])), repr(float(res.coords["Q"][i, 1])), delay,
             *[repr(float(res[m][i, j])) for m in METRICS], int(res.diverged_at[i, j])]
            for i in range(n * n) for j, delay in enumerate(DELAYS))
    written = [write_csv(out / "sweep.csv", ["q0", "q1", "observer_delay", *METRICS, "diverged_at"], rows)]
    md = ["# The Section 4.2.4 weights, swept (beyond the thesis)", "",
          f"`Q = diag(q0, q1, 1, 1)` on a {n} x {n} logarithmic grid (10^-2 .. 10^5), `lqsmc` surfaces, K = 0.25, "
          f"φ = 1, the 4.2.1 observer, the `xd_lqr` step, 250 samples; {len(res):,} simulations in one "
          f"`obdsmc.sweep` call ({res.elapsed:.2f} s here). ISE = Σ (y − C xd)².", "",
          "| observer delay | diverged | best (q0, q1) by ISE | its ISE | its max abs(e) | its max abs(u) | "
          "ISE, Q = I | ISE, Q = diag(7000, 250, 1, 1) | rank of diag(7000, 250) |",
          "|---:|---:|---|---:|---:|---:|---:|---:|---:|"]
    for j, delay in enumerate(DELAYS):
        ise = np.where(res.diverged[:, j], np.inf, res["ise"][:, j])
        best = int(np.argmin(ise))
        qb = res.coords["Q"][best]
        t_eye = float(thesis["Q = I"]["ise"][j])
        t_diag = float(thesis["Q = diag(7000, 250, 1, 1)"]["ise"][j])
        rank = f"{int(np.sum(ise < t_diag)) + 1} of {n * n}" if np.isfinite(t_diag) else "diverged"
        md.append(f"| {delay} | {100 * res.diverged[:, j].mean():.0f} % | ({qb[0]:.3g}, {qb[1]:.3g}) | "
                  f"{ise[best]:.3g} | {res['max_abs_e'][best, j]:.3g} | {res['max_abs_u'][best, j]:.3g} | "
                  f"{t_eye:.3g} | {t_diag:.3g} | {rank} |")
    worst0 = float(np.max(res["ise"][:, 0]))
    md += ["", "A diverged point (state beyond 10^6) counts as ISE = ∞. fig_sweep_ise.png shows log10 ISE over the "
           "grid for each delay."]
    if worst0 < 1e-12:
        md.append(f"Without delay every point tracks to round-off (largest ISE {worst0:.2g}), so the ranking in the "
                  "first row is round-off noise, not a preference.")
    if np.isfinite(float(thesis["Q = diag(7000, 250, 1, 1)"]["ise"][1])):
        j = 1
        ise1 = np.where(res.diverged[:, j], np.inf, res["ise"][:, j])
        ratio = float(thesis["Q = diag(7000, 250, 1, 1)"]["ise"][j]) / float(np.min(ise1))
        md.append(f"With one sample of delay the best weights on the grid track with {ratio:.3g} times less ISE than "
                  "the thesis's hand-tuned diag(7000, 250, 1, 1).")
    path = out / "fig_sweep_ise.png"
    _figure(path, q, res, n)
    written.append(path)
    written.append(write_lines(out / "sweep.md", md))
    echo("\n".join(md))
    return written


def _figure(path: Path, q: np.ndarray, res: SweepResult, n: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(DELAYS), figsize=(6.0 * len(DELAYS), 4.8), constrained_layout=True)
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.75")
    for ax, (j, delay) in zip(axes, enumerate(DELAYS)):
        z = np.log10(np.where(res.diverged[:, j], np.nan, res["ise"][:, j])).reshape(n, n)
        # One colour scale per delay: without delay the ISE is round-off (1e-28 .. 1e-20), with it 1e-3 .. 1e5.
        mesh = ax.pcolormesh(q, q, z, cmap=cmap, shading="nearest")
        fig.colorbar(mesh, ax=ax, label="log10 ISE")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("q0 (weight on position error)")
        ax.set_ylabel("q1 (weight on velocity error)")
        ise = res["ise"][:, j][~res.diverged[:, j]]
        if ise.size and float(ise.max()) < 1e-12:
            # Every point tracks the unit step exactly (a real tracking error has an ISE of 1e-3 and more): the
            # colours are round-off, not a ranking.
            ax.set_title(f"log10 ISE, {delay}-sample observer delay: round-off only\n(every point tracks exactly, "
                         f"ISE ≤ {float(ise.max()):.0e})", fontsize=10)
        else:
            ax.set_title(f"log10 ISE, {delay}-sample observer delay\n(grey: diverged)", fontsize=10)
        ax.plot([1], [1], "o", mfc="white", mec="k", ms=8, label="thesis Q = I")
        ax.plot([7000], [250], "s", mfc="white", mec="k", ms=8, label="thesis diag(7000, 250, 1, 1)")
        ax.legend(loc="lower left", fontsize=8)
    fig.suptitle("Step tracking of the lqsmc designs Q = diag(q0, q1, 1, 1) on the beam, by sweep")
    fig.savefig(path, dpi=110)
    plt.close(fig)
