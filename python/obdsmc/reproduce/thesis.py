"""The thesis part of ``obdsmc reproduce``: its design numbers, simulations and figures, recomputed.

Writes, to the output folder (see :data:`FILES`):

- ``designs.md``, ``designs.csv`` — every hyperplane and observer design the thesis prints a number for
  (Sections 3.5.1, 3.5.2, 4.1, 4.2.1, 4.2.3, 4.2.4, 4.3.1 and 4.3.3): the computed surface ``G``, the eigenvalues
  of ``A_eq``, the Theorem 1 check, and the thesis's printed values beside them.
- ``results.md``, ``results.csv`` — the closed loops of Sections 4.2.5 and 4.3.4, without and with the one-sample
  delay at the observer input: eigenvalues, the output error ``e = y - C xd`` (ISE and max), the control, whether
  the run stayed bounded; and, in ``results.md``, what the Section 4.3 residual vibration does on the printed
  and on the exact beam matrices, with the loop analysis that explains it (every sentence there is generated from
  the computed numbers).
- ``residual_vibration.csv`` — the per-second envelope of ``e`` for the Section 4.3 loop over 100 s.
- ``fig_4_1.png`` (the beam's frequency response), ``fig_4_3.png`` … ``fig_4_7.png`` (the thesis's figures), and
  ``fig_lq_identity_delay.png``, ``fig_residual_vibration.png``.

Choices the thesis leaves open: the horizon of its figures is not printed; the runs here last 5 s
(:data:`HORIZON` samples), the residual-vibration study 100 s (:data:`VIBRATION_HORIZON`). The Xd-generator is
:func:`obdsmc.xd_lqr` (1 s settling); initial plant state and estimate are zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from obdsmc import analysis, control
from obdsmc import design as d
from obdsmc import models, plots
from obdsmc._output import write_csv, write_lines
from obdsmc.lti import c2d
from obdsmc.observers import observer_gain
from obdsmc.references import xd_lqr
from obdsmc.reproduce.beam import (BEAM_OBSERVER_POLES, REDUCED_OBSERVER_POLES, beam_with_observer, resonant,
                                   section_4_2_designs, section_4_3_controller)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "FILES",
    "Case",
    "DesignRow",
    "Run",
    "VibrationRow",
    "design_rows",
    "reproduce_thesis",
    "residual_vibration",
    "section_4_2_cases",
    "section_4_3_case",
    "section_4_3_plants",
    "simulation_runs",
]

THESIS_A = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]])
THESIS_B = np.array([1.0, 2, 3])


@dataclass(frozen=True)
class DesignRow:
    """One design the thesis prints numbers for."""

    section: str
    design: str
    G: np.ndarray
    eig_Aeq: np.ndarray
    theorem1_holds: bool
    printed: str


def _fmt_eig(z: Any) -> str:
    z = np.sort_complex(np.asarray(z))
    out = []
    for c in z:
        if abs(c.imag) < 5e-5:  # below the printed precision (a repeated eigenvalue splits by ~1e-8)
            out.append(f"{c.real:.4f}")
        elif c.imag > 0:
            out.append(f"{c.real:.4f} ± {c.imag:.4f}i")
    return ", ".join(out)


def beam_matrices() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The Section 4.1 beam discretised by :func:`obdsmc.c2d` (printed damping sign)."""
    Ac, Bc, C = models.flexible_beam_continuous()
    A, B = c2d(Ac, Bc, models.BEAM_PARAMETERS["Ts"])
    return A, B, C


def design_rows() -> list[DesignRow]:
    """Recompute every printed design number."""
    rows = []

    def add(section: str, name: str, A: np.ndarray, B: np.ndarray, G: np.ndarray, K: float, phi: float,
            printed: str) -> None:
        r = d.design_report(A, B, G, K=K, phi=phi)
        rows.append(DesignRow(section, name, G, r.eig_Aeq, r.theorem1_holds, printed))

    A, B = THESIS_A, THESIS_B
    add("3.5.1", "place_g(A, B, [0.1, 0.8]), K = 0.25, φ = 1", A, B, d.place_g(A, B, [0.1, 0.8]), 0.25, 1.0,
        "G = [3.4200, 0.9950, -1.4700]; eig = 0.1000, 0.8000, 0.7500")
    add("3.5.2", "lqsmc(A, B, diag(1, 10, 100)), K = 0.25, φ = 1", A, B, d.lqsmc(A, B, np.diag([1.0, 10, 100])),
        0.25, 1.0, "G = [2.3035, 0.6859, -0.8917]; eig = -0.3846, 0.2081, 0.7500")
    Phi, Gam, _ = beam_matrices()
    add("4.2.3", "beam: place_g([0.5, 0.6, 0.7]), K = 0.3, φ = 1", Phi, Gam, d.place_g(Phi, Gam, [0.5, 0.6, 0.7]),
        0.3, 1.0, "eig = 0.5, 0.6, 0.7 and 0.7")
    add("4.2.4", "beam: lqsmc(Q = I), K = 0.25, φ = 1", Phi, Gam, d.lqsmc(Phi, Gam, np.eye(4)), 0.25, 1.0,
        "eig = 0.448, 0.983 ± 0.0098i, 0.75")
    add("4.2.4", "beam: lqsmc(Q = diag(7000, 250, 1, 1)), K = 0.25, φ = 1", Phi, Gam,
        d.lqsmc(Phi, Gam, np.diag([7000.0, 250, 1, 1])), 0.25, 1.0, "(not printed)")
    P2, G2, _ = models.reduced_beam_matrices()
    add("4.3.3", "reduced: lqsmc(Q = diag(5, 100)), K = 0.25, φ = 1", P2, G2, d.lqsmc(P2, G2, np.diag([5.0, 100])),
        0.25, 1.0, "eig = 0.9144, 0.75")
    return rows


def observer_rows() -> list[tuple[str, str, np.ndarray, np.ndarray, str]]:
    """The observers of Sections 4.2.1 and 4.3.1 (gains by pole placement at the printed eigenvalues)."""
    Phi, _, C = beam_matrices()
    P2, _, C2 = models.reduced_beam_matrices()
    out = []
    for section, name, A, Cm, poles in [
        ("4.2.1", "beam observer", Phi, C, BEAM_OBSERVER_POLES),
        ("4.3.1", "reduced-model observer", P2, C2, REDUCED_OBSERVER_POLES),
    ]:
        H = observer_gain(A, Cm, poles)
        out.append((section, name, H, np.linalg.eigvals(A - np.outer(H, Cm)), _fmt_eig(poles)))
    return out


def discretisation_rows() -> list[tuple[str, float, float]]:
    """Section 4.1: c2d of the continuous beam against the printed Φ and Γ."""
    Phi, Gam, _ = beam_matrices()
    rows = []
    for i in range(4):
        for j in range(4):
            rows.append((f"Φ[{i},{j}]", Phi[i, j], models.PRINTED_PHI[i, j]))
    for i in range(4):
        rows.append((f"Γ[{i}]", Gam[i], models.PRINTED_GAMMA[i]))
    return rows


def _vec(x: Any) -> str:
    return "[" + ", ".join(f"{v:.4f}" for v in x) + "]"



def _write_designs(out: Path) -> tuple[list[Path], list[str]]:
    """``designs.md`` and ``designs.csv``; returns the files and the Markdown lines."""
    written = []
    rows = design_rows()
    md = ["# Hyperplane designs of the thesis, recomputed", "",
          "| section | design | G | eig(A_eq) | Theorem 1 | printed in the thesis |", "|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r.section} | {r.design} | {_vec(r.G)} | {_fmt_eig(r.eig_Aeq)} | "
                  f"{'holds' if r.theorem1_holds else 'FAILS'} | {r.printed} |")
    md += ["", "## Observers (pole placement on the dual system at the printed eigenvalues)", "",
           "| section | observer | H | eig(A - HC) | printed |", "|---|---|---|---|---|"]
    for section, name, H, ev, printed in observer_rows():
        md.append(f"| {section} | {name} | {_vec(H)} | {_fmt_eig(ev)} | {printed} |")
    md += ["", "## Section 4.1: zero-order hold of the continuous beam against the printed Φ, Γ", "",
           "| entry | c2d | printed | difference |", "|---|---|---|---|"]
    for name, got, printed in discretisation_rows():  # type: ignore[assignment]  # printed: a number here
        md.append(f"| {name} | {got:.6f} | {printed:.5f} | {got - printed:+.1e} |")  # type: ignore[operator]
    md += ["", "Φ[1,3] is printed 0.00005 where the zero-order hold gives 0.00046 (a transcription slip); every "
           "other entry agrees within 1e-4 (the printed digits look truncated)."]
    written.append(write_lines(out / "designs.md", md))
    written.append(write_csv(out / "designs.csv", ["section", "design", "G", "eig_Aeq", "theorem1_holds", "printed"],
                             ([r.section, r.design, " ".join(f"{v:.10g}" for v in r.G),
                               " ".join(f"{z:.10g}" for z in np.sort_complex(r.eig_Aeq)), r.theorem1_holds, r.printed]
                              for r in rows)))
    return written, md


# --------------------------------------------------------------------------------------------------------------
# Chapter 4: the closed loops
# --------------------------------------------------------------------------------------------------------------

#: Samples of every Section 4.2 / 4.3 run (5 s at Ts = 0.02 s; the thesis does not print its horizon).
HORIZON = 250
#: Samples of the Section 4.3 residual-vibration study (100 s: long enough for its limit cycles to settle).
VIBRATION_HORIZON = 5000
#: An envelope below this fraction of its peak is round-off.
ROUNDOFF = 1e-12
#: Files :func:`reproduce_thesis` writes.
FILES = (
    "designs.md",
    "designs.csv",
    "results.md",
    "results.csv",
    "residual_vibration.csv",
    "fig_4_1.png",
    "fig_4_3.png",
    "fig_4_4.png",
    "fig_4_5.png",
    "fig_4_6.png",
    "fig_4_7.png",
    "fig_lq_identity_delay.png",
    "fig_residual_vibration.png",
)
#: Columns of ``results.csv``.
RESULT_COLUMNS = ("section", "design", "plant", "observer_delay", "horizon_s", "eig_Aeq", "observer_eig",
                  "loop_radius", "ISE", "max_abs_e", "max_abs_u", "status", "diverged_at")


@dataclass(frozen=True)
class Case:
    """One controller of Chapter 4 with its desired states."""

    section: str
    key: str
    design: str
    controller: control.Controller
    xd: np.ndarray


@dataclass(frozen=True)
class Run:
    """One simulated closed loop and its measures (``e = y - C xd``)."""

    case: Case
    plant_label: str
    observer_delay: int
    trajectory: control.Trajectory
    ise: float
    max_e: float
    max_u: float
    loop_radius: float

    @property
    def status(self) -> str:
        return "diverged" if self.trajectory.diverged else "bounded"


def section_4_2_cases(steps: int = HORIZON) -> list[Case]:
    """Section 4.2: the three designs on the c2d beam (printed damping sign), observer of 4.2.1, Xd of 4.2.2."""
    m, H = beam_with_observer()
    xd = xd_lqr(m, steps)
    cases = {"manual": ("4.2.3", "manual: place_g([0.5, 0.6, 0.7]), K = 0.3, φ = 1"),
             "lq_identity": ("4.2.4", "LQ: lqsmc(Q = I), K = 0.25, φ = 1"),
             "lq_diag": ("4.2.4", "LQ: lqsmc(Q = diag(7000, 250, 1, 1)), K = 0.25, φ = 1")}
    return [Case(cases[ds.key][0], ds.key, cases[ds.key][1], control.Controller(m, ds.G, H, ds.K, 1.0), xd)
            for ds in section_4_2_designs(m)]


def section_4_3_case(steps: int = HORIZON) -> Case:
    """Section 4.3: the double-integrator design (observer 4.3.1, Xd 4.3.2, surface 4.3.3)."""
    ctl = section_4_3_controller()
    return Case("4.3.3", "reduced", "reduced model: lqsmc(Q = diag(5, 100)), K = 0.25, φ = 1", ctl,
                xd_lqr(ctl.model, steps))


def section_4_3_plants() -> list[tuple[str, control.Model]]:
    """The true plants the Section 4.3 design runs against: the printed matrices, their exact c2d, the damped beam."""
    return [
        ("beam, printed Φ and Γ", models.flexible_beam(printed=True)),
        ("beam, exact c2d (printed damping sign)", models.flexible_beam()),
        ("beam, exact c2d (physical damping)", models.flexible_beam(damping="physical")),
    ]


def _loop(controller: control.Controller, plant: control.Model, observer_delay: int,
          gamma: float | None = None) -> np.ndarray:
    """The boundary-layer loop matrix of :func:`obdsmc.analysis.loop_matrix`, at the controller's ``gamma`` or at
    an effective one.

    Inside the boundary layer (``|s| <= phi``) the law (3.3) is linear, ``u(k) = F xh(k)``,
    ``F = (G B)^-1 G (gamma I - A)``, ``gamma = 1 - K/phi``. With the sliding term saturated (``|s| > phi``),
    ``u(k) = F_1 xh(k) ± K/(G B)``, ``F_1`` being ``F`` at ``gamma = 1``: the loop's linear part is the matrix at
    ``gamma = 1`` and the saturated term a bounded input. In between, for a sinusoidal ``s``, the saturation acts
    on average as a gain (its describing function): the matrix at an effective ``gamma`` between the two, which is
    the matrix of the same surface with ``K = (1 - gamma) phi``.
    """
    if gamma is not None:
        controller = control.Controller(controller.model, controller.G, controller.H,
                                        (1.0 - gamma) * controller.phi, controller.phi)
    return analysis.loop_matrix(controller, plant=plant, observer_delay=observer_delay).matrix


def _radius(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def _sat_describing_function(amplitude: float, phi: float) -> float:
    """Gain of ``sat(s/phi)`` on ``s = A sin(wt)`` relative to its slope ``1/phi``: 1 for ``A <= phi``, else
    ``(2/pi) (asin(r) + r sqrt(1 - r^2))`` with ``r = phi/A``."""
    if amplitude <= phi:
        return 1.0
    r = phi / amplitude
    return float(2 / np.pi * (np.arcsin(r) + r * np.sqrt(1 - r * r)))


def _amplitude_for_gain(n: float, phi: float) -> float:
    """The amplitude ``A`` at which :func:`_sat_describing_function` equals ``n`` in (0, 1)."""
    lo, hi = 0.0, 1.0  # r = phi / A
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if _sat_describing_function(phi / mid, phi) < n:
            lo = mid
        else:
            hi = mid
    return phi / (0.5 * (lo + hi))


def run(case: Case, plant_label: str, plant: control.Model, observer_delay: int) -> Run:
    """Simulate ``case`` against ``plant`` and measure it."""
    tr = control.simulate(case.controller, case.xd, plant=plant, observer_delay=observer_delay)
    e = tr.y - tr.y_desired
    return Run(case, plant_label, observer_delay, tr, float(np.sum(e**2)), float(np.max(np.abs(e))),
               float(np.max(np.abs(tr.u))), _radius(_loop(case.controller, plant, observer_delay)))


def simulation_runs(steps: int = HORIZON) -> list[Run]:
    """Every run of ``results.csv``: Section 4.2's three designs on the beam, Section 4.3's on three plants."""
    runs = []
    for case in section_4_2_cases(steps):
        for delay in (0, 1):
            runs.append(run(case, "beam, exact c2d (printed damping sign) = design model", case.controller.model,
                            delay))
    case = section_4_3_case(steps)
    for label, plant in section_4_3_plants():
        for delay in (0, 1):
            runs.append(run(case, label, plant, delay))
    return runs


@dataclass(frozen=True)
class Crossing:
    """Where the resonant loop eigenvalue's modulus crosses 1 as the effective ``gamma`` grows (the vibration's
    amplitude grows): ``stable`` when it goes from above 1 to below (the amplitude settles there: a limit cycle),
    unstable otherwise (a threshold: smaller vibrations decay, larger ones grow)."""

    gamma: float
    amplitude: float
    stable: bool


@dataclass(frozen=True)
class VibrationRow:
    """The Section 4.3 residual vibration on one plant.

    ``envelope[j]`` is ``max |e|`` over second ``j`` of the run (the recorded part, if it diverged);
    ``roundoff_at`` the first second from which the envelope stays below :data:`ROUNDOFF` times its peak (or None);
    ``growth_per_s`` ``exp`` of the slope of ``log envelope`` fitted over a quarter of the run, ending at the end of
    the recorded run or where the envelope reached round-off;
    ``s_amplitude`` ``max |s|`` over the last recorded second; ``saturated_fraction`` the share of that second's
    samples with ``|s| > phi``; ``gammas``, ``moduli`` the resonant eigenvalue modulus of
    :func:`obdsmc.analysis.loop_matrix` from ``gamma = 1 - K/phi`` (inside the layer) to ``gamma = 1``
    (saturated); ``crossings`` where it crosses 1, with the amplitude of ``s`` at which the describing function of
    ``sat`` gives that effective ``gamma``.
    """

    plant_label: str
    observer_delay: int
    envelope: np.ndarray
    growth_per_s: float
    s_amplitude: float
    saturated_fraction: float
    diverged_at: int | None
    roundoff_at: int | None
    gammas: np.ndarray
    moduli: np.ndarray
    crossings: tuple[Crossing, ...]
    Ts: float
    phi: float

    def per_second(self, modulus: float) -> float:
        return float(modulus ** (1.0 / self.Ts))

    def prediction(self) -> str:
        """What the modulus curve predicts, in words."""
        lo, hi = self.moduli[0], self.moduli[-1]
        if not self.crossings:
            rates = (f"({lo:.5f}, ×{self.per_second(lo):.4f}/s, inside the layer; {hi:.5f}, "
                     f"×{self.per_second(hi):.4f}/s, saturated)")
            if lo > 1:
                return (f"the resonant modulus is above 1 at every amplitude {rates}: the vibration grows whatever its "
                        "size")
            return f"the resonant modulus is below 1 at every amplitude {rates}: the vibration decays to zero"
        parts = []
        for x in self.crossings:
            kind = "a stable limit cycle" if x.stable else "an unstable threshold"
            parts.append(f"{kind} at effective γ = {x.gamma:.3f}, i.e. abs(s) amplitude ≈ {x.amplitude:.2f} "
                         f"(= {x.amplitude / self.phi:.2f} φ)")
        return (f"the resonant modulus goes from {lo:.5f} inside the layer to {hi:.5f} saturated and crosses 1: "
                + "; ".join(parts))


def _trend(g: float) -> str:
    if g > 1.01:
        return "grows"
    if g < 0.99:
        return "decays"
    return "stays within 1 % per second of constant"


def _modulus_curve(controller: control.Controller, plant: control.Model, delay: int,
                   points: int = 201) -> tuple[np.ndarray, np.ndarray, tuple[Crossing, ...]]:
    gammas = np.linspace(controller.gamma, 1.0, points)
    f_rp = models.BEAM_PARAMETERS["f_rp"]
    ts = controller.model.Ts
    moduli = np.array([abs(resonant(_loop(controller, plant, delay, g), ts, f_rp)) for g in gammas])
    crossings = []
    k_phi = 1.0 - controller.gamma  # K / phi
    for i in np.flatnonzero(np.diff(np.sign(moduli - 1.0)) != 0):
        g = gammas[i] + (1.0 - moduli[i]) * (gammas[i + 1] - gammas[i]) / (moduli[i + 1] - moduli[i])
        n = (1.0 - g) / k_phi
        crossings.append(Crossing(float(g), _amplitude_for_gain(n, controller.phi), bool(moduli[i] > 1.0)))
    return gammas, moduli, tuple(crossings)


def residual_vibration(steps: int = VIBRATION_HORIZON) -> list[VibrationRow]:
    """The Section 4.3 loop over ``steps`` samples on each plant, with and without delay (see :class:`VibrationRow`)."""
    case = section_4_3_case(steps)
    ctl = case.controller
    ts = ctl.model.Ts
    per = int(round(1.0 / ts))
    rows = []
    for label, plant in section_4_3_plants():
        for delay in (0, 1):
            tr = control.simulate(ctl, case.xd, plant=plant, observer_delay=delay)
            e = np.abs(tr.y - tr.y_desired)
            nwin = len(e) // per
            env = np.array([e[j * per:(j + 1) * per].max() for j in range(nwin)])
            floor = ROUNDOFF * env.max()
            below = np.flatnonzero(env >= floor)
            roundoff_at = None if below[-1] == nwin - 1 else int(below[-1] + 1)
            end = nwin if roundoff_at is None else roundoff_at
            tail = np.arange(max(0, end - max(2, nwin // 4)), end)
            slope = np.polyfit(tail, np.log(env[tail]), 1)[0]
            s_last = np.abs(tr.s[(nwin - 1) * per:nwin * per])
            gammas, moduli, crossings = _modulus_curve(ctl, plant, delay)
            rows.append(VibrationRow(label, delay, env, float(np.exp(slope)), float(s_last.max()),
                                     float(np.mean(s_last > ctl.phi)), tr.diverged_at, roundoff_at, gammas, moduli,
                                     crossings, ts, ctl.phi))
    return rows


def _attribution(delay: int) -> tuple[float, float]:
    """Resonant loop moduli (inside the layer, saturated) of the 4.3 design on the printed Φ with only Φ[1,3]
    corrected to its c2d value."""
    case = section_4_3_case(2)
    printed, exact = models.flexible_beam(printed=True), models.flexible_beam()
    A = printed.A.copy()
    A[1, 3] = exact.A[1, 3]
    fixed = control.Model(A, printed.B, printed.C, printed.Ts, name="printed Φ with exact Φ[1,3]")
    _, moduli, _ = _modulus_curve(case.controller, fixed, delay, points=2)
    return moduli[0], moduli[-1]


# --------------------------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------------------------

def _csv_complex(z: Any) -> str:
    return " ".join(f"{complex(v).real:.10g}{complex(v).imag:+.10g}j" for v in np.sort_complex(np.asarray(z)))


def _eig_aeq(ctl: control.Controller) -> np.ndarray:
    return np.linalg.eigvals(ctl.equivalent_matrix())


def _delay_text(dl: int) -> str:
    return "no delay" if dl == 0 else f"{dl}-sample observer delay"


def _status_text(r: Run) -> str:
    tr = r.trajectory
    if tr.diverged:
        return f"diverged at step {tr.diverged_at} (t = {tr.diverged_at * tr.controller.model.Ts:.2f} s)"  # type: ignore[operator]
    return "bounded"


def _results_md(runs: list[Run], vib: list[VibrationRow]) -> list[str]:
    ts = runs[0].case.controller.model.Ts
    md = ["# Closed loops of Chapter 4, recomputed", "",
          f"Each run lasts {HORIZON} samples ({HORIZON * ts:g} s; the thesis does not print its horizon), starts "
          "from zero plant state and estimate, and tracks the Xd-generator of its design model "
          "(`xd_lqr`, 2 % settling in 1 s). `e = y - C xd` is the plant output minus the desired output; "
          "ISE = Σ e² over the samples (the sweep metric `ise`; multiply by Ts = 0.02 s for the time integral). The delay is the thesis's one sample at the observer input. *Loop ρ* is the spectral "
          "radius of the whole loop (plant, observer, delay line, law) inside the boundary layer "
          "(`obdsmc.loop_matrix`): the run is linear there, so ρ < 1 is exact local stability. *Run* is "
          "\"bounded\" when the states stayed below the divergence bound (1e6) over the run, else the step that "
          "left it.", "",
          "| section | design | plant | delay | eig(A_eq) | eig(A − HC) | loop ρ | ISE | max abs(e) | max abs(u) | "
          "run |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        ctl = r.case.controller
        md.append(f"| {r.case.section} | {r.case.design} | {r.plant_label} | {r.observer_delay} | "
                  f"{_fmt_eig(_eig_aeq(ctl))} | {_fmt_eig(ctl.observer_eigenvalues())} | {r.loop_radius:.4f} | "
                  f"{r.ise:.3g} | {r.max_e:.3g} | {r.max_u:.3g} | {_status_text(r)} |")
    # Section 4.2, read from the numbers.
    by = {(r.case.key, r.plant_label, r.observer_delay): r for r in runs}
    s42 = [r for r in runs if r.case.section.startswith("4.2")]
    plant42 = s42[0].plant_label
    md += ["", "## Section 4.2.5, read from the table", ""]
    nodelay = [r for r in s42 if r.observer_delay == 0]
    worst = max(nodelay, key=lambda r: r.max_e)
    md.append(f"- Without delay, the largest max abs(e) of the three designs is {worst.max_e:.2g} "
              f"({worst.case.design}); "
              + ("every design tracks the desired output to round-off."
                 if worst.max_e < 1e-6 else "not every design tracks the desired output to round-off."))
    for key in ("manual", "lq_identity", "lq_diag"):
        r = by[(key, plant42, 1)]
        ctl = r.case.controller
        eig_in = max(np.max(np.abs(_eig_aeq(ctl))), np.max(np.abs(ctl.observer_eigenvalues())))
        inside = ("every eigenvalue of A_eq and of A − HC is inside the unit circle (largest modulus "
                  f"{eig_in:.4f})" if eig_in < 1 else f"an eigenvalue of A_eq or A − HC has modulus {eig_in:.4f}")
        md.append(f"- With the delay, {r.case.design}: {_status_text(r)}, max abs(e) = {r.max_e:.3g}, "
                  f"ISE = {r.ise:.3g}; {inside}, and the loop with the delay has ρ = {r.loop_radius:.4f} "
                  f"({'unstable' if r.loop_radius > 1 else 'stable'} inside the boundary layer).")
    a, b = by[("lq_identity", plant42, 1)], by[("lq_diag", plant42, 1)]
    if not a.trajectory.diverged and not b.trajectory.diverged and b.ise > 0:
        md.append(f"- With the delay, Q = diag(7000, 250, 1, 1) has {a.ise / b.ise:.3g} times less ISE and "
                  f"{a.max_e / b.max_e:.3g} times less max abs(e) than Q = I.")
    # Section 4.3: the residual vibration.
    md += ["", "## Section 4.3.4: the residual vibration on the printed and the exact beam matrices", "",
           f"The Section 4.3 loop (2-state design model, 4-state beam) over {VIBRATION_HORIZON} samples "
           f"({VIBRATION_HORIZON * vib[0].Ts:g} s). *Envelope* = max abs(e) over one second (the 5th second ends the "
           "figures' horizon). *Growth* is the per-second factor of a log-linear fit of the envelope over the last "
           "quarter of the run. *abs(s) last s* is max abs(s) over the last second, and *outside layer* the share of "
           "its samples with abs(s) > φ. The analysis: the surface G of this design is large (G = "
           f"{_vec(section_4_3_case(2).controller.G)}), so the vibration drives s through the boundary layer and the "
           "sliding term saturates. Inside the layer the loop is the linear `obdsmc.loop_matrix` (γ = 1 − K/φ); "
           "saturated, its linear part is the same matrix at γ = 1 plus a bounded ±K input; for a vibration of "
           "abs(s) amplitude A the saturation acts on average as its describing function, an effective γ between the "
           "two. *Modulus* is abs(λ) of the loop eigenvalue nearest the 5.8 Hz resonance at γ = 1 − K/φ and at "
           "γ = 1 (per second: abs(λ)^(1/Ts)).", "",
           "| plant | delay | envelope 1st s | envelope 5th s | envelope last s | growth /s | abs(s) last s | "
           "outside layer | modulus in layer | modulus saturated | run |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for v in vib:
        run_text = ("bounded" if v.diverged_at is None
                    else f"diverged at step {v.diverged_at} (t = {v.diverged_at * v.Ts:.1f} s)")
        md.append(f"| {v.plant_label} | {v.observer_delay} | {v.envelope[0]:.3g} | {v.envelope[4]:.3g} | "
                  f"{v.envelope[-1]:.3g} | {v.growth_per_s:.4f} | {v.s_amplitude:.3g} | {v.saturated_fraction:.0%} | "
                  f"{v.moduli[0]:.5f} (×{v.per_second(v.moduli[0]):.3f}/s) | "
                  f"{v.moduli[-1]:.5f} (×{v.per_second(v.moduli[-1]):.3f}/s) | {run_text} |")
    md += [""]
    for v in vib:
        last = (f"the last second before it diverged (step {v.diverged_at})" if v.diverged_at is not None
                else "the last second")
        if v.roundoff_at is not None:
            measured = (f"it decays by ×{v.growth_per_s:.4f} per second and stays below {ROUNDOFF:g} of its peak "
                        f"(round-off) from t = {v.roundoff_at} s")
        elif v.growth_per_s > 1.01 or v.growth_per_s < 0.99:
            measured = f"at the end it {_trend(v.growth_per_s)} by ×{v.growth_per_s:.4f} per second"
        else:
            measured = (f"at the end its envelope is constant to ×{v.growth_per_s:.4f} per second, with abs(s) "
                        f"oscillating up to {v.s_amplitude:.3g} = {v.s_amplitude / v.phi:.2f} φ")
        md.append(
            f"- {v.plant_label}, {_delay_text(v.observer_delay)}: envelope {v.envelope[0]:.3g} in the first "
            f"second, {v.envelope[4]:.3g} in the fifth, {v.envelope[-1]:.3g} in {last}; {measured}. "
            f"Analysis: {v.prediction()}.")
    vb = {(v.plant_label, v.observer_delay): v for v in vib}
    labels = [label for label, _ in section_4_3_plants()]
    md += ["", "Printed against exact, in short (e in the 5th second, at the end of the figures' horizon, and at "
           "the end of the long run):", ""]
    for dl in (0, 1):
        p, e = vb[(labels[0], dl)], vb[(labels[1], dl)]

        def summary(v: VibrationRow) -> str:
            if v.diverged_at is not None:
                return f"grows until the run diverges at {v.diverged_at * v.Ts:.1f} s"
            if v.roundoff_at is not None:
                return f"decays (×{v.growth_per_s:.4f}/s) to round-off by {v.roundoff_at} s"
            if 0.99 <= v.growth_per_s <= 1.01:
                return f"settles at an envelope of {v.envelope[-1]:.3g}"
            return f"{_trend(v.growth_per_s)} (×{v.growth_per_s:.4f}/s) to {v.envelope[-1]:.3g}"

        md.append(f"- {_delay_text(dl).capitalize()}: printed matrices {p.envelope[4]:.3g} after 5 s, then "
                  f"{summary(p)}; exact c2d matrices {e.envelope[4]:.3g} after 5 s, then {summary(e)}.")
    md += ["", "Which entries matter: the resonant loop modulus (inside the layer / saturated) on the printed Φ, on "
           "the printed Φ with only Φ[1,3] replaced by its c2d value, and on the exact c2d Φ:", ""]
    for dl in (0, 1):
        lay, sat = _attribution(dl)
        p, e = vb[(labels[0], dl)], vb[(labels[1], dl)]
        md.append(f"- {_delay_text(dl)}: {p.moduli[0]:.5f} / {p.moduli[-1]:.5f} (printed) → {lay:.5f} / {sat:.5f} "
                  f"(Φ[1,3] corrected) → {e.moduli[0]:.5f} / {e.moduli[-1]:.5f} (exact c2d).")
    md += ["", "The thesis says of Figures 4.6 and 4.7 that the residual vibration is \"effectively attenuated, "
           "though not completely\" and that the delay leaves the \"level of vibration suppression\" unaltered; the "
           "numbers above are what this implementation computes, without tuning towards that sentence. The "
           "describing function is an approximation (it assumes s is a sinusoid at the resonance); the simulated "
           "columns are exact for this loop."]
    return md


def _write_results_csv(path: Path, runs: list[Run]) -> Path:
    return write_csv(path, RESULT_COLUMNS, (
        [r.case.section, r.case.design, r.plant_label, r.observer_delay,
         f"{(len(r.case.xd) - 1) * r.case.controller.model.Ts:g}", _csv_complex(_eig_aeq(r.case.controller)),
         _csv_complex(r.case.controller.observer_eigenvalues()), f"{r.loop_radius:.10g}", f"{r.ise:.10g}",
         f"{r.max_e:.10g}", f"{r.max_u:.10g}", r.status,
         "" if r.trajectory.diverged_at is None else r.trajectory.diverged_at]
        for r in runs))


def _write_vibration_csv(path: Path, vib: list[VibrationRow]) -> Path:
    nwin = max(len(v.envelope) for v in vib)
    header = (["plant", "observer_delay", "diverged_at", "growth_per_s", "s_amplitude_last_s",
               "saturated_fraction_last_s", "modulus_layer", "modulus_saturated", "limit_cycles_s_amplitude",
               "thresholds_s_amplitude"]
              + [f"envelope_s{j}" for j in range(nwin)])
    return write_csv(path, header, (
        [v.plant_label, v.observer_delay, "" if v.diverged_at is None else v.diverged_at, f"{v.growth_per_s:.8g}",
         f"{v.s_amplitude:.6g}", f"{v.saturated_fraction:.4g}", f"{v.moduli[0]:.8g}", f"{v.moduli[-1]:.8g}",
         " ".join(f"{x.amplitude:.4g}" for x in v.crossings if x.stable),
         " ".join(f"{x.amplitude:.4g}" for x in v.crossings if not x.stable)]
        + [f"{x:.6g}" for x in v.envelope] + [""] * (nwin - len(v.envelope))
        for v in vib))


def _vibration_figure(steps: int = VIBRATION_HORIZON) -> Figure:
    case = section_4_3_case(steps)
    fig = plots.figure(figsize=(12, 7), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    win = 10  # 0.2 s, about one period of the 5.5-5.8 Hz vibration
    colors = ("tab:blue", "tab:red", "tab:green")
    for col, dl in enumerate((0, 1)):
        for (label, plant), color in zip(section_4_3_plants(), colors):
            tr = control.simulate(case.controller, case.xd, plant=plant, observer_delay=dl)
            for row, sig in enumerate((np.abs(tr.y - tr.y_desired), np.abs(tr.s))):
                env = np.maximum.reduceat(sig, np.arange(0, len(sig), win))
                t = tr.t[::win][:len(env)]
                text = label + (f" (diverged at {tr.diverged_at * tr.controller.model.Ts:.1f} s)"  # type: ignore[operator]
                                if tr.diverged else "")
                axes[row, col].semilogy(t, np.maximum(env, 1e-16), color=color, lw=1.1, label=text)
        axes[0, col].set_title(f"Section 4.3 design, {_delay_text(dl)}", fontsize=10)
        axes[1, col].axhline(case.controller.phi, color="gray", lw=0.8, ls="--", label="φ (boundary layer)")
        axes[1, col].set_xlabel("t (s)")
        for row in (0, 1):
            axes[row, col].grid(which="both", alpha=0.3)
        axes[0, col].legend(fontsize=8)
        axes[1, col].legend(fontsize=8)
    axes[0, 0].set_ylabel("max abs(e), e = y − C xd, per 0.2 s")
    axes[1, 0].set_ylabel("max abs(s) per 0.2 s")
    fig.suptitle("Residual vibration of the double-integrator design on the printed and the exact beam matrices")
    return fig


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    return path


def reproduce_thesis(out: Path, *, echo: Callable[[str], object] = print) -> list[Path]:
    """Write the design tables, the Chapter 4 results and figures (:data:`FILES`) to ``out``, echo the tables;
    return the files written."""
    written, designs_md = _write_designs(out)
    runs = simulation_runs()
    vib = residual_vibration()
    md = _results_md(runs, vib)
    written.append(write_lines(out / "results.md", md))
    written.append(_write_results_csv(out / "results.csv", runs))
    written.append(_write_vibration_csv(out / "residual_vibration.csv", vib))
    written.append(_save(plots.plot_beam_frequency_response(), out / "fig_4_1.png"))
    by = {(r.case.key, r.plant_label, r.observer_delay): r for r in runs}
    beam42 = runs[0].plant_label
    printed43 = section_4_3_plants()[0][0]
    for name, key, plant, dl, title in [
        ("fig_4_3", "manual", beam42, 0, "Figure 4.3: manual eigenvalues (place_g), no delay"),
        ("fig_4_4", "manual", beam42, 1, "Figure 4.4: manual eigenvalues (place_g), one-sample observer delay"),
        ("fig_4_5", "lq_diag", beam42, 1, "Figure 4.5: LQ, Q = diag(7000, 250, 1, 1), one-sample observer delay"),
        ("fig_lq_identity_delay", "lq_identity", beam42, 1, "LQ, Q = I, one-sample observer delay"),
        ("fig_4_6", "reduced", printed43, 0, "Figure 4.6: double-integrator design on the printed beam, no delay"),
        ("fig_4_7", "reduced", printed43, 1,
         "Figure 4.7: double-integrator design on the printed beam, one-sample observer delay"),
    ]:
        written.append(_save(plots.plot_trajectory(by[(key, plant, dl)].trajectory, title=title),
                             out / f"{name}.png"))
    written.append(_save(_vibration_figure(), out / "fig_residual_vibration.png"))
    echo("\n".join(designs_md + [""] + md))
    echo("")
    return written
