"""The plants of the thesis's Chapter 4, as matrices.

- The slender flexible beam of Section 4.1 (after Franklin, Powell & Workman, *Digital Control of Dynamic
  Systems*, p. 597): a rigid body with a poorly damped mode at about 6 Hz. The OCR of the thesis duplicated
  rows of its continuous matrices; :func:`flexible_beam_continuous` is the reading whose zero-order-hold
  discretisation reproduces the printed ``Phi`` and ``Gamma`` (see ``shared/seed/READING-NOTES.md``).
- The double-integrator design model of Section 4.3.

The thesis prints the damping entry of the beam's ``A[3, 3]`` as ``+2 zeta w_rp``, which puts the resonant pair
slightly outside the unit circle (|lambda| ~ 1.0015 at 50 Hz sampling); a physically damped beam has
``-2 zeta w_rp``. The printed sign is the default, ``damping="physical"`` gives the damped beam.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from obdsmc import _validate as v
from obdsmc._core import ParameterError
from obdsmc._typing import F64
from obdsmc.design import c2d
from obdsmc.system import Model

__all__ = [
    "BEAM_PARAMETERS",
    "PRINTED_GAMMA",
    "PRINTED_PHI",
    "flexible_beam",
    "flexible_beam_continuous",
    "reduced_beam",
    "reduced_beam_matrices",
]

#: Section 4.1: pole and zero resonance frequencies (Hz), damping ratio, gain, sampling period (s).
BEAM_PARAMETERS = {"f_rp": 5.8, "f_rz": 6.0, "zeta": 0.002, "a": 1.2, "Ts": 0.02}

#: The discrete beam exactly as printed in Section 4.1 (its digits look truncated; ``Phi[1, 3]`` is printed
#: 0.00005 where the zero-order hold of the continuous model gives 0.00046, a transcription slip).
PRINTED_PHI = np.array(
    [
        [1.0, 0.02, 0.0, 0.0],
        [0.0, 1.0, 0.0012, 0.00005],
        [0.0, 0.0, 0.7457, 0.6669],
        [0.0, 0.0, -0.667, 0.7484],
    ]
)
#: ``Gamma`` as printed in Section 4.1.
PRINTED_GAMMA = np.array([0.0002, 0.0225, 0.3052, 0.8003])


def _parameter(x: Any, name: str, domain: str) -> float:
    """A finite real model parameter in its domain (``"positive"``, ``"non-negative"`` or ``"non-zero"``)."""
    val = v.scalar(x, name)
    if not {"positive": val > 0, "non-negative": val >= 0, "non-zero": val != 0}[domain]:
        raise ParameterError(f"{name}: must be {domain}, got {val}")
    return val


def flexible_beam_continuous(*, f_rp: float = 5.8, f_rz: float = 6.0, zeta: float = 0.002, a: float = 1.2,
                             damping: Literal["printed", "physical"] = "printed") -> tuple[F64, F64, F64]:
    """Continuous-time beam of Section 4.1: ``(A_true, B_true, C_true)``.

    With ``r = w_rp / w_rz`` and ``w = 2 pi f``::

        A = [[0, 1, 0,       0                ],
             [0, 0, 1 - r^2, 2 zeta (r - r^2) ],
             [0, 0, 0,       w_rp             ],
             [0, 0, -w_rp,   +/- 2 zeta w_rp  ]]
        B = [0, a r^2, 0, a w_rp],   C = [1, 0, 0, 0]

    Parameters
    ----------
    f_rp, f_rz : float
        Pole and zero resonance frequencies in Hz.
    zeta : float
        Damping ratio of the resonance.
    a : float
        Input gain.
    damping : {"printed", "physical"}
        ``"printed"``: ``A[3, 3] = +2 zeta w_rp`` as the thesis prints it (a slightly unstable resonance);
        ``"physical"``: ``-2 zeta w_rp``.

    Returns
    -------
    A : ndarray, shape (4, 4)
    B : ndarray, shape (4,)
    C : ndarray, shape (4,)

    Raises
    ------
    ParameterError
        ``damping`` not one of the two readings.
    """
    if not isinstance(damping, str) or damping not in ("printed", "physical"):
        raise ParameterError(f"damping: must be 'printed' or 'physical', got {damping!r}")
    f_rp, f_rz = _parameter(f_rp, "f_rp", "positive"), _parameter(f_rz, "f_rz", "positive")
    zeta, a = _parameter(zeta, "zeta", "non-negative"), _parameter(a, "a", "non-zero")
    wp, wz = 2 * np.pi * f_rp, 2 * np.pi * f_rz
    r = wp / wz
    sign = 1.0 if damping == "printed" else -1.0
    A = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0 - r**2, 2 * zeta * (r - r**2)],
            [0.0, 0.0, 0.0, wp],
            [0.0, 0.0, -wp, sign * 2 * zeta * wp],
        ]
    )
    B = np.array([0.0, a * r**2, 0.0, a * wp])
    C = np.array([1.0, 0.0, 0.0, 0.0])
    return A, B, C


def reduced_beam_matrices() -> tuple[F64, F64, F64]:
    """The double-integrator design model of Section 4.3: ``(Phi2, Gamma2, C2)``.

    State ``[velocity, position]``; ``C2 = [0, a r^2] = [0, 1.12133]``.
    """
    return (
        np.array([[1.0, 0.0], [0.02, 1.0]]),
        np.array([0.02, 0.0002]),
        np.array([0.0, 1.12133]),
    )


def flexible_beam(Ts: float = 0.02, *, damping: Literal["printed", "physical"] = "printed", printed: bool = False,
                  reading: Literal["ocr", "four-decimals"] = "ocr", **parameters: float) -> Model:
    """The Section 4.1 beam as a discrete :class:`~obdsmc.Model`.

    Parameters
    ----------
    Ts : float, optional
        Sampling period (default 0.02 s, as in the thesis).
    damping : {"printed", "physical"}, optional
        Sign of the damping entry, see :func:`flexible_beam_continuous`.
    printed : bool, optional
        Return the thesis's printed ``Phi`` and ``Gamma`` exactly instead of the zero-order hold of the continuous
        model (only at ``Ts = 0.02`` with the printed damping sign).
    reading : {"ocr", "four-decimals"}, optional
        With ``printed=True``, the reading of ``Phi[1, 3]``: ``"ocr"`` (default) as the text has it, 0.00005 (the
        only entry with five decimals), or ``"four-decimals"``, 0.0005 (the exact 0.00046 rounded to four
        decimals like every other entry: the OCR probably inserted a zero).
    **parameters
        ``f_rp``, ``f_rz``, ``zeta``, ``a`` of :func:`flexible_beam_continuous`.

    Returns
    -------
    Model
        With the continuous matrices kept as ``Ac``, ``Bc``.

    Raises
    ------
    ParameterError
        ``printed=True`` with another ``Ts``, damping or parameters.
    """
    unknown = sorted(set(parameters) - {"f_rp", "f_rz", "zeta", "a"})
    if unknown:
        raise ParameterError(f"{unknown[0]}: not a parameter of the beam; give Ts, damping, printed and "
                             "f_rp, f_rz, zeta, a")
    if not isinstance(printed, (bool, np.bool_)):
        raise ParameterError(f"printed: must be True or False, got {printed!r}")
    if not isinstance(reading, str) or reading not in ("ocr", "four-decimals"):
        raise ParameterError(f"reading: must be 'ocr' or 'four-decimals', got {reading!r}")
    if reading != "ocr" and not printed:
        raise ParameterError("reading: applies to the printed matrices only (printed=True)")
    Ac, Bc, C = flexible_beam_continuous(damping=damping, **parameters)
    if printed:
        if Ts != 0.02 or damping != "printed" or parameters:
            raise ParameterError("printed: the printed matrices exist only for Ts = 0.02 with the thesis's parameters")
        if reading == "four-decimals":
            phi = PRINTED_PHI.copy()
            phi[1, 3] = 0.0005
            return Model(phi, PRINTED_GAMMA, C, 0.02, name="flexible beam (printed Φ, Φ[1,3] = 0.0005, Γ)", Ac=Ac,
                         Bc=Bc)
        return Model(PRINTED_PHI, PRINTED_GAMMA, C, 0.02, name="flexible beam (printed Φ, Γ)", Ac=Ac, Bc=Bc)
    A, B = c2d(Ac, Bc, Ts)
    return Model(A, B, C, Ts, name=f"flexible beam ({damping} damping)", Ac=Ac, Bc=Bc)


def reduced_beam(Ts: float = 0.02) -> Model:
    """The Section 4.3 double-integrator design model as a :class:`~obdsmc.Model` (``Ts`` is its label; the
    printed matrices are those of 0.02 s).

    Parameters
    ----------
    Ts : float, optional
        Must be 0.02, the sampling period the printed matrices belong to.

    Returns
    -------
    Model

    Raises
    ------
    ParameterError
        Another ``Ts``.
    """
    if Ts != 0.02:
        raise ParameterError("Ts: the reduced model of Section 4.3 is printed for Ts = 0.02 only")
    A, B, C = reduced_beam_matrices()
    return Model(A, B, C, Ts, name="double integrator (Section 4.3)")
