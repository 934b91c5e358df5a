"""The multi-input part of ``obdsmc reproduce`` (beyond the thesis): OBDSMC on Johansson's quadruple-tank process,
two pumps, four tanks, two level sensors (:func:`obdsmc.models.quadruple_tank_continuous`, the paper's
minimum-phase operating point P−).

Writes ``mimo.md``, ``mimo.csv`` and ``fig_mimo_steps.png``. The plant is discretised by the zero-order hold at
:data:`TS` = 1 s (the time constants are 23–90 s). Both surfaces are designed on the orthogonal regular form
(``n - m = 2`` sliding eigenvalues): ``place_g`` at :data:`SLIDING_POLES` and ``lqsmc`` with
:data:`LQ_WEIGHT`; the observer (``H`` of shape (4, 2)) places ``A - H C`` at :data:`OBSERVER_POLES`;
``K = 0.25``, ``φ = 1`` in both channels (``γ = 0.75``). The desired states are a trajectory of the model that
takes the output from zero to a step of :data:`STEP` V (about 2 cm of level) in one sensor with the other held at
zero, under an LQ state feedback (:func:`step_xd`). As in Chapter 4 on an exact model with zero initial states the
sliding variable stays zero and the surface plays no role, so each run also starts with the upper tanks
:data:`X0_UPPER` cm above the operating point, which the observer does not know. Every sentence of ``mimo.md`` is
generated from its table.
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
from obdsmc.lti import c2d, dlqr
from obdsmc.observers import observer_gain
from obdsmc.system import Model

__all__ = ["reproduce_mimo", "quadruple_tank_designs", "step_xd"]

#: Sampling period (s).
TS = 1.0
#: Eigenvalues of the sliding motion for ``place_g`` (time constants of about 10 and 20 s).
SLIDING_POLES = (float(np.exp(-TS / 10.0)), float(np.exp(-TS / 20.0)))
#: ``lqsmc`` weight: the two measured levels (``C^T C / kc²``) plus a small weight on every state.
LQ_WEIGHT = np.diag([1.0, 1.0, 0.01, 0.01])
#: Observer eigenvalues (time constants of 2 to 5 s).
OBSERVER_POLES = tuple(float(np.exp(-TS / tau)) for tau in (2.0, 3.0, 4.0, 5.0))
#: Sliding gain and boundary layer, both channels.
K, PHI = 0.25, 1.0
#: Output step (V; the sensors give 0.5 V/cm).
STEP = 1.0
#: Samples of each run (400 s).
STEPS = 400
#: Initial level error of the upper tanks (cm) that the observer does not know.
X0_UPPER = 1.0
#: Delays tabulated (samples).
DELAYS = (0, 1, 2)
#: Placements of the delay (keywords of :func:`obdsmc.simulate`).
KINDS = ("observer", "input", "computation")
#: The simulated runs: no delay and one sample of each placement.
RUNS: tuple[tuple[str, dict[str, int]], ...] = (("none", {}), ("1 sample, observer", {"observer_delay": 1}),
                                                 ("1 sample, input", {"input_delay": 1}),
                                                 ("1 sample, computation", {"computation_delay": 1}))


def quadruple_tank_designs() -> tuple[Model, dict[str, ctl.Controller]]:
    """The discretised quadruple tank and the two OBDSMC controllers of the example: ``(model, {name: ctl})``."""
    Ac, Bc, C = models.quadruple_tank_continuous("minimum-phase")
    A, B = c2d(Ac, Bc, TS)
    m = Model(A, B, C, TS, name="quadruple tank (Johansson 2000, P−)")
    H = observer_gain(m.A, m.C, list(OBSERVER_POLES))
    designs = {
        f"place_g({SLIDING_POLES[0]:.4f}, {SLIDING_POLES[1]:.4f})": d.place_g(m.A, m.B, list(SLIDING_POLES)),
        "lqsmc(diag(1, 1, 0.01, 0.01))": d.lqsmc(m.A, m.B, LQ_WEIGHT),
    }
    return m, {name: ctl.Controller(m, G, H, K, PHI) for name, G in designs.items()}


def step_xd(model: Model, output: int, steps: int = STEPS, size: float = STEP) -> np.ndarray:
    """Desired states ``(steps + 1, n)``: a trajectory of ``model`` from zero to the equilibrium whose outputs are
    ``size`` in sensor ``output`` and zero in the other, under the LQ feedback ``u = u* - K (x - x*)`` with
    ``K = dlqr(A, B, C^T C, I)`` (so ``xd(k+1) - A xd(k)`` lies in the range of ``B`` exactly)."""
    A, B, C = model.A, model.B2, model.C2
    n = A.shape[0]
    # The equilibrium x* = A x* + B u* with C x* = r: [[A - I, B], [C, 0]] [x*; u*] = [0; r].
    r = np.zeros(C.shape[0])
    r[output] = size
    M = np.block([[A - np.eye(n), B], [C, np.zeros((C.shape[0], B.shape[1]))]])
    sol = np.linalg.solve(M, np.concatenate([np.zeros(n), r]))
    xs, us = sol[:n], sol[n:]
    Kd, _, _ = dlqr(A, B, C.T @ C, np.eye(B.shape[1]))
    xd = np.zeros((steps + 1, n))
    for k in range(steps):
        xd[k + 1] = A @ xd[k] + B @ (us - Kd @ (xd[k] - xs))
    return xd


def _ise(m: Model, t: Any) -> float:
    if t.diverged:
        return float("inf")
    e = t.y - t.xd[: len(t.y)] @ m.C2.T
    return float(np.sum(e**2))


def _in_layer(t: Any) -> float:
    """Fraction of the samples with every channel inside the boundary layer, ``|s_i| <= φ``."""
    s = np.asarray(t.s).reshape(len(t.s), -1)
    return float(np.mean(np.all(np.abs(s) <= PHI, axis=1)))


def _runs(m: Model, controllers: dict[str, ctl.Controller], rows: list[list[Any]]) -> tuple[list[str], Any]:
    """Each design, each output step, without delay and with one sample of each placement."""
    x0 = np.array([0.0, 0.0, X0_UPPER, X0_UPPER])
    xds = [step_xd(m, j) for j in range(2)]
    md = ["## Steps of each output", "",
          f"Each run: {STEPS} s, a {STEP:g} V step of one sensor (the other held at 0), the upper tanks {X0_UPPER:g} cm "
          "above the operating point unknown to the observer. ISE summed over both outputs, `e = y - C xd`.", "",
          "| design | step of | delay | ISE | max \\|e\\| | max \\|u\\| (V) | in the layer | bounded |",
          "|---|---|---|---:|---:|---:|---:|---|"]
    traj: dict[tuple[str, int, str], Any] = {}
    for name, c in controllers.items():
        for j, xd in enumerate(xds):
            for label, kw in RUNS:
                t = ctl.simulate(c, xd, x0=x0, **kw)  # type: ignore[arg-type]
                e = t.y - t.xd[: len(t.y)] @ m.C2.T
                ise = _ise(m, t)
                mae = float(np.max(np.abs(e))) if not t.diverged else float("inf")
                mau = float(np.max(np.abs(t.u)))
                traj[(name, j, label)] = t
                md.append(f"| {name} | y{j + 1} | {label} | {ise:.4g} | {mae:.4g} | {mau:.4g} | "
                          f"{_in_layer(t):.0%} | "
                          f"{'diverged at ' + str(t.diverged_at) if t.diverged else 'yes'} |")
                rows.append(["step", name, f"y{j + 1}", label, ise, mae, mau, bool(t.diverged)])
    return md, traj


def _stability(m: Model, controllers: dict[str, ctl.Controller], rows: list[list[Any]]) -> tuple[list[str], dict[str, Any]]:
    md = ["## Local stability of the delayed loop (ρ of the boundary-layer loop matrix) and delay margins", "",
          "| design | eig(A_eq) | " + " | ".join(f"ρ, {k} delay {dl}" for k in KINDS for dl in DELAYS[1:])
          + " | margins (observer / input / computation) |",
          "|---|---|" + "---:|" * (len(KINDS) * (len(DELAYS) - 1)) + "---|"]
    res: dict[str, Any] = {}
    for name, c in controllers.items():
        eig = np.linalg.eigvals(c.equivalent_matrix())
        eig = eig[np.argsort(-np.abs(eig))]
        rhos = {(k, dl): an.stability(c, **{f"{k}_delay": dl}).rho for k in KINDS for dl in DELAYS}  # type: ignore[arg-type]
        margins = {k: an.delay_margin(c, kind=k, max_delay=20).margin for k in KINDS}  # type: ignore[arg-type]
        res[name] = (rhos, margins)
        md.append(f"| {name} | " + ", ".join(f"{z.real:.4f}" + (f"{z.imag:+.4f}i" if abs(z.imag) > 1e-12 else "")
                                           for z in eig)
                  + " | " + " | ".join(f"{rhos[(k, dl)]:.4f}" for k in KINDS for dl in DELAYS[1:])
                  + " | " + " / ".join(str(margins[k]) for k in KINDS) + " |")
        for (k, dl), rho in rhos.items():
            rows.append(["rho", name, k, dl, rho, "", "", ""])
        for k in KINDS:
            rows.append(["margin", name, k, margins[k], "", "", "", ""])
    return md, res


def _design_table(m: Model, controllers: dict[str, ctl.Controller]) -> list[str]:
    md = ["## Designs", "",
          f"Zero-order hold at Ts = {TS:g} s. Observer: eig(A - H C) = "
          + ", ".join(f"{p:.4f}" for p in OBSERVER_POLES) + f"; K = {K:g}, φ = {PHI:g} per channel (γ = {1 - K / PHI:g}).",
          "", "| design | G (2 × 4) | G B | eig of the sliding motion | Theorem 1 | Conditions 1, 2 |", "|---|---|---|---|---|---|"]
    for name, c in controllers.items():
        r = c.report()
        G = np.atleast_2d(c.G)
        gb = G @ m.B2
        # A_s has m eigenvalues at zero; the other n - m are the sliding motion's.
        sl = sorted(np.asarray(r.eig_As), key=lambda z: -abs(z))[: m.n - m.m]
        md.append(f"| {name} | " + "; ".join("[" + ", ".join(f"{g:.4f}" for g in row) + "]" for row in G)
                  + f" | max\\|GB - I\\| = {np.max(np.abs(gb - np.eye(2))):.1e} | "
                  + ", ".join(f"{complex(z).real:.4f}" for z in sl)
                  + f" | {'holds' if r.theorem1_holds else 'fails'} | {r.condition1}, {r.condition2} |")
    return md


def _figure(path: Path, m: Model, traj: dict[tuple[str, int, str], Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    names = sorted({k[0] for k in traj})
    styles = {"none": "-", "1 sample, observer": "--", "1 sample, input": "-.", "1 sample, computation": ":"}
    for j in range(2):
        for out in range(2):
            ax = axes[out, j]
            first = traj[(names[0], j, "none")]
            ax.plot(first.t, first.xd[: len(first.t)] @ m.C2[out], color="k", lw=2.5, alpha=0.3, label="desired")
            for i, name in enumerate(names):
                for label, ls in styles.items():
                    t = traj[(name, j, label)]
                    ax.plot(t.t, t.y[:, out], ls, color=f"C{i}", lw=1.2, label=f"{name}, delay {label}")
            ax.set_title(f"step of y{j + 1}: output y{out + 1}")
            ax.set_ylabel("V")
            ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("t (s)")
    axes[0, 1].legend(fontsize=7, loc="upper right")  # the panel whose upper right holds no data
    fig.suptitle("OBDSMC on the quadruple-tank process (Johansson 2000, P−)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def reproduce_mimo(out: Path, *, echo: Callable[[str], object] = print) -> list[Path]:
    """Write ``mimo.md``, ``mimo.csv`` and ``fig_mimo_steps.png`` to ``out``; return the files written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    m, controllers = quadruple_tank_designs()
    rows: list[list[Any]] = []
    md = ["# Several inputs and outputs: the quadruple-tank process (beyond the thesis)", "",
          (__doc__ or "").split("\n\n")[1].replace("\n", " "), ""]
    md += _design_table(m, controllers) + [""]
    st_md, st = _stability(m, controllers, rows)
    md += st_md + [""]
    run_md, traj = _runs(m, controllers, rows)
    md += run_md + [""]
    # Findings, from the numbers above.
    md += ["## What it shows", ""]
    for name, (rhos, margins) in st.items():
        worst = max(rhos[(k, 1)] for k in KINDS)
        md.append(f"- {name}: ρ = {rhos[('observer', 0)]:.4f} without delay, at most {worst:.4f} with one sample of any "
                  f"placement; delay margins {margins['observer']} (observer), {margins['input']} (input), "
                  f"{margins['computation']} (computation) samples.")
    ok = [k for k, t in traj.items() if not t.diverged]
    md.append(f"- {len(ok)} of {len(traj)} runs stay bounded"
              + ("." if len(ok) == len(traj) else "; diverged: " + ", ".join(
                  f"{k[0]} (step of y{k[1] + 1}, {k[2]})" for k, t in traj.items() if t.diverged) + "."))
    ise = {k: _ise(m, t) for k, t in traj.items()}
    names = list(controllers)
    for label, _ in RUNS:
        a = [ise[(names[0], j, label)] for j in range(2)]
        b = [ise[(names[1], j, label)] for j in range(2)]
        if all(np.isfinite(a + b)):
            ratio = max(a) / max(b)
            md.append(f"- {'No delay' if label == 'none' else 'Delay ' + label}: the ISE of {names[0]} is {ratio:.3g} times that of {names[1]} "
                      f"(worse of the two steps).")
    rhos0 = {name: st[name][0] for name in names}
    unstable = [(name, k) for name in names for k in KINDS if rhos0[name][(k, 1)] >= 1]
    if unstable:
        md.append("- Unstable with one sample (ρ ≥ 1): " + ", ".join(f"{n_} under the {k} delay" for n_, k in unstable)
                  + "; every other loop of the table is locally stable with one sample.")
        label_of = {"observer": "1 sample, observer", "input": "1 sample, input", "computation": "1 sample, computation"}
        for n_, k in unstable:
            runs = [traj[(n_, j, label_of[k])] for j in range(2)]
            if not any(t.diverged for t in runs):
                md.append(f"  Its runs stay bounded nonetheless, inside the boundary layer only "
                          f"{min(_in_layer(t) for t in runs):.0%}–{max(_in_layer(t) for t in runs):.0%} of the time: "
                          "the linear loop that ρ describes is left, and the saturated switching term keeps the "
                          "error bounded (ρ decides local stability inside the layer, not boundedness).")
    without = [abs(ise[(n_, 0, "none")] - ise[(n_, 1, "none")]) <= 1e-9 * max(1.0, ise[(n_, 0, "none")])
               for n_ in names]
    if all(without):
        md.append("- Without delay each design's ISE is the same for both steps: on the exact model the error dynamics "
                  "do not depend on a desired trajectory the model can follow (the law's feedforward cancels it), so "
                  "the error comes from the unknown initial levels alone.")
    for n_ in names:
        t = traj[(n_, 0, "none")]
        s_ = np.abs(np.asarray(t.s).reshape(len(t.s), -1))
        outside = int(np.sum(np.any(s_ > PHI, axis=1)))
        md.append(f"- {n_} (no delay): the estimation error drives max |s_i| to {np.max(s_):.3g} (φ = {PHI:g}; the "
                  f"largest entry of G is {np.max(np.abs(controllers[n_].G)):.3g}), and the run spends {outside} "
                  f"samples outside the boundary layer, where the switching term moves s by at most K = {K:g} a "
                  "sample.")
    paths = [write_lines(out / "mimo.md", md),
             write_csv(out / "mimo.csv", ["table", "design", "case", "delay", "value", "max_abs_e", "max_abs_u",
                                          "diverged"], rows)]
    p = out / "fig_mimo_steps.png"
    _figure(p, m, traj)
    paths.append(p)
    for p in paths:
        echo(f"wrote {p}")
    return paths
