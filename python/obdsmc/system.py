"""The bottom layer: a discrete system of ``m >= 1`` inputs and ``p >= 1`` outputs, and its coercion.

``Model`` is the plant the thesis designs on (Chapter 3) and simulates (Chapter 4); every other module of the
package takes one, so this module imports nothing of the package but :mod:`obdsmc._core` and
:mod:`obdsmc._validate`. It is re-exported as ``obdsmc.Model`` and ``obdsmc.control.Model``.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
import functools
from typing import TYPE_CHECKING, Any, Callable, Optional, Protocol, TypeVar, Union, cast, overload

import numpy as np
import numpy.typing as npt

from obdsmc import _validate as v
from obdsmc._core import ParameterError, ShapeError

if TYPE_CHECKING:
    from typing import Concatenate, ParamSpec

    from obdsmc._core import F64  # the alias of obdsmc._typing (this bottom layer imports no other module)

    _P = ParamSpec("_P")
    _R = TypeVar("_R", covariant=True)

    class _TakesSystem(Protocol[_P, _R]):
        """A design function ``f(A, B, ...)`` that also takes ``f(sys, ...)`` (see :func:`takes_system`)."""

        @overload
        def __call__(self, A: npt.ArrayLike, B: npt.ArrayLike, /, *args: _P.args, **kwargs: _P.kwargs) -> _R: ...

        @overload
        def __call__(self, sys: Model | StateSpaceLike, /, *args: _P.args, **kwargs: _P.kwargs) -> _R: ...

__all__ = ["Model"]


class StateSpaceLike(Protocol):
    """A python-control ``StateSpace`` or a :mod:`scipy.signal` state-space system (``dlti``/``lti``): what
    :class:`Model` and the design functions read from one. Both libraries are optional and untyped, so this is
    structural: anything with ``A``, ``B``, ``C``, ``D`` and ``dt``."""

    @property
    def A(self) -> Any: ...

    @property
    def B(self) -> Any: ...

    @property
    def C(self) -> Any: ...

    @property
    def D(self) -> Any: ...

    @property
    def dt(self) -> Any: ...


class Model:
    """A discrete plant ``x(k+1) = A x(k) + B u(k)``, ``y(k) = C x(k)`` with ``m >= 1`` inputs and ``p >= 1``
    outputs, strictly proper (there is no ``D``: the loop (3.3) measures ``y = C x``).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,), (n, 1) or (n, m)
        A 1-D ``B`` (or one column) is one input.
    C : array_like, shape (n,), (1, n) or (p, n)
        A 1-D ``C`` (or one row) is one output.
    Ts : float
        Sampling period in seconds, positive.
    name : str, optional
        A label for tables and plots.
    state_names : sequence of str, optional
        One name per state (``n`` distinct strings), for the columns ``x[name]`` of the exported tables and the
        plots' titles.
    input_names, output_names : sequence of str, optional
        One name per input (``m`` distinct strings) and per output (``p``): the columns ``u[name]``, ``y[name]``
        of :meth:`Trajectory.to_pandas <obdsmc.Trajectory.to_pandas>` and the labels of the plots and of
        :meth:`to_statespace`. A python-control system's labels are kept (see :meth:`from_statespace`).
    input_name, output_name : str, optional
        For one input (output): its name, the same as ``input_names=[name]`` (either may be given; both must
        agree). For several: a name of the whole input (output) vector, for the plots' titles.
    state_units : sequence of str, optional
        One unit per state.
    input_unit, output_unit : str, optional
        The unit of every input (output).

    Attributes
    ----------
    A, B, C : ndarray
        ``B`` and ``C`` 1-D for one input and one output; ``B`` is ``(n, m)`` for ``m > 1`` inputs and
        ``C`` is ``(p, n)`` for ``p > 1`` outputs.
    Ts : float
    n : int
        The order.
    m, p : int
        The numbers of inputs and outputs.
    Ac, Bc : ndarray or None
        The continuous-time matrices the model was discretised from, when known.
    state_names, input_names, output_names : tuple of str or None
        ``None`` when not given; for one input (output) ``input_names == (input_name,)``.
    input_name, output_name : str or None

    Raises
    ------
    ShapeError, NonFiniteError, ParameterError
        Bad shapes, entries or sampling period; names that are not ``n`` (``m``, ``p``) distinct strings, or an
        ``input_name`` that contradicts ``input_names``.

    Examples
    --------
    >>> import numpy as np, obdsmc
    >>> m = obdsmc.Model(np.diag([0.9, 0.8]), np.eye(2), np.eye(2), 0.1, input_names=["pump1", "pump2"],
    ...                  output_names=["level1", "level2"])
    >>> m.m, m.p, m.input_names, m.output_name
    (2, 2, ('pump1', 'pump2'), None)
    """

    A: F64
    B: F64
    C: F64
    Ts: float
    n: int
    m: int
    p: int
    name: str
    Ac: Optional[F64]
    Bc: Optional[F64]
    state_names: Optional[tuple[str, ...]]
    state_units: Optional[tuple[str, ...]]
    input_names: Optional[tuple[str, ...]]
    output_names: Optional[tuple[str, ...]]
    input_name: Optional[str]
    output_name: Optional[str]
    input_unit: Optional[str]
    output_unit: Optional[str]

    def __init__(self, A: npt.ArrayLike | StateSpaceLike, B: npt.ArrayLike | None = None,
                 C: npt.ArrayLike | None = None, Ts: float | None = None, *, name: str = "",
                 Ac: npt.ArrayLike | None = None, Bc: npt.ArrayLike | None = None,
                 state_names: str | Sequence[str] | None = None, input_name: str | None = None,
                 output_name: str | None = None, state_units: str | Sequence[str] | None = None,
                 input_unit: str | None = None, output_unit: str | None = None,
                 input_names: Sequence[str] | None = None, output_names: Sequence[str] | None = None) -> None:
        if is_system(A):
            if B is not None or C is not None:
                raise ParameterError("B: give either a system (python-control or scipy.signal) or the matrices A, "
                                     "B, C, not both")
            A, B, C, Ts, meta = _from_system(A, Ts)
            name = name or meta["name"]
            state_names = meta["state_names"] if state_names is None else state_names
            # The system's labels, unless the keywords name the channels (a single name overrides one label).
            if input_names is None and not (input_name is not None and len(meta["input_names"] or ()) == 1):
                input_names = meta["input_names"]
            if output_names is None and not (output_name is not None and len(meta["output_names"] or ()) == 1):
                output_names = meta["output_names"]
        if B is None or C is None:
            raise ParameterError(f"{'B' if B is None else 'C'}: missing; a Model is A, B, C and Ts, or a "
                                 "python-control / scipy.signal discrete state-space system")
        if Ts is None:
            raise ParameterError("Ts: missing; a Model is a discrete plant and needs its sampling period (for a "
                                 "continuous one, discretise it first: obdsmc.c2d(Ac, Bc, Ts) or c2d(sys, Ts))")
        a = np.ascontiguousarray(v.matrix(A, "A"))
        if a.shape[0] != a.shape[1] or a.size == 0:
            raise ShapeError(f"A: must be square and non-empty, got shape {a.shape}")
        n = a.shape[0]
        v.finite(a, "A")
        self.A = a
        self.B = io_matrix(B, "B", n, column=True)
        self.C = io_matrix(C, "C", n, column=False)
        self.m = 1 if self.B.ndim == 1 else int(self.B.shape[1])
        self.p = 1 if self.C.ndim == 1 else int(self.C.shape[0])
        if not np.any(self.B):
            raise ShapeError("B: is zero; the input reaches no state")
        if self.B.ndim == 2:
            zero = np.flatnonzero(~np.any(self.B, axis=0))
            if zero.size:
                raise ShapeError(f"B: column {int(zero[0])} is zero; input {int(zero[0])} reaches no state")
        ts = v.scalar(Ts, "Ts")
        if ts == 0:
            raise ParameterError("Ts: the sampling period must be positive, got 0.0 (Ts = 0 is continuous time; "
                                 "obdsmc designs discrete loops: discretise first with obdsmc.c2d(Ac, Bc, Ts) or "
                                 "c2d(sys, Ts))")
        if ts <= 0:
            raise ParameterError(f"Ts: the sampling period must be positive, got {ts}")
        if not isinstance(name, str):
            raise ParameterError(f"name: must be a string, got {type(name).__name__}")
        self.Ts = ts
        self.n = n
        self.name = name
        self.Ac = None if Ac is None else _continuous_matrix(Ac, n)
        self.Bc = None if Bc is None else io_matrix(Bc, "Bc", n, column=True)
        self.state_names = _labels(state_names, "state_names", n, "state", distinct=True)
        self.state_units = _labels(state_units, "state_units", n)
        self.input_names, self.input_name = _channel_names(input_names, input_name, "input", self.m)
        self.output_names, self.output_name = _channel_names(output_names, output_name, "output", self.p)
        self.input_unit = _label(input_unit, "input_unit")
        self.output_unit = _label(output_unit, "output_unit")

    @classmethod
    def from_statespace(cls, sys: StateSpaceLike, *, Ts: float | None = None, name: str = "") -> "Model":
        """The model of a discrete state-space system of python-control or :mod:`scipy.signal`.

        Accepted: a python-control ``StateSpace`` (or another python-control LTI system, realised with
        ``control.ss``) with a sampling period ``dt > 0``, and a :mod:`scipy.signal` discrete system (``dlti``:
        ``StateSpace``, ``TransferFunction`` or ``ZerosPolesGain`` with ``dt``). The system may have any number
        ``m >= 1`` of inputs and ``p >= 1`` of outputs (a single one gives 1-D ``B`` and ``C``), and no
        feedthrough (``D = 0``: the loop (3.3) assumes ``y = C x``). Its name and its state, input and output
        names are kept (python-control's labels, as ``state_names``, ``input_names``, ``output_names``; labels
        that are all python-control's defaults ``x[i]``, ``u[i]``, ``y[i]`` are no names and give ``None``).
        ``Model(sys)`` is the same.

        Parameters
        ----------
        sys : control.StateSpace or scipy.signal.dlti
            The discrete system.
        Ts : float, optional
            The sampling period, for a system whose time base has none (python-control's ``dt=True``); when the
            system has one, it must agree.
        name : str, optional
            The model's name (default: the system's, if it has one).

        Returns
        -------
        Model

        Raises
        ------
        ParameterError
            A continuous-time system (``dt = 0``: discretise it first with :func:`obdsmc.c2d`), a nonzero ``D``,
            no sampling period, or an object that is not a system; a label given to two states, inputs or
            outputs.
        ShapeError
            A system without inputs or outputs, or an input that reaches no state (a zero column of ``B``).

        Examples
        --------
        >>> import control, obdsmc
        >>> sys = control.c2d(control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0), 0.1)
        >>> m = obdsmc.Model.from_statespace(sys)
        >>> m.n, m.Ts
        (2, 0.1)
        >>> tank = control.ss([[0.9, 0], [0, 0.8]], [[1, 0], [0.2, 1]], [[1, 0], [0, 1]], 0, 1.0,
        ...                   inputs=["pump1", "pump2"], outputs=["level1", "level2"])
        >>> m = obdsmc.Model.from_statespace(tank)
        >>> m.m, m.p, m.input_names, m.output_names
        (2, 2, ('pump1', 'pump2'), ('level1', 'level2'))
        """
        if not is_system(sys):
            raise ParameterError(f"sys: must be a python-control or scipy.signal state-space system, got "
                                 f"{type(sys).__name__}")
        return cls(sys, Ts=Ts, name=name)

    def to_statespace(self) -> Any:  # a control.StateSpace (python-control is optional and untyped)
        """This model as a discrete python-control ``StateSpace`` (``D = 0``, ``dt = Ts``), with its state,
        input and output names (``state_names``, ``input_names``, ``output_names``) as labels and its name.

        python-control is imported only here: it is an optional dependency of obdsmc.

        Returns
        -------
        control.StateSpace

        Raises
        ------
        ImportError
            python-control is not installed.

        Examples
        --------
        >>> import obdsmc
        >>> sys = obdsmc.models.reduced_beam().to_statespace()
        >>> sys.dt, sys.nstates
        (0.02, 2)
        """
        try:
            import control
        except ImportError:
            raise ImportError("Model.to_statespace needs python-control (pip install control); "
                              "Model.to_scipy() needs only SciPy") from None
        labels: dict[str, Any] = {}
        if self.state_names is not None:
            labels["states"] = list(self.state_names)
        if self.input_names is not None:
            labels["inputs"] = list(self.input_names)
        if self.output_names is not None:
            labels["outputs"] = list(self.output_names)
        if self.name:
            labels["name"] = self.name.replace(".", "_")  # python-control reserves "." in names
        return control.ss(self.A, self.B2, self.C2, np.zeros((self.p, self.m)), self.Ts,
                          **labels)

    def to_scipy(self) -> Any:  # a scipy.signal.StateSpace (SciPy ships no type information)
        """This model as a discrete :class:`scipy.signal.StateSpace` (``D = 0``, ``dt = Ts``).

        Returns
        -------
        scipy.signal.StateSpace
        """
        from scipy import signal

        return signal.StateSpace(self.A, self.B2, self.C2, np.zeros((self.p, self.m)),
                                 dt=self.Ts)

    def __repr__(self) -> str:
        io = "" if self.m == self.p == 1 else f", m={self.m}, p={self.p}"
        return f"Model({self.name or 'unnamed'}, n={self.n}{io}, Ts={self.Ts})"

    @property
    def B2(self) -> F64:
        """``B`` as an ``(n, m)`` matrix, whatever the number of inputs."""
        return cast("F64", self.B.reshape(self.n, -1))

    @property
    def C2(self) -> F64:
        """``C`` as a ``(p, n)`` matrix, whatever the number of outputs."""
        return cast("F64", self.C.reshape(-1, self.n))



#: What the functions that take a plant accept: a :class:`Model`, or a discrete python-control / scipy.signal
#: system (converted by ``Model(sys)``).
ModelLike = Union[Model, StateSpaceLike]


def io_matrix(x: Any, name: str, n: int, *, column: bool) -> F64:
    """``B`` (``column``: shape ``(n,)``, ``(n, 1)`` or ``(n, m)``) or ``C`` (``(n,)``, ``(1, n)`` or ``(p, n)``) of a
    model of order ``n``, finite and C-contiguous: 1-D for one input (output), else 2-D."""
    arr = v.array(x, name)
    if arr.ndim == 1 or (arr.ndim == 2 and (arr.shape[1] == 1 if column else arr.shape[0] == 1)):
        return v.vector(arr.reshape(-1), name, n)
    if arr.ndim != 2:
        raise ShapeError(f"{name}: must be 1-D or 2-D, got shape {arr.shape}")
    if (arr.shape[1] if column else arr.shape[0]) == 0:
        why = {"B": "; a model has at least one input", "Bc": "; a model has at least one input",
               "C": "; a model has at least one output"}.get(name, "")
        raise ShapeError(f"{name}: has shape {arr.shape}, no {'columns' if column else 'rows'}{why}")
    want = "(n, m) with n" if column else "(p, n) with n"
    if (arr.shape[0] if column else arr.shape[1]) != n:
        raise ShapeError(f"{name}: must have shape {want} = {n} (the order of A), got {arr.shape}"
                         + ("" if column else "; a model is strictly proper (no D): y = C x"))
    return np.ascontiguousarray(v.finite(arr, name))


def _continuous_matrix(Ac: Any, n: int) -> np.ndarray:
    """``Ac``: the finite ``n x n`` continuous-time matrix a model of order ``n`` was discretised from."""
    a = np.ascontiguousarray(v.matrix(Ac, "Ac"))
    if a.shape != (n, n):
        raise ShapeError(f"Ac: must be {n} x {n} like A, got shape {a.shape}")
    v.finite(a, "Ac")
    return a


def require_model(x: Any, name: str = "model") -> Model:
    """``x`` itself if it is a :class:`Model`, the :class:`Model` of a python-control or scipy.signal system;
    otherwise a ``ParameterError`` naming ``name``."""
    if not isinstance(x, Model) and is_system(x):
        return Model(x)  # a python-control / scipy.signal system, wherever a Model is accepted
    if not isinstance(x, Model):
        raise ParameterError(f"{name}: must be an obdsmc.Model, got {type(x).__name__}")
    return x


def true_plant(model: Model, plant: Any, name: str = "plant") -> Model:
    """The plant a loop runs on: ``plant``, or ``model`` when it is ``None``; a :class:`Model` sampled as
    ``model`` is (a loop of two systems at different rates describes no sampled loop)."""
    p = require_model(model if plant is None else plant, name)
    if not np.isclose(p.Ts, model.Ts, rtol=1e-12, atol=0):
        raise ParameterError(f"{name}: its sampling period {p.Ts} differs from the design model's {model.Ts}")
    return p


# ---------------------------------------------------------------------------------------------------------------
# Other libraries' systems: python-control and scipy.signal


def _library(x: Any) -> str | None:
    """``"control"`` or ``"scipy"`` for a system of those libraries (by the module of its class, so that neither
    is imported to find out), else ``None``."""
    for cls in type(x).__mro__:
        top = cls.__module__.split(".")[0]
        if top == "control" and cls.__name__ in ("LTI", "StateSpace", "TransferFunction", "InputOutputSystem"):
            return "control"
        if top == "scipy" and cls.__name__ in ("lti", "dlti", "LinearTimeInvariant"):
            return "scipy"
    return None


def is_system(x: Any) -> bool:
    """``x`` is a python-control LTI system or a :mod:`scipy.signal` ``lti`` / ``dlti`` system."""
    return _library(x) is not None


_DEFAULT_LABEL = re.compile(r"[xuy]\[\d+\]")
_DEFAULT_NAME = re.compile(r"sys\[\d+\](\$\w+)*")


def system_arrays(sys: Any, what: str = "sys") -> tuple[F64, F64, F64, F64, float | None]:
    """``(A, B, C, D, dt)`` of a python-control or scipy.signal system as float64 2-D arrays; ``dt`` is
    ``0.0`` for a continuous system, ``None`` for a discrete one without a period, else the period."""
    lib = _library(sys)
    if lib == "control":
        import control

        ss = sys if isinstance(sys, control.StateSpace) else control.ss(sys)
        mats = ss.A, ss.B, ss.C, ss.D
        dt = ss.dt
        dt = None if dt is True or dt is None else float(dt)
    elif lib == "scipy":
        ss = sys.to_ss()
        mats = ss.A, ss.B, ss.C, ss.D
        dt = 0.0 if ss.dt is None else (None if ss.dt is True else float(ss.dt))
    else:
        raise ParameterError(f"{what}: must be a python-control or scipy.signal system, got {type(sys).__name__}")
    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in mats)
    n = A.shape[0]
    return A, B.reshape(n, -1), C.reshape(-1, n), D.reshape(C.shape[0] if C.size else 1, -1), dt


def _from_system(sys: Any, Ts: Any) -> tuple[F64, F64, F64, Any, dict[str, Any]]:
    """``(A, B, C, Ts, meta)`` of a discrete system without feedthrough, for :class:`Model` (1-D ``B`` and ``C``
    for one input and one output)."""
    A, B, C, D, dt = system_arrays(sys)
    require_discrete(dt, "sys")
    if dt is None:
        if Ts is None:
            raise ParameterError("Ts: the system is discrete without a sampling period (dt=True); give Ts=")
    elif Ts is not None and not np.isclose(v.scalar(Ts, "Ts"), dt, rtol=1e-12, atol=0):
        raise ParameterError(f"Ts: {Ts} differs from the system's sampling period dt = {dt}")
    else:
        Ts = dt
    if B.shape[1] == 1:
        B = B[:, 0]
    if C.shape[0] == 1:
        C = C[0]
    if np.any(D != 0):
        raise ParameterError(f"sys: its feedthrough D = {D.tolist()} is not zero; obdsmc's loop (3.3) measures "
                             "y = C x, so only strictly proper plants (D = 0) are accepted")
    meta: dict[str, Any] = {"name": "", "state_names": None, "input_names": None, "output_names": None}
    meta.update(system_names(sys))
    return A, B, C, Ts, meta


def system_names(sys: Any) -> dict[str, Any]:
    """The names a python-control system carries, as :class:`Model` keywords (``name``, ``state_names``,
    ``input_names``, ``output_names``, each list whole); labels that are all python-control's defaults
    (``sys[3]``, ``x[i]``, ``u[i]``, ``y[i]``) and scipy.signal systems (which have none) give nothing."""
    out: dict[str, Any] = {}
    if _library(sys) != "control":
        return out
    name = getattr(sys, "name", "") or ""
    if name and not _DEFAULT_NAME.fullmatch(name):
        out["name"] = name
    states = list(getattr(sys, "state_labels", None) or [])
    if states and not all(_DEFAULT_LABEL.fullmatch(x) for x in states):
        out["state_names"] = states
    for key in ("input", "output"):
        labels = list(getattr(sys, f"{key}_labels", None) or [])
        if labels and not all(_DEFAULT_LABEL.fullmatch(x) for x in labels):
            out[f"{key}_names"] = labels
    return out


def require_discrete(dt: float | None, what: str = "sys") -> None:
    """A ``ParameterError`` pointing to :func:`obdsmc.c2d` when ``dt`` (from :func:`system_arrays`) says
    continuous time."""
    if dt == 0:
        raise ParameterError(f"{what}: is a continuous-time system (dt = 0); obdsmc designs discrete loops: "
                             "discretise it first with obdsmc.c2d(sys, Ts) (or control.c2d / "
                             "scipy.signal.cont2discrete)")


def design_pair(x: Any, which: str, what: str, *, discrete: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` (``which="B"``) or ``(A, C)`` (``which="C"``) of a :class:`Model` or of a python-control /
    scipy.signal system, for the design functions; a continuous system is refused when ``discrete``."""
    if isinstance(x, Model):
        return x.A, (x.B if which == "B" else x.C)
    A, B, C, D, dt = system_arrays(x, what)
    if discrete:
        require_discrete(dt, what)
    if np.any(D != 0):
        raise ParameterError(f"{what}: its feedthrough D = {D.tolist()} is not zero; obdsmc designs for strictly "
                             "proper plants (D = 0)")
    return A, (B if which == "B" else C)


def _labels(x: Any, name: str, n: int, what: str = "state", *, distinct: bool = False) -> tuple[str, ...] | None:
    """``None``, or a tuple of ``n`` strings (one per ``what``), different from each other when ``distinct``
    (they name the columns of the exported tables)."""
    if x is None:
        return None
    try:
        items = [x] if isinstance(x, str) else list(x)
    except TypeError:
        raise ShapeError(f"{name}: must be {n} strings, one per {what}, got {x!r}") from None
    if len(items) != n or not all(isinstance(t, str) for t in items):
        raise ShapeError(f"{name}: must be {n} strings, one per {what}, got {x!r}")
    if distinct and len(set(items)) != n:
        twice = next(t for t in items if items.count(t) > 1)
        raise ParameterError(f"{name}: {twice!r} is given twice; the names must differ (they name table columns)")
    return tuple(items)


def _channel_names(names: Any, one: Any, what: str, count: int) -> tuple[tuple[str, ...] | None, str | None]:
    """``(input_names, input_name)`` (or the outputs') of a model with ``count`` of them: for one, each is the
    other (both given: they must agree); for several, ``one`` names the whole vector."""
    labels = _labels(names, f"{what}_names", count, what, distinct=True)
    single = _label(one, f"{what}_name")
    if count == 1:
        if labels is not None and single is not None and labels[0] != single:
            raise ParameterError(f"{what}_name: {single!r} differs from {what}_names = {list(labels)!r}; give one")
        if labels is None and single is not None:
            labels = (single,)
        return labels, single if single is not None else (None if labels is None else labels[0])
    return labels, single


def _label(x: Any, name: str) -> str | None:
    if x is not None and not isinstance(x, str):
        raise ParameterError(f"{name}: must be a string, got {x!r}")
    return x


def takes_system(
    which: str, *, discrete: bool = True
) -> Callable[[Callable[Concatenate[Any, Any, _P], _R]], _TakesSystem[_P, _R]]:
    """Lets a function of ``(A, B, ...)`` (``which="B"``) or ``(A, C, ...)`` (``which="C"``) take a system in
    place of its first two arguments: an :class:`~obdsmc.Model`, a python-control ``StateSpace`` or a
    :mod:`scipy.signal` system, ``f(sys, ...)`` being ``f(sys.A, sys.B, ...)``. A continuous-time system is refused
    with a pointer to :func:`obdsmc.c2d` when the design is a discrete one (``discrete``)."""

    def decorate(fn: Callable[Concatenate[Any, Any, _P], _R]) -> _TakesSystem[_P, _R]:
        @functools.wraps(fn)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            if args and (isinstance(args[0], Model) or is_system(args[0])):
                args = design_pair(args[0], which, "sys", discrete=discrete) + args[1:]
            return fn(*args, **kwargs)

        return cast("_TakesSystem[_P, _R]", wrapper)

    return decorate
