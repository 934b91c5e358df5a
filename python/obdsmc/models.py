"""The plants of the thesis's Chapter 4, as matrices.

- The slender flexible beam of Section 4.1 (after Franklin, Powell & Workman, *Digital Control of Dynamic
  Systems*, p. 597): a rigid body with a poorly damped mode at about 6 Hz. The OCR of the thesis duplicated
  rows of its continuous matrices; :func:`flexible_beam_continuous` is the reading whose zero-order-hold
  discretisation reproduces the printed ``Phi`` and ``Gamma`` (see ``shared/seed/READING-NOTES.md``).
- The double-integrator design model of Section 4.3.
- Beyond the thesis, a published multi-input plant: Johansson's quadruple-tank process (two pumps, four tanks,
  two level sensors), :func:`quadruple_tank_continuous`.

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
from obdsmc.lti import c2d
from obdsmc.system import Model

__all__ = [
    "BEAM_PARAMETERS",
    "PRINTED_GAMMA",
    "PRINTED_PHI",
    "QUADRUPLE_TANK",
    "flexible_beam",
    "flexible_beam_continuous",
    "quadruple_tank_continuous",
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


#: Johansson's quadruple-tank process (K. H. Johansson, "The quadruple-tank process: a multivariable laboratory
#: process with an adjustable zero", IEEE Trans. Control Systems Technology 8(3), 2000, 456–465, Tables I–II):
#: tank cross-sections ``A_i`` and outlet holes ``a_i`` (cm²), sensor gain ``kc`` (V/cm), ``g`` (cm/s²), and the two
#: operating points: levels ``h`` (cm), pump voltages ``v`` (V), pump gains ``k`` (cm³/(V s)) and valve splits
#: ``gamma``. At ``"minimum-phase"`` (the paper's P−) the zero is in the left half plane, at ``"non-minimum-phase"``
#: (P+) in the right.
QUADRUPLE_TANK = {
    "A": (28.0, 32.0, 28.0, 32.0),
    "a": (0.071, 0.057, 0.071, 0.057),
    "kc": 0.50,
    "g": 981.0,
    "minimum-phase": {"h": (12.4, 12.7, 1.8, 1.4), "v": (3.00, 3.00), "k": (3.33, 3.35), "gamma": (0.70, 0.60)},
    "non-minimum-phase": {"h": (12.6, 13.0, 4.8, 4.9), "v": (3.15, 3.15), "k": (3.14, 3.29), "gamma": (0.43, 0.34)},
}


def quadruple_tank_continuous(
    operating_point: Literal["minimum-phase", "non-minimum-phase"] = "minimum-phase",
) -> tuple[F64, F64, F64]:
    """Johansson's quadruple-tank process linearised at an operating point: ``(Ac, Bc, C)``, 4 states, 2 inputs,
    2 outputs.

    State ``x_i = h_i - h_i⁰`` (cm), inputs ``u_j = v_j - v_j⁰`` (V), outputs the two lower tanks' level sensors
    ``y = kc [x_1, x_2]`` (V). With the time constants ``T_i = (A_i / a_i) sqrt(2 h_i⁰ / g)``::

        dx/dt = [-1/T1   0      A3/(A1 T3)  0         ]     [g1 k1/A1        0           ]
                [ 0     -1/T2   0           A4/(A2 T4)] x + [ 0              g2 k2/A2    ] u
                [ 0      0     -1/T3        0         ]     [ 0             (1-g2) k2/A3 ]
                [ 0      0      0          -1/T4      ]     [(1-g1) k1/A4    0           ]

    (Johansson 2000, eqs. (2)–(3); the time constants come out as 62.7, 90.3, 23.9, 30.0 s at P− and 63.2, 91.4,
    39.0, 56.1 s at P+; the paper prints them in whole seconds: 62, 90, 23, 30 and 63, 91, 39, 56.) Tanks 1, 2 are the lower tanks, 3 drains into 1 and 4 into 2; pump 1 feeds tanks 1
    and 4, pump 2 tanks 2 and 3.

    Parameters
    ----------
    operating_point : {"minimum-phase", "non-minimum-phase"}, optional
        The paper's P− (default) or P+, see :data:`QUADRUPLE_TANK`.

    Returns
    -------
    (Ac, Bc, C) : ndarray
        Shapes (4, 4), (4, 2), (2, 4).

    Raises
    ------
    ParameterError
        Another operating point.
    """
    if not isinstance(operating_point, str) or operating_point not in ("minimum-phase", "non-minimum-phase"):
        raise ParameterError(f"operating_point: must be 'minimum-phase' or 'non-minimum-phase', got {operating_point!r}")
    p: Any = QUADRUPLE_TANK
    op: Any = p[operating_point]
    area = np.array(p["A"], dtype=float)
    hole = np.array(p["a"], dtype=float)
    T = area / hole * np.sqrt(2.0 * np.array(op["h"], dtype=float) / float(p["g"]))
    g1, g2 = op["gamma"]
    k1, k2 = op["k"]
    Ac = np.diag(-1.0 / T)
    Ac[0, 2] = area[2] / (area[0] * T[2])
    Ac[1, 3] = area[3] / (area[1] * T[3])
    Bc = np.array([
        [g1 * k1 / area[0], 0.0],
        [0.0, g2 * k2 / area[1]],
        [0.0, (1.0 - g2) * k2 / area[2]],
        [(1.0 - g1) * k1 / area[3], 0.0],
    ])
    C = np.array([[p["kc"], 0.0, 0.0, 0.0], [0.0, p["kc"], 0.0, 0.0]])
    return Ac, Bc, C
