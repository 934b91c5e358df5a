"""``obdsmc reproduce``: the thesis's printed design numbers, recomputed.

Writes, to the output folder, a Markdown and a CSV table of every hyperplane and observer design the thesis
prints a number for (Sections 3.5.1, 3.5.2, 4.1, 4.2.1, 4.2.3, 4.2.4, 4.3.1 and 4.3.3): the computed surface
``G``, the eigenvalues of ``A_eq``, the Theorem 1 check, and the thesis's printed values beside them.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from obdsmc import design as d
from obdsmc import models

__all__ = ["DesignRow", "design_rows", "reproduce"]

THESIS_A = np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]])
THESIS_B = np.array([1.0, 2, 3])
BEAM_OBSERVER_POLES = [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j]
REDUCED_OBSERVER_POLES = [0.506 + 0.739j, 0.506 - 0.739j]


@dataclass(frozen=True)
class DesignRow:
    """One design the thesis prints numbers for."""

    section: str
    design: str
    G: np.ndarray
    eig_Aeq: np.ndarray
    theorem1_holds: bool
    printed: str


def _fmt_eig(z) -> str:
    z = np.sort_complex(np.asarray(z))
    out = []
    for c in z:
        if abs(c.imag) < 5e-5:  # below the printed precision (a repeated eigenvalue splits by ~1e-8)
            out.append(f"{c.real:.4f}")
        elif c.imag > 0:
            out.append(f"{c.real:.4f} ± {c.imag:.4f}i")
    return ", ".join(out)


def beam_matrices():
    """The Section 4.1 beam discretised by :func:`obdsmc.c2d` (printed damping sign)."""
    Ac, Bc, C = models.flexible_beam_continuous()
    A, B = d.c2d(Ac, Bc, models.BEAM_PARAMETERS["Ts"])
    return A, B, C


def design_rows() -> list[DesignRow]:
    """Recompute every printed design number."""
    rows = []

    def add(section, name, A, B, G, K, phi, printed):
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


def observer_rows():
    """The observers of Sections 4.2.1 and 4.3.1 (gains by pole placement at the printed eigenvalues)."""
    Phi, _, C = beam_matrices()
    P2, _, C2 = models.reduced_beam_matrices()
    out = []
    for section, name, A, Cm, poles in [
        ("4.2.1", "beam observer", Phi, C, BEAM_OBSERVER_POLES),
        ("4.3.1", "reduced-model observer", P2, C2, REDUCED_OBSERVER_POLES),
    ]:
        H = d.observer_gain(A, Cm, poles)
        out.append((section, name, H, np.linalg.eigvals(A - np.outer(H, Cm)), _fmt_eig(poles)))
    return out


def discretisation_rows():
    """Section 4.1: c2d of the continuous beam against the printed Φ and Γ."""
    Phi, Gam, _ = beam_matrices()
    rows = []
    for i in range(4):
        for j in range(4):
            rows.append((f"Φ[{i},{j}]", Phi[i, j], models.PRINTED_PHI[i, j]))
    for i in range(4):
        rows.append((f"Γ[{i}]", Gam[i], models.PRINTED_GAMMA[i]))
    return rows


def _vec(x) -> str:
    return "[" + ", ".join(f"{v:.4f}" for v in x) + "]"


def reproduce(out: str | Path = "obdsmc-results", *, echo=print) -> list[Path]:
    """Write the design tables to ``out`` and return the files written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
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
    for name, got, printed in discretisation_rows():
        md.append(f"| {name} | {got:.6f} | {printed:.5f} | {got - printed:+.1e} |")
    md += ["", "Φ[1,3] is printed 0.00005 where the zero-order hold gives 0.00046 (a transcription slip); every "
           "other entry agrees within 1e-4 (the printed digits look truncated)."]
    p = out / "designs.md"
    p.write_text("\n".join(md) + "\n", encoding="utf-8")
    written.append(p)
    p = out / "designs.csv"
    with p.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["section", "design", "G", "eig_Aeq", "theorem1_holds", "printed"])
        for r in rows:
            w.writerow([r.section, r.design, " ".join(f"{v:.10g}" for v in r.G),
                        " ".join(f"{c:.10g}" for c in np.sort_complex(r.eig_Aeq)), r.theorem1_holds, r.printed])
    written.append(p)
    echo("\n".join(md))
    echo("")
    for p in written:
        echo(f"wrote {p}")
    return written
