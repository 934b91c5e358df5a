"""From design to target: the controller as self-contained C99 code, its check against ``simulate``, and the
controller run one sample at a time from Python.

The loop's step (``rust/sim/step.rs``) fixes its arithmetic: every dot product is summed left to right with fused
multiply-adds, ``dot(a, x) = fma(a[n-1], x[n-1], ... fma(a[1], x[1], a[0] * x[0]))``; the observer row starts
from the delayed inputs, then the delayed outputs, then ``A - H C`` times the estimate; ``sat`` is
``min(max(z, -1), 1)`` with the comparisons of x86 ``maxsd``/``minsd``; each switching law's part of it has its own
fixed order (``LawCoefs`` there). :func:`export_c` transcribes that order, for the controller's law, into C with
the coefficients the core prepares (``A - H C``, ``G (I - A)``, ``(G B)^-1``, ``1 / phi``, the law's parameters,
the predictor's ``A^d``) printed as round-trip literals, so that compiled under IEEE double arithmetic without
contraction the C step computes the bits ``simulate`` computes. :class:`Runtime` is the core's own step on one
lane, fed measured outputs.
"""

from __future__ import annotations

import ctypes
import math
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any, Union, cast

import numpy as np
import numpy.typing as npt

from obdsmc import _core, _fixed, _scenario
from obdsmc import _validate as v
from obdsmc._core import ParameterError, ShapeError
from obdsmc._typing import F64
from obdsmc.control import Trajectory, require_controller, simulate
from obdsmc.system import true_plant

__all__ = ["ExportCheck", "FixedPointCheck", "Runtime", "export_c", "fixed_point_check", "verify_export"]

#: The flags :func:`verify_export` compiles with: C99, no contraction of ``a * b + c`` into an FMA the loop does not
#: have, every warning an error.
CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-pedantic", "-Werror")

_SCALARS = {"double": ("double", "fma", ""), "float": ("float", "fmaf", "f")}

PathLike = Union[str, "os.PathLike[str]"]


def _controller_scenario(controller: Any, *, observer_delay: Any, computation_delay: Any, predictor: Any,
                         u_max: Any, xh0: Any) -> _core.Scenario:
    """The scenario of the controller alone (no reference needed), checked as ``simulate`` checks it."""
    ctl = require_controller(controller)
    return _scenario.from_controller(ctl, require_xd=False, observer_delay=observer_delay,
                                     computation_delay=computation_delay, predictor=predictor, u_max=u_max,
                                     xh0=xh0)


#: Each switching law's step in the header comments and the docstring, in the project's notation
#: (``eq(k) = G ((I - A) xp(k) + x_d(k+1) - x_d(k))``, the equivalent control's vector before ``(G B)^-1``).
LAW_EQUATIONS = {
    "boundary_layer": ("the boundary-layer law (3.3) with sat of (3.6), input by input",
                       "u(k) = (G B)^-1 [eq(k) + K sat(s(k) / phi)]"),
    "gao": ("Gao, Wang & Homaifa's reaching law (IEEE Trans. Ind. Electron. 42(2), 1995)",
            "u(k) = (G B)^-1 [eq(k) + (q Ts) s(k) + (epsilon Ts) sgn(s(k))], sgn(0) = 0: "
            "s(k+1) = (1 - q Ts) s(k) - epsilon Ts sgn(s(k)) on an exact model"),
    "su": ("Su, Drakunov & Ozguner's O(T^2) law (IEEE Trans. Autom. Control 45(3), 2000)",
           "u(k) = (G B)^-1 [eq(k) + s(k)] + dh(k), the disturbance estimate dh(k) = (G B)^-1 s(k) + r(k-1) "
           "(dh(0) = 0) and the memory r(k) = u(k) - (G B)^-1 [eq(k) + s(k)] of the limited u(k): "
           "s(k+1) = delta(k) - delta(k-1) on an exact model"),
    "bartoszewicz": ("Bartoszewicz's switching-free reaching law (IEEE Trans. Ind. Electron. 45(4), 1998)",
                     "u(k) = (G B)^-1 [eq(k) + s(k) - s_d(k+1) + (d_lower + d_upper) / 2], the reference "
                     "s_d(k+1) = s(0) max(k* - k - 1, 0) / k* (memory: s(0) and the sample count)"),
    "implicit": ("the implicit (Euler-backward) sign law",
                 "u(k) = (G B)^-1 [eq(k) + proj_[-K, K](s(k))]: s(k+1) = s(k) - proj_[-K, K](s(k)) on an exact "
                 "model"),
    "super_twisting": ("Seeber & Andritsch's implicit super-twisting law (Automatica 173, 2025)",
                       "u(k) = (G B)^-1 [eq(k) + nu(k)], nu(k) = a sgn(zeta) rho - V(k+1) with a = k1 Ts, "
                       "b = k2 Ts^2, the predicted next value zeta(k) = s(k) + V(k) + (s(k) - sigma(k-1)) "
                       "(zeta(0) = s(0) + V(0)), the integrator V(k+1) = V(k) - proj_[-b, b](zeta), "
                       "rho = 2 c / (a + sqrt(a^2 + 4 c)), c = max(|zeta| - b, 0), and the prediction "
                       "sigma(k) = s(k) - nu(k) (memory: V and sigma); where a limit clips any input, the applied "
                       "nu_a = G B u(k) - eq(k) conditions them: V(k+1) = V(k) - proj_[-b, b](nu_a + V(k)), "
                       "sigma(k) = s(k) - nu_a"),
}


def _coefficients(sc: _core.Scenario) -> dict[str, Any]:
    """The core's prepared coefficients of the scenario's controller and its law's parameters, as the loop's step
    reads them.

    ``_core.controller_coefficients`` prepares the tables of the boundary-layer law and refuses another law; the
    tables it prepares (``A - H C``, ``G (I - A)``, ``(G B)^-1``, ``K``, ``1 / phi``, ...) do not depend on the law
    (``Loop::new`` computes them from the design and the delays alone), so they are taken from the scenario with
    its law set aside, after the core has checked the law's parameters as the loop runs them (the controller
    runtime, the loop's own step on one lane, validates the full scenario). The law's parameters are the
    scenario's values, which the core reads as they are: ``q_ts`` (``q_i Ts``), ``epsilon_ts``, ``d_lower``,
    ``d_upper``, ``k1_ts`` (``k_1,i Ts``), ``k2_ts2`` (``k_2,i Ts^2``) (``m`` values each) and ``reaching_steps``.
    """
    law = str(sc["law"])
    if law == "boundary_layer":
        coef = dict(_core.controller_coefficients(sc))
    else:
        _core.ControllerRuntime(sc)  # the core's checks of the full scenario, law included
        plain = dict(sc)
        plain.update(law="boundary_layer", q_ts=None, epsilon_ts=None, d_lower=None, d_upper=None,
                     reaching_steps=None, k1_ts=None, k2_ts2=None)
        coef = dict(_core.controller_coefficients(cast("_core.Scenario", plain)))
    m = int(coef["m"])
    keys = cast("dict[str, Any]", sc)

    def per_input(key: str) -> F64:
        return np.broadcast_to(np.asarray(keys[key], dtype=np.float64), (m,)).copy()

    coef["law"] = law
    running = _running(np.asarray(coef["A"]), np.asarray(coef["B"]), int(coef["predict"])) if coef["predict"] else None
    coef["running"] = running is not None
    if running is not None:
        coef["AD"], coef["ADB"] = running
    if law == "gao":
        coef["q_ts"], coef["epsilon_ts"] = per_input("q_ts"), per_input("epsilon_ts")
    elif law == "bartoszewicz":
        lower, upper = per_input("d_lower"), per_input("d_upper")
        coef["d_lower"], coef["d_upper"] = lower, upper
        # the step's 0.5 (d_l + d_u), one IEEE sum and one exact halving, the same in NumPy
        coef["mid"] = 0.5 * (lower + upper)
        coef["reaching_steps"] = min(int(keys["reaching_steps"]), 2**64 - 1)
    elif law == "super_twisting":
        coef["k1_ts"], coef["k2_ts2"] = per_input("k1_ts"), per_input("k2_ts2")
    return coef


#: From this observer delay on, with ``||A^d||_inf <= RUNNING_MAX_GROWTH``, the core's predictor keeps its sum
#: running (``rust/sim/predictor.rs``: ``RUNNING_FROM``, ``MAX_GROWTH``).
RUNNING_FROM = 4
RUNNING_MAX_GROWTH = 1e4


def _fma(a: float, b: float, c: float) -> float:
    """``a * b + c`` rounded once, as IEEE ``fusedMultiplyAdd`` (round to nearest, even): the exact rational
    value, correctly rounded by Python's integer division (``math.fma`` arrived in Python 3.13). An exact zero
    takes IEEE's sign: ``-0`` only when the product is a zero of negative sign and ``c`` is ``-0``. A non-finite
    operand gives a non-finite result, as the hardware's would (the caller refuses it)."""
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        return a * b + c
    exact = Fraction(a) * Fraction(b) + Fraction(c)
    if exact == 0:
        if (a == 0 or b == 0) and c == 0:
            negative_product = (math.copysign(1.0, a) < 0) != (math.copysign(1.0, b) < 0)
            if negative_product and math.copysign(1.0, c) < 0:
                return -0.0
        return 0.0
    try:
        return float(exact)
    except OverflowError:
        return math.inf if exact > 0 else -math.inf


def _matmul(x: list[float], y: list[float], r: int, s: int, t: int) -> list[float]:
    """``x y`` of row-major ``r x s`` and ``s x t`` matrices as the core's predictor computes it: each entry
    ``x[i, 0] y[0, j]``, then ``fma(x[i, l], y[l, j], .)`` for ``l = 1 ... s-1``."""
    out = [0.0] * (r * t)
    for i in range(r):
        for j in range(t):
            acc = x[i * s] * y[j]
            for k in range(1, s):
                acc = _fma(x[i * s + k], y[k * t + j], acc)
            out[i * t + j] = acc
    return out


def _running(a: F64, b: F64, d: int) -> tuple[list[float], list[float]] | None:
    """``A^d`` and ``A^d B`` (row-major) of the predictor's running sum, bit for bit as ``Running::new`` computes
    them (repeated squaring, a fixed sequence of products), or ``None`` where the core runs the direct sum
    (``d < RUNNING_FROM``, or ``||A^d||_inf`` over ``RUNNING_MAX_GROWTH`` or not finite)."""
    if d < RUNNING_FROM:
        return None
    n, m = b.shape
    av, bv = [float(x) for x in a.reshape(-1)], [float(x) for x in b.reshape(-1)]
    result: list[float] | None = None
    pw, e = av, d
    while True:
        if e & 1:
            result = list(pw) if result is None else _matmul(result, pw, n, n, n)
        e >>= 1
        if e == 0:
            break
        pw = _matmul(pw, pw, n, n, n)
    assert result is not None
    growth = 0.0
    for i in range(n):
        row = 0.0
        for x in result[i * n:(i + 1) * n]:
            row += abs(x)
        if math.isnan(row) or math.isnan(growth):
            growth = math.nan
        else:
            growth = max(growth, row)
    if not growth <= RUNNING_MAX_GROWTH:
        return None
    return result, _matmul(result, bv, n, n, m)


def _literal(x: float, scalar: str) -> str:
    """``x`` as a C literal that reads back to the same value: the shortest round-trip decimal (Python's ``repr``
    for double, NumPy's float32 formatting for float, with the ``f`` suffix)."""
    if scalar == "double":
        text = repr(float(x))
    else:
        text = str(np.float32(x)) + "f"
    if not re.fullmatch(r"-?[0-9.]+(e[-+]?[0-9]+)?f?", text):
        raise ParameterError(f"a coefficient ({x!r}) has no finite C literal in {scalar}")
    return text


def _array(name: str, values: Any, scalar: str, real: str) -> str:
    flat = np.asarray(values, dtype=np.float64).reshape(-1)
    body = ",\n    ".join(", ".join(_literal(x, scalar) for x in flat[i:i + 4]) for i in range(0, len(flat), 4))
    return f"static const {real} {name}[{len(flat)}] = {{\n    {body}\n}};\n"


def _dot(out: str, coef: str, row: str, vec: str, length: str, fma: str, indent: str, *, acc: bool = False) -> str:
    """C lines for ``out = dot(coef[row ...], vec)`` in the loop's order (``acc``: continue into ``out``)."""
    if acc:
        return (f"{indent}for (j = 0; j < {length}; ++j) {{\n"
                f"{indent}    {out} = {fma}({coef}[{row} + j], {vec}[j], {out});\n{indent}}}\n")
    return (f"{indent}{out} = {coef}[{row}] * {vec}[0];\n"
            f"{indent}for (j = 1; j < {length}; ++j) {{\n"
            f"{indent}    {out} = {fma}({coef}[{row} + j], {vec}[j], {out});\n{indent}}}\n")


def export_c(controller: Any, path: PathLike, *, name: str = "obdsmc_ctl", scalar: str = "double",
             observer_delay: int = 0, computation_delay: int = 0, predictor: bool = False,
             u_max: float | npt.ArrayLike | None = None, xh0: npt.ArrayLike | None = None,
             ranges: Any = None, margin: float = 4.0) -> tuple[Path, Path]:
    """Write the controller as a self-contained C99 header and source, ``NAME.h`` and ``NAME.c`` in ``path``.

    The code computes one sample of exactly the loop :func:`obdsmc.simulate` runs, without the plant: from the
    measurement ``y(k)`` and the desired states ``x_d(k)``, ``x_d(k+1)``,

    * the observer (3.2) in prediction form, for ``k >= 1``:
      ``xh(k) = (A - H C) xh(k-1) + B u_c(k-1-d) + H y(k-1-d)`` (``d = observer_delay``, zero before ``k = 0``,
      ``u_c(k) = u(k - d_c)`` the applied input under the computational delay ``d_c = computation_delay``);
    * with ``predictor=True``, ``xp(k) = A^d xh(k) + sum_j A^(d-1-j) B u_c(k-d+j)``, else ``xp(k) = xh(k)``
      (from ``d = 4`` on, with ``||A^d||_inf <= 1e4``, the sum kept running and re-anchored every ``d`` samples,
      as the core keeps it: ``A^d`` and ``A^d B`` are tables of the code);
    * ``s(k) = G (x_d(k) - xp(k))`` and the controller's switching law (``controller.law``), with
      ``eq(k) = G ((I - A) xp(k) + x_d(k+1) - x_d(k))`` and input by input:

      - ``"boundary_layer"``, the law (3.3): ``u(k) = (G B)^-1 [eq(k) + K sat(s(k) / phi)]``, ``sat`` of (3.6);
      - ``"gao"``: ``u(k) = (G B)^-1 [eq(k) + (q Ts) s(k) + (epsilon Ts) sgn(s(k))]`` (``sgn(0) = 0``);
      - ``"su"``: ``u(k) = (G B)^-1 [eq(k) + s(k)] + dh(k)``, ``dh(k) = (G B)^-1 s(k) + r(k-1)`` (``dh(0) = 0``),
        the memory ``r(k) = u(k) - (G B)^-1 [eq(k) + s(k)]`` of the limited ``u(k)``;
      - ``"bartoszewicz"``: ``u(k) = (G B)^-1 [eq(k) + s(k) - s_d(k+1) + (d_lower + d_upper) / 2]``,
        ``s_d(k+1) = s(0) max(k* - k - 1, 0) / k*`` (memory: ``s(0)`` and the sample count, held at ``k*``);
      - ``"implicit"``: ``u(k) = (G B)^-1 [eq(k) + proj_[-K, K](s(k))]``;
      - ``"super_twisting"``: ``u(k) = (G B)^-1 [eq(k) + nu(k)]``, ``nu = a sgn(zeta) rho - V(k+1)`` with
        ``a = k1 Ts``, ``b = k2 Ts^2``, ``zeta(k) = s(k) + V(k) + (s(k) - sigma(k-1))`` (``zeta(0) = s(0)``),
        ``V(k+1) = V(k) - proj_[-b, b](zeta)``, ``rho = 2 c / (a + sqrt(a^2 + 4 c))``,
        ``c = max(|zeta| - b, 0)``, ``sigma(k) = s(k) - nu(k)``; under a limit, at a sample where any input
        clips, the applied ``nu_a = G B u(k) - eq(k)`` conditions the memories of every input:
        ``V(k+1) = V(k) - proj_[-b, b](nu_a + V(k))``, ``sigma(k) = s(k) - nu_a``;

      then ``|u_i| <= u_max_i``. A law's memory lives in ``NAME_state`` (``r``; ``s0`` and ``k``; ``V`` and
      ``sigma``), and the header names the law (``NAME_LAW``) and states its equations and parameters.

    The API, with ``NAME`` the given name (``NAME_REAL`` is ``double`` or ``float``)::

        #define NAME_N ..., NAME_M ..., NAME_P ...      /* order, inputs, outputs */
        typedef struct { ... } NAME_state;              /* estimate, delay lines; no heap */
        void NAME_init(NAME_state *st);                 /* k = 0, xh(0) = xh0 */
        void NAME_step(NAME_state *st, const NAME_real y[NAME_P], const NAME_real xd_k[NAME_N],
                       const NAME_real xd_k1[NAME_N], NAME_real u[NAME_M]);
        void NAME_applied(const NAME_state *st, NAME_real u[NAME_M]);  /* u_c(k) = u(k - d_c) */

    ``NAME_step`` writes ``u(k)`` (after the limits; the computational delay is the target's: the observer
    accounts for it) and leaves ``s(k)`` in ``st->s``. As in ``simulate``, ``xd_k`` is read at the first sample
    only; afterwards ``G x_d(k)`` is carried from the previous sample's ``xd_k1``. An unseen plant-input delay
    (``input_delay`` of ``simulate``) belongs to the plant and has no part in the controller.

    Every coefficient is a literal that reads back to the double the Rust core prepared (``A - H C``,
    ``G (I - A)``, ``(G B)^-1``, ``1 / phi``, ``A``, ``B``, ``H``, ``G``, ``K``, ``u_max``; rounded to float for
    ``scalar="float"``), and the arithmetic is the loop's own order with ``fma`` where the core fuses. With
    ``scalar="double"``, compiled for IEEE double arithmetic without contraction or fast math
    (``-std=c99 -ffp-contract=off``, never ``-ffast-math``; the source refuses to compile under
    ``__FAST_MATH__`` or an excess-precision ``FLT_EVAL_METHOD``), the step is bit-identical to ``simulate``
    (:func:`verify_export` checks it). It needs ``<math.h>`` for ``fma`` (``fmaf``) only, and for the
    super-twisting law ``sqrt`` and ``fabs`` (``sqrtf``, ``fabsf``), which IEEE 754 and C99 round correctly.

    Parameters
    ----------
    controller : Controller
        The design, ``m >= 1`` inputs and ``p >= 1`` outputs.
    path : str or os.PathLike
        The directory to write to (created if missing).
    name : str, optional
        The C prefix and file name: an identifier (letters, digits, ``_``, not starting with a digit).
    scalar : {"double", "float", "q31", "q15"}, optional
        The arithmetic of the generated code: IEEE double or single, or fixed point of 32 or 16 bits
        (``int32_t``/``int16_t`` signals with 64-bit saturating accumulation; the scaling and the headroom of
        every signal entry in the header's comment and as ``NAME_Y_FRAC_i``, ``NAME_XD_FRAC_i``,
        ``NAME_U_FRAC_i`` macros; see :func:`fixed_point_check` for the arithmetic and its error). Double and
        float run every law; fixed point runs ``"boundary_layer"``, ``"gao"``, ``"su"`` and ``"implicit"`` and
        refuses ``"bartoszewicz"`` (its reference's ratio changes every sample: a division outside the
        fixed-point scheme) and ``"super_twisting"`` (a square root and a division by a signal every sample).
    observer_delay, computation_delay : int, optional
        Late observer data ``d`` and the computational (seen) plant-input delay ``d_c``, as in ``simulate``.
    predictor : bool, optional
        The predicting observer, as in ``simulate``.
    u_max : float or array_like, shape (m,), optional
        Actuator limits, one number for every input or one per input.
    xh0 : array_like, shape (n,), optional
        The initial estimate ``NAME_init`` sets (default zero).
    ranges : Trajectory, optional
        For fixed point (``scalar="q31"`` or ``"q15"``, required there): a run of the loop under the same
        options, whose signal ranges set the scaling of every signal entry (see :func:`fixed_point_check`).
    margin : float, optional
        Fixed point: the headroom, the largest representable value of each signal entry over the largest on
        ``ranges`` (default 4, two bits).

    Returns
    -------
    header, source : pathlib.Path
        The files written.

    Raises
    ------
    ParameterError
        ``controller`` not a :class:`~obdsmc.Controller`, ``name`` not a C identifier, an unknown ``scalar``, bad
        delays or limits (as ``simulate`` names them); fixed point for Bartoszewicz's law or the super-twisting
        law (naming ``scalar`` and the law).
    ShapeError, NonFiniteError
        ``u_max`` or ``xh0`` of the wrong length or not finite.

    Examples
    --------
    >>> import tempfile, numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> ctl = obdsmc.Controller(m, obdsmc.lqsmc(m, np.diag([5.0, 100])),
    ...                         obdsmc.observer_gain(m, [0.506 + 0.739j, 0.506 - 0.739j]), 0.25, 1.0)
    >>> out = tempfile.mkdtemp()
    >>> h, c = obdsmc.export_c(ctl, out, name="beam", observer_delay=1, u_max=2.0)
    >>> h.name, c.name
    ('beam.h', 'beam.c')
    >>> "#define BEAM_N 2" in h.read_text() and "void beam_step(beam_state *st" in h.read_text()
    True
    """
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise ParameterError(f"name: must be a C identifier (letters, digits and _, not starting with a digit), "
                             f"got {name!r}")
    if scalar not in _SCALARS and scalar not in _fixed.WORDS:
        raise ParameterError(f"scalar: must be one of {sorted(_SCALARS) + sorted(_fixed.WORDS)}, got {scalar!r}")
    sc = _controller_scenario(controller, observer_delay=observer_delay, computation_delay=computation_delay,
                              predictor=predictor, u_max=u_max, xh0=xh0)
    coef = _coefficients(sc)
    ctl = controller
    n = int(coef["n"])
    x0 = np.zeros(n) if sc["xh0"] is None else sc["xh0"]
    if scalar in _fixed.WORDS:
        _fixed.require_law(str(coef["law"]), scalar)
        plan = _fixed_plan(ctl, coef, ranges, scalar, margin, x0)
        header, source = _fixed.render(plan, name, _about(coef, ctl))
    else:
        header, source = _render(coef, ctl, name, scalar, x0)
    out = Path(path)
    out.mkdir(parents=True, exist_ok=True)
    h, c = out / f"{name}.h", out / f"{name}.c"
    h.write_text(header, encoding="utf-8")
    c.write_text(source, encoding="utf-8")
    return h, c


def _about(coef: dict[str, Any], ctl: Any) -> str:
    """The header comment's lines on the design and the options."""
    n, m, p = int(coef["n"]), int(coef["m"]), int(coef["p"])
    d, dc, predict = int(coef["observer_delay"]), int(coef["computation_delay"]), int(coef["predict"])
    model = ctl.model
    return (f" * Generated by obdsmc {_core.__version__} from the design of the model "
            f"{model.name or '(unnamed)'}\n"
            f" * (Ts = {model.Ts!r} s): n = {n} states, m = {m} input(s), p = {p} output(s); observer delay d = {d},\n"
            f" * computational delay d_c = {dc}, predictor "
            f"{('on (running sum)' if coef.get('running') else 'on') if predict else 'off'}, actuator limits "
            f"{'on' if coef['u_max'] is not None else 'off'}.\n"
            + _law_lines(coef))


def _law_lines(coef: dict[str, Any]) -> str:
    """The header comment's lines on the switching law: its name, its equations and its parameters."""
    law = str(coef.get("law", "boundary_layer"))
    what, equation = LAW_EQUATIONS[law]
    lines = [f"Switching law {law!r}: {what},"]
    words = f"{equation}, with eq(k) = G ((I - A) xp(k) + x_d(k+1) - x_d(k)) and s(k) = G (x_d(k) - xp(k))".split()
    line = ""
    for w in words:
        if len(line) + len(w) + 1 > 112:
            lines.append(line)
            line = "  " + w
        else:
            line = f"{line} {w}" if line else "  " + w
    lines.append(line + ";")
    fmt = np.array2string
    if law == "gao":
        lines.append(f"  q Ts = {fmt(coef['q_ts'], separator=', ')}, epsilon Ts = "
                     f"{fmt(coef['epsilon_ts'], separator=', ')}")
    elif law == "bartoszewicz":
        lines.append(f"  d_lower = {fmt(coef['d_lower'], separator=', ')}, d_upper = "
                     f"{fmt(coef['d_upper'], separator=', ')}, k* = {coef['reaching_steps']}")
    elif law == "super_twisting":
        lines.append(f"  a = k1 Ts = {fmt(coef['k1_ts'], separator=', ')}, b = k2 Ts^2 = "
                     f"{fmt(coef['k2_ts2'], separator=', ')}")
    lines.append("  then |u_i(k)| <= u_max_i where limited.")
    return "".join(f" * {line}\n" for line in lines)


def _render(coef: dict[str, Any], ctl: Any, name: str, scalar: str, xh0: F64) -> tuple[str, str]:
    """The header and the source (see :func:`export_c`)."""
    real, fma, suffix = _SCALARS[scalar]
    P = name.upper()
    n, m, p = int(coef["n"]), int(coef["m"]), int(coef["p"])
    d, dc, predict = int(coef["observer_delay"]), int(coef["computation_delay"]), int(coef["predict"])
    limited = coef["u_max"] is not None

    def lit(x: float) -> str:
        return _literal(x, scalar)

    about = _about(coef, ctl)
    law = str(coef.get("law", "boundary_layer"))
    math_more = f", fabs{suffix} and sqrt{suffix}" if law == "super_twisting" else ""
    st_note = ("\n * The super-twisting law's rho = (2 c) / (a + sqrt(a a + 4 c)) is the core's one division and square"
               "\n * root, both correctly rounded." if law == "super_twisting" else "")
    zero = lit(0.0)
    kstar = f"{P}_REACHING_STEPS"
    law_macros = (f"#define {kstar} {coef['reaching_steps']}ULL  /* k*, the samples the reference takes */\n"
                  if law == "bartoszewicz" else "")
    law_fields = {
        "su": f"    {name}_real r[{P}_M];                         /* r(k-1): u(k-1) - (G B)^-1 [eq(k-1) + s(k-1)] */\n",
        "bartoszewicz": (f"    {name}_real s0[{P}_M];                        /* s(0), the reference's start */\n"
                         f"    unsigned long long k;                          /* the sample count, held at k* */\n"),
        "super_twisting": (f"    {name}_real V[{P}_M];                         /* the integrator V(k) */\n"
                           f"    {name}_real sigma[{P}_M];                     /* sigma(k-1), the prediction of s(k) */\n"),
    }.get(law, "")
    law_init = {
        "su": f"        st->r[i] = {zero};\n",
        "bartoszewicz": f"        st->s0[i] = {zero};\n",
        "super_twisting": f"        st->V[i] = {zero};\n        st->sigma[i] = {zero};\n",
    }.get(law, "")
    if law == "bartoszewicz":
        law_init_once = "    st->k = 0;\n"
    else:
        law_init_once = ""
    run_fields = run_init = ""
    if coef.get("running"):
        run_fields = (f"    {name}_real sum[{P}_N];                       /* the predictor's running sum S(k) */\n"
                      f"    unsigned int phase;                            /* k mod d */\n")
        run_init = (f"    st->phase = 0;\n    for (i = 0; i < {P}_N; ++i) {{\n        st->sum[i] = {zero};\n    }}\n")
    header = f"""/*
 * {name}.h: the observer-based discrete sliding mode controller, one sample at a time.
 *
{about} *
 * Arithmetic: {real}. Compile as C99 with IEEE arithmetic and no contraction of a*b+c into fused operations
 * (gcc/clang: -std=c99 -ffp-contract=off; never -ffast-math); link with the math library for {fma}{math_more}.
{' * With double, every sample is bit-identical to obdsmc.simulate.' if scalar == 'double'
 else ' * With float, the step follows the loop in single precision (obdsmc.verify_export measures it).'}
 *
 * xd_k is read at the first sample only: afterwards G x_d(k) is carried from the previous xd_k1.
 */
#ifndef {P}_H
#define {P}_H

#define {P}_N {n}  /* model order */
#define {P}_M {m}  /* inputs */
#define {P}_P {p}  /* outputs */
#define {P}_OBSERVER_DELAY {d}
#define {P}_COMPUTATION_DELAY {dc}
#define {P}_PREDICT {predict}  /* samples the predictor propagates */
#define {P}_OBS_SLOTS {d + 1}
#define {P}_IN_SLOTS {dc + 1}
#define {P}_LAW "{law}"  /* the switching law */
{law_macros}
typedef {real} {name}_real;

typedef struct {{
    int started;                                   /* 0 before the first sample */
    unsigned int obs_head;                         /* oldest slot of the observer lines */
    unsigned int in_head;                          /* next slot of the input line */
    {name}_real xh[{P}_N];                        /* the observer's estimate xh(k) */
    {name}_real gxd[{P}_M];                       /* G x_d(k+1), carried to the next sample */
    {name}_real s[{P}_M];                         /* the sliding variables s(k) of the last sample */
{law_fields}{run_fields}    {name}_real u_obs[{P}_OBS_SLOTS * {P}_M];     /* u_c(k-1) ... u_c(k-1-d) */
    {name}_real y_obs[{P}_OBS_SLOTS * {P}_P];     /* y(k-1) ... y(k-1-d) */
    {name}_real u_in[{P}_IN_SLOTS * {P}_M];       /* u(k) ... u(k-d_c) */
}} {name}_state;

/* k = 0: the initial estimate, empty delay lines. */
void {name}_init({name}_state *st);

/* Sample k: the control u(k) (after the limits) from the measurement y(k) and the desired states x_d(k),
 * x_d(k+1); s(k) is left in st->s. */
void {name}_step({name}_state *st, const {name}_real y[{P}_P], const {name}_real xd_k[{P}_N],
{' ' * (len(name) + 10)}const {name}_real xd_k1[{P}_N], {name}_real u[{P}_M]);

/* After a step: the applied input u_c(k) = u(k - d_c) (u(k) itself without a computational delay). */
void {name}_applied(const {name}_state *st, {name}_real u[{P}_M]);

#endif /* {P}_H */
"""
    law = str(coef.get("law", "boundary_layer"))
    arrays = [("F", coef["F"], "A - H C"), ("B", coef["B"], "B"), ("H", coef["H"], "H"), ("G", coef["G"], "G"),
              ("GM", coef["GM"], "G (I - A)"), ("INV_GB", coef["inv_GB"], "(G B)^-1")]
    # only the tables the law reads (an unused static table is a warning, and -Werror)
    arrays += {"boundary_layer": [("K", coef["K"], "K"), ("INV_PHI", coef["inv_phi"], "1 / phi")],
               "gao": [("QT", coef.get("q_ts"), "q Ts (the reaching law's rate)"),
                       ("ET", coef.get("epsilon_ts"), "epsilon Ts (the reaching law's switching gain)")],
               "su": [],
               "bartoszewicz": [("MID", coef.get("mid"), "(d_lower + d_upper) / 2, as 0.5 (d_lower + d_upper)")],
               "implicit": [("K", coef["K"], "K (the projection's bound)")],
               "super_twisting": [("K1T", coef.get("k1_ts"), "a = k1 Ts (the super-twisting law's root gain)"),
                                  ("K2T2", coef.get("k2_ts2"), "b = k2 Ts^2 (the super-twisting law's band)")]}[law]
    arrays.append(("XH0", xh0, "the initial estimate"))
    if predict:
        arrays.insert(1, ("A", coef["A"], "A (the predictor)"))
    if coef.get("running"):
        arrays.insert(2, ("AD", coef["AD"], "A^d (the predictor's running sum)"))
        arrays.insert(3, ("NEG_ADB", [-x for x in coef["ADB"]], "-(A^d B) (the predictor's running sum)"))
    if limited:
        arrays.append(("U_MAX", coef["u_max"], "the actuator limits"))
    tables = "\n".join(f"/* {what} */\n" + _array(key, val, scalar, real) for key, val, what in arrays)
    eval_ok = "FLT_EVAL_METHOD != 0" if scalar == "float" else "FLT_EVAL_METHOD != 0 && FLT_EVAL_METHOD != 1"
    one, lo = lit(1.0), lit(-1.0)
    obs = (f"    if (st->started) {{\n"
           f"        /* the observer (3.2): delayed inputs, delayed outputs, then (A - H C) xh(k-1) */\n"
           f"        const {real} *uo = &st->u_obs[st->obs_head * {P}_M];\n"
           f"        const {real} *yo = &st->y_obs[st->obs_head * {P}_P];\n"
           f"        for (i = 0; i < {P}_N; ++i) {{\n"
           + _dot("acc", "B", f"i * {P}_M", "uo", f"{P}_M", fma, "            ")
           + _dot("acc", "H", f"i * {P}_P", "yo", f"{P}_P", fma, "            ", acc=True)
           + _dot("acc", "F", f"i * {P}_N", "st->xh", f"{P}_N", fma, "            ", acc=True)
           + f"            t[i] = acc;\n        }}\n"
           f"        for (i = 0; i < {P}_N; ++i) {{\n            st->xh[i] = t[i];\n        }}\n    }}\n")
    running = bool(coef.get("running"))
    tail_extra = ""
    if running:
        def slot(var: str, head: str, q: str, ind: str = "        ") -> str:
            return (f"{ind}{var} = {head} + {q};\n"
                    f"{ind}if ({var} >= {P}_OBS_SLOTS) {{\n{ind}    {var} -= {P}_OBS_SLOTS;\n{ind}}}\n")

        pred = (f"    /* the predictor, xp(k) = A^d xh(k) + S(k) with the running sum\n"
                f"     * S(k) = sum_j A^(d-1-j) B u_c(k-d+j) (obdsmc rust/sim/predictor.rs), recomputed directly at\n"
                f"     * every multiple of d */\n"
                f"    if (st->phase == 0) {{\n        const {real} *uc;\n"
                + slot("idx", "st->obs_head", "1")
                + f"        uc = &st->u_obs[idx * {P}_M];\n        for (i = 0; i < {P}_N; ++i) {{\n"
                + _dot("acc", "B", f"i * {P}_M", "uc", f"{P}_M", fma, "            ")
                + f"            st->sum[i] = acc;\n        }}\n"
                f"        for (q = 2; q <= {P}_PREDICT; ++q) {{\n"
                + slot("idx", "st->obs_head", "q", "            ")
                + f"            uc = &st->u_obs[idx * {P}_M];\n            for (i = 0; i < {P}_N; ++i) {{\n"
                + _dot("acc", "A", f"i * {P}_N", "st->sum", f"{P}_N", fma, "                ")
                + _dot("acc", "B", f"i * {P}_M", "uc", f"{P}_M", fma, "                ", acc=True)
                + f"                t[i] = acc;\n            }}\n"
                f"            for (i = 0; i < {P}_N; ++i) {{\n                st->sum[i] = t[i];\n            }}\n"
                f"        }}\n    }}\n"
                f"    for (i = 0; i < {P}_N; ++i) {{\n"
                + _dot("acc", "AD", f"i * {P}_N", "st->xh", f"{P}_N", fma, "        ")
                + f"        z[i] = acc + st->sum[i];\n    }}\n    est = z;\n")
        est_decl = f"    {real} z[{P}_N];\n    unsigned int q, idx;\n    const {real} *est;\n"
        tail_extra = (f"    /* the running sum, S(k+1) = A S(k) + B u_c(k) - (A^d B) u_c(k-d), unless k + 1 is a\n"
                      f"     * multiple of d */\n"
                      f"    if (st->phase + 1 != {P}_PREDICT) {{\n"
                      f"        const {real} *uc = &st->u_obs[oh * {P}_M], *uo;\n"
                      + slot("idx", "oh", "1")
                      + f"        uo = &st->u_obs[idx * {P}_M];\n        for (i = 0; i < {P}_N; ++i) {{\n"
                      + _dot("acc", "A", f"i * {P}_N", "st->sum", f"{P}_N", fma, "            ")
                      + _dot("acc", "B", f"i * {P}_M", "uc", f"{P}_M", fma, "            ", acc=True)
                      + _dot("acc", "NEG_ADB", f"i * {P}_M", "uo", f"{P}_M", fma, "            ", acc=True)
                      + f"            t[i] = acc;\n        }}\n"
                      f"        for (i = 0; i < {P}_N; ++i) {{\n            st->sum[i] = t[i];\n        }}\n    }}\n"
                      f"    st->phase = st->phase + 1 == {P}_PREDICT ? 0 : st->phase + 1;\n")
    elif predict:
        pred = (f"    /* the predictor: xh(k) propagated {P}_PREDICT samples with u_c(k-d) ... u_c(k-1) */\n"
                f"    for (i = 0; i < {P}_N; ++i) {{\n        z[i] = st->xh[i];\n    }}\n"
                f"    for (q = 1; q <= {P}_PREDICT; ++q) {{\n"
                f"        unsigned int idx = st->obs_head + q;\n"
                f"        const {real} *uc;\n"
                f"        if (idx >= {P}_OBS_SLOTS) {{\n            idx -= {P}_OBS_SLOTS;\n        }}\n"
                f"        uc = &st->u_obs[idx * {P}_M];\n"
                f"        for (i = 0; i < {P}_N; ++i) {{\n"
                + _dot("acc", "A", f"i * {P}_N", "z", f"{P}_N", fma, "            ")
                + _dot("acc", "B", f"i * {P}_M", "uc", f"{P}_M", fma, "            ", acc=True)
                + f"            t[i] = acc;\n        }}\n"
                f"        for (i = 0; i < {P}_N; ++i) {{\n            z[i] = t[i];\n        }}\n    }}\n"
                f"    est = z;\n")
        est_decl = f"    {real} z[{P}_N];\n    unsigned int q;\n    const {real} *est;\n"
    else:
        pred = "    est = st->xh;\n"
        est_decl = f"    const {real} *est;\n"
    limit = (f"        ui = ui > -U_MAX[i] ? ui : -U_MAX[i];\n        ui = ui < U_MAX[i] ? ui : U_MAX[i];\n"
             if limited else "")
    eq = "(gm + (gxd1 - st->gxd[i]))"
    law_locals = {"boundary_layer": ", zi", "implicit": ", zi", "gao": ", sg",
                  "super_twisting": ", eqi, vi, zeta, pj, v1, cz, rho, nu"}.get(law, "")
    sqrt, fabs = f"sqrt{suffix}", f"fabs{suffix}"
    two, four = lit(2.0), lit(4.0)
    # the super-twisting law's V(k) and eq(k), kept for the conditioning under a limit
    st_keep = "        vold[i] = vi;\n        eqs[i] = eqi;\n" if limited else ""
    # each law's vector before (G B)^-1, in the step's order (rust/sim/step.rs, the match on the law)
    law_channel = {
        "boundary_layer": (f"        zi = si * INV_PHI[i];\n        zi = zi > {lo} ? zi : {lo};\n"
                           f"        zi = zi < {one} ? zi : {one};\n"
                           f"        pre[i] = {fma}(K[i], zi, {eq[1:-1]});\n"),
        "gao": (f"        /* sgn(s_i): +1, -1, or 0 */\n"
                f"        sg = si > {zero} ? {one} : ({zero} > si ? {lo} : {zero});\n"
                f"        pre[i] = {fma}(ET[i], sg, {fma}(QT[i], si, {eq}));\n"),
        "su": f"        /* towards s(k+1) = 0; the estimate is added after (G B)^-1 */\n        pre[i] = {eq} + si;\n",
        "bartoszewicz": (f"        if (!st->started) {{\n            st->s0[i] = si;\n        }}\n"
                         f"        /* s_d(k+1) = s(0) c_k */\n"
                         f"        pre[i] = {fma}(-ck, st->s0[i], {eq} + si) + MID[i];\n"),
        "implicit": (f"        /* proj_[-K, K](s_i) */\n        zi = {zero} - K[i];\n        zi = si > zi ? si : zi;\n"
                     f"        zi = zi < K[i] ? zi : K[i];\n        pre[i] = zi + {eq};\n"),
        "super_twisting": (
            f"        eqi = {eq[1:-1]};\n"
            f"        /* zeta(k) = s(k) + V(k) + dh(k-1), dh(k-1) = s(k) - sigma(k-1) (dh(-1) = 0) */\n"
            f"        vi = st->V[i];\n"
            f"        if (st->started) {{\n            zeta = (si + vi) + (si - st->sigma[i]);\n"
            f"        }} else {{\n            zeta = si + vi;\n        }}\n"
            f"        /* V(k+1) = V(k) - proj_[-b, b](zeta) */\n"
            f"        pj = {zero} - K2T2[i];\n        pj = zeta > pj ? zeta : pj;\n"
            f"        pj = pj < K2T2[i] ? pj : K2T2[i];\n        v1 = vi - pj;\n"
            f"        /* rho = 2 c / (a + sqrt(a a + 4 c)), c = max(|zeta| - b, 0): rho^2 + a rho = c */\n"
            f"        cz = {fabs}(zeta) - K2T2[i];\n        cz = cz > {zero} ? cz : {zero};\n"
            f"        rho = ({two} * cz) / (K1T[i] + {sqrt}(K1T[i] * K1T[i] + {four} * cz));\n"
            f"        /* nu = a sgn(zeta) rho - V(k+1), sigma(k) = s(k) - nu */\n"
            f"        nu = K1T[i] * (zeta > {zero} ? rho : {zero} - rho) - v1;\n"
            f"        st->V[i] = v1;\n        st->sigma[i] = si - nu;\n"
            f"{st_keep}"
            f"        pre[i] = eqi + nu;\n"),
    }[law]
    law_pre = ""
    law_post = ""
    if law == "bartoszewicz":
        # c_k = max(k* - k - 1, 0) / k* in double, as the core computes it
        law_pre = (f"    /* c_k = max(k* - k - 1, 0) / k* (the count is held at k*, where c_k is 0) */\n"
                   f"    rem = {kstar} - st->k;\n"
                   f"    ck = ({real})((double)(rem > 0 ? rem - 1 : 0) / (double){kstar});\n")
        law_post = f"    if (st->k < {kstar}) {{\n        ++st->k;\n    }}\n"
    if law == "su":
        law_u = (f"    /* a = (G B)^-1 (eq + s), u = a + dh with dh(k) = (G B)^-1 s(k) + r(k-1) (dh(0) = 0), the\n"
                 f"     * limits, then r(k) = u(k) - a */\n"
                 f"    for (i = 0; i < {P}_M; ++i) {{\n        {real} a, dh, ui;\n"
                 + _dot("a", "INV_GB", f"i * {P}_M", "pre", f"{P}_M", fma, "        ")
                 + f"        if (st->started) {{\n"
                 + _dot("dh", "INV_GB", f"i * {P}_M", "st->s", f"{P}_M", fma, "            ")
                 + f"            ui = a + (dh + st->r[i]);\n        }} else {{\n            ui = a;\n        }}\n"
                 + limit
                 + f"        st->r[i] = ui - a;\n        u[i] = ui;\n        st->u_in[st->in_head * {P}_M + i] = ui;\n"
                   f"    }}\n")
    elif law == "super_twisting" and limited:
        law_u = (f"    /* u(k) = (G B)^-1 pre, then the limits, into the input line; clipped sums |u_i - clip(u_i)| */\n"
                 f"    clipped = {zero};\n"
                 f"    for (i = 0; i < {P}_M; ++i) {{\n        {real} ui, uc;\n"
                 + _dot("ui", "INV_GB", f"i * {P}_M", "pre", f"{P}_M", fma, "        ")
                 + f"        uc = ui > -U_MAX[i] ? ui : -U_MAX[i];\n        uc = uc < U_MAX[i] ? uc : U_MAX[i];\n"
                   f"        clipped = clipped + {fabs}(ui - uc);\n"
                   f"        u[i] = uc;\n        st->u_in[st->in_head * {P}_M + i] = uc;\n    }}\n"
                   f"    if (clipped > {zero}) {{\n"
                   f"        /* a limit clipped an input: the applied nu_a = G (B u) - eq conditions the integrator,\n"
                   f"         * V(k+1) = V(k) - proj_[-b, b](nu_a + V(k)), and sigma(k) = s(k) - nu_a */\n"
                   f"        const {real} *ua = &st->u_in[st->in_head * {P}_M];\n"
                   f"        for (i = 0; i < {P}_N; ++i) {{\n"
                 + _dot("acc", "B", f"i * {P}_M", "ua", f"{P}_M", fma, "            ")
                 + f"            t[i] = acc;\n        }}\n"
                   f"        for (i = 0; i < {P}_M; ++i) {{\n            {real} nua, zr, pj;\n"
                 + _dot("nua", "G", f"i * {P}_N", "t", f"{P}_N", fma, "            ")
                 + f"            nua = nua - eqs[i];\n"
                   f"            zr = nua + vold[i];\n"
                   f"            pj = {zero} - K2T2[i];\n            pj = zr > pj ? zr : pj;\n"
                   f"            pj = pj < K2T2[i] ? pj : K2T2[i];\n"
                   f"            st->V[i] = vold[i] - pj;\n            st->sigma[i] = st->s[i] - nua;\n"
                   f"        }}\n    }}\n")
    else:
        law_u = (f"    /* u(k) = (G B)^-1 pre, then the limits; into the input line */\n"
                 f"    for (i = 0; i < {P}_M; ++i) {{\n        {real} ui;\n"
                 + _dot("ui", "INV_GB", f"i * {P}_M", "pre", f"{P}_M", fma, "        ")
                 + limit
                 + f"        u[i] = ui;\n        st->u_in[st->in_head * {P}_M + i] = ui;\n    }}\n")
    if law == "bartoszewicz":
        est_decl += f"    unsigned long long rem;\n    {real} ck;\n"
    if law == "super_twisting" and limited:
        est_decl += f"    {real} vold[{P}_M], eqs[{P}_M], clipped;\n"
    source = f"""/*
 * {name}.c: one sample of the observer-based discrete sliding mode loop (see {name}.h).
 *
{about} *
 * The order of every operation is the loop's (obdsmc rust/sim/step.rs): dot products summed left to right,
 * dot(a, x) = {fma}(a[n-1], x[n-1], ... {fma}(a[1], x[1], a[0] * x[0])); sat(z) = min(max(z, -1), 1) written
 * as comparisons; (G B)^-1 and 1/phi multiplied, never divided by.{st_note}
 */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif
#include <float.h>
#include <math.h>

#include "{name}.h"

#if defined(__FAST_MATH__)
#error "{name}.c assumes IEEE arithmetic: do not compile it with -ffast-math"
#endif
#if !defined(FLT_EVAL_METHOD) || ({eval_ok})
#error "{name}.c assumes {real} operations evaluated in {real} (FLT_EVAL_METHOD)"
#endif

{tables}
void {name}_init({name}_state *st)
{{
    unsigned int i;
    st->started = 0;
    st->obs_head = 0;
    st->in_head = 0;
    for (i = 0; i < {P}_N; ++i) {{
        st->xh[i] = XH0[i];
    }}
{law_init_once}{run_init}    for (i = 0; i < {P}_M; ++i) {{
        st->gxd[i] = {lit(0.0)};
        st->s[i] = {lit(0.0)};
{law_init}    }}
    for (i = 0; i < {P}_OBS_SLOTS * {P}_M; ++i) {{
        st->u_obs[i] = {lit(0.0)};
    }}
    for (i = 0; i < {P}_OBS_SLOTS * {P}_P; ++i) {{
        st->y_obs[i] = {lit(0.0)};
    }}
    for (i = 0; i < {P}_IN_SLOTS * {P}_M; ++i) {{
        st->u_in[i] = {lit(0.0)};
    }}
}}

void {name}_step({name}_state *st, const {real} y[{P}_P], const {real} xd_k[{P}_N],
{' ' * (len(name) + 10)}const {real} xd_k1[{P}_N], {real} u[{P}_M])
{{
    {real} t[{P}_N];
    {real} pre[{P}_M];
    {real} acc;
    unsigned int i, j, oh;
{est_decl}    if (!st->started) {{
        /* G x_d(0); afterwards carried from the previous sample */
        for (i = 0; i < {P}_M; ++i) {{
{_dot("acc", "G", f"i * {P}_N", "xd_k", f"{P}_N", fma, "            ")}            st->gxd[i] = acc;
        }}
    }}
{obs}{pred}{law_pre}    /* the sliding variables and the law, input by input */
    for (i = 0; i < {P}_M; ++i) {{
        {real} gxd1, gx, gm, si{law_locals};
{_dot("gxd1", "G", f"i * {P}_N", "xd_k1", f"{P}_N", fma, "        ")}{_dot("gx", "G", f"i * {P}_N", "est", f"{P}_N", fma, "        ")}        si = st->gxd[i] - gx;
{_dot("gm", "GM", f"i * {P}_N", "est", f"{P}_N", fma, "        ")}{law_channel}        st->s[i] = si;
        st->gxd[i] = gxd1;
    }}
{law_u}{law_post}{_fixed.line_tail(name, P, real, "j", tail_extra)}"""
    return header, source


# ---------------------------------------------------------------------------------------------------------------
# Verification


@dataclass(frozen=True)
class ExportCheck:
    """What :func:`verify_export` found: the compiled controller against ``simulate``, sample by sample.

    Attributes
    ----------
    samples : int
        Samples compared (those ``simulate`` recorded).
    scalar : str
        ``"double"`` or ``"float"``, read from the header.
    closed_loop : bool
        Whether the compiled controller drove the plant (else it was fed the trajectory's measurements).
    identical : bool
        Every ``u(k)`` and ``s(k)`` of the compiled step has the bits of the trajectory's (``-0.0`` is not
        ``0.0``).
    first_mismatch : int or None
        The first sample where a bit differs.
    max_abs_error : float
        ``max_k,i |u_C,i(k) - u_i(k)|``.
    max_rel_error : float
        ``max_abs_error / max_k,i |u_i(k)|`` (the absolute error where ``u`` is zero throughout).
    max_ulps : int
        The largest distance in units in the last place of double between the two ``u``.
    command : tuple of str
        The compiler command that built the code.
    """

    samples: int
    scalar: str
    closed_loop: bool
    identical: bool
    first_mismatch: int | None
    max_abs_error: float
    max_rel_error: float
    max_ulps: int
    command: tuple[str, ...]


def _header_sizes(header: Path, name: str) -> tuple[dict[str, int], str]:
    text = header.read_text(encoding="utf-8")
    P = name.upper()
    sizes = {}
    for key in ("N", "M", "P"):
        found = re.search(rf"^#define {P}_{key} (\d+)", text, re.M)
        if not found:
            raise ParameterError(f"path: {header} does not define {P}_{key}; is it a header written by export_c "
                                 f"with name={name!r}?")
        sizes[key] = int(found.group(1))
    real = re.search(rf"^typedef (double|float|int32_t|int16_t) {name}_real;", text, re.M)
    if not real:
        raise ParameterError(f"path: {header} does not define {name}_real")
    return sizes, real.group(1)


def _driver(name: str) -> str:
    """C functions running the exported step over a whole sequence (each called once through ctypes): fed given
    measurements (open loop), or closing the loop on a plant in double precision whose arithmetic is the loop's
    (``rust/sim/step.rs``: ``y = dot(C_p, x) + v``, ``x <- dot(A_p, x)`` then ``fma(B_p, u(k - d_c - d_in) + w)``)."""
    P = name.upper()
    return f"""#include <math.h>
#include <string.h>
#include "{name}.h"

long {name}_run_sequence(long steps, const {name}_real *y, const {name}_real *xd, {name}_real *u,
                         {name}_real *s);
long {name}_run_closed(long steps, long np, long lag, const double *ap, const double *bp, const double *cp,
                       const double *w, const double *v, const double *xd, double *x, double *t,
                       double *ring, double *u, double *s, double *yo);

long {name}_run_sequence(long steps, const {name}_real *y, const {name}_real *xd, {name}_real *u,
                         {name}_real *s)
{{
    {name}_state st;
    long k;
    {name}_init(&st);
    for (k = 0; k < steps; ++k) {{
        {name}_step(&st, y + k * {P}_P, xd + k * {P}_N, xd + (k + 1) * {P}_N, u + k * {P}_M);
        memcpy(s + k * {P}_M, st.s, sizeof st.s);
    }}
    return steps;
}}

long {name}_run_closed(long steps, long np, long lag, const double *ap, const double *bp, const double *cp,
                       const double *w, const double *v, const double *xd, double *x, double *t,
                       double *ring, double *u, double *s, double *yo)
{{
    {name}_state st;
    {name}_real yr[{P}_P], xk[{P}_N], xk1[{P}_N], ur[{P}_M];
    double drive[{P}_M];
    long k, i, j, head = 0;
    {name}_init(&st);
    for (k = 0; k < steps; ++k) {{
        for (i = 0; i < {P}_P; ++i) {{
            double acc = cp[i * np] * x[0];
            for (j = 1; j < np; ++j) {{
                acc = fma(cp[i * np + j], x[j], acc);
            }}
            if (v) {{
                acc = acc + v[k * {P}_P + i];
            }}
            yo[k * {P}_P + i] = acc;
            yr[i] = ({name}_real)acc;
        }}
        for (i = 0; i < {P}_N; ++i) {{
            xk[i] = ({name}_real)xd[k * {P}_N + i];
            xk1[i] = ({name}_real)xd[(k + 1) * {P}_N + i];
        }}
        {name}_step(&st, yr, xk, xk1, ur);
        for (i = 0; i < {P}_M; ++i) {{
            u[k * {P}_M + i] = (double)ur[i];
            s[k * {P}_M + i] = (double)st.s[i];
            ring[head * {P}_M + i] = (double)ur[i];
        }}
        head = head + 1 == lag + 1 ? 0 : head + 1;
        for (i = 0; i < {P}_M; ++i) {{
            drive[i] = ring[head * {P}_M + i];
            if (w) {{
                drive[i] = drive[i] + w[k * {P}_M + i];
            }}
        }}
        for (i = 0; i < np; ++i) {{
            double acc = ap[i * np] * x[0];
            for (j = 1; j < np; ++j) {{
                acc = fma(ap[i * np + j], x[j], acc);
            }}
            for (j = 0; j < {P}_M; ++j) {{
                acc = fma(bp[i * {P}_M + j], drive[j], acc);
            }}
            t[i] = acc;
        }}
        memcpy(x, t, (size_t)np * sizeof *x);
    }}
    return steps;
}}
"""


def _build(cc: str, folder: Path, name: str, source: Path, driver: Path, tmp: Path) -> tuple[Any, tuple[str, ...]]:
    """Compile the exported source with the driver into a shared library and load it."""
    lib = tmp / f"lib{name}.so"
    command = (cc, *CFLAGS, "-shared", "-fPIC", f"-I{folder}", "-o", str(lib), str(source), str(driver), "-lm")
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise ParameterError(f"path: {source} does not compile with {' '.join(command[:len(CFLAGS) + 1])}:\n"
                             f"{done.stderr.strip()}")
    return ctypes.CDLL(str(lib)), command


def _compiler(compiler: str | None) -> str:
    if compiler is not None:
        if not isinstance(compiler, str) or shutil.which(compiler) is None:
            raise ParameterError(f"compiler: {compiler!r} is not an executable on PATH")
        return compiler
    found = shutil.which("cc")
    if found is None:
        raise ParameterError("compiler: no C compiler found (no 'cc' on PATH); install one or pass compiler=")
    return found


def _ulps(a: F64, b: F64) -> int:
    """The largest distance between ``a`` and ``b`` in units in the last place of double."""
    if a.size == 0:
        return 0

    def ordered(x: F64) -> npt.NDArray[np.int64]:
        i = x.view(np.int64)
        return np.where(i < 0, np.int64(-(2**63)) - i, i)

    diff = np.abs(ordered(a).reshape(-1).astype(object) - ordered(b).reshape(-1).astype(object))
    return int(diff.max())


def verify_export(controller: Any, path: PathLike, xd: npt.ArrayLike, *, name: str = "obdsmc_ctl",
                  plant: Any = None, observer_delay: int = 0, input_delay: int = 0, computation_delay: int = 0,
                  predictor: bool = False, u_max: float | npt.ArrayLike | None = None,
                  x0: npt.ArrayLike | None = None, xh0: npt.ArrayLike | None = None,
                  disturbance: npt.ArrayLike | float | None = None, noise: npt.ArrayLike | float | None = None,
                  seed: int = 0, divergence_bound: float = 1e6, closed_loop: bool = False,
                  compiler: str | None = None) -> ExportCheck:
    """Compile the code :func:`export_c` wrote and compare it with :func:`obdsmc.simulate`, sample by sample.

    ``simulate`` runs the loop with the given options; the compiled controller is fed that trajectory's
    measurements ``y(k)`` and desired states and must produce its controls ``u(k)`` and sliding variables
    ``s(k)``. The files ``NAME.h`` and ``NAME.c`` in ``path`` are compiled as they are (edited or not) with the
    system C compiler and the flags ``-std=c99 -O2 -ffp-contract=off -Wall -Wextra -pedantic -Werror``, together
    with a small driver that runs the whole sequence, into a shared library loaded with :mod:`ctypes`. For code
    exported with ``scalar="double"`` and the same options, :attr:`ExportCheck.identical` is expected; for
    ``"float"`` the errors measure single precision.

    Parameters
    ----------
    controller : Controller
        The design the code was exported from.
    path : str or os.PathLike
        The directory holding ``NAME.h`` and ``NAME.c``.
    xd : array_like, shape (N + 1, n)
        Desired states (for instance from :func:`obdsmc.xd_lqr`).
    name : str, optional
        The name given to :func:`export_c`.
    plant, observer_delay, input_delay, computation_delay, predictor, u_max, x0, xh0, disturbance, noise, seed, divergence_bound : optional
        As in :func:`obdsmc.simulate`; the delays of the controller, ``predictor``, ``u_max`` and ``xh0`` must be
        those the code was exported with (``input_delay``, the plant's, may be anything).
    closed_loop : bool, optional
        ``False`` (default): the compiled controller is fed the trajectory's measurements. ``True``: it closes
        the loop on the true plant, simulated in double precision in C with the loop's arithmetic, so that its
        own controls drive the plant (the measure of single precision that matters: fed recorded measurements
        instead, a controller whose own dynamics are unstable — the observer with the law — amplifies any
        rounding). Noise and disturbance levels are then drawn as samples with NumPy from ``seed`` and given
        to ``simulate`` as such.
    compiler : str, optional
        The C compiler (default ``cc`` on ``PATH``).

    Returns
    -------
    ExportCheck

    Raises
    ------
    ParameterError
        No C compiler, files missing or not written by ``export_c`` under ``name``, sizes that are not the
        controller's, or a compilation that fails (the compiler's message attached).
    ShapeError, NonFiniteError
        As :func:`obdsmc.simulate` raises them.

    Examples
    --------
    >>> import shutil, tempfile, numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> ctl = obdsmc.Controller(m, obdsmc.lqsmc(m, np.diag([5.0, 100])),
    ...                         obdsmc.observer_gain(m, [0.506 + 0.739j, 0.506 - 0.739j]), 0.25, 1.0)
    >>> out = tempfile.mkdtemp()
    >>> _ = obdsmc.export_c(ctl, out, observer_delay=1, u_max=2.0)
    >>> check = obdsmc.verify_export(ctl, out, obdsmc.xd_lqr(m, 500), observer_delay=1, u_max=2.0,
    ...                              noise=0.01) if shutil.which("cc") else None
    >>> check is None or (check.identical, check.samples, check.max_abs_error) == (True, 500, 0.0)
    True
    """
    ctl = require_controller(controller)
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise ParameterError(f"name: must be a C identifier, got {name!r}")
    folder = Path(path)
    header, source = folder / f"{name}.h", folder / f"{name}.c"
    for f in (header, source):
        if not f.is_file():
            raise ParameterError(f"path: {f} not found (export_c(controller, path, name={name!r}) writes it)")
    sizes, real = _header_sizes(header, name)
    if real.startswith("int"):
        raise ParameterError(f"path: the code in {folder} is fixed point ({real}); "
                             f"fixed_point_check(controller, xd, path=...) checks it")
    want = {"N": ctl.model.n, "M": ctl.model.m, "P": ctl.model.p}
    if sizes != want:
        raise ParameterError(f"path: the code in {folder} has n, m, p = {sizes['N']}, {sizes['M']}, {sizes['P']}; "
                             f"the controller has {want['N']}, {want['M']}, {want['P']}")
    law = re.search(rf'^#define {name.upper()}_LAW "(\w+)"', header.read_text(encoding="utf-8"), re.M)
    if law is not None and law.group(1) != ctl.law:
        raise ParameterError(f"path: the code in {folder} runs law={law.group(1)!r}; the controller runs "
                             f"law={ctl.law!r}")
    cc = _compiler(compiler)
    if not isinstance(closed_loop, (bool, np.bool_)):
        raise ParameterError(f"closed_loop: must be True or False, got {closed_loop!r}")
    true = true_plant(ctl.model, plant)
    xd_arr = v.matrix(xd, "xd")
    samples = xd_arr.shape[0] - 1
    if closed_loop:
        # The signals as samples, so that the plant in C sees the very values simulate does.
        rng = np.random.default_rng(seed)
        disturbance, noise = (
            None if sig is None else
            (float(cast(float, sig)) * rng.standard_normal((samples, ch)) if np.ndim(sig) == 0 else
             np.asarray(sig, dtype=np.float64).reshape(samples, ch)).reshape((samples, ch) if ch > 1 else samples)
            for sig, ch in ((disturbance, ctl.model.m), (noise, ctl.model.p)))
    tr = simulate(ctl, xd_arr, plant=true, observer_delay=observer_delay, input_delay=input_delay,
                  computation_delay=computation_delay, predictor=predictor, u_max=u_max, x0=x0, xh0=xh0,
                  disturbance=disturbance, noise=noise, seed=seed, divergence_bound=divergence_bound)
    steps = len(tr.t)
    n, m, p = want["N"], want["M"], want["P"]
    dtype = np.float64 if real == "double" else np.float32
    ptr = ctypes.POINTER(ctypes.c_double if real == "double" else ctypes.c_float)
    dptr = ctypes.POINTER(ctypes.c_double)

    def c_array(a: Any, kind: Any = np.float64) -> Any:
        return np.ascontiguousarray(a, dtype=kind)

    with tempfile.TemporaryDirectory(prefix="obdsmc-verify-") as tmp:
        driver = Path(tmp) / "driver.c"
        driver.write_text(_driver(name), encoding="utf-8")
        so, command = _build(cc, folder, name, source, driver, Path(tmp))
        if closed_loop:
            run = getattr(so, f"{name}_run_closed")
            run.argtypes = [ctypes.c_long, ctypes.c_long, ctypes.c_long] + [dptr] * 12
            run.restype = ctypes.c_long
            npl = true.n
            # A copy: the driver advances the plant state in place.
            x = np.array(np.zeros(npl) if x0 is None else v.vector(x0, "x0", npl), dtype=np.float64, order="C")
            t = np.zeros(npl)
            ring = np.zeros((int(computation_delay) + int(input_delay) + 1) * m)
            u, s, yo = np.zeros((steps, m)), np.zeros((steps, m)), np.zeros((steps, p))
            sig = [None if a is None else c_array(np.asarray(a).reshape(samples, -1)) for a in (disturbance, noise)]
            keep = [c_array(true.A), c_array(true.B2), c_array(true.C2), c_array(tr.xd_full)]
            args = [*keep[:3], *sig, keep[3], x, t, ring, u, s, yo]
            run(steps, npl, int(computation_delay) + int(input_delay),
                *[None if a is None else a.ctypes.data_as(dptr) for a in args])
        else:
            run = getattr(so, f"{name}_run_sequence")
            run.argtypes = [ctypes.c_long, ptr, ptr, ptr, ptr]
            run.restype = ctypes.c_long
            y = c_array(tr.y.reshape(steps, p), dtype)
            xs = c_array(tr.xd_full[:steps + 1], dtype)
            u, s = np.zeros((steps, m), dtype=dtype), np.zeros((steps, m), dtype=dtype)
            run(steps, y.ctypes.data_as(ptr), xs.ctypes.data_as(ptr), u.ctypes.data_as(ptr), s.ctypes.data_as(ptr))
        del so
    want_u = tr.u.reshape(steps, m)
    want_s = tr.s.reshape(steps, m)
    got_u, got_s = c_array(u), c_array(s)
    same = np.all(got_u.view(np.int64) == want_u.view(np.int64), axis=1) & np.all(
        got_s.view(np.int64) == want_s.view(np.int64), axis=1)
    bad = np.flatnonzero(~same)
    err = float(np.max(np.abs(got_u - want_u))) if steps else 0.0
    scale = float(np.max(np.abs(want_u))) if steps else 0.0
    return ExportCheck(samples=steps, scalar=real, closed_loop=bool(closed_loop), identical=bool(bad.size == 0),
                       first_mismatch=None if bad.size == 0 else int(bad[0]), max_abs_error=err,
                       max_rel_error=err / scale if scale > 0 else err,
                       max_ulps=_ulps(got_u, c_array(want_u)), command=tuple(command))


# ---------------------------------------------------------------------------------------------------------------
# The controller in Python, sample by sample


class Runtime:
    """The controller run one sample at a time from live measurements, bit-identical to :func:`obdsmc.simulate`.

    ``u = rt.step(y, xd_k, xd_k1)`` computes sample ``k`` of the loop ``simulate`` runs (observer (3.2), predictor,
    sliding variables, the controller's switching law and the limits) from the measurement ``y(k)``. It is the Rust
    core's own step on one lane, whose plant is replaced by the measurement: fed the ``y`` of a trajectory, it
    returns that trajectory's ``u`` bit for bit. A pure-Python transcription could not promise that without a
    correctly rounded ``fma`` (NumPy has none; ``math.fma`` arrived in Python 3.13).

    Parameters
    ----------
    controller : Controller
        The design, ``m >= 1`` inputs and ``p >= 1`` outputs.
    observer_delay, computation_delay : int, optional
        Late observer data and the computational (seen) plant-input delay, as in ``simulate``. An unseen
        plant-input delay belongs to the plant: the controller is the same whatever it is.
    predictor : bool, optional
        The predicting observer.
    u_max : float or array_like, shape (m,), optional
        Actuator limits.
    xh0 : array_like, shape (n,), optional
        The initial estimate (default zero).

    Attributes
    ----------
    k : int
        The index of the next sample.
    xh : ndarray, shape (n,)
        The observer's estimate ``xh(k)`` after sample ``k`` (``xh0`` before the first).
    s : float or ndarray, shape (m,)
        The sliding variables of the last sample (``nan`` before the first).

    Raises
    ------
    ParameterError
        ``controller`` not a :class:`~obdsmc.Controller`; bad delays or limits.
    ShapeError, NonFiniteError
        ``u_max`` or ``xh0`` of the wrong length or not finite.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> ctl = obdsmc.Controller(m, obdsmc.lqsmc(m, np.diag([5.0, 100])),
    ...                         obdsmc.observer_gain(m, [0.506 + 0.739j, 0.506 - 0.739j]), 0.25, 1.0)
    >>> xd = obdsmc.xd_lqr(m, 200)
    >>> tr = obdsmc.simulate(ctl, xd, observer_delay=1, noise=0.01, u_max=2.0)
    >>> rt = obdsmc.Runtime(ctl, observer_delay=1, u_max=2.0)
    >>> u = np.array([rt.step(tr.y[k], xd[k], xd[k + 1]) for k in range(200)])
    >>> bool(np.array_equal(u, tr.u)), rt.k
    (True, 200)
    """

    def __init__(self, controller: Any, *, observer_delay: int = 0, computation_delay: int = 0,
                 predictor: bool = False, u_max: float | npt.ArrayLike | None = None,
                 xh0: npt.ArrayLike | None = None) -> None:
        sc = _controller_scenario(controller, observer_delay=observer_delay, computation_delay=computation_delay,
                                  predictor=predictor, u_max=u_max, xh0=xh0)
        model = controller.model
        self._n, self._m, self._p = model.n, model.m, model.p
        self._rt = _core.ControllerRuntime(sc)
        self._s: F64 = np.full(self._m, np.nan)

    def _vec(self, x: Any, name: str, n: int) -> F64:
        arr = v.array(x, name)
        if arr.ndim == 0 and n == 1:
            arr = arr.reshape(1)
        if arr.shape != (n,):
            raise ShapeError(f"{name}: must have {n} value(s) (a number for one), got shape {np.shape(x)}")
        return np.ascontiguousarray(arr, dtype=np.float64)

    def step(self, y: npt.ArrayLike, xd_k: npt.ArrayLike, xd_k1: npt.ArrayLike) -> float | F64:
        """Sample ``k``: the control ``u(k)`` from ``y(k)`` and the desired states ``x_d(k)``, ``x_d(k+1)``.

        Parameters
        ----------
        y : float or array_like, shape (p,)
            The measurement ``y(k)``.
        xd_k, xd_k1 : array_like, shape (n,)
            ``x_d(k)`` and ``x_d(k+1)``; after the first sample ``xd_k`` must be the previous call's ``xd_k1``
            (the loop carries ``G x_d(k)`` from it).

        Returns
        -------
        float or ndarray, shape (m,)
            ``u(k)`` after the limits: a number for one input.

        Raises
        ------
        ShapeError, NonFiniteError
            An argument of the wrong length or not finite.
        ParameterError
            ``xd_k`` that is not the previous sample's ``xd_k1``. Nothing changes on error.
        """
        u, s = self._rt.step(self._vec(y, "y", self._p), self._vec(xd_k, "xd_k", self._n),
                             self._vec(xd_k1, "xd_k1", self._n))
        self._s = s
        return float(u[0]) if self._m == 1 else u

    def reset(self) -> None:
        """Back to ``k = 0`` with the initial estimate and empty delay lines."""
        self._rt.reset()
        self._s = np.full(self._m, np.nan)

    @property
    def k(self) -> int:
        return self._rt.k

    @property
    def xh(self) -> F64:
        return self._rt.xh

    @property
    def s(self) -> float | F64:
        return float(self._s[0]) if self._m == 1 else self._s.copy()


# ---------------------------------------------------------------------------------------------------------------
# Fixed point


def _fixed_plan(ctl: Any, coef: dict[str, Any], ranges: Any, scalar: str, margin: Any, xh0: F64) -> _fixed.Plan:
    if not isinstance(ranges, Trajectory):
        raise ParameterError(f"ranges: fixed point (scalar={scalar!r}) needs a Trajectory of the loop under the same "
                             f"options, whose signal ranges set the scaling; got {type(ranges).__name__}")
    if ranges.controller.model.n != ctl.model.n or ranges.u.reshape(len(ranges.t), -1).shape[1] != ctl.model.m:
        raise ParameterError("ranges: the trajectory is not of this controller's model (other n or m)")
    if len(ranges.t) == 0:
        raise ParameterError("ranges: the trajectory has no sample")
    margin = v.scalar(margin, "margin")
    if not margin >= 1:
        raise ParameterError(f"margin: the headroom must be at least 1, got {margin}")
    return _fixed.make_plan(coef, ranges, _fixed.WORDS[scalar], margin, xh0)


@dataclass(frozen=True)
class FixedPointCheck:
    """What :func:`fixed_point_check` found: the fixed-point controller closing the loop, against ``simulate``.

    Attributes
    ----------
    samples : int
        Samples compared.
    scalar : str
        ``"q31"`` or ``"q15"``.
    max_abs_error, max_rel_error : float
        ``max |u_fixed - u|`` and that over ``max |u|`` (``u`` of ``simulate`` in double).
    overflows : int
        Saturations of an accumulator or a result on the run (the limits and ``sat`` of the law excluded): 0 is
        overflow-free.
    min_headroom : float
        The smallest headroom of a signal entry on the run that set the scaling (at least ``margin``).
    c_identical : bool or None
        With ``path``: whether the compiled code produced every integer ``u(k)`` of the Python model.
    """

    samples: int
    scalar: str
    max_abs_error: float
    max_rel_error: float
    overflows: int
    min_headroom: float
    c_identical: bool | None


def fixed_point_check(controller: Any, xd: npt.ArrayLike, *, scalar: str = "q31", margin: float = 4.0,
                      path: PathLike | None = None, name: str = "obdsmc_ctl", plant: Any = None,
                      observer_delay: int = 0, input_delay: int = 0, computation_delay: int = 0,
                      predictor: bool = False, u_max: float | npt.ArrayLike | None = None,
                      x0: npt.ArrayLike | None = None, xh0: npt.ArrayLike | None = None,
                      disturbance: npt.ArrayLike | float | None = None, noise: npt.ArrayLike | float | None = None,
                      seed: int = 0, compiler: str | None = None) -> FixedPointCheck:
    """The controller in fixed point closing the loop, against :func:`obdsmc.simulate` in double.

    ``simulate`` runs the loop (noise and disturbance levels drawn as samples with NumPy from ``seed``); its
    ranges set the scaling as :func:`export_c` sets it with ``ranges=`` that trajectory. Then the fixed-point
    step — in Python integers, the arithmetic the generated C performs: every signal entry ``V 2^-f`` in a word of
    32 or 16 bits, ``f`` the most fractional bits that leave ``margin`` of headroom over the entry's range;
    coefficients with their own ``f``; dot products ``sum_j C_j X_j`` accumulated in 64 bits with 22 (q31) or
    8 (q15) guard bits, each product and the sum rounded half up and every result saturated; ``sat(s/phi)`` in
    ``f = W - 2``, Gao's ``sgn(s)`` in ``f = 0``, the implicit law's ``s`` clamped to ``K`` in the format of ``s``,
    Su et al.'s memory ``r`` a signal of its own format — drives the same plant (in NumPy double precision,
    measurements rounded to their formats) and
    its controls are compared with those of ``simulate``. With ``path``, the C code that ``export_c(...,
    scalar=scalar, ranges=trajectory)`` wrote there is compiled and fed the model's measurements; it must produce
    the model's integers exactly.

    Parameters
    ----------
    controller : Controller
        The design, ``m >= 1`` inputs and ``p >= 1`` outputs.
    xd : array_like, shape (N + 1, n)
        Desired states.
    scalar : {"q31", "q15"}, optional
        The word.
    margin : float, optional
        The headroom over the ranges of the run (default 4).
    path : str or os.PathLike, optional
        A directory holding fixed-point code to compile and compare (written for the same run).
    name : str, optional
        The C name given to :func:`export_c`.
    plant, observer_delay, input_delay, computation_delay, predictor, u_max, x0, xh0, disturbance, noise, seed : optional
        As in :func:`obdsmc.simulate`.
    compiler : str, optional
        The C compiler for ``path`` (default ``cc`` on ``PATH``).

    Returns
    -------
    FixedPointCheck

    Raises
    ------
    ParameterError
        An unknown ``scalar``, ``margin < 1``, bad options (as ``simulate`` names them); Bartoszewicz's law or the
        super-twisting law (naming ``scalar`` and the law: fixed point runs the boundary-layer law, Gao's, Su et
        al.'s and the implicit law); with ``path``, no compiler or code that does not compile.
    ShapeError, NonFiniteError
        As :func:`obdsmc.simulate` raises them.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> ctl = obdsmc.Controller(m, obdsmc.lqsmc(m, np.diag([5.0, 100])),
    ...                         obdsmc.observer_gain(m, [0.506 + 0.739j, 0.506 - 0.739j]), 0.25, 1.0)
    >>> check = obdsmc.fixed_point_check(ctl, obdsmc.xd_lqr(m, 500), scalar="q31", observer_delay=1, u_max=2.0)
    >>> check.overflows, check.min_headroom >= 4, check.max_rel_error < 1e-6
    (0, True, True)
    """
    ctl = require_controller(controller)
    if scalar not in _fixed.WORDS:
        raise ParameterError(f"scalar: must be one of {sorted(_fixed.WORDS)}, got {scalar!r}")
    sc = _controller_scenario(ctl, observer_delay=observer_delay, computation_delay=computation_delay,
                              predictor=predictor, u_max=u_max, xh0=xh0)
    coef = _coefficients(sc)
    _fixed.require_law(str(coef["law"]), scalar)
    n, m, p = ctl.model.n, ctl.model.m, ctl.model.p
    true = true_plant(ctl.model, plant)
    xd_arr = v.matrix(xd, "xd")
    samples = xd_arr.shape[0] - 1
    rng = np.random.default_rng(seed)
    disturbance, noise = (
        None if sig is None else
        (float(cast(float, sig)) * rng.standard_normal((samples, ch)) if np.ndim(sig) == 0 else
         np.asarray(sig, dtype=np.float64).reshape(samples, ch)).reshape((samples, ch) if ch > 1 else samples)
        for sig, ch in ((disturbance, m), (noise, p)))
    tr = simulate(ctl, xd_arr, plant=true, observer_delay=observer_delay, input_delay=input_delay,
                  computation_delay=computation_delay, predictor=predictor, u_max=u_max, x0=x0, xh0=xh0,
                  disturbance=disturbance, noise=noise, seed=seed)
    x_0 = np.zeros(n) if sc["xh0"] is None else sc["xh0"]
    plan = _fixed_plan(ctl, coef, tr, scalar, margin, x_0)
    model = _fixed.Model(plan)
    steps = len(tr.t)
    lag = int(computation_delay) + int(input_delay)
    x = np.zeros(true.n) if x0 is None else v.vector(x0, "x0", true.n)
    ring = np.zeros((lag + 1, m))
    w = None if disturbance is None else np.asarray(disturbance).reshape(samples, m)
    nz = None if noise is None else np.asarray(noise).reshape(samples, p)
    fu = np.array([2.0 ** -f for f in plan.frac["u"]])
    xq = [_fixed.quantize(row, plan.frac["xd"], plan.word) for row in tr.xd_full[:steps + 1]]
    u, ys, us = np.zeros((steps, m)), [], []
    for k in range(steps):
        y = true.C2 @ x + (0 if nz is None else nz[k])
        yq = _fixed.quantize(y, plan.frac["y"], plan.word)
        uq = model.step(yq, xq[k], xq[k + 1])
        ys.append(yq)
        us.append(uq)
        u[k] = np.array(uq) * fu
        ring[k % (lag + 1)] = u[k]
        drive = ring[(k + 1) % (lag + 1)] + (0 if w is None else w[k])
        x = true.A @ x + true.B2 @ drive
    want = tr.u.reshape(steps, m)
    err = float(np.max(np.abs(u - want))) if steps else 0.0
    scale = float(np.max(np.abs(want))) if steps else 0.0
    head = min(min(h) for h in plan.headroom().values())
    c_identical = None
    if path is not None:
        c_identical = _fixed_c_matches(ctl, Path(path), name, plan, ys, xq, us, _compiler(compiler))
    return FixedPointCheck(samples=steps, scalar=scalar, max_abs_error=err,
                           max_rel_error=err / scale if scale > 0 else err, overflows=model.overflows,
                           min_headroom=float(head), c_identical=c_identical)


def _fixed_c_matches(ctl: Any, folder: Path, name: str, plan: _fixed.Plan, ys: list[list[int]],
                     xq: list[list[int]], us: list[list[int]], cc: str) -> bool:
    """Whether the fixed-point code in ``folder``, fed the measurements ``ys``, computes the integers ``us``."""
    header, source = folder / f"{name}.h", folder / f"{name}.c"
    for f in (header, source):
        if not f.is_file():
            raise ParameterError(f"path: {f} not found (export_c(controller, path, name={name!r}) writes it)")
    sizes, real = _header_sizes(header, name)
    if real != f"int{plan.word}_t" or sizes != {"N": plan.n, "M": plan.m, "P": plan.p}:
        raise ParameterError(f"path: the code in {folder} is not the q{plan.word - 1} controller of this design "
                             f"({real}, n, m, p = {sizes['N']}, {sizes['M']}, {sizes['P']})")
    steps = len(us)
    kind = np.int32 if plan.word == 32 else np.int16
    ctype = ctypes.c_int32 if plan.word == 32 else ctypes.c_int16
    ptr = ctypes.POINTER(ctype)
    y = np.ascontiguousarray(np.array(ys, dtype=kind).reshape(steps, plan.p))
    xs = np.ascontiguousarray(np.array(xq, dtype=kind).reshape(steps + 1, plan.n))
    u = np.zeros((steps, plan.m), dtype=kind)
    s = np.zeros((steps, plan.m), dtype=kind)
    with tempfile.TemporaryDirectory(prefix="obdsmc-verify-") as tmp:
        driver = Path(tmp) / "driver.c"
        driver.write_text(_driver(name), encoding="utf-8")
        so, _ = _build(cc, folder, name, source, driver, Path(tmp))
        run = getattr(so, f"{name}_run_sequence")
        run.argtypes = [ctypes.c_long, ptr, ptr, ptr, ptr]
        run.restype = ctypes.c_long
        run(steps, y.ctypes.data_as(ptr), xs.ctypes.data_as(ptr), u.ctypes.data_as(ptr), s.ctypes.data_as(ptr))
        del so
    return bool(np.array_equal(u, np.array(us, dtype=kind).reshape(steps, plan.m)))
