"""The TOML config of ``obdsmc simulate`` and ``obdsmc sweep``: its format, and its reading and checking.

:func:`load_config` reads a file, checks every entry for its type and shape and builds the model, the
controller, the desired states and the keywords of :func:`obdsmc.simulate`; :func:`grid_values` does the same
for a ``[grid]`` table and :func:`obdsmc.sweep`. A bad entry is a :class:`ConfigError` naming ``[table] key``.

Config format
-------------
Five tables; ``[plant]`` is optional, every other table is required. Numbers may be integers or floats;
complex poles are strings such as ``"0.744+0.667j"`` (or ``"0.744+0.667i"``). The model has ``n`` states, ``m``
inputs and ``p`` outputs; one input or one output is the case ``m = 1`` or ``p = 1`` of the same keys, written
with a number or a flat array where several channels take a row per channel.

[model]  the design model (observer, surface and Xd-generator use it). Either a built-in model::

    builtin = "flexible_beam"   # Section 4.1 beam; options: Ts (0.02), damping ("printed" | "physical"),
                                # printed (true: the thesis's printed Phi, Gamma), f_rp, f_rz, zeta, a
    builtin = "reduced_beam"    # Section 4.3 double integrator; no options

or your own matrices::

    A = [[1.0, 0.02], [0.0, 1.0]]   # n x n
    B = [0.0002, 0.02]              # n entries (one input); m inputs: n rows of m, [[b11, b12], [b21, b22]]
    C = [1.0, 0.0]                  # n entries (one output); p outputs: p rows of n, [[1.0, 0.0], [0.0, 1.0]]
    Ts = 0.02                       # sampling period, s
    name = "cart"                   # optional label

or a continuous model, discretised at Ts with a zero-order hold (obdsmc.c2d), instead of A, B, C::

    Ac = [[0.0, 1.0], [0.0, 0.0]]   # n x n, dx/dt = Ac x + Bc u
    Bc = [0.0, 1.0]                 # as B: n entries, or n rows of m
    Cc = [1.0, 0.0]                 # as C: n entries, or p rows of n (y = Cc x; C is the same under a zero-order hold)
    Ts = 0.02

``model = "flexible_beam"`` (a string instead of a table) is short for ``[model] builtin = "flexible_beam"``.

[design]  the sliding surface and the law (3.3); exactly one of poles, Q, Q_diag, G::

    poles = [0.5, 0.6, 0.7]     # place_g: the n - m eigenvalues of the sliding motion (n - 1 for one input)
    Q = [[...]]                 # lqsmc with this n x n weight
    Q_diag = [7000, 250, 1, 1]  # lqsmc with diag(Q_diag), n entries
    G = [...]                   # a surface of your own: n entries (one input), or m rows of n
    K = 0.25                    # sliding gain, >= 0 (required): a number (every input) or m numbers [0.2, 0.3]
    phi = 1.0                   # boundary-layer thickness, > 0 (required): a number or m numbers
    law = "gao"                 # optional: the switching law (obdsmc.Controller's law; default "boundary_layer";
                                # also "su", "bartoszewicz", "implicit", "super_twisting")
    q = 10.0                    # ... and its parameters, by the Controller keyword's name: a number or m numbers
    epsilon = 0.5               #     (Gao: q, epsilon; Bartoszewicz: d_lower, d_upper and the integer
                                #     reaching_steps; super-twisting: k1, k2; see the guide's page on
                                #     switching laws)

[observer]  the prediction observer (3.2); exactly one of poles, H, or Qn with Rn::

    poles = ["0.744+0.667j", "0.744-0.667j", "0.985+0.015j", "0.985-0.015j"]   # eig(A - H C), n entries
    H = [...]       # the gain itself: n entries (one output), or n rows of p
    Qn = 1e-4       # the steady-state Kalman gain (obdsmc.kalman_gain) of the process-noise covariance Qn,
    Rn = 1e-2       # a number (Qn I) or n x n, and the measurement-noise covariance Rn, a number (Rn I) or p x p

[simulation]::

    steps = 250             # samples (required)
    observer_delay = 1      # samples of delay at the observer input (default 0)
    input_delay = 0         # samples of unseen delay at the plant input: the observer gets the computed u (default 0)
    computation_delay = 0   # samples of seen delay at the plant input: the observer gets the applied u (default 0)
    predictor = false       # the law sees the estimate propagated over observer_delay (default false)
    reference = 1.0         # the step of the Xd-generator (obdsmc.xd_lqr): its output level, a number (every
                            # output) or p levels such as [1.0, 0.0] (a step in output 1, output 2 held); default
                            # 1; reference = 0 is a regulation from x0 (x_d = 0)
    settling_time = 1.0     # Xd-generator: 2 % settling time of the desired outputs, s (default 1)
    rho = 100.0             # ... or its LQ output weight directly (instead of settling_time)
    x0 = [...]              # initial plant state (default 0), one entry per plant state
    xh0 = [...]             # initial estimate (default 0), n entries
    u_max = 50.0            # actuator limit (default none): a number (every input) or m numbers
    disturbance = 0.0       # standard deviation of a white input disturbance (default none)
    noise = 0.0             # standard deviation of white measurement noise (default none)
    seed = 0                # seed of disturbance and noise
    divergence_bound = 1e6  # a state beyond this ends the run as diverged

[plant]  optional: the true plant, if it is not the design model; the keys of [model]; it may have another order
    (the same m inputs and p outputs). Its Ts must equal the model's.

[grid]  optional, for ``obdsmc sweep`` (``obdsmc simulate`` runs the config's own design and ignores it). Each key
    is a non-empty array of values, one per point of its axis; the keys combine as a Cartesian product in file
    order::

    K = [0.1, 0.25, 0.5]                # sliding gains: numbers (every input) or, for m > 1, rows of m numbers
    phi = [0.5, 1.0, 2.0]               # boundary layers: likewise, e.g. phi = [[1.0, 2.0], [0.5, 0.5]]
    Q_diag = [[1, 1, 1, 1], [7000, 250, 1, 1]]   # lqsmc weights: diagonals of n entries
    # or one of: Q = [[[...]]] (n x n weights), poles = [[...]] (n - m eigenvalues each),
    #            G = [[...]] (surfaces: n entries each for one input, m rows of n each for m inputs)
    observer_delay = [0, 1, 2]          # also input_delay, computation_delay
    input_gain = [0.8, 1.0, 1.2]        # factors of the plant's B
    disturbance = [0.0, 0.1]            # white-noise standard deviations (then leave [simulation] disturbance out)
    noise = [0.0, 0.01]                 # likewise for the measurement noise
    seed = [0, 1, 2]
    zip = [["K", "phi"]]                # optional: keys that vary together (or zip = true for all)
    metrics = ["ise", "max_abs_u"]      # optional: default every metric of obdsmc.METRICS; also the reaching
                                        # metrics "settled_step", "tail_band", "hf_energy" (obdsmc.SWEEP_METRICS)
    width = 0.05                        # optional, with those: their width (a number or one per input; default
    tail = 0.5                          # phi), the tail's fraction and the high-pass corner in Hz
    cutoff = 10.0                       # (obdsmc.reaching_metrics)

The CSV (:meth:`obdsmc.Trajectory.to_csv`) has the columns ``k, t, y, y_desired, y_estimate, e, u, s``, then the
plant state ``x1..``, the estimate ``xh1..`` and the desired state ``xd1..``; ``e = y - C xd``. With several
outputs each output signal has one column per output, counted from 0 as the arrays' columns (``y[0], y[1], ...,
y_desired[0], ..., y_estimate[0], ..., e[0], ...``), with several inputs ``u[0], ...`` and ``s[0], ...``. The
figure (:func:`obdsmc.plots.plot_trajectory`) has a panel per state and per channel. An example config ships with
the package as
``obdsmc/examples/beam.toml``, one of two inputs and two outputs as ``obdsmc/examples/two_channels.toml``::

    [model]
    A = [[0.9, 0.1, 0.0], [0.0, 0.8, 0.1], [0.0, 0.0, 0.7]]
    B = [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]     # n x m
    C = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]       # p x n
    Ts = 0.1
    [design]
    poles = [0.5]                                # n - m = 1
    K = [0.1, 0.2]                               # one per input
    phi = 1.0
    [observer]
    Qn = 1e-3                                    # Kalman: Qn I (3 x 3)
    Rn = [[1e-2, 0.0], [0.0, 2e-2]]              # p x p
    [simulation]
    steps = 100
    reference = [1.0, 0.0]                       # one level per output
"""

from __future__ import annotations

import dataclasses
import difflib
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]  # the same API

import numpy as np

from obdsmc import models
from obdsmc._core import ObdsmcError
from obdsmc.control import Controller
from obdsmc.design import lqsmc, place_g
from obdsmc.lti import c2d
from obdsmc.observers import kalman_gain, observer_gain
from obdsmc.references import xd_lqr
from obdsmc.system import Model

__all__ = ["CONFIG_FORMAT", "ConfigError", "load_config"]

#: The format of a config, as ``obdsmc simulate --help`` prints it.
CONFIG_FORMAT = __doc__[__doc__.index("Config format"):]


class ConfigError(ValueError):
    """A problem with a ``simulate`` config; ``key`` names the entry at fault (``[table] key``; empty when the
    file itself cannot be read or parsed)."""

    def __init__(self, key: str, problem: str) -> None:
        super().__init__(f"{key}: {problem}" if key else problem)
        self.key = key
        self.problem = problem


_TABLES = {
    "model": "required",
    "design": "required",
    "observer": "required",
    "simulation": "required",
    "plant": "optional",
    "grid": "optional",
}


_MATRIX_KEYS = {"A", "B", "C", "Ts", "name"}


_CONTINUOUS_KEYS = {"Ac", "Bc", "Cc"}


_BUILTINS = {
    "flexible_beam": {"Ts", "damping", "printed", "f_rp", "f_rz", "zeta", "a"},
    "reduced_beam": set(),
}


_DESIGN_SURFACES = ("poles", "Q", "Q_diag", "G")


def _law_keys() -> tuple[str, ...]:
    """The switching law and its parameters: the keywords of :class:`~obdsmc.Controller` after
    ``(model, G, H, K, phi)`` (``law``, then the parameters of the laws, such as ``q`` and ``epsilon``)."""
    return tuple(f.name for f in dataclasses.fields(Controller) if f.init
                 and f.name not in ("model", "G", "H", "K", "phi"))


_DESIGN_KEYS = set(_DESIGN_SURFACES) | {"K", "phi"} | set(_law_keys())


_OBSERVER_KEYS = {"poles", "H", "Qn", "Rn"}


_SIM_KEYS = {"steps", "observer_delay", "input_delay", "computation_delay", "predictor",
             "settling_time", "rho", "reference", "x0", "xh0", "u_max",
             "disturbance", "noise", "seed", "divergence_bound"}


def _law(des: dict[str, Any], m: int) -> dict[str, Any]:
    """The ``[design]`` keys of the switching law as :class:`~obdsmc.Controller` keywords: ``law`` a string, each
    parameter a number (every input) or, for ``m > 1`` inputs, ``m`` numbers; the controller checks the values."""
    out: dict[str, Any] = {}
    for key in _law_keys():
        if key not in des:
            continue
        if key == "law":
            if not isinstance(des[key], str):
                raise ConfigError(config_key("design", key), f"must be a string, got {_type_name(des[key])}")
            out[key] = des[key]
        elif isinstance(des[key], list):  # one per input
            out[key] = _per_channel(des, key, m, minimum=None, strict=False)
        elif isinstance(des[key], bool) or not isinstance(des[key], (int, float)):
            raise ConfigError(config_key("design", key), f"must be a number or, for m > 1 inputs, m numbers; got "
                                                         f"{_type_name(des[key])}")
        else:  # as written: an integer stays one (reaching_steps)
            out[key] = des[key]
    return out


def _flag(table: dict[str, Any], key: str, where: str) -> bool:
    """A boolean key of a table (``false`` when absent)."""
    v = table.get(key, False)
    if not isinstance(v, bool):
        raise ConfigError(config_key(where, key), f"must be true or false, got {_type_name(v)}")
    return v


def config_key(table: str, key: str | None = None) -> str:
    """How a message names an entry of the config: ``[table]`` or ``[table] key``."""
    return f"[{table}]" if key is None else f"[{table}] {key}"


def _type_name(x: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "an array",
            dict: "a table"}.get(type(x), type(x).__name__)


def _check_keys(tbl: dict[str, Any], allowed: Any, table: str) -> None:
    for key in tbl:
        if key not in allowed:
            close = difflib.get_close_matches(key, sorted(allowed), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise ConfigError(config_key(table, key), f"unknown key{hint}; allowed here: {', '.join(sorted(allowed))}")


def _short(x: Any) -> str:
    """``repr(x)``, cut to one short line (a config value may be a huge integer or a long array)."""
    text = repr(x).replace("\n", " ")
    return text if len(text) <= 60 else text[:57] + "..."


def _number(tbl: dict[str, Any], key: str, table: str, *, required: bool = False, default: Any = None,
            integer: bool = False, minimum: float | None = None, strict: bool = False,
            maximum: float | None = None) -> Any:  # the number (int or float), or default
    if key not in tbl:
        if required:
            raise ConfigError(config_key(table, key), "missing key (required)")
        return default
    x = tbl[key]
    if isinstance(x, bool) or not isinstance(x, (int, float)) or (integer and not isinstance(x, int)):
        want = "an integer" if integer else "a number"
        raise ConfigError(config_key(table, key), f"must be {want}, got {_type_name(x)} ({_short(x)})")
    if isinstance(x, int) and not integer:
        try:  # TOML integers are unbounded here; a number must fit a float
            x = float(x)
        except OverflowError:
            raise ConfigError(config_key(table, key),
                              f"must be a number within the float range, got {_short(x)}") from None
    if isinstance(x, float) and not np.isfinite(x):
        raise ConfigError(config_key(table, key), f"must be finite, got {x!r}")
    if maximum is not None and x > maximum:
        raise ConfigError(config_key(table, key), f"must be at most {maximum}, got {_short(x)}")
    if minimum is not None and (x <= minimum if strict else x < minimum):
        raise ConfigError(config_key(table, key), f"must be {'>' if strict else '>='} {minimum}, got {x!r}")
    return x


def _entries(n: int) -> str:
    return f"{n} entr{'y' if n == 1 else 'ies'}"


def _vector(x: Any, key: str, table: str, n: int | None = None, what: str = "") -> np.ndarray:
    if not isinstance(x, list):
        raise ConfigError(config_key(table, key), f"must be an array of numbers, got {_type_name(x)} ({x!r})")
    for i, v in enumerate(x):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(config_key(table, key), f"entry {i} must be a number, got {_type_name(v)} ({v!r})")
    if n is not None and len(x) != n:
        raise ConfigError(config_key(table, key), f"must have {_entries(n)}{what}, got {len(x)}")
    if not len(x):
        raise ConfigError(config_key(table, key), "must not be empty")
    return np.array(x, dtype=float)


def _matrix(x: Any, key: str, table: str, shape: tuple[int, int] | None = None, what: str = "") -> np.ndarray:
    if not isinstance(x, list) or not x or not all(isinstance(r, list) for r in x):
        raise ConfigError(config_key(table, key), f"must be an array of rows (arrays of numbers), got {_type_name(x)}")
    widths = {len(r) for r in x}
    if len(widths) != 1:
        raise ConfigError(config_key(table, key), f"rows must all have the same length, got lengths {sorted(widths)}")
    for i, r in enumerate(x):
        for j, v in enumerate(r):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ConfigError(config_key(table, key), f"entry ({i}, {j}) must be a number, got {_type_name(v)} "
                                                      f"({v!r})")
    m = np.array(x, dtype=float)
    if shape is not None and m.shape != shape:
        raise ConfigError(config_key(table, key), f"must have shape {shape[0]} x {shape[1]}{what}, got "
                                              f"{m.shape[0]} x {m.shape[1]}")
    return m


def _per_channel(spec: dict[str, Any], key: str, m: int, *, minimum: float | None, strict: bool,
               table: str = "design", required: bool = True, default: Any = None, channel: str = "input") -> Any:
    """A per-channel value (``K``, ``phi``, ``u_max`` per input; ``reference`` per output): a number (every
    channel) or, for ``m > 1`` channels, an array of ``m`` numbers."""
    if m > 1 and isinstance(spec.get(key), list):  # one channel: a number
        vals = _vector(spec[key], key, table, m, f" (one per {channel}, {'m' if channel == 'input' else 'p'} = {m})")
        if minimum is not None:
            bad = np.flatnonzero(vals <= minimum if strict else vals < minimum)
            if bad.size:
                raise ConfigError(config_key(table, key), f"entry {int(bad[0])} must be {'>' if strict else '>='} "
                                                      f"{minimum}, got {vals[bad[0]]!r}")
        bad = np.flatnonzero(~np.isfinite(vals))
        if bad.size:
            raise ConfigError(config_key(table, key), f"entry {int(bad[0])} must be finite, got {vals[bad[0]]!r}")
        return vals
    return _number(spec, key, table, required=required, default=default, minimum=minimum, strict=strict)


def _sliding_poles(x: Any, key: str, table: str, model: Model) -> list[complex]:
    """The ``n - m`` eigenvalues of the sliding motion (``[design] poles``, a row of ``[grid] poles``)."""
    n, m = model.n, model.m
    what = (f" (n - 1 for the {n}-state design model)" if m == 1 else
            f" (n - m = {n} - {m} for the {n}-state design model of {m} inputs)")
    return _poles(x, key, table, n - m, what)


def _poles(x: Any, key: str, table: str, n: int, what: str = "") -> list[complex]:
    if not isinstance(x, list):
        raise ConfigError(config_key(table, key), f"must be an array of poles, got {_type_name(x)} ({x!r})")
    out = []
    for i, v in enumerate(x):
        if isinstance(v, bool):
            raise ConfigError(config_key(table, key), f"entry {i} must be a number or a string like \"0.5+0.2j\", "
                                                  "got a boolean")
        if isinstance(v, (int, float)):
            out.append(complex(v))
        elif isinstance(v, str):
            text = v.replace(" ", "")
            if text.endswith("i"):
                text = text[:-1] + "j"
            try:
                out.append(complex(text))
            except ValueError:
                raise ConfigError(config_key(table, key), f"entry {i} ({v!r}) is not a complex number; write it "
                                                      "like \"0.744+0.667j\"") from None
        else:
            raise ConfigError(config_key(table, key), f"entry {i} must be a number or a string like \"0.5+0.2j\", got "
                                                  f"{_type_name(v)}")
    if len(out) != n:
        raise ConfigError(config_key(table, key), f"must have {_entries(n)}{what}, got {len(out)}")
    return out


@contextmanager
def reported_at(key: str, **arguments: str) -> Iterator[None]:
    """Report a library error raised while using the config entry ``key`` as a ConfigError on that key, or on
    ``arguments[name]`` when the library names another argument ``name`` that comes from another key."""
    try:
        yield
    except ObdsmcError as exc:
        msg = str(exc)
        name = key.split()[-1]
        for arg, where in arguments.items():
            if msg.startswith(arg + ": ") or msg.startswith(arg + "["):  # "q: ..." or "q[1]: ..." (one input)
                key, name = where, arg
                break
        if msg.startswith(name + ": "):  # the library names the argument too: say it once
            msg = msg[len(name) + 2:]
        raise ConfigError(key, msg) from None


def _model(spec: Any, table: str) -> Model:
    if isinstance(spec, str):
        spec = {"builtin": spec}
    if not isinstance(spec, dict):
        raise ConfigError(config_key(table), f"must be a table or the name of a built-in model, got {_type_name(spec)}")
    if "builtin" in spec:
        name = spec["builtin"]
        if not isinstance(name, str) or name not in _BUILTINS:
            raise ConfigError(config_key(table, "builtin"), f"must be one of {', '.join(map(repr, _BUILTINS))}, got "
                                                        f"{name!r}")
        _check_keys(spec, _BUILTINS[name] | {"builtin"}, table)
        opts = {k: v for k, v in spec.items() if k != "builtin"}
        for k, v in opts.items():
            if k == "damping":
                if v not in ("printed", "physical"):
                    raise ConfigError(config_key(table, k), f"must be \"printed\" or \"physical\", got {v!r}")
            elif k == "printed":
                if not isinstance(v, bool):
                    raise ConfigError(config_key(table, k), f"must be true or false, got {_type_name(v)} ({v!r})")
            else:
                _number(spec, k, table, minimum=0, strict=k != "zeta")
        with reported_at(config_key(table)):
            return models.flexible_beam(**opts) if name == "flexible_beam" else models.reduced_beam()
    _check_keys(spec, _MATRIX_KEYS | _CONTINUOUS_KEYS | {"builtin"}, table)
    if any(k in spec for k in _CONTINUOUS_KEYS):
        return _continuous_model(spec, table)
    for key in ("A", "B", "C", "Ts"):
        if key not in spec:
            raise ConfigError(config_key(table, key), "missing key: give A, B, C and Ts, or Ac, Bc, Cc and Ts, or "
                                                  "builtin = \"flexible_beam\" / \"reduced_beam\"")
    A, B, C, Ts, name = _system(spec, table, "A", "B", "C")
    with reported_at(config_key(table)):
        return Model(A, B, C, Ts, name=name or f"{table} from config")


def _io_matrix(x: Any, key: str, table: str, n: int, axis: int, matrix_shape: str, vector_what: str) -> np.ndarray:
    """``B`` or ``C`` of a model table: an array of rows (several inputs / outputs) whose dimension ``axis`` must be
    ``n``, or a vector of ``n`` numbers (one input / output)."""
    if isinstance(x, list) and x and all(isinstance(r, list) for r in x):
        M = _matrix(x, key, table)
        if M.shape[axis] != n:
            raise ConfigError(config_key(table, key), f"must have {matrix_shape}, got {M.shape[0]} x {M.shape[1]}")
        return M
    return _vector(x, key, table, n, vector_what)


def _system(spec: dict[str, Any], table: str, a: str, b: str, c: str) -> tuple[Any, Any, Any, float, str]:
    """The matrices under the keys ``a`` (square), ``b``, ``c`` (one entry per state), ``Ts`` and ``name`` of a
    ``[model]`` / ``[plant]`` table, each checked and named by its key."""
    A = _matrix(spec[a], a, table)
    n = A.shape[0]
    if A.shape != (n, n):
        raise ConfigError(config_key(table, a), f"must be square, got {A.shape[0]} x {A.shape[1]}")
    # One input (output): a vector; several: B an array of n rows of m, C an array of p rows of n.
    B = _io_matrix(spec[b], b, table, n, 0, f"n = {n} rows (one per row of {a}), one column per input",
                   f" (one per row of {a}, n = {n})")
    C = _io_matrix(spec[c], c, table, n, 1, f"n = {n} columns (one per column of {a}), one row per output",
                   f" (one per column of {a}, n = {n})")
    Ts = _number(spec, "Ts", table, minimum=0, strict=True)
    name = spec.get("name", "")
    if not isinstance(name, str):
        raise ConfigError(config_key(table, "name"), f"must be a string, got {_type_name(name)}")
    return A, B, C, Ts, name


def _continuous_model(spec: dict[str, Any], table: str) -> Model:
    """``[model]`` / ``[plant]`` given as ``Ac``, ``Bc``, ``Cc`` (or ``C``) and ``Ts``: the zero-order hold of
    :func:`obdsmc.c2d`; the model keeps ``Ac`` and ``Bc``."""
    discrete = sorted(k for k in ("A", "B") if k in spec)
    if discrete:
        raise ConfigError(config_key(table, discrete[0]), "give either A, B, C (discrete) or Ac, Bc, Cc (continuous, "
                                                      "discretised at Ts), not both")
    if "C" in spec and "Cc" in spec:
        raise ConfigError(config_key(table, "C"), "give Cc or C (the same matrix under a zero-order hold), not both")
    out_key = "C" if "C" in spec else "Cc"
    for key in ("Ac", "Bc", out_key, "Ts"):
        if key not in spec:
            raise ConfigError(config_key(table, key), "missing key: a continuous model is Ac, Bc, Cc and Ts (the "
                                                  "sampling period of its zero-order hold)")
    Ac, Bc, C, Ts, name = _system(spec, table, "Ac", "Bc", out_key)
    with reported_at(config_key(table, "Ac"), Bc=config_key(table, "Bc"), Ts=config_key(table, "Ts")):
        A, B = c2d(Ac, Bc, Ts)
    with reported_at(config_key(table)):
        return Model(A, B, C, Ts, name=name or f"{table} from config", Ac=Ac, Bc=Bc)


def _observer(obs: dict[str, Any], model: Model) -> np.ndarray:
    """The observer gain ``H`` of an ``[observer]`` table: placed poles, the gain itself, or the steady-state
    Kalman gain of the covariances ``Qn`` (n x n, or a number: ``Qn I``) and ``Rn`` (p x p, or a number)."""
    n, p = model.n, model.p
    given = [k for k in ("poles", "H", "Qn") if k in obs]
    if "Rn" in obs and "Qn" not in obs:
        raise ConfigError(config_key("observer", "Rn"), "the Kalman observer needs Qn (the process-noise covariance) "
                                                    "with Rn")
    if len(given) != 1:
        raise ConfigError(config_key("observer", given[1] if given else None),
                          "give exactly one of poles, H, Qn with Rn (Kalman)" + ("" if given else " (missing key)"))
    per = f" (one per state of the {n}-state design model)"
    with reported_at(config_key("observer", given[0]), Qn=config_key("observer", "Qn"),
                     Rn=config_key("observer", "Rn")):
        if given[0] == "poles":
            return observer_gain(model.A, model.C, _poles(obs["poles"], "poles", "observer", n, per))
        if given[0] == "H":
            if p > 1:
                return _matrix(obs["H"], "H", "observer", (n, p), " (one row per state, one column per output)")
            return _vector(obs["H"], "H", "observer", n, per)
        if "Rn" not in obs:
            raise ConfigError(config_key("observer", "Rn"), "missing key: the Kalman observer needs Rn (the "
                                                        "measurement-noise covariance) with Qn")
        Qn = _covariance(obs, "Qn", n, f" (n x n for the {n}-state design model)", strict=False)
        Rn = _covariance(obs, "Rn", p, f" (p x p for the design model's {p} output{'s' if p > 1 else ''})",
                         strict=True)
        return kalman_gain(model.A, model.C, Qn, Rn)


def _covariance(obs: dict[str, Any], key: str, dim: int, what: str, *, strict: bool) -> np.ndarray:
    """A covariance of the Kalman observer: a ``dim x dim`` array, or a number ``q`` for ``q I``."""
    if isinstance(obs[key], list):
        return _matrix(obs[key], key, "observer", (dim, dim), what)
    q = _number(obs, key, "observer", minimum=0, strict=strict)
    return np.asarray(q * np.eye(dim))


def load_config(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read and check a ``simulate`` config; returns the built objects.

    Returns
    -------
    dict
        ``model``, ``plant`` (``Model``), ``controller`` (``Controller``), ``xd`` (ndarray) and ``sim`` (the
        keyword arguments of :func:`obdsmc.simulate`).

    Raises
    ------
    ConfigError
        The file is unreadable or not TOML, or an entry is unknown, missing, of the wrong type or shape, or
        rejected by the design routines (the message names the key).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, ValueError) as exc:  # ValueError: a NUL byte in the path
        if isinstance(exc, UnicodeDecodeError):
            raise ConfigError("", f"not a text file: not valid UTF-8 at byte {exc.start}") from None
        raise ConfigError("", f"cannot read the config ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        cfg = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("", f"not valid TOML: {' '.join(str(exc).split())}") from None
    _check_keys(cfg, _TABLES, "top level")
    for table, need in _TABLES.items():
        if need == "required" and table not in cfg:
            raise ConfigError(config_key(table), "missing table (required)")
    for table in ("design", "observer", "simulation"):
        if not isinstance(cfg[table], dict):
            raise ConfigError(config_key(table), f"must be a table, got {_type_name(cfg[table])}")
    model = _model(cfg["model"], "model")
    plant = _model(cfg["plant"], "plant") if "plant" in cfg else model
    if plant.Ts != model.Ts:
        raise ConfigError(config_key("plant", "Ts"), f"must equal the design model's sampling period {model.Ts}, got "
                                                 f"{plant.Ts}")
    n = model.n
    per = f" (one per state of the {n}-state design model)"

    des = cfg["design"]
    _check_keys(des, _DESIGN_KEYS, "design")
    given = [k for k in _DESIGN_SURFACES if k in des]
    if not given:
        raise ConfigError(config_key("design"), "missing key: give one of poles (place_g), Q or Q_diag (lqsmc), G")
    if len(given) > 1:
        raise ConfigError(config_key("design", given[1]), f"give only one of poles, Q, Q_diag, G (found {given})")
    K = _per_channel(des, "K", model.m, minimum=0, strict=False)
    phi = _per_channel(des, "phi", model.m, minimum=0, strict=True)
    key = given[0]
    with reported_at(config_key("design", key)):
        if key == "poles":
            G = place_g(model.A, model.B, _sliding_poles(des[key], key, "design", model))
        elif key == "Q":
            G = lqsmc(model.A, model.B, _matrix(des[key], key, "design", (n, n), per))
        elif key == "Q_diag":
            G = lqsmc(model.A, model.B, np.diag(_vector(des[key], key, "design", n, per)))
        elif model.m > 1:
            G = _matrix(des[key], key, "design", (model.m, n), f" (one row per input, one column per state)")
        else:
            G = _vector(des[key], key, "design", n, per)

    obs = cfg["observer"]
    _check_keys(obs, _OBSERVER_KEYS, "observer")
    H = _observer(obs, model)
    law = _law(des, model.m)
    names = {k: config_key("design", k) for k in _law_keys()}
    with reported_at(config_key("design"), **names):
        controller = Controller(model, G, H, K, phi, **law)

    sim = cfg["simulation"]
    _check_keys(sim, _SIM_KEYS, "simulation")
    steps = _number(sim, "steps", "simulation", required=True, integer=True, minimum=1)
    if "rho" in sim and "settling_time" in sim:
        raise ConfigError(config_key("simulation", "rho"), "give settling_time or rho, not both")
    rho = _number(sim, "rho", "simulation", minimum=0, strict=True)
    settling = _number(sim, "settling_time", "simulation", default=1.0, minimum=0, strict=True)
    # The step of the Xd-generator: one level per output (a number: every output at that level; 0 for a
    # regulation from x0).
    reference = _per_channel(sim, "reference", model.p, minimum=None, strict=False, table="simulation",
                           required=False, channel="output")
    levels = (None if reference is None else np.full(model.p, float(reference)) if np.ndim(reference) == 0
              else reference)
    # A zero step (a regulation from x0) is x_d = 0 whatever the weight: there is no settling time to search for.
    if levels is not None and not np.any(levels) and rho is None:
        rho = 1.0
    try:
        with reported_at(config_key("simulation", "rho" if rho is not None else "settling_time"),
                 steps=config_key("simulation", "steps"), r=config_key("simulation", "reference")):
            xd = xd_lqr(model, steps, settling, rho=rho, r=levels)
    except ConfigError as exc:
        if levels is not None or exc.key != config_key("simulation", "reference"):
            raise
        raise ConfigError(exc.key, f"the default step, 1 for every output: {exc.problem}; or reference = 0 for a "
                                   "regulation from x0") from None
    kw = {
        "plant": plant,
        "observer_delay": _number(sim, "observer_delay", "simulation", default=0, integer=True, minimum=0),
        "input_delay": _number(sim, "input_delay", "simulation", default=0, integer=True, minimum=0),
        "computation_delay": _number(sim, "computation_delay", "simulation", default=0, integer=True, minimum=0),
        "predictor": _flag(sim, "predictor", "simulation"),
        "u_max": _per_channel(sim, "u_max", model.m, minimum=0, strict=True, table="simulation", required=False),
        "disturbance": _number(sim, "disturbance", "simulation", minimum=0),
        "noise": _number(sim, "noise", "simulation", minimum=0),
        "seed": _number(sim, "seed", "simulation", default=0, integer=True, minimum=0, maximum=2**64 - 1),
        "divergence_bound": _number(sim, "divergence_bound", "simulation", default=1e6, minimum=0, strict=True),
    }
    if "x0" in sim:
        kw["x0"] = _vector(sim["x0"], "x0", "simulation", plant.n, f" (one per state of the {plant.n}-state plant)")
    if "xh0" in sim:
        kw["xh0"] = _vector(sim["xh0"], "xh0", "simulation", n, per)
    grid = cfg.get("grid")
    if grid is not None and not isinstance(grid, dict):
        raise ConfigError(config_key("grid"), f"must be a table, got {_type_name(grid)}")
    return {"model": model, "plant": plant, "controller": controller, "xd": xd, "sim": kw, "grid": grid}


_GRID_KEYS = {"G", "Q", "Q_diag", "poles", "K", "phi", "observer_delay", "input_delay", "computation_delay",
              "input_gain", "disturbance",
              "noise", "seed", "zip", "metrics", "width", "tail", "cutoff"}

#: [grid] keys that are options of obdsmc.sweep, not axes: passed through, their values checked by the sweep.
_GRID_OPTIONS = ("zip", "metrics", "width", "tail", "cutoff")


#: [grid] keys whose values are numbers, one per point (K and phi may also be rows of one number per input).
_GRID_NUMBERS = ("K", "phi", "observer_delay", "input_delay", "computation_delay", "input_gain", "disturbance",
                 "noise", "seed")


def _grid_entries(val: list[Any], key: str, check: Callable[[Any], Any], start: int = 0) -> list[Any]:
    """``check`` applied to every value of the ``[grid]`` array ``key``; a problem is named by its value's index
    (``start`` for the first of ``val``)."""
    out = []
    for i, x in enumerate(val, start):
        try:
            out.append(check(x))
        except ConfigError as exc:
            raise ConfigError(config_key("grid", key), f"value {i}: {exc.problem}") from None
    return out


def _grid_numbers(val: list[Any], key: str, m: int) -> list[Any]:
    """The values of a numeric ``[grid]`` key: numbers, or for ``K`` and ``phi`` of a model with ``m > 1`` inputs
    every value a number (every input) or every value a row of ``m`` numbers (one per input)."""
    rows = key in ("K", "phi") and m > 1 and isinstance(val[0], list)
    if rows:
        kind = f"an array of m = {m} numbers (one per input), as value 0"
    elif key in ("K", "phi") and m > 1:
        kind = "a number (every input), as value 0"
    elif key in ("K", "phi"):
        kind = "a number (the model has one input)"
    else:
        kind = "a number"
    for i, x in enumerate(val):
        if rows and isinstance(x, list):
            _grid_entries(val[i:i + 1], key, lambda r: _vector(r, key, "grid", m, f" (one per input, m = {m})"),
                          start=i)
        elif rows or isinstance(x, bool) or not isinstance(x, (int, float)):
            if not i:
                kind = kind.replace(", as value 0", "") if m == 1 or key not in ("K", "phi") else (
                    f"a number (every input) or an array of m = {m} numbers (one per input)")
            raise ConfigError(config_key("grid", key), f"value {i} must be {kind}, got {_type_name(x)} ({_short(x)})")
    return val


def grid_values(grid: dict[str, Any], model: Model) -> tuple[dict[str, Any], dict[str, Any]]:
    """The ``grid`` and the options (``zip``, ``metrics``, ``width``, ``tail``, ``cutoff``) of :func:`obdsmc.sweep`
    from a ``[grid]`` table, every
    value checked for its type and shape (its range is checked by the sweep)."""
    _check_keys(grid, _GRID_KEYS, "grid")
    n, m = model.n, model.m
    per = f" (one per state of the {n}-state design model)"
    surfaces = [k for k in grid if k in ("G", "Q", "Q_diag", "poles")]
    if len(surfaces) > 1:
        raise ConfigError(config_key("grid", surfaces[1]), f"give only one of G, Q, Q_diag, poles (found {surfaces}): "
                                                       "each sweeps the surface")
    values: dict[str, Any] = {}
    opts: dict[str, Any] = {}
    for key, val in grid.items():
        if key in _GRID_OPTIONS:
            opts[key] = val
            continue
        if not isinstance(val, list) or not val:
            got = "an empty array" if isinstance(val, list) else _type_name(val)
            raise ConfigError(config_key("grid", key), f"must be a non-empty array of values, got {got}")
        if key == "poles":
            values[key] = _grid_entries(val, key, lambda x: _sliding_poles(x, key, "grid", model))
        elif key == "Q_diag":
            values["Q"] = _grid_entries(val, key, lambda x: _vector(x, key, "grid", n, per))
        elif key == "Q":
            values[key] = _grid_entries(val, key, lambda x: _matrix(x, key, "grid", (n, n), per))
        elif key == "G" and m > 1:
            values[key] = _grid_entries(val, key, lambda x: _matrix(x, key, "grid", (m, n), " (one row per input, "
                                                                                       "one column per state)"))
        elif key == "G":
            values[key] = _grid_entries(val, key, lambda x: _vector(x, key, "grid", n, per))
        else:
            values[key] = _grid_numbers(val, key, m)
    if not values:
        raise ConfigError(config_key("grid"), "has no key to sweep (zip, metrics, width, tail and cutoff are "
                                              "options of the other keys)")
    return values, opts


#: Arguments of obdsmc.simulate / obdsmc.sweep that come from keys of [simulation]: a library error naming one is
#: reported on its key.
SIM_ARGUMENTS = {k: config_key("simulation", k) for k in ("observer_delay", "input_delay", "computation_delay",
                                                       "predictor", "x0", "xh0", "u_max",
                                                       "disturbance", "noise", "seed", "divergence_bound")}
