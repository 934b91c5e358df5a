"""What the studies of ``obdsmc reproduce`` share: the thesis's observers and Chapter 4 designs on the beam.

The observer eigenvalues are the printed ones (Sections 4.2.1 and 4.3.1); the three surfaces of Section 4.2
(Sections 4.2.3 and 4.2.4, ``phi = 1``) and the double-integrator design of Section 4.3 are those the thesis
simulates. Each study builds its runs from these, so that a number of one study can be read beside another's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from obdsmc import models
from obdsmc._typing import F64
from obdsmc.control import Controller
from obdsmc.design import lqsmc, place_g
from obdsmc.observers import observer_gain
from obdsmc.system import Model

__all__ = ["BEAM_OBSERVER_POLES", "REDUCED_OBSERVER_POLES", "BeamDesign", "beam_with_observer", "resonant",
           "section_4_2_designs", "section_4_3_controller"]

#: The eigenvalues of ``A - H C`` of the beam observer (Section 4.2.1).
BEAM_OBSERVER_POLES = [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j]
#: The eigenvalues of ``A - H C`` of the reduced-model observer (Section 4.3.1).
REDUCED_OBSERVER_POLES = [0.506 + 0.739j, 0.506 - 0.739j]


@dataclass(frozen=True)
class BeamDesign:
    """One of the three Section 4.2 surfaces on the beam (``phi = 1``): by ``place_g`` (``poles``) or by
    ``lqsmc`` (the diagonal of ``Q``)."""

    key: str
    label: str
    G: F64
    K: float
    Q: tuple[float, ...] | None
    poles: tuple[float, ...] | None


def beam_with_observer() -> tuple[Model, F64]:
    """The c2d beam of Section 4.1 (printed damping sign) and its observer gain ``H`` of Section 4.2.1."""
    m = models.flexible_beam()
    return m, observer_gain(m.A, m.C, BEAM_OBSERVER_POLES)


def section_4_2_designs(m: Model) -> list[BeamDesign]:
    """The manual surface of Section 4.2.3 (``K = 0.3``) and the two LQ surfaces of Section 4.2.4 (``K = 0.25``)
    on the beam ``m``."""
    return [
        BeamDesign("manual", "manual place_g([0.5, 0.6, 0.7])", place_g(m.A, m.B, [0.5, 0.6, 0.7]), 0.3, None,
                   (0.5, 0.6, 0.7)),
        BeamDesign("lq_identity", "LQ Q = I", lqsmc(m.A, m.B, np.eye(4)), 0.25, (1.0, 1, 1, 1), None),
        BeamDesign("lq_diag", "LQ Q = diag(7000, 250, 1, 1)", lqsmc(m.A, m.B, np.diag([7000.0, 250, 1, 1])), 0.25,
                   (7000.0, 250, 1, 1), None),
    ]


def section_4_3_controller() -> Controller:
    """The double-integrator design of Section 4.3: the reduced model, its observer (4.3.1), ``lqsmc`` with
    ``Q = diag(5, 100)`` (4.3.3), ``K = 0.25``, ``phi = 1``."""
    m = models.reduced_beam()
    return Controller(m, lqsmc(m.A, m.B, np.diag([5.0, 100])), observer_gain(m.A, m.C, REDUCED_OBSERVER_POLES),
                      0.25, 1.0)


def resonant(M: np.ndarray, Ts: float, f_hz: float) -> complex:
    """The eigenvalue of ``M`` (upper half plane) nearest in frequency to ``f_hz``, at sampling period ``Ts``."""
    ev = np.linalg.eigvals(M)
    ev = ev[ev.imag > 0]
    return complex(ev[np.argmin(np.abs(np.angle(ev) / (2 * np.pi * Ts) - f_hz))])
