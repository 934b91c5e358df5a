"""Parameter-grid sweeps: the loop of :func:`obdsmc.simulate` run over a grid of designs, plants and conditions.

The thesis designs by trial and error (Chapter 4 tries surfaces, weights and delays one at a time); a sweep runs
every combination at once and keeps only the metrics. The Rust core lays simulations side by side, runs them on
the machine's vector units and on every core, computes the metrics on the fly (no trajectory is stored), and
releases the GIL. Each point is computed on its own from its index: results are identical to
:func:`obdsmc.simulate` followed by :func:`obdsmc.metrics` for the same point, whatever the number of threads, the
chunk size or the executor.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import IO, TYPE_CHECKING, Any, Callable, Literal, Union, cast

import numpy as np
import numpy.typing as npt

from obdsmc import _core, _executor, _scenario
from obdsmc import _validate as v
from obdsmc import design as d
from obdsmc import references as _references
from obdsmc._core import ParameterError, ShapeError, SurfaceError
from obdsmc._output import write_text
from obdsmc._typing import F64
from obdsmc.control import Controller, Trajectory, require_controller
from obdsmc.control import simulate as simulate_one
from obdsmc.system import Model, ModelLike, require_model, true_plant
from obdsmc.trajectory_metrics import (METRICS, OUTPUT_METRICS, SWEEP_METRICS, default_metrics, metric_names,
                                       reaching_options)

if TYPE_CHECKING:
    import os

    from obdsmc._core import Scenario

#: The index of one point of a sweep: a tuple of one integer per axis (or a flat integer).
Index = Union[int, np.integer[Any], tuple[Union[int, np.integer[Any]], ...]]

__all__ = ["SweepResult", "sweep"]

#: The grid keys, in the order they are documented.
KEYS = ("G", "Q", "poles", "K", "phi", "observer_delay", "input_delay", "computation_delay", "plant", "input_gain", "disturbance",
        "noise", "seed", "law")

#: The keywords of a :class:`Controller` that belong to a law (all ``None`` for the boundary-layer law).
_LAW_KEYWORDS = ("q", "epsilon", "d_lower", "d_upper", "reaching_steps", "k1", "k2")

_FAILED = -2
#: The most threads a sweep may ask for: 4 per core (more only costs time to start them).
MAX_THREADS = 4 * (os.cpu_count() or 1)


# ---------------------------------------------------------------------------------------------------------------
# The grid


def _vector_axis(x: Any, key: str, n: int) -> np.ndarray:
    arr = v.array(x, f"grid[{key!r}]")
    if arr.ndim != 2 or arr.shape[1] != n:
        raise ShapeError(f"grid[{key!r}]: must have shape (M, {n}), one row per value, got shape {arr.shape}")
    return np.ascontiguousarray(arr)


def _scalar_axis(x: Any, key: str, *, nonneg: bool = False, positive: bool = False) -> np.ndarray:
    if np.asarray(v.unmasked(x, f"grid[{key!r}]")).dtype == bool:
        raise ParameterError(f"grid[{key!r}]: must hold numbers, got booleans")
    arr = v.array(x, f"grid[{key!r}]")
    if arr.ndim != 1:
        raise ShapeError(f"grid[{key!r}]: must be a 1-D sequence of values, got shape {arr.shape}")
    bad = ~np.isfinite(arr) | ((arr < 0) if nonneg else False) | ((arr <= 0) if positive else False)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        what = "positive and finite" if positive else ("non-negative and finite" if nonneg else "finite")
        raise ParameterError(f"grid[{key!r}][{i}]: must be {what}, got {arr[i]}")
    return np.ascontiguousarray(arr)


def _gain_axis(x: Any, key: str, ndim: int = 1) -> np.ndarray:
    """The ``"K"`` or ``"phi"`` axis (``ndim=2``: one row of ``m`` values per point), each value refused by the
    check every entry point uses (the core's words), naming ``grid['K'][i]`` (``grid['K'][i][j]``: row ``i``,
    input ``j``)."""
    if np.asarray(v.unmasked(x, f"grid[{key!r}]")).dtype == bool:
        raise ParameterError(f"grid[{key!r}]: must hold numbers, got booleans")
    arr = v.array(x, f"grid[{key!r}]")
    if arr.ndim != ndim:
        raise ShapeError(f"grid[{key!r}]: must be a 1-D sequence of values, got shape {arr.shape}")
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        ok = (np.isfinite(arr) & (arr >= 0)) if key == "K" else ((arr > 0) & np.isfinite(arr) & np.isfinite(1 / arr))
    if not np.all(ok):
        idx = tuple(int(i) for i in np.argwhere(~ok)[0])
        where = "".join(f"[{i}]" for i in idx)
        (v.sliding_gain if key == "K" else v.boundary_layer)(float(arr[idx]), f"grid[{key!r}]{where}")
    return np.ascontiguousarray(arr)


def _int_axis(x: Any, key: str, check: Callable[[Any, str], int]) -> np.ndarray:
    # Python integers are checked as given: np.asarray would turn a list that mixes values >= 2**63 with small
    # ones into float64.
    x = v.unmasked(x, f"grid[{key!r}]")
    if isinstance(x, np.ndarray):
        if x.ndim != 1:
            raise ShapeError(f"grid[{key!r}]: must be a 1-D sequence of values, got shape {x.shape}")
        items = x.tolist()
    else:
        try:
            items = list(x)
        except TypeError:
            raise ShapeError(f"grid[{key!r}]: must be a 1-D sequence of values, got {type(x).__name__}") from None
        if any(np.ndim(val) != 0 for val in items):
            raise ShapeError(f"grid[{key!r}]: must be a 1-D sequence of values, got nested sequences")
    return np.array([check(val, f"grid[{key!r}][{i}]") for i, val in enumerate(items)], dtype=np.uint64)


def _plants(x: Any, model: Model) -> list[Model]:
    """The ``"plant"`` axis: a non-empty sequence of :class:`Model` of one order, sampled as ``model``."""
    try:
        plants = list(x)
    except TypeError:
        raise ParameterError("grid['plant']: must be a sequence of obdsmc.Model") from None
    if not plants:
        raise ShapeError("grid['plant']: has no values")
    for i, p in enumerate(plants):
        name = f"grid['plant'][{i}]"
        p = plants[i] = require_model(p, name)
        if p.n != plants[0].n:
            raise ShapeError(f"{name}: has order {p.n}; every plant of the grid must have the order of the first, "
                             f"{plants[0].n}")
        true_plant(model, p, name)
    return plants


def _component_columns(cols: dict[str, tuple[np.ndarray, np.ndarray | None]], name: str, arr: np.ndarray,
                       rows: np.ndarray) -> None:
    """One column per component of the values ``arr`` (``(M, ...)``) of a vector-valued key: ``G[j]`` for
    ``(M, n)``, ``G[i,j]`` for the ``(M, m, n)`` surfaces of several inputs."""
    for idx in np.ndindex(*arr.shape[1:]):
        cols[f"{name}[{','.join(map(str, idx))}]"] = (np.ascontiguousarray(arr[(slice(None), *idx)]), rows)


@dataclass(frozen=True)
class _Axis:
    key: str
    values: Any  # what the user gave, normalised (coordinates)
    core: Any  # what the core takes
    length: int
    reasons: tuple[str, ...] = ()  # why each designed surface failed ("" where it did not)


def _axis(key: str, x: Any, ctl: Controller, on_error: str, scenario: Any) -> _Axis:  # scenario: a Scenario
    """The axis of grid key ``key`` with values ``x``, checked (and its surfaces designed, for ``Q`` and
    ``poles``)."""
    m = ctl.model
    if key == "G" and m.m > 1:
        arr = v.array(x, "grid['G']")
        if arr.ndim != 3 or arr.shape[1:] != (m.m, m.n):
            raise ShapeError(f"grid['G']: must have shape (M, {m.m}, {m.n}), one (m, n) surface per value for a model "
                             f"of {m.m} inputs, got shape {arr.shape}")
        arr = np.ascontiguousarray(arr)
        v.finite(arr, "grid['G']")
        return _Axis("G", arr, arr, arr.shape[0])
    if key in ("K", "phi") and m.m > 1 and np.ndim(v.unmasked(x, f"grid[{key!r}]")) == 2:
        arr = v.array(x, f"grid[{key!r}]")
        if arr.shape[1] != m.m:
            raise ShapeError(f"grid[{key!r}]: must have shape (M,) or (M, {m.m}) (one value per input), got shape "
                             f"{arr.shape}")
        per_input = _gain_axis(arr, key, ndim=2)  # a bad value named grid[key][i][j]: row i, input j
        return _Axis(key, arr, per_input, arr.shape[0])
    if key == "G":
        arr = _vector_axis(x, "G", m.n)
        v.finite(arr, "grid['G']")
        return _Axis("G", arr, arr, arr.shape[0])
    if key in ("Q", "poles"):
        rows = d.lqsmc_rows if key == "Q" else d.place_g_rows
        G, reasons = rows(m.A, m.B, v.unmasked(x, f"grid[{key!r}]"), f"grid[{key!r}]")
        G = d.batch_result(G, reasons, on_error)
        return _Axis(key, np.asarray(x), np.ascontiguousarray(G), G.shape[0], tuple(reasons))
    if key in ("K", "phi"):
        arr = _gain_axis(x, key)
        return _Axis(key, arr, arr, arr.shape[0])
    if key in ("observer_delay", "input_delay", "computation_delay"):
        arr = _int_axis(x, key, v.delay)
        return _Axis(key, arr.astype(np.int64), arr, arr.shape[0])
    if key == "seed":
        arr = _int_axis(x, key, v.seed)
        return _Axis(key, arr, arr, arr.shape[0])
    if key == "plant":
        plants = _plants(x, m)
        core = tuple(np.ascontiguousarray(np.stack([getattr(p, name) for p in plants])) for name in "ABC")
        return _Axis(key, plants, core, len(plants))
    if key == "input_gain":
        arr = _scalar_axis(x, key)
        return _Axis(key, arr, arr, arr.shape[0])
    if key == "law":
        specs = _law_axis(x, ctl)
        laws: list[dict[str, Any]] = []
        for spec in specs:
            law = _scenario.law_options(with_law(ctl, spec))
            # every per-input value as m values: the core reads them without the model
            laws.append({k: (np.full(m.m, val, dtype=float) if np.ndim(val) == 0 else np.asarray(val, dtype=float))
                         if k in ("q_ts", "epsilon_ts", "d_lower", "d_upper") else val for k, val in law.items()})
        return _Axis(key, tuple(specs), laws, len(specs))
    if key in ("disturbance", "noise"):
        if scenario[f"{key}_std"] is not None:
            raise ParameterError(f"grid[{key!r}]: the keyword {key}= already sets a white-noise level; give the level "
                                 "either as the keyword or as a grid key, not both")
        arr = _scalar_axis(x, key, nonneg=True)
        return _Axis(key, arr, arr, arr.shape[0])
    raise ParameterError(f"grid: unknown key {key!r}; known: {', '.join(KEYS)}")


def _law_axis(x: Any, ctl: Controller) -> list[dict[str, Any]]:
    """The values of a ``"law"`` axis as ``{"law": name, **keywords}`` each, every one checked as the
    :class:`Controller` checks its law (errors named ``grid['law'][i]``)."""
    if isinstance(x, (str, dict)) or not isinstance(x, (list, tuple)):
        raise ParameterError(f"grid['law']: must be a list of laws (a name, or a dict of 'law' and its keywords), "
                             f"got {type(x).__name__}")
    specs = []
    for i, val in enumerate(x):
        spec = {"law": val} if isinstance(val, str) else dict(val) if isinstance(val, dict) else None
        if spec is None or "law" not in spec:
            raise ParameterError(f"grid['law'][{i}]: must be a law's name or a dict with the key 'law' and the law's "
                                 f"keywords, got {val!r}")
        unknown = [k for k in spec if k != "law" and k not in _LAW_KEYWORDS]
        if unknown:
            raise ParameterError(f"grid['law'][{i}]: unknown keyword {unknown[0]!r}; a law takes "
                                 f"{', '.join(_LAW_KEYWORDS)}")
        try:
            with_law(ctl, spec)
        except (ParameterError, ShapeError) as e:
            raise type(e)(f"grid['law'][{i}]: {e}") from None
        specs.append(spec)
    return specs


def with_law(ctl: Controller, spec: dict[str, Any]) -> Controller:
    """``ctl`` running the law ``spec`` (``{"law": name, **keywords}``), the other laws' keywords cleared."""
    cleared: dict[str, Any] = {k: None for k in _LAW_KEYWORDS}
    return dataclasses.replace(ctl, **{**cleared, **spec})


def _law_label(spec: dict[str, Any]) -> str:
    """A law of a ``"law"`` axis as a table cell: ``gao(q=10.0, epsilon=2.0)``, or the name alone."""
    args = ", ".join(f"{k}={np.asarray(val).tolist()}" for k, val in spec.items() if k != "law")
    return f"{spec['law']}({args})" if args else str(spec["law"])


def _groups(grid: dict[str, Any], zip_: Any) -> list[list[str]]:
    """The keys of each group, in grid order (a zipped group sits where its first key is)."""
    keys = list(grid)
    if zip_ is None or zip_ is False:
        return [[k] for k in keys]
    if zip_ is True:
        return [keys] if keys else []
    bad = ParameterError(f"zip: must be True, a group of grid keys such as ('K', 'phi'), or a list of such groups, "
                         f"got {zip_!r}")
    if isinstance(zip_, str) or not isinstance(zip_, (list, tuple)):
        raise bad
    # ("K", "phi") is one group; [("K", "phi"), ("Q", "seed")] are two.
    zgroups = [list(zip_)] if all(isinstance(k, str) for k in zip_) else zip_
    if not all(isinstance(g, (list, tuple)) and all(isinstance(k, str) for k in g) for g in zgroups):
        raise bad
    where: dict[str, int] = {}
    for gi, g in enumerate(zgroups):
        if len(g) < 2:
            raise ParameterError(f"zip: each zipped group needs at least two keys, got {list(g)!r}")
        for k in g:
            if k not in grid:
                raise ParameterError(f"zip: {k!r} is not a key of the grid")
            if k in where:
                raise ParameterError(f"zip: {k!r} is listed twice" if where[k] == gi else f"zip: {k!r} is in two groups")
            where[k] = gi
    out, placed = [], set()
    for k in keys:
        if k not in where:
            out.append([k])
        elif where[k] not in placed:
            placed.add(where[k])
            out.append([kk for kk in keys if where.get(kk) == where[k]])
    return out


# ---------------------------------------------------------------------------------------------------------------
# Running


@dataclass(frozen=True, eq=False)
class SweepResult:
    """The metrics of every point of a sweep, shaped by its grid.

    ``result["ise"]`` is that metric's array, of shape :attr:`shape` (one axis per group of grid keys: each key,
    or each zipped group, in grid order). ``result["diverged"]`` and ``result["diverged_at"]`` are always there.
    A metric of one channel (``sweep(..., per_channel=True)``) is a column of its own, ``result["ise[level1]"]``,
    in :meth:`to_pandas`, :meth:`to_csv` (its name quoted when it holds a comma or a quote), :meth:`argmin` and
    :meth:`to_xarray` like any metric.

    Attributes
    ----------
    dims : tuple of str
        The name of each axis: the key, or the zipped keys joined by ``"+"``.
    shape : tuple of int
    coords : dict
        Each grid key's values, as given (for ``"plant"``, the list of models).
    surfaces : ndarray, shape (M, n) or None
        The surfaces of the ``"G"``, ``"Q"`` or ``"poles"`` axis (designed in Rust for ``Q`` and ``poles``).
    metrics : dict of str to ndarray
        Each metric's array. ``inf`` where the point diverged; NaN where its surface was unusable (see
        :attr:`failed`).
    diverged : ndarray of bool
    diverged_at : ndarray of int
        The sample whose step left the divergence bound, -1 where the point did not diverge.
    failed : ndarray of bool
        Points whose surface could not be used (a failed design with ``on_error="nan"``, or ``G B = 0``).
    reasons : dict of int to str
        Why, for each failed row of the surface axis.
    elapsed : float
        Wall time of the sweep in seconds.
    """

    dims: tuple[str, ...]
    shape: tuple[int, ...]
    coords: dict[str, Any]  # per key: its values as given, normalised (arrays, or a list of Models)
    surfaces: F64 | None
    metrics: dict[str, F64]
    diverged: npt.NDArray[np.bool_]
    diverged_at: npt.NDArray[np.int64]
    failed: npt.NDArray[np.bool_]
    reasons: dict[int, str]
    elapsed: float
    _groups: tuple[tuple[str, ...], ...]
    _spec: dict[str, Any]

    def __getitem__(self, name: str) -> npt.NDArray[Any]:
        if name == "diverged":
            return self.diverged
        if name == "diverged_at":
            return self.diverged_at
        if name == "failed":
            return self.failed
        try:
            return self.metrics[name]
        except KeyError:
            raise KeyError(f"{name!r} is not a metric of this sweep; it has {', '.join(self.metrics)}") from None

    def __len__(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64))

    def __repr__(self) -> str:
        dims = ", ".join(f"{n}: {s}" for n, s in zip(self.dims, self.shape))
        return (f"SweepResult({len(self)} points ({dims}); metrics {', '.join(self.metrics)}; "
                f"{int(self.diverged.sum())} diverged, {int(self.failed.sum())} failed)")

    def _index(self, index: Any) -> tuple[int, ...]:
        if isinstance(index, (int, np.integer)) and not isinstance(index, bool) and len(self.shape) != 1:
            if not 0 <= index < len(self):
                raise ParameterError(f"index: a flat index must be in [0, {len(self)}), got {index}")
            index = np.unravel_index(int(index), self.shape)
        if not isinstance(index, tuple):
            index = (index,)
        if len(index) != len(self.shape):
            raise ParameterError(f"index: needs {len(self.shape)} entries (one per axis {self.dims}), got {index!r}")
        out = []
        for i, (j, n) in enumerate(zip(index, self.shape)):
            if isinstance(j, bool) or not isinstance(j, (int, np.integer)) or not -n <= j < n:
                raise ParameterError(f"index: entry {i} must be an integer in [0, {n}), got {j!r}")
            out.append(int(j) % n)
        return tuple(out)

    def point(self, index: Index) -> dict[str, Any]:
        """The parameters of one point: ``{key: value}`` for every grid key (``"G"`` is added for ``Q`` and
        ``poles``)."""
        idx = self._index(index)
        out = {}
        for keys, i in zip(self._groups, idx):
            for k in keys:
                out[k] = self.coords[k][i]
                if k in ("Q", "poles"):
                    out["G"] = self.surfaces[i]  # type: ignore[index]  # designed for Q and poles
        return out

    def simulate(self, index: Index) -> Trajectory:
        """Runs point ``index`` again with :func:`obdsmc.simulate`, for its whole trajectory.

        The trajectory's :func:`obdsmc.metrics` (and :func:`obdsmc.reaching_metrics`, with the sweep's ``width``,
        ``tail`` and ``cutoff``) are the sweep's numbers for that point, bit for bit.
        """
        spec = self._spec
        idx = self._index(index)
        if self.failed[idx]:
            raise ParameterError(f"index: point {idx} has no simulation: its surface failed "
                                 f"({next(iter(self.reasons.values()), '')})")
        pt = self.point(idx)
        ctl, scenario = spec["controller"], spec["scenario"]
        G = pt.get("G", ctl.G)

        def gain(key: str, base: Any) -> Any:
            val = pt.get(key, base)
            return float(val) if np.ndim(val) == 0 else np.asarray(val, dtype=float)

        ctl = dataclasses.replace(ctl, G=G, K=gain("K", ctl.K), phi=gain("phi", ctl.phi))
        if "law" in pt:
            ctl = with_law(ctl, pt["law"])
        plant = pt.get("plant", spec["plant"])
        if "input_gain" in pt:
            plant = Model(plant.A, pt["input_gain"] * plant.B, plant.C, plant.Ts, name=plant.name,
                          state_names=plant.state_names, state_units=plant.state_units,
                          input_names=plant.input_names, output_names=plant.output_names,
                          input_name=plant.input_name, output_name=plant.output_name,
                          input_unit=plant.input_unit, output_unit=plant.output_unit)

        def signal(key: str) -> Any:
            base = scenario[key] if scenario[key] is not None else scenario[f"{key}_std"]
            level = pt.get(key)
            if level is None:
                return base
            return level * base if isinstance(base, np.ndarray) else float(level)

        return simulate_one(
            ctl, scenario["xd"], plant=plant,
            observer_delay=int(pt.get("observer_delay", scenario["observer_delay"])),
            input_delay=int(pt.get("input_delay", scenario["input_delay"])),
            computation_delay=int(pt.get("computation_delay", scenario["computation_delay"])),
            predictor=bool(scenario["predictor"]), x0=scenario["x0"], xh0=scenario["xh0"],
            disturbance=signal("disturbance"), noise=signal("noise"), u_max=scenario["u_max"],
            seed=int(pt.get("seed", scenario["seed"])), divergence_bound=scenario["divergence_bound"])

    def argmin(self, metric: str = "ise") -> tuple[int, ...]:
        """The index of the point with the smallest ``metric`` (diverged and failed points excluded)."""
        vals = np.where(self.diverged | self.failed, np.inf, self[metric])
        if not np.any(np.isfinite(vals)):
            raise ParameterError(f"metric: no point of the sweep has a finite {metric}")
        return tuple(int(i) for i in np.unravel_index(int(np.nanargmin(vals)), self.shape))

    def _columns(self) -> dict[str, np.ndarray]:
        cols = {}
        for gi, keys in enumerate(self._groups):
            grid_index = np.indices(self.shape)[gi].reshape(-1)
            for k in keys:
                vals = self.coords[k]
                if k in ("G", "Q", "poles", "plant"):
                    cols[k] = grid_index  # the row of that axis
                else:
                    cols[k] = np.asarray(vals)[grid_index]
        for name, arr in self.metrics.items():
            cols[name] = arr.reshape(-1)
        cols["diverged"] = self.diverged.reshape(-1)
        cols["diverged_at"] = self.diverged_at.reshape(-1)
        cols["failed"] = self.failed.reshape(-1)
        return cols

    def _value_columns(self) -> dict[str, np.ndarray]:
        """The columns of :meth:`to_pandas`, materialised (see :meth:`_column_parts`)."""
        return {name: base if rows is None else base[rows] for name, (base, rows) in self._column_parts().items()}

    def _column_parts(self) -> dict[str, tuple[np.ndarray, np.ndarray | None]]:
        """Each column of :meth:`to_pandas` as ``(base, rows)``: the column is ``base[rows]`` (a grid key: its
        values per row of its axis, and each point's row) or ``base`` itself (``rows`` is ``None``)."""
        index = np.indices(self.shape).reshape(len(self.shape), -1)
        cols: dict[str, tuple[np.ndarray, np.ndarray | None]] = {}
        for gi, keys in enumerate(self._groups):
            rows = index[gi]
            for k in keys:
                vals = self.coords[k]
                if k == "plant":
                    cols["plant"] = (np.arange(len(vals)), rows)
                    names = [p.name or f"plant {i}" for i, p in enumerate(vals)]
                    cols["plant_name"] = (np.array(names, dtype=object), rows)
                elif k in ("G", "Q", "poles"):
                    arr = np.asarray(vals)
                    cols[k] = (np.arange(arr.shape[0]), rows)
                    if k == "Q" and arr.ndim == 2:
                        arr = arr[:, :, None] * np.eye(arr.shape[1])[None]
                    if k == "Q":
                        n = arr.shape[1]
                        diagonal = not np.any(arr * (1 - np.eye(n))[None])
                        pairs = [(i, i) for i in range(n)] if diagonal else [(i, j) for i in range(n)
                                                                             for j in range(n)]
                        for i, j in pairs:
                            cols[f"Q[{i},{j}]"] = (np.ascontiguousarray(arr[:, i, j]), rows)
                    else:
                        _component_columns(cols, k, arr, rows)
                    if k != "G":
                        _component_columns(cols, "G", cast(F64, self.surfaces), rows)  # designed for Q and poles
                elif k == "law":
                    cols["law"] = (np.array([_law_label(s) for s in vals], dtype=object), rows)
                elif np.ndim(vals) > 1 and k in ("K", "phi"):  # one value per input: K[i]
                    _component_columns(cols, k, np.asarray(vals), rows)
                else:
                    cols[k] = (np.asarray(vals), rows)
        for name, arr in self.metrics.items():
            cols[name] = (arr.reshape(-1), None)
        cols["diverged"] = (self.diverged.reshape(-1), None)
        cols["diverged_at"] = (self.diverged_at.reshape(-1), None)
        cols["failed"] = (self.failed.reshape(-1), None)
        return cols

    def to_pandas(self) -> Any:  # a pandas.DataFrame (pandas is optional and ships no type information)
        """One row per point (the grid in C order): the grid's values and the metrics.

        Scalar keys (``K``, ``phi``, delays, ...) are columns of their values. A vector-valued key keeps a column
        of the row of its axis under its own name (``"Q"``: 0, 1, ... — what :meth:`point` and :meth:`simulate`
        take) and gets one column per component: ``G[j]``; ``Q[i,i]`` for diagonal weights (``Q[i,j]`` for full
        ones) and the designed ``G[j]``; ``poles[j]`` (complex) and ``G[j]``; ``plant_name`` for plants (the
        model's name, or ``plant i``). Then each metric, ``diverged``, ``diverged_at`` (-1 where it did not)
        and ``failed``.

        Returns
        -------
        pandas.DataFrame

        Raises
        ------
        ImportError
            pandas is not installed.
        """
        pd = v.optional("pandas", "to_pandas")
        return pd.DataFrame(self._value_columns())

    def to_csv(self, path: str | os.PathLike[str] | IO[str] | None = None) -> str | None:
        """Write :meth:`to_pandas`'s table as CSV, without pandas: a header, then one line per point.

        The header is written by the :mod:`csv` module, so that the component columns ``G[0,1]``, ``Q[0,1]``,
        ``K[0]`` are quoted (``"G[0,1]"``) and ``pandas.read_csv`` and ``csv.reader`` read one name per column.
        Floats are written as Python's ``repr`` (the shortest text that reads back to the same double, ``inf``
        and ``nan`` included), complex poles as ``(re+imj)``, booleans as 0/1, plant names quoted when they hold
        a comma, a quote or a line break (as the :mod:`csv` module quotes). The columns are formatted whole (no
        per-point Python work; a grid key's values are formatted once): about 0.2 s per 10⁵ points of a
        three-key grid with two metrics, where the loop over :meth:`point` took 1.2 s.

        Parameters
        ----------
        path : str, os.PathLike or text file object, optional
            The file to write (created or truncated), or an open text stream to write to; ``None`` returns the
            text instead, as pandas does.

        Returns
        -------
        str or None
            The CSV text when ``path`` is ``None``.
        """
        return write_text(path, self._write_csv)

    def _write_csv(self, f: IO[str]) -> None:
        cols = self._column_parts()
        # A grid key's values are formatted once per row of its axis, then repeated.
        text = [_csv_cells(base) if rows is None else np.array(_csv_cells(base), dtype=object)[rows].tolist()
                for base, rows in cols.values()]
        csv.writer(f, lineterminator="\n").writerow(cols)
        if len(self):
            f.write("\n".join(map(",".join, zip(*text))))
            f.write("\n")

    def to_xarray(self) -> Any:  # an xarray.Dataset (xarray is optional)
        """An ``xarray.Dataset``: one variable per metric on the grid's dimensions, with the keys as coordinates
        (vector-valued ones as ``<key>_value`` with an extra dimension)."""
        xr = v.optional("xarray", "to_xarray")
        coords: dict[str, Any] = {}
        for dim, keys in zip(self.dims, self._groups):
            coords[dim] = np.arange(self.shape[self.dims.index(dim)])
            for k in keys:
                vals = self.coords[k]
                if k == "plant":
                    continue
                arr = np.asarray(vals)
                if arr.ndim == 1:
                    coords[k if k != dim else dim] = (dim, arr) if k != dim else arr
                else:
                    coords[f"{k}_value"] = ((dim,) + tuple(f"{k}_{j}" for j in range(1, arr.ndim)), arr)
        data: dict[str, tuple[tuple[str, ...], np.ndarray]] = {name: (self.dims, arr)
                                                               for name, arr in self.metrics.items()}
        data["diverged"] = (self.dims, self.diverged)
        data["diverged_at"] = (self.dims, self.diverged_at)
        data["failed"] = (self.dims, self.failed)
        return xr.Dataset(data, coords=coords)


def _csv_cells(arr: np.ndarray) -> list[str]:
    """The CSV text of every value of a column: ``repr`` of floats and complex numbers, integers, booleans as
    0/1, strings quoted when they hold a comma, quote or line break (as the csv module quotes them)."""
    if arr.dtype.kind == "b":
        return cast("list[str]", np.where(arr, "1", "0").tolist())
    if arr.dtype.kind in "iu":
        return list(map(str, arr.tolist()))
    if arr.dtype.kind in "fc":
        return list(map(repr, arr.tolist()))
    return ['"' + str(x).replace('"', '""') + '"' if any(c in str(x) for c in ',"\n\r') else str(x) for x in arr]


def sweep(controller: Controller, xd: npt.ArrayLike, *, grid: dict[str, Any],
          zip: bool | Sequence[str] | Sequence[Sequence[str]] | None = None, plant: ModelLike | None = None,
          observer_delay: int = 0, input_delay: int = 0, computation_delay: int = 0, predictor: bool = False,
          x0: npt.ArrayLike | None = None,
          xh0: npt.ArrayLike | None = None, disturbance: npt.ArrayLike | float | None = None,
          noise: npt.ArrayLike | float | None = None, u_max: float | None = None, seed: int = 0,
          divergence_bound: float = 1e6, metrics: str | Sequence[str] | None = None, per_channel: bool = False,
          width: float | npt.ArrayLike | None = None, tail: float | None = None, cutoff: float | None = None,
          threads: int | None = None,
          executor: Any = None, chunk_size: int | None = None, progress: bool = False,
          on_error: Literal["raise", "nan"] = "raise") -> SweepResult:
    """Simulate every point of a parameter grid and return its metrics.

    Each point is the run :func:`obdsmc.simulate` would make with the controller, plant and options below,
    changed by the point's grid values; only its metrics (see :func:`metrics`) are kept. The grid keys:

    ========================  ======================================================================================
    ``"G"``                   surfaces, shape ``(M, n)``; ``(M, m, n)`` for a model of ``m > 1`` inputs
    ``"Q"``                   LQ weights ``(M, n, n)`` or their diagonals ``(M, n)``; surfaces by :func:`lqsmc`
    ``"poles"``               desired eigenvalues of the sliding motion, ``(M, n-m)``; surfaces by :func:`place_g`
                              (for ``m > 1`` inputs both designed on the regular form, ``(m, n)`` surfaces)
    ``"K"``, ``"phi"``        sliding gains and boundary layers, ``(M,)`` (every input) or ``(M, m)`` (per input)
    ``"observer_delay"``,     delays in samples: late observer data, an unseen and a seen (computational)
    ``"input_delay"``,        plant-input delay (see :func:`simulate`)
    ``"computation_delay"``
    ``"plant"``               true plants, a sequence of :class:`Model` of one order
    ``"input_gain"``          factors multiplying the plant's input vector ``B``
    ``"disturbance"``,        levels: a factor of the ``disturbance=`` / ``noise=`` samples if those are given,
    ``"noise"``               otherwise the standard deviation of white Gaussian noise
    ``"seed"``                seeds of the generated noise
    ``"law"``                 switching laws: a name (``"boundary_layer"``, ``"su"``, ``"implicit"``) or a dict of
                              ``"law"`` and its keywords (``{"law": "gao", "q": 10.0, "epsilon": 2.0}``), as
                              :class:`Controller` takes them; each point runs its own instead of the controller's
    ========================  ======================================================================================

    Keys combine as a Cartesian product in grid order (the last fastest); ``zip`` ties keys of equal length
    together instead. The surfaces of ``Q`` and ``poles`` are designed in Rust (:func:`lqsmc_batch`,
    :func:`place_g_batch`), once per value.

    Parameters
    ----------
    controller : Controller
        The design model, observer gain and the default ``G``, ``K``, ``phi``.
    xd : array_like, shape (N + 1, n)
        Desired states (for instance from :func:`xd_lqr`).
    grid : dict
        Grid key to values (see above). An empty grid is one point.
    zip : True or sequence of sequences of str, optional
        ``True`` zips every key; ``[("K", "phi")]`` zips those keys and leaves the others Cartesian.
    plant : Model, optional
        The true plant when ``"plant"`` is not a key (default the design model).
    observer_delay, input_delay, computation_delay : int, optional
        Delays when they are not keys.
    predictor : bool, optional
        The predicting observer (as for :func:`simulate`), for every point.
    x0, xh0 : array_like, optional
        Initial plant state and estimate (default zero).
    disturbance, noise : float or array_like, shape (N,), optional
        As for :func:`simulate`.
    u_max : float, optional
        Actuator limit.
    seed : int, optional
        The seed when ``"seed"`` is not a key.
    divergence_bound : float, optional
        A point whose state exceeds this is flagged ``diverged`` and reports ``inf`` metrics.
    metrics : str or sequence of str, optional
        Which metrics to compute; fewer is faster. Default: all of :data:`METRICS`, less ``settling_time`` and
        ``overshoot`` when the reference has no step (``C xd(N) == C xd(0)``). A name may also ask for one
        channel, as the column is named (see ``per_channel``): ``"ise[level1]"``. The reaching metrics of
        :func:`reaching_metrics` (:data:`REACHING_METRICS`: ``settled_step``, ``tail_band``, ``hf_energy``) are
        computed when asked for by name, with the parameters ``width``, ``tail`` and ``cutoff``; each point's
        per-input values are :func:`reaching_metrics` of :meth:`SweepResult.simulate` with the same parameters,
        bit for bit, and the value over every input is the largest of the inputs' for ``settled_step`` (the
        sample from which every ``s_i`` stays within its width) and ``tail_band`` (the widest band), and their
        sum, input 0 first, for ``hf_energy`` (as ``effort`` adds the channels).
    per_channel : bool, optional
        Also compute every metric asked for channel by channel, each right after the metric itself: for the
        metrics of the output error (:data:`OUTPUT_METRICS <obdsmc.trajectory_metrics.OUTPUT_METRICS>`) one
        column per output, ``ise[name]`` after the design model's ``output_names`` (``ise[0] .. ise[p-1]``
        without them); for ``max_abs_u``, ``effort`` and ``chattering`` one per input, after its
        ``input_names``, and for ``hf_energy``; for ``reaching_step``, ``in_layer``, ``settled_step`` and
        ``tail_band`` one per sliding variable ``s_i``, numbered (``in_layer[0]``: a sliding variable is a row of
        ``G``, not an input, as :meth:`Trajectory.to_pandas` numbers ``s[0]``). One channel too (``ise[0]``, equal
        to ``ise``). Each value is :func:`channel_metrics`'s (:func:`reaching_metrics`'s) for the point, bit for
        bit: NaN for ``settling_time`` and ``overshoot`` of an output whose reference does not step
        (:func:`stepping_outputs`), ``inf`` where the point diverged. Without it (the default) the sweep does no
        per-channel work.
    width : float or array_like, shape (m,), optional
        ``settled_step``'s band, one number or one per input; default each point's boundary layer ``phi`` (its
        own on a ``"phi"`` axis), as :func:`reaching_metrics` takes the controller's.
    tail : float, optional
        The fraction of the run ``tail_band`` covers, in ``(0, 1]``; default 0.5, the second half.
    cutoff : float, optional
        ``hf_energy``'s high-pass corner in Hz, in ``(0, 1/(2 Ts))``; default ``1/(4 Ts)``. Each of ``width``,
        ``tail`` and ``cutoff`` is refused when the metric it belongs to is not asked for (over every input or
        for one).
    threads : int, optional
        Threads to use (default: all cores; at most :data:`MAX_THREADS`). Results do not depend on it.
    executor : concurrent.futures.Executor, optional
        Run the grid in chunks on this executor (a ``ProcessPoolExecutor``, a Dask ``Client.get_executor()``);
        every worker needs obdsmc installed. The result is identical to the local run.
    chunk_size : int, optional
        Points per call into the core (local) or per task (executor). By default local calls take about 0.2 s,
        so Ctrl-C stops a sweep within about that, and the grid is cut into four tasks per worker (at most
        5,000,000 points each).
    progress : bool, optional
        Show a progress bar (rate, time left) on stderr.
    on_error : {"raise", "nan"}, optional
        A surface that cannot be designed or used (``G B = 0``): ``"raise"`` (default) raises naming its row;
        ``"nan"`` gives its points NaN metrics, flags them in ``failed`` and explains in ``reasons``.

    Returns
    -------
    SweepResult

    Raises
    ------
    ParameterError, ShapeError, NonFiniteError
        Unknown or repeated keys, values out of their domain (named ``grid['K'][3]`` and so on), keys zipped with
        different lengths, ``width``, ``tail`` or ``cutoff`` out of their domains (as :func:`reaching_metrics`
        refuses them) or given without their metric, and the errors of :func:`simulate`.
    BatchDesignError, SurfaceError
        A surface failed and ``on_error="raise"``.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.models.reduced_beam()
    >>> H = obdsmc.observer_gain(m.A, m.C, [0.506 + 0.739j, 0.506 - 0.739j])
    >>> ctl = obdsmc.Controller(m, obdsmc.lqsmc(m.A, m.B, np.diag([5.0, 100])), H, 0.25, 1.0)
    >>> res = obdsmc.sweep(ctl, obdsmc.xd_lqr(m, 100), grid={"Q": [[5.0, 100], [1, 1]], "observer_delay": [0, 1, 2]},
    ...                    metrics=["ise", "max_abs_u"])
    >>> res.shape, res.dims, res["ise"].shape
    ((2, 3), ('Q', 'observer_delay'), (2, 3))
    >>> float(res["ise"][0, 0]) == obdsmc.metrics(res.simulate((0, 0)), "ise")["ise"]
    True

    Two inputs and two outputs, each channel's effort:

    >>> mm = obdsmc.Model(np.diag([0.9, 0.8]), np.eye(2), np.eye(2), 0.1, input_names=["pump1", "pump2"])
    >>> c2 = obdsmc.Controller(mm, np.eye(2), np.diag([0.5, 0.4]), [0.1, 0.2], 1.0)
    >>> r2 = obdsmc.sweep(c2, np.outer(np.minimum(np.arange(51) / 10, 1), [1.0, -2.0]), grid={"K": [0.1, 0.2]},
    ...                   metrics=["effort"], per_channel=True)
    >>> list(r2.metrics)
    ['effort', 'effort[pump1]', 'effort[pump2]']
    >>> bool(r2["effort[pump2]"][0] == obdsmc.channel_metrics(r2.simulate(0), "effort")["effort"][1])
    True
    """
    t_start = time.perf_counter()
    require_controller(controller)
    names = _check_run(grid, metrics, threads, executor, chunk_size, progress, on_error)
    if not isinstance(per_channel, bool):
        raise ParameterError(f"per_channel: must be True or False, got {per_channel!r}")
    base_plant = true_plant(controller.model, plant)
    plants = _plants(grid["plant"], controller.model) if "plant" in grid else None
    scenario = _scenario.from_controller(
        controller, xd=xd, plant=base_plant, plant_order=None if plants is None else plants[0].n,
        observer_delay=observer_delay, input_delay=input_delay, computation_delay=computation_delay,
        predictor=predictor, x0=x0, xh0=xh0, disturbance=disturbance, noise=noise,
        u_max=u_max, seed=seed, divergence_bound=divergence_bound)
    _references.check_reference(controller.model, cast(F64, scenario["xd"]))  # build() sets xd: require_xd
    if metrics is None:
        names = default_metrics(scenario)
    names, core_names = _metric_columns(controller.model, names, per_channel)
    w, t, fc = reaching_options(controller, width, tail, cutoff)  # (zip is a keyword here)
    reaching = {"width": w, "tail": t, "cutoff": fc}
    axes, groups = _grid(grid, zip, controller, on_error, scenario)
    _check_memory(axes, groups, names)
    plan, make_plan, failures = _plan(scenario, core_names, axes, groups, threads, on_error, reaching)
    out, div = _run(plan, make_plan, executor, chunk_size, progress, steps=cast(F64, scenario["xd"]).shape[0] - 1)
    return _result(controller, base_plant, scenario, names, axes, groups, plan, failures, out, div, t_start)


def _check_run(grid: Any, metrics: Any, threads: Any, executor: Any, chunk_size: Any, progress: Any,
               on_error: Any) -> list[str]:
    """The types of :func:`sweep`'s options and the grid's keys; returns the metric names asked for."""
    if not isinstance(grid, dict):
        raise ParameterError(f"grid: must be a dict of parameter name to values, got {type(grid).__name__}")
    if on_error not in ("raise", "nan"):
        raise ParameterError(f"on_error: must be 'raise' or 'nan', got {on_error!r}")
    names = _requested(METRICS if metrics is None else metrics)
    if not names:
        raise ParameterError("metrics: at least one metric besides the divergence flags is needed")
    for k in grid:
        if k not in KEYS:
            raise ParameterError(f"grid: unknown key {k!r}; known: {', '.join(KEYS)}")
    surface_keys = [k for k in ("G", "Q", "poles") if k in grid]
    if len(surface_keys) > 1:
        raise ParameterError(f"grid: give one of 'G', 'Q' and 'poles', got {', '.join(map(repr, surface_keys))}")
    if threads is not None and not (v.whole(threads) and threads >= 1):
        raise ParameterError(f"threads: must be a positive integer, got {threads!r}")
    if threads is not None and threads > MAX_THREADS:
        raise ParameterError(f"threads: at most {MAX_THREADS} (4 per CPU core of this machine), got {threads}")
    if not isinstance(progress, bool):
        raise ParameterError(f"progress: must be True or False, got {progress!r}")
    if chunk_size is not None and not (v.whole(chunk_size) and chunk_size >= 1):
        raise ParameterError(f"chunk_size: must be a positive integer, got {chunk_size!r}")
    _executor.check_executor(executor)
    return names


def _requested(metrics: Any) -> list[str]:
    """The metrics asked for, in order: the names without a channel checked by :func:`metric_names` (flags
    dropped), those with one (``"ise[...]"``) kept for :func:`_metric_columns`."""
    if isinstance(metrics, str):
        metrics = [metrics]
    if not isinstance(metrics, (list, tuple, np.ndarray)):
        return metric_names(metrics, SWEEP_METRICS)  # refuses the type, naming it
    metrics = list(metrics)
    channel = [isinstance(m, str) and "[" in m for m in metrics]
    kept = set(metric_names([m for m, c in zip(metrics, channel) if not c], SWEEP_METRICS))
    return [str(m) for m, c in zip(metrics, channel) if c or m in kept]


#: The metrics of the sliding variables (one column per ``s_i``, numbered); the others not of the output error are
#: of the inputs (one column per ``u_i``, named after ``input_names``).
_SLIDING_METRICS = ("reaching_step", "in_layer", "settled_step", "tail_band")


def _channel_labels(model: Model, metric: str) -> list[str]:
    """The channel names of ``metric``'s columns: the outputs' (``output_names``, else ``0 .. p-1``) for the
    output-error metrics, the inputs' (``input_names``, else ``0 .. m-1``) for ``max_abs_u``, ``effort``,
    ``chattering`` and ``hf_energy``, the sliding variables' numbers ``0 .. m-1`` for ``reaching_step``,
    ``in_layer``, ``settled_step`` and ``tail_band``."""
    if metric in OUTPUT_METRICS:
        names, count = model.output_names, model.p
    elif metric in _SLIDING_METRICS:
        names, count = None, model.m
    else:
        names, count = model.input_names, model.m
    return [str(i) if names is None else names[i] for i in range(count)]


def _channel_kind(metric: str) -> str:
    if metric in OUTPUT_METRICS:
        return "outputs"
    return "sliding variables" if metric in _SLIDING_METRICS else "inputs"


def _metric_columns(model: Model, names: list[str], per_channel: bool) -> tuple[list[str], list[str]]:
    """The result's column names and the core's (``ise[1]``: a channel by its number) of the metrics ``names``
    (plain or with a channel, ``"ise[level2]"``), each followed by its channels for ``per_channel``; an unknown
    metric or channel, or a column asked for twice, is refused naming it."""
    shown: list[str] = []
    core: list[str] = []
    for name in names:
        if "[" in name:
            base, label = name[:name.index("[")], name[name.index("[") + 1:]
            if base not in SWEEP_METRICS:
                raise ParameterError(f"metrics: unknown metric {base!r} in {name!r}; known: "
                                     f"{', '.join(SWEEP_METRICS)}")
            labels = _channel_labels(model, base)
            if not label.endswith("]") or label[:-1] not in labels:
                raise ParameterError(f"metrics: unknown channel in {name!r}; the {_channel_kind(base)} of "
                                     f"{base!r} are {', '.join(repr(f'{base}[{lab}]') for lab in labels)}")
            pairs = [(name, f"{base}[{labels.index(label[:-1])}]")]
        else:
            pairs = [(name, name)]
            if per_channel:
                pairs += [(f"{name}[{lab}]", f"{name}[{i}]") for i, lab in enumerate(_channel_labels(model, name))]
        for shown_name, core_name in pairs:
            if shown_name in shown:
                raise ParameterError(f"metrics: {shown_name!r} is listed twice")
            shown.append(shown_name)
            core.append(core_name)
    return shown, core


#: Bytes per point and metric held at the peak of a sweep (the points-by-metrics array the core fills and the
#: per-metric arrays of the result), and per point for ``diverged_at`` (two int64 arrays) and the two flags.
_BYTES_PER_METRIC, _BYTES_PER_POINT = 16, 18


def _check_memory(axes: dict[str, _Axis], groups: list[list[str]], names: list[str]) -> None:
    """Refuse, before anything is allocated, a grid whose results would not fit in :data:`MEMORY_LIMIT
    <obdsmc._validate.MEMORY_LIMIT>` (the size in GiB named)."""
    points = 1
    for keys in groups:
        points *= axes[keys[0]].length  # Python integers: no overflow
    nbytes = points * (_BYTES_PER_METRIC * len(names) + _BYTES_PER_POINT)
    v.allocation(nbytes, "grid", f"{points:,} points x {len(names)} metrics")


def _surface_key(grid: Any) -> str | None:
    return next((k for k in ("G", "Q", "poles") if k in grid), None)


# ---------------------------------------------------------------------------------------------------------------
# The grid, the plan and the run of a sweep


def _grid(grid: dict[str, Any], zip_: Any, controller: Controller, on_error: str,
          scenario: Scenario) -> tuple[dict[str, _Axis], list[list[str]]]:
    """The grid's axes (surfaces of ``Q`` and ``poles`` designed) and its groups of keys, lengths checked."""
    axes = {k: _axis(k, val, controller, on_error, scenario) for k, val in grid.items()}
    groups = _groups(grid, zip_)
    for keys in groups:
        lengths = {k: axes[k].length for k in keys}
        if len(set(lengths.values())) > 1:
            raise ShapeError("grid: zipped keys differ in length: "
                             + ", ".join(f"{k!r} has {n} values" for k, n in lengths.items()))
        for k in keys:
            if axes[k].length == 0:
                raise ShapeError(f"grid[{k!r}]: has no values")
    return axes, groups


def _plan(scenario: Scenario, names: list[str], axes: dict[str, _Axis], groups: list[list[str]], threads: Any,
          on_error: str, reaching: dict[str, Any]) -> tuple[_core.SweepPlan, Callable[[], _core.SweepPlan],
                                                            dict[int, str]]:
    """The core's plan of the sweep (``reaching``: the reaching metrics' ``width``, ``tail`` and ``cutoff``, as
    :func:`reaching_options <obdsmc.trajectory_metrics.reaching_options>` gives them), a picklable callable that
    builds it again (for executor tasks), and the unusable surfaces as ``{row: reason}`` (raised for
    ``on_error="raise"``)."""
    core_groups = [[("G" if k in ("Q", "poles") else k, axes[k].core) for k in keys] for keys in groups]
    make_plan = functools.partial(_core.SweepPlan, scenario, names, core_groups,
                                  None if threads is None else int(threads), **reaching)
    plan = make_plan()
    failures = dict(plan.failures)
    surf_key = _surface_key(axes)
    if failures and on_error == "raise":
        row, why = next(iter(failures.items()))
        raise SurfaceError(f"grid[{surf_key!r}][{row}]: {why}")
    if surf_key in ("Q", "poles"):
        # Say why a design failed rather than that its surface is NaN.
        for row in failures:
            if axes[surf_key].reasons[row]:
                failures[row] = axes[surf_key].reasons[row]
    return plan, make_plan, failures


def _run(plan: _core.SweepPlan, make_plan: Callable[[], _core.SweepPlan], executor: Any, chunk_size: Any,
         progress: bool, *, steps: int) -> tuple[F64, npt.NDArray[np.int64]]:
    """Every point of ``plan``: the metrics ``(points, metrics)`` and ``diverged_at`` (-2 where it failed)."""
    total = len(plan)
    out = np.empty((total, len(plan.metrics)), dtype=np.float64)
    div = np.empty(total, dtype=np.int64)
    bar = _executor.Progress(total, progress, steps)
    chunk = None if chunk_size is None else int(chunk_size)
    if executor is None:
        _executor.run_local(plan, total, out, div, chunk, bar)
    else:
        _executor.run_executor(executor, make_plan, total, out, div, chunk, bar)
    bar.update(total, final=True)
    return out, div


def _result(controller: Controller, plant: Model, scenario: Scenario, names: list[str], axes: dict[str, _Axis],
            groups: list[list[str]], plan: _core.SweepPlan, failures: dict[int, str], out: F64,
            div: npt.NDArray[np.int64], t_start: float) -> SweepResult:
    """The :class:`SweepResult` of a run: the rows of ``out`` and ``div`` shaped by the grid."""
    shape = tuple(plan.shape)
    failed = div == _FAILED
    surf_key = _surface_key(axes)
    return SweepResult(
        dims=tuple("+".join(keys) for keys in groups),
        shape=shape,
        coords={k: axis.values for k, axis in axes.items()},
        surfaces=None if surf_key is None else axes[surf_key].core,
        metrics={name: np.ascontiguousarray(out[:, j]).reshape(shape) for j, name in enumerate(names)},
        diverged=(div >= 0).reshape(shape),
        diverged_at=np.where(div >= 0, div, -1).reshape(shape),
        failed=failed.reshape(shape),
        reasons=failures,
        elapsed=time.perf_counter() - t_start,
        _groups=tuple(tuple(keys) for keys in groups),
        _spec={"controller": controller, "plant": plant, "scenario": scenario},
    )
