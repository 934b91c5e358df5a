import numpy as np
import pytest

import obdsmc
from obdsmc import models


@pytest.fixture
def thesis_pair():
    """The Section 3.5 example system."""
    return np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]]), np.array([1.0, 2, 3])


@pytest.fixture
def beam():
    """The Section 4.1 beam discretised by c2d (printed damping sign): (Phi, Gamma, C)."""
    Ac, Bc, C = models.flexible_beam_continuous()
    Phi, Gam = obdsmc.c2d(Ac, Bc, 0.02)
    return Phi, Gam, C
