"""Fixtures shared by the suites, one name for one thing.

The test files live in feature folders (``design/``, ``loop/``, ``sweeps/``, ``analysis/``, ``io/``,
``reproduce/``, ``project/``) without ``__init__.py``: pytest imports them by their basename, so every test file's
name is unique across the folders. This directory is on ``sys.path`` (pytest puts the directory of this
``conftest.py`` there), so the shared helper modules beside it import by name: ``numerics`` (plain-NumPy
references, random systems, the loop from its equations), ``mp_reference`` (mpmath references) and
``thesis_designs`` (the Chapter 4 designs).
"""

import numpy as np
import pytest

import obdsmc
from obdsmc import models

from thesis_designs import section_4_2_designs, section_4_3_design


@pytest.fixture
def thesis_pair():
    """The Section 3.5 example system: ``(A, B)``."""
    return np.array([[1.0, 2, 3], [4, 5, 6], [9, 8, 7]]), np.array([1.0, 2, 3])


@pytest.fixture
def beam_matrices():
    """The Section 4.1 beam discretised by c2d (printed damping sign): the arrays ``(Phi, Gamma, C)``."""
    Ac, Bc, C = models.flexible_beam_continuous()
    Phi, Gam = obdsmc.c2d(Ac, Bc, 0.02)
    return Phi, Gam, C


@pytest.fixture(scope="module")
def beam_model():
    """The Section 4.1 beam as an :class:`obdsmc.Model` (``models.flexible_beam()``)."""
    return models.flexible_beam()


@pytest.fixture(scope="module")
def beam_designs():
    """The three Section 4.2 controllers of the beam, by name: ``"manual"``, ``"lq_identity"``, ``"lq_diag"``."""
    return section_4_2_designs()


@pytest.fixture(scope="module")
def beam_lq_identity(beam_designs):
    """The beam's Section 4.2.4 controller: lqsmc with Q = I, K = 0.25, phi = 1."""
    return beam_designs["lq_identity"]


@pytest.fixture(scope="module")
def beam_lq_diag(beam_designs):
    """The beam's Section 4.2 controller with lqsmc Q = diag(7000, 250, 1, 1), K = 0.25, phi = 1."""
    return beam_designs["lq_diag"]


@pytest.fixture(scope="module")
def beam_sweep_case(beam_lq_identity, beam_model):
    """``(controller, xd)``: the beam's lqsmc Q = I controller and ``xd_lqr`` over 150 steps."""
    return beam_lq_identity, obdsmc.xd_lqr(beam_model, 150)


@pytest.fixture(scope="module")
def reduced_sweep_case():
    """``(controller, xd)``: the Section 4.3 reduced design and ``xd_lqr`` of its model over 120 steps."""
    ctl = section_4_3_design()
    return ctl, obdsmc.xd_lqr(ctl.model, 120)


@pytest.fixture(scope="module")
def reduced_tracking_case():
    """``(controller, xd)``: the Section 4.3 reduced design and ``xd_lqr`` of its model over 250 steps."""
    ctl = section_4_3_design()
    return ctl, obdsmc.xd_lqr(ctl.model, 250)


@pytest.fixture(scope="module")
def reduced_parts():
    """``(model, H, controller, xd)`` of the Section 4.3 reduced design, ``xd_lqr`` over 40 steps."""
    ctl = section_4_3_design()
    return ctl.model, np.asarray(ctl.H), ctl, obdsmc.xd_lqr(ctl.model, 40)
