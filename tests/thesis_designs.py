"""The designs of the thesis's Chapter 4, built with obdsmc, that several suites run: the flexible beam's three
surfaces of Section 4.2 with the observer of Section 4.2.1, and the reduced (double-integrator) design of
Section 4.3 with the observer of Section 4.3.1. The fixtures of ``conftest.py`` hand them to tests."""

from __future__ import annotations

import numpy as np

import obdsmc
from obdsmc import models

# The observer eigenvalues of Section 4.2.1 (the beam) and Section 4.3.1 (the reduced model).
BEAM_OBSERVER_POLES = [0.744 + 0.667j, 0.744 - 0.667j, 0.985 + 0.015j, 0.985 - 0.015j]
REDUCED_OBSERVER_POLES = [0.506 + 0.739j, 0.506 - 0.739j]


def section_4_2_designs():
    """Section 4.2: the c2d beam (printed damping), the observer of 4.2.1 and the three surfaces, as controllers
    (``"manual"``: place_g at 0.5, 0.6, 0.7 with K = 0.3; ``"lq_identity"`` and ``"lq_diag"``: lqsmc with
    Q = I and Q = diag(7000, 250, 1, 1), K = 0.25; phi = 1)."""
    m = models.flexible_beam()
    H = obdsmc.observer_gain(m.A, m.C, BEAM_OBSERVER_POLES)
    return {
        "manual": obdsmc.Controller(m, obdsmc.place_g(m.A, m.B, [0.5, 0.6, 0.7]), H, 0.3, 1.0),
        "lq_identity": obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.eye(4)), H, 0.25, 1.0),
        "lq_diag": obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([7000.0, 250, 1, 1])), H, 0.25, 1.0),
    }


def section_4_3_design():
    """Section 4.3: the double-integrator design model with lqsmc(diag(5, 100)), K = 0.25, phi = 1."""
    m = models.reduced_beam()
    H = obdsmc.observer_gain(m.A, m.C, REDUCED_OBSERVER_POLES)
    return obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100])), H, 0.25, 1.0)
